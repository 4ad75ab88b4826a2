"""agvplan's Planner + Scheduler against the Start-Kit's default ones, in the kit's official
simulator, same problems, same ticks, same time limits (issue 13 benchmark). Run on demand:

    bash ../shared/anchors/lorr/build.sh        # once: builds the kit, prints its folder
    python benchmarks/lorr.py [--ticks 600] [--build /tmp/lorr-kit/build] [--problems random room maze warehouse]

For each example problem the kit's ``lifelong`` runs twice with the default time limits
(``-a 100 -t 1000 -n 1000``): with its default planner, scheduler and executor (traffic-flow
guidance + PIBT, greedy scheduler), and with ``--plannerPython true --schedulerPython true``
from a folder whose ``python/user_planner/pyMAPFPlanner.py`` is ``from agvplan.lifelong.lorr
import Planner as pyMAPFPlanner`` (``user_scheduler`` likewise). Prints a Markdown table of
tasks finished, the ratio, planner and schedule errors, and writes ``lorr_benchmark.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import tempfile
import time
from pathlib import Path

import numpy

import agvplan

SHARED = Path(os.environ.get("AGVPLAN_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
PROBLEMS = {
    "random": "random.domain/random-example_400.json",
    "room": "room.domain/room-example_150.json",
    "maze": "maze.domain/maze-example_40.json",
    "warehouse": "warehouse.domain/fulfill-example_2500.json",
    "city": "city.domain/bos-example_600.json",
}


def _folder(root: Path) -> Path:
    for sub, line in (("user_planner/pyMAPFPlanner.py", "Planner as pyMAPFPlanner"),
                      ("user_scheduler/pyTaskScheduler.py", "Scheduler as pyTaskScheduler")):
        f = root / "python" / sub
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(f"from agvplan.lifelong.lorr import {line}\n")
    return root


def run_kit(build: Path, problem: Path, ticks: int, ours: bool, work: Path) -> dict:
    """One run of the kit's simulator; its summary keys and the wall time."""
    out = work / f"{problem.stem}_{'agvplan' if ours else 'default'}.json"
    cmd = [str(build / "lifelong"), "-i", str(problem), "-s", str(ticks), "-o", str(out), "-c", "3",
           "-l", str(work / "log.txt")]
    env = dict(os.environ)
    cwd = work
    if ours:
        cmd += ["--plannerPython", "true", "--schedulerPython", "true"]
        cwd = _folder(work / "agvplan_kit")
        src = Path(agvplan.__file__).resolve().parents[1]
        site = Path(numpy.__file__).resolve().parents[1]
        env["PYTHONPATH"] = os.pathsep.join([str(build), str(src), str(site)])
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, check=True)
    data = json.loads(out.read_text())
    keys = ("numTaskFinished", "numPlannerErrors", "numScheduleErrors", "numEntryTimeouts")
    return {k: data.get(k) for k in keys} | {"wall_s": round(time.perf_counter() - t0, 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=600)
    ap.add_argument("--build", type=Path, default=Path(tempfile.gettempdir()) / "lorr-kit" / "build")
    ap.add_argument("--problems", nargs="*", default=["random", "room", "maze", "warehouse"])
    ap.add_argument("--json", type=Path, default=Path("lorr_benchmark.json"))
    args = ap.parse_args()
    if not (args.build / "lifelong").exists():
        raise SystemExit(f"kit not built at {args.build}: run ../shared/anchors/lorr/build.sh")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.problems:
            problem = SHARED / "lorr" / "example_problems" / PROBLEMS[name]
            base = run_kit(args.build, problem, args.ticks, False, Path(tmp))
            ours = run_kit(args.build, problem, args.ticks, True, Path(tmp))
            ratio = ours["numTaskFinished"] / max(1, base["numTaskFinished"])
            rows.append({"problem": name, "ticks": args.ticks, "default": base, "agvplan": ours,
                         "ratio": round(ratio, 2)})
            print(f"{name}: default {base}, agvplan {ours}, ratio {ratio:.2f}", flush=True)
    args.json.write_text(json.dumps(rows, indent=2))
    print("\n| problem | ticks | default tasks | agvplan tasks | ratio | planner errors (default / agvplan) | schedule errors (default / agvplan) |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        d, o = r["default"], r["agvplan"]
        print(f"| {r['problem']} | {r['ticks']} | {d['numTaskFinished']} | {o['numTaskFinished']} | "
              f"{r['ratio']:.2f} | {d['numPlannerErrors']} / {o['numPlannerErrors']} | "
              f"{d['numScheduleErrors']} / {o['numScheduleErrors']} |")


if __name__ == "__main__":
    main()
