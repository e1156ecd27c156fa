"""The figures README.md quotes, read from the committed results they come from (issue 31), so
that a regenerated result cannot leave the README behind: each row of FIGURES is (the README's
text with the figure, the results file, how to compute the text from it). The complete diagram's
figures (CF, the band, HB, the connection, the ramp-down check) come from
results/diagram-whirling*.nc. Also: the scene-key table is `whirl schema`'s.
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


FIGURES = [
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
