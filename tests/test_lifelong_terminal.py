"""The lifelong terminal (issue 13): throughput figures, collisions and deadlocks."""

from __future__ import annotations

import csv
import subprocess
import sys

from agvplan.fleet.terminal import make_terminal
from agvplan.lifelong.terminal import CSV_COLUMNS, TerminalOptions, count_collisions, run_terminal


def _independent_conflicts(tracks):
    """Vertex and swap conflicts counted pair by pair (a second, naive count)."""
    bad = 0
    n, T = len(tracks), len(tracks[0])
    for t in range(T):
        for a in range(n):
            for b in range(a + 1, n):
                if tracks[a][t] == tracks[b][t]:
                    bad += 1
                elif t and tracks[a][t] == tracks[b][t - 1] and tracks[b][t] == tracks[a][t - 1]:
                    bad += 1
    return bad


def test_collision_count_hand_cases():
    assert count_collisions([[0, 1, 2], [5, 6, 7]]) == 0
    assert count_collisions([[0, 1], [2, 1]]) == 1  # vertex
    assert count_collisions([[0, 1], [1, 0]]) == 1  # swap
    assert count_collisions([[0, 1, 2], [1, 2, 3]]) == 0  # following


def test_terminal_run_is_conflict_free_and_serves_cranes():
    opts = TerminalOptions(p_delay=0.01, manned=2)
    for agvs, seed in ((6, 0), (15, 1)):
        row = run_terminal(opts, agvs, seed, keep_tracks=True, steps=600)
        assert row.collisions == 0 == _independent_conflicts(row.tracks)
        assert row.deadlocks == 0
        assert row.moves > 0
        # no crane can beat its own cycle: one handover per 110 s after the first
        assert row.moves <= opts.cranes * (600 // (opts.qc_restore_s + opts.qc_move_s))
        # moves only between 4-neighbouring free cells
        grid = make_terminal(opts.cranes, opts.blocks, buffer_lanes=3, connectivity=4).grid
        w = grid.width
        for tr in row.tracks:
            for u, v in zip(tr, tr[1:], strict=False):
                assert not grid.blocked[v // w, v % w]
                assert u == v or abs(u - v) == w or (abs(u - v) == 1 and u // w == v // w)


def test_cli_terminal_lifelong_writes_csv(tmp_path):
    cmd = [sys.executable, "-c", "from agvplan.cli import main; main()", "terminal", "--lifelong",
           "--hours", "0.05", "--agvs", "4,8", "--seeds", "1", "--out", str(tmp_path / "t")]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    rows = list(csv.reader((tmp_path / "t" / "throughput.csv").open()))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert [r[0] for r in rows[1:]] == ["4", "8"]
    assert all(r[5] == "0" and r[6] == "0" for r in rows[1:])
    assert (tmp_path / "t" / "throughput.png").stat().st_size > 0
    bad = subprocess.run(cmd[:-6] + ["--hours", "0.1", "--agvs", "x", "--out", str(tmp_path / "u")],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and bad.stderr.startswith("agvplan: error:")
