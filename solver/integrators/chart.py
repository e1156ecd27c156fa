"""The rod's state in a local chart of (R^3 x SO(3))^M, for multi-stage integrators.

Within one step from the base state (X0, D0) a stage's state is the array
y (M, 6): y[k, :3] = X_k - X0_k (um) and y[k, 3:] = phi_k, the rotation vector
(rad) with D_k = exp([phi_k]) D0_k (every row of the triad rotated by R(phi_k),
Rodrigues). The ODE in the chart is

    d(X_k)/dt   = u_k,
    d(phi_k)/dt = J_l(phi_k)^{-1} w_k
                = w_k - 1/2 phi_k x w_k + c(|phi_k|) phi_k x (phi_k x w_k),
    c(th) = 1/th^2 - (1 + cos th) / (2 th sin th)  (-> 1/12 as th -> 0),

where J_l is the left Jacobian (the differential of the exponential map) of
SO(3): dD/dt = w x D exactly when phi follows this equation. This is the exact
inverse, not an approximation, so a method of order p in the chart is of order
p on the manifold, and every stage's triad is orthonormal to round-off (it is a
rotation matrix applied to an orthonormal triad).

With the motor on, point 0 has no degrees of freedom: its rates are zero here,
and ``rhs`` sets its triad to the motor triad at the stage time.
"""

import numpy as np
from numba import njit

from ..hydro import target_sum
from ..rhs import rhs
from ..rotations import rodrigues, rotate_triad


@njit(cache=True)
def jinv_apply(p0, p1, p2, w0, w1, w2, out, k):
    """out[k, 3:6] = J_l(phi)^{-1} w for phi = (p0, p1, p2)."""
    th2 = p0 * p0 + p1 * p1 + p2 * p2
    if th2 < 1e-2:
        # the series c = 1/12 + th^2/720 + th^4/30240 + th^6/1209600 + th^8/47900160 (from
        # cot x's): truncation < 3e-20 here, where the closed form below cancels two terms of
        # size 1/th^2 (round-off ~1e-16 / th^2 relative) and costs a cos and a sin per point
        c = 1.0 / 12.0 + th2 * (1.0 / 720.0 + th2 * (1.0 / 30240.0 + th2 * (
            1.0 / 1209600.0 + th2 / 47900160.0)))
    else:
        th = np.sqrt(th2)
        c = 1.0 / th2 - (1.0 + np.cos(th)) / (2.0 * th * np.sin(th))
    # a = phi x w, b = phi x a
    a0 = p1 * w2 - p2 * w1
    a1 = p2 * w0 - p0 * w2
    a2 = p0 * w1 - p1 * w0
    b0 = p1 * a2 - p2 * a1
    b1 = p2 * a0 - p0 * a2
    b2 = p0 * a1 - p1 * a0
    out[k, 3] = w0 - 0.5 * a0 + c * b0
    out[k, 4] = w1 - 0.5 * a1 + c * b1
    out[k, 5] = w2 - 0.5 * a2 + c * b2


@njit(cache=True)
def chart_state(X0, D0, y, Xs, Ds, R):
    """Xs, Ds <- the state of the chart point y (rows of Ds[k] = R(phi_k) D0[k])."""
    M = X0.shape[0]
    for k in range(M):
        for d in range(3):
            Xs[k, d] = X0[k, d] + y[k, d]
        rodrigues(y[k, 3], y[k, 4], y[k, 5], R)
        rotate_triad(D0[k], R, Ds[k])


@njit(cache=True)
def chart_rhs(X0, D0, y, t, motor, mat, ws, Xs, Ds, R, u, w, F):
    """F (M, 6) <- the chart ODE's right-hand side at y, time t; returns rhs's (strain, bend).

    u, w hold the physical velocities of the stage state afterwards (and ws its loads).
    """
    chart_state(X0, D0, y, Xs, Ds, R)
    worst, bend = rhs(Xs, Ds, t, motor, mat, ws, u, w)
    M = X0.shape[0]
    for k in range(M):
        F[k, 0] = u[k, 0]
        F[k, 1] = u[k, 1]
        F[k, 2] = u[k, 2]
        jinv_apply(y[k, 3], y[k, 4], y[k, 5], w[k, 0], w[k, 1], w[k, 2], F, k)
    if motor[0]:
        for d in range(6):
            F[0, d] = 0.0
    return worst, bend


@njit(cache=True)
def marker_rates(Ym, Xs, ws, eps, mu, uy):
    """uy <- flow at the markers Ym from the loads of the last rhs call (packed in ws[7])."""
    if Ym.shape[0] > 0:
        target_sum(Ym, ws[7], eps, mu, uy, uy, False)


@njit(cache=True)
def to_base(Q, r, v, first):
    """v <- T^T r over the free points, T = blockdiag(Q_k, Q_k) (Q_k turns point k's base
    triad into its current one): r (M, 6) in the current triads, v flat (6 (M - first)) in the
    base's, v[6 (k - first) + o + a] = (Q_k^T r_k[o:o+3])_a."""
    for k in range(first, r.shape[0]):
        base = 6 * (k - first)
        for blk in range(2):
            o = 3 * blk
            for a in range(3):
                v[base + o + a] = (Q[k, 0, a] * r[k, o] + Q[k, 1, a] * r[k, o + 1]
                                   + Q[k, 2, a] * r[k, o + 2])


@njit(cache=True)
def from_base(Q, v, out, first):
    """out (M, 6) <- T v, the inverse of ``to_base``: v flat in the base's triads, out in the
    current ones; the points before ``first`` (the tethered point) get 0."""
    for k in range(first):
        for d in range(6):
            out[k, d] = 0.0
    for k in range(first, out.shape[0]):
        base = 6 * (k - first)
        for blk in range(2):
            o = 3 * blk
            for a in range(3):
                out[k, o + a] = (Q[k, a, 0] * v[base + o] + Q[k, a, 1] * v[base + o + 1]
                                 + Q[k, a, 2] * v[base + o + 2])


def flat_free(M: int, motor_on: bool) -> np.ndarray:
    """Indices into y.ravel() of the free degrees of freedom (point 0 excluded when tethered)."""
    idx = np.arange(6 * M)
    return idx[6:] if motor_on else idx
