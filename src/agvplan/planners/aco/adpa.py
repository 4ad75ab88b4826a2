"""IACA-ADPA: the paper's proposed colony (SPEC 6).

Adaptive alpha and beta (Eqs. 5-6) and retention zeta (Eq. 7, with the ``zeta_schedule`` and
``zeta_trigger`` options), dead-end rollback, zeroing of the dead-end branch on deadlock, and
gradual reduction of the abandoned edges of ants that escaped a concave obstacle.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from agvplan.errors import InputError
from agvplan.planners.aco.colony import Colony, ColonyParams
from agvplan.planners.aco.schedules import adaptive, series, zeta
from agvplan.planners.base import register

__all__ = ["IACAADPA", "ADPAParams"]


class ADPAParams(ColonyParams):
    """Parameters of IACA-ADPA (SPEC 3 and 6)."""

    alpha_min: float = Field(1.0, ge=0, description="alpha while I_N <= Theta (Eq. 5)")
    alpha_max: float = Field(4.0, ge=0, description="limit of alpha (Eq. 5)")
    beta_min: float = Field(4.0, ge=0, description="beta while I_N <= Theta (Eq. 6)")
    beta_max: float = Field(9.0, ge=0, description="limit of beta (Eq. 6)")
    theta: int = Field(10, ge=0, description="Theta, iteration at which the schedules start")
    zeta0: float = Field(0.9, ge=0, le=1, description="initial retention zeta_0 (Eq. 7)")
    zeta_schedule: Literal["paper", "continuous", "constant"] = Field(
        "paper",
        description="'paper': Eq. 7 literally; 'continuous': zeta0*sqrt(Theta/I_N); 'constant'",
    )
    zeta_floor: float = Field(0.0, ge=0, le=1, description="lower clamp of zeta")
    zeta_trigger: Literal["iteration", "stagnation"] = Field(
        "iteration",
        description="'iteration': Eq. 7 in I_N; 'stagnation': I_N replaced by Theta + iterations "
        "since the best path last improved",
    )
    adaptive_alpha: bool = Field(True, description="Eq. 5 on (off: alpha = alpha_min)")
    adaptive_beta: bool = Field(True, description="Eq. 6 on (off: beta = beta_min)")
    rollback: bool = Field(True, description="step back from a dead end (off: deadlock at once)")
    rollback_budget: int | None = Field(
        None, ge=0, description="rollback steps per ant (default: the map's side length N)"
    )
    deadlock_scope: Literal["branch", "last_edge", "none"] = Field(
        "branch",
        description="pheromone zeroed on deadlock: the dead-end branch, its last edge, none",
    )
    psi: float = Field(
        0.5, ge=0, le=1, description="factor on abandoned edges of ants that escaped a dead end"
    )


@register
class IACAADPA(Colony):
    """The paper's IACA-ADPA: adaptive alpha/beta/zeta (Eqs. 5-7), rollback, deadlock rules."""

    name = "iaca-adpa"
    Params = ADPAParams
    params: ADPAParams

    def _check(self) -> None:
        p = self.params
        if p.alpha_min > p.alpha_max or p.beta_min > p.beta_max:
            raise InputError(f"{self.name}: alpha_min/beta_min must not exceed alpha_max/beta_max")

    def schedules(self, iterations: int) -> dict[str, np.ndarray]:
        p = self.params
        amax = p.alpha_max if p.adaptive_alpha else p.alpha_min
        bmax = p.beta_max if p.adaptive_beta else p.beta_min

        def z(i: int | np.ndarray) -> float | np.ndarray:
            return zeta(i, p.zeta0, p.theta, p.zeta_schedule, p.zeta_floor)

        stag = np.concatenate([[p.zeta0], z(p.theta + np.arange(1, iterations + 1))])
        return {
            "alpha": series(lambda i: adaptive(i, p.alpha_min, amax, p.theta), iterations),
            "beta": series(lambda i: adaptive(i, p.beta_min, bmax, p.theta), iterations),
            "zeta": series(z, iterations),
            "q0": np.zeros(iterations),
            "zeta_stag": np.maximum(stag, p.zeta_floor),
        }

    def options(self, grid):
        p = self.params
        budget = max(grid.width, grid.height) if p.rollback_budget is None else p.rollback_budget
        return {
            "rollback": p.rollback and budget > 0,
            "budget": budget,
            "deadlock": {"none": 0, "branch": 1, "last_edge": 2}[p.deadlock_scope],
            "stagnation_trigger": p.zeta_trigger == "stagnation",
            "psi": p.psi,
        }
