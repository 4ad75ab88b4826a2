"""IACA: the 2-D adaptation of Wu et al. 2019's improved ACO (SPEC 5).

Ant Colony System transition with a linearly decaying q0, a direction-aware heuristic,
linearly decaying evaporation, deposit proportional to a multi-criteria path fitness (length,
inflection points, obstacle proximity) and the elbow (inflection-point) mutation.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from agvplan.errors import InputError
from agvplan.planners.aco.colony import Colony, ColonyParams
from agvplan.planners.aco.schedules import linear_decay
from agvplan.planners.base import register

__all__ = ["IACA", "IACAParams"]


class IACAParams(ColonyParams):
    """Parameters of IACA (SPEC 5)."""

    alpha: float = Field(1.0, ge=0, description="pheromone exponent")
    beta: float = Field(4.0, ge=0, description="heuristic exponent")
    q0_max: float = Field(0.9, ge=0, le=1, description="ACS exploitation probability at t = 0")
    q0_min: float = Field(0.4, ge=0, le=1, description="ACS exploitation probability at the end")
    rho_max: float = Field(0.8, ge=0, le=1, description="evaporation at t = 0")
    rho_min: float = Field(0.2, ge=0, le=1, description="evaporation at the end")
    w_L: float = Field(0.4, ge=0, description="fitness weight of the path length")
    w_B: float = Field(0.3, ge=0, description="fitness weight of the inflection points")
    w_E: float = Field(
        0.0, ge=0, description="fitness weight of obstacle proximity (0 for AGVs, 0.3 in Wu et al.)"
    )
    p_mutation: float = Field(0.5, ge=0, le=1, description="elbow mutation probability per ant")
    angle_threshold: float = Field(
        90.0, gt=0, le=180, description="moves within this angle of start->goal get eta doubled"
    )
    deposit: Literal["fitness", "length"] = Field(
        "fitness", description="'fitness': Q * F_k; 'length': Q / L_k (the replication code)"
    )
    normalize: bool = Field(
        False, description="normalise tau to [0, 1] and set best-path edges to 1 (replication)"
    )


@register
class IACA(Colony):
    """Improved ACA of Wu et al. 2019 adapted to 2-D grids: ACS rule, fitness deposit, mutation."""

    name = "iaca"
    Params = IACAParams
    params: IACAParams

    def _check(self) -> None:
        p = self.params
        if p.q0_min > p.q0_max or p.rho_min > p.rho_max:
            raise InputError("iaca: q0_min/rho_min must not exceed q0_max/rho_max")

    def heuristic_kind(self) -> str:
        return "edge" if self.params.heuristic == "edge" else "direction"

    def schedules(self, iterations: int) -> dict[str, np.ndarray]:
        p = self.params
        t = range(iterations)
        rho = np.array([linear_decay(i, iterations, p.rho_max, p.rho_min) for i in t])
        return {
            "alpha": np.full(iterations, p.alpha),
            "beta": np.full(iterations, p.beta),
            "zeta": 1.0 - rho,
            "q0": np.array([linear_decay(i, iterations, p.q0_max, p.q0_min) for i in t]),
            "zeta_stag": np.full(iterations + 1, 1.0 - p.rho_max),
        }

    def options(self, grid):
        p = self.params
        return {
            "acs": True,
            "deposit_fitness": p.deposit == "fitness",
            "elbow": p.p_mutation > 0,
            "normalize": p.normalize,
            "p_mutation": p.p_mutation, "w_L": p.w_L, "w_B": p.w_B, "w_E": p.w_E,
        }
