"""Sweep files: schema, validation, the grid of runs and the bisection drivers.

A sweep file (sweeps/*.toml)::

    [sweep]
    name = "bending"                 # optional; default: the file's stem
    scene = "scenes/table1.toml"     # base scene, relative to the sweep file
    mode = "grid"                    # "grid", "bisect", "hopf" or "continuation"
    description = "..."              # optional

    [set]                            # overrides of the base scene, "section.key" = value
    "moduli.a" = 0.005

    [axes]                           # sweep axes: any scene key
    "moduli.a" = [0.0025, 0.005, 0.01]                             # explicit values
    "rod.radius" = { start = 0.1, stop = 0.3, num = 5 }            # linear range
    "fluid.mu" = { start = 5e-7, stop = 4e-6, num = 4, spacing = "log" }

    [bisect]                         # mode = "bisect" only
    key = "motor.frequency"          # the bisected key (or e.g. "initial.tilt_curvature")
    guess = 1500.0                   # starting guess at the base scene
    scaling = "wolgemuth"            # "wolgemuth": guess * (a/a0) (mu0/mu) (L0/L)^2; "none"
    rtol = 0.01                      # stop when (hi - lo) / sqrt(hi lo) <= rtol
    factor = 2.0                     # bracket expansion factor
    max_runs = 16                    # runs per bisection at most
    undecided = "leaning"            # "leaning": use an undecided run's leaning; "stop"
    lower = 0.01                     # optional bounds of the bisected value: a point that
    upper = 0.4                      # twirls at `upper` ends "above_upper", one that
                                     # overwhirls at `lower` ends "below_lower"
    grid = [500.0, 4000.0]           # optional: values run at every point first (markers of a
                                     # grid, as in the paper's figures); they seed the bracket
    grid_relative = false            # true: grid values are multiples of each point's guess

    [hopf]                           # mode = "hopf" only: omega_HB at every grid point
    key = "motor.frequency"          # the bifurcation parameter (any scene key)
    guess = 1450.0                   # starting value at the base scene
    scaling = "wolgemuth"            # the guess scaled per point as in [bisect]; "none"
    rtol = 1e-5                      # relative tolerance of the crossing
    step = 0.05                      # first relative step of the bracketing
    tol_u = 1e-6                     # optional: the steady state's rms residual, um/s and
    tol_w = 1e-4                     # rad/s (raise them where round-off is above them)

    [step]                           # time step of each run (time.dt)
    dt_ref = 3e-8                    # s, at the base scene (default: its time.dt)
    scaling = "fixed"                # "stability": dt_ref min(1, (mu/mu0) (k0/k) (ds/ds0)^4),
                                     # k = max(a, a3) (forward Euler's limit, docs/model.md)

    [horizon]                        # simulated time of each run (time.t_end)
    t_ref = 0.06                     # s, at the base scene
    scaling = "relaxation"           # t_ref (mu/mu0) (L/L0)^4 (a0/a): the slow time scale
    t_min = 0.005                    # s
    t_max = 0.3                      # s

    [classify]                       # thresholds, see pipeline.sweeps.classify.Thresholds

    [curve]                          # mode = "continuation" only: the Hopf curve omega_HB(p)
    key = "moduli.a"                 # the curve's parameter p; [axes] are the other ones
    range = [0.0007, 0.2]            # ...  (pipeline/sweeps/curve.py: every key)

In grid mode every combination of the axes is one run. In bisect mode the axes
are the *other* parameters and, for each of their combinations, the critical
value of ``bisect.key`` is found between a twirling and an overwhirling run. In hopf
mode every combination of the axes is one Hopf-point computation (solver.bifurcation:
the steady state in the motor's frame loses stability at ``hopf.key`` = omega_HB); no
time integration, so [horizon], [step] and [classify] do not apply. In continuation mode
every combination of the axes (none: one) is one Hopf curve in ``curve.key``, followed by
predictor-corrector (solver.bifurcation.hopf_curve; pipeline.sweeps.curve).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.sweeps.classify import OVERWHIRLING, TWIRLING, UNDECIDED, Thresholds
from solver.config import (
    SECTIONS,
    ConfigError,
    Scene,
    apply_overrides,
    read_toml,
    scene_from_dict,
)

# short names of the usual axes (dimension names of the cube, --where keys)
ALIASES = {
    "motor.frequency": "omega",
    "moduli.a": "a",
    "moduli.a3": "a3",
    "fluid.mu": "mu",
    "rod.filament_length": "L_f",
    "rod.radius": "r0",
    "rod.hook_length": "L_h",
    "rod.pitch": "pitch",
    "rod.ds": "ds",
    "initial.tilt_curvature": "tilt",
    "moduli.hook_a_relaxed": "hook_a_relaxed",
    "moduli.hook_a_loaded": "hook_a_loaded",
    "moduli.hook_a3": "hook_a3",
}
# the paper's fitted exponents of omega_c = c x^m (Figs. 3, 4), kept as reference attributes
PAPER_EXPONENTS = {
    "moduli.a": 0.9472,
    "moduli.a3": 0.0,
    "fluid.mu": -0.9994,
    "rod.filament_length": -2.0536,
    "rod.radius": -0.4,
}
_TOP = {"sweep", "set", "axes", "bisect", "hopf", "curve", "horizon", "step", "classify"}
MODES = ("grid", "bisect", "hopf", "continuation")


def wolgemuth_scaled(g: float, scene: Scene, base: Scene) -> float:
    """A frequency g at the base scene scaled to ``scene`` like Wolgemuth's omega_c ~
    a / (mu L^2)."""
    g *= (scene.moduli.a / base.moduli.a) * (base.fluid.mu / scene.fluid.mu)
    g *= (base.rod.filament_length / scene.rod.filament_length) ** 2
    return g


def alias(key: str) -> str:
    return ALIASES.get(key, key.replace(".", "_"))


def key_meta(key: str) -> tuple[str, str]:
    """(unit, description) of a scene key from the schema."""
    import dataclasses

    sec, name = key.split(".")
    for f in dataclasses.fields(SECTIONS[sec]):
        if f.name == name:
            return f.metadata["unit"], f.metadata["doc"]
    return "1", key


def _check_key(key: str, where: str) -> None:
    import dataclasses

    parts = key.split(".")
    if len(parts) != 2:
        raise ConfigError(f"{where}.{key}: must be a scene key section.key")
    sec, name = parts
    if sec not in SECTIONS:
        raise ConfigError(f"{where}.{key}: unknown section {sec!r} (known: {', '.join(SECTIONS)})")
    names = [f.name for f in dataclasses.fields(SECTIONS[sec])]
    if name not in names:
        raise ConfigError(f"{where}.{key}: unknown key (known in [{sec}]: {', '.join(names)})")


def check_table_keys(tab: dict, where: str, known, required=(), why: str = "") -> None:
    """One ConfigError line for the first key of ``tab`` not in ``known`` (listed in that
    order), then for the first key of ``required`` missing (``why`` appended in brackets)."""
    for k in tab:
        if k not in known:
            raise ConfigError(f"{where}.{k}: unknown key (known: {', '.join(known)})")
    for k in required:
        if k not in tab:
            raise ConfigError(f"{where}.{k}: missing" + (f" ({why})" if why else ""))


def _num(v, where, positive=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f"{where}: must be a number, got {v!r}")
    if positive and v <= 0:
        raise ConfigError(f"{where}: must be positive, got {v!r}")
    return float(v)


def _axis_values(key, spec, where) -> list:
    if isinstance(spec, list):
        if not spec:
            raise ConfigError(f"{where}: must have at least one value")
        vals = spec
    elif isinstance(spec, dict):
        check_table_keys(spec, where, ("num", "spacing", "start", "stop"),
                         required=("start", "stop", "num"), why="a range needs start, stop, num")
        start = _num(spec["start"], f"{where}.start")
        stop = _num(spec["stop"], f"{where}.stop")
        num = spec["num"]
        if not isinstance(num, int) or isinstance(num, bool) or num < 1:
            raise ConfigError(f"{where}.num: must be a positive integer, got {num!r}")
        spacing = spec.get("spacing", "linear")
        if spacing == "linear":
            vals = np.linspace(start, stop, num)
        elif spacing == "log":
            if start <= 0 or stop <= 0:
                raise ConfigError(f"{where}.start: a log range needs positive start and stop")
            vals = np.geomspace(start, stop, num)
        else:
            raise ConfigError(f"{where}.spacing: must be linear or log, got {spacing!r}")
        vals = [float(f"{v:.12g}") for v in vals]
    else:
        raise ConfigError(f"{where}: must be a list of values or a range table, got {spec!r}")
    for i, v in enumerate(vals):
        if isinstance(v, (dict, list)):
            raise ConfigError(f"{where}[{i}]: must be a scalar, got {v!r}")
    if len(set(map(repr, vals))) != len(vals):
        raise ConfigError(f"{where}: values repeat")
    return list(vals)


@dataclass
class Bisect:
    key: str = "motor.frequency"
    guess: float = 1500.0
    scaling: str = "wolgemuth"
    rtol: float = 0.01
    factor: float = 2.0
    max_runs: int = 16
    undecided: str = "leaning"
    grid: list = field(default_factory=list)
    grid_relative: bool = False  # grid values are multiples of each point's guess
    lower: float | None = None  # no value below this is run (e.g. the smallest tilt)
    upper: float | None = None  # no value above this is run (e.g. the largest tilt)


@dataclass
class Hopf:
    key: str = "motor.frequency"
    guess: float = 1450.0
    scaling: str = "wolgemuth"
    rtol: float = 1e-5
    step: float = 0.05
    tol_u: float | None = None  # steady-state tolerances (um/s, rad/s); None: the solver's
    tol_w: float | None = None

    def to_dict(self) -> dict:
        return {k: v for k, v in vars(self).items() if v is not None}


@dataclass
class Horizon:
    t_ref: float | None = None  # default: the base scene's t_end
    scaling: str = "relaxation"
    t_min: float = 0.0
    t_max: float = math.inf


@dataclass
class Step:
    dt_ref: float | None = None  # default: the base scene's dt
    scaling: str = (
        "fixed"  # "stability": dt_ref * min(1, (mu/mu0) (k0/k) (ds/ds0)^4), k = max(a, a3)
    )


@dataclass
class Sweep:
    name: str
    path: Path
    text: str
    scene_path: Path
    mode: str
    base: dict  # parsed base scene with the [set] overrides
    base_scene: Scene
    axes: dict  # key -> list of values (in order)
    bisect: Bisect | None
    horizon: Horizon
    thresholds: Thresholds
    step: Step = field(default_factory=Step)
    description: str = ""
    sets: dict = field(default_factory=dict)
    hopf: Hopf | None = None
    curve: object | None = None  # pipeline.sweeps.curve.Curve (continuation mode)

    @property
    def dims(self) -> list[str]:
        return [alias(k) for k in self.axes]

    def horizon_for(self, scene: Scene) -> float:
        h, b = self.horizon, self.base_scene
        t = h.t_ref if h.t_ref is not None else b.time.t_end
        if h.scaling == "relaxation":
            t *= (scene.fluid.mu / b.fluid.mu) * (
                scene.rod.filament_length / b.rod.filament_length
            ) ** 4
            t *= b.moduli.a / scene.moduli.a
        return float(f"{min(max(t, h.t_min), h.t_max):.6g}")

    def dt_for(self, scene: Scene) -> float:
        """The time step: fixed, or scaled like forward Euler's stability limit (docs/model.md, Time scales:
        dt_max ~ mu / stiffness, stiffness set by a and a3, ~ ds^4 at eps = 5 ds); it is never
        made larger than dt_ref."""
        st, b = self.step, self.base_scene
        dt = (
            st.dt_ref
            if st.dt_ref is not None
            else (b.time.dt if "time.dt" not in self.axes else scene.time.dt)
        )
        if st.scaling == "stability":
            k0 = max(b.moduli.a, b.moduli.a3)
            k = max(scene.moduli.a, scene.moduli.a3)
            ratio = (scene.fluid.mu / b.fluid.mu) * (k0 / k) * (scene.rod.ds / b.rod.ds) ** 4
            dt *= min(1.0, ratio)
        return float(f"{dt:.6g}")

    def scene_for(self, point: dict) -> Scene:
        """The resolved scene of one run: base + [set] + the point's values, horizon applied."""
        data = json.loads(json.dumps(self.base))
        apply_overrides(data, [f"{k}={_toml_scalar(v)}" for k, v in point.items()])
        scene = scene_from_dict(data, name=self.name)
        t_end = self.horizon_for(scene)
        scene.time.t_end = t_end
        scene.time.dt = self.dt_for(scene)
        if scene.time.output_interval > t_end:
            scene.time.output_interval = t_end
        return scene

    def seeds_for(self, point: dict) -> list[float]:
        bs = self.bisect
        if bs.grid_relative:
            g = self.guess_for(point)
            return [float(f"{g * v:.6g}") for v in bs.grid]
        return list(bs.grid)

    def guess_for(self, point: dict) -> float:
        """The starting value of the bisected (or Hopf) key at a point: the guess, scaled
        like Wolgemuth's omega_c ~ a/(mu L^2) when asked and the key is the frequency."""
        bs = self.hopf if self.mode == "hopf" else self.bisect
        g = bs.guess
        if bs.scaling == "wolgemuth" and bs.key == "motor.frequency":
            g = wolgemuth_scaled(g, self.scene_for(point), self.base_scene)
        return g

    def points(self) -> list[dict]:
        """Every combination of the axes (grid: runs; bisect: the bisection points)."""
        keys = list(self.axes)
        return [
            dict(zip(keys, combo, strict=False)) for combo in itertools.product(*self.axes.values())
        ]


def _toml_scalar(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    return repr(v)


def _flatten_set(table: dict, where: str) -> dict:
    out = {}
    for k, v in table.items():
        if k in SECTIONS and isinstance(v, dict):
            for kk, vv in v.items():
                out[f"{k}.{kk}"] = vv
        else:
            out[k] = v
    for k in out:
        _check_key(k, where)
    return out


def _build_small(cls, data, where, checks):
    import dataclasses

    if not isinstance(data, dict):
        raise ConfigError(f"{where}: must be a table")
    check_table_keys(data, where, [f.name for f in dataclasses.fields(cls)])
    kw = {}
    for k, v in data.items():
        kw[k] = checks[k](v, f"{where}.{k}")
    return cls(**kw)


def _choice(*opts):
    def f(v, where):
        if v not in opts:
            raise ConfigError(f"{where}: must be one of {', '.join(opts)}, got {v!r}")
        return v

    return f


def _pos(v, where):
    return _num(v, where, positive=True)


def _posint(v, where):
    if not isinstance(v, int) or isinstance(v, bool) or v < 1:
        raise ConfigError(f"{where}: must be a positive integer, got {v!r}")
    return v


def _scene_key(v, where):
    if not isinstance(v, str):
        raise ConfigError(f"{where}: must be a scene key string, got {v!r}")
    _check_key(v, where.rsplit(".", 1)[0])
    return v


def _bool(v, where):
    if not isinstance(v, bool):
        raise ConfigError(f"{where}: must be true or false, got {v!r}")
    return v


def _nonneg(v, where):
    v = _num(v, where)
    if v < 0:
        raise ConfigError(f"{where}: must be non-negative, got {v!r}")
    return v


def _load_hopf(doc: dict, mode: str, axes: dict) -> Hopf | None:
    """The [hopf] table (hopf mode only): key, guess, scaling, rtol, step."""
    if mode != "hopf":
        if "hopf" in doc:
            raise ConfigError('hopf: only for sweep.mode = "hopf"')
        return None
    hopf = _build_small(
        Hopf, doc.get("hopf", {}), "hopf",
        {"key": _scene_key, "guess": _pos, "scaling": _choice("wolgemuth", "none"),
         "rtol": _pos, "step": _pos, "tol_u": _pos, "tol_w": _pos},
    )
    if hopf.key in axes:
        raise ConfigError(f"axes.{hopf.key}: is the Hopf parameter; remove it from [axes]")
    if "guess" not in doc.get("hopf", {}):
        raise ConfigError("hopf.guess: missing (a starting value of the Hopf parameter)")
    if not 0 < hopf.rtol < 0.1:
        raise ConfigError(f"hopf.rtol: must be in (0, 0.1), got {hopf.rtol}")
    return hopf


def load_sweep(path: str | Path, text: str | None = None) -> Sweep:
    """Read and validate a sweep file; every run's scene is validated too."""
    path = Path(path)
    doc = read_toml(path)
    text = path.read_text() if text is None else text
    for k in doc:
        if k not in _TOP:
            raise ConfigError(
                f"{k}: unknown section of a sweep file (known: {', '.join(sorted(_TOP))})"
            )
    sw = doc.get("sweep")
    if not isinstance(sw, dict):
        raise ConfigError("sweep: missing [sweep] table (with scene and mode)")
    check_table_keys(sw, "sweep", ("name", "scene", "mode", "description"))
    name = sw.get("name", path.stem)
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "-_" for c in name):
        raise ConfigError(f"sweep.name: must be letters, digits, - or _, got {name!r}")
    if "scene" not in sw:
        raise ConfigError("sweep.scene: missing (the base scene file, relative to the sweep file)")
    if not isinstance(sw["scene"], str):
        raise ConfigError(f"sweep.scene: must be a string, got {sw['scene']!r}")
    scene_path = (path.parent / sw["scene"]).resolve()
    if not scene_path.is_file():
        raise ConfigError(f"sweep.scene: no such file {sw['scene']!r} (relative to {path.parent})")
    mode = sw.get("mode", "grid")
    if mode not in MODES:
        raise ConfigError(f"sweep.mode: must be {', '.join(MODES[:-1])} or {MODES[-1]}, "
                          f"got {mode!r}")
    desc = sw.get("description", "")
    if not isinstance(desc, str):
        raise ConfigError("sweep.description: must be a string")

    sets = _flatten_set(doc.get("set", {}), "set") if "set" in doc else {}
    base = read_toml(scene_path)
    try:
        apply_overrides(base, [f"{k}={_toml_scalar(v)}" for k, v in sets.items()])
        base_scene = scene_from_dict(json.loads(json.dumps(base)), name=name)
    except ConfigError as exc:
        raise ConfigError(f"set: {exc}") from None

    axes_doc = doc.get("axes", {})
    if not isinstance(axes_doc, dict):
        raise ConfigError("axes: must be a table of scene keys")
    axes = {}
    for k, spec in axes_doc.items():
        _check_key(k, "axes")
        axes[k] = _axis_values(k, spec, f"axes.{k}")
    aliases = [alias(k) for k in axes]
    if len(set(aliases)) != len(aliases):
        raise ConfigError("axes: two axes have the same short name")

    bisect = None
    if mode == "bisect":
        bisect = _build_small(
            Bisect,
            doc.get("bisect", {}),
            "bisect",
            {
                "key": _scene_key,
                "guess": _pos,
                "scaling": _choice("wolgemuth", "none"),
                "rtol": _pos,
                "factor": _pos,
                "max_runs": _posint,
                "undecided": _choice("leaning", "stop"),
                "grid": lambda v, w: _axis_values("bisect.grid", v, w),
                "grid_relative": _bool,
                "lower": _pos,
                "upper": _pos,
            },
        )
        if bisect.lower is not None and bisect.upper is not None and bisect.lower >= bisect.upper:
            raise ConfigError("bisect.upper: must be above bisect.lower")
        if any(
            not isinstance(v, (int, float)) or isinstance(v, bool) or v <= 0 for v in bisect.grid
        ):
            raise ConfigError("bisect.grid: must be positive numbers")
        if bisect.factor <= 1:
            raise ConfigError(f"bisect.factor: must be above 1, got {bisect.factor}")
        if bisect.key in axes:
            raise ConfigError(f"axes.{bisect.key}: is the bisected key; remove it from [axes]")
        if "bisect" not in doc or "guess" not in doc["bisect"]:
            raise ConfigError("bisect.guess: missing (a starting guess of the critical value)")
    elif "bisect" in doc:
        raise ConfigError('bisect: only for sweep.mode = "bisect"')
    elif not axes and mode != "continuation":
        raise ConfigError(f"axes: a {mode} sweep needs at least one axis")
    hopf = _load_hopf(doc, mode, axes)
    from pipeline.sweeps.curve import load_curve

    curve = load_curve(doc, mode, axes, base_scene)

    horizon = _build_small(
        Horizon,
        doc.get("horizon", {}),
        "horizon",
        {
            "t_ref": _pos,
            "scaling": _choice("relaxation", "fixed"),
            "t_min": _nonneg,
            "t_max": _pos,
        },
    )
    if horizon.t_min > horizon.t_max:
        raise ConfigError("horizon.t_min: must not exceed horizon.t_max")
    thresholds = Thresholds.from_dict(doc.get("classify"), "classify")
    step = _build_small(
        Step,
        doc.get("step", {}),
        "step",
        {"dt_ref": _pos, "scaling": _choice("stability", "fixed")},
    )

    sweep = Sweep(
        name=name,
        path=path,
        text=text,
        scene_path=scene_path,
        mode=mode,
        base=base,
        base_scene=base_scene,
        axes=axes,
        bisect=bisect,
        horizon=horizon,
        thresholds=thresholds,
        step=step,
        description=desc,
        sets=sets,
        hopf=hopf,
        curve=curve,
    )
    # validate every point's scene now: a bad value fails before anything runs
    for p in sweep.points():
        try:
            s = sweep.scene_for(p)
            if bisect is not None:
                q = dict(p)
                q[bisect.key] = sweep.guess_for(p)
                s = sweep.scene_for(q)
        except ConfigError as exc:
            where = ", ".join(f"{alias(k)}={v}" for k, v in p.items()) or "base"
            raise ConfigError(f"axes ({where}): {exc}") from None
        if (
            bisect is not None
            and bisect.key == "motor.frequency"
            and s.motor.schedule[0]["frequency"] <= 0
        ):
            raise ConfigError("bisect.guess: the bisected frequency must be positive (CCW)")
    return sweep


# ---- run identity ---------------------------------------------------------------------


def code_fingerprint() -> str:
    """Hash of the source that determines a run's result: solver/**/*.py and the
    classifier/store modules. A commit that touches only documentation, tests or other
    areas keeps stored runs valid; any change to the solver invalidates them. (The git
    code_version is recorded beside it in every file.)

    ``WHIRL_CODE_FINGERPRINT`` in the environment replaces it: for tests (the tree is
    edited concurrently), or to reuse stored runs knowingly across a code change."""
    import os

    if os.environ.get("WHIRL_CODE_FINGERPRINT"):
        return os.environ["WHIRL_CODE_FINGERPRINT"]
    root = Path(__file__).resolve().parents[2]
    files = sorted((root / "solver").rglob("*.py")) + [
        root / "pipeline" / "sweeps" / "classify.py",
        root / "pipeline" / "sweeps" / "store.py",
    ]
    h = hashlib.sha256()
    for f in files:
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    return "src-" + h.hexdigest()[:16]


def run_hash(scene: Scene, thresholds: Thresholds, version: str) -> str:
    """Key of a run: its resolved configuration, the classifier settings and the code
    version (``code_fingerprint()``)."""
    blob = json.dumps(
        {"config": scene.to_toml(), "classify": thresholds.to_dict(), "code_version": version},
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


# ---- bisection ------------------------------------------------------------------------


def outcome(summary: dict, policy: str = "leaning") -> int:
    """+1 overwhirling side, -1 twirling side, 0 cannot tell (diverged, failed, no leaning)."""
    code = summary["label_code"]
    if code == OVERWHIRLING:
        return 1
    if code == TWIRLING:
        return -1
    if code == UNDECIDED and policy == "leaning":
        return int(summary.get("leaning", 0))
    return 0


@dataclass
class BisectState:
    """The bisection at one point: hands out values to run, is fed their outcomes.

    The ``seeds`` (bisect.grid) are run first, all at once; their outcomes seed the
    bracket. Then: no bracket side yet -> the guess; one side -> expand by
    ``factor`` (or the guess, if it lies on the open side); a bracket -> its
    geometric mean, until (hi - lo)/sqrt(hi lo) <= rtol.
    """

    point: dict
    guess: float
    rtol: float
    factor: float
    max_runs: int
    seeds: list = field(default_factory=list)
    lower: float | None = None
    upper: float | None = None
    lo: float = math.nan  # largest value seen on the twirling side
    hi: float = math.nan  # smallest value seen on the overwhirling side
    trials: list = field(default_factory=list)  # (value, outcome, hash) in submission order
    pending: list = field(default_factory=list)
    status: str = "running"
    soft: bool = False
    _seeded: bool = False

    def next_values(self) -> list[float]:
        """Values to submit now ([] while runs are in flight or when done)."""
        if self.status != "running" or self.pending:
            return []
        if not self._seeded and self.seeds:
            self._seeded = True
            self.pending = list(self.seeds)
            return list(self.seeds)
        if len(self.trials) - len(self.seeds) >= self.max_runs:
            self.status = "max_runs"
            return []
        have_lo, have_hi = not math.isnan(self.lo), not math.isnan(self.hi)
        if have_lo and have_hi:
            if (self.hi - self.lo) / math.sqrt(self.hi * self.lo) <= self.rtol:
                self.status = "soft" if self.soft else "converged"
                return []
            v = math.sqrt(self.lo * self.hi)
        elif have_lo:
            v = self.guess if self.guess > self.lo else self.lo * self.factor
            if self.upper is not None and v > self.upper:
                if self.lo >= self.upper:  # twirls even at the upper bound
                    self.status = "above_upper"
                    return []
                v = self.upper
        elif have_hi:
            v = self.guess if self.guess < self.hi else self.hi / self.factor
            if self.lower is not None and v < self.lower:
                if self.hi <= self.lower:  # overwhirls even at the lower bound
                    self.status = "below_lower"
                    return []
                v = self.lower
        else:
            v = self.guess
        v = float(f"{v:.10g}")
        self.pending = [v]
        return [v]

    def feed(self, value: float, out: int, h: str, undecided: bool = False) -> None:
        if value in self.pending:
            self.pending.remove(value)
        self.trials.append((value, out, h))
        if out == 0:
            # a grid marker that diverged or failed (far from the critical value, e.g. a very
            # high frequency) does not stop the bisection: it goes on from the guess
            if value not in self.seeds:
                self.status = "no_decision"
            return
        if undecided:
            self.soft = True
        if out > 0:
            if not math.isnan(self.lo) and value <= self.lo:
                self.status = "non_monotonic"
            self.hi = value if math.isnan(self.hi) else min(self.hi, value)
        else:
            if not math.isnan(self.hi) and value >= self.hi:
                self.status = "non_monotonic"
            self.lo = value if math.isnan(self.lo) else max(self.lo, value)

    @property
    def critical(self) -> float:
        if math.isnan(self.lo) or math.isnan(self.hi):
            return math.nan
        return math.sqrt(self.lo * self.hi)

    def expected_runs(self) -> int:
        """A rough estimate of the total runs of this bisection (for progress)."""
        if self.status != "running":
            return len(self.trials)
        est = len(self.seeds) + 2 + math.ceil(math.log2(math.log(self.factor**2) / self.rtol))
        return min(self.max_runs + len(self.seeds), max(len(self.trials) + 1, est))


def undecided_code() -> int:
    return UNDECIDED
