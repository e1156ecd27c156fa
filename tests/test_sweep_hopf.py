"""Hopf sweeps (mode = "hopf") end to end, and the `whirl modes` / `whirl hopf` commands.

The scene: the 49-point coarse rod (ds = 0.0625 um, L = 3 um) with a = 0.005, whose
twirling state loses stability near 730 Hz (tests/test_hopf.py); each Hopf point costs
about a second."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]
PIN = {"WHIRL_CODE_FINGERPRINT": "test-pinned"}
SCENE = """
[rod]
ds = 0.0625
filament_length = 3.0
[moduli]
a = 0.005
[motor]
frequency = 700.0
[initial]
tilt_curvature = 0.0
"""


def whirl(*args, timeout=300):
    env = dict(os.environ)
    env.update(PIN)
    return subprocess.run([sys.executable, "-m", "pipeline.cli", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout, env=env)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("hopf")
    (d / "coarse49.toml").write_text(SCENE)
    (d / "tiny-hopf.toml").write_text("""
[sweep]
scene = "coarse49.toml"
mode = "hopf"
[axes]
"moduli.a" = [0.004, 0.005, 0.0065]
[hopf]
guess = 730.0
scaling = "wolgemuth"
""")
    return d


@pytest.fixture(scope="module")
def cube(files):
    proc = whirl("sweep", files / "tiny-hopf.toml", "--results", files / "res", "--workers", "2")
    assert proc.returncode == 0, proc.stderr
    with xr.open_dataset(files / "res" / "tiny-hopf.nc") as ds:
        return ds.load(), proc


def test_hopf_sweep_cube(cube):
    ds, proc = cube
    assert ds.attrs["sweep_mode"] == "hopf" and ds.attrs["critical_key"] == "motor.frequency"
    hb = ds["omega_hb"]
    assert hb.attrs["units"] == "Hz" and (ds["omega_hb_status"].values == "ok").all()
    assert np.all(np.diff(hb.values) > 0)  # a stiffer filament twirls to higher frequencies
    for v in ("crossing_frequency", "precession_frequency", "growth_slope", "lyapunov",
              "residual", "criticality"):
        assert "units" in ds[v].attrs and "long_name" in ds[v].attrs
    assert (ds["residual"].values < 1e-6).all()
    # omega_HB ~ a^m with m near Wolgemuth's 1 (0.98 between 0.005 and 0.0075 measured)
    m = float(ds["fit_m_a"])
    assert 0.85 < m < 1.1 and ds["fit_m_lo_a"] <= m <= ds["fit_m_hi_a"]
    assert "fit over a" in proc.stdout
    # the figures of each point are those of a direct hopf_point computation
    from solver.bifurcation.hopf import hopf_point
    from solver.config import scene_from_toml

    hp = hopf_point(scene_from_toml(SCENE), guess=730.0)
    assert float(hb.sel(a=0.005)) == pytest.approx(hp.omega_hb, rel=2e-5)


def test_hopf_sweep_resumes_from_stored_points(files, cube):
    proc = whirl("sweep", files / "tiny-hopf.toml", "--results", files / "res", "--workers", "1")
    assert proc.returncode == 0, proc.stderr
    assert "0 runs computed, 3 read" in proc.stdout
    with xr.open_dataset(files / "res" / "tiny-hopf.nc") as ds:
        np.testing.assert_array_equal(ds["omega_hb"].values, cube[0]["omega_hb"].values)
    q = whirl("query", files / "res" / "tiny-hopf.nc")
    assert q.returncode == 0 and ("subcritical" in q.stdout or "supercritical" in q.stdout)


def test_hopf_command_json(files, tmp_path):
    """The JSON figures against an independent computation: the dense spectrum of a fresh
    steady state at the reported omega_hb (Re ~ 0, Im = crossing_frequency, lab frequency =
    precession_frequency); --lyapunov-steps reports l1 at each step with their spread, and
    the criticality is this rod's measured one (l1 > 0 at every step: subcritical)."""
    from solver.bifurcation.spectrum import spectrum
    from solver.bifurcation.steady import steady_state
    from solver.config import scene_from_toml

    out = tmp_path / "hb.nc"
    proc = whirl("hopf", files / "coarse49.toml", "--guess", "720", "--json", "--out", out,
                 "--lyapunov-steps", "0.005,0.01,0.04")
    assert proc.returncode == 0, proc.stderr
    d = json.loads(proc.stdout.strip().splitlines()[-1])
    for k in ("omega_hb", "crossing_frequency", "precession_frequency", "growth_slope",
              "lyapunov", "criticality", "residual", "newton_iterations", "wall_time_s"):
        assert k in d
    text = SCENE.replace("frequency = 700.0", f"frequency = {d['omega_hb']!r}")
    ss = steady_state(scene_from_toml(text), start="helix")
    assert ss.omega_hz == pytest.approx(d["omega_hb"], rel=1e-12)
    spec = spectrum(ss.jacobian, ss.omega_hz, k=8, method="dense")
    i = spec.leading_complex()
    assert abs(spec.eigenvalues[i].real) <= 2e-5 * d["growth_slope"] * d["omega_hb"]
    assert d["crossing_frequency"] == pytest.approx(spec.eigenvalues[i].imag, rel=1e-6)
    assert d["precession_frequency"] == pytest.approx(spec.precession_frequency[i], rel=1e-6)
    steps = json.loads(d["lyapunov_steps_json"])
    assert set(steps) == {"0.005", "0.01", "0.02", "0.04"}  # the default 0.02 and the three
    assert d["lyapunov_error"] == pytest.approx(np.ptp(list(steps.values())))
    assert d["lyapunov_error"] < 0.05 * abs(d["lyapunov"]) and d["lyapunov_sign_decided"]
    assert all(v > 0 for v in steps.values()) and d["criticality"] == "subcritical"
    assert "l1 at step 0.005" in proc.stderr
    with xr.open_dataset(out) as ds:
        assert ds.attrs["omega_hb"] == pytest.approx(d["omega_hb"])
        assert ds["X"].attrs["units"] == "um" and ds["growth_rate"].attrs["units"] == "1/s"
        assert abs(float(ds["growth_rate"][0])) < 1e-2  # the critical pair at the crossing


def test_rerun_of_a_hopf_cube_recomputes_the_point(files, cube, tmp_path):
    """`whirl rerun` on a Hopf cube: the point's Hopf search again from the sweep file (its
    scene and scaled guess), compared with the stored figures; a changed sweep file is
    refused in one line."""
    out = tmp_path / "rr.nc"
    path = files / "res" / "tiny-hopf.nc"
    r = whirl("rerun", path, "--where", "a=0.0065", "--out", out)
    assert r.returncode == 0, r.stderr
    assert "omega_hb agrees" in r.stdout and "criticality agrees" in r.stdout
    with xr.open_dataset(out) as ds:
        assert ds.attrs["rerun_of"] == str(path)
        assert ds.attrs["omega_hb"] == pytest.approx(float(cube[0]["omega_hb"].sel(a=0.0065)),
                                                     rel=2e-5)
        assert ds.attrs["omega_hb"] != pytest.approx(float(cube[0]["omega_hb"].sel(a=0.005)),
                                                     rel=1e-2)  # the point asked for
    r = whirl("rerun", path)
    assert r.returncode == 2
    sweep = files / "tiny-hopf.toml"
    text = sweep.read_text()
    try:
        sweep.write_text(text + "\n# edited\n")
        r = whirl("rerun", path, "--where", "a=0.005", "--out", out)
        assert r.returncode == 2 and r.stderr.count("\n") == 1 and "changed" in r.stderr
    finally:
        sweep.write_text(text)


def test_modes_command_motor_off_is_stable(files, tmp_path):
    out = tmp_path / "m.nc"
    proc = whirl("modes", files / "coarse49.toml", "--set", "motor.frequency=0.0", "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert "Re lambda (1/s)" in proc.stdout
    with xr.open_dataset(out) as ds:
        assert (ds["growth_rate"].values <= 1e-6).all()  # the relaxed helix is stable
        assert ds.attrs["residual_um_s"] < 1e-6
        assert ds["mode_displacement_re"].dims == ("eigen", "point", "xyz")


@pytest.mark.parametrize("args, msg", [
    (["hopf", "{d}/coarse49.toml", "--param", "rod.nope"], "--param.rod.nope: unknown key"),
    (["hopf", "{d}/coarse49.toml", "--rtol", "0.5"], "--rtol 0.5"),
    (["modes", "{d}/none.toml"], "no such file"),
    (["modes", "{d}/coarse49.toml", "--set", "rod.ds=0.0001"], "the solver's reach"),
    (["hopf", "{d}/coarse49.toml", "--param", "moduli.a3", "--guess", "0.05"], "hopf:"),
])
def test_bad_input_is_one_line(files, args, msg):
    proc = whirl(*[a.format(d=files) for a in args])
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and msg in proc.stderr, proc.stderr


def test_omega_hb_scales_exactly_as_one_over_viscosity():
    """An identity of Stokes flow: u = G(X) L / mu, so mu -> k mu with Omega -> Omega / k
    leaves the motor-frame steady state unchanged and divides the spectrum by k; hence
    omega_HB mu is constant (to the search's tolerance, 1e-5), and so is the crossing
    frequency times mu, while l1 keeps its sign."""
    from solver.bifurcation.hopf import hopf_point
    from solver.config import scene_from_toml

    base = scene_from_toml(SCENE)
    h1 = hopf_point(base, guess=730.0)
    h2 = hopf_point(scene_from_toml(SCENE + "[fluid]\nmu = 2e-6\n"), guess=365.0)
    assert h2.omega_hb * 2.0 == pytest.approx(h1.omega_hb, rel=3e-5)
    assert h2.crossing_frequency * 2.0 == pytest.approx(h1.crossing_frequency, rel=3e-5)
    assert np.sign(h1.lyapunov) == np.sign(h2.lyapunov)
