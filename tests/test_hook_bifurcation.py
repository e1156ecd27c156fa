"""The hook's instability as a bifurcation (issue 30, pipeline.studies.hook_bifurcation).

Small hook scene: vibrio.toml (570 Hz, hook relaxed) at doubled ds (0.0625 um, 76 points) with
eps held at the full-resolution 0.15625 um and a 3-segment hook (0.1875 um).

Expectations that do not come from the code's own output:
- Stokes flow is linear: the motor torque at 2 omega is ~2x the torque at omega (the shape
  changes a little with omega); the hook carries the motor torque as its twisting moment.
- The threshold is a crossing: an independent full spectrum of the steady states at 0.9 and
  1.1 times it has its rightmost eigenvalue on either side of Re = 0 (unstable below: a
  softer hook buckles).
- Greenhill: a rod under a twisting moment M buckles for a_h below ~ M L_h / (2 pi) (hinged
  ends); the threshold lies within a factor 3 of that estimate.
- The buckling mode is Greenhill's: static in the lab, so in the motor's frame it turns at
  ~ -omega: Im lambda / (2 pi) within 5 % of 570 Hz.
- Subcritical (l1 > 0) with d Re lambda / d a_relax < 0: the orbits bifurcate to a_relax
  above the threshold, by ~ amplitude^2.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.studies import hook_bifurcation as hb
from solver.bifurcation.frame import with_value
from solver.bifurcation.spectrum import of_steady
from solver.bifurcation.steady import steady_state

SETS = ["rod.ds=0.0625", "fluid.eps=0.15625", "rod.hook_length=0.1875"]


@pytest.fixture(scope="module")
def scene():
    return hb.hook_scene(hb.SCENE, SETS)


@pytest.fixture(scope="module")
def hopf(scene):
    return hb.threshold(scene, hb.KEY, 5e-5, 1e-3, log=lambda s: None)


def test_steady_state_and_motor_torque(scene):
    ss = steady_state(scene)
    assert ss.residual <= 1.0
    tq = hb.motor_torque(ss)
    assert tq["balance"] < 1e-10  # the discrete rod's internal loads sum to zero
    M1 = tq["motor_torque"]
    assert M1 > 0.0  # CCW motor drives the fluid CCW
    # the hook carries the motor torque as its twisting moment (hook nearly along z)
    assert abs(abs(tq["hook_twist_moment"]) - M1) < 0.05 * M1
    ss2 = steady_state(with_value(scene, "motor.frequency", 1140.0))
    M2 = hb.motor_torque(ss2)["motor_torque"]
    assert 1.8 < M2 / M1 < 2.2


def test_hopf_in_a_relax_is_a_crossing(scene, hopf):
    p = hopf["value"]
    res = []
    for f in (0.9, 1.1):
        ss = steady_state(with_value(scene, hb.KEY, f * p))
        sp = of_steady(ss, k=6, method="dense")
        res.append(max(e.real for e in sp.eigenvalues))
    assert res[0] > 0.0 > res[1]
    assert hopf["growth_slope"] < 0.0
    # Greenhill's order of magnitude, and the mode static in the lab
    assert 1.0 / 3.0 < p / hopf["greenhill_modulus"] < 3.0
    assert abs(hopf["crossing_frequency"] / (2 * math.pi) - 570.0) < 0.05 * 570.0
    assert hopf["criticality"] == "subcritical" and hopf["sign_decided"]
    assert hopf["lyapunov_error"] < 0.1 * abs(hopf["lyapunov"])


def test_a_few_orbits_bend_to_the_stable_side(scene, hopf, tmp_path):
    from pipeline.studies.branch import run_branch
    from solver.bifurcation.continuation import hopf_start

    st = hopf_start(scene, hb.KEY, guess=hopf["value"])
    _, br = run_branch(scene, hb.KEY, lo=0.5 * hopf["value"], hi=2.0 * hopf["value"],
                       out=tmp_path / "b.nc", start=st, steps=64, max_orbits=4,
                       with_floquet=False, resume=False, log=lambda s: None)
    orbs = br.orbits
    assert len(orbs) == 4
    assert all(o.residual < 1e-8 for o in orbs)
    T0 = 2 * math.pi / hopf["crossing_frequency"]
    assert all(abs(o.T - T0) < 1e-3 * T0 for o in orbs)
    amp = [o.measures["amplitude_um"] for o in orbs]
    assert np.all(np.diff(amp) > 0.0)
    # subcritical: the parameter moves to the stable side (a_relax up) with the amplitude
    assert orbs[-1].value > orbs[0].value


def test_bad_input_one_line_exit_2(capsys, tmp_path):
    from pipeline.cli.main import main

    rc = main(["hook-thresholds", "--set", "rod.hook_length=0", "--out", str(tmp_path / "t.nc")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "no hook" in err and len(err.splitlines()) == 1
    args = ["hook-thresholds", "--lengths", "3", "--range", "5e-4", "8e-4", "--no-omega",
            "--no-resolution", "--out", str(tmp_path / "t.nc")]
    for s in SETS:
        args += ["--set", s]
    rc = main(args)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and "no crossing" in err[-1] and err[-1].startswith("whirl: error:")
    assert not (tmp_path / "t.nc").exists()


def test_thresholds_as_dask_tasks(hopf, tmp_path):
    """Two lengths as two Dask tasks on a 2-worker LocalCluster: the 3 ds row is the
    threshold computed here in the test's own process (the same search from the same range),
    the 2 ds one lies below it (Greenhill: a_G ~ M_t L_h, a shorter hook buckles only when
    softer), and the cube says what each task cost."""
    import json

    import xarray as xr

    out = hb.thresholds_study(hb.SCENE, tmp_path / "t.nc", (2, 3), SETS, 5e-5, 1e-3,
                              omega=False, resolution=False, workers=2)
    with xr.open_dataset(out) as ds:
        a = dict(zip(ds.hook_segments.values.tolist(), ds.a_relax_hb.values.tolist()))
        parts = json.loads(ds.attrs["parts_wall_time_json"])
        assert ds.attrs["workers"] == 2
    assert a[3] == pytest.approx(hopf["value"], rel=1e-9)
    assert a[2] < a[3]
    assert sorted(parts) == ["2", "3"] and all(v > 0 for v in parts.values())


def test_whole_diagram_as_dask_tasks_and_rerun(hopf, tmp_path):
    """`whirl hook-diagram` on the small scene, cut short (2 lengths, 4 orbits at 64 steps,
    no 512-step continuation: from an orbit this close to HB its second orbit does not
    converge): the thresholds and the branch from its HB come back from the workers, the
    figure is drawn, and a rerun keeps the thresholds and recomputes no orbit."""
    import json

    import xarray as xr

    kw = {"sets": SETS, "lengths": (2, 3), "omega": False, "resolution": False,
          "branch_kw": {"steps": 64, "max_orbits": 4, "floquet_every": 1, "hi": 1e-3,
                        "flow_check": False},
          "continuation_kw": False, "workers": 2}
    out = hb.diagram_study(hb.SCENE, tmp_path, **kw)
    cost = json.loads(out.read_text())
    assert sorted(cost["threshold_parts_s"]) == ["2", "3"] and not cost["thresholds_kept"]
    assert cost["branch_256_s"] > 0.0
    with xr.open_dataset(tmp_path / hb.BRANCH_OUT.name) as b:
        assert b.sizes["orbit"] == 4
        assert b["value"].values[0] == pytest.approx(hopf["value"], rel=1e-2)
        walls = b["wall_time"].values.copy()
    # the last orbit with its trivial multiplier still within 0.01 of 1 (all, next to HB)
    assert hb.continuation_orbit(tmp_path / hb.BRANCH_OUT.name) == 3
    assert (tmp_path / "figures" / "hook-diagram.png").is_file()
    with xr.open_dataset(tmp_path / hb.THRESHOLDS_OUT.name) as t:
        assert t["hook_segments"].values.tolist() == [2, 3]
        assert t["a_relax_hb"].values[1] == pytest.approx(hopf["value"], rel=1e-9)
    cost2 = json.loads(hb.diagram_study(hb.SCENE, tmp_path, **kw).read_text())
    assert cost2["thresholds_kept"] and cost2["threshold_parts_s"] == {}
    with xr.open_dataset(tmp_path / hb.BRANCH_OUT.name) as b:
        assert b["wall_time"].values.tolist() == walls.tolist()  # resumed, not recomputed


def test_thresholds_cube_has_units_and_long_names(tmp_path):
    row = {"value": 1e-4, "crossing_frequency": 3500.0, "precession_frequency": 3.0,
           "growth_slope": -1e5, "lyapunov": 2e-6, "lyapunov_error": 1e-8,
           "lyapunov_per_point": 3e-4, "criticality": "subcritical", "sign_decided": True,
           "motor_torque": 5e-3, "hook_twist_moment": -5e-3, "greenhill_modulus": 7e-5,
           "hook_length": 0.09375, "wall_time_s": 1.0, "segments": 3, "re_at_paper": -10.0}
    ds = hb.thresholds_dataset([row, dict(row, segments=4, value=1.7e-4)])
    for name in list(ds.data_vars) + list(ds.coords):
        assert ds[name].attrs.get("units") and ds[name].attrs.get("long_name"), name
    assert "code_version" in ds.attrs
    assert ds["paper_margin"].values.tolist() == [0.5, 0.85]
    assert hb.reproduction_lines(tmp_path) == []


def test_edge_angles_interpolate_up_to_the_branch_turn():
    """The basin-edge angles of a branch: linear in a_relax between orbits, on the branch
    only up to its first turn in a_relax (a fold), nan outside what it reached."""
    import xarray as xr

    b = xr.Dataset({"value": ("orbit", [1e-4, 1.5e-4, 2.2e-4, 2.1e-4]),
                    "axis_angle_max": ("orbit", [1.0, 11.0, 25.0, 40.0])})
    e = hb.edge_angles(b, 1e-4)
    x = hb.EDGE_FACTOR * 1e-4
    assert e["angle_edge"] == pytest.approx(1.0 + 10.0 * (x - 1e-4) / 0.5e-4)
    assert e["angle_paper"] == pytest.approx(11.0 + 14.0 * 0.5 / 0.7)  # at 2e-4
    assert e["p_reached"] == 2.2e-4 and e["angle_reached"] == 25.0
    short = hb.edge_angles(b.isel(orbit=[0, 1]), 1e-4)
    assert math.isnan(short["angle_paper"])


def test_length_branch_task_from_its_threshold_and_resumes(hopf, tmp_path):
    """One length's branch (the small scene's 3-segment hook): it starts at that length's HB
    (the threshold's value to 1e-3), grows in amplitude to larger a_relax (subcritical), and
    a rerun resumes from the stored orbits (nothing recomputed: same summary)."""
    args = (str(hb.SCENE), 3, hopf["value"], str(tmp_path))
    kw = {"steps": 64, "sets": SETS, "max_orbits": 3}
    r = hb.length_branch_task(*args, **kw)
    assert r["a_hb"] == pytest.approx(hopf["value"], rel=1e-3)
    # (the 64-step map puts the first orbits ~0.3 % below the eigenvalue's HB)
    assert r["orbits"] == 3 and r["p_reached"] > r["p_start"] and r["angle_reached"] > 0.0
    assert abs(r["p_reached"] / r["a_hb"] - 1.0) < 0.01
    cube = tmp_path / "hook-branches" / "L3.nc"

    def stored_times():
        import xarray as xr

        with xr.open_dataset(cube) as b:
            return b["wall_time"].values.copy()

    first = stored_times()
    again = hb.length_branch_task(*args, **kw)
    assert again["orbits"] == 3 and again["p_reached"] == r["p_reached"]
    # resumed, not recomputed: each stored orbit keeps the wall time it was computed in (a
    # recomputed orbit gets a new one); was a comparison of the two calls' durations
    assert np.array_equal(stored_times(), first)


def test_protocol_distance_in_the_motor_frame(tmp_path):
    """The Fig. 6 placement measures the run in the motor's frame: a short run of the small
    scene, CW loaded then CCW relaxed (a_relax 1e-3, well above its threshold: twirling
    stable), must approach the relaxed phase's twirling state there (the lab state turned by
    the schedule's angle; with that angle's sign wrong, the rod spinning at 570 Hz would
    stay ~ its radius away); a branch cube without an orbit at the run's a_relax is refused
    in one line."""
    import json

    import xarray as xr

    from pipeline import api
    from pipeline.sweeps.store import write_atomic

    sched = [{"start": 0.0, "frequency": -570.0, "hook": "loaded"},
             {"start": 0.004, "frequency": 570.0, "hook": "relaxed"}]
    over = dict(s.split("=") for s in SETS)
    sc = api.scene(hb.SCENE, {**{k: float(v) for k, v in over.items()},
                              "moduli.hook_a_relaxed": 1e-3, "motor.schedule": sched,
                              "time.t_end": 0.03, "time.output_interval": 1e-3,
                              "output.full": True})
    run = tmp_path / "fig6.nc"
    write_atomic(api.run(sc), run)
    out = hb.protocol_study(run, tmp_path / "none.nc", tmp_path / "p.json")
    r = json.loads(out.read_text())
    assert r["t_switch_s"] == 0.004 and r["a_relax"] == 1e-3
    assert r["distance_at_switch_um"] > 1e-3
    assert r["distance_end_um"] < 0.3 * r["distance_max_um"]
    b = xr.Dataset({"value": ("orbit", [4e-4, 5e-4]), "axis_angle_max": ("orbit", [5.0, 9.0])})
    write_atomic(b, tmp_path / "b.nc")
    with pytest.raises(hb.HookBifurcationError, match="no orbit within 1 %"):
        hb.protocol_study(run, tmp_path / "b.nc", tmp_path / "p2.json")
    assert not (tmp_path / "p2.json").exists()


def test_mobility_conditioning_falls_with_eps_over_ds():
    """The reason given for the missing ds/4 threshold: the regularized force mobility of a
    line stays positive definite but its short modes vanish as eps / ds grows (a wider blob
    averages them out), to round-off by eps / ds = 10."""
    from pipeline.reports.mobility_condition import condition

    c = [condition(r, 60) for r in (2.5, 5.0, 10.0)]
    assert 0.0 < c[2] < c[1] < c[0] < 1e-3
    assert c[2] < 1e-12 and c[0] > 1e-5  # measured 7e-15 and 1.2e-4 (60 points)


def test_separation_recovers_the_rate_and_the_orbit_offset():
    """Two sides started at +-1 start offsets about a re-solved orbit whose lab-flow orbit
    lies at x (start offsets) along v: linear dynamics offset_k - x = mu^k (offset_0 - x).
    The sides part by mu per period, whatever x is, and each side's one-period recurrence
    gives x back (x = 2.3, mu = 1.08: both starts on the same side of the lab orbit, as at
    1024 steps on the hook). With a decaying stable component on top (multiplier 0.05,
    0.5 start offsets), the first period is off: an estimate from it (the mean's first
    step) misses x by 0.3, the estimate from periods 2-7 by < 0.01."""
    mu, x, frac = 1.08, 2.3, 0.01
    k = np.arange(1, 15)
    for fast in (0.0, 0.5):
        series = {s: {"series": {"along_v": (x + mu ** k * (s0 - x) + fast * 0.05 ** k
                                             ).tolist()}}
                  for s, s0 in (("+", 1.0), ("-", -1.0))}
        r = hb.separation({**series, "frac": frac})
        # the stable component is common to both sides, so their difference (the rate's
        # series) is exact either way
        assert r["rate"] == pytest.approx(mu, rel=1e-12)
        tol = 1e-9 if fast == 0.0 else 0.01
        for key in ("orbit_plus", "orbit_minus", "orbit_offset"):
            assert r[key] / frac == pytest.approx(x, abs=tol)
        if fast:  # the bias it avoids: x from the sides' mean after the first period
            first = (series["+"]["series"]["along_v"][0]
                     + series["-"]["series"]["along_v"][0]) / 2
            assert abs(-first / (mu - 1.0) - x) > 0.3
    assert r["window"] == (2, 7)
    assert hb.separation({"+": {}, "-": {}, "frac": frac}) == {}


def test_chain_lines_compare_a_source_orbit_with_its_re_solve(tmp_path):
    """The resolution line of the continuation chain reads the source orbit named in the
    finer cube's start_source (orbit 1 here, not 0) against the finer cube's orbit 0."""
    import xarray as xr

    def cube(name, steps, angles, shears, source=""):
        xr.Dataset({"axis_angle_max": ("orbit", angles), "shear_max": ("orbit", shears)},
                   attrs={"steps_per_period": steps, "start_source": source}).to_netcdf(
            tmp_path / name)

    cube(hb.BRANCH_OUT.name, 256, [50.0, 60.0, 70.0], [0.09, 0.10, 0.11])
    cube(hb.BRANCH_512_OUT.name, 512, [60.5, 61.0], [0.04, 0.05],
         "results/hook-branch.nc orbit 1 at 512 steps")
    line = hb._chain_lines(tmp_path)[-1]
    assert "+0.50 degree (256 -> 512 steps, at 60.0)" in line
    assert "0.100 -> 0.040 (x 0.40)" in line
    assert hb._chain_lines(tmp_path / "none") == []
