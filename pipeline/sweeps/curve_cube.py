"""The cube of a continuation sweep (pipeline.sweeps.curve): Hopf curves over (axes..., point).

Per curve (one combination of the other axes) the points of its segments sorted by p; where
two segments meet (an anchor), the continued point is kept and the anchor's pointwise value
gives ``anchor_agreement``. Bautin points found by the walk are points with special =
bautin; a segment that ended at a suspected fold marks its last point special = fold; where
``rightmost`` changes between neighbours (another pair crosses Re = 0 at a lower omega: the
followed HB is no longer where twirling loses stability) the point on the not-rightmost side
is special = double_hopf (a Hopf-Hopf point lies between the two).

Fits of omega_HB = c p^m (pipeline.sweeps.fit, 95 % t-interval on log-log least squares):
``fit_m_<p>`` over the curve's points inside the pointwise range (curve.through's span; the
whole curve when through has fewer than two values), ``fit_m_all_<p>`` over the whole curve, and the local
exponent d ln omega_HB / d ln p (``local_exponent``) at each point by centred differences.
On a curve the t-interval measures how far the curve is from a power law (its points are not
noisy samples): local_exponent says where it bends.
"""

from __future__ import annotations

import json
import socket
from datetime import datetime, timezone

import numpy as np
import xarray as xr

from pipeline.sweeps.curve import CRIT_CODES, SIGN_DECIDED, SPECIAL_CODES, START_CODES

FORMAT_VERSION = "whirl-curve-1"
POINT_VARS = {  # name: (units, long_name, dtype)
    "omega_hb": ("Hz", "Hopf frequency omega_HB(p): the motor frequency where the rightmost "
                 "complex pair of the twirling state crosses Re = 0", float),
    "crossing_frequency": ("rad/s", "Im lambda at the Hopf point (motor frame)", float),
    "precession_frequency": ("Hz", "lab-frame precession frequency, omega_HB - Im "
                             "lambda/(2 pi)", float),
    "growth_slope": ("1/(s Hz)", "d Re lambda / d omega at the Hopf point", float),
    "lyapunov": ("1", "first Lyapunov coefficient l1 at difference step 0.02 (Kuznetsov; > 0: "
                 "subcritical; unit-norm eigenvector in chart units)", float),
    "lyapunov_fine": ("1", "l1 at difference step 0.01", float),
    "lyapunov_error": ("1", "|l1(0.02) - l1(0.01)|: error estimate of l1", float),
    "lyapunov_sign_confidence": ("1", "|l1| / lyapunov_error (sign decided above 2)", float),
    "residual": ("um/s", "rms |u - Omega x X| of the steady state at the Hopf point", float),
    "newton_iterations": ("1", "Newton iterations of the point's corrector", float),
    "evaluations": ("1", "growth-rate evaluations of the point's corrector", float),
    "predicted": ("Hz", "the predictor's omega (secant in ln p, ln omega)", float),
    "predictor_error": ("1", "(omega_hb - predicted) / omega_hb", float),
    "local_exponent": ("1", "d ln omega_HB / d ln p (centred differences along the curve)",
                       float),
    "wall_time": ("s", "wall time of the point", float),
    "cpu_time": ("s", "CPU time of the point (its worker process)", float),
}
SOURCE = {"wall_time": "wall_time_s", "cpu_time": "cpu_time_s"}  # POINT_VARS named otherwise
FLAG_VARS = {
    "criticality": ("criticality of the Hopf bifurcation: sign of l1 where |l1| > 2 x its error",
                    CRIT_CODES),
    "start": ("Newton's start of the point's first steady state", START_CODES),
    "special": ("special point of the curve", SPECIAL_CODES),
}


def _curve_points(segs: list[dict]) -> tuple[list[dict], float]:
    """The points of one curve sorted by p (duplicates at anchors merged), Bautin points
    included, and the largest relative anchor/continuation difference."""
    pts, agree = [], 0.0
    for s in segs:
        for i, p in enumerate(s["points"]):
            q = dict(p, segment=s["hash"], special="anchor" if p["start"] == "anchor" else "none")
            if i == len(s["points"]) - 1 and s["end"].startswith("fold?"):
                q["special"] = "fold"
            pts.append(q)
        pts += [dict(b, segment=s["hash"], special="bautin") for b in s["bautin"]]
    pts.sort(key=lambda q: (q["p"], q["start"] == "anchor"))
    out = []
    for q in pts:
        if out and abs(q["p"] - out[-1]["p"]) <= 1e-12 * q["p"]:
            agree = max(agree, abs(q["omega_hb"] - out[-1]["omega_hb"]) / q["omega_hb"])
            if out[-1]["start"] == "anchor" and q["start"] != "anchor":
                out[-1] = q
            continue
        out.append(q)
    for a, b in zip(out[:-1], out[1:], strict=False):  # the pair stops (or starts) being first
        if a["rightmost"] != b["rightmost"]:
            (b if a["rightmost"] else a)["special"] = "double_hopf"
    return out, agree


def _local_exponent(p, w) -> np.ndarray:
    lp, lw = np.log(p), np.log(w)
    return np.gradient(lw, lp) if lp.size >= 2 else np.full(lp.size, np.nan)


def _fill(curves: list[list[dict]], shape: tuple, n: int, pname: str):
    vals = {k: np.full((*shape, n), np.nan) for k in (pname, *POINT_VARS)}
    flags = {k: np.full((*shape, n), -9, dtype=np.int8) for k in FLAG_VARS}
    rightmost = np.full((*shape, n), -1, dtype=np.int8)
    for flat, pts in enumerate(curves):
        idx = np.unravel_index(flat, shape) if shape else ()
        for j, q in enumerate(pts):
            at = (*idx, j)
            vals[pname][at] = q["p"]
            for k in POINT_VARS:
                src = SOURCE.get(k, k)
                if src in q:
                    vals[k][at] = q[src]
            err = q["lyapunov_error"]
            vals["lyapunov_sign_confidence"][at] = abs(q["lyapunov"]) / err if err > 0 else np.inf
            vals["predictor_error"][at] = (q["omega_hb"] - q["predicted"]) / q["omega_hb"]
            conf = vals["lyapunov_sign_confidence"][at]
            crit = ("undecided" if conf <= SIGN_DECIDED else
                    "subcritical" if q["lyapunov"] > 0 else "supercritical")
            flags["criticality"][at] = CRIT_CODES[crit]
            flags["start"][at] = START_CODES.get(q["start"], -9)
            flags["special"][at] = SPECIAL_CODES[q["special"]]
            rightmost[at] = q["rightmost"]
        m = len(pts)
        if m:
            vals["local_exponent"][(*idx, slice(0, m))] = _local_exponent(
                vals[pname][(*idx, slice(0, m))], vals["omega_hb"][(*idx, slice(0, m))])
    return vals, flags, rightmost


def _flag_attrs(doc, codes) -> dict:
    items = sorted(codes.items(), key=lambda kv: kv[1])
    return {"units": "1", "long_name": doc, "_FillValue": np.int8(-9),
            "flag_values": np.array([v for _, v in items], dtype=np.int8),
            "flag_meanings": " ".join(k for k, _ in items)}


def _fit_vars(vals, pname, dims, shape, through, unit, paper_m) -> dict:
    from pipeline.sweeps.fit import fit_power_law

    out = {}
    lo, hi = (min(through), max(through)) if len(through) >= 2 else (-np.inf, np.inf)
    for tag, (a, b) in (("", (lo, hi)), ("all_", (-np.inf, np.inf))):
        res = {k: np.full(shape, np.nan) for k in ("m", "m_lo", "m_hi", "c", "n")}
        for idx in np.ndindex(*shape) if shape else [()]:
            p, w = vals[pname][idx], vals["omega_hb"][idx]
            sel = np.isfinite(p) & (p >= a * (1 - 1e-12)) & (p <= b * (1 + 1e-12))
            f = fit_power_law(p[sel], w[sel])
            for k in res:
                res[k][idx] = getattr(f, k)
        span = "the pointwise range" if tag == "" else "the whole curve"
        for k, v in res.items():
            u = {"c": f"Hz / ({unit})^m", "n": "1"}.get(k, "1")
            out[f"fit_{k}_{tag}{pname}"] = xr.Variable(dims, v, {
                "units": u, "long_name": f"power-law fit omega_HB = c {pname}^m over {span}: "
                f"{k} (m_lo, m_hi: 95 % interval)", "paper_m": paper_m})
    return out


def build_curve_cube(sweep, outcome: dict) -> xr.Dataset:
    """The continuation sweep's cube (module doc) from run_map's outcome."""
    from pipeline.sweeps.cube import _axis_coords, _sweep_attrs
    from pipeline.sweeps.spec import PAPER_EXPONENTS, alias, key_meta

    c = sweep.curve
    pname = alias(c.key)
    unit, doc = key_meta(c.key)
    dims = [alias(k) for k in sweep.axes]
    shape = tuple(len(v) for v in sweep.axes.values())
    by_curve: dict[int, list] = {}
    for s in outcome["segments"]:
        by_curve.setdefault(s["curve"], []).append(s)
    ncurves = int(np.prod(shape)) if shape else 1
    merged = [_curve_points(by_curve.get(i, [])) for i in range(ncurves)]
    curves = [m[0] for m in merged]
    n = max(1, max(len(x) for x in curves))
    vals, flags, rightmost = _fill(curves, shape, n, pname)
    pd = [*dims, "point"]
    data = {pname: xr.Variable(pd, vals[pname], {
        "units": unit, "long_name": f"curve parameter p: {doc}", "scene_key": c.key})}
    for k, (u, ln, _) in POINT_VARS.items():
        data[k] = xr.Variable(pd, vals[k], {"units": u, "long_name": ln})
    data["omega_hb_lo"] = xr.Variable(pd, vals["omega_hb"] * (1 - c.rtol), {
        "units": "Hz", "long_name": f"omega_HB minus its tolerance (relative {c.rtol:g})"})
    data["omega_hb_hi"] = xr.Variable(pd, vals["omega_hb"] * (1 + c.rtol), {
        "units": "Hz", "long_name": f"omega_HB plus its tolerance (relative {c.rtol:g})"})
    for k, (ln, codes) in FLAG_VARS.items():
        data[k] = xr.Variable(pd, flags[k], _flag_attrs(ln, codes))
    data["rightmost"] = xr.Variable(pd, rightmost, {
        "units": "1", "long_name": "the crossing pair is the rightmost of the full spectrum",
        "_FillValue": np.int8(-1), "flag_values": np.array([0, 1], dtype=np.int8),
        "flag_meanings": "no yes"})
    data["n_points"] = xr.Variable(dims, np.reshape([len(x) for x in curves], shape).astype(
        np.int64), {"units": "1", "long_name": "points on the curve"})
    data["anchor_agreement"] = xr.Variable(dims, np.reshape([m[1] for m in merged], shape), {
        "units": "1", "long_name": "largest |omega_HB(anchor, pointwise) - omega_HB(continued)| "
        "/ omega_HB where two segments meet"})
    data.update(_fit_vars(vals, pname, dims, shape, c.through, unit,
                          PAPER_EXPONENTS.get(c.key, np.nan)))
    attrs = _sweep_attrs(sweep, "motor.frequency")
    attrs.update(_outcome_attrs(sweep, outcome, curves, pname))
    return xr.Dataset(data, coords=_axis_coords(sweep.axes), attrs=attrs)


def _outcome_attrs(sweep, outcome, curves, pname) -> dict:
    segs = outcome["segments"]
    allp = [q for cu in curves for q in cu]
    return {
        "title": f"whirl map {sweep.name}: Hopf curves omega_HB({pname})",
        "format_version": FORMAT_VERSION,
        "curve_key": sweep.curve.key,
        "curve_json": json.dumps(sweep.curve.to_dict()),
        "code_version": outcome["code_version"],
        "code_fingerprint": outcome.get("code_fingerprint", ""),
        "segments_json": json.dumps([{k: s[k] for k in ("hash", "curve", "p0", "p_end", "end",
                                                        "n_stored", "n_computed")}
                                     for s in segs]),
        "bautin_points": len([q for q in allp if q["special"] == "bautin"]),
        "points": len(allp),
        "points_computed": int(sum(s["n_computed"] for s in segs)),
        "points_wall_time_s": float(sum(q["wall_time_s"] for q in allp)),
        "points_cpu_time_s": float(sum(q["cpu_time_s"] for q in allp)),
        "map_wall_time_s": float(outcome["wall_time_s"]),
        "host": socket.gethostname(),
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
