"""Typed option records for the scroll window and fleet execution (issue 10, point 1).

The truths here are hand-computed: the SPEC's defaults (H = R, side-wait limit 2R), the fields a
caller set, and equality of a run configured by a record with the same run configured by single
keywords (two independent ways of setting the same option).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from agvplan.catalog import describe_records, option_records
from agvplan.dynamic import Obstacle, simulate
from agvplan.dynamic.config import WindowConfig, window_config
from agvplan.dynamic.scenario import parse_scenario
from agvplan.dynamic.window import ScrollWindow
from agvplan.errors import InputError
from agvplan.fleet import AgentSpec, make_instance, plan_fleet
from agvplan.fleet.execute import ExecutionConfig, execute_schedule, execution_config
from agvplan.grid import GridMap
from cli_run import run_cli


def open_grid(w: int, h: int) -> GridMap:
    return GridMap(np.zeros((h, w), bool), f"open{w}x{h}")


def test_window_defaults_follow_the_radius():
    w = ScrollWindow(open_grid(9, 9), (8, 8), WindowConfig(radius=4))
    assert (w.radius, w.horizon, w.side_wait_limit) == (4, 4, 8)
    w = ScrollWindow(open_grid(9, 9), (8, 8), WindowConfig(radius=4), horizon=2)
    assert (w.radius, w.horizon, w.side_wait_limit) == (4, 2, 8)
    with pytest.raises(InputError, match=r"window\.radius"):
        window_config({"window": {"radius": 0}})
    with pytest.raises(InputError, match=r"unknown option window\.speed"):
        window_config({"window": {"speed": 1}})
    with pytest.raises(InputError, match=r"pso\.particles"):
        window_config({"pso": {"particles": 0}})


def test_simulate_record_equals_keywords():
    g = open_grid(12, 5)
    P = [(x, 2) for x in range(12)]
    obs = [Obstacle(id="o", start=(11, 2), velocity=(-1, 0))]
    a = simulate(g, (0, 2), (11, 2), obs, global_path=P, seed=3,
                 window=WindowConfig(radius=2, pass_first=False))
    b = simulate(g, (0, 2), (11, 2), obs, global_path=P, seed=3, radius=2, pass_first=False)
    assert a.to_dict()["agv"] == b.to_dict()["agv"] and a.events == b.events
    assert a.scenario["radius"] == 2 and a.scenario["horizon"] == 2
    assert a.scenario["pass_first"] is False
    # a head-on obstacle in a 5-wide corridor: the AGV reaches the goal without collision
    assert a.to_dict()["status"] == "solved" and a.collisions == 0


def test_scenario_window_section_and_pso(tmp_path):
    doc = {"builtin": "classic", "agv": {"start": [0, 1], "goal": [18, 19]},
           "window": {"radius": 5, "pso": {"particles": 12}}}
    scn = parse_scenario(doc)
    assert scn.window.radius == 5 and scn.window.pso.particles == 12
    assert window_config({"window": {"radius": 2}}, scn.window).pso.particles == 12
    top = parse_scenario({**doc, "window": {"radius": 5}, "pso": {"particles": 7}})
    assert top.window.pso.particles == 7
    with pytest.raises(InputError, match="once"):
        parse_scenario({**doc, "pso": {"particles": 7}})


def test_cli_simulate_set(tmp_path, capsys):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({
        "name": "corridor", "grid": ["00000000", "00000000", "00000000"],
        "agv": {"start": [0, 1], "goal": [7, 1]}, "planner": {"algorithm": "astar"}}))
    code, _, err = run_cli(["simulate", str(f), "--out", str(tmp_path / "o"),
                            "--set", "window.radius=4", "--set", "window.horizon=2"], capsys)
    assert code == 0, err
    doc = json.loads((tmp_path / "o" / "corridor" / "trajectory.json").read_text())
    assert doc["scenario"]["radius"] == 4 and doc["scenario"]["horizon"] == 2
    assert doc["status"] == "solved" and doc["steps"] == 7
    for bad, needle in ((["window.radius=0"], "window.radius"),
                        (["fleet.w_max=3"], "fleet"), (["radius=3"], "SECTION.NAME")):
        code, _, err = run_cli(["simulate", str(f), "--out", str(tmp_path / "o"),
                                *[a for s in bad for a in ("--set", s)]], capsys)
        assert code == 2 and err.startswith("agvplan: error:") and needle in err, err
        assert err.count("\n") == 1


def _fleet():
    g = open_grid(5, 5)
    inst = make_instance(g, [AgentSpec(0, (0, 0), [(4, 4)]), AgentSpec(1, (4, 0), [(0, 4)])])
    return plan_fleet(inst, "sipp")


def test_execution_record_equals_keywords():
    r = _fleet()
    a = execute_schedule(r, ExecutionConfig(local="window", delay_prob=0.3,
                                            window=WindowConfig(radius=2)), seed=5)
    b = execute_schedule(r, local="window", delay_prob=0.3, radius=2, seed=5)
    assert a.paths == b.paths and a.events == b.events
    assert a.metrics["status"] == "solved" and a.status.value == "solved"
    # each AGV needs at least 4 steps (Chebyshev distance 4); delays only add to the plan
    assert a.metrics["sum_of_costs"] >= a.metrics["planned_sum_of_costs"] >= 8
    cfg = execution_config({"execution": {"local": "window"}, "window": {"radius": 4},
                            "pso": {"particles": 9}})
    assert (cfg.local, cfg.window.radius, cfg.window.pso.particles) == ("window", 4, 9)


def test_execution_errors_name_options_not_flags():
    r = _fleet()
    for kw, needle in (({"delay_prob": 1.0}, "execution.delay_prob"),
                       ({"local": "pso"}, "execution.local"),
                       ({"replan": "nope"}, "re-planner"),
                       ({"radius": 0}, "window.radius")):
        with pytest.raises(InputError, match=needle) as info:
            execute_schedule(r, **kw)
        assert "--" not in str(info.value)


def test_deadlock_status():
    # one step cannot bring either AGV 4 cells: the step limit stops the run first
    r = _fleet()
    ex = execute_schedule(r, local="window", max_steps=1)
    assert ex.metrics["status"] == "timeout" and ex.metrics["deadlock"] is True


def test_algos_lists_every_record(capsys):
    names = {r["name"] for r in describe_records()}
    assert names == set(option_records()) >= {"window", "pso", "execution"}
    win = {p["name"]: p for p in next(r for r in describe_records()
                                       if r["name"] == "window")["params"]}
    assert win["radius"]["default"] == 3 and win["pso"]["default"] == "section pso.*"
    code, out, _ = run_cli(["algos"], capsys)
    assert code == 0
    for needle in ("window.radius", "window.pass_first", "pso.particles", "execution.local",
                   "execution.delay_prob"):
        assert needle in out
    code, out, _ = run_cli(["algos", "--json", "--options"], capsys)
    assert code == 0 and {r["name"] for r in json.loads(out)} == names
