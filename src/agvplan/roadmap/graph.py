"""Roadmap maps: a directed graph of nodes in metres, edges with lengths and speeds (issue 14).

A :class:`Roadmap` is the map type of plants described as points and paths (VDMA's LIF, openTCS
plant models) beside the occupancy :class:`~agvplan.grid.GridMap`. Nodes carry an id, a position
``(x, y)`` in metres and a map id; edges are directed, with a length in metres, a maximum speed
in m/s (``None``: no limit) and the vehicle types allowed on them (``None``: every type).
Stations name one or more interaction nodes.

A grid converts through :func:`roadmap_from_grid`: one node per free cell at the cell centre
times the cell size (x to the right, y upwards, cell ``(0, height - 1)`` at the origin), one edge
per legal move.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from agvplan.errors import InputError
from agvplan.grid import DIR_COSTS, DIRECTIONS, GridMap

__all__ = ["RoadNode", "RoadEdge", "Roadmap", "roadmap_from_grid", "grid_node_id"]


@dataclass(frozen=True)
class RoadNode:
    """A roadmap node: id, position in metres, map id and the vehicle types that may use it."""

    id: str
    x: float
    y: float
    map_id: str = ""
    vehicle_types: frozenset[str] | None = None


@dataclass(frozen=True)
class RoadEdge:
    """A directed roadmap edge ``start -> end``.

    ``max_speed`` applies to every allowed type unless ``type_speeds`` names the type (LIF gives
    one speed per vehicle type); ``None`` means no limit.
    """

    id: str
    start: str
    end: str
    length: float
    max_speed: float | None = None
    vehicle_types: frozenset[str] | None = None
    type_speeds: Mapping[str, float | None] = field(default_factory=dict)

    def allows(self, vehicle_type: str | None) -> bool:
        """Whether a vehicle of ``vehicle_type`` may drive this edge (``None``: any vehicle)."""
        return vehicle_type is None or self.vehicle_types is None or vehicle_type in self.vehicle_types

    def speed_limit(self, vehicle_type: str | None) -> float | None:
        """Maximum speed (m/s) for ``vehicle_type`` on this edge; ``None`` if unlimited."""
        if vehicle_type is not None and vehicle_type in self.type_speeds:
            return self.type_speeds[vehicle_type]
        return self.max_speed


class Roadmap:
    """A directed graph of :class:`RoadNode` and :class:`RoadEdge` with named stations.

    Parameters
    ----------
    nodes, edges : iterables
        Node ids must be unique; edge ends must be nodes; lengths must be positive.
    stations : mapping
        Station id -> interaction node ids (at least one each).
    name : str
        A label (usually the file stem); also the default VDA 5050 ``mapId``.
    """

    def __init__(
        self,
        nodes: Iterable[RoadNode],
        edges: Iterable[RoadEdge],
        stations: Mapping[str, list[str]] | None = None,
        name: str = "roadmap",
    ) -> None:
        self.name = str(name)
        self.nodes: list[RoadNode] = list(nodes)
        self.edges: list[RoadEdge] = list(edges)
        self.stations: dict[str, list[str]] = {k: list(v) for k, v in (stations or {}).items()}
        self._index: dict[str, int] = {}
        for i, n in enumerate(self.nodes):
            if n.id in self._index:
                raise InputError(f"roadmap {self.name!r}: duplicate node id {n.id!r}")
            self._index[n.id] = i
        if not self.nodes:
            raise InputError(f"roadmap {self.name!r} has no nodes")
        self._out: list[list[int]] = [[] for _ in self.nodes]
        for k, e in enumerate(self.edges):
            for end in (e.start, e.end):
                if end not in self._index:
                    raise InputError(f"roadmap {self.name!r}: edge {e.id!r} names unknown node {end!r}")
            if not (e.length > 0 and math.isfinite(e.length)):
                raise InputError(f"roadmap {self.name!r}: edge {e.id!r} has length {e.length!r}")
            if e.max_speed is not None and not e.max_speed > 0:
                raise InputError(f"roadmap {self.name!r}: edge {e.id!r} has max speed {e.max_speed!r}")
            if e.start == e.end:
                continue  # a rotation loop on one node carries no travel
            self._out[self._index[e.start]].append(k)
        for sid, members in self.stations.items():
            if not members:
                raise InputError(f"roadmap {self.name!r}: station {sid!r} has no interaction node")
            for m in members:
                if m not in self._index:
                    raise InputError(f"roadmap {self.name!r}: station {sid!r} names unknown node {m!r}")

    def __repr__(self) -> str:
        return (
            f"Roadmap({self.name!r}, nodes={len(self.nodes)}, edges={len(self.edges)}, "
            f"stations={len(self.stations)})"
        )

    @property
    def n_nodes(self) -> int:
        return len(self.nodes)

    def index(self, node_id: str) -> int:
        """Position of node ``node_id`` in :attr:`nodes`."""
        try:
            return self._index[node_id]
        except KeyError:
            raise InputError(f"roadmap {self.name!r} has no node {node_id!r}") from None

    def node(self, node_id: str) -> RoadNode:
        return self.nodes[self.index(node_id)]

    def out_edges(self, i: int) -> list[RoadEdge]:
        """Edges leaving node number ``i``."""
        return [self.edges[k] for k in self._out[i]]

    def vehicle_types(self) -> set[str]:
        """Every vehicle type that a node or edge names."""
        out: set[str] = set()
        for n in self.nodes:
            out |= n.vehicle_types or set()
        for e in self.edges:
            out |= e.vehicle_types or set()
        return out

    def node_allows(self, i: int, vehicle_type: str | None) -> bool:
        types = self.nodes[i].vehicle_types
        return vehicle_type is None or types is None or vehicle_type in types

    def resolve(self, place: str, what: str = "place") -> str:
        """Node id of ``place``: a node id, or a station id (its first interaction node)."""
        if place in self._index:
            return place
        if place in self.stations:
            return self.stations[place][0]
        raise InputError(f"{what} {place!r} is neither a node nor a station of roadmap {self.name!r}")

    def check_vehicle_type(self, vehicle_type: str | None) -> None:
        """:class:`InputError` unless ``vehicle_type`` is ``None`` or named by the roadmap."""
        known = self.vehicle_types()
        if vehicle_type is not None and known and vehicle_type not in known:
            raise InputError(
                f"unknown vehicle type {vehicle_type!r}; roadmap {self.name!r} knows "
                + ", ".join(sorted(known))
            )

    def travel_ticks(self, edge: RoadEdge, speed: float, tick: float, vehicle_type: str | None) -> int:
        """Duration of ``edge`` in ticks: ``ceil(length / min(speed, max speed) / tick)``, >= 1."""
        limit = edge.speed_limit(vehicle_type)
        v = speed if limit is None else min(speed, limit)
        return max(1, math.ceil(edge.length / v / tick - 1e-9))

    def straight_line(self, a: str, b: str) -> float:
        """Euclidean distance in metres between nodes ``a`` and ``b``."""
        na, nb = self.node(a), self.node(b)
        return math.hypot(nb.x - na.x, nb.y - na.y)


def grid_node_id(x: int, y: int) -> str:
    """Node id of grid cell ``(x, y)`` in :func:`roadmap_from_grid`."""
    return f"{x}_{y}"


def roadmap_from_grid(
    grid: GridMap, cell_size: float = 1.0, *, max_speed: float | None = None, map_id: str = ""
) -> Roadmap:
    """The roadmap of ``grid``: free cells at ``((x, H - 1 - y) * cell_size)``, one edge per move.

    Edge lengths are the move costs (1 or sqrt(2)) times ``cell_size``.
    """
    if not cell_size > 0:
        raise InputError(f"cell size must be > 0 m, got {cell_size!r}")
    mid = map_id or grid.name
    h = grid.height
    nodes = [
        RoadNode(grid_node_id(x, y), x * cell_size, (h - 1 - y) * cell_size, mid)
        for y in range(h)
        for x in range(grid.width)
        if not grid.blocked[y, x]
    ]
    edges = []
    table = grid.neighbor_table()
    for n in nodes:
        x, y = (int(s) for s in n.id.split("_"))
        for d in grid.directions():
            if table[grid.index(x, y), d] < 0:
                continue
            dx, dy = DIRECTIONS[d]
            a, b = n.id, grid_node_id(x + dx, y + dy)
            edges.append(RoadEdge(f"{a}-{b}", a, b, float(DIR_COSTS[d]) * cell_size, max_speed))
    return Roadmap(nodes, edges, {}, name=grid.name)
