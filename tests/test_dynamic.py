"""Scroll window, decision chain, simulator, scenario files and CLI (issue 4)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

import agvplan
from agvplan.dynamic import EVENT_KINDS, TRAJECTORY_KEYS, Obstacle, simulate
from agvplan.dynamic.scenario import load_scenario, parse_scenario
from agvplan.dynamic.window import classify, edge_conflict
from agvplan.errors import InputError
from agvplan.grid import GridMap
from agvplan.planners.pso import PSOParams
from cli_run import run_cli as _cli
from dynamic_oracle import conflict, legal, obstacle_positions


def _grid(rows: list[str]) -> GridMap:
    return GridMap(np.array([[c == "1" for c in r] for r in rows]), "test")


def _ob_dict(o: Obstacle) -> dict:
    if o.waypoints is not None:
        return {"id": o.id, "appear": o.appear, "waypoints": [list(c) for c in o.waypoints]}
    return {"id": o.id, "appear": o.appear, "start": list(o.start), "velocity": list(o.velocity)}


def check_physical(res, blocked: np.ndarray, obstacles: list[dict], eight=True, cc=False):
    """One legal move or a wait per step, never on a static obstacle, obstacle cells by the
    rules, and the collision count recomputed independently."""
    agv = res.agv
    T = len(agv) - 1
    for a, b in zip(agv, agv[1:], strict=False):
        assert a == b or legal(blocked, a, b, eight, cc), (a, b)
        assert not blocked[b[1], b[0]]
    tracks = {o["id"]: obstacle_positions(blocked, o, T) for o in obstacles}
    assert set(res.obstacles) == set(tracks)
    for oid, tr in tracks.items():
        assert [None if c is None else tuple(c) for c in res.obstacles[oid]] == tr, oid
    hits = sum(1 for tr in tracks.values() if tr[0] == agv[0])
    hits += sum(conflict(agv[t], agv[t + 1], tr[t], tr[t + 1])
                for t in range(T) for tr in tracks.values())
    assert hits == res.collisions
    return tracks


def run(grid, start, goal, obstacles, P, **kw):
    res = simulate(grid, start, goal, obstacles, global_path=P, **kw)
    check_physical(res, grid.blocked, [_ob_dict(o) for o in obstacles])
    return res


def kinds(res) -> list[str]:
    return [e["kind"] for e in res.events]


OPEN = ["0" * 12] * 7
ROW3 = [(x, 3) for x in range(12)]


# ------------------------------------------------------------------------------- primitives
def test_conflict_types_and_classification():
    assert edge_conflict((0, 0), (1, 0), (2, 0), (1, 0)) == "vertex"
    assert edge_conflict((0, 0), (1, 0), (1, 0), (0, 0)) == "swap"
    assert edge_conflict((0, 0), (1, 1), (1, 0), (0, 1)) == "crossing"
    assert edge_conflict((0, 0), (1, 1), (1, 1), (2, 2)) is None  # following, no overlap
    assert edge_conflict((0, 0), (1, 0), None, (1, 0)) == "vertex"  # appears there
    assert edge_conflict((0, 0), (1, 0), (1, 0), None) is None  # vanished
    assert classify((1, 0), (-1, 0), (3, 0)) == "head_on"
    assert classify((1, 0), (-1, 1), (3, 0)) == "head_on"  # 135 degrees
    assert classify((1, 0), (0, 1), (2, -2)) == "side"
    assert classify((1, 0), (1, 1), (2, 0)) == "following_ahead"  # 45 degrees, ahead
    assert classify((1, 0), (1, 0), (-2, 0)) == "following_behind"
    assert classify((1, 0), (0, 0), (2, 0)) == "stationary"
    assert classify((1, 0), (-1, 0), (2, 0), known=False) == "stationary"


def test_obstacle_rules_by_hand():
    g = _grid(["0000", "0010", "0000"])
    # moves right and stops for good in front of the blocked cell (2, 1)
    assert Obstacle("a", 1, start=(0, 1), velocity=(1, 0)).track(g, 4) == [
        None, (0, 1), (1, 1), (1, 1), (1, 1)]
    # a diagonal step that would cut the blocked corner (2, 1) counts as blocked
    assert Obstacle("b", 0, start=(1, 0), velocity=(1, 1)).track(g, 2) == [(1, 0)] * 3
    # stops at the border
    assert Obstacle("c", 0, start=(2, 2), velocity=(1, 0)).track(g, 3) == [
        (2, 2), (3, 2), (3, 2), (3, 2)]
    # waypoints: present for appear <= t < appear + len, absent before and after
    assert Obstacle("d", 2, waypoints=((0, 0), (1, 0))).track(g, 5) == [
        None, None, (0, 0), (1, 0), None, None]


# ------------------------------------------------------------------------ the decision chain
def test_side_collision_waits():
    g = _grid(OPEN)
    res = run(g, (0, 3), (11, 3), [Obstacle("f", 2, start=(5, 0), velocity=(0, 1))], ROW3)
    assert "side_wait" in kinds(res)
    ev = next(e for e in res.events if e["kind"] == "side_wait")
    assert ev["detail"]["class"] == "side" and ev["detail"]["obstacle"] == "f"
    t = ev["t"]
    assert res.agv[t] == res.agv[t + 1]  # it really waited
    assert res.reached and res.collisions == 0
    assert res.metrics["extra_length"] == pytest.approx(0.0)  # waiting adds no length


def test_head_on_collision_replans_locally_with_pso():
    g = _grid(OPEN)
    res = run(g, (0, 3), (11, 3), [Obstacle("f", 0, start=(9, 3), velocity=(-1, 0))], ROW3)
    ev = [e for e in res.events if e["kind"] == "local_replan"]
    assert ev and ev[0]["detail"]["class"] == "head_on"
    path = [tuple(c) for c in ev[0]["detail"]["path"]]
    assert path[0] == res.agv[ev[0]["t"]] and path[-1] == tuple(ev[0]["detail"]["target"])
    assert res.reached and res.collisions == 0
    assert res.metrics["local_replans"] >= 1


def test_head_on_with_the_lateral_encoding():
    g = _grid(OPEN)
    res = run(g, (0, 3), (11, 3), [Obstacle("f", 0, start=(9, 3), velocity=(-1, 0))], ROW3,
              pso=PSOParams(encoding="lateral"))
    assert "local_replan" in kinds(res)
    assert res.reached and res.collisions == 0


def test_literal_spec_options_answer_a_first_sighting_at_once():
    # SPEC 7.3 literally: a newly seen obstacle (v = 0) on the path -> head-on handling now
    g = _grid(OPEN)
    res = run(g, (0, 3), (11, 3), [Obstacle("f", 0, start=(9, 3), velocity=(-1, 0))], ROW3,
              defer_unknown=False, pass_first=False, cautious=False)
    first = res.events[0]
    assert first["detail"]["class"] == "stationary" and first["t"] == 3
    assert first["kind"] in ("block_bypass", "global_replan")
    assert res.scenario["defer_unknown"] is False
    assert res.collisions == 0 and res.reached


def test_stationary_obstacle_block_and_bypass():
    g = _grid(OPEN)
    res = run(g, (0, 3), (11, 3), [Obstacle("s", 0, start=(6, 3), velocity=(0, 0))], ROW3)
    ev = [e for e in res.events if e["kind"] == "block_bypass"]
    assert ev and ev[0]["detail"]["blocked"] == [6, 3]
    assert (6, 3) not in res.agv
    assert res.reached and res.collisions == 0
    assert res.metrics["extra_length"] > 0


TWO_CORRIDORS = ["111111111111", "000000000000", "011111111110", "011111111110",
                 "000000000000"]


@pytest.mark.parametrize("replan", ["planner", "astar"])
def test_blocked_corridor_global_replan(replan):
    g = _grid(TWO_CORRIDORS)
    P = [(x, 1) for x in range(1, 12)]
    res = run(g, (1, 1), (11, 1), [Obstacle("s", 0, start=(6, 1), velocity=(0, 0))], P,
              replan=replan)
    assert "global_replan" in kinds(res)
    # the bypass was tried first and failed (no way round (6, 1) inside the window)
    assert "block_bypass" not in kinds(res)
    assert res.reached and res.collisions == 0
    assert any(y == 4 for _, y in res.agv)  # went round by the lower corridor


def test_cornered_in_a_corridor_steps_aside_into_a_pocket():
    g = _grid(["1110111111", "0000000000", "1111111111"])
    P = [(x, 1) for x in range(1, 10)]
    res = run(g, (1, 1), (9, 1), [Obstacle("f", 0, start=(9, 1), velocity=(-1, 0))], P)
    assert "step_aside" in kinds(res)
    assert (3, 0) in res.agv  # hid in the pocket while the obstacle passed
    assert res.reached and res.collisions == 0


def test_unknown_velocity_is_cautious():
    # an obstacle appears right next to the AGV's next cell: never stepped next to it blindly
    g = _grid(OPEN)
    res = run(g, (0, 3), (11, 3), [Obstacle("p", 2, start=(4, 2), velocity=(-1, 0))], ROW3)
    assert res.collisions == 0 and res.reached


def test_same_seed_same_trajectory_and_json_keys():
    g = agvplan.builtin_map("classic")
    obs = [Obstacle("a", 3, start=(4, 12), velocity=(0, -1)),
           Obstacle("b", 0, start=(14, 14), velocity=(0, -1)),
           Obstacle("w", 5, waypoints=((9, 3), (9, 4), (9, 5), (9, 6)))]
    a = simulate(g, (0, 1), (18, 19), obs, seed=4)
    b = simulate(g, (0, 1), (18, 19), obs, seed=4)
    da, db = a.to_dict(), b.to_dict()
    assert tuple(da) == TRAJECTORY_KEYS
    for k in ("agv", "obstacles", "events", "reached", "steps", "collisions", "scenario"):
        assert da[k] == db[k], k
    json.dumps(da, allow_nan=False)
    assert len(da["agv"]) == da["steps"] + 1
    assert all(len(v) == da["steps"] + 1 for v in da["obstacles"].values())
    assert {e["kind"] for e in da["events"]} <= set(EVENT_KINDS)
    check_physical(a, g.blocked, [_ob_dict(o) for o in obs])


# ------------------------------------------------------------------------------ scenario files
def _write(tmp_path: Path, name: str, doc) -> Path:
    p = tmp_path / f"{name}.yaml"
    p.write_text(doc if isinstance(doc, str) else yaml.safe_dump(doc), encoding="utf-8")
    return p


BASE = {"builtin": "classic", "agv": {"start": [0, 1], "goal": [18, 19]},
        "planner": {"algorithm": "iaca-adpa", "seed": 0, "params": {"ants": 10, "iterations": 10}}}


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"colour": "red"}, "unknown key 'colour'"),
        ({"obstacles": [{"id": "a", "start": [4, 4], "velocity": [0, 1], "speed": 2}]},
         "unknown key 'obstacles.0.speed'"),
        ({"window": {"radius": 3, "shape": "round"}}, "unknown key 'window.shape'"),
        ({"obstacles": [{"id": "a", "start": [6, 0], "velocity": [0, 1]}]}, "static obstacle"),
        ({"obstacles": [{"id": "a", "start": [4, 4], "velocity": [2, 0]}]}, "out of range"),
        ({"obstacles": [{"id": "a", "waypoints": [[4, 4], [4, 5], [4, 7]]}]}, "jump"),
        ({"obstacles": [{"id": "a", "start": [40, 4], "velocity": [0, 0]}]}, "outside"),
        ({"obstacles": [{"id": "a", "start": [4, 4]}]}, "start and velocity"),
        ({"obstacles": [{"id": "a", "start": [4, 4], "velocity": [0, 0]},
                        {"id": "a", "start": [4, 9], "velocity": [0, 0]}]}, "duplicate id"),
        ({"agv": {"start": [6, 0], "goal": [18, 19]}}, "obstacle"),
        ({"grid": ["00", "00"]}, "exactly one of"),
        ({"builtin": "no_such_map"}, "no_such_map"),
        ({"planner": {"algorithm": "iaca-adpa", "params": {"antz": 3}}}, "unknown parameter"),
        ({"planner": {"algorithm": "dijkstra"}}, "unknown algorithm"),
        ({"pso": {"particles": 0}}, "pso.particles"),
    ],
)
def test_scenario_validation_errors_exit_2_one_line(tmp_path, capsys, change, needle):
    doc = {**BASE, **change}
    p = _write(tmp_path, "bad", doc)
    code, out, err = _cli(["simulate", str(p), "--out", str(tmp_path / "o")], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("agvplan: error:"), err
    assert needle in lines[0], lines[0]
    assert not (tmp_path / "o").exists()


def test_invalid_yaml_and_missing_file(tmp_path, capsys):
    p = _write(tmp_path, "broken", "agv: {start: [0, 1]\n  goal: ")
    code, _, err = _cli(["simulate", str(p)], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "YAML" in err
    code, _, err = _cli(["simulate", str(tmp_path / "none.yaml")], capsys)
    assert code == 2 and "not found" in err


def test_simulate_cli_writes_trajectory_and_gif(tmp_path, capsys):
    from PIL import Image

    maps = tmp_path / "maps"
    maps.mkdir()
    (maps / "open.txt").write_text("\n".join(" ".join("0" * 10) for _ in range(6)) + "\n")
    doc = {"name": "crossing", "map": "maps/open.txt", "agv": {"start": [0, 2], "goal": [9, 2]},
           "planner": {"algorithm": "iaca-adpa", "seed": 1,
                       "params": {"ants": 10, "iterations": 10}},
           "obstacles": [{"id": "walker", "waypoints": [[5, 0], [5, 1], [5, 2], [5, 3]],
                          "appear": 3},
                         {"id": "cart", "start": [9, 4], "velocity": [-1, 0], "appear": 1}]}
    p = _write(tmp_path, "file_stem", doc)
    out = tmp_path / "runs"
    code, text, err = _cli(["simulate", str(p), "--out", str(out), "--gif", "--seed", "3"],
                           capsys)
    assert err == ""
    d = json.loads((out / "crossing" / "trajectory.json").read_text())
    assert tuple(d) == TRAJECTORY_KEYS
    assert code == (0 if d["reached"] and d["collisions"] == 0 else 1)
    assert d["scenario"]["seed"] == 3 and d["scenario"]["name"] == "crossing"
    assert d["obstacles"]["walker"][:3] == [None, None, None]
    assert d["obstacles"]["walker"][3] == [5, 0]
    grid = load_scenario(p).grid
    T = d["steps"]
    for o in doc["obstacles"]:
        tr = obstacle_positions(grid.blocked, o, T)
        assert [None if c is None else tuple(c) for c in d["obstacles"][o["id"]]] == tr
    for e in d["events"]:
        assert set(e) == {"t", "kind", "detail"} and e["kind"] in EVENT_KINDS
    with Image.open(out / "crossing" / "animation.gif") as im:
        assert im.n_frames == T + 1
    # the file's stem names the folder when the scenario has no name
    doc.pop("name")
    p2 = _write(tmp_path, "stem_only", doc)
    code, _, _ = _cli(["simulate", str(p2), "--out", str(out)], capsys)
    assert (out / "stem_only" / "trajectory.json").exists()


@pytest.mark.parametrize("kind", ["head-on", "side", "unreachable", "random"])
def test_scenarios_generate_cli(tmp_path, capsys, kind):
    out = tmp_path / kind
    code, text, err = _cli(["scenarios", "generate", "--kind", kind, "--count", "3",
                            "--out", str(out), "--seed", "5"], capsys)
    assert code == 0, err
    files = sorted(out.glob("*.yaml"))
    assert len(files) == 3
    for f in files:
        scn = load_scenario(f)
        assert scn.grid.name.startswith("classic")
        res = scn.run()
        P = res.global_path
        blocked = scn.grid.blocked
        obs = scn.spec.model_dump()["obstacles"]
        obs = [{k: v for k, v in o.items() if v is not None} for o in obs]
        tracks = check_physical(res, blocked, obs)
        o = obs[0]
        if kind == "head-on":
            # at the far end of a straight run of >= 6 cells of P, moving against it
            k = P.index(tuple(o["start"]))
            v = o["velocity"]
            run_cells = P[k - 5 : k + 1]
            assert len(run_cells) == 6
            assert all(b[0] - a[0] == -v[0] and b[1] - a[1] == -v[1]
                       for a, b in zip(run_cells, run_cells[1:], strict=False))
        elif kind == "side":
            j = o["appear"] + 3
            assert tracks[o["id"]][j] == P[j]  # at P[j] when the AGV would be
            d = (P[j][0] - P[j - 1][0], P[j][1] - P[j - 1][1])
            assert d[0] * o["velocity"][0] + d[1] * o["velocity"][1] == 0  # perpendicular
        elif kind == "unreachable":
            assert tuple(o["start"]) in P


def test_generate_cli_bad_input(tmp_path, capsys):
    code, _, err = _cli(["scenarios", "generate", "--kind", "diagonal", "--out",
                         str(tmp_path / "x")], capsys)
    assert code == 2 and "--kind" in err and len(err.strip().splitlines()) == 1
    code, _, err = _cli(["scenarios", "generate", "--kind", "side", "--map", "nowhere.map",
                         "--out", str(tmp_path / "x")], capsys)
    assert code == 2 and "nowhere.map" in err


def test_parse_scenario_grid_rows_and_defaults():
    scn = parse_scenario({"grid": ["0000", "0110", "0000"], "agv": {"start": [0, 0],
                          "goal": [3, 2]}})
    assert scn.grid.width == 4 and scn.grid.blocked[1, 1]
    assert scn.spec.window.radius == 3 and scn.spec.planner.algorithm == "iaca-adpa"
    res = scn.run()
    assert res.reached and res.steps >= 3


def test_paper_cases_show_their_decision_and_draw(tmp_path):
    from agvplan.dynamic.cases import CASE_EVENTS, paper_cases
    from agvplan.viz.dynamic import dynamic_figure

    grid, cases = paper_cases()
    assert [k for k, _ in cases] == ["head-on", "side", "unreachable"]
    for kind, res in cases:
        kinds = {e["kind"] for e in res.events}
        assert res.reached and res.collisions == 0, kind
        assert kinds & CASE_EVENTS[kind], (kind, kinds)
        # the run is on the paper's problem: classic map, (1, 19) -> (19, 1)
        assert tuple(res.agv[0]) == (0, 1) and tuple(res.agv[-1]) == (18, 19)
    p = dynamic_figure(tmp_path / "dynamic.png", cases, grid)
    assert p.exists() and p.stat().st_size > 10000
    with pytest.raises(InputError):
        dynamic_figure(tmp_path / "none.png", [], grid)


EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples" / "scenarios").glob("*.yaml"))


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_scenarios_run_cleanly(path):
    scn = load_scenario(path)
    res = scn.run()
    obs = [{k: v for k, v in o.items() if v is not None}
           for o in scn.spec.model_dump()["obstacles"]]
    check_physical(res, scn.grid.blocked, obs)
    assert res.reached and res.collisions == 0
