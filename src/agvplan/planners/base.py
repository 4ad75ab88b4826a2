"""The planner contract and the registry.

A planner is a class with a ``name``, a pydantic ``Params`` model (every option a documented,
validated keyword parameter; unknown names are rejected), declared ``capabilities`` and a
``_search`` hook that returns a :class:`~agvplan.result.SearchRecord`. The shared
:meth:`Planner.plan` (``plan(grid, start, goal, *, seed, time_limit=None)``) validates the
problem, runs the exact A* yardstick for ``optimal_length`` when asked (on by default, off for
inner calls), seeds one ``numpy.random.Generator`` and fills in the path metrics, so every
planner reports the same fields the same way.
"""

from __future__ import annotations

import copy
import math
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel, ValidationError

from agvplan import metrics
from agvplan.errors import InputError
from agvplan.grid import GridMap
from agvplan.options import Options, describe_options
from agvplan.planners.shortest import shortest_length
from agvplan.result import PlanResult, SearchRecord, Status

__all__ = ["Planner", "PlannerParams", "algorithms", "get_planner", "make_planner", "register",
           "registry", "planners_with"]

_REGISTRY: dict[str, type[Planner]] = {}


class PlannerParams(Options):
    """Base of every planner's parameter model (an :class:`~agvplan.options.Options` record):
    unknown names are errors, and numbers must be numbers (``True`` is not an ant count)."""


def register(cls: type[Planner]) -> type[Planner]:
    """Class decorator: make a planner available under ``cls.name``."""
    if cls.name in _REGISTRY and _REGISTRY[cls.name] is not cls:
        raise RuntimeError(f"planner name {cls.name!r} registered twice")
    _REGISTRY[cls.name] = cls
    return cls


def registry() -> dict[str, type[Planner]]:
    """Registered planners by name (importing :mod:`agvplan.planners`, the package of this
    module, registers the built-in ones)."""
    return dict(_REGISTRY)


def get_planner(name: str) -> type[Planner]:
    """The planner class registered as ``name``; :class:`InputError` if there is none."""
    reg = registry()
    if name not in reg:
        raise InputError(f"unknown algorithm {name!r}; known: {', '.join(sorted(reg))}")
    return reg[name]


def make_planner(name: str, **params: Any) -> Planner:
    """Instantiate the planner ``name`` with validated ``params``."""
    return get_planner(name)(**params)


def _validation_message(name: str, exc: ValidationError) -> str:
    err = exc.errors()[0]
    field = ".".join(str(p) for p in err.get("loc", ())) or "?"
    if err.get("type") == "extra_forbidden":
        return f"unknown parameter {field!r} for algorithm {name!r}"
    msg = str(err.get("msg", "invalid")).removeprefix("Value error, ")  # our own validators
    return f"parameter {field!r} of {name!r}: {msg} (got {err.get('input')!r})"


class Planner:
    """Base class of every planner: validated parameters and the shared ``plan`` contract."""

    name: ClassVar[str] = ""
    Params: ClassVar[type[BaseModel]]
    #: What the planner can do, asked instead of probing its parameter names: ``exact``
    #: (returns an optimal path), ``stochastic`` (results depend on the seed), ``anytime``
    #: (stops at a time limit with its best path so far), ``colony`` (an ant colony: ``ants``,
    #: ``iterations`` and the SPEC 3 protocol apply).
    capabilities: ClassVar[frozenset[str]] = frozenset()
    #: The planner's result version: bump it whenever a change alters the results of a seeded
    #: run (a default, the search, the random draws). It is part of every bench run key, so
    #: stored rows of an older version never answer a run of the new one.
    version: ClassVar[int] = 1

    def __init__(self, **params: Any) -> None:
        try:
            self.params = self.Params(**params)
        except ValidationError as exc:
            raise InputError(_validation_message(self.name, exc)) from None
        self._check()

    def _check(self) -> None:
        """Cross-field validation hook (raise :class:`InputError`)."""

    @classmethod
    def describe(cls) -> dict[str, Any]:
        """Name, one-line description and parameters (name, default, type, help)."""
        doc = (cls.__doc__ or "").strip().splitlines()
        params = describe_options(cls.Params)
        return {"name": cls.name, "description": doc[0] if doc else "", "params": params}

    def plan(
        self,
        grid: GridMap,
        start: tuple[int, int],
        goal: tuple[int, int],
        *,
        seed: int | None = 0,
        time_limit: float | None = None,
        yardstick: bool = True,
    ) -> PlanResult:
        """Plan a path from ``start`` to ``goal`` on ``grid``.

        Parameters
        ----------
        seed : int or None
            Seed of the run's one ``numpy.random.Generator``.
        time_limit : float, optional
            Seconds for the search (an ``anytime`` planner returns its best path so far; an
            ``exact`` one always completes). Overrides a ``time_limit`` parameter.
        yardstick : bool
            Also compute the A* optimum (``optimal_length``, ``gap``, ``no_path`` proven
            before the search). Inner calls (fleet legs, re-plans) switch it off; for an
            ``exact`` planner the search is its own yardstick and runs once.

        Raises :class:`InputError` when start or goal is off the map or blocked. An unreachable
        goal is not an error: the result has status ``no_path``.

        Examples
        --------
        >>> from agvplan.api import builtin_map
        >>> r = make_planner("astar").plan(builtin_map("classic"), (0, 1), (18, 19), seed=None)
        >>> r.status.value, round(r.optimal_length, 4), r.gap
        ('solved', 37.0711, 0.0)
        """
        start = grid.check_cell(start, "start")
        goal = grid.check_cell(goal, "goal")
        if seed is not None and (not isinstance(seed, (int, np.integer)) or seed < 0):
            raise InputError(f"seed must be a non-negative integer, got {seed!r}")
        if time_limit is not None and not time_limit > 0:
            raise InputError(f"time_limit must be positive, got {time_limit!r}")
        planner = self._limited(time_limit)
        result = PlanResult(
            status=Status.NO_PATH, algorithm=self.name, params=planner.params.model_dump(),
            seed=None if seed is None else int(seed), map=grid.name,
            connectivity=grid.connectivity, corner_cutting=grid.corner_cutting,
            start=start, goal=goal,
        )
        exact = "exact" in self.capabilities
        if yardstick and not exact:
            result.optimal_length = shortest_length(grid, start, goal)
            if not math.isfinite(result.optimal_length):
                result.optimal_length = None
                return result
        if start == goal:  # nothing to plan: every planner returns the one-cell path
            record = SearchRecord(Status.SOLVED, [start])
        else:
            record = planner._search(grid, start, goal, np.random.default_rng(seed), time_limit)
        _apply(result, record)
        if exact and yardstick and result.solved:
            result.optimal_length = result.length
        if result.path:
            result.gap = metrics.gap(result.length, result.optimal_length)
        return result

    def _limited(self, time_limit: float | None) -> Planner:
        """This planner, or a copy whose ``time_limit`` parameter is ``time_limit``."""
        if time_limit is None or "time_limit" not in type(self.params).model_fields:
            return self
        clone = copy.copy(self)
        clone.params = self.params.model_copy(update={"time_limit": float(time_limit)})
        return clone

    def _search(
        self,
        grid: GridMap,
        start: tuple[int, int],
        goal: tuple[int, int],
        rng: np.random.Generator,
        time_limit: float | None,
    ) -> SearchRecord:  # pragma: no cover - abstract
        """The planner's search from ``start`` to ``goal`` (``start != goal``, both free)."""
        raise NotImplementedError


def _apply(result: PlanResult, record: SearchRecord) -> None:
    """Copy a search record into ``result`` and add the path metrics."""
    result.status = record.status
    result.path = list(record.path)
    result.runtime_s = record.runtime_s
    result.iterations = record.iterations
    result.best_iteration = record.best_iteration
    result.stable_iteration = record.stable_iteration
    result.ant_steps = record.ant_steps
    if record.history is not None:
        result.history = record.history
    result.extra.update(record.extra)
    if result.path:
        result.length = metrics.path_length(result.path)
        result.turns = metrics.turns(result.path)
        result.turning_angle = metrics.turning_angle(result.path)


def planners_with(capability: str) -> list[str]:
    """Names of the registered planners that declare ``capability`` (sorted).

    >>> planners_with("exact")
    ['astar']
    """
    return sorted(n for n, cls in registry().items() if capability in cls.capabilities)


def algorithms() -> list[dict[str, Any]]:
    """The registered planners with their parameters and defaults (see :meth:`Planner.describe`)."""
    return [cls.describe() for _, cls in sorted(registry().items())]
