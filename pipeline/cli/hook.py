"""Hook buckling studies (paper Figs. 6-8): `whirl hook-cube`, `whirl hook-fig6`, `whirl hook-figure`,
and the hook's bifurcation diagram (issue 30, pipeline.studies.hook_bifurcation):
`whirl hook-thresholds` (Hopf points of twirling in a_relax per hook length, in omega, the
resolution check -> results/hook-thresholds.nc) and `whirl hook-branch` (the buckled branch in
a_relax -> results/hook-branch.nc). Bad input (a scene without a hook, a range with no
crossing): one line, exit code 2.
"""

from __future__ import annotations

from pathlib import Path

from pipeline.cli import checks
from solver.config import ConfigError


def _study_files(results, studies) -> None:
    """Each study's sweep cube results/<study>.nc must be there (whirl sweep writes it)."""
    checks.in_dir(results, "--results")
    for study in studies:
        if not (Path(results) / f"{study}.nc").is_file():
            raise ConfigError(f"{study}: no {Path(results) / study}.nc (run make {study} first)")


def cmd_cube(args) -> int:
    import xarray as xr

    from pipeline.studies.hook import study_cube

    _study_files(args.results, args.study)
    for study in args.study:
        path = study_cube(study, args.results)
        with xr.open_dataset(path) as ds:
            mx = ds["bk_max_angle"].values
            msg = (
                f"{path}: {mx.size} runs, max buckling angle {mx.min():.3g}..{mx.max():.3g} degree, "
                f"returned within 1 degree: {int((ds['bk_returned'].values == 1).sum())}/{mx.size}, "
                f"run wall time {ds.attrs['hook_study_total_wall_time_s']:.0f} s"
            )
            print(msg)
            if "fit_m_relax" in ds:
                for m, lo, hi in zip(
                    ds.fit_m_relax.values.ravel(),
                    ds.fit_m_relax_lo.values.ravel(),
                    ds.fit_m_relax_hi.values.ravel(),
                    strict=False,
                ):
                    print(f"  max angle ~ a_relax^m: m = {m:.3g} [{lo:.3g}, {hi:.3g}] (paper: -1)")
            if "a_load_threshold" in ds:
                for ar, th, st in zip(
                    ds.hook_a_relaxed.values,
                    ds.a_load_threshold.values,
                    ds.a_load_threshold_status.values,
                    strict=False,
                ):
                    print(f"  a_relax {ar:.3g}: threshold a_load {th:.3g} ({st})")
    return 0


def cmd_fig6(args) -> int:
    from pipeline.studies.hook import fig6_figure, run_fig6

    checks.out_file(args.figure + ".png", "--figure")
    if args.figure_only:
        if not Path(args.out).is_file():
            raise ConfigError(f"--out {args.out}: no such file to redraw from")
    else:
        checks.out_file(args.out)
        if not Path(args.scene).is_file():
            raise ConfigError(f"--scene {args.scene}: no such file")
        out = run_fig6(args.scene, args.out, args.set)
        print(f"{out}: Fig. 6 run")
    print(f"{fig6_figure(args.out, args.figure)}: figure (+ .pdf)")
    return 0


def cmd_figure(args) -> int:
    from pipeline.studies.hook import fig7_figure, fig8_figure
    from pipeline.studies.hook_bifurcation import diagram_figure

    checks.in_dir(args.results, "--results")
    checks.out_dir(Path(args.results) / "figures", "--results")
    for f in args.which:
        fn = {"fig7": fig7_figure, "fig8": fig8_figure, "diagram": diagram_figure}[f]
        print(f"{fn(args.results)}: figure (+ .pdf)")
    return 0


def _lengths(text: str) -> tuple[int, ...]:
    """'2..13' or '2,3,5': hook lengths in segments (>= 1)."""
    try:
        if ".." in text:
            a, b = text.split("..")
            out = tuple(range(int(a), int(b) + 1))
        else:
            out = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(f"--lengths {text!r}: give N..M or N1,N2,... (hook segments)") from None
    if not out or min(out) < 1:
        raise ConfigError(f"--lengths {text!r}: need at least one length, each >= 1 segment")
    return out


def cmd_thresholds(args) -> int:
    from pipeline.studies.hook_bifurcation import thresholds_study

    checks.out_file(args.out)
    lengths = _lengths(args.lengths)
    lo, hi = (args.range if args.range else (None, None))
    if args.workers is not None:
        checks.at_least(args.workers, 1, "--workers")
    out = thresholds_study(args.scene, args.out, lengths, args.set, lo, hi,
                           omega=not args.no_omega, resolution=not args.no_resolution,
                           scheduler=args.scheduler, workers=args.workers)
    print(f"{out}: written")
    return 0


def cmd_branch(args) -> int:
    from pipeline.studies.hook_bifurcation import branch_study

    checks.out_file(args.out)
    checks.at_least(args.steps, 8, "--steps")
    out = branch_study(args.scene, args.out, args.set, args.lo, args.hi, steps=args.steps,
                       max_orbits=args.max_orbits, floquet_every=args.floquet_every,
                       angle_max=args.angle_max)
    print(f"{out}: written")
    return 0


def cmd_length_branches(args) -> int:
    from pipeline.studies.hook_bifurcation import length_branches_study

    checks.in_dir(args.results, "--results")
    if args.workers is not None:
        checks.at_least(args.workers, 1, "--workers")
    checks.within(args.angle_max, 0.0, 180.0, "--angle-max")
    checks.at_least(args.max_orbits, 1, "--max-orbits")
    out = length_branches_study(args.scene, _lengths(args.lengths), args.results,
                                args.scheduler, args.workers, stored_only=args.stored_only,
                                angle_max=args.angle_max, max_orbits=args.max_orbits)
    print(f"{out}: written")
    return 0


def cmd_diagram(args) -> int:
    from pipeline.studies.hook_bifurcation import diagram_study

    checks.in_dir(args.results, "--results")
    checks.out_dir(Path(args.results) / "figures", "--results")
    if args.workers is not None:
        checks.at_least(args.workers, 1, "--workers")
    checks.positive(args.hi_512, "--hi-512")
    out = diagram_study(args.scene, args.results, args.scheduler, args.workers, args.hi_512)
    print(f"{out}: written")
    return 0


def cmd_protocol(args) -> int:
    from pipeline.studies.hook_bifurcation import protocol_study

    checks.out_file(args.out)
    for path, opt in ((args.run, "--run"), (args.branch, "--branch")):
        if not Path(path).is_file():
            raise ConfigError(f"{opt} {path}: no such file")
    out = protocol_study(args.run, args.branch, args.out)
    print(f"{out}: written")
    return 0


def cmd_validate(args) -> int:
    from pipeline.studies.hook_bifurcation import validate_study

    checks.out_file(args.out)
    checks.within(args.frac, 0.0, 0.5, "--frac")
    out = validate_study(args.branch, args.index, args.frac, args.steps, args.integrator,
                         args.rtol, args.t_max, args.out, along=args.along)
    print(f"{out}: written")
    return 0


def register(sub) -> None:
    """Add the hook-study subcommands to the `whirl` parser's subparsers `sub`."""
    from pipeline.studies.hook import STUDIES

    c = sub.add_parser(
        "hook-cube", help="add buckling series/metrics/fit/threshold to results/<study>.nc"
    )
    c.add_argument("study", nargs="+", choices=sorted(STUDIES))
    c.add_argument("--results", default="results")
    c.set_defaults(func=cmd_cube)
    f6 = sub.add_parser(
        "hook-fig6", help="run the Fig. 6 scene (CW -> CCW) and draw results/figures/fig6"
    )
    f6.add_argument("--scene", default="sweeps/scenes/vibrio_fig6.toml")
    f6.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    f6.add_argument("--out", default="results/fig6.nc")
    f6.add_argument("--figure", default="results/figures/fig6")
    f6.add_argument("--figure-only", action="store_true", help="redraw from the stored run")
    f6.set_defaults(func=cmd_fig6)
    fg = sub.add_parser(
        "hook-figure", help="draw results/figures/fig7 and/or fig8 from the study cubes"
    )
    fg.add_argument("which", nargs="+", choices=("fig7", "fig8", "diagram"),
                    help="diagram: Figs. 7b/8b as the bifurcation diagram (issue 30, "
                    "results/figures/hook-diagram, from hook-branch.nc and hook-thresholds.nc)")
    fg.add_argument("--results", default="results")
    fg.set_defaults(func=cmd_figure)
    from pipeline.studies.hook_bifurcation import (
        BRANCH_512_OUT,
        BRANCH_LENGTHS,
        BRANCH_OUT,
        BRANCH_RANGE,
        BRANCH_STEPS,
        DIAGRAM_HI_512,
        LENGTH_ANGLE_MAX,
        PROTOCOL_OUT,
        SCENE,
        THRESHOLDS_OUT,
        VALIDATION_OUT,
    )

    th = sub.add_parser(
        "hook-thresholds", help="Hopf points of twirling in a_relax per hook length and in omega"
    )
    th.add_argument("--scene", default=str(SCENE))
    th.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    th.add_argument("--lengths", default="2..13", help="hook lengths in segments: N..M or N1,N2")
    th.add_argument("--range", nargs=2, type=float, metavar=("LO", "HI"),
                    help="one a_relax range (g um^3/s^2) for every length (default: a factor 4 "
                    "about 1.5 x Greenhill's M_t L_h / 2 pi)")
    th.add_argument("--no-omega", action="store_true", help="skip the Hopf point in omega")
    th.add_argument("--no-resolution", action="store_true", help="skip the ds/2 check")
    th.add_argument("--out", default=str(THRESHOLDS_OUT))
    th.add_argument("--scheduler", default=None, metavar="ADDR",
                    help="address of an existing Dask scheduler (default: "
                    "$DASK_SCHEDULER_ADDRESS, else a LocalCluster)")
    th.add_argument("--workers", type=int, default=None, metavar="N",
                    help="LocalCluster worker processes (default: 2; 1: in turn, here)")
    th.set_defaults(func=cmd_thresholds)
    hb = sub.add_parser("hook-branch", help="the buckled branch from the HB in a_relax")
    hb.add_argument("--scene", default=str(SCENE))
    hb.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    hb.add_argument("--lo", type=float, default=BRANCH_RANGE[0])
    hb.add_argument("--hi", type=float, default=BRANCH_RANGE[1])
    hb.add_argument("--steps", type=int, default=BRANCH_STEPS, help="flow steps per period")
    hb.add_argument("--max-orbits", type=int, default=80)
    hb.add_argument("--floquet-every", type=int, default=2)
    hb.add_argument("--angle-max", type=float, default=90.0,
                    help="end where the orbit's largest axis angle passes this (degree)")
    hb.add_argument("--out", default=str(BRANCH_OUT))
    hb.set_defaults(func=cmd_branch)
    dg = sub.add_parser("hook-diagram",
                        help="the whole hook diagram: thresholds, the branch and its 512-step "
                        "continuation as Dask tasks, then the figure")
    dg.add_argument("--scene", default=str(SCENE))
    dg.add_argument("--hi-512", type=float, default=DIAGRAM_HI_512,
                    help="a_relax where the 512-step continuation stops (g um^3/s^2)")
    from pipeline.cli.maps import _cluster_options

    _cluster_options(dg, "2")
    dg.set_defaults(func=cmd_diagram)
    lb = sub.add_parser("hook-length-branches",
                        help="the buckled branch at each hook length (Fig. 8b as a diagram)")
    lb.add_argument("--scene", default=str(SCENE))
    lb.add_argument("--lengths", default=",".join(str(n) for n in BRANCH_LENGTHS),
                    help="hook lengths in segments besides the paper's 3: N..M or N1,N2")
    _cluster_options(lb, "2")
    lb.add_argument("--angle-max", type=float, default=LENGTH_ANGLE_MAX,
                    help="each branch ends past this largest axis angle (degree)")
    lb.add_argument("--max-orbits", type=int, default=40, help="orbits per branch at most")
    lb.add_argument("--stored-only", action="store_true",
                    help="only the summary cube, from the stored branches")
    lb.set_defaults(func=cmd_length_branches)
    pr = sub.add_parser("hook-protocol",
                        help="the Fig. 6 run's relaxed phase against twirling's basin edge")
    pr.add_argument("--run", default="results/fig6.nc", help="the Fig. 6 run (full output)")
    pr.add_argument("--branch", default=str(BRANCH_512_OUT),
                    help="branch cube with an orbit at the run's a_relax")
    pr.add_argument("--out", default=str(PROTOCOL_OUT))
    pr.set_defaults(func=cmd_protocol)
    va = sub.add_parser("hook-validate", help="+-1 % time-domain check of one branch orbit")
    va.add_argument("--branch", default=str(BRANCH_OUT))
    va.add_argument("--index", type=int, default=None,
                    help="orbit index (default: the unstable one with the largest multiplier)")
    va.add_argument("--frac", type=float, default=0.01)
    va.add_argument("--steps", type=int, default=4 * BRANCH_STEPS)
    va.add_argument("--integrator", default="rosw")
    va.add_argument("--rtol", type=float, default=1e-6)
    va.add_argument("--t-max", type=float, default=0.15)
    va.add_argument("--along", choices=("deviation", "floquet"), default="deviation",
                    help="perturb by +-frac x the orbit's deviation from twirling, or by "
                         "frac |deviation| along its unstable Floquet direction")
    va.add_argument("--out", default=str(VALIDATION_OUT))
    va.set_defaults(func=cmd_validate)
