"""Why the hook's threshold has no ds/4 value with eps held (issue 30's resolution check):
the conditioning of the regularized-Stokeslet force mobility against eps / ds.

    python -m pipeline.reports.mobility_condition [--points 120] [--ratios 2.5,5,10]

On a straight line of M points ds apart, the 3M x 3M matrix A with u = A f (solver.hydro.
pair_sum, forces only) is built column by column; its symmetric part's eigenvalues give
lambda_min / lambda_max. Holding eps at 0.15625 um while ds halves twice takes eps / ds
from 5 to 20; already at 10 the short modes (wavelength a few ds, the ones a rod's bending
stiffness ~ 1/ds^4 drives hardest) move at ~1e-15 of the long ones: at double precision
their velocities are round-off, so the steady-state Newton cannot control them.

Measured (this host, M = 120): lambda_min / lambda_max = 9.4e-5 at eps / ds = 2.5, 3.2e-8 at
5 (the project's resolution), 4.6e-15 at 10 (ds/2 of the 0.0625 um check, where the
steady-state Newton stalled at 0.09-0.2 um/s); all eigenvalues positive.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def condition(ratio: float, points: int = 120) -> float:
    """lambda_min / lambda_max of the symmetric force mobility of a straight line, eps = ratio ds."""
    from solver.hydro import pair_sum, soa_buffer

    X = np.zeros((points, 3))
    X[:, 2] = np.arange(points)  # ds = 1 um: the ratio is what matters
    A = np.empty((3 * points, 3 * points))
    buf = soa_buffer(points)
    zeros = np.zeros((points, 3))
    for j in range(3 * points):
        f = np.zeros((points, 3))
        f.flat[j] = 1.0
        u, w = np.zeros((points, 3)), np.zeros((points, 3))
        pair_sum(X, f, zeros, float(ratio), 1e-6, u, w, buf)
        A[:, j] = u.ravel()
    ev = np.linalg.eigvalsh(0.5 * (A + A.T))
    return float(ev[0] / ev[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pipeline.reports.mobility_condition",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--points", type=int, default=120, help="points on the line (>= 8)")
    ap.add_argument("--ratios", default="2.5,5,10", help="eps / ds values, comma-separated")
    a = ap.parse_args(argv)
    try:
        ratios = [float(r) for r in a.ratios.split(",")]
    except ValueError:
        ap.error(f"--ratios {a.ratios!r}: numbers separated by commas")
    if a.points < 8 or min(ratios) <= 0:
        ap.error("--points must be >= 8 and every ratio > 0")
    for r in ratios:
        print(f"eps/ds = {r:g}: lambda_min / lambda_max = {condition(r, a.points):.3g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
