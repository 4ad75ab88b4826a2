"""``kind: dynamic`` experiment specs (issue 6 point 1): moving-obstacle sweeps in the harness.

Truths used: a hand-built scenario whose obstacle positions are computed here by hand; an
independent recount (written here) of waits, executed length and collisions (vertex, swap,
diagonal crossing) from the stored trajectory; physical legality of every stored step checked
against the map's 0/1 rows; a direct call of :func:`agvplan.dynamic.simulate` with arguments
rebuilt here from the generator's documents; and the sequential run as the reference for the
distributed one.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import yaml

from agvplan.api import builtin_map
from agvplan.bench.runner import run_experiment
from agvplan.bench.spec import load_spec
from agvplan.bench.store import Store, export_results
from agvplan.dynamic import Obstacle, simulate
from agvplan.dynamic.generate import generate_scenarios
from agvplan.errors import InputError

# An open 8x8 floor with one wall block; the AGV crosses row 3, a forklift comes head-on.
ROWS = [
    "00000000",
    "00000000",
    "00000000",
    "00000000",
    "00000000",
    "00001100",
    "00000000",
    "00000000",
]
HAND = {
    "name": "forklift-1",
    "grid": ROWS,
    "agv": {"start": [0, 3], "goal": [7, 3]},
    "planner": {"algorithm": "astar"},
    "obstacles": [{"id": "forklift", "start": [7, 3], "velocity": [-1, 0], "appear": 0}],
}
GEN = [("head-on", 2, 0), ("side", 2, 1), ("unreachable", 1, 2), ("random", 2, 3)]
OVERRIDE = {"name": "iaca-adpa", "label": "adpa-small", "params": {"ants": 8, "iterations": 8}}


def write_spec(tmp: Path, **extra: object) -> Path:
    (tmp / "scen").mkdir(exist_ok=True)
    (tmp / "scen" / "forklift-1.yaml").write_text(yaml.safe_dump(HAND))
    spec = {
        "kind": "dynamic",
        "name": "dyn-test",
        "scenarios": ["scen/*.yaml"]
        + [{"generate": {"kind": k, "count": n, "seed": s}} for k, n, s in GEN],
        "algorithms": [OVERRIDE, {"name": "astar"}],
        "seeds": [0, 5],
        "batch_size": 4,
        **extra,
    }
    p = tmp / "dyn.yaml"
    p.write_text(yaml.safe_dump(spec))
    return p


N_SCEN = 1 + sum(n for _, n, _ in GEN)
N_RUNS = N_SCEN * 2 * 2

#: Columns that do not depend on the machine's clock or worker.
DETERMINISTIC = (
    "key", "kind", "map", "map_hash", "scen", "family", "start", "goal", "algorithm", "label",
    "params", "seed", "status", "length", "path", "reached", "steps", "collisions", "waits",
    "side_waits", "local_replans", "block_bypass", "global_replans", "step_asides",
    "extra_length",
)


def _trajectory_core(text: str) -> dict:
    t = json.loads(text)
    return {k: t[k] for k in ("reached", "steps", "collisions", "agv", "obstacles", "events")}


def _stable(rows: list[dict]) -> list[tuple]:
    return [
        tuple(r[c] for c in DETERMINISTIC) + (json.dumps(_trajectory_core(r["trajectory"])),)
        for r in rows
    ]


@pytest.fixture(scope="module")
def sequential(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict]]:
    tmp = tmp_path_factory.mktemp("dyn")
    exp = load_spec(write_spec(tmp))
    s = run_experiment(exp, tmp / "out", workers=0, progress=False)
    assert (s.done, s.errors) == (N_RUNS, 0)
    with Store(tmp / "out", create=False) as store:
        rows = store.rows()
    return tmp, rows


# ----------------------------------------------------------------------------- expansion
def test_expansion_and_keys(tmp_path: Path) -> None:
    exp = load_spec(write_spec(tmp_path))
    assert len(exp.runs) == N_RUNS and len({r.key for r in exp.runs}) == N_RUNS
    assert {r.kind for r in exp.runs} == {"dynamic"}
    fams = {r.family for r in exp.runs}
    assert fams == {"forklift", "head-on", "side", "unreachable", "random"}
    assert {"iaca-adpa", "astar", "pso"} <= set(exp.algorithms)
    # the override reaches the scenario document; the scenario's planner seed is kept
    for r in exp.runs:
        assert r.scenario["planner"]["algorithm"] == r.algorithm
        if r.algorithm == "iaca-adpa":
            assert r.scenario["planner"]["params"] == {"ants": 8, "iterations": 8}
    # keys are stable across loads and do not depend on the scenario's name
    again = load_spec(write_spec(tmp_path))
    assert [r.key for r in again.runs] == [r.key for r in exp.runs]
    renamed = {**HAND, "name": "other-name", "description": "same content"}
    (tmp_path / "scen" / "forklift-1.yaml").write_text(yaml.safe_dump(renamed))
    spec = yaml.safe_load((tmp_path / "dyn.yaml").read_text())
    spec["scenarios"] = ["scen/*.yaml"]
    ren = load_spec(tmp_path / "dyn.yaml", data=spec)
    hand_keys = {r.key for r in exp.runs if r.source == "forklift-1"}
    assert {r.key for r in ren.runs} == hand_keys
    # ... but do on its content
    moved = {**HAND, "obstacles": [{**HAND["obstacles"][0], "appear": 1}]}
    (tmp_path / "scen" / "forklift-1.yaml").write_text(yaml.safe_dump(moved))
    assert not {r.key for r in load_spec(tmp_path / "dyn.yaml", data=spec).runs} & hand_keys


def test_without_algorithms_each_scenario_uses_its_planner(tmp_path: Path) -> None:
    write_spec(tmp_path)
    spec = {"kind": "dynamic", "scenarios": ["scen/forklift-1.yaml",
                                            {"generate": {"kind": "side", "count": 2}}]}
    exp = load_spec(tmp_path / "x.yaml", data=spec)
    assert len(exp.runs) == 3  # seeds default to [0]
    assert [r.algorithm for r in exp.runs] == ["astar", "iaca-adpa", "iaca-adpa"]
    # generated documents carry the generator's default colony (SPEC 7.5 builds P with it)
    assert exp.runs[1].params == {"ants": 30, "iterations": 30}


# ----------------------------------------------------------------------------- stored runs
def _legal(a: list[int], b: list[int]) -> bool:
    dx, dy = b[0] - a[0], b[1] - a[1]
    if max(abs(dx), abs(dy)) > 1 or not (0 <= b[0] < 8 and 0 <= b[1] < 8):
        return False
    if ROWS[b[1]][b[0]] == "1":
        return False
    if dx and dy:  # no corner cutting
        return ROWS[a[1]][b[0]] == "0" and ROWS[b[1]][a[0]] == "0"
    return True


def _collisions(agv: list, obstacles: dict) -> int:
    """Independent recount: vertex, swap and diagonal-crossing conflicts per (step, obstacle)."""
    n = 0
    for track in obstacles.values():
        if track[0] is not None and track[0] == agv[0]:
            n += 1
        for t in range(len(agv) - 1):
            a, b, c, d = agv[t], agv[t + 1], track[t], track[t + 1]
            if d is None:
                continue
            if b == d:
                n += 1
            elif c is not None and a == d and b == c:
                n += 1
            elif (c is not None and a[0] != b[0] and a[1] != b[1] and c[0] != d[0]
                  and c[1] != d[1] and a[0] + b[0] == c[0] + d[0] and a[1] + b[1] == c[1] + d[1]):
                n += 1
    return n


def _length(cells: list) -> float:
    return sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(cells, cells[1:], strict=False))


def test_stored_metrics_are_consistent_with_the_trajectory(sequential) -> None:
    _, rows = sequential
    assert len(rows) == N_RUNS
    for r in rows:
        traj = json.loads(r["trajectory"])
        agv = traj["agv"]
        assert json.loads(r["path"]) == agv
        assert r["steps"] == len(agv) - 1
        assert r["waits"] == sum(1 for a, b in zip(agv, agv[1:], strict=False) if a == b)
        assert r["collisions"] == _collisions(agv, traj["obstacles"])
        assert r["length"] == pytest.approx(_length(agv))
        assert bool(r["reached"]) == (agv[-1] == json.loads(r["goal"]))
        assert (r["status"] == "solved") == bool(r["reached"])
        assert r["status"] in ("solved", "timeout", "no_path")
        glen = _length(traj["scenario"]["global_path"])
        if r["reached"]:
            assert r["extra_length"] == pytest.approx(_length(agv) - glen)
        kinds = [e["kind"] for e in traj["events"]]
        assert r["local_replans"] == kinds.count("local_replan")
        assert r["global_replans"] == kinds.count("global_replan")
        assert r["block_bypass"] == kinds.count("block_bypass")
        assert r["step_asides"] == kinds.count("step_aside")
        assert r["decision_ms_median"] is not None and r["decision_ms_mean"] > 0
        if r["family"] == "forklift":  # the hand-built scenario on its 8x8 grid
            assert r["map_width"] == 8 and r["agents"] is None
            assert all(_legal(a, b) for a, b in zip(agv, agv[1:], strict=False))
            # constant velocity [-1, 0] from x = 7 on row 3, stopping at the border
            want = [[max(0, 7 - t), 3] for t in range(len(agv))]
            assert traj["obstacles"]["forklift"] == want
            assert r["reached"] and r["collisions"] == 0  # a head-on case with room to dodge


def _obstacles(doc: dict) -> list[Obstacle]:
    out = []
    for o in doc["obstacles"]:
        wp = o.get("waypoints")
        out.append(Obstacle(
            id=o["id"], appear=o.get("appear", 0),
            waypoints=None if wp is None else tuple(tuple(c) for c in wp),
            start=None if wp is not None else tuple(o["start"]),
            velocity=(0, 0) if wp is not None else tuple(o["velocity"]),
        ))
    return out


def test_stored_results_equal_a_direct_simulate_call(sequential) -> None:
    _, rows = sequential
    grid = builtin_map("classic")
    docs = {}
    for kind, n, seed in GEN:
        for d in generate_scenarios(kind, grid, n, map_ref={"builtin": "classic"}, seed=seed):
            docs[d["name"]] = d
    checked = 0
    for r in rows:
        if r["family"] == "forklift":
            continue
        doc = docs[r["scen"]]
        params = json.loads(r["params"])
        res = simulate(
            grid, tuple(doc["agv"]["start"]), tuple(doc["agv"]["goal"]), _obstacles(doc),
            algorithm=r["algorithm"], planner_params=params or None,
            planner_seed=doc["planner"]["seed"], radius=doc["window"]["radius"],
            seed=r["seed"],
        )
        m = res.metrics
        assert bool(r["reached"]) == res.reached
        assert r["steps"] == res.steps and r["collisions"] == res.collisions
        for k in ("waits", "side_waits", "local_replans", "block_bypass", "global_replans",
                  "step_asides"):
            assert r[k] == m[k], k
        if res.reached:
            assert r["extra_length"] == pytest.approx(m["extra_length"])
        traj = json.loads(r["trajectory"])
        assert traj["agv"] == [list(c) for c in res.agv]
        assert traj["events"] == res.events
        checked += 1
    assert checked == (N_SCEN - 1) * 4


def test_distributed_run_gives_identical_rows(sequential, tmp_path: Path) -> None:
    tmp, rows = sequential
    exp = load_spec(write_spec(tmp_path))
    s = run_experiment(exp, tmp_path / "out", workers=2, progress=False)
    assert (s.done, s.errors, s.workers) == (N_RUNS, 0, 2)
    with Store(tmp_path / "out", create=False) as store:
        dist = store.rows()
    assert _stable(dist) == _stable(rows)
    assert len({r["worker"] for r in dist}) == 2  # both workers took batches


def test_resume_skips_finished_keys(sequential, tmp_path: Path) -> None:
    _, rows = sequential
    exp = load_spec(write_spec(tmp_path))
    out = tmp_path / "out"

    def stop(n: int) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_experiment(exp, out, workers=0, progress=False, on_batch=stop)
    with Store(out, create=False) as store:
        first = store.rows()
    assert len(first) == 4  # one batch committed before the interrupt
    s = run_experiment(exp, out, workers=0, progress=False)
    assert (s.skipped, s.done) == (4, N_RUNS - 4)
    with Store(out, create=False) as store:
        after = store.rows()
    assert sorted(r["key"] for r in after) == sorted(r.key for r in exp.runs)
    by_key = {r["key"]: r for r in after}
    for r in first:  # finished rows are untouched by the resumed run
        assert by_key[r["key"]] == r
    assert _stable(after) == _stable(rows)
    s = run_experiment(exp, out, workers=0, progress=False)
    assert (s.skipped, s.done) == (N_RUNS, 0)


# ----------------------------------------------------------------------------- export, report
def test_export_and_report(sequential, tmp_path: Path) -> None:
    import csv

    from agvplan.cli import main

    tmp, rows = sequential
    out = tmp_path / "mixed"
    # a plan run in the same directory: the report keeps the kinds apart
    plan = {"maps": ["builtin:classic"], "pairs": [{"paper": True}],
            "algorithms": [{"name": "astar"}]}
    run_experiment(load_spec(tmp_path / "p.yaml", data=plan), out, workers=0, progress=False)
    exp = load_spec(write_spec(tmp_path))
    run_experiment(exp, out, workers=0, progress=False)
    path = export_results(out, "csv")
    with path.open(newline="") as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == N_RUNS + 1
    dyn = [t for t in table if t["kind"] == "dynamic"]
    assert len(dyn) == N_RUNS
    by_key = {r["key"]: r for r in rows}
    for t in dyn:
        r = by_key[t["key"]]
        assert int(t["reached"]) == r["reached"] and int(t["collisions"]) == r["collisions"]
        assert int(t["steps"]) == r["steps"] and t["family"] == r["family"]
    with pytest.raises(SystemExit) as ex:
        main(["report", str(out)])
    assert ex.value.code in (0, None)
    text = (out / "report.md").read_text()
    assert "## Per algorithm and map" in text and "## Moving obstacles (kind: dynamic)" in text
    plan_line = next(ln for ln in text.splitlines() if ln.startswith("| astar | classic_20x20 |"))
    assert plan_line.split("|")[3].strip() == "1"  # only the plan run, not the dynamic ones
    for label in ("adpa-small", "astar"):
        mine = [r for r in rows if r["label"] == label]
        for fam in sorted({r["family"] for r in mine}) + ["all"]:
            grp = [r for r in mine if fam in ("all", r["family"])]
            line = next(ln for ln in text.splitlines() if ln.startswith(f"| {label} | {fam} |"))
            cells = [c.strip() for c in line.split("|")[1:-1]]
            assert int(cells[2]) == len(grp)
            assert cells[3] == f"{sum(r['reached'] for r in grp) / len(grp):.1%}"
            free = sum(r["collisions"] == 0 for r in grp) / len(grp)
            assert cells[4] == f"{free:.1%}"


# ----------------------------------------------------------------------------- bad specs
BAD = [
    ({"scenarios": []}, "scenarios: a dynamic spec needs at least one entry"),
    ({"scenarios": [{"generate": {"kind": "sideways", "count": 2}}]},
     "scenarios[0].generate.kind"),
    ({"scenarios": [{"generate": {"kind": "side", "count": 0}}]}, "scenarios[0].generate.count"),
    ({"scenarios": [{"generate": {"kind": "side"}}]}, "scenarios[0].generate.count"),
    ({"scenarios": [{"generate": {"kind": "side", "count": 1, "sede": 3}}]},
     "scenarios[0].generate.sede: unknown field"),
    ({"scenarios": [{"generate": {"kind": "side", "count": 1, "map": "builtin:nope"}}]},
     "scenarios[0].generate.map"),
    ({"scenarios": [{"generate": {"kind": "side", "count": 1, "map": "maps/none.map"}}]},
     "scenarios[0].generate.map: file not found"),
    ({"scenarios": [{"path": "a.yaml", "generate": {"kind": "side", "count": 1}}]},
     "scenarios[0]: give exactly one of path or generate"),
    ({"scenarios": [3]}, "scenarios[0]: expected a path/glob"),
    ({"scenarios": ["nothing/*.yaml"]}, "scenarios[0]: no file matches"),
    ({"scenarios": ["bad/velocity.yaml"]}, "scenarios[0]: "),
    ({"scenarios": ["scen/*.yaml"], "algorithms": [{"name": "tacoo"}]}, "algorithms[0].name"),
    ({"scenarios": ["scen/*.yaml"], "algorithms": [{"name": "iaca", "params": {"antz": 2}}]},
     "algorithms[0].params: unknown parameter 'antz'"),
    ({"scenarios": ["scen/*.yaml"], "maps": ["builtin:classic"]},
     "maps: not used by kind: dynamic"),
    ({"kind": "plan", "scenarios": ["scen/*.yaml"], "maps": ["builtin:classic"],
      "pairs": [{"paper": True}], "algorithms": [{"name": "astar"}]},
     "scenarios: only for kind: dynamic"),
    ({"kind": "plan", "maps": ["builtin:classic"], "pairs": [{"paper": True}]},
     "algorithms: Field required"),
]


@pytest.mark.parametrize(("patch", "message"), BAD)
def test_malformed_dynamic_specs_name_the_field(tmp_path: Path, patch: dict,
                                                message: str) -> None:
    write_spec(tmp_path)
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "velocity.yaml").write_text(yaml.safe_dump(
        {**HAND, "obstacles": [{"id": "f", "start": [7, 3], "velocity": [2, 0]}]}))
    spec = {"kind": "dynamic", **patch}
    with pytest.raises(InputError) as ex:
        load_spec(tmp_path / "bad.yaml", data=spec)
    text = str(ex.value)
    assert text.startswith("bad.yaml: ") and message in text, text
    if "velocity" in str(patch):
        assert "velocity" in text and "velocity.yaml" in text


def test_cli_fails_before_any_run(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from agvplan.cli import main

    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump({"kind": "dynamic", "scenarios": [
        {"generate": {"kind": "side", "count": 2}},
        {"generate": {"kind": "head-on", "count": 2, "radius": 0}}]}))
    with pytest.raises(SystemExit) as ex:
        main(["bench", str(p), "--out", str(tmp_path / "out"), "--workers", "0"])
    assert ex.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "scenarios[1].generate.radius" in err[0], err
    assert not (tmp_path / "out").exists()


def test_history_false_drops_the_trajectory(tmp_path: Path) -> None:
    write_spec(tmp_path)
    spec = {"kind": "dynamic", "scenarios": ["scen/*.yaml"], "history": False}
    exp = load_spec(tmp_path / "h.yaml", data=spec)
    run_experiment(exp, tmp_path / "out", workers=0, progress=False)
    with Store(tmp_path / "out", create=False) as store:
        (row,) = store.rows()
    assert row["trajectory"] is None and row["reached"] == 1
    assert json.loads(row["path"])[-1] == HAND["agv"]["goal"]
