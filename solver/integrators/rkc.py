"""RKC2: damped second-order Runge-Kutta-Chebyshev with error control.

Sommeijer, Shampine & Verwer, "RKC: an explicit solver for parabolic PDEs",
J. Comput. Appl. Math. 88 (1997) 315-326 (the code rkc.f): s stages built on
shifted Chebyshev polynomials with damping eps = 2/13; the real stability
interval grows like 0.65 s^2, so a step h needs s = 1 + sqrt(1 + 1.54 h rho)
stages for a spectral radius rho, and the cost per unit time falls like
sqrt(rho / h) instead of rho (forward Euler).

Adaptation to the rod (solver.integrators.chart): every step is taken in the
chart y = (X - X_n, phi) around the step's starting state, triads
D = R(phi) D_n (exponential map, exact inverse right-trivialised Jacobian in the
rates), so each stage's triad is a rotation of an orthonormal triad (no drift,
no re-orthonormalisation). The motor triad is set by ``rhs`` at each stage
time (t + c_j h). Passive markers ride along in the same recurrence (not in the
error norm).

Error control as in rkc.f: est = 0.8 (y_n - y_{n+1}) + 0.4 h (F_n + F_{n+1}),
weights atol + rtol max(|X_n|, |X_{n+1}|) for position components (um) and
atol + rtol for rotation-vector components (rad; a triad's vectors have unit
length), RMS norm over the free degrees of freedom; accept when <= 1;
h_new from the rkc.f controller (error-per-step, with memory). The spectral
radius is estimated by a nonlinear power iteration on finite differences of the
chart right-hand side (warm-started from the previous eigenvector, safety
factor 1.2), every 25 accepted steps, after a rejection, and when the hook
state changes. The right-hand side evaluated at the accepted state is reused as
F_n of the next step (FSAL).

Dense output (time.dense_output, on by default): steps are not cut at output
times. The driver passes the next hard stop (a schedule switch or t_end), which
a step never passes and the last step hits exactly; an output time inside a
step gets the cubic Hermite interpolant of that step (``hermite_out``) from
the states and the rates (u, w) at both ends, positions in the lab frame and
rotation vectors about the step's starting triads, so output triads stay
orthonormal; no extra RHS evaluation. Its remainder is O(h^4) per step
(h^4/384 max|d4y/dt4|), below the step's local error O(h^3), but the constant
is that of the rotation at the motor frequency: at 1500 Hz a step of 2e-4 s
turns the helix by 1.9 rad, and a cubic through that arc errs by about
r0 (2 pi omega h)^4 / 384. Measured (Table I, 1500 Hz, tilted, 4-10 ms, outputs
every 1e-4 s): at rtol 0.03 the interpolated outputs are about as accurate as the
step ends; at rtol 0.3 (steps ~1.2-2e-4 s) they err up to ~8e-3 L, several
times the step ends: use rtol <= 0.03 where outputs between steps matter, or
time.dense_output = false (each output a step boundary). Interpolation in the
frame that turns with the motor about z was tried and is wrong for a tilted
helix (it spins about its own axis, which then turns backwards in that frame);
a quadratic through the last three states was worse still.

Everything runs in one Numba kernel on arrays allocated once per run.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..rhs import divergence_code
from ..rotations import relative_quaternion, rodrigues, rotate_triad
from .base import Integrator
from .chart import chart_rhs, jinv_apply, marker_rates

# ctrl (float64 array, persists across advance calls)
C_H, C_RHO, C_RTOL, C_ATOL, C_HMAX, C_ERROLD, C_HOLD, C_SINCE, C_FRESH, C_LASTREJ, C_SMAX, \
    C_HAVEF0, C_NSTEP, C_T, C_TP, C_HP, C_HAVEP = range(17)
N_CTRL = 17
# st (float64 array of per-call accounting)
S_STEPS, S_RHS, S_REJ, S_DTMIN, S_DTMAX, S_ERR, S_RHOEVALS, S_SUSED, S_RHOLAST = range(9)


@njit(cache=True)
def _norm_free(a, first):
    s = 0.0
    for k in range(first, a.shape[0]):
        for d in range(6):
            s += a[k, d] * a[k, d]
    return np.sqrt(s)


@njit(cache=True)
def power_rho(X0, D0, t, motor, mat, ws, Xs, Ds, R, u, w, F0, v, yv, Fv, maxit):
    """Nonlinear power iteration for the spectral radius of dF/dy at y = 0 (rkc.f's rkcrho).

    v (M, 6): start direction on entry, the dominant direction found on exit.
    Returns (sigma, rhs evaluations). F0 must hold F(0).
    """
    first = 1 if motor[0] else 0
    M = X0.shape[0]
    nfree = 6 * (M - first)
    dyn = 1e-7 * np.sqrt(nfree)
    vn = _norm_free(v, first)
    if not (vn > 0.0) or not np.isfinite(vn):
        for k in range(M):
            for d in range(6):
                v[k, d] = np.sin(1.0 + 7.3 * k + 1.9 * d)
        vn = _norm_free(v, first)
    for k in range(M):
        for d in range(6):
            yv[k, d] = v[k, d] * dyn / vn if k >= first else 0.0
    sigma = 0.0
    sigmal = 0.0
    nev = 0
    for it in range(maxit):
        chart_rhs(X0, D0, yv, t, motor, mat, ws, Xs, Ds, R, u, w, Fv)
        nev += 1
        dfn = 0.0
        for k in range(first, M):
            for d in range(6):
                z = Fv[k, d] - F0[k, d]
                dfn += z * z
        dfn = np.sqrt(dfn)
        if not np.isfinite(dfn) or dfn == 0.0:
            break
        sigma = dfn / dyn
        for k in range(first, M):
            for d in range(6):
                yv[k, d] = (Fv[k, d] - F0[k, d]) * (dyn / dfn)
        if it >= 1 and abs(sigma - sigmal) <= 0.01 * max(sigma, 1e-30):
            break
        sigmal = sigma
    for k in range(M):
        for d in range(6):
            v[k, d] = yv[k, d] / dyn
    return sigma, nev


@njit(cache=True)
def _rz(c, s, v0, v1, v2):
    """R_z(angle) v for c = cos(angle), s = sin(angle)."""
    return c * v0 - s * v1, s * v0 + c * v1, v2


@njit(cache=True)
def hermite_out(wk, ctrl, t_out, Om, on, X, D, Y):
    """X, D, Y <- the state at t_out inside the last accepted step [t_n, t_n + h].

    Cubic Hermite interpolation from the states and the rates at both ends of the
    step (tau = t - t_n, theta = tau / h, h00..h11 the Hermite basis):
      positions  X(tau) = h00 X_n + h01 X_n+1 + h (h10 u_n + h11 u_n+1);
      triads     D_k(tau) = exp([psi_k(tau)]) D_k(t_n), psi(0) = 0,
                 psi(h) = phi_k, the rotation vector of D_k(t_n+1) D_k(t_n)^T (the
                 step's chart coordinate; Shepperd's quaternion, angle in [0, pi]),
                 dpsi/dtau = w_n at 0 and J_l(phi)^-1 w_n+1 at h (solver.integrators.chart),
                 psi(tau) = h01 phi + h (h10 dpsi(0) + h11 dpsi(h));
    so output triads are rotations of orthonormal triads. Markers as positions.
    The tethered point 0 gets the motor triad at t_out (Om = 2 pi omega).
    """
    (Xp, Dp, Xp1, Dp1, Yp0, Yp1, q, F0p, F1p, UYp0, UYp1) = wk[19:30]
    R = wk[4]
    yi = wk[11]  # yv: power-iteration scratch, free here (its rotation columns used)
    tp = ctrl[C_TP]
    hp = ctrl[C_HP]
    th = (t_out - tp) / hp
    th2 = th * th
    th3 = th2 * th
    h00 = 2.0 * th3 - 3.0 * th2 + 1.0
    h10 = th3 - 2.0 * th2 + th
    h01 = -2.0 * th3 + 3.0 * th2
    h11 = th3 - th2
    M = X.shape[0]
    first = 1 if on else 0
    ct = np.cos(Om * th * hp)
    st = np.sin(Om * th * hp)
    for k in range(first):  # the motor point: its place, the motor triad at t_out
        for d in range(3):
            X[k, d] = Xp[k, d]
        for i in range(3):
            D[k, i, 0], D[k, i, 1], D[k, i, 2] = _rz(ct, st, Dp[k, i, 0], Dp[k, i, 1], Dp[k, i, 2])
    for k in range(first, M):
        for d in range(3):
            X[k, d] = (h00 * Xp[k, d] + h01 * Xp1[k, d]
                       + hp * (h10 * F0p[k, d] + h11 * F1p[k, d]))
        relative_quaternion(Dp[k], Dp1[k], q)
        vn = np.sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        f = 2.0 * np.arctan2(vn, q[0]) / vn if vn > 0.0 else 2.0
        p0, p1, p2 = f * q[1], f * q[2], f * q[3]
        jinv_apply(p0, p1, p2, F1p[k, 3], F1p[k, 4], F1p[k, 5], yi, k)
        r0 = h01 * p0 + hp * (h10 * F0p[k, 3] + h11 * yi[k, 3])
        r1 = h01 * p1 + hp * (h10 * F0p[k, 4] + h11 * yi[k, 4])
        r2 = h01 * p2 + hp * (h10 * F0p[k, 5] + h11 * yi[k, 5])
        rodrigues(r0, r1, r2, R)
        rotate_triad(Dp[k], R, D[k])
    for m in range(Y.shape[0]):
        for d in range(3):
            Y[m, d] = (h00 * Yp0[m, d] + h01 * Yp1[m, d]
                       + hp * (h10 * UYp0[m, d] + h11 * UYp1[m, d]))


@njit(cache=True)
def _copy_state(X0, D0, Y0, X, D, Y):
    for k in range(X0.shape[0]):
        for d in range(3):
            X[k, d] = X0[k, d]
            for e in range(3):
                D[k, d, e] = D0[k, d, e]
    for m in range(Y0.shape[0]):
        for d in range(3):
            Y[m, d] = Y0[m, d]


@njit(cache=True)
def rkc_kernel(X, D, Y, t_out, t1, ctrl, motor, mat, ws, u, w, uy, bounds, wk, st):
    """Advance the integrator's state to t_out (at most t1 >= t_out); returns (t, status).

    The state of the integrator, (X0, D0, Y0) in wk at time ctrl[C_T], is the end
    of its last accepted step (the caller sets it on a restart). Steps never pass
    t1 and the last one ends exactly on it. On return with status 0, (X, D, Y)
    hold the state at t_out: a copy when a step ended on t_out, else the dense
    output of the step that contains it (hermite_out); t is then t_out. On a
    failure, (X, D, Y) hold the last accepted state and t its time.
    """
    (X0, D0, Xs, Ds, R, F0, Fj, yjm1, yjm2, yj, ev, yv, Fv,
     Y0, Yjm1, Yjm2, Yj, UY0, UYj) = wk[:19]
    (Xp, Dp, Xp1, Dp1, Yp0, Yp1, q, F0p, F1p, UYp0, UYp1) = wk[19:30]
    M = X.shape[0]
    NY = Y.shape[0]
    on = motor[0]
    first = 1 if on else 0
    nfree = 6 * (M - first)
    eps = mat[1]
    mu_f = mat[2]
    strain_bound, bend_bound = bounds
    rtol = ctrl[C_RTOL]
    atol = ctrl[C_ATOL]
    hmax = ctrl[C_HMAX]
    smax = int(ctrl[C_SMAX])
    damp = 2.0 / 13.0
    Om = 2.0 * np.pi * motor[3] if on else 0.0
    st[S_DTMIN] = np.inf
    st[S_DTMAX] = 0.0
    t = ctrl[C_T]
    h = ctrl[C_H]
    # an earlier step already passed t_out: interpolate in it
    if t_out < t and ctrl[C_HAVEP] > 0.0 and t_out >= ctrl[C_TP]:
        hermite_out(wk, ctrl, t_out, Om, on, X, D, Y)
        return t_out, 0
    for k in range(M):
        for d in range(6):
            yjm1[k, d] = 0.0
    if ctrl[C_HAVEF0] == 0.0:
        worst, bend = chart_rhs(X0, D0, yjm1, t, motor, mat, ws, Xs, Ds, R, u, w, F0)
        marker_rates(Y0, Xs, ws, eps, mu_f, UY0)
        st[S_RHS] += 1
        ctrl[C_HAVEF0] = 1.0
        bad = divergence_code(np.isfinite(_norm_free(F0, first)), worst, bend, strain_bound,
                              bend_bound)
        if bad:
            ctrl[C_HAVEF0] = 0.0
            _copy_state(X0, D0, Y0, X, D, Y)
            return t, bad
    nrej_row = 0
    while t < t_out:
        # spectral radius
        stale = ctrl[C_LASTREJ] > 0.0 and ctrl[C_FRESH] == 0.0
        if ctrl[C_RHO] <= 0.0 or ctrl[C_SINCE] >= 25.0 or stale:
            sig, nev = power_rho(X0, D0, t, motor, mat, ws, Xs, Ds, R, u, w, F0, ev, yv, Fv, 50)
            st[S_RHS] += nev
            st[S_RHOEVALS] += nev
            if np.isfinite(sig) and sig > 0.0:
                ctrl[C_RHO] = 1.2 * sig
                st[S_RHOLAST] = sig
            elif ctrl[C_RHO] <= 0.0:
                ctrl[C_RHO] = 1.0
            ctrl[C_SINCE] = 0.0
            ctrl[C_FRESH] = 1.0
        rho = ctrl[C_RHO]
        if h <= 0.0:
            h = 1.0 / rho
        h = min(h, hmax)
        hprop = h
        last = False
        if t + 1.1 * h >= t1:
            h = t1 - t
            last = True
        elif t + 2.0 * h > t1:
            h = 0.5 * (t1 - t)
        s = 1 + int(np.sqrt(1.0 + 1.54 * h * rho))
        if s < 2:
            s = 2
        if s > smax:
            s = smax
            h = ((s - 1.0) ** 2 - 1.0) / (1.54 * rho)
            last = False
        # ---- one RKC2 step from y_n = 0 ----
        w0 = 1.0 + damp / (s * s)
        temp1 = w0 * w0 - 1.0
        temp2 = np.sqrt(temp1)
        arg = s * np.log(w0 + temp2)
        w1 = np.sinh(arg) * temp1 / (np.cosh(arg) * s * temp2 - w0 * np.sinh(arg))
        bjm1 = 1.0 / (2.0 * w0) ** 2
        bjm2 = bjm1
        mus = w1 * bjm1
        for k in range(M):
            for d in range(6):
                yjm2[k, d] = 0.0
                yjm1[k, d] = h * mus * F0[k, d]
        for m in range(NY):
            for d in range(3):
                Yjm2[m, d] = Y0[m, d]
                Yjm1[m, d] = Y0[m, d] + h * mus * UY0[m, d]
        thjm2 = 0.0
        thjm1 = mus
        zjm1 = w0
        zjm2 = 1.0
        dzjm1 = 1.0
        dzjm2 = 0.0
        d2zjm1 = 0.0
        d2zjm2 = 0.0
        for _j in range(2, s + 1):
            zj = 2.0 * w0 * zjm1 - zjm2
            dzj = 2.0 * w0 * dzjm1 - dzjm2 + 2.0 * zjm1
            d2zj = 2.0 * w0 * d2zjm1 - d2zjm2 + 4.0 * dzjm1
            bj = d2zj / (dzj * dzj)
            ajm1 = 1.0 - zjm1 * bjm1
            mu = 2.0 * w0 * bj / bjm1
            nu = -bj / bjm2
            mus = mu * w1 / w0
            chart_rhs(X0, D0, yjm1, t + h * thjm1, motor, mat, ws, Xs, Ds, R, u, w, Fj)
            marker_rates(Yjm1, Xs, ws, eps, mu_f, UYj)
            for k in range(M):
                for d in range(6):
                    yj[k, d] = (mu * yjm1[k, d] + nu * yjm2[k, d]
                                + h * mus * (Fj[k, d] - ajm1 * F0[k, d]))
            for m in range(NY):
                for d in range(3):
                    Yj[m, d] = (mu * Yjm1[m, d] + nu * Yjm2[m, d] + (1.0 - mu - nu) * Y0[m, d]
                                + h * mus * (UYj[m, d] - ajm1 * UY0[m, d]))
            thj = mu * thjm1 + nu * thjm2 + mus * (1.0 - ajm1)
            # shift
            for k in range(M):
                for d in range(6):
                    yjm2[k, d] = yjm1[k, d]
                    yjm1[k, d] = yj[k, d]
            for m in range(NY):
                for d in range(3):
                    Yjm2[m, d] = Yjm1[m, d]
                    Yjm1[m, d] = Yj[m, d]
            thjm2 = thjm1
            thjm1 = thj
            bjm2 = bjm1
            bjm1 = bj
            zjm2 = zjm1
            zjm1 = zj
            dzjm2 = dzjm1
            dzjm1 = dzj
            d2zjm2 = d2zjm1
            d2zjm1 = d2zj
        # y_{n+1} = yjm1 (= yj); F_{n+1} in the old chart
        tn = t1 if last else t + h
        worst, bend = chart_rhs(X0, D0, yjm1, tn, motor, mat, ws, Xs, Ds, R, u, w, Fj)
        st[S_RHS] += s
        if s > st[S_SUSED]:
            st[S_SUSED] = s
        # error estimate
        acc = 0.0
        for k in range(first, M):
            for d in range(3):
                est = -0.8 * yjm1[k, d] + 0.4 * h * (F0[k, d] + Fj[k, d])
                wt = atol + rtol * max(abs(X0[k, d]), abs(Xs[k, d]))
                acc += (est / wt) ** 2
            for d in range(3, 6):
                est = -0.8 * yjm1[k, d] + 0.4 * h * (F0[k, d] + Fj[k, d])
                wt = atol + rtol
                acc += (est / wt) ** 2
        err = np.sqrt(acc / nfree)
        if not np.isfinite(err) or err > 1.0:
            # reject
            st[S_REJ] += 1
            nrej_row += 1
            ctrl[C_LASTREJ] = 1.0
            if np.isfinite(err):
                h = max(0.1, 0.8 / err ** (1.0 / 3.0)) * h
            else:
                h = 0.1 * h
            if nrej_row > 30 or h < 1e-15 * max(1.0, abs(t)):
                ctrl[C_H] = h
                _copy_state(X0, D0, Y0, X, D, Y)
                return t, 1
            continue
        # accept: keep the step (base state, y1, rates at both ends) for dense output
        nrej_row = 0
        # (the two ends of the accepted step: t_n -> Xp, t_n+1 -> Xp1)
        for k in range(M):
            for d in range(3):
                Xp[k, d] = X0[k, d]
                X0[k, d] = Xs[k, d]
                Xp1[k, d] = Xs[k, d]
                for e in range(3):
                    Dp[k, d, e] = D0[k, d, e]
                    D0[k, d, e] = Ds[k, d, e]
                    Dp1[k, d, e] = Ds[k, d, e]
            for d in range(6):
                F0p[k, d] = F0[k, d]
            for d in range(3):
                F0[k, d] = u[k, d]
                F0[k, d + 3] = w[k, d]
        if on:
            for d in range(6):
                F0[0, d] = 0.0
        for k in range(M):
            for d in range(6):
                F1p[k, d] = F0[k, d]
        if NY > 0:
            for m in range(NY):
                for d in range(3):
                    Yp0[m, d] = Y0[m, d]
                    UYp0[m, d] = UY0[m, d]
            marker_rates(Yjm1, Xs, ws, eps, mu_f, UY0)
            for m in range(NY):
                for d in range(3):
                    Y0[m, d] = Yjm1[m, d]
                    Yp1[m, d] = Yjm1[m, d]
                    UYp1[m, d] = UY0[m, d]
        ctrl[C_TP] = t
        ctrl[C_HP] = tn - t
        ctrl[C_HAVEP] = 1.0
        st[S_STEPS] += 1
        st[S_DTMIN] = min(st[S_DTMIN], h)
        st[S_DTMAX] = max(st[S_DTMAX], h)
        st[S_ERR] = err
        t = tn
        ctrl[C_T] = t
        # step-size proposal (rkc.f)
        fac = 10.0
        if ctrl[C_NSTEP] == 0.0 or ctrl[C_ERROLD] <= 0.0:
            temp2 = err ** (1.0 / 3.0)
            if 0.8 < fac * temp2:
                fac = 0.8 / temp2
        else:
            temp1 = 0.8 * h * ctrl[C_ERROLD] ** (1.0 / 3.0)
            temp2 = abs(ctrl[C_HOLD]) * err ** (2.0 / 3.0)
            if temp1 < fac * temp2:
                fac = temp1 / temp2
        if ctrl[C_LASTREJ] > 0.0:
            fac = min(fac, 1.0)
        hnew = max(0.1, fac) * h
        ctrl[C_ERROLD] = err
        ctrl[C_HOLD] = h
        ctrl[C_NSTEP] += 1.0
        ctrl[C_LASTREJ] = 0.0
        ctrl[C_FRESH] = 0.0
        ctrl[C_SINCE] += 1.0
        if not last:
            h = hnew
        else:
            # a step cut to hit t1 says little about the next step's size: keep the
            # proposal it was cut from unless this step asks for less
            h = min(hnew, max(hprop, h))
        ctrl[C_H] = h
        bad = divergence_code(np.isfinite(_norm_free(F0, first)), worst, bend, strain_bound,
                              bend_bound)
        if bad:
            _copy_state(X0, D0, Y0, X, D, Y)
            return t, bad
    if t == t_out or ctrl[C_HAVEP] == 0.0:
        _copy_state(X0, D0, Y0, X, D, Y)
    else:
        hermite_out(wk, ctrl, t_out, Om, on, X, D, Y)
    return t_out, 0


class _State:
    """Arrays and controller memory of one run (kept on the Problem between advance calls)."""

    def __init__(self, prob, tm):
        M = prob.X.shape[0]
        NY = prob.Y.shape[0]
        z6 = lambda: np.zeros((M, 6))  # noqa: E731
        z3 = lambda: np.zeros((NY, 3))  # noqa: E731
        self.wk = (
            np.zeros((M, 3)), np.zeros((M, 3, 3)), np.zeros((M, 3)), np.zeros((M, 3, 3)),
            np.zeros((3, 3)), z6(), z6(), z6(), z6(), z6(), z6(), z6(), z6(),
            z3(), z3(), z3(), z3(), z3(), z3(),
            # dense output: the two ends of the last accepted step (X, D at t_n, t_n+1),
            # markers at those times; quaternion scratch
            np.zeros((M, 3)), np.zeros((M, 3, 3)), np.zeros((M, 3)), np.zeros((M, 3, 3)),
            z3(), z3(),
            np.zeros(4),
            # rates (u, w) at both ends of the last step, markers' flow at both ends
            z6(), z6(), z3(), z3(),
        )
        self.ctrl = np.zeros(N_CTRL)
        self.ctrl[C_H] = tm.dt
        self.ctrl[C_RTOL] = tm.rtol
        self.ctrl[C_ATOL] = tm.atol
        self.ctrl[C_HMAX] = tm.dt_max if tm.dt_max is not None else math.inf
        self.ctrl[C_SMAX] = tm.max_stages
        self.st = np.zeros(9)
        self.hook_state = prob.hook_state
        self.rho_last = math.nan
        self.stages_max = 0
        self.rho_evals = 0
        # what the last call handed to the caller (to detect a caller's change of state)
        self.started = False
        self.t_last = math.nan
        self.X_out = np.zeros((M, 3))
        self.D_out = np.zeros((M, 3, 3))

    def restart(self, prob, t0):
        """Take prob's state at t0 as the integrator's state (new F_n, no stored step)."""
        self.wk[0][:] = prob.X
        self.wk[1][:] = prob.D
        self.wk[13][:] = prob.Y
        self.ctrl[C_T] = t0
        self.ctrl[C_HAVEF0] = 0.0
        self.ctrl[C_HAVEP] = 0.0
        self.started = True

    @property
    def t(self) -> float:
        """Time of the integrator's own state (the end of its last accepted step)."""
        return float(self.ctrl[C_T])


class RKC2(Integrator):
    name = "rkc2"
    order = 2
    explicit = True
    adaptive = True
    dense = True
    summary = ("damped Runge-Kutta-Chebyshev (s ~ sqrt(h rho) stages), SO(3) chart, "
               "time.rtol/atol, dense output")

    def state(self, prob) -> _State:
        stt = prob.integrator_state
        if not isinstance(stt, _State):
            stt = _State(prob, prob.scene.time)
            prob.integrator_state = stt
        return stt

    def advance(self, prob, t0, t1, stats, t_hard=None):
        stt = self.state(prob)
        t0, t1 = float(t0), float(t1)
        hard = t1 if t_hard is None else max(t1, float(t_hard))
        # a first call, a t0 other than the last t1, or a caller who changed the state
        # (the driver only re-syncs the motor point 0): restart from prob's state at t0
        if (not stt.started or t0 != stt.t_last
                or not np.array_equal(stt.X_out[1:], prob.X[1:])
                or not np.array_equal(stt.D_out[1:], prob.D[1:])):
            stt.restart(prob, t0)
        if prob.hook_state != stt.hook_state:  # new material: new F_n and spectral radius
            stt.hook_state = prob.hook_state
            stt.ctrl[C_HAVEF0] = 0.0
            stt.ctrl[C_FRESH] = 0.0
            stt.ctrl[C_SINCE] = 25.0
        st = stt.st
        st[:] = 0.0
        t, status = rkc_kernel(
            prob.X, prob.D, prob.Y, t1, hard, stt.ctrl, prob.motor_args(t0), prob.mat,
            prob.ws, prob.u, prob.w, prob.uy, prob.bounds, stt.wk, st,
        )
        stats.add(st[S_STEPS], st[S_RHS], st[S_REJ], st[S_DTMIN], st[S_DTMAX],
                  st[S_ERR] if st[S_STEPS] else math.nan)
        if st[S_RHOLAST] > 0:
            stt.rho_last = float(st[S_RHOLAST])
        stt.stages_max = max(stt.stages_max, int(st[S_SUSED]))
        stt.rho_evals += int(st[S_RHOEVALS])
        stt.t_last = t1 if status == 0 else math.nan
        stt.X_out[:] = prob.X
        stt.D_out[:] = prob.D
        return (t1 if status == 0 else t), int(status)
