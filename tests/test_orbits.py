"""Periodic orbits from the Hopf point (solver.bifurcation.orbits, .continuation; issue 12).

On sweeps/scenes/branch_coarse.toml (49 points, omega_HB = 1016.75 Hz, subcritical): the
motor-frame flow map's order, the sqrt law of the branch near HB on the side that the first
Lyapunov coefficient predicts, the residuals, a resumed continuation with Floquet
multipliers, and the one-line bad start of `whirl branch`.
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from pipeline import api
from solver.bifurcation.continuation import BranchError, fit_sqrt, hopf_start
from solver.bifurcation.orbits import MotorFlow

SCENE = "sweeps/scenes/branch_coarse.toml"
STEPS = 128  # flow steps per period (the Hopf offset of the flow map ~0.05 Hz here)


@pytest.fixture(scope="module")
def start():
    sc = api.scene(SCENE)
    return hopf_start(sc, guess=1000.0)


def test_flow_map_order_and_steady_state(start):
    """Phi_T leaves the steady state in place; the mode's multiplier converges at order 3."""
    mf = MotorFlow(start.scene, value=start.p_hb)
    X, D = start.X, start.D
    X1, D1, _ = mf.flow(X, D, start.T0, 32)
    assert np.abs(mf.chart(X, D, X1, D1)).max() < 1e-9
    errs = []
    h = 1e-6
    for n in (32, 64):
        Xp, Dp = mf.state(X, D, h * start.e)
        Xq, Dq, _ = mf.flow(Xp, Dp, start.T0, n)
        y = mf.chart(X, D, Xq, Dq) / h
        # at HB the critical mode returns to itself after one period: |Phi'(e) - e| -> 0
        errs.append(np.linalg.norm(y - start.e))
    # order 3 halves the step to 1/8 of the error: measured 1.22e-3 -> 1.54e-4, ratio 7.94
    # (order 2.99); a ratio >= 7 asks for order >= 2.8 (the earlier 5 let order 2.3 pass)
    assert errs[0] / errs[1] >= 7.0, errs


def test_corotated_frozen_jacobian(start):
    """A Jacobian frozen for 8 steps and turned with the triads is as good as a fresh one.

    From the steady state plus the critical mode (chart amplitude 1: the triads swing by
    tenths of a radian per period), one period at 64 steps against 512 steps with a fresh
    Jacobian every step. Measured: 1.8e-5 turned, 1.1e-4 not, 2.2e-5 fresh at every step.
    """
    errs = {}
    ref = None
    for steps, refresh, corot in ((512, 1, False), (64, 1, False), (64, 8, False), (64, 8, True)):
        mf = MotorFlow(start.scene, value=start.p_hb, steps=steps, refresh=refresh, corot=corot)
        Xp, Dp = mf.state(start.X, start.D, 1.0 * start.e)
        Xq, Dq, _ = mf.flow(Xp, Dp, start.T0, steps)
        y = mf.chart(start.X, start.D, Xq, Dq)
        if ref is None:
            ref = y
            continue
        errs[(refresh, corot)] = float(np.sqrt(np.mean((y - ref) ** 2)))
    assert errs[(8, True)] < errs[(8, False)] / 3.0
    assert errs[(8, True)] < 1.5 * errs[(1, False)]


def test_sqrt_law_resume_and_floquet(start, tmp_path):
    """Amplitude ~ sqrt(|p - p0|) on the side of l1; residuals; resume; Floquet."""
    from pipeline.studies.branch import run_branch

    assert start.criticality == "subcritical" and start.lyapunov > 0
    # HB against an independent eigenvalue computation (not a number copied from the code's
    # output): fresh steady states and dense spectra 1e-4 below and above it
    from solver.bifurcation.spectrum import spectrum
    from solver.bifurcation.steady import steady_state

    for f, sign in ((1 - 1e-4, -1.0), (1 + 1e-4, 1.0)):
        ss = steady_state(api.scene(start.scene, {"motor.frequency": f * start.p_hb}),
                          start="helix")
        spec = spectrum(ss.jacobian, ss.omega_hz, k=6, method="dense")
        assert np.sign(spec.eigenvalues[spec.leading_complex()].real) == sign
    out = tmp_path / "b.nc"
    logs = []
    _, br = run_branch(start.scene, start=start, out=out, steps=STEPS, max_orbits=3,
                       with_floquet=False, eps_start=(0.3, 0.5, 0.7), log=logs.append)
    assert len(br.orbits) == 3
    assert max(o.residual for o in br.orbits) < 1e-9
    fit = fit_sqrt(br.orbits, start.p_hb)
    # subcritical with d Re lambda / d omega > 0: the branch lies below HB (b < 0)
    assert start.growth_slope > 0 and fit["b"] < 0
    assert abs(fit["m"] - 0.5) < 0.05
    # the flow map's own Hopf point, fitted from the orbits, lies above omega_HB by the map's
    # O(h^3) error (measured 0.0465 Hz at 128 steps, 0.006 at 256)
    assert 0.0 < fit["offset"] < 0.1
    assert all(o.value < fit["p0"] for o in br.orbits)
    # resume: the three stored orbits are reused, one more by pseudo-arclength
    logs.clear()
    _, br2 = run_branch(start.scene, start=start, out=out, steps=STEPS, max_orbits=4,
                        with_floquet=True, nev=4, eps_start=(0.3, 0.5, 0.7), log=logs.append)
    assert any("resuming after 3 stored orbits" in s for s in logs)
    assert len(br2.orbits) == 4 and br2.orbits[-1].value < br2.orbits[-2].value
    o = br2.orbits[-1]
    # The non-trivial multiplier against the normal form, not the code's own construction:
    # on r' = r (mu(p) + l1 r^2) the orbit at r^2 = -mu/l1 has the radial rate -2 mu, so
    # |m| = exp(-2 Re lambda(p) T) with Re lambda(p) = slope (p - p0), p0 the flow map's own
    # HB: predicted 1.000222 on this orbit, 0.2 Hz below HB; measured 1.000211 with the
    # Floquet products of 9b3259a's parent and 1.000215 with the fresh-factor ones (3 % low;
    # 1.000211 when all four orbits get multipliers, each Arnoldi run started from the
    # previous orbit's vectors): the products' error floor is ~1e-5 (the trivial multiplier
    # comes out 1.0000066), so rel 0.25 (the multipliers of half a period, sqrt(m), give
    # 0.69e-4: 69 % low). An earlier "1.000138" did not reproduce, neither here nor at 80f47b0
    big = max(abs(m) for i, m in enumerate(o.multipliers) if i != o.trivial)
    predicted = np.exp(-2.0 * start.growth_slope * (o.value - fit["p0"]) * o.T)
    assert predicted > 1.0 and (big - 1.0) == pytest.approx(predicted - 1.0, rel=0.25)
    # unstable by |m| > 1, but by less than the multipliers' error floor (1e-3), so the code
    # must call it undetermined, not unstable
    assert big - 1.0 < 1e-3 and o.stable == "undetermined"
    # the trivial multiplier's direction, checked by the flow itself: the orbit started a
    # quarter period later (32 of the 128 steps) closes again after one period
    mf = MotorFlow(start.scene, value=o.value, steps=STEPS)
    Xa, Da, _ = mf.flow(o.X, o.D, o.T / 4, STEPS // 4)
    Xb, Db, _ = mf.flow(Xa, Da, o.T, STEPS)
    assert np.sqrt(np.mean(mf.chart(Xa, Da, Xb, Db) ** 2)) < 1e-6
    with xr.open_dataset(out) as ds:
        assert ds.sizes["orbit"] == 4
        for name, var in ds.variables.items():
            assert "units" in var.attrs and "long_name" in var.attrs, name
        assert ds.attrs["criticality"] == "subcritical"


def test_bad_start_is_one_line(start, capsys, tmp_path):
    """No Hopf point in the range: BranchError, and `whirl branch` prints one line, exit 2."""
    from pipeline.cli.main import main

    with pytest.raises(BranchError, match="no Hopf point"):
        hopf_start(start.scene, lo=100.0, hi=200.0)
    rc = main(["branch", SCENE, "--range", "100", "200", "--out", str(tmp_path / "x.nc")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert err[-1].startswith("whirl: error: no Hopf point in [100, 200]")
    assert not (tmp_path / "x.nc").exists()


def test_resume_continues_in_the_stored_chart(start, tmp_path, monkeypatch):
    """A branch resumed after a chart re-base computes the orbit the uninterrupted run
    computes: the chart it had reached is restored from the cube (X_chart), not re-based on
    the last stored orbit (a different chart changes the secant and the corrector, so the
    next orbit lands elsewhere on the branch)."""
    from pipeline.studies.branch import run_branch
    from solver.bifurcation import continuation

    # re-base early. Largest rotations of orbits 0-5 about HB's state (measured): 0.035,
    # 0.059, 0.105, 0.175, 0.279, 0.433 rad; of orbit 3 about orbit 2: 0.070. So the whole
    # run re-bases on orbit 2 and keeps that chart for orbit 3; resumed after 4 orbits, the
    # old rule re-based on orbit 3 instead (0.175 about HB's state)
    monkeypatch.setattr(continuation, "REBASE_PHI", 0.1)
    kw = dict(start=start, steps=STEPS, with_floquet=False, eps_start=(0.3, 0.5),
              log=lambda s: None)
    _, whole = run_branch(start.scene, out=tmp_path / "whole.nc", max_orbits=5, **kw)
    assert whole.rebases >= 1
    part = tmp_path / "part.nc"
    _, first = run_branch(start.scene, out=part, max_orbits=4, **kw)
    with xr.open_dataset(part) as ds:
        assert np.abs(ds["X_chart"].values - first.ref[0]).max() == 0.0
    _, resumed = run_branch(start.scene, out=part, max_orbits=5, **kw)
    assert len(resumed.orbits) == 5
    a, b = whole.orbits[-1], resumed.orbits[-1]
    assert b.value == pytest.approx(a.value, rel=1e-12)
    assert b.T == pytest.approx(a.T, rel=1e-12)
    assert np.abs(b.X - a.X).max() < 1e-10


def _bent_rod(theta, ds):
    """A discrete rod bent about its first director: neighbouring triads turn by theta[k]
    about d1, each chord along its half-point triad's d3 (so gamma = (0, 0, 1) exactly)."""
    M = len(theta) + 1
    phi = np.concatenate([[0.0], np.cumsum(theta)])
    D = np.zeros((M, 3, 3))
    for k, f in enumerate(phi):  # rows: the directors R_x(phi) e_i
        c, s = np.cos(f), np.sin(f)
        D[k] = [[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]]
    half = phi[:-1] + 0.5 * np.asarray(theta)
    X = np.zeros((M, 3))
    X[1:, 1] = np.cumsum(-ds * np.sin(half))
    X[1:, 2] = np.cumsum(ds * np.cos(half))
    return X, D


def test_strain_extremes_of_a_bent_and_stretched_rod():
    """bend_max is the per-segment turn 2 sin(theta/2) less the intrinsic Omega ds, at the
    half point where it is largest; shear_max is a stretched segment's strain. theta up to
    0.9 rad, where 2 sin(theta/2) = 0.8709 and theta itself differ by 0.03; the intrinsic
    curvature (a 0.4 rad turn per segment about d1, Omega ds = 2 sin 0.2) is subtracted, so
    a bend read without Omega comes out 0.40 too large."""
    from types import SimpleNamespace

    from solver.bifurcation.orbits import strain_extremes

    ds, n = 0.05, 12
    theta = np.linspace(0.45, 0.2, n)
    theta[7] = 0.9  # the largest turn, at half point 7
    X, D = _bent_rod(theta, ds)
    body = SimpleNamespace(Omega=np.tile([2 * np.sin(0.2) / ds, 0.0, 0.0], (n, 1)),
                           gam0=np.tile([0.0, 0.0, 1.0], (n, 1)))
    straight = _bent_rod(np.full(n, 0.4), ds)  # the reference itself: no strain at all
    r = strain_extremes(body, ds, [straight, (X, D)])
    assert r["bend_max"] == pytest.approx(2 * np.sin(0.45) - 2 * np.sin(0.2), abs=1e-12)
    assert r["bend_max_s"] == pytest.approx(7.5 * ds)
    assert r["shear_max"] < 1e-12
    assert strain_extremes(body, ds, [straight])["bend_max"] < 1e-12
    Xs = X.copy()
    Xs[4:] += 0.03 * ds * (X[4] - X[3]) / np.linalg.norm(X[4] - X[3])  # chord 3 stretched 3 %
    r = strain_extremes(body, ds, [(Xs, D)])
    assert r["shear_max"] == pytest.approx(0.03, abs=1e-12)
    assert r["shear_max_s"] == pytest.approx(3.5 * ds)
