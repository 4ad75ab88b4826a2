"""Robust execution of a fleet schedule with delays and moving obstacles (issue 5, point 5).

A discrete-time simulator (one step = one move or wait, SPEC 1.2). Every AGV follows its
planned route and never leaves a cell earlier than planned, so an on-time fleet runs exactly the
timetable. Random delays (probability ``delay_prob`` per AGV and step) make it slip; safety then
rests on three rules, applied every step:

1. **Planned order of visits** (the order in which the schedule lets AGVs through each cell, an
   action-dependency rule): an AGV may enter a cell only after the AGV planned to be there before
   it has left it (or leaves it in the same step when following is allowed, margin 0). For a
   conflict-free schedule this can neither collide nor deadlock, whatever the delays.
2. **Same-step checks**: no swap and no crossing of diagonals with a move already granted.
3. **Moving obstacles** (e.g. manned vehicles): each AGV sees their cells now and a few steps
   ahead (its window's prediction) and does not enter them; a manned vehicle in turn waits while
   an AGV (or another vehicle) stands in its next cell, and that AGV steps aside to a free
   neighbour out of the vehicle's way (SPEC 7.3's last resort) and returns to its route cell
   when the vehicle has passed. Other AGVs never enter a cell where an AGV stands aside.

Two modes (``local``):

* ``"order"`` (the rules above): the AGVs wait rather than re-plan; an on-time fleet runs exactly
  the timetable, and a conflict-free schedule can neither collide nor deadlock.
* ``"window"`` (SPEC 7 and the last bullet of SPEC 8.3): every AGV follows its timed path under
  its own :class:`~agvplan.dynamic.window.ScrollWindow`, which senses the other AGVs and the
  manned vehicles by their current cells only and acts as for a single AGV (side wait, PSO local
  re-plan, block-and-bypass, global re-plan, step aside); a final safety check per step makes
  collisions impossible, and deadlocks are detected and reported (:func:`_execute_window`).

The metrics report how much the delays cost against the plan.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, cast

import numpy as np
from pydantic import Field, field_validator

from agvplan import metrics
from agvplan.conflicts import crosses, is_diagonal, other_diagonal
from agvplan.dynamic.config import WindowConfig, window_config
from agvplan.dynamic.simulate import HeldCellsGrid, global_plan
from agvplan.dynamic.window import EVENT_KINDS, FIELD_EVENT_KINDS, ScrollWindow
from agvplan.fleet.schedule import FleetResult
from agvplan.options import Options, build_options
from agvplan.planners.astar import astar
from agvplan.planners.base import registry
from agvplan.result import Status

__all__ = ["Execution", "ExecutionConfig", "count_collisions", "execute_schedule",
           "execution_config"]

Cell = tuple[int, int]


def _cell(c: Sequence[int]) -> Cell:
    """``c`` as a tuple cell (tracks given by the caller may hold lists)."""
    return cast(Cell, tuple(c))


def _opt_cell(c: Sequence[int] | None) -> Cell | None:
    """:func:`_cell`, or ``None`` for an absent obstacle."""
    return None if c is None else _cell(c)


@dataclass
class Execution:
    """Executed trajectories (``paths[i][t]``), obstacle tracks and the execution metrics."""

    paths: list[list[Cell]]
    obstacles: list[list[Cell | None]]
    metrics: dict[str, Any] = field(default_factory=dict)
    #: Scroll-window decisions ``{t, kind, agv, detail}`` (``local="window"`` only).
    events: list[dict[str, Any]] = field(default_factory=list)
    #: Executed arrival step at every goal of every AGV (``local="window"`` only; -1 = never).
    arrivals: list[list[int]] = field(default_factory=list)

    @property
    def status(self) -> Status:
        """``solved``, ``deadlock`` or ``timeout`` (see :func:`execute_schedule`)."""
        return Status(self.metrics.get("status", Status.SOLVED))


def _outcome(finished: bool, out_of_steps: bool) -> Status:
    """Status of an execution: every AGV finished, the step limit came first, or it stalled."""
    if finished:
        return Status.SOLVED
    return Status.TIMEOUT if out_of_steps else Status.DEADLOCK


class ExecutionConfig(Options):
    """How a fleet schedule is executed: the planned order, or every AGV's scroll window."""

    # SPEC 7 and 8.3 in window mode

    local: Literal["order", "window"] = Field(
        "order", description="order: keep the schedule's order of cell visits; window: every "
        "AGV avoids the others with its scroll window + PSO")
    delay_prob: float = Field(0.0, ge=0.0, lt=1.0,
                              description="probability that an AGV is held for a step")
    margin: int = Field(0, ge=0, description="the schedule's safety margin (>= 1: no following)")
    max_steps: int | None = Field(None, ge=1,
                                  description="step limit (default: 4 x planned horizon + 200)")
    replan: str = Field("astar", description="the window's global re-planner: astar or a "
                        "registered planner (window mode)")
    stall_limit: int | None = Field(
        None, ge=1, description="steps without progress before the run is reported as "
        "deadlocked (window mode; default: 4R + 2/3 horizon + 20)")
    window: WindowConfig = Field(
        WindowConfig(), description="scroll-window settings (section window.*; "
        "safety_field is not used: the safety check keeps the AGVs apart)")

    @field_validator("replan")
    @classmethod
    def _known_replanner(cls, value: str) -> str:
        if value != "astar" and value not in registry():
            raise ValueError(f"unknown re-planner {value!r}")
        return value


_WINDOW_FIELDS = frozenset(WindowConfig.model_fields)


def execution_config(
    sections: Mapping[str, Mapping[str, Any]] | None = None,
    base: ExecutionConfig | Mapping[str, Any] | None = None,
) -> ExecutionConfig:
    """An :class:`ExecutionConfig` from ``base`` overridden by ``sections["execution"]``,
    ``sections["window"]`` and ``sections["pso"]`` (the form of
    :func:`agvplan.options.parse_assignments`, i.e. ``--set execution.local=window``).

    >>> execution_config({"execution": {"local": "window"}, "window": {"radius": 4}}).window.radius
    4
    """
    sections = sections or {}
    cfg = build_options(ExecutionConfig, "execution", base, sections.get("execution"))
    if sections.get("window") or sections.get("pso"):
        win = window_config(sections, cfg.window)
        cfg = cfg.model_copy(update={"window": win})
    return cfg


def _route(path: Sequence[Cell]):
    """Route nodes of a timed path: (cells, planned arrival, planned departure)."""
    cells: list[Cell] = []
    arr: list[int] = []
    dep: list[int] = []
    for t, c in enumerate(path):
        c = _cell(c)
        if cells and cells[-1] == c:
            dep[-1] = t
        else:
            cells.append(c)
            arr.append(t)
            dep.append(t)
    return cells, arr, dep


def _safe(a: Cell, c: Cell, taken: set, danger: set, moves: list) -> bool:
    """Whether the move ``a -> c`` avoids taken cells, vehicles' cells, swaps and crossings."""
    return (
        c not in taken
        and c not in danger
        and not any(crosses(a, c, u, v) or (u, v) == (c, a) for u, v in moves)
    )


def count_collisions(paths: Sequence[Sequence[Cell | None]]) -> int:
    """Vertex, swap and crossing collisions among trajectories (``None`` = absent).

    Per step: vertex collisions from a cell count, swaps and diagonal crossings from a table of
    the step's moves, so the cost grows with agents x steps, not with its square."""
    horizon = max((len(p) for p in paths), default=0)

    def at(p, t):
        return p[min(t, len(p) - 1)] if p else None

    n = 0
    crossings = 0
    for t in range(horizon):
        pos = [at(p, t) for p in paths]
        seen = Counter(c for c in pos if c is not None)
        n += sum(k - 1 for k in seen.values() if k > 1)
        if t + 1 >= horizon:
            continue
        moves: Counter = Counter()
        for p, a0 in zip(paths, pos, strict=True):
            a1 = at(p, t + 1)
            if a0 is not None and a1 is not None and a0 != a1:
                moves[(a0, a1)] += 1
        for (u, v), k in moves.items():
            if u < v:
                n += k * moves.get((v, u), 0)  # head-on on one road section
            if is_diagonal(u, v):  # the other diagonal of the same 2x2 block
                c1, c2 = other_diagonal(u, v)
                crossings += k * (moves.get((c1, c2), 0) + moves.get((c2, c1), 0))
    return n + crossings // 2  # each crossing was seen from both of its diagonals


@dataclass
class VehicleStep:
    """What the manned vehicles did in one step (:meth:`MannedVehicles.step`)."""

    now: set[Cell]  # their cells before the step
    next: set[Cell]  # their cells after it
    moves: list[tuple[Cell, Cell]]
    blocked: set[Cell]  # occupied cells a vehicle waits in front of
    waiting: dict[Cell, Cell]  # occupied cell -> the cell of a vehicle waiting in front of it
    ahead: set[Cell]  # the next cells (up to 4) of every vehicle on the map that moves on


class MannedVehicles:
    """The manned vehicles of an execution, shared by both modes.

    Each follows its timed path (``None`` = not on the map yet), waits while its next cell is
    occupied (by an AGV, a parked AGV or another vehicle) and leaves after its last cell.
    ``tracks`` records every vehicle's cell at every step.
    """

    def __init__(self, obstacles: Sequence[Sequence[Cell | None]]) -> None:
        self.paths = obstacles
        self.ptr = [0] * len(obstacles)
        self.tracks: list[list[Cell | None]] = [
            [_cell(o[0]) if o and o[0] is not None else None] for o in obstacles
        ]

    def busy(self) -> bool:
        """Whether a vehicle has not left the scene yet."""
        return any(p < len(o) for p, o in zip(self.ptr, self.paths, strict=True))

    def cells(self) -> list[Cell | None]:
        """Every vehicle's cell now (``None``: absent or gone)."""
        return [None if p >= len(o) else _opt_cell(o[p])
                for p, o in zip(self.ptr, self.paths, strict=True)]

    def step(self, occupied: set[Cell]) -> VehicleStep:
        """Advance every vehicle one step unless its next cell is occupied."""
        out = VehicleStep(set(), set(), [], set(), {}, set())
        cur_all = {c for c in self.cells() if c is not None}
        for j, o in enumerate(self.paths):
            p = self.ptr[j]
            if p >= len(o):
                self.tracks[j].append(None)
                continue
            cur = _opt_cell(o[p])
            if cur is not None:
                out.now.add(cur)
            if p + 1 >= len(o):
                self.ptr[j] += 1  # leaves the scene after its last cell
                self.tracks[j].append(None)
                continue
            nxt = _opt_cell(o[p + 1])
            if cur is not None:
                out.ahead.update(_cell(c) for c in o[p : p + 4] if c is not None)
            if nxt is not None and nxt != cur and (
                nxt in occupied or nxt in cur_all or nxt in out.next
            ):
                if nxt in occupied:
                    out.blocked.add(nxt)
                    if cur is not None:
                        out.waiting[nxt] = cur
                if cur is not None:  # waits; an absent one appears later instead
                    out.next.add(cur)
                self.tracks[j].append(cur)
                continue
            self.ptr[j] += 1
            if nxt is not None:
                out.next.add(nxt)
                if cur is not None and nxt != cur:
                    out.moves.append((cur, nxt))
            self.tracks[j].append(nxt)
        return out


@dataclass
class _Fleet:
    """The AGVs of an execution, shared by both modes: the planned ones (in priority order),
    the parked ones (unplanned, standing at their starts), executed paths and arrival steps."""

    agents: list[Any]
    parked: list[Cell]
    paths: list[list[Cell]] = field(default_factory=list)
    finish: list[int] = field(default_factory=list)  # arrival at the last goal, -1 = not yet

    @classmethod
    def of(cls, result: FleetResult) -> _Fleet:
        agents = [a for a in result.agents if a.solved]
        parked = [_cell(a.spec.start) for a in result.agents
                  if not a.solved and result.failed_on_map]
        return cls(agents, parked)

    def horizon(self, obstacles: Sequence[Sequence[Cell | None]]) -> int:
        """The longest planned path or vehicle track."""
        return max([len(a.path) for a in self.agents] + [len(o) for o in obstacles] + [1])

    def step_limit(self, max_steps: int | None, obstacles: Sequence[Sequence[Cell | None]]) -> int:
        """``max_steps``, by default 4 x the horizon + 200."""
        return max_steps if max_steps is not None else 4 * self.horizon(obstacles) + 200

    def collisions(self, vehicles: MannedVehicles) -> int:
        """Collisions among the executed paths, the vehicles and the parked AGVs."""
        tracks: list[Sequence[Cell | None]] = [*self.paths, *vehicles.tracks]
        tracks += [[c] * len(self.paths[0]) if self.paths else [c] for c in self.parked]
        return count_collisions(tracks)

    def outcome(self, t: int, vehicles: MannedVehicles) -> dict[str, Any]:
        """The metrics both modes report first (counts, makespan, sums of costs)."""
        done = [f >= 0 for f in self.finish]
        exec_soc = metrics.sum_of_costs([f for f in self.finish if f >= 0])
        planned_soc = metrics.sum_of_costs([a.cost for a in self.agents])
        return {
            "completed": int(sum(done)),
            "n_agents": len(self.agents),
            "collisions": self.collisions(vehicles),
            "steps": t,
            "makespan": metrics.makespan(self.finish),
            "sum_of_costs": exec_soc,
            "planned_makespan": metrics.makespan([a.cost for a in self.agents]),
            "planned_sum_of_costs": planned_soc,
            "delay_cost": exec_soc - planned_soc if all(done) else None,
        }

    def unfinished(self) -> list[Any]:
        """Ids of the AGVs that did not reach their last goal."""
        return [a.spec.id for a, f in zip(self.agents, self.finish, strict=True) if f < 0]


def _visit_order(routes: list[tuple[list[Cell], list[int], list[int]]],
                 ) -> dict[tuple[int, int], tuple[int, int] | None]:
    """For every route node ``(AGV, k)`` the node planned to visit its cell just before it."""
    visits: dict[Cell, list[tuple[int, int, int]]] = {}
    for i, (cells, arr, _) in enumerate(routes):
        for k, c in enumerate(cells):
            visits.setdefault(c, []).append((arr[k], i, k))
    prev: dict[tuple[int, int], tuple[int, int] | None] = {}
    for lst in visits.values():
        lst.sort()
        for n, (_, i, k) in enumerate(lst):
            prev[(i, k)] = None if n == 0 else (lst[n - 1][1], lst[n - 1][2])
    return prev


def _service_times(agents: list[Any], routes: list[tuple[list[Cell], list[int], list[int]]],
                   ) -> list[list[int]]:
    """Service time at every route node (at the intermediate goals, 0 elsewhere)."""
    services = []
    for a, (cells, _, _) in zip(agents, routes, strict=True):
        s = [0] * len(cells)
        k = 0
        for goal, serv in zip(a.spec.goals[:-1], a.spec.services[:-1], strict=True):
            while k < len(cells) and cells[k] != tuple(goal):
                k += 1
            if k < len(cells):
                s[k] += serv
        services.append(s)
    return services


class _OrderRun:
    """State of one planned-order execution (``local="order"``, see the module docstring)."""

    def __init__(self, result: FleetResult, cfg: ExecutionConfig, seed: int,
                 obstacles: Sequence[Sequence[Cell | None]]) -> None:
        self.cfg = cfg
        self.rng = np.random.default_rng(seed)
        self.grid = result.instance.grid
        self.fleet = _Fleet.of(result)
        self.vehicles = MannedVehicles(obstacles)
        agents = self.fleet.agents
        self.routes = [_route(a.path) for a in agents]
        self.services = _service_times(agents, self.routes)
        self.prev = _visit_order(self.routes)
        n = len(agents)
        self.ptr = [0] * n
        self.arrived_at = [0] * n
        self.done = [len(r[0]) == 1 for r in self.routes]
        self.fleet.paths = [[r[0][0]] for r in self.routes]
        self.fleet.finish = [a.cost if self.done[i] else -1 for i, a in enumerate(agents)]
        self.side: list[Cell | None] = [None] * n  # where an AGV stands aside, off its route
        self.counts = Counter({"delays": 0, "others": 0, "obstacles": 0, "side_steps": 0})

    def busy(self) -> bool:
        return not all(self.done) or any(self.side) or self.vehicles.busy()

    def position(self, i: int) -> Cell:
        return self.side[i] or self.routes[i][0][self.ptr[i]]

    def candidates(self, t: int, pos: list[Cell], veh: VehicleStep,
                   ) -> tuple[dict[int, Cell], dict[int, int]]:
        """The moves the AGVs want (rule 1 and the vehicles' cells), and whom each follows."""
        want: dict[int, Cell] = {}
        dep_on: dict[int, int] = {}
        side_cells = {c for c in self.side if c is not None}
        for i, (cells, _, dep) in enumerate(self.routes):
            if self.done[i] or self.side[i] is not None:
                continue
            k = self.ptr[i]
            if t < dep[k] or t < self.arrived_at[i] + self.services[i][k]:
                continue
            target = cells[k + 1]
            p = self.prev[(i, k + 1)]
            if p is not None and p[0] != i:
                b, j = p
                if self.ptr[b] < j:
                    self.counts["others"] += 1
                    continue
                if self.ptr[b] == j:  # b is in the target cell now: follow it, if allowed
                    if self.cfg.margin > 0 or j == len(self.routes[b][0]) - 1:
                        self.counts["others"] += 1
                        continue
                    dep_on[i] = b
            if target in veh.now or target in veh.next or any(
                crosses(pos[i], target, u, v) for u, v in veh.moves
            ):
                self.counts["obstacles"] += 1
                continue
            if target in self.fleet.parked or target in side_cells:
                self.counts["others"] += 1
                continue
            if self.cfg.delay_prob > 0 and self.rng.random() < self.cfg.delay_prob:
                self.counts["delays"] += 1
                continue
            want[i] = target
        return want, dep_on

    def asides(self, pos: list[Cell], moving: set[int], want: dict[int, Cell],
               veh: VehicleStep) -> dict[int, Cell]:
        """Rule 3: step aside for a manned vehicle that waits for this AGV, come back after."""
        after = {i: (want[i] if i in moving else pos[i]) for i in range(len(pos))}
        taken = set(after.values()) | set(self.fleet.parked)
        danger = veh.now | veh.next | veh.ahead
        moves = [(pos[i], want[i]) for i in moving] + veh.moves
        aside: dict[int, Cell] = {}
        for i in range(len(pos)):
            if i in moving:
                continue
            home = self.routes[i][0][self.ptr[i]]
            if pos[i] in veh.blocked:
                for x, y, _ in self.grid.neighbors(*pos[i]):
                    if _safe(pos[i], (x, y), taken, danger, moves):
                        aside[i] = (x, y)
                        break
            elif self.side[i] is not None and _safe(pos[i], home, taken, danger, moves):
                aside[i] = home
            if i in aside:
                taken.discard(pos[i])
                taken.add(aside[i])
                moves.append((pos[i], aside[i]))
        return aside

    def apply(self, t: int, moving: set[int], aside: dict[int, Cell]) -> None:
        for i in moving:
            self.ptr[i] += 1
            self.arrived_at[i] = t + 1
            if self.ptr[i] == len(self.routes[i][0]) - 1:
                self.done[i] = True
                self.fleet.finish[i] = t + 1
        for i, c in aside.items():
            back = c == self.routes[i][0][self.ptr[i]]
            self.side[i] = None if back else c
            self.counts["side_steps"] += not back
        for i in range(len(self.fleet.agents)):
            self.fleet.paths[i].append(self.position(i))


def _resolve(want: dict[int, Cell], dep_on: dict[int, int], pos: list[Cell]) -> set[int]:
    """Rule 2: an AGV following another needs that one to move too; no swaps, no crossings."""
    moving = set(want)
    changed = True
    while changed:
        changed = False
        for i in sorted(moving):
            lead = dep_on.get(i)
            if lead is not None and lead not in moving:
                moving.discard(i)
                changed = True
        granted: list[int] = []
        for i in sorted(moving):
            bad = any(
                crosses(pos[i], want[i], pos[j], want[j])
                or (want[j] == pos[i] and want[i] == pos[j])
                for j in granted
            )
            if bad:
                moving.discard(i)
                changed = True
                break
            granted.append(i)
    return moving


def _execute_order(
    result: FleetResult,
    cfg: ExecutionConfig,
    *,
    seed: int,
    obstacles: Sequence[Sequence[Cell | None]],
) -> Execution:
    """The planned-order executor (``local="order"``, see the module docstring)."""
    run = _OrderRun(result, cfg, seed, obstacles)
    fleet = run.fleet
    horizon = fleet.horizon(obstacles)
    limit = fleet.step_limit(cfg.max_steps, obstacles)
    t = stalled = 0
    while t < limit and run.busy():
        pos = [run.position(i) for i in range(len(fleet.agents))]
        veh = run.vehicles.step(set(pos) | set(fleet.parked))
        want, dep_on = run.candidates(t, pos, veh)
        moving = _resolve(want, dep_on, pos)
        aside = run.asides(pos, moving, want, veh)
        run.apply(t, moving, aside)
        stalled = 0 if moving or want or aside else stalled + 1
        t += 1
        if stalled > horizon + 50:
            break
    m = fleet.outcome(t, run.vehicles)
    m.update({
        "injected_delays": run.counts["delays"],
        "waits_for_other_agvs": run.counts["others"],
        "waits_for_obstacles": run.counts["obstacles"],
        "side_steps": run.counts["side_steps"],
        "delay_prob": cfg.delay_prob,
        "deadlock": not all(run.done),
        "status": _outcome(all(run.done), t >= limit).value,
        "local": "order",
        "unfinished": [fleet.agents[i].spec.id for i in range(len(fleet.agents))
                       if not run.done[i]],
    })
    return Execution(fleet.paths, run.vehicles.tracks, m)


# ===================================================================================== window
def _legs(a) -> tuple[list[list[Cell]], list[int]]:
    """Split a timed multi-goal path into legs (timed cells from a departure up to the next
    goal's arrival) and the service times at the end of each leg."""
    path = [tuple(c) for c in a.path]
    legs: list[list[Cell]] = []
    services: list[int] = []
    begin = 0
    arrivals = a.arrivals or [len(path) - 1]
    for k, arr in enumerate(arrivals):
        legs.append(path[min(begin, arr) : arr + 1])  # a goal may repeat at one arrival
        s = int(a.spec.services[k]) if k < len(arrivals) - 1 and k < len(a.spec.services) else 0
        services.append(s)
        begin = arr + s
    return legs, services


def _make_replanner(grid, goal_of, planner: str, rng):
    """Global re-planner of SPEC 7.3 item 2 to the current leg's goal (A* for speed by default,
    else a registered planner); cells held by moving obstacles are closed."""
    def replan(cell: Cell, blocked: set[Cell]) -> list[Cell] | None:
        g2 = HeldCellsGrid(grid, blocked)
        goal = goal_of()
        if planner == "astar":  # the option value "astar": no draw from the run's generator
            return astar(g2, cell, goal)[0]
        return global_plan(g2, cell, goal, planner, None, int(rng.integers(0, 2**31 - 1)))

    return replan


def _aside_cell(grid, pos: Cell, vehicle: Cell, taken: set[Cell], route: list[Cell]):
    """A free neighbour out of the line of a vehicle waiting in front of the AGV."""
    d = (pos[0] - vehicle[0], pos[1] - vehicle[1])
    ahead = (pos[0] + d[0], pos[1] + d[1])
    target = route[1] if len(route) > 1 else pos
    best = None
    for x, y, _ in grid.neighbors(*pos):
        c = (x, y)
        if c in taken or c == vehicle:
            continue
        key = (c == ahead, max(abs(x - target[0]), abs(y - target[1])), c)
        if best is None or key < best[0]:
            best = (key, c)
    return None if best is None else best[1]


def _yield_route(grid, start: Cell, keep_clear: set[Cell], others: set[Cell], goal: Cell,
                 radius: int) -> list[Cell] | None:
    """[R] Where a yielding AGV goes: the nearest cell off ``keep_clear`` (the asking AGV's
    route) by a path through free cells nobody holds now, a pause of ``2 radius`` steps there,
    then the shortest way back to its goal. ``None`` if no such cell is within ``4 radius``."""
    from collections import deque

    prev: dict[Cell, Cell | None] = {start: None}
    q = deque([(start, 0)])
    found = None
    while q:
        c, d = q.popleft()
        if c not in keep_clear:
            found = c
            break
        if d >= 4 * radius:
            continue
        for x, y, _ in grid.neighbors(*c):
            nb = (x, y)
            if nb not in prev and nb not in others:
                prev[nb] = c
                q.append((nb, d + 1))
    if found is None:
        return None
    out = [found]
    while (step := prev[out[-1]]) is not None:
        out.append(step)
    out.reverse()
    back = astar(grid, found, goal)[0] or [found]
    return out + [found] * (2 * radius) + list(back[1:])


class _WindowRun:
    """State of one scroll-window execution (``local="window"``, see :func:`_execute_window`)."""

    def __init__(self, result: FleetResult, cfg: ExecutionConfig, seed: int,
                 obstacles: Sequence[Sequence[Cell | None]]) -> None:
        self.cfg = cfg
        self.rng = np.random.default_rng(seed)
        self.grid = result.instance.grid
        self.fleet = fleet = _Fleet.of(result)
        self.vehicles = MannedVehicles(obstacles)
        agents = fleet.agents
        n = self.n = len(agents)
        self.keys = [f"agv:{a.spec.id}" for a in agents]
        self.index_of = {k: i for i, k in enumerate(self.keys)}
        split = [_legs(a) for a in agents]
        self.legs = [lg for lg, _ in split]
        self.services = [sv for _, sv in split]
        self.leg = [0] * n
        self.due = [a.arrivals or [len(a.path) - 1] for a in agents]  # planned leg arrivals
        self.route = [list(self.legs[i][0]) for i in range(n)]
        self.pos = [self.route[i][0] for i in range(n)]
        self.hold = [0] * n
        fleet.finish = [-1] * n
        self.arrivals: list[list[int]] = [[] for _ in range(n)]
        # the safety commit keeps the AGVs apart: no protective field around them (issue 12)
        window = cfg.window.model_copy(update={"safety_field": False})
        self.windows = [
            ScrollWindow(self.grid, self.leg_goal(i), window, rng=self.rng,
                         replan=_make_replanner(self.grid, lambda i=i: self.leg_goal(i),
                                                cfg.replan, self.rng))
            for i in range(n)]
        # before t = 0 every AGV stood at its start: prime the windows (velocity 0 is known)
        start_view = dict(zip(self.keys, self.pos, strict=True))
        start_view.update({f"parked:{k}": c for k, c in enumerate(fleet.parked)})
        for i, w in enumerate(self.windows):
            w.sense(-1, self.pos[i], {k: c for k, c in start_view.items() if k != self.keys[i]})
        for i in range(n):
            if self.arrived(i) and self.leg[i] == len(self.legs[i]) - 1:
                fleet.finish[i] = 0
        fleet.paths = [[self.pos[i]] for i in range(n)]
        self.events: list[dict[str, Any]] = []
        self.counts = Counter({"delays": 0, "safety_waits": 0, "vehicle_asides": 0,
                               "yields": 0})
        self.waiting: dict[Cell, Cell] = {}  # last step's vehicles waiting in front of AGVs
        self.asks: dict[int, list[tuple[int, set[Cell]]]] = {}
        self.met: dict[tuple[int, int], list[int]] = {}  # (AGV, parked AGV met) -> times
        self.stuck = [0] * n  # consecutive steps an AGV's window decided to stay

    def leg_goal(self, i: int) -> Cell:
        return self.legs[i][self.leg[i]][-1]

    def arrived(self, i: int) -> bool:
        return self.pos[i] == self.leg_goal(i) and all(c == self.pos[i] for c in self.route[i])

    def busy(self) -> bool:
        return (any(self.fleet.finish[i] < 0 or self.hold[i] > 0 for i in range(self.n))
                or self.vehicles.busy())

    def event(self, t: int, kind: str, i: int, detail: dict[str, Any]) -> None:
        self.events.append({"t": t, "kind": kind, "agv": self.fleet.agents[i].spec.id,
                            "detail": detail})

    def step(self, t: int) -> bool:
        """One step of every AGV and vehicle; whether anything progressed."""
        fleet, pos = self.fleet, self.pos
        occupied = set(pos) | set(fleet.parked)
        veh_waiting = self.waiting
        veh_now = self.vehicles.cells()
        veh = self.vehicles.step(occupied)
        self.waiting = veh.waiting
        view: dict[str, Cell | None] = dict(zip(self.keys, pos, strict=True))
        view.update({f"parked:{k}": c for k, c in enumerate(fleet.parked)})
        view.update({f"mv:{j}": c for j, c in enumerate(veh_now)})
        # every AGV's window decides, in the fixed priority order
        requests, self.asks = self.asks, {}
        want = list(pos)
        new_route = [list(r) for r in self.route]
        planned_wait = [False] * self.n
        progress = False
        veh_cells = {c for c in veh_now if c is not None}
        for i in range(self.n):
            decided = self.decide(t, i, view, veh_waiting, occupied | veh.next | veh_cells,
                                  requests)
            if decided is None:
                progress = True
                continue
            want[i], new_route[i], planned_wait[i] = decided
        # the safety check: commit the moves so that none can collide
        committed = _safety_commit(pos, want, set(fleet.parked) | veh.next, veh.moves,
                                   veh_cells, self.cfg.margin)
        for i in range(self.n):
            if not committed[i]:
                self.counts["safety_waits"] += 1
                self.event(t, "wait", i, {"reason": "safety check",
                                          "move": [list(pos[i]), list(want[i])]})
                new_route[i] = [pos[i]] + new_route[i]
                want[i] = pos[i]
        progress = self.apply(t, want, new_route, planned_wait) or progress
        return progress or bool(veh.moves)

    def decide(self, t: int, i: int, view: dict[str, Cell | None],
               veh_waiting: dict[Cell, Cell], taken: set[Cell],
               requests: dict[int, list[tuple[int, set[Cell]]]],
               ) -> tuple[Cell, list[Cell], bool] | None:
        """AGV ``i``'s move, new route and whether it waits as planned (``None``: held by a
        service or a delay, route unchanged)."""
        pos, route, w = self.pos, self.route, self.windows[i]
        others = {k: c for k, c in view.items() if k != self.keys[i]}
        if self.hold[i] > 0:  # service at a goal
            w.sense(t, pos[i], others)
            return None
        at_rest = self.fleet.finish[i] >= 0 and pos[i] == self.leg_goal(i)
        if not at_rest and self.cfg.delay_prob > 0 and self.rng.random() < self.cfg.delay_prob:
            w.sense(t, pos[i], others)  # stalls for a step (route unchanged)
            self.counts["delays"] += 1
            return None
        w.goal = self.leg_goal(i)
        # the timetable: a late AGV does not make up a planned wait it is already late for
        late = t + len(route[i]) - 1 - self.due[i][self.leg[i]]
        while late > 0 and len(route[i]) > 2 and route[i][1] == route[i][0]:
            route[i] = route[i][1:]
            late -= 1
        dec = w.decide(t, pos[i], route[i], others)
        nxt = dec.next_cell
        if nxt != pos[i] and not self.grid.move_legal(pos[i], nxt):  # pragma: no cover
            raise RuntimeError(f"illegal move {pos[i]} -> {nxt} at t={t} ({dec.label})")
        for ev in dec.events:
            self.events.append({**ev, "agv": self.fleet.agents[i].spec.id})
        r = list(dec.route) if dec.route else [nxt]
        if r[0] != nxt:
            r = [nxt] + r
        if nxt == pos[i] and pos[i] in veh_waiting:
            # a manned vehicle waits for this AGV: step out of its way (SPEC 7.3 last resort)
            c = _aside_cell(self.grid, pos[i], veh_waiting[pos[i]], taken, r)
            if c is not None:
                nxt, r = c, [c] + r
                self.counts["vehicle_asides"] += 1
                self.event(t, "step_aside", i, {"reason": "manned vehicle waiting",
                                                "vehicle": list(veh_waiting[pos[i]]),
                                                "to": list(c)})
        nxt, r = self.maybe_yield(t, i, nxt, r, at_rest, view, requests)
        self.note_blockers(t, i, nxt, r, dec.events)
        return nxt, r, dec.label == "continue" and nxt == pos[i] and len(route[i]) > 1

    def maybe_yield(self, t: int, i: int, nxt: Cell, r: list[Cell], at_rest: bool,
                    view: dict[str, Cell | None],
                    requests: dict[int, list[tuple[int, set[Cell]]]]) -> tuple[Cell, list[Cell]]:
        """[R] Clear the route of a blocked AGV of higher priority (or of any AGV, when this
        one is parked at its goal) that asked for it."""
        asker, clear = min(requests.get(i, []), default=(None, set()))
        if asker is None or self.hold[i] != 0 or not (at_rest or asker < i):
            return nxt, r
        pos = self.pos
        y = _yield_route(self.grid, pos[i], clear | set(self.route[asker]) | {pos[asker]},
                         cast("set[Cell]", set(view.values()) - {pos[i], None}),
                         self.leg_goal(i), self.cfg.window.radius)
        if y is None:
            return nxt, r
        self.counts["yields"] += 1
        self.event(t, "step_aside", i, {"reason": "yield", "to": list(y[1]),
                                        "for": self.fleet.agents[asker].spec.id})
        return y[1], y[1:]

    def note_blockers(self, t: int, i: int, nxt: Cell, r: list[Cell],
                      events: list[dict[str, Any]]) -> None:
        """[R] Ask an AGV to clear the way when the window finds no way past it."""
        self.stuck[i] = self.stuck[i] + 1 if nxt == self.pos[i] and events else 0
        blocker = None
        for ev in events:
            b = self.index_of.get(ev["detail"].get("obstacle"))
            if b is None:
                continue
            still = ev["detail"].get("class") == "stationary"
            if still and self.fleet.finish[b] >= 0:  # met an AGV parked at its goal
                self.met[(i, b)] = [x for x in self.met.get((i, b), []) if x > t - 30] + [t]
            if (ev["detail"].get("global_replan") == "no path"
                    or (self.stuck[i] >= 2 and still) or len(self.met.get((i, b), [])) >= 2):
                blocker = b
        if blocker is not None:
            self.asks.setdefault(blocker, []).append((i, set(self.route[i]) | set(r)))

    def apply(self, t: int, want: list[Cell], new_route: list[list[Cell]],
              planned_wait: list[bool]) -> bool:
        """Move the AGVs, advance legs and services; whether one moved or waited as planned."""
        progress = False
        finish = self.fleet.finish
        for i in range(self.n):
            if want[i] != self.pos[i] or planned_wait[i]:
                progress = True
            self.pos[i] = want[i]
            self.route[i] = new_route[i]
            self.fleet.paths[i].append(self.pos[i])
            if self.hold[i] > 0:
                self.hold[i] -= 1
                if self.hold[i] == 0:
                    self.leg[i] += 1
                    self.route[i] = list(self.legs[i][self.leg[i]])
                continue
            last = self.leg[i] == len(self.legs[i]) - 1
            if self.arrived(i):
                if not last:
                    self.arrivals[i].append(t + 1)
                    if self.services[i][self.leg[i]] > 0:
                        self.hold[i] = self.services[i][self.leg[i]]
                    else:
                        self.leg[i] += 1
                        self.route[i] = list(self.legs[i][self.leg[i]])
                elif finish[i] < 0:
                    finish[i] = t + 1
            elif last and finish[i] >= 0 and self.pos[i] != self.leg_goal(i):
                finish[i] = -1  # stepped off its parking cell; it returns
        return progress


def _execute_window(
    result: FleetResult,
    cfg: ExecutionConfig,
    *,
    seed: int,
    obstacles: Sequence[Sequence[Cell | None]],
) -> Execution:
    """Scroll-window execution (``local="window"``, SPEC 7.1-7.3 and 8.3 last bullet).

    * **Timed path.** Every AGV follows its timed path leg by leg (a leg ends at a goal, where
      the AGV is held for the goal's service time). A late AGV skips the planned waits it is
      already late for (it leaves no cell earlier than planned while on time).
    * **Window.** Its own :class:`~agvplan.dynamic.window.ScrollWindow` senses the other AGVs,
      the parked (unplanned) AGVs and the manned vehicles inside its radius by their current
      cells only (velocities from successive sightings; before ``t = 0`` everybody stood still)
      and acts exactly as for a single AGV: side wait, PSO local re-plan, block-and-bypass,
      global re-plan (A* by default, SPEC 7.3's option), wait or step aside.
    * **Order and safety.** The AGVs decide one after the other in a fixed priority order (the
      fleet's, first AGV first); a final safety check (:func:`_safety_commit`) commits the
      moves so that no vertex, swap or crossing collision is possible; a rejected mover waits,
      which is always safe (nobody may enter a cell whose occupant has not committed to leave
      it, and vehicles wait for AGVs in front of them).
    * **[R] Courtesy rules** (beyond SPEC 7, needed by fleets): an AGV in front of a waiting
      manned vehicle steps out of its line; an AGV whose window finds no way past another AGV
      (re-plan without a path, two blocked steps behind a stationary one, or the same parked AGV
      met twice within 30 steps) asks it to clear the route, and the asked AGV yields if it is
      parked at its goal or has a lower priority (:func:`_yield_route`).
    * **Deadlock.** The run stops after ``max_steps`` or ``stall_limit`` steps without
      progress; the AGVs not at their goals are reported in ``metrics["unfinished"]``.
    """
    run = _WindowRun(result, cfg, seed, obstacles)
    fleet = run.fleet
    horizon = fleet.horizon(obstacles)
    limit = fleet.step_limit(cfg.max_steps, obstacles)
    stall_max = (cfg.stall_limit if cfg.stall_limit is not None
                 else 4 * cfg.window.radius + 2 * horizon // 3 + 20)
    t = stalled = 0
    while t < limit and run.busy():
        stalled = 0 if run.step(t) else stalled + 1
        t += 1
        if stalled > stall_max:
            break
    for p in fleet.paths:
        if len(p) < t + 1:  # pragma: no cover - every AGV appends once per step
            p += [p[-1]] * (t + 1 - len(p))
    done = [f >= 0 for f in fleet.finish]
    planned_ms = metrics.makespan([a.cost for a in fleet.agents])
    m = fleet.outcome(t, run.vehicles)
    m.update({
        "makespan_delay": metrics.makespan(fleet.finish) - planned_ms if all(done) else None,
        "injected_delays": run.counts["delays"],
        "events": {k: sum(1 for e in run.events if e["kind"] == k) for k in EVENT_KINDS
                   if k not in FIELD_EVENT_KINDS},  # the windows keep no protective field
        "safety_waits": run.counts["safety_waits"],
        "vehicle_step_asides": run.counts["vehicle_asides"],
        "yields": run.counts["yields"],
        "delay_prob": cfg.delay_prob,
        "deadlock": not all(done),
        "status": _outcome(all(done), t >= limit).value,
        "unfinished": fleet.unfinished(),
        "local": "window",
        "executed_moves": sum(sum(1 for a, b in zip(p, p[1:], strict=False) if a != b)
                              for p in fleet.paths),
        "planned_moves": sum(a.moves for a in fleet.agents),
    })
    return Execution(fleet.paths, run.vehicles.tracks, m, run.events,
                     [run.arrivals[i] + [fleet.finish[i]] for i in range(run.n)])


def _safety_commit(pos: list[Cell], want: list[Cell], fixed: set[Cell],
                   fixed_moves: list[tuple[Cell, Cell]], veh_cells: set[Cell],
                   margin: int) -> list[bool]:
    """The final safety check of one step: which wanted moves may be committed.

    Waits are committed first. A move may then enter a cell that is free now, or (margin 0:
    following) one whose occupant has committed to leave it, not towards the mover (no swap);
    never a cell committed for the next step (``fixed``: parked AGVs, vehicles' next cells) or
    a vehicle's cell, never crossing a committed diagonal. Movers that form a rotation of >= 3
    are committed together (margin 0). Every uncommitted AGV waits, which cannot collide: no
    move enters a cell whose occupant has not committed to leave it.
    """
    n = len(pos)
    committed = [want[i] == pos[i] for i in range(n)]
    after = {pos[i] for i in range(n) if committed[i]} | fixed
    moves = list(fixed_moves)
    occupant = {pos[i]: i for i in range(n)}

    def can_enter(i: int, cycle: bool = False) -> bool:
        a, c = pos[i], want[i]
        if c in after or c in veh_cells:
            return False
        if any(crosses(a, c, u, v) or (u, v) == (c, a) for u, v in moves):
            return False
        j = occupant.get(c)
        if j is None or cycle:
            return True
        return margin == 0 and committed[j] and want[j] != c and want[j] != a

    def commit(i: int) -> None:
        committed[i] = True
        after.add(want[i])
        moves.append((pos[i], want[i]))

    changed = True
    while changed:
        changed = False
        for i in range(n):
            if not committed[i] and can_enter(i):
                commit(i)
                changed = True
        if changed or margin > 0:
            continue
        for cyc in _rotations(pos, want, committed, occupant):
            if all(can_enter(i, cycle=True) for i in cyc) and not any(
                    crosses(pos[a], want[a], pos[b], want[b]) for a in cyc for b in cyc if a < b):
                for i in cyc:
                    commit(i)
                changed = True
                break
    return committed


def _rotations(pos, want, committed, occupant) -> list[list[int]]:
    """Cycles of >= 3 uncommitted AGVs, each wanting the next one's cell."""
    out = []
    used: set[int] = set()
    for s in range(len(pos)):
        if committed[s] or s in used:
            continue
        cyc, seen = [s], {s}
        j = occupant.get(want[s])
        while j is not None and not committed[j] and j not in seen and want[j] != pos[j]:
            cyc.append(j)
            seen.add(j)
            j = occupant.get(want[j])
        if j == s and len(cyc) >= 3:
            out.append(cyc)
            used |= seen
    return out


def execute_schedule(
    result: FleetResult,
    config: ExecutionConfig | None = None,
    *,
    seed: int = 0,
    obstacles: Sequence[Sequence[Cell | None]] = (),
    **options: Any,
) -> Execution:
    """Run ``result``'s schedule with random delays and manned vehicles (issue 5, point 5).

    Parameters
    ----------
    config : ExecutionConfig, optional
        Mode (``local``: ``"order"`` keeps the schedule's order of cell visits, ``"window"``
        lets every AGV run its scroll window against the others, SPEC 7, 8.3), ``delay_prob``,
        ``margin``, ``max_steps``, ``replan``, ``stall_limit`` and the ``window`` settings.
        ``**options`` override single fields (``local="window"``); the window's own fields
        (``radius=4``) are accepted too.
    seed : int
        Seed of the run's one generator (delays, PSO, re-planning).
    obstacles : list of timed paths
        Manned vehicles; each follows its path (``None`` = not on the map yet), waits while an
        AGV or another vehicle blocks its next cell, and disappears after its last cell.

    Returns
    -------
    Execution
        Paths, obstacle tracks and metrics; ``metrics["status"]`` is ``solved`` (every AGV
        finished), ``deadlock`` (the run stalled) or ``timeout`` (the step limit came first).
    """
    win = {k: options.pop(k) for k in list(options) if k in _WINDOW_FIELDS}
    cfg = build_options(ExecutionConfig, "execution", config, options)
    if win:
        cfg = cfg.model_copy(update={"window": build_options(WindowConfig, "window",
                                                             cfg.window, win)})
    if cfg.local == "order":
        return _execute_order(result, cfg, seed=seed, obstacles=obstacles)
    return _execute_window(result, cfg, seed=seed, obstacles=obstacles)
