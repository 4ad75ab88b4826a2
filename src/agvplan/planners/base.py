"""The planner contract and the registry.

A planner is a class with a ``name``, a pydantic ``Params`` model (every option a documented,
validated keyword parameter; unknown names are rejected) and a ``_solve`` hook. The shared
:meth:`Planner.plan` validates the problem, runs the exact A* yardstick for ``optimal_length``,
seeds one ``numpy.random.Generator`` and fills in the path metrics, so every planner reports the
same fields the same way.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, get_args

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError, ValidationInfo, field_validator

from agvplan import metrics
from agvplan.errors import InputError
from agvplan.grid import GridMap
from agvplan.result import PlanResult, Status

__all__ = ["Planner", "PlannerParams", "algorithms", "get_planner", "make_planner", "register", "registry"]

_REGISTRY: dict[str, type[Planner]] = {}


class PlannerParams(BaseModel):
    """Base of every planner's parameter model: unknown names are errors, and numbers must be
    numbers (``True`` is not an ant count, ``"5"`` not an iteration budget; numpy scalars are
    accepted as the numbers they are)."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)

    @field_validator("*", mode="before")
    @classmethod
    def _numbers_are_numbers(cls, value: Any, info: ValidationInfo) -> Any:
        if isinstance(value, np.generic):
            value = value.item()
        field = cls.model_fields.get(info.field_name or "")
        if field is None:
            return value
        kinds = get_args(field.annotation) or (field.annotation,)
        numeric = any(k in (int, float) for k in kinds)
        if numeric and isinstance(value, bool) and bool not in kinds:
            raise ValueError("expected a number, not a boolean")
        if numeric and isinstance(value, str) and str not in kinds:
            raise ValueError("expected a number, not a string")
        return value


def register(cls: type[Planner]) -> type[Planner]:
    """Class decorator: make a planner available under ``cls.name``."""
    if cls.name in _REGISTRY and _REGISTRY[cls.name] is not cls:
        raise RuntimeError(f"planner name {cls.name!r} registered twice")
    _REGISTRY[cls.name] = cls
    return cls


def registry() -> dict[str, type[Planner]]:
    """Registered planners by name (importing :mod:`agvplan.planners` fills it)."""
    import agvplan.planners  # noqa: F401  (registers the built-in planners)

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
        params = []
        for pname, f in cls.Params.model_fields.items():
            ann = f.annotation
            params.append(
                {
                    "name": pname,
                    "default": f.default,
                    "type": getattr(ann, "__name__", str(ann)).replace("typing.", ""),
                    "help": f.description or "",
                }
            )
        return {"name": cls.name, "description": doc[0] if doc else "", "params": params}

    def plan(
        self,
        grid: GridMap,
        start: tuple[int, int],
        goal: tuple[int, int],
        *,
        seed: int | None = 0,
    ) -> PlanResult:
        """Plan a path from ``start`` to ``goal`` on ``grid``.

        Raises :class:`InputError` when start or goal is off the map or blocked. An unreachable
        goal is not an error: the result has status ``no_path``.
        """
        start = grid.check_cell(start, "start")
        goal = grid.check_cell(goal, "goal")
        if seed is not None and (not isinstance(seed, (int, np.integer)) or seed < 0):
            raise InputError(f"seed must be a non-negative integer, got {seed!r}")
        result = PlanResult(
            status=Status.NO_PATH,
            algorithm=self.name,
            params=self.params.model_dump(),
            seed=None if seed is None else int(seed),
            map=grid.name,
            connectivity=grid.connectivity,
            corner_cutting=grid.corner_cutting,
            start=start,
            goal=goal,
        )
        from agvplan.planners.astar import shortest_length

        optimum = shortest_length(grid, start, goal)
        if not math.isfinite(optimum):
            return result
        result.optimal_length = optimum
        if start == goal:  # nothing to plan: every planner returns the one-cell path
            result.status = Status.SOLVED
            result.path = [start]
            result.length, result.turns, result.turning_angle, result.gap = 0.0, 0, 0.0, 0.0
            return result
        rng = np.random.default_rng(seed)
        result = self._solve(grid, start, goal, rng, result)
        if result.path:
            result.length = metrics.path_length(result.path)
            result.turns = metrics.turns(result.path)
            result.turning_angle = metrics.turning_angle(result.path)
            result.gap = metrics.gap(result.length, optimum)
        return result

    def _solve(
        self,
        grid: GridMap,
        start: tuple[int, int],
        goal: tuple[int, int],
        rng: np.random.Generator,
        result: PlanResult,
    ) -> PlanResult:  # pragma: no cover - abstract
        raise NotImplementedError


def algorithms() -> list[dict[str, Any]]:
    """The registered planners with their parameters and defaults (see :meth:`Planner.describe`)."""
    return [cls.describe() for _, cls in sorted(registry().items())]
