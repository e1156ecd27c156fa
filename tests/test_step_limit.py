"""Spectral-radius estimate and the forward-Euler limit (issue 3)."""

from __future__ import annotations

import io

import numpy as np
import pytest

from solver.config import ConfigError, scene_from_dict
from solver.integrators.chart import chart_rhs
from solver.integrators.rkc import power_rho
from solver.integrators.step_limit import dense_jacobian, estimate, preflight
from solver.run import Problem, simulate


def tiny(**time_kw):
    return scene_from_dict({
        "rod": {"ds": 0.125, "filament_length": 1.0},
        "initial": {"tilt_curvature": 0.2},
        "time": {"t_end": 2e-4, "output_interval": 1e-4, "dt": 1e-7, **time_kw},
    })


@pytest.fixture(scope="module")
def dense():
    prob = Problem(tiny())
    J = dense_jacobian(prob)
    return prob, np.linalg.eigvals(J)


def test_arnoldi_matches_dense_eigenvalues(dense):
    prob, ev = dense
    lam = ev[np.argmax(np.abs(ev))]
    est = estimate(prob)
    assert est.rho == pytest.approx(abs(lam), rel=0.02)
    assert est.lam.real < 0
    # the Euler limit from the estimate is the one of the true extreme eigenvalue
    assert est.dt_euler == pytest.approx(2 * abs(lam.real) / abs(lam) ** 2, rel=0.03)
    assert est.rhs_evals <= 80


def test_in_kernel_power_iteration_close(dense):
    prob, ev = dense
    M = prob.X.shape[0]
    z = lambda *s: np.zeros(s)  # noqa: E731
    y0, F0 = z(M, 6), z(M, 6)
    Xs, Ds, R, u, w = z(M, 3), z(M, 3, 3), z(3, 3), z(M, 3), z(M, 3)
    X0, D0 = prob.X.copy(), prob.D.copy()
    motor = prob.motor_args(0.0)
    chart_rhs(X0, D0, y0, 0.0, motor, prob.mat, prob.ws, Xs, Ds, R, u, w, F0)
    v = z(M, 6)
    sigma, nev = power_rho(X0, D0, 0.0, motor, prob.mat, prob.ws, Xs, Ds, R, u, w, F0, v,
                           z(M, 6), z(M, 6), 50)
    rho = np.abs(ev).max()
    # used with a safety factor 1.2 in rkc2: 1.2 sigma must cover rho
    assert 0.85 * rho < sigma < 1.05 * rho
    assert 1.2 * sigma >= rho
    assert nev <= 50


def test_euler_limit_is_sharp():
    """0.9 of the estimated limit runs; 1.2 of it diverges (labelled, finite outputs)."""
    lim = estimate(tiny()).dt_euler
    ok = simulate(tiny(dt=0.9 * lim, integrator="euler"))
    bad = simulate(tiny(dt=1.2 * lim, integrator="euler"))
    assert ok.status == "ok"
    assert bad.status == "diverged"
    assert all(np.all(np.isfinite(v)) for v in bad.obs.values())


def test_stiffness_follows_the_stiffest_modulus():
    """At ds = 0.125 (eps = 0.625 um) the stiffest mode stretches the rod: b3 x 10 -> ~10x."""
    base = estimate(tiny()).rho
    stretch = scene_from_dict({**tiny().to_dict(), "moduli": {"b3": 20.0}})
    bend = scene_from_dict({**tiny().to_dict(), "moduli": {"a": 0.5}})
    assert 8.0 < estimate(stretch).rho / base < 11.0
    assert estimate(bend).rho / base < 1.5


def test_preflight_refuses_and_warns():
    lim = estimate(tiny()).dt_euler
    with pytest.raises(ConfigError, match="time.dt"):
        preflight(tiny(dt=2 * lim, integrator="euler"), stream=io.StringIO())
    buf = io.StringIO()
    preflight(tiny(dt=2 * lim, integrator="euler", allow_unstable=True), stream=buf)
    assert "warning" in buf.getvalue()
    buf = io.StringIO()
    preflight(tiny(dt=0.5 * lim, integrator="euler"), stream=buf)
    assert "stability:" in buf.getvalue() and "warning" not in buf.getvalue()
    preflight(tiny(dt=2 * lim, integrator="rkc2"), stream=io.StringIO())  # adaptive: no refusal
