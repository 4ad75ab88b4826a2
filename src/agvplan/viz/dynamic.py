"""Figures of the moving-obstacle simulator: the step-by-step GIF and the Fig. 7-style panel.

:func:`animate` draws every recorded step of a :class:`~agvplan.dynamic.simulate.SimResult`
(simulated with ``record=True``): the map, the global path, the current plan, the scroll window,
the obstacles with their predicted tracks, the AGV's trail and the decision in the title.
:func:`dynamic_figure` draws the runs of :func:`agvplan.dynamic.cases.paper_cases` (one head-on,
one side and one unreachable-target scenario, SPEC 7.5): the global path, the obstacles' tracks
and the executed trajectory with the decisions marked (paper Fig. 7).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from agvplan.errors import InputError  # noqa: E402
from agvplan.grid import GridMap  # noqa: E402
from agvplan.io.atomic import atomic_path  # noqa: E402
from agvplan.viz.plot import plot_grid, plot_markers, plot_path, save_figure  # noqa: E402

if TYPE_CHECKING:
    from agvplan.dynamic.simulate import SimResult, StepRecord

__all__ = ["animate", "animation_frame", "dynamic_figure", "plot_simulation"]

_OBS_COLORS = ("#D55E00", "#CC79A7", "#E69F00", "#56B4E9", "#009E73", "#F0E442")
#: Marker per decision kind.
_EVENT_STYLE = {
    "side_wait": ("s", "#E69F00", "side wait"),
    "wait": ("P", "#999999", "wait"),
    "local_replan": ("D", "#009E73", "PSO local re-plan"),
    "block_bypass": ("X", "#CC79A7", "block-and-bypass"),
    "global_replan": ("*", "#0072B2", "global re-plan"),
    "step_aside": ("v", "#000000", "step aside"),
    "field_wait": ("o", "#56B4E9", "protective-field wait"),
    "field_step": ("^", "#D55E00", "protective-field step away"),
}


def _obstacle_tracks(ax: Axes, obstacles: dict, upto: int | None = None) -> None:
    for i, (oid, cells) in enumerate(obstacles.items()):
        col = _OBS_COLORS[i % len(_OBS_COLORS)]
        pts = [c for c in (cells if upto is None else cells[: upto + 1]) if c is not None]
        if not pts:
            continue
        xs, ys = [p[0] for p in pts], [p[1] for p in pts]
        ax.plot(xs, ys, "-", color=col, linewidth=1.2, alpha=0.8, label=f"obstacle {oid}")
        ax.plot(xs[0], ys[0], "o", color=col, markersize=5, markerfacecolor="none")
        if len(pts) > 1 and pts[-1] != pts[-2]:
            ax.annotate("", xy=pts[-1], xytext=pts[-2],
                        arrowprops={"arrowstyle": "->", "color": col, "lw": 1.2})


def plot_simulation(ax: Axes, res: SimResult, grid: GridMap, title: str | None = None) -> None:
    """Draw a whole run: global path, obstacle tracks, executed trajectory, decisions."""
    plot_grid(ax, grid)
    plot_path(ax, res.global_path, "global path P", color="#777777", linestyle="--",
              linewidth=1.5)
    _obstacle_tracks(ax, res.obstacles)
    plot_path(ax, res.agv, "executed trajectory", color="#0072B2", linewidth=2.2)
    seen = set()
    for e in res.events:
        t = e["t"]
        if t >= len(res.agv):
            continue
        marker, col, label = _EVENT_STYLE[e["kind"]]
        x, y = res.agv[t]
        ax.plot([x], [y], marker, color=col, markersize=9, markeredgecolor="black",
                label=None if e["kind"] in seen else label, zorder=6)
        seen.add(e["kind"])
    for c in res.metrics.get("collision_log", []):
        x, y = res.agv[min(c["t"], len(res.agv) - 1)]
        ax.plot([x], [y], "x", color="red", markersize=14, mew=3, zorder=7)
    plot_markers(ax, res.agv[0], tuple(res.scenario["goal"]))
    ax.set_title(title or res.scenario.get("name", ""), fontsize="small")



def _animation_legend(ax: Axes) -> None:
    """Explain the animation's symbols (proxy artists, drawn outside the map on the right)."""
    from matplotlib.lines import Line2D

    col = _OBS_COLORS[0]
    handles = [
        Line2D([], [], color="#999999", ls="--", lw=1.2, label="global path P"),
        Line2D([], [], color="#56B4E9", lw=1.0, label="current plan"),
        Line2D([], [], color="#009E73", lw=1.8, label="scroll window"),
        Line2D([], [], marker="o", ls="-", color="#0072B2", markersize=9,
               markeredgecolor="black", lw=2.2, label="AGV and its trail"),
        Line2D([], [], marker="s", ls="", color=col, markersize=9,
               label="moving obstacle\n(one colour each)"),
        Line2D([], [], marker=".", ls=":", color=col, lw=1.5, label="its predicted track"),
        Line2D([], [], marker="*", ls="", color="#d73027", markersize=12,
               markeredgecolor="black", label="goal"),
    ]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7,
              framealpha=0.9)


def animation_frame(res: SimResult, grid: GridMap, rec: StepRecord) -> Figure:
    """One frame of :func:`animate`: the map, the global path, the current plan, the scroll
    window, the obstacles with their predicted tracks, the AGV's trail, the decision in the
    title and a legend of the symbols."""
    fig = Figure(figsize=(8.8, 6.0), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    plot_grid(ax, grid, gridlines=True)
    plot_path(ax, res.global_path, None, color="#999999", linestyle="--", linewidth=1.2)
    plot_path(ax, rec.route, None, color="#56B4E9", linewidth=1.0)
    x0, x1, y0, y1 = rec.bounds
    ax.add_patch(Rectangle((x0 - 0.5, y0 - 0.5), x1 - x0 + 1, y1 - y0 + 1, fill=False,
                           edgecolor="#009E73", linewidth=1.8, linestyle="-"))
    for i, (oid, cells) in enumerate(res.obstacles.items()):
        col = _OBS_COLORS[i % len(_OBS_COLORS)]
        c = cells[rec.t] if rec.t < len(cells) else None
        if c is not None:
            ax.add_patch(Rectangle((c[0] - 0.45, c[1] - 0.45), 0.9, 0.9, color=col))
        pred = rec.predicted.get(oid)
        if pred and len(pred) > 1:
            ax.plot([q[0] for q in pred], [q[1] for q in pred], ":", color=col,
                    marker=".", linewidth=1.5)
    trail = res.agv[: rec.t + 1]
    plot_path(ax, trail, None, color="#0072B2", linewidth=2.2)
    ax.plot([rec.agv[0]], [rec.agv[1]], "o", color="#0072B2", markersize=10,
            markeredgecolor="black", zorder=6)
    plot_markers(ax, None, tuple(res.scenario["goal"]))
    ax.set_title(f"{res.scenario.get('name', '')}: one AGV among moving obstacles, "
                 f"scroll window + PSO\nt = {rec.t}: {rec.label}", fontsize="small")
    _animation_legend(ax)
    return fig


def animate(res: SimResult, grid: GridMap, out_gif: str | Path, *, fps: float = 4.0,
            dpi: int = 80) -> Path:
    """Write the run as an animated GIF (one frame per step; needs ``record=True``).

    Each frame: the map, the global path (dashed), the current plan (thin), the scroll window,
    the obstacles with their predicted tracks, the AGV's trail and the decision in the title.
    """
    from PIL import Image

    p = Path(out_gif)
    if p.suffix.lower() != ".gif":
        raise InputError(f"animation file {str(p)!r} must end in .gif")
    if not p.parent.is_dir():
        raise InputError(f"animation file {str(p)!r}: folder {str(p.parent)!r} does not exist")
    if not res.records:
        raise InputError("the run was not recorded (simulate with record=True)")
    frames = []
    for rec in res.records:
        fig = animation_frame(res, grid, rec)
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        buf = np.asarray(canvas.buffer_rgba())
        frames.append(Image.fromarray(buf[:, :, :3].copy()).convert("P", palette=Image.Palette.ADAPTIVE))
    with atomic_path(p) as tmp:
        frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:],
                       duration=int(1000 / fps), loop=0)
    return p


def dynamic_figure(out_png: str | Path, cases: Sequence[tuple[str, SimResult]],
                   grid: GridMap) -> Path:
    """Fig. 7-style figure: one panel per ``(kind, run)`` case, all on ``grid``.

    Each panel draws the global path, the obstacles' tracks and the executed trajectory with the
    decisions marked; the cases come from :func:`agvplan.dynamic.cases.paper_cases` (one
    head-on, one side and one unreachable-target run on the classic map).
    """
    if not cases:
        raise InputError("dynamic_figure: no cases to draw")
    fig = Figure(figsize=(6.0 * len(cases), 6.2))
    FigureCanvasAgg(fig)
    for i, (kind, res) in enumerate(cases):
        ax = fig.add_subplot(1, len(cases), i + 1)
        m = res.metrics
        extra = m.get("extra_length")
        title = (f"{kind}: {'reached' if res.reached else 'not reached'} in {res.steps} steps, "
                 f"{res.collisions} collisions\nextra length "
                 f"{'-' if extra is None else format(extra, '.2f')}, waits {m.get('waits', 0)}, "
                 f"PSO {m.get('local_replans', 0)}, bypass {m.get('block_bypass', 0)}, "
                 f"global {m.get('global_replans', 0)}")
        plot_simulation(ax, res, grid, title)
        ax.legend(loc="upper right", fontsize="x-small", framealpha=0.85)
    fig.suptitle("Scroll window + PSO local planning among moving obstacles (cf. paper Fig. 7)")
    return save_figure(fig, out_png)
