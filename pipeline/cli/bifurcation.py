"""`whirl` subcommands of the dynamics in the motor's frame: modes, hopf (linear stability).

- `whirl modes SCENE [--set k=v] [--out F.nc] [--k N]`: the relative equilibrium (the
  twirling helix, steady in the frame that turns with the motor), its residual, the
  rightmost eigenvalues as a table and the timings; the netCDF file holds the steady state
  in the lab frame at t = 0, the eigenvalues and the leading mode shapes.
- `whirl hopf SCENE [--set k=v] [--guess V] [--param KEY] [--rtol R] [--out F.nc] [--json]
  [--lyapunov-steps H,...]`:
  the Hopf point omega_HB (or the value of --param) where the rightmost complex pair
  crosses Re = 0, with its criticality from the first Lyapunov coefficient; --json prints
  one JSON object as the last line of stdout; --lyapunov-steps H1,H2,... reports l1 at
  those difference steps too, with their spread as lyapunov_error.

Newton's start (--start, solver.bifurcation.steady): "auto" tries the untilted helix, a
ramp of the motor frequency from rest and a short rkc2 run in turn. A scheduled motor
(vibrio.toml) is analysed at the entry in force at --at T (default 0). A steady state that
does not converge, or no Hopf point within the search, ends with exit code 2 and one line
saying what was reached; nothing is written then.
"""

from __future__ import annotations

import json
import math
import sys

from pipeline.cli import checks
from solver.config import ConfigError

# solver.bifurcation.steady.STARTS (not imported here: it loads the solver, 0.4 s)
STARTS = ("auto", "untilted", "helix", "ramp", "run")


def _load(args):
    """The scene of the motor's frame: a scheduled motor reduced to the entry in force at
    --at (default t = 0; a line on stderr says which), checked for the dense Jacobian."""
    from solver.bifurcation.steady import schedule_entry
    from solver.config import load_scene
    from solver.reach import check_reach

    checks.at_least(args.at, 0.0, "--at")  # a time (s)
    scene = load_scene(args.scene, args.set)
    if scene.motor.enabled and len(scene.motor.schedule) != 1:
        scene = schedule_entry(scene, args.at)
        e = scene.motor.schedule[0]
        print(f"motor.schedule: the motor's frame uses the entry in force at t = {args.at:g} s "
              f"({e['frequency']:g} Hz, hook {e.get('hook', 'loaded')})", file=sys.stderr)
    check_reach(scene, dense_jacobian=True)
    return scene


def _steady(scene, start: str):
    from solver.bifurcation.steady import SteadyStateError, steady_state

    try:
        return steady_state(scene, start=start)
    except SteadyStateError as exc:
        raise ConfigError(f"{exc} (try another --start, or a nearer --set)") from None


def eigen_table(lams, omega_hz: float) -> str:
    """The eigenvalues as rows: growth rate (1/s), frequency (rad/s), lab precession (Hz)."""
    rows = [f"{'#':>3} {'Re lambda (1/s)':>16} {'Im lambda (rad/s)':>18} {'lab frequency (Hz)':>19}"]
    for i, lam in enumerate(lams):
        lab = omega_hz - abs(lam.imag) / (2 * math.pi) if lam.imag != 0 else float("nan")
        rows.append(f"{i:>3} {lam.real:16.6g} {lam.imag:18.6g} {lab:19.6g}")
    return "\n".join(rows)


def cmd_modes(args) -> int:
    from pipeline.sweeps.hopf import modes_dataset
    from pipeline.sweeps.store import write_atomic
    from solver.bifurcation.spectrum import of_steady

    checks.at_least(args.k, 1, "--k")
    out = checks.out_file(args.out) if args.out else None
    scene = _load(args)
    ss = _steady(scene, args.start)
    spec = of_steady(ss, k=args.k)
    print(f"steady state at {ss.omega_hz:g} Hz: rms residual {ss.residual_u:.3g} um/s, "
          f"{ss.residual_w:.3g} rad/s after {ss.iterations} Newton iterations from the "
          f"{ss.start or 'given'} start ({ss.wall_time_s:.2f} s, {ss.jacobian_builds} Jacobians)")
    print(f"spectrum: {spec.method}, {spec.wall_time_s:.2f} s")
    print(eigen_table(spec.eigenvalues, ss.omega_hz))
    if out is not None:
        write_atomic(modes_dataset(ss, spec), out)
        print(f"{out}: written")
    return 0


def cmd_hopf(args) -> int:
    from pipeline.sweeps.hopf import hopf_dataset, hopf_summary
    from pipeline.sweeps.spec import _check_key, key_meta
    from pipeline.sweeps.store import write_atomic
    from solver.bifurcation.hopf import HopfError, hopf_point
    from solver.bifurcation.steady import SteadyStateError

    _check_key(args.param, "--param")
    checks.within(args.rtol, 0.0, 0.1, "--rtol")
    if args.guess is not None and not math.isfinite(args.guess):
        raise ConfigError(f"--guess {args.guess}: must be a finite number")
    if args.out:
        checks.out_file(args.out)
    steps = checks.positive_list(args.lyapunov_steps, "--lyapunov-steps") \
        if args.lyapunov_steps else []
    scene = _load(args)
    if args.param == "motor.frequency" and not scene.motor.enabled:
        raise ConfigError("hopf: motor.enabled = false: the scene has no motor frequency to "
                          "vary (give --param, or a scene with a motor)")
    try:
        hp = hopf_point(scene, key=args.param, guess=args.guess, rtol=args.rtol, start=args.start,
                        lyapunov_steps=steps)
    except (HopfError, SteadyStateError) as exc:
        raise ConfigError(f"hopf: {exc}") from None
    except ConfigError as exc:  # the search stepped out of the key's valid values
        raise ConfigError(f"hopf: no Hopf point found in {args.param} before the search left "
                          f"its valid values ({exc})") from None
    unit = key_meta(args.param)[0]
    summary = hopf_summary(hp)
    if args.out:
        write_atomic(hopf_dataset(hp, unit), args.out)
    stream = sys.stderr if args.json else sys.stdout
    print(f"Hopf point: {args.param} = {hp.omega_hb:.8g} {unit} ({hp.criticality}, "
          f"l1 = {hp.lyapunov:.3g}); crossing frequency {hp.crossing_frequency:.6g} rad/s "
          f"(motor frame), lab precession {hp.precession_frequency:.5g} Hz; "
          f"d Re lambda/d param = {hp.growth_slope:.4g}; residual {hp.residual:.2g} um/s; "
          f"{hp.newton_iterations} Newton iterations, {hp.evaluations} spectra, "
          f"{hp.wall_time_s:.1f} s", file=stream)
    spread = _lyapunov_spread(hp, stream) if steps else {}
    if args.out:
        print(f"{args.out}: written", file=stream)
    if args.json:
        print(json.dumps({**summary, **spread, "param": args.param, "param_units": unit}))
    return 0


def _lyapunov_spread(hp, stream) -> dict:
    """Print l1 at each difference step h (chart units) and return its spread
    max(l1) - min(l1) over the steps as ``lyapunov_error``: B and C err by O(h^2), so the
    spread over a decade of h bounds l1's discretisation error; a sign that flips within
    it is not decided."""
    vals = hp.lyapunov_steps
    for h in sorted(vals):
        print(f"  l1 at step {h:g}: {vals[h]:.6g}", file=stream)
    err = max(vals.values()) - min(vals.values())
    decided = min(vals.values()) > 0 or max(vals.values()) < 0
    print(f"  l1 spread over {len(vals)} steps: {err:.3g} (sign "
          f"{'the same at every step' if decided else 'NOT decided'})", file=stream)
    return {"lyapunov_error": err, "lyapunov_sign_decided": decided}


def _scene_args(p) -> None:
    p.add_argument("scene", help="scene TOML file (sweeps/scenes/*.toml), constant motor")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a scene key (TOML syntax for the value); repeatable")
    p.add_argument("--start", choices=STARTS, default="auto",
                   help="Newton's start: auto (default: the untilted helix, then a ramp of the "
                   "motor frequency from rest, then a short run; the ramp first for a scene "
                   "with a hook), or one of them: untilted, helix (as given, tilt included), "
                   "ramp, run (0.03 s, rkc2 in place of euler)")
    p.add_argument("--at", type=float, default=0.0, metavar="T",
                   help="a scheduled motor: the schedule entry in force at T s (its frequency "
                   "and hook state) is the constant motor (default 0: the first entry)")


def register(sub) -> None:
    """Add the linear-stability subcommands to the `whirl` parser's subparsers `sub`."""
    m = sub.add_parser("modes", help="steady state in the motor's frame and its spectrum")
    _scene_args(m)
    m.add_argument("--k", type=int, default=8, help="rightmost eigenvalues to report")
    m.add_argument("--out", help="netCDF file of the steady state, eigenvalues and modes")
    m.set_defaults(func=cmd_modes)
    h = sub.add_parser("hopf", help="Hopf point (omega_HB) and its criticality")
    _scene_args(h)
    h.add_argument("--param", default="motor.frequency",
                   help="the bifurcation parameter, a scene key (default motor.frequency)")
    h.add_argument("--guess", type=float, default=None,
                   help="starting value of the parameter (default: the scene's)")
    h.add_argument("--rtol", type=float, default=1e-5, help="relative tolerance of the crossing")
    h.add_argument("--lyapunov-steps", default=None, metavar="H1,H2,...",
                   help="also report l1 at these difference steps (chart units, um and rad; "
                   "the default step is 0.02) and its spread over them as lyapunov_error, "
                   "e.g. 0.005,0.01,0.04")
    h.add_argument("--out", help="netCDF file of the Hopf point (steady state, critical mode)")
    h.add_argument("--json", action="store_true",
                   help="the last line of stdout is one JSON object with the figures")
    h.set_defaults(func=cmd_hopf)
