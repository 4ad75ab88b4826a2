"""Planner results: a status and a path with its metrics, in the JSON form of the CLI."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

__all__ = ["JSON_KEYS", "PlanResult", "SearchRecord", "Status"]

#: Keys of :meth:`PlanResult.to_dict`, in order. Scripts depend on these names.
JSON_KEYS = (
    "status", "algorithm", "params", "seed", "map", "connectivity", "corner_cutting", "start",
    "goal", "path", "length", "optimal_length", "gap", "turns", "turning_angle", "iterations",
    "best_iteration", "stable_iteration", "runtime_s", "ant_steps", "history",
)


class Status(enum.StrEnum):
    """Outcome of a planning call (after OMPL's ``PlannerStatus``).

    ``solved``: a path was found. ``no_path``: the goal is not reachable from the start.
    ``timeout``: the budget (iterations or time limit) ran out before the planner found a path,
    although one exists. ``invalid``: the problem itself is invalid (start or goal off the map or
    on an obstacle). For fleets and executions: ``failed`` (an AGV or a task that could not be
    served), ``no_solution`` (a multi-AGV instance proven to have no conflict-free plan),
    ``deadlock`` (an execution in which vehicles wait on each other for ever) and
    ``interrupted`` (the user stopped the run; what finished is kept).
    """

    SOLVED = "solved"
    NO_PATH = "no_path"
    TIMEOUT = "timeout"
    INVALID = "invalid"
    FAILED = "failed"
    NO_SOLUTION = "no_solution"
    DEADLOCK = "deadlock"
    INTERRUPTED = "interrupted"


@dataclass
class SearchRecord:
    """What one planner search found: the planner's part of a :class:`PlanResult`.

    ``Planner._search`` returns it; :meth:`agvplan.planners.base.Planner.plan` adds the
    problem, the A* yardstick and the path metrics.

    >>> SearchRecord(Status.SOLVED, [(0, 0), (1, 1)], iterations=3).iterations
    3
    """

    status: Status
    path: list[tuple[int, int]] = field(default_factory=list)
    runtime_s: float = 0.0
    iterations: int | None = None
    best_iteration: int | None = None
    stable_iteration: int | None = None
    ant_steps: int = 0
    history: dict[str, list[float | None]] | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def _clean(v: float | None) -> float | None:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return None
    return float(v)


@dataclass
class PlanResult:
    """Everything a planner run produces.

    Attributes
    ----------
    status : Status
    path : list of (x, y)
        The path from start to goal (empty unless solved).
    length : float or None
        Sum of step costs of ``path``.
    optimal_length, gap : float or None
        A* optimum under the same move model and ``length / optimal_length - 1``.
    turns, turning_angle : int, float
        Inflection points and total absolute turning angle in degrees (SPEC 9).
    iterations, best_iteration, stable_iteration : int or None
        Iterations run, I_conv and I_stab (SPEC 9), 1-based.
    history : dict of lists
        Per iteration: ``iteration_best``, ``best_so_far``, ``mean`` (``None`` where no ant
        arrived) and ``arrival_rate``.
    """

    status: Status
    algorithm: str
    params: dict[str, Any]
    seed: int | None
    map: str
    connectivity: int
    corner_cutting: bool
    start: tuple[int, int]
    goal: tuple[int, int]
    path: list[tuple[int, int]] = field(default_factory=list)
    length: float | None = None
    optimal_length: float | None = None
    gap: float | None = None
    turns: int | None = None
    turning_angle: float | None = None
    iterations: int | None = None
    best_iteration: int | None = None
    stable_iteration: int | None = None
    runtime_s: float = 0.0
    ant_steps: int = 0
    history: dict[str, list[float | None]] = field(
        default_factory=lambda: {"iteration_best": [], "best_so_far": [], "mean": [],
                                 "arrival_rate": []}
    )
    #: Keys beyond :data:`JSON_KEYS`, present only when an option asks for them
    #: (``smooth_path``: ``unsmoothed_length``, ``unsmoothed_turns``).
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def solved(self) -> bool:
        """Whether a path was found."""
        return self.status is Status.SOLVED

    def to_dict(self) -> dict[str, Any]:
        """The plan JSON (keys :data:`JSON_KEYS`; coordinates as ``[x, y]``, NaN as ``null``)."""
        return {
            "status": self.status.value,
            "algorithm": self.algorithm,
            "params": dict(self.params),
            "seed": self.seed,
            "map": self.map,
            "connectivity": self.connectivity,
            "corner_cutting": self.corner_cutting,
            "start": list(self.start),
            "goal": list(self.goal),
            "path": [[int(x), int(y)] for x, y in self.path],
            "length": _clean(self.length),
            "optimal_length": _clean(self.optimal_length),
            "gap": _clean(self.gap),
            "turns": self.turns,
            "turning_angle": _clean(self.turning_angle),
            "iterations": self.iterations,
            "best_iteration": self.best_iteration,
            "stable_iteration": self.stable_iteration,
            "runtime_s": float(self.runtime_s),
            "ant_steps": int(self.ant_steps),
            "history": {k: [_clean(v) for v in vals] for k, vals in self.history.items()},
            **self.extra,
        }
