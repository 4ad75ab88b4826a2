"""Speed of the compiled colony and of A* (issue 2 benchmark). Run on demand:

    python benchmarks/aco_speed.py [--runs 7] [--peer-runs 1]

Times every colony with the paper's settings (100 ants, 150 iterations) on the classic 20x20 map
from paper start (1,19) to goal (19,1): median wall time of ``--runs`` runs after one warm-up, and
ant steps per second. Where ``python-motion-planning==1.1.1`` is installed, its ACO (100 ants,
150 iterations, same map inside its mandatory border) is timed in the same run and the ratio is
printed. A* is timed on the 512x512 MovingAI maps of the shared data folder (the last bucket of
each scen, i.e. the longest queries).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import agvplan
from agvplan.api import PAPER_GOAL, PAPER_START
from agvplan.io import read_scen
from agvplan.planners.astar import astar

SHARED = Path(os.environ.get("AGVPLAN_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))


def time_colonies(runs: int) -> dict[str, float]:
    grid = agvplan.builtin_map("classic")
    start, goal = grid.from_paper(*PAPER_START), grid.from_paper(*PAPER_GOAL)
    out = {}
    print(f"{'algorithm':14s} {'median ms':>10s} {'Msteps/s':>9s} {'length':>8s}")
    for algo in ("taca", "taca-classic", "iaca", "iaca-grid", "iaca-adpa", "iaca-adpa+"):
        agvplan.plan(grid, start, goal, algo, seed=0, ants=100, iterations=150)  # warm-up
        times, rates = [], []
        for seed in range(runs):
            r = agvplan.plan(grid, start, goal, algo, seed=seed, ants=100, iterations=150)
            times.append(r.runtime_s)
            rates.append(r.ant_steps / r.runtime_s)
        med = statistics.median(times)
        out[algo] = med
        print(f"{algo:14s} {med * 1e3:10.1f} {statistics.median(rates) / 1e6:9.1f} {r.length:8.3f}")
    return out


def time_peer(runs: int) -> float | None:
    if runs <= 0:
        return None
    try:
        import python_motion_planning as pmp
    except ImportError:
        print("python-motion-planning not installed: peer comparison skipped")
        return None
    grid = agvplan.builtin_map("classic")
    # the peer's Grid has a one-cell border of obstacles; its y axis points up
    env = pmp.Grid(grid.width + 2, grid.height + 2)
    obstacles = set(env.obstacles)
    for y in range(grid.height):
        for x in range(grid.width):
            if grid.blocked[y, x]:
                obstacles.add((x + 1, grid.height - y))
    env.update(obstacles)
    sx, sy = grid.from_paper(*PAPER_START)
    gx, gy = grid.from_paper(*PAPER_GOAL)
    start = (sx + 1, grid.height - sy)
    goal = (gx + 1, grid.height - gy)
    times = []
    cost = float("nan")
    for _ in range(runs):
        planner = pmp.ACO(start, goal, env, n_ants=100, max_iter=150)
        t0 = time.perf_counter()
        cost, _path, _ = planner.plan()
        times.append(time.perf_counter() - t0)
    med = statistics.median(times)
    print(f"python-motion-planning ACO: median {med * 1e3:.0f} ms over {runs} run(s), cost {cost:.3f}")
    return med


def time_astar(repeats: int = 5) -> None:
    maps = [SHARED / "movingai/grid/random/random512-10-0.map",
            SHARED / "movingai/grid/street/Berlin_0_512.map",
            SHARED / "movingai/grid/bg512/AR0011SR.map"]
    for path in maps:
        scen = Path(str(path) + ".scen")
        if not path.exists() or not scen.exists():
            print(f"skipped A* on {path.name}: shared data not found")
            continue
        grid = agvplan.load_map(path)
        rows = read_scen(scen)
        last = max(r.bucket for r in rows)
        rows = [r for r in rows if r.bucket == last]
        astar(grid, rows[0].start, rows[0].goal)  # warm-up
        times = []
        for r in rows:
            best = min(_timed(astar, grid, r.start, r.goal) for _ in range(repeats))
            times.append(best)
        print(f"A* {path.name} ({grid.width}x{grid.height}), bucket {last} ({len(rows)} rows, "
              f"optimal ~{rows[0].optimal_length:.0f}): median {statistics.median(times) * 1e3:.2f} ms, "
              f"max {max(times) * 1e3:.2f} ms")


def _timed(fn, *args) -> float:
    t0 = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--peer-runs", type=int, default=1)
    args = ap.parse_args()
    ours = time_colonies(args.runs)
    peer = time_peer(args.peer_runs)
    if peer is not None:
        print(f"ratio peer / iaca-adpa: {peer / ours['iaca-adpa']:.0f}x")
    time_astar()


if __name__ == "__main__":
    main()
