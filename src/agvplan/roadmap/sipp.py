"""Safe-interval path planning (SIPP) on a roadmap with multi-tick moves.

Occupancy model: a vehicle holds a node from the departure of its move into the node until the
arrival of its move out of it (half-open tick intervals ``[enter, leave)``); a move of ``d``
ticks along ``u -> v`` departing at ``t`` thus holds both ``u`` and ``v`` over ``[t, t + d)``,
and with them the edge (any other vehicle on that edge would hold one of its ends, so the node
intervals cover edge and head-on conflicts). Two vehicles never hold one node at overlapping
intervals. A vehicle parks at its final goal for ever (``leave = INF``). Edges that cross in the
plane without a common node are not seen (LIF and openTCS layouts put a node at a crossing).

States are ``(node, safe interval)`` labelled with the earliest arrival (Phillips & Likhachev
2011); a move from ``u`` (interval ``[lo, hi)``, arrival ``a``) into ``v``'s interval
``[lo2, hi2)`` departs at ``t = max(a, lo2)`` and is legal when ``t + d <= hi`` and
``t + d < hi2``.
"""

from __future__ import annotations

import bisect
import heapq
from dataclasses import dataclass

from agvplan.roadmap.search import INF_TICKS, TimedGraph

__all__ = ["NodeReservations", "Visit", "sipp_route"]


@dataclass
class Visit:
    """One stay of a vehicle at a node: it arrives at ``arrive`` and departs at ``depart``
    (``None``: it parks there). It holds the node from the departure of the move into it."""

    node: int
    arrive: int
    depart: int | None = None


class NodeReservations:
    """Reserved half-open tick intervals per node, sorted and disjoint per node."""

    def __init__(self, n_nodes: int) -> None:
        self.starts: list[list[int]] = [[] for _ in range(n_nodes)]
        self.ends: list[list[int]] = [[] for _ in range(n_nodes)]
        self.owner: list[list[object]] = [[] for _ in range(n_nodes)]

    def add(self, node: int, start: int, end: int, owner: object) -> None:
        """Reserve ``[start, end)`` of ``node`` (must not overlap a reservation)."""
        i = bisect.bisect_left(self.starts[node], start)
        self.starts[node].insert(i, start)
        self.ends[node].insert(i, end)
        self.owner[node].insert(i, owner)

    def remove_owner(self, owner: object) -> None:
        """Drop every reservation of ``owner``."""
        for n in range(len(self.starts)):
            keep = [i for i, o in enumerate(self.owner[n]) if o != owner]
            if len(keep) != len(self.owner[n]):
                self.starts[n] = [self.starts[n][i] for i in keep]
                self.ends[n] = [self.ends[n][i] for i in keep]
                self.owner[n] = [self.owner[n][i] for i in keep]

    def safe(self, node: int) -> list[tuple[int, int]]:
        """Safe intervals ``[lo, hi)`` of ``node`` in time order (``hi = INF_TICKS``: unbounded)."""
        out, t = [], 0
        for s, e in zip(self.starts[node], self.ends[node], strict=True):
            if s > t:
                out.append((t, s))
            t = max(t, e)
        if t < INF_TICKS:
            out.append((t, INF_TICKS))
        return out

    def reserve_visits(self, visits: list[Visit], durations: list[int], owner: object, t_from: int = 0,
                       park: bool = True) -> None:
        """Reserve the stays of a vehicle: visit ``k`` holds its node over
        ``[depart_{k-1}, depart_k + durations[k])`` (from ``t_from`` for the first); the last stay
        for ever if ``park``, else until one tick after the arrival (the vehicle leaves the map)."""
        enter = t_from
        for k, v in enumerate(visits):
            if v.depart is None:
                leave = INF_TICKS if park else v.arrive + 1
            else:
                leave = v.depart + durations[k]
            self.add(v.node, enter, leave, owner)
            if v.depart is not None:
                enter = v.depart


def sipp_route(
    graph: TimedGraph,
    res: NodeReservations,
    start: int,
    t0: int,
    goal: int,
    h: list[int],
    *,
    service: int = 0,
    final: bool = True,
    not_before: int = 0,
    max_expansions: int = 200_000,
) -> tuple[list[Visit], list[int]] | None:
    """Earliest-arrival route ``start -> goal`` leaving ``start`` no earlier than ``t0``.

    Returns the visits (the last one without departure) and the tick durations of the moves
    out of each visit but the last, or ``None`` when no route exists. ``final``: the goal must be
    free for ever after the arrival; else for ``service`` ticks after
    ``max(arrival, not_before)`` (the AGV may wait at its goal until ``not_before``).
    """
    safe = {start: res.safe(start)}
    j0 = next((j for j, (lo, hi) in enumerate(safe[start]) if lo <= t0 < hi), None)
    if j0 is None:
        return None
    best: dict[tuple[int, int], int] = {(start, j0): t0}
    parent: dict[tuple[int, int], tuple[tuple[int, int], int, int]] = {}
    heap = [(t0 + h[start], t0, start, j0)]
    expansions = 0
    while heap and expansions < max_expansions:
        _, a, u, j = heapq.heappop(heap)
        if best.get((u, j), INF_TICKS) < a:
            continue
        expansions += 1
        hi = safe[u][j][1]
        if u == goal and (hi == INF_TICKS if final else max(a, not_before) + service < hi):
            return _unwind(parent, (u, j), a, t0)
        for v, _, d in graph.succ[u]:
            if h[v] >= INF_TICKS:
                continue
            if v not in safe:
                safe[v] = res.safe(v)
            for j2, (lo2, hi2) in enumerate(safe[v]):
                t = max(a, lo2)
                if t + d > hi:
                    break  # later intervals start later still
                if t + d >= hi2:
                    continue
                arr = t + d
                if arr < best.get((v, j2), INF_TICKS):
                    best[(v, j2)] = arr
                    parent[(v, j2)] = ((u, j), t, d)
                    heapq.heappush(heap, (arr + h[v], arr, v, j2))
    return None


def _unwind(
    parent: dict, state: tuple[int, int], arrive: int, t0: int
) -> tuple[list[Visit], list[int]]:
    visits = [Visit(state[0], arrive)]
    durations: list[int] = []
    while state in parent:
        prev, t, d = parent[state]
        visits.append(Visit(prev[0], -1, t))
        durations.append(d)
        state = prev
    visits.reverse()
    durations.reverse()
    visits[0].arrive = t0 if len(visits) > 1 else arrive
    for k in range(1, len(visits)):
        visits[k].arrive = visits[k - 1].depart + durations[k - 1]  # type: ignore[operator]
    return visits, durations
