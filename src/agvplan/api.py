"""The public Python API: load a map, plan a path, list the planners."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

from agvplan.errors import InputError
from agvplan.grid import GridMap
from agvplan.io.maps import load_map
from agvplan.planners.base import algorithms, make_planner
from agvplan.result import PlanResult

__all__ = [
    "algorithms", "builtin_map", "builtin_maps", "load_map", "plan", "resolve_map",
    "PAPER_START", "PAPER_GOAL",
]

#: The paper's start and goal in paper coordinates (SPEC 3): cells 21 and 399 on a 20x20 map.
PAPER_START = (1, 19)
PAPER_GOAL = (19, 1)


def builtin_maps() -> dict[str, Path]:
    """The 20x20 maps shipped with agvplan (see ``data/maps/README.md`` for provenance)."""
    root = resources.files("agvplan") / "data" / "maps"
    out = {}
    for entry in sorted(root.iterdir(), key=lambda e: e.name):
        if entry.name.endswith("_20x20.txt"):
            out[entry.name.removesuffix("_20x20.txt")] = Path(str(entry))
    return out


def builtin_map(name: str, **moves: Any) -> GridMap:
    """Load a shipped map by name (``classic``, ``concave_trap``, ...)."""
    maps = builtin_maps()
    if name not in maps:
        raise InputError(f"unknown built-in map {name!r}; known: {', '.join(maps)}")
    return load_map(maps[name], **moves)


def resolve_map(ref: str | Path, base: str | Path | None = None, **moves: Any) -> GridMap:
    """A map named the way every agvplan input file and command names one.

    ``ref`` is a file path (relative to ``base`` when given), ``builtin:NAME``, or the bare
    ``NAME`` of a built-in map when no such file exists. ``moves`` set the move model.
    """
    text = str(ref)
    names = builtin_maps()
    if text.startswith("builtin:"):
        return builtin_map(text.removeprefix("builtin:"), **moves)
    p = Path(text)
    if not p.is_absolute() and base is not None:
        p = Path(base) / p
    if p.exists() or text not in names:
        if not p.exists():
            raise InputError(f"map file not found: {p} (built-in maps: {', '.join(names)})")
        return load_map(p, **moves)
    return builtin_map(text, **moves)


def plan(
    grid: GridMap,
    start: tuple[int, int],
    goal: tuple[int, int],
    algorithm: str = "iaca-adpa",
    *,
    seed: int | None = 0,
    time_limit: float | None = None,
    yardstick: bool = True,
    **params: Any,
) -> PlanResult:
    """Plan a path with a registered planner.

    Parameters
    ----------
    grid : GridMap
        The map and its move model.
    start, goal : (x, y)
        MovingAI coordinates (0-based, y down).
    algorithm : str
        A name from :func:`algorithms` (``astar``, ``taca``, ``taca-classic``, ``iaca``,
        ``iaca-adpa``, ``iaca-adpa+``, ...).
    seed : int
        Seed of the run's one ``numpy.random.Generator``.
    time_limit : float, optional
        Seconds for the search (every planner accepts it, see
        :meth:`~agvplan.planners.base.Planner.plan`).
    yardstick : bool
        Compute the A* optimum for ``optimal_length`` and ``gap`` (default on).
    **params
        The planner's parameters; unknown names and out-of-range values raise
        :class:`~agvplan.errors.InputError`.

    Returns
    -------
    PlanResult
        Status, path, length, the A* ``optimal_length`` and ``gap``, turns, history, timings.

    Examples
    --------
    >>> r = plan(builtin_map("classic"), (0, 1), (18, 19), "iaca-adpa", seed=1, ants=20,
    ...          iterations=20)
    >>> r.status.value, r.length >= r.optimal_length, r.gap >= 0
    ('solved', True, True)
    """
    return make_planner(algorithm, **params).plan(grid, start, goal, seed=seed,
                                                  time_limit=time_limit, yardstick=yardstick)

