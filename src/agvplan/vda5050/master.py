"""The VDA 5050 master: plan, publish orders, follow states, release base, re-plan (issue 14).

:func:`run_master` plans the fleet (prioritized SIPP on the roadmap), waits until every vehicle
is ``ONLINE`` with a ``state``, then sends each AGV its first mission's order and, as the states
come in, order updates whose base grows by the dependency rule of :mod:`agvplan.vda5050.plan`.
A mission is done when the vehicle stands on its last node with nothing left; the next mission's
order follows after the service time. Delays need no re-plan: the dependencies keep the planned
order at every node. An order a vehicle does not show in its state within a second is sent
again (QoS 0 may lose it; the vehicle ignores a copy). When a vehicle drops off (``connection`` ``CONNECTIONBROKEN`` from its last
will, or ``OFFLINE``) or deviates from its plan, its missions are reported, every other vehicle
gets ``instantActions`` ``cancelOrder``, and once all have stopped the rest of their missions is
re-planned from where they stand, the lost vehicle kept as an obstacle on its nodes.
"""

from __future__ import annotations

import json
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agvplan.errors import InputError
from agvplan.io.atomic import atomic_write_text
from agvplan.roadmap.fleet import RoadMission, plan_roadmap_fleet
from agvplan.vda5050.config import RoadFleet, check_serial, load_target
from agvplan.vda5050.mqtt import INTERFACE, connect_client, parse_broker, topic
from agvplan.vda5050.orders import Header, OrderFactory
from agvplan.vda5050.plan import runs_from_result
from agvplan.vda5050.vehicle import SimVehicle

__all__ = ["load_target", "run_master", "run_vehicles", "Master", "start_sim_vehicles"]


@dataclass
class _Track:
    """Where the master stands with one vehicle."""

    m: int = 0  # mission of the current plan
    offset: int = 0  # missions done before the current plan
    active: bool = False
    sent: int = 0  # last base stay sent
    update: int = 0
    progress: int = 0
    next_time: float = 0.0
    finished: bool = False
    state: dict[str, Any] | None = None
    online: bool = False
    last_order: dict[str, Any] | None = None
    sent_at: float = 0.0


class Master:
    """Drives one fleet through an MQTT client (see the module docstring)."""

    def __init__(self, fleet: RoadFleet, client: Any, *, time_scale: float = 1.0,
                 log: Callable[..., None] | None = None,
                 echo: Callable[[str], None] = print) -> None:
        self.fleet, self.client, self.time_scale = fleet, client, time_scale
        self.opts = fleet.options
        self.log = log or (lambda t, m, retained=False: None)
        self.echo = echo
        self.inbox: queue.Queue[tuple[str, dict[str, Any], bool]] = queue.Queue()
        self.header = Header(self.opts.manufacturer)
        self.serials = [check_serial(m.id) for m in fleet.missions]
        self.tracks = {s: _Track() for s in self.serials}
        self.dropped: dict[str, list[int]] = {}
        self.not_done: dict[str, list[int]] = {}
        self.replans = 0
        self.cancelling: dict[str, str] = {}
        self.blocked: set[str] = set()
        self.outbox: list[tuple[str, dict[str, Any]]] = []
        self.resend_after = 1.0  # s without the vehicle showing the last order
        self.resent = 0
        self.plan_doc: dict[str, Any] = {}
        self._plan(fleet.missions)

    # ------------------------------------------------------------------ planning
    def _plan(self, missions: list[RoadMission]) -> None:
        o = self.opts
        self.result = plan_roadmap_fleet(self.fleet.roadmap, missions, tick=o.tick, speed=o.speed,
                                         vehicle_type=o.vehicle_type, map_ref=self.fleet.map_ref)
        self.result.cell_size = o.cell_size if self.fleet.grid else None
        self.runs = runs_from_result(self.result)
        self.index = {r.id: a for a, r in enumerate(self.runs)}
        self.factory = OrderFactory(self.fleet.roadmap, self.runs, self.header, o.map_id, o.speed,
                                    o.vehicle_type)
        self.plan_doc = self.result.to_dict()
        for a in range(len(self.runs)):
            self.factory.prepare(a)  # the order contents are part of the plan
        for a, run in enumerate(self.runs):
            tr = self.tracks.get(run.id)
            if tr is None:  # an obstacle kept for a lost vehicle
                continue
            tr.m, tr.active, tr.sent, tr.update, tr.progress = 0, False, 0, 0, 0
            if not run.solved:
                self.not_done.setdefault(run.id, []).extend(
                    range(tr.offset, tr.offset + len(self.result.agents[a].mission.goals)))
                tr.finished = True

    def progress_list(self) -> list[int]:
        out = [0] * len(self.runs)
        for a, run in enumerate(self.runs):
            tr = self.tracks.get(run.id)
            out[a] = tr.progress if tr is not None else 0
        return out

    # ------------------------------------------------------------------ MQTT
    def on_message(self, client: Any, userdata: Any, message: Any) -> None:
        try:
            msg = json.loads(message.payload)
        except (json.JSONDecodeError, UnicodeDecodeError):
            return
        self.inbox.put((message.topic, msg, bool(message.retain)))

    def publish(self, serial: str, name: str, msg: dict[str, Any]) -> None:
        """Queue a message; :meth:`flush` sends the queue (all payloads first, then the sends)."""
        self.outbox.append((topic(self.opts.manufacturer, serial, name), msg))

    def flush(self) -> None:
        if not self.outbox:
            return
        batch, self.outbox = self.outbox, []
        payloads = [json.dumps(m) for _, m in batch]
        for (t, _), payload in zip(batch, payloads, strict=True):
            self.client.publish(t, payload, qos=0)
        for t, m in batch:
            self.log(t, m)

    def _receive(self, t: str, msg: dict[str, Any], retained: bool = False) -> None:
        self.log(t, msg, retained)
        parts = t.split("/")
        if len(parts) != 5 or parts[3] not in self.tracks:
            return
        serial, name = parts[3], parts[4]
        tr = self.tracks[serial]
        if name == "connection":
            state = msg.get("connectionState")
            tr.online = state == "ONLINE"
            if state in ("OFFLINE", "CONNECTIONBROKEN") and serial not in self.dropped and tr.state is not None:
                self._lost(serial, f"dropped off ({state})")
        elif name == "state":
            tr.state = msg
            a = self.index[serial]
            if tr.active and msg.get("orderId") == self.factory.order_id(a, tr.m, self.replans):
                tr.progress = self.runs[a].missions[tr.m].first + int(msg["lastNodeSequenceId"]) // 2
                planned = self.runs[a].nodes[tr.progress] if tr.progress < len(self.runs[a].nodes) else None
                if msg.get("lastNodeId") != planned and serial not in self.dropped:
                    self._lost(serial, f"deviated to {msg.get('lastNodeId')!r}")

    def _lost(self, serial: str, why: str) -> None:
        """A vehicle is gone: report its missions, cancel the others' orders, re-plan after."""
        tr = self.tracks[serial]
        a = self.index[serial]
        left = list(range(tr.offset + tr.m, tr.offset + tr.m + len(self.runs[a].missions) - tr.m))
        self.dropped[serial] = left
        if left:
            self.not_done.setdefault(serial, []).extend(left)
        tr.finished = True
        self.echo(f"vehicle {serial} {why} at {(tr.state or {}).get('lastNodeId')}; "
                  f"missions not done: {left or 'none'}")
        if not left:
            return
        for s, other in self.tracks.items():
            if s not in self.dropped and other.active and s not in self.cancelling:
                aid = f"cancel-{s}-{self.replans}"
                self.cancelling[s] = aid
                self.publish(s, "instantActions", self.factory.cancel(self.index[s], aid))

    def _cancelled_all(self) -> bool:
        for s, aid in self.cancelling.items():
            st = self.tracks[s].state or {}
            ok = any(x.get("actionId") == aid and x.get("actionStatus") == "FINISHED"
                     for x in st.get("actionStates", []))
            if not ok or st.get("driving"):
                return False
        return True

    def _replan(self) -> None:
        """New missions from where every vehicle stands; lost vehicles stay as obstacles."""
        blocked: set[str] = set()
        missions = []
        for s in self.dropped:
            st = self.tracks[s].state or {}
            spots = [str(st.get("lastNodeId") or "")]
            if st.get("driving") and st.get("nodeStates"):
                spots.append(str(st["nodeStates"][0]["nodeId"]))
            for i, node in enumerate(n for n in spots if n):
                blocked.add(node)
                missions.append(RoadMission(f"{s}~{i}", node, [node]))
        for s in self.serials:
            if s in self.dropped:
                continue
            tr = self.tracks[s]
            a = self.index[s]
            run = self.runs[a]
            here = str((tr.state or {}).get("lastNodeId") or run.nodes[tr.progress])
            rest = run.missions[tr.m:] if not tr.finished else []
            goals, services = [], []
            for j, mi in enumerate(rest):
                if run.nodes[mi.last] in blocked:  # the lost vehicle stands there
                    self.not_done.setdefault(s, []).append(tr.offset + tr.m + j)
                else:
                    goals.append(run.nodes[mi.last])
                    services.append(mi.service * self.opts.tick)
            tr.offset += tr.m
            tr.finished = not goals
            missions.append(RoadMission(s, here, goals or [here], services or [0.0]))
        self.blocked |= blocked
        self.replans += 1
        self.cancelling = {}
        self.echo(f"re-plan {self.replans}: {len(missions)} vehicles from where they stand")
        try:
            self._plan(missions)
        except InputError as exc:  # e.g. two vehicles left with one final goal
            self.echo(f"re-plan failed: {exc}")
            for s in self.serials:
                tr = self.tracks[s]
                if not tr.finished and s not in self.dropped:
                    self.not_done.setdefault(s, []).append(tr.offset)
                    tr.finished = True

    # ------------------------------------------------------------------ release
    def step(self, now: float) -> None:
        """Send due orders and order updates."""
        self._step(now)
        self.flush()

    def _step(self, now: float) -> None:
        if self.cancelling:
            if self._cancelled_all():
                self._replan()
            return
        progress = self.progress_list()
        for s in self.serials:
            tr = self.tracks[s]
            if tr.finished or s in self.dropped:
                continue
            a = self.index[s]
            run = self.runs[a]
            if tr.m >= len(run.missions):
                tr.finished = True
                continue
            mission = run.missions[tr.m]
            if not tr.active:
                if now < tr.next_time:
                    continue
                last = self.factory.base_end(a, tr.m, progress, mission.first)
                tr.active, tr.sent, tr.update, tr.progress = True, last, 0, mission.first
                self._send(s, tr, self.factory.order(a, tr.m, mission.first, last, 0, self.replans), now)
                continue
            last = self.factory.base_end(a, tr.m, progress, tr.sent)
            st = tr.state or {}
            oid = self.factory.order_id(a, tr.m, self.replans)
            if last > tr.sent:
                tr.update += 1
                self._send(s, tr, self.factory.order(a, tr.m, tr.sent, last, tr.update, self.replans), now)
                tr.sent = last
            elif ((st.get("orderId"), st.get("orderUpdateId")) != (oid, tr.update)
                  and now - tr.sent_at > self.resend_after and tr.last_order is not None):
                # QoS 0 may lose a message: send the last one again (the vehicle ignores a copy)
                self._send(s, tr, tr.last_order | self.header(s, "order"), now)
                self.resent += 1
            if (tr.progress == mission.last and st.get("orderId") == oid
                    and not st.get("driving") and not st.get("nodeStates")):
                tr.m += 1
                tr.active = False
                tr.next_time = now + mission.service * self.opts.tick / self.time_scale

    def _send(self, serial: str, tr: _Track, msg: dict[str, Any], now: float) -> None:
        tr.last_order, tr.sent_at = msg, now
        self.publish(serial, "order", msg)

    def done(self) -> bool:
        return all(tr.finished or s in self.dropped for s, tr in self.tracks.items())

    def run(self, timeout: float) -> int:
        """Drive the fleet until done (0), a mission is lost (1) or the timeout (1)."""
        deadline = time.monotonic() + timeout
        while not all(tr.online and tr.state is not None for tr in self.tracks.values()):
            if time.monotonic() > deadline:
                missing = [s for s, tr in self.tracks.items() if not (tr.online and tr.state)]
                self.echo(f"timeout: vehicles never came online: {', '.join(missing)}")
                return 1
            self.pump(0.05)
        while not self.done():
            now = time.monotonic()
            if now > deadline:
                late = [s for s, tr in self.tracks.items() if not tr.finished and s not in self.dropped]
                self.echo(f"timeout after {timeout:g} s: vehicles not done: {', '.join(late)}")
                return 1
            self.step(now)
            self.pump(0.02)
        return 1 if self.not_done else 0

    def pump(self, wait: float) -> None:
        """Handle the messages that came in (waiting up to ``wait`` s for the first)."""
        try:
            item = self.inbox.get(timeout=wait)
        except queue.Empty:
            return
        self._receive(*item)
        while True:
            try:
                self._receive(*self.inbox.get_nowait())
            except queue.Empty:
                break
        self.flush()  # cancelOrder messages of a lost vehicle


class _JsonlLog:
    """Appends ``{"t", "topic", "message"[, "retained"]}`` lines (flushed per line: nothing lost
    on a stop)."""

    def __init__(self, path: Path | None) -> None:
        self.lock = threading.Lock()
        self.fh = None
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            self.fh = open(path, "w", encoding="utf-8")  # noqa: SIM115 - closed in close()

    def __call__(self, t: str, msg: dict[str, Any], retained: bool = False) -> None:
        if self.fh is not None:
            rec = {"t": time.time(), "topic": t, "message": msg} | ({"retained": True} if retained else {})
            with self.lock:
                self.fh.write(json.dumps(rec) + "\n")
                self.fh.flush()

    def close(self) -> None:
        if self.fh is not None:
            self.fh.close()


def start_sim_vehicles(fleet: RoadFleet, host: str, port: int, *, seed: int, time_scale: float) -> list[SimVehicle]:
    """One :class:`SimVehicle` per AGV of ``fleet`` at its start (seeded delays)."""
    rng = np.random.default_rng(seed)
    sims = []
    for m, child in zip(fleet.missions, rng.spawn(len(fleet.missions)), strict=True):
        sim = SimVehicle(m.id, fleet.options.manufacturer, fleet.roadmap, fleet.roadmap.resolve(m.start),
                         host, port, speed=m.speed or fleet.options.speed, time_scale=time_scale, rng=child,
                         map_id=fleet.options.map_id)
        sim.start()
        sims.append(sim)
    return sims


def run_master(target: str | Path, broker: str, *, sim_vehicles: bool = False, timeout: float = 120.0,
               out: Path | None = None, vehicles: int = 4, seed: int = 0, time_scale: float = 1.0,
               echo: Callable[[str], None] = print) -> int:
    """``agvplan vda5050 run``: exit code 0 every mission done, 1 not (listed)."""
    if not timeout > 0 or not time_scale > 0:
        raise InputError("timeout and time scale must be > 0")
    host, port = parse_broker(broker)
    fleet = load_target(target, vehicles, seed)
    log = _JsonlLog(None if out is None else Path(out) / "messages.jsonl")
    master = Master(fleet, None, time_scale=time_scale, log=log, echo=echo)  # plans first
    client = connect_client(f"agvplan-master-{int(time.time() * 1000) % 10**9}", host, port)
    master.client = client
    if out is not None:
        atomic_write_text(Path(out) / "plan.json", json.dumps(master.plan_doc, indent=1) + "\n")
    client.on_message = master.on_message
    for name in ("state", "connection"):
        client.subscribe(f"{INTERFACE}/{fleet.options.manufacturer}/+/{name}", qos=1 if name == "connection" else 0)
    sims = start_sim_vehicles(fleet, host, port, seed=seed, time_scale=time_scale) if sim_vehicles else []
    try:
        t0 = time.monotonic()
        code = master.run(timeout)
        n_missions = sum(len(m.goals) for m in fleet.missions)
        lost = sum(len(v) for v in master.not_done.values())
        if code == 1 and not master.not_done:  # timeout
            lost = sum(len(master.runs[master.index[s]].missions) - tr.m
                       for s, tr in master.tracks.items() if not tr.finished)
        echo(f"{len(fleet.missions)} vehicles, {n_missions - lost}/{n_missions} missions done in "
             f"{time.monotonic() - t0:.2f} s, {master.replans} re-plans, {master.resent} orders resent")
        for s, ms in sorted(master.not_done.items()):
            echo(f"not done: {s} missions {ms}")
        return code
    finally:
        for sim in sims:
            sim.stop()
        client.disconnect()
        client.loop_stop()
        log.close()


def run_vehicles(target: str | Path, broker: str, *, vehicles: int = 4, seed: int = 0,
                 time_scale: float = 1.0, timeout: float = 600.0) -> None:
    """``agvplan vda5050 vehicles``: simulated vehicles at the fleet's starts for ``timeout`` s."""
    if not timeout > 0 or not time_scale > 0:
        raise InputError("timeout and time scale must be > 0")
    host, port = parse_broker(broker)
    fleet = load_target(target, vehicles, seed)
    sims = start_sim_vehicles(fleet, host, port, seed=seed, time_scale=time_scale)
    try:
        time.sleep(timeout)
    finally:
        for sim in sims:
            sim.stop()
