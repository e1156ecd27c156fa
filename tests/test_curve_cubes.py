"""The committed Hopf-curve cubes (results/curve-<study>.nc, `make maps`) against the committed
pointwise Hopf cubes (results/<study>-hopf.nc): at every pointwise grid point the curve has a
point at that very p, and omega_HB agrees within 0.1 % (issue 29's acceptance; the curves'
tolerance is 1e-6); the crossing frequency too; every variable has units and long_name; the
sign of l1 is decided (|l1| > 2 x its error) wherever the cube says sub- or supercritical.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.studies.maps import STUDIES
from pipeline.sweeps.query import load_if_exists as _open

RESULTS = Path(__file__).resolve().parents[1] / "results"
PRESENT = [s for s in STUDIES if (RESULTS / f"curve-{s}.nc").is_file()]


@pytest.mark.parametrize("study", PRESENT)
def test_curve_meets_the_pointwise_cube(study):
    from pipeline.sweeps.spec import alias

    cv = _open(RESULTS / f"curve-{study}.nc")
    hp = _open(RESULTS / f"{study}-hopf.nc")
    pname = alias(cv.attrs["curve_key"])
    others = list(json.loads(cv.attrs["axes"]))
    worst = 0.0
    for idx in np.ndindex(*[cv.sizes[d] for d in others]):
        sel = {d: cv[d].values[i] for d, i in zip(others, idx, strict=True)}
        c = cv.sel(sel) if sel else cv
        h = hp.sel(sel) if sel else hp
        p = c[pname].values
        for x in np.atleast_1d(h[pname].values):
            j = np.where(np.isfinite(p) & (np.abs(p - x) <= 1e-9 * x))[0]
            assert j.size == 1, f"{study} {sel}: no curve point at {pname} = {x}"
            hw = float(h["omega_hb"].sel({pname: x}))
            rel = abs(float(c["omega_hb"].values[j[0]]) - hw) / hw
            worst = max(worst, rel)
            hc = float(h["crossing_frequency"].sel({pname: x}))
            assert abs(float(c["crossing_frequency"].values[j[0]]) - hc) <= 1e-3 * hc
    assert worst <= 1e-3, f"{study}: {worst:.2e}"


@pytest.mark.parametrize("study", PRESENT)
def test_curve_cube_units_and_decided_signs(study):
    cv = _open(RESULTS / f"curve-{study}.nc")
    for v in cv.data_vars:
        assert "units" in cv[v].attrs and "long_name" in cv[v].attrs, v
    crit = cv["criticality"].values
    conf = cv["lyapunov_sign_confidence"].values
    decided = np.isin(crit, (-1, 1))
    assert np.all(conf[decided] > 2.0)
    assert np.all(np.sign(cv["lyapunov"].values[crit == 1]) > 0)
    assert cv.attrs["code_version"] and "dirty" not in cv.attrs["code_version"]
