"""The `whirl run` command: output file, attributes, bad input (issue 2, test 10)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from pipeline.cli.main import main
from solver.config import scene_from_toml

ROOT = Path(__file__).resolve().parent.parent
COARSE_SET = [
    "--set", "rod.ds=0.0625", "--set", "rod.filament_length=3.0", "--set", "time.dt=1e-7",
    "--set", "time.t_end=3e-4", "--set", "time.output_interval=1e-4",
]


def write_scene(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def run_cli(args, capsys):
    code = main(args)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_run_writes_labelled_netcdf(tmp_path, capsys):
    out = tmp_path / "r.nc"
    code, stdout, err = run_cli(
        ["run", str(ROOT / "sweeps/scenes/table1.toml"), *COARSE_SET, "--out", str(out)], capsys)
    assert code == 0, err
    ds = xr.open_dataset(out)
    assert ds.time.attrs["units"] == "s"
    for v in ("tip", "axis_angle", "axis_curvature", "elastic_energy"):
        assert "units" in ds[v].attrs and "long_name" in ds[v].attrs
    assert ds.tip.dims == ("time", "xyz")
    assert ds.sizes["time"] == 4
    assert "X" not in ds  # full output only when asked
    assert ds.attrs["status"] == "ok"
    assert ds.attrs["steps"] == 3000
    assert ds.attrs["wall_time_s"] > 0
    assert ds.attrs["code_version"]
    scene = scene_from_toml(ds.attrs["config_toml"])  # the stored configuration re-runs
    assert scene.rod.ds == 0.0625 and scene.time.t_end == 3e-4
    assert not list(tmp_path.glob(".*tmp"))
    ds.close()


def test_full_output_has_positions_and_triads(tmp_path, capsys):
    out = tmp_path / "full.nc"
    code, _, err = run_cli(["run", str(ROOT / "sweeps/scenes/table1.toml"), *COARSE_SET,
                            "--set", "output.full=true", "--out", str(out)], capsys)
    assert code == 0, err
    with xr.open_dataset(out) as ds:
        assert ds.X.dims == ("time", "point", "xyz") and ds.X.attrs["units"] == "um"
        assert ds.D.shape == (4, 49, 3, 3)
        assert np.allclose(ds.X.values[0, 0], 0.0)


BAD = [
    ("[moduli]\na = -0.05\n", "moduli.a", "positive"),
    ("[moduli]\na3 = 0\n", "moduli.a3", "positive"),
    ("[moduli]\nb3 = -2.0\n", "moduli.b3", "positive"),
    ("[moduli]\nhook_a_relaxed = 0.0\n", "moduli.hook_a_relaxed", "positive"),
    ("[fluid]\nmu = 0\n", "fluid.mu", "positive"),
    ("[fluid]\neps = -0.1\n", "fluid.eps", "positive"),
    ("[rod]\nds = 0\n", "rod.ds", "positive"),
    ("[time]\ndt = -1e-8\n", "time.dt", "positive"),
    ("[rod]\nhook_length = 5.0\n", "rod.hook_length", "shorter"),
    ("[rod]\nds = 2.5\nfilament_length = 3.0\n", "rod.ds", "at least 3"),
    ("[rod]\nradiuss = 0.1\n", "rod.radiuss", "unknown key"),
    ("[rodd]\nds = 0.1\n", "rodd", "unknown section"),
    ('[rod]\nds = "small"\n', "rod.ds", "must be a number"),
    ("[output]\nfull = 1\n", "output.full", "boolean"),
    ('[rod]\nhandedness = "up"\n', "rod.handedness", "one of"),
    ('[time]\nintegrator = "magic"\n', "time.integrator", "unknown integrator"),
    ("[motor]\nfrequency = 100.0\nschedule = [[0.0, 100.0]]\n", "motor.schedule", "not both"),
    ("[motor]\nschedule = [[0.1, 100.0]]\n", "motor.schedule[0].start", "must be 0"),
    ("[rod\nds = 1\n", "not valid TOML", ""),
]


@pytest.mark.parametrize("text,key,why", BAD)
def test_bad_configuration_is_rejected(tmp_path, capsys, text, key, why):
    scene = write_scene(tmp_path, text)
    out = tmp_path / "out.nc"
    code, stdout, err = run_cli(["run", str(scene), "--out", str(out)], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert key in lines[0] and why in lines[0]
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [scene]


def test_bad_set_override_and_missing_file(tmp_path, capsys):
    out = tmp_path / "o.nc"
    code, _, err = run_cli(["run", str(ROOT / "sweeps/scenes/table1.toml"),
                            "--set", "rod.ds", "--out", str(out)], capsys)
    assert code == 2 and "section.key=value" in err and not out.exists()
    code, _, err = run_cli(["run", str(tmp_path / "nope.toml"), "--out", str(out)], capsys)
    assert code == 2 and "no such file" in err and len(err.strip().splitlines()) == 1


def test_console_script_exit_code_and_one_line(tmp_path):
    """Through a real subprocess: no traceback, exit code 2, one line on stderr."""
    scene = write_scene(tmp_path, "[fluid]\nmu = -1.0\n")
    proc = subprocess.run([sys.executable, "-m", "pipeline.cli.main", "run", str(scene),
                           "--out", str(tmp_path / "x.nc")], capture_output=True, text=True,
                          cwd=ROOT)
    assert proc.returncode == 2
    assert proc.stderr.strip() == "whirl: error: fluid.mu: must be positive, got -1.0"
    assert not (tmp_path / "x.nc").exists()


def test_shipped_scenes_validate():
    from solver.config import load_scene

    for name in ("table1", "vibrio", "relax"):
        s = load_scene(ROOT / "sweeps" / "scenes" / f"{name}.toml")
        assert s.n_points >= 3
    v = load_scene(ROOT / "sweeps/scenes/vibrio.toml")
    assert v.n_hook == 3 and v.motor.schedule[1]["hook"] == "loaded"
    assert load_scene(ROOT / "sweeps/scenes/table1.toml").n_hook == 0


def test_integrators_command_lists_euler(capsys):
    code, out, _ = run_cli(["integrators"], capsys)
    assert code == 0 and out.splitlines()[0].startswith("euler")


def test_internal_error_is_one_line_not_a_traceback(capsys, monkeypatch):
    import pipeline.cli.main as cli
    import pipeline.cli.scene as scene_cmds

    def boom(args):
        raise RuntimeError("kaboom")

    monkeypatch.setattr(scene_cmds, "cmd_integrators", boom)
    code = cli.main(["integrators"])
    err = capsys.readouterr().err
    assert code == 1
    assert err.count("\n") == 1 and "internal error: RuntimeError: kaboom" in err


@pytest.mark.parametrize("override, key", [
    ("rod.filament_length=1e9", "rod.filament_length: the rod has 3.2e+10 points"),
    ("rod.ds=0.0001", "rod.ds: the rod has 4.5e+04 points"),
])
def test_scene_beyond_reach_is_one_line(tmp_path, capsys, override, key):
    """A rod too large for the solver is refused before anything is allocated (issue 9)."""
    out = tmp_path / "r.nc"
    code, _, err = run_cli(["run", str(ROOT / "sweeps/scenes/table1.toml"), "--set", override,
                            "--out", str(out)], capsys)
    assert code == 2 and err.count("\n") == 1 and key in err and "20001 points" in err
    assert not out.exists()


def test_memory_estimate_names_the_key(monkeypatch):
    """The memory guard: full output beyond the budget names output.full; a dense Jacobian
    adds 3 (6M)^2 doubles (an implicit integrator or the bifurcation tools ask for it)."""
    from solver.config import ConfigError, load_scene
    from solver.reach import check_reach, dense_jacobian_bytes

    assert dense_jacobian_bytes(145) == pytest.approx(3 * 870**2 * 8)
    monkeypatch.setenv("WHIRL_MEMORY_LIMIT", "1e6")
    with pytest.raises(ConfigError, match="^output.full: 145 points need"):
        load_scene(ROOT / "sweeps/scenes/table1.toml", ["output.full=true", "time.t_end=1.0"])
    monkeypatch.setenv("WHIRL_MEMORY_LIMIT", "1e7")
    scene = load_scene(ROOT / "sweeps/scenes/table1.toml")
    check_reach(scene)  # 145 points fit in 10 MB without the Jacobian ...
    with pytest.raises(ConfigError, match="dense Jacobian"):
        check_reach(scene, dense_jacobian=True)  # ... but not with its 18 MB
