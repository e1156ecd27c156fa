"""Relative equilibria in the motor's frame and their spectra (solver.bifurcation)."""

import numpy as np
import pytest

from solver.bifurcation.frame import MotorFrame, chart_difference, from_lab, to_lab
from solver.bifurcation.spectrum import of_steady, spectrum
from solver.bifurcation.steady import (
    TOL_U,
    TOL_W,
    SteadyStateError,
    continuation,
    newton_step,
    steady_state,
)
from solver.integrators import REGISTRY, Stats
from solver.run import Problem
from tests.scenes import make_scene

SOFT = {"moduli": {"a": 0.005}}  # a soft coarse rod: its Hopf point is near 730 Hz


def _scene(freq, **kw):
    sec = dict(SOFT, motor={"frequency": freq})
    sec.update(kw)
    return make_scene(**sec)


@pytest.fixture(scope="module")
def steady500():
    return steady_state(_scene(500.0))


def test_residual_below_tolerance(steady500):
    ss = steady500
    assert ss.residual_u <= TOL_U and ss.residual_w <= TOL_W
    # recomputed independently of the Newton loop
    mf = MotorFrame(ss.scene)
    ru, rw = mf.rms(mf.residual(ss.X, ss.D))
    assert ru <= TOL_U and rw <= TOL_W
    # and it is a real solution, not the start: the helix itself is far from steady
    X0, D0 = mf.initial_state()
    assert mf.rms(mf.residual(X0, D0))[0] > 1e6 * TOL_U


def test_newton_converges_quadratically(steady500):
    """Plain Newton steps square the error (the Jacobian is exact).

    Started from the steady state at 510 Hz, a smooth perturbation: a random one of the
    positions excites the stiff stretch/shear modes (rates ~1e7 1/s against ~1e2 for the
    shape), whose nonlinearity leaves Newton a basin of only ~1e-6 um there.
    """
    ss = steady500
    mf = MotorFrame(ss.scene)
    Xr, Dr = ss.X, ss.D
    for _ in range(2):  # the reference to round-off (converged only to TOL_U)
        Xr, Dr, _, _ = newton_step(mf, Xr, Dr)
    near = steady_state(_scene(510.0), (ss.X, ss.D))
    X, D = near.X, near.D
    errs = [np.linalg.norm(chart_difference(X, D, Xr, Dr))]
    for _ in range(3):
        X, D, G, G0 = newton_step(mf, X, D)
        errs.append(np.linalg.norm(chart_difference(X, D, Xr, Dr)))
    e0, e1, e2, e3 = errs
    assert e0 > 1e-3  # a real perturbation (um, rad)
    assert e1 < 0.1 * e0 and e2 < 0.1 * e1
    # quadratic in the last step: e3 ~ e2^2 (um^-1 scale ~1), far below a linear rate's 0.1 e2
    assert e3 < 10.0 * e2 ** 2 + 1e-12 and e3 < 1e-4 * e2


def test_steady_state_turns_rigidly_in_the_lab(steady500):
    """A run started from the relative equilibrium stays on it in the motor's frame."""
    ss = steady500
    sc = _scene(500.0, time={"integrator": "rkc2", "rtol": 1e-4, "atol": 1e-9})
    prob = Problem(sc)
    prob.X[:], prob.D[:] = ss.X, ss.D
    prob.sync(0.0)
    t1 = 1.3e-3  # most of a motor turn
    REGISTRY["rkc2"].advance(prob, 0.0, t1, Stats())
    Xm, Dm = from_lab(prob.X, prob.D, t1, 500.0)
    assert np.abs(Xm - ss.X).max() < 1e-5  # um; the lab displacement is ~0.1 um
    assert np.abs(prob.X - ss.X).max() > 1e-2
    Xl, Dl = to_lab(Xm, Dm, t1, 500.0)
    np.testing.assert_allclose(Xl, prob.X, atol=1e-12)


def test_motor_at_rest_helix_is_steady_and_stable():
    ss = steady_state(_scene(0.0))
    assert ss.iterations == 0
    assert ss.residual_u <= TOL_U and ss.residual_w <= TOL_W
    X0, D0 = MotorFrame(ss.scene).initial_state()
    np.testing.assert_array_equal(ss.X, X0)
    sp = spectrum(ss.jacobian, 0.0, k=5, method="dense")
    assert sp.growth_rate.max() < 0.0


def test_dense_and_shift_invert_agree(steady500):
    d = of_steady(steady500, k=6, method="dense")
    s = of_steady(steady500, k=6, method="shift-invert")
    assert d.method.startswith("dense") and s.method.startswith("shift-invert")
    # the three rightmost (a conjugate pair counted once), as (Re, |Im|)
    def key(sp):
        v = sorted({(round(e.real, 6), round(abs(e.imag), 6)) for e in sp.eigenvalues},
                   key=lambda t: -t[0])
        return np.array(v[:3])

    np.testing.assert_allclose(key(s), key(d), rtol=1e-8, atol=1e-6)
    # a complex pair leads, stable at 500 Hz, turning back at nearly the motor's rate
    i = d.leading_complex()
    assert i in (0, 1) and d.growth_rate[0] < 0.0
    assert 0.0 < d.precession_frequency[i] < 0.2 * 500.0
    # the mode shape is an eigenvector
    q = d.modes[i].reshape(-1)
    np.testing.assert_allclose(steady500.jacobian @ q, d.eigenvalues[i] * q,
                               atol=1e-8 * np.abs(d.eigenvalues[i]))


def test_continuation_uses_the_secant_predictor():
    br = continuation(_scene(400.0), "motor.frequency", [400.0, 420.0, 440.0, 460.0])
    assert [s.omega_hz for s in br] == [400.0, 420.0, 440.0, 460.0]
    assert all(s.residual_u <= TOL_U for s in br)
    assert br[0].iterations > 5  # from the helix
    assert max(s.iterations for s in br[2:]) <= 3  # from the secant prediction


def test_start_from_a_short_run_reaches_the_same_state(steady500):
    sc = _scene(500.0, time={"integrator": "rkc2", "rtol": 1e-2})
    ss = steady_state(sc, "run", run_time=2e-3)
    assert np.abs(ss.X - steady500.X).max() < 1e-7


def test_no_convergence_raises_with_the_residual():
    with pytest.raises(SteadyStateError) as err:
        steady_state(_scene(500.0), "helix", max_iter=2)
    assert err.value.residual_u > TOL_U and err.value.iterations == 2
    assert "um/s" in str(err.value)


# ---- the starts (issue 29 item 6) ------------------------------------------------------------

ROOT = __import__("pathlib").Path(__file__).resolve().parent.parent
# the whirling scene at twice its ds with eps held at its own 5 x 0.03125 um (same physics)
WHIRL_COARSE = ["rod.ds=0.0625", "fluid.eps=0.15625"]


def _whirling(sets, tilt):
    from solver.bifurcation.frame import with_value
    from solver.config import load_scene

    sc = load_scene(ROOT / "sweeps/scenes/whirling.toml", sets)
    return with_value(sc, "initial.tilt_curvature", tilt)


def test_tilted_whirling_scene_has_the_untilted_steady_state():
    """The relative equilibrium does not depend on the initial tilt: the tilted scene's
    "auto" start, its own tilted helix, and a run that lets the tilt decay physically (rkc2,
    then Newton) all reach the untilted scene's state; the tilted helix is a different start
    (the tilt of c = 0.1 1/um moves the tip by ~1 um)."""
    tilted, flat = _whirling(WHIRL_COARSE, 0.1), _whirling(WHIRL_COARSE, 0.0)
    assert tilted.initial.tilt_curvature == 0.1
    ref = steady_state(flat, "helix")
    X0t = MotorFrame(tilted).initial_state()[0]
    assert np.abs(X0t - MotorFrame(flat).initial_state()[0]).max() > 0.5  # um
    auto = steady_state(tilted)
    assert auto.start == "untilted"
    for ss in (auto, steady_state(tilted, "helix"), steady_state(tilted, "run", run_time=0.01)):
        assert ss.residual_u <= TOL_U and ss.residual_w <= TOL_W
        assert np.abs(ss.X - ref.X).max() < 1e-7  # um, of a state ~4.5 um long
    assert ref.scene.initial.tilt_curvature == 0.0 and auto.scene is tilted


def test_auto_start_converges_where_the_tilted_helix_stalls():
    """Table I (a = 0.05) tilted at its own resolution, 1500 Hz: from the tilted helix
    pseudo-time is pinned at tau ~ 3e-6 s (rms 3e3 um/s after 60 iterations, measured); the
    auto start converges from the untilted helix to the state a run from the tilted helix
    (rkc2 0.03 s, then Newton) reaches."""
    from solver.config import load_scene

    sc = load_scene(ROOT / "sweeps/scenes/table1.toml", [])
    assert sc.initial.tilt_curvature == 0.1 and sc.time.integrator == "euler"
    auto = steady_state(sc, keep_jacobian=False)
    assert auto.start == "untilted" and auto.residual_u <= TOL_U
    run = steady_state(sc, "run", keep_jacobian=False)
    assert run.start == "run"
    assert np.abs(run.X - auto.X).max() < 1e-7


def test_run_start_replaces_euler_by_rkc2():
    from solver.bifurcation.steady import RUN_RTOL, fast_run_scene

    sc = _scene(500.0, time={"integrator": "euler"})
    fast = fast_run_scene(sc, 0.01)
    assert fast.time.integrator == "rkc2" and fast.time.rtol == RUN_RTOL
    assert fast.time.t_end == 0.01 and fast.output.full
    keep = fast_run_scene(_scene(500.0, time={"integrator": "rosw"}), 0.01)
    assert keep.time.integrator == "rosw"


def test_ramp_from_rest_reaches_the_helix_start_state(steady500):
    from solver.bifurcation.steady import ramp

    tilted = _scene(500.0, initial={"tilt_curvature": 0.1})
    ss = ramp(tilted)  # from the untilted helix at rest: the tilt plays no part
    assert ss.residual_u <= TOL_U and ss.residual_w <= TOL_W
    assert np.abs(ss.X - steady500.X).max() < 1e-7
    assert ss.iterations > steady500.iterations / 4  # it counts every step of the ramp


def test_auto_start_with_a_hook_ramps_first():
    hooked = _scene(300.0, rod={"hook_length": 0.125},
                    moduli={"a": 0.005, "hook_a_loaded": 2e-4, "hook_a_relaxed": 2e-4})
    ss = steady_state(hooked)
    assert ss.start == "ramp" and ss.residual_u <= TOL_U
    assert np.abs(ss.X - steady_state(hooked, "untilted").X).max() < 1e-7


def test_no_start_converges_is_one_error_naming_each():
    with pytest.raises(SteadyStateError) as err:
        # a tolerance below round-off: no start can meet it
        steady_state(_scene(500.0), max_iter=3, run_time=1e-4, tol_u=1e-30, tol_w=1e-30)
    msg = str(err.value)
    assert "\n" not in msg
    for name in ("untilted", "ramp", "run"):
        assert f"{name}: " in msg


def test_cli_start_names_are_the_solvers():
    """pipeline/cli/bifurcation.py copies STARTS (importing steady would load the solver)."""
    from pipeline.cli.bifurcation import STARTS as CLI_STARTS
    from solver.bifurcation.steady import STARTS

    assert CLI_STARTS == STARTS


def test_schedule_entry_is_the_phase_in_force():
    from solver.bifurcation.steady import schedule_entry
    from solver.config import load_scene

    sc = load_scene(ROOT / "sweeps/scenes/vibrio.toml", [])
    assert len(sc.motor.schedule) == 2
    first, later = schedule_entry(sc), schedule_entry(sc, 0.031)
    assert first.motor.schedule == [{"start": 0.0, "frequency": 570.0, "hook": "relaxed"}]
    assert later.motor.schedule == [{"start": 0.0, "frequency": 570.0, "hook": "loaded"}]
    assert schedule_entry(first) is first
