"""GridMap: paper coordinates and serial numbers (SPEC 1.1), the move model (SPEC 1.2)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agvplan.errors import InputError
from agvplan.grid import DIR_COSTS, DIRECTIONS, GridMap
from oracles import step_legal


def _empty(w: int, h: int, **kw) -> GridMap:
    return GridMap(np.zeros((h, w), dtype=bool), "empty", **kw)


# ---------------------------------------------------------------------------------- Eq. 1
@settings(max_examples=60, deadline=None)
@given(w=st.integers(1, 40), h=st.integers(1, 40), data=st.data())
def test_paper_coordinates_round_trip(w, h, data):
    g = _empty(w, h)
    x = data.draw(st.integers(0, w - 1))
    y = data.draw(st.integers(0, h - 1))
    px, py = g.to_paper(x, y)
    # x right from 1, y up from 1 (the bottom row is y = 1)
    assert px == x + 1
    assert py == h - y
    assert 1 <= px <= w and 1 <= py <= h
    assert g.from_paper(px, py) == (x, y)
    m = g.serial(x, y)
    assert m == y * w + x + 1  # left to right, top to bottom, from 1
    assert g.from_serial(m) == (x, y)


@settings(max_examples=30, deadline=None)
@given(n=st.integers(1, 30), data=st.data())
def test_eq1_corrected_matches_cell_numbering(n, data):
    """Eq. 1 (SPEC 1.1) on an N x N map: serial m -> paper (x, y) agrees with the geometry."""
    g = _empty(n, n)
    m = data.draw(st.integers(1, n * n))
    px, py = GridMap.paper_from_serial(m, n)
    assert px == (m - 1) % n + 1
    assert py == n - (m - 1) // n
    assert g.to_paper(*g.from_serial(m)) == (px, py)


def test_paper_start_goal_serial_numbers():
    g = _empty(20, 20)
    start = g.from_paper(1, 19)
    goal = g.from_paper(19, 1)
    assert start == (0, 1) and goal == (18, 19)
    assert g.serial(*start) == 21
    assert g.serial(*goal) == 399
    assert g.from_serial(21) == (0, 1)
    assert g.from_serial(399) == (18, 19)


@pytest.mark.parametrize(
    ("n", "m", "paper"),
    [
        # 20x20, hand-computed from x = mod(m-1, N) + 1, y = N - floor((m-1)/N)
        (20, 1, (1, 20)),
        (20, 20, (20, 20)),
        (20, 21, (1, 19)),
        (20, 399, (19, 1)),
        (20, 400, (20, 1)),
        (20, 222, (2, 9)),
        # the paper's own 10x10 example size: "10 - floor(...)" is N = 10
        (10, 1, (1, 10)),
        (10, 15, (5, 9)),
        (10, 100, (10, 1)),
        (3, 5, (2, 2)),
    ],
)
def test_eq1_hand_examples(n, m, paper):
    assert GridMap.paper_from_serial(m, n) == paper
    g = _empty(n, n)
    assert g.to_paper(*g.from_serial(m)) == paper


def test_paper_coordinates_non_square():
    g = _empty(5, 3)  # 5 columns, 3 rows
    assert g.to_paper(0, 0) == (1, 3)  # top-left
    assert g.to_paper(4, 2) == (5, 1)  # bottom-right
    assert g.to_paper(4, 0) == (5, 3)
    assert g.serial(4, 0) == 5 and g.serial(0, 1) == 6 and g.serial(4, 2) == 15
    assert g.from_serial(15) == (4, 2)


@pytest.mark.parametrize("m", [0, -1, 401])
def test_from_serial_out_of_range(m):
    with pytest.raises(InputError):
        _empty(20, 20).from_serial(m)


# ---------------------------------------------------------------------------------- cells
def test_cell_checks_and_readonly():
    blocked = np.zeros((3, 4), dtype=bool)
    blocked[1, 2] = True
    g = GridMap(blocked, "t")
    assert (g.width, g.height) == (4, 3)
    assert g.is_free(0, 0) and not g.is_free(2, 1) and not g.is_free(4, 0) and not g.is_free(-1, 0)
    assert g.in_bounds(3, 2) and not g.in_bounds(3, 3)
    assert g.index(2, 1) == 6 and g.cell(6) == (2, 1)
    with pytest.raises(ValueError):
        g.blocked[0, 0] = True
    blocked[0, 0] = True  # the grid holds a copy
    assert g.is_free(0, 0)
    for bad, word in [((2, 1), "obstacle"), ((4, 0), "outside"), ((0, -1), "outside")]:
        with pytest.raises(InputError, match=word):
            g.check_cell(bad, "start")
    with pytest.raises(InputError):
        g.check_cell((1,), "goal")
    with pytest.raises(InputError):
        g.check_cell("ab", "goal")
    assert g.with_blocked([(0, 0), (99, 99)]).blocked[0, 0]
    assert not g.blocked[0, 0]


@pytest.mark.parametrize(
    "arr", [np.zeros((0, 3), bool), np.zeros((3, 0), bool), np.zeros(5, bool), np.zeros((2, 2, 2))]
)
def test_bad_grid_shapes(arr):
    with pytest.raises(InputError):
        GridMap(arr, "bad")


def test_bad_connectivity():
    with pytest.raises(InputError):
        _empty(3, 3, connectivity=6)


def test_directions_table():
    assert len(DIRECTIONS) == 8 and len(set(DIRECTIONS)) == 8
    for d, (dx, dy) in enumerate(DIRECTIONS):
        assert max(abs(dx), abs(dy)) == 1
        odx, ody = DIRECTIONS[(d + 4) % 8]
        assert (odx, ody) == (-dx, -dy)
        assert DIR_COSTS[d] == pytest.approx(math.sqrt(2.0) if dx and dy else 1.0, abs=1e-15)


# ---------------------------------------------------------------------------------- move legality
def _corner_map(blocked_cells):
    arr = np.zeros((3, 3), dtype=bool)
    for x, y in blocked_cells:
        arr[y, x] = True
    return arr


@pytest.mark.parametrize(
    ("blocked", "no_cc", "cc"),
    [
        ([], True, True),
        ([(1, 0)], False, True),  # one orthogonal neighbour of (0,0)->(1,1) blocked
        ([(0, 1)], False, True),
        ([(1, 0), (0, 1)], False, True),  # both: classic G2D only checks the end cells
        ([(1, 1)], False, False),  # target blocked
        ([(0, 0)], False, False),  # source blocked
        ([(2, 2), (2, 0)], True, True),  # irrelevant cells
    ],
)
def test_diagonal_corner_rule(blocked, no_cc, cc):
    arr = _corner_map(blocked)
    assert GridMap(arr).move_legal((0, 0), (1, 1)) is no_cc
    assert GridMap(arr, corner_cutting=True).move_legal((0, 0), (1, 1)) is cc
    # reverse direction: same rule
    if (0, 0) not in blocked and (1, 1) not in blocked:
        assert GridMap(arr).move_legal((1, 1), (0, 0)) is no_cc
    assert GridMap(arr, connectivity=4).move_legal((0, 0), (1, 1)) is False


def test_four_connectivity_and_non_moves():
    g4 = _empty(3, 3, connectivity=4)
    g8 = _empty(3, 3)
    for g in (g4, g8):
        assert g.move_legal((1, 1), (2, 1)) and g.move_legal((1, 1), (1, 0))
        assert not g.move_legal((1, 1), (1, 1))  # no self move
        assert not g.move_legal((0, 0), (2, 0))  # not adjacent
        assert not g.move_legal((0, 0), (-1, 0))  # off the map
        assert not g.move_legal((0, 0), (2, 2))
    assert not g4.move_legal((1, 1), (2, 2))
    assert g8.move_legal((1, 1), (2, 2))
    assert sorted(g4.neighbors(1, 1)) == [(0, 1, 1.0), (1, 0, 1.0), (1, 2, 1.0), (2, 1, 1.0)]
    assert len(g8.neighbors(1, 1)) == 8 and len(g8.neighbors(0, 0)) == 3


@settings(max_examples=40, deadline=None)
@given(
    w=st.integers(1, 12),
    h=st.integers(1, 12),
    density=st.floats(0.0, 0.6),
    seed=st.integers(0, 2**32 - 1),
    model=st.sampled_from([(8, False), (8, True), (4, False), (4, True)]),
)
def test_neighbor_table_matches_oracle(w, h, density, seed, model):
    conn, cc = model
    blocked = np.random.default_rng(seed).random((h, w)) < density
    g = GridMap(blocked, "r", connectivity=conn, corner_cutting=cc)
    table = g.neighbor_table()
    assert table.shape == (w * h, 8) and table.dtype == np.int32
    for y in range(h):
        for x in range(w):
            i = y * w + x
            expected_nbrs = set()
            for d, (dx, dy) in enumerate(DIRECTIONS):
                b = (x + dx, y + dy)
                legal = step_legal(blocked, (x, y), b, conn, cc)
                assert g.move_legal((x, y), b) is legal, ((x, y), b)
                if legal:
                    assert table[i, d] == b[1] * w + b[0]
                    expected_nbrs.add((b[0], b[1], math.sqrt(2.0) if dx and dy else 1.0))
                else:
                    assert table[i, d] == -1, ((x, y), b)
            assert len(g.neighbors(x, y)) == len(expected_nbrs)
            got = sorted((nx, ny, round(c, 12)) for nx, ny, c in g.neighbors(x, y))
            assert got == sorted((nx, ny, round(c, 12)) for nx, ny, c in expected_nbrs)


def test_with_moves_keeps_occupancy():
    blocked = _corner_map([(1, 0)])
    g = GridMap(blocked, "c")
    g2 = g.with_moves(corner_cutting=True)
    assert g2.corner_cutting and not g.corner_cutting
    assert np.array_equal(g2.blocked, g.blocked)
    assert g2.move_legal((0, 0), (1, 1)) and not g.move_legal((0, 0), (1, 1))
    assert g.with_moves(connectivity=4).connectivity == 4


@pytest.mark.parametrize("cell", [(1.7, 2), (1, 2.5)])
def test_check_cell_rejects_non_integer_coordinates(cell):
    with pytest.raises(InputError):
        _empty(3, 3).check_cell(cell, "start")


def test_serial_takes_a_cell_tuple_or_x_and_y():
    """``serial(start)`` and ``serial(*start)`` agree with the hand-computed Eq. 1 numbers."""
    g = _empty(20, 20)
    assert g.serial((0, 1)) == g.serial(0, 1) == 21  # second row, first column
    assert g.serial([18, 19]) == 399
    assert g.serial(np.int64(2), np.int64(0)) == 3
    for bad in ((1, 2, 3), (1,), "ab"):
        with pytest.raises(InputError, match="serial"):
            g.serial(bad)
