"""Offline export: the orders of a schedule JSON as files (``agvplan vda5050 export``).

Files ``<out>/<serialNumber>/<NNNN>-order.json``, numbered in send order per vehicle, so that
``agvplan vda5050 validate <out>`` reads every vehicle's stream in order.
"""

from __future__ import annotations

import json
from pathlib import Path

from agvplan.errors import InputError
from agvplan.io.atomic import atomic_write_text
from agvplan.io.textfile import read_json_file
from agvplan.vda5050.config import Vda5050Options, check_serial
from agvplan.vda5050.orders import Header, OrderFactory, offline_messages
from agvplan.vda5050.plan import resolve_roadmap, runs_from_schedule

__all__ = ["export_schedule"]


def export_schedule(schedule: str | Path, out: str | Path, options: Vda5050Options | None = None) -> int:
    """Write the orders of ``schedule`` below ``out``; returns the number of messages."""
    opts = options or Vda5050Options()
    path = Path(schedule)
    doc = read_json_file(path, "schedule")
    if not isinstance(doc, dict) or "map" not in doc:
        raise InputError(f"{path}: not a schedule JSON (no 'map')")
    roadmap = resolve_roadmap(str(doc["map"]), path.parent, float(doc.get("cell_size", opts.cell_size)))
    runs = runs_from_schedule(doc)
    for r in runs:
        check_serial(r.id)
    tick = float(doc.get("tick", opts.cell_size / opts.speed))
    factory = OrderFactory(roadmap, runs, Header(opts.manufacturer), opts.map_id or roadmap.name,
                           opts.speed, opts.vehicle_type)
    messages = offline_messages(factory, tick)
    counts: dict[str, int] = {}
    for serial, topic, msg in messages:
        n = counts.get(serial, 0)
        counts[serial] = n + 1
        atomic_write_text(Path(out) / serial / f"{n:04d}-{topic}.json", json.dumps(msg, indent=1) + "\n")
    return len(messages)
