"""Scenario files (YAML, validated with pydantic; issue 4 item 5).

Example::

    name: forklift-crossing            # optional; default: the file's stem
    map: ../maps/classic_20x20.txt     # path relative to this file; or `builtin: classic`;
                                       # or `grid:` rows of 0/1 (strings or lists)
    connectivity: 8
    corner_cutting: false
    agv: {start: [0, 1], goal: [18, 19]}
    planner: {algorithm: iaca-adpa, seed: 0, params: {ants: 30, iterations: 30}, replan: planner}
    window: {radius: 3, horizon: 3, side_wait_limit: 6, cautious: true, defer_unknown: true,
             pass_first: true, safety_field: true}
    pso: {particles: 30, iterations: 50}
    obstacles:
      - {id: forklift, start: [10, 3], velocity: [0, 1], appear: 2}
      - {id: walker, waypoints: [[5, 8], [6, 8], [7, 8]], appear: 6}
    seed: 0
    max_steps: 120                     # optional; default 4 |P|

Errors (unknown keys, obstacles on static obstacles or off the map, velocities outside
{-1, 0, 1}, waypoints that jump, duplicate ids) raise :class:`~agvplan.errors.InputError` with
one line naming the file and the field.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, cast

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from agvplan.dynamic.config import WindowConfig, window_config
from agvplan.dynamic.obstacles import Obstacle
from agvplan.dynamic.simulate import DEFAULT_PLANNER, SimResult, simulate
from agvplan.errors import InputError
from agvplan.grid import GridMap
from agvplan.io.atomic import atomic_write_text
from agvplan.io.matrix import parse_matrix_text
from agvplan.io.yamlfile import read_yaml_mapping
from agvplan.planners.base import make_planner
from agvplan.planners.pso import PSOParams

if TYPE_CHECKING:
    from pydantic_core import ErrorDetails

__all__ = ["Scenario", "ScenarioSpec", "load_scenario", "parse_scenario", "dump_scenario"]

Pair = tuple[int, int]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class AGVSpec(_Strict):
    start: Pair
    goal: Pair


class PlannerSpec(_Strict):
    algorithm: str = DEFAULT_PLANNER
    seed: int = Field(0, ge=0)
    params: dict[str, Any] | None = None
    replan: Literal["planner", "astar"] = "planner"


class ObstacleSpec(_Strict):
    id: str = Field(min_length=1)
    appear: int = Field(0, ge=0)
    start: Pair | None = None
    velocity: Pair | None = None
    waypoints: list[Pair] | None = None

    @model_validator(mode="after")
    def _shape(self) -> ObstacleSpec:
        if self.waypoints is not None:
            if self.start is not None or self.velocity is not None:
                raise ValueError("give either waypoints or start + velocity, not both")
            if not self.waypoints:
                raise ValueError("waypoints must not be empty")
            for k in range(1, len(self.waypoints)):
                (x0, y0), (x1, y1) = self.waypoints[k - 1], self.waypoints[k]
                if max(abs(x1 - x0), abs(y1 - y0)) > 1:
                    raise ValueError(
                        f"waypoints jump from {[x0, y0]} to {[x1, y1]} (index {k}); "
                        "consecutive waypoints must be at most one king move apart")
        else:
            if self.start is None or self.velocity is None:
                raise ValueError("needs waypoints, or start and velocity")
            if any(c not in (-1, 0, 1) for c in self.velocity):
                raise ValueError(
                    f"velocity {list(self.velocity)} out of range: dx, dy must be -1, 0 or 1")
        return self


class ScenarioSpec(_Strict):
    """The YAML document."""

    name: str | None = None
    description: str | None = None
    map: str | None = None
    builtin: str | None = None
    grid: list[str | list[int]] | None = None
    connectivity: Literal[4, 8] = 8
    corner_cutting: bool = False
    agv: AGVSpec
    planner: PlannerSpec = PlannerSpec()
    window: WindowConfig = WindowConfig()
    pso: PSOParams | None = None
    obstacles: list[ObstacleSpec] = []
    seed: int = Field(0, ge=0)
    max_steps: int | None = Field(None, ge=1, le=100000)

    @model_validator(mode="after")
    def _one_map(self) -> ScenarioSpec:
        given = [k for k in ("map", "builtin", "grid") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of map:, builtin: or grid:")
        if self.pso is not None:  # the top-level pso: is the window's PSO
            if "pso" in self.window.model_fields_set:
                raise ValueError("give the PSO parameters once: pso: or window.pso:")
            self.window = self.window.model_copy(update={"pso": self.pso})
            self.pso = None
        return self


class Scenario:
    """A validated scenario bound to its map."""

    def __init__(self, spec: ScenarioSpec, grid: GridMap, name: str, source: str) -> None:
        self.spec = spec
        self.grid = grid
        self.name = name
        self.source = source
        # pydantic has validated every Pair as a tuple of two ints already
        self.start: Pair = spec.agv.start
        self.goal: Pair = spec.agv.goal
        self.obstacles = [
            Obstacle(id=o.id, appear=o.appear,
                     waypoints=None if o.waypoints is None else tuple(o.waypoints),
                     start=o.start,
                     velocity=(0, 0) if o.velocity is None else o.velocity)
            for o in spec.obstacles
        ]

    @property
    def window(self) -> WindowConfig:
        """The scroll-window settings (``window:``; a top-level ``pso:`` is its PSO)."""
        return self.spec.window

    def run(self, seed: int | None = None, record: bool = False,
            sets: Mapping[str, Mapping[str, Any]] | None = None) -> SimResult:
        """Simulate (``seed`` overrides the scenario's run seed; ``sets`` the window settings,
        as ``{"window": {...}, "pso": {...}}``, see :func:`~agvplan.dynamic.config.window_config`)."""
        s = self.spec
        return simulate(
            self.grid, self.start, self.goal, self.obstacles, name=self.name,
            window=window_config(sets, self.window),
            algorithm=s.planner.algorithm, planner_params=s.planner.params,
            planner_seed=s.planner.seed, replan=s.planner.replan, max_steps=s.max_steps,
            seed=s.seed if seed is None else seed, record=record,
            scenario_info={"source": self.source},
        )


def _loc(err: ErrorDetails) -> str:
    return ".".join(str(p) for p in err.get("loc", ()) if not str(p).startswith("function-")) or "?"


def _grid_from_rows(rows: list, where: str) -> np.ndarray:
    """``grid:`` rows (strings like ``"0010"`` or ``"0 0 1 0"``, or lists of 0/1) as a grid."""
    text = "\n".join(r if isinstance(r, str) else " ".join(str(v) for v in r) for r in rows)
    return parse_matrix_text(text, f"{where}: grid")


def parse_scenario(data: Any, where: str = "scenario", base: Path | None = None,
                   default_name: str = "scenario") -> Scenario:
    """Validate a scenario document (a dict) and load its map."""
    if not isinstance(data, dict):
        raise InputError(f"{where}: expected a mapping at the top level")
    try:
        spec = ScenarioSpec(**data)
    except ValidationError as exc:
        err = exc.errors()[0]
        if err.get("type") == "extra_forbidden":
            raise InputError(f"{where}: unknown key {_loc(err)!r}") from None
        msg = err.get("msg", "invalid").removeprefix("Value error, ")
        raise InputError(f"{where}: {_loc(err)}: {msg}") from None
    except TypeError as exc:
        raise InputError(f"{where}: {exc}") from None
    moves: dict[str, Any] = {"connectivity": spec.connectivity, "corner_cutting": spec.corner_cutting}
    if spec.map is not None:
        from agvplan.api import resolve_map

        grid = resolve_map(spec.map, base, **moves)
    elif spec.builtin is not None:
        from agvplan.api import builtin_map

        grid = builtin_map(spec.builtin, **moves)
    else:
        grid = GridMap(_grid_from_rows(spec.grid or [], where), "grid", **moves)
    name = spec.name or default_name
    try:  # unknown algorithm or parameters: fail before any run
        make_planner(spec.planner.algorithm, **(spec.planner.params or {}))
    except InputError as exc:
        raise InputError(f"{where}: planner: {exc}") from None
    try:
        grid.check_cell(spec.agv.start, "agv.start")
        grid.check_cell(spec.agv.goal, "agv.goal")
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    seen = set()
    for i, o in enumerate(spec.obstacles):
        if o.id in seen:
            raise InputError(f"{where}: obstacles.{i}: duplicate id {o.id!r}")
        seen.add(o.id)
        # ObstacleSpec._shape: start is set when waypoints is not
        cells = o.waypoints if o.waypoints is not None else [cast(Pair, o.start)]
        for k, c in enumerate(cells):
            what = f"obstacles.{i} ({o.id})" + (f" waypoint {k}" if o.waypoints else " start")
            if not grid.in_bounds(*c):
                raise InputError(f"{where}: {what} {list(c)} is outside the "
                                 f"{grid.width}x{grid.height} map")
            if grid.blocked[c[1], c[0]]:
                raise InputError(f"{where}: {what} {list(c)} is on a static obstacle")
        if o.appear == 0 and tuple(cells[0]) == tuple(spec.agv.start):
            raise InputError(f"{where}: obstacles.{i} ({o.id}) starts on the AGV's start cell "
                             "at t = 0 (a collision before anything can act)")
        if o.waypoints:
            for k in range(1, len(o.waypoints)):
                (x0, y0), (x1, y1) = o.waypoints[k - 1], o.waypoints[k]
                if x0 != x1 and y0 != y1 and (grid.blocked[y0, x1] or grid.blocked[y1, x0]):
                    raise InputError(f"{where}: obstacles.{i} ({o.id}) waypoint {k} cuts a "
                                     "blocked corner")
    return Scenario(spec, grid, name, where)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file."""
    p = Path(path)
    data = read_yaml_mapping(p, "scenario")
    return parse_scenario(data, str(p), p.parent, p.stem)


def dump_scenario(data: dict[str, Any], path: str | Path) -> None:
    """Write a scenario document atomically (flow style for short lists)."""
    class _Dumper(yaml.SafeDumper):
        pass

    def _list(dumper, seq):
        flow = all(not isinstance(v, (dict, list)) for v in seq) or all(
            isinstance(v, list) and all(not isinstance(x, (dict, list)) for x in v) for v in seq)
        return dumper.represent_sequence("tag:yaml.org,2002:seq", seq, flow_style=flow)

    _Dumper.add_representer(list, _list)
    atomic_write_text(path, yaml.dump(data, Dumper=_Dumper, sort_keys=False))
