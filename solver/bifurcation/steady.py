"""Relative equilibria: steady states of the rod in the motor's frame (solver.bifurcation.frame).

Unknowns: the free points' positions and the rotation vectors of their triads about the
current iterate (the chart of solver.integrators.chart, re-centred after every step).
Equation: G(Y) = (u - Omega x X, w - Omega) = 0, Omega = 2 pi omega e_z.

Newton with the dense Jacobian J = dG/dy (solver.jacobian), LU by scipy, globalised by
pseudo-transient continuation (switched evolution relaxation) and a backtracking line
search: each step solves (tau_0 = TAU0 from the helix or a run, inf from a neighbour)

    (I / tau - J) dy = G,        tau_{k+1} = tau_k |G_k| / |G_{k+1}|   (tau in s),

(|G| with the rotation rates times ds, so that both parts are in um/s), each step taken
whole (a step that makes |G| non-finite or grow tenfold is retried at tau/10); beyond
TAU_NEWTON the iteration is Newton (tau = inf), whose step length lambda is halved until
Deuflhard's natural monotonicity test |J^{-1} G(y + lambda dy)| <= (1 - lambda/4) |dy|
holds (affine invariant; the residual norm is no merit here, as the stiff stretch/shear
components dominate it); if it never does, pseudo-time takes over again (tau = TAU0).
Convergence: rms |u - Omega x X| <= tol_u (um/s) and rms |w - Omega| <= tol_w (rad/s)
over the free points.

Starting points (measured costs: sweeps/scenes/*.toml at their own resolution, one core):

- "helix": the scene's initial state as given, pseudo-time then Newton. A tilted helix
  (initial.tilt_curvature c > 0) may stall: the tilt is a slow mode of the rod (it decays
  at the physical rate, ~10..100 1/s), so pseudo-time follows it at the SER step the stiff
  modes allow (tau ~ 3e-6 s) while the residual stays at the tilt's rate
  (table1.toml at 1500 Hz, c = 0.1: rms 3e3 um/s after 60 iterations, tau pinned at
  2.7e-6 s; untilted: 16 iterations, 0.6 s).
- "untilted": the same helix with c = 0. The relative equilibrium does not depend on the
  initial state, only Newton's path does; the twirling state is the untilted helix
  deformed by the motor (whirling.toml: 33 iterations, 0.8 s).
- "ramp": continuation in the motor frequency from the motor at rest, where the untilted
  helix is the steady state exactly (``ramp``): 86 to 214 iterations, 2 to 5 s, but it
  also converges where the stiff compliant hook makes pseudo-time crawl (vibrio.toml at
  570 Hz, hook relaxed: the helix start reaches 8.6 um/s after 60 iterations, 1.5 s; the
  ramp converges in 14 iterations, 0.55 s).
- "run": the end of a short run (run_time s, default RUN_TIME) with a fast integrator
  (``run_state``: the scene's own unless it is the explicit "euler", then rkc2 at rtol
  RUN_RTOL), rotated into the motor frame, then pseudo-time and Newton: 3 iterations after
  a 0.03 s run, 5.1 s in all on table1.toml tilted, 3.3 s on vibrio.toml (its rkc2 run:
  2.0 s; the scene's euler at dt = 3e-8 s: 2.15 s per ms, ~65 s for the run; issue 29
  measured 358 s with the former start).
- "auto" (the default): "untilted", then "ramp", then "run", each tried when the one
  before raised; with a hook (rod.hook_length > 0) the ramp goes first, as the untilted
  start fails there (vibrio.toml: 2.65 s in the order above, 0.55 s ramp first). The
  SteadyState says which converged (``start``); when none does, the error names each
  one's residual.
- a state (X, D) or a neighbouring SteadyState: Newton (tau = inf).

``continuation`` follows a branch in any scene key with a secant predictor.

Public API
----------
steady_state(scene, start="auto", *, tol_u=TOL_U, tol_w=TOL_W, max_iter=60, tau0=None,
             run_time=RUN_TIME, frame=None, keep_jacobian=True) -> SteadyState
continuation(scene, key, values, start="auto", **kw) -> list[SteadyState]
ramp(scene, first=0.25, ...) -> SteadyState     (the "ramp" start)
untilted_state(scene) -> (X, D), run_state(scene, run_time) -> (X, D)
schedule_entry(scene, t=0.0) -> Scene   (one phase of a scheduled motor)
STARTS: the start names; SteadyState (dataclass), SteadyStateError (carries the residual).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from ..config import Scene
from ..motor import MotorSchedule
from .frame import MotorFrame, chart_difference, from_lab, value_of, with_value

TOL_U = 1e-6  # um/s: rms |u - Omega x X| of a converged steady state
TOL_W = 1e-4  # rad/s: rms |w - Omega| of a converged steady state
TAU0 = 1e-2  # s: first pseudo-time step from the helix or a run
TAU_NEWTON = 1e3  # s: beyond this pseudo-time step, plain Newton
RUN_TIME = 0.03  # s: the "run" start's simulated time
RUN_RTOL = 1e-2  # rkc2's relative tolerance when the "run" start replaces the scene's euler
RAMP_TOL = 100.0  # the ramp's intermediate states: converged to RAMP_TOL times tol_u, tol_w
STARTS = ("auto", "untilted", "helix", "ramp", "run")  # the named starts (module doc)
AUTO_CHAIN = ("untilted", "ramp", "run")  # what "auto" tries, in order
HOOK_CHAIN = ("ramp", "untilted", "run")  # ... for a scene with a hook (rod.hook_length > 0)


class SteadyStateError(RuntimeError):
    """Newton did not converge; carries the residual reached (um/s, rad/s) and the iterations."""

    def __init__(self, message: str, residual_u: float, residual_w: float, iterations: int):
        super().__init__(message)
        self.residual_u = residual_u
        self.residual_w = residual_w
        self.iterations = iterations


@dataclass
class SteadyState:
    """A relative equilibrium: the state in the motor frame (= the lab frame at t = 0)."""

    scene: Scene
    X: np.ndarray  # (M, 3) um
    D: np.ndarray  # (M, 3, 3) triads (rows D1, D2, D3)
    omega_hz: float  # motor frequency, Hz
    residual_u: float  # rms |u - Omega x X| over the free points, um/s
    residual_w: float  # rms |w - Omega| over the free points, rad/s
    iterations: int  # Newton iterations
    wall_time_s: float
    history: list = field(default_factory=list)  # (residual_u, residual_w) per iterate
    jacobian: np.ndarray | None = None  # dG/dy at the solution (6n, 6n), 1/s (mixed units)
    rhs_evals: int = 0
    jacobian_builds: int = 0
    start: str = ""  # the named start that converged ("" for a state or a neighbour)

    @property
    def residual(self) -> float:
        """The larger of the two rms residuals, each over its tolerance (<= 1: converged)."""
        return max(self.residual_u / TOL_U, self.residual_w / TOL_W)


def _merit(frame: MotorFrame, G: np.ndarray) -> float:
    g = np.reshape(G, (frame.n, 6))
    ds = frame.scene.rod.ds
    return float(math.sqrt(np.sum(g[:, :3] ** 2) + ds * ds * np.sum(g[:, 3:] ** 2)))


def _start_state(frame: MotorFrame, start, run_time: float):
    if isinstance(start, SteadyState):
        return start.X.copy(), start.D.copy()
    if isinstance(start, tuple):
        return np.array(start[0], dtype=float), np.array(start[1], dtype=float)
    if start == "helix":
        return frame.initial_state()
    if start == "untilted":
        return untilted_state(frame.scene)
    if start == "run":
        return run_state(frame.scene, run_time)
    raise ValueError(f"start: one of {', '.join(STARTS)}, (X, D) or a SteadyState, got "
                     f"{start!r}")


def schedule_entry(scene: Scene, t: float = 0.0) -> Scene:
    """The scene with its motor schedule reduced to the entry in force at time t (s): its
    frequency (Hz) and hook state, from t = 0 on. The motor's frame needs a constant motor;
    the linear analysis of a scheduled scene (vibrio.toml: CCW 570 Hz with the hook relaxed
    until 0.03 s, loaded after) is that of one phase of it. A scene without a motor or with
    one entry is returned as it is."""
    sched = scene.motor.schedule
    if not scene.motor.enabled or len(sched) <= 1:
        return scene
    if not math.isfinite(t) or t < 0.0:
        raise ValueError(f"schedule time {t}: must be >= 0 s")
    entry = sched[MotorSchedule(sched).index(t)]  # the run's rule for the entry in force
    return with_value(scene, "motor.schedule", [dict(entry, start=0.0)])


def untilted_state(scene: Scene):
    """The scene's initial state with initial.tilt_curvature = 0 (its own when untilted)."""
    if scene.initial.tilt_curvature != 0.0:
        scene = with_value(scene, "initial.tilt_curvature", 0.0)
    return MotorFrame(scene).initial_state()


def fast_run_scene(scene: Scene, run_time: float) -> Scene:
    """The scene of the "run" start: t_end = run_time (s), full output, and rkc2 at rtol
    RUN_RTOL in place of the explicit "euler" (whose step, 3e-8 s for the shipped scenes,
    makes a 0.03 s run cost 1e6 steps); any other integrator is kept."""
    import dataclasses

    tm = dataclasses.replace(scene.time, t_end=run_time, output_interval=run_time)
    if tm.integrator == "euler":
        tm = dataclasses.replace(tm, integrator="rkc2", rtol=RUN_RTOL)
    return dataclasses.replace(scene, time=tm,
                               output=dataclasses.replace(scene.output, full=True))


def run_state(scene: Scene, run_time: float):
    """The motor-frame state after a run of run_time seconds (s) from the scene's initial
    state, with a fast integrator (``fast_run_scene``)."""
    from ..run import simulate

    res = simulate(fast_run_scene(scene, run_time))
    if res.status != "ok":
        raise SteadyStateError(f"the starting run diverged: {res.reason}", math.nan, math.nan, 0)
    t = float(res.time[-1])
    return from_lab(res.X[-1], res.D[-1], t, value_of(scene, "motor.frequency"))


def steady_state(scene: Scene, start="auto", *, tol_u: float = TOL_U, tol_w: float = TOL_W,
                 max_iter: int = 60, tau0: float | None = None, run_time: float = RUN_TIME,
                 frame: MotorFrame | None = None, keep_jacobian: bool = True) -> SteadyState:
    """The relative equilibrium of a scene at constant motor frequency (module doc).

    Raises SteadyStateError (with the residual reached) when max_iter iterations do not
    bring the rms residuals below tol_u (um/s) and tol_w (rad/s).
    """
    kw = dict(tol_u=tol_u, tol_w=tol_w, keep_jacobian=keep_jacobian)
    if start == "auto":
        return _auto(scene, max_iter=max_iter, run_time=run_time, **kw)
    if start == "ramp":
        return _named(ramp(scene, **kw), "ramp")
    t_wall = time.perf_counter()
    frame = frame if frame is not None else MotorFrame(scene)
    X, D = _start_state(frame, start, run_time)
    G = frame.residual(X, D)
    ru, rw = frame.rms(G)
    hist = [(ru, rw)]
    if tau0 is None:  # a neighbouring solution: Newton; the helix or a run: pseudo-time first
        tau0 = math.inf if isinstance(start, (tuple, SteadyState)) else TAU0
    tau = float(tau0)
    n_jac = 0
    it = 0
    J = np.empty((frame.size, frame.size))
    while not (ru <= tol_u and rw <= tol_w):
        if it >= max_iter or not (math.isfinite(ru) and math.isfinite(rw)):
            raise SteadyStateError(
                f"steady state: no convergence after {it} Newton iterations (rms residual "
                f"{ru:.3g} um/s, {rw:.3g} rad/s; tolerance {tol_u:.3g} um/s, {tol_w:.3g} rad/s)",
                ru, rw, it)
        frame.jacobian(X, D, J)
        n_jac += 1
        X, D, G, tau = _step(frame, X, D, G, J, tau)
        it += 1
        ru, rw = frame.rms(G)
        hist.append((ru, rw))
    Jout = frame.jacobian(X, D) if keep_jacobian else None
    return SteadyState(scene=scene, X=X, D=D, omega_hz=frame.omega_hz, residual_u=ru,
                       residual_w=rw, iterations=it, wall_time_s=time.perf_counter() - t_wall,
                       history=hist, jacobian=Jout, rhs_evals=frame.rhs_evals,
                       jacobian_builds=n_jac + (1 if keep_jacobian else 0),
                       start=start if isinstance(start, str) else "")


def _named(ss: SteadyState, start: str) -> SteadyState:
    ss.start = start
    return ss


def _auto(scene: Scene, *, max_iter: int, run_time: float, **kw) -> SteadyState:
    """The "auto" start: each of AUTO_CHAIN in turn until one converges (module doc).

    The result's iterations and wall time count the failed starts too; when every start
    fails, one SteadyStateError names what each reached (the last one's residual).
    """
    t_wall = time.perf_counter()
    its = 0
    failures = []
    for name in HOOK_CHAIN if scene.rod.hook_length > 0.0 else AUTO_CHAIN:
        try:
            ss = steady_state(scene, name, max_iter=max_iter, run_time=run_time, **kw)
        except SteadyStateError as err:
            its += err.iterations
            failures.append((name, err))
            continue
        ss.iterations += its
        ss.wall_time_s = time.perf_counter() - t_wall
        return ss
    why = "; ".join(f"{n}: {_reached(e)}" for n, e in failures)
    last = failures[-1][1]
    raise SteadyStateError(f"steady state: no start converged ({why}; tolerance "
                           f"{kw['tol_u']:.3g} um/s, {kw['tol_w']:.3g} rad/s)",
                           last.residual_u, last.residual_w, its)


def _reached(err: SteadyStateError) -> str:
    """What a failed start reached, in a few words (the residual, or the reason)."""
    if math.isfinite(err.residual_u) and "ramp stalled" not in str(err):
        return (f"rms {err.residual_u:.3g} um/s, {err.residual_w:.3g} rad/s after "
                f"{err.iterations} iterations")
    return str(err).removeprefix("steady state: ")


def ramp(scene: Scene, *, first: float = 0.25, min_step: float = 1e-3, max_iter: int = 8,
         tol_u: float = TOL_U, tol_w: float = TOL_W, keep_jacobian: bool = True) -> SteadyState:
    """The steady state at the scene's motor frequency by continuation from the motor at rest.

    At 0 Hz the stress-free untilted helix is the steady state exactly; the frequency is
    raised in steps (first: the first one, a fraction of the target), each solved by Newton
    from the secant prediction, the intermediate ones only to RAMP_TOL times (tol_u um/s,
    tol_w rad/s) as they serve as predictions; a step whose Newton fails (max_iter) is
    halved, one that converges in <= 3 iterations lets the next grow by 1.5. The result
    counts all iterations and time.
    """
    t_wall = time.perf_counter()
    target = value_of(scene, "motor.frequency")
    if target == 0.0 or not scene.motor.enabled:
        return steady_state(scene, "untilted", tol_u=tol_u, tol_w=tol_w,
                            keep_jacobian=keep_jacobian)
    rest = with_value(scene, "motor.frequency", 0.0)
    X0, D0 = untilted_state(rest)
    branch = [SteadyState(scene=rest, X=X0, D=D0, omega_hz=0.0, residual_u=0.0,
                          residual_w=0.0, iterations=0, wall_time_s=0.0)]
    pvals = [0.0]
    step = first * target
    its = evals = jacs = 0
    while pvals[-1] != target:
        f = min(pvals[-1] + step, target) if target > 0 else max(pvals[-1] + step, target)
        last = f == target
        sc = scene if last else with_value(scene, "motor.frequency", f)
        loose = 1.0 if last else RAMP_TOL
        try:
            ss = steady_state(sc, predictor(branch, pvals, f), max_iter=max_iter, tau0=math.inf,
                              keep_jacobian=last and keep_jacobian, tol_u=loose * tol_u,
                              tol_w=loose * tol_w)
        except SteadyStateError as err:
            its += err.iterations
            step *= 0.5
            if abs(step) < min_step * abs(target):
                raise SteadyStateError(
                    f"steady state: the frequency ramp stalled at {pvals[-1]:g} Hz on the way "
                    f"to {target:g} Hz ({_reached(err)} at {f:g} Hz)", err.residual_u,
                    err.residual_w, its) from None
            continue
        its += ss.iterations
        evals += ss.rhs_evals
        jacs += ss.jacobian_builds
        branch = branch[-1:] + [ss]
        pvals = pvals[-1:] + [f]
        if ss.iterations <= 3:
            step *= 1.5
    ss.iterations = its
    ss.rhs_evals = evals
    ss.jacobian_builds = jacs
    ss.wall_time_s = time.perf_counter() - t_wall
    return ss


def _step(frame, X, D, G, J, tau):
    """One globalised Newton step: returns (X, D, G, tau) after it.

    Pseudo-transient (finite tau): the step dy of (I/tau - J) dy = G is taken whole and
    tau follows the residual (SER); a step that makes the residual non-finite or grow
    tenfold is retried with tau / 10. Newton (tau = inf): the step length lambda is halved
    until Deuflhard's natural monotonicity test |J^{-1} G(y + lambda dy)| <= (1 - lambda/4)
    |dy| holds (affine invariant: the residual's norm is dominated by the stiff
    stretch/shear components); when it never does, pseudo-time takes over (tau = TAU0).
    """
    N = J.shape[0]
    m0 = _merit(frame, G)
    if math.isinf(tau):
        lu = sla.lu_factor(-J, check_finite=False)
        dy = sla.lu_solve(lu, G, check_finite=False)
        n0 = float(np.linalg.norm(dy))
        lam = 1.0
        while lam >= 1.0 / 64.0:
            Xn, Dn = frame.displace(X, D, lam * dy)
            Gn = frame.residual(Xn, Dn)
            if np.all(np.isfinite(Gn)):
                n1 = float(np.linalg.norm(sla.lu_solve(lu, Gn, check_finite=False)))
                if n1 <= (1.0 - 0.25 * lam) * n0:
                    return Xn, Dn, Gn, tau
            lam *= 0.5
        tau = TAU0
    for _ in range(8):
        lu = sla.lu_factor(np.eye(N) / tau - J, check_finite=False)
        dy = sla.lu_solve(lu, G, check_finite=False)
        Xn, Dn = frame.displace(X, D, dy)
        Gn = frame.residual(Xn, Dn)
        m1 = _merit(frame, Gn)
        if math.isfinite(m1) and m1 < 10.0 * m0:
            tau_n = tau * m0 / max(m1, 1e-300)
            return Xn, Dn, Gn, (math.inf if tau_n > TAU_NEWTON else tau_n)
        tau /= 10.0
    return Xn, Dn, Gn, tau


def newton_step(frame: MotorFrame, X, D):
    """One plain Newton step from (X, D): returns (X', D', G', G) (for convergence checks)."""
    G = frame.residual(X, D)
    J = frame.jacobian(X, D)
    dy = sla.lu_solve(sla.lu_factor(J, check_finite=False), -G, check_finite=False)
    Xn, Dn = frame.displace(X, D, dy)
    return Xn, Dn, frame.residual(Xn, Dn), G


def continuation(scene: Scene, key: str, values, start="auto", **kw) -> list[SteadyState]:
    """Steady states along values of the scene key "section.key" (secant predictor).

    The first value starts from `start`; the second from the first solution; later ones
    from the secant extrapolation of the last two (in the chart of the last one). A
    parameter that changes the number of points restarts from `start`.
    """
    out: list[SteadyState] = []
    pvals: list[float] = []
    for v in values:
        sc = with_value(scene, key, v)
        guess = start
        if out:
            guess = predictor(out, pvals, float(v))
            if guess[0].shape != MotorFrame(sc).initial_state()[0].shape:
                guess = start
        out.append(steady_state(sc, guess, **kw))
        pvals.append(float(v))
    return out


def predictor(branch: list[SteadyState], pvals: list[float], p: float):
    """Secant prediction (X, D) at parameter p from the last two states of a branch."""
    last = branch[-1]
    if len(branch) < 2 or pvals[-1] == pvals[-2]:
        return last.X.copy(), last.D.copy()
    prev = branch[-2]
    if prev.X.shape != last.X.shape:
        return last.X.copy(), last.D.copy()
    s = (p - pvals[-1]) / (pvals[-1] - pvals[-2])
    y = chart_difference(last.X, last.D, prev.X, prev.D)
    frame_like = _ChartOnly(last.X.shape[0])
    return frame_like.displace(last.X, last.D, s * y)


class _ChartOnly:
    """displace() for a full (M, 6) chart vector (all points, including a tethered one)."""

    def __init__(self, M):
        self.M = M

    def displace(self, X, D, y):
        from ..integrators.chart import chart_state

        Xn = np.empty_like(X)
        Dn = np.empty_like(D)
        chart_state(np.ascontiguousarray(X), np.ascontiguousarray(D),
                    np.ascontiguousarray(np.reshape(y, (self.M, 6))), Xn, Dn, np.empty((3, 3)))
        return Xn, Dn
