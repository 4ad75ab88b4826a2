"""IACA-ADPA+: the paper's colony with the fixes the measurements call for (issue 3, README).

Keeps adaptive alpha, beta and zeta, dead-end rollback and the concave-obstacle rules, and adds:
a stagnation-triggered zeta (SPEC 6.2 option), max-min pheromone bounds, iteration-best deposit
plus an elitist best-so-far deposit, corner shortcuts on every ant's own path, and two-segment
taut shortcuts of the iteration-best path. No exact search is used anywhere.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from agvplan.planners.aco.adpa import IACAADPA, ADPAParams
from agvplan.planners.base import register

__all__ = ["IACAADPAPlus", "ADPAPlusParams"]


class ADPAPlusParams(ADPAParams):
    """IACA-ADPA parameters plus the improvements; each can be switched off for ablation."""

    zeta_schedule: Literal["paper", "continuous", "constant"] = Field(
        "continuous",
        description="'paper': Eq. 7 literally; 'continuous': zeta0*sqrt(Theta/I_N); 'constant'",
    )
    zeta_trigger: Literal["iteration", "stagnation"] = Field(
        "stagnation",
        description="'iteration': Eq. 7 in I_N; 'stagnation': I_N replaced by Theta + iterations "
        "since the best path last improved",
    )
    zeta_floor: float = Field(0.5, ge=0, le=1, description="lower clamp of zeta")
    mmas: bool = Field(True, description="max-min bounds: tau in [tau_max / mmas_ratio, tau_max]")
    mmas_ratio: float = Field(50.0, gt=1, description="tau_max / tau_min")
    deposit_ants: Literal["all", "iteration_best", "best_so_far"] = Field(
        "iteration_best", description="which ants deposit Q / L"
    )
    elitist: float = Field(1.0, ge=0, description="extra deposit weight of the best-so-far path")
    shortcut_ants: bool = Field(True, description="corner shortcuts on every arriving ant's path")
    local_search: bool = Field(True, description="taut shortcuts of the iteration-best path")


@register
class IACAADPAPlus(IACAADPA):
    """IACA-ADPA with stagnation-triggered zeta, max-min bounds, elitism and path shortcuts."""

    name = "iaca-adpa+"
    Params = ADPAPlusParams
    params: ADPAPlusParams

    def options(self, grid):
        p = self.params
        return {
            **super().options(grid),
            "mmas": p.mmas,
            "deposit_ants": {"all": 0, "iteration_best": 1, "best_so_far": 2}[p.deposit_ants],
            "shortcut_ants": p.shortcut_ants,
            "local_search": p.local_search,
            "mmas_ratio": p.mmas_ratio,
            "elitist": p.elitist,
        }
