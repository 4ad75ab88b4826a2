"""Every fleet schedule checked by the independent validator: >= 200 random instances per
method, the MovingAI MAPF scens with 10, 50 and 100 agents, generated terminals (issue 5)."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest

from agvplan.fleet import AgentSpec, load_scen_instance, make_instance, plan_fleet
from agvplan.grid import GridMap
from fleet_validator import step_distance, validate
from oracles import require_shared

FAST = {"ants": 8, "iterations": 8}




def _component(blocked: np.ndarray, seed_cell, conn: int) -> list[tuple[int, int]]:
    h, w = blocked.shape
    seen = {seed_cell}
    q = deque([seed_cell])
    steps = [(1, 0), (-1, 0), (0, 1), (0, -1)]
    if conn == 8:
        steps += [(1, 1), (1, -1), (-1, 1), (-1, -1)]
    while q:
        x, y = q.popleft()
        for dx, dy in steps:
            n = (x + dx, y + dy)
            if not (0 <= n[0] < w and 0 <= n[1] < h) or blocked[n[1], n[0]] or n in seen:
                continue
            if dx and dy and (blocked[y, x + dx] or blocked[y + dy, x]):
                continue
            seen.add(n)
            q.append(n)
    return sorted(seen)


def random_instance(rng: np.random.Generator):
    h, w = int(rng.integers(6, 17)), int(rng.integers(6, 17))
    conn = int(rng.choice([4, 8]))
    blocked = rng.random((h, w)) < rng.uniform(0.0, 0.3)
    free = np.argwhere(~blocked)
    y, x = free[int(rng.integers(len(free)))]
    comp = _component(blocked, (int(x), int(y)), conn)
    n = min(int(rng.integers(2, 31)), len(comp) // 3)
    if n < 2:
        return None
    pick = rng.permutation(len(comp))
    starts = [comp[i] for i in pick[:n]]
    goals = [comp[i] for i in pick[n : 2 * n]]
    release = [int(rng.integers(0, 4)) if rng.random() < 0.3 else 0 for _ in range(n)]
    g = GridMap(blocked, "rand", connectivity=conn)
    agents = [AgentSpec(i, s, [q], release=r) for i, (s, q, r) in
              enumerate(zip(starts, goals, release, strict=True))]
    return make_instance(g, agents), int(rng.choice([0, 0, 1]))


def check_result(inst, result, margin: int) -> dict:
    g = inst.grid
    d = result.to_dict()
    m = d["metrics"]
    errs = validate(g.blocked, d["agents"], connectivity=g.connectivity, margin=margin)
    assert errs == [], errs[:5]
    if result.failed_on_map:  # failed AGVs stay parked at their starts: nobody may pass them
        parked = [{"id": f"failed-{a['id']}", "start": a["start"], "goal": a["start"],
                   "path": [a["start"]]} for a in d["agents"] if not a["path"]]
        everyone = [a for a in d["agents"] if a["path"]] + parked
        errs = validate(g.blocked, everyone, connectivity=g.connectivity, margin=margin)
        assert errs == [], errs[:5]
    solved = [a for a in d["agents"] if a["path"]]
    assert m["n_agents"] == len(inst.agents)
    assert m["n_solved"] == len(solved)
    assert m["solved"] == (len(solved) == len(inst.agents))
    lbs = [
        a.release + step_distance(g.blocked, a.start, a.goal, g.connectivity) for a in inst.agents
    ]
    assert m["sum_of_costs_lower_bound"] == sum(lbs)
    for a, spec, lb in zip(d["agents"], inst.agents, lbs, strict=True):
        if a["path"]:
            assert len(a["path"]) - 1 >= lb
            assert all(tuple(c) == spec.start for c in a["path"][: spec.release + 1])
    if m["solved"]:
        assert m["sum_of_costs"] >= m["sum_of_costs_lower_bound"]
    return m


@pytest.mark.parametrize("method", ["sipp", "itw"])
def test_random_instances_are_conflict_free(method):
    rng = np.random.default_rng(2024 if method == "sipp" else 7)
    done = solved = agents_ok = agents_all = 0
    while done < 200:
        made = random_instance(rng)
        if made is None:
            continue
        inst, margin = made
        kw = {"planner_params": FAST, "reroute": "sipp" if done % 2 else "detour"}
        if done % 3 == 0:
            kw["order"] = "shortest"
        result = plan_fleet(inst, method, margin=margin, seed=done, **kw)
        m = check_result(inst, result, margin)
        solved += m["solved"]
        agents_ok += m["n_solved"]
        agents_all += m["n_agents"]
        done += 1
    print(f"{method}: {solved}/200 instances, {agents_ok}/{agents_all} AGVs solved")
    # prioritized planning is incomplete (up to 30 AGVs on small maps, margin 1): measured
    # 114/200 and 2669/3115 AGVs for SIPP, 108/200 and 2428/2880 for ITW (seeds as above)
    assert solved >= 100 and agents_ok >= 0.8 * agents_all


def test_random_independent_reports_its_conflicts():
    rng = np.random.default_rng(11)
    done = with_conflicts = 0
    while done < 200:
        made = random_instance(rng)
        if made is None:
            continue
        inst, _ = made
        d = plan_fleet(inst, "independent", planner_params=FAST, seed=done).to_dict()
        g = inst.grid
        errs = validate(g.blocked, d["agents"], connectivity=g.connectivity)
        conflicts = [e for e in errs if "conflict" in e]
        assert [e for e in errs if "conflict" not in e] == []
        assert d["metrics"]["solved"] == (not conflicts)
        assert (sum(d["metrics"]["conflicts"].values()) > 0) == bool(conflicts)
        with_conflicts += bool(conflicts)
        done += 1
    assert with_conflicts > 50


@pytest.mark.parametrize("name", ["random-32-32-10", "warehouse-10-20-10-2-1", "room-32-32-4"])
@pytest.mark.parametrize("n", [10, 50, 100])
def test_movingai_scens(name, n):
    d = require_shared() / "movingai" / "mapf" / name
    inst = load_scen_instance(d / f"{name}.map", d / f"{name}-random-1.scen", n)
    r = plan_fleet(inst, "sipp", order="shortest", reserve_starts=False)
    m = check_result(inst, r, 0)
    if name != "room-32-32-4":
        assert m["solved"]
    if n <= 50:
        inst = load_scen_instance(d / f"{name}.map", d / f"{name}-random-1.scen", n)
        r = plan_fleet(inst, "itw", reroute="sipp", planner_params=FAST, order="shortest")
        check_result(inst, r, 0)


def test_movingai_margin_one():
    d = require_shared() / "movingai" / "mapf" / "random-32-32-10"
    inst = load_scen_instance(d / "random-32-32-10.map", d / "random-32-32-10-random-1.scen", 50)
    check_result(inst, plan_fleet(inst, "sipp", margin=1), 1)


@pytest.mark.parametrize("seed", range(6))
def test_generated_terminals(seed):
    from agvplan.fleet.terminal import make_tasks, make_terminal, terminal_instance

    rng = np.random.default_rng(seed)
    q, b = int(rng.integers(1, 4)), int(rng.integers(2, 6))
    lay = make_terminal(q, b, connectivity=int(rng.choice([4, 8])))
    n = int(rng.integers(2, min(10, len(lay.depots)) + 1))
    inst = terminal_instance(lay, n, make_tasks(lay, int(rng.integers(n, 3 * n)), rng))
    services = [a.services for a in inst.agents]
    for method in ("itw", "sipp"):
        margin = seed % 2
        d = plan_fleet(inst, method, margin=margin, planner_params=FAST, seed=seed).to_dict()
        errs = validate(lay.grid.blocked, d["agents"], connectivity=lay.grid.connectivity,
                        margin=margin, services=services)
        assert errs == [], errs[:5]
        assert d["metrics"]["solved"]  # measured: all 6 x 2 solved
