"""The rod in the frame that turns with the motor: residual, Jacobian, state <-> chart.

In the lab the motor turns at Omega = 2 pi omega e_z (omega in Hz, rad/s after the
2 pi). Stokes flow has no inertia and the elastic laws are frame-indifferent, so in the
frame turning with the motor the dynamics is autonomous: with Y the positions and triads
seen in that frame (the lab state at t = 0, when the motor angle is 0),

    dX_k/dt = u_k(Y) - Omega x X_k                 (um/s)
    dD_k/dt = (w_k(Y) - Omega) x D_k               (rad/s on each triad vector)

and the motor triad is fixed (point 0 has no degrees of freedom when tethered). A
relative equilibrium (a helix twirling rigidly with the motor) is a zero of the
residual G = (u - Omega x X, w - Omega) over the free points.

Coordinates are those of solver.integrators.chart around a base state (X0, D0):
y[k] = (X_k - X0_k, phi_k), D_k = R(phi_k) D0_k, and in them

    G(y)_k = (u_k - Omega x X_k, J_l(phi_k)^{-1} (w_k - Omega)),

whose derivative at y = 0 is solver.jacobian.motor_frame_jacobian. Vectors over the free
degrees of freedom are flat (6n,) arrays, per point [x, y, z, phi0, phi1, phi2].

Public API
----------
MotorFrame(scene)                    the system of one scene at constant motor frequency
  .residual(X, D) -> (6n,)           G at y = 0 around (X, D)
  .residual_chart(X0, D0, y) -> (6n,) G(y) (y flat (6n,), used for higher derivatives)
  .jacobian(X, D, J=None, h_x=, h_phi=) -> (6n, 6n) dG/dy at y = 0
  .displace(X, D, dy) -> (X', D')    the state of the chart point dy around (X, D)
  .rms(G) -> (um/s, rad/s)           rms over the free points of |G_pos|, |G_rot|
  .initial_state() -> (X, D)         the scene's initial state, motor triad at angle 0
to_lab(X, D, t, omega_hz), from_lab(X, D, t, omega_hz): rotate by +-2 pi omega t about z.
with_value(scene, key, value) -> Scene: the scene with "section.key" set to value.
"""

from __future__ import annotations

import math

import numpy as np

from ..config import Scene, scene_from_dict
from ..integrators.chart import chart_rhs, chart_state
from ..jacobian import chart_jacobian, motor_frame_correction, n_free
from ..rhs import rhs
from ..rotations import relative_quaternion, rot_z
from ..run import Problem


def with_value(scene: Scene, key: str, value) -> Scene:
    """The scene with "section.key" = value (motor.frequency replaces a schedule's frequency)."""
    sec, _, name = key.partition(".")
    if not sec or not name:
        raise ValueError(f"{key}: a scene key is section.key")
    d = scene.to_dict()
    if sec not in d:
        d[sec] = {}
    if sec == "motor" and name == "frequency":
        sched = d["motor"].pop("schedule", None) or [{"start": 0.0, "hook": "loaded"}]
        if len(sched) != 1:
            raise ValueError("motor.frequency: the scene's schedule has several entries")
        d["motor"]["schedule"] = [dict(sched[0], frequency=float(value))]
    else:
        d[sec][name] = value
    if sec == "fluid" and name == "eps_over_ds":
        d["fluid"].pop("eps", None)
    return scene_from_dict(d, name=scene.name)


def value_of(scene: Scene, key: str):
    """The value of "section.key" in the scene (motor.frequency from its one-entry schedule)."""
    sec, _, name = key.partition(".")
    if sec == "motor" and name == "frequency":
        return motor_frequency(scene)
    return getattr(getattr(scene, sec), name)


def motor_frequency(scene: Scene) -> float:
    """The constant motor frequency (Hz): 0 for a free rod; a schedule must have one entry."""
    if not scene.motor.enabled:
        return 0.0
    sched = scene.to_dict()["motor"]["schedule"]
    if len(sched) != 1:
        raise ValueError("the motor's frame needs a constant motor frequency "
                         f"(one schedule entry, got {len(sched)})")
    return float(sched[0]["frequency"])


def _rotate_z(X, D, theta):
    Rz = rot_z(theta)
    return X @ Rz.T, D @ Rz.T


def to_lab(X, D, t, omega_hz):
    """Lab state at time t of the motor-frame state (X, D): rotated by 2 pi omega t about z."""
    return _rotate_z(X, D, 2.0 * math.pi * omega_hz * t)


def from_lab(X, D, t, omega_hz):
    """Motor-frame state of the lab state (X, D) at time t: rotated by -2 pi omega t about z."""
    return _rotate_z(X, D, -2.0 * math.pi * omega_hz * t)


class MotorFrame:
    """The motor-frame dynamics of one scene (constant motor frequency; arrays reused)."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self.omega_hz = motor_frequency(scene)
        self.Om = 2.0 * math.pi * self.omega_hz
        self.prob = Problem(scene)
        self.prob.sync(0.0)
        self.on = bool(scene.motor.enabled)
        self.off = 1 if self.on else 0
        M = self.prob.X.shape[0]
        self.M = M
        self.n = n_free(M, self.on)
        self.mat = self.prob.mat
        # motor angle 0 at t = 0: the motor frame coincides with the lab at t = 0
        self.motor = (self.on, 0.0, 0.0, self.omega_hz, self.prob.Dm0)
        self.ws = self.prob.ws
        self._u = np.empty((M, 3))
        self._w = np.empty((M, 3))
        self._Xs = np.empty((M, 3))
        self._Ds = np.empty((M, 3, 3))
        self._R = np.empty((3, 3))
        self._F = np.empty((M, 6))
        self._y = np.zeros((M, 6))
        self.rhs_evals = 0

    @property
    def size(self) -> int:
        return 6 * self.n

    def initial_state(self):
        """The scene's initial state (copies), the motor triad at angle 0."""
        return self.prob.body.X0.copy(), self.prob.body.D0.copy()

    def residual(self, X, D) -> np.ndarray:
        """G (6n,) = (u - Omega x X, w - Omega) at the free points of (X, D)."""
        Dc = np.array(D, dtype=np.float64, copy=True)
        rhs(np.ascontiguousarray(X, dtype=np.float64), Dc, 0.0, self.motor, self.mat, self.ws,
            self._u, self._w)
        self.rhs_evals += 1
        return self._frame(X, self._u, self._w, None)

    def residual_chart(self, X0, D0, y) -> np.ndarray:
        """G(y) (6n,) in the chart around (X0, D0); y (6n,) over the free degrees of freedom."""
        self._y[:] = 0.0
        self._y[self.off:] = np.reshape(y, (self.n, 6))
        chart_rhs(X0, D0, self._y, 0.0, self.motor, self.mat, self.ws, self._Xs, self._Ds,
                  self._R, self._u, self._w, self._F)
        self.rhs_evals += 1
        return self._frame(self._Xs, self._F[:, :3], None, self._y)

    def _frame(self, X, u, w, y):
        """Subtract the frame's rates: Omega x X from u, and Omega (through J_l^{-1}) from w."""
        o = self.off
        G = np.empty((self.n, 6))
        G[:, 0] = u[o:, 0] + self.Om * X[o:, 1]
        G[:, 1] = u[o:, 1] - self.Om * X[o:, 0]
        G[:, 2] = u[o:, 2]
        if y is None:
            G[:, 3:5] = w[o:, 0:2]
            G[:, 5] = w[o:, 2] - self.Om
        else:  # F[:, 3:] = J_l^{-1}(phi) w; J_l^{-1}(phi) is linear in w
            G[:, 3:] = self._F[o:, 3:] - self.Om * _jinv_ez(y[o:, 3:])
        return G.reshape(-1)

    def jacobian(self, X, D, J=None, **steps) -> np.ndarray:
        """dG/dy at y = 0 around (X, D), (6n, 6n) (solver.jacobian; steps: h_x, h_phi)."""
        if J is None:
            J = np.empty((self.size, self.size))
        chart_jacobian(np.ascontiguousarray(X, dtype=np.float64), D, 0.0, self.motor, self.mat,
                       self.ws, J, **steps)
        motor_frame_correction(J, self.n, self.Om)
        return J

    def displace(self, X, D, dy):
        """(X', D') of the chart point dy (6n,) around (X, D): X + dx, R(dphi) D."""
        y = np.zeros((self.M, 6))
        y[self.off:] = np.reshape(dy, (self.n, 6))
        Xn = np.empty_like(X)
        Dn = np.empty_like(D)
        chart_state(np.ascontiguousarray(X), np.ascontiguousarray(D), y, Xn, Dn, self._R)
        return Xn, Dn

    def rms(self, G):
        """(rms |G_pos| in um/s, rms |G_rot| in rad/s) over the free points."""
        g = np.reshape(G, (self.n, 6))
        return (float(np.sqrt(np.mean(np.sum(g[:, :3] ** 2, axis=1)))),
                float(np.sqrt(np.mean(np.sum(g[:, 3:] ** 2, axis=1)))))


def _jinv_ez(phi):
    """J_l(phi)^{-1} e_z for each row of phi (n, 3): e_z - 1/2 phi x e_z + c phi x (phi x e_z)."""
    th2 = np.sum(phi * phi, axis=1)
    th = np.sqrt(th2)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(th2 < 1e-8, 1.0 / 12.0 + th2 / 720.0,
                     1.0 / th2 - (1.0 + np.cos(th)) / (2.0 * th * np.sin(th)))
    ez = np.zeros_like(phi)
    ez[:, 2] = 1.0
    a = np.cross(phi, ez)
    b = np.cross(phi, a)
    return ez - 0.5 * a + c[:, None] * b


def chart_difference(X1, D1, X0, D0) -> np.ndarray:
    """y (M, 6) with (X1, D1) the chart point y around (X0, D0): X1 - X0 and phi = log(D1 D0^T)."""
    M = X0.shape[0]
    y = np.empty((M, 6))
    y[:, :3] = X1 - X0
    q = np.empty(4)
    for k in range(M):
        relative_quaternion(np.ascontiguousarray(D0[k]), np.ascontiguousarray(D1[k]), q)
        s = math.sqrt(q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
        ang = 2.0 * math.atan2(s, q[0])
        y[k, 3:] = (ang / s) * q[1:] if s > 1e-300 else 2.0 * q[1:]
    return y
