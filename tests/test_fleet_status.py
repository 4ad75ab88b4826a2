"""One outcome vocabulary for fleets (issue 10): ``AgentSchedule.status`` and
``FleetResult.status`` are :class:`agvplan.result.Status` members, the schedule JSON keeps its
strings, and bench fleet rows store the fleet's status.

Truth used: two AGVs that must swap the ends of a one-lane corridor cannot both arrive (neither
can pass the other), hand-checked; their lower bound is 3 + 3 steps.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from agvplan.bench.runner import run_experiment
from agvplan.bench.spec import load_spec
from agvplan.bench.store import Store
from agvplan.fleet import AgentSpec, make_instance, plan_fleet
from agvplan.fleet.schedule import AgentSchedule
from agvplan.grid import GridMap
from agvplan.result import Status

CORRIDOR = GridMap(np.zeros((1, 4), dtype=bool), "corridor", connectivity=4)
SWAP = [AgentSpec(id=0, start=(0, 0), goals=[(3, 0)]), AgentSpec(id=1, start=(3, 0), goals=[(0, 0)])]


@pytest.mark.parametrize(("method", "status"), [("sipp", Status.FAILED),
                                                ("lacam", Status.NO_SOLUTION)])
def test_swap_in_a_corridor_has_a_typed_outcome(method: str, status: Status) -> None:
    res = plan_fleet(make_instance(CORRIDOR, SWAP), method, time_limit=2.0)
    assert res.status is status and not res.solved
    assert all(isinstance(a.status, Status) for a in res.agents)
    doc = json.loads(json.dumps(res.to_dict()))
    assert doc["metrics"]["status"] == status.value
    assert doc["metrics"]["sum_of_costs_lower_bound"] == 6
    failed = [a for a in doc["agents"] if a["path"] == []]
    assert failed and all(a["status"] == "failed" for a in failed)


def test_one_agv_alone_is_solved_with_hand_computed_metrics() -> None:
    res = plan_fleet(make_instance(CORRIDOR, SWAP[:1]), "sipp")
    assert res.status is Status.SOLVED and res.agents[0].status is Status.SOLVED
    m = res.to_dict()["metrics"]
    assert (m["status"], m["makespan"], m["sum_of_costs"], m["sum_of_costs_lower_bound"]) == (
        "solved", 3, 3, 3)
    assert "status" not in res.to_dict()["agents"][0]


def test_plain_strings_become_status_members() -> None:
    assert AgentSchedule(SWAP[0], status="solved").status is Status.SOLVED  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        AgentSchedule(SWAP[0], status="done")  # type: ignore[arg-type]


def test_bench_fleet_rows_store_the_fleet_status(tmp_path: Path) -> None:
    (tmp_path / "c.map").write_text("type octile\nheight 1\nwidth 4\nmap\n....\n")
    (tmp_path / "c.scen").write_text("version 1\n0\tc.map\t4\t1\t0\t0\t3\t0\t3\n"
                                     "0\tc.map\t4\t1\t3\t0\t0\t0\t3\n")
    spec = {"kind": "fleet", "name": "swap", "connectivity": 4,
            "fleets": [{"map": str(tmp_path / "c.map"), "scen": str(tmp_path / "c.scen"),
                        "agents": [2]}],
            "algorithms": [{"name": "sipp"},
                           {"name": "lacam", "params": {"time_limit": 2.0}}],
            "seeds": 1}
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(spec))
    exp = load_spec(tmp_path / "s.yaml")
    s = run_experiment(exp, tmp_path / "out", workers=0, progress=False)
    assert s.errors == 0
    with Store(tmp_path / "out", create=False) as store:
        got = {r["algorithm"]: r["status"] for r in store.rows()}
    assert got == {"sipp": "failed", "lacam": "no_solution"}
