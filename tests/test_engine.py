"""The compiled colony engine's fast parts against independent truths: the vectorised exp/log
against NumPy, the 8-direction roulette against the probabilities of Eq. 2 over every legal
move mask and visited pattern, and the fast step against the general (sequential) step, which
must give the very same runs."""

from __future__ import annotations

import numpy as np
import pytest

import agvplan
from agvplan.grid import DIRECTIONS, GridMap
from agvplan.planners.aco import colony, engine
from agvplan.planners.aco.engine import _OFF_X, _OFF_Y, _roulette8, exp_into, log_into

EPS = np.finfo(np.float64).eps


# ------------------------------------------------------------------------- exp and log
def test_exp_matches_numpy_to_a_few_ulp():
    rng = np.random.default_rng(1)
    x = np.concatenate([
        rng.uniform(-708.0, 709.0, 20_000),
        rng.uniform(-3.0, 3.0, 20_000),
        np.arange(-700, 700, 0.5) * np.log(2.0),  # near the reduction boundaries k * ln 2
        [0.0, -0.0, 1e-300, -1e-300, 709.0, -708.0],
    ])
    out = np.empty_like(x)
    exp_into(x, out, np.empty(x.size, np.int64))
    ref = np.exp(x)
    rel = np.abs(out - ref) / ref
    assert rel.max() <= 4 * EPS
    assert out[x.size - 6] == 1.0


def test_exp_is_zero_below_the_normal_range_and_for_minus_infinity():
    x = np.array([-np.inf, -1e308, -800.0, -708.5])
    out = np.full_like(x, 7.0)
    exp_into(x, out, np.empty(x.size, np.int64))
    assert np.all(out == 0.0)


def test_exp_leaves_its_input_unchanged():
    x = np.linspace(-5, 5, 101)
    keep = x.copy()
    exp_into(x, np.empty_like(x), np.empty(x.size, np.int64))
    assert np.array_equal(x, keep)


def test_log_matches_numpy_to_a_few_ulp():
    rng = np.random.default_rng(2)
    x = np.concatenate([
        np.exp(rng.uniform(-700.0, 700.0, 20_000)),
        rng.uniform(0.5, 2.0, 20_000),  # around 1, where log is small
        [1.0, 2.0, 0.5, 1e-12, 1e-300, np.sqrt(2.0), np.nextafter(np.sqrt(2.0), 3.0), 1e300],
    ])
    out = np.empty_like(x)
    log_into(x, out, np.empty(x.size, np.int64))
    ref = np.log(x)
    err = np.abs(out - ref)
    assert np.all(err <= 4 * EPS * np.maximum(np.abs(ref), 1.0))
    assert out[np.flatnonzero(x == 1.0)[0]] == 0.0


def test_the_engines_step_offsets_follow_the_grids_directions():
    assert list(zip(_OFF_X.tolist(), _OFF_Y.tolist(), strict=True)) == list(DIRECTIONS)


# ------------------------------------------------------------------------- the roulette
def _setup(width, height, cell):
    """Padded visited array, weights, offsets and the legal-move mask of ``cell`` on an empty
    ``width`` x ``height`` map (the mask from GridMap's own move table)."""
    grid = GridMap(np.zeros((height, width), dtype=bool), "empty")
    i = grid.index(*cell)
    vpad = width + 1
    offs = np.array([dx + dy * width for dx, dy in DIRECTIONS])
    legal = grid.neighbor_table()[i] >= 0
    return grid, i, vpad, offs, legal


def _run(i, vpad, offs, legal, free, weights, u, width, height):
    visited = np.zeros(width * height + 2 * vpad, np.int64)
    ant_id = 5
    visited[i + vpad] = ant_id
    for d in range(8):
        if legal[d] and not free[d]:
            visited[i + vpad + offs[d]] = ant_id
    w = np.zeros(width * height * 8)
    w[i * 8: i * 8 + 8] = np.where(legal, weights, 0.0)
    mask = sum(1 << d for d in range(8) if legal[d])
    nc, sel, total = _roulette8(i, np.uint64(i + vpad), mask, visited, ant_id, w,
                                *offs.astype(np.uint64), u)
    return nc, sel, total


@pytest.mark.parametrize("width,height,cell", [
    (5, 5, (2, 2)), (5, 5, (0, 0)), (5, 5, (4, 4)), (5, 5, (4, 0)), (5, 5, (0, 2)),
    (1, 4, (0, 0)), (1, 4, (0, 2)), (4, 1, (3, 0)), (2, 2, (1, 0)),
])
def test_roulette8_over_every_visited_pattern(width, height, cell):
    """Every subset of free neighbours: the candidate count, and the pick is the direction
    whose share of the wheel holds u (Eq. 2). (That a dead end consumes no random number is
    checked by the fast-step = general-step test below.)"""
    grid, i, vpad, offs, legal = _setup(width, height, cell)
    rng = np.random.default_rng(width * 100 + height * 10 + i)
    weights = rng.uniform(0.1, 3.0, 8) ** 3
    us = (0.0, 0.37, 0.999999)
    for pattern in range(256):
        free = [(pattern >> d) & 1 == 1 for d in range(8)]
        cand = np.array(legal) & np.array(free)
        wc = np.where(cand, weights, 0.0)
        cum = np.cumsum(wc)
        for u in us:
            nc, sel, total = _run(i, vpad, offs, legal, free, weights, u, width, height)
            assert nc == cand.sum()
            if nc == 0:
                assert sel == -1
                continue
            assert total == pytest.approx(cum[-1], rel=1e-12)
            want = int(np.searchsorted(cum, u * cum[-1], side="right"))
            assert sel == want, (pattern, u, sel, want)
            assert cand[sel] and weights[sel] > 0


@pytest.mark.parametrize("seed", range(6))
def test_roulette8_gives_the_probabilities_of_eq2(seed):
    width = height = 5
    grid, i, vpad, offs, legal = _setup(width, height, (2, 2))
    rng = np.random.default_rng(seed)
    weights = rng.uniform(0.0, 3.0, 8) ** 3
    free = rng.random(8) < 0.7
    if not free.any():
        free[0] = True
    n_u = 4000
    picks = np.array([_run(i, vpad, offs, legal, free, weights, (k + 0.5) / n_u, width,
                           height)[1] for k in range(n_u)])
    expected = np.where(free, weights, 0.0) / np.where(free, weights, 0.0).sum()
    share = np.bincount(picks, minlength=8) / n_u
    assert np.all(share[~free] == 0.0)  # never a visited neighbour
    assert np.abs(share - expected).max() <= 2.0 / n_u + 1e-12


def test_roulette8_leaves_zero_and_overflowing_weights_to_the_caller():
    grid, i, vpad, offs, legal = _setup(5, 5, (2, 2))
    nc, sel, _ = _run(i, vpad, offs, legal, [True] * 8, np.zeros(8), 0.5, 5, 5)
    assert (nc, sel) == (8, -1)  # all weights 0: the caller picks uniformly with the same u
    nc, sel, total = _run(i, vpad, offs, legal, [True] * 8, np.full(8, 1e308), 0.5, 5, 5)
    assert nc == 8 and sel == -1 and np.isinf(total)  # overflow: no pick


# ------------------------------------------------------------------------- fast = general step
def _engine_args(monkeypatch, grid, start, goal, algorithm, **params):
    """The problem, schedules and options the planner passes to run_colony (captured on a
    real call)."""
    seen = {}
    real = engine.run_colony

    def capture(problem, schedules, opts, rng, **kw):
        seen["args"] = (problem, schedules, opts)
        return real(problem, schedules, opts, rng, **kw)

    monkeypatch.setattr(colony.engine, "run_colony", capture)
    agvplan.plan(grid, start, goal, algorithm, seed=0, **params)
    monkeypatch.setattr(colony.engine, "run_colony", real)
    return seen["args"]


def _maps():
    rng = np.random.default_rng(7)
    yield "classic", agvplan.builtin_map("classic"), (0, 1), (18, 19)
    yield "concave", agvplan.builtin_map("concave_trap"), None, None
    yield "column", GridMap(np.zeros((12, 1), dtype=bool), "column"), (0, 0), (0, 11)
    yield "row", GridMap(np.zeros((1, 12), dtype=bool), "row"), (0, 0), (11, 0)
    for k in range(4):
        blocked = rng.random((9, 11)) < 0.3
        blocked[0, 0] = blocked[8, 10] = False
        yield f"random{k}", GridMap(blocked, f"random{k}", connectivity=(4 if k == 1 else 8),
                                    corner_cutting=(k == 2)), (0, 0), (10, 8)


@pytest.mark.parametrize("algorithm", ["taca", "taca-classic", "iaca-adpa", "iaca-adpa+"])
def test_fast_step_gives_the_runs_of_the_general_step(monkeypatch, algorithm):
    from agvplan.api import PAPER_GOAL, PAPER_START
    from agvplan.planners.astar import astar

    for name, grid, start, goal in _maps():
        if start is None:
            start, goal = grid.from_paper(*PAPER_START), grid.from_paper(*PAPER_GOAL)
        if astar(grid, start, goal)[0] is None:
            continue
        problem, schedules, opts = _engine_args(monkeypatch, grid, start, goal, algorithm,
                                                ants=20, iterations=15)
        assert not opts.general_step
        general = opts._replace(general_step=True)
        for seed in range(3):
            a = engine.run_colony(problem, schedules, opts, np.random.default_rng(seed))
            b = engine.run_colony(problem, schedules, general, np.random.default_rng(seed))
            assert np.array_equal(a.best_path, b.best_path), (name, seed)
            assert a.best_len == b.best_len and a.ant_steps == b.ant_steps, (name, seed)
            assert np.array_equal(a.hist, b.hist, equal_nan=True), (name, seed)


@pytest.mark.parametrize("algorithm", ["taca", "iaca", "iaca-grid", "iaca-adpa", "iaca-adpa+"])
def test_chunks_and_sparse_tables_give_the_same_runs(monkeypatch, algorithm):
    """Splitting a run into chunks of a few ant moves changes nothing, and on a map with many
    more edges than ants the sparse (hash) deposit tables give the run of dense tables."""
    rng = np.random.default_rng(3)
    blocked = rng.random((14, 16)) < 0.25
    blocked[0, 0] = blocked[13, 15] = False
    grid = GridMap(blocked, "r")
    from agvplan.planners.astar import astar

    assert astar(grid, (0, 0), (15, 13))[0] is not None
    problem, schedules, opts = _engine_args(monkeypatch, grid, (0, 0), (15, 13), algorithm,
                                            ants=3, iterations=12)
    sparse = engine.run_colony(problem, schedules, opts, np.random.default_rng(5))
    monkeypatch.setattr(engine, "FIRST_CHUNK_MOVES", 7)
    monkeypatch.setattr(engine, "CHUNK_SECONDS", 1e-9)  # every later chunk: 1000 moves
    chunked = engine.run_colony(problem, schedules, opts, np.random.default_rng(5))
    dense = engine.run_colony(problem, schedules, opts._replace(dense_tables=True),
                              np.random.default_rng(5))
    for other in (chunked, dense):
        assert np.array_equal(sparse.best_path, other.best_path)
        assert sparse.best_len == other.best_len and sparse.ant_steps == other.ant_steps
        assert np.array_equal(sparse.hist, other.hist, equal_nan=True)
    assert sparse.hist.shape[1] == 12 and np.isfinite(sparse.best_len)


@pytest.mark.parametrize("name", ["tau0", "tau_floor"])
def test_pheromone_below_the_normal_float_range_is_refused(name):
    from agvplan.errors import InputError

    grid = agvplan.builtin_map("classic")
    with pytest.raises(InputError, match=rf"'{name}'.*at least 1e-300"):
        agvplan.plan(grid, (0, 1), (18, 19), "iaca-adpa", **{name: 1e-310})


def test_a_run_where_no_ant_arrives_says_why(capsys, tmp_path):
    """Timeout with no arrival: the result and the command line say why and what to try."""
    from agvplan.cli import main

    grid = GridMap(np.zeros((40, 40), dtype=bool), "free40")
    r = agvplan.plan(grid, (0, 0), (39, 39), "iaca-adpa", ants=4, iterations=3,
                     max_ant_steps=5)
    assert r.status.value == "timeout" and r.path == []
    reason = r.extra["timeout_reason"]
    assert "no ant reached the goal in 3 iterations (12 ants" in reason
    assert "12 gave up after max_ant_steps = 5 moves" in reason and "astar" in reason
    map_path = tmp_path / "free40.npy"
    np.save(map_path, grid.blocked)
    with pytest.raises(SystemExit) as exc:
        main(["plan", str(map_path), "--start", "0,0", "--goal", "39,39", "--algo",
              "iaca-adpa", "--ants", "4", "--iterations", "3", "--set", "max_ant_steps=5"])
    assert exc.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("agvplan: no ant reached the goal"), err
