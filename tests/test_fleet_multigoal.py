"""``auto`` on multi-goal instances (release and service times): the PIBT rollout goal after goal
(issue 11, point 4) schedules generated terminals that prioritized SIPP leaves incomplete."""

from __future__ import annotations

import numpy as np
import pytest

from agvplan.fleet import AgentSpec, make_instance
from agvplan.fleet.auto import solve_complete
from agvplan.fleet.config import FleetConfig
from agvplan.fleet.goalwise import goalwise_pibt
from agvplan.fleet.itw import PrioritizedPlanner
from agvplan.fleet.terminal import make_tasks, make_terminal, terminal_instance
from agvplan.grid import GridMap
from fleet_validator import validate

# (cranes, blocks, AGVs, task seed): terminals where the prioritized SIPP pass of auto leaves
# AGVs unscheduled (2 x 4 with 13 AGVs uses every depot).
HARD = [(2, 2, 3, 4), (2, 2, 7, 5), (2, 4, 6, 1), (2, 4, 9, 0), (2, 4, 13, 0), (2, 4, 13, 4),
        (3, 6, 9, 3), (3, 6, 19, 2)]


def _terminal(cranes: int, blocks: int, n: int, seed: int):
    lay = make_terminal(cranes=cranes, blocks=blocks)
    return terminal_instance(lay, n, make_tasks(lay, 2 * n, np.random.default_rng(seed)))


def _check(inst, d) -> None:
    """Independent checks: validator (moves, conflicts, services) and release times."""
    services = [a.services for a in inst.agents]
    assert validate(inst.grid.blocked, d["agents"], connectivity=inst.grid.connectivity,
                    services=services) == []
    for spec, ag in zip(inst.agents, d["agents"], strict=True):
        path = [tuple(c) for c in ag["path"]]
        assert all(c == spec.start for c in path[: spec.release + 1])
        assert ag["arrivals"][0] >= spec.release
        for k, t in enumerate(ag["arrivals"][1:], 1):  # next goal only after the service
            assert t >= ag["arrivals"][k - 1] + spec.services[k - 1]


@pytest.mark.parametrize(("cranes", "blocks", "n", "seed"), HARD)
def test_terminal_fully_scheduled_where_prioritized_fails(cranes, blocks, n, seed):
    inst = _terminal(cranes, blocks, n, seed)
    cfg = FleetConfig(method="auto", refine=False, seed=seed)
    sipp = cfg.model_copy(update={"method": "sipp", "restarts": 0, "reserve_starts": False})
    before = PrioritizedPlanner(inst, sipp).solve()  # the first pass of auto
    assert not before.solved  # today's prioritized pass leaves AGVs unscheduled
    res = solve_complete(inst, cfg)
    assert res.solved and res.extra["method_used"] == "pibt"
    assert all(a.how == "pibt" for a in res.agents)
    _check(inst, res.to_dict())


def test_terminal_with_restarts_keeps_a_complete_plan():
    inst = _terminal(2, 4, 13, 2)
    res = solve_complete(inst, FleetConfig(method="auto", time_limit=1.0, seed=2))
    assert res.solved
    assert res.extra["method_used"] == "pibt"
    assert res.extra["refinement"][0][1] >= res.extra["refinement"][-1][1]
    _check(inst, res.to_dict())


def test_release_and_service_hand_computed():
    """One AGV on a 5 x 1 corridor: released at 2, 3 steps at (2, 0), then parks at (4, 0)."""
    grid = GridMap(np.zeros((1, 5), dtype=bool), "corridor", connectivity=4)
    inst = make_instance(grid, [AgentSpec("a", (0, 0), [(2, 0), (4, 0)], [3, 0], release=2)])
    paths, arrivals, ok = goalwise_pibt(inst, np.random.default_rng(0), 50)
    assert ok and arrivals == [[4, 9]]
    assert paths[0] == [(0, 0)] * 3 + [(1, 0)] + [(2, 0)] * 4 + [(3, 0), (4, 0)]


def test_serving_agv_is_not_pushed_away():
    """B serves 6 steps in the middle of a corridor A must cross: A waits (B is held)."""
    blocked = np.ones((3, 5), dtype=bool)
    blocked[1, :] = False
    blocked[0, 2] = False  # a side pocket above the middle
    grid = GridMap(blocked, "t", connectivity=4)
    inst = make_instance(grid, [AgentSpec("a", (0, 1), [(4, 1)], [0]),
                                AgentSpec("b", (3, 1), [(2, 1), (2, 0)], [6, 0])])
    paths, arrivals, ok = goalwise_pibt(inst, np.random.default_rng(1), 80)
    assert ok
    b = paths[1]
    t = arrivals[1][0]
    assert b[t: t + 7] == [(2, 1)] * 7
    d = {"agents": [{"start": list(s.start), "goal": list(s.goal), "path": p,
                     "goals": [list(g) for g in s.goals], "arrivals": arr}
                    for s, p, arr in zip(inst.agents, paths, arrivals, strict=True)]}
    assert validate(blocked, d["agents"], connectivity=4, services=[[0], [6, 0]]) == []
