"""The Hopf curve omega_HB(p): continuation of the Hopf point in a second scene parameter.

For a scene parameter p (moduli.a, moduli.a3, fluid.mu, rod.filament_length, rod.radius, any
scene key with p > 0) the Hopf point in the motor frequency omega, where the rightmost complex
pair lambda(omega; p) of the twirling state's Jacobian (solver.bifurcation.steady, .spectrum)
crosses Re = 0, is followed in p by predictor-corrector on the Hopf condition

    g(omega; p) = Re lambda(omega; p) = 0                  (1/s; omega in Hz)

with t = ln p as the curve's parameter (the HB curves are close to power laws,
omega_HB ~ c p^m, so they are nearly straight in (ln p, ln omega)):

- predictor: the secant through the last two points in (ln p, ln omega); from one point,
  ln omega moves with the exponent guess m0 (Wolgemuth's scaling omega ~ a / (mu L^2): 1 for
  moduli.a, -1 for fluid.mu, -2 for rod.filament_length, 0 otherwise). Newton's start for
  the steady state at the new p (``start``):
  "secant": the secant prediction in the chart from the last two steady states
  (steady.predictor along t); "previous": the last state; "shift": the last state's
  deformation from its own stress-free helix (dX = X - X_H, triads D_H^T D) put on the helix
  at the new p, its positions extrapolated by the secant of the last two deformations (for
  another point count, at the same fraction of the length); "auto": the scene's own start
  (untilted helix, ramp, run). Default: "shift" for rod.* keys, "secant" otherwise; a
  point-count key whose "shift" fails is retried once from "auto". Measured on the whirling
  scene (145 points, one core, unloaded): moduli.a with "secant": 2-3 evaluations, 5-7
  Newton iterations, 0.75 s a point (pointwise hopf_point 3.2 s); rod.radius from 0.14 um:
  "previous" and "secant" fail at steps of 2.5 % (rms 3 um/s after 15 iterations: the
  helix itself moved), "shift" takes 10 % steps at 25-35 iterations, 1.0-1.2 s a point
  (pointwise 17-75 s at r0 = 0.14-0.2 from the untilted helix); rod.filament_length: the
  point count n = round(L_f / ds) + 1 changes (so omega_HB(L_f) is constant between
  multiples of ds and the points are put at L_f = k ds: quantum = ds), "shift" by the
  fraction of the length needs 26-31 iterations and 1.6-3.2 s a point from 4.5 to 6.5 um,
  "auto" 42-57 iterations and 1.8-4.3 s.
- corrector: secant iterations on g in omega at fixed p, the first step a Newton step with
  the previous point's slope d Re lambda / d omega; each evaluation is a steady state by
  Newton from the last one and the tracked eigenvalue by shift-invert about the last (one LU,
  solver.bifurcation.spectrum.nearest). Converged when the Newton correction |g / g'| is at
  most rtol omega (default 1e-6; the pointwise solver's Brent stops at 1e-6 relative too);
  omega_HB = omega_k - g_k / g'_k. At the converged point the full spectrum checks that the
  pair is the rightmost (``rightmost``: a curve on which another pair is unstable is not
  where twirling loses stability).
- step control in t: h grows by GROW after a corrector that needed at most EASY
  evaluations, shrinks by SHRINK after a hard one (more than HARD), and is halved when the
  corrector fails (Newton's start does not converge, the pair is lost, no convergence in
  MAX_EVALS); before h would go below h_min the same step is tried with pseudo-time from
  the predicted state ("rescue", tau0 = steady.TAU0) and then from "auto"; if those fail
  too the segment stops with the reason. (Measured: without the rescue, the Fig. 4a curve
  at a = 0.01 stopped at r0 = 0.106 and 0.184 um, Newton from the neighbour stalling at
  0.07 and 45 um/s.) Points listed in ``through``
  (the committed pointwise grid) are landed on exactly.

Along the curve, at every point:

    crossing_frequency   omega_0 = Im lambda                            rad/s, motor frame
    precession_frequency omega_HB - omega_0 / (2 pi)                    Hz, lab
    growth_slope         d Re lambda / d omega (the corrector's secant)  1/(s Hz)
    lyapunov             l1 at the difference step LYAP_STEPS[0] (0.02, the pointwise
                         cubes' step; solver.bifurcation.hopf.lyapunov_coefficient)
    lyapunov_error       |l1(0.02) - l1(0.01)|: the spread of the two steps. The central
                         differences are O(h^2), so l1(h) = l1 + c h^2 and the spread is
                         3/4 of the truncation error of l1(0.02); the sign is taken as
                         decided when |l1| > 2 x spread (``sign_confidence`` = |l1| /
                         spread). It does not cover the steady state's own error: l1 from
                         the curve and from the pointwise solver (another Newton path, same
                         step) differ by 0.35 % on branch_coarse.toml (49 points; spread
                         0.26 %) and by at most 6e-4 relative on the 145-point Fig. 3a
                         scenes (spread 0.4-1 %).

A sign change of l1 between two neighbouring points is a Bautin (generalised Hopf) point:
``bautin`` refines it by regula falsi on l1(p) (each evaluation a corrected Hopf point, from
the nearer neighbour) to |dp| <= 1e-3 p or |l1| <= its error.

The curve cannot pass a fold in p (natural parameter): a fold shows as a corrector that fails
at every step size while |d ln omega / d ln p| grows; the segment then ends with
``end = "fold?"`` and the slope reached.

Public API
----------
locate(scene, omega, start="auto", lam=None, slope=None, rtol=1e-6) -> CurvePoint
follow(scene, key, p0, p_end, through=(), first=None, done=(), on_point=None, ...) -> Segment
bautin(scene, key, pa, pb, ...) -> CurvePoint (l1 ~ 0 between CurvePoints pa and pb)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..config import Scene
from .frame import with_value
from .hopf import HopfError, hopf_point, lyapunov_coefficient
from .spectrum import nearest, spectrum
from .steady import TAU0, SteadyState, SteadyStateError, predictor, steady_state, untilted_state

LYAP_STEPS = (2e-2, 1e-2)  # chart units (um, rad): l1 at these steps; the first is reported
NEIGHBOUR_ITER = 30  # Newton iterations from a neighbour's state before the corrector fails
MAX_EVALS = 10  # growth-rate evaluations of one corrector at most
MAX_OMEGA_STEP = 0.05  # relative: a corrector step in omega at most this
EASY, HARD = 2, 4  # corrector evaluations: at most EASY grows the step, above HARD shrinks it
GROW, SHRINK = 1.5, 0.7
EXPONENT_GUESS = {"moduli.a": 1.0, "fluid.mu": -1.0, "rod.filament_length": -2.0}
GEOMETRY_KEYS = ("rod.filament_length", "rod.ds", "rod.hook_length")  # change the point count
FIGURES = ("p", "omega_hb", "crossing_frequency", "precession_frequency", "growth_slope",
           "lyapunov", "lyapunov_fine", "lyapunov_error", "residual", "newton_iterations",
           "evaluations", "start", "predicted", "wall_time_s", "cpu_time_s")  # CurvePoint's scalars


class CurveError(RuntimeError):
    """The corrector did not converge at one p (the step is halved by ``follow``)."""


@dataclass
class CurvePoint:
    """One point of a Hopf curve (module doc for the quantities and their units)."""

    p: float  # the curve parameter's value (its scene unit)
    omega_hb: float  # Hz
    crossing_frequency: float  # rad/s, motor frame
    precession_frequency: float  # Hz, lab
    growth_slope: float  # 1/(s Hz)
    lyapunov: float  # l1 at LYAP_STEPS[0]
    lyapunov_fine: float  # l1 at LYAP_STEPS[1]
    lyapunov_error: float  # their spread
    rightmost: bool  # the pair is the rightmost of the full spectrum
    residual: float  # rms |u - Omega x X| of the steady state, um/s
    newton_iterations: int  # over the corrector
    evaluations: int  # growth-rate evaluations of the corrector
    start: str  # Newton's start of the first evaluation: secant / previous / auto / anchor
    predicted: float  # the predictor's omega, Hz (nan for an anchor)
    wall_time_s: float
    cpu_time_s: float
    eigenvalue: complex = 0j
    steady: SteadyState | None = field(default=None, repr=False)

    @property
    def sign_confidence(self) -> float:
        """|l1| / its error (module doc: the sign is decided above 2)."""
        return abs(self.lyapunov) / self.lyapunov_error if self.lyapunov_error > 0 else math.inf

    def as_dict(self) -> dict:
        """The scalar figures (JSON-ready)."""
        out = {k: getattr(self, k) for k in FIGURES}
        out.update(rightmost=int(self.rightmost), eig_re=self.eigenvalue.real,
                   eig_im=self.eigenvalue.imag)
        return {k: (v.item() if isinstance(v, np.generic) else v) for k, v in out.items()}


@dataclass
class Segment:
    """A followed piece of a curve: its points in the order computed, and why it ended."""

    points: list[CurvePoint]
    end: str  # "reached" (p_end), or the reason it stopped
    bautin: list[CurvePoint] = field(default_factory=list)


def _same_shape(start, scene: Scene) -> bool:
    X = start.X if isinstance(start, SteadyState) else start[0]
    return X.shape[0] == scene.n_points


class Rescue(tuple):
    """A neighbour's state (X, D) to be started with pseudo-time (tau0 = steady.TAU0, 60
    iterations) instead of plain Newton: the "rescue" start (``follow``)."""


def _eval(scene_p: Scene, omega: float, start, lam):
    """(lambda, SteadyState) at motor frequency omega: Newton from start, lambda tracked
    from lam by shift-invert (identified from the full spectrum when lam is None)."""
    sc = with_value(scene_p, "motor.frequency", omega)
    if not isinstance(start, str) and not _same_shape(start, sc):
        start = "auto"
    kw = {} if isinstance(start, str) else {"max_iter": NEIGHBOUR_ITER}
    if isinstance(start, Rescue):
        kw = {"tau0": TAU0}
        start = tuple(start)
    ss = steady_state(sc, start, **kw)
    if lam is None:
        sp = spectrum(ss.jacobian, ss.omega_hz, k=12)
        i = sp.leading_complex()
        if i < 0:
            raise CurveError(f"omega = {omega:g} Hz: no complex pair among the rightmost")
        return complex(sp.eigenvalues[i]), ss
    lams, _ = nearest(ss.jacobian, complex(lam), k=1)
    return complex(lams[0]), ss


def _correct(scene_p, omega, start, lam, slope, rtol):
    """Secant iterations on g(omega) = Re lambda (module doc). Returns (omega_HB, lambda,
    SteadyState, slope, evaluations, Newton iterations)."""
    hist = []  # (omega, lambda, ss)
    its = 0
    for _ in range(MAX_EVALS):
        lam, ss = _eval(scene_p, omega, start, lam)
        its += ss.iterations
        hist.append((omega, lam, ss))
        if len(hist) >= 2 and hist[-1][0] != hist[-2][0]:
            (w0, l0, _), (w1, l1, _) = hist[-2], hist[-1]
            slope = (l1.real - l0.real) / (w1 - w0)
        if slope is None or slope == 0.0 or not math.isfinite(slope):
            nxt = omega * (1.0 + 1e-3)
        else:
            dw = -lam.real / slope
            if abs(dw) <= rtol * omega:
                return omega + dw, lam, ss, slope, len(hist), its
            nxt = omega + math.copysign(min(abs(dw), MAX_OMEGA_STEP * omega), dw)
        omega, start = nxt, _next_start(hist, nxt)
    raise CurveError(f"no convergence of the Hopf condition in {MAX_EVALS} evaluations "
                     f"(last omega {omega:.6g} Hz, Re lambda {hist[-1][1].real:.3g} 1/s)")


def _next_start(hist, omega):
    """Newton's start at omega: the secant in omega from the last two steady states."""
    if len(hist) < 2:
        return hist[-1][2]
    return predictor([hist[-2][2], hist[-1][2]], [hist[-2][0], hist[-1][0]], omega)


def locate(scene: Scene, omega: float, start="auto", lam: complex | None = None,
           slope: float | None = None, rtol: float = 1e-6, label: str = "",
           predicted: float = math.nan) -> CurvePoint:
    """The Hopf point in the motor frequency of `scene` from omega (Hz): the corrector, the
    rightmost check, l1 at LYAP_STEPS and the other figures (module doc)."""
    t_wall, t_cpu = time.perf_counter(), time.process_time()
    w, lam, ss, slope, n_ev, its = _correct(scene, float(omega), start, lam, slope, rtol)
    full = spectrum(ss.jacobian, ss.omega_hz, k=12)
    tol = 1e-6 * abs(lam)
    rightmost = all(e.real <= lam.real + 1e-9 * abs(lam) for e in full.eigenvalues
                    if abs(e - lam) > tol and abs(e - lam.conjugate()) > tol)
    l1s = lyapunov_coefficient(ss, lam, LYAP_STEPS)
    l1, l1f = l1s[LYAP_STEPS[0]], l1s[LYAP_STEPS[1]]
    name = label or (start if isinstance(start, str) else "secant")
    return CurvePoint(
        p=math.nan, omega_hb=float(w), crossing_frequency=float(abs(lam.imag)),
        precession_frequency=float(w - abs(lam.imag) / (2.0 * math.pi)),
        growth_slope=float(slope), lyapunov=float(l1), lyapunov_fine=float(l1f),
        lyapunov_error=float(abs(l1 - l1f)), rightmost=bool(rightmost),
        residual=float(ss.residual_u), newton_iterations=int(its), evaluations=int(n_ev),
        start=name, predicted=float(predicted), wall_time_s=time.perf_counter() - t_wall,
        cpu_time_s=time.process_time() - t_cpu, eigenvalue=lam, steady=ss)


def anchor(scene: Scene, key: str, p: float, guess: float, rtol: float = 1e-6) -> CurvePoint:
    """The first point of a segment: the pointwise Hopf point (solver.bifurcation.hopf,
    from the guess in Hz) at key = p, then corrected like every curve point."""
    t_wall, t_cpu = time.perf_counter(), time.process_time()
    sc = with_value(scene, key, p)
    hp = hopf_point(sc, key="motor.frequency", guess=guess, rtol=1e-5)
    pt = locate(sc, hp.omega_hb, hp.steady, hp.eigenvalue, hp.growth_slope, rtol,
                label="anchor")
    pt.p = float(p)
    pt.newton_iterations += hp.newton_iterations
    pt.evaluations += hp.evaluations
    pt.wall_time_s = time.perf_counter() - t_wall
    pt.cpu_time_s = time.process_time() - t_cpu
    return pt


# ---- the walk -----------------------------------------------------------------------------


def _snap(p: float, quantum: float | None) -> float:
    return p if not quantum else round(p / quantum) * quantum


def _next_p(t_last, direction, h, t_end, through_t, quantum, p_last, through_p, p_end):
    """The next p: t_last + direction h, landed on a through point or the end when it is
    within the step (or within 0.3 h beyond it), snapped to the quantum."""
    t = t_last + direction * h
    for tt, exact in sorted(zip([*through_t, t_end], [*through_p, p_end], strict=True),
                            key=lambda v: direction * v[0]):
        if direction * (tt - t_last) > 1e-12 and direction * (t - tt) >= -0.3 * h:
            return exact  # landed on exactly (not exp(log(p)))
    p = _snap(math.exp(t), quantum)
    if quantum and abs(p - p_last) < 0.5 * quantum:
        p = p_last + direction * quantum
    return p


def _predict(pts: list[CurvePoint], p: float, m0: float) -> float:
    """omega at p: secant in (ln p, ln omega) from the last two points, else exponent m0."""
    a = pts[-1]
    if len(pts) < 2:
        return a.omega_hb * (p / a.p) ** m0
    b = pts[-2]
    m = math.log(a.omega_hb / b.omega_hb) / math.log(a.p / b.p)
    return a.omega_hb * (p / a.p) ** m


def _deformation(ss: SteadyState, scene: Scene):
    """(dX, R): the steady state relative to the scene's untilted helix H: dX = X - X_H (um),
    R = D_H^T D (the rotation that takes the helix's triads to the state's, per point)."""
    XH, DH = untilted_state(scene)
    return ss.X - XH, np.einsum("nji,njk->nik", DH, ss.D)


def _shifted(pts, p, scene, key, scene_p):
    """The "shift" start: the last state's deformation from its own helix put on the helix
    at p (positions: dX(s) added, extrapolated by the secant of the last two deformations in
    ln p when their point counts agree; triads: D_H(p) R). Per point index s_i = i ds: a
    rod with another point count gets the deformation at the same fraction of its length
    (positions interpolated linearly, triads from the nearest point)."""
    XH, DH = untilted_state(scene_p)
    n = XH.shape[0]
    dX, R = _deformation(pts[-1].steady, with_value(scene, key, pts[-1].p))
    if len(pts) >= 2 and pts[-2].steady is not None and pts[-2].steady.X.shape == dX.shape:
        dX0, _ = _deformation(pts[-2].steady, with_value(scene, key, pts[-2].p))
        s = math.log(p / pts[-1].p) / math.log(pts[-1].p / pts[-2].p)
        dX = dX + s * (dX - dX0)
    m = dX.shape[0]
    if m == n:
        return XH + dX, np.einsum("nij,njk->nik", DH, R)
    u = np.arange(n) * (m - 1) / (n - 1)  # the same fraction of the length
    X = XH + np.stack([np.interp(u, np.arange(m), dX[:, k]) for k in range(3)], axis=1)
    D = np.einsum("nij,njk->nik", DH, R[np.rint(u).astype(int)])
    return X, D


def _start_for(pts, p, how: str, scene_p, scene=None, key=None):
    """Newton's start at p: "shift" (the last deformation on the new helix, ``_shifted``),
    "secant" (the chart secant along ln p of the last two steady states), "previous" (the
    last state), "auto"; "secant"/"previous" become "auto" where the point count differs."""
    last = pts[-1].steady
    if how == "shift" and last is not None:
        return _shifted(pts, p, scene, key, scene_p)
    if how == "auto" or last is None or not _same_shape(last, scene_p):
        return "auto"
    if how == "previous" or len(pts) < 2 or pts[-2].steady is None \
            or not _same_shape(pts[-2].steady, scene_p):
        return last
    tv = [math.log(pts[-2].p), math.log(pts[-1].p)]
    return predictor([pts[-2].steady, last], tv, math.log(p))


def follow(scene: Scene, key: str, p0: float, p_end: float, through=(), first=None,
           done=(), on_point=None, guess: float | None = None, h0: float = 0.1,
           h_min: float = 0.005, h_max: float = 0.3, start: str | None = None,
           rtol: float = 1e-6, quantum: float | None = None, max_points: int = 200,
           log=None) -> Segment:
    """Follow the Hopf curve in key from p0 to p_end (module doc).

    first: the CurvePoint at p0 (default: ``anchor`` from guess); done: points already
    computed in this segment (a resumed segment continues after the last, which must carry
    its steady state); on_point(point, h_next) is called as soon as each point is computed
    (the caller stores it). quantum: p is put on multiples of it (rod.filament_length: ds).
    Returns the Segment with every point (done ones included) and why it ended.
    """
    say = log or (lambda s: None)
    start = start or default_start(key)
    pts = list(done)
    h = h0
    if not pts:
        pt = first if first is not None else anchor(scene, key, p0, guess, rtol)
        pt.p = float(p0)
        pts.append(pt)
        if on_point:
            on_point(pt, h)
    else:
        h = getattr(pts[-1], "h_next", h0) or h0
    direction = 1.0 if p_end > p0 else -1.0
    t_end = math.log(p_end)
    through_p = [float(v) for v in through if direction * (v - p0) > 0
                 and direction * (p_end - v) > 0]
    through_t = [math.log(v) for v in through_p]
    m0 = EXPONENT_GUESS.get(key, 0.0)
    bautins = []
    while direction * (p_end - pts[-1].p) > 0 and len(pts) < max_points:
        p = _next_p(math.log(pts[-1].p), direction, h, t_end, through_t, quantum, pts[-1].p,
                    through_p, p_end)
        try:
            pt = _step(scene, key, pts, p, m0, start, rtol, last_try=h * 0.5 < h_min)
        except (SteadyStateError, CurveError, HopfError, np.linalg.LinAlgError) as exc:
            h *= 0.5
            say(f"  {key} = {p:.6g}: {type(exc).__name__}: {str(exc)[:120]}; step -> {h:.3g}")
            if h < h_min or (quantum and h * abs(pts[-1].p) < quantum and
                             abs(p - pts[-1].p) <= quantum * 1.01):
                return Segment(pts, _end_reason(pts, exc), bautins)
            continue
        h = _adapt(h, pt.evaluations, h_max)
        if math.copysign(1, pt.lyapunov) != math.copysign(1, pts[-1].lyapunov):
            bautins.append(bautin(scene, key, pts[-1], pt, rtol=rtol, log=say))
        pts.append(pt)
        say(f"  {key} = {p:.6g}: omega_HB = {pt.omega_hb:.7g} Hz (predicted "
            f"{pt.predicted:.7g}), l1 = {pt.lyapunov:.4g} +- {pt.lyapunov_error:.2g}, "
            f"{pt.evaluations} evals, {pt.wall_time_s:.2f} s; next step {h:.3g}")
        if on_point:
            on_point(pt, h)
    return Segment(pts, "reached" if pts[-1].p == p_end else "max_points", bautins)


def _adapt(h, evaluations, h_max):
    if evaluations <= EASY:
        return min(h * GROW, h_max)
    if evaluations > HARD:
        return h * SHRINK
    return h


def _end_reason(pts, exc) -> str:
    """'fold?' when the slope d ln omega / d ln p has grown steeply, else the failure."""
    if len(pts) >= 3:
        s = [math.log(pts[i].omega_hb / pts[i - 1].omega_hb) / math.log(pts[i].p / pts[i - 1].p)
             for i in (-1, -2)]
        if abs(s[0]) > 3.0 * max(abs(s[1]), 0.1):
            return f"fold? (d ln omega / d ln p grew from {s[1]:.3g} to {s[0]:.3g})"
    return f"stopped: {type(exc).__name__}: {str(exc)[:160]}"


def default_start(key: str) -> str:
    """"shift" for a key of the rod's geometry (rod.*), "secant" otherwise (module doc)."""
    return "shift" if key.startswith("rod.") else "secant"


def _step(scene, key, pts, p, m0, how, rtol, last_try=False) -> CurvePoint:
    """The corrected point at p from the last points; for a key that changes the point
    count, a failed "shift" start is retried once from "auto" before the step is halved.
    last_try (the step would go below h_min): the start is retried with pseudo-time
    ("rescue": the same predicted state, tau0 = steady.TAU0, 60 iterations), then "auto"."""
    try:
        return _step_from(scene, key, pts, p, m0, how, rtol)
    except (SteadyStateError, CurveError):
        if not last_try and (key not in GEOMETRY_KEYS or how == "auto"):
            raise
    if last_try and how != "auto":
        try:
            return _step_from(scene, key, pts, p, m0, "rescue:" + how, rtol)
        except (SteadyStateError, CurveError):
            pass
    return _step_from(scene, key, pts, p, m0, "auto", rtol)


def _step_from(scene, key, pts, p, m0, how, rtol) -> CurvePoint:
    """The corrected point at p from the last points (predictor, start, corrector)."""
    sc = with_value(scene, key, p)
    w = _predict(pts, p, m0)
    rescue = how.startswith("rescue:")
    how = how.removeprefix("rescue:")
    start = _start_for(pts, p, how, sc, scene, key)
    last = pts[-1]
    name = start if isinstance(start, str) else ("previous" if start is last.steady
                                                 else how)
    if rescue and not isinstance(start, str):
        X, D = (start.X, start.D) if isinstance(start, SteadyState) else start
        start, name = Rescue((X, D)), "rescue"
    pt = locate(sc, w, start, last.eigenvalue, last.growth_slope, rtol, label=name,
                predicted=w)
    pt.p = float(p)
    return pt


def bautin(scene: Scene, key: str, pa: CurvePoint, pb: CurvePoint, rtol: float = 1e-6,
           ptol: float = 1e-3, max_iter: int = 8, log=None) -> CurvePoint:
    """The Bautin point between two curve points whose l1 differ in sign: regula falsi on
    l1(ln p) (Illinois variant), each l1 from a corrected Hopf point started from the nearer
    end. Stops when the bracket is below ptol (relative) or |l1| <= its error. The point
    returned has ``start = "bautin"``."""
    say = log or (lambda s: None)
    a, b = pa, pb
    fa, fb = a.lyapunov, b.lyapunov
    best = a if abs(fa) < abs(fb) else b
    side = 0
    for _ in range(max_iter):
        ta, tb = math.log(a.p), math.log(b.p)
        t = tb - fb * (tb - ta) / (fb - fa) if fb != fa else 0.5 * (ta + tb)
        p = math.exp(t)
        near = a if abs(t - ta) < abs(t - tb) else b
        sc = with_value(scene, key, p)
        w = near.omega_hb * (p / near.p) ** (math.log(b.omega_hb / a.omega_hb) / (tb - ta))
        st = near.steady if near.steady is not None and _same_shape(near.steady, sc) else "auto"
        c = locate(sc, w, st, near.eigenvalue, near.growth_slope, rtol, label="bautin")
        c.p = float(p)
        say(f"  Bautin search: {key} = {p:.6g}, l1 = {c.lyapunov:.4g} +- {c.lyapunov_error:.2g}")
        best = c
        if abs(c.lyapunov) <= c.lyapunov_error or abs(tb - ta) <= ptol:
            break
        if math.copysign(1, c.lyapunov) == math.copysign(1, fa):
            a, fa = c, c.lyapunov
            if side == -1:
                fb *= 0.5
            side = -1
        else:
            b, fb = c, c.lyapunov
            if side == 1:
                fa *= 0.5
            side = 1
    best.start = "bautin"
    return best
