"""Discrete-time simulator of one AGV among moving obstacles (SPEC 7.1, issue 4 item 4).

The AGV plans its global path with a registered planner (IACA-ADPA by default), then at every
step lets the :class:`~agvplan.dynamic.window.ScrollWindow` decide (continue, wait, PSO local
re-plan, block-and-bypass, global re-plan, step aside); the obstacles move by their rules; actual
collisions (vertex, swap, diagonal crossing) are counted. The result holds the trajectory, every
event and the metrics; :meth:`SimResult.to_dict` is the ``trajectory.json`` document.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from agvplan import metrics as _metrics
from agvplan.dynamic.config import WindowConfig
from agvplan.dynamic.obstacles import Obstacle, obstacle_tracks
from agvplan.dynamic.window import EVENT_KINDS, ScrollWindow, edge_conflict
from agvplan.errors import InputError
from agvplan.grid import GridMap
from agvplan.options import build_options
from agvplan.planners.astar import astar
from agvplan.planners.base import get_planner, make_planner
from agvplan.result import Status

__all__ = ["TRAJECTORY_KEYS", "HeldCellsGrid", "SimResult", "StepRecord", "global_plan", "simulate"]

Cell = tuple[int, int]

#: Keys of ``trajectory.json``, in order (issue 4, item 6).
TRAJECTORY_KEYS = ("status", "scenario", "reached", "steps", "collisions", "agv", "obstacles",
                   "events", "metrics")

#: Default global planner settings: IACA-ADPA with a modest colony (speed).
DEFAULT_PLANNER = "iaca-adpa"
DEFAULT_PLANNER_PARAMS: dict[str, Any] = {"ants": 30, "iterations": 30}


@dataclass
class StepRecord:
    """What the window saw and decided at step ``t`` (for animations and figures)."""

    t: int
    agv: Cell
    label: str
    bounds: tuple[int, int, int, int]
    predicted: dict[str, list[Cell]]
    route: list[Cell]


@dataclass
class SimResult:
    """One simulated run; :meth:`to_dict` gives the ``trajectory.json`` document."""

    scenario: dict[str, Any]
    reached: bool
    agv: list[Cell]
    obstacles: dict[str, list[Cell | None]]
    events: list[dict[str, Any]]
    metrics: dict[str, Any]
    collision_log: list[dict[str, Any]]
    global_path: list[Cell]
    records: list[StepRecord] = field(default_factory=list)
    #: Wall-clock seconds of every decision by category: ``plain`` (no planner ran),
    #: ``pso`` (PSO local planning, no global re-plan), ``global`` (a global re-plan ran).
    decision_s: dict[str, list[float]] = field(default_factory=dict)
    #: ``solved`` (reached the goal), ``no_path`` (no global path P) or ``timeout`` (T_max
    #: steps passed first); collisions are counted apart (``collisions``).
    status: Status = Status.TIMEOUT

    @property
    def steps(self) -> int:
        """Number of simulated steps T (the AGV list has T + 1 entries)."""
        return len(self.agv) - 1

    @property
    def collisions(self) -> int:
        """Number of actual collisions."""
        return len(self.collision_log)

    def to_dict(self) -> dict[str, Any]:
        """The ``trajectory.json`` document (keys :data:`TRAJECTORY_KEYS`)."""
        return {
            "status": self.status.value,
            "scenario": self.scenario,
            "reached": bool(self.reached),
            "steps": self.steps,
            "collisions": self.collisions,
            "agv": [[int(x), int(y)] for x, y in self.agv],
            "obstacles": {
                oid: [None if c is None else [int(c[0]), int(c[1])] for c in cells]
                for oid, cells in self.obstacles.items()
            },
            "events": self.events,
            "metrics": self.metrics,
        }


def global_plan(
    grid: GridMap,
    start: Cell,
    goal: Cell,
    algorithm: str = DEFAULT_PLANNER,
    params: dict[str, Any] | None = None,
    seed: int = 0,
) -> list[Cell] | None:
    """The reference path P from the global planner (``None`` if it finds none).

    An inner call: no A* yardstick runs (an ``exact`` planner is the A* search itself).
    """
    if "exact" in get_planner(algorithm).capabilities:
        return astar(grid, start, goal)[0]
    p = DEFAULT_PLANNER_PARAMS if params is None and algorithm == DEFAULT_PLANNER else params
    res = make_planner(algorithm, **(p or {})).plan(grid, start, goal, seed=seed, yardstick=False)
    return list(res.path) if res.solved else None


class HeldCellsGrid(GridMap):
    """The static map with cells held by moving obstacles closed (SPEC 7.3 global re-plan).

    A held cell cannot be entered, but unlike a static obstacle it does not forbid diagonal
    moves past its corner: SPEC 7.2 defines no corner conflict with a moving obstacle, so the
    re-planner must not be stricter than the conflict rules.
    """

    def __init__(self, base: GridMap, cells: set[Cell]) -> None:
        held = {c for c in cells if base.in_bounds(*c)}
        super().__init__(base.with_blocked(held).blocked, base.name,
                         connectivity=base.connectivity, corner_cutting=base.corner_cutting)
        self._base = base
        self._held = held
        self._held_table: np.ndarray | None = None

    def move_legal(self, a: Cell, b: Cell) -> bool:
        return a not in self._held and b not in self._held and self._base.move_legal(a, b)

    def neighbor_table(self) -> np.ndarray:
        if self._held_table is None:
            table = self._base.neighbor_table().copy()
            idx = np.array([self.index(*c) for c in self._held], dtype=np.int64)
            if len(idx):
                table[np.isin(table, idx)] = -1
                table[idx, :] = -1
            table.setflags(write=False)
            self._held_table = table
        return self._held_table


def _replanner(grid, goal, algorithm, params, mode, rng):
    """The global re-planner of SPEC 7.3 item 2 (the scenario's planner, or A* for speed)."""

    def replan(cell: Cell, blocked: set[Cell]) -> list[Cell] | None:
        g2 = HeldCellsGrid(grid, blocked)
        if mode == "astar":
            return astar(g2, cell, goal)[0]
        return global_plan(g2, cell, goal, algorithm, params, int(rng.integers(0, 2**31 - 1)))

    return replan


def _length(cells: Sequence[Cell]) -> float:
    return _metrics.path_length(list(cells)) if len(cells) > 1 else 0.0


def simulate(
    grid: GridMap,
    start: Cell,
    goal: Cell,
    obstacles: Sequence[Obstacle],
    *,
    window: WindowConfig | None = None,
    name: str = "scenario",
    algorithm: str = DEFAULT_PLANNER,
    planner_params: dict[str, Any] | None = None,
    planner_seed: int = 0,
    replan: str = "planner",
    global_path: Sequence[Cell] | None = None,
    max_steps: int | None = None,
    seed: int = 0,
    record: bool = False,
    scenario_info: dict[str, Any] | None = None,
    **window_options: Any,
) -> SimResult:
    """Run the AGV from ``start`` to ``goal`` among ``obstacles`` (SPEC 7.1).

    Parameters
    ----------
    grid : GridMap
    start, goal : (x, y)
    obstacles : sequence of Obstacle
    window : WindowConfig, optional
        Scroll-window settings (radius, horizon, side_wait_limit, pso, cautious, defer_unknown,
        pass_first, safety_field, safety_memory); ``**window_options`` override single fields
        (``radius=4``).
    algorithm, planner_params, planner_seed
        Global planner for P (and for re-planning unless ``replan="astar"``).
    replan : {"planner", "astar"}
        Global re-planning with the scenario's planner (default) or exact A* (SPEC 7.3 option).
    global_path : sequence of cells, optional
        Use this P instead of planning it.
    max_steps : int, optional
        T_max (default ``4 |P|``, SPEC 7.1).
    seed : int
        Seed of the run's generator (PSO, re-planning).
    record : bool
        Keep a :class:`StepRecord` per step (animations).

    Examples
    --------
    >>> from agvplan.grid import GridMap
    >>> g = GridMap(np.zeros((3, 5), bool), "corridor")
    >>> res = simulate(g, (0, 1), (4, 1), [], global_path=[(x, 1) for x in range(5)])
    >>> res.status.value, res.steps, res.collisions
    ('solved', 4, 0)
    """
    cfg = build_options(WindowConfig, "window", window, window_options)
    start = grid.check_cell(start, "agv start")
    goal = grid.check_cell(goal, "agv goal")
    if replan not in ("planner", "astar"):
        raise InputError(f"replan must be 'planner' or 'astar', got {replan!r}")
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    if global_path is None:
        P = global_plan(grid, start, goal, algorithm, planner_params, planner_seed)
    else:
        P = [cast(Cell, tuple(c)) for c in global_path]
    plan_s = time.perf_counter() - t0
    info = {"name": name, "map": grid.name, "width": grid.width, "height": grid.height,
            "connectivity": grid.connectivity, "corner_cutting": grid.corner_cutting,
            "start": list(start), "goal": list(goal), "planner": algorithm,
            "planner_seed": planner_seed, "replan": replan, "seed": seed, "radius": cfg.radius,
            "horizon": cfg.resolved_horizon, "cautious": cfg.cautious,
            "defer_unknown": cfg.defer_unknown, "pass_first": cfg.pass_first,
            "safety_field": cfg.safety_field, "safety_memory": cfg.safety_memory,
            **(scenario_info or {})}
    if P is None:
        info["global_path"] = None
        tracks = obstacle_tracks(grid, obstacles, 0)
        return SimResult(info, start == goal, [start], tracks, [],
                         {"reached": start == goal, "global_planner_failed": True,
                          "global_plan_s": plan_s}, [], [],
                         status=Status.SOLVED if start == goal else Status.NO_PATH)
    T = int(max_steps) if max_steps is not None else 4 * len(P)
    tracks = obstacle_tracks(grid, obstacles, T)
    info["global_path"] = [list(c) for c in P]
    info["global_length"] = _length(P)
    info["max_steps"] = T
    win = ScrollWindow(grid, goal, cfg,
                       replan=_replanner(grid, goal, algorithm, planner_params, replan, rng),
                       rng=rng)
    run = _run(grid, goal, win, list(P), tracks, T, record)
    for oid in tracks:
        tracks[oid] = tracks[oid][: len(run.traj)]
    reached = run.traj[-1] == goal
    m = _sim_metrics(run, reached, info["global_length"], plan_s)
    return SimResult(info, reached, run.traj, tracks, run.events, m, run.collision_log,
                     list(P), run.records, run.dts,
                     status=Status.SOLVED if reached else Status.TIMEOUT)


@dataclass
class _Run:
    """What the step loop of :func:`simulate` produced."""

    traj: list[Cell]
    events: list[dict[str, Any]]
    collision_log: list[dict[str, Any]]
    dts: dict[str, list[float]]
    records: list[StepRecord]


def _run(grid: GridMap, goal: Cell, window: ScrollWindow, route: list[Cell],
         tracks: dict[str, list[Cell | None]], T: int, record: bool) -> _Run:
    """Step the AGV under ``window`` until it reaches ``goal`` or ``T`` steps have passed."""
    ids = list(tracks)
    agv = route[0]
    traj = [agv]
    events: list[dict[str, Any]] = []
    collision_log = [{"t": 0, "obstacle": oid, "kind": "vertex"} for oid in ids
                     if tracks[oid][0] == agv]
    dts: dict[str, list[float]] = {"plain": [], "pso": [], "global": []}
    records: list[StepRecord] = []
    t = 0
    while agv != goal and t < T:
        positions = {oid: tracks[oid][t] for oid in ids}
        tic = time.perf_counter()
        dec = window.decide(t, agv, route, positions)
        cat = "global" if dec.replanned else ("pso" if dec.used_pso else "plain")
        dts[cat].append(time.perf_counter() - tic)
        nxt = dec.next_cell
        if nxt != agv and not grid.move_legal(agv, nxt):  # pragma: no cover - a bug guard
            raise RuntimeError(f"illegal AGV move {agv} -> {nxt} at t={t} ({dec.label})")
        if record:
            records.append(StepRecord(
                t, agv, dec.label, window.bounds(agv),
                {e.id: e.track[: window.horizon + 1] for e in window.sense_cache},
                [agv] + list(dec.route)))
        for oid in ids:
            kind = edge_conflict(agv, nxt, tracks[oid][t], tracks[oid][t + 1])
            if kind is not None:
                collision_log.append({"t": t + 1, "obstacle": oid, "kind": kind})
        events.extend(dec.events)
        agv = nxt
        route = list(dec.route) if dec.route else [agv]
        if route[0] != agv:
            route = [agv] + route
        traj.append(agv)
        t += 1
    if record:
        records.append(StepRecord(t, agv, "arrived" if agv == goal else "stopped",
                                  window.bounds(agv), {}, [agv]))
    return _Run(traj, events, collision_log, dts, records)


def _sim_metrics(run: _Run, reached: bool, global_length: float,
                 plan_s: float) -> dict[str, Any]:
    """The ``metrics`` of ``trajectory.json`` (NaN and infinities as ``None``)."""
    traj, events, dts = run.traj, run.events, run.dts
    counts = {k: sum(1 for e in events if e["kind"] == k) for k in EVENT_KINDS}
    executed = _length(traj)
    all_dt = dts["plain"] + dts["pso"] + dts["global"]
    waits = sum(1 for a, b in zip(traj, traj[1:], strict=False) if a == b)

    def med_ms(v: list[float]) -> float | None:
        return 1e3 * statistics.median(v) if v else None

    m = {
        "reached": reached,
        "steps": len(traj) - 1,
        "executed_length": executed,
        "global_length": global_length,
        "extra_length": executed - global_length if reached else None,
        "waits": waits,
        "side_waits": counts["side_wait"],
        "local_replans": counts["local_replan"],
        "block_bypass": counts["block_bypass"],
        "global_replans": counts["global_replan"],
        "step_asides": counts["step_aside"],
        "field_waits": counts["field_wait"],
        "field_steps": counts["field_step"],
        "collisions": len(run.collision_log),
        "collision_log": run.collision_log,
        "decision_ms_median": med_ms(all_dt),
        "decision_ms_max": 1e3 * max(all_dt) if all_dt else None,
        "decision_ms_median_plain": med_ms(dts["plain"]),
        "decision_ms_median_pso": med_ms(dts["pso"]),
        "decision_ms_median_global": med_ms(dts["global"]),
        "global_plan_s": plan_s,
    }
    for k, v in list(m.items()):
        if isinstance(v, float) and not math.isfinite(v):
            m[k] = None
    return m
