"""The SPEC 3 protocol and the machinery every experiment shares (issue 10 point 3).

The protocol values (:data:`PROTOCOL`, :func:`protocol_params`), an order-preserving process
pool (:func:`execute`), row-by-row and atomic CSV writers, progress reporting and the number
formats of the reports. :mod:`agvplan.experiments.paper` and :mod:`agvplan.experiments.scale`
use them; "optimal" is :func:`agvplan.metrics.is_optimal` for both.

>>> PROTOCOL["ants"], PROTOCOL["iterations"]
(100, 150)
>>> protocol_params("astar"), sorted(protocol_params("iaca-adpa"))
({}, ['Q', 'ants', 'iterations', 'theta'])
>>> mean([1.0, None, 2.0]), pct(0.1234, 1)
(1.5, '12.3 %')
"""

from __future__ import annotations

import csv
import json
import math
import multiprocessing as mp
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Protocol, TypeVar

from agvplan.io.atomic import atomic_path
from agvplan.planners.base import get_planner

__all__ = [
    "PROTOCOL", "NoProgress", "Progress", "RowWriter", "csv_cell", "execute", "mean", "pct",
    "protocol_params", "write_csv_atomic",
]

#: SPEC 3: m = 100 ants, K = 150 iterations, Q = 1, Theta = 10 (the protocol of every figure).
PROTOCOL: dict[str, Any] = {"ants": 100, "iterations": 150, "Q": 1.0, "theta": 10}

T = TypeVar("T")
R = TypeVar("R")


class Progress(Protocol):
    """Progress reporting: ``task(label, total)`` returns a function called once per run."""

    def task(self, label: str, total: int) -> Callable[[], None]: ...


class NoProgress:
    """Progress reporting that reports nothing."""

    def task(self, label: str, total: int) -> Callable[[], None]:
        return lambda: None


def protocol_params(algorithm: str) -> dict[str, Any]:
    """The SPEC 3 protocol values for ``algorithm``: none unless it is a ``colony``, then the
    ones its parameters define (Theta only for IACA-ADPA)."""
    cls = get_planner(algorithm)
    if "colony" not in cls.capabilities:
        return {}
    return {k: v for k, v in PROTOCOL.items() if k in cls.Params.model_fields}


def mean(values: Iterable[float | None]) -> float | None:
    """Mean of the finite values (``None`` when there is none)."""
    vals = [float(v) for v in values if v is not None and not math.isnan(v)]
    return sum(vals) / len(vals) if vals else None


def execute(
    fn: Callable[[T], R], jobs: Sequence[T], workers: int = 1,
    advance: Callable[[], None] | None = None,
) -> Iterator[R]:
    """Apply ``fn`` to ``jobs`` and yield the results in job order.

    With ``workers > 1`` the jobs run in a process pool; since every job is seeded on its own,
    the results are the same for any worker count. An interrupted run cancels pending jobs.
    """
    advance = advance or (lambda: None)
    if workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            out = fn(job)
            advance()
            yield out
        return
    methods = mp.get_all_start_methods()
    ctx = mp.get_context("fork" if "fork" in methods else "spawn")
    pool = ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=ctx)
    try:
        futures = [pool.submit(fn, job) for job in jobs]
        for fut in futures:
            out = fut.result()
            advance()
            yield out
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def csv_cell(value: Any) -> str:
    """A CSV field: empty for None/NaN, JSON for lists and dicts, ``repr`` for floats."""
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(value, separators=(",", ":"))
    return str(value)


class RowWriter:
    """A CSV file written and flushed row by row, so an interrupted run keeps finished rows."""

    def __init__(self, path: Path, columns: Sequence[str]) -> None:
        self.columns = tuple(columns)
        self._f = open(path, "w", newline="", encoding="utf-8")  # noqa: SIM115
        self._w = csv.writer(self._f)
        self._w.writerow(self.columns)
        self._f.flush()

    def write(self, row: dict[str, Any]) -> None:
        self._w.writerow([csv_cell(row.get(c)) for c in self.columns])
        self._f.flush()

    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> RowWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_csv_atomic(path: Path, columns: Sequence[str], rows: Iterable[dict[str, Any]]) -> None:
    """Write a whole CSV file atomically (:func:`agvplan.io.atomic.atomic_path`)."""
    with atomic_path(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for row in rows:
            w.writerow([csv_cell(row.get(c)) for c in columns])


# ------------------------------------------------------------------------------------ summary
def pct(v: float | None, digits: int = 0) -> str:
    """``v`` as a percentage with ``digits`` decimals (``–`` for None)."""
    if v is None:
        return "–"
    v = 0.0 if abs(v) < 1e-12 else v  # float noise of equal-length paths
    return f"{100 * v:.{digits}f} %"
