"""solver.jacobian: the local-update Jacobian against full central differences of chart_rhs."""

import time

import numpy as np
import pytest

from solver.integrators.step_limit import dense_jacobian
from solver.jacobian import chart_jacobian, motor_frame_jacobian, n_free
from solver.rhs import rhs
from solver.run import Problem
from tests.scenes import make_scene


def _problem(**sections):
    prob = Problem(make_scene(**sections))
    prob.sync(0.0)
    return prob


def _relerr(A, B):
    return np.abs(A - B).max() / np.abs(B).max()


def _jac(prob, t=0.0):
    M = prob.X.shape[0]
    motor = prob.motor_args(t)
    n = n_free(M, bool(motor[0]))
    J = np.empty((6 * n, 6 * n))
    return chart_jacobian(prob.X, prob.D, t, motor, prob.mat, prob.ws, J)


CASES = {
    "tilted, motor on": dict(initial={"tilt_curvature": 0.3}, motor={"frequency": 300.0}),
    "tilted, motor off": dict(initial={"tilt_curvature": 0.3}, motor={"enabled": False}),
    "hook, tilted": dict(rod={"hook_length": 0.25}, initial={"tilt_curvature": 0.3}),
}


@pytest.mark.parametrize("case", list(CASES))
def test_chart_jacobian_matches_central_differences(case):
    prob = _problem(**CASES[case])
    t = 1.3e-4  # a motor angle away from 0
    J = _jac(prob, t)
    Jfd = dense_jacobian(prob, t)
    assert J.shape == Jfd.shape
    assert _relerr(J, Jfd) < 1e-6
    # every block type is checked, not only the dominant one: rotation rows/columns too
    for rows in (slice(0, None, 6), slice(3, None, 6)):
        for cols in (slice(0, None, 6), slice(5, None, 6)):
            assert _relerr(J[rows, cols], Jfd[rows, cols]) < 1e-5


def test_chart_jacobian_after_a_deformation():
    """Away from the initial state (positions and triads all moved), loads everywhere."""
    prob = _problem(initial={"tilt_curvature": 0.2})
    rng = np.random.default_rng(1)
    prob.X[1:] += 1e-3 * rng.standard_normal(prob.X[1:].shape)
    J = _jac(prob)
    assert _relerr(J, dense_jacobian(prob, 0.0)) < 1e-6


def test_motor_frame_jacobian_is_the_frame_correction():
    prob = _problem(initial={"tilt_curvature": 0.3})
    M = prob.X.shape[0]
    om = 300.0
    n = M - 1
    Jm = motor_frame_jacobian(prob.X, prob.D, 0.0, prob.motor_args(0.0), prob.mat, prob.ws,
                              np.empty((6 * n, 6 * n)), om)
    J = _jac(prob)
    Om = 2 * np.pi * om
    Wz = np.array([[0.0, -Om, 0.0], [Om, 0.0, 0.0], [0.0, 0.0, 0.0]])
    # G = (u - Omega x X, J_l^-1(phi)(w - Omega)): d/dX of -Omega x X is -[Omega]x on each
    # point's position block, d/dphi of J_l^-1(phi)(-Omega) at phi = 0 is -[Omega]x / 2 on
    # its rotation block; every other block (position-rotation, rotation-position and all
    # between different points) is the lab Jacobian's, so J - Jm is that block diagonal
    expected = np.zeros_like(J)
    for p in range(n):
        b = slice(6 * p, 6 * p + 3)
        c = slice(6 * p + 3, 6 * p + 6)
        expected[b, b] = Wz
        expected[c, c] = 0.5 * Wz
    diff = J - Jm - expected
    for rows in (slice(0, 3), slice(3, 6)):  # position / rotation rows of every point
        for cols in (slice(0, 3), slice(3, 6)):
            block = diff.reshape(n, 6, n, 6)[:, rows, :, cols]
            assert np.abs(block).max() <= 1e-9 * Om, (rows, cols, np.abs(block).max())
    assert np.abs(J).max() > 1e3 * Om * 1e-9  # the bound is tight against J's entries


def test_jacobian_cost_in_rhs_equivalents():
    """Reported (not a timing assertion beyond a loose sanity bound): cost / one RHS."""
    prob = _problem(initial={"tilt_curvature": 0.3})
    _jac(prob)
    u = np.empty_like(prob.X)
    w = np.empty_like(prob.X)
    motor = prob.motor_args(0.0)
    t0 = time.perf_counter()
    for _ in range(200):
        rhs(prob.X, prob.D, 0.0, motor, prob.mat, prob.ws, u, w)
    t_rhs = (time.perf_counter() - t0) / 200
    t0 = time.perf_counter()
    for _ in range(5):
        _jac(prob)
    t_jac = (time.perf_counter() - t0) / 5
    print(f"\nM = {prob.X.shape[0]}: jacobian {t_jac * 1e3:.2f} ms = {t_jac / t_rhs:.1f} RHS")
    assert t_jac / t_rhs < 6 * prob.X.shape[0]  # far below the 6n RHS of a difference Jacobian


def test_analytic_position_columns_equal_the_differences():
    """The default (analytic) load derivatives in the positions equal central differences,
    which are exact for loads quadratic in X."""
    prob = _problem(rod={"hook_length": 0.25}, initial={"tilt_curvature": 0.3})
    prob.X[1:] += 1e-3 * np.random.default_rng(2).standard_normal(prob.X[1:].shape)
    M = prob.X.shape[0]
    n = M - 1
    motor = prob.motor_args(0.0)
    Ja = chart_jacobian(prob.X, prob.D, 0.0, motor, prob.mat, prob.ws, np.empty((6 * n, 6 * n)))
    Jd = chart_jacobian(prob.X, prob.D, 0.0, motor, prob.mat, prob.ws, np.empty((6 * n, 6 * n)),
                        h_x=1e-3)
    assert _relerr(Ja, Jd) < 1e-12
    assert _relerr(Ja[:, 0::6], Jd[:, 0::6]) < 1e-10
