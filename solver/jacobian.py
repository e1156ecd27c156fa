"""The dense Jacobian of the chart rates, built by locality (Numba).

The chart of solver.integrators.chart: around a base state (X, D), the state
y (M, 6) has y[k, :3] = X_k - X0_k (um) and y[k, 3:] = phi_k (rad), with
D_k = R(phi_k) D0_k, and the rates are F_k(y) = (u_k, J_l(phi_k)^{-1} w_k).
At y = 0, over the free degrees of freedom (point 0 excluded when the motor
tethers it; ordering of chart.flat_free, per point [x, y, z, phi0, phi1, phi2]):

    J = dF/dy = [ du/dX   du/dphi              ]
                [ dw/dX   dw/dphi + 1/2 [w]x   ]    (blocks 3x3 per point pair),

the 1/2 [w_k]x on the rotation diagonal blocks being the derivative of
J_l^{-1}(phi) w = w - 1/2 phi x w + O(phi^2) at phi = 0. Units: du/dX and
dw/dphi in 1/s, du/dphi in um/(s rad), dw/dX in rad/(s um).

Locality. The flow is u_i = sum_j K(X_i - X_j) L_j, with L_j = (f_j, n_j) the
point loads and K the regularized Stokeslet/rotlet/dipole 6x6 block of
solver.hydro. Moving point k or turning triad k changes the half-point strains
k-1/2, k+1/2 only, hence the loads of points k-1, k, k+1 only, so

    dF_i/dY_k = sum_{j=k-1}^{k+1} K(X_i - X_j) dL_j/dY_k
                + [Y_k a position]  (delta_ik sum_j dK(X_i - X_j)/dy L_j - dK(X_i - X_k)/dy L_k).

Cost: one right-hand side (the base loads and w), 12 M local load windows of at
most five points, and one pass over all (target, source) pairs that forms the
6x6 block K_ij, applies it to the 18 load-change columns that involve source j
and adds the three analytic kernel gradients dK/dy_d L_j: O(M^2) work with a
constant of a few dozen right-hand sides (``make bench``; test_jacobian reports it).

Choices (and why):
- the local load derivatives dL_j/dY_k by central differences on the window
  (``H_X``, ``H_PHI``): the loads are linear in the positions through the strains
  and quadratic through the lever arms, so the central difference in a position
  is exact to round-off whatever the step; in a rotation the truncation error is
  O(h^2) = 1e-10 relative at h = 1e-5 rad, round-off ~1e-11 relative (the
  strains are O(1) combinations of unit vectors divided by ds);
- the kernel gradient analytically (exact, and cheaper than two more kernel
  evaluations per direction): with r2 = |y|^2, R2 = r2 + eps^2 and the scalar
  factors h1 = (r2 + 2 eps^2) R^-3, g = R^-3, q = (r2 + 5/2 eps^2) R^-5,
  d1 = (10 eps^4 - 7 eps^2 r2 - 2 r2^2) R^-7 / 4, d2 = 3/4 (2 r2 + 7 eps^2) R^-7,
  u = c [h1 f + g (f.y) y + q n x y], w = c [q f x y + d1 n + d2 (n.y) y], and
  d/dy_d of each factor F(r2) is 2 y_d F'(r2).

Public API
----------
chart_jacobian(X, D, t, motor, mat, ws, J)
    J (6n, 6n) <- dF/dy at y = 0 around (X, D) at time t (arguments as solver.rhs.rhs).
motor_frame_jacobian(X, D, t, motor, mat, ws, J, omega_hz)
    the same for the motor-frame residual G = (u - Omega x X, J_l^{-1}(phi) (w - Omega)),
    Omega = 2 pi omega_hz e_z: J minus [Omega]x on the position diagonal blocks and
    minus 1/2 [Omega]x on the rotation diagonal blocks (so 1/2 [w - Omega]x there).
n_free(M, motor_on) -> int: the number of free points n.
"""

import numpy as np
from numba import njit

from .rhs import rhs
from .rotations import (
    half_quaternion,
    quaternion_matrix,
    relative_quaternion,
    rodrigues,
    rotate_triad,
)

H_X = 1e-4  # um: position step of the local load differences (exact: loads are quadratic in X)
H_PHI = 1e-5  # rad: rotation step of the local load differences


def n_free(M: int, motor_on: bool) -> int:
    """Free points: M - 1 with the motor on (point 0 tethered), else M."""
    return M - 1 if motor_on else M


@njit(cache=True, error_model="numpy", inline="always")
def _half_triad(Da, Db, q, qh, Rm, Dh):
    """Dh <- D_{h+1/2} = sqrt(A) Da with A Da = Db (as elastic.strains)."""
    relative_quaternion(Da, Db, q)
    half_quaternion(q, qh)
    quaternion_matrix(qh, Rm)
    rotate_triad(Da, Rm, Dh)


@njit(cache=True, error_model="numpy", inline="always")
def _half_loads(Xa, Xb, Da, Db, Dh, h, ds, a, b, Omega, gam0, F, N, with_moment):
    """F, N <- section force and moment at half point h between (Xa, Da) and (Xb, Db).

    Dh is the half-point triad; with_moment False leaves N alone (a position change
    leaves the curvatures as they are). The arithmetic of elastic.strains/point_loads.
    """
    inv = 1.0 / ds
    if with_moment:
        k1 = 0.0
        k2 = 0.0
        k3 = 0.0
        for d in range(3):
            k1 += (Db[1, d] - Da[1, d]) * Dh[2, d]
            k2 += (Db[2, d] - Da[2, d]) * Dh[0, d]
            k3 += (Db[0, d] - Da[0, d]) * Dh[1, d]
        kv = (k1 * inv, k2 * inv, k3 * inv)
        for d in range(3):
            N[d] = 0.0
        for i in range(3):
            Ni = a[h, i] * (kv[i] - Omega[h, i])
            for d in range(3):
                N[d] += Ni * Dh[i, d]
    for d in range(3):
        F[d] = 0.0
    for i in range(3):
        gi = (Dh[i, 0] * (Xb[0] - Xa[0]) + Dh[i, 1] * (Xb[1] - Xa[1])
              + Dh[i, 2] * (Xb[2] - Xa[2])) * inv
        Fi = b[h, i] * (gi - gam0[h, i])
        for d in range(3):
            F[d] += Fi * Dh[i, d]


@njit(cache=True, error_model="numpy", inline="always")
def _perturbed_loads(X, D, Dhb, Fh, Nh, k, dof, hstep, mat, Xk, Dk, Fl, Nl, q, qh, Rm, Dh, out):
    """out (3, 6) <- loads (f, n) at points k-1, k, k+1 with degree dof of point k moved.

    dof 0-2: X_k += hstep e_dof (um); 3-5: D_k <- R(hstep e_{dof-3}) D_k (rad). Only the
    half points k-1/2 and k+1/2 are recomputed; Dhb, Fh, Nh hold the base half-point
    triads and sections. Rows for points outside the rod are zero.
    """
    ds, eps, mu, a, b, Omega, gam0 = mat
    M = X.shape[0]
    rot = dof >= 3
    for d in range(3):
        Xk[d] = X[k, d]
    if rot:
        rodrigues(hstep if dof == 3 else 0.0, hstep if dof == 4 else 0.0,
                  hstep if dof == 5 else 0.0, Rm)
        rotate_triad(D[k], Rm, Dk)
    else:
        Xk[dof] += hstep
    # Fl[0..3], Nl[0..3]: sections at half points k-2, k-1, k, k+1 (zero where absent)
    for p in range(4):
        hp = k - 2 + p
        for d in range(3):
            Fl[p, d] = 0.0
            Nl[p, d] = 0.0
        if hp < 0 or hp > M - 2:
            continue
        for d in range(3):
            Fl[p, d] = Fh[hp, d]
            Nl[p, d] = Nh[hp, d]
        if p == 1:
            if rot:
                _half_triad(D[k - 1], Dk, q, qh, Rm, Dh)
                _half_loads(X[k - 1], Xk, D[k - 1], Dk, Dh, hp, ds, a, b, Omega, gam0,
                            Fl[p], Nl[p], True)
            else:
                _half_loads(X[k - 1], Xk, D[k - 1], D[k], Dhb[hp], hp, ds, a, b, Omega, gam0,
                            Fl[p], Nl[p], False)
        elif p == 2:
            if rot:
                _half_triad(Dk, D[k + 1], q, qh, Rm, Dh)
                _half_loads(Xk, X[k + 1], Dk, D[k + 1], Dh, hp, ds, a, b, Omega, gam0,
                            Fl[p], Nl[p], True)
            else:
                _half_loads(Xk, X[k + 1], D[k], D[k + 1], Dhb[hp], hp, ds, a, b, Omega, gam0,
                            Fl[p], Nl[p], False)
    for jj in range(3):
        j = k - 1 + jj
        for d in range(6):
            out[jj, d] = 0.0
        if j < 0 or j > M - 1:
            continue
        # f_j = F_{j+1/2} - F_{j-1/2}; n_j = N_{j+1/2} - N_{j-1/2} + lever arms (elastic.py)
        fa = Fl[jj + 1]
        fb = Fl[jj]
        for d in range(3):
            out[jj, d] = fa[d] - fb[d]
            out[jj, 3 + d] = Nl[jj + 1, d] - Nl[jj, d]
        xj0 = Xk[0] if j == k else X[j, 0]
        xj1 = Xk[1] if j == k else X[j, 1]
        xj2 = Xk[2] if j == k else X[j, 2]
        if j < M - 1:
            xn0 = Xk[0] if j + 1 == k else X[j + 1, 0]
            xn1 = Xk[1] if j + 1 == k else X[j + 1, 1]
            xn2 = Xk[2] if j + 1 == k else X[j + 1, 2]
            e0 = xn0 - xj0
            e1 = xn1 - xj1
            e2 = xn2 - xj2
            out[jj, 3] += 0.5 * (e1 * fa[2] - e2 * fa[1])
            out[jj, 4] += 0.5 * (e2 * fa[0] - e0 * fa[2])
            out[jj, 5] += 0.5 * (e0 * fa[1] - e1 * fa[0])
        if j > 0:
            xp0 = Xk[0] if j - 1 == k else X[j - 1, 0]
            xp1 = Xk[1] if j - 1 == k else X[j - 1, 1]
            xp2 = Xk[2] if j - 1 == k else X[j - 1, 2]
            e0 = xj0 - xp0
            e1 = xj1 - xp1
            e2 = xj2 - xp2
            out[jj, 3] += 0.5 * (e1 * fb[2] - e2 * fb[1])
            out[jj, 4] += 0.5 * (e2 * fb[0] - e0 * fb[2])
            out[jj, 5] += 0.5 * (e0 * fb[1] - e1 * fb[0])


@njit(cache=True, error_model="numpy")
def load_derivatives(X, D, Dhb, Fh, Nh, mat, off, B, h_x=H_X, h_phi=H_PHI):
    """B (3, 6, 6, M) <- B[m, c, t, k] = d L_{k-1+m}[t] / d Y_{k, c}.

    L_j[t] = (f_j, n_j)[t] (g um/s^2, g um^2/s^2), Y_{k, c} the chart degree c of point
    k (um or rad), m = 0, 1, 2 for the points k-1, k, k+1 whose loads it changes; by
    central differences of the two recomputed half points (module doc). Dhb, Fh, Nh are
    the base half-point triads and sections. off = 1 with the motor on: point 0 has no
    degrees of freedom and its loads go to the tether, so neither is differentiated (zero).
    """
    M = X.shape[0]
    Xk = np.empty(3)
    Dk = np.empty((3, 3))
    Fl = np.empty((4, 3))
    Nl = np.empty((4, 3))
    q = np.empty(4)
    qh = np.empty(4)
    Rm = np.empty((3, 3))
    Dh = np.empty((3, 3))
    lp = np.empty((3, 6))
    lm = np.empty((3, 6))
    B[:] = 0.0
    for k in range(off, M):
        for c in range(6):
            h = h_x if c < 3 else h_phi
            _perturbed_loads(X, D, Dhb, Fh, Nh, k, c, h, mat, Xk, Dk, Fl, Nl, q, qh, Rm, Dh, lp)
            _perturbed_loads(X, D, Dhb, Fh, Nh, k, c, -h, mat, Xk, Dk, Fl, Nl, q, qh, Rm, Dh, lm)
            inv = 0.5 / h
            for m in range(3):
                j = k - 1 + m
                if j < off or j > M - 1:
                    continue
                for t in range(6):
                    B[m, c, t, k] = (lp[m, t] - lm[m, t]) * inv


@njit(cache=True, fastmath=True, error_model="numpy")
def _factors(X, i, off, e2, e4, Y, S):
    """Y (3, M) <- X_i - X_j; S (10, M) <- the kernel's scalar factors and their r2-derivatives.

    S rows: h1, g, q, d1, d2, h1', g', q', d1', d2' (module doc), for sources j >= off.
    """
    M = X.shape[0]
    for j in range(off, M):
        y0 = X[i, 0] - X[j, 0]
        y1 = X[i, 1] - X[j, 1]
        y2 = X[i, 2] - X[j, 2]
        Y[0, j] = y0
        Y[1, j] = y1
        Y[2, j] = y2
        r2 = y0 * y0 + y1 * y1 + y2 * y2
        iR2 = 1.0 / (r2 + e2)
        g = np.sqrt(iR2) * iR2
        iR5 = g * iR2
        iR7 = iR5 * iR2
        iR9 = iR7 * iR2
        p4 = 10.0 * e4 - 7.0 * e2 * r2 - 2.0 * r2 * r2
        S[0, j] = (r2 + 2.0 * e2) * g
        S[1, j] = g
        S[2, j] = (r2 + 2.5 * e2) * iR5
        S[3, j] = 0.25 * p4 * iR7
        S[4, j] = 0.75 * (2.0 * r2 + 7.0 * e2) * iR7
        S[5, j] = g - 1.5 * (r2 + 2.0 * e2) * iR5
        S[6, j] = -1.5 * iR5
        S[7, j] = iR5 - 2.5 * (r2 + 2.5 * e2) * iR7
        S[8, j] = 0.25 * (-7.0 * e2 - 4.0 * r2) * iR7 - 0.875 * p4 * iR9
        S[9, j] = 1.5 * iR7 - 2.625 * (2.0 * r2 + 7.0 * e2) * iR9


@njit(cache=True, fastmath=True, error_model="numpy")
def _load_change_terms(Y, S, B, m, c, k0, k1, A):
    """A[:, c, k] += K(X_i - X_j) B[m, c, :, k], j = k - 1 + m, for k in [k0, k1).

    A (6, 6, M): rows (u, w) of target i for the column (k, c). A branch-free loop over k
    that LLVM vectorises (the sources' factors are read at the shifted index j).
    """
    s = m - 1
    Bmc = B[m, c]
    for k in range(k0, k1):
        j = k + s
        y0 = Y[0, j]
        y1 = Y[1, j]
        y2 = Y[2, j]
        h1 = S[0, j]
        g = S[1, j]
        q = S[2, j]
        d1 = S[3, j]
        d2 = S[4, j]
        f0 = Bmc[0, k]
        f1 = Bmc[1, k]
        f2 = Bmc[2, k]
        n0 = Bmc[3, k]
        n1 = Bmc[4, k]
        n2 = Bmc[5, k]
        fy = (f0 * y0 + f1 * y1 + f2 * y2) * g
        ny = (n0 * y0 + n1 * y1 + n2 * y2) * d2
        A[0, c, k] += h1 * f0 + fy * y0 + q * (n1 * y2 - n2 * y1)
        A[1, c, k] += h1 * f1 + fy * y1 + q * (n2 * y0 - n0 * y2)
        A[2, c, k] += h1 * f2 + fy * y2 + q * (n0 * y1 - n1 * y0)
        A[3, c, k] += q * (f1 * y2 - f2 * y1) + d1 * n0 + ny * y0
        A[4, c, k] += q * (f2 * y0 - f0 * y2) + d1 * n1 + ny * y1
        A[5, c, k] += q * (f0 * y1 - f1 * y0) + d1 * n2 + ny * y2


@njit(cache=True, fastmath=True, error_model="numpy")
def _gradient_terms(Y, S, fpt, npt, off, A, gacc):
    """A[:, d, j] -= dK(X_i - X_j)/dy_d L_j and gacc[:, d] += the same, summed over j.

    The target-position column (i, d) gets gacc, the source columns (j, d) the negative.
    At j = i (y = 0) the two cancel, as they must (the self term does not move).
    """
    M = Y.shape[1]
    for r in range(6):
        for d in range(3):
            gacc[r, d] = 0.0
    for j in range(off, M):
        y0 = Y[0, j]
        y1 = Y[1, j]
        y2 = Y[2, j]
        g = S[1, j]
        q = S[2, j]
        d2 = S[4, j]
        f0 = fpt[j, 0]
        f1 = fpt[j, 1]
        f2 = fpt[j, 2]
        n0 = npt[j, 0]
        n1 = npt[j, 1]
        n2 = npt[j, 2]
        fy = f0 * y0 + f1 * y1 + f2 * y2
        ny = n0 * y0 + n1 * y1 + n2 * y2
        h1p = S[5, j]
        gp = S[6, j]
        qp = S[7, j]
        d1p = S[8, j]
        d2p = S[9, j]
        pu0 = 2.0 * (h1p * f0 + gp * fy * y0 + qp * (n1 * y2 - n2 * y1))
        pu1 = 2.0 * (h1p * f1 + gp * fy * y1 + qp * (n2 * y0 - n0 * y2))
        pu2 = 2.0 * (h1p * f2 + gp * fy * y2 + qp * (n0 * y1 - n1 * y0))
        pw0 = 2.0 * (qp * (f1 * y2 - f2 * y1) + d1p * n0 + d2p * ny * y0)
        pw1 = 2.0 * (qp * (f2 * y0 - f0 * y2) + d1p * n1 + d2p * ny * y1)
        pw2 = 2.0 * (qp * (f0 * y1 - f1 * y0) + d1p * n2 + d2p * ny * y2)
        gf0 = g * f0
        gf1 = g * f1
        gf2 = g * f2
        dn0 = d2 * n0
        dn1 = d2 * n1
        dn2 = d2 * n2
        gfy = g * fy
        dny = d2 * ny
        # G[r, d] = d(u, w)_r / dy_d; q (n x e_d), q (f x e_d) with
        # v x e_0 = (0, v2, -v1), v x e_1 = (-v2, 0, v0), v x e_2 = (v1, -v0, 0)
        g00 = pu0 * y0 + gf0 * y0 + gfy
        g10 = pu1 * y0 + gf0 * y1 + q * n2
        g20 = pu2 * y0 + gf0 * y2 - q * n1
        g01 = pu0 * y1 + gf1 * y0 - q * n2
        g11 = pu1 * y1 + gf1 * y1 + gfy
        g21 = pu2 * y1 + gf1 * y2 + q * n0
        g02 = pu0 * y2 + gf2 * y0 + q * n1
        g12 = pu1 * y2 + gf2 * y1 - q * n0
        g22 = pu2 * y2 + gf2 * y2 + gfy
        g30 = pw0 * y0 + dn0 * y0 + dny
        g40 = pw1 * y0 + dn0 * y1 + q * f2
        g50 = pw2 * y0 + dn0 * y2 - q * f1
        g31 = pw0 * y1 + dn1 * y0 - q * f2
        g41 = pw1 * y1 + dn1 * y1 + dny
        g51 = pw2 * y1 + dn1 * y2 + q * f0
        g32 = pw0 * y2 + dn2 * y0 + q * f1
        g42 = pw1 * y2 + dn2 * y1 - q * f0
        g52 = pw2 * y2 + dn2 * y2 + dny
        A[0, 0, j] -= g00
        A[1, 0, j] -= g10
        A[2, 0, j] -= g20
        A[3, 0, j] -= g30
        A[4, 0, j] -= g40
        A[5, 0, j] -= g50
        A[0, 1, j] -= g01
        A[1, 1, j] -= g11
        A[2, 1, j] -= g21
        A[3, 1, j] -= g31
        A[4, 1, j] -= g41
        A[5, 1, j] -= g51
        A[0, 2, j] -= g02
        A[1, 2, j] -= g12
        A[2, 2, j] -= g22
        A[3, 2, j] -= g32
        A[4, 2, j] -= g42
        A[5, 2, j] -= g52
        gacc[0, 0] += g00
        gacc[1, 0] += g10
        gacc[2, 0] += g20
        gacc[3, 0] += g30
        gacc[4, 0] += g40
        gacc[5, 0] += g50
        gacc[0, 1] += g01
        gacc[1, 1] += g11
        gacc[2, 1] += g21
        gacc[3, 1] += g31
        gacc[4, 1] += g41
        gacc[5, 1] += g51
        gacc[0, 2] += g02
        gacc[1, 2] += g12
        gacc[2, 2] += g22
        gacc[3, 2] += g32
        gacc[4, 2] += g42
        gacc[5, 2] += g52


@njit(cache=True, error_model="numpy")
def assemble(X, fpt, npt, w, B, eps, mu, off, J):
    """J (6n, 6n) <- the chart Jacobian from the load changes B and the base loads.

    Per target i: the kernel factors over all sources, then for each of the 18 load-change
    slots (m, c) a vectorised pass over the columns k with source j = k - 1 + m, and the
    analytic kernel gradients (module doc); the row block goes to J with 1/2 [w_i]x on
    its rotation diagonal block.
    """
    M = X.shape[0]
    c8 = 1.0 / (8.0 * np.pi * mu)
    e2 = eps * eps
    e4 = e2 * e2
    Y = np.zeros((3, M))
    S = np.zeros((10, M))
    A = np.empty((6, 6, M))
    gacc = np.empty((6, 3))
    for i in range(off, M):
        ri = 6 * (i - off)
        _factors(X, i, off, e2, e4, Y, S)
        A[:] = 0.0
        for m in range(3):
            k0 = max(off, off + 1 - m)
            k1 = min(M, M + 1 - m)
            for c in range(6):
                _load_change_terms(Y, S, B, m, c, k0, k1, A)
        _gradient_terms(Y, S, fpt, npt, off, A, gacc)
        for d in range(3):
            for r in range(6):
                A[r, d, i] += gacc[r, d]
        for r in range(6):
            for k in range(off, M):
                ck = 6 * (k - off)
                for c in range(6):
                    J[ri + r, ck + c] = c8 * A[r, c, k]
        # + 1/2 [w_i]x on the rotation diagonal block
        add_cross(J, ri + 3, ri + 3, 0.5 * w[i, 0], 0.5 * w[i, 1], 0.5 * w[i, 2])


@njit(cache=True)
def add_cross(J, r0, c0, v0, v1, v2):
    """J[r0:r0+3, c0:c0+3] += [v]x (the matrix of v x .)."""
    J[r0, c0 + 1] -= v2
    J[r0, c0 + 2] += v1
    J[r0 + 1, c0] += v2
    J[r0 + 1, c0 + 2] -= v0
    J[r0 + 2, c0] -= v1
    J[r0 + 2, c0 + 1] += v0


@njit(cache=True, error_model="numpy")
def _jacobian_kernel(X, D, t, motor, mat, ws, J, u, w, B, h_x, h_phi):
    on = motor[0]
    off = 1 if on else 0
    rhs(X, D, t, motor, mat, ws, u, w)  # D[0] <- motor triad; ws: sections Fh, Nh, loads
    load_derivatives(X, D, ws[0], ws[3], ws[4], mat, off, B, h_x, h_phi)
    assemble(X, ws[5], ws[6], w, B, mat[1], mat[2], off, J)


def chart_jacobian(X, D, t, motor, mat, ws, J, *, h_x=H_X, h_phi=H_PHI):
    """J (6n, 6n) float64 <- dF/dy of the chart rates at y = 0 around (X, D) at time t.

    Arguments as solver.rhs.rhs (motor = (on, theta_c, t_c, omega, Dm0), mat, ws);
    n = M - 1 free points with the motor on, else M; ordering of chart.flat_free.
    X, D are not modified (the motor triad is put on a copy). ws holds the base loads
    afterwards. h_x (um), h_phi (rad): the steps of the local load differences (module doc;
    tests vary them). Returns J.
    """
    M = X.shape[0]
    n = n_free(M, bool(motor[0]))
    if J.shape != (6 * n, 6 * n):
        raise ValueError(f"J must have shape {(6 * n, 6 * n)}, got {J.shape}")
    u = np.empty((M, 3))
    w = np.empty((M, 3))
    B = np.empty((3, 6, 6, M))
    _jacobian_kernel(X, np.array(D, dtype=np.float64, copy=True), float(t), motor, mat, ws, J,
                     u, w, B, float(h_x), float(h_phi))
    return J


@njit(cache=True)
def motor_frame_correction(J, n, Om):
    """J <- J - [Omega]x on the position and - 1/2 [Omega]x on the rotation diagonal blocks."""
    for p in range(n):
        r = 6 * p
        add_cross(J, r, r, 0.0, 0.0, -Om)
        add_cross(J, r + 3, r + 3, 0.0, 0.0, -0.5 * Om)


def motor_frame_jacobian(X, D, t, motor, mat, ws, J, omega_hz, **steps):
    """J <- dG/dy for G = (u - Omega x X, J_l^{-1}(phi)(w - Omega)), Omega = 2 pi omega_hz e_z.

    G is the rate in the frame that turns with the motor at omega_hz (Hz), in which a
    relative equilibrium is a steady state (solver.bifurcation.frame). Returns J.
    """
    chart_jacobian(X, D, t, motor, mat, ws, J, **steps)
    motor_frame_correction(J, J.shape[0] // 6, 2.0 * np.pi * float(omega_hz))
    return J
