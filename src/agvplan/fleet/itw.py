"""Fleet planning: the improved time window ITW (SPEC 8.3), prioritized SIPP and the
independent "before" picture (issue 5, points 2-3).

ITW, for every AGV in priority order: its spatial route from a registered global planner
(``FleetConfig.planner``: ``iaca-adpa+`` by default, the paper's ``iaca-adpa`` one name away;
SPEC 8.1); (1) the exact waiting adjustment on that fixed route
(:func:`~agvplan.fleet.sipp.chain_schedule`); (2) if that fails or waits more than ``W_max``
steps, a re-route: the cells whose reservations made it wait become temporary obstacles and
the planner replans (``reroute="detour"``) or full-grid SIPP plans (``reroute="sipp"``); the
feasible schedule with the earlier arrival is kept; (3) otherwise the AGV fails, and failed
AGVs may swap priority once with the AGV that blocks them. The chosen schedule is reserved
(goal window to infinity: the AGV parks).

Deviations from SPEC 8.3 (documented): when no detour exists, a waiting schedule longer than
``W_max`` is still accepted (it is conflict free), rather than reporting a failure; the detour
first avoids every parked AGV and, if that disconnects the map, only the parked cells met on the
routes tried (up to four planner calls). A failed AGV stays at its start (reserved for ever).

``conflicts_resolved`` counts, per AGV, the node / swap / crossing conflicts of its no-wait
timetable on its first route (ITW) or on a shortest route (SIPP) with the AGVs planned before
it, and adds them to ``by_wait`` (same route, waits only) or ``by_reroute``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any, cast

import numpy as np

from agvplan.errors import InputError
from agvplan.fleet.config import FleetConfig
from agvplan.fleet.instance import AgentSpec, FleetInstance, make_instance
from agvplan.fleet.reservations import INF, Reservations
from agvplan.fleet.schedule import AgentSchedule, FleetResult, find_conflicts
from agvplan.fleet.sipp import chain_schedule, sipp_route, step_distances
from agvplan.grid import GridMap
from agvplan.planners.base import get_planner, make_planner
from agvplan.result import Status

__all__ = ["PrioritizedPlanner", "warm_up"]

Cell = tuple[int, int]


# ------------------------------------------------------------------------------- helpers
def _timeline(grid: GridMap, cells: Sequence[int], arrivals: Sequence[int]) -> list[Cell]:
    """Timed path from visits: at ``cells[i]`` from ``arrivals[i]`` to ``arrivals[i+1]-1``;
    the AGV is at ``cells[0]`` from step 0."""
    path: list[Cell] = []
    for i, c in enumerate(cells):
        end = arrivals[i + 1] if i + 1 < len(cells) else arrivals[i] + 1
        xy = grid.cell(int(c))
        path.extend([xy] * (int(end) - len(path)))
    return path


def _descent(dist: np.ndarray, nbr: np.ndarray, start: int) -> list[int]:
    """A shortest route down the step-distance field (first improving direction)."""
    route = [start]
    c = start
    while dist[c] > 0:
        for d in range(8):
            v = nbr[c, d]
            if v >= 0 and dist[v] == dist[c] - 1:
                c = int(v)
                break
        route.append(c)
    return route


class _Router:
    """Spatial routes from a registered planner (one seed per call, drawn from the run's rng)."""

    def __init__(self, name: str, params: dict[str, Any], rng: np.random.Generator) -> None:
        get_planner(name)
        self.name = name
        self.planner = make_planner(name, **params)
        self.rng = rng

    def leg(self, grid: GridMap, a: Cell, b: Cell) -> list[Cell] | None:
        seed = int(self.rng.integers(0, 2**31 - 1))
        if a == b:
            return [a]
        result = self.planner.plan(grid, a, b, seed=seed, yardstick=False)
        if result.status != Status.SOLVED or not result.path:
            return None
        return [cast(Cell, tuple(c)) for c in result.path]

    def route(self, grid: GridMap, spec: AgentSpec) -> tuple[list[int], list[int]] | None:
        """Concatenated route over all goals as flat cells, and the index of each goal."""
        cells = [grid.index(*spec.start)]
        goal_idx: list[int] = []
        cur = spec.start
        for g in spec.goals:
            leg = self.leg(grid, cur, g)
            if leg is None:
                return None
            cells.extend(grid.index(*c) for c in leg[1:])
            goal_idx.append(len(cells) - 1)
            cur = g
        return cells, goal_idx


def _min_wait(n: int, goal_idx: list[int], services: list[int]) -> np.ndarray:
    mw = np.zeros(n, np.int64)
    for k, s in zip(goal_idx[:-1], services[:-1], strict=False):
        mw[k] += s
    return mw


def _naive_visits(cells: Sequence[int], mw: np.ndarray, release: int):
    """The no-wait timetable of a route (services only): (cells, t_in, t_out)."""
    n = len(cells)
    t_in = np.empty(n, np.int64)
    t_out = np.empty(n, np.int64)
    t = release
    for k in range(n):
        t_in[k] = 0 if k == 0 else t
        t_out[k] = t + mw[k]
        t = t_out[k] + 1
    t_out[-1] = INF
    return np.asarray(cells, np.int64), t_in, t_out


def _visits(cells: Sequence[int], arrivals: Sequence[int]):
    """Reservation windows of a timed route (the first from step 0, the last to infinity)."""
    cell_arr = np.asarray(cells, np.int64)
    arr = np.asarray(arrivals, np.int64)
    t_in = arr.copy()
    t_in[0] = 0
    t_out = np.empty_like(arr)
    t_out[:-1] = arr[1:] - 1
    t_out[-1] = INF
    # merge consecutive visits to the same cell (a goal reached twice in a row)
    keep = np.ones(len(cell_arr), bool)
    for i in range(1, len(cell_arr)):
        if cell_arr[i] == cell_arr[i - 1]:
            keep[i] = False
    if not keep.all():
        idx = np.nonzero(keep)[0]
        ends = np.append(idx[1:] - 1, len(cell_arr) - 1)
        return cell_arr[idx], t_in[idx], t_out[ends]
    return cell_arr, t_in, t_out


def _goal_arrivals(arrivals: Sequence[int], goal_idx: list[int]) -> list[int]:
    return [int(arrivals[k]) for k in goal_idx]


# ------------------------------------------------------------------------------- the planner
class PrioritizedPlanner:
    """ITW, prioritized SIPP and independent routes on one instance (see the module docstring).

    Parameters
    ----------
    inst : FleetInstance
    cfg : FleetConfig
        ``method`` must be ``itw``, ``sipp`` or ``independent``.
    planner_params : dict
        Parameters of ``cfg.planner``.
    deadline : float, optional
        ``time.perf_counter()`` value after which AGVs not yet planned are left unscheduled.
    stop_on_fail : bool
        Give up the pass at the first AGV that cannot be scheduled (the others stay unplanned).
    """

    def __init__(
        self,
        inst: FleetInstance,
        cfg: FleetConfig,
        planner_params: dict[str, Any] | None = None,
        *,
        deadline: float | None = None,
        stop_on_fail: bool = False,
    ) -> None:
        if cfg.method not in ("itw", "sipp", "independent"):
            raise InputError(f"{cfg.method!r} is not a prioritized method")
        self.inst = inst
        self.grid = inst.grid
        self.nbr = self.grid.neighbor_table()
        self.method = cfg.method
        self.reroute = cfg.reroute
        self.margin = int(cfg.margin)
        self.order = cfg.order
        g = self.grid
        self.w_max = 2 * max(g.width, g.height) if cfg.w_max is None else int(cfg.w_max)
        self.priority_swap = cfg.priority_swap
        self.reserve_starts = bool(cfg.reserve_starts)
        self.restarts = int(cfg.restarts)
        self.deadline = deadline
        self.stop_on_fail = stop_on_fail
        self.rng = np.random.default_rng(cfg.seed)
        router = _Router(cfg.planner, dict(planner_params or {}), self.rng)  # validates them
        self.router = router if cfg.method in ("itw", "independent") else None
        self._dist_cache: dict[int, np.ndarray] = {}

    def out_of_time(self) -> bool:
        """Whether the deadline has passed."""
        return self.deadline is not None and time.perf_counter() > self.deadline

    # -- distances (exact step counts; also the SoC lower bound)
    def dist(self, goal: int) -> np.ndarray:
        if goal not in self._dist_cache:
            self._dist_cache[goal] = step_distances(self.grid, self.grid.cell(goal))
        return self._dist_cache[goal]

    def lower_bound(self, spec: AgentSpec) -> int:
        g = self.grid
        total = spec.release
        cur = g.index(*spec.start)
        for goal in spec.goals:
            d = int(self.dist(g.index(*goal))[cur])
            if d < 0:
                return -1
            total += d
            cur = g.index(*goal)
        return total + sum(spec.services[:-1])

    # -- SIPP over all legs
    def sipp_agent(self, res: Reservations, spec: AgentSpec):
        """SIPP leg by leg: (flat cells, their arrivals, the arrival time at every goal)."""
        g = self.grid
        goals = [g.index(*q) for q in spec.goals]
        return sipp_route(res, g.index(*spec.start), goals, spec.services, spec.release,
                          [self.dist(q) for q in goals])

    def shortest_route(self, spec: AgentSpec) -> tuple[list[int], list[int]]:
        g = self.grid
        cells = [g.index(*spec.start)]
        goal_idx = []
        for goal in spec.goals:
            gi = g.index(*goal)
            cells.extend(_descent(self.dist(gi), self.nbr, cells[-1])[1:])
            goal_idx.append(len(cells) - 1)
        return cells, goal_idx

    def blockers_on(self, res: Reservations, cells: Sequence[int], me: int) -> list[int]:
        """AGVs in the way: the last one through the goal, then owners of parked windows on
        ``cells`` in route order."""
        out = []
        goal = int(cells[-1])
        n = int(res.wc[goal])
        if n and res.wa[goal, n - 1] != me:
            out.append(int(res.wa[goal, n - 1]))
        for c in cells:
            b = res.parked_owner(int(c))
            if b >= 0 and b != me and b not in out:
                out.append(b)
        return out

    # -- one pass of prioritized planning
    def run(self, order: list[int], routes) -> tuple[list[AgentSchedule], dict[str, int], dict]:
        g = self.grid
        agents = self.inst.agents
        res = Reservations(g, self.margin)
        if self.reserve_starts:  # SPEC 8.3: every start reserved until its AGV is planned
            for i, a in enumerate(agents):
                res.add(i, np.array([g.index(*a.start)]), np.array([0]), np.array([INF]))
        out: list[AgentSchedule | None] = [None] * len(agents)
        stats = {"node": 0, "swap": 0, "crossing": 0, "by_wait": 0, "by_reroute": 0}
        blockers: dict[int, int] = {}
        given_up = False
        for i in order:
            spec = agents[i]
            res.remove_cells(i, np.array([g.index(*spec.start)]))  # its reserved start, if any
            sched = AgentSchedule(spec)
            if given_up or self.out_of_time():
                res.add(i, np.array([g.index(*spec.start)]), np.array([0]), np.array([INF]))
                out[i] = sched  # left unscheduled (status "failed")
                continue
            chosen = None  # (cells, arrivals, arrival at each goal, how)
            base_cells: list[int] | None
            base_goals: list[int] | None
            if self.method == "sipp":
                base_cells, base_goals = self.shortest_route(spec)
            else:
                base_cells, base_goals = routes[i] if routes[i] is not None else (None, None)
            naive = None
            if base_cells is not None:
                assert base_goals is not None  # set together with base_cells
                mw = _min_wait(len(base_cells), base_goals, spec.services)
                naive = res.conflicts(*_naive_visits(base_cells, mw, spec.release))
            if self.method == "sipp":
                got = self.sipp_agent(res, spec)
                if got is not None:
                    cells, arr, gtimes = got
                    assert base_cells is not None  # the shortest route, set above for "sipp"
                    moves = sum(1 for k in range(1, len(cells)) if cells[k] != cells[k - 1])
                    how = "wait" if moves == len(base_cells) - 1 else "reroute"
                    if how == "wait" and arr[-1] == self.lower_bound(spec):
                        how = "direct"
                    chosen = (cells, arr, gtimes, how)
            elif base_cells is not None:
                chosen = self.itw_agent(res, i, spec, base_cells, base_goals, mw)
            if chosen is None:
                sched.status = Status.FAILED  # it stays where it is: its start, for ever
                res.add(i, np.array([g.index(*spec.start)]), np.array([0]), np.array([INF]))
                route = base_cells if base_cells is not None else self.shortest_route(spec)[0]
                b = self.blockers_on(res, route, i)
                if b:
                    blockers[i] = b[0]
                given_up = self.stop_on_fail
            else:
                cells, arr, gtimes, how = chosen
                res.add(i, *_visits(cells, arr))
                sched.path = _timeline(g, cells, arr)
                sched.arrivals = [int(v) for v in gtimes]
                sched.status = Status.SOLVED
                sched.how = how
                if naive is not None and how != "direct":
                    n_conf = sum(naive.values())
                    for k, v in naive.items():
                        stats[k] += v
                    stats["by_wait" if how == "wait" else "by_reroute"] += n_conf
            out[i] = sched
        return [s for s in out if s is not None], stats, blockers

    def itw_agent(self, res, i, spec, cells, goal_idx, mw):
        """Steps (1)-(2) of ITW for one AGV; ``None`` if it fails."""
        g = self.grid
        arr = chain_schedule(res, np.array(cells), mw, t_from=0, t0=spec.release)
        budget = len(cells) - 1 + int(mw.sum()) + spec.release
        cand_wait = None
        if arr is not None:
            wait = int(arr[-1]) - budget
            how = "direct" if wait == 0 else "wait"
            cand_wait = (cells, arr.tolist(), _goal_arrivals(arr, goal_idx), how)
            if wait <= self.w_max:
                return cand_wait
        # (2) wait versus detour
        if self.reroute == "sipp":
            got = self.sipp_agent(res, spec)
            cand_det = None if got is None else (*got, "reroute")
        else:
            keep = {g.index(*spec.start), *(g.index(*q) for q in spec.goals)}
            waited: set[int] = set()
            if arr is not None:
                for k in range(len(cells) - 1):
                    if arr[k + 1] - arr[k] - 1 > mw[k]:
                        waited.add(int(cells[k + 1]))
            # every cell where another AGV is parked (or waits for its turn at its start)
            parked_cells = np.nonzero((res.we >= INF).any(axis=1))[0]
            parked = {int(c) for c in parked_cells if res.parked_owner(int(c)) != i}
            cand_det = None
            # first around every parked AGV; if that disconnects the map, block only the parked
            # cells met on the routes tried so far (they may be passable before parking time)
            attempts = [(parked | waited) - keep]
            on_route = ({int(c) for c in cells} & parked) | waited
            for _ in range(4):
                blocked = attempts.pop(0) if attempts else on_route - keep
                if not blocked:
                    break
                detour_grid = g.with_blocked([g.cell(c) for c in blocked])
                r = self.router.route(detour_grid, spec)
                if r is None:
                    if on_route - keep == blocked:
                        break
                    continue
                dcells, dgoals = r
                dmw = _min_wait(len(dcells), dgoals, spec.services)
                darr = chain_schedule(res, np.array(dcells), dmw, t_from=0, t0=spec.release)
                if darr is not None:
                    cand_det = (dcells, darr.tolist(), _goal_arrivals(darr, dgoals), "reroute")
                    break
                grown = on_route | ({int(c) for c in dcells} & parked)
                if grown == on_route and blocked == on_route - keep:
                    break
                on_route = grown
        if cand_det is not None and (cand_wait is None or cand_det[1][-1] < cand_wait[1][-1]):
            return cand_det
        return cand_wait

    def independent(self, routes) -> list[AgentSchedule]:
        out = []
        for spec, r in zip(self.inst.agents, routes, strict=False):
            s = AgentSchedule(spec, how="independent")
            if r is not None:
                cells, gidx = r
                mw = _min_wait(len(cells), gidx, spec.services)
                c, t_in, _ = _naive_visits(cells, mw, spec.release)
                arr = t_in.copy()
                arr[0] = spec.release
                s.path = _timeline(self.grid, c, arr)
                s.arrivals = _goal_arrivals(arr, gidx)
                s.status = Status.SOLVED
            out.append(s)
        return out

    def order_of(self, routes) -> list[int]:
        agents = self.inst.agents
        n = len(agents)
        if routes is not None:
            length = [len(r[0]) if r is not None else 0 for r in routes]
        else:
            length = [self.lower_bound(a) for a in agents]
        if self.order == "given":
            return list(range(n))
        if self.order == "longest":
            return sorted(range(n), key=lambda i: (-length[i], agents[i].release, i))
        if self.order == "shortest":
            return sorted(range(n), key=lambda i: (length[i], agents[i].release, i))
        return sorted(range(n), key=lambda i: (agents[i].release, -length[i], i))

    def solve(self) -> FleetResult:
        t0 = time.perf_counter()
        agents = self.inst.agents
        lbs = [self.lower_bound(a) for a in agents]
        for a, lb in zip(agents, lbs, strict=False):
            if lb < 0:
                raise InputError(f"AGV {a.id}: a goal is unreachable from its start")
        routes = None
        if self.router is not None:
            routes = [None if self.out_of_time() else self.router.route(self.grid, a)
                      for a in agents]
        if self.method == "independent":
            scheds = self.independent(routes)
            res = FleetResult(self.inst, self.method, scheds, lbs)
            res.conflicts = find_conflicts([s.path for s in scheds], self.margin)
            res.conflicts_resolved = {"node": 0, "swap": 0, "crossing": 0, "by_wait": 0,
                                      "by_reroute": 0}
            res.planning_time_s = time.perf_counter() - t0
            return res
        def key(sc):
            return (sum(a.solved for a in sc), -sum(a.cost for a in sc if a.solved))

        order = self.order_of(routes)
        scheds, stats, blockers = self.run(order, routes)
        swapped = False
        if blockers and self.priority_swap and not self.stop_on_fail and not self.out_of_time():
            new = list(order)
            for a, b in blockers.items():
                new.remove(a)
                new.insert(new.index(b), a)
            s2, st2, _ = self.run(new, routes)
            if key(s2) > key(scheds):
                scheds, stats, swapped = s2, st2, True
        for _ in range(self.restarts):  # random priority orders, keep the best plan
            if self.out_of_time():
                break
            perm = [int(i) for i in self.rng.permutation(len(agents))]
            s2, st2, _ = self.run(perm, routes)
            if key(s2) > key(scheds):
                scheds, stats = s2, st2
        res = FleetResult(self.inst, self.method, scheds, lbs,
                          failed_on_map=self.reserve_starts)
        res.conflicts_resolved = stats
        res.planning_time_s = time.perf_counter() - t0
        res.extra = {"priority_swapped": swapped}
        return res


_WARM = False


def warm_up() -> None:
    """Load (or compile) the SIPP and reservation kernels once per process, so that
    ``planning_time_s`` is planning time."""
    global _WARM
    if _WARM:
        return
    _WARM = True
    tiny = GridMap(np.zeros((3, 3), dtype=bool), "warm-up", connectivity=4)
    agents = [AgentSpec(id="a", start=(0, 0), goals=[(2, 0)]),
              AgentSpec(id="b", start=(2, 0), goals=[(0, 0)])]
    inst = make_instance(tiny, agents, "warm-up")
    for method in ("sipp", "itw"):
        cfg = FleetConfig(method=method, planner="iaca-adpa", reroute="sipp",
                          priority_swap=False)
        PrioritizedPlanner(inst, cfg, {"ants": 2, "iterations": 2}).solve()
