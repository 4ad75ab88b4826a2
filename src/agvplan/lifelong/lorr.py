"""The lifelong engine inside the LoRR Start-Kit's official simulator.

:class:`Planner` and :class:`Scheduler` have the interface of the kit's ``pyMAPFPlanner`` and
``pyTaskScheduler`` (``Python_Interface.md``): the kit sets ``self.env`` (its
``SharedEnvironment``) and calls ``initialize(preprocess_time_limit)`` once, then ``plan(time_limit)``
every planning period. Load them from a folder whose ``python/user_planner/pyMAPFPlanner.py`` is
``from agvplan.lifelong.lorr import Planner as pyMAPFPlanner`` (and
``python/user_scheduler/pyTaskScheduler.py`` likewise for ``Scheduler``), with ``PYTHONPATH``
reaching the kit's ``MAPF`` module and agvplan, and run ``lifelong --plannerPython true
--schedulerPython true``. The kit's default executor stages the plan through its own temporal
plan graph, so the plan only needs to be conflict-free in unit steps.

The planner rolls PIBT forward (MAPF_T turns, :mod:`agvplan.lifelong.kernels`) from the states the
executor predicts, for a window a little longer than what the executor stages, advancing each
agent to its task's next errand when it reaches one, and stops early when its time budget is
spent. ``hold_delayed`` (off: not better on the examples) keeps the agents the simulator holds in
a delay in place for the first ``hold_steps`` steps of the rollout. The scheduler runs the min-cost matching assigner over agents that have not opened a task and
are not about to (``guard`` steps from its first errand: the kit applies a schedule one planning
period after it was asked for, and refuses to take an opened task away).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from agvplan.lifelong.assign import assign_tasks
from agvplan.lifelong.distances import DistanceTables
from agvplan.lifelong.kernels import neighbour_table, pibt_step, rotation_actions

__all__ = ["Planner", "Scheduler"]

_SHARED: dict[tuple[int, int, int], DistanceTables] = {}


def _tables(env: Any) -> DistanceTables:
    """The distance tables of ``env``'s map, shared by planner and scheduler."""
    grid = np.asarray(list(env.map), dtype=np.int8).reshape(env.rows, env.cols)
    key = (int(env.rows), int(env.cols), hash(grid.tobytes()))
    if key not in _SHARED:
        _SHARED[key] = DistanceTables(neighbour_table(grid == 0))
    return _SHARED[key]


def _warm_up() -> None:
    """Compile the kernels on a tiny map (numba caches them on disk afterwards)."""
    free = np.ones((2, 3), dtype=bool)
    t = DistanceTables(neighbour_table(free))
    pos = np.array([0, 5], dtype=np.int32)
    slot = t.slots(np.array([5, 0]))
    occ = np.full(6, -1, dtype=np.int32)
    nxt = np.empty(2, dtype=np.int32)
    pibt_step(t.nbr, t.table, slot, pos, np.zeros(2, dtype=np.int32), np.arange(2, dtype=np.int32),
              np.zeros(2, dtype=bool), np.zeros(2, dtype=np.int64), True, occ, occ.copy(), nxt)
    rotation_actions(t.nbr, pos, np.zeros(2, dtype=np.int32), nxt, np.empty(2, dtype=np.int32), occ)


class Planner:
    """``pyMAPFPlanner`` backed by agvplan's PIBT with MAPF_T turns."""

    def __init__(self) -> None:
        self.env: Any = None
        self.rng = np.random.default_rng(0)
        self.prio: np.ndarray | None = None
        self.extra = 0
        self.follow = False
        self.hold_delayed = False
        self.hold_steps = 2

    def initialize(self, preprocess_time_limit: int) -> None:
        """Build the move graph and compile the kernels."""
        _warm_up()
        self.tables = _tables(self.env)
        self.prio = self.rng.random(self.env.num_of_agents)

    def _window(self) -> int:
        env = self.env
        per_action = max(1, int(env.action_time) * max(1, int(env.max_counter)))
        return int(env.min_planner_communication_time) // per_action + 1 + self.extra

    def _errands(self, n: int) -> list[list[int]]:
        """Each agent's remaining errands (first: its current goal)."""
        env = self.env
        out: list[list[int]] = [[] for _ in range(n)]
        sched = list(env.curr_task_schedule)
        pool = env.task_pool
        for a in range(n):
            goals = env.goal_locations[a]
            k = sched[a] if a < len(sched) else -1
            if k >= 0 and k in pool:
                task = pool[k]
                out[a] = list(task.locations)[int(task.idx_next_loc):]
            elif len(goals):
                out[a] = [int(goals[0][0])]
        return out

    def plan(self, time_limit: int) -> list[list[int]]:
        """Actions (``0`` FW, ``1`` CR, ``2`` CCR, ``3`` W) of every agent for the next steps."""
        start = time.perf_counter()
        budget = 0.6 * max(1, time_limit) / 1000.0
        env = self.env
        n = int(env.num_of_agents)
        states = env.curr_states
        pos = np.array([s.location for s in states], dtype=np.int32)
        ori = np.array([s.orientation for s in states], dtype=np.int32)
        errands = self._errands(n)
        step_of = [0] * n
        assert self.prio is not None
        prio = self.prio
        tables = self.tables
        occ = np.full(tables.nbr.shape[0], -1, dtype=np.int32)
        occ2, work = occ.copy(), occ.copy()
        fixed = np.zeros(n, dtype=bool)
        if self.hold_delayed:
            # agents the simulator holds in a delay now keep their cells in the whole rollout
            fixed = np.array([bool(s.delay.inDelay) for s in env.system_states], dtype=bool)
        actions: list[list[int]] = [[] for _ in range(n)]
        for step in range(self._window()):
            if step == self.hold_steps:
                fixed = np.zeros(n, dtype=bool)
            goals = np.array([e[s] if s < len(e) else -1 for e, s in zip(errands, step_of, strict=True)],
                             dtype=np.int64)
            slot = tables.slots(goals)
            prio[goals >= 0] += 1.0
            order = np.argsort(-prio, kind="stable").astype(np.int32)
            nxt = np.empty(n, dtype=np.int32)
            pibt_step(tables.nbr, tables.table, slot, pos, ori, order, fixed,
                      self.rng.integers(0, 1 << 30, size=n), True, occ, occ2, nxt, self.follow)
            act = np.empty(n, dtype=np.int32)
            rotation_actions(tables.nbr, pos, ori, nxt, act, work)
            ori = np.where(act == 1, (ori + 1) % 4, np.where(act == 2, (ori + 3) % 4, ori)).astype(np.int32)
            pos = nxt
            for a, x in enumerate(act.tolist()):
                actions[a].append(x)
                if step_of[a] < len(errands[a]) and pos[a] == errands[a][step_of[a]]:
                    step_of[a] += 1
                    prio[a] %= 1.0
            if time.perf_counter() - start > budget:
                break
        return actions


class Scheduler:
    """``pyTaskScheduler`` backed by agvplan's min-cost matching assigner."""

    def __init__(self, method: str = "matching", guard: int = 12, reassign: bool = True) -> None:
        self.env: Any = None
        self.method = method
        self.guard = guard
        self.reassign = reassign

    def initialize(self, preprocess_time_limit: int) -> None:
        """Build the move graph (shared with the planner)."""
        self.tables = _tables(self.env)
        self.lengths: dict[int, int] = {}

    def plan(self, time_limit: int) -> list[int]:
        """Task of every agent (``-1``: none); agents keep the tasks they have opened."""
        env = self.env
        n = int(env.num_of_agents)
        sched = list(env.curr_task_schedule)
        if len(sched) != n:
            sched = [-1] * n
        pool = env.task_pool
        keep: set[int] = set()
        free_agents = []
        pos = np.array([s.location for s in env.curr_states], dtype=np.int64)
        for a in range(n):
            k = sched[a]
            # an agent keeps a task it has opened, or may open before this schedule applies
            if k >= 0 and k in pool and (
                not self.reassign or int(pool[k].idx_next_loc) > 0
                or self.tables.distance(int(pos[a]), int(pool[k].locations[0])) <= self.guard
            ):
                keep.add(k)
            else:
                sched[a] = -1
                free_agents.append(a)
        tasks, firsts, lengths = [], [], []
        for k in sorted(int(t) for t in pool):
            if k in keep:
                continue
            task = pool[k]
            if int(task.idx_next_loc) > 0:
                continue
            locs = list(task.locations)
            tasks.append(k)
            firsts.append(int(locs[0]))
            if k not in self.lengths:
                self.lengths[k] = sum(self.tables.distance(a, b) for a, b in zip(locs, locs[1:], strict=False))
            lengths.append(self.lengths[k])
        got = assign_tasks(self.method, self.tables, free_agents, pos, tasks, firsts,
                           np.asarray(lengths, dtype=np.float64))
        for a, k in got.items():
            sched[a] = k
        return sched
