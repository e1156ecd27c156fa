"""`whirl` subcommands of the reproduction (paper Figs. 2-5, REPRODUCTION.md)."""

from __future__ import annotations


def cmd_fig2(args) -> int:
    from pipeline.cli import checks
    from pipeline.studies.whirling import fig2_figure, fig2_runs

    checks.positive(args.t_end, "--t-end")
    if not args.figure_only:
        for p in fig2_runs(t_end=args.t_end):
            print(f"{p}: run written")
    for p in fig2_figure(animate=not args.no_animation):
        print(f"{p}: figure")
    return 0


def cmd_figures(args) -> int:
    from pipeline.studies.whirling import all_figures

    for p in all_figures():
        print(f"{p}: figure")
    return 0


def cmd_report(args) -> int:
    from pipeline.studies.whirling import write_reproduction

    print(f"{write_reproduction()}: written")
    return 0


def register(sub) -> None:
    f = sub.add_parser("fig2", help="paper Fig. 2: the whirling scene at 1400 and 1500 Hz")
    f.add_argument("--t-end", type=float, default=0.3,
                   help="simulated time per run (s; default 0.3, the committed runs)")
    f.add_argument("--figure-only", action="store_true", help="redraw from stored runs")
    f.add_argument("--no-animation", action="store_true", help="skip the GIF animations")
    f.set_defaults(func=cmd_fig2)
    g = sub.add_parser("figures", help="redraw every reproduction figure from stored results")
    g.set_defaults(func=cmd_figures)
    r = sub.add_parser("reproduction-report", help="write results/REPRODUCTION.md from the cubes")
    r.set_defaults(func=cmd_report)
