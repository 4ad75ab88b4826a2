"""The colony template: parameters shared by every variant, heuristic tables, and the call into
the compiled engine. A variant is a subclass that sets its defaults and overrides the hooks
:meth:`Colony.schedules`, :meth:`Colony.options` and :meth:`Colony.heuristic_kind`."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator

from agvplan import metrics
from agvplan.grid import DIR_COSTS, DIRECTIONS, GridMap
from agvplan.planners.aco import engine
from agvplan.planners.base import Planner, PlannerParams
from agvplan.result import SearchRecord, Status

__all__ = [
    "Colony", "ColonyParams", "heuristic_table", "log_heuristic_table", "no_arrival_reason",
    "progress_reporter",
]


class ColonyParams(PlannerParams):
    """Options every colony shares (SPEC 2-3)."""

    ants: int = Field(100, ge=1, le=100_000, description="K, ants per iteration")
    iterations: int = Field(150, ge=1, le=100_000, description="I_N(max), iterations")
    Q: float = Field(1.0, gt=0, description="deposit intensity of Eq. 4 (the paper's 'rho = 1')")
    tau0: float = Field(1.0, gt=0, description="initial pheromone on every edge (>= 1e-300)")
    tau_floor: float = Field(
        1e-12, gt=0, description="numerical pheromone floor ('zero'; >= 1e-300)"
    )
    heuristic: Literal["goal", "edge"] = Field(
        "goal",
        description="'goal': eta = 1 / distance(candidate, goal) (default); "
        "'edge': the paper's literal eta = 1 / d_ij",
    )
    directed: bool = Field(False, description="deposit on i->j only (default: both directions)")
    time_limit: float | None = Field(
        None,
        gt=0,
        description="stop after this many seconds, counted from the call (checked between "
        "chunks of ants, about every 0.1 s; the set-up and the first iteration always run "
        "whole)",
    )
    smooth_path: bool = Field(
        False,
        description="post-process the best path with greedy shortcuts (not in the paper; the "
        "JSON then also reports unsmoothed_length and unsmoothed_turns)",
    )
    max_ant_steps: int | None = Field(
        None,
        ge=1,
        description="moves an ant may make before it gives up, dropped without pheromone "
        "rules (default 10 * (width + height): never binds on 20x20 maps, where an ant cannot "
        "make more than free cells + rollback budget moves)",
    )

    @field_validator("tau0", "tau_floor")
    @classmethod
    def _normal_float(cls, value: float) -> float:
        """Pheromone stays in the normal float64 range, where the engine's vectorised log is
        exact (subnormal numbers would be read wrongly)."""
        if value < 1e-300:
            raise ValueError("must be at least 1e-300")
        return value


def heuristic_table(
    grid: GridMap,
    goal: tuple[int, int],
    kind: str,
    start: tuple[int, int] | None = None,
    angle_threshold: float = 90.0,
    cells: tuple[int, int] | None = None,
) -> np.ndarray:
    """Heuristic eta for every directed edge, shape ``(n_cells * 8,)`` (only the cells
    ``lo <= c < hi`` when ``cells = (lo, hi)`` is given: shape ``((hi - lo) * 8,)``).

    ``kind``: ``"goal"`` (1 / Euclidean distance from the candidate cell to the goal),
    ``"none"`` (1 on every legal edge: the variant computes its heuristic in the kernel),
    ``"edge"`` (1 / d_ij, the paper's literal text), ``"direction"`` (IACA, SPEC 5.1: the goal
    heuristic doubled for moves within ``angle_threshold`` degrees of the start-to-goal
    direction). Each source cell's row is divided by its maximum: a per-source constant cancels
    in Eq. 2 and in the ACS argmax, and keeps ``eta ** beta`` far from underflow.
    """
    lo, hi = (0, grid.n_cells) if cells is None else cells
    nbr = grid.neighbor_table()[lo:hi]
    n = hi - lo
    gx, gy = goal
    dirs = np.array(DIRECTIONS, dtype=float)  # (8, 2)
    if kind == "none":
        val = np.ones((n, 8))
    elif kind == "edge":
        val = np.broadcast_to(1.0 / DIR_COSTS, (n, 8))
    else:
        xs = (np.arange(lo, hi) % grid.width)[:, None] + dirs[None, :, 0]
        ys = (np.arange(lo, hi) // grid.width)[:, None] + dirs[None, :, 1]
        dist = np.hypot(xs - gx, ys - gy)
        val = 1.0 / np.where(dist > 0, dist, 0.5)  # 1 / dist, and 2 for the move onto the goal
        if kind == "direction":
            assert start is not None
            sx, sy = goal[0] - start[0], goal[1] - start[1]
            norm = math.hypot(sx, sy) * np.hypot(dirs[:, 0], dirs[:, 1])
            dot = dirs[:, 0] * sx + dirs[:, 1] * sy
            cos = np.where(norm > 0, dot / np.where(norm > 0, norm, 1.0), -1.0)
            ang = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
            val = val * np.where(ang < angle_threshold, 2.0, 1.0)[None, :]
    eta = np.where(nbr >= 0, val, 0.0)
    row_max = eta.max(axis=1, keepdims=True)
    eta = np.where(row_max > 0, eta / np.where(row_max > 0, row_max, 1.0), 0.0)
    return eta.reshape(-1)


def near_free_cells(grid: GridMap) -> np.ndarray:
    """Cells with no obstacle (or map border) among their 8 neighbours."""
    pad = np.ones((grid.height + 2, grid.width + 2), dtype=bool)
    pad[1:-1, 1:-1] = grid.blocked
    h, w = grid.height, grid.width
    near = np.zeros((h, w), dtype=bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            near |= pad[1 + dy : h + 1 + dy, 1 + dx : w + 1 + dx]
    return (~near).reshape(-1)


_WARM = False
_BLOCK = 1 << 16  # cells per block of the heuristic table (bounds the temporaries)
_PROGRESS: ContextVar[engine.Progress | None] = ContextVar("agvplan_colony_progress", default=None)


@contextmanager
def progress_reporter(report: engine.Progress | None) -> Iterator[None]:
    """Within the ``with`` block, colony runs call ``report(iterations_done, iterations,
    best_length)`` between chunks of compiled work (about every 0.1 s; a short run may never
    call it). The command line draws its progress bar with it."""
    token = _PROGRESS.set(report)
    try:
        yield
    finally:
        _PROGRESS.reset(token)


def log_heuristic_table(
    grid: GridMap, goal: tuple[int, int], kind: str, start: tuple[int, int] | None = None,
    angle_threshold: float = 90.0,
) -> np.ndarray:
    """``log`` of :func:`heuristic_table` on legal edges (0 elsewhere), built block by block of
    cells, so that its temporaries stay small on large maps."""
    out = np.empty(grid.n_cells * 8)
    for lo in range(0, grid.n_cells, _BLOCK):
        hi = min(lo + _BLOCK, grid.n_cells)
        eta = heuristic_table(grid, goal, kind, start, angle_threshold, cells=(lo, hi))
        engine.log_table(eta, out[lo * 8 : hi * 8])
    return out


def _warm_up() -> None:
    """Load (or compile) the engine once per process, so that ``runtime_s`` is planning time."""
    global _WARM
    if _WARM:
        return
    _WARM = True
    tiny = GridMap(np.zeros((2, 2), dtype=bool), "warm-up")
    ones = np.ones(1)
    problem = engine.ColonyProblem(tiny.neighbor_table(), DIR_COSTS, 2, 0, 3, np.zeros(32),
                                   np.ones(4, dtype=bool))
    sched = engine.Schedules(ones, ones, ones, ones, np.ones(2))
    engine.run_colony(problem, sched, engine.options(), np.random.default_rng(0))


def no_arrival_reason(run: engine.ColonyRun, opts: engine.ColonyOptions, grid: GridMap,
                      time_limit: float | None, runtime_s: float) -> str:
    """Why no ant of a run reached the goal, in one sentence with what to try instead."""
    iters = run.hist.shape[1]
    ants = run.gave_up + run.deadlocked
    where = (f"in {iters} iteration{'s' if iters != 1 else ''} ({ants} ants, "
             f"{runtime_s:.1f} s)")
    if time_limit is not None and iters < opts.iterations:
        return (f"no ant reached the goal {where}: the time limit of {time_limit:g} s ran out; "
                "try a larger time_limit, or the exact astar")
    parts = []
    if run.deadlocked:
        why = f"rollback budget {opts.budget} spent" if opts.rollback else "no rollback"
        parts.append(f"{run.deadlocked} ended in a dead end of their own path ({why})")
    if run.gave_up:
        parts.append(f"{run.gave_up} gave up after max_ant_steps = {opts.max_steps} moves")
    return (f"no ant reached the goal {where}: {' and '.join(parts)}; far from the goal the "
            f"1/distance heuristic hardly steers on a {grid.width}x{grid.height} map, so the "
            "ants wander; more iterations, a larger rollback_budget or max_ant_steps may help, "
            "the exact astar solves it")


class Colony(Planner):
    """Template for the ant colony variants (see the module docstring)."""

    Params = ColonyParams
    capabilities = frozenset({"stochastic", "anytime", "colony"})
    params: ColonyParams

    # -------------------------------------------------------------- hooks for the variants
    def heuristic_kind(self) -> str:
        """Which :func:`heuristic_table` kind this variant uses."""
        return self.params.heuristic

    def schedules(self, iterations: int) -> dict[str, np.ndarray]:
        """Per-iteration ``alpha``, ``beta``, ``zeta`` (retention), ``q0`` and the stagnation table
        ``zeta_stag`` (index = iterations without improvement)."""
        raise NotImplementedError

    @staticmethod
    def fixed_schedules(iterations: int, alpha: float, beta: float, zeta: float) -> dict:
        """Schedules of a colony with fixed alpha, beta and zeta (no ACS, no stagnation rule)."""
        return {
            "alpha": np.full(iterations, alpha),
            "beta": np.full(iterations, beta),
            "zeta": np.full(iterations, zeta),
            "q0": np.zeros(iterations),
            "zeta_stag": np.full(iterations + 1, zeta),
        }

    def options(self, grid: GridMap) -> dict[str, Any]:
        """Engine options beyond the shared ones (fields of :class:`engine.ColonyOptions`)."""
        return {}

    # -------------------------------------------------------------- the shared run
    def _search(self, grid: GridMap, start: tuple[int, int], goal: tuple[int, int],
                rng: np.random.Generator, time_limit: float | None) -> SearchRecord:
        p = self.params
        _warm_up()
        t0 = time.perf_counter()
        nbr = grid.neighbor_table()
        leta = log_heuristic_table(
            grid, goal, self.heuristic_kind(), start, getattr(p, "angle_threshold", 90.0)
        )
        problem = engine.ColonyProblem(
            nbr, DIR_COSTS, grid.width, grid.index(*start), grid.index(*goal), leta,
            near_free_cells(grid),
        )
        opts = engine.options(**{
            "ants": p.ants, "iterations": p.iterations, "budget": max(grid.width, grid.height),
            "directed": p.directed,
            "max_steps": p.max_ant_steps or 10 * (grid.width + grid.height),
            "Q": p.Q, "tau0": p.tau0, "floor": p.tau_floor, "psi": 1.0, "mmas_ratio": 50.0,
            **self.options(grid),
        })
        run = engine.run_colony(
            problem, engine.Schedules(**self.schedules(p.iterations)), opts, rng,
            time_limit=p.time_limit, t0=t0, progress=_PROGRESS.get(),
        )
        path, best_len, hist = run.best_path, run.best_len, run.hist
        history = _history(hist)
        record = SearchRecord(
            Status.SOLVED, runtime_s=time.perf_counter() - t0, iterations=int(hist.shape[1]),
            best_iteration=metrics.convergence_iteration(history["best_so_far"]),
            stable_iteration=metrics.stable_iteration(history["iteration_best"],
                                                      history["best_so_far"]),
            ant_steps=run.ant_steps, history=history,
        )
        if not math.isfinite(best_len) or len(path) == 0:
            record.status = Status.TIMEOUT
            record.extra["timeout_reason"] = no_arrival_reason(
                run, opts, grid, p.time_limit, record.runtime_s
            )
            return record
        if p.smooth_path:
            record.extra["unsmoothed_length"] = float(best_len)
            record.extra["unsmoothed_turns"] = metrics.turns([grid.cell(int(c)) for c in path])
            path = path.copy()
            pos = np.full(grid.n_cells, -1, np.int64)
            n = engine.smooth(path, len(path), nbr, grid.width, DIR_COSTS, grid.connectivity == 8, pos)
            path = path[:n]
        record.path = [grid.cell(int(c)) for c in path]
        return record


def _history(hist: np.ndarray) -> dict[str, list[float | None]]:
    """The per-iteration curves of a run (rows of ``hist``; NaN: no ant arrived)."""

    def lst(row: np.ndarray) -> list[float | None]:
        return [None if math.isnan(v) else float(v) for v in row]

    return {
        "iteration_best": lst(hist[0]),
        "best_so_far": lst(hist[1]),
        "mean": lst(hist[2]),
        "arrival_rate": [float(v) for v in hist[3]],
    }
