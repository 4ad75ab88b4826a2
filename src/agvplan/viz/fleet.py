"""Fleet figures: an animated GIF of a schedule and the container-terminal layout (Agg backend).

The GIF shows every AGV as a coloured disc with its id, a fading trail of its last cells, a
ring while it waits, and (optionally) moving obstacles as black squares. Frames are rendered
with matplotlib's Agg canvas and assembled with Pillow; the file is written atomically.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402

from agvplan.errors import InputError  # noqa: E402
from agvplan.grid import GridMap  # noqa: E402
from agvplan.io.atomic import atomic_path  # noqa: E402
from agvplan.viz.plot import new_map_figure, plot_grid, save_figure  # noqa: E402

__all__ = ["animate_fleet", "fleet_gif_figure", "plot_terminal"]

Cell = tuple[int, int]


def _at(path: Sequence[Cell], t: int) -> Cell:
    return path[min(t, len(path) - 1)]


#: Line style per group of ten AGVs (tab10 colours repeat after ten).
_LINESTYLES = ("-", "--", "-.", ":")


def _colors(n: int) -> list[Any]:
    cmap = matplotlib.colormaps["tab20" if n > 10 else "tab10"]
    return [cmap(i % cmap.N) for i in range(n)]


def _gif_title(title: str, grid: GridMap, n_agvs: int, horizon: int, n_obstacles: int,
               step: int) -> str:
    """The caller's title over a line that says what the animation shows."""
    what = f"{n_agvs} AGVs on {grid.name} ({grid.width}x{grid.height}), {horizon - 1} time steps"
    if n_obstacles:
        what += f", {n_obstacles} moving obstacles"
    if step > 1:
        what += f" (every {step}th step shown)"
    return f"{title}\n{what}" if title else what


#: Up to this many AGVs, the GIF's legend also lists every AGV with its colour.
GIF_LEGEND_AGVS = 12


def _symbol_legend(ax: Axes, trail: int, obstacles: bool,
                   agvs: Sequence[tuple[str, Any]] = ()) -> None:
    """Explain the GIF's symbols (proxy artists: the frames' own artists come and go), and with
    at most :data:`GIF_LEGEND_AGVS` AGVs list each one (``agvs``: id and colour pairs)."""
    from matplotlib.lines import Line2D

    grey = "#7f7f7f"
    handles = [
        Line2D([], [], marker="o", ls="", markersize=10, markerfacecolor=grey,
               markeredgecolor="black", label="AGV (number: its id)"),
        Line2D([], [], marker="o", ls="", markersize=10, markerfacecolor=grey,
               markeredgecolor="red", markeredgewidth=2.0, label="AGV waiting (red ring)"),
        Line2D([], [], color=grey, alpha=0.45, linewidth=2, label=f"its last {trail} steps"),
    ]
    if obstacles:
        handles.append(Line2D([], [], marker="s", ls="", markersize=9, color="black",
                              label="manned vehicle /\nmoving obstacle"))
    if len(agvs) <= GIF_LEGEND_AGVS:
        handles += [Line2D([], [], marker="o", ls="", markersize=8, markerfacecolor=color,
                           markeredgecolor="black", label=f"AGV {agv_id}")
                    for agv_id, color in agvs]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7,
              framealpha=0.9)


def fleet_gif_figure(
    grid: GridMap, title: str, *, trail: int = 6, obstacles: bool = False,
    max_inches: float = 6.0, agvs: Sequence[tuple[str, Any]] = (),
) -> tuple[Figure, Axes]:
    """The static part of every frame of :func:`animate_fleet`: the map, the title and the
    legend of the symbols (AGV disc with its id, waiting ring, trail, moving obstacle) and, for
    up to :data:`GIF_LEGEND_AGVS` AGVs, of each AGV (``agvs``: id and colour pairs)."""
    fig, ax = new_map_figure(grid, max_inches=max_inches)
    w, h = fig.get_size_inches()
    fig.set_size_inches(float(w) + 2.2, float(h) + 0.3)  # room for the legend
    fig.set_dpi(80)
    fig.set_layout_engine("constrained")
    plot_grid(ax, grid)
    ax.set_title(title, fontsize=9)
    _symbol_legend(ax, trail, obstacles, agvs)
    return fig, ax


def animate_fleet(
    grid: GridMap,
    paths: Sequence[Sequence[Cell]],
    out: str | Path,
    *,
    ids: Sequence[Any] | None = None,
    obstacles: Sequence[Sequence[Cell | None]] = (),
    trail: int = 6,
    max_frames: int = 150,
    frame_ms: int = 180,
    title: str = "",
    max_inches: float = 6.0,
) -> Path:
    """Write an animated GIF of timed ``paths`` (``path[t]`` = cell at step t).

    Parameters
    ----------
    obstacles : list of timed paths
        Moving obstacles (e.g. manned vehicles), drawn as black squares.
    max_frames : int
        Longer schedules are sampled every k-th step to stay under this many frames.
    """
    out = Path(out)
    if out.suffix.lower() != ".gif":
        raise InputError(f"GIF output must end in .gif: {out}")
    if out.parent and not out.parent.exists():
        raise InputError(f"folder of {out} does not exist")
    from PIL import Image

    live = [(i, p) for i, p in enumerate(paths) if p]
    horizon = max([len(p) for _, p in live] + [len(o) for o in obstacles] + [1])
    step = max(1, int(np.ceil(horizon / max_frames)))
    times = list(range(0, horizon, step))
    if times[-1] != horizon - 1:
        times.append(horizon - 1)
    ids = list(ids) if ids is not None else list(range(len(paths)))
    colors = _colors(len(paths))
    fig, ax = fleet_gif_figure(
        grid, _gif_title(title, grid, len(live), horizon, len(obstacles), step),
        trail=trail, obstacles=bool(obstacles), max_inches=max_inches,
        agvs=[(str(ids[i]), colors[i]) for i, _ in live],
    )
    canvas = FigureCanvasAgg(fig)
    clock = ax.text(0.01, 0.99, "", transform=ax.transAxes, ha="left", va="top", fontsize=8,
                    zorder=8, bbox={"facecolor": "white", "alpha": 0.8, "pad": 1.5})
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)  # static map drawn once, frames blitted on it
    bbox = ax.get_window_extent()
    cell_pts = bbox.width / grid.width * 72.0 / fig.dpi
    fs = max(3.0, min(10.0, 0.42 * cell_pts))
    frames = []
    for t in times:
        canvas.restore_region(background)
        artists: list[Any] = []
        for i, p in live:
            x, y = _at(p, t)
            tx = [_at(p, s)[0] for s in range(max(0, t - trail), t + 1)]
            ty = [_at(p, s)[1] for s in range(max(0, t - trail), t + 1)]
            artists += ax.plot(tx, ty, "-", color=colors[i], alpha=0.45, linewidth=2)
            waiting = t > 0 and _at(p, t - 1) == (x, y) and t < len(p) - 1
            artists.append(Circle((x, y), 0.42, facecolor=colors[i], zorder=5,
                                  edgecolor="red" if waiting else "black",
                                  linewidth=2.0 if waiting else 0.6))
            artists.append(ax.text(x, y, str(ids[i]), ha="center", va="center", fontsize=fs,
                                   zorder=6, color="white", fontweight="bold"))
        for o in obstacles:
            c = o[t] if t < len(o) else None
            if c is not None:
                artists.append(Rectangle((c[0] - 0.45, c[1] - 0.45), 0.9, 0.9, color="black",
                                         zorder=7))
        clock.set_text(f"t = {t}")
        artists.append(clock)
        for a in artists:
            if a is not clock and a.axes is None:
                ax.add_artist(a)
            ax.draw_artist(a)
        buf = np.asarray(canvas.buffer_rgba())[:, :, :3]
        frames.append(Image.fromarray(buf.copy()).convert("P", palette=Image.Palette.ADAPTIVE))
        for a in artists:
            if a is not clock:
                a.remove()
    with atomic_path(out) as tmp:
        frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:],
                       duration=frame_ms, loop=0)
    return out


def _route_offsets(n: int) -> list[float]:
    """Small diagonal shifts (fractions of a cell) that keep overlapping routes apart."""
    step = min(0.12, 0.6 / max(n, 1))
    return [(i - (n - 1) / 2) * step for i in range(n)]


def plot_terminal(
    layout: Any,
    out: str | Path,
    paths: Sequence[Sequence[Cell]] = (),
    *,
    ids: Sequence[Any] | None = None,
    title: str | None = None,
) -> Path:
    """The terminal layout: zones, yard blocks, QC and block handover points, depots and one
    route per AGV (legend entry ``AGV <id>`` each; ``ids`` default to 0, 1, ...).

    Routes are shifted by a fraction of a cell each so that shared lanes show every AGV.
    """
    grid = layout.grid
    fig, ax = new_map_figure(grid, max_inches=9.0)
    plot_grid(ax, grid)
    shades = {"qc_interchange": "#cfe8ff", "buffer": "#fff2c6", "driving": "#e6e6e6"}
    for zone, (y0, y1) in layout.rows.items():
        if zone in shades:
            ax.add_patch(Rectangle((-0.5, y0 - 0.5), grid.width, y1 - y0 + 1,
                                   color=shades[zone], alpha=0.5, zorder=0.5))
            ax.text(grid.width - 0.6, (y0 + y1) / 2, zone.replace("_", " "), ha="right",
                    va="center", fontsize=7, color="#555555", zorder=3)
    for x0, y0, x1, y1 in layout.blocks:
        ax.add_patch(Rectangle((x0 - 0.5, y0 - 0.5), x1 - x0 + 1, y1 - y0 + 1, fill=False,
                               edgecolor="#8b4513", linewidth=1.5, zorder=3))
    qx, qy = zip(*layout.qc_points, strict=True)
    ax.scatter(qx, qy, marker="s", s=60, color="tab:blue", zorder=5, label="QC handover")
    bp = [p for pts in layout.block_points for p in pts]
    bx, by = zip(*bp, strict=True)
    ax.scatter(bx, by, marker="v", s=40, color="tab:brown", zorder=5,
               label="block handover")
    n_dep = max(len(paths), 1)
    dx, dy = zip(*layout.depots[:n_dep], strict=True)
    ax.scatter(dx, dy, marker="o", s=25, color="tab:green",
               zorder=5, label="AGV depot (with its id)")
    ids = list(ids) if ids is not None else list(range(len(paths)))
    colors = _colors(len(paths))
    for i, (p, off) in enumerate(zip(paths, _route_offsets(len(paths)), strict=True)):
        if p:
            ax.plot([c[0] + off for c in p], [c[1] + off for c in p],
                    _LINESTYLES[(i // 10) % len(_LINESTYLES)], color=colors[i],
                    linewidth=1.4, alpha=0.9, zorder=4, label=f"AGV {ids[i]}")
    for i, (x, y) in enumerate(layout.depots[: len(paths)]):
        ax.text(x, y + 0.45, str(ids[i]), ha="center", va="top", fontsize=7, color=colors[i],
                fontweight="bold", zorder=6)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, framealpha=0.9,
              title="routes and points", title_fontsize=7)
    ax.set_title(title or f"{grid.name}: {len(layout.qc_points)} quay cranes, "
                 f"{len(layout.blocks)} blocks, planned routes of {len(paths)} AGVs", fontsize=9)
    return save_figure(fig, out)
