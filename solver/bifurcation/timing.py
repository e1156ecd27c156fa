"""Benchmarks of the motor-frame machinery (for ``make bench``; not timed tests).

timings(scene, repeats=10) -> dict, at the scene's steady state (constant motor frequency):

    rhs_s                 one right-hand side (s), best of 20 x repeats
    jacobian_s            one dense Jacobian (solver.jacobian), best of repeats
    jacobian_rhs          jacobian_s / rhs_s (right-hand-side equivalents; goal 20, limit 50)
    eig_s, eig_method     the rightmost eigenvalues (solver.bifurcation.spectrum, "auto")
    newton_iteration_s    one Newton iteration (residual, Jacobian, LU, step, residual)
    steady_s, steady_iterations   the steady state from the scene's start ("auto")
    M, dofs

Single-threaded BLAS is assumed (OPENBLAS_NUM_THREADS=1): on a loaded machine threaded
LAPACK calls on these small matrices were measured 5 times slower.
"""

from __future__ import annotations

import time

import numpy as np

from ..rhs import rhs
from .frame import MotorFrame
from .spectrum import spectrum
from .steady import newton_step, steady_state


def _best(f, n):
    b = float("inf")
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        b = min(b, time.perf_counter() - t0)
    return b


def timings(scene, repeats: int = 10) -> dict:
    """Wall times of the Jacobian, the spectrum and one Newton iteration (module doc)."""
    t0 = time.perf_counter()
    ss = steady_state(scene)
    steady_s = time.perf_counter() - t0
    mf = MotorFrame(scene)
    X, D = ss.X, ss.D
    u = np.empty_like(X)
    w = np.empty_like(X)
    J = np.empty((mf.size, mf.size))
    mf.jacobian(X, D, J)
    t_rhs = _best(lambda: [rhs(X, D.copy(), 0.0, mf.motor, mf.mat, mf.ws, u, w)
                           for _ in range(20)], repeats) / 20.0
    t_jac = _best(lambda: mf.jacobian(X, D, J), repeats)
    t0 = time.perf_counter()
    sp = spectrum(J, ss.omega_hz)
    t_eig = time.perf_counter() - t0
    t_newton = _best(lambda: newton_step(mf, X, D), max(1, repeats // 3))
    return {"M": mf.M, "dofs": mf.size, "rhs_s": t_rhs, "jacobian_s": t_jac,
            "jacobian_rhs": t_jac / t_rhs, "eig_s": t_eig, "eig_method": sp.method,
            "newton_iteration_s": t_newton, "steady_s": steady_s,
            "steady_iterations": ss.iterations}
