"""Prioritized fleet planning on a roadmap with travel time = length / speed (issue 14).

Each AGV has a start, goals visited in order (service seconds at each) and a release time; its
goals and start are node ids or station ids. AGVs are planned one after another (prioritized
planning, as ITW does on grids) with :func:`~agvplan.roadmap.sipp.sipp_route` against the
reservations of those planned before; the starts of AGVs not yet planned are reserved for ever
so that nobody plans through a parked vehicle.

The schedule JSON has the grid schedule's keys ``map, connectivity, method, agents, metrics``
(``connectivity`` is ``null``) plus ``time_model: "length"``, ``tick`` (seconds) and ``park``
(whether AGVs stay at their final goals), and ``cell_size`` when the map is a grid; an agent's
``path`` lists its stays ``[node id, arrival tick, departure tick or null]`` (empty, with
``"status": "failed"``, for an AGV without a plan). ``conflicts_resolved`` has the grid
schedule's keys, all 0 (SIPP never creates a conflict to resolve).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agvplan.errors import InputError
from agvplan.io.atomic import atomic_write_text
from agvplan.metrics import makespan, sum_of_costs, sum_of_costs_lower_bound
from agvplan.result import Status
from agvplan.roadmap.graph import Roadmap
from agvplan.roadmap.search import INF_TICKS, TimedGraph, astar_route, ticks_to, timed_graph
from agvplan.roadmap.sipp import NodeReservations, Visit, sipp_route

__all__ = ["RoadMission", "RoadAgentPlan", "RoadFleetResult", "plan_roadmap_fleet"]


@dataclass
class RoadMission:
    """One AGV: ``goals`` (node or station ids) visited in order, ``services[i]`` seconds at goal
    ``i``, parked at the last; released (may leave its start) at ``release`` seconds."""

    id: str
    start: str
    goals: list[str]
    services: list[float] = field(default_factory=list)
    release: float = 0.0
    speed: float | None = None
    vehicle_type: str | None = None


@dataclass
class RoadAgentPlan:
    """The plan of one AGV: stays, the move durations out of them, and which stay ends goal ``i``."""

    mission: RoadMission
    visits: list[Visit] = field(default_factory=list)
    durations: list[int] = field(default_factory=list)
    goal_visits: list[int] = field(default_factory=list)
    status: Status = Status.FAILED

    def __post_init__(self) -> None:
        self.status = Status(self.status)  # a plain "solved" / "failed" is accepted too

    @property
    def solved(self) -> bool:
        return self.status is Status.SOLVED

    @property
    def cost(self) -> int:
        return self.visits[self.goal_visits[-1]].arrive if self.solved else 0


@dataclass
class RoadFleetResult:
    """A fleet plan on a roadmap (see the module docstring for its JSON)."""

    roadmap: Roadmap
    agents: list[RoadAgentPlan]
    tick: float
    lower_bounds: list[int]
    planning_time_s: float = 0.0
    map_ref: str = ""
    method: str = "sipp"
    park: bool = True
    #: metres per cell when the roadmap is a grid's (written so that the map can be rebuilt)
    cell_size: float | None = None

    @property
    def solved(self) -> bool:
        return all(a.solved for a in self.agents)

    def metrics(self) -> dict[str, Any]:
        done = [a for a in self.agents if a.solved]
        costs = [a.cost for a in done]
        span = makespan(costs)
        return {
            "solved": self.solved,
            "n_agents": len(self.agents),
            "n_solved": len(done),
            "makespan": span,
            "makespan_s": round(span * self.tick, 6),
            "sum_of_costs": sum_of_costs(costs),
            "sum_of_costs_lower_bound": sum_of_costs_lower_bound(self.lower_bounds),
            "total_wait": sum(a.cost - sum(a.durations) for a in done),
            "conflicts_resolved": dict.fromkeys(("node", "swap", "crossing", "by_wait", "by_reroute"), 0),
            "planning_time_s": round(self.planning_time_s, 6),
        }

    def to_dict(self) -> dict[str, Any]:
        nid = [n.id for n in self.roadmap.nodes]
        agents = []
        for a in self.agents:
            m = a.mission
            d: dict[str, Any] = {
                "id": m.id,
                "start": m.start,
                "goal": m.goals[-1],
                "path": [[nid[v.node], v.arrive, v.depart] for v in a.visits] if a.solved else [],
            }
            if len(m.goals) > 1:
                d["goals"] = list(m.goals)
                d["arrivals"] = [a.visits[k].arrive for k in a.goal_visits]
            if not a.solved:
                d["status"] = a.status.value
            agents.append(d)
        return {
            "map": self.map_ref or self.roadmap.name,
            "connectivity": None,
            "method": self.method,
            "time_model": "length",
            "tick": self.tick,
            "park": self.park,
            **({"cell_size": self.cell_size} if self.cell_size is not None else {}),
            "agents": agents,
            "metrics": self.metrics(),
        }

    def write_json(self, path: str | Path) -> None:
        atomic_write_text(path, json.dumps(self.to_dict(), indent=1) + "\n")


def _check_missions(roadmap: Roadmap, missions: list[RoadMission]) -> list[tuple[int, list[int]]]:
    """Resolve places to node indices; distinct ids, starts and final goals (else InputError)."""
    if not missions:
        raise InputError("the fleet has no AGVs")
    out: list[tuple[int, list[int]]] = []
    seen_id: set[str] = set()
    seen_start: dict[int, str] = {}
    seen_goal: dict[int, str] = {}
    for m in missions:
        if m.id in seen_id:
            raise InputError(f"duplicate AGV id {m.id!r}")
        seen_id.add(m.id)
        if not m.goals:
            raise InputError(f"AGV {m.id} has no goal")
        if not m.services:
            m.services = [0.0] * len(m.goals)
        if len(m.services) != len(m.goals) or any(s < 0 for s in m.services) or m.release < 0:
            raise InputError(f"AGV {m.id}: one non-negative service per goal and release >= 0 expected")
        roadmap.check_vehicle_type(m.vehicle_type)
        s = roadmap.index(roadmap.resolve(m.start, f"AGV {m.id} start"))
        goals = [roadmap.index(roadmap.resolve(g, f"AGV {m.id} goal {i}")) for i, g in enumerate(m.goals)]
        for what, key, seen in (("start", s, seen_start), ("final goal", goals[-1], seen_goal)):
            if key in seen:
                raise InputError(
                    f"AGVs {seen[key]!r} and {m.id!r} have the same {what} {roadmap.nodes[key].id!r}"
                )
            seen[key] = m.id
        out.append((s, goals))
    return out


def _plan_one(
    graph: TimedGraph, res: NodeReservations, start: int, goals: list[int], release: int,
    services: list[int], dist: list[np.ndarray], retries: int = 8, park: bool = True,
) -> RoadAgentPlan | None:
    """Legs of one AGV in turn (each SIPP from where the last one ended); ``None`` if one fails.

    When a leg fails, the leg before it is planned again with a longer stay at its goal
    (``not_before`` 4, 8, 16, ... ticks after its arrival), ``retries`` times at most."""
    legs: list[tuple[list[Visit], list[int], int]] = []  # visits, durations, departure tick
    extra, tries = [0] * len(goals), [0] * len(goals)
    i = 0
    while i < len(goals):
        here, t0 = (start, release) if i == 0 else (legs[-1][0][-1].node, legs[-1][2])
        leg = sipp_route(graph, res, here, t0, goals[i], dist[i], service=services[i],
                         final=park and i == len(goals) - 1, not_before=extra[i])
        if leg is None:
            if i == 0:
                return None
            i -= 1
            prev = legs.pop()
            tries[i] += 1
            if tries[i] > retries:
                return None
            extra[i] = prev[0][-1].arrive + (2 << tries[i])
            extra[i + 1:] = [0] * (len(goals) - i - 1)
            tries[i + 1:] = [0] * (len(goals) - i - 1)
            continue
        lv, ld = leg
        legs.append((lv, ld, max(lv[-1].arrive, extra[i]) + services[i]))
        i += 1
    visits = [Visit(start, 0)]
    durations: list[int] = []
    goal_visits: list[int] = []
    for lv, ld, _ in legs:
        if len(lv) > 1:
            visits[-1].depart = lv[0].depart
            visits += [Visit(v.node, v.arrive, v.depart) for v in lv[1:]]
            durations += ld
        goal_visits.append(len(visits) - 1)
    return RoadAgentPlan(RoadMission("", "", []), visits, durations, goal_visits, Status.SOLVED)


def plan_roadmap_fleet(
    roadmap: Roadmap,
    missions: list[RoadMission],
    *,
    tick: float = 0.1,
    speed: float = 1.0,
    vehicle_type: str | None = None,
    map_ref: str = "",
    restarts: int = 30,
    park: bool = True,
    improve: bool = True,
) -> RoadFleetResult:
    """Plan every AGV on ``roadmap`` (prioritized SIPP; see the module docstring).

    Parameters
    ----------
    tick : float
        Seconds per tick of the discrete time model.
    speed : float
        Default vehicle speed (m/s) for missions without their own.
    vehicle_type : str, optional
        Default vehicle type for missions without their own (``None``: every edge).
    restarts : int
        Prioritized passes at most: after a pass in which an AGV failed, the AGVs parked on its
        fastest route move before it (else it moves first); the best pass is kept. When none
        plans every AGV, as many passes follow with soft start reservations (see
        :func:`_plan_in_order`); the first of those that plans every AGV is taken.
    improve : bool
        Also build the first-come, first-served plan of :mod:`agvplan.roadmap.fcfs` and improve
        it by re-planning each AGV with SIPP against all the others (kept when an AGV arrives
        earlier); the better of the two plans is taken (``method`` ``"fcfs+sipp"``).
    park : bool
        ``True`` (MAPF's convention): an AGV stays at its final goal for ever. ``False``: it
        leaves the map one tick after arriving there (as into a depot outside the model).

    Raises
    ------
    InputError
        Unknown place or vehicle type, duplicate starts or final goals, or a goal that cannot be
        reached at all on the roadmap (an unreachable station).
    """
    t_start = time.perf_counter()
    resolved = _check_missions(roadmap, missions)
    graphs: dict[tuple[float, str | None], TimedGraph] = {}
    prepared = []
    for m, (s, goals) in zip(missions, resolved, strict=True):
        key = (m.speed or speed, m.vehicle_type or vehicle_type)
        if key not in graphs:
            graphs[key] = timed_graph(roadmap, speed=key[0], tick=tick, vehicle_type=key[1])
        prepared.append(_prepare(roadmap, graphs[key], m, s, goals, tick))
    best: list[RoadAgentPlan] | None = None
    for soft in (False, True):
        order = list(range(len(missions)))
        for _ in range(max(1, restarts)):
            agents, failed = _plan_in_order(roadmap, missions, prepared, order, park, soft)
            if failed is None or (not soft and (best is None or _score(agents) < _score(best))):
                best = agents
            if failed is None:
                break
            order = _boost(order, failed, prepared)
        if best is not None and all(a.solved for a in best):
            break
    assert best is not None
    method = "sipp"
    if improve:
        seeded = _fcfs_improved(roadmap, missions, prepared, park)
        if seeded is not None and _score(seeded) < _score(best):
            best, method = seeded, "fcfs+sipp"
    bounds = [p.bound for p in prepared]
    return RoadFleetResult(roadmap, best, tick, bounds, time.perf_counter() - t_start, map_ref,
                           method=method, park=park)


@dataclass
class _Prepared:
    graph: TimedGraph
    start: int
    goals: list[int]
    services: list[int]
    release: int
    dist: list[np.ndarray]
    bound: int
    route_nodes: set[int]


def _prepare(
    roadmap: Roadmap, graph: TimedGraph, m: RoadMission, s: int, goals: list[int], tick: float
) -> _Prepared:
    """Static distances, the lower bound and the nodes of the fastest route; unreachable goal ->
    :class:`InputError`."""
    dist = [ticks_to(graph, g) for g in goals]
    here, route = s, {s}
    for i, g in enumerate(goals):
        if dist[i][here] >= INF_TICKS:
            raise InputError(
                f"AGV {m.id}: goal {m.goals[i]!r} cannot be reached from "
                f"{roadmap.nodes[here].id!r} on roadmap {roadmap.name!r}"
            )
        found = astar_route(graph, here, g)
        route |= set(found[0]) if found else set()
        here = g
    services = [math.ceil(sv / tick - 1e-9) for sv in m.services]
    release = math.ceil(m.release / tick - 1e-9)
    legs = sum(dist[i][a] for i, a in enumerate([s, *goals[:-1]]))
    return _Prepared(graph, s, goals, services, release, dist,
                     release + sum(services[:-1]) + legs, route)


def _plan_in_order(
    roadmap: Roadmap, missions: list[RoadMission], prepared: list[_Prepared], order: list[int],
    park: bool = True, soft: bool = False,
) -> tuple[list[RoadAgentPlan], int | None]:
    """One prioritized pass; returns the plans (in mission order) and the first failed AGV.

    The starts of AGVs not yet planned are reserved for ever, or with ``soft`` only until they
    can first leave (release + their fastest first move): a later AGV must then get out of the
    way in time, and a pass in which one fails is no plan at all."""
    res = NodeReservations(roadmap.n_nodes)
    for k, p in enumerate(prepared):
        first = min((d for _, _, d in p.graph.succ[p.start]), default=0)
        res.add(p.start, 0, p.release + first + 1 if soft else INF_TICKS, k)
    plans: dict[int, RoadAgentPlan] = {}
    first_failed = None
    for k in order:
        p, m = prepared[k], missions[k]
        res.remove_owner(k)
        plan = _plan_one(p.graph, res, p.start, p.goals, p.release, p.services, p.dist, park=park)
        if plan is None:
            if soft:
                return [], k
            res.add(p.start, 0, INF_TICKS, k)  # a failed AGV stays parked at its start
            plans[k] = RoadAgentPlan(m, [Visit(p.start, 0)], [], [], Status.FAILED)
            first_failed = k if first_failed is None else first_failed
            continue
        plan.mission = m
        res.reserve_visits(plan.visits, [*plan.durations, 0], k, park=park)
        plans[k] = plan
    return [plans[k] for k in range(len(missions))], first_failed


def _score(agents: list[RoadAgentPlan]) -> tuple[int, int, int]:
    return (-sum(a.solved for a in agents), max((a.cost for a in agents), default=0),
            sum(a.cost for a in agents))


def _fcfs_improved(
    roadmap: Roadmap, missions: list[RoadMission], prepared: list[_Prepared], park: bool,
    rounds: int = 3,
) -> list[RoadAgentPlan] | None:
    """The FCFS plan, then ``rounds`` sweeps re-planning each AGV against all the others."""
    from agvplan.roadmap.fcfs import fcfs_schedule

    got = fcfs_schedule([p.graph for p in prepared], [p.start for p in prepared],
                        [p.goals for p in prepared], [p.services for p in prepared],
                        [p.release for p in prepared], park=park)
    if got is None:
        return None
    plans = [RoadAgentPlan(m, v, d, g, Status.SOLVED) for m, (v, d, g) in zip(missions, got, strict=True)]
    for _ in range(rounds):
        better = False
        for k, p in enumerate(prepared):
            res = NodeReservations(roadmap.n_nodes)
            for j, other in enumerate(plans):
                if j != k:
                    res.reserve_visits(other.visits, [*other.durations, 0], j, park=park)
            new = _plan_one(p.graph, res, p.start, p.goals, p.release, p.services, p.dist, park=park)
            if new is not None and new.cost < plans[k].cost:
                new.mission = missions[k]
                plans[k] = new
                better = True
        if not better:
            break
    return plans


def _boost(order: list[int], failed: int, prepared: list[_Prepared]) -> list[int]:
    """Next priority order: the AGVs parked on the failed one's fastest route go just before it,
    and it goes before the first earlier AGV that parks on that route; else it goes first."""
    pos = order.index(failed)
    route = prepared[failed].route_nodes
    blockers = [k for k in order[pos + 1:] if prepared[k].start in route]
    parkers = [i for i, k in enumerate(order[:pos]) if prepared[k].goals[-1] in route]
    rest = [k for k in order if k not in blockers and k != failed]
    at = min(parkers, default=0) if parkers or not blockers else pos
    at = min(at, len(rest))
    return rest[:at] + blockers + [failed] + rest[at:]
