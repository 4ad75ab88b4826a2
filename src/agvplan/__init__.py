"""agvplan: AGV path planning on grid maps.

The paper's ant colony family (TACA, IACA, IACA-ADPA) and an improved colony on one compiled
engine, an exact A* yardstick, and (in the subpackages) scroll-window local planning and
multi-AGV time windows.

>>> import agvplan
>>> grid = agvplan.builtin_map("classic")
>>> result = agvplan.plan(grid, (0, 1), (18, 19), "astar")
>>> round(result.length, 4)
37.0711
"""

from agvplan.api import algorithms, builtin_map, builtin_maps, load_map, plan
from agvplan.errors import InputError
from agvplan.grid import GridMap
from agvplan.result import PlanResult, Status

__version__ = "0.1.0"

__all__ = [
    "GridMap",
    "InputError",
    "PlanResult",
    "Status",
    "algorithms",
    "builtin_map",
    "builtin_maps",
    "load_map",
    "plan",
]
