"""Cost of the planner contract around exact A* (issue 10 point 6).

Times, on 512x512 MovingAI maps (the last 20 rows of each map's .scen, 8-connected), the
compiled search alone (``agvplan.planners.shortest.astar``) against the public
``agvplan.plan(grid, start, goal, "astar")`` (problem checks, result, path metrics; the A*
search is its own yardstick and runs once) and against ``plan(..., yardstick=False)``.

    python benchmarks/astar_contract.py [--rows 20]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import agvplan
from agvplan.io.movingai import read_scen
from agvplan.planners.shortest import astar

SHARED = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "movingai" / "grid"
MAPS = ("random/random512-10-0.map", "room/8room_000.map", "bg512/AR0011SR.map",
        "street/Berlin_0_512.map")


def _time(fn, reps: int = 3) -> float:
    best = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=20)
    args = ap.parse_args()
    ratios = []
    for rel in MAPS:
        path = SHARED / rel
        grid = agvplan.load_map(path)
        rows = read_scen(Path(f"{path}.scen"))[-args.rows:]
        grid.neighbor_table()
        astar(grid, rows[0].start, rows[0].goal)  # compile / load the kernel
        kernel = _time(lambda g=grid, rs=rows: [astar(g, r.start, r.goal) for r in rs])
        public = _time(lambda g=grid, rs=rows: [agvplan.plan(g, r.start, r.goal, "astar")
                                               for r in rs])
        inner = _time(lambda g=grid, rs=rows: [
            agvplan.plan(g, r.start, r.goal, "astar", yardstick=False) for r in rs])
        ratios.append(public / kernel)
        print(f"{grid.name}: kernel {1e3 * kernel / len(rows):.2f} ms/run, plan "
              f"{1e3 * public / len(rows):.2f} ms/run ({public / kernel:.2f}x), "
              f"plan(yardstick=False) {1e3 * inner / len(rows):.2f} ms/run "
              f"({inner / kernel:.2f}x)")
    print(f"median plan/kernel ratio: {statistics.median(ratios):.2f}x")


if __name__ == "__main__":
    main()
