"""IACA-grid: the "improved ACA" of Chinese grid-ACO papers, the fallback of SPEC 5.

Max-min pheromone bounds ``tau_max = 1 / ((1 - zeta) L_best)``, ``tau_min = tau_max / 100``,
best-so-far-only deposit ``Q / L_best``, the turning-cost heuristic
``eta = Q2 / (d_goal + phi1 * theta + phi2 * [turn])`` and rollback on dead ends (after
``Winsleo/ant_colony_plan`` ``AntPlan/improved_ant.m`` and ``improved_ant2.m``). Offered for
reviewers who read the paper's "IACA" this way; ``iaca`` (Wu et al. 2019) stays the default baseline.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field

from agvplan.planners.aco.colony import Colony, ColonyParams
from agvplan.planners.base import register

__all__ = ["IACAGrid", "IACAGridParams"]


class IACAGridParams(ColonyParams):
    """Parameters of IACA-grid (SPEC 5, fallback option)."""

    heuristic: Literal["turn"] = Field(  # type: ignore[assignment]
        "turn", description="the turning-cost heuristic (the only one this variant has)"
    )
    alpha: float = Field(1.0, ge=0, description="pheromone exponent")
    beta: float = Field(4.0, ge=0, description="heuristic exponent")
    zeta: float = Field(0.9, ge=0, lt=1, description="retention (1 - evaporation)")
    Q2: float = Field(1.5, gt=0, description="numerator of the turning-cost heuristic")
    phi1: float = Field(10.0 / math.pi, ge=0, description="weight of the turning angle (radians)")
    phi2: float = Field(2.0, ge=0, description="penalty of any turn")
    mmas_ratio: float = Field(100.0, gt=1, description="tau_max / tau_min")


@register
class IACAGrid(Colony):
    """Grid-ACO folklore IACA: MMAS bounds, best-only deposit, turning-cost heuristic, rollback."""

    name = "iaca-grid"
    Params = IACAGridParams
    params: IACAGridParams

    def heuristic_kind(self) -> str:
        return "none"

    def schedules(self, iterations: int) -> dict[str, np.ndarray]:
        p = self.params
        return self.fixed_schedules(iterations, p.alpha, p.beta, p.zeta)

    def options(self, grid):
        p = self.params
        return {
            "rollback": True, "deadlock": 0, "mmas": True, "deposit_ants": 2,
            "turn_heuristic": True, "Q2": p.Q2, "phi1": p.phi1, "phi2": p.phi2,
            "mmas_ratio": p.mmas_ratio,
        }
