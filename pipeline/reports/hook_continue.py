"""The hook's buckled branch continued past where 256 flow steps per period stop resolving it
(issue 30): one orbit of results/hook-branch.nc re-solved with more steps (a_relax fixed),
then the branch followed up in a_relax from it (pipeline.studies.branch.run_branch, an orbit
start) until three orbits past a fold, the axis angle --angle-max, a_relax = --hi or
--max-orbits. A rerun with the same --out resumes (in the stored chart).

    python -m pipeline.reports.hook_continue [--orbit 40] [--steps 512] [--out FILE.nc]
        [--cube results/hook-branch.nc]
        [--hi 4e-4] [--angle-max 170] [--max-orbits 80]

Why: `make hook-branch` (256 steps) ends at 67.86 degrees, where the trivial multiplier
leaves 1 by more than TRIVIAL_MAX; whether the branch folds beyond needs a finer map.
`make hook-branch-512` runs it into results/hook-branch-512.nc (committed).

Measured (orbit 40, 512 steps, 5aacb08's code, 686 s on a quiet 2-core host: shooting 463 s,
Floquet 222 s): orbit 40 (a_relax = 1.65979e-4) re-solved at 512 steps has a largest axis
angle of 67.99 degrees (67.41 at 256) and |mu| 1.042 (1.056 at 256). Followed up in a_relax,
29 orbits to 100.65 degrees at a_relax = 2.4779e-4 (the end: angle 100): the branch grows
smoothly, every orbit unstable (largest non-trivial |mu| 1.042-1.186, rising), no fold; the
trivial multiplier stays within 0.004 of 1 (resolved). At the paper's a_relax = 2e-4 the
unstable buckled orbit has 84.0 degrees (84.4 at 2.010e-4).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np


def continue_branch(orbit: int = 40, steps: int = 512, out: str = "results/hook-branch-512.nc",
                    cube: str = "results/hook-branch.nc", max_orbits: int = 80,
                    hi: float = 4e-4, angle_max: float = 170.0, log=print):
    import xarray as xr

    from pipeline.studies.branch import run_branch
    from pipeline.studies.hook_bifurcation import BRANCH_RANGE, KEY
    from solver.bifurcation.continuation import orbit_start
    from solver.bifurcation.from_run import OrbitSeed
    from solver.bifurcation.orbits import FrameCache, fixed_parameter, scene_with, shoot_from
    from solver.config import scene_from_toml

    with xr.open_dataset(cube) as ds:
        if not 0 <= orbit < ds.sizes.get("orbit", 0):
            from pipeline.studies.hook_bifurcation import HookBifurcationError

            raise HookBifurcationError(f"--orbit {orbit}: {cube} has {ds.sizes.get('orbit', 0)} "
                                       "orbits")
        X, D = ds["X"].values[orbit], ds["D"].values[orbit]
        T, p = float(ds["period"].values[orbit]), float(ds["value"].values[orbit])
        base = scene_from_toml(ds.attrs["config_toml"])  # the cube's own scene
    sc = scene_with(base, KEY, p)
    frames = FrameCache(sc, KEY, steps)
    mf = frames.own()
    n6 = 6 * mf.n
    t0 = time.perf_counter()
    # the stored orbit as Newton's start, a_relax fixed: the same orbit at the finer map
    z, info, traj = shoot_from(frames, np.concatenate([np.zeros(n6), [T, p]]), (X, D),
                               fixed_parameter(n6), p, steps=steps, tol=1e-9, log=log)
    log(f"orbit {orbit} at {steps} steps: T = {z[-2]:.8g} s, residual {info.residuals[-1]:.2g}, "
        f"{time.perf_counter() - t0:.0f} s")
    seed = OrbitSeed(scene=sc, mf=mf, ref=(X, D), z=z, info=info, traj=traj, T_return=T,
                     d_return=0.0, d_max=float("nan"), t_run=0.0,
                     source=f"{cube} orbit {orbit} at {steps} steps")
    start = orbit_start(seed, direction=1.0, param=KEY)
    # hi beyond BRANCH_RANGE: the 512-step branch reached 2.48e-4 (the old end) unfolded
    return run_branch(sc, KEY, lo=BRANCH_RANGE[0], hi=hi, out=out, start=start,
                      steps=steps, max_orbits=max_orbits, stop_after_fold=3, floquet_every=2,
                      angle_range=(0.0, angle_max), resume=True, log=log)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pipeline.reports.hook_continue",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--orbit", type=int, default=40, help="orbit index in the cube")
    ap.add_argument("--steps", type=int, default=512, help="flow steps per period")
    ap.add_argument("--out", default="results/hook-branch-512.nc", help="branch cube")
    ap.add_argument("--cube", default="results/hook-branch.nc",
                    help="the 256-step branch cube the orbit is taken from")
    ap.add_argument("--max-orbits", type=int, default=80, help="orbits at most")
    ap.add_argument("--hi", type=float, default=4e-4, help="a_relax's upper end (g um^3/s^2)")
    ap.add_argument("--angle-max", type=float, default=170.0,
                    help="end at this largest axis angle (degrees)")
    a = ap.parse_args(argv)
    if not (a.steps > 0 and a.max_orbits > 0 and a.hi > 0 and 0 < a.angle_max <= 180):
        ap.error("--steps, --max-orbits and --hi must be positive, --angle-max in (0, 180]")
    from pathlib import Path

    if not Path(a.cube).is_file():
        ap.error(f"--cube {a.cube}: no such file")
    from solver.config import ConfigError

    try:
        _, br = continue_branch(a.orbit, a.steps, a.out, cube=a.cube, max_orbits=a.max_orbits,
                                hi=a.hi, angle_max=a.angle_max,
                                log=lambda s: print(s, flush=True))
    except ConfigError as exc:  # a bad orbit index, a branch that cannot start
        ap.error(str(exc))
    print(f"end: {br.end_reason}; folds: {[f.value for f in br.folds]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
