"""``agvplan paper --scale``: the colonies on larger MovingAI maps (issue 3 point 4).

Runs IACA-ADPA and IACA-ADPA+ with the SPEC 3 protocol (100 ants, 150 iterations) and a
per-run ``time_limit`` on rows of the scen files of a few maps of
``shared/data/movingai/grid/``, chosen evenly across the buckets, and measures the gap to the
scen's optimal length (octile, no corner cutting: the same move model), the success rate and
the run time against the map size.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from agvplan import metrics
from agvplan.api import load_map, plan
from agvplan.bench.runner import run_experiment
from agvplan.bench.spec import expand_spec
from agvplan.bench.store import Store
from agvplan.grid import GridMap
from agvplan.io import read_scen
from agvplan.protocol import (
    PROTOCOL,
    NoProgress,
    Progress,
    mean,
    pct,
    protocol_params,
    write_csv_atomic,
)

__all__ = [
    "SCALE_ALGORITHMS",
    "SCALE_COLUMNS",
    "SCALE_MAPS",
    "ScaleResults",
    "candidate_dirs",
    "run_scale",
    "scale_report_lines",
    "scale_summary",
    "select_rows",
    "shared_grid_dir",
]

#: (folder, map file) under movingai/grid: two game maps, a city map, one 512x512 map.
SCALE_MAPS = (
    ("dao", "arena.map"),
    ("dao", "den312d.map"),
    ("street", "Berlin_0_256.map"),
    ("bg512", "AR0011SR.map"),
)
SCALE_ALGORITHMS = ("iaca-adpa", "iaca-adpa+")
SCALE_COLUMNS = (
    "map", "width", "height", "free_cells", "row", "bucket", "algorithm", "seed", "status",
    "length", "optimal_length", "gap", "turns", "iterations", "best_iteration", "arrival_rate",
    "runtime_s",
    "time_limit_hit", "path_steps",
)


def candidate_dirs() -> list[Path]:
    """Where the shared MovingAI grid maps are looked for: $AGVPLAN_SHARED_DATA, then ../shared."""
    out = []
    env = os.environ.get("AGVPLAN_SHARED_DATA")
    if env:
        out.append(Path(env) / "movingai" / "grid")
    here = Path(__file__).resolve()
    if len(here.parents) > 4:
        out.append(here.parents[4] / "shared" / "data" / "movingai" / "grid")
    out.append(Path.cwd().parent / "shared" / "data" / "movingai" / "grid")
    return out


def shared_grid_dir() -> Path | None:
    """The first existing folder of :func:`candidate_dirs`, or ``None``."""
    for d in candidate_dirs():
        if d.is_dir():
            return d
    return None


def select_rows(rows: Sequence[Any], k: int) -> list[Any]:
    """``k`` rows spread evenly over the scen, which is sorted by bucket (so across buckets)."""
    rows = sorted(rows, key=lambda r: (r.bucket, r.row))
    if len(rows) <= k:
        return list(rows)
    idx = np.unique(np.round(np.linspace(0, len(rows) - 1, k)).astype(int))
    return [rows[i] for i in idx]


@dataclass(frozen=True)
class ScaleJob:
    """One colony run on one scen row."""

    map_path: str
    row: int
    bucket: int
    start: tuple[int, int]
    goal: tuple[int, int]
    optimal_length: float
    algorithm: str
    seed: int
    time_limit: float


@lru_cache(maxsize=8)
def _grid(path: str) -> GridMap:
    return load_map(path)


def run_scale_job(job: ScaleJob) -> dict[str, Any]:
    """Run one :class:`ScaleJob` and return its ``scale.csv`` row."""
    grid = _grid(job.map_path)
    params = {**protocol_params(job.algorithm), "time_limit": job.time_limit}
    r = plan(grid, job.start, job.goal, job.algorithm, seed=job.seed, **params)
    opt = job.optimal_length
    gap = None if r.length is None or opt <= 0 else r.length / opt - 1.0
    return {
        "map": Path(job.map_path).stem, "width": grid.width, "height": grid.height,
        "free_cells": int(grid.n_free), "row": job.row, "bucket": job.bucket,
        "algorithm": job.algorithm, "seed": job.seed, "status": r.status.value,
        "length": r.length, "optimal_length": opt, "gap": gap, "turns": r.turns,
        "iterations": r.iterations, "best_iteration": r.best_iteration,
        "arrival_rate": mean(r.history.get("arrival_rate", [])),
        "runtime_s": float(r.runtime_s),
        "time_limit_hit": int((r.iterations or 0) < PROTOCOL["iterations"]),
        "path_steps": len(r.path),
    }


@dataclass
class ScaleResults:
    """Rows of ``scale.csv`` and their per-(map, algorithm) summary."""

    rows: list[dict[str, Any]] = field(default_factory=list)
    summary: list[dict[str, Any]] = field(default_factory=list)
    time_limit: float = 0.0
    skipped: list[str] = field(default_factory=list)


def scale_summary(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (map, algorithm): size, success rate, optimal rate, gaps, time-limit hits, run time."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["map"], r["algorithm"]), []).append(r)
    out = []
    for (m, a), grp in groups.items():
        solved = [r for r in grp if r["status"] == "solved"]
        gaps = [r["gap"] for r in solved if r["gap"] is not None]
        opt = [r for r in solved if metrics.is_optimal(r["length"], r["optimal_length"])]
        lim = [r for r in grp if r["time_limit_hit"]]
        out.append({
            "map": m, "algorithm": a, "width": grp[0]["width"], "height": grp[0]["height"],
            "free_cells": grp[0]["free_cells"], "runs": len(grp),
            "success_rate": len(solved) / len(grp), "optimal_rate": len(opt) / len(grp),
            "mean_gap": mean(gaps), "max_gap": max(gaps) if gaps else None,
            "mean_runtime_s": mean(r["runtime_s"] for r in grp),
            "time_limit_hits": len(lim),
            "mean_iterations_when_limited": mean(r["iterations"] for r in lim),
            "mean_arrival_rate": mean(r["arrival_rate"] for r in grp),
            "ms_per_iteration": mean(1000 * r["runtime_s"] / r["iterations"]
                                      for r in grp if r["iterations"]),
        })
    return out


SCALE_SUMMARY_COLUMNS = (
    "map", "algorithm", "width", "height", "free_cells", "runs", "success_rate", "optimal_rate",
    "mean_gap", "max_gap", "mean_runtime_s", "time_limit_hits", "mean_iterations_when_limited",
    "mean_arrival_rate", "ms_per_iteration",
)


def scale_spec(jobs: Sequence[ScaleJob], time_limit: float, algorithms: Sequence[str],
               seed: int) -> dict[str, Any]:
    """The bench spec of the scale study: per map its chosen scen rows, every algorithm on the
    SPEC 3 protocol (``protocol: true``) with ``time_limit``, one seed."""
    rows: dict[str, list[int]] = {}
    for job in jobs:
        rows.setdefault(job.map_path, [])
        if job.row not in rows[job.map_path]:
            rows[job.map_path].append(job.row)
    return {
        "name": "scale",
        "description": "agvplan paper --scale: the colonies on larger MovingAI maps",
        "maps": [{"path": m, "pairs": [{"scen": f"{m}.scen", "rows": r}]}
                 for m, r in rows.items()],
        "connectivity": 8,
        "corner_cutting": False,
        "algorithms": [{"name": a, "protocol": True} for a in algorithms],
        "seeds": [seed],
        "time_limit": time_limit,
    }


def _scale_row(job: ScaleJob, stored: dict[str, Any]) -> dict[str, Any]:
    """The ``scale.csv`` row of ``job`` from its stored bench row (gap against the scen's
    optimal length)."""
    length, opt = stored["length"], job.optimal_length
    history = json.loads(stored["history"]) if stored["history"] else {}
    path = json.loads(stored["path"]) if stored["path"] else []
    return {
        "map": Path(job.map_path).stem, "width": stored["map_width"],
        "height": stored["map_height"], "free_cells": stored["map_free"], "row": job.row,
        "bucket": job.bucket, "algorithm": job.algorithm, "seed": job.seed,
        "status": stored["status"], "length": length, "optimal_length": opt,
        "gap": None if length is None or opt <= 0 else length / opt - 1.0,
        "turns": stored["turns"], "iterations": stored["iterations"],
        "best_iteration": stored["best_iteration"],
        "arrival_rate": mean(history.get("arrival_rate", [])),
        "runtime_s": float(stored["runtime_s"] or 0.0),
        "time_limit_hit": int((stored["iterations"] or 0) < PROTOCOL["iterations"]),
        "path_steps": len(path),
    }


def _advance(advance: Callable[[], None], n: int) -> None:
    for _ in range(n):
        advance()


def run_scale(
    out: Path, data_dir: Path, maps: Sequence[tuple[str, str]] = SCALE_MAPS,
    rows_per_map: int = 20, time_limit: float = 2.0, workers: int = 1,
    progress: Progress | None = None, algorithms: Sequence[str] = SCALE_ALGORITHMS, seed: int = 0,
) -> ScaleResults:
    """Run the scale experiment through ``bench/`` (spec -> runner -> store in
    ``OUT/scale/results.sqlite``, so an interrupted study resumes) and export ``scale.csv`` and
    ``scale_summary.csv`` from the stored rows."""
    progress = progress or NoProgress()
    res = ScaleResults(time_limit=time_limit)
    jobs: list[ScaleJob] = []
    for folder, name in maps:
        map_path, scen_path = data_dir / folder / name, data_dir / folder / (name + ".scen")
        if not map_path.is_file() or not scen_path.is_file():
            res.skipped.append(f"{folder}/{name} (map or scen file missing)")
            continue
        for row in select_rows(read_scen(scen_path), rows_per_map):
            for a in algorithms:
                jobs.append(ScaleJob(str(map_path), row.row, row.bucket, tuple(row.start),
                                     tuple(row.goal), float(row.optimal_length), a, seed,
                                     time_limit))
    exp = expand_spec(scale_spec(jobs, time_limit, algorithms, seed), Path(out))
    advance = progress.task("scale", len(exp.runs))
    store_dir = Path(out) / "scale"
    run_experiment(exp, store_dir, workers=0 if workers <= 1 else workers, progress=False,
                   on_batch=lambda n: _advance(advance, n))
    with Store(store_dir, create=False) as store:
        by_run = {}
        wanted = {r.key: r for r in exp.runs}
        for stored in store.rows():
            run = wanted.get(stored["key"])
            if run is not None:
                source = exp.maps[run.map_index].source
                by_run[(source, run.start, run.goal, run.algorithm)] = stored
    res.rows = [_scale_row(j, by_run[(j.map_path, j.start, j.goal, j.algorithm)]) for j in jobs]
    write_csv_atomic(Path(out) / "scale.csv", SCALE_COLUMNS, res.rows)
    res.summary = scale_summary(res.rows)
    write_csv_atomic(Path(out) / "scale_summary.csv", SCALE_SUMMARY_COLUMNS, res.summary)
    return res


def _map_facts(res: ScaleResults, algorithm: str, s: dict[str, Any]) -> list[str]:
    """Measured facts behind a map's numbers: failures, time-limit hits, stagnation, distance."""
    rows = [r for r in res.rows if r["algorithm"] == algorithm and r["map"] == s["map"]]
    failed = [r for r in rows if r["status"] != "solved"]
    limited = [r for r in rows if r["time_limit_hit"]]
    solved = [r for r in rows if r["status"] == "solved" and r["gap"] is not None]
    parts = []
    if failed:
        arrival = mean(r["arrival_rate"] for r in failed)
        its = mean(r["iterations"] for r in failed)
        text = (f"The {len(failed)} unsolved rows have scen optima from "
                f"{min(r['optimal_length'] for r in failed):.0f} to "
                f"{max(r['optimal_length'] for r in failed):.0f} (the map's rows go up to "
                f"{max(r['optimal_length'] for r in rows):.0f}); "
                f"{sum(r['time_limit_hit'] for r in failed)} of them ran into the "
                f"{res.time_limit:g} s limit")
        if arrival is not None and its is not None:
            text += (f" after {its:.0f} iterations with a mean ant arrival rate of "
                     f"{pct(arrival, 1)}")
            if arrival < 0.01:
                text += (": almost no ant ever reached the goal, most likely because over "
                         "distances this long the ants' walk, guided only by the distance to "
                         "the goal, ends in dead ends or loops before it arrives, so there is "
                         "no pheromone trail to reinforce")
        parts.append(text + ".")
    if limited:
        ms = mean(1000 * r["runtime_s"] / r["iterations"] for r in limited if r["iterations"])
        parts.append(
            f"{len(limited)} of {len(rows)} runs hit the time limit after "
            f"{mean(r['iterations'] for r in limited):.0f} of {PROTOCOL['iterations']} "
            f"iterations on average ({ms:.0f} ms per iteration of {PROTOCOL['ants']} ants there): "
            "every ant walks a whole start-goal path, so an iteration costs time in proportion to "
            "ants x path length, and a longer --scale-time-limit buys more iterations.")
    if solved and s["mean_gap"] is not None and s["mean_gap"] > 0.01:
        conv = mean(r["best_iteration"] for r in solved)
        its = mean(r["iterations"] for r in solved)
        if conv is not None and its is not None:
            parts.append(
                f"The solved runs last improved their best path at iteration {conv:.0f} on "
                f"average out of {its:.0f} run: the colony stagnates on a long detour "
                "(premature convergence) rather than running out of iterations.")
    if len(solved) > 1:
        far = sorted(solved, key=lambda r: r["optimal_length"])
        near, half = far[: len(far) // 2], far[len(far) // 2:]
        g_near, g_far = mean(r["gap"] for r in near), mean(r["gap"] for r in half)
        if g_near is not None and g_far is not None:
            parts.append(f"Gap on the shorter half of the solved rows {pct(g_near, 2)}, on the "
                         f"longer half {pct(g_far, 2)}.")
    return parts


def _breakdown(res: ScaleResults, algorithm: str) -> str:
    summ = sorted((s for s in res.summary if s["algorithm"] == algorithm),
                  key=lambda s: s["free_cells"])
    if not summ:
        return f"{algorithm}: no runs."
    good = [s for s in summ if s["success_rate"] == 1.0 and (s["mean_gap"] or 0) <= 0.01]
    bad = [s for s in summ if s not in good]
    if not bad:
        return (f"{algorithm}: no breakdown up to {summ[-1]['map']} ({summ[-1]['free_cells']} free "
                f"cells): every row solved, mean gap at most 1 % (largest mean gap "
                f"{pct(max(s['mean_gap'] or 0 for s in summ), 2)}).")
    parts = []
    for i, name in enumerate(dict.fromkeys([bad[0]["map"], summ[-1]["map"]])):
        s = next(x for x in summ if x["map"] == name)
        lead = (f"{algorithm} first breaks down on" if i == 0 else "On the largest map,")
        parts.append(
            f"{lead} {s['map']} ({s['width']}x{s['height']}, {s['free_cells']} free cells): "
            f"{pct(s['success_rate'])} of rows solved, {pct(s['optimal_rate'])} optimal, mean "
            f"gap of the solved rows {pct(s['mean_gap'], 2)} (max {pct(s['max_gap'], 1)})"
            + (f"; {good[-1]['map']} was still fine" if i == 0 and good
               and good[-1]["free_cells"] < s["free_cells"] else "") + ".")
        parts += _map_facts(res, algorithm, s)
    return " ".join(parts)


def scale_report_lines(res: ScaleResults) -> list[str]:
    """The report section: a table per (map, algorithm) and a plain-words breakdown analysis."""
    lines = [
        f"{len(res.rows)} runs (100 ants, 150 iterations, seed 0, time limit {res.time_limit:g} s per run); "
        "gap against the scen's optimal length (octile, no corner cutting).",
        "",
        "| map | size | free cells | algorithm | solved | optimal | mean gap | max gap | "
        "time-limit hits | mean time |",
        "|" + "---|" * 10,
    ]
    for s in sorted(res.summary, key=lambda s: (s["free_cells"], s["algorithm"])):
        lines.append(
            f"| {s['map']} | {s['width']}x{s['height']} | {s['free_cells']} | {s['algorithm']} | "
            f"{pct(s['success_rate'])} | {pct(s['optimal_rate'])} | {pct(s['mean_gap'], 2)} | "
            f"{pct(s['max_gap'], 2)} | {s['time_limit_hits']}/{s['runs']} | "
            f"{1000 * (s['mean_runtime_s'] or math.nan):.0f} ms |"
        )
    lines.append("")
    algs = list(dict.fromkeys(s["algorithm"] for s in res.summary))
    lines += [f"- {_breakdown(res, a)}" for a in algs]
    if res.skipped:
        lines.append(f"- Skipped: {', '.join(res.skipped)}.")
    return lines
