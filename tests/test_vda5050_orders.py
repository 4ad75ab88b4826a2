"""VDA 5050 orders from schedules: schema + semantic validity over random schedules, the base
release rule checked from the schedule itself, and the validator catching broken messages."""

from __future__ import annotations

import copy
import json
from datetime import datetime

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from agvplan.cli import main
from agvplan.grid import GridMap
from agvplan.roadmap import roadmap_from_grid
from agvplan.roadmap.fleet import RoadMission, plan_roadmap_fleet
from agvplan.vda5050.orders import Header, OrderFactory, offline_messages
from agvplan.vda5050.plan import runs_from_schedule
from agvplan.vda5050.validate import Validator


def random_plan(seed: int, n_agents: int, tick: float, improve: bool = True):
    rng = np.random.default_rng(seed)
    blocked = rng.random((7, 9)) < 0.15
    rm = roadmap_from_grid(GridMap(blocked, "p", connectivity=int(rng.choice([4, 8]))), 2.0)
    from agvplan.roadmap.search import INF_TICKS, ticks_to, timed_graph

    graph = timed_graph(rm, speed=1.0, tick=1.0)
    ids: list[str] = []
    for root in range(rm.n_nodes):  # the largest component (grid moves are symmetric)
        dist = ticks_to(graph, root)
        comp = [n.id for i, n in enumerate(rm.nodes) if dist[i] < INF_TICKS]
        ids = comp if len(comp) > len(ids) else ids
        if len(ids) > rm.n_nodes // 2:
            break
    n_agents = min(n_agents, len(ids) // 3)
    perm = rng.permutation(len(ids))
    missions = [RoadMission(f"agv{k}", ids[perm[k]], [ids[perm[n_agents + 2 * k]], ids[perm[n_agents + 2 * k + 1]]],
                            [float(rng.integers(0, 2)), 0.0]) for k in range(n_agents)]
    return rm, plan_roadmap_fleet(rm, missions, tick=tick, speed=1.5, improve=improve)


def released_at(messages, tick):
    """(serial, orderId, sequenceId) -> plan tick at which that node first came into the base."""
    t0 = datetime.fromisoformat("2026-01-01T00:00:00+00:00").timestamp()
    out = {}
    for serial, _, m in messages:
        t = round((datetime.fromisoformat(m["timestamp"].replace("Z", "+00:00")).timestamp() - t0) / tick)
        for n in m["nodes"]:
            if n["released"]:
                out.setdefault((serial, m["orderId"], n["sequenceId"]), t)
    return out


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n=st.integers(1, 5), tick=st.sampled_from([0.1, 0.5, 1.0]))
def test_random_schedules_give_valid_orders_released_in_plan_order(seed, n, tick):
    rm, res = random_plan(seed, n, tick)
    doc = json.loads(json.dumps(res.to_dict()))
    runs = runs_from_schedule(doc)
    factory = OrderFactory(rm, runs, Header("agvplan"), "p", 1.5)
    messages = offline_messages(factory, tick)
    v = Validator()
    for _, topic, m in messages:
        v.check(m, topic)
    assert v.violations == []
    # one order (orderId) per mission of every solved AGV
    ids = {m["orderId"] for _, _, m in messages}
    assert len(ids) == sum(len(a.get("goals", [1])) for a in doc["agents"] if "status" not in a)
    # independent base rule: a stay is released only after every earlier holder of its node left
    rel = released_at(messages, tick)
    holds = []  # (node, enter, leave, agent, order id, sequence id)
    for a in doc["agents"]:
        if "status" in a:
            continue
        path, arrivals = a["path"], a.get("arrivals", [a["path"][-1][1]])
        enter, m, first = -1, 0, 0
        for k, (node, _, dep) in enumerate(path):
            leave = path[k + 1][1] if k + 1 < len(path) else float("inf")
            holds.append((node, enter, leave, a["id"], f"{a['id']}-m{m}", 2 * (k - first)))
            if m < len(arrivals) and path[k][1] == arrivals[m] and k + 1 < len(path):
                m, first = m + 1, k
                holds.append((node, enter, leave, a["id"], f"{a['id']}-m{m}", 0))
            enter = dep if dep is not None else enter
    for node, enter, _, agent, oid, seq in holds:
        t = rel.get((agent, oid, seq))
        if t is None or seq == 0:
            continue
        for node2, enter2, leave2, agent2, _, _ in holds:
            if node2 == node and agent2 != agent and enter2 < enter:
                assert leave2 <= t, (agent, node, t, agent2, leave2)


def test_validator_catches_broken_orders():
    rm, res = random_plan(3, 3, 0.5)
    factory = OrderFactory(rm, runs_from_schedule(res.to_dict()), Header("agvplan"), "p", 1.5)
    msgs = [m for _, _, m in offline_messages(factory, 0.5)]
    first = next(m for m in msgs if len(m["nodes"]) > 2)

    def errors(mutate, stream=None):
        v = Validator()
        for m in stream or []:
            v.check(m)
        bad = copy.deepcopy(first)
        mutate(bad)
        return v.check(bad)

    assert errors(lambda m: None) == []
    assert any("edges for" in e for e in errors(lambda m: m["edges"].pop()))
    assert any("sequenceId" in e for e in errors(lambda m: m["nodes"][1].update(sequenceId=3)))
    assert any("prefix" in e for e in errors(lambda m: m["nodes"][1].update(released=False)))
    assert any("schema" in e for e in errors(lambda m: m.pop("orderUpdateId")))
    assert any("schema" in e for e in errors(lambda m: m["nodes"][0].update(released="yes")))
    # an update that does not stitch on the last base node, or does not raise orderUpdateId
    upd = copy.deepcopy(first)
    upd["headerId"] += 1
    upd["nodes"] = upd["nodes"][1:]
    upd["edges"] = upd["edges"][1:]
    v = Validator()
    v.check(first)
    assert any("stitch" in e or "orderUpdateId" in e for e in v.check(upd))


def test_export_and_validate_commands(tmp_path, capsys):
    rm, res = random_plan(5, 4, 0.5)
    grid_map = tmp_path / "p.map"
    sched = tmp_path / "schedule.json"
    doc = res.to_dict()
    # the schedule names a grid map: write it so that export can rebuild the roadmap
    rng = np.random.default_rng(5)
    blocked = rng.random((7, 9)) < 0.15
    grid_map.write_text("type octile\nheight 7\nwidth 9\nmap\n" + "\n".join(
        "".join("@" if b else "." for b in row) for row in blocked) + "\n")
    doc["map"] = "p.map"
    sched.write_text(json.dumps(doc))
    with pytest.raises(SystemExit) as exc:
        main(["vda5050", "export", str(sched), "--out", str(tmp_path / "orders"), "--cell-size", "2"])
    assert exc.value.code == 0
    with pytest.raises(SystemExit) as exc:
        main(["vda5050", "validate", str(tmp_path / "orders")])
    assert exc.value.code == 0
    assert ", 0 violations" in capsys.readouterr().out
    bad = next((tmp_path / "orders").rglob("0000-order.json"))
    m = json.loads(bad.read_text())
    m["nodes"][0]["sequenceId"] = 1
    bad.write_text(json.dumps(m))
    with pytest.raises(SystemExit) as exc:
        main(["vda5050", "validate", str(bad)])
    assert exc.value.code == 1
    with pytest.raises(SystemExit) as exc:
        main(["vda5050", "validate", str(tmp_path / "missing")])
    assert exc.value.code == 2


def test_grid_schedule_of_agvplan_fleet_exports_valid_orders(tmp_path, capsys):
    """A schedule of ``agvplan fleet`` (grid, one step per move) through export and validate; the
    base of every update only holds cells whose earlier holders (by the schedule) have left."""
    from agvplan.fleet import plan_fleet
    from agvplan.fleet.terminal import make_tasks, make_terminal, terminal_instance
    from agvplan.io.movingai import write_movingai_map

    layout = make_terminal(2, 2)
    inst = terminal_instance(layout, 4, make_tasks(layout, 4, np.random.default_rng(3)))
    write_movingai_map(layout.grid, tmp_path / "t.map")
    inst.map_path = "t.map"
    res = plan_fleet(inst, "sipp")
    assert res.solved
    res.write_json(tmp_path / "schedule.json")
    with pytest.raises(SystemExit) as exc:
        main(["vda5050", "export", str(tmp_path / "schedule.json"), "--out", str(tmp_path / "o"),
              "--cell-size", "4", "--speed", "2"])
    assert exc.value.code == 0
    files = sorted((tmp_path / "o").rglob("*.json"))
    msgs = [json.loads(f.read_text()) for f in files]
    assert {m["orderId"] for m in msgs} == {f"agv{k}-m{i}" for k in range(4) for i in range(3)}
    v = Validator()
    for m in msgs:
        v.check(m)
    assert v.violations == []
    # every node position is the cell times 4 m, y up, and every edge is one legal move
    h = layout.grid.height
    for m in msgs:
        for n in m["nodes"]:
            x, y = (int(c) for c in n["nodeId"].split("_"))
            assert (n["nodePosition"]["x"], n["nodePosition"]["y"]) == (4.0 * x, 4.0 * (h - 1 - y))
        for e in m["edges"]:
            a = [int(c) for c in e["startNodeId"].split("_")]
            b = [int(c) for c in e["endNodeId"].split("_")]
            assert layout.grid.move_legal(tuple(a), tuple(b))
            assert e["maxSpeed"] == 2.0


def test_fleet_yaml_on_a_lif_map_plans_exports_and_validates(tmp_path, capsys):
    from agvplan.roadmap import RoadEdge, Roadmap, RoadNode, dump_lif
    from agvplan.vda5050.config import plan_fleet_file, uses_roadmap

    pts = {"a": (0, 0), "b": (3, 0), "c": (6, 0), "d": (3, 3), "e": (3, -3)}
    nodes = [RoadNode(k, x, y, "hall") for k, (x, y) in pts.items()]
    pairs = [("a", "b"), ("b", "c"), ("b", "d"), ("b", "e")]
    edges = [RoadEdge(f"{u}{v}", u, v, 3.0, 1.5) for u, v in pairs] + \
        [RoadEdge(f"{v}{u}", v, u, 3.0, 1.5) for u, v in pairs]
    dump_lif(Roadmap(nodes, edges, {"dock": ["c"], "store": ["d"]}, name="hall"), tmp_path / "hall.lif")
    fleet = tmp_path / "fleet.yaml"
    fleet.write_text(json.dumps({"map": "hall.lif", "vda5050": {"speed": 1.0, "tick": 0.5},
                                 "agvs": [{"id": "v1", "start": "a", "goals": ["dock", "store"]},
                                          {"id": "v2", "start": "e", "goals": ["a"]}]}))
    assert uses_roadmap(fleet) and not uses_roadmap(tmp_path / "none.yaml")
    res = plan_fleet_file(fleet)
    assert res.solved
    res.write_json(tmp_path / "schedule.json")
    doc = json.loads((tmp_path / "schedule.json").read_text())
    assert doc["map"].endswith("hall.lif") and doc["time_model"] == "length"
    with pytest.raises(SystemExit) as exc:
        main(["vda5050", "export", str(tmp_path / "schedule.json"), "--out", str(tmp_path / "o")])
    assert exc.value.code == 0
    with pytest.raises(SystemExit) as exc:
        main(["vda5050", "validate", str(tmp_path / "o")])
    assert exc.value.code == 0
    first = json.loads(next((tmp_path / "o" / "v1").glob("0000-*.json")).read_text())
    assert first["nodes"][0]["nodePosition"]["mapId"] == "hall"
    assert all(e["maxSpeed"] == 1.0 for e in first["edges"])  # min(vehicle 1.0, edge 1.5)


class FakeClient:
    """Collects what the master publishes (no broker: the re-plan logic alone)."""

    def __init__(self) -> None:
        self.sent: list[tuple[str, dict]] = []

    def publish(self, topic, payload, qos=0):
        self.sent.append((topic, json.loads(payload)))


def test_master_replans_with_cancel_order_when_a_vehicle_deviates(tmp_path):
    from agvplan.roadmap import RoadEdge, Roadmap, RoadNode, dump_lif
    from agvplan.vda5050.master import Master, load_target

    pts = {"a": (0, 0), "b": (2, 0), "c": (4, 0), "d": (6, 0), "x": (2, 2), "y": (4, 2)}
    pairs = [("a", "b"), ("b", "c"), ("c", "d"), ("b", "x"), ("c", "y")]
    edges = [RoadEdge(f"{u}{v}", u, v, 2.0) for u, v in pairs] + [RoadEdge(f"{v}{u}", v, u, 2.0) for u, v in pairs]
    dump_lif(Roadmap([RoadNode(k, x, y, "m") for k, (x, y) in pts.items()], edges, name="m"), tmp_path / "m.lif")
    fleet = tmp_path / "f.yaml"
    fleet.write_text(json.dumps({"map": "m.lif", "agvs": [
        {"id": "A", "start": "a", "goals": ["d"]}, {"id": "B", "start": "x", "goals": ["y"]}]}))
    client = FakeClient()
    lines: list[str] = []
    master = Master(load_target(fleet), client, echo=lines.append)

    def state(serial, node, seq=0, order="", upd=0, driving=False, actions=()):
        msg = {"serialNumber": serial, "orderId": order, "orderUpdateId": upd, "lastNodeId": node,
               "lastNodeSequenceId": seq, "driving": driving, "nodeStates": [], "actionStates": list(actions)}
        master._receive(f"uagv/v2/agvplan/{serial}/state", msg)

    for s, node in (("A", "a"), ("B", "x")):
        master._receive(f"uagv/v2/agvplan/{s}/connection", {"connectionState": "ONLINE"})
        state(s, node)
    master.step(0.0)
    orders = {m["serialNumber"]: m for t, m in client.sent if t.endswith("/order")}
    assert set(orders) == {"A", "B"} and orders["A"]["orderId"] == "A-m0"
    # A reports a node that is not the next stay of its plan: deviation
    state("A", "d", 2, "A-m0", 0)
    master.flush()
    assert any("A deviated" in ln for ln in lines)
    cancels = [m for t, m in client.sent if t.endswith("/instantActions")]
    assert [m["serialNumber"] for m in cancels] == ["B"]
    assert cancels[0]["actions"][0]["actionType"] == "cancelOrder"
    master.step(0.1)  # B has not confirmed: no re-plan yet
    assert master.replans == 0
    aid = cancels[0]["actions"][0]["actionId"]
    state("B", "x", 0, "B-m0", 0, actions=[{"actionId": aid, "actionStatus": "FINISHED"}])
    master.step(0.2)
    assert master.replans == 1
    master.step(0.3)
    new = [m for t, m in client.sent if t.endswith("B/order")][-1]
    assert new["orderId"] == "B-m0-r1" and new["nodes"][0]["nodeId"] == "x"
    assert new["nodes"][-1]["nodeId"] == "y"
    assert master.not_done == {"A": [0]}
    v = Validator()
    for t, m in client.sent:
        v.check(m, t.rsplit("/", 1)[-1])
    assert v.violations == []
