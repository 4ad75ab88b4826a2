"""PSO planner (SPEC 7.4): the update rule by hand, decoding, fitness, local and global search."""

from __future__ import annotations

import math

import numpy as np
import pytest

import agvplan
from agvplan.grid import GridMap
from agvplan.planners import pso
from agvplan.planners.astar import astar


def _valid_path(blocked: np.ndarray, path, start, goal) -> bool:
    """Own validity check: endpoints, king moves, free cells, no corner cutting."""
    if not path or tuple(path[0]) != tuple(start) or tuple(path[-1]) != tuple(goal):
        return False
    h, w = blocked.shape

    def free(x, y):
        return 0 <= x < w and 0 <= y < h and not blocked[y, x]

    for (x0, y0), (x1, y1) in zip(path, path[1:], strict=False):
        dx, dy = x1 - x0, y1 - y0
        if max(abs(dx), abs(dy)) != 1 or not free(x1, y1) or not free(x0, y0):
            return False
        if dx and dy and not (free(x0 + dx, y0) and free(x0, y0 + dy)):
            return False
    return True


def test_pso_step_matches_hand_computation():
    x = np.array([[1.0, -2.0]])
    v = np.array([[0.5, 0.5]])
    pbest = np.array([[2.0, 0.0]])
    gbest = np.array([3.0, -3.0])
    r1 = np.array([[0.5, 0.25]])
    r2 = np.array([[0.1, 1.0]])
    # v' = 0.7*0.5 + 2*0.5*(2-1) + 2*0.1*(3-1) = 0.35 + 1 + 0.4 = 1.75
    # v'_y = 0.7*0.5 + 2*0.25*(0+2) + 2*1.0*(-3+2) = 0.35 + 1 - 2 = -0.65
    xn, vn = pso.pso_step(x, v, pbest, gbest, 0.7, 2.0, 2.0, r1, r2, 3.0, -10.0, 10.0)
    assert vn == pytest.approx(np.array([[1.75, -0.65]]))
    assert xn == pytest.approx(np.array([[2.75, -2.65]]))
    # clamping: |v| <= vmax, then x into [lo, hi]
    xn, vn = pso.pso_step(x, v, pbest, gbest, 0.7, 2.0, 2.0, r1, r2, 1.0, -2.5, 2.5)
    assert vn == pytest.approx(np.array([[1.0, -0.65]]))
    assert xn == pytest.approx(np.array([[2.0, -2.5]]))


def test_decode_king_lines_and_loop_cut():
    g = GridMap(np.zeros((10, 10), bool))
    # one waypoint at (3, 1) relative to start (0, 0): line to it, then to target (3, 3)
    path = pso.decode(g, np.array([3.0, 1.0]), (0, 0), (3, 3))
    assert path[0] == (0, 0) and path[-1] == (3, 3)
    assert all(max(abs(a[0] - b[0]), abs(a[1] - b[1])) == 1 for a, b in zip(path, path[1:], strict=False))
    assert len(path) == 3 + 2 + 1  # 3 steps to (3, 1), 2 steps down
    # a waypoint behind the start then the target: the loop through the start is cut
    path = pso.decode(g, np.array([-2.0, 0.0]), (5, 5), (8, 5), origin=(5, 5))
    assert path == [(5, 5), (6, 5), (7, 5), (8, 5)]
    # 4-connected decoding uses orthogonal steps only
    g4 = g.with_moves(connectivity=4)
    path = pso.decode(g4, np.array([0.0, 0.0]), (0, 0), (2, 2))
    assert len(path) == 5
    assert all(abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 for a, b in zip(path, path[1:], strict=False))


def test_fitness_penalties_by_hand():
    blocked = np.zeros((5, 5), bool)
    blocked[1, 1] = True
    g = GridMap(blocked)
    straight = np.array([[1.0, 1.0]])  # waypoint on the diagonal through (1, 1)
    cost, pen, length = pso.evaluate(g, straight, (0, 0), (2, 2))
    assert pen[0] == 1 and length[0] == pytest.approx(2 * math.sqrt(2))
    assert cost[0] == pytest.approx(2 * math.sqrt(2) + 100)
    # around: (0,0) -> (2,0) -> (2,2): length 4, one turn, no penalty
    around = np.array([[2.0, 0.0]])
    cost, pen, length = pso.evaluate(g, around, (0, 0), (2, 2))
    assert pen[0] == 0 and cost[0] == pytest.approx(4 + 0.01)
    # a corner cut: (0,1) -> (1,2) passes the blocked corner (1,1)
    # (the waypoint is relative to the start: +(1, 1) is the target itself)
    cost, pen, _ = pso.evaluate(g, np.array([[1.0, 1.0]]), (0, 1), (1, 2))
    assert pen[0] == 1
    # dynamic: an obstacle predicted at (1, 0) at t+1 conflicts with the first step
    pred = np.array([[[2, 0], [1, 0], [0, 0]]])
    cost, pen, _ = pso.evaluate(g, around, (0, 0), (2, 2), predictions=pred)
    assert pen[0] >= 1
    # a swap: the obstacle moves (1,0) -> (0,0) while the AGV moves (0,0) -> (1,0)
    pred = np.array([[[1, 0], [0, 0], [0, 0]]])
    _, pen, _ = pso.evaluate(g, np.array([[1.0, 0.0]]), (0, 0), (2, 0), predictions=pred)
    assert pen[0] == 1
    # outside the window counts as static
    _, pen, _ = pso.evaluate(g, np.array([[4.0, 0.0]]), (0, 0), (2, 2), bounds=(0, 2, 0, 2))
    assert pen[0] == 0  # the waypoint is clipped into the window


def test_local_swarm_detours_in_space_time_and_is_seeded():
    g = GridMap(np.zeros((7, 7), bool))
    # obstacle coming head-on along row 3 (predicted), AGV at (1, 3) heading to (4, 3)
    track = [(4, 3), (3, 3), (2, 3), (1, 3), (0, 3)] + [(0, 3)] * 30
    pred = np.array([track])
    sw = pso.SwarmPlanner()
    a = sw.plan(g, (1, 3), (4, 3), np.random.default_rng(3), bounds=(0, 6, 0, 6),
                predictions=pred)
    b = sw.plan(g, (1, 3), (4, 3), np.random.default_rng(3), bounds=(0, 6, 0, 6),
                predictions=pred)
    assert a.path == b.path and a.cost == b.cost
    assert a.feasible
    # independent check of the space-time feasibility of the result
    for k in range(1, len(a.path)):
        o0, o1 = track[min(k - 1, len(track) - 1)], track[min(k, len(track) - 1)]
        a0, a1 = a.path[k - 1], a.path[k]
        assert a1 != o1 and not (a0 == o1 and a1 == o0)
    assert _valid_path(g.blocked, a.path, (1, 3), (4, 3))


def test_global_pso_gives_valid_paths_or_timeout():
    blocked = np.zeros((12, 12), bool)
    blocked[2:10, 6] = True  # a wall with gaps at both ends
    g = GridMap(blocked, "wall")
    start, goal = (1, 6), (10, 6)
    opt = astar(g, start, goal)[1]
    solved = 0
    for seed in range(4):
        r = agvplan.plan(g, start, goal, "pso", seed=seed, restarts=2)
        if r.status is agvplan.Status.SOLVED:
            solved += 1
            assert _valid_path(g.blocked, r.path, start, goal)
            assert r.length >= opt - 1e-9
        else:
            assert r.status is agvplan.Status.TIMEOUT and not r.path
    assert solved >= 2
    # the paper's classic map: greedy decoding (default) and the SPEC's line decoding
    c = agvplan.builtin_map("classic")
    s, t = (0, 1), (18, 19)
    r = agvplan.plan(c, s, t, "pso", seed=0)
    assert r.solved and _valid_path(c.blocked, r.path, s, t)
    assert r.length >= 37.0710678 - 1e-6
    r = agvplan.plan(c, s, t, "pso", seed=0, decoding="line", restarts=1, iterations=20)
    assert r.status in (agvplan.Status.TIMEOUT, agvplan.Status.SOLVED)
    if r.solved:
        assert _valid_path(c.blocked, r.path, s, t)
    else:
        assert r.path == []


def test_global_pso_rejects_unknown_params():
    g = GridMap(np.zeros((5, 5), bool))
    with pytest.raises(agvplan.InputError, match="unknown parameter"):
        agvplan.plan(g, (0, 0), (4, 4), "pso", swarm=3)


def _wait_free_reachable(blocked, bounds, s, g, track, kmax):
    """Exact oracle for a local problem: is there a path s -> g inside ``bounds`` with cell k
    at time k (no waits, as the PSO decodes) and no vertex / swap / crossing conflict?"""
    x0, x1, y0, y1 = bounds
    h, w = blocked.shape

    def free(x, y):
        return 0 <= x < w and 0 <= y < h and not blocked[y, x]

    def at(k):
        return track[min(k, len(track) - 1)]

    layer = {s}
    for k in range(1, kmax + 1):
        nxt = set()
        o0, o1 = at(k - 1), at(k)
        for a in layer:
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    b = (a[0] + dx, a[1] + dy)
                    if (dx, dy) == (0, 0) or not (x0 <= b[0] <= x1 and y0 <= b[1] <= y1):
                        continue
                    if not free(*b) or (dx and dy and not (free(a[0] + dx, a[1])
                                                           and free(a[0], a[1] + dy))):
                        continue
                    if b == o1 or (a == o1 and b == o0) or (
                            dx and dy and o0 != o1 and o0[0] != o1[0] and o0[1] != o1[1]
                            and a[0] + b[0] == o0[0] + o1[0] and a[1] + b[1] == o0[1] + o1[1]):
                        continue
                    nxt.add(b)
        if g in nxt:
            return True
        layer = nxt
    return False


@pytest.mark.parametrize(("encoding", "min_rate"), [("waypoints", 0.8), ("lateral", 0.65)])
def test_local_swarm_against_exact_window_oracle(encoding, min_rate):
    """SPEC 7.4: a space-time BFS inside the window is the exact oracle of the local problem."""
    from agvplan.dynamic.obstacles import constant_velocity_track

    rng = np.random.default_rng(0)
    sw = pso.SwarmPlanner(pso.PSOParams(encoding=encoding))
    bounds = (1, 7, 1, 7)
    feasible = found = 0
    for trial in range(120):
        blocked = rng.random((9, 9)) < 0.2
        blocked[4, 4] = False
        free = [(x, y) for y in range(1, 8) for x in range(1, 8)
                if not blocked[y, x] and (x, y) != (4, 4)]
        g = GridMap(blocked)
        target = free[int(rng.integers(len(free)))]
        o = free[int(rng.integers(len(free)))]
        v = (int(rng.integers(-1, 2)), int(rng.integers(-1, 2)))
        track = constant_velocity_track(g, o, v, 60)
        ok = _wait_free_reachable(blocked, bounds, (4, 4), target, track, 49)
        lp = sw.plan(g, (4, 4), target, np.random.default_rng(trial), bounds=bounds,
                     predictions=np.array([track]))
        if lp.feasible:
            assert ok, trial  # never claims an infeasible problem solved
            assert _valid_path(blocked, lp.path, (4, 4), target)
        feasible += ok
        found += ok and lp.feasible
    assert feasible >= 100
    # measured: waypoints 0.88 (0.89 on 300 problems), lateral 0.77
    assert found / feasible >= min_rate, (found, feasible)
