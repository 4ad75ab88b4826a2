"""First-come, first-served execution of shortest paths (an openTCS-like traffic rule).

Every AGV drives its fastest route (A* per leg) and asks for the next point when it is ready;
a free point goes to the AGV that has asked longest (ties by AGV number). The occupancy model is
that of :mod:`agvplan.roadmap.sipp`: a standing AGV holds its point, a moving one holds both
ends of its edge until it arrives. Simulated in ticks, this gives a conflict-free timed plan,
or a deadlock (every waiting AGV waits for a point another one holds). It is the baseline of the
benchmark and one starting plan of :func:`~agvplan.roadmap.fleet.plan_roadmap_fleet`.
"""

from __future__ import annotations

import heapq

from agvplan.roadmap.search import TimedGraph, astar_route
from agvplan.roadmap.sipp import Visit

__all__ = ["fcfs_schedule"]


def _route(graph: TimedGraph, start: int, goals: list[int]) -> tuple[list[int], list[int]] | None:
    route, goal_at, here = [start], [], start
    for g in goals:
        found = astar_route(graph, here, g)
        if found is None:
            return None
        route += found[0][1:]
        goal_at.append(len(route) - 1)
        here = g
    return route, goal_at


def fcfs_schedule(
    graphs: list[TimedGraph], starts: list[int], goals: list[list[int]], services: list[list[int]],
    releases: list[int], *, park: bool = True, horizon: int = 10**7,
) -> list[tuple[list[Visit], list[int], list[int]]] | None:
    """Per AGV ``(visits, move durations, goal stay indices)``, or ``None`` on a deadlock.

    With ``park=False`` an AGV frees its final point one tick after arriving there."""
    n = len(starts)
    routes, goal_at = [], []
    for k in range(n):
        r = _route(graphs[k], starts[k], goals[k])
        if r is None:
            return None
        routes.append(r[0])
        goal_at.append(r[1])
    dur = [{(u, v): d for u in range(len(g.succ)) for v, _, d in g.succ[u]} for g in graphs]
    wait = [{gi: s for gi, s in zip(goal_at[k], services[k], strict=True)} for k in range(n)]
    holder = {routes[k][0]: k for k in range(n)}
    pos, moving = [0] * n, [False] * n
    ready = list(releases)
    visits = [[Visit(routes[k][0], 0)] for k in range(n)]
    durations: list[list[int]] = [[] for _ in range(n)]
    events: list[tuple[int, int, int]] = []  # (tick, kind 0 arrive / 1 leave the map, AGV)
    t = 0
    while t <= horizon:
        while events and events[0][0] == t:
            _, kind, k = heapq.heappop(events)
            if kind == 1:
                del holder[routes[k][pos[k]]]
                continue
            del holder[routes[k][pos[k]]]
            pos[k] += 1
            moving[k] = False
            visits[k].append(Visit(routes[k][pos[k]], t))
            ready[k] = t + wait[k].get(pos[k], 0)
            if pos[k] + 1 == len(routes[k]) and not park:
                heapq.heappush(events, (t + 1, 1, k))
        asking = sorted((ready[k], k) for k in range(n)
                        if not moving[k] and pos[k] + 1 < len(routes[k]) and ready[k] <= t)
        for _, k in asking:
            nxt = routes[k][pos[k] + 1]
            if nxt not in holder:
                holder[nxt] = k
                moving[k] = True
                d = dur[k][(routes[k][pos[k]], nxt)]
                visits[k][-1].depart = t
                durations[k].append(d)
                heapq.heappush(events, (t + d, 0, k))
        future = [e[0] for e in events] + [ready[k] for k in range(n)
                                          if not moving[k] and pos[k] + 1 < len(routes[k]) and ready[k] > t]
        if not future:
            if all(pos[k] + 1 >= len(routes[k]) for k in range(n)):
                return [(visits[k], durations[k], _goal_visits(visits[k], goal_at[k], routes[k]))
                        for k in range(n)]
            return None  # deadlock
        t = min(future)
    return None


def _goal_visits(visits: list[Visit], goal_at: list[int], route: list[int]) -> list[int]:
    """Stay index of each goal: stays follow the route one by one."""
    assert len(visits) == len(route)
    return list(goal_at)
