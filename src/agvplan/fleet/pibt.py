"""PIBT, priority inheritance with backtracking (Okumura et al., AIJ 2022), on agvplan's moves.

One step of PIBT moves every AGV at once to a cell next to it (or keeps it in place) so that the
step has no vertex, swap or diagonal-crossing conflict (:mod:`agvplan.conflicts`): the AGVs plan
in priority order, each one taking the free candidate cell closest to its goal; an AGV that
wants a cell held by a lower AGV that has not planned yet *lends* it its priority, and that AGV
must then move away (and may not move into the asker's cell); when it cannot, the asker tries its
next candidate (backtracking). The moves are those of the map's neighbour table (4- or
8-connected, no corner cutting unless the grid allows it); a diagonal move is refused when
another AGV takes the other diagonal of the same 2x2 block in the same step.

Stable one-step API (used by the lifelong planner; goals may change at every step)::

    nxt = pibt_step(nbr, dist, pos, priority, tiebreak, width)

``nbr``
    int32 ``(n_cells, 8)``: :meth:`agvplan.grid.GridMap.neighbor_table`.
``dist``
    integer ``(n_agents, n_cells)``: ``dist[i, c]`` fewest steps from cell ``c`` to AGV ``i``'s
    current goal (negative where unreachable), e.g. rows of :func:`distance_table`.
``pos``
    int64 ``(n_agents,)``: the AGVs' flat cells now (distinct).
``priority``
    float64 ``(n_agents,)``: higher plans first; :func:`update_priorities` gives PIBT's rule.
``tiebreak``
    float64 ``(n_cells,)`` in ``[0, 1)``: breaks ties between candidate cells at the same
    distance (draw it from the run's ``numpy.random.Generator``: ``rng.random(n_cells)``).
``width``
    the map width (flat cell ``c`` is ``(c % width, c // width)``).

It returns int64 ``(n_agents,)``: each AGV's next cell, ``pos[i]`` or a neighbour of it. PIBT
alone is not complete for one-shot MAPF (:mod:`agvplan.fleet.lacam` is); for lifelong use each
AGV reaches its goal in finite time on graphs where every two adjacent cells lie on a cycle.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from agvplan.fleet.sipp import step_distances
from agvplan.grid import GridMap

__all__ = [
    "distance_table",
    "pibt_configure",
    "pibt_solve",
    "pibt_step",
    "update_priorities",
]

_FAR = 1 << 28


@nb.njit(cache=True, inline="always")
def _crossing(width, occ_now, nxt, u, v):  # pragma: no cover - compiled
    """Whether the diagonal move ``u -> v`` crosses a planned move in its 2x2 block."""
    x, y = u % width, u // width
    x2, y2 = v % width, v // width
    if x == x2 or y == y2:
        return False
    p = y * width + x2
    q = y2 * width + x
    k = occ_now[p]
    if k >= 0 and nxt[k] == q:
        return True
    k = occ_now[q]
    return k >= 0 and nxt[k] == p


@nb.njit(cache=True)
def _pibt(i, nbr, dist, pos, tiebreak, width, occ_now, occ_next, nxt, cand, key):
    # pragma: no cover - compiled
    """PIBT(i): plan AGV ``i`` (and, by inheritance, the AGVs it pushes); False if it must stay
    and could not keep its cell free of others."""
    u = pos[i]
    k = 0
    for d in range(8):
        v = nbr[u, d]
        if v >= 0:
            cand[i, k] = v
            k += 1
    cand[i, k] = u
    k += 1
    for a in range(k):  # insertion sort by distance, then tie-break
        v = cand[i, a]
        dv = dist[i, v]
        key[i, a] = (dv if dv >= 0 else _FAR) + tiebreak[v]
    for a in range(1, k):
        kv = key[i, a]
        cv = cand[i, a]
        b = a - 1
        while b >= 0 and key[i, b] > kv:
            key[i, b + 1] = key[i, b]
            cand[i, b + 1] = cand[i, b]
            b -= 1
        key[i, b + 1] = kv
        cand[i, b + 1] = cv
    for a in range(k):
        v = cand[i, a]
        if occ_next[v] >= 0:
            continue
        j = occ_now[v]
        if j >= 0 and j != i and nxt[j] == u:  # swap
            continue
        if _crossing(width, occ_now, nxt, u, v):
            continue
        occ_next[v] = i
        nxt[i] = v
        if j < 0 or j == i:
            return True
        if nxt[j] < 0 and not _pibt(j, nbr, dist, pos, tiebreak, width, occ_now, occ_next, nxt,
                                    cand, key):
            continue
        return True
    occ_next[u] = i
    nxt[i] = u
    return False


@nb.njit(cache=True)
def pibt_configure(nbr, dist, pos, order, tiebreak, width, occ_now, occ_next, nxt, cand, key):
    # pragma: no cover - compiled
    """Complete a partial next configuration with PIBT (the configuration generator of LaCAM).

    ``nxt[i] >= 0`` are fixed moves (constraints, assumed mutually conflict free); the others
    (``-1``) are planned in the order ``order``. ``occ_now`` (cell -> AGV now, -1 elsewhere) is
    read; ``occ_next`` must be -1 everywhere except at the fixed targets (it is left filled);
    ``cand`` and ``key`` are ``(n_agents, 9)`` work arrays. Returns False when some AGV could not
    be planned (``nxt`` is then not a valid configuration).
    """
    for a in range(order.shape[0]):
        i = order[a]
        if nxt[i] < 0:
            if not _pibt(i, nbr, dist, pos, tiebreak, width, occ_now, occ_next, nxt, cand, key):
                return False
    return True


@nb.njit(cache=True)
def pibt_step(nbr, dist, pos, priority, tiebreak, width):  # pragma: no cover - compiled
    """One PIBT step for every AGV (see the module docstring); returns the next cells."""
    n = pos.shape[0]
    n_cells = nbr.shape[0]
    occ_now = np.full(n_cells, -1, np.int64)
    occ_next = np.full(n_cells, -1, np.int64)
    for i in range(n):
        occ_now[pos[i]] = i
    nxt = np.full(n, -1, np.int64)
    cand = np.empty((n, 9), np.int64)
    key = np.empty((n, 9), np.float64)
    order = np.argsort(-priority, kind="mergesort")
    pibt_configure(nbr, dist, pos, order, tiebreak, width, occ_now, occ_next, nxt, cand, key)
    return nxt


@nb.njit(cache=True)
def update_priorities(priority, pos, goals):  # pragma: no cover - compiled
    """PIBT's priority rule, in place: +1 for an AGV away from its goal, its fractional part
    (its initial tie-break) once at it."""
    for i in range(pos.shape[0]):
        if pos[i] == goals[i]:
            priority[i] -= np.floor(priority[i])
        else:
            priority[i] += 1.0


@nb.njit(cache=True)
def _pibt_run(nbr, dist, starts, goals, width, max_steps, rng):  # pragma: no cover - compiled
    n = starts.shape[0]
    n_cells = nbr.shape[0]
    out = np.empty((max_steps + 1, n), np.int64)
    out[0] = starts
    priority = np.empty(n, np.float64)
    for i in range(n):
        priority[i] = dist[i, starts[i]] / (n_cells + 1.0)  # farther first, in [0, 1)
    occ_now = np.full(n_cells, -1, np.int64)
    occ_next = np.full(n_cells, -1, np.int64)
    nxt = np.full(n, -1, np.int64)
    cand = np.empty((n, 9), np.int64)
    key = np.empty((n, 9), np.float64)
    pos = starts.copy()
    for t in range(max_steps):
        done = True
        for i in range(n):
            if pos[i] != goals[i]:
                done = False
                break
        if done:
            return out[: t + 1], True
        update_priorities(priority, pos, goals)
        tiebreak = rng.random(n_cells)
        for i in range(n):
            occ_now[pos[i]] = i
        nxt[:] = -1
        order = np.argsort(-priority, kind="mergesort")
        pibt_configure(nbr, dist, pos, order, tiebreak, width, occ_now, occ_next, nxt, cand, key)
        for i in range(n):
            occ_now[pos[i]] = -1
            occ_next[nxt[i]] = -1
        pos[:] = nxt
        out[t + 1] = pos
    done = True
    for i in range(n):
        if pos[i] != goals[i]:
            done = False
    return out, done


def distance_table(grid: GridMap, goals: np.ndarray) -> np.ndarray:
    """``dist[i, c]``: fewest steps from flat cell ``c`` to flat cell ``goals[i]`` (-1 where
    unreachable); one breadth-first search per distinct goal, int32."""
    nbr = grid.neighbor_table()
    out = np.empty((len(goals), nbr.shape[0]), np.int32)
    cache: dict[int, np.ndarray] = {}
    for i, g in enumerate(np.asarray(goals, np.int64).tolist()):
        if g not in cache:
            cache[g] = step_distances(grid, grid.cell(g)).astype(np.int32)
        out[i] = cache[g]
    return out


def pibt_solve(
    grid: GridMap,
    starts: np.ndarray,
    goals: np.ndarray,
    rng: np.random.Generator,
    *,
    max_steps: int | None = None,
    dist: np.ndarray | None = None,
) -> tuple[np.ndarray, bool]:
    """One-shot PIBT: steps until every AGV stands on its goal, or ``max_steps``.

    Returns the configurations ``(T + 1, n_agents)`` of flat cells and whether every AGV is at its
    goal in the last one. ``max_steps`` defaults to ``4 * (width + height) + n_agents``.
    """
    starts = np.ascontiguousarray(starts, np.int64)
    goals = np.ascontiguousarray(goals, np.int64)
    if dist is None:
        dist = distance_table(grid, goals)
    if max_steps is None:
        max_steps = 4 * (grid.width + grid.height) + len(starts)
    configs, ok = _pibt_run(grid.neighbor_table(), dist, starts, goals, grid.width,
                            int(max_steps), rng)
    return configs, bool(ok)
