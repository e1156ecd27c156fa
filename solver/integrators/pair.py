"""The motor frame's lightly damped pair, carried exactly by rosw's steps (time.pair = "exact").

Why. In the frame turning with the motor, a tilt that stays nearly fixed in the
lab turns backwards at about Om = 2 pi omega: one complex pair lam, conj(lam)
of the Jacobian J (Table I: -345 +- 9252i 1/s) whose damping is small against
its frequency, |Re lam| << |Im lam|. A W-step resolves it (h |lam| <~ 0.5 at a
tip error of 1e-3 L) although everything else that is slow is strongly damped.

The step (solver.integrators.rosw). With v, w the right and left eigenvectors
(J v = lam v, w^H J = lam w^H, w^H v = 1) turned into the step's chart by T,
and F_0 the rates at the step's start, the pair's linear motion from there is

    s(tau) = 2 Re(a (e^(lam tau) - 1)),   a = (T v) (T w)^H F_0 / lam   (um, rad),

exact for the linearisation F_0 + J y: it is the motion of the pair coordinate
c = w^H y, c' = lam (c - c*), with c - c* = w^H F_0 / lam. The step integrates
u = y - s instead,

    u' = F(u + s(tau)) - s'(tau),   u(0) = 0,

with the same W-method, its stages taken at tau_i = alpha_i h, and ends at
y_(n+1) = u_(n+1) + s(h). The u-system depends on tau explicitly, so stage i
gets the Rosenbrock time term gamma_i h G_tau (Hairer & Wanner IV.7.25;
gamma_i the row sums of Gamma), G_tau = F'(0) s'(0) - s''(0) from one forward
difference of F per step (``_pair_time_derivative`` in rosw). Without it the
W-method's freedom in the matrix covers the slow, differential part but not
the stiff components, which follow the forcing through s(tau) quasi-statically
like an index-1 algebraic part: fixed steps then fell to order ~1-1.5 below
~1e-7 um (coarse scene, 2.4e-7, 1.4e-7, 5.0e-8 um at h = 2.5e-5, 1.25e-5,
6.25e-6 s; unchanged by a 1e-8 eigenvector residual, by the Jacobian's lam in
place of the secant and by float64 factors, while plain W-steps keep order 3
with A = 0.9 J or 1.2 J). To first order around the step's start
u' = (I - P) F_0 + J u (P = 2 Re(v w^H), the pair's projector): autonomous,
with no component along the pair, so only the other modes and the pair's
nonlinear terms set the step. Measured on Table I from the steady state at
1500 Hz displaced along the pair (norm 3.2 x amp), fixed steps of 2.5e-4 s over
0.5 ms: amp 0.01: 6.5e-8 L with the pair carried, 4.8e-4 L without; amp 0.1:
7.4e-5 against 4.8e-3 L; amp 1 (the tilt 0.1 of Table I): 6.0e-3 against
3.7e-3 L. With the pair carried the error grows at least like the square of
the amplitude (x1100 from amp 0.01 to 0.1, x81 from 0.1 to 1), without it
about linearly (x10, then saturated): what is left are the pair's own
nonlinear terms (a tilt is a rotation, not a displacement, in the chart).

When a step carries it (rosw's PAIR_MAX_TILT). The error ratio with/without
the pair is 1.4e-4 at amp 0.01, 0.015 at amp 0.1 (a tilt of ~0.015 rad; amp 1
is the relaxed state at 2 ms, 0.15 rad) and 1.6 at amp 1: it reaches 1 near
0.12 rad. Each step measures the pair's tilt, the largest |2 a_X| over the points
divided by their largest distance from the motor point
(``pair_setup``, pf[P_TILT], rad), and carries the pair only below 0.05 rad;
above it the step is a plain W-step (Table I at tilt 0.1 starts at 0.32 rad
and falls below 0.05 rad after ~5.5 ms). A new Jacobian while the tilt is
above 1.5 x that only turns v, w along (``PairTracker.carry``, no refinement:
the steps keep measuring with them but do not carry them).
Whole runs (Table I, 10 ms, outputs every 1 ms, in one process):

    tilt  rtol   pair   steps  rej  wall    err t_end  max over outputs
    0.01  1e-3   off     132    0   0.36 s  9.9e-4 L   1.2e-3 L
    0.01  1e-3   exact    37    2   0.46 s  3.7e-5 L   4.8e-4 L
    0.01  3e-4   exact    50    1   0.43 s  2.2e-5 L   1.6e-4 L
    0.01  1e-5   off     816    0   1.10 s  1.3e-5 L   1.3e-5 L
    0.01  1e-5   exact   139    2   0.65 s  5.7e-6 L   1.3e-5 L
    0.03  1e-3   exact   100    2   0.45 s  9.8e-5 L   6.6e-4 L
    0.03  3e-4   off     285    0   0.39 s  3.5e-4 L   3.9e-4 L
    0.03  1e-5   off    1226    0   1.23 s  1.2e-5 L   1.2e-5 L
    0.03  1e-5   exact   900    1   1.16 s  7.1e-6 L   1.0e-5 L
    0.1   1e-3   exact   215    3   0.48 s  3.9e-4 L   1.1e-3 L
    0.1   3e-4   off     408    3   0.53 s  4.2e-4 L   4.3e-4 L
    0.1   1e-5   off    1281    2   1.38 s  1.3e-5 L   1.9e-5 L
    0.1   1e-5   exact   949    5   1.40 s  1.3e-5 L   1.9e-5 L
    0     3e-2   off      16    0   0.15 s  2.9e-4 L   7.4e-3 L
    0     1e-3   off      75    0   0.24 s  2.9e-4 L   1.0e-3 L
    0     1e-5   off     460    0   0.56 s  1.3e-5 L   1.4e-5 L
    0     3e-2   exact    18    3   0.31 s  3.4e-5 L   7.8e-4 L
    0     1e-3   exact    23    2   0.38 s  1.5e-6 L   4.8e-4 L
    0     1e-5   exact    80    0   0.44 s  1.1e-6 L   5.1e-6 L

(one process per tilt; untilted, off errs by 2.9e-4 L at rtol 3e-2 and 1e-3
alike: its L-stable steps damp the small pair, which the error estimate does
not see). Where the pair is linear it saves 4-6x the steps and 10-200x the
error at the step ends (the dense output stays at the tolerance's level); at
tilt 0.1 the carried phase (after ~5.5 ms) about pays for the pair's upkeep
(its Krylov refinements and extra Jacobians, ~0.1-0.2 s). At the bending sweep's settings
(a = 0.005, 700 Hz, 80 ms, twirling) rtol 3e-4 takes 5.1 s with the pair and
4.9 s without. The stiff cases of `make stiff-cases` (2 ms, rtol 0.03) all
complete, with the same steps where the pair is too large to carry (all but
a x 10: 24 steps against 25), at up to
+1.2 s for the searches' complex LUs at M = 289 (0.03 s at M = 145, ~8x at
twice the points). Order: at fixed steps from the coarse tilt-0.01 scene of
tests/test_pair.py (1 ms), the pair carried errs by 1.2e-5, 1.3e-6, 1.2e-7,
1.0e-8 um at h = 5e-5, 2.5e-5, 1.25e-5, 6.25e-6 s (rates 3.2, 3.4, 3.6),
50-120x less than without it (5.9e-4, 7.7e-5, 9.8e-6, 1.2e-6 um, order 3).
Default "off": the searches and the upkeep (~0.1-0.2 s per 10-ms run at
M = 145) pay only where the pair is linear and carried.

lam along the run. The Jacobian's lam is taken at its base state; along the
trajectory the pair's frequency shifts with its amplitude. Each accepted step
keeps c_n = (T w)^H F_n; the next step uses the secant rate
log(c_(n+1) / c_n) / h_n (on the branch nearest the Jacobian's lam) when it is
within ``SECANT_WINDOW`` of the Jacobian's lam, else the Jacobian's.

Finding the pair (``PairTracker``), after each new Jacobian and its LU, once
the steps turn the pair noticeably (rosw's PAIR_MIN_TURN). The first time: the
LU of J - sigma I at sigma = i Om (complex64, LAPACK cgetrf via scipy), inverse
iteration for v and, with the conjugate transpose, for w (to a residual of
``INVERSE_RESIDUAL``, where the single-precision factors stall), then Olsen's
correction with float64 residuals (a Jacobi-Davidson step with the LU as its
preconditioner), delta = -K^-1 r + eps K^-1 v, eps such that w^H delta = 0,
r = J v - lam v; lam is the two-sided Rayleigh quotient w^H J v / w^H v. Later:
the last v, w turned into the new base, then Rayleigh-Ritz in the Krylov space
of the new W-matrix's own factors, span{x, W^-1 x, ..., W^-3 x} (x the real
and imaginary parts; W^-T for w), ``KRYLOV_CYCLES`` restarts; where that
leaves a residual |J v - lam v| / |lam| above ``RESIDUAL``, Olsen's correction
with the stored complex LU, and where that fails, a new LU at sigma = lam. The
pair is used when it is lightly damped (|Re lam| < ``DAMPING`` |Im lam|) and
found (residual below ``RESIDUAL``: 1e-2 gives the same steps and errors as
1e-4 on Table I, tilt 0.01); otherwise the steps are plain W-steps. Its
complex LUs and solves count in the run's lu_factorizations and linear_solves.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla
from numba import njit

from .chart import from_base, to_base

KRYLOV_BLOCKS = 4
KRYLOV_CYCLES = 2
INVERSE_ITERATIONS = 20
REFINE_ITERATIONS = 4
INVERSE_RESIDUAL = 3e-3  # where inverse iteration hands over to the refinement
RESIDUAL = 1e-2  # |J v - lam v| / |lam| of a pair that is used
DAMPING = 0.3  # |Re lam| / |Im lam| below which the pair is carried exactly
RETRY_S = 1e-3  # s: simulated time before a search that found no pair is repeated
SECANT_WINDOW = 0.1  # |lam_secant - lam_J| / |lam_J| within which the secant rate is used

# pf: the pair's scalars, shared by the kernels and the tracker
(P_ON, P_LR, P_LI, P_CPR, P_CPI, P_HP, P_HAVECP, P_JLR, P_JLI, P_CR, P_CI,
 P_DON, P_DLR, P_DLI, P_TILT, P_STALE) = range(16)
N_PF = 16
# P_D*: the pair of the last accepted step (dense output); P_TILT: the pair's amplitude as an
# angle (rad); P_STALE: v, w only turned into this Jacobian's base, not refined (measure only)


@njit(cache=True)
def _secant_rate(pf, cr, ci):
    """(Re, Im) of the pair's rate along the trajectory: log(c / c_prev) / h_prev on the
    branch nearest the Jacobian's lam when within SECANT_WINDOW of it, else the Jacobian's."""
    lr = pf[P_JLR]
    li = pf[P_JLI]
    if pf[P_HAVECP] > 0.0:
        pr = pf[P_CPR]
        pi_ = pf[P_CPI]
        hp = pf[P_HP]
        den = pr * pr + pi_ * pi_
        if den > 0.0 and cr * cr + ci * ci > 0.0:
            qr = (cr * pr + ci * pi_) / den
            qi = (ci * pr - cr * pi_) / den
            sr = 0.5 * np.log(qr * qr + qi * qi) / hp
            si = np.arctan2(qi, qr) / hp
            per = 2.0 * np.pi / hp
            si += per * np.round((li - si) / per)
            if np.hypot(sr - lr, si - li) < SECANT_WINDOW * np.hypot(lr, li):
                return sr, si
    return lr, li


@njit(cache=True)
def pair_setup(pf, PV, PW, PA, Q, F0, X0, first):
    """PA <- a = (T v) c / lam for this step (PA[0], PA[1]: real and imaginary parts,
    (M, 6), in the chart of the step's start; T = blockdiag(Q_k, Q_k)), with
    c = (T w)^H F0 the pair coordinate's rate (1/s times um or rad) and lam (1/s) the
    secant or the Jacobian's rate (``_secant_rate``), stored in pf; pf[P_TILT] <- the pair's
    tilt, max_k |2 a_X,k| / max_k |X0_k - X0_0| (rad), which decides whether the step carries
    it."""
    M = F0.shape[0]
    g = PA[1].reshape(6 * M)  # scratch for T^T F0 (PA is written below)
    to_base(Q, F0, g, first)
    cr = 0.0
    ci = 0.0
    for j in range(6 * (M - first)):
        cr += PW[0, j] * g[j]
        ci -= PW[1, j] * g[j]
    pf[P_CR] = cr
    pf[P_CI] = ci
    lr, li = _secant_rate(pf, cr, ci)
    pf[P_LR] = lr
    pf[P_LI] = li
    den = lr * lr + li * li
    dr = (cr * lr + ci * li) / den
    di = (ci * lr - cr * li) / den
    from_base(Q, PV[0], PA[0], first)  # T v (0 at the tethered point)
    from_base(Q, PV[1], PA[1], first)
    amp = 0.0
    reach = 0.0
    for k in range(first, M):
        for d in range(6):
            vr = PA[0, k, d]
            vi = PA[1, k, d]
            PA[0, k, d] = vr * dr - vi * di
            PA[1, k, d] = vr * di + vi * dr
        # the pair's tilt: its largest displacement over the rod's reach from the motor point
        ax = 0.0
        rx = 0.0
        for a in range(3):
            ax += PA[0, k, a] ** 2 + PA[1, k, a] ** 2
            rx += (X0[k, a] - X0[0, a]) ** 2
        amp = max(amp, 2.0 * np.sqrt(ax))
        reach = max(reach, np.sqrt(rx))
    pf[P_TILT] = amp / reach if reach > 0.0 else 0.0


@njit(cache=True)
def pair_accepted(pf, PA, PAp, h, on):
    """Keep this step's c for the next step's secant rate and its a, lam for dense output."""
    pf[P_DON] = 1.0 if on else 0.0
    if not on:
        return
    pf[P_CPR] = pf[P_CR]
    pf[P_CPI] = pf[P_CI]
    pf[P_HP] = h
    pf[P_HAVECP] = 1.0
    pf[P_DLR] = pf[P_LR]
    pf[P_DLI] = pf[P_LI]
    PAp[:, :, :] = PA


@njit(cache=True)
def pair_dense_coefficient(pf, th, hp, h00, h10, h01, h11):
    """(Re, Im) of kappa: the cubic Hermite interpolant of u = y - s (values 0, y_1 - s(hp),
    rates F_0 - s'(0), F_1 - s'(hp)) plus s(th hp) is the Hermite interpolant of y plus
    2 Re(a kappa), kappa = z(th hp) - h01 z(hp) - hp (h10 z'(0) + h11 z'(hp)),
    z(tau) = e^(lam tau) - 1 (h00 multiplies z(0) = 0)."""
    lr = pf[P_DLR]
    li = pf[P_DLI]
    e1 = np.exp(lr * hp)
    c1 = e1 * np.cos(li * hp)
    s1 = e1 * np.sin(li * hp)
    et = np.exp(lr * th * hp)
    kr = et * np.cos(li * th * hp) - 1.0 - h01 * (c1 - 1.0) - hp * (h10 * lr + h11 * (lr * c1 - li * s1))
    ki = et * np.sin(li * th * hp) - h01 * s1 - hp * (h10 * li + h11 * (lr * s1 + li * c1))
    return kr, ki


@njit(cache=True)
def pair_add(lr, li, PA, tau, Z, sign, rate):
    """Z += sign s(tau) (rate False) or sign s'(tau) (rate True) over (M, 6), with
    s(tau) = 2 Re(a (e^(lam tau) - 1)) and s'(tau) = 2 Re(a lam e^(lam tau))."""
    ex = np.exp(lr * tau)
    er = ex * np.cos(li * tau)
    ei = ex * np.sin(li * tau)
    if rate:
        zr = lr * er - li * ei
        zi = lr * ei + li * er
    else:
        zr = er - 1.0
        zi = ei
    zr *= 2.0 * sign
    zi *= 2.0 * sign
    for k in range(Z.shape[0]):
        for d in range(6):
            Z[k, d] += PA[0, k, d] * zr - PA[1, k, d] * zi


def _turn(Q, x, first, transpose=False):
    """T x (or T^T x) for a flat vector over the free points, T = blockdiag(Q_k, Q_k)."""
    Qf = Q[first:]
    if transpose:
        Qf = np.swapaxes(Qf, 1, 2)
    y = x.reshape(-1, 2, 3)
    return np.einsum("kab,kjb->kja", Qf, y).reshape(-1)


class PairTracker:
    """The pair near i Om of rosw's Jacobians over a run (module docstring) and the arrays
    that the kernel reads: pf (scalars), PV, PW (2, n: v and w, real and imaginary parts, in
    the Jacobian's base coordinates), PA (2, M, 6: the step's a), PAp (the last accepted
    step's a, for dense output), GT (M, 6: the step's G_tau) and gsum (gamma_i, the rows of
    the method's Gamma summed, 4)."""

    def __init__(self, M, first, gsum):
        n = 6 * (M - first)
        self.first = first
        self.arrays = (np.zeros(N_PF), np.zeros((2, n)), np.zeros((2, n)), np.zeros((2, M, 6)),
                       np.zeros((2, M, 6)), np.zeros((M, 6)), np.asarray(gsum, dtype=float))
        self.lu = None
        self.D_lu = np.zeros((M, 3, 3))  # the base triads of the stored LU
        self.D_base = np.zeros((M, 3, 3))  # the base triads of v, w
        self.v = self.w = None
        self.lam = complex(math.nan)
        self.residual = math.inf
        self.found = False
        self.retry_t = -math.inf
        self.omega = math.nan
        self.factorizations = 0
        self.solves = 0

    @property
    def on(self) -> bool:
        return bool(self.arrays[0][P_ON] > 0.0)

    def off(self):
        self.arrays[0][P_ON] = 0.0
        self.arrays[0][P_HAVECP] = 0.0

    @property
    def tilt(self) -> float:
        """The pair's amplitude as an angle (rad) at the last step that measured it."""
        return float(self.arrays[0][P_TILT])

    def carry(self, D, rotations):
        """Turn the last v, w into the new base D without refining them: the steps measure the
        pair's amplitude with them but do not carry it (P_STALE); False when there is no pair
        to turn."""
        if self.v is None or not self.on:
            return False
        self._publish(*self._turned(D, rotations), D, stale=True)
        return True

    def _turned(self, D, rotations):
        """The last v, w in the base D (T v, T w, T from the last base's triads to D's)."""
        Q = np.empty((D.shape[0], 3, 3))
        rotations(D, self.D_base, Q, self.first, True)
        return _turn(Q, self.v, self.first), _turn(Q, self.w, self.first)

    def _publish(self, v, w, D, stale):
        """Keep v, w (base D) and hand them to the kernel: PV = v, PW = w / conj(w^H v) (so
        that w^H v = 1); a new basis starts no secant across it."""
        self.v, self.w = v, w
        self.D_base[:] = D
        pf, PV, PW = self.arrays[:3]
        wn = w / np.conj(np.vdot(w, v))
        PV[0], PV[1] = v.real, v.imag
        PW[0], PW[1] = wn.real, wn.imag
        pf[P_HAVECP] = 0.0
        pf[P_STALE] = 1.0 if stale else 0.0

    def _factor(self, J, sigma, D):
        n = J.shape[0]
        A = J.astype(np.complex64)  # a preconditioner: the residuals are float64
        A.flat[:: n + 1] -= sigma
        self.lu = sla.lu_factor(A, overwrite_a=True, check_finite=False)
        self.D_lu[:] = D
        self.factorizations += 1

    def _solve(self, x, Q, trans=0):
        """K^-1 x (trans 0) or K^-H x (trans 2) with the stored LU, K turned into the current
        base by Q (the rotations from the LU's base)."""
        self.solves += 1
        y = _turn(Q, x, self.first, transpose=True).astype(np.complex64)
        y = sla.lu_solve(self.lu, y, trans=trans, check_finite=False)
        return _turn(Q, y.astype(np.complex128), self.first)

    def _inverse_iteration(self, J, Q, v, w):
        """Inverse iteration with the stored LU until the residual is below INVERSE_RESIDUAL
        (at most INVERSE_ITERATIONS); returns (v, w, lam, residual)."""
        for it in range(INVERSE_ITERATIONS):
            v = self._solve(v, Q)
            v /= np.linalg.norm(v)
            w = self._solve(w, Q, trans=2)
            w /= np.linalg.norm(w)
            if it % 2 == 1:
                lam, res = _rayleigh(J, v, w)
                if res < INVERSE_RESIDUAL:
                    break
        return v, w, lam, res

    def _refine(self, J, Q, v, w):
        """Olsen's correction for v and w with the stored LU; returns (v, w, lam, residual)."""
        lam, res = _rayleigh(J, v, w)
        for _ in range(REFINE_ITERATIONS):
            if res < RESIDUAL:
                break
            r = _matvec(J, v) - lam * v
            Kr, Kv = self._solve(r, Q), self._solve(v, Q)
            v = v - Kr + (np.vdot(w, Kr) / np.vdot(w, Kv)) * Kv
            rw = _matvec(J.T, w) - np.conj(lam) * w
            Kr, Kw = self._solve(rw, Q, trans=2), self._solve(w, Q, trans=2)
            w = w - Kr + (np.vdot(v, Kr) / np.vdot(v, Kw)) * Kw
            v /= np.linalg.norm(v)
            w /= np.linalg.norm(w)
            lam, res = _rayleigh(J, v, w)
        return v, w, lam, res

    def _krylov(self, J, wsolve, v0, trans):
        """Rayleigh-Ritz for the pair in span{x, W^-1 x, ..., W^-k x} (x the real and imaginary
        parts of v0; W^-T for the left vector when trans): (x, theta, residual), theta the
        Ritz value nearest the expected lam, with J (J^T when trans)."""
        Jop = J.T if trans else J
        blocks = [np.stack([v0.real, v0.imag], axis=1)]
        for _ in range(KRYLOV_BLOCKS - 1):
            b = blocks[-1]
            blocks.append(np.stack([wsolve(b[:, 0], trans), wsolve(b[:, 1], trans)], axis=1))
            self.solves += 2
        V, _ = np.linalg.qr(np.concatenate(blocks, axis=1))
        B = V.T @ (Jop @ V)
        th, Y = np.linalg.eig(B)
        target = self.lam  # _krylov refines a pair that was found
        if trans:
            target = np.conj(target)
        k = int(np.argmin(np.abs(th - target)))
        x = V @ Y[:, k]
        x /= np.linalg.norm(x)
        res = float(np.linalg.norm(_matvec(Jop, x) - th[k] * x) / abs(th[k]))
        return x, th[k], res

    def update(self, J, D, omega, rotations, wsolve, t):
        """The pair of the new Jacobian J (base triads D) at motor frequency
        omega (Hz) and time t (s): the last pair turned into this base and refined in a
        Krylov space of the new W (``_krylov``, KRYLOV_CYCLES); where that leaves a residual
        above RESIDUAL, Olsen's correction with the stored complex LU, and where that fails
        too a new LU at lam. A fresh search (the first, after a change of omega, or after a
        search that found no lightly damped pair) takes a new LU at i Om; one that finds none
        is not repeated for RETRY_S of simulated time (the steps are plain W-steps).
        rotations(D_new, D_old, Q, first, on) fills Q_k = D_new,k^T D_old,k; wsolve(x, trans)
        applies W^-1 (W^-T) of the new W-matrix's LU. Returns (used, lam, residual)."""
        fresh = self.v is None or omega != self.omega or not self.found
        if fresh and omega == self.omega and t < self.retry_t:
            self.off()
            return False, self.lam, self.residual
        Q = np.empty((D.shape[0], 3, 3))
        res = math.inf
        if not fresh:
            v, w = self._turned(D, rotations)
            for _ in range(KRYLOV_CYCLES):  # restarted from the Ritz vectors
                v, lam, res_v = self._krylov(J, wsolve, v, False)
                self.lam = lam
                w, _, res_w = self._krylov(J, wsolve, w, True)
                res = max(res_v, res_w)
                if res < RESIDUAL:
                    break
            if res >= RESIDUAL and self.lu is not None:
                rotations(D, self.D_lu, Q, self.first, True)
                v, w, lam, res = self._refine(J, Q, v, w)
        if res >= RESIDUAL:
            if fresh:
                rng = np.random.default_rng(0)
                v = rng.standard_normal(J.shape[0]) + 0j
                w = rng.standard_normal(J.shape[0]) + 0j
            self._factor(J, 2j * math.pi * omega if fresh else self.lam, D)
            rotations(D, D, Q, self.first, False)  # identity: the LU is in this base
            v, w, lam, res = self._inverse_iteration(J, Q, v, w)
            # the complex64 factors stall inverse iteration near 1e-3: float64 residuals
            # (Olsen's correction) polish it
            v, w, lam, res = self._refine(J, Q, v, w)
        self.omega, self.lam, self.residual = omega, lam, res
        self._publish(v, w, D, stale=False)
        ok = res < RESIDUAL and abs(lam.real) < DAMPING * abs(lam.imag)
        self.found = ok
        if not ok:
            self.retry_t = t + RETRY_S
        pf = self.arrays[0]
        pf[P_ON] = 1.0 if ok else 0.0
        pf[P_JLR], pf[P_JLI] = lam.real, lam.imag  # each step's lam starts from it (pair_setup)
        return ok, lam, res


def _matvec(J, x):
    """J x for real J and complex x (two real products: J @ x would copy J to complex)."""
    return J @ x.real + 1j * (J @ x.imag)


def _rayleigh(J, v, w):
    """(lam = w^H J v / w^H v, |J v - lam v| / (|lam| |v|))."""
    Jv = _matvec(J, v)
    lam = np.vdot(w, Jv) / np.vdot(w, v)
    return lam, float(np.linalg.norm(Jv - lam * v) / (abs(lam) * np.linalg.norm(v)))
