"""A periodic orbit of the motor's frame from a state of a lab-frame run (whirl branch --from-run).

The overwhirling state is reached in the time domain (overwhirl above HB, then lower the
motor frequency: the paper's procedure), never from the Hopf point's branch alone, so a
branch of the overwhirling state starts from a run's stored state (X, D) at a time t:

1. The scene in force at t (``scene_in_force``): the schedule entry in force at t (its
   frequency and hook state) as a constant motor, the frame of solver.bifurcation.orbits.
2. The state in the motor's frame (``motor_frame_state``): the lab state turned by
   -theta(t) about z, theta(t) the schedule's motor angle (continuous across switches), so
   that the motor triad takes its t = 0 value, as the motor frame requires.
3. What the state is (``return_time``): settled for SETTLE motor periods with the
   shooting's own flow, then recorded for RETURN_PERIODS motor periods; the rms distance
   d(t) = (mean_k |X_k(t) - X_k(0)|^2)^(1/2) over the free points. A state that moves by
   less than STEADY_UM over that time is steady in this frame (the twirling state: no
   orbit); otherwise the first local minimum of d after a quarter of a motor period with
   d < RETURN_FRAC max d is the return, refined by a parabola through its three samples.
   Measured on the whirling scene overwhirled at 1500 Hz, then held 20 ms at 1350 Hz: the
   state returns after 0.8333 ms (d = 0.0076 um against max d = 2.15 um, and again at 2 and
   3 periods): a periodic orbit in the motor's frame (in the lab the overwhirled shape
   turns with the motor less its precession, 1350 - 1201 = 149 Hz), not a torus.
4. The orbit (``orbit_from_state``): shooting Newton-Krylov with the parameter fixed,
   the chart about the settled state (rotation vectors near 0 however far the helix has
   folded), the phase section through it along the flow direction.

Public API
----------
scene_in_force(scene, t) -> Scene; motor_frame_state(scene, X, D, t) -> (X, D);
return_time(mf, X, D, ...) -> dict; orbit_from_state(scene, X, D, t, ...) -> OrbitSeed;
read_run_state(path, time=None) -> (scene, X, D, t, info): a run file's stored state with
one-line errors (no full output, a truncated file, a run that never overwhirled).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..config import ConfigError, Scene, scene_from_dict, scene_from_toml
from ..motor import MotorSchedule
from ..rotations import rot_z
from .orbits import (
    STEPS_PER_PERIOD,
    FrameCache,
    MotorFlow,
    OrbitError,
    fixed_parameter,
    shoot_from,
)

SETTLE = 3  # motor periods of settling before the return is measured
RETURN_PERIODS = 3.0  # motor periods searched for the first return
RETURN_FRAC = 0.05  # a return: d below this fraction of the largest distance so far
STEADY_UM = 1e-3  # a state that moves less than this (rms, um) is steady in the motor frame
ORBIT_TOL = 1e-9


def scene_in_force(scene: Scene, t: float) -> Scene:
    """The scene with the schedule entry in force at t as its constant motor (start 0)."""
    d = scene.to_dict()
    sched = d["motor"].get("schedule") or []
    if not scene.motor.enabled or not sched:
        raise ConfigError("motor.enabled: an orbit in the motor's frame needs the motor on")
    starts = [float(e["start"]) for e in sched]
    i = max(j for j, s in enumerate(starts) if s <= t + 1e-15)
    d["motor"]["schedule"] = [dict(sched[i], start=0.0)]
    d["motor"].pop("frequency", None)
    return scene_from_dict(d, name=scene.name)


def motor_frame_state(scene: Scene, X, D, t: float):
    """(X, D) of a lab state at time t turned by -theta(t) about z (motor triad at angle 0)."""
    sched = MotorSchedule(scene.motor.schedule, scene.motor.enabled)
    R = rot_z(-sched.angle(float(t)))
    return np.ascontiguousarray(X @ R.T), np.ascontiguousarray(D @ R.T)


def rms_free_distance(X, X0):
    """rms distance (um) over the free points (the motor's point 0 excluded) of a state X
    (M, 3) or a stack of states (..., M, 3) from X0 (M, 3): a float, or one per state."""
    X = np.asarray(X)
    d = np.sqrt(np.mean(np.sum((X[..., 1:, :] - X0[1:]) ** 2, axis=-1), axis=-1))
    return float(d) if d.ndim == 0 else d


def return_time(mf: MotorFlow, X, D, steps: int | None = None, settle: int = SETTLE,
                periods: float = RETURN_PERIODS) -> dict:
    """Settle (X, D) in the motor frame, then find its first return (module doc, item 3).

    Returns {"X", "D": the settled state; "T": the return time (s) or None when steady;
    "d_return", "d_max": um; "steady": bool; "settle_s": the settling time (s)}.
    steps: flow steps per motor period (default mf.steps).
    """
    steps = mf.steps if steps is None else int(steps)
    Tm = 1.0 / abs(mf.omega)
    if settle > 0:
        X, D, _ = mf.flow(X, D, settle * Tm, steps=settle * steps)
    n = max(4, int(math.ceil(periods * steps)))
    _, _, traj = mf.flow(X, D, periods * Tm, steps=n, record=True)
    Xs = np.array([x for x, _ in traj])
    d = rms_free_distance(Xs, Xs[0])
    h = periods * Tm / n
    out = {"X": X, "D": D, "d_max": float(d.max()), "settle_s": settle * Tm, "T": None,
           "d_return": math.nan, "steady": bool(d.max() < STEADY_UM)}
    if out["steady"]:
        return out
    i0 = max(1, int(round(0.25 * steps)))
    for i in range(i0, n):
        if d[i] < d[i - 1] and d[i] <= d[i + 1] and d[i] < RETURN_FRAC * d[: i + 1].max():
            a, b, c = d[i - 1], d[i], d[i + 1]
            den = a - 2.0 * b + c
            off = 0.5 * (a - c) / den if den > 0 else 0.0
            out["T"] = float((i + off) * h)
            out["d_return"] = float(b)
            break
    else:
        out["d_return"] = float(d[i0:].min())
    return out


@dataclass
class OrbitSeed:
    """A converged orbit from a run's state: the problem, the chart reference and the solve."""

    scene: Scene  # the scene in force (one schedule entry)
    mf: MotorFlow
    ref: tuple  # (X, D) the settled state, the chart's reference
    z: np.ndarray  # (y (6 n), T, p)
    info: object  # orbits.ShootInfo
    traj: list
    T_return: float
    d_return: float
    d_max: float
    t_run: float  # the run's time whose state was taken (s)
    source: str = ""
    log: list = field(default_factory=list)


def orbit_from_state(scene: Scene, X, D, t: float, steps: int = STEPS_PER_PERIOD,
                     param: str = "motor.frequency", tol: float = ORBIT_TOL, log=None,
                     source: str = "") -> OrbitSeed:
    """The periodic orbit through a lab state at time t of a run of ``scene`` (module doc).

    Raises OrbitError (one line) when the state is steady in the motor's frame, does not
    return within RETURN_PERIODS motor periods, or the shooting does not converge.
    """
    say = log or (lambda s: None)
    sc = scene_in_force(scene, t)
    frame_at = FrameCache(sc, param, steps)
    mf = frame_at.own()
    Xm, Dm = motor_frame_state(scene, X, D, t)
    rt = return_time(mf, Xm, Dm, steps)
    if rt["steady"]:
        raise OrbitError(f"the state at t = {t:.6g} s is steady in the motor's frame (it moves "
                         f"{rt['d_max']:.2g} um over {RETURN_PERIODS:g} motor periods): the "
                         "twirling state, no orbit")
    if rt["T"] is None:
        raise OrbitError(f"the state at t = {t:.6g} s does not return within "
                         f"{RETURN_PERIODS:g} motor periods (closest {rt['d_return']:.3g} um of "
                         f"{rt['d_max']:.3g} um): not a periodic orbit in the motor's frame "
                         "(still a transient, or a torus)")
    say(f"motor-frame return after {rt['T'] * 1e3:.5g} ms (distance {rt['d_return']:.3g} um of "
        f"{rt['d_max']:.3g} um)")
    ref = (rt["X"], rt["D"])
    n6 = 6 * mf.n
    z0 = np.concatenate([np.zeros(n6), [rt["T"], mf.value]])
    try:
        z, info, traj = shoot_from(frame_at, z0, ref, fixed_parameter(n6), mf.value,
                                   steps=steps, tol=tol, log=say)
    except OrbitError as exc:
        raise OrbitError(f"the orbit through the state at t = {t:.6g} s did not converge: {exc}"
                         ) from None
    return OrbitSeed(scene=sc, mf=mf, ref=ref, z=z, info=info, traj=traj, T_return=rt["T"],
                     d_return=rt["d_return"], d_max=rt["d_max"], t_run=float(t), source=source)


def read_run_state(path, time: float | None = None, need_overwhirl: bool = True):
    """(scene, X, D, t, info) of a `whirl run` file's full state at ``time`` (default: the
    last output). One-line ConfigErrors for a missing or unreadable (truncated) file, a file
    without the full state (output.full), a time outside the run, and, with need_overwhirl,
    a run whose axis angle never passed 90 degrees up to that time."""
    import xarray as xr

    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"--from-run: {p}: no such file")
    try:
        with xr.open_dataset(p) as ds:
            ds = ds.load()
    except Exception as exc:  # noqa: BLE001 - netCDF/HDF5 raise many types on a bad file
        raise ConfigError(f"--from-run: {p}: not a readable run file "
                          f"({type(exc).__name__}: {str(exc).splitlines()[0][:80]})") from None
    if "config_toml" not in ds.attrs or "time" not in ds.coords:
        raise ConfigError(f"--from-run: {p}: not a `whirl run` output (no config_toml or time)")
    if "X" not in ds or "D" not in ds:
        raise ConfigError(f"--from-run: {p} stores no full state (X, D): rerun it with "
                          "--set output.full=true")
    ts = ds["time"].values
    if time is None:
        i = len(ts) - 1
    else:
        if not (ts[0] <= time <= ts[-1] + 1e-12):
            raise ConfigError(f"--time: {time:g} s is outside the run ({ts[0]:g}-{ts[-1]:g} s)")
        i = int(np.argmin(np.abs(ts - time)))
    X, D = ds["X"].values[i], ds["D"].values[i]
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(D))):
        raise ConfigError(f"--from-run: {p}: the state at t = {ts[i]:g} s is not finite "
                          f"(status {ds.attrs.get('status', '?')})")
    ang = ds["axis_angle"].values[: i + 1] if "axis_angle" in ds else np.zeros(1)
    info = {"time": float(ts[i]), "axis_angle": float(ang[-1]),
            "axis_angle_max": float(np.nanmax(ang)), "status": str(ds.attrs.get("status", "")),
            "source": str(p)}
    if need_overwhirl and not info["axis_angle_max"] > 90.0:
        raise ConfigError(f"--from-run: {p} never overwhirled up to t = {ts[i]:g} s (largest "
                          f"axis angle {info['axis_angle_max']:.1f} degree, 90 needed): run it "
                          "longer or above the Hopf point")
    try:
        scene = scene_from_toml(ds.attrs["config_toml"], name=str(ds.attrs.get("scene_name",
                                                                               p.stem)))
    except ConfigError as exc:
        raise ConfigError(f"--from-run: {p}: its stored scene is not valid ({exc})") from None
    return scene, X, D, float(ts[i]), info
