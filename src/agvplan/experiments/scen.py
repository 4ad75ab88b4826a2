"""``agvplan scen`` through ``bench/``: a scen selection as an experiment whose JSONL is an
export of its store.

Each scen row is one run of kind ``scen`` (key: the run key plus the row number, so two rows
with the same start and goal stay two lines). The store sits beside the JSONL in
``FILE.jsonl.store/``; its ``record`` column holds each row's whole JSONL record (the plan JSON
plus ``row``, ``scen_optimal``, ``code_version``, and ``error`` for invalid rows), so
:func:`export_lines` rebuilds the file line for line. Rows run in this process one at a time and
every finished row is committed to the store, then appended to the JSONL and fsynced.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from agvplan.bench.runner import RunSummary, run_experiment
from agvplan.bench.spec import Experiment, MapInfo, RunSpec, map_hash, run_key
from agvplan.bench.store import Store
from agvplan.errors import InputError
from agvplan.grid import GridMap

__all__ = ["check_records", "export_lines", "run_scen", "scen_experiment", "store_dir"]


def store_dir(out: Path) -> Path:
    """The results store beside the JSONL ``out``: ``OUT.store/``."""
    return out.with_name(out.name + ".store")


def scen_experiment(scen_name: str, rows: Sequence[Any], grids: Sequence[GridMap],
                    algorithm: str, params: dict[str, Any], seed: int,
                    version: str) -> Experiment:
    """The experiment of scen ``rows`` (each on its grid) with one planner and seed.

    ``params`` are the planner's resolved parameters (as JSON) and ``version`` its
    :func:`~agvplan.bench.spec.code_version`.
    """
    maps: list[MapInfo] = []
    index: dict[int, int] = {}
    runs = []
    for r, grid in zip(rows, grids, strict=True):
        if id(grid) not in index:
            index[id(grid)] = len(maps)
            maps.append(MapInfo(grid.name, grid.name, map_hash(grid), grid))
        info = maps[index[id(grid)]]
        base = run_key(info.hash, r.start, r.goal, algorithm, params, seed, version)
        key = hashlib.sha256(f"{base} row {r.row}".encode()).hexdigest()[:32]
        runs.append(RunSpec(key, index[id(grid)], tuple(r.start), tuple(r.goal), algorithm,
                            algorithm, params, seed, scen_optimal=r.optimal_length,
                            kind="scen", source=scen_name, code_version=version, row=r.row))
    name = f"scen {scen_name}"
    spec = {"name": name, "scen": scen_name, "algorithm": algorithm,
            "params": params, "seed": seed, "rows": [r.row for r in rows]}
    digest = hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:16]
    return Experiment(name, spec, digest, scen_name, maps, runs, 1, True)


def export_lines(out: Path) -> list[str]:
    """The JSONL lines of the store beside ``out`` (none without a store), in the order run."""
    if not (store_dir(out) / "results.sqlite").is_file():
        return []
    with Store(store_dir(out), create=False) as store:
        return [json.dumps(rec) + "\n" for rec in store.records()]


def check_records(out: Path, lines: Sequence[str], settings: dict[str, Any],
                  version: str) -> set[int]:
    """Rows of the stored ``lines`` (for ``--resume``) after checking that each was written
    with ``settings`` (algorithm, params, seed, connectivity, corner_cutting) and ``version``."""
    done: set[int] = set()
    for n, line in enumerate(lines, start=1):
        rec = json.loads(line)
        same = all(rec.get(k) == v for k, v in settings.items())
        if same and rec.get("code_version") != version:
            raise InputError(
                f"{out}:{n}: written by another code version ({rec.get('code_version')!r}, "
                f"now {version!r}); use another --out or drop --resume")
        if not same:
            raise InputError(
                f"{out}:{n}: written with other settings (algorithm {rec.get('algorithm')!r}, "
                f"seed {rec.get('seed')!r}, params or move model); use another --out or "
                "drop --resume"
            )
        done.add(int(rec["row"]))
    return done


def run_scen(exp: Experiment, out: Path, lines: Sequence[str],
             on_record: Callable[[dict[str, Any]], None]) -> RunSummary:
    """Run ``exp`` into the store beside ``out``; ``out`` is rewritten with the stored
    ``lines`` first (none: a fresh run, the store is reset), then every finished row is
    appended and fsynced, and passed to ``on_record``."""
    from agvplan.io.atomic import atomic_write_text

    if not lines:
        shutil.rmtree(store_dir(out), ignore_errors=True)
    atomic_write_text(out, "".join(lines))
    with out.open("ab", buffering=0) as fh:

        def commit(rows: list[dict[str, Any]]) -> None:
            for row in rows:
                if row.get("record") is None:  # the planner failed: as before, stop the run
                    raise RuntimeError(f"row {row['scen_row']}: {row['error']}")
                _append(fh.fileno(), json.dumps(row["record"]) + "\n")
                on_record(row["record"])

        return run_experiment(exp, store_dir(out), workers=0, batch_size=1, progress=False,
                              on_rows=commit)


def _append(fd: int, line: str) -> None:
    """Append one whole line with (normally) one ``write`` call, then fsync it to disk."""
    import os

    data = memoryview(line.encode("utf-8"))
    while data:
        data = data[os.write(fd, data):]
    os.fsync(fd)
