"""VDMA LIF 1.0 (Layout Interchange Format) import and export, validated against ``LIF.schema``.

Import (:func:`load_lif`) merges every layout of the file into one :class:`Roadmap`: nodes keep
their ``nodeId``, ``mapId`` and vehicle types (``vehicleTypeNodeProperties``); each edge keeps its
vehicle types with one ``maxSpeed`` per type (``vehicleTypeEdgeProperties``). LIF gives no edge
length: it is the straight distance of the two nodes, or the length of the control polygon of
the edge's trajectory (an upper bound of the NURBS length) when one is given.

Two deviations that the official examples of LIF section 10 themselves contain are accepted
(the prose of section 8 makes them legal, the shipped schema does not): a layout without
``stations`` (optional in 8.3.3) and ``stationHeight`` written as a numeric string. The file is
normalised for those two and then validated against the schema as it is; anything else that
breaks the schema is an :class:`InputError`.
"""

from __future__ import annotations

import json
import math
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import jsonschema

from agvplan.errors import InputError
from agvplan.io.atomic import atomic_write_text
from agvplan.io.textfile import read_json_file
from agvplan.roadmap.graph import RoadEdge, Roadmap, RoadNode

__all__ = ["lif_schema_path", "load_lif", "lif_to_roadmap", "roadmap_to_lif", "dump_lif", "DEFAULT_TYPE"]

#: Vehicle type written for nodes and edges open to every type (LIF needs at least one).
DEFAULT_TYPE = "agvplan.any"


def lif_schema_path() -> Path:
    """``shared/data/lif/json_schemas/LIF.schema`` (env ``AGVPLAN_SHARED`` or beside the checkout)."""
    from agvplan.roadmap.shared import shared_file

    return shared_file("lif", "json_schemas", "LIF.schema")


def _normalise(data: Any) -> Any:
    """Apply the two tolerated deviations of the official examples (module docstring)."""
    if not isinstance(data, dict):
        return data
    for layout in data.get("layouts", []) if isinstance(data.get("layouts"), list) else []:
        if not isinstance(layout, dict):
            continue
        layout.setdefault("stations", [])
        for st in layout["stations"] if isinstance(layout["stations"], list) else []:
            h = st.get("stationHeight") if isinstance(st, dict) else None
            if isinstance(h, str):
                try:
                    st["stationHeight"] = float(h)
                except ValueError:
                    pass  # left as it is: the schema reports it
    return data


def validate_lif(data: Any, source: str = "LIF") -> None:
    """Validate (normalised) LIF data against ``LIF.schema``; :class:`InputError` on the first error."""
    schema = json.loads(lif_schema_path().read_text(encoding="utf-8"))
    validator = jsonschema.Draft7Validator(schema)
    err = next(iter(sorted(validator.iter_errors(data), key=lambda e: list(e.absolute_path))), None)
    if err is not None:
        where = "/".join(str(p) for p in err.absolute_path) or "(top level)"
        raise InputError(f"{source}: does not match LIF.schema at {where}: {err.message}")


def _polygon_length(points: list[dict[str, Any]]) -> float:
    return sum(
        math.hypot(b["x"] - a["x"], b["y"] - a["y"]) for a, b in zip(points, points[1:], strict=False)
    )


def lif_to_roadmap(data: dict[str, Any], name: str = "lif") -> Roadmap:
    """Build a roadmap from LIF data that passed :func:`validate_lif`."""
    nodes: list[RoadNode] = []
    pos: dict[str, tuple[float, float]] = {}
    raw_edges: list[dict[str, Any]] = []
    stations: dict[str, list[str]] = {}
    for layout in data["layouts"]:
        for n in layout["nodes"]:
            types = frozenset(p["vehicleTypeId"] for p in n["vehicleTypeNodeProperties"])
            x, y = float(n["nodePosition"]["x"]), float(n["nodePosition"]["y"])
            nodes.append(RoadNode(n["nodeId"], x, y, n.get("mapId", layout["layoutId"]), types))
            pos[n["nodeId"]] = (x, y)
        raw_edges += layout["edges"]
        for st in layout["stations"]:
            stations[st["stationId"]] = list(st["interactionNodeIds"])
    edges = []
    for e in raw_edges:
        a, b = e["startNodeId"], e["endNodeId"]
        if a not in pos or b not in pos:
            raise InputError(f"{name}: edge {e['edgeId']!r} names an unknown node")
        props = e["vehicleTypeEdgeProperties"]
        length = math.hypot(pos[b][0] - pos[a][0], pos[b][1] - pos[a][1])
        for p in props:
            traj = p.get("trajectory")
            if traj and len(traj.get("controlPoints", [])) >= 2:
                length = max(length, _polygon_length(traj["controlPoints"]))
        speeds = {p["vehicleTypeId"]: (float(p["maxSpeed"]) if "maxSpeed" in p else None) for p in props}
        if length <= 0:
            continue  # an edge that starts and ends on one spot only rotates: no travel
        edges.append(
            RoadEdge(e["edgeId"], a, b, length, None, frozenset(speeds), speeds)
        )
    return Roadmap(nodes, edges, stations, name=name)


def load_lif(path: str | Path) -> Roadmap:
    """Read and validate a LIF file (see the module docstring) into a :class:`Roadmap`."""
    path = Path(path)
    data = _normalise(read_json_file(path, "LIF"))
    validate_lif(data, str(path))
    return lif_to_roadmap(data, name=path.stem)


def roadmap_to_lif(roadmap: Roadmap, *, creator: str = "agvplan") -> dict[str, Any]:
    """LIF data of ``roadmap`` (one layout; types ``None`` become :data:`DEFAULT_TYPE`)."""
    def types(t: frozenset[str] | None) -> list[str]:
        return sorted(t) if t else [DEFAULT_TYPE]

    nodes = [
        {
            "nodeId": n.id,
            "mapId": n.map_id or roadmap.name,
            "nodePosition": {"x": n.x, "y": n.y},
            "vehicleTypeNodeProperties": [{"vehicleTypeId": t} for t in types(n.vehicle_types)],
        }
        for n in roadmap.nodes
    ]
    edges = []
    for e in roadmap.edges:
        props = []
        for t in types(e.vehicle_types):
            p: dict[str, Any] = {"vehicleTypeId": t, "rotationAllowed": True}
            v = e.speed_limit(None if t == DEFAULT_TYPE else t)
            if v is not None:
                p["maxSpeed"] = v
            props.append(p)
        edges.append({"edgeId": e.id, "startNodeId": e.start, "endNodeId": e.end,
                      "vehicleTypeEdgeProperties": props})
    stations = [{"stationId": s, "interactionNodeIds": list(m)} for s, m in roadmap.stations.items()]
    stamp = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%S.%f")[:-4] + "Z"
    return {
        "metaInformation": {"projectIdentification": roadmap.name, "creator": creator,
                            "exportTimestamp": stamp, "lifVersion": "1.0.0"},
        "layouts": [{"layoutId": roadmap.name, "layoutVersion": "1", "nodes": nodes,
                     "edges": edges, "stations": stations}],
    }


def dump_lif(roadmap: Roadmap, path: str | Path) -> Path:
    """Write ``roadmap`` as a LIF file (atomic). Edge lengths other than the straight distance
    are not expressible in LIF without a trajectory and are therefore not kept."""
    return atomic_write_text(path, json.dumps(roadmap_to_lif(roadmap), indent=1) + "\n")
