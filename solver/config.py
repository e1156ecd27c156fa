"""Scene configuration: a TOML file with a validated schema (dataclasses).

Every field carries its unit and a one-line description in its metadata; the
validator rejects unknown keys, wrong types and unphysical values with one
line that names the key (``ConfigError``). Units: um, g, s, Hz (docs/model.md, Units).

A scene file has the sections [rod], [moduli], [fluid], [motor], [initial],
[time], [output], [markers] and [limits]; every key has a default, so an empty
file is the Table I helix with no hook at 1500 Hz.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


class ConfigError(ValueError):
    """A scene or sweep file that cannot be run; the message is one line naming the key."""


def _f(default, unit, doc, check=None, **kw):
    return field(default=default, metadata={"unit": unit, "doc": doc, "check": check, **kw})


POS = ("positive", lambda v: v > 0)
NONNEG = ("non-negative", lambda v: v >= 0)


@dataclass
class Rod:
    """Geometry of the rod: hook (straight) then filament (helix), paper eqs 1-2."""

    ds: float = _f(0.03125, "um", "spacing of the points in the Lagrangian parameter s", POS)
    filament_length: float = _f(4.5, "um", "length L_f of the helical filament (its height in s "
                                "unless rod.length_measure says otherwise)", POS)
    hook_length: float = _f(0.0, "um", "length L_h of the straight hook (0: no hook)", NONNEG)
    radius: float = _f(0.14, "um", "helical radius r0 of the filament", NONNEG)
    pitch: float = _f(1.49, "um", "helical pitch 2 pi/|alpha|", POS)
    handedness: str = _f("left", "1", "handedness of the helix", None, choices=("left", "right"))
    ramp: float = _f(2.0, "um^-2", "q in r(s) = r0 (1 - exp(-q (s - L_h)^2))", POS)
    helix_angle: float | None = _f(
        None, "degree", "helix angle atan(2 pi r0/pitch); given, it sets the pitch from r0 "
        "(a radius sweep at fixed helix angle instead of fixed pitch)", ("in (0, 90)", lambda v: 0 < v < 90))
    length_measure: str = _f(
        "height", "1", "what filament_length measures: the height along the axis (the parameter s "
        "of paper eq. 1) or the filament's arclength", None, choices=("height", "arclength"))


@dataclass
class Moduli:
    """Elastic moduli (paper eqs 9-10, Table I)."""

    a: float = _f(0.05, "g um^3/s^2", "bending modulus a1 = a2 of the filament", POS)
    a3: float = _f(0.05, "g um^3/s^2", "twist modulus a3 of the filament", POS)
    b: float = _f(2.0, "g um/s^2", "shear modulus b1 = b2", POS)
    b3: float = _f(2.0, "g um/s^2", "stretch modulus b3", POS)
    hook_a_loaded: float = _f(11e-4, "g um^3/s^2", "hook bending modulus, loaded state", POS)
    hook_a_relaxed: float = _f(2e-4, "g um^3/s^2", "hook bending modulus, relaxed state", POS)
    hook_a3: float | None = _f(None, "g um^3/s^2", "hook twist modulus (default: a3)", POS)


@dataclass
class Fluid:
    """Fluid and regularisation (paper eqs 12-15)."""

    mu: float = _f(1e-6, "g/(um s)", "dynamic viscosity", POS)
    eps: float | None = _f(None, "um", "regularisation eps (default eps_over_ds * ds)", POS)
    eps_over_ds: float = _f(5.0, "1", "eps in units of ds, used when eps is not given", POS)


@dataclass
class ScheduleEntry:
    """One piece of the piecewise-constant motor schedule."""

    start: float = _f(0.0, "s", "time at which this entry begins", NONNEG)
    frequency: float = _f(1500.0, "Hz", "motor frequency; > 0 is CCW (pushes fluid to +z)")
    hook: str = _f("loaded", "1", "hook state", None, choices=("loaded", "relaxed"))


@dataclass
class Motor:
    """Tethered rotary motor at point 0 (paper eqs 3-5, read as in docs/model.md, Motor)."""

    enabled: bool = _f(True, "1", "tether point 0 and drive its triad; false: a free rod")
    frequency: float | None = _f(None, "Hz", "shortcut for a one-entry schedule (loaded hook)")
    schedule: list = _f(None, "1", "list of {start, frequency, hook}; starts at 0, increasing")


@dataclass
class Initial:
    """Initial shape: the helix (optionally tilted) or a straight rod (Olson benchmark)."""

    shape: str = _f("helix", "1", "initial shape", None, choices=("helix", "straight"))
    tilt_curvature: float = _f(0.0, "1/um", "curvature c of the bent helical axis", NONNEG)
    tilt_angle: float | None = _f(
        None, "degree", "given, sets tilt_curvature c = 2 theta/H (the chord of the bent axis of "
        "height H leans by theta): the same initial angle at every length", ("in [0, 90)",
                                                                            lambda v: 0 <= v < 90))
    curvature: float = _f(1.8461, "1/um", "straight rod: intrinsic curvature kappa", NONNEG)
    twist: float = _f(-3.1270, "1/um", "straight rod: intrinsic twist (< 0: left-handed)")
    azimuth: float = _f(0.0, "rad", "rotation of the whole initial state about z")


@dataclass
class Time:
    """Time integration."""

    t_end: float = _f(0.01, "s", "simulated time", POS)
    dt: float = _f(3e-8, "s", "time step (initial step for adaptive integrators)", POS)
    output_interval: float = _f(1e-4, "s", "interval between recorded observables", POS)
    integrator: str = _f("euler", "1", "time integrator (see `whirl integrators`)")
    rtol: float = _f(1e-2, "1", "adaptive integrators: relative tolerance per step", POS)
    atol: float = _f(1e-3, "um, rad", "adaptive integrators: absolute tolerance per step "
                     "(positions in um, rotation vectors in rad)", POS)
    dt_max: float | None = _f(None, "s", "adaptive integrators: largest step (default none)", POS)
    max_stages: int = _f(500, "1", "stabilised integrators: most stages per step", POS)
    lu_precision: str = _f("single", "1", "rosw: precision of the frozen Jacobian's LU factors "
                           "(single halves the memory a solve reads; a W-method keeps its "
                           "order with any matrix)", None, choices=("single", "double"))
    w_matrix: str = _f("auto", "1", "rosw: the form of W = I/(gamma h) - J that the steps solve "
                       "with: dense (J's LU), hodlr (J's off-diagonal blocks compressed to low "
                       "rank, W^-1 exact in that form: its solve reads ~1.5 instead of 3 MB at "
                       "M = 145; solver.integrators.hodlr) or auto (hodlr above 4 x 108 free "
                       "rows, M >= 74; dense below, where it is as fast)", None,
                       choices=("auto", "dense", "hodlr"))
    hodlr_tolerance: float = _f(0.01, "1", "rosw with the HODLR W-matrix: its compression "
                                "tolerance as a fraction of 1/(gamma h) (the steps see ~0.05 of "
                                "it as the spectral radius of W_H^-1 W - I); the error estimate "
                                "does not see it where it does not see a drifting Jacobian "
                                "either: 1e-3 on a buckling hook", POS)
    tableau: str = _f("ros34pw2", "1", "rosw: its Rosenbrock-W coefficients: ros34pw2 (order 3, "
                      "L-stable, robust to an old Jacobian), ros35pr (5 stages, order 3, L-stable; "
                      "5-50x less error than ros34pw2 at equal rtol, but wants a young Jacobian: "
                      "the fastest at loose tolerances, Table I to 1e-3 L at rtol 4e-3, 1.1x-1.4x "
                      "ros34pw2) or ros34pw3 (order 4 with the exact Jacobian, 3 as a W-method, "
                      "A-stable: for tip errors of ~1e-6 L and below, rtol <= ~1e-5)", None,
                      choices=("ros34pw2", "ros34pw3", "ros35pr"))
    jacobian_max_age: float | None = _f(None, "s", "rosw: longest simulated time one Jacobian "
                                        "serves (default: until a rejection or a refactorisation "
                                        "rebuilds it); its error estimate does not see a drifting "
                                        "Jacobian: cap it (e.g. 2e-5 s) where steps are forced "
                                        "short on a buckling hook", POS)
    pair: str = _f("off", "1", "rosw: carry the motor frame's lightly damped pair (the tilt, "
                   "|Re lam| < 0.3 |Im lam|, near i 2 pi omega) exactly in each step (exact) or "
                   "resolve it with the steps (off); a step carries it while its tilt is below "
                   "0.05 rad, where it is linear: exact pays at small tilts "
                   "(solver.integrators.pair)", None, choices=("off", "exact"))
    dense_output: bool = _f(True, "1", "adaptive integrators: step past output times and "
                            "interpolate the state there (cubic Hermite in the step's chart); "
                            "false cuts a step at every output time. Switch times and t_end "
                            "are always step boundaries")
    allow_unstable: bool = _f(False, "1", "run euler although time.dt exceeds its estimated "
                              "stability limit (`whirl run` refuses otherwise)")


@dataclass
class Output:
    """What a run stores besides the observables."""

    full: bool = _f(False, "1", "store X and the triads at every output time")


@dataclass
class Markers:
    """Passive fluid markers, advected by the regularized flow (none by default)."""

    positions: list = _f(None, "um", "explicit marker positions [[x, y, z], ...]")
    n_phi: int = _f(0, "1", "markers per ring on a cylinder about z", NONNEG)
    n_z: int = _f(0, "1", "rings on the cylinder", NONNEG)
    radius: float = _f(0.5, "um", "cylinder radius", POS)
    z_min: float = _f(0.5, "um", "height of the lowest ring")
    z_max: float = _f(4.0, "um", "height of the highest ring")


@dataclass
class Limits:
    """Divergence detection."""

    strain_bound: float = _f(0.5, "1", "largest |gamma - gamma0| before a run is diverged", POS)
    bend_bound: float = _f(1.0, "rad", "largest |kappa - Omega| ds before a run is diverged", POS)


SECTIONS = {
    "rod": Rod,
    "moduli": Moduli,
    "fluid": Fluid,
    "motor": Motor,
    "initial": Initial,
    "time": Time,
    "output": Output,
    "markers": Markers,
    "limits": Limits,
}


@dataclass
class Scene:
    """A fully resolved, validated scene."""

    rod: Rod = field(default_factory=Rod)
    moduli: Moduli = field(default_factory=Moduli)
    fluid: Fluid = field(default_factory=Fluid)
    motor: Motor = field(default_factory=Motor)
    initial: Initial = field(default_factory=Initial)
    time: Time = field(default_factory=Time)
    output: Output = field(default_factory=Output)
    markers: Markers = field(default_factory=Markers)
    limits: Limits = field(default_factory=Limits)
    name: str = "scene"

    # ---- derived quantities -------------------------------------------------
    @property
    def eps(self) -> float:
        return self.fluid.eps if self.fluid.eps is not None else self.fluid.eps_over_ds * self.rod.ds

    @property
    def n_points(self) -> int:
        return n_points(self.rod)

    @property
    def filament_height(self) -> float:
        """Height of the filament along the axis (um): the span of the parameter s."""
        return filament_height(self.rod)

    @property
    def n_hook(self) -> int:
        """Number of hook segments (half points with s < L_h)."""
        return int(round(self.rod.hook_length / self.rod.ds))

    @property
    def hook_a3(self) -> float:
        return self.moduli.hook_a3 if self.moduli.hook_a3 is not None else self.moduli.a3

    def to_dict(self) -> dict:
        out = {}
        for name in SECTIONS:
            sec = dataclasses.asdict(getattr(self, name))
            out[name] = {k: v for k, v in sec.items() if v is not None}
        return out

    def to_toml(self) -> str:
        return dumps_toml(self.to_dict())


def n_points(rod: Rod) -> int:
    return int(round((filament_height(rod) + rod.hook_length) / rod.ds)) + 1


def helix_speed(sig, rod: Rod):
    """|dX/ds| of the helix at sig = s - L_h (um): sqrt(1 + r'^2 + alpha^2 r^2) with
    r = r0 (1 - exp(-q sig^2)), alpha = 2 pi/pitch (paper eqs 1-2)."""
    alpha = 2.0 * math.pi / rod.pitch
    ex = [math.exp(-rod.ramp * x * x) for x in sig]
    return [math.sqrt(1.0 + (2.0 * rod.ramp * x * rod.radius * e) ** 2
                      + (alpha * rod.radius * (1.0 - e)) ** 2) for x, e in zip(sig, ex)]


def filament_height(rod: Rod) -> float:
    """The filament's height H (um). length_measure = "height": H = filament_length.
    "arclength": H solves int_0^H |dX/ds| ds = filament_length (Simpson's rule over the
    radius ramp, 0 <= sig <= 6/sqrt(q), where exp(-q sig^2) < 1e-15; beyond it |dX/ds| is
    the constant sqrt(1 + alpha^2 r0^2))."""
    L = rod.filament_length
    if rod.length_measure == "height":
        return L
    s_end = 6.0 / math.sqrt(rod.ramp)
    n = 2000
    h = s_end / n
    xs = [i * h for i in range(n + 1)]
    v = helix_speed(xs, rod)
    cum = [0.0]  # arclength at xs[2j], Simpson per pair of intervals
    for j in range(0, n, 2):
        cum.append(cum[-1] + h / 3.0 * (v[j] + 4.0 * v[j + 1] + v[j + 2]))
    if L >= cum[-1]:
        return s_end + (L - cum[-1]) / v[-1]
    j = next(i for i, c in enumerate(cum) if c >= L)  # inside the ramp: linear in the pair
    x0, c0, c1 = xs[2 * (j - 1)], cum[j - 1], cum[j]
    return x0 + 2.0 * h * (L - c0) / (c1 - c0)


# ---- validation ---------------------------------------------------------------


def _type_ok(value, tp) -> bool:
    tp = str(tp)
    if value is None:
        return "None" in tp
    if "bool" in tp:
        return isinstance(value, bool)
    if "float" in tp:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if "int" in tp:
        return isinstance(value, int) and not isinstance(value, bool)
    if "str" in tp:
        return isinstance(value, str)
    if "list" in tp:
        return isinstance(value, list)
    return True


def _type_name(tp) -> str:
    tp = str(tp)
    for name, word in (("bool", "a boolean"), ("float", "a number"), ("int", "an integer"),
                       ("str", "a string"), ("list", "a list")):
        if name in tp:
            return word
    return tp


def _build(cls, data: dict, where: str):
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: must be a table, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    kwargs = {}
    for key, value in data.items():
        if key not in fields:
            known = ", ".join(fields)
            raise ConfigError(f"{where}.{key}: unknown key (known: {known})")
        fd = fields[key]
        if not _type_ok(value, fd.type):
            raise ConfigError(
                f"{where}.{key}: must be {_type_name(fd.type)}, got {type(value).__name__} {value!r}"
            )
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"{where}.{key}: must be finite, got {value!r}")
        check = fd.metadata.get("check")
        if check is not None and value is not None and not check[1](value):
            raise ConfigError(f"{where}.{key}: must be {check[0]}, got {value!r}")
        choices = fd.metadata.get("choices")
        if choices and value not in choices:
            raise ConfigError(f"{where}.{key}: must be one of {', '.join(choices)}, got {value!r}")
        if "float" in str(fd.type) and isinstance(value, int):
            value = float(value)
        kwargs[key] = value
    return cls(**kwargs)


def _schedule(motor: Motor) -> list[dict]:
    if motor.frequency is not None and motor.schedule is not None:
        raise ConfigError("motor.schedule: give either motor.frequency or motor.schedule, not both")
    if motor.schedule is None:
        freq = 1500.0 if motor.frequency is None else motor.frequency
        return [{"start": 0.0, "frequency": float(freq), "hook": "loaded"}]
    if not motor.schedule:
        raise ConfigError("motor.schedule: must have at least one entry")
    entries = []
    for i, e in enumerate(motor.schedule):
        if isinstance(e, (list, tuple)):
            if len(e) not in (2, 3):
                raise ConfigError(f"motor.schedule[{i}]: must be [start, frequency, hook]")
            e = dict(zip(("start", "frequency", "hook"), e))
        entries.append(dataclasses.asdict(_build(ScheduleEntry, e, f"motor.schedule[{i}]")))
    if entries[0]["start"] != 0.0:
        raise ConfigError("motor.schedule[0].start: must be 0")
    for i in range(1, len(entries)):
        if entries[i]["start"] <= entries[i - 1]["start"]:
            raise ConfigError(f"motor.schedule[{i}].start: must be later than the entry before")
    return entries


def scene_from_dict(data: dict, name: str = "scene") -> Scene:
    """Validate a parsed TOML document and return the resolved Scene."""
    if not isinstance(data, dict):
        raise ConfigError("scene: must be a TOML table")
    parts = {}
    for key, value in data.items():
        if key not in SECTIONS:
            raise ConfigError(f"{key}: unknown section (known: {', '.join(SECTIONS)})")
        parts[key] = _build(SECTIONS[key], value, key)
    scene = Scene(**parts, name=name)
    scene.motor.schedule = _schedule(scene.motor)
    scene.motor.frequency = None
    _resolve_derived(scene, data)
    _check_scene(scene)
    return scene


def _resolve_derived(scene: Scene, data: dict) -> None:
    """Keys that set others: rod.helix_angle sets rod.pitch = 2 pi r0/tan(angle);
    initial.tilt_angle sets initial.tilt_curvature = 2 theta/H. The resolved scene keeps
    only the primitive keys, so its TOML re-runs the same scene."""
    rod, ini = scene.rod, scene.initial
    if rod.helix_angle is not None:
        if "pitch" in data.get("rod", {}):
            raise ConfigError("rod.helix_angle: give either rod.pitch or rod.helix_angle, not both")
        if rod.radius <= 0:
            raise ConfigError("rod.helix_angle: needs rod.radius > 0")
        rod.pitch = 2.0 * math.pi * rod.radius / math.tan(math.radians(rod.helix_angle))
        rod.helix_angle = None
    if ini.tilt_angle is not None:
        if "tilt_curvature" in data.get("initial", {}):
            raise ConfigError(
                "initial.tilt_angle: give either initial.tilt_curvature or initial.tilt_angle, not both")
        ini.tilt_curvature = 2.0 * math.radians(ini.tilt_angle) / scene.filament_height
        ini.tilt_angle = None


def _check_scene(s: Scene) -> None:
    rod = s.rod
    if rod.hook_length >= rod.filament_length:
        raise ConfigError(
            f"rod.hook_length: must be shorter than rod.filament_length "
            f"({rod.hook_length} >= {rod.filament_length})"
        )
    if s.n_points < 3:
        raise ConfigError(f"rod.ds: gives {s.n_points} points; at least 3 are needed")
    if rod.hook_length > 0 and s.n_hook < 1:
        raise ConfigError("rod.hook_length: shorter than half a segment ds; use 0 for no hook")
    if rod.hook_length > 0 and abs(s.n_hook * rod.ds - rod.hook_length) > 0.02 * rod.ds:
        raise ConfigError(
            f"rod.hook_length: must be a whole number of segments ds (got {rod.hook_length / rod.ds:.3f} ds)"
        )
    if s.time.output_interval > s.time.t_end:
        raise ConfigError("time.output_interval: must not exceed time.t_end")
    if s.time.dt > s.time.output_interval:
        raise ConfigError("time.dt: must not exceed time.output_interval")
    m = s.markers
    if m.positions is not None:
        for i, p in enumerate(m.positions):
            if not (isinstance(p, list) and len(p) == 3 and all(_type_ok(v, float) for v in p)):
                raise ConfigError(f"markers.positions[{i}]: must be [x, y, z] in um")
    if (m.n_phi > 0) != (m.n_z > 0):
        raise ConfigError("markers.n_z: n_phi and n_z must both be zero or both positive")
    if m.z_max < m.z_min:
        raise ConfigError("markers.z_max: must not be below markers.z_min")
    from .integrators import REGISTRY  # late import: integrators import config's users

    if s.time.integrator not in REGISTRY:
        raise ConfigError(
            f"time.integrator: unknown integrator {s.time.integrator!r} (known: {', '.join(REGISTRY)})"
        )
    from .reach import check_reach

    # Points count and memory before anything is allocated; an integrator that builds a
    # dense Jacobian says so (attribute dense_jacobian).
    check_reach(s, dense_jacobian=bool(getattr(REGISTRY[s.time.integrator], "dense_jacobian", False)))


# ---- files and overrides ------------------------------------------------------------


def parse_value(text: str) -> Any:
    """A --set value in TOML syntax; bare words are taken as strings."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


# Keys that set others: an override of the key replaces (removes) these keys of the document,
# since the two cannot both be given (motor.frequency is a one-entry schedule; eps_over_ds
# applies only without an explicit eps; helix_angle sets the pitch, tilt_angle the curvature).
PARTNERS = {
    ("motor", "frequency"): ("schedule",),
    ("motor", "schedule"): ("frequency",),
    ("fluid", "eps_over_ds"): ("eps",),
    ("rod", "helix_angle"): ("pitch",),
    ("rod", "pitch"): ("helix_angle",),
    ("initial", "tilt_angle"): ("tilt_curvature",),
    ("initial", "tilt_curvature"): ("tilt_angle",),
}


# what an override that replaced its partner leaves (the notice's tail)
REPLACED_MEANS = {"motor.frequency": " (now one constant entry with the hook loaded; "
                  "give motor.schedule to keep a protocol)"}


def apply_overrides(data: dict, overrides: list[str] | None,
                    replaced: list | None = None) -> dict:
    """Apply ``section.key=value`` overrides to a parsed document (in place, returned).

    An override of a key in PARTNERS removes its partner keys; each partner so removed is
    appended to `replaced` (when given) as ("section.key" overridden, "section.partner",
    the partner's value)."""
    for item in overrides or []:
        if "=" not in item:
            raise ConfigError(f"--set {item}: must be section.key=value")
        path, text = item.split("=", 1)
        keys = path.strip().split(".")
        if len(keys) != 2 or not all(keys):
            raise ConfigError(f"--set {item}: the key must be section.key")
        sec, key = keys
        if sec not in SECTIONS:
            raise ConfigError(f"{sec}: unknown section (known: {', '.join(SECTIONS)})")
        table = data.setdefault(sec, {})
        for other in PARTNERS.get((sec, key), ()):
            if other in table:
                old = table.pop(other)
                if replaced is not None:
                    replaced.append((f"{sec}.{key}", f"{sec}.{other}", old))
        table[key] = parse_value(text.strip())
    return data


def _short(value, limit: int = 60) -> str:
    text = "none" if value is None else _toml_value(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def read_toml(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such file")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file") from None


def load_scene(path: str | Path, overrides: list[str] | None = None, notice=None) -> Scene:
    """Read, override and validate a scene file.

    An override that replaces a partner key the file had set (``--set motor.frequency=500``
    on a scene with a schedule drops the schedule: its hook protocol too) is announced in one
    line through ``notice(text)`` (default: a ``whirl: notice:`` line on stderr)."""
    replaced: list = []
    doc = read_toml(path)
    in_file = {f"{sec}.{k}": v for sec, t in doc.items() if isinstance(t, dict)
               for k, v in t.items()}
    data = apply_overrides(doc, overrides, replaced)
    scene = scene_from_dict(data, name=Path(path).stem)
    say = notice or (lambda text: sys.stderr.write(f"whirl: notice: {text}\n"))
    for key, other, old in replaced:
        if other in in_file and in_file[other] is old:  # the file's, not an earlier --set's
            say(f"--set {key} replaces {Path(path).name}'s {other} = {_short(old)}"
                f"{REPLACED_MEANS.get(key, '')}")
    return scene


def scene_from_toml(text: str, name: str = "scene") -> Scene:
    """A Scene from TOML text, e.g. the resolved configuration stored in an output file."""
    return scene_from_dict(tomllib.loads(text), name=name)


# ---- a small TOML writer for the resolved configuration ------------------------------


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else ("inf" if v > 0 else "-inf"))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def dumps_toml(doc: dict) -> str:
    """Write a two-level document (sections of scalars, lists and inline tables)."""
    lines = []
    top = {k: v for k, v in doc.items() if not isinstance(v, dict)}
    for k, v in top.items():
        lines.append(f"{k} = {_toml_value(v)}")
    for sec, table in doc.items():
        if not isinstance(table, dict):
            continue
        if lines:
            lines.append("")
        lines.append(f"[{sec}]")
        for k, v in table.items():
            if v is None:
                continue
            lines.append(f"{k} = {_toml_value(v)}")
    return "\n".join(lines) + "\n"


def describe_schema() -> str:
    """Markdown table of every key with its default, unit and description; a '|' in a cell
    is escaped as '\\|', so that it does not end the cell (|alpha|, |gamma - gamma0|)."""
    def cell(text) -> str:
        return str(text).replace("\\|", "|").replace("|", "\\|")

    rows = ["| key | default | unit | meaning |", "|---|---|---|---|"]
    for sec, cls in SECTIONS.items():
        for fd in dataclasses.fields(cls):
            rows.append(f"| `{sec}.{fd.name}` | `{cell(fd.default)}` | {cell(fd.metadata['unit'])} "
                        f"| {cell(fd.metadata['doc'])} |")
    return "\n".join(rows)
