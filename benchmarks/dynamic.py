"""Benchmark of the scroll window + PSO local planner (issue 4).

Runs ``--count`` random-crossing scenarios (SPEC 7.5 generator, kind ``random``) and reports
* the median decision time per step without any planner running, with PSO local planning, and
  with a global re-plan (targets: < 1 ms and < 10 ms),
* the collision-free rate, the arrival rate and the extra length over the global path.

    python benchmarks/dynamic.py --count 1000            # the full run
    python benchmarks/dynamic.py --count 20 --kind side   # a quick smoke run

Optionally writes the summary as JSON (``--out``). Not run in CI.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import agvplan
from agvplan.dynamic.generate import KINDS, generate_scenarios
from agvplan.dynamic.scenario import parse_scenario


def _q(v: list[float], q: float) -> float | None:
    if not v:
        return None
    s = sorted(v)
    return s[min(len(s) - 1, int(q * len(s)))]


def unforeseeable_collisions(res) -> int:
    """Collisions with an obstacle that appeared (was off the map the step before, or is there
    from step 0) on the cell the AGV occupies: no planner can see it coming, so the benchmark
    reports these scenarios apart from the collisions a planner could have avoided."""
    n = 0
    for c in res.collision_log:
        t, cells = c["t"], res.obstacles[c["obstacle"]]
        now = cells[t] if t < len(cells) else None
        before = cells[t - 1] if 0 < t <= len(cells) else None
        if now is not None and now == res.agv[min(t, len(res.agv) - 1)] and (
                t == 0 or before is None):
            n += 1
    return n


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=1000, help="number of scenarios (1000)")
    ap.add_argument("--kind", choices=KINDS, default="random")
    ap.add_argument("--map", default="classic", help="built-in map name")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--ants", type=int, default=30, help="colony size of the global planner")
    ap.add_argument("--iterations", type=int, default=30, help="colony iterations")
    ap.add_argument("--replan", choices=("planner", "astar"), default="planner")
    ap.add_argument("--out", type=Path, default=None, help="write the summary JSON here")
    args = ap.parse_args(argv)
    if args.count < 1:
        ap.error("--count must be >= 1")

    grid = agvplan.builtin_map(args.map)
    t0 = time.perf_counter()
    docs = generate_scenarios(args.kind, grid, args.count, map_ref={"builtin": args.map},
                              seed=args.seed,
                              planner_params={"ants": args.ants, "iterations": args.iterations})
    t_gen = time.perf_counter() - t0
    times: dict[str, list[float]] = {"plain": [], "pso": [], "global": []}
    reached = collision_free = 0
    unforeseeable = 0  # scenarios whose every collision is an obstacle appearing on the AGV
    extra: list[float] = []
    steps = 0
    t0 = time.perf_counter()
    for doc in docs:
        doc["planner"]["replan"] = args.replan
        res = parse_scenario(doc, doc["name"]).run()
        for k, v in res.decision_s.items():
            times[k].extend(v)
        reached += res.reached
        collision_free += res.collisions == 0
        unforeseeable += res.collisions > 0 and unforeseeable_collisions(res) == res.collisions
        steps += res.steps
        if res.reached and res.metrics.get("extra_length") is not None:
            extra.append(res.metrics["extra_length"])
    t_sim = time.perf_counter() - t0
    n = len(docs)
    summary = {
        "benchmark": "dynamic", "kind": args.kind, "map": args.map, "scenarios": n,
        "seed": args.seed, "replan": args.replan,
        "planner": {"algorithm": "iaca-adpa", "ants": args.ants, "iterations": args.iterations},
        "steps": steps,
        "decision_ms": {k: {"n": len(v), "median": 1e3 * statistics.median(v) if v else None,
                            "p95": 1e3 * _q(v, 0.95) if v else None}
                        for k, v in times.items()},
        "collision_free_rate": collision_free / n,
        "unforeseeable_collision_scenarios": unforeseeable,
        "collision_free_rate_avoidable": (collision_free / (n - unforeseeable)
                                          if n > unforeseeable else None),
        "reached_rate": reached / n,
        "extra_length": {"mean": statistics.fmean(extra) if extra else None,
                         "median": statistics.median(extra) if extra else None,
                         "max": max(extra) if extra else None},
        "generate_s": t_gen, "simulate_s": t_sim,
        "host": platform.node(), "python": platform.python_version(),
        "agvplan": agvplan.__version__,
    }
    dm = summary["decision_ms"]

    def f(x):
        return "-" if x is None else f"{x:.3f}"

    print(f"{n} {args.kind} scenarios on {args.map}: {steps} steps in {t_sim:.1f} s "
          f"(generation {t_gen:.1f} s)")
    print(f"median decision time per step: plain {f(dm['plain']['median'])} ms "
          f"(n={dm['plain']['n']}, target < 1 ms), with PSO {f(dm['pso']['median'])} ms "
          f"(n={dm['pso']['n']}, target < 10 ms), with a global re-plan "
          f"{f(dm['global']['median'])} ms (n={dm['global']['n']})")
    if unforeseeable:
        print(f"{unforeseeable} scenario(s) collided only with an obstacle appearing on the "
              "AGV's own cell, which no planner can avoid; collision-free among the other "
              f"{n - unforeseeable}: {summary['collision_free_rate_avoidable']:.1%}")
    print(f"collision-free {summary['collision_free_rate']:.1%} of all, reached "
          f"{summary['reached_rate']:.1%}, extra length mean {f(summary['extra_length']['mean'])}"
          f" median {f(summary['extra_length']['median'])}")
    if args.out is not None:
        text = json.dumps(summary, indent=1)
        fd, tmp = tempfile.mkstemp(dir=args.out.parent or ".", suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            fh.write(text + "\n")
        os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
