"""Hook buckling studies (paper section III.B, Figs. 6-8): cubes and figures.

A hook study is a grid sweep (``whirl sweep sweeps/hook-*.toml``) whose axes are
hook parameters (``moduli.hook_a_relaxed``, ``moduli.hook_a_loaded``,
``moduli.hook_a3``, ``rod.hook_length``). :func:`build_hook_cube` reads the
sweep's cube ``results/<sweep>.nc`` (its ``run_hash`` points at each run's file
``results/<sweep>/runs/<hash>.nc``) and returns the same cube with, added:

- ``buckling_angle`` (axes + time): the axis angle of every run over time
  (degrees; the angle between the rotation axis z and the helical axis, see
  solver/observables.py), NaN after a run ended early (diverged);
- per run: ``bk_max_angle``, ``bk_t_max``, ``bk_final_angle`` (mean over the last
  ``settle_window`` s), ``bk_returned`` (final angle < 1 degree, paper Fig. 7c),
  ``bk_wall_time`` (s), ``bk_t_reached`` (s);
- with ``hook_a_relaxed`` as an axis: the power law ``max angle = c a_relax^m``
  fitted over a_relax for each combination of the other axes (``fit_m_relax``,
  ``fit_m_relax_lo``/``_hi`` (95 %), ``fit_c_relax``, ``fit_n_relax``; paper: m ~ -1);
- with both ``hook_a_relaxed`` and ``hook_a_loaded``: ``a_load_threshold`` per
  a_relax, the smallest a_load of the grid from which on (that value and every
  larger one) the axis returns within 1 degree, with ``a_load_threshold_status``
  (``bracketed``: the next smaller a_load did not return; ``at_or_below_range``:
  every a_load returned; ``none``: no a_load from which all larger ones return).

Because the sweep cube's variables are kept (``label``, ``config_toml``,
``run_hash``, ...), ``whirl query`` and ``whirl rerun`` work on the study cube.

The Fig. 6 run (``sweeps/scenes/vibrio_fig6.toml``) is a single run, written to
``results/fig6.nc`` (X and markers, triads dropped to keep the file small).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import xarray as xr

from pipeline.studies.buckling import RETURN_THRESHOLD_DEG, buckling_metrics
from pipeline.sweeps.fit import fit_power_law
from pipeline.sweeps.query import load_if_exists

SPINUP_S = 0.005  # s: the motor starts from rest; its spin-up wobble peaks in the first ~2 ms

SETTLE_WINDOW_S = 0.005
RELAX = "hook_a_relaxed"
LOAD = "hook_a_loaded"
# study -> sweep files (relative to the repository root)
STUDIES = {
    "hook-bending-load": "sweeps/hook-bending-load.toml",
    "hook-bending-relax": "sweeps/hook-bending-relax.toml",
    "hook-bending-grid": "sweeps/hook-bending-grid.toml",
    "hook-twist": "sweeps/hook-twist.toml",
    "hook-length": "sweeps/hook-length.toml",
}
PAPER = {
    "fit_m_relax": -1.0,
    "max_angle_length_3_6_ds": (18.0, 25.0),
    "best_length_ds": 5,
}
_ADDED_PREFIX = (
    "bk_",
    "buckling_angle",
    "fit_m_relax",
    "fit_c_relax",
    "fit_n_relax",
    "a_load_threshold",
    "fit_r2_relax",
)


def _run_file(results: Path, sweep_name: str, h: str) -> Path:
    return results / sweep_name / "runs" / f"{h}.nc"


def read_run_series(path: Path):
    """(time, axis_angle, attrs) of one stored run; (None, None, attrs) when it has none."""
    with xr.open_dataset(path) as ds:
        attrs = dict(ds.attrs)
        if "axis_angle" not in ds:
            return None, None, attrs
        return ds.time.values.astype(float), ds.axis_angle.values.astype(float), attrs


def build_hook_cube(
    cube: xr.Dataset, results: str | Path = "results", settle_window: float = SETTLE_WINDOW_S
) -> xr.Dataset:
    """The study cube: the sweep cube plus buckling series, metrics, fit and threshold."""
    results = Path(results)
    ds = cube.drop_vars([v for v in cube.data_vars if str(v).startswith(_ADDED_PREFIX)])
    if "time" in ds.dims:
        ds = ds.drop_dims("time")
    name = ds.attrs["sweep_name"]
    axes = json.loads(ds.attrs["axes"]) if isinstance(ds.attrs.get("axes"), str) else None
    dims = list(ds["run_hash"].dims)
    shape = tuple(ds.sizes[d] for d in dims)
    series = {}
    met = {k: np.full(shape, np.nan) for k in ("max", "tmax", "final", "wall", "treach", "late")}
    returned = np.zeros(shape, dtype=np.int8)
    have = np.zeros(shape, dtype=bool)
    interval = math.inf
    t_end = 0.0
    for idx in np.ndindex(*shape):
        h = str(ds["run_hash"].values[idx])
        if not h:
            continue
        p = _run_file(results, name, h)
        if not p.exists():
            continue
        t, a, attrs = read_run_series(p)
        met["wall"][idx] = float(attrs.get("wall_time_s", math.nan))
        if t is None or t.size < 2:
            continue
        series[idx] = (t, a)
        interval = min(interval, float(np.min(np.diff(t))))
        t_end = max(t_end, float(t[-1]))
        cfg = attrs.get("config_toml", "")
        horizon = float(attrs.get("horizon_s", t[-1]) or t[-1])
        m = buckling_metrics(t, a, 0.0, settle_window, RETURN_THRESHOLD_DEG)
        met["late"][idx] = buckling_metrics(t, a, SPINUP_S, settle_window)["max_angle"]
        met["max"][idx], met["tmax"][idx], met["final"][idx] = (
            m["max_angle"],
            m["t_max"],
            m["final_angle"],
        )
        met["treach"][idx] = float(t[-1])
        # a run that ended before its horizon (diverged) has not "returned"
        ended_early = t[-1] < horizon * (1 - 1e-9)
        returned[idx] = int(m["returned"] and not ended_early)
        have[idx] = True
        del cfg
    if not series:
        raise ValueError(f"{name}: no stored run with a buckling-angle series under {results}")
    n_t = int(round(t_end / interval)) + 1
    tgrid = np.round(np.arange(n_t) * interval, 12)
    ang = np.full(shape + (n_t,), np.nan)
    for idx, (t, a) in series.items():
        inside = tgrid <= t[-1] + 1e-12
        ang[idx + (slice(None),)] = np.where(inside, np.interp(tgrid, t, a), np.nan)
    ds = ds.assign_coords(
        time=xr.Variable("time", tgrid, {"units": "s", "long_name": "simulated time"})
    )
    ds["buckling_angle"] = xr.Variable(
        dims + ["time"],
        ang,
        {
            "units": "degree",
            "long_name": "buckling angle: angle between the rotation axis z and "
            "the helical axis (NaN after a run ended early)",
        },
    )
    ds["bk_max_angle"] = xr.Variable(
        dims, met["max"], {"units": "degree", "long_name": "largest buckling angle of the run"}
    )
    ds["bk_max_angle_late"] = xr.Variable(
        dims,
        met["late"],
        {
            "units": "degree",
            "long_name": f"largest buckling angle after the motor's spin-up (t >= {SPINUP_S} s)",
        },
    )
    ds["bk_t_max"] = xr.Variable(
        dims, met["tmax"], {"units": "s", "long_name": "time of the largest buckling angle"}
    )
    ds["bk_final_angle"] = xr.Variable(
        dims,
        met["final"],
        {"units": "degree", "long_name": f"mean buckling angle over the last {settle_window} s"},
    )
    ds["bk_returned"] = xr.Variable(
        dims,
        np.where(have, returned, -1).astype(np.int8),
        {
            "units": "1",
            "long_name": f"axis came back within {RETURN_THRESHOLD_DEG} degree at the end "
            "(1 yes, 0 no, -1 no run)",
            "flag_values": np.array([-1, 0, 1], np.int8),
            "flag_meanings": "missing no yes",
        },
    )
    ds["bk_wall_time"] = xr.Variable(
        dims, met["wall"], {"units": "s", "long_name": "wall-clock time of the run"}
    )
    ds["bk_t_reached"] = xr.Variable(
        dims, met["treach"], {"units": "s", "long_name": "simulated time reached"}
    )
    if RELAX in dims and ds.sizes[RELAX] >= 2:
        _add_relax_fit(ds, dims)
    if RELAX in dims and LOAD in dims:
        _add_threshold(ds, dims)
    ds.attrs["hook_settle_window_s"] = settle_window
    ds.attrs["hook_return_threshold_deg"] = RETURN_THRESHOLD_DEG
    ds.attrs["hook_study_total_wall_time_s"] = float(np.nansum(met["wall"]))
    ds.attrs["hook_definitions"] = (
        f"max angle over the whole run (t >= 0) and after the spin-up (t >= {SPINUP_S} s); "
        "final angle = mean over the last settle window; "
        "returned = final angle < 1 degree and the run reached its horizon"
    )
    del axes
    return ds


def _add_relax_fit(ds: xr.Dataset, dims: list[str]) -> None:
    _relax_fit(ds, dims, "bk_max_angle", "")
    _relax_fit(ds, dims, "bk_max_angle_late", "_late")


def _relax_fit(ds: xr.Dataset, dims: list[str], var: str, tag: str) -> None:
    other = [d for d in dims if d != RELAX]
    oshape = tuple(ds.sizes[d] for d in other)
    out = {k: np.full(oshape, np.nan) for k in ("m", "lo", "hi", "c", "n", "r2")}
    x = ds[RELAX].values
    mx = ds[var].transpose(*other, RELAX).values
    for oidx in np.ndindex(*oshape):
        f = fit_power_law(x, mx[oidx])
        out["m"][oidx], out["lo"][oidx], out["hi"][oidx] = f.m, f.m_lo, f.m_hi
        out["c"][oidx], out["n"][oidx], out["r2"][oidx] = f.c, f.n, f.r2
    ds[f"fit_m_relax{tag}"] = xr.Variable(
        other,
        out["m"],
        {
            "units": "1",
            "long_name": f"exponent m of {var} = c a_relax^m",
            "paper_m": PAPER["fit_m_relax"],
        },
    )
    ds[f"fit_m_relax_lo{tag}"] = xr.Variable(
        other, out["lo"], {"units": "1", "long_name": "lower end of m's 95 % interval"}
    )
    ds[f"fit_m_relax_hi{tag}"] = xr.Variable(
        other, out["hi"], {"units": "1", "long_name": "upper end of m's 95 % interval"}
    )
    ds[f"fit_c_relax{tag}"] = xr.Variable(
        other, out["c"], {"units": "degree (g um3 s-2)^-m", "long_name": "prefactor c"}
    )
    ds[f"fit_n_relax{tag}"] = xr.Variable(
        other, out["n"], {"units": "1", "long_name": "points in the fit"}
    )
    ds[f"fit_r2_relax{tag}"] = xr.Variable(
        other, out["r2"], {"units": "1", "long_name": "R^2 of the log-log fit"}
    )


def load_threshold(a_load, returned) -> tuple[float, str]:
    """Smallest a_load from which on every (larger) a_load returned; (value, status)."""
    a_load = np.asarray(a_load, float)
    r = np.asarray(returned)
    order = np.argsort(a_load)
    a_load, r = a_load[order], r[order]
    if r.size == 0 or r[-1] != 1:
        return math.nan, "none"
    j = r.size - 1
    while j > 0 and r[j - 1] == 1:
        j -= 1
    return float(a_load[j]), ("at_or_below_range" if j == 0 else "bracketed")


def _add_threshold(ds: xr.Dataset, dims: list[str]) -> None:
    other = [d for d in dims if d != LOAD]
    oshape = tuple(ds.sizes[d] for d in other)
    thr = np.full(oshape, np.nan)
    st = np.full(oshape, "", dtype=object)
    r = ds["bk_returned"].transpose(*other, LOAD).values
    for oidx in np.ndindex(*oshape):
        thr[oidx], st[oidx] = load_threshold(ds[LOAD].values, r[oidx])
    ds["a_load_threshold"] = xr.Variable(
        other,
        thr,
        {
            "units": "g um3 s-2",
            "long_name": "smallest a_load from which on the axis returns within 1 degree",
        },
    )
    ds["a_load_threshold_status"] = xr.Variable(
        other, st.astype(str), {"units": "1", "long_name": "bracketed | at_or_below_range | none"}
    )


def study_cube(study: str, results: str | Path = "results") -> Path:
    """Rebuild results/<study>.nc in place from the sweep cube there (written by whirl sweep)."""
    from pipeline.sweeps.store import write_atomic

    results = Path(results)
    path = results / f"{study}.nc"
    with xr.open_dataset(path) as cube:
        cube.load()
    ds = build_hook_cube(cube, results)
    write_atomic(ds, path)
    return path


# ---- Fig. 6: the single CW -> CCW run --------------------------------------------------

FIG6_SCENE = "sweeps/scenes/vibrio_fig6.toml"


def run_fig6(
    scene_path: str = FIG6_SCENE, out: str | Path = "results/fig6.nc", overrides=None
) -> Path:
    """Run the Fig. 6 scene and store it (X and markers; the triads are dropped)."""
    from pipeline.sweeps.store import result_to_dataset, write_atomic
    from solver.config import load_scene
    from solver.run import simulate

    scene = load_scene(scene_path, overrides)
    res = simulate(scene)
    ds = result_to_dataset(res)
    drop = [v for v in ds.data_vars if v in ("D", "triads")]
    ds = ds.drop_vars(drop)
    ds.attrs["study"] = "fig6"
    ds.attrs["scene_file"] = str(scene_path)
    write_atomic(ds, out)
    return Path(out)


def _schedule_phases(cfg_toml: str):
    import tomllib

    cfg = tomllib.loads(cfg_toml)
    sch = cfg["motor"]["schedule"]
    t_end = cfg["time"]["t_end"]
    out = []
    for i, e in enumerate(sch):
        t1 = sch[i + 1]["start"] if i + 1 < len(sch) else t_end
        sense = "CCW" if e["frequency"] > 0 else "CW"
        out.append((e["start"], t1, f"{sense} {e['hook']}"))
    return out


def fig6_figure(run: str | Path = "results/fig6.nc", out: str | Path = "results/figures/fig6"):
    from pipeline.figures.rod import save, snapshot_figure

    with xr.open_dataset(run) as ds:
        ds.load()
    phases = _schedule_phases(ds.attrs["config_toml"])
    t = ds.time.values
    # two snapshots in the CW phase, one at the relaxed phase's largest angle, two in the last
    tcw, trel, tload = phases[0], phases[1], phases[-1]
    sel = (t >= trel[0]) & (t <= trel[1])
    t_peak = float(t[sel][np.argmax(ds.axis_angle.values[sel])]) if sel.any() else trel[0]
    times = [0.5 * tcw[1], 0.95 * tcw[1], t_peak, tload[0] + 0.3 * (tload[1] - tload[0]), t[-1]]
    fig = snapshot_figure(
        ds,
        times,
        "Fig. 6: V. alginolyticus, 570 Hz, CW loaded -> CCW relaxed -> "
        "CCW loaded (markers red, trails over 5 ms)",
        shade=phases[1:2],
        trail_s=0.005,
    )
    return save(fig, out)


# ---- Figs. 7 and 8 ------------------------------------------------------------------------


def _open(results: Path, study: str):
    """A hook-study cube (one with the buckling series), or None."""
    ds = load_if_exists(results / f"{study}.nc")
    return ds if ds is not None and "buckling_angle" in ds else None


def _series_panel(ax, ds, dim, fmt, title):
    import matplotlib.pyplot as plt

    vals = ds[dim].values
    cmap = plt.get_cmap("viridis")
    for i, v in enumerate(vals):
        a = ds["buckling_angle"].isel({dim: i}).squeeze()
        ax.plot(
            ds.time.values * 1e3,
            a.values,
            color=cmap(i / max(len(vals) - 1, 1)),
            lw=1,
            label=fmt(v),
        )
    ax.axvline(30.0, color="0.5", ls=":", lw=0.8)
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("buckling angle (degree)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=6, ncol=2)


def fig7_figure(results: str | Path = "results", out: str | Path | None = None):
    import matplotlib.pyplot as plt

    from pipeline.figures.rod import save

    results = Path(results)
    out = out or results / "figures" / "fig7"
    fig, axs = plt.subplots(1, 3, figsize=(14, 4.2))
    d = _open(results, "hook-bending-load")
    if d is not None:
        _series_panel(
            axs[0], d, LOAD, lambda v: f"{v * 1e4:g}e-4", "(a) a_load varies, a_relax = 2e-4"
        )
    d = _open(results, "hook-bending-relax")
    if d is not None:
        _series_panel(
            axs[1], d, RELAX, lambda v: f"{v * 1e4:g}e-4", "(b) a_relax varies, a_load = 11e-4"
        )
        if "fit_m_relax" in d:
            m, lo, hi = (float(d[k]) for k in ("fit_m_relax", "fit_m_relax_lo", "fit_m_relax_hi"))
            axs[1].text(
                0.02,
                0.97,
                f"max angle ~ a_relax^m, m = {m:.2f} [{lo:.2f}, {hi:.2f}]\n(paper: m ~ -1)",
                transform=axs[1].transAxes,
                va="top",
                fontsize=7,
            )
    d = _open(results, "hook-bending-grid")
    ax = axs[2]
    if d is not None:
        mx = d["bk_max_angle"].transpose(RELAX, LOAD).values
        xr_, yl = d[RELAX].values, d[LOAD].values
        X, Y = np.meshgrid(np.arange(len(xr_)), np.arange(len(yl)), indexing="ij")
        sc = ax.scatter(X.ravel(), Y.ravel(), c=mx.ravel(), s=120, cmap="magma_r", marker="s")
        plt.colorbar(sc, ax=ax, label="max buckling angle (degree)")
        ret = d["bk_returned"].transpose(RELAX, LOAD).values
        ax.scatter(
            X[ret == 0], Y[ret == 0], marker="x", color="tab:blue", s=20, label="not within 1 deg"
        )
        for i in range(len(xr_)):
            th = float(d["a_load_threshold"].values[i])
            if math.isfinite(th):
                j = int(np.argmin(np.abs(yl - th)))
                ax.plot([i], [j], "o", color="tab:green", ms=7, mec="w")
        ax.plot([], [], "o", color="tab:green", label="threshold a_load (returns within 1 deg)")
        ax.set_xticks(range(len(xr_)), [f"{v * 1e4:g}" for v in xr_])
        ax.set_yticks(range(len(yl)), [f"{v * 1e4:g}" for v in yl])
        ax.set_xlabel("a_relax (1e-4 g um^3/s^2)")
        ax.set_ylabel("a_load (1e-4 g um^3/s^2)")
        ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(0, -0.18))
    ax.set_title("(c) max angle over (a_relax, a_load)", fontsize=9)
    fig.suptitle(
        "Fig. 7: hook bending moduli, CCW 570 Hz, relaxed until 30 ms (dotted), loaded after",
        fontsize=10,
    )
    fig.tight_layout()
    return save(fig, out)


def fig8_figure(results: str | Path = "results", out: str | Path | None = None):
    import matplotlib.pyplot as plt

    from pipeline.figures.rod import save

    results = Path(results)
    out = out or results / "figures" / "fig8"
    fig, axs = plt.subplots(1, 2, figsize=(10, 4.2))
    d = _open(results, "hook-twist")
    if d is not None:
        _series_panel(
            axs[0], d, "hook_a3", lambda v: f"{v / 0.05:.1f} a3", "(a) hook twist modulus varies"
        )
    d = _open(results, "hook-length")
    if d is not None:
        ds_um = None
        try:
            import tomllib

            ds_um = tomllib.loads(d.attrs["base_scene_toml"])["rod"]["ds"]
        except Exception:  # pragma: no cover
            ds_um = 0.03125
        _series_panel(axs[1], d, "L_h", lambda v: f"{v / ds_um:.0f} ds", "(b) hook length varies")
    fig.suptitle("Fig. 8: a_relax = 2e-4, a_load = 11e-4, CCW 570 Hz", fontsize=10)
    fig.tight_layout()
    return save(fig, out)
