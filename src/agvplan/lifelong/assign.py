"""Task assigners: which free agent serves which open task, re-run as tasks arrive.

``greedy``: each free agent in turn takes the open task whose first errand is nearest (the
nearest-free-AGV baseline). ``matching``: a minimum-cost assignment (Hungarian method,
:func:`scipy.optimize.linear_sum_assignment`) of the agents that have not started a task to the
tasks nobody has started, the cost being the travel time to the first errand plus the task's own
length (errand to errand), so the fleet also prefers short tasks when there are more tasks than
agents; an agent keeps a task once it has reached its first errand.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

from agvplan.errors import InputError
from agvplan.lifelong.distances import DistanceTables
from agvplan.lifelong.kernels import UNREACHED

__all__ = ["ASSIGNERS", "assign_tasks"]

ASSIGNERS = ("matching", "greedy")


def _cost_matrix(tables: DistanceTables, agents: Sequence[int], pos: np.ndarray,
                 firsts: Sequence[int], lengths: np.ndarray | None) -> np.ndarray:
    cost = np.empty((len(agents), len(firsts)), dtype=np.float64)
    where = pos[np.asarray(agents, dtype=np.int64)]
    for j, f in enumerate(firsts):
        s = tables.slot(f)
        cost[:, j] = tables.table[s, where]
    if lengths is not None:
        cost += lengths[None, :]
    return cost


def assign_tasks(
    method: str,
    tables: DistanceTables,
    agents: Sequence[int],
    pos: np.ndarray,
    tasks: Sequence[int],
    firsts: Sequence[int],
    lengths: np.ndarray,
    max_tasks: int = 0,
) -> dict[int, int]:
    """Map agents (ids in ``agents``, at cells ``pos[agent]``) to tasks (ids in ``tasks``, first
    errands ``firsts``, own lengths ``lengths``). Agents left over (fewer tasks) get none.

    ``max_tasks`` > 0 keeps only that many candidate tasks per call for matching (the nearest
    first errands to the agents' mean position are not known cheaply, so the oldest ones: tasks
    are given in release order)."""
    if method not in ASSIGNERS:
        raise InputError(f"unknown assigner {method!r} (expected one of {', '.join(ASSIGNERS)})")
    if not agents or not tasks:
        return {}
    if method == "greedy":
        return _greedy(tables, agents, pos, tasks, firsts)
    keep = len(tasks) if max_tasks <= 0 else min(len(tasks), max(max_tasks, len(agents)))
    cost = _cost_matrix(tables, agents, pos, firsts[:keep], lengths[:keep])
    cost[cost >= UNREACHED] = 1e12
    rows, cols = linear_sum_assignment(cost)
    return {agents[r]: tasks[c] for r, c in zip(rows.tolist(), cols.tolist(), strict=True)
            if cost[r, c] < 1e12}


def _greedy(tables: DistanceTables, agents: Sequence[int], pos: np.ndarray,
            tasks: Sequence[int], firsts: Sequence[int]) -> dict[int, int]:
    cost = _cost_matrix(tables, agents, pos, firsts, None)
    taken = np.zeros(len(tasks), dtype=bool)
    out: dict[int, int] = {}
    for r, a in enumerate(agents):
        row = np.where(taken, np.inf, cost[r])
        j = int(np.argmin(row))
        if not np.isfinite(row[j]) or row[j] >= UNREACHED:
            continue
        taken[j] = True
        out[a] = tasks[j]
    return out
