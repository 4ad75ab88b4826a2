"""The protective field around moving obstacles (issue 12, point 9).

A real AGV keeps a protective field: it does not enter a cell that a visible moving obstacle
occupies or can reach in one step. Under the obstacles' move model (SPEC 7.1 and the scenario
rules: one king step per step or a stop, never into a static obstacle, never across a blocked
corner) the cells one obstacle can reach next are its cell and its free king neighbours
(:func:`reach`). A move of the AGV into a cell outside every field is collision-free whatever
the obstacles do next: a vertex conflict needs the obstacle to reach the cell, a swap needs the
cell to be the obstacle's, and a diagonal crossing needs the cell to be a king neighbour of the
obstacle. The AGV's own cell may itself be in a field (an obstacle next to it can step onto it):
then staying is not safe either, and the AGV takes the move of least risk (:func:`move_risk`,
the expected number of collisions when each obstacle keeps its estimated velocity with
probability :data:`KEEP` and otherwise takes any of its possible moves at random), which is
usually a step away. To get there less often, among the moves outside the field the AGV
prefers, after the one that stays longest clear of the predicted tracks, one after which it
will still have a move out of every field wherever the obstacles go next (:func:`can_escape`):
a cell two steps from a walker with a wall behind it is a trap. (Survival comes first: against
a cart in a corridor a side pocket is the way out, although a walker could follow into it.)

An obstacle counts as *moving* until it has been seen standing still for more than ``memory``
steps after its last move (a walker may pause), or, if it was never seen moving, for more than
:data:`SIGHTING_HOLD` steps after it was sighted (it may be a walker caught pausing); an obstacle
that has stood still longer (a parked cart, one stopped for good at a wall) has no field, so it
cannot close a corridor for ever.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from agvplan.conflicts import move_conflict
from agvplan.dynamic.obstacles import step_blocked
from agvplan.grid import DIRECTIONS, GridMap

__all__ = ["KEEP", "SIGHTING_HOLD", "FieldObstacle", "appeared_on_agv", "can_escape", "field_cells", "move_risk",
           "reach"]

Cell = tuple[int, int]

#: Probability that an obstacle keeps its estimated velocity in :func:`move_risk`.
KEEP = 0.5
#: Steps an obstacle that has not been seen moving keeps its field after its sighting.
SIGHTING_HOLD = 2


def reach(grid: GridMap, cell: Cell) -> list[Cell]:
    """Cells an obstacle at ``cell`` can occupy one step later: ``cell`` itself (a stop) and
    every king neighbour it can step to (:func:`~agvplan.dynamic.obstacles.step_blocked`)."""
    out = [cell]
    for d in DIRECTIONS:
        if not step_blocked(grid, cell, d):
            out.append((cell[0] + d[0], cell[1] + d[1]))
    return out


@dataclass(frozen=True)
class FieldObstacle:
    """A visible moving obstacle: its cell, its likely next cell (``None`` if its velocity is
    unknown) and every cell it can reach in one step."""

    cell: Cell
    likely: Cell | None
    cells: tuple[Cell, ...]


def field_cells(obstacles: Iterable[FieldObstacle]) -> set[Cell]:
    """The protective field: every cell a moving obstacle occupies or can reach in one step."""
    return {c for o in obstacles for c in o.cells}


def move_risk(agv: Cell, nxt: Cell, obstacles: Sequence[FieldObstacle]) -> float:
    """Expected number of collisions (vertex, swap, crossing; SPEC 7.2) of the AGV move
    ``agv -> nxt`` (``nxt == agv``: staying) when each obstacle moves to its likely cell with
    probability :data:`KEEP` and otherwise to any of its reachable cells uniformly.

    Zero exactly when ``nxt`` is outside the field (or, for a stay, when ``agv`` is).
    """
    risk = 0.0
    for o in obstacles:
        keep = KEEP if o.likely is not None else 0.0
        spread = (1.0 - keep) / len(o.cells)
        for c in o.cells:
            w = spread + (keep if c == o.likely else 0.0)
            if move_conflict(agv, nxt, o.cell, c) is not None:
                risk += w
    return risk


def can_escape(cell: Cell, moves: Sequence[Cell], obstacles: Sequence[FieldObstacle],
               reach_of: Callable[[Cell], Iterable[Cell]]) -> bool:
    """Whether an AGV at ``cell`` one step from now, with the moves ``moves`` (its cell
    included), will have a move out of every field wherever the obstacles within three cells go
    next (all joint moves are tried; farther ones cannot reach it in two steps). ``reach_of``
    is :func:`reach` on the map (cached by the caller)."""
    near = [o for o in obstacles
            if max(abs(o.cell[0] - cell[0]), abs(o.cell[1] - cell[1])) <= 3]

    def ok(k: int, taken: frozenset[Cell]) -> bool:
        if k == len(near):
            return any(m not in taken for m in moves)
        return all(ok(k + 1, taken.union(reach_of(c))) for c in near[k].cells)

    return ok(0, frozenset())


def appeared_on_agv(collision_log: Iterable[Mapping[str, Any]],
                    tracks: Mapping[str, Sequence[Cell | None]]) -> list[Mapping[str, Any]]:
    """The collisions of ``collision_log`` (entries ``{"t", "obstacle", "kind"}``) with an
    obstacle that was absent one step before: it appeared on the AGV's cell, which no
    sensor-based planner can avoid (reported apart from the AGV's own collisions)."""
    return [c for c in collision_log
            if c["t"] == 0 or tracks[c["obstacle"]][c["t"] - 1] is None]
