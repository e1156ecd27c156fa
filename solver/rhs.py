"""The right-hand side of the coupled rod-fluid system (paper eqs 16-18).

dX_k/dt = u(X_k), dD_k/dt = w(X_k) x D_k, where u, w are the regularized
flows of the point loads the rod applies to the fluid. With the motor on,
point 0 is tethered: it stays at its place, its triad is the motor triad at
time t, and the elastic force and torque acting at it are absorbed by the
tether, not applied to the fluid (docs/model.md, Motor: "Tether").
"""

import numpy as np
from numba import njit

from .elastic import bend_deviation, point_loads, strains
from .hydro import pair_sum, soa_buffer


@njit(cache=True, error_model="numpy")
def motor_triad(Dm0, theta, out):
    """out = rows of Dm0 rotated about +z by theta (rad)."""
    c = np.cos(theta)
    s = np.sin(theta)
    for i in range(3):
        x = Dm0[i, 0]
        y = Dm0[i, 1]
        out[i, 0] = c * x - s * y
        out[i, 1] = s * x + c * y
        out[i, 2] = Dm0[i, 2]


@njit(cache=True, error_model="numpy")
def rhs(X, D, t, motor, mat, ws, u, w):
    """Fill u, w (M, 3) for the state (X, D) at time t; returns (strain, bend) deviations.

    motor = (on, theta_c, t_c, omega, Dm0): the motor angle is
    theta_c + 2 pi omega (t - t_c) (one schedule entry per call).
    mat = (ds, eps, mu, a, b, Omega, gam0); ws = (Dh, kap, gam, Fh, Nh, fpt, npt, buf);
    buf (15, M) is the hydrodynamic scratch; after the call it holds the packed sources.
    With the motor on, D[0] is set to the motor triad at t.
    """
    on, th_c, t_c, om, Dm0 = motor
    ds, eps, mu, a, b, Omega, gam0 = mat
    Dh, kap, gam, Fh, Nh, fpt, npt, buf = ws
    if on:
        motor_triad(Dm0, th_c + 2.0 * np.pi * om * (t - t_c), D[0])
    strains(X, D, ds, Dh, kap, gam)
    worst = point_loads(X, Dh, kap, gam, a, b, Omega, gam0, Fh, Nh, fpt, npt)
    bend = bend_deviation(kap, Omega, ds)
    if on:
        for d in range(3):
            fpt[0, d] = 0.0
            npt[0, d] = 0.0
    pair_sum(X, fpt, npt, eps, mu, u, w, buf)
    if on:
        for d in range(3):
            u[0, d] = 0.0
            w[0, d] = 0.0
        w[0, 2] = 2.0 * np.pi * om
    return worst, bend


@njit(cache=True, error_model="numpy")
def all_finite(u, w):
    s = 0.0
    for k in range(u.shape[0]):
        for d in range(3):
            s += u[k, d] * 0.0 + w[k, d] * 0.0
    return s == 0.0


@njit(cache=True)
def divergence_code(finite, worst, bend, strain_bound, bend_bound):
    """Status of a state (integrators.base codes): 0 ok, 1 non-finite rates, 2 shear/stretch
    beyond strain_bound, 3 bend/twist beyond bend_bound (checked in that order)."""
    if not finite:
        return 1
    if worst > strain_bound:
        return 2
    if bend > bend_bound:
        return 3
    return 0


def workspace(M):
    """Scratch arrays for rhs: (Dh, kap, gam, Fh, Nh, fpt, npt, buf)."""
    return (
        np.empty((M - 1, 3, 3)), np.empty((M - 1, 3)), np.empty((M - 1, 3)),
        np.empty((M - 1, 3)), np.empty((M - 1, 3)), np.empty((M, 3)), np.empty((M, 3)),
        soa_buffer(M),
    )
