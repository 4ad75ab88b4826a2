"""Validation of VDA 5050 2.1 messages: the official JSON schemas plus the semantic rules.

Schema: ``order``, ``instantActions``, ``state`` and ``connection`` against the 2.1.0 schemas of
the shared folder (draft 2020-12, :mod:`jsonschema`). Semantic rules the schemas do not check
(VDA 5050 6.6.1-6.6.2, 6.4), per vehicle over its message stream:

* at least one node, ``len(edges) == len(nodes) - 1``; node ``i`` has ``sequenceId``
  ``s0 + 2 i`` (even), edge ``i`` ``s0 + 2 i + 1``; edge ``i`` runs from node ``i`` to node
  ``i + 1``;
* the base is a prefix: no released node or edge after an unreleased one, an edge released only
  with both its nodes, the first node released;
* a new ``orderId`` starts at ``sequenceId`` 0; an update (same ``orderId``) has a larger
  ``orderUpdateId`` and starts at the last base node of the previous message (same ``nodeId``,
  ``sequenceId`` and ``nodePosition``); an update of a cancelled order is refused; a copy of
  the last order message (same ``orderUpdateId``, nodes and edges) is a legal resend;
* ``headerId`` grows by one per vehicle and topic (except in a last will, ``connection``
  ``CONNECTIONBROKEN``, which keeps the ``headerId`` it got when the broker stored it).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import jsonschema

from agvplan.errors import InputError
from agvplan.roadmap.shared import shared_file

__all__ = ["TOPICS", "Validator", "topic_of", "read_messages", "validate_records"]

TOPICS = ("order", "instantActions", "state", "connection")


def topic_of(msg: Any) -> str:
    """The topic a bare message belongs to, judged by its keys."""
    if isinstance(msg, dict):
        if "nodes" in msg and "edges" in msg and "lastNodeId" not in msg:
            return "order"
        if "actions" in msg and "orderId" not in msg:
            return "instantActions"
        if "connectionState" in msg:
            return "connection"
        if "lastNodeId" in msg:
            return "state"
    raise InputError("message of unknown kind (not an order, instantActions, state or connection)")


@dataclass
class _Stream:
    order_id: str | None = None
    update_id: int = -1
    last_base: dict[str, Any] | None = None
    cancelled: set[str] = field(default_factory=set)
    last_order: tuple[int, list[Any], list[Any]] | None = None
    header: dict[str, int] = field(default_factory=dict)


class Validator:
    """Checks messages one after another (in send order) and collects the violations."""

    def __init__(self) -> None:
        self._schemas: dict[str, jsonschema.protocols.Validator] = {}
        for t in TOPICS:
            schema = json.loads(shared_file("vda5050", "2.1.0", "json_schemas", f"{t}.schema").read_text())
            cls = jsonschema.validators.validator_for(schema)
            self._schemas[t] = cls(schema)
        self._streams: dict[str, _Stream] = {}
        self.count = 0
        self.violations: list[str] = []

    def check(self, msg: Any, topic: str | None = None, where: str = "", stream: bool = True) -> list[str]:
        """Violations of one message (also appended to :attr:`violations`). ``stream=False``
        (a retained message the broker kept from an earlier session): the schema only."""
        self.count += 1
        topic = topic or topic_of(msg)
        label = where or f"message {self.count}"
        errs = [f"{label}: {topic}: schema: {'/'.join(map(str, e.absolute_path)) or '(top)'}: {e.message}"
                for e in self._schemas[topic].iter_errors(msg)]
        if not errs and isinstance(msg, dict) and stream:
            st = self._streams.setdefault(str(msg.get("serialNumber")), _Stream())
            errs = [f"{label}: {topic}: {e}" for e in self._semantic(st, topic, msg)]
        self.violations += errs
        return errs

    def _semantic(self, st: _Stream, topic: str, msg: dict[str, Any]) -> list[str]:
        out = []
        last = st.header.get(topic)
        will = topic == "connection" and msg.get("connectionState") == "CONNECTIONBROKEN"
        if last is not None and msg["headerId"] != last + 1 and not will:
            out.append(f"headerId {msg['headerId']} does not follow {last}")
        if not will:
            st.header[topic] = msg["headerId"]
        if topic == "order":
            out += self._order(st, msg)
        elif topic == "instantActions":
            for act in msg["actions"]:
                if act["actionType"] == "cancelOrder" and st.order_id is not None:
                    st.cancelled.add(st.order_id)
        return out

    def _order(self, st: _Stream, msg: dict[str, Any]) -> list[str]:
        nodes, edges = msg["nodes"], msg["edges"]
        out = []
        if not nodes:
            return ["an order needs at least one node"]
        if len(edges) != len(nodes) - 1:
            out.append(f"{len(edges)} edges for {len(nodes)} nodes")
        s0 = nodes[0]["sequenceId"]
        for i, n in enumerate(nodes):
            if n["sequenceId"] != s0 + 2 * i or n["sequenceId"] % 2:
                out.append(f"node {i} has sequenceId {n['sequenceId']}, expected {s0 + 2 * i}")
        for i, e in enumerate(edges[: len(nodes) - 1]):
            if e["sequenceId"] != s0 + 2 * i + 1:
                out.append(f"edge {i} has sequenceId {e['sequenceId']}, expected {s0 + 2 * i + 1}")
            if (e["startNodeId"], e["endNodeId"]) != (nodes[i]["nodeId"], nodes[i + 1]["nodeId"]):
                out.append(f"edge {i} does not join node {i} to node {i + 1}")
            if e["released"] and not (nodes[i]["released"] and nodes[i + 1]["released"]):
                out.append(f"edge {i} is released without both its nodes")
        flags = [x["released"] for pair in zip(nodes, [*edges, None], strict=False) for x in pair if x]
        if not flags[0]:
            out.append("the first node is not released")
        if any(b and not a for a, b in zip(flags, flags[1:], strict=False)):
            out.append("the base is not a prefix (released after unreleased)")
        if msg["orderId"] == st.order_id and st.last_order is not None and (
                msg["orderUpdateId"], nodes, edges) == st.last_order:
            return out  # a copy of the last order message, sent again (ignored by the vehicle)
        if msg["orderId"] == st.order_id:
            if msg["orderId"] in st.cancelled:
                out.append(f"update of cancelled order {msg['orderId']}")
            if msg["orderUpdateId"] <= st.update_id:
                out.append(f"orderUpdateId {msg['orderUpdateId']} not above {st.update_id}")
            lb = st.last_base
            if lb is not None and (nodes[0]["nodeId"], nodes[0]["sequenceId"], nodes[0].get("nodePosition")) != (
                    lb["nodeId"], lb["sequenceId"], lb.get("nodePosition")):
                out.append(f"update does not stitch on the last base node {lb['nodeId']} ({lb['sequenceId']})")
        elif s0 != 0:
            out.append(f"new order {msg['orderId']} starts at sequenceId {s0}")
        st.order_id, st.update_id = msg["orderId"], msg["orderUpdateId"]
        st.last_order = (msg["orderUpdateId"], nodes, edges)
        base = [n for n in nodes if n["released"]]
        st.last_base = base[-1] if base else st.last_base
        return out


def read_messages(path: str | Path) -> list[tuple[str, str | None, Any, bool]]:
    """``(where, topic or None, message, retained)`` from a ``.json`` file (one message or a
    list), a ``.jsonl`` file (lines ``{"topic": ..., "message": ..., "retained": ...}`` as
    ``agvplan vda5050 run --out`` writes them, or bare messages), or a folder of those (sorted by
    path)."""
    p = Path(path)
    if p.is_dir():
        files = sorted(f for f in p.rglob("*") if f.suffix in (".json", ".jsonl") and f.is_file())
    elif p.is_file():
        files = [p]
    else:
        raise InputError(f"{p} does not exist")
    out: list[tuple[str, str | None, Any, bool]] = []
    for f in files:
        try:
            text = f.read_text(encoding="utf-8")
            if f.suffix == ".jsonl":
                for i, line in enumerate(text.splitlines()):
                    if line.strip():
                        rec = json.loads(line)
                        if isinstance(rec, dict) and "message" in rec and "topic" in rec:
                            out.append((f"{f}:{i + 1}", str(rec["topic"]).rsplit("/", 1)[-1], rec["message"],
                                        bool(rec.get("retained"))))
                        else:
                            out.append((f"{f}:{i + 1}", None, rec, False))
            else:
                data = json.loads(text)
                if p.is_dir() and isinstance(data, dict) and "agents" in data and "metrics" in data:
                    continue  # a plan or schedule beside the messages (run --out writes plan.json)
                items = data if isinstance(data, list) else [data]
                out += [(f"{f}" if len(items) == 1 else f"{f}[{i}]", None, m, False) for i, m in enumerate(items)]
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise InputError(f"{f}: not readable JSON: {exc}") from None
    return out


def validate_records(records: list[tuple[str, str | None, Any, bool]]) -> Validator:
    """Run a :class:`Validator` over ``records`` in order."""
    v = Validator()
    for where, topic, msg, retained in records:
        v.check(msg, topic, where, stream=not retained)
    return v
