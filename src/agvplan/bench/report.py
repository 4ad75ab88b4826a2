"""Summaries of a results store, and the markdown of ``agvplan report DIR`` (SPEC 9).

:func:`summarize` reads ``DIR/results.sqlite`` into plain numbers (no plotting here, the core
never imports :mod:`agvplan.viz`): per (algorithm label, map) the success rate (status
``solved``), the optimal-hit rate (length within 1e-6 of the A* optimum, :func:`agvplan.metrics.is_optimal`, SPEC 9 (a)), gap statistics,
run time, iterations and I_conv; per label a log-log fit of run time against map size (number of
cells); and mean convergence curves where histories were recorded. :func:`render_markdown`
turns a summary (and the names of the plots drawn by :mod:`agvplan.viz.report`) into
``report.md``. Moving-obstacle runs (``kind: dynamic``) are kept out of those plan statistics and
summarised on their own per (global planner, scenario family): reached rate, collision-free rate,
extra length over the global path, decision time per step (:class:`DynamicStats`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agvplan import metrics
from agvplan.bench.store import DB_NAME, Store

__all__ = ["DynamicStats", "GroupStats", "Summary", "fit_loglog", "render_markdown", "summarize"]


@dataclass
class GroupStats:
    """Statistics of the runs of one (label, map) group."""

    label: str
    map: str
    cells: int
    n: int
    solved: int
    optimal_hits: int
    gaps: list[float]
    runtimes: list[float]
    iterations: list[float]
    best_iterations: list[float]
    turns: list[float]

    @property
    def success_rate(self) -> float:
        """Fraction of runs with status ``solved``."""
        return self.solved / self.n if self.n else math.nan

    @property
    def optimal_rate(self) -> float:
        """Fraction of runs whose length equals the A* optimum (SPEC 9 (a))."""
        return self.optimal_hits / self.n if self.n else math.nan


@dataclass
class DynamicStats:
    """Statistics of the dynamic runs of one (planner label, scenario family) group."""

    label: str
    family: str
    n: int = 0
    reached: int = 0
    collision_free: int = 0
    #: runs that reached the goal without any collision
    clean: int = 0
    extra_lengths: list[float] = field(default_factory=list)
    decision_ms_mean: list[float] = field(default_factory=list)
    decision_ms_median: list[float] = field(default_factory=list)
    runtimes: list[float] = field(default_factory=list)
    #: event counts summed over the runs
    counts: dict[str, int] = field(default_factory=dict)

    def add(self, r: dict[str, Any]) -> None:
        """Count one stored row."""
        self.n += 1
        reached = bool(r["reached"])
        free = r["collisions"] is not None and int(r["collisions"]) == 0
        self.reached += reached
        self.collision_free += free
        self.clean += reached and free
        for col, dest in (
            ("extra_length", self.extra_lengths),
            ("decision_ms_mean", self.decision_ms_mean),
            ("decision_ms_median", self.decision_ms_median),
            ("runtime_s", self.runtimes),
        ):
            if r[col] is not None:
                dest.append(float(r[col]))
        for k in _DYN_COUNTS:
            self.counts[k] = self.counts.get(k, 0) + int(r[k] or 0)


#: Event/decision counters of a dynamic run shown in the report.
_DYN_COUNTS = ("waits", "local_replans", "block_bypass", "global_replans", "step_asides")


@dataclass
class Summary:
    """Everything the report shows."""

    directory: Path
    n_runs: int
    experiments: list[str]
    labels: list[str]
    maps: list[str]
    groups: dict[tuple[str, str], GroupStats]
    status_counts: dict[str, int]
    #: label -> (cells of each run, runtime_s of each run)
    scaling: dict[str, tuple[np.ndarray, np.ndarray]]
    #: label -> (slope, intercept) of log10(runtime) = intercept + slope * log10(cells)
    fits: dict[str, tuple[float, float]]
    #: (label, map) -> {"best_so_far": mean curve, "iteration_best": mean curve, "runs": n},
    #: lengths divided by each run's A* optimum (1.0 = optimal)
    curves: dict[tuple[str, str], dict[str, Any]] = field(default_factory=dict)
    manifest: dict[str, Any] = field(default_factory=dict)
    #: (label, scenario family) -> statistics of the ``kind: dynamic`` runs
    dynamic: dict[tuple[str, str], DynamicStats] = field(default_factory=dict)


def fit_loglog(x: np.ndarray, y: np.ndarray) -> tuple[float, float] | None:
    """Least-squares line through ``(log10 x, log10 y)``: ``(slope, intercept)``.

    ``None`` when fewer than two distinct positive ``x`` values are available.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = (x > 0) & (y > 0) & np.isfinite(x) & np.isfinite(y)
    if np.unique(x[ok]).size < 2:
        return None
    slope, intercept = np.polyfit(np.log10(x[ok]), np.log10(y[ok]), 1)
    return float(slope), float(intercept)


def _mean_curve(curves: list[list[float | None]]) -> list[float]:
    """Mean over runs per iteration; ``None`` entries are ignored, shorter runs padded with NaN."""
    n = max((len(c) for c in curves), default=0)
    arr = np.full((len(curves), n), np.nan)
    for i, c in enumerate(curves):
        arr[i, : len(c)] = [np.nan if v is None else v for v in c]
    with np.errstate(all="ignore"):
        cnt = np.sum(~np.isnan(arr), axis=0)
        tot = np.nansum(arr, axis=0)
        return [float(t / k) if k else math.nan for t, k in zip(tot, cnt, strict=True)]


def _relative(curve: list[float | None], optimum: float) -> list[float | None]:
    return [None if v is None else v / optimum for v in curve]


def summarize(directory: str | Path) -> Summary:
    """Read ``DIR/results.sqlite`` and compute the report's numbers."""
    with Store(directory, create=False) as store:
        rows = store.rows()
        manifests = store.manifests()
    groups: dict[tuple[str, str], GroupStats] = {}
    status: dict[str, int] = {}
    scale: dict[str, tuple[list[int], list[float]]] = {}
    hist: dict[tuple[str, str], dict[str, list[list[float | None]]]] = {}
    dynamic: dict[tuple[str, str], DynamicStats] = {}
    for r in rows:
        label = r["label"] or r["algorithm"]
        if r.get("kind") == "dynamic":
            status[r["status"]] = status.get(r["status"], 0) + 1
            dk = (label, r["family"] or r["scen"] or "-")
            dynamic.setdefault(dk, DynamicStats(*dk)).add(r)
            continue
        key = (label, r["map"])
        cells = int(r["map_width"]) * int(r["map_height"])
        g = groups.get(key)
        if g is None:
            g = groups[key] = GroupStats(label, r["map"], cells, 0, 0, 0, [], [], [], [], [])
        g.n += 1
        status[r["status"]] = status.get(r["status"], 0) + 1
        if r["status"] == "solved":
            g.solved += 1
            if r["gap"] is not None:
                g.gaps.append(float(r["gap"]))
            if (
                metrics.is_optimal(r["length"], r["optimal_length"])
            ):
                g.optimal_hits += 1
            if r["turns"] is not None:
                g.turns.append(float(r["turns"]))
        if r["runtime_s"] is not None:
            g.runtimes.append(float(r["runtime_s"]))
            xs, ys = scale.setdefault(label, ([], []))
            xs.append(cells)
            ys.append(float(r["runtime_s"]))
        if r["iterations"] is not None:
            g.iterations.append(float(r["iterations"]))
        if r["best_iteration"] is not None:
            g.best_iterations.append(float(r["best_iteration"]))
        if r["history"]:
            h = json.loads(r["history"])
            opt = r["optimal_length"]
            if h.get("best_so_far") and opt:
                d = hist.setdefault(key, {"best_so_far": [], "iteration_best": []})
                d["best_so_far"].append(_relative(h["best_so_far"], opt))
                d["iteration_best"].append(_relative(h.get("iteration_best") or [], opt))
    scaling = {k: (np.array(v[0]), np.array(v[1])) for k, v in scale.items()}
    fits = {}
    for label, (x, y) in scaling.items():
        f = fit_loglog(x, y)
        if f is not None:
            fits[label] = f
    curves = {
        k: {
            "best_so_far": _mean_curve(v["best_so_far"]),
            "iteration_best": _mean_curve(v["iteration_best"]),
            "runs": len(v["best_so_far"]),
        }
        for k, v in hist.items()
    }
    labels = list(dict.fromkeys(k[0] for k in sorted(groups)))
    maps = sorted({k[1] for k in groups}, key=lambda m: (groups_cells(groups, m), m))
    return Summary(
        directory=Path(directory),
        n_runs=len(rows),
        experiments=sorted({r["experiment"] for r in rows if r["experiment"]}),
        labels=labels,
        maps=maps,
        groups=groups,
        status_counts=status,
        scaling=scaling,
        fits=fits,
        curves=curves,
        manifest=manifests[-1] if manifests else {},
        dynamic=dict(sorted(dynamic.items())),
    )


def groups_cells(groups: dict[tuple[str, str], GroupStats], map_name: str) -> int:
    """Cells of a map as recorded in its groups."""
    return next(g.cells for (_, m), g in groups.items() if m == map_name)


def _fmt(v: float, digits: int = 4) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}g}"


def _stats(values: list[float]) -> tuple[float, float, float]:
    if not values:
        return math.nan, math.nan, math.nan
    a = np.asarray(values, dtype=float)
    return float(a.mean()), float(a.std(ddof=1)) if a.size > 1 else 0.0, float(np.median(a))


def render_markdown(summary: Summary, plots: dict[str, str]) -> str:
    """The text of ``report.md``; ``plots`` maps a plot kind to its PNG file name."""
    s = summary
    env = s.manifest
    lines = [
        f"# Benchmark report: {', '.join(s.experiments) or 'results'}",
        "",
        f"{s.n_runs} runs in `{DB_NAME}`; status counts: "
        + ", ".join(f"{k} {v}" for k, v in sorted(s.status_counts.items()))
        + ".",
    ]
    if env:
        versions = env.get("versions", {})
        lines += [
            "",
            f"Latest invocation: agvplan {versions.get('agvplan')}, git {env.get('git_commit')}, "
            f"host {env.get('host')}, CPU {env.get('cpu')} x{env.get('cpu_count')}, "
            f"{env.get('workers')} workers, scheduler {env.get('scheduler') or 'local'}.",
        ]
    lines += [
        "",
        "Load the runs into pandas with one line:",
        "",
        "```python",
        f'import sqlite3, pandas as pd; df = pd.read_sql("select * from runs", '
        f'sqlite3.connect("{s.directory / DB_NAME}"))',
        "```",
    ]
    if s.groups or not s.dynamic:
        lines += _plan_sections(s, plots)
    if s.dynamic:
        lines += _dynamic_section(s)
    return "\n".join(lines) + "\n"


def _plan_sections(s: Summary, plots: dict[str, str]) -> list[str]:
    """The single-AGV (and fleet) part of the report."""
    lines = [
        "",
        "Success = status `solved`; optimal = length within 1e-6 of the A* optimum (same move model); "
        "gap = length / optimum - 1 over solved runs (mean ± std, median); "
        "I_conv = first iteration reaching the final best.",
        "",
        "## Per algorithm and map",
        "",
        "| algorithm | map | runs | success | optimal | gap mean ± std [%] | gap median [%] "
        "| runtime mean [s] | I_conv mean | turns mean |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for label in s.labels:
        for m in s.maps:
            g = s.groups.get((label, m))
            if g is None:
                continue
            gm, gs, gmed = _stats([100.0 * v for v in g.gaps])
            rt = _stats(g.runtimes)[0]
            ic = _stats(g.best_iterations)[0]
            tu = _stats(g.turns)[0]
            lines.append(
                f"| {label} | {m} | {g.n} | {g.success_rate:.0%} | {g.optimal_rate:.0%} "
                f"| {_fmt(gm, 3)} ± {_fmt(gs, 2)} | {_fmt(gmed, 3)} | {_fmt(rt, 3)} | {_fmt(ic, 3)} "
                f"| {_fmt(tu, 3)} |"
            )
    lines += ["", "## Run time against map size", ""]
    if s.fits:
        lines += [
            "Least-squares fit of log10(runtime) = a + b log10(cells) over all runs of each "
            "algorithm (b = how cost grows with map size; the number of cells is not the only "
            "driver: path length and the iteration budget matter too).",
            "",
            "| algorithm | slope b | a | runs |",
            "|---|---:|---:|---:|",
        ]
        for label, (slope, icpt) in sorted(s.fits.items()):
            lines.append(f"| {label} | {slope:.3f} | {icpt:.3f} | {s.scaling[label][0].size} |")
    else:
        lines.append("Only one map size in the results: no slope fitted.")
    titles = {
        "gap": "Gap to the optimum by algorithm and map",
        "success": "Success and optimal-hit rates",
        "runtime": "Run time against map size (log-log)",
        "convergence": "Convergence (mean best-so-far and iteration-best length / optimum)",
    }
    for kind, title in titles.items():
        if kind in plots:
            lines += ["", f"## {title}", "", f"![{kind}]({plots[kind]})"]
    if "convergence" not in plots:
        lines += ["", "No convergence histories recorded (spec `history: false` or A* only)."]
    return lines


def _dynamic_section(s: Summary) -> list[str]:
    """One table of the moving-obstacle runs: a block of rows per global planner."""
    lines = [
        "",
        "## Moving obstacles (kind: dynamic)",
        "",
        "Per global planner and scenario family (`all` = every family): reached = the AGV arrived "
        "within T_max; collision-free = no actual collision (vertex, swap, diagonal crossing); "
        "extra length = executed length - global path length over reached runs; decision time = "
        "wall-clock time of one scroll-window decision (mean of the runs' means, median of the "
        "runs' medians); counts are means per run.",
        "",
        "| planner | scenarios | runs | reached | collision-free | reached & collision-free "
        "| extra length mean ± std | extra length median | waits | local re-plans "
        "| block-bypass | global re-plans | step-asides | decision mean [ms] "
        "| decision median [ms] | runtime mean [s] |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    labels = list(dict.fromkeys(k[0] for k in s.dynamic))
    for label in labels:
        groups = [g for (la, _), g in s.dynamic.items() if la == label]
        if len(groups) > 1:
            total = DynamicStats(label, "all")
            for g in groups:
                total.n += g.n
                total.reached += g.reached
                total.collision_free += g.collision_free
                total.clean += g.clean
                total.extra_lengths += g.extra_lengths
                total.decision_ms_mean += g.decision_ms_mean
                total.decision_ms_median += g.decision_ms_median
                total.runtimes += g.runtimes
                for k, v in g.counts.items():
                    total.counts[k] = total.counts.get(k, 0) + v
            groups.append(total)
        for g in groups:
            em, es, emed = _stats(g.extra_lengths)
            dmed = float(np.median(g.decision_ms_median)) if g.decision_ms_median else math.nan
            counts = " | ".join(_fmt(g.counts.get(k, 0) / g.n, 3) for k in _DYN_COUNTS)
            lines.append(
                f"| {label} | {g.family} | {g.n} | {g.reached / g.n:.1%} "
                f"| {g.collision_free / g.n:.1%} | {g.clean / g.n:.1%} "
                f"| {_fmt(em, 3)} ± {_fmt(es, 2)} | {_fmt(emed, 3)} | {counts} "
                f"| {_fmt(_stats(g.decision_ms_mean)[0], 3)} | {_fmt(dmed, 3)} "
                f"| {_fmt(_stats(g.runtimes)[0], 3)} |"
            )
    return lines
