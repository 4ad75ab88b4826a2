"""Simulated VDA 5050 vehicles over MQTT (paho-mqtt): accept orders, drive the base, report.

Each vehicle is its own MQTT client ``sim-<serialNumber>`` with a last will
(``connection: CONNECTIONBROKEN``, QoS 1, retained) and publishes ``connection: ONLINE`` when up.
It accepts an order whose first node is where it stands (a new ``orderId``) or an update that
stitches on its last base node, drives released edges at ``min(speed, maxSpeed)`` with random
delays, and publishes ``state`` when it leaves a node (``driving: true``, holding both ends),
when it reaches one, and at least once a second. ``cancelOrder`` stops it at the next node.
Simulated time runs ``time_scale`` times faster than real time.
"""

from __future__ import annotations

import json
import threading
import time
from typing import Any

import numpy as np

from agvplan.roadmap.graph import Roadmap
from agvplan.vda5050.mqtt import connect_client, topic
from agvplan.vda5050.orders import Header

__all__ = ["SimVehicle"]


class SimVehicle:
    """One simulated vehicle standing at ``start`` (a node id); see the module docstring."""

    def __init__(self, serial: str, manufacturer: str, roadmap: Roadmap, start: str, host: str,
                 port: int, *, speed: float, time_scale: float, rng: np.random.Generator,
                 map_id: str, delay_prob: float = 0.3, delay_max: float = 0.5) -> None:
        self.serial, self.manufacturer, self.roadmap = serial, manufacturer, roadmap
        self.speed, self.time_scale, self.rng, self.map_id = speed, time_scale, rng, map_id
        self.delay_prob, self.delay_max = delay_prob, delay_max
        self.header = Header(manufacturer)
        self.last_node, self.last_seq = start, 0
        self.order_id, self.update_id = "", 0
        self.nodes: list[dict[str, Any]] = []  # not yet reached, in order
        self.edges: list[dict[str, Any]] = []
        self.actions: list[dict[str, Any]] = []
        self.driving = False
        self.cancel_pending: str | None = None
        self.lock = threading.RLock()
        self.stop_event = threading.Event()
        self.wake = threading.Event()  # set when an order or instant action arrives
        self.host, self.port = host, port
        self.client: Any = None
        self.thread: threading.Thread | None = None
        self._last_state = 0.0

    # ------------------------------------------------------------------ MQTT
    def start(self) -> None:
        will = self._connection("CONNECTIONBROKEN")
        self.client = connect_client(
            f"sim-{self.serial}", self.host, self.port,
            will=(topic(self.manufacturer, self.serial, "connection"), will),
        )
        self.client.on_message = self._on_message
        acked = threading.Event()
        self.client.on_subscribe = lambda *args: acked.set()
        self.client.subscribe([(topic(self.manufacturer, self.serial, t), 0) for t in ("order", "instantActions")])
        acked.wait(5.0)  # ONLINE only once the broker has the subscriptions
        self.client.publish(topic(self.manufacturer, self.serial, "connection"),
                            self._connection("ONLINE"), qos=1, retain=True)
        self.publish_state()
        self.thread = threading.Thread(target=self._drive, name=f"sim-{self.serial}", daemon=True)
        self.thread.start()

    def stop(self) -> None:
        """Go offline in a coordinated way."""
        self.stop_event.set()
        self.wake.set()
        if self.thread:
            self.thread.join(2.0)
        if self.client is not None:
            self.client.publish(topic(self.manufacturer, self.serial, "connection"),
                                self._connection("OFFLINE"), qos=1, retain=True).wait_for_publish(2.0)
            self.client.disconnect()
            self.client.loop_stop()

    def drop(self) -> None:
        """Vanish without a goodbye: the socket closes and the broker sends the last will."""
        self.stop_event.set()
        self.wake.set()
        if self.thread:
            self.thread.join(2.0)
        if self.client is not None:
            sock = self.client.socket()
            self.client.loop_stop()
            if sock is not None:
                sock.close()

    def _connection(self, state: str) -> str:
        msg = self.header(self.serial, "connection")
        msg["connectionState"] = state
        return json.dumps(msg)

    def _on_message(self, client: Any, userdata: Any, message: Any) -> None:
        try:
            msg = json.loads(message.payload)
        except (json.JSONDecodeError, UnicodeDecodeError):
            return
        with self.lock:
            if message.topic.endswith("/order"):
                self._accept(msg)
            elif message.topic.endswith("/instantActions"):
                for act in msg.get("actions", []):
                    if act.get("actionType") == "cancelOrder":
                        self.cancel_pending = act.get("actionId", "cancel")
                        self.actions = [{"actionId": self.cancel_pending, "actionType": "cancelOrder",
                                         "actionStatus": "RUNNING"}]
        self.wake.set()
        self.publish_state()

    def _accept(self, msg: dict[str, Any]) -> None:
        nodes, edges = msg.get("nodes", []), msg.get("edges", [])
        if not nodes:
            return
        first = nodes[0]
        if msg.get("orderId") != self.order_id:
            if first["nodeId"] != self.last_node or self.nodes:
                return  # not trivially reachable, or still busy: rejected
            self.order_id, self.update_id = msg["orderId"], msg["orderUpdateId"]
            self.last_seq = first["sequenceId"]
            self.nodes, self.edges, self.actions = list(nodes[1:]), list(edges), []
            return
        if msg.get("orderUpdateId", -1) <= self.update_id:
            return
        base = [n for n in self.nodes if n["released"]]
        stitch = base[-1] if base else {"nodeId": self.last_node, "sequenceId": self.last_seq}
        if (first["nodeId"], first["sequenceId"]) != (stitch["nodeId"], stitch["sequenceId"]):
            return
        keep = [n for n in self.nodes if n["released"]]
        keep_e = [e for e in self.edges if e["released"]]
        self.nodes = keep + list(nodes[1:])
        self.edges = keep_e + list(edges)
        self.update_id = msg["orderUpdateId"]

    # ------------------------------------------------------------------ driving
    def _drive(self) -> None:
        while not self.stop_event.is_set():
            with self.lock:
                step = None
                if self.cancel_pending is not None:
                    self.nodes, self.edges = [], []
                    self.actions = [{"actionId": self.cancel_pending, "actionType": "cancelOrder",
                                     "actionStatus": "FINISHED"}]
                    self.cancel_pending = None
                    cancelled = True
                else:
                    cancelled = False
                    if self.nodes and self.edges and self.nodes[0]["released"] and self.edges[0]["released"]:
                        step = (self.nodes[0], self.edges[0])
                        self.driving = True
            if cancelled:
                self.publish_state()
                continue
            if step is None:
                if time.monotonic() - self._last_state >= 1.0:
                    self.publish_state()
                self.wake.wait(max(0.0, 1.0 - (time.monotonic() - self._last_state)))
                self.wake.clear()
                continue
            node, edge = step
            self.publish_state()  # leaving: holds both ends from now on
            length = float(edge.get("length", self.roadmap.straight_line(edge["startNodeId"], edge["endNodeId"])))
            v = min(self.speed, float(edge.get("maxSpeed", self.speed)))
            delay = self.rng.uniform(0, self.delay_max) if self.rng.random() < self.delay_prob else 0.0
            self.stop_event.wait(length / v * (1 + delay) / self.time_scale)
            with self.lock:
                self.last_node, self.last_seq = node["nodeId"], node["sequenceId"]
                self.nodes.pop(0)
                self.edges.pop(0)
                self.driving = False
            self.publish_state()

    def state(self) -> dict[str, Any]:
        """The ``state`` message now."""
        n = self.roadmap.node(self.last_node)
        msg = self.header(self.serial, "state")
        msg.update({
            "orderId": self.order_id, "orderUpdateId": self.update_id, "zoneSetId": "",
            "lastNodeId": self.last_node, "lastNodeSequenceId": self.last_seq,
            "nodeStates": [{"nodeId": x["nodeId"], "sequenceId": x["sequenceId"], "released": x["released"]}
                           for x in self.nodes],
            "edgeStates": [{"edgeId": x["edgeId"], "sequenceId": x["sequenceId"], "released": x["released"]}
                           for x in self.edges],
            "driving": self.driving, "paused": False, "newBaseRequest": False,
            "distanceSinceLastNode": 0.0, "operatingMode": "AUTOMATIC",
            "agvPosition": {"x": n.x, "y": n.y, "theta": 0.0, "mapId": n.map_id or self.map_id,
                            "positionInitialized": True},
            "velocity": {"vx": 0.0, "vy": 0.0, "omega": 0.0},
            "loads": [], "actionStates": list(self.actions),
            "batteryState": {"batteryCharge": 100.0, "charging": False},
            "errors": [], "information": [],
            "safetyState": {"eStop": "NONE", "fieldViolation": False},
        })
        return msg

    def publish_state(self) -> None:
        with self.lock:
            payload = json.dumps(self.state())
            self._last_state = time.monotonic()
            if self.client is not None:
                self.client.publish(topic(self.manufacturer, self.serial, "state"), payload, qos=0)
