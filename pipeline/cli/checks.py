"""Checks of the command line's output paths and option ranges, made before any work starts.

Each check raises solver.config.ConfigError with one line naming the option, which
`whirl` turns into exit code 2 on stderr: a bad --out or --krylov must not cost a
simulation first (issue 31).

- ``out_file(path, opt)``: a file the command will write (atomically, its missing folders
  made): it must not be an existing folder, and the nearest existing folder above it must
  be a folder (not a file) that this user may write into.
- ``out_dir(path, opt)``: a folder the command writes into (made if missing): an existing
  one must be a writable folder; a missing one is checked like ``out_file``'s parents.
- ``in_dir(path, opt)``: a folder the command reads: it must exist.
- ``at_least(value, low, opt)``, ``positive(value, opt)``, ``within(value, lo, hi, opt)``:
  a number's range (``None`` passes: the option's default applies).
- ``positive_list(text, opt)``: a comma-separated list of positive numbers.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from solver.config import ConfigError


def _writable_ancestor(path: Path, opt: str) -> None:
    """The nearest existing folder above path is a folder this user can write into."""
    for parent in path.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise ConfigError(f"{opt} {path}: {parent} is a file, not a folder")
            if not os.access(parent, os.W_OK | os.X_OK):
                raise ConfigError(f"{opt} {path}: folder {parent} is not writable")
            return


def out_file(path, opt: str = "--out") -> Path:
    """The output file `path` checked as the module docstring says; returns it as a Path."""
    if path is None or str(path) == "":
        raise ConfigError(f"{opt}: empty path")
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"{opt} {p}: is a folder")
    if p.exists() and not os.access(p, os.W_OK):
        raise ConfigError(f"{opt} {p}: exists and is not writable")
    _writable_ancestor(p, opt)
    return p


def out_dir(path, opt: str) -> Path:
    """The output folder `path` checked as the module docstring says; returns it as a Path."""
    if path is None or str(path) == "":
        raise ConfigError(f"{opt}: empty path")
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise ConfigError(f"{opt} {p}: is a file, not a folder")
        if not os.access(p, os.W_OK | os.X_OK):
            raise ConfigError(f"{opt} {p}: folder is not writable")
        return p
    _writable_ancestor(p, opt)
    return p


def in_dir(path, opt: str) -> Path:
    """A folder the command reads: it must exist and be a folder."""
    p = Path(path)
    if not p.is_dir():
        raise ConfigError(f"{opt} {p}: no such folder")
    return p


def _finite(value, opt: str) -> float:
    if not math.isfinite(value):
        raise ConfigError(f"{opt} {value}: must be a finite number")
    return value


def at_least(value, low, opt: str):
    """value >= low (counts: --krylov, --k, --repeat, --workers)."""
    if value is not None and _finite(value, opt) < low:
        raise ConfigError(f"{opt} {value}: must be at least {low}")
    return value


def positive(value, opt: str):
    """value > 0 (times, tolerances)."""
    if value is not None and not _finite(value, opt) > 0:
        raise ConfigError(f"{opt} {value:g}: must be positive")
    return value


def within(value, lo: float, hi: float, opt: str):
    """lo < value < hi (relative tolerances)."""
    if value is not None and not lo < _finite(value, opt) < hi:
        raise ConfigError(f"{opt} {value:g}: must be in ({lo:g}, {hi:g})")
    return value


def positive_list(text: str, opt: str) -> list[float]:
    """'1,2' -> [1.0, 2.0]; every entry a positive finite number, at least one."""
    parts = [s.strip() for s in str(text).split(",") if s.strip()]
    if not parts:
        raise ConfigError(f"{opt} {text!r}: give at least one number")
    out = []
    for s in parts:
        try:
            v = float(s)
        except ValueError:
            raise ConfigError(f"{opt} {text!r}: {s!r} is not a number") from None
        out.append(positive(v, opt))
    return out
