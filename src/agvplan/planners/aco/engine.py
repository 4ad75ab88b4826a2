"""The compiled ant colony engine shared by every colony variant (SPEC 2, 4, 5, 6).

One numba kernel, :func:`run_colony`, runs a whole colony: ant construction with the transition
rule of Eq. 2 (roulette) or the ACS pseudo-random-proportional rule, dead-end rollback (SPEC 6.3),
the global pheromone update of Eqs. 3-4 with the dead-end and concave-obstacle rules, and the
variant-specific extras (fitness deposit and elbow mutation of IACA, max-min bounds, elitist
deposit and path shortcuts of ``iaca-adpa+``). Variants differ only in the option arrays and the
per-iteration schedules built in Python (:mod:`agvplan.planners.aco.colony`); no Python object
enters the loop. All randomness comes from the one ``numpy.random.Generator`` passed in.

Pheromone lives on directed edges ``tau[cell * 8 + d]`` (``d`` indexes
:data:`agvplan.grid.DIRECTIONS`); undirected deposits write both ``(i -> j)`` and ``(j -> i)``.
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["IOPT", "FOPT", "exp_into", "log_into", "run_colony", "smooth"]

# Integer options (index into ``iopt``).
I_ANTS = 0
I_ITERATIONS = 1
I_TRANSITION = 2  # 0 roulette (Eq. 2), 1 ACS pseudo-random-proportional
I_ROLLBACK = 3  # 0 dead end fails the ant, 1 step back (SPEC 6.3)
I_BUDGET = 4  # rollback pops per ant
I_DEADLOCK = 5  # 0 none, 1 dead-end branch, 2 last edge
I_DEPOSIT_QTY = 6  # 0 Q / L_k, 1 Q * F_k (IACA fitness)
I_DEPOSIT_ANTS = 7  # 0 every arriving ant, 1 iteration-best, 2 best-so-far
I_DIRECTED = 8
I_ZETA_TRIGGER = 9  # 0 by iteration, 1 by stagnation
I_MMAS = 10
I_ELBOW = 11
I_LOCAL_SEARCH = 12  # shortcut the iteration-best path before deposit
I_NORMALIZE = 13  # IACA replication: normalise tau to [0, 1], best edges to 1
I_SHORTCUT_ANTS = 14  # corner shortcuts on every arriving ant's own path
I_MAX_STEPS = 15  # moves an ant may make before it gives up (no deadlock rule applies)
I_TURN_HEURISTIC = 16  # eta = Q2 / (d_goal + phi1 * theta + phi2 * [turn]) (SPEC 5, IACA-grid)
I_GENERAL_STEP = 17  # 1: never take the fast 8-direction step (tests compare the two steps)
N_IOPT = 18

# Float options (index into ``fopt``).
F_Q = 0
F_TAU0 = 1
F_FLOOR = 2
F_PSI = 3
F_ELITIST = 4
F_MMAS_RATIO = 5
F_P_MUTATION = 6
F_W_L = 7
F_W_B = 8
F_W_E = 9
F_TIME_LIMIT = 10
F_Q2 = 11
F_PHI1 = 12
F_PHI2 = 13
F_T0 = 14  # perf_counter() when the run started (the time limit counts from it)
N_FOPT = 15

IOPT = {
    "ants": I_ANTS, "iterations": I_ITERATIONS, "transition": I_TRANSITION,
    "rollback": I_ROLLBACK, "budget": I_BUDGET, "deadlock": I_DEADLOCK,
    "deposit_qty": I_DEPOSIT_QTY, "deposit_ants": I_DEPOSIT_ANTS, "directed": I_DIRECTED,
    "zeta_trigger": I_ZETA_TRIGGER, "mmas": I_MMAS, "elbow": I_ELBOW,
    "local_search": I_LOCAL_SEARCH, "normalize": I_NORMALIZE, "shortcut_ants": I_SHORTCUT_ANTS,
    "max_steps": I_MAX_STEPS, "turn_heuristic": I_TURN_HEURISTIC,
    "general_step": I_GENERAL_STEP,
}
FOPT = {
    "Q": F_Q, "tau0": F_TAU0, "floor": F_FLOOR, "psi": F_PSI, "elitist": F_ELITIST,
    "mmas_ratio": F_MMAS_RATIO, "p_mutation": F_P_MUTATION, "w_L": F_W_L, "w_B": F_W_B,
    "w_E": F_W_E, "time_limit": F_TIME_LIMIT, "Q2": F_Q2, "phi1": F_PHI1, "phi2": F_PHI2,
    "t0": F_T0,
}

_SQRT2 = np.sqrt(2.0)
# The steps (dx, dy) of the 8 directions, in the order of agvplan.grid.DIRECTIONS (a test checks
# it). Spelled out here: numba's cache of this module does not notice edits of other modules,
# which is also why the vectorised exp and log below live in this file.
_OFF_X = np.array([1, 1, 0, -1, -1, -1, 0, 1], dtype=np.int64)
_OFF_Y = np.array([0, -1, -1, -1, 0, 1, 1, 1], dtype=np.int64)


# ------------------------------------------------------------------- vectorised exp and log
# The weights tau^alpha * eta^beta of Eq. 2 are recomputed for every edge once per iteration
# (alpha and beta change every iteration, Eqs. 5-6): one log and one exp per edge. Inside numba,
# np.exp and np.log are scalar libm calls that keep LLVM from vectorising the loop (Intel's SVML,
# which would vectorise them, is not available with the PyPI builds of llvmlite). The two
# functions below are branch-free loops of arithmetic and bit operations that LLVM turns into
# SIMD code; they agree with NumPy to within a few units in the last place (tests/test_engine.py).
# exp: Cody-Waite reduction x = k ln 2 + r, |r| <= ln 2 / 2, a degree-13 Taylor polynomial for
# exp(r) and 2^k assembled from its exponent bits. log: x = m 2^e with m in [sqrt(1/2), sqrt(2))
# read from the bits, log m = 2 atanh((m - 1) / (m + 1)) as an odd series in s = (m-1)/(m+1).
_LOG2E = 1.4426950408889634
_LN2_HI = 0.6931471803691238  # ln 2 split so that k * _LN2_HI is exact for |k| < 2**11
_LN2_LO = 1.9082149292705877e-10
_EXP_MIN = -708.0  # exp(x) is reported as 0 below this (float64 normal range)
_EXP_MAX = 709.0
_MANT = 0x000FFFFFFFFFFFFF
_ONE_BITS = 0x3FF0000000000000


@nb.njit(cache=True, fastmath={"contract"})  # fused multiply-adds, no other licence
def exp_into(x, out, bits):  # pragma: no cover - compiled
    """``out[:] = exp(x)``, 0 where ``x < -708`` (``-inf`` included), ``exp(709)`` above 709.

    ``x``, ``out``: float64 arrays of equal length (the same array works too, but LLVM's alias
    check then takes the scalar loop); ``bits``: an int64 work array of that length."""
    n = x.shape[0]
    for e in range(n):
        xe = x[e]
        xc = min(max(xe, _EXP_MIN), _EXP_MAX)
        k = np.floor(xc * _LOG2E + 0.5)
        r = (xc - k * _LN2_HI) - k * _LN2_LO
        p = 1.0 / 6227020800.0
        p = p * r + 1.0 / 479001600.0
        p = p * r + 1.0 / 39916800.0
        p = p * r + 1.0 / 3628800.0
        p = p * r + 1.0 / 362880.0
        p = p * r + 1.0 / 40320.0
        p = p * r + 1.0 / 5040.0
        p = p * r + 1.0 / 720.0
        p = p * r + 1.0 / 120.0
        p = p * r + 1.0 / 24.0
        p = p * r + 1.0 / 6.0
        p = p * r + 0.5
        p = p * r + 1.0
        p = p * r + 1.0
        bits[e] = (np.int64(k) + 1023) << 52
        out[e] = p if xe >= _EXP_MIN else 0.0
    scale = bits.view(np.float64)
    for e in range(n):
        out[e] *= scale[e]


@nb.njit(cache=True, error_model="numpy", fastmath={"contract"})  # m + 1 > 1: no zero check
def log_into(x, out, bits):  # pragma: no cover - compiled
    """``out[:] = log(x)`` for positive normal ``x`` (the pheromone is floored well above the
    subnormal range). ``bits``: an int64 work array of the same length."""
    n = x.shape[0]
    xb = x.view(np.int64)
    for e in range(n):
        bits[e] = (xb[e] & _MANT) | _ONE_BITS
    mant = bits.view(np.float64)
    for e in range(n):
        m = mant[e]
        big = m > _SQRT2
        m = m * 0.5 if big else m
        k = np.float64(((xb[e] >> 52) & 0x7FF) - (1022 if big else 1023))
        s = (m - 1.0) / (m + 1.0)
        s2 = s * s
        q = 1.0 / 23.0
        q = q * s2 + 1.0 / 21.0
        q = q * s2 + 1.0 / 19.0
        q = q * s2 + 1.0 / 17.0
        q = q * s2 + 1.0 / 15.0
        q = q * s2 + 1.0 / 13.0
        q = q * s2 + 1.0 / 11.0
        q = q * s2 + 1.0 / 9.0
        q = q * s2 + 1.0 / 7.0
        q = q * s2 + 1.0 / 5.0
        q = q * s2 + 1.0 / 3.0
        q = q * s2 + 1.0
        out[e] = k * _LN2_HI + (k * _LN2_LO + 2.0 * s * q)


# ---------------------------------------------------------------------------------- path helpers
@nb.njit(cache=True, inline="always")
def _dir_between(a, b, width):
    """Direction index of the king move a -> b (flat cells), -1 if not adjacent."""
    dx = b % width - a % width
    dy = b // width - a // width
    if dx == 1 and dy == 0:
        return 0
    if dx == 1 and dy == -1:
        return 1
    if dx == 0 and dy == -1:
        return 2
    if dx == -1 and dy == -1:
        return 3
    if dx == -1 and dy == 0:
        return 4
    if dx == -1 and dy == 1:
        return 5
    if dx == 0 and dy == 1:
        return 6
    if dx == 1 and dy == 1:
        return 7
    return -1


@nb.njit(cache=True)
def path_stats(path, n, width, costs):  # pragma: no cover - compiled
    """Length and number of inflection points of ``path[:n]``."""
    length = 0.0
    turns = 0
    prev = -1
    for k in range(n - 1):
        d = _dir_between(path[k], path[k + 1], width)
        length += costs[d]
        if prev >= 0 and d != prev:
            turns += 1
        prev = d
    return length, turns


@nb.njit(cache=True)
def _near_count(path, n, near_free):  # pragma: no cover - compiled
    """E_k of the IACA fitness: path cells with no obstacle among their 8 neighbours."""
    e = 0
    for k in range(n):
        if near_free[path[k]]:
            e += 1
    return e


@nb.njit(cache=True)
def _remove_loops(path, n, pos):  # pragma: no cover - compiled
    """Cut every loop of ``path[:n]`` in place (keep the first visit, jump past the last).

    ``pos`` must be all -1 on entry and is left so."""
    orig = path[:n].copy()
    for k in range(n):
        pos[orig[k]] = k
    out = 0
    k = 0
    while k < n:
        c = orig[k]
        path[out] = c
        out += 1
        k = pos[c] + 1
    for k in range(n):
        pos[orig[k]] = -1
    return out


@nb.njit(cache=True)
def _shortcut_corners(path, pdir, n, nbr, pos, scratch, scratch_dir):  # pragma: no cover
    """Greedy corner shortcuts on the ant's own path: from each node jump to the farthest later
    node that is a legal king move away. Strictly shortens any detour. ``pdir`` (the move into
    each node) is kept up to date; returns the new node count. ``pos`` must be all -1 on entry
    and is left so; ``scratch``/``scratch_dir`` are work buffers of at least ``n``."""
    buf = scratch[:n]  # views of preallocated memory: no allocation per ant
    bdir = scratch_dir[:n]
    buf[:] = path[:n]
    bdir[:] = pdir[:n]
    for k in range(n):
        pos[buf[k]] = k
    out = 0
    k = 0
    while k < n - 1:
        path[out] = buf[k]
        out += 1
        best = k + 1
        best_d = bdir[k + 1]
        uc = np.uint64(buf[k])  # unsigned indices: no negative-index wrap-around code
        for d in range(8):
            v = nbr[uc, d]
            if v >= 0:
                q = pos[np.uint64(v)]
                if q > best:
                    best = q
                    best_d = d
        pdir[out] = best_d
        k = best
    path[out] = buf[n - 1]
    out += 1
    for k in range(n):
        pos[buf[k]] = -1
    return out


@nb.njit(cache=True)
def _segment_ok(a, d, count, nbr):  # pragma: no cover - compiled
    c = a
    for _ in range(count):
        c = nbr[c, d]
        if c < 0:
            return -1
    return c


@nb.njit(cache=True)
def _connection(a, b, width, eight, first):  # pragma: no cover - compiled
    """Two-segment connection from a to b: (d1, n1, d2, n2). ``first`` 0 puts the diagonal (or,
    4-connected, the horizontal) segment first, 1 the other one."""
    dx = b % width - a % width
    dy = b // width - a // width
    sx = 1 if dx > 0 else (-1 if dx < 0 else 0)
    sy = 1 if dy > 0 else (-1 if dy < 0 else 0)
    ax, ay = abs(dx), abs(dy)
    if eight:
        nd = min(ax, ay)
        ns = max(ax, ay) - nd
        ddiag = _dir_of(sx, sy)
        if ax >= ay:
            dstr = _dir_of(sx, 0)
        else:
            dstr = _dir_of(0, sy)
        if first == 0:
            return ddiag, nd, dstr, ns
        return dstr, ns, ddiag, nd
    dh = _dir_of(sx, 0)
    dv = _dir_of(0, sy)
    if first == 0:
        return dh, ax, dv, ay
    return dv, ay, dh, ax


@nb.njit(cache=True, inline="always")
def _dir_of(sx, sy):
    if sx == 0 and sy == 0:
        return 0
    if sy == 0:
        return 0 if sx > 0 else 4
    if sx == 0:
        return 6 if sy > 0 else 2
    if sx > 0:
        return 7 if sy > 0 else 1
    return 5 if sy > 0 else 3


@nb.njit(cache=True)
def _taut_pass(path, n, nbr, width, costs, eight, pos):  # pragma: no cover - compiled
    """One pass of two-segment shortcuts over ``path[:n]``: from each node, replace the sub-path
    to the farthest later node by a straight-then-diagonal (or diagonal-then-straight) connection
    when that connection is legal and strictly shorter. Geometric smoothing of the
    ant's own path, not a search. Returns (new n, improved)."""
    prefix = np.empty(n, np.float64)
    prefix[0] = 0.0
    for k in range(n - 1):
        prefix[k + 1] = prefix[k] + costs[_dir_between(path[k], path[k + 1], width)]
    out = np.empty(4 * n + 8, np.int64)
    m = 0
    i = 0
    improved = False
    while i < n - 1:
        out[m] = path[i]
        m += 1
        found = -1
        fd1 = 0
        fn1 = 0
        fd2 = 0
        fn2 = 0
        for j in range(n - 1, i + 1, -1):
            sub = prefix[j] - prefix[i]
            for first in range(2):
                d1, n1, d2, n2 = _connection(path[i], path[j], width, eight, first)
                cost = n1 * costs[d1] + n2 * costs[d2]
                if cost < sub - 1e-9:
                    mid = _segment_ok(path[i], d1, n1, nbr)
                    if mid >= 0 and _segment_ok(mid, d2, n2, nbr) == path[j]:
                        found = j
                        fd1, fn1, fd2, fn2 = d1, n1, d2, n2
                        break
            if found >= 0:
                break
        if found < 0:
            i += 1
            continue
        c = path[i]
        for _ in range(fn1):
            c = nbr[c, fd1]
            out[m] = c
            m += 1
        for _ in range(fn2):
            c = nbr[c, fd2]
            out[m] = c
            m += 1
        m -= 1  # path[found] is written again at the top of the loop
        i = found
        improved = True
    out[m] = path[n - 1]
    m += 1
    if m > path.shape[0]:
        m = n  # cannot happen for a strictly shorter path; keep the old one to be safe
        return m, False
    for k in range(m):
        path[k] = out[k]
    m = _remove_loops(path, m, pos)
    return m, improved


@nb.njit(cache=True)
def smooth(path, n, nbr, width, costs, eight, pos):  # pragma: no cover - compiled
    """Greedy shortcuts of ``path[:n]`` in place: corner shortcuts, then two-segment taut
    shortcuts until nothing improves. Returns the new node count (``pos``: all -1, n_cells)."""
    pdir = np.zeros(n, np.int64)
    _fill_dirs(path, n, width, pdir)
    n = _shortcut_corners(path, pdir, n, nbr, pos, np.empty(n, np.int64), np.empty(n, np.int64))
    for _ in range(4):
        n, improved = _taut_pass(path, n, nbr, width, costs, eight, pos)
        if not improved:
            break
    return n


@nb.njit(cache=True)
def _fitness(L, B, E, wL, wB, wE, L_wst, B_wst, E_wst):  # pragma: no cover - compiled
    """IACA path fitness F_k (SPEC 5.4): 1 for the best conceivable path, 0 for the worst."""
    s = 0.0
    if L_wst > 0:
        s += wL * L / L_wst
    if B_wst > 0:
        s += wB * B / B_wst
    if E_wst > 0:
        s += wE * E / E_wst
    low = np.exp(-(wL + wB + wE))
    if low >= 1.0:
        return 1.0
    return (np.exp(-s) - low) / (1.0 - low)


@nb.njit(cache=True)
def _elbow_mutation(
    path, n, nbr, width, costs, rng, mark, stamp, near_free, fw, worst
):  # pragma: no cover
    """IACA elbow mutation (SPEC 5.6) of ``path[:n]`` in place; returns the new node count.

    Picks a random triple of consecutive inflection points (P1, P2, P3) and moves P2 to
    P1 + P3 - P2; accepted when the rebuilt path is legal and simple and its fitness F
    (weights ``fw`` = (w_L, w_B, w_E), running maxima ``worst``) improves. The length is
    unchanged by construction, so turns and obstacle proximity decide."""
    # inflection point indices (start and goal count)
    idx = np.empty(n, np.int64)
    m = 0
    idx[m] = 0
    m += 1
    for k in range(1, n - 1):
        if _dir_between(path[k - 1], path[k], width) != _dir_between(path[k], path[k + 1], width):
            idx[m] = k
            m += 1
    idx[m] = n - 1
    m += 1
    if m < 3:
        return n
    t = int(rng.random() * (m - 2))
    i1, i2, i3 = idx[t], idx[t + 1], idx[t + 2]
    d12 = _dir_between(path[i1], path[i1 + 1], width)
    d23 = _dir_between(path[i2], path[i2 + 1], width)
    n12 = i2 - i1
    n23 = i3 - i2
    # new corner path: from P1 go n23 steps along d23, then n12 steps along d12
    new = np.empty(n, np.int64)
    stamp += 1
    for k in range(i1 + 1):
        new[k] = path[k]
        mark[path[k]] = stamp
    for k in range(i3, n):
        if mark[path[k]] == stamp:
            return n
        mark[path[k]] = stamp
    c = path[i1]
    w = i1 + 1
    for _ in range(n23):
        c = nbr[c, d23]
        if c < 0:
            return n
        new[w] = c
        w += 1
    for _ in range(n12):
        c = nbr[c, d12]
        if c < 0:
            return n
        new[w] = c
        w += 1
    if c != path[i3]:
        return n
    for k in range(i1 + 1, i3):
        if mark[new[k]] == stamp:
            return n
        mark[new[k]] = stamp
    for k in range(i3 + 1, n):
        new[k] = path[k]
    length, old_turns = path_stats(path, n, width, costs)
    _, new_turns = path_stats(new, n, width, costs)
    f_old = _fitness(length, old_turns, _near_count(path, n, near_free),
                     fw[0], fw[1], fw[2], worst[0], worst[1], worst[2])
    f_new = _fitness(length, new_turns, _near_count(new, n, near_free),
                     fw[0], fw[1], fw[2], worst[0], worst[1], worst[2])
    if not f_new > f_old:
        return n
    for k in range(n):
        path[k] = new[k]
    return n


# ---------------------------------------------------------------------------------- pheromone
@nb.njit(cache=True)
def _fill_dirs(path, n, width, pdir):  # pragma: no cover - compiled
    """``pdir[k]`` = direction of the move ``path[k-1] -> path[k]`` (k >= 1)."""
    for k in range(1, n):
        pdir[k] = _dir_between(path[k - 1], path[k], width)


@nb.njit(cache=True)
def _deposit(delta, nbr, path, pdir, n, amount, directed):  # pragma: no cover - compiled
    """Add ``amount`` to every edge of ``path[:n]`` (and the reverse edges unless directed)."""
    for k in range(1, n):
        d = pdir[k]
        delta[np.uint64(path[k - 1] * 8 + d)] += amount  # unsigned: no wrap-around code
        if not directed:
            delta[np.uint64(path[k] * 8 + ((d + 4) & 7))] += amount


@nb.njit(cache=True, inline="always")
def _flag_edge(flags, nbr, c, d, directed):
    flags[c * 8 + d] = True
    if not directed:
        flags[nbr[c, d] * 8 + ((d + 4) & 7)] = True


@nb.njit(cache=True)
def _turns(pdir, n):  # pragma: no cover - compiled
    t = 0
    for k in range(2, n):
        if pdir[k] != pdir[k - 1]:
            t += 1
    return t


# ---------------------------------------------------------------------------------- the kernel

@nb.njit(cache=True)
def _fallback_pick(i, vpad, mask, visited, ant_id, offs, total, u):  # pragma: no cover
    """The rare cases of :func:`_roulette8`, decided as the general step decides them: all
    candidate weights 0 (a uniform choice with the same ``u``) or ``u * total`` not below the
    total (the last candidate)."""
    last = -1
    nc = 0
    for d in range(8):
        if (mask >> d) & 1 and visited[i + vpad + offs[d]] != ant_id:
            last = d
            nc += 1
    if total > 0.0:
        return last
    pick = int(u * nc)
    for d in range(8):
        if (mask >> d) & 1 and visited[i + vpad + offs[d]] != ant_id:
            if pick == 0:
                return d
            pick -= 1
    return last


@nb.njit(cache=True, inline="always")
def _roulette8(i, vb, mask, visited, ant_id, w, o0, o1, o2, o3, o4, o5, o6, o7, u):
    """Eq. 2 roulette over the 8 directions of cell ``i`` at once (no loop).

    A direction ``d`` is a candidate when its bit is set in ``mask`` (a legal move) and its
    target is not yet visited: ``visited`` is padded, the target's slot is ``vb + o_d`` with
    ``vb`` the slot of ``i`` and ``o0 .. o7`` the index offsets of the 8 directions (unsigned).
    The running sums of the candidate weights are formed as a balanced tree (three additions
    deep instead of eight), which keeps them non-decreasing, so the first direction whose
    running sum exceeds ``u * total`` is a candidate with a positive weight.
    Returns ``(number of candidates, chosen direction, total weight)``; the direction is -1
    when there is no candidate, when ``total`` is 0, or when ``u * total`` is not below the
    total (rounding, or weights so large that they overflowed): :func:`_fallback_pick` then
    decides.
    """
    base = np.uint64(i * 8)  # unsigned indices: no negative-index wrap-around code
    f0 = ((mask & 1) != 0) & (visited[vb + o0] != ant_id)
    f1 = ((mask & 2) != 0) & (visited[vb + o1] != ant_id)
    f2 = ((mask & 4) != 0) & (visited[vb + o2] != ant_id)
    f3 = ((mask & 8) != 0) & (visited[vb + o3] != ant_id)
    f4 = ((mask & 16) != 0) & (visited[vb + o4] != ant_id)
    f5 = ((mask & 32) != 0) & (visited[vb + o5] != ant_id)
    f6 = ((mask & 64) != 0) & (visited[vb + o6] != ant_id)
    f7 = ((mask & 128) != 0) & (visited[vb + o7] != ant_id)
    a0 = w[base] if f0 else 0.0
    a1 = w[base + np.uint64(1)] if f1 else 0.0
    a2 = w[base + np.uint64(2)] if f2 else 0.0
    a3 = w[base + np.uint64(3)] if f3 else 0.0
    a4 = w[base + np.uint64(4)] if f4 else 0.0
    a5 = w[base + np.uint64(5)] if f5 else 0.0
    a6 = w[base + np.uint64(6)] if f6 else 0.0
    a7 = w[base + np.uint64(7)] if f7 else 0.0
    nc = np.int64(f0) + np.int64(f1) + np.int64(f2) + np.int64(f3)
    nc += np.int64(f4) + np.int64(f5) + np.int64(f6) + np.int64(f7)
    s01 = a0 + a1
    s23 = a2 + a3
    s45 = a4 + a5
    s67 = a6 + a7
    s03 = s01 + s23
    s47 = s45 + s67
    total = s03 + s47
    r = u * total
    sel = np.int64(a0 <= r) + np.int64(s01 <= r) + np.int64(s01 + a2 <= r)
    sel += np.int64(s03 <= r) + np.int64(s03 + a4 <= r) + np.int64(s03 + s45 <= r)
    sel += np.int64(s03 + (s45 + a6) <= r)
    if not (total > 0.0 and r < total):  # no weight, or u * total rounded up (or overflowed)
        sel = -1
    return nc, sel, total

@nb.njit(cache=True)
def run_colony(
    nbr, costs, width, start, goal, eta, near_free,
    alpha_s, beta_s, zeta_s, q0_s, zeta_stag, iopt, fopt, rng,
):  # pragma: no cover - compiled
    """Run a colony; see the module docstring.

    Parameters
    ----------
    nbr : int32 (n, 8)
        Move table of :meth:`GridMap.neighbor_table`.
    costs : float64 (8,)
        Step cost per direction.
    width, start, goal : int
        Map width and flat start/goal cells.
    eta : float64 (n * 8,)
        Heuristic value of every edge (any positive per-source scale).
    near_free : bool (n,)
        Cells with no obstacle in their 8-neighbourhood (the IACA E criterion).
    alpha_s, beta_s, zeta_s, q0_s : float64 (iterations,)
        Per-iteration alpha, beta (Eqs. 5-6), retention zeta (Eq. 7 or evaporation schedule)
        and ACS q0.
    zeta_stag : float64 (iterations + 1,)
        Retention by number of iterations without improvement (stagnation trigger).
    iopt, fopt : int64 / float64 arrays
        Options, indices ``I_*`` / ``F_*`` of this module.
    rng : numpy.random.Generator

    Returns
    -------
    best_path : int64 array
    best_len : float (inf if no ant ever arrived)
    hist : float64 (4, iterations_run): iteration-best, best-so-far, mean, arrival rate
    ant_steps : int

    Notes
    -----
    The weights ``tau**alpha * eta**beta`` of Eq. 2 are recomputed for every edge once per
    iteration with the vectorised ``log``/``exp`` of this module (:func:`log_into`, on
    maps with many more edges than ants: on first use, edge by edge). The common case (roulette
    with cached weights: every variant but ``iaca`` and ``iaca-grid``) takes the fast step: the
    8 directions of a cell at once in :func:`_roulette8`, with neighbours found by index offsets
    on a padded visited array and unsigned indices (numba then emits no negative-index code).
    """
    n_cells = nbr.shape[0]
    n_edges = n_cells * 8
    K = iopt[I_ANTS]
    T = iopt[I_ITERATIONS]
    acs = iopt[I_TRANSITION] == 1
    rollback = iopt[I_ROLLBACK] == 1
    budget = iopt[I_BUDGET]
    deadlock = iopt[I_DEADLOCK]
    dep_fit = iopt[I_DEPOSIT_QTY] == 1
    dep_ants = iopt[I_DEPOSIT_ANTS]
    directed = iopt[I_DIRECTED] == 1
    stag_trigger = iopt[I_ZETA_TRIGGER] == 1
    mmas = iopt[I_MMAS] == 1
    elbow = iopt[I_ELBOW] == 1
    local_search = iopt[I_LOCAL_SEARCH] == 1
    normalize = iopt[I_NORMALIZE] == 1
    shortcut_ants = iopt[I_SHORTCUT_ANTS] == 1
    max_steps = iopt[I_MAX_STEPS]
    turn_h = iopt[I_TURN_HEURISTIC] == 1
    Q2 = fopt[F_Q2]
    phi1 = fopt[F_PHI1]
    phi2 = fopt[F_PHI2]
    gx = goal % width
    gy = goal // width
    Q = fopt[F_Q]
    floor = fopt[F_FLOOR]
    psi = fopt[F_PSI]
    elitist = fopt[F_ELITIST]
    mmas_ratio = fopt[F_MMAS_RATIO]
    p_mut = fopt[F_P_MUTATION]
    wL = fopt[F_W_L]
    wB = fopt[F_W_B]
    wE = fopt[F_W_E]
    time_limit = fopt[F_TIME_LIMIT]

    lazy = n_edges > 64 * K  # weights on first use (large maps), else all once per iteration
    # compact adjacency (the legal directions of every cell, for the general step) and, for
    # the fast step, the same as bit masks and the direction to an adjacent goal
    deg = np.zeros(n_cells, np.int64)
    adj = np.empty((n_cells, 8), np.int64)
    adj_j = np.empty((n_cells, 8), np.int64)
    mask8 = np.zeros(n_cells, np.int64)
    goal_dir = np.full(n_cells, -1, np.int64)
    eight = False
    for c in range(n_cells):
        for d in range(8):
            j = nbr[c, d]
            if j >= 0:
                adj[c, deg[c]] = d
                adj_j[c, deg[c]] = j
                deg[c] += 1
                mask8[c] |= 1 << d
                if j == goal:
                    goal_dir[c] = d
                if d & 1:
                    eight = True
    # log eta on legal edges; ``illegal`` is -inf on the others, which makes their weight 0
    legal = np.zeros(n_edges)
    illegal = np.full(n_edges, -np.inf)
    leta = np.zeros(n_edges)
    for e in range(n_edges):
        if eta[e] > 0:
            legal[e] = 1.0
            illegal[e] = 0.0
            leta[e] = np.log(eta[e])
    # fast step (roulette, weights cached per edge): neighbour offsets, visited stamps padded
    # by a row and a cell on both sides so that i + offset stays inside
    # (no other random draw may come between two steps: the fast step draws one ahead)
    fast = not (acs or turn_h or lazy or elbow) and iopt[I_GENERAL_STEP] == 0
    offs = np.empty(8, np.int64)
    for d in range(8):
        offs[d] = _OFF_X[d] + _OFF_Y[d] * width
    vpad = width + 1
    # (as unsigned integers: i + vpad + offset wraps round to the right slot)
    uoffs = offs.astype(np.uint64)
    o0, o1, o2, o3, o4, o5, o6, o7 = (uoffs[0], uoffs[1], uoffs[2], uoffs[3],
                                      uoffs[4], uoffs[5], uoffs[6], uoffs[7])

    # weights: all edges once per iteration on small maps, lazily (first use) on large ones
    tau = np.full(n_edges, fopt[F_TAU0])
    lw = np.empty(n_edges)  # log of the weights: alpha * log(tau) + beta * log(eta)
    ibits = np.empty(n_edges, np.int64)  # work array of the vectorised exp/log
    delta = np.zeros(n_edges)
    psi_mul = np.ones(n_edges)  # product of psi over this iteration's escapes per edge
    zero_flag = np.zeros(n_edges, np.bool_)
    w = np.zeros(n_edges)
    w_stamp = np.full(n_edges, -1, np.int64)
    visited = np.zeros(n_cells + 2 * (width + 1), np.int64)  # slot of cell c: c + vpad
    pos = np.full(n_cells, -1, np.int64)
    mark = np.zeros(n_cells, np.int64)
    mstamp = 0

    cap = n_cells + 2
    path = np.empty(cap, np.int64)
    pdir = np.zeros(cap, np.int64)
    scratch = np.empty(cap, np.int64)
    scratch_dir = np.empty(cap, np.int64)
    branch = np.empty(cap, np.int64)
    ab_c = np.empty(budget + 1, np.int64)
    ab_d = np.empty(budget + 1, np.int64)
    ib_path = np.empty(cap, np.int64)
    ib_dir = np.zeros(cap, np.int64)
    best_path = np.empty(cap, np.int64)
    best_dir = np.zeros(cap, np.int64)
    best_n = 0
    best_len = np.inf
    cand = np.empty(8, np.int64)
    cand_w = np.empty(8, np.float64)

    hist = np.full((4, T), np.nan)
    ant_steps = 0
    stagnation = 0
    L_wst = 0.0
    B_wst = 0.0
    E_wst = 0.0
    fw = np.zeros(3)
    worst = np.zeros(3)
    ant_id = 0
    t_start = fopt[F_T0]
    if time_limit > 0 and t_start <= 0:
        with nb.objmode(t_start="float64"):
            t_start = _now()
    iters_done = 0
    t_last = t_start
    per_ant_clock = False  # the first iteration always runs whole; then as its cost says

    turn_eta = np.zeros(n_cells * 5 if turn_h else 0)
    u_next = rng.random() if fast else 0.0  # the fast step's next uniform, drawn ahead
    turn_beta = np.nan
    for it in range(T):
        alpha = alpha_s[it]
        beta = beta_s[it]
        if stag_trigger:
            zeta = zeta_stag[min(stagnation, T)]
        else:
            zeta = zeta_s[it]
        q0 = q0_s[it]
        ib_len = np.inf
        ib_n = 0
        arrived = 0
        sum_len = 0.0
        touched_any = False
        if turn_h and beta != turn_beta:
            # eta = (Q2 / (d_goal + phi1 * theta + phi2 * [turn]))^beta for every cell and
            # turn of k * 45 degrees (k = 0..4), rebuilt only when beta changes
            for c in range(n_cells):
                dgoal = np.hypot(c % width - gx, c // width - gy)
                for k in range(5):
                    theta = k * (np.pi / 4)
                    turn = phi2 if theta > 0 else 0.0
                    den = dgoal + phi1 * theta + turn  # 0 only on the goal: never a candidate
                    turn_eta[c * 5 + k] = (Q2 / den) ** beta if den > 0 else 0.0
            turn_beta = beta
        if not lazy:
            # w = tau^alpha * eta^beta (Eq. 2) on every edge, in three vectorised passes
            log_into(tau, lw, ibits)
            for e in range(n_edges):
                lw[e] = alpha * lw[e] + beta * leta[e] + illegal[e]
            exp_into(lw, w, ibits)  # distinct arrays: LLVM's alias check keeps the SIMD path

        out_of_time = False
        ran = 0
        for _ant in range(K):
            # the clock costs microseconds: read it between ants only when iterations are slow
            if per_ant_clock:
                with nb.objmode(now_ant="float64"):
                    now_ant = _now()
                if now_ant - t_start > time_limit:
                    out_of_time = True
                    break
            ran += 1
            ant_id += 1
            visited[start + vpad] = ant_id
            path[0] = start
            p = 0
            L = 0.0
            pops = 0
            n_ab = 0
            success = False
            gave_up = False
            moves = 0
            i = start
            while True:
                if i == goal:
                    success = True
                    break
                if moves >= max_steps:
                    gave_up = True
                    break
                if fast:
                    ui = np.uint64(i)  # unsigned indices: no negative-index wrap-around code
                    chosen = goal_dir[ui]
                    if chosen >= 0:
                        nc = 2  # the goal is next: not a dead end
                    else:
                        nc, chosen, total = _roulette8(
                            i, np.uint64(i + vpad), mask8[ui], visited, ant_id, w,
                            o0, o1, o2, o3, o4, o5, o6, o7, u_next
                        )
                        if nc > 0:
                            if chosen < 0:
                                chosen = _fallback_pick(i, vpad, mask8[i], visited, ant_id,
                                                        offs, total, u_next)
                            # consumed: draw the next one now, so that the call overlaps the
                            # next step's loads; a dead end consumes none, as in the general
                            # step, which draws only when there is a candidate
                            u_next = rng.random()
                    if nc > 0:
                        uc = np.uint64(chosen)
                        branch[np.uint64(p)] = nc
                        i = i + offs[uc]
                        visited[np.uint64(i + vpad)] = ant_id
                        L += costs[uc]
                        p += 1
                        up = np.uint64(p)
                        path[up] = i
                        pdir[up] = chosen
                        moves += 1
                        continue
                    # dead end (SPEC 6.3)
                    if (not rollback) or pops >= budget or p == 0:
                        break  # deadlock
                    dprev = pdir[p]
                    prev = path[p - 1]
                    ab_c[n_ab] = prev
                    ab_d[n_ab] = dprev
                    n_ab += 1
                    L -= costs[dprev]
                    p -= 1
                    pops += 1
                    i = prev
                    continue
                nc = 0
                goal_d = -1
                total = 0.0
                base = i * 8
                ui = np.uint64(i)
                for k in range(deg[ui]):
                    j = adj_j[ui, k]
                    if visited[np.uint64(j + vpad)] == ant_id:
                        continue
                    d = adj[ui, k]
                    if j == goal:
                        goal_d = d
                        break
                    e = np.uint64(base + d)
                    if lazy and w_stamp[e] != it:
                        w_stamp[e] = it
                        w[e] = np.exp(alpha * np.log(tau[e]) + beta * leta[e]) * legal[e]
                    we = w[e]
                    if turn_h:
                        # direction-dependent heuristic: by target cell and turn class
                        k_turn = 0
                        if p > 0:
                            diff = abs(d - pdir[p])
                            k_turn = min(diff, 8 - diff)
                        # w[e] is tau^alpha here: this variant's edge table eta is all ones
                        we = w[e] * turn_eta[j * 5 + k_turn]
                    cand[nc] = d
                    cand_w[nc] = we
                    total += we
                    nc += 1
                if goal_d >= 0:
                    chosen = goal_d
                    nc = 2  # not a dead end; the exact count does not matter at the goal
                elif nc == 0:
                    # dead end (SPEC 6.3)
                    if (not rollback) or pops >= budget or p == 0:
                        break  # deadlock
                    dprev = pdir[p]
                    prev = path[p - 1]
                    ab_c[n_ab] = prev
                    ab_d[n_ab] = dprev
                    n_ab += 1
                    L -= costs[dprev]
                    p -= 1
                    pops += 1
                    i = prev
                    continue
                else:
                    chosen = cand[nc - 1]
                    if acs and rng.random() <= q0:
                        bw = -1.0
                        nt = 0
                        for q in range(nc):
                            if cand_w[q] > bw:
                                bw = cand_w[q]
                                nt = 1
                            elif cand_w[q] == bw:
                                nt += 1
                        pick = int(rng.random() * nt) if nt > 1 else 0
                        for q in range(nc):
                            if cand_w[q] == bw:
                                if pick == 0:
                                    chosen = cand[q]
                                    break
                                pick -= 1
                    elif total > 0.0:
                        r = rng.random() * total
                        acc = 0.0
                        for q in range(nc):
                            acc += cand_w[q]
                            if r < acc:
                                chosen = cand[q]
                                break
                    else:
                        chosen = cand[int(rng.random() * nc)]
                branch[p] = nc
                i = nbr[i, chosen]
                visited[i + vpad] = ant_id
                L += costs[chosen]
                p += 1
                path[p] = i
                pdir[p] = chosen
                moves += 1

            ant_steps += moves
            if gave_up:
                continue
            if not success:
                # deadlock (SPEC 6.3): zero the dead-end branch ("set to zero")
                if deadlock == 1:
                    touched_any = True
                    for q in range(n_ab):
                        _flag_edge(zero_flag, nbr, ab_c[q], ab_d[q], directed)
                    last_branch = 0
                    for q in range(p - 1, -1, -1):
                        if branch[q] >= 2:
                            last_branch = q
                            break
                    for q in range(last_branch + 1, p + 1):
                        _flag_edge(zero_flag, nbr, path[q - 1], pdir[q], directed)
                elif deadlock == 2:
                    touched_any = True
                    if n_ab > 0:
                        _flag_edge(zero_flag, nbr, ab_c[n_ab - 1], ab_d[n_ab - 1], directed)
                    elif p > 0:
                        _flag_edge(zero_flag, nbr, path[p - 1], pdir[p], directed)
                continue

            n = p + 1
            changed = False
            if shortcut_ants:
                n2 = _shortcut_corners(path, pdir, n, nbr, pos, scratch, scratch_dir)
                if n2 != n:
                    n = n2
                    L = 0.0
                    for q in range(1, n):
                        L += costs[pdir[q]]
            if elbow and n >= 3 and rng.random() < p_mut:
                # running maxima including this ant, so that F is defined for it
                fw[0], fw[1], fw[2] = wL, wB, wE
                worst[0] = max(L_wst, L)
                worst[1] = max(B_wst, _turns(pdir, n))
                worst[2] = max(E_wst, _near_count(path, n, near_free))
                mstamp += 1
                _elbow_mutation(path, n, nbr, width, costs, rng, mark, mstamp, near_free, fw, worst)
                mstamp += 1
                changed = True
            if changed:
                _fill_dirs(path, n, width, pdir)
                L = 0.0
                for q in range(1, n):
                    L += costs[pdir[q]]
            arrived += 1
            sum_len += L
            # concave obstacle escaped without deadlock: gradual reduction of abandoned edges
            if n_ab > 0 and psi < 1.0:
                touched_any = True
                for q in range(n_ab):
                    psi_mul[ab_c[q] * 8 + ab_d[q]] *= psi
                    if not directed:
                        psi_mul[nbr[ab_c[q], ab_d[q]] * 8 + ((ab_d[q] + 4) & 7)] *= psi
            if dep_ants == 0:
                if dep_fit:
                    B = _turns(pdir, n)
                    E = _near_count(path, n, near_free)
                    L_wst = max(L_wst, L)
                    B_wst = max(B_wst, B)
                    E_wst = max(E_wst, E)
                    amount = Q * _fitness(L, B, E, wL, wB, wE, L_wst, B_wst, E_wst)
                else:
                    amount = Q / L
                _deposit(delta, nbr, path, pdir, n, amount, directed)
            if L < ib_len - 1e-12:
                ib_len = L
                ib_n = n
                for q in range(n):
                    ib_path[q] = path[q]
                    ib_dir[q] = pdir[q]

        # ---------------------------------------------------------------- iteration bookkeeping
        if ib_n > 0 and local_search:
            ib_n = smooth(ib_path, ib_n, nbr, width, costs, eight, pos)
            _fill_dirs(ib_path, ib_n, width, ib_dir)
            ib_len = 0.0
            for q in range(1, ib_n):
                ib_len += costs[ib_dir[q]]
        improved = False
        if ib_n > 0 and ib_len < best_len - 1e-9:
            best_len = ib_len
            best_n = ib_n
            for q in range(ib_n):
                best_path[q] = ib_path[q]
                best_dir[q] = ib_dir[q]
            improved = True
        if improved:
            stagnation = 0
        else:
            stagnation += 1
        if dep_ants == 1 and ib_n > 0:
            _deposit(delta, nbr, ib_path, ib_dir, ib_n, Q / ib_len, directed)
        elif dep_ants == 2 and best_n > 0:
            _deposit(delta, nbr, best_path, best_dir, best_n, Q / best_len, directed)
        if elitist > 0 and best_n > 0:
            _deposit(delta, nbr, best_path, best_dir, best_n, elitist * Q / best_len, directed)

        # ---------------------------------------------------------------- pheromone update
        # Eq. 3: tau <- zeta * tau + delta; then gradual reduction, deadlock zeroing, floor
        tmax = np.inf
        tmin = floor
        if mmas and best_n > 0:
            tmax = Q / (max(1.0 - zeta, 1e-3) * best_len)
            tmin = max(tmax / mmas_ratio, floor)
        if touched_any:  # gradual reduction (psi) and deadlock zeroing, branch-free
            for e in range(n_edges):
                t = (zeta * tau[e] + delta[e]) * psi_mul[e]
                t = floor if zero_flag[e] else t
                tau[e] = max(min(t, tmax), tmin)
            psi_mul[:] = 1.0
            zero_flag[:] = False
        else:
            for e in range(n_edges):
                tau[e] = max(min(zeta * tau[e] + delta[e], tmax), tmin)
        delta[:] = 0.0
        if normalize:
            tm = 0.0
            for e in range(n_edges):
                if legal[e] > 0 and tau[e] > tm:
                    tm = tau[e]
            for e in range(n_edges):
                tau[e] = max(tau[e] / tm, floor)
            for q in range(1, best_n):
                d = best_dir[q]
                tau[best_path[q - 1] * 8 + d] = 1.0
                if not directed:
                    tau[best_path[q] * 8 + ((d + 4) & 7)] = 1.0

        if out_of_time and ran == 0:
            break  # the limit fell between iterations: nothing of this one to record
        hist[0, it] = ib_len if ib_n > 0 else np.nan
        hist[1, it] = best_len if best_n > 0 else np.nan
        hist[2, it] = sum_len / arrived if arrived > 0 else np.nan
        hist[3, it] = arrived / ran if ran > 0 else 0.0
        iters_done = it + 1
        if out_of_time:
            break
        if time_limit > 0:
            with nb.objmode(now="float64"):
                now = _now()
            if now - t_start > time_limit:
                break
            per_ant_clock = now - t_last > 1e-3
            t_last = now

    return best_path[:best_n].copy(), best_len, hist[:, :iters_done].copy(), ant_steps


def _now() -> float:
    import time

    return time.perf_counter()
