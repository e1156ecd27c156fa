"""Run one scene: the time loop between output times, observables, divergence.

``simulate(scene)`` returns a :class:`RunResult` of plain NumPy arrays; it
knows nothing of files, Dask or xarray (pipeline/ writes the netCDF).
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np

from .config import Scene
from .elastic import energy, strains
from .geometry import Body, build_body, marker_positions
from .integrators import REGISTRY, Stats
from .integrators.base import REASONS, STATUS_OK
from .motor import MotorSchedule
from .observables import OBSERVABLES, axis_first_point, axis_window, observe
from .rhs import rhs, workspace


class Problem:
    """The state and the compiled arguments of one run (arrays, no Python in hot loops)."""

    def __init__(self, scene: Scene, body: Body | None = None):
        self.scene = scene
        self.body = body if body is not None else build_body(scene)
        b = self.body
        M = b.M
        self.schedule = MotorSchedule(scene.motor.schedule, scene.motor.enabled)
        self.X = b.X0.copy()
        self.D = b.D0.copy()
        self.Dm0 = b.D0[0].copy()
        self.Y = marker_positions(scene)
        self.ws = workspace(M)
        self.u = np.zeros((M, 3))
        self.w = np.zeros((M, 3))
        self.uy = np.zeros_like(self.Y)
        self.bounds = (scene.limits.strain_bound, scene.limits.bend_bound)
        # Per-run scratch of the integrator (arrays allocated once, reused by every advance).
        self.integrator_state = None
        self.t_end = float(scene.time.t_end)  # the run's end (simulate: its stop time)
        self.set_hook_state("loaded")

    # ---- material and motor arguments --------------------------------------------
    def set_hook_state(self, state: str) -> None:
        b = self.body
        a = b.a_relaxed if state == "relaxed" else b.a_loaded
        s = self.scene
        self.mat = (s.rod.ds, s.eps, s.fluid.mu, a, b.b, b.Omega, b.gam0)
        self.hook_state = state

    def motor_args(self, t: float):
        """(on, theta_c, t_c, omega, Dm0) for the schedule entry in force at t."""
        sc = self.schedule
        return (sc.enabled, sc.angle(t), float(t), sc.frequency(t), self.Dm0)

    def next_hard_stop(self, t: float) -> float:
        """The first hard stop at or after t (s): a motor switch or the run's end, t_end.
        Steps end there (simulate's driver; rosw's horizon for a refactorisation)."""
        stops = [s for s in self.schedule.switch_times(0.0, self.t_end) if s >= t]
        return min(stops + [self.t_end])

    def sync(self, t: float) -> None:
        """Put the motor triad and the hook state at time t."""
        if self.schedule.enabled:
            self.D[0] = self.schedule.triad(t, self.Dm0)
            self.X[0] = self.body.X0[0]
            want = self.schedule.hook_state(t)
            if want != self.hook_state:
                self.set_hook_state(want)

    def evaluate(self, t: float):
        """Right-hand side (u, w) at the current state and time t (copies)."""
        self.sync(t)
        rhs(self.X, self.D, t, self.motor_args(t), self.mat, self.ws, self.u, self.w)
        return self.u.copy(), self.w.copy()

    def energy(self) -> float:
        Dh, kap, gam = self.ws[0], self.ws[1], self.ws[2]
        strains(self.X, self.D, self.mat[0], Dh, kap, gam)
        return energy(kap, gam, self.mat[3], self.mat[4], self.mat[5], self.mat[6], self.mat[0])


@dataclass
class RunResult:
    """What one run produced: observables at output times, accounting and status."""

    scene: Scene
    time: np.ndarray
    obs: dict
    X: np.ndarray | None = None  # (T, M, 3) when output.full
    D: np.ndarray | None = None  # (T, M, 3, 3) when output.full
    markers: np.ndarray | None = None  # (T, N, 3) when the scene has markers
    s: np.ndarray | None = None
    status: str = "ok"
    reason: str = ""
    t_stop: float = 0.0
    stop_reason: str = ""
    stats: Stats = field(default_factory=Stats)
    wall_time_s: float = 0.0
    definitions: dict = field(default_factory=dict)


def output_times(t_end: float, interval: float) -> np.ndarray:
    n = int(math.floor(t_end / interval * (1 + 1e-12)))
    ts = interval * np.arange(n + 1)
    if t_end - ts[-1] > 1e-9 * interval:
        ts = np.append(ts, t_end)
    return ts


def simulate(scene: Scene, callback=None, progress=None, stop_time: float | None = None) -> RunResult:
    """Run a scene.

    callback(t, obs) -> str | None is called at every output time after the
    first; a non-empty return value stops the run early (it is recorded as
    ``stop_reason``). progress(t, t_end) is called at every output time.
    """
    t_wall = _time.perf_counter()
    prob = Problem(scene)
    integ = REGISTRY[scene.time.integrator]
    body = prob.body
    window = axis_window(scene.rod.pitch, scene.rod.ds)
    first = axis_first_point(body.M, body.n_hook, scene.rod.ds, scene.rod.ramp, scene.rod.radius,
                             window, scene.initial.shape == "helix")
    seg0 = np.linalg.norm(np.diff(body.X0, axis=0), axis=1)
    t_end = scene.time.t_end if stop_time is None else min(stop_time, scene.time.t_end)
    prob.t_end = float(t_end)
    touts = output_times(t_end, scene.time.output_interval)
    full = scene.output.full
    rec = {k: [] for k in OBSERVABLES}
    Xs, Ds, Ys, ts = [], [], [], []

    def record(t):
        o = observe(prob.X, prob.D, first, window, seg0, prob.energy())
        for k in OBSERVABLES:
            rec[k].append(o[k])
        ts.append(t)
        if full:
            Xs.append(prob.X.copy())
            Ds.append(prob.D.copy())
        if prob.Y.shape[0]:
            Ys.append(prob.Y.copy())
        return o

    stats = Stats()
    status, reason, stop_reason = "ok", "", ""
    t = 0.0
    prob.sync(t)
    record(t)
    # Hard stops: schedule switches and t_end are step boundaries. An integrator with
    # dense output may step past an output time (never past the next hard stop) and
    # interpolate the state there (solver.integrators.base.Integrator.advance).
    dense = bool(getattr(integ, "dense", False)) and scene.time.dense_output
    for t_out in touts[1:]:
        cuts = prob.schedule.switch_times(t, t_out) + [float(t_out)]
        code = STATUS_OK
        for t_next in cuts:
            prob.sync(t)
            if dense and t_next == t_out:
                t_hard = prob.next_hard_stop(t_out)
                t_reached, code = integ.advance(prob, t, t_next, stats, t_hard=t_hard)
            else:
                t_reached, code = integ.advance(prob, t, t_next, stats)
            t = t_reached if code != STATUS_OK else t_next
            if code != STATUS_OK:
                break
        if code != STATUS_OK:
            status, reason = "diverged", f"{REASONS[code]} at t = {t:.6g} s"
            break
        prob.sync(t)
        o = record(t)
        if progress is not None:
            progress(t, t_end)
        if callback is not None:
            why = callback(t, o)
            if why:
                stop_reason = str(why)
                break
    obs = {k: np.array(v) for k, v in rec.items()}
    return RunResult(
        scene=scene,
        time=np.array(ts),
        obs=obs,
        X=np.array(Xs) if full else None,
        D=np.array(Ds) if full else None,
        markers=np.array(Ys) if prob.Y.shape[0] else None,
        s=body.s,
        status=status,
        reason=reason,
        t_stop=t,
        stop_reason=stop_reason,
        stats=stats,
        wall_time_s=_time.perf_counter() - t_wall,
        definitions={
            "axis_window_points": window,
            "axis_first_point": first,
            "axis_angle_definition": "angle between +z and the principal direction of the "
            "moving average of the filament over one pitch (round(pitch/ds) points), "
            "from point axis_first_point (past 95 % of the radius ramp)",
            "motor_coupling": "tether absorbs the motor point's elastic force and torque",
            "motor_sense": "omega > 0: motor angular velocity +2 pi omega z (CCW, pushes fluid to +z)",
        },
    )
