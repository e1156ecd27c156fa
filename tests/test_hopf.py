"""The Hopf point of the twirling state (solver.bifurcation.hopf) on a soft coarse rod.

The scene: tests.scenes' 49-point rod (L = 3 um) with a = 0.005 g um^3/s^2, whose
twirling state loses stability near 730 Hz.
"""

import math

import numpy as np
import pytest

from solver.bifurcation.frame import MotorFrame
from solver.bifurcation.hopf import growth_rate, hopf_point, kuznetsov_l1
from solver.bifurcation.perturb import perturbed_run
from solver.bifurcation.spectrum import nearest
from solver.bifurcation.steady import TOL_U, TOL_W
from tests.scenes import make_scene

A_SOFT = 0.005


def _scene(freq, **kw):
    sec = {"moduli": {"a": A_SOFT}, "motor": {"frequency": freq}}
    sec.update(kw)
    return make_scene(**sec)


@pytest.fixture(scope="module")
def hp():
    return hopf_point(_scene(700.0), lyapunov_steps=(4e-2, 1e-2, 5e-3))


def _rightmost_pair(freq):
    """The rightmost complex eigenvalue (Im > 0) of the steady state at freq, computed
    afresh: Newton from the helix and the dense spectrum, not the Hopf search's tracker."""
    from solver.bifurcation.spectrum import spectrum
    from solver.bifurcation.steady import steady_state

    ss = steady_state(_scene(float(freq)), start="helix")
    spec = spectrum(ss.jacobian, ss.omega_hz, k=8, method="dense")
    i = spec.leading_complex()
    return spec.eigenvalues[i], spec.precession_frequency[i]


def test_hopf_point(hp):
    """The figures against an independent eigenvalue computation (not the relations the
    constructor sets): at omega_HB the rightmost pair of a fresh dense spectrum has Re ~ 0,
    Im = the crossing frequency and the lab frequency omega - Im/(2 pi) = the precession; at
    0.995 and 1.005 omega_HB its growth rate has the signs and sizes the slope predicts;
    the criticality is the coarse rod's measured one (l1 > 0 at every difference step; its
    branch of orbits leaves below HB, tests/test_orbits.py)."""
    assert hp.param == "motor.frequency"
    assert hp.residual <= TOL_U and hp.residual_w <= TOL_W
    assert hp.rightmost  # the tracked pair is the rightmost of the full spectrum there
    assert hp.growth_slope > 0.0  # destabilised by the motor
    lam, lab = _rightmost_pair(hp.omega_hb)
    # Re lambda at the crossing within what the tolerance on omega allows (1e-5 relative)
    assert abs(lam.real) <= hp.growth_slope * 1e-5 * hp.omega_hb
    assert hp.crossing_frequency == pytest.approx(lam.imag, rel=1e-6)
    assert hp.precession_frequency == pytest.approx(lab, rel=1e-6)
    assert 0.0 < hp.precession_frequency < 0.2 * hp.omega_hb
    for f in (0.995, 1.005):
        lam_f, _ = _rightmost_pair(f * hp.omega_hb)
        predicted = hp.growth_slope * (f - 1.0) * hp.omega_hb
        assert np.sign(lam_f.real) == np.sign(f - 1.0)
        assert lam_f.real == pytest.approx(predicted, rel=0.05)
    assert all(v > 0.0 for v in hp.lyapunov_steps.values())
    assert hp.criticality == "subcritical"
    d = hp.as_dict()
    for k in ("omega_hb", "crossing_frequency", "precession_frequency", "growth_slope",
              "lyapunov", "criticality", "residual", "newton_iterations", "wall_time_s"):
        assert k in d
    print(f"\nomega_HB = {hp.omega_hb:.6f} Hz, Im = {hp.crossing_frequency:.2f} rad/s, "
          f"precession {hp.precession_frequency:.3f} Hz, slope {hp.growth_slope:.4f} 1/(s Hz), "
          f"l1 = {hp.lyapunov:.4e} ({hp.criticality}), {hp.evaluations} evaluations, "
          f"{hp.newton_iterations} Newton iterations, {hp.wall_time_s:.2f} s")


def test_growth_rate_changes_sign_across_the_hopf_point(hp):
    below, _ = growth_rate(hp.steady.scene, "motor.frequency", 0.99 * hp.omega_hb, hp.steady)
    above, _ = growth_rate(hp.steady.scene, "motor.frequency", 1.01 * hp.omega_hb, hp.steady)
    assert below.real < 0.0 < above.real
    # and the slope predicts them
    for lam, f in ((below, 0.99), (above, 1.01)):
        assert lam.real == pytest.approx(hp.growth_slope * (f - 1.0) * hp.omega_hb, rel=0.05)


def test_lyapunov_coefficient_converged_in_the_step(hp):
    """l1 is a small difference of large terms: its value must not depend on the step."""
    l1 = hp.lyapunov_steps
    assert set(l1) == {4e-2, 2e-2, 1e-2, 5e-3}
    vals = np.array([l1[h] for h in (2e-2, 1e-2, 5e-3)])
    assert np.ptp(vals) < 0.01 * np.abs(vals).max()
    assert np.all(np.sign(vals) == np.sign(hp.lyapunov))
    # the O(h^2) truncation shows at the largest step, and shrinks
    assert abs(l1[4e-2] - l1[5e-3]) > abs(l1[1e-2] - l1[5e-3])


def test_kuznetsov_formula_on_a_planar_system():
    """l1 of x' = -w y + f, y' = w x + g against Kuznetsov's closed form for this planar
    system (Kuznetsov 2004, eq. 3.23): l1 = [fxxx + fxyy + gxxy + gyyy] / (8 w)
    + [fxy (fxx + fyy) - gxy (gxx + gyy) - fxx gxx + fyy gyy] / (8 w^2), i.e. 2 a / w with
    Guckenheimer & Holmes' a. w = 3.7, so that 2/w is neither 1 nor a power of 2 (at w = 2
    l1 = a, and a lost factor 1/w would pass)."""
    w = 3.7
    rng = np.random.default_rng(0)
    fxx, fxy, fyy, gxx, gxy, gyy, fxxx, fxyy, gxxy, gyyy = rng.standard_normal(10)

    def G(v):
        x, y = v
        f = (0.5 * fxx * x * x + fxy * x * y + 0.5 * fyy * y * y + fxxx * x ** 3 / 6
             + 0.5 * fxyy * x * y * y)
        g = (0.5 * gxx * x * x + gxy * x * y + 0.5 * gyy * y * y + 0.5 * gxxy * x * x * y
             + gyyy * y ** 3 / 6)
        return np.array([-w * y + f, w * x + g])

    expected = ((fxxx + fxyy + gxxy + gyyy) / (8 * w)
                + (fxy * (fxx + fyy) - gxy * (gxx + gyy) - fxx * gxx + fyy * gyy) / (8 * w * w))
    l1 = kuznetsov_l1(G, np.array([[0.0, -w], [w, 0.0]]), 1j * w, steps=(1e-2,))
    assert l1[1e-2] == pytest.approx(expected, rel=1e-8)


def test_critical_eigenvalue_converged_in_the_jacobian_steps(hp):
    """The analytic/local Jacobian's critical eigenvalue: independent of its rotation step
    and equal to that of full central differences of the residual (two steps)."""
    ss = hp.steady
    mf = MotorFrame(ss.scene)
    lam0 = hp.eigenvalue
    lams = []
    for h_phi in (1e-4, 1e-5, 1e-6):
        ls, _ = nearest(mf.jacobian(ss.X, ss.D, h_phi=h_phi), lam0, k=1)
        lams.append(ls[0])
    assert max(abs(v - lams[1]) for v in lams) < 1e-3  # 1/s
    n = mf.size
    for h in (1e-6, 1e-7):
        Jfd = np.empty((n, n))
        e = np.zeros(n)
        for i in range(n):
            e[i] = h
            gp = mf.residual_chart(ss.X, ss.D, e)
            e[i] = -h
            Jfd[:, i] = (gp - mf.residual_chart(ss.X, ss.D, e)) / (2 * h)
            e[i] = 0.0
        ls, _ = nearest(Jfd, lam0, k=1)
        assert abs(ls[0] - lams[1]) < 2e-2  # 1/s: the pitfall was 1.4 1/s (forward differences)


def _motor_frame_run(hp, factor, amp, t_end, rtol):
    """Distance from the steady state in the motor's frame, sampled every 4 motor-frame periods."""
    f = factor * hp.omega_hb
    lam, ss = growth_rate(hp.steady.scene, "motor.frequency", f, hp.steady)
    run = perturbed_run(ss, lam, amp, t_end, "rkc2", rtol, atol=1e-7)
    return lam, run.times, run.distance, run.projection, f


@pytest.mark.parametrize("factor", [1.05, 0.95])
def test_time_domain_growth_matches_the_eigenvalue(hp, factor):
    """rkc2 from the steady state plus a small multiple of the leading mode: the distance
    from the steady state in the motor's frame grows (1.05 omega_HB) or decays (0.95) at
    Re lambda within 10 % over about three e-foldings."""
    amp = 1e-3 if factor > 1 else 1e-2  # um (max component); the decay starts higher
    lam, ts, dist, proj, f = _motor_frame_run(hp, factor, amp, 3.0 / abs(hp.growth_slope
                                                                      * 0.05 * hp.omega_hb),
                                              1e-3)
    assert (lam.real > 0) == (factor > 1)
    rate = np.polyfit(ts[1:], np.log(dist[1:]), 1)[0]
    assert rate == pytest.approx(lam.real, rel=0.10)
    assert abs(math.log(dist[-1] / dist[0])) > 2.0  # a few e-foldings
    # the mode's phase turns at Im lambda in the motor frame (the lab precession follows)
    ph = np.unwrap(np.angle(proj))
    # sampled every 4 periods of Im: the phase advances by a multiple of 2 pi plus a drift
    drift = np.polyfit(ts, ph, 1)[0]  # rad/s: measured minus predicted Im
    precession = f - abs(lam.imag) / (2 * math.pi)
    assert abs(drift) / (2 * math.pi) < 0.02 * precession
    print(f"\n{f:.2f} Hz: fitted {rate:.3f} 1/s, predicted {lam.real:.3f} 1/s "
          f"({rate / lam.real - 1:+.2%}); precession {f - abs(lam.imag) / (2 * math.pi):.3f} Hz")


def test_any_scene_key_is_a_parameter(hp):
    """The same Hopf point found in the bending modulus at the critical frequency."""
    sc = _scene(hp.omega_hb)
    ha = hopf_point(sc, key="moduli.a", guess=1.02 * A_SOFT, start=hp.steady)
    assert ha.param == "moduli.a"
    assert ha.growth_slope < 0.0  # a stiffer rod is more stable
    assert ha.omega_hb == pytest.approx(A_SOFT, rel=1e-4)
    assert ha.crossing_frequency == pytest.approx(hp.crossing_frequency, rel=1e-5)


def test_omega_hb_converged_under_ds_half():
    """omega_HB moves by < 1 % when ds is halved at a fixed regularisation eps.

    (eps = 0.15625 um: 2.5 ds on the 49-point rod, the default 5 ds on the 97-point one; at
    a fixed eps/ds the fluid model itself changes with ds, and eps = 10 ds leaves modes
    with rates ~1e-4 1/s that make the steady state nearly singular.)
    """
    out = []
    for ds in (0.0625, 0.03125):
        sc = _scene(2400.0, rod={"ds": ds, "filament_length": 3.0}, fluid={"eps": 0.15625})
        out.append(hopf_point(sc, rtol=1e-6))
    w1, w2 = out[0].omega_hb, out[1].omega_hb
    print(f"\nomega_HB = {w1:.3f} Hz (ds = 0.0625), {w2:.3f} Hz (ds = 0.03125): "
          f"{w2 / w1 - 1:+.3%}; n l1 = {out[0].lyapunov_per_point:.4g}, "
          f"{out[1].lyapunov_per_point:.4g}")
    assert abs(w2 / w1 - 1.0) < 0.01
    assert out[0].criticality == out[1].criticality
    # n l1 (the mode at unit rms per point) does not depend on the resolution
    assert out[1].lyapunov_per_point == pytest.approx(out[0].lyapunov_per_point, rel=0.05)
