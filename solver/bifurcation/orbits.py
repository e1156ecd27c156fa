"""Periodic orbits in the motor's frame: the flow map, shooting, Floquet multipliers.

The frame. In the frame that turns with the motor (Omega = 2 pi omega e_z) the rod's
dynamics is autonomous (issue 10): with the motor triad fixed at its t = 0 value, the free
points move at G_X = u - Omega x X and their triads turn at w - Omega. At t = 0 that frame
and the lab coincide, so a state given at t = 0 is the same array in both.

The state. Everything is written in the chart of solver.integrators.chart about a
reference state (X_r, D_r) (the steady state at HB, in practice): y (M, 6) with
y[k, :3] = X_k - X_r,k (um) and y[k, 3:] = phi_k (rad), D_k = R(phi_k) D_r,k; point 0
(tethered) has no degrees of freedom, so the unknowns are y[1:].ravel() (6 n, n = M - 1).

The flow map Phi_T. A fixed-step Rosenbrock method in the motor frame (``flow``): the
ROS34PW2 W-method of Rang & Angermann (BIT 45, 2005; order 3, L-stable, stiffly accurate:
the stiff Floquet multipliers come out ~0), each step in the chart about the step's
starting state, with the dense motor-frame Jacobian (solver.jacobian.motor_frame_jacobian)
rebuilt REBUILDS (12) times per flow and, in between, turned with each point's triad: the
solve uses T W^-1 T^T, T = blockdiag(Q_k, Q_k) with Q_k the rotation from point k's triad at
the rebuild to its current one (as solver.integrators.rosw), which costs two small rotations
per point and keeps the LU. A W-method keeps order 3 with any matrix, but its stiff accuracy
needs the matrix close to J: the triads swing by tenths of a radian per period in this frame,
and unturned, a Jacobian 4 of 96 steps old put an error of 1.1e-2 on a period of the
47-degree whirling orbit (1.4e-3 turned, 2.9e-4 turned at 192 steps; 8 steps unturned
diverged). Why not the lab-frame integrators: a shooting Newton differences
the flow (Jacobian-vector products by finite differences), and an adaptive step controller
(stage counts, rejections) makes the computed flow a non-smooth function of the initial
state at the level of its tolerance; a fixed number of steps per period makes Phi_T smooth in
(x, T, parameter), so the differences are clean down to ~1e-9 relative. Its accuracy is
measured by halving the step (``flow_error``); the default of 64 steps per period is chosen
by that measurement (module ``continuation`` reports it per branch).

Shooting (``shoot``). Unknowns z = (y, T, p) (p the continuation parameter, motor frequency in
Hz by default, or any scene key), equations

    r(z)  = chart_r(Phi_T(x(y); p)) - y = 0              (6 n)
    g . (y - y_g) = 0                                     (phase: a section through y_g)
    k . z - c = 0                                         (one linear condition: p fixed,
                                                           the amplitude fixed, or the
                                                           pseudo-arclength equation)

by Newton-Krylov: GMRES on the bordered Jacobian, whose products are one flow each (forward
differences of the flow, relative step ``FD_REL``; those flows reuse the LU factors of
the base flow at the iterate, ``MotorFlow.flow(lus=...)``), right-preconditioned (optional) by the
bordered matrix with exp(J_ss T) - I in place of the monodromy minus I (J_ss the dense
motor-frame Jacobian at the reference); the T and p columns of that matrix are exact (the
rate at Phi_T, and one flow). The residual reported is the rms of r over the 6 n components
(um and rad mixed: both are O(1) per unit of the rod's size here).

Floquet multipliers (``floquet``): Arnoldi (scipy.sparse.linalg.eigs, ARPACK) on the
monodromy as a LinearOperator (one flow per product); the trivial multiplier (the phase
direction, ~1) is identified by the overlap of its vector with the flow direction and left
out of the stability decision. Stable: every other multiplier inside the unit circle.

Public API
----------
MotorFlow(scene, param="motor.frequency", value=None): the compiled problem at a parameter
    value; .rates(X, D) (M, 6), .jacobian(X, D), .flow(X, D, T, steps, record) -> (X, D, traj),
    .at(value) -> a MotorFlow at another parameter value (same reference), .chart / .state.
PeriodicOrbit: the dataclass of one converged orbit (state, T, parameter, residual, cost, ...).
shoot(mf_at, z0, ref, phase, k, c, ...) -> (z, info): the Newton-Krylov solve.
floquet(mf, ref, y, T, steps, nev, base_flow=None) -> (multipliers, trivial index, flows).
orbit_measures(mf, traj) -> dict: axis angle (max/min), amplitude in um along the orbit,
    and how near the orbit comes to the rod's strain limits (strain_extremes).
OrbitError: a shooting that fails (Newton stalls, the flow diverges) with a one-line reason.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla
from numba import njit

from ..config import ConfigError, Scene
from ..elastic import strains_of
from ..integrators.chart import chart_state, jinv_apply
from ..integrators.rosw import TABLEAU, frame_rotations, lin_of, transformed, w_solve
from ..jacobian import motor_frame_jacobian
from ..observables import axis_curvature, axis_direction, axis_first_point, axis_window, helical_axis
from ..rhs import divergence_code, rhs
from ..rotations import relative_quaternion
from .frame import MotorFrame, value_of, with_value

NEAR_ONE = 0.05  # multipliers within this of 1 are the trivial one's partners (floquet)
FD_REL = 1e-7  # relative step of the flow differences (shoot: of rms y + 1e-3; floquet below)
FLOQUET_SCALE = 1.0  # the Floquet products' step is FD_REL x max(rms y, this) (um, rad)
REUSE_CONTRACTION = 0.01  # reused factors in the products while Newton contracts this fast
STEPS_PER_PERIOD = 64  # fixed Rosenbrock steps per period (measured: module doc, report)
REBUILDS = 12  # Jacobian rebuilds per flow (period): every max(1, round(steps / 12)) steps
COROT = True  # turn the frozen Jacobian with each point's triad (rosw's T J_r T^T)

# ROS34PW2 in the transformed form (Hairer & Wanner IV.7), the tableau of rosw
A_TR, C_TR, M_TR, _, _ = transformed()
GAMMA = TABLEAU["gamma"]


def refresh_steps(steps: int) -> int:
    """Steps between Jacobian rebuilds inside a flow of ``steps`` steps (REBUILDS per flow)."""
    return max(1, round(int(steps) / REBUILDS))


class OrbitError(ConfigError):
    """A periodic-orbit computation that cannot go on (one-line message)."""


# ---- kernels -----------------------------------------------------------------------------

@njit(cache=True, error_model="numpy")
def mf_rates(X0, D0, y, motor, mat, ws, Xs, Ds, R, u, w, F, Om):
    """F (M, 6) <- motor-frame chart rates at y about (X0, D0); returns (finite, worst, bend)."""
    chart_state(X0, D0, y, Xs, Ds, R)
    worst, bend = rhs(Xs, Ds, 0.0, motor, mat, ws, u, w)
    M = X0.shape[0]
    s = 0.0
    for k in range(1, M):
        F[k, 0] = u[k, 0] + Om * Xs[k, 1]
        F[k, 1] = u[k, 1] - Om * Xs[k, 0]
        F[k, 2] = u[k, 2]
        jinv_apply(y[k, 3], y[k, 4], y[k, 5], w[k, 0], w[k, 1], w[k, 2] - Om, F, k)
        for d in range(6):
            s += F[k, d] * 0.0
    for d in range(6):
        F[0, d] = 0.0
    return s == 0.0, worst, bend


@njit(cache=True, error_model="numpy")
def log_chart(Xr, Dr, X, D, y):
    """y (M, 6) <- chart coordinates of (X, D) about (Xr, Dr) (rotation vectors in [0, pi])."""
    q = np.empty(4)
    for k in range(X.shape[0]):
        for d in range(3):
            y[k, d] = X[k, d] - Xr[k, d]
        relative_quaternion(Dr[k], D[k], q)
        s = np.sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        if s < 1e-8:
            f = 2.0 / q[0] * (1.0 - s * s / (3.0 * q[0] * q[0]))
        else:
            f = 2.0 * np.arctan2(s, q[0]) / s
        y[k, 3] = f * q[1]
        y[k, 4] = f * q[2]
        y[k, 5] = f * q[3]


def chart_coords(Xr, Dr, X, D) -> np.ndarray:
    """The free-coordinate vector (6 n) of (X, D) about (Xr, Dr): log_chart over the points
    past the tethered one."""
    y = np.empty((X.shape[0], 6))
    log_chart(Xr, Dr, X, D, y)
    return y[1:].ravel().copy()


# ---- the problem in the motor's frame ----------------------------------------------------

def scene_with(scene: Scene, key: str, value: float) -> Scene:
    """The scene with one key set (section.key; solver.bifurcation.frame.with_value)."""
    try:
        return with_value(scene, key, float(value))
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


class MotorFlow:
    """The flow of the rod in the frame that turns with the motor, at one parameter value.

    param is a scene key ("motor.frequency" by default, Hz); the frame turns at the scene's
    motor frequency (a constant: one schedule entry). Built on
    solver.bifurcation.frame.MotorFrame (its material, motor and workspace arguments).
    """

    def __init__(self, scene: Scene, param: str = "motor.frequency", value: float | None = None,
                 steps: int = STEPS_PER_PERIOD, refresh: int | None = None,
                 corot: bool = COROT):
        if value is not None:
            scene = scene_with(scene, param, value)
        if not scene.motor.enabled:
            raise ConfigError("motor.enabled: periodic orbits in the motor's frame need the motor on")
        try:
            self.frame = MotorFrame(scene)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        self.scene = scene
        self.param = param
        self.value = float(_get_key(scene, param))
        fr = self.frame
        self.omega = fr.omega_hz
        self.Om = fr.Om
        self.body = fr.prob.body
        self.M = fr.M
        self.n = fr.n
        self.mat = fr.mat
        self.motor = fr.motor
        self.bounds = (scene.limits.strain_bound, scene.limits.bend_bound)
        self.ws = fr.ws
        self.steps = int(steps)
        self.refresh = refresh_steps(self.steps) if refresh is None else int(refresh)
        self.corot = bool(corot)
        self._Xs = np.empty((self.M, 3))
        self._Ds = np.empty((self.M, 3, 3))
        self._R = np.empty((3, 3))
        self._u = np.empty((self.M, 3))
        self._w = np.empty((self.M, 3))
        self.window = axis_window(scene.rod.pitch, scene.rod.ds)
        self.first = axis_first_point(self.M, self.body.n_hook, scene.rod.ds, scene.rod.ramp,
                                      scene.rod.radius, self.window, scene.initial.shape == "helix")
        self.flows = 0  # flow maps computed (the cost unit)
        self.rhs_evals = 0
        self.jac_builds = 0

    def at(self, value: float) -> MotorFlow:
        """The same problem at another parameter value (the counters are shared by the caller)."""
        return MotorFlow(self.scene, self.param, value, self.steps, self.refresh, self.corot)

    # ---- states ------------------------------------------------------------------------
    def initial_state(self):
        """The scene's initial state at t = 0 (motor triad on point 0)."""
        return self.body.X0.copy(), self.body.D0.copy()

    def state(self, Xr, Dr, yflat):
        """(X, D) of the free-coordinate vector yflat (6 n) about (Xr, Dr)."""
        y = np.zeros((self.M, 6))
        y[1:] = yflat.reshape(self.n, 6)
        X = np.empty_like(Xr)
        D = np.empty_like(Dr)
        chart_state(Xr, Dr, y, X, D, self._R)
        return X, D

    def chart(self, Xr, Dr, X, D):
        """The free-coordinate vector (6 n) of (X, D) about (Xr, Dr)."""
        return chart_coords(Xr, Dr, X, D)

    def flow_direction(self, Xr, Dr, y):
        """The unit motor-frame rate (6 n) at chart point y about (Xr, Dr): the phase
        section's normal through that state."""
        f = self.frame.residual_chart(Xr, Dr, y)
        return f / (np.linalg.norm(f) + 1e-300)

    # ---- rates and Jacobian ------------------------------------------------------------
    def rates_chart(self, X0, D0, y, F):
        """F (M, 6) <- motor-frame rates at chart point y (M, 6) about (X0, D0); status code."""
        fin, worst, bend = mf_rates(X0, D0, y, self.motor, self.mat, self.ws, self._Xs, self._Ds,
                                    self._R, self._u, self._w, F, self.Om)
        self.rhs_evals += 1
        return divergence_code(fin, worst, bend, self.bounds[0], self.bounds[1])

    def rates(self, X, D):
        """The motor-frame rates (6 n) at (X, D) (chart about the state itself)."""
        F = np.zeros((self.M, 6))
        self.rates_chart(X, D, np.zeros((self.M, 6)), F)
        return F[1:].ravel().copy()

    def jacobian(self, X, D):
        """Dense motor-frame Jacobian (6 n x 6 n) at (X, D), chart about (X, D)."""
        J = np.empty((6 * self.n, 6 * self.n))
        Dc = D.copy()
        motor_frame_jacobian(X, Dc, 0.0, self.motor, self.mat, self.ws, J, self.omega)
        self.jac_builds += 1
        return J

    # ---- the flow map ------------------------------------------------------------------
    def _factor(self, X, D, h):
        """The solve tuple (rosw.lin_of) of W = I/(gamma h) - J at (X, D): getrf of W^T in
        place in the F-ordered transpose of the C-ordered matrix (as rosw.factor)."""
        W = self.jacobian(X, D)
        np.negative(W, out=W)
        W[np.diag_indices_from(W)] += 1.0 / (GAMMA * h)
        lu, piv = sla.lu_factor(W.T, overwrite_a=True, check_finite=False)
        return lin_of(lu, (piv + 1).astype(np.int32))

    def flow(self, X, D, T, steps=None, record=False, lus=None, keep=None):
        """(X_T, D_T, traj): the motor-frame state after time T from (X, D).

        Fixed-step ROS34PW2 with ``steps`` steps (default self.steps) and the dense Jacobian
        rebuilt every self.refresh steps. traj: the list of states (X, D) at the step
        boundaries when record, else None. Raises OrbitError if the flow diverges.
        lus: the LU factors of an earlier flow (``keep``: a list that receives this flow's),
        used instead of new Jacobians: a W-method keeps its order with any matrix, so the
        flows of a Jacobian-vector product reuse those of the base flow (no Jacobian, no
        LU: about a fifth of the cost at M = 145).
        """
        steps = self.steps if steps is None else int(steps)
        if not (T > 0.0 and math.isfinite(T)):
            raise OrbitError(f"flow: the period must be positive and finite, got {T!r} s")
        h = T / steps
        M = self.M
        X = np.ascontiguousarray(X, dtype=float).copy()
        D = np.ascontiguousarray(D, dtype=float).copy()
        traj = [(X.copy(), D.copy())] if record else None
        U = np.zeros((4, M, 6))
        F = np.zeros((M, 6))
        ys = np.zeros((M, 6))
        Xn = np.empty_like(X)
        Dn = np.empty_like(D)
        rb = np.zeros((M, 6))
        Q = np.empty((M, 3, 3))
        lin = Db = None
        for step in range(steps):
            if step % self.refresh == 0:
                if lus is not None:
                    lin, Db = lus[step // self.refresh]
                else:
                    lin, Db = self._factor(X, D, h), D.copy()
                    if keep is not None:
                        keep.append((lin, Db))
            # Q_k turns the triad at the build into the current one: W^-1 -> T W^-1 T^T
            frame_rotations(D, Db, Q, 1, self.corot)
            for i in range(4):
                ys[:] = 0.0
                for j in range(i):
                    if A_TR[i, j] != 0.0:
                        ys += A_TR[i, j] * U[j]
                code = self.rates_chart(X, D, ys, F)
                if code:
                    raise OrbitError(f"the flow diverged at t = {step * h:.4g} s of a period "
                                     f"{T:.4g} s (status {code})")
                rb[:] = F
                for j in range(i):
                    if C_TR[i, j] != 0.0:
                        rb += (C_TR[i, j] / h) * U[j]
                w_solve(lin, Q, rb, U[i], 1)
            ys[:] = 0.0
            for i in range(4):
                ys += M_TR[i] * U[i]
            chart_state(X, D, ys, Xn, Dn, self._R)
            X, Xn = Xn, X
            D, Dn = Dn, D
            if record:
                traj.append((X.copy(), D.copy()))
        if not np.all(np.isfinite(X)):
            raise OrbitError(f"the flow diverged (non-finite state) over a period {T:.4g} s")
        self.flows += 1
        return X, D, traj

    def axis_angle(self, X) -> float:
        """Axis angle (degree) of a state (solver.observables; the same in both frames)."""
        e = axis_direction(helical_axis(X, self.first, self.window))
        return float(np.degrees(np.arccos(np.clip(e[2], -1.0, 1.0))))


class FrameCache:
    """p -> MotorFlow(scene, param, p, steps), the last few kept: a shooting Newton or a
    continuation visits a few parameter values at a time (the callable shoot() takes)."""

    def __init__(self, scene: Scene, param: str = "motor.frequency",
                 steps: int = STEPS_PER_PERIOD, keep: int = 5):
        self.scene, self.param, self.steps, self.keep = scene, param, int(steps), keep
        self._frames: dict = {}

    def __call__(self, p) -> MotorFlow:
        key = float(p)
        if key not in self._frames:
            if len(self._frames) >= self.keep:
                self._frames.clear()
            self._frames[key] = MotorFlow(self.scene, self.param, key, steps=self.steps)
        return self._frames[key]

    def own(self) -> MotorFlow:
        """The flow at the scene's own parameter value (kept like the others)."""
        mf = MotorFlow(self.scene, self.param, None, steps=self.steps)
        self._frames[mf.value] = mf
        return mf


def _get_key(scene: Scene, key: str) -> float:
    sec, _, name = key.partition(".")
    if not name or not hasattr(scene, sec) or not hasattr(getattr(scene, sec), name):
        if key != "motor.frequency":
            raise ConfigError(f"{key}: not a scene key (see `whirl schema`)")
    try:
        v = value_of(scene, key)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        raise ConfigError(f"{key}: not a numeric scene key")
    return float(v)


# ---- shooting ----------------------------------------------------------------------------

class FlowCache:
    """Phi at the current Newton iterate and products with its derivative (counts flows)."""

    def __init__(self, frames, ref, steps):
        self.frames = frames  # callable p -> MotorFlow
        self.Xr, self.Dr = ref
        self.steps = steps
        self.flows = 0

    def residual(self, z, record=False, lus=None, keep=None):
        """r(z) = chart(Phi_T(x(y))) - y, and the trajectory if record (flow's lus/keep)."""
        y, T, p = z[:-2], z[-2], z[-1]
        mf = self.frames(p)
        X, D = mf.state(self.Xr, self.Dr, y)
        X1, D1, traj = mf.flow(X, D, T, self.steps, record, lus=lus, keep=keep)
        self.flows += 1
        return mf.chart(self.Xr, self.Dr, X1, D1) - y, (X1, D1), traj


@dataclass
class ShootInfo:
    newton: int = 0
    gmres: list = field(default_factory=list)  # GMRES iterations per Newton step
    flows: int = 0
    residuals: list = field(default_factory=list)  # rms r per Newton iterate
    wall_s: float = 0.0
    converged: bool = False
    message: str = ""
    base_flow: tuple | None = None  # (LU factors, (X_T, D_T)) of the flow at the solution


def rms(v) -> float:
    v = np.asarray(v)
    return float(np.sqrt(np.mean(v * v))) if v.size else 0.0


def shoot(frames, z0, ref, phase, k, c, *, steps=STEPS_PER_PERIOD, tol=1e-8, max_newton=12,
          gmres_rtol=1e-3, gmres_max=120, precond=None, damping=True, log=None,
          reuse_lu=None):
    """Newton-Krylov for a periodic orbit: z = (y (6 n), T, p) from z0.

    frames(p) -> MotorFlow at parameter p; ref = (X_r, D_r) the chart's reference state;
    phase = (g, y_g): the section g . (y - y_g) = 0; k (6n + 2), c: the extra equation
    k . z = c. precond: None or a callable z -> dense (6n+2)^2 approximate Jacobian (its LU
    right-preconditions GMRES). tol: on the rms of r (um / rad). Returns (z, info, traj)
    with traj the recorded orbit at the solution. Raises OrbitError when Newton fails.
    reuse_lu: the Newton iterations (from the first) whose Jacobian-vector flows reuse the
    base flow's LU factors; later ones build their own (exact products: Newton converges
    quadratically again, each product ~1.8x dearer at M = 145, 192 steps). None: adaptive,
    reuse while every Newton step has cut the residual by at least REUSE_CONTRACTION
    (the products with reused factors miss the factors' own dependence on the state, so
    far from HB their Newton converges linearly), fresh factors from then on.
    """
    t0 = _time.perf_counter()
    cache = FlowCache(frames, ref, steps)
    g, yg = phase
    z = np.array(z0, dtype=float)
    info = ShootInfo()
    N = z.size

    def full_residual(zz):
        # recorded, so that the accepted iterate's flow serves as the orbit's (trajectory,
        # factors, end state) without one more flow
        lus = []
        r, end, traj = cache.residual(zz, record=True, keep=lus)
        return np.concatenate([r, [g @ (zz[:-2] - yg), k @ zz - c]]), r, (lus, end, traj)

    Fz, r, base = full_residual(z)
    info.residuals.append(rms(r))
    scale = np.ones(N)
    scale[-2] = max(abs(z[-2]), 1e-12)
    scale[-1] = max(abs(z[-1]), 1e-12)
    while True:
        if log:
            log(f"  newton {info.newton}: |r| = {info.residuals[-1]:.3e}, T = {z[-2]:.6g} s, "
                f"p = {z[-1]:.8g}")
        eq_ok = abs(Fz[-2]) <= 1e3 * tol * max(np.linalg.norm(g), 1e-300) + 1e-14 and \
            abs(Fz[-1]) <= 1e-8 * (np.abs(k) @ np.abs(z) + 1e-300) + 1e-12
        if info.residuals[-1] <= tol and eq_ok:
            info.converged = True
            break
        if info.newton >= max_newton:
            break
        # J dz (forward differences of the flow about z, in scaled unknowns)
        base_r = Fz[:-2]
        # the products' factors: the base flow's (reuse_lu rule, see the docstring) or fresh
        if reuse_lu is None:
            res = info.residuals
            fast = all(b <= REUSE_CONTRACTION * a for a, b in zip(res[:-1], res[1:]))
        else:
            fast = info.newton < reuse_lu
        use = base[0] if fast else None

        def matvec(v, z=z, base_r=base_r, use=use):
            dz = v * scale
            nrm = np.linalg.norm(dz[:-2]) + abs(dz[-2]) / scale[-2] * 1e-3 + \
                abs(dz[-1]) / scale[-1] * 1e-3
            if nrm == 0.0:
                return np.zeros(N)
            eps = FD_REL * (np.linalg.norm(z[:-2]) / math.sqrt(N) + 1e-3) / nrm
            rp, _, _ = cache.residual(z + eps * dz, lus=use)
            out = np.empty(N)
            out[:-2] = (rp - base_r) / eps
            out[-2] = g @ dz[:-2]
            out[-1] = k @ dz
            return out

        Aop = spla.LinearOperator((N, N), matvec=matvec, dtype=float)
        its = [0]

        def count(_, its=its):
            its[0] += 1

        rhs_v = -Fz
        if precond is not None:
            P = precond(z) * scale[None, :]
            lu = sla.lu_factor(P, check_finite=False)

            def pmat(v, lu=lu):
                return sla.lu_solve(lu, v, check_finite=False)

            Pop = spla.LinearOperator((N, N), matvec=pmat, dtype=float)
            # right preconditioning: solve (A P^-1) w = b, v = P^-1 w
            APop = spla.LinearOperator((N, N), matvec=lambda w: matvec(pmat(w)), dtype=float)
            w, _ = spla.gmres(APop, rhs_v, rtol=gmres_rtol, atol=0.0, restart=gmres_max,
                              maxiter=1, callback=count, callback_type="pr_norm")
            v = Pop.matvec(w)
        else:
            v, _ = spla.gmres(Aop, rhs_v, rtol=gmres_rtol, atol=0.0, restart=gmres_max,
                              maxiter=1, callback=count, callback_type="pr_norm")
        info.gmres.append(its[0])
        dz = v * scale
        # damped update: halve until the residual decreases
        lam = 1.0
        old = np.linalg.norm(Fz[:-2])
        for _ in range(6 if damping else 1):
            try:
                Fn, rn, base_n = full_residual(z + lam * dz)
            except OrbitError:
                Fn, rn, base_n = None, None, None
            if Fn is not None and (np.linalg.norm(Fn[:-2]) < old or not damping):
                break
            lam *= 0.5
        else:
            Fn = None
        info.newton += 1
        if Fn is None:
            info.message = (f"Newton stalled at |r| = {info.residuals[-1]:.3e} after "
                            f"{info.newton} iterations (no decrease along the GMRES step)")
            break
        z = z + lam * dz
        Fz, r, base = Fn, rn, base_n
        info.residuals.append(rms(r))
    info.flows = cache.flows
    info.wall_s = _time.perf_counter() - t0
    if not info.converged:
        if not info.message:
            info.message = (f"Newton did not converge in {info.newton} iterations "
                            f"(|r| = {info.residuals[-1]:.3e} > {tol:.1e})")
        raise OrbitError(info.message)
    info.base_flow = base[:2]
    return z, info, base[2]


def shoot_from(frames, z0, ref, k, c, **kw):
    """shoot() with the phase section through z0's own state along its flow direction (the
    section every orbit solve here uses), and the one linear condition k . z = c."""
    y0 = z0[:-2]
    g = frames(z0[-1]).flow_direction(ref[0], ref[1], y0)
    return shoot(frames, z0, ref, (g, y0), k, c, **kw)


def fixed_parameter(n6: int) -> np.ndarray:
    """k of the extra condition k . z = p that fixes the parameter (z = (y (n6), T, p))."""
    k = np.zeros(n6 + 2)
    k[-1] = 1.0
    return k


# ---- Floquet multipliers -----------------------------------------------------------------

def floquet(mf: MotorFlow, ref, y, T, steps=STEPS_PER_PERIOD, nev=6, tol=1e-6,
            base_flow=None, fresh=True, v0=None, vectors=None, eigvecs=None):
    """The nev largest Floquet multipliers of the orbit through chart point y (about ref).

    base_flow: (factors, (X_T, D_T)) of the flow from y already computed (shoot's
    ShootInfo.base_flow), else one more flow computes them.

    fresh: each product M v = (Phi_T(y + eps v) - Phi_T(y)) / eps builds its own Jacobians
    and LU factors along the perturbed flow (the derivative of the map whose fixed point the
    orbit is); False reuses the base flow's factors (about a fifth cheaper per product at
    M = 145, but that differentiates a map with frozen matrices, whose derivative differs
    from Phi_T's: measured on the 67-degree orbit of branch_coarse.toml, the trivial
    multiplier 1.0024 reused against 1.00000 fresh and the unstable one 1.0156 against
    1.0218; on the whirling scene's overwhirled orbit at 1350 Hz, |M f - f| / |f| along the
    flow direction f is 0.062 reused against 0.0085 fresh). The shooting Newton may reuse
    them (its fixed point is unchanged); the multipliers may not.
    v0: ARPACK's start vector (default a fixed random one); a previous orbit's dominant
    vectors make a branch's Arnoldi runs shorter. vectors: a list that receives the real
    start vector for the next orbit (the sum of the real and imaginary parts of the
    eigenvectors, which spans the dominant subspace). eigvecs: a list that receives the
    eigenvectors themselves, (N, nev) complex in chart coordinates about ref, columns in the
    order of mu (M V[:, i] = mu[i] V[:, i], but for a pair re-split at the trivial one, below:
    the directions a perturbation of the orbit grows or decays along, which start an unstable
    orbit's neighbours off along its unstable manifold).

    Returns (mu (complex, by decreasing modulus), i_trivial, flows): i_trivial is the index
    of the multiplier whose eigenvector lies closest to the flow direction (the phase
    shift, multiplier 1; searched within NEAR_ONE of 1). When that one comes out as one of a
    complex-conjugate pair (the nearly defective pair near HB), it is set to 1 + |Im| and its
    partner to their sum minus that (the trace on the pair's invariant subspace is well
    conditioned, |Im| is the uncertainty of the split). Slow stable modes crowd near 1 too
    (0.997 on the whirling scene), so the pairing is never by distance from 1 alone.
    """
    Xr, Dr = ref
    if base_flow is None:
        lus = []
        X1, D1, _ = mf.flow(*mf.state(Xr, Dr, y), T, steps, keep=lus)
        count = [1]
    else:
        lus, (X1, D1) = base_flow
        count = [0]
    base = mf.chart(Xr, Dr, X1, D1)
    N = y.size
    # the step's scale: the chart's own O(1) size (um and rad), not |y| alone: in a chart
    # about the orbit itself (y = 0) |y| + 1e-3 gave steps of 1e-10, whose round-off moved
    # the unstable multiplier of branch-coarse.nc's 84-degree orbit from 1.0363 (the value
    # in the branch's chart, where |y| ~ 0.7) to 1.0467, the trivial one to 0.992
    yn = max(np.linalg.norm(y) / math.sqrt(N), FLOQUET_SCALE)

    def mv(v):
        nv = np.linalg.norm(v)
        if nv == 0.0:
            return np.zeros(N)
        eps = FD_REL * yn / nv
        Xp, Dp = mf.state(Xr, Dr, y + eps * v)
        Xq, Dq, _ = mf.flow(Xp, Dp, T, steps, lus=None if fresh else lus)
        count[0] += 1
        return (mf.chart(Xr, Dr, Xq, Dq) - base) / eps

    op = spla.LinearOperator((N, N), matvec=mv, dtype=float)
    k = min(nev, N - 2)
    # a fixed start vector: ARPACK's random one makes the multipliers next to HB (a nearly
    # defective pair) differ from run to run at the 1e-3 level
    if v0 is None or np.shape(v0) != (N,) or not np.all(np.isfinite(v0)):
        v0 = np.random.default_rng(12).standard_normal(N)
    mu, V = spla.eigs(op, k=k, which="LM", tol=tol, v0=np.asarray(v0, dtype=float),
                      ncv=min(N - 1, max(2 * k + 8, 20)))
    order = np.argsort(-np.abs(mu))
    mu, V = mu[order], V[:, order]
    if vectors is not None:
        vectors.append(np.sum(V.real + V.imag, axis=1))
    if eigvecs is not None:
        eigvecs.append(V)
    fn = mf.flow_direction(Xr, Dr, y)  # the flow direction at the start (chart about ref)
    overlap = [abs(np.vdot(V[:, i] / np.linalg.norm(V[:, i]), fn)) for i in range(len(mu))]
    i_triv = int(np.argmax([ov if abs(m - 1.0) < NEAR_ONE else -1.0
                            for ov, m in zip(overlap, mu)]))
    if abs(mu[i_triv].imag) > 1e-12:
        # near HB the trivial multiplier (exactly 1) and the amplitude direction's form a
        # nearly defective pair that Arnoldi may return as a complex-conjugate pair; their
        # sum (the trace on that invariant subspace) is well conditioned; the pair's
        # imaginary part is the uncertainty of that split, so the trivial one is reported
        # as 1 + |Im| (its distance from 1 is the others' error estimate: an orbit next to
        # HB comes out "undetermined", not "stable" by 1e-5)
        j = int(np.argmin(np.abs(mu - np.conj(mu[i_triv])) + (np.arange(len(mu)) == i_triv)))
        mu = mu.copy()
        total = mu[i_triv] + mu[j]
        split = abs(mu[i_triv].imag)
        mu[i_triv] = complex(1.0 + split, 0.0)
        mu[j] = complex(total.real - 1.0 - split, 0.0)
    return mu, i_triv, count[0]


def orbit_measures(mf: MotorFlow, traj) -> dict:
    """Amplitude measures of a recorded orbit (list of (X, D) at the step boundaries).

    axis_angle_max/min (degree): the largest/smallest axis angle along the orbit;
    axis_curvature_max/min (1/um): the same for the mean axis curvature (the measure of the
    initial tilt curvature of the time-domain runs);
    amplitude_um: the largest rms (over the free points) distance from the orbit's mean
    shape (um), which grows linearly with the Hopf normal form's radius;
    tip_radius_max (um): the free end's largest distance from the motor axis z;
    tip_z_min/max (um): the free end's height above the motor (negative once the filament
    points below the motor: the measure that stays monotonic past 90 degrees, where the
    tip's radius shrinks again as the helix folds back);
    bend_max (rad), bend_max_s (um), shear_max (1), shear_max_s (um): strain_extremes along
    the orbit.
    """
    Xs = np.array([X for X, _ in traj[:-1]])
    ang = np.array([mf.axis_angle(X) for X in Xs])
    h = max(1, mf.window // 2)
    curv = np.array([axis_curvature(helical_axis(X, mf.first, mf.window), h) for X in Xs])
    mean = Xs.mean(axis=0)
    dev = np.sqrt(np.mean(np.sum((Xs[:, 1:] - mean[None, 1:]) ** 2, axis=2), axis=1))
    return {"axis_angle_max": float(ang.max()), "axis_angle_min": float(ang.min()),
            "axis_curvature_max": float(curv.max()), "axis_curvature_min": float(curv.min()),
            "amplitude_um": float(dev.max()), "tip_radius_max": float(np.max(np.hypot(
                Xs[:, -1, 0], Xs[:, -1, 1]))),
            "tip_z_min": float(Xs[:, -1, 2].min()), "tip_z_max": float(Xs[:, -1, 2].max()),
            **strain_extremes(mf.body, mf.scene.rod.ds, traj[:-1])}


def strain_extremes(body, ds: float, states) -> dict:
    """How close a sequence of states (X, D) comes to the rod's strain limits.

    bend_max (rad): the largest |kappa_i - Omega_i| ds over the states, half points and
    components: the turn per segment that limits.bend_bound caps (for a bend about one
    director by theta between neighbouring triads it is 2 sin(theta/2)); bend_max_s (um):
    the arclength of the half point where it occurs ((k + 1/2) ds), so that a kink in a
    compliant hook shows as s < L_h; shear_max (1): the largest |gamma_i - gamma0_i|, the
    shear/stretch strain that limits.strain_bound caps, and shear_max_s (um) where. The
    values are those the integrators check per state (solver.elastic.bend_deviation and
    point_loads' worst strain); this NumPy pass over a recorded orbit adds where they occur.
    """
    bend, shear, k_bend, k_shear = 0.0, 0.0, 0, 0
    for X, D in states:
        _, kap, gam = strains_of(X, D, ds)
        dev = np.abs(kap - body.Omega).max(axis=1) * ds
        k = int(np.argmax(dev))
        if dev[k] > bend:
            bend, k_bend = float(dev[k]), k
        sh = np.abs(gam - body.gam0).max(axis=1)
        k = int(np.argmax(sh))
        if sh[k] > shear:
            shear, k_shear = float(sh[k]), k
    return {"bend_max": bend, "bend_max_s": (k_bend + 0.5) * ds, "shear_max": shear,
            "shear_max_s": (k_shear + 0.5) * ds}


@dataclass
class PeriodicOrbit:
    """One converged orbit: its start state (motor frame = lab at t = 0) and its numbers."""

    param: str
    value: float  # parameter value (Hz for motor.frequency)
    omega: float  # motor frequency (Hz)
    T: float  # period (s, motor frame)
    X: np.ndarray  # (M, 3) start state, um
    D: np.ndarray  # (M, 3, 3)
    y: np.ndarray  # chart coordinates about the branch's reference (6 n)
    residual: float  # rms of Phi_T(x) - x (um, rad)
    newton: int
    gmres: list
    flows: int
    wall_s: float
    measures: dict
    multipliers: np.ndarray | None = None
    trivial: int = -1
    stable: str | None = None  # 'stable', 'unstable', 'undetermined' (continuation)
    floquet_flows: int = 0
    floquet_wall_s: float = 0.0
    special: str = ""  # AUTO-style label: "HB" (next to HB), "LP" (fold of cycles, CF), "RUN"


def stability(mu, i_triv, margin=1e-4):
    """(stable, largest nontrivial |mu|): stable when every other |mu| < 1 - margin... or < 1."""
    others = [abs(m) for i, m in enumerate(mu) if i != i_triv]
    big = max(others) if others else 0.0
    return bool(big < 1.0), float(big)
