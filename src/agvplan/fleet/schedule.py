"""Fleet schedules: timed paths, their metrics and the schedule JSON (issue 5, point 7).

A timed path lists the AGV's cell at every step, ``path[t]``; a wait repeats the cell and after
its last entry the AGV stays at its goal. The JSON has exactly the keys
``map, connectivity, method, agents, metrics``; each agent is ``{id, start, goal, path}`` (plus
``goals`` and ``arrivals`` for multi-goal AGVs). A failed AGV has an empty ``path`` and
``"status": "failed"``; ``metrics.solved`` is then false.
"""

from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agvplan.conflicts import is_diagonal, other_diagonal
from agvplan.fleet.instance import AgentSpec, FleetInstance
from agvplan.io.atomic import atomic_write_text
from agvplan.metrics import makespan, sum_of_costs, sum_of_costs_lower_bound
from agvplan.result import Status

__all__ = [
    "AgentSchedule",
    "FleetResult",
    "SCHEDULE_KEYS",
    "METRIC_KEYS",
    "atomic_write_text",
    "find_conflicts",
]

SCHEDULE_KEYS = ("map", "connectivity", "method", "agents", "metrics")
METRIC_KEYS = (
    "solved", "n_agents", "n_solved", "makespan", "sum_of_costs", "sum_of_costs_lower_bound",
    "total_wait", "conflicts_resolved", "planning_time_s",
)

Cell = tuple[int, int]


@dataclass
class AgentSchedule:
    """The plan of one AGV. ``path`` is empty when it failed; ``arrivals[i]`` is the step at which
    goal ``i`` is reached (the last one: where it parks)."""

    spec: AgentSpec
    path: list[Cell] = field(default_factory=list)
    arrivals: list[int] = field(default_factory=list)
    status: Status = Status.FAILED
    how: str = ""  # "direct", "wait", "detour", "sipp", "independent"

    def __post_init__(self) -> None:
        self.status = Status(self.status)  # a plain "solved" / "failed" is accepted too

    @property
    def solved(self) -> bool:
        return self.status is Status.SOLVED

    @property
    def cost(self) -> int:
        """Arrival step at the final goal (the MAPF cost of this AGV)."""
        return self.arrivals[-1] if self.arrivals else 0

    @property
    def moves(self) -> int:
        return sum(1 for a, b in zip(self.path, self.path[1:], strict=False) if a != b)

    @property
    def waits(self) -> int:
        """Wait steps that are neither release waiting nor service time."""
        if not self.solved:
            return 0
        return self.cost - self.spec.release - self.moves - sum(self.spec.services[:-1])


@dataclass
class FleetResult:
    """A fleet plan: one :class:`AgentSchedule` per AGV, the method and the metrics."""

    instance: FleetInstance
    method: str
    agents: list[AgentSchedule]
    lower_bounds: list[int]
    planning_time_s: float = 0.0
    conflicts_resolved: dict[str, int] = field(default_factory=dict)
    conflicts: dict[str, int] | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    #: Whether AGVs that failed stay on the map, parked at their starts. ``False`` when planned
    #: with ``reserve_starts=False``: others may pass those starts, so a failed AGV is taken
    #: as never having entered (it waits in its depot).
    failed_on_map: bool = True
    #: Outcome when a method decided it (``no_solution``: proven infeasible; ``timeout``,
    #: ``interrupted``); ``None``: :attr:`status` follows from the schedules.
    outcome: Status | None = None

    @property
    def solved(self) -> bool:
        ok = all(a.solved for a in self.agents)
        if self.conflicts is not None:
            ok = ok and sum(self.conflicts.values()) == 0
        return ok

    @property
    def status(self) -> Status:
        """The fleet's outcome: the method's :attr:`outcome`, else ``solved`` or ``failed``."""
        return self.outcome or (Status.SOLVED if self.solved else Status.FAILED)

    def metrics(self) -> dict[str, Any]:
        """The ``metrics`` object of the schedule JSON."""
        done = [a for a in self.agents if a.solved]
        costs = [a.cost for a in done]
        m: dict[str, Any] = {
            "solved": self.solved,
            "status": self.status.value,
            "n_agents": len(self.agents),
            "n_solved": len(done),
            "makespan": makespan(costs),
            "sum_of_costs": sum_of_costs(costs),
            "sum_of_costs_lower_bound": sum_of_costs_lower_bound(self.lower_bounds),
            "total_wait": sum(a.waits for a in done),
            "conflicts_resolved": dict(self.conflicts_resolved),
            "planning_time_s": round(self.planning_time_s, 6),
        }
        if self.conflicts is not None:
            m["conflicts"] = dict(self.conflicts)
        m.update(self.extra)
        return m

    def paths(self) -> list[list[Cell]]:
        """Timed paths of all AGVs (empty for failed ones)."""
        return [a.path for a in self.agents]

    def to_dict(self) -> dict[str, Any]:
        """The schedule JSON (keys :data:`SCHEDULE_KEYS`)."""
        agents = []
        for a in self.agents:
            d: dict[str, Any] = {
                "id": a.spec.id,
                "start": list(a.spec.start),
                "goal": list(a.spec.goal),
                "path": [list(c) for c in a.path],
            }
            if len(a.spec.goals) > 1:
                d["goals"] = [list(g) for g in a.spec.goals]
                d["arrivals"] = list(a.arrivals)
            if not a.solved:
                d["status"] = a.status.value
            agents.append(d)
        return {
            "map": self.instance.map_path or self.instance.grid.name,
            "connectivity": self.instance.grid.connectivity,
            "method": self.method,
            "agents": agents,
            "metrics": self.metrics(),
        }

    def write_json(self, path: str | Path) -> None:
        """Write the schedule JSON atomically."""
        atomic_write_text(path, json.dumps(self.to_dict(), indent=1) + "\n")


def find_conflicts(paths: list[list[Cell]], margin: int = 0) -> dict[str, int]:
    """Pairwise conflicts of timed paths (parked at their ends) by type: node, swap, crossing.

    Used for ``--method independent`` (the "before" picture); empty paths are ignored.
    """
    live = [(i, p) for i, p in enumerate(paths) if p]
    horizon = max((len(p) for _, p in live), default=0) + margin + 1

    def at(p: list[Cell], t: int) -> Cell:
        return p[min(t, len(p) - 1)]

    node = swap = cross = 0
    occ: dict[tuple[Cell, int], list[int]] = defaultdict(list)
    for i, p in live:
        for t in range(horizon):
            occ[(at(p, t), t)].append(i)
    pairs: set[tuple[int, int, Cell]] = set()
    for (cell, t), agents in occ.items():
        for dt in range(0, margin + 1):
            others = agents if dt == 0 else occ.get((cell, t + dt), [])
            for a in agents:
                for b in others:
                    if a < b or (dt > 0 and a != b):
                        key = (min(a, b), max(a, b), cell)
                        if key not in pairs:
                            pairs.add(key)
                            node += 1
    moves: dict[tuple[Cell, Cell, int], int] = {}
    for i, p in live:
        for t in range(len(p) - 1):
            if p[t] != p[t + 1]:
                moves[(p[t], p[t + 1], t)] = i
    for (u, v, t), a in moves.items():
        other = moves.get((v, u, t))
        if other is not None and a < other:
            swap += 1
        if is_diagonal(u, v):
            p1, p2 = other_diagonal(u, v)
            for other in (moves.get((p1, p2, t)), moves.get((p2, p1, t))):
                if other is not None and a < other:
                    cross += 1
    return {"node": node, "swap": swap, "crossing": cross}
