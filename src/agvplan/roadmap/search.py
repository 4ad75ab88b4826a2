"""Travel time on a roadmap in discrete ticks, and A* for the fastest route.

The time model is SPEC 1.2's ``time_model="length"``: an edge takes
``ceil(length / min(vehicle speed, edge max speed) / tick)`` ticks (at least one).
A* uses the straight distance over the fastest speed as heuristic when every edge is at least as
long as the straight distance of its ends (then it is admissible and consistent), else none.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba as nb
import numpy as np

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
    _csr: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=dict)
    _straight_ok: bool | None = None

    def csr(self, reverse: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Successors (or with ``reverse`` predecessors) as arrays ``(offsets, targets, ticks)``
        for the compiled searches."""
        key = int(reverse)
        if key not in self._csr:
            adj = self.pred if reverse else self.succ
            off = np.zeros(len(adj) + 1, np.int64)
            off[1:] = np.cumsum([len(s) for s in adj])
            tgt = np.array([v for s in adj for v, _, _ in s], np.int64)
            dur = np.array([d for s in adj for _, _, d in s], np.int64)
            self._csr[key] = (off, tgt, dur)
        return self._csr[key]

    def heuristic(self, goal: int) -> list[int]:
        """Admissible lower bound of the ticks from every node to ``goal`` (module docstring)."""
        rm = self.roadmap
        if self._straight_ok is None:
            self._straight_ok = all(
                e.length >= rm.straight_line(e.start, e.end) * (1 - 1e-9) for e in rm.edges
            )
        if not self._straight_ok:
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


@nb.njit(cache=True)
def _search_kernel(off, tgt, dur, h, source, goal, inf):  # pragma: no cover - compiled
    """A* (Dijkstra with ``h = 0`` and ``goal = -1``) on a CSR graph with binary-heap arrays.
    Returns the distances and the parents."""
    n = off.shape[0] - 1
    dist = np.full(n, inf, np.int64)
    parent = np.full(n, -1, np.int64)
    closed = np.zeros(n, np.bool_)
    cap = 1024
    hk = np.empty(cap, np.int64)
    hv = np.empty(cap, np.int64)
    size = 1
    hk[0], hv[0] = h[source], source
    dist[source] = 0
    while size > 0:
        u = hv[0]
        size -= 1
        hk[0], hv[0] = hk[size], hv[size]
        i = 0
        while True:
            c = 2 * i + 1
            if c >= size:
                break
            if c + 1 < size and (hk[c + 1] < hk[c] or (hk[c + 1] == hk[c] and hv[c + 1] < hv[c])):
                c += 1
            if hk[c] > hk[i] or (hk[c] == hk[i] and hv[c] >= hv[i]):
                break
            hk[i], hk[c] = hk[c], hk[i]
            hv[i], hv[c] = hv[c], hv[i]
            i = c
        if closed[u]:
            continue
        closed[u] = True
        if u == goal:
            break
        for e in range(off[u], off[u + 1]):
            v = tgt[e]
            nd = dist[u] + dur[e]
            if not closed[v] and nd < dist[v]:
                dist[v] = nd
                parent[v] = u
                if size == cap:
                    cap *= 2
                    hk = np.concatenate((hk, np.empty(cap - size, np.int64)))
                    hv = np.concatenate((hv, np.empty(cap - size, np.int64)))
                hk[size], hv[size] = nd + h[v], v
                i = size
                size += 1
                while i > 0:
                    p = (i - 1) // 2
                    if hk[i] > hk[p] or (hk[i] == hk[p] and hv[i] >= hv[p]):
                        break
                    hk[i], hk[p] = hk[p], hk[i]
                    hv[i], hv[p] = hv[p], hv[i]
                    i = p
    return dist, parent


def ticks_to(graph: TimedGraph, goal: int) -> np.ndarray:
    """Fewest ticks from every node to ``goal`` (Dijkstra on the reversed edges);
    :data:`INF_TICKS` where ``goal`` cannot be reached."""
    off, tgt, dur = graph.csr(reverse=True)
    dist, _ = _search_kernel(off, tgt, dur, np.zeros(len(off) - 1, np.int64), goal, -1, INF_TICKS)
    return dist


def astar_route(graph: TimedGraph, start: int, goal: int) -> tuple[list[int], int] | None:
    """Fastest route ``start -> goal`` as (node indices, ticks), or ``None`` if unreachable."""
    off, tgt, dur = graph.csr()
    h = np.asarray(graph.heuristic(goal), np.int64)
    dist, parent = _search_kernel(off, tgt, dur, h, start, goal, INF_TICKS)
    if dist[goal] >= INF_TICKS:
        return None
    path = [goal]
    while path[-1] != start:
        path.append(int(parent[path[-1]]))
    return path[::-1], int(dist[goal])
