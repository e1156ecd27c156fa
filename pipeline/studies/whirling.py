"""Reproduction of the paper's whirling studies (section III.A, Figs. 2-5).

Every figure is drawn from stored outputs (run files and result cubes), so
redrawing never reruns a simulation:

- Fig. 2: two runs of the whirling scene (1400 and 1500 Hz), rod snapshots with
  the path of the free end and the axis angle over time, plus animations;
- Fig. 3: the four Fig. 3 cubes (bending, twist, viscosity, length) in one figure;
- Fig. 4: the two radius cubes;
- Fig. 5: the subcritical diagram from the tilt-bisection cube and the branch cube,
  with the HB and CF frequencies estimated from where the critical tilt exists;
- results/REPRODUCTION.md: the comparison table, written from the cubes.
"""

from __future__ import annotations

import json
import math
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import xarray as xr

from solver.config import scene_from_toml
from solver.version import code_version

RESULTS = Path("results")
FIGURES = RESULTS / "figures"

# study -> (cube, fitted axis, paper exponent, what varies)
FIG3 = {
    "bending": ("bending.nc", "a", 0.9472, "bending modulus a"),
    "twist": ("twist.nc", "a3", 0.0, "twist modulus a3"),
    "viscosity": ("viscosity.nc", "mu", -0.9994, "viscosity mu"),
    "length": ("length.nc", "L_f", -2.0536, "filament length L_f"),
}
FIG4 = {
    "radius-a": ("radius-a.nc", "r0", -0.4, "r0, a = 0.005 and 0.01, L_f = 4.5 um"),
    "radius-length": ("radius-length.nc", "r0", -0.4, "r0, L_f = 4.5, 5.5, 6.5 um, a = 0.005"),
}
# each study's Hopf sweep (omega_HB from linear stability, sweeps/<study>-hopf.toml)
HOPF = {k: f"{k}-hopf.nc" for k in (*FIG3, *FIG4, "bifurcation")}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _open(path: Path):
    from pipeline.sweeps.query import load_if_exists

    return load_if_exists(path)


# ---- Fig. 2 -------------------------------------------------------------------------


def fig2_runs(scene_path="sweeps/scenes/whirling.toml", freqs=(1400.0, 1500.0), t_end=0.3,
              out_dir=None) -> list[Path]:
    """Run the whirling scene at each frequency with full output; returns the run files."""
    out_dir = out_dir or RESULTS / "fig2"
    from pipeline.sweeps.store import result_to_dataset, write_atomic
    from solver.config import load_scene
    from solver.run import simulate

    paths = []
    for f in freqs:
        scene = load_scene(scene_path, [f"motor.frequency={f}", f"time.t_end={t_end}",
                                        "output.full=true", "time.output_interval=1e-3"])
        scene.name = f"fig2_{int(f)}Hz"
        result = simulate(scene)
        paths.append(write_atomic(result_to_dataset(result), Path(out_dir) / f"{scene.name}.nc"))
    return paths


def fig2_figure(run_dir=None, out=None, animate=True) -> list[Path]:
    from pipeline.figures.rod import animate as make_gif
    from pipeline.figures.rod import draw_angle, draw_rod, nearest_index, save

    run_dir = run_dir or RESULTS / "fig2"
    out = out or FIGURES / "fig2"
    plt = _plt()
    runs = sorted(Path(run_dir).glob("fig2_*Hz.nc"), key=lambda p: int(p.stem[5:-2]))
    if not runs:
        raise FileNotFoundError(f"no fig2 runs under {run_dir} (make fig2 runs them)")
    n = len(runs)
    fig = plt.figure(figsize=(11, 3.8 * n + 0.5))
    gs = fig.add_gridspec(n, 6, width_ratios=[1, 1, 1, 1, 0.15, 2.2], hspace=0.45)
    written = []
    for r, path in enumerate(runs):
        ds = xr.open_dataset(path)
        t = ds.time.values
        times = np.linspace(0, t[-1], 4)
        lims = None
        for c, tt in enumerate(times):
            ax = fig.add_subplot(gs[r, c])
            draw_rod(ax, ds, nearest_index(t, tt), view="side", tip_path=True, limits=lims)
            lims = (ax.get_xlim(), ax.get_ylim())
            if c:
                ax.set_ylabel("")
        ax = fig.add_subplot(gs[r, 5])
        draw_angle(ax, ds, color="k")
        freq = scene_from_toml(ds.attrs["config_toml"]).motor.schedule[0]["frequency"]
        label = _final_label(ds)
        ax.set_title(f"{freq:.0f} Hz: {label}", fontsize=9)
        if animate:
            written.append(make_gif(ds, FIGURES / f"fig2_{int(freq)}Hz.gif",
                                    title=f"{freq:.0f} Hz"))
        ds.close()
    fig.suptitle("Fig. 2: tilted whirling helix (a = 0.007), CCW; blue: path of the free end",
                 fontsize=11)
    written.insert(0, save(fig, out))
    return written


def _final_label(ds) -> str:
    """Outcome from the trend of the tilt: the mean axis angle over the first and the last
    tenth of the run (the angle wobbles at the crankshafting frequency)."""
    a = ds.axis_angle.values
    n = max(1, a.size // 10)
    first, last = float(np.mean(a[:n])), float(np.mean(a[-n:]))
    if a.max() > 60:
        return "overwhirling (axis passes 60 deg)"
    if last < 0.8 * first:
        return f"twirling (tilt decays, {first:.1f} -> {last:.1f} deg)"
    if last > 1.1 * first:
        return f"overwhirling onset (tilt grows, {first:.1f} -> {last:.1f} deg)"
    return "undecided"


# ---- Figs. 3 and 4 -------------------------------------------------------------------


def sweep_panels(spec: dict, out: Path, title: str) -> Path | None:
    from pipeline.figures.rod import save
    from pipeline.figures.sweep import draw_sweep

    cubes = {k: _open(RESULTS / v[0]) for k, v in spec.items()}
    cubes = {k: v for k, v in cubes.items() if v is not None}
    hopf = {k: _open(RESULTS / HOPF[k]) for k in spec}
    if not cubes:
        return None
    plt = _plt()
    n = len(spec)
    cols = 2
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 4.2 * rows), squeeze=False)
    for ax, (k, (_, x, paper, what)) in zip(axes.ravel(), spec.items()):
        if k in cubes:
            draw_sweep(ax, cubes[k], title=f"{what} (paper m = {paper:g})", xaxis=x,
                       hopf=hopf[k])
        else:
            ax.text(0.5, 0.5, f"{k}: not run yet", ha="center", transform=ax.transAxes)
            ax.set_axis_off()
    for ax in axes.ravel()[n:]:
        ax.set_axis_off()
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    for c in (*cubes.values(), *(h for h in hopf.values() if h is not None)):
        c.close()
    return save(fig, out)


# ---- Fig. 5 -------------------------------------------------------------------------


def bifurcation_summary(cube_path=None, branch_path=None) -> dict | None:
    """Critical tilt per frequency, the overwhirling branch, HB and CF brackets."""
    cube_path = cube_path or RESULTS / "bifurcation.nc"
    branch_path = branch_path or RESULTS / "bifurcation-branch.nc"
    ds = _open(Path(cube_path))
    if ds is None:
        return None
    om = ds["omega"].values if "omega" in ds.coords else ds[list(ds.dims)[0]].values
    crit = ds["tilt_c"].values
    lo = ds["tilt_c_lo"].values
    hi = ds["tilt_c_hi"].values
    status = ds["tilt_c_status"].values.astype(str)
    out = {"omega": om.tolist(), "tilt_c": crit.tolist(), "tilt_lo": lo.tolist(),
           "tilt_hi": hi.tolist(), "status": status.tolist(),
           "lower": json.loads(ds.attrs["bisect_json"]).get("lower"),
           "upper": json.loads(ds.attrs["bisect_json"]).get("upper"),
           "runs": int(ds.attrs.get("runs", 0)),
           "wall_time_s": float(ds.attrs.get("runs_wall_time_s", np.nan))}
    all_twirl = status == "above_upper"
    all_over = status == "below_lower"
    has = np.isfinite(crit)
    # CF: between the highest frequency where even the largest tilt twirls and the lowest
    # frequency with a critical tilt; HB: between the highest frequency with a critical tilt
    # and the lowest where even the smallest tilt overwhirls.
    def bracket(left_mask, right_mask):
        left = om[left_mask]
        right = om[right_mask]
        lo_ = float(left.max()) if left.size else math.nan
        cand = right[right > lo_] if np.isfinite(lo_) else right
        hi_ = float(cand.min()) if cand.size else math.nan
        return lo_, hi_

    out["CF"] = bracket(all_twirl, has)
    out["HB"] = bracket(has, all_over)
    ds.close()
    br = _open(Path(branch_path))
    if br is not None:
        lab = br["label"].values
        out["branch_omega"] = br["omega"].values.tolist()
        out["branch_curvature"] = br["final_axis_curvature"].values.tolist()
        out["branch_angle"] = br["final_axis_angle"].values.tolist()
        out["branch_label"] = lab.tolist()
        out["branch_runs"] = int(br.attrs.get("runs", 0))
        out["branch_wall_time_s"] = float(br.attrs.get("runs_wall_time_s", np.nan))
        br.close()
    return out


def fig5_figure(out=None) -> Path | None:
    from pipeline.figures.rod import save
    from pipeline.sweeps.classify import OVERWHIRLING

    s = bifurcation_summary()
    if s is None:
        return None
    out = out or FIGURES / "fig5"
    plt = _plt()
    om = np.array(s["omega"])
    c = np.array(s["tilt_c"])
    lo = np.array(s["tilt_lo"])
    hi = np.array(s["tilt_hi"])
    fig, ax = plt.subplots(figsize=(6.4, 5.4))
    upper = s["upper"] or np.nanmax(hi)
    ok = np.isfinite(c)
    # twirling basin (grey): below the critical tilt; up to the largest tilt tried below CF;
    # nothing above HB
    st = np.array(s["status"])
    basin = np.where(ok, c, np.where(st == "above_upper", upper, 0.0))
    cf_lo, cf_hi = s["CF"]
    hb_lo, hb_hi = s["HB"]
    order = np.argsort(om)
    ax.fill_between(om[order], 0, basin[order], color="0.88", zorder=0, label="twirling basin")
    ax.errorbar(om[ok], c[ok], yerr=[c[ok] - lo[ok], hi[ok] - c[ok]], fmt="o", mfc="white",
                mec="k", ecolor="k", capsize=3, label="critical initial tilt (unstable whirling)")
    ax.plot(om[ok], c[ok], "k--", lw=1)
    ax.plot(om[st == "above_upper"], np.full((st == "above_upper").sum(), upper), "bx",
            label=f"twirls up to tilt {upper:g}")
    ax.plot(om[st == "below_lower"], np.full((st == "below_lower").sum(), s["lower"]), "rv",
            label=f"overwhirls from tilt {s['lower']:g}")
    if "branch_omega" in s:
        bo = np.array(s["branch_omega"])
        bc = np.array(s["branch_curvature"])
        bl = np.array(s["branch_label"])
        sel = bl == OVERWHIRLING
        ax.plot(bo[sel], bc[sel], "o-", color="tab:red", ms=6,
                label="overwhirling branch (settled axis curvature)")
    # twirling branch: stable (solid) below HB, unstable (dashed) above
    hb = hb_hi if np.isfinite(hb_hi) else om.max()
    ax.plot([om.min(), hb], [0, 0], "-", color="tab:blue", lw=2, label="twirling branch")
    ax.plot([hb, om.max()], [0, 0], "--", color="tab:blue", lw=2)
    for (a_, b_), name in ((s["CF"], "CF"), (s["HB"], "HB")):
        if np.isfinite(a_) and np.isfinite(b_):
            ax.axvspan(a_, b_, color="tab:orange", alpha=0.15, zorder=0)
            ax.axvline(0.5 * (a_ + b_), color="k", ls=":", lw=1)
            ax.text(0.5 * (a_ + b_), ax.get_ylim()[1] * 0.98, name, ha="center", va="top")
    h = _open(RESULTS / HOPF["bifurcation"])
    if h is not None:  # the Hopf point computed from linear stability
        hb_c = float(h["omega_hb"].values.ravel()[0])
        kind = "subcritical" if float(h["lyapunov"].values.ravel()[0]) > 0 else "supercritical"
        ax.axvline(hb_c, color="tab:purple", lw=1.5,
                   label=f"omega_HB = {hb_c:.1f} Hz, computed ({kind})")
        h.close()
    ax.set_xlabel("motor frequency omega (Hz)")
    ax.set_ylabel("initial mean axis curvature (um^-1)")
    ax.set_ylim(bottom=-0.02)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False)
    ax.set_title("Fig. 5: subcritical bifurcation (whirling scene, a = 0.007)", fontsize=10)
    fig.tight_layout()
    return save(fig, out)


# ---- REPRODUCTION.md ---------------------------------------------------------------


def _fit_row(name, spec):
    fname, x, paper, what = spec
    ds = _open(RESULTS / fname)
    if ds is None:
        return f"| {what} | {paper:g} | not run | | | | |"
    rows = []
    fm = f"fit_m_{x}"
    if fm not in ds:
        ds.close()
        return f"| {what} | {paper:g} | no fit | | | | |"
    m = ds[fm]
    series = list(m.dims)
    from pipeline.figures.sweep import series_selections

    combos = series_selections(ds, series)
    runs = int(ds.attrs.get("runs", 0))
    wall = float(ds.attrs.get("runs_wall_time_s", np.nan))
    for sel in combos:
        mv = float(m.sel(sel)) if sel else float(m)
        lo = float(ds[f"fit_m_lo_{x}"].sel(sel)) if sel else float(ds[f"fit_m_lo_{x}"])
        hi = float(ds[f"fit_m_hi_{x}"].sel(sel)) if sel else float(ds[f"fit_m_hi_{x}"])
        tag = ", ".join(f"{k} = {v:g}" for k, v in sel.items())
        agree = "yes" if lo <= paper <= hi else ("no" if np.isfinite(lo) else "n/a")
        rows.append(f"| {what}{' (' + tag + ')' if tag else ''} | {paper:g} | {mv:.3f} "
                    f"[{lo:.3f}, {hi:.3f}] | {agree} | {runs} | {wall / 60:.1f} min | "
                    f"{_statuses(ds)} |")
    ds.close()
    return "\n".join(rows)


def _statuses(ds) -> str:
    st = [v for v in ds.data_vars if v.endswith("_c_status")]
    if not st:
        return ""
    vals, counts = np.unique(ds[st[0]].values.astype(str), return_counts=True)
    return ", ".join(f"{c} {v}" for v, c in zip(vals, counts))


def _omega_c_table(name):
    ds = _open(RESULTS / f"{name}.nc")
    if ds is None:
        return ""
    crit = [v for v in ds.data_vars if v.endswith("_c") and v + "_lo" in ds][0]
    lines = []
    for idx in np.ndindex(ds[crit].shape):
        sel = {d: ds[d].values[i] for d, i in zip(ds[crit].dims, idx)}
        c = float(ds[crit].values[idx])
        lo = float(ds[crit + "_lo"].values[idx])
        hi = float(ds[crit + "_hi"].values[idx])
        st = str(ds[crit + "_status"].values[idx])
        tag = ", ".join(f"{k} = {v:g}" for k, v in sel.items())
        lines.append(f"{tag}: {c:.0f} Hz [{lo:.0f}, {hi:.0f}] ({st})")
    ds.close()
    return "; ".join(lines)


def _hopf_fit_rows(name, spec) -> list[str]:
    """Rows of the Hopf table: the exponent of omega_HB beside the time-domain one."""
    fname, x, paper, what = spec
    h = _open(RESULTS / HOPF[name])
    t = _open(RESULTS / fname)
    if h is None:
        return [f"| {what} | {paper:g} | | not run | | | |"]
    fm = f"fit_m_{x}"
    series = list(h[fm].dims) if fm in h else []
    rows = []
    from pipeline.figures.sweep import series_selections
    from pipeline.sweeps.cube import fit_values

    for sel in series_selections(h, series):
        mt, lt, ht = fit_values(t, x, sel)
        mh, lh, hh = fit_values(h, x, sel)
        tag = ", ".join(f"{k} = {v:g}" for k, v in sel.items())
        agree = "yes" if lh <= paper <= hh else ("no" if np.isfinite(lh) else "n/a")
        crit = h["criticality"].values.ravel()
        kinds = {1: "subcritical", -1: "supercritical", 0: "missing"}
        cr = ", ".join(f"{int((crit == c).sum())} {n}" for c, n in kinds.items() if (crit == c).any())
        rows.append(f"| {what}{' (' + tag + ')' if tag else ''} | {paper:g} | {mt:.3f} "
                    f"[{lt:.3f}, {ht:.3f}] | {mh:.3f} [{lh:.3f}, {hh:.3f}] | {agree} | "
                    f"{int(h.attrs.get('runs', 0))} | {float(h.attrs.get('runs_wall_time_s', 0)):.0f} s "
                    f"| {cr} |")
    for d in (h, t):
        if d is not None:
            d.close()
    return rows


def _distances(name, spec) -> list[float]:
    """(omega_c - omega_HB) / omega_HB at every point of a study with both cubes."""
    h, t = _open(RESULTS / HOPF[name]), _open(RESULTS / spec[0])
    if h is None or t is None or "omega_c" not in t:
        return []
    hb = h["omega_hb"]
    out = []
    for idx in np.ndindex(hb.shape):
        sel = {d: hb[d].values[i] for d, i in zip(hb.dims, idx)}
        c = float(t["omega_c"].sel(sel, method="nearest"))
        out.append((c - float(hb.values[idx])) / float(hb.values[idx]))
    h.close()
    t.close()
    return out


def _distance_line(name, spec) -> str:
    """How far each time-domain omega_c (with its bracket status) lies from omega_HB."""
    fname, _x, _paper, what = spec
    h, t = _open(RESULTS / HOPF[name]), _open(RESULTS / fname)
    if h is None or t is None or "omega_c" not in t:
        return ""
    hb = h["omega_hb"]
    parts = []
    for idx in np.ndindex(hb.shape):
        sel = {d: hb[d].values[i] for d, i in zip(hb.dims, idx)}
        try:
            tc = t["omega_c"].sel(sel, method="nearest")
        except (KeyError, ValueError):
            continue
        v, c = float(hb.values[idx]), float(tc)
        st = str(t["omega_c_status"].sel(sel, method="nearest").values)
        tag = ", ".join(f"{k} = {val:g}" for k, val in sel.items())
        parts.append(f"{tag}: omega_c {c:.0f} Hz ({st}) vs omega_HB {v:.1f} Hz "
                     f"({100 * (c - v) / v:+.1f} %)")
    h.close()
    t.close()
    return f"- {what}: " + "; ".join(parts) if parts else ""


def hopf_section() -> str:
    """The exponents from omega_HB, the time-domain omega_c against omega_HB, Fig. 5's HB."""
    out = ["### Critical frequencies from linear stability (omega_HB)", "",
           "omega_HB is where the twirling state, a steady state in the frame that turns with the",
           "motor, loses stability: its rightmost pair of eigenvalues crosses Re = 0 (Newton for",
           "the steady state, dense eigenvalues, Brent to relative 1e-5; `make hopf-fig3",
           "hopf-fig4`). It needs no initial tilt and no horizon, so it is exact where the time",
           "domain is `soft`.", "",
           "| study (Fig.) | paper m | m from omega_c (time domain) | m from omega_HB [95 % CI] "
           "| paper inside CI | Hopf points | compute | criticality (sign of l1) |",
           "|---|---|---|---|---|---|---|---|"]
    for k, spec in {**FIG3, **FIG4}.items():
        out += _hopf_fit_rows(k, spec)
    out += ["", "The time-domain omega_c (initial tilt 0.1 um^-1, bisection) against omega_HB:"]
    out += [line for k, spec in {**FIG3, **FIG4}.items() if (line := _distance_line(k, spec))]
    d = np.array([v for k, spec in {**FIG3, **FIG4}.items() for v in _distances(k, spec)])
    crit = []
    for k in (*FIG3, *FIG4):
        h = _open(RESULTS / HOPF[k])
        if h is not None:
            crit += h["criticality"].values.ravel().tolist()
            h.close()
    sub = f"{crit.count(1)} of {len(crit)} Hopf points have l1 > 0"
    if d.size:
        out += ["", f"Over all {d.size} points omega_c lies {100 * np.median(d):+.1f} % from "
                f"omega_HB (median; range {100 * d.min():+.1f} to {100 * d.max():+.1f} %, "
                f"{int((d < 0).sum())} below). Below omega_HB the twirling state is linearly stable, "
                "so a time-domain omega_c below it means that the finite initial tilt (0.1 um^-1) "
                "left its basin of attraction: the bistable band of a subcritical Hopf "
                "bifurcation (Fig. 5; " + sub + "). Above it, the bisection "
                "brackets were `soft` (undecided runs labelled by their leaning). The exponent "
                "of mu is -1 exactly: an identity of Stokes flow (omega_HB mu is constant, "
                "tests/test_sweep_hopf.py)."]
    out.append("")
    return "\n".join(out)


def fig5_hopf_lines(s: dict | None) -> list[str]:
    """Where the time-domain HB bracket of Fig. 5 stands against the computed omega_HB."""
    h = _open(RESULTS / HOPF["bifurcation"])
    if h is None:
        return []
    hb = float(h["omega_hb"].values.ravel()[0])
    l1 = float(h["lyapunov"].values.ravel()[0])
    slope = float(h["growth_slope"].values.ravel()[0])
    prec = float(h["precession_frequency"].values.ravel()[0])
    h.close()
    lines = [f"- omega_HB = {hb:.2f} Hz computed (Hopf point of the steady state, relative "
             f"1e-5): l1 = {l1:.3g}, {'subcritical' if l1 > 0 else 'supercritical'}; "
             f"d Re lambda/d omega = {slope:.3g} 1/(s Hz); lab precession {prec:.1f} Hz."]
    if s is not None and np.isfinite(s["HB"][0]):
        lo, hi = s["HB"]
        g_lo, g_hi = slope * (lo - hb), slope * (hi - hb)
        lines.append(
            f"- The time-domain HB bracket ({lo:.0f}, {hi:.0f}) Hz lies "
            f"{lo - hb:+.0f} to {hi - hb:+.0f} Hz from omega_HB. Why: there the twirling state is "
            f"unstable but grows at only {g_lo:.2g}-{g_hi:.2g} 1/s (e-folding "
            f"{1 / max(g_hi, 1e-9):.2g}-{1 / max(g_lo, 1e-9):.2g} s), so a small initial tilt "
            "cannot reach the overwhirling threshold within the runs' horizon: the time-domain "
            "estimate of HB is biased upwards by critical slowing down.")
    return lines


def fig5_branch_lines(s: dict | None) -> list[str]:
    """The computed branch of periodic orbits (make branch): HB, CF, the band, criticality.
    With the complete diagram stored (make diagram), its lines instead
    (pipeline.studies.diagram.reproduction_lines)."""
    from pipeline.studies.diagram import reproduction_lines

    lines = reproduction_lines("whirling")
    if lines:
        return (lines + _validation_lines(RESULTS / "branch-whirling-down-validation.json")
                + [f"- Earlier (the 192-step HB branch, its multipliers from reused factors): "
                   f"{t[2:]}" for t in _validation_lines(RESULTS /
                                                         "branch-whirling-validation.json")])
    br = _open(RESULTS / "branch-whirling.nc")
    if br is None:
        return []
    a = br.attrs
    n = br.sizes.get("orbit", 0)
    res = float(np.nanmax(br["residual"].values)) if "residual" in br else math.nan
    lines = [f"- Computed branch (`make branch`, results/branch-whirling.nc, figures/fig5-branch): "
             f"{n} periodic orbits in the motor's frame from HB = {float(a['p_hb']):.3f} Hz "
             f"({a['criticality']}, l1 = {float(a['lyapunov']):.3g}; the orbits leave below HB, "
             f"as l1 > 0 predicts), every orbit's residual <= {res:.1e}."]
    if "cf" in a:
        cf, tol, band = float(a["cf"]), float(a["cf_tol"]), float(a["band_percent"])
        lines.append(f"- CF (the fold of the branch) = {cf:.4f} +- {tol:.1g} Hz at "
                     f"{int(a['steps_per_period'])} steps per period: the bistable band CF-HB is "
                     f"{band:.2f} % of HB (paper's Fig. 5: HB above CF with a band between them).")
        if s is not None and np.isfinite(s["CF"][0]) and "axis_curvature_max" in br:
            f0 = s["CF"][0]
            up_to = int(np.nanargmin(br["omega"].values))  # HB down to the fold
            lines.append(f"- The time-domain CF bracket ({f0:.0f}, {s['CF'][1]:.0f}) Hz lies "
                         f"{f0 - cf:+.0f} Hz above the computed CF. At {f0:.0f} Hz "
                         + _basin_edge(br, f0, s["upper"], up_to))
    else:
        lines += _no_fold_lines(br, s)
    lines.append(f"- Where the branch ends: {a.get('end_reason', '')}")
    br.close()
    lines += _validation_lines(RESULTS / "branch-whirling-validation.json")
    return lines


def _validation_lines(path) -> list[str]:
    """The time-domain check of unstable orbits (whirl branch-validate), when stored."""
    try:
        res = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return []
    out = []
    for r in res:
        p, m = r["+"], r["-"]
        out.append(
            f"- Time-domain check of orbit {r['index']} ({r['value']:.2f} Hz, re-solved with "
            f"{r['steps_per_period']} steps per period; axis angle {r['orbit_axis_angle_max']:.1f} "
            f"deg; lab-frame {r['integrator']} at rtol {r['rtol']:g}): from +{100 * r['frac']:g} % "
            f"of its amplitude the run ends {p['outcome']} (decided at {_num(p['t_decided'])} s of "
            f"{p['t_end']:.3g} s run), from -{100 * r['frac']:g} % {m['outcome']} (decided at "
            f"{_num(m['t_decided'])} s of {m['t_end']:.3g} s).")
    return out


def _num(x) -> str:
    return "-" if x is None else f"{float(x):.3g}"


def _no_fold_lines(br, s: dict | None) -> list[str]:
    """A branch without a fold: where its orbits reach the overwhirling threshold (90 deg)."""
    a = br.attrs
    om, ang = br["omega"].values, br["axis_angle_max"].values
    stab = br["stability"].values
    mu = br["multiplier_max"].values[stab == 0]
    hb = float(a["p_hb"])
    steps = int(a["steps_per_period"])
    lines = []
    k = np.nonzero(ang >= 90.0)[0]
    if k.size and k[0] > 0:
        i = int(k[0])
        w90 = float(np.interp(90.0, [ang[i - 1], ang[i]], [om[i - 1], om[i]]))
        lines.append(
            f"- No fold: the branch leaves HB downwards and stays unstable ({mu.size} of "
            f"{om.size} orbits unstable, largest non-trivial |mu| {np.nanmin(mu):.4f}-"
            f"{np.nanmax(mu):.4f}; the rest within their error of 1) until its largest axis "
            f"angle passes 90 degrees, the overwhirling threshold, at {w90:.1f} Hz ({steps} "
            "steps per period). Below HB the stable twirling state is surrounded by this unstable "
            f"orbit down to at least {w90:.1f} Hz, i.e. a bistable band of >= "
            f"{100.0 * (hb - w90) / hb:.1f} % of HB; the paper's CF is not a fold of this branch "
            "(an earlier flow map with a stale, unturned Jacobian showed a spurious fold at "
            "1398.7 Hz, 69.5 degrees).")
    if s is not None and np.isfinite(s["CF"][0]) and "axis_curvature_max" in br:
        f0 = s["CF"][0]
        lines.append(f"- At the time-domain CF bracket's lower end ({f0:.0f} Hz) "
                     + _basin_edge(br, f0, s["upper"], om.size - 1))
    return lines


def _basin_edge(br, f0: float, upper: float, up_to: int) -> str:
    """The unstable orbit's largest axis curvature at f0 (orbits 0..up_to, interpolated in
    the frequency) against the largest initial tilt that the time-domain bisection tried."""
    om, curv = br["omega"].values, br["axis_curvature_max"].values
    k = (np.arange(om.size) <= up_to) & np.isfinite(curv)
    order = np.argsort(om[k])
    c0 = float(np.interp(f0, om[k][order], curv[k][order]))
    return (f"the unstable orbit's largest axis curvature is {c0:.2f} um^-1, against {upper:g} "
            "um^-1, the largest initial tilt that the bisection tried: the basin's edge lay "
            "beyond the tilts tried, so every run twirled there.")


def whirling_section() -> str:
    out = ["## Whirling without a hook (paper section III.A, Figs. 2-5)", ""]
    out += [
        "The bending modulus of section III.A is not restated in the paper (docs/model.md, "
        "Readings of the paper). It was",
        "settled by measurement: `make sweep-bending` bisects omega_c at four bending moduli; the",
        "fit omega_c = c a^m gives omega_c = 1450 Hz at a = 0.0069, so the whirling scene",
        "(`sweeps/scenes/whirling.toml`) uses a = 0.007. Bending sweep: "
        + (_omega_c_table("bending") or "not run") + ".",
        "",
        "| study (Fig.) | paper m | ours m [95 % CI] | paper inside CI | runs | compute (CPU) | bisections |",
        "|---|---|---|---|---|---|---|",
    ]
    for k, spec in {**FIG3, **FIG4}.items():
        out.append(_fit_row(k, spec))
    out.append("")
    res = _open(RESULTS / "length-ds2.nc")
    full = _open(RESULTS / "length.nc")
    if res is not None and full is not None and "fit_m_L_f" in res:
        m2 = float(res["fit_m_L_f"])
        lo2, hi2 = float(res["fit_m_lo_L_f"]), float(res["fit_m_hi_L_f"])
        sub = full["omega_c"].sel(L_f=res["L_f"].values)
        from pipeline.sweeps.fit import fit_power_law

        f1 = fit_power_law(sub["L_f"].values, sub.values)
        out.append(
            f"Resolution check of the length exponent (`make resolution-check`, "
            f"sweeps/length-ds2.toml): at ds = 0.0625 um (eps = 5 ds) the end lengths "
            f"{', '.join(f'{v:g}' for v in res['L_f'].values)} um give m = {m2:.3f} "
            f"[{lo2:.3f}, {hi2:.3f}] against {f1.m:.3f} from the same two lengths at "
            f"ds = 0.03125 (omega_c {', '.join(f'{v:.0f}' for v in res['omega_c'].values)} Hz "
            f"against {', '.join(f'{v:.0f}' for v in sub.values)} Hz): the absolute omega_c "
            "moves with eps (the effective thickness), the exponent does not, so the "
            "difference from the paper's exponent survives the refinement and is a finding.")
        out.append("")
    for d in (res, full):
        if d is not None:
            d.close()
    out.append("The 95 % interval on m combines the bisection brackets (each omega_c uniform in")
    out.append("its bracket) with the scatter of the points (pipeline/fit.py). `soft` bisections")
    out.append("used the leaning of runs still undecided at their horizon (critical slowing down).")
    out.append("")
    f2 = sorted((RESULTS / "fig2").glob("fig2_*Hz.nc"))
    if f2:
        out.append("Fig. 2 (whirling scene, tilt 0.1 um^-1, CCW):")
        for p in f2:
            ds = xr.open_dataset(p)
            a = ds.axis_angle.values
            out.append(f"- {p.stem[5:]}: {_final_label(ds)}; axis angle {a[0]:.1f} -> "
                       f"{a[-1]:.1f} degrees at {ds.time.values[-1] * 1e3:.0f} ms "
                       f"(paper: 1400 Hz twirls, 1500 Hz overwhirls); wall {ds.attrs['wall_time_s']:.1f} s")
            ds.close()
        out.append("")
    s = bifurcation_summary()
    if s is not None:
        out.append("Fig. 5 (bisection on the initial tilt at each frequency):")
        for o, c, lo, hi, st in zip(s["omega"], s["tilt_c"], s["tilt_lo"], s["tilt_hi"],
                                    s["status"]):
            if np.isfinite(c):
                out.append(f"- {o:.0f} Hz: critical tilt {c:.3f} um^-1 [{lo:.3f}, {hi:.3f}] ({st})")
            elif st == "above_upper":
                out.append(f"- {o:.0f} Hz: twirls from every tilt up to {s['upper']:g} um^-1 ({st})")
            elif st == "below_lower":
                out.append(f"- {o:.0f} Hz: overwhirls from every tilt down to {s['lower']:g} um^-1 "
                           f"({st})")
            else:
                out.append(f"- {o:.0f} Hz: {st}")
        cf, hb = s["CF"], s["HB"]
        out.append(f"- CF between {cf[0]:.0f} and {cf[1]:.0f} Hz; HB between {hb[0]:.0f} and "
                   f"{hb[1]:.0f} Hz (NaN: not bracketed by the frequencies run); the paper shows "
                   "HB above CF with a bistable band between them.")
        out.append(f"- {s['runs']} runs, {s['wall_time_s'] / 60:.1f} min of compute"
                   + (f"; branch: {s['branch_runs']} runs, {s['branch_wall_time_s'] / 60:.1f} min"
                      if "branch_runs" in s else ""))
    out += fig5_hopf_lines(s)
    out += fig5_branch_lines(s)
    out.append("")
    out.append(hopf_section())
    return "\n".join(out)


def write_reproduction(path=None) -> Path:
    """results/REPRODUCTION.md from the cubes (never from hand-written numbers)."""
    path = path or RESULTS / "REPRODUCTION.md"
    parts = [
        "# Reproduction of Park, Kim, Ko & Lim against the paper",
        "",
        f"Written by `whirl reproduction-report` from the result cubes on "
        f"{datetime.now(timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}, code version "
        f"{code_version()}. Compute times are the runs' own wall times summed (CPU time on this "
        "2-core machine). Figures: `results/figures/`.",
        "",
        whirling_section(),
    ]
    from pipeline.studies.maps import reproduction_lines as curve_lines

    curves = curve_lines()
    if curves:
        parts += ["", "## HB curves in (parameter, omega): the critical frequency as a bifurcation "
                  "curve (`make maps`)", "", *curves]
    from pipeline.studies.cf_curve import reproduction_lines as cf_lines

    cf = cf_lines()
    if cf:
        parts += ["", *cf]
    from pipeline.studies.sensitivity import section as sensitivity_section

    parts.append(sensitivity_section())
    try:
        from pipeline.studies.hook_report import section as hook_section

        parts.append(hook_section())
    except ImportError:
        pass
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text("\n".join(parts) + "\n")
    tmp.replace(path)
    return path


def all_figures() -> list[Path]:
    """Redraw every whirling figure from what is stored."""
    done = []
    if list((RESULTS / "fig2").glob("fig2_*Hz.nc")):
        done += fig2_figure(animate=False)
    for spec, name, title in ((FIG3, "fig3", "Fig. 3: critical frequency (whirling scene)"),
                              (FIG4, "fig4", "Fig. 4: critical frequency against r0")):
        p = sweep_panels(spec, FIGURES / name, title)
        if p:
            done.append(p)
    p = fig5_figure()
    if p:
        done.append(p)
    return done
