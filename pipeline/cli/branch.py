"""`whirl branch`: the branch of periodic orbits from the Hopf point (issue 12).

    whirl branch SCENE [--set k=v ...] [--from-hopf] [--param KEY] [--range LO HI]
                 [--guess V] [--out F.nc] [--max-orbits N] [--steps N] [--no-floquet]
                 [--past-fold N] [--figure F] [--fresh] [--json]

Progress (one line per orbit) goes to stderr; the cube is rewritten after every orbit,
so a killed run resumes from its last orbit when started again with the same arguments.
Bad starts end with one line (exit code 2) that says what was stored.
"""

from __future__ import annotations

import json
import sys


def cmd_branch(args) -> int:
    from pipeline.studies.branch import branch_figure, default_out, run_branch
    from solver.bifurcation.continuation import summary
    from solver.config import ConfigError, load_scene

    scene = load_scene(args.scene, args.set)
    lo = hi = None
    if args.range is not None:
        lo, hi = sorted(args.range)
        if lo == hi:
            raise ConfigError("--range: LO and HI must differ")
    out = args.out or default_out(scene)
    kw = {}
    if args.reuse_lu is not None:
        kw["reuse_lu"] = args.reuse_lu
    if args.steps is not None:
        if args.steps < 8:
            raise ConfigError("--steps: at least 8 steps per period")
        kw["steps"] = args.steps
    path, br = run_branch(scene, args.param, lo, hi, guess=args.guess, out=out,
                          max_orbits=args.max_orbits, with_floquet=not args.no_floquet,
                          stop_after_fold=args.past_fold, resume=not args.fresh, **kw)
    s = summary(br)
    print(f"{path}: {s['orbits']} orbits; HB at {args.param} = {s['p_hb']:.8g} "
          f"({s['criticality']}, l1 = {s['lyapunov']:.3g})")
    if "cf" in s:
        print(f"CF at {s['cf']:.8g} +- {s['cf_tol']:.2g}; bistable band {s['band_percent']:.3g} % "
              "of HB")
    print(f"largest orbit residual {s['max_residual']:.2e}; flows {s['flows']} (shooting) + "
          f"{s['floquet_flows']} (Floquet); shooting {s['shooting_s']:.1f} s, Floquet "
          f"{s['floquet_s']:.1f} s, fold {s['fold_s']:.1f} s")
    print(f"end: {s['end_reason']}")
    if args.figure:
        print(f"{branch_figure(path, args.figure)}: figure (+ .pdf)")
    if args.json:
        print(json.dumps({k: (v if not isinstance(v, complex) else [v.real, v.imag])
                          for k, v in s.items()}))
    sys.stdout.flush()
    return 0


def cmd_branch_figure(args) -> int:
    from pipeline.studies.branch import branch_figure

    print(f"{branch_figure(args.cube, args.out)}: figure (+ .pdf)")
    return 0


def cmd_branch_validate(args) -> int:
    from pipeline.studies.branch import validate_orbit

    res = []
    for i in args.index:
        r = validate_orbit(args.cube, i, frac=args.frac, t_max=args.t_max,
                           integrator=args.integrator, rtol=args.rtol, steps=args.steps,
                           log=lambda s: sys.stderr.write(s + "\n"))
        res.append(r)
        for sgn in "+-":
            o = r[sgn]
            print(f"orbit {i} ({r['value']:.6g}, axis angle {r['orbit_axis_angle_max']:.3g} deg) "
                  f"{sgn}{args.frac:g}: {o['outcome']} (decided at {o['t_decided']} s, ran "
                  f"{o['t_end']:.3g} s, envelope ratio {o['ratio']:.3g}, {o['wall_s']:.0f} s)")
    if args.out:
        from pathlib import Path

        Path(args.out).write_text(json.dumps(res, indent=1) + "\n")
        print(f"{args.out}: validation (JSON)")
    return 0


def register(sub) -> None:
    """Add `whirl branch` and `whirl branch-figure` to the `whirl` parser's subparsers."""
    p = sub.add_parser("branch", help="periodic orbits from the Hopf point: continuation, "
                       "folds, Floquet stability, the branch cube")
    p.add_argument("scene", help="scene file (TOML)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    p.add_argument("--from-hopf", action="store_true", default=True,
                   help="start at the Hopf point (the only start; the default)")
    p.add_argument("--param", default="motor.frequency", help="continuation parameter (scene key)")
    p.add_argument("--range", nargs=2, type=float, metavar=("LO", "HI"),
                   help="the Hopf point must lie in [LO, HI]; the branch ends when it leaves")
    p.add_argument("--guess", type=float, default=None, help="start of the Hopf search")
    p.add_argument("--out", default=None, help="branch cube (default results/branch-SCENE.nc)")
    p.add_argument("--max-orbits", type=int, default=40)
    p.add_argument("--steps", type=int, default=None, help="flow steps per period")
    p.add_argument("--past-fold", type=int, default=6,
                   help="orbits to continue past the fold (CF)")
    p.add_argument("--no-floquet", action="store_true", help="skip the Floquet multipliers")
    p.add_argument("--reuse-lu", type=int, default=None, metavar="N",
                   help="only the first N Newton iterations reuse the base flow's LU factors "
                        "(default: while each iteration cuts the residual 100-fold)")
    p.add_argument("--fresh", action="store_true", help="ignore a stored cube (no resume)")
    p.add_argument("--figure", default=None, help="also draw the diagram to FIGURE(.png/.pdf)")
    p.add_argument("--json", action="store_true", help="last line: the summary as JSON")
    p.set_defaults(func=cmd_branch)
    v = sub.add_parser("branch-validate", help="time-domain check of stored orbits: +-1 %% of "
                       "the amplitude leaves outwards / towards twirling")
    v.add_argument("cube")
    v.add_argument("--index", type=int, nargs="+", required=True, help="orbit indices")
    v.add_argument("--frac", type=float, default=0.01)
    v.add_argument("--t-max", type=float, default=0.3, help="run length limit (s)")
    v.add_argument("--integrator", default="rosw", help="lab integrator, or motorflow")
    v.add_argument("--rtol", type=float, default=1e-7)
    v.add_argument("--steps", type=int, default=None,
                   help="re-solve the orbit with this many flow steps per period first")
    v.add_argument("--out", default=None, help="write the results as JSON")
    v.set_defaults(func=cmd_branch_validate)
    f = sub.add_parser("branch-figure", help="draw Fig. 5 from a branch cube")
    f.add_argument("cube")
    f.add_argument("--out", default=None)
    f.set_defaults(func=cmd_branch_figure)
