"""Robust execution, the container terminal, the fleet CLI and the terminal demo (issue 5)."""

from __future__ import annotations

import json
from collections import deque
from pathlib import Path

import numpy as np
import pytest

from agvplan.errors import InputError
from agvplan.fleet import AgentSpec, load_fleet_yaml, load_scen_instance, make_instance, plan_fleet
from agvplan.fleet.execute import execute_schedule
from agvplan.fleet.terminal import make_tasks, make_terminal, terminal_instance
from agvplan.grid import GridMap
from agvplan.io.movingai import read_movingai_map
from cli_run import run_cli
from fleet_validator import validate
from oracles import require_shared

FAST = {"ants": 10, "iterations": 10}
EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "fleet"




def scen50():
    d = require_shared() / "movingai" / "mapf" / "random-32-32-10"
    return load_scen_instance(d / "random-32-32-10.map", d / "random-32-32-10-random-1.scen", 50)


def dedup(p):
    return [tuple(c) for k, c in enumerate(p) if k == 0 or tuple(c) != tuple(p[k - 1])]


def obstacle_hits(agv_paths, obstacles) -> int:
    """AGV-vs-vehicle collisions (vertex, swap, crossing); ``None`` = vehicle absent."""
    hits = 0
    horizon = max([len(p) for p in agv_paths] + [len(o) for o in obstacles])

    def at(p, t):
        return p[min(t, len(p) - 1)] if p else None

    for t in range(horizon):
        for o in obstacles:
            o0 = at(o, t) if t < len(o) else None
            o1 = at(o, t + 1) if t + 1 < len(o) else None
            for p in agv_paths:
                a0, a1 = tuple(at(p, t)), tuple(at(p, t + 1))
                if o0 is not None and tuple(o0) == a0:
                    hits += 1
                if o0 is not None and o1 is not None and (tuple(o0), tuple(o1)) == (a1, a0) \
                        and a0 != a1:
                    hits += 1
    return hits


# --------------------------------------------------------------------------------- execution
def test_on_time_execution_is_the_plan():
    inst = scen50()
    r = plan_fleet(inst, "sipp")
    ex = execute_schedule(r)
    assert ex.metrics["collisions"] == 0 and ex.metrics["delay_cost"] == 0
    for planned, run in zip(r.paths(), ex.paths, strict=True):
        n = len(planned)
        assert [tuple(c) for c in run[:n]] == [tuple(c) for c in planned]


@pytest.mark.parametrize("p", [0.1, 0.3])
def test_delays_never_collide(p):
    inst = scen50()
    r = plan_fleet(inst, "sipp")
    ex = execute_schedule(r, delay_prob=p, seed=5)
    m = ex.metrics
    agents = [{"start": a.spec.start, "goal": a.spec.goal, "path": q}
              for a, q in zip(r.agents, ex.paths, strict=True)]
    assert validate(inst.grid.blocked, agents, connectivity=4) == []
    assert m["completed"] == 50 and not m["deadlock"] and m["collisions"] == 0
    assert m["injected_delays"] > 0
    assert m["sum_of_costs"] >= m["planned_sum_of_costs"]
    assert m["delay_cost"] == m["sum_of_costs"] - m["planned_sum_of_costs"] > 0
    for planned, run in zip(r.paths(), ex.paths, strict=True):
        assert dedup(run) == dedup(planned)  # same route, only later


def test_delays_on_random_instances_with_margin():
    rng = np.random.default_rng(3)
    runs = 0
    while runs < 25:
        h, w = int(rng.integers(6, 12)), int(rng.integers(6, 12))
        blocked = rng.random((h, w)) < 0.15
        conn = int(rng.choice([4, 8]))
        g = GridMap(blocked, "r", connectivity=conn)
        free = [tuple(int(v) for v in c[::-1]) for c in np.argwhere(~blocked)]
        n = min(12, len(free) // 4)
        pick = rng.permutation(len(free))
        agents = [AgentSpec(i, free[pick[i]], [free[pick[n + i]]]) for i in range(n)]
        try:
            inst = make_instance(g, agents)
            margin = runs % 2
            r = plan_fleet(inst, "itw", reroute="sipp", margin=margin, planner_params=FAST)
        except InputError:  # unreachable goal on this random map
            continue
        ex = execute_schedule(r, delay_prob=0.25, seed=runs, margin=margin)
        solved = [a for a in r.agents if a.solved]
        agents = [{"start": a.spec.start, "goal": a.spec.goal, "path": q}
                  for a, q in zip(solved, ex.paths, strict=True)]
        failed = [{"start": a.spec.start, "goal": a.spec.start, "path": [a.spec.start]}
                  for a in r.agents if not a.solved]
        assert validate(blocked, agents + failed, connectivity=conn) == []
        assert ex.metrics["collisions"] == 0
        runs += 1


def test_agv_steps_aside_for_a_manned_vehicle():
    # an AGV parked in the middle of a 3-wide lane; a manned vehicle drives along row 1
    g = GridMap(np.zeros((3, 9), bool), "lane", connectivity=4)
    inst = make_instance(g, [AgentSpec(0, (2, 1), [(4, 1)])])
    r = plan_fleet(inst, "sipp")
    vehicle = [None, None] + [(x, 1) for x in range(9)]
    ex = execute_schedule(r, obstacles=[vehicle])
    assert ex.metrics["side_steps"] >= 1 and ex.metrics["collisions"] == 0
    assert obstacle_hits(ex.paths, ex.obstacles) == 0
    assert tuple(ex.paths[0][-1]) == (4, 1)  # back at its goal
    track = [c for c in ex.obstacles[0] if c is not None]
    assert tuple(track[-1]) == (8, 1)  # the vehicle got through


# --------------------------------------------------------------------------------- terminal
def _reach(blocked, a, b):
    seen, q = {a}, deque([a])
    while q:
        x, y = q.popleft()
        if (x, y) == b:
            return True
        for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            n = (x + dx, y + dy)
            if 0 <= n[0] < blocked.shape[1] and 0 <= n[1] < blocked.shape[0] \
                    and not blocked[n[1], n[0]] and n not in seen:
                seen.add(n)
                q.append(n)
    return False


@pytest.mark.parametrize(("q", "b"), [(1, 1), (2, 4), (4, 6)])
def test_terminal_layout(q, b):
    lay = make_terminal(q, b)
    g = lay.grid
    assert g.width == 2 * 3 + b * 4 + (b - 1) * 2 and g.height == 1 + 3 + 2 + 4 + 8
    assert g.blocked[0].all()  # quay wall
    assert len(lay.qc_points) == q and all(y == 1 for _, y in lay.qc_points)
    assert len(set(lay.qc_points)) == q
    assert len(lay.blocks) == b and all(len(p) == 2 for p in lay.block_points)
    yard0 = lay.rows["yard"][0]
    for (x0, y0, x1, _), pts in zip(lay.blocks, lay.block_points, strict=True):
        assert y0 == yard0
        for x, y in pts:
            assert x0 <= x <= x1 and y == yard0 + 1 and not g.blocked[y, x]
            assert not g.blocked[y - 1, x]  # bay entrance from the apron
            assert _reach(g.blocked, lay.qc_points[0], (x, y))
    for d in lay.depots:
        assert not g.blocked[d[1], d[0]] and lay.rows["buffer"][0] <= d[1]


def test_terminal_tasks_and_plan():
    lay = make_terminal(2, 3)
    tasks = make_tasks(lay, 10, np.random.default_rng(1))
    bays = {p for pts in lay.block_points for p in pts}
    for t in tasks:
        if t.kind == "discharge":
            assert t.pickup in lay.qc_points and t.dropoff in bays
        else:
            assert t.pickup in bays and t.dropoff in lay.qc_points
    inst = terminal_instance(lay, 4, tasks)
    for k, a in enumerate(inst.agents):
        assert a.start == a.goal == lay.depots[k]
        assert len(a.goals) == 2 * len(tasks[k::4]) + 1
    services = [a.services for a in inst.agents]
    for method in ("itw", "sipp"):
        d = plan_fleet(inst, method, planner_params=FAST).to_dict()
        assert validate(lay.grid.blocked, d["agents"], connectivity=8, services=services) == []
        assert d["metrics"]["solved"]
    with pytest.raises(InputError, match="depots"):
        terminal_instance(lay, 500, tasks)


# --------------------------------------------------------------------------------- CLI
def test_cli_fleet_scen_json_execute(tmp_path, capsys):
    d = require_shared() / "movingai" / "mapf" / "room-32-32-4"
    out = tmp_path / "s.json"
    code, text, err = run_cli([
        "fleet", str(d / "room-32-32-4.map"), "--scen", str(d / "room-32-32-4-random-1.scen"),
        "--agents", "20", "--method", "sipp", "--json", str(out), "--execute",
        "--delay-prob", "0.2",
    ], capsys)
    assert code == 0, err
    s = json.loads(out.read_text())
    assert list(s) == ["map", "connectivity", "method", "agents", "metrics"]
    assert s["connectivity"] == 4 and len(s["agents"]) == 20
    g = read_movingai_map(d / "room-32-32-4.map", connectivity=4)
    assert validate(g.blocked, s["agents"], connectivity=4) == []
    assert s["metrics"]["execution"]["collisions"] == 0
    assert "execution:" in text


def test_cli_fleet_yaml_independent_and_gif(tmp_path, capsys):
    y = EXAMPLES / "classic_4agvs.yaml"
    gif = tmp_path / "f.gif"
    code, text, _ = run_cli(["fleet", str(y), "--method", "itw", "--set", "ants=20",
                         "--set", "iterations=20", "--gif", str(gif)], capsys)
    assert code == 0 and gif.stat().st_size > 0
    from PIL import Image

    assert Image.open(gif).n_frames > 5
    code, text, _ = run_cli(["fleet", str(y), "--method", "independent", "--set", "ants=20",
                         "--set", "iterations=20"], capsys)
    assert code in (0, 1) and "conflicts found" in text


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--agents", "5000"], "461 rows"),
        ([], "--agents"),
        (["--agents", "3", "--method", "cbs"], "method"),
        (["--agents", "3", "--margin", "-1"], "margin"),
        (["--agents", "3", "--delay-prob", "1.5"], "delay-prob"),
        (["--agents", "3", "--json", "/nonexistent/dir/x.json"], "does not exist"),
        (["--agents", "3", "--connectivity", "6"], "connectivity"),
    ],
)
def test_cli_bad_input_one_line(extra, needle, capsys):
    d = require_shared() / "movingai" / "mapf" / "random-32-32-10"
    code, _, err = run_cli(["fleet", str(d / "random-32-32-10.map"), "--scen",
                        str(d / "random-32-32-10-random-1.scen"), *extra], capsys)
    assert code == 2
    assert err.startswith("agvplan: error:") and needle in err and err.count("\n") == 1


def test_cli_bad_yaml(tmp_path, capsys):
    f = tmp_path / "f.yaml"
    f.write_text("map: classic\nagvs:\n  - {id: a, start: [0, 1], goals: [[4, 4]]}\n"
                 "  - {id: b, start: [0, 1], goals: [[3, 4]]}\n")
    code, _, err = run_cli(["fleet", str(f)], capsys)
    assert code == 2 and "same start" in err
    code, _, err = run_cli(["fleet", str(f), "--scen", "x.scen"], capsys)
    assert code == 2


def test_cli_terminal(tmp_path, capsys):
    out = tmp_path / "term"
    code, text, err = run_cli(["terminal", "--cranes", "2", "--blocks", "3", "--agvs", "4",
                           "--tasks", "6", "--out", str(out), "--set", "ants=20",
                           "--set", "iterations=20"], capsys)
    assert code == 0, err
    for f in ("terminal.map", "fleet.yaml", "schedule.json", "terminal.png"):
        assert (out / f).stat().st_size > 0
    inst = load_fleet_yaml(out / "fleet.yaml")
    assert len(inst.agents) == 4 and inst.grid.width == 2 * 3 + 3 * 4 + 2 * 2
    s = json.loads((out / "schedule.json").read_text())
    services = [a.services for a in inst.agents]
    assert validate(inst.grid.blocked, s["agents"], connectivity=8, services=services) == []
    assert all("goals" in a and "arrivals" in a for a in s["agents"])


def test_examples_load():
    for y in sorted(EXAMPLES.glob("*.yaml")):
        inst = load_fleet_yaml(y)
        assert inst.agents


def test_terminal_demo(tmp_path):
    from agvplan.cli.terminal_demo import run_terminal_demo

    d = run_terminal_demo(tmp_path / "demo")
    assert d["solved"] and d["collisions"] == 0
    assert d["execution"]["completed"] == d["execution"]["n_agents"] == 5
    for f in d["files"]:
        assert (tmp_path / "demo" / f).stat().st_size > 0
    assert {"fleet.gif", "schedule.json", "report.md"} <= set(d["files"])
    ex = json.loads((tmp_path / "demo" / "execution.json").read_text())
    agv_paths = [a["path"] for a in ex["agvs"]]
    assert obstacle_hits(agv_paths, ex["manned_vehicles"]) == 0
    g = read_movingai_map(tmp_path / "demo" / "terminal.map")
    agents = [{"start": p[0], "goal": p[-1], "path": p} for p in agv_paths]
    assert validate(g.blocked, agents, connectivity=8) == []
