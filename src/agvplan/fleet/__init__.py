"""Many AGVs: reservations, ITW, SIPP, PIBT, LaCAM*, LNS refinement, execution, terminal.

>>> from agvplan.fleet import plan_fleet, load_scen_instance  # doctest: +SKIP
"""

from agvplan.fleet.config import METHODS, ORDERS, REROUTES, FleetConfig
from agvplan.fleet.instance import (
    AgentSpec,
    FleetInstance,
    load_fleet_yaml,
    load_scen_instance,
    make_instance,
)
from agvplan.fleet.plan import plan_fleet
from agvplan.fleet.reservations import INF, Reservations
from agvplan.fleet.schedule import AgentSchedule, FleetResult, find_conflicts

__all__ = [
    "INF",
    "METHODS",
    "ORDERS",
    "REROUTES",
    "AgentSchedule",
    "AgentSpec",
    "FleetConfig",
    "FleetInstance",
    "FleetResult",
    "Reservations",
    "find_conflicts",
    "load_fleet_yaml",
    "load_scen_instance",
    "make_instance",
    "plan_fleet",
]
