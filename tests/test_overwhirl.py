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


def test_overwhirling_orbit_from_a_run_and_its_fold(overwhirled, tmp_path):
    """From the run: a stable orbit past 90 degrees (the tip below the motor); followed down
    in omega, a fold (CF) where the branch turns, a real multiplier passing 1 there (below 1
    before, above 1 after), unstable orbits past it with falling amplitude."""
    start = run_start(overwhirled, steps=STEPS, direction=-1.0)
    assert start.kind == "orbit" and start.p_ref == pytest.approx(990.0)
    path, br = run_branch(start.scene, out=tmp_path / "ow.nc", start=start, steps=STEPS,
                          max_orbits=12, stop_after_fold=2, floquet_every=2)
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

