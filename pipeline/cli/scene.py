"""`whirl` subcommands of one scene: run, integrators, schema."""

from __future__ import annotations

from pathlib import Path

from pipeline.cli import checks
from pipeline.cli.progress import Progress


def cmd_run(args) -> int:
    from pipeline.sweeps.store import result_to_dataset, write_atomic
    from solver.config import load_scene
    from solver.run import simulate

    if args.out is not None:
        checks.out_file(args.out)
    scene = load_scene(args.scene, args.set)
    out = checks.out_file(args.out or Path("results") / "runs" / f"{scene.name}.nc")
    from solver.integrators.step_limit import preflight

    preflight(scene)  # reports |lambda|max; refuses euler above its dt limit (issue 3)
    prog = Progress(f"whirl run {scene.name}")
    try:
        result = simulate(scene, progress=prog)
    finally:
        prog.close()
    write_atomic(result_to_dataset(result), out)
    st = result.stats
    msg = (
        f"{out}: status {result.status}{' (' + result.reason + ')' if result.reason else ''}, "
        f"t = {result.t_stop:.4g} s, {st.steps} steps, {st.rhs_evals} RHS, "
        f"wall {result.wall_time_s:.2f} s"
    )
    print(msg)
    return 0


def cmd_integrators(args) -> int:
    from solver.integrators import describe

    for line in describe():
        print(line)
    return 0


def cmd_schema(args) -> int:
    from solver.config import describe_schema

    print(describe_schema())
    return 0


def register(sub) -> None:
    r = sub.add_parser("run", help="run one scene and write a netCDF file")
    r.add_argument("scene", help="scene TOML file (sweeps/scenes/*.toml)")
    r.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a scene key (TOML syntax for the value); repeatable")
    r.add_argument("--out", help="output netCDF file (default results/runs/<scene>.nc)")
    r.set_defaults(func=cmd_run)
    i = sub.add_parser("integrators", help="list the time integrators")
    i.set_defaults(func=cmd_integrators)
    s = sub.add_parser("schema", help="print every scene key with its default and unit")
    s.set_defaults(func=cmd_schema)
