"""The fleet planning options: one record for :func:`agvplan.fleet.plan_fleet`, the ``fleet:``
section of a YAML file and ``agvplan fleet --set fleet.NAME=VALUE``.

>>> FleetConfig(w_max=20).method
'auto'
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from agvplan.options import Options

__all__ = ["FleetConfig", "METHODS", "ORDERS", "REROUTES"]

#: Fleet methods: the complete default, the paper's ITW, prioritized SIPP, no coordination,
#: PIBT alone and LaCAM*.
METHODS = ("auto", "itw", "sipp", "independent", "pibt", "lacam")
ORDERS = ("release", "longest", "shortest", "given")
REROUTES = ("detour", "sipp")


class FleetConfig(Options):
    """Options of fleet planning (every field is ``fleet.NAME`` on the command line)."""

    method: Literal["auto", "itw", "sipp", "independent", "pibt", "lacam"] = Field(
        "auto", description="auto (first plan by prioritized SIPP or LaCAM*, then LNS), itw "
        "(the paper's improved time window), sipp, independent, pibt or lacam")
    planner: str = Field("iaca-adpa+", description="spatial route planner of itw/independent")
    reroute: Literal["detour", "sipp"] = Field(
        "detour", description="ITW step (2): detour with the planner, or full-grid SIPP")
    margin: int = Field(0, ge=0, le=1000, description="safety margin delta in steps (>= 1 "
                        "forbids following; auto, pibt and lacam need 0)")
    order: Literal["release", "longest", "shortest", "given"] = Field(
        "release", description="priority order of the prioritized methods")
    w_max: int | None = Field(None, ge=0, description="ITW: wait above which a detour is "
                              "tried (default 2 * max(width, height))")
    priority_swap: bool = Field(True, description="prioritized: retry with failed AGVs first")
    reserve_starts: bool = Field(True, description="prioritized: starts of unplanned AGVs are "
                                 "walls")
    restarts: int = Field(0, ge=0, le=100_000, description="prioritized: extra passes with "
                          "random priority orders")
    time_limit: float = Field(2.0, gt=0, le=1e6, description="seconds for the whole plan; "
                              "auto refines until then, the others stop there")
    refine: bool = Field(True, description="auto/lacam/pibt: LNS refinement after the first "
                         "plan, until the time limit (lacam without: LaCAM* itself refines)")
    lns_size: int = Field(8, ge=1, le=10_000, description="LNS: AGVs re-planned per step")
    seed: int = Field(0, description="seed of the run's one random generator")
