"""Time integrators: order, error control, SO(3), switch times, divergence (issue 3).

Small rods (ds = 0.125 um, 13 points) and short times keep every test to a
few seconds; the work-precision report on the Table I scene is
`make report-accuracy`, not a test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver.config import scene_from_dict
from solver.integrators import REGISTRY, Stats, describe
from solver.run import Problem, simulate
from tests.scenes import check_switch_and_end_times


def small(integrator="rkc2", motor=True, t_end=2e-3, **time_kw):
    d = {
        "rod": {"ds": 0.125, "filament_length": 1.5},
        "initial": {"tilt_curvature": 0.2},
        "motor": {"frequency": 1500.0} if motor else {"enabled": False},
        "time": {"t_end": t_end, "output_interval": min(1e-3, t_end), "dt": 1e-7,
                 "integrator": integrator, **time_kw},
    }
    return scene_from_dict(d)


@pytest.fixture(scope="module")
def relaxed_state():
    """The small tilted rod after 4e-4 s (tight tolerance): its fast transients have decayed."""
    prob = Problem(small(rtol=1e-9, atol=1e-10))
    t, status = REGISTRY["rkc2"].advance(prob, 0.0, 4e-4, Stats())
    assert status == 0 and t == 4e-4
    return prob.X.copy(), prob.D.copy()


def advance_from(state, scene, t0, t1):
    prob = Problem(scene)
    prob.X[:], prob.D[:] = state
    prob.sync(t0)
    stats = Stats()
    t, status = REGISTRY[scene.time.integrator].advance(prob, t0, t1, stats)
    assert status == 0 and t == t1
    prob.sync(t1)
    return prob, stats


def test_listed_one_line_each():
    lines = describe()
    assert any(ln.startswith("rkc2") and "order 2" in ln and "adaptive" in ln for ln in lines)
    assert len(lines) == len(REGISTRY)


@pytest.mark.parametrize("name,order", [("rkc2", 2), ("euler", 1)])
def test_convergence_at_nominal_order(relaxed_state, name, order):
    """Fixed steps h, h/2, h/4 over 1 ms against a tight reference: error ~ h^order."""
    t0, t1 = 4e-4, 1.4e-3
    ref, _ = advance_from(relaxed_state, small(rtol=1e-10, atol=1e-11), t0, t1)
    errs = []
    hs = [1e-4, 5e-5, 2.5e-5] if name == "rkc2" else [8e-7, 4e-7, 2e-7]
    for h in hs:
        kw = dict(dt=h, dt_max=h, rtol=1e6, atol=1e6) if name == "rkc2" else dict(dt=h)
        prob, st = advance_from(relaxed_state, small(name, **kw), t0, t1)
        assert st.dt_max == pytest.approx(h, rel=1e-9) and st.dt_min == pytest.approx(h, rel=1e-9)
        e = max(np.abs(prob.X - ref.X).max(), np.abs(prob.D - ref.D).max())
        errs.append(e)
    rates = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    for r in rates:
        assert order - 0.25 < r < order + 0.35, (errs, rates)


def test_controller_meets_tolerance(relaxed_state):
    """Global error after 1 ms within a small factor of the tolerance, falling with it."""
    t0, t1 = 4e-4, 1.4e-3
    ref, _ = advance_from(relaxed_state, small(rtol=1e-10, atol=1e-11), t0, t1)
    errs = []
    for tol in (1e-3, 1e-4, 1e-5):
        prob, st = advance_from(relaxed_state, small(rtol=tol, atol=tol / 10), t0, t1)
        scale = tol / 10 + tol * np.abs(ref.X).max()
        e = np.abs(prob.X - ref.X).max()
        assert e <= 3.0 * scale, (tol, e, scale)
        assert st.error_estimate <= 1.0
        errs.append(e)
    assert errs[0] > errs[1] > errs[2]


def test_rkc_far_beyond_euler_limit_and_orthonormal():
    from solver.integrators.step_limit import estimate

    d = small(rtol=1e-3, atol=1e-4).to_dict()
    d["moduli"] = {"b": 20.0, "b3": 20.0}  # stiff: Euler needs dt < ~1e-7 s
    sc = scene_from_dict(d)
    dt_lim = estimate(sc).dt_euler
    r = simulate(sc)
    assert r.status == "ok"
    assert r.stats.dt_max > 20 * dt_lim
    assert r.stats.rhs_evals < 0.3 * sc.time.t_end / dt_lim
    assert np.all(r.obs["ortho_error"] < 1e-13)
    assert np.all(np.isfinite(r.obs["tip"]))


def test_switch_times_hit_exactly():
    """CW -> CCW switch at a time off the output grid: every advance ends on its t1."""
    d = {
        "rod": {"ds": 0.125, "filament_length": 1.5},
        "motor": {"schedule": [{"start": 0.0, "frequency": -1000.0},
                               {"start": 3.337e-4, "frequency": 1000.0}]},
        "time": {"t_end": 1e-3, "output_interval": 5e-4, "dt": 1e-7, "integrator": "rkc2",
                 "rtol": 1e-4, "atol": 1e-5},
    }
    sc = scene_from_dict(d)
    r = check_switch_and_end_times(sc, "rkc2")
    # the same run by the paper's scheme at a small step agrees
    e = simulate(scene_from_dict({**d, "time": {**d["time"], "integrator": "euler", "dt": 1e-7}}))
    assert np.abs(r.obs["tip"][-1] - e.obs["tip"][-1]).max() < 2e-3


def test_markers_ride_along():
    d = {
        "rod": {"ds": 0.125, "filament_length": 1.5},
        "markers": {"positions": [[0.3, 0.0, 0.5], [0.0, 0.4, 1.0]]},
        "time": {"t_end": 1e-3, "output_interval": 5e-4, "dt": 2e-7, "integrator": "rkc2",
                 "rtol": 1e-5, "atol": 1e-6},
    }
    r = simulate(scene_from_dict(d))
    e = simulate(scene_from_dict({**d, "time": {**d["time"], "integrator": "euler"}}))
    assert r.markers is not None and np.all(np.isfinite(r.markers))
    moved = np.abs(e.markers[-1] - e.markers[0]).max()
    assert moved > 1e-2
    assert np.abs(r.markers[-1] - e.markers[-1]).max() < 0.05 * moved


@pytest.mark.parametrize("name", ["euler", "rkc2"])
def test_diverging_case_is_labelled(name):
    """Euler above its limit (and rkc2 on an absurdly stiff rod) end as 'diverged', no NaN."""
    from solver.integrators.step_limit import estimate

    sc = small("euler")
    lim = estimate(sc).dt_euler
    if name == "euler":
        sc = small("euler", t_end=4e-4, dt=1.5 * lim)
    else:  # a blow-up that error control cannot avoid: a stretch bound of 1e-9
        d = {"rod": {"ds": 0.125, "filament_length": 1.5}, "initial": {"tilt_curvature": 0.2},
             "limits": {"strain_bound": 1e-9},
             "time": {"t_end": 4e-4, "output_interval": 2e-4, "integrator": "rkc2"}}
        sc = scene_from_dict(d)
    r = simulate(sc)
    assert r.status == "diverged" and "at t =" in r.reason
    for v in r.obs.values():
        assert np.all(np.isfinite(v))
    assert r.t_stop < sc.time.t_end


def test_report_tip_errors_sample_the_shared_outputs():
    """The work-precision report's two tip errors: at t_end, and the largest over the output
    times that the run shares with the reference (times it does not share are skipped)."""
    from types import SimpleNamespace

    from pipeline.reports.accuracy import _tip_errors

    t_ref = np.linspace(0.0, 1e-3, 11)
    tip_ref = np.zeros((11, 3))
    ref = SimpleNamespace(status="ok", time=t_ref, obs={"tip": tip_ref})
    t = np.linspace(0.0, 1e-3, 21)  # every other output is not the reference's
    tip = np.zeros((21, 3))
    tip[4, 0] = 0.3    # t = 2e-4, shared: the largest shared error
    tip[5, 1] = 9.0    # t = 2.5e-4, not shared: skipped
    tip[-1, 2] = -0.1  # t_end
    run = SimpleNamespace(status="ok", time=t, obs={"tip": tip})
    e_end, e_max = _tip_errors(run, ref, L=2.0)
    assert e_end == pytest.approx(0.05)
    assert e_max == pytest.approx(0.15)
    failed = SimpleNamespace(status="diverged", time=t, obs={"tip": tip})
    assert all(math.isnan(x) for x in _tip_errors(failed, ref, L=2.0))


def test_accuracy_report_keeps_first_step_reruns_apart():
    """The reruns of rosw's chosen runs from other first steps (accuracy.first_step_spread) are
    counted in their own summary and never chosen as a level's fastest run, however fast."""
    import math

    from pipeline.reports.accuracy import fastest, spread_summary

    def row(rtol, err, wall, level=math.nan, first=3e-8):
        return dict(ds=0.03125, integrator="rosw", tableau="ros34pw2", rtol=rtol, dt=math.nan,
                    first_step=first, reference=False, status="ok", err_tip=err,
                    output_interval=1e-3, wall_s=wall, spread_level=level)

    chosen = row(1e-3, 9e-4, 0.30)
    rows = [row(3e-4, 4e-4, 0.40), chosen,
            row(1e-3, 1.3e-3, 0.10, 1e-3, 2e-8), row(1e-3, 8e-4, 0.05, 1e-3, 4e-8),
            row(1e-3, 1.1e-3, 0.20, 1e-3, 6e-8)]
    assert fastest(rows, 0.03125, "rosw", 1e-3, 1e-3) is chosen
    (g,) = spread_summary(rows)
    assert (g["n"], g["within"]) == (4, 2)
    assert g["err_max"] == 1.3e-3 and g["wall_med"] == pytest.approx(0.15)
    assert g["first_steps"] == [2e-8, 3e-8, 4e-8, 6e-8]


def test_first_step_spread_reruns_a_setting_once_when_it_decides_both_levels(monkeypatch):
    """One rosw run that is the fastest within 1e-3 L and within 1e-6 L is rerun from each
    first step once; both levels get those reruns."""
    import math
    from types import SimpleNamespace

    import pipeline.reports.accuracy as acc

    calls = []
    monkeypatch.setattr(acc, "_run", lambda s, repeat: (calls.append(s.time.dt) or "r", 0.1))
    monkeypatch.setattr(acc, "_row", lambda s2, name, rtol, dt, tab, r, wall, ref, L, iv, dense,
                        spread_level=math.nan: dict(first_step=s2.time.dt,
                                                    spread_level=spread_level))
    only = dict(ds=0.03125, integrator="rosw", tableau="ros34pw3", rtol=3e-6, reference=False,
                status="ok", err_tip=5e-7, output_interval=1e-3, wall_s=1.0,
                spread_level=math.nan)
    sc = SimpleNamespace(rod=SimpleNamespace(ds=0.03125), time=SimpleNamespace(dt=3e-8))
    monkeypatch.setattr(acc, "_log_row", lambda *a: None)
    monkeypatch.setattr(acc, "_with", lambda s, **kw: SimpleNamespace(
        time=SimpleNamespace(dt=kw["dt"])))
    out = acc.first_step_spread([only], sc, None, 4.5, 1e-3, 1, log=lambda *a: None)
    n = len(acc.SPREAD_FACTORS)
    assert len(calls) == n
    assert [r["spread_level"] for r in out] == [acc.ACCEPT_ERR] * n + [acc.ACCEPT_TIGHT] * n


def test_accuracy_report_times_each_setting_once_per_pass():
    """accuracy.best_over_passes: the passes run every setting in turn (0, 1, 2, then again),
    each keeps its least wall time over the passes, and a setting marked to run once (a long
    run, the reference) is not run again."""
    from pipeline.reports.accuracy import best_over_passes

    walls = {(0, 0): 1.0, (0, 1): 5.0, (0, 2): 20.0, (1, 0): 2.0, (1, 1): 3.0}
    calls, pas = [], {}

    def run_one(k):
        p = pas.get(k, 0)
        pas[k] = p + 1
        calls.append(k)
        return f"r{k}", walls[p, k]

    out = best_over_passes(3, run_one, 2, once=lambda rw: rw[1] > 10.0, log=lambda *a: None)
    assert calls == [0, 1, 2, 0, 1]
    assert out == [("r0", 1.0), ("r1", 3.0), ("r2", 20.0)]
