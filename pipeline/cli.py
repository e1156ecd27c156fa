"""The `whirl` command line.

Errors in the input (a bad scene, a bad --set, a missing file) end with exit
code 2 and one line on stderr, and write no file.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from solver.config import ConfigError


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit code 2
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


class Progress:
    """Progress line on a terminal (stderr) for work that lasts more than a few seconds."""

    def __init__(self, label: str, delay_s: float = 2.0, stream=None):
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.active = self.stream.isatty()
        self.t0 = time.perf_counter()
        self.delay = delay_s
        self.shown = False

    def __call__(self, done: float, total: float, unit: str = "s"):
        if not self.active:
            return
        el = time.perf_counter() - self.t0
        if el < self.delay:
            return
        frac = done / total if total else 1.0
        eta = el * (1 - frac) / frac if frac > 0 else float("nan")
        self.stream.write(
            f"\r{self.label}: {done:.4g}/{total:.4g} {unit} ({100 * frac:5.1f} %), "
            f"elapsed {el:6.1f} s, left ~{eta:6.1f} s "
        )
        self.stream.flush()
        self.shown = True

    def close(self):
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()


def cmd_run(args) -> int:
    from solver.config import load_scene
    from solver.run import simulate

    from .store import result_to_dataset, write_atomic

    scene = load_scene(args.scene, args.set)
    out = Path(args.out) if args.out else Path("results") / "runs" / f"{scene.name}.nc"
    if out.exists() and out.is_dir():
        raise ConfigError(f"--out {out}: is a folder")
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


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="whirl", description="Rotating elastic helix in Stokes flow.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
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
    # Commands of the other areas register themselves (one module per area).
    from . import cli_hook, cli_integration, cli_reproduce, cli_sweep

    cli_integration.register(sub)
    cli_sweep.register(sub)
    cli_reproduce.register(sub)
    cli_hook.register(sub)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ConfigError as exc:
        sys.stderr.write(f"whirl: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("whirl: interrupted; no output written\n")
        return 130
    except Exception as exc:  # a bug, not bad input: one line, the traceback on request
        if os.environ.get("WHIRL_DEBUG"):
            raise
        sys.stderr.write(
            f"whirl: internal error: {type(exc).__name__}: {exc} (set WHIRL_DEBUG=1 for the "
            "traceback; please report it)\n"
        )
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
