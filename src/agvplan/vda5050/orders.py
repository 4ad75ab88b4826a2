"""VDA 5050 2.1 orders from a plan: one order per AGV mission, base released by dependencies.

Order ``orderId = "<agv>-m<mission>"`` (``-r<n>`` after the n-th re-plan) lists the mission's
stays as nodes (``sequenceId`` 0, 2, 4, ...; ``nodePosition`` x, y, theta = heading of the edge
leaving the node, or entering it at the end, and ``mapId``) and the moves between them as edges
(``sequenceId`` 1, 3, ...; ``maxSpeed`` = the edge's limit or the vehicle speed, ``length``).
The base is the longest prefix of stays whose dependencies (:func:`~agvplan.vda5050.plan.predecessors`)
have cleared; the rest travels as horizon. Each time the base grows, an order update
(``orderUpdateId`` + 1) starts at the last base node sent before (the stitching node, resent
unchanged) and carries the rest of the mission.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

from agvplan.roadmap.graph import Roadmap
from agvplan.vda5050.plan import AgvRun, edge_between, predecessors

__all__ = ["VERSION", "Header", "OrderFactory", "offline_messages", "timestamp"]

VERSION = "2.1.0"


def timestamp(t: float | None = None) -> str:
    """ISO 8601 UTC with milliseconds, e.g. ``2017-04-15T11:40:03.123Z``."""
    d = datetime.now(UTC) if t is None else datetime.fromtimestamp(t, UTC)
    return d.strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3] + "Z"


class Header:
    """Header fields per (serial number, topic) with a ``headerId`` counting from 0."""

    def __init__(self, manufacturer: str) -> None:
        self.manufacturer = manufacturer
        self._next: dict[tuple[str, str], int] = {}

    def __call__(self, serial: str, topic: str, t: float | None = None) -> dict[str, Any]:
        k = (serial, topic)
        hid = self._next.get(k, 0)
        self._next[k] = hid + 1
        return {"headerId": hid, "timestamp": timestamp(t), "version": VERSION,
                "manufacturer": self.manufacturer, "serialNumber": serial}


@dataclass
class OrderFactory:
    """Builds order and instantActions messages for the runs on ``roadmap``."""

    roadmap: Roadmap
    runs: list[AgvRun]
    header: Header
    map_id: str
    speed: float = 1.0
    vehicle_type: str | None = None

    def __post_init__(self) -> None:
        self.pred = predecessors(self.runs)
        self._nodes: dict[tuple[int, int], list[dict[str, Any]]] = {}
        self._edges: dict[tuple[int, int], list[dict[str, Any]]] = {}

    def order_id(self, a: int, m: int, replan: int = 0) -> str:
        base = f"{self.runs[a].id}-m{m}"
        return base if replan == 0 else f"{base}-r{replan}"

    def releasable(self, a: int, k: int, progress: list[int]) -> bool:
        """Whether stay ``k`` of AGV ``a`` may enter the base given each AGV's reached stay."""
        dep = self.pred.get((a, k))
        return dep is None or progress[dep[0]] > dep[1]

    def base_end(self, a: int, m: int, progress: list[int], current: int) -> int:
        """Last stay of mission ``m`` that can be in the base (a prefix from ``current``)."""
        mission = self.runs[a].missions[m]
        k = current
        while k < mission.last and self.releasable(a, k + 1, progress):
            k += 1
        return k

    def _node(self, a: int, m: int, k: int, released: bool) -> dict[str, Any]:
        run, mission = self.runs[a], self.runs[a].missions[m]
        n = self.roadmap.node(run.nodes[k])
        pos: dict[str, Any] = {"x": n.x, "y": n.y, "mapId": n.map_id or self.map_id}
        if mission.last > mission.first:
            u, v = (k, k + 1) if k < mission.last else (k - 1, k)
            a_, b_ = self.roadmap.node(run.nodes[u]), self.roadmap.node(run.nodes[v])
            pos["theta"] = math.atan2(b_.y - a_.y, b_.x - a_.x)
        return {"nodeId": n.id, "sequenceId": 2 * (k - mission.first), "released": released,
                "nodePosition": pos, "actions": []}

    def _edge(self, a: int, m: int, k: int, released: bool) -> dict[str, Any]:
        run, mission = self.runs[a], self.runs[a].missions[m]
        e = edge_between(self.roadmap, run.nodes[k], run.nodes[k + 1])
        limit = e.speed_limit(self.vehicle_type)
        return {"edgeId": e.id, "sequenceId": 2 * (k - mission.first) + 1, "released": released,
                "startNodeId": e.start, "endNodeId": e.end,
                "maxSpeed": self.speed if limit is None else min(limit, self.speed),
                "length": e.length, "actions": []}

    def prepare(self, a: int, m: int | None = None) -> None:
        """Build the nodes and edges of mission ``m`` of AGV ``a`` (all its missions if ``None``)
        once; messages then only set the ``released`` flags."""
        for mm in range(len(self.runs[a].missions)) if m is None else (m,):
            if (a, mm) in self._nodes:
                continue
            mission = self.runs[a].missions[mm]
            self._nodes[(a, mm)] = [self._node(a, mm, k, False) for k in range(mission.first, mission.last + 1)]
            self._edges[(a, mm)] = [self._edge(a, mm, k, False) for k in range(mission.first, mission.last)]

    def order(self, a: int, m: int, first: int, base_last: int, update_id: int,
              replan: int = 0, t: float | None = None) -> dict[str, Any]:
        """Order (update) of mission ``m`` from stay ``first`` with base up to ``base_last``."""
        mission = self.runs[a].missions[m]
        self.prepare(a, m)
        i0 = first - mission.first
        nodes = [n | {"released": mission.first + i <= base_last}
                 for i, n in enumerate(self._nodes[(a, m)]) if i >= i0]
        edges = [e | {"released": mission.first + i + 1 <= base_last}
                 for i, e in enumerate(self._edges[(a, m)]) if i >= i0]
        msg = self.header(self.runs[a].id, "order", t)
        msg.update({"orderId": self.order_id(a, m, replan), "orderUpdateId": update_id,
                    "nodes": nodes, "edges": edges})
        return msg

    def cancel(self, a: int, action_id: str, t: float | None = None) -> dict[str, Any]:
        """``instantActions`` with one ``cancelOrder``."""
        msg = self.header(self.runs[a].id, "instantActions", t)
        msg["actions"] = [{"actionType": "cancelOrder", "actionId": action_id,
                           "blockingType": "HARD", "actionParameters": []}]
        return msg


def offline_messages(factory: OrderFactory, tick: float) -> list[tuple[str, str, dict[str, Any]]]:
    """Every order message of the plan as if it ran on time: ``(serial, topic, message)``.

    A mission's order is sent when the AGV is at its first stay and its service at the last goal
    is over; an update each time a dependency clears and the base grows (plan time, ticks)."""
    runs = factory.runs
    left = {(a, j): runs[a].arrive[j + 1] for a in range(len(runs)) for j in range(len(runs[a].nodes) - 1)}
    events: list[tuple[int, int, str, dict[str, Any]]] = []
    t0 = datetime(2026, 1, 1, tzinfo=UTC).timestamp()
    for a, run in enumerate(runs):
        prev_service = 0
        for m, mission in enumerate(run.missions):
            issued = run.arrive[mission.first] + prev_service if m else 0
            prev_service = mission.service
            rel = []
            for k in range(mission.first + 1, mission.last + 1):
                dep = factory.pred.get((a, k))
                rel.append(0 if dep is None else left.get(dep, 1 << 60))
            times = sorted({max(issued, r) for r in rel if r < 1 << 59} | {issued})
            sent = mission.first
            update = 0
            for t in times:
                last = mission.first
                while last < mission.last and max(issued, rel[last - mission.first]) <= t:
                    last += 1
                if t != issued and last == sent:
                    continue
                msg = factory.order(a, m, sent, last, update, t=t0 + t * tick)
                events.append((t, len(events), run.id, msg))
                sent, update = last, update + 1
    events.sort(key=lambda e: (e[0], e[1]))
    out = []
    renumber = Header(factory.header.manufacturer)
    for _, _, serial, msg in events:  # header ids in send order per vehicle
        msg.update(renumber(serial, "order", None) | {"timestamp": msg["timestamp"]})
        out.append((serial, "order", msg))
    return out
