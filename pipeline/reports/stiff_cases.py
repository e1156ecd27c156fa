"""Stiff and extreme cases (issue 3): `whirl stiff-cases`, `make stiff-cases`.

Each case modifies the Table I scene and runs it with the paper's scheme at
its default dt (3e-8 s), with rkc2 and with rosw (its three tableaus); the table gives the estimated
|lambda|max and forward-Euler limit, then per run: status (with the reason
and time of a divergence), steps, RHS evaluations, smallest and largest dt and
wall time. A diverging run ends as a labelled `diverged` run (the driver stops
at the first non-finite velocity or strain beyond the scene's limits).
"""

from __future__ import annotations

import time
from dataclasses import replace

CASES = [
    ("Table I", {}),
    ("b3 x 100", {"moduli": {"b3": 200.0}}),
    ("a x 10", {"moduli": {"a": 0.5}}),
    ("eps = 2 ds", {"fluid": {"eps_over_ds": 2.0}}),
    ("ds halved", {"rod": {"ds": 0.015625}}),
    ("omega = 5000 Hz", {"motor": {"frequency": 5000.0}}),
    ("filament x 2", {"rod": {"filament_length": 9.0}}),
]


def case_scene(scene, changes):
    from solver.config import scene_from_dict

    d = scene.to_dict()
    for sec, kv in changes.items():
        d.setdefault(sec, {}).update(kv)
        if sec == "fluid" and "eps_over_ds" in kv:
            d["fluid"].pop("eps", None)
        if sec == "motor" and "frequency" in kv:
            d["motor"].pop("schedule", None)
    return scene_from_dict(d, name=scene.name)


def stability_table(scene, t_end=2e-3, rtol=0.03, log=print):
    from pipeline.reports.accuracy import (
        FAST_TABLEAU,
        TIGHT_TABLEAU,
        _default_tableau,
        _warm_up,
        setting_label,
    )
    from solver.integrators.step_limit import estimate
    from solver.run import simulate

    _warm_up(scene)  # no run's wall time includes compiling the kernels
    rows = []
    for label, changes in CASES:
        sc = case_scene(scene, changes)
        sc = replace(sc, time=replace(sc.time, t_end=t_end, output_interval=t_end / 4))
        est = estimate(sc)
        # rosw with its three tableaus (time.tableau): ros34pw3 is A-stable, not L-stable
        for name, tab in (("euler", ""), ("rkc2", ""), ("rosw", _default_tableau()),
                          ("rosw", TIGHT_TABLEAU), ("rosw", FAST_TABLEAU)):
            tkw = {"tableau": tab} if tab else {}
            run_sc = replace(sc, time=replace(sc.time, integrator=name, rtol=rtol, atol=rtol / 10,
                                              **tkw))
            t0 = time.perf_counter()
            r = simulate(run_sc)
            wall = time.perf_counter() - t0
            st = r.stats
            row = dict(case=label, M=sc.n_points, rho=est.rho, dt_euler=est.dt_euler,
                       integrator=name, setting=setting_label(name, rtol, sc.time.dt, tab),
                       status=r.status, reason=r.reason, t_stop=r.t_stop, steps=st.steps,
                       rhs=st.rhs_evals, rejected=st.rejected,
                       dt_min=st.dt_min if st.steps else float("nan"),
                       dt_max=st.dt_max if st.steps else float("nan"), wall=wall)
            rows.append(row)
            log(f"{label:16s} {name:6s} {tab:8s}: {r.status} {r.reason} steps {st.steps} RHS "
                f"{st.rhs_evals} wall {wall:.1f} s")
    return rows


def to_markdown(rows, scene, t_end, rtol):
    lines = [
        f"# Stiff and extreme cases ({scene.name}, t_end = {t_end:g} s)",
        "",
        f"Each case changes one thing in the {scene.name} scene; euler runs at the scene's dt, "
        f"rkc2 and rosw (ros34pw2, and ros34pw3 and ros35pr with time.tableau) at rtol {rtol:g} "
        "(atol = rtol/10). |lambda|max and the forward-Euler limit are the "
        "Arnoldi estimate at t = 0 (solver.integrators.step_limit). Wall times from one run on a shared "
        "2-core machine.",
        "",
        "| case | M | abs(lambda)max (1/s) | Euler dt limit (s) | integrator | status | steps "
        "| RHS | rejected | dt min (s) | dt max (s) | wall (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        stat = r["status"] + (f": {r['reason']}" if r["reason"] else "")
        lines.append(
            f"| {r['case']} | {r['M']} | {r['rho']:.3g} | {r['dt_euler']:.3g} | "
            f"{r['integrator']} ({r['setting']}) | {stat} | {r['steps']} | {r['rhs']} | "
            f"{r['rejected']} | {r['dt_min']:.3g} | {r['dt_max']:.3g} | {r['wall']:.2f} |")
    return "\n".join(lines) + "\n"
