"""Plans as VDA 5050 sees them: per AGV its stays on roadmap nodes, cut into missions, and the
dependency graph that keeps the planned order of AGVs at every node (issue 14).

A *run* is the plan of one AGV: its stays (node, arrival, departure in ticks), and its missions,
each the stays from one goal (or the start) to the next goal. The action dependency rule: stay
``k`` of AGV ``a`` may be released when the AGV that holds the same node just before it in the
plan has left the node (has reached its next stay). Releasing in this order keeps every pair of
AGVs in the planned order at every node, so delays never make them meet (Hönig et al.'s action
dependency graph, type-2 edges); the graph follows plan time, so it has no cycle.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agvplan.errors import InputError
from agvplan.result import Status
from agvplan.roadmap.execute import node_predecessors
from agvplan.roadmap.fleet import RoadFleetResult
from agvplan.roadmap.graph import RoadEdge, Roadmap, grid_node_id, roadmap_from_grid

__all__ = ["AgvRun", "Mission", "runs_from_result", "runs_from_schedule", "predecessors", "resolve_roadmap"]


@dataclass
class Mission:
    """Stays ``first..last`` of a run (one VDA 5050 order); ``service`` ticks after arriving."""

    first: int
    last: int
    service: int = 0


@dataclass
class AgvRun:
    """One AGV's plan: node ids with arrival / departure ticks (``None``: parks) and missions."""

    id: str
    nodes: list[str]
    arrive: list[int]
    depart: list[int | None]
    missions: list[Mission] = field(default_factory=list)
    solved: bool = True

    def enter(self, k: int) -> int:
        """Tick from which stay ``k`` holds its node (the departure of the move into it)."""
        if k == 0:
            return -1
        d = self.depart[k - 1]
        assert d is not None
        return d


def resolve_roadmap(map_ref: str, base: Path, cell_size: float, max_speed: float | None = None) -> Roadmap:
    """The roadmap named by a schedule or fleet file: a LIF / openTCS file, or a grid map
    (file or built-in name) converted with ``cell_size`` metres per cell."""
    from agvplan.api import resolve_map
    from agvplan.roadmap import is_roadmap_file, load_roadmap

    p = Path(map_ref)
    if not p.is_absolute() and (base / p).exists():
        p = base / p
    if is_roadmap_file(p):
        return load_roadmap(p)
    grid = resolve_map(map_ref, base)
    return roadmap_from_grid(grid, cell_size, max_speed=max_speed)


def runs_from_result(result: RoadFleetResult) -> list[AgvRun]:
    """Runs of a roadmap fleet plan (failed AGVs stay at their starts, with no mission)."""
    runs = []
    for a in result.agents:
        ids = [result.roadmap.nodes[v.node].id for v in a.visits]
        run = AgvRun(str(a.mission.id), ids, [v.arrive for v in a.visits],
                     [v.depart for v in a.visits], solved=a.solved)
        if a.solved:
            services = [round(s / result.tick) for s in a.mission.services]
            first = 0
            for i, last in enumerate(a.goal_visits):
                run.missions.append(Mission(first, last, services[i]))
                first = last
        runs.append(run)
    return runs


def _grid_run(agent: dict[str, Any]) -> AgvRun:
    path = [tuple(c) for c in agent["path"]]
    nodes: list[str] = []
    arrive: list[int] = []
    depart: list[int | None] = []
    for t, c in enumerate(path):
        if nodes and nodes[-1] == grid_node_id(*c):
            depart[-1] = t
            continue
        nodes.append(grid_node_id(*c))
        arrive.append(t)
        depart.append(t)
    if depart:
        depart[-1] = None
    goals = [tuple(g) for g in agent.get("goals", [agent["goal"]])]
    arrivals = agent.get("arrivals", [len(path) - 1 - _trailing_repeats(path)])
    run = AgvRun(str(agent["id"]), nodes, arrive, depart)
    first = 0
    for g, t in zip(goals, arrivals, strict=False):
        last = next((k for k in range(first, len(nodes)) if arrive[k] <= t and nodes[k] == grid_node_id(*g)
                     and (k + 1 == len(nodes) or arrive[k + 1] > t)), None)
        if last is None:
            raise InputError(f"AGV {agent['id']}: its path does not reach goal {list(g)} at step {t}")
        nxt = depart[last]
        run.missions.append(Mission(first, last, 0 if nxt is None else max(0, nxt - t)))
        first = last
    return run


def _trailing_repeats(path: list[tuple[Any, ...]]) -> int:
    n = 0
    while n + 1 < len(path) and path[-1 - n] == path[-2 - n]:
        n += 1
    return n


def _road_run(agent: dict[str, Any]) -> AgvRun:
    nodes = [str(p[0]) for p in agent["path"]]
    run = AgvRun(str(agent["id"]), nodes, [int(p[1]) for p in agent["path"]],
                 [None if p[2] is None else int(p[2]) for p in agent["path"]])
    goals = agent.get("goals", [agent["goal"]])
    arrivals = agent.get("arrivals", [run.arrive[-1]])
    first = 0
    for g, t in zip(goals, arrivals, strict=False):
        last = next((k for k in range(first, len(nodes)) if run.arrive[k] == t), None)
        if last is None:
            raise InputError(f"AGV {agent['id']}: its path does not reach goal {g!r} at tick {t}")
        nxt = run.depart[last]
        run.missions.append(Mission(first, last, 0 if nxt is None else nxt - t))
        first = last
    return run


def runs_from_schedule(doc: dict[str, Any]) -> list[AgvRun]:
    """Runs of a schedule JSON: a grid schedule (``agvplan fleet``) or a roadmap schedule
    (``time_model: "length"``). Failed AGVs (empty path) stay at their starts."""
    if not isinstance(doc, dict) or not isinstance(doc.get("agents"), list):
        raise InputError("not a schedule JSON: no 'agents' list")
    road = doc.get("time_model") == "length"
    runs = []
    for a in doc["agents"]:
        try:
            if a.get("status", Status.SOLVED) != Status.SOLVED or not a["path"]:
                start = a["start"] if road else grid_node_id(*a["start"])
                runs.append(AgvRun(str(a["id"]), [str(start)], [0], [None], solved=False))
                continue
            runs.append(_road_run(a) if road else _grid_run(a))
        except (KeyError, TypeError, ValueError, IndexError):
            raise InputError(f"schedule: agent {a.get('id', '?')!r} is malformed") from None
    return runs


def predecessors(runs: list[AgvRun]) -> dict[tuple[int, int], tuple[int, int]]:
    """``(a, k) -> (b, j)``: the stay of another AGV that holds stay ``k``'s node just before it."""
    return node_predecessors([[(node, run.enter(k)) for k, node in enumerate(run.nodes)] for run in runs])


def edge_between(roadmap: Roadmap, u: str, v: str) -> RoadEdge:
    """The (first) edge ``u -> v``; :class:`InputError` if there is none."""
    for e in roadmap.out_edges(roadmap.index(u)):
        if e.end == v:
            return e
    raise InputError(f"roadmap {roadmap.name!r} has no edge {u!r} -> {v!r}")
