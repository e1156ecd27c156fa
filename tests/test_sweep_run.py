"""Sweeps end to end on real Dask clusters: LocalCluster with 2 workers, an external
scheduler and worker, a killed sweep that resumes, a killed worker, the Numba cache."""

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "sweeps" / "scenes" / "coarse.toml"
VENV_BIN = Path(sys.executable).parent


def grid_file(tmp_path, freqs=(300.0, 4000.0), a=(0.05,), t=0.02, early=True, name="tiny"):
    p = tmp_path / f"{name}.toml"
    p.write_text(f"""
[sweep]
scene = "{SCENE}"
mode = "grid"
[axes]
"motor.frequency" = {list(freqs)}
"moduli.a" = {list(a)}
[horizon]
t_ref = {t}
scaling = "fixed"
[classify]
early_stop = {"true" if early else "false"}
""")
    return p


# the tree is edited concurrently: pin the run key's code version within a test
PIN = {"WHIRL_CODE_FINGERPRINT": "test-pinned"}


def whirl(*args, env=None, timeout=300, **kw):
    e = dict(os.environ)
    e.update(PIN)
    e.update(env or {})
    return subprocess.run(
        [sys.executable, "-m", "pipeline.cli.main", *map(str, args)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=e,
        **kw,
    )


def labels(ds):
    codes = dict(
        zip(
            ds["label"].attrs["flag_values"].tolist(),
            ds["label"].attrs["flag_meanings"].split(),
            strict=False,
        )
    )
    return np.vectorize(lambda c: codes[int(c)])(ds["label"].values)


def test_smoke_sweep_on_local_cluster_with_cold_numba_cache(tmp_path):
    """sweeps/smoke.toml end to end on 2 workers, from an empty Numba cache: the driver
    compiles, the workers only load (no concurrent compilation, hence no cache race)."""
    res = tmp_path / "results"
    cache = tmp_path / "numba-cache"
    r = whirl(
        "sweep",
        ROOT / "sweeps" / "smoke.toml",
        "--workers",
        2,
        "--results",
        res,
        env={"NUMBA_CACHE_DIR": str(cache)},
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert "runs (0 stored before)" in r.stderr  # progress lines
    ds = xr.open_dataset(res / "smoke.nc")
    assert dict(ds["label"].sizes)["a"] == 3 and "trial" in ds["label"].dims
    lab = labels(ds)
    om = ds["omega"].values
    for i in range(3):  # the grid seeds: far below twirls, far above overwhirls
        row = {float(o): l for o, l in zip(om[i], lab[i], strict=False) if np.isfinite(o)}
        assert row[250.0] == "twirling" and row[3000.0] == "overwhirling"
    oc = ds["omega_c"].values
    assert np.all(np.isfinite(oc)) and np.all(np.diff(oc) > 0)
    assert np.all(ds["omega_c_lo"].values < oc) and np.all(oc < ds["omega_c_hi"].values)
    m, lo, hi = (float(ds[v]) for v in ("fit_m_a", "fit_m_lo_a", "fit_m_hi_a"))
    assert 0.5 < m < 1.5 and lo < m < hi
    assert ds["fit_m_a"].attrs["paper_m"] == pytest.approx(0.9472)
    for v in ds.variables:
        assert "long_name" in ds[v].attrs and "units" in ds[v].attrs, v
    assert ds.attrs["sweep_toml"] == (ROOT / "sweeps" / "smoke.toml").read_text()
    assert ds.attrs["code_version"] and ds.attrs["n_workers"] == 2
    warm = json.loads(ds.attrs["numba_warmup"])
    assert warm["driver"]["misses"] > 0  # compiled once, in the driver
    assert len(warm["workers"]) == 2
    assert all(w["misses"] == 0 and w["hits"] > 0 for w in warm["workers"])
    assert all(w["cache_dir"] == str(cache) for w in warm["workers"])
    assert (res / "smoke.png").stat().st_size > 1000
    assert len(list((res / "smoke" / "runs").glob("*.nc"))) == int(ds.attrs["runs"])


def test_grid_sweep_kill_and_resume(tmp_path):
    """Kill the sweep process (and its cluster) mid-way; the rerun recomputes nothing stored."""
    sw = grid_file(tmp_path, freqs=(300.0, 400.0, 500.0, 600.0, 700.0, 800.0), t=0.03, early=False)
    res = tmp_path / "results"
    runs = res / "tiny" / "runs"
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "pipeline.cli.main",
            "sweep",
            str(sw),
            "--workers",
            "2",
            "--results",
            str(res),
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
        env={**os.environ, **PIN},
    )
    try:
        t0 = time.time()
        while time.time() - t0 < 120:
            if len(list(runs.glob("*.nc"))) >= 2 or p.poll() is not None:
                break
            time.sleep(0.05)
        assert p.poll() is None, "the sweep finished before it could be killed"
    finally:
        os.killpg(p.pid, signal.SIGKILL)  # the sweep process and its LocalCluster
        p.wait()
    done = {f.name: f.stat().st_mtime_ns for f in runs.glob("*.nc")}
    assert 2 <= len(done) < 6
    assert not (res / "tiny.nc").exists()
    r = whirl("sweep", sw, "--workers", 2, "--results", res, "--no-figure")
    assert r.returncode == 0, r.stderr[-2000:]
    assert (
        "read from" in r.stdout and f"{6 - len(done)} runs computed, {len(done)} read" in r.stdout
    )
    for name, mt in done.items():  # not recomputed
        assert (runs / name).stat().st_mtime_ns == mt
    ds = xr.open_dataset(res / "tiny.nc")
    assert set(labels(ds).ravel()) <= {"twirling", "overwhirling", "undecided"}
    assert int(ds.attrs["runs"]) == 6 and int(ds.attrs["runs_stored_before"]) == len(done)


def test_killed_worker_run_is_retried_and_sweep_completes(tmp_path):

    from pipeline.sweeps.cube import build_cube
    from pipeline.sweeps.execute import open_client, run_sweep
    from pipeline.sweeps.spec import load_sweep

    sweep = load_sweep(grid_file(tmp_path, freqs=(300.0, 500.0, 700.0, 900.0), t=0.03, early=False))
    out = {}
    with open_client(workers=2) as client:
        th = threading.Thread(
            target=lambda: out.update(run_sweep(sweep, client=client, results=tmp_path / "results"))
        )
        th.start()
        killed = None
        t0 = time.time()
        while time.time() - t0 < 120 and killed is None:
            busy = [
                w
                for w, tasks in client.processing().items()
                if any(str(k).startswith("whirl-run-") for k in tasks)
            ]
            if busy:
                time.sleep(0.3)  # mid-run
                pid = client.run(os.getpid, workers=busy[:1])[busy[0]]
                os.kill(pid, signal.SIGKILL)
                killed = pid
            time.sleep(0.05)
        th.join(timeout=240)
        assert killed is not None and not th.is_alive()
    recs = out["records"]
    assert len(recs) == 4
    assert all(r["label"] in ("twirling", "overwhirling", "undecided") for r in recs), [
        r["label_reason"] for r in recs
    ]
    ds = build_cube(sweep, out)
    assert (ds["label"].values >= 0).all()
    assert len(list((tmp_path / "results" / "tiny" / "runs").glob("*.nc"))) == 4


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_external_scheduler_and_worker(tmp_path):
    port = free_port()
    addr = f"tcp://127.0.0.1:{port}"
    logs = open(tmp_path / "dask.log", "w")
    sched = subprocess.Popen(
        [
            str(VENV_BIN / "dask"),
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
            "--no-dashboard",
        ],
        stdout=logs,
        stderr=logs,
        cwd=tmp_path,
    )
    worker = None
    try:
        worker = subprocess.Popen(
            [
                str(VENV_BIN / "dask"),
                "worker",
                addr,
                "--nworkers",
                "1",
                "--nthreads",
                "1",
                "--no-dashboard",
                "--host",
                "127.0.0.1",
            ],
            stdout=logs,
            stderr=logs,
            cwd=ROOT,
        )
        sw = grid_file(tmp_path, freqs=(300.0, 4000.0), t=0.02)
        r = whirl(
            "sweep",
            sw,
            "--scheduler",
            addr,
            "--results",
            tmp_path / "results",
            "--no-figure",
            timeout=240,
        )
        assert r.returncode == 0, r.stderr[-2000:]
        ds = xr.open_dataset(tmp_path / "results" / "tiny.nc")
        assert labels(ds).ravel().tolist() == ["twirling", "overwhirling"]
        assert ds.attrs["n_workers"] == 1
        warm = json.loads(ds.attrs["numba_warmup"])
        assert len(warm["workers"]) == 1
        # the address can come from the environment too; everything is stored now
        r2 = whirl(
            "sweep",
            sw,
            "--results",
            tmp_path / "results",
            "--no-figure",
            env={"DASK_SCHEDULER_ADDRESS": addr},
        )
        assert r2.returncode == 0 and "0 runs computed, 2 read" in r2.stdout
    finally:
        for proc in (worker, sched):
            if proc is not None:
                proc.terminate()
        for proc in (worker, sched):
            if proc is not None:
                try:
                    proc.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    proc.kill()
        logs.close()


def test_unreachable_scheduler_is_a_one_line_error(tmp_path):
    sw = grid_file(tmp_path)
    r = whirl(
        "sweep",
        sw,
        "--scheduler",
        f"tcp://127.0.0.1:{free_port()}",
        "--results",
        tmp_path / "results",
        timeout=120,
    )
    assert r.returncode == 2 and r.stderr.startswith("whirl: error: --scheduler")
    assert r.stderr.count("\n") == 1
    assert not (tmp_path / "results").exists()


def test_run_that_kills_workers_repeatedly_is_labelled_failed(tmp_path):
    """Kill whichever worker runs the task, again and again: after allowed-failures (2) + 1
    deaths Dask gives up (KilledWorker); the run is stored as 'failed' and the sweep ends."""
    from pipeline.sweeps.execute import open_client, read_summary, run_sweep
    from pipeline.sweeps.spec import load_sweep

    sweep = load_sweep(grid_file(tmp_path, freqs=(300.0,), t=0.2, early=False))
    out = {}
    with open_client(workers=1) as client:
        th = threading.Thread(
            target=lambda: out.update(run_sweep(sweep, client=client, results=tmp_path / "results"))
        )
        th.start()
        kills = 0
        t0 = time.time()
        while th.is_alive() and time.time() - t0 < 150:
            busy = [
                w
                for w, tasks in client.processing().items()
                if any(str(k).startswith("whirl-run-") for k in tasks)
            ]
            if busy:
                try:
                    pid = client.run(os.getpid, workers=busy[:1])[busy[0]]
                    os.kill(pid, signal.SIGKILL)
                    kills += 1
                except Exception:
                    pass
                time.sleep(1.0)
            time.sleep(0.05)
        th.join(timeout=60)
        assert not th.is_alive()
    (rec,) = out["records"]
    assert rec["label"] == "failed" and "KilledWorker" in rec["label_reason"], rec["label_reason"]
    assert kills >= 3
    (f,) = (tmp_path / "results" / "tiny" / "runs").glob("*.nc")
    assert read_summary(f)["label"] == "failed"


def test_gather_named_keeps_the_order_and_names_a_failing_task():
    """gather_named (the diagram's and the CF curve's segment tasks): results by name in the
    order given, each task called as fn(first, name, *rest) under key '<key>-<name>', on_done
    after each, and a task's ConfigError re-raised as one line naming the task."""
    from pipeline.sweeps.execute import gather_named
    from solver.config import ConfigError

    class Done:
        def __init__(self, fn, args):
            self.fn, self.args = fn, args

        def result(self):
            return self.fn(*self.args)

    class Client:
        keys = []

        def submit(self, fn, *args, key, pure):
            self.keys.append((key, pure))
            return Done(fn, args)

    def task(spec, name, extra):
        if name == "bad":
            raise ConfigError("no fold")
        return f"{spec}/{name}/{extra}"

    seen = []
    out = gather_named(Client(), task, ("down", "up"), ("s", 7), key="cf-x", label="seg",
                       on_done=lambda n, r: seen.append(n))
    assert list(out) == ["down", "up"] and out["up"] == "s/up/7" and seen == ["down", "up"]
    assert Client.keys == [("cf-x-down", False), ("cf-x-up", False)]
    with pytest.raises(ConfigError, match="^seg bad: no fold$"):
        gather_named(Client(), task, ("down", "bad"), ("s", 7), key="k", label="seg")
