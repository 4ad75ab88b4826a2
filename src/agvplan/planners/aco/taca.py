"""TACA: the traditional ant colony, a plain grid Ant System with fixed parameters (SPEC 4)."""

from __future__ import annotations

import numpy as np
from pydantic import Field

from agvplan.planners.aco.colony import Colony, ColonyParams
from agvplan.planners.base import register

__all__ = ["TACA", "TACAClassic", "TACAParams"]


class TACAParams(ColonyParams):
    """Fixed alpha, beta and retention zeta; an ant at a dead end fails (no deposit)."""

    alpha: float = Field(1.0, ge=0, description="pheromone exponent of Eq. 2")
    beta: float = Field(4.0, ge=0, description="heuristic exponent of Eq. 2")
    zeta: float = Field(0.9, ge=0, le=1, description="retention of Eq. 3 (1 - evaporation)")


class TACAClassicParams(TACAParams):
    """The widely copied MATLAB grid-ACO values: alpha 1, beta 7, rho 0.3, tau0 8."""

    beta: float = Field(7.0, ge=0, description="heuristic exponent of Eq. 2")
    zeta: float = Field(0.7, ge=0, le=1, description="retention of Eq. 3 (1 - evaporation)")
    tau0: float = Field(8.0, gt=0, description="initial pheromone on every edge")


@register
class TACA(Colony):
    """Traditional ACA (Ant System): fixed alpha=1, beta=4, zeta=0.9; failed ants are dropped."""

    name = "taca"
    Params = TACAParams
    params: TACAParams

    def schedules(self, iterations: int) -> dict[str, np.ndarray]:
        p = self.params
        return self.fixed_schedules(iterations, p.alpha, p.beta, p.zeta)


@register
class TACAClassic(TACA):
    """Traditional ACA with the classic MATLAB parameters: alpha=1, beta=7, zeta=0.7, tau0=8."""

    name = "taca-classic"
    Params = TACAClassicParams
