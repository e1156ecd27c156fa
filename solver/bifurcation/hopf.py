"""The Hopf point of the relative equilibrium and its criticality.

As a parameter p (the motor frequency by default; any scene key "section.key") varies,
the steady state in the motor's frame (solver.bifurcation.steady) is followed by
continuation with a secant predictor, and the rightmost complex pair lambda(p) of its
Jacobian (solver.bifurcation.spectrum) is tracked by shift-invert about its last value.
The Hopf point p_HB is the zero of g(p) = Re lambda(p): bracketed by secant steps from the
guess (from the stable side: if the rightmost complex pair is unstable at the guess, the
search first steps to where it is stable, identifying the rightmost pair afresh from the
full spectrum at each step, so that the first crossing is found), then located by
Brent's method (scipy.optimize.brentq) to |dp| <= rtol |p| (default 1e-5). ``rightmost``
says whether the pair at the crossing is the rightmost of the full spectrum there.
Reported with it:

    crossing_frequency   omega_0 = Im lambda(p_HB)            rad/s, motor frame
    precession_frequency omega - omega_0 / (2 pi)             Hz, lab (motor.frequency omega)
    growth_slope         d Re lambda / dp at p_HB             central difference, dp = 1e-3 p
    lyapunov             first Lyapunov coefficient l1        (Kuznetsov 2004, eq. 3.20):

    l1 = 1/(2 omega_0) Re[ <p, C(q,q,qbar)> - 2 <p, B(q, A^{-1} B(q,qbar))>
                           + <p, B(qbar, (2 i omega_0 - A)^{-1} B(q,q))> ],

with A = dG/dy at the steady state, A q = i omega_0 q, A^T p = -i omega_0 p,
<p, q> = pbar^T q = 1, <q, q> = 1, and B, C the second and third derivatives of the
motor-frame rates G in the chart around the steady state (solver.bifurcation.frame),
by central differences along unit real directions with step h (chart units: um, rad):

    B(x, x)    = [G(h x) - 2 G(0) + G(-h x)] / h^2                      + O(h^2)
    C(x, x, x) = [G(2h x) - 2 G(h x) + 2 G(-h x) - G(-2h x)] / (2 h^3)  + O(h^2)

and complex or mixed arguments by multilinearity and polarisation (B(x, y) =
[B(x+y, x+y) - B(x-y, x-y)] / 4, C(a, a, b) = [C3(a+b) - C3(a-b) - 2 C3(b)] / 6,
C(a, b, b) = [C3(a+b) + C3(a-b) - 2 C3(a)] / 6). l1 is a small difference of large
terms: ``lyapunov_coefficient`` reports it at several steps so that its convergence can
be checked before its sign is trusted (tests/test_hopf.py). l1 > 0: subcritical (the
bifurcating periodic orbit is unstable and coexists with the stable steady state below
p_HB); l1 < 0: supercritical. The units of l1 follow the normalisation <q, q> = 1 in
chart units (1/(s um^2) for a displacement-dominated q); only its sign is invariant.
Scaling q by s scales l1 by 1/s^2, so l1 falls like 1/n with the number n of free points
for the same physical mode; ``lyapunov_per_point`` = n l1 (q scaled to unit rms per
point) is comparable across resolutions (tests/test_hopf.py: 0.00142 and 0.00144 at 48 and
96 free points).

Measured on sweeps/scenes/whirling.toml without tilt (M = 145, one core): Re lambda =
-9.228, -3.483, -0.409, +2.806 1/s at 1400, 1450, 1475, 1500 Hz (Im = 8662 to 9273 rad/s;
the rest of the spectrum at -232.7 1/s and below); omega_HB = 1478.2444 Hz, crossing
frequency 9140.03 rad/s, lab precession 23.56 Hz, d Re lambda / d omega = 0.1265 1/(s Hz),
l1 = +3.58e-6 (3.59, 3.60, 3.58, 3.51e-6 at steps 0.005, 0.01, 0.02, 0.04): subcritical;
4.7 s from a guess of 1450 Hz, the steady state included. rkc2 from the steady state plus
the mode (rtol 1e-3) grew at 9.93 1/s at 1.05 omega_HB (predicted 9.99) and decayed at
-8.70 1/s at 0.95 omega_HB (predicted -8.75), precessing at 25.73 and 21.56 Hz (predicted
25.74, 21.57). A guess far above omega_HB costs much more (a = 0.0025 from 1500 Hz:
omega_HB = 532.0 Hz in 155 s, the steady states far beyond onset being hard to reach).

Parameters that change the discretisation (rod.ds, rod.filament_length, rod.hook_length:
the number of points and round(L_h / ds) hook segments) make g piecewise in p; each
evaluation then starts afresh ("auto") when the number of points changes, and Brent
converges to a jump if the crossing falls there: prefer continuous keys (moduli.*,
motor.frequency, fluid.*). Measured on sweeps/scenes/vibrio.toml with the hook relaxed at
570 Hz: the pair crosses at moduli.hook_a_relaxed = 1.120e-4 g um^3/s^2 (subcritical), and
a second, nearly static pair (Im ~ 76 rad/s) turns unstable between 5e-5 and 3e-5.

Public API
----------
hopf_point(scene, key="motor.frequency", guess=None, step=0.05, rtol=1e-5, start="auto",
           lyapunov_step=LYAP_STEP, **steady_kw) -> HopfPoint
growth_rate(scene, key, value, ...) -> (lambda, SteadyState)  one evaluation of g
lyapunov_coefficient(steady, lam=None, steps=(LYAP_STEP,)) -> dict step -> l1
kuznetsov_l1(G, A, lam, steps) -> dict step -> l1   (any map G with G(0) = 0, Jacobian A)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
from scipy.optimize import brentq

from ..config import Scene
from .frame import MotorFrame, value_of, with_value
from .spectrum import nearest, spectrum
from .steady import SteadyState, SteadyStateError, predictor, steady_state

NEIGHBOUR_ITER = 12  # Newton iterations from a predicted neighbour before the step is halved
LYAP_STEP = 2e-2  # chart units (um, rad) along unit directions: difference step of B, C


class HopfError(RuntimeError):
    """No Hopf point found (no sign change of the growth rate within the search)."""


@dataclass
class HopfPoint:
    """The Hopf point of a scene in one parameter, and the normal form's cubic coefficient."""

    param: str  # the scene key varied
    omega_hb: float  # its value at the crossing (Hz for motor.frequency)
    crossing_frequency: float  # Im lambda at the crossing, rad/s (motor frame)
    precession_frequency: float  # omega - crossing_frequency / (2 pi), Hz (lab)
    growth_slope: float  # d Re lambda / d param, 1/s per unit of param
    lyapunov: float  # first Lyapunov coefficient l1
    criticality: str  # "subcritical" (l1 > 0) or "supercritical"
    residual: float  # rms |u - Omega x X| of the steady state at the crossing, um/s
    residual_w: float  # rms |w - Omega| there, rad/s
    newton_iterations: int  # over the whole search
    wall_time_s: float
    eigenvalue: complex = 0j  # lambda at the crossing (Re ~ 0)
    steady: SteadyState | None = None
    mode: np.ndarray | None = None  # q (n, 6) complex
    evaluations: int = 0  # growth-rate evaluations (steady state + eigenvalue)
    rightmost: bool = True  # the tracked pair is the rightmost of the full spectrum there
    spectrum_method: str = ""
    lyapunov_steps: dict = field(default_factory=dict)  # step -> l1
    lyapunov_per_point: float = 0.0  # n l1: q scaled to unit rms per free point (module doc)

    def as_dict(self) -> dict:
        """The scalar results (JSON-ready)."""
        return {"param": self.param, "omega_hb": self.omega_hb,
                "crossing_frequency": self.crossing_frequency,
                "precession_frequency": self.precession_frequency,
                "growth_slope": self.growth_slope, "lyapunov": self.lyapunov,
                "criticality": self.criticality, "residual": self.residual,
                "residual_w": self.residual_w, "newton_iterations": self.newton_iterations,
                "wall_time_s": self.wall_time_s, "evaluations": self.evaluations,
                "lyapunov_per_point": self.lyapunov_per_point,
                "rightmost": self.rightmost, "spectrum_method": self.spectrum_method}


class _Tracker:
    """Evaluations of g(p) = Re lambda(p) with continuation and eigenvalue tracking."""

    def __init__(self, scene: Scene, key: str, start, steady_kw: dict):
        self.scene = scene
        self.key = key
        self.start = start
        self.kw = steady_kw
        self.sols: dict[float, SteadyState] = {}
        self.lams: dict[float, complex] = {}
        self.newton = 0
        self.evaluations = 0

    def _guess(self, p: float):
        if not self.sols:
            return self.start
        ps = sorted(self.sols, key=lambda v: abs(v - p))[:2]
        branch = [self.sols[v] for v in sorted(ps, key=lambda v: -abs(v - p))]
        return predictor(branch, sorted(ps, key=lambda v: -abs(v - p)), p)

    def _sigma(self, p: float) -> complex:
        ps = sorted(self.lams, key=lambda v: abs(v - p))[:2]
        if len(ps) == 2 and ps[0] != ps[1]:
            l0, l1 = self.lams[ps[0]], self.lams[ps[1]]
            return l0 + (l1 - l0) * (p - ps[0]) / (ps[1] - ps[0])
        return self.lams[ps[0]]

    def _solve(self, p: float, depth: int = 0) -> SteadyState:
        """The steady state at p: Newton from the prediction; on failure, halve the gap to
        the nearest solution first (continuation in smaller steps, at most 6 halvings)."""
        sc = with_value(self.scene, self.key, p)
        guess = self._guess(p)
        if isinstance(guess, tuple) and guess[0].shape != MotorFrame(sc).initial_state()[0].shape:
            guess = self.start if isinstance(self.start, str) else "auto"
        if not isinstance(guess, tuple):
            return steady_state(sc, guess, **self.kw)
        kw = dict(self.kw)
        kw.setdefault("max_iter", NEIGHBOUR_ITER)
        try:
            return steady_state(sc, guess, **kw)
        except SteadyStateError:
            if depth >= 6:
                raise
        near = min(self.sols, key=lambda v: abs(v - p))
        mid = 0.5 * (near + p)
        self.sols[mid] = self._solve(mid, depth + 1)
        self.newton += self.sols[mid].iterations
        return self._solve(p, depth + 1)

    def identify(self, p: float) -> complex:
        """The rightmost complex eigenvalue at p from the full spectrum; tracking restarts
        from it (the eigenvalue history is dropped, the solutions are kept)."""
        p = float(p)
        self.lams = {}
        return self(p)

    def __call__(self, p: float) -> complex:
        p = float(p)
        if p in self.lams:
            return self.lams[p]
        self.evaluations += 1
        if p in self.sols:
            ss = self.sols[p]
        else:
            ss = self._solve(p)
            self.newton += ss.iterations
        if not self.lams:
            sp = spectrum(ss.jacobian, ss.omega_hz, k=12)
            i = sp.leading_complex()
            if i < 0:
                raise HopfError(f"{self.key} = {p:g}: no complex eigenvalue among the rightmost")
            lam = complex(sp.eigenvalues[i])
        else:
            sig = self._sigma(p)
            lams, _ = nearest(ss.jacobian, sig, k=1)
            lam = complex(lams[0])
        self.sols[p] = ss
        self.lams[p] = lam
        return lam


def growth_rate(scene: Scene, key: str, value: float, start="auto", **steady_kw):
    """(lambda, SteadyState): the rightmost complex eigenvalue (Im > 0) at key = value."""
    tr = _Tracker(scene, key, start, steady_kw)
    lam = tr(value)
    return lam, tr.sols[float(value)]


def _bracket(tr: _Tracker, p0: float, step: float, max_evals: int = 25):
    """(pa, pb) with Re lambda of opposite signs, the first crossing from the stable side.

    At p0 the rightmost complex pair is identified (full spectrum) and followed one step
    (relative `step`) to learn in which direction it destabilises. If it is unstable at p0,
    the search first moves to the stable side in steps of 3 `step` (relative), identifying
    the rightmost pair afresh at each, so that the crossing found is the first one met
    from the stable side and not another pair's. Then secant steps towards the zero.
    """
    g0 = tr.identify(p0).real
    p1 = p0 * (1.0 + step) if p0 != 0.0 else step
    g1 = tr(p1).real
    rising = g1 > g0  # Re lambda grows with p
    if g0 > 0.0:
        down = -1.0 if rising else 1.0
        pa, ga = p0, g0
        for _ in range(max_evals):
            pb = pa * (1.0 + 3.0 * down * step) if pa != 0.0 else 3.0 * down * step
            gb = tr.identify(pb).real
            if gb <= 0.0:
                break
            pa, ga = pb, gb
        else:
            raise HopfError(f"{tr.key}: the pair stays unstable from {p0:g} to {pb:g}")
        pa, ga, pb = pb, gb, pb * (1.0 - down * step) if pb != 0.0 else -down * step
        gb = tr(pb).real
    elif not rising:  # stable and moving towards more stability: turn
        pa, ga = p0, g0
        pb = p0 * (1.0 - step) if p0 != 0.0 else -step
        gb = tr(pb).real
    else:
        pa, ga, pb, gb = p0, g0, p1, g1
    for _ in range(max_evals):
        if ga * gb <= 0.0:
            return (pa, pb) if pa < pb else (pb, pa)
        dp = pb - pa
        sec = -gb * (pb - pa) / (gb - ga) if gb != ga else 2.0 * dp
        # go towards the zero, at least 0.5 and at most 4 times the last step (and past it a bit)
        dp_new = math.copysign(min(max(abs(sec) * 1.2, 0.5 * abs(dp)), 4.0 * abs(dp)), sec)
        pa, ga = pb, gb
        pb = pb + dp_new
        if pb * p0 <= 0.0 and p0 != 0.0:  # e.g. the motor's sense of rotation reversed
            raise HopfError(f"{tr.key}: no crossing on the side of {p0:g} (the search reached "
                            f"{pa:g} with Re lambda = {ga:.3g} 1/s and would change the sign "
                            f"of {tr.key})")
        gb = tr(pb).real
    raise HopfError(f"{tr.key}: no sign change of the growth rate between {p0:g} and {pb:g}")


def hopf_point(scene: Scene, key: str = "motor.frequency", guess: float | None = None,
               step: float = 0.05, rtol: float = 1e-5, start="auto",
               lyapunov_step: float = LYAP_STEP, lyapunov_steps=(), **steady_kw) -> HopfPoint:
    """omega_HB: where the rightmost complex pair crosses Re = 0 (module doc).

    guess: the parameter's starting value (default: its value in the scene); step: the
    first relative step of the bracketing; rtol: relative tolerance on the crossing.
    lyapunov_steps: extra difference steps at which l1 is also reported.
    """
    t_wall = time.perf_counter()
    p0 = float(value_of(scene, key) if guess is None else guess)
    tr = _Tracker(scene, key, start, steady_kw)
    pa, pb = _bracket(tr, p0, step)
    scale = max(abs(pa), abs(pb))
    p_hb = brentq(lambda p: tr(p).real, pa, pb, xtol=rtol * scale * 0.1, rtol=1e-15,
                  maxiter=100)
    lam = tr(p_hb)
    ss = tr.sols[p_hb]
    dp = 1e-3 * scale
    slope = (tr(p_hb + dp).real - tr(p_hb - dp).real) / (2.0 * dp)
    full = spectrum(ss.jacobian, ss.omega_hz, k=12)
    i = full.leading_complex()
    rightmost = i >= 0 and abs(full.eigenvalues[i] - lam) <= 1e-6 * abs(lam) and all(
        e.real <= lam.real + 1e-9 * abs(lam) for e in full.eigenvalues
        if abs(e - lam) > 1e-6 * abs(lam) and abs(e - lam.conjugate()) > 1e-6 * abs(lam))
    steps = tuple(sorted({float(lyapunov_step), *map(float, lyapunov_steps)}))
    l1s = lyapunov_coefficient(ss, lam, steps)
    l1 = l1s[float(lyapunov_step)]
    om = ss.omega_hz
    q = _critical_vectors(ss.jacobian, lam)[0]
    return HopfPoint(
        param=key, omega_hb=float(p_hb), crossing_frequency=float(lam.imag),
        precession_frequency=float(om - lam.imag / (2.0 * math.pi)), growth_slope=float(slope),
        lyapunov=float(l1), criticality="subcritical" if l1 > 0.0 else "supercritical",
        residual=ss.residual_u, residual_w=ss.residual_w, newton_iterations=tr.newton,
        wall_time_s=time.perf_counter() - t_wall, eigenvalue=lam, steady=ss,
        mode=q.reshape(-1, 6), evaluations=tr.evaluations, rightmost=bool(rightmost),
        spectrum_method=full.method, lyapunov_steps=l1s,
        lyapunov_per_point=float(l1 * (q.size // 6)))


# ---- the first Lyapunov coefficient ------------------------------------------------------


def _critical_vectors(A: np.ndarray, lam: complex):
    """(q, p): A q = i w q, A^T p = -i w p, <q, q> = 1, <p, q> = 1 (w = Im lam > 0)."""
    lam = complex(0.0, abs(lam.imag)) + lam.real
    ls, vs = nearest(A, lam, k=1)
    q = vs[:, 0] / np.linalg.norm(vs[:, 0])
    ls, vs = nearest(A.T.copy(), lam, k=1)  # A^T v = lam v  =>  p = conj(v): A^T p = conj(lam) p
    p = np.conj(vs[:, 0])
    c = np.vdot(p, q)
    return q, p / np.conj(c)


class _Forms:
    """B and C of a map G (flat real vectors) at 0, by central differences (module doc)."""

    def __init__(self, G, h: float):
        self.G = G
        self.h = h
        self.G0 = None

    def _g0(self, n):
        if self.G0 is None:
            self.G0 = self.G(np.zeros(n))
        return self.G0

    def B2(self, x):
        nx = np.linalg.norm(x)
        if nx == 0.0:
            return np.zeros_like(x)
        u = x / nx
        h = self.h
        return nx * nx * (self.G(h * u) - 2.0 * self._g0(x.size) + self.G(-h * u)) / (h * h)

    def B(self, x, y):
        """Real bilinear B(x, y) by polarisation of unit-scaled directions."""
        nx, ny = np.linalg.norm(x), np.linalg.norm(y)
        if nx == 0.0 or ny == 0.0:
            return np.zeros_like(x)
        u, v = x / nx, y / ny
        return nx * ny * (self.B2(u + v) - self.B2(u - v)) / 4.0

    def Bc(self, x, y):
        """B(x, y) for complex x, y by bilinearity."""
        a, b, c, d = x.real, x.imag, y.real, y.imag
        return (self.B(a, c) - self.B(b, d)) + 1j * (self.B(a, d) + self.B(b, c))

    def C3(self, x):
        nx = np.linalg.norm(x)
        if nx == 0.0:
            return np.zeros_like(x)
        u = x / nx
        h = self.h
        return nx ** 3 * (self.G(2 * h * u) - 2.0 * self.G(h * u) + 2.0 * self.G(-h * u)
                          - self.G(-2 * h * u)) / (2.0 * h ** 3)

    def Cqqqbar(self, q):
        """C(q, q, qbar) = C3(a) + C(a,b,b) + i (C(a,a,b) + C3(b)), q = a + i b."""
        a, b = q.real, q.imag
        na, nb = np.linalg.norm(a), np.linalg.norm(b)
        ua, ub = a / na, b / nb
        ca, cb = self.C3(ua), self.C3(ub)
        cp, cm = self.C3(ua + ub), self.C3(ua - ub)
        aab = (cp - cm - 2.0 * cb) / 6.0  # C(ua, ua, ub)
        abb = (cp + cm - 2.0 * ca) / 6.0  # C(ua, ub, ub)
        re = na ** 3 * ca + na * nb * nb * abb
        im = na * na * nb * aab + nb ** 3 * cb
        return re + 1j * im


def kuznetsov_l1(G, A: np.ndarray, lam: complex, steps=(LYAP_STEP,)) -> dict:
    """l1 of the map G (callable on flat real y, G(0) an equilibrium) with Jacobian A there.

    lam: the critical eigenvalue (omega_0 = |Im lam|); returns {h: l1} for each step h.
    """
    w0 = abs(lam.imag)
    q, p = _critical_vectors(A, lam)
    lu_A = sla.lu_factor(A, check_finite=False)
    N = A.shape[0]
    M2 = -A.astype(complex)
    M2[np.diag_indices(N)] += 2j * w0
    lu_2 = sla.lu_factor(M2, check_finite=False)
    qbar = np.conj(q)
    out = {}
    for h in steps:
        fm = _Forms(G, float(h))
        Bqqbar = fm.Bc(q, qbar).real  # real by symmetry
        Bqq = fm.Bc(q, q)
        r1 = sla.lu_solve(lu_A, Bqqbar, check_finite=False)
        r2 = sla.lu_solve(lu_2, Bqq, check_finite=False)
        term = (np.vdot(p, fm.Cqqqbar(q)) - 2.0 * np.vdot(p, fm.Bc(q, r1.astype(complex)))
                + np.vdot(p, fm.Bc(qbar, r2)))
        out[float(h)] = float(term.real / (2.0 * w0))
    return out


def lyapunov_coefficient(steady: SteadyState, lam: complex | None = None,
                         steps=(LYAP_STEP,)) -> dict:
    """l1 (Kuznetsov's formula, module doc) at each difference step in steps: {h: l1}.

    lam: the critical eigenvalue (default: the rightmost complex one of steady's Jacobian);
    its real part is ignored (omega_0 = |Im lam|).
    """
    A = steady.jacobian
    frame = MotorFrame(steady.scene)
    if A is None:
        A = frame.jacobian(steady.X, steady.D)
    if lam is None:
        sp = spectrum(A, steady.omega_hz, k=12)
        lam = complex(sp.eigenvalues[sp.leading_complex()])
    X, D = steady.X, steady.D
    return kuznetsov_l1(lambda y: frame.residual_chart(X, D, y), A, lam, steps)
