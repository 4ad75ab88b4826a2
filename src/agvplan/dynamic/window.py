"""The scroll window (SPEC 7.1-7.3): sense, estimate, predict, detect, classify and act.

Each step the AGV senses the dynamic obstacles within Chebyshev distance ``R`` (the window),
estimates each one's velocity from two successive sightings (first sighting: unknown, treated as
0 for prediction and as "may step to any neighbour" for the very next step), predicts its cells
for ``h = 1..H`` at constant velocity (stopping in front of static obstacles and the border, as
obstacles do), predicts its own cells along the current plan and looks for the first conflict
(vertex, swap, diagonal crossing; SPEC 7.2). The conflict is classified (side, head-on, following,
stationary) and answered by the fall-back chain of SPEC 7.3: wait on a side collision; PSO local
re-plan to the collision cell on a head-on one; block-and-bypass; global re-plan; wait; step aside
to a safe neighbour. Every decision other than "continue" is logged as an event.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agvplan.conflicts import move_conflict
from agvplan.dynamic.config import WindowConfig
from agvplan.dynamic.obstacles import constant_velocity_track
from agvplan.dynamic.safety import SIGHTING_HOLD, FieldObstacle, can_escape, move_risk, reach
from agvplan.grid import GridMap
from agvplan.options import build_options
from agvplan.planners.pso import SwarmPlanner

__all__ = [
    "EVENT_KINDS",
    "FIELD_EVENT_KINDS",
    "Decision",
    "Estimate",
    "ScrollWindow",
    "classify",
    "edge_conflict",
    "first_conflict",
    "in_window",
]

Cell = tuple[int, int]

#: Event kinds of the decision log (issue 4, item 6).
EVENT_KINDS = ("wait", "side_wait", "local_replan", "block_bypass", "global_replan", "step_aside",
               "field_wait", "field_step")
#: The event kinds of the protective field (issue 12): a stay or a step instead of the plan.
FIELD_EVENT_KINDS = ("field_wait", "field_step")


def in_window(center: Cell, cell: Cell, radius: int) -> bool:
    """Whether ``cell`` is within Chebyshev distance ``radius`` of ``center`` (SPEC 7.1)."""
    return max(abs(cell[0] - center[0]), abs(cell[1] - center[1])) <= radius


#: Conflict of the AGV move ``a0 -> a1`` with an obstacle move ``o0 -> o1`` (SPEC 7.2):
#: ``"vertex"``, ``"swap"``, ``"crossing"`` or ``None`` (:func:`agvplan.conflicts.move_conflict`).
edge_conflict = move_conflict


@dataclass
class Estimate:
    """What the window knows about one sensed obstacle."""

    id: str
    cell: Cell
    velocity: Cell
    known: bool  # velocity estimated from two successive sightings
    track: list[Cell]  # predicted cells at h = 0..n (h = 0: now)


def _angle(u: Cell, v: Cell) -> float:
    nu = math.hypot(*u)
    nv = math.hypot(*v)
    c = (u[0] * v[0] + u[1] * v[1]) / (nu * nv)
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def classify(u: Cell, v: Cell, rel: Cell, known: bool = True) -> str:
    """Class of a predicted conflict (SPEC 7.3).

    Parameters
    ----------
    u : (dx, dy)
        AGV heading at the conflict.
    v : (dx, dy)
        Estimated obstacle velocity.
    rel : (dx, dy)
        Obstacle position minus AGV position now.
    known : bool
        Whether ``v`` is an estimate (False on the first sighting).

    Returns
    -------
    ``"stationary"`` (v = 0 or unknown), ``"head_on"`` (theta >= 135 deg, or the AGV is not
    moving), ``"side"`` (45 < theta < 135), ``"following_ahead"`` / ``"following_behind"``
    (theta <= 45, obstacle ahead of / behind the AGV).
    """
    if not known or v == (0, 0):
        return "stationary"
    if u == (0, 0):
        return "head_on"
    theta = _angle(u, v)
    if theta >= 135.0 - 1e-9:
        return "head_on"
    if theta > 45.0 + 1e-9:
        return "side"
    return "following_ahead" if rel[0] * u[0] + rel[1] * u[1] > 0 else "following_behind"


def _at(track: Sequence[Cell | None], h: int) -> Cell | None:
    return track[h] if h < len(track) else track[-1]


def first_conflict(
    route: Sequence[Cell], estimates: Sequence[Estimate], horizon: int, cautious: bool = True
) -> tuple[int, Estimate, str] | None:
    """The first predicted conflict along ``route`` within ``horizon`` steps (SPEC 7.2).

    ``route[0]`` is the AGV now and ``route[h]`` its cell at ``t + h``. With ``cautious``, an
    obstacle without a velocity estimate conflicts at ``h = 1`` with every cell next to it.
    Returns ``(h, estimate, kind)`` or ``None``.
    """
    for h in range(1, min(horizon, len(route) - 1) + 1):
        a0, a1 = route[h - 1], route[h]
        for e in estimates:
            if h == 1 and cautious and not e.known:
                if in_window(e.cell, a1, 1):
                    return h, e, "unknown"
                continue
            kind = edge_conflict(a0, a1, _at(e.track, h - 1), _at(e.track, h))
            if kind is not None:
                return h, e, kind
    return None


@dataclass
class Decision:
    """The outcome of one window step."""

    next_cell: Cell
    route: list[Cell]  # the plan from next_cell on (route[0] == next_cell)
    label: str  # "continue" or one of EVENT_KINDS
    events: list[dict] = field(default_factory=list)
    used_pso: bool = False
    replanned: bool = False


GlobalReplan = Callable[[Cell, set[Cell]], "list[Cell] | None"]


class ScrollWindow:
    """The AGV's local controller (SPEC 7.1-7.3).

    Parameters
    ----------
    grid : GridMap
        Static map and move model.
    goal : (x, y)
    config : WindowConfig, optional
        Radius R, horizon H, side-wait limit, PSO parameters, ``cautious``, ``defer_unknown``,
        ``pass_first``, ``safety_field`` and ``safety_memory`` (see
        :class:`~agvplan.dynamic.config.WindowConfig`); ``**options`` override single fields
        (``radius=4``). With ``safety_field`` (default) the AGV keeps a protective field around
        moving obstacles (issue 12; :mod:`.safety`); ``False`` is the paper's literal window.
    replan : callable ``(cell, blocked) -> path or None``
        Global re-planner from ``cell`` to the goal on the map with ``blocked`` cells added.
    rng : numpy.random.Generator
    """

    def __init__(
        self,
        grid: GridMap,
        goal: Cell,
        config: WindowConfig | None = None,
        *,
        replan: GlobalReplan | None = None,
        rng: np.random.Generator | None = None,
        **options: Any,
    ) -> None:
        cfg = build_options(WindowConfig, "window", config, options)
        self.config = cfg
        self.grid = grid
        self.goal = goal
        self.radius = cfg.radius
        self.horizon = cfg.resolved_horizon
        self.side_wait_limit = cfg.resolved_side_wait_limit
        self.swarm = SwarmPlanner(cfg.pso)
        self.cautious = cfg.cautious
        self.defer_unknown = cfg.defer_unknown
        self.pass_first = cfg.pass_first
        self.safety_field = cfg.safety_field
        self.safety_memory = cfg.resolved_safety_memory
        self._moved: dict[str, int] = {}  # obstacle id -> last step it was seen moving
        self._sighted: dict[str, int] = {}  # obstacle id -> step of its (re)sighting
        self._move_cache: dict[Cell, list[Cell]] = {}
        self._reach_cache: dict[Cell, tuple[Cell, ...]] = {}
        self.replan = replan
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self._last: dict[str, tuple[int, Cell]] = {}
        self._temp: dict[Cell, tuple[int, str]] = {}  # blocked cell -> (expiry, obstacle id)
        self._side_waits = 0
        self.sense_cache: list[Estimate] = []  # the last step's estimates (for recording)
        # predicted tracks long enough for any decoded local path (SPEC 7.4: beyond H at const v)
        m = self.swarm.params.waypoints
        self.track_len = (m + 1) * (4 * self.radius + 2) + 2

    # ------------------------------------------------------------------ sensing and prediction
    def sense(self, t: int, agv: Cell, positions: dict[str, Cell | None]) -> list[Estimate]:
        """Observe the obstacles inside the window and predict their tracks (SPEC 7.1)."""
        out = []
        for oid, cell in positions.items():
            if cell is None or not in_window(agv, cell, self.radius):
                continue
            prev = self._last.get(oid)
            if prev is not None and prev[0] == t - 1:
                v = (cell[0] - prev[1][0], cell[1] - prev[1][1])
                known = True
                if v != (0, 0):
                    self._moved[oid] = t
            else:
                v, known = (0, 0), False
                self._sighted[oid] = t
            self._last[oid] = (t, cell)
            track = constant_velocity_track(self.grid, cell, v, self.track_len)
            out.append(Estimate(oid, cell, v, known, track))
        self.sense_cache = out
        return out

    def bounds(self, agv: Cell) -> tuple[int, int, int, int]:
        """The window as inclusive ``(x_lo, x_hi, y_lo, y_hi)`` clipped to the map."""
        r = self.radius
        return (max(0, agv[0] - r), min(self.grid.width - 1, agv[0] + r),
                max(0, agv[1] - r), min(self.grid.height - 1, agv[1] + r))

    # ------------------------------------------------------------------ safety
    def _survival(self, agv: Cell, est: Sequence[Estimate],
                  horizon: int | None = None) -> dict[Cell, int]:
        """For each first move ``agv -> c`` (wait included) that is conflict-free at ``h = 1``,
        the number of steps (up to ``horizon``, default H) the AGV can then stay conflict-free
        (space-time DP over the cells within ``min(horizon, R)`` of the AGV)."""
        H = max(1, self.horizon if horizon is None else horizon)
        g = self.grid
        x0, y0 = agv
        r = min(H, max(1, self.radius))
        region = [(x, y) for x in range(x0 - r, x0 + r + 1) for y in range(y0 - r, y0 + r + 1)
                  if g.is_free(x, y)]
        moves = {c: self._moves(c) for c in region}

        def vertex_ok(c: Cell, h: int) -> bool:
            return all(_at(e.track, h) != c for e in est)

        def edge_ok(c0: Cell, c1: Cell, h: int) -> bool:
            for e in est:
                if h == 1 and self.cautious and not e.known:
                    if in_window(e.cell, c1, 1):
                        return False
                    continue
                if edge_conflict(c0, c1, _at(e.track, h - 1), _at(e.track, h)) is not None:
                    return False
            return True

        surv = {c: (H if vertex_ok(c, H) else H - 1) for c in region}
        for h in range(H - 1, 0, -1):
            nxt = {}
            for c in region:
                if not vertex_ok(c, h):
                    nxt[c] = h - 1
                    continue
                best = h
                for c2 in moves[c]:
                    s2 = surv.get(c2)
                    if s2 is not None and s2 > best and edge_ok(c, c2, h + 1):
                        best = s2
                nxt[c] = best
            surv = nxt
        out = {}
        for c in moves.get(agv, [agv]):
            if c in surv and edge_ok(agv, c, 1):
                out[c] = surv[c]
        return out

    def _fallback(self, t: int, agv: Cell, route: list[Cell], est: Sequence[Estimate],
                  why: str) -> Decision:
        """Wait if safe, else step aside to the safest free neighbour (SPEC 7.3 item 3).

        ``route`` is the plan with ``route[0] == agv``.
        """
        H = max(1, self.horizon)
        surv = self._survival(agv, est)
        if surv.get(agv, -1) >= H or not surv:
            detail: dict[str, Any] = {"reason": why}
            if not surv:
                detail["unsafe"] = True  # nothing is safe; a collision may follow and is counted
            return Decision(agv, list(route), "wait", [{"t": t, "kind": "wait", "detail": detail}])
        target = route[1] if len(route) > 1 else self.goal

        def key(c: Cell) -> tuple:
            d = max(abs(c[0] - target[0]), abs(c[1] - target[1]))
            return (-surv[c], c == agv, d, c)

        best = min(surv, key=key)
        if best == agv:
            return Decision(agv, list(route), "wait", [
                {"t": t, "kind": "wait", "detail": {"reason": why, "safe_steps": surv[agv]}}])
        # after stepping aside, rejoin the plan (directly if the next plan cell is adjacent)
        rest = route[1:]
        if rest and self.grid.move_legal(best, rest[0]):
            back = [best] + rest
        else:
            back = [best] + list(route)
        return Decision(best, back, "step_aside", [
            {"t": t, "kind": "step_aside",
             "detail": {"reason": why, "to": list(best), "safe_steps": surv[best]}}])

    # ------------------------------------------------------------------ local planning
    def _blocked(self, t: int, extra: Sequence[Cell] = ()) -> np.ndarray:
        """Static map plus the temporary blocks of block-and-bypass, which last H steps or
        until their obstacle leaves the window (SPEC 7.3 item 1)."""
        seen = {e.id for e in self.sense_cache}
        self._temp = {c: v for c, v in self._temp.items() if v[0] > t and v[1] in seen}
        blk = self.grid.blocked.copy()
        for x, y in list(self._temp) + list(extra):
            blk[y, x] = True
        return blk

    def _pso(self, t: int, agv: Cell, target: Cell, est: Sequence[Estimate],
             extra: Sequence[Cell] = ()):
        n = self.track_len + 1
        pred = np.full((len(est), n, 2), -1, np.int64)
        for i, e in enumerate(est):
            tr = e.track[:n]
            pred[i, : len(tr)] = tr
        unknown = np.array([not e.known for e in est], bool) if self.cautious else None
        blk = self._blocked(t, extra)
        if blk[target[1], target[0]]:
            return None
        return self.swarm.plan(self.grid, agv, target, self.rng, bounds=self.bounds(agv),
                               blocked=blk, predictions=pred, unknown=unknown,
                               vmax=float(self.radius))

    # ------------------------------------------------------------------ the decision chain
    def decide(self, t: int, agv: Cell, route: list[Cell],
               positions: dict[str, Cell | None]) -> Decision:
        """One step of SPEC 7.1: returns the next cell, the updated plan and the events.

        ``route`` is the current plan with ``route[0] == agv``. With ``safety_field`` the
        chosen move then passes the protective field (:meth:`_guard`).
        """
        est = self.sense(t, agv, positions)
        if len(route) < 2:
            route = [agv, agv]
        dec = self._chain(t, agv, route, est)
        return self._guard(t, agv, dec, est) if self.safety_field else dec

    def _chain(self, t: int, agv: Cell, route: list[Cell], est: Sequence[Estimate]) -> Decision:
        """The decision chain of SPEC 7.3 on the sensed estimates."""
        hit = first_conflict(route, est, self.horizon, self.cautious)
        if hit is None:
            self._side_waits = 0
            return Decision(route[1], route[1:], "continue")
        h, e, kind = hit
        if not e.known and h > 1 and self.defer_unknown:
            # [R] first sighting, conflict not imminent: take the next (safe) step and decide
            # with a velocity estimate; the cautious rule already cleared h = 1
            self._side_waits = 0
            return Decision(route[1], route[1:], "continue")
        gc = route[h]
        u = (route[h][0] - route[h - 1][0], route[h][1] - route[h - 1][1])
        rel = (e.cell[0] - agv[0], e.cell[1] - agv[1])
        cls = classify(u, e.velocity, rel, e.known)
        info = {"obstacle": e.id, "class": cls, "conflict": kind, "h": h, "cell": list(gc)}
        H = max(1, self.horizon)
        parks = self._parks_on(e, route)
        if cls in ("side", "following_ahead") and parks is not None:
            info = {**info, "escalated": f"obstacle stops on the route at {list(parks)}"}
        elif cls in ("side", "following_ahead") and self._side_waits < self.side_wait_limit:
            surv = self._survival(agv, est)
            if surv.get(agv, -1) >= H:
                self._side_waits += 1
                return Decision(agv, route, "side_wait",
                                [{"t": t, "kind": "side_wait", "detail": info}])
            info = {**info, "escalated": "wait unsafe"}
        elif cls in ("side", "following_ahead"):
            info = {**info, "escalated": "too many side waits"}
        self._side_waits = 0
        dec = self._head_on(t, agv, route, h, gc, est, info)
        return self._make_safe(t, agv, dec, est)

    # ------------------------------------------------------------------ protective field
    def field_obstacles(self, t: int, est: Sequence[Estimate]) -> list[FieldObstacle]:
        """The sensed obstacles that keep a protective field at step ``t`` (:mod:`.safety`):
        velocity unknown, seen moving within the last ``safety_memory`` steps, or sighted
        at most :data:`~agvplan.dynamic.safety.SIGHTING_HOLD` steps ago."""
        out = []
        hold = min(SIGHTING_HOLD, self.safety_memory)
        for e in est:
            moved = self._moved.get(e.id, -(10**9))
            sighted = self._sighted.get(e.id, -(10**9))
            if e.known and t - moved > self.safety_memory and t - sighted > hold:
                continue
            likely = _at(e.track, 1) if e.known else None
            out.append(FieldObstacle(e.cell, likely, self._reach(e.cell)))
        return out

    def _guard(self, t: int, agv: Cell, dec: Decision, est: Sequence[Estimate]) -> Decision:
        """Keep the chosen move out of the protective field (issue 12): a move (or a stay)
        that a moving obstacle can meet next step, or after which the AGV could be cornered
        (:func:`~agvplan.dynamic.safety.can_escape`), is replaced by the move of least risk,
        ties broken by the steps it stays clear of the predicted tracks (up to 2H), the escape,
        then the planned cell, then a stay, then the distance to the plan's next cell."""
        obs = self.field_obstacles(t, est)
        if not obs:
            return dec
        def escape(c: Cell) -> bool:
            return can_escape(c, self._moves(c), obs, self._reach)

        if move_risk(agv, dec.next_cell, obs) == 0.0 and escape(dec.next_cell):
            return dec
        plan = list(dec.route) if dec.next_cell == agv else [agv] + list(dec.route)
        target = next((c for c in plan if c != agv), self.goal)
        surv = self._survival(agv, est, 2 * max(1, self.horizon))

        def key(c: Cell) -> tuple:
            risk = move_risk(agv, c, obs) + (0.0 if c in surv else 1.0)
            d = max(abs(c[0] - target[0]), abs(c[1] - target[1]))
            return (round(risk, 9), -surv.get(c, -1), not escape(c), c != dec.next_cell,
                    c != agv, d, c)

        best = min(self._moves(agv), key=key)
        if best == dec.next_cell:
            return dec
        detail = {"instead_of": dec.label, "planned": list(dec.next_cell),
                  "risk_planned": round(move_risk(agv, dec.next_cell, obs), 4),
                  "risk": round(move_risk(agv, best, obs), 4)}
        if best == agv:
            kind, route = "field_wait", plan
        else:
            kind, detail["to"] = "field_step", list(best)
            rest = plan[1:]
            if rest and rest[0] == best:
                route = rest
            elif rest and self.grid.move_legal(best, rest[0]):
                route = [best] + rest
            else:
                route = [best] + plan
        return Decision(best, route, kind, dec.events + [{"t": t, "kind": kind, "detail": detail}],
                        used_pso=dec.used_pso, replanned=dec.replanned)

    def _moves(self, cell: Cell) -> list[Cell]:
        """The AGV's cells one step after ``cell``: a stay and every legal move (cached)."""
        out = self._move_cache.get(cell)
        if out is None:
            out = [cell] + [(x, y) for x, y, _ in self.grid.neighbors(*cell)]
            self._move_cache[cell] = out
        return out

    def _reach(self, cell: Cell) -> tuple[Cell, ...]:
        """Where an obstacle at ``cell`` can be one step later (cached :func:`.safety.reach`)."""
        out = self._reach_cache.get(cell)
        if out is None:
            out = tuple(reach(self.grid, cell))
            self._reach_cache[cell] = out
        return out

    @staticmethod
    def _parks_on(e: Estimate, route: Sequence[Cell]) -> Cell | None:
        """The cell where a moving obstacle is predicted to stop for good, if it is on the
        remaining route (waiting for it to pass is then futile)."""
        if e.velocity == (0, 0) or len(e.track) < 2 or e.track[-1] != e.track[-2]:
            return None
        return e.track[-1] if e.track[-1] in route[1:] else None

    def _head_on(self, t, agv, route, h, gc, est, info) -> Decision:
        # 1. PSO local re-plan to the collision grid
        lp = self._pso(t, agv, gc, est)
        if lp is not None and lp.feasible and len(lp.path) > 1:
            new = lp.path + route[h + 1 :]
            return Decision(new[1], new[1:], "local_replan", [
                {"t": t, "kind": "local_replan",
                 "detail": {**info, "target": list(gc), "path": [list(c) for c in lp.path]}}],
                used_pso=True)
        # 1b. [R] pass first: an obstacle that will stop for good on the route (a bottleneck,
        # the goal) can only be beaten to it; PSO in space-time to the first route cell past
        # the stop cell, without blocking anything
        e = next((x for x in est if x.id == info["obstacle"]), None)
        stop = self._parks_on(e, route) if (e is not None and self.pass_first) else None
        if stop is not None:
            k = route.index(stop, 1)
            target = route[k + 1] if k + 1 < len(route) else stop
            if in_window(agv, target, self.radius):
                lp = self._pso(t, agv, target, est)
                if lp is not None and lp.feasible and len(lp.path) > 1:
                    new = lp.path + route[route.index(target, 1) + 1 :]
                    return Decision(new[1], new[1:], "local_replan", [
                        {"t": t, "kind": "local_replan",
                         "detail": {**info, "target": list(target), "pass_first": list(stop),
                                    "path": [list(c) for c in lp.path]}}], used_pso=True)
        # 2. block-and-bypass: g_c becomes a temporary static obstacle
        self._temp[gc] = (t + max(1, self.horizon), info["obstacle"])
        avoid = {c for e in est for c in e.track[: self.track_len + 1]}
        blk = self._blocked(t)
        j_star = None
        for j in range(h + 1, len(route)):
            c = route[j]
            if (in_window(agv, c, self.radius) and not blk[c[1], c[0]] and c not in avoid):
                j_star = j
                break
        if j_star is not None:
            lp2 = self._pso(t, agv, route[j_star], est)
            if lp2 is not None and lp2.feasible and len(lp2.path) > 1:
                new = lp2.path + route[j_star + 1 :]
                return Decision(new[1], new[1:], "block_bypass", [
                    {"t": t, "kind": "block_bypass",
                     "detail": {**info, "blocked": list(gc), "target": list(route[j_star]),
                                "path": [list(c) for c in lp2.path]}}], used_pso=True)
        # 3. global re-plan with g_c and the obstacles' current and predicted cells blocked
        if self.replan is not None:
            blocked = {gc} | {c for e in est for c in e.track[: self.horizon + 1]}
            blocked -= {agv, self.goal}
            path = self.replan(agv, blocked)
            if path is not None and len(path) > 1:
                return Decision(path[1], path[1:], "global_replan", [
                    {"t": t, "kind": "global_replan",
                     "detail": {**info, "blocked": sorted([list(c) for c in blocked]),
                                "steps": len(path) - 1}}],
                    used_pso=True, replanned=True)
            info = {**info, "global_replan": "no path"}
        # 4. wait (if safe) or step aside
        dec = self._fallback(t, agv, route, est, info.get("class", "conflict"))
        dec.used_pso = True
        dec.replanned = self.replan is not None
        for ev in dec.events:
            ev["detail"] = {**info, **ev["detail"]}
        return dec

    def _make_safe(self, t: int, agv: Cell, dec: Decision, est: Sequence[Estimate]) -> Decision:
        """Last check of the chosen move at ``h = 1``; unsafe moves fall back (SPEC 7.3 item 3)."""
        if dec.label in ("wait", "step_aside"):
            return dec  # already chosen by the safety search
        c = dec.next_cell
        for e in est:
            if self.cautious and not e.known:
                bad = c != agv and in_window(e.cell, c, 1)
            else:
                bad = edge_conflict(agv, c, _at(e.track, 0), _at(e.track, 1)) is not None
            if bad:
                fb = self._fallback(t, agv, [agv] + list(dec.route), est, "unsafe " + dec.label)
                fb.events = dec.events + fb.events
                fb.used_pso = dec.used_pso
                fb.replanned = dec.replanned
                return fb
        return dec
