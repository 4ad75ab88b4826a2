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

This is the project's own simple executor: the scroll-window PSO local planner of
:mod:`agvplan.dynamic` is single-AGV and is not used here (AGVs wait rather than re-plan around
the obstacles). The metrics report how much the delays cost against the plan.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agvplan.errors import InputError
from agvplan.fleet.schedule import FleetResult

__all__ = ["Execution", "execute_schedule", "count_collisions"]

Cell = tuple[int, int]


@dataclass
class Execution:
    """Executed trajectories (``paths[i][t]``), obstacle tracks and the execution metrics."""

    paths: list[list[Cell]]
    obstacles: list[list[Cell | None]]
    metrics: dict[str, Any] = field(default_factory=dict)


def _route(path: Sequence[Cell]):
    """Route nodes of a timed path: (cells, planned arrival, planned departure)."""
    cells: list[Cell] = []
    arr: list[int] = []
    dep: list[int] = []
    for t, c in enumerate(path):
        c = tuple(c)
        if cells and cells[-1] == c:
            dep[-1] = t
        else:
            cells.append(c)
            arr.append(t)
            dep.append(t)
    return cells, arr, dep


def _crosses(u: Cell, v: Cell, p: Cell, q: Cell) -> bool:
    if u[0] == v[0] or u[1] == v[1] or p[0] == q[0] or p[1] == q[1]:
        return False
    return {p, q} == {(v[0], u[1]), (u[0], v[1])}


def _safe(a: Cell, c: Cell, taken: set, danger: set, moves: list) -> bool:
    """Whether the move ``a -> c`` avoids taken cells, vehicles' cells, swaps and crossings."""
    return (
        c not in taken
        and c not in danger
        and not any(_crosses(a, c, u, v) or (u, v) == (c, a) for u, v in moves)
    )


def count_collisions(paths: Sequence[Sequence[Cell | None]]) -> int:
    """Vertex, swap and crossing collisions among trajectories (``None`` = absent)."""
    horizon = max((len(p) for p in paths), default=0)

    def at(p, t):
        return p[min(t, len(p) - 1)] if p else None

    n = 0
    for t in range(horizon):
        pos = [at(p, t) for p in paths]
        nxt = [at(p, t + 1) for p in paths]
        seen: dict[Cell, int] = {}
        for c in pos:
            if c is not None:
                seen[c] = seen.get(c, 0) + 1
        n += sum(k - 1 for k in seen.values() if k > 1)
        for i in range(len(paths)):
            for j in range(i + 1, len(paths)):
                a0, a1, b0, b1 = pos[i], nxt[i], pos[j], nxt[j]
                if None in (a0, a1, b0, b1) or t + 1 >= horizon:
                    continue
                if a0 != a1 and (a0, a1) == (b1, b0):
                    n += 1
                elif _crosses(a0, a1, b0, b1):
                    n += 1
    return n


def execute_schedule(
    result: FleetResult,
    *,
    delay_prob: float = 0.0,
    seed: int = 0,
    obstacles: Sequence[Sequence[Cell]] = (),
    margin: int = 0,
    max_steps: int | None = None,
) -> Execution:
    """Run ``result``'s schedule (see the module docstring).

    Parameters
    ----------
    delay_prob : float
        Probability that an AGV that could move is held for one step (a random delay).
    obstacles : list of timed paths
        Moving obstacles; each follows its path (``None`` = not on the map yet), waits while an
        AGV or another vehicle blocks its next cell, and disappears after its last cell.
    margin : int
        The schedule's safety margin; >= 1 forbids following during execution too.
    """
    if not 0.0 <= delay_prob < 1.0:
        raise InputError(f"--delay-prob must be in [0, 1), got {delay_prob}")
    rng = np.random.default_rng(seed)
    agents = [a for a in result.agents if a.solved]
    parked = [tuple(a.spec.start) for a in result.agents if not a.solved]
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
        [tuple(o[0]) if o and o[0] is not None else None] for o in obstacles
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
        obs_now = {tuple(o[obs_ptr[j]]) for j, o in enumerate(obstacles)
                   if obs_ptr[j] < len(o) and o[obs_ptr[j]] is not None}
        for j, o in enumerate(obstacles):
            if obs_ptr[j] >= len(o):
                obs_tracks[j].append(None)
                continue
            cur = None if o[obs_ptr[j]] is None else tuple(o[obs_ptr[j]])
            if obs_ptr[j] + 1 >= len(o):
                obs_ptr[j] += 1  # leaves the scene after its last cell
                obs_tracks[j].append(None)
                if cur is not None:
                    now_obs.add(cur)
                continue
            nxt = None if o[obs_ptr[j] + 1] is None else tuple(o[obs_ptr[j] + 1])
            if cur is not None:
                now_obs.add(cur)
            if cur is not None:
                mv_ahead.update(
                    tuple(c) for c in o[obs_ptr[j] : obs_ptr[j] + 4] if c is not None
                )
            if nxt is not None and nxt != cur and (
                nxt in occupied or nxt in obs_now or nxt in next_obs
            ):
                if nxt in occupied:
                    mv_blocked.add(nxt)
                next_obs.add(cur)  # waits (an obstacle never waits while absent)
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
                _crosses(pos[i], target, u, v) for u, v in obs_moves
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
                b = dep_on.get(i)
                if b is not None and b not in moving:
                    moving.discard(i)
                    changed = True
            granted: list[int] = []
            for i in sorted(moving):
                bad = any(
                    _crosses(pos[i], want[i], pos[j], want[j])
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
    }
    return Execution(paths, obs_tracks, m)
