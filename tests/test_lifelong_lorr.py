"""agvplan's Planner and Scheduler inside the LoRR Start-Kit's official simulator (issue 13).

Runs only when the kit has been built (``bash ../shared/anchors/lorr/build.sh``, which prints its
folder, by default ``<tempdir>/lorr-kit/build``; or set ``LORR_BUILD`` to the build folder); the
test never builds it."""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
from pathlib import Path

import pytest

import agvplan

BUILD = Path(os.environ.get("LORR_BUILD", Path(tempfile.gettempdir()) / "lorr-kit" / "build"))


def kit_folder(root: Path) -> Path:
    """A run folder whose python/ holds the two one-line loaders the kit imports."""
    (root / "python" / "user_planner").mkdir(parents=True)
    (root / "python" / "user_scheduler").mkdir(parents=True)
    (root / "python/user_planner/pyMAPFPlanner.py").write_text(
        "from agvplan.lifelong.lorr import Planner as pyMAPFPlanner\n")
    (root / "python/user_scheduler/pyTaskScheduler.py").write_text(
        "from agvplan.lifelong.lorr import Scheduler as pyTaskScheduler\n")
    return root


def kit_env() -> dict[str, str]:
    """PYTHONPATH reaching the kit's MAPF module, agvplan and this interpreter's packages."""
    import numpy

    src = Path(agvplan.__file__).resolve().parents[1]
    site = Path(numpy.__file__).resolve().parents[1]
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(BUILD), str(src), str(site)])
    return env


@pytest.mark.skipif(not (BUILD / "lifelong").exists(),
                    reason=f"LoRR Start-Kit not built at {BUILD} (run ../shared/anchors/lorr/build.sh)")
def test_planner_and_scheduler_in_official_simulator(shared_data, tmp_path):
    problem = shared_data / "lorr/example_problems/maze.domain/maze-example_40.json"
    run = kit_folder(tmp_path / "kit")
    out = tmp_path / "out.json"
    cmd = [str(BUILD / "lifelong"), "-i", str(problem), "-s", "120", "-o", str(out), "-c", "2",
           "-l", str(tmp_path / "log.txt"), "--plannerPython", "true", "--schedulerPython", "true"]
    res = subprocess.run(cmd, cwd=run, env=kit_env(), capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    data = json.loads(out.read_text())
    assert data["numPlannerErrors"] == 0
    assert data["numTaskFinished"] > 0
    assert data["makespan"] == 120
    # every finished task's events follow its errands in order (the kit's own record)
    done = {e[2] for e in data["events"] if e[3] == len(
        next(t for t in data["tasks"] if t[0] == e[2])[2]) // 2}
    assert len(done) == data["numTaskFinished"]
