"""netCDF output of single runs (CF-style units and long_name on every variable).

Files are written to a temporary name in the target folder and renamed, so a
killed run never leaves a partial file behind.
"""

from __future__ import annotations

import json
import os
import socket
import tempfile
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import xarray as xr

from solver.observables import OBSERVABLES
from solver.version import code_version

FORMAT_VERSION = "whirl-run-1"


def provenance(scene) -> dict:
    """What every output file of one scene carries: its resolved configuration (TOML that
    re-runs it), the code version (package + git commit), host, creation time (UTC)."""
    return {
        "code_version": code_version(),
        "host": socket.gethostname(),
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "scene_name": scene.name,
        "config_toml": scene.to_toml(),
        "Conventions": "CF-1.8",
    }


def run_attrs(result) -> dict:
    st = result.stats
    attrs = {
        "format_version": FORMAT_VERSION,
        **provenance(result.scene),
        "status": result.status,
        "reason": result.reason,
        "stop_reason": result.stop_reason,
        "t_stop_s": float(result.t_stop),
        "integrator": result.scene.time.integrator,
        "steps": int(st.steps),
        "rhs_evals": int(st.rhs_evals),
        "rejected_steps": int(st.rejected),
        "jac_builds": int(st.jac_builds),
        "lu_factorizations": int(st.lu_factorizations),
        "linear_solves": int(st.linear_solves),
        "krylov_iters": int(st.krylov_iters),
        "dt_min_s": float(st.dt_min) if st.steps else np.nan,
        "dt_max_s": float(st.dt_max) if st.steps else np.nan,
        "error_estimate": float(st.error_estimate),
        "wall_time_s": float(result.wall_time_s),
        "linear_setup_s": float(st.linear_setup_s),
        "n_points": int(result.scene.n_points),
        "eps_um": float(result.scene.eps),
    }
    for k, v in result.definitions.items():
        attrs[k] = v
    return attrs


def result_to_dataset(result) -> xr.Dataset:
    """An xarray Dataset of one run: observables over time, optional full state and markers."""
    t = result.time
    data = {}
    for name, (units, long_name) in OBSERVABLES.items():
        v = result.obs[name]
        dims = ("time", "xyz") if v.ndim == 2 else ("time",)
        data[name] = xr.Variable(dims, v, {"units": units, "long_name": long_name})
    coords = {
        "time": xr.Variable("time", t, {"units": "s", "long_name": "simulated time"}),
        "xyz": xr.Variable("xyz", np.array(["x", "y", "z"]), {"long_name": "Cartesian component"}),
    }
    if result.X is not None:
        coords["s"] = xr.Variable(
            "point", result.s, {"units": "um", "long_name": "Lagrangian parameter of the point"}
        )
        data["X"] = xr.Variable(("time", "point", "xyz"), result.X,
                                {"units": "um", "long_name": "positions of the rod's points"})
        data["D"] = xr.Variable(
            ("time", "point", "director", "xyz"), result.D,
            {"units": "1", "long_name": "orthonormal triads (rows D1, D2, D3) at the points"},
        )
        coords["director"] = xr.Variable("director", np.array([1, 2, 3]),
                                         {"long_name": "triad vector index"})
    if result.markers is not None:
        data["markers"] = xr.Variable(
            ("time", "marker", "xyz"), result.markers,
            {"units": "um", "long_name": "positions of the passive fluid markers"},
        )
    return xr.Dataset(data, coords=coords, attrs=run_attrs(result))


def write_atomic(ds: xr.Dataset, path: str | Path) -> Path:
    """Write ds to path through a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    try:
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; shared result folders need the umask
        ds.to_netcdf(tmp, engine="netcdf4")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_json_atomic(obj: dict, path: str | Path) -> Path:
    """Write obj as indented JSON to path through a temporary file and a rename (values JSON
    does not know, such as numpy floats, as float)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(obj, indent=1, default=float) + "\n")
    tmp.replace(path)
    return path
