"""Execution of a sweep on Dask: one task per run, stored at once, resumable.

- Cluster: a ``distributed.LocalCluster`` with one worker process per core and one
  thread each (the Numba kernels are single-threaded), or an existing cluster given
  by ``--scheduler tcp://HOST:PORT`` or the ``DASK_SCHEDULER_ADDRESS`` variable.
- Store: every finished run is written at once, atomically (temp file + rename),
  to ``results/<sweep>/runs/<hash>.nc``; the hash covers the run's resolved
  configuration, the classifier settings and the code version. A rerun of the sweep
  reads what is there and submits only the rest, so a killed sweep resumes.
  Failed runs (an exception in the solver, divergence) are stored with their label.
- Worker deaths: a worker that dies mid-run is replaced (nanny) and its run is
  rescheduled by Dask; a run that kills ``allowed_failures + 1`` workers ends with
  ``KilledWorker`` and is stored as ``failed`` (not retried forever). Exceptions
  escaping a task are retried once (``retries=1``).
- Numba's on-disk cache: concurrent compilation by several worker processes can
  corrupt the cache (index/data files written at once). The driver compiles the
  kernels once in its own process before any worker starts work, then every worker
  warms up under an exclusive file lock in the cache folder (a WorkerPlugin, so
  workers that a nanny restarts later do the same); workers then only read the
  cache. The warm-up statistics (cache hits/misses per process) go into the cube's
  attributes.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.sweeps.classify import FAILED, LABELS, Classifier, Thresholds, static_floor
from pipeline.sweeps.hopf import hopf_task, read_hopf_summary

# ---- Numba warm-up ----------------------------------------------------------------------


def numba_cache_dir() -> Path:
    import numba

    import solver

    d = numba.config.CACHE_DIR
    path = Path(d) if d else Path(solver.__file__).resolve().parent / "__pycache__"
    path.mkdir(parents=True, exist_ok=True)
    return path


def _dispatcher_stats() -> tuple[int, int]:
    from numba.core.registry import CPUDispatcher

    hits = misses = 0
    for name, mod in list(sys.modules.items()):
        if not (name == "solver" or name.startswith("solver.")) or mod is None:
            continue
        for v in list(vars(mod).values()):
            if isinstance(v, CPUDispatcher):
                st = v.stats
                hits += sum(st.cache_hits.values())
                misses += sum(st.cache_misses.values())
    return hits, misses


def warm_numba(lock: bool = True) -> dict:
    """Compile (or load from the cache) every kernel of a run, under a file lock.

    Returns where and how: pid, host, cache hits and misses (misses = compilations
    in this process), seconds.
    """
    import socket

    t0 = time.perf_counter()
    cache = numba_cache_dir()
    lockf = open(cache / ".whirl-warm.lock", "w") if lock else None
    try:
        if lockf:
            fcntl.flock(lockf, fcntl.LOCK_EX)
        from solver.config import scene_from_dict
        from solver.run import simulate

        scene = scene_from_dict(
            {
                "rod": {"ds": 0.5, "filament_length": 2.0},
                "initial": {"tilt_curvature": 0.05},
                "time": {"t_end": 2e-6, "dt": 1e-6, "output_interval": 1e-6},
            },
            name="warmup",
        )
        simulate(scene)
        from solver.bifurcation.frame import MotorFrame  # the Jacobian kernels (hopf mode)

        frame = MotorFrame(scene)
        frame.jacobian(*frame.initial_state())
        hits, misses = _dispatcher_stats()
    finally:
        if lockf:
            fcntl.flock(lockf, fcntl.LOCK_UN)
            lockf.close()
    return {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "cache_dir": str(cache),
        "hits": hits,
        "misses": misses,
        "seconds": round(time.perf_counter() - t0, 3),
    }


try:
    from distributed.diagnostics.plugin import WorkerPlugin
except ImportError:  # pragma: no cover
    WorkerPlugin = object


class NumbaWarmup(WorkerPlugin):
    """Warm the Numba cache on every worker (also ones started later), one at a time."""

    name = "whirl-numba-warmup"

    def setup(self, worker):
        info = warm_numba(lock=True)
        worker.whirl_warmup = info  # read back by the driver for the record

    def teardown(self, worker):
        pass


def _worker_warmup_info(dask_worker=None):
    return getattr(dask_worker, "whirl_warmup", None)


# ---- one run (a Dask task) ----------------------------------------------------------------


def _clean_attrs(d: dict) -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, bool):
            v = int(v)
        elif v is None:
            v = ""
        elif isinstance(v, (np.floating, np.integer)):
            v = v.item()
        out[k] = v
    return out


def failed_dataset(config_toml: str, why: str, extra: dict):
    import xarray as xr

    from solver.version import code_version

    summary = {
        "label": LABELS[FAILED],
        "label_code": FAILED,
        "label_reason": why,
        "t_decided_s": math.nan,
        "leaning": 0,
        "leaning_confidence": 0.0,
        "growth_rate": math.nan,
        "growth_rate_lo": math.nan,
        "growth_rate_hi": math.nan,
        "trend_confidence": math.nan,
        "tilt_asymptote": math.nan,
        "max_axis_angle": math.nan,
        "crank_frequency": math.nan,
        "status": "failed",
        "reason": why,
        "stop_reason": "",
        "t_stop_s": math.nan,
        "steps": 0,
        "rhs_evals": 0,
        "error_estimate": math.nan,
        "wall_time_s": 0.0,
        "final_axis_angle": math.nan,
        "final_axis_curvature": math.nan,
        "final_tip_radius": math.nan,
        "config_toml": config_toml,
        "code_version": code_version(),
    }
    summary.update(extra)
    ds = xr.Dataset(attrs=_clean_attrs(summary))
    return ds, summary


# attributes of a run file (pipeline.sweeps.store.run_attrs) that a run's summary carries
RUN_ATTR_KEYS = (
    "status",
    "reason",
    "stop_reason",
    "t_stop_s",
    "steps",
    "rhs_evals",
    "error_estimate",
    "wall_time_s",
    "config_toml",
    "code_version",
)


def execute_run(config_toml: str, name: str, thresholds: dict, path: str, extra: dict) -> dict:
    """Run one scene with the classifier, store it at `path` atomically, return its summary.

    A Python exception in the solver is stored as a ``failed`` run (not raised), so
    deterministic failures are not retried.
    """
    from pipeline.sweeps.store import result_to_dataset, write_atomic
    from solver.config import scene_from_toml
    from solver.run import simulate

    try:
        scene = scene_from_toml(config_toml, name=name)
        floor = static_floor(scene) if scene.initial.shape == "helix" else 0.0
        clf = Classifier(Thresholds(**thresholds), t_max=scene.time.t_end, floor=floor)
        result = simulate(scene, callback=clf.callback)
        summary = clf.summary(result.status, result.reason)
        ds = result_to_dataset(result)
        tip = result.obs["tip"][-1]
        summary.update(
            {
                "final_axis_angle": float(result.obs["axis_angle"][-1]),
                "final_axis_curvature": float(result.obs["axis_curvature"][-1]),
                "final_tip_radius": float(np.hypot(tip[0], tip[1])),
            }
        )
        summary.update(extra)
        ds.attrs.update(_clean_attrs(summary))
        ds.attrs["classify_json"] = json.dumps(thresholds)
        write_atomic(ds, path)
        summary.update({k: ds.attrs[k] for k in RUN_ATTR_KEYS})
    except Exception as exc:  # stored, labelled, not retried
        why = f"exception {type(exc).__name__}: {exc}".replace("\n", " ")
        ds, summary = failed_dataset(config_toml, why, extra)
        ds.attrs["traceback"] = traceback.format_exc()
        from pipeline.sweeps.store import write_atomic

        write_atomic(ds, path)
    return summary


SUMMARY_KEYS = (
    "label",
    "label_code",
    "label_reason",
    "t_decided_s",
    "leaning",
    "leaning_confidence",
    "growth_rate",
    "growth_rate_lo",
    "growth_rate_hi",
    "trend_confidence",
    "tilt_asymptote",
    "max_axis_angle",
    "twirling_floor",
    "crank_frequency",
    "final_axis_angle",
    "final_axis_curvature",
    "final_tip_radius",
    *RUN_ATTR_KEYS,
    "run_hash",
    "horizon_s",
)


def read_summary(path: str | Path) -> dict | None:
    """The summary stored in a run file's attributes (None when unreadable)."""
    import netCDF4

    try:
        with netCDF4.Dataset(path) as nc:
            attrs = {k: nc.getncattr(k) for k in nc.ncattrs()}
    except (OSError, RuntimeError):
        return None
    out = {}
    for k in SUMMARY_KEYS:
        v = attrs.get(k)
        if isinstance(v, np.generic):
            v = v.item()
        out[k] = v
    if attrs.get("whirl_kind") == "hopf":  # a hopf sweep's file (pipeline.sweeps.hopf)
        return read_hopf_summary(attrs)
    if out.get("label_code") is None:
        return None
    return out


# ---- the cluster ---------------------------------------------------------------------------


def gather_named(client, fn, names, args: tuple, key: str, label: str, on_done=None) -> dict:
    """fn(args[0], name, *args[1:]) for each name as one Dask task (key "<key>-<name>"),
    gathered in the order given: {name: result}. on_done(name, result) after each; a task's
    ConfigError comes back as one line "<label> <name>: <message>"."""
    from solver.config import ConfigError

    futs = {n: client.submit(fn, args[0], n, *args[1:], key=f"{key}-{n}", pure=False)
            for n in names}
    out = {}
    for n, f in futs.items():
        try:
            out[n] = f.result()
        except ConfigError as exc:
            raise ConfigError(f"{label} {n}: {exc}") from None
        if on_done is not None:
            on_done(n, out[n])
    return out


@contextlib.contextmanager
def open_client(scheduler: str | None = None, workers: int | None = None, progress=None):
    """A distributed.Client: to `scheduler` (or $DASK_SCHEDULER_ADDRESS), else a LocalCluster."""
    import dask
    from distributed import Client, LocalCluster

    address = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or None
    if address:
        from solver.config import ConfigError

        try:
            client = Client(address, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise ConfigError(f"--scheduler {address}: cannot connect ({exc})") from None
        try:
            yield client
        finally:
            client.close()
        return
    n = workers or os.cpu_count() or 1
    with dask.config.set({"distributed.scheduler.allowed-failures": 2}):
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=40,
        )
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
            cluster.close()


# ---- progress ------------------------------------------------------------------------------


class SweepProgress:
    """One line per finished run on stderr: done / total, elapsed, estimated time left."""

    def __init__(self, name: str, stream=None):
        self.name = name
        self.stream = stream if stream is not None else sys.stderr
        self.t0 = time.perf_counter()
        self.computed = 0
        self.cached = 0
        self.compute_time = 0.0

    def update(self, done: int, total: int, cached: int, last: str = ""):
        el = time.perf_counter() - self.t0
        fresh = max(done - cached, 0)
        left = total - done
        eta = el / fresh * left if fresh else math.nan
        eta_s = f"{eta:.0f} s" if math.isfinite(eta) else "?"
        self.stream.write(
            f"sweep {self.name}: {done}/{total} runs ({cached} stored before), "
            f"elapsed {el:.0f} s, left ~{eta_s}{'  ' + last if last else ''}\n"
        )
        self.stream.flush()


# ---- the driver ------------------------------------------------------------------------------
#
# run_sweep = warm Numba here; open the cluster; warm its workers; start the mode's runs
# (SWEEP_MODES[sweep.mode].start); collect the runs as they finish (each finished run may
# submit more, e.g. the next bisection step); read the workers' record. A new sweep mode
# plugs in as one more SweepMode entry: its Dask task, how its runs start, how many there
# are, and what a finished run feeds.


class _SweepRun:
    """The state of one sweep on a client: the records so far, the bisection states, the
    futures in flight and the counts; submits runs (or reads stored ones) and collects them."""

    def __init__(self, sweep, client, runs_dir: Path, fingerprint: str, prog: SweepProgress):
        from distributed import as_completed

        self.sweep, self.client, self.runs_dir = sweep, client, runs_dir
        self.mode = SWEEP_MODES[sweep.mode]
        self.fingerprint = fingerprint
        self.thresholds = sweep.thresholds.to_dict()
        self.prog = prog
        self.records: list[dict] = []  # one per run: point (dict key->value) + summary
        self.states: list = []  # BisectState per point (bisect mode)
        self.futures: dict = {}  # future -> (point, tag, scene, hash, path)
        self.ac = as_completed()
        self.counts = {"done": 0, "cached": 0}

    def task_options(self, point: dict) -> dict:
        """The settings the mode's task gets besides the scene: the classifier thresholds,
        or (hopf mode) the Hopf search with this point's starting guess."""
        if self.sweep.mode == "hopf":
            return {**self.sweep.hopf.to_dict(), "guess": self.sweep.guess_for(point)}
        return self.thresholds

    def prepare(self, point: dict):
        """The run's scene, hash and run file (runs_dir/<hash>.nc)."""
        from pipeline.sweeps.spec import run_hash

        scene = self.sweep.scene_for(point)
        h = run_hash(scene, _Settings(self.task_options(point)), self.fingerprint)
        return scene, h, self.runs_dir / f"{h}.nc"

    def submit(self, point: dict, tag: int | None) -> dict | None:
        """The stored summary of the run at `point` if its file is readable, else None after
        submitting the mode's task for it (tag: index of its bisection state, or None)."""
        scene, h, path = self.prepare(point)
        if path.exists():
            s = read_summary(path)
            if s is not None:
                self.counts["cached"] += 1
                return s
        extra = {
            "run_hash": h,
            "horizon_s": scene.time.t_end,
            "sweep_name": self.sweep.name,
            "code_fingerprint": self.fingerprint,
        }
        fut = self.client.submit(
            self.mode.task,
            scene.to_toml(),
            self.sweep.name,
            self.task_options(point),
            str(path.resolve()),
            extra,
            key=f"whirl-run-{h}",
            pure=False,
            retries=1,
        )
        self.futures[fut] = (point, tag, scene, h, path)
        self.ac.add(fut)
        return None

    def finished(self, point: dict, tag: int | None, summary: dict) -> None:
        """Record a finished run; a tagged run goes on to the mode's feed (which may submit)."""
        rec = dict(summary)
        rec["point"] = point
        self.records.append(rec)
        self.counts["done"] += 1
        if tag is not None and self.mode.feed is not None:
            self.mode.feed(self, tag, point, summary)

    def collect(self) -> None:
        """Wait for the runs in flight (and those they submit), one progress line each."""
        c = self.counts
        if c["done"]:
            self.prog.update(c["done"], self.mode.total(self), c["cached"], "(stored runs read)")
        for fut in self.ac:
            point, tag, scene, h, path = self.futures.pop(fut)
            try:
                summary = fut.result()
            except Exception as exc:  # KilledWorker, or an exception that escaped twice
                summary = self.store_failed(exc, scene, h, path)
            desc = _point_desc(point)
            self.finished(point, tag, summary)
            self.prog.update(
                c["done"], self.mode.total(self), c["cached"], f"[{desc}: {summary['label']}]"
            )

    def store_failed(self, exc: Exception, scene, h: str, path: Path) -> dict:
        """Store a run whose task failed (not the solver: the worker) as ``failed``; its summary."""
        from pipeline.sweeps.store import write_atomic

        why = f"{type(exc).__name__}: {exc}".replace("\n", " ")
        ds, summary = failed_dataset(
            scene.to_toml(),
            why,
            {"run_hash": h, "horizon_s": scene.time.t_end, "sweep_name": self.sweep.name},
        )
        write_atomic(ds, path)
        summary.update({"run_hash": h, "horizon_s": scene.time.t_end})
        return summary


class _Settings:
    """A task's settings dict as run_hash takes them (an object with to_dict)."""

    def __init__(self, d: dict):
        self.d = d

    def to_dict(self) -> dict:
        return self.d


def _point_desc(point: dict) -> str:
    """A point as short names and values, e.g. ``omega=2000, a=0.05`` (for the progress line)."""
    from pipeline.sweeps.spec import alias

    return ", ".join(
        f"{alias(k)}={v:.4g}" if isinstance(v, float) else f"{alias(k)}={v}"
        for k, v in point.items()
    )


# ---- the modes: how their runs start, how many, what a finished run feeds --------------------


def _start_grid(run: _SweepRun) -> None:
    """Grid mode: submit every point of the grid (stored runs are recorded at once)."""
    for p in run.sweep.points():
        s = run.submit(p, None)
        if s is not None:
            run.finished(p, None, s)


def _total_grid(run: _SweepRun) -> int:
    """Grid mode: one run per point."""
    return len(run.sweep.points())


def _start_bisect(run: _SweepRun) -> None:
    """Bisect mode: one BisectState per point of the other axes, each given its first runs."""
    from pipeline.sweeps.spec import BisectState

    sweep, b = run.sweep, run.sweep.bisect
    for p in sweep.points():
        run.states.append(
            BisectState(
                point=p,
                guess=sweep.guess_for(p),
                rtol=b.rtol,
                factor=b.factor,
                max_runs=b.max_runs,
                seeds=sweep.seeds_for(p),
                lower=b.lower,
                upper=b.upper,
            )
        )
    for i in range(len(run.states)):
        _advance_bisect(run, i)


def _total_bisect(run: _SweepRun) -> int:
    """Bisect mode: the runs the bisections expect so far."""
    return sum(st.expected_runs() for st in run.states)


def _feed_bisect(run: _SweepRun, tag: int, point: dict, summary: dict) -> None:
    """Bisect mode: feed a finished run's outcome to its bisection state, then advance it."""
    from pipeline.sweeps.spec import outcome

    b = run.sweep.bisect
    out = outcome(summary, b.undecided)
    undecided = summary["label"] == "undecided"
    run.states[tag].feed(point[b.key], out, summary.get("run_hash", ""), undecided=undecided)
    _advance_bisect(run, tag)


def _advance_bisect(run: _SweepRun, tag: int) -> None:
    """Submit the next values of bisection `tag`; stored runs among them are fed at once."""
    st = run.states[tag]
    cached = []
    for v in st.next_values():
        point = dict(st.point)
        point[run.sweep.bisect.key] = v
        s = run.submit(point, tag)
        if s is not None:
            cached.append((point, s))
    for point, s in cached:
        run.finished(point, tag, s)  # feeds the state; the last one advances it again


@dataclass(frozen=True)
class SweepMode:
    """How the runs of a sweep mode are executed.

    task: the Dask task of one run, (config_toml, name, thresholds, path, extra) -> summary,
    storing its run file at path; start(run): submits the first runs; total(run): runs
    expected in all so far (progress line); feed(run, tag, point, summary): what a finished
    run of bisection-like state `tag` feeds (None: nothing).
    """

    task: Callable[..., dict]
    start: Callable[[_SweepRun], None]
    total: Callable[[_SweepRun], int]
    feed: Callable[[_SweepRun, int, dict, dict], None] | None = None


SWEEP_MODES = {
    "grid": SweepMode(task=execute_run, start=_start_grid, total=_total_grid),
    "hopf": SweepMode(task=hopf_task, start=_start_grid, total=_total_grid),
    "bisect": SweepMode(
        task=execute_run, start=_start_bisect, total=_total_bisect, feed=_feed_bisect
    ),
}


def _start_workers(client) -> list[dict]:
    """Register the Numba warm-up on every worker; the warm-up records of those there now."""
    client.register_plugin(NumbaWarmup())
    return [v for v in client.run(_worker_warmup_info).values() if v]


def _n_workers(client) -> int:
    """Workers the scheduler knows now (0 when it cannot say)."""
    try:
        return len(client.scheduler_info()["workers"])
    except Exception:  # pragma: no cover
        return 0


def run_sweep(
    sweep,
    scheduler: str | None = None,
    workers: int | None = None,
    client=None,
    results: str | Path = "results",
    stream=None,
) -> dict:
    """Run every run of the sweep (skipping stored ones); returns the records for the cube."""
    from pipeline.sweeps.spec import code_fingerprint
    from solver.version import code_version

    runs_dir = Path(results) / sweep.name / "runs"
    version = code_version()
    fingerprint = code_fingerprint()
    prog = SweepProgress(sweep.name, stream)
    warm_local = warm_numba(lock=True)  # compile once, here, before any worker starts work
    t_start = time.perf_counter()
    ctx = contextlib.nullcontext(client) if client is not None else open_client(scheduler, workers)
    with ctx as cl:
        runs_dir.mkdir(parents=True, exist_ok=True)  # only once a cluster is there
        warm_workers = _start_workers(cl)
        run = _SweepRun(sweep, cl, runs_dir, fingerprint, prog)
        run.mode.start(run)
        run.collect()
        warm_workers = [v for v in cl.run(_worker_warmup_info).values() if v] or warm_workers
        n_workers = _n_workers(cl)
    return {
        "records": run.records,
        "states": run.states,
        "code_version": version,
        "code_fingerprint": fingerprint,
        "wall_time_s": time.perf_counter() - t_start,
        "n_cached": run.counts["cached"],
        "n_computed": run.counts["done"] - run.counts["cached"],
        "numba_warmup": {"driver": warm_local, "workers": warm_workers},
        "n_workers": n_workers,
    }
