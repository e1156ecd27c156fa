"""Continuation sweeps: Hopf curves omega_HB(p) as Dask tasks, stored point by point, as a cube.

A sweep file with ``mode = "continuation"`` (pipeline.sweeps.spec) has a [curve] table::

    [curve]
    key = "moduli.a"            # the curve's parameter p (a scene key, p > 0); [axes] are
                                # the other parameters: each combination is one curve
    range = [0.0007, 0.2]       # p from ... to (its scene unit)
    anchors = [0.007]           # where segments start with a pointwise Hopf point (default:
                                # the base scene's value); segments run from the first anchor
                                # down to range[0], between anchors, and from the last up
    through = [0.0025, 0.005]   # values landed on exactly (the pointwise grid; optional)
    guess = 1450.0              # omega (Hz) at the base scene, for the anchors' Hopf search
    scaling = "wolgemuth"       # the guess scaled per anchor by (a/a0)(mu0/mu)(L0/L)^2; "none"
    rtol = 1e-6                 # relative tolerance of omega_HB at every point
    step = 0.1                  # first step in ln p; step_min, step_max bound it
    start = "secant"            # Newton's start: secant, shift, previous, auto (default: shift
                                # for rod.* keys, secant otherwise; solver.bifurcation.hopf_curve)
    quantum = "ds"              # optional: p on multiples of this (a number, or "ds" = rod.ds:
                                # rod.filament_length, whose point count is round(L_f/ds) + 1)

Each segment is one Dask task on the sweep engine's client (execute.open_client); it writes
every point when it is computed to results/<sweep>/curve/<segment hash>/<index>.nc (the
steady state X, D and the point's figures, atomically) and, when it ends, end.json. A rerun
reads the stored points and continues after the last (a finished segment is only read). The
hash covers the curve's resolved scene, the segment's ends, the options and the solver's
fingerprint (spec.code_fingerprint).

The cube (``build_curve_cube``) has dimensions (the other axes..., ``point``): p as the
variable named by its short name (``a``, ``r0``, ...), omega_hb, the figures along the curve,
the criticality with its confidence, the start used, ``special`` (anchor / Bautin / fold?),
the power-law fit of omega_hb over p within the pointwise range and over the whole curve.
CF curves (the fold of the periodic orbits) are cubes of their own, results/cf-<study>.nc
(pipeline/studies/cf_curve.py), read beside this one by the state diagrams.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import xarray as xr

from solver.config import ConfigError

START_CODES = {"anchor": 0, "secant": 1, "shift": 2, "previous": 3, "auto": 4, "bautin": 5,
               "rescue": 6}
SPECIAL_CODES = {"none": 0, "anchor": 1, "bautin": 2, "fold": 3, "double_hopf": 4}
CRIT_CODES = {"supercritical": -1, "undecided": 0, "subcritical": 1}
SIGN_DECIDED = 2.0  # |l1| / its error above which its sign is taken as decided


@dataclass
class Curve:
    """The [curve] table (module doc)."""

    key: str
    lo: float
    hi: float
    anchors: list = field(default_factory=list)
    through: list = field(default_factory=list)
    guess: float = 1450.0
    scaling: str = "wolgemuth"
    rtol: float = 1e-6
    step: float = 0.1
    step_min: float = 0.005
    step_max: float = 0.3
    start: str | None = None
    quantum: float | str | None = None

    def to_dict(self) -> dict:
        return {k: v for k, v in vars(self).items() if v is not None}


_CURVE_KEYS = ("key", "range", "anchors", "through", "guess", "scaling", "rtol", "step",
               "step_min", "step_max", "start", "quantum")


def _positive_list(v, where) -> list[float]:
    if not isinstance(v, list) or not v or any(
            isinstance(x, bool) or not isinstance(x, (int, float)) or not x > 0 for x in v):
        raise ConfigError(f"{where}: must be a list of positive numbers, got {v!r}")
    return [float(x) for x in v]


def _positive(v, where) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
        raise ConfigError(f"{where}: must be a positive number, got {v!r}")
    return float(v)


def load_curve(doc: dict, mode: str, axes: dict, base_scene) -> Curve | None:
    """The [curve] table of a continuation sweep, validated (one ConfigError line each)."""
    from pipeline.sweeps.spec import _check_key, check_table_keys

    tab = doc.get("curve")
    if mode != "continuation":
        if tab is not None:
            raise ConfigError('curve: only for sweep.mode = "continuation"')
        return None
    if not isinstance(tab, dict):
        raise ConfigError("curve: missing [curve] table (key, range, guess)")
    check_table_keys(tab, "curve", _CURVE_KEYS, required=("key", "range", "guess"))
    key = tab["key"]
    if not isinstance(key, str):
        raise ConfigError(f"curve.key: must be a scene key, got {key!r}")
    _check_key(key, "curve")
    if key in axes:
        raise ConfigError(f"axes.{key}: is the curve's parameter; remove it from [axes]")
    if key == "motor.frequency":
        raise ConfigError("curve.key: the motor frequency is the Hopf parameter; choose another")
    rng = _positive_list(tab["range"], "curve.range")
    if len(rng) != 2 or not rng[0] < rng[1]:
        raise ConfigError(f"curve.range: must be [low, high] with low < high, got {tab['range']}")
    from solver.bifurcation.frame import value_of

    base_p = float(value_of(base_scene, key))
    anchors = _positive_list(tab["anchors"], "curve.anchors") if "anchors" in tab else [base_p]
    through = _positive_list(tab["through"], "curve.through") if "through" in tab else []
    for name, vals in (("anchors", anchors), ("through", through)):
        bad = [v for v in vals if not rng[0] <= v <= rng[1]]
        if bad:
            raise ConfigError(f"curve.{name}: {bad[0]:g} is outside curve.range "
                              f"[{rng[0]:g}, {rng[1]:g}]")
    c = Curve(key=key, lo=rng[0], hi=rng[1], anchors=sorted(set(anchors)),
              through=sorted(set(through)), guess=_positive(tab["guess"], "curve.guess"))
    _load_options(c, tab)
    _check_scenes(c, axes, base_scene)
    return c


def _load_options(c: Curve, tab: dict) -> None:
    for k in ("rtol", "step", "step_min", "step_max"):
        if k in tab:
            setattr(c, k, _positive(tab[k], f"curve.{k}"))
    if not c.rtol < 1e-3:
        raise ConfigError(f"curve.rtol: must be below 1e-3, got {c.rtol}")
    if not c.step_min <= c.step <= c.step_max <= 1.0:
        raise ConfigError("curve.step: need step_min <= step <= step_max <= 1 (steps in ln p)")
    if "scaling" in tab:
        if tab["scaling"] not in ("wolgemuth", "none"):
            raise ConfigError(f"curve.scaling: must be wolgemuth or none, got {tab['scaling']!r}")
        c.scaling = tab["scaling"]
    if "start" in tab:
        if tab["start"] not in ("secant", "shift", "previous", "auto"):
            raise ConfigError("curve.start: must be secant, shift, previous or auto, got "
                              f"{tab['start']!r}")
        c.start = tab["start"]
    if "quantum" in tab:
        q = tab["quantum"]
        c.quantum = q if q == "ds" else _positive(q, "curve.quantum")


def _check_scenes(c: Curve, axes: dict, base_scene) -> None:
    """Every curve's scene at both ends of the range must be valid."""
    import itertools

    from solver.bifurcation.frame import with_value

    for combo in itertools.product(*axes.values()):
        sc = base_scene
        try:
            for k, v in zip(axes, combo, strict=True):
                sc = with_value(sc, k, v)
            for p in (c.lo, c.hi):
                with_value(sc, c.key, p)
        except (ConfigError, ValueError) as exc:
            raise ConfigError(f"curve.range: {exc}") from None


# ---- segments -------------------------------------------------------------------------------


def _guess_at(sweep, scene) -> float:
    """The anchor's omega guess: curve.guess, scaled like omega ~ a / (mu L^2) on request."""
    from pipeline.sweeps.spec import wolgemuth_scaled

    c = sweep.curve
    g = c.guess
    if c.scaling == "wolgemuth":
        g = wolgemuth_scaled(g, scene, sweep.base_scene)
    return float(g)


def segments(sweep) -> list[dict]:
    """Every segment of every curve: {curve, point, p0, p_end, through, guess, toml, hash}."""
    from pipeline.sweeps.spec import code_fingerprint
    from solver.bifurcation.frame import with_value

    c = sweep.curve
    out = []
    fp = code_fingerprint()
    for ci, point in enumerate(sweep.points()):
        scene = sweep.scene_for(point)
        toml = scene.to_toml()
        a = c.anchors
        legs = [(a[0], c.lo)] + list(zip(a[:-1], a[1:], strict=True)) + [(a[-1], c.hi)]
        for p0, p1 in legs:
            if p0 == p1:
                continue
            guess = _guess_at(sweep, with_value(scene, c.key, p0))
            seg = {"curve": ci, "point": point, "p0": p0, "p_end": p1, "through": c.through,
                   "guess": guess, "toml": toml, "name": sweep.name, "opts": c.to_dict()}
            blob = json.dumps({k: seg[k] for k in ("p0", "p_end", "through", "guess", "toml",
                                                   "opts")}, sort_keys=True) + fp
            seg["hash"] = hashlib.sha256(blob.encode()).hexdigest()[:16]
            out.append(seg)
    return out


def _point_dataset(pt, h_next: float, index: int, seg: dict):
    from pipeline.sweeps.hopf import _state_vars
    from pipeline.sweeps.store import provenance

    ss = pt.steady
    ds = xr.Dataset(_state_vars(ss.X, ss.D))
    ds.attrs.update(provenance(ss.scene))
    ds.attrs.update(pt.as_dict())
    ds.attrs.update({"h_next": float(h_next), "index": int(index), "segment": seg["hash"],
                     "curve_key": seg["opts"]["key"], "whirl_kind": "curve-point"})
    return ds


def _load_points(folder: Path, scene, key: str):
    """The stored points of a segment (in order) as CurvePoints with their steady states."""
    from solver.bifurcation.frame import with_value
    from solver.bifurcation.hopf_curve import FIGURES, CurvePoint
    from solver.bifurcation.steady import SteadyState

    pts = []
    for f in sorted(folder.glob("[0-9]*.nc")):
        with xr.open_dataset(f) as ds:
            a = dict(ds.attrs)
            X, D = ds["X"].values.copy(), ds["D"].values.copy()
        sc = with_value(with_value(scene, key, a["p"]), "motor.frequency", a["omega_hb"])
        ss = SteadyState(scene=sc, X=X, D=D, omega_hz=a["omega_hb"], residual_u=a["residual"],
                         residual_w=0.0, iterations=0, wall_time_s=0.0)
        kw = {k: a[k] for k in FIGURES}
        pt = CurvePoint(rightmost=bool(a["rightmost"]),
                        eigenvalue=complex(a["eig_re"], a["eig_im"]), steady=ss, **kw)
        pt.h_next = float(a["h_next"])
        pts.append(pt)
    return pts


def segment_task(seg: dict, folder: str, stored_only: bool = False) -> dict:
    """Dask task: follow one segment (solver.bifurcation.hopf_curve.follow), storing each
    point as it is computed; resumes after the stored points; returns the points' figures,
    the end reason and the costs (wall and CPU time of this call). stored_only: compute
    nothing; an unfinished segment ends "incomplete" with the points stored so far."""
    from pipeline.sweeps.store import write_atomic
    from solver.bifurcation.hopf_curve import follow
    from solver.config import scene_from_toml

    t0, c0 = time.perf_counter(), time.process_time()
    d = Path(folder) / seg["hash"]
    d.mkdir(parents=True, exist_ok=True)
    o = seg["opts"]
    scene = scene_from_toml(seg["toml"], name=seg["name"])
    done = _load_points(d, scene, o["key"])
    n_stored = len(done)
    end_file = d / "end.json"
    if end_file.is_file():
        info = json.loads(end_file.read_text())
        return _summary(seg, done, info["end"], info.get("bautin", []), n_stored, t0, c0)
    if stored_only:
        return _summary(seg, done, f"incomplete: {n_stored} points stored (whirl map resumes)",
                        [], n_stored, t0, c0)

    def store(pt, h):
        idx = store.n
        write_atomic(_point_dataset(pt, h, idx, seg), d / f"{idx:04d}.nc")
        store.n += 1
    store.n = n_stored

    def say(s):
        print(f"[{seg['name']} curve {seg['curve']} {o['key']} {seg['p0']:g}->"
              f"{seg['p_end']:g}] {s.strip()}", flush=True)

    res = follow(scene, o["key"], seg["p0"], seg["p_end"], through=seg["through"],
                 done=done, on_point=store, guess=seg["guess"], h0=o["step"],
                 h_min=o["step_min"], h_max=o["step_max"], start=o.get("start"),
                 rtol=o["rtol"], quantum=_quantum(o, scene), log=say)
    bautin = [b.as_dict() for b in res.bautin]
    tmp = end_file.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps({"end": res.end, "bautin": bautin}))
    os.replace(tmp, end_file)
    return _summary(seg, res.points, res.end, bautin, n_stored, t0, c0)


def _quantum(o: dict, scene):
    q = o.get("quantum")
    return scene.rod.ds if q == "ds" else q


def _summary(seg, pts, end, bautin, n_stored, t0, c0) -> dict:
    return {"hash": seg["hash"], "curve": seg["curve"], "point": seg["point"],
            "p0": seg["p0"], "p_end": seg["p_end"], "end": end, "bautin": bautin,
            "points": [p.as_dict() for p in pts], "n_stored": n_stored,
            "n_computed": len(pts) - n_stored, "wall_time_s": time.perf_counter() - t0,
            "cpu_time_s": time.process_time() - c0}


def run_map(sweep, scheduler=None, workers=None, client=None, results="results",
            stream=None, stored_only: bool = False) -> dict:
    """Every segment of the sweep's curves as Dask tasks (stored points skipped); returns
    the outcome for ``build_curve_cube``. stored_only: read what is stored, compute nothing
    (unfinished segments end "incomplete")."""
    import contextlib
    import sys

    from distributed import as_completed

    from pipeline.sweeps.execute import _start_workers, open_client, warm_numba
    from pipeline.sweeps.spec import code_fingerprint
    from solver.version import code_version

    err = stream or sys.stderr
    segs = segments(sweep)
    folder = Path(results) / sweep.name / "curve"
    t0 = time.perf_counter()
    warm_numba(lock=True)
    ctx = contextlib.nullcontext(client) if client is not None else open_client(scheduler, workers)
    out = []
    with ctx as cl:
        folder.mkdir(parents=True, exist_ok=True)
        _start_workers(cl)
        futs = [cl.submit(segment_task, s, str(folder), stored_only, pure=False,
                          key=f"curve-{s['hash']}") for s in segs]
        for i, fut in enumerate(as_completed(futs), 1):
            r = fut.result()
            out.append(r)
            err.write(f"{sweep.name}: segment {i}/{len(segs)} done ({r['p0']:g} -> "
                      f"{r['p_end']:g}: {len(r['points'])} points, {r['n_computed']} computed, "
                      f"{r['end']}; {time.perf_counter() - t0:.1f} s)\n")
            err.flush()
    return {"segments": out, "code_version": code_version(),
            "code_fingerprint": code_fingerprint(), "wall_time_s": time.perf_counter() - t0}
