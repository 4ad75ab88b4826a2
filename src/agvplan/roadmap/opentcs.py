"""openTCS plant model import (``<model>`` XML, as openTCS 5-6 write it; Demo-01 is version 7.0.0).

Points become nodes (``positionX/Y`` in mm -> m), paths become edges (``length`` mm -> m,
``maxVelocity`` mm/s -> m/s; a path with ``maxReverseVelocity > 0`` also gives the reverse
edge; a ``locked`` path or one with zero speed both ways is left out), and locations with
links become stations whose interaction nodes are the linked points. openTCS paths name no
vehicle types: the edges are open to every type. :func:`opentcs_vehicles` lists the model's
vehicles and :func:`opentcs_parking` its parking positions.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from agvplan.errors import InputError
from agvplan.roadmap.graph import RoadEdge, Roadmap, RoadNode

__all__ = ["load_opentcs", "opentcs_vehicles", "opentcs_parking"]


def _root(path: Path) -> ET.Element:
    try:
        root = ET.parse(path).getroot()
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    except ET.ParseError as exc:
        raise InputError(f"{path}: not a valid XML file: {exc}") from None
    if root.tag != "model":
        raise InputError(f"{path}: not an openTCS plant model (root element <{root.tag}>)")
    return root


def _num(el: ET.Element, key: str, path: Path, default: str | None = None) -> float:
    raw = el.get(key, default)
    try:
        return float(raw)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"{path}: <{el.tag} name={el.get('name')!r}>: bad {key}={raw!r}") from None


def load_opentcs(path: str | Path) -> Roadmap:
    """Read an openTCS plant model into a :class:`Roadmap` (see the module docstring)."""
    path = Path(path)
    root = _root(path)
    map_id = root.get("name") or path.stem
    nodes = [
        RoadNode(p.get("name", ""), _num(p, "positionX", path) / 1000.0,
                 _num(p, "positionY", path) / 1000.0, map_id)
        for p in root.findall("point")
    ]
    edges = []
    for p in root.findall("path"):
        name = p.get("name", "")
        src, dst = p.get("sourcePoint", ""), p.get("destinationPoint", "")
        if p.get("locked", "false") == "true":
            continue
        length = _num(p, "length", path) / 1000.0
        fwd = _num(p, "maxVelocity", path, "0") / 1000.0
        rev = _num(p, "maxReverseVelocity", path, "0") / 1000.0
        if length <= 0:
            raise InputError(f"{path}: path {name!r} has length {length * 1000:g} mm")
        if fwd > 0:
            edges.append(RoadEdge(name, src, dst, length, fwd))
        if rev > 0:
            edges.append(RoadEdge(f"{name} (reverse)", dst, src, length, rev))
    stations = {}
    for loc in root.findall("location"):
        links = [lk.get("point", "") for lk in loc.findall("link")]
        if links and loc.get("locked", "false") != "true":
            stations[loc.get("name", "")] = links
    return Roadmap(nodes, edges, stations, name=map_id)


def opentcs_vehicles(path: str | Path) -> list[dict[str, float | str]]:
    """The model's vehicles: ``name`` and ``max_speed`` (m/s)."""
    path = Path(path)
    return [
        {"name": v.get("name", ""), "max_speed": _num(v, "maxVelocity", path, "1000") / 1000.0}
        for v in _root(path).findall("vehicle")
    ]


def opentcs_parking(path: str | Path) -> list[str]:
    """Names of the points of type ``PARK_POSITION``."""
    return [p.get("name", "") for p in _root(Path(path)).findall("point")
            if p.get("type") == "PARK_POSITION"]
