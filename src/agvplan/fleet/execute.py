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
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from agvplan.conflicts import crosses, is_diagonal, other_diagonal
from agvplan.errors import InputError
from agvplan.fleet.schedule import FleetResult
from agvplan.planners.astar import astar

__all__ = ["Execution", "execute_schedule", "count_collisions"]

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


def _execute_order(
    result: FleetResult,
    *,
    delay_prob: float,
    seed: int,
    obstacles: Sequence[Sequence[Cell | None]],
    margin: int,
    max_steps: int | None,
) -> Execution:
    """The planned-order executor (``local="order"``, see the module docstring)."""
    rng = np.random.default_rng(seed)
    agents = [a for a in result.agents if a.solved]
    parked = [_cell(a.spec.start) for a in result.agents
              if not a.solved and result.failed_on_map]
    routes = [_route(a.path) for a in agents]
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
    # planned order of visits per cell
    visits: dict[Cell, list[tuple[int, int, int]]] = {}
    for i, (cells, arr, _) in enumerate(routes):
        for k, c in enumerate(cells):
            visits.setdefault(c, []).append((arr[k], i, k))
    prev: dict[tuple[int, int], tuple[int, int] | None] = {}
    for lst in visits.values():
        lst.sort()
        for n, (_, i, k) in enumerate(lst):
            prev[(i, k)] = None if n == 0 else (lst[n - 1][1], lst[n - 1][2])
    ptr = [0] * len(agents)
    arrived_at = [0] * len(agents)
    done = [len(r[0]) == 1 for r in routes]
    paths = [[r[0][0]] for r in routes]
    obs_ptr = [0] * len(obstacles)
    obs_tracks: list[list[Cell | None]] = [
        [_cell(o[0]) if o and o[0] is not None else None] for o in obstacles
    ]
    planned_soc = sum(a.cost for a in agents)
    horizon = max([len(a.path) for a in agents] + [len(o) for o in obstacles] + [1])
    limit = max_steps if max_steps is not None else 4 * horizon + 200
    delays = waits_for_others = waits_for_obstacles = 0
    finish = [a.cost if done[i] else -1 for i, a in enumerate(agents)]
    grid = result.instance.grid
    side: list[Cell | None] = [None] * len(agents)  # where an AGV stands aside, off its route
    side_steps = 0
    t = 0
    stalled = 0
    def busy() -> bool:
        return not all(done) or any(side) or any(
            obs_ptr[j] < len(o) for j, o in enumerate(obstacles)
        )

    while t < limit and busy():
        pos = [side[i] or routes[i][0][ptr[i]] for i in range(len(agents))]
        occupied = set(pos) | set(parked)
        side_cells = {c for c in side if c is not None}
        mv_blocked: set[Cell] = set()  # AGV cells a manned vehicle waits for
        mv_ahead: set[Cell] = set()  # the next cells of every vehicle on the map
        # 1. moving obstacles: advance unless an AGV stands in the next cell
        now_obs: set[Cell] = set()
        next_obs: set[Cell] = set()
        obs_moves: list[tuple[Cell, Cell]] = []
        obs_now = {_cell(c) for j, o in enumerate(obstacles) if obs_ptr[j] < len(o)
                   for c in (o[obs_ptr[j]],) if c is not None}
        for j, o in enumerate(obstacles):
            if obs_ptr[j] >= len(o):
                obs_tracks[j].append(None)
                continue
            cur = _opt_cell(o[obs_ptr[j]])
            if obs_ptr[j] + 1 >= len(o):
                obs_ptr[j] += 1  # leaves the scene after its last cell
                obs_tracks[j].append(None)
                if cur is not None:
                    now_obs.add(cur)
                continue
            nxt = _opt_cell(o[obs_ptr[j] + 1])
            if cur is not None:
                now_obs.add(cur)
            if cur is not None:
                mv_ahead.update(
                    _cell(c) for c in o[obs_ptr[j] : obs_ptr[j] + 4] if c is not None
                )
            if nxt is not None and nxt != cur and (
                nxt in occupied or nxt in obs_now or nxt in next_obs
            ):
                if nxt in occupied:
                    mv_blocked.add(nxt)
                if cur is not None:  # waits; an absent one appears later instead
                    next_obs.add(cur)
                obs_tracks[j].append(cur)
                continue
            obs_ptr[j] += 1
            if nxt is not None:
                next_obs.add(nxt)
                if cur is not None and nxt != cur:
                    obs_moves.append((cur, nxt))
            obs_tracks[j].append(nxt)
        # 2. AGV candidates
        want: dict[int, Cell] = {}
        dep_on: dict[int, int] = {}
        for i, (cells, _, dep) in enumerate(routes):
            if done[i] or side[i] is not None:
                continue
            k = ptr[i]
            if t < dep[k] or t < arrived_at[i] + services[i][k]:
                continue
            target = cells[k + 1]
            p = prev[(i, k + 1)]
            if p is not None and p[0] != i:
                b, j = p
                if ptr[b] < j:
                    waits_for_others += 1
                    continue
                if ptr[b] == j:  # b is in the target cell now: follow it, if allowed
                    if margin > 0 or j == len(routes[b][0]) - 1:
                        waits_for_others += 1
                        continue
                    dep_on[i] = b
            if target in now_obs or target in next_obs or any(
                crosses(pos[i], target, u, v) for u, v in obs_moves
            ):
                waits_for_obstacles += 1
                continue
            if target in parked or target in side_cells:
                waits_for_others += 1
                continue
            if delay_prob > 0 and rng.random() < delay_prob:
                delays += 1
                continue
            want[i] = target
        # 3. resolve: an AGV following another needs that one to move too; no crossings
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
        # 4. step aside for a manned vehicle that waits for this AGV, and come back after
        after = {i: (want[i] if i in moving else pos[i]) for i in range(len(agents))}
        taken = set(after.values()) | set(parked)
        danger = now_obs | next_obs | mv_ahead
        moves = [(pos[i], want[i]) for i in moving] + obs_moves

        aside: dict[int, Cell] = {}
        for i in range(len(agents)):
            if i in moving:
                continue
            if pos[i] in mv_blocked:
                for x, y, _ in grid.neighbors(*pos[i]):
                    if _safe(pos[i], (x, y), taken, danger, moves):
                        aside[i] = (x, y)
                        break
            elif side[i] is not None and _safe(pos[i], routes[i][0][ptr[i]], taken, danger, moves):
                aside[i] = routes[i][0][ptr[i]]
            if i in aside:
                taken.discard(pos[i])
                taken.add(aside[i])
                moves.append((pos[i], aside[i]))
        # 5. apply
        for i in moving:
            ptr[i] += 1
            arrived_at[i] = t + 1
            if ptr[i] == len(routes[i][0]) - 1:
                done[i] = True
                finish[i] = t + 1
        for i, c in aside.items():
            back = c == routes[i][0][ptr[i]]
            side[i] = None if back else c
            side_steps += not back
        for i in range(len(agents)):
            paths[i].append(side[i] or routes[i][0][ptr[i]])
        stalled = 0 if moving or want or aside else stalled + 1
        t += 1
        if stalled > horizon + 50:
            break
    exec_soc = sum(f for f in finish if f >= 0)
    all_tracks: list[Sequence[Cell | None]] = [*paths, *obs_tracks]
    all_tracks += [[c] * len(paths[0]) if paths else [c] for c in parked]
    m = {
        "completed": int(sum(done)),
        "n_agents": len(agents),
        "collisions": count_collisions(all_tracks),
        "steps": t,
        "makespan": max(finish, default=0),
        "sum_of_costs": exec_soc,
        "planned_makespan": max((a.cost for a in agents), default=0),
        "planned_sum_of_costs": planned_soc,
        "delay_cost": exec_soc - planned_soc if all(done) else None,
        "injected_delays": delays,
        "waits_for_other_agvs": waits_for_others,
        "waits_for_obstacles": waits_for_obstacles,
        "side_steps": side_steps,
        "delay_prob": delay_prob,
        "deadlock": not all(done),
        "local": "order",
        "unfinished": [agents[i].spec.id for i in range(len(agents)) if not done[i]],
    }
    return Execution(paths, obs_tracks, m)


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


def _move_vehicles(obstacles, ptr, occupied: set[Cell], tracks, blocked_by: dict):
    """Advance the manned vehicles one step (they wait while their next cell is occupied).

    Returns their cells now, their cells next step and their moves; ``blocked_by`` receives
    ``occupied cell -> vehicle cell`` for every vehicle waiting in front of an AGV.
    """
    now: set[Cell] = set()
    nxt_cells: set[Cell] = set()
    moves: list[tuple[Cell, Cell]] = []
    cur_all = {_cell(c) for j, o in enumerate(obstacles) if ptr[j] < len(o)
               for c in (o[ptr[j]],) if c is not None}
    for j, o in enumerate(obstacles):
        if ptr[j] >= len(o):
            tracks[j].append(None)
            continue
        cur = _opt_cell(o[ptr[j]])
        if cur is not None:
            now.add(cur)
        if ptr[j] + 1 >= len(o):
            ptr[j] += 1  # leaves the scene after its last cell
            tracks[j].append(None)
            continue
        nxt = _opt_cell(o[ptr[j] + 1])
        if nxt is not None and nxt != cur and (
            nxt in occupied or nxt in cur_all or nxt in nxt_cells
        ):
            if nxt in occupied and cur is not None:
                blocked_by[nxt] = cur
            if cur is not None:  # waits; an absent one appears later instead
                nxt_cells.add(cur)
            tracks[j].append(cur)
            continue
        ptr[j] += 1
        if nxt is not None:
            nxt_cells.add(nxt)
            if cur is not None and nxt != cur:
                moves.append((cur, nxt))
        tracks[j].append(nxt)
    return now, nxt_cells, moves


def _make_replanner(grid, goal_of, planner: str, rng):
    """Global re-planner of SPEC 7.3 item 2 to the current leg's goal (A* for speed by default,
    else a registered planner); cells held by moving obstacles are closed."""
    from agvplan.dynamic.simulate import HeldCellsGrid, global_plan

    def replan(cell: Cell, blocked: set[Cell]) -> list[Cell] | None:
        g2 = HeldCellsGrid(grid, blocked)
        goal = goal_of()
        if planner == "astar":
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


def _execute_window(
    result: FleetResult,
    *,
    delay_prob: float,
    seed: int,
    obstacles: Sequence[Sequence[Cell | None]],
    margin: int,
    max_steps: int | None,
    radius: int,
    replan: str,
    stall_limit: int | None,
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
    from agvplan.dynamic.window import EVENT_KINDS, FIELD_EVENT_KINDS, ScrollWindow

    rng = np.random.default_rng(seed)
    grid = result.instance.grid
    agents = [a for a in result.agents if a.solved]
    n = len(agents)
    parked = [_cell(a.spec.start) for a in result.agents
              if not a.solved and result.failed_on_map]
    keys = [f"agv:{a.spec.id}" for a in agents]
    legs, services = zip(*[_legs(a) for a in agents], strict=True) if agents else ((), ())
    leg = [0] * n
    due = [a.arrivals or [len(a.path) - 1] for a in agents]  # planned arrival of each leg
    route = [list(legs[i][0]) for i in range(n)]
    pos = [route[i][0] for i in range(n)]
    hold = [0] * n
    finish = [-1] * n
    arrivals: list[list[int]] = [[] for _ in range(n)]

    def leg_goal(i: int) -> Cell:
        return legs[i][leg[i]][-1]

    windows = []
    for i in range(n):
        # the fleet's own safety commit keeps AGVs apart; no protective field around them
        w = ScrollWindow(grid, leg_goal(i), radius=radius, rng=rng, safety_field=False,
                         replan=_make_replanner(grid, lambda i=i: leg_goal(i), replan, rng))
        windows.append(w)
    # before t = 0 every AGV stood at its start: prime the windows (velocity 0 is known)
    start_view = {k: c for k, c in zip(keys, pos, strict=True)}
    start_view.update({f"parked:{k}": c for k, c in enumerate(parked)})
    for i, w in enumerate(windows):
        w.sense(-1, pos[i], {k: c for k, c in start_view.items() if k != keys[i]})

    def arrived(i: int) -> bool:
        return pos[i] == leg_goal(i) and all(c == pos[i] for c in route[i])

    for i in range(n):
        if arrived(i) and leg[i] == len(legs[i]) - 1:
            finish[i] = 0
    obs_ptr = [0] * len(obstacles)
    obs_tracks: list[list[Cell | None]] = [
        [_cell(o[0]) if o and o[0] is not None else None] for o in obstacles
    ]
    paths = [[pos[i]] for i in range(n)]
    horizon = max([len(a.path) for a in agents] + [len(o) for o in obstacles] + [1])
    limit = max_steps if max_steps is not None else 4 * horizon + 200
    stall_max = stall_limit if stall_limit is not None else 4 * radius + 2 * horizon // 3 + 20
    events: list[dict[str, Any]] = []
    delays = safety_waits = vehicle_asides = 0
    blocked_by: dict[Cell, Cell] = {}
    asks: dict[int, list[tuple[int, set[Cell]]]] = {}
    index_of = {k: i for i, k in enumerate(keys)}
    yields = 0
    met: dict[tuple[int, int], list[int]] = {}  # (AGV, parked AGV met on its route) -> times
    stuck = [0] * n  # consecutive steps an AGV's window decided to stay
    stalled = 0
    t = 0

    def busy() -> bool:
        return (any(finish[i] < 0 or hold[i] > 0 for i in range(n))
                or any(obs_ptr[j] < len(o) for j, o in enumerate(obstacles)))

    while t < limit and busy():
        # 1. manned vehicles (they see the AGVs' cells now and wait for them)
        occupied = set(pos) | set(parked)
        veh_blocked, blocked_by = blocked_by, {}
        veh_now_list = [None if obs_ptr[j] >= len(o) else _opt_cell(o[obs_ptr[j]])
                        for j, o in enumerate(obstacles)]
        _, veh_next, veh_moves = _move_vehicles(obstacles, obs_ptr, occupied, obs_tracks,
                                                blocked_by)
        view: dict[str, Cell | None] = dict(zip(keys, pos, strict=True))
        view.update({f"parked:{k}": c for k, c in enumerate(parked)})
        view.update({f"mv:{j}": c for j, c in enumerate(veh_now_list)})
        # 2. every AGV's window decides, in the fixed priority order
        want: list[Cell] = list(pos)
        requests, asks = asks, {}
        new_route: list[list[Cell]] = [list(r) for r in route]
        planned_wait = [False] * n
        progress = False
        for i in range(n):
            w = windows[i]
            others = {k: c for k, c in view.items() if k != keys[i]}
            if hold[i] > 0:  # service at a goal
                w.sense(t, pos[i], others)
                progress = True
                continue
            at_rest = finish[i] >= 0 and pos[i] == leg_goal(i)
            if not at_rest and delay_prob > 0 and rng.random() < delay_prob:
                w.sense(t, pos[i], others)  # stalls for a step (route unchanged)
                delays += 1
                progress = True
                continue
            w.goal = leg_goal(i)
            # the timetable: a late AGV does not make up a planned wait it is already late for
            late = t + len(route[i]) - 1 - due[i][leg[i]]
            while late > 0 and len(route[i]) > 2 and route[i][1] == route[i][0]:
                route[i] = route[i][1:]
                late -= 1
            dec = w.decide(t, pos[i], route[i], others)
            nxt = dec.next_cell
            if nxt != pos[i] and not grid.move_legal(pos[i], nxt):  # pragma: no cover
                raise RuntimeError(f"illegal move {pos[i]} -> {nxt} at t={t} ({dec.label})")
            for ev in dec.events:
                events.append({**ev, "agv": agents[i].spec.id})
            r = list(dec.route) if dec.route else [nxt]
            if r[0] != nxt:
                r = [nxt] + r
            if nxt == pos[i] and pos[i] in veh_blocked:
                # a manned vehicle waits for this AGV: step out of its way (SPEC 7.3 last resort)
                taken = occupied | veh_next | {c for c in veh_now_list if c is not None}
                c = _aside_cell(grid, pos[i], veh_blocked[pos[i]], taken, r)
                if c is not None:
                    nxt, r = c, [c] + r
                    vehicle_asides += 1
                    events.append({"t": t, "kind": "step_aside", "agv": agents[i].spec.id,
                                   "detail": {"reason": "manned vehicle waiting",
                                              "vehicle": list(veh_blocked[pos[i]]),
                                              "to": list(c)}})
            asker, clear = min(requests.get(i, []), default=(None, set()))
            if asker is not None and hold[i] == 0 and (at_rest or asker < i):
                # [R] yield: a blocked AGV of higher priority (or any, if this one is parked
                # at its goal) asked it to clear its route (its re-plan found no way past)
                y = _yield_route(grid, pos[i], clear | set(route[asker]) | {pos[asker]},
                                 cast("set[Cell]", set(view.values()) - {pos[i], None}),
                                 leg_goal(i), radius)
                if y is not None:
                    nxt, r = y[1], y[1:]
                    yields += 1
                    events.append({"t": t, "kind": "step_aside", "agv": agents[i].spec.id,
                                   "detail": {"reason": "yield",
                                              "to": list(y[1]),
                                              "for": agents[asker].spec.id}})
            want[i] = nxt
            new_route[i] = r
            stuck[i] = stuck[i] + 1 if nxt == pos[i] and dec.events else 0
            blocker = None
            for ev in dec.events:
                b = index_of.get(ev["detail"].get("obstacle"))
                if b is None:
                    continue
                still = ev["detail"].get("class") == "stationary"
                if still and finish[b] >= 0:  # met an AGV parked at its goal on the route
                    met[(i, b)] = [x for x in met.get((i, b), []) if x > t - 30] + [t]
                if (ev["detail"].get("global_replan") == "no path" or (stuck[i] >= 2 and still)
                        or len(met.get((i, b), [])) >= 2):
                    blocker = b
            if blocker is not None:
                asks.setdefault(blocker, []).append((i, set(route[i]) | set(r)))
            planned_wait[i] = dec.label == "continue" and nxt == pos[i] and len(route[i]) > 1
        # 3. the safety check: commit the moves so that none can collide
        veh_cells = {c for c in veh_now_list if c is not None}
        committed = _safety_commit(pos, want, set(parked) | veh_next, veh_moves, veh_cells,
                                   margin)
        for i in range(n):
            if not committed[i]:
                safety_waits += 1
                events.append({"t": t, "kind": "wait", "agv": agents[i].spec.id,
                               "detail": {"reason": "safety check",
                                          "move": [list(pos[i]), list(want[i])]}})
                new_route[i] = [pos[i]] + new_route[i]
                want[i] = pos[i]
        # 4. apply
        for i in range(n):
            if want[i] != pos[i] or planned_wait[i]:
                progress = True
            pos[i] = want[i]
            route[i] = new_route[i]
            paths[i].append(pos[i])
            if hold[i] > 0:
                hold[i] -= 1
                if hold[i] == 0:
                    leg[i] += 1
                    route[i] = list(legs[i][leg[i]])
                continue
            last = leg[i] == len(legs[i]) - 1
            if arrived(i):
                if not last:
                    arrivals[i].append(t + 1)
                    if services[i][leg[i]] > 0:
                        hold[i] = services[i][leg[i]]
                    else:
                        leg[i] += 1
                        route[i] = list(legs[i][leg[i]])
                elif finish[i] < 0:
                    finish[i] = t + 1
            elif last and finish[i] >= 0 and pos[i] != leg_goal(i):
                finish[i] = -1  # stepped off its parking cell; it returns
        if veh_moves:
            progress = True
        stalled = 0 if progress else stalled + 1
        t += 1
        if stalled > stall_max:
            break
    for i in range(n):
        if len(paths[i]) < t + 1:  # pragma: no cover - every AGV appends once per step
            paths[i] += [pos[i]] * (t + 1 - len(paths[i]))
    done = [finish[i] >= 0 for i in range(n)]
    planned_soc = sum(a.cost for a in agents)
    exec_soc = sum(f for f in finish if f >= 0)
    all_tracks: list[Sequence[Cell | None]] = [*paths, *obs_tracks]
    all_tracks += [[c] * len(paths[0]) if paths else [c] for c in parked]
    counts = {k: sum(1 for e in events if e["kind"] == k) for k in EVENT_KINDS
              if k not in FIELD_EVENT_KINDS}  # the fleet's windows keep no protective field
    planned_ms = max((a.cost for a in agents), default=0)
    m = {
        "completed": int(sum(done)),
        "n_agents": n,
        "collisions": count_collisions(all_tracks),
        "steps": t,
        "makespan": max(finish, default=0),
        "sum_of_costs": exec_soc,
        "planned_makespan": planned_ms,
        "planned_sum_of_costs": planned_soc,
        "delay_cost": exec_soc - planned_soc if all(done) else None,
        "makespan_delay": max(finish, default=0) - planned_ms if all(done) else None,
        "injected_delays": delays,
        "events": counts,
        "safety_waits": safety_waits,
        "vehicle_step_asides": vehicle_asides,
        "yields": yields,
        "delay_prob": delay_prob,
        "deadlock": not all(done),
        "unfinished": [agents[i].spec.id for i in range(n) if not done[i]],
        "local": "window",
        "executed_moves": sum(sum(1 for a, b in zip(p, p[1:], strict=False) if a != b)
                              for p in paths),
        "planned_moves": sum(a.moves for a in agents),
    }
    return Execution(paths, obs_tracks, m, events, [arrivals[i] + [finish[i]] for i in range(n)])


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
    *,
    delay_prob: float = 0.0,
    seed: int = 0,
    obstacles: Sequence[Sequence[Cell | None]] = (),
    margin: int = 0,
    max_steps: int | None = None,
    local: str = "order",
    radius: int = 3,
    replan: str = "astar",
    stall_limit: int | None = None,
) -> Execution:
    """Run ``result``'s schedule with random delays and manned vehicles (issue 5, point 5).

    Parameters
    ----------
    delay_prob : float
        Probability that an AGV is held for one step (a random delay), per AGV and step.
    obstacles : list of timed paths
        Manned vehicles; each follows its path (``None`` = not on the map yet), waits while an
        AGV or another vehicle blocks its next cell, and disappears after its last cell.
    margin : int
        The schedule's safety margin; >= 1 forbids following during execution too.
    local : {"order", "window"}
        ``"order"``: keep the schedule's order of cell visits (module docstring).
        ``"window"``: every AGV runs its scroll window against the others (SPEC 7, 8.3), see
        :func:`_execute_window`.
    radius : int
        Window radius R (``local="window"``).
    replan : str
        Global re-planner of the window: ``"astar"`` (SPEC 7.3's option for speed) or a
        registered planner name.
    stall_limit : int, optional
        Steps without any progress after which the run stops and the unfinished AGVs are
        reported as deadlocked (``local="window"``).
    """
    if not 0.0 <= delay_prob < 1.0:
        raise InputError(f"--delay-prob must be in [0, 1), got {delay_prob}")
    if local == "order":
        return _execute_order(result, delay_prob=delay_prob, seed=seed, obstacles=obstacles,
                              margin=margin, max_steps=max_steps)
    if local != "window":
        raise InputError(f"--local must be 'window' or 'order', got {local!r}")
    if radius < 1:
        raise InputError(f"window radius must be >= 1, got {radius}")
    if replan != "astar":
        from agvplan.planners.base import get_planner

        try:
            get_planner(replan)
        except Exception as exc:
            raise InputError(f"unknown re-planner {replan!r}") from exc
    return _execute_window(result, delay_prob=delay_prob, seed=seed, obstacles=obstacles,
                           margin=margin, max_steps=max_steps, radius=radius, replan=replan,
                           stall_limit=stall_limit)
