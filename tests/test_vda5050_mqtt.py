"""The VDA 5050 master over a real MQTT broker (Eclipse Mosquitto, else amqtt) on loopback.

A recorder client of the test's own subscribes to every topic; the checks use only what it
heard: the schemas and semantic rules over all messages, and collisions judged from the
published states (a vehicle standing holds its lastNode; driving, it holds lastNode and the
next node of its order; no two vehicles may hold one node in overlapping time intervals).
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest
import yaml

from agvplan.cli import main
from agvplan.fleet.instance import dump_fleet_yaml
from agvplan.fleet.terminal import make_tasks, make_terminal, terminal_instance
from agvplan.io.movingai import write_movingai_map
from agvplan.vda5050.validate import Validator

pytestmark = pytest.mark.usefixtures("shared_env")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_port(port: int, proc: subprocess.Popen, timeout: float = 10.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end and proc.poll() is None:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return True
        except OSError:
            time.sleep(0.05)
    return False


@pytest.fixture(scope="module")
def broker(tmp_path_factory, request):
    """``(url, name)`` of a broker on a free loopback port: mosquitto if installed, else amqtt
    (``AGVPLAN_TEST_BROKER=amqtt`` asks for amqtt). The run names the one it used."""
    folder = tmp_path_factory.mktemp("broker")
    port = free_port()
    mosq = shutil.which("mosquitto") or next(
        (p for p in ("/usr/sbin/mosquitto", "/usr/bin/mosquitto") if Path(p).exists()), None)
    if os.environ.get("AGVPLAN_TEST_BROKER") == "amqtt":
        mosq = None
    if mosq:
        conf = folder / "mosquitto.conf"
        conf.write_text(f"listener {port} 127.0.0.1\nallow_anonymous true\npersistence false\n")
        cmd, name = [mosq, "-c", str(conf)], "mosquitto"
    else:
        pytest.importorskip("amqtt")
        conf = folder / "amqtt.yaml"
        conf.write_text(yaml.safe_dump({
            "listeners": {"default": {"type": "tcp", "bind": f"127.0.0.1:{port}"}},
            "plugins": {"amqtt.plugins.authentication.AnonymousAuthPlugin": {"allow_anonymous": True}},
        }))
        cmd, name = [str(Path(sys.executable).with_name("amqtt")), "-c", str(conf)], "amqtt"
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        if not wait_port(port, proc):
            pytest.skip(f"{name} did not start")
        reporter = request.config.pluginmanager.get_plugin("terminalreporter")
        capman = request.config.pluginmanager.get_plugin("capturemanager")
        if reporter is not None and capman is not None:
            with capman.global_and_fixture_disabled():
                reporter.write_line(f"\nVDA 5050 tests: MQTT broker {name} on 127.0.0.1:{port}")
        yield f"mqtt://127.0.0.1:{port}", name
    finally:
        proc.terminate()
        proc.wait(5)


class Recorder:
    """Every message of one manufacturer (``uagv/v2/<manufacturer>/#``) in arrival order; each
    test uses its own manufacturer, so retained messages of another test never show."""

    def __init__(self, url: str, manufacturer: str) -> None:
        from agvplan.vda5050.mqtt import connect_client, parse_broker

        host, port = parse_broker(url)
        self.messages: list[tuple[str, dict]] = []
        self.lock = threading.Lock()
        self.client = connect_client(f"recorder-{time.monotonic_ns()}", host, port)
        ready = threading.Event()
        self.client.on_subscribe = lambda *a: ready.set()
        self.client.on_message = self._on
        self.client.subscribe(f"uagv/v2/{manufacturer}/#", qos=1)
        assert ready.wait(5)

    def _on(self, client, userdata, message) -> None:
        with self.lock:
            self.messages.append((message.topic, json.loads(message.payload)))

    def close(self) -> None:
        self.client.disconnect()
        self.client.loop_stop()


def ts(msg: dict) -> float:
    return datetime.fromisoformat(msg["timestamp"].replace("Z", "+00:00")).timestamp()


def collisions(messages: list[tuple[str, dict]]) -> list[str]:
    """Node conflicts judged from the published states alone (see the module docstring)."""
    spans: dict[str, list[tuple[float, float, str]]] = {}
    last: dict[str, tuple[float, set[str]]] = {}
    for t, m in messages:
        if not t.endswith("/state"):
            continue
        serial = m["serialNumber"]
        held = {m["lastNodeId"]}
        if m["driving"] and m["nodeStates"]:
            held.add(m["nodeStates"][0]["nodeId"])
        if serial in last:
            t0, prev = last[serial]
            for node in prev:
                spans.setdefault(node, []).append((t0, ts(m), serial))
        last[serial] = (ts(m), held)
    for serial, (t0, prev) in last.items():
        for node in prev:
            spans.setdefault(node, []).append((t0, float("inf"), serial))
    out = []
    for node, ss in spans.items():
        ss.sort()
        for i, (a0, a1, sa) in enumerate(ss):
            for b0, b1, sb in ss[i + 1:]:
                if b0 >= a1:
                    break
                if sa != sb and a0 < b1 and b0 < a1:
                    out.append(f"{node}: {sa} [{a0:.3f},{a1:.3f}) {sb} [{b0:.3f},{b1:.3f})")
    return out


def check_all(messages: list[tuple[str, dict]]) -> list[str]:
    v = Validator()
    for t, m in messages:
        v.check(m, t.rsplit("/", 1)[-1], t)
    return v.violations


def terminal_fleet(folder: Path, n_agvs: int, n_tasks: int, manufacturer: str = "agvplan") -> Path:
    layout = make_terminal(2, 4, buffer_lanes=3)
    inst = terminal_instance(layout, n_agvs, make_tasks(layout, n_tasks, np.random.default_rng(7)), stagger=0)
    write_movingai_map(layout.grid, folder / "terminal.map")
    dump_fleet_yaml(inst, folder / "fleet.yaml", "terminal.map")
    data = yaml.safe_load((folder / "fleet.yaml").read_text())
    data["vda5050"] = {"manufacturer": manufacturer, "cell_size": 4.0, "speed": 2.0, "tick": 0.1}
    (folder / "fleet.yaml").write_text(yaml.safe_dump(data))
    return folder / "fleet.yaml"


def test_terminal_with_20_simulated_vehicles(broker, tmp_path, capsys):
    url, name = broker
    fleet = terminal_fleet(tmp_path, 20, 20, "terminal20")
    rec = Recorder(url, "terminal20")
    try:
        with pytest.raises(SystemExit) as exc:
            main(["vda5050", "run", str(fleet), "--broker", url, "--sim-vehicles", "--timeout", "60",
                  "--time-scale", "40", "--out", str(tmp_path / "run")])
        time.sleep(0.3)
    finally:
        rec.close()
    out = capsys.readouterr().out
    print(f"[{name}] {out}")
    assert exc.value.code == 0, out
    assert "20 vehicles, 60/60 missions done" in out
    msgs = list(rec.messages)
    states = [m for t, m in msgs if t.endswith("/state")]
    orders = [m for t, m in msgs if t.endswith("/order")]
    assert len({m["serialNumber"] for m in states}) == 20
    assert len({m["orderId"] for m in orders}) == 60  # (2 tasks + return) x 20 AGVs, one order each
    assert any(m["orderUpdateId"] > 0 for m in orders)  # base grew by updates
    assert any(not n["released"] for m in orders for n in m["nodes"])  # and horizons were sent
    assert check_all(msgs) == []
    assert collisions(msgs) == []
    # the master's own log holds the same traffic and validates too
    with pytest.raises(SystemExit) as exc:
        main(["vda5050", "validate", str(tmp_path / "run" / "messages.jsonl")])
    assert exc.value.code == 0


def test_collision_check_can_fail():
    def st(serial, t, node, driving=False, nxt=None):
        return ("x/state", {"serialNumber": serial, "timestamp": datetime.fromtimestamp(t).astimezone().isoformat(),
                            "lastNodeId": node, "driving": driving,
                            "nodeStates": [{"nodeId": nxt}] if nxt else []})

    ok = [st("a", 0, "n1", True, "n2"), st("a", 1, "n2"), st("b", 1.5, "n0", True, "n1"), st("b", 2, "n1")]
    assert collisions(ok) == []
    bad = [st("a", 0, "n1", True, "n2"), st("b", 0.5, "n0", True, "n1"), st("a", 1, "n2"), st("b", 2, "n1")]
    assert collisions(bad)


def test_broker_not_there_is_one_line_exit_2(tmp_path, capsys):
    fleet = terminal_fleet(tmp_path, 2, 2)
    with pytest.raises(SystemExit) as exc:
        main(["vda5050", "run", str(fleet), "--broker", f"mqtt://127.0.0.1:{free_port()}", "--timeout", "5"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("agvplan: error: cannot reach the MQTT broker")


def test_vehicle_drops_off_others_go_on(broker, tmp_path):
    from agvplan.vda5050.master import Master, load_target, start_sim_vehicles
    from agvplan.vda5050.mqtt import INTERFACE, connect_client, parse_broker

    url, _ = broker
    fleet_path = terminal_fleet(tmp_path, 5, 5, "dropco")
    fleet = load_target(fleet_path)
    host, port = parse_broker(url)
    rec = Recorder(url, "dropco")
    client = connect_client("master-drop", host, port)
    lines: list[str] = []
    master = Master(fleet, client, time_scale=40, echo=lines.append)
    client.on_message = master.on_message
    for n in ("state", "connection"):
        client.subscribe(f"{INTERFACE}/dropco/+/{n}", qos=1)
    sims = start_sim_vehicles(fleet, host, port, seed=1, time_scale=40)
    result: list[int] = []
    th = threading.Thread(target=lambda: result.append(master.run(40)))
    th.start()
    victim = sims[2]
    while victim.last_seq < 4 and th.is_alive():  # let it leave its depot first
        time.sleep(0.01)
    victim.drop()
    th.join(45)
    for s in sims:
        if s is not victim:
            s.stop()
    client.disconnect()
    client.loop_stop()
    time.sleep(0.2)
    rec.close()
    assert result == [1]  # not every mission done
    assert victim.serial in master.not_done, lines
    # others lose only missions to a node where the lost vehicle stands
    for s, missions in master.not_done.items():
        if s != victim.serial:
            goals = fleet.missions[master.serials.index(s)].goals
            assert all(fleet.roadmap.resolve(goals[i]) in master.blocked for i in missions), (s, missions)
    assert any("dropped off (CONNECTIONBROKEN)" in ln for ln in lines)
    assert master.replans == 1
    others = [s for s in master.serials if s != victim.serial]
    assert all(master.tracks[s].finished for s in others)
    msgs = list(rec.messages)
    assert any(t.endswith("/instantActions") for t, _ in msgs)  # cancelOrder sent on re-plan
    assert check_all(msgs) == []
    assert collisions(msgs) == []


def test_bad_inputs_of_run(tmp_path, capsys, broker):
    from agvplan.roadmap import RoadEdge, Roadmap, RoadNode, dump_lif

    url, _ = broker
    lif = tmp_path / "bad.lif"
    lif.write_text(json.dumps({"metaInformation": {}, "layouts": []}))
    nodes = [RoadNode("a", 0, 0, "m", frozenset({"T1"})), RoadNode("b", 2, 0, "m", frozenset({"T1"})),
             RoadNode("c", 4, 0, "m", frozenset({"T1"}))]
    edges = [RoadEdge("ab", "a", "b", 2.0, None, frozenset({"T1"}), {"T1": 1.0}),
             RoadEdge("ba", "b", "a", 2.0, None, frozenset({"T1"}), {"T1": 1.0}),
             RoadEdge("cb", "c", "b", 2.0, None, frozenset({"T1"}), {"T1": 1.0})]
    dump_lif(Roadmap(nodes, edges, {"S1": ["c"]}, name="line"), tmp_path / "line.lif")

    def fleet(name: str, vtype: str, goal: str) -> str:
        f = tmp_path / name
        f.write_text(yaml.safe_dump({"map": "line.lif", "vda5050": {"vehicle_type": vtype},
                                     "agvs": [{"id": "v1", "start": "a", "goals": [goal]}]}))
        return str(f)

    for target, expect in (
        (str(lif), "does not match LIF.schema"),
        (str(tmp_path / "none.yaml"), "not found"),
        (fleet("t.yaml", "T9", "b"), "unknown vehicle type 'T9'"),
        (fleet("u.yaml", "T1", "S1"), "goal 'S1' cannot be reached"),
    ):
        with pytest.raises(SystemExit) as exc:
            main(["vda5050", "run", target, "--broker", url])
        assert exc.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and expect in err[0], err


def test_vehicles_command_in_its_own_process(broker, tmp_path, capsys):
    url, _ = broker
    fleet = terminal_fleet(tmp_path, 3, 3, "ownproc")
    proc = subprocess.Popen([str(Path(sys.executable).with_name("agvplan")), "vda5050", "vehicles", str(fleet),
                             "--broker", url, "--timeout", "40", "--time-scale", "40"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        with pytest.raises(SystemExit) as exc:
            main(["vda5050", "run", str(fleet), "--broker", url, "--timeout", "30", "--time-scale", "40"])
    finally:
        proc.terminate()
        proc.wait(10)
    out = capsys.readouterr().out
    assert exc.value.code == 0, out
    assert "3 vehicles, 9/9 missions done" in out
