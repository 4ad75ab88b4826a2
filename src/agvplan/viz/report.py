"""Plots of a benchmark report and :func:`write_report` (``agvplan report DIR``).

Numbers come from :func:`agvplan.bench.report.summarize`; this module only draws them
(matplotlib ``Figure`` objects, Agg backend, saved atomically) and writes ``report.md``.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from agvplan.bench.report import Summary, render_markdown, summarize  # noqa: E402
from agvplan.io.atomic import atomic_write_text  # noqa: E402
from agvplan.viz.plot import save_figure  # noqa: E402

__all__ = [
    "plot_convergence",
    "plot_gap_boxes",
    "plot_runtime_scaling",
    "plot_success",
    "write_report",
]


def _colors(labels: list[str]) -> dict[str, tuple[float, ...]]:
    cmap = matplotlib.colormaps["tab10" if len(labels) <= 10 else "tab20"]
    return {lab: cmap(i % cmap.N) for i, lab in enumerate(labels)}


def _panel_grid(n: int, width: float = 4.2, height: float = 3.2) -> tuple[Figure, list]:
    cols = min(3, max(1, n))
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(width * cols, height * rows), layout="constrained")
    axes = [fig.add_subplot(rows, cols, i + 1) for i in range(n)]
    return fig, axes


def plot_gap_boxes(summary: Summary, path: Path) -> Path | None:
    """Box plots of the gap to the optimum (solved runs), one panel per map, a box per algorithm."""
    maps = [m for m in summary.maps if any(g.gaps for (_, mm), g in summary.groups.items()
                                           if mm == m)]
    if not maps:
        return None
    colors = _colors(summary.labels)
    fig, axes = _panel_grid(len(maps), width=max(4.2, 0.7 * len(summary.labels) + 1.5))
    for ax, m in zip(axes, maps, strict=True):
        labels = [lab for lab in summary.labels if (lab, m) in summary.groups]
        data = [np.asarray(summary.groups[(lab, m)].gaps or [np.nan]) * 100 for lab in labels]
        box = ax.boxplot(data, patch_artist=True, showfliers=True)
        for patch, lab in zip(box["boxes"], labels, strict=True):
            patch.set_facecolor(colors[lab])
            patch.set_alpha(0.7)
        ax.set_xticks(range(1, len(labels) + 1), labels, rotation=35, ha="right", fontsize=8)
        ax.set_title(f"map {m}", fontsize=10)
        ax.set_xlabel("algorithm")
        ax.set_ylabel("gap to optimum [%]")
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle("Gap to the A* optimum per algorithm (solved runs; box: quartiles, "
                 "whiskers: 1.5 IQR, circles: outliers)", fontsize=10)
    return save_figure(fig, path)


def plot_success(summary: Summary, path: Path) -> Path | None:
    """Success (solved) and optimal-hit rates per algorithm over all maps."""
    if not summary.labels:
        return None
    labels = summary.labels
    solved, optimal = [], []
    for lab in labels:
        gs = [g for (la, _), g in summary.groups.items() if la == lab]
        n = sum(g.n for g in gs)
        solved.append(sum(g.solved for g in gs) / n if n else np.nan)
        optimal.append(sum(g.optimal_hits for g in gs) / n if n else np.nan)
    fig = Figure(figsize=(max(5.0, 0.8 * len(labels) + 2), 3.6), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    x = np.arange(len(labels))
    ax.bar(x - 0.2, np.asarray(solved) * 100, 0.4, label="solved")
    ax.bar(x + 0.2, np.asarray(optimal) * 100, 0.4, label="optimal (gap 0)")
    ax.set_xticks(x, labels, rotation=35, ha="right", fontsize=8)
    ax.set_xlabel("algorithm")
    ax.set_ylabel("runs [%]")
    ax.set_title("Share of runs solved and solved optimally, per algorithm (all maps)",
                 fontsize=10)
    ax.set_ylim(0, 105)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.grid(axis="y", alpha=0.3)
    return save_figure(fig, path)


def plot_runtime_scaling(summary: Summary, path: Path) -> Path | None:
    """Run time against map size (cells), log-log, with the fitted line and slope per algorithm."""
    if not summary.scaling:
        return None
    colors = _colors(summary.labels)
    fig = Figure(figsize=(6.5, 4.5), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    for lab in summary.labels:
        if lab not in summary.scaling:
            continue
        x, y = summary.scaling[lab]
        ok = (x > 0) & (y > 0)
        jitter = np.exp(np.random.default_rng(0).normal(0, 0.03, ok.sum()))
        ax.scatter(x[ok] * jitter, y[ok], s=8, alpha=0.4, color=colors[lab])
        text = lab
        if lab in summary.fits:
            slope, icpt = summary.fits[lab]
            xs = np.array([x[ok].min(), x[ok].max()], dtype=float)
            ax.plot(xs, 10 ** (icpt + slope * np.log10(xs)), color=colors[lab])
            text += f" (slope {slope:.2f})"
        ax.plot([], [], color=colors[lab], marker="o", label=text)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("map size [cells]")
    ax.set_ylabel("run time [s]")
    ax.set_title("Run time against map size (log-log; dots: runs, line: fit, slope: "
                 "exponent)", fontsize=10)
    ax.grid(which="both", alpha=0.3)
    ax.legend(fontsize=7)
    return save_figure(fig, path)


def plot_convergence(summary: Summary, path: Path) -> Path | None:
    """Mean best-so-far (solid) and iteration-best (dashed) length / optimum, per map."""
    if not summary.curves:
        return None
    maps = [m for m in summary.maps if any(mm == m for (_, mm) in summary.curves)]
    colors = _colors(summary.labels)
    fig, axes = _panel_grid(len(maps))
    for ax, m in zip(axes, maps, strict=True):
        for lab in summary.labels:
            c = summary.curves.get((lab, m))
            if c is None:
                continue
            it = np.arange(1, len(c["best_so_far"]) + 1)
            ax.plot(it, c["best_so_far"], color=colors[lab], label=f"{lab} (n={c['runs']})")
            ax.plot(it[: len(c["iteration_best"])], c["iteration_best"], color=colors[lab],
                    ls="--", alpha=0.5)
        ax.set_title(f"map {m}", fontsize=10)
        ax.set_xlabel("iteration")
        ax.set_ylabel("length / optimum")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Convergence: mean best-so-far (solid) and iteration-best (dashed) "
                 "path length / optimum", fontsize=10)
    return save_figure(fig, path)


def write_report(directory: str | Path) -> Path:
    """Write ``DIR/report.md`` and its PNGs from ``DIR/results.sqlite``; returns the .md path."""
    directory = Path(directory)
    summary = summarize(directory)
    plots: dict[str, str] = {}
    for kind, fn in (
        ("gap", plot_gap_boxes),
        ("success", plot_success),
        ("runtime", plot_runtime_scaling),
        ("convergence", plot_convergence),
    ):
        out = fn(summary, directory / f"report_{kind}.png")
        if out is not None:
            plots[kind] = out.name
    text = render_markdown(summary, plots)
    md = directory / "report.md"
    atomic_write_text(md, text)
    return md
