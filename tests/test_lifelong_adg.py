"""ADG execution under random delays (issue 13): never collides, never deadlocks; the switchable
order is measured against the fixed one."""

from __future__ import annotations

import numpy as np

from agvplan.lifelong.adg import execute_adg
from agvplan.lifelong.delays import DelayModel
from agvplan.lifelong.distances import DistanceTables
from agvplan.lifelong.kernels import neighbour_table
from agvplan.lifelong.plans import pibt_rollout
from agvplan.lifelong.problem import DelayConfig


def _instance(seed: int, n_max: int = 12):
    rng = np.random.default_rng(seed)
    free = rng.random((10, 10)) > 0.2
    tables = DistanceTables(neighbour_table(free))
    cells = np.flatnonzero(free.ravel())
    row = tables.slot(int(cells[0]))
    comp = cells[tables.table[row, cells] < 1 << 27]
    n = min(n_max, len(comp) // 3)
    if n < 2:
        return None
    pick = rng.choice(comp, size=2 * n, replace=False)
    paths = pibt_rollout(tables, pick[:n], pick[n:], 200, rng)
    # LoRR's game example draws 5-20 step delays; here with p = 0.02 per step
    model = DelayModel(DelayConfig(minDelay=5, maxDelay=20, pDelay=0.02), n, rng)
    delayed = np.array([model.step() for _ in range(4 * len(paths[0]) + 200)])
    return free, paths, delayed


def _check_tracks(res, paths, delayed):
    """Independent checks of an execution: every agent follows its planned cells in order
    (possibly pausing), never two on one cell, never a swap, delayed agents do not move."""
    T = len(res.tracks[0])
    for a, track in enumerate(res.tracks):
        planned = [c for k, c in enumerate(paths[a]) if k == 0 or c != paths[a][k - 1]]
        seq = [c for k, c in enumerate(track) if k == 0 or c != track[k - 1]]
        assert seq == planned
        for t in range(min(T - 1, delayed.shape[0])):
            if delayed[t, a]:
                assert track[t] == track[t + 1]
    for t in range(T):
        cells = [tr[t] for tr in res.tracks]
        assert len(set(cells)) == len(cells)
        if t:
            moves = {(tr[t - 1], tr[t]) for tr in res.tracks if tr[t - 1] != tr[t]}
            assert not any((b, a) in moves for a, b in moves)


def test_adg_never_collides_nor_deadlocks_and_switching_cuts_delay():
    fixed_delay = switch_delay = runs = 0
    for seed in range(300):
        inst = _instance(seed)
        if inst is None:
            continue
        _, paths, delayed = inst
        for switchable in (False, True):
            res = execute_adg(paths, delayed, switchable=switchable)
            assert res.collisions == 0 and res.deadlocks == 0
            assert all(f >= 0 for f in res.finish)
            if seed % 10 == 0:
                _check_tracks(res, paths, delayed)
            if switchable:
                switch_delay += res.total_delay
            else:
                fixed_delay += res.total_delay
        runs += 1
    assert runs > 250
    assert switch_delay <= 0.9 * fixed_delay, (switch_delay, fixed_delay)


def test_adg_without_delays_reproduces_the_plan():
    inst = _instance(5)
    assert inst is not None
    _, paths, delayed = inst
    res = execute_adg(paths, np.zeros_like(delayed), switchable=True)
    # without delays nobody is later than planned (planned waits that no order needs are skipped)
    assert res.switches == 0 and all(f <= p for f, p in zip(res.finish, res.planned_finish, strict=True))
    _check_tracks(res, paths, np.zeros_like(delayed))


def test_adg_hand_case_follow_and_wait():
    # corridor 0-1-2-3: agent 0 goes 1->2->3, agent 1 follows 0->1->2; agent 0 delayed 2 steps
    paths = [[1, 2, 3], [0, 1, 2]]
    delayed = np.array([[True, False], [True, False]])
    res = execute_adg(paths, delayed)
    assert res.tracks[0] == [1, 1, 1, 2, 3]
    assert res.tracks[1] == [0, 0, 0, 1, 2]
    assert res.total_delay == 4
