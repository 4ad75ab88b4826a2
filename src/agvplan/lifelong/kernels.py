"""Compiled kernels of the lifelong engine: grid distances and one PIBT step.

Cells are LoRR's linear locations ``row * width + col``; moves are indexed by LoRR's
orientations ``0 = east, 1 = south, 2 = west, 3 = north`` (a move in direction ``d`` adds
``(1, width, -1, -width)[d]``). ``nbr[c, d]`` is the cell reached from ``c`` in direction ``d``,
or ``-1`` (edge of the map or obstacle).

PIBT (Okumura et al., *Priority inheritance with backtracking for iterative multi-agent path
finding*, AIJ 2022) fixes every agent's next cell for one step: agents in decreasing priority take
their best free neighbour (by distance to their goal); an agent that wants the cell of one not yet
decided makes that one move first (priority inheritance), backtracking when it cannot. The result
never has a vertex or a swap conflict; agents marked fixed (delayed) keep their cells.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["UNREACHED", "bfs_distances", "neighbour_table", "pibt_step", "turn_cost"]

#: Distance of a cell that cannot reach the goal.
UNREACHED = np.int32(1 << 28)


def neighbour_table(free: np.ndarray) -> np.ndarray:
    """``nbr[c, d]`` for a ``(rows, cols)`` boolean array of traversable cells (see module)."""
    rows, cols = free.shape
    n = rows * cols
    nbr = np.full((n, 4), -1, dtype=np.int32)
    r, c = np.divmod(np.arange(n), cols)
    flat = free.ravel()
    for d, (dr, dc) in enumerate(((0, 1), (1, 0), (0, -1), (-1, 0))):
        rr, cc = r + dr, c + dc
        ok = (rr >= 0) & (rr < rows) & (cc >= 0) & (cc < cols) & flat
        idx = np.where(ok)[0]
        tgt = rr[idx] * cols + cc[idx]
        good = flat[tgt]
        nbr[idx[good], d] = tgt[good]
    return nbr


@njit(cache=True)
def bfs_distances(nbr: np.ndarray, goal: int, out: np.ndarray) -> None:
    """Unit-cost distances from every cell to ``goal`` (the move graph is symmetric) into
    ``out``; unreachable cells get :data:`UNREACHED`."""
    n = nbr.shape[0]
    for c in range(n):
        out[c] = UNREACHED
    queue = np.empty(n, dtype=np.int32)
    out[goal] = 0
    queue[0] = goal
    head, tail = 0, 1
    while head < tail:
        c = queue[head]
        head += 1
        dc = out[c] + 1
        for d in range(4):
            m = nbr[c, d]
            if m >= 0 and out[m] > dc:
                out[m] = dc
                queue[tail] = m
                tail += 1


@njit(cache=True)
def turn_cost(ori: int, d: int) -> int:
    """Quarter turns from orientation ``ori`` to direction ``d`` (0, 1 or 2)."""
    k = (d - ori) % 4
    return 2 if k == 2 else (0 if k == 0 else 1)


@njit(cache=True)
def _candidates(nbr, dist, slot, pos, ori, keys, i, rotation, occ_now, out):
    """Fill ``out`` with agent ``i``'s next cells, best first: distance to its goal, then quarter
    turns needed (with rotation), then free cells before occupied ones (staying in between),
    then its random key."""
    c = pos[i]
    row = slot[i]
    best = np.empty(5, dtype=np.int64)
    cells = np.empty(5, dtype=np.int32)
    k = 0
    for d in range(5):
        m = c if d == 4 else nbr[c, d]
        if m < 0:
            continue
        dd = 0 if row < 0 else dist[row, m]
        t = 0
        if rotation and d < 4:
            t = turn_cost(ori[i], d)
        tie = (keys[i] + d * 7919) % 97
        if d < 4 and occ_now[m] >= 0:
            tie += 97  # a free cell before one that another agent must leave
        if d == 4:
            tie = 96  # staying: after the free moves, before the occupied ones
        best[k] = (np.int64(dd) * 4 + t) * 256 + tie
        cells[k] = m
        k += 1
    # insertion sort of the k candidates
    for a in range(1, k):
        vb, vc = best[a], cells[a]
        b = a - 1
        while b >= 0 and best[b] > vb:
            best[b + 1] = best[b]
            cells[b + 1] = cells[b]
            b -= 1
        best[b + 1] = vb
        cells[b + 1] = vc
    for a in range(5):
        out[a] = cells[a] if a < k else -1


@njit(cache=True)
def pibt_step(nbr, dist, slot, pos, ori, order, fixed, keys, rotation, occ_now, occ_next, nxt,
              follow=True):
    """One PIBT step: ``nxt[i]`` = agent ``i``'s next cell.

    Parameters
    ----------
    nbr : int32[cells, 4]
    dist : int32[goals, cells]
        Distance tables; agent ``i`` uses row ``slot[i]`` (``-1``: no goal, all zeros).
    pos, ori : int32[n]
        Current cells and orientations (``ori`` only orders ties when ``rotation``).
    order : int32[n]
        Agents by decreasing priority.
    fixed : bool[n]
        Agents that must stay (delayed); they are never pushed.
    keys : int64[n]
        Random tie-breaking keys.
    occ_now, occ_next : int32[cells]
        Work arrays filled with ``-1`` on entry and restored to ``-1`` on return.
    nxt : int32[n]
        Output.
    follow : bool
        Whether an agent may enter a cell in the step its occupant leaves it. Without (for
        executors that let a cell be entered only after it was left, as the LoRR kit's default
        one), an agent that wants an occupied cell stays and pushes the occupant out of the way
        for the next step.
    """
    n = pos.shape[0]
    for i in range(n):
        nxt[i] = -1
        occ_now[pos[i]] = i
    for i in range(n):
        if fixed[i]:
            nxt[i] = pos[i]
            occ_next[pos[i]] = i
    cand = np.full((n, 5), -1, dtype=np.int32)
    kidx = np.zeros(n, dtype=np.int32)
    stack = np.empty(n, dtype=np.int32)
    resv = np.full(n, -1, dtype=np.int32)
    for r in range(n):
        root = order[r]
        if nxt[root] != -1:
            continue
        top = 0
        stack[0] = root
        _candidates(nbr, dist, slot, pos, ori, keys, root, rotation, occ_now, cand[root])
        kidx[root] = 0
        child_failed = False
        while top >= 0:
            a = stack[top]
            if child_failed:
                kidx[a] += 1
                child_failed = False
            pushed = False
            done = False
            while kidx[a] < 5:
                u = cand[a, kidx[a]]
                if u < 0:
                    break
                if occ_next[u] != -1:
                    kidx[a] += 1
                    continue
                ak = occ_now[u]
                if not follow and ak != -1 and ak != a:
                    if nxt[ak] != -1:
                        kidx[a] += 1
                        continue
                    occ_next[pos[a]] = a
                    nxt[a] = pos[a]
                    occ_next[u] = a  # the occupant may not stay: it makes way for a's next step
                    resv[a] = u
                    top += 1
                    stack[top] = ak
                    _candidates(nbr, dist, slot, pos, ori, keys, ak, rotation, occ_now, cand[ak])
                    kidx[ak] = 0
                    pushed = True
                    break
                if ak != -1 and nxt[ak] == pos[a]:
                    kidx[a] += 1
                    continue
                occ_next[u] = a
                nxt[a] = u
                if ak != -1 and ak != a and nxt[ak] == -1:
                    top += 1
                    stack[top] = ak
                    _candidates(nbr, dist, slot, pos, ori, keys, ak, rotation, occ_now, cand[ak])
                    kidx[ak] = 0
                    pushed = True
                    break
                done = True
                break
            if pushed:
                continue
            if not done:
                # failed: stay where it is
                occ_next[pos[a]] = a
                nxt[a] = pos[a]
                top -= 1
                child_failed = True
                if not follow:
                    top = -1  # every ancestor already stays
            else:
                top -= 1
                child_failed = False
                # success propagates: every ancestor is done too
                while top >= 0:
                    top -= 1
    for i in range(n):
        occ_now[pos[i]] = -1
        occ_next[nxt[i]] = -1
        if resv[i] >= 0:
            occ_next[resv[i]] = -1


@njit(cache=True)
def rotation_actions(nbr, pos, ori, nxt, act, stay):
    """Turn a step of cells into MAPF_T actions (0 FW, 1 CR, 2 CCR, 3 W) in place.

    An agent whose next cell is not ahead of it turns toward it and stays; agents that would
    enter the cell of one that stays stay too (repeated along the chain), so the result keeps the
    step free of vertex and swap conflicts. ``nxt`` is updated to the cells reached; ``stay`` is
    a work array over cells (``-1`` on entry and on return)."""
    n = pos.shape[0]
    entering = stay  # cell -> agent planning to enter it by a forward move
    for i in range(n):
        if nxt[i] == pos[i]:
            act[i] = 3
            continue
        d = 0
        for k in range(4):
            if nbr[pos[i], k] == nxt[i]:
                d = k
        if d == ori[i]:
            act[i] = 0
            entering[nxt[i]] = i
        else:
            k = (d - ori[i]) % 4
            act[i] = 1 if k != 3 else 2
            nxt[i] = pos[i]
    work = np.empty(n, dtype=np.int32)
    top = 0
    for i in range(n):
        if act[i] != 0:
            work[top] = i
            top += 1
    while top > 0:
        top -= 1
        j = work[top]
        i = entering[pos[j]]
        if i >= 0 and act[i] == 0:
            act[i] = 3
            entering[nxt[i]] = -1
            nxt[i] = pos[i]
            work[top] = i
            top += 1
    for i in range(n):
        if act[i] == 0:
            entering[nxt[i]] = -1
