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

Cost: one right-hand side (the base loads and w), 6 M local recomputations of two half
points (the rotation columns), the position columns analytically, and one pass over all
(target, source) pairs that applies the kernel to the 18 load-change columns that
involve source j and adds the three analytic kernel gradients dK/dy_d L_j: O(M^2) work
with a constant of a few dozen right-hand sides (test_jacobian reports it).

Choices (and why):
- the load derivatives in the positions analytically (``position_derivatives``): a
  position change leaves the half-point triads and curvatures alone, the shears are
  linear in X and the torques' lever arms bilinear, so they are a few 3x3 products
  (h_x > 0 selects central differences instead; they agree to round-off, being exact
  for loads quadratic in X);
- the load derivatives in the rotations by central differences of the two recomputed
  half points (``H_PHI``): the truncation error is O(h^2) = 1e-10 relative at
  h = 1e-5 rad, round-off ~1e-11 relative (the strains are O(1) combinations of unit
  vectors divided by ds); the critical eigenvalue does not move between 1e-4 and 1e-6
  (tests/test_hopf.py), where the analytic derivative of the quaternion square root and
  the strains would be a page of algebra for no measurable gain;
- the kernel gradient analytically (exact, and cheaper than two more kernel
  evaluations per direction): with r2 = |y|^2, R2 = r2 + eps^2 and the scalar
  factors h1 = (r2 + 2 eps^2) R^-3, g = R^-3, q = (r2 + 5/2 eps^2) R^-5,
  d1 = (10 eps^4 - 7 eps^2 r2 - 2 r2^2) R^-7 / 4, d2 = 3/4 (2 r2 + 7 eps^2) R^-7,
  u = c [h1 f + g (f.y) y + q n x y], w = c [q f x y + d1 n + d2 (n.y) y], and
  d/dy_d of each factor F(r2) is 2 y_d F'(r2);
- per target, every loop runs over sources with unit stride and whole arrays indexed at
  unsigned offsets, which LLVM vectorises (256-bit AVX). Three things each stopped it
  and are avoided: a signed runtime offset (Numba's negative-index wraparound select),
  a branch inside the loop (an assign-or-add flag), and slicing 20 arguments per call,
  whose two reference-count updates per slice (~20 ns) cost as much as the arithmetic.
  Measured (whirling scene, idle 2-core machine, best of 40): 2.16 ms = 34 right-hand
  sides at M = 145 (before the rewrite 3.19 ms = 51), 7.5 ms = 35 at M = 289. Of the
  2.16 ms: load derivatives 0.5, kernel passes ~0.7, gradients ~0.3, writing the 6 MB
  matrix ~0.4 (memory bound). The right-hand side is a vectorised pair loop of ~25 flops
  per pair against ~1000 here (18 load-change columns per pair), so ~15 is the floor of
  this scheme.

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

H_X = 0.0  # um: position step of the local load differences; 0: analytic (the default)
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
def _cross_into(a0, a1, a2, b0, b1, b2, out, r, t0, scale):
    """out[r, t0:t0+3] += scale * (a x b)."""
    out[r, t0] += scale * (a1 * b2 - a2 * b1)
    out[r, t0 + 1] += scale * (a2 * b0 - a0 * b2)
    out[r, t0 + 2] += scale * (a0 * b1 - a1 * b0)


@njit(cache=True, error_model="numpy")
def position_derivatives(X, Dhb, Fh, b, ds, off, B):
    """B[m, d, :, k] for the position degrees d = 0, 1, 2, analytically.

    A position change leaves the half-point triads and curvatures alone; with
    C_h = (1/ds) sum_i b_i D^i_h (D^i_h)^T, dF_{k-1/2} = C_{k-1/2} e_d, dF_{k+1/2} =
    -C_{k+1/2} e_d, so df_{k-1} = C_{k-1/2} e_d, df_k = -(C_{k-1/2} + C_{k+1/2}) e_d,
    df_{k+1} = C_{k+1/2} e_d, and the torques change through the lever arms
    1/2 (e_j x F_{j+1/2} + e_{j-1} x F_{j-1/2}), e_j = X_{j+1} - X_j.
    """
    M = X.shape[0]
    Cm = np.zeros((3, 3))
    Cp = np.zeros((3, 3))
    tmp = np.zeros((3, 6))
    for k in range(off, M):
        has_m = k >= 1
        has_p = k <= M - 2
        for r in range(3):
            for t in range(3):
                Cm[r, t] = 0.0
                Cp[r, t] = 0.0
        if has_m:
            for i in range(3):
                bi = b[k - 1, i] / ds
                for r in range(3):
                    for t in range(3):
                        Cm[r, t] += bi * Dhb[k - 1, i, r] * Dhb[k - 1, i, t]
        if has_p:
            for i in range(3):
                bi = b[k, i] / ds
                for r in range(3):
                    for t in range(3):
                        Cp[r, t] += bi * Dhb[k, i, r] * Dhb[k, i, t]
        em0 = X[k, 0] - X[k - 1, 0] if has_m else 0.0
        em1 = X[k, 1] - X[k - 1, 1] if has_m else 0.0
        em2 = X[k, 2] - X[k - 1, 2] if has_m else 0.0
        ep0 = X[k + 1, 0] - X[k, 0] if has_p else 0.0
        ep1 = X[k + 1, 1] - X[k, 1] if has_p else 0.0
        ep2 = X[k + 1, 2] - X[k, 2] if has_p else 0.0
        Fm0 = Fh[k - 1, 0] if has_m else 0.0
        Fm1 = Fh[k - 1, 1] if has_m else 0.0
        Fm2 = Fh[k - 1, 2] if has_m else 0.0
        Fp0 = Fh[k, 0] if has_p else 0.0
        Fp1 = Fh[k, 1] if has_p else 0.0
        Fp2 = Fh[k, 2] if has_p else 0.0
        for d in range(3):
            # dFm = C_{k-1/2} e_d, dFp = -C_{k+1/2} e_d; the unit vector e_d
            dm0, dm1, dm2 = Cm[0, d], Cm[1, d], Cm[2, d]
            dp0, dp1, dp2 = -Cp[0, d], -Cp[1, d], -Cp[2, d]
            u0 = 1.0 if d == 0 else 0.0
            u1 = 1.0 if d == 1 else 0.0
            u2 = 1.0 if d == 2 else 0.0
            tmp[:] = 0.0
            # point k-1 (row 0): f += dFm; n += 1/2 (e_d x Fm + e_{k-1} x dFm)
            tmp[0, 0] = dm0
            tmp[0, 1] = dm1
            tmp[0, 2] = dm2
            _cross_into(u0, u1, u2, Fm0, Fm1, Fm2, tmp, 0, 3, 0.5)
            _cross_into(em0, em1, em2, dm0, dm1, dm2, tmp, 0, 3, 0.5)
            # point k (row 1): f += dFp - dFm; n += 1/2 (-e_d x Fp + e_k x dFp + e_d x Fm
            #                                           + e_{k-1} x dFm)
            tmp[1, 0] = dp0 - dm0
            tmp[1, 1] = dp1 - dm1
            tmp[1, 2] = dp2 - dm2
            _cross_into(u0, u1, u2, Fp0, Fp1, Fp2, tmp, 1, 3, -0.5)
            _cross_into(ep0, ep1, ep2, dp0, dp1, dp2, tmp, 1, 3, 0.5)
            _cross_into(u0, u1, u2, Fm0, Fm1, Fm2, tmp, 1, 3, 0.5)
            _cross_into(em0, em1, em2, dm0, dm1, dm2, tmp, 1, 3, 0.5)
            # point k+1 (row 2): f -= dFp; n += 1/2 (-e_d x Fp + e_k x dFp)
            tmp[2, 0] = -dp0
            tmp[2, 1] = -dp1
            tmp[2, 2] = -dp2
            _cross_into(u0, u1, u2, Fp0, Fp1, Fp2, tmp, 2, 3, -0.5)
            _cross_into(ep0, ep1, ep2, dp0, dp1, dp2, tmp, 2, 3, 0.5)
            for m in range(3):
                j = k - 1 + m
                if j < off or j > M - 1:
                    continue
                for t in range(6):
                    B[m, d, t, k] = tmp[m, t]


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
    c_first = 3 if h_x <= 0.0 else 0
    if h_x <= 0.0:
        position_derivatives(X, Dhb, Fh, mat[4], mat[0], off, B)
    for k in range(off, M):
        for c in range(c_first, 6):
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
def _factors(xi, yi, zi, P, e2, e4, S):
    """S[:, j] <- y = x_i - X_j and the kernel's scalar factors (module doc) and their
    r2-derivatives for every source j: rows y0 y1 y2 h1 g q d1 d2 h1' g' q' d1' d2'.
    P (3, M) the source positions; one loop over j that LLVM vectorises."""
    for j in range(P.shape[1]):
        a0 = xi - P[0, j]
        a1 = yi - P[1, j]
        a2 = zi - P[2, j]
        r2 = a0 * a0 + a1 * a1 + a2 * a2
        iR2 = 1.0 / (r2 + e2)
        gg = np.sqrt(iR2) * iR2
        iR5 = gg * iR2
        iR7 = iR5 * iR2
        iR9 = iR7 * iR2
        p4 = 10.0 * e4 - 7.0 * e2 * r2 - 2.0 * r2 * r2
        S[0, j] = a0
        S[1, j] = a1
        S[2, j] = a2
        S[3, j] = (r2 + 2.0 * e2) * gg
        S[4, j] = gg
        S[5, j] = (r2 + 2.5 * e2) * iR5
        S[6, j] = 0.25 * p4 * iR7
        S[7, j] = 0.75 * (2.0 * r2 + 7.0 * e2) * iR7
        S[8, j] = gg - 1.5 * (r2 + 2.0 * e2) * iR5
        S[9, j] = -1.5 * iR5
        S[10, j] = iR5 - 2.5 * (r2 + 2.5 * e2) * iR7
        S[11, j] = 0.25 * (-7.0 * e2 - 4.0 * r2) * iR7 - 0.875 * p4 * iR9
        S[12, j] = 1.5 * iR7 - 2.625 * (2.0 * r2 + 7.0 * e2) * iR9


@njit(cache=True, fastmath=True, error_model="numpy")
def _apply(S, j0, B, m, c, k0, n, A):
    """A[:, c, k0 + k] += K(y_{j0 + k}) B[m, c, :, k0 + k] for k < n: the kernel applied
    to the load changes of slot (m, c). Offsets are unsigned: Numba wraps negative signed
    indices, and that select on a runtime offset stops LLVM vectorising the loop; so does
    a branch inside it (an assign-or-add flag), hence always add onto a zeroed A."""
    for kk in range(n):
        k = np.uint64(kk)
        p = j0 + k
        q = k0 + k
        a0 = S[0, p]
        a1 = S[1, p]
        a2 = S[2, p]
        hh = S[3, p]
        qq = S[5, p]
        dd = S[6, p]
        F0 = B[m, c, 0, q]
        F1 = B[m, c, 1, q]
        F2 = B[m, c, 2, q]
        N0 = B[m, c, 3, q]
        N1 = B[m, c, 4, q]
        N2 = B[m, c, 5, q]
        fy = (F0 * a0 + F1 * a1 + F2 * a2) * S[4, p]
        ny = (N0 * a0 + N1 * a1 + N2 * a2) * S[7, p]
        v0 = hh * F0 + fy * a0 + qq * (N1 * a2 - N2 * a1)
        v1 = hh * F1 + fy * a1 + qq * (N2 * a0 - N0 * a2)
        v2 = hh * F2 + fy * a2 + qq * (N0 * a1 - N1 * a0)
        v3 = qq * (F1 * a2 - F2 * a1) + dd * N0 + ny * a0
        v4 = qq * (F2 * a0 - F0 * a2) + dd * N1 + ny * a1
        v5 = qq * (F0 * a1 - F1 * a0) + dd * N2 + ny * a2
        A[0, c, q] += v0
        A[1, c, q] += v1
        A[2, c, q] += v2
        A[3, c, q] += v3
        A[4, c, q] += v4
        A[5, c, q] += v5


@njit(cache=True, fastmath=True, error_model="numpy")
def _gradient(S, L, a, j0, n, A):
    """A[:, a, j] -= d(u, w)/dy_a of K(y_j) L_j for the sources j = j0 .. j0 + n - 1;
    returns the six sums over j (the target's own column gets them).

    (a, b, c) cyclic with a the direction of the derivative; rows (u_a, u_b, u_c, w_a, w_b,
    w_c); with pu = 2 (h1' f + g' (f.y) y + q' n x y), pw = 2 (q' f x y + d1' n + d2' (n.y) y):
      du/dy_a = pu y_a + g (f_a y + (f.y) e_a) + q n x e_a,
      dw/dy_a = pw y_a + d2 (n_a y + (n.y) e_a) + q f x e_a,  n x e_a = (0, n_c, -n_b).
    """
    b = (a + 1) % 3
    c = (a + 2) % 3
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    s4 = 0.0
    s5 = 0.0
    for jj in range(n):
        j = j0 + np.uint64(jj)
        ya = S[a, j]
        yb = S[b, j]
        yc = S[c, j]
        Fa = L[a, j]
        Fb = L[b, j]
        Fc = L[c, j]
        Na = L[3 + a, j]
        Nb = L[3 + b, j]
        Nc = L[3 + c, j]
        gg = S[4, j]
        qq = S[5, j]
        dd = S[7, j]
        fdy = Fa * ya + Fb * yb + Fc * yc
        ndy = Na * ya + Nb * yb + Nc * yc
        hp = S[8, j]
        gpf = S[9, j] * fdy
        qv = S[10, j]
        dv = S[11, j]
        dpn = S[12, j] * ndy
        pua = 2.0 * (hp * Fa + gpf * ya + qv * (Nb * yc - Nc * yb))
        pub = 2.0 * (hp * Fb + gpf * yb + qv * (Nc * ya - Na * yc))
        puc = 2.0 * (hp * Fc + gpf * yc + qv * (Na * yb - Nb * ya))
        pwa = 2.0 * (qv * (Fb * yc - Fc * yb) + dv * Na + dpn * ya)
        pwb = 2.0 * (qv * (Fc * ya - Fa * yc) + dv * Nb + dpn * yb)
        pwc = 2.0 * (qv * (Fa * yb - Fb * ya) + dv * Nc + dpn * yc)
        gfa = gg * Fa
        dna = dd * Na
        ga = pua * ya + gfa * ya + gg * fdy
        gb = pub * ya + gfa * yb + qq * Nc
        gc = puc * ya + gfa * yc - qq * Nb
        wa = pwa * ya + dna * ya + dd * ndy
        wb = pwb * ya + dna * yb + qq * Fc
        wc = pwc * ya + dna * yc - qq * Fb
        A[a, a, j] -= ga
        A[b, a, j] -= gb
        A[c, a, j] -= gc
        A[3 + a, a, j] -= wa
        A[3 + b, a, j] -= wb
        A[3 + c, a, j] -= wc
        s0 += ga
        s1 += gb
        s2 += gc
        s3 += wa
        s4 += wb
        s5 += wc
    return s0, s1, s2, s3, s4, s5


@njit(cache=True, error_model="numpy")
def assemble(X, fpt, npt, w, B, eps, mu, off, J):
    """J (6n, 6n) <- the chart Jacobian from the load changes B and the base loads.

    Per target i: the kernel factors over all sources, then for each of the 18 load-change
    slots (m, c) a vectorised pass over the columns k with source j = k - 1 + m, and the
    analytic kernel gradients (module doc); the row block goes to J with 1/2 [w_i]x on
    its rotation diagonal block. The passes index whole arrays at unsigned offsets: a
    slice per argument would cost two reference-count updates each (~20 ns), which at
    M = 145 was as much as the arithmetic.
    """
    M = X.shape[0]
    c8 = 1.0 / (8.0 * np.pi * mu)
    e2 = eps * eps
    e4 = e2 * e2
    P = np.empty((3, M))
    L = np.empty((6, M))  # base loads, rows f0 f1 f2 n0 n1 n2
    for k in range(M):
        for d in range(3):
            P[d, k] = X[k, d]
            L[d, k] = fpt[k, d]
            L[3 + d, k] = npt[k, d]
    S = np.empty((13, M))
    A = np.empty((6, 6, M))
    uoff = np.uint64(off)
    for i in range(off, M):
        ri = 6 * (i - off)
        _factors(X[i, 0], X[i, 1], X[i, 2], P, e2, e4, S)
        A[:] = 0.0
        for m in range(3):
            k0 = max(off, off + 1 - m)
            k1 = min(M, M + 1 - m)
            for c in range(6):
                _apply(S, np.uint64(k0 + m - 1), B, np.uint64(m), np.uint64(c), np.uint64(k0),
                       k1 - k0, A)
        for a in range(3):
            sums = _gradient(S, L, np.uint64(a), uoff, M - off, A)
            b = (a + 1) % 3
            cc = (a + 2) % 3
            A[a, a, i] += sums[0]
            A[b, a, i] += sums[1]
            A[cc, a, i] += sums[2]
            A[3 + a, a, i] += sums[3]
            A[3 + b, a, i] += sums[4]
            A[3 + cc, a, i] += sums[5]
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
