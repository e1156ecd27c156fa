"""Selections from a result cube (``whirl query``) and single-point reruns (``whirl rerun``)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from solver.config import ConfigError

DEFAULT_VARS = (
    "label",
    "omega_c",
    "omega_hb",
    "omega_cf",
    "omega_cf_tol",
    "band_percent",
    "omega_hb_status",
    "criticality",
    "crossing_frequency",
    "precession_frequency",
    "residual",
    "final_axis_angle",
    "crank_frequency",
    "growth_rate",
    "t_stop",
    "wall_time",
    "status",
)


def open_cube(path):
    import xarray as xr

    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such file")
    try:
        ds = xr.open_dataset(path)
    except Exception as exc:
        raise ConfigError(f"{path}: not a readable netCDF file ({type(exc).__name__})") from None
    if "sweep_name" not in ds.attrs:
        raise ConfigError(f"{path}: not a whirl result cube (no sweep_name attribute)")
    return ds


def load_if_exists(path):
    """The dataset at path read into memory (file closed), or None when there is none."""
    import xarray as xr

    path = Path(path)
    if not path.exists():
        return None
    with xr.open_dataset(path) as ds:
        ds.load()
    return ds


def parse_where(items: list[str] | None) -> dict:
    """'a=0.01,omega=1500' (repeatable) -> {'a': 0.01, 'omega': 1500.0}."""
    out = {}
    for item in items or []:
        for part in item.split(","):
            part = part.strip()
            if not part:
                continue
            if "=" not in part:
                raise ConfigError(f"--where {part}: must be name=value")
            k, v = part.split("=", 1)
            try:
                out[k.strip()] = float(v)
            except ValueError:
                out[k.strip()] = v.strip()
    return out


def select(ds, where: dict):
    """Select by coordinate values (relative tolerance 1e-5, so that the 6 digits that the
    tables print select a value); bisected values match a trial."""
    sel = {}
    rest = {}
    for k, v in where.items():
        if k in ds.dims and k in ds.coords:
            vals = ds[k].values
            if isinstance(v, float):
                d = np.abs(vals.astype(float) - v)
                i = int(np.argmin(d))
                if d[i] > 1e-5 * max(abs(v), 1e-300):
                    raise ConfigError(
                        f"--where {k}={v:g}: not on the axis (values: "
                        f"{', '.join(f'{x:g}' for x in vals)})"
                    )
                sel[k] = i
            else:
                raise ConfigError(f"--where {k}={v}: must be a number")
        elif k in ds.data_vars and ("trial" in ds[k].dims or "point" in ds[k].dims):
            rest[k] = v
        else:
            raise ConfigError(f"--where {k}: unknown (known: {', '.join(map(str, ds.dims))})")
    out = ds.isel(sel)
    for k, v in rest.items():
        vals = out[k]
        along = "trial" if "trial" in vals.dims else "point"  # bisect trials, curve points
        if set(vals.dims) != {along}:
            raise ConfigError(
                f"--where {k}: select the other axes first "
                f"({', '.join(d for d in vals.dims if d != along)})"
            )
        d = np.abs(vals.values.astype(float) - float(v))
        if not np.any(d <= 1e-5 * abs(float(v))):
            raise ConfigError(
                f"--where {k}={v:g}: no run at this value (tried: "
                f"{', '.join(f'{x:g}' for x in vals.values if np.isfinite(x))})"
            )
        out = out.isel({along: int(np.nanargmin(d))})
    return out


def query(path, where=None, variables=None, fmt="table") -> str:
    import pandas as pd

    ds = open_cube(path)
    sub = select(ds, parse_where(where))
    names = list(variables) if variables else [v for v in DEFAULT_VARS if v in sub.data_vars]
    if ds.attrs.get("critical_key") and not variables:
        crit = [v for v in sub.data_vars if v.endswith(("_c", "_hb")) and v not in names]
        names += crit
        if ds.attrs.get("sweep_mode") == "bisect":
            from pipeline.sweeps.spec import alias

            names.insert(0, alias(ds.attrs["critical_key"]))
    if ds.attrs.get("curve_key") and not variables:
        # a curve cube (HB or CF): its parameter first, the variable named by its short name
        from pipeline.sweeps.spec import alias

        p = alias(ds.attrs["curve_key"])
        if p in sub.data_vars and p not in names:
            names.insert(0, p)
    for n in names:
        if n not in sub.data_vars:
            raise ConfigError(
                f"--var {n}: unknown variable (known: {', '.join(map(str, ds.data_vars))})"
            )
    # variables of different dimensions: one frame each, joined on the common index
    frames = []
    groups: dict[tuple, list] = {}
    for n in names:
        groups.setdefault(tuple(sub[n].dims), []).append(n)
    for dims, ns in groups.items():
        part = sub[ns]
        if "criticality" in ns:
            ccodes = dict(zip(sub["criticality"].attrs["flag_values"].tolist(),
                              sub["criticality"].attrs["flag_meanings"].split(), strict=False))
        if "label" in ns:
            codes = dict(
                zip(
                    sub["label"].attrs["flag_values"].tolist(),
                    sub["label"].attrs["flag_meanings"].split(),
                    strict=False,
                )
            )
        if dims:
            df = part.to_dataframe()[ns].reset_index()
        else:
            df = pd.DataFrame({n: [part[n].values.item()] for n in ns})
        if "label" in ns:
            df["label"] = [codes.get(int(c), str(c)) for c in df["label"]]
        if "criticality" in ns:
            df["criticality"] = [ccodes.get(int(c), str(c)) for c in df["criticality"]]
        frames.append(df)
    df = frames[0]
    for other in frames[1:]:
        common = [c for c in df.columns if c in other.columns]
        df = df.merge(other, on=common, how="left") if common else df.merge(other, how="cross")
    if fmt == "csv":
        return df.to_csv(index=False)
    if fmt == "json":
        return df.to_json(orient="records", indent=1, double_precision=10)
    with pd.option_context(
        "display.max_rows", 500, "display.max_columns", 50, "display.width", 200
    ):
        return df.to_string(index=False)


def rerun(path, where=None, out=None) -> tuple[dict, dict]:
    """Rerun the single run at the selected point from its stored configuration.

    Returns (stored summary, new summary); the new run is written to `out` (default
    results/scratch/rerun-<hash>.nc).
    """
    from pipeline.sweeps.execute import execute_run
    from solver.version import code_version

    ds = open_cube(path)
    sub = select(ds, parse_where(where))
    if sub["label"].ndim != 0:
        free = [f"{d} ({sub.sizes[d]} values)" for d in sub["label"].dims]
        raise ConfigError(f"--where: selects {sub['label'].size} runs; fix {', '.join(free)}")
    cfg = str(sub["config_toml"].values.item())
    if not cfg:
        raise ConfigError("--where: no run stored at this point (label missing)")
    th = json.loads(ds.attrs["classify_json"])
    h = str(sub["run_hash"].values.item())
    out = Path(out) if out else Path("results") / "scratch" / f"rerun-{h}.nc"
    codes = dict(
        zip(
            ds["label"].attrs["flag_values"].tolist(),
            ds["label"].attrs["flag_meanings"].split(),
            strict=False,
        )
    )
    stored = {
        "label": codes[int(sub["label"].values)],
        "final_axis_angle": float(sub["final_axis_angle"].values),
        "crank_frequency": float(sub["crank_frequency"].values),
        "t_stop_s": float(sub["t_stop"].values),
        "growth_rate": float(sub["growth_rate"].values),
        "code_version": ds.attrs.get("code_version", ""),
    }
    new = execute_run(
        cfg, ds.attrs["sweep_name"], th, str(out), {"run_hash": h, "rerun_of": str(path)}
    )
    new["code_version"] = code_version()
    new["out"] = str(out)
    return stored, new


RERUNNABLE = ("run cubes (whirl sweep, mode grid or bisect: one run), "
              "Hopf cubes (mode hopf: the Hopf point recomputed)")


def cube_kind(path) -> str:
    """'branch' for a cube of periodic orbits (attribute ``param``, dimension ``orbit``),
    'hopf' for a Hopf sweep's cube, 'curve' for a continuation sweep's (whirl map), 'run'
    for a grid or bisect sweep's; others raise."""
    import xarray as xr

    p = Path(path)
    if p.is_file():
        try:
            with xr.open_dataset(p) as ds:
                if "param" in ds.attrs and "orbit" in ds.dims:
                    return "branch"
        except Exception:
            pass  # open_cube says what is wrong with the file
    with open_cube(p) as ds:
        mode = ds.attrs.get("sweep_mode")
        return {"hopf": "hopf", "continuation": "curve"}.get(mode, "run")


def rerun_text(path, where=None, out=None) -> str:
    """`whirl rerun`: rerun the selected point of any rerunnable cube and compare (text)."""
    kind = cube_kind(path)
    if kind == "curve":
        raise ConfigError(f"{path}: a curve cube (whirl map): rerun its sweep file with whirl "
                          f"map (stored points are read, missing ones computed) or one point "
                          f"with whirl hopf --set KEY=P; rerun works on {RERUNNABLE}")
    if kind == "branch":
        from pipeline.studies.branch import rerun_orbit

        return rerun_orbit(path, where)
    if kind == "hopf":
        return compare_hopf_text(*rerun_hopf(path, where, out))
    return compare_text(*rerun(path, where, out))


def _point_of(ds, sub) -> dict:
    """The selected point of a sweep cube as {scene key: value} (every axis fixed)."""
    axes = json.loads(ds.attrs["axes"])
    free = [f"{d} ({sub.sizes[d]} values)" for d in axes if d in sub.dims]
    if free:
        n = int(np.prod([sub.sizes[d] for d in axes if d in sub.dims]))
        raise ConfigError(f"--where: selects {n} points; fix {', '.join(free)}")
    return {key: float(sub[dim].values) for dim, key in axes.items()}


def _sweep_of(ds):
    """The cube's sweep (pipeline.sweeps.spec.Sweep) from its sweep file, which must still
    hold the text the cube recorded (the points' scenes and guesses come from it)."""
    from pipeline.sweeps.spec import load_sweep

    f = Path(ds.attrs.get("sweep_file", ""))
    if not f.is_file():
        raise ConfigError(f"rerun: the cube's sweep file {f} is missing (run from the "
                          "repository root)")
    if f.read_text() != ds.attrs.get("sweep_toml"):
        raise ConfigError(f"rerun: {f} changed since the cube was written; rerun needs the "
                          "sweep file the cube recorded")
    return load_sweep(f)


HOPF_COMPARED = ("omega_hb", "crossing_frequency", "precession_frequency", "growth_slope",
                 "lyapunov")


def rerun_hopf(path, where=None, out=None) -> tuple[dict, dict]:
    """Recompute the Hopf point at the selected point of a Hopf cube from the cube's sweep
    file (the same scene, key, guess and tolerances as the sweep's task); returns
    (stored figures, new figures) and writes the new point to `out` (default
    results/scratch/rerun-<sweep>-<point>.nc) as pipeline.sweeps.hopf.hopf_dataset."""
    from pipeline.sweeps.hopf import hopf_dataset, hopf_summary
    from pipeline.sweeps.spec import key_meta
    from pipeline.sweeps.store import write_atomic
    from solver.bifurcation.hopf import HopfError, hopf_point
    from solver.version import code_version

    with open_cube(path) as ds:
        ds.load()
    sub = select(ds, parse_where(where))
    point = _point_of(ds, sub)
    sweep = _sweep_of(ds)
    tag = "-".join(f"{d}{sub[d].values.item():g}" for d in json.loads(ds.attrs["axes"]))
    out = Path(out) if out else Path("results") / "scratch" / f"rerun-{sweep.name}-{tag}.nc"
    codes = dict(zip(ds["criticality"].attrs["flag_values"].tolist(),
                     ds["criticality"].attrs["flag_meanings"].split(), strict=False))
    stored = {k: float(sub[k].values) for k in HOPF_COMPARED if k in sub}
    stored["criticality"] = codes.get(int(sub["criticality"].values), "?")
    stored["code_version"] = ds.attrs.get("code_version", "")
    opts = {**sweep.hopf.to_dict(), "guess": sweep.guess_for(point)}
    try:
        hp = hopf_point(sweep.scene_for(point), key=opts["key"], guess=opts["guess"],
                        step=opts["step"], rtol=opts["rtol"])
    except HopfError as exc:
        raise ConfigError(f"rerun: {exc}") from None
    dsn = hopf_dataset(hp, key_meta(opts["key"])[0])
    dsn.attrs["rerun_of"] = str(path)
    write_atomic(dsn, out)
    new = {k: v for k, v in hopf_summary(hp).items() if k in (*HOPF_COMPARED, "criticality")}
    new.update({"code_version": code_version(), "out": str(out), "rtol": opts["rtol"]})
    return stored, new


def compare_hopf_text(stored: dict, new: dict) -> str:
    """The stored and recomputed Hopf figures side by side; the verdict: omega_hb within
    the sweep's rtol (relative) and the same criticality."""
    rows = [f"{'':22s} {'stored':>16s} {'rerun':>16s}"]
    for k in (*HOPF_COMPARED, "criticality", "code_version"):
        a, b = stored.get(k), new.get(k)
        fa = f"{a:.8g}" if isinstance(a, float) else str(a)
        fb = f"{b:.8g}" if isinstance(b, float) else str(b)
        rows.append(f"{k:22s} {fa:>16s} {fb:>16s}")
    rel = abs(new["omega_hb"] - stored["omega_hb"]) / abs(stored["omega_hb"])
    ok = rel <= 2 * new["rtol"]
    same = stored["criticality"] == new["criticality"]
    rows.append(f"omega_hb {'agrees' if ok else 'DIFFERS'} (relative difference {rel:.2g}, "
                f"tolerance {new['rtol']:g}); criticality {'agrees' if same else 'DIFFERS'}; "
                f"rerun written to {new['out']}")
    return "\n".join(rows)


def compare_text(stored: dict, new: dict) -> str:
    rows = [f"{'':18s} {'stored':>16s} {'rerun':>16s}"]
    for k in (
        "label",
        "final_axis_angle",
        "crank_frequency",
        "growth_rate",
        "t_stop_s",
        "code_version",
    ):
        a, b = stored.get(k), new.get(k)
        fa = f"{a:.6g}" if isinstance(a, float) else str(a)
        fb = f"{b:.6g}" if isinstance(b, float) else str(b)
        rows.append(f"{k:18s} {fa:>16s} {fb:>16s}")
    same = stored["label"] == new["label"]
    da = abs(stored["final_axis_angle"] - new["final_axis_angle"])
    rows.append(
        f"label {'agrees' if same else 'DIFFERS'}; final axis angle differs by "
        f"{da:.3g} deg{'' if math.isfinite(da) else ''}; rerun written to {new['out']}"
    )
    return "\n".join(rows)
