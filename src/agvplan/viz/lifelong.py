"""Lifelong terminal figures: moves per quay crane and hour against the fleet size, and a GIF
excerpt of one run (Agg backend; files written atomically)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from agvplan.io.atomic import atomic_path  # noqa: E402
from agvplan.viz.fleet import animate_fleet  # noqa: E402

__all__ = ["animate_terminal", "plot_throughput"]


def plot_throughput(rows: Sequence[Any], out: str | Path, cranes: int, ceiling: float | None = None) -> Path:
    """Mean (and per-seed) moves/QC/h against the number of AGVs; ``ceiling``: the cranes' own
    limit drawn as a dashed line."""
    sizes = sorted({r.agvs for r in rows})
    means = [float(np.mean([r.moves_per_qc_hour for r in rows if r.agvs == n])) for n in sizes]
    fig = Figure(figsize=(6.0, 4.0))
    ax = fig.add_subplot()
    xs = [r.agvs for r in rows]
    ax.scatter(xs, [r.moves_per_qc_hour for r in rows], s=10, alpha=0.4, label="one seed")
    ax.plot(sizes, means, marker="o", label="mean over seeds")
    if ceiling is not None:
        ax.axhline(ceiling, linestyle="--", color="grey", label=f"crane cycle ceiling ({ceiling:.1f})")
    ax.axhline(35.0, linestyle=":", color="red", label="35 moves/QC/h (peak figure)")
    ax.set_title(f"Lifelong terminal: throughput vs fleet size ({cranes} quay cranes)")
    ax.set_xlabel("number of AGVs")
    ax.set_ylabel("moves per quay crane and hour")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    target = Path(out)
    with atomic_path(target) as tmp:
        fig.savefig(tmp, dpi=120, bbox_inches="tight")
    return target


def animate_terminal(grid: Any, tracks: Sequence[Sequence[int]], out: str | Path, n_agvs: int,
                     start: int = 0, frames: int = 120) -> Path:
    """A GIF of steps ``start .. start + frames`` of a run's tracks (flat cells): AGVs as
    numbered discs, manned vehicles (the tracks after the first ``n_agvs``) as black squares."""
    w = grid.width
    cut = [[(c % w, c // w) for c in tr[start : start + frames + 1]] for tr in tracks]
    return animate_fleet(grid, cut[:n_agvs], out, ids=[str(i) for i in range(n_agvs)],
                         obstacles=cut[n_agvs:], max_frames=frames,
                         title=f"lifelong terminal, {n_agvs} AGVs, s {start}-{start + frames}")
