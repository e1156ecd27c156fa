"""`whirl` subcommands of the sweep area (sweep, query, rerun, sweep-figure)."""

from __future__ import annotations

import sys
from pathlib import Path

from pipeline.cli import checks


def cmd_sweep(args) -> int:
    from pipeline.sweeps.cube import build_cube
    from pipeline.sweeps.execute import run_sweep
    from pipeline.sweeps.spec import load_sweep
    from pipeline.sweeps.store import write_atomic

    checks.at_least(args.workers, 1, "--workers")
    results = checks.out_dir(args.results, "--results")
    for opt, path in (("--out", args.out), ("--figure", args.figure)):
        if path is not None:
            checks.out_file(path, opt)
    sweep = load_sweep(args.file)  # validates every run's scene: nothing runs on a bad file
    if sweep.mode == "continuation":
        from solver.config import ConfigError

        raise ConfigError(f'{args.file}: mode = "continuation" (Hopf curves): run it with '
                          f'whirl map {args.file}')
    out = checks.out_file(args.out or results / f"{sweep.name}.nc")
    if not args.no_figure:
        checks.out_file(args.figure or out.with_suffix(".png"), "--figure")
    outcome = run_sweep(sweep, scheduler=args.scheduler, workers=args.workers, results=results)
    ds = build_cube(sweep, outcome)
    write_atomic(ds, out)
    msg = (
        f"{out}: {outcome['n_computed']} runs computed, {outcome['n_cached']} read from "
        f"{results / sweep.name / 'runs'}, sweep wall time {outcome['wall_time_s']:.1f} s, "
        f"run time {ds.attrs['runs_wall_time_s']:.1f} s"
    )
    print(msg)
    for v in ds.data_vars:
        if v.startswith("fit_m_") and not v.startswith(("fit_m_lo_", "fit_m_hi_")):
            x = v[len("fit_m_") :]
            lo, hi = ds[f"fit_m_lo_{x}"], ds[f"fit_m_hi_{x}"]
            vals = "; ".join(
                f"{float(m):.4g} [{float(a):.4g}, {float(b):.4g}]"
                for m, a, b in zip(
                    ds[v].values.ravel(), lo.values.ravel(), hi.values.ravel(), strict=False
                )
            )
            paper = ds[v].attrs.get("paper_m")
            print(
                f"fit over {x}: m = {vals}" + (f" (paper: {paper:g})" if paper is not None else "")
            )
    if not args.no_figure:
        from pipeline.figures.sweep import sweep_figure

        fig = Path(args.figure) if args.figure else out.with_suffix(".png")
        sweep_figure(ds, fig)
        print(f"{fig}: figure")
    return 0


def cmd_query(args) -> int:
    from pipeline.sweeps.query import query

    text = query(args.cube, args.where, args.var or None, args.format)
    sys.stdout.write(text if text.endswith("\n") else text + "\n")
    return 0


def cmd_rerun(args) -> int:
    from pipeline.sweeps.query import rerun_text

    if args.out is not None:
        checks.out_file(args.out)
    print(rerun_text(args.cube, args.where, args.out))
    return 0


def cmd_figure(args) -> int:
    from pipeline.figures.sweep import sweep_figure
    from pipeline.sweeps.query import open_cube

    if args.out is not None:
        checks.out_file(args.out)
    ds = open_cube(args.cube)
    out = checks.out_file(args.out or Path(args.cube).with_suffix(".png"))
    sweep_figure(ds, out)
    print(f"{out}: figure")
    return 0


def _add_where(parser, required: bool, help_text: str) -> None:
    parser.add_argument("--where", action="append", default=[], metavar="NAME=VALUE[,...]",
                        required=required, help=help_text)


def register(sub) -> None:
    """Add this area's subcommands to the `whirl` parser's subparsers `sub`."""
    s = sub.add_parser(
        "sweep", help="run a sweep file on Dask; writes results/<sweep>.nc and a figure"
    )
    s.add_argument("file", help="sweep TOML file (sweeps/*.toml)")
    s.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDR",
        help="address of an existing Dask scheduler (default: $DASK_SCHEDULER_ADDRESS, "
        "else a LocalCluster)",
    )
    s.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="LocalCluster worker processes (default: one per core)",
    )
    s.add_argument("--results", default="results", help="results folder (default results/)")
    s.add_argument("--out", help="cube file (default results/<sweep>.nc)")
    s.add_argument("--figure", help="figure file (default: the cube's name with .png)")
    s.add_argument("--no-figure", action="store_true", help="do not draw the figure")
    s.set_defaults(func=cmd_sweep)

    q = sub.add_parser("query", help="print a selection of a result cube")
    q.add_argument("cube", help="result cube (results/<sweep>.nc)")
    _add_where(q, False, "select axis values, e.g. a=0.01,omega=1500; repeatable")
    q.add_argument(
        "--var", action="append", default=[], metavar="NAME", help="variable; repeatable"
    )
    q.add_argument("--format", choices=("table", "csv", "json"), default="table")
    q.set_defaults(func=cmd_query)

    r = sub.add_parser("rerun", help="rerun one point of a result cube alone and compare "
                       "(run cubes: grid or bisect; Hopf cubes: the Hopf point recomputed)")
    r.add_argument("cube", help="result cube (results/<sweep>.nc; not a branch cube)")
    _add_where(r, True, "the point, e.g. a=0.01,omega=1500 (bisect cubes: the bisected value too)")
    r.add_argument(
        "--out", help="netCDF file of the rerun (default results/scratch/rerun-<hash>.nc; "
        "Hopf cubes: rerun-<sweep>-<point>.nc)"
    )
    r.set_defaults(func=cmd_rerun)

    f = sub.add_parser("sweep-figure", help="draw the figure of a result cube")
    f.add_argument("cube")
    f.add_argument("--out")
    f.set_defaults(func=cmd_figure)
