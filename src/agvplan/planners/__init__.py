"""Planners: the exact A* yardstick and the ant colony family; importing registers them."""

from agvplan.planners import astar, pso  # noqa: F401
from agvplan.planners.aco import adpa, adpa_plus, iaca, iaca_grid, taca  # noqa: F401
from agvplan.planners.base import Planner, algorithms, get_planner, make_planner, register

__all__ = ["Planner", "algorithms", "get_planner", "make_planner", "register"]
