"""Exact A* (issue 2 "Tests"): against the MovingAI .scen optima, and against the test's own
Dijkstra on random maps under every move model."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import agvplan
from agvplan.grid import GridMap
from agvplan.io import read_scen
from agvplan.planners.astar import astar, shortest_length
from oracles import (
    assert_valid_path,
    dijkstra,
    free_cells,
    length,
    read_movingai,
    shared_data_dir,
    shortest,
)

_ROOT = shared_data_dir()
GRID_DIR = _ROOT / "movingai" / "grid" if _ROOT is not None else None
SCENS = sorted(GRID_DIR.glob("*/*.scen")) if GRID_DIR is not None and GRID_DIR.is_dir() else []
MAPS = sorted(GRID_DIR.glob("*/*.map")) if GRID_DIR is not None and GRID_DIR.is_dir() else []
NO_DATA = "MovingAI grid folder ../shared/data/movingai/grid not found"


def selected_rows(scen: Path):
    """One row from EVERY bucket of the scen (its position within the bucket varies)."""
    rows = read_scen(scen)
    by_bucket: dict[int, list] = {}
    for r in rows:
        by_bucket.setdefault(r.bucket, []).append(r)
    return [b[k % len(b)] for k, (_, b) in enumerate(sorted(by_bucket.items()))]


def test_scen_coverage():
    """At least 300 checked rows, spread over every scen map and every bucket."""
    if not SCENS:
        pytest.skip(NO_DATA)
    total = 0
    for scen in SCENS:
        rows = read_scen(scen)
        sel = selected_rows(scen)
        assert {r.bucket for r in sel} == {r.bucket for r in rows}
        total += len(sel)
    assert total >= 300
    # every map of the folder is checked: by its scen, or by the Dijkstra test below
    assert {m.name for m in MAPS} >= {s.name.removesuffix(".scen") for s in SCENS}


@pytest.mark.parametrize("scen", SCENS or [None], ids=lambda s: s.name if s else "absent")
def test_astar_equals_scen_optimum(scen):
    if scen is None:
        pytest.skip(NO_DATA)
    map_path = scen.with_name(scen.name.removesuffix(".scen"))
    grid = agvplan.load_map(map_path)  # SPEC default: 8-connected, no corner cutting
    blocked = read_movingai(map_path)
    assert np.array_equal(grid.blocked, blocked)
    rows = selected_rows(scen)
    for r in rows:
        assert (r.map_width, r.map_height) == (grid.width, grid.height)
        path, got = astar(grid, r.start, r.goal)
        assert got == pytest.approx(r.optimal_length, abs=1e-6), (scen.name, r.row)
        assert path is not None
        assert_valid_path(blocked, path, r.start, r.goal, 8, False)
        assert length(path) == pytest.approx(got, abs=1e-6)


@pytest.mark.parametrize(
    "map_path",
    [m for m in MAPS if not m.with_name(m.name + ".scen").exists()] or [None],
    ids=lambda m: m.name if m else "none",
)
def test_astar_equals_dijkstra_on_maps_without_scen(map_path):
    """Maps shipped without a .scen (maze512-1-0): one full Dijkstra, A* to 40 targets."""
    if map_path is None:
        pytest.skip("every MovingAI grid map has a .scen" if MAPS else NO_DATA)
    blocked = read_movingai(map_path)
    grid = agvplan.load_map(map_path)
    cells = free_cells(blocked)
    rng = np.random.default_rng(7)
    source = cells[int(rng.integers(len(cells)))]
    dist = dijkstra(blocked, source)
    reached = sorted(dist, key=dist.get)
    targets = [reached[int(q * (len(reached) - 1))] for q in np.linspace(0, 1, 40)]
    for t in targets:
        path, got = astar(grid, source, t)
        assert got == pytest.approx(dist[t], abs=1e-6)
        assert_valid_path(blocked, path, source, t)
    unreached = [c for c in cells if c not in dist]
    if unreached:
        assert astar(grid, source, unreached[0]) == (None, math.inf)


MODELS = [(8, False), (8, True), (4, False)]


@settings(max_examples=60, deadline=None)
@given(
    w=st.integers(2, 16),
    h=st.integers(2, 16),
    density=st.floats(0.0, 0.45),
    seed=st.integers(0, 2**32 - 1),
    model=st.sampled_from(MODELS),
)
def test_astar_equals_dijkstra_random(w, h, density, seed, model):
    conn, cc = model
    rng = np.random.default_rng(seed)
    blocked = rng.random((h, w)) < density
    cells = free_cells(blocked)
    if len(cells) < 2:
        return
    grid = GridMap(blocked, "r", connectivity=conn, corner_cutting=cc)
    for _ in range(3):
        s = cells[int(rng.integers(len(cells)))]
        t = cells[int(rng.integers(len(cells)))]
        expected = shortest(blocked, s, t, conn, cc)
        path, got = astar(grid, s, t)
        if math.isinf(expected):
            assert path is None and math.isinf(got)
            assert math.isinf(shortest_length(grid, s, t))
        else:
            assert got == pytest.approx(expected, abs=1e-9)
            assert_valid_path(blocked, path, s, t, conn, cc)
            assert length(path) == pytest.approx(expected, abs=1e-9)


def test_astar_unreachable_and_trivial():
    blocked = np.zeros((5, 7), dtype=bool)
    blocked[:, 3] = True  # a full wall
    grid = GridMap(blocked, "wall")
    assert astar(grid, (0, 0), (6, 4)) == (None, math.inf)
    assert astar(grid, (1, 2), (1, 2)) == ([(1, 2)], 0.0)
    res = agvplan.plan(grid, (0, 0), (6, 4), "astar")
    assert res.status.value == "no_path" and res.path == []


def test_astar_corner_rule_changes_optimum():
    # a diagonal squeeze between two touching obstacle corners
    blocked = np.array([[0, 1], [1, 0]], dtype=bool)
    assert astar(GridMap(blocked), (0, 0), (1, 1)) == (None, math.inf)
    path, got = astar(GridMap(blocked, corner_cutting=True), (0, 0), (1, 1))
    assert path == [(0, 0), (1, 1)] and got == pytest.approx(math.sqrt(2))


def test_astar_classic_map_hand_values():
    """SPEC 1.2: classic map, paper start/goal: 37.0711 without, 32.9706 with corner cutting."""
    grid = agvplan.builtin_map("classic")
    s, t = grid.from_paper(1, 19), grid.from_paper(19, 1)
    assert shortest_length(grid, s, t) == pytest.approx(37.0711, abs=1e-4)
    assert shortest_length(grid.with_moves(corner_cutting=True), s, t) == pytest.approx(
        32.9706, abs=1e-4
    )
    res = agvplan.plan(grid, s, t, "astar")
    assert res.solved and res.gap == pytest.approx(0.0, abs=1e-12)
    assert res.length == pytest.approx(37.0711, abs=1e-4)
    assert_valid_path(np.asarray(grid.blocked), res.path, s, t)
