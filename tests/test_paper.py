"""``agvplan paper`` end to end (issue 3 tests) plus the pieces it is made of.

Every check is against an independent truth written here: the map files of the shared data
folder parsed by this test, its own Dijkstra, path validator, length and turn counters, the
optima of ``grid20/README.md`` and the scen file's optimal lengths.
"""

from __future__ import annotations

import csv
import heapq
import json
import math
import os
import statistics
from pathlib import Path

import pytest

from agvplan.cli import main
from agvplan.experiments import paper as xp
from agvplan.experiments import scale as xs

SQ2 = math.sqrt(2.0)
_DEFAULT_SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
SHARED = _DEFAULT_SHARED if _DEFAULT_SHARED.is_dir() else Path(
    os.environ.get("AGVPLAN_SHARED_DATA", "/nonexistent"))
needs_shared = pytest.mark.skipif(
    not (SHARED / "grid20").is_dir(),
    reason=f"shared data folder not found ({_DEFAULT_SHARED}; set AGVPLAN_SHARED_DATA)",
)
#: grid20/README.md, paper start/goal, no corner cutting (4 decimals).
README_OPTIMA = {
    "classic": 37.0711, "lihongxin_variant": 37.0711, "winsleo_improved": 31.3137,
    "winsleo_walls": 29.7990, "haghrah_liu2017": 28.3848, "concave_trap": 31.3137,
}
START, GOAL = (0, 1), (18, 19)  # paper (1,19) and (19,1) on a 20x20 map (README formula)
FILES = ("results.csv", "summary.csv", "report.md", "convergence.png", "comparison.png",
         "paths.png", "ablation.png")


# ------------------------------------------------------------------------ independent oracles
def load01(name: str) -> list[list[bool]]:
    """blocked[y][x] from grid20/<name>_20x20.txt (line 1 = top row)."""
    lines = (SHARED / "grid20" / f"{name}_20x20.txt").read_text().split("\n")
    rows = [[tok == "1" for tok in ln.replace(",", " ").split()] for ln in lines if ln.strip()]
    assert len(rows) == 20 and all(len(r) == 20 for r in rows)
    return rows


def free(blocked: list[list[bool]], x: int, y: int) -> bool:
    return 0 <= y < len(blocked) and 0 <= x < len(blocked[0]) and not blocked[y][x]


def step_legal(blocked, a, b) -> bool:
    dx, dy = b[0] - a[0], b[1] - a[1]
    if max(abs(dx), abs(dy)) != 1 or not free(blocked, *b):
        return False
    if dx and dy:  # no corner cutting: both orthogonal neighbours free
        return free(blocked, a[0] + dx, a[1]) and free(blocked, a[0], a[1] + dy)
    return True


def dijkstra(blocked, s, g) -> float:
    dist = {s: 0.0}
    heap = [(0.0, s)]
    while heap:
        d, c = heapq.heappop(heap)
        if c == g:
            return d
        if d > dist[c]:
            continue
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                n = (c[0] + dx, c[1] + dy)
                if (dx or dy) and step_legal(blocked, c, n):
                    nd = d + (SQ2 if dx and dy else 1.0)
                    if nd < dist.get(n, math.inf) - 1e-12:
                        dist[n] = nd
                        heapq.heappush(heap, (nd, n))
    return math.inf


def pairs(seq):
    return list(zip(seq, seq[1:], strict=False))


def own_length(path) -> float:
    return sum(SQ2 if a[0] != b[0] and a[1] != b[1] else 1.0 for a, b in pairs(path))


def own_turns(path) -> int:
    d = [(b[0] - a[0], b[1] - a[1]) for a, b in pairs(path)]
    return sum(1 for u, v in pairs(d) if u != v)


def num(text: str) -> float | None:
    return None if text == "" else float(text)


def read_csv(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    with open(path, newline="") as f:
        r = csv.reader(f)
        header = next(r)
        return header, [dict(zip(header, row, strict=True)) for row in r]


def close(a: float | None, b: float | None, tol: float = 1e-9) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return abs(a - b) <= tol * max(1.0, abs(a), abs(b))


def check_run_rows(rows: list[dict[str, str]], optima: dict[str, float]) -> None:
    """Every solved row: a valid path from START to GOAL whose recomputed metrics match."""
    for row in rows:
        blocked = load01(row["map"])
        assert close(num(row["optimal_length"]), optima[row["map"]]), row["map"]
        if row["status"] != "solved":
            assert json.loads(row["path"]) == []
            continue
        path = [tuple(c) for c in json.loads(row["path"])]
        assert path[0] == START and path[-1] == GOAL
        assert all(free(blocked, *c) for c in path)
        assert all(step_legal(blocked, a, b) for a, b in pairs(path)), row
        assert close(own_length(path), num(row["length"])), row
        assert int(row["turns"]) == own_turns(path)
        assert num(row["length"]) >= optima[row["map"]] - 1e-9
        assert close(num(row["gap"]), num(row["length"]) / optima[row["map"]] - 1.0)
        assert 0.0 <= num(row["arrival_rate"]) <= 1.0
        assert 1 <= int(row["best_iteration"]) <= 150


# ------------------------------------------------------------------------ the quick run
@pytest.fixture(scope="module")
def optima() -> dict[str, float]:
    return {m: dijkstra(load01(m), START, GOAL) for m in README_OPTIMA}


@pytest.fixture(scope="module")
def quick(tmp_path_factory) -> Path:
    if not (SHARED / "grid20").is_dir():
        pytest.skip("shared data folder not found")
    out = tmp_path_factory.mktemp("paper") / "out"
    with pytest.raises(SystemExit) as exc:
        main(["paper", "--quick", "--out", str(out)])
    assert exc.value.code == 0
    return out


@needs_shared
def test_own_dijkstra_matches_readme(optima):
    for m, v in README_OPTIMA.items():
        assert round(optima[m], 4) == pytest.approx(v, abs=1e-9), m


@needs_shared
def test_quick_writes_every_file(quick):
    for name in FILES:
        p = quick / name
        assert p.is_file(), name
        if name.endswith(".png"):
            data = p.read_bytes()
            assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, name


@needs_shared
def test_results_csv_columns_rows_and_paths(quick, optima):
    header, rows = read_csv(quick / "results.csv")
    assert header == ["map", "algorithm", "seed", "status", "length", "optimal_length", "gap",
                      "turns", "turning_angle", "best_iteration", "stable_iteration",
                      "arrival_rate", "runtime_s", "path"]
    keys = sorted((r["map"], r["algorithm"], int(r["seed"])) for r in rows)
    assert keys == sorted((m, a, s) for m in ("classic", "concave_trap")
                          for a in ("taca", "taca-classic", "iaca", "iaca-adpa", "iaca-adpa+")
                          for s in range(3))
    check_run_rows(rows, optima)


@needs_shared
def test_summary_agrees_with_results(quick, optima):
    _, rows = read_csv(quick / "results.csv")
    header, summary = read_csv(quick / "summary.csv")
    assert header[:2] == ["map", "algorithm"]
    assert len(summary) == 10
    for s in summary:
        grp = [r for r in rows if r["map"] == s["map"] and r["algorithm"] == s["algorithm"]]
        solved = [r for r in grp if r["status"] == "solved"]
        lengths = [float(r["length"]) for r in solved]
        opt = optima[s["map"]]
        assert int(s["runs"]) == len(grp) == 3 and int(s["solved"]) == len(solved)
        assert close(num(s["best_length"]), min(lengths))
        assert close(num(s["mean_length"]), statistics.fmean(lengths))
        assert close(num(s["median_length"]), statistics.median(lengths))
        assert close(num(s["std_length"]), statistics.stdev(lengths), 1e-7)
        assert close(num(s["optimal_length"]), opt)
        hits = sum(1 for v in lengths if abs(v - opt) <= 1e-9) / len(grp)
        assert close(num(s["optimal_hit_rate"]), hits)
        assert close(num(s["mean_gap"]), statistics.fmean(v / opt - 1 for v in lengths))
        assert close(num(s["mean_turns"]), statistics.fmean(int(r["turns"]) for r in solved))
        assert close(num(s["mean_convergence_iteration"]),
                     statistics.fmean(int(r["best_iteration"]) for r in solved))
        assert close(num(s["mean_arrival_rate"]),
                     statistics.fmean(float(r["arrival_rate"]) for r in grp))
        assert close(num(s["mean_runtime_s"]), statistics.fmean(float(r["runtime_s"]) for r in grp))


@needs_shared
def test_hit_rate_is_against_the_optimum_not_the_best_found(quick, optima):
    _, summary = read_csv(quick / "summary.csv")
    suboptimal = [s for s in summary if float(s["best_length"]) > optima[s["map"]] + 1e-9]
    # the literal paper preset converges early to longer paths (SPEC 11), so such groups exist;
    # measured against the best found they would score 100 %, against the optimum 0 %.
    assert suboptimal, "expected at least one algorithm that never reached the optimum"
    for s in suboptimal:
        assert float(s["optimal_hit_rate"]) == 0.0, s


@needs_shared
def test_ablation_outputs(quick, optima):
    header, rows = read_csv(quick / "ablation.csv")
    assert header[0] == "variant" and header[1:] == list(xp.RESULT_COLUMNS)
    labels = {v.label for v in xp.ablation_variants()}
    assert {r["variant"] for r in rows} == labels
    assert all(r["map"] == "classic" for r in rows)
    assert all(sum(r["variant"] == v for r in rows) == 3 for v in labels)
    check_run_rows(rows, optima)
    _, summ = read_csv(quick / "ablation_summary.csv")
    for s in summ:
        grp = [r for r in rows if r["variant"] == s["variant"]]
        hits = sum(1 for r in grp if r["status"] == "solved"
                   and abs(float(r["length"]) - optima["classic"]) <= 1e-9) / len(grp)
        assert close(num(s["optimal_hit_rate"]), hits)
    report = (quick / "report.md").read_text()
    for v in labels:
        assert f"`{v}`" in report


@needs_shared
def test_report_states_each_claim_and_each_map(quick):
    report = (quick / "report.md").read_text()
    for title in ("Convergence within 20-40 generations", "Fewer inflection points",
                  "Higher success rate", "Stability"):
        assert f"### {title}" in report
    assert report.count("Verdict") == 4
    for m in ("classic", "concave_trap"):
        assert f"### {m}" in report
    assert "dynamic.png" in report


def _fake(m: str, a: str, **kw) -> dict:
    base = {"map": m, "algorithm": a, "mean_convergence_iteration": 30.0,
            "optimal_hit_rate": 0.5, "mean_gap": 0.01, "mean_turns": 10.0, "std_length": 1.0}
    return {**base, **kw}


def test_claim_verdicts_follow_the_numbers():
    good = [_fake("m", "iaca-adpa", mean_turns=5.0, optimal_hit_rate=0.9, std_length=0.1),
            _fake("m", "taca"), _fake("m", "iaca")]
    bad = [_fake("m", "iaca-adpa", mean_convergence_iteration=80.0, mean_turns=15.0,
                 optimal_hit_rate=0.1, std_length=3.0), _fake("m", "taca"), _fake("m", "iaca")]
    for summary, word in ((good, "holds on the one map run"), (bad, "does not hold")):
        cl = xp.claims(summary, ["m"])
        assert len(cl) == 4
        for lines in cl.values():
            assert word in lines[-1], lines
    cl = xp.claims(bad, ["m"])
    assert "later than" in cl["Convergence within 20-40 generations"][1]
    assert "more than TACA" in cl["Fewer inflection points"][1]


# ------------------------------------------------------------------------ pieces
@needs_shared
def test_results_do_not_depend_on_worker_count():
    jobs = [xp.Job("classic", a, s, (("ants", 20), ("iterations", 15)))
            for a in ("taca", "iaca-adpa+") for s in range(2)]
    one = [r.row for r in xp.execute(xp.run_job, jobs, 1)]
    two = [r.row for r in xp.execute(xp.run_job, jobs, 2)]
    strip = [{k: v for k, v in r.items() if k != "runtime_s"} for r in one]
    assert strip == [{k: v for k, v in r.items() if k != "runtime_s"} for r in two]
    assert [r["seed"] for r in one] == [0, 1, 0, 1]


@needs_shared
def test_interrupted_run_keeps_finished_rows(tmp_path, optima):
    cfg = xp.PaperConfig.make(out=tmp_path, runs=5, maps="classic", algorithms=("iaca-adpa+",),
                              ablation=False)

    class Stop:
        def task(self, label, total):
            count = [0]

            def advance():
                count[0] += 1
                if count[0] == 4:
                    raise KeyboardInterrupt

            return advance

    with pytest.raises(KeyboardInterrupt):
        xp.run_paper(cfg, Stop())
    # every run finished before the interruption is kept (the 4th was stored when it came)
    _, rows = read_csv(tmp_path / "results.csv")
    assert [int(r["seed"]) for r in rows] == [0, 1, 2, 3]
    check_run_rows(rows, optima)
    # and a rerun reuses them: only the fifth run is left
    ran = []
    res = xp.run_paper(cfg, type("P", (), {"task": lambda self, label, total: (
        lambda: ran.append(label))})())
    assert ran.count("paper protocol") == 1 and [r["seed"] for r in res.rows] == [0, 1, 2, 3, 4]
    _, again = read_csv(tmp_path / "results.csv")
    assert again[:4] == rows


@needs_shared
def test_regression_improved_colony_finds_classic_optimum(optima):
    grid, start, goal = xp.paper_problem("classic")
    assert (start, goal) == (START, GOAL)
    from agvplan import plan

    r = plan(grid, start, goal, "iaca-adpa+", seed=0, **xp.protocol_params("iaca-adpa+"))
    assert r.length == pytest.approx(37.0711, abs=1e-4)
    assert r.length == pytest.approx(optima["classic"], abs=1e-9)
    assert own_length(r.path) == pytest.approx(r.length, abs=1e-9)


def test_protocol_params():
    assert xp.protocol_params("iaca-adpa") == {"ants": 100, "iterations": 150, "Q": 1.0,
                                              "theta": 10}
    assert xp.protocol_params("taca") == {"ants": 100, "iterations": 150, "Q": 1.0}


def test_ablation_switches_each_component():
    keys = {v.label.split(": ")[-1].split("=")[0] for v in xp.ablation_variants()
            if v.algorithm == "iaca-adpa" and v.params}
    assert {"adaptive_alpha", "adaptive_beta", "zeta_schedule", "rollback", "deadlock_scope",
            "psi"} <= keys
    labels = [v.label for v in xp.ablation_variants()]
    assert "iaca-adpa" in labels and "iaca-adpa+" in labels
    assert len(labels) == len(set(labels))


@pytest.mark.parametrize("args, words", [
    (["--maps", "nosuch"], "unknown map 'nosuch'"),
    (["--runs", "0"], "--runs must be a positive integer"),
    (["--workers", "0"], "--workers must be a positive integer"),
])
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, args, words):
    with pytest.raises(SystemExit) as exc:
        main(["paper", "--out", str(tmp_path / "o"), *args])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("agvplan: error:") and words in err[0]


# ------------------------------------------------------------------------ --scale pieces
def test_select_rows_spans_the_buckets():
    class Row:
        def __init__(self, i):
            self.row, self.bucket = i, i // 10

    rows = [Row(i) for i in range(100)]
    picked = xs.select_rows(rows, 20)
    assert len(picked) == 20
    buckets = [r.bucket for r in picked]
    assert buckets[0] == 0 and buckets[-1] == 9 and set(buckets) == set(range(10))
    assert len(xs.select_rows(rows[:5], 20)) == 5


@pytest.mark.skipif(not (SHARED / "movingai" / "grid" / "dao" / "arena.map").is_file(),
                    reason="shared MovingAI arena map not found")
def test_scale_on_two_arena_rows(tmp_path):
    grid_dir = SHARED / "movingai" / "grid"
    res = xs.run_scale(tmp_path, grid_dir, maps=(("dao", "arena.map"),), rows_per_map=2,
                       time_limit=2.0, algorithms=("iaca-adpa+",))
    # own reading of the scen: rows sorted by bucket, so the first and the last line
    lines = (grid_dir / "dao" / "arena.map.scen").read_text().splitlines()[1:]
    fields = [ln.split("\t") for ln in lines if ln.strip()]
    want = {(int(f[4]), int(f[5]), int(f[6]), int(f[7])): float(f[8])
            for f in (fields[0], fields[-1])}
    _, rows = read_csv(tmp_path / "scale.csv")
    assert len(rows) == 2 and len(res.rows) == 2
    for row, mem in zip(rows, res.rows, strict=True):
        assert close(float(row["optimal_length"]), mem["optimal_length"])
        assert row["status"] == "solved"
        gap = float(row["length"]) / float(row["optimal_length"]) - 1
        assert close(float(row["gap"]), gap) and gap >= -1e-7
    assert sorted(want.values()) == sorted(float(r["optimal_length"]) for r in rows)
    assert (tmp_path / "scale_summary.csv").is_file()
    lines = xs.scale_report_lines(res)
    assert any("arena" in ln for ln in lines)


@needs_shared
def test_scale_without_shared_data_is_skipped_with_a_message(tmp_path, monkeypatch):
    monkeypatch.setattr(xs, "shared_grid_dir", lambda: None)
    cfg = xp.PaperConfig.make(out=tmp_path, runs=1, maps="classic", algorithms=("iaca-adpa+",),
                              ablation=False, scale=True)
    res = xp.run_paper(cfg)
    assert res.scale is None and "AGVPLAN_SHARED_DATA" in res.scale_note
    report = xp.write_report(res).read_text()
    assert "scale study skipped" in report
    assert not (tmp_path / "scale.csv").exists()


def test_out_that_is_a_file_is_exit_2(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(SystemExit) as exc:
        main(["paper", "--quick", "--out", str(f)])
    assert exc.value.code == 2
    assert "is not a folder" in capsys.readouterr().err
