"""The Python API: what a notebook imports to load a scene, run it, sweep it and read cubes.

    from pipeline import api

    scene = api.scene("sweeps/scenes/coarse.toml", {"motor.frequency": 800, "time.t_end": 0.002})
    run = api.run(scene)                      # xarray.Dataset, the same as `whirl run` writes
    run.axis_angle.plot()                     # degree against time (s)

    sweep = api.load_sweep("sweeps/smoke-grid.toml")
    cube = api.sweep(sweep, client=client)    # on a given dask.distributed Client
    api.select(cube, omega=600.0)             # one point by its coordinate values

Every function takes and returns plain objects (Scene, xarray.Dataset); bad input raises
``solver.config.ConfigError`` with the one-line message that the command line prints.
Nothing here writes a file unless it is given a path (``out=``); files are written
atomically (temporary name, then rename).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from solver.config import ConfigError, Scene, apply_overrides, read_toml, scene_from_dict

__all__ = ["ConfigError", "scene", "run", "modes", "hopf", "hopf_curve", "load_sweep", "sweep",
           "open_cube", "select"]


def _as_overrides(overrides: dict[str, Any] | None) -> list[str]:
    """{"motor.frequency": 800} -> ["motor.frequency=800"] (values in TOML syntax)."""
    from solver.config import _toml_value

    return [f"{k}={_toml_value(v)}" for k, v in (overrides or {}).items()]


def scene(source: str | Path | Scene | dict | None = None,
          overrides: dict[str, Any] | None = None) -> Scene:
    """A validated Scene from a TOML file, a dict of sections, another Scene or the defaults
    (the Table I helix at 1500 Hz), with ``{"section.key": value}`` overrides applied.

    Units are those of ``whirl schema`` (um, g, s, Hz)."""
    if isinstance(source, Scene):
        data, name = source.to_dict(), source.name
    elif isinstance(source, dict):
        data, name = dict(source), "scene"
    elif source is None:
        data, name = {}, "scene"
    else:
        data, name = read_toml(source), Path(source).stem
    return scene_from_dict(apply_overrides(data, _as_overrides(overrides)), name=name)


def run(scene_: Scene, out: str | Path | None = None, progress=None):
    """Simulate a scene; return the run as an xarray.Dataset (variables with units and
    long_name, attributes with the resolved configuration, code version and cost).
    progress(t, t_end) is called at every output time; ``out`` also writes the netCDF file."""
    from pipeline.sweeps.store import result_to_dataset, write_atomic
    from solver.run import simulate

    ds = result_to_dataset(simulate(scene_, progress=progress))
    if out is not None:
        write_atomic(ds, out)
    return ds


def modes(scene_: Scene, k: int = 8, start: str = "helix"):
    """The steady state in the motor's frame and its k rightmost eigenvalues and modes, as the
    Dataset that `whirl modes --out` writes (growth_rate 1/s, frequency rad/s, ...)."""
    from pipeline.sweeps.hopf import modes_dataset
    from solver.bifurcation.spectrum import of_steady
    from solver.bifurcation.steady import steady_state

    ss = steady_state(scene_, start=start)
    return modes_dataset(ss, of_steady(ss, k=k))


def hopf(scene_: Scene, key: str = "motor.frequency", guess: float | None = None,
         rtol: float = 1e-5):
    """The Hopf point in `key` (solver.bifurcation.hopf.HopfPoint: omega_hb, crossing and
    precession frequencies, growth_slope, lyapunov, criticality, residual, costs)."""
    from solver.bifurcation.hopf import hopf_point

    return hopf_point(scene_, key=key, guess=guess, rtol=rtol)


def hopf_curve(spec, client=None, scheduler: str | None = None, workers: int | None = None,
               results: str | Path = "results", out: str | Path | None = None):
    """The Hopf curves omega_HB(p) of a ``mode = "continuation"`` sweep file (a path or
    ``load_sweep``'s result) as their cube (pipeline.sweeps.curve_cube: p as the variable
    named by its short name, omega_hb in Hz, lyapunov with lyapunov_error, criticality, fits).

    Like ``sweep``: runs on ``client``, else ``scheduler``, else a LocalCluster of
    ``workers``; each point is stored under results/<sweep>/curve/ as it is computed and a
    second call resumes. A cube file already written (``whirl map``) opens with
    ``open_cube``."""
    from pipeline.sweeps.curve import run_map
    from pipeline.sweeps.curve_cube import build_curve_cube
    from pipeline.sweeps.store import write_atomic

    if isinstance(spec, (str, Path)):
        spec = load_sweep(spec)
    if spec.mode != "continuation":
        raise ConfigError(f'{spec.path}: sweep.mode is "{spec.mode}"; hopf_curve needs '
                          '"continuation"')
    cube = build_curve_cube(spec, run_map(spec, scheduler=scheduler, workers=workers,
                                          client=client, results=results))
    if out is not None:
        write_atomic(cube, out)
    return cube


def load_sweep(path: str | Path):
    """A validated sweep file (every run's scene is checked before anything runs)."""
    from pipeline.sweeps.spec import load_sweep as _load

    return _load(path)


def sweep(spec, client=None, scheduler: str | None = None, workers: int | None = None,
          results: str | Path = "results", out: str | Path | None = None):
    """Run a sweep (a path or ``load_sweep``'s result) and return its result cube.

    ``client``: a dask.distributed Client to run on; else ``scheduler`` (an address), else a
    LocalCluster with ``workers`` workers. Runs are stored under results/<sweep>/runs as they
    finish and reused by the next call (a killed sweep resumes)."""
    from pipeline.sweeps.cube import build_cube
    from pipeline.sweeps.execute import run_sweep
    from pipeline.sweeps.store import write_atomic

    if isinstance(spec, (str, Path)):
        spec = load_sweep(spec)
    if spec.mode == "continuation":
        return hopf_curve(spec, client=client, scheduler=scheduler, workers=workers,
                          results=results, out=out)
    outcome = run_sweep(spec, scheduler=scheduler, workers=workers, client=client, results=results)
    cube = build_cube(spec, outcome)
    if out is not None:
        write_atomic(cube, out)
    return cube


def open_cube(path: str | Path):
    """A result cube (results/<study>.nc) read into memory, the file closed."""
    from pipeline.sweeps.query import open_cube as _open

    with _open(path) as ds:
        ds.load()
    return ds


def select(cube, **where):
    """The points of a cube at the given coordinate values, e.g. select(cube, a=0.005,
    omega=1039.0) (relative tolerance 1e-5, as `whirl query --where`)."""
    from pipeline.sweeps.query import select as _select

    return _select(cube, {k: float(v) if isinstance(v, (int, float)) else v
                          for k, v in where.items()})
