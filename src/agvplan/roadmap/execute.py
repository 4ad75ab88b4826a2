"""Order-keeping execution of a roadmap plan with random delays (the dependency rule).

At every node the AGVs keep the planned order: an AGV may start the move into its next stay only
when the AGV that holds that node just before it in the plan has left it (reached its own next
stay). This is the rule of an action dependency graph (Hönig et al. 2019); built from a
conflict-free plan it has no cycle, so delayed AGVs never deadlock and never meet. The same rule
releases the base of VDA 5050 orders (:mod:`agvplan.vda5050.orders`).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Hashable, Sequence

import numpy as np

from agvplan.result import Status
from agvplan.roadmap.fleet import RoadAgentPlan, RoadFleetResult
from agvplan.roadmap.sipp import Visit

__all__ = ["node_predecessors", "execute_plan"]


def node_predecessors(
    stays: Sequence[Sequence[tuple[Hashable, int]]],
) -> dict[tuple[int, int], tuple[int, int]]:
    """``(a, k) -> (b, j)``: the stay of another AGV that holds the node of stay ``k`` of AGV
    ``a`` just before it. ``stays[a][k] = (node, tick from which the stay holds its node)``."""
    at: dict[Hashable, list[tuple[int, int, int]]] = {}
    for a, run in enumerate(stays):
        for k, (node, enter) in enumerate(run):
            at.setdefault(node, []).append((enter, a, k))
    out: dict[tuple[int, int], tuple[int, int]] = {}
    for lst in at.values():
        lst.sort()
        for (_, b, j), (_, a, k) in zip(lst, lst[1:], strict=False):
            if a != b:
                out[(a, k)] = (b, j)
    return out


def _enters(plan: RoadAgentPlan) -> list[tuple[int, int]]:
    out, enter = [], -1
    for v in plan.visits:
        out.append((v.node, enter))
        if v.depart is not None:
            enter = v.depart
    return out


def execute_plan(
    result: RoadFleetResult, rng: np.random.Generator, *, delay_prob: float = 0.2,
    delay_max: float = 1.0,
) -> RoadFleetResult:
    """Run ``result`` with random delays keeping the planned order at every node.

    A move takes its planned ticks times ``1 + U(0, delay_max)`` with probability ``delay_prob``
    (rounded up); services at goals are kept, planned waits are not (the rule replaces them).
    Returns the executed plan (same AGVs and goals, actual ticks)."""
    plans = result.agents
    pred = node_predecessors([_enters(p) for p in plans])
    n = len(plans)
    pos = [0] * n
    ready = [p.visits[0].depart if p.solved and p.visits[0].depart is not None else 0 for p in plans]
    served = [{g: (p.visits[g].depart or 0) - p.visits[g].arrive for g in p.goal_visits[:-1]} for p in plans]
    done: list[list[Visit]] = [[Visit(p.visits[0].node, 0)] for p in plans]
    durations: list[list[int]] = [[] for _ in plans]
    moving = [False] * n
    events: list[tuple[int, int]] = []
    t = 0
    while True:
        for a in range(n):
            p = plans[a]
            if moving[a] or not p.solved or pos[a] + 1 >= len(p.visits) or ready[a] > t:
                continue
            dep = pred.get((a, pos[a] + 1))
            if dep is not None and pos[dep[0]] <= dep[1]:
                continue
            d = p.durations[pos[a]]
            if rng.random() < delay_prob:
                d = math.ceil(d * (1 + rng.uniform(0, delay_max)))
            done[a][-1].depart = t
            durations[a].append(d)
            moving[a] = True
            heapq.heappush(events, (t + d, a))
        if not events:
            break
        t = events[0][0]
        while events and events[0][0] == t:
            _, a = heapq.heappop(events)
            pos[a] += 1
            moving[a] = False
            done[a].append(Visit(plans[a].visits[pos[a]].node, t))
            ready[a] = t + served[a].get(pos[a], 0)
    stuck = [a for a in range(n) if plans[a].solved and pos[a] + 1 < len(plans[a].visits)]
    agents = [RoadAgentPlan(p.mission, done[a], durations[a], list(p.goal_visits),
                            Status.SOLVED if p.solved and a not in stuck else Status.FAILED)
              for a, p in enumerate(plans)]
    return RoadFleetResult(result.roadmap, agents, result.tick, result.lower_bounds, 0.0,
                           result.map_ref, method=f"{result.method}+execute", park=result.park)
