"""The paper's scheme: forward Euler for X, exact rotation for the triads.

X_k <- X_k + h u_k,   D_k <- R(h w_k) D_k   (Rodrigues, angle |w| h about w),
with steps of at most ``time.dt`` spaced evenly between output and switch
times so that those are hit exactly. Stable only for h below ~2/|lambda_max|
of the right-hand side's Jacobian (issue 3; see solver.integrators.step_limit).
"""

import math

import numpy as np
from numba import njit

from ..hydro import target_sum
from ..rhs import all_finite, divergence_code, rhs
from ..rotations import rodrigues, rotate_triad
from .base import Integrator


@njit(cache=True)
def euler_steps(X, D, Y, t0, h, nsteps, motor, mat, ws, u, w, uy, bounds):
    """nsteps forward-Euler steps of size h from t0; returns (steps done, status, strain, bend)."""
    M = X.shape[0]
    on = motor[0]
    first = 1 if on else 0
    R = np.empty((3, 3))
    strain_bound, bend_bound = bounds
    worst = 0.0
    bend = 0.0
    eps = mat[1]
    mu = mat[2]
    buf = ws[7]
    for step in range(nsteps):
        t = t0 + step * h
        worst, bend = rhs(X, D, t, motor, mat, ws, u, w)
        code = divergence_code(all_finite(u, w), worst, bend, strain_bound, bend_bound)
        if code:
            return step, code, worst, bend
        if Y.shape[0] > 0:
            target_sum(Y, buf, eps, mu, uy, uy, False)  # sources packed by rhs
            for m in range(Y.shape[0]):
                for d in range(3):
                    Y[m, d] += h * uy[m, d]
        for k in range(first, M):
            for d in range(3):
                X[k, d] += h * u[k, d]
            rodrigues(h * w[k, 0], h * w[k, 1], h * w[k, 2], R)
            rotate_triad(D[k], R, D[k])
    return nsteps, 0, worst, bend


class Euler(Integrator):
    name = "euler"
    order = 1
    explicit = True
    adaptive = False
    summary = "forward Euler + exact triad rotation (the paper's scheme), time.dt"

    def advance(self, prob, t0, t1, stats):
        dt = prob.scene.time.dt
        n = max(1, math.ceil((t1 - t0) / dt * (1.0 - 1e-12)))
        h = (t1 - t0) / n
        done, status, _, _ = euler_steps(
            prob.X, prob.D, prob.Y, t0, h, n, prob.motor_args(t0), prob.mat, prob.ws,
            prob.u, prob.w, prob.uy, prob.bounds,
        )
        stats.add(done, done, 0, h, h)
        t = t0 + done * h if status else t1
        return t, status
