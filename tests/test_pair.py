"""rosw with time.pair = "exact" (solver.integrators.pair): the tracked pair against a dense
eigendecomposition, the exact linear pair motion (error quadratic in the pair's amplitude,
against linear without it), a pair too large to carry, and dense output.

The coarse 49-point tilted scene of tests/scenes.py at 1500 Hz, short runs; the Table I
figures are in the rosw and pair module docstrings.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from solver.bifurcation.frame import MotorFrame, from_lab, to_lab
from solver.bifurcation.steady import steady_state
from solver.integrators import REGISTRY, Stats
from solver.integrators import pair as pr
from solver.integrators import rosw as rw
from solver.run import Problem, simulate
from tests.scenes import make_scene, relaxed_state
from tests.test_implicit import T0, advance_from, scene


@pytest.fixture(scope="module")
def relaxed():
    """The coarse tilted rod after 4e-4 s (as in tests/test_implicit.py)."""
    return relaxed_state(scene("rkc2", rtol=1e-9, atol=1e-10), T0)


@pytest.fixture(scope="module")
def steady(relaxed):
    """The motor frame, the steady state at 1500 Hz and the pair's right eigenvector there
    (dense eig)."""
    sc = scene()
    mf = MotorFrame(sc)
    ss = steady_state(sc, start=from_lab(*relaxed, T0, mf.omega_hz))
    J = mf.jacobian(ss.X, ss.D)
    ev, V = sla.eig(J)
    k = int(np.argmin(np.abs(ev - 2j * np.pi * 1500.0)))
    return mf, ss, V[:, k]


def tracked_pair(state, h):
    """A rosw state at `state` with its Jacobian, LU at h and tracked pair."""
    prob = Problem(scene(pair="exact"))
    prob.X[:], prob.D[:] = state
    prob.sync(T0)
    stt = REGISTRY["rosw"].state(prob)
    stt.restart(prob, T0)
    motor = prob.motor_args(T0)
    stt.rebuild(prob, motor)
    stt.factor(h)
    stt.update_pair(motor)
    return prob, stt, motor


def test_tracked_pair_is_the_dense_eigenpair(relaxed):
    """The pair found at the first Jacobian (complex LU, inverse iteration, refinement) is the
    eigenvalue of the dense eig nearest i Om to 1e-6, with w^H v = 1 and the residual it
    reports; at a later one (turned, Krylov refinement, no new complex LU) within the
    perturbation bound of the residual it reports."""
    prob, stt, motor = tracked_pair(relaxed, 1e-4)
    tr = stt.pair
    ev = np.linalg.eigvals(stt.J)
    k = np.argmin(np.abs(ev - tr.lam))
    assert tr.on and tr.factorizations == 1
    assert abs(ev[k] - tr.lam) < 1e-6 * abs(ev[k])
    assert abs(tr.lam.real) < pr.DAMPING * tr.lam.imag
    assert abs(ev[k].imag - 2 * np.pi * 1500.0) < 0.1 * 2 * np.pi * 1500.0  # turning back at ~Om
    pf, PV, PW = tr.arrays[:3]
    v, w = PV[0] + 1j * PV[1], PW[0] + 1j * PW[1]
    assert abs(np.vdot(w, v) - 1.0) < 1e-12
    res = np.linalg.norm(stt.J @ v - tr.lam * v) / (abs(tr.lam) * np.linalg.norm(v))
    assert res == pytest.approx(tr.residual, rel=1e-6) and res < pr.RESIDUAL
    # later: 1e-4 s on, the same tracker from the turned vectors, without a new complex LU
    assert REGISTRY["rosw"].advance(prob, T0, T0 + 1e-4, Stats())[1] == 0
    stt.restart(prob, T0 + 1e-4)
    stt.rebuild(prob, motor)
    stt.factor(1e-4)
    stt.update_pair(motor)
    ev = np.linalg.eigvals(stt.J)
    k = np.argmin(np.abs(ev - tr.lam))
    assert tr.on and tr.factorizations == 1 and tr.residual < pr.RESIDUAL
    # first-order perturbation bound of a simple eigenvalue: |d lam| <= kappa |r|, with
    # kappa = |v| |w| / |w^H v| its condition number (w^H v = 1 in the kernel's arrays)
    pf, PV, PW = tr.arrays[:3]
    kappa = np.linalg.norm(PV) * np.linalg.norm(PW)
    assert abs(ev[k] - tr.lam) <= 2.0 * kappa * tr.residual * abs(tr.lam), (ev[k], tr.lam)
    assert abs(ev[k] - tr.lam) < 0.01 * abs(ev[k])


def small_tilt(integrator="rosw", t_end=1e-3, **time_kw):
    """The coarse scene at tilt 0.01, where the pair is small enough to be carried."""
    return make_scene(motor={"frequency": 1500.0}, initial={"tilt_curvature": 0.01},
                      time={"integrator": integrator, "t_end": t_end, "output_interval": 1e-4,
                            **time_kw})


def tip_at(state, sc, t1):
    prob, _ = advance_from(state, sc, T0, t1)
    assert prob is not None
    return prob.X[-1].copy()


def test_linear_pair_motion_is_exact(steady):
    """From the steady state displaced along the pair, fixed steps of 1e-4 s (h Om = 0.94)
    over 5e-4 s: with the pair carried the error falls at least like the amplitude squared (its
    nonlinear terms), without it like the amplitude; at the smaller amplitude it is > 30x
    smaller with the pair."""
    mf, ss, v = steady
    errs = {}
    for amp in (0.04, 0.01):
        dy = amp * np.real(v) / np.abs(np.real(v)).max()  # um and rad
        X, D = to_lab(*mf.displace(ss.X, ss.D, dy), T0, mf.omega_hz)
        ref = tip_at((X, D), scene("rkc2", rtol=1e-10, atol=1e-11), T0 + 5e-4)
        for mode in ("off", "exact"):
            tip = tip_at((X, D), scene(dt=1e-4, dt_max=1e-4, rtol=1e6, atol=1e6, pair=mode),
                         T0 + 5e-4)
            errs[mode, amp] = np.linalg.norm(tip - ref)
    assert errs["exact", 0.01] < errs["off", 0.01] / 30, errs
    assert errs["off", 0.04] / errs["off", 0.01] < 6.0, errs  # linear in the amplitude
    assert errs["exact", 0.04] / errs["exact", 0.01] > 10.0, errs  # quadratic


def test_dense_output_with_the_pair():
    """Outputs every 1e-4 s, most of them inside steps: the interpolant of y - s plus s is
    within the tolerance of a tight reference and as accurate as cut steps."""
    ref = simulate(small_tilt("rkc2", t_end=3e-3, rtol=1e-9, atol=1e-10, dense_output=False))
    runs = {}
    for dense in (True, False):
        runs[dense] = simulate(small_tilt(t_end=3e-3, rtol=1e-3, atol=1e-4, pair="exact",
                                          dense_output=dense))
        assert runs[dense].status == "ok"
    scale = 1e-4 + 1e-3 * np.abs(ref.obs["tip"]).max()
    e_dense = np.abs(runs[True].obs["tip"] - ref.obs["tip"]).max()
    e_cut = np.abs(runs[False].obs["tip"] - ref.obs["tip"]).max()
    # most outputs fall inside steps (fewer steps than outputs, the first ones in the transient)
    assert runs[True].stats.steps < len(ref.time) - 1
    assert e_dense <= 3.0 * scale, (e_dense, scale)
    assert e_dense <= 3.0 * max(e_cut, 0.1 * scale), (e_dense, e_cut)


def test_a_large_pair_is_measured_not_carried():
    """At tilt 0.1 the pair's tilt stays above PAIR_MAX_TILT over the first 0.8 ms: the steps
    measure it but do not carry it, so the run is the run with time.pair = "off" (same steps,
    same state), and the new Jacobians' pairs are only turned along (one complex LU)."""
    runs = {m: simulate(scene(t_end=8e-4, rtol=1e-3, atol=1e-4, pair=m)) for m in ("off", "exact")}
    prob = Problem(scene(t_end=8e-4, rtol=1e-3, atol=1e-4, pair="exact"))
    assert REGISTRY["rosw"].advance(prob, 0.0, 8e-4, Stats()) == (8e-4, 0)
    tr = REGISTRY["rosw"].state(prob).pair
    assert tr.tilt > rw.PAIR_REFRESH_TILT and tr.factorizations == 1, (tr.tilt, tr.factorizations)
    assert runs["off"].stats.steps == runs["exact"].stats.steps
    np.testing.assert_array_equal(runs["off"].obs["tip"], runs["exact"].obs["tip"])


def test_carried_pair_converges_at_nominal_order():
    """Fixed steps h, h/2, h/4 over 1 ms from the relaxed coarse rod at tilt 0.01 (the pair
    carried at every step): the error falls at least like h^3. Without the u-system's time
    derivative (gamma_i h G_tau) the stiff components, forced through s(tau), fell to order
    ~1-1.5 below 1e-7 um."""
    state = relaxed_state(small_tilt("rkc2", rtol=1e-9, atol=1e-10), T0)
    t1 = T0 + 1e-3
    ref, _ = advance_from(state, small_tilt("rkc2", rtol=1e-11, atol=1e-12), T0, t1)
    errs = []
    for h in (2.5e-5, 1.25e-5, 6.25e-6):
        p, _ = advance_from(state, small_tilt(dt=h, dt_max=h, rtol=1e6, atol=1e6, pair="exact"),
                            T0, t1)
        tr = REGISTRY["rosw"].state(p).pair
        assert tr.on and tr.tilt < rw.PAIR_MAX_TILT  # carried
        errs.append(max(np.abs(p.X - ref.X).max(), np.abs(p.D - ref.D).max()))
    rates = [np.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert all(2.6 < r < 4.2 for r in rates), (errs, rates)
