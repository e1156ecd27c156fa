"""The cyclic fold CF(p): the overwhirling branch's fold in omega, re-located along a second
scene parameter p (issue 29, item 2).

CF is where the stable overwhirling orbits and the unstable whirling ones meet: the motor
frequency omega is a minimum along the branch of periodic orbits (solver.bifurcation.
continuation, ``Branch._fold``). At a new value of p it is found again from the fold of the
previous p, not by a new branch:

1. Bracket. Three orbits about the previous fold (the fold orbit and one on each side,
   ``FoldSeed``: their states (X, D), periods and frequencies) are Newton's starts at the new
   p, each solved with its branch coordinate held, sigma_i = tau . z~_i (tau the chord
   through the outer two in the scaled unknowns z~ = (y, T / (0.01 T_0), omega /
   (0.01 omega_0)), its omega part zeroed: the amplitude direction; y the chart about the
   middle seed's state), omega and T free. The frequencies start from the previous ones
   times (p / p_prev)^m (m the secant slope of ln CF against ln p, or the caller's guess);
   for a point-count key the states are first carried to the new count (``resample``).
2. If the middle orbit's omega is not the least of the three, the fold has left the bracket:
   it is moved a bracket width that way (linear extrapolation of the outer two), at most
   MAX_SHIFTS times.
3. The parabola refinement of Branch._fold on the three (omega against sigma, a new orbit at
   the vertex, repeated until the vertex moves less than fold_tol relative), then the fold
   orbit's Floquet multipliers (the one nearest +1 besides the trivial one: a fold of cycles
   has a real multiplier through 1) and, with fold_check = 2, the fold orbit re-solved with
   twice the flow steps (its amplitude fixed, omega free): the flow's discretisation error.

Each point's tolerance is max(parabola tolerance, |CF(2 x steps) - CF|), in Hz.

Why re-location and not a fold-of-cycles extended system (the monodromy's null vector as
unknowns, the AUTO way): the bracket costs three orbit solves from starts that are already
close and the refinement two or three more (the same solves the branch does at its fold),
without a second-derivative system of 2 x 6 n unknowns whose products need second
differences of the flow (measured cost: the ``bench`` lines of the curve study).

Scaling identity (the test): the rod's forces are elastic and its drag is mu times a rate,
so mu -> lambda mu with omega -> omega / lambda is the same dynamics on a time axis stretched
by lambda; with a fixed number of flow steps per period the flow map is the same map, so
CF(lambda mu) = CF(mu) / lambda to the solver's tolerances.

Public API
----------
FoldSeed(X, D, T, omega): one orbit about a fold; seeds_of(...) from stored orbits.
relocate(scene, seeds, steps=..., fold_check=2, log=None) -> FoldPoint
follow(scene, key, seeds, p0, values, m0, ...) -> list[FoldPoint] (stops with .end)
FoldCurveError: a fold that cannot be re-located (one-line reason).
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np

from ..config import ConfigError, Scene
from .continuation import FOLD_TOL, ORBIT_TOL, Branch, reference_start
from .frame import with_value
from .orbits import STEPS_PER_PERIOD, OrbitError, PeriodicOrbit

MAX_SHIFTS = 3  # bracket moves before the fold counts as lost
POINT_KEYS = ("rod.filament_length",)  # keys that change the point count (quantum ds)
SHAPE_KEYS = ("rod.radius", "rod.pitch")  # keys that change the rest helix (``reshape``)
FIRST_EXPONENT = {"rod.radius": -0.6}  # d ln CF / d ln p for a curve's first step: HB's r0 slope


class FoldCurveError(ConfigError):
    """A fold that cannot be re-located at a parameter value (one-line reason)."""


@dataclass
class FoldSeed:
    """One orbit about a fold: its start state, period (s) and motor frequency (Hz)."""

    X: np.ndarray  # (M, 3) um
    D: np.ndarray  # (M, 3, 3) triads (rows: directors)
    T: float
    omega: float


@dataclass
class FoldPoint:
    """CF at one parameter value, with its tolerance and the orbits it was found from."""

    p: float
    cf: float  # Hz
    tol_parabola: float  # Hz: the refinement's last vertex change
    cf_2n: float  # Hz: the fold orbit with twice the flow steps (nan: not checked)
    T: float  # s, motor frame
    amplitude: float  # largest axis angle along the fold orbit, degree
    seeds: list  # FoldSeed x 3 (the bracket's outer two and the fold orbit) for the next p
    multipliers: np.ndarray | None = None  # all computed at the fold orbit (by |mu|)
    trivial: int = -1  # index of the trivial one (the phase shift) among them
    shifts: int = 0
    refinements: int = 0
    newton: int = 0
    flows: int = 0
    wall_s: float = 0.0
    timings: dict = field(default_factory=dict)

    @property
    def multiplier(self) -> complex:
        """The fold orbit's non-trivial Floquet multiplier nearest +1 (nan without them)."""
        if self.multipliers is None:
            return complex(math.nan, math.nan)
        others = [complex(x) for i, x in enumerate(self.multipliers) if i != self.trivial]
        return min(others, key=lambda x: abs(x - 1.0)) if others else complex(math.nan, math.nan)

    @property
    def tol(self) -> float:
        """Hz: the larger of the parabola's tolerance and the flow's discretisation error."""
        d = abs(self.cf_2n - self.cf) if math.isfinite(self.cf_2n) else 0.0
        return max(self.tol_parabola, d)


def seed_of(orb: PeriodicOrbit) -> FoldSeed:
    return FoldSeed(X=orb.X.copy(), D=orb.D.copy(), T=float(orb.T), omega=float(orb.omega))


def resample(seed: FoldSeed, m_new: int) -> FoldSeed:
    """The seed carried to m_new points (rod.filament_length in steps of ds): points are
    dropped at the free end, or added there by repeating the last segment's screw motion
    (the rotation R = D_M^T D_{M-1} that takes the second-last triad to the last, and the
    last segment turned by it), which continues a uniformly deformed helix exactly."""
    X, D = seed.X, seed.D
    m = X.shape[0]
    if m_new <= m:
        return FoldSeed(X[:m_new].copy(), D[:m_new].copy(), seed.T, seed.omega)
    R = D[-1].T @ D[-2]  # lab rotation with d_k(M) = R d_k(M-1) (rows of D are the d_k)
    Xn = [*X]
    Dn = [*D]
    for _ in range(m_new - m):
        Xn.append(Xn[-1] + R @ (Xn[-1] - Xn[-2]))
        Dn.append(Dn[-1] @ R.T)
    return FoldSeed(np.array(Xn), np.array(Dn), seed.T, seed.omega)


def _links(X: np.ndarray, D: np.ndarray):
    """(C, v): per segment i, C_i = D_i D_{i+1}^T (the turn from triad i to i+1 in triad i's
    own axes) and v_i = D_i (X_{i+1} - X_i) (the segment in triad i's axes, um)."""
    C = D[:-1] @ np.transpose(D[1:], (0, 2, 1))
    v = np.einsum("nij,nj->ni", D[:-1], X[1:] - X[:-1])
    return C, v


def reshape(seed: FoldSeed, old: Scene, new: Scene) -> FoldSeed:
    """The seed carried from the rest helix of ``old`` to that of ``new`` (rod.radius,
    rod.pitch): the same deformation in the material frame. Each segment's turn and vector
    in its own triad's axes (``_links``) keep their departure from the old helix's,
    C_i' = (C_i C_H,i^T) C_H',i and v_i' = v_i - v_H,i + v_H',i, and the rod is rebuilt from
    the motor's end (X_0, D_0 moved as the helices' first point). So the old helix goes to
    the new one exactly, and new -> old undoes old -> new (both tested); a large deformation
    (the overwhirled fold orbit) keeps its shape, which a shift in the lab would not."""
    from .steady import untilted_state

    (XA, DA), (XB, DB) = untilted_state(old), untilted_state(new)
    if XA.shape != seed.X.shape or XB.shape != seed.X.shape:
        raise FoldCurveError(f"reshape: seed of {seed.X.shape[0]} points, helices of "
                             f"{XA.shape[0]} and {XB.shape[0]}")
    C, v = _links(seed.X, seed.D)
    CA, vA = _links(XA, DA)
    CB, vB = _links(XB, DB)
    Cn = C @ np.transpose(CA, (0, 2, 1)) @ CB
    vn = v - vA + vB
    X = np.empty_like(seed.X)
    D = np.empty_like(seed.D)
    X[0] = seed.X[0] + XB[0] - XA[0]
    D[0] = DB[0] @ DA[0].T @ seed.D[0]
    for i in range(len(vn)):  # rebuilt along the rod (M ~ 150: not a hot loop)
        X[i + 1] = X[i] + D[i].T @ vn[i]
        D[i + 1] = Cn[i].T @ D[i]
    return FoldSeed(X, D, seed.T, seed.omega)


def relocate(scene: Scene, seeds, *, steps: int = STEPS_PER_PERIOD, tol: float = ORBIT_TOL,
             fold_tol: float = FOLD_TOL, fold_check: int = 2, log=None) -> FoldPoint:
    """CF of ``scene`` (its motor frequency free) from three orbits about a fold (module doc).

    seeds: FoldSeed x 3 in branch order (their frequencies already scaled to this scene).
    Raises FoldCurveError when an orbit does not converge or the fold leaves the bracket.
    """
    say = log or (lambda s: None)
    t0 = _time.perf_counter()
    if len(seeds) != 3:
        raise FoldCurveError(f"a fold bracket is three orbits, got {len(seeds)}")
    m = {s.X.shape[0] for s in seeds}
    if m != {scene.n_points}:
        raise FoldCurveError(f"seed states have {sorted(m)} points, the scene {scene.n_points}")
    n6 = 6 * (scene.n_points - 1)
    mid = seeds[1]  # the chart's reference and the scales T0, p_ref
    start = reference_start(scene, (mid.X, mid.D),
                            (np.concatenate([np.zeros(n6), [mid.T, mid.omega]]), None, None),
                            source="fold seed")
    br = Branch(start, steps=steps, tol=tol, fold_tol=fold_tol, with_floquet=False,
                rebase=False, fold_check=fold_check)
    br.w = w = br._weights(n6)
    zs = [np.concatenate([br.chart_of(s.X, s.D), [s.T, s.omega]]) for s in seeds]
    chord = (zs[2] - zs[0]) * w
    chord[-2:] = 0.0  # a shape coordinate: the seeds' T and omega are only predictions here
    tau = chord / np.linalg.norm(chord)

    def solve(z0):
        sig = float(tau @ (z0 * w))
        phase = (br.flow_direction(z0), z0[:-2])
        try:
            z, info, traj = br._solve(z0, phase, tau * w, sig)
        except OrbitError as exc:
            raise FoldCurveError(f"omega free at sigma = {sig:.4g}: {exc}") from None
        return br._orbit(z, info, traj)

    orbs = [solve(z) for z in zs]
    shifts = 0
    while True:
        om = [o.value for o in orbs]
        j = int(np.argmin(om))
        say(f"  bracket: omega = {om[0]:.6g}, {om[1]:.6g}, {om[2]:.6g} Hz")
        if j == 1:
            break
        if shifts == MAX_SHIFTS:
            raise FoldCurveError(f"the fold left its bracket {MAX_SHIFTS} times (omega "
                                 f"{om[0]:.6g}, {om[1]:.6g}, {om[2]:.6g} Hz still falls "
                                 f"towards one end)")
        shifts += 1
        # move one bracket half-width towards the lower end: drop the far orbit
        za, zb = (br.z_of(o) for o in (orbs[1], orbs[j]))
        new = solve(zb + (zb - za))
        orbs = [new, orbs[0], orbs[1]] if j == 0 else [orbs[1], orbs[2], new]
    br.orbits = list(orbs)
    br.with_floquet = True
    br._fold(None, say)
    if not br.folds:
        raise FoldCurveError("no fold refined in the bracket")
    f = br.folds[-1]
    fo = br.orbits[f.orbit_index]
    # the next p's bracket: the fold orbit and the outermost orbit on each side in sigma
    # (the refinement narrows the bracket; the widest one keeps the next fold inside it)
    rest = [o for k, o in enumerate(br.orbits) if k != f.orbit_index]
    sig = [float(tau @ (br.z_of(o) * w)) for o in rest]
    outer = [rest[int(np.argmin(sig))], rest[int(np.argmax(sig))]]
    tm = br.timings
    return FoldPoint(p=math.nan, cf=float(f.value), tol_parabola=float(f.tol),
                     cf_2n=float(f.value_2n), T=float(f.T), amplitude=float(f.amplitude),
                     seeds=[seed_of(outer[0]), seed_of(fo), seed_of(outer[1])],
                     multipliers=fo.multipliers, trivial=int(fo.trivial),
                     shifts=shifts, refinements=int(f.refinements), newton=int(tm["newton"]),
                     flows=int(tm["flows"] + tm["floquet_flows"]),
                     wall_s=_time.perf_counter() - t0, timings=dict(tm))


def _carried(seeds, scene: Scene, key: str, scale: float, prev: Scene | None = None):
    """The previous p's bracket as starts at this scene: frequencies times scale, periods
    divided by it, states resampled to the scene's point count for a point-count key and
    carried to the new rest helix (from prev's) for a helix key."""
    out = [FoldSeed(s.X, s.D, s.T / scale, s.omega * scale) for s in seeds]
    if key in POINT_KEYS:
        out = [resample(s, scene.n_points) for s in out]
    if key in SHAPE_KEYS and prev is not None:
        out = [reshape(s, prev, scene) for s in out]
    return out


def _between(a: float, b: float, quantum: float | None) -> float | None:
    """The geometric midpoint of a and b (on the quantum's grid; None if there is none)."""
    mid = math.sqrt(a * b)
    if quantum:
        mid = round(mid / quantum) * quantum
        if min(abs(mid - a), abs(mid - b)) < 0.5 * quantum:
            return None
    return mid


def follow(scene: Scene, key: str, seeds, p0: float, values, *, m0: float | None = None,
           quantum: float | None = None, steps: int = STEPS_PER_PERIOD, fold_check: int = 2,
           max_halvings: int = 2, on_point=None, log=None):
    """CF at each of ``values`` (monotone, moving away from p0) from the fold at p0.

    seeds: FoldSeed x 3 about the fold at p0 (its middle one the fold orbit). Each step
    scales the frequencies by (p / p_prev)^m (m: the secant of ln CF against ln p, m0 for
    the first step; default hopf_curve.EXPONENT_GUESS) and re-locates the fold; a failed
    step is retried at the midpoint (on the quantum's grid) up to max_halvings times in a
    row, then the curve ends. Returns (points, end): the FoldPoints with .p set, in order,
    and why the curve stopped ("" when every value was reached). on_point(point) is called
    after each.
    """
    from .hopf_curve import EXPONENT_GUESS

    say = log or (lambda s: None)
    m0 = FIRST_EXPONENT.get(key, EXPONENT_GUESS.get(key, 0.0)) if m0 is None else float(m0)
    hist = [(math.log(p0), math.log(seeds[1].omega))]
    cur, p_prev = list(seeds), float(p0)
    queue = [float(v) for v in values]
    points, end, halvings = [], "", 0
    while queue:
        p = queue[0]
        m = m0 if len(hist) < 2 else (hist[-1][1] - hist[-2][1]) / (hist[-1][0] - hist[-2][0])
        try:
            sc = with_value(scene, key, p)
        except (ValueError, ConfigError) as exc:
            end = f"{key} = {p:.6g}: {exc}"
            break
        say(f"CF at {key} = {p:.6g} (omega scaled by {(p / p_prev) ** m:.4f}) ...")
        try:
            fp = relocate(sc, _carried(cur, sc, key, (p / p_prev) ** m,
                                       with_value(scene, key, p_prev)), steps=steps,
                          fold_check=fold_check, log=say)
        except FoldCurveError as exc:
            mid = _between(p_prev, p, quantum)
            if halvings < max_halvings and mid is not None:
                say(f"  failed ({exc}); trying {key} = {mid:.6g} first")
                queue.insert(0, mid)
                halvings += 1
                continue
            end = f"at {key} = {p:.6g}: {exc}"
            break
        fp.p = p
        halvings = 0
        say(f"  CF = {fp.cf:.7g} Hz +- {fp.tol:.2g} (2 x steps: {fp.cf_2n:.7g}), axis angle "
            f"{fp.amplitude:.2f} deg, multiplier {fp.multiplier.real:.4f}"
            f"{fp.multiplier.imag:+.1e}i, {fp.wall_s:.0f} s")
        points.append(fp)
        if on_point is not None:
            on_point(fp)
        queue.pop(0)
        if math.log(p) == hist[-1][0]:  # the start's own value (a check): no secant from it
            hist[-1] = (math.log(p), math.log(fp.cf))
        else:
            hist.append((math.log(p), math.log(fp.cf)))
        cur, p_prev = fp.seeds, p
    return points, end
