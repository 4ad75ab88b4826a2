"""The planner contract (issue 10 point 6): ``plan(grid, start, goal, *, seed, time_limit)`` for
every planner, the optional A* yardstick, search records and declared capabilities.

Truths: plain Dijkstra (``tests/oracles.py``) for optima and reachability, and the independent
path checker for every returned path.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import agvplan
from agvplan.errors import InputError
from agvplan.grid import GridMap
from agvplan.planners import base
from agvplan.planners.base import planners_with, registry
from oracles import assert_valid_path, shortest

SMALL = {"ants": 8, "iterations": 6}


def _small(name: str) -> dict:
    fields = registry()[name].Params.model_fields
    if "colony" in registry()[name].capabilities:
        return SMALL
    return {k: v for k, v in {"particles": 8, "iterations": 5, "restarts": 1}.items()
            if k in fields}


@pytest.fixture(scope="module")
def trap() -> GridMap:
    return agvplan.builtin_map("concave_trap")


@pytest.mark.parametrize("name", sorted(registry()))
def test_every_planner_takes_time_limit(name, trap):
    start, goal = (0, 1), (18, 19)
    r = agvplan.plan(trap, start, goal, name, seed=0, time_limit=5.0, **_small(name))
    assert r.status in (agvplan.Status.SOLVED, agvplan.Status.TIMEOUT)
    opt = shortest(trap.blocked, start, goal)
    assert r.optimal_length == pytest.approx(opt, abs=1e-9)
    if r.solved:
        assert_valid_path(trap.blocked, r.path, start, goal)
        assert r.length >= opt - 1e-9 and r.gap >= -1e-12
    if "time_limit" in registry()[name].Params.model_fields:
        assert r.params["time_limit"] == 5.0  # the call's limit is the run's parameter
    with pytest.raises(InputError, match="time_limit"):
        agvplan.plan(trap, start, goal, name, time_limit=0.0, **_small(name))


@pytest.mark.parametrize("name", sorted(registry()))
def test_yardstick_off(name, trap):
    start, goal = (0, 1), (18, 19)
    a = agvplan.plan(trap, start, goal, name, seed=2, **_small(name))
    b = agvplan.plan(trap, start, goal, name, seed=2, yardstick=False, **_small(name))
    assert b.optimal_length is None and b.gap is None
    assert a.path == b.path  # the yardstick never draws from the run's generator
    walled = trap.with_blocked({(x, 10) for x in range(trap.width)} - {(0, 1), (18, 19)})
    assert math.isinf(shortest(walled.blocked, start, goal))
    c = agvplan.plan(walled, start, goal, name, seed=0, yardstick=False, **_small(name))
    assert not c.solved and not c.path


def test_exact_planner_searches_once(monkeypatch, trap):
    calls = []
    real = agvplan.planners.astar.astar

    def counting(*args):
        calls.append(args[1:])
        return real(*args)

    monkeypatch.setattr(agvplan.planners.astar, "astar", counting)
    monkeypatch.setattr(base, "shortest_length", lambda *a: pytest.fail("second A* run"))
    r = agvplan.plan(trap, (0, 1), (18, 19), "astar")
    assert len(calls) == 1 and r.gap == 0.0
    assert r.optimal_length == pytest.approx(shortest(trap.blocked, (0, 1), (18, 19)))


def test_capabilities_are_declared():
    reg = registry()
    assert planners_with("exact") == ["astar"]
    assert "stochastic" not in reg["astar"].capabilities
    colonies = planners_with("colony")
    assert {"taca", "iaca", "iaca-adpa"} <= set(colonies) and "pso" not in colonies
    for name, cls in reg.items():
        assert cls.capabilities, name
        if name != "astar":
            assert {"stochastic", "anytime"} <= cls.capabilities, name


def test_start_is_goal_and_unreachable():
    g = GridMap(np.zeros((3, 3), bool), "tiny")
    for name in sorted(registry()):
        r = agvplan.plan(g, (1, 1), (1, 1), name, **_small(name))
        assert r.solved and r.path == [(1, 1)] and r.length == 0.0 and r.gap == 0.0
    walled = g.with_blocked({(1, 0), (1, 1), (1, 2)})
    r = agvplan.plan(walled, (0, 0), (2, 2), "astar")
    assert r.status is agvplan.Status.NO_PATH and r.optimal_length is None
