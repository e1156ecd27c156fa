"""The linear stability against the time domain on a full scene (`make hopf-check`).

For a scene (default the whirling scene, untilted): the Hopf point omega_HB; then at
factor x omega_HB (0.95 and 1.05) the steady state, its critical eigenvalue lambda, and a
time-domain run from the steady state displaced along the critical mode
(solver.bifurcation.perturb): the distance from the steady state in the motor's frame,

    d(t) = rms_k | R_z(-2 pi omega t) X_k(t) - X*_k |     (um),

is fitted by log d = log d0 + r t over about three e-foldings; r is compared with
Re lambda, and the drift of the mode's phase with zero (the lab precession
omega - |Im lambda| / (2 pi) as predicted). Writes
results/hopf-check.md (a table with the predicted and fitted rates, the run lengths and
the costs).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path


def check(scene, factors=(0.95, 1.05), amp=(1e-2, 1e-3), e_folds=3.0, integrator="rkc2",
          rtol=1e-3, guess=None) -> dict:
    from solver.bifurcation.hopf import growth_rate, hopf_point
    from solver.bifurcation.perturb import perturbed_run

    hp = hopf_point(scene, guess=guess)
    rows = []
    for fac in factors:
        f = fac * hp.omega_hb
        lam, ss = growth_rate(hp.steady.scene, "motor.frequency", f, hp.steady)
        # a decaying run starts larger (amp[0]) so that it ends above the integrator's error
        # (at 1e-3 um it fell to the rtol 1e-3 floor: -6.5 against -8.75 1/s)
        a = amp[0] if lam.real < 0 else amp[1]
        run = perturbed_run(ss, lam, a, e_folds / abs(lam.real), integrator, rtol)
        rate, d = run.fitted_rate(), run.distance
        rows.append({"factor": fac, "omega": f, "amp": a, "re": lam.real, "im": lam.imag, "rate": rate,
                     "rel": rate / lam.real - 1.0, "t_end": float(run.times[-1]),
                     "e_folds": float(math.log(d[-1] / d[0])), "drift_hz": run.phase_drift_hz(),
                     "precession": f - abs(lam.imag) / (2 * math.pi),
                     "wall": run.wall_time_s, "rhs": run.rhs_evals})
    return {"hp": hp, "rows": rows, "integrator": integrator, "rtol": rtol, "amp": amp}


def to_markdown(res: dict, scene_path: str) -> str:
    hp = res["hp"]
    lines = [
        "# Linear stability against the time domain", "",
        f"Scene `{scene_path}` (untilted). omega_HB = {hp.omega_hb:.3f} Hz ({hp.criticality}, "
        f"l1 = {hp.lyapunov:.3g}), {hp.wall_time_s:.1f} s. Runs: {res['integrator']} at rtol "
        f"{res['rtol']:g} from the steady state + amp x the critical mode (largest component "
        "amp um); distance from the steady state in the motor's frame sampled every 4 "
        "periods of Im lambda, log-linear fit (pipeline/reports/hopf_check.py).", "",
        "| omega / omega_HB | omega (Hz) | amp (um) | Re lambda (1/s) | fitted rate (1/s) | difference | "
        "run (s) | e-foldings | phase drift (Hz) | lab precession (Hz) | wall (s) | RHS |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        lines.append(
            f"| {r['factor']:g} | {r['omega']:.2f} | {r['amp']:g} | {r['re']:.4g} | {r['rate']:.4g} | "
            f"{100 * r['rel']:+.1f} % | {r['t_end']:.3f} | {r['e_folds']:+.2f} | "
            f"{r['drift_hz']:+.3f} | {r['precession']:.3f} | {r['wall']:.0f} | {r['rhs']} |")
    lines += ["", "A phase drift near 0 means that the mode turns at Im lambda in the motor's "
              "frame, i.e. the tilt precesses in the lab at the predicted frequency.", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    from solver.config import load_scene

    ap = argparse.ArgumentParser(prog="python -m pipeline.reports.hopf_check",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("scene", nargs="?", default="sweeps/scenes/whirling.toml")
    ap.add_argument("--guess", type=float, default=1450.0)
    ap.add_argument("--e-folds", type=float, default=3.0)
    ap.add_argument("--integrator", default="rkc2")
    ap.add_argument("--rtol", type=float, default=1e-3)
    ap.add_argument("--out", default="results/hopf-check.md")
    args = ap.parse_args(argv)
    scene = load_scene(args.scene, ["initial.tilt_curvature=0.0"])
    res = check(scene, e_folds=args.e_folds, integrator=args.integrator, rtol=args.rtol,
                guess=args.guess)
    text = to_markdown(res, args.scene)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".md.tmp")
    tmp.write_text(text)
    tmp.replace(out)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
