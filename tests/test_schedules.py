"""ADPA schedules (SPEC 6.1-6.2, Eqs. 5-7) and the IACA / TACA parameter series (SPEC 4, 5.3).

The expected numbers are the ones tabulated in SPEC 6.1 and 6.2 (checked to the printed digits)
and, where the closed form is simple, hand-computed exact values.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from agvplan.errors import InputError
from agvplan.planners.aco import schedules
from agvplan.planners.base import make_planner

# SPEC 6.1: I_N -> (alpha, beta), printed to 3 decimals (alpha_min 1, alpha_max 4, beta 4 -> 9,
# Theta 10)
ALPHA_BETA = {11: (1.273, 4.455), 20: (2.5, 6.5), 40: (3.25, 7.75), 150: (3.8, 8.667)}
# SPEC 6.2, zeta_schedule="paper", zeta0 = 0.9, Theta = 10: I_N -> (zeta, printed decimals)
ZETA_PAPER = {
    1: (0.9, 1), 5: (0.9, 1), 10: (0.9, 1), 11: (0.0419, 4), 12: (0.0784, 4), 15: (0.165, 3),
    20: (0.264, 3), 40: (0.45, 2), 100: (0.615, 3), 150: (0.668, 3),
}


def _tol(decimals: int) -> float:
    return 0.5 * 10.0**-decimals + 1e-12


@pytest.mark.parametrize("i_n", sorted(ALPHA_BETA))
def test_alpha_beta_table(i_n):
    a, b = ALPHA_BETA[i_n]
    assert schedules.adaptive(i_n, 1.0, 4.0, 10) == pytest.approx(a, abs=_tol(3))
    assert schedules.adaptive(i_n, 4.0, 9.0, 10) == pytest.approx(b, abs=_tol(3))


def test_alpha_beta_exact_and_before_theta():
    for i_n in range(1, 11):  # I_N <= Theta: the minimum
        assert schedules.adaptive(i_n, 1.0, 4.0, 10) == 1.0
        assert schedules.adaptive(i_n, 4.0, 9.0, 10) == 4.0
    assert schedules.adaptive(11, 1.0, 4.0, 10) == pytest.approx(4 - 30 / 11, abs=1e-12)
    assert schedules.adaptive(150, 4.0, 9.0, 10) == pytest.approx(9 - 50 / 150, abs=1e-12)
    vals = [schedules.adaptive(i, 1.0, 4.0, 10) for i in range(1, 1000)]
    assert all(b >= a for a, b in zip(vals, vals[1:], strict=False))  # monotone increase
    assert vals[-1] < 4.0


@pytest.mark.parametrize("i_n", sorted(ZETA_PAPER))
def test_zeta_paper_table(i_n):
    z, dec = ZETA_PAPER[i_n]
    assert schedules.zeta(i_n, 0.9, 10, "paper") == pytest.approx(z, abs=_tol(dec))


def test_zeta_paper_exact_values():
    assert schedules.zeta(40, 0.9, 10, "paper") == pytest.approx(0.45, abs=1e-12)
    assert schedules.zeta(11, 0.9, 10, "paper") == pytest.approx(0.9 * (1 - math.sqrt(10 / 11)))
    assert schedules.zeta(10**8, 0.9, 10, "paper") == pytest.approx(0.9, abs=1e-3)  # -> zeta0


def test_zeta_continuous_and_constant():
    for i_n in (1, 10):
        assert schedules.zeta(i_n, 0.9, 10, "continuous") == pytest.approx(0.9)
    assert schedules.zeta(40, 0.9, 10, "continuous") == pytest.approx(0.45, abs=1e-12)
    assert schedules.zeta(150, 0.9, 10, "continuous") == pytest.approx(0.232, abs=5e-4)
    vals = [schedules.zeta(i, 0.9, 10, "continuous") for i in range(1, 300)]
    assert all(b <= a for a, b in zip(vals, vals[1:], strict=False))  # monotone decrease
    assert all(schedules.zeta(i, 0.9, 10, "constant") == 0.9 for i in (1, 11, 150))


def test_zeta_floor_and_unknown():
    assert schedules.zeta(11, 0.9, 10, "paper", floor=0.3) == pytest.approx(0.3)
    assert schedules.zeta(150, 0.9, 10, "paper", floor=0.3) == pytest.approx(0.668, abs=5e-4)
    with pytest.raises(ValueError):
        schedules.zeta(11, 0.9, 10, "nonsense")


def test_linear_decay_spec_5_3():
    assert schedules.linear_decay(0, 150, 0.9, 0.4) == pytest.approx(0.9)
    assert schedules.linear_decay(75, 150, 0.9, 0.4) == pytest.approx(0.65)
    assert schedules.linear_decay(149, 150, 0.8, 0.2) == pytest.approx(0.8 - 0.6 * 149 / 150)


# ---------------------------------------------------------------------------------- via planners
def test_adpa_planner_schedules_paper():
    s = make_planner("iaca-adpa").schedules(150)
    assert all(len(s[k]) == 150 for k in ("alpha", "beta", "zeta", "q0"))
    for i_n, (a, b) in ALPHA_BETA.items():  # index I_N - 1 (I_N is 1-based)
        assert s["alpha"][i_n - 1] == pytest.approx(a, abs=_tol(3))
        assert s["beta"][i_n - 1] == pytest.approx(b, abs=_tol(3))
    for i_n, (z, dec) in ZETA_PAPER.items():
        assert s["zeta"][i_n - 1] == pytest.approx(z, abs=_tol(dec))
    assert np.all(s["alpha"][:10] == 1.0) and np.all(s["beta"][:10] == 4.0)
    assert np.all(s["q0"] == 0.0)  # roulette only
    # stagnation trigger table: index = iterations without improvement; 0 -> zeta0, s -> Eq. 7 at
    # Theta + s
    assert len(s["zeta_stag"]) == 151
    assert s["zeta_stag"][0] == pytest.approx(0.9)
    assert s["zeta_stag"][1] == pytest.approx(0.0419, abs=_tol(4))
    assert s["zeta_stag"][30] == pytest.approx(0.45, abs=1e-12)


def test_adpa_planner_schedule_options():
    s = make_planner("iaca-adpa", zeta_schedule="continuous").schedules(150)
    assert s["zeta"][149] == pytest.approx(0.232, abs=5e-4)
    assert s["zeta"][39] == pytest.approx(0.45, abs=1e-12)
    s = make_planner("iaca-adpa", zeta_schedule="constant").schedules(50)
    assert np.allclose(s["zeta"], 0.9)
    s = make_planner("iaca-adpa", zeta_floor=0.2).schedules(150)
    assert s["zeta"].min() == pytest.approx(0.2) and s["zeta"][10] == pytest.approx(0.2)
    s = make_planner("iaca-adpa", adaptive_alpha=False, adaptive_beta=False).schedules(150)
    assert np.all(s["alpha"] == 1.0) and np.all(s["beta"] == 4.0)
    s = make_planner("iaca-adpa", theta=20, zeta0=0.8).schedules(40)
    assert s["alpha"][19] == 1.0 and s["alpha"][39] == pytest.approx(4 - 20 * 3 / 40)
    assert s["zeta"][39] == pytest.approx(0.8 * (1 - math.sqrt(0.5)))


def test_iaca_planner_schedules():
    s = make_planner("iaca").schedules(150)
    t = np.arange(150)
    assert np.allclose(s["q0"], 0.9 - 0.5 * t / 150)
    assert np.allclose(s["zeta"], 1 - (0.8 - 0.6 * t / 150))  # retention = 1 - rho(t)
    assert np.all(s["alpha"] == 1.0) and np.all(s["beta"] == 4.0)


@pytest.mark.parametrize(
    ("name", "alpha", "beta", "zeta"), [("taca", 1.0, 4.0, 0.9), ("taca-classic", 1.0, 7.0, 0.7)]
)
def test_taca_fixed_schedules(name, alpha, beta, zeta):
    p = make_planner(name)
    s = p.schedules(150)
    assert np.all(s["alpha"] == alpha) and np.all(s["beta"] == beta)
    assert np.allclose(s["zeta"], zeta) and np.all(s["q0"] == 0.0)
    assert p.params.tau0 == (8.0 if name == "taca-classic" else 1.0)


def test_adpa_bad_ranges():
    with pytest.raises(InputError):
        make_planner("iaca-adpa", alpha_min=5.0)  # above alpha_max
    with pytest.raises(InputError):
        make_planner("iaca-adpa", zeta0=1.5)
    with pytest.raises(InputError):
        make_planner("iaca", q0_min=0.95)
