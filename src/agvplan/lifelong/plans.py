"""Conflict-free multi-step plans by repeated PIBT steps (a rollout toward fixed goals)."""

from __future__ import annotations

import numpy as np

from agvplan.lifelong.distances import DistanceTables
from agvplan.lifelong.kernels import pibt_step

__all__ = ["pibt_rollout"]


def pibt_rollout(tables: DistanceTables, starts: np.ndarray, goals: np.ndarray, horizon: int,
                 rng: np.random.Generator, stop_when_done: bool = True) -> list[list[int]]:
    """Cells of every agent for up to ``horizon`` steps of PIBT toward ``goals`` (``-1``: none),
    priorities rising with the time an agent is away from its goal; stops early once every agent
    is on its goal (``stop_when_done``)."""
    nbr = tables.nbr
    n = starts.shape[0]
    slot = tables.slots(goals.astype(np.int64))
    pos = starts.astype(np.int32).copy()
    ori = np.zeros(n, dtype=np.int32)
    prio = np.asarray(rng.random(n), dtype=np.float64)
    occ = np.full(nbr.shape[0], -1, dtype=np.int32)
    occ2 = occ.copy()
    fixed = np.zeros(n, dtype=bool)
    paths = [[int(c)] for c in pos.tolist()]
    nxt = np.empty(n, dtype=np.int32)
    for _ in range(horizon):
        at_goal = (goals < 0) | (pos == goals)
        if stop_when_done and at_goal.all():
            break
        prio = np.where(at_goal, prio % 1.0, prio + 1.0)
        order = np.argsort(-prio, kind="stable").astype(np.int32)
        pibt_step(nbr, tables.table, slot, pos, ori, order, fixed, rng.integers(0, 1 << 30, size=n),
                  False, occ, occ2, nxt)
        pos = nxt.copy()
        for a, c in enumerate(pos.tolist()):
            paths[a].append(c)
    return paths
