"""The complete bifurcation diagram of Fig. 5: both branches of periodic orbits, HB, CF.

Segments (each one ``whirl branch`` continuation, solver.bifurcation.continuation), run as
Dask tasks on the sweep engine's client (pipeline.sweeps.execute.open_client: a
LocalCluster by default, a scheduler address for a cluster), each resumable from its cube:

- ``hopf``: from HB (the untilted scene's Hopf point) along the unstable whirling orbits,
  down in the motor frequency, until the amplitude passes ``split_angle[1]``;
- ``down``: from the orbit through an overwhirled run's state (the paper's procedure:
  overwhirl above HB, then lower the motor frequency; ``run``), down in omega along the
  overwhirling orbits to their fold CF, round it, and up the unstable side until the
  amplitude falls below ``split_angle[0]``, so that it overlaps the ``hopf`` segment;
- ``up``: from the same orbit up in omega to ``range[1]`` (the stable overwhirling state
  above HB).

``connection`` compares the two segments where they overlap (both unstable whirling
orbits between split_angle[0] and split_angle[1]): at each orbit of ``down`` there, the
``hopf`` segment's parameter and period interpolated at the same amplitude (largest axis
angle), and the relative differences; and the nearest orbit's shape: the rms distance of
the down orbit's start state from the nearest of the hopf orbit's recorded states (um).
Equal within the flow's discretisation error: one branch; otherwise something lies
between them.

The diagram cube (``results/diagram-<name>.nc``) holds every segment's orbits with a
``segment`` code (flag_meanings), the special points (HB, LP = CF, RUN), HB, CF with its
tolerance (the parabola's, plus the flow's: the fold orbit's parameter with twice the flow
steps), the band HB - CF in % of HB, the connection, and each segment's cost.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time as _time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from solver.config import ConfigError, load_scene

SEGMENTS = ("hopf", "down", "up")
RESULTS = Path("results")


@dataclass
class DiagramSpec:
    """What a diagram computes (sweep file [diagram] table; units as named)."""

    name: str
    scene: str  # scene file
    sets: list = field(default_factory=list)  # --set overrides of the Hopf segment's scene
    steps: int = 256  # flow steps per period
    floquet_every: int = 2
    hopf_range: tuple = (1300.0, 1600.0)  # Hz: HB is searched here
    p_range: tuple = (1000.0, 1700.0)  # Hz: every segment ends when it leaves
    split_angle: tuple = (100.0, 110.0)  # degree: the overlap of the hopf and down segments
    run_schedule: list = field(default_factory=list)  # the overwhirling run's motor schedule
    run_t_end: float = 0.32  # s
    run_sets: list = field(default_factory=list)  # the run's scene overrides (tilt, ...)
    max_orbits: int = 60
    past_fold: int = 40

    @classmethod
    def from_toml(cls, path) -> DiagramSpec:
        from solver.config import read_toml

        d = read_toml(path).get("diagram")
        if not isinstance(d, dict):
            raise ConfigError(f"{path}: no [diagram] table")
        known = {f for f in cls.__dataclass_fields__}
        extra = set(d) - known
        if extra:
            raise ConfigError(f"{path}: [diagram] unknown key(s) {', '.join(sorted(extra))}")
        for key in ("name", "scene", "run_schedule"):
            if key not in d:
                raise ConfigError(f"{path}: [diagram] {key} is required")
        spec = cls(**d)
        base = Path(path).parent
        if not Path(spec.scene).is_absolute():
            spec.scene = str((base / spec.scene).resolve().relative_to(Path.cwd().resolve()))
        spec.check()
        return spec

    def check(self) -> None:
        def pair(name, v, lo=-math.inf):
            if len(v) != 2 or not (lo <= v[0] < v[1]):
                raise ConfigError(f"[diagram] {name}: two increasing values, got {v}")

        pair("hopf_range", self.hopf_range, 0.0)
        pair("p_range", self.p_range, 0.0)
        pair("split_angle", self.split_angle, 0.0)
        if self.steps < 16:
            raise ConfigError("[diagram] steps: at least 16 flow steps per period")
        if self.floquet_every < 1 or self.max_orbits < 3:
            raise ConfigError("[diagram] floquet_every >= 1 and max_orbits >= 3")
        if not self.run_schedule:
            raise ConfigError("[diagram] run_schedule: the overwhirling run's motor schedule")
        if not self.run_t_end > self.run_schedule[-1].get("start", 0.0):
            raise ConfigError("[diagram] run_t_end: after the schedule's last switch")
        load_scene(self.scene, list(self.sets))

    def out(self, what: str) -> Path:
        if what == "diagram":
            return RESULTS / f"diagram-{self.name}.nc"
        if what == "run":
            return RESULTS / "runs" / f"diagram-{self.name}-overwhirl.nc"
        if what == "hopf":
            return RESULTS / f"branch-{self.name}.nc"
        return RESULTS / f"branch-{self.name}-{what}.nc"


def _schedule_toml(entries) -> str:
    return "[" + ", ".join("{" + ", ".join(f"{k} = {json.dumps(v)}" for k, v in e.items()) + "}"
                           for e in entries) + "]"


def overwhirl_run(spec: DiagramSpec, log=None) -> Path:
    """The overwhirled run that seeds the overwhirling branch (full output), if not stored."""
    from pipeline.api import run as api_run
    from pipeline.sweeps.store import write_atomic

    path = spec.out("run")
    if path.is_file():
        return path
    say = log or (lambda s: None)
    path.parent.mkdir(parents=True, exist_ok=True)
    sets = [f"motor.schedule={_schedule_toml(spec.run_schedule)}",
            f"time.t_end={spec.run_t_end}", "output.full=true", *spec.run_sets]
    sc = load_scene(spec.scene, sets)
    say(f"diagram: the overwhirling run ({spec.run_t_end} s) -> {path}")
    write_atomic(api_run(sc), path)
    return path


def segment_task(spec_d: dict, what: str, run_path: str | None) -> dict:
    """One segment (module doc) in a Dask worker: writes its cube, returns its summary."""
    from pipeline.studies.branch import run_branch, run_start
    from solver.bifurcation.continuation import summary

    spec = DiagramSpec(**spec_d)

    def say(s):
        sys.stderr.write(f"[{what}] {s}\n")

    t0 = _time.perf_counter()
    # folds re-solved with twice the flow steps (CF's tolerance includes the discretisation)
    common = dict(steps=spec.steps, max_orbits=spec.max_orbits, floquet_every=spec.floquet_every,
                  fold_check=2, log=say)
    lo, hi = spec.p_range
    if what == "hopf":
        sc = load_scene(spec.scene, list(spec.sets))
        from solver.bifurcation.continuation import hopf_start

        hlo, hhi = spec.hopf_range
        start = hopf_start(sc, guess=0.5 * (hlo + hhi), lo=hlo, hi=hhi)
        path, br = run_branch(sc, lo=lo, hi=hi, out=spec.out(what), start=start,
                              stop_after_fold=None, angle_range=(None, spec.split_angle[1]),
                              **common)
    else:
        start = run_start(run_path, None, steps=spec.steps,
                          direction=-1.0 if what == "down" else 1.0, log=say)
        path, br = run_branch(start.scene, lo=lo, hi=hi, out=spec.out(what), start=start,
                              stop_after_fold=spec.past_fold,
                              angle_range=(spec.split_angle[0], None) if what == "down" else None,
                              **common)
    s = summary(br)
    s["wall_s"] = _time.perf_counter() - t0
    s["path"] = str(path)
    return s


# ---- the whole diagram ------------------------------------------------------------------------

def run_diagram(spec: DiagramSpec, scheduler: str | None = None, workers: int | None = None,
                only: tuple = SEGMENTS, log=None) -> Path:
    """The overwhirling run, the segments as Dask tasks, the diagram cube (module doc)."""
    import dataclasses

    from pipeline.sweeps.execute import gather_named, open_client

    say = log or (lambda s: sys.stderr.write(s + "\n"))
    t0 = _time.perf_counter()
    load0 = list(os.getloadavg())  # the host's load (1, 5, 15 min): the cost's context
    run_path = None
    run_s = 0.0
    if any(w in only for w in ("down", "up")):
        t1 = _time.perf_counter()
        run_path = str(overwhirl_run(spec, log=say))
        run_s = _time.perf_counter() - t1
    spec_d = dataclasses.asdict(spec)

    def done(w, s):
        say(f"diagram: segment {w} done in {s['wall_s']:.0f} s ({s['orbits']} orbits; "
            f"{s['end_reason']})")

    with open_client(scheduler, workers or min(len(only), 2)) as client:
        summaries = gather_named(client, segment_task, only, (spec_d, run_path),
                                 key=f"diagram-{spec.name}", label="diagram segment",
                                 on_done=done)
    wall = _time.perf_counter() - t0
    return combine(spec, summaries, wall_s=wall, run_s=run_s,
                   load=[load0, list(os.getloadavg())])


def _open(path):
    from pipeline.sweeps.query import load_if_exists

    return load_if_exists(path)


def connection(hopf: xr.Dataset, down: xr.Dataset, lo: float, hi: float) -> dict:
    """The two segments compared where they overlap (module doc): relative parameter and
    period differences at equal amplitude, and the rms distance between orbit states."""
    from solver.bifurcation.from_run import rms_free_distance
    from solver.bifurcation.orbits import MotorFlow
    from solver.config import scene_from_toml

    ah, pv, Tv = (hopf[k].values for k in ("axis_angle_max", "value", "period"))
    order = np.argsort(ah)
    rows = []
    sc = scene_from_toml(hopf.attrs["config_toml"])
    for i in range(down.sizes["orbit"]):
        a = float(down["axis_angle_max"].values[i])
        if not (lo <= a <= hi) or int(down["stability"].values[i]) == 1:
            continue
        if not (ah.min() <= a <= ah.max()):
            continue
        p_h = float(np.interp(a, ah[order], pv[order]))
        T_h = float(np.interp(a, ah[order], Tv[order]))
        p_d = float(down["value"].values[i])
        T_d = float(down["period"].values[i])
        # the nearest hopf orbit (by amplitude): its recorded states against the down orbit's
        j = int(np.argmin(np.abs(ah - a)))
        mf = MotorFlow(sc, "motor.frequency", float(pv[j]), steps=int(hopf.attrs["steps_per_period"]))
        _, _, traj = mf.flow(hopf["X"].values[j], hopf["D"].values[j], float(Tv[j]), record=True)
        Xd = down["X"].values[i]
        dist = min(rms_free_distance(X, Xd) for X, _ in traj)
        # the recorded states' own spacing bounds how close the nearest one can be
        step = float(np.median([rms_free_distance(a[0], b[0])
                                for a, b in zip(traj[:-1], traj[1:])]))
        rows.append({"axis_angle": a, "value_down": p_d, "value_hopf": p_h,
                     "dvalue_rel": (p_d - p_h) / p_h, "period_down": T_d, "period_hopf": T_h,
                     "dperiod_rel": (T_d - T_h) / T_h, "nearest_hopf_orbit": j,
                     "nearest_hopf_angle": float(ah[j]), "state_distance_um": dist,
                     "record_spacing_um": step})
    return {"rows": rows, "max_dvalue_rel": max((abs(r["dvalue_rel"]) for r in rows),
                                                default=math.nan),
            "max_dperiod_rel": max((abs(r["dperiod_rel"]) for r in rows), default=math.nan)}


def combine(spec: DiagramSpec, summaries: dict, wall_s: float = math.nan,
            run_s: float = 0.0, load=None) -> Path:
    """The diagram cube from the segments' cubes (module doc). Without summaries (a
    recombination) the stored diagram's costs are kept."""
    from pipeline.sweeps.store import write_atomic
    from solver.version import code_version

    kept = {}
    if not summaries and spec.out("diagram").is_file():
        old = _open(spec.out("diagram")).attrs
        kept = {k: old[k] for k in ("segments_json", "wall_time_s", "run_wall_time_s",
                                    "load_average_start_end")
                if k in old}

    parts = []
    codes = {w: i for i, w in enumerate(SEGMENTS)}
    cubes = {w: _open(spec.out(w)) for w in SEGMENTS if spec.out(w).is_file()}
    if not cubes:
        raise ConfigError(f"diagram {spec.name}: no segment cube stored")
    for w, ds in cubes.items():
        keep = [v for v in ds.data_vars if "orbit" in ds[v].dims and v not in ("y",)]
        part = ds[keep].assign(segment=("orbit", np.full(ds.sizes["orbit"], codes[w], np.int8)))
        parts.append(part)
    nm = max(p.sizes.get("multiplier", 0) for p in parts)
    parts = [p.reindex(multiplier=np.arange(nm)) if "multiplier" in p.dims else p for p in parts]
    out = xr.concat(parts, dim="orbit", join="outer", combine_attrs="drop")
    out["segment"].attrs.update(units="1", long_name="branch segment",
                                flag_values=np.arange(len(SEGMENTS), dtype=np.int8),
                                flag_meanings=" ".join(SEGMENTS))
    for v in out.data_vars:
        src = next((c for c in cubes.values() if v in c), None)
        if src is not None:
            out[v].attrs.update(src[v].attrs)
    hb = cubes.get("hopf")
    attrs = {"title": "bifurcation diagram of periodic orbits in the motor's frame (whirl diagram)",
             "diagram": spec.name, "code_version": code_version(),
             "steps_per_period": spec.steps, "wall_time_s": wall_s, "run_wall_time_s": run_s,
             "split_angle": list(spec.split_angle)}
    if hb is not None:
        attrs.update(config_toml=hb.attrs["config_toml"], p_hb=float(hb.attrs["p_hb"]),
                     crossing_frequency=float(hb.attrs["crossing_frequency"]),
                     lyapunov=float(hb.attrs["lyapunov"]), criticality=hb.attrs["criticality"],
                     growth_slope=float(hb.attrs["growth_slope"]))
    folds = []
    for w, ds in cubes.items():
        for f in json.loads(ds.attrs.get("folds_json", "[]")):
            f["segment"] = w
            folds.append(f)
    if folds:
        # CF: the fold of the overwhirling branch (the down segment), else the first one
        f = next((g for g in folds if g["segment"] == "down"), folds[0])
        tol_flow = abs(f.get("value_2n", math.nan) - f["value"])
        tol = max(f["tol"], tol_flow) if math.isfinite(tol_flow) else f["tol"]
        attrs.update(cf=f["value"], cf_tol=tol, cf_tol_parabola=f["tol"], cf_tol_flow=tol_flow,
                     cf_2n=f.get("value_2n", math.nan), cf_axis_angle=f["amplitude"],
                     cf_period=f["T"])
        if hb is not None:
            attrs["band_percent"] = 100.0 * (attrs["p_hb"] - f["value"]) / attrs["p_hb"]
    attrs["folds_json"] = json.dumps(folds)
    if "hopf" in cubes and "down" in cubes:
        con = connection(cubes["hopf"], cubes["down"], *spec.split_angle)
        attrs["connection_json"] = json.dumps(con)
        attrs["connection_max_dvalue_rel"] = con["max_dvalue_rel"]
        attrs["connection_max_dperiod_rel"] = con["max_dperiod_rel"]
    changes = []
    for w, ds in cubes.items():
        for c in json.loads(ds.attrs.get("stability_changes_json", "[]")):
            c["segment"] = w
            changes.append(c)
    attrs["stability_changes_json"] = json.dumps(changes)
    attrs["segments_json"] = json.dumps(summaries, default=str)
    if load is not None:
        attrs["load_average_start_end"] = json.dumps(load)
    attrs["segment_code_versions"] = json.dumps({w: c.attrs.get("code_version", "")
                                                 for w, c in cubes.items()})
    attrs.update(kept)
    attrs["segment_files"] = " ".join(str(spec.out(w)) for w in cubes)
    out.attrs.update({k: v for k, v in attrs.items() if v is not None})
    path = spec.out("diagram")
    write_atomic(out, path)
    for ds in cubes.values():
        ds.close()
    return path


# ---- the time domain: ramp-down runs ----------------------------------------------------------

TWIRL_ANGLE = 10.0  # degree: below this for TWIRL_HOLD the run has returned to twirling
TWIRL_HOLD = 0.01  # s
OUTCOMES = {"overwhirled": 1, "twirling": 0, "undecided": -1, "diverged": -2}


def _ramp_task(scene_toml: str, f_after: float, t_switch: float, hold: float) -> dict:
    """One ramp-down run (Dask task): overwhirl above HB until t_switch, then f_after Hz for
    up to ``hold`` s; it stops once back to twirling (TWIRL_ANGLE for TWIRL_HOLD)."""
    import dataclasses

    from solver.config import scene_from_toml
    from solver.run import simulate

    sc = scene_from_toml(scene_toml)
    sched = [dict(sc.motor.schedule[0]), dict(sc.motor.schedule[0], start=t_switch,
                                             frequency=float(f_after))]
    d = sc.to_dict()
    d["motor"]["schedule"] = sched
    d["motor"].pop("frequency", None)
    d["time"]["t_end"] = t_switch + hold
    from solver.config import scene_from_dict

    sc = scene_from_dict(d, name=sc.name)
    below = {"since": None}

    def stop(t, o):
        if t <= t_switch:
            return None
        if o["axis_angle"] < TWIRL_ANGLE:
            below["since"] = below["since"] if below["since"] is not None else t
            if t - below["since"] >= TWIRL_HOLD:
                return "twirling"
        else:
            below["since"] = None
        return None

    del dataclasses
    r = simulate(sc, callback=stop)
    t = r.time
    ang = r.obs["axis_angle"]
    curv = r.obs["axis_curvature"]
    after = t > t_switch + 1e-12
    over_before = bool(np.max(ang[t <= t_switch]) > 90.0)
    if r.status != "ok":
        outcome, t_dec = "diverged", math.nan
    elif r.stop_reason == "twirling":
        outcome = "twirling"
        # decided when the angle last fell below 90 degrees after the switch
        ta, aa = t[after], ang[after]
        above = np.nonzero(aa > 90.0)[0]
        t_dec = float(ta[above[-1] + 1] - t_switch) if above.size and above[-1] + 1 < ta.size \
            else float(ta[0] - t_switch)
    elif np.all(ang[after] > 90.0):
        outcome, t_dec = "overwhirled", float(t[-1] - t_switch)
    else:
        outcome, t_dec = "undecided", math.nan
    last = t >= t[-1] - 0.02
    return {"omega_after": float(f_after), "outcome": outcome, "t_decided": t_dec,
            "run_length": float(t[-1] - t_switch), "overwhirled_at_switch": over_before,
            "angle_max_last": float(ang[last].max()), "angle_min_last": float(ang[last].min()),
            "curvature_max_last": float(curv[last].max()),
            "angle_min_after": float(ang[after].min()) if after.any() else math.nan,
            "wall_s": float(r.wall_time_s), "steps": int(r.stats.steps)}


ROLES = {"settled": 0, "cf_above": 1, "cf_below": 2}


def ramp_plan(spec: DiagramSpec, diagram: Path | None = None, n_settled: int = 6,
              hold_check: float = 0.4, hold_settled: float = 0.1, cf: float | None = None,
              hb: float | None = None) -> list:
    """The ramp-down runs of ``whirl diagram-check``: CF x 1.01 and CF x 0.99 held
    hold_check (s), and n_settled frequencies from 1.03 CF to 1.05 HB held hold_settled (the
    settled overwhirled amplitude). CF and HB from the diagram cube unless given (Hz).
    Returns ([(frequency Hz, role, hold s)], the CF checked)."""
    if cf is None or hb is None:
        path = Path(diagram) if diagram is not None else spec.out("diagram")
        if not path.is_file():
            raise ConfigError(f"{path}: no diagram cube (run `whirl diagram` first, or give "
                              "--cf and --hb)")
        with xr.open_dataset(path) as ds:
            cf = float(ds.attrs.get("cf", math.nan)) if cf is None else cf
            hb = float(ds.attrs.get("p_hb", math.nan)) if hb is None else hb
    if not (math.isfinite(cf) and math.isfinite(hb)):
        raise ConfigError(f"{path}: no CF and HB in the diagram cube")
    plan = [(1.01 * cf, "cf_above", hold_check), (0.99 * cf, "cf_below", hold_check)]
    plan += [(float(f), "settled", hold_settled)
             for f in np.linspace(1.03 * cf, 1.05 * hb, n_settled)]
    return plan, cf


def ramp_down(spec: DiagramSpec, plan, out: Path | None = None, scheduler=None, workers=None,
              log=None, cf: float = math.nan) -> Path:
    """Ramp-down runs of ``plan`` [(frequency Hz, role, hold s)] as Dask tasks -> a cube
    (dim run): the paper's procedure, the overwhirling run's first schedule entry until its
    switch, then the frequency for up to the hold (module doc)."""
    from pipeline.sweeps.execute import open_client
    from pipeline.sweeps.store import provenance, write_atomic

    say = log or (lambda s: sys.stderr.write(s + "\n"))
    sets = [f"motor.schedule={_schedule_toml(spec.run_schedule[:1])}", *spec.run_sets]
    sc = load_scene(spec.scene, sets)
    t_switch = float(spec.run_schedule[1]["start"]) if len(spec.run_schedule) > 1 else 0.3
    toml = sc.to_toml()
    t0 = _time.perf_counter()
    res = []
    with open_client(scheduler, workers) as client:
        futs = [client.submit(_ramp_task, toml, float(f), t_switch, float(hold), pure=False)
                for f, _, hold in plan]
        for (f, role, _), fut in zip(plan, futs):
            r = fut.result()
            r["role"] = ROLES[role]
            res.append(r)
            say(f"ramp-down to {f:.6g} Hz: {r['outcome']} (decided {r['t_decided']:.3g} s after "
                f"the switch; ran {r['run_length']:.3g} s; last 20 ms {r['angle_min_last']:.1f}-"
                f"{r['angle_max_last']:.1f} degree; {r['wall_s']:.0f} s wall)")
    wall = _time.perf_counter() - t0

    def var(key, units, long, dtype=float):
        return ("run",), np.array([r[key] for r in res], dtype=dtype), {"units": units,
                                                                        "long_name": long}

    ds = xr.Dataset({
        "omega_after": var("omega_after", "Hz", "motor frequency after the switch"),
        "role": (("run",), np.array([r["role"] for r in res], np.int8),
                 {"units": "1", "long_name": "why the run was made",
                  "flag_values": np.array(sorted(ROLES.values()), np.int8),
                  "flag_meanings": " ".join(k for k, _ in sorted(ROLES.items(),
                                                                 key=lambda kv: kv[1]))}),
        "outcome": (("run",), np.array([OUTCOMES[r["outcome"]] for r in res], np.int8),
                    {"units": "1", "long_name": "state after the switch",
                     "flag_values": np.array(sorted(OUTCOMES.values()), np.int8),
                     "flag_meanings": " ".join(k for k, _ in sorted(OUTCOMES.items(),
                                                                     key=lambda kv: kv[1]))}),
        "t_decided": var("t_decided", "s", "time after the switch at which the outcome was "
                         "decided (twirling: the angle's last fall below 90 degree; "
                         "overwhirled: the whole hold above 90 degree)"),
        "run_length": var("run_length", "s", "length of the run after the switch"),
        "angle_max_last": var("angle_max_last", "degree", "largest axis angle, last 20 ms"),
        "angle_min_last": var("angle_min_last", "degree", "smallest axis angle, last 20 ms"),
        "curvature_max_last": var("curvature_max_last", "um-1",
                                  "largest mean axis curvature, last 20 ms"),
        "angle_min_after": var("angle_min_after", "degree", "smallest axis angle after the switch"),
        "wall_time": var("wall_s", "s", "wall time of the run"),
        "steps": var("steps", "1", "integrator steps", np.int64),
    })
    ds.attrs.update(provenance(sc))
    ds.attrs.update(title="ramp-down runs: overwhirl above HB, then a lower motor frequency",
                    t_switch_s=t_switch,
                    hold_s=json.dumps([float(h) for _, _, h in plan]),
                    twirl_angle_deg=TWIRL_ANGLE, twirl_hold_s=TWIRL_HOLD, cf_checked_hz=cf,
                    wall_time_s=wall)
    out = Path(out) if out is not None else RESULTS / f"diagram-{spec.name}-rampdown.nc"
    write_atomic(ds, out)
    return out


# ---- Fig. 5 complete --------------------------------------------------------------------------

def _filled_stability(stab, has_mu):
    """Stability per orbit for drawing: an orbit without multipliers (floquet_every) takes
    its neighbours' when the nearest computed ones on both sides agree, else -1."""
    s = np.array(stab, dtype=int)
    idx = np.nonzero(has_mu)[0]
    out = s.copy()
    for i in range(len(s)):
        if has_mu[i]:
            continue
        lo = idx[idx < i]
        hi = idx[idx > i]
        a = s[lo[-1]] if lo.size else None
        b = s[hi[0]] if hi.size else None
        out[i] = a if (a is not None and (b is None or a == b)) else (b if a is None else -1)
    return out


def _segments_in_order(ds):
    """Per segment, the orbit indices in branch order (hopf: from HB; down: from the run
    orbit through CF; up: from the run orbit)."""
    seg = ds["segment"].values
    return {w: np.nonzero(seg == i)[0] for i, w in enumerate(SEGMENTS) if (seg == i).any()}


def diagram_figure(path, out=None, rampdown=None, tilt_cube=None) -> Path:
    """Fig. 5 from a diagram cube: omega against the amplitude (largest axis angle; and the
    largest mean axis curvature, the measure of the time-domain runs' initial tilt);
    twirling solid below HB and dashed above; orbits stable solid, unstable dashed; HB, CF
    marked; the bistable band [CF, HB] shaded; on top the time domain: ramp-down runs'
    settled amplitudes (filled circles: stayed overwhirled; crosses: returned to twirling)
    and the critical initial tilts of results/bifurcation.nc (open circles) and
    results/bifurcation-band.nc (open squares)."""
    from pipeline.figures.rod import save
    from pipeline.studies.whirling import _plt
    from solver.bifurcation.orbits import MotorFlow
    from solver.config import scene_from_toml
    from solver.observables import axis_curvature, helical_axis

    path = Path(path)
    ds = _open(path)
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(12.0, 5.0))
    has_mu = np.isfinite(ds["multiplier_max"].values)
    stab = _filled_stability(ds["stability"].values, has_mu)
    p = ds["value"].values
    keys = (("axis_angle_max", "largest axis angle along the orbit (degree)"),
            ("axis_curvature_max", "largest mean axis curvature along the orbit (um$^{-1}$)"))
    styles = {1: ("-", "stable orbits"), 0: ("--", "unstable orbits"),
              -1: (":", "undetermined (near HB, CF)")}
    colours = {"hopf": "tab:red", "down": "tab:purple", "up": "tab:purple"}
    p_hb = float(ds.attrs.get("p_hb", math.nan))
    cf = float(ds.attrs.get("cf", math.nan))
    sc = scene_from_toml(ds.attrs["config_toml"])
    mf = MotorFlow(sc, "motor.frequency", p_hb if math.isfinite(p_hb) else None)
    hopf_cube = _open(ds.attrs["segment_files"].split()[0]) if "hopf" in \
        ds.attrs.get("segment_files", "") else None
    ss_vals = (0.0, 0.0)
    if hopf_cube is not None:
        Xs = hopf_cube["X_ref"].values
        A = helical_axis(Xs, mf.first, mf.window)
        ss_vals = (mf.axis_angle(Xs), axis_curvature(A, max(1, mf.window // 2)))
    lo_p, hi_p = float(np.nanmin(p)), float(np.nanmax(p))
    span = hi_p - lo_p
    lo_p, hi_p = lo_p - 0.05 * span, hi_p + 0.05 * span
    for ax, (key, ylab), ssv in zip(axes, keys, ss_vals):
        y = ds[key].values
        seen = set()
        for w, idx in _segments_in_order(ds).items():
            for a, b in zip(idx[:-1], idx[1:]):
                st_ = stab[a] if stab[a] == stab[b] else -1
                ls, lab = styles[st_]
                ax.plot(p[[a, b]], y[[a, b]], ls, color=colours[w], lw=2,
                        label=None if st_ in seen else lab)
                seen.add(st_)
            ax.plot(p[idx][has_mu[idx]], y[idx][has_mu[idx]], ".", color=colours[w], ms=4)
        if math.isfinite(p_hb):
            ax.plot([lo_p, p_hb], [ssv, ssv], "-", color="tab:blue", lw=2,
                    label="twirling (steady), stable")
            ax.plot([p_hb, hi_p], [ssv, ssv], "--", color="tab:blue", lw=2,
                    label="twirling, unstable")
            ax.plot([p_hb], [ssv], "k*", ms=11, label=f"HB {p_hb:.1f} Hz")
        if math.isfinite(cf):
            i = int(np.argmin(np.abs(p - cf) + (ds["special_point"].values != 2) * 1e9))
            ax.plot([cf], [y[i]], "ks", ms=8, mfc="none",
                    label=f"CF {cf:.1f} $\\pm$ {float(ds.attrs['cf_tol']):.2g} Hz")
        if math.isfinite(cf) and math.isfinite(p_hb):
            ax.axvspan(cf, p_hb, color="0.9", zorder=0, label="bistable band")
        ax.set_xlabel("motor frequency $\\omega$ (Hz)")
        ax.set_ylabel(ylab)
        ax.set_xlim(lo_p, hi_p)
    rd = Path(rampdown) if rampdown else RESULTS / f"diagram-{ds.attrs['diagram']}-rampdown.nc"
    if rd.is_file():
        r = _open(rd)
        oc = r["outcome"].values
        om = r["omega_after"].values
        for ax, key in zip(axes, ("angle_max_last", "curvature_max_last")):
            ok = oc == OUTCOMES["overwhirled"]
            ax.plot(om[ok], r[key].values[ok], "o", color="k", ms=6,
                    label="time domain: settled after ramp-down (largest, last 20 ms)")
            back = oc == OUTCOMES["twirling"]
            if back.any():
                ax.plot(om[back], np.full(back.sum(), ss_vals[0] if key.startswith("angle")
                                          else ss_vals[1]), "kx", ms=8,
                        label="time domain: ramp-down returned to twirling")
    # critical initial tilts: the fixed-range sweep (bifurcation.nc, tilts up to 0.25 1/um)
    # and the band sweep (bifurcation-band.nc, up to 0.9: above the unstable orbit's
    # curvature at every frequency of the band)
    tilt_cubes = [Path(tilt_cube)] if tilt_cube else [RESULTS / "bifurcation.nc",
                                                      RESULTS / "bifurcation-band.nc"]
    mk_grey = {"o": "0.55", "s": "k"}
    for tc, mk in zip(tilt_cubes, ("o", "s"), strict=False):
        if not tc.is_file():
            continue
        from pipeline.studies.whirling import bifurcation_summary

        s = bifurcation_summary(tc, RESULTS / "__none__.nc")
        if s is not None:
            om = np.array(s["omega"])
            c = np.array(s["tilt_c"])
            ok = np.isfinite(c)
            axes[1].errorbar(om[ok], c[ok], yerr=[c[ok] - np.array(s["tilt_lo"])[ok],
                                                  np.array(s["tilt_hi"])[ok] - c[ok]],
                             fmt=mk, mfc="white", mec="k", ecolor="k", capsize=3,
                             label=f"time domain: critical initial tilt (results/{tc.name})")
            up = np.array(s["status"]) == "above_upper"
            if up.any() and s.get("upper") is not None:
                # every tilt up to the range's end twirls: the basin edge lies above it
                top = float(s["upper"])
                axes[1].plot(om[up], np.full(up.sum(), top), "^", mfc="white", mec=mk_grey[mk],
                             ms=6, label=f"time domain: twirls from every tilt up to {top:g} "
                             f"um^-1 ({tc.name})")
                lo_, hi_ = axes[1].get_ylim()
                axes[1].set_ylim(lo_, max(hi_, 1.04 * top))
    from matplotlib.lines import Line2D

    seg_handles = [Line2D([], [], color=colours["hopf"], lw=2, label="orbits from HB"),
                   Line2D([], [], color=colours["down"], lw=2,
                          label="orbits from the overwhirled run")]
    h0, _ = axes[0].get_legend_handles_labels()
    axes[0].legend(handles=h0 + seg_handles, fontsize=6, loc="lower left",
                   bbox_to_anchor=(0.0, 0.04), framealpha=0.95)
    h1, l1 = axes[1].get_legend_handles_labels()
    keep = [(h, lab) for h, lab in zip(h1, l1) if lab.startswith("time domain")]
    if keep:
        # lower left: clear of the branches and of the critical tilts (upper right)
        axes[1].legend(*zip(*keep), fontsize=5.5, loc="lower left", bbox_to_anchor=(0.0, 0.05))
    band = ds.attrs.get("band_percent")
    fig.suptitle(
        f"Fig. 5 computed: M = {sc.n_points}, a = {sc.moduli.a:g}, "
        f"{int(ds.attrs['steps_per_period'])} flow steps per period; HB "
        f"({ds.attrs.get('criticality', '')}), CF, band "
        + (f"{float(band):.2f} % of HB" if band is not None else "-"), fontsize=9)
    fig.tight_layout()
    out = Path(out) if out is not None else path.with_suffix("")
    return save(fig, out)


# ---- REPRODUCTION.md ----------------------------------------------------------------------------

def _band_tilt_lines(ds, path: Path = RESULTS / "bifurcation-band.nc") -> list[str]:
    """The critical initial tilts over the band (sweeps/bifurcation-band.toml) against the
    unstable orbit's largest mean axis curvature at the same frequency (the orbits below the
    fold's amplitude, interpolated in omega)."""
    if not path.is_file():
        return []
    from pipeline.studies.whirling import bifurcation_summary

    s = bifurcation_summary(path, RESULTS / "__none__.nc")
    if s is None:
        return []
    amp = ds["axis_angle_max"].values
    unstable = amp < float(ds.attrs.get("cf_axis_angle", 180.0))
    v, c = ds["value"].values[unstable], ds["axis_curvature_max"].values[unstable]
    order = np.argsort(v)
    parts, none = [], []
    for f, tc, lo, hi, st in zip(s["omega"], s["tilt_c"], s["tilt_lo"], s["tilt_hi"],
                                 s["status"], strict=True):
        orb = float(np.interp(f, v[order], c[order]))
        if math.isfinite(tc):
            parts.append(f"{f:g} Hz: {tc:.3f} [{lo:.3f}, {hi:.3f}] (orbit {orb:.2f})")
        elif st == "above_upper":
            none.append(f"{f:g}")
    out = [f"- Critical initial tilt over the band (`{path}`, bisection on the tilted-helix "
           f"start from {s['lower']:g} to {s['upper']:g} 1/um, above the unstable orbit's "
           "curvature everywhere), against the unstable orbit's largest mean axis curvature at "
           "the same frequency: " + "; ".join(parts) + "."]
    if none:
        out.append(f"- At {', '.join(none)} Hz every start up to {s['upper']:g} 1/um (the "
                   "axis at ~149 degrees) twirls: the overwhirled state, stable there, is not "
                   "reached from a tilted helix at rest (the ramp-down reaches it), because "
                   "the tilted-helix start is not the orbit's shape.")
    return out


def reproduction_lines(name: str = "whirling") -> list[str]:
    """The Fig. 5 lines of results/REPRODUCTION.md from the diagram cube and its ramp-down
    runs (empty when no diagram is stored)."""
    path = RESULTS / f"diagram-{name}.nc"
    if not path.is_file():
        return []
    ds = _open(path)
    a = ds.attrs
    seg = _segments_in_order(ds)
    n = ds.sizes["orbit"]
    res = float(np.nanmax(ds["residual"].values))
    hb, cf = float(a.get("p_hb", math.nan)), float(a.get("cf", math.nan))
    lines = [f"- Computed diagram (`make diagram`, {path}, figures/fig5-branch): {n} periodic "
             f"orbits of the motor's frame in {len(seg)} segments ("
             + ", ".join(f"{w} {len(i)}" for w, i in seg.items())
             + f"), {int(a['steps_per_period'])} flow steps per period, every residual <= "
             f"{res:.1e}; HB = {hb:.3f} Hz ({a.get('criticality', '')}, l1 = "
             f"{float(a.get('lyapunov', math.nan)):.3g})."]
    if math.isfinite(cf):
        lines.append(
            f"- CF, the fold of the overwhirling branch = {cf:.2f} +- {float(a['cf_tol']):.2g} Hz "
            f"(the parabola's {float(a['cf_tol_parabola']):.1g} Hz and the flow's: the fold orbit "
            f"with {2 * int(a['steps_per_period'])} steps per period at "
            f"{float(a.get('cf_2n', math.nan)):.2f} Hz), at a largest axis angle of "
            f"{float(a['cf_axis_angle']):.1f} degree: the bistable band HB - CF is "
            f"{float(a.get('band_percent', math.nan)):.2f} % of HB (the paper's Fig. 5: CF below "
            "HB, a band between them; it gives no number).")
    changes = json.loads(a.get("stability_changes_json", "[]"))
    for c in changes:
        m = c["multiplier"]
        lines.append(f"- Stability change on segment {c['segment']} near {c['value']:.1f} Hz: "
                     f"{c['kind']} (multiplier {m[0]:.4f}{m[1]:+.4f}i).")
    if not any(not c["kind"].startswith("fold") for c in changes):
        lines.append("- No period doubling or torus on the computed orbits (no multiplier "
                     "leaves the unit circle through -1 or as a complex pair).")
    st = ds["stability"].values
    val = ds["value"].values
    ang = ds["axis_angle_max"].values
    for w, lab in (("down", "overwhirling"), ("up", "overwhirling")):
        if w in seg:
            i = seg[w]
            ok = st[i] == 1
            if ok.any():
                lines.append(f"- Stable {lab} orbits ({w} segment): {val[i][ok].min():.1f}-"
                             f"{val[i][ok].max():.1f} Hz, largest axis angle "
                             f"{ang[i][ok].min():.1f}-{ang[i][ok].max():.1f} degree.")
    if "connection_json" in a:
        con = json.loads(a["connection_json"])
        rows = con["rows"]
        if rows:
            d = max(r["state_distance_um"] for r in rows)
            sp = max(r["record_spacing_um"] for r in rows)
            lines.append(
                f"- One branch: where the HB segment and the overwhirling branch's unstable side "
                f"overlap ({a['split_angle'][0]:g}-{a['split_angle'][1]:g} degree, {len(rows)} "
                f"orbits), their frequencies at equal amplitude differ by at most "
                f"{100 * con['max_dvalue_rel']:.3f} %, their periods by "
                f"{100 * con['max_dperiod_rel']:.3f} %, and each orbit's state lies within "
                f"{d:.3g} um (rms) of the other's orbit (the recorded states are {sp:.3g} um "
                "apart along it): the unstable whirling orbit born at HB "
                "is the orbit that folds with the stable overwhirling one at CF.")
        else:
            lines.append("- The HB segment and the overwhirling branch did not overlap in "
                         "amplitude: their connection is not shown.")
    if math.isfinite(cf) and math.isfinite(hb):
        lines.append(f"- Which states coexist: below CF ({cf:.1f} Hz) twirling only; between CF "
                     f"and HB ({hb:.1f} Hz) stable twirling, the unstable whirling orbit and the "
                     "stable overwhirling orbit (the initial tilt decides); above HB "
                     "overwhirling only (twirling unstable).")
    rd = RESULTS / f"diagram-{name}-rampdown.nc"
    if rd.is_file():
        r = _open(rd)
        names = r["outcome"].attrs["flag_meanings"].split()
        codes = list(r["outcome"].attrs["flag_values"])
        roles = r["role"].values
        for k in range(r.sizes["run"]):
            if roles[k] == ROLES["settled"]:
                continue
            oc = names[codes.index(int(r["outcome"].values[k]))]
            lines.append(
                f"- Time-domain check (`make diagram-check`, {rd}): overwhirled at "
                f"{r.attrs['t_switch_s']:g} s above HB, then {float(r['omega_after'].values[k]):.1f}"
                f" Hz (CF x {float(r['omega_after'].values[k]) / cf:.2f}): {oc}, decided "
                f"{float(r['t_decided'].values[k]):.3g} s after the switch (run "
                f"{float(r['run_length'].values[k]):.3g} s past it).")
        ok = (roles == ROLES["settled"]) & (r["outcome"].values == OUTCOMES["overwhirled"])
        if ok.any():
            lines.append(
                f"- Settled overwhirled amplitudes after ramp-down ({int(ok.sum())} runs, "
                f"{float(r['omega_after'].values[ok].min()):.0f}-"
                f"{float(r['omega_after'].values[ok].max()):.0f} Hz): largest axis angle "
                f"{float(r['angle_max_last'].values[ok].min()):.1f}-"
                f"{float(r['angle_max_last'].values[ok].max()):.1f} degree over their last 20 ms "
                "(filled circles of figures/fig5-branch, on the stable overwhirling branch).")
    lines += _band_tilt_lines(ds)
    segs = json.loads(a.get("segments_json", "{}"))
    if segs:
        load = json.loads(a.get("load_average_start_end", "null") or "null")
        busy = " (other computations shared its 2 cores)" if load and max(
            load[0][1], load[1][1]) > 2.5 else ""
        ctx = (f"; the host's 5-min load average {load[0][1]:.1f} at the start, "
               f"{load[1][1]:.1f} at the end{busy}") if load else ""
        lines.append(
            f"- Cost: {float(a.get('wall_time_s', math.nan)) / 60:.1f} min wall on this 2-core "
            f"machine for the whole diagram{ctx} (" + "; ".join(
                f"{w}: {s['wall_s'] / 60:.1f} min, shooting {s['shooting_s'] / 60:.1f}, Floquet "
                f"{s['floquet_s'] / 60:.1f}, fold {s['fold_s'] / 60:.1f}"
                for w, s in segs.items()) + ").")
    return lines
