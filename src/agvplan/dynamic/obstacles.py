"""Dynamic obstacles and their motion rules (issue 4, item 1; SPEC 7.1).

An obstacle either follows explicit ``waypoints`` (one cell per step, present for
``appear <= t < appear + len(waypoints)``) or starts at ``start`` and moves by a constant
``velocity`` ``(dx, dy)`` with ``dx, dy`` in ``{-1, 0, 1}``; it stops for good in front of a static
obstacle or the border (a diagonal step that would cut a blocked corner counts as blocked) and is
present from ``appear`` on. Obstacles do not react to the AGV or to each other.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from agvplan.grid import GridMap

__all__ = ["Obstacle", "constant_velocity_track", "step_blocked", "obstacle_tracks"]

Cell = tuple[int, int]


def step_blocked(grid: GridMap, cell: Cell, v: Cell) -> bool:
    """Whether the move ``cell -> cell + v`` is impossible for an obstacle (SPEC 7.1).

    Blocked when the target is off the map or a static obstacle, or when a diagonal step would
    cut a blocked corner (always, whatever the AGV's corner rule).
    """
    x, y = cell
    nx, ny = x + v[0], y + v[1]
    if not grid.is_free(nx, ny):
        return True
    if v[0] != 0 and v[1] != 0:
        return not (grid.is_free(x + v[0], y) and grid.is_free(x, y + v[1]))
    return False


def constant_velocity_track(grid: GridMap, start: Cell, v: Cell, steps: int) -> list[Cell]:
    """Cells ``start, start + v, ...`` for ``steps + 1`` steps, stopping for good when blocked."""
    out = [start]
    cur = start
    moving = v != (0, 0)
    for _ in range(steps):
        if moving and step_blocked(grid, cur, v):
            moving = False
        if moving:
            cur = (cur[0] + v[0], cur[1] + v[1])
        out.append(cur)
    return out


@dataclass(frozen=True)
class Obstacle:
    """One moving obstacle (validated by :mod:`agvplan.dynamic.scenario`).

    Attributes
    ----------
    id : str
    appear : int
        First step at which the obstacle exists.
    waypoints : tuple of cells or None
        Explicit cells, one per step from ``appear`` on; absent afterwards.
    start, velocity : cell or None
        Constant-velocity motion from ``start`` (used when ``waypoints`` is None).
    """

    id: str
    appear: int = 0
    waypoints: tuple[Cell, ...] | None = None
    start: Cell | None = None
    velocity: Cell = (0, 0)

    def track(self, grid: GridMap, t_max: int) -> list[Cell | None]:
        """Position at every step ``t = 0..t_max`` (``None`` where absent)."""
        out: list[Cell | None] = [None] * (t_max + 1)
        if self.appear > t_max:
            return out
        if self.waypoints is not None:
            for k, c in enumerate(self.waypoints):
                t = self.appear + k
                if t > t_max:
                    break
                out[t] = c
            return out
        assert self.start is not None
        cells = constant_velocity_track(grid, self.start, self.velocity, t_max - self.appear)
        out[self.appear :] = cells
        return out


def obstacle_tracks(
    grid: GridMap, obstacles: Sequence[Obstacle], t_max: int
) -> dict[str, list[Cell | None]]:
    """Tracks of all obstacles for ``t = 0..t_max``, keyed by id."""
    return {o.id: o.track(grid, t_max) for o in obstacles}
