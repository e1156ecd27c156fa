"""What a scene may ask of this machine: the points count and the memory of its arrays.

A scene beyond the solver's reach is refused before anything is allocated, with one line
naming the key and the limit (a ConfigError), instead of a MemoryError deep inside a run.

- Points: the hydrodynamic pair sum costs ~2.4 ns per (target, source) pair on one core
  (README, Performance), so one right-hand side takes ~2.4e-9 M^2 s: at MAX_POINTS = 20001
  it is ~1 s, and a run needs 1e4-1e6 of them. Beyond that no integrator here finishes.
- Memory (bytes): the per-point arrays of a run (positions, triads, strains, loads, the
  (15, M) source buffer: ~110 doubles per point) plus, with ``output.full``, 12 doubles per
  point and output time; and, when a dense Jacobian is needed (an implicit integrator, the
  steady states and spectra of solver.bifurcation), 3 (6 M)^2 doubles (the matrix, its LU
  factors, one work copy). The sum must fit in MEMORY_FRACTION of the physical memory
  (or WHIRL_MEMORY_LIMIT, in bytes, when set).
"""

from __future__ import annotations

import math
import os

MAX_POINTS = 20001
MEMORY_FRACTION = 0.5
DOUBLES_PER_POINT = 110
PAIR_SECONDS = 2.4e-9  # one (target, source) pair of the Stokeslet sum, one core (make bench)


def memory_budget() -> float:
    """Bytes a single run may use: WHIRL_MEMORY_LIMIT, else half the physical memory."""
    env = os.environ.get("WHIRL_MEMORY_LIMIT")
    if env:
        return float(env)
    try:
        return MEMORY_FRACTION * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # not POSIX: assume 8 GiB
        return MEMORY_FRACTION * 8 * 2**30


def dense_jacobian_bytes(n_points: int) -> float:
    """3 (6 M)^2 float64: the Jacobian over (X, phi) of every point, its LU and a copy."""
    return 3.0 * (6.0 * n_points) ** 2 * 8.0


def run_bytes(n_points: int, n_outputs: int, full: bool) -> float:
    """Per-point arrays of a run, plus the stored states with output.full."""
    b = DOUBLES_PER_POINT * 8.0 * n_points
    if full:
        b += 12 * 8.0 * n_points * n_outputs
    return b


def _gib(b: float) -> str:
    return f"{b / 2**30:.3g} GiB"


def _size_key(scene) -> str:
    """The key that made the rod large: the finest ds or the longest length."""
    from .config import Rod

    ref = Rod()
    rod = scene.rod
    by_ds = ref.ds / rod.ds
    by_len = (rod.filament_length + rod.hook_length) / (ref.filament_length + ref.hook_length)
    return "rod.ds" if by_ds >= by_len else "rod.filament_length"


def check_reach(scene, dense_jacobian: bool = False) -> None:
    """Raise ConfigError (one line naming the key and the limit) when the scene is too large."""
    from .config import ConfigError

    rod = scene.rod
    M = scene.n_points
    key = _size_key(scene)
    if M > MAX_POINTS:
        rhs_s = PAIR_SECONDS * float(M) ** 2
        raise ConfigError(
            f"{key}: the rod has {M:.3g} points (L = {rod.filament_length + rod.hook_length:g} um, "
            f"ds = {rod.ds:g} um); the solver's reach is {MAX_POINTS} points (one right-hand side "
            f"would take ~{rhs_s:.3g} s)"
        )
    n_out = int(math.floor(scene.time.t_end / scene.time.output_interval)) + 2
    need = run_bytes(M, n_out, scene.output.full)
    what = "its arrays"
    if scene.output.full and need > memory_budget():
        key = "output.full"
        what = f"{n_out} stored states"
    if dense_jacobian:
        need += dense_jacobian_bytes(M)
        what = "its dense Jacobian (6M)^2 with LU"
    budget = memory_budget()
    if need > budget:
        raise ConfigError(
            f"{key}: {M} points need ~{_gib(need)} for {what}, more than the "
            f"{_gib(budget)} allowed (half the memory, or WHIRL_MEMORY_LIMIT)"
        )
