"""Honest resume (issue 10 point 4): run keys over the resolved parameters and a code version.

Truths: the planner's own defaults (a parameter given at its default value is the same run), a
planner version bumped by hand (the same spec is then a different run), and row counts read
back from SQLite itself.
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest

import agvplan
from agvplan.bench.runner import run_experiment
from agvplan.bench.spec import code_version, expand_spec
from agvplan.bench.store import MixedVersionsError, export_results
from agvplan.planners.base import get_planner
from cli_run import run_cli


def spec(params: dict) -> dict:
    return {"name": "resume", "maps": ["builtin:classic"], "pairs": [{"paper": True}],
            "algorithms": [{"name": "astar"}, {"name": "taca", "params": params}], "seeds": 2}


def keys(params: dict) -> set[str]:
    return {r.key for r in expand_spec(spec(params), Path.cwd()).runs}


def test_defaults_are_part_of_the_key():
    small = {"ants": 6, "iterations": 4}
    default_q = get_planner("taca").Params.model_fields["Q"].default
    assert keys(small) == keys({**small, "Q": default_q})  # the same resolved run
    assert keys(small) != keys({**small, "Q": default_q * 2})


def test_version_bump_invalidates_stored_rows(tmp_path, monkeypatch, capsys):
    small = {"ants": 6, "iterations": 4}
    exp = expand_spec(spec(small), tmp_path)
    assert {r.code_version for r in exp.runs} == {code_version("astar"), code_version("taca")}
    assert code_version("taca") == f"agvplan {agvplan.__version__}; taca v1"
    first = run_experiment(exp, tmp_path / "out", workers=0, progress=False)
    assert first.done == 3 and first.skipped == 0  # astar once (deterministic), taca x 2 seeds
    again = run_experiment(expand_spec(spec(small), tmp_path), tmp_path / "out", workers=0,
                           progress=False)
    assert again.done == 0 and again.skipped == 3

    monkeypatch.setattr(get_planner("taca"), "version", 2)
    bumped = expand_spec(spec(small), tmp_path)
    res = run_experiment(bumped, tmp_path / "out", workers=0, progress=False)
    assert res.skipped == 1 and res.done == 2  # only the A* row still answers
    with sqlite3.connect(tmp_path / "out" / "results.sqlite") as db:
        got = sorted(db.execute("select algorithm, code_version from runs"))
    assert got == sorted([("astar", code_version("astar"))]
                         + [("taca", f"agvplan {agvplan.__version__}; taca v1")] * 2
                         + [("taca", f"agvplan {agvplan.__version__}; taca v2")] * 2)

    with pytest.raises(MixedVersionsError, match="plan/taca"):
        export_results(tmp_path / "out")
    assert not (tmp_path / "out" / "results.csv").exists()
    code, _, err = run_cli(["bench", "export", str(tmp_path / "out"), "--csv"], capsys)
    assert code == 2 and "--mix-versions" in err and err.count("\n") == 1
    out = export_results(tmp_path / "out", mix_versions=True)
    assert len(out.read_text().splitlines()) == 1 + 5


def test_protocol_entry_is_the_protocol():
    from agvplan.protocol import PROTOCOL

    explicit = {"name": "iaca-adpa", "params": {k: PROTOCOL[k] for k in
                                                ("ants", "iterations", "Q", "theta")}}
    by_name = {"name": "iaca-adpa", "protocol": True}
    base = {"name": "p", "maps": ["builtin:classic"], "pairs": [{"paper": True}], "seeds": 1}
    a = expand_spec({**base, "algorithms": [explicit]}, Path.cwd()).runs
    b = expand_spec({**base, "algorithms": [by_name]}, Path.cwd()).runs
    assert [r.key for r in a] == [r.key for r in b]
    assert b[0].params["ants"] == 100 and b[0].params["iterations"] == 150  # SPEC 3
