"""The branch of periodic orbits from the Hopf point (issue 12): cube, resume, Fig. 5 diagram.

``run_branch`` computes the branch (solver.bifurcation.continuation) and writes the cube
after every converged orbit (atomically: a killed continuation leaves the last complete
cube), so a rerun with the same scene and parameter resumes from the stored orbits.
``branch_figure`` draws the computed Fig. 5: the parameter against the amplitude (the
largest axis angle along the orbit; and the largest mean axis curvature, the measure of
the time-domain runs' initial tilt), stable orbits solid, unstable dashed, undetermined
dotted, HB and CF marked, and, when the branch is of the scene of the committed
``results/bifurcation.nc`` / ``results/bifurcation-branch.nc``, their time-domain outcomes
on top (pipeline.studies.whirling.bifurcation_summary).

The cube (dimension ``orbit``, in the order along the branch; every variable has units and
long_name): ``value`` (the parameter), ``omega`` (Hz), ``period`` (s), ``axis_angle_max``,
``axis_angle_min`` (degree), ``axis_curvature_max``/``_min`` (1/um), ``amplitude_um``,
``tip_radius_max``, ``tip_z_min``/``_max`` (um), ``bend_max`` (rad: the largest turn per
segment against limits.bend_bound), ``bend_max_s`` (um: where), ``shear_max`` (1: against
limits.strain_bound), ``shear_max_s`` (um), ``multiplier_re``/``_im`` (orbit, multiplier),
``multiplier_max`` (the largest non-trivial modulus), ``trivial_index``, ``stability`` (int8: 1 stable,
0 unstable, -1 undetermined), ``residual``, ``newton``, ``gmres_total``, ``gmres_max``,
``flows``, ``floquet_flows``, ``wall_time``, ``floquet_wall_time``, ``is_fold``, the orbit's
start state ``X`` (orbit, point, xyz) and ``D`` (orbit, point, director, xyz) (the motor
frame = the lab at t = 0), ``y`` (orbit, dof: the chart coordinates about the reference)
and the reference steady state ``X_ref``, ``D_ref``. Attributes: the scene (``config_toml``),
``param``, HB (``p_hb``, ``crossing_frequency``, ``lyapunov``, ``criticality``,
``growth_slope``), the folds (``cf``, ``cf_tol``, ``band_percent``), ``end_reason``, the
method settings (``steps_per_period``, ``orbit_tol``) and the costs.
"""

from __future__ import annotations

import json
import math
import sys
import time as _time
from pathlib import Path

import numpy as np
import xarray as xr

from solver.bifurcation.continuation import Branch, BranchError, BranchStart, hopf_start
from solver.bifurcation.from_run import rms_free_distance
from solver.bifurcation.orbits import COROT, STEPS_PER_PERIOD, PeriodicOrbit, refresh_steps
from solver.config import SECTIONS, ConfigError, Scene, scene_from_toml
from solver.version import code_version

RESULTS = Path("results")
STAB = {"stable": 1, "unstable": 0, "undetermined": -1, None: -2}  # None: not computed
# special points (AUTO's labels where they exist): the orbit next to HB that starts a
# branch, LP a fold of cycles (CF), RUN the orbit solved from a run's state
SPECIAL_CODES = {"none": 0, "HB": 1, "LP": 2, "PD": 3, "TR": 4, "RUN": 5}
PARAM_UNITS = {"motor.frequency": "Hz"}
# the per-orbit measures of solver.bifurcation.orbits.orbit_measures the cube stores:
# (units, long_name)
MEASURE_ATTRS = {
    "axis_angle_max": ("degree", "largest axis angle along the orbit (the amplitude)"),
    "axis_angle_min": ("degree", "smallest axis angle along the orbit"),
    "axis_curvature_max": ("um-1", "largest mean axis curvature along the orbit (the "
                           "initial-tilt measure)"),
    "axis_curvature_min": ("um-1", "smallest mean axis curvature along the orbit"),
    "amplitude_um": ("um", "largest rms distance of the free points from the orbit's mean "
                     "shape"),
    "tip_radius_max": ("um", "largest distance of the free end from the z axis along the "
                       "orbit"),
    "tip_z_min": ("um", "lowest height of the free end above the motor along the orbit "
                  "(< 0: below it)"),
    "tip_z_max": ("um", "largest height of the free end above the motor along the orbit"),
    "bend_max": ("rad", "largest |kappa - Omega| ds along the orbit (the turn per segment "
                 "that limits.bend_bound caps)"),
    "bend_max_s": ("um", "arclength from the motor of the half point where bend_max occurs"),
    "shear_max": ("1", "largest |gamma - gamma0| along the orbit (the strain that "
                  "limits.strain_bound caps)"),
    "shear_max_s": ("um", "arclength from the motor of the half point where shear_max occurs"),
}
MEASURES = tuple(MEASURE_ATTRS)


def _param_units(key: str) -> str:
    if key in PARAM_UNITS:
        return PARAM_UNITS[key]
    try:
        sec, _, name = key.partition(".")
        import dataclasses

        for f in dataclasses.fields(SECTIONS[sec]):
            if f.name == name:
                return str(f.metadata.get("unit", "1"))
    except Exception:  # noqa: BLE001 - units are documentation only
        pass
    return "1"


def branch_dataset(branch: Branch, wall_s: float = math.nan) -> xr.Dataset:
    """The cube of a (partial) branch (module doc)."""
    st: BranchStart = branch.start
    orbs = branch.orbits
    n = len(orbs)
    M = st.X.shape[0]
    nev = max([len(o.multipliers) for o in orbs if o.multipliers is not None], default=0)
    mre = np.full((n, nev), np.nan)
    mim = np.full((n, nev), np.nan)
    for i, o in enumerate(orbs):
        if o.multipliers is not None:
            mre[i, :len(o.multipliers)] = o.multipliers.real
            mim[i, :len(o.multipliers)] = o.multipliers.imag
    fold_idx = {f.orbit_index for f in branch.folds}
    pu = _param_units(branch.param)
    ref_name = ("the steady state at HB" if st.kind == "hopf" else
                "the first orbit's settled start state (from a run)")

    def v(name, vals, units, long_name, dims=("orbit",), dtype=float):
        return name, xr.Variable(dims, np.asarray(vals, dtype=dtype),
                                 {"units": units, "long_name": long_name})

    def meas(key):
        return [o.measures.get(key, np.nan) for o in orbs]

    def mmax(o):
        if o.multipliers is None:
            return np.nan
        others = [abs(m) for j, m in enumerate(o.multipliers) if j != o.trivial]
        return max(others) if others else np.nan

    vars_ = dict([
        v("value", [o.value for o in orbs], pu, f"continuation parameter {branch.param}"),
        v("omega", [o.omega for o in orbs], "Hz", "motor frequency"),
        v("period", [o.T for o in orbs], "s", "period of the orbit in the motor's frame"),
        *[v(k, meas(k), *MEASURE_ATTRS[k]) for k in MEASURES],
        v("special_point", [SPECIAL_CODES[o.special or "none"] for o in orbs],
          "1",
          "special point on the branch (AUTO-style labels; flag_meanings)", dtype=np.int8),
        v("multiplier_re", mre, "1", "Floquet multipliers, real part (largest moduli)",
          ("orbit", "multiplier")),
        v("multiplier_im", mim, "1", "Floquet multipliers, imaginary part",
          ("orbit", "multiplier")),
        v("multiplier_max", [mmax(o) for o in orbs], "1",
          "largest modulus of the non-trivial Floquet multipliers"),
        v("trivial_index", [o.trivial for o in orbs], "1",
          "index of the trivial multiplier (phase direction) in multiplier", dtype=np.int32),
        v("stability", [STAB[o.stable] for o in orbs], "1",
          "1 stable, 0 unstable, -1 undetermined (within the multipliers' error), -2 not "
          "computed (floquet_every)", dtype=np.int8),
        v("residual", [o.residual for o in orbs], "1",
          "rms of Phi_T(x) - x over the free degrees of freedom (um and rad)"),
        v("newton", [o.newton for o in orbs], "1", "Newton iterations", dtype=np.int32),
        v("gmres_total", [sum(o.gmres) for o in orbs], "1",
          "GMRES iterations over all Newton steps", dtype=np.int32),
        v("gmres_max", [max(o.gmres, default=0) for o in orbs], "1",
          "GMRES iterations of the longest Newton step", dtype=np.int32),
        v("flows", [o.flows for o in orbs], "1", "flow maps computed by the shooting",
          dtype=np.int32),
        v("floquet_flows", [o.floquet_flows for o in orbs], "1",
          "flow maps computed by the Floquet analysis", dtype=np.int32),
        v("wall_time", [o.wall_s for o in orbs], "s", "wall time of the shooting"),
        v("floquet_wall_time", [o.floquet_wall_s for o in orbs], "s",
          "wall time of the Floquet analysis"),
        v("is_fold", [int(i in fold_idx) for i in range(n)], "1",
          "1 for the refined fold (CF) orbit", dtype=np.int8),
        v("X", np.array([o.X for o in orbs]).reshape(n, M, 3), "um",
          "orbit's start state: positions (motor frame = lab at t = 0)",
          ("orbit", "point", "xyz")),
        v("D", np.array([o.D for o in orbs]).reshape(n, M, 3, 3), "1",
          "orbit's start state: triads (rows D1, D2, D3)", ("orbit", "point", "director", "xyz")),
        v("y", np.array([branch.chart_of(o.X, o.D, (st.X, st.D)) for o in orbs]).reshape(n, -1),
          "um or rad",
          "chart coordinates of the start state about the reference (per point x y z phi0-2)",
          ("orbit", "dof")),
        v("X_chart", branch.ref[0], "um", "the chart's current reference (the start's state "
          "or the orbit it was last re-based on; a resume continues in it), positions",
          ("point", "xyz")),
        v("D_chart", branch.ref[1], "1", "the chart's current reference, triads",
          ("point", "director", "xyz")),
        v("X_ref", st.X, "um", f"reference: {ref_name}, positions", ("point", "xyz")),
        v("D_ref", st.D, "1", f"reference: {ref_name}, triads",
          ("point", "director", "xyz")),
    ])
    ds = xr.Dataset(vars_)
    ds["stability"].attrs.update(flag_values=np.array([-2, -1, 0, 1], dtype=np.int8),
                                 flag_meanings="not_computed undetermined unstable stable")
    ds["special_point"].attrs.update(
        flag_values=np.array(sorted(SPECIAL_CODES.values()), dtype=np.int8),
        flag_meanings=" ".join(k for k, _ in sorted(SPECIAL_CODES.items(), key=lambda kv: kv[1])))
    attrs = {
        "title": "periodic orbits in the motor's frame from the Hopf point (whirl branch)",
        "config_toml": st.scene.to_toml(), "scene_name": st.scene.name,
        "param": branch.param, "param_units": pu,
        "p_hb": st.p_hb, "crossing_frequency": st.lam.imag, "lyapunov": st.lyapunov,
        "criticality": st.criticality, "growth_slope": st.growth_slope,
        "hopf_wall_time_s": st.wall_s,
        "steps_per_period": branch.steps, "orbit_tol": branch.tol,
        "jacobian_refresh_steps": refresh_steps(branch.steps),
        "jacobian_corotated": int(COROT),
        "start_kind": st.kind, "start_source": st.source,
        "start_direction": float(st.direction) if st.kind == "orbit" else 0.0,
        "chart_rebases": int(branch.rebases),
        "floquet_every": int(branch.floquet_every),
        "end_reason": branch.end_reason or "running",
        "folds_json": json.dumps([f.__dict__ for f in branch.folds]),
        "stability_changes_json": json.dumps([
            {"value": c.value, "between": list(c.between), "kind": c.kind,
             "multiplier": [c.multiplier.real, c.multiplier.imag]}
            for c in branch.stability_changes]),
        "timings_json": json.dumps(branch.timings),
        "wall_time_s": wall_s, "code_version": code_version(),
        "ds_next": float(branch.ds) if branch.ds is not None else math.nan,
    }
    if branch.folds:
        f = branch.folds[0]
        attrs.update(cf=f.value, cf_tol=f.tol,
                     band_percent=100.0 * abs(st.p_hb - f.value) / abs(st.p_hb))
    ds.attrs.update(attrs)
    return ds


def _restore_chart(br: Branch, path: Path) -> None:
    """A resumed branch continues in the chart the stored run had reached (X_chart, D_chart
    and its re-base count), not one re-based on the last orbit: the arclength secant and
    the corrector's unknowns are then those of the uninterrupted run. (Measured on the hook
    branch at 256 steps: resumed after 40 orbits in a chart re-based on the last one, every
    corrector stalled at |r| ~ 2e-7 down to the smallest step, where the uninterrupted run
    went on for 5 more orbits, to 67.9 degrees and the TRIVIAL_MAX end.) Cubes written
    before X_chart existed keep the old rule."""
    from pipeline.sweeps.query import load_if_exists

    ds = load_if_exists(Path(path))
    if ds is not None and "X_chart" in ds and ds["X_chart"].shape == br.ref[0].shape:
        br.ref = (ds["X_chart"].values.copy(), ds["D_chart"].values.copy())
        br.rebases = int(ds.attrs.get("chart_rebases", 0))


def load_orbits(path: Path, start: BranchStart, steps: int | None = None
                ) -> tuple[list[PeriodicOrbit], float | None]:
    """Stored orbits of the same branch (same scene, parameter, reference and, given steps,
    the same flow discretisation) for a resume."""
    from pipeline.sweeps.query import load_if_exists

    ds = load_if_exists(Path(path))
    if ds is None:
        return [], None
    try:
        same = (_same_branch_scene(ds.attrs.get("config_toml", ""), start.scene)
                and ds.attrs.get("param") == start.param
                and ds["X_ref"].shape == start.X.shape
                and float(np.abs(ds["X_ref"].values - start.X).max()) < 1e-6)
        if steps is not None:
            same = same and (int(ds.attrs.get("steps_per_period", -1)) == int(steps)
                             and int(ds.attrs.get("jacobian_refresh_steps", -1))
                             == refresh_steps(steps)
                             and int(ds.attrs.get("jacobian_corotated", 0)) == int(COROT))
        if not same or ds.sizes.get("orbit", 0) == 0:
            return [], None
        orbs = []
        for i in range(ds.sizes["orbit"]):
            mu = ds["multiplier_re"].values[i] + 1j * ds["multiplier_im"].values[i]
            mu = mu[np.isfinite(mu)]
            st = int(ds["stability"].values[i])
            orbs.append(PeriodicOrbit(
                param=start.param, value=float(ds["value"].values[i]),
                omega=float(ds["omega"].values[i]), T=float(ds["period"].values[i]),
                X=ds["X"].values[i].copy(), D=ds["D"].values[i].copy(),
                y=ds["y"].values[i].copy(), residual=float(ds["residual"].values[i]),
                newton=int(ds["newton"].values[i]),
                gmres=[int(ds["gmres_max"].values[i]),
                       int(ds["gmres_total"].values[i]) - int(ds["gmres_max"].values[i])],
                flows=int(ds["flows"].values[i]), wall_s=float(ds["wall_time"].values[i]),
                measures={k: float(ds[k].values[i]) if k in ds else math.nan
                          for k in MEASURES},
                special=_special_name(ds, i),
                multipliers=mu if mu.size else None,
                trivial=int(ds["trivial_index"].values[i]),
                stable=({1: "stable", 0: "unstable"}.get(st, "undetermined") if mu.size
                        else None),
                floquet_flows=int(ds["floquet_flows"].values[i]),
                floquet_wall_s=float(ds["floquet_wall_time"].values[i])))
        dsn = float(ds.attrs.get("ds_next", math.nan))
        return orbs, (dsn if math.isfinite(dsn) else None)
    finally:
        ds.close()


def _special_name(ds, i) -> str:
    """The stored special point label of orbit i ('' for none or an older cube)."""
    if "special_point" not in ds:
        return ""
    name = {c: n for n, c in SPECIAL_CODES.items()}.get(int(ds["special_point"].values[i]))
    return "" if name in (None, "none") else name


def run_start(path, time: float | None = None, steps: int = STEPS_PER_PERIOD,
              direction: float = -1.0, param: str = "motor.frequency", log=None
              ) -> BranchStart:
    """A branch's start from a run file's state (solver.bifurcation.from_run): the orbit
    through the state at ``time`` (default the last output), solved with the parameter
    fixed. One-line errors (ConfigError / BranchError) for a file without the full state, a
    truncated file, a run that never overwhirled, a state with no orbit, a failed solve."""
    from solver.bifurcation.continuation import orbit_start
    from solver.bifurcation.from_run import orbit_from_state, read_run_state
    from solver.bifurcation.orbits import OrbitError

    say = log or (lambda s: None)
    scene, X, D, t, info = read_run_state(path, time)
    say(f"from {path} at t = {t:.6g} s (axis angle {info['axis_angle']:.1f} degree)")
    try:
        seed = orbit_from_state(scene, X, D, t, steps=steps, param=param, log=say,
                                source=f"{path} at t = {t:.6g} s")
    except OrbitError as exc:
        raise BranchError(f"--from-run {path}: {exc}") from None
    return orbit_start(seed, direction, param)


def default_out(scene: Scene) -> Path:
    return RESULTS / f"branch-{scene.name}.nc"


def run_branch(scene: Scene, param: str = "motor.frequency", lo: float | None = None,
               hi: float | None = None, guess: float | None = None, out: Path | None = None,
               steps: int = STEPS_PER_PERIOD, max_orbits: int = 40,
               stop_after_fold: int | None = 6, with_floquet: bool = True, resume: bool = True,
               log=None, start: BranchStart | None = None, **branch_kw) -> tuple[Path, Branch]:
    """Compute the branch from the Hopf point and keep the cube at ``out`` up to date.

    start: a BranchStart already computed (hopf_start) instead of a new Hopf search.
    A BranchError (bad start, failure) is re-raised as one line naming what was stored.
    """
    from pipeline.sweeps.store import write_atomic

    t0 = _time.perf_counter()
    say = log or (lambda s: sys.stderr.write(s + "\n"))
    out = Path(out) if out is not None else default_out(scene)
    if start is None:
        say(f"branch: Hopf point in {param} ...")
        start = hopf_start(scene, param, guess=guess, lo=lo, hi=hi)
    if start.kind == "hopf":
        say(f"HB at {param} = {start.p_hb:.8g}, lambda = {start.lam.real:.3g} "
            f"{start.lam.imag:+.6g}i 1/s (T = {start.T0:.6g} s), l1 = {start.lyapunov:.3g} "
            f"({start.criticality}), {start.wall_s:.1f} s")
    else:
        say(f"orbit start at {param} = {start.p_ref:.8g} (T = {start.T0:.6g} s, "
            f"{start.source}), {start.wall_s:.1f} s")
    stored, ds_next = load_orbits(out, start, steps) if resume else ([], None)
    p_range = (lo, hi) if lo is not None and hi is not None else None
    br = Branch(start, steps=steps, max_orbits=max_orbits, p_range=p_range,
                with_floquet=with_floquet, stop_after_fold=stop_after_fold, ds0=ds_next,
                **branch_kw)
    if stored:
        _restore_chart(br, out)

    def store(b, orb):
        write_atomic(branch_dataset(b, _time.perf_counter() - t0), out)

    try:
        br.run(store=store, resume=stored or None, log=say)
    except BranchError as exc:
        if br.orbits:
            write_atomic(branch_dataset(br, _time.perf_counter() - t0), out)
        raise BranchError(f"{exc} ({len(br.orbits)} orbits stored in {out})") from None
    write_atomic(branch_dataset(br, _time.perf_counter() - t0), out)
    say(f"branch ends: {br.end_reason}; {len(br.orbits)} orbits in {out} "
        f"({_time.perf_counter() - t0:.0f} s)")
    return out, br


# ---- Fig. 5 as a computed diagram ----------------------------------------------------------

def _same_sections(toml: str, scene: Scene, sections) -> bool:
    """The scene stored as TOML equals ``scene`` in the given sections (False if unreadable)."""
    try:
        a = scene_from_toml(toml)
    except ConfigError:
        return False
    return all(getattr(a, name) == getattr(scene, name) for name in sections)


def _same_branch_scene(toml: str, scene: Scene) -> bool:
    """The stored cube's scene is this one, apart from the sections that the branch does not
    use (time, output: its flows are fixed-step and its own), so that a new time key does
    not throw a finished branch away."""
    return _same_sections(toml, scene, [k for k in SECTIONS if k not in ("time", "output")])


def _same_scene(a_toml: str, b_toml: str) -> bool:
    """Same rod, moduli and fluid (the time-domain cubes vary the tilt and the frequency)."""
    try:
        b = scene_from_toml(b_toml)
    except ConfigError:
        return False
    return _same_sections(a_toml, b, ("rod", "moduli", "fluid"))


def branch_figure(path, out=None, cube_path=None, branch_td_path=None) -> Path:
    """Fig. 5 from a branch cube (module doc); returns the .png path (a .pdf beside it)."""
    from pipeline.figures.rod import save
    from pipeline.studies.whirling import _plt, bifurcation_summary

    path = Path(path)
    with xr.open_dataset(path) as ds:
        ds = ds.load()
    plt = _plt()
    p = ds["value"].values
    ang = ds["axis_angle_max"].values
    curv = ds["axis_curvature_max"].values
    stab = ds["stability"].values
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.8))
    p_hb = float(ds.attrs["p_hb"])
    cf = ds.attrs.get("cf")
    pu = ds.attrs.get("param_units", "")
    with xr.open_dataset(path) as d0:
        ss_ang = None
        if "X_ref" in d0:
            from solver.bifurcation.orbits import MotorFlow

            try:
                mf = MotorFlow(scene_from_toml(ds.attrs["config_toml"]))
                ss_ang = mf.axis_angle(d0["X_ref"].values)
            except ConfigError:
                ss_ang = None
    styles = {1: ("-", "stable orbit"), 0: ("--", "unstable orbit"),
              -1: (":", "undetermined (near HB)")}
    for ax, yv, ylab in ((axes[0], ang, "largest axis angle along the orbit (degree)"),
                         (axes[1], curv, "largest mean axis curvature along the orbit (um^-1)")):
        seen = set()
        # one polyline per run of equal stability (a dash pattern restarted on every short
        # segment draws as a solid line)
        seg = [int(stab[i]) if stab[i] == stab[i + 1] else -1 for i in range(len(p) - 1)]
        i = 0
        while i < len(seg):
            j = i
            while j + 1 < len(seg) and seg[j + 1] == seg[i]:
                j += 1
            ls, lab = styles[seg[i]]
            ax.plot(p[i:j + 2], yv[i:j + 2], ls, color="tab:red", lw=2,
                    label=None if seg[i] in seen else lab)
            seen.add(seg[i])
            i = j + 1
        ax.plot(p, yv, ".", color="tab:red", ms=4)
        ax.axvline(p_hb, color="k", ls=":", lw=1)
        ax.text(p_hb, 1.0, " HB", transform=ax.get_xaxis_transform(), va="top", fontsize=9)
        if cf is not None:
            ax.axvline(float(cf), color="k", ls=":", lw=1)
            ax.text(float(cf), 1.0, "CF ", transform=ax.get_xaxis_transform(), va="top",
                    ha="right", fontsize=9)
        fold = ds["is_fold"].values == 1
        if fold.any():
            ax.plot(p[fold], yv[fold], "ks", ms=6, mfc="none", label="fold (CF) orbit")
        ax.set_xlabel(f"{ds.attrs['param']} ({pu})")
        ax.set_ylabel(ylab)
    # time-domain outcomes, when of the same scene
    note = ""
    s = bifurcation_summary(cube_path, branch_td_path)
    td_scene = None
    if s is not None:
        cp = Path(cube_path or RESULTS / "bifurcation.nc")
        try:
            with xr.open_dataset(cp) as c:
                td_scene = c.attrs.get("base_scene_toml")
        except (OSError, ValueError):
            td_scene = None
    if s is not None and td_scene and ds.attrs["param"] == "motor.frequency" and \
            _same_scene(td_scene, ds.attrs["config_toml"]):
        ax = axes[1]
        om = np.array(s["omega"])
        c = np.array(s["tilt_c"])
        lo = np.array(s["tilt_lo"])
        hi = np.array(s["tilt_hi"])
        ok = np.isfinite(c)
        ax.errorbar(om[ok], c[ok], yerr=[c[ok] - lo[ok], hi[ok] - c[ok]], fmt="o", mfc="white",
                    mec="k", ecolor="k", capsize=3, label="time domain: critical initial tilt")
        st_ = np.array(s["status"])
        up = s["upper"] or np.nanmax(hi)
        ax.plot(om[st_ == "above_upper"], np.full((st_ == "above_upper").sum(), up), "bx",
                label=f"time domain: twirls up to tilt {up:g}")
        ax.plot(om[st_ == "below_lower"], np.full((st_ == "below_lower").sum(), s["lower"]),
                "rv", label=f"time domain: overwhirls from tilt {s['lower']:g}")
        if "branch_omega" in s:
            from pipeline.sweeps.classify import OVERWHIRLING

            sel = np.array(s["branch_label"]) == OVERWHIRLING
            bo = np.array(s["branch_omega"])[sel]
            ax.plot(bo, np.array(s["branch_curvature"])[sel], "^", color="tab:purple",
                    label="time domain: settled axis curvature (large-amplitude runs)")
            axes[0].plot(bo, np.array(s["branch_angle"])[sel], "^", color="tab:purple",
                         label="time domain: settled axis angle (large-amplitude runs)")
    else:
        note = (" (time-domain outcomes of results/bifurcation*.nc are of another scene: "
                "not drawn)")
    # the twirling branch (the steady state at HB's axis angle): stable on the side where
    # its growth rate is negative
    slope = float(ds.attrs.get("growth_slope", 1.0))
    lo_p, hi_p = min(p.min(), p_hb), max(p.max(), p_hb)
    span = hi_p - lo_p
    lo_p, hi_p = min(lo_p - 0.1 * span, axes[0].get_xlim()[0]), \
        max(hi_p + 0.1 * span, axes[0].get_xlim()[1])
    base = ss_ang if ss_ang is not None else np.nan
    stable_side = (lo_p, p_hb) if slope > 0 else (p_hb, hi_p)
    unstable_side = (p_hb, hi_p) if slope > 0 else (lo_p, p_hb)
    axes[0].plot(stable_side, [base, base], "-", color="tab:blue", lw=2,
                 label="twirling (steady state), stable")
    axes[0].plot(unstable_side, [base, base], "--", color="tab:blue", lw=2,
                 label="twirling, unstable")
    for ax in axes:
        ax.legend(fontsize=7, loc="best")
    sc = scene_from_toml(ds.attrs["config_toml"])
    fig.suptitle(
        f"Fig. 5 computed: periodic orbits from HB ({ds.attrs['criticality']}, l1 = "
        f"{float(ds.attrs['lyapunov']):.3g}); M = {sc.n_points}, a = {sc.moduli.a:g}, "
        f"ds = {sc.rod.ds:g}{note}", fontsize=9)
    fig.tight_layout()
    out = Path(out) if out is not None else path.with_suffix("")
    return save(fig, out)


# ---- validation in the time domain ------------------------------------------------------------

def _steady_at(sc: Scene, param: str, p: float, p_ref: float, ref):
    """The twirling steady state of scene sc (parameter value p), from the reference state
    at p_ref: directly, else followed from p_ref in steps of <= 10 (the parameter's units).
    A steady state that cannot be found is a BranchError (one line)."""
    from solver.bifurcation.orbits import scene_with
    from solver.bifurcation.steady import SteadyStateError, continuation, steady_state

    try:
        return steady_state(sc, ref)
    except SteadyStateError:
        pass
    n = int(math.ceil(abs(p - p_ref) / 10.0)) + 1
    try:
        return continuation(scene_with(sc, param, p_ref), param, np.linspace(p_ref, p, n),
                            start=ref)[-1]
    except SteadyStateError as exc:
        raise BranchError(f"the steady state at {param} = {p:.6g}: {exc}") from None


def validate_orbit(path, index: int, frac: float = 0.01, t_max: float = 1.0,
                   integrator: str = "rkc2", rtol: float = 1e-6, grow: float = 5.0,
                   steps: int | None = None, along: str = "deviation", nev: int = 4,
                   log=None) -> dict:
    """From orbit ``index`` of a branch cube, runs in the lab from the steady state plus
    (1 + frac) and (1 - frac) times the orbit's deviation from it (chart coordinates), or
    (along "floquet") from the orbit plus and minus frac |y_o| times its unstable Floquet
    eigenvector v (|v| = 1 in the chart about the orbit, y_o the orbit's deviation from the
    steady state), "+" the side whose start lies farther from the steady state.
    Why both: an orbit's stable manifold is a hypersurface through it, and at a large
    amplitude the radial direction y_o can lie nearly in it (measured on the hook's 83-degree
    orbit: both +-1 % radial starts returned to twirling), while the unstable eigenvector
    crosses it by construction, so an unstable orbit's two sides must part along v.
    integrator: a lab-frame integrator of solver.integrators (at rtol), or "motorflow":
    the shooting's own fixed-step motor-frame flow (a consistency check, not independent).

    The motor-frame distance d(t) (rms over the free points of |X - X_ss|, um) is sampled
    8 times per period; its maximum over each period, over the orbit's own maximum, is the
    envelope ratio. Decided "large" once the ratio passes 1 + grow frac (the state leaves
    outwards), "twirling" once it falls below 1 - grow frac; the run goes on until the
    outcome is plain (ratio > 2 or an axis angle past 90 degrees; ratio < 0.2) or t_max.
    Returns {"+": {...}, "-": {...}} with outcome, t_decided, t_end (the run length, s),
    the final ratio and axis angle, steps, rhs_evals and wall time.

    steps: re-solve the orbit first with this many flow steps per period (its amplitude
    fixed along the branch's chord through its neighbours, the parameter free). An orbit's
    position along its unstable direction has the condition number 1/(mu - 1): a flow-map
    error delta moves it by delta/(mu - 1), so a +-1 % test needs the map accurate to ~1e-2 (mu - 1) of the
    amplitude (measured on branch_coarse.toml: the 45-degree orbit, mu = 1.044, moves by
    more than 1 % between 128 and 256 steps per period).
    """
    import dataclasses

    from solver.bifurcation.frame import from_lab
    from solver.bifurcation.orbits import STEPS_PER_PERIOD, MotorFlow, scene_with
    from solver.bifurcation.steady import steady_state
    from solver.integrators import REGISTRY, Stats
    from solver.run import Problem

    say = log or (lambda s: None)
    if along not in ("deviation", "floquet"):  # before the re-solve, not after it
        raise BranchError(f"along {along!r}: 'deviation' or 'floquet'")
    with xr.open_dataset(path) as ds:
        ds = ds.load()
    scene = scene_from_toml(ds.attrs["config_toml"])
    param = ds.attrs["param"]
    p = float(ds["value"].values[index])
    T = float(ds["period"].values[index])
    Xr, Dr = ds["X_ref"].values, ds["D_ref"].values
    y = ds["y"].values[index]
    sc = scene_with(scene, param, p)
    sc = dataclasses.replace(sc, time=dataclasses.replace(sc.time, integrator=integrator,
                                                          rtol=rtol, atol=rtol * 1e-2))
    if ds.attrs.get("start_kind", "hopf") == "orbit":
        # a branch from a run's state: its reference is an orbit, not the steady state
        from solver.bifurcation.steady import SteadyStateError

        try:
            ss = steady_state(sc)
        except SteadyStateError as exc:
            raise BranchError(f"the steady state at {param} = {p:.6g}: {exc}") from None
    else:
        ss = _steady_at(sc, param, p, float(ds.attrs["p_hb"]), (Xr, Dr))
    # without a re-solve, the cube's own map (the orbit is a fixed point of that one only)
    mf = MotorFlow(sc, steps=int(steps or ds.attrs.get("steps_per_period", STEPS_PER_PERIOD)))
    dp = 0.0
    Xo, Do = mf.state(Xr, Dr, y)
    if steps is not None:
        from solver.bifurcation.orbits import FrameCache, shoot_from

        # in the chart about the orbit itself, its amplitude fixed along the branch's chord
        # through its neighbours (the parameter free), as Branch.flow_check
        n_orb = ds.sizes["orbit"]
        ia, ib = max(index - 1, 0), min(index + 1, n_orb - 1)
        e = (mf.chart(Xo, Do, ds["X"].values[ib], ds["D"].values[ib])
             - mf.chart(Xo, Do, ds["X"].values[ia], ds["D"].values[ia]))
        e /= np.linalg.norm(e) + 1e-300
        z0 = np.concatenate([np.zeros_like(e), [T, p]])
        z, info, _ = shoot_from(FrameCache(scene, param, int(steps)), z0, (Xo, Do),
                                np.concatenate([e, [0.0, 0.0]]), 0.0, steps=int(steps))
        Xo, Do = mf.state(Xo, Do, z[:-2])
        T, dp = float(z[-2]), float(z[-1] - p)
        p = float(z[-1])
        say(f"orbit {index} re-solved with {steps} steps per period: {param} moves by "
            f"{dp:.3g}, residual {info.residuals[-1]:.2e}")
        sc = dataclasses.replace(scene_with(scene, param, p), time=sc.time)
        ss = steady_state(sc, (ss.X, ss.D))
        mf = MotorFlow(sc, steps=int(steps))
    _, _, traj = mf.flow(Xo, Do, T, record=True)

    d_orb = max(rms_free_distance(X, ss.X) for X, _ in traj)
    yo = mf.chart(ss.X, ss.D, Xo, Do)
    out = {"index": int(index), "value": p, "period": T, "orbit_distance_um": d_orb,
           "steps_per_period": mf.steps, "value_shift": dp, "along": along,
           "orbit_axis_angle_max": float(ds["axis_angle_max"].values[index]), "frac": frac,
           "integrator": integrator, "rtol": rtol, "cube": str(path),
           "cube_code_version": ds.attrs.get("code_version", ""), "code_version": code_version()}
    if along == "floquet":
        v, f_dir, info_v = _unstable_direction(mf, Xo, Do, ss.X, T, frac * np.linalg.norm(yo),
                                               nev)
        out.update(info_v)
        say(f"unstable multiplier {info_v['multiplier_re']:.5f}"
            f"{info_v['multiplier_im']:+.2g}j at {mf.steps} steps "
            f"({info_v['floquet_wall_s']:.0f} s); start offset {info_v['offset']:.3g}")
    for sign, name in ((1.0, "+"), (-1.0, "-")):
        t_wall = _time.perf_counter()
        if along == "floquet":
            X0, D0 = mf.state(Xo, Do, sign * v)
        else:
            # (1 +- frac) times the orbit's deviation from twirling, in the chart about the
            # steady state (rotations about it stay below pi however far the helix folds)
            X0, D0 = mf.state(ss.X, ss.D, (1.0 + sign * frac) * yo)
        own = integrator == "motorflow"  # the shooting's own flow map, as a consistency check
        prob = Problem(sc)
        prob.X[:] = X0
        prob.D[:] = D0
        integ = None if own else REGISTRY[integrator]
        stats = Stats()
        Xm, Dm = X0.copy(), D0.copy()
        t = 0.0
        dt = T / 8.0
        env, ratio, outcome, t_dec, ang, ang_last = 0.0, 1.0, "undecided", None, 0.0, 0.0
        k = 0
        # per period: the envelope ratio, the largest axis angle and (along "floquet") the
        # offset from the orbit along v in units of the start's (+-1 at t = 0; grows by mu
        # per period while linear), which shows which way each side left
        series = {"t": [], "ratio": [], "axis_angle_max": [], "along_v": []}
        status = 0
        while t < t_max:
            t_next = t + dt
            if own:
                Xm, Dm, _ = mf.flow(Xm, Dm, dt, steps=max(1, mf.steps // 8))
                stats.add(max(1, mf.steps // 8), 4 * max(1, mf.steps // 8), 0, dt / 8, dt / 8)
            else:
                prob.sync(t)
                _, code = integ.advance(prob, t, t_next, stats)
                if code:  # the integrator's status (solver.integrators.base codes)
                    outcome = outcome if outcome != "undecided" else "diverged"
                    status = int(code)
                    break
                Xm, Dm = from_lab(prob.X, prob.D, t_next, mf.omega)
            t = t_next
            k += 1
            env = max(env, rms_free_distance(Xm, ss.X))
            ang = max(ang, mf.axis_angle(Xm))
            if k % 8 == 0:
                ratio = env / d_orb
                series["t"].append(t)
                series["ratio"].append(ratio)
                series["axis_angle_max"].append(ang)
                if along == "floquet":
                    w = mf.chart(Xo, Do, Xm, Dm)
                    w -= (f_dir @ w) * f_dir
                    series["along_v"].append(float(w @ v / (v @ v)))
                if t_dec is None and ratio > 1.0 + grow * frac:
                    outcome, t_dec = "large", t
                elif t_dec is None and ratio < 1.0 - grow * frac:
                    outcome, t_dec = "twirling", t
                # an orbit past 90 degrees is overwhirled already: only its envelope decides
                past = out["orbit_axis_angle_max"] > 90.0
                if (outcome == "large" and (ratio > 2.0 or (ang > 90.0 and not past))) or \
                        (outcome == "twirling" and ratio < 0.2):
                    break
                env, ang_last, ang = 0.0, ang, 0.0
        out[name] = {"outcome": outcome, "t_decided": t_dec, "t_end": t, "ratio": ratio,
                     "axis_angle_last_period": ang if k % 8 else ang_last,
                     "steps": stats.steps, "rhs_evals": stats.rhs_evals,
                     "wall_s": _time.perf_counter() - t_wall, "series": series,
                     "status": status}
        say(f"{name}{frac:g}: {outcome} (decided at {t_dec} s; ran {t:.4g} s, envelope ratio "
            f"{ratio:.3g}, {out[name]['wall_s']:.1f} s wall)")
    return out


def _unstable_direction(mf, Xo, Do, Xss, T, size: float, nev: int = 4):
    """The orbit's most unstable Floquet direction: the eigenvector of the largest |mu| but
    the trivial one (its real part if complex) with its component along the flow removed,
    scaled to length ``size`` in the chart about the orbit and turned so that +v leads away
    from the steady state Xss (its start farther from Xss, rms over the free points).
    Returns (v, f, info): f the unit flow direction (chart about the orbit), info the
    multiplier and the cost.

    Why the flow's component goes: next to 1 the unstable eigenvector v_u = a f + b n lies
    close to the flow direction f (measured: |cos| 0.992 on the 84-degree orbit of
    branch-coarse.nc, mu = 1.047), and a perturbation along f is only a phase shift. Since
    M f = f, M (b n) = mu b n + (mu - 1) a f: the transverse part grows by mu per period,
    which is the Poincare map's eigenvector on a section through the orbit."""
    from solver.bifurcation.orbits import floquet

    t0 = _time.perf_counter()
    vecs = []
    mu, itr, nfl = floquet(mf, (Xo, Do), np.zeros(6 * mf.n), T, mf.steps, nev=nev,
                           eigvecs=vecs)
    j = max((i for i in range(len(mu)) if i != itr), key=lambda i: abs(mu[i]))
    v = np.real(vecs[0][:, j])
    f = mf.flow_direction(Xo, Do, np.zeros(6 * mf.n))
    f /= np.linalg.norm(f) + 1e-300
    cos_flow = float(abs(f @ v) / (np.linalg.norm(v) + 1e-300))
    v = v - (f @ v) * f
    v *= size / (np.linalg.norm(v) + 1e-300)
    d_plus = rms_free_distance(mf.state(Xo, Do, v)[0], Xss)
    d_minus = rms_free_distance(mf.state(Xo, Do, -v)[0], Xss)
    if d_minus > d_plus:
        v = -v
    return v, f, {"multiplier_re": float(mu[j].real), "multiplier_im": float(mu[j].imag),
               "trivial_multiplier": float(abs(mu[itr])), "offset": float(size),
               "eigenvector_flow_cos": cos_flow,
               "start_distance_change_um": float(abs(d_plus - d_minus) / 2.0),
               "floquet_flows": int(nfl), "floquet_wall_s": _time.perf_counter() - t0}


def _update_orbits(path, indices, attr: str, per_orbit) -> Path:
    """The frame of an in-place recomputation on a stored branch cube: load it, call
    per_orbit(ds, i, mf) for each orbit index with a MotorFlow at the orbit's parameter and
    the cube's steps per period, record the code and orbits in attrs[attr], write it once
    (atomically)."""
    from pipeline.sweeps.store import write_atomic
    from solver.bifurcation.orbits import MotorFlow

    path = Path(path)
    with xr.open_dataset(path) as ds:
        ds = ds.load()
    scene = scene_from_toml(ds.attrs["config_toml"])
    steps = int(ds.attrs["steps_per_period"])
    indices = list(range(ds.sizes["orbit"])) if indices is None else [int(i) for i in indices]
    for i in indices:
        per_orbit(ds, i, MotorFlow(scene, ds.attrs["param"], float(ds["value"].values[i]),
                                   steps=steps))
    ds.attrs[attr] = json.dumps({"code_version": code_version(), "orbits": indices})
    write_atomic(ds, path)
    return path


def recompute_floquet(path, indices, nev: int = 6, log=None) -> Path:
    """Recompute the Floquet multipliers (and stability) of stored orbits, in place."""
    from solver.bifurcation.continuation import stability_of
    from solver.bifurcation.orbits import floquet

    say = log or (lambda s: None)
    with xr.open_dataset(path) as ds:
        ref = (ds["X_ref"].values, ds["D_ref"].values)

    def one(ds, i, mf):
        t0 = _time.perf_counter()
        mu, itr, nfl = floquet(mf, ref, ds["y"].values[i], float(ds["period"].values[i]),
                               mf.steps, nev=min(nev, ds.sizes["multiplier"]))
        k = len(mu)
        ds["multiplier_re"].values[i, :] = np.nan
        ds["multiplier_im"].values[i, :] = np.nan
        ds["multiplier_re"].values[i, :k] = mu.real
        ds["multiplier_im"].values[i, :k] = mu.imag
        ds["trivial_index"].values[i] = itr
        others = [abs(m) for j, m in enumerate(mu) if j != itr]
        ds["multiplier_max"].values[i] = max(others) if others else np.nan
        ds["stability"].values[i] = STAB[stability_of(mu, itr)]
        ds["floquet_flows"].values[i] = nfl
        ds["floquet_wall_time"].values[i] = _time.perf_counter() - t0
        say(f"orbit {i}: |mu|max {ds['multiplier_max'].values[i]:.5f} "
            f"({stability_of(mu, itr)}), {nfl} flows")

    return _update_orbits(path, indices, "floquet_recomputed_json", one)


def recompute_measures(path, indices=None, log=None) -> Path:
    """Recompute the per-orbit measures (MEASURES: the amplitudes and the strain extremes) of
    stored orbits in place: one recorded flow of a period from each stored start state, with
    the cube's steps per period (a cube written before a measure existed gets it this way;
    its orbits are not re-solved). The code is recorded in ``measures_recomputed_json``."""
    from solver.bifurcation.orbits import OrbitError, orbit_measures

    say = log or (lambda s: None)

    def one(ds, i, mf):
        for key in MEASURES:
            if key not in ds:  # an older cube: the variable as branch_dataset declares it
                ds[key] = xr.full_like(ds["axis_angle_max"], np.nan)
                ds[key].attrs = dict(zip(("units", "long_name"), MEASURE_ATTRS[key]))
        try:
            _, _, traj = mf.flow(ds["X"].values[i], ds["D"].values[i],
                                 float(ds["period"].values[i]), mf.steps, record=True)
        except OrbitError as exc:  # a stored orbit that no longer flows: say so, keep going
            say(f"orbit {i}: not recomputed ({exc})")
            return
        m = orbit_measures(mf, traj)
        for key in MEASURES:
            ds[key].values[i] = m[key]
        say(f"orbit {i}: axis angle {m['axis_angle_max']:.2f} deg, bend {m['bend_max']:.3f} "
            f"rad at s = {m['bend_max_s']:.4f} um, shear {m['shear_max']:.3g}")

    return _update_orbits(path, indices, "measures_recomputed_json", one)


def rerun_orbit(path, where=None, log=None) -> str:
    """`whirl rerun` on a branch cube: one stored orbit re-solved from its own start state and
    a period 0.1 % off, with the cube's flow steps and tolerance (the parameter fixed at its
    stored value, the phase through the stored state), and compared: its period, its state
    and its residual.
    where: ["orbit=N"] (an index) or ["value=P"] (the nearest orbit's parameter)."""
    from pipeline.sweeps.query import load_if_exists, parse_where
    from solver.bifurcation.orbits import MotorFlow, OrbitError, fixed_parameter, shoot_from

    sel = parse_where(where)
    ds = load_if_exists(path)
    n = ds.sizes.get("orbit", 0)
    try:
        if "orbit" in sel:
            if not float(sel["orbit"]).is_integer():
                raise ValueError
            i = int(sel["orbit"])
        elif "value" in sel:
            i = int(np.argmin(np.abs(ds["value"].values - float(sel["value"]))))
        else:
            raise ValueError
    except ValueError:
        raise ConfigError(f"--where: orbit=N (0..{n - 1}) or value=P (the parameter) for a "
                          "branch cube") from None
    if not -n <= i < n:
        raise ConfigError(f"--where: orbit {i} outside the cube's {n} orbits")
    scene = scene_from_toml(ds.attrs["config_toml"])
    param = ds.attrs["param"]
    steps = int(ds.attrs["steps_per_period"])
    p, T = float(ds["value"].values[i]), float(ds["period"].values[i])
    X0, D0 = ds["X"].values[i], ds["D"].values[i]
    mf = MotorFlow(scene, param, p, steps=steps)
    n6 = 6 * mf.n
    t0 = _time.perf_counter()
    try:
        # from a period 0.1 % off, so that Newton has to find the orbit again
        z, info, _ = shoot_from(lambda q: mf, np.concatenate([np.zeros(n6), [T * 1.001, p]]),
                                (X0, D0), fixed_parameter(n6), p, steps=steps,
                                tol=float(ds.attrs.get("orbit_tol", 1e-9)), log=log)
    except OrbitError as exc:
        raise ConfigError(f"{path}: orbit {i} did not re-solve: {exc}") from None
    X1, _ = mf.state(X0, D0, z[:-2])
    dist = rms_free_distance(X1, X0)
    dT = (float(z[-2]) - T) / T
    ok = abs(dT) < 1e-6 and dist < 1e-5
    return (f"{path}: orbit {i} at {param} = {p:.8g} ({ds.attrs.get('code_version', '?')}), "
            f"stored T = {T:.9g} s, residual {float(ds['residual'].values[i]):.2e}\n"
            f"re-solved ({steps} steps per period, {info.newton} Newton steps, "
            f"{_time.perf_counter() - t0:.1f} s): T = {float(z[-2]):.9g} s (relative "
            f"{dT:+.2e}), start state moved {dist:.2e} um (rms), residual "
            f"{info.residuals[-1]:.2e}\n" + ("same orbit" if ok else "DIFFERENT orbit"))
