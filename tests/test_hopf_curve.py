"""The Hopf curve (solver.bifurcation.hopf_curve) and its sweep mode (pipeline.sweeps.curve).

On sweeps/scenes/branch_coarse.toml (49 points): the curve in moduli.a through three
pointwise Hopf points (solver.bifurcation.hopf.hopf_point, computed here independently
from the untilted helix) agrees with them within 1e-4 relative; l1 along it agrees with the
pointwise l1 and its sign is decided; in fluid.mu the Stokes identity omega_HB mu = const
holds along the curve; the Bautin refinement finds a known zero of l1; a segment stored
point by point resumes after its last stored point; the cube has units and long_name on
every variable and reads through `whirl query` and the API; bad [curve] tables are one
line, exit 2, no file.
"""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from solver.bifurcation import hopf_curve as hc
from solver.bifurcation.frame import with_value
from solver.bifurcation.hopf import hopf_point
from solver.config import scene_from_toml

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "sweeps" / "scenes" / "branch_coarse.toml"


@pytest.fixture(scope="module")
def scene():
    return scene_from_toml(SCENE.read_text(), name="branch_coarse")


@pytest.fixture(scope="module")
def curve(scene):
    """The curve in moduli.a from 0.005 to 0.01 through 0.006, 0.008 and 0.01."""
    return hc.follow(scene, "moduli.a", 0.005, 0.01, through=(0.006, 0.008, 0.01),
                     guess=730.0, h0=0.1)


def test_curve_through_pointwise_hopf_points(scene, curve):
    assert curve.end == "reached"
    got = {p.p: p for p in curve.points}
    for a in (0.006, 0.008, 0.01):
        # the pointwise Hopf point from the untilted helix, guess scaled like omega ~ a
        hp = hopf_point(with_value(scene, "moduli.a", a), guess=730.0 * a / 0.005)
        pt = got[a]  # landed on exactly
        assert pt.start != "anchor"  # reached by continuation, not solved afresh
        assert abs(pt.omega_hb - hp.omega_hb) <= 1e-4 * hp.omega_hb
        assert abs(pt.crossing_frequency - hp.crossing_frequency) <= 1e-4 * hp.crossing_frequency
        # same difference step (0.02) as the pointwise l1, from another Newton path: measured
        # 0.35 % apart at a = 0.008 against a step spread of 0.26 % (module doc)
        assert abs(pt.lyapunov - hp.lyapunov) <= max(2 * pt.lyapunov_error,
                                                     5e-3 * abs(hp.lyapunov))
        assert pt.lyapunov > 0 and pt.sign_confidence > 2.0  # subcritical, sign decided
        assert pt.rightmost


def test_curve_is_cheap_per_point(curve):
    """A continued point costs a few growth-rate evaluations (pointwise: 8 and more)."""
    cont = [p for p in curve.points if p.start != "anchor"]
    assert len(cont) >= 4
    assert max(p.evaluations for p in cont) <= 4
    assert all(abs(p.omega_hb - p.predicted) < 0.01 * p.omega_hb for p in cont)


def test_stokes_identity_along_mu(scene):
    """Stokes flow: mu enters only through mu omega, so omega_HB(mu) mu is constant."""
    seg = hc.follow(scene, "fluid.mu", 1e-6, 3e-6, guess=1016.0, h0=0.3)
    prod = [p.omega_hb * p.p for p in seg.points]
    assert seg.end == "reached" and len(prod) >= 3
    assert max(prod) - min(prod) <= 2e-6 * prod[0]


def test_bautin_refinement_finds_the_zero(monkeypatch, scene):
    """Regula falsi on l1(ln p): with l1 = k ln(p / p*) (p* = 0.0071) it lands on p*."""
    p_star = 0.0071

    def fake_locate(sc, w, start, lam, slope, rtol, label="", predicted=math.nan):
        p = sc.moduli.a
        l1 = 1e-5 * math.log(p / p_star) + 3e-6 * math.log(p / p_star) ** 2
        return hc.CurvePoint(p=math.nan, omega_hb=w, crossing_frequency=1.0,
                             precession_frequency=1.0, growth_slope=0.1, lyapunov=l1,
                             lyapunov_fine=l1, lyapunov_error=1e-12, rightmost=True,
                             residual=0.0, newton_iterations=0, evaluations=1, start=label,
                             predicted=w, wall_time_s=0.0, cpu_time_s=0.0)

    monkeypatch.setattr(hc, "locate", fake_locate)
    a = fake_locate(with_value(scene, "moduli.a", 0.006), 900.0, None, 1j, 0.1, 1e-6)
    b = fake_locate(with_value(scene, "moduli.a", 0.009), 1300.0, None, 1j, 0.1, 1e-6)
    a.p, b.p = 0.006, 0.009
    bt = hc.bautin(scene, "moduli.a", a, b, ptol=1e-4)
    assert bt.start == "bautin"
    assert abs(bt.p / p_star - 1.0) <= 1e-3


SMALL = textwrap.dedent(f"""
    [sweep]
    scene = "{SCENE}"
    mode = "continuation"
    [curve]
    key = "moduli.a"
    range = [0.0065, 0.0075]
    anchors = [0.007]
    through = [0.0072]
    guess = 1000.0
    step = 0.05
    """)


def test_segment_resumes_and_cube(tmp_path):
    from pipeline.sweeps import curve as cv
    from pipeline.sweeps.curve_cube import build_curve_cube
    from pipeline.sweeps.spec import load_sweep

    f = tmp_path / "curve-small.toml"
    f.write_text(SMALL)
    sweep = load_sweep(f)
    segs = cv.segments(sweep)
    assert [(s["p0"], s["p_end"]) for s in segs] == [(0.007, 0.0065), (0.007, 0.0075)]
    folder = tmp_path / "curve"
    first = [cv.segment_task(s, str(folder)) for s in segs]
    d = folder / segs[1]["hash"]
    stored = sorted(d.glob("[0-9]*.nc"))
    assert len(stored) == len(first[1]["points"]) >= 3
    stored[-1].unlink()  # as if killed before the last point and the end
    (d / "end.json").unlink()
    again = cv.segment_task(segs[1], str(folder))
    assert again["n_stored"] == len(stored) - 1 and again["n_computed"] == 1
    for x, y in zip(first[1]["points"], again["points"], strict=True):
        assert abs(x["omega_hb"] - y["omega_hb"]) <= 1e-9 * x["omega_hb"]
    ds = build_curve_cube(sweep, {"segments": [first[0], again], "code_version": "t",
                                  "wall_time_s": 1.0})
    for v in ds.data_vars:
        assert "units" in ds[v].attrs and "long_name" in ds[v].attrs, v
    assert ds.attrs["sweep_mode"] == "continuation" and ds.attrs["bautin_points"] == 0
    assert ds["anchor_agreement"].item() <= 1e-6
    assert ds["a"].values.tolist() == sorted(ds["a"].values.tolist())
    out = tmp_path / "curve-small.nc"
    ds.to_netcdf(out)
    q = subprocess.run([sys.executable, "-m", "pipeline.cli", "query", str(out), "--where",
                        "a=0.0072", "--var", "omega_hb", "--format", "csv"],
                       capture_output=True, text=True, cwd=ROOT)
    assert q.returncode == 0, q.stderr
    w = float(q.stdout.strip().splitlines()[-1].split(",")[-1])
    assert abs(w - float(ds["omega_hb"].where(abs(ds["a"] - 0.0072) < 1e-12, drop=True)
                         .item())) <= 1e-6 * w
    _check_reproduction_and_figure(ds, tmp_path)


def _check_reproduction_and_figure(ds, tmp_path):
    """The study lines carry the fit over the through span (checked against numpy's own
    least squares on the cube's points) and the state diagram is drawn as PNG and PDF."""
    import numpy as np

    from pipeline.studies import maps

    ds.attrs["sweep_name"] = "curve-bending"  # as the Fig. 3a curve: one table row
    res = tmp_path / "results"
    res.mkdir()
    ds.to_netcdf(res / "curve-bending.nc")
    a, w = ds["a"].values, ds["omega_hb"].values
    k = np.isfinite(a)
    m = np.polyfit(np.log(a[k]), np.log(w[k]), 1)[0]  # through = [0.0072]: the whole curve
    lines = maps.reproduction_lines(res)
    row = [r for r in lines if r.startswith("| Fig. 3a a |")]
    assert len(row) == 1 and f"{m:.4f}" in row[0], (m, row)
    assert "Bautin points (sign changes of l1) found: 0." in lines
    out = maps.state_figure(ds, tmp_path / "figures" / "state-bending.png")
    assert [p.suffix for p in out] == [".png", ".pdf"] and all(p.stat().st_size > 0 for p in out)


@pytest.mark.parametrize("change, says", [
    ('range = [0.0075, 0.0065]', "curve.range"),
    ('key = "motor.frequency"', "curve.key"),
    ('through = [0.0072]\nstart = "sideways"', "curve.start"),
    ('anchors = [0.01]', "curve.anchors"),
])
def test_bad_curve_table_is_one_line(tmp_path, change, says):
    text = SMALL
    k = change.split(" =")[0]
    text = "\n".join(line for line in text.splitlines() if not line.startswith(k + " ="))
    text = text.replace("[curve]", "[curve]\n" + change)
    f = tmp_path / "bad.toml"
    f.write_text(text)
    r = subprocess.run([sys.executable, "-m", "pipeline.cli", "map", str(f), "--results",
                        str(tmp_path / "res")], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and says in r.stderr, r.stderr
    assert not (tmp_path / "res").exists() or not any((tmp_path / "res").rglob("*.nc"))
