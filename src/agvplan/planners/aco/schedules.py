"""Per-iteration parameter schedules (pure functions of the 1-based iteration ``I_N``).

Eqs. 5-6 (adaptive alpha, beta), Eq. 7 and its options (retention zeta, SPEC 6.2), and the IACA
linear decays of q0 and evaporation (SPEC 5.3).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "adaptive",
    "linear_decay",
    "zeta",
    "ZETA_SCHEDULES",
]

ZETA_SCHEDULES = ("paper", "continuous", "constant")


def _out(value: np.ndarray):
    """A float for a scalar argument, the array otherwise."""
    return float(value) if value.ndim == 0 else value


def adaptive(i_n, low: float, high: float, theta: float):
    """Eqs. 5-6: ``low`` while ``I_N <= Theta``, then ``high - Theta * (high - low) / I_N``.

    ``i_n`` is an iteration number or an array of them (the result is then an array)."""
    i = np.asarray(i_n, dtype=np.float64)
    return _out(np.where(i <= theta, low, high - theta * (high - low) / np.maximum(i, 1.0)))


def zeta(i_n, zeta0: float, theta: float, schedule: str = "paper", floor: float = 0.0):
    """Retention zeta at iteration ``I_N`` (Eq. 7 and the SPEC 6.2 options).

    ``"paper"``: ``zeta0`` while ``I_N <= Theta``, then ``(1 - sqrt(Theta / I_N)) * zeta0``
    (literal, discontinuous at ``Theta + 1``); ``"continuous"``: ``zeta0 * sqrt(Theta / I_N)``
    after ``Theta``; ``"constant"``: always ``zeta0``. The value is clamped below at ``floor``.
    ``i_n`` may be an array of iteration numbers (the result is then an array).
    """
    if schedule not in ZETA_SCHEDULES:
        raise ValueError(f"unknown zeta schedule {schedule!r}")
    i = np.asarray(i_n, dtype=np.float64)
    root = np.sqrt(theta / np.maximum(i, 1.0))
    if schedule == "constant":
        later = np.full_like(i, zeta0)
    elif schedule == "paper":
        later = (1.0 - root) * zeta0
    else:
        later = zeta0 * root
    return _out(np.maximum(np.where(i <= theta, zeta0, later), floor))


def linear_decay(t: int, total: int, start: float, end: float) -> float:
    """IACA dynamic parameters (SPEC 5.3): ``start - (start - end) * t / total``, ``t`` 0-based."""
    return start - (start - end) * t / total


def series(fn, iterations: int) -> np.ndarray:
    """``[fn(1), ..., fn(iterations)]`` as a float64 array (``fn`` takes an array of them)."""
    return np.asarray(fn(np.arange(1, iterations + 1)), dtype=np.float64)
