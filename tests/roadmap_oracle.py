"""Independent checks for roadmap plans: Dijkstra and a conflict check over time intervals.

Written from the occupancy rule of issue 14 only (a move of d ticks holds its edge and both
nodes over [departure, departure + d); a stay holds its node), not from agvplan's planner.
"""

from __future__ import annotations

import heapq
import math
from typing import Any

INF = float("inf")


def edge_ticks(length: float, speed: float, limit: float | None, tick: float) -> int:
    v = speed if limit is None else min(speed, limit)
    return max(1, math.ceil(length / v / tick - 1e-9))


def dijkstra_ticks(roadmap: Any, source: str, speed: float, tick: float, vtype: str | None = None) -> dict[str, float]:
    """Fewest ticks from ``source`` to every node (plain Dijkstra over the edge list)."""
    adj: dict[str, list[tuple[str, int]]] = {}
    ok_node = {n.id for n in roadmap.nodes if vtype is None or n.vehicle_types is None or vtype in n.vehicle_types}
    for e in roadmap.edges:
        if e.start == e.end or e.start not in ok_node or e.end not in ok_node:
            continue
        if vtype is not None and e.vehicle_types is not None and vtype not in e.vehicle_types:
            continue
        limit = e.type_speeds.get(vtype, e.max_speed) if vtype is not None else e.max_speed
        adj.setdefault(e.start, []).append((e.end, edge_ticks(e.length, speed, limit, tick)))
    dist = {source: 0.0}
    heap = [(0.0, source)]
    while heap:
        d, u = heapq.heappop(heap)
        if d > dist.get(u, INF):
            continue
        for v, w in adj.get(u, []):
            if d + w < dist.get(v, INF):
                dist[v] = d + w
                heapq.heappush(heap, (d + w, v))
    return dist


def check_roadmap_schedule(doc: dict[str, Any], roadmap: Any, speed: float) -> list[str]:
    """Violations of a roadmap schedule JSON: moves not on edges or too fast, goals not reached,
    two AGVs holding one node (or one edge) in overlapping half-open intervals."""
    tick = doc["tick"]
    errors: list[str] = []
    best: dict[tuple[str, str], int] = {}
    for e in roadmap.edges:
        t = edge_ticks(e.length, speed, e.max_speed, tick)
        best[(e.start, e.end)] = min(best.get((e.start, e.end), 1 << 60), t)
    holds: dict[str, list[tuple[float, float, str]]] = {}
    edges_held: dict[frozenset, list[tuple[float, float, str]]] = {}
    for a in doc["agents"]:
        path = a["path"]
        if a.get("status", "solved") != "solved":  # it waits at its start for ever
            holds.setdefault(roadmap.resolve(a["start"]), []).append((0.0, INF, a["id"]))
            continue
        if path[0][0] != roadmap.resolve(a["start"]):
            errors.append(f"{a['id']}: does not start at its start")
        if path[-1][0] != roadmap.resolve(a["goal"]) or path[-1][2] is not None:
            errors.append(f"{a['id']}: does not park at its goal")
        enter = 0.0
        for k, (node, arrive, depart) in enumerate(path):
            if depart is not None and depart < arrive:
                errors.append(f"{a['id']}: departs {node} before arriving")
            if k + 1 < len(path):
                nxt, arr2, _ = path[k + 1]
                need = best.get((node, nxt))
                if need is None:
                    errors.append(f"{a['id']}: no edge {node} -> {nxt}")
                elif arr2 - depart < need:
                    errors.append(f"{a['id']}: {node} -> {nxt} in {arr2 - depart} < {need} ticks")
                leave: float = arr2
                edges_held.setdefault(frozenset((node, nxt)), []).append((depart, arr2, a["id"]))
            else:
                leave = INF if doc.get("park", True) else arrive + 1
            holds.setdefault(node, []).append((enter, leave, a["id"]))
            if depart is not None:
                enter = depart
        if "goals" in a:
            for g, t in zip(a["goals"], a["arrivals"], strict=True):
                if not any(n == roadmap.resolve(g) and arr == t for n, arr, _ in path):
                    errors.append(f"{a['id']}: goal {g} not reached at {t}")
    for what, table in (("node", holds), ("edge", edges_held)):
        for key, spans in table.items():
            spans.sort()
            for i, (s1, e1, a1) in enumerate(spans):
                for s2, e2, a2 in spans[i + 1:]:
                    if s2 >= e1:
                        break
                    if a1 != a2 and s1 < e2 and s2 < e1:
                        errors.append(f"{what} {sorted(key) if what == 'edge' else key}: {a1} [{s1},{e1}) and {a2} [{s2},{e2})")
    return errors
