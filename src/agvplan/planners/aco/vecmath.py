"""Vectorisable ``exp`` and ``log`` over whole arrays, for the colony's per-iteration passes.

The colony engine recomputes ``tau ** alpha * eta ** beta`` for every edge once per iteration
(alpha and beta change every iteration, Eqs. 5-6), which costs one ``log`` and one ``exp`` per
edge. Inside numba, ``np.exp`` and ``np.log`` are scalar libm calls that stop LLVM from
vectorising the loop: without Intel's SVML (not available with the PyPI builds of llvmlite) the
two calls took about 2 ms of a 20 ms paper-preset run. The two functions below are branch-free
loops of arithmetic and bit operations that LLVM turns into SIMD code; they agree with NumPy to
within a few units in the last place (tested in ``tests/test_vecmath.py``).

Method: for ``exp``, Cody-Waite reduction ``x = k ln 2 + r`` with ``|r| <= ln 2 / 2``, a degree-13
Taylor polynomial for ``exp(r)`` and ``2 ** k`` assembled from its exponent bits; for ``log``,
``x = m 2 ** e`` with ``m`` in ``[sqrt(1/2), sqrt(2))`` read from the bits and
``log m = 2 atanh((m - 1) / (m + 1))`` as an odd series in ``s = (m - 1) / (m + 1)``.
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["exp_into", "log_into"]

_LOG2E = 1.4426950408889634
_LN2_HI = 0.6931471803691238  # ln 2 split so that k * _LN2_HI is exact for |k| < 2**11
_LN2_LO = 1.9082149292705877e-10
_EXP_MIN = -708.0  # exp(x) is reported as 0 below this (float64 normal range)
_EXP_MAX = 709.0
_SQRT2 = 1.4142135623730951
_MANT = 0x000FFFFFFFFFFFFF
_ONE_BITS = 0x3FF0000000000000


@nb.njit(cache=True, fastmath={"contract"})  # fused multiply-adds, no other licence
def exp_into(x, out, bits):  # pragma: no cover - compiled
    """``out[:] = exp(x)``, 0 where ``x < -708`` (``-inf`` included), ``exp(709)`` above 709.

    ``x``, ``out``: float64 arrays of equal length (they may be the same array); ``bits``: an
    int64 work array of that length."""
    n = x.shape[0]
    for e in range(n):
        xe = x[e]
        xc = min(max(xe, _EXP_MIN), _EXP_MAX)
        k = np.floor(xc * _LOG2E + 0.5)
        r = (xc - k * _LN2_HI) - k * _LN2_LO
        p = 1.0 / 6227020800.0
        p = p * r + 1.0 / 479001600.0
        p = p * r + 1.0 / 39916800.0
        p = p * r + 1.0 / 3628800.0
        p = p * r + 1.0 / 362880.0
        p = p * r + 1.0 / 40320.0
        p = p * r + 1.0 / 5040.0
        p = p * r + 1.0 / 720.0
        p = p * r + 1.0 / 120.0
        p = p * r + 1.0 / 24.0
        p = p * r + 1.0 / 6.0
        p = p * r + 0.5
        p = p * r + 1.0
        p = p * r + 1.0
        bits[e] = (np.int64(k) + 1023) << 52
        out[e] = p if xe >= _EXP_MIN else 0.0
    scale = bits.view(np.float64)
    for e in range(n):
        out[e] *= scale[e]


@nb.njit(cache=True, error_model="numpy", fastmath={"contract"})  # m + 1 > 1: no zero check
def log_into(x, out, bits):  # pragma: no cover - compiled
    """``out[:] = log(x)`` for positive normal ``x`` (the pheromone is floored well above the
    subnormal range). ``bits``: an int64 work array of the same length."""
    n = x.shape[0]
    xb = x.view(np.int64)
    for e in range(n):
        bits[e] = (xb[e] & _MANT) | _ONE_BITS
    mant = bits.view(np.float64)
    for e in range(n):
        m = mant[e]
        big = m > _SQRT2
        m = m * 0.5 if big else m
        k = np.float64(((xb[e] >> 52) & 0x7FF) - (1022 if big else 1023))
        s = (m - 1.0) / (m + 1.0)
        s2 = s * s
        q = 1.0 / 23.0
        q = q * s2 + 1.0 / 21.0
        q = q * s2 + 1.0 / 19.0
        q = q * s2 + 1.0 / 17.0
        q = q * s2 + 1.0 / 15.0
        q = q * s2 + 1.0 / 13.0
        q = q * s2 + 1.0 / 11.0
        q = q * s2 + 1.0 / 9.0
        q = q * s2 + 1.0 / 7.0
        q = q * s2 + 1.0 / 5.0
        q = q * s2 + 1.0 / 3.0
        q = q * s2 + 1.0
        out[e] = k * _LN2_HI + (k * _LN2_LO + 2.0 * s * q)
