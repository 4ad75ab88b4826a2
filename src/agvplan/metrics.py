"""Path, run and fleet metrics (SPEC 9, 8.4): length, inflection points, turning angle,
convergence iterations, makespan, sum of costs and its lower bound, and "optimal".

These are plain-Python reference implementations over ``(x, y)`` paths; the compiled colony
records the same quantities and the tests recompute them independently.

>>> path = [(0, 0), (1, 1), (2, 1), (3, 1)]
>>> round(path_length(path), 6), turns(path), turning_angle(path)
(3.414214, 1, 45.0)
"""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = [
    "OPTIMAL_TOL",
    "convergence_iteration",
    "gap",
    "is_optimal",
    "makespan",
    "path_length",
    "stable_iteration",
    "sum_of_costs",
    "sum_of_costs_lower_bound",
    "turning_angle",
    "turns",
]

#: Absolute tolerance of "optimal": a length within it of the optimum is optimal. Lengths are
#: sums of 1 and sqrt(2) (exact to ~1e-12 on any map here); MovingAI ``.scen`` optima are
#: printed with 8 decimals, so 1e-6 is the one tolerance that suits both.
OPTIMAL_TOL = 1e-6

Path = Sequence[Sequence[int]]


def path_length(path: Path) -> float:
    """Sum of step costs: 1 for an orthogonal step, sqrt(2) for a diagonal one."""
    total = 0.0
    for (x0, y0), (x1, y1) in zip(path, path[1:], strict=False):
        total += math.sqrt(2.0) if (x0 != x1 and y0 != y1) else float(abs(x1 - x0) + abs(y1 - y0))
    return total


def _headings(path: Path) -> list[float]:
    return [math.atan2(y1 - y0, x1 - x0) for (x0, y0), (x1, y1) in zip(path, path[1:], strict=False)]


def turns(path: Path) -> int:
    """Number of inflection points: interior nodes where the move direction changes."""
    h = _headings(path)
    return sum(1 for a, b in zip(h, h[1:], strict=False) if not math.isclose(a, b))


def turning_angle(path: Path) -> float:
    """Total absolute turning angle in degrees (multiples of 45 on a grid)."""
    h = _headings(path)
    total = 0.0
    for a, b in zip(h, h[1:], strict=False):
        d = abs(math.degrees(b - a)) % 360.0
        total += min(d, 360.0 - d)
    return round(total, 9)


def gap(length: float | None, optimal_length: float | None) -> float | None:
    """Relative excess over the optimum, ``length / optimal_length - 1`` (0 for a zero-length optimum)."""
    if length is None or optimal_length is None:
        return None
    if optimal_length == 0:
        return 0.0 if length == 0 else math.inf
    g = length / optimal_length - 1.0
    # the same steps summed in another order differ in the last bits: that is no gap
    return 0.0 if abs(g) < 1e-12 else g


def convergence_iteration(best_so_far: Sequence[float | None], tol: float = 1e-9) -> int | None:
    """I_conv: first 1-based iteration whose best-so-far length equals the final one."""
    if not best_so_far or best_so_far[-1] is None:
        return None
    final = best_so_far[-1]
    for i, v in enumerate(best_so_far, start=1):
        if v is not None and abs(v - final) <= tol:
            return i
    return None


def stable_iteration(
    iteration_best: Sequence[float | None], best_so_far: Sequence[float | None], tol: float = 1e-9
) -> int | None:
    """I_stab: first 1-based iteration from which every iteration-best equals the final best.

    ``None`` when the last iteration's best differs from the final best-so-far.
    """
    if not best_so_far or best_so_far[-1] is None:
        return None
    final = best_so_far[-1]
    stab: int | None = None
    for i in range(len(iteration_best), 0, -1):
        v = iteration_best[i - 1]
        if v is not None and abs(v - final) <= tol:
            stab = i
        else:
            break
    return stab


def is_optimal(length: float | None, optimal_length: float | None,
               tol: float = OPTIMAL_TOL) -> bool:
    """Whether ``length`` equals the optimum within :data:`OPTIMAL_TOL` (SPEC 9 (a)).

    >>> is_optimal(37.07106781, 37.071067811865476), is_optimal(38.0, 37.0711)
    (True, False)
    """
    if length is None or optimal_length is None:
        return False
    return abs(length - optimal_length) <= tol


def makespan(costs: Sequence[int]) -> int:
    """Fleet makespan: the latest arrival over the AGVs' costs (0 for no AGV, SPEC 8.4).

    >>> makespan([4, 7, 5]), makespan([])
    (7, 0)
    """
    return max(costs, default=0)


def sum_of_costs(costs: Sequence[int]) -> int:
    """Fleet sum of costs: the AGVs' arrival steps added up (SPEC 8.4).

    >>> sum_of_costs([4, 7, 5])
    16
    """
    return int(sum(costs))


def sum_of_costs_lower_bound(lower_bounds: Sequence[int]) -> int:
    """Lower bound of the sum of costs: every AGV alone on the map on its shortest timed path
    (the single-agent optima, added up).

    >>> sum_of_costs_lower_bound([4, 6, 5])
    15
    """
    return int(sum(lower_bounds))
