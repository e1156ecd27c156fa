"""Linear stability of a relative equilibrium: the rightmost eigenvalues of J = dG/dy.

J is the motor-frame Jacobian (solver.jacobian.motor_frame_jacobian) at a steady state
(solver.bifurcation.steady). A perturbation ~ exp(lambda t) q in the motor's frame has

    growth rate     Re lambda                         (1/s)
    frequency       Im lambda                         (rad/s, in the motor's frame)
    lab precession  omega - |Im lambda| / (2 pi)      (Hz): the motor frame turns at omega,
                    and a mode turning back at |Im| in it turns forward at that rate in the lab.

Methods: dense LAPACK (scipy.linalg.eig, all 6n eigenvalues) up to ``DENSE_MAX`` degrees of
freedom; beyond, shift-invert Arnoldi (scipy.sparse.linalg.eigs on the LU of J - sigma I)
at the shifts sigma = 0, i Omega and 2 i Omega, two eigenvalues each (a slow lab-frame
mode of azimuthal order m sits near Im = m Omega in the rotating frame: the twirling
helix's slow modes are near 0 and +-Omega), the union sorted by real part. Beyond the
nearest two, the shift-inverted spectrum is clustered and ARPACK needs hundreds of solves
(measured: k = 2 in 0.3 s, k = 4 in 3-7 s at 864 degrees of freedom). The conjugate
shift is not needed: J is real, so its eigenvalues come in conjugate pairs. The method
used is recorded in Spectrum.method.

Mode shapes: eigenvectors as (n, 6) complex arrays over the free points, [dx, dy, dz]
(um) and [dphi0, dphi1, dphi2] (rad), unit 2-norm, the largest component real positive.

Public API
----------
spectrum(J, omega_hz, k=8, method="auto", dense_max=DENSE_MAX, shifts=None, per_shift=2)
of_steady(steady, k=8, **kw) -> Spectrum          (J and omega from a SteadyState)
nearest(J, sigma, k=1, lu=None) -> (lams, vecs)    shift-invert about one complex sigma
left_vector(J, lam) -> p                           J^T p = lam p (for the normal form)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla

DENSE_MAX = 2000  # degrees of freedom (333 free points) up to which the dense method is used


@dataclass
class Spectrum:
    """Rightmost eigenvalues (sorted by real part, descending) and their mode shapes."""

    eigenvalues: np.ndarray  # complex (k,), 1/s
    modes: np.ndarray  # complex (k, n, 6): (dx, dy, dz) um and (dphi) rad per free point
    omega_hz: float  # motor frequency of the steady state, Hz
    method: str  # "dense LAPACK (scipy.linalg.eig)" or "shift-invert Arnoldi ..."
    wall_time_s: float

    @property
    def growth_rate(self) -> np.ndarray:
        """Re lambda, 1/s."""
        return self.eigenvalues.real

    @property
    def frequency(self) -> np.ndarray:
        """Im lambda, rad/s in the motor's frame."""
        return self.eigenvalues.imag

    @property
    def precession_frequency(self) -> np.ndarray:
        """omega - |Im lambda| / (2 pi), Hz in the lab."""
        return self.omega_hz - np.abs(self.eigenvalues.imag) / (2.0 * math.pi)

    def leading_complex(self) -> int:
        """Index of the rightmost eigenvalue with Im > 0 (-1 if none)."""
        for i, lam in enumerate(self.eigenvalues):
            if lam.imag > 0.0:
                return i
        return -1

    def rows(self) -> list[dict]:
        """One dict per eigenvalue: growth_rate (1/s), frequency (rad/s), precession (Hz)."""
        return [{"growth_rate": float(g), "frequency": float(f), "precession_frequency": float(p)}
                for g, f, p in zip(self.growth_rate, self.frequency, self.precession_frequency)]


def _normalise(v: np.ndarray) -> np.ndarray:
    v = v / np.linalg.norm(v)
    i = int(np.argmax(np.abs(v)))
    return v * (abs(v[i]) / v[i])


def _pack(lams, vecs, k, omega_hz, method, t0):
    order = np.argsort(-lams.real, kind="stable")[:k]
    n6 = vecs.shape[0]
    modes = np.array([_normalise(vecs[:, i]).reshape(n6 // 6, 6) for i in order])
    return Spectrum(eigenvalues=lams[order], modes=modes, omega_hz=float(omega_hz),
                    method=method, wall_time_s=time.perf_counter() - t0)


def nearest(J: np.ndarray, sigma: complex, k: int = 1, lu=None):
    """The k eigenvalues of J nearest sigma and their eigenvectors (shift-invert Arnoldi).

    Arnoldi on (J - sigma I)^{-1} (its LU by scipy, complex when sigma is), whose largest
    eigenvalues mu give lambda = sigma + 1/mu. Returns (lams (k,), vecs (6n, k)).
    """
    N = J.shape[0]
    sigma = complex(sigma)
    if N <= 24:  # too small for ARPACK: dense
        lams, vecs = sla.eig(J)
        order = np.argsort(np.abs(lams - sigma))[:k]
        return lams[order], vecs[:, order]
    if lu is None:
        A = J.astype(complex) if sigma.imag != 0.0 else J.copy()
        A[np.diag_indices(N)] -= sigma if sigma.imag != 0.0 else sigma.real
        lu = sla.lu_factor(A, check_finite=False)
    dtype = complex if sigma.imag != 0.0 else float
    op = spla.LinearOperator((N, N), matvec=lambda v: sla.lu_solve(lu, v, check_finite=False),
                             dtype=dtype)
    kk = min(k, N - 2)
    v0 = np.ones(N, dtype=dtype)  # a fixed start: reproducible vectors (and phases)
    mu, vecs = spla.eigs(op, k=kk, which="LM", ncv=min(N - 1, max(2 * kk + 2, 12)), tol=1e-12,
                         v0=v0)
    return sigma + 1.0 / mu, vecs


def left_vector(J: np.ndarray, lam: complex) -> np.ndarray:
    """p with J^T p = lam p (nearest eigenvalue of J^T to lam), unit 2-norm."""
    lams, vecs = nearest(J.T.copy(), lam, k=1)
    return vecs[:, 0] / np.linalg.norm(vecs[:, 0])


def spectrum(J: np.ndarray, omega_hz: float, k: int = 8, method: str = "auto",
             dense_max: int = DENSE_MAX, shifts=None, per_shift: int = 2) -> Spectrum:
    """The k rightmost eigenvalues of J with mode shapes (module doc).

    method: "dense", "shift-invert" or "auto" (dense up to dense_max degrees of freedom).
    shifts (shift-invert only): complex shifts, default 0, i Omega and 2 i Omega
    (Omega = 2 pi omega_hz); per_shift: eigenvalues per shift (beyond the nearest two the
    shift-inverted spectrum is clustered and ARPACK needs hundreds of solves).
    """
    t0 = time.perf_counter()
    N = J.shape[0]
    if method == "auto":
        method = "dense" if N <= dense_max else "shift-invert"
    if method == "dense":
        lams, vecs = sla.eig(J, check_finite=False)
        return _pack(lams, vecs, k, omega_hz, "dense LAPACK (scipy.linalg.eig)", t0)
    if method != "shift-invert":
        raise ValueError(f"method: 'auto', 'dense' or 'shift-invert', got {method!r}")
    Om = 2.0 * math.pi * omega_hz
    if shifts is None:
        shifts = [0.0] + ([1j * Om, 2j * Om] if Om != 0.0 else [])
    all_l, all_v = [], []
    for s in shifts:
        lams, vecs = nearest(J, s, k=per_shift)
        all_l.append(lams)
        all_v.append(vecs)
    lams = np.concatenate(all_l)
    vecs = np.concatenate(all_v, axis=1)
    # complete conjugate pairs (a complex shift finds one member) and drop duplicates
    lams = np.concatenate([lams, lams.conj()])
    vecs = np.concatenate([vecs, vecs.conj()], axis=1)
    keep = []
    for i, lam in enumerate(lams):
        if all(abs(lam - lams[j]) > 1e-8 * max(1.0, abs(lam)) for j in keep):
            keep.append(i)
    lams, vecs = lams[keep], vecs[:, keep]
    txt = ", ".join(f"{complex(s).real:g}{complex(s).imag:+g}i" for s in shifts)
    return _pack(lams, vecs, k, omega_hz,
                 f"shift-invert Arnoldi (scipy.sparse.linalg.eigs on the LU, sigma = {txt})", t0)


def of_steady(steady, k: int = 8, **kw) -> Spectrum:
    """Spectrum of a SteadyState (its Jacobian at the solution and its motor frequency)."""
    J = steady.jacobian
    if J is None:
        from .frame import MotorFrame

        J = MotorFrame(steady.scene).jacobian(steady.X, steady.D)
    return spectrum(J, steady.omega_hz, k=k, **kw)
