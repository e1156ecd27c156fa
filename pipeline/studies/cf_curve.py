"""CF curves (issue 29, item 2): the cyclic fold of the overwhirling branch continued in a
second parameter, from the fold of a computed diagram (`whirl cf-curve`, `make cf-curves`).

A curve starts from the fold of results/diagram-<name>.nc (the whirling scene: CF =
1200.6 Hz at a = 0.007 g um^3/s^2, L_f = 4.5 um): the fold orbit and the orbits HALF_WIDTH
places on each side of it along the down segment are the first bracket. From there two
segments, one towards each end of the range, run as Dask tasks on the sweep engine's client
(LocalCluster by default, a scheduler address for a cluster); each re-locates the fold at
its values in turn (solver.bifurcation.fold_curve.follow: the previous fold's bracket as
Newton's starts, the frequencies scaled by the secant of ln CF against ln p). After every
point a segment rewrites its store, results/cf-<study>/<segment>.nc (the points so far and
the last bracket's states), so an interrupted curve resumes at its next value. The curve's
first value is the diagram's own parameter: the fold re-located there must give the
diagram's CF (a check of the re-location, reported).

The cube results/cf-<study>.nc (dimension point, in increasing p; `whirl query` reads it):
p, omega_cf (Hz) with omega_cf_tol = max(parabola tolerance, |CF(2 x steps) - CF|), the fold
orbit's period, axis angle and Floquet multipliers (the fold's, nearest +1, and the trivial
one: at a fold of cycles they form a Jordan pair at +1, split by the flow's error, whose
mean is well conditioned), the bracket moves and refinements, the cost; attrs: the HB
curve's omega_HB at each p where the curve cube results/curve-<study>.nc covers it
(band_percent = 100 (HB - CF) / HB), the power-law fit of CF, provenance.

Studies (CURVES): "bending" (moduli.a, the Fig. 3a grid 0.0025-0.02 on its values), "twist"
(moduli.a3, the Fig. 3b grid 0.0125-0.1 on its values) and "length" (rod.filament_length,
3.5-6.5 um in steps of 8 ds: the point count changes with L_f, and the bracket's states are
carried to each count by continuing the tip's helix, fold_curve.resample); and rod.radius for
Fig. 4 ("radius-a-0.005", "radius-a-0.01", "radius-length-5.5", "radius-length-6.5"). Fig. 4's
scenes are not the diagram's (a = 0.005 or 0.01, pitch 1.5 um, L_f 4.5-6.5 um), so such a curve
first carries the diagram's fold to its scene along CurveSpec.via, one re-location per step
(base_task, stored in results/cf-<study>/base.nc; base_of: continue another study's carried
fold), and its segments start there. A change of r0 or pitch moves the rest helix: the
bracket's states go to the new helix with their deformation kept in the material frame
(fold_curve.reshape).
"""

from __future__ import annotations

import json
import math
import os
import sys
import time as _time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from solver.config import ConfigError

RESULTS = Path("results")
HALF_WIDTH = 2  # bracket: the fold orbit and the orbits this many places on each side
SEGMENTS = ("down", "up")


@dataclass(frozen=True)
class CurveSpec:
    """One CF curve: the parameter, its values on each side of the diagram's, the flow."""

    study: str
    key: str
    down: tuple  # values below the diagram's (decreasing)
    up: tuple  # values above (increasing)
    diagram: str = "whirling"
    steps: int = 256
    quantum: float | None = None  # the key's grid (rod.filament_length: ds)
    via: tuple = ()  # ((key, value), ...): the diagram's fold carried to the curve's scene
    hb_curve: str = ""  # the HB curve's study (results/curve-<hb_curve>.nc; default: study)
    hb_sel: tuple = ()  # ((dimension, value), ...): which of that cube's curves
    base_of: str = ""  # another CF study whose base (its via's end) this via continues

    def out(self, results=RESULTS) -> Path:
        return Path(results) / f"cf-{self.study}.nc"

    def store(self, segment: str, results=RESULTS) -> Path:
        return Path(results) / f"cf-{self.study}" / f"{segment}.nc"


DS = 0.03125  # um: the whirling scene's ds
R0_DOWN = (0.12, 0.1, 0.085, 0.07)  # um: Fig. 4's grid (0.07, 0.1, 0.14, 0.2) and between
R0_UP = (0.17, 0.2)
R0_DOWN_4B = (0.12, 0.1)  # Fig. 4b's HB curves start at 0.05 um; its grid's 0.07 left out
                          # for cost (rods of 177 and 209 points)
TO_FIG4 = (("moduli.a", 0.006), ("moduli.a", 0.005), ("rod.pitch", 1.5))  # Fig. 4's a, pitch
CURVES = {
    "bending": CurveSpec("bending", "moduli.a",
                         down=(0.006, 0.005, 0.0042, 0.0035, 0.003, 0.0025),
                         up=(0.008, 0.009, 0.01, 0.0115, 0.0132, 0.015, 0.0175, 0.02)),
    "twist": CurveSpec("twist", "moduli.a3",
                       down=(0.04, 0.032, 0.025, 0.02, 0.016, 0.0125), up=(0.0625, 0.078, 0.1)),
    "length": CurveSpec("length", "rod.filament_length",
                        down=tuple(4.5 - k * 8 * DS for k in range(1, 5)),
                        up=tuple(4.5 + k * 8 * DS for k in range(1, 9)), quantum=DS),
    # Fig. 4a (r0 at L_f = 4.5 um, a = 0.005 and 0.01, pitch 1.5 um); the first is also
    # Fig. 4b's L_f = 4.5 um curve (the same scene)
    "radius-a-0.005": CurveSpec("radius-a-0.005", "rod.radius", down=R0_DOWN, up=R0_UP,
                                via=TO_FIG4, hb_curve="radius-a", hb_sel=(("a", 0.005),)),
    "radius-a-0.01": CurveSpec("radius-a-0.01", "rod.radius", down=R0_DOWN, up=R0_UP,
                               via=(("moduli.a", 0.0085), ("moduli.a", 0.01),
                                    ("rod.pitch", 1.5)),
                               hb_curve="radius-a", hb_sel=(("a", 0.01),)),
    # Fig. 4b (r0 at a = 0.005, pitch 1.5 um, L_f = 5.5 and 6.5 um; 4.5 um is radius-a-0.005):
    # the fold carried on from radius-a-0.005's base in L_f steps of 8 ds
    "radius-length-5.5": CurveSpec("radius-length-5.5", "rod.radius", down=R0_DOWN_4B,
                                   up=R0_UP, quantum=None,
                                   via=tuple(("rod.filament_length", 4.5 + k * 8 * DS)
                                             for k in range(1, 5)),
                                   hb_curve="radius-length", hb_sel=(("L_f", 5.5),),
                                   base_of="radius-a-0.005"),
    "radius-length-6.5": CurveSpec("radius-length-6.5", "rod.radius", down=R0_DOWN_4B,
                                   up=R0_UP,
                                   # 16 ds steps (8 where one fails: follow halves)
                                   via=(("rod.filament_length", 6.0),
                                        ("rod.filament_length", 6.5)),
                                   hb_curve="radius-length", hb_sel=(("L_f", 6.5),),
                                   base_of="radius-length-5.5"),
}
# the CF curve drawn with each curve of an HB curve cube: (HB study, its selection) -> CF study
CF_OF_HB = {(c.hb_curve or c.study, c.hb_sel): c.study for c in CURVES.values()}
CF_OF_HB[("radius-length", (("L_f", 4.5),))] = "radius-a-0.005"


# ---- the first bracket ------------------------------------------------------------------------

def diagram_seeds(path: Path, half: int = HALF_WIDTH):
    """(scene, seeds, CF) from a diagram cube: the fold orbit of its down segment and the
    orbits ``half`` places on each side of it there, in branch order."""
    from pipeline.studies.diagram import _segments_in_order
    from pipeline.sweeps.query import load_if_exists
    from solver.bifurcation.fold_curve import FoldSeed
    from solver.config import scene_from_toml

    ds = load_if_exists(Path(path))
    if ds is None:
        raise ConfigError(f"{path}: no diagram cube (make diagram)")
    if "is_fold" not in ds or "segment" not in ds:
        raise ConfigError(f"{path}: not a diagram cube (no is_fold / segment)")
    order = _segments_in_order(ds).get("down")
    fold = [k for k, i in enumerate(order if order is not None else []) if ds["is_fold"][i]]
    if not fold:
        raise ConfigError(f"{path}: its down segment has no fold (CF)")
    j = fold[0]
    if j - half < 0 or j + half >= len(order):
        raise ConfigError(f"{path}: fewer than {half} orbits on a side of the fold")
    seeds = [FoldSeed(X=ds["X"].values[i], D=ds["D"].values[i],
                      T=float(ds["period"].values[i]), omega=float(ds["omega"].values[i]))
             for i in (order[j - half], order[j], order[j + half])]
    scene = scene_from_toml(ds.attrs["config_toml"])
    return scene, seeds, float(ds.attrs["cf"])


# ---- one segment (a Dask task) ----------------------------------------------------------------

def _point_row(fp) -> dict:
    mu, triv = fp.multiplier, complex(math.nan, math.nan)
    if fp.multipliers is not None and 0 <= fp.trivial < len(fp.multipliers):
        triv = complex(fp.multipliers[fp.trivial])
    return {"p": fp.p, "omega_cf": fp.cf, "omega_cf_tol": fp.tol,
            "omega_cf_tol_parabola": fp.tol_parabola, "omega_cf_2n": fp.cf_2n, "period": fp.T,
            "axis_angle_max": fp.amplitude, "fold_multiplier_re": mu.real,
            "fold_multiplier_im": mu.imag, "trivial_multiplier": triv.real,
            "pair_mean": 0.5 * (mu.real + triv.real), "shifts": fp.shifts,
            "refinements": fp.refinements, "newton": fp.newton, "flows": fp.flows,
            "wall_time": fp.wall_s}


def _write_store(path: Path, rows: list, seeds, attrs: dict) -> None:
    import xarray as xr

    from pipeline.sweeps.store import write_atomic

    ds = xr.Dataset({k: ("cf_point", np.array([r[k] for r in rows], float)) for k in rows[0]})
    for name in ("X", "D"):
        arr = np.array([getattr(s, name) for s in seeds])
        dims = ("seed", "point", "xyz") if name == "X" else ("seed", "point", "director", "xyz")
        ds[f"seed_{name}"] = (dims, arr)
    ds["seed_T"] = ("seed", np.array([s.T for s in seeds]))
    ds["seed_omega"] = ("seed", np.array([s.omega for s in seeds]))
    ds.attrs.update(attrs)
    write_atomic(ds, path)


def _read_store(path: Path, spec: CurveSpec, segment: str):
    """(rows, seeds, code version) of a segment's store written with the same spec, else
    ([], None, "")."""
    from pipeline.sweeps.query import load_if_exists
    from solver.bifurcation.fold_curve import FoldSeed

    ds = load_if_exists(path)
    if ds is None or ds.attrs.get("spec_json") != _spec_json(spec, segment):
        return [], None, ""
    rows = [{k: float(ds[k].values[i]) for k in ds.data_vars if ds[k].dims == ("cf_point",)}
            for i in range(ds.sizes["cf_point"])]
    seeds = [FoldSeed(ds["seed_X"].values[s], ds["seed_D"].values[s],
                      float(ds["seed_T"].values[s]), float(ds["seed_omega"].values[s]))
             for s in range(ds.sizes["seed"])]
    return rows, seeds, str(ds.attrs.get("code_version", ""))


def _spec_json(spec: CurveSpec, segment: str) -> str:
    values = [list(v) for v in spec.via] if segment == "base" else list(getattr(spec, segment))
    d = {"key": spec.key, "values": values, "diagram": spec.diagram, "steps": spec.steps,
         "segment": segment}
    if spec.via:
        d["via"] = [list(v) for v in spec.via]
    if spec.base_of:
        d["base_of"] = spec.base_of
    return json.dumps(d)


def bases(spec: CurveSpec) -> list[CurveSpec]:
    """The specs whose base this curve starts from, first to last (base_of's chain, then the
    curve itself); [] for a curve on the diagram's own scene."""
    chain = []
    s = spec if spec.via else None
    while s is not None:
        chain.insert(0, s)
        s = CURVES[s.base_of] if s.base_of else None
    return chain


def full_via(spec: CurveSpec) -> tuple:
    """The steps from the diagram's scene to the curve's: base_of's, then its own."""
    return tuple(step for s in bases(spec) for step in s.via)


def _complete_base(spec: CurveSpec, results):
    """(rows, seeds) of a study's finished base store; ConfigError if it is not finished."""
    rows, seeds, _ = _read_store(spec.store("base", results), spec, "base")
    if len(rows) != len(spec.via):
        raise ConfigError(f"cf curve {spec.study}: its base ({spec.store('base', results)}) "
                          f"has {len(rows)} of {len(spec.via)} steps")
    return rows, seeds


def _via_scene(scene, via):
    from solver.bifurcation.frame import with_value

    for key, value in via:
        scene = with_value(scene, key, value)
    return scene


def base_task(spec_d: dict, results: str = str(RESULTS)) -> dict:
    """The diagram's fold carried to a curve's own scene along spec.via, one re-location per
    step (fold_curve.follow with one value), stored in results/cf-<study>/base.nc after each
    (a rerun resumes); returns the steps' rows."""
    from solver.bifurcation.fold_curve import POINT_KEYS, FoldCurveError, follow
    from solver.bifurcation.frame import value_of
    from solver.version import code_version

    spec = CurveSpec(**spec_d)

    def say(s):
        sys.stderr.write(f"[cf-{spec.study} base] {s}\n")

    t0 = _time.perf_counter()
    scene, seeds, cf0 = diagram_seeds(Path(results) / f"diagram-{spec.diagram}.nc")
    if spec.base_of:  # continue from the other study's carried fold
        other = CURVES[spec.base_of]
        _, seeds = _complete_base(other, results)
        scene = _via_scene(scene, full_via(other))
    store = spec.store("base", results)
    rows, stored, made_by = _read_store(store, spec, "base")
    if rows:
        say(f"resuming after {len(rows)} of {len(spec.via)} steps")
        scene, seeds = _via_scene(scene, spec.via[:len(rows)]), stored
    attrs = {"spec_json": _spec_json(spec, "base"), "code_version": code_version(),
             "cf_diagram": cf0}
    for key, value in spec.via[len(rows):]:
        def on_point(fp, key=key, value=value):
            if fp.p == value:  # not a midpoint that follow inserted after a failed step
                rows.append(_point_row(fp))
                _write_store(store, rows, fp.seeds, attrs)

        pts, end = follow(scene, key, seeds, float(value_of(scene, key)), [value],
                          quantum=scene.rod.ds if key in POINT_KEYS else None,
                          steps=spec.steps,
                          on_point=on_point, log=say)
        if end:
            raise FoldCurveError(f"cf curve {spec.study}: carrying the fold to {key} = "
                                 f"{value:g} failed ({end})")
        scene, seeds = _via_scene(scene, [(key, value)]), pts[-1].seeds
    return {"rows": rows, "wall_s": _time.perf_counter() - t0,
            "code_version": made_by or code_version()}


def segment_task(spec_d: dict, segment: str, results: str = str(RESULTS)) -> dict:
    """One segment of a CF curve (module doc), resumable; returns its rows and end."""
    from solver.bifurcation.fold_curve import follow
    from solver.bifurcation.frame import value_of
    from solver.version import code_version

    spec = CurveSpec(**spec_d)

    def say(s):
        sys.stderr.write(f"[cf-{spec.study} {segment}] {s}\n")

    t0 = _time.perf_counter()
    scene, seeds, cf0 = diagram_seeds(Path(results) / f"diagram-{spec.diagram}.nc")
    base = []
    if spec.via:  # start from the fold carried to the curve's scene (base_task, run first)
        base, seeds = _complete_base(spec, results)
        scene = _via_scene(scene, full_via(spec))
    p0 = float(value_of(scene, spec.key))
    values = list(getattr(spec, segment))
    if segment == "down":
        values = [p0, *values]  # the diagram's own value first: the re-location's check
    store = spec.store(segment, results)
    rows, stored, made_by = _read_store(store, spec, segment)
    if rows:
        say(f"resuming after {len(rows)} stored points")
    elif base and segment == "down":  # p0's point is the base's last step
        rows = [dict(base[-1], p=p0)]
        stored = seeds
    p_start = p0
    if rows:
        seeds, p_start = stored, rows[-1]["p"]
        values = values[len(rows):]
    attrs = {"spec_json": _spec_json(spec, segment), "code_version": code_version(),
             "cf_diagram": cf0}

    def on_point(fp):
        rows.append(_point_row(fp))
        _write_store(store, rows, fp.seeds, attrs)

    pts, end = follow(scene, spec.key, seeds, p_start, values, quantum=spec.quantum,
                      steps=spec.steps, on_point=on_point, log=say)
    if pts:
        made_by = code_version() if not made_by or made_by == code_version() else \
            f"{made_by} then {code_version()}"
    return {"rows": rows, "end": end, "wall_s": _time.perf_counter() - t0, "p0": p0,
            "code_version": made_by or code_version(),
            "cf_diagram": cf0, "config_toml": scene.to_toml(), "scene_name": scene.name}


# ---- the curve ----------------------------------------------------------------------------

def run_curve(spec: CurveSpec, scheduler: str | None = None, workers: int | None = None,
              results=RESULTS, log=None) -> Path:
    """Both segments as Dask tasks, then the cube (module doc)."""
    import dataclasses

    from pipeline.sweeps.execute import gather_named, open_client

    say = log or (lambda s: sys.stderr.write(s + "\n"))
    t0 = _time.perf_counter()
    load0 = list(os.getloadavg())
    spec_d = dataclasses.asdict(spec)

    def done(w, r):
        say(f"cf-{spec.study}: segment {w} done in {r['wall_s']:.0f} s "
            f"({len(r['rows'])} points{'; ' + r['end'] if r['end'] else ''})")

    with open_client(scheduler, workers or 2) as client:
        for s in bases(spec):  # first to last; each resumes from its store
            say(f"cf-{spec.study}: the fold carried along {s.via} first ({s.study}'s base)")
            base = client.submit(base_task, dataclasses.asdict(s), str(results),
                                 key=f"cf-{s.study}-base", pure=False).result()
            say(f"cf-{spec.study}: {s.study}'s base done in {base['wall_s']:.0f} s")
        out = gather_named(client, segment_task, SEGMENTS, (spec_d, str(results)),
                           key=f"cf-{spec.study}", label=f"cf curve {spec.study} segment",
                           on_done=done)
    return write_cube(spec, out, _time.perf_counter() - t0, [load0, list(os.getloadavg())],
                      results)


def _fit(p, w) -> tuple:
    """omega_cf = c p^m by least squares in logs: (m, m_lo, m_hi, c), 95 % interval on m."""
    from scipy import stats

    if len(p) < 3:
        return (math.nan,) * 4
    r = stats.linregress(np.log(p), np.log(w))
    t = stats.t.ppf(0.975, len(p) - 2)
    return r.slope, r.slope - t * r.stderr, r.slope + t * r.stderr, math.exp(r.intercept)


def write_cube(spec: CurveSpec, segs: dict, wall_s: float = math.nan, load=None,
               results=RESULTS) -> Path:
    """results/cf-<study>.nc from the segments' rows (increasing p)."""
    import xarray as xr

    from pipeline.studies.maps import omega_hb_at
    from pipeline.sweeps.query import load_if_exists
    from pipeline.sweeps.spec import alias, key_meta
    from pipeline.sweeps.store import provenance, write_atomic
    from solver.config import scene_from_toml

    rows = [(w, r) for w in SEGMENTS for r in segs[w]["rows"]]
    if not rows:
        raise ConfigError(f"cf curve {spec.study}: no point was re-located")
    rows.sort(key=lambda wr: wr[1]["p"])
    pname = alias(spec.key)
    unit, doc = key_meta(spec.key)
    meta = {
        "omega_cf": ("Hz", "cyclic fold CF: least motor frequency of the overwhirling branch"),
        "omega_cf_tol": ("Hz", "CF tolerance: max(parabola refinement, |CF(2 x steps) - CF|)"),
        "omega_cf_tol_parabola": ("Hz", "CF tolerance of the parabola refinement alone"),
        "omega_cf_2n": ("Hz", "CF of the fold orbit re-solved with twice the flow steps"),
        "period": ("s", "period of the fold orbit in the motor's frame"),
        "axis_angle_max": ("degree", "largest angle between z and the helical axis along "
                                     "the fold orbit"),
        "fold_multiplier_re": ("1", "the fold orbit's non-trivial Floquet multiplier nearest "
                                    "+1, real part"),
        "fold_multiplier_im": ("1", "the same, imaginary part"),
        "trivial_multiplier": ("1", "the trivial Floquet multiplier (phase shift; exactly 1 "
                                    "for the exact flow), real part"),
        "pair_mean": ("1", "mean of the fold and trivial multipliers (a Jordan pair at +1 at a "
                           "fold of cycles; its mean is well conditioned)"),
        "shifts": ("1", "bracket moves before the fold lay inside it"),
        "refinements": ("1", "parabola refinements"),
        "newton": ("1", "Newton iterations of the point's orbit solves"),
        "flows": ("1", "flow maps computed (shooting and Floquet)"),
        "wall_time": ("s", "wall time of the point"),
    }
    vars_ = {pname: ("point", np.array([r["p"] for _, r in rows]),
                     {"units": unit, "long_name": doc})}
    for k, (u, ln) in meta.items():
        vars_[k] = ("point", np.array([r[k] for _, r in rows]), {"units": u, "long_name": ln})
    vars_["segment"] = ("point", np.array([SEGMENTS.index(w) for w, _ in rows], np.int8),
                        {"units": "1", "long_name": "curve segment (from the diagram's value)",
                         "flag_values": np.arange(len(SEGMENTS), dtype=np.int8),
                         "flag_meanings": " ".join(SEGMENTS)})
    p = vars_[pname][1]
    w = vars_["omega_cf"][1]
    hb_name = f"curve-{spec.hb_curve or spec.study}.nc"
    curve = load_if_exists(Path(results) / hb_name)
    hb = np.full_like(w, np.nan)
    if curve is not None:
        hb = omega_hb_at(curve, dict(spec.hb_sel), p)
    where = "".join(f", {k} = {v:g}" for k, v in spec.hb_sel)
    vars_["omega_hb"] = ("point", hb, {"units": "Hz", "long_name": "HB at the same p, from "
                                          f"the HB curve ({hb_name}{where}, interpolated)"})
    vars_["band_percent"] = ("point", 100.0 * (hb - w) / hb,
                             {"units": "percent", "long_name": "bistable band (HB - CF) / HB"})
    ds = xr.Dataset({k: (d, v, a) for k, (d, v, a) in vars_.items()})
    m, lo, hi, c = _fit(p, w)
    first = segs["down"] if "down" in segs else next(iter(segs.values()))
    scene = scene_from_toml(first["config_toml"])
    ds.attrs.update(provenance(scene))
    ds.attrs.update({
        "title": f"cyclic fold CF continued in {spec.key} (whirl cf-curve {spec.study})",
        "sweep_name": f"cf-{spec.study}",
        "curve_key": spec.key, "study": spec.study, "diagram": spec.diagram,
        "steps_per_period": spec.steps, "p0": first["p0"],
        "cf_diagram": first["cf_diagram"],
        "fit_m": m, "fit_m_lo": lo, "fit_m_hi": hi, "fit_c": c,
        "fit_note": "omega_cf = c p^m, least squares in logs, 95 % interval of m",
        "via_json": json.dumps(_via_rows(spec, results)),
        "segment_ends_json": json.dumps({w: s["end"] for w, s in segs.items()}),
        "segment_wall_s_json": json.dumps({w: s["wall_s"] for w, s in segs.items()}),
        "segment_code_versions_json": json.dumps({w: s.get("code_version", "")
                                                  for w, s in segs.items()}),
        "wall_time_s": wall_s,
        "load_average_start_end": json.dumps(load) if load else "",
    })
    out = spec.out(results)
    write_atomic(ds, out)
    return out


def _via_rows(spec: CurveSpec, results) -> list:
    """[[key, value, CF (Hz), tolerance (Hz)], ...]: the fold carried to the curve's scene."""
    out = []
    for s in bases(spec):
        rows, _, _ = _read_store(s.store("base", results), s, "base")
        out += [[k, v, r["omega_cf"], r["omega_cf_tol"]]
                for (k, v), r in zip(s.via, rows, strict=False)]
    return out


# ---- time-domain check: ramp-down runs at CF(p) +- 1 % ----------------------------------------

def ramp_out(spec: CurveSpec, p: float, results=RESULTS, cf: float | None = None) -> Path:
    tag = "" if cf is None else f"-cf{cf:g}"
    return Path(results) / f"cf-{spec.study}-rampdown-{p:g}{tag}.nc"


def ramp_check(spec: CurveSpec, p: float, scheduler=None, workers=None, results=RESULTS,
               log=None, cf: float | None = None) -> Path:
    """The paper's procedure at a point of the CF curve: overwhirl above HB(p), then switch to
    CF(p) x 1.01 (must stay overwhirled) and CF(p) x 0.99 (must return to twirling).

    The diagram's schedule (sweeps/diagrams/<diagram>.toml: 1500 Hz, 1.5 % above HB, until
    0.3 s) is carried to p on HB's time scale: r = HB(p) / HB(diagram), the overwhirling
    frequency 1.03 HB(p) (a margin for the scaling's inexactness), switch at 0.3 / r s,
    holds of 0.4 / r s (the same number of motor turns). HB(p) and CF(p) from
    results/cf-<study>.nc; p must be one of its points. cf (Hz): check about this value
    instead of the cube's (e.g. its 2 x steps value where the tolerance exceeds 1 %)."""
    import dataclasses

    from pipeline.studies.diagram import DiagramSpec, ramp_down
    from pipeline.sweeps.query import load_if_exists

    cube = load_if_exists(spec.out(results))
    if cube is None:
        raise ConfigError(f"{spec.out(results)}: no CF curve (whirl cf-curve {spec.study})")
    from pipeline.sweeps.spec import alias

    ps = cube[alias(spec.key)].values
    j = np.nonzero(np.isclose(ps, p, rtol=1e-9))[0]
    if not j.size:
        raise ConfigError(f"--at {p:g}: not a point of {spec.out(results)} "
                          f"({', '.join(f'{x:g}' for x in ps)})")
    given = cf
    cf, hb = float(cube["omega_cf"].values[j[0]]), float(cube["omega_hb"].values[j[0]])
    cf = cf if given is None else float(given)
    if not math.isfinite(hb):
        raise ConfigError(f"--at {p:g}: no HB there (the HB curve curve-{spec.study}.nc "
                          "does not cover it)")
    base = DiagramSpec.from_toml(Path("sweeps/diagrams") / f"{spec.diagram}.toml")
    with load_if_exists(Path(results) / f"diagram-{spec.diagram}.nc") as d:
        r = hb / float(d.attrs["p_hb"])
    t_switch = float(base.run_schedule[1]["start"]) / r
    dspec = dataclasses.replace(
        base, run_sets=[*base.run_sets, f"{spec.key}={p!r}"],
        run_schedule=[{"start": 0.0, "frequency": 1.03 * hb},
                      {"start": t_switch, "frequency": cf}])
    hold = 0.4 / r
    plan = [(1.01 * cf, "cf_above", hold), (0.99 * cf, "cf_below", hold)]
    return ramp_down(dspec, plan, out=ramp_out(spec, p, results, given), scheduler=scheduler,
                     workers=workers, log=log, cf=cf)



# ---- REPRODUCTION.md lines --------------------------------------------------------------------

def _in_band(cube, pname: str, td) -> str:
    """Where the time-domain omega_c (tilt 0.1 1/um) of results/<study>.nc lies in the band:
    (omega_c - CF) / (HB - CF) at each of its grid points the CF curve covers (0: at CF,
    1: at HB; outside [0, 1]: outside the band)."""
    if td is None or pname not in td.dims:
        return "-"
    p, w = cube[pname].values, cube["omega_cf"].values
    out = []
    for x, oc in zip(td[pname].values, td["omega_c"].values, strict=True):
        if not (p.min() <= x <= p.max()) or not np.isfinite(oc):
            continue
        cf = math.exp(np.interp(math.log(x), np.log(p), np.log(w)))
        hb = math.exp(np.interp(math.log(x), np.log(p), np.log(cube["omega_hb"].values)))
        out.append(f"{x:g}: {(oc - cf) / (hb - cf):.2f}")
    return ", ".join(out) or "-"


def _ramp_lines(spec: CurveSpec, results) -> list[str]:
    from pipeline.sweeps.query import load_if_exists

    lines = []
    for path in sorted(Path(results).glob(f"cf-{spec.study}-rampdown-*.nc")):
        ds = load_if_exists(path)
        names = {int(v): k for k, v in zip(ds["outcome"].attrs["flag_meanings"].split(),
                                           ds["outcome"].attrs["flag_values"], strict=True)}
        cf = float(ds.attrs["cf_checked_hz"])
        runs = "; ".join(
            f"{float(ds['omega_after'][i]):.1f} Hz (CF x {float(ds['omega_after'][i]) / cf:.2f})"
            f" {names[int(ds['outcome'][i])]}, decided {float(ds['t_decided'][i]):.3g} s after "
            f"the switch, ran {float(ds['run_length'][i]):.3g} s"
            for i in range(ds.sizes["run"]))
        lines.append(f"- `{path.name}` ({ds.attrs['code_version']}), about CF = {cf:.2f} Hz: "
                     f"{runs}.")
    return lines


PAIR_OK = 0.05  # |pair mean - 1| beyond this: the fold orbit's multipliers are not resolved


def _pair_summary(p, pm, rechecked=None) -> str:
    """The fold pair's mean where it is within PAIR_OK of 1, and the points where it is not
    (there the flow map at this many steps does not resolve the fold orbit's multipliers,
    though CF itself carries its 2 x steps tolerance). rechecked: {p: pair mean} recomputed
    with the fixed Floquet step (pipeline.reports.cf_pair_recheck), which replaces the stored
    value at those p and is marked "(r)"."""
    rechecked = rechecked or {}
    pm = np.array([rechecked.get(float(x), y) for x, y in zip(p, pm, strict=True)], float)
    ok = np.abs(pm - 1.0) <= PAIR_OK
    out = f"{np.nanmin(pm[ok]):.3f}-{np.nanmax(pm[ok]):.3f}" if ok.any() else "-"
    if not ok.all():
        out += "; not resolved at " + ", ".join(f"{x:g} ({y:.3g})"
                                                for x, y in zip(p[~ok], pm[~ok], strict=True))
    if rechecked:
        out += "; (r) at " + ", ".join(f"{x:g}" for x in sorted(rechecked))
    return out


def _stored_recheck(results) -> dict | None:
    """results/cf-pair-recheck.json (pipeline.reports.cf_pair_recheck), or None."""
    from pipeline.reports.cf_pair_recheck import OUT

    path = Path(results) / OUT.name
    return json.loads(path.read_text()) if path.is_file() else None


def _rechecked_pairs(r) -> dict:
    """{study: {p: pair mean}} from the recheck's JSON ({} without it)."""
    out: dict = {}
    for e in (r or {}).get("entries", []):
        out.setdefault(e["study"], {})[float(e["p"])] = float(e["pair_mean"])
    return out


def _recheck_lines(r) -> list[str]:
    """The recheck's own line under the CF table (stored -> recomputed, per segment end)."""
    from pipeline.reports.cf_pair_recheck import OUT

    if r is None:
        return []
    es = r["entries"]
    return ["", f"(r): the fold pair recomputed at the stored fold orbit of a segment end "
            f"(`python -m pipeline.reports.cf_pair_recheck`, `results/{OUT.name}`, code "
            f"{r['code_version']}, {r['wall_time_s']:.0f} s) with the Floquet products' "
            "difference step fixed (the old step, ~1e-10 in the chart about the bracket's "
            "middle orbit, let round-off into the multipliers): "
            + "; ".join(f"{e['study']} at {e['p']:g}: {e['pair_mean_stored']:.4g} -> "
                        f"{e['pair_mean']:.4f} (trivial {e['trivial']:.4f}, fold "
                        f"{e['fold']:.4f})" for e in es)
            + ". The other points' fold orbits are not stored, so their pairs stand as "
            "computed; where they are far from 1 they are likely the same round-off."]


def reproduction_lines(results=RESULTS) -> list[str]:
    """The CF-curve section of REPRODUCTION.md (empty without a results/cf-*.nc)."""
    from pipeline.sweeps.query import load_if_exists
    from pipeline.sweeps.spec import alias

    rows, ramps, vias, ends_of_band = [], [], [], []
    recheck = _stored_recheck(results)
    rechecked = _rechecked_pairs(recheck)
    for study, spec in CURVES.items():
        cube = load_if_exists(spec.out(results))
        if cube is None:
            continue
        pname = alias(spec.key)
        p, w, hb = (cube[v].values for v in (pname, "omega_cf", "omega_hb"))
        a = cube.attrs
        ok = np.isfinite(hb)
        mh = _fit(p[ok], hb[ok])
        band = cube["band_percent"].values[ok]
        pm = cube["pair_mean"].values
        td = load_if_exists(Path(results) / f"{spec.hb_curve or study}.nc")
        if td is not None and spec.hb_sel:
            sel = {k: v for k, v in spec.hb_sel if k in td.dims}
            td = td.sel(sel, method="nearest") if sel else td
        ends = json.loads(a["segment_ends_json"])
        rows.append(
            f"| {study} ({pname}) | {p.min():.4g}-{p.max():.4g} ({p.size}) | {w.min():.1f}-"
            f"{w.max():.1f} | {a['fit_m']:.4f} [{a['fit_m_lo']:.4f}, {a['fit_m_hi']:.4f}] | "
            f"{mh[0]:.4f} [{mh[1]:.4f}, {mh[2]:.4f}] | {band.min():.2f}-{band.max():.2f} | "
            f"{np.nanmax(cube['omega_cf_tol'].values):.2g} | {_pair_summary(p, pm, rechecked.get(study))} | "
            f"{_in_band(cube, pname, td)} | "
            f"{'; '.join(f'{k}: {v}' for k, v in ends.items() if v) or 'all values reached'} |")
        ramps += _ramp_lines(spec, results)
        if ok.sum() >= 2:
            pk, bk = p[ok], cube["band_percent"].values[ok]
            lo, hi = int(np.argmin(pk)), int(np.argmax(pk))
            ends_of_band.append(f"{study}: {bk[lo]:.1f} % at {pname} = {pk[lo]:g} -> "
                                f"{bk[hi]:.1f} % at {pk[hi]:g}")
        via = json.loads(a.get("via_json", "[]"))
        if via:
            vias.append(f"- {study}: " + ", ".join(f"{alias(k)} = {v:g} (CF {cf:.2f} +- {t:.2g})"
                                                   for k, v, cf, t in via))
    if not rows:
        return []
    return [
        "## CF curves omega_CF(p) (whirl cf-curve, results/cf-*.nc)",
        "",
        "The cyclic fold of the overwhirling branch re-located at each p from the previous p's "
        "fold (solver/bifurcation/fold_curve.py: three orbits about the fold at fixed shape "
        "coordinate, omega free, the parabola refinement, the fold orbit re-solved with twice "
        "the flow steps), from the fold of results/diagram-whirling.nc (256 steps per period). "
        "m: omega_CF = c p^m (95 % interval); HB's exponent over the same p beside it (the HB "
        "curve interpolated). Band: (HB - CF) / HB. tol: the largest CF tolerance, max(parabola, "
        "|CF(2 x steps) - CF|). Fold pair: the mean of the fold and trivial Floquet multipliers "
        "(a Jordan pair at +1 for the exact flow map; beyond 0.05 from 1 the fixed-step map "
        "does not resolve the fold orbit's multipliers: more steps are needed there). omega_c "
        "in the band: (omega_c - CF) / (HB - CF) of the time-domain critical frequency (tilt "
        "0.1 1/um) at the grid's p.",
        "",
        "| curve | p range (points) | CF (Hz) | m (CF) | m (HB, same p) | band (% of HB) | "
        "tol (Hz) | fold pair | omega_c in the band | ends |",
        "|---|---|---|---|---|---|---|---|---|---|",
        *rows,
        *_recheck_lines(recheck),
        "",
        "The band's width against p, (HB - CF) / HB from the smallest to the largest p of each "
        "curve (in mu it is constant: the exact scaling): " + "; ".join(ends_of_band) + ".",
        *(["", "Curves on another scene than the diagram's (Fig. 4): the diagram's fold carried "
               "there first, step by step (CF in Hz at each step):"] + vias if vias else []),
        *([""] + ["Ramp-down checks at CF(p) +- 1 % (the paper's procedure carried to p on HB's "
                  "time scale: overwhirled at 1.03 HB(p), then switched):"] + ramps
          if ramps else []),
        "",
    ]
