"""Fleet benchmark (issues 5 and 11): agvplan's default fleet planner next to LaCAM3.

Default table (issue 11): ``agvplan fleet MAP --scen SCEN --agents N --time-limit 10`` (the
default method, auto) and LaCAM3 (``/tmp/lacam3-anchor/main``, or ``$LACAM3``) with the same
10 s budget, in one run, on random-32-32-10/400, warehouse-10-20-10-2-1/1000, room-32-32-4/50,
maze-32-32-2/60, den312d/200, random-32-32-20/200 and random-32-32-10/50: solved, sum of costs
over its lower bound, time to the first solution, conflicts (re-checked), peak memory (the
child's peak resident set, MB).

    python benchmarks/fleet.py                 # issue 11 table, 10 s each
    python benchmarks/fleet.py --quick         # two small instances
    python benchmarks/fleet.py --prioritized   # the issue 5 table below

Issue 5 table (``--prioritized``): success, sum of costs over its lower bound, makespan,
planning time.

Instances: ``random-32-32-10-random-1`` with 50 agents and ``warehouse-10-20-10-2-1-random-1``
with 100 and 200 agents (first N scen rows, 4-connected, MAPF convention). Configurations:

* ``sipp`` — prioritized SIPP with the SPEC 8.3 defaults (release then longest first, starts
  reserved until planned);
* ``sipp-short`` — prioritized SIPP, shortest first, starts not reserved;
* ``itw`` — ITW with ``iaca-adpa+`` routes (10 ants x 10 iterations), SIPP re-routing,
  shortest first, starts not reserved (A* is never the fleet's planner, only the lower bound).

Every schedule is re-checked for node / swap / crossing conflicts. ``pymapf`` (prioritized,
LaCAM) runs in the same table where it is installed. Targets: all solved with zero conflicts; at
50 agents the sum of costs within 10 % of the lower bound in under 0.2 s; 200 agents on the
warehouse in under 5 s.

"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

from agvplan.fleet import find_conflicts, load_scen_instance, plan_fleet

DATA = Path(os.environ.get("AGVPLAN_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared"
                           / "data")) / "movingai" / "mapf"

INSTANCES = [("random-32-32-10", 50), ("warehouse-10-20-10-2-1", 100),
             ("warehouse-10-20-10-2-1", 200)]
CONFIGS = {
    "sipp": {"method": "sipp"},
    "sipp-short": {"method": "sipp", "order": "shortest", "reserve_starts": False},
    "itw": {"method": "itw", "planner": "iaca-adpa+", "planner_params": {"ants": 10,
            "iterations": 10}, "reroute": "sipp", "order": "shortest", "reserve_starts": False},
    "auto": {"method": "auto"},
}


def run_one(name: str, n: int, config: str, repeats: int) -> dict:
    inst_args = (DATA / name / f"{name}.map", DATA / name / f"{name}-random-1.scen", n)
    best = None
    for _ in range(repeats):
        inst = load_scen_instance(*inst_args)
        t0 = time.perf_counter()
        r = plan_fleet(inst, **CONFIGS[config])
        wall = time.perf_counter() - t0
        best = wall if best is None else min(best, wall)
    m = r.metrics()
    conflicts = sum(find_conflicts(r.paths()).values())
    return {
        "instance": f"{name}-random-1", "agents": n, "config": config,
        "solved": m["solved"], "n_solved": m["n_solved"], "conflicts": conflicts,
        "soc": m["sum_of_costs"], "soc_lb": m["sum_of_costs_lower_bound"],
        "soc_over_lb": round(m["sum_of_costs"] / m["sum_of_costs_lower_bound"], 4),
        "makespan": m["makespan"], "time_s": round(best, 4),
    }


PYMAPF_SOLVERS = {"pymapf-prioritized": ("prioritized", {}),
                  "pymapf-lacam": ("lacam", {"time_limit": 30.0, "seed": 0})}


def pymapf_rows(instances, repeats: int) -> list[dict]:
    """The same instances solved by ``pymapf`` (prioritized planning, LaCAM), where installed.

    pymapf's cells are ``(row, col)``; its paths are converted to ``(x, y)`` and re-checked by
    agvplan's conflict finder, and the lower bound is agvplan's (sum of 4-connected optima)."""
    try:
        import pymapf
    except ImportError:
        print("pymapf is not installed: no pymapf rows", file=sys.stderr)
        return []
    rows = []
    for name, n in instances:
        inst = load_scen_instance(DATA / name / f"{name}.map", DATA / name / f"{name}-random-1.scen", n)
        lb = plan_fleet(inst, "independent").metrics()["sum_of_costs_lower_bound"]
        grid = pymapf.GridMap(inst.grid.blocked.astype(int).tolist())
        agents = [pymapf.Agent(str(a.id), (a.start[1], a.start[0]), (a.goal[1], a.goal[0]))
                  for a in inst.agents]
        problem = pymapf.MAPFProblem(grid, agents)
        for label, (solver, kwargs) in PYMAPF_SOLVERS.items():
            best, sol, error = None, None, ""
            for _ in range(repeats):
                t0 = time.perf_counter()
                try:
                    sol = pymapf.solve(problem, solver, **kwargs)
                except Exception as exc:  # a peer's failure is a row, not a crash
                    sol, error = None, f"{type(exc).__name__}: {exc}"[:60]
                wall = time.perf_counter() - t0
                best = wall if best is None else min(best, wall)
            paths = [] if sol is None else [[(c[1], c[0]) for c in sol.paths.get(str(a.id), [])]
                                            for a in inst.agents]
            solved = sol is not None and all(paths)
            soc = sum(len(p) - 1 for p in paths) if solved else None
            conflicts = sum(find_conflicts(paths).values()) if solved else None
            row = {"instance": f"{name}-random-1", "agents": n, "config": label,
                   "solved": solved, "n_solved": sum(1 for p in paths if p), "conflicts": conflicts,
                   "soc": soc, "soc_lb": lb,
                   "soc_over_lb": round(soc / lb, 4) if soc else None,
                   "makespan": max(len(p) - 1 for p in paths) if solved else None,
                   "time_s": round(best, 4), "error": error}
            rows.append(row)
            print(f"{row['instance']:34} {n:>4} {label:18} {row['n_solved']:>3}/{n:<3} "
                  f"{conflicts!s:>5} {soc!s:>6} {lb:>6} {row['soc_over_lb']!s:>7} "
                  f"{row['makespan']!s:>5} {best:>8.3f} {error}", flush=True)
    return rows


LACAM3 = Path(os.environ.get("LACAM3", "/tmp/lacam3-anchor/main"))
#: The issue 11 instances: (map, agents), first N rows of <map>-random-1.scen, 4-connected.
COMPLETE = [("random-32-32-10", 400), ("warehouse-10-20-10-2-1", 1000), ("room-32-32-4", 50),
            ("maze-32-32-2", 60), ("den312d", 200), ("random-32-32-20", 200),
            ("random-32-32-10", 50)]


_WRAP = ("import resource, subprocess, sys; subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL,"
         " stderr=subprocess.DEVNULL); print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")


def _child(argv: list[str], timeout: float) -> tuple[float, int]:
    """Run ``argv`` in a wrapper process: (wall seconds, the child's peak resident MB)."""
    import subprocess

    t0 = time.perf_counter()
    try:
        out = subprocess.run([sys.executable, "-c", _WRAP, *argv], capture_output=True,
                             text=True, timeout=timeout).stdout
    except subprocess.TimeoutExpired:
        out = ""
    wall = time.perf_counter() - t0
    lines = out.strip().splitlines()
    return wall, int(lines[-1]) // 1024 if lines else -1


def agvplan_row(name: str, n: int, budget: float, tmp: Path) -> dict:
    """The default ``agvplan fleet MAP --scen SCEN --agents N`` with ``--time-limit``."""
    out = tmp / f"{name}-{n}.json"
    exe = Path(sys.executable).with_name("agvplan")
    argv = [str(exe) if exe.exists() else "agvplan", "fleet", str(DATA / name / f"{name}.map"),
            "--scen", str(DATA / name / f"{name}-random-1.scen"), "--agents", str(n),
            "--time-limit", str(budget), "--json", str(out)]
    wall, peak = _child(argv, budget * 3 + 120)
    row = {"instance": f"{name}-random-1", "agents": n, "solver": "agvplan",
           "wall_s": round(wall, 2), "peak_mb": peak}
    if not out.exists():
        return {**row, "solved": False}
    d = json.loads(out.read_text())
    m = d["metrics"]
    paths = [[tuple(c) for c in a["path"]] for a in d["agents"]]
    lb = m["sum_of_costs_lower_bound"]
    at01 = [s for t, s in m.get("refinement", []) if t <= 0.1]
    return {**row, "solved": m["solved"], "soc": m["sum_of_costs"], "soc_lb": lb,
            "soc_over_lb": round(m["sum_of_costs"] / lb, 4),
            "conflicts": sum(find_conflicts(paths).values()) if m["solved"] else None,
            "first_s": m.get("first_solution_s"), "method_used": m.get("method_used"),
            "soc_over_lb_at_0.1s": round(min(at01) / lb, 4) if at01 else None}


def lacam3_row(name: str, n: int, budget: float, tmp: Path) -> dict:
    """LaCAM3 (``main -m MAP -i SCEN -N n -t T -v 1``), read from its result file."""
    out = tmp / f"lacam3-{name}-{n}.txt"
    argv = [str(LACAM3), "-m", str(DATA / name / f"{name}.map"), "-i",
            str(DATA / name / f"{name}-random-1.scen"), "-N", str(n), "-t", str(int(budget)),
            "-v", "1", "-o", str(out)]
    wall, peak = _child(argv, budget * 3 + 60)
    row: dict = {"instance": f"{name}-random-1", "agents": n, "solver": "lacam3",
                 "wall_s": round(wall, 2), "peak_mb": peak}
    if not out.exists():
        return {**row, "solved": False}
    kv = dict(line.split("=", 1) for line in out.read_text().splitlines() if "=" in line)
    solved = kv.get("solved") == "1"
    row["solved"] = solved
    if solved:
        soc, lb = int(kv["soc"]), int(kv["soc_lb"])
        row.update(soc=soc, soc_lb=lb, soc_over_lb=round(soc / lb, 4),
                   first_s=int(kv["comp_time_initial_solution"]) / 1000)
    return row


def complete_table(budget: float, quick: bool) -> list[dict]:
    """agvplan's default and LaCAM3 side by side, the same budget, in one run."""
    import tempfile

    rows = []
    instances = COMPLETE[2:4] if quick else COMPLETE
    print(f"{'instance':34} {'N':>5} {'solver':8} {'solved':>6} {'soc':>7} {'soc/lb':>7} "
          f"{'first s':>8} {'confl':>5} {'MB':>6}")
    with tempfile.TemporaryDirectory() as tmp:
        for name, n in instances:
            for fn in ((agvplan_row, lacam3_row) if LACAM3.exists() else (agvplan_row,)):
                row = fn(name, n, budget, Path(tmp))
                rows.append(row)
                print(f"{row['instance']:34} {n:>5} {row['solver']:8} {row['solved']!s:>6} "
                      f"{row.get('soc')!s:>7} {row.get('soc_over_lb')!s:>7} "
                      f"{row.get('first_s')!s:>8} {row.get('conflicts')!s:>5} "
                      f"{row.get('peak_mb')!s:>6}", flush=True)
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two small instances, one repeat")
    ap.add_argument("--budget", type=float, default=10.0, help="seconds per run (both solvers)")
    ap.add_argument("--prioritized", action="store_true",
                    help="the issue 5 table of prioritized configurations instead")
    ap.add_argument("--repeats", type=int, default=3, help="best-of repeats (--prioritized)")
    ap.add_argument("--json", type=Path, help="also write the rows as JSON")
    args = ap.parse_args(argv)
    if not DATA.is_dir():
        print(f"shared MAPF data not found at {DATA}", file=sys.stderr)
        return 2
    if not args.prioritized:
        rows = complete_table(args.budget, args.quick)
    else:
        rows = prioritized_table(args.quick, args.repeats)
    if args.json:
        meta = {"host": platform.node(), "python": platform.python_version(),
                "budget_s": args.budget}
        args.json.write_text(json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
    return 0


def prioritized_table(quick: bool, repeats: int) -> list[dict]:
    """The issue 5 configurations (prioritized SIPP, ITW) and pymapf where installed."""
    instances = INSTANCES[:1] if quick else INSTANCES
    repeats = 1 if quick else repeats
    plan_fleet(load_scen_instance(DATA / "random-32-32-10" / "random-32-32-10.map",
                                  DATA / "random-32-32-10" / "random-32-32-10-random-1.scen", 5),
               "sipp")  # warm-up: compile the kernels outside the timings
    rows = []
    print(f"{'instance':34} {'N':>4} {'config':11} {'solved':>7} {'confl':>5} {'soc':>6} "
          f"{'lb':>6} {'soc/lb':>7} {'mksp':>5} {'time s':>8}")
    for name, n in instances:
        for config in CONFIGS:
            row = run_one(name, n, config, repeats)
            rows.append(row)
            print(f"{row['instance']:34} {n:>4} {config:11} {row['n_solved']:>3}/{n:<3} "
                  f"{row['conflicts']:>5} {row['soc']:>6} {row['soc_lb']:>6} "
                  f"{row['soc_over_lb']:>7.3f} {row['makespan']:>5} {row['time_s']:>8.3f}",
                  flush=True)
    rows += pymapf_rows(instances, repeats)
    return rows


if __name__ == "__main__":
    raise SystemExit(main())
