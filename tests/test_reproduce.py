"""The reproduction's analysis: HB/CF brackets from a tilt-bisection cube, report writing."""

import json

import numpy as np
import xarray as xr

from pipeline.studies import whirling as reproduce


def _bifurcation_cube(path):
    om = np.array([900.0, 1050.0, 1200.0, 1350.0, 1500.0])
    crit = np.array([np.nan, 0.3, 0.12, 0.04, np.nan])
    lo = crit * 0.95
    hi = crit * 1.05
    status = np.array(["above_upper", "converged", "converged", "soft", "below_lower"])
    ds = xr.Dataset(
        {
            "tilt_c": ("omega", crit, {"units": "um-1"}),
            "tilt_c_lo": ("omega", lo),
            "tilt_c_hi": ("omega", hi),
            "tilt_c_status": ("omega", status),
        },
        coords={"omega": ("omega", om, {"units": "Hz"})},
        attrs={"bisect_json": json.dumps({"lower": 0.0125, "upper": 0.4}), "runs": 20,
               "runs_wall_time_s": 120.0},
    )
    ds.to_netcdf(path)


def test_hb_and_cf_are_bracketed_where_the_critical_tilt_appears_and_vanishes(tmp_path):
    cube = tmp_path / "bif.nc"
    _bifurcation_cube(cube)
    s = reproduce.bifurcation_summary(cube, tmp_path / "none.nc")
    assert s["CF"] == (900.0, 1050.0)  # twirls at every tilt at 900, a critical tilt at 1050
    assert s["HB"] == (1350.0, 1500.0)  # a critical tilt at 1350, overwhirls from 0.0125 at 1500
    assert s["runs"] == 20
    assert "branch_omega" not in s


def test_fig5_and_report_from_stored_cubes(tmp_path, monkeypatch):
    monkeypatch.setattr(reproduce, "RESULTS", tmp_path)
    monkeypatch.setattr(reproduce, "FIGURES", tmp_path / "figures")
    _bifurcation_cube(tmp_path / "bifurcation.nc")
    out = reproduce.fig5_figure(out=tmp_path / "figures" / "fig5")
    assert out.exists() and out.with_suffix(".pdf").exists()
    md = reproduce.write_reproduction(tmp_path / "REPRODUCTION.md").read_text()
    assert "CF between 900 and 1050 Hz; HB between 1350 and 1500 Hz" in md
    assert "| bending modulus a | 0.9472 | not run |" in md
