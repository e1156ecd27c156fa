"""Linear stability as data: the steady state, its spectrum and the Hopf point as xarray
Datasets, and the Dask task of a ``mode = "hopf"`` sweep.

The numerics are solver.bifurcation's (steady state in the motor's frame, spectrum, Hopf
point with the first Lyapunov coefficient); this module only turns them into files with
units, the resolved scene, the code version and the cost, and never raises on a failed
computation inside a sweep (it is stored as ``failed`` with the reason, like a run).

Files:
- ``modes_dataset``: the steady state in the lab frame at t = 0 (X, D), the rightmost
  eigenvalues (growth rate 1/s, frequency rad/s in the motor frame, lab precession Hz) and
  the leading mode shapes (point displacements um, rotations rad; real and imaginary parts).
- ``hopf_dataset``: the same at the Hopf point, with the Hopf point's figures as attributes
  (``omega_hb``, ``crossing_frequency``, ``precession_frequency``, ``growth_slope``,
  ``lyapunov``, ``criticality``, ``residual``, ``newton_iterations``, ``wall_time_s``).
"""

from __future__ import annotations

import json
import math
import traceback

import numpy as np
import xarray as xr

from pipeline.sweeps.store import provenance

# the figures of a Hopf point that a sweep's summary, the cube and `whirl hopf --json` carry
HOPF_KEYS = (
    "omega_hb", "crossing_frequency", "precession_frequency", "growth_slope", "lyapunov",
    "criticality", "residual", "residual_w", "newton_iterations", "evaluations",
    "spectrum_method", "rightmost", "wall_time_s",
)
CRITICALITY_CODES = {"subcritical": 1, "supercritical": -1}


def _state_vars(X: np.ndarray, D: np.ndarray) -> dict:
    return {
        "X": (("point", "xyz"), X, {"units": "um", "long_name": "steady state, positions "
                                    "(lab frame at t = 0 = motor frame)"}),
        "D": (("point", "director", "xyz"), D, {"units": "1", "long_name": "steady state, "
                                                "triads (rows D1, D2, D3)"}),
    }


def _spectrum_vars(lams: np.ndarray, modes: np.ndarray | None, omega_hz: float, M: int) -> dict:
    out = {
        "growth_rate": (("eigen",), lams.real, {"units": "1/s", "long_name":
                        "Re lambda: growth rate of the mode (motor frame = lab)"}),
        "frequency": (("eigen",), lams.imag, {"units": "rad/s", "long_name":
                      "Im lambda: angular frequency of the mode in the motor's frame"}),
        "precession_frequency": (("eigen",), omega_hz - np.abs(lams.imag) / (2 * math.pi),
                                 {"units": "Hz", "long_name": "lab-frame frequency of the "
                                  "mode, omega - |Im lambda|/(2 pi)"}),
    }
    if modes is not None:
        k, n = modes.shape[:2]
        full = np.zeros((k, M, 6), complex)  # a tethered point 0 (the motor) stays at rest
        full[:, M - n:] = modes
        for part, fn in (("re", np.real), ("im", np.imag)):
            out[f"mode_displacement_{part}"] = (
                ("eigen", "point", "xyz"), fn(full[..., :3]),
                {"units": "um", "long_name": f"mode shape, point displacements ({part} part; "
                 "normalised to unit 2-norm in chart units)"})
            out[f"mode_rotation_{part}"] = (
                ("eigen", "point", "xyz"), fn(full[..., 3:]),
                {"units": "rad", "long_name": f"mode shape, triad rotation vectors ({part} part)"})
    return out


def modes_dataset(steady, spec) -> xr.Dataset:
    """A steady state (solver.bifurcation.steady.SteadyState) and its spectrum
    (solver.bifurcation.spectrum.Spectrum) as a Dataset."""
    ds = xr.Dataset({**_state_vars(steady.X, steady.D),
                     **_spectrum_vars(spec.eigenvalues, spec.modes, steady.omega_hz,
                                      steady.X.shape[0])})
    ds.attrs.update(provenance(steady.scene))
    ds.attrs.update({
        "title": "whirl modes: relative equilibrium in the motor's frame and its spectrum",
        "motor_frequency_hz": steady.omega_hz,
        "residual_um_s": steady.residual_u, "residual_rad_s": steady.residual_w,
        "newton_iterations": steady.iterations, "steady_wall_time_s": steady.wall_time_s,
        "jacobian_builds": steady.jacobian_builds, "rhs_evals": steady.rhs_evals,
        "spectrum_method": spec.method, "spectrum_wall_time_s": spec.wall_time_s,
    })
    return ds


def hopf_summary(hp) -> dict:
    """The HOPF_KEYS of a solver.bifurcation.hopf.HopfPoint as plain numbers/strings."""
    out = {}
    for k in HOPF_KEYS:
        v = getattr(hp, k)
        out[k] = v.item() if isinstance(v, np.generic) else v
    out["rightmost"] = int(bool(out["rightmost"]))  # netCDF attributes have no booleans
    out["lyapunov_steps_json"] = json.dumps({f"{k:g}": v for k, v in hp.lyapunov_steps.items()})
    return out


def hopf_dataset(hp, param_unit: str) -> xr.Dataset:
    """The Hopf point: its figures as attributes, the steady state and critical mode."""
    q = hp.mode[None] if hp.mode is not None else None
    lam = np.array([hp.eigenvalue])
    ds = xr.Dataset({**_state_vars(hp.steady.X, hp.steady.D),
                     **_spectrum_vars(lam, q, hp.steady.omega_hz, hp.steady.X.shape[0])})
    ds.attrs.update(provenance(hp.steady.scene))
    ds.attrs.update(hopf_summary(hp))
    ds.attrs.update({"title": "whirl hopf: Hopf point of the relative equilibrium",
                     "param": hp.param, "param_units": param_unit, "status": "ok"})
    return ds


def hopf_task(config_toml: str, name: str, opts: dict, path: str, extra: dict) -> dict:
    """Dask task of a hopf sweep: the Hopf point of one scene in opts["key"] from
    opts["guess"]; stored at path (atomically) as hopf_dataset, or as a ``failed`` file
    with the reason; returns the summary (label "hopf" or "failed")."""
    import time

    from pipeline.sweeps.spec import key_meta
    from pipeline.sweeps.store import write_atomic
    from solver.bifurcation.hopf import hopf_point
    from solver.config import scene_from_toml

    t0 = time.perf_counter()
    try:
        scene = scene_from_toml(config_toml, name=name)
        tols = {k: opts[k] for k in ("tol_u", "tol_w") if k in opts}
        hp = hopf_point(scene, key=opts["key"], guess=opts["guess"], step=opts["step"],
                        rtol=opts["rtol"], **tols)
        ds = hopf_dataset(hp, key_meta(opts["key"])[0])
        summary = {**hopf_summary(hp), "status": "ok", "reason": "", "label": "hopf"}
    except Exception as exc:  # stored, labelled, not retried
        why = f"{type(exc).__name__}: {exc}".replace("\n", " ")
        ds = xr.Dataset(attrs={"config_toml": config_toml, "status": "failed", "reason": why,
                               "traceback": traceback.format_exc()})
        summary = {"status": "failed", "reason": why, "label": "failed"}
    summary["wall_time_s"] = float(summary.get("wall_time_s") or time.perf_counter() - t0)
    summary.update(extra)
    ds.attrs.update({k: v for k, v in summary.items() if v is not None})
    ds.attrs["whirl_kind"] = "hopf"
    ds.attrs["hopf_json"] = json.dumps(opts)
    write_atomic(ds, path)
    return summary


def read_hopf_summary(attrs: dict) -> dict:
    """The summary of a stored hopf file from its attributes."""
    out = {k: attrs.get(k) for k in (*HOPF_KEYS, "status", "reason", "label", "run_hash")}
    for k, v in out.items():
        if isinstance(v, np.generic):
            out[k] = v.item()
    return out
