"""`whirl` subcommands of the time-integration area (accuracy report, stability table).

- `whirl step-limit SCENE.toml`: |lambda|max of the Jacobian and the forward-Euler dt limit.
- `whirl accuracy SCENE.toml`: work-precision report (results/accuracy.{nc,md,png}).
- `whirl stiff-cases SCENE.toml`: stiff and extreme cases (results/stiff-cases.md).
"""

from __future__ import annotations

from pathlib import Path

from pipeline.cli import checks


def _scene_args(p):
    p.add_argument("scene", help="scene TOML file (sweeps/scenes/*.toml)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a scene key (TOML syntax for the value); repeatable")


def cmd_stability(args) -> int:
    from solver.config import load_scene
    from solver.integrators.step_limit import estimate

    checks.at_least(args.krylov, 2, "--krylov")  # Arnoldi needs two steps for an estimate
    scene = load_scene(args.scene, args.set)
    est = estimate(scene, m=args.krylov)
    print(f"{scene.name} (M = {scene.n_points}, eps = {scene.eps:g} um): {est.line()}")
    if scene.time.integrator == "euler":
        ratio = scene.time.dt / est.dt_euler
        print(f"time.dt = {scene.time.dt:.3g} s is {ratio:.2f} of the limit"
              + (" (unstable)" if ratio > 1 else ""))
    return 0


def cmd_accuracy(args) -> int:
    from pipeline.reports.accuracy import TOLS, accuracy_report, write_outputs
    from solver.config import load_scene

    checks.positive(args.t_end, "--t-end")
    factors = checks.positive_list(args.ds_factors, "--ds-factors")
    tols = checks.positive_list(args.tolerances, "--tolerances") if args.tolerances else list(TOLS)
    checks.at_least(args.repeat, 1, "--repeat")
    checks.out_dir(args.out_dir, "--out-dir")
    scene = load_scene(args.scene, args.set)
    kw = {} if args.repeat is None else {"repeat": args.repeat}
    rows, meta = accuracy_report(scene, ds_factors=factors, tolerances=tols, t_end=args.t_end,
                                 crosscheck=not args.no_crosscheck, spread=not args.no_spread,
                                 **kw)
    sp = write_outputs(rows, meta, scene, args.out_dir)
    for s in sp:
        if s["best"] is not None:
            print(f"ds = {s['ds']:g}: speed-up {s['speedup_wall']:.1f}x wall, "
                  f"{s['speedup_rhs']:.1f}x RHS at tip error {s['best']['err_tip']:.2g} L")
        else:
            print(f"ds = {s['ds']:g}: no run reached the acceptance error")
    print(f"wrote {Path(args.out_dir) / 'accuracy.nc'}, accuracy.md, accuracy.png")
    return 0


def cmd_stability_table(args) -> int:
    from pipeline.reports.stiff_cases import stability_table, to_markdown
    from solver.config import load_scene

    checks.positive(args.t_end, "--t-end")
    checks.within(args.rtol, 0.0, 1.0, "--rtol")
    out = checks.out_file(args.out)
    scene = load_scene(args.scene, args.set)
    rows = stability_table(scene, t_end=args.t_end, rtol=args.rtol)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(to_markdown(rows, scene, args.t_end, args.rtol))
    print(f"wrote {out}")
    return 0


def register(sub) -> None:
    """Add this area's subcommands to the `whirl` parser's subparsers `sub`."""
    p = sub.add_parser("step-limit", aliases=["stability"],
                       help="explicit step limit: spectral radius of the Jacobian, Euler's dt limit")
    _scene_args(p)
    p.add_argument("--krylov", type=int, default=30, help="Arnoldi steps (2 RHS each)")
    p.set_defaults(func=cmd_stability)

    a = sub.add_parser("accuracy", help="error against run time of the integrators")
    _scene_args(a)
    a.add_argument("--t-end", type=float, default=None, help="simulated time (default the scene's)")
    a.add_argument("--ds-factors", default="1,2", help="resolutions as multiples of rod.ds")
    a.add_argument("--tolerances", default=None, help="rkc2 rtol values, comma separated")
    a.add_argument("--no-crosscheck", action="store_true", help="skip euler at dt/2")
    a.add_argument("--no-spread", action="store_true",
                   help="skip rerunning rosw's fastest runs from other first steps")
    a.add_argument("--repeat", type=int, default=None,
                   help="runs per point, the least wall time kept (default 2; runs over 10 s once)")
    a.add_argument("--out-dir", default="results", help="folder of accuracy.{nc,md,png}")
    a.set_defaults(func=cmd_accuracy)

    t = sub.add_parser("stiff-cases", aliases=["stability-table"],
                       help="stiff and extreme cases by euler, rkc2 and rosw (results/stiff-cases.md)")
    _scene_args(t)
    t.add_argument("--t-end", type=float, default=2e-3, help="simulated time per case (s)")
    t.add_argument("--rtol", type=float, default=0.03, help="rkc2 and rosw tolerance")
    t.add_argument("--out", default="results/stiff-cases.md", help="markdown table")
    t.set_defaults(func=cmd_stability_table)
