"""The protective field around moving obstacles and the turning-walker scenarios (issue 12, 9).

Truths used: the move rules and the conflict test of tests/dynamic_oracle.py (written from the
scenario rules, not from the code), and its exact space-time search over the AGV's moves against
the obstacles' actual future (:func:`earliest_arrival`): a scenario is *avoidable* when it finds
a collision-free arrival within T_max. An arrival without a collision proves avoidability too,
so the oracle only has to be asked about the runs that fail.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import agvplan
from agvplan.dynamic import Obstacle, ScrollWindow, simulate
from agvplan.dynamic.generate import generate_scenarios
from agvplan.dynamic.safety import KEEP, FieldObstacle, appeared_on_agv, move_risk, reach
from agvplan.dynamic.scenario import load_scenario, parse_scenario
from agvplan.dynamic.walkers import WALKER_KINDS
from agvplan.errors import InputError
from agvplan.grid import GridMap
from cli_run import run_cli
from dynamic_oracle import KING, conflict, earliest_arrival, legal, obstacle_positions


def _grid(rows: list[str]) -> GridMap:
    return GridMap(np.array([[c == "1" for c in r] for r in rows]), "test")


def _tracks(blocked, obstacles: list[dict], T: int) -> list[list]:
    return [obstacle_positions(blocked, o, T) for o in obstacles]


def _check(res, blocked, obstacles: list[dict], eight=True) -> int:
    """Legal moves only; the collision count recomputed independently; returns it."""
    agv = res.agv
    for a, b in zip(agv, agv[1:], strict=False):
        assert a == b or legal(blocked, a, b, eight), (a, b)
    tracks = _tracks(blocked, obstacles, len(agv) - 1)
    hits = sum(tr[0] == agv[0] for tr in tracks) + sum(
        conflict(agv[t], agv[t + 1], tr[t], tr[t + 1])
        for t in range(len(agv) - 1) for tr in tracks)
    assert hits == res.collisions
    return hits


# ------------------------------------------------------------------ the field by hand
ROOM = ["000000", "010000", "000100", "000000", "001000"]


def _oracle_moves(blocked, o):
    """Where an obstacle at ``o`` can be one step later (scenario rules): stay or king step."""
    return [o] + [(o[0] + dx, o[1] + dy) for dx, dy in KING if (dx, dy) != (0, 0)
                  and legal(blocked, o, (o[0] + dx, o[1] + dy), eight=True)]


def test_field_is_exactly_the_cells_a_walker_can_meet():
    g = _grid(ROOM)
    free = [(x, y) for y in range(g.height) for x in range(g.width) if g.is_free(x, y)]
    for o in free:
        assert sorted(reach(g, o)) == sorted(_oracle_moves(g.blocked, o))
        fo = FieldObstacle(o, None, tuple(reach(g, o)))
        for a in free:
            if a == o:
                continue
            for c in [a] + [b for b in free if legal(g.blocked, a, b, eight=True)]:
                meets = any(conflict(a, c, o, o2) for o2 in _oracle_moves(g.blocked, o))
                assert (move_risk(a, c, [fo]) > 0) == meets, (o, a, c)


def test_risk_weights_the_likely_move():
    g = _grid(["000", "000", "000"])
    o = (1, 1)
    fo = FieldObstacle(o, (2, 1), tuple(reach(g, o)))  # moving east
    # 9 reachable cells: the likely one carries KEEP + (1 - KEEP) / 9
    assert move_risk((2, 0), (2, 1), [fo]) == pytest.approx(KEEP + (1 - KEEP) / 9)
    assert move_risk((0, 0), (0, 1), [fo]) == pytest.approx((1 - KEEP) / 9)
    unknown = FieldObstacle(o, None, tuple(reach(g, o)))
    assert move_risk((0, 0), (0, 1), [unknown]) == pytest.approx(1 / 9)
    assert move_risk((0, 0), (0, 0), [fo]) > 0  # staying next to it is not safe either


OPEN = ["0" * 12] * 7
ROW3 = [(x, 3) for x in range(12)]
#: walks east one row above the AGV, two cells ahead, then turns down and back west into it
BESIDE_THEN_TURNS = {"id": "w", "appear": 0,
                     "waypoints": [[3, 2], [4, 2], [5, 2], [6, 2], [6, 3], [5, 3], [4, 3],
                                   [3, 3], [2, 3]]}
#: crosses the AGV's row downwards and turns west onto the AGV's cell as the AGV steps in
CROSSES_THEN_TURNS = {"id": "w", "appear": 3,
                      "waypoints": [[6, 1], [6, 2], [6, 3], [5, 3], [4, 3], [3, 3], [2, 3]]}


def _obstacle(d: dict) -> Obstacle:
    return Obstacle(d["id"], d["appear"], waypoints=tuple(tuple(c) for c in d["waypoints"]))


@pytest.mark.parametrize("walker,kind", [(BESIDE_THEN_TURNS, "vertex"),
                                         (CROSSES_THEN_TURNS, "swap")])
def test_field_avoids_a_walker_that_turns_into_the_agv(walker, kind):
    g = _grid(OPEN)
    T = 4 * len(ROW3)
    runs = {f: simulate(g, (0, 3), (11, 3), [_obstacle(walker)], global_path=ROW3,
                        safety_field=f, max_steps=T) for f in (False, True)}
    # the paper's literal window (constant-velocity prediction) walks into it
    assert _check(runs[False], g.blocked, [walker]) >= 1
    assert runs[False].collision_log[0]["kind"] == kind
    # although a collision-free arrival exists
    opt = earliest_arrival(g.blocked, (0, 3), (11, 3), _tracks(g.blocked, [walker], T), T)
    assert opt is not None
    on = runs[True]
    assert _check(on, g.blocked, [walker]) == 0 and on.reached
    assert {"field_wait", "field_step"} & {e["kind"] for e in on.events}
    assert on.steps >= opt
    assert on.metrics["field_waits"] + on.metrics["field_steps"] >= 1


def test_staying_next_to_a_walker_is_worse_than_stepping_away():
    # the AGV's plan holds it at (4, 3); a walker passes one row above and turns onto it
    g = _grid(OPEN)
    walker = {"id": "w", "appear": 0, "waypoints": [[9, 2], [8, 2], [7, 2], [6, 2], [5, 2],
                                                    [4, 3], [3, 4], [2, 5]]}
    P = [(4, 3)] * 6 + [(4, 4), (4, 5), (4, 6)]
    T = 30
    off = simulate(g, (4, 3), (4, 6), [_obstacle(walker)], global_path=P, safety_field=False,
                   max_steps=T)
    assert _check(off, g.blocked, [walker]) == 1 and off.collision_log[0]["t"] == 5
    assert earliest_arrival(g.blocked, (4, 3), (4, 6), _tracks(g.blocked, [walker], T), T)
    res = simulate(g, (4, 3), (4, 6), [_obstacle(walker)], global_path=P, max_steps=T)
    assert _check(res, g.blocked, [walker]) == 0 and res.reached
    tr = _tracks(g.blocked, [walker], res.steps)[0]
    adjacent = [t for t in range(res.steps) if tr[t] is not None and
                max(abs(tr[t][0] - res.agv[t][0]), abs(tr[t][1] - res.agv[t][1])) <= 1]
    assert adjacent  # the walker did come next to the AGV ...
    for t in adjacent:  # ... and the AGV never stayed inside its field
        assert res.agv[t + 1] != res.agv[t], t
    assert "field_step" in {e["kind"] for e in res.events}


def test_a_parked_obstacle_loses_its_field():
    g = _grid(OPEN)
    w = ScrollWindow(g, (11, 3), safety_memory=2)
    cells = [(6, 3), (7, 3), (8, 3)] + [(8, 3)] * 5
    seen = []
    for t, c in enumerate(cells):
        est = w.sense(t, (6, 5), {"o": c})
        seen.append(bool(w.field_obstacles(t, est)))
    # moving until t = 2, then standing: field for 2 more steps, then parked
    assert seen == [True, True, True, True, True, False, False, False]
    # never seen moving: the field of the first sighting (unknown velocity) and two steps more
    w = ScrollWindow(g, (11, 3), safety_memory=3)
    assert [bool(w.field_obstacles(t, w.sense(t, (6, 5), {"p": (8, 3)}))) for t in range(5)] \
        == [True, True, True, False, False]


PARK_BESIDE = ["11111011111", "00000000000", "11111111111"]


@pytest.mark.parametrize("memory,reaches", [(None, True), (1000, False)])
def test_a_cart_parked_beside_a_corridor_does_not_close_it(memory, reaches):
    g = _grid(PARK_BESIDE)
    # seen moving into the niche at (5, 0), where it stops for good beside the corridor
    cart = Obstacle("cart", 0, start=(5, 1), velocity=(0, -1))
    P = [(x, 1) for x in range(2, 11)]
    res = simulate(g, (2, 1), (10, 1), [cart], global_path=P, safety_memory=memory)
    assert _check(res, g.blocked, [{"id": "cart", "start": [5, 1], "velocity": [0, -1]}]) == 0
    assert res.reached is reaches
    if reaches:
        assert res.steps <= len(P) - 1 + 2 * 3 + 2  # at most the memory's delay


def test_an_obstacle_appearing_on_the_agv_is_reported_apart():
    g = _grid(OPEN)
    walker = {"id": "pop", "appear": 2, "waypoints": [[2, 3], [2, 4]]}
    cart = {"id": "cart", "appear": 0, "start": [6, 3], "velocity": [-1, 0]}
    obs = [_obstacle(walker), Obstacle("cart", 0, start=(6, 3), velocity=(-1, 0))]
    res = simulate(g, (0, 3), (11, 3), obs, global_path=ROW3, safety_field=False, cautious=False,
                   max_steps=6)
    # the pop-up at t = 2 and the AGV's own collision with the (first seen at t = 2) cart
    assert _check(res, g.blocked, [walker, cart]) == 2
    got = appeared_on_agv(res.collision_log, res.obstacles)
    assert [(c["t"], c["obstacle"]) for c in got] == [(2, "pop")]


def test_window_options_in_scenario_files():
    doc = {"grid": OPEN, "agv": {"start": [0, 3], "goal": [11, 3]},
           "planner": {"algorithm": "astar"}, "obstacles": [BESIDE_THEN_TURNS],
           "window": {"safety_field": False}}
    assert parse_scenario(doc).run().scenario["safety_field"] is False
    assert parse_scenario({**doc, "window": {}}).run().scenario["safety_field"] is True
    with pytest.raises(InputError, match="safety_memory"):
        parse_scenario({**doc, "window": {"safety_memory": -1}})


# ------------------------------------------------------------------ generated walkers
def _turns(cells: list) -> int:
    steps = [(b[0] - a[0], b[1] - a[1]) for a, b in itertools.pairwise(cells)]
    moves = [s for s in steps if s != (0, 0)]
    return sum(u != v for u, v in itertools.pairwise(moves))


def test_walker_scenarios_are_valid_seeded_and_turn():
    grid = agvplan.builtin_map("classic")
    for kind in WALKER_KINDS:
        docs = generate_scenarios(kind, grid, 30, map_ref={"builtin": "classic"}, seed=5,
                                  algorithm="astar")
        again = generate_scenarios(kind, grid, 30, map_ref={"builtin": "classic"}, seed=5,
                                   algorithm="astar")
        other = generate_scenarios(kind, grid, 30, map_ref={"builtin": "classic"}, seed=6,
                                   algorithm="astar")
        assert docs == again and docs != other
        walkers = [o for d in docs for o in d["obstacles"]]
        for d in docs:
            parse_scenario(d, d["name"])  # scenario rules: king steps, no corner cutting
        for o in walkers:
            for a, b in itertools.pairwise(o["waypoints"]):
                assert a == b or legal(grid.blocked, tuple(a), tuple(b), eight=True)
        turning = [_turns(o["waypoints"]) >= 1 for o in walkers]
        if kind == "corners":
            assert all(turning)
        else:
            assert sum(turning) >= 0.8 * len(walkers)


N_PER_KIND = 150
N_OFF = 80  # scenarios per kind also run without the field


@pytest.fixture(scope="module")
def walker_runs():
    grid = agvplan.builtin_map("classic")
    rows = []
    for kind in WALKER_KINDS:
        docs = generate_scenarios(kind, grid, N_PER_KIND, map_ref={"builtin": "classic"},
                                  seed=2026, algorithm="astar")
        for i, doc in enumerate(docs):
            doc["window"]["safety_field"] = True
            on = parse_scenario(doc, doc["name"]).run()
            off = None
            if i < N_OFF:
                doc["window"]["safety_field"] = False
                off = parse_scenario(doc, doc["name"]).run()
            rows.append((grid, doc, on, off))
    return rows


def _avoidable(grid, doc, T) -> bool:
    tracks = _tracks(grid.blocked, doc["obstacles"], T)
    return earliest_arrival(grid.blocked, doc["agv"]["start"], doc["agv"]["goal"], tracks,
                            T) is not None


def test_field_solves_avoidable_walker_scenarios(walker_runs):
    clean = failed = 0
    names = []
    for grid, doc, on, _ in walker_runs:
        hits = _check(on, grid.blocked, doc["obstacles"])
        if on.reached and hits == 0:
            clean += 1  # an arrival without a collision proves the scenario avoidable
        elif _avoidable(grid, doc, on.scenario["max_steps"]):
            failed += 1
            names.append(doc["name"])
    rate = clean / (clean + failed)
    print(f"\nfield on: {clean + failed} avoidable walker scenarios, {rate:.2%} collision-free "
          f"and arrived; failed: {names}")
    assert clean + failed >= 250
    assert rate >= 0.995, names


def test_without_the_field_the_window_collides_on_avoidable_walker_scenarios(walker_runs):
    checked = collided = rescued = 0
    for grid, doc, on, off in walker_runs:
        if off is None:
            continue
        checked += 1
        if _check(off, grid.blocked, doc["obstacles"]) == 0:
            continue
        assert _avoidable(grid, doc, off.scenario["max_steps"]), doc["name"]
        collided += 1
        rescued += on.reached and on.collisions == 0
    print(f"\nfield off: {collided} of {checked} collide although avoidable; "
          f"the field rescues {rescued}")
    assert collided >= 0.15 * checked
    assert rescued >= collided - 1


@pytest.mark.parametrize("kind", WALKER_KINDS)
def test_walker_scenarios_from_the_cli_meet_the_agv_path(tmp_path, capsys, kind):
    out = tmp_path / kind
    code, _, err = run_cli(["scenarios", "generate", "--kind", kind, "--count", "3",
                            "--out", str(out), "--seed", "3"], capsys)
    assert code == 0, err
    files = sorted(out.glob("*.yaml"))
    assert len(files) == 3
    for f in files:
        scn = load_scenario(f)
        res = scn.run()
        P = res.global_path  # the generator's P (same planner and seed)
        obs = [{k: v for k, v in o.items() if v is not None}
               for o in scn.spec.model_dump()["obstacles"]]
        _check(res, scn.grid.blocked, obs)
        T = len(P) + 2
        tracks = _tracks(scn.grid.blocked, obs, T)
        slack = 0 if kind == "turning" else 1  # at P[j] at time j / next to it at j +- 1
        assert any(tr[t] is not None and max(abs(tr[t][0] - P[j][0]),
                                             abs(tr[t][1] - P[j][1])) <= slack
                   for tr in tracks for j in range(len(P))
                   for t in range(max(0, j - slack), min(T, j + slack) + 1)), f.name
