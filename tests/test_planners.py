"""Contract tests applied to EVERY registered planner (issue 2 "Tests", SPEC 2, 9).

Small random maps and tiny budgets keep this fast. Every check is against the test's own oracles
(Dijkstra, path validator, length / turn / angle counters, I_conv / I_stab from the definitions of
SPEC 9), never against values produced by the code under test.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import agvplan
from agvplan.errors import InputError
from agvplan.grid import GridMap
from agvplan.planners.base import make_planner, registry
from agvplan.result import JSON_KEYS, Status
from oracles import (
    assert_valid_path,
    dijkstra,
    free_cells,
    i_conv,
    i_stab,
    length,
    step_legal,
    turning_angle,
    turns,
)

ANTS, ITERATIONS = 8, 6
PLANNERS = sorted(registry())


def _is_colony(name: str) -> bool:
    fields = registry()[name].Params.model_fields
    return "ants" in fields and "iterations" in fields


def _is_exact(name: str) -> bool:
    """Planners that must always return an optimal path (the A* yardstick)."""
    return name == "astar"


def budget(name: str) -> dict:
    """A tiny budget: colonies get ANTS x ITERATIONS, swarms a small swarm and one restart."""
    fields = registry()[name].Params.model_fields
    if _is_colony(name):
        return {"ants": ANTS, "iterations": ITERATIONS}
    out = {}
    if "particles" in fields:
        out["particles"] = ANTS
    if "iterations" in fields:
        out["iterations"] = ITERATIONS
    if "restarts" in fields:
        out["restarts"] = 1
    return out


# Every planner with its defaults, plus option variants that reach other engine branches.
VARIANTS: list[tuple[str, dict]] = [(n, {}) for n in PLANNERS]
_EXTRA = {
    "taca": [{"heuristic": "edge"}, {"directed": True}, {"max_ant_steps": 4}],
    "iaca": [{"deposit": "length", "normalize": True}, {"w_E": 0.3, "p_mutation": 1.0}],
    "iaca-adpa": [
        {"rollback": False},
        {"deadlock_scope": "last_edge", "zeta_trigger": "stagnation"},
        {"rollback_budget": 2, "directed": True, "zeta_schedule": "continuous"},
        {"smooth_path": True},
    ],
    "iaca-adpa+": [{"mmas": False, "deposit_ants": "all", "local_search": False}],
}
VARIANTS += [(n, kw) for n, extras in _EXTRA.items() if n in PLANNERS for kw in extras]


def _vid(v):
    name, kw = v
    return name + ("[" + ",".join(f"{k}={val}" for k, val in kw.items()) + "]" if kw else "")


MODELS = [(8, False), (8, True), (4, False)]


def check_result(res, blocked, start, goal, conn, cc, opt, name, iterations=ITERATIONS):
    """All contract checks of one solved or unsolved result against the oracles."""
    if math.isinf(opt):
        assert res.status is Status.NO_PATH, res.status
        assert res.path == [] and res.length is None
        return
    assert res.optimal_length == pytest.approx(opt, abs=1e-9)
    colony = _is_colony(name)
    if colony:
        h = res.history
        assert res.iterations == iterations
        assert all(len(h[k]) == iterations for k in ("iteration_best", "best_so_far", "mean",
                                                     "arrival_rate"))
        seen = None
        for it, bsf, mean, rate in zip(h["iteration_best"], h["best_so_far"], h["mean"],
                                       h["arrival_rate"], strict=True):
            assert 0.0 <= rate <= 1.0
            assert abs(rate * ANTS - round(rate * ANTS)) < 1e-9  # a count of ants
            assert (it is None) == (rate == 0.0) == (mean is None)
            if it is not None:
                assert it >= opt - 1e-9
                assert mean >= it - 1e-9
                seen = it if seen is None else min(seen, it)
            # best-so-far = running minimum of the iteration-best lengths (SPEC 9)
            if seen is None:
                assert bsf is None
            else:
                assert bsf == pytest.approx(seen, abs=1e-9)
        assert res.best_iteration == i_conv(h["best_so_far"])
        assert res.stable_iteration == i_stab(h["iteration_best"], h["best_so_far"])
        if res.status is Status.SOLVED:
            final = length(res.path)
            if res.params.get("smooth_path"):
                # SPEC 6.4 post-processing: the history describes the colony's own best path
                assert h["best_so_far"][-1] == pytest.approx(res.extra["unsmoothed_length"])
                assert final <= res.extra["unsmoothed_length"] + 1e-9
            else:
                assert h["best_so_far"][-1] == pytest.approx(final, abs=1e-9)
            assert res.ant_steps > 0
    if res.status is not Status.SOLVED:
        # a colony may lose every ant with a tiny budget (a swarm may find nothing feasible):
        # that is a timeout, never a wrong path
        assert not _is_exact(name) and res.status is Status.TIMEOUT, res.status
        assert res.path == [] and all(v is None for v in res.history["best_so_far"])
        return
    assert_valid_path(blocked, res.path, start, goal, conn, cc, simple=True)
    expected_len = length(res.path)
    assert expected_len >= opt - 1e-9
    assert res.length == pytest.approx(expected_len, abs=1e-9)
    assert res.turns == turns(res.path)
    assert res.turning_angle == pytest.approx(turning_angle(res.path), abs=1e-6)
    if opt > 0:
        assert res.gap == pytest.approx(expected_len / opt - 1.0, abs=1e-9)
    if _is_exact(name):
        assert res.length == pytest.approx(opt, abs=1e-9)


@pytest.mark.parametrize("variant", VARIANTS, ids=_vid)
@settings(
    max_examples=30,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.filter_too_much],
)
@given(
    w=st.integers(6, 12),
    h=st.integers(6, 12),
    density=st.floats(0.0, 0.4),
    map_seed=st.integers(0, 2**31 - 1),
    seed=st.integers(0, 2**31 - 1),
    model=st.sampled_from(MODELS),
    reachable=st.booleans(),
)
def test_planner_contract(variant, w, h, density, map_seed, seed, model, reachable):
    name, kw = variant
    conn, cc = model
    rng = np.random.default_rng(map_seed)
    blocked = rng.random((h, w)) < density
    cells = free_cells(blocked)
    assume(len(cells) >= 2)
    start = cells[int(rng.integers(len(cells)))]
    dist = dijkstra(blocked, start, None, conn, cc)
    pool = [c for c in cells if (c in dist) == reachable and c != start]
    assume(pool)
    goal = pool[int(rng.integers(len(pool)))]
    opt = dist.get(goal, math.inf)
    grid = GridMap(blocked, "rand", connectivity=conn, corner_cutting=cc)
    res = agvplan.plan(grid, start, goal, name, seed=seed, **budget(name), **kw)
    check_result(res, blocked, start, goal, conn, cc, opt, name)
    # same seed -> same result
    again = agvplan.plan(grid, start, goal, name, seed=seed, **budget(name), **kw)
    assert again.status == res.status and again.path == res.path
    assert again.history == res.history and again.ant_steps == res.ant_steps


@pytest.mark.parametrize("variant", VARIANTS, ids=_vid)
def test_classic_map_paper_scenario(variant):
    """The paper's map and start/goal with a small budget: full contract + determinism."""
    name, kw = variant
    grid = agvplan.builtin_map("classic")
    blocked = np.asarray(grid.blocked)
    s, t = grid.from_paper(1, 19), grid.from_paper(19, 1)
    opt = dijkstra(blocked, s, t)[t]
    assert opt == pytest.approx(37.0711, abs=1e-4)
    iters = 12
    kw = {**budget(name), **({"iterations": iters} if _is_colony(name) else {}), **kw}
    res = agvplan.plan(grid, s, t, name, seed=3, **kw)
    check_result(res, blocked, s, t, 8, False, opt, name, iterations=iters)
    # 8 ants x 12 iterations: some ant arrives (SPEC 11: even TACA gets ~17 % of its ants there);
    # the literal heuristic 1/d_ij carries no goal information, so it may lose every ant
    if (_is_colony(name) or _is_exact(name)) and kw.get("heuristic") != "edge" and (
        "max_ant_steps" not in kw
    ):
        assert res.status is Status.SOLVED


@pytest.mark.parametrize("name", PLANNERS)
def test_unreachable_goal_is_no_path(name):
    blocked = np.zeros((8, 9), dtype=bool)
    blocked[:, 4] = True  # a full wall between start and goal
    for conn, cc in MODELS:
        grid = GridMap(blocked, "wall", connectivity=conn, corner_cutting=cc)
        res = agvplan.plan(grid, (0, 3), (8, 4), name, seed=0, **budget(name))
        assert res.status is Status.NO_PATH and res.path == [] and res.length is None
        d = res.to_dict()
        assert d["status"] == "no_path"
    # enclosed goal: free but walled in on all eight sides
    blocked = np.zeros((7, 7), dtype=bool)
    blocked[2:5, 2:5] = True
    blocked[3, 3] = False
    res = agvplan.plan(GridMap(blocked), (0, 0), (3, 3), name, **budget(name))
    assert res.status is Status.NO_PATH


@pytest.mark.parametrize("name", [n for n in PLANNERS if _is_colony(n) or _is_exact(n)])
def test_adjacent_goal_is_captured(name):
    grid = GridMap(np.zeros((5, 5), dtype=bool))
    for goal in [(3, 3), (2, 1)]:
        res = agvplan.plan(grid, (2, 2), goal, name, seed=1, **budget(name))
        assert res.solved and res.path == [(2, 2), goal]  # goal capture (SPEC 2.2)
        assert res.length == pytest.approx(length([(2, 2), goal])) and res.turns == 0


# start == goal: was a ZeroDivisionError (Q / L with L = 0 in engine.run_colony) before the
# core short-circuited it in Planner.plan (commit bebc8b8).
@pytest.mark.parametrize("name", PLANNERS)
def test_start_equals_goal(name):
    grid = GridMap(np.zeros((5, 5), dtype=bool))
    res = agvplan.plan(grid, (2, 2), (2, 2), name, seed=1, **budget(name))
    assert res.solved and res.path == [(2, 2)] and res.length == 0.0
    assert res.gap == 0.0 and res.turns == 0 and res.optimal_length == 0.0


@pytest.mark.parametrize("name", [n for n in PLANNERS if _is_colony(n)])
def test_different_seeds_usually_differ(name):
    grid = agvplan.builtin_map("classic")
    s, t = grid.from_paper(1, 19), grid.from_paper(19, 1)
    runs = {
        json.dumps(agvplan.plan(grid, s, t, name, seed=k, ants=6, iterations=5).history)
        for k in range(4)
    }
    assert len(runs) > 1  # four seeds giving four identical histories would mean the seed is unused


@pytest.mark.parametrize("name", PLANNERS)
def test_plan_json(name):
    grid = agvplan.builtin_map("concave_trap")
    s, t = grid.from_paper(1, 19), grid.from_paper(19, 1)
    res = agvplan.plan(grid, s, t, name, seed=2, **budget(name))
    d = res.to_dict()
    assert tuple(d) == JSON_KEYS
    assert set(d["history"]) == {"iteration_best", "best_so_far", "mean", "arrival_rate"}
    text = json.dumps(d, allow_nan=False)  # no NaN / inf leaks into the JSON
    back = json.loads(text)
    assert back["start"] == [s[0], s[1]] and back["goal"] == [t[0], t[1]]
    assert back["seed"] == 2 and back["algorithm"] == name
    assert back["connectivity"] == 8 and back["corner_cutting"] is False
    if res.solved:
        assert [tuple(c) for c in back["path"]] == res.path
        assert back["length"] == pytest.approx(length(res.path))
        for a, b in zip(res.path, res.path[1:], strict=False):
            assert step_legal(np.asarray(grid.blocked), a, b)


# ---------------------------------------------------------------------------------- bad input
def _bad_params(name: str) -> list[dict]:
    fields = registry()[name].Params.model_fields
    bad: list[dict] = [{"no_such_parameter": 1}]
    if "ants" in fields:
        bad += [{"ants": -1}, {"ants": 0}, {"iterations": 0}, {"ants": "many"}]
    for f in ("alpha", "alpha_min", "alpha_max", "beta", "beta_min"):
        if f in fields:
            bad.append({f: -0.5})
    for f in ("zeta", "zeta0", "zeta_floor", "q0_max", "rho_max", "psi"):
        if f in fields:
            bad += [{f: 1.5}, {f: -0.1}]
    if "zeta_schedule" in fields:
        bad.append({"zeta_schedule": "nonsense"})
    return bad


BAD = [(n, kw) for n in PLANNERS for kw in _bad_params(n)]


@pytest.mark.parametrize(("name", "kw"), BAD, ids=[_vid(b) for b in BAD])
def test_bad_parameters_raise_input_error(name, kw):
    with pytest.raises(InputError) as exc:
        make_planner(name, **kw)
    msg = str(exc.value)
    assert next(iter(kw)) in msg and "\n" not in msg, msg
    grid = GridMap(np.zeros((4, 4), dtype=bool))
    with pytest.raises(InputError):
        agvplan.plan(grid, (0, 0), (3, 3), name, **kw)


def test_expected_planners_registered():
    assert {"astar", "taca", "taca-classic", "iaca", "iaca-adpa"} <= set(PLANNERS)
    listed = {a["name"] for a in agvplan.algorithms()}
    assert listed == set(PLANNERS)


def test_unknown_algorithm_and_bad_problem():
    grid = GridMap(np.array([[0, 0], [0, 1]], dtype=bool))
    with pytest.raises(InputError, match="no-such-algo"):
        agvplan.plan(grid, (0, 0), (1, 0), "no-such-algo")
    with pytest.raises(InputError, match="obstacle"):
        agvplan.plan(grid, (0, 0), (1, 1), "astar")
    with pytest.raises(InputError, match="outside"):
        agvplan.plan(grid, (5, 0), (1, 0), "astar")
    with pytest.raises(InputError):
        agvplan.plan(grid, (0, 0), (1, 0), "iaca-adpa", seed=-1)


# ---------------------------------------------------------------------------------- rollback
@settings(max_examples=25, deadline=None)
@given(
    w=st.integers(6, 12),
    h=st.integers(6, 12),
    density=st.floats(0.1, 0.45),
    map_seed=st.integers(0, 2**31 - 1),
    seed=st.integers(0, 2**31 - 1),
)
def test_unbounded_rollback_always_arrives(w, h, density, map_seed, seed):
    """SPEC 6.3 rollback keeps popped cells tabu, so with an unlimited pop budget an ant is a
    depth-first search: on a map where the goal is reachable, EVERY ant must arrive."""
    rng = np.random.default_rng(map_seed)
    blocked = rng.random((h, w)) < density
    cells = free_cells(blocked)
    assume(len(cells) >= 2)
    start = cells[int(rng.integers(len(cells)))]
    dist = dijkstra(blocked, start)
    pool = [c for c in dist if c != start]
    assume(pool)
    goal = pool[int(rng.integers(len(pool)))]
    n = w * h
    for name in [p for p in ("iaca-adpa", "iaca-adpa+") if p in PLANNERS]:
        res = agvplan.plan(
            GridMap(blocked), start, goal, name, seed=seed, ants=6, iterations=4,
            rollback_budget=n, max_ant_steps=4 * n,
        )
        assert res.solved
        assert res.history["arrival_rate"] == [1.0] * 4, (name, res.history["arrival_rate"])


def test_rollback_escapes_a_dead_end_pocket():
    """A corridor with side pockets: ADPA ants that enter one step back out (arrival rate 1),
    TACA ants that enter one are lost; the goal-greedy heuristic lures them in."""
    rows = [
        "#########",
        "S.......G",
        "#.#.#.#.#",
        "#.#.#.#.#",
        "#########",
    ]
    blocked = np.array([[ch == "#" for ch in r] for r in rows])
    grid = GridMap(blocked, "pockets")
    s, t = (0, 1), (8, 1)
    res = agvplan.plan(grid, s, t, "iaca-adpa", seed=0, ants=20, iterations=5)
    assert res.history["arrival_rate"] == [1.0] * 5
    assert res.path == [(x, 1) for x in range(9)]
    assert_valid_path(blocked, res.path, s, t)
    taca = agvplan.plan(grid, s, t, "taca", seed=0, ants=20, iterations=5)
    # at each pocket mouth eta^4 sends about a third of the ants down the pocket
    assert min(taca.history["arrival_rate"]) < 1.0


# ---------------------------------------------------------------------------------- heuristics
@pytest.mark.parametrize("kind", ["goal", "edge", "direction"])
def test_heuristic_tables_match_spec(kind):
    """SPEC 2.2 (eta = 1 / distance(candidate, goal); literal 1 / d_ij) and SPEC 5.1 (doubled
    for moves at an acute angle to start -> goal). Only ratios within one source cell matter
    (Eq. 2 and the ACS argmax are invariant to a per-source factor), so ratios are compared."""
    from agvplan.grid import DIRECTIONS
    from agvplan.planners.aco.colony import heuristic_table

    rng = np.random.default_rng(5)
    blocked = rng.random((9, 11)) < 0.25
    cells = free_cells(blocked)
    start, goal = cells[0], cells[-1]
    grid = GridMap(blocked, "h")
    eta = heuristic_table(grid, goal, kind, start).reshape(-1, 8)
    gdx, gdy = goal[0] - start[0], goal[1] - start[1]

    def oracle(x, y, dx, dy):
        jx, jy = x + dx, y + dy
        if kind == "edge":
            return 1.0 / math.hypot(dx, dy)
        v = 1.0 / math.hypot(jx - goal[0], jy - goal[1])
        if kind == "direction" and dx * gdx + dy * gdy > 0:  # angle < 90 degrees
            v *= 2.0
        return v

    checked = 0
    for x, y in cells:
        i = y * grid.width + x
        legal = []
        for d, (dx, dy) in enumerate(DIRECTIONS):
            if step_legal(blocked, (x, y), (x + dx, y + dy)):
                legal.append((d, dx, dy))
            else:
                assert eta[i, d] == 0.0
        if any((x + dx, y + dy) == goal for _, dx, dy in legal):
            continue  # goal capture: the goal's own value never enters Eq. 2
        for d1, dx1, dy1 in legal:
            for d2, dx2, dy2 in legal:
                expected = oracle(x, y, dx1, dy1) / oracle(x, y, dx2, dy2)
                assert eta[i, d1] / eta[i, d2] == pytest.approx(expected, rel=1e-12)
                checked += 1
    assert checked > 100


@pytest.mark.parametrize("name", [n for n in PLANNERS if _is_colony(n)])
def test_time_limit_stops_early(name):
    grid = agvplan.builtin_map("classic")
    s, t = grid.from_paper(1, 19), grid.from_paper(19, 1)
    res = agvplan.plan(grid, s, t, name, seed=0, ants=50, iterations=20000, time_limit=0.02)
    assert 1 <= res.iterations < 20000
    assert all(len(v) == res.iterations for v in res.history.values())
    assert res.best_iteration == i_conv(res.history["best_so_far"])
