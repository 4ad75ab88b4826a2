"""Travel time on a roadmap in discrete ticks, and A* for the fastest route.

The time model is SPEC 1.2's ``time_model="length"``: an edge takes
``ceil(length / min(vehicle speed, edge max speed) / tick)`` ticks (at least one).
A* uses the straight distance over the fastest speed as heuristic when every edge is at least as
long as the straight distance of its ends (then it is admissible and consistent), else none.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

from agvplan.errors import InputError
from agvplan.roadmap.graph import Roadmap

__all__ = ["TimedGraph", "timed_graph", "ticks_to", "astar_route", "INF_TICKS"]

INF_TICKS = 1 << 60


@dataclass
class TimedGraph:
    """Successors ``succ[u] = [(v, edge index, ticks), ...]`` of one vehicle (speed, type)."""

    roadmap: Roadmap
    succ: list[list[tuple[int, int, int]]]
    pred: list[list[tuple[int, int, int]]]
    tick: float
    speed: float
    vehicle_type: str | None

    def heuristic(self, goal: int) -> list[int]:
        """Admissible lower bound of the ticks from every node to ``goal`` (module docstring)."""
        rm = self.roadmap
        straight_ok = all(
            e.length >= rm.straight_line(e.start, e.end) * (1 - 1e-9) for e in rm.edges
        )
        if not straight_ok:
            return [0] * rm.n_nodes
        g = rm.nodes[goal]
        vmax = self.speed
        return [
            int(math.floor(math.hypot(n.x - g.x, n.y - g.y) / vmax / self.tick * (1 - 1e-9)))
            for n in rm.nodes
        ]


def timed_graph(roadmap: Roadmap, *, speed: float, tick: float, vehicle_type: str | None = None) -> TimedGraph:
    """Edge durations in ticks for a vehicle of ``speed`` m/s and ``vehicle_type``."""
    if not speed > 0:
        raise InputError(f"speed must be > 0 m/s, got {speed!r}")
    if not tick > 0:
        raise InputError(f"tick must be > 0 s, got {tick!r}")
    roadmap.check_vehicle_type(vehicle_type)
    n = roadmap.n_nodes
    succ: list[list[tuple[int, int, int]]] = [[] for _ in range(n)]
    pred: list[list[tuple[int, int, int]]] = [[] for _ in range(n)]
    for k, e in enumerate(roadmap.edges):
        u, v = roadmap.index(e.start), roadmap.index(e.end)
        if u == v or not e.allows(vehicle_type):
            continue
        if not (roadmap.node_allows(u, vehicle_type) and roadmap.node_allows(v, vehicle_type)):
            continue
        d = roadmap.travel_ticks(e, speed, tick, vehicle_type)
        succ[u].append((v, k, d))
        pred[v].append((u, k, d))
    return TimedGraph(roadmap, succ, pred, tick, speed, vehicle_type)


def ticks_to(graph: TimedGraph, goal: int) -> list[int]:
    """Fewest ticks from every node to ``goal`` (reverse Dijkstra); :data:`INF_TICKS` if none."""
    dist = [INF_TICKS] * len(graph.succ)
    dist[goal] = 0
    heap = [(0, goal)]
    while heap:
        d, v = heapq.heappop(heap)
        if d > dist[v]:
            continue
        for u, _, w in graph.pred[v]:
            if d + w < dist[u]:
                dist[u] = d + w
                heapq.heappush(heap, (d + w, u))
    return dist


def astar_route(graph: TimedGraph, start: int, goal: int) -> tuple[list[int], int] | None:
    """Fastest route ``start -> goal`` as (node indices, ticks), or ``None`` if unreachable."""
    h = graph.heuristic(goal)
    g = {start: 0}
    parent: dict[int, int] = {}
    heap = [(h[start], 0, start)]
    closed: set[int] = set()
    while heap:
        _, gu, u = heapq.heappop(heap)
        if u in closed:
            continue
        if u == goal:
            path = [u]
            while path[-1] != start:
                path.append(parent[path[-1]])
            return path[::-1], gu
        closed.add(u)
        for v, _, w in graph.succ[u]:
            if v not in closed and gu + w < g.get(v, INF_TICKS):
                g[v] = gu + w
                parent[v] = u
                heapq.heappush(heap, (gu + w + h[v], gu + w, v))
    return None
