"""Stiffness of a scene: the spectral radius of the right-hand side's Jacobian.

The Jacobian J = dF/dy is taken in the chart of solver.integrators.chart
(y = positions and rotation vectors about the current triads; at y = 0 the
chart rates are exactly (u, w)), over the free degrees of freedom (point 0
excluded when the motor tethers it). J is never formed: an Arnoldi iteration
runs on central finite-difference Jacobian-vector products,

    J v ~ (F(delta v) - F(-delta v)) / (2 delta),  delta = 1e-7 sqrt(n) / |v|,

two right-hand sides per product, and the Ritz value of largest modulus
estimates lambda_max (the extreme eigenvalues converge first in a Krylov
space; ~30 products suffice to a few per cent on the Table I helix). The
forward-Euler limit is the largest h with |1 + h lambda| <= 1 for that
eigenvalue, h = 2 |Re lambda| / |lambda|^2 (= 2/|lambda| on the real axis).
The paper's scheme rotates the triads exactly, but its linear stability is
that of forward Euler to first order in h.

``dense_jacobian`` builds the full matrix by finite differences (tiny rods,
tests). ``preflight`` is what ``whirl run`` calls before a run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .chart import chart_rhs, flat_free


@dataclass
class StabilityEstimate:
    rho: float  # largest |lambda| (1/s)
    lam: complex  # that Ritz value
    dt_euler: float  # forward-Euler limit for it (s)
    rhs_evals: int
    krylov_dim: int
    n_free: int

    def line(self) -> str:
        return (f"|lambda|max = {self.rho:.3g} 1/s (lambda = {self.lam.real:.3g}"
                f"{self.lam.imag:+.2g}i), forward-Euler dt limit = {self.dt_euler:.3g} s "
                f"({self.rhs_evals} RHS evaluations)")


class ChartOperator:
    """F(y) and J v in the chart around a Problem's current state at time t."""

    def __init__(self, prob, t: float = 0.0):
        prob.sync(t)
        self.prob = prob
        self.t = float(t)
        M = prob.X.shape[0]
        self.M = M
        self.motor = prob.motor_args(t)
        self.free = flat_free(M, bool(self.motor[0]))
        self.X0 = prob.X.copy()
        self.D0 = prob.D.copy()
        self.Xs = np.empty_like(self.X0)
        self.Ds = np.empty_like(self.D0)
        self.R = np.empty((3, 3))
        self.u = np.empty((M, 3))
        self.w = np.empty((M, 3))
        self.F = np.empty((M, 6))
        self.y = np.zeros((M, 6))
        self.ws = prob.ws
        self.evals = 0

    @property
    def n(self) -> int:
        return self.free.size

    def F_of(self, yfree: np.ndarray) -> np.ndarray:
        self.y[:] = 0.0
        self.y.reshape(-1)[self.free] = yfree
        chart_rhs(self.X0, self.D0, self.y, self.t, self.motor, self.prob.mat, self.ws,
                  self.Xs, self.Ds, self.R, self.u, self.w, self.F)
        self.evals += 1
        return self.F.reshape(-1)[self.free].copy()

    def jvp(self, v: np.ndarray) -> np.ndarray:
        nv = np.linalg.norm(v)
        if nv == 0.0:
            return np.zeros_like(v)
        d = 1e-7 * math.sqrt(v.size) / nv
        return (self.F_of(d * v) - self.F_of(-d * v)) / (2.0 * d)


def euler_limit(lam: complex) -> float:
    """Largest h with |1 + h lam| <= 1 (inf for Re lam >= 0: no such bound exists)."""
    if lam.real >= 0.0:
        return math.inf
    return 2.0 * abs(lam.real) / abs(lam) ** 2


def arnoldi_extreme(op: ChartOperator, m: int = 30, seed: int = 0) -> tuple[complex, np.ndarray]:
    """Ritz values of an m-step Arnoldi iteration on J (random start); returns (largest, all)."""
    n = op.n
    m = min(m, n)
    rng = np.random.default_rng(seed)
    V = np.zeros((n, m + 1))
    H = np.zeros((m + 1, m))
    v = rng.standard_normal(n)
    V[:, 0] = v / np.linalg.norm(v)
    k_done = m
    for j in range(m):
        wv = op.jvp(V[:, j])
        for i in range(j + 1):  # modified Gram-Schmidt, twice
            H[i, j] = V[:, i] @ wv
            wv -= H[i, j] * V[:, i]
        for i in range(j + 1):
            c = V[:, i] @ wv
            H[i, j] += c
            wv -= c * V[:, i]
        H[j + 1, j] = np.linalg.norm(wv)
        if H[j + 1, j] < 1e-12 * abs(H[: j + 1, j]).max():
            k_done = j + 1
            break
        V[:, j + 1] = wv / H[j + 1, j]
    ritz = np.linalg.eigvals(H[:k_done, :k_done])
    return complex(ritz[np.argmax(np.abs(ritz))]), ritz


def estimate(prob_or_scene, t: float = 0.0, m: int = 30) -> StabilityEstimate:
    """Spectral radius of the Jacobian and the forward-Euler dt limit (2 m RHS evaluations)."""
    from ..run import Problem

    prob = prob_or_scene if hasattr(prob_or_scene, "X") else Problem(prob_or_scene)
    X, D = prob.X.copy(), prob.D.copy()
    op = ChartOperator(prob, t)
    lam, _ = arnoldi_extreme(op, m)
    prob.X[:], prob.D[:] = X, D
    return StabilityEstimate(rho=abs(lam), lam=lam, dt_euler=euler_limit(lam),
                             rhs_evals=op.evals, krylov_dim=m, n_free=op.n)


def dense_jacobian(prob, t: float = 0.0) -> np.ndarray:
    """The full Jacobian over the free degrees of freedom by central differences (tests)."""
    op = ChartOperator(prob, t)
    n = op.n
    J = np.empty((n, n))
    e = np.zeros(n)
    d = 1e-6
    for i in range(n):
        e[i] = d
        fp = op.F_of(e)
        e[i] = -d
        fm = op.F_of(e)
        e[i] = 0.0
        J[:, i] = (fp - fm) / (2 * d)
    return J


def preflight(scene, stream=None) -> StabilityEstimate | None:
    """Before ``whirl run``: report the estimate; refuse euler above its limit.

    Raises ConfigError when time.integrator is euler, time.dt exceeds the
    estimated limit and time.allow_unstable is false; warns when it is true.
    """
    import sys

    from ..config import ConfigError

    stream = stream if stream is not None else sys.stderr
    est = estimate(scene)
    stream.write(f"stability: {est.line()}\n")
    tm = scene.time
    if tm.integrator == "euler" and tm.dt > est.dt_euler:
        msg = (f"time.dt: {tm.dt:.3g} s exceeds the estimated forward-Euler stability limit "
               f"{est.dt_euler:.3g} s (|lambda|max = {est.rho:.3g} 1/s)")
        if not tm.allow_unstable:
            raise ConfigError(msg + "; use an adaptive integrator (time.integrator = \"rkc2\") "
                              "or --set time.allow_unstable=true")
        stream.write(f"whirl: warning: {msg}; running anyway (time.allow_unstable)\n")
    return est
