"""The overwhirling branch (issue 28): an orbit from a run's state, its fold CF, bad input.

On sweeps/scenes/branch_coarse.toml (49 points, HB at 1016.75 Hz, subcritical): tilted and
driven at 1100 Hz the helix overwhirls within 0.06 s; lowered to 990 Hz (below HB) it stays
overwhirled (axis angle 128-139 degree). That state is a periodic orbit of the motor's frame
(it returns to within 1 % of its excursion after one period), stable, and followed down in
the frequency its branch folds (CF) with a real Floquet multiplier passing 1 there; past the
fold the orbits are unstable and their amplitude falls towards the whirling branch.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

from pipeline import api
from pipeline.studies.branch import run_branch, run_start
from pipeline.sweeps.store import write_atomic
from solver.bifurcation.from_run import motor_frame_state, scene_in_force
from solver.config import ConfigError

SCENE = "sweeps/scenes/branch_coarse.toml"
STEPS = 128  # flow steps per period (CF 952.5 Hz here; 969.4 Hz at 64 steps)
SCHEDULE = [{"start": 0.0, "frequency": 1100.0}, {"start": 0.15, "frequency": 990.0}]


@pytest.fixture(scope="module")
def overwhirled(tmp_path_factory):
    """A coarse run overwhirled at 1100 Hz, then held 50 ms at 990 Hz (full output)."""
    sc = api.scene(SCENE, {"initial.tilt_curvature": 0.1, "motor.schedule": SCHEDULE,
                           "time.t_end": 0.2, "time.output_interval": 1e-3,
                           "output.full": True})
    ds = api.run(sc)
    path = tmp_path_factory.mktemp("ow") / "overwhirled.nc"
    write_atomic(ds, path)
    return path


def test_motor_frame_state_puts_the_motor_triad_at_angle_zero(overwhirled):
    """The lab state at t turned by -theta(t) (theta across the schedule's switch) has the
    motor triad of t = 0: theta = 2 pi (1100 * 0.15 + 990 * (t - 0.15))."""
    with xr.open_dataset(overwhirled) as ds:
        from solver.config import scene_from_toml

        sc = scene_from_toml(ds.attrs["config_toml"])
        X, D, t = ds["X"].values[-1], ds["D"].values[-1], float(ds["time"].values[-1])
        D0 = ds["D"].values[0]
    Xm, Dm = motor_frame_state(sc, X, D, t)
    assert np.abs(Dm[0] - D0[0]).max() < 1e-9
    assert np.abs(np.linalg.norm(Xm, axis=1) - np.linalg.norm(X, axis=1)).max() < 1e-12
    one = scene_in_force(sc, t)
    assert one.motor.schedule == [dict(sc.motor.schedule[1], start=0.0)]


@pytest.fixture(scope="module")
def coarse_fold(overwhirled, tmp_path_factory):
    """The overwhirling branch from the run, followed down through its fold (CF)."""
    start = run_start(overwhirled, steps=STEPS, direction=-1.0)
    assert start.kind == "orbit" and start.p_ref == pytest.approx(990.0)
    path, br = run_branch(start.scene, out=tmp_path_factory.mktemp("ow") / "ow.nc",
                          start=start, steps=STEPS, max_orbits=12, stop_after_fold=2,
                          floquet_every=2)
    return path, br


def test_overwhirling_orbit_from_a_run_and_its_fold(coarse_fold):
    """From the run: a stable orbit past 90 degrees (the tip below the motor); followed down
    in omega, a fold (CF) where the branch turns, a real multiplier passing 1 there (below 1
    before, above 1 after), unstable orbits past it with falling amplitude."""
    path, br = coarse_fold
    o0 = br.orbits[0]
    assert o0.special == "RUN" and o0.residual <= 1e-9
    assert o0.measures["axis_angle_max"] > 120.0 and o0.measures["tip_z_min"] < 0.0
    assert o0.stable == "stable"
    assert len(br.folds) == 1, br.end_reason
    f = br.folds[0]
    vals = [o.value for o in br.orbits]
    # the fold is the parameter's minimum along the branch (a CF below the run's 990 Hz
    # and below HB, 1016.75 Hz)
    assert f.value == pytest.approx(min(vals), abs=max(f.tol, 1e-3))
    assert 900.0 < f.value < 985.0
    i = f.orbit_index
    before = [o for o in br.orbits[:i] if o.multipliers is not None]
    after = [o for o in br.orbits[i + 1:] if o.multipliers is not None]
    assert before and after
    assert before[-1].stable == "stable" and after[-1].stable == "unstable"
    # the crossing multiplier is real and positive: a fold of cycles, not PD or torus
    assert any(c.kind.startswith("fold") for c in br.stability_changes)
    c = next(c for c in br.stability_changes if c.kind.startswith("fold"))
    assert abs(c.multiplier.imag) < 1e-6 and c.multiplier.real > 1.0
    # past the fold the amplitude falls (towards the whirling branch from HB)
    assert br.orbits[-1].measures["axis_angle_max"] < f.amplitude - 3.0
    with xr.open_dataset(path) as ds:
        assert ds.attrs["start_kind"] == "orbit"
        codes = dict(zip(ds["special_point"].attrs["flag_meanings"].split(),
                         ds["special_point"].attrs["flag_values"]))
        sp = ds["special_point"].values
        assert sp[0] == codes["RUN"] and (sp == codes["LP"]).sum() == 1
        assert ds["tip_z_min"].attrs["units"] == "um"


def _whirl(*args):
    return subprocess.run([sys.executable, "-m", "pipeline.cli", *args], capture_output=True,
                          text=True, timeout=120)


def test_from_run_bad_input(tmp_path, overwhirled):
    """A run that never overwhirled, a truncated file, no full state: one line, exit 2."""
    twirl = tmp_path / "twirl.nc"
    write_atomic(api.run(api.scene(SCENE, {"time.t_end": 0.002, "output.full": True})), twirl)
    nofull = tmp_path / "nofull.nc"
    write_atomic(api.run(api.scene(SCENE, {"time.t_end": 0.001})), nofull)
    trunc = tmp_path / "trunc.nc"
    trunc.write_bytes(overwhirled.read_bytes()[:4096])
    cases = {twirl: "never overwhirled", nofull: "no full state", trunc: "not a readable run",
             tmp_path / "missing.nc": "no such file"}
    for f, want in cases.items():
        r = _whirl("branch", "--from-run", str(f), "--out", str(tmp_path / "b.nc"))
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and want in lines[0], (f, r.stderr)
        assert not (tmp_path / "b.nc").exists()
    r = _whirl("branch", "--from-run", str(overwhirled), "--time", "5", "--out",
               str(tmp_path / "b.nc"))
    assert r.returncode == 2 and "outside the run" in r.stderr
    with pytest.raises(ConfigError, match="never overwhirled"):
        run_start(twirl)


def test_branch_ends_where_the_flow_map_stops_resolving_the_orbit(overwhirled, tmp_path,
                                                                   monkeypatch):
    """An orbit whose trivial multiplier lies further than TRIVIAL_MAX from 1 ends the branch
    (with the bound at 1e-9 the first orbit of the arclength part does; at the default 0.03
    the same branch goes on, as the test above shows)."""
    import solver.bifurcation.continuation as continuation

    monkeypatch.setattr(continuation, "TRIVIAL_MAX", 1e-9)
    start = run_start(overwhirled, steps=STEPS, direction=-1.0)
    _, br = run_branch(start.scene, out=tmp_path / "ow.nc", start=start, steps=STEPS,
                       max_orbits=6, stop_after_fold=2, floquet_every=1)
    assert len(br.orbits) == 3 and "no longer resolves" in br.end_reason



# ---- CF re-located in a second parameter (solver.bifurcation.fold_curve) ----------------------

def _bracket(br):
    from solver.bifurcation.fold_curve import seed_of

    i = br.folds[0].orbit_index
    return [seed_of(br.orbits[k]) for k in (i - 1, i, i + 1)]


def test_fold_at_a_scaled_viscosity_is_the_scaled_fold(coarse_fold):
    """mu -> 1.1 mu is the same dynamics on a time axis stretched 1.1 times (elastic forces,
    drag mu x rate), and with a fixed number of flow steps per period the same flow map: CF
    must come out CF / 1.1 and the fold orbit's period 1.1 T. The bracket starts at the old
    frequencies (10 % off), so Newton must find the new ones."""
    from solver.bifurcation.fold_curve import relocate
    from solver.bifurcation.frame import with_value

    _, br = coarse_fold
    f = br.folds[0]
    sc = with_value(br.scene, "fluid.mu", 1.1 * br.scene.fluid.mu)
    fp = relocate(sc, _bracket(br), steps=STEPS, fold_check=0)
    # measured 1.7e-10 relative; the refinement's own tolerance is ~1e-8 relative here
    assert fp.cf * 1.1 == pytest.approx(f.value, rel=1e-6)
    # T is not an extremum at the fold: it moves linearly with where along the branch the
    # refined orbit lands (the vertex's sigma, found to ~sqrt of the value's tolerance), so
    # its agreement is coarser (measured 3.5e-6) than CF's, which is quadratic there
    assert fp.T == pytest.approx(1.1 * f.T, rel=1e-4)
    assert fp.tol_parabola < 1e-3
    assert fp.amplitude == pytest.approx(f.amplitude, abs=0.05)


def test_cf_curve_in_the_bending_modulus(coarse_fold):
    """Two steps of the CF curve in moduli.a: at each value a fold (the bracket's outer orbits
    lie above CF in omega, a Jordan pair of multipliers at +1 whose mean is ~1), CF rising
    with the stiffness (d ln CF / d ln a between 0.7 and 1.3: Wolgemuth's scaling gives 1),
    and the 2 x steps check within the flow's error (~1 Hz at 128 steps)."""
    from solver.bifurcation.fold_curve import follow

    _, br = coarse_fold
    a0 = br.scene.moduli.a
    pts, end = follow(br.scene, "moduli.a", _bracket(br), a0, [1.1 * a0, 1.2 * a0], steps=STEPS)
    assert end == "" and [p.p for p in pts] == pytest.approx([1.1 * a0, 1.2 * a0])
    cf = [br.folds[0].value] + [p.cf for p in pts]
    slopes = np.diff(np.log(cf)) / np.diff(np.log([a0, 1.1 * a0, 1.2 * a0]))
    assert np.all((slopes > 0.7) & (slopes < 1.3)), slopes
    for p in pts:
        assert p.seeds[0].omega > p.cf and p.seeds[2].omega > p.cf
        triv = p.multipliers[p.trivial].real
        assert abs(0.5 * (p.multiplier.real + triv) - 1.0) < 0.05
        assert abs(p.multiplier.imag) < 1e-9
        assert 0.0 < abs(p.cf_2n - p.cf) < 3.0 and p.tol == abs(p.cf_2n - p.cf)


def test_resample_continues_a_helix_exactly():
    """Points added at the free end by the last segment's screw motion continue a uniform
    helix: the whirling scene's initial helix carried from 4.5 um to 4.5 um + 5 ds equals
    the longer scene's own initial helix (and back, by dropping the points)."""
    from solver.bifurcation.fold_curve import FoldSeed, resample
    from solver.bifurcation.orbits import MotorFlow

    sets = {"initial.tilt_curvature": 0.0}
    short = MotorFlow(api.scene("sweeps/scenes/whirling.toml", sets)).initial_state()
    sc = api.scene("sweeps/scenes/whirling.toml", {**sets, "rod.filament_length": 4.65625})
    long_ = MotorFlow(sc).initial_state()
    up = resample(FoldSeed(*short, 1.0, 1.0), long_[0].shape[0])
    assert long_[0].shape[0] == short[0].shape[0] + 5
    assert np.abs(up.X - long_[0]).max() < 1e-12 and np.abs(up.D - long_[1]).max() < 1e-12
    down = resample(FoldSeed(*long_, 1.0, 1.0), short[0].shape[0])
    assert np.abs(down.X - short[0]).max() == 0.0


def test_reshape_carries_a_helix_to_another_helix_and_back():
    """The material-frame carry (rod.radius, rod.pitch): the whirling scene's helix at r0 =
    0.14 um goes exactly to the helix at 0.1 um (and pitch 1.49 to 1.5 um); the same helix
    turned rigidly about the motor by 120 degrees goes to the new helix turned the same way
    (a shift in the lab would bend it instead); and new -> old undoes old -> new for a
    deformed state (a tilted start)."""
    from scipy.spatial.transform import Rotation

    from solver.bifurcation.fold_curve import FoldSeed, reshape
    from solver.bifurcation.orbits import MotorFlow

    sets = {"initial.tilt_curvature": 0.0}
    old = api.scene("sweeps/scenes/whirling.toml", sets)
    Q = Rotation.from_rotvec([2.0 * np.pi / 3.0, 0.0, 0.0]).as_matrix()
    XA, DA = MotorFlow(old).initial_state()
    for key, value in (("rod.radius", 0.1), ("rod.pitch", 1.5)):
        new = api.scene("sweeps/scenes/whirling.toml", {**sets, key: value})
        XB, DB = MotorFlow(new).initial_state()
        r = reshape(FoldSeed(XA, DA, 1.0, 1.0), old, new)
        assert np.abs(r.X - XB).max() < 1e-12 and np.abs(r.D - DB).max() < 1e-12
        assert np.abs(XB - XA).max() > 0.01  # the helices differ (0.018 um for the pitch)
        turned = reshape(FoldSeed(XA[0] + (XA - XA[0]) @ Q.T, DA @ Q.T, 1.0, 1.0), old, new)
        assert np.abs(turned.X - (XB[0] + (XB - XB[0]) @ Q.T)).max() < 1e-12
        assert np.abs(turned.D - DB @ Q.T).max() < 1e-12
    tilted = MotorFlow(api.scene("sweeps/scenes/whirling.toml")).initial_state()
    new = api.scene("sweeps/scenes/whirling.toml", {"rod.radius": 0.1})
    there = reshape(FoldSeed(*tilted, 1.0, 1.0), old, new)
    back = reshape(there, new, old)
    assert np.abs(there.X - tilted[0]).max() > 0.03
    assert np.abs(back.X - tilted[0]).max() < 1e-9 and np.abs(back.D - tilted[1]).max() < 1e-9


def _coarse_diagram(coarse_fold, tmp_path):
    """The coarse branch written as a diagram cube (its orbits a down segment, its CF)."""
    path, br = coarse_fold
    with xr.open_dataset(path) as ds:
        d = ds.load()
    d["segment"] = ("orbit", np.ones(d.sizes["orbit"], np.int8))
    d.attrs["cf"] = br.folds[0].value
    write_atomic(d, tmp_path / "diagram-coarse.nc")


def test_cf_curve_via_another_scene(coarse_fold, tmp_path):
    """A curve whose scene is not the diagram's (CurveSpec.via: Fig. 4's curves): the fold
    carried to mu x 1.1 first (base_task), then a step in r0 (states carried by reshape).
    The viscosity scaling is exact, so the base's CF must be CF / 1.1 and the r0 point must
    equal the same r0 step taken from the diagram's own fold, divided by 1.1 (the two paths
    commute); the base's CF is the down segment's first point."""
    import dataclasses

    from pipeline.studies.cf_curve import CurveSpec, base_task, segment_task
    from solver.bifurcation.fold_curve import follow

    _coarse_diagram(coarse_fold, tmp_path)
    _, br = coarse_fold
    mu0, r0 = br.scene.fluid.mu, br.scene.rod.radius
    spec = CurveSpec("coarse-r0", "rod.radius", down=(0.95 * r0,), up=(), diagram="coarse",
                     steps=STEPS, via=(("fluid.mu", 1.1 * mu0),))
    base = base_task(dataclasses.asdict(spec), str(tmp_path))
    assert len(base["rows"]) == 1
    assert base["rows"][0]["omega_cf"] * 1.1 == pytest.approx(br.folds[0].value, rel=1e-6)
    seg = segment_task(dataclasses.asdict(spec), "down", str(tmp_path))
    assert seg["end"] == "" and [r["p"] for r in seg["rows"]] == pytest.approx([r0, 0.95 * r0])
    assert seg["rows"][0]["omega_cf"] == base["rows"][0]["omega_cf"]
    direct, end = follow(br.scene, "rod.radius", _bracket(br), r0, [0.95 * r0], steps=STEPS,
                         fold_check=0)
    assert end == ""
    assert seg["rows"][1]["omega_cf"] * 1.1 == pytest.approx(direct[0].cf, rel=1e-5)
    assert abs(direct[0].cf / br.folds[0].value - 1.0) > 1e-3  # r0 moved CF


@pytest.fixture(scope="module")
def coarse_cf_segment(coarse_fold, tmp_path_factory):
    """A CF-curve segment from the coarse branch's fold (labelled as a diagram's down
    segment): the diagram's own value, then mu x 0.95; (spec, segment, results folder)."""
    import dataclasses

    from pipeline.studies.cf_curve import CurveSpec, segment_task

    tmp_path = tmp_path_factory.mktemp("cf")
    _coarse_diagram(coarse_fold, tmp_path)
    mu0 = coarse_fold[1].scene.fluid.mu
    spec = CurveSpec("coarse", "fluid.mu", down=(0.95 * mu0,), up=(), diagram="coarse",
                     steps=STEPS)
    return spec, segment_task(dataclasses.asdict(spec), "down", str(tmp_path)), tmp_path


def test_cf_curve_segment_resumes_and_cube(coarse_fold, coarse_cf_segment):
    """A CF-curve segment from a diagram cube's fold (here the coarse branch, labelled as a
    diagram's down segment): the diagram's own value first (the diagram's CF again), then
    mu x 0.95, whose CF is CF / 0.95 (the viscosity scaling); a rerun resumes with nothing
    left to do; the cube has units, the CF fit and reads with whirl query."""
    import dataclasses

    from pipeline.studies.cf_curve import segment_task, write_cube

    path, br = coarse_fold
    spec, seg, tmp_path = coarse_cf_segment
    mu0 = br.scene.fluid.mu
    assert seg["end"] == "" and len(seg["rows"]) == 2
    cf0, cf1 = (r["omega_cf"] for r in seg["rows"])
    assert cf0 == pytest.approx(br.folds[0].value, rel=1e-6)
    assert cf1 * 0.95 == pytest.approx(cf0, rel=1e-6)
    again = segment_task(dataclasses.asdict(spec), "down", str(tmp_path))
    assert again["rows"] == seg["rows"]
    out = write_cube(spec, {"down": seg, "up": {**seg, "rows": []}}, results=tmp_path)
    with xr.open_dataset(out) as ds:
        assert ds["omega_cf"].attrs["units"] == "Hz" and ds["mu"].attrs["units"]
        assert list(ds["mu"].values) == pytest.approx([0.95 * mu0, mu0])
        assert ds.attrs["fit_m"] != ds.attrs["fit_m"]  # two points: no fit (nan)
    r = _whirl("query", str(out), "--var", "mu", "--var", "omega_cf")
    assert r.returncode == 0 and f"{cf1:.6g}"[:6] in r.stdout, r.stdout + r.stderr


def test_cf_pair_recheck_reads_the_fold_orbit(coarse_fold, coarse_cf_segment, tmp_path):
    """pipeline.reports.cf_pair_recheck on a CF-curve segment computed here (with the fixed
    Floquet step): its stored fold orbit's pair, recomputed in the chart about that orbit,
    equals the stored one (computed in the chart about the bracket's middle orbit; the
    multipliers do not depend on the chart) to 2e-3, and lies within 0.05 of 1 (a Jordan
    pair at +1). The bracket's outer orbits, two places off the fold, would not match. The
    report's table then marks the point (r)."""
    from pipeline.reports.cf_pair_recheck import fold_pair, recheck
    from pipeline.studies.cf_curve import _pair_summary, write_cube

    spec, seg, res = coarse_cf_segment
    mu0 = coarse_fold[1].scene.fluid.mu
    write_cube(spec, {"down": seg, "up": {**seg, "rows": []}}, results=res)
    e, = recheck(res, curves={"coarse": spec})
    assert e["segment"] == "down" and e["p"] == pytest.approx(0.95 * mu0)
    assert e["pair_mean"] == pytest.approx(e["pair_mean_stored"], abs=2e-3)
    assert abs(e["pair_mean"] - 1.0) < 0.05
    # the fold multiplier is the non-trivial one nearest 1, not the largest (here 1.08)
    assert fold_pair([1.002, 1.08, 0.9970, 0.8579], 0) == pytest.approx((1.002, 0.997, 0.9995))
    # bad input: one line, exit 2, nothing written
    from pipeline.reports.cf_pair_recheck import main as recheck_main

    assert recheck_main(["--results", str(tmp_path / "none")]) == 2
    (tmp_path / "empty").mkdir()
    assert recheck_main(["--results", str(tmp_path / "empty")]) == 2
    assert not (tmp_path / "empty" / "cf-pair-recheck.json").exists()
    p, pm = np.array([0.1, 0.2]), np.array([14.0, 1.001])
    assert _pair_summary(p, pm) == "1.001-1.001; not resolved at 0.1 (14)"
    assert _pair_summary(p, pm, {0.1: 0.9990}) == "0.999-1.001; (r) at 0.1"


def test_cf_curve_bad_input(tmp_path):
    r = _whirl("cf-curve", "nope")
    assert r.returncode == 2 and "no such study" in r.stderr
    r = _whirl("cf-curve", "bending", "--results", str(tmp_path))
    assert r.returncode == 2 and "diagram-whirling.nc" in r.stderr and "Traceback" not in r.stderr
    r = _whirl("cf-check", "bending", "--at", "0.0035", "--results", str(tmp_path))
    assert r.returncode == 2 and "cf-bending.nc" in r.stderr and "Traceback" not in r.stderr


def test_unstable_orbit_parts_along_its_floquet_direction():
    """The 84-degree orbit of results/branch-coarse.nc (unstable, |mu| 1.046 in the cube, 256
    steps per period): the eigenvector Arnoldi returns satisfies M v = mu v by a flow of its
    own (not the operator Arnoldi saw), and the orbit started +-1 % of its deviation along
    the unstable direction (its flow component removed) parts: + leaves past 90 degrees, -
    returns towards twirling. The likely mistakes change the outcome: at the default 64
    steps the orbit is no fixed point (mu came out 0.90); with the flow component kept (cos
    0.992 with the flow) + stayed undecided for 0.1 s, the start being mostly a phase shift."""
    from pipeline.studies.branch import validate_orbit
    from solver.bifurcation.orbits import MotorFlow, floquet, scene_with
    from solver.config import scene_from_toml

    path, i = "results/branch-coarse.nc", 14
    with xr.open_dataset(path) as ds:
        ds = ds.load()
    sc = scene_with(scene_from_toml(ds.attrs["config_toml"]), ds.attrs["param"],
                    float(ds["value"].values[i]))
    mf = MotorFlow(sc, steps=int(ds.attrs["steps_per_period"]))
    Xo, Do = mf.state(ds["X_ref"].values, ds["D_ref"].values, ds["y"].values[i])
    T = float(ds["period"].values[i])
    vecs = []
    mu, itr, _ = floquet(mf, (Xo, Do), np.zeros(6 * mf.n), T, mf.steps, nev=4, eigvecs=vecs)
    j = max((k for k in range(len(mu)) if k != itr), key=lambda k: abs(mu[k]))
    assert abs(mu[j].imag) < 1e-12 and mu[j].real > 1.02
    v = np.real(vecs[0][:, j])
    v /= np.linalg.norm(v)
    eps = 1e-2
    X1, D1, _ = mf.flow(*mf.state(Xo, Do, eps * v), T)
    assert np.linalg.norm(mf.chart(Xo, Do, X1, D1) / eps - mu[j].real * v) < 0.02
    r = validate_orbit(path, i, frac=0.01, t_max=0.1, integrator="motorflow", along="floquet")
    assert r["steps_per_period"] == 256
    # the multipliers do not depend on the chart: about the branch's reference as about the
    # orbit itself (the cube's own 1.0363 came from an older, frozen-factor product)
    mu_ref, itr_ref, _ = floquet(mf, (ds["X_ref"].values, ds["D_ref"].values),
                                 ds["y"].values[i], T, mf.steps, nev=4)
    big = max(abs(m) for k, m in enumerate(mu_ref) if k != itr_ref)
    assert r["multiplier_re"] == pytest.approx(big, abs=1e-3)
    assert r["+"]["outcome"] == "large" and r["-"]["outcome"] == "twirling"


def test_branch_floquet_recomputes_in_place(tmp_path):
    """`whirl branch-floquet` on a copy of branch-coarse.nc, one orbit: its multipliers come
    back from the chart the cube stores (the 84-degree orbit's 1.0363, as floquet gives in
    either chart), the others are untouched, and the cube says which code did it."""
    import json
    import shutil

    from pipeline.cli.main import main

    cube = tmp_path / "b.nc"
    shutil.copy("results/branch-coarse.nc", cube)
    # blank orbit 14's stored multipliers first: the cube already holds 1.0363 there, so a
    # recomputation that wrote nothing back would otherwise pass
    with xr.open_dataset(cube) as ds:
        ds = ds.load()
    for name in ("multiplier_re", "multiplier_im", "multiplier_max"):
        ds[name].values[14] = np.nan
    ds["stability"].values[14] = -2
    write_atomic(ds, cube)
    with xr.open_dataset(cube) as ds:
        before = ds["multiplier_max"].values.copy()
    assert main(["branch-floquet", str(cube), "--index", "14", "--nev", "4"]) == 0
    with xr.open_dataset(cube) as ds:
        after = ds["multiplier_max"].values
        rec = json.loads(ds.attrs["floquet_recomputed_json"])
        assert int(ds["stability"].values[14]) == 0  # unstable
    assert after[14] == pytest.approx(1.0363, abs=2e-4)
    others = np.arange(len(before)) != 14
    np.testing.assert_array_equal(after[others], before[others])
    assert rec["orbits"] == [14] and rec["code_version"]


def test_branch_measures_recomputes_in_place(tmp_path):
    """`whirl branch-measures` on a copy of branch-coarse.nc (written before the strain
    extremes existed), one orbit: its amplitudes come back as the branch computed them (the
    recorded period at the cube's own steps, not the flow's default), the strain extremes
    are added (at least the stored start state's own, below the bend bound the flow kept),
    the other orbits get NaN, and the code is recorded."""
    import json
    import shutil

    from pipeline.cli.main import main
    from solver.config import scene_from_toml
    from solver.elastic import strains_of
    from solver.geometry import build_body

    cube = tmp_path / "b.nc"
    shutil.copy("results/branch-coarse.nc", cube)
    with xr.open_dataset(cube) as ds:
        assert "bend_max" not in ds
        ds = ds.load()
    stored = float(ds["axis_angle_max"].values[14])
    ds["axis_angle_max"].values[14] = np.nan
    write_atomic(ds, cube)
    assert main(["branch-measures", str(cube), "--index", "14"]) == 0
    with xr.open_dataset(cube) as ds:
        assert ds["axis_angle_max"].values[14] == pytest.approx(stored, rel=1e-9)
        bend, shear = float(ds["bend_max"].values[14]), float(ds["shear_max"].values[14])
        assert ds["bend_max"].attrs["units"] == "rad"
        assert np.isnan(ds["bend_max"].values[13])
        assert json.loads(ds.attrs["measures_recomputed_json"])["orbits"] == [14]
        scene = scene_from_toml(ds.attrs["config_toml"])
        X, D = ds["X"].values[14], ds["D"].values[14]
    body = build_body(scene)
    _, kap, gam = strains_of(X, D, scene.rod.ds)
    at0 = np.abs(kap - body.Omega).max() * scene.rod.ds
    assert at0 <= bend < scene.limits.bend_bound
    assert np.abs(gam - body.gam0).max() <= shear < scene.limits.strain_bound
    # the report's line reads the one orbit that has them
    from pipeline.studies.hook_bifurcation import _strain_lines

    with xr.open_dataset(cube) as ds:
        line, = _strain_lines(ds.load())
    assert f"{bend:.3f} -> {bend:.3f} rad" in line and f"{shear:.3f} -> {shear:.3f}" in line
