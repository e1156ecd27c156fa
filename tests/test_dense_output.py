"""Dense output of rkc2: steps pass output times, the state there is interpolated (issue 3).

Small rods (ds = 0.125 um, 13 points) and 2 ms runs; see solver.integrators.rkc
for the interpolant (cubic Hermite in the step's chart).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver.config import scene_from_dict
from solver.integrators import REGISTRY, Stats
from solver.run import Problem, simulate


def small(out=1e-4, t_end=2e-3, markers=False, **time_kw):
    d = {
        "rod": {"ds": 0.125, "filament_length": 1.5},
        "initial": {"tilt_curvature": 0.2},
        "motor": {"frequency": 1500.0},
        "time": {"t_end": t_end, "output_interval": out, "dt": 1e-7, "integrator": "rkc2",
                 **time_kw},
    }
    if markers:
        d["markers"] = {"positions": [[0.3, 0.0, 0.5], [0.0, 0.4, 1.0]]}
    return scene_from_dict(d)


def test_outputs_do_not_change_the_steps():
    """Outputs every 1e-4 s and every 1e-3 s: the same steps, the same states at 1 and 2 ms."""
    fine = simulate(small(1e-4, rtol=1e-3, atol=1e-4))
    coarse = simulate(small(1e-3, rtol=1e-3, atol=1e-4))
    assert fine.status == coarse.status == "ok"
    assert len(fine.time) == 21 and len(coarse.time) == 3
    assert fine.stats.rhs_evals == coarse.stats.rhs_evals
    assert fine.stats.steps == coarse.stats.steps
    np.testing.assert_allclose(fine.time[::10], coarse.time, rtol=0, atol=1e-15)
    for k in ("tip", "axis_angle", "elastic_energy"):
        np.testing.assert_allclose(fine.obs[k][::10], coarse.obs[k], rtol=1e-12, atol=1e-12)
    assert np.all(fine.obs["ortho_error"] < 1e-13)


def test_dense_outputs_meet_the_tolerance_at_fewer_rhs_than_cutting():
    """Every output (most of them interpolated) within the tolerance of a tight reference;
    cutting the steps at the outputs costs more and is not more accurate."""
    ref = simulate(small(rtol=1e-9, atol=1e-10, markers=True, dense_output=False))
    tol = 3e-3
    dense = simulate(small(rtol=tol, atol=tol / 10, markers=True))
    cut = simulate(small(rtol=tol, atol=tol / 10, markers=True, dense_output=False))
    assert ref.status == dense.status == cut.status == "ok"
    scale = tol / 10 + tol * np.abs(ref.obs["tip"]).max()
    e_dense = np.abs(dense.obs["tip"] - ref.obs["tip"]).max()
    e_cut = np.abs(cut.obs["tip"] - ref.obs["tip"]).max()
    assert e_dense <= 3.0 * scale, (e_dense, scale)
    assert e_dense <= 2.0 * e_cut, (e_dense, e_cut)
    # the markers are interpolated too
    moved = np.abs(ref.markers[-1] - ref.markers[0]).max()
    assert np.abs(dense.markers - ref.markers).max() < 0.05 * moved
    # far fewer steps than outputs would allow when cut
    assert dense.stats.steps < cut.stats.steps
    assert dense.stats.rhs_evals < cut.stats.rhs_evals


@pytest.fixture(scope="module")
def relaxed():
    prob = Problem(small(rtol=1e-9, atol=1e-10))
    t, status = REGISTRY["rkc2"].advance(prob, 0.0, 4e-4, Stats())
    assert status == 0
    return prob.X.copy(), prob.D.copy()


def _from(state, scene, t0):
    prob = Problem(scene)
    prob.X[:], prob.D[:] = state
    prob.sync(t0)
    return prob


def test_interpolant_local_order(relaxed):
    """One step of size h, output at its middle: error against a tight reference falls
    like the step's local error, h^3 (the Hermite remainder is h^4)."""
    t0 = 4e-4
    integ = REGISTRY["rkc2"]
    errs = []
    for h in (8e-5, 4e-5, 2e-5):
        ref = _from(relaxed, small(rtol=1e-11, atol=1e-12), t0)
        assert integ.advance(ref, t0, t0 + 0.5 * h, Stats())[1] == 0
        prob = _from(relaxed, small(dt=h, dt_max=h, rtol=1e6, atol=1e6), t0)
        st = Stats()
        t, status = integ.advance(prob, t0, t0 + 0.5 * h, st, t_hard=t0 + h)
        assert status == 0 and t == t0 + 0.5 * h
        assert st.steps == 1 and prob.integrator_state.t == t0 + h  # the step passed the output
        errs.append(max(np.abs(prob.X - ref.X).max(), np.abs(prob.D - ref.D).max()))
        ortho = np.abs(np.einsum("kij,klj->kil", prob.D, prob.D) - np.eye(3)).max()
        assert ortho < 1e-13
    rates = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert all(r > 2.6 for r in rates), (errs, rates)


def test_continuation_is_seamless(relaxed):
    """advance to an output with a later hard stop, then on to it: the same steps and the
    same end state as one advance to the hard stop; a caller's change of state restarts."""
    t0, t_out, t1 = 4e-4, 5e-4, 9e-4
    integ = REGISTRY["rkc2"]
    sc = small(rtol=1e-4, atol=1e-5)
    a = _from(relaxed, sc, t0)
    sa = Stats()
    assert integ.advance(a, t0, t_out, sa, t_hard=t1) == (t_out, 0)
    assert a.integrator_state.t > t_out
    a.sync(t_out)
    assert integ.advance(a, t_out, t1, sa) == (t1, 0)
    b = _from(relaxed, sc, t0)
    sb = Stats()
    assert integ.advance(b, t0, t1, sb) == (t1, 0)
    assert sa.steps == sb.steps and sa.rhs_evals == sb.rhs_evals
    # (equal to round-off: the motor angle is taken from the call's t0)
    np.testing.assert_allclose(a.X, b.X, rtol=0, atol=1e-13)
    np.testing.assert_allclose(a.D, b.D, rtol=0, atol=1e-13)
    # a changed state is taken as the new start (the integrator's own state is dropped)
    c = _from(relaxed, sc, t0)
    integ.advance(c, t0, t_out, Stats(), t_hard=t1)
    c.X[1:] = relaxed[0][1:]
    c.D[1:] = relaxed[1][1:]
    assert integ.advance(c, t_out, t1, Stats()) == (t1, 0)
    assert c.integrator_state.t == t1
    assert np.abs(c.X - b.X).max() > 1e-6  # it started from the old state at a later time
