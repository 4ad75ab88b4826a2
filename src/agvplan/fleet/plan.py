"""The fleet planning entry point, :func:`plan_fleet`."""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

from agvplan.fleet.auto import Progress, solve_complete, warm_up_complete
from agvplan.fleet.config import FleetConfig
from agvplan.fleet.instance import FleetInstance
from agvplan.fleet.itw import PrioritizedPlanner, warm_up
from agvplan.fleet.schedule import FleetResult
from agvplan.options import build_options

__all__ = ["plan_fleet"]


def plan_fleet(
    instance: FleetInstance,
    method: str | None = None,
    *,
    config: FleetConfig | Mapping[str, Any] | None = None,
    planner_params: dict[str, Any] | None = None,
    progress: Progress | None = None,
    **options: Any,
) -> FleetResult:
    """Plan a fleet.

    Parameters
    ----------
    instance : FleetInstance
        Map and AGVs (see :mod:`agvplan.fleet.instance`).
    method : str, optional
        Shorthand for ``config.method``: ``auto`` (default: a first plan by prioritized SIPP or
        LaCAM*, then LNS refinement until ``time_limit``), ``itw`` (SPEC 8.3, the paper's
        method), ``sipp`` (prioritized SIPP), ``independent`` (every AGV alone, conflicts
        reported), ``pibt`` or ``lacam`` (LaCAM*, complete and anytime).
    config : FleetConfig or mapping, optional
        The options (:class:`~agvplan.fleet.config.FleetConfig`: method, planner, reroute,
        margin, order, w_max, priority_swap, reserve_starts, restarts, time_limit, refine,
        lns_size, seed); it overrides the instance's YAML ``fleet:`` section, and ``method``
        and keyword ``options`` override it.
    planner_params : dict, optional
        Parameters of the spatial planner ``config.planner`` (itw and independent).
    progress : callable, optional
        ``progress(elapsed_s, time_limit_s, sum_of_costs)`` during the complete methods.

    Returns
    -------
    FleetResult
        Schedules and metrics; ``.to_dict()`` is the schedule JSON.
    """
    cfg = build_options(FleetConfig, "fleet", instance.options, config, options,
                        None if method is None else {"method": method})
    if cfg.method in ("auto", "pibt", "lacam"):
        warm_up()
        warm_up_complete()
        return solve_complete(instance, cfg, progress)
    warm_up()
    deadline = time.perf_counter() + cfg.time_limit
    return PrioritizedPlanner(instance, cfg, planner_params, deadline=deadline).solve()
