"""Scenarios with walkers whose paths turn (issue 12, point 9).

SPEC 7.5's obstacles move at constant velocity; people do not. Two more scenario kinds, built
like the others relative to the actual global path P (a walker is timed to be near ``P[j]`` when
the AGV would be) and written as ``waypoints`` (one king step or a pause per step; the walker
vanishes at the end of its list):

* ``turning``: 1-3 walkers on a random walk with turns: each step a walker keeps its heading,
  or with probability :data:`TURN_P` turns by 45 or 90 degrees (either side), turns at random
  when its way is blocked, and with probability :data:`PAUSE_P` stands still for a step. The
  walk passes through ``P[j]`` at time ``j`` (it is drawn forwards and backwards from there).
* ``corners``: 1-2 walkers on straight legs joined by one or two corners; the first corner is
  ``P[j]`` or a king neighbour of it, reached at time ``j - 1``, ``j`` or ``j + 1``, so a
  walker beside the AGV's path turns into it (what a constant-velocity prediction cannot see).

[R] As for ``random`` scenarios, no walker appears within 2 cells of the AGV's planned cells
around its appearance time. Every random choice comes from the generator's ``rng``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from agvplan.dynamic.obstacles import step_blocked
from agvplan.grid import DIRECTIONS, GridMap

__all__ = ["PAUSE_P", "TURN_P", "WALKER_BUILDERS", "WALKER_KINDS", "corner_walkers",
           "turning_walkers"]

Cell = tuple[int, int]

WALKER_KINDS = ("turning", "corners")

#: Probability of a turn per step of a ``turning`` walker.
TURN_P = 0.3
#: Probability of a one-step pause per step of a ``turning`` walker.
PAUSE_P = 0.05


def _clear(P: list[Cell], cell: Cell, t: int, reach: int = 3, gap: int = 2) -> bool:
    """``cell`` is more than ``gap`` cells (Chebyshev) from ``P[t - reach .. t + reach]``."""
    lo, hi = max(0, t - reach), min(len(P) - 1, t + reach)
    return all(max(abs(cell[0] - c[0]), abs(cell[1] - c[1])) > gap for c in P[lo : hi + 1])


def _walk(grid: GridMap, start: Cell, d: int, n: int, rng: np.random.Generator) -> list[Cell]:
    """``n`` steps of a random walk with turns and pauses from ``start``, first heading
    ``DIRECTIONS[d]``."""
    cells = [start]
    c = start
    for _ in range(n):
        if rng.random() < PAUSE_P:
            cells.append(c)
            continue
        if rng.random() < TURN_P:
            d = (d + int(rng.choice([-2, -1, 1, 2]))) % 8
        if step_blocked(grid, c, DIRECTIONS[d]):
            free = [k for k in range(8) if not step_blocked(grid, c, DIRECTIONS[k])]
            if not free:
                cells.append(c)
                continue
            d = free[int(rng.integers(len(free)))]
        c = (c[0] + DIRECTIONS[d][0], c[1] + DIRECTIONS[d][1])
        cells.append(c)
    return cells


def _spec(oid: str, cells: list[Cell], appear: int) -> dict[str, Any]:
    return {"id": oid, "waypoints": [list(c) for c in cells], "appear": appear}


def turning_walkers(grid: GridMap, P: list[Cell], rng: np.random.Generator,
                    radius: int = 3) -> list[dict[str, Any]] | None:
    """Obstacle specs of one ``turning`` scenario on path ``P`` (``None`` if none fits)."""
    obs: list[dict[str, Any]] = []
    n = int(rng.integers(1, 4))
    for _ in range(50):
        if len(obs) >= n or len(P) < 5:
            break
        j = int(rng.integers(2, len(P) - 1))
        back = int(rng.integers(2, 7))
        if j - back < 0:
            continue
        d = int(rng.integers(8))
        before = _walk(grid, P[j], (d + 4) % 8, back, rng)[::-1]  # a walk read backwards
        after = _walk(grid, P[j], d, int(rng.integers(3, 11)), rng)
        cells = before + after[1:]
        if _clear(P, cells[0], j - back):
            obs.append(_spec(f"w{len(obs)}", cells, j - back))
    return obs or None


def _leg(grid: GridMap, start: Cell, d: int, k: int) -> list[Cell] | None:
    """``k`` straight steps from ``start`` along ``DIRECTIONS[d]`` (``None`` if blocked)."""
    cells = [start]
    for _ in range(k):
        if step_blocked(grid, cells[-1], DIRECTIONS[d]):
            return None
        cells.append((cells[-1][0] + DIRECTIONS[d][0], cells[-1][1] + DIRECTIONS[d][1]))
    return cells


def _cornered(grid: GridMap, corner: Cell, rng: np.random.Generator) -> list[Cell] | None:
    """A path of straight legs ending at ``corner`` then turning once or twice."""
    d1 = int(rng.integers(8))
    into = _leg(grid, corner, (d1 + 4) % 8, int(rng.integers(2, 6)))  # drawn backwards
    if into is None:
        return None
    cells = into[::-1]
    d = d1
    for _ in range(int(rng.integers(1, 3))):
        d = (d + int(rng.choice([-3, -2, -1, 1, 2, 3]))) % 8
        leg = _leg(grid, cells[-1], d, int(rng.integers(2, 6)))
        if leg is None:
            return cells if len(cells) > len(into) else None
        cells += leg[1:]
    return cells


def corner_walkers(grid: GridMap, P: list[Cell], rng: np.random.Generator,
                   radius: int = 3) -> list[dict[str, Any]] | None:
    """Obstacle specs of one ``corners`` scenario on path ``P`` (``None`` if none fits)."""
    obs: list[dict[str, Any]] = []
    n = int(rng.integers(1, 3))
    for _ in range(50):
        if len(obs) >= n or len(P) < 5:
            break
        j = int(rng.integers(2, len(P) - 1))
        dx, dy = DIRECTIONS[int(rng.integers(8))] if rng.random() < 0.7 else (0, 0)
        corner = (P[j][0] + dx, P[j][1] + dy)
        if not grid.is_free(*corner):
            continue
        cells = _cornered(grid, corner, rng)
        if cells is None:
            continue
        at = cells.index(corner)
        appear = j + int(rng.integers(-1, 2)) - at
        if appear >= 0 and _clear(P, cells[0], appear):
            obs.append(_spec(f"c{len(obs)}", cells, appear))
    return obs or None


#: Builders of the walker kinds, with the signature of the SPEC 7.5 builders.
WALKER_BUILDERS = {"turning": turning_walkers, "corners": corner_walkers}
