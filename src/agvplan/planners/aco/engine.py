"""The compiled ant colony engine shared by every colony variant (SPEC 2, 4, 5, 6).

A colony run is compiled code driven from Python in chunks: :func:`colony_setup` builds the
run's tables (:class:`ColonyState`), :func:`colony_chunk` runs ants until a budget of ant moves
is spent (then returns to Python, which checks the time limit, reports progress and lets
Ctrl-C through; with ``stop`` it closes an iteration cut short by the time limit).
:func:`run_colony` is that loop. The phases of an iteration are helpers of this file: ant
construction with the transition rule of Eq. 2 (roulette) or the ACS pseudo-random-proportional
rule and the dead-end rollback of SPEC 6.3 (the inner loop of :func:`colony_chunk`, with
:func:`_roulette8` and :func:`_candidates`), the deadlock rules (:func:`_on_deadlock`), an arriving ant's
shortcuts, elbow mutation, gradual reduction and deposit (:func:`_on_arrival`), the
iteration-best and elitist deposits (:func:`_end_iteration`), and the evaporation of Eq. 3 with
the max-min bounds (:func:`_evaporate_dense`, :func:`_evaporate_sparse`).
Variants differ only in their :class:`ColonyOptions` and the per-iteration
:class:`Schedules` built in Python (:mod:`agvplan.planners.aco.colony`); no Python object
enters the loops. All randomness comes from the one ``numpy.random.Generator`` passed in.

Pheromone lives on directed edges ``tau[cell * 8 + d]`` (``d`` indexes
:data:`agvplan.grid.DIRECTIONS`); undirected deposits write both ``(i -> j)`` and ``(j -> i)``.
Memory: on maps with many more edges than ants (``lazy``), the engine keeps per edge only the
pheromone and the log heuristic (16 bytes); the transition weights are computed on use and the
deposits, reductions and deadlock zeroings of an iteration go to a small hash table of the
edges they touch. Small maps keep dense per-edge tables and vectorised passes.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any, NamedTuple

import numba as nb
import numpy as np

__all__ = [
    "ColonyOptions", "ColonyProblem", "ColonyRun", "ColonyState", "Schedules", "Touched",
    "colony_chunk", "colony_result", "colony_setup", "exp_into", "log_into",
    "log_table", "options", "path_stats", "run_colony", "smooth",
]


# For helpers called per ant or per edge that take arrays and allocate nothing: compiled
# without numba's reference counting, which otherwise counts every array argument per call.
_NO_NRT: dict[str, Any] = {"_nrt": False}


class ColonyOptions(NamedTuple):
    """The colony kernel's options (one typed record; numba compiles it as a tuple).

    Build it with :func:`options`, which converts every value to its field's type (a field
    given as a wrong type would make numba compile another version of the kernel)."""

    ants: int = 1  #: K, ants per iteration
    iterations: int = 1  #: iterations
    acs: bool = False  #: ACS pseudo-random-proportional rule (else the roulette of Eq. 2)
    rollback: bool = False  #: step back from a dead end (SPEC 6.3); else the ant fails
    budget: int = 0  #: rollback pops per ant
    deadlock: int = 0  #: pheromone zeroed on deadlock: 0 none, 1 dead-end branch, 2 last edge
    deposit_fitness: bool = False  #: deposit Q * F_k (IACA fitness) instead of Q / L_k
    deposit_ants: int = 0  #: who deposits: 0 every arriving ant, 1 iteration-best, 2 best-so-far
    directed: bool = False  #: deposit on i -> j only
    stagnation_trigger: bool = False  #: zeta by iterations without improvement
    mmas: bool = False  #: max-min pheromone bounds
    elbow: bool = False  #: IACA elbow mutation
    local_search: bool = False  #: taut shortcuts of the iteration-best path before deposit
    normalize: bool = False  #: IACA replication: tau to [0, 1], best-path edges to 1
    shortcut_ants: bool = False  #: corner shortcuts on every arriving ant's own path
    max_steps: int = 1  #: moves an ant may make before it gives up (no deadlock rule applies)
    turn_heuristic: bool = False  #: eta = Q2 / (d_goal + phi1 theta + phi2 [turn]) (IACA-grid)
    general_step: bool = False  #: never take the fast 8-direction step (tests compare them)
    dense_tables: bool = False  #: dense deposit tables also on large maps (tests compare them)
    Q: float = 1.0  #: deposit intensity
    tau0: float = 1.0  #: initial pheromone
    floor: float = 1e-12  #: pheromone floor ("zero")
    psi: float = 1.0  #: factor on abandoned edges of ants that escaped a dead end
    elitist: float = 0.0  #: extra deposit weight of the best-so-far path
    mmas_ratio: float = 50.0  #: tau_max / tau_min
    p_mutation: float = 0.0  #: elbow mutation probability per ant
    w_L: float = 0.0  #: IACA fitness weight of the length
    w_B: float = 0.0  #: IACA fitness weight of the inflection points
    w_E: float = 0.0  #: IACA fitness weight of obstacle proximity
    Q2: float = 0.0  #: numerator of the turning-cost heuristic
    phi1: float = 0.0  #: weight of the turning angle
    phi2: float = 0.0  #: penalty of any turn


def options(**values: int | float | bool) -> ColonyOptions:
    """A :class:`ColonyOptions` with ``values`` converted to the field types (unknown names:
    ``TypeError``)."""
    kinds = {k: type(v) for k, v in ColonyOptions._field_defaults.items()}
    for name in values:
        if name not in kinds:
            raise TypeError(f"unknown colony option {name!r}")
    return ColonyOptions(**{k: kinds[k](v) for k, v in values.items()})


class ColonyProblem(NamedTuple):
    """The map and the query, as the kernel reads them.

    ``nbr``: int32 (n, 8) move table of :meth:`GridMap.neighbor_table`; ``costs``: float64 (8,)
    step cost per direction; ``width``, ``start``, ``goal``: map width and flat cells; ``leta``:
    float64 (n * 8,) log of the heuristic of every legal edge (:func:`log_table`; any
    per-source constant); ``near_free``: bool (n,) cells with no obstacle around (IACA E)."""

    nbr: np.ndarray
    costs: np.ndarray
    width: int
    start: int
    goal: int
    leta: np.ndarray
    near_free: np.ndarray


class Schedules(NamedTuple):
    """Per-iteration alpha, beta (Eqs. 5-6), retention zeta (Eq. 7 or an evaporation schedule)
    and ACS q0, float64 (iterations,); ``zeta_stag`` (iterations + 1,): retention by number of
    iterations without improvement (the stagnation trigger)."""

    alpha: np.ndarray
    beta: np.ndarray
    zeta: np.ndarray
    q0: np.ndarray
    zeta_stag: np.ndarray


class ColonyState(NamedTuple):
    """Everything a run carries from one chunk to the next (arrays only; the scalars live in
    ``ints`` and ``floats`` at the ``_S*`` / ``_F*`` indices of this module)."""

    ints: np.ndarray
    floats: np.ndarray
    deg: np.ndarray  # general step: number of legal directions per cell
    adj: np.ndarray  # general step: the legal directions of every cell, int8 (n, 8)
    mask8: np.ndarray  # fast step: legal directions as bits
    goal_dir: np.ndarray  # fast step: direction to an adjacent goal, -1 elsewhere
    offs: np.ndarray  # flat index offset of each direction
    tau: np.ndarray  # pheromone per directed edge
    w: np.ndarray  # dense tables only: this iteration's weights tau^alpha eta^beta
    lw: np.ndarray  # dense: log of the weights (work array)
    ibits: np.ndarray  # dense: work array of the vectorised exp/log
    illegal: np.ndarray  # dense: 0 on legal edges, -inf on the others
    delta: np.ndarray  # dense: this iteration's deposits
    psi_mul: np.ndarray  # dense: product of psi over this iteration's escapes
    zero_flag: np.ndarray  # dense: edges zeroed by this iteration's deadlocks
    turn_eta: np.ndarray  # IACA-grid: eta^beta by target cell and turn class
    visited: np.ndarray  # ant stamps, padded by a row and a cell on both sides
    pos: np.ndarray  # shortcut work array, all -1
    mark: np.ndarray  # elbow mutation stamps
    path: np.ndarray
    pdir: np.ndarray
    scratch: np.ndarray
    scratch_dir: np.ndarray
    branch: np.ndarray
    ab_c: np.ndarray  # edges abandoned by rollback: source cells
    ab_d: np.ndarray  # ... and directions
    ib_path: np.ndarray
    ib_dir: np.ndarray
    best_path: np.ndarray
    best_dir: np.ndarray
    cand: np.ndarray
    cand_w: np.ndarray
    fw: np.ndarray
    worst: np.ndarray
    hist: np.ndarray  # (4, iterations): iteration-best, best-so-far, mean, arrival rate


class Touched(NamedTuple):
    """Sparse tables (``lazy`` runs): the edges this iteration's deposits, psi reductions and
    deadlock zeroings touched, in an open-addressing hash table (key -1: empty)."""

    key: np.ndarray  # int64 edge, -1 empty
    delta: np.ndarray  # float64 deposits (then the edge's new pheromone)
    psi: np.ndarray  # float64 product of the psi reductions
    zero: np.ndarray  # bool deadlock zeroing
    used: np.ndarray  # int64 slots in use, in order of first touch


# scalar state: indices into ColonyState.ints
_S_IT = 0  # current iteration (0-based)
_S_RAN = 1  # ants run in the current iteration
_S_STARTED = 2  # 1 once the current iteration's weights are set up
_S_ANT_ID = 3  # visited stamp of the current ant
_S_STEPS = 4  # ant moves so far
_S_STAG = 5  # iterations without improvement
_S_IB_N = 6  # nodes of the iteration-best path
_S_ARRIVED = 7  # ants of this iteration that arrived
_S_TOUCHED = 8  # this iteration touched psi_mul / zero_flag
_S_BEST_N = 9  # nodes of the best-so-far path
_S_MSTAMP = 10  # elbow mutation stamp
_S_DONE = 11  # iterations recorded in hist
_S_USED = 12  # slots of the Touched table in use
_S_GAVE_UP = 13  # ants that ran out of max_steps (whole run)
_S_DEADLOCK = 14  # ants that ended in a dead end (whole run)
_S_LAZY = 15  # 1: transition weights computed on use (no dense weight tables)
_S_FAST = 16  # 1: the fast 8-direction step
_S_EIGHT = 17  # 1: the move table has diagonal moves
_S_STOPPED = 18  # 1: the run ended (all iterations, or stopped)
_S_SPARSE = 19  # 1: deposits, reductions and zeroings in the Touched table
_N_S = 20
# ... and into ColonyState.floats
_F_U = 0  # the fast step's next uniform, drawn ahead
_F_IB_LEN = 1
_F_SUM_LEN = 2
_F_BEST_LEN = 3
_F_L_WST = 4
_F_B_WST = 5
_F_E_WST = 6
_F_TURN_BETA = 7  # beta of the current turn_eta table
_N_F = 8

#: Weights on use and sparse deposit tables on maps with more edges than this per ant.
LAZY_EDGES_PER_ANT = 64

#: ``colony_chunk`` return codes
CHUNK_FINISHED = 0  # every iteration ran
CHUNK_PAUSED = 1  # the move budget of the chunk is spent: call again
CHUNK_GROW = 2  # the Touched table must grow (:func:`grow_touched`) before the next ant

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


@nb.njit(cache=True, **_NO_NRT)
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


@nb.njit(cache=True, **_NO_NRT)
def _shortcut_corners(path, pdir, n, nbr, pos, scratch, scratch_dir):  # pragma: no cover
    """Greedy corner shortcuts on the ant's own path: from each node jump to the farthest later
    node that is a legal king move away. Strictly shortens any detour. ``pdir`` (the move into
    each node) is kept up to date; returns the new node count. ``pos`` must be all -1 on entry
    and is left so; ``scratch``/``scratch_dir`` are work buffers of at least ``n``."""
    buf = scratch  # preallocated memory: no allocation per ant
    bdir = scratch_dir
    for k in range(n):
        buf[k] = path[k]
        bdir[k] = pdir[k]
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


@nb.njit(cache=True, **_NO_NRT)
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


@nb.njit(cache=True, **_NO_NRT)
def _elbow_mutation(
    path, n, nbr, width, costs, rng, mark, stamp, near_free, fw, worst, idx, new
):  # pragma: no cover
    """IACA elbow mutation (SPEC 5.6) of ``path[:n]`` in place; returns the new node count.

    Picks a random triple of consecutive inflection points (P1, P2, P3) and moves P2 to
    P1 + P3 - P2; accepted when the rebuilt path is legal and simple and its fitness F
    (weights ``fw`` = (w_L, w_B, w_E), running maxima ``worst``) improves. The length is
    unchanged by construction, so turns and obstacle proximity decide. ``idx``, ``new``: int64
    work arrays of at least ``n``."""
    # inflection point indices (start and goal count)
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
@nb.njit(cache=True, **_NO_NRT)
def _fill_dirs(path, n, width, pdir):  # pragma: no cover - compiled
    """``pdir[k]`` = direction of the move ``path[k-1] -> path[k]`` (k >= 1)."""
    for k in range(1, n):
        pdir[k] = _dir_between(path[k - 1], path[k], width)


@nb.njit(cache=True, **_NO_NRT)
def _turns(pdir, n):  # pragma: no cover - compiled
    t = 0
    for k in range(2, n):
        if pdir[k] != pdir[k - 1]:
            t += 1
    return t



# ---------------------------------------------------------------------------------- the fast roulette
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


# ---------------------------------------------------------------------------------- set-up
@nb.njit(cache=True)
def log_table(eta, out):  # pragma: no cover - compiled
    """``out[e] = log(eta[e])`` where ``eta[e] > 0``, else 0: the kernel's log heuristic."""
    for e in range(eta.shape[0]):
        out[e] = np.log(eta[e]) if eta[e] > 0 else 0.0


@nb.njit(cache=True)
def colony_setup(pb, op, rng):  # pragma: no cover - compiled
    """The tables of a run (:class:`ColonyState`) for problem ``pb`` and options ``op``.

    Dense per-edge tables only where the map has at most 64 edges per ant (else weights on use
    and a :class:`Touched` table); path buffers of ``min(cells, max_steps) + 2`` nodes."""
    nbr = pb.nbr
    n_cells = nbr.shape[0]
    n_edges = n_cells * 8
    lazy = n_edges > LAZY_EDGES_PER_ANT * op.ants
    sparse = lazy and not op.dense_tables
    fast = not (op.acs or op.turn_heuristic or lazy or op.elbow or op.general_step)
    # compact adjacency for the general step; bit masks and the direction to an adjacent goal
    # for the fast step
    ng = 0 if fast else n_cells
    nf = n_cells if fast else 0
    deg = np.zeros(ng, np.int8)
    adj = np.zeros((ng, 8), np.int8)
    mask8 = np.zeros(nf, np.int64)
    goal_dir = np.full(nf, -1, np.int64)
    eight = False
    for c in range(n_cells):
        for d in range(8):
            j = nbr[c, d]
            if j >= 0:
                if d & 1:
                    eight = True
                if fast:
                    mask8[c] |= 1 << d
                    if j == pb.goal:
                        goal_dir[c] = d
                else:
                    adj[c, deg[c]] = d
                    deg[c] += 1
    offs = np.empty(8, np.int64)
    for d in range(8):
        offs[d] = _OFF_X[d] + _OFF_Y[d] * pb.width
    nd = 0 if lazy else n_edges
    illegal = np.zeros(nd)  # -inf on illegal edges makes their weight 0
    for e in range(nd):
        if nbr[e >> 3, e & 7] < 0:
            illegal[e] = -np.inf
    cap = min(n_cells, op.max_steps) + 2  # a path never has more nodes than moves + 1
    ints = np.zeros(_N_S, np.int64)
    ints[_S_LAZY] = 1 if lazy else 0
    ints[_S_SPARSE] = 1 if sparse else 0
    ints[_S_FAST] = 1 if fast else 0
    ints[_S_EIGHT] = 1 if eight else 0
    floats = np.zeros(_N_F)
    floats[_F_IB_LEN] = np.inf
    floats[_F_BEST_LEN] = np.inf
    floats[_F_TURN_BETA] = np.nan
    tau = np.full(n_edges, op.tau0)
    w = np.zeros(nd)
    lw = np.empty(nd)
    ibits = np.empty(nd, np.int64)
    ns = 0 if sparse else n_edges
    delta = np.zeros(ns)
    psi_mul = np.ones(ns)
    zero_flag = np.zeros(ns, np.bool_)
    turn_eta = np.zeros(n_cells * 5 if op.turn_heuristic else 0)
    visited = np.zeros(n_cells + 2 * (pb.width + 1), np.int64)  # slot of cell c: c + vpad
    pos = np.full(n_cells, -1, np.int64)
    mark = np.zeros(n_cells if op.elbow else 0, np.int64)
    path = np.empty(cap, np.int64)
    pdir = np.zeros(cap, np.int64)
    scratch = np.empty(cap, np.int64)
    scratch_dir = np.empty(cap, np.int64)
    branch = np.empty(cap, np.int64)
    ab_c = np.empty(op.budget + 1, np.int64)
    ab_d = np.empty(op.budget + 1, np.int64)
    ib_path = np.empty(cap, np.int64)
    ib_dir = np.zeros(cap, np.int64)
    best_path = np.empty(cap, np.int64)
    best_dir = np.zeros(cap, np.int64)
    cand = np.empty(8, np.int64)
    cand_w = np.empty(8, np.float64)
    hist = np.full((4, op.iterations), np.nan)
    st = ColonyState(
        ints, floats, deg, adj, mask8, goal_dir, offs, tau, w, lw, ibits, illegal, delta,
        psi_mul, zero_flag, turn_eta, visited, pos, mark, path, pdir, scratch, scratch_dir,
        branch, ab_c, ab_d, ib_path, ib_dir, best_path, best_dir, cand, cand_w, np.zeros(3),
        np.zeros(3), hist,
    )
    # (no other random draw may come between two steps: the fast step draws one ahead)
    floats[_F_U] = rng.random() if fast else 0.0
    return st


@nb.njit(cache=True)
def new_touched(capacity):  # pragma: no cover - compiled
    """An empty :class:`Touched` table of ``capacity`` slots (a power of two)."""
    key = np.full(capacity, -1, np.int64)
    delta = np.zeros(capacity)
    psi = np.ones(capacity)
    zero = np.zeros(capacity, np.bool_)
    used = np.empty(capacity // 2 + 1, np.int64)
    return Touched(key, delta, psi, zero, used)


@nb.njit(cache=True)
def grow_touched(tb, ints, capacity):  # pragma: no cover - compiled
    """``tb`` rehashed into a new table of ``capacity`` slots (``ints``: the run's scalars)."""
    new = new_touched(capacity)
    n_used = ints[_S_USED]
    ints[_S_USED] = 0
    for q in range(n_used):
        s = tb.used[q]
        t = _slot(new.key, new.used, ints, tb.key[s])
        new.delta[t] = tb.delta[s]
        new.psi[t] = tb.psi[s]
        new.zero[t] = tb.zero[s]
    return new


def touched_needs(state: ColonyState, op: ColonyOptions) -> int:
    """Slots one ant or one iteration's end may add to the :class:`Touched` table."""
    cap = state.path.shape[0]
    return max(2 * (cap + op.budget + 2), 4 * cap + 4)


@nb.njit(cache=True, inline="always")
def _slot(key, used, ints, e):
    """Slot of edge ``e`` in a Touched table, inserted if new (linear probing)."""
    mask = key.shape[0] - 1
    s = np.int64((np.uint64(e) * np.uint64(0x9E3779B97F4A7C15)) >> np.uint64(32)) & mask
    while True:
        k = key[s]
        if k == e:
            return s
        if k < 0:
            key[s] = e
            used[ints[_S_USED]] = s
            ints[_S_USED] += 1
            return s
        s = (s + 1) & mask


# ---------------------------------------------------------------------------------- touches
# An iteration's deposits, psi reductions and deadlock zeroings go to "accumulators": the
# dense per-edge arrays (index = edge) or the Touched table (index = _slot of the edge), chosen
# by ``sparse``; ``key``, ``used`` and ``ints`` are the table's (unused when dense).
@nb.njit(cache=True, **_NO_NRT)
def _deposit(path, pdir, n, amount, directed, sparse, key, used, ints, acc):  # pragma: no cover
    """Add ``amount`` to every edge of ``path[:n]`` (and the reverse edges unless directed)."""
    if sparse:
        for k in range(1, n):
            d = pdir[k]
            acc[_slot(key, used, ints, path[k - 1] * 8 + d)] += amount
            if not directed:
                acc[_slot(key, used, ints, path[k] * 8 + ((d + 4) & 7))] += amount
        return
    for k in range(1, n):
        d = pdir[k]
        acc[np.uint64(path[k - 1] * 8 + d)] += amount  # unsigned: no wrap-around code
        if not directed:
            acc[np.uint64(path[k] * 8 + ((d + 4) & 7))] += amount


@nb.njit(cache=True, inline="always")
def _edge_pair(nbr, c, d):
    """Edge (c, d) and its reverse."""
    return c * 8 + d, nbr[c, d] * 8 + ((d + 4) & 7)


@nb.njit(cache=True, **_NO_NRT)
def _flag_edge(nbr, c, d, directed, sparse, key, used, ints, zero):  # pragma: no cover
    """Deadlock zeroing of edge (c, d) (and its reverse unless directed)."""
    e, r = _edge_pair(nbr, c, d)
    zero[_slot(key, used, ints, e) if sparse else e] = True
    if not directed:
        zero[_slot(key, used, ints, r) if sparse else r] = True


@nb.njit(cache=True, **_NO_NRT)
def _reduce_edge(nbr, c, d, psi, directed, sparse, key, used, ints, mul):  # pragma: no cover
    """Gradual reduction (factor psi) of the abandoned edge (c, d) and its reverse."""
    e, r = _edge_pair(nbr, c, d)
    mul[_slot(key, used, ints, e) if sparse else e] *= psi
    if not directed:
        mul[_slot(key, used, ints, r) if sparse else r] *= psi


# ---------------------------------------------------------------------------------- construction
@nb.njit(cache=True, **_NO_NRT)
def _candidates(
    i, p, goal, vpad, lazy, turn_h, acs, ant_id, alpha, beta, q0, visited, w, tau, leta, nbr,
    deg, adj, pdir, cand, cand_w, turn_eta, rng,
):
    """The general step from cell ``i``: the unvisited legal moves with their weights (cached
    per iteration, or computed on use when ``lazy``; times the IACA-grid turn heuristic) and
    the transition rule's choice. Returns ``(candidates, direction)``: 2 and the direction to
    an adjacent goal, 0 at a dead end."""
    nc = 0
    total = 0.0
    base = i * 8
    ui = np.uint64(i)
    for k in range(deg[ui]):
        d = np.int64(adj[ui, k])
        j = np.int64(nbr[ui, d])
        if visited[np.uint64(j + vpad)] == ant_id:
            continue
        if j == goal:
            return 2, d  # not a dead end; the exact count does not matter at the goal
        e = np.uint64(base + d)
        if lazy:
            we = np.exp(alpha * np.log(tau[e]) + beta * leta[e])
        else:
            we = w[e]
        if turn_h:
            # direction-dependent heuristic: by target cell and turn class (this variant's
            # edge table eta is all ones, so the weight above is tau^alpha)
            k_turn = 0
            if p > 0:
                diff = abs(d - pdir[p])
                k_turn = min(diff, 8 - diff)
            we = we * turn_eta[j * 5 + k_turn]
        cand[nc] = d
        cand_w[nc] = we
        total += we
        nc += 1
    if nc == 0:
        return 0, -1
    return nc, _pick(cand, cand_w, nc, total, acs, q0, rng)


@nb.njit(cache=True, inline="always")
def _pick(cand, cand_w, nc, total, acs, q0, rng):
    """The transition rule over ``nc`` candidates: ACS (argmax with probability q0, ties
    broken uniformly) or the roulette of Eq. 2 (uniform when every weight is 0)."""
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
                    return cand[q]
                pick -= 1
    elif total > 0.0:
        r = rng.random() * total
        acc = 0.0
        for q in range(nc):
            acc += cand_w[q]
            if r < acc:
                return cand[q]
    else:
        chosen = cand[int(rng.random() * nc)]
    return chosen


# ---------------------------------------------------------------------------------- one ant's end
@nb.njit(cache=True, **_NO_NRT)
def _on_deadlock(
    op, p, n_ab, path, pdir, ab_c, ab_d, branch, nbr, sparse, key, used, ints, zero,
):  # pragma: no cover - compiled
    """Deadlock (SPEC 6.3): zero the dead-end branch ("set to zero") or its last edge."""
    directed = op.directed
    if op.deadlock == 1:
        ints[_S_TOUCHED] = 1
        for q in range(n_ab):
            _flag_edge(nbr, ab_c[q], ab_d[q], directed, sparse, key, used, ints, zero)
        last_branch = 0
        for q in range(p - 1, -1, -1):
            if branch[q] >= 2:
                last_branch = q
                break
        for q in range(last_branch + 1, p + 1):
            _flag_edge(nbr, path[q - 1], pdir[q], directed, sparse, key, used, ints, zero)
    elif op.deadlock == 2:
        ints[_S_TOUCHED] = 1
        if n_ab > 0:
            _flag_edge(nbr, ab_c[n_ab - 1], ab_d[n_ab - 1], directed, sparse, key, used, ints,
                       zero)
        elif p > 0:
            _flag_edge(nbr, path[p - 1], pdir[p], directed, sparse, key, used, ints, zero)


@nb.njit(cache=True, **_NO_NRT)
def _on_arrival(
    op, p, L, n_ab, path, pdir, nbr, costs, width, near_free, pos, scratch, scratch_dir, mark,
    fw, worst, ints, floats, ab_c, ab_d, ib_path, ib_dir, sparse, key, used, acc, mul, rng,
):  # pragma: no cover - compiled
    """An arriving ant: corner shortcuts, elbow mutation, gradual reduction of its abandoned
    edges (into ``mul``), its deposit (every-ant deposit, Q / L_k or Q * F_k, into ``acc``)
    and the iteration-best path."""
    n = p + 1
    changed = False
    if op.shortcut_ants:
        n2 = _shortcut_corners(path, pdir, n, nbr, pos, scratch, scratch_dir)
        if n2 != n:
            n = n2
            L = 0.0
            for q in range(1, n):
                L += costs[pdir[q]]
    if op.elbow and n >= 3 and rng.random() < op.p_mutation:
        # running maxima including this ant, so that F is defined for it
        fw[0], fw[1], fw[2] = op.w_L, op.w_B, op.w_E
        worst[0] = max(floats[_F_L_WST], L)
        worst[1] = max(floats[_F_B_WST], _turns(pdir, n))
        worst[2] = max(floats[_F_E_WST], _near_count(path, n, near_free))
        ints[_S_MSTAMP] += 1
        _elbow_mutation(path, n, nbr, width, costs, rng, mark, ints[_S_MSTAMP], near_free, fw,
                        worst, scratch, scratch_dir)
        ints[_S_MSTAMP] += 1
        changed = True
    if changed:
        _fill_dirs(path, n, width, pdir)
        L = 0.0
        for q in range(1, n):
            L += costs[pdir[q]]
    ints[_S_ARRIVED] += 1
    floats[_F_SUM_LEN] += L
    # concave obstacle escaped without deadlock: gradual reduction of abandoned edges
    if n_ab > 0 and op.psi < 1.0:
        ints[_S_TOUCHED] = 1
        for q in range(n_ab):
            _reduce_edge(nbr, ab_c[q], ab_d[q], op.psi, op.directed, sparse, key, used, ints,
                         mul)
    if op.deposit_ants == 0:
        if op.deposit_fitness:
            B = _turns(pdir, n)
            E = _near_count(path, n, near_free)
            floats[_F_L_WST] = max(floats[_F_L_WST], L)
            floats[_F_B_WST] = max(floats[_F_B_WST], B)
            floats[_F_E_WST] = max(floats[_F_E_WST], E)
            amount = op.Q * _fitness(L, B, E, op.w_L, op.w_B, op.w_E, floats[_F_L_WST],
                                     floats[_F_B_WST], floats[_F_E_WST])
        else:
            amount = op.Q / L
        _deposit(path, pdir, n, amount, op.directed, sparse, key, used, ints, acc)
    if L < floats[_F_IB_LEN] - 1e-12:
        floats[_F_IB_LEN] = L
        ints[_S_IB_N] = n
        for q in range(n):
            ib_path[q] = path[q]
            ib_dir[q] = pdir[q]


# ---------------------------------------------------------------------------------- iterations
@nb.njit(cache=True)
def _begin_iteration(
    op, alpha, beta, ints, floats, lazy, nbr, width, goal, tau, leta, lw, ibits, illegal, w,
    turn_eta,
):  # pragma: no cover - compiled
    """Per-iteration set-up: the turn table (when beta changed) and, with dense tables, the
    weights tau^alpha eta^beta of Eq. 2 on every edge in three vectorised passes."""
    if op.turn_heuristic and beta != floats[_F_TURN_BETA]:
        # eta = (Q2 / (d_goal + phi1 * theta + phi2 * [turn]))^beta for every cell and turn of
        # k * 45 degrees (k = 0..4), rebuilt only when beta changes
        gx = goal % width
        gy = goal // width
        for c in range(nbr.shape[0]):
            dgoal = np.hypot(c % width - gx, c // width - gy)
            for k in range(5):
                theta = k * (np.pi / 4)
                turn = op.phi2 if theta > 0 else 0.0
                den = dgoal + op.phi1 * theta + turn  # 0 only on the goal: never a candidate
                turn_eta[c * 5 + k] = (op.Q2 / den) ** beta if den > 0 else 0.0
        floats[_F_TURN_BETA] = beta
    if not lazy:
        log_into(tau, lw, ibits)
        for e in range(lw.shape[0]):
            lw[e] = alpha * lw[e] + beta * leta[e] + illegal[e]
        exp_into(lw, w, ibits)  # distinct arrays: LLVM's alias check keeps the SIMD path
    floats[_F_IB_LEN] = np.inf
    floats[_F_SUM_LEN] = 0.0
    ints[_S_IB_N] = 0
    ints[_S_ARRIVED] = 0
    ints[_S_TOUCHED] = 0
    ints[_S_RAN] = 0
    ints[_S_STARTED] = 1


@nb.njit(cache=True)
def _end_iteration(
    op, it, zeta, ints, floats, nbr, costs, width, eight, pos, tau, ib_path, ib_dir, best_path,
    best_dir, hist, sparse, key, used, acc, mul, zero,
):  # pragma: no cover - compiled
    """Iteration bookkeeping: shortcuts of the iteration-best path, best-so-far, stagnation,
    the iteration-best / best-so-far / elitist deposits, the pheromone update (retention
    ``zeta``) and the history row."""
    ib_n = ints[_S_IB_N]
    ib_len = floats[_F_IB_LEN]
    if ib_n > 0 and op.local_search:
        ib_n = smooth(ib_path, ib_n, nbr, width, costs, eight, pos)
        _fill_dirs(ib_path, ib_n, width, ib_dir)
        ib_len = 0.0
        for q in range(1, ib_n):
            ib_len += costs[ib_dir[q]]
    if ib_n > 0 and ib_len < floats[_F_BEST_LEN] - 1e-9:
        floats[_F_BEST_LEN] = ib_len
        ints[_S_BEST_N] = ib_n
        for q in range(ib_n):
            best_path[q] = ib_path[q]
            best_dir[q] = ib_dir[q]
        ints[_S_STAG] = 0
    else:
        ints[_S_STAG] += 1
    best_n = ints[_S_BEST_N]
    best_len = floats[_F_BEST_LEN]
    directed = op.directed
    if op.deposit_ants == 1 and ib_n > 0:
        _deposit(ib_path, ib_dir, ib_n, op.Q / ib_len, directed, sparse, key, used, ints, acc)
    elif op.deposit_ants == 2 and best_n > 0:
        _deposit(best_path, best_dir, best_n, op.Q / best_len, directed, sparse, key, used, ints,
                 acc)
    if op.elitist > 0 and best_n > 0:
        _deposit(best_path, best_dir, best_n, op.elitist * op.Q / best_len, directed, sparse,
                 key, used, ints, acc)
    # Eq. 3: tau <- zeta * tau + delta; then gradual reduction, deadlock zeroing, bounds
    tmax = np.inf
    tmin = op.floor
    if op.mmas and best_n > 0:
        tmax = op.Q / (max(1.0 - zeta, 1e-3) * best_len)
        tmin = max(tmax / op.mmas_ratio, op.floor)
    if sparse:
        _evaporate_sparse(tau, key, used, ints, acc, mul, zero, zeta, tmax, tmin, op.floor)
    else:
        _evaporate_dense(tau, acc, mul, zero, zeta, tmax, tmin, op.floor, ints[_S_TOUCHED] == 1)
    if op.normalize:
        _normalize(tau, nbr, best_path, best_dir, best_n, op.floor, directed)
    ran = ints[_S_RAN]
    arrived = ints[_S_ARRIVED]
    hist[0, it] = ib_len if ib_n > 0 else np.nan
    hist[1, it] = best_len if best_n > 0 else np.nan
    hist[2, it] = floats[_F_SUM_LEN] / arrived if arrived > 0 else np.nan
    hist[3, it] = arrived / ran if ran > 0 else 0.0
    ints[_S_DONE] = it + 1
    ints[_S_IT] = it + 1
    ints[_S_STARTED] = 0


@nb.njit(cache=True)
def _evaporate_dense(tau, delta, psi_mul, zero_flag, zeta, tmax, tmin, floor, touched):
    """Eq. 3 on dense tables, with the psi reduction and the deadlock zeroing, branch-free;
    the tables are reset for the next iteration."""  # pragma: no cover - compiled
    n_edges = tau.shape[0]
    if touched:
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


@nb.njit(cache=True)
def _evaporate_sparse(tau, key, used, ints, delta, psi_mul, zero, zeta, tmax, tmin, floor):
    """Eq. 3 with a Touched table: the touched edges exactly as in the dense update, every
    other edge ``zeta * tau`` (no deposit, no reduction); then the table is emptied."""
    n_used = ints[_S_USED]  # pragma: no cover - compiled
    for q in range(n_used):
        s = used[q]
        t = (zeta * tau[key[s]] + delta[s]) * psi_mul[s]
        t = floor if zero[s] else t
        delta[s] = max(min(t, tmax), tmin)  # the edge's new pheromone
    for e in range(tau.shape[0]):
        tau[e] = max(min(zeta * tau[e], tmax), tmin)
    for q in range(n_used):
        s = used[q]
        tau[key[s]] = delta[s]
        key[s] = -1
        delta[s] = 0.0
        psi_mul[s] = 1.0
        zero[s] = False
    ints[_S_USED] = 0


@nb.njit(cache=True)
def _normalize(tau, nbr, best_path, best_dir, best_n, floor, directed):  # pragma: no cover
    """IACA replication: tau divided by its maximum over legal edges, best-path edges 1."""
    tm = 0.0
    for e in range(tau.shape[0]):
        if nbr[e >> 3, e & 7] >= 0 and tau[e] > tm:
            tm = tau[e]
    for e in range(tau.shape[0]):
        tau[e] = max(tau[e] / tm, floor)
    for q in range(1, best_n):
        d = best_dir[q]
        tau[best_path[q - 1] * 8 + d] = 1.0
        if not directed:
            tau[best_path[q] * 8 + ((d + 4) & 7)] = 1.0


# ---------------------------------------------------------------------------------- chunks
@nb.njit(cache=True)
def colony_chunk(pb, sc, op, st, tb, rng, max_moves, stop):  # pragma: no cover - compiled
    """Run ants until ``max_moves`` ant moves are spent (checked between ants), the
    :class:`Touched` table needs room, or every iteration ran; returns ``CHUNK_*``.

    ``stop``: end the run now instead: an iteration cut short records what its ants did (and
    updates the pheromone); one whose first ant has not run is dropped."""
    # every array is taken out of its record once per chunk: the helpers get plain arrays
    # (a record passed to or read in a per-ant helper costs reference counting per member)
    ints, floats = st.ints, st.floats
    nbr, costs, width, start, goal, leta, near_free = (
        pb.nbr, pb.costs, pb.width, pb.start, pb.goal, pb.leta, pb.near_free
    )
    deg, adj, mask8, goal_dir, offs, tau = st.deg, st.adj, st.mask8, st.goal_dir, st.offs, st.tau
    w, lw, ibits, illegal, turn_eta = st.w, st.lw, st.ibits, st.illegal, st.turn_eta
    visited, pos, mark, path, pdir = st.visited, st.pos, st.mark, st.path, st.pdir
    scratch, scratch_dir, branch, ab_c, ab_d = (
        st.scratch, st.scratch_dir, st.branch, st.ab_c, st.ab_d
    )
    ib_path, ib_dir, best_path, best_dir = st.ib_path, st.ib_dir, st.best_path, st.best_dir
    cand, cand_w, fw, worst, hist = st.cand, st.cand_w, st.fw, st.worst, st.hist
    sparse = ints[_S_SPARSE] == 1
    lazy = ints[_S_LAZY] == 1
    fast = ints[_S_FAST] == 1
    eight = ints[_S_EIGHT] == 1
    key, used = tb.key, tb.used
    if sparse:
        acc, mul, zero = tb.delta, tb.psi, tb.zero
    else:
        acc, mul, zero = st.delta, st.psi_mul, st.zero_flag
    # (as unsigned integers: i + vpad + offset wraps round to the right slot)
    uoffs = offs.astype(np.uint64)
    o0, o1, o2, o3, o4, o5, o6, o7 = (uoffs[0], uoffs[1], uoffs[2], uoffs[3],
                                      uoffs[4], uoffs[5], uoffs[6], uoffs[7])
    max_steps, budget, rollback = op.max_steps, op.budget, op.rollback
    acs, turn_h = op.acs, op.turn_heuristic
    vpad = width + 1
    cap = path.shape[0]
    per_ant = 2 * (cap + op.budget + 2)
    end_need = 4 * cap + 4
    room = key.shape[0] // 2
    T = op.iterations
    steps0 = ints[_S_STEPS]
    while ints[_S_IT] < T:
        it = ints[_S_IT]
        alpha, beta, q0 = sc.alpha[it], sc.beta[it], sc.q0[it]
        if stop and (ints[_S_STARTED] == 0 or ints[_S_RAN] == 0):
            break
        if ints[_S_STARTED] == 0:
            _begin_iteration(op, alpha, beta, ints, floats, lazy, nbr, width, goal, tau, leta,
                             lw, ibits, illegal, w, turn_eta)
        while ints[_S_RAN] < op.ants and not stop:
            if ints[_S_STEPS] - steps0 >= max_moves:
                return CHUNK_PAUSED
            if sparse and ints[_S_USED] + per_ant > room:
                return CHUNK_GROW
            ints[_S_RAN] += 1
            ints[_S_ANT_ID] += 1
            ant_id = ints[_S_ANT_ID]
            visited[start + vpad] = ant_id
            path[0] = start
            # construction (SPEC 2.3, 6.3): the ant walks until it arrives, gives up after
            # max_steps moves or meets a dead end it cannot roll back from (a deadlock). Written
            # out here, not in a helper: a call per ant would cost reference counting of every
            # array it takes, about as much as the ant's walk on the paper's maps
            i = start
            p = 0
            L = 0.0
            pops = 0
            n_ab = 0
            moves = 0
            success = False
            gave_up = False
            u_next = floats[_F_U]
            while True:
                if i == goal:
                    success = True
                    break
                if moves >= max_steps:
                    gave_up = True
                    break
                if fast:  # roulette over the 8 directions of a cell at once, cached weights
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
                else:  # candidate by candidate: roulette or ACS, the turn heuristic
                    nc, chosen = _candidates(i, p, goal, vpad, lazy, turn_h, acs, ant_id, alpha,
                                             beta, q0, visited, w, tau, leta, nbr, deg, adj,
                                             pdir, cand, cand_w, turn_eta, rng)
                    if nc > 0:
                        branch[p] = nc
                        i = nbr[i, chosen]
                        visited[i + vpad] = ant_id
                        L += costs[chosen]
                        p += 1
                        path[p] = i
                        pdir[p] = chosen
                        moves += 1
                        continue
                # dead end (SPEC 6.3): step back, abandoning the edge, or deadlock
                if (not rollback) or pops >= budget or p == 0:
                    break
                dprev = pdir[p]
                prev = path[p - 1]
                ab_c[n_ab] = prev
                ab_d[n_ab] = dprev
                n_ab += 1
                L -= costs[dprev]
                p -= 1
                pops += 1
                i = prev
            floats[_F_U] = u_next
            ints[_S_STEPS] += moves
            if gave_up:
                ints[_S_GAVE_UP] += 1
            elif not success:
                ints[_S_DEADLOCK] += 1
                if op.deadlock != 0:
                    _on_deadlock(op, p, n_ab, path, pdir, ab_c, ab_d, branch, nbr, sparse, key,
                                 used, ints, zero)
            else:
                _on_arrival(op, p, L, n_ab, path, pdir, nbr, costs, width, near_free, pos,
                            scratch, scratch_dir, mark, fw, worst, ints, floats, ab_c, ab_d,
                            ib_path, ib_dir, sparse, key, used, acc, mul, rng)
        if sparse and ints[_S_USED] + end_need > room:
            return CHUNK_GROW
        # retention of this iteration (the stagnation count as it was when it began)
        zeta = sc.zeta_stag[min(ints[_S_STAG], T)] if op.stagnation_trigger else sc.zeta[it]
        _end_iteration(op, it, zeta, ints, floats, nbr, costs, width, eight, pos, tau, ib_path,
                       ib_dir, best_path, best_dir, hist, sparse, key, used, acc, mul, zero)
        if stop:
            break
    ints[_S_STOPPED] = 1
    return CHUNK_FINISHED


class ColonyRun(NamedTuple):
    """What :func:`run_colony` returns."""

    best_path: np.ndarray  #: flat cells of the best path (empty if no ant arrived)
    best_len: float  #: its length (inf if no ant arrived)
    hist: np.ndarray  #: (4, iterations run): iteration-best, best-so-far, mean, arrival rate
    ant_steps: int  #: ant moves in total
    gave_up: int  #: ants that made ``max_steps`` moves without arriving
    deadlocked: int  #: ants that ended in a dead end


def colony_result(st: ColonyState) -> ColonyRun:
    """The result of a run from its state."""
    ints = st.ints
    n = int(ints[_S_BEST_N])
    return ColonyRun(
        st.best_path[:n].copy(), float(st.floats[_F_BEST_LEN]),
        st.hist[:, : int(ints[_S_DONE])].copy(), int(ints[_S_STEPS]),
        int(ints[_S_GAVE_UP]), int(ints[_S_DEADLOCK]),
    )


#: A progress report: (iterations done, iterations in all, best length so far or inf).
Progress = Callable[[int, int, float], None]

CHUNK_SECONDS = 0.1  # aim of one chunk's duration: the latency of Ctrl-C and of the time limit
FIRST_CHUNK_MOVES = 1_000_000


def run_colony(
    problem: ColonyProblem,
    schedules: Schedules,
    opts: ColonyOptions,
    rng: np.random.Generator,
    *,
    time_limit: float | None = None,
    t0: float | None = None,
    progress: Progress | None = None,
) -> ColonyRun:
    """Run a colony; see the module docstring.

    ``time_limit`` (seconds, counted from ``t0``, default now) is checked between chunks of
    about ``CHUNK_SECONDS``; the first iteration always runs whole. ``progress`` is called
    after every chunk. A ``KeyboardInterrupt`` (Ctrl-C) is raised between chunks.
    """
    t0 = time.perf_counter() if t0 is None else t0
    with _sigint_between_chunks() as interrupted:
        st = colony_setup(problem, opts, rng)
        need = touched_needs(st, opts)
        tb = new_touched(_pow2(4 * need) if st.ints[_S_SPARSE] else 2)
        target = CHUNK_SECONDS if time_limit is None else min(CHUNK_SECONDS, time_limit / 20)
        moves = FIRST_CHUNK_MOVES
        stop = False
        while True:
            if interrupted():
                raise KeyboardInterrupt
            t_chunk = time.perf_counter()
            steps = int(st.ints[_S_STEPS])
            code = colony_chunk(problem, schedules, opts, st, tb, rng, moves, stop)
            if code == CHUNK_GROW:
                tb = grow_touched(tb, st.ints, _pow2(4 * (int(st.ints[_S_USED]) + need)))
                continue
            if code == CHUNK_FINISHED:
                break
            now = time.perf_counter()
            spent = int(st.ints[_S_STEPS]) - steps
            if now > t_chunk and spent > 0:  # aim the next chunk at the target duration
                moves = max(1000, min(8 * moves, int(spent * target / (now - t_chunk))))
            if progress is not None:
                progress(int(st.ints[_S_DONE]), opts.iterations, float(st.floats[_F_BEST_LEN]))
            stop = time_limit is not None and st.ints[_S_DONE] >= 1 and now - t0 > time_limit
    return colony_result(st)


@contextlib.contextmanager
def _sigint_between_chunks() -> Iterator[Callable[[], bool]]:
    """Hold Ctrl-C back while compiled code runs and raise it between chunks.

    A ``KeyboardInterrupt`` raised while numba converts the arguments of a compiled call (it
    runs Python code for the random generator) crashes the process; so in the main thread,
    with Python's default SIGINT handler, the signal only sets a flag that the chunk loop
    reads. Elsewhere (worker threads, custom handlers) nothing changes."""
    hit = [False]

    def handler(signum: int, frame: object) -> None:
        hit[0] = True

    old = None
    if (threading.current_thread() is threading.main_thread()
            and signal.getsignal(signal.SIGINT) is signal.default_int_handler):
        old = signal.signal(signal.SIGINT, handler)
    try:
        yield lambda: hit[0]
    finally:
        if old is not None:
            signal.signal(signal.SIGINT, old)
    if hit[0]:  # a Ctrl-C during the last chunk of a run that then finished
        raise KeyboardInterrupt


def _pow2(n: int) -> int:
    return 1 << max(1, int(n - 1).bit_length())
