"""The complete fleet methods (PIBT, LaCAM*, auto = first plan + LNS), checked against an
exhaustive joint search written here (feasibility and the optimal sum of costs on tiny maps),
the independent validator, and hand-made cases."""

from __future__ import annotations

import heapq
import itertools
import time

import numpy as np
import pytest

from agvplan.errors import InputError
from agvplan.fleet import AgentSpec, load_scen_instance, make_instance, plan_fleet
from agvplan.fleet.pibt import distance_table, pibt_step
from agvplan.grid import GridMap
from cli_run import run_cli
from fleet_validator import legal_step, validate

Cell = tuple[int, int]


# ----------------------------------------------------------------- the exhaustive joint search
def _moves(blocked: np.ndarray, c: Cell, conn: int) -> list[Cell]:
    out = []
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            n = (c[0] + dx, c[1] + dy)
            if legal_step(blocked, c, n, conn):
                out.append(n)
    return out


def _joint_ok(a: tuple[Cell, ...], b: tuple[Cell, ...]) -> bool:
    """No vertex, swap or diagonal-crossing conflict in the joint step a -> b."""
    if len(set(b)) < len(b):
        return False
    for i, j in itertools.combinations(range(len(a)), 2):
        if a[i] == b[j] and a[j] == b[i]:
            return False
        di = (b[i][0] - a[i][0], b[i][1] - a[i][1])
        dj = (b[j][0] - a[j][0], b[j][1] - a[j][1])
        if 0 not in di and 0 not in dj:
            if {a[j], b[j]} == {(b[i][0], a[i][1]), (a[i][0], b[i][1])}:
                return False
    return True


def exhaustive_soc(blocked: np.ndarray, starts, goals, conn: int) -> int | None:
    """Optimal sum of costs (arrival step at the goal, parked there after) by Dijkstra over
    (positions, finished AGVs); None when no conflict-free plan exists."""
    n = len(starts)
    full = (1 << n) - 1
    start = (tuple(starts), 0)
    best = {start: 0}
    heap = [(0, 0, start)]
    tick = itertools.count(1)
    while heap:
        cost, _, (pos, done) = heapq.heappop(heap)
        if cost > best[(pos, done)]:
            continue
        if done == full:
            return cost
        nexts = []
        for i in range(n):  # finish an AGV standing on its goal (it never moves again)
            if not done >> i & 1 and pos[i] == goals[i]:
                nexts.append(((pos, done | 1 << i), 0))
        options = [[pos[i]] if done >> i & 1 else _moves(blocked, pos[i], conn)
                   for i in range(n)]
        step = n - bin(done).count("1")
        for nxt in itertools.product(*options):
            if _joint_ok(pos, nxt):
                nexts.append(((tuple(nxt), done), step))
        for state, c in nexts:
            if cost + c < best.get(state, 1 << 30):
                best[state] = cost + c
                heapq.heappush(heap, (cost + c, next(tick), state))
    return None


def _tiny(rng: np.random.Generator, w: int, h: int, n: int, density: float, conn: int):
    while True:
        blocked = rng.random((h, w)) < density
        free = [(x, y) for y in range(h) for x in range(w) if not blocked[y, x]]
        if len(free) < n + 1:
            continue
        grid = GridMap(blocked, "tiny", connectivity=conn)
        pick = rng.permutation(len(free))
        starts = [free[k] for k in pick[:n]]
        goals = [free[k] for k in rng.permutation(len(free))[:n]]
        dist = distance_table(grid, np.array([grid.index(*g) for g in goals]))
        if all(dist[i, grid.index(*s)] >= 0 for i, s in enumerate(starts)):
            return grid, starts, goals


def _check(grid: GridMap, result) -> None:
    d = result.to_dict()
    errors = validate(grid.blocked, d["agents"], connectivity=grid.connectivity)
    assert errors == []


# cases: (width, height, agents, obstacle density, connectivity, count)
TINY = [(3, 3, 3, 0.0, 4, 6), (3, 3, 3, 0.0, 8, 4), (4, 3, 3, 0.15, 4, 6), (5, 5, 2, 0.25, 4, 8),
        (5, 5, 2, 0.2, 8, 8), (4, 4, 3, 0.3, 8, 4)]


@pytest.mark.parametrize(("w", "h", "n", "density", "conn", "count"), TINY)
def test_lacam_matches_exhaustive_search(w, h, n, density, conn, count):
    rng = np.random.default_rng(1000 * w + 100 * n + conn)
    feasible = infeasible = 0
    for k in range(count):
        grid, starts, goals = _tiny(rng, w, h, n, density, conn)
        inst = make_instance(grid, [AgentSpec(i, s, [g]) for i, (s, g) in
                                    enumerate(zip(starts, goals, strict=True))])
        opt = exhaustive_soc(grid.blocked, starts, goals, conn)
        r = plan_fleet(inst, "lacam", time_limit=20, seed=k)
        if opt is None:
            infeasible += 1
            assert r.to_dict()["metrics"]["status"] == "no_solution"
            assert r.planning_time_s < 1.0
            continue
        feasible += 1
        m = r.to_dict()["metrics"]
        assert m["status"] == "solved" and m["solved"]
        _check(grid, r)
        assert m["sum_of_costs"] == opt, (starts, goals, grid.blocked.astype(int).tolist())
    assert feasible > 0


def test_dead_end_swap_is_no_solution_fast():
    # a corridor closed at both ends: the two AGVs cannot pass each other
    grid = GridMap(np.zeros((1, 6), bool), "corridor", connectivity=4)
    inst = make_instance(grid, [AgentSpec("a", (1, 0), [(4, 0)]), AgentSpec("b", (4, 0), [(1, 0)])])
    t = time.perf_counter()
    r = plan_fleet(inst, "lacam", time_limit=10)
    assert time.perf_counter() - t < 1.0
    assert r.to_dict()["metrics"]["status"] == "no_solution"
    r = plan_fleet(inst)  # auto ends the same way
    assert r.to_dict()["metrics"]["status"] == "no_solution" and not r.solved


def test_cli_no_solution_is_exit_1_with_a_note(tmp_path, capsys):
    (tmp_path / "c.map").write_text("type octile\nheight 1\nwidth 6\nmap\n......\n")
    path = tmp_path / "c.yaml"
    path.write_text("map: c.map\nconnectivity: 4\nagvs:\n"
                    "  - {id: a, start: [1, 0], goals: [[4, 0]]}\n"
                    "  - {id: b, start: [4, 0], goals: [[1, 0]]}\n")
    code, out, err = run_cli(["fleet", path, "--json", tmp_path / "c.json"], capsys)
    assert code == 1 and "no solution" in out and err == ""


def test_corridor_with_a_bay_is_solved_optimally():
    # the same corridor with one side bay: solvable; exhaustive search gives the optimum
    blocked = np.ones((2, 6), bool)
    blocked[0, :] = False
    blocked[1, 2] = False
    grid = GridMap(blocked, "bay", connectivity=4)
    starts, goals = [(0, 0), (5, 0)], [(5, 0), (0, 0)]
    inst = make_instance(grid, [AgentSpec(i, s, [g]) for i, (s, g) in
                                enumerate(zip(starts, goals, strict=True))])
    opt = exhaustive_soc(blocked, starts, goals, 4)
    assert opt == 12  # by hand: A steps into the bay at t=3 as B follows it; 5 + 7
    for method in ("lacam", "auto"):
        r = plan_fleet(inst, method, time_limit=1)
        _check(grid, r)
        assert r.to_dict()["metrics"]["sum_of_costs"] == opt


@pytest.mark.parametrize("method", ["pibt", "lacam", "auto"])
def test_no_crossing_on_8_connected_maps(method):
    rng = np.random.default_rng(7)
    for k in range(6):
        blocked = rng.random((8, 8)) < 0.1
        grid = GridMap(blocked, "m", connectivity=8)
        free = [(x, y) for y in range(8) for x in range(8) if not blocked[y, x]]
        n = 20
        starts = [free[i] for i in rng.permutation(len(free))[:n]]
        goals = [free[i] for i in rng.permutation(len(free))[:n]]
        inst = make_instance(grid, [AgentSpec(i, s, [g]) for i, (s, g) in
                                    enumerate(zip(starts, goals, strict=True))])
        try:
            r = plan_fleet(inst, method, time_limit=0.2, seed=k)
        except InputError:  # a goal cut off by the obstacles
            continue
        if r.solved:
            _check(grid, r)  # the validator counts crossings


def test_pibt_step_contract():
    """One step: every AGV stays or moves to a neighbour, no vertex/swap/crossing conflict."""
    rng = np.random.default_rng(3)
    grid = GridMap(rng.random((10, 10)) < 0.15, "m", connectivity=8)
    free = np.nonzero(~grid.blocked.ravel())[0]
    pos = rng.choice(free, 30, replace=False).astype(np.int64)
    goals = rng.choice(free, 30, replace=False).astype(np.int64)
    dist = distance_table(grid, goals)
    prio = rng.random(30)
    for _ in range(40):
        nxt = pibt_step(grid.neighbor_table(), dist, pos, goals, prio, rng.random(100), 10)
        a = [grid.cell(int(c)) for c in pos]
        b = [grid.cell(int(c)) for c in nxt]
        assert all(legal_step(grid.blocked, u, v, 8) for u, v in zip(a, b, strict=True))
        assert _joint_ok(tuple(a), tuple(b))
        pos = nxt


def test_auto_on_a_scen_meets_the_quality_target(shared_data):
    base = shared_data / "movingai" / "mapf" / "random-32-32-10"
    inst = load_scen_instance(base / "random-32-32-10.map", base / "random-32-32-10-random-1.scen",
                              50)
    r = plan_fleet(inst, time_limit=0.5)
    m = r.to_dict()["metrics"]
    _check(inst.grid, r)
    assert m["solved"] and m["first_solution_s"] < 0.1
    first = [s for t, s in m["refinement"] if t <= 0.1]
    assert first and min(first) <= 1.01 * m["sum_of_costs_lower_bound"]
    assert [s for _, s in m["refinement"]] == sorted((s for _, s in m["refinement"]),
                                                       reverse=True)


def test_lacam_solves_where_prioritized_planning_fails(shared_data):
    base = shared_data / "movingai" / "mapf" / "room-32-32-4"
    inst = load_scen_instance(base / "room-32-32-4.map", base / "room-32-32-4-random-1.scen", 50)
    sipp = plan_fleet(inst, "sipp", order="shortest")
    assert not sipp.solved  # the table: 2 AGVs unscheduled
    r = plan_fleet(inst, time_limit=1)
    _check(inst.grid, r)
    m = r.to_dict()["metrics"]
    assert m["solved"] and m["method_used"] == "lacam"


@pytest.mark.parametrize("bad", ["duplicate start", "duplicate goal", "on obstacle", "crowded"])
def test_bad_input_is_exit_2(tmp_path, capsys, bad):
    lines = ["map: m8.map", "connectivity: 4", "agvs:"]
    (tmp_path / "m8.map").write_text("type octile\nheight 8\nwidth 8\nmap\n" + "........\n" * 8)
    agvs = [((0, 0), (5, 5)), ((1, 0), (6, 6))]
    if bad == "duplicate start":
        agvs[1] = ((0, 0), (6, 6))
    elif bad == "duplicate goal":
        agvs[1] = ((1, 0), (5, 5))
    (tmp_path / "m.map").write_text("type octile\nheight 2\nwidth 2\nmap\n.@\n..\n")
    if bad == "on obstacle":
        lines[0] = "map: m.map"
        agvs = [((1, 0), (0, 1))]
    if bad == "crowded":
        lines[0] = "map: m.map"
        agvs = [((0, 0), (0, 1)), ((0, 1), (1, 1)), ((1, 1), (0, 0)), ((0, 0), (1, 1))]
    for i, (s, g) in enumerate(agvs):
        lines.append(f"  - {{id: a{i}, start: [{s[0]}, {s[1]}], goals: [[{g[0]}, {g[1]}]]}}")
    path = tmp_path / "fleet.yaml"
    path.write_text("\n".join(lines) + "\n")
    code, _, err = run_cli(["fleet", path], capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("agvplan: error:"), err


def test_cli_default_is_auto_with_new_metrics(tmp_path, capsys, shared_data):
    base = shared_data / "movingai" / "mapf" / "maze-32-32-2"
    out = tmp_path / "s.json"
    code, text, err = run_cli([
        "fleet", base / "maze-32-32-2.map", "--scen", base / "maze-32-32-2-random-1.scen",
        "--agents", "20", "--time-limit", "0.5", "--json", out, "--set", "fleet.lns_size=4"],
        capsys)
    assert code == 0, err
    import json

    d = json.loads(out.read_text())
    assert list(d) == ["map", "connectivity", "method", "agents", "metrics"]
    assert d["method"] == "auto"
    for key in ("first_solution_s", "method_used", "refinement"):
        assert key in d["metrics"]
    code, _, err = run_cli(["fleet", base / "maze-32-32-2.map", "--scen",
                            base / "maze-32-32-2-random-1.scen", "--agents", "5",
                            "--set", "fleet.nope=1"], capsys)
    assert code == 2 and "unknown option fleet.nope" in err


def test_time_limit_stops_prioritized_methods(shared_data):
    base = shared_data / "movingai" / "mapf" / "warehouse-10-20-10-2-1"
    inst = load_scen_instance(base / "warehouse-10-20-10-2-1.map",
                              base / "warehouse-10-20-10-2-1-random-1.scen", 300)
    r = plan_fleet(inst, "sipp", time_limit=0.3)
    assert r.planning_time_s < 1.5
    m = r.to_dict()["metrics"]
    assert 0 < m["n_solved"] < 300 and not m["solved"] and m["status"] == "failed"
    _check(inst.grid, r)


def test_fleet_yaml_section_and_set_options(tmp_path, capsys):
    (tmp_path / "m8.map").write_text("type octile\nheight 8\nwidth 8\nmap\n" + "........\n" * 8)
    text = ("map: m8.map\nconnectivity: 8\nfleet: {method: sipp, reserve_starts: false}\nagvs:\n"
            "  - {id: a, start: [0, 0], goals: [[7, 7], {cell: [0, 7], service: 2}]}\n"
            "  - {id: b, start: [7, 7], goals: [[0, 0]], release: 3}\n")
    path = tmp_path / "f.yaml"
    path.write_text(text)
    out = tmp_path / "s.json"
    code, _, err = run_cli(["fleet", path, "--json", out], capsys)
    import json

    d = json.loads(out.read_text())
    assert code == 0, err
    assert d["method"] == "sipp"  # from the YAML's fleet: section
    code, _, err = run_cli(["fleet", path, "--json", out, "--set", "fleet.method=auto"], capsys)
    d = json.loads(out.read_text())
    assert code == 0 and d["method"] == "auto" and d["metrics"]["method_used"] == "sipp"
    blocked = np.zeros((8, 8), bool)
    assert validate(blocked, d["agents"], connectivity=8, services=[[0, 2], [0]]) == []
    code, _, err = run_cli(["fleet", path, "--method", "lacam"], capsys)
    assert code == 2 and "one goal per AGV" in err


def test_interruption_keeps_the_best_plan(shared_data):
    base = shared_data / "movingai" / "mapf" / "room-32-32-4"
    inst = load_scen_instance(base / "room-32-32-4.map", base / "room-32-32-4-random-1.scen", 50)
    seen: list[int] = []

    def progress(elapsed, limit, soc):
        if soc is not None:
            seen.append(soc)
            if len(seen) == 3:  # Ctrl-C during the refinement
                raise KeyboardInterrupt

    r = plan_fleet(inst, time_limit=5, progress=progress)
    m = r.to_dict()["metrics"]
    assert m["status"] == "interrupted" and m["solved"]
    assert m["sum_of_costs"] == seen[-1] and r.planning_time_s < 4
    _check(inst.grid, r)
