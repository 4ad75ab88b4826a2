"""Per-iteration parameter schedules (pure functions of the 1-based iteration ``I_N``).

Eqs. 5-6 (adaptive alpha, beta), Eq. 7 and its options (retention zeta, SPEC 6.2), and the IACA
linear decays of q0 and evaporation (SPEC 5.3).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "adaptive",
    "linear_decay",
    "zeta",
    "ZETA_SCHEDULES",
]

ZETA_SCHEDULES = ("paper", "continuous", "constant")


def adaptive(i_n: int, low: float, high: float, theta: float) -> float:
    """Eqs. 5-6: ``low`` while ``I_N <= Theta``, then ``high - Theta * (high - low) / I_N``."""
    if i_n <= theta:
        return low
    return high - theta * (high - low) / i_n


def zeta(
    i_n: int, zeta0: float, theta: float, schedule: str = "paper", floor: float = 0.0
) -> float:
    """Retention zeta at iteration ``I_N`` (Eq. 7 and the SPEC 6.2 options).

    ``"paper"``: ``zeta0`` while ``I_N <= Theta``, then ``(1 - sqrt(Theta / I_N)) * zeta0``
    (literal, discontinuous at ``Theta + 1``); ``"continuous"``: ``zeta0 * sqrt(Theta / I_N)``
    after ``Theta``; ``"constant"``: always ``zeta0``. The value is clamped below at ``floor``.
    """
    if schedule not in ZETA_SCHEDULES:
        raise ValueError(f"unknown zeta schedule {schedule!r}")
    if schedule == "constant" or i_n <= theta:
        value = zeta0
    elif schedule == "paper":
        value = (1.0 - math.sqrt(theta / i_n)) * zeta0
    else:
        value = zeta0 * math.sqrt(theta / i_n)
    return max(value, floor)


def linear_decay(t: int, total: int, start: float, end: float) -> float:
    """IACA dynamic parameters (SPEC 5.3): ``start - (start - end) * t / total``, ``t`` 0-based."""
    return start - (start - end) * t / total


def series(fn, iterations: int) -> np.ndarray:
    """``[fn(1), ..., fn(iterations)]`` as a float64 array."""
    return np.array([fn(i) for i in range(1, iterations + 1)], dtype=np.float64)
