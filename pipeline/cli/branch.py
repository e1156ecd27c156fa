"""`whirl branch`: the branch of periodic orbits from the Hopf point (issue 12).

    whirl branch SCENE [--set k=v ...] [--from-hopf] [--param KEY] [--range LO HI]
    whirl branch --from-run RUN.nc [--time T] [--direction down|up] [--angle-range LO HI]
                 [--guess V] [--out F.nc] [--max-orbits N] [--steps N] [--no-floquet]
                 [--past-fold N] [--figure F] [--fresh] [--json]

Progress (one line per orbit) goes to stderr; the cube is rewritten after every orbit,
so a killed run resumes from its last orbit when started again with the same arguments.
Bad starts end with one line (exit code 2) that says what was stored.
"""

from __future__ import annotations

import json
import sys

from pipeline.cli import checks
from solver.bifurcation.orbits import STEPS_PER_PERIOD


def cmd_branch(args) -> int:
    from pipeline.studies.branch import branch_figure, default_out, run_branch, run_start
    from solver.bifurcation.continuation import summary
    from solver.config import ConfigError, load_scene

    if args.from_run is not None and args.from_hopf:
        raise ConfigError("--from-run and --from-hopf: give one start")
    if args.time is not None and args.from_run is None:
        raise ConfigError("--time: only with --from-run")
    if args.from_run is not None:
        if args.scene is not None or args.set:
            raise ConfigError("--from-run: the scene is the run's own (give no SCENE or --set)")
    elif args.scene is None:
        raise ConfigError("SCENE: a scene file (or --from-run RUN.nc)")
    checks.at_least(args.max_orbits, 2, "--max-orbits")
    checks.at_least(args.past_fold, 0, "--past-fold")
    checks.at_least(args.floquet_every, 1, "--floquet-every")
    angle_range = None
    if args.angle_range is not None:
        alo, ahi = args.angle_range
        if not (0.0 <= alo < ahi <= 180.0):
            raise ConfigError("--angle-range: 0 <= LO < HI <= 180 degree")
        angle_range = (alo if alo > 0.0 else None, ahi if ahi < 180.0 else None)
    lo = hi = None
    if args.range is not None:
        lo, hi = sorted(args.range)
        if lo == hi:
            raise ConfigError("--range: LO and HI must differ")
    kw = {"angle_range": angle_range, "floquet_every": args.floquet_every}
    if args.reuse_lu is not None:
        kw["reuse_lu"] = args.reuse_lu
    if args.steps is not None:
        kw["steps"] = checks.at_least(args.steps, 8, "--steps")
    steps = kw.get("steps", STEPS_PER_PERIOD)
    start = None
    if args.from_run is not None:
        if args.out:
            checks.out_file(args.out)
        start = run_start(args.from_run, args.time, steps=steps,
                          direction=1.0 if args.direction == "up" else -1.0, param=args.param,
                          log=lambda m: sys.stderr.write(m + "\n"))
        scene = start.scene
    else:
        scene = load_scene(args.scene, args.set)
    out = checks.out_file(args.out or default_out(scene))
    if args.figure:
        checks.out_file(args.figure + ".png", "--figure")
    path, br = run_branch(scene, args.param, lo, hi, guess=args.guess, out=out,
                          max_orbits=args.max_orbits, with_floquet=not args.no_floquet,
                          stop_after_fold=args.past_fold, resume=not args.fresh, start=start,
                          **kw)
    s = summary(br)
    if br.start.kind == "hopf":
        print(f"{path}: {s['orbits']} orbits; HB at {args.param} = {s['p_hb']:.8g} "
              f"({s['criticality']}, l1 = {s['lyapunov']:.3g})")
    else:
        print(f"{path}: {s['orbits']} orbits from {br.start.source}")
    for f in br.folds:
        print(f"fold of cycles (CF) at {f.value:.8g} +- {f.tol:.2g} ({f.amplitude:.1f} degree)")
    if "band_percent" in s:
        print(f"bistable band (HB - CF) {s['band_percent']:.3g} % of HB")
    for c in br.stability_changes:
        print(f"stability change near {c.value:.7g}: {c.kind}, multiplier "
              f"{c.multiplier.real:.5f}{c.multiplier.imag:+.5f}i")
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
    from pathlib import Path

    from pipeline.studies.branch import branch_figure
    from solver.config import ConfigError

    if not Path(args.cube).is_file():
        raise ConfigError(f"{args.cube}: no such file")
    out = args.out
    if out is None:
        # results/figures/<cube's name> (Fig. 5 itself, of both branches, is `whirl diagram
        # --figure`: results/figures/fig5-branch)
        out = str(Path("results/figures") / Path(args.cube).stem)
    checks.out_file(out + ".png")
    print(f"{branch_figure(args.cube, out)}: figure (+ .pdf)")
    return 0


def _branch_cube(path, indices, negative: bool = False):
    """A stored branch cube's orbits' stability codes (STAB: -2 where no multipliers), after
    the checks every command on one makes: the file exists, is a branch cube, and has the
    orbits ``indices`` (counted from the end too when ``negative``). Bad input raises
    ConfigError (one line, exit 2)."""
    from pathlib import Path

    import xarray as xr

    from solver.config import ConfigError

    if not Path(path).is_file():
        raise ConfigError(f"{path}: no such file")
    try:
        with xr.open_dataset(path) as ds:
            ok = "param" in ds.attrs and "y" in ds and "stability" in ds
            st = ds["stability"].values.astype(int) if ok else None
    except Exception as exc:  # noqa: BLE001 - netCDF/HDF5 raise many types on a bad file
        raise ConfigError(f"{path}: not a readable branch cube ({type(exc).__name__})"
                          ) from None
    if not ok:
        raise ConfigError(f"{path}: not a branch cube (no orbits)")
    n = len(st)
    bad = [i for i in indices if not (-n if negative else 0) <= i < n]
    if bad:
        raise ConfigError(f"--index: {bad[0]} outside the cube's {n} orbits")
    return st


def cmd_branch_validate(args) -> int:
    from pipeline.studies.branch import validate_orbit
    from solver.config import ConfigError
    from solver.integrators import REGISTRY

    checks.within(args.frac, 0.0, 0.5, "--frac")
    checks.positive(args.t_max, "--t-max")
    checks.within(args.rtol, 0.0, 1.0, "--rtol")
    checks.at_least(args.steps, 8, "--steps")
    if args.integrator != "motorflow" and args.integrator not in REGISTRY:
        raise ConfigError(f"--integrator: one of {', '.join(sorted(REGISTRY))} or motorflow")
    if args.out:
        checks.out_file(args.out)
    _branch_cube(args.cube, args.index, negative=True)
    res = []
    for i in args.index:
        r = validate_orbit(args.cube, i, frac=args.frac, t_max=args.t_max,
                           integrator=args.integrator, rtol=args.rtol, steps=args.steps,
                           along=args.along, log=lambda s: sys.stderr.write(s + "\n"))
        res.append(r)
        for sgn in "+-":
            o = r[sgn]
            print(f"orbit {i} ({r['value']:.6g}, axis angle {r['orbit_axis_angle_max']:.3g} deg) "
                  f"{sgn}{args.frac:g}: {o['outcome']} (decided at {o['t_decided']} s, ran "
                  f"{o['t_end']:.3g} s, envelope ratio {o['ratio']:.3g}, {o['wall_s']:.0f} s)")
    if args.out:
        from pipeline.sweeps.store import write_json_atomic

        write_json_atomic(res, args.out)
        print(f"{args.out}: validation (JSON)")
    return 0


def cmd_diagram(args) -> int:
    from pipeline.studies.diagram import SEGMENTS, DiagramSpec, combine, run_diagram

    checks.at_least(args.workers, 1, "--workers")
    if args.figure:
        checks.out_file(args.figure + ".png", "--figure")
    spec = DiagramSpec.from_toml(args.sweep)
    only = tuple(args.only) if args.only else SEGMENTS
    if args.combine_only:
        path = combine(spec, {})
    else:
        path = run_diagram(spec, scheduler=args.scheduler, workers=args.workers, only=only)
    import xarray as xr

    with xr.open_dataset(path) as ds:
        a = ds.attrs
        print(f"{path}: {ds.sizes['orbit']} orbits")
        if "p_hb" in a:
            print(f"HB at {a['p_hb']:.8g} Hz ({a['criticality']}, l1 = {a['lyapunov']:.3g})")
        if "cf" in a:
            print(f"CF at {a['cf']:.8g} +- {a['cf_tol']:.2g} Hz (parabola {a['cf_tol_parabola']:.2g}, "
                  f"flow steps doubled {a['cf_tol_flow']:.2g}); axis angle {a['cf_axis_angle']:.1f}"
                  " degree")
        if "band_percent" in a:
            print(f"bistable band HB - CF: {a['band_percent']:.3g} % of HB")
        if "connection_max_dvalue_rel" in a:
            print(f"connection: the segments hopf and down differ by at most "
                  f"{a['connection_max_dvalue_rel']:.2g} (parameter) and "
                  f"{a['connection_max_dperiod_rel']:.2g} (period) at equal amplitude")
    if args.figure:
        from pipeline.studies.diagram import diagram_figure

        print(f"{diagram_figure(path, args.figure)}: figure (+ .pdf)")
    return 0


def cmd_diagram_check(args) -> int:
    from pipeline.studies.diagram import DiagramSpec, ramp_down, ramp_plan

    checks.at_least(args.workers, 1, "--workers")
    checks.positive(args.hold, "--hold")
    checks.at_least(args.settled, 0, "--settled")
    checks.positive(args.cf, "--cf")
    checks.positive(args.hb, "--hb")
    if args.out:
        checks.out_file(args.out)
    spec = DiagramSpec.from_toml(args.sweep)
    plan, cf = ramp_plan(spec, n_settled=args.settled, hold_check=args.hold, cf=args.cf,
                         hb=args.hb)
    path = ramp_down(spec, plan, out=args.out, scheduler=args.scheduler, workers=args.workers,
                     cf=cf)
    import xarray as xr

    with xr.open_dataset(path) as ds:
        names = ds["outcome"].attrs["flag_meanings"].split()
        codes = list(ds["outcome"].attrs["flag_values"])
        for i in range(ds.sizes["run"]):
            oc = names[codes.index(int(ds["outcome"].values[i]))]
            print(f"{float(ds['omega_after'].values[i]):.6g} Hz: {oc}, decided "
                  f"{float(ds['t_decided'].values[i]):.3g} s after the switch (ran "
                  f"{float(ds['run_length'].values[i]):.3g} s)")
    print(f"{path}: ramp-down runs")
    return 0


def cmd_branch_floquet(args) -> int:
    from pipeline.studies.branch import recompute_floquet

    checks.at_least(args.nev, 2, "--nev")
    st = _branch_cube(args.cube, args.index or [])
    idx = args.index if args.index else [i for i in range(len(st)) if st[i] > -2]
    recompute_floquet(args.cube, idx, nev=args.nev, log=lambda s: print(s, flush=True))
    print(f"{args.cube}: multipliers of {len(idx)} orbits recomputed")
    return 0


def cmd_branch_measures(args) -> int:
    from pipeline.studies.branch import recompute_measures

    _branch_cube(args.cube, args.index or [])
    recompute_measures(args.cube, args.index, log=lambda s: print(s, flush=True))
    print(f"{args.cube}: measures of {len(args.index) if args.index else 'all'} orbits "
          "recomputed")
    return 0


def register(sub) -> None:
    """Add `whirl branch` and `whirl branch-figure` to the `whirl` parser's subparsers."""
    p = sub.add_parser("branch", help="periodic orbits from the Hopf point: continuation, "
                       "folds, Floquet stability, the branch cube")
    p.add_argument("scene", nargs="?", default=None,
                   help="scene file (TOML); omitted with --from-run (the run's scene)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a scene key (TOML value; see `whirl schema`)")
    p.add_argument("--from-hopf", action="store_true", default=False,
                   help="start at the Hopf point of SCENE (the default start)")
    p.add_argument("--from-run", default=None, metavar="RUN.nc",
                   help="start from the orbit through a stored state of a `whirl run` file "
                        "with output.full = true (e.g. an overwhirled run): its scene and the "
                        "schedule entry in force at --time")
    p.add_argument("--time", type=float, default=None, metavar="T",
                   help="with --from-run: the run's output time (s) whose state starts the "
                        "branch (default the last)")
    p.add_argument("--direction", choices=("down", "up"), default="down",
                   help="with --from-run: the parameter's first step (default down)")
    p.add_argument("--angle-range", nargs=2, type=float, metavar=("LO", "HI"),
                   help="end the branch once the orbit's largest axis angle leaves [LO, HI] "
                        "degree (default: no such end)")
    p.add_argument("--floquet-every", type=int, default=1, metavar="N",
                   help="Floquet multipliers at every N-th orbit (and, where the stability "
                        "changes between two, at the orbits between them; default 1)")
    p.add_argument("--param", default="motor.frequency", help="continuation parameter (scene key)")
    p.add_argument("--range", nargs=2, type=float, metavar=("LO", "HI"),
                   help="the Hopf point must lie in [LO, HI]; the branch ends when it leaves")
    p.add_argument("--guess", type=float, default=None, help="start of the Hopf search")
    p.add_argument("--out", default=None, help="branch cube (default results/branch-SCENE.nc)")
    p.add_argument("--max-orbits", type=int, default=40,
                   help="most orbits of the branch (default 40)")
    p.add_argument("--steps", type=int, default=None,
                   help=f"flow steps per period (default {STEPS_PER_PERIOD})")
    p.add_argument("--past-fold", type=int, default=6,
                   help="orbits to continue past a fold (CF) before the branch ends (default 6)")
    p.add_argument("--no-floquet", action="store_true", help="skip the Floquet multipliers")
    p.add_argument("--reuse-lu", type=int, default=None, metavar="N",
                   help="only the first N Newton iterations reuse the base flow's LU factors "
                        "(default: while each iteration cuts the residual 100-fold)")
    p.add_argument("--fresh", action="store_true", help="ignore a stored cube (no resume)")
    p.add_argument("--figure", default=None, help="also draw the diagram to FIGURE(.png/.pdf)")
    p.add_argument("--json", action="store_true", help="last line: the summary as JSON")
    p.set_defaults(func=cmd_branch)
    fq = sub.add_parser("branch-floquet", help="recompute the Floquet multipliers (and "
                        "stability) of stored orbits in place")
    fq.add_argument("cube")
    fq.add_argument("--index", type=int, nargs="+", default=None,
                    help="orbit indices (default: every orbit that has multipliers)")
    fq.add_argument("--nev", type=int, default=6, help="multipliers per orbit")
    fq.set_defaults(func=cmd_branch_floquet)
    bm = sub.add_parser("branch-measures", help="recompute the per-orbit measures (axis "
                        "angles, amplitude, tip, the strain extremes bend_max/shear_max) of "
                        "stored orbits in place, one recorded period each")
    bm.add_argument("cube")
    bm.add_argument("--index", type=int, nargs="+", default=None,
                    help="orbit indices (default: every orbit)")
    bm.set_defaults(func=cmd_branch_measures)
    v = sub.add_parser("branch-validate", help="time-domain check of stored orbits: +-1 %% of "
                       "the amplitude leaves outwards / towards twirling")
    v.add_argument("cube")
    v.add_argument("--index", type=int, nargs="+", required=True, help="orbit indices")
    v.add_argument("--frac", type=float, default=0.01,
                   help="relative change of the orbit's deviation from twirling (default 0.01)")
    v.add_argument("--t-max", type=float, default=0.3, help="run length limit (s)")
    v.add_argument("--integrator", default="rosw", help="lab integrator, or motorflow")
    v.add_argument("--rtol", type=float, default=1e-7,
                   help="the lab integrator's relative tolerance (default 1e-7)")
    v.add_argument("--steps", type=int, default=None,
                   help="re-solve the orbit with this many flow steps per period first")
    v.add_argument("--along", choices=("deviation", "floquet"), default="deviation",
                   help="perturb by +-frac x the orbit's deviation from the steady state, or "
                        "by frac |deviation| along its unstable Floquet direction")
    v.add_argument("--out", default=None, help="write the results as JSON")
    v.set_defaults(func=cmd_branch_validate)
    d = sub.add_parser("diagram", help="the complete diagram of periodic orbits (HB branch, "
                       "overwhirling branch, CF) as Dask tasks -> results/diagram-NAME.nc")
    d.add_argument("sweep", help="diagram file (TOML with a [diagram] table, e.g. "
                   "sweeps/diagrams/whirling.toml)")
    d.add_argument("--only", nargs="+", choices=("hopf", "down", "up"),
                   help="compute only these segments (the others' stored cubes are combined)")
    d.add_argument("--combine-only", action="store_true",
                   help="recombine the stored segment cubes (no computation)")
    d.add_argument("--scheduler", default=None, help="Dask scheduler address (default: a "
                   "LocalCluster)")
    d.add_argument("--workers", type=int, default=None, help="LocalCluster workers "
                   "(default: one per segment, at most 2)")
    d.add_argument("--figure", default=None, help="also draw Fig. 5 to FIGURE(.png/.pdf)")
    d.set_defaults(func=cmd_diagram)
    c = sub.add_parser("diagram-check", help="ramp-down runs: CF x 1.01 must stay "
                       "overwhirled, CF x 0.99 return to twirling; settled amplitudes")
    c.add_argument("sweep", help="diagram file (the one `whirl diagram` ran)")
    c.add_argument("--hold", type=float, default=0.4,
                   help="how long the CF +- 1 %% runs are held after the switch (s, default 0.4)")
    c.add_argument("--settled", type=int, default=6,
                   help="frequencies between CF and HB for the settled amplitudes (default 6)")
    c.add_argument("--out", default=None,
                   help="cube (default results/diagram-NAME-rampdown.nc)")
    c.add_argument("--cf", type=float, default=None,
                   help="CF to check (Hz; default the diagram cube's)")
    c.add_argument("--hb", type=float, default=None,
                   help="HB (Hz; default the diagram cube's): the settled runs reach 1.05 HB")
    c.add_argument("--scheduler", default=None, help="Dask scheduler address")
    c.add_argument("--workers", type=int, default=None, help="LocalCluster workers")
    c.set_defaults(func=cmd_diagram_check)
    f = sub.add_parser("branch-figure", help="draw Fig. 5 from a branch cube")
    f.add_argument("cube")
    f.add_argument("--out", default=None,
                   help="figure path without suffix (default results/figures/<cube name>)")
    f.set_defaults(func=cmd_branch_figure)
