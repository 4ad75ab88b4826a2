"""``kind: fleet`` experiment specs (issue 6): multi-AGV sweeps through the same store.

Truths used: the MAPF .scen rows read with plain string splitting, the independent schedule
validator of tests/fleet_validator.py and its BFS step distances (the sum-of-costs lower bound).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from agvplan.bench.runner import run_experiment
from agvplan.bench.spec import load_spec
from agvplan.bench.store import Store
from agvplan.errors import InputError
from fleet_validator import step_distance, validate
from oracles import read_movingai, shared_data_dir


@pytest.fixture(scope="module")
def mapf() -> Path:
    root = shared_data_dir()
    d = None if root is None else root / "movingai" / "mapf" / "random-32-32-10"
    if d is None or not d.is_dir():
        pytest.skip("shared MAPF data (movingai/mapf/random-32-32-10) not found")
    return d


def fleet_spec(d: Path) -> dict:
    return {
        "kind": "fleet",
        "name": "fleet-small",
        "connectivity": 4,
        "fleets": [{"map": str(d / "random-32-32-10.map"),
                    "scen": str(d / "random-32-32-10-random-[12].scen"), "agents": [3, 6]}],
        "algorithms": [
            {"name": "sipp"},
            {"name": "itw", "params": {"planner": "iaca-adpa+",
                                       "planner_params": {"ants": 8, "iterations": 8}}},
        ],
        "seeds": 2,
    }


def _scen(path: Path) -> list[list[str]]:
    return [ln.split("\t") for ln in path.read_text().splitlines()[1:] if ln.strip()]


def test_fleet_spec_expands_to_scen_prefixes(mapf: Path, tmp_path: Path) -> None:
    p = tmp_path / "f.yaml"
    p.write_text(yaml.safe_dump(fleet_spec(mapf)))
    exp = load_spec(p)
    assert len(exp.runs) == 2 * 2 * 2 * 2  # scens x agent counts x methods x seeds
    assert len({r.key for r in exp.runs}) == len(exp.runs)
    for r in exp.runs:
        rows = _scen(mapf / r.source)[: len(r.agents)]
        assert list(r.agents) == [((int(x[4]), int(x[5])), (int(x[6]), int(x[7]))) for x in rows]
    assert {"astar", "iaca-adpa+"} <= set(exp.algorithms)


def test_fleet_sweep_schedules_are_valid(mapf: Path, tmp_path: Path) -> None:
    p = tmp_path / "f.yaml"
    p.write_text(yaml.safe_dump(fleet_spec(mapf)))
    exp = load_spec(p)
    s = run_experiment(exp, tmp_path / "out", workers=0, progress=False)
    assert s.done == len(exp.runs) and s.errors == 0
    blocked = read_movingai(mapf / "random-32-32-10.map")
    by_key = {r.key: r for r in exp.runs}
    with Store(tmp_path / "out", create=False) as store:
        rows = store.rows()
    assert sorted(r["key"] for r in rows) == sorted(by_key)
    for row in rows:
        run = by_key[row["key"]]
        assert row["kind"] == "fleet" and row["agents"] == len(run.agents)
        lb = sum(step_distance(blocked, s, g, 4) for s, g in run.agents)
        assert row["optimal_length"] == lb  # sum of single-AGV optima
        paths = json.loads(row["path"])
        agents = [{"start": s, "goal": g, "path": [tuple(c) for c in pth]}
                  for (s, g), pth in zip(run.agents, paths, strict=True)]
        problems = validate(blocked, agents, connectivity=4)
        if row["status"] == "solved":
            assert problems == [], problems[:3]
            assert row["length"] >= lb and row["gap"] == pytest.approx(row["length"] / lb - 1)
            assert json.loads(row["metrics"])["n_solved"] == len(run.agents)
        if row["algorithm"] == "sipp":
            assert row["status"] == "solved"  # a few AGVs on a 32x32 map


@pytest.mark.parametrize(("change", "text"), [
    ({"algorithms": [{"name": "itww"}]}, "algorithms[0].name: unknown fleet method 'itww'"),
    ({"algorithms": [{"name": "itw", "params": {"margn": 1}}]},
     "algorithms[0].params: unknown option fleet.margn"),
    ({"algorithms": [{"name": "itw", "params": {"order": "random"}}]},
     "algorithms[0].params: option fleet.order: Input should be 'release'"),
    ({"algorithms": [{"name": "itw", "params": {"planner": "tacoo"}}]},
     "algorithms[0].params: unknown algorithm 'tacoo'"),
    ({"algorithms": [{"name": "itw", "params": {"planner_params": {"antz": 2}}}]},
     "algorithms[0].params: unknown parameter 'antz'"),
    ({"fleets": []}, "fleets: a fleet spec needs at least one entry"),
    ({"maps": ["builtin:classic"]}, "maps: not used by kind: fleet"),
])
def test_bad_fleet_specs(mapf: Path, tmp_path: Path, change: dict, text: str) -> None:
    p = tmp_path / "f.yaml"
    p.write_text(yaml.safe_dump({**fleet_spec(mapf), **change}))
    with pytest.raises(InputError) as exc:
        load_spec(p)
    assert str(exc.value).startswith("f.yaml: ") and text in str(exc.value), str(exc.value)


def test_too_many_agents_and_no_scen(mapf: Path, tmp_path: Path) -> None:
    spec = fleet_spec(mapf)
    spec["fleets"][0]["agents"] = [100_000]
    p = tmp_path / "f.yaml"
    p.write_text(yaml.safe_dump(spec))
    with pytest.raises(InputError, match=r"fleets\[0\]\.agents: 100000 AGVs asked"):
        load_spec(p)
    spec["fleets"][0]["scen"] = str(mapf / "nothing-*.scen")
    p.write_text(yaml.safe_dump(spec))
    with pytest.raises(InputError, match=r"fleets\[0\]\.scen: no file matches"):
        load_spec(p)
