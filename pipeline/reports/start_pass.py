"""The steady-state start over every committed Hopf grid point (issue 29 item 6): which
start of solver.bifurcation.steady's "auto" chain converged, and whether the Hopf point
from the scene as shipped (its initial tilt restored) is the committed one.

For each point of sweeps/*-hopf.toml (the grids behind results/*-hopf.nc):

- the steady state at the point's guess (where the Hopf search starts), "auto" start: the
  start that converged (untilted at first try, else the ramp or the run fallback), its
  Newton iterations and CPU seconds;
- the same from the tilted helix of the scene file (whirling.toml and table1.toml: c = 0.1
  1/um; the sweeps set 0), the CLI's default before the "auto" start: whether it converges;
- with --hopf, the Hopf point of the tilted scene (the CLI's path: hopf_point, "auto"),
  against the committed omega_hb (relative difference; the search's tolerance is 1e-5).

    python -m pipeline.reports.start_pass [--hopf] [--only NAME,...] [--every K]

prints one line per point and a summary (points, first-try successes, fallbacks by
start, failures, CPU seconds). --every K takes every K-th point of each grid (a subset).

Measured (--hopf, all 37 points of the 7 grids, one core, 450 s wall, 349 s CPU of which
229 s the Hopf points): "auto" converged at every point, 32 from the untilted helix at
first try and 5 by the ramp fallback (r0 = 0.2 um at L_f = 4.5 (twice: radius-a and
radius-length share it), 5.5 and 6.5 um, and r0 = 0.14 at 6.5 um: pseudo-time from the
untilted helix still converging slowly at 60 iterations; the ramp took 274-352
iterations, 5.6-16.8 s); the run fallback was never needed. The tilted helix (the former
default) failed at 13 of 37. The Hopf point from the tilted scene agreed with the
committed omega_hb at all 37 (largest relative difference 1.6e-7; tolerance 1e-5).
"""

from __future__ import annotations

import argparse
import math
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _grids(only):
    files = sorted((ROOT / "sweeps").glob("*-hopf.toml"))
    return [f for f in files if not only or f.stem in only]


def _committed(stem: str):
    """The committed omega_hb values in grid order (dims in the sweep's axes order)."""
    import xarray as xr

    path = ROOT / "results" / f"{stem}.nc"
    if not path.exists():
        return None
    with xr.open_dataset(path) as ds:
        return ds.omega_hb.values.reshape(-1).copy()


def _steady(scene, freq, start):
    from solver.bifurcation.frame import with_value
    from solver.bifurcation.steady import SteadyStateError, steady_state

    t = time.process_time()
    try:
        ss = steady_state(with_value(scene, "motor.frequency", freq), start,
                          keep_jacobian=False)
        return ss.start, ss.iterations, time.process_time() - t
    except SteadyStateError as err:
        return f"FAILED ({err})", err.iterations, time.process_time() - t


def _hopf(scene, guess, rtol):
    from solver.bifurcation.hopf import HopfError, hopf_point
    from solver.bifurcation.steady import SteadyStateError

    t = time.process_time()
    try:
        return hopf_point(scene, guess=guess, rtol=rtol).omega_hb, time.process_time() - t
    except (HopfError, SteadyStateError) as err:
        return f"FAILED ({err})", time.process_time() - t


def run(only=(), with_hopf=False, every=1) -> Counter:
    from pipeline.sweeps.spec import load_sweep
    from solver.bifurcation.frame import with_value
    from solver.config import load_scene

    tally: Counter = Counter()
    for f in _grids(only):
        sw = load_sweep(f)
        shipped = load_scene(sw.scene_path, [])
        tilt = shipped.initial.tilt_curvature
        ref = _committed(f.stem)
        for i, p in enumerate(sw.points()):
            if i % every:
                continue
            sc = sw.scene_for(p)
            g = sw.guess_for(p)
            line = [f"{f.stem:20s} {p}", f"guess {g:.5g} Hz"]
            start, its, cpu = _steady(sc, g, "auto")
            tally[start if not start.startswith("FAILED") else "auto failed"] += 1
            tally["cpu"] += cpu
            line.append(f"auto: {start} {its} it {cpu:.2f} s")
            if tilt != sc.initial.tilt_curvature:  # the old default: the tilted helix
                start, its, cpu = _steady(with_value(sc, "initial.tilt_curvature", tilt), g,
                                          "helix")
                tally["tilted helix ok" if start == "helix" else "tilted helix failed"] += 1
                tally["cpu"] += cpu
                line.append(f"tilted helix (c={tilt:g}): {start} {its} it {cpu:.2f} s")
            if with_hopf:
                hb, cpu = _hopf(with_value(sc, "initial.tilt_curvature", tilt), g, sw.hopf.rtol)
                tally["cpu"] += cpu
                tally["hopf_cpu"] += cpu
                if isinstance(hb, str):
                    tally["hopf failed"] += 1
                    line.append(f"hopf (c={tilt:g}): {hb}")
                else:
                    rel = abs(hb / ref[i] - 1.0) if ref is not None and math.isfinite(ref[i]) \
                        else math.nan
                    tally["hopf ok"] += 1
                    tally["hopf max rel"] = max(tally["hopf max rel"], rel)
                    line.append(f"hopf (c={tilt:g}): {hb:.6g} Hz, committed rel {rel:.1e}, "
                                f"{cpu:.1f} s")
            print("; ".join(line), flush=True)
    return tally


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hopf", action="store_true", help="also the Hopf point of each point")
    ap.add_argument("--only", default="", help="comma-separated sweep names (default: all)")
    ap.add_argument("--every", type=int, default=1, help="every K-th point of each grid")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    tally = run(tuple(s for s in a.only.split(",") if s), a.hopf, max(1, a.every))
    print(f"summary: {dict(tally)}; wall {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
