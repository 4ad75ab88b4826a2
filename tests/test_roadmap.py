"""Roadmap maps: LIF section 10 examples, openTCS Demo-01, grids; A* and SIPP against oracles."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from agvplan.errors import InputError
from agvplan.grid import GridMap
from agvplan.roadmap import (
    RoadEdge,
    Roadmap,
    RoadNode,
    grid_node_id,
    load_lif,
    load_opentcs,
    load_roadmap,
    roadmap_from_grid,
    roadmap_to_lif,
)
from agvplan.roadmap.fleet import RoadMission, plan_roadmap_fleet
from agvplan.roadmap.lif import lif_to_roadmap, validate_lif
from agvplan.roadmap.search import astar_route, timed_graph
from oracles import require_shared
from roadmap_oracle import check_roadmap_schedule, dijkstra_ticks


def lif_examples() -> list[tuple[str, dict]]:
    text = require_shared("lif", "LIF.md").read_text(encoding="utf-8")
    sec = text[text.index("# 10 Examples"):]
    parts = re.split(r"\n## (10\.\d+)", sec)
    out = []
    for i in range(1, len(parts), 2):
        for block in re.findall(r"```json\s*\n(.*?)```", parts[i + 1], re.S):
            out.append((parts[i], json.loads(block)))
    return out


def test_all_lif_examples_import_with_their_counts(tmp_path, shared_env):
    examples = lif_examples()
    assert len(examples) == 19
    for num, data in examples:
        f = tmp_path / f"ex{num}.lif"
        f.write_text(json.dumps(data))
        rm = load_lif(f)
        nodes = sum(len(lay["nodes"]) for lay in data["layouts"])
        stations = sum(len(lay.get("stations", [])) for lay in data["layouts"])
        assert rm.n_nodes == nodes, num
        assert len(rm.stations) == stations, num
        for e_raw in (e for lay in data["layouts"] for e in lay["edges"]):
            got = [e for e in rm.edges if e.id == e_raw["edgeId"]]
            a = next(n for lay in data["layouts"] for n in lay["nodes"] if n["nodeId"] == e_raw["startNodeId"])
            b = next(n for lay in data["layouts"] for n in lay["nodes"] if n["nodeId"] == e_raw["endNodeId"])
            straight = math.dist((a["nodePosition"]["x"], a["nodePosition"]["y"]),
                                 (b["nodePosition"]["x"], b["nodePosition"]["y"]))
            if straight == 0:
                assert not got  # rotation on the spot: no travel edge
                continue
            assert len(got) == 1 and got[0].length >= straight - 1e-9
            assert got[0].vehicle_types == {p["vehicleTypeId"] for p in e_raw["vehicleTypeEdgeProperties"]}


def test_lif_example_round_trip(shared_env):
    for num, data in lif_examples():
        rm = lif_to_roadmap(json.loads(json.dumps(data, default=str)) | {"layouts": [
            lay | {"stations": lay.get("stations", [])} for lay in data["layouts"]]}, num)
        doc = roadmap_to_lif(rm)
        validate_lif(doc)
        back = lif_to_roadmap(doc, num)
        assert [(n.id, n.x, n.y, n.map_id, n.vehicle_types) for n in back.nodes] == \
            [(n.id, n.x, n.y, n.map_id, n.vehicle_types) for n in rm.nodes], num
        assert {(e.id, e.start, e.end, e.vehicle_types, tuple(sorted(e.type_speeds.items())))
                for e in back.edges if e.length == rm.straight_line(e.start, e.end)} <= \
            {(e.id, e.start, e.end, e.vehicle_types, tuple(sorted(e.type_speeds.items()))) for e in rm.edges}
        assert back.stations == rm.stations


def test_lif_speed_by_vehicle_type(tmp_path, shared_env):
    data = dict(lif_examples())["10.19"]
    f = tmp_path / "x.lif"
    f.write_text(json.dumps(data))
    rm = load_lif(f)
    assert len(rm.vehicle_types()) == 2


def test_lif_breaking_the_schema_is_one_input_error(tmp_path, shared_env):
    data = dict(lif_examples())["10.1"]
    del data["layouts"][0]["nodes"][0]["nodePosition"]
    f = tmp_path / "bad.lif"
    f.write_text(json.dumps(data))
    with pytest.raises(InputError, match="LIF.schema at layouts/0/nodes/0"):
        load_lif(f)
    f.write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        load_roadmap(f)


def demo01() -> Roadmap:
    return load_opentcs(require_shared("opentcs", "Demo-01.xml"))


def test_demo01_import_units_and_counts():
    rm = demo01()
    assert rm.name == "Demo-01"
    assert rm.n_nodes == 59 and len(rm.edges) == 75  # 75 paths, none reversible, none locked
    p1 = rm.node("Point-0001")
    assert (p1.x, p1.y) == (31.0, 11.0)
    e = next(e for e in rm.edges if e.id == "Point-0001 --- Point-0002")
    assert e.length == pytest.approx(4.383) and e.max_speed == pytest.approx(1.0)
    slow = [e for e in rm.edges if e.max_speed == pytest.approx(0.5)]
    assert len(slow) == 3
    assert len(rm.stations) == 15 and rm.stations["Goods in north 01"] == ["Point-0026"]
    assert "Fire door 01" not in rm.stations  # no link: not reachable by a vehicle


def test_demo01_round_trip_through_lif(tmp_path, shared_env):
    rm = demo01()
    from agvplan.roadmap import dump_lif

    f = dump_lif(rm, tmp_path / "demo.lif")
    back = load_lif(f)
    assert [(n.id, n.x, n.y) for n in back.nodes] == [(n.id, n.x, n.y) for n in rm.nodes]
    assert [(e.id, e.start, e.end, e.speed_limit("agvplan.any")) for e in back.edges] == \
        [(e.id, e.start, e.end, e.max_speed) for e in rm.edges]
    assert back.stations == rm.stations


def test_grid_conversion_positions_and_moves():
    blocked = np.zeros((3, 4), bool)
    blocked[1, 1] = True
    g = GridMap(blocked, "g", connectivity=8)
    rm = roadmap_from_grid(g, 2.0)
    assert rm.n_nodes == 11
    n = rm.node(grid_node_id(3, 0))
    assert (n.x, n.y) == (6.0, 4.0)  # y upwards: row 0 is the top
    moves = sum(len(g.neighbors(x, y)) for y in range(3) for x in range(4) if not blocked[y, x])
    assert len(rm.edges) == moves
    diag = [e for e in rm.edges if e.start == grid_node_id(2, 0) and e.end == grid_node_id(3, 1)]
    assert diag and diag[0].length == pytest.approx(2 * math.sqrt(2))


def random_roadmap(rng: np.random.Generator, n: int = 30) -> Roadmap:
    pts = rng.uniform(0, 20, size=(n, 2))
    nodes = [RoadNode(f"n{i}", float(x), float(y)) for i, (x, y) in enumerate(pts)]
    edges = []
    for i in range(n):
        for j in rng.choice(n, size=3, replace=False):
            if i != j:
                d = math.dist(pts[i], pts[j]) * float(rng.uniform(1.0, 1.5))
                sp = None if rng.random() < 0.3 else float(rng.uniform(0.3, 2.0))
                edges.append(RoadEdge(f"e{i}-{j}", f"n{i}", f"n{j}", d, sp))
    return Roadmap(nodes, edges, name="rand")


@pytest.mark.parametrize("seed", range(6))
def test_astar_matches_dijkstra(seed):
    rng = np.random.default_rng(seed)
    rm = random_roadmap(rng) if seed < 5 else demo01()
    speed, tick = float(rng.uniform(0.5, 1.5)), 0.1
    graph = timed_graph(rm, speed=speed, tick=tick)
    for _ in range(10):
        s, g = (int(v) for v in rng.choice(rm.n_nodes, size=2, replace=False))
        ref = dijkstra_ticks(rm, rm.nodes[s].id, speed, tick).get(rm.nodes[g].id)
        got = astar_route(graph, s, g)
        if ref is None:
            assert got is None
        else:
            assert got is not None and got[1] == ref
            assert got[0][0] == s and got[0][-1] == g


def corridor() -> Roadmap:
    """a - b - c in a line, 1 m apart, both directions; a side pocket p off b."""
    nodes = [RoadNode("a", 0, 0), RoadNode("b", 1, 0), RoadNode("c", 2, 0), RoadNode("p", 1, 1)]
    pairs = [("a", "b"), ("b", "c"), ("b", "p")]
    edges = [RoadEdge(f"{u}{v}", u, v, 1.0) for u, v in pairs] + \
        [RoadEdge(f"{v}{u}", v, u, 1.0) for u, v in pairs]
    return Roadmap(nodes, edges, {"S": ["c"]}, name="corridor")


def test_multi_tick_moves_hold_both_nodes_hand_case():
    # 1 m at 0.5 m/s with tick 0.5 s: every move takes 4 ticks.
    rm = corridor()
    res = plan_roadmap_fleet(
        rm, [RoadMission("A", "a", ["S"]), RoadMission("B", "p", ["a"])], tick=0.5, speed=0.5
    )
    assert res.solved
    doc = res.to_dict()
    assert check_roadmap_schedule(doc, rm, 0.5) == []
    a, b = doc["agents"]
    assert a["path"] == [["a", 0, 0], ["b", 4, 4], ["c", 8, None]]
    # A holds b until it reaches c at 8 (its move b -> c holds both ends), so B may start
    # p -> b at 8 only: b at 12, a at 16. (One-step-per-move timing would let B go at 5.)
    assert b["path"] == [["p", 0, 8], ["b", 12, 12], ["a", 16, None]]


def test_unknown_vehicle_type_and_unreachable_station(shared_env):
    rm = corridor()
    with pytest.raises(InputError, match="unknown vehicle type"):
        plan_roadmap_fleet(Roadmap(rm.nodes, [RoadEdge("x", "a", "b", 1.0, None, frozenset({"T1"}))]),
                           [RoadMission("A", "a", ["b"], vehicle_type="T9")])
    oneway = Roadmap(rm.nodes, [RoadEdge("ab", "a", "b", 1.0)], {"S": ["a"]}, name="oneway")
    with pytest.raises(InputError, match="cannot be reached"):
        plan_roadmap_fleet(oneway, [RoadMission("A", "b", ["S"])])
    with pytest.raises(InputError, match="neither a node nor a station"):
        plan_roadmap_fleet(rm, [RoadMission("A", "a", ["nowhere"])])


@pytest.mark.parametrize("seed", range(10))
def test_fleet_plans_are_conflict_free_by_interval_check(seed):
    rng = np.random.default_rng(100 + seed)
    if seed % 2 == 0:
        blocked = rng.random((10, 12)) < 0.2
        rm = roadmap_from_grid(GridMap(blocked, "r", connectivity=4), 1.5)
    else:
        rm = demo01()
    speed, tick = float(rng.uniform(0.5, 1.5)), float(rng.choice([0.1, 0.25, 1.0]))
    ids = [n.id for n in rm.nodes]
    perm = rng.permutation(len(ids))
    n = 6
    missions = [
        RoadMission(f"v{k}", ids[perm[k]], [ids[perm[n + 2 * k]], ids[perm[n + 2 * k + 1]]],
                    services=[float(rng.integers(0, 3)), 0.0])
        for k in range(n)
    ]
    try:
        res = plan_roadmap_fleet(rm, missions, tick=tick, speed=speed, park=seed < 8)
    except InputError as exc:
        assert "cannot be reached" in str(exc)
        return
    doc = res.to_dict()
    assert check_roadmap_schedule(doc, rm, speed) == []
    for a, plan in zip(doc["agents"], res.agents, strict=True):
        if plan.solved:
            lb = dijkstra_ticks(rm, a["path"][0][0], speed, tick)[a["path"][plan.goal_visits[0]][0]]
            assert a["arrivals"][0] >= lb


def test_single_agent_sipp_is_optimal():
    rm = demo01()
    graph_speed, tick = 1.0, 0.1
    ref = dijkstra_ticks(rm, "Point-0001", graph_speed, tick)
    for goal in ("Point-0030", "Point-0045", "Point-0020"):
        res = plan_roadmap_fleet(rm, [RoadMission("A", "Point-0001", [goal])], tick=tick)
        assert res.agents[0].cost == ref[goal]


@pytest.mark.parametrize("seed", range(4))
def test_fcfs_baseline_schedule_is_conflict_free_and_improvement_never_worse(seed):
    from agvplan.roadmap.fcfs import fcfs_schedule
    from agvplan.roadmap.fleet import RoadAgentPlan, RoadFleetResult
    from agvplan.roadmap.search import ticks_to

    rm = demo01()
    rng = np.random.default_rng(seed)
    stations = sorted(rm.stations)
    busy = {p for s in stations for p in rm.stations[s]}
    free = [n.id for n in rm.nodes if n.id not in busy]
    starts = [free[i] for i in rng.choice(len(free), 6, replace=False)]
    finals = [stations[i] for i in rng.choice(len(stations), 6, replace=False)]
    missions = [RoadMission(f"v{k}", starts[k], [finals[k]]) for k in range(6)]
    graph = timed_graph(rm, speed=1.0, tick=0.1)
    goals = [[rm.index(rm.resolve(f))] for f in finals]
    got = fcfs_schedule([graph] * 6, [rm.index(s) for s in starts], goals, [[0]] * 6, [0] * 6, park=False)
    if got is None:
        pytest.skip("this mission set deadlocks first-come first-served")
    plans = [RoadAgentPlan(m, v, d, g, "solved") for m, (v, d, g) in zip(missions, got, strict=True)]
    doc = RoadFleetResult(rm, plans, 0.1, [0] * 6, park=False).to_dict()
    assert check_roadmap_schedule(doc, rm, 1.0) == []
    for plan, g in zip(plans, goals, strict=True):  # each drives its fastest route
        assert sum(plan.durations) == ticks_to(graph, g[0])[plan.visits[0].node]
    best = plan_roadmap_fleet(rm, missions, tick=0.1, speed=1.0, park=False)
    assert best.solved
    assert check_roadmap_schedule(best.to_dict(), rm, 1.0) == []
    assert best.metrics()["makespan"] <= max(p.cost for p in plans)


@pytest.mark.parametrize("seed", range(6))
def test_order_keeping_execution_with_delays_is_conflict_free(seed):
    from agvplan.roadmap.execute import execute_plan

    rng = np.random.default_rng(200 + seed)
    blocked = rng.random((8, 10)) < 0.15
    rm = roadmap_from_grid(GridMap(blocked, "r", connectivity=8), 2.0)
    ids = [n.id for n in rm.nodes]
    perm = rng.permutation(len(ids))
    missions = [RoadMission(f"v{k}", ids[perm[k]], [ids[perm[10 + k]], ids[perm[20 + k]]], [1.0, 0.0])
                for k in range(6)]
    try:
        res = plan_roadmap_fleet(rm, missions, tick=0.5, speed=1.0)
    except InputError:
        pytest.skip("an unreachable goal on this random map")
    ran = execute_plan(res, np.random.default_rng(seed), delay_prob=0.5, delay_max=2.0)
    doc = ran.to_dict()
    assert check_roadmap_schedule(doc, rm, 1.0) == []
    for before, after in zip(res.agents, ran.agents, strict=True):
        assert after.solved == before.solved  # nobody stuck
        if before.solved:
            assert [v.node for v in after.visits] == [v.node for v in before.visits]
            assert sum(after.durations) >= sum(before.durations)
    assert any(sum(a.durations) > sum(b.durations) for a, b in zip(ran.agents, res.agents, strict=True))
