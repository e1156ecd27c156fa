"""The linear stability against the time domain on a full scene (`make hopf-check`).

For a scene (default the whirling scene, untilted): the Hopf point omega_HB; then at
factor x omega_HB (0.95 and 1.05) the steady state, its critical eigenvalue lambda and
eigenvector q, and a time-domain run (an adaptive integrator at a tight tolerance) from the
steady state displaced by amp q. The distance from the steady state in the motor's frame,

    d(t) = rms_k | R_z(-2 pi omega t) X_k(t) - X*_k |     (um)

sampled every 4 motor-frame periods 2 pi/|Im lambda| (so the mode's rotation drops out),
is fitted by log d = log d0 + r t over the run; r is compared with Re lambda. The phase
of the projection p^H y on the left eigenvector turns at Im lambda in the motor's frame;
its measured drift gives the lab precession omega - |Im lambda| / (2 pi). Writes
results/hopf-check.md (a table with the predicted and fitted rates, the run lengths and
the costs).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from pathlib import Path

import numpy as np


def _motor_frame_run(scene, hp, factor: float, amp: float, e_folds: float, integrator: str,
                     rtol: float):
    """(lambda, times, distances, projections, omega, wall_s, rhs) of one run."""
    from solver.bifurcation.frame import MotorFrame, chart_difference, from_lab
    from solver.bifurcation.hopf import growth_rate
    from solver.bifurcation.spectrum import left_vector, nearest
    from solver.integrators import REGISTRY, Stats
    from solver.run import Problem

    f = factor * hp.omega_hb
    lam, ss = growth_rate(hp.steady.scene, "motor.frequency", f, hp.steady)
    t_end = e_folds / abs(lam.real)
    sc = dataclasses.replace(ss.scene, time=dataclasses.replace(
        ss.scene.time, integrator=integrator, rtol=rtol, atol=rtol * 1e-4, t_end=t_end))
    mf = MotorFrame(sc)
    _, vs = nearest(ss.jacobian, lam, k=1)
    q = vs[:, 0] / np.abs(vs[:, 0]).max()
    p = left_vector(ss.jacobian, lam)
    prob = Problem(sc)
    prob.X[:], prob.D[:] = mf.displace(ss.X, ss.D, amp * q.real)
    prob.sync(0.0)
    period = 2 * math.pi / abs(lam.imag)
    ts = period * np.arange(0, int(t_end / period) + 1, 4)
    dist, proj = [], []
    st = Stats()
    t0 = time.perf_counter()
    for i, t in enumerate(ts):
        if i:
            _, code = REGISTRY[integrator].advance(prob, ts[i - 1], t, st)
            if code:
                raise RuntimeError(f"the run diverged at t = {t:.4g} s")
        Xm, Dm = from_lab(prob.X, prob.D, t, f)
        dist.append(np.sqrt(np.mean(np.sum((Xm - ss.X) ** 2, axis=1))))
        proj.append(p @ chart_difference(Xm, Dm, ss.X, ss.D)[mf.off:].reshape(-1))
    return lam, ts, np.array(dist), np.array(proj), f, time.perf_counter() - t0, st.rhs_evals


def check(scene, factors=(0.95, 1.05), amp=1e-3, e_folds=3.0, integrator="rkc2",
          rtol=1e-3, guess=None) -> dict:
    from solver.bifurcation.hopf import hopf_point

    hp = hopf_point(scene, guess=guess)
    rows = []
    for fac in factors:
        lam, ts, d, proj, f, wall, rhs = _motor_frame_run(scene, hp, fac, amp, e_folds,
                                                          integrator, rtol)
        rate = float(np.polyfit(ts[1:], np.log(d[1:]), 1)[0])
        drift = float(np.polyfit(ts, np.unwrap(np.angle(proj)), 1)[0])
        # the phase is sampled every 4 periods of Im lambda: it should stand still
        rows.append({"factor": fac, "omega": f, "re": lam.real, "im": lam.imag, "rate": rate,
                     "rel": rate / lam.real - 1.0, "t_end": float(ts[-1]),
                     "e_folds": float(math.log(d[-1] / d[0])), "drift_hz": drift / (2 * math.pi),
                     "precession": f - abs(lam.imag) / (2 * math.pi), "wall": wall, "rhs": rhs})
    return {"hp": hp, "rows": rows, "integrator": integrator, "rtol": rtol, "amp": amp}


def to_markdown(res: dict, scene_path: str) -> str:
    hp = res["hp"]
    lines = [
        "# Linear stability against the time domain", "",
        f"Scene `{scene_path}` (untilted). omega_HB = {hp.omega_hb:.3f} Hz ({hp.criticality}, "
        f"l1 = {hp.lyapunov:.3g}), {hp.wall_time_s:.1f} s. Runs: {res['integrator']} at rtol "
        f"{res['rtol']:g} from the steady state + {res['amp']:g} um x the critical mode (max "
        "component); distance from the steady state in the motor's frame sampled every 4 "
        "periods of Im lambda, log-linear fit (pipeline/reports/hopf_check.py).", "",
        "| omega / omega_HB | omega (Hz) | Re lambda (1/s) | fitted rate (1/s) | difference | "
        "run (s) | e-foldings | phase drift (Hz) | lab precession (Hz) | wall (s) | RHS |",
        "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        lines.append(
            f"| {r['factor']:g} | {r['omega']:.2f} | {r['re']:.4g} | {r['rate']:.4g} | "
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
