"""The Rosenbrock-W integrator rosw (issue 11): order, error control, SO(3), stops, dense
output, rejections, the Jacobian policy, stiff cases.

The coarse 49-point scene of tests/scenes.py (ds = 0.0625 um, L_f = 3 um) at 1500 Hz
with a tilt, short runs; the work-precision comparison on Table I is
`make report-accuracy`, not a test.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from solver.integrators import REGISTRY, Stats, describe
from solver.integrators import rosw as rw
from solver.run import Problem, simulate
from tests.scenes import check_switch_and_end_times, make_scene, relaxed_state

T0, T1 = 4e-4, 1.4e-3


def scene(integrator="rosw", t_end=1e-3, out=1e-4, **time_kw):
    return make_scene(
        motor={"frequency": 1500.0}, initial={"tilt_curvature": 0.1},
        time={"integrator": integrator, "t_end": t_end, "output_interval": out, **time_kw},
    )


@pytest.fixture(scope="module")
def relaxed():
    """The coarse tilted rod after 4e-4 s (tight rkc2): its fast transients have decayed."""
    return relaxed_state(scene("rkc2", rtol=1e-9, atol=1e-10), T0)


@pytest.fixture(scope="module")
def reference(relaxed):
    prob, _ = advance_from(relaxed, scene("rkc2", rtol=1e-10, atol=1e-11), T0, T1)
    return prob


def advance_from(state, sc, t0, t1, corot=True):
    prob = Problem(sc)
    prob.X[:], prob.D[:] = state
    prob.sync(t0)
    integ = REGISTRY[sc.time.integrator]
    if sc.time.integrator == "rosw":
        integ.state(prob).ctrl[rw.C_COROT] = 1.0 if corot else 0.0
    stats = Stats()
    t, status = integ.advance(prob, t0, t1, stats)
    prob.sync(t)
    return (prob, stats) if status == 0 and t == t1 else (None, stats)


def test_listed_and_coefficients():
    """Listed as order 3, implicit, adaptive; the transformed ROS34PW2 coefficients satisfy
    the W-method's first conditions (sum b = 1, stiff accuracy m_4 = 1)."""
    assert any(ln.startswith("rosw") and "order 3" in ln and "implicit" in ln
               for ln in describe())
    a, c, m, e, al = rw.transformed()
    b = np.asarray(rw.TABLEAU["b"])
    assert b.sum() == pytest.approx(1.0, abs=1e-14)
    assert np.asarray(rw.TABLEAU["bhat"]).sum() == pytest.approx(1.0, abs=1e-14)
    assert m[3] == pytest.approx(1.0, abs=1e-13)  # y_{n+1} = last stage's state + u_4
    np.testing.assert_allclose(al, [0.0, 0.87173304301691801, 0.73157995778885238, 1.0],
                               atol=1e-14)


def _vdp(y):
    """Van der Pol (mu = 1) and its Jacobian: a smooth test for the tableaus."""
    f = np.array([y[1], (1.0 - y[0] ** 2) * y[1] - y[0]])
    J = np.array([[0.0, 1.0], [-2.0 * y[0] * y[1] - 1.0, 1.0 - y[0] ** 2]])
    return f, J


def _row_solve(tab, h, n, perturb):
    """NumPy twin of the kernel's transformed form, (I/(gamma h) - A) u_i = f(y + sum a_ij
    u_j) + sum (c_ij / h) u_j, y_{n+1} = y + sum m_i u_i, yhat = y_{n+1} - sum e_i u_i, over
    n steps of Van der Pol from (2, 0); A = f_y + perturb (a W-method's arbitrary matrix)."""
    a, c, m, e, _ = rw.transformed(tab)
    y = np.array([2.0, 0.0])
    for _ in range(n):
        f, J = _vdp(y)
        W = np.eye(2) / (tab["gamma"] * h) - (J + perturb)
        U = np.zeros((len(m), 2))
        for i in range(len(m)):
            fi = f if i == 0 else _vdp(y + a[i, :i] @ U[:i])[0]
            U[i] = np.linalg.solve(W, fi + (c[i, :i] / h) @ U[:i])
        yh = y + m @ U - e @ U
        y = y + m @ U
    return y, yh


def _stability(tab, z):
    """R(z) and the embedded Rhat(z) for y' = lam y, z = h lam (Hairer & Wanner IV.7)."""
    s = len(tab["b"])
    G = np.diag([tab["gamma"]] * s) + np.tril(np.array(
        [list(r) + [0.0] * (s - len(r)) for r in tab["gamma_ij"]]), -1)
    Al = np.tril(np.array([list(r) + [0.0] * (s - len(r)) for r in tab["alpha"]]), -1)
    x = np.linalg.solve(np.eye(s) - z * (Al + G), np.ones(s))
    return 1.0 + z * np.asarray(tab["b"]) @ x, 1.0 + z * np.asarray(tab["bhat"]) @ x


@pytest.mark.parametrize("name, order, w_order, r_inf", [
    ("ros34pw2", 3, 3, 0.0), ("ros34pw3", 4, 3, -0.6304149), ("ros35pr", 3, 3, 0.0)])
def test_tableau_orders_and_stability(name, order, w_order, r_inf):
    """Each tableau on Van der Pol over t in [0, 1] (steps 1/32 .. 1/256, reference 1/4096):
    global error falling like h^order with the exact Jacobian, like h^w_order with a fixed
    perturbation of it (the W-method's order), the step's error estimate like h^err_order; and
    the stability function at infinity (L-stable ros34pw2 and ros35pr, A-stable ros34pw3)."""
    tab = rw.TABLEAUS[name]
    dA = np.array([[0.3, 0.1], [-0.2, 0.4]])
    for pert, p in ((np.zeros((2, 2)), order), (dA, w_order)):
        ref, _ = _row_solve(tab, 1.0 / 4096, 4096, pert)
        errs = [np.linalg.norm(_row_solve(tab, 1.0 / n, n, pert)[0] - ref)
                for n in (32, 64, 128, 256)]
        rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
        assert np.all(np.abs(rates - p) < 0.2), (name, p, rates)
    # the error estimate of one step (y_{n+1} - yhat) falls like h^err_order, the embedded
    # order + 1: the controller's exponent is 1 / err_order
    est = [np.linalg.norm(np.subtract(*_row_solve(tab, h, 1, np.zeros((2, 2)))))
           for h in (1 / 32, 1 / 64, 1 / 128, 1 / 256)]
    rates = np.log2(np.array(est[:-1]) / np.array(est[1:]))
    assert np.all(np.abs(rates - tab["err_order"]) < 0.25), (name, rates)
    R_inf, _ = _stability(tab, -1e9)
    assert R_inf == pytest.approx(r_inf, abs=1e-6)
    zs = -np.logspace(-2, 8, 60)
    assert all(abs(_stability(tab, z)[0]) < 1.0 for z in zs)  # damps every decaying mode


def test_jacobian_is_the_frame_rates_derivative(relaxed):
    """The matrix the steps use (motor_frame_jacobian) is the derivative of frame_rhs,
    checked against its forward differences at the relaxed state block by block: each of
    the 36 (rate component, coordinate) blocks over all points against its own largest
    entry (measured <= 1.4e-5, the forward differences' truncation), since the blocks span
    8e3 (z, phi_z) to 1e7 1/s and one bound on max|J| let 12 % errors in the small ones
    pass."""
    prob = Problem(scene())
    prob.X[:], prob.D[:] = relaxed
    prob.sync(T0)
    M = prob.X.shape[0]
    n = 6 * (M - 1)
    jac, name = rw.jacobian_builder()
    J = np.zeros((n, n))
    Jfd = np.zeros((n, n))
    motor = prob.motor_args(T0)
    jac(prob.X, prob.D, T0, motor, prob.mat, prob.ws, J)
    rw.fd_jacobian(prob.X, prob.D, T0, motor, prob.mat, prob.ws, Jfd)
    for r in range(6):  # x, y, z, phi_x, phi_y, phi_z rows of every point
        for c in range(6):
            A, B = J[r::6, c::6], Jfd[r::6, c::6]
            err = np.abs(A - B).max() / np.abs(B).max()
            assert err < 1e-4, (name, r, c, err)


@pytest.mark.parametrize("tableau, lo, hi", [("ros34pw2", 2.6, 3.5), ("ros34pw3", 3.0, 4.5)])
def test_convergence_at_nominal_order(relaxed, reference, tableau, lo, hi):
    """Fixed steps h, h/2, h/4 over 1 ms (no error control, one Jacobian turned with the
    triads): the error falls like h^3 (ros34pw2) and at least like h^3, the W-order, for
    ros34pw3 (measured: 3.5, 3.7; 1.9 from 1e-5 to 5e-6 s, where its error levels off at
    4e-6 um, near ros34pw2's)."""
    errs = []
    for h in (4e-5, 2e-5, 1e-5):
        prob, st = advance_from(relaxed, scene(dt=h, dt_max=h, rtol=1e6, atol=1e6,
                                               tableau=tableau), T0, T1)
        assert prob is not None
        assert st.dt_max == pytest.approx(h, rel=1e-9) and st.dt_min == pytest.approx(h, rel=1e-9)
        assert st.jac_builds == 1 and st.lu_factorizations == 1  # frozen for the whole run
        errs.append(max(np.abs(prob.X - reference.X).max(), np.abs(prob.D - reference.D).max()))
    rates = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    for r in rates:
        assert lo < r < hi, (errs, rates)


def test_ros35pr_order_wants_a_young_jacobian(relaxed, reference):
    """ros35pr on the convergence test's fixed steps: with a Jacobian built at every step
    (time.jacobian_max_age ~ 0) its error falls at least like h^3 (measured 3.8-3.9, 20-25x
    below ros34pw2's: its order-4 residuals are small); with one Jacobian frozen over the
    1 ms only like h^1.4-1.7 (the Jacobian's drift enters through its stiff stages, which
    ros34pw2's PDAE conditions keep out: 2.8 there), though still 6x below ros34pw2 at
    h = 4e-5 s. So ros35pr serves loose tolerances, where the steps' refactorisations keep
    the Jacobian young; ros34pw3 the tight ones."""
    errs = {}
    for age in (None, 1e-12):
        for tab in ("ros35pr", "ros34pw2"):
            for h in (4e-5, 2e-5, 1e-5):
                kw = dict(dt=h, dt_max=h, rtol=1e6, atol=1e6, tableau=tab)
                if age is not None:
                    kw["jacobian_max_age"] = age
                prob, st = advance_from(relaxed, scene(**kw), T0, T1)
                assert prob is not None and st.rejected == 0
                assert st.jac_builds == (1 if age is None else st.steps)
                errs[tab, age, h] = max(np.abs(prob.X - reference.X).max(),
                                        np.abs(prob.D - reference.D).max())
    for h0, h1 in ((4e-5, 2e-5), (2e-5, 1e-5)):
        fresh = math.log2(errs["ros35pr", 1e-12, h0] / errs["ros35pr", 1e-12, h1])
        frozen = math.log2(errs["ros35pr", None, h0] / errs["ros35pr", None, h1])
        assert 3.0 < fresh < 4.6, errs
        # measured 1.37 and 1.65: a lower bound too, since a run that does not converge
        # at all (a frozen Jacobian that broke the method) would meet the upper one
        assert 1.1 < frozen < 2.2, errs
    assert errs["ros35pr", 1e-12, 1e-5] < 0.1 * errs["ros34pw2", 1e-12, 1e-5]
    assert errs["ros35pr", None, 4e-5] < 0.3 * errs["ros34pw2", None, 4e-5]


def test_single_precision_factors(relaxed, reference):
    """float32 LU factors (time.lu_precision = "single", the default) against float64 on the
    same fixed steps: the two runs differ by far less than the method's own error, since a
    W-method keeps its order with any matrix and the factors' rounding only perturbs it."""
    h = 1e-5
    runs = {}
    for prec in ("single", "double"):
        prob, st = advance_from(relaxed, scene(dt=h, dt_max=h, rtol=1e6, atol=1e6,
                                               lu_precision=prec), T0, T1)
        assert prob is not None and st.rejected == 0
        runs[prec] = prob
    assert REGISTRY["rosw"].state(runs["single"]).LU.dtype == np.float32
    assert REGISTRY["rosw"].state(runs["double"]).LU.dtype == np.float64
    e_method = np.abs(runs["double"].X - reference.X).max()
    e_single = np.abs(runs["single"].X - runs["double"].X).max()
    assert e_single < 0.05 * e_method, (e_single, e_method)


@pytest.mark.parametrize("tableau, lo, hi", [("ros34pw2", 2.6, 3.5), ("ros34pw3", 3.0, 4.5)])
def test_hodlr_w_matrix_keeps_the_order(relaxed, reference, tableau, lo, hi):
    """time.w_matrix = "hodlr" (solver.integrators.hodlr: J's off-diagonal blocks compressed,
    W_H^-1 exact in that form) on the fixed steps of the convergence test: a W-method keeps
    its order with any matrix, so the error falls like h^3 as with the dense LU and stays
    within 1.5x of the dense LU's at each h, one Jacobian and one factorisation serving the
    whole run; every solve went through the HODLR form (the coarse rod's 288 rows: 4 leaves,
    ranks 29-38 at h = 2e-5 s). Measured: the HODLR error over the dense LU's is 0.98-1.00
    (ros34pw2) and 0.96-1.00 (ros34pw3) at h = 4e-5, 2e-5, 1e-5 s."""
    errs = []
    for h in (4e-5, 2e-5, 1e-5):
        out = {}
        for wm in ("dense", "hodlr"):
            prob, st = advance_from(relaxed, scene(dt=h, dt_max=h, rtol=1e6, atol=1e6,
                                                   tableau=tableau, w_matrix=wm), T0, T1)
            assert prob is not None and st.rejected == 0
            assert st.jac_builds == 1 and st.lu_factorizations == 1
            stt = REGISTRY["rosw"].state(prob)
            assert (stt.hd is not None and stt.lin[0][0] == 1) == (wm == "hodlr")
            out[wm] = max(np.abs(prob.X - reference.X).max(), np.abs(prob.D - reference.D).max())
        assert out["hodlr"] < 1.5 * out["dense"], (h, out)
        errs.append(out["hodlr"])
    rates = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    for r in rates:
        assert lo < r < hi, (errs, rates)


def test_hodlr_radius_follows_the_tolerance(relaxed):
    """On the coarse rod's motor-frame Jacobian (h = 2e-5 s) the HODLR W-matrix's error as
    the steps see it, the spectral radius of W_H^-1 W - I, is a few hundredths of tol /
    sigma (the relation behind tol = SIGMA_TOL sigma in solver.integrators.hodlr, measured
    there on Table I) and shrinks with the tolerance; time.w_matrix "auto" keeps the dense
    LU at these 288 rows and takes HODLR at Table I's 864."""
    from solver.integrators import hodlr as hd

    sc = scene()
    prob = Problem(sc)
    prob.X[:], prob.D[:] = relaxed
    prob.sync(T0)
    jac, _ = rw.jacobian_builder()
    n = 6 * (prob.X.shape[0] - 1)
    J = np.zeros((n, n))
    jac(prob.X, prob.D, T0, prob.motor_args(T0), prob.mat, prob.ws, J)
    sigma = 1.0 / (rw.TABLEAU["gamma"] * 2e-5)
    W = sigma * np.eye(n) - J
    rhos = []
    for st in (1e-2, 1e-3):
        h = hd.HodlrW(n, sigma_tol=st)
        assert h.factor(J, sigma) and h.tol == pytest.approx(st * sigma)
        rho = np.abs(np.linalg.eigvals(h.solve(np.eye(n)) @ W - np.eye(n))).max()
        assert 0.01 < rho / st < 0.15, (st, rho)  # measured 0.082, 0.052
        rhos.append(rho)
    assert rhos[1] < 0.2 * rhos[0], rhos
    assert not rw.uses_hodlr("auto", n) and rw.uses_hodlr("hodlr", n)
    assert rw.uses_hodlr("auto", 864) and not rw.uses_hodlr("dense", 864)


def test_strain_rejection_tightens_the_hodlr_compression(monkeypatch):
    """From the pre-stressed start at rtol 0.03 the coarse rod has steps rejected for their
    strains; with the HODLR W-matrix each such return tightens its compression
    (hodlr.HodlrW.tighten, called by ROSW.advance), so the run ends at a tolerance below
    the starting time.hodlr_tolerance, and completes as the dense LU does."""
    from solver.integrators import hodlr as hd

    calls = []
    orig = hd.HodlrW.tighten
    monkeypatch.setattr(hd.HodlrW, "tighten", lambda self: (calls.append(1), orig(self)))
    sc = scene(rtol=0.03, atol=0.003, w_matrix="hodlr")
    prob = Problem(sc)
    prob.sync(0.0)
    stats = Stats()
    t, status = REGISTRY["rosw"].advance(prob, 0.0, 1e-3, stats)
    assert status == 0 and t == 1e-3
    stt = REGISTRY["rosw"].state(prob)
    assert 1 <= len(calls) <= stats.rejected
    assert stt.hd.sigma_tol == pytest.approx(
        max(0.01 / hd.TIGHTEN ** len(calls), hd.TIGHTEST))
    dense = simulate(scene(rtol=0.03, atol=0.003, w_matrix="dense"))
    assert dense.status == "ok"
    # and the HODLR run is as right as the dense one: the tip over the outputs against a
    # tight reference (rosw at rtol 1e-6, dense LU; rkc2 at 1e-8 agrees to 7e-6 um) and
    # against the dense run, within the tolerance's rtol x max|tip| (0.09 um; measured
    # errors 0.016 um HODLR, 0.055 um dense, 0.053 um between them)
    hodlr = simulate(sc)
    tight = simulate(scene(rtol=1e-6, atol=1e-7, w_matrix="dense"))
    bound = 0.03 * np.abs(tight.obs["tip"]).max()
    for r in (hodlr, dense):
        assert np.abs(r.obs["tip"] - tight.obs["tip"]).max() <= bound
    assert np.abs(hodlr.obs["tip"] - dense.obs["tip"]).max() <= bound


def test_corotation_is_needed(relaxed, reference):
    """The same fixed steps of 2e-5 s with the frozen Jacobian not turned with the triads:
    stage states beyond the strain limits force rejections and new Jacobians, and the
    result is far less accurate; turned along, one Jacobian serves the whole 1 ms."""
    h = 2e-5
    sc = scene(dt=h, dt_max=h, rtol=1e6, atol=1e6)
    on, s_on = advance_from(relaxed, sc, T0, T1, corot=True)
    off, s_off = advance_from(relaxed, sc, T0, T1, corot=False)
    assert s_on.rejected == 0 and s_on.jac_builds == 1
    assert s_off.rejected > 0 and s_off.jac_builds >= 5
    e_on = np.abs(on.X - reference.X).max()
    e_off = np.abs(off.X - reference.X).max()
    assert e_off > 10 * e_on, (e_on, e_off)


# (tableau, rejections allowed at rtol 1e-5: ros35pr's drifting Jacobian, see the docstring;
# the band of the global error in units of scale = atol + rtol max|X|: measured 0.38-0.47
# for ros34pw2, 0.045-0.125 for ros34pw3, 0.06-0.26 for ros35pr, each band ~2x beyond
# both ends, so that an estimate off by a factor 3 or a wrong exponent leaves it)
@pytest.mark.parametrize("tableau, tight_rejections, lo, hi", [
    ("ros34pw2", 0, 0.15, 1.0), ("ros34pw3", 0, 0.015, 0.25), ("ros35pr", 2, 0.02, 0.5)])
def test_controller_meets_tolerance(relaxed, reference, tableau, tight_rejections, lo, hi):
    """Global error after 1 ms within a small factor of the tolerance, falling with it; no
    rejected step on this smooth stretch (the Jacobian policy holds). ros34pw3 advances its
    order-4 solution under an order-2 embedded estimate: measured 0.07, 0.05, 0.12 of the
    tolerance at rtol 1e-3, 1e-4, 1e-5 (ros34pw2 0.38, 0.45, 0.47). ros35pr: 0.06, 0.15,
    0.26; at rtol 1e-5 it rejects 2 steps, where its drifting Jacobian enters the estimate and
    the rejection rebuilds it (test_ros35pr_order_wants_a_young_jacobian). The bounds are
    these measurements with a margin of ~2x either way (the earlier 3 x scale, ~9 x tol,
    let an estimate 6x too optimistic pass)."""
    errs = []
    for tol in (1e-3, 1e-4, 1e-5):
        prob, st = advance_from(relaxed, scene(rtol=tol, atol=tol / 10, tableau=tableau),
                                T0, T1)
        assert prob is not None
        scale = tol / 10 + tol * np.abs(reference.X).max()
        e = np.abs(prob.X - reference.X).max()
        assert lo * scale <= e <= hi * scale, (tol, e / scale)
        assert st.error_estimate <= 1.0
        assert st.rejected <= (tight_rejections if tol < 1e-4 else 0)
        stages = len(rw.TABLEAUS[tableau]["b"])
        assert st.linear_solves == stages * (st.steps + st.rejected)
        assert st.lu_factorizations >= st.jac_builds >= 1
        assert st.linear_setup_s > 0.0  # their wall time is accounted
        errs.append(e)
    assert errs[0] > errs[1] > errs[2]


def test_jacobian_max_age(relaxed, reference):
    """time.jacobian_max_age rebuilds the Jacobian after that much simulated time: fixed
    steps of 1e-5 s over 1 ms with a cap of 1e-4 s take 10 Jacobians (one without it), at the
    method's level of error either way: a W-method's error constant depends on its matrix, so
    where the Jacobians are taken moves the error, not monotonically in the cap (measured, in
    um: 2.46e-5 with one Jacobian, 2.52e-5 / 3.17e-5 / 2.81e-5 / 2.51e-5 / 2.32e-5 / 2.25e-5
    with caps of 5e-4 / 2e-4 / 1e-4 / 5e-5 / 2e-5 / 1e-5 s, the same pattern at h = 5e-6 s);
    a cap that is not positive is refused in one line."""
    from solver.config import ConfigError

    h = 1e-5
    runs = {}
    for age in (None, 1e-4):
        prob, st = advance_from(relaxed, scene(dt=h, dt_max=h, rtol=1e6, atol=1e6,
                                               jacobian_max_age=age), T0, T1)
        assert prob is not None
        runs[age] = (np.abs(prob.X - reference.X).max(), st.jac_builds)
    assert runs[None][1] == 1
    assert 10 <= runs[1e-4][1] <= 11, runs
    assert 1 / 1.5 < runs[1e-4][0] / runs[None][0] < 1.5, runs
    with pytest.raises(ConfigError, match="jacobian_max_age"):
        scene(jacobian_max_age=0.0)


def test_rejected_steps_and_rebuilds():
    """A first step of 5e-4 s from the pre-stressed start is rejected (the error estimate
    says so) and retried smaller; the run ends within tolerance of a tight reference."""
    ref = simulate(scene("rkc2", t_end=5e-4, out=5e-4, rtol=1e-9, atol=1e-10))
    r = simulate(scene(t_end=5e-4, out=5e-4, dt=5e-4, rtol=1e-4, atol=1e-5))
    assert r.status == ref.status == "ok"
    assert r.stats.rejected >= 1
    assert r.stats.lu_factorizations >= 2
    scale = 1e-5 + 1e-4 * np.abs(ref.obs["tip"]).max()
    assert np.abs(r.obs["tip"][-1] - ref.obs["tip"][-1]).max() <= 3.0 * scale


@pytest.mark.parametrize("tableau", ["ros34pw2", "ros34pw3", "ros35pr"])
def test_orthonormal_and_markers(tableau):
    """Triads stay orthonormal to round-off; passive markers ride along like euler's."""
    d = dict(markers={"positions": [[0.3, 0.0, 0.5], [0.0, 0.4, 1.0]]})
    r = simulate(make_scene(time={"integrator": "rosw", "t_end": 1e-3, "output_interval": 5e-4,
                                  "rtol": 1e-4, "atol": 1e-5, "tableau": tableau}, **d))
    e = simulate(make_scene(time={"integrator": "euler", "t_end": 1e-3, "output_interval": 5e-4},
                            **d))
    assert r.status == e.status == "ok"
    assert np.all(r.obs["ortho_error"] < 1e-13)
    moved = np.abs(e.markers[-1] - e.markers[0]).max()
    assert moved > 1e-2
    assert np.abs(r.markers[-1] - e.markers[-1]).max() < 0.05 * moved
    assert np.abs(r.obs["tip"][-1] - e.obs["tip"][-1]).max() < 2e-3


@pytest.mark.parametrize("tableau", ["ros34pw2", "ros34pw3", "ros35pr"])
def test_switch_and_end_times_hit_exactly(tableau):
    """CW -> CCW switch off the output grid: every advance ends on its t1; the switch and
    t_end are step boundaries, an output in between may be passed (dense output)."""
    sc = make_scene(
        motor={"schedule": [{"start": 0.0, "frequency": -1000.0},
                            {"start": 3.337e-4, "frequency": 1000.0}]},
        time={"t_end": 1e-3, "output_interval": 5e-4, "integrator": "rosw", "rtol": 1e-4,
              "atol": 1e-5, "tableau": tableau},
    )
    r = check_switch_and_end_times(sc, "rosw")
    e = simulate(make_scene(motor=sc.to_dict()["motor"],
                            time={"t_end": 1e-3, "output_interval": 5e-4}))
    assert np.abs(r.obs["tip"][-1] - e.obs["tip"][-1]).max() < 2e-3


@pytest.fixture(scope="module")
def dense_reference():
    return simulate(scene("rkc2", t_end=2e-3, rtol=1e-9, atol=1e-10, dense_output=False))


@pytest.mark.parametrize("tol", [1e-2, 1e-3])
def test_dense_output_against_cut_steps(dense_reference, tol):
    """Outputs every 1e-4 s, most of them inside steps: within the tolerance of a tight
    reference and as accurate as cutting every step at the outputs."""
    ref = dense_reference
    dense = simulate(scene(t_end=2e-3, rtol=tol, atol=tol / 10))
    cut = simulate(scene(t_end=2e-3, rtol=tol, atol=tol / 10, dense_output=False))
    assert ref.status == dense.status == cut.status == "ok"
    scale = tol / 10 + tol * np.abs(ref.obs["tip"]).max()
    e_dense = np.abs(dense.obs["tip"] - ref.obs["tip"]).max()
    e_cut = np.abs(cut.obs["tip"] - ref.obs["tip"]).max()
    assert e_dense <= 3.0 * scale, (e_dense, scale)
    assert e_dense <= 1.5 * e_cut, (e_dense, e_cut)
    assert np.all(dense.obs["ortho_error"] < 1e-13)


def test_dense_output_ros34pw3(dense_reference):
    """ros34pw3's outputs inside steps (the same cubic Hermite in the step's chart, order 3)
    at rtol 1e-4: within the tolerance and more accurate than ros34pw2's at the same rtol
    (measured 0.20 and 0.61 of the tolerance); its order-4 step ends are better still (0.07:
    time.dense_output = false gives that accuracy, at a cost of steps only where the steps
    are not much shorter than the output interval)."""
    ref = dense_reference
    tol = 1e-4
    scale = tol / 10 + tol * np.abs(ref.obs["tip"]).max()
    e = {}
    for tab, dense in (("ros34pw3", True), ("ros34pw2", True), ("ros34pw3", False)):
        r = simulate(scene(t_end=2e-3, rtol=tol, atol=tol / 10, tableau=tab,
                           dense_output=dense))
        assert r.status == "ok"
        e[tab, dense] = np.abs(r.obs["tip"] - ref.obs["tip"]).max() / scale
    assert e["ros34pw3", True] <= 0.5, e
    assert e["ros34pw3", True] < e["ros34pw2", True], e
    assert e["ros34pw3", False] < e["ros34pw3", True], e


def test_dense_output_ros35pr(dense_reference):
    """ros35pr's outputs inside steps (the same cubic Hermite, order 3) at rtol 1e-2 .. 1e-4:
    within the tolerance and near cutting every step at the outputs (measured 0.24 / 0.17 /
    0.40 of the tolerance, 1.7 / 0.47 / 1.3x the cut steps' error)."""
    ref = dense_reference
    for tol in (1e-2, 1e-3, 1e-4):
        scale = tol / 10 + tol * np.abs(ref.obs["tip"]).max()
        e = []
        for dense in (True, False):
            r = simulate(scene(t_end=2e-3, rtol=tol, atol=tol / 10, tableau="ros35pr",
                               dense_output=dense))
            assert r.status == "ok"
            e.append(np.abs(r.obs["tip"] - ref.obs["tip"]).max() / scale)
        assert e[0] <= 0.6, (tol, e)
        assert e[0] <= 2.0 * e[1], (tol, e)


def test_refactorisation_pays_before_the_horizon(monkeypatch):
    """A refactorisation that lengthens the steps is taken only where the steps it saves
    before the run's next hard stop outweigh its cost (rosw.REFAC_DOF_PER_STEP, made 8x
    dearer here so that the rule bites at M = 49): fewer LUs, more (shorter) steps, no less
    accurate. Outputs that are step boundaries (dense_output off) do not shorten that
    horizon: the steps still grow there."""
    ref = simulate(scene("rkc2", t_end=2e-3, rtol=1e-9, atol=1e-10))

    def run(cost, **kw):
        monkeypatch.setattr(rw, "REFAC_DOF_PER_STEP", cost)
        r = simulate(scene(t_end=2e-3, rtol=1e-2, atol=1e-3, **kw))
        assert r.status == "ok"
        return r, np.abs(r.obs["tip"] - ref.obs["tip"]).max()

    ruled, e_ruled = run(10.0)
    free, e_free = run(math.inf)  # every refactorisation the controller asks for
    assert ruled.stats.lu_factorizations < free.stats.lu_factorizations
    assert ruled.stats.steps > free.stats.steps
    assert e_ruled <= 1.1 * e_free
    cut, _ = run(10.0, dense_output=False)  # outputs every 1e-4 s are hard stops
    assert cut.stats.steps <= 1.5 * ruled.stats.steps


@pytest.mark.parametrize("tableau", ["ros34pw2", "ros34pw3"])
def test_stiff_case_completes(tableau):
    """The stiffest case of `make stiff-cases` on the coarse rod (b3 x 100): rosw completes
    with steps far beyond the forward-Euler limit and few Jacobians, with either tableau
    (ros34pw3 is A-stable, not L-stable), and its outputs are within the tolerance of a
    tight reference."""
    from solver.integrators.step_limit import estimate

    sc = make_scene(moduli={"b3": 200.0}, motor={"frequency": 1500.0},
                    initial={"tilt_curvature": 0.1},
                    time={"integrator": "rosw", "t_end": 1e-3, "output_interval": 2.5e-4,
                          "rtol": 0.03, "atol": 3e-3, "tableau": tableau})
    dt_lim = estimate(sc).dt_euler
    r = simulate(sc)
    assert r.status == "ok", r.reason
    assert r.stats.dt_max > 100 * dt_lim
    assert r.stats.jac_builds < r.stats.steps
    assert np.all(r.obs["ortho_error"] < 1e-13)
    # and right: the tip at every output against ros34pw2 at rtol 1e-8 (dense LU, float64;
    # rtol 1e-6 agrees with it to 7e-6 um), within the tolerance's rtol x max|tip| (0.09 um;
    # measured 0.062 um ros34pw2, 0.082 um ros34pw3: the A-stable tableau damps less)
    ref = simulate(replace(sc, time=replace(sc.time, rtol=1e-8, atol=1e-9, tableau="ros34pw2",
                                            w_matrix="dense", lu_precision="double")))
    assert ref.status == "ok"
    err = np.abs(r.obs["tip"] - ref.obs["tip"]).max()
    assert err <= 0.03 * np.abs(ref.obs["tip"]).max(), err


def test_continuation_and_restart(relaxed):
    """Advance to an output with a later hard stop, then to it: the same steps and end state
    as one advance; a caller's change of state restarts (new Jacobian)."""
    t_out, t1 = 5e-4, 9e-4
    integ = REGISTRY["rosw"]
    sc = scene(rtol=1e-4, atol=1e-5)
    a = Problem(sc)
    a.X[:], a.D[:] = relaxed
    a.sync(T0)
    sa = Stats()
    assert integ.advance(a, T0, t_out, sa, t_hard=t1) == (t_out, 0)
    assert a.integrator_state.t > t_out
    a.sync(t_out)
    assert integ.advance(a, t_out, t1, sa) == (t1, 0)
    b, sb = advance_from(relaxed, sc, T0, t1)
    assert sa.steps == sb.steps and sa.rhs_evals == sb.rhs_evals
    np.testing.assert_allclose(a.X, b.X, rtol=0, atol=1e-13)
    c = Problem(sc)
    c.X[:], c.D[:] = relaxed
    c.sync(T0)
    sc_ = Stats()
    integ.advance(c, T0, t_out, sc_, t_hard=t1)
    c.X[1:] = relaxed[0][1:]
    c.D[1:] = relaxed[1][1:]
    assert integ.advance(c, t_out, t1, sc_) == (t1, 0)
    assert sc_.jac_builds >= 2
    assert np.abs(c.X - b.X).max() > 1e-6


def test_reach():
    """max_points is what solver.reach allows: its dense arrays fit, one more point's not."""
    from solver.reach import dense_jacobian_bytes, memory_budget

    M = rw.max_points()
    assert dense_jacobian_bytes(M) <= memory_budget() < dense_jacobian_bytes(M + 1)
