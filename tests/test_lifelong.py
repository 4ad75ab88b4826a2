"""Lifelong engine and LoRR IO (issue 13), checked by an independent replay of actualPaths."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from agvplan.cli import app
from agvplan.errors import InputError
from agvplan.lifelong.engine import LifelongOptions, run_lifelong
from agvplan.lifelong.kernels import neighbour_table, pibt_step
from agvplan.lifelong.output import output_json
from agvplan.lifelong.problem import DelayConfig, LorrProblem, decode_path, read_problem


def _examples(shared_data: Path) -> list[Path]:
    return sorted((shared_data / "lorr" / "example_problems").glob("*/*.json"))


# ---------------------------------------------------------------- independent checker
_ROT = {"F": 0, "R": 1, "C": 2, "W": 3}
_MOVE = {">": 0, "v": 1, "<": 2, "^": 3, "W": 4}
_D = ((0, 1), (1, 0), (0, -1), (-1, 0))


def replay(out: dict, free: np.ndarray) -> list[list[tuple[int, int]]]:
    """Cells of every agent at every step from the output's path strings, checking that each
    action is legal (stays on the map and off obstacles) and no two agents share a cell or swap."""
    rotation = out["actionModel"] == "MAPF_T"
    tracks = []
    for text in out["actualPaths"]:
        (r, c, o), letters = decode_path(text)
        track = [(r, c)]
        for a in letters:
            if rotation:
                k = _ROT[a]
                if k == 0:
                    r, c = r + _D[o][0], c + _D[o][1]
                elif k in (1, 2):
                    o = (o + (1 if k == 1 else 3)) % 4
            else:
                k = _MOVE[a]
                if k < 4:
                    r, c = r + _D[k][0], c + _D[k][1]
            assert 0 <= r < free.shape[0] and 0 <= c < free.shape[1], "move off the map"
            assert free[r, c], f"move onto obstacle {(r, c)}"
            track.append((r, c))
        tracks.append(track)
    T = len(tracks[0])
    assert all(len(t) == T for t in tracks)
    for t in range(T):
        cells = [tr[t] for tr in tracks]
        assert len(set(cells)) == len(cells), f"vertex conflict at step {t}"
        if t:
            moves = {(tr[t - 1], tr[t]) for tr in tracks if tr[t - 1] != tr[t]}
            assert not any((b, a) in moves for a, b in moves), f"swap conflict at step {t}"
    return tracks


def check_tasks(out: dict, tracks: list[list[tuple[int, int]]]) -> int:
    """Recount finished tasks from the events: errands in order, each event where the agent
    stands on that errand, one open task per agent; returns the count."""
    tasks = {t[0]: (t[1], list(zip(t[2][::2], t[2][1::2], strict=True))) for t in out["tasks"]}
    progress: dict[int, int] = {}
    owner: dict[int, int] = {}
    open_of: dict[int, int] = {}
    finished = 0
    for step, agent, task, seq in out["events"]:
        release, errands = tasks[task]
        assert step >= release
        assert seq == progress.get(task, 0) + 1, "errands out of order"
        assert owner.setdefault(task, agent) == agent, "task changed hands after it started"
        assert open_of.get(agent, task) == task, "agent opened a second task"
        assert tracks[agent][step] == errands[seq - 1], "event away from its errand"
        progress[task] = seq
        open_of[agent] = task
        if seq == len(errands):
            finished += 1
            del open_of[agent]
    return finished


# ---------------------------------------------------------------- IO
def test_every_example_problem_reads(shared_data):
    files = _examples(shared_data)
    assert len(files) == 7
    for f in files:
        spec = json.loads(f.read_text())
        p = read_problem(f)
        head = (f.parent / spec["mapFile"]).read_text().splitlines()[:3]
        assert p.rows == int(head[1].split()[1]) and p.cols == int(head[2].split()[1])
        assert p.team_size == spec["teamSize"] == len(p.starts)
        tl = [ln for ln in (f.parent / spec["taskFile"]).read_text().splitlines()
              if ln.strip() and not ln.startswith("#")]
        assert len(p.tasks) == int(tl[0])
        assert p.tasks[0] == [int(v) for v in tl[1].split(",")]
        assert p.free.ravel()[p.starts].all()
        assert p.delay.eventModel == spec["delayConfig"]["eventModel"]
        assert p.agent_counter == spec["agentCounter"]


def test_small_examples_run_and_write(shared_data, tmp_path):
    for f in _examples(shared_data):
        p = read_problem(f)
        if p.team_size > 400:
            continue
        run = run_lifelong(p, 30, LifelongOptions())
        out = output_json(run)
        text = json.dumps(out)
        back = json.loads(text)
        for key in ("numTaskFinished", "sumOfCost", "makespan", "errors", "events", "tasks",
                    "actualPaths"):
            assert key in back
        tracks = replay(back, p.free)
        assert check_tasks(back, tracks) == back["numTaskFinished"]


def _corridor(n_agents: int, tasks: list[list[int]], width: int = 6) -> LorrProblem:
    free = np.ones((1, width), dtype=bool)
    return LorrProblem("corridor", free, np.arange(n_agents, dtype=np.int32), tasks, n_agents,
                       num_tasks_reveal=1.0, delay=DelayConfig())


def test_single_agent_corridor_hand_computed():
    # one agent at 0, task 5 then 0: 5 moves out and 5 back; turning round takes 2 quarter turns
    p = _corridor(1, [[5, 0]])
    plain = run_lifelong(p, 10, LifelongOptions(rotation=False, delays=False))
    assert plain.finished == 1 and plain.events[-1][0] == 10
    rot = run_lifelong(p, 12, LifelongOptions(rotation=True, delays=False))
    assert rot.finished == 1 and rot.events[-1][0] == 12


def test_engine_paths_are_valid_under_delays(shared_data):
    p = read_problem(shared_data / "lorr/example_problems/random.domain/random-example_400.json")
    p.delay = DelayConfig(seed=1, minDelay=2, maxDelay=6, pDelay=0.05)
    for rotation in (True, False):
        run = run_lifelong(p, 60, LifelongOptions(rotation=rotation, seed=3))
        out = output_json(run, segment=25)
        assert any(run.delay_intervals)
        tracks = replay(out, p.free)
        assert check_tasks(out, tracks) == out["numTaskFinished"] > 0
        # a delayed agent does not move during its delay
        for a, spans in enumerate(run.delay_intervals):
            for s, e in spans:
                for t in range(s, min(e, 60)):
                    assert tracks[a][t] == tracks[a][t + 1]


def test_matching_beats_greedy_on_random(shared_data):
    p = read_problem(shared_data / "lorr/example_problems/random.domain/random-example_400.json")
    g = run_lifelong(p, 120, LifelongOptions(assigner="greedy"))
    m = run_lifelong(p, 120, LifelongOptions(assigner="matching"))
    assert m.finished > g.finished


def test_pibt_step_random_instances_conflict_free():
    rng = np.random.default_rng(0)
    for _ in range(200):
        free = rng.random((6, 7)) > 0.2
        cells = np.flatnonzero(free.ravel())
        n = int(rng.integers(1, min(len(cells), 20) + 1))
        pos = rng.choice(cells, size=n, replace=False).astype(np.int32)
        nbr = neighbour_table(free)
        dist = rng.integers(0, 9, size=(3, free.size)).astype(np.int32)
        slot = rng.integers(-1, 3, size=n).astype(np.int32)
        fixed = rng.random(n) < 0.2
        occ = np.full(free.size, -1, dtype=np.int32)
        occ2 = occ.copy()
        nxt = np.empty(n, dtype=np.int32)
        pibt_step(nbr, dist, slot, pos, np.zeros(n, dtype=np.int32),
                  rng.permutation(n).astype(np.int32), fixed, rng.integers(0, 99, size=n),
                  False, occ, occ2, nxt)
        assert len(set(nxt.tolist())) == n
        assert (nxt[fixed] == pos[fixed]).all()
        for i in range(n):
            assert nxt[i] == pos[i] or nxt[i] in nbr[pos[i]].tolist()
            for j in range(n):
                assert not (i != j and nxt[i] == pos[j] and nxt[j] == pos[i])
        assert (occ == -1).all() and (occ2 == -1).all()


# ---------------------------------------------------------------- CLI
def _run_sub(argv: list[str]) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-c", "from agvplan.cli import main; main()", *argv]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def test_cli_lifelong_writes_output(shared_data, tmp_path):
    f = shared_data / "lorr/example_problems/maze.domain/maze-example_40.json"
    res = CliRunner().invoke(app, ["lifelong", str(f), "--steps", "80", "--out", str(tmp_path / "o")])
    assert res.exit_code == 0, res.output
    out = json.loads((tmp_path / "o" / "output.json").read_text())
    tracks = replay(out, read_problem(f).free)
    assert check_tasks(out, tracks) == out["numTaskFinished"] > 0
    assert out["makespan"] == 80


def test_cli_lifelong_bad_input(tmp_path):
    bad = tmp_path / "p.json"
    bad.write_text("{not json")
    res = _run_sub(["lifelong", str(bad), "--out", str(tmp_path / "o")])
    assert res.returncode == 2 and res.stderr.strip().startswith("agvplan: error:")
    assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr
    (tmp_path / "m.map").write_text("type octile\nheight 1\nwidth 3\nmap\n.@.\n")
    (tmp_path / "a.txt").write_text("1\n1\n")
    (tmp_path / "t.txt").write_text("1\n2\n")
    bad.write_text(json.dumps({"mapFile": "m.map", "agentFile": "a.txt", "taskFile": "t.txt",
                               "teamSize": 1}))
    with pytest.raises(InputError, match="obstacle"):
        read_problem(bad)
    res = _run_sub(["lifelong", str(bad), "--set", "lifelong.assigner=nope"])
    assert res.returncode == 2 and "obstacle" in res.stderr


def test_rolling_horizon_with_adg_execution_is_valid(shared_data):
    p = read_problem(shared_data / "lorr/example_problems/maze.domain/maze-example_40.json")
    p.delay = DelayConfig(seed=2, minDelay=3, maxDelay=9, pDelay=0.05)
    for rotation in (True, False):
        opts = LifelongOptions(window=6, replan=3, rotation=rotation, seed=4)
        run = run_lifelong(p, 120, opts)
        out = output_json(run)
        tracks = replay(out, p.free)
        assert check_tasks(out, tracks) == out["numTaskFinished"] > 0
        for a, spans in enumerate(run.delay_intervals):
            for s, e in spans:
                for t in range(s, min(e, 120)):
                    assert tracks[a][t] == tracks[a][t + 1]
