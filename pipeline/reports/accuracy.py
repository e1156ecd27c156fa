"""Error against run time of the integrators (issue 3): `whirl accuracy SCENE.toml`.

For each resolution ds (the scene's and coarser/finer multiples) the report
computes a reference solution, rkc2 at rtol = 1e-7, atol = 1e-8, and checks it
against the paper's scheme at half its step (euler, dt/2): the table records
that difference. Every other run (euler at the scene's dt, which is the paper's
3e-8 s for table1.toml, and rkc2 over a range of tolerances) is measured
against that reference at t_end (rosw with its three tableaus, time.tableau: ros34pw2 over
IMPLICIT_TOLS, ros34pw3 over TIGHT_TABLEAU_TOLS, ros35pr over FAST_TABLEAU_TOLS): the error
of the tip position (divided by the rod's length) and of the axis angle, and the largest
tip error over the output times the run shares with the reference (``err_tip_max``: the error at t_end
alone is one sample of an error that oscillates along the run, by up to 6x
for rkc2 at loose tolerances), with wall time, RHS evaluations, steps,
rejected steps and the step range. All runs of one resolution run one after the
other in one process (timings on a shared machine are noisy: compare ratios
within one report); each wall time is the least of REPEAT runs, one in each of REPEAT
passes over the resolution's whole grid (one run over REPEAT_BELOW_S is timed once; the
reference once). Output files record the time between outputs used
(`output_interval`, default t_end/10); rkc2 steps past output times and
interpolates there (time.dense_output, solver.integrators.rkc). Two extra rows
per resolution run the best-by-default tolerance (DENSE_TOL) with outputs every
FREQUENT_OUT s, as the scenes record them, once with dense output and once with
every output a step boundary (dense_output = false): the cost of frequent
outputs with and without dense output, and its effect on the error at t_end.
Last, the fastest rosw run at each error level runs again from SPREAD_FACTORS other first
steps (``first_step_spread``; --no-spread skips it): a run is one draw of an end error that
moves with its steps, and the md says in how many of them that setting stays within.

Writes <out>/accuracy.nc, <out>/accuracy.md and <out>/accuracy.png.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

# Near the two error levels (ACCEPT_ERR, ACCEPT_TIGHT) every integrator's grid steps by at most
# 2x (rkc2 0.5-0.1 and 5e-5-1e-5, ros34pw2 2e-3-3e-4, ros34pw3 1e-5-3e-6): the fastest run
# within a level is then found to within a grid step for each of them, not for one alone
TOLS = (1.0, 0.5, 0.3, 0.2, 0.1, 0.03, 0.01, 1e-3, 1e-4, 5e-5, 4e-5, 3e-5, 2e-5, 1e-5)
# rosw (solver.integrators.rosw, issue 11): its error estimate is ~4x pessimistic and its
# loose end (rtol >= 0.03) damps the tilted helix's wobble, so its useful range is tighter;
# its second tableau, ros34pw3 (time.tableau), is meant for tight tolerances
IMPLICIT_TOLS = (1e-2, 2e-3, 1e-3, 7e-4, 5e-4, 3e-4, 1e-4, 1e-5, 1e-6, 3e-7, 1e-7)
TIGHT_TABLEAU = "ros34pw3"  # rosw's default tableau is solver.config.Time.tableau
TIGHT_TABLEAU_TOLS = (1e-4, 3e-5, 1e-5, 7e-6, 5e-6, 3e-6, 1e-6)
# its third, ros35pr, for loose ones: its error at a given rtol is 5-50x below ros34pw2's (the
# same estimate scale, a more accurate step), so its grid starts looser; it steps by <= 2x
# near 1e-3 L (rtol ~4e-3-1e-2) and near 1e-6 L (3e-5-1e-5: 1.8e-6, ~9e-7, 5.9e-7 L)
FAST_TABLEAU = "ros35pr"
FAST_TABLEAU_TOLS = (2e-2, 1e-2, 7e-3, 5e-3, 4e-3, 3e-3, 2e-3, 1e-3, 1e-4, 3e-5, 1.5e-5, 1e-5)
ACCEPT_TIGHT = 1e-6  # the second error level at which the integrators are compared
REF_TOL = 1e-7
ACCEPT_ERR = 1e-3
DENSE_TOL = 0.3
FREQUENT_OUT = 1e-4
# rosw's runs sit close to the error levels, and any change that moves its steps moves its
# end error (at rtol 1e-3 between 0.91e-3 and 1.38e-3 L over first steps of 2e-8-8e-8 s): the
# fastest rosw run at each level runs again from first steps time.dt x SPREAD_FACTORS, and the
# report says in how many of them that setting stays within the level (``first_step_spread``)
SPREAD_FACTORS = (2.0 / 3.0, 5.0 / 6.0, 7.0 / 6.0, 4.0 / 3.0, 5.0 / 3.0, 2.0, 8.0 / 3.0)
REPEAT = 2  # runs per point: the report takes the least wall time (shared-machine noise ~10 %)
REPEAT_BELOW_S = 10.0  # s: a longer run is timed once


def _with(scene, **time_kw):
    return replace(scene, time=replace(scene.time, **time_kw))


def _resolution(scene, ds):
    from solver.config import scene_from_dict

    d = scene.to_dict()
    d["rod"]["ds"] = float(ds)
    d["fluid"].pop("eps", None)  # eps = eps_over_ds * ds at every resolution
    return scene_from_dict(d, name=scene.name)


def _run(scene, repeat=1):
    """(result, wall time): the least wall time of up to ``repeat`` runs (runs are
    deterministic; one over REPEAT_BELOW_S is not repeated, its relative noise is small)."""
    from solver.run import simulate

    best = math.inf
    for _ in range(max(1, int(repeat))):
        t = time.perf_counter()
        r = simulate(scene)
        best = min(best, time.perf_counter() - t)
        if best > REPEAT_BELOW_S:
            break
    return r, best


def best_over_passes(n, run_one, passes, once=lambda rw: False, log=print):
    """[(result, least wall time)] of settings 0..n-1, each run once per pass and the passes
    one after the other (0, 1, ..., n-1, then again): a slow phase of a shared host then
    slows one pass of every setting, not all the runs of a few. A setting for which
    once((result, wall)) holds after a run is not run again."""
    best: dict = {}
    passes = max(1, int(passes))
    for p in range(passes):
        for k in range(n):
            if k in best and once(best[k]):
                continue
            r, wall = run_one(k)
            if k not in best or wall < best[k][1]:
                best[k] = (r, wall)
        log(f"  pass {p + 1} of {passes} over {n} settings done")
    return [best[k] for k in range(n)]


def _setting_run(sc, ref, ref_wall, name, tol, dt, oiv, dense, tab):
    """(result, wall time) of one run of a report setting (the reference is not run again)."""
    if name == "euler":
        return _run(_with(sc, integrator="euler", dt=dt))
    if name == "rkc2" and tol == REF_TOL and oiv is None:
        return ref, ref_wall
    kw = {} if oiv is None else dict(output_interval=oiv)
    if tab:
        kw["tableau"] = tab
    return _run(_with(sc, integrator=name, rtol=tol, atol=tol / 10, dense_output=dense, **kw))


def _tip_errors(r, ref, L):
    """(|tip - tip_ref| / L at t_end, its largest value over the output times that the run
    shares with the reference); nan for a failed run."""
    if r.status != "ok":
        return math.nan, math.nan
    e_end = float(np.linalg.norm(r.obs["tip"][-1] - ref.obs["tip"][-1]) / L)
    idx = np.minimum(np.searchsorted(ref.time, r.time), len(ref.time) - 1)
    same = np.abs(ref.time[idx] - r.time) <= 1e-9 * ref.time[-1]  # t = 0 is always shared
    e = np.linalg.norm(r.obs["tip"][same] - ref.obs["tip"][idx[same]], axis=1) / L
    return e_end, float(e.max())


def _warm_up(scene):
    """Compile/load every kernel once so that no run's wall time includes it."""
    tiny = _with(scene, t_end=4 * scene.time.dt, output_interval=4 * scene.time.dt)
    for name in ("euler", "rkc2", "rosw"):
        _run(_with(tiny, integrator=name))


def accuracy_report(scene, ds_factors=(1.0, 2.0), tolerances=TOLS, t_end=None,
                    output_interval=None, crosscheck=True, frequent=True, log=print,
                    implicit_tolerances=IMPLICIT_TOLS, tight_tolerances=TIGHT_TABLEAU_TOLS,
                    repeat=REPEAT, spread=True, fast_tolerances=FAST_TABLEAU_TOLS):
    """Run the study; returns a list of row dicts (one per run). spread: rerun rosw's
    fastest run at each level from other first steps (``first_step_spread``)."""
    t_end = scene.time.t_end if t_end is None else t_end
    out_iv = t_end / 10 if output_interval is None else output_interval
    base = _with(scene, t_end=t_end, output_interval=out_iv)
    _warm_up(base)
    rows = []
    for f in ds_factors:
        sc = _resolution(base, scene.rod.ds * f)
        L = sc.rod.filament_length + sc.rod.hook_length
        ref, ref_wall = _run(_with(sc, integrator="rkc2", rtol=REF_TOL, atol=REF_TOL / 10))
        if ref.status != "ok":
            raise RuntimeError(f"reference run failed at ds = {sc.rod.ds}: {ref.reason}")
        log(f"ds = {sc.rod.ds:g} um (M = {sc.n_points}): reference rkc2 rtol {REF_TOL:g} "
            f"in {ref_wall:.1f} s, {ref.stats.rhs_evals} RHS")
        # (integrator, rtol, dt, output interval or None, dense output, rosw's tableau)
        runs = [("euler", math.nan, sc.time.dt, None, False, "")]
        if crosscheck:
            runs.append(("euler", math.nan, sc.time.dt / 2, None, False, ""))
        runs += [("rkc2", tol, math.nan, None, True, "") for tol in tolerances]
        runs.append(("rkc2", REF_TOL, math.nan, None, True, ""))
        runs += [("rosw", tol, math.nan, None, True, _default_tableau())
                 for tol in implicit_tolerances]
        runs += [("rosw", tol, math.nan, None, True, TIGHT_TABLEAU) for tol in tight_tolerances]
        runs += [("rosw", tol, math.nan, None, True, FAST_TABLEAU) for tol in fast_tolerances]
        if frequent and FREQUENT_OUT < out_iv:
            runs += [("rkc2", DENSE_TOL, math.nan, FREQUENT_OUT, True, ""),
                     ("rkc2", DENSE_TOL, math.nan, FREQUENT_OUT, False, "")]
        # each setting's least wall time over ``repeat`` passes over the whole grid, not
        # back to back: a slow phase of the shared host then slows one pass of every setting
        # instead of all the runs of a few (runs are deterministic; one over REPEAT_BELOW_S,
        # and the reference, run once)
        best = best_over_passes(
            len(runs), lambda k, sc=sc, ref=ref, w=ref_wall, runs=runs: _setting_run(
                sc, ref, w, *runs[k]), repeat,
            once=lambda rw, ref=ref: rw[1] > REPEAT_BELOW_S or rw[0] is ref, log=log)
        for k, (name, tol, dt, oiv, dense, tab) in enumerate(runs):
            r, wall = best[k]
            row = _row(sc, name, tol, dt, tab, r, wall, ref, L, out_iv if oiv is None else oiv,
                       dense)
            rows.append(row)
            extra = "" if oiv is None else f" (outputs every {oiv:g} s, dense {dense})"
            _log_row(log, row, extra)
        if spread:
            rows += first_step_spread(rows, sc, ref, L, out_iv, repeat, log)
    return rows, dict(t_end=t_end, output_interval=out_iv, repeat=repeat)


def _row(sc, name, tol, dt, tab, r, wall, ref, L, out_iv, dense, spread_level=math.nan):
    """One report row: a run's setting, its errors against ref and its costs."""
    ok = r.status == "ok"
    e_tip, e_max = _tip_errors(r, ref, L)
    e_ang = float(abs(r.obs["axis_angle"][-1] - ref.obs["axis_angle"][-1])) if ok else math.nan
    st = r.stats
    return dict(
        ds=sc.rod.ds, n_points=sc.n_points, integrator=name, tableau=tab, rtol=tol,
        dt=dt if name == "euler" else math.nan,
        first_step=sc.time.dt if name != "euler" else math.nan, status=r.status,
        reason=r.reason, err_tip=e_tip, err_tip_max=e_max, err_angle=e_ang, wall_s=wall,
        rhs_evals=st.rhs_evals, steps=st.steps, rejected=st.rejected,
        dt_min=st.dt_min if st.steps else math.nan,
        dt_max=st.dt_max if st.steps else math.nan,
        reference=bool(name == "rkc2" and tol == REF_TOL),
        output_interval=out_iv, dense_output=bool(dense and name != "euler"),
        jac_builds=st.jac_builds, lu_factorizations=st.lu_factorizations,
        linear_solves=st.linear_solves, linear_setup_s=st.linear_setup_s,
        spread_level=spread_level,
    )


def _log_row(log, row, extra=""):
    log(f"  {row['integrator']:6s} {_how(row):>21s}{extra}: {row['status']}, tip err "
        f"{row['err_tip']:.3g} L (max {row['err_tip_max']:.3g} L), angle err "
        f"{row['err_angle']:.3g} deg, {row['rhs_evals']} RHS, {row['wall_s']:.2f} s")


def first_step_spread(rows, sc, ref, L, main_iv, repeat, log=print):
    """Rows of rosw's fastest run at each error level (at sc's ds), run again from the first
    steps sc.time.dt x SPREAD_FACTORS (s): spread_level is the level the setting was chosen
    at. Its steps, hence its end error, move with the first step (rosw's controller keeps a
    factored step or refactors by thresholds); the rows say how often it stays within."""
    out, done = [], {}  # (rtol, tableau) -> its reruns
    for lev in (ACCEPT_ERR, ACCEPT_TIGHT):
        a = fastest(rows, sc.rod.ds, "rosw", lev, main_iv)
        if a is None:
            continue
        key = (a["rtol"], a["tableau"])
        if key in done:  # the same setting decided both levels: its reruns, not run again
            out += [dict(r, spread_level=lev) for r in done[key]]
            continue
        done[key] = []
        for f in SPREAD_FACTORS:
            s2 = _with(sc, integrator="rosw", rtol=a["rtol"], atol=a["rtol"] / 10,
                       tableau=a["tableau"], dt=sc.time.dt * f)
            r, wall = _run(s2, repeat)
            row = _row(s2, "rosw", a["rtol"], math.nan, a["tableau"], r, wall, ref, L, main_iv,
                       True, spread_level=lev)
            out.append(row)
            done[key].append(row)
            _log_row(log, row, f" (first step {s2.time.dt:.3g} s)")
    return out


def spread_summary(rows, metric="err_tip"):
    """Per resolution and level with spread rows: the chosen run (first step = the scene's)
    and its reruns: dict(ds, level, setting, n, within, err_med, err_min, err_max, wall_med,
    wall_min, wall_max, first_steps) over all of them."""
    out = []
    for ds in sorted({r["ds"] for r in rows}):
        for lev in sorted({r["spread_level"] for r in rows
                           if r["ds"] == ds and not math.isnan(r["spread_level"])}, reverse=True):
            sp = [r for r in rows if r["ds"] == ds and r["spread_level"] == lev]
            main_iv = sp[0]["output_interval"]
            chosen = fastest(rows, ds, "rosw", lev, main_iv, metric)
            group = ([chosen] if chosen else []) + sp
            ok = [r for r in group if r["status"] == "ok"]
            e = np.array([r[metric] for r in ok])
            w = np.array([r["wall_s"] for r in ok])
            out.append(dict(ds=ds, level=lev, setting=_how(sp[0]), n=len(group),
                            within=int((e <= lev).sum()),
                            err_med=float(np.median(e)) if len(e) else math.nan,
                            err_min=float(e.min()) if len(e) else math.nan,
                            err_max=float(e.max()) if len(e) else math.nan,
                            wall_med=float(np.median(w)) if len(w) else math.nan,
                            wall_min=float(w.min()) if len(w) else math.nan,
                            wall_max=float(w.max()) if len(w) else math.nan,
                            first_steps=sorted({r["first_step"] for r in group})))
    return out


def _default_tableau() -> str:
    from solver.config import Time

    return Time.tableau


def setting_label(integrator, rtol, dt, tableau="") -> str:
    """A run's setting in words: 'dt 3e-08', 'rtol 0.001', 'rtol 1e-05 ros34pw3' (a rosw
    tableau other than the default); also the stiff-cases table's."""
    if integrator == "euler":
        return f"dt {dt:.3g}"
    return f"rtol {rtol:.3g}" + (f" {tableau}" if tableau and tableau != _default_tableau() else "")


def _how(r):
    """``setting_label`` of a report row."""
    return setting_label(r["integrator"], r["rtol"], r["dt"], r["tableau"])


METRICS = {"err_tip": "tip error at t_end", "err_tip_max": "largest tip error over the outputs"}


def fastest(rows, ds, name, accept, main_iv, metric="err_tip"):
    """The fastest run of integrator ``name`` at ds with metric <= accept (or None)."""
    good = [r for r in rows if r["ds"] == ds and r["integrator"] == name and not r["reference"]
            and r["status"] == "ok" and r[metric] <= accept
            and r["output_interval"] == main_iv and not _is_spread(r)]
    return min(good, key=lambda r: r["wall_s"]) if good else None


def implicit_vs_explicit(rows, levels=(ACCEPT_ERR, ACCEPT_TIGHT), metric="err_tip"):
    """Per resolution and error level: rosw's fastest run against rkc2's (wall-time ratio)."""
    out = []
    for ds in sorted({r["ds"] for r in rows}):
        main_iv = [r for r in rows if r["ds"] == ds][0]["output_interval"]
        for lev in levels:
            a = fastest(rows, ds, "rosw", lev, main_iv, metric)
            b = fastest(rows, ds, "rkc2", lev, main_iv, metric)
            out.append(dict(ds=ds, level=lev, rosw=a, rkc2=b,
                            ratio=(b["wall_s"] / a["wall_s"]) if a and b else math.nan))
    return out


def _is_spread(r) -> bool:
    """A first-step rerun (``first_step_spread``), not one of the report's own settings."""
    return not math.isnan(r["spread_level"])


def speedups(rows, scene_dt, accept=ACCEPT_ERR, metric="err_tip"):
    """Per resolution: the fastest run with metric <= accept against euler at scene_dt."""
    out = []
    for ds in sorted({r["ds"] for r in rows}):
        rr = [r for r in rows if r["ds"] == ds]
        eul = [r for r in rr if r["integrator"] == "euler" and r["dt"] == scene_dt
               and r["status"] == "ok"]
        main_iv = rr[0]["output_interval"]
        good = [r for r in rr if r["integrator"] != "euler" and not r["reference"]
                and r["status"] == "ok" and r[metric] <= accept
                and r["output_interval"] == main_iv and not _is_spread(r)]
        if not eul or not good:
            out.append(dict(ds=ds, best=None))
            continue
        e = eul[0]
        b = min(good, key=lambda r: r["wall_s"])
        out.append(dict(ds=ds, best=b, euler=e, speedup_wall=e["wall_s"] / b["wall_s"],
                        speedup_rhs=e["rhs_evals"] / b["rhs_evals"]))
    return out


def write_outputs(rows, meta, scene, out_dir):
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import xarray as xr

    from pipeline.sweeps.store import provenance, write_atomic
    from solver.version import code_version, machine

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    # both comparisons under both metrics, once (attributes, md sections; sp: at t_end)
    cmp = {m: (speedups(rows, scene.time.dt, metric=m), implicit_vs_explicit(rows, metric=m))
           for m in METRICS}
    sp = cmp["err_tip"][0]
    n = len(rows)
    cols = {}
    units = dict(ds="um", rtol="1", dt="s", err_tip="1", err_tip_max="1", err_angle="degree", wall_s="s",
                 rhs_evals="1", steps="1", rejected="1", dt_min="s", dt_max="s", n_points="1",
                 output_interval="s", first_step="s", spread_level="1", jac_builds="1",
                 lu_factorizations="1", linear_solves="1", linear_setup_s="s")
    longs = dict(
        ds="point spacing", n_points="number of points", integrator="time integrator",
        tableau="rosw's Rosenbrock-W tableau (time.tableau; empty for the others)",
        rtol="relative tolerance (adaptive runs; atol = rtol/10)", dt="fixed step (euler)",
        first_step="first step of an adaptive run (time.dt)",
        spread_level="a rerun of rosw's fastest run at this tip-error level from another first "
                     "step (nan: one of the report's own runs)",
        status="run status", reason="why a run diverged",
        err_tip="|tip - tip_ref| / rod length at t_end",
        err_tip_max="largest |tip - tip_ref| / rod length over the outputs shared with the "
                    "reference",
        err_angle="|axis angle - reference| at t_end", wall_s="wall time of the run",
        rhs_evals="right-hand-side evaluations", steps="accepted steps", rejected="rejected steps",
        dt_min="smallest step", dt_max="largest step", reference="this run is the reference",
        output_interval="time between outputs",
        dense_output="steps pass output times (interpolated outputs); false: outputs cut steps",
        jac_builds="dense Jacobians built (rosw)",
        lu_factorizations="factorisations of W: LUs, or HODLR inverses (time.w_matrix; rosw)",
        linear_solves="solves with stored LU factors (rosw)",
        linear_setup_s="wall time of the Jacobians, factorisations (HODLR compressions included) "
                       "and pair searches within wall_s (rosw)")
    for k in rows[0]:
        v = np.array([r[k] for r in rows])
        if v.dtype.kind in "US":
            v = v.astype(object)
        cols[k] = xr.Variable("run", v, {"units": units.get(k, "1"), "long_name": longs.get(k, k)})
    attrs = {
        "title": "whirl work-precision report (issue 3)",
        **provenance(scene),  # configuration, code version, host, creation time
        "machine": machine(),
        "t_end_s": meta["t_end"], "output_interval_s": meta["output_interval"],
        "reference": f"rkc2 rtol {REF_TOL:g}, atol {REF_TOL / 10:g} at each ds; cross-checked "
                     "against euler at dt/2 (see the rows)",
        "acceptance_tip_error": ACCEPT_ERR,
        "wall_time_repeats": int(meta.get("repeat", 1)),
        "wall_time_repeat_below_s": REPEAT_BELOW_S,
    }
    for metric, (sp_m, ive) in cmp.items():
        tag = "" if metric == "err_tip" else "_max_over_outputs"
        for s in sp_m:
            if s["best"] is not None:
                attrs[f"speedup_wall_ds_{s['ds']:g}{tag}"] = s["speedup_wall"]
                attrs[f"speedup_rhs_ds_{s['ds']:g}{tag}"] = s["speedup_rhs"]
        for c in ive:
            if not math.isnan(c["ratio"]):
                attrs[f"rosw_over_rkc2_speed_ds_{c['ds']:g}_err_{c['level']:g}{tag}"] = c["ratio"]
    for g in spread_summary(rows):
        attrs[f"rosw_first_steps_within_ds_{g['ds']:g}_err_{g['level']:g}"] = (
            f"{g['within']} of {g['n']} ({g['setting']})")
    ds_ = xr.Dataset(cols, coords={"run": np.arange(n)}, attrs=attrs)
    write_atomic(ds_, out / "accuracy.nc")

    # plot: error vs wall time, one line per integrator and resolution
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.8), sharey=True)
    marks = ["o", "s", "^", "D"]
    for ax, (metric, what) in zip(axes, METRICS.items()):
        for i, ds in enumerate(sorted({r["ds"] for r in rows})):
            for name, tab, color in (("euler", "", "C3"), ("rkc2", "", "C0"),
                                     ("rosw", _default_tableau(), "C2"),
                                     ("rosw", TIGHT_TABLEAU, "C1"),
                                     ("rosw", FAST_TABLEAU, "C4")):
                rr = [r for r in rows if r["ds"] == ds and r["integrator"] == name
                      and r["tableau"] == tab
                      and not r["reference"] and r["status"] == "ok" and r[metric] > 0
                      and r["output_interval"] == meta["output_interval"]
                      and not _is_spread(r)]
                if not rr:
                    continue
                rr.sort(key=lambda r: r["wall_s"])
                ax.loglog([r["wall_s"] for r in rr], [r[metric] for r in rr],
                          marker=marks[i % 4], color=color, ls=":" if name == "euler" else "-",
                          label=f"{name}{' ' + tab if tab else ''}, ds = {ds:g} um")
        ax.axhline(ACCEPT_ERR, color="k", lw=0.8, ls="--", label="acceptance 1e-3 L")
        ax.axhline(ACCEPT_TIGHT, color="k", lw=0.8, ls="-.", label="1e-6 L")
        ax.set_xlabel("wall time (s)")
        ax.set_ylabel(f"{what} / rod length")
        ax.set_title(f"{scene.name}, t_end = {meta['t_end'] * 1e3:g} ms: {what}", fontsize=10)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "accuracy.png", dpi=120)
    plt.close(fig)

    lines = [
        f"# Work-precision report: {scene.name}",
        "",
        f"t_end = {meta['t_end']:g} s, outputs every {meta['output_interval']:g} s; reference "
        f"rkc2 rtol {REF_TOL:g} (atol = rtol/10) at each ds; tip error / rod length and "
        "axis-angle error at t_end, and the largest tip error / rod length over the outputs "
        "(every output time the run shares with the reference). All runs of the table ran "
        "one after the other in one process on a shared 2-core machine: compare ratios, not "
        f"absolute times. Wall times: the least of {meta.get('repeat', 1)} runs, one in each of "
        f"as many passes over the grid (a run over {REPEAT_BELOW_S:g} s once; the reference "
        "once; the first-step reruns back to back).",
        "",
        f"Code {code_version()}. Machine: {machine()} (the ratios depend on it too: see "
        "solver.version.machine).",
        "",
        "| ds (um) | M | integrator | rtol / dt | status | tip err / L | max tip err / L | "
        "angle err (deg) | wall (s) | RHS | steps | rejected | dt min (s) | dt max (s) | "
        "Jacobians / factorisations / solves | of which Jacobians + factorisations (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        setting = _how(r)
        if r["reference"]:
            setting += " (reference)"
        if _is_spread(r):
            setting += (f", first step {r['first_step']:.3g} s (rerun of the "
                        f"<= {r['spread_level']:g} L choice)")
        if r["output_interval"] != meta["output_interval"]:
            setting += (f", outputs every {r['output_interval']:g} s, "
                        + ("dense output" if r["dense_output"] else "outputs cut steps"))
        stat = r["status"] + (f" ({r['reason']})" if r["reason"] else "")
        lines.append(
            f"| {r['ds']:g} | {r['n_points']} | {r['integrator']} | {setting} | {stat} | "
            f"{r['err_tip']:.3g} | {r['err_tip_max']:.3g} | {r['err_angle']:.3g} | "
            f"{r['wall_s']:.2f} | {r['rhs_evals']} | "
            f"{r['steps']} | {r['rejected']} | {r['dt_min']:.3g} | {r['dt_max']:.3g} | "
            + (f"{r['jac_builds']} / {r['lu_factorizations']} / {r['linear_solves']} | "
               f"{r['linear_setup_s']:.2f} |" if r["integrator"] == "rosw" else "- | - |"))
    for metric, (sp_m, ive) in cmp.items():
        lines += _comparison_lines(METRICS[metric], metric, sp_m, ive)
    lines += _spread_lines(rows, sp, cmp["err_tip"][1])
    sims = meta["t_end"] * 1e3
    lines += ["", "## Cost per simulated ms", ""]
    for ds in sorted({r["ds"] for r in rows}):
        for r in rows:
            if r["ds"] == ds and r["status"] == "ok" and (
                    r["integrator"] == "euler" and r["dt"] == scene.time.dt
                    or (s_best_is(r, sp))):
                lines.append(f"- ds = {ds:g}, {r['integrator']} {_how(r)}: "
                             f"{r['rhs_evals'] / sims:.0f} RHS and "
                             f"{r['wall_s'] / sims:.3f} s wall per ms")
    lines += ["", "![work-precision](accuracy.png)", ""]
    (out / "accuracy.md").write_text("\n".join(lines))
    return sp


def _comparison_lines(what, metric, sp, ive):
    """The md sections 'speed-up against euler' (sp, from speedups) and 'rosw against rkc2'
    (ive, from implicit_vs_explicit) under one metric."""
    lines = ["", f"## Speed-up at {what} <= {ACCEPT_ERR:g} L (against euler at the scene's dt)",
             ""]
    for s in sp:
        if s["best"] is None:
            lines.append(f"- ds = {s['ds']:g}: no run reached the acceptance error")
            continue
        b, e = s["best"], s["euler"]
        lines.append(
            f"- ds = {s['ds']:g} um: {b['integrator']} {_how(b)} ({b[metric]:.2g} L, "
            f"{b['wall_s']:.2f} s, {b['rhs_evals']} RHS) vs euler dt {e['dt']:.3g} "
            f"({e[metric]:.2g} L, {e['wall_s']:.2f} s, {e['rhs_evals']} RHS): "
            f"**{s['speedup_wall']:.1f}x** in wall time, "
            f"{s['speedup_rhs']:.1f}x in RHS evaluations")
    lines += ["", f"## rosw against rkc2 at {what} (fastest run of each reaching the level)",
              ""]
    for c in ive:
        a, b = c["rosw"], c["rkc2"]
        if a is None or b is None:
            who = " and ".join(n for n, x in (("rosw", a), ("rkc2", b)) if x is None)
            lines.append(f"- ds = {c['ds']:g} um, <= {c['level']:g} L: no {who} run "
                         "reached this level")
            continue
        lines.append(
            f"- ds = {c['ds']:g} um, <= {c['level']:g} L: rosw {_how(a)} "
            f"({a[metric]:.2g} L, {a['wall_s']:.2f} s, {a['rhs_evals']} RHS, "
            f"{a['jac_builds']} Jacobians and {a['lu_factorizations']} factorisations in "
            f"{a['linear_setup_s']:.2f} s) vs rkc2 rtol "
            f"{b['rtol']:g} ({b[metric]:.2g} L, {b['wall_s']:.2f} s, {b['rhs_evals']} RHS): "
            f"**{c['ratio']:.2f}x** in wall time (> 1: rosw faster)")
    return lines


def _spread_lines(rows, sp, ive):
    """The md section on rosw's fastest runs from other first steps (``spread_summary``),
    with the ratios against euler (sp) and rkc2 (ive, at t_end) at their median wall time."""
    groups = spread_summary(rows)
    if not groups:
        return []
    lines = ["", "## rosw's fastest runs from other first steps (tip error at t_end)", "",
             "Each setting that decided a level above, run again from other first steps "
             "(time.dt): its steps and so its end error move with them, so one run is one "
             "draw. Ratios at the median wall time.", ""]
    for g in groups:
        eul = next((s["euler"] for s in sp if s["ds"] == g["ds"] and s["best"] is not None),
                   None)
        rk = next((c["rkc2"] for c in ive if c["ds"] == g["ds"] and c["level"] == g["level"]),
                  None)
        ratios = []
        if eul is not None:
            ratios.append(f"{eul['wall_s'] / g['wall_med']:.1f}x euler")
        if rk is not None:
            ratios.append(f"{rk['wall_s'] / g['wall_med']:.2f}x rkc2 rtol {rk['rtol']:g}")
        fs = g["first_steps"]
        lines.append(
            f"- ds = {g['ds']:g} um, <= {g['level']:g} L, rosw {g['setting']}: within the level "
            f"from **{g['within']} of {g['n']}** first steps ({fs[0]:.2g}-{fs[-1]:.2g} s); tip "
            f"error median {g['err_med']:.3g} L ({g['err_min']:.3g}-{g['err_max']:.3g}); wall "
            f"median {g['wall_med']:.3f} s ({g['wall_min']:.3f}-{g['wall_max']:.3f})"
            + (": " + ", ".join(ratios) if ratios else ""))
    return lines


def s_best_is(r, sp):
    return any(s["best"] is r for s in sp)
