"""The `whirl` command line.

Errors in the input (a bad scene, a bad --set, a missing file) end with exit
code 2 and one line on stderr, and write no file.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from solver.config import ConfigError

# The command groups, in the order `whirl --help` lists them: pipeline/cli/<group>.py each
# has register(subparsers).
COMMAND_GROUPS = ("scene", "integration", "bifurcation", "sweep", "reproduce", "hook", "branch",
                  "maps")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit code 2
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="whirl", description="Rotating elastic helix in Stokes flow.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    # Each command group registers its subcommands (one module per group).
    for group in COMMAND_GROUPS:
        importlib.import_module(f"pipeline.cli.{group}").register(sub)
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
