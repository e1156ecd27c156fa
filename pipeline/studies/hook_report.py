"""The hook-buckling section of results/REPRODUCTION.md (paper Figs. 6-8).

``section()`` reads the study cubes results/hook-*.nc and results/fig6.nc (whatever
exists) and returns markdown: the paper's findings beside ours, the compute time of
each study, and the explanation of the disagreement (with the resolution check).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

DS = 0.03125
# Resolution / bend-bound check (measured 2026-12-13, rkc2 rtol 0.05, CCW 570 Hz, a_load 11e-4,
# 35-40 ms; script in the issue-6 report). Kept as data: it is an input of the explanation.
RESOLUTION_CHECK = [
    # (case, ds, hook length um, a_relax, eps um, bend_bound, status, max angle deg, max chord-chord angle in hook deg)  # noqa: E501
    ("same physical hook, ds", 0.0625, 0.1875, 5e-5, 0.3125, 3.0, "ok", 5.06, 124.5),
    ("same physical hook, ds/2", 0.03125, 0.1875, 5e-5, 0.3125, 3.0, "ok", 19.83, 112.3),
    ("paper hook 3 ds, ds", 0.03125, 0.09375, 5e-6, 0.15625, 3.0, "ok", 14.36, 125.4),
    (
        "paper hook at ds/2 (6 segments)",
        0.015625,
        0.09375,
        5e-6,
        0.15625,
        3.0,
        "diverged (shear strain) at 20.5 ms",
        2.94,
        105.1,
    ),
    (
        "ds = 0.0625, default bound",
        0.0625,
        0.1875,
        5e-5,
        0.3125,
        1.0,
        "diverged at 4.6 ms",
        2.46,
        math.nan,
    ),
    (
        "ds = 0.03125, default bound",
        0.03125,
        0.1875,
        5e-5,
        0.15625,
        1.0,
        "diverged at 1.7 ms",
        2.58,
        math.nan,
    ),
    ("paper hook 3 ds, a_relax 5e-5", 0.03125, 0.09375, 5e-5, 0.15625, 1.0, "ok", 1.43, 1.8),
    (
        "paper hook 3 ds, a_relax 2e-5",
        0.03125,
        0.09375,
        2e-5,
        0.15625,
        1.0,
        "diverged at 4.9 ms",
        2.16,
        math.nan,
    ),
]
# Integrator check of the hook-length study (measured 2026-12-15, issue 11; /tmp scripts of that
# session: one `simulate` per entry at sweeps/hook-length.toml's points). Kept as data: it is why
# the hook studies run rosw. (L_h/ds, setting, status, max angle deg); the study's own setting
# (rosw rtol 3e-5) is read from its cube at CHECK_POINTS (``_integrator_check``)
INTEGRATOR_CHECK = [
    (8, "rkc2 rtol 0.03", "ok", 2.45), (8, "rkc2 rtol 1e-4", "ok", 2.46),
    (9, "rkc2 rtol 0.03", "ok", 8.99), (9, "rkc2 rtol 1e-4", "ok", 17.02),
    (9, "rkc2 rtol 1e-6", "ok", 16.63), (9, "rkc2 rtol 1e-6, dt_max 2e-6 s", "ok", 13.74),
    (9, "rkc2 rtol 1e-6, dt_max 1e-6 s", "ok", 13.74), (9, "rosw rtol 1e-6", "ok", 13.73),
    (10, "rkc2 rtol 0.03", "ok", 7.65), (10, "rkc2 rtol 1e-4", "ok", 5.94),
    (11, "rkc2 rtol 0.03", "diverged (fold) at 19.9 ms", 3.66), (11, "rkc2 rtol 1e-4", "ok", 9.15),
]
CHECK_POINTS = (9, 10, 11)  # L_h / ds of the cube's rows in the integrator check
CONVERGED_9DS = 13.74  # degree: the 9 ds peak with rkc2 at dt_max 2e-6 and 1e-6 s (above)
TWIST_MOMENT = 4.9e-3  # g um^2/s^2, relaxed 3 ds hook at 570 Hz (measured, full resolution)


def _open(results: Path, name: str):
    from pipeline.sweeps.query import load_if_exists

    return load_if_exists(results / f"{name}.nc")


def _cost(ds) -> str:
    if ds is None:
        return "not run"
    w = float(
        ds.attrs.get("hook_study_total_wall_time_s", ds.attrs.get("runs_wall_time_s", math.nan))
    )
    n = int(ds["bk_max_angle"].size) if "bk_max_angle" in ds else 0
    return f"{n} runs, {w:.0f} s of run time"


def _rng(x) -> str:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return f"{x.min():.2f}-{x.max():.2f}" if x.size else "n/a"


def _late(d) -> str:
    """The maximum after the motor's spin-up wobble (t >= 5 ms) and its fit, when stored."""
    if "fit_m_relax_late" not in d:
        return ""
    m, lo, hi = (float(d[k]) for k in ("fit_m_relax_late", "fit_m_relax_lo_late",
                                       "fit_m_relax_hi_late"))
    return (f"; after the spin-up (t >= 5 ms): max {_rng(d.bk_max_angle_late)} deg, "
            f"m = {m:.3f} [{lo:.3f}, {hi:.3f}]")


def _integration(d, attrs=False) -> str:
    """The integrator and tolerance a study ran with, read from its stored configuration."""
    from solver.config import scene_from_toml

    text = d.attrs["config_toml"] if attrs else str(d.config_toml.values.ravel()[0])
    tm = scene_from_toml(text).time
    return tm.integrator if tm.integrator == "euler" else f"{tm.integrator} rtol {tm.rtol:g}"


def _length_summary(d) -> str:
    """The hook-length study in words, from its cube: onset (first max angle above 2 degree),
    the angles beyond it, and the runs that folded past the bend bound."""
    n = [round(float(x) / DS) for x in d.L_h.values]
    m = [float(x) for x in d.bk_max_angle.values]
    ok = [str(x) == "ok" for x in d.status.values]
    on = next((i for i in range(len(n)) if m[i] > 2.0), None)
    if on is None:
        return f"no buckling up to {n[-1]} ds"
    txt = f"no buckling up to {n[on - 1]} ds, onset at {n[on]} ds ({m[on]:.1f} degree)" if on else (
        f"buckling from {n[0]} ds")
    later = [i for i in range(on + 1, len(n)) if ok[i]]
    if later:
        txt += (f", {min(m[i] for i in later):.0f}-{max(m[i] for i in later):.0f} degree at "
                + ", ".join(str(n[i]) for i in later) + " ds")
    folded = [n[i] for i in range(len(n)) if not ok[i]]
    if folded:
        txt += ", and a fold beyond the bend bound at " + ", ".join(map(str, folded)) + " ds"
    return txt


def _integrator_check(hl):
    """(INTEGRATOR_CHECK with the hook-length cube's own runs after each point's measured
    entries, {L_h / ds: the cube's row}): its setting, status and max angle at CHECK_POINTS."""
    cube = {}
    if hl is not None:
        setting = _integration(hl)
        n = [round(float(x) / DS) for x in hl.L_h.values]
        for p in CHECK_POINTS:
            if p in n:
                i = n.index(p)
                cube[p] = (p, setting, str(hl.status.values[i]), float(hl.bk_max_angle.values[i]))
    rows = sorted(list(INTEGRATOR_CHECK) + list(cube.values()), key=lambda c: c[0])  # stable
    return rows, cube


def section(results: str | Path = "results") -> str:
    results = Path(results)
    L = ["## Hook buckling (paper section III.B, Figs. 6-8)", ""]
    runs = []
    for label, name in (("Fig. 6", "fig6"), ("7a", "hook-bending-load"), ("7b", "hook-bending-relax"),
                        ("7c", "hook-bending-grid"), ("8a", "hook-twist"), ("8b", "hook-length")):
        d = _open(results, name)
        if d is not None:
            runs.append(f"{label}: {_integration(d, attrs=name == 'fig6')}")
    L.append(
        "Full resolution (ds = 0.03125 um, eps = 5 ds, 148 points at L_h = 3 ds), integrated with "
        + "; ".join(runs)
        + " (the sweep files give the measurements behind each choice; integrator check below), "
        "CCW 570 Hz, hook relaxed 0-30 ms and loaded 30-60 ms (Fig. 6: CW loaded 0-60 ms first). "
        "Buckling angle = angle between z and the principal direction of the helical axis "
        "(moving average over one pitch); returned = mean angle over the last 5 ms below 1 degree "
        "and the run reached 60 ms. Targets: `make fig6`, `make hook-bending`, `make hook-twist`, "
        "`make hook-length`; any point reruns with `whirl rerun results/<study>.nc --where ...`."
    )
    L.append("")
    L.append("| study | paper | this model | compute |")
    L.append("|---|---|---|---|")
    f6 = _open(results, "fig6")
    if f6 is not None:
        t, a = f6.time.values, f6.axis_angle.values
        rel = (t >= 0.06) & (t <= 0.09)
        cw = t < 0.06
        L.append(
            f"| Fig. 6 (CW 0-60 ms, CCW relaxed 60-90, loaded 90-120) | buckles in the relaxed phase, "
            f"angle back to ~0 when loaded | max {a[cw].max():.2f} deg under CW, {a[rel].max():.2f} deg in "
            f"the relaxed phase, {a[t > 0.09].max():.2f} deg loaded | 1 run, "
            f"{float(f6.attrs.get('wall_time_s', math.nan)):.0f} s |"
        )
    d = _open(results, "hook-bending-load")
    if d is not None:
        L.append(
            f"| 7a: a_load 6e-4..12e-4, a_relax 2e-4 | max angle independent of a_load; small a_load "
            f"does not return within 1 deg | max angle {_rng(d.bk_max_angle)} deg; returned "
            f"{int((d.bk_returned.values == 1).sum())}/{d.bk_returned.size} | {_cost(d)} |"
        )
    d = _open(results, "hook-bending-relax")
    if d is not None and "fit_m_relax" in d:
        m, lo, hi = (float(d[k]) for k in ("fit_m_relax", "fit_m_relax_lo", "fit_m_relax_hi"))
        L.append(
            f"| 7b: a_relax 1e-4..8e-4, a_load 11e-4 | max angle ~ 1/a_relax (m ~ -1), up to ~25 deg | "
            f"max angle {_rng(d.bk_max_angle)} deg; m = {m:.3f} [{lo:.3f}, {hi:.3f}] (95 %)"
            + _late(d)
            + f" | {_cost(d)} |"
        )
    d = _open(results, "hook-bending-grid")
    if d is not None and "a_load_threshold" in d:
        th = "; ".join(
            f"{ar * 1e4:g}e-4: {t * 1e4:.3g}e-4 ({s})"
            if math.isfinite(t)
            else f"{ar * 1e4:g}e-4: none"
            for ar, t, s in zip(
                d.hook_a_relaxed.values,
                d.a_load_threshold.values,
                d.a_load_threshold_status.values,
                strict=False,
            )
        )
        L.append(
            f"| 7c: (a_relax, a_load) grid | threshold a_load independent of a_relax | max angle "
            f"{_rng(d.bk_max_angle)} deg; threshold per a_relax: {th} | {_cost(d)} |"
        )
    d = _open(results, "hook-twist")
    if d is not None:
        L.append(
            f"| 8a: hook a3 0.1..1 x a3 | no dependence | max angle {_rng(d.bk_max_angle)} deg | {_cost(d)} |"
        )
    d = _open(results, "hook-length")
    if d is not None:
        per = ", ".join(
            f"{round(float(Lh) / DS)}: {float(m):.1f}{'*' if str(s) != 'ok' else ''}"
            for Lh, m, s in zip(d.L_h.values, d.bk_max_angle.values, d.status.values, strict=False)
        )
        L.append(
            f"| 8b: L_h 2..13 ds | 18-25 deg for 3-6 ds (largest at 5), ~0 at 2 ds, towards 0 for 7-13 ds "
            f"| max angle by L_h/ds: {per} (* diverged: hook fold beyond limits.bend_bound) | {_cost(d)} |"
        )
    hl = _open(results, "hook-length")
    L.append("")
    L.append("### Why the model does not reproduce the paper's angles")
    L.append("")
    L.append(
        "At the paper's moduli the relaxed 3 ds hook does not buckle in this model: every run of Figs. 7-8 "
        "peaks at the 1.2 degree wobble of the motor's spin-up (in the first 2 ms, the same for every a_relax, a_load and hook a3) and settles near 0.8 degree. The mechanism "  # noqa: E501
        "that does act is torsional (Greenhill) buckling of the hook: the relaxed hook carries a twisting "
        f"moment of ~{TWIST_MOMENT:g} g um^2/s^2 at 570 Hz, and a rod of bending modulus a_h and length L_h "
        "buckles under a moment above ~2 pi a_h / L_h. At a_h = 2e-4 that is 0.013 for 3 ds, and the "
        f"critical length 2 pi a_h / M = {2 * math.pi * 2e-4 / TWIST_MOMENT:.3f} um = "
        f"{2 * math.pi * 2e-4 / TWIST_MOMENT / DS:.1f} ds. The hook-length study agrees: "
        + (_length_summary(hl) if hl is not None else "(not run)")
        + ". The model's "
        "trend with L_h is therefore the opposite of the paper's (Fig. 8b: large at 3-6 ds, small for longer "
        "hooks), and the a_relax (7b) and twist-modulus (8a) studies sit below the threshold, where neither "
        "matters. For the paper's 18-25 degree at 3 ds the hook would need a moment ~3x larger or a bending "
        "modulus ~3x smaller than here; the paper gives no number that allows telling which (units or "
        "definitions of a_h, a larger motor torque in its model, or an ingredient it does not describe)."
    )
    L.append("")
    L.append(
        "**Resolution check and `limits.bend_bound`.** Below the threshold (a_relax <= 2e-5 at 3 ds, or "
        "a_relax = 5e-5 with a 6-segment hook) the hook folds at the grid scale: neighbouring chords turn "
        "by 60-125 degree and the triads leave the centreline (shear angles 35-90 degree), and the run "
        "stops at the 1 rad per segment bend bound within 2-5 ms. Raising the bound lets the runs go on, "
        "but what they give does not converge with ds:"
    )
    L.append("")
    L.append(
        "| case | ds (um) | L_h (um) | a_relax | eps (um) | bend_bound | status | max angle (deg) | max chord turn in hook (deg) |"  # noqa: E501
    )
    L.append("|---|---|---|---|---|---|---|---|---|")
    for c in RESOLUTION_CHECK:
        L.append(
            f"| {c[0]} | {c[1]} | {c[2]} | {c[3]:g} | {c[4]} | {c[5]} | {c[6]} | {c[7]:.2f} | "
            f"{'' if not math.isfinite(c[8]) else f'{c[8]:.0f}'} |"
        )
    L.append("")
    L.append(
        "The same physical hook gives 5.1 degree at ds and 19.8 degree at ds/2 (eps held fixed), and the "
        "paper's 3 ds hook at a_relax = 5e-6 gives 14.4 degree at ds (reached only after the switch to the loaded state at 30 ms) but 2.9 degree (then a shear "  # noqa: E501
        "divergence) at ds/2. A folded hook of 3-6 segments is not resolved, so raising `bend_bound` "
        "for hook studies is not justified; the studies keep the default 1 rad, and runs that fold are "
        "reported as diverged."
    )
    L.append("")
    L.append(
        "**Integrator check (hook length).** From 9 ds the hook buckles, and there rkc2's error "
        "control fails: with free steps its result depends on the tolerance and is wrong at every one "
        "(at 9 ds, over the first 10 ms at rtol 1e-8, 183 steps of ~55 us that its estimate accepts "
        "put the axis angle at 2.2991 degree, against 2.3631 / 2.3632 degree for forward Euler at dt "
        "3e-8 / 1.5e-8 s and 2.3631 for rkc2 with dt_max 2e-6 s). With dt_max 2e-6 or 1e-6 s rkc2 "
        "converges, and rosw agrees with it, so the hook studies (and Fig. 6) run rosw at rtol 3e-5. "
        "Single runs at the study's points:"
    )
    L.append("")
    L.append("| L_h | integrator | status | max angle (deg) |")
    L.append("|---|---|---|---|")
    rows, cube = _integrator_check(hl)
    for c in rows:
        L.append(f"| {c[0]} ds | {c[1]} | {c[2]} | {c[3]:.2f} |")
    L.append("")
    peak = cube.get(9)
    L.append(
        (f"{peak[1]} is within {100 * abs(1 - peak[3] / CONVERGED_9DS):.1f} % of the "
         f"converged 9 ds peak ({peak[3]:.2f} against {CONVERGED_9DS:.2f} degree); "
         if peak is not None else "")
        + "at 8 ds and below every setting agrees to 0.01 degree. The rkc2 cubes of Figs. 7, 8a and 6 "
        "(rtol 0.03) agreed with the rosw re-runs to 0.01 degree: the failure shows where the hook buckles."
    )
    from pipeline.studies.hook_bifurcation import reproduction_lines  # issue 30: the diagram

    L.extend(reproduction_lines(results))
    return "\n".join(L) + "\n"


if __name__ == "__main__":  # pragma: no cover
    print(section())
