"""Exact shortest paths on a grid (octile / Manhattan A*, compiled with numba).

Under the same move model as the colony (see :class:`~agvplan.grid.GridMap`): 8-connected with
costs 1 and sqrt(2) (octile heuristic) or 4-connected (Manhattan heuristic); both heuristics are
consistent, so the first expansion of the goal is optimal. This module is the yardstick of
:meth:`agvplan.planners.base.Planner.plan`; :mod:`agvplan.planners.astar` wraps it as a planner.

>>> import numpy as np
>>> from agvplan.grid import GridMap
>>> g = GridMap(np.zeros((3, 3), bool), "open")
>>> path, length = astar(g, (0, 0), (2, 2))
>>> path, round(length, 6)
([(0, 0), (1, 1), (2, 2)], 2.828427)
>>> shortest_length(g.with_blocked({(1, 0), (1, 1), (1, 2)}), (0, 0), (2, 2))
inf
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from agvplan.grid import DIR_COSTS, DIRECTIONS, GridMap
from agvplan.planners._heap import heap_pop, heap_push

__all__ = ["astar", "shortest_length"]

_SQRT2_M1 = math.sqrt(2.0) - 1.0


_DX = np.array([dx for dx, _ in DIRECTIONS], np.int64)
_DY = np.array([dy for _, dy in DIRECTIONS], np.int64)


@nb.njit(cache=True)
def _astar_kernel(nbr, costs, dxs, dys, width, start, goal, eight):  # pragma: no cover - compiled
    n = nbr.shape[0]
    g = np.full(n, np.inf)
    parent = np.full(n, -1, np.int64)
    closed = np.zeros(n, np.bool_)
    # every push follows a strict improvement of g along an edge: at most 8 n + 1 pushes
    cap = 8 * n + 1
    keys = np.empty(cap, np.float64)
    items = np.empty(cap, np.int64)
    size = np.zeros(1, np.int64)
    gx, gy = goal % width, goal // width
    g[start] = 0.0
    heap_push(keys, items, size, 0.0, start)
    while size[0] > 0:
        _, u = heap_pop(keys, items, size)
        if closed[u]:
            continue
        closed[u] = True
        if u == goal:
            break
        gu = g[u]
        ux, uy = u % width, u // width
        for d in range(8):
            v = nbr[u, d]
            if v < 0 or closed[v]:
                continue
            ng = gu + costs[d]
            if ng < g[v] - 1e-12:
                g[v] = ng
                parent[v] = u
                ddx = abs(ux + dxs[d] - gx)
                ddy = abs(uy + dys[d] - gy)
                if eight:
                    h = max(ddx, ddy) + 0.41421356237309515 * min(ddx, ddy)
                else:
                    h = float(ddx + ddy)
                # tie-break towards deeper nodes: subtract a tiny multiple of g
                heap_push(keys, items, size, ng + h - 1e-9 * ng, v)
    if not closed[goal]:
        return np.inf, np.empty(0, np.int64)
    count = 1
    c = goal
    while c != start:
        c = parent[c]
        count += 1
    path = np.empty(count, np.int64)
    c = goal
    for i in range(count - 1, -1, -1):
        path[i] = c
        c = parent[c]
    return g[goal], path


def astar(grid: GridMap, start: tuple[int, int], goal: tuple[int, int]):
    """Optimal path from ``start`` to ``goal``.

    Returns
    -------
    path : list of (x, y) or None
        ``None`` when the goal is unreachable.
    length : float
        Optimal length (``inf`` when unreachable).
    """
    s, t = grid.index(*start), grid.index(*goal)
    length, cells = _astar_kernel(
        grid.neighbor_table(), DIR_COSTS, _DX, _DY, grid.width, s, t, grid.connectivity == 8
    )
    if not np.isfinite(length):
        return None, math.inf
    return [grid.cell(int(c)) for c in cells], float(length)


def shortest_length(grid: GridMap, start: tuple[int, int], goal: tuple[int, int]) -> float:
    """Optimal path length (``inf`` when unreachable)."""
    return astar(grid, start, goal)[1]
