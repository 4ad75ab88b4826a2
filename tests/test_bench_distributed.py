"""Real distributed sweeps, SIGKILL + resume, and Ctrl-C (issue 6).

A Dask scheduler and two workers are started as separate processes on 127.0.0.1; the sweep runs
against that address. Truths used: the expanded key list of the spec, SQLite's own counts and
integrity check, the worker processes' pids, and a sequential in-process run of the same spec.
Every spawned process runs in its own session and the fixtures kill the whole process group.
"""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml

from agvplan.bench.runner import run_experiment
from agvplan.bench.spec import load_spec
from agvplan.bench.store import Store
from agvplan.cli import main

SPECS = Path(__file__).resolve().parents[1] / "benchmarks" / "specs"
IGNORE = {"runtime_s", "wall_s", "worker", "finished_at"}
CLI = [sys.executable, "-c", "from agvplan.cli import main; main()"]


def _kill_group(p: subprocess.Popen, sig: int = signal.SIGKILL) -> None:
    try:
        os.killpg(p.pid, sig)
    except ProcessLookupError:
        pass


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


def _wait_group_gone(pgid: int, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if not _group_alive(pgid):
            return True
        time.sleep(0.1)
    return not _group_alive(pgid)


@pytest.fixture
def spawn() -> Iterator:
    """Start processes in their own session; all of them are killed at the end."""
    procs: list[subprocess.Popen] = []

    def start(args: list[str], log: Path, **kw) -> subprocess.Popen:
        fh = log.open("wb")
        p = subprocess.Popen(args, stdout=fh, stderr=subprocess.STDOUT, start_new_session=True,
                             **kw)
        fh.close()
        procs.append(p)
        return p

    yield start
    for p in procs:
        _kill_group(p, signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            pass
        _kill_group(p, signal.SIGKILL)
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            pass


def _stripped(out: Path) -> list[dict]:
    with Store(out, create=False) as s:
        return [{k: v for k, v in r.items() if k not in IGNORE} for r in s.rows()]


def _count(db: Path) -> int:
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)
        try:
            return int(con.execute("SELECT COUNT(*) FROM runs").fetchone()[0])
        finally:
            con.close()
    except sqlite3.OperationalError:
        return 0


def _assert_each_key_once(out: Path, keys: list[str]) -> None:
    con = sqlite3.connect(out / "results.sqlite")
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    dup = con.execute("SELECT key, COUNT(*) FROM runs GROUP BY key HAVING COUNT(*) > 1").fetchall()
    assert dup == []
    assert sorted(k for (k,) in con.execute("SELECT key FROM runs")) == sorted(keys)
    con.close()


def test_real_distributed_run(tmp_path: Path, spawn, shared_env: Path) -> None:
    sched_file = tmp_path / "scheduler.json"
    common = ["--no-dashboard", "--host", "127.0.0.1"]
    spawn([sys.executable, "-m", "dask", "scheduler", "--port", "0", "--scheduler-file",
           str(sched_file), *common], tmp_path / "scheduler.log")
    end = time.monotonic() + 60
    while not sched_file.exists() and time.monotonic() < end:
        time.sleep(0.1)
    assert sched_file.exists(), (tmp_path / "scheduler.log").read_text()
    time.sleep(0.2)
    address = json.loads(sched_file.read_text())["address"]
    assert address.startswith("tcp://127.0.0.1:")
    workers = [
        spawn([sys.executable, "-m", "dask", "worker", "--scheduler-file", str(sched_file),
               "--nthreads", "1", "--nworkers", "1", "--name", f"w{i}", *common],
              tmp_path / f"worker{i}.log")
        for i in range(2)
    ]
    from dask.distributed import Client

    with Client(address, timeout="30s") as client:
        client.wait_for_workers(2, timeout=90)

    spec = SPECS / "quick.yaml"  # the ready-made spec itself, as issue 6 asks
    out = tmp_path / "dist"
    with pytest.raises(SystemExit) as exc:
        main(["bench", str(spec), "--out", str(out), "--scheduler", address, "-q"])
    assert exc.value.code == 0
    exp = load_spec(spec)
    assert len(exp.runs) >= 100
    _assert_each_key_once(out, [r.key for r in exp.runs])
    with Store(out, create=False) as s:
        hosts = {r["worker"] for r in s.rows()}
        assert s.manifests()[-1]["scheduler"] == address
    pids = {int(h.rsplit(":", 1)[1]) for h in hosts}
    assert len(pids) == 2 and os.getpid() not in pids  # both remote workers did runs
    assert all(p.poll() is None for p in workers)
    # the same spec sequentially, in this process: identical results
    run_experiment(exp, tmp_path / "seq", workers=0, progress=False)
    assert _stripped(out) == _stripped(tmp_path / "seq")


def _kill_spec(tmp_path: Path) -> Path:
    spec = {
        "name": "kill",
        "maps": ["builtin:classic", "builtin:concave_trap"],
        "pairs": [{"paper": True}, {"random": 2, "seed": 0}],
        "algorithms": [
            {"name": "taca", "params": {"ants": 40, "iterations": 80}},
            {"name": "iaca-adpa+", "params": {"ants": 40, "iterations": 80}},
        ],
        "seeds": 25,
    }
    p = tmp_path / "kill.yaml"
    p.write_text(yaml.safe_dump(spec))
    return p


def _start_sweep(spawn, spec: Path, out: Path, log: Path) -> subprocess.Popen:
    return spawn([*CLI, "bench", str(spec), "--out", str(out), "--workers", "1",
                  "--batch-size", "2", "-q"], log)


def _wait_rows(p: subprocess.Popen, db: Path, n: int, timeout: float = 90) -> int:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        c = _count(db)
        if c >= n:
            return c
        assert p.poll() is None, "the sweep ended before any rows were seen"
        time.sleep(0.02)
    raise AssertionError("no rows appeared in time")


def test_sigkill_then_resume(tmp_path: Path, spawn) -> None:
    spec = _kill_spec(tmp_path)
    exp = load_spec(spec)
    out = tmp_path / "out"
    db = out / "results.sqlite"
    p = _start_sweep(spawn, spec, out, tmp_path / "run1.log")
    _wait_rows(p, db, 6)
    with Store(out) as s:  # snapshot of the rows finished before the kill
        before = {r["key"]: r for r in s.rows()}
    _kill_group(p, signal.SIGKILL)  # kill -9 of the sweep and its local cluster
    p.wait(timeout=10)
    assert _wait_group_gone(p.pid, 10)
    at_kill = _count(db)
    assert 6 <= len(before) <= at_kill < len(exp.runs), "the sweep was not interrupted part-way"

    with pytest.raises(SystemExit) as exc:  # resume (sequentially, in this process)
        main(["bench", str(spec), "--out", str(out), "--workers", "0", "-q"])
    assert exc.value.code == 0
    _assert_each_key_once(out, [r.key for r in exp.runs])
    with Store(out, create=False) as s:
        after = {r["key"]: r for r in s.rows()}
    assert all(after[k] == row for k, row in before.items())  # finished rows unchanged
    run_experiment(exp, tmp_path / "seq", workers=0, progress=False)
    assert _stripped(out) == _stripped(tmp_path / "seq")


@pytest.mark.parametrize("group", [False, True], ids=["command", "process-group"])
def test_ctrl_c_stops_cleanly(tmp_path: Path, spawn, group: bool) -> None:
    spec = _kill_spec(tmp_path)
    out = tmp_path / "out"
    db = out / "results.sqlite"
    log = tmp_path / "run.log"
    p = _start_sweep(spawn, spec, out, log)
    _wait_rows(p, db, 4)
    if group:  # a terminal's Ctrl-C: SIGINT to the command and its cluster processes
        os.killpg(p.pid, signal.SIGINT)
    else:
        os.kill(p.pid, signal.SIGINT)
    assert p.wait(timeout=60) == 130, log.read_text()
    text = log.read_text()
    assert "agvplan: interrupted" in text
    assert "Traceback" not in text and "ERROR" not in text, text
    assert _wait_group_gone(p.pid, 20), "cluster processes survived Ctrl-C"
    n = _count(db)
    exp = load_spec(spec)
    assert 4 <= n < len(exp.runs)
    con = sqlite3.connect(db)
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    con.close()
    run_experiment(exp, out, workers=0, progress=False)
    _assert_each_key_once(out, [r.key for r in exp.runs])
