"""Figures of maps, paths and runs (matplotlib, Agg backend). The core never imports this."""

from agvplan.viz.plot import (
    check_figure_path,
    new_map_figure,
    plot_grid,
    plot_markers,
    plot_path,
    plot_paths,
    plot_plan,
    save_figure,
)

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
