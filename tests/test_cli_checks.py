"""Every command's output paths and option ranges are checked before any work starts
(issue 31): each bad value ends with exit code 2, one line on stderr and no file, and no
simulation, steady state, sweep or figure is started first (those entry points are
replaced by ones that fail the test if called)."""

import subprocess
from pathlib import Path

import pytest

from pipeline.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
COARSE = "sweeps/scenes/coarse.toml"
BRANCH = "sweeps/scenes/branch_coarse.toml"
SMOKE = "results/smoke-grid.nc"

# (argv, a word the one line must contain). Bad paths: a parent that is a file
# (README.md/x), an existing folder as the file, a missing input; bad ranges: zero and
# negative counts and times, tolerances outside their interval, non-numbers, nan.
BAD = [
    # run
    (["run", COARSE, "--out", "README.md/x.nc"], "README.md"),
    (["run", COARSE, "--out", "sweeps"], "folder"),
    (["run", COARSE, "--out", ""], "empty"),
    (["run", "sweeps/scenes/none.toml"], "no such file"),
    (["run", COARSE, "--set", "time.t_end=-1"], "time.t_end"),
    (["run", COARSE, "--set", "rod.ds"], "section.key=value"),
    # step-limit (and its alias)
    (["step-limit", COARSE, "--krylov", "0"], "--krylov"),
    (["step-limit", COARSE, "--krylov", "-3"], "--krylov"),
    (["step-limit", COARSE, "--krylov", "1"], "--krylov"),
    (["step-limit", COARSE, "--krylov", "x"], "--krylov"),
    (["stability", COARSE, "--krylov", "0"], "--krylov"),
    # accuracy
    (["accuracy", COARSE, "--t-end", "0"], "--t-end"),
    (["accuracy", COARSE, "--t-end", "-1e-3"], "--t-end"),
    (["accuracy", COARSE, "--t-end", "nan"], "--t-end"),
    (["accuracy", COARSE, "--ds-factors", "0"], "--ds-factors"),
    (["accuracy", COARSE, "--ds-factors", "1,x"], "--ds-factors"),
    (["accuracy", COARSE, "--ds-factors", ","], "--ds-factors"),
    (["accuracy", COARSE, "--ds-factors", "1,-2"], "--ds-factors"),
    (["accuracy", COARSE, "--tolerances", "0"], "--tolerances"),
    (["accuracy", COARSE, "--tolerances", "1e-3,-1e-4"], "--tolerances"),
    (["accuracy", COARSE, "--repeat", "0"], "--repeat"),
    (["accuracy", COARSE, "--repeat", "-1"], "--repeat"),
    (["accuracy", COARSE, "--out-dir", "README.md"], "README.md"),
    (["accuracy", COARSE, "--out-dir", "README.md/sub"], "README.md"),
    # stiff-cases (and its alias)
    (["stiff-cases", COARSE, "--t-end", "0"], "--t-end"),
    (["stiff-cases", COARSE, "--t-end", "-1"], "--t-end"),
    (["stiff-cases", COARSE, "--rtol", "0"], "--rtol"),
    (["stiff-cases", COARSE, "--rtol", "2"], "--rtol"),
    (["stiff-cases", COARSE, "--out", "README.md/x.md"], "README.md"),
    (["stability-table", COARSE, "--out", "sweeps"], "folder"),
    # modes
    (["modes", BRANCH, "--k", "0"], "--k"),
    (["modes", BRANCH, "--k", "-2"], "--k"),
    (["modes", BRANCH, "--out", "README.md/m.nc"], "README.md"),
    (["modes", BRANCH, "--out", "sweeps"], "folder"),
    (["modes", BRANCH, "--start", "bogus"], "--start"),
    # hopf
    (["hopf", BRANCH, "--rtol", "0"], "--rtol"),
    (["hopf", BRANCH, "--rtol", "0.5"], "--rtol"),
    (["hopf", BRANCH, "--rtol", "-1e-5"], "--rtol"),
    (["hopf", BRANCH, "--guess", "nan"], "--guess"),
    (["hopf", BRANCH, "--guess", "x"], "--guess"),
    (["hopf", BRANCH, "--param", "bogus.key"], "bogus"),
    (["hopf", BRANCH, "--out", "README.md/h.nc"], "README.md"),
    (["hopf", BRANCH, "--out", "sweeps"], "folder"),
    (["hopf", BRANCH, "--lyapunov-steps", "0"], "--lyapunov-steps"),
    (["hopf", BRANCH, "--lyapunov-steps", "0.01,-0.02"], "--lyapunov-steps"),
    (["hopf", BRANCH, "--lyapunov-steps", "a"], "--lyapunov-steps"),
    # sweep
    (["sweep", "sweeps/smoke-grid.toml", "--workers", "0"], "--workers"),
    (["sweep", "sweeps/smoke-grid.toml", "--workers", "-2"], "--workers"),
    (["sweep", "sweeps/smoke-grid.toml", "--results", "README.md"], "README.md"),
    (["sweep", "sweeps/smoke-grid.toml", "--out", "README.md/c.nc"], "README.md"),
    (["sweep", "sweeps/smoke-grid.toml", "--out", "sweeps"], "folder"),
    (["sweep", "sweeps/smoke-grid.toml", "--figure", "README.md/f.png"], "README.md"),
    (["sweep", "sweeps/none.toml"], "no such file"),
    # query
    (["query", "results/none.nc"], "no such file"),
    (["query", SMOKE, "--where", "bogus=1"], "bogus"),
    (["query", SMOKE, "--where", "a"], "name=value"),
    (["query", SMOKE, "--where", "a=0.123"], "not on the axis"),
    (["query", SMOKE, "--var", "bogus"], "bogus"),
    (["query", SMOKE, "--format", "xml"], "--format"),
    (["query", "README.md"], "netCDF"),
    # rerun
    ([ "rerun", SMOKE], "--where"),
    (["rerun", SMOKE, "--where", "a=0.05", "--out", "README.md/r.nc"], "README.md"),
    (["rerun", SMOKE, "--where", "a=0.05", "--out", "sweeps"], "folder"),
    (["rerun", SMOKE, "--where", "a=0.05"], "selects"),
    (["rerun", "results/bending-hopf.nc", "--where", "a=0.005", "--out", "README.md/r.nc"],
     "README.md"),
    (["rerun", "results/bending-hopf.nc"], "--where"),
    (["rerun", "results/bending-hopf.nc", "--where", "a=0.3"], "not on the axis"),
    (["rerun", "results/branch-whirling.nc", "--where", "orbit=999"], "outside"),
    # sweep-figure
    (["sweep-figure", SMOKE, "--out", "README.md/x.png"], "README.md"),
    (["sweep-figure", SMOKE, "--out", "sweeps"], "folder"),
    (["sweep-figure", "results/none.nc"], "no such file"),
    # fig2
    (["fig2", "--t-end", "0"], "--t-end"),
    (["fig2", "--t-end", "-0.1"], "--t-end"),
    # hook studies
    (["hook-cube", "bogus"], "bogus"),
    (["hook-cube", "hook-length", "--results", "results/none"], "--results"),
    (["hook-cube", "hook-length", "--results", "sweeps"], "hook-length"),
    (["hook-fig6", "--out", "README.md/x.nc"], "README.md"),
    (["hook-fig6", "--figure", "README.md/fig6"], "README.md"),
    (["hook-fig6", "--scene", "sweeps/scenes/none.toml"], "--scene"),
    (["hook-fig6", "--figure-only", "--out", "results/none.nc"], "--out"),
    (["hook-figure", "fig9"], "fig9"),
    (["hook-figure", "fig7", "--results", "results/none"], "--results"),
    (["hook-length-branches", "--workers", "0"], "--workers"),
    (["hook-length-branches", "--lengths", "0"], "--lengths"),
    (["hook-length-branches", "--results", "results/none"], "--results"),
    (["hook-length-branches", "--results", "sweeps"], "hook-thresholds.nc"),
    (["hook-thresholds", "--workers", "0"], "--workers"),
    (["hook-validate", "--along", "radius"], "--along"),
    (["branch-validate", "results/branch-coarse.nc", "--index", "1", "--along", "x"],
     "--along"),
    (["branch-floquet", "results/none.nc"], "no such file"),
    (["branch-floquet", "results/branch-coarse.nc", "--index", "999"], "--index"),
    (["branch-floquet", "results/branch-coarse.nc", "--nev", "1"], "--nev"),
    (["branch-measures", "results/none.nc"], "no such file"),
    (["branch-measures", "results/branch-coarse.nc", "--index", "-1"], "--index"),
    (["hook-protocol", "--run", "results/none.nc"], "--run"),
    (["hook-protocol", "--branch", "results/none.nc"], "--branch"),
    (["hook-protocol", "--out", "README.md/x.json"], "--out"),
    # the branch commands
    (["branch", BRANCH, "--steps", "4"], "--steps"),
    (["branch", BRANCH, "--range", "1000", "1000"], "--range"),
    (["branch", "sweeps/scenes/none.toml"], "no such file"),
    (["branch", BRANCH, "--max-orbits", "0"], "--max-orbits"),
    (["branch", BRANCH, "--out", "README.md/x.nc"], "--out"),
    (["branch", BRANCH, "--past-fold", "-1"], "--past-fold"),
    (["branch", BRANCH, "--floquet-every", "0"], "--floquet-every"),
    (["branch", BRANCH, "--angle-range", "100", "50"], "--angle-range"),
    (["branch", BRANCH, "--time", "0.1"], "--time"),
    (["branch", "--from-run", "results/none.nc"], "no such file"),
    (["branch", BRANCH, "--from-run", "results/none.nc"], "--from-run"),
    (["branch"], "SCENE"),
    (["branch-validate", "results/branch-coarse.nc"], "--index"),
    (["branch-validate", "results/branch-coarse.nc", "--index", "999"], "--index"),
    (["branch-validate", "results/branch-coarse.nc", "--index", "1", "--frac", "0"], "--frac"),
    (["branch-validate", "results/branch-coarse.nc", "--index", "1", "--t-max", "-1"],
     "--t-max"),
    (["branch-validate", "results/branch-coarse.nc", "--index", "1", "--rtol", "0"], "--rtol"),
    (["branch-validate", "results/branch-coarse.nc", "--index", "1", "--steps", "0"],
     "--steps"),
    (["branch-validate", "results/branch-coarse.nc", "--index", "1", "--out",
      "README.md/x.json"], "--out"),
    (["branch-validate", "results/none.nc", "--index", "1"], "no such file"),
    (["branch-figure", "results/none.nc"], "no such file"),
    (["branch-figure", "results/branch-coarse.nc", "--out", "README.md/x"], "--out"),
    (["diagram", "sweeps/diagrams/whirling.toml", "--workers", "0"], "--workers"),
    (["diagram", "sweeps/diagrams/whirling.toml", "--figure", "README.md/x"], "--figure"),
    (["diagram", "sweeps/scenes/none.toml"], "no such file"),
    (["diagram", "sweeps/scenes/whirling.toml"], "[diagram]"),
    (["diagram-check", "sweeps/diagrams/whirling.toml", "--hold", "0"], "--hold"),
    (["diagram-check", "sweeps/diagrams/whirling.toml", "--cf", "-1"], "--cf"),
    (["cf-curve", "bending", "--workers", "0"], "--workers"),
    (["cf-curve", "nope"], "no such study"),
    (["cf-curve", "bending", "--results", "README.md"], "--results"),
    (["cf-check", "bending", "--at", "-1"], "--at"),
    (["cf-check", "bending", "--at", "0.0035", "--cf", "0"], "--cf"),
    (["cf-check", "bending", "--at", "0.0043"], "not a point"),
    (["cf-check", "nope", "--at", "0.0035"], "no such study"),
    # a command that does not exist
    (["bogus"], "bogus"),
]


@pytest.fixture
def no_work(monkeypatch):
    """Every entry point that starts work fails the test (rc 1, 'internal error') if called."""
    import pipeline.studies.hook as hook
    import pipeline.studies.whirling as whirling
    import pipeline.sweeps.execute as execute
    import solver.bifurcation.hopf as hopf
    import solver.bifurcation.steady as steady
    import solver.integrators.step_limit as step_limit
    import solver.run as run

    def started(*a, **k):
        raise AssertionError("work started before the options were checked")

    for mod, name in ((run, "simulate"), (step_limit, "estimate"), (step_limit, "preflight"),
                      (steady, "steady_state"), (hopf, "hopf_point"),
                      (execute, "run_sweep"), (execute, "execute_run"),
                      (whirling, "fig2_runs"), (hook, "run_fig6"), (hook, "study_cube"),
                      (hook, "fig7_figure")):
        monkeypatch.setattr(mod, name, started)
    import pipeline.reports.accuracy as accuracy
    import pipeline.reports.stiff_cases as stiff

    monkeypatch.setattr(accuracy, "accuracy_report", started)
    monkeypatch.setattr(stiff, "stability_table", started)
    import pipeline.studies.branch as branch
    import pipeline.studies.diagram as diagram
    import solver.bifurcation.continuation as continuation
    import solver.bifurcation.from_run as from_run

    for mod, name in ((branch, "run_branch"), (branch, "validate_orbit"),
                      (branch, "branch_figure"), (continuation, "hopf_start"),
                      (from_run, "orbit_from_state"), (diagram, "run_diagram"),
                      (diagram, "ramp_down"), (diagram, "diagram_figure")):
        monkeypatch.setattr(mod, name, started)
    import pipeline.studies.cf_curve as cf_curve
    import solver.bifurcation.fold_curve as fold_curve

    for mod, name in ((cf_curve, "run_curve"), (fold_curve, "follow"),
                      (fold_curve, "relocate")):
        monkeypatch.setattr(mod, name, started)


def test_every_bad_option_is_one_line_before_any_work(no_work, capsys, monkeypatch):
    """The walk: len(BAD) bad values over every command, each exit 2 and one stderr line."""
    monkeypatch.chdir(ROOT)
    failures = []
    for argv, word in BAD:
        try:
            rc = main(argv)
        except SystemExit as exc:  # argparse's errors
            rc = exc.code
        out, err = capsys.readouterr()
        lines = err.strip().splitlines()
        if rc != 2 or len(lines) != 1 or word not in lines[0] or "Traceback" in err:
            failures.append((argv, rc, err.strip()))
    assert not failures, "\n".join(map(str, failures))
    assert len(BAD) >= 80


def test_run_output_path_is_checked_before_the_run(tmp_path):
    """The issue's case through the console script: the run is not computed first."""
    r = subprocess.run([str(ROOT / ".venv/bin/whirl"), "run", "sweeps/scenes/whirling.toml",
                        "--set", "time.t_end=0.03", "--out", "README.md/x.nc"], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "README.md" in r.stderr
    assert "|lambda|" not in r.stdout + r.stderr  # not even the step-limit preflight


def test_out_file_accepts_missing_folders_and_refuses_files(tmp_path):
    from pipeline.cli.checks import out_dir, out_file
    from solver.config import ConfigError

    assert out_file(tmp_path / "a" / "b" / "c.nc") == tmp_path / "a" / "b" / "c.nc"
    assert not (tmp_path / "a").exists()  # checking makes nothing
    (tmp_path / "f").write_text("x")
    for bad in (tmp_path / "f" / "c.nc", tmp_path / "f" / "d" / "c.nc", tmp_path):
        with pytest.raises(ConfigError):
            out_file(bad)
    out_dir(tmp_path / "new" / "sub", "--out-dir")
    with pytest.raises(ConfigError):
        out_dir(tmp_path / "f", "--out-dir")


# ---- item 3: a --set that replaces a partner key the scene had set ----------------------


def _notices(path, sets):
    from solver.config import load_scene

    said = []
    scene = load_scene(path, sets, notice=said.append)
    return scene, said


def test_set_that_replaces_the_scenes_schedule_says_so():
    scene, said = _notices(ROOT / "sweeps/scenes/vibrio.toml", ["motor.frequency=500"])
    assert len(said) == 1 and "motor.schedule" in said[0] and "relaxed" in said[0]
    assert [e["hook"] for e in scene.motor.schedule] == ["loaded"]  # the rule stays
    # a key the scene did not set, or one an earlier --set gave: no notice
    assert _notices(ROOT / "sweeps/scenes/vibrio.toml", ["motor.schedule=[{start = 0.0, "
                    "frequency = 500.0, hook = 'relaxed'}]", "motor.frequency=400"])[1] == []
    assert _notices(ROOT / COARSE, ["motor.frequency=500"])[1] == []
    assert _notices(ROOT / COARSE, ["time.t_end=0.01"])[1] == []


def test_every_partner_replacement_is_announced(tmp_path):
    from solver.config import PARTNERS

    value = {"schedule": "[{start = 0.0, frequency = 900.0, hook = 'loaded'}]",
             "frequency": "900.0", "eps": "0.3", "pitch": "1.6", "helix_angle": "30.0",
             "tilt_curvature": "0.05", "tilt_angle": "5.0", "eps_over_ds": "4.0"}
    for (sec, key), others in PARTNERS.items():
        for other in others:
            f = tmp_path / f"{sec}-{other}.toml"
            f.write_text(f"[{sec}]\n{other} = {value[other]}\n")
            _, said = _notices(f, [f"{sec}.{key}={value[key]}"])
            assert len(said) == 1 and f"{sec}.{other}" in said[0], (sec, key, other, said)


def test_notice_is_one_stderr_line_of_the_command(tmp_path):
    r = subprocess.run([str(ROOT / ".venv/bin/whirl"), "step-limit", "sweeps/scenes/vibrio.toml",
                        "--set", "motor.frequency=500", "--krylov", "4"],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    notes = [ln for ln in r.stderr.splitlines() if "notice" in ln]
    assert len(notes) == 1 and "motor.schedule" in notes[0]


# ---- item 1: rerun of a Hopf cube and the branch cube's refusal ------------------------


def test_branch_cube_rerun_resolves_one_orbit(capsys):
    """`whirl rerun` on a branch cube re-solves the orbit from its state and a period 0.1 %
    off: back to the stored period (to 1e-6) and state (1e-5 um), residual <= 1e-9; a bad
    selection is one line."""
    cube = str(ROOT / "results" / "branch-coarse.nc")
    assert main(["rerun", cube, "--where", "orbit=12"]) == 0
    out = capsys.readouterr().out
    assert "same orbit" in out and "DIFFERENT" not in out
    for bad in (["--where", "orbit=99"], ["--where", "a=1"]):
        assert main(["rerun", cube, *bad]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--where" in err[0]
