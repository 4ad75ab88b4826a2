"""Experiment specs (issue 6): expansion, stable keys, pair sources, and validation errors.

Truths used: the .scen files read here with plain string splitting, the oracle Dijkstra of
tests/oracles.py for reachability, the documented key formula, and hand-written bad specs.
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
from pathlib import Path

import pytest
import yaml

from agvplan.bench.spec import load_spec, map_hash, random_pairs, run_key
from agvplan.cli import main
from agvplan.errors import InputError
from agvplan.io.maps import load_map
from oracles import free, read_movingai, shortest

SPECS = Path(__file__).resolve().parents[1] / "benchmarks" / "specs"


def _write(tmp_path: Path, spec: dict, name: str = "spec.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(spec), encoding="utf-8")
    return p


def _scen_rows(path: Path) -> list[list[str]]:
    lines = path.read_text().splitlines()[1:]
    return [ln.split("\t") for ln in lines if ln.strip()]


BASE = {
    "maps": ["builtin:classic"],
    "pairs": [{"start": [0, 1], "goal": [18, 19]}],
    "algorithms": [{"name": "astar"}, {"name": "taca", "params": {"ants": 5, "iterations": 3}}],
    "seeds": 2,
}


# ----------------------------------------------------------------------------- ready-made specs
def test_quick_spec_size_and_shape(shared_env: Path) -> None:
    exp = load_spec(SPECS / "quick.yaml")
    keys = [r.key for r in exp.runs]
    assert len(keys) >= 100
    assert len(set(keys)) == len(keys)
    astar = [r for r in exp.runs if r.algorithm == "astar"]
    colony = [r for r in exp.runs if r.algorithm != "astar"]
    pairs = {(r.map_index, r.start, r.goal) for r in exp.runs}
    assert len(astar) == len(pairs)  # A* is deterministic: one run per pair
    assert len(colony) == len(pairs) * 5 * 8  # five colonies x eight seeds
    assert all("time_limit" not in r.params for r in colony)  # bounded by iterations only


@pytest.mark.parametrize("name", ["paper.yaml", "movingai.yaml"])
def test_ready_made_specs_validate(shared_env: Path, name: str) -> None:
    exp = load_spec(SPECS / name)
    assert len({r.key for r in exp.runs}) == len(exp.runs) > 0


def test_paper_spec_follows_spec_section_3(shared_env: Path) -> None:
    exp = load_spec(SPECS / "paper.yaml")
    colony = [r for r in exp.runs if r.algorithm != "astar"]
    assert {r.start for r in exp.runs} == {(0, 1)} and {r.goal for r in exp.runs} == {(18, 19)}
    assert {r.seed for r in colony} == set(range(20))
    assert all(r.params["ants"] == 100 and r.params["iterations"] == 150 for r in colony)
    assert {"taca", "iaca", "iaca-adpa"} <= {r.algorithm for r in colony}


# ----------------------------------------------------------------------------- pair sources
def test_scen_selection_matches_the_file(shared_env: Path, tmp_path: Path) -> None:
    scen = shared_env / "movingai" / "grid" / "dao" / "arena.map.scen"
    spec = {
        **BASE,
        "maps": [{"path": str(scen.with_suffix("")), "pairs": [
            {"scen": "auto", "buckets": "2:13:3", "per_bucket": 2},
            {"scen": str(scen), "rows": [0, 7, 129]},
        ]}],
        "algorithms": [{"name": "astar"}],
    }
    exp = load_spec(_write(tmp_path, spec))
    rows = _scen_rows(scen)
    want = []
    for b in (2, 5, 8, 11):
        want += [r for r in rows if int(r[0]) == b][:2]
    want += [rows[0], rows[7], rows[129]]
    got = [(r.start, r.goal, r.bucket, r.scen_optimal) for r in exp.runs]
    assert got == [
        ((int(r[4]), int(r[5])), (int(r[6]), int(r[7])), int(r[0]), float(r[8])) for r in want
    ]


def test_random_pairs_are_free_distinct_reachable_and_seeded(shared_env: Path) -> None:
    path = shared_env / "movingai" / "grid" / "dao" / "arena.map"
    blocked = read_movingai(path)
    grid = load_map(path)
    pairs = random_pairs(grid, 6, seed=3)
    assert pairs == random_pairs(grid, 6, seed=3)
    assert pairs != random_pairs(grid, 6, seed=4)
    for s, g in pairs:
        assert s != g and free(blocked, *s) and free(blocked, *g)
        assert math.isfinite(shortest(blocked, s, g))


def test_random_pairs_pick_the_only_connected_component(tmp_path: Path) -> None:
    # a wall splits the map; the left part is one cell, so every pair must be on the right
    (tmp_path / "m.txt").write_text("0 1 0 0 0\n1 1 0 0 0\n0 1 1 1 1\n1 1 0 1 0\n")
    grid = load_map(tmp_path / "m.txt")
    right = {(2, 0), (3, 0), (4, 0), (2, 1), (3, 1), (4, 1)}
    for s, g in random_pairs(grid, 20, seed=0):
        assert s in right and g in right and s != g
    (tmp_path / "w.txt").write_text("0 1\n1 0\n")
    with pytest.raises(InputError, match="no two connected"):
        random_pairs(load_map(tmp_path / "w.txt"), 1, seed=0)


def test_random_pairs_do_not_depend_on_map_order(tmp_path: Path) -> None:
    a = {**BASE, "maps": ["builtin:classic", "builtin:concave_trap"], "pairs": [{"random": 3}]}
    b = {**a, "maps": ["builtin:concave_trap", "builtin:classic"]}
    ka = {r.key for r in load_spec(_write(tmp_path, a, "a.yaml")).runs}
    kb = {r.key for r in load_spec(_write(tmp_path, b, "b.yaml")).runs}
    assert ka == kb


def test_paper_pair_is_cells_21_and_399() -> None:
    exp = load_spec(Path("x.yaml"), {**BASE, "pairs": [{"paper": True}]})
    # SPEC 3: m = 21 and 399 on the 20x20 map, row-major from the top-left, 1-based
    assert {r.start for r in exp.runs} == {((21 - 1) % 20, (21 - 1) // 20)}
    assert {r.goal for r in exp.runs} == {((399 - 1) % 20, (399 - 1) // 20)}


# ----------------------------------------------------------------------------- keys
def test_key_is_the_documented_hash() -> None:
    params = {"iterations": 3, "ants": 5}
    canonical = json.dumps(
        {"algorithm": "taca", "code": "agvplan 9; taca v1", "goal": [18, 19], "map": "abc",
         "params": {"ants": 5, "iterations": 3}, "seed": 7, "start": [0, 1]},
        separators=(",", ":"),
    )
    assert run_key("abc", (0, 1), (18, 19), "taca", params, 7, "agvplan 9; taca v1") == (
        hashlib.sha256(canonical.encode()).hexdigest()[:32]
    )


def test_keys_follow_content_not_path_or_order(tmp_path: Path, shared_env: Path) -> None:
    src = shared_env / "movingai" / "grid" / "dao" / "arena.map"
    shutil.copy(src, tmp_path / "renamed.map")
    spec = {**BASE, "pairs": [{"start": [3, 2], "goal": [10, 9]}]}
    k1 = [r.key for r in load_spec(_write(tmp_path, {**spec, "maps": [str(src)]}, "1.yaml")).runs]
    k2 = [r.key for r in load_spec(_write(tmp_path, {**spec, "maps": ["renamed.map"]}, "2.yaml")).runs]
    assert k1 == k2
    swapped = {**spec, "maps": [str(src)],
               "algorithms": [{"name": "astar"},
                              {"name": "taca", "params": {"iterations": 3, "ants": 5}}]}
    assert [r.key for r in load_spec(_write(tmp_path, swapped, "3.yaml")).runs] == k1
    four = {**spec, "maps": [str(src)], "connectivity": 4}
    assert not set(r.key for r in load_spec(_write(tmp_path, four, "4.yaml")).runs) & set(k1)


def test_keys_change_with_every_ingredient() -> None:
    base = ("h", (0, 1), (18, 19), "taca", {"ants": 5}, 0)
    variants = [
        ("h2", (0, 1), (18, 19), "taca", {"ants": 5}, 0),
        ("h", (1, 1), (18, 19), "taca", {"ants": 5}, 0),
        ("h", (0, 1), (18, 18), "taca", {"ants": 5}, 0),
        ("h", (0, 1), (18, 19), "iaca", {"ants": 5}, 0),
        ("h", (0, 1), (18, 19), "taca", {"ants": 6}, 0),
        ("h", (0, 1), (18, 19), "taca", {"ants": 5}, 1),
    ]
    keys = {run_key(*v) for v in variants} | {run_key(*base)}
    assert len(keys) == len(variants) + 1


def test_map_hash_covers_move_model() -> None:
    from agvplan import builtin_map

    g = builtin_map("classic")
    assert map_hash(g) == map_hash(builtin_map("classic"))
    assert map_hash(g) != map_hash(g.with_moves(corner_cutting=True))
    assert map_hash(g) != map_hash(g.with_blocked([(5, 5)]) if not g.blocked[5, 5] else
                                   g.with_blocked([(6, 6)]))


def test_grid_expands_cartesian_and_coerces_types() -> None:
    spec = {**BASE, "algorithms": [
        {"name": "taca", "params": {"ants": 5.0, "iterations": 3}, "grid": {"alpha": [1, 2],
                                                                           "beta": [3, 4, 5]}},
    ], "seeds": [4], "time_limit": 2}
    exp = load_spec(Path("x.yaml"), spec)
    assert len(exp.runs) == 6
    assert {(r.params["alpha"], r.params["beta"]) for r in exp.runs} == {
        (a, b) for a in (1.0, 2.0) for b in (3.0, 4.0, 5.0)
    }
    assert all(r.params["ants"] == 5 and isinstance(r.params["ants"], int) for r in exp.runs)
    assert all(r.params["time_limit"] == 2.0 and r.seed == 4 for r in exp.runs)


# ----------------------------------------------------------------------------- validation
BAD = [
    ({"algorithms": [{"name": "astar"}, {"name": "tacoo"}]}, "algorithms[1].name",
     "unknown algorithm"),
    ({"maps": ["nothing_here_*.map"]}, "maps[0]", "no file matches"),
    ({"maps": ["missing.map"]}, "maps[0]", "not found"),
    ({"maps": ["builtin:nope"]}, "maps[0]", "unknown built-in map"),
    ({"algorithms": [{"name": "taca", "params": {"antz": 3}}]}, "algorithms[0].params",
     "antz"),
    ({"algorithms": [{"name": "taca", "params": {"ants": -3}}]}, "algorithms[0].params",
     "ants"),
    ({"algorithms": [{"name": "taca", "grid": {"beta": [1, "x"]}}]}, "algorithms[0].grid",
     "beta"),
    ({"algorithms": [{"name": "taca", "grid": {"beta": []}}]}, "algorithms[0].grid.beta",
     "empty"),
    ({"seedz": 3}, "seedz", "unknown field"),
    ({"seeds": [1, 1]}, "seeds", "duplicate"),
    ({"time_limit": -1}, "time_limit", "greater than 0"),
    ({"pairs": [{"start": [0, 1]}]}, "pairs[0]", "both start and goal"),
    ({"pairs": [{"start": [0, 1], "goal": [99, 99]}]}, "pairs[0]", "goal"),
    ({"pairs": [{"random": 2, "rows": "0:3"}]}, "pairs[0]", "only apply to a scen"),
    ({"pairs": [{"scen": "auto"}]}, "pairs[0].scen", "builtin"),
    ({"pairs": []}, "pairs", "no start-goal pairs"),
    ({"algorithms": []}, "algorithms", "at least 1"),
]


@pytest.mark.parametrize(("change", "field", "text"), BAD)
def test_malformed_spec_fails_before_any_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], change: dict, field: str, text: str
) -> None:
    spec = _write(tmp_path, {**BASE, **change})
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        main(["bench", str(spec), "--out", str(out), "--workers", "0"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("agvplan: error: spec.yaml: ")
    assert f" {field}" in err and text in err, err
    assert not out.exists()  # nothing ran, nothing was created


def test_bad_scen_rows_and_size(shared_env: Path, tmp_path: Path) -> None:
    arena = str(shared_env / "movingai" / "grid" / "dao" / "arena.map")
    den_scen = str(shared_env / "movingai" / "grid" / "dao" / "den312d.map.scen")
    with pytest.raises(InputError, match=r"maps\[0\]\.pairs\[0\]\.rows: row 500 out of range"):
        load_spec(_write(tmp_path, {**BASE, "maps": [{"path": arena, "pairs": [
            {"scen": "auto", "rows": [1, 500]}]}]}))
    with pytest.raises(InputError, match=r"maps\[0\]\.pairs\[0\]\.scen: den312d.*65x81"):
        load_spec(_write(tmp_path, {**BASE, "maps": [{"path": arena, "pairs": [
            {"scen": den_scen}]}]}))


def test_invalid_yaml_names_the_line(tmp_path: Path) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text("maps: [builtin:classic\nalgorithms: x\n")
    with pytest.raises(InputError, match=r"bad\.yaml:\d+: invalid YAML"):
        load_spec(p)


def test_shared_data_default_and_unset_variable(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.delenv("AGVPLAN_SHARED_DATA", raising=False)
    spec = {**BASE, "maps": ["${AGVPLAN_SHARED_DATA}/grid20/m.txt"]}
    # a spec below a directory that has shared/data finds it by walking up
    data = tmp_path / "root" / "shared" / "data" / "grid20"
    data.mkdir(parents=True)
    (data / "m.txt").write_text("0 0 0\n0 1 0\n0 0 0\n")
    nested = tmp_path / "root" / "checkout" / "benchmarks" / "specs"
    nested.mkdir(parents=True)
    exp = load_spec(_write(nested, {**spec, "pairs": [{"start": [0, 0], "goal": [2, 2]}]}))
    assert Path(exp.maps[0].source) == data / "m.txt"
    with pytest.raises(InputError, match=r"maps\[0\]: \$\{AGVPLAN_SHARED_DATA\} is not set"):
        load_spec(_write(tmp_path, spec))
    with pytest.raises(InputError, match="environment variable NOPE_X is not set"):
        load_spec(_write(tmp_path, {**BASE, "maps": ["${NOPE_X}/a.map"]}))
