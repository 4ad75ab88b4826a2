"""Scroll-window fleet execution (issue 5 point 5; SPEC 7.1-7.3, 8.3 last bullet).

Every execution is re-checked by the independent validator (legal steps, starts, goals,
services) and by the collision checker below, written from SPEC 7.2 / 8.2 only: vertex, swap
and diagonal crossing among AGVs, parked (unplanned) AGVs and manned vehicles.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from agvplan.errors import InputError
from agvplan.fleet import AgentSpec, load_scen_instance, make_instance, plan_fleet
from agvplan.fleet.execute import _safety_commit, execute_schedule
from agvplan.fleet.terminal import make_tasks, make_terminal, terminal_instance
from agvplan.grid import GridMap
from cli_run import run_cli
from fleet_validator import validate
from oracles import require_shared

FAST = {"ants": 10, "iterations": 10}
KINDS = ("wait", "side_wait", "local_replan", "block_bypass", "global_replan", "step_aside")


def collisions(tracks) -> list[str]:
    """All vertex / swap / crossing collisions among timed tracks (``None`` = absent; a
    track shorter than the run stays at its last cell, as parked AGVs do)."""
    horizon = max(len(p) for p in tracks)

    def at(p, t):
        if t < len(p):
            return None if p[t] is None else tuple(p[t])
        return None if p[-1] is None else tuple(p[-1])

    out = []
    for t in range(horizon):
        cells = [at(p, t) for p in tracks]
        seen: dict = {}
        for i, c in enumerate(cells):
            if c is None:
                continue
            if c in seen:
                out.append(f"vertex {c} t={t} ({seen[c]}, {i})")
            seen[c] = i
        if t + 1 >= horizon:
            continue
        nxt = [at(p, t + 1) for p in tracks]
        for i in range(len(tracks)):
            for j in range(i + 1, len(tracks)):
                a0, a1, b0, b1 = cells[i], nxt[i], cells[j], nxt[j]
                if None in (a0, a1, b0, b1) or a0 == a1 or b0 == b1:
                    continue
                if (a0, a1) == (b1, b0):
                    out.append(f"swap {a0}<->{a1} t={t} ({i}, {j})")
                diag_a = a0[0] != a1[0] and a0[1] != a1[1]
                diag_b = b0[0] != b1[0] and b0[1] != b1[1]
                if diag_a and diag_b and {b0, b1} == {(a1[0], a0[1]), (a0[0], a1[1])}:
                    out.append(f"crossing {a0}->{a1} x {b0}->{b1} t={t} ({i}, {j})")
    return out


def check_execution(blocked, conn, r, ex, services=False):
    """Validator + collision checker; every AGV arrives or is reported as unfinished."""
    solved = [a for a in r.agents if a.solved]
    assert len(ex.paths) == len(solved)
    unfinished = set(ex.metrics["unfinished"])
    agents = []
    for a, p, arr in zip(solved, ex.paths, ex.arrivals, strict=True):
        at_goal = tuple(p[-1]) == tuple(a.spec.goal)
        assert at_goal == (a.spec.id not in unfinished), (a.spec.id, p[-1], a.spec.goal)
        d = {"start": a.spec.start, "goal": a.spec.goal if at_goal else p[-1], "path": p}
        if services and at_goal:
            d |= {"goals": a.spec.goals, "arrivals": arr}
        agents.append(d)
    svc = [a.spec.services for a in solved] if services else None
    assert validate(blocked, agents, connectivity=conn, services=svc) == []
    parked = [[a.spec.start] for a in r.agents if not a.solved]
    assert collisions([*ex.paths, *ex.obstacles, *parked]) == []
    m = ex.metrics
    assert m["collisions"] == 0 and m["local"] == "window"
    assert m["completed"] + len(unfinished) == m["n_agents"] == len(solved)
    assert m["deadlock"] == bool(unfinished)
    return m


def random_instance(rng):
    while True:
        h, w = int(rng.integers(8, 15)), int(rng.integers(8, 15))
        blocked = rng.random((h, w)) < 0.15
        conn = int(rng.choice([4, 8]))
        g = GridMap(blocked, "r", connectivity=conn)
        free = [tuple(int(v) for v in c[::-1]) for c in np.argwhere(~blocked)]
        n = min(int(rng.integers(2, 16)), len(free) // 4)
        pick = rng.permutation(len(free))
        agents = [AgentSpec(i, free[pick[i]], [free[pick[n + i]]]) for i in range(n)]
        try:
            return blocked, conn, plan_fleet(make_instance(g, agents), "sipp")
        except InputError:  # unreachable goal on this random map
            continue


# ------------------------------------------------------------------------- the safety check
def test_safety_commit_hand_cases():
    # following into a cell vacated in the same step: allowed at margin 0, not at margin 1
    pos, want = [(0, 0), (1, 0)], [(1, 0), (2, 0)]
    assert _safety_commit(pos, want, set(), [], set(), 0) == [True, True]
    assert _safety_commit(pos, want, set(), [], set(), 1) == [False, True]
    # entering the cell of an AGV that stays: rejected (the mover waits)
    assert _safety_commit(pos, [(1, 0), (1, 0)], set(), [], set(), 0) == [False, True]
    # swap: both rejected
    assert _safety_commit(pos, [(1, 0), (0, 0)], set(), [], set(), 0) == [False, False]
    # two AGVs into one free cell: the first in priority order gets it
    pos2, want2 = [(0, 0), (2, 0)], [(1, 0), (1, 0)]
    assert _safety_commit(pos2, want2, set(), [], set(), 0) == [True, False]
    # crossing diagonals inside one 2x2 block: the second is rejected
    pos3, want3 = [(0, 0), (1, 0)], [(1, 1), (0, 1)]
    assert _safety_commit(pos3, want3, set(), [], set(), 0) == [True, False]
    # a rotation of 4 around a 2x2 block is committed together; a vehicle's next cell is not
    rot = [(0, 0), (1, 0), (1, 1), (0, 1)]
    assert _safety_commit(rot, rot[1:] + rot[:1], set(), [], set(), 0) == [True] * 4
    assert _safety_commit(rot, rot[1:] + rot[:1], set(), [], set(), 1) == [False] * 4
    assert _safety_commit([(0, 0)], [(1, 0)], {(1, 0)}, [], set(), 0) == [False]
    # a vehicle moving (2,1) -> (1,1) and an AGV moving (1,1) -> (2,1): swap with a vehicle
    assert _safety_commit([(1, 1)], [(2, 1)], {(1, 1)}, [((2, 1), (1, 1))], {(2, 1)}, 0) == [
        False]


# ------------------------------------------------------------------------- execution
def test_far_apart_on_time_is_the_plan():
    # AGVs on rows 6 apart never see each other (R = 3): no delays -> exactly the timed plan
    g = GridMap(np.zeros((13, 12), bool), "open", connectivity=8)
    agents = [AgentSpec(0, (0, 0), [(11, 0)]), AgentSpec(1, (11, 6), [(0, 6)], release=2),
              AgentSpec(2, (0, 12), [(11, 12)])]
    r = plan_fleet(make_instance(g, agents), "sipp")
    ex = execute_schedule(r, local="window")
    assert ex.events == [] and ex.metrics["delay_cost"] == 0
    for planned, run in zip(r.paths(), ex.paths, strict=True):
        assert [tuple(c) for c in run[: len(planned)]] == [tuple(c) for c in planned]
    assert ex.metrics["makespan"] == 13  # release 2 + 11 steps


def test_random_instances_with_delays():
    rng = np.random.default_rng(11)
    totals = dict.fromkeys(KINDS, 0)
    done = n_agvs = runs = 0
    for k in range(100):
        blocked, conn, r = random_instance(rng)
        p = (0.1, 0.2, 0.3)[k % 3]
        ex = execute_schedule(r, delay_prob=p, seed=k, local="window")
        m = check_execution(blocked, conn, r, ex)
        for kind in KINDS:
            totals[kind] += m["events"][kind]
        done += m["completed"]
        n_agvs += m["n_agents"]
        runs += 1
        if not m["deadlock"]:
            assert m["delay_cost"] == m["sum_of_costs"] - m["planned_sum_of_costs"]
            assert m["makespan"] >= m["planned_makespan"] or m["injected_delays"] == 0
    assert runs == 100
    assert totals["local_replan"] > 0 and totals["side_wait"] > 0, totals
    assert totals["block_bypass"] + totals["global_replan"] + totals["step_aside"] > 0
    assert done >= 0.98 * n_agvs, (done, n_agvs)  # measured: 1 unfinished AGV in ~820


def test_terminals_with_manned_vehicles():
    from agvplan.cli.terminal_demo import manned_vehicles

    seen_vehicle = 0
    for seed, (q, b, n, tasks) in enumerate([(2, 3, 5, 8), (3, 4, 8, 14), (2, 5, 10, 16),
                                             (1, 2, 3, 6), (2, 4, 6, 10), (3, 3, 7, 12)]):
        lay = make_terminal(q, b)
        inst = terminal_instance(lay, n, make_tasks(lay, tasks, np.random.default_rng(seed)))
        r = plan_fleet(inst, "itw", planner="astar", seed=seed)
        vehicles = manned_vehicles(lay, (4 + seed, 20 + 3 * seed))
        ex = execute_schedule(r, delay_prob=(0.1, 0.2, 0.3)[seed % 3], seed=seed,
                              obstacles=vehicles, local="window")
        m = check_execution(lay.grid.blocked, 8, r, ex, services=True)
        assert not m["deadlock"] and m["completed"] == n
        assert m["delay_cost"] >= 0
        # the vehicles got through (each ends at its last cell, then leaves)
        for o, track in zip(vehicles, ex.obstacles, strict=True):
            present = [c for c in track if c is not None]
            assert tuple(present[-1]) == tuple(o[-1])
            seen_vehicle += any(e["detail"].get("obstacle", "").startswith("mv:")
                                for e in ex.events)
    assert seen_vehicle > 0  # the windows reacted to the manned vehicles


def test_same_seed_same_execution():
    rng = np.random.default_rng(5)
    blocked, conn, r = random_instance(rng)
    a = execute_schedule(r, delay_prob=0.25, seed=3, local="window")
    b = execute_schedule(r, delay_prob=0.25, seed=3, local="window")
    assert a.paths == b.paths and a.events == b.events and a.metrics == b.metrics
    c = execute_schedule(r, delay_prob=0.25, seed=4, local="window")
    assert c.metrics["injected_delays"] != a.metrics["injected_delays"] or c.paths != a.paths


def test_blocked_agv_is_reported_not_dropped():
    # a 1-wide corridor; a manned vehicle stands in it for good -> the AGV cannot arrive
    blocked = np.ones((3, 9), bool)
    blocked[1, :] = False
    g = GridMap(blocked, "corridor", connectivity=4)
    r = plan_fleet(make_instance(g, [AgentSpec("a", (0, 1), [(8, 1)])]), "sipp")
    ex = execute_schedule(r, obstacles=[[(5, 1)] * 400], local="window", stall_limit=10)
    m = ex.metrics
    assert m["deadlock"] and m["unfinished"] == ["a"] and m["completed"] == 0
    assert m["delay_cost"] is None and m["collisions"] == 0
    assert all(tuple(c) != (5, 1) for c in ex.paths[0])
    assert 2 <= max(c[0] for c in ex.paths[0]) <= 4  # it went on as far as it safely could
    # a step limit also reports the AGV
    ex = execute_schedule(r, local="window", max_steps=3)
    assert ex.metrics["unfinished"] == ["a"] and len(ex.paths[0]) == 4


def test_bad_options():
    g = GridMap(np.zeros((3, 3), bool), "s")
    r = plan_fleet(make_instance(g, [AgentSpec(0, (0, 0), [(2, 2)])]), "sipp")
    with pytest.raises(InputError, match="local"):
        execute_schedule(r, local="pso")
    with pytest.raises(InputError, match="radius"):
        execute_schedule(r, local="window", radius=0)
    with pytest.raises(InputError, match="re-planner"):
        execute_schedule(r, local="window", replan="nope")


# ------------------------------------------------------------------------- CLI
def test_cli_execute_window(tmp_path, capsys):
    d = require_shared() / "movingai" / "mapf" / "random-32-32-10"
    out = tmp_path / "s.json"
    base = ["fleet", str(d / "random-32-32-10.map"), "--scen",
            str(d / "random-32-32-10-random-1.scen"), "--agents", "15", "--method", "sipp"]
    code, text, err = run_cli([*base, "--json", str(out), "--execute", "--local", "window",
                           "--delay-prob", "0.2"], capsys)
    assert code == 0, err
    ex = json.loads(out.read_text())["metrics"]["execution"]
    assert ex["local"] == "window" and ex["collisions"] == 0 and ex["completed"] == 15
    assert set(ex["events"]) == set(KINDS)
    assert "execution: window mode" in text and "window events" in text
    code, _, err = run_cli([*base, "--execute", "--local", "pso"], capsys)
    assert code == 2 and err.startswith("agvplan: error:") and "--local" in err
    assert err.count("\n") == 1


def test_scen_50_agents_window():
    d = require_shared() / "movingai" / "mapf" / "random-32-32-10"
    inst = load_scen_instance(d / "random-32-32-10.map", d / "random-32-32-10-random-1.scen", 50)
    r = plan_fleet(inst, "sipp")
    ex = execute_schedule(r, delay_prob=0.2, seed=1, local="window")
    m = check_execution(inst.grid.blocked, 4, r, ex)
    assert m["completed"] == 50 and m["delay_cost"] > 0


def test_terminal_demo_runs_the_windows(tmp_path):
    from agvplan.cli.terminal_demo import run_terminal_demo

    d = run_terminal_demo(tmp_path / "demo", gif=False)
    e = d["execution"]
    assert e["local"] == "window" and e["completed"] == e["n_agents"] == 5
    ex = json.loads((tmp_path / "demo" / "execution.json").read_text())
    assert collisions([a["path"] for a in ex["agvs"]] + ex["manned_vehicles"]) == []
    assert ex["events"] and {ev["kind"] for ev in ex["events"]} <= set(KINDS)
    assert "window mode" in " ".join(d["summary"])


def test_margin_one_forbids_following():
    rng = np.random.default_rng(7)
    for k in range(15):
        blocked, conn, r0 = random_instance(rng)
        r = plan_fleet(r0.instance, "sipp", margin=1)
        ex = execute_schedule(r, delay_prob=0.2, seed=k, local="window", margin=1)
        check_execution(blocked, conn, r, ex)
        solved = [a for a in r.agents if a.solved]
        agents = [{"start": a.spec.start, "goal": p[-1], "path": p}
                  for a, p in zip(solved, ex.paths, strict=True)]
        assert validate(blocked, agents, connectivity=conn, margin=1) == []


def test_colony_global_replanner():
    rng = np.random.default_rng(8)
    blocked, conn, r = random_instance(rng)
    ex = execute_schedule(r, delay_prob=0.3, seed=1, local="window", replan="iaca-adpa")
    check_execution(blocked, conn, r, ex)
