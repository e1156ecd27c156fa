"""`whirl` subcommands of the bifurcation maps: Hopf curves in a second parameter.

- `whirl map SWEEP.toml [--scheduler ADDR] [--workers N] [--results DIR] [--out F.nc]
  [--no-figure] [--figure F.png]`: a ``mode = "continuation"`` sweep file (its [curve]
  table: pipeline/sweeps/curve.py): every curve's segments as Dask tasks, each point stored
  as it is computed under results/<sweep>/curve/ (a rerun resumes), then the cube
  (default results/<sweep>.nc) and its state diagram; --stored-only builds the cube from
  what is stored (an interrupted map's partial curves) without computing.
- `whirl map-figure CUBE [--out F.png]`: the state diagram of a curve cube (omega_HB(p), the
  time-domain omega_c of the matching study, the fit; pipeline/studies/maps.py).
- `whirl cf-curve STUDY [--scheduler ADDR] [--workers N] [--results DIR]`: the cyclic fold
  CF continued in a second parameter from results/diagram-whirling.nc's fold
  (pipeline/studies/cf_curve.py: STUDY bending, twist or length), both segments as Dask tasks,
  resumable point by point under results/cf-<study>/; writes results/cf-<study>.nc.
- `whirl cf-check STUDY --at P [--cf HZ]`: ramp-down runs at CF(P) x 1.01 and x 0.99 (the paper's
  procedure carried to P on HB's time scale): results/cf-<study>-rampdown-<P>.nc.

Bad input (a bad file, option or output path) is one line on stderr, exit code 2, nothing
written.
"""

from __future__ import annotations

from pathlib import Path

from pipeline.cli import checks
from solver.config import ConfigError


def _load(path):
    from pipeline.sweeps.spec import load_sweep

    sweep = load_sweep(path)
    if sweep.mode != "continuation":
        raise ConfigError(f'{path}: sweep.mode is "{sweep.mode}"; whirl map needs a '
                          '"continuation" sweep file (whirl sweep runs the others)')
    return sweep


def cmd_map(args) -> int:
    from pipeline.sweeps.curve import run_map
    from pipeline.sweeps.curve_cube import build_curve_cube
    from pipeline.sweeps.store import write_atomic

    checks.at_least(args.workers, 1, "--workers")
    results = checks.out_dir(args.results, "--results")
    sweep = _load(args.file)
    out = checks.out_file(args.out or results / f"{sweep.name}.nc")
    fig = None if args.no_figure else checks.out_file(args.figure or out.with_suffix(".png"),
                                                      "--figure")
    outcome = run_map(sweep, scheduler=args.scheduler, workers=args.workers, results=results,
                      stored_only=args.stored_only)
    ds = build_curve_cube(sweep, outcome)
    write_atomic(ds, out)
    print(_summary_line(out, ds))
    if fig is not None:
        from pipeline.studies.maps import state_figure

        for f in state_figure(ds, fig):
            print(f"{f}: figure")
    return 0


def _summary_line(out: Path, ds) -> str:
    from pipeline.sweeps.spec import alias

    a = ds.attrs
    pname = alias(a["curve_key"])
    m, lo, hi = (ds[f"fit_{n}_{pname}"].values.ravel() for n in ("m", "m_lo", "m_hi"))
    fits = "; ".join(f"{x:.4g} [{y:.4g}, {z:.4g}]" for x, y, z in zip(m, lo, hi, strict=True))
    return (f"{out}: {a['points']} points ({a['points_computed']} computed), wall "
            f"{a['map_wall_time_s']:.1f} s, points' CPU {a['points_cpu_time_s']:.1f} s; "
            f"m_{pname} = {fits}; Bautin points: {a['bautin_points']}")


def cmd_map_figure(args) -> int:
    from pipeline.studies.maps import state_figure
    from pipeline.sweeps.query import open_cube

    if args.out is not None:
        checks.out_file(args.out)
    with open_cube(args.cube) as ds:
        ds.load()
    if ds.attrs.get("sweep_mode") != "continuation":
        raise ConfigError(f"{args.cube}: not a curve cube (whirl map writes them)")
    out = checks.out_file(args.out or Path(args.cube).with_suffix(".png"))
    for f in state_figure(ds, out):
        print(f"{f}: figure")
    return 0


def _cf_study(args, command: str):
    """(CurveSpec, results folder) of a cf-curve / cf-check command line, checked."""
    from pipeline.studies.cf_curve import CURVES

    checks.at_least(args.workers, 1, "--workers")
    results = checks.out_dir(args.results, "--results")
    spec = CURVES.get(args.study)
    if spec is None:
        raise ConfigError(f"{command} {args.study}: no such study (one of {', '.join(CURVES)})")
    return spec, results


def cmd_cf_curve(args) -> int:
    from pipeline.studies.cf_curve import run_curve

    spec, results = _cf_study(args, "cf-curve")
    checks.out_file(spec.out(results))
    if not (results / f"diagram-{spec.diagram}.nc").is_file():
        raise ConfigError(f"{results / f'diagram-{spec.diagram}.nc'}: missing (make diagram)")
    out = run_curve(spec, scheduler=args.scheduler, workers=args.workers, results=results)
    from pipeline.sweeps.query import load_if_exists

    ds = load_if_exists(out)
    a = ds.attrs
    print(f"{out}: {ds.sizes['point']} points, CF from {float(ds['omega_cf'].min()):.1f} to "
          f"{float(ds['omega_cf'].max()):.1f} Hz, m = {a['fit_m']:.4f} [{a['fit_m_lo']:.4f}, "
          f"{a['fit_m_hi']:.4f}], wall {a['wall_time_s']:.0f} s; ends {a['segment_ends_json']}")
    return 0


def cmd_cf_check(args) -> int:
    from pipeline.studies.cf_curve import ramp_check
    from pipeline.sweeps.query import load_if_exists

    spec, results = _cf_study(args, "cf-check")
    checks.positive(args.at, "--at")
    if args.cf is not None:
        checks.positive(args.cf, "--cf")
    out = ramp_check(spec, args.at, scheduler=args.scheduler, workers=args.workers,
                     results=results, cf=args.cf)
    ds = load_if_exists(out)
    names = dict(zip(ds["outcome"].attrs["flag_meanings"].split(),
                     ds["outcome"].attrs["flag_values"], strict=True))
    codes = {int(v): k for k, v in names.items()}
    for i in range(ds.sizes["run"]):
        print(f"{out}: {float(ds['omega_after'][i]):.6g} Hz -> "
              f"{codes[int(ds['outcome'][i])]} (decided {float(ds['t_decided'][i]):.3g} s after "
              f"the switch, ran {float(ds['run_length'][i]):.3g} s)")
    return 0


def _cluster_options(parser, workers_default: str) -> None:
    """--scheduler, --workers and --results, as every command here that runs on Dask has."""
    parser.add_argument("--scheduler", default=None, metavar="ADDR",
                        help="address of an existing Dask scheduler (default: "
                        "$DASK_SCHEDULER_ADDRESS, else a LocalCluster)")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help=f"LocalCluster worker processes (default: {workers_default})")
    parser.add_argument("--results", default="results",
                        help="results folder (default results/)")


def register(sub) -> None:
    """Add this area's subcommands to the `whirl` parser's subparsers `sub`."""
    s = sub.add_parser("map", help="Hopf curves omega_HB(p) of a continuation sweep file on "
                       "Dask; writes results/<sweep>.nc and the state diagram")
    s.add_argument("file", help='sweep TOML file with mode = "continuation" (sweeps/curve-*.toml)')
    _cluster_options(s, "one per core")
    s.add_argument("--out", help="cube file (default results/<sweep>.nc)")
    s.add_argument("--figure", help="figure file (default: the cube's name with .png)")
    s.add_argument("--no-figure", action="store_true", help="do not draw the state diagram")
    s.add_argument("--stored-only", action="store_true",
                   help="build the cube from the stored points only (unfinished segments "
                   "end 'incomplete'); computes nothing")
    s.set_defaults(func=cmd_map)
    f = sub.add_parser("map-figure", help="draw the state diagram of a curve cube")
    f.add_argument("cube")
    f.add_argument("--out")
    f.set_defaults(func=cmd_map_figure)
    c = sub.add_parser("cf-curve", help="the cyclic fold CF(p) continued from the diagram's "
                       "fold on Dask; writes results/cf-<study>.nc")
    c.add_argument("study", help="bending (moduli.a), twist (moduli.a3) or length "
                   "(rod.filament_length)")
    _cluster_options(c, "2, one per segment")
    c.set_defaults(func=cmd_cf_curve)
    k = sub.add_parser("cf-check", help="ramp-down runs at CF(p) x 1.01 and x 0.99 at a point "
                       "of a CF curve; writes results/cf-<study>-rampdown-<p>.nc")
    k.add_argument("study", help="bending, twist or length")
    k.add_argument("--at", type=float, required=True, metavar="P",
                   help="the parameter value (a point of results/cf-<study>.nc)")
    k.add_argument("--cf", type=float, default=None, metavar="HZ",
                   help="check about this CF instead of the cube's (e.g. its omega_cf_2n "
                   "where the tolerance is above 1 %%); the file name gets -cf<HZ>")
    _cluster_options(k, "one per core")
    k.set_defaults(func=cmd_cf_check)
