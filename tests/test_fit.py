"""Power-law fits: a known exponent is recovered from noisy data and covered by its interval."""

import math

import numpy as np
import pytest

from pipeline.sweeps.fit import fit_power_law


def test_recovers_known_exponent_with_noise():
    rng = np.random.default_rng(1)
    x = np.geomspace(0.002, 0.02, 8)
    y = 3.0e5 * x**0.95 * np.exp(rng.normal(0, 0.03, x.size))
    f = fit_power_law(x, y)
    assert f.m == pytest.approx(0.95, abs=0.06)
    assert f.m_lo < 0.95 < f.m_hi
    assert f.c == pytest.approx(3.0e5, rel=0.5)
    assert "m = " in f.label()


def test_interval_coverage_is_about_95_percent():
    rng = np.random.default_rng(7)
    x = np.geomspace(1.0, 10.0, 6)
    hits = 0
    n = 400
    for _ in range(n):
        y = 2.0 * x**-2.05 * np.exp(rng.normal(0, 0.05, x.size))
        f = fit_power_law(x, y)
        hits += f.m_lo <= -2.05 <= f.m_hi
    assert 0.91 <= hits / n <= 0.99


def test_exact_two_points_and_bad_input():
    f = fit_power_law([1.0, 2.0], [3.0, 12.0])
    assert f.m == pytest.approx(2.0) and math.isnan(f.m_lo)
    g = fit_power_law([1.0, np.nan, -1.0], [1.0, 2.0, 3.0])
    assert math.isnan(g.m) and g.n == 1


def test_bracket_width_enters_the_interval():
    """Critical values known only to within their brackets: values on a bisection lattice
    around guesses ~ x^1 can be exactly collinear, yet the true exponent must stay covered."""
    rng = np.random.default_rng(3)
    x = np.array([0.0025, 0.005, 0.01])
    hits, n = 0, 300
    widths = []
    for _ in range(n):
        true = 4e5 * x**0.93 * np.exp(rng.normal(0, 0.004, x.size))
        # bisection to 2 % on a lattice q^k around the guess 4e5 x
        q = 1.02
        k = np.floor(np.log(true / (4e5 * x)) / np.log(q))
        lo, hi = 4e5 * x * q**k, 4e5 * x * q ** (k + 1)
        est = np.sqrt(lo * hi)
        f = fit_power_law(x, est, sigma=np.log(hi / lo) / math.sqrt(12))
        hits += f.m_lo <= 0.93 <= f.m_hi
        widths.append(f.m_hi - f.m_lo)
    assert hits / n >= 0.9
    assert np.median(widths) > 0.01  # not the spuriously tight interval of unweighted OLS
    g = fit_power_law([1.0, 2.0], [3.0, 12.0], sigma=[0.01, 0.01])  # two points: prior interval
    assert g.m_lo < 2.0 < g.m_hi


def test_steep_fit_over_a_wide_axis_does_not_overflow():
    x = np.array([1000.0, 1150.0, 1250.0])
    y = np.array([0.3, 0.1, 0.01])
    f = fit_power_law(x, y, sigma=[0.05, 0.05, 0.05])
    assert f.m < -10 and f.c > 0  # c may be inf; the fit must not raise
