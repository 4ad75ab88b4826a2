"""The command line (issue 2, points 6-8): bad input, plan JSON, scen runs, algos, demo, help.

Paths in the CLI's output are checked against the test's own move rules, Dijkstra and readers
(not against agvplan's), and scen lengths against the ``.scen`` files' optimal lengths.
"""

from __future__ import annotations

import heapq
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import agvplan
from cli_run import command_tree
from cli_run import run_cli as run

SQRT2 = math.sqrt(2.0)

#: Issue 2, point 7, written out here (not imported) so a renamed key fails the test.
PLAN_KEYS = [
    "status", "algorithm", "params", "seed", "map", "connectivity", "corner_cutting", "start",
    "goal", "path", "length", "optimal_length", "gap", "turns", "turning_angle", "iterations",
    "best_iteration", "stable_iteration", "runtime_s", "ant_steps", "history",
]
HISTORY_KEYS = {"iteration_best", "best_so_far", "mean", "arrival_rate"}
FAST = ["--ants", "10", "--iterations", "10"]


# ----------------------------------------------------------------------------- helpers
def run_sub(argv: list[str], **kw) -> subprocess.CompletedProcess:
    """Run the CLI as a separate process (the real 'no traceback' check)."""
    cmd = [sys.executable, "-c", "from agvplan.cli import main; main()", *map(str, argv)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, **kw)


def assert_one_line_error(code: int, err: str, *words: str) -> None:
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("agvplan: error:"), err
    assert "Traceback" not in err
    for w in words:
        assert w.lower() in lines[0].lower(), (w, lines[0])


def read01(path: Path) -> np.ndarray:
    """A 0/1 text matrix (line 1 = top row) as blocked[y, x]."""
    rows = [[int(t) for t in line.split()] for line in path.read_text().splitlines() if line.strip()]
    return np.array(rows, dtype=bool)


def read_movingai(path: Path) -> np.ndarray:
    """A MovingAI .map as blocked[y, x] ('.', 'G', 'S' free)."""
    lines = path.read_text().splitlines()
    h = int(lines[1].split()[1])
    body = lines[4 : 4 + h]
    return np.array([[ch not in ".GS" for ch in row] for row in body], dtype=bool)


def legal(blocked: np.ndarray, a, b, conn: int = 8) -> bool:
    """One step a -> b: a king move (orthogonal if conn=4) between free cells, no corner cut."""
    h, w = blocked.shape

    def free(x, y):
        return 0 <= x < w and 0 <= y < h and not blocked[y, x]

    dx, dy = b[0] - a[0], b[1] - a[1]
    if (dx, dy) == (0, 0) or abs(dx) > 1 or abs(dy) > 1:
        return False
    if conn == 4 and dx != 0 and dy != 0:
        return False
    if not (free(*a) and free(*b)):
        return False
    if dx != 0 and dy != 0:
        return free(a[0] + dx, a[1]) and free(a[0], a[1] + dy)
    return True


def check_path(blocked, path, start, goal, conn: int = 8) -> float:
    """Assert ``path`` is a legal start->goal path; return its length recomputed here."""
    assert path, "empty path"
    assert tuple(path[0]) == tuple(start) and tuple(path[-1]) == tuple(goal)
    total = 0.0
    for a, b in zip(path, path[1:], strict=False):
        assert legal(blocked, a, b, conn), (a, b)
        total += SQRT2 if a[0] != b[0] and a[1] != b[1] else 1.0
    return total


def count_turns(path) -> int:
    moves = [(b[0] - a[0], b[1] - a[1]) for a, b in zip(path, path[1:], strict=False)]
    return sum(1 for m0, m1 in zip(moves, moves[1:], strict=False) if m0 != m1)


def dijkstra(blocked: np.ndarray, start, goal, conn: int = 8) -> float:
    """Shortest length under the move rules of :func:`legal` (math.inf if unreachable)."""
    dist = {tuple(start): 0.0}
    heap = [(0.0, tuple(start))]
    steps = [(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if (dx, dy) != (0, 0)]
    while heap:
        d, c = heapq.heappop(heap)
        if c == tuple(goal):
            return d
        if d > dist[c]:
            continue
        for dx, dy in steps:
            n = (c[0] + dx, c[1] + dy)
            if legal(blocked, c, n, conn):
                nd = d + (SQRT2 if dx and dy else 1.0)
                if nd < dist.get(n, math.inf) - 1e-12:
                    dist[n] = nd
                    heapq.heappush(heap, (nd, n))
    return math.inf


def classic_blocked() -> np.ndarray:
    return read01(agvplan.builtin_maps()["classic"])


def write_map(path: Path, rows: list[str]) -> Path:
    path.write_text(
        f"type octile\nheight {len(rows)}\nwidth {len(rows[0])}\nmap\n" + "\n".join(rows) + "\n"
    )
    return path


SMALL = [  # 6 wide, 4 high; obstacle at (2, 0), (2, 1), (2, 2)
    "..@...",
    "..@...",
    "..@...",
    "......",
]


# ----------------------------------------------------------------------------- bad input
@pytest.fixture()
def bad_maps(tmp_path) -> dict[str, Path]:
    maps = {
        "bad_header": "type octile\nheight four\nwidth 3\nmap\n...\n...\n",
        "ragged": "type octile\nheight 3\nwidth 4\nmap\n....\n...\n....\n",
        "unknown_char": "type octile\nheight 2\nwidth 3\nmap\n...\n.x.\n",
        "empty": "",
        "ragged_01": "0 0 0\n0 0\n0 0 0\n",
    }
    out = {}
    for name, text in maps.items():
        p = tmp_path / (name + (".txt" if name.endswith("01") else ".map"))
        p.write_text(text)
        out[name] = p
    return out


@pytest.mark.parametrize(
    "name, words",
    [
        ("bad_header", ["bad_header.map"]),
        ("ragged", ["ragged.map", "row"]),
        ("unknown_char", ["unknown_char.map", "character"]),
        ("empty", ["empty"]),
        ("ragged_01", ["ragged_01.txt"]),
    ],
)
def test_malformed_map_files(bad_maps, capsys, name, words):
    code, out, err = run(["plan", bad_maps[name], "--start", "0,0", "--goal", "1,1"], capsys)
    assert_one_line_error(code, err, *words)
    assert out == ""


def test_missing_map_file(tmp_path, capsys):
    code, _, err = run(["plan", tmp_path / "nope.map", "--start", "0,0", "--goal", "1,1"], capsys)
    assert_one_line_error(code, err, "not found", "nope.map")


@pytest.fixture()
def small_map(tmp_path) -> Path:
    return write_map(tmp_path / "small.map", SMALL)


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--start", "6,0", "--goal", "5,3"], ["start", "outside"]),
        (["--start", "0,0", "--goal", "0,4"], ["goal", "outside"]),
        (["--start", "-1,0", "--goal", "5,3"], ["start", "outside"]),
        (["--start", "2,1", "--goal", "5,3"], ["start", "obstacle"]),
        (["--start", "0,0", "--goal", "2,0"], ["goal", "obstacle"]),
        (["--start", "0,0", "--goal", "5,3", "--algo", "nope"], ["unknown algorithm", "nope"]),
        (["--start", "0,0", "--goal", "5,3", "--set", "foo=1"], ["unknown parameter", "foo"]),
        (["--start", "0,0", "--goal", "5,3", "--ants", "-5"], ["ants"]),
        (["--start", "0,0", "--goal", "5,3", "--iterations", "0"], ["iterations"]),
        (["--start", "0,0", "--goal", "5,3", "--algo", "taca", "--set", "alpha=-1"], ["alpha"]),
        (["--start", "0,0", "--goal", "5,3", "--set", "zeta0=1.5"], ["zeta0"]),
        (["--start", "0,0", "--goal", "5,3", "--set", "zeta0=-0.1"], ["zeta0"]),
        (["--start", "0,0", "--goal", "5,3", "--set", "foo"], ["--set", "NAME=VALUE"]),
        (["--start", "0,0", "--goal", "5,3", "--set", "ants=many"], ["ants"]),
        (["--start", "0,0", "--goal", "5,3", "--algo", "astar", "--ants", "5"], ["ants"]),
        (["--start", "1;2", "--goal", "5,3"], ["--start", "X,Y"]),
        (["--start", "a,b", "--goal", "5,3"], ["--start"]),
        (["--start", "1,2,3", "--goal", "5,3"], ["--start"]),
        (["--start", "0,0", "--goal", ""], ["--goal"]),
        (["--start", "0,0", "--goal", "5,3", "--paper-coords"], ["start", "paper"]),
        (["--start", "0,0", "--goal", "5,3", "--connectivity", "6"], ["connectivity"]),
        (["--start", "0,0", "--goal", "5,3", "--seed", "-1"], ["seed"]),
        (["--start", "0,0", "--goal", "5,3", "--bogus"], ["--bogus"]),
        (["--start", "0,0"], ["--goal"]),
    ],
)
def test_plan_bad_input(small_map, capsys, extra, words):
    code, out, err = run(["plan", small_map, *extra], capsys)
    assert_one_line_error(code, err, *words)
    assert out == ""


def test_plan_bad_output_paths(small_map, tmp_path, capsys):
    base = ["plan", small_map, "--start", "0,0", "--goal", "5,3", "--algo", "astar"]
    code, _, err = run([*base, "--json", tmp_path / "no" / "such" / "x.json"], capsys)
    assert_one_line_error(code, err, "--json", "does not exist")
    code, _, err = run([*base, "--plot", tmp_path / "x.notanimage"], capsys)
    assert_one_line_error(code, err, "format")
    assert not list(tmp_path.glob("x.*"))


def test_bad_input_no_traceback_subprocess(small_map, tmp_path):
    """The real thing: separate processes, exit 2, one stderr line, nothing on stdout."""
    cases = [
        ["plan", tmp_path / "missing.map", "--start", "0,0", "--goal", "1,1"],
        ["plan", small_map, "--start", "0,0", "--goal", "5,3", "--set", "zeta0=1.5"],
        ["plan", small_map, "--start", "2,2", "--goal", "5,3"],
        ["scen", tmp_path / "missing.scen", "--out", tmp_path / "o.jsonl"],
    ]
    for argv in cases:
        proc = run_sub(argv)
        assert proc.returncode == 2, (argv, proc.stderr)
        assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
        assert "Traceback" not in proc.stderr
        assert proc.stdout == ""


# ----------------------------------------------------------------------------- plan output
def test_plan_json_stdout_keys_and_path(capsys):
    argv = ["plan", "classic", "--start", "0,1", "--goal", "18,19", *FAST, "--json", "-"]
    code, out, err = run(argv, capsys)
    assert code == 0, err
    data = json.loads(out)  # the whole stdout is one JSON document
    assert list(data) == PLAN_KEYS == list(agvplan.result.JSON_KEYS)
    assert set(data["history"]) == HISTORY_KEYS
    assert data["status"] == "solved" and data["algorithm"] == "iaca-adpa+"
    assert data["params"]["ants"] == 10 and data["iterations"] == 10
    assert all(len(v) == 10 for v in data["history"].values())
    blocked = classic_blocked()
    length = check_path(blocked, data["path"], (0, 1), (18, 19))
    assert data["length"] == pytest.approx(length, abs=1e-9)
    assert data["turns"] == count_turns(data["path"])
    opt = dijkstra(blocked, (0, 1), (18, 19))
    assert data["optimal_length"] == pytest.approx(opt, abs=1e-9)
    assert data["gap"] == pytest.approx(length / opt - 1, abs=1e-9)
    assert data["map"] and data["connectivity"] == 8 and data["corner_cutting"] is False


def test_plan_paper_coords_and_summary(capsys):
    argv = ["plan", "classic", "--start", "1,19", "--goal", "19,1", "--paper-coords",
            "--algo", "astar"]
    code, out, err = run(argv, capsys)
    assert code == 0, err
    opt = dijkstra(classic_blocked(), (0, 1), (18, 19))
    for word in ("solved", "length", "optimum", "gap", "turns", "I_conv", "time", f"{opt:.4f}"):
        assert word in out, (word, out)
    assert "(0, 1)" in out and "(18, 19)" in out  # paper (1,19), (19,1) -> cells (0,1), (18,19)
    code, out, _ = run([*argv, "--json", "-"], capsys)
    data = json.loads(out)
    assert data["start"] == [0, 1] and data["goal"] == [18, 19]
    assert data["length"] == pytest.approx(opt, abs=1e-9)


def test_plan_json_file_plot_and_set(tmp_path, capsys):
    jpath, ppath = tmp_path / "r.json", tmp_path / "r.png"
    argv = ["plan", "classic", "--start", "0,1", "--goal", "18,19", "--algo", "taca", *FAST,
            "--set", "beta=2.5", "--set", "zeta=0.5", "--set", "time_limit=none", "--seed", "7",
            "--json", jpath, "--plot", ppath]
    code, out, err = run(argv, capsys)
    assert code == 0, err
    data = json.loads(jpath.read_text())
    assert list(data) == PLAN_KEYS
    assert data["params"]["beta"] == 2.5 and data["params"]["zeta"] == 0.5
    assert data["params"]["time_limit"] is None and data["seed"] == 7
    check_path(classic_blocked(), data["path"], (0, 1), (18, 19))
    assert ppath.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from PIL import Image

    with Image.open(ppath) as im:
        assert im.size[0] > 300 and im.size[1] > 300
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json", "r.png"]  # no temp files
    # same seed -> same path
    code, out, _ = run([*argv[:-4], "--json", "-"], capsys)
    assert json.loads(out)["path"] == data["path"]


def test_plan_four_connected(capsys):
    argv = ["plan", "classic", "--start", "0,1", "--goal", "18,19", "--algo", "astar",
            "--connectivity", "4", "--json", "-"]
    code, out, _ = run(argv, capsys)
    data = json.loads(out)
    assert code == 0 and data["connectivity"] == 4
    length = check_path(classic_blocked(), data["path"], (0, 1), (18, 19), conn=4)
    assert length == pytest.approx(dijkstra(classic_blocked(), (0, 1), (18, 19), conn=4))


def test_set_value_parsing():
    from agvplan.cli.core import parse_rows, parse_set

    got = parse_set(["a=3", "b=1.5", "c=true", "d=False", "e=null", "f=None", "g=paper", "h=-2"])
    assert got == {"a": 3, "b": 1.5, "c": True, "d": False, "e": None, "f": None, "g": "paper",
                   "h": -2}
    assert type(got["a"]) is int and type(got["b"]) is float
    assert list(parse_rows("2:5", 10)) == [2, 3, 4]
    assert list(parse_rows(":3", 10)) == [0, 1, 2]
    assert list(parse_rows("8:", 10)) == [8, 9]
    assert list(parse_rows("8:99", 10)) == [8, 9]


@pytest.fixture(scope="module")
def split_512(tmp_path_factory) -> Path:
    """A 512x512 map whose column x=300 is a wall: the right side is unreachable from the left."""
    blocked = np.zeros((512, 512), dtype=bool)
    blocked[:, 300] = True
    path = tmp_path_factory.mktemp("split") / "split512.npy"
    np.save(path, blocked)
    return path


@pytest.mark.parametrize("algo", ["iaca-adpa", "taca", "astar"])
def test_unreachable_goal_is_no_path_exit_1(split_512, capsys, algo):
    argv = ["plan", split_512, "--start", "10,10", "--goal", "500,500", "--algo", algo,
            "--json", "-"]
    t0 = time.perf_counter()
    code, out, err = run(argv, capsys)
    elapsed = time.perf_counter() - t0
    assert code == 1, err
    data = json.loads(out)
    assert data["status"] == "no_path" and data["path"] == [] and data["length"] is None
    assert list(data) == PLAN_KEYS
    print(f"{algo} no_path on 512x512 in {elapsed:.3f} s")  # measured, not asserted
    code, out, err = run(argv[:-2], capsys)  # human summary, same exit code
    assert code == 1 and "no_path" in out


# ----------------------------------------------------------------------------- scen
def read_scen_rows(path: Path) -> list[list[str]]:
    return [line.split("\t") for line in path.read_text().splitlines()[1:] if line.strip()]


def test_scen_astar_matches_scen_optimal(shared_data, tmp_path, capsys):
    scen = shared_data / "movingai" / "grid" / "dao" / "arena.map.scen"
    if not scen.exists():
        pytest.skip(f"{scen} absent")
    out = tmp_path / "arena.jsonl"
    code, stdout, err = run(["scen", scen, "--algo", "astar", "--rows", "10:70", "--out", out],
                            capsys)
    assert code == 0, err
    rows = read_scen_rows(scen)
    blocked = read_movingai(scen.parent / "arena.map")
    lines = out.read_text().splitlines()
    assert len(lines) == 60
    for i, line in zip(range(10, 70), lines, strict=True):
        rec = json.loads(line)
        assert set(rec) == set(PLAN_KEYS) | {"row", "scen_optimal", "code_version"}
        f = rows[i]
        start, goal, optimal = (int(f[4]), int(f[5])), (int(f[6]), int(f[7])), float(f[8])
        assert rec["row"] == i and rec["scen_optimal"] == optimal
        assert tuple(rec["start"]) == start and tuple(rec["goal"]) == goal
        assert rec["status"] == "solved"
        assert check_path(blocked, rec["path"], start, goal) == pytest.approx(optimal, abs=1e-6)
        assert rec["length"] == pytest.approx(optimal, abs=1e-6)
    assert "60 rows" in stdout and "solved 60" in stdout


@pytest.fixture()
def tmp_scen(tmp_path) -> Path:
    """A scen on SMALL: rows 0, 2 fine, row 1 starts on an obstacle, row 3 is off the map."""
    write_map(tmp_path / "small.map", SMALL)
    lines = ["version 1",
             "0\tsmall.map\t6\t4\t0\t0\t5\t0\t9.24264069",
             "0\tsmall.map\t6\t4\t2\t1\t5\t0\t0",
             "0\tsmall.map\t6\t4\t0\t3\t5\t3\t5.00000000",
             "0\tsmall.map\t6\t4\t9\t9\t5\t3\t0"]
    p = tmp_path / "small.map.scen"
    p.write_text("\n".join(lines) + "\n")
    return p


def test_scen_invalid_rows_and_ranges(tmp_scen, tmp_path, capsys):
    out = tmp_path / "o.jsonl"
    argv = ["scen", tmp_scen, "--out", out, "--set", "ants=10", "--set", "iterations=10"]
    code, stdout, err = run(argv, capsys)
    assert code == 0, err
    recs = [json.loads(line) for line in out.read_text().splitlines()]
    assert [r["row"] for r in recs] == [0, 1, 2, 3]
    assert [r["status"] for r in recs] == ["solved", "invalid", "solved", "invalid"]
    assert all(list(r)[: len(PLAN_KEYS)] == PLAN_KEYS for r in recs)
    assert "obstacle" in recs[1]["error"] and "outside" in recs[3]["error"]
    blocked = read_movingai(tmp_path / "small.map")
    # row 0 goes round the wall: 5 orthogonal + 3 diagonal steps = 9.2426 (also by Dijkstra)
    assert recs[0]["scen_optimal"] == pytest.approx(5 + 3 * SQRT2, abs=1e-6)
    assert dijkstra(blocked, (0, 0), (5, 0)) == pytest.approx(5 + 3 * SQRT2)
    assert recs[0]["length"] >= recs[0]["scen_optimal"] - 1e-6
    check_path(blocked, recs[2]["path"], (0, 3), (5, 3))
    code, _, _ = run(["scen", tmp_scen, "--out", out, "--rows", "2:3", "--algo", "astar"], capsys)
    assert code == 0
    assert [json.loads(x)["row"] for x in out.read_text().splitlines()] == [2]


@pytest.mark.parametrize("rows", ["5:2", "x", "1:2:3", "-1:3", "4:", "2:2", "1-3", ""])
def test_scen_bad_rows(tmp_scen, tmp_path, capsys, rows):
    out = tmp_path / "o.jsonl"
    code, _, err = run(["scen", tmp_scen, "--out", out, "--rows", rows], capsys)
    assert_one_line_error(code, err, "--rows")
    assert not out.exists()


def test_scen_map_resolution(tmp_scen, tmp_path, capsys):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    moved = elsewhere / "x.scen"
    moved.write_text(tmp_scen.read_text())
    out = tmp_path / "o.jsonl"
    code, _, err = run(["scen", moved, "--out", out, "--algo", "astar"], capsys)
    assert_one_line_error(code, err, "small.map", "--map")
    code, _, err = run(["scen", moved, "--out", out, "--algo", "astar", "--map",
                        tmp_path / "small.map"], capsys)
    assert code == 0, err
    assert len(out.read_text().splitlines()) == 4
    code, _, err = run(["scen", moved, "--out", out, "--algo", "astar", "--map", "classic"],
                       capsys)  # 20x20 map for a 6x4 scen
    assert_one_line_error(code, err, "6x4")


def test_scen_other_bad_input(tmp_scen, tmp_path, capsys):
    out = tmp_path / "o.jsonl"
    for extra, words in [
        (["--algo", "nope"], ["unknown algorithm"]),
        (["--set", "foo=1"], ["unknown parameter"]),
        (["--set", "zeta0=2"], ["zeta0"]),
    ]:
        code, _, err = run(["scen", tmp_scen, "--out", out, *extra], capsys)
        assert_one_line_error(code, err, *words)
    bad = tmp_path / "bad.scen"
    bad.write_text("version 1\n0\tsmall.map\t6\t4\t0\t0\n")
    code, _, err = run(["scen", bad, "--out", out], capsys)
    assert_one_line_error(code, err, "bad.scen")
    code, _, err = run(["scen", tmp_scen, "--out", tmp_path / "no" / "o.jsonl"], capsys)
    assert_one_line_error(code, err, "--out")


def test_scen_resume(tmp_scen, tmp_path, capsys):
    out = tmp_path / "o.jsonl"
    base = ["scen", tmp_scen, "--out", out, "--algo", "astar"]
    assert run([*base, "--rows", "0:2"], capsys)[0] == 0
    first = out.read_text().splitlines()
    with out.open("a") as fh:
        fh.write('{"status": "solved", "row": 2, "pa')  # torn line of a killed run
    code, stdout, err = run([*base, "--resume"], capsys)
    assert code == 0, err
    lines = out.read_text().splitlines()
    assert lines[:2] == first
    assert [json.loads(x)["row"] for x in lines] == [0, 1, 2, 3]
    assert "2 already done" in stdout
    code, _, err = run(["scen", tmp_scen, "--out", out, "--algo", "taca", "--resume"], capsys)
    assert_one_line_error(code, err, "--resume")
    code, _, err = run([*base, "--resume", "--connectivity", "4"], capsys)
    assert_one_line_error(code, err, "--resume")
    assert out.read_text().splitlines() == lines  # refused resumes leave the file alone


def test_scen_resume_refuses_another_code_version(tmp_scen, tmp_path, capsys, monkeypatch):
    out = tmp_path / "o.jsonl"
    base = ["scen", tmp_scen, "--out", out, "--algo", "astar"]
    assert run([*base, "--rows", "0:2"], capsys)[0] == 0
    assert json.loads(out.read_text().splitlines()[0])["code_version"].endswith("astar v1")
    monkeypatch.setattr(agvplan.planners.base.get_planner("astar"), "version", 2)
    code, _, err = run([*base, "--resume"], capsys)
    assert_one_line_error(code, err, "code version")
    assert len(out.read_text().splitlines()) == 2  # the old rows stay, none is reused


def test_scen_interrupted_run_keeps_finished_rows(shared_data, tmp_path):
    """Kill a running ``scen`` after the first rows are on disk: every finished row stays."""
    scen = shared_data / "movingai" / "grid" / "dao" / "arena.map.scen"
    if not scen.exists():
        pytest.skip(f"{scen} absent")
    out = tmp_path / "run.jsonl"
    cmd = [sys.executable, "-c", "from agvplan.cli import main; main()", "scen", str(scen),
           "--algo", "iaca-adpa", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and proc.poll() is None:
            if out.exists() and out.read_bytes().count(b"\n") >= 3:
                break
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL, "the run finished before it could be interrupted"
    data = out.read_bytes()
    complete = data[: data.rfind(b"\n") + 1].decode().splitlines()
    n_rows = len(read_scen_rows(scen))
    assert 3 <= len(complete) < n_rows
    for i, line in enumerate(complete):
        rec = json.loads(line)
        assert rec["row"] == i and list(rec)[: len(PLAN_KEYS)] == PLAN_KEYS


# ----------------------------------------------------------------------------- algos, demo, help
def test_algos(capsys):
    code, out, _ = run(["algos", "--json"], capsys)
    assert code == 0
    infos = {a["name"]: a for a in json.loads(out)}
    assert {"astar", "taca", "taca-classic", "iaca", "iaca-adpa", "iaca-adpa+"} <= set(infos)
    adpa = {p["name"]: p for p in infos["iaca-adpa"]["params"]}
    assert adpa["ants"]["default"] == 100 and adpa["iterations"]["default"] == 150  # SPEC 3
    assert adpa["zeta0"]["default"] == 0.9
    code, out, _ = run(["algos"], capsys)
    assert code == 0
    for name in infos:
        assert name in out
    assert "zeta_schedule" in out and "paper" in out


def test_demo(tmp_path, capsys):
    out_dir = tmp_path / "demo"
    code, out, err = run(["demo", "--out", out_dir], capsys)
    assert code == 0, err
    results = json.loads((out_dir / "demo.json").read_text())
    names = [r["algorithm"] for r in results]
    assert names[0] == "astar" and set(names) == {a["name"] for a in agvplan.algorithms()}
    blocked = classic_blocked()
    opt = dijkstra(blocked, (0, 1), (18, 19))
    for r in results:
        assert list(r) == PLAN_KEYS
        assert r["start"] == [0, 1] and r["goal"] == [18, 19]
        if "ants" in r["params"]:  # the paper's settings where a planner takes them
            assert r["params"]["ants"] == 100 and r["params"]["iterations"] == 150
        if r["status"] == "solved":
            length = check_path(blocked, r["path"], (0, 1), (18, 19))
            assert r["length"] == pytest.approx(length) and length >= opt - 1e-9
        assert r["algorithm"] in out
    assert results[0]["length"] == pytest.approx(opt)
    assert (out_dir / "demo.png").read_bytes()[:4] == b"\x89PNG"
    code, _, err = run(["demo", "--out", out_dir / "demo.png"], capsys)  # a file, not a folder
    assert_one_line_error(code, err, "--out")


def _command_paths() -> list[list[str]]:
    return [list(path) for path in command_tree()]


def test_help_of_every_command(capsys):
    paths = _command_paths()
    assert {"plan", "scen", "algos", "demo"} <= {p[0] for p in paths if p}
    for path in paths:
        code, out, err = run([*path, "--help"], capsys)
        assert code == 0, (path, err)
        assert "Usage" in out and "Traceback" not in out + err
        if path:
            assert "--help" in out
    proc = run_sub(["--help"])
    assert proc.returncode == 0 and "plan" in proc.stdout and proc.stderr == ""


def test_scen_jsonl_is_an_export_of_its_store(tmp_scen, tmp_path, capsys):
    """The JSONL's lines are rebuilt from the store beside it; invalid rows are stored with
    status invalid and the plain message; a duplicated scen row stays a line of its own."""
    import sqlite3

    from agvplan.experiments.scen import export_lines, store_dir

    twice = tmp_path / "twice.scen"
    text = tmp_scen.read_text()
    twice.write_text(text + text.splitlines()[1] + "\n")  # row 4 repeats row 0
    out = tmp_path / "o.jsonl"
    code, _, err = run(["scen", twice, "--out", out, "--algo", "astar"], capsys)
    assert code == 0, err
    lines = out.read_text().splitlines(keepends=True)
    assert [json.loads(x)["row"] for x in lines] == [0, 1, 2, 3, 4]
    assert export_lines(out) == lines
    db = sqlite3.connect(store_dir(out) / "results.sqlite")
    stored = dict(db.execute("SELECT scen_row, status FROM runs"))
    errors = dict(db.execute("SELECT scen_row, error FROM runs WHERE status = 'invalid'"))
    db.close()
    assert stored == {0: "solved", 1: "invalid", 2: "solved", 3: "invalid", 4: "solved"}
    assert errors[1] == json.loads(lines[1])["error"] and "obstacle" in errors[1]
    # without --resume the store is reset with the JSONL
    assert run(["scen", twice, "--out", out, "--algo", "astar", "--rows", "0:1"], capsys)[0] == 0
    assert len(export_lines(out)) == 1 == len(out.read_text().splitlines())
    # a JSONL with no store beside it cannot be resumed (its lines would be lost)
    shutil.rmtree(store_dir(out))
    code, _, err = run(["scen", twice, "--out", out, "--algo", "astar", "--resume"], capsys)
    assert_one_line_error(code, err, "cannot --resume")
    assert len(out.read_text().splitlines()) == 1
