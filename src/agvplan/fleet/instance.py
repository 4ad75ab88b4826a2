"""Fleet problem instances: MovingAI MAPF scenarios and fleet YAML files (issue 5, point 4).

Fleet YAML (paths relative to the YAML file)::

    map: terminal.map          # any format agvplan.load_map reads, or a built-in map name
    connectivity: 8            # 8 (default) or 4
    agvs:
      - id: agv0
        start: [2, 5]
        release: 0             # steps; the AGV waits at its start until then
        goals:                 # visited in order; the AGV parks at the last one
          - {cell: [10, 2], service: 3}
          - [20, 14]           # shorthand: service 0

A MAPF scenario gives ``--agents N``: the first N rows, 4-connected by default (the benchmark's
convention), one goal each, release 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from agvplan.api import resolve_map
from agvplan.errors import InputError
from agvplan.grid import GridMap
from agvplan.io.maps import load_map
from agvplan.io.movingai import read_scen
from agvplan.io.yamlfile import read_yaml_mapping

__all__ = ["AgentSpec", "FleetInstance", "load_scen_instance", "load_fleet_yaml", "make_instance"]

Cell = tuple[int, int]


@dataclass
class AgentSpec:
    """One AGV: ``goals`` visited in order with ``services[i]`` steps at goal i, parked at the last."""

    id: str | int
    start: Cell
    goals: list[Cell]
    services: list[int] = field(default_factory=list)
    release: int = 0

    @property
    def goal(self) -> Cell:
        """The final goal (where the AGV parks)."""
        return self.goals[-1]


@dataclass
class FleetInstance:
    """A map with its move model and the AGVs to plan."""

    grid: GridMap
    agents: list[AgentSpec]
    map_path: str = ""


def make_instance(grid: GridMap, agents: list[AgentSpec], map_path: str = "") -> FleetInstance:
    """Validate and build an instance: cells free, starts distinct, final goals distinct."""
    if not agents:
        raise InputError("the fleet has no AGVs")
    seen_start: dict[Cell, Any] = {}
    seen_goal: dict[Cell, Any] = {}
    ids: set[Any] = set()
    for a in agents:
        if a.id in ids:
            raise InputError(f"duplicate AGV id {a.id!r}")
        ids.add(a.id)
        a.start = grid.check_cell(a.start, f"AGV {a.id} start")
        if not a.goals:
            raise InputError(f"AGV {a.id} has no goal")
        a.goals = [grid.check_cell(g, f"AGV {a.id} goal {i}") for i, g in enumerate(a.goals)]
        if not a.services:
            a.services = [0] * len(a.goals)
        if len(a.services) != len(a.goals) or any(s < 0 for s in a.services):
            raise InputError(f"AGV {a.id}: one non-negative service time per goal expected")
        if a.release < 0:
            raise InputError(f"AGV {a.id}: release time must be >= 0, got {a.release}")
        if a.start in seen_start:
            raise InputError(
                f"AGVs {seen_start[a.start]!r} and {a.id!r} have the same start {a.start}"
            )
        seen_start[a.start] = a.id
        if a.goal in seen_goal:
            raise InputError(
                f"AGVs {seen_goal[a.goal]!r} and {a.id!r} have the same final goal {a.goal}"
            )
        seen_goal[a.goal] = a.id
    return FleetInstance(grid, agents, map_path)


def load_scen_instance(
    map_path: str | Path, scen_path: str | Path, n_agents: int, *, connectivity: int = 4
) -> FleetInstance:
    """The first ``n_agents`` rows of a MovingAI MAPF ``.scen`` on ``map_path``."""
    grid = load_map(map_path, connectivity=connectivity)
    rows = read_scen(scen_path)
    if n_agents < 1:
        raise InputError(f"--agents must be at least 1, got {n_agents}")
    if n_agents > len(rows):
        raise InputError(f"{scen_path}: asked for {n_agents} agents, the scen has {len(rows)} rows")
    agents = []
    for r in rows[:n_agents]:
        if (r.map_width, r.map_height) != (grid.width, grid.height):
            raise InputError(
                f"{scen_path}: row {r.row + 1} is for a {r.map_width}x{r.map_height} map, "
                f"{Path(map_path).name} is {grid.width}x{grid.height}"
            )
        agents.append(AgentSpec(id=r.row, start=r.start, goals=[r.goal]))
    return make_instance(grid, agents, str(map_path))


class _GoalModel(BaseModel):
    model_config = ConfigDict(extra="forbid")
    cell: tuple[int, int]
    service: int = Field(0, ge=0, le=100_000)


class _AgvModel(BaseModel):
    model_config = ConfigDict(extra="forbid")
    id: str | int
    start: tuple[int, int]
    goals: list[_GoalModel] = Field(min_length=1)
    release: int = Field(0, ge=0, le=100_000)

    @field_validator("goals", mode="before")
    @classmethod
    def _shorthand(cls, v: Any) -> Any:
        if isinstance(v, list):
            return [{"cell": g} if isinstance(g, (list, tuple)) else g for g in v]
        return v


class _FleetModel(BaseModel):
    model_config = ConfigDict(extra="forbid")
    map: str
    connectivity: int = 8
    corner_cutting: bool = False
    agvs: list[_AgvModel] = Field(min_length=1)


def load_fleet_yaml(path: str | Path, *, connectivity: int | None = None) -> FleetInstance:
    """Read a fleet YAML (see the module docstring); ``connectivity`` overrides the file's."""
    path = Path(path)
    data = read_yaml_mapping(path, "fleet")
    try:
        model = _FleetModel.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err.get("loc", ()))
        raise InputError(f"{path}: field {loc or '?'}: {err.get('msg', 'invalid')}") from None
    moves = {
        "connectivity": connectivity or model.connectivity,
        "corner_cutting": model.corner_cutting,
    }
    grid = resolve_map(model.map, path.parent, **moves)
    map_path = Path(model.map)
    if not map_path.is_absolute() and (path.parent / map_path).exists():
        map_path = path.parent / map_path
    agents = [
        AgentSpec(
            id=a.id,
            start=a.start,
            goals=[g.cell for g in a.goals],
            services=[g.service for g in a.goals],
            release=a.release,
        )
        for a in model.agvs
    ]
    return make_instance(grid, agents, str(map_path))


def dump_fleet_yaml(instance: FleetInstance, path: str | Path, map_ref: str) -> None:
    """Write ``instance`` as a fleet YAML whose ``map`` entry is ``map_ref`` (atomic)."""
    from agvplan.io.atomic import atomic_write_text

    data = {
        "map": map_ref,
        "connectivity": instance.grid.connectivity,
        "agvs": [
            {
                "id": a.id,
                "start": list(a.start),
                "release": a.release,
                "goals": [{"cell": list(g), "service": s} for g, s in zip(a.goals, a.services, strict=False)],
            }
            for a in instance.agents
        ],
    }
    atomic_write_text(path, yaml.safe_dump(data, sort_keys=False, default_flow_style=None))
