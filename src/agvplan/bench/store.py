"""The results store: one SQLite file per output directory, resumable and crash-safe.

``DIR/results.sqlite`` in WAL mode holds the table ``runs`` (one row per run, primary key = the
run key) and ``manifest`` (one row per invocation: versions, git commit, host, CPU, the spec).
Rows are written with ``INSERT OR IGNORE`` in one transaction per finished batch, so a
``kill -9`` loses at most the runs still in flight and a key is never stored twice; a rerun skips
the keys already present (resume). ``DIR/manifest.json`` mirrors the latest manifest row.
Moving-obstacle runs (``kind: dynamic``) fill the columns ``family`` .. ``decision_ms_median``
(reached, steps, collisions, waits, local re-plans, block-and-bypass, global re-plans,
step-asides, extra length, decision time per step) and keep their ``trajectory.json`` document
in ``trajectory`` (unless the spec says ``history: false``); other kinds leave them NULL.
``agvplan scen`` rows (``kind: scen``) fill ``scen_row`` and ``record``, the row's whole JSONL
record, from which :mod:`agvplan.experiments.scen` exports the JSONL.

Load everything into pandas with one line::

    pd.read_sql("select * from runs", sqlite3.connect("DIR/results.sqlite"))
"""

from __future__ import annotations

import csv
import json
import os
import platform
import socket
import sqlite3
import subprocess
import sys
import time
from collections.abc import Iterable, Iterator
from importlib import metadata
from pathlib import Path
from typing import Any

from agvplan.errors import InputError
from agvplan.io.atomic import atomic_path, atomic_write_text

__all__ = ["COLUMNS", "EXPORT_COLUMNS", "Store", "environment", "export_results",
           "MixedVersionsError", "mixed_versions"]

DB_NAME = "results.sqlite"

#: Columns of ``runs`` with their SQLite types, in order.
COLUMNS: tuple[tuple[str, str], ...] = (
    ("key", "TEXT PRIMARY KEY"),
    ("kind", "TEXT"),
    ("spec_hash", "TEXT"),
    ("experiment", "TEXT"),
    ("map", "TEXT"),
    ("map_source", "TEXT"),
    ("map_hash", "TEXT"),
    ("map_width", "INTEGER"),
    ("map_height", "INTEGER"),
    ("map_free", "INTEGER"),
    ("connectivity", "INTEGER"),
    ("corner_cutting", "INTEGER"),
    ("agents", "INTEGER"),
    ("scen", "TEXT"),
    ("start", "TEXT"),
    ("goal", "TEXT"),
    ("bucket", "INTEGER"),
    ("scen_optimal", "REAL"),
    ("algorithm", "TEXT"),
    ("label", "TEXT"),
    ("params", "TEXT"),
    ("seed", "INTEGER"),
    ("status", "TEXT"),
    ("length", "REAL"),
    ("optimal_length", "REAL"),
    ("gap", "REAL"),
    ("turns", "INTEGER"),
    ("turning_angle", "REAL"),
    ("iterations", "INTEGER"),
    ("best_iteration", "INTEGER"),
    ("stable_iteration", "INTEGER"),
    ("runtime_s", "REAL"),
    ("ant_steps", "INTEGER"),
    ("wall_s", "REAL"),
    ("path", "TEXT"),
    ("history", "TEXT"),
    ("metrics", "TEXT"),
    ("worker", "TEXT"),
    ("error", "TEXT"),
    ("finished_at", "REAL"),
    # kind: dynamic (moving obstacles, issue 4 item 4); NULL for other kinds
    ("family", "TEXT"),
    ("reached", "INTEGER"),
    ("steps", "INTEGER"),
    ("collisions", "INTEGER"),
    ("waits", "INTEGER"),
    ("side_waits", "INTEGER"),
    ("local_replans", "INTEGER"),
    ("block_bypass", "INTEGER"),
    ("global_replans", "INTEGER"),
    ("step_asides", "INTEGER"),
    ("extra_length", "REAL"),
    ("decision_ms_mean", "REAL"),
    ("decision_ms_median", "REAL"),
    ("trajectory", "TEXT"),
    # the code version that produced the row (part of its key; NULL in older stores)
    ("code_version", "TEXT"),
    # kind: scen (``agvplan scen``): the scen row and the whole JSONL record; NULL otherwise
    ("scen_row", "INTEGER"),
    ("record", "TEXT"),
)
_NAMES = tuple(c for c, _ in COLUMNS)

#: Columns of ``results.csv`` / ``results.parquet``: the key, the plan JSON's scalar keys, and
#: the run's identity as strings; then the moving-obstacle metrics (empty for other kinds).
EXPORT_COLUMNS = (
    "key", "status", "length", "optimal_length", "gap", "turns", "turning_angle", "iterations",
    "best_iteration", "stable_iteration", "runtime_s", "ant_steps", "algorithm", "label", "params",
    "map", "map_width", "map_height", "start", "goal", "seed", "bucket", "scen_optimal",
    "kind", "agents", "scen", "wall_s", "worker", "error",
    "family", "reached", "steps", "collisions", "waits", "side_waits", "local_replans",
    "block_bypass", "global_replans", "step_asides", "extra_length", "decision_ms_mean",
    "decision_ms_median", "code_version",
)


class Store:
    """A results database in ``out_dir`` (created if needed).

    Parameters
    ----------
    out_dir : path
        The experiment's output directory.
    create : bool
        If ``False``, a missing database raises :class:`InputError` (for export/report).
    """

    def __init__(self, out_dir: str | Path, *, create: bool = True) -> None:
        self.dir = Path(out_dir)
        self.path = self.dir / DB_NAME
        if not create and not self.path.is_file():
            raise InputError(f"no results database in {self.dir} (expected {self.path})")
        if create:
            if self.dir.exists() and not self.dir.is_dir():
                raise InputError(f"output path is not a directory: {self.dir}")
            self.dir.mkdir(parents=True, exist_ok=True)
        try:
            self.conn = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
            self.conn.execute("PRAGMA journal_mode=WAL")
            self.conn.execute("PRAGMA synchronous=NORMAL")
            cols = ", ".join(f"{c} {t}" for c, t in COLUMNS)
            self.conn.execute(f"CREATE TABLE IF NOT EXISTS runs ({cols})")
            have = {r[1] for r in self.conn.execute("PRAGMA table_info(runs)")}
            for c, t in COLUMNS:  # stores written by an older agvplan gain the new columns
                if c not in have:
                    self.conn.execute(f"ALTER TABLE runs ADD COLUMN {c} {t}")
            self.conn.execute(
                "CREATE TABLE IF NOT EXISTS manifest (id INTEGER PRIMARY KEY AUTOINCREMENT, "
                "created_at REAL, spec_hash TEXT, data TEXT)"
            )
        except sqlite3.DatabaseError as exc:
            raise InputError(f"{self.path}: not a results database ({exc})") from None

    # ------------------------------------------------------------------ context manager
    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the connection (committed rows are already durable)."""
        self.conn.close()

    # ------------------------------------------------------------------ runs
    def keys(self) -> set[str]:
        """Keys of the runs stored so far."""
        return {k for (k,) in self.conn.execute("SELECT key FROM runs")}

    def __len__(self) -> int:
        return int(self.conn.execute("SELECT COUNT(*) FROM runs").fetchone()[0])

    def insert(self, rows: Iterable[dict[str, Any]]) -> int:
        """Insert rows in one transaction; existing keys are left unchanged. Returns rows added."""
        values = [tuple(_sql_value(r.get(c)) for c in _NAMES) for r in rows]
        if not values:
            return 0
        marks = ", ".join("?" for _ in _NAMES)
        before = self.conn.total_changes
        self.conn.execute("BEGIN IMMEDIATE")
        try:
            self.conn.executemany(
                f"INSERT OR IGNORE INTO runs ({', '.join(_NAMES)}) VALUES ({marks})", values
            )
            self.conn.execute("COMMIT")
        except BaseException:
            self.conn.execute("ROLLBACK")
            raise
        return self.conn.total_changes - before

    def rows(self, where: str = "", args: tuple[Any, ...] = ()) -> list[dict[str, Any]]:
        """All runs (optionally filtered by an SQL ``where`` clause) as dicts, by key."""
        sql = "SELECT * FROM runs" + (f" WHERE {where}" if where else "") + " ORDER BY key"
        cur = self.conn.execute(sql, args)
        names = [d[0] for d in cur.description]
        return [dict(zip(names, r, strict=True)) for r in cur]

    def iter_rows(self, columns: Iterable[str]) -> Iterator[tuple[Any, ...]]:
        """Selected columns of every run, ordered by key."""
        cols = ", ".join(columns)
        yield from self.conn.execute(f"SELECT {cols} FROM runs ORDER BY key")

    def records(self) -> list[dict[str, Any]]:
        """The ``record`` of every run that has one (``kind: scen``), in the order stored."""
        cur = self.conn.execute("SELECT record FROM runs WHERE record IS NOT NULL ORDER BY rowid")
        return [json.loads(r) for (r,) in cur]

    # ------------------------------------------------------------------ manifest
    def add_manifest(self, data: dict[str, Any]) -> None:
        """Record one invocation and mirror it to ``manifest.json`` (atomically)."""
        text = json.dumps(data, indent=2, sort_keys=True, default=str)
        self.conn.execute(
            "INSERT INTO manifest (created_at, spec_hash, data) VALUES (?, ?, ?)",
            (time.time(), data.get("spec_hash"), text),
        )
        atomic_write_text(self.dir / "manifest.json", text + "\n")

    def manifests(self) -> list[dict[str, Any]]:
        """Every recorded invocation, oldest first."""
        return [json.loads(d) for (d,) in self.conn.execute("SELECT data FROM manifest ORDER BY id")]


def _sql_value(v: Any) -> Any:
    if isinstance(v, (list, tuple, dict)):
        return json.dumps(v, separators=(",", ":"))
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, float) and v != v:  # NaN -> NULL
        return None
    return v


# --------------------------------------------------------------------------- manifest content
def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _git_commit() -> str | None:
    src = Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "-C", str(src), "rev-parse", "HEAD"],
            capture_output=True, text=True, timeout=5, check=False,
        )
        if out.returncode != 0:
            return None
        dirty = subprocess.run(
            ["git", "-C", str(src), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=5, check=False,
        )
        return out.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


def environment() -> dict[str, Any]:
    """agvplan and dependency versions, git commit, host, CPU (for the manifest)."""
    versions: dict[str, str | None] = {}
    for dist in ("agvplan", "numpy", "numba", "pydantic", "dask", "distributed", "pyyaml",
                 "matplotlib", "typer", "rich", "pillow", "pyarrow", "pandas"):
        try:
            versions[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            versions[dist] = None
    return {
        "versions": versions,
        "python": sys.version.split()[0],
        "git_commit": _git_commit(),
        "host": socket.gethostname(),
        "platform": platform.platform(),
        "cpu": _cpu_model(),
        "cpu_count": os.cpu_count(),
    }


# --------------------------------------------------------------------------- export
class MixedVersionsError(InputError):
    """An export would mix rows of one algorithm from different code versions."""


def mixed_versions(store: Store) -> dict[str, list[str]]:
    """Algorithms (``kind/algorithm``) whose stored rows come from more than one code version
    (``unknown``: a row of an older agvplan that recorded none), with those versions."""
    seen: dict[str, set[str]] = {}
    for kind, algorithm, version in store.iter_rows(("kind", "algorithm", "code_version")):
        seen.setdefault(f"{kind or 'plan'}/{algorithm}", set()).add(version or "unknown")
    return {a: sorted(v) for a, v in sorted(seen.items()) if len(v) > 1}


def export_results(out_dir: str | Path, fmt: str = "csv", *, mix_versions: bool = False) -> Path:
    """Write ``DIR/results.csv`` or ``DIR/results.parquet`` (one row per run, atomically).

    Rows of one algorithm from different code versions (an engine changed between two runs
    into the same directory) are not exported together unless ``mix_versions``.
    """
    if fmt not in ("csv", "parquet"):
        raise InputError(f"unknown export format {fmt!r}; use csv or parquet")
    if fmt == "parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise InputError(
                "parquet export needs pyarrow: pip install agvplan[parquet]"
            ) from None
    with Store(out_dir, create=False) as store:
        mixed = mixed_versions(store)
        if mixed and not mix_versions:
            algo, versions = next(iter(mixed.items()))
            raise MixedVersionsError(f"{store.path}: rows of {algo} come from {len(versions)} code "
                             f"versions ({' | '.join(versions)}); not mixing them")
        data = list(store.iter_rows(EXPORT_COLUMNS))
        out = store.dir / f"results.{fmt}"
        if fmt == "csv":
            with atomic_path(out) as tmp, open(tmp, "w", newline="", encoding="utf-8") as fh:
                w = csv.writer(fh)
                w.writerow(EXPORT_COLUMNS)
                w.writerows(["" if v is None else v for v in row] for row in data)
        else:
            cols = list(zip(*data, strict=True)) if data else [()] * len(EXPORT_COLUMNS)
            table = pa.table({n: list(c) for n, c in zip(EXPORT_COLUMNS, cols, strict=True)})
            with atomic_path(out) as tmp:
                pq.write_table(table, tmp)
    return out
