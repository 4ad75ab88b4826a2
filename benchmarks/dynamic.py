"""Benchmark of the scroll window + PSO local planner (issue 4) and its protective field (issue 12).

Runs ``--count`` generated scenarios (SPEC 7.5 generator, kind ``random`` by default; the walker
kinds ``turning`` and ``corners`` of :mod:`agvplan.dynamic.walkers`, or ``walkers`` for half of
each) and reports
* the median decision time per step without any planner running, with PSO local planning, and
  with a global re-plan (targets: < 1 ms and < 10 ms),
* the collision-free rate, the arrival rate and the extra length over the global path; collisions
  with an obstacle that appeared on the AGV's cell (absent one step before: no sensor-based
  planner can avoid them) are counted apart,
* with ``--compare``: every scenario also without the protective field (``safety_field: false``,
  the paper's literal window) and through the exact space-time oracle of
  ``tests/dynamic_oracle.py`` (full knowledge of the obstacles' future): the share of avoidable
  scenarios (the oracle finds a collision-free arrival within T_max) that end collision-free and
  arrived, with and without the field, and the extra steps of the field against the window
  without it and against the oracle's fewest steps.

    python benchmarks/dynamic.py --count 1000                          # the issue-4 run
    python benchmarks/dynamic.py --kind walkers --count 2000 --compare  # the issue-12 run
    python benchmarks/dynamic.py --count 20 --kind side                 # a quick smoke run

Optionally writes the summary as JSON (``--out``). Not run in CI.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import agvplan
from agvplan.dynamic.generate import ALL_KINDS, generate_scenarios
from agvplan.dynamic.safety import appeared_on_agv
from agvplan.dynamic.scenario import parse_scenario
from agvplan.dynamic.simulate import SimResult

#: ``--kind walkers``: half ``turning``, half ``corners`` scenarios.
WALKERS = ("turning", "corners")


def _q(v: list[float], q: float) -> float | None:
    if not v:
        return None
    s = sorted(v)
    return s[min(len(s) - 1, int(q * len(s)))]


def _stats(v: list[float]) -> dict[str, float | None]:
    return {"n": len(v), "mean": statistics.fmean(v) if v else None,
            "median": statistics.median(v) if v else None, "max": max(v) if v else None}


def _oracle():
    """The independent space-time oracle of the test suite (tests/dynamic_oracle.py)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    return importlib.import_module("dynamic_oracle")


def _scenarios(args, grid) -> list[dict[str, Any]]:
    kinds = WALKERS if args.kind == "walkers" else (args.kind,)
    params = {"ants": args.ants, "iterations": args.iterations}
    docs: list[dict[str, Any]] = []
    for i, kind in enumerate(kinds):
        n = args.count // len(kinds) + (i < args.count % len(kinds))
        docs += generate_scenarios(kind, grid, n, map_ref={"builtin": args.map},
                                   seed=args.seed + i, algorithm=args.planner,
                                   planner_params=params if args.planner != "astar" else None)
    return docs


def _run(doc: dict[str, Any], field: bool) -> SimResult:
    doc["window"]["safety_field"] = field
    return parse_scenario(doc, doc["name"]).run()


def unforeseeable_collisions(res: SimResult) -> int:
    """Collisions with an obstacle that appeared (absent one step before, or there from step
    0) on the AGV's cell: no planner can see it coming, so they are reported apart
    (:func:`agvplan.dynamic.safety.appeared_on_agv`)."""
    return len(appeared_on_agv(res.collision_log, res.obstacles))


def _clean(res: SimResult) -> bool:
    """Arrived without a collision of the AGV's own (appeared obstacles apart)."""
    return res.reached and res.collisions == unforeseeable_collisions(res)


def _compare(grid, docs, on: list[SimResult], off: list[SimResult]) -> dict[str, Any]:
    """Field on against field off and against the oracle's fewest steps (``--compare``)."""
    oracle = _oracle()
    avoidable = ok_on = ok_off = strict_on = 0
    vs_off: list[float] = []
    vs_opt: list[float] = []
    off_vs_opt: list[float] = []
    failed: list[str] = []
    for doc, a, b in zip(docs, on, off, strict=True):
        T = a.scenario["max_steps"]
        tracks = [oracle.obstacle_positions(grid.blocked, o, T) for o in doc["obstacles"]]
        opt = oracle.earliest_arrival(grid.blocked, doc["agv"]["start"], doc["agv"]["goal"],
                                      tracks, T, eight=grid.connectivity == 8,
                                      corner_cutting=grid.corner_cutting)
        if opt is None:
            continue
        avoidable += 1
        strict_on += a.reached and a.collisions == 0
        ok_on += _clean(a)
        ok_off += _clean(b)
        if not _clean(a):
            failed.append(doc["name"])
        if _clean(b):
            off_vs_opt.append(b.steps - opt)
        if _clean(a):
            vs_opt.append(a.steps - opt)
            if _clean(b):
                vs_off.append(a.steps - b.steps)
    n = max(1, avoidable)
    return {"avoidable": avoidable, "clean_rate_field": ok_on / n,
            "clean_rate_no_field": ok_off / n, "strict_rate_field": strict_on / n,
            "extra_steps_vs_no_field": _stats(vs_off),
            "extra_steps_vs_oracle": _stats(vs_opt),
            "extra_steps_no_field_vs_oracle": _stats(off_vs_opt), "failed_with_field": failed}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=1000, help="number of scenarios (1000)")
    ap.add_argument("--kind", choices=(*ALL_KINDS, "walkers"), default="random")
    ap.add_argument("--map", default="classic", help="built-in map name")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--planner", choices=("iaca-adpa", "astar"), default="iaca-adpa",
                    help="global planner of P (and of the re-plans)")
    ap.add_argument("--ants", type=int, default=30, help="colony size of the global planner")
    ap.add_argument("--iterations", type=int, default=30, help="colony iterations")
    ap.add_argument("--replan", choices=("planner", "astar"), default="planner")
    ap.add_argument("--no-field", action="store_true",
                    help="run without the protective field (the paper's literal window)")
    ap.add_argument("--compare", action="store_true",
                    help="also run without the field and through the exact oracle")
    ap.add_argument("--out", type=Path, default=None, help="write the summary JSON here")
    args = ap.parse_args(argv)
    if args.count < 1:
        ap.error("--count must be >= 1")

    grid = agvplan.builtin_map(args.map)
    t0 = time.perf_counter()
    docs = _scenarios(args, grid)
    t_gen = time.perf_counter() - t0
    times: dict[str, list[float]] = {"plain": [], "pso": [], "global": []}
    t0 = time.perf_counter()
    runs, runs_off = [], []
    for doc in docs:
        doc["planner"]["replan"] = args.replan
        res = _run(doc, not args.no_field)
        runs.append(res)
        for k, v in res.decision_s.items():
            times[k].extend(v)
        if args.compare:
            runs_off.append(_run(doc, False))
    t_sim = time.perf_counter() - t0
    n = len(docs)
    appeared = sum(unforeseeable_collisions(r) > 0 for r in runs)
    extra = [r.metrics["extra_length"] for r in runs
             if r.reached and r.metrics.get("extra_length") is not None]
    summary: dict[str, Any] = {
        "benchmark": "dynamic", "kind": args.kind, "map": args.map, "scenarios": n,
        "seed": args.seed, "replan": args.replan, "safety_field": not args.no_field,
        "planner": {"algorithm": args.planner, "ants": args.ants, "iterations": args.iterations},
        "steps": sum(r.steps for r in runs),
        "decision_ms": {k: {"n": len(v), "median": 1e3 * statistics.median(v) if v else None,
                            "p95": 1e3 * _q(v, 0.95) if v else None}
                        for k, v in times.items()},
        "collision_free_rate": sum(r.collisions == 0 for r in runs) / n,
        "collision_free_rate_appeared_apart": sum(
            r.collisions == unforeseeable_collisions(r) for r in runs) / n,
        "scenarios_with_appeared_obstacle": appeared,
        "reached_rate": sum(r.reached for r in runs) / n,
        "extra_length": _stats(extra),
        "field_events": {k: sum(r.metrics.get(k, 0) for r in runs)
                         for k in ("field_waits", "field_steps")},
        "generate_s": t_gen, "simulate_s": t_sim,
        "host": platform.node(), "python": platform.python_version(),
        "agvplan": agvplan.__version__,
    }
    if args.compare:
        t0 = time.perf_counter()
        summary["compare"] = _compare(grid, docs, runs, runs_off)
        summary["oracle_s"] = time.perf_counter() - t0
    _print(summary)
    if args.out is not None:
        text = json.dumps(summary, indent=1)
        fd, tmp = tempfile.mkstemp(dir=args.out.parent or ".", suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            fh.write(text + "\n")
        os.replace(tmp, args.out)
    return 0


def _print(summary: dict[str, Any]) -> None:
    dm = summary["decision_ms"]

    def f(x):
        return "-" if x is None else f"{x:.3f}"

    print(f"{summary['scenarios']} {summary['kind']} scenarios on {summary['map']} "
          f"(protective field {'on' if summary['safety_field'] else 'off'}): "
          f"{summary['steps']} steps in {summary['simulate_s']:.1f} s "
          f"(generation {summary['generate_s']:.1f} s)")
    print(f"median decision time per step: plain {f(dm['plain']['median'])} ms "
          f"(n={dm['plain']['n']}, target < 1 ms), with PSO {f(dm['pso']['median'])} ms "
          f"(n={dm['pso']['n']}, target < 10 ms), with a global re-plan "
          f"{f(dm['global']['median'])} ms (n={dm['global']['n']})")
    ex = summary["extra_length"]
    print(f"collision-free {summary['collision_free_rate']:.1%} "
          f"({summary['collision_free_rate_appeared_apart']:.1%} with the "
          f"{summary['scenarios_with_appeared_obstacle']} scenarios where an obstacle appeared "
          f"on the AGV apart), reached {summary['reached_rate']:.1%}, extra length mean "
          f"{f(ex['mean'])} median {f(ex['median'])}; field waits "
          f"{summary['field_events']['field_waits']}, field steps "
          f"{summary['field_events']['field_steps']}")
    c = summary.get("compare")
    if c:
        vo, vp = c["extra_steps_vs_no_field"], c["extra_steps_vs_oracle"]
        print(f"avoidable (oracle): {c['avoidable']}; collision-free and arrived: with the field "
              f"{c['clean_rate_field']:.2%}, without {c['clean_rate_no_field']:.2%}")
        print(f"extra steps of the field: vs the window without it mean {f(vo['mean'])} "
              f"median {f(vo['median'])} max {f(vo['max'])} (n={vo['n']}); vs the oracle's "
              f"fewest steps mean {f(vp['mean'])} median {f(vp['median'])} max {f(vp['max'])} "
              f"(n={vp['n']}); the window without the field vs the oracle mean "
              f"{f(c['extra_steps_no_field_vs_oracle']['mean'])} (when it arrives cleanly)")
        if c["failed_with_field"]:
            print(f"failed with the field: {', '.join(c['failed_with_field'][:20])}")


if __name__ == "__main__":
    sys.exit(main())
