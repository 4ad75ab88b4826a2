"""Dynamic test scenarios relative to the actual global path P (SPEC 7.5) and random crossings.

* ``head-on``: a straight run of >= 6 cells of P (the longest one, or [R] for variety a random
  one in half the scenarios); an obstacle at its far end moving against the run. [R] It appears when the AGV enters the run (t = 0 when the run starts at S,
  as in SPEC 7.5) so the two meet inside the run.
* ``side``: P[j] (j near |P|/2) with 3 free cells along a perpendicular n; the obstacle starts
  at P[j] + 3n at t = j - 3 moving -n, so it reaches P[j] when the AGV would. [R] It must
  cross: a choice of j where the obstacle would stop for good on a cell of P is skipped.
* ``unreachable``: a corridor cell of P (at most 2 free orthogonal neighbours; the narrowest
  cell if there is none) holds a head-on obstacle that appears 2R steps before the AGV would
  arrive there.
* ``random``: 1-3 obstacles crossing P at random cells and angles, timed to reach the crossing
  cell when the AGV would (some as straight waypoint lists that vanish); crossers that would
  stop for good on P are skipped. Some obstacles are stationary on P, present before the AGV
  comes within 2R of them. [R] No obstacle appears within 2 cells of the AGV's planned cells
  around its appearance time (an obstacle materialising on the AGV is unavoidable for any
  sensor-based controller).

Each scenario is a plain dict in the YAML schema of :mod:`agvplan.dynamic.scenario`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from agvplan.dynamic.obstacles import step_blocked
from agvplan.dynamic.simulate import DEFAULT_PLANNER, DEFAULT_PLANNER_PARAMS, global_plan
from agvplan.dynamic.walkers import WALKER_BUILDERS, WALKER_KINDS
from agvplan.errors import InputError
from agvplan.grid import DIRECTIONS, GridMap

__all__ = ["ALL_KINDS", "KINDS", "generate_scenarios", "obstacles_for"]

KINDS = ("head-on", "side", "unreachable", "random")
#: The SPEC 7.5 kinds and the turning walkers of :mod:`agvplan.dynamic.walkers` (issue 12).
ALL_KINDS = KINDS + WALKER_KINDS

Cell = tuple[int, int]


def _runs(P: list[Cell]) -> list[tuple[int, int]]:
    """Maximal straight runs of P as (first index, last index)."""
    out = []
    i = 0
    while i < len(P) - 1:
        d = (P[i + 1][0] - P[i][0], P[i + 1][1] - P[i][1])
        j = i + 1
        while j < len(P) - 1 and (P[j + 1][0] - P[j][0], P[j + 1][1] - P[j][1]) == d:
            j += 1
        out.append((i, j))
        i = j
    return out


def _line_ok(grid: GridMap, start: Cell, v: Cell, k: int) -> bool:
    """The obstacle can move k steps from ``start`` by ``v`` without being stopped."""
    c = start
    if not grid.is_free(*c):
        return False
    for _ in range(k):
        if step_blocked(grid, c, v):
            return False
        c = (c[0] + v[0], c[1] + v[1])
    return True


def _rest_cell(grid: GridMap, start: Cell, v: Cell) -> Cell:
    """Where a constant-velocity obstacle stops for good."""
    c = start
    for _ in range(grid.width * grid.height):
        if step_blocked(grid, c, v):
            break
        c = (c[0] + v[0], c[1] + v[1])
    return c


def _head_on(grid: GridMap, P: list[Cell], rng: np.random.Generator, radius: int):
    runs = [(a, b) for a, b in _runs(P) if b - a + 1 >= 6]
    if not runs:
        return None
    if rng.random() < 0.5:
        a, b = max(runs, key=lambda r: (r[1] - r[0], -r[0]))
    else:
        a, b = runs[int(rng.integers(len(runs)))]
    d = (P[a + 1][0] - P[a][0], P[a + 1][1] - P[a][1])
    return [{"id": "head", "start": list(P[b]), "velocity": [-d[0], -d[1]], "appear": a}]


def _side(grid: GridMap, P: list[Cell], rng: np.random.Generator, radius: int):
    mid = len(P) // 2
    order = sorted(range(3, len(P) - 1), key=lambda j: (abs(j - mid), j))
    shift = int(rng.integers(0, 3))
    order = order[shift:] + order[:shift]
    for j in order:
        d = (P[j][0] - P[j - 1][0], P[j][1] - P[j - 1][1])
        perps = [(-d[1], d[0]), (d[1], -d[0])]
        if rng.random() < 0.5:
            perps.reverse()
        for n in perps:
            s = (P[j][0] + 3 * n[0], P[j][1] + 3 * n[1])
            v = (-n[0], -n[1])
            if (_line_ok(grid, s, v, 3) and s != P[j - 3] and s not in P[max(0, j - 6) : j]
                    and _rest_cell(grid, s, v) not in P):
                return [{"id": "side", "start": list(s), "velocity": list(v), "appear": j - 3}]
    return None


def _unreachable(grid: GridMap, P: list[Cell], rng: np.random.Generator, radius: int):
    def free_orth(c: Cell) -> int:
        return sum(grid.is_free(c[0] + dx, c[1] + dy) for dx, dy in DIRECTIONS[0::2])

    cand = list(range(3, len(P) - 1))
    if not cand:
        return None
    narrow = [k for k in cand if free_orth(P[k]) <= 2]
    if not narrow:
        least = min(free_orth(P[k]) for k in cand)
        narrow = [k for k in cand if free_orth(P[k]) == least]
    k = narrow[int(rng.integers(len(narrow)))]
    d = (P[k][0] - P[k - 1][0], P[k][1] - P[k - 1][1])
    appear = max(0, k - 2 * radius)
    if P[appear] == P[k]:
        return None
    return [{"id": "blocker", "start": list(P[k]), "velocity": [-d[0], -d[1]], "appear": appear}]


def _clear_of_path(P: list[Cell], cell: Cell, t: int, reach: int = 3, gap: int = 2) -> bool:
    """[R] No pop-up next to the AGV: ``cell`` is more than ``gap`` cells (Chebyshev) from the
    planned AGV cells ``P[t - reach .. t + reach]`` at its appearance time ``t``."""
    lo, hi = max(0, t - reach), min(len(P) - 1, t + reach)
    return all(max(abs(cell[0] - c[0]), abs(cell[1] - c[1])) > gap for c in P[lo : hi + 1])


def _random(grid: GridMap, P: list[Cell], rng: np.random.Generator, radius: int):
    obs: list[dict[str, Any]] = []
    n = int(rng.integers(1, 4))
    tries = 0
    while len(obs) < n and tries < 50:
        tries += 1
        if len(P) < 5:
            break
        j = int(rng.integers(2, len(P) - 1))
        oid = f"r{len(obs)}"
        if rng.random() < 0.15:
            # a stationary obstacle on P, there before the AGV comes within 2R of it
            appear = int(rng.integers(0, max(1, j - 2 * radius)))
            if j - appear >= 2 * radius and _clear_of_path(P, P[j], appear):
                obs.append({"id": oid, "start": list(P[j]), "velocity": [0, 0], "appear": appear})
            continue
        v = DIRECTIONS[int(rng.integers(8))]
        k = int(rng.integers(2, 6))
        s = (P[j][0] - k * v[0], P[j][1] - k * v[1])
        appear = j - k
        if appear < 0 or not _line_ok(grid, s, v, k) or not _clear_of_path(P, s, appear):
            continue
        if _rest_cell(grid, s, v) in P:
            continue  # crossers pass through: one that stops for good on P is a blocker
        if rng.random() < 0.25:
            # straight waypoints through the crossing that end (the obstacle vanishes)
            extra = int(rng.integers(1, 4))
            cells = [s]
            c = s
            for _ in range(k + extra):
                if step_blocked(grid, c, v):
                    break
                c = (c[0] + v[0], c[1] + v[1])
                cells.append(c)
            obs.append({"id": oid, "waypoints": [list(c) for c in cells], "appear": appear})
        else:
            obs.append({"id": oid, "start": list(s), "velocity": list(v), "appear": appear})
    return obs or None


_BUILDERS = {"head-on": _head_on, "side": _side, "unreachable": _unreachable, "random": _random,
             **WALKER_BUILDERS}


def obstacles_for(kind: str, grid: GridMap, P: list[Cell], rng: np.random.Generator,
                  radius: int = 3) -> list[dict[str, Any]] | None:
    """Obstacle specs of one scenario of ``kind`` built on path ``P`` (``None`` if impossible)."""
    if kind not in _BUILDERS:
        raise InputError(f"unknown scenario kind {kind!r}; known: {', '.join(ALL_KINDS)}")
    return _BUILDERS[kind](grid, P, rng, radius)


def _random_pair(grid: GridMap, rng: np.random.Generator) -> tuple[Cell, Cell]:
    ys, xs = np.nonzero(~grid.blocked)
    min_d = max(4, (grid.width + grid.height) // 3)
    for _ in range(200):
        i, j = rng.integers(0, len(xs), 2)
        a, b = (int(xs[i]), int(ys[i])), (int(xs[j]), int(ys[j]))
        if max(abs(a[0] - b[0]), abs(a[1] - b[1])) >= min_d:
            return a, b
    raise InputError(f"map {grid.name!r}: could not find a start/goal pair far enough apart")


def generate_scenarios(
    kind: str,
    grid: GridMap,
    count: int,
    *,
    map_ref: dict[str, Any],
    seed: int = 0,
    start: Cell | None = None,
    goal: Cell | None = None,
    algorithm: str = DEFAULT_PLANNER,
    planner_params: dict[str, Any] | None = None,
    radius: int = 3,
) -> list[dict[str, Any]]:
    """``count`` scenario documents of ``kind`` on ``grid``.

    Parameters
    ----------
    kind : {"head-on", "side", "unreachable", "random"}
    grid : GridMap
    count : int
    map_ref : dict
        How the documents name the map: ``{"builtin": "classic"}``, ``{"map": "path"}`` or
        ``{"grid": rows}``.
    seed : int
        Seeds the choice of start/goal pairs, obstacles and of each scenario's planner seed
        (which fixes its P).
    start, goal : (x, y), optional
        Fixed AGV start and goal (default: a random far-apart pair per scenario).
    """
    if kind not in _BUILDERS:
        raise InputError(f"unknown scenario kind {kind!r}; known: {', '.join(ALL_KINDS)}")
    if count < 0:
        raise InputError(f"count must be >= 0, got {count}")
    if start is not None:
        start = grid.check_cell(start, "start")
    if goal is not None:
        goal = grid.check_cell(goal, "goal")
    params = dict(DEFAULT_PLANNER_PARAMS if planner_params is None and algorithm ==
                  DEFAULT_PLANNER else (planner_params or {}))
    rng = np.random.default_rng(seed)
    out: list[dict[str, Any]] = []
    attempts = 0
    while len(out) < count:
        attempts += 1
        if attempts > 20 * count + 50:
            raise InputError(f"could not build {count} {kind} scenarios on map {grid.name!r} "
                             f"(built {len(out)})")
        i = len(out)
        s, g = (start, goal) if start is not None and goal is not None else _random_pair(grid, rng)
        if start is not None and goal is None:
            g = _random_pair(grid, rng)[1]
        if goal is not None and start is None:
            s = _random_pair(grid, rng)[0]
        if s == g:
            continue
        pseed = int(rng.integers(0, 1_000_000))
        P = global_plan(grid, s, g, algorithm, params, pseed)
        if P is None or len(P) < 6:
            continue
        obs = obstacles_for(kind, grid, P, rng, radius)
        if obs is None:
            continue
        out.append({
            "name": f"{kind}-{i:03d}",
            "description": f"{kind} scenario generated with seed {seed}",
            **map_ref,
            "connectivity": grid.connectivity,
            "corner_cutting": grid.corner_cutting,
            "agv": {"start": list(s), "goal": list(g)},
            "planner": {"algorithm": algorithm, "seed": pseed, "params": params},
            "window": {"radius": radius},
            "obstacles": obs,
            "seed": i,
        })
    return out
