"""Static figures of grid maps and paths (matplotlib, Agg; no pyplot state).

Cells are drawn as in the MovingAI convention: ``x`` to the right, ``y`` downwards, so cell
``(x, y)`` is centred on the data point ``(x, y)`` and ``blocked[y, x]`` is shown with
``imshow``. Figures are built from :class:`matplotlib.figure.Figure` directly (no global pyplot
state, safe in worker processes) and saved atomically (temp file + :func:`os.replace`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")

from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from agvplan.errors import InputError  # noqa: E402
from agvplan.grid import GridMap  # noqa: E402
from agvplan.io.atomic import atomic_path  # noqa: E402

if TYPE_CHECKING:
    from agvplan.result import PlanResult

__all__ = [
    "check_figure_path",
    "new_map_figure",
    "plot_grid",
    "plot_markers",
    "plot_path",
    "plot_paths",
    "plot_plan",
    "save_figure",
]

Cell = Sequence[int]

#: Distinct colours and line styles for several paths on one map (colour-blind friendly).
_COLORS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442")
_STYLES = ("-", "--", "-.", ":")
#: Colour of a reference path (the exact optimum) drawn over the others.
REFERENCE_COLOR = "#000000"


def check_figure_path(path: str | Path) -> Path:
    """Validate an output figure path before a long run: a supported suffix and an existing folder.

    Raises
    ------
    InputError
        Unknown image format or missing parent folder.
    """
    p = Path(path)
    fmt = p.suffix.lower().lstrip(".")
    supported = Figure().canvas.get_supported_filetypes()
    if fmt not in supported:
        raise InputError(
            f"plot file {str(p)!r}: unsupported image format {fmt or '(none)'!r}; "
            f"use one of {', '.join(sorted(supported))}"
        )
    if not p.parent.is_dir():
        raise InputError(f"plot file {str(p)!r}: folder {str(p.parent)!r} does not exist")
    return p


def save_figure(fig: Figure, path: str | Path, dpi: int = 120) -> Path:
    """Save ``fig`` to ``path`` atomically (a temp file in the same folder, then ``os.replace``)."""
    p = check_figure_path(path)
    with atomic_path(p) as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format=p.suffix.lower().lstrip("."))
    return p


def new_map_figure(grid: GridMap, *, max_inches: float = 8.0) -> tuple[Figure, Axes]:
    """A figure with one axes sized to the map's aspect ratio."""
    scale = max_inches / max(grid.width, grid.height)
    size = (max(3.0, grid.width * scale + 1.5), max(3.0, grid.height * scale + 0.8))
    fig = Figure(figsize=size)
    ax = fig.add_subplot(1, 1, 1)
    return fig, ax


def plot_grid(ax: Axes, grid: GridMap, *, gridlines: bool | None = None) -> None:
    """Draw the occupancy of ``grid`` (obstacles dark) with x right and y down.

    Parameters
    ----------
    ax : Axes
    grid : GridMap
    gridlines : bool, optional
        Thin cell borders; by default only on maps up to 64 cells wide and high.
    """
    w, h = grid.width, grid.height
    ax.imshow(
        grid.blocked,
        cmap="Greys",
        vmin=0,
        vmax=1.25,
        origin="upper",
        extent=(-0.5, w - 0.5, h - 0.5, -0.5),
        interpolation="nearest",
    )
    if gridlines is None:
        gridlines = max(w, h) <= 64
    if gridlines:
        ax.set_xticks([x - 0.5 for x in range(w + 1)], minor=True)
        ax.set_yticks([y - 0.5 for y in range(h + 1)], minor=True)
        ax.grid(which="minor", color="#bbbbbb", linewidth=0.4)
        ax.tick_params(which="minor", length=0)
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_aspect("equal")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("x (column)")
    ax.set_ylabel("y (row, from the top)")
    ax.set_title(f"{grid.name} ({w}x{h})")


def plot_path(ax: Axes, path: Sequence[Cell], label: str | None = None, **style: Any) -> None:
    """Draw ``path`` (a list of ``(x, y)`` cells) as a polyline through the cell centres."""
    if not path:
        return
    xs = [c[0] for c in path]
    ys = [c[1] for c in path]
    opts: dict[str, Any] = {"linewidth": 2.0}
    opts.update(style)
    ax.plot(xs, ys, label=label, **opts)


def plot_markers(ax: Axes, start: Cell | None, goal: Cell | None) -> None:
    """Mark the start (green circle) and the goal (red star)."""
    if start is not None:
        ax.plot([start[0]], [start[1]], "o", color="#1a9850", markersize=11,
                markeredgecolor="black", label=f"start ({start[0]}, {start[1]})", zorder=5)
    if goal is not None:
        ax.plot([goal[0]], [goal[1]], "*", color="#d73027", markersize=16,
                markeredgecolor="black", label=f"goal ({goal[0]}, {goal[1]})", zorder=5)


def _legend(ax: Axes) -> None:
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="small", framealpha=0.9)


def plot_plan(result: PlanResult, grid: GridMap, path_png: str | Path) -> Path:
    """Figure of one planner run: the map, the path, start and goal; returns the file written."""
    fig, ax = new_map_figure(grid)
    plot_grid(ax, grid)
    label = result.algorithm
    if result.path:
        label += f": length {result.length:.2f}, {result.turns} turns"
    plot_path(ax, result.path, label, color=_COLORS[0])
    plot_markers(ax, result.start, result.goal)
    title = f"{result.algorithm} on {grid.name}: {result.status.value}"
    if result.gap is not None:
        title += f", gap {100 * result.gap:.1f} %"
    ax.set_title(title)
    _legend(ax)
    return save_figure(fig, path_png)


def plot_paths(
    grid: GridMap,
    paths: Mapping[str, Sequence[Cell]],
    path_png: str | Path,
    title: str | None = None,
    *,
    start: Cell | None = None,
    goal: Cell | None = None,
    reference: str | None = None,
) -> Path:
    """Several labelled paths on one map (distinct colours and dash styles); returns the file.

    ``start`` and ``goal`` default to the ends of the first non-empty path. The path labelled
    ``reference`` (e.g. the A* optimum) is drawn last, on top of the others, as a thin black
    line with a dot on every cell, so that it stays visible where other paths follow it.
    """
    fig, ax = new_map_figure(grid)
    plot_grid(ax, grid)
    first = next((p for p in paths.values() if p), None)
    if first is not None:
        start = first[0] if start is None else start
        goal = first[-1] if goal is None else goal
    colors = [c for c in _COLORS if reference is None or c != REFERENCE_COLOR]
    others = [(label, path) for label, path in paths.items() if label != reference]
    for i, (label, path) in enumerate(others):
        plot_path(ax, path, label, color=colors[i % len(colors)],
                  linestyle=_STYLES[i % len(_STYLES)], alpha=0.9, linewidth=2.4, zorder=2)
    if reference is not None and reference in paths:
        plot_path(ax, paths[reference], reference, color=REFERENCE_COLOR, linewidth=1.3,
                  marker="o", markersize=3.2, markerfacecolor="white", zorder=4)
    plot_markers(ax, start, goal)
    if title:
        ax.set_title(title)
    handles, labels = ax.get_legend_handles_labels()
    if reference in labels:  # the reference first in the legend, as in the tables
        k = labels.index(reference)
        handles.insert(0, handles.pop(k))
        labels.insert(0, labels.pop(k))
    ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="small",
              framealpha=0.9)
    return save_figure(fig, path_png)
