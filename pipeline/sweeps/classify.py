"""State classifier: twirling, overwhirling, undecided or diverged, from the tilt's trend.

A run is labelled from the time series of its axis angle theta(t) (the angle
between z and the fitted helical axis, solver.observables). The decision is
made *while the run goes on* (``Classifier.callback`` is passed to
``solver.run.simulate`` and stops the run as soon as its label is certain),
and it is made from the *trend* of the tilt rather than from saturation,
because runs near omega_c settle slowly (critical slowing down, docs/model.md, Time scales
"Relaxation times").

Model of the trend (fitted on a trailing window once the start-up transient
has passed)::

    theta(t) = c + B * expm1(sigma * tau) / sigma,     tau = t - t_window_start

i.e. an exponential departure from (sigma > 0) or approach to (sigma < 0) the
level c, with B = dtheta/dt at the window start; sigma -> 0 is the straight
line c + B tau, so the family is continuous through the critical point. The
twirling state does not return to exactly 0 degrees: the axis angle of a
finite discrete helix has a floor of a few tenths to a few degrees (the
asymptote c), which this model fits instead of assuming. sigma is found by
profiling the residual sum of squares over a grid of sigma * window, and its
confidence interval from the profile F-test (Venzon-Moolgavkar style)::

    RSS(sigma) <= RSS_min * (1 + F_{1, n-3}(confidence) / (n - 3))

The residuals are serially correlated (the tilt wobbles with nutation and beats, and
the output interval is short): every interval and test uses the AR(1) effective sample
size n (1 - rho) / (1 + rho), rho the lag-1 autocorrelation of the residuals, so that a
wobble is not mistaken for a significant trend. The confidence recorded is 1 - p of the
F-test of sigma = 0 (no exponential trend) against the best fit.

The twirling *floor* of a run is the axis angle of its untilted helix
(``static_floor``, measured with the solver's own observables; 0.03 degrees at Table I
resolution, ~1.8 degrees on the coarse test rod); "near the floor" below means within
``twirl_band`` (3 degrees) of it.

Rules, checked at every output time (defaults in ``Thresholds``):

1. the solver reports divergence                     -> ``diverged`` (from status)
2. theta >= max(theta_over, theta_start + 20 deg)   -> ``overwhirling`` at once
3. after ``transient``: sigma's interval > 0, B > 0  -> overwhirling candidate
   (the tilt grows exponentially)
4. after ``transient``: sigma's interval < 0 and the asymptote c - B/sigma near the
   floor                                             -> twirling candidate
   (the tilt relaxes to the floor)
3b/4b. the straight-line member of the family: a slope whose interval excludes 0,
   a relative change across the window beyond ``min_change``, and a sigma interval
   that does not contradict it (sigma_hi > 0 for growth; sigma_lo < 0 and theta below
   floor + twirl_band or half its first recorded value, for decay) -> the same
   candidates (slow, near-critical trends); a steady growth counts only once the
   tilt exceeds its first recorded value (a tilt that dipped in the transient and
   climbs back to the twirling floor is not growth)
4c. envelope: the range (max - min) of the tilt in the last window against the
   window before it; a ratio below ``envelope_ratio`` with the tilt below
   floor + twirl_band -> twirling candidate (decaying excursions: the tilt of a twirling
   rod beats around its floor, as the perturbation turns relative to the floor's
   offset), above its inverse with a rising maximum -> overwhirling candidate.
4d. settled: the range over a full window below ``settle_band`` with the tilt below
   floor + twirl_band and no significant rise -> twirling candidate.
4e. beyond the tip: the tilt above ``theta_tip_below`` (90 degrees, the helix pointing below
   the motor) over a whole window and its slope not significantly negative -> overwhirling
   candidate. Only a start tilted past theta_over can meet it before rule 2 (a start at 149
   degrees must reach 169 for rule 2): such a start first relaxes (to 114 degrees within
   6 ms at 1280 Hz on the whirling scene), then settles at 141-145 degrees (overwhirled,
   0.3 s) or falls through to twirling; without 4e the settled one ended "undecided".
   All trend rules need a full window past the transient.
5. a candidate that holds for ``persist`` consecutive checks and ``hold_frac`` of a
   window is certain: the run is stopped and the reason (rule, sigma with its
   interval, confidence, time) is recorded.
6. no certainty by the horizon t_max (the scene's t_end) -> ``undecided``, with
   the leaning (relaxing to the floor or growing exponentially, else the sign of the
   last window's slope) and its confidence recorded;
   bisection uses the leaning and flags the bracket as soft.

Label codes (integer, CF flag_values/flag_meanings; -1 is the missing code of
the result cube for a point with no run).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

MISSING = -1
TWIRLING = 0
OVERWHIRLING = 1
UNDECIDED = 2
DIVERGED = 3
FAILED = 4
LABELS = {
    MISSING: "missing",
    TWIRLING: "twirling",
    OVERWHIRLING: "overwhirling",
    UNDECIDED: "undecided",
    DIVERGED: "diverged",
    FAILED: "failed",
}
LABEL_CODES = {v: k for k, v in LABELS.items()}
FLAG_VALUES = np.array(sorted(LABELS), dtype=np.int8)
FLAG_MEANINGS = " ".join(LABELS[k] for k in sorted(LABELS))


OVER_MARGIN_DEG = 20.0  # a start tilted past theta_over must grow by this much


@dataclass
class Thresholds:
    """Classifier settings ([classify] in a sweep file). Times are fractions of t_max
    when given as ``*_frac``, so that they scale with the run's horizon."""

    theta_over: float = field(
        default=60.0,
        metadata={
            "unit": "degree",
            "doc": "axis angle beyond which a run is overwhirling at once "
            "(the twirling floor is a few degrees at most)",
        },
    )
    twirl_band: float = field(
        default=3.0,
        metadata={
            "unit": "degree",
            "doc": "largest excess of the tilt (or of its fitted asymptote) over the run's "
            "twirling floor that still counts as twirling",
        },
    )
    transient_frac: float = field(
        default=0.05,
        metadata={
            "unit": "1",
            "doc": "start-up transient, as a fraction of t_max: no trend decision before it",
        },
    )
    transient_min: float = field(
        default=5e-4, metadata={"unit": "s", "doc": "lower bound on the start-up transient"}
    )
    window_frac: float = field(
        default=0.2,
        metadata={"unit": "1", "doc": "length of the trailing fit window, as a fraction of t_max"},
    )
    min_samples: int = field(
        default=10,
        metadata={"unit": "1", "doc": "fewest samples in the fit window before a trend decision"},
    )
    confidence: float = field(
        default=0.99,
        metadata={
            "unit": "1",
            "doc": "confidence level of the growth-rate interval used for decisions",
        },
    )
    min_change: float = field(
        default=0.05,
        metadata={
            "unit": "1",
            "doc": "relative change of the tilt across the window needed for a decision "
            "on a linear trend",
        },
    )
    envelope_ratio: float = field(
        default=0.5,
        metadata={
            "unit": "1",
            "doc": "range of the tilt in the last window over the range in the window before: "
            "below it the "
            "tilt's excursions decay (twirling), above its inverse they grow (overwhirling)",
        },
    )
    theta_tip_below: float = field(
        default=90.0,
        metadata={
            "unit": "degree",
            "doc": "a tilt above this over a whole window, without a significant fall, is "
            "overwhirled (the helix points below the motor; for starts tilted past theta_over)",
        },
    )
    settle_band: float = field(
        default=0.1,
        metadata={
            "unit": "degree",
            "doc": "a tilt whose range over the last window is below this is settled (twirling)",
        },
    )
    persist: int = field(
        default=5,
        metadata={
            "unit": "1",
            "doc": "consecutive checks a candidate label must hold to be certain",
        },
    )
    hold_frac: float = field(
        default=0.25,
        metadata={
            "unit": "1",
            "doc": "... and for at least this fraction of the window (simulated time)",
        },
    )
    noise_floor: float = field(
        default=0.01,
        metadata={
            "unit": "degree",
            "doc": "smallest residual scatter assumed in the fit (guards noise-free signals)",
        },
    )
    early_stop: bool = field(
        default=True, metadata={"unit": "1", "doc": "stop a run as soon as its label is certain"}
    )

    @classmethod
    def from_dict(cls, data: dict | None, where: str = "classify") -> Thresholds:
        from solver.config import ConfigError

        data = dict(data or {})
        fields = {f.name: f for f in dataclasses.fields(cls)}
        kw = {}
        for k, v in data.items():
            if k not in fields:
                raise ConfigError(f"{where}.{k}: unknown key (known: {', '.join(fields)})")
            tp = str(fields[k].type)
            if "bool" in tp:
                if not isinstance(v, bool):
                    raise ConfigError(f"{where}.{k}: must be a boolean, got {v!r}")
            elif "int" in tp:
                if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                    raise ConfigError(f"{where}.{k}: must be a positive integer, got {v!r}")
            else:
                if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                    raise ConfigError(f"{where}.{k}: must be a number, got {v!r}")
                v = float(v)
                if v <= 0:
                    raise ConfigError(f"{where}.{k}: must be positive, got {v!r}")
            kw[k] = v
        th = cls(**kw)
        if not 0 < th.confidence < 1:
            raise ConfigError(f"{where}.confidence: must be between 0 and 1, got {th.confidence}")
        if th.twirl_band >= th.theta_over:
            raise ConfigError(f"{where}.twirl_band: must be below theta_over ({th.theta_over})")
        if th.transient_frac + th.window_frac >= 1:
            raise ConfigError(f"{where}.window_frac: transient_frac + window_frac must be below 1")
        return th

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


# ---- the trend fit -----------------------------------------------------------------------

_K_GRID = np.concatenate([-np.geomspace(30.0, 1e-3, 90), [0.0], np.geomspace(1e-3, 30.0, 90)])


@dataclass
class Trend:
    """Fit of theta = c + B expm1(sigma tau)/sigma on a window."""

    sigma: float  # 1/s
    sigma_lo: float
    sigma_hi: float
    B: float  # degree/s
    c: float  # degree (level; the asymptote when sigma < 0)
    confidence: float  # 1 - p of sigma = 0
    n: int
    rss: float
    slope: float = math.nan  # degree/s, straight-line fit on the window
    slope_lo: float = math.nan
    slope_hi: float = math.nan
    change: float = math.nan  # relative change of the straight line across the window
    slope_confidence: float = math.nan  # 1 - p of a non-zero slope (two-sided t-test)

    @property
    def asymptote(self) -> float:
        return self.c - self.B / self.sigma if self.sigma < 0 else math.inf


def _profile(s: np.ndarray, y: np.ndarray, ks: np.ndarray):
    """RSS, level and slope coefficient of y ~ c + b expm1(k s)/k for every k (closed form)."""
    with np.errstate(over="ignore", invalid="ignore"):
        kk = np.where(ks == 0.0, 1.0, ks)[:, None]
        G = np.where(ks[:, None] == 0.0, s[None, :], np.expm1(kk * s[None, :]) / kk)
    gm = G.mean(axis=1, keepdims=True)
    ym = y.mean()
    Gc = G - gm
    yc = y - ym
    var = np.einsum("ij,ij->i", Gc, Gc)
    cov = Gc @ yc
    b = cov / var
    rss = float(yc @ yc) - cov * b
    c = ym - b * gm[:, 0]
    return np.maximum(rss, 0.0), c, b


def _lag1(r: np.ndarray) -> float:
    """Lag-1 autocorrelation of residuals, clipped to [0, 0.99]."""
    r = r - r.mean()
    d = float(r @ r)
    if d <= 0 or r.size < 3:
        return 0.0
    return float(min(max(float(r[:-1] @ r[1:]) / d, 0.0), 0.99))


def fit_trend(
    t: np.ndarray, y: np.ndarray, confidence: float = 0.99, noise_floor: float = 0.01
) -> Trend:
    """Profile least-squares fit of an exponential trend with a free level (see module doc)."""
    from scipy import stats

    t = np.asarray(t, float)
    y = np.asarray(y, float)
    n = t.size
    if n < 4:
        raise ValueError("fit_trend needs at least 4 samples")
    T = t[-1] - t[0]
    s = (t - t[0]) / T
    rss, cs, bs = _profile(s, y, _K_GRID)
    i0 = int(np.argmin(rss))
    # refine the minimum between the neighbouring grid points
    lo_k, hi_k = _K_GRID[max(i0 - 1, 0)], _K_GRID[min(i0 + 1, _K_GRID.size - 1)]
    fine = np.linspace(lo_k, hi_k, 41)
    frss, fc, fb = _profile(s, y, fine)
    j = int(np.argmin(frss))
    k_best, c_best, b_best, rss_best = float(fine[j]), float(fc[j]), float(fb[j]), float(frss[j])
    floor = n * noise_floor**2
    rmin = max(rss_best, floor)
    # serially correlated residuals (the tilt wobbles: nutation, beats) carry less
    # information than n independent samples: AR(1) effective sample size
    G = _profile(s, y, np.array([k_best]))
    resid = y - (G[1][0] + G[2][0] * (s if k_best == 0.0 else np.expm1(k_best * s) / k_best))
    rho = _lag1(resid)
    n_eff = max(5.0, n * (1 - rho) / (1 + rho))
    infl = n / n_eff  # variance inflation of the estimates
    dof = max(n_eff - 3, 2.0)
    fcrit = stats.f.ppf(confidence, 1, dof)
    thr = rmin * (1 + fcrit * infl / (n - 3))
    inside = np.nonzero(rss <= thr)[0]
    if inside.size == 0:  # only the refined minimum is inside
        inside = np.array([i0])

    def cross(i_out, i_in):  # linear interpolation of the threshold crossing in k
        k1, k2, r1, r2 = _K_GRID[i_out], _K_GRID[i_in], rss[i_out], rss[i_in]
        if r1 == r2:
            return float(k2)
        return float(k2 + (k1 - k2) * (thr - r2) / (r1 - r2))

    ilo, ihi = int(inside.min()), int(inside.max())
    klo = -math.inf if ilo == 0 else min(cross(ilo - 1, ilo), k_best)
    khi = math.inf if ihi == _K_GRID.size - 1 else max(cross(ihi + 1, ihi), k_best)
    izero = int(np.nonzero(_K_GRID == 0.0)[0][0])
    F0 = max(rss[izero] - rmin, 0.0) / (rmin / (n - 3)) / infl
    conf = float(stats.f.cdf(F0, 1, dof))
    k = k_best
    coefs = np.column_stack([cs, bs])
    # straight line with its t-interval (the sigma = 0 member of the family)
    b1, b0 = coefs[izero, 1], coefs[izero, 0]
    line_res = y - (b0 + b1 * s)
    rho_l = _lag1(line_res)
    infl_l = 1.0 / max((1 - rho_l) / (1 + rho_l), 5.0 / n)
    se2 = max(rss[izero], floor) / (n - 2) / float(np.sum((s - s.mean()) ** 2)) * infl_l
    dof_l = max(n / infl_l - 2, 2.0)
    tcrit = stats.t.ppf(0.5 + confidence / 2, dof_l)
    half = tcrit * math.sqrt(se2)
    start = b0 if abs(b0) > 0 else 1.0
    tstat = abs(b1) / math.sqrt(se2) if se2 > 0 else math.inf
    slope_conf = float(1.0 - 2.0 * stats.t.sf(tstat, dof_l))
    return Trend(
        sigma=k / T,
        sigma_lo=klo / T,
        sigma_hi=khi / T,
        B=b_best / T,
        c=c_best,
        confidence=conf,
        n=n,
        rss=rss_best,
        slope=float(b1) / T,
        slope_lo=float(b1 - half) / T,
        slope_hi=float(b1 + half) / T,
        change=float(b1 / abs(start)),
        slope_confidence=slope_conf,
    )


# ---- the on-line classifier --------------------------------------------------------------


class Classifier:
    """Collects (t, theta) through ``callback`` and decides the label (see module doc)."""

    def __init__(
        self, thresholds: Thresholds | None = None, t_max: float = 0.01, floor: float = 0.0
    ):
        self.th = thresholds or Thresholds()
        self.t_max = float(t_max)
        self.floor = float(floor)  # axis angle of the untilted helix (see static_floor)
        self.twirl_max = self.floor + self.th.twirl_band
        self.t: list[float] = []
        self.theta: list[float] = []
        self.phase: list[float] = []
        self.candidate: int | None = None
        self.streak = 0
        self.t_candidate = math.nan
        self.decided: int | None = None
        self.reason = ""
        self.t_decided = math.nan
        self.trend: Trend | None = None

    @property
    def transient(self) -> float:
        return max(self.th.transient_min, self.th.transient_frac * self.t_max)

    @property
    def window(self) -> float:
        return self.th.window_frac * self.t_max

    def _verdict(self) -> tuple[int | None, str]:
        th = self.th
        t_now = self.t[-1]
        theta_now = self.theta[-1]
        # a run that starts tilted beyond theta_over must still tilt further to count
        over = max(th.theta_over, self.theta[0] + OVER_MARGIN_DEG)
        if theta_now >= over:
            return (
                OVERWHIRLING,
                f"axis angle {theta_now:.1f} deg passed {over:.4g} deg "
                f"(theta_over = {th.theta_over:g}, or the start + {OVER_MARGIN_DEG:g})",
            )
        if t_now < self.transient:
            return None, ""
        t = np.asarray(self.t)
        if t_now - self.transient < self.window:
            return None, ""  # trend decisions only on a full window past the transient
        sel = t >= t_now - self.window
        if sel.sum() < th.min_samples:
            return None, ""
        tr = fit_trend(t[sel], np.asarray(self.theta)[sel], th.confidence, th.noise_floor)
        self.trend = tr
        pct = f"{100 * th.confidence:g} %"
        desc = (
            f"growth rate {tr.sigma:.4g} 1/s ({pct} CI [{tr.sigma_lo:.4g}, {tr.sigma_hi:.4g}]), "
            f"confidence {tr.confidence:.4f}"
        )
        lin = (
            f"slope {tr.slope:.4g} deg/s ({pct} CI [{tr.slope_lo:.4g}, {tr.slope_hi:.4g}]), "
            f"change {100 * tr.change:+.1f} % across the window"
        )
        # envelope of the excursions: the window before the last one, if past the transient
        yw = np.asarray(self.theta)[sel]
        rng_last = float(yw.max() - yw.min())
        prev = (t >= t_now - 2 * self.window) & (t < t_now - self.window) & (t >= self.transient)
        env = ""
        if t_now - 2 * self.window >= self.transient and prev.sum() >= th.min_samples:
            yp = np.asarray(self.theta)[prev]
            rng_prev = float(yp.max() - yp.min())
            ratio = rng_last / rng_prev if rng_prev > 0 else math.inf
            env = f"tilt range {rng_last:.3g} deg in the last window, {rng_prev:.3g} deg before"
            if ratio < th.envelope_ratio and yw.max() < self.twirl_max and not tr.slope_lo > 0:
                return TWIRLING, f"excursions decay: {env} (ratio {ratio:.3g}); {desc}"
            if ratio > 1 / th.envelope_ratio and yw.max() > yp.max() and rng_last > th.settle_band:
                return OVERWHIRLING, f"excursions grow: {env} (ratio {ratio:.3g}); {desc}"
        if yw.min() > th.theta_tip_below and not tr.slope_hi < 0:
            # the tip below the motor for a whole window, not falling: overwhirled (a start
            # tilted past 90 degrees first relaxes, then settles there or falls through)
            return OVERWHIRLING, (f"tilt stays above {th.theta_tip_below:g} deg (the tip below "
                                  f"the motor) over the last window, not falling: {lin}")
        if (
            rng_last < th.settle_band
            and theta_now < self.twirl_max
            and not tr.slope_lo > 0
            and t_now - self.transient >= self.window
        ):
            return TWIRLING, f"settled: tilt range {rng_last:.3g} deg over the last window; {desc}"
        if tr.sigma_lo > 0 and tr.B > 0:
            return OVERWHIRLING, f"tilt grows exponentially: {desc}"
        if tr.sigma_hi < 0 and tr.asymptote < self.twirl_max:
            return TWIRLING, f"tilt relaxes to {tr.asymptote:.2f} deg: {desc}"
        if (
            tr.slope_lo > 0
            and tr.sigma_hi > 0
            and tr.change > th.min_change
            and theta_now > self.theta[0]
        ):
            return OVERWHIRLING, f"tilt grows steadily: {lin}; {desc}"
        if (
            tr.slope_hi < 0
            and tr.sigma_lo < 0
            and tr.change < -th.min_change
            and theta_now < max(self.twirl_max, 0.5 * self.theta[0])
        ):
            return TWIRLING, f"tilt falls steadily: {lin}; {desc}"
        return None, ""

    def callback(self, t: float, obs: dict) -> str | None:
        """For ``simulate(callback=...)``: returns a stop reason once the label is certain."""
        self.t.append(float(t))
        self.theta.append(float(obs["axis_angle"]))
        self.phase.append(float(obs.get("crank_phase", math.nan)))
        if self.decided is not None:
            return None
        label, why = self._verdict()
        if label is None:
            self.candidate, self.streak = None, 0
            return None
        immediate = why.startswith("axis angle")
        if label == self.candidate:
            self.streak += 1
        else:
            self.candidate, self.streak, self.t_candidate = label, 1, float(t)
        held = float(t) - self.t_candidate >= self.th.hold_frac * self.window
        if immediate or (self.streak >= self.th.persist and held):
            self.decided = label
            self.t_decided = float(t)
            self.reason = f"{LABELS[label]} at t = {t:.4g} s: {why}"
            if not immediate:
                self.reason += (
                    f" (held for {self.streak} checks, {float(t) - self.t_candidate:.3g} s)"
                )
            if self.th.early_stop:
                return self.reason
        return None

    def leaning(self) -> tuple[int, float]:
        """(+1 overwhirling, -1 twirling, 0 none) from the last trend, and its confidence."""
        tr = self.trend
        if tr is None:
            return 0, 0.0
        if tr.sigma < 0 and tr.asymptote < self.twirl_max:
            return -1, tr.confidence  # relaxing to the twirling floor
        if tr.sigma > 0 and tr.B > 0:
            return 1, tr.confidence  # growing exponentially
        if tr.slope != 0 and math.isfinite(tr.slope):
            return (1 if tr.slope > 0 else -1), tr.slope_confidence  # where the tilt heads now
        return 0, 0.0

    def summary(self, status: str = "ok", reason: str = "") -> dict:
        """Label, its reason and the trend numbers, for the run's attributes."""
        if status == "diverged":
            label, why = DIVERGED, f"solver diverged: {reason}"
        elif self.decided is not None:
            label, why = self.decided, self.reason
        else:
            lean, conf = self.leaning()
            label = UNDECIDED
            t_last = self.t[-1] if self.t else 0.0
            why = (
                f"undecided at t = {t_last:.4g} s (horizon {self.t_max:.4g} s); leaning "
                f"{ {1: 'overwhirling', -1: 'twirling', 0: 'none'}[lean] } "
                f"(confidence {conf:.3f})"
            )
        lean, lean_conf = self.leaning()
        if label == TWIRLING:
            lean = -1
        elif label == OVERWHIRLING:
            lean = 1
        tr = self.trend
        nan = math.nan
        return {
            "label": LABELS[label],
            "label_code": int(label),
            "label_reason": why,
            "t_decided_s": self.t_decided,
            "leaning": int(lean),
            "leaning_confidence": float(lean_conf),
            "growth_rate": tr.sigma if tr else nan,
            "growth_rate_lo": tr.sigma_lo if tr else nan,
            "growth_rate_hi": tr.sigma_hi if tr else nan,
            "trend_confidence": tr.confidence if tr else nan,
            "tilt_asymptote": (tr.asymptote if tr and tr.sigma < 0 else nan),
            "max_axis_angle": float(np.max(self.theta)) if self.theta else nan,
            "twirling_floor": self.floor,
            "crank_frequency": self.crank_frequency(),
        }

    def crank_frequency(self) -> float:
        """Rotation rate of the axis' azimuth over the last window (Hz; > 0 counter-clockwise)."""
        if len(self.t) < 3:
            return math.nan
        t = np.asarray(self.t)
        sel = t >= t[-1] - max(self.window, 3 * (t[-1] - t[-2]))
        ph = np.unwrap(np.asarray(self.phase)[sel])
        if sel.sum() < 3 or not np.all(np.isfinite(ph)):
            return math.nan
        slope = np.polyfit(t[sel], ph, 1)[0]
        return float(slope / (2 * math.pi))


def static_floor(scene) -> float:
    """The twirling floor of a scene: the axis angle of its *untilted* helix at t = 0.

    A finite discrete helix's fitted axis is not exactly z (a few tenths of a degree at
    Table I resolution, ~1.8 degrees on the coarse test rod); a twirling run relaxes to
    about this angle, not to 0. Measured through ``simulate`` (one step), so that it uses
    exactly the solver's observable definitions."""
    import copy

    from solver.run import simulate

    s0 = copy.deepcopy(scene)
    s0.initial.tilt_curvature = 0.0
    r = simulate(s0, stop_time=min(s0.time.dt, s0.time.output_interval))
    return float(r.obs["axis_angle"][0])


def classify_series(
    t,
    theta,
    thresholds: Thresholds | None = None,
    t_max: float | None = None,
    phase=None,
    floor: float = 0.0,
) -> dict:
    """Classify a recorded series (offline, same rules as the on-line callback)."""
    t = np.asarray(t, float)
    clf = Classifier(thresholds, t_max=t[-1] if t_max is None else t_max, floor=floor)
    ph = np.zeros_like(t) if phase is None else np.asarray(phase, float)
    for i in range(1, t.size):
        if clf.callback(t[i], {"axis_angle": theta[i], "crank_phase": ph[i]}) and clf.th.early_stop:
            break
    return clf.summary()
