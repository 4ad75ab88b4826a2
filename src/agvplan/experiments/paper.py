"""The paper's section 6 in one call: protocol runs, summary, claims, ablation (issue 3, SPEC 3, 9).

:func:`run_paper` runs every (map, algorithm, seed) of the SPEC 3 protocol (K = 100 ants,
I_N(max) = 150 iterations, Q = 1, Theta = 10, paper start (1,19) and goal (19,1), 8-connected
without corner cutting, seeds 0..R-1), writes ``results.csv`` row by row, then ``summary.csv``;
the ablation of issue 3 point 3 goes to ``ablation.csv`` / ``ablation_summary.csv``.
:func:`write_report` turns the numbers into ``report.md``. Figures live in
:mod:`agvplan.viz.paper` (the core never imports viz); the CLI calls both.

Every run is independent and seeded, so the results do not depend on the worker count.
"""

from __future__ import annotations

import json
import math
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from agvplan import metrics
from agvplan.api import PAPER_GOAL, PAPER_START, builtin_map, builtin_maps, plan
from agvplan.bench.runner import run_experiment
from agvplan.bench.spec import (
    Experiment,
    code_version,
    expand_spec,
    map_hash,
    resolved_params,
    run_key,
)
from agvplan.bench.store import Store
from agvplan.errors import InputError
from agvplan.experiments import scale
from agvplan.grid import GridMap
from agvplan.io.atomic import atomic_write_text as write_text_atomic
from agvplan.planners.astar import astar
from agvplan.planners.base import get_planner
from agvplan.protocol import (
    PROTOCOL,
    NoProgress,
    Progress,
    execute,
    mean,
    pct,
    protocol_params,
    write_csv_atomic,
)

if TYPE_CHECKING:
    from agvplan.dynamic.simulate import SimResult

__all__ = [
    "ALGORITHMS",
    "QUICK_MAPS",
    "RESULT_COLUMNS",
    "SUMMARY_COLUMNS",
    "PaperConfig",
    "PaperResults",
    "Run",
    "Variant",
    "ablation_variants",
    "best_row",
    "claims",
    "execute",
    "paper_problem",
    "protocol_params",
    "run_paper",
    "summarize",
    "write_report",
]

#: The paper's algorithms plus the improved colony (issue 3 point 1).
ALGORITHMS = ("taca", "taca-classic", "iaca", "iaca-adpa", "iaca-adpa+")
PROPOSED = "iaca-adpa"
IMPROVED = "iaca-adpa+"
#: The paper's baselines (Sect. 6): TACA (Ref. 25) and IACA (Ref. 26).
BASELINES = ("taca", "iaca")
QUICK_MAPS = ("classic", "concave_trap")
CONVERGENCE_MAP = "concave_trap"  # Fig. 5: the concave-type obstacle
COMPARISON_MAP = "classic"  # Fig. 6
ABLATION_MAPS = ("classic", "concave_trap")
#: SPEC 3 protocol values; each is passed to the planners that accept it.
#: Issue 3 point 2 targets for the improved colony.
TARGET_HIT, TARGET_GAP, TARGET_RUNTIME_S = 0.95, 0.005, 0.030

RESULT_COLUMNS = (
    "map", "algorithm", "seed", "status", "length", "optimal_length", "gap", "turns",
    "turning_angle", "best_iteration", "stable_iteration", "arrival_rate", "runtime_s", "path",
)
ABLATION_COLUMNS = ("variant",) + RESULT_COLUMNS
STAT_COLUMNS = (
    "runs", "solved", "best_length", "mean_length", "std_length", "median_length",
    "optimal_length", "optimal_hit_rate", "mean_gap", "mean_turns", "mean_convergence_iteration",
    "mean_arrival_rate", "mean_runtime_s",
)
SUMMARY_COLUMNS = ("map", "algorithm") + STAT_COLUMNS
ABLATION_SUMMARY_COLUMNS = ("map", "variant", "algorithm") + STAT_COLUMNS

# --------------------------------------------------------------------------------- configuration
@dataclass(frozen=True)
class PaperConfig:
    """What ``agvplan paper`` runs (issue 3 point 1).

    ``quick`` means 3 runs on classic and concave_trap, ablation with 3 runs on classic.
    """

    out: Path = Path("agvplan-paper")
    runs: int = 20
    maps: tuple[str, ...] = ()
    algorithms: tuple[str, ...] = ALGORITHMS
    quick: bool = False
    ablation: bool = True
    scale: bool = False
    workers: int = 1
    scale_time_limit: float = 2.0
    scale_rows: int = 20

    @classmethod
    def make(
        cls,
        out: Path | str = "agvplan-paper",
        runs: int | None = None,
        maps: Sequence[str] | str | None = None,
        quick: bool = False,
        **kw: Any,
    ) -> PaperConfig:
        """Validated config: ``maps`` may be a comma-separated string; defaults follow ``quick``."""
        known = builtin_maps()
        if isinstance(maps, str):
            maps = [m.strip() for m in maps.split(",") if m.strip()]
            if not maps:
                raise InputError(f"maps names no map; known: {', '.join(known)}")
        if maps is None or len(maps) == 0:
            maps = QUICK_MAPS if quick else tuple(known)
        bad = [m for m in maps if m not in known]
        if bad:
            raise InputError(f"unknown map {bad[0]!r} in maps; known: {', '.join(known)}")
        if runs is None:
            runs = 3 if quick else 20
        if not isinstance(runs, int) or runs < 1:
            raise InputError(f"runs must be a positive integer, got {runs!r}")
        workers = kw.get("workers", 1)
        if not isinstance(workers, int) or workers < 1:
            raise InputError(f"workers must be a positive integer, got {workers!r}")
        for a in kw.get("algorithms", ALGORITHMS):
            get_planner(a)  # raises InputError for an unknown name
        return cls(out=Path(out), runs=runs, maps=tuple(dict.fromkeys(maps)), quick=quick, **kw)

    @property
    def ablation_maps(self) -> tuple[str, ...]:
        """Maps of the ablation: classic only when quick, else classic and concave_trap."""
        maps = ("classic",) if self.quick else ABLATION_MAPS
        return tuple(m for m in maps if m in builtin_maps())


@lru_cache(maxsize=32)
def paper_problem(map_name: str) -> tuple[GridMap, tuple[int, int], tuple[int, int]]:
    """The built-in map with the paper's start (1,19) and goal (19,1) in MovingAI coordinates."""
    grid = builtin_map(map_name)
    return grid, grid.from_paper(*PAPER_START), grid.from_paper(*PAPER_GOAL)


# ------------------------------------------------------------------------------------ running
@dataclass(frozen=True)
class Job:
    """One run: an algorithm with parameters on a built-in map with a seed."""

    map_name: str
    algorithm: str
    seed: int
    params: tuple[tuple[str, Any], ...] = ()
    variant: str = ""
    keep_history: bool = False


@dataclass
class Run:
    """A finished job: its CSV row and, if asked for, the per-iteration history."""

    job: Job
    row: dict[str, Any]
    history: dict[str, list[float | None]] | None = None


def result_row(map_name: str, result: Any) -> dict[str, Any]:
    """The ``results.csv`` row of a :class:`~agvplan.result.PlanResult`."""
    return {
        "map": map_name,
        "algorithm": result.algorithm,
        "seed": result.seed,
        "status": result.status.value,
        "length": result.length,
        "optimal_length": result.optimal_length,
        "gap": result.gap,
        "turns": result.turns,
        "turning_angle": result.turning_angle,
        "best_iteration": result.best_iteration,
        "stable_iteration": result.stable_iteration,
        "arrival_rate": mean(result.history.get("arrival_rate", [])),
        "runtime_s": float(result.runtime_s),
        "path": [[int(x), int(y)] for x, y in result.path],
    }


def run_job(job: Job) -> Run:
    """Run one job (top-level so that worker processes can pickle it)."""
    grid, start, goal = paper_problem(job.map_name)
    result = plan(grid, start, goal, job.algorithm, seed=job.seed, **dict(job.params))
    row = result_row(job.map_name, result)
    if job.variant:
        row = {"variant": job.variant, **row}
    history = {k: list(v) for k, v in result.history.items()} if job.keep_history else None
    return Run(job, row, history)


def summarize(
    rows: Sequence[dict[str, Any]], optimum: dict[str, float],
    by: Sequence[str] = ("map", "algorithm"),
) -> list[dict[str, Any]]:
    """Per-group statistics of the runs (SPEC 9), in first-seen group order.

    Lengths, turns and convergence iterations are taken over solved runs; ``std_length`` is the
    sample standard deviation (0 for one run). ``optimal_hit_rate`` counts the runs whose length
    is optimal (:func:`agvplan.metrics.is_optimal`) against the A* optimum ``optimum[map]`` (unsolved runs count as misses):
    it is measured against the exact optimum, never against the best length found.
    """
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault(tuple(row[k] for k in by), []).append(row)
    out = []
    for key, grp in groups.items():
        opt = optimum[grp[0]["map"]]
        lengths = [r["length"] for r in grp if r["status"] == "solved" and r["length"] is not None]
        solved = [r for r in grp if r["status"] == "solved"]
        hits = sum(1 for v in lengths if metrics.is_optimal(v, opt))
        out.append({
            **dict(zip(by, key, strict=True)),
            "runs": len(grp),
            "solved": len(solved),
            "best_length": min(lengths) if lengths else None,
            "mean_length": mean(lengths),
            "std_length": statistics.stdev(lengths) if len(lengths) > 1 else (
                0.0 if lengths else None),
            "median_length": statistics.median(lengths) if lengths else None,
            "optimal_length": opt,
            "optimal_hit_rate": hits / len(grp),
            "mean_gap": mean(v / opt - 1.0 for v in lengths) if opt > 0 else None,
            "mean_turns": mean(r["turns"] for r in solved),
            "mean_convergence_iteration": mean(r["best_iteration"] for r in solved),
            "mean_arrival_rate": mean(r["arrival_rate"] for r in grp),
            "mean_runtime_s": mean(r["runtime_s"] for r in grp),
        })
    return out


def best_row(rows: Sequence[dict[str, Any]], **match: Any) -> dict[str, Any] | None:
    """The best solved run among rows matching ``match``: shortest, fewest turns, lowest seed."""
    cands = [r for r in rows if r["status"] == "solved" and r["path"]
             and all(r.get(k) == v for k, v in match.items())]
    if not cands:
        return None
    return min(cands, key=lambda r: (round(r["length"], 9), r["turns"], r["seed"]))


# ------------------------------------------------------------------------------------ ablation
@dataclass(frozen=True)
class Variant:
    """An ablation variant: a planner with one component switched (issue 3 point 3)."""

    label: str
    algorithm: str
    params: tuple[tuple[str, Any], ...]
    description: str


#: For IACA-ADPA: each component, the value that switches it (None: flip the boolean default)
#: and a description of the switched state.
_ADPA_SWITCHES: dict[str, tuple[Any, str]] = {
    "adaptive_alpha": (None, "adaptive alpha (Eq. 5) {state}"),
    "adaptive_beta": (None, "adaptive beta (Eq. 6) {state}"),
    "zeta_schedule": ("constant", "adaptive zeta (Eq. 7) off: constant zeta0"),
    "zeta_trigger": ("stagnation", "zeta schedule triggered by stagnation"),
    "rollback": (None, "dead-end rollback {state}"),
    "deadlock_scope": ("none", "no pheromone zeroing of the dead-end branch on deadlock"),
    "psi": (1.0, "gradual reduction (psi) of abandoned edges off"),
}
#: Changes of IACA-ADPA+ that exist only there, and their 'off' values.
_PLUS_OFF: dict[str, tuple[Any, str]] = {
    "mmas": (False, "max-min pheromone bounds"),
    "deposit_ants": ("all", "every arriving ant deposits (selective deposit"),
    "elitist": (0.0, "elitist best-so-far deposit"),
    "shortcut_ants": (False, "corner shortcuts on every ant's path"),
    "local_search": (False, "taut shortcuts of the iteration-best path"),
}


def _defaults(algorithm: str) -> dict[str, Any]:
    return {k: f.default for k, f in get_planner(algorithm).Params.model_fields.items()}


def ablation_variants() -> list[Variant]:
    """The ablation variants, built from the planners' current defaults.

    IACA-ADPA (the paper preset) and each of its components switched one at a time; IACA-ADPA+
    (all changes on) and each change set back one at a time: a parameter whose default differs
    from IACA-ADPA's is reset to IACA-ADPA's value, a parameter only IACA-ADPA+ has is switched
    off. Parameters of the run protocol (ants, iterations, Q, Theta) are never varied.
    """
    out = [Variant(PROPOSED, PROPOSED, (), "the paper preset")]
    adpa = _defaults(PROPOSED)
    for key, (value, what) in _ADPA_SWITCHES.items():
        if key not in adpa:
            continue
        default = adpa[key]
        if value is None:  # a boolean switch: flip it
            value = not default
        if value == default:
            continue
        state = "on" if value is True else "off"
        out.append(Variant(f"{PROPOSED}: {key}={value}", PROPOSED, ((key, value),),
                           what.format(state=state)))
    try:
        plus = _defaults(IMPROVED)
    except InputError:
        return out
    out.append(Variant(IMPROVED, IMPROVED, (), "all changes on"))
    for key, default in plus.items():
        if key in PROTOCOL:
            continue
        if key in adpa and default != adpa[key]:
            value, what = adpa[key], f"{key} back to IACA-ADPA's {adpa[key]!r}"
        elif key in _PLUS_OFF and key not in adpa and default != _PLUS_OFF[key][0]:
            value, what = _PLUS_OFF[key][0], f"{_PLUS_OFF[key][1]} off"
            if key == "deposit_ants":
                what += ")"
        else:
            continue
        out.append(Variant(f"{IMPROVED}: {key}={value}", IMPROVED, ((key, value),), what))
    # the other direction: IACA-ADPA plus one change at a time (IACA-ADPA+ with all the
    # other changes set back, so with every change set back it is IACA-ADPA itself)
    changes = [v for v in out if v.algorithm == IMPROVED and v.params]
    back = tuple(kv for v in changes for kv in v.params)
    for v in changes:
        (key, _), = v.params
        only = tuple(kv for kv in back if kv[0] != key)
        out.append(Variant(f"{PROPOSED} + {key}={plus[key]!r}", IMPROVED, only,
                           f"IACA-ADPA with only {key}={plus[key]!r} of IACA-ADPA+"))
    return out


# ------------------------------------------------------------------------------------ the run
@dataclass
class PaperResults:
    """Everything :func:`run_paper` produced (also what figures and report are made from)."""

    config: PaperConfig
    optimum: dict[str, float]
    rows: list[dict[str, Any]] = field(default_factory=list)
    summary: list[dict[str, Any]] = field(default_factory=list)
    histories: dict[str, list[dict[str, list[float | None]]]] = field(default_factory=dict)
    variants: list[Variant] = field(default_factory=list)
    ablation_rows: list[dict[str, Any]] = field(default_factory=list)
    ablation_summary: list[dict[str, Any]] = field(default_factory=list)
    scale: Any = None
    scale_note: str = ""
    dynamic_grid: GridMap | None = None
    dynamic_cases: list[tuple[str, SimResult]] = field(default_factory=list)
    dynamic_note: str = ""
    wall_s: float = 0.0


def _optimum(map_name: str) -> float:
    grid, start, goal = paper_problem(map_name)
    path, length = astar(grid, start, goal)
    if path is None:
        raise InputError(f"map {map_name!r}: the paper's goal is unreachable from its start")
    return float(length)


def bench_spec(name: str, jobs: Sequence[Job]) -> dict[str, Any]:
    """The bench spec of ``jobs`` (a cartesian set: maps x algorithm entries x seeds): every
    distinct (algorithm, parameters) is one algorithm entry, every map ``builtin:NAME`` with
    the paper's start and goal."""
    entries: dict[tuple[str, tuple[tuple[str, Any], ...]], str] = {}
    for job in jobs:
        entries.setdefault((job.algorithm, job.params), job.variant or job.algorithm)
    return {
        "name": name,
        "maps": [f"builtin:{m}" for m in dict.fromkeys(j.map_name for j in jobs)],
        "pairs": [{"paper": True}],
        "connectivity": 8,
        "corner_cutting": False,
        "algorithms": [{"name": a, "label": label, "params": dict(params)}
                       for (a, params), label in entries.items()],
        "seeds": sorted({j.seed for j in jobs}),
    }


#: Sweeps with fewer runs go in this process: starting a Dask cluster and warming its workers
#: takes 10-20 s, more than two workers save on the paper's 20x20 runs (~20 ms each).
CLUSTER_MIN_RUNS = 1500


def run_jobs(name: str, jobs: Sequence[Job], store_dir: Path, csv_path: Path,
             columns: Sequence[str], workers: int = 1,
             advance: Callable[[], None] | None = None) -> list[Run]:
    """Run ``jobs`` through ``bench/`` (spec -> runner -> store in ``store_dir``, so an
    interrupted run resumes and a stored row answers only a run it matches), export their rows
    to ``csv_path`` in job order and return their :class:`Run` records.

    On an interruption the finished (stored) runs are exported before it propagates. Results do
    not depend on ``workers`` (a local Dask cluster for sweeps of :data:`CLUSTER_MIN_RUNS` runs
    or more).
    """
    exp = expand_spec(bench_spec(name, jobs), store_dir)
    tick = advance or (lambda: None)
    n_workers = workers if workers > 1 and len(exp.runs) >= CLUSTER_MIN_RUNS else 0
    try:
        run_experiment(exp, store_dir, workers=n_workers, progress=False,
                       on_batch=lambda n: _ticks(tick, n))
    finally:
        runs = _stored_runs(exp, jobs, store_dir)
        write_csv_atomic(csv_path, columns, [r.row for r in runs])
    return runs


def _stored_runs(exp: Experiment, jobs: Sequence[Job], store_dir: Path) -> list[Run]:
    """The :class:`Run` of every job whose run is in the store, in job order."""
    with Store(store_dir, create=False) as store:
        wanted = {r.key for r in exp.runs}
        stored = {row["key"]: row for row in store.rows() if row["key"] in wanted}
    out = []
    for job in jobs:
        grid, start, goal = paper_problem(job.map_name)
        key = run_key(map_hash(grid), start, goal, job.algorithm,
                      resolved_params(job.algorithm, dict(job.params)), job.seed,
                      code_version(job.algorithm))
        if key in stored:
            out.append(_stored_run(job, stored[key]))
    return out


def _ticks(tick: Callable[[], None], n: int) -> None:
    for _ in range(n):
        tick()


def _stored_run(job: Job, row: dict[str, Any]) -> Run:
    """A :class:`Run` from its stored bench row (the ``results.csv`` columns)."""
    history = json.loads(row["history"]) if row["history"] else {}
    out = {
        "map": job.map_name, "algorithm": job.algorithm, "seed": job.seed,
        "status": row["status"], "length": row["length"],
        "optimal_length": row["optimal_length"], "gap": row["gap"], "turns": row["turns"],
        "turning_angle": row["turning_angle"], "best_iteration": row["best_iteration"],
        "stable_iteration": row["stable_iteration"],
        "arrival_rate": mean(history.get("arrival_rate", [])),
        "runtime_s": float(row["runtime_s"] or 0.0),
        "path": json.loads(row["path"]) if row["path"] else [],
    }
    if job.variant:
        out = {"variant": job.variant, **out}
    return Run(job, out, history if job.keep_history else None)


def run_paper(config: PaperConfig, progress: Progress | None = None) -> PaperResults:
    """Run the protocol (and ablation, and ``--scale``) and write the CSV files into ``config.out``.

    Writes ``results.csv`` (row by row), ``summary.csv``, and when the ablation runs
    ``ablation.csv`` (row by row) and ``ablation_summary.csv``; ``--scale`` writes ``scale.csv``
    via :mod:`agvplan.experiments.scale`. ``report.md`` is written by :func:`write_report`.
    """
    progress = progress or NoProgress()
    t0 = time.perf_counter()
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    maps = config.maps or tuple(builtin_maps())
    abl_maps = config.ablation_maps if config.ablation else ()
    optimum = {m: _optimum(m) for m in dict.fromkeys(maps + abl_maps)}
    res = PaperResults(config=config, optimum=optimum)

    jobs = [
        Job(m, a, s, tuple(protocol_params(a).items()), keep_history=(m == CONVERGENCE_MAP))
        for m in maps for a in config.algorithms for s in range(config.runs)
    ]
    advance = progress.task("paper protocol", len(jobs))
    for run in run_jobs("paper", jobs, out / "bench", out / "results.csv", RESULT_COLUMNS,
                        config.workers, advance):
        res.rows.append(run.row)
        if run.history is not None:
            res.histories.setdefault(run.job.algorithm, []).append(run.history)
    res.summary = summarize(res.rows, optimum)
    write_csv_atomic(out / "summary.csv", SUMMARY_COLUMNS, res.summary)

    if abl_maps:
        res.variants = ablation_variants()
        abl_runs = 3 if config.quick else config.runs
        jobs = [
            Job(m, v.algorithm, s,
                tuple({**protocol_params(v.algorithm), **dict(v.params)}.items()),
                variant=v.label)
            for m in abl_maps for v in res.variants for s in range(abl_runs)
        ]
        advance = progress.task("ablation", len(jobs))
        runs = run_jobs("paper-ablation", jobs, out / "bench", out / "ablation.csv",
                        ABLATION_COLUMNS, config.workers, advance)
        res.ablation_rows = [run.row for run in runs]
        res.ablation_summary = summarize(res.ablation_rows, optimum, by=("map", "variant",
                                                                        "algorithm"))
        write_csv_atomic(out / "ablation_summary.csv", ABLATION_SUMMARY_COLUMNS,
                         res.ablation_summary)

    _dynamic_cases(res, progress)

    if config.scale:
        data_dir = scale.shared_grid_dir()
        if data_dir is None:
            res.scale_note = (
                "scale study skipped: the shared MovingAI folder was not found (looked in "
                f"{', '.join(str(p) for p in scale.candidate_dirs())}; set AGVPLAN_SHARED_DATA)."
            )
        else:
            res.scale = scale.run_scale(
                out, data_dir, rows_per_map=config.scale_rows,
                time_limit=config.scale_time_limit, workers=config.workers, progress=progress,
            )
    res.wall_s = time.perf_counter() - t0
    return res


def _dynamic_cases(res: PaperResults, progress: Progress) -> None:
    """The Fig. 7 runs of the local planner (:func:`agvplan.dynamic.cases.paper_cases`).

    A failure here is reported in ``res.dynamic_note`` instead of ending the run: the protocol's
    results are already written and must still get their report."""
    from agvplan.dynamic.cases import PAPER_CASES, paper_cases

    advance = progress.task("dynamic cases", 1)
    try:
        res.dynamic_grid, res.dynamic_cases = paper_cases()
    except Exception as exc:  # noqa: BLE001 - another module's failure must not sink the run
        res.dynamic_note = (f"the Fig. 7 cases ({', '.join(PAPER_CASES)}) could not be run: "
                            f"{type(exc).__name__}: {exc}")
    advance()


# ------------------------------------------------------------------------------------ report
def _f(v: float | None, fmt: str = ".4f") -> str:
    return "–" if v is None else format(v, fmt)


def _index(summary: Sequence[dict[str, Any]]) -> dict[tuple[str, str], dict[str, Any]]:
    return {(s["map"], s["algorithm"]): s for s in summary}


def _count_phrase(k: int, n: int) -> str:
    if n == 0:
        return "could not be checked (no map had the needed algorithms)"
    if k == n:
        return f"holds on all {n} maps" if n > 1 else "holds on the one map run"
    if k == 0:
        return f"does not hold on any of the {n} maps" if n > 1 else "does not hold on the map run"
    return f"holds on {k} of {n} maps"


def _compare(a: float | None, b: float | None, more: str, fewer: str, tol: float = 1e-9) -> str:
    if a is None or b is None:
        return "not comparable"
    if abs(a - b) <= tol:
        return "the same as"
    return more if a > b else fewer


def claims(summary: Sequence[dict[str, Any]], maps: Sequence[str]) -> dict[str, list[str]]:
    """The paper's four claims (Sect. 6) against the measurements, as plain sentences.

    Returns ``{claim title: [paper says, measured line per map ..., verdict]}``; every verdict is
    derived from the numbers in ``summary`` (nothing is hard-coded).
    """
    idx = _index(summary)
    out: dict[str, list[str]] = {}
    have = [m for m in maps if (m, PROPOSED) in idx]

    # 1. Convergence in 20-40 generations.
    lines = ["Paper: IACA-ADPA finds the optimal path on the concave-obstacle map and converges "
             "after 40 generations (Fig. 5); the joint planner needs 20; on the 20x20 map it "
             "'can find the optimal path after 25 iterations'."]
    k = 0
    for m in have:
        s = idx[(m, PROPOSED)]
        conv, hit = s["mean_convergence_iteration"], s["optimal_hit_rate"]
        when = ("not measurable" if conv is None else "earlier than" if conv < 20
                else "later than" if conv > 40 else "inside")
        ok = conv is not None and conv <= 40 and hit >= 0.5
        k += ok
        lines.append(
            f"{m}: the best-so-far length of IACA-ADPA last improved at iteration "
            f"{_f(conv, '.1f')} on average ({when} the paper's 20-40 range); "
            f"{pct(hit)} of the runs ended on the A* optimum, mean gap {pct(s['mean_gap'], 2)}."
        )
    lines.append(
        "Verdict (counted as holding where IACA-ADPA's mean convergence iteration is at most 40 "
        "and at least half of its runs end on the optimum): the claim "
        f"{_count_phrase(k, len(have))}."
    )
    out["Convergence within 20-40 generations"] = lines

    def versus(metric: str, title: str, paper: str, better: Callable[[float, float], bool],
               word_more: str, word_fewer: str, fmt: Callable[[float | None], str]) -> None:
        lines = [paper]
        k = n = 0
        for m in have:
            s = idx[(m, PROPOSED)]
            base = [(b, idx[(m, b)]) for b in BASELINES if (m, b) in idx]
            if not base or s[metric] is None:
                continue
            n += 1
            parts = [f"{_compare(s[metric], bs[metric], word_more, word_fewer)} "
                     f"{b.upper()} ({fmt(bs[metric])})" for b, bs in base]
            ok = all(bs[metric] is not None and better(s[metric], bs[metric]) for _, bs in base)
            k += ok
            lines.append(f"{m}: IACA-ADPA {fmt(s[metric])}, {' and '.join(parts)}.")
        lines.append(f"Verdict (IACA-ADPA strictly better than every baseline): the claim "
                     f"{_count_phrase(k, n)}.")
        out[title] = lines

    versus("mean_turns", "Fewer inflection points",
           "Paper: IACA-ADPA's path has a smaller number of inflection points than TACA's and "
           "IACA's (Fig. 6).",
           lambda a, b: a < b - 1e-9, "more than", "fewer than", lambda v: _f(v, ".1f") + " turns")
    versus("optimal_hit_rate", "Higher success rate",
           "Paper: IACA-ADPA has 'a higher success rate in searching for the optimal value' than "
           "TACA and IACA (success = the run ends on the optimum).",
           lambda a, b: a > b + 1e-9, "higher than", "lower than", lambda v: pct(v) + " hits")
    versus("std_length", "Stability",
           "Paper: IACA-ADPA 'is relatively stable' compared with TACA and IACA (measured here as "
           "the standard deviation of the final length over the runs).",
           lambda a, b: a < b - 1e-9, "larger than", "smaller than",
           lambda v: "std " + _f(v, ".3f"))
    return out


def _target_lines(summary: Sequence[dict[str, Any]], maps: Sequence[str]) -> list[str]:
    idx = _index(summary)
    lines = []
    for m in maps:
        s, ref = idx.get((m, IMPROVED)), idx.get((m, PROPOSED))
        if s is None:
            continue
        checks = [
            (s["optimal_hit_rate"] >= TARGET_HIT, f"hit rate {pct(s['optimal_hit_rate'])} "
             f"(target >= {pct(TARGET_HIT)})"),
            (s["mean_gap"] is not None and s["mean_gap"] < TARGET_GAP,
             f"mean gap {pct(s['mean_gap'], 3)} (target < {pct(TARGET_GAP, 1)})"),
            (s["mean_runtime_s"] is not None and s["mean_runtime_s"] < TARGET_RUNTIME_S,
             f"run time {_f(1000 * s['mean_runtime_s'], '.1f')} ms (target < "
             f"{1000 * TARGET_RUNTIME_S:.0f} ms)"),
        ]
        if ref is not None and s["mean_turns"] is not None and ref["mean_turns"] is not None:
            checks.append((s["mean_turns"] <= ref["mean_turns"] + 1e-9,
                           f"mean turns {s['mean_turns']:.1f} (IACA-ADPA {ref['mean_turns']:.1f})"))
        met = sum(ok for ok, _ in checks)
        text = "; ".join(f"{t} {'met' if ok else 'MISSED'}" for ok, t in checks)
        lines.append(f"{m}: {met} of {len(checks)} targets met — {text}.")
    return lines


def _summary_table(summary: Sequence[dict[str, Any]], key: str = "algorithm") -> list[str]:
    head = (f"| {key} | solved | best | mean ± std | median | optimal hits | mean gap | "
            "mean turns | mean I_conv | mean arrival | mean time |")
    lines = [head, "|" + "---|" * 11]
    for s in summary:
        lines.append(
            f"| {s[key]} | {s['solved']}/{s['runs']} | {_f(s['best_length'])} | "
            f"{_f(s['mean_length'])} ± {_f(s['std_length'], '.3f')} | {_f(s['median_length'])} | "
            f"{pct(s['optimal_hit_rate'])} | {pct(s['mean_gap'], 2)} | "
            f"{_f(s['mean_turns'], '.1f')} | {_f(s['mean_convergence_iteration'], '.1f')} | "
            f"{pct(s['mean_arrival_rate'])} | "
            f"{_f(None if s['mean_runtime_s'] is None else 1000 * s['mean_runtime_s'], '.1f')} ms |"
        )
    return lines


def _ablation_lines(res: PaperResults) -> list[str]:
    desc = {v.label: v.description for v in res.variants}
    lines = ["| map | variant | change | optimal hits | mean gap | mean I_conv | mean turns | "
             "mean time |", "|" + "---|" * 8]
    for s in res.ablation_summary:
        lines.append(
            f"| {s['map']} | `{s['variant']}` | {desc.get(s['variant'], '')} | "
            f"{pct(s['optimal_hit_rate'])} | {pct(s['mean_gap'], 2)} | "
            f"{_f(s['mean_convergence_iteration'], '.1f')} | {_f(s['mean_turns'], '.1f')} | "
            f"{_f(None if s['mean_runtime_s'] is None else 1000 * s['mean_runtime_s'], '.1f')} ms |"
        )
    # plain-words effects: per family and map, the variant that moves the mean gap most
    lines.append("")
    base = {(s["map"], s["variant"]): s for s in res.ablation_summary}

    def family(s: dict[str, Any]) -> str:
        # "iaca-adpa + change" runs on the IMPROVED planner but is compared with IACA-ADPA
        return PROPOSED if s["variant"].startswith(f"{PROPOSED} + ") else s["algorithm"]

    for fam in (PROPOSED, IMPROVED):
        for m in res.config.ablation_maps:
            ref = base.get((m, fam))
            others = [s for s in res.ablation_summary
                      if s["map"] == m and family(s) == fam and s["variant"] != fam]
            if ref is None or not others or ref["mean_gap"] is None:
                continue
            def delta(s: dict[str, Any], ref: dict[str, Any] = ref) -> float:
                return math.inf if s["mean_gap"] is None else s["mean_gap"] - ref["mean_gap"]

            worst = max(others, key=delta)
            best = min(others, key=delta)
            loss = (f"the largest loss comes from `{worst['variant']}` (gap "
                    f"{pct(worst['mean_gap'], 2)}, hits {pct(worst['optimal_hit_rate'])})"
                    if delta(worst) > 1e-12 else "no single switch makes the mean gap worse")
            gain = (f"the largest gain from `{best['variant']}` (gap {pct(best['mean_gap'], 2)}, "
                    f"hits {pct(best['optimal_hit_rate'])})"
                    if delta(best) < -1e-12 else "no single switch makes it better")
            lines.append(f"- {m}, {fam} (mean gap {pct(ref['mean_gap'], 2)}, hits "
                         f"{pct(ref['optimal_hit_rate'])}): {loss}; {gain}.")
    return lines


def write_report(res: PaperResults, figure_notes: Sequence[str] = (),
                 scale_lines: Sequence[str] = ()) -> Path:
    """Write ``report.md``: protocol, tables per map, claims, targets, ablation, scale, figures."""
    cfg = res.config
    maps = [m for m in (cfg.maps or tuple(builtin_maps()))]
    grid, start, goal = paper_problem(maps[0])
    lines = [
        "# agvplan paper: Liu 2021, section 6, reproduced",
        "",
        "## Protocol",
        f"- {PROTOCOL['ants']} ants, {PROTOCOL['iterations']} iterations, Q = {PROTOCOL['Q']}, "
        f"Theta = {PROTOCOL['theta']} (where the algorithm has it), all other parameters at the "
        "planners' defaults (`agvplan algos`).",
        f"- Start {PAPER_START} and goal {PAPER_GOAL} in paper coordinates = {start} and {goal} "
        f"in MovingAI (x, y); {grid.connectivity}-connected moves, corner cutting "
        f"{'allowed' if grid.corner_cutting else 'forbidden'}.",
        f"- {cfg.runs} runs per (map, algorithm), seeds 0..{cfg.runs - 1}"
        f"{' (--quick)' if cfg.quick else ''}; maps: {', '.join(maps)}.",
        "- Optimal-hit rate: the final length is within 1e-6 of the A* optimum; "
        "lengths, turns and I_conv are averaged over solved runs; std is the sample standard "
        "deviation; I_conv = first iteration whose best-so-far equals the final one.",
        f"- Wall time of the runs: {res.wall_s:.1f} s with {cfg.workers} worker(s); run times "
        "are wall-clock per run (planner only, no A*, no plotting), so they include the "
        "machine's load.",
        "",
        "A* optima: " + ", ".join(f"{m} {res.optimum[m]:.4f}" for m in maps) + ".",
        "",
        "## Results per map",
    ]
    for m in maps:
        lines += ["", f"### {m}", ""]
        lines += _summary_table([s for s in res.summary if s["map"] == m])
    lines += ["", "## The paper's claims and what was measured", ""]
    for title, cl in claims(res.summary, maps).items():
        lines += [f"### {title}", ""] + [f"- {c}" for c in cl] + [""]
    tl = _target_lines(res.summary, maps)
    if tl:
        lines += [f"## The improved colony `{IMPROVED}` against its targets", ""]
        lines += [f"- {t}" for t in tl] + [""]
    if res.ablation_summary:
        lines += ["## Ablation", "",
                  f"One component switched at a time; {res.ablation_summary[0]['runs']} runs per "
                  f"variant on {', '.join(cfg.ablation_maps)}.", ""]
        lines += _ablation_lines(res) + [""]
    if cfg.scale:
        lines += ["## Larger maps (--scale)", ""]
        lines += list(scale_lines) if scale_lines else [res.scale_note or "no scale results"]
        lines += [""]
    if figure_notes:
        lines += ["## Figures", ""] + [f"- {n}" for n in figure_notes] + [""]
    path = Path(cfg.out) / "report.md"
    write_text_atomic(path, "\n".join(lines))
    return path
