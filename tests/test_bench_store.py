"""Results store, sequential sweeps, export and report (issue 6).

Truths used: the .scen optimal lengths, the oracle path validator/length of tests/oracles.py,
SQLite itself (row counts, integrity check), csv/pyarrow readers, and synthetic data with a known
log-log slope.
"""

from __future__ import annotations

import csv
import json
import math
import sqlite3
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from agvplan.bench.report import fit_loglog, summarize
from agvplan.bench.runner import run_experiment
from agvplan.bench.spec import load_spec
from agvplan.bench.store import EXPORT_COLUMNS, Store, export_results
from agvplan.cli import main
from agvplan.errors import InputError
from oracles import assert_valid_path, length, read_01_matrix, read_movingai, shared_data_dir

BUILTIN = Path(__file__).resolve().parents[1] / "src" / "agvplan" / "data" / "maps"
IGNORE = {"runtime_s", "wall_s", "worker", "finished_at"}  # timing and placement only


@pytest.fixture(scope="module")
def shared() -> Path:
    root = shared_data_dir()
    if root is None:
        pytest.skip("shared data folder not found (../shared/data or $AGVPLAN_SHARED_DATA)")
    return root


def small_spec(shared: Path) -> dict:
    return {
        "name": "small",
        "maps": [
            "builtin:classic",
            {"path": str(shared / "movingai" / "grid" / "dao" / "arena.map"),
             "pairs": [{"scen": "auto", "buckets": "1:12:5", "per_bucket": 1}]},
        ],
        "pairs": [{"paper": True}, {"random": 1, "seed": 5}],
        "algorithms": [
            {"name": "astar"},
            {"name": "taca", "params": {"ants": 8, "iterations": 6}},
            {"name": "iaca-adpa+", "params": {"ants": 8, "iterations": 6}},
        ],
        "seeds": 2,
    }


@pytest.fixture(scope="module")
def sequential(shared: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    d = tmp_path_factory.mktemp("seq")
    spec = d / "small.yaml"
    spec.write_text(yaml.safe_dump(small_spec(shared)))
    exp = load_spec(spec)
    summary = run_experiment(exp, d / "out", workers=0, progress=False)
    assert summary.done == len(exp.runs) and summary.errors == 0
    return d / "out", exp


def _rows(path: Path) -> list[dict]:
    with Store(path, create=False) as s:
        return s.rows()


def test_every_run_stored_once_with_correct_metrics(sequential, shared: Path) -> None:
    out, exp = sequential
    con = sqlite3.connect(out / "results.sqlite")
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    keys = [k for (k,) in con.execute("SELECT key FROM runs")]
    assert sorted(keys) == sorted(r.key for r in exp.runs)
    blocked = {
        "classic_20x20": read_01_matrix(BUILTIN / "classic_20x20.txt"),
        "arena": read_movingai(shared / "movingai" / "grid" / "dao" / "arena.map"),
    }
    for r in _rows(out):
        if r["status"] != "solved":  # a tiny colony may find nothing in 6 iterations
            assert r["algorithm"] != "astar" and r["status"] == "timeout", r
            assert json.loads(r["path"]) == [] and r["length"] is None
            continue
        path = [tuple(c) for c in json.loads(r["path"])]
        start, goal = tuple(json.loads(r["start"])), tuple(json.loads(r["goal"]))
        assert_valid_path(blocked[r["map"]], path, start, goal, simple=False)
        assert r["length"] == pytest.approx(length(path), abs=1e-9)
        if r["scen_optimal"] is not None:  # the .scen file's optimum is the truth
            assert r["optimal_length"] == pytest.approx(r["scen_optimal"], abs=1e-6)
            assert r["length"] >= r["scen_optimal"] - 1e-6
            assert r["gap"] == pytest.approx(r["length"] / r["scen_optimal"] - 1, abs=1e-6)
        if r["algorithm"] == "astar":
            assert r["gap"] == pytest.approx(0, abs=1e-9)
        else:
            h = json.loads(r["history"])
            assert len(h["best_so_far"]) == r["iterations"] == 6
            assert min(v for v in h["best_so_far"] if v is not None) == pytest.approx(r["length"])
    paper = [r for r in _rows(out) if r["map"] == "classic_20x20" and r["start"] == "[0,1]"]
    assert paper and all(r["optimal_length"] == pytest.approx(37.0711, abs=1e-4) for r in paper)


def test_rerun_skips_everything_and_is_deterministic(sequential, tmp_path: Path) -> None:
    out, exp = sequential
    before = _rows(out)
    again = run_experiment(exp, out, workers=0, progress=False)
    assert again.done == 0 and again.skipped == len(exp.runs)
    assert _rows(out) == before
    fresh = run_experiment(exp, tmp_path / "fresh", workers=0, progress=False)
    assert fresh.done == len(exp.runs)
    strip = [{k: v for k, v in r.items() if k not in IGNORE} for r in before]
    assert [{k: v for k, v in r.items() if k not in IGNORE} for r in _rows(tmp_path / "fresh")] \
        == strip
    con = sqlite3.connect(out / "results.sqlite")
    assert con.execute("SELECT COUNT(*) FROM manifest").fetchone()[0] == 2  # one per invocation


def test_manifest_records_versions_host_and_spec(sequential) -> None:
    out, exp = sequential
    m = json.loads((out / "manifest.json").read_text())
    assert m["spec_hash"] == exp.spec_hash and m["spec"]["name"] == "small"
    assert m["versions"]["numpy"] == np.__version__
    assert m["host"] and m["cpu_count"] >= 1 and m["python"] == sys.version.split()[0]
    assert "git_commit" in m


def test_insert_or_ignore_never_duplicates_or_overwrites(tmp_path: Path) -> None:
    with Store(tmp_path) as s:
        assert s.insert([{"key": "a", "status": "solved", "length": 1.0},
                         {"key": "b", "status": "solved", "length": 2.0}]) == 2
        assert s.insert([{"key": "a", "status": "timeout", "length": 9.0},
                         {"key": "c", "status": "no_path"}]) == 1
        rows = {r["key"]: r for r in s.rows()}
    assert sorted(rows) == ["a", "b", "c"]
    assert rows["a"]["status"] == "solved" and rows["a"]["length"] == 1.0


def test_export_csv_one_row_per_run(sequential) -> None:
    out, exp = sequential
    path = export_results(out, "csv")
    with path.open(newline="") as fh:
        table = list(csv.DictReader(fh))
    assert list(table[0]) == list(EXPORT_COLUMNS)
    assert sorted(t["key"] for t in table) == sorted(r.key for r in exp.runs)
    db = {r["key"]: r for r in _rows(out)}
    for t in table:
        r = db[t["key"]]
        assert t["status"] == r["status"] and t["algorithm"] == r["algorithm"]
        if r["length"] is None:
            assert t["length"] == ""  # NULL -> empty field
        else:
            assert float(t["length"]) == pytest.approx(r["length"])
        assert t["start"] == r["start"] and int(t["seed"]) == r["seed"]


def test_export_parquet_and_cli_forms(sequential, capsys) -> None:
    pq = pytest.importorskip("pyarrow.parquet")
    out, exp = sequential
    with pytest.raises(SystemExit) as exc:
        main(["bench", "export", str(out), "--parquet"])
    assert exc.value.code == 0
    table = pq.read_table(out / "results.parquet").to_pydict()
    assert list(table) == list(EXPORT_COLUMNS)
    assert sorted(table["key"]) == sorted(r.key for r in exp.runs)
    for flags in ([], ["--csv", "--parquet"]):
        with pytest.raises(SystemExit) as exc:
            main(["bench", "export", str(out), *flags])
        assert exc.value.code == 2
    assert "exactly one of --csv or --parquet" in capsys.readouterr().err


def test_parquet_without_pyarrow_names_the_extra(sequential, monkeypatch) -> None:
    out, _ = sequential
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    with pytest.raises(InputError, match=r"pip install agvplan\[parquet\]"):
        export_results(out, "parquet")


def test_export_of_missing_store_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no results database"):
        export_results(tmp_path, "csv")
    assert not (tmp_path / "results.sqlite").exists()


def test_fit_loglog_recovers_a_known_slope() -> None:
    x = np.array([100, 400, 1600, 6400, 25600], dtype=float)
    slope, icpt = fit_loglog(x, 3e-6 * x**1.5)
    assert slope == pytest.approx(1.5) and 10**icpt == pytest.approx(3e-6)
    assert fit_loglog(np.array([5.0, 5.0]), np.array([1.0, 2.0])) is None


def test_report_numbers_and_files(sequential, capsys) -> None:
    out, exp = sequential
    with pytest.raises(SystemExit) as exc:
        main(["report", str(out)])
    assert exc.value.code == 0
    md = (out / "report.md").read_text()
    for png in ("report_gap.png", "report_success.png", "report_runtime.png",
                "report_convergence.png"):
        assert (out / png).stat().st_size > 1000 and f"({png})" in md
    assert 'pd.read_sql("select * from runs"' in md
    # optimal-hit rate per (algorithm, map), recomputed from the rows and the oracle optima
    rows = _rows(out)
    s = summarize(out)
    for (label, m), g in s.groups.items():
        mine = [r for r in rows if r["label"] == label and r["map"] == m]
        solved = sum(r["status"] == "solved" for r in mine)
        hits = sum(r["status"] == "solved" and r["length"] <= r["optimal_length"] + 1e-9
                   for r in mine)
        assert (g.n, g.solved, g.optimal_hits) == (len(mine), solved, hits)
        n = len(mine)
        assert f"| {label} | {m} | {n} | {solved / n:.0%} | {hits / n:.0%} |" in md
    # slope of the run time fit, recomputed with numpy from the stored runs
    x = np.array([r["map_width"] * r["map_height"] for r in rows if r["label"] == "taca"])
    y = np.array([r["runtime_s"] for r in rows if r["label"] == "taca"])
    want = np.polyfit(np.log10(x), np.log10(y), 1)[0]
    assert s.fits["taca"][0] == pytest.approx(want)
    assert f"| taca | {want:.3f} |" in md
    assert math.isfinite(s.curves[("iaca-adpa+", "arena")]["best_so_far"][-1])


def test_report_of_missing_dir_is_one_line_error(tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["report", str(tmp_path / "none")])
    assert exc.value.code == 2
    assert capsys.readouterr().err.startswith("agvplan: error: no results database")
