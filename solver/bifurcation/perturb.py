"""A time-domain run from the steady state displaced along a mode, seen in the motor's frame:
the check of an eigenvalue against the dynamics (tests/test_hopf.py, make hopf-check).

From the steady state Y* at motor frequency omega, the state Y* + amp q (q the eigenvector
of lambda, largest component 1, real part taken; amp in um for a displacement-dominated q)
is integrated in the lab with any registered integrator and rotated back to the motor's
frame, R_z(-2 pi omega t). Sampled every 4 periods 2 pi/|Im lambda| (so that the mode's own
rotation drops out): the rms distance of the points from Y* (um), which grows like
exp(Re lambda t), and the projection p^H (Y - Y*) on the left eigenvector, whose phase
stands still when the mode turns at Im lambda in the motor's frame (the lab precession is
then omega - |Im lambda|/(2 pi)).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from ..integrators import REGISTRY, Stats
from ..run import Problem
from .frame import MotorFrame, chart_difference, from_lab
from .spectrum import left_vector, nearest


@dataclass
class PerturbedRun:
    lam: complex  # the eigenvalue followed, 1/s
    times: np.ndarray  # s
    distance: np.ndarray  # um, rms over the points, motor frame
    projection: np.ndarray  # complex, p^H (Y - Y*)
    omega_hz: float
    wall_time_s: float
    rhs_evals: int

    def fitted_rate(self) -> float:
        """Slope of log distance against time (1/s), the first sample left out."""
        return float(np.polyfit(self.times[1:], np.log(self.distance[1:]), 1)[0])

    def phase_drift_hz(self) -> float:
        """Drift of the projection's phase between samples (Hz): 0 when the mode turns at
        exactly Im lambda in the motor's frame."""
        return float(np.polyfit(self.times, np.unwrap(np.angle(self.projection)), 1)[0]
                     / (2 * math.pi))


def perturbed_run(steady, lam: complex, amp: float, t_end: float, integrator: str = "rkc2",
                  rtol: float = 1e-3, atol: float | None = None) -> PerturbedRun:
    """Integrate steady + amp q(lam) for about t_end seconds (see the module doc)."""
    sc = dataclasses.replace(steady.scene, time=dataclasses.replace(
        steady.scene.time, integrator=integrator, rtol=rtol,
        atol=rtol * 1e-4 if atol is None else atol, t_end=t_end))
    mf = MotorFrame(sc)
    _, vs = nearest(steady.jacobian, lam, k=1)
    q = vs[:, 0] / np.abs(vs[:, 0]).max()
    p = left_vector(steady.jacobian, lam)  # J^T p = lam p: p^T y follows exp(lam t)
    prob = Problem(sc)
    prob.X[:], prob.D[:] = mf.displace(steady.X, steady.D, amp * q.real)
    prob.sync(0.0)
    period = 2 * math.pi / abs(lam.imag)
    ts = period * np.arange(0, int(t_end / period) + 1, 4)
    dist, proj = [], []
    st = Stats()
    t0 = time.perf_counter()
    f = steady.omega_hz
    for i, t in enumerate(ts):
        if i:
            _, code = REGISTRY[integrator].advance(prob, ts[i - 1], t, st)
            if code:
                raise RuntimeError(f"the perturbed run diverged at t = {t:.4g} s")
        Xm, Dm = from_lab(prob.X, prob.D, t, f)
        dist.append(np.sqrt(np.mean(np.sum((Xm - steady.X) ** 2, axis=1))))
        proj.append(p @ chart_difference(Xm, Dm, steady.X, steady.D)[mf.off:].reshape(-1))
    return PerturbedRun(lam, ts, np.array(dist), np.array(proj), f,
                        time.perf_counter() - t0, st.rhs_evals)
