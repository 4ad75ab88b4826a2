"""The complete fleet methods: ``pibt``, ``lacam`` and the default ``auto``.

``auto`` finds a first plan by the fastest route that schedules every AGV: prioritized SIPP,
shortest route first, when it succeeds at once (it stops at its first failure and may use at
most a quarter of the time limit), otherwise LaCAM* (complete: with no plan it ends with
``no_solution``); then it refines that plan by LNS (:mod:`agvplan.fleet.lns`) until the time
limit. On AGVs with several goals, release or service times, or with a safety margin, ``auto``
plans by prioritized SIPP; when that leaves AGVs unscheduled (and the margin is 0) by PIBT goal
after goal (:mod:`agvplan.fleet.goalwise`: held at the start until the release time and at each
goal for its service); then it tries random priority orders until the limit (not complete:
LaCAM* serves one goal per AGV here). ``lacam`` is LaCAM* alone (anytime: it improves
its own plan until the limit; once its search space is exhausted it returns the exact
sum-of-costs optimum); ``pibt`` is PIBT alone.

The metrics add ``first_solution_s``, ``method_used`` (the stage that found the first plan) and
``refinement``: ``[time_s, sum_of_costs]`` at the first plan and at every improvement. An
interruption (Ctrl-C) during LaCAM* or the refinement ends the run with status ``interrupted``
and the best plan found so far.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from agvplan.errors import InputError
from agvplan.fleet.config import FleetConfig
from agvplan.fleet.goalwise import goalwise_pibt
from agvplan.fleet.instance import FleetInstance
from agvplan.fleet.itw import PrioritizedPlanner
from agvplan.fleet.lacam import LacamSearch
from agvplan.fleet.lns import LnsRefiner, path_cost
from agvplan.fleet.pibt import distance_table, pibt_solve
from agvplan.fleet.schedule import AgentSchedule, FleetResult
from agvplan.result import Status

__all__ = ["solve_complete", "warm_up_complete"]

#: Called with (elapsed seconds, time limit, best sum of costs or None) during a run.
Progress = Callable[[float, float, int | None], None]


class _Run:
    """One run of a complete method: the clock, the instance arrays and the refinement log."""

    def __init__(self, inst: FleetInstance, cfg: FleetConfig, progress: Progress | None) -> None:
        self.t0 = time.perf_counter()
        self.inst = inst
        self.cfg = cfg
        self.deadline = self.t0 + cfg.time_limit
        g = inst.grid
        for a in inst.agents:
            if len(a.goals) > 1 or a.release or any(a.services):
                raise InputError(f"method {cfg.method!r} plans one goal per AGV without release "
                                 f"or service times (AGV {a.id} has more); use sipp or itw")
        if cfg.margin:
            raise InputError(f"method {cfg.method!r} needs margin 0, got {cfg.margin}")
        self.starts = np.array([g.index(*a.start) for a in inst.agents], np.int64)
        self.goals = np.array([g.index(*a.goal) for a in inst.agents], np.int64)
        self.dist = distance_table(g, self.goals)
        self.lbs = [int(v) for v in self.dist[np.arange(len(self.starts)), self.starts]]
        for a, lb in zip(inst.agents, self.lbs, strict=True):
            if lb < 0:
                raise InputError(f"AGV {a.id}: its goal is unreachable from its start")
        self.rng = np.random.default_rng(cfg.seed)
        self.progress = progress
        self.log: list[list[float]] = []
        self.first_s: float | None = None
        self.used = ""

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def record(self, soc: int) -> None:
        t = self.elapsed()
        if self.first_s is None:
            self.first_s = t
        self.log.append([round(t, 4), int(soc)])
        self.tick(soc)

    def tick(self, soc: int | None = None) -> None:
        if self.progress is not None:
            self.progress(self.elapsed(), self.cfg.time_limit, soc)

    def result(self, paths: list[np.ndarray] | None, status: Status) -> FleetResult:
        g = self.inst.grid
        scheds = []
        for i, spec in enumerate(self.inst.agents):
            s = AgentSchedule(spec, how=self.used)
            if paths is not None:
                p = paths[i][: path_cost(paths[i], int(self.goals[i])) + 1]
                s.path = list(zip((p % g.width).tolist(), (p // g.width).tolist(), strict=True))
                s.arrivals = [len(p) - 1]
                s.status = Status.SOLVED
            scheds.append(s)
        res = FleetResult(self.inst, self.cfg.method, scheds, self.lbs, failed_on_map=False)
        res.conflicts_resolved = {"node": 0, "swap": 0, "crossing": 0, "by_wait": 0,
                                  "by_reroute": 0}
        res.planning_time_s = self.elapsed()
        res.outcome = status
        res.extra = {
            "first_solution_s": None if self.first_s is None else round(self.first_s, 6),
            "method_used": self.used or None,
            "refinement": self.log,
        }
        return res


def _columns(configs: np.ndarray) -> list[np.ndarray]:
    return [np.ascontiguousarray(configs[:, i]) for i in range(configs.shape[1])]


def _sipp_first(run: _Run) -> list[np.ndarray] | None:
    """Prioritized SIPP, shortest first, given up at its first failure."""
    cfg = run.cfg.model_copy(update={"method": "sipp", "order": "shortest",
                                     "reserve_starts": False, "priority_swap": False,
                                     "restarts": 0})
    limit = min(run.deadline, run.t0 + run.cfg.time_limit / 4)
    res = PrioritizedPlanner(run.inst, cfg, deadline=limit, stop_on_fail=True).solve()
    if not all(a.solved for a in res.agents):
        return None
    g = run.inst.grid
    return [np.array([g.index(*c) for c in a.path], np.int64) for a in res.agents]


def _soc(run: _Run, paths: list[np.ndarray]) -> int:
    return sum(path_cost(p, int(q)) for p, q in zip(paths, run.goals, strict=True))


def _lacam(run: _Run, anytime: bool) -> tuple[list[np.ndarray] | None, Status]:
    """LaCAM* until its first plan (``anytime``: on until the deadline or exhaustion, then the
    exact optimum on the explored graph when it is small)."""
    search = LacamSearch(run.inst.grid, run.starts, run.goals, run.rng, dist=run.dist)
    budget = 16
    paths: list[np.ndarray] | None = None
    best = 1 << 60
    while True:
        t = time.perf_counter()
        if t >= run.deadline:
            return paths, Status.SOLVED if paths is not None else Status.TIMEOUT
        try:
            code = search.run(budget)
        except KeyboardInterrupt:
            return paths, Status.INTERRUPTED
        dt = time.perf_counter() - t
        budget = int(min(max(budget * (2 if dt < 0.01 else 1), 1), 1 << 16))
        if code in ("found", "improved"):
            cand = _columns(search.plan())
            if _soc(run, cand) < best:
                paths, best = cand, _soc(run, cand)
                search.set_bound(best)
                run.record(best)
            if not anytime:
                return paths, Status.SOLVED
        elif code in ("exhausted", "memory"):
            if paths is None:
                status = Status.NO_SOLUTION if code == "exhausted" else Status.FAILED
                return None, status
            exact = search.exact_plan() if code == "exhausted" else None
            if exact is not None and _soc(run, _columns(exact)) < best:
                paths = _columns(exact)
                run.record(_soc(run, paths))
            return paths, Status.SOLVED
        else:
            run.tick()


def _simple(inst: FleetInstance, cfg: FleetConfig) -> bool:
    """Whether PIBT and LaCAM* apply: one goal per AGV, no release or service time, margin 0."""
    return cfg.margin == 0 and all(
        len(a.goals) == 1 and not a.release and not any(a.services) for a in inst.agents)


def _key(r: FleetResult) -> tuple[int, int]:
    """Scheduled AGVs, then minus the sum of costs: larger is better."""
    done = [a for a in r.agents if a.solved]
    return len(done), -sum(a.cost for a in done)


def _goalwise(inst: FleetInstance, cfg: FleetConfig, base: FleetResult) -> FleetResult | None:
    """The goal-after-goal PIBT rollout (:mod:`agvplan.fleet.goalwise`) as a fleet result with
    ``base``'s lower bounds, or None when some AGV does not finish (or ``cfg.margin`` > 0)."""
    if cfg.margin:
        return None
    g = inst.grid
    limit = 8 * (g.width + g.height) + 4 * len(inst.agents) + max(
        (a.release + sum(a.services) + 4 * (g.width + g.height) * len(a.goals)
         for a in inst.agents), default=0)
    paths, arrivals, ok = goalwise_pibt(inst, np.random.default_rng(cfg.seed), limit)
    if not ok:
        return None
    scheds = [AgentSchedule(spec, path=p, arrivals=arr, status=Status.SOLVED, how="pibt")
              for spec, p, arr in zip(inst.agents, paths, arrivals, strict=True)]
    res = FleetResult(inst, "auto", scheds, list(base.lower_bounds))
    res.conflicts_resolved = {k: 0 for k in base.conflicts_resolved}
    return res


def _prioritized_fallback(inst: FleetInstance, cfg: FleetConfig) -> FleetResult:
    """``auto`` on AGVs with several goals, release or service times: prioritized SIPP in
    ``cfg.order``; when it leaves AGVs unscheduled, the goal-after-goal PIBT rollout; then
    passes in random priority orders until the time limit (the plan that schedules the most
    AGVs, then the cheapest, is kept)."""
    t0 = time.perf_counter()
    deadline = t0 + cfg.time_limit
    update: dict = {"method": "sipp", "restarts": 0}
    if "reserve_starts" not in cfg.model_fields_set:
        update["reserve_starts"] = False  # others may pass a start once its AGV can have left
    sipp = cfg.model_copy(update=update)
    res = PrioritizedPlanner(inst, sipp, deadline=deadline).solve()
    used = "sipp"
    if not res.solved:
        roll = _goalwise(inst, cfg, res)
        if roll is not None:
            res, used = roll, "pibt"
    first = time.perf_counter() - t0 if res.solved else None
    log = [[round(first, 4), -_key(res)[1]]] if first is not None else []
    if cfg.refine and time.perf_counter() < deadline:
        more = sipp.model_copy(update={"restarts": 1_000_000, "seed": cfg.seed + 1})
        res2 = PrioritizedPlanner(inst, more, deadline=deadline).solve()
        if _key(res2) > _key(res):
            res, used = res2, "sipp" if first is None else used
            if res.solved:
                t = time.perf_counter() - t0
                first = t if first is None else first
                log.append([round(t, 4), -_key(res)[1]])
    res.method = "auto"
    res.planning_time_s = time.perf_counter() - t0
    res.extra.update({"first_solution_s": None if first is None else round(first, 6),
                      "method_used": used, "refinement": log})
    return res


def solve_complete(inst: FleetInstance, cfg: FleetConfig,
                   progress: Progress | None = None) -> FleetResult:
    """Plan with ``cfg.method`` in ``("auto", "pibt", "lacam")`` (see the module docstring).

    ``auto`` on AGVs with several goals, release or service times (which the one-shot PIBT
    and LaCAM* do not model) or with a margin plans by prioritized SIPP in ``cfg.order`` and, when that
    leaves AGVs unscheduled, by PIBT goal after goal (:mod:`agvplan.fleet.goalwise`)."""
    if cfg.method == "auto" and not _simple(inst, cfg):
        return _prioritized_fallback(inst, cfg)
    run = _Run(inst, cfg, progress)
    paths: list[np.ndarray] | None = None
    status = Status.SOLVED
    if cfg.method == "pibt":
        configs, ok = pibt_solve(inst.grid, run.starts, run.goals, run.rng, dist=run.dist)
        if not ok:
            return run.result(None, Status.FAILED)
        run.used = "pibt"
        paths = _columns(configs)
        run.record(_soc(run, paths))
        return run.result(paths, status)
    if cfg.method == "auto":
        paths = _sipp_first(run)
        if paths is not None:
            run.used = "sipp"
            run.record(sum(len(p) - 1 for p in paths))
    if paths is None:
        run.used = "lacam"
        paths, status = _lacam(run, anytime=cfg.method == "lacam")
    if paths is None or cfg.method == "lacam" or not cfg.refine:
        return run.result(paths, status)
    lns = LnsRefiner(inst.grid, run.starts, run.goals, run.dist, paths, run.rng,
                     size=cfg.lns_size)
    if lns.sum_of_costs < run.log[-1][1]:
        run.record(lns.sum_of_costs)
    status = Status.SOLVED
    try:
        lns.run(run.deadline, run.record)
    except KeyboardInterrupt:  # the accepted plan is always consistent: keep it
        status = Status.INTERRUPTED
    return run.result(lns.paths, status)


_WARM = False


def warm_up_complete() -> None:
    """Load (or compile) the PIBT, LaCAM* and LNS kernels once per process, so that
    ``planning_time_s`` and ``first_solution_s`` are planning time."""
    global _WARM
    if _WARM:
        return
    _WARM = True
    from agvplan.fleet.instance import AgentSpec, make_instance
    from agvplan.grid import GridMap

    tiny = GridMap(np.zeros((3, 3), dtype=bool), "warm-up", connectivity=4)
    inst = make_instance(tiny, [AgentSpec(id="a", start=(0, 0), goals=[(2, 0)]),
                                AgentSpec(id="b", start=(2, 0), goals=[(0, 0)])])
    for method in ("lacam", "pibt"):
        solve_complete(inst, FleetConfig(method=method, time_limit=1.0))
    run = _Run(inst, FleetConfig(time_limit=1.0), None)
    paths = _lacam(run, anytime=False)[0]
    if paths is not None:
        lns = LnsRefiner(tiny, run.starts, run.goals, run.dist, paths, run.rng, size=2)
        lns.step("random")
