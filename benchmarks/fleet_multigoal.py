"""Generated container terminals (release times, several goals with services) under ``auto``.

54 terminals: 2 cranes x 2 blocks (7 depots), 2 x 4 (13) and 3 x 6 (19), with half, three
quarters and all of the depots' AGVs, 2 tasks per AGV, task seeds 0-5. For each: whether the
prioritized SIPP pass of ``auto`` schedules every AGV, whether ``--restarts-s`` seconds of random
priority restarts after it do (the only fallback before issue 11 point 4), and whether ``auto``
(``refine=False``: its first plan) does, re-checked by ``tests/fleet_validator.py``.

    python benchmarks/fleet_multigoal.py                  # about 2 s once compiled
    python benchmarks/fleet_multigoal.py --restarts-s 2   # adds the restarts column (~80 s)
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from agvplan.fleet.auto import solve_complete
from agvplan.fleet.config import FleetConfig
from agvplan.fleet.itw import PrioritizedPlanner
from agvplan.fleet.terminal import make_tasks, make_terminal, terminal_instance

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from fleet_validator import validate  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--restarts-s", type=float, default=0.0)
    args = ap.parse_args()
    counts = {"sipp": 0, "restarts": 0, "auto": 0, "total": 0}
    for cranes, blocks in ((2, 2), (2, 4), (3, 6)):
        lay = make_terminal(cranes=cranes, blocks=blocks)
        nd = len(lay.depots)
        for n in sorted({nd // 2, nd * 3 // 4, nd}):
            for seed in range(6):
                inst = terminal_instance(lay, n, make_tasks(lay, 2 * n,
                                                            np.random.default_rng(seed)))
                cfg = FleetConfig(method="auto", refine=False, seed=seed)
                sipp = cfg.model_copy(update={"method": "sipp", "restarts": 0,
                                              "reserve_starts": False})
                first = PrioritizedPlanner(inst, sipp).solve()
                restarts = first.solved
                if not restarts and args.restarts_s > 0:
                    more = sipp.model_copy(update={"restarts": 1_000_000, "seed": seed + 1})
                    deadline = time.perf_counter() + args.restarts_s
                    restarts = PrioritizedPlanner(inst, more, deadline=deadline).solve().solved
                res = solve_complete(inst, cfg)
                errs = validate(inst.grid.blocked, res.to_dict()["agents"],
                                connectivity=inst.grid.connectivity,
                                services=[a.services for a in inst.agents])
                ok = res.solved and not errs
                counts["total"] += 1
                counts["sipp"] += not first.solved
                counts["restarts"] += not restarts
                counts["auto"] += not ok
                print(f"{cranes}x{blocks} agvs={n:2d} seed={seed}  sipp={first.solved!s:5}  "
                      f"restarts={restarts!s:5}  auto={ok!s:5} ({res.extra['method_used']})")
    print(f"unscheduled of {counts['total']}: prioritized pass {counts['sipp']}, "
          + (f"with {args.restarts_s:g} s of restarts {counts['restarts']}, "
             if args.restarts_s > 0 else "")
          + f"auto {counts['auto']}")


if __name__ == "__main__":
    main()
