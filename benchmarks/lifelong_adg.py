"""Fixed against switchable passing orders of the ADG executor under equal delays (issue 13).
Run on demand:

    python benchmarks/lifelong_adg.py [--seeds 300] [--agents 12] [--p 0.02] [--min 5] [--max 20]

Each seed: a random 10x10 grid (20 % obstacles), up to ``--agents`` AGVs with random starts and
goals in its largest component, a PIBT plan to the goals, and one delay draw (LoRR's Bernoulli
model, ``--p`` per step, ``--min``-``--max`` steps, uniform) executed once with the fixed order and once with switching.
Prints total delay (sum over AGVs of arrival minus planned arrival), collisions and deadlocks.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from agvplan.lifelong.adg import execute_adg
from agvplan.lifelong.delays import DelayModel
from agvplan.lifelong.distances import DistanceTables
from agvplan.lifelong.kernels import neighbour_table
from agvplan.lifelong.plans import pibt_rollout
from agvplan.lifelong.problem import DelayConfig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=300)
    ap.add_argument("--agents", type=int, default=12)
    ap.add_argument("--p", type=float, default=0.02)
    ap.add_argument("--min", type=int, default=5)
    ap.add_argument("--max", type=int, default=20)
    args = ap.parse_args()
    total = {False: 0, True: 0}
    bad = {"collisions": 0, "deadlocks": 0, "unfinished": 0}
    runs = 0
    t0 = time.perf_counter()
    for seed in range(args.seeds):
        rng = np.random.default_rng(seed)
        free = rng.random((10, 10)) > 0.2
        tables = DistanceTables(neighbour_table(free))
        cells = np.flatnonzero(free.ravel())
        row = tables.slot(int(cells[0]))
        comp = cells[tables.table[row, cells] < 1 << 27]
        n = min(args.agents, len(comp) // 3)
        if n < 2:
            continue
        pick = rng.choice(comp, size=2 * n, replace=False)
        paths = pibt_rollout(tables, pick[:n], pick[n:], 200, rng)
        model = DelayModel(DelayConfig(minDelay=args.min, maxDelay=args.max, pDelay=args.p), n, rng)
        delayed = np.array([model.step() for _ in range(4 * len(paths[0]) + 200)])
        for switchable in (False, True):
            res = execute_adg(paths, delayed, switchable=switchable)
            total[switchable] += res.total_delay
            bad["collisions"] += res.collisions
            bad["deadlocks"] += res.deadlocks
            bad["unfinished"] += sum(1 for f in res.finish if f < 0)
        runs += 1
    cut = 1 - total[True] / max(1, total[False])
    print(f"{runs} instances in {time.perf_counter() - t0:.1f} s: total delay fixed {total[False]}, "
          f"switchable {total[True]} ({100 * cut:.1f} % less); {bad}")


if __name__ == "__main__":
    main()
