"""The chart's rotation rates (solver.integrators.chart.jinv_apply) against their definition."""

import numpy as np
import pytest

from solver.integrators.chart import jinv_apply
from solver.rotations import rodrigues


def _hat(p):
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


def _left_jacobian(p):
    """J_l(phi) = I + (1 - cos t)/t^2 [phi]x + (t - sin t)/t^3 [phi]x^2 (NumPy twin)."""
    t = np.linalg.norm(p)
    P = _hat(p)
    return np.eye(3) + (1.0 - np.cos(t)) / t**2 * P + (t - np.sin(t)) / t**3 * P @ P


# both sides of the series' switch at |phi| = 0.1, and the closed form's range
@pytest.mark.parametrize("theta", [1e-3, 0.05, 0.0999, 0.1001, 0.5, 2.0])
def test_jinv_apply_inverts_the_left_jacobian(theta):
    rng = np.random.default_rng(3)
    e = rng.standard_normal(3)
    p = theta * e / np.linalg.norm(e)
    w = rng.standard_normal(3)
    out = np.zeros((1, 6))
    jinv_apply(p[0], p[1], p[2], w[0], w[1], w[2], out, 0)
    ref = np.linalg.solve(_left_jacobian(p), w)
    assert np.abs(out[0, 3:] - ref).max() < 1e-13 * max(1.0, np.abs(w).max())


def test_jinv_apply_rates_turn_the_triad_at_w():
    """d/dt R(phi(t)) = [w]x R(phi) when dphi/dt = J_l(phi)^-1 w: central differences of
    Rodrigues along the rate, at an angle where the series serves (0.08 rad)."""
    p = np.array([0.03, -0.05, 0.055])
    w = np.array([0.7, -1.3, 0.4])
    out = np.zeros((1, 6))
    jinv_apply(p[0], p[1], p[2], w[0], w[1], w[2], out, 0)
    d = 1e-5
    Rp, Rm, R0 = np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3))
    rodrigues(*(p + d * out[0, 3:]), Rp)
    rodrigues(*(p - d * out[0, 3:]), Rm)
    rodrigues(*p, R0)
    assert np.abs((Rp - Rm) / (2 * d) - _hat(w) @ R0).max() < 1e-9
