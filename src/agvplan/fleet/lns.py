"""Anytime refinement of a conflict-free fleet plan by large neighbourhood search (after
MAPF-LNS / MAPF-LNS2, Li et al. 2021, 2022).

One LNS step *destroys* a neighbourhood of AGVs, *repairs* it by planning them again one after
the other, in random order, with SIPP against the reservations of all the others (so the plan
stays free of vertex, swap and crossing conflicts), and keeps the new paths when their sum of
costs is lower (else the old paths come back). The neighbourhood is chosen, with adaptive
weights (rewarded by the cost each one saved), by one of three rules:

* ``random``: AGVs drawn uniformly;
* ``agent``: an AGV drawn by its delay (cost minus its lower bound) and the AGVs that visit the
  cells of one of its shortest routes (those that delay it);
* ``map``: the AGVs that visit the cells nearest a random cell (a region of the map).

Costs are arrival times at the goal (the schedule's sum of costs).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from agvplan.fleet.reservations import Reservations, flat_windows
from agvplan.fleet.sipp import sipp_route, timed_cells
from agvplan.grid import GridMap

__all__ = ["LnsRefiner", "NEIGHBOURHOODS", "path_cost"]

NEIGHBOURHOODS = ("random", "agent", "map")


def path_cost(path: np.ndarray, goal: int) -> int:
    """Arrival time of a timed path (flat cells): one step after it was last off ``goal``."""
    off = np.nonzero(path != goal)[0]
    return int(off[-1]) + 1 if off.size else 0


class LnsRefiner:
    """LNS on a conflict-free plan of single-goal AGVs (every AGV parks at its goal).

    Parameters
    ----------
    grid : GridMap
    starts, goals : array of int
        Flat cells.
    dist : ndarray
        ``dist[i]`` step distances to ``goals[i]`` (:func:`agvplan.fleet.pibt.distance_table`).
    paths : list of ndarray
        The plan: ``paths[i][t]`` flat cell of AGV ``i`` at step ``t`` (ending on its goal).
    rng : numpy.random.Generator
    size : int
        AGVs per neighbourhood.
    margin : int
        Safety margin of the reservations.
    """

    def __init__(self, grid: GridMap, starts: np.ndarray, goals: np.ndarray, dist: np.ndarray,
                 paths: list[np.ndarray], rng: np.random.Generator, *, size: int = 8,
                 margin: int = 0) -> None:
        self.grid = grid
        self.nbr = grid.neighbor_table()
        self.starts = np.asarray(starts, np.int64)
        self.goals = np.asarray(goals, np.int64)
        self.dist = dist
        self.rng = rng
        self.n = len(self.starts)
        self.size = max(1, min(int(size), self.n))
        self.lb = dist[np.arange(self.n), self.starts].astype(np.int64)
        self.paths = [p[: path_cost(p, int(self.goals[i])) + 1].astype(np.int64)
                      for i, p in enumerate(paths)]
        self.costs = np.array([len(p) - 1 for p in self.paths], np.int64)
        visits = [flat_windows(p) for p in self.paths]
        per_cell = np.bincount(np.concatenate([v[0] for v in visits]), minlength=grid.n_cells)
        self.res = Reservations(grid, margin, capacity=int(per_cell.max()) + 8)
        for i, v in enumerate(visits):
            self.res.add(i, *v)
        self.weights = np.ones(len(NEIGHBOURHOODS))
        self.steps = 0

    @property
    def sum_of_costs(self) -> int:
        """Sum of the AGVs' arrival times."""
        return int(self.costs.sum())

    def _owners(self, cells: np.ndarray) -> np.ndarray:
        wc = self.res.wc[cells]
        owners = self.res.wa[cells][np.arange(self.res.wa.shape[1]) < wc[:, None]]
        return np.unique(owners)

    def _pick(self, pool: np.ndarray, keep: list[int]) -> list[int]:
        pool = np.setdiff1d(pool, keep)
        k = min(self.size - len(keep), pool.size)
        if k > 0:
            keep = keep + [int(a) for a in self.rng.choice(pool, k, replace=False)]
        return keep

    def neighbourhood(self, rule: str) -> list[int]:
        """AGVs to re-plan by ``rule`` (one of :data:`NEIGHBOURHOODS`)."""
        if rule == "agent":
            delay = (self.costs - self.lb).astype(np.float64)
            if delay.sum() <= 0:
                return []
            a = int(self.rng.choice(self.n, p=delay / delay.sum()))
            route = [int(self.starts[a])]
            d = self.dist[a]
            while d[route[-1]] > 0:  # a shortest route, random among the best next cells
                nxt = [int(v) for v in self.nbr[route[-1]] if v >= 0 and d[v] == d[route[-1]] - 1]
                route.append(nxt[int(self.rng.integers(len(nxt)))])
            return self._pick(self._owners(np.array(route, np.int64)), [a])
        if rule == "map":
            free = np.nonzero(self.nbr.max(axis=1) >= 0)[0]
            c = int(self.rng.choice(free))
            order = np.argsort(np.abs(free % self.grid.width - c % self.grid.width)
                               + np.abs(free // self.grid.width - c // self.grid.width))
            region = free[order[: max(9, 4 * self.size)]]
            return self._pick(self._owners(region), [])
        return [int(a) for a in self.rng.choice(self.n, self.size, replace=False)]

    def step(self, rule: str, deadline: float = float("inf")) -> int:
        """One destroy-and-repair step with ``rule``; returns the saving (0 if rejected, or
        when ``time.perf_counter()`` passes ``deadline`` during the repair)."""
        agents = self.neighbourhood(rule)
        if not agents:
            return 0
        self.steps += 1
        old = {i: self.paths[i] for i in agents}
        for i in agents:
            self.res.remove_cells(i, old[i])
        new: dict[int, np.ndarray] = {}
        for i in self.rng.permutation(agents):
            i = int(i)
            if time.perf_counter() > deadline:
                break
            got = sipp_route(self.res, int(self.starts[i]), [int(self.goals[i])], [0], 0,
                             [self.dist[i]])
            if got is None:
                break
            p = timed_cells(got[0], got[1])
            self.res.add_flat(i, p)
            new[i] = p
        saving = 0
        if len(new) == len(agents):
            saving = sum(len(old[i]) - len(new[i]) for i in agents)
        if saving <= 0:
            for i, p in new.items():
                self.res.remove_cells(i, p)
            for i in agents:
                self.res.add_flat(i, old[i])
            return 0
        # one assignment: an interruption leaves either the old plan or the new one
        self.paths = [new.get(i, p) for i, p in enumerate(self.paths)]
        for i, p in new.items():
            self.costs[i] = len(p) - 1
        return saving

    def run(self, deadline: float, on_improve: Callable[[int], None] | None = None) -> None:
        """Steps until ``time.perf_counter() >= deadline`` or the lower bound is reached."""
        gamma = 0.1
        while time.perf_counter() < deadline and self.sum_of_costs > int(self.lb.sum()):
            p = self.weights / self.weights.sum()
            k = int(self.rng.choice(len(NEIGHBOURHOODS), p=p))
            saving = self.step(NEIGHBOURHOODS[k], deadline)
            self.weights[k] = (1 - gamma) * self.weights[k] + gamma * max(
                0.01, saving / self.size)
            if saving > 0 and on_improve is not None:
                on_improve(self.sum_of_costs)
