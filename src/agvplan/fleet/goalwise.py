"""PIBT goal after goal: a rollout for AGVs with release times and several goals with services.

Every step is one PIBT configuration (:func:`agvplan.fleet.pibt.pibt_configure`) in which some
AGVs are *held* (their move is fixed to staying put, so no one pushes them away): an AGV before
its release time, and an AGV serving a goal (``services[k]`` steps after its arrival at goal
``k``). The others move toward their current goal; on arrival an AGV serves it and then takes
the next one. After its last goal it parks there, may be pushed aside like in PIBT and comes
back. The rollout ends when every AGV has served all its goals and stands on its last one, or
after ``max_steps``.
"""

from __future__ import annotations

import numpy as np

from agvplan.fleet.instance import FleetInstance
from agvplan.fleet.pibt import distance_table, pibt_configure, update_priorities

__all__ = ["GoalwiseRollout", "goalwise_pibt"]


class GoalwiseRollout:
    """The state of one goal-after-goal PIBT rollout (flat cells, one row per AGV)."""

    def __init__(self, inst: FleetInstance, rng: np.random.Generator) -> None:
        g = inst.grid
        self.inst = inst
        self.rng = rng
        self.nbr = g.neighbor_table()
        self.width = g.width
        self.goal_cells = [[g.index(*c) for c in a.goals] for a in inst.agents]
        cells = sorted({c for gs in self.goal_cells for c in gs})
        self.row = {c: k for k, c in enumerate(cells)}
        self.table = distance_table(g, np.array(cells, np.int64))
        self.pos = np.array([g.index(*a.start) for a in inst.agents], np.int64)
        n = len(inst.agents)
        self.k = [0] * n  # index of the current goal
        self.arr: list[list[int]] = [[] for _ in range(n)]
        self.free_at = [a.release for a in inst.agents]  # first step it may move
        self.goals = np.array([gs[0] for gs in self.goal_cells], np.int64)
        self.dist = np.ascontiguousarray(self.table[[self.row[c] for c in self.goals.tolist()]])
        self.priority = rng.random(n)
        self.configs = [self.pos.copy()]

    def arrive(self, i: int, t: int) -> None:
        """Record AGV ``i`` reaching its current goal(s) at step ``t`` and start its service (not
        before its release, nor before the service of the previous goal ends: the same cell)."""
        spec = self.inst.agents[i]
        last = len(self.goal_cells[i]) - 1
        while t >= self.free_at[i] and self.pos[i] == self.goals[i]:
            k = self.k[i]
            if k == last:
                if len(self.arr[i]) == k:
                    self.arr[i].append(t)
                return
            self.arr[i].append(t)
            s = spec.services[k] if k < len(spec.services) else 0
            self.free_at[i] = t + s
            self.k[i] = k + 1
            self.goals[i] = self.goal_cells[i][k + 1]
            self.dist[i] = self.table[self.row[int(self.goals[i])]]
            if s > 0:
                return

    def done(self) -> bool:
        return all(len(a) == len(gs) for a, gs in zip(self.arr, self.goal_cells, strict=True))

    def step(self, t: int) -> None:
        """Plan the move from step ``t`` to ``t + 1``."""
        n = len(self.pos)
        n_cells = self.nbr.shape[0]
        occ_now = np.full(n_cells, -1, np.int64)
        occ_now[self.pos] = np.arange(n)
        occ_next = np.full(n_cells, -1, np.int64)
        nxt = np.full(n, -1, np.int64)
        for i in range(n):
            if t < self.free_at[i]:
                nxt[i] = self.pos[i]
                occ_next[self.pos[i]] = i
        update_priorities(self.priority, self.pos, self.goals)
        order = np.argsort(-self.priority, kind="mergesort")
        cand = np.empty((n, 9), np.int64)
        key = np.empty((n, 9), np.float64)
        pibt_configure(self.nbr, self.dist, self.pos, self.goals, order, self.rng.random(n_cells),
                       self.width, occ_now, occ_next, nxt, cand, key)
        for i in range(n):  # a parked AGV pushed off its last goal must come back to it
            if nxt[i] != self.pos[i] and len(self.arr[i]) == len(self.goal_cells[i]):
                self.arr[i].pop()
        self.pos = nxt
        self.configs.append(nxt.copy())
        for i in range(n):
            self.arrive(i, t + 1)


def goalwise_pibt(inst: FleetInstance, rng: np.random.Generator, max_steps: int,
                  ) -> tuple[list[list[tuple[int, int]]], list[list[int]], bool]:
    """Run the rollout; returns each AGV's timed path (cut at its last arrival), its arrivals
    per goal and whether every AGV finished within ``max_steps``."""
    run = GoalwiseRollout(inst, rng)
    for i in range(len(run.pos)):
        run.arrive(i, 0)
    t = 0
    while not run.done() and t < max_steps:
        run.step(t)
        t += 1
    configs = np.array(run.configs)
    w = run.width
    paths = []
    for i, arr in enumerate(run.arr):
        col = configs[: (arr[-1] if len(arr) == len(run.goal_cells[i]) else t) + 1, i]
        paths.append(list(zip((col % w).tolist(), (col // w).tolist(), strict=True)))
    return paths, run.arr, run.done()
