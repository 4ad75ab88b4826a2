"""Particle swarm path planner (SPEC 7.4): the local planner of the scroll window and a global planner.

Encoding [L: waypoint encoding]: a particle ``x`` holds ``m`` intermediate waypoints as ``2m``
continuous coordinates relative to an origin (the AGV for the local planner, the map corner for the
global one). Decoding (:func:`decode`) rounds and clips the waypoints to the window, joins
``[start, w_1, ..., w_m, target]`` by king-move (8-connected) or orthogonal (4-connected) lines and
cuts loops (first visit kept, shortcut to the last). Cell ``k`` of the decoded path is occupied at
time ``t + k``.

Fitness (minimised): ``J = L + lam_s n_static + lam_d n_dyn + lam_c n_corner + lam_t n_turns``
with ``n_static`` cells blocked or outside the window, ``n_dyn`` vertex / swap / diagonal-crossing
conflicts against the predicted obstacle cells (SPEC 7.2), ``n_corner`` corner cuts and ``n_turns``
inflection points. Feasible means all penalties are zero. The update is standard inertia-weight
PSO (:func:`pso_step`) with the random draws passed in; the fitness runs compiled.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numba as nb
import numpy as np
from pydantic import Field

from agvplan import metrics
from agvplan.grid import GridMap
from agvplan.planners.base import Planner, PlannerParams, register
from agvplan.result import SearchRecord, Status

__all__ = [
    "LocalPlan",
    "PSOGlobal",
    "PSOParams",
    "PSOGlobalParams",
    "SwarmPlanner",
    "decode",
    "evaluate",
    "pso_step",
]

Cell = tuple[int, int]


def pso_step(x, v, pbest, gbest, w, c1, c2, r1, r2, vmax, lo, hi):
    """One inertia-weight PSO update (SPEC 7.4), pure.

    ``v' = clip(w v + c1 r1 (pbest - x) + c2 r2 (gbest - x), -vmax, vmax)`` and
    ``x' = clip(x + v', lo, hi)``.

    Parameters
    ----------
    x, v, pbest : ndarray, shape (n, d)
        Positions, velocities and personal bests.
    gbest : ndarray, shape (d,)
        The swarm's best position.
    w, c1, c2 : float
        Inertia weight and acceleration coefficients.
    r1, r2 : ndarray, shape (n, d)
        Uniform [0, 1) draws (passed in so the step is deterministic).
    vmax : float
        Velocity bound per component.
    lo, hi : ndarray, shape (d,) or float
        Position bounds.

    Returns
    -------
    x', v' : ndarray
    """
    v_new = w * v + c1 * r1 * (pbest - x) + c2 * r2 * (gbest - x)
    v_new = np.clip(v_new, -vmax, vmax)
    x_new = np.clip(x + v_new, lo, hi)
    return x_new, v_new


# --------------------------------------------------------------------------- compiled decoding
@nb.njit(cache=True)
def _push(buf, n, x, y):  # pragma: no cover - compiled
    """Append (x, y) to the path buffer, cutting a loop if the cell was visited before."""
    for j in range(n):
        if buf[j, 0] == x and buf[j, 1] == y:
            return j + 1
    buf[n, 0] = x
    buf[n, 1] = y
    return n + 1


@nb.njit(cache=True)
def _line(buf, n, x0, y0, x1, y1, eight):  # pragma: no cover - compiled
    """Append the cells after (x0, y0) up to (x1, y1): king-move or orthogonal Bresenham."""
    ddx = x1 - x0
    ddy = y1 - y0
    adx = abs(ddx)
    ady = abs(ddy)
    sx = 1 if ddx > 0 else -1
    sy = 1 if ddy > 0 else -1
    if eight:
        steps = max(adx, ady)
        for i in range(1, steps + 1):
            x = x0 + int(math.floor(i * ddx / steps + 0.5))
            y = y0 + int(math.floor(i * ddy / steps + 0.5))
            n = _push(buf, n, x, y)
    else:
        ix = 0
        iy = 0
        x = x0
        y = y0
        while ix < adx or iy < ady:
            # step along the axis whose progress lags (ties: x first)
            if iy >= ady or (ix < adx and (2 * ix + 1) * ady <= (2 * iy + 1) * adx):
                x += sx
                ix += 1
            else:
                y += sy
                iy += 1
            n = _push(buf, n, x, y)
    return n


@nb.njit(cache=True, inline="always")
def _waypoint(xv, i, m, ox, oy, tx, ty, xlo, xhi, ylo, yhi):  # pragma: no cover - compiled
    """Waypoint ``i`` of particle ``xv`` (SPEC 7.4): rounded, offset and clamped to the bounds;
    index ``m`` is the target itself."""
    if i == m:
        return tx, ty
    qx = ox + int(math.floor(xv[2 * i] + 0.5))
    qy = oy + int(math.floor(xv[2 * i + 1] + 0.5))
    return min(max(qx, xlo), xhi), min(max(qy, ylo), yhi)


@nb.njit(cache=True)
def _decode(xv, ox, oy, sx, sy, tx, ty, xlo, xhi, ylo, yhi, eight, buf):  # pragma: no cover
    m = xv.shape[0] // 2
    n = 1
    buf[0, 0] = sx
    buf[0, 1] = sy
    px = sx
    py = sy
    for i in range(m + 1):
        qx, qy = _waypoint(xv, i, m, ox, oy, tx, ty, xlo, xhi, ylo, yhi)
        if qx == px and qy == py:
            continue
        n = _line(buf, n, px, py, qx, qy, eight)
        px = qx
        py = qy
    return n


@nb.njit(cache=True)
def _edge_conflict(ax0, ay0, ax1, ay1, ox0, oy0, ox1, oy1):  # pragma: no cover - compiled
    """Vertex, swap or diagonal-crossing conflict (SPEC 7.2); ox0 < 0 means absent before."""
    if ox1 < 0:
        return False
    if ax1 == ox1 and ay1 == oy1:
        return True
    if ox0 < 0:
        return False
    amove = ax0 != ax1 or ay0 != ay1
    omove = ox0 != ox1 or oy0 != oy1
    if not (amove and omove):
        return False
    if ax0 == ox1 and ay0 == oy1 and ax1 == ox0 and ay1 == oy0:
        return True
    adiag = ax0 != ax1 and ay0 != ay1
    odiag = ox0 != ox1 and oy0 != oy1
    if adiag and odiag and ax0 + ax1 == ox0 + ox1 and ay0 + ay1 == oy0 + oy1:
        return True
    return False


@nb.njit(cache=True)
def _evaluate(X, ox, oy, sx, sy, tx, ty, xlo, xhi, ylo, yhi, eight, corner_cut, blocked,
              pred, unknown, lam_s, lam_d, lam_c, lam_t, cost, pen, length):  # pragma: no cover
    """Fitness of every particle (SPEC 7.4) into ``cost``, ``pen`` and ``length``."""
    n_p = X.shape[0]
    m = X.shape[1] // 2
    h_map, w_map = blocked.shape
    n_obs = pred.shape[0]
    hp = pred.shape[1] - 1
    cap = (m + 1) * (w_map + h_map + 2) + 2
    buf = np.empty((cap, 2), np.int64)
    sq2 = math.sqrt(2.0)
    for p in range(n_p):
        n = _decode(X[p], ox, oy, sx, sy, tx, ty, xlo, xhi, ylo, yhi, eight, buf)
        L = 0.0
        n_static = 0
        n_dyn = 0
        n_corner = 0
        n_turns = 0
        pdx = 0
        pdy = 0
        for k in range(1, n):
            x0 = buf[k - 1, 0]
            y0 = buf[k - 1, 1]
            x1 = buf[k, 0]
            y1 = buf[k, 1]
            dx = x1 - x0
            dy = y1 - y0
            diag = dx != 0 and dy != 0
            L += sq2 if diag else 1.0
            if x1 < xlo or x1 > xhi or y1 < ylo or y1 > yhi or blocked[y1, x1]:
                n_static += 1
            elif diag and not corner_cut and (blocked[y0, x1] or blocked[y1, x0]):
                n_corner += 1
            if k > 1 and (dx != pdx or dy != pdy):
                n_turns += 1
            pdx = dx
            pdy = dy
            hk = min(k, hp)
            hk0 = min(k - 1, hp)
            for o in range(n_obs):
                if k == 1 and unknown[o]:
                    # velocity not yet estimated: it may step to any neighbour
                    if (pred[o, 0, 0] >= 0 and abs(x1 - pred[o, 0, 0]) <= 1
                            and abs(y1 - pred[o, 0, 1]) <= 1):
                        n_dyn += 1
                    continue
                if _edge_conflict(x0, y0, x1, y1, pred[o, hk0, 0], pred[o, hk0, 1],
                                  pred[o, hk, 0], pred[o, hk, 1]):
                    n_dyn += 1
        pen[p] = n_static + n_dyn + n_corner
        length[p] = L
        cost[p] = L + lam_s * n_static + lam_d * n_dyn + lam_c * n_corner + lam_t * n_turns


@nb.njit(cache=True)
def _octile(ax, ay, bx, by):  # pragma: no cover - compiled
    dx = abs(ax - bx)
    dy = abs(ay - by)
    return max(dx, dy) + 0.41421356237309515 * min(dx, dy)


@nb.njit(cache=True)
def _greedy_decode(xv, ox, oy, sx, sy, tx, ty, xlo, xhi, ylo, yhi, nbr, width, buf):
    """Greedy-walk decoding (option): from each point step to the legal neighbour closest to
    the next waypoint while the octile distance strictly drops; a stuck walk goes on to the
    next waypoint from where it stopped. Returns the number of cells."""  # pragma: no cover
    m = xv.shape[0] // 2
    n = 1
    buf[0, 0] = sx
    buf[0, 1] = sy
    cx = sx
    cy = sy
    cap = buf.shape[0]
    for i in range(m + 1):
        qx, qy = _waypoint(xv, i, m, ox, oy, tx, ty, xlo, xhi, ylo, yhi)
        for _ in range(cap):
            if cx == qx and cy == qy:
                break
            u = cy * width + cx
            best = -1
            bestd = _octile(cx, cy, qx, qy) - 1e-9
            for d in range(8):
                v = nbr[u, d]
                if v < 0:
                    continue
                dv = _octile(v % width, v // width, qx, qy)
                if dv < bestd:
                    best = v
                    bestd = dv
            if best < 0:
                break
            cx = best % width
            cy = best // width
            n = _push(buf, n, cx, cy)
            if n >= cap - 1:
                return n
    return n


@nb.njit(cache=True)
def _evaluate_greedy(X, ox, oy, sx, sy, tx, ty, xlo, xhi, ylo, yhi, nbr, width, height,
                     lam_s, lam_t, cost, pen, length):  # pragma: no cover - compiled
    """Fitness of greedy-decoded particles: length + lam_s * distance missed + lam_t * turns."""
    n_p = X.shape[0]
    m = X.shape[1] // 2
    buf = np.empty(((m + 1) * (width + height + 2) * 2 + 2, 2), np.int64)
    sq2 = math.sqrt(2.0)
    for p in range(n_p):
        n = _greedy_decode(X[p], ox, oy, sx, sy, tx, ty, xlo, xhi, ylo, yhi, nbr, width, buf)
        L = 0.0
        n_turns = 0
        pdx = 0
        pdy = 0
        for k in range(1, n):
            dx = buf[k, 0] - buf[k - 1, 0]
            dy = buf[k, 1] - buf[k - 1, 1]
            L += sq2 if (dx != 0 and dy != 0) else 1.0
            if k > 1 and (dx != pdx or dy != pdy):
                n_turns += 1
            pdx = dx
            pdy = dy
        miss = _octile(buf[n - 1, 0], buf[n - 1, 1], tx, ty)
        pen[p] = int(math.ceil(miss))
        length[p] = L
        cost[p] = L + lam_s * miss + lam_t * n_turns


# --------------------------------------------------------------------------- the swarm
class PSOParams(PlannerParams):
    """Parameters of the PSO local planner."""

    # defaults as in SPEC 7.4


    particles: int = Field(30, ge=1, le=10000, description="swarm size")
    iterations: int = Field(50, ge=0, le=100000, description="PSO iterations")
    waypoints: int = Field(2, ge=1, le=20, description="m, intermediate waypoints per particle")
    encoding: Literal["waypoints", "lateral"] = Field(
        "waypoints",
        description="'waypoints': m free waypoints; 'lateral': one lateral offset "
        "per step along the dominant axis of start -> target (the column-wise grid-PSO "
        "encoding; falls back to waypoints when the target is less than 2 steps away)",
    )
    w_start: float = Field(0.9, ge=0, le=2, description="inertia weight at the first iteration")
    w_end: float = Field(0.4, ge=0, le=2, description="inertia weight at the last iteration")
    c1: float = Field(2.0, ge=0, le=10, description="cognitive coefficient")
    c2: float = Field(2.0, ge=0, le=10, description="social coefficient")
    patience: int = Field(10, ge=1, description="early stop: feasible gbest unchanged this long")
    lam_static: float = Field(100.0, ge=0, description="penalty per blocked / out-of-window cell")
    lam_dynamic: float = Field(100.0, ge=0, description="penalty per predicted conflict")
    lam_corner: float = Field(100.0, ge=0, description="penalty per corner cut")
    lam_turn: float = Field(0.01, ge=0, description="weight of inflection points (tie-break)")


@dataclass
class LocalPlan:
    """Result of one swarm run: the decoded best path and whether it is feasible."""

    path: list[Cell]
    feasible: bool
    cost: float
    penalty: int
    length: float
    iterations: int
    best_iteration: int
    history: dict[str, list[float | None]]

    @property
    def status(self) -> Status:
        """``solved`` for a feasible path (no penalty), ``timeout`` when the budget ran out
        before the swarm found one."""
        return Status.SOLVED if self.feasible else Status.TIMEOUT


class SwarmPlanner:
    """Inertia-weight PSO over waypoint-encoded paths (SPEC 7.4).

    Parameters
    ----------
    params : PSOParams
    """

    def __init__(self, params: PSOParams | None = None) -> None:
        self.params = params or PSOParams()

    def plan(
        self,
        grid: GridMap,
        start: Cell,
        target: Cell,
        rng: np.random.Generator,
        *,
        bounds: tuple[int, int, int, int] | None = None,
        origin: Cell | None = None,
        blocked: np.ndarray | None = None,
        predictions: np.ndarray | None = None,
        unknown: np.ndarray | None = None,
        vmax: float | None = None,
        time_limit: float | None = None,
        decoding: str = "line",
    ) -> LocalPlan:
        """Search a path ``start -> target`` inside ``bounds`` (SPEC 7.4).

        Parameters
        ----------
        grid : GridMap
            Static map and move model.
        start, target : (x, y)
        rng : numpy.random.Generator
            The run's generator (initial swarm and the r1, r2 draws).
        bounds : (x_lo, x_hi, y_lo, y_hi), inclusive
            The window (default: the whole map). Waypoints are clipped to it; path cells outside
            it are penalised.
        origin : (x, y)
            Origin of the particle coordinates (default ``start``); components range over
            ``bounds - origin``.
        blocked : bool array [y, x]
            Static plus temporary obstacles (default ``grid.blocked``).
        predictions : int array (n_obs, n_h, 2)
            Predicted obstacle cells at times ``t + h`` (``-1`` where absent); beyond the last
            entry the obstacle stays at its last cell.
        unknown : bool array (n_obs,)
            Obstacles without a velocity estimate (may move to any neighbour at ``h = 1``).
        vmax : float
            Velocity bound (default: half the larger window extent, at least 1).
        time_limit : float
            Wall-clock budget in seconds, checked once per iteration.
        decoding : {"line", "greedy"}
            ``"line"``: SPEC 7.4 (Bresenham lines, penalties; space-time aware). ``"greedy"``
            (static maps only): greedy walks between waypoints over legal moves, penalised by
            the distance by which the walk misses the target.
        """
        p = self.params
        xlo, xhi, ylo, yhi = bounds if bounds is not None else (0, grid.width - 1, 0,
                                                                grid.height - 1)
        ox, oy = origin if origin is not None else start
        blk = grid.blocked if blocked is None else blocked
        if predictions is None or len(predictions) == 0:
            pred = np.full((0, 1, 2), -1, np.int64)
            unk = np.zeros(0, np.bool_)
        else:
            pred = np.ascontiguousarray(predictions, dtype=np.int64)
            unk = (np.zeros(len(pred), np.bool_) if unknown is None
                   else np.ascontiguousarray(unknown, dtype=np.bool_))
        box = (xlo, xhi, ylo, yhi)
        enc = _encoding(p, start, target, (ox, oy), box, decoding)
        if vmax is None:
            vmax = max(1.0, 0.5 * max(xhi - xlo, yhi - ylo))
        greedy = decoding == "greedy"
        nbr = grid.neighbor_table() if greedy else None

        def evaluate_swarm(X: np.ndarray, cost: np.ndarray, pen: np.ndarray,
                           length: np.ndarray) -> None:
            if enc.expand is not None:
                X = enc.expand(X)
            if greedy:
                _evaluate_greedy(X, ox, oy, start[0], start[1], target[0], target[1], xlo, xhi,
                                 ylo, yhi, nbr, grid.width, grid.height, p.lam_static,
                                 p.lam_turn, cost, pen, length)
                return
            _evaluate(X, ox, oy, start[0], start[1], target[0], target[1], xlo, xhi, ylo, yhi,
                      grid.connectivity == 8, grid.corner_cutting, blk, pred, unk,
                      p.lam_static, p.lam_dynamic, p.lam_corner, p.lam_turn, cost, pen, length)

        t0 = time.perf_counter()
        X = _initial_swarm(enc, rng, p.particles, blk, start, target, (ox, oy), box)
        gbest, best_it, it, hist = _fly(p, evaluate_swarm, X, enc, rng, vmax, t0, time_limit)
        # decode the best
        c1, p1, l1 = np.empty(1), np.empty(1, np.int64), np.empty(1)
        evaluate_swarm(gbest[None, :].copy(), c1, p1, l1)
        gpen = int(p1[0])
        xbest = gbest if enc.expand is None else enc.expand(gbest[None, :])[0]
        path = decode(grid, xbest, start, target, origin=(ox, oy), bounds=box,
                      decoding=decoding)
        return LocalPlan(path=path, feasible=gpen == 0, cost=float(c1[0]), penalty=gpen,
                         length=float(l1[0]), iterations=it, best_iteration=best_it, history=hist)


@dataclass
class _Encoding:
    """A particle's coordinates: ``d`` numbers in ``[lo, hi]``; ``expand`` maps a lateral
    encoding to the ``2 m`` waypoint coordinates (``None``: they are the waypoints)."""

    m: int
    d: int
    lo: np.ndarray
    hi: np.ndarray
    expand: Callable[[np.ndarray], np.ndarray] | None
    ax_long: int
    n_long: int
    delta: Cell


def _encoding(p: PSOParams, start: Cell, target: Cell, origin: Cell,
              box: tuple[int, int, int, int], decoding: str) -> _Encoding:
    """The waypoint encoding [L], or one lateral offset per step along the dominant axis."""
    (ox, oy), (xlo, xhi, ylo, yhi) = origin, box
    m = p.waypoints
    lo = np.tile(np.array([xlo - ox, ylo - oy], float), m)
    hi = np.tile(np.array([xhi - ox, yhi - oy], float), m)
    delta = (target[0] - start[0], target[1] - start[1])
    ax_long = 0 if abs(delta[0]) >= abs(delta[1]) else 1
    n_long = abs(delta[ax_long])
    if not (p.encoding == "lateral" and n_long >= 2 and decoding == "line"):
        return _Encoding(m, 2 * m, lo, hi, None, ax_long, n_long, delta)
    m = n_long - 1
    sgn = 1 if delta[ax_long] > 0 else -1
    long_rel = np.array([start[ax_long] + sgn * (i + 1) - origin[ax_long] for i in range(m)],
                        float)
    lat_lo = (ylo - oy) if ax_long == 0 else (xlo - ox)
    lat_hi = (yhi - oy) if ax_long == 0 else (xhi - ox)
    lat_axis = 1 - ax_long

    def expand(Xl: np.ndarray) -> np.ndarray:
        full = np.empty((Xl.shape[0], 2 * m))
        full[:, ax_long::2] = long_rel
        full[:, lat_axis::2] = Xl
        return full

    return _Encoding(m, m, np.full(m, float(lat_lo)), np.full(m, float(lat_hi)), expand,
                     ax_long, n_long, delta)


def _initial_swarm(enc: _Encoding, rng: np.random.Generator, n_p: int, blk: np.ndarray,
                   start: Cell, target: Cell, origin: Cell,
                   box: tuple[int, int, int, int]) -> np.ndarray:
    """Initial positions: uniform, waypoints on free window cells, particle 0 on the line."""
    (ox, oy), (xlo, xhi, ylo, yhi) = origin, box
    m = enc.m
    X = rng.uniform(enc.lo, enc.hi, size=(n_p, enc.d))
    free_y, free_x = np.nonzero(~blk[ylo : yhi + 1, xlo : xhi + 1])
    if enc.expand is not None:
        # particle 0: the straight line's lateral offsets
        lat0 = start[1 - enc.ax_long] - (oy if enc.ax_long == 0 else ox)
        X[0] = lat0 + (np.arange(1, m + 1) / enc.n_long) * enc.delta[1 - enc.ax_long]
    elif len(free_x):
        # waypoints start on free cells of the window (uniform among them, jittered)
        pick = rng.integers(0, len(free_x), size=(n_p, m))
        jit = rng.uniform(-0.5, 0.5, size=(n_p, enc.d))
        X[:, 0::2] = free_x[pick] + xlo - ox + jit[:, 0::2]
        X[:, 1::2] = free_y[pick] + ylo - oy + jit[:, 1::2]
    # particle 0: waypoints evenly on the straight segment start -> target
    for i in range(m if enc.expand is None else 0):
        f = (i + 1) / (m + 1)
        X[0, 2 * i] = start[0] + f * (target[0] - start[0]) - ox
        X[0, 2 * i + 1] = start[1] + f * (target[1] - start[1]) - oy
    return np.clip(X, enc.lo, enc.hi)


def _fly(p: PSOParams, evaluate_swarm: Callable[..., None], X: np.ndarray, enc: _Encoding,
         rng: np.random.Generator, vmax: float, t0: float, time_limit: float | None,
         ) -> tuple[np.ndarray, int, int, dict[str, list[float | None]]]:
    """The PSO iterations (SPEC 7.4): ``(gbest, best iteration, iterations, history)``."""
    n_p, d = X.shape
    cost, pen, length = np.empty(n_p), np.empty(n_p, np.int64), np.empty(n_p)
    V = np.zeros_like(X)
    evaluate_swarm(X, cost, pen, length)
    pbest, pcost, ppen = X.copy(), cost.copy(), pen.copy()
    g = int(np.argmin(pcost))
    gbest, gcost, gpen = pbest[g].copy(), float(pcost[g]), int(ppen[g])
    best_it = 0
    hist: dict[str, list[float | None]] = {"iteration_best": [], "best_so_far": [],
                                            "mean": [], "arrival_rate": []}
    unchanged = 0
    it = 0
    for it in range(1, p.iterations + 1):
        frac = (it - 1) / max(1, p.iterations - 1)
        w = p.w_start - (p.w_start - p.w_end) * frac
        r1 = rng.random((n_p, d))
        r2 = rng.random((n_p, d))
        X, V = pso_step(X, V, pbest, gbest, w, p.c1, p.c2, r1, r2, vmax, enc.lo, enc.hi)
        evaluate_swarm(X, cost, pen, length)
        better = cost < pcost
        pbest[better] = X[better]
        pcost[better] = cost[better]
        ppen[better] = pen[better]
        g = int(np.argmin(pcost))
        feas = pen == 0
        hist["iteration_best"].append(float(length[feas].min()) if feas.any() else None)
        hist["mean"].append(float(length[feas].mean()) if feas.any() else None)
        hist["arrival_rate"].append(float(feas.mean()))
        if pcost[g] < gcost - 1e-12:
            gcost, gbest, gpen = float(pcost[g]), pbest[g].copy(), int(ppen[g])
            best_it = it
            unchanged = 0
        else:
            unchanged += 1
        hist["best_so_far"].append(gcost if gpen == 0 else None)
        if gpen == 0 and unchanged >= p.patience:
            break
        if time_limit is not None and time.perf_counter() - t0 > time_limit:
            break
    return gbest, best_it, it, hist


def decode(
    grid: GridMap,
    x: np.ndarray,
    start: Cell,
    target: Cell,
    *,
    origin: Cell | None = None,
    bounds: tuple[int, int, int, int] | None = None,
    decoding: str = "line",
) -> list[Cell]:
    """Decode one particle into its cell path (SPEC 7.4 decoding, or the greedy option)."""
    xlo, xhi, ylo, yhi = bounds if bounds is not None else (0, grid.width - 1, 0, grid.height - 1)
    ox, oy = origin if origin is not None else start
    m = len(x) // 2
    buf = np.empty(((m + 1) * (grid.width + grid.height + 2) * 2 + 2, 2), np.int64)
    if decoding == "greedy":
        n = _greedy_decode(np.asarray(x, float), ox, oy, start[0], start[1], target[0],
                           target[1], xlo, xhi, ylo, yhi, grid.neighbor_table(), grid.width, buf)
    else:
        n = _decode(np.asarray(x, float), ox, oy, start[0], start[1], target[0], target[1],
                    xlo, xhi, ylo, yhi, grid.connectivity == 8, buf)
    return [(int(buf[i, 0]), int(buf[i, 1])) for i in range(n)]


def evaluate(
    grid: GridMap,
    X: np.ndarray,
    start: Cell,
    target: Cell,
    *,
    origin: Cell | None = None,
    bounds: tuple[int, int, int, int] | None = None,
    blocked: np.ndarray | None = None,
    predictions: np.ndarray | None = None,
    unknown: np.ndarray | None = None,
    params: PSOParams | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fitness ``(cost, penalty, length)`` of particles ``X`` (rows), see the module docstring."""
    p = params or PSOParams()
    xlo, xhi, ylo, yhi = bounds if bounds is not None else (0, grid.width - 1, 0, grid.height - 1)
    ox, oy = origin if origin is not None else start
    X = np.atleast_2d(np.asarray(X, float))
    if predictions is None or len(predictions) == 0:
        pred = np.full((0, 1, 2), -1, np.int64)
        unk = np.zeros(0, np.bool_)
    else:
        pred = np.ascontiguousarray(predictions, dtype=np.int64)
        unk = np.zeros(len(pred), np.bool_) if unknown is None else np.asarray(unknown, np.bool_)
    blk = grid.blocked if blocked is None else blocked
    cost = np.empty(len(X))
    pen = np.empty(len(X), np.int64)
    length = np.empty(len(X))
    _evaluate(X, ox, oy, start[0], start[1], target[0], target[1], xlo, xhi, ylo, yhi,
              grid.connectivity == 8, grid.corner_cutting, blk, pred, unk, p.lam_static,
              p.lam_dynamic, p.lam_corner, p.lam_turn, cost, pen, length)
    return cost, pen, length


# --------------------------------------------------------------------------- global planner
class PSOGlobalParams(PSOParams):
    """Parameters of PSO used as a global planner on the whole static map."""

    particles: int = Field(60, ge=1, le=10000, description="swarm size")
    iterations: int = Field(150, ge=0, le=100000, description="PSO iterations per restart")
    waypoints: int = Field(4, ge=1, le=20, description="m, intermediate waypoints per particle")
    patience: int = Field(30, ge=1, description="early stop: feasible gbest unchanged this long")
    restarts: int = Field(4, ge=1, le=1000, description="independent swarms; the best is kept")
    vmax: float | None = Field(None, gt=0, description="velocity bound (default: side / 4)")
    time_limit: float | None = Field(None, gt=0, description="stop after this many seconds")
    decoding: Literal["greedy", "line"] = Field(
        "greedy",
        description="'greedy': greedy walks over legal moves between the waypoints (misses "
        "penalised by distance); 'line': straight (Bresenham) lines with obstacle penalties",
    )


@register
class PSOGlobal(Planner):
    """PSO over waypoint-encoded paths on the whole map (no moving obstacles).

    The encoding of SPEC 7.4.
    """

    name = "pso"
    Params = PSOGlobalParams
    params: PSOGlobalParams

    capabilities = frozenset({"stochastic", "anytime"})

    def _search(self, grid: GridMap, start: Cell, goal: Cell, rng: np.random.Generator,
                time_limit: float | None) -> SearchRecord:
        p = self.params
        swarm = SwarmPlanner(PSOParams(**p.model_dump(
            exclude={"restarts", "vmax", "time_limit", "decoding"})))
        vmax = p.vmax if p.vmax is not None else max(1.0, max(grid.width, grid.height) / 4)
        limit = p.time_limit if time_limit is None else time_limit
        t0 = time.perf_counter()
        best: LocalPlan | None = None
        hist: dict[str, list[float | None]] = {"iteration_best": [], "best_so_far": [],
                                                "mean": [], "arrival_rate": []}
        iters = 0
        best_iter = None
        bsf: float | None = None
        for _ in range(p.restarts):
            left = None if limit is None else limit - (time.perf_counter() - t0)
            if left is not None and left <= 0:
                break
            lp = swarm.plan(grid, start, goal, rng, origin=(0, 0), vmax=vmax, time_limit=left,
                            decoding=p.decoding)
            for k in ("iteration_best", "mean", "arrival_rate"):
                hist[k].extend(lp.history[k])
            for ib in lp.history["iteration_best"]:
                if ib is not None and (bsf is None or ib < bsf - 1e-12):
                    bsf = ib
                hist["best_so_far"].append(bsf)
            if lp.feasible and (best is None or lp.length < best.length - 1e-12):
                best = lp
                best_iter = iters + max(1, lp.best_iteration)
            iters += lp.iterations
        record = SearchRecord(Status.TIMEOUT, runtime_s=time.perf_counter() - t0,
                              iterations=iters, ant_steps=iters * p.particles, history=hist)
        if best is None:
            return record
        record.status = Status.SOLVED
        record.path = best.path
        # SPEC 9 from the recorded curves, exactly as for the colonies (best_iter, the restart
        # that produced the returned path, can differ when a restart ties the best length)
        record.best_iteration = metrics.convergence_iteration(hist["best_so_far"]) or best_iter
        record.stable_iteration = metrics.stable_iteration(hist["iteration_best"],
                                                           hist["best_so_far"])
        return record
