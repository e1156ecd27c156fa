"""whirl query and whirl rerun on a small grid cube (built once, on an in-process cluster)."""

import io
import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "sweeps" / "scenes" / "coarse.toml"


@pytest.fixture(scope="module")
def cube(tmp_path_factory):
    from distributed import Client, LocalCluster

    from pipeline.sweeps.cube import build_cube
    from pipeline.sweeps.execute import run_sweep
    from pipeline.sweeps.spec import load_sweep
    from pipeline.sweeps.store import write_atomic

    tmp = tmp_path_factory.mktemp("query")
    p = tmp / "tiny.toml"
    p.write_text(f"""
[sweep]
scene = "{SCENE}"
mode = "grid"
[axes]
"motor.frequency" = [300.0, 4000.0]
"moduli.a" = [0.025, 0.05]
[horizon]
t_ref = 0.02
scaling = "fixed"
""")
    sweep = load_sweep(p)
    with (
        LocalCluster(
            n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        out = run_sweep(sweep, client=client, results=tmp / "results")
    path = tmp / "results" / "tiny.nc"
    write_atomic(build_cube(sweep, out), path)
    return path


def whirl(*args):
    return subprocess.run(
        [sys.executable, "-m", "pipeline.cli.main", *map(str, args)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_cube_layout(cube):
    ds = xr.open_dataset(cube)
    assert ds["label"].dims == ("omega", "a") and ds["label"].dtype.kind == "i"
    assert ds["omega"].attrs["units"] == "Hz" and ds["a"].attrs["scene_key"] == "moduli.a"
    assert ds["omega_c"].dims == ("a",)
    assert (ds["omega_c_lo"] == 300.0).all() and (ds["omega_c_hi"] == 4000.0).all()
    assert "config_toml" in ds and "[moduli]" in str(ds["config_toml"].values[0, 0])
    assert ds["fit_m_a"].attrs["paper_m"] == pytest.approx(0.9472)


def test_query_table_csv_json(cube):
    r = whirl("query", cube)
    assert r.returncode == 0, r.stderr
    assert "twirling" in r.stdout and "overwhirling" in r.stdout and "omega_c" in r.stdout
    r = whirl(
        "query",
        cube,
        "--where",
        "a=0.05",
        "--var",
        "label",
        "--var",
        "final_axis_angle",
        "--format",
        "csv",
    )
    df = pd.read_csv(io.StringIO(r.stdout))
    assert list(df.columns) == ["omega", "label", "final_axis_angle"]
    assert df["label"].tolist() == ["twirling", "overwhirling"]
    r = whirl("query", cube, "--where", "a=0.025,omega=4000", "--format", "json")
    rows = json.loads(r.stdout)
    assert len(rows) == 1 and rows[0]["label"] == "overwhirling"


@pytest.mark.parametrize(
    "args,msg",
    [
        (["--where", "a=0.07"], "--where a=0.07: not on the axis"),
        (["--where", "zeta=1"], "--where zeta: unknown"),
        (["--var", "nope"], "--var nope: unknown variable"),
        (["--where", "a"], "must be name=value"),
    ],
)
def test_query_errors_are_one_line(cube, args, msg):
    r = whirl("query", cube, *args)
    assert r.returncode == 2 and msg in r.stderr and r.stderr.count("\n") == 1


def test_query_missing_cube(tmp_path):
    r = whirl("query", tmp_path / "none.nc")
    assert r.returncode == 2 and "no such file" in r.stderr


def test_rerun_one_point_and_compare(cube, tmp_path):
    out = tmp_path / "rerun.nc"
    r = whirl("rerun", cube, "--where", "a=0.05,omega=300", "--out", out)
    assert r.returncode == 0, r.stderr
    assert "label agrees" in r.stdout
    ds = xr.open_dataset(out)
    assert ds.attrs["label"] == "twirling" and ds.attrs["rerun_of"] == str(cube)
    r = whirl("rerun", cube, "--where", "a=0.05")
    assert r.returncode == 2 and "selects 2 runs" in r.stderr
