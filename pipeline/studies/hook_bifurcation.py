"""The hook's instability as a bifurcation problem (issue 30): thresholds, Greenhill, branch.

The scene is one phase of the vibrio schedule (sweeps/scenes/vibrio.toml: CCW 570 Hz with the
hook relaxed, ``schedule_entry(scene, 0)``), analysed in the frame turning with the motor
(solver.bifurcation). Three products:

1. **Thresholds** (``threshold``, ``thresholds_study`` -> results/hook-thresholds.nc): the Hopf
   point of the twirling state in the relaxed hook's bending modulus a_relax
   (``moduli.hook_a_relaxed``, g um^3/s^2) at each hook length L_h = n ds (n = 2..13; L_h is
   discrete, one threshold per n), and in the motor frequency omega (Hz) at a_relax = 2e-4 and
   L_h = 3 ds. Twirling is stable for a_relax above the threshold (d Re lambda / d a_relax <
   0). Each threshold carries the crossing frequency omega_0 = Im lambda (rad/s, motor frame),
   the first Lyapunov coefficient l1 at several difference steps h (solver.bifurcation.hopf:
   its error is the spread max - min over h = 0.005..0.04 chart units) and the criticality
   (l1 > 0: subcritical).

2. **Greenhill's estimate** (``motor_torque``, ``greenhill_modulus``). A straight rod of
   bending modulus a_h and length L_h under an axial twisting moment M buckles (hinged ends,
   Greenhill 1883) at

       M_c = 2 pi a_h / L_h,    i.e.    a_G = M_t L_h / (2 pi)     [g um^3/s^2]

   is the modulus below which the hook would buckle under the moment M_t it carries. M_t is the
   motor's torque in the steady state, from the rod's torque balance: the elastic loads are
   internal (sum over all points of x_k x f_k + n_k = 0 for the discrete rod), and the load at
   the tethered point 0 is taken by the motor, so the torque the rod applies to the fluid is

       M_t = e_z . sum_{k >= 1} [ (X_k - X_0) x f_k ds + n_k ds ]  = - e_z . (load at point 0)

   (g um^2/s^2; f_k ds, n_k ds the point loads of solver.elastic.point_loads at the steady
   state, point 0's before the tether absorbs it). In steady twirling that is the torque of
   the motor on the rod. The hook's own twisting moment N . D3 (mean over its half points)
   is reported too (``hook_twist_moment``). The ratio a_HB / a_G says how far the model's
   hook is from the hinged-end column: a_HB > a_G means twirling destabilises at a smaller
   moment than 2 pi a_h / L_h (the hook's ends are not hinged on rigid supports: one end is
   the motor, the other the filament, which bends and turns with it).

3. **The buckled branch** (``branch_study`` -> results/hook-branch.nc): the periodic orbits in
   the motor's frame born at the HB in a_relax (crossing frequency 3557.6 rad/s: a Hopf
   bifurcation, not a steady one), continued in a_relax by
   pipeline.studies.branch.run_branch, with Floquet stability and the fold(s). The amplitude
   is the paper's buckling angle: the largest and smallest angle between z and the helical
   axis along the orbit (the cube's axis_angle_max / axis_angle_min, degree).

Bad input (``HookBifurcationError``, one line, exit code 2 on the command line): a scene
without a hook (rod.hook_length = 0), a range with no crossing (the growth rate of the
rightmost complex pair has the same sign at both ends).

Measured costs (2 shared cores): one threshold 4-8 s at ds = 0.03125 um (148 points).
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from solver.config import ConfigError, Scene, scene_from_toml

SCENE = Path("sweeps/scenes/vibrio.toml")
THRESHOLDS_OUT = Path("results/hook-thresholds.nc")
BRANCH_OUT = Path("results/hook-branch.nc")
VALIDATION_OUT = Path("results/hook-branch-validation.json")
KEY = "moduli.hook_a_relaxed"
LENGTHS = tuple(range(2, 14))  # L_h / ds
LYAP_STEPS = (0.005, 0.01, 0.02, 0.04)  # chart units (um, rad): l1's difference steps
A_PAPER = 2e-4  # g um^3/s^2: the paper's relaxed hook modulus
RELAXED_PHASE = 0.03  # s: the relaxed phase of the vibrio schedule (0-30 ms)
N_PAPER = 3  # L_h / ds of the paper's hook
GREENHILL_GUESS = 1.5  # a_HB ~ 1.5 a_G: only the starting guess of the search per length
RANGE_FACTOR = 4.0  # default search range: [guess / f, guess * f]
BRANCH_RANGE = (0.6e-4, 2.5e-4)  # g um^3/s^2: the a_relax range of the branch
BRANCH_STEPS = 256  # flow steps per period (measured: module doc of branch_study)


class HookBifurcationError(ConfigError):
    """Bad input to the hook's bifurcation studies (one line)."""


def _say(log):
    return log or (lambda s: sys.stderr.write(s + "\n"))


def hook_scene(path: str | Path = SCENE, sets=(), at: float = 0.0) -> Scene:
    """The scene of the motor's frame: the schedule entry in force at ``at`` (s)."""
    from solver.bifurcation.steady import schedule_entry
    from solver.config import load_scene

    if not Path(path).is_file():
        raise HookBifurcationError(f"{path}: no such scene file")
    return schedule_entry(load_scene(str(path), list(sets)), at)


def require_hook(scene: Scene) -> None:
    """A hook study needs a hook: rod.hook_length > 0 and a motor."""
    if not scene.rod.hook_length > 0.0:
        raise HookBifurcationError(
            f"scene {scene.name!r} has no hook (rod.hook_length = {scene.rod.hook_length:g}): "
            "the hook's threshold needs rod.hook_length > 0")
    if not scene.motor.enabled:
        raise HookBifurcationError(f"scene {scene.name!r}: motor.enabled = false (no motor torque)")


def with_segments(scene: Scene, n: int) -> Scene:
    """The scene with rod.hook_length = n ds (um)."""
    from solver.bifurcation.frame import with_value

    return with_value(scene, "rod.hook_length", n * scene.rod.ds)


def motor_torque(ss) -> dict:
    """The motor torque M_t and the hook's twisting moment of a steady state (module doc).

    Returns {"motor_torque": M_t (g um^2/s^2, e_z component), "motor_torque_vec": the vector,
    "hook_twist_moment": mean of N . D3 over the hook's half points (g um^2/s^2, the sign of
    the rod's convention), "balance": |sum over all points| / |M_t| (the discrete rod's internal
    loads sum to zero: ~1e-15)}.
    """
    from solver.bifurcation.frame import MotorFrame
    from solver.elastic import point_loads, strains_of

    fr = MotorFrame(ss.scene)
    ds, _eps, _mu, a, b, Om, g0 = fr.mat
    X = np.ascontiguousarray(ss.X, dtype=float)
    Dh, kap, gam = strains_of(X, np.ascontiguousarray(ss.D, dtype=float), ds)
    M = X.shape[0]
    Fh, Nh = np.empty((M - 1, 3)), np.empty((M - 1, 3))
    f, n = np.empty((M, 3)), np.empty((M, 3))
    point_loads(X, Dh, kap, gam, a, b, Om, g0, Fh, Nh, f, n)
    r = X - X[0]
    tq = np.cross(r[1:], f[1:]).sum(axis=0) + n[1:].sum(axis=0)
    tq0 = np.cross(r[0], f[0]) + n[0]
    nh = ss.scene.n_hook
    twist = float(np.mean(np.einsum("kd,kd->k", Nh[:nh], Dh[:nh, 2]))) if nh else math.nan
    return {"motor_torque": float(tq[2]), "motor_torque_vec": tq,
            "hook_twist_moment": twist,
            "balance": float(np.linalg.norm(tq + tq0) / max(abs(tq[2]), 1e-300))}


def greenhill_modulus(M_t: float, L_h: float) -> float:
    """a_G = |M_t| L_h / (2 pi) (g um^3/s^2): Greenhill's critical bending modulus of a
    hinged rod of length L_h (um) under the twisting moment M_t (g um^2/s^2)."""
    return abs(M_t) * L_h / (2.0 * math.pi)


def _growth(scene: Scene, key: str, p: float):
    """(Re, Im) of the rightmost complex eigenvalue at key = p, and the steady state."""
    from solver.bifurcation.hopf import HopfError, growth_rate
    from solver.bifurcation.steady import SteadyStateError

    try:
        lam, ss = growth_rate(scene, key, p)
    except (HopfError, SteadyStateError) as exc:
        raise HookBifurcationError(f"{key} = {p:g}: {exc}") from None
    return complex(lam), ss


def _end_growth(scene: Scene, key: str, p: float, mid: float, say, tries: int = 3):
    """(p, lambda) at an end of the range; where the steady state does not converge there
    (far on the unstable side a soft hook has no twirling state Newton reaches), the end
    moves to the geometric mean of itself and ``mid``, at most ``tries`` times."""
    for _ in range(tries):
        try:
            return p, _growth(scene, key, p)[0]
        except HookBifurcationError as exc:
            q = math.sqrt(p * mid)
            say(f"  {key} = {p:.4g}: no steady state ({str(exc)[:60]}...); end moved to {q:.4g}")
            p = q
    return p, _growth(scene, key, p)[0]


def threshold(scene: Scene, key: str = KEY, lo: float | None = None, hi: float | None = None,
              guess: float | None = None, steps=LYAP_STEPS, check_range: bool = True,
              log=None) -> dict:
    """The Hopf point of the twirling state in ``key`` within [lo, hi] (module doc).

    With check_range, the growth rate Re lambda of the rightmost complex pair is computed at
    lo and hi first (a full spectrum each); the same sign at both ends is "no crossing"
    (HookBifurcationError). guess: the search's start (default: the geometric mean of lo, hi).
    Returns the Hopf point's figures, the motor torque there and Greenhill's a_G.
    """
    from solver.bifurcation.frame import value_of
    from solver.bifurcation.hopf import HopfError, hopf_point
    from solver.bifurcation.steady import SteadyStateError

    say = _say(log)
    require_hook(scene)
    t0 = time.perf_counter()
    ends = {}
    bounded = lo is not None and hi is not None
    if bounded:
        if not (0.0 < lo < hi and math.isfinite(hi)):
            raise HookBifurcationError(f"range [{lo:g}, {hi:g}] of {key}: need 0 < lo < hi")
        if check_range:
            mid = guess if guess is not None and lo < guess < hi else math.sqrt(lo * hi)
            (lo, g_lo), (hi, g_hi) = (_end_growth(scene, key, e, mid, say) for e in (lo, hi))
            ends = {"re_lo": g_lo.real, "re_hi": g_hi.real, "lo": lo, "hi": hi}
            if g_lo.real * g_hi.real > 0.0:
                raise HookBifurcationError(
                    f"no crossing of {key} in [{lo:g}, {hi:g}] (L_h = {scene.n_hook} ds): "
                    f"Re lambda = {g_lo.real:.4g} and {g_hi.real:.4g} 1/s at the ends")
        if guess is None:
            guess = math.sqrt(lo * hi)
    try:
        hp = hopf_point(scene, key=key, guess=guess, start="auto",
                        lyapunov_steps=tuple(steps))
    except (HopfError, SteadyStateError) as exc:
        raise HookBifurcationError(f"{key}: no Hopf point ({exc})") from None
    if bounded and not (lo <= hp.omega_hb <= hi):
        raise HookBifurcationError(f"no crossing of {key} in [{lo:g}, {hi:g}]: the search "
                                   f"found one at {hp.omega_hb:.6g}")
    l1s = hp.lyapunov_steps
    tq = motor_torque(hp.steady)
    L_h = scene.rod.hook_length
    a_here = float(value_of(hp.steady.scene, KEY))
    out = {
        "value": hp.omega_hb, "crossing_frequency": hp.crossing_frequency,
        "precession_frequency": hp.precession_frequency, "growth_slope": hp.growth_slope,
        "lyapunov": hp.lyapunov, "lyapunov_error": max(l1s.values()) - min(l1s.values()),
        "lyapunov_steps": {str(k): v for k, v in l1s.items()},
        "lyapunov_per_point": hp.lyapunov_per_point,
        "criticality": hp.criticality,
        "sign_decided": bool(min(l1s.values()) > 0.0 or max(l1s.values()) < 0.0),
        "rightmost": hp.rightmost, "residual": hp.residual,
        "motor_torque": tq["motor_torque"], "hook_twist_moment": tq["hook_twist_moment"],
        "greenhill_modulus": greenhill_modulus(tq["motor_torque"], L_h),
        "hook_a_relaxed_at_hb": a_here, "segments": scene.n_hook,
        "hook_length": L_h, "ds": scene.rod.ds, "points": int(hp.steady.X.shape[0]),
        "wall_time_s": time.perf_counter() - t0, **ends,
    }
    say(f"  L_h = {out['segments']} ds ({L_h:.5g} um, ds {scene.rod.ds:g}): {key} = "
        f"{hp.omega_hb:.6g}, Im lambda = {hp.crossing_frequency:.5g} rad/s, l1 = "
        f"{hp.lyapunov:.4g} +- {out['lyapunov_error']:.2g} ({hp.criticality}), M_t = "
        f"{tq['motor_torque']:.4g} g um^2/s^2, Greenhill a_G = {out['greenhill_modulus']:.4g}; "
        f"{out['wall_time_s']:.1f} s")
    return out


def _default_range(sc: Scene) -> tuple[float, float, float]:
    """(lo, hi, guess) of a_relax for the hook of scene sc: the guess GREENHILL_GUESS x a_G
    with M_t of the steady state at the scene's own a_relax; the range a factor RANGE_FACTOR
    about it."""
    from solver.bifurcation.steady import SteadyStateError, steady_state

    try:
        ss = steady_state(sc)
    except SteadyStateError as exc:
        raise HookBifurcationError(f"L_h = {sc.n_hook} ds: steady state: {exc}") from None
    g = GREENHILL_GUESS * greenhill_modulus(motor_torque(ss)["motor_torque"], sc.rod.hook_length)
    return g / RANGE_FACTOR, g * RANGE_FACTOR, g


def thresholds(scene: Scene, lengths=LENGTHS, lo: float | None = None, hi: float | None = None,
               log=None) -> list[dict]:
    """threshold() in a_relax at each L_h = n ds, n in lengths (module doc). lo, hi: one
    range for every length (default: a factor RANGE_FACTOR about GREENHILL_GUESS x a_G)."""
    say = _say(log)
    require_hook(scene)
    rows = []
    for i, n in enumerate(lengths):
        if int(n) < 1:
            raise HookBifurcationError(f"hook length {n} ds: need >= 1 segment")
        sc = with_segments(scene, int(n))
        if lo is None or hi is None:
            a, b, g = _default_range(sc)
        else:
            a, b, g = lo, hi, None
        say(f"[{i + 1}/{len(lengths)}] threshold in {KEY} at L_h = {n} ds in [{a:.3g}, {b:.3g}]")
        row = threshold(sc, KEY, a, b, guess=g, log=say)
        try:  # the growth rate at the paper's a_relax: how fast a 30 ms relaxed phase buckles
            lam, _ = _growth(sc, KEY, A_PAPER)
            row["re_at_paper"], row["im_at_paper"] = lam.real, lam.imag
        except HookBifurcationError:
            row["re_at_paper"] = row["im_at_paper"] = math.nan
        say(f"    at a_relax = {A_PAPER:g}: Re lambda = {row['re_at_paper']:.4g} 1/s "
            f"({row['re_at_paper'] * RELAXED_PHASE:.3g} e-folds in the {RELAXED_PHASE * 1e3:g} ms "
            "relaxed phase)")
        rows.append(row)
    return rows


def resolution_check(scene: Scene, n: int = 6, factors=(0.5, 1, 2), log=None) -> list[dict]:
    """The threshold of the same physical hook (L_h = n ds of the scene) at ds / f for f in
    factors, with eps held at the scene's eps (fluid.eps set explicitly) and the filament the
    same: f = 0.5, 1, 2 give n/2, n, 2 n hook segments. A resolution where no twirling state
    converges is a row of NaN with the reason in ``error`` (measured: ds/2 = 0.015625 um with
    eps = 10 ds, no start converges: the ramp stalls at 170 Hz, Newton from the helix stops
    at rms 0.065 um/s)."""
    from solver.bifurcation.frame import with_value

    say = _say(log)
    require_hook(scene)
    ds0 = scene.rod.ds
    eps0 = scene.fluid.eps if scene.fluid.eps is not None else scene.fluid.eps_over_ds * ds0
    L_h = n * ds0
    rows = []
    prev = None
    for f in factors:
        try:  # the hook first (a whole number of segments at both ds), then ds
            sc = with_value(scene, "fluid.eps", float(eps0))
            sc = with_value(sc, "rod.hook_length", L_h)
            sc = with_value(sc, "rod.ds", ds0 / f)
            say(f"resolution: ds = {ds0 / f:g} um, eps = {eps0:g} um, L_h = {L_h:g} um "
                f"({sc.n_hook} segments)")
            a, b, g = _default_range(sc) if prev is None else (
                prev / RANGE_FACTOR, prev * RANGE_FACTOR, prev)
            r = threshold(sc, KEY, a, b, guess=g, check_range=False, log=say)
            prev = r["value"]
            r["error"] = ""
        except ConfigError as exc:  # HookBifurcationError included
            say(f"  no threshold at ds = {ds0 / f:g}: {exc}")
            r = {k: math.nan for k in ("value", "crossing_frequency", "lyapunov_per_point",
                                       "lyapunov_error", "motor_torque", "wall_time_s")}
            r.update(ds=ds0 / f, segments=int(round(L_h * f / ds0)), error=str(exc)[:300])
        r["ds_factor"] = f
        rows.append(r)
    return rows


def omega_threshold(scene: Scene, a_relax: float = A_PAPER, n: int = N_PAPER,
                    lo: float = 600.0, hi: float = 2000.0, guess: float | None = 1000.0,
                    log=None) -> dict:
    """The Hopf point in motor.frequency (Hz) at a_relax and L_h = n ds. The default guess:
    M_t ~ omega (Stokes) and the threshold modulus ~ M_t, so omega_HB ~ 570 Hz x 2e-4 / 1.12e-4
    ~ 1000 Hz if the 570 Hz threshold scales with the torque."""
    from solver.bifurcation.frame import with_value

    sc = with_value(with_segments(scene, n), KEY, float(a_relax))
    _say(log)(f"threshold in motor.frequency at {KEY} = {a_relax:g}, L_h = {n} ds in "
              f"[{lo:g}, {hi:g}] Hz")
    return threshold(sc, "motor.frequency", lo, hi, guess=guess, log=log)


# ---- the cube --------------------------------------------------------------------------------

# A cube's variables as tables of (name, source, units, long_name): source is the key of a
# threshold row (threshold()) or a function of the row.
_LENGTH_VARS = (  # over hook_segments, one row per length
    ("a_relax_hb", "value", "g um^3/s^2", "relaxed hook bending modulus at the Hopf point "
     "(twirling stable above it)"),
    ("crossing_frequency", "crossing_frequency", "rad/s",
     "Im lambda of the critical pair at the Hopf point (motor frame)"),
    ("precession_frequency", "precession_frequency", "Hz",
     "lab frequency of the critical mode, omega - Im lambda / 2 pi"),
    ("growth_slope", "growth_slope", "1/s per g um^3/s^2",
     "d Re lambda / d a_relax at the Hopf point"),
    ("lyapunov", "lyapunov", "1/(s um^2)", "first Lyapunov coefficient l1 (difference step "
     "0.02; sign invariant, > 0 subcritical)"),
    ("lyapunov_error", "lyapunov_error", "1/(s um^2)",
     "spread max - min of l1 over difference steps 0.005, 0.01, 0.02, 0.04"),
    ("lyapunov_per_point", "lyapunov_per_point", "1/(s um^2)",
     "n l1: comparable across resolutions"),
    ("subcritical", lambda r: int(r["criticality"] == "subcritical"), "1",
     "1: l1 > 0 (subcritical), 0: supercritical"),
    ("sign_decided", lambda r: int(r["sign_decided"]), "1",
     "1: l1 has the same sign at every difference step"),
    ("motor_torque", "motor_torque", "g um^2/s^2", "motor torque M_t of the steady state at "
     "the Hopf point (e_z . torque of the rod's loads on the fluid, free points)"),
    ("hook_twist_moment", "hook_twist_moment", "g um^2/s^2",
     "mean twisting moment N . D3 over the hook's half points at the Hopf point"),
    ("greenhill_modulus", "greenhill_modulus", "g um^3/s^2",
     "Greenhill's critical modulus a_G = M_t L_h / (2 pi)"),
    ("hb_over_greenhill", lambda r: r["value"] / r["greenhill_modulus"], "1",
     "a_relax_hb / a_G"),
    ("paper_margin", lambda r: r["value"] / A_PAPER, "1",
     "a_relax_hb / 2e-4: > 1 means twirling is unstable at the paper's a_relax"),
    ("hook_length", "hook_length", "um", "hook length L_h = n ds"),
    ("growth_rate_paper", lambda r: r.get("re_at_paper", math.nan), "1/s",
     "Re lambda of the rightmost complex pair at a_relax = 2e-4 (twirling at the paper's "
     "relaxed modulus)"),
    ("efolds_relaxed_phase", lambda r: r.get("re_at_paper", math.nan) * RELAXED_PHASE, "1",
     "Re lambda at a_relax = 2e-4 times the 30 ms relaxed phase"),
    ("wall_time", "wall_time_s", "s", "wall time of the threshold (steady states, spectra, l1)"),
)
_RESOLUTION_VARS = (  # over ds_factor, one row per resolution (resolution_check)
    ("resolution_a_relax_hb", "value", "g um^3/s^2",
     "threshold a_relax of the same physical hook (L_h = 6 ds of the scene) at ds / f "
     "(NaN: no twirling state converged, resolution_errors_json)"),
    ("resolution_ds", "ds", "um", "segment length of the check"),
    ("resolution_segments", "segments", "1", "hook segments of the check"),
    ("resolution_crossing_frequency", "crossing_frequency", "rad/s",
     "Im lambda at the check's Hopf point"),
    ("resolution_lyapunov_per_point", "lyapunov_per_point", "1/(s um^2)",
     "n l1 at the check's Hopf point"),
    ("resolution_lyapunov_error", "lyapunov_error", "1/(s um^2)",
     "spread of l1 over the difference steps"),
    ("resolution_motor_torque", "motor_torque", "g um^2/s^2",
     "motor torque at the check's Hopf point"),
    ("resolution_wall_time", "wall_time_s", "s", "wall time of the check"),
)
_OMEGA_VARS = (  # scalars, from the one row of omega_threshold
    ("omega_hb", "value", "Hz", "motor frequency at the Hopf point at a_relax = 2e-4, "
     "L_h = 3 ds (twirling stable below)"),
    ("omega_hb_crossing_frequency", "crossing_frequency", "rad/s",
     "Im lambda at the Hopf point in omega"),
    ("omega_hb_lyapunov", "lyapunov", "1/(s um^2)", "l1 at the Hopf point in omega"),
    ("omega_hb_lyapunov_error", "lyapunov_error", "1/(s um^2)",
     "spread of l1 over the difference steps"),
    ("omega_hb_growth_slope", "growth_slope", "1/(s Hz)", "d Re lambda / d omega"),
    ("omega_hb_motor_torque", "motor_torque", "g um^2/s^2",
     "motor torque at the Hopf point in omega"),
    ("omega_hb_greenhill_modulus", "greenhill_modulus", "g um^3/s^2",
     "a_G = M_t L_h / (2 pi) there"),
)


def _variables(table, rows, dim: str | None = None, dtype=None) -> dict:
    """{name: xarray Variable with units and long_name} of a table (above): over ``dim``, one
    value per row of ``rows``; with dim None, a scalar (float) of the one row ``rows``."""
    import xarray as xr

    out = {}
    for name, src, units, long_name in table:
        get = src if callable(src) else (lambda r, k=src: r[k])
        dims, val = (((), float(get(rows))) if dim is None else
                     ((dim,), np.asarray([get(r) for r in rows], dtype=dtype)))
        out[name] = xr.Variable(dims, val, {"units": units, "long_name": long_name})
    return out


def thresholds_dataset(rows, omega_row=None, resolution=None, scene: Scene | None = None,
                       wall_s: float = math.nan):
    """The thresholds as an xarray Dataset over hook_segments (units, long_name on each)."""
    import xarray as xr

    from pipeline.sweeps.store import provenance
    from solver.version import code_version

    n = np.array([r["segments"] for r in rows], dtype=int)
    ds = xr.Dataset(_variables(_LENGTH_VARS, rows, "hook_segments"),
                    coords={"hook_segments": ("hook_segments", n)})
    ds["hook_segments"].attrs = {"units": "1", "long_name": "hook length L_h / ds"}
    if resolution:
        f = np.array([r["ds_factor"] for r in resolution], dtype=float)
        ds = ds.assign_coords(ds_factor=("ds_factor", f))
        ds["ds_factor"].attrs = {"units": "1", "long_name": "ds of the scene / ds of the check "
                                 "(same physical hook, eps held)"}
        ds.update(_variables(_RESOLUTION_VARS, resolution, "ds_factor", float))
        ds.attrs["resolution_errors_json"] = json.dumps([r.get("error", "") for r in resolution])
        ds.attrs["resolution_eps_um"] = 0.15625
    if omega_row is not None:
        ds.update(_variables(_OMEGA_VARS, omega_row))
        ds.attrs["omega_hb_criticality"] = omega_row["criticality"]
    ds.attrs.update({
        "title": "thresholds of the hook's instability (issue 30): Hopf points of twirling in "
                 "a_relax per hook length and in omega",
        "param": KEY,
        **(provenance(scene) if scene is not None
           else {"code_version": code_version(), "config_toml": ""}),
        "lyapunov_steps": json.dumps(list(LYAP_STEPS)),
        "rows_json": json.dumps(rows, default=float),
        "wall_time_s": float(wall_s),
        "greenhill": "a_G = M_t L_h / (2 pi): hinged-end Greenhill column under the motor "
                     "torque M_t",
    })
    return ds


def threshold_part(scene_path: str, name: str, sets=(), lo: float | None = None,
                   hi: float | None = None, log=None):
    """One independent part of thresholds_study (one Dask task): "resolution" (the check's
    rows), "omega" (the HB in omega) or a hook length n (its row of thresholds()).
    Returns (result, wall time in s)."""
    t0 = time.perf_counter()
    scene = hook_scene(scene_path, sets)
    if name == "resolution":
        r = resolution_check(scene, log=log)
    elif name == "omega":
        r = omega_threshold(scene, log=log)
    else:
        r = thresholds(scene, [int(name)], lo, hi, log=log)[0]
    return r, time.perf_counter() - t0


def thresholds_study(scene_path: str | Path = SCENE, out: str | Path = THRESHOLDS_OUT,
                     lengths=LENGTHS, sets=(), lo: float | None = None, hi: float | None = None,
                     omega: bool = True, resolution: bool = True, scheduler=None, workers=None,
                     log=None) -> Path:
    """Thresholds per length, the HB in omega and the resolution check -> ``out`` (netCDF).

    Each length, the omega HB and the resolution check are independent: one Dask task each on
    the sweep engine's client (scheduler, or a LocalCluster of ``workers``, default 2; 1 runs
    them here in turn). Measured: 703 s in turn at 14b400b, the parts 7-78 s per length."""
    from pipeline.sweeps.execute import open_client

    say = _say(log)
    t0 = time.perf_counter()
    scene = hook_scene(scene_path, sets)
    require_hook(scene)
    bad = [n for n in lengths if int(n) < 1]
    if bad:
        raise HookBifurcationError(f"hook length {bad[0]} ds: need >= 1 segment")
    names = threshold_names(lengths, omega, resolution)
    if (workers == 1 and scheduler is None) or len(names) == 1:
        parts = {n: threshold_part(str(scene_path), n, tuple(sets), lo, hi, log=say)
                 for n in names}
    else:
        with open_client(scheduler, workers or 2) as client:
            parts = gather_thresholds(client, scene_path, names, sets, lo, hi, say)
    out = write_thresholds(parts, lengths, scene, time.perf_counter() - t0,
                           workers_label(scheduler, workers), out)
    say(f"{out}: {len(lengths)} thresholds ({time.perf_counter() - t0:.0f} s)")
    return out


def gather_thresholds(client, scene_path, names, sets, lo, hi, say) -> dict:
    """threshold_part for each name as one Dask task on ``client``, each reported as it
    comes back: {name: (result, wall s)}."""
    from pipeline.sweeps.execute import gather_named

    def done(name, r):
        row = r[0][-1] if isinstance(r[0], list) else r[0]
        say(f"threshold part {name}: {'omega' if name == 'omega' else KEY} = "
            f"{row.get('value', math.nan):.6g} ({r[1]:.0f} s)")

    return gather_named(client, threshold_part, names, (str(scene_path), tuple(sets), lo, hi),
                        key="hook-threshold", label="hook threshold", on_done=done)


def workers_label(scheduler, workers) -> str | int:
    """What ran a study's tasks, for its outputs: the scheduler's address, else the
    LocalCluster's worker count (default 2; 1 also when they ran here in turn)."""
    return scheduler or int(workers or 2)


def threshold_names(lengths, omega: bool = True, resolution: bool = True) -> list[str]:
    """thresholds_study's task names, the longest first (the resolution check's failing
    ds / 2 start, then omega), then the lengths."""
    return (["resolution"] if resolution else []) + (["omega"] if omega else []) + [
        str(int(n)) for n in lengths]


def write_thresholds(parts: dict, lengths, scene: Scene, wall_s: float, workers,
                     out: str | Path) -> Path:
    """The thresholds cube from threshold_part's results {name: (result, wall s)}."""
    from pipeline.sweeps.store import write_atomic

    rows = [parts[str(int(n))][0] for n in lengths]
    ds = thresholds_dataset(rows, parts.get("omega", (None,))[0],
                            parts.get("resolution", (None,))[0], scene, wall_s)
    # where the time goes: each task's own wall time (s)
    ds.attrs["parts_wall_time_json"] = json.dumps({n: v[1] for n, v in parts.items()})
    ds.attrs["workers"] = workers
    return write_atomic(ds, out)  # its folder made


# ---- the buckled branch ----------------------------------------------------------------------

def branch_study(scene_path: str | Path = SCENE, out: str | Path = BRANCH_OUT, sets=(),
                 lo: float = BRANCH_RANGE[0], hi: float = BRANCH_RANGE[1],
                 steps: int = BRANCH_STEPS, max_orbits: int = 80, stop_after_fold: int = 6,
                 floquet_every: int = 2, angle_max: float = 90.0, flow_check: bool = True,
                 log=None) -> Path:
    """The periodic orbits born at the HB in a_relax, continued in a_relax over [lo, hi]
    (pipeline.studies.branch.run_branch: pseudo-arclength, Floquet multipliers every
    floquet_every orbits and where the stability changes, folds refined to FOLD_TOL), on the
    scene's schedule entry at t = 0 (570 Hz, hook relaxed). The branch ends at the range's
    ends, stop_after_fold orbits past a fold, max_orbits, or where the orbit's largest axis
    angle passes angle_max (degree). With flow_check, each fold orbit is re-solved at 2 x steps
    (its amplitude fixed, a_relax free): attrs fold_check_json holds the change of a_relax and
    T, the flow's discretisation error at the fold.
    """
    import xarray as xr

    from pipeline.studies.branch import run_branch
    from pipeline.sweeps.store import write_atomic
    from solver.bifurcation.continuation import BranchError

    say = _say(log)
    scene = hook_scene(scene_path, sets)
    require_hook(scene)
    if not (0.0 < lo < hi):
        raise HookBifurcationError(f"range [{lo:g}, {hi:g}] of {KEY}: need 0 < lo < hi")
    t0 = time.perf_counter()
    try:
        path, br = run_branch(scene, KEY, lo=lo, hi=hi, guess=None, out=Path(out), steps=steps,
                              max_orbits=max_orbits, stop_after_fold=stop_after_fold,
                              floquet_every=floquet_every, angle_range=(0.0, angle_max), log=say)
    except BranchError as exc:
        raise HookBifurcationError(f"hook branch: {exc}") from None
    checks = []
    if flow_check:
        for f in br.folds:
            say(f"fold at {KEY} = {f.value:.7g}: re-solving orbit {f.orbit_index} at "
                f"{2 * steps} steps per period ...")
            try:
                c = br.flow_check(f.orbit_index, 2)
            except Exception as exc:  # a failed check is reported, not fatal
                c = {"error": f"{type(exc).__name__}: {exc}"}
            c["orbit"] = int(f.orbit_index)
            checks.append(c)
            say(f"  {c}")
    with xr.open_dataset(path) as ds:
        ds = ds.load()
    ds.attrs["fold_check_json"] = json.dumps(checks, default=float)
    ds.attrs["hook_study"] = "issue 30: the buckled branch of the hook (hook_bifurcation)"
    ds.attrs["study_wall_time_s"] = float(time.perf_counter() - t0)
    write_atomic(ds, path)
    return path


# ---- the buckled branch at each hook length (Fig. 8b) ----------------------------------------

BRANCH_LENGTHS = (2, 4, 5, 6, 7, 8)  # L_h / ds besides the paper's 3 (results/hook-branch.nc)
LENGTH_BRANCH_DIR = Path("results/hook-branches")  # one branch cube per length
LENGTH_BRANCHES_OUT = Path("results/hook-length-branches.nc")
EDGE_FACTOR = 1.03  # the basin's edge compared across lengths at a_relax = 1.03 a_HB(L_h)
# (measured: the 7 and 8 ds branches pass 32 degree by 1.046 and 1.044 a_HB)
TURN_REL = 1e-4  # a fall of a_relax by more than this (relative) is a turn of the branch
LENGTH_ANGLE_MAX = 32.0  # degree: each length's branch ends here (past 1.03 a_HB at every length)


def edge_angles(b, a_hb: float) -> dict:
    """From one branch cube: the buckling angle (largest axis angle along the orbit) of the
    unstable buckled orbit at a_relax = EDGE_FACTOR a_HB and at the paper's 2e-4, linear in
    a_relax between the orbits (nan where the branch does not reach the value), and the
    largest a_relax and angle reached."""
    p, am = b["value"].values, b["axis_angle_max"].values
    # the branch up to its first turn in a_relax; next to the HB the orbits sit at one a_relax
    # to ~1e-6 (relative) with that much jitter, so a turn is a fall of more than TURN_REL
    fall = np.nonzero(np.diff(p) < -TURN_REL * np.abs(p[:-1]))[0]
    k = int(fall[0]) + 1 if fall.size else p.size
    p, am = p[:k], am[:k]
    keep = np.concatenate([[True], np.diff(p) > 0])  # np.interp needs increasing abscissae
    p, am = p[keep], am[keep]

    def at(x):
        return float(np.interp(x, p, am)) if p[0] <= x <= p[-1] else math.nan

    return {"angle_edge": at(EDGE_FACTOR * a_hb), "angle_paper": at(A_PAPER),
            "p_start": float(p[0]), "p_reached": float(p[-1]), "angle_reached": float(am[-1])}


def length_branch_task(scene_path: str, n: int, a_hb: float, results: str = "results",
                       steps: int = BRANCH_STEPS, angle_max: float = LENGTH_ANGLE_MAX,
                       sets=(), max_orbits: int = 40) -> dict:
    """The buckled branch at L_h = n ds from its HB (near a_hb, the threshold cube's) up in
    a_relax to angle_max degree or max(1.3 a_hb, 1.05 x 2e-4), Floquet every 4th orbit,
    stored in results/hook-branches/L<n>.nc (a rerun resumes); returns its summary."""
    from pipeline.studies.branch import run_branch
    from solver.bifurcation.continuation import BranchError

    def say(msg):
        sys.stderr.write(f"[hook branch {n} ds] {msg}\n")

    scene = with_segments(hook_scene(scene_path, sets), n)
    hi = max(1.3 * a_hb, 1.05 * A_PAPER) if a_hb < A_PAPER else 1.3 * a_hb
    out = Path(results) / LENGTH_BRANCH_DIR.name / f"L{n}.nc"
    try:
        path, br = run_branch(scene, KEY, lo=0.8 * a_hb, hi=hi, guess=a_hb, out=out,
                              steps=steps, max_orbits=max_orbits, stop_after_fold=3,
                              floquet_every=4,
                              angle_range=(0.0, angle_max), log=say)
    except BranchError as exc:
        raise HookBifurcationError(f"hook branch at {n} ds: {exc}") from None
    return length_row(path, n)


def length_row(path: Path, n: int) -> dict:
    """One hook length's summary from its branch cube (edge_angles and the cube's HB)."""
    import xarray as xr

    with xr.open_dataset(path) as b:
        b = b.load()
    return {"n": n, "a_hb": float(b.attrs["p_hb"]), "lyapunov": float(b.attrs["lyapunov"]),
            **edge_angles(b, float(b.attrs["p_hb"])), "orbits": int(b.sizes["orbit"]),
            "unstable_from": _first_unstable_angle(b, _stability(b)),
            "end_reason": str(b.attrs.get("end_reason", "")),
            "folds": len(json.loads(b.attrs.get("folds_json", "[]"))),
            "wall_s": _orbit_seconds(b), "path": str(path)}


def _first_unstable_angle(b, st) -> float:
    """The smallest buckling angle of an orbit computed unstable (nan: none)."""
    k = np.nonzero(st == 0)[0] if st.size else []
    return float(b["axis_angle_max"].values[k[0]]) if len(k) else math.nan


def length_branches_study(scene_path: str | Path = SCENE, lengths=BRANCH_LENGTHS,
                          results: str | Path = "results", scheduler=None, workers=None,
                          stored_only: bool = False, angle_max: float = LENGTH_ANGLE_MAX,
                          max_orbits: int = 40, log=None) -> Path:
    """One buckled branch per hook length (Dask tasks on the sweep engine's client; each
    resumes from results/hook-branches/L<n>.nc, up to angle_max degree or max_orbits), then
    their summary cube (length_branches_cube over ``lengths``). stored_only: only the cube,
    from the stored branches."""
    import xarray as xr

    from pipeline.sweeps.execute import gather_named, open_client

    say = _say(log)
    results = Path(results)
    tp, bp = results / THRESHOLDS_OUT.name, results / BRANCH_OUT.name
    if not tp.is_file() or not bp.is_file():
        raise HookBifurcationError(f"{tp} and {bp} are needed first (make hook-thresholds "
                                   "hook-branch)")
    with xr.open_dataset(tp) as t:
        hb = dict(zip((int(x) for x in t.hook_segments.values),
                      (float(x) for x in t.a_relax_hb.values), strict=True))
    missing = [n for n in lengths if n not in hb or not math.isfinite(hb[n])]
    if missing:
        raise HookBifurcationError(f"no threshold in {tp} at L_h = {missing} ds")
    t0 = time.perf_counter()
    if not stored_only:
        def task(scene_path, name, results):
            return length_branch_task(scene_path, int(name), hb[int(name)], results,
                                      angle_max=angle_max, max_orbits=max_orbits)

        with open_client(scheduler, workers or 2) as client:
            gather_named(client, task, [str(n) for n in lengths],
                         (str(scene_path), str(results)), key="hook-length-branch",
                         label="hook branch at L_h / ds =",
                         on_done=lambda n, r: say(
                             f"{n} ds: {r['orbits']} orbits, edge angle {r['angle_edge']:.1f} "
                             f"deg, {r['wall_s']:.0f} s ({r['end_reason']})"))
    return length_branches_cube(scene_path, lengths, results, time.perf_counter() - t0)


def length_branches_cube(scene_path: str | Path = SCENE, lengths=BRANCH_LENGTHS,
                         results: str | Path = "results", wall_s: float = math.nan) -> Path:
    """results/hook-length-branches.nc from the stored branch per length (length_row) and
    the paper's 3 ds branch (results/hook-branch.nc): per L_h, a_HB, l1, the unstable
    buckled orbit's angle at EDGE_FACTOR a_HB and at 2e-4 (twirling's basin edge there),
    where each branch ended and its cost."""
    import xarray as xr

    from pipeline.sweeps.store import provenance, write_atomic

    results = Path(results)
    paths = {n: results / LENGTH_BRANCH_DIR.name / f"L{n}.nc" for n in lengths}
    paths[N_PAPER] = results / BRANCH_OUT.name
    absent = [str(p) for p in paths.values() if not p.is_file()]
    if absent:
        raise HookBifurcationError(f"no branch cube {', '.join(absent)} (make "
                                   "hook-length-branches)")
    rows = [length_row(paths[n], n) for n in sorted(paths)]
    meta = {
        "a_relax_hb": ("g um^3/s^2", "HB of twirling in a_relax (the branch's start)"),
        "lyapunov": ("g^-1 um^-2 s", "first Lyapunov coefficient at the HB (> 0: subcritical)"),
        "angle_edge": ("degree", f"buckling angle of the unstable buckled orbit at a_relax = "
                                 f"{EDGE_FACTOR} a_HB (twirling's basin edge there)"),
        "angle_paper": ("degree", "the same at the paper's a_relax = 2e-4 (nan: not reached, or "
                                  "twirling unstable there)"),
        "p_reached": ("g um^3/s^2", "a_relax reached (the last orbit before any turn in a_relax)"),
        "angle_reached": ("degree", "buckling angle of the branch's last orbit"),
        "unstable_from": ("degree", "smallest buckling angle of an orbit computed unstable"),
        "orbits": ("1", "orbits on the branch"),
        "folds": ("1", "folds found on the branch"),
        "wall_time": ("s", "the branch's orbits: shooting and Floquet wall time"),
    }
    key = {"a_relax_hb": "a_hb", "wall_time": "wall_s"}
    ds = xr.Dataset({k: ("hook_segments", np.array([r[key.get(k, k)] for r in rows], float),
                         {"units": u, "long_name": ln}) for k, (u, ln) in meta.items()},
                    coords={"hook_segments": ("hook_segments", [r["n"] for r in rows],
                                              {"units": "1", "long_name": "L_h / ds"})})
    ds.attrs.update(provenance(hook_scene(scene_path)))
    ds.attrs.update({"title": "the hook's buckled branch per hook length (issue 30)",
                     "end_reasons_json": json.dumps({r["n"]: r["end_reason"] for r in rows}),
                     "branch_cubes_json": json.dumps({r["n"]: r["path"] for r in rows}),
                     "steps_per_period": BRANCH_STEPS, "edge_factor": EDGE_FACTOR,
                     "wall_time_s": wall_s})
    out_path = results / LENGTH_BRANCHES_OUT.name
    write_atomic(ds, out_path)
    return out_path


# ---- the paper's protocol (Fig. 6) on the diagram --------------------------------------------

PROTOCOL_OUT = Path("results/hook-protocol.json")
BRANCH_512_OUT = Path("results/hook-branch-512.nc")  # pipeline.reports.hook_continue's cube
BRANCH_1024_OUT = Path("results/hook-branch-1024.nc")  # the same from the 512-step one's end
BRANCH_2048_OUT = Path("results/hook-branch-2048.nc")  # the same from the 1024-step one's end
VALIDATION_512_OUT = Path("results/hook-branch-512-validation.json")  # its orbit 12 (2e-4)
# the same orbit started off along its unstable Floquet direction (not its deviation), at
# +-1 % and (make hook-floquet-512-sizes) +-0.1 % and +-5 %
FLOQUET_512_OUT = Path("results/hook-branch-512-floquet.json")
FLOQUET_512_SIZES = (Path("results/hook-branch-512-floquet-0.001.json"),
                     Path("results/hook-branch-512-floquet-0.05.json"))
# +-1 % along v with the orbit re-solved at 2048 steps, whose orbit lies within the +-1 %
FLOQUET_512_2048 = Path("results/hook-branch-512-floquet-2048.json")


# ---- the whole diagram as Dask tasks ---------------------------------------------------------

DIAGRAM_COST_OUT = Path("results/hook-diagram-cost.json")
DIAGRAM_HI_512 = 2.1e-4  # the 512-step continuation of `make hook-diagram` goes past the paper's
# 2e-4 (make hook-branch-512 goes on to 4e-4)
TRIVIAL_OK = 0.01  # the continuation starts at the last orbit whose trivial multiplier is this
# close to 1 (orbit 40 of 45 on hook-branch.nc: 0.0029; orbit 42: 0.017)
HANDOVER_ANGLE = 65.0  # degree: the diagram's 256-step branch hands over to 512 steps here.
# Measured (fresh run at 772ff95's successor): past 65.6 degrees the 256-step corrector slows
# (5-8 Newton iterations, steps halved to 0.009) and the branch crawls, 67.84 -> 67.90 degrees
# in 4 orbits of 25-48 s each, while its trivial multiplier stays within 0.02 of 1 (the
# TRIVIAL_MAX end no longer fires since floquet's step fix)


def continuation_orbit(path: str | Path) -> int:
    """The orbit of a 256-step branch cube the 512-step continuation starts from: the last
    with multipliers whose trivial one lies within TRIVIAL_OK of 1 (still resolved)."""
    import xarray as xr

    with xr.open_dataset(path) as ds:
        itr = ds["trivial_index"].values.astype(int)
        mu = ds["multiplier_re"].values + 1j * ds["multiplier_im"].values
    ok = [i for i in range(len(itr)) if itr[i] >= 0 and abs(mu[i, itr[i]] - 1.0) < TRIVIAL_OK]
    if not ok:
        raise HookBifurcationError(f"{path}: no orbit with its trivial multiplier within "
                                   f"{TRIVIAL_OK:g} of 1 to continue from")
    return ok[-1]


def diagram_branch_task(scene_path: str, name: str, results: str,
                        hi_512: float = DIAGRAM_HI_512, sets=(), branch_kw=None,
                        continuation_kw=None) -> dict:
    """One Dask task, the diagram's chain: the 256-step branch from the HB up to
    HANDOVER_ANGLE (branch_study, resumes), then its 512-step continuation
    (pipeline.reports.hook_continue, resumes) from continuation_orbit up to a_relax = hi_512.
    branch_kw, continuation_kw: more keywords of branch_study and continue_branch (a small
    test's limits; continuation_kw False: no continuation). Returns each part's wall time
    (s) and the orbit continued from."""
    from pipeline.reports.hook_continue import continue_branch

    results = Path(results)
    t0 = time.perf_counter()
    bp = branch_study(scene_path, results / BRANCH_OUT.name, sets,
                      **{"angle_max": HANDOVER_ANGLE, **(branch_kw or {})})
    t1 = time.perf_counter()
    if continuation_kw is False:  # the thresholds and the 256-step branch only
        return {"branch": t1 - t0, "continuation": math.nan, "orbit": -1}
    orbit = continuation_orbit(bp)
    kw = {"steps": 512, **(continuation_kw or {})}
    continue_branch(orbit, out=str(results / BRANCH_512_OUT.name), cube=str(bp), hi=hi_512,
                    log=_say(None), **kw)
    return {"branch": t1 - t0, "continuation": time.perf_counter() - t1, "orbit": orbit}


def diagram_study(scene_path: str | Path = SCENE, results: str | Path = "results",
                  scheduler=None, workers=None, hi_512: float = DIAGRAM_HI_512, sets=(),
                  lengths=LENGTHS, omega: bool = True, resolution: bool = True,
                  branch_kw=None, continuation_kw=None, log=None) -> Path:
    """The whole hook diagram (`make hook-diagram`): the thresholds' parts (threshold_part)
    and the branch chain (diagram_branch_task) as Dask tasks on one client (scheduler, or a
    LocalCluster of ``workers``, default 2), then results/figures/hook-diagram. The chain is
    the longest task and goes first; the thresholds fill the other worker. A stored
    thresholds cube is kept (delete it to recompute); the branches resume. Writes where the
    time went to results/hook-diagram-cost.json. sets, lengths, omega, resolution,
    branch_kw, continuation_kw: as thresholds_study and diagram_branch_task take them (the
    defaults are the committed diagram's)."""
    from pipeline.sweeps.execute import open_client
    from pipeline.sweeps.store import write_json_atomic
    from solver.version import code_version

    say = _say(log)
    results = Path(results)
    scene = hook_scene(scene_path, sets)
    require_hook(scene)
    if not hi_512 > BRANCH_RANGE[0]:
        raise HookBifurcationError(f"--hi-512 {hi_512:g}: must lie above {BRANCH_RANGE[0]:g}")
    t0 = time.perf_counter()
    tp = results / THRESHOLDS_OUT.name
    names = [] if tp.is_file() else threshold_names(lengths, omega, resolution)
    if not names:
        say(f"{tp}: kept (delete it to recompute the thresholds)")
    say(f"hook diagram: the branch chain and {len(names)} threshold parts as Dask tasks ...")
    with open_client(scheduler, workers or 2) as client:
        chain = client.submit(diagram_branch_task, str(scene_path), "chain", str(results),
                              hi_512, tuple(sets), branch_kw, continuation_kw,
                              key="hook-diagram-chain", pure=False)
        parts = gather_thresholds(client, scene_path, names, sets, None, None,
                                  say) if names else {}
        if parts:
            write_thresholds(parts, lengths, scene, time.perf_counter() - t0,
                             workers_label(scheduler, workers), tp)
            say(f"{tp}: written ({time.perf_counter() - t0:.0f} s)")
        try:
            times = chain.result()
        except ConfigError as exc:
            raise HookBifurcationError(f"hook diagram branch: {exc}") from None
    say(f"branch {times['branch']:.0f} s, 512-step continuation from orbit {times['orbit']} "
        f"{times['continuation']:.0f} s")
    t_fig = time.perf_counter()
    fig = diagram_figure(results)
    cost = {"wall_time_s": time.perf_counter() - t0, "workers": workers_label(scheduler, workers),
            "threshold_parts_s": {n: v[1] for n, v in parts.items()},
            "thresholds_kept": not names, "branch_256_s": times["branch"],
            "continuation_512_s": times["continuation"], "continuation_from_orbit":
            times["orbit"], "continuation_hi": hi_512, "figure_s": time.perf_counter() - t_fig,
            "figure": str(fig), "code_version": code_version(),
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "host": platform.node(),
            "cpus": os.cpu_count()}
    out = write_json_atomic(cost, results / DIAGRAM_COST_OUT.name)
    say(f"{out}: the diagram in {cost['wall_time_s']:.0f} s")
    return Path(out)


def protocol_study(run: str | Path = "results/fig6.nc", branch: str | Path = BRANCH_512_OUT,
                   out: str | Path = PROTOCOL_OUT, log=None) -> Path:
    """Where the paper's protocol (the Fig. 6 run: CW loaded, then CCW relaxed at t_switch)
    puts the state relative to twirling's basin in the relaxed phase. In the motor's frame
    (the lab state turned by -theta(t)), the rms distance over the free points from the
    relaxed phase's twirling steady state, d(t), after the reversal; beside it the unstable
    buckled orbit at the relaxed phase's a_relax (the basin's edge, from ``branch``: the
    orbit nearest that a_relax) at its distance from the same steady state, and both as
    buckling angles. JSON at ``out``."""
    import xarray as xr

    from pipeline.sweeps.store import provenance, write_json_atomic
    from solver.bifurcation.from_run import motor_frame_state, rms_free_distance, scene_in_force
    from solver.bifurcation.steady import steady_state

    say = _say(log)
    run, branch = Path(run), Path(branch)
    if not run.is_file():
        raise HookBifurcationError(f"{run}: no Fig. 6 run (make fig6)")
    with xr.open_dataset(run) as ds:
        ds = ds.load()
    if "X" not in ds:
        raise HookBifurcationError(f"{run}: no full output (X) to place on the diagram")
    sc = scene_from_toml(ds.attrs["config_toml"])
    sched = sc.motor.schedule or []
    relaxed = [e for e in sched if e.get("hook") == "relaxed"]
    if not relaxed:
        raise HookBifurcationError(f"{run}: its schedule has no relaxed phase")
    t_on = float(relaxed[0]["start"])
    later = [float(e["start"]) for e in sched if float(e["start"]) > t_on]
    t_off = min(later) if later else float(ds["time"].values[-1])
    rs = scene_in_force(sc, t_on)
    t0 = time.perf_counter()
    ss = steady_state(rs)
    say(f"twirling in the relaxed phase ({rs.motor.schedule[0]['frequency']:g} Hz, a_relax "
        f"{rs.moduli.hook_a_relaxed:g}): steady state by '{ss.start}' in "
        f"{time.perf_counter() - t0:.1f} s")
    t = ds["time"].values
    k = np.nonzero((t >= t_on - 1e-12) & (t <= t_off + 1e-12))[0]
    eye = np.broadcast_to(np.eye(3), (ds.sizes["point"], 3, 3))
    d = rms_free_distance(np.array([motor_frame_state(sc, ds["X"].values[i], eye, t[i])[0]
                                    for i in k]), ss.X)
    ang = ds["axis_angle"].values[k]
    res = {"run": str(run), "run_code_version": ds.attrs.get("code_version", ""),
           "t_switch_s": t_on, "t_relaxed_end_s": t_off,
           "a_relax": float(rs.moduli.hook_a_relaxed),
           "frequency_hz": float(rs.motor.schedule[0]["frequency"]),
           "distance_at_switch_um": float(d[0]), "distance_max_um": float(d.max()),
           "t_distance_max_s": float(t[k][int(np.argmax(d))]),
           "distance_end_um": float(d[-1]), "angle_max_deg": float(ang.max()),
           "angle_end_deg": float(ang[-1])}
    if branch.is_file():
        with xr.open_dataset(branch) as b:
            b = b.load()
        j = int(np.argmin(np.abs(b["value"].values - res["a_relax"])))
        if abs(b["value"].values[j] / res["a_relax"] - 1.0) > 0.01:
            raise HookBifurcationError(
                f"{branch}: no orbit within 1 % of a_relax = {res['a_relax']:g} (nearest "
                f"{b['value'].values[j]:.4g}): continue the branch there first")
        res.update({"branch": str(branch), "edge_orbit": j,
                    "edge_a_relax": float(b["value"].values[j]),
                    "edge_angle_deg": float(b["axis_angle_max"].values[j]),
                    "edge_stability": int(_stability(b)[j]),
                    "edge_distance_um": float(rms_free_distance(b["X"].values[j], ss.X)),
                    "edge_steps_per_period": int(b.attrs.get("steps_per_period", 0))})
        res["distance_fraction"] = res["distance_max_um"] / res["edge_distance_um"]
    res.update(provenance(rs))
    return write_json_atomic(res, out)


# ---- summary, REPRODUCTION.md lines, figure ---------------------------------------------------

def _stability(ds) -> np.ndarray:
    """The cube's stability code per orbit (pipeline.studies.branch.STAB), -2 ("not
    computed") where the orbit has no multipliers."""
    has_mu = np.isfinite(ds["multiplier_re"].values).any(axis=1)
    return np.where(has_mu, ds["stability"].values.astype(int), -2)


def _stability_segments(ds) -> list:
    """[[a_from, a_to, stability name, angle_from, angle_to], ...] along a branch cube (orbits
    without multipliers skipped)."""
    from pipeline.studies.branch import STAB

    names = {code: name or "not computed" for name, code in STAB.items()}
    p, amax, st = ds["value"].values, ds["axis_angle_max"].values, _stability(ds)
    segs = []
    for i in range(len(p)):
        s = names.get(int(st[i]), "?")
        if s == "not computed":
            continue
        if segs and segs[-1][2] == s:
            segs[-1][1] = float(p[i])
            segs[-1][4] = float(amax[i])
        else:
            segs.append([float(p[i]), float(p[i]), s, float(amax[i]), float(amax[i])])
    return segs


def branch_summary(path: str | Path = BRANCH_OUT) -> dict:
    """The branch cube's figures: HB, folds (a_relax, angle, tolerance), the stability along
    the branch as segments [(a_from, a_to, stability)], the largest a_relax and angle reached,
    the largest-angle orbit and the end reason."""
    import xarray as xr

    with xr.open_dataset(path) as ds:
        ds = ds.load()
    p = ds["value"].values
    amax = ds["axis_angle_max"].values
    amin = ds["axis_angle_min"].values
    segs = _stability_segments(ds)
    folds = json.loads(ds.attrs.get("folds_json", "[]"))
    checks = json.loads(ds.attrs.get("fold_check_json", "[]"))
    timings = json.loads(ds.attrs.get("timings_json", "{}"))
    return {
        "p_hb": float(ds.attrs["p_hb"]), "lyapunov": float(ds.attrs["lyapunov"]),
        "crossing_frequency": float(ds.attrs["crossing_frequency"]),
        "orbits": int(len(p)), "folds": folds, "fold_checks": checks,
        "segments": segs, "p_max": float(np.max(p)), "angle_max": float(np.max(amax)),
        "angle_min_at_max": float(amin[int(np.argmax(amax))]),
        "p_at_angle_max": float(p[int(np.argmax(amax))]),
        "end_reason": ds.attrs.get("end_reason", ""),
        "steps": int(ds.attrs.get("steps_per_period", 0)),
        "wall_time_s": float(ds.attrs.get("study_wall_time_s", ds.attrs.get("wall_time_s",
                                                                             math.nan))),
        "timings": timings, "code_version": ds.attrs.get("code_version", ""),
        "recomputed": _recomputed(ds),
    }


def _recomputed(ds) -> dict:
    """whirl branch-floquet's record on a cube (its code, and the last orbit's trivial
    multiplier's distance from 1 after it), or {}."""
    rec = json.loads(ds.attrs.get("floquet_recomputed_json", "{}"))
    if not rec:
        return {}
    itr = ds["trivial_index"].values.astype(int)
    mu = ds["multiplier_re"].values + 1j * ds["multiplier_im"].values
    last = max(rec["orbits"])
    return {"code_version": rec["code_version"], "orbits": len(rec["orbits"]), "last": last,
            "trivial_off": float(abs(mu[last, itr[last]] - 1.0))}


def reproduction_lines(results: str | Path = "results") -> list[str]:
    """Markdown lines for REPRODUCTION.md's hook section from results/hook-thresholds.nc and
    results/hook-branch.nc (whichever exists; [] if neither)."""
    import xarray as xr

    results = Path(results)
    L: list[str] = []
    tp, bp = results / THRESHOLDS_OUT.name, results / BRANCH_OUT.name
    if not tp.is_file() and not bp.is_file():
        return L
    L += ["", "### The hook's instability as a bifurcation diagram (issue 30)", ""]
    if tp.is_file():
        with xr.open_dataset(tp) as t:
            t = t.load()
        L.append(
            "Linear stability of twirling in the motor's frame (570 Hz, hook relaxed; "
            "`make hook-thresholds`, `results/hook-thresholds.nc`): the Hopf point in a_relax "
            "per hook length (twirling stable above it), l1 with its spread over difference "
            "steps 0.005-0.04, the motor torque M_t of the steady state (torque balance of the "
            "rod's loads) and Greenhill's a_G = M_t L_h / (2 pi):")
        L += ["", "| L_h | a_relax at HB | Im lambda (rad/s) | l1 | M_t (g um^2/s^2) | a_G | "
              "a_HB / a_G | twirling at a_relax = 2e-4: Re lambda (1/s), e-folds in 30 ms |",
              "|---|---|---|---|---|---|---|---|"]
        rows = json.loads(t.attrs.get("rows_json", "[]"))
        other = []
        for i, n in enumerate(t.hook_segments.values):
            a = float(t.a_relax_hb.values[i])
            im = rows[i].get("im_at_paper", math.nan) if i < len(rows) else math.nan
            cf = float(t.crossing_frequency.values[i])
            star = "*" if math.isfinite(im) and abs(abs(im) - cf) > 0.1 * cf else ""
            if star:
                other.append(f"{n} ds: {abs(im):.0f} rad/s")
            L.append(f"| {n} ds | {a:.4g} | {cf:.1f} | "
                     f"{float(t.lyapunov.values[i]):.3g} +- "
                     f"{float(t.lyapunov_error.values[i]):.1g} | "
                     f"{float(t.motor_torque.values[i]):.4g} | "
                     f"{float(t.greenhill_modulus.values[i]):.3g} | "
                     f"{float(t.hb_over_greenhill.values[i]):.2f} | "
                     f"{'unstable' if a > A_PAPER else 'stable'}: "
                     f"{float(t.growth_rate_paper.values[i]):.3g}, "
                     f"{float(t.efolds_relaxed_phase.values[i]):.2g}{star} |"
                     if "growth_rate_paper" in t else
                     f"{'unstable' if a > A_PAPER else 'stable'} |")
        if other:
            L += ["", "\\* at a_relax = 2e-4 the rightmost complex pair is another one than the HB's "
                  "(Im lambda " + ", ".join(other) + ")."]
        if "omega_hb" in t:
            L += ["", f"Hopf point in omega at a_relax = 2e-4, L_h = 3 ds: "
                  f"{float(t.omega_hb):.1f} Hz (l1 = {float(t.omega_hb_lyapunov):.3g} +- "
                  f"{float(t.omega_hb_lyapunov_error):.1g}, "
                  f"{t.attrs.get('omega_hb_criticality', '')}; M_t there "
                  f"{float(t.omega_hb_motor_torque):.4g} g um^2/s^2)."]
        if "resolution_a_relax_hb" in t:
            r = t.resolution_a_relax_hb.values
            errs = json.loads(t.attrs.get("resolution_errors_json", "[]"))
            L += ["", "Resolution (the same physical hook, L_h = 0.1875 um, eps held at "
                  "0.15625 um): "
                  + ", ".join(f"ds = {float(d):g} um ({int(s)} segments): "
                              + (f"{float(a):.5g}" if math.isfinite(a) else "no steady state")
                              for d, s, a in zip(t.resolution_ds.values,
                                                 t.resolution_segments.values, r, strict=False))
                  + "."]
            for e in errs:
                if e:
                    L.append(f"  ({e})")
    if bp.is_file():
        s = branch_summary(bp)
        L += ["", f"The buckled branch (`make hook-branch`, `results/hook-branch.nc`, "
              f"{s['steps']} steps per period): periodic orbits in the motor's frame (Im lambda "
              f"= {s['crossing_frequency']:.1f} rad/s at the HB, a_relax = {s['p_hb']:.5g}; "
              f"nearly static in the lab), {s['orbits']} orbits, ending: {s['end_reason']}."]
        r = s["recomputed"]
        if r:
            from solver.bifurcation.continuation import TRIVIAL_MAX

            why = (", so the end above came from the old step's round-off, not from the "
                   "map's resolution" if r["trivial_off"] < TRIVIAL_MAX
                   and "no longer resolves" in s["end_reason"] else "")
            L.append(f"- multipliers of its {r['orbits']} orbits with multipliers recomputed "
                     f"(`whirl branch-floquet`, code {r['code_version']}, the difference step "
                     f"of the Floquet products fixed): the last orbit's trivial multiplier is "
                     f"now {r['trivial_off']:.2g} from 1{why}")
        L += _fold_lines(s["folds"])
        for c in s["fold_checks"]:
            if "dvalue" in c:
                L.append(f"- fold orbit at {c['steps']} steps: a_relax changes by "
                         f"{c['dvalue']:.2g}, T by {c['dT']:.2g} s")
        L += _segment_lines(s["segments"])
        L.append(f"- largest axis angle {s['angle_max']:.2f} degree at a_relax = "
                 f"{s['p_at_angle_max']:.5g}; largest a_relax on the branch {s['p_max']:.5g}")
        with xr.open_dataset(bp) as f:
            L += _strain_lines(f.load())
    L += _validation_lines(results / VALIDATION_OUT.name)
    L += _fine_branch_lines(results)
    L += _validation_lines(results / VALIDATION_512_OUT.name)
    for p in (FLOQUET_512_OUT, *FLOQUET_512_SIZES, FLOQUET_512_2048):
        L += _validation_lines(results / p.name)
    L += _length_lines(results) + _protocol_lines(results) + _cost_lines(results)
    return L


def _stored_json(path: Path) -> dict | None:
    """A study's JSON result (the report's blocks read these), or None before it ran."""
    return json.loads(path.read_text()) if path.is_file() else None


def _cost_lines(results: Path) -> list[str]:
    """Where the time of `make hook-diagram` went (diagram_study's JSON)."""
    c = _stored_json(results / DIAGRAM_COST_OUT.name)
    if c is None:
        return []
    parts = c.get("threshold_parts_s", {})
    thr = (f"the {len(parts)} threshold parts {sum(parts.values()):.0f} s in all "
           f"({min(parts.values()):.0f}-{max(parts.values()):.0f} s each) beside the chain"
           if parts else "the stored thresholds kept")
    return ["", f"The whole diagram (`make hook-diagram`, code {c['code_version']}, "
            f"{c['workers']} workers on {c.get('cpus', '?')} cores, {c.get('created', '')}): "
            f"{c['wall_time_s']:.0f} s wall: {thr}; the 256-step branch "
            f"{c['branch_256_s']:.0f} s, its 512-step continuation from orbit "
            f"{c['continuation_from_orbit']} to a_relax {c['continuation_hi']:.3g} "
            f"{c['continuation_512_s']:.0f} s, the figure {c['figure_s']:.1f} s"]


def _validation_lines(vp: Path) -> list[str]:
    """The +-frac time-domain check of one branch orbit (validate_study's JSON)."""
    v = _stored_json(vp)
    if v is None:
        return []
    where = ("along its unstable Floquet direction, multiplier "
             f"{v['multiplier_re']:.4f} at {v['steps_per_period']} steps"
             if v.get("along") == "floquet" else "of its deviation from twirling")
    L = [f"- +-{100 * v['frac']:g} % ({where}) time-domain check of orbit {v['index']} of "
         f"`{Path(v.get('branch', '')).name}` (a_relax {v['value']:.5g} after its re-solve at "
         f"{v['steps_per_period']} steps per period, which moved it by "
         f"{v['value_shift']:.3g}; {v['integrator']} rtol {v['rtol']:g}): " + "; ".join(
             f"{k}: {v[k]['outcome']} (envelope ratio {v[k]['ratio']:.3g} after "
             f"{v[k]['t_end']:.3g} s)" for k in ("+", "-") if k in v)]
    sep = separation(v) if v["frac"] <= 0.01 else {}  # its linear estimates: small starts only
    if "orbit_offset" in sep:
        p0, p1 = sep["window"]
        L.append(f"  - the two sides part by {sep['rate']:.4f} per period over the first "
                 f"{sep['periods']} periods (the multiplier: {v['multiplier_re']:.4f}); each "
                 f"side's recurrence over periods {p0}-{p1} puts the lab flow's own orbit "
                 f"{100 * sep['orbit_plus']:+.2f} % (+) and {100 * sep['orbit_minus']:+.2f} % "
                 "(-) of the deviation along +v from the re-solved one")
    return L


def separation(v: dict, periods: int = 10, skip: int = 1, window: int = 5) -> dict:
    """From a validate_study JSON along "floquet": the rate at which its two sides part and
    where the lab flow's own orbit lies along v.

    rate: a least-squares slope of log|a_k - b_k| (the sides' offsets along v, in start
    units, after k periods) over the first ``periods`` periods: the lab flow's multiplier,
    whatever the orbit's offset. Orbit: near it each side follows a_{k+1} - x = rate (a_k - x),
    so x = (a_{k+1} - rate a_k) / (1 - rate) per period, averaged over ``window`` periods
    after the first ``skip`` (in the first period the start's components along the stable
    directions are still decaying: they bias a first-period estimate, by 0.04 start units
    on the hook's orbit, and later periods add the sides' nonlinearity). orbit_plus/minus:
    x from each side, orbit_offset: their mean, as fractions of the orbit's deviation
    (frac x). {} without the series."""
    try:
        a, b = (np.asarray(v[k]["series"]["along_v"], dtype=float) for k in "+-")
    except (KeyError, TypeError):
        return {}
    n = min(periods, len(a), len(b))
    w = min(window, n - 1 - skip)
    if n < 3 or w < 1:
        return {}
    k = np.arange(1, n + 1)
    rate = float(np.exp(np.polyfit(k, np.log(np.abs(a[:n] - b[:n])), 1)[0]))
    if rate == 1.0:
        return {"rate": rate, "periods": int(n)}

    def x_of(s):
        j = np.arange(skip, skip + w)
        return float(np.mean((s[j + 1] - rate * s[j]) / (1.0 - rate)))

    xp, xm = x_of(a), x_of(b)
    return {"rate": rate, "periods": int(n), "window": (skip + 1, skip + w + 1),
            "orbit_plus": xp * v["frac"], "orbit_minus": xm * v["frac"],
            "orbit_offset": 0.5 * (xp + xm) * v["frac"]}


def _fine_branch_lines(results: Path) -> list[str]:
    """The branch continued at more steps per period (pipeline.reports.hook_continue): 512
    steps from the 256-step branch, 1024 from the 512-step branch's end, 2048 from the
    1024-step one's."""
    return [x for out in (BRANCH_512_OUT, BRANCH_1024_OUT, BRANCH_2048_OUT)
            for x in _continued_lines(results / out.name, out.stem)] + _chain_lines(results)


def _chain_lines(results: Path) -> list[str]:
    """What each doubling of the steps per period did to the orbit it started from (the
    continuations' orbit 0 is their source orbit re-solved at a_relax fixed): the buckling
    angle's and the largest shear's change, the resolution of the chain."""
    import re

    import xarray as xr

    chain = [results / p.name for p in (BRANCH_OUT, BRANCH_512_OUT, BRANCH_1024_OUT,
                                        BRANCH_2048_OUT)]
    rows = []
    for src, dst in zip(chain[:-1], chain[1:], strict=True):
        if not (src.is_file() and dst.is_file()):
            continue
        with xr.open_dataset(src) as a, xr.open_dataset(dst) as b:
            m = re.search(r"orbit (\d+)", b.attrs.get("start_source", ""))
            if m is None or "shear_max" not in a or "shear_max" not in b:
                continue
            i = int(m.group(1))
            rows.append((int(a.attrs["steps_per_period"]), int(b.attrs["steps_per_period"]),
                         float(a["axis_angle_max"].values[i]),
                         float(b["axis_angle_max"].values[0]),
                         float(a["shear_max"].values[i]), float(b["shear_max"].values[0])))
    if not rows:
        return []
    return ["", "Each continuation's first orbit is its source orbit re-solved with twice the "
            "steps per period (a_relax fixed): the buckling angle moves by "
            + ", ".join(f"{b1 - a1:+.2f} degree ({n0} -> {n1} steps, at {a1:.1f})"
                        for n0, n1, a1, b1, _, _ in rows)
            + "; the largest shear/stretch |gamma - gamma0| along the orbit goes "
            + ", ".join(f"{g0:.3f} -> {g1:.3f} (x {g1 / g0:.2f})" for *_, g0, g1 in rows)
            + ". A shear that falls when the steps double is the coarser map's error (a stiff "
            "mode near the hook's end that the fixed steps do not "
            "resolve), not the rod's strain."]


def _continued_lines(fp: Path, target: str) -> list[str]:
    import xarray as xr

    if not fp.is_file():
        return []
    with xr.open_dataset(fp) as f:
        f = f.load()
    p, am = f["value"].values, f["axis_angle_max"].values
    folds = json.loads(f.attrs.get("folds_json", "[]"))
    L = ["", f"Continued past that end at {int(f.attrs.get('steps_per_period', 0))} steps per "
         f"period (`make {target}`, `results/{fp.name}`, from "
         f"{f.attrs.get('start_source', '')}; code {f.attrs.get('code_version', '')}; "
         f"{_orbit_seconds(f):.0f} s of shooting and Floquet): {p.size} orbits, a_relax "
         f"{p.min():.5g} .. {p.max():.5g}, buckling angle {am.min():.2f} .. {am.max():.2f} "
         f"degree, ending: {f.attrs.get('end_reason', '')}."]
    L += _fold_lines(folds) or ["- no fold on it"]
    L += _segment_lines(_stability_segments(f))
    if p.min() <= A_PAPER <= p.max():
        # every crossing of 2e-4 (a folded branch crosses it more than once), linear in a_relax
        k = np.nonzero(np.diff(np.sign(p - A_PAPER)))[0]
        angles = [am[j] + (A_PAPER - p[j]) * (am[j + 1] - am[j]) / (p[j + 1] - p[j]) for j in k]
        L.append("- at the paper's a_relax = 2e-4: buckled orbit(s) of "
                 + ", ".join(f"{x:.1f}" for x in angles) + " degree")
    return L + _strain_lines(f)


def _strain_lines(f) -> list[str]:
    """How close a branch cube's orbits come to the rod's strain limits (the strain extremes
    of solver.bifurcation.orbits.strain_extremes; `whirl branch-measures` adds them to an
    older cube); [] when the cube has none."""
    if "bend_max" not in f or not np.isfinite(f["bend_max"].values).any():
        return []
    sc = scene_from_toml(f.attrs["config_toml"])
    b, bs = f["bend_max"].values, f["bend_max_s"].values
    g, gs = f["shear_max"].values, f["shear_max_s"].values
    am = f["axis_angle_max"].values
    ok = np.flatnonzero(np.isfinite(b))
    ends = (ok[0], ok[-1])  # the first and last orbits with strains
    where = ", ".join(sorted({f"{x:.3g}" for x in bs[ok]}))
    return [f"- strains along the orbits: the largest turn per segment |kappa - Omega| ds "
            f"{' -> '.join(f'{b[i]:.3f}' for i in ends)} rad from {am[ends[0]]:.1f} to "
            f"{am[ends[1]]:.1f} degree (at s = {where} um; the hook is 0 .. "
            f"{sc.rod.hook_length:g} um, limits.bend_bound {sc.limits.bend_bound:g} rad), the "
            f"largest shear/stretch |gamma - gamma0| "
            f"{' -> '.join(f'{g[i]:.3f}' for i in ends)} (at s = {gs[ends[1]]:.3g} um; "
            f"limits.strain_bound {sc.limits.strain_bound:g})"]


def _fold_lines(folds) -> list[str]:
    return [f"- fold at a_relax = {fo['value']:.6g} +- {fo.get('tol', math.nan):.1g} "
            f"(buckling angle {fo.get('amplitude', math.nan):.2f} degree)" for fo in folds]


def _segment_lines(segs) -> list[str]:
    return [f"- a_relax {a:.5g} .. {b:.5g}: {st} (axis angle {ga:.2f} .. {gb:.2f} deg)"
            for a, b, st, ga, gb in segs]


def _orbit_seconds(b) -> float:
    """The orbits' own wall time (s): shooting plus Floquet, summed over a branch cube."""
    return float(np.nansum(b["wall_time"].values) + np.nansum(b["floquet_wall_time"].values))


def _length_lines(results: Path) -> list[str]:
    """The branch per hook length (length_branches_study)."""
    import xarray as xr

    lp = results / LENGTH_BRANCHES_OUT.name
    if not lp.is_file():
        return []
    with xr.open_dataset(lp) as g:
        g = g.load()
    ends = json.loads(g.attrs.get("end_reasons_json", "{}"))
    L = ["", f"The buckled branch at each hook length (`make hook-length-branches`, "
         f"`results/{lp.name}`, {int(g.attrs.get('steps_per_period', 0))} steps per period; "
         f"the 3 ds row is `results/hook-branch.nc`): the unstable buckled orbit's buckling "
         f"angle at a_relax = {float(g.attrs['edge_factor']):g} a_HB (twirling's basin edge "
         f"{100 * (float(g.attrs['edge_factor']) - 1):.0f} % above its threshold):", "",
         f"| L_h | a_HB | l1 | angle at {float(g.attrs['edge_factor']):g} a_HB (deg) | angle at "
         "2e-4 (deg) | unstable from (deg) | reached: a_relax, angle | orbits | end |",
         "|---|---|---|---|---|---|---|---|---|"]
    fine = _fine_paper_angle(results)
    for i, n in enumerate(g.hook_segments.values):
        v = {k: float(g[k].values[i]) for k in g.data_vars}
        paper = (f"{v['angle_paper']:.1f}" if math.isfinite(v.get("angle_paper", math.nan))
                 else "twirling unstable" if v["a_relax_hb"] > A_PAPER else
                 f"{fine:.1f} (512 steps)" if int(n) == N_PAPER and math.isfinite(fine)
                 else "not reached")
        L.append(f"| {int(n)} ds | {v['a_relax_hb']:.4g} | {v['lyapunov']:.3g} | "
                 f"{v['angle_edge']:.1f} | {paper} | "
                 f"{v['unstable_from']:.1f} | {v['p_reached']:.4g}, {v['angle_reached']:.1f} | "
                 f"{int(v['orbits'])} | {ends.get(str(int(n)), '')[:80]} |")
    return L


def _fine_paper_angle(results: Path) -> float:
    """The 3 ds branch's angle at 2e-4 (degree) from its 512-step continuation (the 256-step
    branch ends below 2e-4); nan without it."""
    import xarray as xr

    fp = results / BRANCH_512_OUT.name
    if not fp.is_file():
        return math.nan
    with xr.open_dataset(fp) as b:
        return edge_angles(b.load(), A_PAPER)["angle_paper"]


def _protocol_lines(results: Path) -> list[str]:
    """The Fig. 6 run placed against twirling's basin (protocol_study)."""
    pp = results / PROTOCOL_OUT.name
    r = _stored_json(pp)
    if r is None:
        return []
    L = ["", f"The paper's protocol on the diagram (`make hook-protocol`, `results/{pp.name}`): "
         f"the Fig. 6 run ({r['run']}, code {r['run_code_version']}) reverses to CCW with the "
         f"hook relaxed at {r['t_switch_s']:g} s ({r['frequency_hz']:g} Hz, a_relax "
         f"{r['a_relax']:g}). In the motor's frame the reversal leaves the state "
         f"{r['distance_at_switch_um']:.3g} um (rms over the free points) from that phase's "
         f"twirling state, the largest distance in the phase "
         f"({r['distance_max_um']:.3g} um at {r['t_distance_max_s']:g} s); it decays to "
         f"{r['distance_end_um']:.2g} um by {r['t_relaxed_end_s']:g} s, the buckling angle "
         f"never above {r['angle_max_deg']:.2f} degree."]
    if "edge_distance_um" in r:
        L[-1] += (f" The basin's edge there, the unstable buckled orbit at a_relax "
                  f"{r['edge_a_relax']:.5g} ({r['edge_steps_per_period']} steps per period), "
                  f"lies {r['edge_distance_um']:.3g} um from twirling (buckling angle "
                  f"{r['edge_angle_deg']:.1f} degree): the reversal reaches "
                  f"{100 * r['distance_fraction']:.1f} % of the way to it.")
    return L


def _stable_dashed(ax, x, y, st, color) -> None:
    """A branch as one line: solid where its orbits are stable (code 1), dashed elsewhere
    (unstable or undetermined); orbits without multipliers take the previous one's code."""
    known = np.array(st, int)
    for i in range(1, len(known)):
        if known[i] < 0:
            known[i] = known[i - 1]
    stable = known == 1
    solid = stable | np.concatenate([stable[1:], [False]])  # the joining segment too
    ax.plot(x, np.where(solid, y, np.nan), "-", color=color)
    ax.plot(x, np.where(stable, np.nan, y), "--", color=color)


def diagram_figure(results: str | Path = "results", out: str | Path | None = None) -> Path:
    """results/figures/hook-diagram.{png,pdf}: (a) Fig. 7b redrawn: the buckling angle (largest
    axis angle along the orbit) of the branch against a_relax, stable solid, unstable dashed,
    the twirling state (stable above the HB), the time-domain maxima of hook-bending-relax.nc
    on top; (b) Fig. 8b redrawn: the threshold a_relax per hook length against the paper's
    a_relax = 2e-4 and Greenhill's a_G, the time-domain maxima of hook-length.nc on the right
    axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import xarray as xr

    results = Path(results)
    out = Path(out) if out is not None else results / "figures" / "hook-diagram"
    out.parent.mkdir(parents=True, exist_ok=True)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    bp = results / BRANCH_OUT.name
    if bp.is_file():
        with xr.open_dataset(bp) as b:
            b = b.load()
        p = b["value"].values
        am = b["axis_angle_max"].values
        _stable_dashed(ax, p * 1e4, am, _stability(b), "C0")
        ax.plot([], [], "-", color="C0", label="buckled orbits, stable (largest angle)")
        ax.plot([], [], "--", color="C0", label="buckled orbits, unstable (or undetermined near HB)")
        ax.plot(p * 1e4, b["axis_angle_min"].values, ":", color="C0", lw=0.8,
                label="smallest angle along the orbit")
        phb = float(b.attrs["p_hb"])
        a0 = float(am[0])
        ax.plot([phb * 1e4, 8.5], [a0, a0], "-", color="k", lw=1)
        ax.plot([0.6, phb * 1e4], [a0, a0], "--", color="k", lw=1, label="twirling")
        ax.plot(phb * 1e4, a0, "D", color="k", label=f"HB {phb:.4g}")
        for f in json.loads(b.attrs.get("folds_json", "[]")):
            ax.plot(f["value"] * 1e4, f.get("amplitude", np.nan), "s", color="C3",
                    label=f"fold {f['value']:.4g}")
    for fp, color in ((results / BRANCH_512_OUT.name, "C4"), (results / BRANCH_1024_OUT.name,
                                                              "C5"),
                      (results / BRANCH_2048_OUT.name, "C6")):
        if not fp.is_file():
            continue
        with xr.open_dataset(fp) as f:
            f = f.load()
        _stable_dashed(ax, f["value"].values * 1e4, f["axis_angle_max"].values,
                       _stability(f), color)
        ax.plot([], [], "--", color=color,
                label=f"the same at {int(f.attrs.get('steps_per_period', 0))} steps per period "
                      "(unstable; solid: stable)")
        for fo in json.loads(f.attrs.get("folds_json", "[]")):
            ax.plot(fo["value"] * 1e4, fo.get("amplitude", np.nan), "s", color="C3",
                    label=f"fold {fo['value']:.4g}")
    pr = _stored_json(results / PROTOCOL_OUT.name)
    if pr is not None:
        ax.plot(pr["a_relax"] * 1e4, pr["angle_max_deg"], "*", color="C2", ms=10,
                label=f"Fig. 6 run, relaxed phase: max {pr['angle_max_deg']:.2f} deg")
    rp = results / "hook-bending-relax.nc"
    if rp.is_file():
        with xr.open_dataset(rp) as r:
            ax.plot(r["hook_a_relaxed"].values * 1e4, r["bk_max_angle"].values.ravel(), "o",
                    color="C2", ms=4, label="time domain (Fig. 7b runs), max")
    ax.axvline(2.0, color="gray", lw=0.6)
    ax.axhspan(18, 25, color="C1", alpha=0.15, label="paper: 18-25 deg")
    ax.set_xlabel("a_relax (1e-4 g um^3/s^2)")
    ax.set_ylabel("buckling angle (deg)")
    ax.set_title("Fig. 7b as a bifurcation diagram (3 ds, 570 Hz)")
    ax.legend(fontsize=6.5, loc="lower right", bbox_to_anchor=(1.0, 0.07))  # above twirling
    tp = results / THRESHOLDS_OUT.name
    if tp.is_file():
        with xr.open_dataset(tp) as t:
            t = t.load()
        n = t.hook_segments.values
        bx.plot(n, t.a_relax_hb.values * 1e4, "D-", color="k", label="HB: twirling unstable below")
        bx.plot(n, t.greenhill_modulus.values * 1e4, ":", color="C3",
                label="Greenhill M_t L_h / 2 pi")
        bx.axhline(A_PAPER * 1e4, color="C1", label="paper's a_relax 2e-4")
    bx.set_xlabel("hook length L_h / ds")
    bx.set_ylabel("a_relax (1e-4 g um^3/s^2)")
    bx.set_title("Fig. 8b: thresholds per hook length, and the basin edge")
    hp = results / "hook-length.nc"
    if hp.is_file():
        cx = bx.twinx()
        with xr.open_dataset(hp) as h:
            x = h["L_h"].values / 0.03125
            cx.plot(x, h["bk_max_angle"].values.ravel(), "o", color="C2", ms=4,
                    label="time domain at 2e-4, max angle")
        cx.set_ylabel("buckling angle (deg)", color="C2")
    lp = results / LENGTH_BRANCHES_OUT.name
    if lp.is_file():
        cx = cx if hp.is_file() else bx.twinx()
        with xr.open_dataset(lp) as g:
            cx.plot(g.hook_segments.values, g.angle_edge.values, "v--", color="C4",
                    label=f"unstable buckled orbit at {EDGE_FACTOR:g} a_HB (basin edge)")
            n_p, a_p = g.hook_segments.values, g.angle_paper.values.copy()
        fine = _fine_paper_angle(results)
        if math.isfinite(fine):  # the 3 ds branch reaches 2e-4 only in its 512-step one
            a_p[n_p == N_PAPER] = fine
        ok = np.isfinite(a_p)
        if ok.any():
            cx.plot(n_p[ok], a_p[ok], "^", mfc="none", color="C4",
                    label="unstable buckled orbit at 2e-4 (basin edge)")
            cx.set_ylim(0.0, 1.8 * np.nanmax(a_p))  # room for the legend above the points
    # one legend for both axes, top left, where the thresholds are lowest
    h, lab = bx.get_legend_handles_labels()
    if hp.is_file() or lp.is_file():
        h2, lab2 = cx.get_legend_handles_labels()
        h, lab = h + h2, lab + lab2
    bx.legend(h, lab, fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(str(out) + ".png", dpi=130)
    fig.savefig(str(out) + ".pdf")
    plt.close(fig)
    return Path(str(out) + ".png")



def pick_orbit(path: str | Path = BRANCH_OUT, angle: float | None = None) -> int:
    """An orbit of the branch cube for the +-1 % check: the one whose largest axis angle is
    nearest ``angle`` (degree) among those with multipliers, or (angle None) the unstable one
    with the largest multiplier (the fastest separation: a 1 % offset along the unstable
    direction grows by mu per period, so a decision at 5 % takes ln 5 / ln mu periods)."""
    import xarray as xr

    with xr.open_dataset(path) as ds:
        am = ds["axis_angle_max"].values
        st = ds["stability"].values.astype(int)
        mm = ds["multiplier_max"].values
    if angle is None:
        unst = [i for i in range(len(am)) if st[i] == 0]
        if unst:
            return int(max(unst, key=lambda i: mm[i]))
        angle = 20.0
    idx = [i for i in range(len(am)) if st[i] >= 0] or list(range(len(am)))
    return int(min(idx, key=lambda i: abs(am[i] - angle)))


def validate_study(path: str | Path = BRANCH_OUT, index: int | None = None, frac: float = 0.01,
                   steps: int = 4 * BRANCH_STEPS, integrator: str = "rosw", rtol: float = 1e-6,
                   t_max: float = 0.15, out: str | Path = VALIDATION_OUT,
                   along: str = "deviation", log=None) -> Path:
    """The +-frac time-domain check of one orbit of the branch (item 4 of issue 30): the orbit
    re-solved at ``steps`` per period first (its position along the unstable direction has
    condition number 1/(mu - 1)), then lab-frame runs from twirling + (1 +- frac) x the
    orbit's deviation (pipeline.studies.branch.validate_orbit), or (along "floquet") from
    the orbit +- frac |deviation| along its unstable Floquet direction. An unstable orbit
    separates: + grows ("large"), - returns ("twirling"). Writes the result as JSON to
    ``out``."""
    from pipeline.studies.branch import validate_orbit
    from pipeline.sweeps.store import write_json_atomic

    say = _say(log)
    if not Path(path).is_file():
        raise HookBifurcationError(f"{path}: no branch cube (run make hook-branch first)")
    index = pick_orbit(path) if index is None else int(index)
    t0 = time.perf_counter()
    say(f"validating orbit {index} of {path} at +-{frac:g} along the {along} "
        f"({integrator} rtol {rtol:g}, "
        f"{steps} steps per period for the re-solve, t_max {t_max:g} s) ...")
    res = validate_orbit(path, index, frac=frac, t_max=t_max, integrator=integrator, rtol=rtol,
                         steps=steps, along=along, log=say)
    res.update(wall_time_s=time.perf_counter() - t0, branch=str(path))  # code_version: its own
    write_json_atomic(res, out)
    say(f"{out}: written ({res['wall_time_s']:.0f} s)")
    return Path(out)
