"""Scaling of the benchmark harness (issue 6): the same sweep with 1 and 2 Dask workers.

Measures, for one spec (default ``benchmarks/specs/quick.yaml``):

* ``direct``: every run as a plain ``make_planner(...).plan(...)`` call in this process (after
  warming the numba caches) - the floor;
* ``harness, no Dask``: ``run_experiment(..., workers=0)`` (expansion, batching, SQLite commits);
* ``dask 1`` and ``dask 2``: a fresh ``LocalCluster`` with 1 and 2 worker processes.

It prints wall time split into start-up (cluster + numba warm-up + map scatter) and the run
phase, runs per second, the per-run overhead over ``direct`` and the parallel efficiency
``T(1) / (2 T(2))`` of the run phase (and end to end). Run on demand, never in CI::

    python benchmarks/bench_scaling.py [--spec SPEC] [--seeds N] [--workers 2] [--repeats 2]

A second, tiny sweep (sub-millisecond runs, so the harness cost is not hidden by planning time)
measures the per-run overhead more precisely: best of three repeats of direct calls, the
in-process harness and one Dask worker (run phase only).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import yaml

from agvplan.bench.runner import run_experiment, warm_up
from agvplan.bench.spec import load_spec
from agvplan.planners.base import make_planner

HERE = Path(__file__).resolve().parent


def direct(exp) -> float:
    """Seconds to run every run of ``exp`` by calling the planner directly."""
    warm_up(exp.algorithms)
    t0 = time.perf_counter()
    for r in exp.runs:
        make_planner(r.algorithm, **r.params).plan(
            exp.maps[r.map_index].grid, r.start, r.goal, seed=r.seed
        )
    return time.perf_counter() - t0


TINY = {
    "name": "overhead",
    "maps": ["builtin:classic"],
    "pairs": [{"random": 20, "seed": 0}],
    "algorithms": [{"name": "astar"}, {"name": "taca", "params": {"ants": 5, "iterations": 5}}],
    "seeds": 15,
}


def overhead(repeats: int = 3) -> None:
    """Per-run overhead of the harness on tiny runs (best of ``repeats``)."""
    exp = load_spec(HERE / "specs" / "tiny.yaml", TINY)
    n = len(exp.runs)
    best = {"direct": float("inf"), "harness, no Dask": float("inf"), "dask 1": float("inf")}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(repeats):
            best["direct"] = min(best["direct"], direct(exp))
            for label, w in (("harness, no Dask", 0), ("dask 1", 1)):
                s = run_experiment(exp, Path(tmp) / f"{label[:4]}{rep}", workers=w,
                                   progress=False)
                best[label] = min(best[label], s.phases["runs"])
    print(f"\nper-run overhead on {n} tiny runs (best of {repeats}):")
    for label, t in best.items():
        extra = "" if label == "direct" else f", overhead {(t - best['direct']) / n * 1e3:.2f} ms/run"
        print(f"  {label:<18} {t:7.3f} s = {t / n * 1e3:.2f} ms/run{extra}")


def _solo_loop(_: int = 0) -> float:
    from agvplan import builtin_map, plan

    g = builtin_map("classic")
    plan(g, (0, 1), (18, 19), "taca", seed=0, ants=40, iterations=80)
    t0 = time.perf_counter()
    for s in range(60):
        plan(g, (0, 1), (18, 19), "taca", seed=s, ants=40, iterations=80)
    return time.perf_counter() - t0


def hardware_ceiling(workers: int) -> float:
    """Efficiency of ``workers`` plain processes running the same loop at once (no harness)."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    with ctx.Pool(1) as pool:
        solo = pool.map(_solo_loop, [0])[0]
    with ctx.Pool(workers) as pool:
        together = max(pool.map(_solo_loop, range(workers)))
    return solo / together


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", type=Path, default=HERE / "specs" / "quick.yaml")
    ap.add_argument("--seeds", type=int, default=None, help="override the spec's seeds")
    ap.add_argument("--workers", type=int, default=2, help="largest worker count (default 2)")
    ap.add_argument("--repeats", type=int, default=2, help="best of N per mode (default 2)")
    args = ap.parse_args()

    raw = yaml.safe_load(args.spec.read_text())
    if args.seeds is not None:
        raw["seeds"] = args.seeds
    os.environ.setdefault("AGVPLAN_SHARED_DATA", str(HERE.parents[1] / "shared" / "data"))
    exp = load_spec(args.spec, raw)
    n = len(exp.runs)
    print(f"spec {args.spec.name}: {n} runs, {len(exp.maps)} maps, "
          f"{len(exp.algorithms)} algorithms; load average {os.getloadavg()[0]:.1f}, "
          f"{os.cpu_count()} CPUs")

    t_direct = min(direct(exp) for _ in range(args.repeats))
    rows = [("direct (plan calls)", 1, t_direct, 0.0, t_direct)]
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, workers in [("harness, no Dask", 0)] + [
            (f"dask {w}", w) for w in range(1, args.workers + 1)
        ]:
            best = None
            for rep in range(args.repeats):  # best of N: the machine is shared
                out = Path(tmp) / f"w{workers}-{rep}"
                t0 = time.perf_counter()
                s = run_experiment(exp, out, workers=workers, progress=False)
                total = time.perf_counter() - t0
                assert s.done == n, s
                runs = s.phases.get("runs", total)
                if best is None or runs < best[1]:
                    best = (total, runs)
            total, runs = best
            rows.append((label, max(workers, 1), total, total - runs, runs))
            results[workers] = (total, runs)

    print()
    print(f"{'mode':<22}{'workers':>8}{'wall s':>9}{'startup s':>11}{'runs s':>9}"
          f"{'runs/s':>9}{'overhead ms/run':>17}")
    for label, w, total, startup, runs in rows:
        over = (runs * w - t_direct) / n * 1e3 if label != "direct (plan calls)" else 0.0
        print(f"{label:<22}{w:>8}{total:>9.2f}{startup:>11.2f}{runs:>9.2f}{n / runs:>9.1f}"
              f"{over:>17.2f}")
    print()
    print("overhead = (run phase x workers - direct) / runs: harness cost per run in worker time")
    for w in range(2, args.workers + 1):
        (t1, r1), (tw, rw) = results[1], results[w]
        print(f"parallel efficiency {w} workers: run phase {r1 / (w * rw):.2f}, "
              f"end to end {t1 / (w * tw):.2f}")
    ceiling = hardware_ceiling(args.workers)
    print(f"hardware ceiling: {args.workers} plain processes running the same loop at once reach "
          f"efficiency {ceiling:.2f} on this machine right now (1.00 = {args.workers} free cores)")
    overhead()


if __name__ == "__main__":
    main()
