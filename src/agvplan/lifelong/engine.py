"""The lifelong engine: tasks revealed over time, assigned as they arrive, PIBT every step.

agvplan's own unit-step simulator of a LoRR problem. Each step:

1. the task pool is topped up to ``numTasksReveal * teamSize`` tasks (task ``k`` is line
   ``k mod m`` of the task file, as in the Start-Kit);
2. when tasks arrived or agents became free, the assigner (:mod:`agvplan.lifelong.assign`) is
   re-run over the agents that have not started a task;
3. delays are drawn (:mod:`agvplan.lifelong.delays`); delayed agents wait;
4. one PIBT step (:func:`agvplan.lifelong.kernels.pibt_step`) moves every agent toward its next
   errand; with ``rotation`` (LoRR's MAPF_T model) a move off the agent's heading becomes a
   quarter turn on the spot (:func:`agvplan.lifelong.kernels.rotation_actions`). Planning every
   step is the rolling horizon with window and re-planning period 1: every event (a delay, a
   finished errand, a new task) is seen at the next step;
5. an agent standing on its task's next errand completes it; the last errand finishes the task.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydantic import Field

from agvplan.errors import InputError
from agvplan.lifelong.adg import AdgExecutor
from agvplan.lifelong.assign import ASSIGNERS, assign_tasks
from agvplan.lifelong.delays import DelayModel
from agvplan.lifelong.distances import DistanceTables
from agvplan.lifelong.kernels import neighbour_table, pibt_step, rotation_actions
from agvplan.lifelong.plans import pibt_rollout
from agvplan.lifelong.problem import LorrProblem
from agvplan.options import Options

__all__ = ["LifelongOptions", "LifelongRun", "TaskState", "run_lifelong"]


class LifelongOptions(Options):
    """Options of the lifelong engine (section ``lifelong``)."""

    assigner: str = Field("matching", description="task assigner: matching or greedy")
    rotation: bool = Field(True, description="MAPF_T move model: turns take a step (LoRR)")
    delays: bool = Field(True, description="draw the problem's delayConfig delays")
    seed: int = Field(0, ge=0, description="seed of the run's random generator")
    reassign: bool = Field(True, description="re-run the assigner over agents not yet started")
    max_tasks: int = Field(0, ge=0, description="matching: most candidate tasks per call (0 all)")
    window: int = Field(1, ge=1, description="rolling horizon: steps planned per call (1: PIBT every step)")
    replan: int = Field(1, ge=1, description="re-plan every this many steps (and on events)")
    switchable: bool = Field(True, description="window > 1: ADG execution with switchable order")


@dataclass
class TaskState:
    """A revealed task and its progress."""

    id: int
    errands: list[int]
    release: int
    next_idx: int = 0
    agent: int = -1
    done_at: int = -1


@dataclass
class LifelongRun:
    """State and record of one run."""

    problem: LorrProblem
    opts: LifelongOptions
    pos: np.ndarray
    ori: np.ndarray
    task_of: np.ndarray
    tasks: dict[int, TaskState] = field(default_factory=dict)
    open_ids: list[int] = field(default_factory=list)
    actions: list[list[int]] = field(default_factory=list)
    events: list[list[int]] = field(default_factory=list)
    finished: int = 0
    cost: int = 0
    steps: int = 0
    delay_intervals: list[list[list[int]]] = field(default_factory=list)
    next_task: int = 0
    interrupted: bool = False


class _Engine:
    """Step-by-step simulation of a :class:`LifelongRun`."""

    def __init__(self, problem: LorrProblem, opts: LifelongOptions) -> None:
        if opts.assigner not in ASSIGNERS:
            raise InputError(f"unknown assigner {opts.assigner!r} (expected one of {', '.join(ASSIGNERS)})")
        self.p = problem
        self.o = opts
        self.rng = np.random.default_rng(opts.seed)
        self.nbr = neighbour_table(problem.free)
        self.tables = DistanceTables(self.nbr)
        n = problem.team_size
        self.run = LifelongRun(problem, opts, problem.starts.astype(np.int32).copy(),
                               np.zeros(n, dtype=np.int32), np.full(n, -1, dtype=np.int64),
                               actions=[[] for _ in range(n)])
        self.delays = DelayModel(problem.delay, n, self.rng) if opts.delays else None
        self.prio = np.zeros(n, dtype=np.float64)
        cells = self.nbr.shape[0]
        self.occ_now = np.full(cells, -1, dtype=np.int32)
        self.occ_next = np.full(cells, -1, dtype=np.int32)
        self.work = np.full(cells, -1, dtype=np.int32)
        self.lengths: dict[int, int] = {}
        self.need_assign = True
        self.adg: AdgExecutor | None = None
        self.need_assign_event = True
        self.was_delayed = np.zeros(n, dtype=bool)
        self.since = 0
        self.event = True

    # ------------------------------------------------------------------ tasks
    def reveal(self, t: int) -> None:
        """Top the pool up to its size."""
        r = self.run
        while len(r.open_ids) < self.p.pool_size():
            k = r.next_task
            errands = self.p.tasks[k % len(self.p.tasks)]
            r.tasks[k] = TaskState(k, list(errands), t)
            r.open_ids.append(k)
            r.next_task += 1
            self.need_assign = True
            self.need_assign_event = True

    def _length(self, k: int) -> int:
        if k not in self.lengths:
            e = self.run.tasks[k].errands
            self.lengths[k] = sum(self.tables.distance(a, b) for a, b in zip(e, e[1:], strict=False))
        return self.lengths[k]

    def assign(self) -> None:
        """Re-run the assigner over agents and tasks not yet started."""
        r = self.run
        if self.o.reassign:
            for a in range(self.p.team_size):
                k = int(r.task_of[a])
                if k >= 0 and r.tasks[k].next_idx == 0:
                    r.tasks[k].agent = -1
                    r.task_of[a] = -1
        agents = [a for a in range(self.p.team_size) if r.task_of[a] < 0]
        free_tasks = [k for k in r.open_ids if r.tasks[k].agent < 0]
        firsts = [r.tasks[k].errands[0] for k in free_tasks]
        lengths = np.array([self._length(k) for k in free_tasks], dtype=np.float64)
        got = assign_tasks(self.o.assigner, self.tables, agents, r.pos, free_tasks, firsts, lengths,
                           self.o.max_tasks)
        for a, k in got.items():
            r.task_of[a] = k
            r.tasks[k].agent = a
        self.need_assign = False

    def goals(self) -> np.ndarray:
        """Each agent's next errand (``-1``: none)."""
        r = self.run
        g = np.full(self.p.team_size, -1, dtype=np.int64)
        for a in np.flatnonzero(r.task_of >= 0).tolist():
            task = r.tasks[int(r.task_of[a])]
            g[a] = task.errands[task.next_idx]
        return g

    def progress(self, t: int) -> None:
        """Errands reached at step ``t``; finished tasks free their agents."""
        r = self.run
        for a in np.flatnonzero(r.task_of >= 0).tolist():
            task = r.tasks[int(r.task_of[a])]
            if r.pos[a] != task.errands[task.next_idx]:
                continue
            task.next_idx += 1
            r.events.append([t, a, task.id, task.next_idx])
            self.prio[a] = 0.0
            self.event = True
            if task.next_idx == len(task.errands):
                task.done_at = t
                r.finished += 1
                r.task_of[a] = -1
                r.open_ids.remove(task.id)
                self.need_assign = True

    # ------------------------------------------------------------------ motion
    def step(self, t: int) -> None:
        """Simulate step ``t -> t + 1``."""
        r = self.run
        n = self.p.team_size
        self.reveal(t)
        if self.need_assign:
            self.assign()
        goals = self.goals()
        slot = self.tables.slots(goals)
        fixed = self.delays.step() if self.delays is not None else np.zeros(n, dtype=bool)
        if self.o.window > 1:
            self._step_window(t, goals, fixed)
            return
        self.prio[goals >= 0] += 1.0
        order = np.argsort(-(self.prio + self.rng.random(n) * 0.5), kind="stable").astype(np.int32)
        keys = self.rng.integers(0, 1 << 30, size=n)
        nxt = np.empty(n, dtype=np.int32)
        pibt_step(self.nbr, self.tables.table, slot, r.pos, r.ori, order, fixed, keys,
                  self.o.rotation, self.occ_now, self.occ_next, nxt)
        if self.o.rotation:
            act = np.empty(n, dtype=np.int32)
            rotation_actions(self.nbr, r.pos, r.ori, nxt, act, self.work)
            turn = (act == 1) | (act == 2)
            r.ori[act == 1] = (r.ori[act == 1] + 1) % 4
            r.ori[act == 2] = (r.ori[act == 2] + 3) % 4
            moved = nxt != r.pos
            r.cost += int(np.count_nonzero(moved | turn))
        else:
            act = np.full(n, 4, dtype=np.int32)
            for d in range(4):
                act[(nxt != r.pos) & (self.nbr[r.pos, d] == nxt)] = d
            r.cost += int(np.count_nonzero(act < 4))
        for a, x in enumerate(act.tolist()):
            r.actions[a].append(x)
        r.pos = nxt
        r.steps = t + 1
        self.progress(t + 1)


    def _step_window(self, t: int, goals: np.ndarray, delayed: np.ndarray) -> None:
        """Rolling horizon: a PIBT plan of ``window`` steps, re-planned every ``replan`` steps and
        on events (an errand reached, a task revealed, a delay starting), executed through its
        ADG (:mod:`agvplan.lifelong.adg`); with rotation an agent first turns toward its next
        cell, which holds it like a delay."""
        r = self.run
        n = self.p.team_size
        if self.need_assign_event or self.event or self.adg is None or self.since >= self.o.replan \
                or bool((delayed & ~self.was_delayed).any()) or self.adg.done():
            paths = pibt_rollout(self.tables, r.pos, goals, self.o.window, self.rng, stop_when_done=False)
            self.adg = AdgExecutor(paths, self.o.switchable)
            self.since = 0
            self.event = self.need_assign_event = False
        self.was_delayed = delayed.copy()
        act = np.full(n, 3 if self.o.rotation else 4, dtype=np.int32)
        held = delayed.copy()
        nxt = [self.adg.next_cell(a) for a in range(n)]
        if self.o.rotation:
            for a in range(n):
                if nxt[a] < 0 or delayed[a]:
                    continue
                d = int(np.flatnonzero(self.nbr[r.pos[a]] == nxt[a])[0])
                if d != r.ori[a]:
                    held[a] = True
                    act[a] = 1 if (d - r.ori[a]) % 4 != 3 else 2
                    r.ori[a] = (r.ori[a] + (1 if act[a] == 1 else 3)) % 4
        moved = self.adg.step(held)
        new = r.pos.copy()
        for a in moved:
            d = int(np.flatnonzero(self.nbr[r.pos[a]] == nxt[a])[0])
            act[a] = 0 if self.o.rotation else d
            new[a] = nxt[a]
        r.cost += int(np.count_nonzero(act != (3 if self.o.rotation else 4)))
        for a, x in enumerate(act.tolist()):
            r.actions[a].append(x)
        r.pos = new
        r.steps = t + 1
        self.since += 1
        self.progress(t + 1)


def run_lifelong(problem: LorrProblem, steps: int, opts: LifelongOptions | None = None,
                 on_step: Callable[[int], None] | None = None) -> LifelongRun:
    """Simulate ``steps`` unit steps of ``problem``; ``on_step(t)`` is called after each. On
    Ctrl-C the run stops after its last whole step and is returned with ``interrupted`` set."""
    if steps < 1:
        raise InputError(f"steps must be at least 1, got {steps}")
    eng = _Engine(problem, opts or LifelongOptions())
    try:
        for t in range(steps):
            eng.step(t)
            if on_step is not None:
                on_step(t + 1)
    except KeyboardInterrupt:
        eng.run.interrupted = True
        n = eng.run.steps
        eng.run.actions = [a[:n] for a in eng.run.actions]
        eng.run.events = [e for e in eng.run.events if e[0] <= n]
    if eng.delays is not None:
        eng.run.delay_intervals = eng.delays.intervals
    return eng.run
