"""The CF curves' fold pairs rechecked where the fold orbit is stored.

The fold pair (the mean of the fold and trivial Floquet multipliers, a Jordan pair at +1 for
the exact map) of each CF point was computed when the curves ran, in a chart about the
bracket's middle orbit, with the Floquet products' old difference step FD_REL x (rms y +
1e-3): about 1e-10 there (y ~ 0), and its round-off gave trivial multipliers of up to 3283.
Each segment store (results/cf-<study>/<segment>.nc) keeps the fold orbit of its last point;
here its multipliers are recomputed with the fixed step (solver.bifurcation.orbits.floquet,
FD_REL x max(rms y, FLOQUET_SCALE)) at the curve's steps per period, and written, beside the
stored values, to results/cf-pair-recheck.json, which REPRODUCTION's CF table reads. The
stores are `make cf-curves`'s resume state and not committed: on a fresh clone the curves
run first.

    python -m pipeline.reports.cf_pair_recheck [--results results] [--out FILE]

Measured (code 13f4de9+, 2 cores): at r0 = 0.07 on radius-a-0.005 the stored pair 14.0
(trivial 27.2) comes back as 0.9995 (trivial 1.0020, fold 0.9970), 47 s.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

OUT = Path("results/cf-pair-recheck.json")
STORES = ("base", "down", "up")


def fold_pair(mu, itr: int) -> tuple[float, float, float]:
    """(trivial, fold, their mean) of a fold orbit's multipliers: the fold multiplier is the
    non-trivial one nearest +1 (not the largest: next to a fold of cycles the others lie
    well inside the unit circle, and the pair is the two at +1)."""
    mu = np.asarray(mu, dtype=complex)
    others = [m for k, m in enumerate(mu) if k != itr]
    if not 0 <= itr < len(mu) or not others:
        return math.nan, math.nan, math.nan
    fold = min(others, key=lambda m: abs(m - 1.0))
    triv = mu[itr]
    return float(triv.real), float(fold.real), float(0.5 * (triv.real + fold.real))


def _stored_pair(cube, pname: str, p: float) -> float:
    k = np.flatnonzero(np.isclose(cube[pname].values, p, rtol=1e-9, atol=0.0))
    return float(cube["pair_mean"].values[k[0]]) if k.size else math.nan


def recheck(results: str | Path = "results", log=None, curves=None) -> list[dict]:
    """One entry per stored segment end of every CF curve with a cube (module doc);
    curves: {study: CurveSpec} (default pipeline.studies.cf_curve.CURVES)."""
    from pipeline.studies.cf_curve import CURVES, _read_store
    from pipeline.sweeps.query import load_if_exists
    from pipeline.sweeps.spec import alias
    from solver.bifurcation.frame import value_of, with_value
    from solver.bifurcation.orbits import MotorFlow, floquet
    from solver.config import scene_from_toml

    say = log or (lambda s: None)
    out = []
    for study, spec in (CURVES if curves is None else curves).items():
        cube = load_if_exists(spec.out(results))
        if cube is None:
            continue
        base = scene_from_toml(cube.attrs["config_toml"])  # the curve's scene at p0
        for seg in STORES:
            rows, seeds, made_by = _read_store(spec.store(seg, results), spec, seg)
            if not rows:
                continue
            # the base store carries the fold to p0 along other keys: its last point is p0
            p = float(value_of(base, spec.key)) if seg == "base" else float(rows[-1]["p"])
            fo = seeds[1]  # the fold orbit (fold_curve.relocate: outer, fold, outer)
            t0 = time.perf_counter()
            mf = MotorFlow(with_value(base, spec.key, p), "motor.frequency", fo.omega,
                           steps=spec.steps)
            mu, itr, _ = floquet(mf, (fo.X, fo.D), np.zeros(6 * mf.n), fo.T, spec.steps)
            triv, fold, pair = fold_pair(mu, itr)
            e = {"study": study, "segment": seg, "key": spec.key, "p": p,
                 "pair_mean_stored": _stored_pair(cube, alias(spec.key), p),
                 "trivial": triv, "fold": fold, "pair_mean": pair,
                 "steps_per_period": spec.steps, "store_code_version": made_by,
                 "wall_s": time.perf_counter() - t0}
            out.append(e)
            say(f"{study} {seg} at {alias(spec.key)} = {p:g}: pair {e['pair_mean_stored']:.4g} "
                f"stored -> {pair:.4f} (trivial {triv:.4f}, fold {fold:.4f}), "
                f"{e['wall_s']:.0f} s")
    return out


def main(argv=None) -> int:
    import socket
    from datetime import datetime, timezone

    from pipeline.sweeps.store import write_json_atomic
    from solver.config import ConfigError
    from solver.version import code_version

    ap = argparse.ArgumentParser(prog="python -m pipeline.reports.cf_pair_recheck",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", default="results", help="folder of the CF cubes and stores")
    ap.add_argument("--out", default=None, help=f"JSON (default {OUT.name} in --results)")
    args = ap.parse_args(argv)
    out = Path(args.out) if args.out else Path(args.results) / OUT.name
    try:
        if not Path(args.results).is_dir():
            raise ConfigError(f"--results: {args.results} is not a folder")
        if not out.parent.is_dir():
            raise ConfigError(f"--out: {out.parent} is not a folder")
        t0 = time.perf_counter()
        entries = recheck(args.results, log=lambda s: print(s, flush=True))
        if not entries:
            raise ConfigError(f"{args.results}: no CF curve cube with a segment store "
                              "(results/cf-<study>/<segment>.nc)")
        write_json_atomic({"code_version": code_version(), "host": socket.gethostname(),
                           "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                           "entries": entries, "wall_time_s": time.perf_counter() - t0}, out)
    except ConfigError as exc:
        print(f"cf_pair_recheck: error: {exc}", file=sys.stderr)
        return 2
    print(f"{out}: {len(entries)} fold pairs rechecked")
    return 0


if __name__ == "__main__":
    sys.exit(main())
