"""Consistency of the colony variants with each other (not with themselves).

IACA-ADPA+ with every one of its changes set back must be IACA-ADPA, run for run; the improved
colony must find the A* optimum on the classic map for a fixed seed (regression).
"""

from __future__ import annotations

import pytest

import agvplan
from agvplan.planners.astar import astar

PAPER = {"ants": 30, "iterations": 40}
BACK = {
    "zeta_schedule": "paper",
    "zeta_trigger": "iteration",
    "zeta_floor": 0.0,
    "mmas": False,
    "deposit_ants": "all",
    "elitist": 0.0,
    "shortcut_ants": False,
    "local_search": False,
}


@pytest.mark.parametrize("map_name", ["classic", "concave_trap"])
@pytest.mark.parametrize("seed", [0, 3])
def test_plus_with_every_change_set_back_is_the_paper_colony(map_name: str, seed: int) -> None:
    grid = agvplan.builtin_map(map_name)
    start, goal = grid.from_paper(1, 19), grid.from_paper(19, 1)
    paper = agvplan.plan(grid, start, goal, "iaca-adpa", seed=seed, **PAPER)
    plus = agvplan.plan(grid, start, goal, "iaca-adpa+", seed=seed, **PAPER, **BACK)
    assert plus.path == paper.path
    assert plus.history == paper.history
    assert plus.ant_steps == paper.ant_steps


def test_plus_changes_the_result() -> None:
    """The comparison above is not vacuous: the default IACA-ADPA+ does differ."""
    grid = agvplan.builtin_map("classic")
    start, goal = grid.from_paper(1, 19), grid.from_paper(19, 1)
    paper = agvplan.plan(grid, start, goal, "iaca-adpa", seed=0, **PAPER)
    plus = agvplan.plan(grid, start, goal, "iaca-adpa+", seed=0, **PAPER)
    assert plus.history != paper.history


def test_improved_colony_finds_the_optimum_on_classic_seed_0() -> None:
    grid = agvplan.builtin_map("classic")
    start, goal = grid.from_paper(1, 19), grid.from_paper(19, 1)
    _, optimum = astar(grid, start, goal)
    result = agvplan.plan(grid, start, goal, "iaca-adpa+", seed=0)
    assert optimum == pytest.approx(37.0710678, abs=1e-6)  # grid20/README.md
    assert result.length == pytest.approx(optimum, abs=1e-9)


@pytest.mark.parametrize("bad", [{"ants": True}, {"ants": "5"}, {"iterations": False}])
def test_numbers_must_be_numbers(bad) -> None:
    grid = agvplan.builtin_map("classic")
    with pytest.raises(agvplan.InputError, match="expected a number"):
        agvplan.plan(grid, (0, 1), (18, 19), "iaca-adpa", **bad)


def test_numpy_scalars_are_numbers() -> None:
    import numpy as np

    grid = agvplan.builtin_map("classic")
    a = agvplan.plan(grid, (0, 1), (18, 19), "taca", ants=np.int64(10), iterations=np.int32(5))
    b = agvplan.plan(grid, (0, 1), (18, 19), "taca", ants=10, iterations=5)
    assert a.path == b.path and a.params == b.params


@pytest.mark.parametrize("map_name", sorted(agvplan.builtin_maps()))
def test_the_default_planner_finds_the_optimum_on_every_builtin_map(map_name: str) -> None:
    """The default of ``agvplan.plan`` (and of ``agvplan plan``) is iaca-adpa+: gap 0 against
    A* from the paper's start to its goal, seed 0."""
    grid = agvplan.builtin_map(map_name)
    start, goal = grid.from_paper(1, 19), grid.from_paper(19, 1)
    _, optimum = astar(grid, start, goal)
    result = agvplan.plan(grid, start, goal)
    assert result.algorithm == "iaca-adpa+"
    assert result.length == pytest.approx(optimum, abs=1e-9)
