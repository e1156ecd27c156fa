"""The branch of periodic orbits born at the Hopf point: start, pseudo-arclength, fold, end.

Start (``hopf_start``). The Hopf point of solver.bifurcation.hopf (omega_HB, the critical
pair lambda = +-i omega_0, its eigenvector q and the first Lyapunov coefficient) on the
steady state x_ss, which becomes the chart's reference for the whole branch. Where the
steady-state Newton fails from the initial helix (the whirling scene, M = 145, at 1450 Hz),
the steady state is followed up in the motor frequency from 25 Hz (18 geometric steps,
solver.bifurcation.steady.continuation) and the Hopf search starts from it. q is turned
in the complex plane until Re q . Im q = 0 with |Re q| >= |Im q|; e = Re q/|Re q| and
g = Im q/|Im q|. The first two orbits have their amplitude prescribed, e . y = eps_1,
eps_2 (chart units: um and rad), the phase by g . y = 0 and the parameter free (near a
weakly sub- or supercritical Hopf point the branch leaves almost vertically in the
parameter); the period starts at 2 pi / omega_0.

Continuation (``Branch.run``). Pseudo-arclength in the scaled unknowns
z~ = (y, T / (0.01 T_HB), p / (0.01 p_HB)) (so a 1 % change of the parameter or of the
period weighs as much as a unit chart displacement): secant tangent tau from the last two
orbits, predictor z~_k + ds tau, corrector by solver.bifurcation.orbits.shoot with the
extra equation tau . (z~ - z~_pred) = 0 and the phase section through the last orbit along
its flow direction. The step grows by 1.5 after a corrector of <= NEWTON_GROW (6) Newton
iterations (up to ds_max) and is halved and retried after a failure or more than
NEWTON_SLOW (9) iterations (down to ds_min: the branch ends with "loss of convergence").
(With the LU factors reused in the Jacobian-vector flows, orbits.flow, a corrector takes
4-6 iterations where fresh factors take 3-4, at a third of the cost per iteration.)

Fold (CF). A sign change of the parameter's increments marks a fold; it is refined by a
parabola through the three orbits about the extremum in the local branch coordinate
sigma = tau_f . z~ (tau_f the chord through the outer two, its parameter part zeroed),
a new orbit at the vertex's sigma and repetition until the vertex moves by less than
fold_tol (relative). The CF value is reported with that numerical tolerance; the flow's
discretisation error is measured separately (``flow_check``: the fold orbit's residual
and parameter with twice the steps).

Stability. Floquet multipliers per orbit (orbits.floquet: the trivial one and its partner
near 1 from the trace of their pair); the trivial multiplier's distance from 1, or MU_ERR
(1e-3, Arnoldi's accuracy on the nearly defective pair next to HB), whichever is larger,
is the error estimate of the others; an orbit is "stable" when every other multiplier lies
inside the unit circle by more than twice that error, "unstable" when one lies outside by
more, else "undetermined" (close to the Hopf point the amplitude direction's multiplier
is 1 + O(eps^2)). A change of the stability between neighbours is
recorded with the type of the crossing multiplier (real > 0: fold; real < 0: period
doubling; complex: torus).

Ends. The parameter leaves its range; the orbit's largest axis angle passes 90 degrees
(the overwhirling state); the chart's rotation vectors approach pi; the corrector fails
at the smallest step; the flow diverges; max_orbits; a period doubling or torus crossing
(stop_on_bifurcation). ``Branch.end_reason`` says which.

Public API
----------
hopf_start(scene, param="motor.frequency", guess=None, lo=None, hi=None) -> BranchStart
Branch(start, ...).run(store=None, resume=None, log=None) -> Branch (orbits, folds,
    stability_changes, end_reason, timings)
BranchError: a bad start (no Hopf point in range, Newton failing, a diverging orbit),
    a solver.config.ConfigError, so the command line prints one line.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass

import numpy as np

from ..config import ConfigError, Scene
from .frame import value_of, with_value
from .orbits import (
    STEPS_PER_PERIOD,
    MotorFlow,
    OrbitError,
    PeriodicOrbit,
    floquet,
    orbit_measures,
    rms,
    shoot,
)

ORBIT_TOL = 1e-9  # rms |Phi_T(x) - x| (um, rad) of a converged orbit
FOLD_TOL = 1e-6  # relative: CF refined until the parabola's vertex moves less than this
EPS_START = (0.05, 0.1)  # chart amplitudes of the first two orbits
NEWTON_GROW = 6  # the step grows by 1.5 after a corrector of at most this many iterations
NEWTON_SLOW = 9  # a corrector that needs more is a failure (the step is halved)
# floor of the multipliers' error estimate: next to HB the trivial multiplier and the
# amplitude direction's form a nearly defective pair, and Arnoldi's values of such a pair
# carry errors ~ sqrt(tol) = 1e-3 (ARPACK tol 1e-6); measured on the whirling branch, other
# start vectors moved its largest non-trivial multiplier next to HB by up to 1e-3
MU_ERR = 1e-3


class BranchError(ConfigError):
    """A branch that cannot start or go on (one-line message; see Branch.end_reason)."""


@dataclass
class BranchStart:
    """The Hopf point a branch starts from, and the chart reference (its steady state)."""

    scene: Scene
    param: str
    p_hb: float
    lam: complex  # critical eigenvalue at p_HB (Re ~ 0), 1/s
    lyapunov: float
    criticality: str
    growth_slope: float
    X: np.ndarray  # steady state at p_HB (M, 3): the chart reference
    D: np.ndarray
    e: np.ndarray  # unit Re q (6 n)
    g: np.ndarray  # unit Im q (6 n)
    wall_s: float = 0.0
    hopf: object = None

    @property
    def T0(self) -> float:
        return 2.0 * math.pi / abs(self.lam.imag)


def _normalised_mode(q: np.ndarray):
    q = np.asarray(q, dtype=complex).ravel()
    a = np.dot(q.real, q.real) - np.dot(q.imag, q.imag)
    b = 2.0 * np.dot(q.real, q.imag)
    q = q * np.exp(-0.5j * math.atan2(b, a))
    return q.real / np.linalg.norm(q.real), q.imag / np.linalg.norm(q.imag)


def hopf_start(scene: Scene, param: str = "motor.frequency", guess: float | None = None,
               lo: float | None = None, hi: float | None = None) -> BranchStart:
    """The Hopf point (solver.bifurcation.hopf.hopf_point) as a branch's start.

    guess defaults to the middle of [lo, hi] when both are given, else the scene's value.
    Raises BranchError when no Hopf point is found or it lies outside [lo, hi].
    """
    from .hopf import HopfError, hopf_point
    from .steady import SteadyStateError

    t0 = _time.perf_counter()
    if guess is None and lo is not None and hi is not None:
        guess = 0.5 * (lo + hi)
    where = f" in [{lo:g}, {hi:g}]" if lo is not None and hi is not None else ""
    try:
        try:
            hp = hopf_point(scene, key=param, guess=guess)
        except SteadyStateError:
            if param != "motor.frequency":
                raise
            # Newton from the helix fails at high frequency on long/soft rods: follow the
            # steady state up from a slow motor instead (solver.bifurcation.steady)
            hp = hopf_point(scene, key=param, guess=guess,
                            start=_ramped_steady(scene, float(guess if guess is not None
                                                               else value_of(scene, param))))
    except HopfError as exc:
        raise BranchError(f"no Hopf point{where}: {exc}") from None
    except SteadyStateError as exc:
        raise BranchError(f"no Hopf point{where}: the steady state failed ({exc})") from None
    except ValueError as exc:
        raise BranchError(f"{param}: {exc}") from None
    p = hp.omega_hb
    if (lo is not None and p < lo) or (hi is not None and p > hi):
        raise BranchError(f"no Hopf point{where}: the nearest is at {param} = {p:.6g}")
    e, g = _normalised_mode(hp.mode)
    ss = hp.steady
    return BranchStart(scene=scene, param=param, p_hb=p, lam=complex(hp.eigenvalue),
                       lyapunov=hp.lyapunov, criticality=hp.criticality,
                       growth_slope=hp.growth_slope, X=ss.X.copy(), D=ss.D.copy(), e=e, g=g,
                       wall_s=_time.perf_counter() - t0, hopf=hp)


def _ramped_steady(scene: Scene, omega: float, f0: float = 25.0, n: int = 18):
    """The steady state at omega (Hz) by continuation from f0 Hz (geometric steps)."""
    from .steady import continuation

    vals = np.geomspace(f0, omega, n) if omega > f0 else [omega]
    br = continuation(with_value(scene, "motor.frequency", float(vals[0])), "motor.frequency",
                      [float(v) for v in vals])
    return (br[-1].X, br[-1].D)


@dataclass
class Fold:
    value: float  # parameter at the fold
    tol: float  # numerical tolerance of value (parabola refinement)
    T: float
    amplitude: float  # axis_angle_max at the fold orbit, degree
    orbit_index: int  # index of the refined fold orbit in Branch.orbits
    refinements: int = 0
    value_2n: float = math.nan  # the same fold orbit's parameter with twice the flow steps
    residual_2n: float = math.nan


@dataclass
class StabilityChange:
    value: float  # parameter midway between the two orbits
    between: tuple  # (i, j) orbit indices
    kind: str  # "fold (real multiplier +1)", "period doubling (-1)", "torus (complex pair)"
    multiplier: complex


class Branch:
    """Continuation of the periodic orbits from a Hopf point (module doc)."""

    def __init__(self, start: BranchStart, *, steps: int = STEPS_PER_PERIOD, tol: float = ORBIT_TOL,
                 p_range: tuple | None = None, max_orbits: int = 40, ds0: float | None = None,
                 ds_max: float = 2.0, ds_min: float = 1e-3, with_floquet: bool = True,
                 nev: int = 6, eps_start=EPS_START, fold_tol: float = FOLD_TOL,
                 stop_after_fold: int | None = None, refine_fold: bool = True,
                 gmres_rtol: float = 1e-3, reuse_lu: int | None = None):
        self.start = start
        self.scene = start.scene
        self.param = start.param
        self.steps = int(steps)
        self.tol = float(tol)
        self.p_range = p_range
        self.max_orbits = int(max_orbits)
        self.ds = ds0
        self.ds_max = ds_max
        self.ds_min = ds_min
        self.with_floquet = with_floquet
        self.nev = nev
        self.eps_start = tuple(eps_start)
        self.fold_tol = fold_tol
        self.stop_after_fold = stop_after_fold
        self.refine_fold = refine_fold
        self.gmres_rtol = gmres_rtol
        self.reuse_lu = reuse_lu
        self.ref = (start.X, start.D)
        self.orbits: list[PeriodicOrbit] = []
        self.folds: list[Fold] = []
        self.stability_changes: list[StabilityChange] = []
        self.end_reason = ""
        self.timings = {"shooting_s": 0.0, "floquet_s": 0.0, "fold_s": 0.0, "flows": 0,
                        "floquet_flows": 0, "gmres": 0, "newton": 0}
        self._frames: dict = {}
        self.w = np.ones(0)

    # ---- helpers -------------------------------------------------------------------------
    def frame(self, p: float) -> MotorFlow:
        key = float(p)
        f = self._frames.get(key)
        if f is None:
            if len(self._frames) > 4:
                self._frames.clear()
            f = MotorFlow(self.scene, self.param, key, steps=self.steps)
            self._frames[key] = f
        return f

    def _weights(self, n):
        w = np.ones(n + 2)
        w[-2] = 1.0 / (0.01 * self.start.T0)
        w[-1] = 1.0 / (0.01 * max(abs(self.start.p_hb), 1e-300))
        return w

    def z_of(self, orb: PeriodicOrbit) -> np.ndarray:
        return np.concatenate([orb.y, [orb.T, orb.value]])

    def flow_direction(self, z) -> np.ndarray:
        mf = self.frame(z[-1])
        Xr, Dr = self.ref
        f = mf.frame.residual_chart(Xr, Dr, z[:-2])
        return f / (np.linalg.norm(f) + 1e-300)

    def _solve(self, z0, phase, k, c, log=None):
        z, info, traj = shoot(self.frame, z0, self.ref, phase, k, c, steps=self.steps,
                              tol=self.tol, gmres_rtol=self.gmres_rtol, log=log,
                              reuse_lu=self.reuse_lu)
        self.timings["shooting_s"] += info.wall_s
        self.timings["flows"] += info.flows
        self.timings["gmres"] += int(sum(info.gmres))
        self.timings["newton"] += info.newton
        return z, info, traj

    def _orbit(self, z, info, traj) -> PeriodicOrbit:
        mf = self.frame(z[-1])
        X, D = mf.state(self.ref[0], self.ref[1], z[:-2])
        orb = PeriodicOrbit(param=self.param, value=float(z[-1]), omega=mf.omega, T=float(z[-2]),
                            X=X, D=D, y=z[:-2].copy(), residual=info.residuals[-1],
                            newton=info.newton, gmres=list(info.gmres), flows=info.flows,
                            wall_s=info.wall_s, measures=orbit_measures(mf, traj))
        if self.with_floquet:
            t0 = _time.perf_counter()
            mu, itr, nfl = floquet(mf, self.ref, orb.y, orb.T, self.steps, nev=self.nev,
                                   base_flow=info.base_flow)
            orb.multipliers, orb.trivial, orb.floquet_flows = mu, itr, nfl
            orb.floquet_wall_s = _time.perf_counter() - t0
            self.timings["floquet_s"] += orb.floquet_wall_s
            self.timings["floquet_flows"] += nfl
            orb.stable = stability_of(mu, itr)
        return orb

    def _in_range(self, p) -> bool:
        if self.p_range is None:
            return True
        lo, hi = self.p_range
        return lo <= p <= hi

    # ---- the run ---------------------------------------------------------------------------
    def run(self, store=None, resume: list | None = None, log=None) -> Branch:
        """Continue the branch; store(branch, orbit) is called after each converged orbit.

        resume: orbits stored by an earlier run of the same branch (their y, T, value are
        used; the chart reference must be the same steady state).
        """
        say = log or (lambda s: None)
        st = self.start
        n = st.e.size
        self.w = self._weights(n)
        w = self.w
        if resume:
            self.orbits = list(resume)
            say(f"resuming after {len(self.orbits)} stored orbits")
        try:
            # the two amplitude-prescribed orbits
            z_prev = np.concatenate([np.zeros(n), [st.T0, st.p_hb]])
            for i, eps in enumerate(self.eps_start):
                if i < len(self.orbits):
                    continue
                z0 = z_prev.copy()
                z0[:-2] += (eps - st.e @ z0[:-2]) * st.e
                if i == 0:
                    phase = (st.g, np.zeros(n))
                else:
                    phase = (self.flow_direction(z_prev), z_prev[:-2])
                k = np.concatenate([st.e, [0.0, 0.0]])
                try:
                    z, info, traj = self._solve(z0, phase, k, eps)
                except OrbitError as exc:
                    raise BranchError(f"the first orbits from the Hopf point at {self.param} = "
                                      f"{st.p_hb:.6g} failed: {exc}") from None
                self._accept(z, info, traj, store, say)
                z_prev = z
            if self.ds is None:
                z1, z2 = (self.z_of(o) * w for o in self.orbits[:2])
                self.ds = 2.0 * float(np.linalg.norm(z2 - z1))
            self._arclength(store, say)
        except BranchError as exc:
            self.end_reason = str(exc)
            raise
        return self

    def _accept(self, z, info, traj, store, say):
        orb = self._orbit(z, info, traj)
        self.orbits.append(orb)
        i = len(self.orbits) - 1
        mu = orb.multipliers
        big = "" if mu is None else f", |mu|max {_max_nontrivial(mu, orb.trivial):.5f} ({orb.stable})"
        say(f"orbit {i}: {self.param} = {orb.value:.7g}, T = {orb.T:.6g} s, axis angle "
            f"{orb.measures['axis_angle_max']:.3f} deg, residual {orb.residual:.2e}, newton "
            f"{orb.newton}, gmres {orb.gmres}, flows {orb.flows + orb.floquet_flows}, "
            f"{orb.wall_s + orb.floquet_wall_s:.1f} s{big}")
        if i >= 1:
            a, b = self.orbits[i - 1], orb
            if a.stable in ("stable", "unstable") and b.stable in ("stable", "unstable") and \
                    a.stable != b.stable:
                m = _crossing(a, b)
                self.stability_changes.append(StabilityChange(
                    value=0.5 * (a.value + b.value), between=(i - 1, i), kind=_kind(m),
                    multiplier=m))
                say(f"  stability change between orbits {i - 1} and {i}: {_kind(m)}")
        if store is not None:
            store(self, orb)
        return orb

    def _arclength(self, store, say):
        w = self.w
        while True:
            if len(self.orbits) >= self.max_orbits:
                self.end_reason = f"max_orbits ({self.max_orbits}) reached"
                return
            za = self.z_of(self.orbits[-2]) * w
            zb = self.z_of(self.orbits[-1]) * w
            tau = zb - za
            tau /= np.linalg.norm(tau)
            last = self.orbits[-1]
            ds = self.ds
            while True:
                zp = (zb + ds * tau) / w
                phase = (self.flow_direction(self.z_of(last)), last.y)
                k = tau * w
                c = float(tau @ (zb + ds * tau))
                try:
                    z, info, traj = self._solve(zp, phase, k, c)
                    if info.newton > NEWTON_SLOW:
                        raise OrbitError("slow corrector")
                    break
                except OrbitError as exc:
                    ds *= 0.5
                    say(f"  corrector failed ({exc}); step -> {ds:.3g}")
                    if ds < self.ds_min:
                        self.end_reason = (f"loss of convergence after {self.param} = "
                                           f"{last.value:.7g} (step below {self.ds_min:g}: {exc})")
                        return
            self.ds = min(self.ds_max, ds * 1.5) if info.newton <= NEWTON_GROW else ds
            if not self._in_range(z[-1]):
                self.end_reason = (f"{self.param} left the range {self.p_range} "
                                   f"({z[-1]:.6g})")
                return
            orb = self._accept(z, info, traj, store, say)
            # fold: the parameter's increments change sign
            if len(self.orbits) >= 3:
                p3 = [o.value for o in self.orbits[-3:]]
                if (p3[1] - p3[0]) * (p3[2] - p3[1]) < 0.0 and self._fold_new(len(self.orbits) - 2):
                    self._fold(store, say)
                    if self.stop_after_fold is not None and \
                            len(self.orbits) - self.folds[-1].orbit_index > self.stop_after_fold:
                        pass
            if self.folds and self.stop_after_fold is not None and \
                    len(self.orbits) - 1 - self.folds[-1].orbit_index >= self.stop_after_fold:
                self.end_reason = (f"stopped {self.stop_after_fold} orbits past the fold at "
                                   f"{self.param} = {self.folds[-1].value:.7g}")
                return
            ang = orb.measures["axis_angle_max"]
            if ang > 90.0:
                self.end_reason = (f"the orbit reaches the overwhirling state (axis angle "
                                   f"{ang:.1f} deg > 90) at {self.param} = {orb.value:.6g}")
                return
            phi = np.abs(orb.y.reshape(-1, 6)[:, 3:]).max()
            if phi > 2.8:
                self.end_reason = (f"the chart's rotation vectors reach {phi:.2f} rad (near pi) "
                                   f"at {self.param} = {orb.value:.6g}")
                return
            for sc in self.stability_changes:
                if sc.between[1] == len(self.orbits) - 1 and not sc.kind.startswith("fold"):
                    self.end_reason = f"{sc.kind} at {self.param} ~ {sc.value:.6g}"
                    return

    def _fold_new(self, i) -> bool:
        return all(abs(f.orbit_index - i) > 3 for f in self.folds)

    def _fold(self, store, say):
        """Refine the fold between the last three orbits (module doc)."""
        t0 = _time.perf_counter()
        w = self.w
        cand = [self.z_of(o) for o in self.orbits[-3:]]
        chord = (cand[2] - cand[0]) * w
        chord[-1] = 0.0
        tau = chord / np.linalg.norm(chord)
        pts = [(float(tau @ (z * w)), float(z[-1]), z) for z in cand]
        sign = 1.0 if cand[1][-1] > cand[0][-1] else -1.0  # maximum or minimum
        vertex_prev = None
        it = 0
        tol = math.inf
        zbest = None
        infob = trajb = None
        while it < 6:
            s = np.array([q[0] for q in pts])
            p = np.array([q[1] for q in pts])
            A = np.vstack([s * s, s, np.ones(3)]).T
            try:
                a2, a1, a0 = np.linalg.solve(A, p)
            except np.linalg.LinAlgError:
                break
            if a2 == 0.0 or a2 * sign > 0.0:
                break
            sv = -a1 / (2.0 * a2)
            pv = a0 - a1 * a1 / (4.0 * a2)
            if vertex_prev is not None:
                tol = abs(pv - vertex_prev)
            vertex_prev = pv
            # orbit at sigma = sv, from the nearest stored point
            j = int(np.argmin(np.abs(s - sv)))
            z0 = pts[j][2].copy()
            z0 = z0 + (sv - pts[j][0]) * tau / w
            last = pts[j][2]
            phase = (self.flow_direction(last), last[:-2])
            try:
                z, info, traj = self._solve(z0, phase, tau * w, sv)
            except OrbitError as exc:
                say(f"  fold refinement stopped: {exc}")
                break
            it += 1
            zbest, infob, trajb = z, info, traj
            # replace the point farthest from the vertex in sigma
            far = int(np.argmax(np.abs(s - sv)))
            pts[far] = (float(tau @ (z * w)), float(z[-1]), z)
            say(f"  fold refinement {it}: {self.param} = {z[-1]:.9g} (vertex {pv:.9g})")
            if tol <= self.fold_tol * abs(pv):
                break
        self.timings["fold_s"] += _time.perf_counter() - t0
        if zbest is None:
            i = len(self.orbits) - 2
            o = self.orbits[i]
            self.folds.append(Fold(value=o.value, tol=abs(self.orbits[-1].value - o.value),
                                   T=o.T, amplitude=o.measures["axis_angle_max"],
                                   orbit_index=i))
            return
        pv = max(q[1] for q in pts) if sign > 0 else min(q[1] for q in pts)
        tol = max(tol if math.isfinite(tol) else 0.0, abs(pv - zbest[-1]))
        # keep the branch order: the refined fold orbit goes in as a branch point
        orb = self._orbit(zbest, infob, trajb)
        # insert it where it belongs along the branch (among the last three, by sigma)
        sig = [float(tau @ (self.z_of(o) * w)) for o in self.orbits[-3:]]
        sf = float(tau @ (zbest * w))
        idx = len(self.orbits) - 1 if (sf - sig[1]) * (sig[2] - sig[0]) > 0 else \
            len(self.orbits) - 2
        self.orbits.insert(idx, orb)
        f = Fold(value=float(pv), tol=float(tol), T=orb.T,
                 amplitude=orb.measures["axis_angle_max"], orbit_index=idx, refinements=it)
        self.folds.append(f)
        say(f"fold (CF) at {self.param} = {f.value:.9g} +- {f.tol:.2g} "
            f"(T = {f.T:.6g} s, axis angle {f.amplitude:.3f} deg, {it} refinements)")
        if store is not None:
            store(self, orb)

    # ---- checks --------------------------------------------------------------------------
    def flow_check(self, i: int, factor: int = 2) -> dict:
        """Orbit i re-solved with factor x the flow steps: the change of its parameter and T.

        Parameter fixed? No: with the same extra equation as a fixed-amplitude solve (its
        e . y), so the parameter is free and its change is the discretisation error.
        """
        orb = self.orbits[i]
        st = self.start
        steps0 = self.steps
        self.steps = steps0 * factor
        self._frames.clear()
        try:
            z0 = self.z_of(orb)
            phase = (self.flow_direction(z0), orb.y)
            k = np.concatenate([st.e, [0.0, 0.0]])
            z, info, _ = shoot(self.frame, z0, self.ref, phase, k, float(st.e @ orb.y),
                               steps=self.steps, tol=self.tol)
        finally:
            self.steps = steps0
            self._frames.clear()
        return {"value": float(z[-1]), "T": float(z[-2]), "dvalue": float(z[-1] - orb.value),
                "dT": float(z[-2] - orb.T), "residual": info.residuals[-1],
                "steps": steps0 * factor}


# ---- stability ------------------------------------------------------------------------------

def _max_nontrivial(mu, itr) -> float:
    others = [abs(m) for i, m in enumerate(mu) if i != itr]
    return max(others) if others else 0.0


def stability_of(mu, itr) -> str:
    """'stable' / 'unstable' / 'undetermined' from the multipliers (module doc)."""
    err = max(abs(mu[itr] - 1.0), MU_ERR)
    big = _max_nontrivial(mu, itr)
    if big < 1.0 - 2.0 * err:
        return "stable"
    if big > 1.0 + 2.0 * err:
        return "unstable"
    return "undetermined"


def _crossing(a: PeriodicOrbit, b: PeriodicOrbit) -> complex:
    """The multiplier of b (other than the trivial one) closest to the unit circle."""
    mu = [m for i, m in enumerate(b.multipliers) if i != b.trivial]
    return complex(min(mu, key=lambda m: abs(abs(m) - 1.0)))


def _kind(m: complex) -> str:
    if abs(m.imag) > 1e-3 * abs(m):
        return "torus (complex pair on the unit circle)"
    if m.real < 0.0:
        return "period doubling (real multiplier -1)"
    return "fold (real multiplier +1)"


def fit_sqrt(orbits, p_hb: float, key: str = "amplitude_um", n: int | None = None) -> dict:
    """Fit amplitude = c |p - p0|^m over the orbits nearest to HB (least squares, log-log).

    p0 is fitted too (p = p0 + b amp^2 over the first orbits), so that the flow's own
    Hopf offset does not bias the exponent. Returns p0, m, b (the curvature: its sign is
    the side of the branch), and the points used.
    """
    orbs = orbits[:n] if n else orbits
    amp = np.array([o.measures[key] for o in orbs])
    p = np.array([o.value for o in orbs])
    A = np.vstack([np.ones_like(amp), amp ** 2]).T
    (p0, b), *_ = np.linalg.lstsq(A, p, rcond=None)
    d = np.abs(p - p0)
    ok = d > 0
    m = np.polyfit(np.log(d[ok]), np.log(amp[ok]), 1)[0] if ok.sum() >= 2 else math.nan
    return {"p0": float(p0), "b": float(b), "m": float(m), "n": int(len(orbs)),
            "offset": float(p0 - p_hb), "side": "below" if b < 0 else "above"}


def summary(branch: Branch) -> dict:
    """The branch's headline numbers (plain floats and strings)."""
    st = branch.start
    out = {"param": branch.param, "p_hb": st.p_hb, "crossing_frequency": st.lam.imag,
           "lyapunov": st.lyapunov, "criticality": st.criticality,
           "orbits": len(branch.orbits), "end_reason": branch.end_reason,
           "max_residual": max((o.residual for o in branch.orbits), default=math.nan)}
    if branch.folds:
        f = branch.folds[0]
        out.update(cf=f.value, cf_tol=f.tol, band_percent=100.0 * abs(st.p_hb - f.value) / st.p_hb)
    out.update({k: v for k, v in branch.timings.items()})
    out["residual_rms"] = rms([o.residual for o in branch.orbits])
    return out
