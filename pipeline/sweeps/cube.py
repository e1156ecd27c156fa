"""The result cube results/<sweep>.nc: one xarray Dataset per sweep.

Layout
- grid sweeps: dimensions = the sweep axes (short names: omega, a, a3, mu, L_f, r0,
  tilt, ...; each coordinate carries units, long_name and its scene_key); every
  per-run variable has all of them.
- bisect sweeps: dimensions = the other axes + ``trial`` (the runs of one
  bisection, in the order they were made); the bisected value of each trial is a
  variable (e.g. ``omega``), and the result per point is ``<name>_c`` (e.g.
  ``omega_c``, the geometric mean of the bracket) with ``<name>_c_lo`` /
  ``<name>_c_hi`` (the bracket), ``<name>_c_status`` and ``<name>_c_runs``.
- grid sweeps with omega as an axis get ``omega_c`` and its bracket too, from the
  highest twirling and the lowest overwhirling frequency.
- fits: for every other numeric axis X, omega_c = c X^m fitted over X for each
  combination of the remaining axes: ``fit_m_<X>``, ``fit_m_lo_<X>``,
  ``fit_m_hi_<X>`` (95 % interval), ``fit_c_<X>``, ``fit_n_<X>``.

Per-run variables: label (int8 codes with flag_values/flag_meanings; -1 =
missing: no run at that index), final axis angle and curvature, tip radius,
crankshafting frequency, growth rate (with its interval) and confidence, the time
the label was decided, simulated time reached, horizon, wall time, steps, RHS
evaluations, error estimate, status, the label's reason, the stop reason, the
run's hash and its resolved configuration (TOML text, for ``whirl rerun``).
Attributes: the sweep file's text, the code version, the classifier settings,
run counts and costs, the Numba warm-up record.
"""

from __future__ import annotations

import itertools
import json
import math
import socket
from dataclasses import dataclass, field
from datetime import datetime, timezone

import numpy as np
import xarray as xr

from pipeline.sweeps.classify import FLAG_MEANINGS, FLAG_VALUES, MISSING, OVERWHIRLING, TWIRLING
from pipeline.sweeps.fit import fit_power_law
from pipeline.sweeps.spec import PAPER_EXPONENTS, alias, key_meta

FORMAT_VERSION = "whirl-cube-1"

# per-run variables: name -> (summary key, kind, units, long_name)
RUN_VARS = {
    "final_axis_angle": ("final_axis_angle", "f", "degree", "axis angle at the end of the run"),
    "final_axis_curvature": (
        "final_axis_curvature",
        "f",
        "um-1",
        "mean curvature of the helical axis at the end of the run",
    ),
    "max_axis_angle": ("max_axis_angle", "f", "degree", "largest axis angle during the run"),
    "twirling_floor": (
        "twirling_floor",
        "f",
        "degree",
        "axis angle of the untilted helix (the level a twirling run relaxes to)",
    ),
    "final_tip_radius": (
        "final_tip_radius",
        "f",
        "um",
        "distance of the free end from the z axis at the end of the run",
    ),
    "crank_frequency": (
        "crank_frequency",
        "f",
        "Hz",
        "crankshafting frequency (rotation rate of the axis azimuth about z)",
    ),
    "growth_rate": (
        "growth_rate",
        "f",
        "s-1",
        "fitted growth rate sigma of the tilt (last window)",
    ),
    "growth_rate_lo": ("growth_rate_lo", "f", "s-1", "lower end of the growth rate's interval"),
    "growth_rate_hi": ("growth_rate_hi", "f", "s-1", "upper end of the growth rate's interval"),
    "trend_confidence": (
        "trend_confidence",
        "f",
        "1",
        "confidence (1 - p) of a non-zero exponential trend of the tilt",
    ),
    "leaning": (
        "leaning",
        "i",
        "1",
        "sign of the last trend: +1 overwhirling, -1 twirling, 0 none",
    ),
    "t_decided": ("t_decided_s", "f", "s", "simulated time at which the label became certain"),
    "t_stop": ("t_stop_s", "f", "s", "simulated time reached (early stop or horizon)"),
    "horizon": ("horizon_s", "f", "s", "horizon t_max of the run (time.t_end)"),
    "wall_time": ("wall_time_s", "f", "s", "wall-clock time of the run"),
    "steps": ("steps", "i", "1", "time steps taken"),
    "rhs_evals": ("rhs_evals", "i", "1", "right-hand-side evaluations"),
    "error_estimate": (
        "error_estimate",
        "f",
        "1",
        "integrator's last error estimate (adaptive only)",
    ),
    "status": ("status", "s", "1", "solver status (ok, diverged, failed)"),
    "label_reason": ("label_reason", "s", "1", "why the run got its label (rule, numbers, time)"),
    "stop_reason": (
        "stop_reason",
        "s",
        "1",
        "why the run was stopped early (empty: ran to horizon)",
    ),
    "run_hash": ("run_hash", "s", "1", "hash of the resolved configuration and code version"),
    "config_toml": ("config_toml", "s", "1", "resolved scene configuration of the run (TOML)"),
}


def _empty(kind, shape):
    if kind == "f":
        return np.full(shape, np.nan)
    if kind == "i":
        return np.full(shape, -1, dtype=np.int64)
    return np.full(shape, "", dtype=object)


def _coord(key, values):
    unit, doc = key_meta(key)
    return xr.Variable(
        alias(key), np.asarray(values), {"units": unit, "long_name": doc, "scene_key": key}
    )


def _label_var(dims, data):
    return xr.Variable(
        dims,
        data.astype(np.int8),
        {
            "long_name": "dynamical state of the run",
            "units": "1",
            "flag_values": FLAG_VALUES,
            "flag_meanings": FLAG_MEANINGS,
            "missing_code": np.int8(MISSING),
            "comment": "decided by pipeline.sweeps.classify from the trend of the axis angle",
        },
    )


def _fill(vars_, idx, summary):
    for name, (key, kind, _, _) in RUN_VARS.items():
        v = summary.get(key)
        if v is None or (isinstance(v, str) and kind != "s" and v == ""):
            continue
        vars_[name][idx] = v


def _critical_from_grid(labels, omegas):
    """(omega_c, lo, hi, status) from labels along omega (sorted ascending)."""
    order = np.argsort(omegas)
    om = np.asarray(omegas, float)[order]
    lb = np.asarray(labels)[order]
    over = om[lb == OVERWHIRLING]
    twirl = om[lb == TWIRLING]
    if over.size == 0 or twirl.size == 0:
        return (
            math.nan,
            (twirl.max() if twirl.size else math.nan),
            (over.min() if over.size else math.nan),
            "no_bracket",
        )
    hi = over.min()
    below = twirl[twirl < hi]
    if below.size == 0:
        return math.nan, math.nan, hi, "no_bracket"
    lo = below.max()
    status = "non_monotonic" if twirl.max() > hi else "bracketed"
    return math.sqrt(lo * hi), lo, hi, status


# ---- the cube, step by step ----------------------------------------------------------------
#
# build_cube = axis coordinates + the mode's part (CUBE_MODES[sweep.mode]: the per-run
# variables, and the critical value it finds, if any) + the critical value's variables and
# its power-law fits + the attributes. A new sweep mode plugs in as one more entry of
# CUBE_MODES: a function (sweep, outcome) -> ModePart.


@dataclass
class Critical:
    """A critical value of `key` at every point of the `other` axes, with its bracket.

    c, lo, hi: arrays over the `other` axes, in the units of `key` (key_meta); status: the
    bracket's state (str); runs: runs per point (bisect only, else None); how: the comment
    saying how c was obtained.
    """

    key: str
    other: list[str]
    c: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    status: np.ndarray
    how: str
    runs: np.ndarray | None = None
    suffix: str = "_c"  # the variable is alias(key) + suffix: omega_c, or omega_hb (hopf)
    lo_doc: str = "largest twirling value of {key}"
    hi_doc: str = "smallest overwhirling value of {key}"
    status_doc: str = ""  # long_name of <name>_status (default: the bracket states)

    @property
    def name(self) -> str:
        return alias(self.key) + self.suffix


@dataclass
class ModePart:
    """What a sweep mode adds to the cube: data variables (in order), extra coordinates
    (e.g. ``trial``) and the critical value it determines (None: no ``<name>_c``)."""

    data: dict[str, xr.Variable]
    coords: dict[str, xr.Variable] = field(default_factory=dict)
    critical: Critical | None = None


def _axis_coords(axes: dict) -> dict[str, xr.Variable]:
    """One coordinate per sweep axis, by short name, with its units, long_name and scene_key."""
    return {alias(k): _coord(k, v) for k, v in axes.items()}


def _run_arrays(shape: tuple) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Empty per-run arrays of `shape` (NaN / -1 / ""), and labels all MISSING."""
    vars_ = {n: _empty(kind, shape) for n, (_, kind, _, _) in RUN_VARS.items()}
    return vars_, np.full(shape, MISSING, dtype=np.int64)


def _run_variables(run_dims: list[str], vars_: dict[str, np.ndarray]) -> dict[str, xr.Variable]:
    """The RUN_VARS as variables on `run_dims`, each with its units and long_name."""
    data = {}
    for name, (_key, kind, unit, long_name) in RUN_VARS.items():
        arr = vars_[name]
        if kind == "s":
            arr = arr.astype(str)
        data[name] = xr.Variable(run_dims, arr, {"units": unit, "long_name": long_name})
    return data


def _grid_part(sweep, outcome: dict) -> ModePart:
    """Grid mode: label and per-run variables on the axes; omega_c when omega is an axis."""
    axes = sweep.axes
    dims = [alias(k) for k in axes]
    vars_, labels = _run_arrays(tuple(len(v) for v in axes.values()))
    for rec in outcome["records"]:
        idx = tuple(axes[k].index(rec["point"][k]) for k in axes)
        labels[idx] = rec["label_code"]
        _fill(vars_, idx, rec)
    crit = _grid_critical(axes, labels) if "motor.frequency" in axes else None
    data = {"label": _label_var(dims, labels), **_run_variables(dims, vars_)}
    return ModePart(data, critical=crit)


def _grid_critical(axes: dict, labels: np.ndarray) -> Critical:
    """omega_c (Hz) and its bracket at each point of the other axes, from the grid's labels."""
    key = "motor.frequency"
    other = [k for k in axes if k != key]
    ax = list(axes).index(key)
    oshape = tuple(len(axes[k]) for k in other)
    c, lo, hi = (np.full(oshape, np.nan) for _ in range(3))
    st = np.full(oshape, "", dtype=object)
    for oidx in itertools.product(*(range(n) for n in oshape)):
        full = list(oidx)
        full.insert(ax, slice(None))
        c[oidx], lo[oidx], hi[oidx], st[oidx] = _critical_from_grid(labels[tuple(full)], axes[key])
    how = "geometric mean of the highest twirling and lowest overwhirling grid value"
    return Critical(key, other, c, lo, hi, st, how)


def _bisect_part(sweep, outcome: dict) -> ModePart:
    """Bisect mode: per-run variables on the axes + ``trial``, the bisected value of each
    trial (units of bisect.key) and the bisection's critical value per point."""
    key = sweep.bisect.key
    labels, vars_, tried, crit = _bisect_trials(sweep, outcome)
    run_dims = [alias(k) for k in sweep.axes] + ["trial"]
    trial = xr.Variable(
        "trial",
        np.arange(labels.shape[-1]),
        {"units": "1", "long_name": "index of the run in the bisection"},
    )
    unit, doc = key_meta(key)
    data = {
        "label": _label_var(run_dims, labels),
        alias(key): xr.Variable(
            run_dims,
            tried,
            {"units": unit, "long_name": f"bisected value of the run: {doc}", "scene_key": key},
        ),
        **_run_variables(run_dims, vars_),
    }
    return ModePart(data, coords={"trial": trial}, critical=crit)


def _bisect_trials(sweep, outcome: dict):
    """Labels, per-run arrays and tried values (axes + trial), and the Critical of each
    bisection (its bracket and status as the BisectState left them, runs per point)."""
    axes = sweep.axes
    shape = tuple(len(v) for v in axes.values())
    states = outcome["states"]
    n_trial = max([len(s.trials) for s in states] + [1])
    vars_, labels = _run_arrays(shape + (n_trial,))
    tried = np.full(shape + (n_trial,), np.nan)
    by_hash = {r.get("run_hash"): r for r in outcome["records"]}
    c, lo, hi = (np.full(shape, np.nan) for _ in range(3))
    st = np.full(shape, "", dtype=object)
    runs = np.zeros(shape, dtype=np.int64)
    points = sweep.points()
    for state, _p, oidx in zip(
        states, points, itertools.product(*(range(n) for n in shape)), strict=False
    ):
        for j, (val, _, h) in enumerate(state.trials):
            rec = by_hash.get(h)
            tried[oidx + (j,)] = val
            if rec is None:
                continue
            labels[oidx + (j,)] = rec["label_code"]
            _fill(vars_, oidx + (j,), rec)
        c[oidx], lo[oidx], hi[oidx] = state.critical, state.lo, state.hi
        st[oidx], runs[oidx] = state.status, len(state.trials)
    how = "geometric mean of the bisection bracket"
    crit = Critical(sweep.bisect.key, list(axes), c, lo, hi, st, how, runs)
    return labels, vars_, tried, crit


# Hopf mode: the figures of each point's Hopf point (pipeline.sweeps.hopf.HOPF_KEYS):
# name -> (units, long_name); omega_hb itself is the Critical (units of hopf.key).
HOPF_VARS = {
    "crossing_frequency": ("rad/s", "Im lambda at the Hopf point (motor frame)"),
    "precession_frequency": ("Hz", "lab-frame precession frequency, omega - Im lambda/(2 pi)"),
    "growth_slope": ("1/s per unit of the parameter", "d Re lambda / d parameter at the Hopf point"),
    "lyapunov": ("1", "first Lyapunov coefficient l1 (Kuznetsov; > 0: subcritical; "
                 "unit-norm eigenvector in chart units)"),
    "residual": ("um/s", "rms |u - Omega x X| of the steady state at the Hopf point"),
    "newton_iterations": ("1", "Newton iterations of the whole search"),
    "wall_time": ("s", "wall time of the Hopf computation"),
}


def _hopf_part(sweep, outcome: dict) -> ModePart:
    """Hopf mode: omega_hb (units of hopf.key) at every grid point with its figures, the
    criticality as a flag, and omega_hb as the Critical (bracket = the search's tolerance)."""
    from pipeline.sweeps.hopf import CRITICALITY_CODES

    axes, rtol = sweep.axes, sweep.hopf.rtol
    dims = [alias(k) for k in axes]
    shape = tuple(len(v) for v in axes.values())
    vals = {n: np.full(shape, np.nan) for n in ("omega_hb", *HOPF_VARS)}
    crit_code = np.zeros(shape, dtype=np.int64)
    status = np.full(shape, "missing", dtype=object)
    for rec in outcome["records"]:
        idx = tuple(axes[k].index(rec["point"][k]) for k in axes)
        status[idx] = rec.get("status") or "failed"
        if status[idx] != "ok":
            continue
        vals["omega_hb"][idx] = rec["omega_hb"]
        for n in HOPF_VARS:
            v = rec.get("wall_time_s" if n == "wall_time" else n)
            vals[n][idx] = np.nan if v is None else float(v)
        crit_code[idx] = CRITICALITY_CODES.get(rec.get("criticality"), 0)
    data = {n: xr.Variable(dims, vals[n], {"units": u, "long_name": d})
            for n, (u, d) in HOPF_VARS.items()}
    data["criticality"] = xr.Variable(dims, crit_code, {
        "units": "1", "long_name": "criticality of the Hopf bifurcation (sign of l1)",
        "flag_values": np.array([-1, 0, 1], dtype=np.int64),
        "flag_meanings": "supercritical missing subcritical"})
    crit = Critical(
        sweep.hopf.key, list(axes), vals["omega_hb"], vals["omega_hb"] * (1 - rtol),
        vals["omega_hb"] * (1 + rtol), status,
        "Hopf point of the relative equilibrium (solver.bifurcation.hopf): the rightmost "
        f"complex pair crosses Re = 0, located to relative {rtol:g}",
        suffix="_hb", lo_doc="lower end of the Hopf search's tolerance on {key}",
        hi_doc="upper end of the Hopf search's tolerance on {key}",
        status_doc="state of the Hopf computation: ok, failed (reason in the point's file), missing")
    return ModePart(data, critical=crit)


# the cube's part of each sweep mode: (sweep, outcome) -> ModePart
CUBE_MODES = {"grid": _grid_part, "bisect": _bisect_part, "hopf": _hopf_part}

_STATUS_DOC = (
    "state of the bracket: converged, soft (an undecided run's leaning "
    "was used), bracketed, "
    "no_bracket, no_decision, non_monotonic, max_runs, above_upper (twirls at bisect.upper), "
    "below_lower (overwhirls at bisect.lower)"
)


def _critical_vars(crit: Critical) -> dict[str, xr.Variable]:
    """``<name>_c`` with ``_lo``, ``_hi`` (units of the key), ``_status`` and ``_runs``."""
    cname = crit.name
    unit, _doc = key_meta(crit.key)
    odims = [alias(k) for k in crit.other]
    attrs = {"units": unit, "long_name": f"critical value of {crit.key}", "comment": crit.how}
    data = {
        cname: xr.Variable(odims, crit.c, {**attrs, "scene_key": crit.key}),
        cname + "_lo": xr.Variable(
            odims, crit.lo, {"units": unit, "long_name": crit.lo_doc.format(key=crit.key)}
        ),
        cname + "_hi": xr.Variable(
            odims,
            crit.hi,
            {"units": unit, "long_name": crit.hi_doc.format(key=crit.key)},
        ),
        cname + "_status": xr.Variable(
            odims, crit.status.astype(str), {"units": "1", "long_name": crit.status_doc or _STATUS_DOC}
        ),
    }
    if crit.runs is not None:
        data[cname + "_runs"] = xr.Variable(
            odims, crit.runs, {"units": "1", "long_name": "runs of the bisection"}
        )
    return data


def _fit_vars(crit: Critical, coords: dict, axes: dict) -> dict[str, xr.Variable]:
    """The power-law fits ``fit_*_<X>`` of ``<name>_c`` = c X^m over every numeric axis X
    (at least two values, all > 0), one per combination of the remaining axes."""
    odims = [alias(k) for k in crit.other]
    ocoords = {d: coords[d] for d in odims}
    cvals = xr.DataArray(crit.c, dims=odims, coords=ocoords)
    # log-uncertainty of each critical value: uniform within its bracket
    with np.errstate(invalid="ignore", divide="ignore"):
        lsig = np.log(np.asarray(crit.hi, float) / np.asarray(crit.lo, float)) / math.sqrt(12.0)
    lsig = xr.DataArray(lsig, dims=odims, coords=ocoords)
    data = {}
    for k in crit.other:
        vals = axes[k]
        if len(vals) < 2 or not all(isinstance(v, (int, float)) and v > 0 for v in vals):
            continue
        data.update(_fit_over(crit, k, cvals, lsig))
    return data


def _fit_over(crit: Critical, k: str, cvals: xr.DataArray, lsig: xr.DataArray) -> dict:
    """The five fit variables over axis `k`: exponent m (1) with its 95 % interval, prefactor
    c (units of the critical value over those of k^m) and the number of points."""
    xa = alias(k)
    rest = [d for d in cvals.dims if d != xa]
    rshape = tuple(cvals.sizes[d] for d in rest)
    m, mlo, mhi, cc, nn = (np.full(rshape, np.nan) for _ in range(5))
    for ridx in itertools.product(*(range(n) for n in rshape)):
        sel = cvals.isel(dict(zip(rest, ridx, strict=False)))
        ssel = lsig.isel(dict(zip(rest, ridx, strict=False)))
        f = fit_power_law(sel[xa].values, sel.values, sigma=ssel.values)
        m[ridx], mlo[ridx], mhi[ridx], cc[ridx], nn[ridx] = f.m, f.m_lo, f.m_hi, f.c, f.n
    cname = crit.name
    cunit, xunit = key_meta(crit.key)[0], key_meta(k)[0]
    base = _fit_base_attrs(crit, k)
    return {
        f"fit_m_{xa}": xr.Variable(
            rest, m, {**base, "units": "1", "long_name": f"exponent m of {cname} = c {xa}^m"}
        ),
        f"fit_m_lo_{xa}": xr.Variable(rest, mlo, _fit_interval_attrs(base, "lower")),
        f"fit_m_hi_{xa}": xr.Variable(rest, mhi, _fit_interval_attrs(base, "upper")),
        f"fit_c_{xa}": xr.Variable(
            rest,
            cc,
            {
                **base,
                "units": f"({cunit}) ({xunit})-m",
                "long_name": f"prefactor c of {cname} = c {xa}^m",
            },
        ),
        f"fit_n_{xa}": xr.Variable(
            rest, nn, {**base, "units": "1", "long_name": "points in the fit"}
        ),
    }


def _fit_base_attrs(crit: Critical, k: str) -> dict:
    """Attributes shared by the fit variables over axis `k`: what is fitted, how, the paper's m."""
    crit_key = crit.key
    cname, xa = crit.name, alias(k)
    base = {
        "fit_of": cname,
        "fit_over": xa,
        "formula": f"{cname} = c * {xa}^m",
        "method": "weighted least squares on log-log, each critical value uniform in "
        "its bracket (sigma = log(hi/lo)/sqrt(12)); se(m)^2 = a-priori + "
        "residual-scatter part; Student-t interval on m",
    }
    if k in PAPER_EXPONENTS and crit_key == "motor.frequency":
        base["paper_m"] = PAPER_EXPONENTS[k]
    return base


def _fit_interval_attrs(base: dict, end: str) -> dict:
    """Attributes of the `end` ("lower" / "upper") end of m's 95 % interval (units 1)."""
    return {
        **base,
        "units": "1",
        "long_name": f"{end} end of m's 95 % interval",
        "confidence_level": 0.95,
    }


def _sweep_attrs(sweep, crit_key: str | None) -> dict:
    """Attributes that describe the sweep: its file, scene, axes, classifier, horizon, bisect."""
    return {
        "title": f"whirl sweep {sweep.name}",
        "format_version": FORMAT_VERSION,
        "Conventions": "CF-1.8",
        "sweep_name": sweep.name,
        "sweep_file": str(sweep.path),
        "sweep_toml": sweep.text,
        "sweep_mode": sweep.mode,
        "description": sweep.description,
        "base_scene_file": str(sweep.scene_path),
        "base_scene_toml": sweep.base_scene.to_toml(),
        "axes": json.dumps({alias(k): k for k in sweep.axes}),
        "critical_key": crit_key or "",
        "classify_json": json.dumps(sweep.thresholds.to_dict()),
        "horizon_json": json.dumps(
            {
                k: (v if not (isinstance(v, float) and math.isinf(v)) else "inf")
                for k, v in vars(sweep.horizon).items()
            }
        ),
        "bisect_json": json.dumps(vars(sweep.bisect)) if sweep.bisect else "",
        "hopf_json": json.dumps(sweep.hopf.to_dict()) if sweep.hopf else "",
    }


def _outcome_attrs(outcome: dict) -> dict:
    """Attributes of how the sweep ran: code version, run counts, costs (s, steps), workers,
    Numba warm-up, host and creation time (UTC)."""
    records = outcome["records"]
    return {
        "code_version": outcome["code_version"],
        "code_fingerprint": outcome.get("code_fingerprint", ""),
        "runs": len(records),
        "runs_computed": outcome["n_computed"],
        "runs_stored_before": outcome["n_cached"],
        "sweep_wall_time_s": float(outcome["wall_time_s"]),
        "runs_wall_time_s": float(np.nansum([r.get("wall_time_s") or 0.0 for r in records])),
        "runs_steps": int(np.nansum([r.get("steps") or 0 for r in records])),
        "n_workers": int(outcome.get("n_workers", 0)),
        "numba_warmup": json.dumps(outcome.get("numba_warmup", {})),
        "host": socket.gethostname(),
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }


def fit_values(ds, x: str, sel: dict | None = None, names=("m", "m_lo", "m_hi")) -> tuple:
    """The cube's power-law fit over axis x at the selection of the other axes: the values
    of fit_<name>_<x> for each name (m, m_lo, m_hi, c, n); NaN when the cube has no fit."""
    if ds is None or f"fit_m_{x}" not in ds:
        return (math.nan,) * len(names)
    return tuple(float(ds[f"fit_{n}_{x}"].sel(sel)) if sel else float(ds[f"fit_{n}_{x}"])
                 for n in names)


def build_cube(sweep, outcome: dict) -> xr.Dataset:
    """The cube of a finished sweep from run_sweep's records and bisection states.

    Steps: the axis coordinates; the mode's part (CUBE_MODES: label and per-run variables,
    extra coordinates, the critical value it finds); the critical value's variables and its
    power-law fits; the attributes.
    """
    coords = _axis_coords(sweep.axes)
    part = CUBE_MODES[sweep.mode](sweep, outcome)
    coords.update(part.coords)
    data = dict(part.data)
    crit = part.critical
    if crit is not None:
        data.update(_critical_vars(crit))
        data.update(_fit_vars(crit, coords, sweep.axes))
    attrs = {**_sweep_attrs(sweep, crit.key if crit else None), **_outcome_attrs(outcome)}
    return xr.Dataset(data, coords=coords, attrs=attrs)
