"""Sweep files: validation (one-line errors, exit 2, nothing written), grid points, bisection."""

import math
import subprocess
import sys
from pathlib import Path

import pytest

from pipeline.sweeps.spec import BisectState, load_sweep, outcome
from solver.config import ConfigError

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "sweeps" / "scenes" / "coarse.toml"

GOOD = f"""
[sweep]
scene = "{SCENE}"
mode = "grid"
[axes]
"motor.frequency" = [300.0, 4000.0]
"moduli.a" = {{ start = 0.025, stop = 0.05, num = 2, spacing = "log" }}
[horizon]
t_ref = 0.02
scaling = "fixed"
"""


# a hopf sweep over the bending modulus alone (the frequency is the Hopf parameter)
HOPF = GOOD.replace('mode = "grid"', 'mode = "hopf"').replace('"motor.frequency" = [300.0, 4000.0]\n', "")


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_good_grid_file(tmp_path):
    sw = load_sweep(write(tmp_path, GOOD))
    assert sw.name == "s" and sw.mode == "grid" and sw.dims == ["omega", "a"]
    pts = sw.points()
    assert len(pts) == 4 and pts[1] == {"motor.frequency": 300.0, "moduli.a": 0.05}
    sc = sw.scene_for(pts[1])
    assert sc.moduli.a == 0.05 and sc.time.t_end == 0.02
    assert sc.motor.schedule[0]["frequency"] == 300.0


def test_horizon_scales_with_relaxation_time(tmp_path):
    sw = load_sweep(write(tmp_path, GOOD.replace('scaling = "fixed"', 'scaling = "relaxation"')))
    t1 = sw.scene_for({"motor.frequency": 300.0, "moduli.a": 0.05}).time.t_end
    t2 = sw.scene_for({"motor.frequency": 300.0, "moduli.a": 0.025}).time.t_end
    assert t2 == pytest.approx(2 * t1)


def test_smoke_and_paper_sweep_files_validate():
    for p in sorted((ROOT / "sweeps").glob("*.toml")):
        sw = load_sweep(p)
        assert sw.points(), p


BAD = [
    ("[sweep]\nmode = 'grid'\n", "sweep.scene: missing"),
    (GOOD.replace('mode = "grid"', 'mode = "spiral"'),
     "sweep.mode: must be grid, bisect, hopf or continuation"),
    (GOOD.replace('"moduli.a" =', '"moduli.bogus" ='), "axes.moduli.bogus: unknown key"),
    (GOOD.replace('"moduli.a" =', '"nosuch.a" ='), "axes.nosuch.a: unknown section"),
    (GOOD.replace("[300.0, 4000.0]", '[300.0, "fast"]'), "motor.frequency: must be a number"),
    (GOOD.replace("num = 2", "num = 0"), "axes.moduli.a.num: must be a positive integer"),
    (GOOD.replace("[300.0, 4000.0]", "[300.0, 300.0]"), "axes.motor.frequency: values repeat"),
    (GOOD.replace("0.025, stop", "-0.025, stop"), "log range needs positive"),
    (GOOD + "\n[bisect]\nguess = 1.0\n", "bisect: only for"),
    (GOOD + "\n[hopf]\nguess = 1.0\n", "hopf: only for"),
    (GOOD.replace('mode = "grid"', 'mode = "hopf"') + "\n[hopf]\nguess = 700.0\n",
     "axes.motor.frequency: is the Hopf parameter"),
    (HOPF, "hopf.guess: missing"),
    (HOPF + "\n[hopf]\nguess = 700.0\nrtol = 0.5\n", "hopf.rtol: must be in (0, 0.1)"),
    (HOPF + "\n[hopf]\nguess = 700.0\nkey = \"rod.x\"\n", "hopf.rod.x: unknown key"),
    (HOPF + "\n[hopf]\nguess = 700.0\ntol_u = -1.0\n", "hopf.tol_u: must be positive"),
    (GOOD.replace('mode = "grid"', 'mode = "bisect"'), "axes.motor.frequency: is the bisected key"),
    (
        GOOD.replace('mode = "grid"', 'mode = "bisect"').replace(
            '"motor.frequency" = [300.0, 4000.0]', ""
        ),
        "bisect.guess: missing",
    ),
    (GOOD + "\n[classify]\ntheta_over = 'big'\n", "classify.theta_over: must be a number"),
    (GOOD + "\n[extra]\n", "extra: unknown section"),
    (GOOD.replace("t_ref = 0.02", "t_ref = -1"), "horizon.t_ref: must be positive"),
    (
        GOOD.replace("[axes]", '[set]\n"moduli.a" = "soft"\n[axes]'),
        "set: moduli.a: must be a number",
    ),
    ("this is = = not toml", "not valid TOML"),
]


@pytest.mark.parametrize("text,msg", BAD)
def test_bad_files_raise_one_line_errors(tmp_path, text, msg):
    with pytest.raises(ConfigError) as e:
        load_sweep(write(tmp_path, text))
    assert msg in str(e.value) and "\n" not in str(e.value)


def test_bad_axis_value_names_the_point(tmp_path):
    text = GOOD.replace('"moduli.a" = {', '"rod.ds" = [0.125, -1.0]\n#{')
    with pytest.raises(ConfigError, match=r"axes \(.*ds=-1.0.*rod.ds: must be positive"):
        load_sweep(write(tmp_path, text))


@pytest.mark.parametrize("text", [BAD[1][0], BAD[2][0], BAD[9][0], "no = = toml"])
def test_cli_exit_2_one_line_nothing_written(tmp_path, text):
    p = write(tmp_path, text)
    res = tmp_path / "results"
    r = subprocess.run(
        [sys.executable, "-m", "pipeline.cli.main", "sweep", str(p), "--results", str(res)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("whirl: error:")
    assert not res.exists()


def test_cli_missing_file(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "pipeline.cli.main", "sweep", str(tmp_path / "no.toml")],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert r.returncode == 2 and "no such file" in r.stderr
    assert not (tmp_path / "results").exists()


# ---- bisection logic on a synthetic threshold ---------------------------------------------


def run_bisection(omega_c, guess, seeds=(), rtol=0.01, factor=2.0, max_runs=40):
    st = BisectState(
        point={}, guess=guess, rtol=rtol, factor=factor, max_runs=max_runs, seeds=list(seeds)
    )
    while True:
        vals = st.next_values()
        if not vals:
            break
        for v in vals:
            code = 1 if v > omega_c else 0
            st.feed(v, outcome({"label_code": code}), "h")
    return st


@pytest.mark.parametrize("guess", [10.0, 1200.0, 1e5])
def test_bisection_brackets_from_a_guess_and_converges(guess):
    st = run_bisection(1234.5, guess)
    assert st.status == "converged"
    assert st.lo < 1234.5 < st.hi and (st.hi - st.lo) / st.critical <= 0.01
    assert st.critical == pytest.approx(1234.5, rel=0.01)


def test_bisection_uses_grid_seeds_and_flags():
    st = run_bisection(1234.5, 5000.0, seeds=[100.0, 3000.0])
    assert [v for v, _, _ in st.trials[:2]] == [100.0, 3000.0]
    assert st.status == "converged" and st.critical == pytest.approx(1234.5, rel=0.01)
    # undecided runs are used through their leaning, and mark the result soft
    s = BisectState(point={}, guess=1000.0, rtol=0.8, factor=2.0, max_runs=10)
    s.next_values()
    s.feed(1000.0, outcome({"label_code": 2, "leaning": 1}), "h", undecided=True)
    s.next_values()
    s.feed(500.0, outcome({"label_code": 0}), "h")
    assert s.next_values() == [] and s.status == "soft"
    # a diverged run cannot be placed: the bisection stops and says so
    d = BisectState(point={}, guess=1000.0, rtol=0.01, factor=2.0, max_runs=10)
    d.next_values()
    d.feed(1000.0, outcome({"label_code": 3}), "h")
    assert d.next_values() == [] and d.status == "no_decision" and math.isnan(d.critical)


def test_bisection_on_the_initial_tilt_is_the_same_machinery(tmp_path):
    text = f"""
[sweep]
scene = "{SCENE}"
mode = "bisect"
[axes]
"motor.frequency" = [1800.0, 2000.0]
[bisect]
key = "initial.tilt_curvature"
guess = 0.1
scaling = "none"
rtol = 0.05
grid = [0.5, 2.0]
grid_relative = true
"""
    sw = load_sweep(write(tmp_path, text))
    p = sw.points()[0]
    assert sw.dims == ["omega"] and sw.guess_for(p) == 0.1
    assert sw.seeds_for(p) == [0.05, 0.2]
    q = dict(p, **{"initial.tilt_curvature": 0.05})
    assert sw.scene_for(q).initial.tilt_curvature == 0.05
    st = run_bisection(0.137, 0.1, seeds=sw.seeds_for(p), rtol=0.05)
    assert st.status == "converged" and st.critical == pytest.approx(0.137, rel=0.05)


def test_step_scales_with_euler_stability(tmp_path):
    text = GOOD.replace('"moduli.a" = {', '"fluid.mu" = [0.5e-6, 2e-6]\n#{') + (
        '\n[step]\ndt_ref = 2e-7\nscaling = "stability"\n'
    )
    sw = load_sweep(write(tmp_path, text))
    dts = [sw.scene_for({"motor.frequency": 300.0, "fluid.mu": m}).time.dt for m in (0.5e-6, 2e-6)]
    assert dts == [pytest.approx(1e-7), pytest.approx(2e-7)]  # halved, never enlarged


def test_bisection_respects_bounds():
    """A tilt bisection that twirls up to bisect.upper ends above_upper (no run beyond it);
    one that overwhirls at bisect.lower ends below_lower."""
    from pipeline.sweeps.spec import BisectState

    st = BisectState(point={}, guess=0.1, rtol=0.05, factor=2.0, max_runs=10, lower=0.01, upper=0.3)
    runs = []
    while True:
        vals = st.next_values()
        if not vals:
            break
        for v in vals:
            runs.append(v)
            st.feed(v, -1, "h")  # everything twirls
    assert st.status == "above_upper" and max(runs) == 0.3 and runs == [0.1, 0.2, 0.3]
    st = BisectState(point={}, guess=0.1, rtol=0.05, factor=3.0, max_runs=10, lower=0.01, upper=0.3)
    runs = []
    while (vals := st.next_values()):
        for v in vals:
            runs.append(v)
            st.feed(v, 1, "h")  # everything overwhirls
    assert st.status == "below_lower" and min(runs) == 0.01


def test_diverged_grid_marker_does_not_stop_the_bisection():
    from pipeline.sweeps.spec import BisectState

    st = BisectState(point={}, guess=1000.0, rtol=0.1, factor=2.0, max_runs=10,
                     seeds=[500.0, 2000.0])
    assert sorted(st.next_values()) == [500.0, 2000.0]
    st.feed(500.0, -1, "a")
    st.feed(2000.0, 0, "b")  # diverged
    assert st.status == "running"
    assert st.next_values() == [1000.0]
    st.feed(1000.0, 1, "c")
    v = st.next_values()
    assert len(v) == 1 and 500.0 < v[0] < 1000.0
    st.feed(v[0], 0, "d")  # a diverged bisection run still ends it
    assert st.status == "no_decision"
