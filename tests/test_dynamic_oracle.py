"""The exact space-time oracle against the simulator on >= 200 generated scenarios (issue 4).

The oracle (tests/dynamic_oracle.py) knows every obstacle's whole motion and decides by
breadth-first search over (cell, t) whether a collision-free arrival within T steps exists. On
every scenario where it does, the simulated AGV (3-cell sensor, constant-velocity prediction)
must have zero collisions, and it must reach the goal in at least 99 % of them.
"""

from __future__ import annotations

import pytest

import agvplan
from agvplan.dynamic.generate import KINDS, generate_scenarios
from agvplan.dynamic.scenario import parse_scenario
from dynamic_oracle import arrival_exists, conflict, legal, obstacle_positions

T = 100
PER_KIND = 55
# modest colony for the global path and the re-plans (speed, as the issue suggests)
PLANNER = {"ants": 20, "iterations": 20}


@pytest.fixture(scope="module")
def outcomes():
    grid = agvplan.builtin_map("classic")
    rows = []
    for kind in KINDS:
        docs = generate_scenarios(kind, grid, PER_KIND, map_ref={"builtin": "classic"},
                                  seed=2026, planner_params=PLANNER)
        for doc in docs:
            doc["max_steps"] = T
            tracks = [obstacle_positions(grid.blocked, o, T) for o in doc["obstacles"]]
            feasible = arrival_exists(grid.blocked, doc["agv"]["start"], doc["agv"]["goal"],
                                      tracks, T)
            res = parse_scenario(doc, doc["name"]).run()
            # independent re-check of the trajectory and of the collision count
            agv = res.agv
            for a, b in zip(agv, agv[1:], strict=False):
                assert a == b or legal(grid.blocked, a, b), (doc["name"], a, b)
            for o, tr in zip(doc["obstacles"], tracks, strict=True):
                got = [None if c is None else tuple(c) for c in res.obstacles[o["id"]]]
                assert got == tr[: len(agv)], (doc["name"], o["id"])
            hits = sum(tr[0] == agv[0] for tr in tracks) + sum(
                conflict(agv[t], agv[t + 1], tr[t], tr[t + 1])
                for t in range(len(agv) - 1) for tr in tracks)
            assert hits == res.collisions, doc["name"]
            rows.append((kind, doc["name"], feasible, res.reached, res.collisions, res))
    return rows


def test_oracle_feasible_scenarios_are_solved(outcomes):
    feasible = [r for r in outcomes if r[2]]
    assert len(feasible) >= 200, f"only {len(feasible)} oracle-feasible scenarios"
    collided = [r[1] for r in feasible if r[4] > 0]
    assert not collided, f"collisions in {collided}"
    missed = [r[1] for r in feasible if not r[3]]
    rate = 1 - len(missed) / len(feasible)
    print(f"\n{len(feasible)} oracle-feasible scenarios, reached {rate:.1%}; missed: {missed}")
    assert rate >= 0.99, f"reached only {rate:.1%}; missed {missed}"


def test_every_kind_is_represented_and_the_chain_is_used(outcomes):
    per_kind = {k: sum(1 for r in outcomes if r[0] == k and r[2]) for k in KINDS}
    assert all(v >= 40 for v in per_kind.values()), per_kind
    events = {e["kind"] for r in outcomes for e in r[5].events}
    assert {"side_wait", "local_replan", "global_replan"} <= events, events


def test_reaching_implies_feasible(outcomes):
    # the oracle is exact: an arrival without collision proves feasibility
    bad = [r[1] for r in outcomes if r[3] and r[4] == 0 and not r[2]]
    assert not bad, bad


def test_four_connected_scenarios():
    grid = agvplan.builtin_map("classic", connectivity=4)
    n_feasible = 0
    for kind in KINDS:
        docs = generate_scenarios(kind, grid, 8, map_ref={"builtin": "classic"}, seed=3,
                                  planner_params=PLANNER)
        for doc in docs:
            assert doc["connectivity"] == 4
            doc["max_steps"] = 120
            tracks = [obstacle_positions(grid.blocked, o, 120) for o in doc["obstacles"]]
            res = parse_scenario(doc, doc["name"]).run()
            for a, b in zip(res.agv, res.agv[1:], strict=False):
                assert a == b or legal(grid.blocked, a, b, eight=False), (doc["name"], a, b)
            if arrival_exists(grid.blocked, doc["agv"]["start"], doc["agv"]["goal"], tracks,
                              120, eight=False):
                n_feasible += 1
                assert res.reached and res.collisions == 0, doc["name"]
    assert n_feasible >= 28


# ------------------------------------------------------------------ the oracle on hand cases
def _b(rows):
    import numpy as np

    return np.array([[c == "1" for c in r] for r in rows])


def test_oracle_hand_cases():
    corridor = _b(["1111111111", "0000000000", "1111111111"])
    pocket = _b(["1110111111", "0000000000", "1111111111"])
    head_on = {"id": "c", "start": [9, 1], "velocity": [-1, 0]}
    tr = [obstacle_positions(corridor, head_on, 30)]
    # a head-on cart in a closed corridor: no way past it
    assert not arrival_exists(corridor, (1, 1), (9, 1), tr, 30)
    # with a side pocket the AGV can let it pass
    assert arrival_exists(pocket, (1, 1), (9, 1), [obstacle_positions(pocket, head_on, 30)], 30)
    # a cart that vanishes (waypoints) leaves the corridor free again
    w = {"id": "w", "waypoints": [[5, 1], [5, 1], [5, 1]], "appear": 0}
    assert arrival_exists(corridor, (1, 1), (9, 1), [obstacle_positions(corridor, w, 30)], 30)
    # ... but not before it has gone: 8 cells need 8 steps, not possible in 3 + 4
    assert not arrival_exists(corridor, (1, 1), (9, 1),
                              [obstacle_positions(corridor, w, 30)], 6)
    # a stationary obstacle parked on the goal
    s = {"id": "s", "start": [9, 1], "velocity": [0, 0]}
    assert not arrival_exists(corridor, (1, 1), (9, 1), [obstacle_positions(corridor, s, 30)],
                              30)
    # the swap rule: AGV (1,1)->(2,1) while the obstacle goes (2,1)->(1,1) is a collision
    assert conflict((1, 1), (2, 1), (2, 1), (1, 1))
    assert not conflict((1, 1), (2, 1), (3, 1), (2, 2))
    # an obstacle present at the start at t = 0 is a collision already
    assert not arrival_exists(corridor, (1, 1), (9, 1),
                              [obstacle_positions(corridor, {"id": "x", "start": [1, 1],
                                                             "velocity": [0, 0]}, 5)], 5)
