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

Ends. The parameter leaves its range; the amplitude leaves ``angle_range``; a given number
of orbits past a fold; the corrector fails at the smallest step; the flow diverges; an
orbit's trivial multiplier further than TRIVIAL_MAX from 1 (the fixed-step flow map no
longer resolves the orbit: more steps per period are needed); max_orbits; a period doubling
or torus crossing. (The chart is re-based on the last orbit past REBASE_PHI, so it never
reaches pi.) ``Branch.end_reason`` says which.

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
    chart_coords,
    fixed_parameter,
    floquet,
    orbit_measures,
    rms,
    shoot,
    shoot_from,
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
# re-base the chart on the last orbit once its rotation vectors about the reference pass
# this (rad): the chart's exponential is singular at pi, and an overwhirled helix turns its
# triads by ~pi about the twirling state's near the tip
REBASE_PHI = 1.0
DP_START = 0.005  # an orbit start's first step: the parameter moved by this fraction
# a branch ends once an orbit's trivial multiplier is further than this from 1: the fixed-step
# flow map no longer resolves the orbit (measured on the hook branch at 256 steps per period:
# 0.003 at 67.4 degree, 0.017 at 67.8, 0.045 at 67.86 and then a spurious multiplier 2.04,
# with the correctors stalling at |r| 1e-6..1e-5; on the whirling and coarse branches <= 0.013,
# the largest at the coarse fold, where the trivial multiplier and the fold's pair up)
TRIVIAL_MAX = 0.03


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
    kind: str = "hopf"  # "hopf": from HB; "orbit": from a converged orbit (a run's state)
    orbit: tuple | None = None  # kind "orbit": (z, ShootInfo, trajectory) of the first orbit
    direction: float = -1.0  # kind "orbit": the sign of the parameter's first step
    source: str = ""  # kind "orbit": where the state came from (run file, time)

    @property
    def T0(self) -> float:
        if self.kind == "orbit":
            return float(self.orbit[0][-2])
        return 2.0 * math.pi / abs(self.lam.imag)

    @property
    def p_ref(self) -> float:
        """The parameter's scale: p_HB, or the first orbit's value for an orbit start."""
        return float(self.orbit[0][-1]) if self.kind == "orbit" else self.p_hb


def orbit_start(seed, direction: float = -1.0, param: str = "motor.frequency") -> BranchStart:
    """A branch's start from a converged orbit (solver.bifurcation.from_run.OrbitSeed): its
    settled state is the chart's first reference; the first step moves the parameter in
    ``direction`` (+1 up, -1 down)."""
    return reference_start(seed.scene, seed.ref, (seed.z, seed.info, seed.traj), param=param,
                           direction=direction, source=seed.source,
                           wall_s=float(seed.info.wall_s))


def reference_start(scene: Scene, ref, orbit: tuple, param: str = "motor.frequency",
                    direction: float = -1.0, source: str = "", wall_s: float = 0.0
                    ) -> BranchStart:
    """A BranchStart of kind "orbit": the chart reference ref = (X, D), orbit = (z, info,
    traj) of the first orbit (its z = (y, T, p) sets the scales T0 and p_ref; info and traj
    may be None where only the reference and the scales are used, fold_curve.relocate)."""
    nan = math.nan
    n6 = orbit[0].size - 2
    return BranchStart(scene=scene, param=param, p_hb=nan, lam=complex(nan, nan),
                       lyapunov=nan, criticality="", growth_slope=nan, X=ref[0].copy(),
                       D=ref[1].copy(), e=np.zeros(n6), g=np.zeros(n6), wall_s=wall_s,
                       kind="orbit", orbit=orbit, direction=1.0 if direction > 0 else -1.0,
                       source=source)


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
                 gmres_rtol: float = 1e-3, reuse_lu: int | None = None,
                 angle_range: tuple | None = None, floquet_every: int = 1,
                 rebase: bool = True, fold_check: int = 0):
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
        self.angle_range = angle_range  # (lo, hi), either None: the amplitude's end points
        self.floquet_every = max(1, int(floquet_every))
        self.rebase = bool(rebase)
        self.fold_check = int(fold_check)  # > 1: re-solve each fold orbit with that x the steps
        self.rebases = 0
        self.ref = (start.X, start.D)
        self._fq_v0 = None  # the last Arnoldi run's dominant vectors (the next start)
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
        w[-1] = 1.0 / (0.01 * max(abs(self.start.p_ref), 1e-300))
        return w

    def chart_of(self, X, D, ref=None) -> np.ndarray:
        """Chart coordinates (6 n) of a state about ref (default: the current reference)."""
        Xr, Dr = self.ref if ref is None else ref
        return chart_coords(Xr, Dr, X, D)

    def z_of(self, orb: PeriodicOrbit) -> np.ndarray:
        """(y, T, p) of an orbit in the current chart (from its state: the chart may have been
        re-based since it was solved)."""
        return np.concatenate([self.chart_of(orb.X, orb.D), [orb.T, orb.value]])

    def _maybe_rebase(self, orb: PeriodicOrbit, say) -> None:
        """Re-base the chart on orb when its rotation vectors about the reference pass
        REBASE_PHI (module doc: Chart)."""
        if not self.rebase:
            return
        phi = np.abs(self.chart_of(orb.X, orb.D).reshape(-1, 6)[:, 3:]).max()
        if phi > REBASE_PHI:
            self.ref = (orb.X.copy(), orb.D.copy())
            self.rebases += 1
            say(f"  chart re-based on the orbit at {self.param} = {orb.value:.7g} (its rotation "
                f"vectors reached {phi:.2f} rad)")

    def flow_direction(self, z) -> np.ndarray:
        return self.frame(z[-1]).flow_direction(self.ref[0], self.ref[1], z[:-2])

    def _solve(self, z0, phase, k, c, log=None):
        z, info, traj = shoot(self.frame, z0, self.ref, phase, k, c, steps=self.steps,
                              tol=self.tol, gmres_rtol=self.gmres_rtol, log=log,
                              reuse_lu=self.reuse_lu)
        self.timings["shooting_s"] += info.wall_s
        self.timings["flows"] += info.flows
        self.timings["gmres"] += int(sum(info.gmres))
        self.timings["newton"] += info.newton
        return z, info, traj

    def _orbit(self, z, info, traj, force_floquet: bool = False) -> PeriodicOrbit:
        mf = self.frame(z[-1])
        X, D = mf.state(self.ref[0], self.ref[1], z[:-2])
        orb = PeriodicOrbit(param=self.param, value=float(z[-1]), omega=mf.omega, T=float(z[-2]),
                            X=X, D=D, y=z[:-2].copy(), residual=info.residuals[-1],
                            newton=info.newton, gmres=list(info.gmres), flows=info.flows,
                            wall_s=info.wall_s, measures=orbit_measures(mf, traj))
        if self.with_floquet and (force_floquet or len(self.orbits) < 2
                                  or len(self.orbits) % self.floquet_every == 0):
            self._multipliers(orb, mf, info.base_flow)
        return orb

    def _multipliers(self, orb: PeriodicOrbit, mf=None, base_flow=None) -> None:
        """orb's Floquet multipliers and stability (fresh-factor products, ARPACK started
        from the previous orbit's dominant vectors)."""
        mf = mf or self.frame(orb.value)
        t0 = _time.perf_counter()
        vec: list = []
        y = self.chart_of(orb.X, orb.D)
        mu, itr, nfl = floquet(mf, self.ref, y, orb.T, self.steps, nev=self.nev,
                               base_flow=base_flow, v0=self._fq_v0, vectors=vec)
        self._fq_v0 = vec[0] if vec else None
        orb.multipliers, orb.trivial, orb.floquet_flows = mu, itr, nfl
        orb.floquet_wall_s = _time.perf_counter() - t0
        self.timings["floquet_s"] += orb.floquet_wall_s
        self.timings["floquet_flows"] += nfl
        orb.stable = stability_of(mu, itr)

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
        if resume:
            self.orbits = list(resume)
            say(f"resuming after {len(self.orbits)} stored orbits")
            self._maybe_rebase(self.orbits[-1], say)
        try:
            if st.kind == "orbit":
                self._from_orbit(store, say)
                self._arclength(store, say)
                self._finish(store, say)
                return self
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
                if i == 0:
                    self.orbits[0].special = "HB"
                z_prev = z
            self._first_step()
            self._arclength(store, say)
            self._finish(store, say)
        except BranchError as exc:
            self.end_reason = str(exc)
            raise
        return self

    def _finish(self, store, say):
        """The branch's last orbit gets its multipliers (floquet_every > 1), so that a
        stability change before the end is found."""
        last = self.orbits[-1] if self.orbits else None
        if last is None or not self.with_floquet or last.multipliers is not None:
            return
        self._multipliers(last)
        self._say_orbit(len(self.orbits) - 1, say)
        self._stability_between(len(self.orbits) - 1, say)
        if store is not None:
            store(self, last)

    def _from_orbit(self, store, say):
        """An orbit start: the seed orbit, then one natural step of the parameter (DP_START
        in the start's direction) with the parameter fixed, the secant's second point."""
        st = self.start
        if not self.orbits:
            z, info, traj = st.orbit
            self._accept(z, info, traj, None, say, force_floquet=True)
            self.orbits[-1].special = "RUN"
            if store is not None:
                store(self, self.orbits[-1])
        if len(self.orbits) < 2:
            last = self.orbits[-1]
            za = self.z_of(last)
            dp = st.direction * DP_START * abs(last.value)
            z0 = za.copy()
            z0[-1] += dp
            phase = (self.flow_direction(za), za[:-2])
            try:
                z, info, traj = self._solve(z0, phase, fixed_parameter(za.size - 2),
                                            float(z0[-1]))
            except OrbitError as exc:
                raise BranchError(f"the second orbit from the start at {self.param} = "
                                  f"{last.value:.6g} failed: {exc}") from None
            self._accept(z, info, traj, store, say)
        self._first_step()

    def _first_step(self):
        """The first arclength step (unless resumed): twice the distance of the first two
        orbits in the scaled unknowns."""
        if self.ds is None:
            z1, z2 = (self.z_of(o) * self.w for o in self.orbits[:2])
            self.ds = 2.0 * float(np.linalg.norm(z2 - z1))

    def _accept(self, z, info, traj, store, say, force_floquet=False):
        orb = self._orbit(z, info, traj, force_floquet=force_floquet)
        self.orbits.append(orb)
        i = len(self.orbits) - 1
        self._say_orbit(i, say)
        if orb.multipliers is not None:
            self._stability_between(i, say)
        if store is not None:
            store(self, orb)
        return orb

    def _say_orbit(self, i, say):
        orb = self.orbits[i]
        mu = orb.multipliers
        big = "" if mu is None else f", |mu|max {_max_nontrivial(mu, orb.trivial):.5f} ({orb.stable})"
        say(f"orbit {i}: {self.param} = {orb.value:.7g}, T = {orb.T:.6g} s, axis angle "
            f"{orb.measures['axis_angle_max']:.3f} deg, residual {orb.residual:.2e}, newton "
            f"{orb.newton}, gmres {orb.gmres}, flows {orb.flows + orb.floquet_flows}, "
            f"{orb.wall_s + orb.floquet_wall_s:.1f} s{big}")

    def _stability_between(self, i, say):
        """Compare orbit i's stability with the previous orbit of determined stability; when
        they differ, the orbits between them without multipliers (floquet_every > 1) get
        theirs, bisecting until the change lies between neighbours or at undetermined orbits
        (next to a fold the fold's multiplier is within its error of 1). The change is
        recorded with the type of the unstable side's largest non-trivial multiplier."""
        det = ("stable", "unstable")
        if self.orbits[i].stable not in det:
            return
        j = i - 1
        while j >= 0 and self.orbits[j].stable not in det:
            j -= 1
        if j < 0 or self.orbits[j].stable == self.orbits[i].stable:
            return
        sa, sb = self.orbits[j].stable, self.orbits[i].stable
        while True:
            todo = [k for k in range(j + 1, i) if self.orbits[k].multipliers is None]
            if not todo:
                break
            mid = todo[len(todo) // 2]
            self._multipliers(self.orbits[mid])
            self._say_orbit(mid, say)
            if self.orbits[mid].stable == sb:
                i = mid
            elif self.orbits[mid].stable == sa:
                j = mid
        if any(sc.between == (j, i) for sc in self.stability_changes):
            return
        uns = self.orbits[i] if sb == "unstable" else self.orbits[j]
        m = _largest(uns)
        self.stability_changes.append(StabilityChange(
            value=0.5 * (self.orbits[j].value + self.orbits[i].value), between=(j, i),
            kind=_kind(m), multiplier=m))
        say(f"  stability change between orbits {j} and {i}: {_kind(m)} "
            f"(multiplier {m.real:.5f}{m.imag:+.5f}i)")

    def _arclength(self, store, say):
        w = self.w
        while True:
            if len(self.orbits) >= self.max_orbits:
                self.end_reason = f"max_orbits ({self.max_orbits}) reached"
                return
            self._maybe_rebase(self.orbits[-1], say)
            za = self.z_of(self.orbits[-2]) * w
            zb = self.z_of(self.orbits[-1]) * w
            tau = zb - za
            tau /= np.linalg.norm(tau)
            last = self.orbits[-1]
            ds = self.ds
            while True:
                zp = (zb + ds * tau) / w
                zl = self.z_of(last)
                phase = (self.flow_direction(zl), zl[:-2])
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
            if self.folds and self.stop_after_fold is not None and \
                    len(self.orbits) - 1 - self.folds[-1].orbit_index >= self.stop_after_fold:
                self.end_reason = (f"stopped {self.stop_after_fold} orbits past the fold at "
                                   f"{self.param} = {self.folds[-1].value:.7g}")
                return
            if orb.multipliers is not None and \
                    abs(orb.multipliers[orb.trivial] - 1.0) > TRIVIAL_MAX:
                err = abs(orb.multipliers[orb.trivial] - 1.0)
                self.end_reason = (f"the flow map no longer resolves the orbit at {self.param} = "
                                   f"{orb.value:.6g}: its trivial multiplier is {err:.3f} from 1 "
                                   f"(> {TRIVIAL_MAX}) at {self.steps} steps per period; continue "
                                   "with more --steps")
                return
            ang = orb.measures["axis_angle_max"]
            lo, hi = self.angle_range or (None, None)
            if (hi is not None and ang > hi) or (lo is not None and ang < lo):
                self.end_reason = (f"the amplitude left [{lo}, {hi}] degree (axis angle "
                                   f"{ang:.1f}) at {self.param} = {orb.value:.6g}")
                return
            phi = np.abs(orb.y.reshape(-1, 6)[:, 3:]).max()
            if phi > 2.8 and not self.rebase:
                self.end_reason = (f"the chart's rotation vectors reach {phi:.2f} rad (near pi) "
                                   f"at {self.param} = {orb.value:.6g}")
                return
            for sc in self.stability_changes:
                if sc.between[1] == len(self.orbits) - 1 and not sc.kind.startswith("fold"):
                    self.end_reason = f"{sc.kind} at {self.param} ~ {sc.value:.6g}"
                    return

    def _fold_new(self, i) -> bool:
        """A fold at orbit i counts when it is not next to an earlier one and, from a Hopf
        point, not at the two amplitude-prescribed orbits: there the parameter moves by the
        flow's Hopf offset only (measured on the whirling scene at 256 steps per period:
        1478.271, 1478.272, 1478.267 Hz at 1.8-2.2 degree, a 1e-6 wiggle, not a fold)."""
        if self.start.kind == "hopf" and i < len(self.eps_start):
            return False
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
        orb = self._orbit(zbest, infob, trajb, force_floquet=True)
        orb.special = "LP"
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
        if self.fold_check > 1:
            # the flow's discretisation error at the fold (Fold.value_2n)
            t1 = _time.perf_counter()
            chk = self.flow_check(idx, self.fold_check)
            self.timings["fold_s"] += _time.perf_counter() - t1
            f.value_2n, f.residual_2n = chk["value"], chk["residual"]
            say(f"  the fold orbit with {chk['steps']} steps per period: {self.param} = "
                f"{chk['value']:.8g} ({chk['dvalue']:+.3g})")
        if store is not None:
            store(self, orb)

    # ---- checks --------------------------------------------------------------------------
    def flow_check(self, i: int, factor: int = 2) -> dict:
        """Orbit i re-solved with factor x the flow steps: the change of its parameter and T.

        Parameter fixed? No: with the same extra equation as a fixed-amplitude solve (its
        e . y), so the parameter is free and its change is the discretisation error.
        """
        orb = self.orbits[i]
        steps0 = self.steps
        # the amplitude direction: the chord of the neighbouring orbits in the chart (at a
        # fold the parameter is an extremum along it, so fixing it frees the parameter)
        a, b = self.orbits[max(i - 1, 0)], self.orbits[min(i + 1, len(self.orbits) - 1)]
        e = self.chart_of(b.X, b.D) - self.chart_of(a.X, a.D)
        e /= np.linalg.norm(e) + 1e-300
        z0 = self.z_of(orb)
        self.steps = steps0 * factor
        self._frames.clear()
        try:
            z, info, _ = shoot_from(self.frame, z0, self.ref, np.concatenate([e, [0.0, 0.0]]),
                                    float(e @ z0[:-2]), steps=self.steps, tol=self.tol)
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


def _largest(o: PeriodicOrbit) -> complex:
    """o's non-trivial multiplier of the largest modulus (the one outside the unit circle
    on an unstable orbit)."""
    mu = [m for i, m in enumerate(o.multipliers) if i != o.trivial]
    return complex(max(mu, key=abs))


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
        out.update(cf=f.value, cf_tol=f.tol)
        if st.kind == "hopf":
            out["band_percent"] = 100.0 * abs(st.p_hb - f.value) / st.p_hb
    out.update({k: v for k, v in branch.timings.items()})
    out["residual_rms"] = rms([o.residual for o in branch.orbits])
    return out
