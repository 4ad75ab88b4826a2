"""Run an experiment on Dask and commit every finished batch to the store (issue 6, SPEC 9).

By default a ``dask.distributed.LocalCluster`` with ``n_workers`` single-threaded worker
processes is started (all cores unless told otherwise); with ``scheduler="tcp://host:port"`` an
existing cluster is used. ``n_workers=0`` runs everything in this process without Dask (the
sequential reference). Each worker warms the numba caches once, maps are scattered to every
worker once, runs go out in batches, and the client commits each finished batch in one
transaction as the futures complete. Because every run's seed is part of its key, the results
do not depend on the worker count or the order of completion.
"""

from __future__ import annotations

import logging
import math
import os
import socket
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agvplan.bench.spec import Experiment, MapInfo, RunSpec
from agvplan.bench.store import Store, environment
from agvplan.errors import InputError
from agvplan.grid import GridMap
from agvplan.planners.base import make_planner

__all__ = ["RunSummary", "execute_batch", "run_experiment", "warm_up"]

#: Plan JSON scalars copied into the store.
_SCALARS = (
    "status", "length", "optimal_length", "gap", "turns", "turning_angle", "iterations",
    "best_iteration", "stable_iteration", "runtime_s", "ant_steps",
)

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc mallopt parameters
_HEAP_FIXED = False

#: Metrics of a dynamic run copied into their own store columns (issue 4 item 4).
_DYNAMIC = (
    "reached", "steps", "collisions", "waits", "side_waits", "local_replans", "block_bypass",
    "global_replans", "step_asides", "extra_length",
)

#: (kind, key, start / AGV pairs / scenario document, goal / None / scenario name, algorithm,
#: params, seed)
Job = tuple[str, str, Any, Any, str, dict[str, Any], int]


@dataclass
class RunSummary:
    """What one invocation did."""

    total: int
    skipped: int
    done: int
    errors: int
    elapsed_s: float
    workers: int
    interrupted: bool = False
    #: seconds spent in each phase (``cluster``, ``warm``, ``runs``)
    phases: dict[str, float] = field(default_factory=dict)


# --------------------------------------------------------------------------- worker side
def execute_batch(grid: GridMap, jobs: Sequence[Job], history: bool = True) -> list[dict[str, Any]]:
    """Plan every job of a batch on ``grid`` (runs on a worker; also used sequentially).

    A run that raises is recorded with status ``error`` and the message, so one bad run does
    not stop a sweep.
    """
    global _HEAP_FIXED
    if not _HEAP_FIXED:  # workers that joined after the warm-up
        _HEAP_FIXED = True
        _restore_heap_allocation()
    host = f"{socket.gethostname()}:{os.getpid()}"
    out = []
    for kind, key, a, b, algorithm, params, seed in jobs:
        t0 = time.perf_counter()
        error = None
        metrics = None
        extra: dict[str, Any] = {}
        try:
            if kind == "fleet":
                d, metrics = _fleet_run(grid, a, algorithm, params, seed)
            elif kind == "dynamic":
                d, metrics, extra = _dynamic_run(grid, a, b, seed, history)
            elif kind == "scen":
                d = _scen_run(grid, a, b, algorithm, params, seed)
                error, extra = d.get("error"), {"record": d}
            else:
                d = make_planner(algorithm, **params).plan(grid, a, b, seed=seed).to_dict()
        except Exception as exc:  # noqa: BLE001 - recorded, the sweep goes on
            d = {"status": "error"}
            error = f"{type(exc).__name__}: {exc}".splitlines()[0]
        row = {k: d.get(k) for k in _SCALARS}
        row.update(
            key=key,
            path=d.get("path"),
            history=d.get("history") if history else None,
            metrics=metrics,
            wall_s=time.perf_counter() - t0,
            worker=host,
            error=error,
            finished_at=time.time(),
            **extra,
        )
        out.append(row)
    return out


def _fleet_run(
    grid: GridMap, pairs: Sequence[Any], method: str, params: dict[str, Any], seed: int
) -> tuple[dict[str, Any], dict[str, Any]]:
    """One :func:`agvplan.fleet.plan_fleet` run mapped onto the store's columns.

    ``status`` is the fleet's :attr:`~agvplan.fleet.FleetResult.status`; ``length`` = sum of costs, ``optimal_length`` = its
    lower bound (sum of single-AGV optima), ``gap`` = their ratio - 1, ``runtime_s`` = planning
    time, ``path`` = every AGV's timed path; the full metrics object goes to ``metrics``.
    """
    from agvplan.fleet import AgentSpec, make_instance, plan_fleet

    agents = [AgentSpec(id=i, start=tuple(s), goals=[tuple(g)]) for i, (s, g) in enumerate(pairs)]
    result = plan_fleet(make_instance(grid, agents), method, seed=seed, **params)
    m = result.metrics()
    soc, lb = m.get("sum_of_costs"), m.get("sum_of_costs_lower_bound")
    d = {
        "status": result.status.value,
        "length": float(soc) if soc is not None else None,
        "optimal_length": float(lb) if lb is not None else None,
        "gap": (soc / lb - 1.0) if soc is not None and lb else None,
        "runtime_s": float(result.planning_time_s),
        "path": [[list(map(int, c)) for c in p] for p in result.paths()],
    }
    return d, m


def _dynamic_run(
    grid: GridMap, doc: dict[str, Any], name: str, seed: int, keep: bool
) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """One :func:`agvplan.dynamic.simulate` run of a scenario document on ``grid``.

    ``status`` is the simulation's (``solved``: reached its goal, ``timeout``: T_max came
    first, ``no_path``: no global path), ``length`` the
    executed length, ``runtime_s`` the whole simulation (global plan included), ``path`` the
    AGV's cell at every step. The metrics of issue 4 item 4 get their own columns, the mean and
    median decision time per step in ms; the full metrics go to ``metrics`` and, when ``keep``,
    the ``trajectory.json`` document to ``trajectory``.
    """
    import statistics

    from agvplan.dynamic.scenario import Scenario, ScenarioSpec

    scenario = Scenario(ScenarioSpec.model_validate(doc), grid, name, name)
    t0 = time.perf_counter()
    res = scenario.run(seed=seed)
    runtime = time.perf_counter() - t0
    m = res.metrics
    d = {
        "status": res.status.value,
        "length": m.get("executed_length"),
        "runtime_s": runtime,
        "path": [[int(x), int(y)] for x, y in res.agv],
    }
    dts = [v for vs in res.decision_s.values() for v in vs]
    extra: dict[str, Any] = {k: m.get(k) for k in _DYNAMIC}
    extra.update(
        reached=bool(res.reached),
        steps=res.steps,
        collisions=res.collisions,
        decision_ms_mean=1e3 * statistics.fmean(dts) if dts else None,
        decision_ms_median=1e3 * statistics.median(dts) if dts else None,
        trajectory=res.to_dict() if keep else None,
    )
    return d, m, extra


def _scen_run(grid: GridMap, start: Any, goal: Any, algorithm: str, params: dict[str, Any],
              seed: int) -> dict[str, Any]:
    """The plan JSON of one ``agvplan scen`` row; a start or goal off the map or blocked gives
    a plan-shaped record with status ``invalid`` and the plain message in ``error``."""
    from agvplan.result import PlanResult, Status

    planner = make_planner(algorithm, **params)
    try:
        return planner.plan(grid, start, goal, seed=seed).to_dict()
    except InputError as exc:
        rec = PlanResult(
            status=Status.INVALID, algorithm=planner.name, params=planner.params.model_dump(),
            seed=seed, map=grid.name, connectivity=grid.connectivity,
            corner_cutting=grid.corner_cutting, start=tuple(start), goal=tuple(goal),
        ).to_dict()
        rec["error"] = str(exc)
        return rec


def _restore_heap_allocation(threshold: int = 16 << 20) -> bool:
    """Let glibc serve allocations below ``threshold`` from the heap again (Linux only).

    Sets the mmap threshold to ``threshold`` and the trim threshold to twice that.
    Dask's nanny starts workers with ``MALLOC_TRIM_THRESHOLD_=65536``; setting any malloc
    threshold disables glibc's dynamic mmap threshold, so every allocation above 128 KiB becomes
    an ``mmap``/``munmap`` pair. Colony runs with a ``time_limit`` then ran 10-30x slower in a
    worker than in a plain process (measured: 0.33 s vs 0.012-0.06 s for one 20x20 run).
    """
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("c")
    if not name or not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(name)
        ok = libc.mallopt(_M_MMAP_THRESHOLD, int(threshold))
        return bool(ok and libc.mallopt(_M_TRIM_THRESHOLD, 2 * int(threshold)))
    except (OSError, AttributeError):
        return False


def _ignore_sigint() -> bool:
    """In a worker of our own local cluster: leave Ctrl-C to the client, which stops cleanly."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return False
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    return True


def warm_up(algorithms: Iterable[str]) -> float:
    """Compile/load the numba kernels of ``algorithms`` with tiny runs on a 5x5 map (seconds).

    Also restores glibc heap allocation in the process (see :func:`_restore_heap_allocation`).
    """
    import numpy as np

    global _HEAP_FIXED
    _HEAP_FIXED = True
    _restore_heap_allocation()
    t0 = time.perf_counter()
    grid = GridMap(np.zeros((5, 5), dtype=bool), "warm")
    for name in algorithms:
        try:
            planner = make_planner(name, ants=2, iterations=2)
        except InputError:
            try:
                planner = make_planner(name)
            except InputError:
                continue  # not a single-AGV planner
        planner.plan(grid, (0, 0), (4, 4), seed=0)
    return time.perf_counter() - t0


# --------------------------------------------------------------------------- client side
def _static_row(exp: Experiment, run: RunSpec) -> dict[str, Any]:
    info: MapInfo = exp.maps[run.map_index]
    g = info.grid
    return {
        "key": run.key,
        "kind": run.kind,
        "agents": None if run.agents is None else len(run.agents),
        "spec_hash": exp.spec_hash,
        "experiment": exp.name,
        "map": info.name,
        "map_source": info.source,
        "map_hash": info.hash,
        "map_width": g.width,
        "map_height": g.height,
        "map_free": g.n_free,
        "connectivity": g.connectivity,
        "corner_cutting": g.corner_cutting,
        "scen": run.source,
        "family": run.family,
        "start": list(run.start),
        "goal": list(run.goal),
        "bucket": run.bucket,
        "scen_optimal": run.scen_optimal,
        "algorithm": run.algorithm,
        "label": run.label,
        "params": run.params,
        "seed": run.seed,
        "code_version": run.code_version,
        "scen_row": run.row,
    }


def _complete(row: dict[str, Any]) -> dict[str, Any]:
    """A scen run's JSONL record: the plan JSON plus ``row``, ``scen_optimal``, ``code_version``."""
    if row.get("kind") == "scen" and row.get("record") is not None:
        row["record"] = {**row["record"], "row": row["scen_row"],
                         "scen_optimal": row["scen_optimal"], "code_version": row["code_version"]}
    return row


def _batches(
    runs: list[RunSpec], size: int, maps: list[MapInfo]
) -> list[tuple[int, list[RunSpec]]]:
    """Batches of one map each, the maps with most free cells first (their runs take longest,
    so starting them early shortens the tail where one worker is still busy)."""
    by_map: dict[int, list[RunSpec]] = {}
    for r in runs:
        by_map.setdefault(r.map_index, []).append(r)
    out = []
    for mi in sorted(by_map, key=lambda m: -maps[m].grid.n_free):
        rs = by_map[mi]
        out += [(mi, rs[i : i + size]) for i in range(0, len(rs), size)]
    return out


def _job(r: RunSpec) -> Job:
    if r.kind == "fleet":
        return ("fleet", r.key, r.agents, None, r.algorithm, r.params, r.seed)
    if r.kind == "dynamic":
        return ("dynamic", r.key, r.scenario, r.source, r.algorithm, r.params, r.seed)
    if r.kind == "scen":
        return ("scen", r.key, r.start, r.goal, r.algorithm, r.params, r.seed)
    return ("plan", r.key, r.start, r.goal, r.algorithm, r.params, r.seed)


class _Progress:
    """A rich progress bar (stderr) with run rate and ETA; silent when ``enabled`` is false."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.enabled = enabled
        self.t0 = time.perf_counter()
        self.done = 0
        self.first = 0
        if not enabled:
            return
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.bar = Progress(
            TextColumn("[bold]bench"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[rate]}"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            console=Console(stderr=True),
            transient=False,
        )
        self.task = self.bar.add_task("runs", total=total, rate="- runs/s")
        self.bar.start()

    def advance(self, n: int) -> None:
        """Count ``n`` finished runs; the rate is measured from the first finished batch on
        (so cluster start-up and warm-up do not dilute it)."""
        now = time.perf_counter()
        if self.done == 0:
            self.t0, self.first = now, n
        self.done += n
        if self.enabled:
            text = "- runs/s"
            if self.done > self.first:
                text = f"{(self.done - self.first) / max(now - self.t0, 1e-9):.1f} runs/s"
            self.bar.update(self.task, advance=n, rate=text)

    def close(self) -> None:
        if self.enabled:
            self.bar.stop()


def _auto_batch(n_todo: int, n_workers: int) -> int:
    """About 1/20 of each worker's share per task, 1 to 50 runs."""
    return max(1, min(50, math.ceil(n_todo / (max(n_workers, 1) * 20))))


def run_experiment(
    exp: Experiment,
    out_dir: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    batch_size: int | None = None,
    progress: bool = True,
    on_batch: Callable[[int], None] | None = None,
    on_rows: Callable[[list[dict[str, Any]]], None] | None = None,
) -> RunSummary:
    """Run the runs of ``exp`` whose keys are not yet in ``out_dir``'s store.

    Parameters
    ----------
    exp : Experiment
        From :func:`agvplan.bench.spec.load_spec`.
    out_dir : path
        Output directory (``results.sqlite``, ``manifest.json``).
    workers : int, optional
        Worker processes of the local cluster (default: all cores); ``0`` = in this process.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:port``); overrides ``workers``.
    batch_size : int, optional
        Runs per task (default: the spec's, else about 1/20 of each worker's share, at most 50).
    progress : bool
        Show the progress bar.
    on_batch : callable, optional
        Called with the number of rows stored after every committed batch.
    on_rows : callable, optional
        Called with the stored rows (store columns) after every committed batch.

    Notes
    -----
    Ctrl-C cancels the pending futures, closes the cluster and re-raises ``KeyboardInterrupt``;
    every batch committed before it stays in the store.
    """
    if workers is not None and workers < 0:
        raise InputError(f"workers must be >= 0, got {workers}")
    t0 = time.perf_counter()
    store = Store(out_dir)
    try:
        done_keys = store.keys()
        todo = [r for r in exp.runs if r.key not in done_keys]
        n_workers = 0 if (workers == 0 and scheduler is None) else (workers or os.cpu_count() or 1)
        manifest = {
            "experiment": exp.name,
            "spec_source": exp.source,
            "spec_hash": exp.spec_hash,
            "spec": exp.spec,
            "runs_total": len(exp.runs),
            "runs_todo": len(todo),
            "workers": n_workers,
            "scheduler": scheduler,
            "started_at": time.time(),
            **environment(),
        }
        store.add_manifest(manifest)
        summary = RunSummary(len(exp.runs), len(exp.runs) - len(todo), 0, 0, 0.0, n_workers)
        if not todo:
            summary.elapsed_s = time.perf_counter() - t0
            return summary
        size = batch_size or exp.batch_size or _auto_batch(len(todo), n_workers or 1)
        batches = _batches(todo, size, exp.maps)
        static = {r.key: _static_row(exp, r) for r in todo}
        bar = _Progress(len(todo), progress)

        def commit(rows: list[dict[str, Any]]) -> None:
            merged = [_complete({**static[r["key"]], **r}) for r in rows]
            store.insert(merged)
            if on_rows is not None:
                on_rows(merged)
            summary.done += len(rows)
            summary.errors += sum(1 for r in rows if r.get("error"))
            bar.advance(len(rows))
            if on_batch is not None:
                on_batch(len(rows))

        try:
            if scheduler is None and n_workers == 0:
                summary.phases["warm"] = warm_up(exp.algorithms)
                t_runs = time.perf_counter()
                for mi, chunk in batches:
                    commit(execute_batch(exp.maps[mi].grid, [_job(r) for r in chunk], exp.history))
                summary.phases["runs"] = time.perf_counter() - t_runs
            else:
                summary.workers = _run_dask(
                    exp, batches, commit, n_workers, scheduler, summary.phases
                )
        except KeyboardInterrupt:
            summary.interrupted = True
            raise
        finally:
            bar.close()
            summary.elapsed_s = time.perf_counter() - t0
        return summary
    finally:
        store.close()


def _run_dask(
    exp: Experiment,
    batches: list[tuple[int, list[RunSpec]]],
    commit: Callable[[list[dict[str, Any]]], None],
    n_workers: int,
    scheduler: str | None,
    phases: dict[str, float],
) -> int:
    """Submit the batches with a bounded window and commit results as they complete."""
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    client = None
    futures: list[Any] = []
    t = time.perf_counter()
    try:
        if scheduler is None:
            cluster = LocalCluster(
                n_workers=n_workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
                silence_logs=logging.CRITICAL,  # task errors reach the client anyway
            )
            client = Client(cluster)
            client.run(_ignore_sigint)
        else:
            try:
                client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise InputError(f"cannot connect to scheduler {scheduler}: {exc}") from None
            client.wait_for_workers(1, timeout=60)
        n_live = max(1, len(client.scheduler_info().get("workers", {})))
        phases["cluster"] = time.perf_counter() - t
        t = time.perf_counter()
        client.run(warm_up, exp.algorithms)
        used = sorted({mi for mi, _ in batches})
        grids = client.scatter({f"map-{exp.maps[mi].hash}": exp.maps[mi].grid for mi in used},
                               broadcast=True, hash=False)
        pending = list(reversed(batches))
        window = max(4, 3 * n_live)

        def submit() -> Any:
            mi, chunk = pending.pop()
            fut = client.submit(
                execute_batch,
                grids[f"map-{exp.maps[mi].hash}"],
                [_job(r) for r in chunk],
                exp.history,
                pure=False,
            )
            futures.append(fut)
            return fut

        phases["warm"] = time.perf_counter() - t
        t = time.perf_counter()
        ac = as_completed([submit() for _ in range(min(window, len(pending)))])
        for fut in ac:
            rows = fut.result()
            futures.remove(fut)
            fut.release()
            commit(rows)
            if pending:
                ac.add(submit())
        phases["runs"] = time.perf_counter() - t
        return n_live
    except BaseException:
        logging.getLogger("distributed").setLevel(logging.CRITICAL)  # quiet shutdown noise
        if client is not None and futures:
            try:
                client.cancel(futures)
            except Exception:  # noqa: BLE001 - best effort while shutting down
                pass
        raise
    finally:
        if client is not None:
            try:
                client.close(timeout=10)
            except Exception:  # noqa: BLE001
                pass
        if cluster is not None:
            try:
                cluster.close(timeout=10)
            except Exception:  # noqa: BLE001
                pass
