"""The fleet YAML's optional ``vda5050:`` section, and fleets on roadmaps for the master.

Fleet YAML (``agvplan fleet``'s format; ``map`` may also be a LIF or openTCS file, and then
``start`` / goals are node or station ids)::

    map: terminal.map
    agvs:
      - {id: agv0, start: [2, 5], goals: [[10, 2], {cell: [20, 14], service: 3}]}
    vda5050:
      manufacturer: agvplan
      map_id: terminal        # nodePosition.mapId (default: the map's name)
      cell_size: 4.0          # metres per grid cell
      speed: 2.0              # m/s of the vehicles
      tick: 0.1               # s per tick of the time model
      vehicle_type: null

Service and release times of a grid fleet are in steps; one step is ``cell_size / speed`` s.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field, ValidationError

from agvplan.errors import InputError
from agvplan.io.yamlfile import read_yaml_mapping
from agvplan.options import Options, build_options, validation_message
from agvplan.roadmap.fleet import RoadFleetResult, RoadMission, plan_roadmap_fleet
from agvplan.roadmap.graph import Roadmap, grid_node_id
from agvplan.vda5050.plan import resolve_roadmap

__all__ = ["Vda5050Options", "RoadFleet", "load_vda_fleet", "load_target", "uses_roadmap", "plan_fleet_file", "check_serial"]

_SERIAL = re.compile(r"^[A-Za-z0-9_.:\-]+$")


class Vda5050Options(Options):
    """The ``vda5050`` section."""

    manufacturer: str = Field("agvplan", description="VDA 5050 manufacturer (topic level)")
    map_id: str = Field("", description="nodePosition.mapId (default: the map's name)")
    cell_size: float = Field(1.0, gt=0, description="metres per grid cell")
    speed: float = Field(1.0, gt=0, description="vehicle speed in m/s")
    tick: float = Field(0.1, gt=0, description="seconds per tick of the time model")
    vehicle_type: str | None = Field(None, description="vehicle type on LIF maps")


class RoadFleet:
    """A roadmap, the missions on it and the VDA 5050 options."""

    def __init__(self, roadmap: Roadmap, missions: list[RoadMission], options: Vda5050Options,
                 source: str = "", map_ref: str = "", grid: bool = False) -> None:
        self.roadmap, self.missions, self.options, self.source = roadmap, missions, options, source
        #: the map file (as a schedule's ``map`` names it) and whether it is a grid
        self.map_ref, self.grid = map_ref or source, grid


def check_serial(agv_id: str) -> str:
    """AGV ids become VDA 5050 serial numbers: only ``A-Z a-z 0-9 _ . : -`` (VDA 5050 6.3)."""
    if not _SERIAL.match(agv_id):
        raise InputError(f"AGV id {agv_id!r} is not a valid VDA 5050 serialNumber (A-Z a-z 0-9 _ . : -)")
    return agv_id


def _place(value: Any, grid: bool, what: str) -> str:
    if grid:
        if isinstance(value, dict):
            value = value.get("cell")
        if not (isinstance(value, (list, tuple)) and len(value) == 2 and all(isinstance(v, int) for v in value)):
            raise InputError(f"{what}: expected a cell [x, y], got {value!r}")
        return grid_node_id(int(value[0]), int(value[1]))
    if isinstance(value, dict):
        value = value.get("node", value.get("station"))
    if not isinstance(value, str):
        raise InputError(f"{what}: expected a node or station id, got {value!r}")
    return value


def load_vda_fleet(path: str | Path, overrides: dict[str, Any] | None = None) -> RoadFleet:
    """Read a fleet YAML with an optional ``vda5050`` section into a :class:`RoadFleet`."""
    from agvplan.roadmap import is_roadmap_file

    path = Path(path)
    data = read_yaml_mapping(path, "fleet")
    section = data.pop("vda5050", None) or {}
    try:
        opts = build_options(Vda5050Options, "vda5050", section, overrides or {})
    except ValidationError as exc:
        raise InputError(f"{path}: {validation_message('vda5050', exc)}") from None
    if not isinstance(data.get("map"), str) or not isinstance(data.get("agvs"), list) or not data["agvs"]:
        raise InputError(f"{path}: a fleet needs 'map' and a non-empty 'agvs' list")
    map_ref = data["map"]
    grid = not is_roadmap_file(path.parent / map_ref) and not is_roadmap_file(map_ref)
    roadmap = resolve_roadmap(map_ref, path.parent, opts.cell_size)
    step = opts.cell_size / opts.speed if grid else 1.0
    missions = []
    for i, a in enumerate(data["agvs"]):
        if not isinstance(a, dict) or "id" not in a or "start" not in a or not a.get("goals"):
            raise InputError(f"{path}: agvs[{i}] needs id, start and goals")
        aid = check_serial(str(a["id"]))
        goals = [_place(g, grid, f"{path}: AGV {aid} goal {j}") for j, g in enumerate(a["goals"])]
        services = [float(g.get("service", 0)) * step if isinstance(g, dict) else 0.0 for g in a["goals"]]
        missions.append(RoadMission(aid, _place(a["start"], grid, f"{path}: AGV {aid} start"), goals,
                                    services, float(a.get("release", 0)) * step,
                                    vehicle_type=a.get("vehicle_type", opts.vehicle_type)))
    if not opts.map_id:
        opts.map_id = roadmap.name
    ref = str(path.parent / map_ref) if (path.parent / map_ref).exists() else map_ref
    return RoadFleet(roadmap, missions, opts, str(path), ref, grid)


def load_target(target: str | Path, vehicles: int = 4, seed: int = 0) -> RoadFleet:
    """A fleet YAML, or a LIF / openTCS file with ``vehicles`` AGVs on random missions (two
    stations each, then back to the start)."""
    from agvplan.roadmap import is_roadmap_file, load_roadmap

    p = Path(target)
    if p.suffix.lower() in (".yaml", ".yml"):
        return load_vda_fleet(p)
    if not is_roadmap_file(p):
        raise InputError(f"{p}: give a fleet YAML, a LIF file or an openTCS plant model")
    rm = load_roadmap(p)
    if vehicles < 1:
        raise InputError(f"--vehicles must be >= 1, got {vehicles}")
    stations = sorted(rm.stations)
    busy = {n for s in stations for n in rm.stations[s]}
    free = [n.id for n in rm.nodes if n.id not in busy]
    if not stations or len(free) < vehicles:
        raise InputError(f"{p}: needs stations and {vehicles} nodes off the stations for {vehicles} vehicles")
    rng = np.random.default_rng(seed)
    types = sorted(rm.vehicle_types())
    starts = [free[i] for i in rng.choice(len(free), size=vehicles, replace=False)]
    missions = [RoadMission(f"agv{k}", s, [stations[int(rng.integers(len(stations)))] for _ in range(2)] + [s],
                            [2.0, 2.0, 0.0], vehicle_type=types[0] if types else None)
                for k, s in enumerate(starts)]
    return RoadFleet(rm, missions, Vda5050Options(map_id=rm.name), str(p))


def uses_roadmap(target: str | Path) -> bool:
    """Whether ``target`` is a LIF / openTCS file, or a fleet YAML whose ``map`` is one."""
    from agvplan.roadmap import is_roadmap_file

    p = Path(target)
    if p.suffix.lower() not in (".yaml", ".yml"):
        return is_roadmap_file(p)
    if not p.is_file():
        return False
    ref = read_yaml_mapping(p, "fleet").get("map")
    return isinstance(ref, str) and (is_roadmap_file(p.parent / ref) or is_roadmap_file(ref))


def plan_fleet_file(target: str | Path, *, vehicles: int = 4, seed: int = 0) -> RoadFleetResult:
    """Plan a fleet YAML (grid or roadmap map) or a LIF / openTCS file (``vehicles`` AGVs on
    random station missions) on its roadmap; ``.to_dict()`` is the schedule JSON."""
    fleet = load_target(target, vehicles, seed)
    o = fleet.options
    result = plan_roadmap_fleet(fleet.roadmap, fleet.missions, tick=o.tick, speed=o.speed,
                                vehicle_type=o.vehicle_type, map_ref=fleet.map_ref)
    result.cell_size = o.cell_size if fleet.grid else None
    return result
