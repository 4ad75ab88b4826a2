"""Ctrl-C during a long colony run (issue 12, point 1): a real SIGINT to a real ``agvplan plan``
process on a map where the run would take many seconds. The process must stop within about a
second, print ``agvplan: interrupted`` on stderr and exit with 130, without a traceback.

stderr is a pseudo-terminal, so that the progress bar appears once the colony has run for a
second: that is the sign that the compiled kernel is busy when the signal is sent.
"""

from __future__ import annotations

import os
import re
import select
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

pty = pytest.importorskip("pty")

_ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")


def _visible_lines(raw: bytes) -> list[str]:
    """What a terminal shows at the end: per line the text after the last carriage return,
    without escape sequences (the transient progress bar erases itself)."""
    text = _ANSI.sub("", raw.decode("utf-8", "replace")).replace("\r\n", "\n")  # tty: CR LF
    return [seg for line in text.split("\n") if (seg := line.split("\r")[-1].strip())]


def _read_until(fd: int, proc: subprocess.Popen, pattern: bytes, timeout: float) -> bytes:
    out = b""
    end = time.monotonic() + timeout
    while time.monotonic() < end and pattern not in out:
        ready, _, _ = select.select([fd], [], [], 0.2)
        if ready:
            try:
                out += os.read(fd, 65536)
            except OSError:
                break
        elif proc.poll() is not None:
            break
    return out


def _drain(fd: int) -> bytes:
    out = b""
    while True:
        ready, _, _ = select.select([fd], [], [], 0.2)
        if not ready:
            return out
        try:
            chunk = os.read(fd, 65536)
        except OSError:
            return out
        if not chunk:
            return out
        out += chunk


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals and pseudo-terminals")
def test_sigint_stops_a_long_colony_run_within_two_seconds(tmp_path):
    side = 600  # iaca-adpa: 150 iterations of 100 ants on 360 000 free cells, many seconds
    map_path = tmp_path / "free.npy"
    np.save(map_path, np.zeros((side, side), dtype=np.uint8))
    master, slave = pty.openpty()
    cmd = [sys.executable, "-m", "agvplan", "plan", str(map_path), "--start", "0,0",
           "--goal", f"{side - 1},{side - 1}", "--algo", "iaca-adpa"]
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=slave)
    os.close(slave)
    try:
        seen = _read_until(master, proc, b"iteration", timeout=180)
        assert proc.poll() is None, ("the run ended before the signal", seen)
        assert b"iteration" in seen, seen  # the progress bar: the colony is running
        t_signal = time.monotonic()
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=30)
        latency = time.monotonic() - t_signal
        rest = _drain(master)
    finally:
        if proc.poll() is None:
            proc.kill()
        os.close(master)
    err = seen + rest
    assert code == 130, err
    assert latency < 2.0, latency
    assert b"Traceback" not in err and b"Error" not in err, err
    lines = _visible_lines(err)
    assert lines[-1] == "agvplan: interrupted", lines
    assert lines.count("agvplan: interrupted") == 1
    assert proc.stdout is not None and proc.stdout.read() == b""  # no summary of a half run
