"""The colony template: parameters shared by every variant, heuristic tables, and the call into
the compiled engine. A variant is a subclass that sets its defaults and overrides the hooks
:meth:`Colony.schedules`, :meth:`Colony.options` and :meth:`Colony.heuristic_kind`."""

from __future__ import annotations

import math
import time
from typing import Literal

import numpy as np
from pydantic import Field, field_validator

from agvplan import metrics
from agvplan.grid import DIR_COSTS, DIRECTIONS, GridMap
from agvplan.planners.aco import engine
from agvplan.planners.base import Planner, PlannerParams
from agvplan.result import PlanResult, Status

__all__ = ["Colony", "ColonyParams", "heuristic_table"]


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
        description="'goal': eta = 1 / distance(candidate, goal) (SPEC 2.2 default); "
        "'edge': the paper's literal eta = 1 / d_ij",
    )
    directed: bool = Field(False, description="deposit on i->j only (default: both directions)")
    time_limit: float | None = Field(
        None,
        gt=0,
        description="stop after this many seconds, counted from the call (checked between "
        "ants; the set-up and the first iteration always run whole)",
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
) -> np.ndarray:
    """Heuristic eta for every directed edge, shape ``(n_cells * 8,)``.

    ``kind``: ``"goal"`` (1 / Euclidean distance from the candidate cell to the goal),
    ``"none"`` (1 on every legal edge: the variant computes its heuristic in the kernel),
    ``"edge"`` (1 / d_ij, the paper's literal text), ``"direction"`` (IACA, SPEC 5.1: the goal
    heuristic doubled for moves within ``angle_threshold`` degrees of the start-to-goal
    direction). Each source cell's row is divided by its maximum: a per-source constant cancels
    in Eq. 2 and in the ACS argmax, and keeps ``eta ** beta`` far from underflow.
    """
    nbr = grid.neighbor_table()
    n = grid.n_cells
    gx, gy = goal
    dirs = np.array(DIRECTIONS, dtype=float)  # (8, 2)
    if kind == "none":
        val = np.ones((n, 8))
    elif kind == "edge":
        val = np.broadcast_to(1.0 / DIR_COSTS, (n, 8))
    else:
        xs = (np.arange(n) % grid.width)[:, None] + dirs[None, :, 0]
        ys = (np.arange(n) // grid.width)[:, None] + dirs[None, :, 1]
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


def _warm_up() -> None:
    """Load (or compile) the engine once per process, so that ``runtime_s`` is planning time."""
    global _WARM
    if _WARM:
        return
    _WARM = True
    tiny = GridMap(np.zeros((2, 2), dtype=bool), "warm-up")
    n = engine.N_IOPT
    iopt = np.zeros(n, np.int64)
    iopt[engine.I_ANTS] = iopt[engine.I_ITERATIONS] = iopt[engine.I_MAX_STEPS] = 1
    ones = np.ones(1)
    engine.run_colony(
        tiny.neighbor_table(), DIR_COSTS, 2, 0, 3, np.ones(32), np.ones(4, dtype=bool),
        ones, ones, ones, ones, np.ones(2), iopt, np.ones(engine.N_FOPT), np.random.default_rng(0),
    )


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

    def options(self, grid: GridMap) -> tuple[dict[str, int], dict[str, float]]:
        """Engine options beyond the shared ones (keys of :data:`engine.IOPT` / ``FOPT``)."""
        return {}, {}

    # -------------------------------------------------------------- the shared run
    def _solve(self, grid, start, goal, rng, result: PlanResult) -> PlanResult:
        p = self.params
        _warm_up()
        t0 = time.perf_counter()
        nbr = grid.neighbor_table()
        eta = heuristic_table(
            grid, goal, self.heuristic_kind(), start, getattr(p, "angle_threshold", 90.0)
        )
        sched = self.schedules(p.iterations)
        iopt = np.zeros(engine.N_IOPT, np.int64)
        fopt = np.zeros(engine.N_FOPT, np.float64)
        iopt[engine.I_ANTS] = p.ants
        iopt[engine.I_ITERATIONS] = p.iterations
        iopt[engine.I_BUDGET] = max(grid.width, grid.height)
        iopt[engine.I_DIRECTED] = int(p.directed)
        iopt[engine.I_MAX_STEPS] = p.max_ant_steps or 10 * (grid.width + grid.height)
        fopt[engine.F_Q] = p.Q
        fopt[engine.F_TAU0] = p.tau0
        fopt[engine.F_FLOOR] = p.tau_floor
        fopt[engine.F_PSI] = 1.0
        fopt[engine.F_MMAS_RATIO] = 50.0
        fopt[engine.F_TIME_LIMIT] = p.time_limit or 0.0
        fopt[engine.F_T0] = t0
        ints, floats = self.options(grid)
        for k, v in ints.items():
            iopt[engine.IOPT[k]] = int(v)
        for k, x in floats.items():
            fopt[engine.FOPT[k]] = float(x)
        path, best_len, hist, steps = engine.run_colony(
            nbr,
            DIR_COSTS,
            grid.width,
            grid.index(*start),
            grid.index(*goal),
            eta,
            near_free_cells(grid),
            sched["alpha"],
            sched["beta"],
            sched["zeta"],
            sched["q0"],
            sched["zeta_stag"],
            iopt,
            fopt,
            rng,
        )
        result.runtime_s = time.perf_counter() - t0
        result.ant_steps = int(steps)
        result.iterations = int(hist.shape[1])

        def lst(row: np.ndarray) -> list[float | None]:
            return [None if math.isnan(v) else float(v) for v in row]

        result.history = {
            "iteration_best": lst(hist[0]),
            "best_so_far": lst(hist[1]),
            "mean": lst(hist[2]),
            "arrival_rate": [float(v) for v in hist[3]],
        }
        result.best_iteration = metrics.convergence_iteration(result.history["best_so_far"])
        result.stable_iteration = metrics.stable_iteration(
            result.history["iteration_best"], result.history["best_so_far"]
        )
        if not math.isfinite(best_len) or len(path) == 0:
            result.status = Status.TIMEOUT
            return result
        result.status = Status.SOLVED
        if p.smooth_path:
            result.extra["unsmoothed_length"] = float(best_len)
            result.extra["unsmoothed_turns"] = metrics.turns([grid.cell(int(c)) for c in path])
            path = path.copy()
            pos = np.full(grid.n_cells, -1, np.int64)
            n = engine.smooth(path, len(path), nbr, grid.width, DIR_COSTS, grid.connectivity == 8, pos)
            path = path[:n]
        result.path = [grid.cell(int(c)) for c in path]
        return result
