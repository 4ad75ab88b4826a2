"""The vectorised exp/log of the colony engine against NumPy, and the 8-direction roulette
against the probabilities of Eq. 2 computed by hand."""

from __future__ import annotations

import numpy as np
import pytest

from agvplan.planners.aco.engine import _roulette8
from agvplan.planners.aco.vecmath import exp_into, log_into

EPS = np.finfo(np.float64).eps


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


def test_exp_in_place_of_a_distinct_output_only_reads_its_input():
    x = np.linspace(-5, 5, 101)
    keep = x.copy()
    out = np.empty_like(x)
    exp_into(x, out, np.empty(x.size, np.int64))
    assert np.array_equal(x, keep)


def test_log_matches_numpy_to_a_few_ulp():
    rng = np.random.default_rng(2)
    x = np.concatenate([
        np.exp(rng.uniform(-700.0, 700.0, 20_000)),
        rng.uniform(0.5, 2.0, 20_000),  # around 1, where log is small
        [1.0, 2.0, 0.5, 1e-12, np.sqrt(2.0), np.nextafter(np.sqrt(2.0), 3.0), 1e300],
    ])
    out = np.empty_like(x)
    log_into(x, out, np.empty(x.size, np.int64))
    ref = np.log(x)
    err = np.abs(out - ref)
    assert np.all(err <= 4 * EPS * np.maximum(np.abs(ref), 1.0))
    assert out[np.flatnonzero(x == 1.0)[0]] == 0.0


def _wheel(weights, free, legal, n_u=20_000):
    """Choices of _roulette8 for u on a fine regular grid over [0, 1), for a cell whose
    neighbours are given by the legal bits, the visited flags and the weights."""
    width = 5
    i = 2 * width + 2  # the centre of a 5x5 map: every direction stays on the map
    offs = np.array([1, -width + 1, -width, -width - 1, -1, width - 1, width, width + 1])
    vpad = width + 1
    visited = np.zeros(width * width + 2 * vpad, np.int64)
    ant_id = 3
    visited[i + vpad] = ant_id
    for d in range(8):
        if not free[d]:
            visited[i + vpad + offs[d]] = ant_id
    w = np.zeros(width * width * 8)
    w[i * 8: i * 8 + 8] = weights
    mask = sum(1 << d for d in range(8) if legal[d])
    uo = offs.astype(np.uint64)
    picks, ncs = [], set()
    for u in (np.arange(n_u) + 0.5) / n_u:
        nc, sel, total = _roulette8(i, np.uint64(i + vpad), mask, visited, ant_id, w, *uo, u)
        picks.append(sel)
        ncs.add(nc)
    return np.array(picks), ncs


@pytest.mark.parametrize("seed", range(6))
def test_roulette8_gives_the_probabilities_of_eq2(seed):
    rng = np.random.default_rng(seed)
    weights = rng.uniform(0.0, 3.0, 8) ** 3
    legal = rng.random(8) < 0.8
    free = rng.random(8) < 0.7
    cand = legal & free
    if not cand.any():
        cand[0] = legal[0] = free[0] = True
    picks, ncs = _wheel(weights, free, legal)
    assert ncs == {int(cand.sum())}
    expected = np.where(cand, weights, 0.0) / np.where(cand, weights, 0.0).sum()
    share = np.bincount(picks[picks >= 0], minlength=8) / picks.size
    assert np.all(share[~cand] == 0.0)  # never an illegal or visited neighbour
    assert np.abs(share - expected).max() <= 2.0 / picks.size + 1e-12


def test_roulette8_reports_no_candidate_and_zero_weights():
    picks, ncs = _wheel(np.ones(8), free=[False] * 8, legal=[True] * 8, n_u=10)
    assert ncs == {0} and set(picks) == {-1}
    picks, ncs = _wheel(np.zeros(8), free=[True] * 8, legal=[True] * 8, n_u=10)
    assert ncs == {8} and set(picks) == {-1}  # the caller then draws uniformly


def test_roulette8_overflowing_weights_leave_the_choice_to_the_caller():
    legal = [False] + [True] * 7  # direction 0 is never a candidate
    picks, ncs = _wheel(np.full(8, 1e308), free=[True] * 8, legal=legal, n_u=50)
    assert ncs == {7} and set(picks) == {-1}  # total overflowed: no pick, never direction 0
