"""The figures README.md quotes, read from the committed results they come from (issue 31), so that
a regenerated result cannot leave the README behind: each row of FIGURES is (the README's text
with the figure, the results file, how to compute the text from it). The complete diagram's
figures (CF, the band, HB, the connection, the ramp-down check) come from
results/diagram-whirling*.nc, the CF curves' from results/cf-*.nc. Also: the scene-key table is
`whirl schema`'s.
"""

import re
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
DS = 0.03125  # um, the hook studies' ds


def _cube(name, var, **sel):
    with xr.open_dataset(ROOT / "results" / name) as ds:
        return ds[var].sel(**sel) if sel else ds[var].load()


def _accuracy(level: str, nth: int) -> str:
    """The wall-time ratio of results/accuracy.md's nth line (0: at t_end, 1: over the
    outputs) at an error level ('euler', '0.001', '1e-06'), at ds = 0.03125 um."""
    text = [t for t in (ROOT / "results" / "accuracy.md").read_text().splitlines()
            if t.startswith("- ds = 0.03125 um")]  # Table I's resolution, not ds x 2
    if level == "euler":
        rows = [t for t in text if "vs euler" in t and "**" in t]
    else:
        rows = [t for t in text if f"<= {level} L" in t and "vs rkc2" in t and "**" in t]
    return re.search(r"\*\*([0-9.]+x)\*\*", rows[nth]).group(1)


def _omega_c():
    vals = _cube("bending.nc", "omega_c").values
    return "omega_c = " + ", ".join(f"{v:.0f}" for v in vals) + " Hz"


def _fit():
    m, lo, hi = (float(_cube("bending.nc", v)) for v in ("fit_m_a", "fit_m_lo_a", "fit_m_hi_a"))
    return f"fit m = {m:.3f} [{lo:.3f}, {hi:.3f}]"


def _hook(n_ds):
    ang = _cube("hook-length.nc", "bk_max_angle")
    i = int(np.argmin(np.abs(ang["L_h"].values - n_ds * DS)))
    return f"{float(ang.values[i]):.1f} degrees\nat 8 ds" if n_ds == 8 else \
        f"{float(ang.values[i]):.1f} degrees at 9 ds"


def _diagram(what):
    """Figures of the complete diagram (results/diagram-whirling.nc and its ramp-down cube)."""
    import json

    with xr.open_dataset(ROOT / "results" / "diagram-whirling.nc") as ds:
        a = ds.attrs
        if what == "cf":
            return f"CF = {float(a['cf']):.1f} +- {float(a['cf_tol']):.1f} Hz"
        if what == "band":
            return f"The bistable band HB - CF is {float(a['band_percent']):.1f} % of HB"
        if what == "hb":
            return f"**HB** at {float(a['p_hb']):.3f} Hz"
        if what == "connection":
            return f"differ by\n  at most {float(a['connection_max_dvalue_rel']):.1e} (relative)"
        if what == "steps":
            return f"re-solved with {2 * int(a['steps_per_period'])}"
        if what == "cf2n":
            folds = json.loads(a["folds_json"])
            f = next(f for f in folds if f["segment"] == "down")
            return f"steps lies at {f['value_2n']:.2f} Hz"
    with xr.open_dataset(ROOT / "results" / "diagram-whirling-rampdown.nc") as r:
        k = int(np.nonzero(r["role"].values == 2)[0][0])
        return (f"at CF x 0.99 ({float(r['omega_after'].values[k]):.1f} Hz) it returns to "
                f"twirling, decided {float(r['t_decided'].values[k]):.3f} s")


def _cf(study, what):
    """Figures of the CF curves (results/cf-<study>.nc, pipeline/studies/cf_curve.py)."""
    from pipeline.studies.cf_curve import CURVES, _fit
    from pipeline.sweeps.spec import alias

    with xr.open_dataset(ROOT / "results" / f"cf-{study}.nc") as ds:
        p = ds[alias(CURVES[study].key)].values
        w, hb, band = (ds[v].values for v in ("omega_cf", "omega_hb", "band_percent"))
        a = ds.attrs
    m = f"{a['fit_m']:.3f} [{a['fit_m_lo']:.3f}, {a['fit_m_hi']:.3f}]"
    if what == "range":
        return f"CF = {w.min():.0f}-{w.max():.0f} Hz"
    if what == "range-down":
        return f"CF = {w.max():.0f}-{w.min():.0f} Hz, m =\n{m} against HB's {_fit(p, hb)[0]:.3f}"
    if what == "m":
        return f"m = {m} against HB's {_fit(p, hb)[0]:.3f}"
    if what == "band":
        return f"the band {band.min():.1f}-{band.max():.1f} % of HB"
    if what == "band-length":
        return f"{band[0]:.1f} % at\n{p[0]:g} um to {band.max():.1f} %"
    if what == "flat":
        return f"{w.min():.1f}-{w.max():.1f} Hz (m = {a['fit_m']:.4f}"
    return (f"from {hb.min():.1f} to {hb.max():.1f} Hz, so the band grows from {band.min():.1f} "
            f"to {band.max():.1f} %")


def _cf_bracket():
    """The a = 0.0035 ramp-down bracket: the -1 % run that twirled (about the 512-step CF) and
    the one that stayed overwhirled (about the 256-step CF)."""
    vals = []
    for name in ("cf-bending-rampdown-0.0035-cf601.699.nc", "cf-bending-rampdown-0.0035.nc"):
        with xr.open_dataset(ROOT / "results" / name) as r:
            k = int(np.nonzero(r["role"].values == 2)[0][0])  # cf_below
            vals.append(float(r["omega_after"].values[k]))
    return f"bracket CF in [{vals[0]:.1f}, {vals[1]:.1f}] Hz"


def _band_tilt(omega):
    """A critical tilt of results/bifurcation-band.nc against the unstable orbit's largest mean
    axis curvature at its frequency (the diagram's orbits below the fold, interpolated)."""
    with xr.open_dataset(ROOT / "results" / "bifurcation-band.nc") as b:
        c = float(b["tilt_c"].sel(omega=omega))
    with xr.open_dataset(ROOT / "results" / "diagram-whirling.nc") as d:
        low = d["axis_angle_max"].values < float(d.attrs["cf_axis_angle"])
        v, k = d["value"].values[low], d["axis_curvature_max"].values[low]
    o = float(np.interp(omega, v[np.argsort(v)], k[np.argsort(v)]))
    return f"{c:.3f} vs {o:.2f} at {omega:g}"


FIGURES = [
    ("0.171 vs 0.19 at 1465", "bifurcation-band.nc", lambda: _band_tilt(1465.0)),
    ("0.754 vs 0.56 at 1280", "bifurcation-band.nc", lambda: _band_tilt(1280.0)),
    ("CF = 446-3420 Hz", "cf-bending.nc", lambda: _cf("bending", "range")),
    ("m = 0.984 [0.978, 0.990] against HB's 0.989", "cf-bending.nc", lambda: _cf("bending", "m")),
    ("the band 16.2-18.8 % of HB", "cf-bending.nc", lambda: _cf("bending", "band")),
    ("CF = 2054-580 Hz, m =\n-2.036 [-2.063, -2.009] against HB's -1.948", "cf-length.nc",
     lambda: _cf("length", "range-down")),
    ("15.2 % at\n3.5 um to 20.0 %", "cf-length.nc", lambda: _cf("length", "band-length")),
    ("1199.4-1200.9 Hz (m = 0.0006", "cf-twist.nc", lambda: _cf("twist", "flat")),
    ("from 1446.5 to 1487.8 Hz, so the band grows from 17.1 to 19.3 %", "cf-twist.nc",
     lambda: _cf("twist", "hb")),
    ("bracket CF in [595.7, 604.3] Hz", "cf-bending-rampdown-0.0035*.nc", _cf_bracket),
    ("CF = 1200.6 +- 1.4 Hz", "diagram-whirling.nc", lambda: _diagram("cf")),
    ("The bistable band HB - CF is 18.8 % of HB", "diagram-whirling.nc",
     lambda: _diagram("band")),
    ("**HB** at 1478.244 Hz", "diagram-whirling.nc", lambda: _diagram("hb")),
    ("differ by\n  at most 1.9e-05 (relative)", "diagram-whirling.nc",
     lambda: _diagram("connection")),
    ("steps lies at 1201.98 Hz", "diagram-whirling.nc", lambda: _diagram("cf2n")),
    ("at CF x 0.99 (1188.6 Hz) it returns to twirling, decided 0.077 s",
     "diagram-whirling-rampdown.nc", lambda: _diagram("rampdown")),
    # (README text, results file, how)
    ("omega_c = 534, 1044, 2044, 4223 Hz", "bending.nc", _omega_c),
    ("fit m = 0.992 [0.933, 1.051]", "bending.nc", _fit),
    ("2.5 degrees\nat 8 ds", "hook-length.nc", lambda: _hook(8)),
    ("13.6 degrees at 9 ds", "hook-length.nc", lambda: _hook(9)),
    ("**125.8x** faster than euler", "accuracy.md", lambda: f"**{_accuracy('euler', 0)}** faster than euler"),
    ("**3.20x** rkc2", "accuracy.md", lambda: f"**{_accuracy('0.001', 0)}** rkc2"),
    ("**3.70x** rkc2", "accuracy.md", lambda: f"**{_accuracy('1e-06', 0)}** rkc2"),
    ("rosw is 116.8x euler", "accuracy.md", lambda: f"rosw is {_accuracy('euler', 1)} euler"),
    ("4.91x rkc2 at <= 1e-3 L", "accuracy.md", lambda: f"{_accuracy('0.001', 1)} rkc2 at <= 1e-3 L"),
    ("3.04x rkc2 at <= 1e-6 L", "accuracy.md", lambda: f"{_accuracy('1e-06', 1)} rkc2 at <= 1e-6 L"),
    ("is 4.91x rkc2 at <= 1e-3 L and 3.04x", "accuracy.md",
     lambda: f"is {_accuracy('0.001', 1)} rkc2 at <= 1e-3 L and {_accuracy('1e-06', 1)}"),
]


@pytest.mark.parametrize("quoted, source, how", FIGURES, ids=[f[0][:30] for f in FIGURES])
def test_readme_figure_is_the_results(quoted, source, how):
    assert quoted in README, f"the README no longer says {quoted!r}"
    assert how() == quoted, f"{source} gives {how()!r}; the README says {quoted!r}"


def test_readme_schema_table_is_whirl_schema():
    from solver.config import describe_schema

    assert describe_schema() in README
