"""Code version recorded in every output (the package version plus the git commit, with
``.dirty`` when tracked files outside results/ have uncommitted changes and ``.dirty.allow-dirty`` when a make
target was told ALLOW_DIRTY=1, i.e. WHIRL_ALLOW_DIRTY is set), and the machine that outputs
with wall times record beside it."""

from __future__ import annotations

import functools
import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    try:
        base = metadata.version("whirl")
    except metadata.PackageNotFoundError:
        base = "0+unknown"
    root = Path(__file__).resolve().parent.parent
    try:
        commit = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"],
            capture_output=True, text=True, timeout=5,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no", "--",
             ".", ":(exclude)results"],  # outputs are not code: a target writing two of
                                          # them must not call the second one's code dirty
            capture_output=True, text=True, timeout=5,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit, dirty = "", ""
    if commit:
        # a dirty tree written on purpose (make ... ALLOW_DIRTY=1 exports WHIRL_ALLOW_DIRTY)
        allowed = ".allow-dirty" if dirty and os.environ.get("WHIRL_ALLOW_DIRTY") else ""
        return f"{base}+g{commit}{'.dirty' if dirty else ''}{allowed}"
    return base


def _caches(cpu: Path) -> list[str]:
    """'L2 1024K' etc. for CPU 0 from Linux sysfs, with the CPUs that share each level
    ('L3 32768K shared by CPUs 0-1'); [] where sysfs has no cache description."""
    out = []
    for index in sorted(cpu.glob("cache/index*")):
        try:
            level, kind, size, shared = (
                (index / f).read_text().strip() for f in ("level", "type", "size", "shared_cpu_list"))
        except OSError:
            continue
        if kind == "Instruction":
            continue
        name = f"L{level}{'d' if kind == 'Data' else ''} {size}"
        out.append(name + (f" shared by CPUs {shared}" if shared not in ("0", "") else ""))
    return out


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def _blas() -> list[str]:
    """The BLAS libraries loaded (threadpoolctl): 'openblas 0.3.30 SkylakeX kernels'."""
    try:
        from threadpoolctl import threadpool_info
    except ImportError:  # pragma: no cover - a dependency
        return []
    seen = []
    for lib in threadpool_info():
        if lib.get("user_api") != "blas":
            continue
        name = f"{lib.get('internal_api', '?')} {lib.get('version') or ''}".strip()
        if lib.get("architecture"):
            name += f" {lib['architecture']} kernels"
        if name not in seen:
            seen.append(name)
    return seen


@functools.lru_cache(maxsize=1)
def machine() -> str:
    """The host in one line, for outputs whose wall times it sets (the accuracy report, make
    bench): CPU model, logical CPUs, the data caches of CPU 0 (Linux sysfs) and the BLAS
    libraries loaded. Ratios of wall times depend on it as well as absolute times: rosw's
    solves and factorisations read megabytes of matrices through BLAS kernels chosen for the
    CPU, euler only the rod's state, so the caches and the BLAS build weigh on one and not the
    other."""
    import numpy  # noqa: F401 - loads numpy's BLAS so that threadpoolctl sees it
    import scipy.linalg  # noqa: F401 - rosw's BLAS / LAPACK come from scipy's copy

    parts = [_cpu_model(), f"{os.cpu_count() or '?'} logical CPUs"]
    parts += _caches(Path("/sys/devices/system/cpu/cpu0"))
    parts += _blas()
    return "; ".join(parts)
