"""Discrete Kirchhoff rod: strains, constitutive laws and point loads (Numba).

Staggered discretisation of Olson, Lim & Cortez (2013) as spelled out in
docs/model.md, Rod: points X_k with triads D_k (k = 0..M-1, spacing ds in the
Lagrangian parameter), half points k+1/2 with D_{k+1/2} = sqrt(A_k) D_k where
A_k takes D_k to D_{k+1}.

Strains at half points, (i, j, k) cyclic:
    kappa_i = ((D^j_{k+1} - D^j_k)/ds) . D^k_{k+1/2}            [1/um]
    gamma_i = D^i_{k+1/2} . (X_{k+1} - X_k)/ds                   [-]
Constitutive laws (paper eqs 9-10), with intrinsic values taken from the
discrete reference configuration so that it is exactly stress free:
    N_i = a_i (kappa_i - Omega_i)     [g um^2/s^2]
    F_i = b_i (gamma_i - gamma0_i)    [g um/s^2]
Point loads applied to the fluid (force density times ds):
    f_k ds = F_{k+1/2} - F_{k-1/2}
    n_k ds = N_{k+1/2} - N_{k-1/2}
             + 1/2 [ (X_{k+1}-X_k) x F_{k+1/2} + (X_k-X_{k-1}) x F_{k-1/2} ]
with no k+1/2 term at the free end and no k-1/2 term at point 0.
Energy (paper eq 11): E = ds sum_h 1/2 [ sum_i a_i (kappa_i-Omega_i)^2 + b_i (gamma_i-gamma0_i)^2 ]
in g um^2/s^2.
"""

import numpy as np
from numba import njit

from .rotations import half_quaternion, quaternion_matrix, relative_quaternion, rotate_triad


@njit(cache=True, error_model="numpy")
def strains(X, D, ds, Dh, kap, gam):
    """Fill the half-point triads Dh (M-1,3,3), curvatures kap and shears gam (M-1, 3)."""
    M = X.shape[0]
    q = np.empty(4)
    qh = np.empty(4)
    R = np.empty((3, 3))
    inv = 1.0 / ds
    for k in range(M - 1):
        relative_quaternion(D[k], D[k + 1], q)
        half_quaternion(q, qh)
        quaternion_matrix(qh, R)
        rotate_triad(D[k], R, Dh[k])
        e0 = X[k + 1, 0] - X[k, 0]
        e1 = X[k + 1, 1] - X[k, 1]
        e2 = X[k + 1, 2] - X[k, 2]
        k1 = 0.0  # (D2' . D3), (D3' . D1), (D1' . D2) with (i, j, k) cyclic
        k2 = 0.0
        k3 = 0.0
        for d in range(3):
            k1 += (D[k + 1, 1, d] - D[k, 1, d]) * Dh[k, 2, d]
            k2 += (D[k + 1, 2, d] - D[k, 2, d]) * Dh[k, 0, d]
            k3 += (D[k + 1, 0, d] - D[k, 0, d]) * Dh[k, 1, d]
        kap[k, 0] = k1 * inv
        kap[k, 1] = k2 * inv
        kap[k, 2] = k3 * inv
        for i in range(3):
            gam[k, i] = (Dh[k, i, 0] * e0 + Dh[k, i, 1] * e1 + Dh[k, i, 2] * e2) * inv


@njit(cache=True, error_model="numpy")
def point_loads(X, Dh, kap, gam, a, b, Omega, gam0, Fh, Nh, fpt, npt):
    """Section forces Fh, moments Nh (M-1, 3) and the point force/torque (M, 3) on the fluid.

    a, b, Omega, gam0 are (M-1, 3) arrays of moduli and intrinsic strains per half point.
    Returns the largest strain deviation: max over half points of
    |gamma - gamma0| (dimensionless) and |kappa - Omega| ds (rad per segment).
    """
    M = X.shape[0]
    worst = 0.0
    for k in range(M - 1):
        for d in range(3):
            Fh[k, d] = 0.0
            Nh[k, d] = 0.0
        for i in range(3):
            dk = kap[k, i] - Omega[k, i]
            dg = gam[k, i] - gam0[k, i]
            Ni = a[k, i] * dk
            Fi = b[k, i] * dg
            for d in range(3):
                Nh[k, d] += Ni * Dh[k, i, d]
                Fh[k, d] += Fi * Dh[k, i, d]
            adg = abs(dg)
            if adg > worst:
                worst = adg
            if not adg <= 1e300:  # NaN or Inf
                worst = np.inf
    for k in range(M):
        for d in range(3):
            fpt[k, d] = 0.0
            npt[k, d] = 0.0
        if k < M - 1:
            e0 = X[k + 1, 0] - X[k, 0]
            e1 = X[k + 1, 1] - X[k, 1]
            e2 = X[k + 1, 2] - X[k, 2]
            for d in range(3):
                fpt[k, d] += Fh[k, d]
                npt[k, d] += Nh[k, d]
            npt[k, 0] += 0.5 * (e1 * Fh[k, 2] - e2 * Fh[k, 1])
            npt[k, 1] += 0.5 * (e2 * Fh[k, 0] - e0 * Fh[k, 2])
            npt[k, 2] += 0.5 * (e0 * Fh[k, 1] - e1 * Fh[k, 0])
        if k > 0:
            e0 = X[k, 0] - X[k - 1, 0]
            e1 = X[k, 1] - X[k - 1, 1]
            e2 = X[k, 2] - X[k - 1, 2]
            for d in range(3):
                fpt[k, d] -= Fh[k - 1, d]
                npt[k, d] -= Nh[k - 1, d]
            npt[k, 0] += 0.5 * (e1 * Fh[k - 1, 2] - e2 * Fh[k - 1, 1])
            npt[k, 1] += 0.5 * (e2 * Fh[k - 1, 0] - e0 * Fh[k - 1, 2])
            npt[k, 2] += 0.5 * (e0 * Fh[k - 1, 1] - e1 * Fh[k - 1, 0])
    return worst


@njit(cache=True, error_model="numpy")
def bend_deviation(kap, Omega, ds):
    """Largest |kappa - Omega| ds over half points and components (rad per segment)."""
    worst = 0.0
    for k in range(kap.shape[0]):
        for i in range(3):
            v = abs(kap[k, i] - Omega[k, i]) * ds
            if v > worst or not v <= 1e300:
                worst = v if v <= 1e300 else np.inf
    return worst


@njit(cache=True, error_model="numpy")
def energy(kap, gam, a, b, Omega, gam0, ds):
    """Elastic energy (paper eq 11), g um^2/s^2."""
    E = 0.0
    for k in range(kap.shape[0]):
        for i in range(3):
            dk = kap[k, i] - Omega[k, i]
            dg = gam[k, i] - gam0[k, i]
            E += a[k, i] * dk * dk + b[k, i] * dg * dg
    return 0.5 * ds * E


def strains_of(X, D, ds):
    """NumPy-facing wrapper: (Dh, kappa, gamma) of a configuration."""
    M = X.shape[0]
    Dh = np.empty((M - 1, 3, 3))
    kap = np.empty((M - 1, 3))
    gam = np.empty((M - 1, 3))
    strains(np.ascontiguousarray(X), np.ascontiguousarray(D), float(ds), Dh, kap, gam)
    return Dh, kap, gam
