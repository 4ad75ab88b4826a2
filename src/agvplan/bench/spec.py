"""Experiment specs: a YAML file -> a validated, fully expanded list of runs with stable keys.

A spec names maps, start-goal pairs, algorithms with parameter grids, seeds and a per-run time
limit. :func:`load_spec` validates everything (maps load, pairs are legal, every
algorithm/parameter combination instantiates) *before* any run starts; a problem raises
:class:`~agvplan.errors.InputError` whose message starts with the spec file and the field, e.g.
``quick.yaml: algorithms[1].params: unknown parameter 'antz' for algorithm 'taca'``.

Paths
-----
Relative paths are relative to the spec file. ``${VAR}`` is replaced by the environment variable
``VAR``; ``${AGVPLAN_SHARED_DATA}``, when unset, defaults to the first ``shared/data`` directory
found in an ancestor of the spec file's directory (``shared/data`` beside the checkout for the
specs in ``benchmarks/specs/``). ``builtin:NAME`` is a shipped 20x20 map.

Example
-------
A planner sweep (``kind: plan``, the default; see ``benchmarks/specs/quick.yaml``)::

    name: demo
    maps:
      - builtin:classic
      - path: ${AGVPLAN_SHARED_DATA}/movingai/grid/dao/arena.map
        pairs: [{scen: auto, buckets: "2:13:3", per_bucket: 1}]
    pairs: [{paper: true}, {random: 2, seed: 0}, {start: [0, 1], goal: [18, 19]}]
    algorithms:
      - name: astar
      - {name: iaca-adpa, params: {ants: 40, iterations: 80}, grid: {theta: [5, 10]}}
    seeds: 5            # or a list [0, 3, 7]; A* runs once per pair (it ignores the seed)
    time_limit: 30      # passed to every colony as its time_limit parameter

A fleet sweep (``kind: fleet``; the first ``agents`` rows of each MAPF scen)::

    kind: fleet
    connectivity: 4
    fleets:
      - map: ${AGVPLAN_SHARED_DATA}/movingai/mapf/random-32-32-10/random-32-32-10.map
        scen: ${AGVPLAN_SHARED_DATA}/movingai/mapf/random-32-32-10/*-random-[1-5].scen
        agents: [5, 10, 20]
    algorithms:
      - name: sipp
      - {name: itw, params: {planner: iaca-adpa+, planner_params: {ants: 20}}}
    seeds: 3

A moving-obstacle sweep (``kind: dynamic``; :func:`agvplan.dynamic.simulate` per run, see
``benchmarks/specs/dynamic.yaml``)::

    kind: dynamic
    scenarios:
      - scenarios/*.yaml                    # scenario files, relative to this spec
      - generate: {kind: head-on, count: 25, seed: 0, map: builtin:classic}
      - generate: {kind: random, count: 25, seed: 1, map: maps/warehouse.map, radius: 3}
    algorithms:                             # optional: override each scenario's global planner
      - {name: iaca-adpa, params: {ants: 10, iterations: 10}}
      - {name: astar}
    seeds: 3                                # the run seed (PSO, re-planning) of each simulation

Without ``algorithms`` every scenario runs with its own ``planner:``. The scenario's planner
seed (which fixes its global path P, and for generated scenarios the obstacles' timing) is kept;
``seeds`` set the simulation's run seed. ``connectivity``/``corner_cutting`` apply to the maps
of ``generate`` entries (scenario files carry their own).

Run key
-------
``sha256`` of the canonical JSON of (map content hash, start, goal, algorithm, the resolved
parameters -- every parameter the planner will use, defaults included --, seed, code version),
first 32 hex digits. The code version (:func:`code_version`) is the package version and the
planner's ``version``, bumped when its results change, so a changed default or engine never lets
an old row answer a new run. The map content hash covers the occupancy and the move model, so a
renamed or moved map keeps its keys. A dynamic run's key hashes the scenario's content instead of
start/goal (:func:`dynamic_key`: AGV, obstacles, window with every default, PSO, planner after
the override, max steps; not its name, description or map reference). Fleet runs hash the
``plan_fleet`` parameters as given (they have no typed record yet) and the code version.
"""

from __future__ import annotations

import glob
import hashlib
import itertools
import json
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numba
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from agvplan.api import PAPER_GOAL, PAPER_START, builtin_map
from agvplan.errors import InputError
from agvplan.grid import GridMap
from agvplan.io.maps import load_map
from agvplan.io.movingai import read_scen
from agvplan.io.yamlfile import read_yaml_mapping
from agvplan.planners.base import get_planner, make_planner
from agvplan.protocol import protocol_params

__all__ = [
    "AlgorithmSpec",
    "GenerateSpec",
    "FleetSpec",
    "Experiment",
    "MapInfo",
    "PairSource",
    "RunSpec",
    "SpecModel",
    "dynamic_key",
    "expand_spec",
    "fleet_key",
    "load_spec",
    "map_hash",
    "run_key",
]

_SHARED_VAR = "AGVPLAN_SHARED_DATA"


# --------------------------------------------------------------------------- the YAML schema
class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class PairSource(_Strict):
    """One source of start-goal pairs: a ``.scen`` selection, one explicit pair, or random pairs.

    Exactly one of ``scen``, ``start`` (with ``goal``), ``paper`` or ``random`` must be given.
    ``scen: auto`` means ``<map file>.scen`` beside the map (the MovingAI naming).
    ``rows`` (list of 0-based data rows or a slice string ``"a:b[:step]"``) and ``buckets`` (list
    or ``"a:b"``) filter the scen rows; ``per_bucket`` keeps the first k rows of each bucket.
    ``random: N`` draws N reachable free start/goal pairs per map with generator ``seed``.
    """

    scen: str | None = None
    rows: list[int] | str | None = None
    buckets: list[int] | str | None = None
    per_bucket: int | None = Field(default=None, ge=1)
    start: tuple[int, int] | None = None
    goal: tuple[int, int] | None = None
    paper: bool | None = None
    random: int | None = Field(default=None, ge=1, le=100_000)
    seed: int = Field(default=0, ge=0)

    @model_validator(mode="after")
    def _one_kind(self) -> PairSource:
        kinds = [
            k
            for k, on in (
                ("scen", self.scen is not None),
                ("start/goal", self.start is not None or self.goal is not None),
                ("paper", bool(self.paper)),
                ("random", self.random is not None),
            )
            if on
        ]
        if len(kinds) != 1:
            raise ValueError(
                "give exactly one of scen, start+goal, paper: true, random: N "
                f"(got {', '.join(kinds) or 'none'})"
            )
        if kinds[0] == "start/goal" and (self.start is None or self.goal is None):
            raise ValueError("an explicit pair needs both start and goal")
        if kinds[0] != "scen" and (self.rows, self.buckets, self.per_bucket) != (None,) * 3:
            raise ValueError("rows/buckets/per_bucket only apply to a scen source")
        return self


class MapSpec(_Strict):
    """A map path/glob (or ``builtin:NAME``) with optional pairs overriding the spec's ``pairs``."""

    path: str
    pairs: list[PairSource] | None = None


class AlgorithmSpec(_Strict):
    """A registered planner with fixed ``params`` and a ``grid`` of values to sweep (cartesian)."""

    name: str
    label: str | None = None
    #: start from the SPEC 3 protocol values the planner takes (``protocol_params``; ``params``
    #: and ``grid`` override them): the protocol is written once, in protocol.py
    protocol: bool = False
    params: dict[str, Any] = Field(default_factory=dict)
    grid: dict[str, list[Any]] = Field(default_factory=dict)
    time_limit: float | None = Field(default=None, gt=0)


class FleetSpec(_Strict):
    """A multi-AGV instance family: the first ``agents`` rows of each MAPF ``.scen`` on ``map``."""

    map: str
    scen: str
    agents: list[int] = Field(min_length=1)


class GenerateSpec(_Strict):
    """Scenarios built by :func:`agvplan.dynamic.generate.generate_scenarios` (SPEC 7.5)."""

    kind: Literal["head-on", "side", "unreachable", "random"]
    count: int = Field(ge=1, le=10_000)
    seed: int = Field(default=0, ge=0)
    map: str = "builtin:classic"
    radius: int = Field(default=3, ge=1, le=50)


class ScenarioSource(_Strict):
    """One ``scenarios:`` entry given as a mapping: ``path`` (file or glob) or ``generate``."""

    path: str | None = None
    generate: GenerateSpec | None = None

    @model_validator(mode="after")
    def _one_kind(self) -> ScenarioSource:
        if (self.path is None) == (self.generate is None):
            raise ValueError("give exactly one of path or generate")
        return self


class SpecModel(_Strict):
    """The top level of a spec file (see the module docstring and ``benchmarks/specs/``).

    ``kind: plan`` (default) sweeps single-AGV planners over ``maps`` x ``pairs``;
    ``kind: fleet`` sweeps :func:`agvplan.fleet.plan_fleet` methods (``itw``, ``sipp``,
    ``independent``, given as ``algorithms`` with ``plan_fleet`` keyword ``params``) over
    ``fleets``; ``kind: dynamic`` simulates moving-obstacle ``scenarios`` (files or generated),
    optionally with the global planners of ``algorithms``.
    """

    name: str = "experiment"
    description: str = ""
    kind: Literal["plan", "fleet", "dynamic"] = "plan"
    maps: list[str | MapSpec] = Field(default_factory=list)
    fleets: list[FleetSpec] = Field(default_factory=list)
    #: ``kind: dynamic``: scenario paths/globs (strings) or ``{path: ...}`` / ``{generate: ...}``
    #: mappings (validated entry by entry, so an error names the entry).
    scenarios: list[Any] = Field(default_factory=list)
    pairs: list[PairSource] = Field(default_factory=list)
    connectivity: Literal[4, 8] = 8
    corner_cutting: bool = False
    algorithms: list[AlgorithmSpec] | None = Field(default=None, min_length=1)
    seeds: int | list[int] = 1
    time_limit: float | None = Field(default=None, gt=0)
    batch_size: int | None = Field(default=None, ge=1, le=1000)
    history: bool = True


# --------------------------------------------------------------------------- expanded form
@dataclass(frozen=True)
class MapInfo:
    """A loaded map of the experiment."""

    name: str
    source: str
    hash: str
    grid: GridMap = field(repr=False, compare=False)


@dataclass(frozen=True)
class RunSpec:
    """One run: everything that determines its result, plus descriptive extras.

    For ``kind == "fleet"`` runs ``start``/``goal`` are the first AGV's and ``agents`` holds
    every AGV's ``(start, goal)``; ``algorithm`` is the ``plan_fleet`` method. For
    ``kind == "dynamic"`` runs ``scenario`` is the scenario document with the planner override
    applied, ``source`` its name and ``family`` its group in the report (the name without a
    trailing ``-NNN``, e.g. ``head-on``).
    """

    key: str
    map_index: int
    start: tuple[int, int]
    goal: tuple[int, int]
    algorithm: str
    label: str
    params: dict[str, Any]
    seed: int
    bucket: int | None = None
    scen_optimal: float | None = None
    kind: str = "plan"
    agents: tuple[tuple[tuple[int, int], tuple[int, int]], ...] | None = None
    source: str | None = None
    scenario: dict[str, Any] | None = field(default=None, repr=False)
    family: str | None = None
    #: :func:`code_version` of the code that produces the run's result (part of its key)
    code_version: str = ""
    #: ``kind == "scen"`` (``agvplan scen``): the 0-based scen row
    row: int | None = None


@dataclass
class Experiment:
    """A validated spec: its maps and its runs in a fixed order."""

    name: str
    spec: dict[str, Any]
    spec_hash: str
    source: str
    maps: list[MapInfo]
    runs: list[RunSpec]
    batch_size: int | None
    history: bool

    @property
    def algorithms(self) -> list[str]:
        """Distinct single-AGV planner names used by the runs (fleet runs: their planner)."""
        names = []
        for r in self.runs:
            if r.kind == "fleet":
                names += ["astar", str(r.params.get("planner", "iaca-adpa"))]
            elif r.kind == "dynamic":
                names += [r.algorithm, "pso"]
            else:
                names.append(r.algorithm)
        return list(dict.fromkeys(names))


# --------------------------------------------------------------------------- keys
def map_hash(grid: GridMap) -> str:
    """Content hash of a map: shape, occupancy and move model (not its name or path)."""
    h = hashlib.sha256()
    h.update(f"{grid.height}x{grid.width};c{grid.connectivity};cc{int(grid.corner_cutting)};".encode())
    h.update(np.packbits(grid.blocked, axis=None).tobytes())
    return h.hexdigest()


def fleet_key(
    map_digest: str,
    agents: Sequence[tuple[tuple[int, int], tuple[int, int]]],
    method: str,
    params: dict[str, Any],
    seed: int,
    code: str = "",
) -> str:
    """Stable key of one fleet run: like :func:`run_key` with every AGV's start and goal."""
    payload = {
        "kind": "fleet",
        "map": map_digest,
        "agents": [[int(s[0]), int(s[1]), int(g[0]), int(g[1])] for s, g in agents],
        "algorithm": method,
        "params": params,
        "seed": int(seed),
        "code": code,
    }
    return hashlib.sha256(_canonical(payload).encode()).hexdigest()[:32]


def dynamic_key(
    map_digest: str, content: dict[str, Any], algorithm: str, params: dict[str, Any], seed: int,
    code: str = "",
) -> str:
    """Stable key of one dynamic run: the map hash, the scenario ``content`` (its document
    without name, description and map reference, planner override applied, every window
    default included), planner, resolved params, run seed and code version."""
    payload = {
        "kind": "dynamic",
        "map": map_digest,
        "scenario": content,
        "algorithm": algorithm,
        "params": params,
        "seed": int(seed),
        "code": code,
    }
    return hashlib.sha256(_canonical(payload).encode()).hexdigest()[:32]


def _default_params(algorithm: str) -> dict[str, Any]:
    """The global planner's parameters of a scenario that names none (see
    :data:`agvplan.dynamic.simulate.DEFAULT_PLANNER_PARAMS`)."""
    from agvplan.dynamic.simulate import DEFAULT_PLANNER, DEFAULT_PLANNER_PARAMS

    return dict(DEFAULT_PLANNER_PARAMS) if algorithm == DEFAULT_PLANNER else {}


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def run_key(
    map_digest: str,
    start: tuple[int, int],
    goal: tuple[int, int],
    algorithm: str,
    params: dict[str, Any],
    seed: int,
    code: str = "",
) -> str:
    """Stable key of one run (32 hex digits of a sha256, see the module docstring).

    ``params`` are the resolved parameters (defaults included) and ``code`` the
    :func:`code_version`, so a changed default or engine never reuses an old row.
    """
    payload = {
        "map": map_digest,
        "start": [int(start[0]), int(start[1])],
        "goal": [int(goal[0]), int(goal[1])],
        "algorithm": algorithm,
        "params": params,
        "seed": int(seed),
        "code": code,
    }
    return hashlib.sha256(_canonical(payload).encode()).hexdigest()[:32]


def code_version(*planners: str) -> str:
    """The code version of a run: the package version and each planner's ``version``.

    >>> import agvplan
    >>> code_version("astar") == f"agvplan {agvplan.__version__}; astar v1"
    True
    """
    from agvplan import __version__

    parts = [f"agvplan {__version__}"]
    parts += [f"{name} v{get_planner(name).version}" for name in dict.fromkeys(planners)]
    return "; ".join(parts)


def resolved_params(algorithm: str, params: dict[str, Any]) -> dict[str, Any]:
    """Every parameter of ``algorithm`` as the run will use it (defaults included), as JSON.

    >>> resolved_params("iaca-adpa", {"ants": 10})["iterations"]
    150
    """
    return make_planner(algorithm, **params).params.model_dump(mode="json")


# --------------------------------------------------------------------------- helpers
def _expand_vars(text: str, base: Path, where: str) -> str:
    def sub(m: re.Match[str]) -> str:
        var = m.group(1)
        val = os.environ.get(var)
        if val:
            return val
        if var == _SHARED_VAR:
            for anc in [base, *base.parents]:
                cand = anc / "shared" / "data"
                if cand.is_dir():
                    return str(cand)
            raise InputError(f"{where}: ${{{var}}} is not set and no shared/data above {base}")
        raise InputError(f"{where}: environment variable {var} is not set")

    return re.sub(r"\$\{([A-Za-z_][A-Za-z0-9_]*)\}", sub, text)


def _resolve_paths(pattern: str, base: Path, where: str) -> list[Path]:
    text = _expand_vars(pattern, base, where)
    p = Path(text).expanduser()
    if not p.is_absolute():
        p = base / p
    if glob.has_magic(str(p)):
        found = sorted(Path(s) for s in glob.glob(str(p), recursive=True) if Path(s).is_file())
        if not found:
            raise InputError(f"{where}: no file matches {pattern!r}")
        return found
    if not p.exists():
        raise InputError(f"{where}: file not found: {p}")
    return [p]


def _select(spec: list[int] | str | None, n_or_values: list[int], where: str) -> list[int]:
    """Rows/buckets selection from a list or a ``"a:b[:step]"`` slice over ``n_or_values``."""
    if spec is None:
        return list(n_or_values)
    if isinstance(spec, str):
        parts = spec.split(":")
        if not 1 <= len(parts) <= 3:
            raise InputError(f"{where}: expected 'a:b' or 'a:b:step', got {spec!r}")
        try:
            nums = [int(x) if x.strip() else None for x in parts]
        except ValueError:
            raise InputError(f"{where}: expected 'a:b' or 'a:b:step', got {spec!r}") from None
        if len(nums) == 1:
            nums = [nums[0], None if nums[0] is None else nums[0] + 1]
        if len(nums) == 3 and nums[2] is not None and nums[2] <= 0:
            raise InputError(f"{where}: step must be positive in {spec!r}")
        lo, hi = nums[0], nums[1]
        step = nums[2] if len(nums) == 3 and nums[2] else 1
        lo = 0 if lo is None else lo
        hi = max(n_or_values, default=-1) + 1 if hi is None else hi
        return [v for v in n_or_values if lo <= v < hi and (v - lo) % step == 0]
    return list(spec)


@numba.njit(cache=True)
def _components(table: np.ndarray, free: np.ndarray) -> np.ndarray:  # pragma: no cover - numba
    """Connected-component label of every cell under the move table (-1 for blocked cells)."""
    n = table.shape[0]
    labels = np.full(n, -1, np.int32)
    stack = np.empty(n, np.int32)
    comp = 0
    for s in range(n):
        if not free[s] or labels[s] != -1:
            continue
        labels[s] = comp
        top = 0
        stack[top] = s
        top += 1
        while top > 0:
            top -= 1
            c = stack[top]
            for d in range(table.shape[1]):
                nb = table[c, d]
                if nb >= 0 and labels[nb] == -1:
                    labels[nb] = comp
                    stack[top] = nb
                    top += 1
        comp += 1
    return labels


def random_pairs(
    grid: GridMap, n: int, seed: int, digest: str | None = None
) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """``n`` random (start, goal) pairs of distinct free cells with a path between them.

    The generator is seeded with ``(seed, map content hash)`` so the pairs of a map do not depend
    on its position in the spec. Start is uniform over free cells in components of >= 2 cells,
    goal uniform over the other cells of the start's component.
    """
    digest = digest or map_hash(grid)
    labels = _components(grid.neighbor_table(), ~grid.blocked.reshape(-1))
    counts = np.bincount(labels[labels >= 0]) if np.any(labels >= 0) else np.zeros(0, np.int64)
    ok = np.flatnonzero((labels >= 0) & (counts[np.maximum(labels, 0)] >= 2))
    if ok.size == 0:
        raise InputError(f"map {grid.name!r}: no two connected free cells for random pairs")
    order = np.argsort(labels, kind="stable")
    first = np.searchsorted(labels[order], np.arange(counts.size))
    rng = np.random.default_rng([int(seed), int(digest[:12], 16)])
    pairs = []
    for _ in range(n):
        s = int(ok[rng.integers(ok.size)])
        lab = labels[s]
        members = order[first[lab] : first[lab] + counts[lab]]
        g = s
        while g == s:
            g = int(members[rng.integers(members.size)])
        pairs.append((grid.cell(s), grid.cell(g)))
    return pairs


def _read_yaml(path: Path) -> dict[str, Any]:
    return read_yaml_mapping(path, "spec")


def _loc(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part in ("str", "MapSpec", "list[int]", "int") or "[" in str(part):
            continue  # union member tags pydantic inserts
        else:
            out += f".{part}" if out else str(part)
    return out or "spec"


def load_spec(path: str | Path, data: dict[str, Any] | None = None) -> Experiment:
    """Read, validate and expand a YAML spec (``data`` overrides the file's content)."""
    path = Path(path).resolve()
    raw = _read_yaml(path) if data is None else data
    return expand_spec(raw, base=path.parent, source=str(path))


def expand_spec(raw: dict[str, Any], base: Path, source: str = "<spec>") -> Experiment:
    """Validate a spec mapping and expand it into runs (see :func:`load_spec`)."""
    label = Path(source).name
    try:
        spec = SpecModel.model_validate(raw)
    except ValidationError as exc:
        err = exc.errors()[0]
        msg = err.get("msg", "invalid")
        if err.get("type") == "extra_forbidden":
            msg = "unknown field"
        raise InputError(f"{label}: {_loc(tuple(err.get('loc', ())))}: {msg}") from None

    def fail(where: str, exc: Exception | str) -> InputError:
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        return InputError(f"{label}: {where}: {text}" if where else f"{label}: {text}")

    # seeds
    seeds = list(range(spec.seeds)) if isinstance(spec.seeds, int) else list(spec.seeds)
    if not seeds or any(s < 0 for s in seeds):
        raise fail("seeds", "need a positive count or a list of non-negative integers")
    if len(set(seeds)) != len(seeds):
        raise fail("seeds", "duplicate seeds")

    if spec.kind == "dynamic":
        return _expand_dynamic(spec, seeds, base, source, label, fail)
    if spec.scenarios:
        raise fail("scenarios", "only for kind: dynamic")
    if spec.algorithms is None:
        raise fail("algorithms", "Field required")
    if spec.kind == "fleet":
        return _expand_fleet(spec, seeds, base, source, label, fail)
    if not spec.maps:
        raise fail("maps", "List should have at least 1 item after validation, not 0")
    if spec.fleets:
        raise fail("fleets", "only for kind: fleet")

    # algorithms: planner exists, every grid point instantiates
    algo_runs = _planner_configs(spec.algorithms, spec.time_limit, fail)

    # maps and their pairs
    maps: list[MapInfo] = []
    map_pairs: list[list[tuple[tuple[int, int], tuple[int, int], int | None, float | None]]] = []
    for i, entry in enumerate(spec.maps):
        where = f"maps[{i}]"
        mspec = MapSpec(path=entry) if isinstance(entry, str) else entry
        sources = mspec.pairs if mspec.pairs is not None else spec.pairs
        pwhere = f"{where}.pairs" if mspec.pairs is not None else "pairs"
        if not sources:
            raise fail(pwhere, "no start-goal pairs (give pairs: at the top or per map)")
        moves: dict[str, Any] = {"connectivity": spec.connectivity, "corner_cutting": spec.corner_cutting}
        if mspec.path.startswith("builtin:"):
            try:
                files: list[Path | None] = [None]
                grids = [builtin_map(mspec.path.removeprefix("builtin:"), **moves)]
            except InputError as exc:
                raise fail(f"{where}", exc) from None
        else:
            try:
                paths = _resolve_paths(mspec.path, base, where)
            except InputError as exc:
                raise InputError(f"{label}: {exc}") from None
            files = list(paths)
            grids = []
            for path in paths:
                try:
                    grids.append(load_map(path, **moves))
                except InputError as exc:
                    raise fail(where, exc) from None
        for f, grid in zip(files, grids, strict=True):
            digest = map_hash(grid)
            src = mspec.path if f is None else str(f)
            maps.append(MapInfo(grid.name, src, digest, grid))
            pairs = []
            for j, ps in enumerate(sources):
                pairs += _pairs(ps, grid, f, digest, base, f"{pwhere}[{j}]", fail)
            map_pairs.append(pairs)

    runs: list[RunSpec] = []
    seen: set[str] = set()
    resolved = [resolved_params(name, params) for name, _, params in algo_runs]
    for mi, (info, pairs) in enumerate(zip(maps, map_pairs, strict=True)):
        for start, goal, bucket, opt in pairs:
            for (name, tag, params), full in zip(algo_runs, resolved, strict=True):
                stochastic = "stochastic" in get_planner(name).capabilities
                run_seeds = seeds if stochastic else [0]
                for seed in run_seeds:
                    key = run_key(info.hash, start, goal, name, full, seed,
                                  code_version(name))
                    if key in seen:
                        continue  # the same run listed twice (e.g. overlapping globs)
                    seen.add(key)
                    runs.append(RunSpec(key, mi, start, goal, name, tag, params, seed, bucket, opt,
                                        code_version=code_version(name)))
    return _experiment(spec, source, maps, runs)


def _planner_configs(
    algorithms: list[AlgorithmSpec], time_limit: float | None, fail: Any
) -> list[tuple[str, str, dict[str, Any]]]:
    """(planner name, label, coerced params) of every grid point; each one instantiates."""
    algo_runs: list[tuple[str, str, dict[str, Any]]] = []
    for i, alg in enumerate(algorithms):
        where = f"algorithms[{i}]"
        try:
            cls = get_planner(alg.name)
        except InputError as exc:
            raise fail(f"{where}.name", exc) from None
        for gname, values in alg.grid.items():
            if not values:
                raise fail(f"{where}.grid.{gname}", "empty list of values")
            if gname in alg.params:
                raise fail(f"{where}.grid.{gname}", "also given in params")
        names = list(alg.grid)
        limit = alg.time_limit if alg.time_limit is not None else time_limit
        takes_limit = "anytime" in cls.capabilities
        base = protocol_params(alg.name) if alg.protocol else {}
        for combo in itertools.product(*(alg.grid[n] for n in names)):
            given = {**base, **alg.params, **dict(zip(names, combo, strict=True))}
            if takes_limit and limit is not None and "time_limit" not in given:
                given["time_limit"] = float(limit)
            try:
                planner = cls(**given)
            except InputError as exc:
                field_ = "grid" if any(n in str(exc) for n in names) else "params"
                raise fail(f"{where}.{field_}", exc) from None
            dumped = planner.params.model_dump(mode="json")
            params = {k: dumped[k] for k in sorted(given)}
            tag = alg.label or alg.name
            if names:
                tag += "[" + ",".join(f"{n}={v}" for n, v in zip(names, combo, strict=True)) + "]"
            algo_runs.append((alg.name, tag, params))
    return algo_runs


def _experiment(spec: SpecModel, source: str, maps: list[MapInfo], runs: list[RunSpec]) -> Experiment:
    dumped_spec = spec.model_dump(mode="json")
    spec_hash = hashlib.sha256(_canonical(dumped_spec).encode()).hexdigest()[:16]
    return Experiment(
        spec.name, dumped_spec, spec_hash, source, maps, runs, spec.batch_size, spec.history
    )


def _grid_combos(alg: AlgorithmSpec) -> list[tuple[dict[str, Any], str]]:
    names = list(alg.grid)
    out = []
    for combo in itertools.product(*(alg.grid[n] for n in names)):
        given = {**alg.params, **dict(zip(names, combo, strict=True))}
        tag = alg.label or alg.name
        if names:
            tag += "[" + ",".join(f"{n}={v}" for n, v in zip(names, combo, strict=True)) + "]"
        out.append((given, tag))
    return out


def _check_fleet_params(params: dict[str, Any]) -> None:
    """Validate ``plan_fleet`` keyword parameters against :class:`FleetConfig` (names, types,
    ranges, choices) plus ``planner_params`` against the spatial planner."""
    from agvplan.fleet.config import FleetConfig
    from agvplan.options import build_options

    fleet = {k: v for k, v in params.items() if k != "planner_params"}
    cfg = build_options(FleetConfig, "fleet", fleet)
    pp = params.get("planner_params") or {}
    if not isinstance(pp, dict):
        raise InputError(f"planner_params must be a mapping, got {pp!r}")
    get_planner(cfg.planner)(**pp)


def _expand_fleet(
    spec: SpecModel, seeds: list[int], base: Path, source: str, label: str, fail: Any
) -> Experiment:
    """Expand a ``kind: fleet`` spec: (fleet instance x method config x seed)."""
    from agvplan.fleet import METHODS, AgentSpec, make_instance

    if not spec.fleets:
        raise fail("fleets", "a fleet spec needs at least one entry")
    if spec.maps or spec.pairs:
        raise fail("maps" if spec.maps else "pairs", "not used by kind: fleet (give fleets)")
    configs: list[tuple[str, str, dict[str, Any]]] = []
    assert spec.algorithms is not None  # checked by the caller
    for i, alg in enumerate(spec.algorithms):
        where = f"algorithms[{i}]"
        if alg.name not in METHODS:
            raise fail(f"{where}.name", f"unknown fleet method {alg.name!r}; known: "
                       + ", ".join(METHODS))
        for given, tag in _grid_combos(alg):
            try:
                _check_fleet_params(given)
            except InputError as exc:
                raise fail(f"{where}.{'grid' if alg.grid else 'params'}", exc) from None
            configs.append((alg.name, tag, dict(sorted(given.items()))))
    maps: list[MapInfo] = []
    runs: list[RunSpec] = []
    seen: set[str] = set()
    moves: dict[str, Any] = {"connectivity": spec.connectivity, "corner_cutting": spec.corner_cutting}
    for i, fl in enumerate(spec.fleets):
        where = f"fleets[{i}]"
        try:
            map_file = _resolve_paths(fl.map, base, f"{where}.map")[0]
            scens = _resolve_paths(fl.scen, base, f"{where}.scen")
        except InputError as exc:
            raise InputError(f"{label}: {exc}") from None
        try:
            grid = load_map(map_file, **moves)
        except InputError as exc:
            raise fail(f"{where}.map", exc) from None
        digest = map_hash(grid)
        maps.append(MapInfo(grid.name, str(map_file), digest, grid))
        mi = len(maps) - 1
        for scen in scens:
            try:
                rows = read_scen(scen)
            except InputError as exc:
                raise fail(f"{where}.scen", exc) from None
            for n in fl.agents:
                if not 1 <= n <= len(rows):
                    raise fail(f"{where}.agents", f"{n} AGVs asked, {scen.name} has {len(rows)} rows")
                agents = [AgentSpec(id=r.row, start=r.start, goals=[r.goal]) for r in rows[:n]]
                try:
                    if any((r.map_width, r.map_height) != (grid.width, grid.height)
                           for r in rows[:n]):
                        raise InputError(f"{scen.name} is not for the {grid.width}x{grid.height} "
                                         f"map {grid.name}")
                    make_instance(grid, agents, str(map_file))
                except InputError as exc:
                    raise fail(f"{where}.scen", exc) from None
                pairs = tuple((a.start, a.goal) for a in agents)
                for method, tag, params in configs:
                    code = code_version("astar", str(params.get("planner", "iaca-adpa")))
                    for seed in seeds:
                        key = fleet_key(digest, pairs, method, params, seed, code)
                        if key in seen:
                            continue
                        seen.add(key)
                        runs.append(RunSpec(
                            key, mi, pairs[0][0], pairs[0][1], method, f"{tag} ({n} AGVs)",
                            params, seed, kind="fleet", agents=pairs, source=scen.name,
                            code_version=code,
                        ))
    return _experiment(spec, source, maps, runs)


def _pairs(
    ps: PairSource,
    grid: GridMap,
    file: Path | None,
    digest: str,
    base: Path,
    where: str,
    fail: Any,
) -> list[tuple[tuple[int, int], tuple[int, int], int | None, float | None]]:
    out: list[tuple[tuple[int, int], tuple[int, int], int | None, float | None]] = []
    if ps.scen is not None:
        if ps.scen == "auto":
            if file is None:
                raise fail(f"{where}.scen", "'auto' needs a map file, not a builtin map")
            scen_path = file.with_name(file.name + ".scen")
            if not scen_path.exists():
                raise fail(f"{where}.scen", f"no scen file beside the map: {scen_path}")
        else:
            try:
                scen_path = _resolve_paths(ps.scen, base, f"{where}.scen")[0]
            except InputError as exc:
                raise fail("", exc) from None
        try:
            rows = read_scen(scen_path)
        except InputError as exc:
            raise fail(f"{where}.scen", exc) from None
        idx = _select(ps.rows, list(range(len(rows))), f"{where}.rows")
        bad = [r for r in idx if not 0 <= r < len(rows)]
        if bad:
            raise fail(f"{where}.rows", f"row {bad[0]} out of range (scen has {len(rows)} rows)")
        chosen = [rows[r] for r in idx]
        buckets = sorted({r.bucket for r in chosen})
        keep = set(_select(ps.buckets, buckets, f"{where}.buckets"))
        chosen = [r for r in chosen if r.bucket in keep]
        if ps.per_bucket is not None:
            count: dict[int, int] = {}
            sel = []
            for r in chosen:
                count[r.bucket] = count.get(r.bucket, 0) + 1
                if count[r.bucket] <= ps.per_bucket:
                    sel.append(r)
            chosen = sel
        if not chosen:
            raise fail(where, f"the selection from {scen_path.name} is empty")
        for r in chosen:
            if (r.map_width, r.map_height) != (grid.width, grid.height):
                raise fail(
                    f"{where}.scen",
                    f"{scen_path.name} is for a {r.map_width}x{r.map_height} map, "
                    f"{grid.name} is {grid.width}x{grid.height}",
                )
            out.append((r.start, r.goal, r.bucket, r.optimal_length))
    elif ps.random is not None:
        try:
            out += [(s, g, None, None) for s, g in random_pairs(grid, ps.random, ps.seed, digest)]
        except InputError as exc:
            raise fail(where, exc) from None
    else:
        if ps.paper:
            start, goal = grid.from_paper(*PAPER_START), grid.from_paper(*PAPER_GOAL)
        else:
            assert ps.start is not None and ps.goal is not None
            start, goal = ps.start, ps.goal
        out.append((start, goal, None, None))
    for s, g, _, _ in out:
        try:
            grid.check_cell(s, "start")
            grid.check_cell(g, "goal")
        except InputError as exc:
            raise fail(where, f"map {grid.name}: {exc}") from None
    return out


def _family(name: str) -> str:
    """Report group of a scenario: its name without a trailing ``-NNN`` (``head-on-003``)."""
    return re.sub(r"[-_]\d+$", "", name) or name


def _dynamic_sources(
    spec: SpecModel, base: Path, label: str, fail: Any
) -> list[tuple[Any, str]]:
    """Every scenario of the ``scenarios:`` entries, validated: ``(Scenario, map source)``."""
    from agvplan.dynamic.generate import generate_scenarios
    from agvplan.dynamic.scenario import load_scenario, parse_scenario

    out: list[tuple[Any, str]] = []
    for i, entry in enumerate(spec.scenarios):
        where = f"scenarios[{i}]"
        if isinstance(entry, str):
            entry = {"path": entry}
        if not isinstance(entry, dict):
            raise fail(where, "expected a path/glob or a mapping with path: or generate:")
        try:
            src = ScenarioSource.model_validate(entry)
        except ValidationError as exc:
            err = exc.errors()[0]
            msg = "unknown field" if err.get("type") == "extra_forbidden" else err.get("msg", "")
            loc = _loc(tuple(err.get("loc", ())))
            raise fail(f"{where}.{loc}" if loc != "spec" else where,
                       msg.removeprefix("Value error, ")) from None
        if src.path is not None:
            try:
                files = _resolve_paths(src.path, base, where)
            except InputError as exc:
                raise InputError(f"{label}: {exc}") from None
            for f in files:
                try:
                    sc = load_scenario(f)
                except InputError as exc:
                    raise fail(where, exc) from None
                if sc.spec.map is not None:
                    msrc = str((f.parent / sc.spec.map).resolve())
                elif sc.spec.builtin is not None:
                    msrc = f"builtin:{sc.spec.builtin}"
                else:
                    msrc = str(f)  # an inline grid:
                out.append((sc, msrc))
            continue
        gen = src.generate
        assert gen is not None
        gwhere = f"{where}.generate"
        moves: dict[str, Any] = {"connectivity": spec.connectivity, "corner_cutting": spec.corner_cutting}
        if gen.map.startswith("builtin:"):
            name = gen.map.removeprefix("builtin:")
            try:
                grid = builtin_map(name, **moves)
            except InputError as exc:
                raise fail(f"{gwhere}.map", exc) from None
            map_ref: dict[str, Any] = {"builtin": name}
            msrc = gen.map
        else:
            try:
                mfile = _resolve_paths(gen.map, base, f"{gwhere}.map")[0]
            except InputError as exc:
                raise InputError(f"{label}: {exc}") from None
            try:
                grid = load_map(mfile, **moves)
            except InputError as exc:
                raise fail(f"{gwhere}.map", exc) from None
            map_ref = {"map": str(mfile)}
            msrc = str(mfile)
        try:
            docs = generate_scenarios(gen.kind, grid, gen.count, map_ref=map_ref, seed=gen.seed,
                                      radius=gen.radius)
            for doc in docs:
                sc = parse_scenario(doc, doc["name"], default_name=doc["name"])
                sc.grid = grid  # the same map object (a path reference would be re-read)
                out.append((sc, msrc))
        except InputError as exc:
            raise fail(gwhere, exc) from None
    return out


def _expand_dynamic(
    spec: SpecModel, seeds: list[int], base: Path, source: str, label: str, fail: Any
) -> Experiment:
    """Expand a ``kind: dynamic`` spec: (scenario x planner config x seed)."""
    if not spec.scenarios:
        raise fail("scenarios", "a dynamic spec needs at least one entry")
    for name in ("maps", "pairs", "fleets"):
        if getattr(spec, name):
            raise fail(name, "not used by kind: dynamic (give scenarios)")
    configs: list[tuple[str, str, dict[str, Any]] | None] = [None]
    if spec.algorithms is not None:
        configs = list(_planner_configs(spec.algorithms, spec.time_limit, fail))
    scenarios = _dynamic_sources(spec, base, label, fail)
    maps: list[MapInfo] = []
    map_index: dict[str, int] = {}
    runs: list[RunSpec] = []
    seen: set[str] = set()
    for sc, msrc in scenarios:
        digest = map_hash(sc.grid)
        if digest not in map_index:
            map_index[digest] = len(maps)
            maps.append(MapInfo(sc.grid.name, msrc, digest, sc.grid))
        mi = map_index[digest]
        doc = sc.spec.model_dump(mode="json")
        for cfg in configs:
            planner = dict(doc["planner"])
            if cfg is None:
                algorithm = planner["algorithm"]
                tag = algorithm
                params = dict(sorted((planner.get("params") or {}).items()))
            else:
                algorithm, tag, params = cfg
                planner.update(algorithm=algorithm, params=params)
            full = {**doc, "planner": planner}
            content = {k: v for k, v in full.items()
                       if k not in ("name", "description", "map", "builtin", "grid")}
            code = code_version(algorithm, "pso")
            full_params = resolved_params(algorithm, params or _default_params(algorithm))
            for seed in seeds:
                key = dynamic_key(digest, content, algorithm, full_params, seed, code)
                if key in seen:
                    continue
                seen.add(key)
                runs.append(RunSpec(
                    key, mi, tuple(sc.start), tuple(sc.goal), algorithm, tag, params, seed,
                    kind="dynamic", source=sc.name, scenario=full, family=_family(sc.name),
                    code_version=code,
                ))
    return _experiment(spec, source, maps, runs)
