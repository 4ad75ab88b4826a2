"""Moving obstacles: scroll window, PSO local re-planning and a simulator (SPEC 7, issue 4)."""

from agvplan.dynamic.obstacles import Obstacle, obstacle_tracks
from agvplan.dynamic.scenario import Scenario, load_scenario, parse_scenario
from agvplan.dynamic.simulate import TRAJECTORY_KEYS, SimResult, simulate
from agvplan.dynamic.window import EVENT_KINDS, ScrollWindow

__all__ = [
    "EVENT_KINDS",
    "TRAJECTORY_KEYS",
    "Obstacle",
    "Scenario",
    "ScrollWindow",
    "SimResult",
    "load_scenario",
    "obstacle_tracks",
    "parse_scenario",
    "simulate",
]
