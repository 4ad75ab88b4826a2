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

    nxt = pibt_step(nbr, dist, pos, goals, priority, tiebreak, width)

``nbr``
    int32 ``(n_cells, 8)``: :meth:`agvplan.grid.GridMap.neighbor_table`.
``dist``
    integer ``(n_agents, n_cells)``: ``dist[i, c]`` fewest steps from cell ``c`` to AGV ``i``'s
    current goal (negative where unreachable), e.g. rows of :func:`distance_table`.
``pos``
    int64 ``(n_agents,)``: the AGVs' flat cells now (distinct).
``goals``
    int64 ``(n_agents,)``: the AGVs' current goal cells (the swap rule does not count a dead
    end where an AGV stands on its goal as a way out).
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
def _candidates(i, nbr, dist, pos, tiebreak, cand, key):  # pragma: no cover - compiled
    """Fill ``cand[i]`` with AGV ``i``'s neighbour cells and its own cell, nearest to its goal
    first (ties by ``tiebreak``); returns their number."""
    u = pos[i]
    k = 0
    for d in range(8):
        v = nbr[u, d]
        if v >= 0:
            cand[i, k] = v
            k += 1
    cand[i, k] = u
    k += 1
    for a in range(k):
        v = cand[i, a]
        dv = dist[i, v]
        key[i, a] = (dv if dv >= 0 else _FAR) + tiebreak[v]
    for a in range(1, k):  # insertion sort, at most 9 entries
        kv = key[i, a]
        cv = cand[i, a]
        b = a - 1
        while b >= 0 and key[i, b] > kv:
            key[i, b + 1] = key[i, b]
            cand[i, b + 1] = cand[i, b]
            b -= 1
        key[i, b + 1] = kv
        cand[i, b + 1] = cv
    return k


@nb.njit(cache=True, inline="always")
def _corridor_next(nbr, occ_now, goals, vp, vq):  # pragma: no cover - compiled
    """The corridor walk behind ``vq`` seen from ``vp``: (number of ways on, the last one).

    Dead ends holding an AGV parked on its goal do not count as a way on."""
    n = 0
    other = -1
    for d in range(8):
        u = nbr[vq, d]
        if u < 0 or u == vp:
            continue
        deg = 0
        for e in range(8):
            if nbr[u, e] >= 0:
                deg += 1
        k = occ_now[u]
        if deg == 1 and k >= 0 and goals[k] == u:
            continue
        n += 1
        other = u
    return n, other


@nb.njit(cache=True)
def _swap_required(nbr, dist, occ_now, goals, pusher, puller, vp, vq):  # pragma: no cover
    """Whether ``pusher`` (at ``vp``) and ``puller`` (at ``vq``) must exchange their places
    through a corridor: walking from ``vq`` away from ``vp`` while it brings ``pusher`` nearer
    to its goal meets no side cell, and both want to pass each other."""
    for _ in range(nbr.shape[0]):
        if dist[pusher, vq] >= dist[pusher, vp]:
            break
        n, other = _corridor_next(nbr, occ_now, goals, vp, vq)
        if n >= 2:
            return False
        if n <= 0:
            break
        vp = vq
        vq = other
    return dist[puller, vp] < dist[puller, vq] and (
        dist[pusher, vp] == 0 or dist[pusher, vq] < dist[pusher, vp])


@nb.njit(cache=True)
def _swap_possible(nbr, occ_now, goals, vp0, vq0):  # pragma: no cover - compiled
    """Whether pulling from ``vq0`` away from ``vp0`` reaches a side cell where two AGVs can
    pass each other."""
    vp, vq = vp0, vq0
    for _ in range(nbr.shape[0]):
        if vq == vp0:
            return False
        n, other = _corridor_next(nbr, occ_now, goals, vp, vq)
        if n >= 2:
            return True
        if n <= 0:
            return False
        vp = vq
        vq = other
    return False


@nb.njit(cache=True)
def _swap_partner(i, nbr, dist, pos, goals, occ_now, nxt, cand):  # pragma: no cover - compiled
    """The AGV that ``i`` should pull behind it instead of pushing (-1 if none): the one on its
    best cell when they must pass each other in a corridor, or a neighbour that must pass ``i``
    one step later (the "clear" case)."""
    u = pos[i]
    best = cand[i, 0]
    j = occ_now[best]
    if (j >= 0 and j != i and nxt[j] < 0
            and _swap_required(nbr, dist, occ_now, goals, i, j, u, best)
            and _swap_possible(nbr, occ_now, goals, best, u)):
        return j
    if best != u:
        for d in range(8):
            w = nbr[u, d]
            if w < 0:
                continue
            k = occ_now[w]
            if (k >= 0 and best != pos[k]
                    and _swap_required(nbr, dist, occ_now, goals, k, i, u, best)
                    and _swap_possible(nbr, occ_now, goals, best, u)):
                return k
    return -1


@nb.njit(cache=True)
def _pibt(i0, nbr, dist, pos, goals, tiebreak, width, occ_now, occ_next, nxt, cand, key, stack):
    # pragma: no cover - compiled
    """PIBT(i0) with an explicit stack (numba cannot cache recursive functions): plan AGV ``i0``
    and, by priority inheritance, the AGVs it pushes. False if ``i0`` had to stay put.

    With the swap rule (LaCAM3's PIBT): an AGV that must pass another one in a corridor takes its
    candidates in reverse order and pulls that AGV into its cell. ``stack`` is an int64
    ``(n_agents, 4)`` work array: agent, next candidate, candidate count, swap partner.
    """
    stack[0, 0] = i0
    stack[0, 1] = 0
    stack[0, 2] = _candidates(i0, nbr, dist, pos, tiebreak, cand, key)
    stack[0, 3] = _swap_partner(i0, nbr, dist, pos, goals, occ_now, nxt, cand)
    sp = 1
    ret = -1  # -1: frame entered or resumed without a child result; 0/1 child failed/succeeded
    while sp > 0:
        i = stack[sp - 1, 0]
        a = stack[sp - 1, 1]
        k = stack[sp - 1, 2]
        u = pos[i]
        if ret == 0:
            a += 1
        if ret != 1:
            ret = -1
            pushed = False
            while a < k:
                v = cand[i, k - 1 - a] if stack[sp - 1, 3] >= 0 else cand[i, a]
                j = occ_now[v]
                if (occ_next[v] >= 0 or (j >= 0 and j != i and nxt[j] == u)
                        or _crossing(width, occ_now, nxt, u, v)):
                    a += 1
                    continue
                occ_next[v] = i
                nxt[i] = v
                if j < 0 or j == i or nxt[j] >= 0:
                    ret = 1
                    break
                stack[sp - 1, 1] = a  # priority inheritance: plan j, then come back here
                stack[sp, 0] = j
                stack[sp, 1] = 0
                stack[sp, 2] = _candidates(j, nbr, dist, pos, tiebreak, cand, key)
                stack[sp, 3] = _swap_partner(j, nbr, dist, pos, goals, occ_now, nxt, cand)
                sp += 1
                pushed = True
                break
            if pushed:
                continue
            stack[sp - 1, 1] = a
        if ret == 1:
            s = stack[sp - 1, 3]
            if (s >= 0 and stack[sp - 1, 1] == 0 and nxt[s] < 0 and occ_next[u] < 0
                    and not _crossing(width, occ_now, nxt, pos[s], u)):
                occ_next[u] = s  # pull the swap partner into the cell left
                nxt[s] = u
        else:  # no candidate left: stay
            occ_next[u] = i
            nxt[i] = u
            ret = 0
        sp -= 1
    return ret == 1


@nb.njit(cache=True)
def pibt_configure(nbr, dist, pos, goals, order, tiebreak, width, occ_now, occ_next, nxt, cand,
                   key):
    # pragma: no cover - compiled
    """Complete a partial next configuration with PIBT (the configuration generator of LaCAM).

    ``nxt[i] >= 0`` are fixed moves (constraints, assumed mutually conflict free); the others
    (``-1``) are planned in the order ``order``. ``occ_now`` (cell -> AGV now, -1 elsewhere) is
    read; ``occ_next`` must be -1 everywhere except at the fixed targets (it is left filled);
    ``cand`` and ``key`` are ``(n_agents, 9)`` work arrays. Returns False when some AGV could not
    be planned (``nxt`` is then not a valid configuration).
    """
    stack = np.empty((order.shape[0], 4), np.int64)
    for a in range(order.shape[0]):
        i = order[a]
        if nxt[i] < 0:
            if not _pibt(i, nbr, dist, pos, goals, tiebreak, width, occ_now, occ_next, nxt, cand,
                         key, stack):
                return False
    return True


@nb.njit(cache=True)
def pibt_step(nbr, dist, pos, goals, priority, tiebreak, width):  # pragma: no cover - compiled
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
    pibt_configure(nbr, dist, pos, goals, order, tiebreak, width, occ_now, occ_next, nxt, cand,
                   key)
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
        pibt_configure(nbr, dist, pos, goals, order, tiebreak, width, occ_now, occ_next, nxt,
                       cand, key)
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
