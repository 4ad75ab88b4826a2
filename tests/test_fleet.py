"""Fleet planning: hand-built waiting cases, exactness of the waiting adjustment and of SIPP
against brute-force space-time searches, inputs, JSON, lower bound (issue 5)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from agvplan.errors import InputError
from agvplan.fleet import (
    AgentSpec,
    Reservations,
    load_fleet_yaml,
    load_scen_instance,
    make_instance,
    plan_fleet,
)
from agvplan.fleet.sipp import chain_schedule, sipp_leg
from agvplan.grid import GridMap
from fleet_validator import legal_step, step_distance, validate
from oracles import require_shared

FAST = {"ants": 20, "iterations": 20}




def grid_of(rows: list[str], connectivity: int = 4) -> GridMap:
    return GridMap(np.array([[ch == "@" for ch in r] for r in rows]), "t", connectivity=connectivity)


def check(grid: GridMap, result, margin: int = 0) -> dict:
    d = result.to_dict()
    errs = validate(grid.blocked, d["agents"], connectivity=grid.connectivity, margin=margin)
    assert errs == [], errs[:5]
    return d


def arrival(d: dict, i: int) -> int:
    """Step from which agent i stays at its goal, computed from the path itself."""
    p = d["agents"][i]["path"]
    t = len(p) - 1
    while t > 0 and p[t - 1] == p[-1]:
        t -= 1
    return t


# ------------------------------------------------------------------------- hand-built cases
CORRIDOR = [
    ".@@@@@.",
    ".......",
    "@@@@@@.",
]


@pytest.mark.parametrize("method", ["itw", "sipp"])
@pytest.mark.parametrize(("margin", "wait"), [(0, 6), (1, 7)])
def test_head_on_corridor_waits_outside(method, margin, wait):
    # A runs (0,1) -> (6,1) -> (6,2) and is at (k,1) at step k; B comes from the pocket (6,0)
    # and must not enter the corridor before A has left (6,1) at step 7 (step 8 with margin 1).
    g = grid_of(CORRIDOR)
    inst = make_instance(g, [AgentSpec("A", (0, 1), [(6, 2)]), AgentSpec("B", (6, 0), [(0, 0)])])
    r = plan_fleet(inst, method, order="given", margin=margin, planner_params=FAST)
    d = check(g, r, margin)
    assert arrival(d, 0) == 7
    assert arrival(d, 1) == 8 + wait
    assert d["metrics"]["total_wait"] == wait
    assert d["metrics"]["sum_of_costs"] == 7 + 8 + wait
    assert d["metrics"]["sum_of_costs_lower_bound"] == 15
    # B waits in its pocket, outside the corridor
    pb = [tuple(c) for c in d["agents"][1]["path"]]
    assert pb[: 7 + margin] == [(6, 0)] * (7 + margin)


CROSS = ["@@.@@", "@@.@@", ".....", "@@.@@", "@@.@@"]


@pytest.mark.parametrize("method", ["itw", "sipp"])
@pytest.mark.parametrize(("margin", "wait"), [(0, 1), (1, 2)])
def test_crossing_waits(method, margin, wait):
    g = grid_of(CROSS)
    inst = make_instance(g, [AgentSpec(0, (0, 2), [(4, 2)]), AgentSpec(1, (2, 0), [(2, 4)])])
    r = plan_fleet(inst, method, order="given", margin=margin, planner_params=FAST)
    d = check(g, r, margin)
    assert arrival(d, 0) == 4
    assert arrival(d, 1) == 4 + wait
    assert d["metrics"]["total_wait"] == wait
    assert d["metrics"]["conflicts_resolved"]["node"] == 1
    assert d["metrics"]["conflicts_resolved"]["by_wait"] == 1


def test_diagonal_crossing_is_a_conflict_and_is_waited_out():
    g = grid_of(["..", ".."], connectivity=8)
    inst = make_instance(g, [AgentSpec(0, (0, 0), [(1, 1)]), AgentSpec(1, (1, 0), [(0, 1)])])
    before = plan_fleet(inst, "independent", planner_params=FAST).to_dict()
    assert before["metrics"]["conflicts"] == {"node": 0, "swap": 0, "crossing": 1}
    assert before["metrics"]["solved"] is False
    assert any("crossing" in e for e in validate(g.blocked, before["agents"], connectivity=8))
    r = plan_fleet(inst, "itw", order="given", planner_params=FAST)
    d = check(g, r)
    assert d["metrics"]["conflicts_resolved"]["crossing"] == 1
    assert d["metrics"]["sum_of_costs"] == 3  # B waits one step, then moves diagonally
    assert d["metrics"]["total_wait"] == 1


PARKED = [".....", ".@@@.", "....."]


@pytest.mark.parametrize("reroute", ["detour", "sipp"])
def test_parked_agv_forces_a_detour(reroute):
    # A parks at (2,2) at step 1; B's shortest route (bottom row) is closed for ever, so
    # waiting cannot help and B takes the 8-step top route.
    g = grid_of(PARKED)
    inst = make_instance(g, [AgentSpec("A", (1, 2), [(2, 2)]), AgentSpec("B", (0, 2), [(4, 2)])])
    r = plan_fleet(inst, "itw", order="given", reroute=reroute, planner_params=FAST)
    d = check(g, r)
    assert arrival(d, 1) == 8
    assert d["metrics"]["total_wait"] == 0
    assert d["metrics"]["conflicts_resolved"]["by_reroute"] >= 1
    assert (2, 0) in [tuple(c) for c in d["agents"][1]["path"]]
    s = plan_fleet(inst, "sipp", order="given")
    assert arrival(check(g, s), 1) == 8


def test_blocked_corridor_is_reported_as_failure():
    # one-cell-wide corridor: A parks in the middle of B's only route
    g = grid_of(["......"])
    inst = make_instance(g, [AgentSpec("A", (1, 0), [(2, 0)]), AgentSpec("B", (0, 0), [(5, 0)])])
    for method in ("itw", "sipp"):
        r = plan_fleet(inst, method, order="given", priority_swap=False, planner_params=FAST)
        d = check(g, r)
        assert d["metrics"]["solved"] is False
        assert d["metrics"]["n_solved"] == 1
        assert d["agents"][1]["path"] == []


def test_priority_swap_rescues_a_blocked_agv():
    # A's goal (2,0) lies on B's only route; with A first, B is stuck behind the parked A.
    # Swapping (B first) solves both: B passes (2,0) at step 2, A arrives after it.
    g = grid_of(["......", "@.@@@@"])
    inst = make_instance(g, [AgentSpec("A", (1, 1), [(2, 0)]), AgentSpec("B", (0, 0), [(5, 0)])])
    r = plan_fleet(inst, "sipp", order="given")
    d = check(g, r)
    assert d["metrics"]["solved"] is True
    assert d["metrics"]["priority_swapped"] is True


def test_multi_goal_with_service_and_release():
    g = grid_of(["......", "......", "......"], connectivity=8)
    inst = make_instance(
        g,
        [
            AgentSpec("a", (0, 0), [(5, 0), (5, 2)], services=[3, 0], release=2),
            AgentSpec("b", (0, 2), [(3, 0)]),
        ],
    )
    for method in ("itw", "sipp"):
        r = plan_fleet(inst, method, planner_params=FAST)
        d = r.to_dict()
        assert validate(g.blocked, d["agents"], connectivity=8, services=[[3, 0], [0]]) == []
        a = d["agents"][0]
        assert a["goals"] == [[5, 0], [5, 2]]
        assert a["arrivals"][0] >= 2 + 5 and a["arrivals"][1] >= a["arrivals"][0] + 3 + 2
        assert [tuple(c) for c in a["path"][:3]] == [(0, 0)] * 3  # waits for its release
        assert d["metrics"]["sum_of_costs_lower_bound"] == (2 + 5 + 3 + 2) + 3
        assert "goals" not in d["agents"][1]


# ------------------------------------------------------------- exactness vs brute force
def _others_conflict(others, cell, t, margin):
    for p in others:
        for dt in range(-margin, margin + 1):
            tt = t + dt
            if tt >= 0 and p[min(tt, len(p) - 1)] == cell:
                return True
    return False


def _edge_bad(others, u, v, t):
    for p in others:
        a, b = p[min(t, len(p) - 1)], p[min(t + 1, len(p) - 1)]
        if (a, b) == (v, u):
            return True
        if u[0] != v[0] and u[1] != v[1] and {a, b} == {(v[0], u[1]), (u[0], v[1])}:
            return True
    return False


def _can_park(others, cell, t, margin, horizon):
    return not any(_others_conflict(others, cell, tt, margin) for tt in range(t, horizon))


def brute_earliest(blocked, conn, others, start, goal, release, margin, chain=None, tmax=80):
    """Space-time BFS (on the full grid, or on the chain if given): earliest parked arrival."""
    horizon = max([len(p) for p in others] + [0]) + margin + tmax
    if any(_others_conflict(others, start, t, margin) for t in range(release + 1)):
        return None
    frontier = {0 if chain else start}
    for t in range(release, tmax):
        nxt = set()
        for s in frontier:
            cell = chain[s] if chain else s
            if (s == len(chain) - 1 if chain else cell == goal) and _can_park(
                others, cell, t, margin, horizon
            ):
                return t
            if chain:
                cand = [s] + ([s + 1] if s + 1 < len(chain) else [])
            else:
                cand = [
                    (cell[0] + dx, cell[1] + dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)
                ]
            for n in cand:
                nc = chain[n] if chain else n
                if not legal_step(blocked, cell, nc, conn):
                    continue
                if _others_conflict(others, nc, t + 1, margin):
                    continue
                if nc != cell and _edge_bad(others, cell, nc, t):
                    continue
                nxt.add(n)
        frontier = nxt
    return None


def _random_case(rng, conn):
    h, w = int(rng.integers(4, 8)), int(rng.integers(4, 8))
    blocked = rng.random((h, w)) < 0.2
    g = GridMap(blocked, "r", connectivity=conn)
    free = [(x, y) for y in range(h) for x in range(w) if not blocked[y, x]]
    k = min(len(free) // 2, int(rng.integers(2, 7)))
    cells = [free[i] for i in rng.permutation(len(free))[: 2 * k]]
    return g, cells[:k], cells[k:]


@pytest.mark.parametrize("conn", [4, 8])
@pytest.mark.parametrize("margin", [0, 1])
def test_sipp_and_chain_are_exact_against_brute_force(conn, margin):
    rng = np.random.default_rng(100 + conn + margin)
    checked = 0
    for _ in range(40):
        g, starts, goals = _random_case(rng, conn)
        if any(step_distance(g.blocked, s, q, conn) < 0 for s, q in zip(starts, goals, strict=True)):
            continue
        agents = [AgentSpec(i, s, [q]) for i, (s, q) in enumerate(zip(starts, goals, strict=True))]
        other = plan_fleet(make_instance(g, agents[:-1]), "sipp", margin=margin)
        others = [[tuple(c) for c in p] for p in other.paths() if p]
        res = Reservations(g, margin)
        for i, p in enumerate(other.paths()):
            if p:
                res.add_path(i, p)
        me = agents[-1]
        release = int(rng.integers(0, 3))
        s, q = g.index(*me.start), g.index(*me.goal)
        leg = sipp_leg(res, s, q, t_from=0, t0=release)
        want = brute_earliest(g.blocked, conn, others, me.start, me.goal, release, margin)
        assert (leg is None) == (want is None)
        if leg is not None:
            assert int(leg.arrivals[-1]) == want
        # chain: the shortest static route of the last agent
        from agvplan.planners.astar import astar  # yardstick only: a fixed route to test on

        route, _ = astar(g, me.start, me.goal)
        arr = chain_schedule(res, np.array([g.index(*c) for c in route]),
                             np.zeros(len(route), np.int64), t_from=0, t0=release)
        want_c = brute_earliest(g.blocked, conn, others, me.start, me.goal, release, margin,
                                chain=route)
        assert (arr is None) == (want_c is None)
        if arr is not None:
            assert int(arr[-1]) == want_c
            checked += 1
    assert checked >= 10


# ------------------------------------------------------------------------- inputs / output
def test_bad_inputs_are_clear_errors(tmp_path):
    g = grid_of(["....", ".@..", "...."])
    with pytest.raises(InputError, match="same start"):
        make_instance(g, [AgentSpec(0, (0, 0), [(3, 0)]), AgentSpec(1, (0, 0), [(3, 2)])])
    with pytest.raises(InputError, match="obstacle"):
        make_instance(g, [AgentSpec(0, (0, 0), [(1, 1)])])
    with pytest.raises(InputError, match="same final goal"):
        make_instance(g, [AgentSpec(0, (0, 0), [(3, 0)]), AgentSpec(1, (0, 2), [(3, 0)])])
    with pytest.raises(InputError, match="outside"):
        make_instance(g, [AgentSpec(0, (0, 0), [(9, 0)])])
    inst = make_instance(g, [AgentSpec(0, (0, 0), [(3, 0)])])
    with pytest.raises(InputError, match="method"):
        plan_fleet(inst, "cbs")
    with pytest.raises(InputError, match="unknown algorithm"):
        plan_fleet(inst, "itw", planner="nope")
    bad = tmp_path / "f.yaml"
    bad.write_text("map: nowhere.map\nagvs: []\n")
    with pytest.raises(InputError, match="agvs"):
        load_fleet_yaml(bad)
    bad.write_text("map: [unclosed\n")
    with pytest.raises(InputError, match="YAML"):
        load_fleet_yaml(bad)


def test_scen_too_many_agents_and_map_mismatch():
    d = require_shared() / "movingai" / "mapf" / "random-32-32-10"
    with pytest.raises(InputError, match="461 rows"):
        load_scen_instance(d / "random-32-32-10.map", d / "random-32-32-10-random-1.scen", 462)
    w = require_shared() / "movingai" / "mapf" / "room-32-32-4" / "room-32-32-4.map"
    wh = require_shared() / "movingai" / "mapf" / "warehouse-10-20-10-2-1"
    with pytest.raises(InputError, match="map"):
        load_scen_instance(w, wh / "warehouse-10-20-10-2-1-random-1.scen", 5)


def test_lower_bound_matches_lacam_1113():
    d = require_shared() / "movingai" / "mapf" / "random-32-32-10"
    inst = load_scen_instance(d / "random-32-32-10.map", d / "random-32-32-10-random-1.scen", 50)
    assert inst.grid.connectivity == 4
    r = plan_fleet(inst, "sipp")
    m = r.to_dict()["metrics"]
    assert m["sum_of_costs_lower_bound"] == 1113  # LaCAM README soc_lb
    own = [step_distance(inst.grid.blocked, a.start, a.goal, 4) for a in inst.agents]
    assert sum(own) == 1113 and max(own) == 53  # and makespan_lb 53
    assert m["solved"] and m["n_solved"] == 50
    assert m["sum_of_costs"] >= 1113 and m["makespan"] >= 53
    check(inst.grid, r)


def test_schedule_json_keys_and_paths(tmp_path):
    g = grid_of(CROSS)
    inst = make_instance(g, [AgentSpec(0, (0, 2), [(4, 2)]), AgentSpec(1, (2, 0), [(2, 4)])])
    r = plan_fleet(inst, "itw", planner_params=FAST)
    out = tmp_path / "s.json"
    r.write_json(out)
    d = json.loads(out.read_text())
    assert list(d) == ["map", "connectivity", "method", "agents", "metrics"]
    assert d["method"] == "itw" and d["connectivity"] == 4
    for a in d["agents"]:
        assert list(a) == ["id", "start", "goal", "path"]
        assert a["path"][0] == a["start"] and a["path"][-1] == a["goal"]
    need = {"solved", "n_agents", "n_solved", "makespan", "sum_of_costs",
            "sum_of_costs_lower_bound", "total_wait", "conflicts_resolved", "planning_time_s"}
    assert need <= set(d["metrics"])
    assert d["metrics"]["makespan"] == max(arrival(d, i) for i in range(2))


def test_same_seed_same_schedule():
    g = grid_of(["........", "..@@....", "........", "....@@..", "........"], connectivity=8)
    agents = [AgentSpec(i, (0, i), [(7, 4 - i)]) for i in range(5)]
    a = plan_fleet(make_instance(g, agents), "itw", seed=3, planner_params=FAST).to_dict()
    agents = [AgentSpec(i, (0, i), [(7, 4 - i)]) for i in range(5)]
    b = plan_fleet(make_instance(g, agents), "itw", seed=3, planner_params=FAST).to_dict()
    a["metrics"].pop("planning_time_s")
    b["metrics"].pop("planning_time_s")
    assert a == b


@pytest.mark.parametrize("method", ["itw", "sipp"])
def test_repeated_goal_adds_both_services(method):
    # the same cell twice in a row (drop-off then pick-up at one crane): 2 + 3 service steps
    g = grid_of(["......", "......"], connectivity=8)
    spec = AgentSpec("a", (0, 0), [(3, 0), (3, 0), (5, 1)], services=[2, 3, 0])
    d = plan_fleet(make_instance(g, [spec]), method, planner_params=FAST).to_dict()
    a = d["agents"][0]
    assert validate(g.blocked, d["agents"], connectivity=8, services=[[2, 3, 0]]) == []
    path = [tuple(c) for c in a["path"]]
    assert path[3:9] == [(3, 0)] * 6 and path[9] != (3, 0)  # arrive at 3, stay 5 steps, leave
    assert arrival(d, 0) == 3 + 5 + 2
    assert d["metrics"]["sum_of_costs_lower_bound"] == 10 and d["metrics"]["total_wait"] == 0


def test_reservation_table_primitives():
    from agvplan.fleet.reservations import INF, edge_conflict

    g = grid_of(["...", "...", "..."], connectivity=8)
    res = Reservations(g, margin=0)
    res.add_path(7, [(0, 0), (1, 1), (1, 1), (2, 1)])  # diagonal at step 0, waits, east
    assert res.windows((0, 0)) == [(0, 0, 7)]
    assert res.windows((1, 1)) == [(1, 2, 7)]
    assert res.windows((2, 1)) == [(3, INF, 7)]
    assert res.blocker((1, 1), 2) == 7 and res.blocker((1, 1), 3) == -1
    arrays = (*res.arrays, g.width)
    c = g.index
    # the other diagonal of the same 2x2 block in step 0 crosses; in step 1 it does not
    assert edge_conflict(*arrays, c(1, 0), c(0, 1), 0) == 3
    assert edge_conflict(*arrays, c(0, 1), c(1, 0), 0) == 3
    assert edge_conflict(*arrays, c(1, 0), c(0, 1), 1) == 0
    # head-on: entering (1,1) from (2,1) while 7 goes (1,1) -> (2,1) in step 2
    assert edge_conflict(*arrays, c(2, 1), c(1, 1), 2) == 2
    assert edge_conflict(*arrays, c(2, 1), c(1, 1), 1) == 0
    wide = Reservations(g, margin=1)
    wide.add_path(7, [(0, 0), (1, 1), (1, 1), (2, 1)])
    assert wide.blocker((1, 1), 3) == 7 and wide.blocker((1, 1), 4) == -1
    res.remove_agent(7)
    assert res.windows((1, 1)) == [] and res.blocker((2, 1), 50) == -1
