"""Figures of ``agvplan paper``: the paper's Figs. 5-7, the ablation and the scale plot.

Every function takes the plain data of :mod:`agvplan.experiments.paper` (rows, summaries,
histories), draws one PNG with titles, axis labels and legends, and saves it atomically.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from agvplan.grid import GridMap  # noqa: E402
from agvplan.viz.plot import (  # noqa: E402
    _COLORS,
    _STYLES,
    plot_grid,
    plot_markers,
    plot_path,
    plot_paths,
    save_figure,
)

__all__ = [
    "ablation_figure",
    "comparison_figure",
    "convergence_figure",
    "paper_figures",
    "paths_figure",
    "scale_figure",
]

History = Mapping[str, Sequence[float | None]]


def _curves(histories: Sequence[History], key: str) -> np.ndarray:
    """Runs x iterations array of one history curve (NaN where no ant arrived)."""
    n = max(len(h[key]) for h in histories)
    arr = np.full((len(histories), n), np.nan)
    for i, h in enumerate(histories):
        vals = [math.nan if v is None else float(v) for v in h[key]]
        arr[i, : len(vals)] = vals
    return arr


def convergence_figure(
    histories: Mapping[str, Sequence[History]], optimum: float, map_name: str, out: Path | str,
) -> Path:
    """Fig. 5: best-so-far and iteration-best length against iteration, median and IQR band."""
    fig = Figure(figsize=(13, 5), layout="constrained")
    axes = [fig.add_subplot(1, 2, i + 1) for i in range(2)]
    keys = (("best_so_far", "best-so-far length"), ("iteration_best", "iteration-best length"))
    for ax, (key, label) in zip(axes, keys, strict=True):
        for i, (alg, hs) in enumerate(histories.items()):
            if not hs:
                continue
            arr = _curves(hs, key)
            it = np.arange(1, arr.shape[1] + 1)
            with np.errstate(all="ignore"):
                import warnings

                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    q1, med, q3 = np.nanpercentile(arr, [25, 50, 75], axis=0)
            color = _COLORS[i % len(_COLORS)]
            ax.plot(it, med, color=color, linestyle=_STYLES[i % len(_STYLES)],
                    label=f"{alg} (median of {len(hs)} runs)")
            ax.fill_between(it, q1, q3, color=color, alpha=0.15, linewidth=0)
        ax.axhline(optimum, color="black", linewidth=0.8, linestyle=":",
                   label=f"A* optimum {optimum:.4f}")
        ax.axvspan(20, 40, color="#999999", alpha=0.08, label="paper: converges in 20-40")
        ax.set_xlabel("iteration")
        ax.set_ylabel(label)
        ax.set_title(f"{label} on {map_name} (band: inter-quartile range)")
        ax.grid(alpha=0.3)
    axes[1].legend(loc="upper right", fontsize="small")
    fig.suptitle("Fig. 5 reproduced: effect of the iteration number on the path length")
    return save_figure(fig, out)


def _label(alg: str, row: Mapping[str, Any]) -> str:
    return f"{alg}: length {row['length']:.4f}, {row['turns']} turns (seed {row['seed']})"


def comparison_figure(
    grid: GridMap, best: Mapping[str, Mapping[str, Any]], start: Sequence[int],
    goal: Sequence[int], out: Path | str,
) -> Path:
    """Fig. 6: the best path of each algorithm on one map; length and turns in the legend."""
    paths = {_label(a, r): [tuple(c) for c in r["path"]] for a, r in best.items()}
    return plot_paths(grid, paths, out,
                      title=f"Fig. 6 reproduced: best path of each algorithm on {grid.name}",
                      start=start, goal=goal)


def paths_figure(
    problems: Mapping[str, tuple[GridMap, Sequence[int], Sequence[int]]],
    best: Mapping[str, Mapping[str, Any] | None], algorithm: str, out: Path | str,
    other: Mapping[str, Mapping[str, Any] | None] | None = None, other_algorithm: str = "",
) -> Path:
    """Fig. 7: the global path of ``algorithm`` (best run) on each map, small multiples.

    ``other`` optionally overlays a second algorithm's best path (dashed) for comparison.
    """
    n = len(problems)
    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(4.8 * cols, 6.0 * rows), layout="constrained")
    for i, (name, (grid, start, goal)) in enumerate(problems.items()):
        ax = fig.add_subplot(rows, cols, i + 1)
        plot_grid(ax, grid)
        row = best.get(name)
        if row is not None:
            plot_path(ax, [tuple(c) for c in row["path"]], _label(algorithm, row),
                      color=_COLORS[0])
            title = f"{name}: {row['length']:.4f}, {row['turns']} turns"
        else:
            title = f"{name}: no path found"
        orow = (other or {}).get(name)
        if orow is not None:
            plot_path(ax, [tuple(c) for c in orow["path"]], _label(other_algorithm, orow),
                      color=_COLORS[1], linestyle="--", linewidth=1.3)
        plot_markers(ax, start, goal)
        ax.set_title(title, fontsize="medium")
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), fontsize="x-small")
    fig.suptitle(f"Fig. 7 reproduced: {algorithm} global path on each map (best run)")
    return save_figure(fig, out)


def ablation_figure(summary: Sequence[Mapping[str, Any]], out: Path | str) -> Path:
    """Ablation bar charts: optimal-hit rate, mean gap and convergence iteration per variant."""
    variants = list(dict.fromkeys(s["variant"] for s in summary))
    maps = list(dict.fromkeys(s["map"] for s in summary))
    idx = {(s["map"], s["variant"]): s for s in summary}
    metrics = (("optimal_hit_rate", "optimal-hit rate (%)", 100.0),
               ("mean_gap", "mean gap to the optimum (%)", 100.0),
               ("mean_convergence_iteration", "mean convergence iteration", 1.0))
    fig = Figure(figsize=(16, 0.42 * len(variants) * max(1, len(maps)) + 2), layout="constrained")
    y = np.arange(len(variants))
    h = 0.8 / max(1, len(maps))
    for k, (key, label, factor) in enumerate(metrics):
        ax = fig.add_subplot(1, 3, k + 1)
        for j, m in enumerate(maps):
            raw = [idx.get((m, v), {}).get(key) for v in variants]
            vals = [math.nan if v is None else factor * v for v in raw]
            ax.barh(y + j * h, vals, height=h, color=_COLORS[j % len(_COLORS)], label=m)
        ax.set_yticks(y + h * (len(maps) - 1) / 2)
        ax.set_yticklabels(variants if k == 0 else [""] * len(variants), fontsize="small")
        ax.invert_yaxis()
        ax.set_xlabel(label)
        ax.set_title(label)
        ax.grid(axis="x", alpha=0.3)
    ax.legend(title="map", loc="lower right", fontsize="small")
    runs = summary[0]["runs"] if summary else 0
    fig.suptitle(f"Ablation: one component switched at a time ({runs} runs per variant)")
    return save_figure(fig, out)


def scale_figure(rows: Sequence[Mapping[str, Any]], out: Path | str) -> Path:
    """Gap, success rate and run time against map size (free cells), gap against distance."""
    fig = Figure(figsize=(13, 9.5), layout="constrained")
    axes = [fig.add_subplot(2, 2, i + 1) for i in range(4)]
    algs = list(dict.fromkeys(r["algorithm"] for r in rows))
    top = 1.05 * max([100 * r["gap"] for r in rows if r["status"] == "solved"
                      and r["gap"] is not None] or [1.0])
    for i, a in enumerate(algs):
        color = _COLORS[i % len(_COLORS)]
        mine = [r for r in rows if r["algorithm"] == a]
        sizes = sorted({r["free_cells"] for r in mine})
        names = {r["free_cells"]: r["map"] for r in mine}
        solved = [r for r in mine if r["status"] == "solved" and r["gap"] is not None]
        axes[0].scatter([r["free_cells"] for r in solved], [100 * r["gap"] for r in solved],
                        s=12, color=color, alpha=0.5)
        axes[0].plot(sizes, [100 * np.mean([r["gap"] for r in solved if r["free_cells"] == s]
                                           or [np.nan]) for s in sizes],
                     color=color, marker="o", label=f"{a} (mean)")
        axes[1].plot(sizes, [100 * np.mean([r["status"] == "solved" for r in mine
                                            if r["free_cells"] == s]) for s in sizes],
                     color=color, marker="o", label=a)
        axes[2].scatter([r["free_cells"] for r in mine], [r["runtime_s"] for r in mine], s=12,
                        color=color, alpha=0.5)
        axes[2].plot(sizes, [np.mean([r["runtime_s"] for r in mine if r["free_cells"] == s])
                             for s in sizes], color=color, marker="o", label=f"{a} (mean)")
        failed = [r for r in mine if r["status"] != "solved"]
        axes[3].scatter([r["optimal_length"] for r in solved], [100 * r["gap"] for r in solved],
                        s=14, color=color, alpha=0.6, label=f"{a} solved")
        if failed:
            axes[3].scatter([r["optimal_length"] for r in failed], [top] * len(failed),
                            s=40, color=color, marker="x", label=f"{a} not solved (drawn at top)")
        if i == 0:
            for s in sizes:
                axes[1].annotate(names[s], (s, 2), fontsize="x-small", rotation=90)
    titles = (("gap to the scen optimum (%)", "gap per row"),
              ("rows solved (%)", "success rate"), ("run time (s)", "run time per row"),
              ("gap to the scen optimum (%)", "gap against the start-goal distance"))
    for k, (ax, (ylabel, title)) in enumerate(zip(axes, titles, strict=True)):
        if k < 3:
            ax.set_xscale("log")
            ax.set_xlabel("free cells of the map (log)")
        else:
            ax.set_xlabel("scen optimal length")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small")
    axes[1].set_ylim(0, 105)
    fig.suptitle("Colonies on larger MovingAI maps (the paper's protocol: 100 ants, 150 iterations; "
                 "per-run time limit)")
    return save_figure(fig, out)


def paper_figures(res: Any, out: Path | str) -> list[str]:
    """Write every figure of ``agvplan paper`` for a :class:`PaperResults`; one note per figure."""
    from agvplan.experiments import paper as xp

    out = Path(out)
    notes = []
    maps = list(res.config.maps)
    if xp.CONVERGENCE_MAP in maps and res.histories:
        convergence_figure(res.histories, res.optimum[xp.CONVERGENCE_MAP], xp.CONVERGENCE_MAP,
                           out / "convergence.png")
        notes.append(f"`convergence.png` (Fig. 5): best-so-far and iteration-best length on "
                     f"{xp.CONVERGENCE_MAP}, median and inter-quartile band over the runs.")
    else:
        notes.append(f"`convergence.png` not drawn: map {xp.CONVERGENCE_MAP} was not run.")
    if xp.COMPARISON_MAP in maps:
        grid, start, goal = xp.paper_problem(xp.COMPARISON_MAP)
        best_found = {a: r for a in res.config.algorithms
                      if (r := xp.best_row(res.rows, map=xp.COMPARISON_MAP, algorithm=a)) is not None}
        comparison_figure(grid, best_found, start, goal, out / "comparison.png")
        notes.append(f"`comparison.png` (Fig. 6): the best path of each algorithm on "
                     f"{xp.COMPARISON_MAP}.")
    else:
        notes.append(f"`comparison.png` not drawn: map {xp.COMPARISON_MAP} was not run.")
    problems = {m: xp.paper_problem(m) for m in maps}
    best = {m: xp.best_row(res.rows, map=m, algorithm=xp.PROPOSED) for m in maps}
    other = {m: xp.best_row(res.rows, map=m, algorithm=xp.IMPROVED) for m in maps}
    paths_figure(problems, best, xp.PROPOSED, out / "paths.png", other, xp.IMPROVED)
    notes.append(f"`paths.png` (Fig. 7): the {xp.PROPOSED} global path (best run) on each map, "
                 f"with the best {xp.IMPROVED} path dashed for comparison.")
    if res.ablation_summary:
        ablation_figure(res.ablation_summary, out / "ablation.png")
        notes.append("`ablation.png`: optimal-hit rate, mean gap and convergence iteration of "
                     "each ablation variant.")
    if res.scale is not None and res.scale.rows:
        scale_figure(res.scale.rows, out / "scale.png")
        notes.append("`scale.png`: gap, success rate and run time against map size.")
    if res.dynamic_cases:
        from agvplan.viz.dynamic import dynamic_figure

        dynamic_figure(out / "dynamic.png", res.dynamic_cases, res.dynamic_grid)
        from agvplan.dynamic.cases import shows_decision

        kinds = ", ".join(kind for kind, _ in res.dynamic_cases)
        missing = [kind for kind, run in res.dynamic_cases if not shows_decision(kind, run)]
        notes.append(f"`dynamic.png` (Fig. 7): the scroll-window local planner, one case each: "
                     f"{kinds} (agvplan.dynamic.cases.paper_cases)"
                     + (f"; no generated run showed the decision of the {', '.join(missing)} "
                        "case and reached the goal, so its panel shows the first run tried."
                        if missing else "."))
    else:
        notes.append(f"`dynamic.png` not drawn: {res.dynamic_note or 'no cases were run'}")
    return notes
