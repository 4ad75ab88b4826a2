"""Exact A* as a registered planner: the yardstick every planner is measured by.

The search itself lives in :mod:`agvplan.planners.shortest` (re-exported here as
:func:`astar` and :func:`shortest_length`).

>>> import agvplan
>>> r = agvplan.plan(agvplan.builtin_map("classic"), (0, 1), (18, 19), "astar")
>>> r.status.value, round(r.length, 4), r.gap
('solved', 37.0711, 0.0)
"""

from __future__ import annotations

import time

import numpy as np

from agvplan.grid import GridMap
from agvplan.planners.base import Planner, PlannerParams, register
from agvplan.planners.shortest import astar, shortest_length
from agvplan.result import SearchRecord, Status

__all__ = ["AStar", "astar", "shortest_length"]


class AStarParams(PlannerParams):
    """A* has no parameters."""


@register
class AStar(Planner):
    """Exact A* with the octile (8-connected) or Manhattan (4-connected) heuristic."""

    name = "astar"
    Params = AStarParams
    params: AStarParams
    capabilities = frozenset({"exact"})

    def _search(self, grid: GridMap, start: tuple[int, int], goal: tuple[int, int],
                rng: np.random.Generator, time_limit: float | None) -> SearchRecord:
        """One exact search; ``time_limit`` is accepted but never needed (the search is
        bounded by the map: every cell is expanded at most once)."""
        t0 = time.perf_counter()
        path, _ = astar(grid, start, goal)
        runtime = time.perf_counter() - t0
        if path is None:
            return SearchRecord(Status.NO_PATH, runtime_s=runtime)
        return SearchRecord(Status.SOLVED, path, runtime_s=runtime)
