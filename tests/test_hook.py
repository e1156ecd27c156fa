"""Hook buckling (issue 6, paper section III.B): schedule, hook stiffness, markers, cube.

Coarse settings, chosen by measurement (rkc2 at rtol 0.05, ds = 0.0625, hook 3 segments =
0.1875 um, CCW 570 Hz, relaxed phase, 8 ms):
- stiff hook (a_relax = a_load = a = 0.05): max axis angle 1.57 degree (the spin-up wobble
  of the untilted helix; this is the no-buckling level at this resolution);
- a_relax = 5e-5: the hook buckles torsionally (twisting moment ~4.9e-3 against
  2 pi a_h / L_h = 1.7e-3); with the default limits.bend_bound = 1 rad per segment the run
  ends diverged at ~4.6 ms, so the test raises it to 3 (only here; see the hook report on
  why the studies keep 1): the axis angle reaches ~4 degree.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver.config import load_scene, scene_from_dict
from solver.motor import MotorSchedule
from solver.run import Problem, simulate

VIBRIO = "sweeps/scenes/vibrio.toml"
FIG6 = "sweeps/scenes/vibrio_fig6.toml"
COARSE = [
    "rod.ds=0.0625",
    "rod.hook_length=0.1875",
    'time.integrator="rkc2"',
    "time.rtol=0.05",
    "time.t_end=0.008",
    "time.output_interval=2e-4",
]


def test_fig6_schedule_switches_direction_and_hook_state_with_continuous_motor_angle():
    scene = load_scene(FIG6, ["rod.ds=0.25", "rod.hook_length=0.25"])
    sc = MotorSchedule(scene.motor.schedule)
    # CW loaded, CCW relaxed from 0.06 s, CCW loaded from 0.09 s
    for t, f, h in [
        (0.0, -570.0, "loaded"),
        (0.0599, -570.0, "loaded"),
        (0.06, 570.0, "relaxed"),
        (0.0899, 570.0, "relaxed"),
        (0.09, 570.0, "loaded"),
        (0.12, 570.0, "loaded"),
    ]:
        assert sc.frequency(t) == f and sc.hook_state(t) == h, t
    d = 1e-9
    for ts in (0.06, 0.09):
        assert abs(sc.angle(ts + d) - sc.angle(ts - d)) < 1e-5
        # angle at the switch = integral of 2 pi omega
    assert math.isclose(sc.angle(0.06), -2 * np.pi * 570 * 0.06, rel_tol=1e-12)
    assert math.isclose(sc.angle(0.1), 2 * np.pi * 570 * (-0.06 + 0.04), rel_tol=1e-12)
    # the problem puts the hook moduli of the state in force, and the motor triad is continuous
    prob = Problem(scene)
    nh = scene.n_hook
    seen = {}
    for t in (0.03, 0.0600001, 0.095):
        prob.sync(t)
        seen[t] = (prob.hook_state, float(prob.mat[3][0, 0]), float(prob.mat[3][nh, 0]))
    assert seen[0.03] == ("loaded", scene.moduli.hook_a_loaded, scene.moduli.a)
    assert seen[0.0600001] == ("relaxed", scene.moduli.hook_a_relaxed, scene.moduli.a)
    assert seen[0.095] == ("loaded", scene.moduli.hook_a_loaded, scene.moduli.a)
    prob.sync(0.06 - d)
    D_before = prob.D[0].copy()
    prob.sync(0.06 + d)
    assert np.abs(prob.D[0] - D_before).max() < 1e-5


def _max_angle(overrides):
    r = simulate(load_scene(VIBRIO, COARSE + overrides))
    return r, float(np.max(r.obs["axis_angle"]))


def test_stiff_hook_does_not_buckle_and_soft_hook_does():
    stiff, a_stiff = _max_angle(["moduli.hook_a_relaxed=0.05", "moduli.hook_a_loaded=0.05"])
    assert stiff.status == "ok"
    assert a_stiff < 2.0
    soft, a_soft = _max_angle(["moduli.hook_a_relaxed=5e-5", "limits.bend_bound=3.0"])
    assert soft.status == "ok"
    assert a_soft > 3.0 and a_soft > 2.0 * a_stiff


def test_soft_hook_folds_beyond_the_default_bend_bound():
    r, _ = _max_angle(["moduli.hook_a_relaxed=5e-5"])
    assert r.status == "diverged" and "bend_bound" in r.reason


def test_isolated_regularized_stokeslet_formula():
    from solver.hydro import velocities_at

    mu, eps = 1e-6, 0.1
    X = np.zeros((1, 3))
    f = np.array([[1e-3, -2e-3, 3e-3]])
    n = np.zeros((1, 3))
    rng = np.random.default_rng(1)
    x = rng.normal(size=(20, 3)) * 0.5
    u = velocities_at(x, X, f, n, eps, mu)
    for xi, ui in zip(x, u, strict=True):
        y = xi
        r2 = y @ y
        R3 = (r2 + eps**2) ** 1.5
        ref = (f[0] * (r2 + 2 * eps**2) + (f[0] @ y) * y) / (8 * np.pi * mu * R3)
        assert np.allclose(ui, ref, rtol=1e-12, atol=0)
    # far away: the singular Stokeslet f/(8 pi mu) (I/r + y y^T/r^3)
    y = np.array([[30.0, -10.0, 20.0]])
    r = np.linalg.norm(y)
    far = (f[0] / r + (f[0] @ y[0]) * y[0] / r**3) / (8 * np.pi * mu)
    assert np.allclose(velocities_at(y, X, f, n, eps, mu)[0], far, rtol=1e-4)


def test_markers_move_with_the_flow_of_the_rod_loads():
    from solver.hydro import velocities_at

    dt = 1e-7
    scene = scene_from_dict(
        {
            "rod": {"ds": 0.25, "filament_length": 2.0},
            "initial": {"tilt_curvature": 0.2},  # pre-stressed: the rod loads the fluid at t = 0
            "markers": {"positions": [[3.0, 0.0, 1.0], [0.0, -2.0, 0.5], [0.5, 0.5, 4.0]]},
            "time": {"t_end": dt, "dt": dt, "output_interval": dt},
        }
    )
    prob = Problem(scene)
    prob.evaluate(0.0)
    fpt, npt = prob.ws[5].copy(), prob.ws[6].copy()
    uy = velocities_at(prob.Y, prob.X, fpt, npt, scene.eps, scene.fluid.mu)
    assert np.abs(uy).max() > 0
    r = simulate(scene)
    assert r.markers.shape == (2, 3, 3)
    np.testing.assert_allclose(
        (r.markers[1] - r.markers[0]) / dt, uy, rtol=1e-9, atol=1e-9 * np.abs(uy).max()
    )


def test_scene_without_markers_computes_none():
    scene = scene_from_dict(
        {
            "rod": {"ds": 0.25, "filament_length": 2.0},
            "time": {"t_end": 1e-6, "dt": 1e-7, "output_interval": 1e-6},
        }
    )
    prob = Problem(scene)
    assert prob.Y.shape == (0, 3)
    r = simulate(scene)
    assert r.markers is None


def test_load_threshold_rule():
    from pipeline.studies.hook import load_threshold

    a = [6e-4, 7e-4, 8e-4, 9e-4]
    assert load_threshold(a, [0, 0, 1, 1]) == (8e-4, "bracketed")
    assert load_threshold(a, [1, 1, 1, 1]) == (6e-4, "at_or_below_range")
    assert load_threshold(a, [0, 1, 0, 1]) == (9e-4, "bracketed")
    v, s = load_threshold(a, [1, 1, 1, 0])
    assert math.isnan(v) and s == "none"


def test_hook_cube_from_a_tiny_grid_sweep(tmp_path):
    from distributed import Client

    from pipeline.studies.hook import build_hook_cube
    from pipeline.sweeps.cube import build_cube
    from pipeline.sweeps.execute import run_sweep
    from pipeline.sweeps.spec import load_sweep

    scene = tmp_path / "scene.toml"
    scene.write_text("""
[rod]
ds = 0.25
filament_length = 2.0
hook_length = 0.25
[moduli]
hook_a_loaded = 11e-4
[motor]
schedule = [{ start = 0.0, frequency = 570.0, hook = "relaxed" },
            { start = 0.001, frequency = 570.0, hook = "loaded" }]
[time]
t_end = 0.002
integrator = "rkc2"
rtol = 0.05
output_interval = 2e-4
""")
    sw = tmp_path / "tiny.toml"
    sw.write_text("""
[sweep]
scene = "scene.toml"
mode = "grid"
[axes]
"moduli.hook_a_relaxed" = [2e-4, 8e-4]
"moduli.hook_a_loaded" = [6e-4, 12e-4]
[horizon]
t_ref = 0.002
scaling = "fixed"
[classify]
early_stop = false
""")
    sweep = load_sweep(sw)
    res = tmp_path / "results"
    with Client(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=None) as cl:
        outcome = run_sweep(sweep, client=cl, results=res)
    cube = build_cube(sweep, outcome)
    ds = build_hook_cube(cube, res)
    assert ds["buckling_angle"].dims == ("hook_a_relaxed", "hook_a_loaded", "time")
    assert ds["buckling_angle"].attrs["units"] == "degree"
    assert ds.sizes["time"] == 11 and np.isfinite(ds["buckling_angle"].values).all()
    # per-run metrics agree with the stored series
    import xarray as xr

    h = str(ds["run_hash"].values[1, 0])
    with xr.open_dataset(res / "tiny" / "runs" / f"{h}.nc") as run:
        assert float(ds["bk_max_angle"][1, 0]) == pytest.approx(float(run.axis_angle.max()))
        assert float(ds["bk_wall_time"][1, 0]) == pytest.approx(run.attrs["wall_time_s"])
    for v in (
        "bk_t_max",
        "bk_final_angle",
        "bk_returned",
        "fit_m_relax",
        "fit_m_relax_lo",
        "fit_m_relax_hi",
        "a_load_threshold",
        "a_load_threshold_status",
    ):
        assert v in ds, v
    assert ds["fit_m_relax"].dims == ("hook_a_loaded",)
    assert ds["a_load_threshold"].dims == ("hook_a_relaxed",)
    assert set(np.unique(ds["bk_returned"].values)) <= {0, 1}
    # rebuilding from the study cube is idempotent (the added variables are replaced)
    again = build_hook_cube(ds, res)
    np.testing.assert_array_equal(again["bk_max_angle"].values, ds["bk_max_angle"].values)
