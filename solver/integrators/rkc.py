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

Everything runs in one Numba kernel on arrays allocated once per run.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .base import Integrator
from .chart import chart_rhs, marker_rates

# ctrl (float64 array, persists across advance calls)
C_H, C_RHO, C_RTOL, C_ATOL, C_HMAX, C_ERROLD, C_HOLD, C_SINCE, C_FRESH, C_LASTREJ, C_SMAX, \
    C_HAVEF0, C_NSTEP = range(13)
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
def rkc_kernel(X, D, Y, t0, t1, ctrl, motor, mat, ws, u, w, uy, bounds, wk, st):
    """Advance (X, D, Y) from t0 to t1 with RKC2 steps; returns (t reached, status)."""
    (X0, D0, Xs, Ds, R, F0, Fj, yjm1, yjm2, yj, ev, yv, Fv,
     Y0, Yjm1, Yjm2, Yj, UY0, UYj) = wk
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
    st[S_DTMIN] = np.inf
    st[S_DTMAX] = 0.0
    t = t0
    h = ctrl[C_H]
    # base state and F_n
    for k in range(M):
        for d in range(3):
            X0[k, d] = X[k, d]
            for e in range(3):
                D0[k, d, e] = D[k, d, e]
    for m in range(NY):
        for d in range(3):
            Y0[m, d] = Y[m, d]
    for k in range(M):
        for d in range(6):
            yjm1[k, d] = 0.0
    if ctrl[C_HAVEF0] == 0.0:
        worst, bend = chart_rhs(X0, D0, yjm1, t, motor, mat, ws, Xs, Ds, R, u, w, F0)
        marker_rates(Y0, Xs, ws, eps, mu_f, UY0)
        st[S_RHS] += 1
        ctrl[C_HAVEF0] = 1.0
        if not np.isfinite(_norm_free(F0, first)):
            return t, 1
        if worst > strain_bound:
            return t, 2
        if bend > bend_bound:
            return t, 3
    nrej_row = 0
    while t < t1:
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
                return t, 1
            continue
        # accept
        nrej_row = 0
        for k in range(M):
            for d in range(3):
                X[k, d] = Xs[k, d]
                X0[k, d] = Xs[k, d]
                for e in range(3):
                    D[k, d, e] = Ds[k, d, e]
                    D0[k, d, e] = Ds[k, d, e]
            for d in range(3):
                F0[k, d] = u[k, d]
                F0[k, d + 3] = w[k, d]
        if on:
            for d in range(6):
                F0[0, d] = 0.0
        if NY > 0:
            marker_rates(Yjm1, Xs, ws, eps, mu_f, UY0)
            for m in range(NY):
                for d in range(3):
                    Y[m, d] = Yjm1[m, d]
                    Y0[m, d] = Yjm1[m, d]
        st[S_STEPS] += 1
        st[S_DTMIN] = min(st[S_DTMIN], h)
        st[S_DTMAX] = max(st[S_DTMAX], h)
        st[S_ERR] = err
        t = tn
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
        if not np.isfinite(_norm_free(F0, first)):
            return t, 1
        if worst > strain_bound:
            return t, 2
        if bend > bend_bound:
            return t, 3
    return t, 0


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
        )
        self.ctrl = np.zeros(13)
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


class RKC2(Integrator):
    name = "rkc2"
    order = 2
    explicit = True
    adaptive = True
    summary = ("damped Runge-Kutta-Chebyshev (s ~ sqrt(h rho) stages), SO(3) chart, "
               "time.rtol/atol")

    def state(self, prob) -> _State:
        stt = prob.integrator_state
        if not isinstance(stt, _State):
            stt = _State(prob, prob.scene.time)
            prob.integrator_state = stt
        return stt

    def advance(self, prob, t0, t1, stats):
        stt = self.state(prob)
        if prob.hook_state != stt.hook_state:  # new material: new F_n and spectral radius
            stt.hook_state = prob.hook_state
            stt.ctrl[C_HAVEF0] = 0.0
            stt.ctrl[C_FRESH] = 0.0
            stt.ctrl[C_SINCE] = 25.0
        # the driver re-syncs the motor triad at t0; X, D are ours from the last call, but a
        # caller may have changed them: compare cheaply and restart F_n if so
        if stt.ctrl[C_HAVEF0] and not np.array_equal(stt.wk[0][1:], prob.X[1:]):
            stt.ctrl[C_HAVEF0] = 0.0
        st = stt.st
        st[:] = 0.0
        t, status = rkc_kernel(
            prob.X, prob.D, prob.Y, float(t0), float(t1), stt.ctrl, prob.motor_args(t0), prob.mat,
            prob.ws, prob.u, prob.w, prob.uy, prob.bounds, stt.wk, st,
        )
        stats.add(st[S_STEPS], st[S_RHS], st[S_REJ], st[S_DTMIN], st[S_DTMAX],
                  st[S_ERR] if st[S_STEPS] else math.nan)
        if st[S_RHOLAST] > 0:
            stt.rho_last = float(st[S_RHOLAST])
        stt.stages_max = max(stt.stages_max, int(st[S_SUSED]))
        stt.rho_evals += int(st[S_RHOEVALS])
        prob.last_strain = (0.0, 0.0)
        return (t1 if status == 0 else t), int(status)
