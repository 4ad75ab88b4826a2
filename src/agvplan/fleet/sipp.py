"""Safe-interval path planning (SIPP) against the reservation table, and its chain version.

A *safe interval* of a cell is a maximal time range free of every reserved window widened by the
margin ``delta``; the gap ``j`` of cell ``c`` lies between its windows ``j - 1`` and ``j``. Both
searches work on states ``(cell or chain index, gap)`` with the earliest arrival time as label
(Phillips & Likhachev 2011), and respect the node, swap and diagonal-crossing constraints of
SPEC 8.2 (the edge constraints are checked for every departure time, not only vertex intervals).

* :func:`sipp_leg` — full-grid SIPP (A* on states, exact step-distance heuristic).
* :func:`chain_schedule` — EARLIEST-SCHEDULE-ON-CHAIN of SPEC 8.3: the same search restricted to
  a fixed route ``P[0..n]``, i.e. the exact waiting adjustment of ITW.

Time model: one move or one wait takes one step (SPEC 1.2).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from agvplan.fleet.reservations import INF, Reservations, edge_conflict
from agvplan.grid import GridMap
from agvplan.planners._heap import heap_pop, heap_push_grow

__all__ = ["step_distances", "sipp_leg", "sipp_route", "chain_schedule", "timed_cells", "LegResult"]


@nb.njit(cache=True, inline="always")
def _earliest_entry(ws, we, wa, wc, width, c, c2, t, hi, lo2, hi2):  # pragma: no cover
    """Earliest arrival at ``c2`` in its safe gap ``[lo2, hi2]`` when leaving ``c`` at a time in
    ``[t, hi]`` without a swap or diagonal-crossing conflict (SPEC 8.2); -1 if there is none."""
    arr = max(t + 1, lo2)
    last = min(hi + 1, hi2)
    while arr <= last and edge_conflict(ws, we, wa, wc, width, c, c2, arr - 1) != 0:
        arr += 1
    return arr if arr <= last else -1


@nb.njit(cache=True)
def _bfs(nbr, goal):  # pragma: no cover - compiled
    n = nbr.shape[0]
    dist = np.full(n, -1, np.int64)
    queue = np.empty(n, np.int64)
    dist[goal] = 0
    queue[0] = goal
    head, tail = 0, 1
    while head < tail:
        u = queue[head]
        head += 1
        for d in range(8):
            v = nbr[u, d]
            if v >= 0 and dist[v] < 0:
                dist[v] = dist[u] + 1
                queue[tail] = v
                tail += 1
    return dist


def step_distances(grid: GridMap, goal: tuple[int, int]) -> np.ndarray:
    """Fewest steps from every cell to ``goal`` (moves are symmetric; -1 = unreachable)."""
    return _bfs(grid.neighbor_table(), grid.index(*goal))


@nb.njit(cache=True)
def _gap(ws, we, wc, delta, c, j):  # pragma: no cover - compiled
    lo = 0 if j == 0 else we[c, j - 1] + delta + 1
    hi = INF if j == wc[c] else ws[c, j] - delta - 1
    return lo, hi


@nb.njit(cache=True, inline="always")
def _first_gap(ws, wc, delta, c, t):  # pragma: no cover - compiled
    """Index of the first gap of cell ``c`` that does not end before time ``t`` (binary search
    over the window starts, which are sorted)."""
    lo, hi = 0, wc[c]
    while lo < hi:
        mid = (lo + hi) // 2
        if ws[c, mid] - delta - 1 >= t:
            hi = mid
        else:
            lo = mid + 1
    return lo


@nb.njit(cache=True)
def _sipp_kernel(nbr, ws, we, wa, wc, width, delta, start, t_from, t0, goal, service, final,
                 hdist, max_expand):  # pragma: no cover - compiled
    """SIPP from ``start`` (occupied since ``t_from``, departing no earlier than ``t0``).

    Goal: ``goal`` in the last (infinite) gap if ``final``, else a gap with room for
    ``service`` steps after arrival. Returns (cells, arrivals) of the visited states.
    """
    n = nbr.shape[0]
    off = np.empty(n + 1, np.int64)
    off[0] = 0
    for c in range(n):
        off[c + 1] = off[c] + wc[c] + 1
    ns = off[n]
    g = np.full(ns, INF + INF, np.int64)
    parent = np.full(ns, -1, np.int64)
    closed = np.zeros(ns, np.bool_)
    scell = np.empty(ns, np.int64)
    keys = np.empty(1024, np.float64)
    items = np.empty(1024, np.int64)
    size = np.zeros(1, np.int64)
    # start state: the gap holding [t_from, t0]
    found = -1
    for j in range(wc[start] + 1):
        lo, hi = _gap(ws, we, wc, delta, start, j)
        if lo <= t_from and hi >= t0:
            found = off[start] + j
            break
    if found < 0 or hdist[start] < 0:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    g[found] = t0
    scell[found] = start
    keys, items = heap_push_grow(keys, items, size, float(t0 + hdist[start]), found)
    goal_state = -1
    expanded = 0
    while size[0] > 0:
        _, s = heap_pop(keys, items, size)
        if closed[s]:
            continue
        closed[s] = True
        c = scell[s]
        j = s - off[c]
        t = g[s]
        lo, hi = _gap(ws, we, wc, delta, c, j)
        if c == goal:
            if final:
                if j == wc[c]:
                    goal_state = s
                    break
            elif hi - t >= service:
                goal_state = s
                break
        expanded += 1
        if expanded > max_expand:
            break
        for d in range(8):
            c2 = nbr[c, d]
            if c2 < 0 or hdist[c2] < 0:
                continue
            for j2 in range(_first_gap(ws, wc, delta, c2, t + 1), wc[c2] + 1):
                lo2, hi2 = _gap(ws, we, wc, delta, c2, j2)
                if lo2 > hi2 or hi2 < t + 1:
                    continue
                if lo2 > hi + 1:
                    break
                s2 = off[c2] + j2
                if closed[s2]:
                    continue
                arr = _earliest_entry(ws, we, wa, wc, width, c, c2, t, hi, lo2, hi2)
                if arr < 0:
                    continue
                if arr < g[s2]:
                    g[s2] = arr
                    parent[s2] = s
                    scell[s2] = c2
                    f = arr + hdist[c2]
                    keys, items = heap_push_grow(keys, items, size, f - 1e-7 * arr, s2)
    if goal_state < 0:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    count = 0
    s = goal_state
    while s >= 0:
        count += 1
        s = parent[s]
    cells = np.empty(count, np.int64)
    arrivals = np.empty(count, np.int64)
    s = goal_state
    for i in range(count - 1, -1, -1):
        cells[i] = scell[s]
        arrivals[i] = g[s]
        s = parent[s]
    return cells, arrivals


@nb.njit(cache=True)
def _chain_kernel(chain, min_wait, ws, we, wa, wc, width, delta, t_from, t0):  # pragma: no cover
    """EARLIEST-SCHEDULE-ON-CHAIN (SPEC 8.3) on the route ``chain``; returns arrivals or []."""
    m = chain.shape[0]
    off = np.empty(m + 1, np.int64)
    off[0] = 0
    for k in range(m):
        off[k + 1] = off[k] + wc[chain[k]] + 1
    ns = off[m]
    g = np.full(ns, INF + INF, np.int64)
    parent = np.full(ns, -1, np.int64)
    closed = np.zeros(ns, np.bool_)
    sidx = np.empty(ns, np.int64)
    keys = np.empty(256, np.float64)
    items = np.empty(256, np.int64)
    size = np.zeros(1, np.int64)
    c0 = chain[0]
    found = -1
    for j in range(wc[c0] + 1):
        lo, hi = _gap(ws, we, wc, delta, c0, j)
        if lo <= t_from and hi >= t0:
            found = j
            break
    if found < 0:
        return np.empty(0, np.int64)
    g[found] = t0
    sidx[found] = 0
    keys, items = heap_push_grow(keys, items, size, float(t0), found)
    goal_state = -1
    while size[0] > 0:
        _, s = heap_pop(keys, items, size)
        if closed[s]:
            continue
        closed[s] = True
        k = sidx[s]
        c = chain[k]
        j = s - off[k]
        t = g[s]
        lo, hi = _gap(ws, we, wc, delta, c, j)
        if k == m - 1:
            if j == wc[c]:
                goal_state = s
                break
            continue
        c2 = chain[k + 1]
        tdep = t + min_wait[k]
        if tdep > hi:
            continue
        for j2 in range(wc[c2] + 1):
            lo2, hi2 = _gap(ws, we, wc, delta, c2, j2)
            if lo2 > hi2 or hi2 < tdep + 1:
                continue
            if lo2 > hi + 1:
                break
            s2 = off[k + 1] + j2
            if closed[s2]:
                continue
            arr = _earliest_entry(ws, we, wa, wc, width, c, c2, tdep, hi, lo2, hi2)
            if arr < 0:
                continue
            if arr < g[s2]:
                g[s2] = arr
                parent[s2] = s
                sidx[s2] = k + 1
                keys, items = heap_push_grow(keys, items, size, float(arr), s2)
    if goal_state < 0:
        return np.empty(0, np.int64)
    arrivals = np.empty(m, np.int64)
    s = goal_state
    for i in range(m - 1, -1, -1):
        arrivals[i] = g[s]
        s = parent[s]
    return arrivals


class LegResult:
    """A timed route: flat ``cells`` and their ``arrivals`` (the AGV waits at ``cells[i]`` until
    ``arrivals[i+1] - 1``)."""

    __slots__ = ("cells", "arrivals")

    def __init__(self, cells: np.ndarray, arrivals: np.ndarray) -> None:
        self.cells = cells
        self.arrivals = arrivals


def sipp_leg(
    res: Reservations,
    start: int,
    goal: int,
    *,
    t_from: int,
    t0: int,
    service: int = 0,
    final: bool = True,
    hdist: np.ndarray | None = None,
    max_expand: int = 2_000_000,
) -> LegResult | None:
    """Earliest-arrival SIPP route from flat cell ``start`` to ``goal`` against ``res``.

    The AGV is at ``start`` from ``t_from`` and may leave at ``t0`` or later. With ``final`` the
    goal must be reached in its last safe interval (the AGV parks there for ever); otherwise
    there must be room to stay ``service`` steps. ``None`` when no such route exists.
    """
    grid = res.grid
    if hdist is None:
        hdist = step_distances(grid, grid.cell(goal))
    cells, arrivals = _sipp_kernel(
        grid.neighbor_table(), *res.arrays, res.width, res.margin, int(start), int(t_from),
        int(t0), int(goal), int(service), bool(final), hdist, int(max_expand),
    )
    if cells.shape[0] == 0:
        return None
    return LegResult(cells, arrivals)


def chain_schedule(
    res: Reservations, chain: np.ndarray, min_wait: np.ndarray, *, t_from: int, t0: int
) -> np.ndarray | None:
    """EARLIEST-SCHEDULE-ON-CHAIN (SPEC 8.3): earliest arrival times along the fixed route.

    ``chain`` are flat cells (consecutive cells adjacent), ``min_wait[k]`` the least stay at
    ``chain[k]`` (service times at intermediate goals). Returns the arrival time at every index,
    with the minimal waits (``arrivals[k+1] - arrivals[k] - 1``), or ``None`` if no schedule on
    this route ends parked at the last cell.
    """
    arr = _chain_kernel(
        np.ascontiguousarray(chain, np.int64), np.ascontiguousarray(min_wait, np.int64),
        *res.arrays, res.width, res.margin, int(t_from), int(t0),
    )
    return None if arr.shape[0] == 0 else arr


def sipp_route(
    res: Reservations,
    start: int,
    goals: list[int],
    services: list[int],
    release: int,
    hdists: list[np.ndarray],
) -> tuple[list[int], list[int], list[int]] | None:
    """SIPP leg after leg through ``goals`` (flat cells, ``services[k]`` steps at goal ``k``,
    leaving the start no earlier than ``release``), parked at the last goal.

    ``hdists[k]`` are the step distances to goal ``k``. Returns the visited flat cells, their
    arrival times and the arrival time at every goal, or ``None``.
    """
    cells: list[int] = []
    arrivals: list[int] = []
    goal_times: list[int] = []
    cur = int(start)
    t_from, t0 = 0, int(release)  # at `cur` since t_from, may leave at t0
    last = len(goals) - 1
    for i, (gi, s) in enumerate(zip(goals, services, strict=True)):
        leg = sipp_leg(res, cur, int(gi), t_from=t_from, t0=t0, service=int(s), final=i == last,
                       hdist=hdists[i])
        if leg is None:
            return None
        lc, la = leg.cells.tolist(), leg.arrivals.tolist()
        if cells:
            lc, la = lc[1:], la[1:]
        else:
            la[0] = int(release)
        cells.extend(lc)
        arrivals.extend(la)
        reached = int(leg.arrivals[-1])  # == t0 for a leg without moves (same cell)
        goal_times.append(reached)
        if len(leg.cells) > 1:
            t_from = reached
        cur = int(gi)
        t0 = reached + int(s)
    return cells, arrivals, goal_times


def timed_cells(cells, arrivals) -> np.ndarray:
    """The timed path ``path[t]`` (flat cells, step 0 to the last arrival) of visits
    ``cells[i]`` from ``arrivals[i]`` (the first from step 0) until the next arrival."""
    arr = np.asarray(arrivals, np.int64)
    reps = np.empty(len(arr), np.int64)
    reps[:-1] = arr[1:] - np.concatenate(([0], arr[1:-1]))
    reps[-1] = 1
    return np.repeat(np.asarray(cells, np.int64), reps)
