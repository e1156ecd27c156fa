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


def build_cube(sweep, outcome: dict) -> xr.Dataset:
    """The cube of a finished sweep from run_sweep's records and bisection states."""
    records = outcome["records"]
    axes = sweep.axes
    dims = [alias(k) for k in axes]
    shape = tuple(len(v) for v in axes.values())
    coords = {alias(k): _coord(k, v) for k, v in axes.items()}
    data = {}
    crit_key = None

    if sweep.mode == "grid":
        vars_ = {n: _empty(kind, shape) for n, (_, kind, _, _) in RUN_VARS.items()}
        labels = np.full(shape, MISSING, dtype=np.int64)
        for rec in records:
            idx = tuple(axes[k].index(rec["point"][k]) for k in axes)
            labels[idx] = rec["label_code"]
            _fill(vars_, idx, rec)
        run_dims = dims
        data["label"] = _label_var(run_dims, labels)
        if "motor.frequency" in axes:
            crit_key = "motor.frequency"
            other = [k for k in axes if k != crit_key]
            ax = list(axes).index(crit_key)
            oshape = tuple(len(axes[k]) for k in other)
            c, lo, hi = (np.full(oshape, np.nan) for _ in range(3))
            st = np.full(oshape, "", dtype=object)
            for oidx in itertools.product(*(range(n) for n in oshape)):
                full = list(oidx)
                full.insert(ax, slice(None))
                c[oidx], lo[oidx], hi[oidx], st[oidx] = _critical_from_grid(
                    labels[tuple(full)], axes[crit_key]
                )
            runs = None
    else:
        b = sweep.bisect
        crit_key = b.key
        other = list(axes)
        oshape = shape
        states = outcome["states"]
        n_trial = max([len(s.trials) for s in states] + [1])
        tshape = shape + (n_trial,)
        vars_ = {n: _empty(kind, tshape) for n, (_, kind, _, _) in RUN_VARS.items()}
        labels = np.full(tshape, MISSING, dtype=np.int64)
        tried = np.full(tshape, np.nan)
        by_hash = {r.get("run_hash"): r for r in records}
        points = sweep.points()
        c, lo, hi = (np.full(oshape, np.nan) for _ in range(3))
        st = np.full(oshape, "", dtype=object)
        runs = np.zeros(oshape, dtype=np.int64)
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
        run_dims = dims + ["trial"]
        coords["trial"] = xr.Variable(
            "trial",
            np.arange(n_trial),
            {"units": "1", "long_name": "index of the run in the bisection"},
        )
        data["label"] = _label_var(run_dims, labels)
        unit, doc = key_meta(crit_key)
        data[alias(crit_key)] = xr.Variable(
            run_dims,
            tried,
            {
                "units": unit,
                "long_name": f"bisected value of the run: {doc}",
                "scene_key": crit_key,
            },
        )

    for name, (_key, kind, unit, long_name) in RUN_VARS.items():
        arr = vars_[name]
        if kind == "s":
            arr = arr.astype(str)
        data[name] = xr.Variable(run_dims, arr, {"units": unit, "long_name": long_name})

    if crit_key is not None:
        cname = alias(crit_key) + "_c"
        unit, doc = key_meta(crit_key)
        odims = [alias(k) for k in other]
        how = (
            "geometric mean of the bisection bracket"
            if sweep.mode == "bisect"
            else "geometric mean of the highest twirling and lowest overwhirling grid value"
        )
        data[cname] = xr.Variable(
            odims,
            c,
            {
                "units": unit,
                "long_name": f"critical value of {crit_key}",
                "comment": how,
                "scene_key": crit_key,
            },
        )
        data[cname + "_lo"] = xr.Variable(
            odims, lo, {"units": unit, "long_name": f"largest twirling value of {crit_key}"}
        )
        data[cname + "_hi"] = xr.Variable(
            odims, hi, {"units": unit, "long_name": f"smallest overwhirling value of {crit_key}"}
        )
        data[cname + "_status"] = xr.Variable(
            odims,
            st.astype(str),
            {
                "units": "1",
                "long_name": "state of the bracket: converged, soft (an undecided run's leaning "
                "was used), bracketed, "
                "no_bracket, no_decision, non_monotonic, max_runs, above_upper (twirls at bisect.upper), "
                "below_lower (overwhirls at bisect.lower)",
            },
        )
        if runs is not None:
            data[cname + "_runs"] = xr.Variable(
                odims, runs, {"units": "1", "long_name": "runs of the bisection"}
            )
        crit = xr.DataArray(c, dims=odims, coords={d: coords[d] for d in odims})
        # log-uncertainty of each critical value: uniform within its bracket
        with np.errstate(invalid="ignore", divide="ignore"):
            lsig = np.log(np.asarray(hi, float) / np.asarray(lo, float)) / math.sqrt(12.0)
        lsig = xr.DataArray(lsig, dims=odims, coords={d: coords[d] for d in odims})
        for k in other:
            vals = axes[k]
            if len(vals) < 2 or not all(isinstance(v, (int, float)) and v > 0 for v in vals):
                continue
            xa = alias(k)
            rest = [d for d in odims if d != xa]
            rshape = tuple(crit.sizes[d] for d in rest)
            m, mlo, mhi, cc, nn = (np.full(rshape, np.nan) for _ in range(5))
            for ridx in itertools.product(*(range(n) for n in rshape)):
                sel = crit.isel(dict(zip(rest, ridx, strict=False)))
                ssel = lsig.isel(dict(zip(rest, ridx, strict=False)))
                f = fit_power_law(sel[xa].values, sel.values, sigma=ssel.values)
                m[ridx], mlo[ridx], mhi[ridx], cc[ridx], nn[ridx] = f.m, f.m_lo, f.m_hi, f.c, f.n
            cunit = key_meta(crit_key)[0]
            xunit = key_meta(k)[0]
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
            data[f"fit_m_{xa}"] = xr.Variable(
                rest, m, {**base, "units": "1", "long_name": f"exponent m of {cname} = c {xa}^m"}
            )
            data[f"fit_m_lo_{xa}"] = xr.Variable(
                rest,
                mlo,
                {
                    **base,
                    "units": "1",
                    "long_name": "lower end of m's 95 % interval",
                    "confidence_level": 0.95,
                },
            )
            data[f"fit_m_hi_{xa}"] = xr.Variable(
                rest,
                mhi,
                {
                    **base,
                    "units": "1",
                    "long_name": "upper end of m's 95 % interval",
                    "confidence_level": 0.95,
                },
            )
            data[f"fit_c_{xa}"] = xr.Variable(
                rest,
                cc,
                {
                    **base,
                    "units": f"({cunit}) ({xunit})-m",
                    "long_name": f"prefactor c of {cname} = c {xa}^m",
                },
            )
            data[f"fit_n_{xa}"] = xr.Variable(
                rest, nn, {**base, "units": "1", "long_name": "points in the fit"}
            )

    n_runs = len(records)
    attrs = {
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
        "axes": json.dumps({alias(k): k for k in axes}),
        "critical_key": crit_key or "",
        "classify_json": json.dumps(sweep.thresholds.to_dict()),
        "horizon_json": json.dumps(
            {
                k: (v if not (isinstance(v, float) and math.isinf(v)) else "inf")
                for k, v in vars(sweep.horizon).items()
            }
        ),
        "bisect_json": json.dumps(vars(sweep.bisect)) if sweep.bisect else "",
        "code_version": outcome["code_version"],
        "code_fingerprint": outcome.get("code_fingerprint", ""),
        "runs": n_runs,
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
    return xr.Dataset(data, coords=coords, attrs=attrs)
