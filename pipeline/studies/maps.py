"""State diagrams in (p, omega) from the Hopf curves, and their lines for REPRODUCTION.md.

Each Fig. 3 panel and Fig. 4 redrawn in the (parameter, motor frequency) plane from
results/curve-<study>.nc (whirl map): HB(p) as the curve (twirling is stable below it),
the pointwise Hopf points of results/<study>-hopf.nc (diamonds), the time-domain critical
frequencies omega_c of results/<study>.nc (the bisection's bracket as the error bar), the
power-law fit of HB over the pointwise range with its 95 % interval, Bautin, fold and
double-Hopf points where the curve has them (dotted: where another pair crosses first).
CF(p) (the fold of the overwhirling branch, issue 29 item 2) is drawn where
results/cf-<study>.nc exists (pipeline/studies/cf_curve.py), with the bistable band between
CF and HB shaded and CF / HB in the lower panel.

``reproduction_lines()`` returns the Markdown of the curves' section of REPRODUCTION.md
(exponents beside the paper's and the pointwise cubes', subcriticality along each curve,
where the time-domain omega_c lie against HB); ``write_all()`` draws every figure.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from pipeline.sweeps.query import load_if_exists

RESULTS = Path("results")
FIGURES = RESULTS / "figures"
STUDIES = ("bending", "twist", "viscosity", "length", "radius-a", "radius-length")
PANELS = {"fig3": ("bending", "twist", "viscosity", "length"),
          "fig4": ("radius-a", "radius-length")}
TITLES = {"bending": "Fig. 3a", "twist": "Fig. 3b", "viscosity": "Fig. 3c",
          "length": "Fig. 3d", "radius-a": "Fig. 4a", "radius-length": "Fig. 4b"}
COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:purple")  # one per curve of a cube


def study_of(ds) -> str:
    """The study a curve cube belongs to: its sweep name without 'curve-'."""
    return ds.attrs["sweep_name"].removeprefix("curve-")


def _study_cubes(ds, study_dir):
    """(pointwise Hopf cube, time-domain cube) of the curve cube's study (None where absent)."""
    study = study_of(ds)
    return (load_if_exists(Path(study_dir) / f"{study}-hopf.nc"),
            load_if_exists(Path(study_dir) / f"{study}.nc"))


def _curves(ds):
    """[(label, selection dict)] of the cube's curves (one per combination of other axes)."""
    from pipeline.figures.sweep import series_selections

    return [(", ".join(f"{d} = {v:g}" for d, v in sel.items()), sel)
            for sel in series_selections(ds, list(json.loads(ds.attrs["axes"])))]


def _ok(sub, pname):
    p, w = sub[pname].values, sub["omega_hb"].values
    k = np.isfinite(p) & np.isfinite(w)
    return p[k], w[k], k


def omega_hb_at(ds, sel: dict, p) -> np.ndarray:
    """omega_HB interpolated along the curve at p (linear in ln p, ln omega); nan outside."""
    from pipeline.sweeps.spec import alias

    pname = alias(ds.attrs["curve_key"])
    pc, wc, _ = _ok(ds.sel(sel) if sel else ds, pname)
    p = np.asarray(p, float)
    return np.exp(np.interp(np.log(p), np.log(pc), np.log(wc), left=np.nan, right=np.nan))


def draw_state(ax, ds, study_dir=RESULTS) -> None:
    """One panel: HB curves, twirling shaded below, pointwise and time-domain points, fits."""
    from pipeline.sweeps.spec import alias, key_meta

    key = ds.attrs["curve_key"]
    pname = alias(key)
    study = study_of(ds)
    hopf, td = _study_cubes(ds, study_dir)
    for i, (label, sel) in enumerate(_curves(ds)):
        c = COLORS[i % len(COLORS)]
        sub = _at(ds, sel)
        p, w, k = _ok(sub, pname)
        m, lo, hi = (float(sub[f"fit_{n}_{pname}"]) for n in ("m", "m_lo", "m_hi"))
        first = sub["rightmost"].values[k] == 1
        ax.plot(p, np.where(first, w, np.nan), "-", color=c, lw=1.6,
                label=f"HB {label} (m = {m:.3f} [{lo:.3f}, {hi:.3f}])".replace(" ()", ""))
        if not np.all(first):
            ax.plot(p, np.where(first, np.nan, w), ":", color=c, lw=1.6,
                    label="HB of a pair not the first to cross" if i == 0 else None)
        if i == 0:
            ax.fill_between(p, np.full_like(w, 1e-30), np.where(first, w, np.nan), color=c,
                            alpha=0.08, lw=0, label="twirling stable (below HB)")
        spec = sub["special"].values[k]
        for code, mk, name in ((2, "*", "Bautin"), (3, "X", "fold?"), (4, "s", "double Hopf")):
            if np.any(spec == code):
                ax.plot(p[spec == code], w[spec == code], mk, color="k", ms=9, label=name)
        _draw_points(ax, hopf, td, sel, pname, c, i == 0)
        _draw_cf(ax, ds, cf_cube(ds, study_dir, sel), pname, c, sel, first=i == 0)
    unit = key_meta(key)[0]
    ax.set_xscale("log")
    ax.set_yscale("log")
    _plain_minor(ax)
    ax.set_xlabel(f"{pname} ({unit})")
    ax.set_ylabel("motor frequency omega (Hz)")
    ax.set_title(f"{TITLES.get(study, study)}: state diagram in ({pname}, omega)", fontsize=9)
    p_all = ds[pname].values[np.isfinite(ds[pname].values)]
    w_all = ds["omega_hb"].values[np.isfinite(ds["omega_hb"].values)]
    ax.set_xlim(p_all.min() / 1.1, p_all.max() * 1.1)
    ax.set_ylim(w_all.min() / 3.0, w_all.max() * 2.0)  # room for the legend below the curves
    ax.legend(fontsize=6, loc="best")


def cf_study(study: str, sel: dict | None = None) -> str | None:
    """The CF curve's study for the HB curve ``study`` at the selection ``sel`` of its cube
    (cf_curve.CF_OF_HB: e.g. radius-a at a = 0.01 -> radius-a-0.01, bending -> bending);
    None where no CF curve is defined for that curve."""
    from pipeline.studies.cf_curve import CF_OF_HB

    sel = dict(sel or {})
    for (hb, hsel), cf in CF_OF_HB.items():
        h = dict(hsel)
        if hb == study and h.keys() == sel.keys() and all(
                math.isclose(float(sel[k]), float(v), rel_tol=1e-9) for k, v in h.items()):
            return cf
    return None


def cf_cube(ds, study_dir=RESULTS, sel: dict | None = None):
    """The CF curve beside the curve of a curve cube ds at ``sel`` (cf_study), or for the
    viscosity curve the diagram's CF carried by the exact scaling; None where there is
    neither."""
    from pipeline.sweeps.spec import alias

    name = cf_study(study_of(ds), sel)
    cf = load_if_exists(Path(study_dir) / f"cf-{name}.nc") if name else None
    if cf is None and not sel and ds.attrs.get("curve_key") == "fluid.mu":
        cf = _cf_by_viscosity_scaling(ds, alias("fluid.mu"), study_dir)
    return cf


def _cf_by_viscosity_scaling(ds, pname: str, study_dir):
    """CF(mu) from the diagram's CF by the exact viscosity scaling (CF mu = const: the drag is
    mu times a rate, every other force elastic; tests/test_overwhirl.py checks it on the
    re-located fold to 1e-6) at the pointwise grid's mu, as a small CF cube, or None."""
    import xarray as xr

    from solver.config import scene_from_toml

    dg = load_if_exists(Path(study_dir) / "diagram-whirling.nc")
    same_scene = Path(ds.attrs.get("base_scene_file", "")).name == "whirling.toml"
    if dg is None or "cf" not in dg.attrs or not same_scene:
        return None
    mu0 = scene_from_toml(dg.attrs["config_toml"]).fluid.mu
    p = np.array(sorted(json.loads(ds.attrs.get("curve_json", "{}")).get("through") or [mu0]),
                 float)
    w = float(dg.attrs["cf"]) * mu0 / p
    hb = omega_hb_at(ds, {}, p)
    tol = np.full_like(p, float(dg.attrs.get("cf_tol", 0.0))) * mu0 / p
    out = xr.Dataset({pname: ("point", p), "omega_cf": ("point", w),
                      "omega_cf_tol": ("point", tol),
                      "band_percent": ("point", 100.0 * (hb - w) / hb)})
    out.attrs.update(fit_m=-1.0, fit_m_lo=-1.0, fit_m_hi=-1.0, by_scaling=1, mu0=mu0)
    return out


def _draw_cf(ax, ds, cf, pname, color, sel=None, first=True) -> None:
    """CF(p) of results/cf-<study>.nc (pipeline/studies/cf_curve.py) for the HB curve at sel:
    the cyclic fold as a dashed line through its points (bars: its tolerance), the bistable
    band between CF and HB shaded, the CF fit in the legend."""
    if cf is None or pname not in cf:
        return
    p, w, tol = cf[pname].values, cf["omega_cf"].values, cf["omega_cf_tol"].values
    a = cf.attrs
    which = ", ".join(f"{k} = {v:g}" for k, v in (sel or {}).items())
    which = f" {which}" if which else ""
    label = (f"CF{which} (m = {a['fit_m']:.3f} [{a['fit_m_lo']:.3f}, {a['fit_m_hi']:.3f}])"
             if not a.get("by_scaling") else
             f"CF = CF({a['mu0']:g}) x {a['mu0']:g} / mu (exact scaling, the diagram's CF)")
    ax.errorbar(p, w, yerr=tol, fmt="v--", color=color, ms=4, lw=1.2, capsize=2, label=label)
    hb = omega_hb_at(ds, dict(sel or {}), p)
    ok = np.isfinite(hb)
    ax.fill_between(p[ok], w[ok], hb[ok], color=color, alpha=0.25, lw=0,
                    label="bistable band: twirling or overwhirling (CF to HB)" if first
                    else None)


def _plain_minor(ax) -> None:
    """No labels on the minor ticks of log axes (over a short range they overlap)."""
    from matplotlib.ticker import NullFormatter

    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.yaxis.set_minor_formatter(NullFormatter())


def _sel_of(cube, sel: dict) -> dict:
    return {k: v for k, v in sel.items() if cube is not None and k in cube.dims}


def _at(cube, sel: dict):
    """The cube at the selection's values of its own dimensions (all of it for no selection)."""
    return cube.sel(_sel_of(cube, sel)) if sel else cube


def _draw_points(ax, hopf, td, sel, pname, color, first) -> None:
    """The pointwise Hopf points (diamonds) and the time-domain omega_c (circles, bars)."""
    if hopf is not None and pname in hopf.dims:
        h = _at(hopf, sel)
        ax.plot(h[pname].values, h["omega_hb"].values, "D", mfc="none", mec=color, ms=6,
                label="pointwise Hopf cube" if first else None)
    if td is not None and pname in td.dims:
        t = _at(td, sel)
        x, y = t[pname].values, t["omega_c"].values
        err = np.array([y - t["omega_c_lo"].values, t["omega_c_hi"].values - y])
        ax.errorbar(x, y, yerr=err, fmt="o", color="k", ms=4, capsize=2,
                    label="time-domain omega_c (tilt 0.1/um)" if first else None)


def _save(fig, out: Path) -> list[Path]:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    paths = []
    for suffix in (".png", ".pdf"):
        p = out.with_suffix(suffix)
        tmp = p.with_name(f".{p.name}.tmp{suffix}")
        fig.savefig(tmp, dpi=150)
        tmp.replace(p)
        paths.append(p)
    return paths


def _stamp(fig, ds) -> None:
    fig.text(0.01, 0.005, f"whirl {ds.attrs.get('code_version', '')} - {ds.attrs['sweep_name']}",
             fontsize=5, color="0.5")


def draw_ratio(ax, ds, study_dir=RESULTS) -> None:
    """omega / omega_HB(p) of the time-domain omega_c (with its bracket) and of the pointwise
    Hopf points against the curve: below 1 is inside the band below HB."""
    from pipeline.sweeps.spec import alias

    pname = alias(ds.attrs["curve_key"])
    hopf, td = _study_cubes(ds, study_dir)
    for i, (_, sel) in enumerate(_curves(ds)):
        c = COLORS[i % len(COLORS)]
        if td is not None and pname in td.dims:
            t = _at(td, sel)
            x = t[pname].values
            hb = omega_hb_at(ds, sel, x)
            y = t["omega_c"].values / hb
            err = np.array([y - t["omega_c_lo"].values / hb, t["omega_c_hi"].values / hb - y])
            ax.errorbar(x, y, yerr=err, fmt="o", color=c, ms=4, capsize=2)
        if hopf is not None and pname in hopf.dims:
            h = _at(hopf, sel)
            x = h[pname].values
            ax.plot(x, h["omega_hb"].values / omega_hb_at(ds, sel, x), "D", mfc="none", mec=c)
    drawn = False
    for i, (_, sel) in enumerate(_curves(ds)):
        cf = cf_cube(ds, study_dir, sel)
        if cf is not None and pname in cf:
            ax.plot(cf[pname].values, 1.0 - cf["band_percent"].values / 100.0, "v--",
                    color=COLORS[i % len(COLORS)] if sel else "k", ms=4, lw=1.0,
                    label=None if drawn else "CF / HB (the band's lower edge)")
            drawn = True
    if drawn:
        ax.legend(fontsize=6, loc="best")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xscale("log")
    _plain_minor(ax)
    ax.set_ylabel("omega / omega_HB(p)", fontsize=8)
    ax.set_xlabel(f"{pname} ({ds[pname].attrs.get('units', '')})")


def state_figure(ds, out) -> list[Path]:
    """One study's state diagram (PNG and PDF beside it): the (p, omega) plane and, below,
    omega_c / omega_HB(p) and the pointwise points against the curve."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(5.5, 5.6), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1]})
    draw_state(ax, ds)
    draw_ratio(ax2, ds)
    ax.set_xlabel("")
    _stamp(fig, ds)
    fig.tight_layout()
    paths = _save(fig, out)
    plt.close(fig)
    return paths


def panels_figure(name: str, cubes: list, out) -> list[Path]:
    """Several studies' state diagrams side by side (state-fig3: 2 x 2, state-fig4: 1 x 2)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(cubes)
    rows, cols = (2, 2) if n == 4 else (1, n)
    fig, axs = plt.subplots(rows, cols, figsize=(5.2 * cols, 4.2 * rows), squeeze=False)
    for ax, ds in zip(axs.ravel(), cubes, strict=False):
        draw_state(ax, ds)
    _stamp(fig, cubes[0])
    fig.tight_layout()
    paths = _save(fig, out)
    plt.close(fig)
    return paths


def _curve_cubes(results) -> dict:
    """{study: its curve cube, or None where results/curve-<study>.nc is absent}."""
    return {s: load_if_exists(Path(results) / f"curve-{s}.nc") for s in STUDIES}


def write_all(results=RESULTS) -> list[Path]:
    """Every state diagram from the committed curve cubes (figures/state-<study>.*, and
    state-fig3/state-fig4 where all their studies have cubes)."""
    out = []
    cubes = _curve_cubes(results)
    for s, ds in cubes.items():
        if ds is not None:
            out += state_figure(ds, Path(results) / "figures" / f"state-{s}.png")
    for name, studies in PANELS.items():
        if all(cubes[s] is not None for s in studies):
            out += panels_figure(name, [cubes[s] for s in studies],
                                 Path(results) / "figures" / f"state-{name}.png")
    return out


# ---- REPRODUCTION.md lines --------------------------------------------------------------------


def _fmt_fit(m, lo, hi) -> str:
    if not math.isfinite(m):
        return "-"
    return f"{m:.4f} [{lo:.4f}, {hi:.4f}]" if math.isfinite(lo) else f"{m:.4f}"


def _l1_summary(sub, pname) -> str:
    """The smallest l1 on the curve with its error, and whether every sign is decided."""
    l1, err = sub["lyapunov"].values, sub["lyapunov_error"].values
    p = sub[pname].values
    k = np.isfinite(l1)
    if not np.any(k):
        return "-"
    i = int(np.nanargmin(np.where(k, l1, np.nan)))
    conf = np.abs(l1[k]) / err[k]
    pos = int(np.sum(l1[k] > 0))
    return (f"{pos}/{int(k.sum())} > 0; min {l1[i]:.3g} +- {err[i]:.2g} at {pname} = {p[i]:.4g}"
            f"; l1/error >= {np.min(conf):.3g}")


def _first_summary(sub, pname) -> str:
    """Where the followed pair is the first to cross (rightmost), and the double-Hopf
    brackets where that changes."""
    r, p = sub["rightmost"].values, sub[pname].values
    k = np.isfinite(p) & (r >= 0)
    r, p = r[k], p[k]
    if np.all(r == 1):
        return "all"
    edges = [f"{p[j]:.4g}-{p[j + 1]:.4g}" for j in range(p.size - 1) if r[j] != r[j + 1]]
    return f"{int(np.sum(r == 1))}/{r.size}; double Hopf in {', '.join(edges)}"


def _omega_c_summary(ds, sel, pname, td) -> str:
    """omega_c / omega_HB(p) for the time-domain points of the study (cube td; inside the band
    below HB when <= 1 within the bisection's bracket)."""
    if td is None or pname not in td.dims:
        return "-"
    t = _at(td, sel)
    x, y = t[pname].values, t["omega_c"].values
    hb = omega_hb_at(ds, sel, x)
    r = y / hb
    above = [f"{pname} = {xi:g} ({ri:.4f})" for xi, ri, lo in
             zip(x, r, t["omega_c_lo"].values / hb, strict=True) if lo > 1.0]
    s = f"{np.nanmin(r):.4f}-{np.nanmax(r):.4f}"
    return s + (f"; bracket above HB at {', '.join(above)}" if above else "; all <= HB")


def _max_diff_to_pointwise(ds, sel, pname, hopf) -> float:
    if hopf is None or pname not in hopf.dims:
        return math.nan
    h = _at(hopf, sel)
    sub = _at(ds, sel)
    p, w = sub[pname].values, sub["omega_hb"].values
    d = []
    for x, y in zip(h[pname].values, h["omega_hb"].values, strict=True):
        j = np.where(np.isfinite(p) & (np.abs(p - x) <= 1e-9 * x))[0]
        if j.size:
            d.append(abs(w[j[0]] - y) / y)
    return max(d) if d else math.nan


def curve_rows(study: str, results=RESULTS) -> list[str]:
    """The table rows of one study's curves (empty when its cube is not there)."""
    ds = load_if_exists(Path(results) / f"curve-{study}.nc")
    return [] if ds is None else _rows(ds, study, results)


def _rows(ds, study: str, results) -> list[str]:
    """curve_rows of the study's curve cube ds."""
    from pipeline.sweeps.cube import fit_values
    from pipeline.sweeps.spec import PAPER_EXPONENTS, alias

    key = ds.attrs["curve_key"]
    pname = alias(key)
    hopf, td = _study_cubes(ds, results)
    rows = []
    for label, sel in _curves(ds):
        sub = _at(ds, sel)
        f = [float(sub[f"fit_{n}_{pname}"]) for n in ("m", "m_lo", "m_hi")]
        fa = [float(sub[f"fit_{n}_all_{pname}"]) for n in ("m", "m_lo", "m_hi")]
        le = sub["local_exponent"].values
        pw = fit_values(hopf, pname, _sel_of(hopf, sel) or None)
        p = sub[pname].values[np.isfinite(sub[pname].values)]
        rows.append(
            f"| {TITLES[study]} {pname}{' (' + label + ')' if label else ''} | "
            f"{p.min():.4g}-{p.max():.4g} ({p.size}) | {_fmt_fit(*f)} | {_fmt_fit(*pw)} | "
            f"{PAPER_EXPONENTS.get(key, math.nan):g} | {_fmt_fit(*fa)}; local "
            f"{np.nanmin(le):.3f} to {np.nanmax(le):.3f} | "
            f"{_max_diff_to_pointwise(ds, sel, pname, hopf):.1e} | {_l1_summary(sub, pname)} | "
            f"{_first_summary(sub, pname)} | "
            f"{_omega_c_summary(ds, sel, pname, td)} |")
    return rows


def reproduction_lines(results=RESULTS) -> list[str]:
    """The Markdown lines of the Hopf-curve section of REPRODUCTION.md (module doc)."""
    cubes = {s: ds for s, ds in _curve_cubes(results).items() if ds is not None}
    rows = [r for s, ds in cubes.items() for r in _rows(ds, s, results)]
    if not rows:
        return []
    bautin = sum(int(ds.attrs.get("bautin_points", 0)) for ds in cubes.values())
    return [
        "## Hopf curves omega_HB(p) (whirl map, results/curve-*.nc)",
        "",
        "Continued by predictor-corrector on the Hopf condition (solver/bifurcation/"
        "hopf_curve.py) over the Fig. 3/4 ranges and beyond. m: omega_HB = c p^m fitted to the "
        "curve's points within the pointwise grid's span (95 % t-interval: on a curve it "
        "measures the departure from a power law); whole curve and the local exponent d ln "
        "omega_HB / d ln p beside it. 'vs pointwise': the largest relative difference from "
        "results/<study>-hopf.nc at its grid points. l1 > 0 is subcritical; its error is the "
        "spread of two difference steps. omega_c / HB: the time-domain critical frequency "
        "(tilt 0.1 1/um) over omega_HB at the same p (below 1: inside the band below HB). 'pair "
        "first to cross': points where the followed pair is the rightmost of the spectrum "
        "(elsewhere another pair crosses Re = 0 at a lower omega: a double-Hopf point lies "
        "between).",
        "",
        "| study | p range (points) | m (grid span) | m (pointwise cube) | paper | m (whole "
        "curve); local | vs pointwise | l1 along the curve | pair first to cross | "
        "omega_c / HB |",
        "|---|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        f"Bautin points (sign changes of l1) found: {bautin}.",
    ]
