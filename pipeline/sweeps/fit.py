"""Power-law fits omega_c = c x^m with a confidence interval on the exponent m.

Least squares on log omega_c = log c + m log x (the paper's "least square
approximations" of y = c x^m, read as a straight line in log-log axes), with
the Student-t interval on m: m +- t_{n-2, (1+level)/2} se(m).

Each omega_c is only known to lie in its bisection bracket [lo, hi]; that
width is an uncertainty the scatter of three or four points cannot show (the
bisection visits a multiplicative lattice around each point's guess, so
near-proportional guesses give near-collinear estimates and a spuriously tight
interval). With ``sigma`` (standard deviation of log y, e.g.
log(hi/lo)/sqrt(12) for a value uniform in its bracket) the fit is weighted and
se(m)^2 is the a-priori one (from sigma) plus the one from the residual
scatter (sigma-weighted), with the Student-t quantile. With two points the line is
exact and the interval comes
from sigma alone (normal quantile) or is undefined (NaN); with one, nothing is
fitted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class PowerFit:
    m: float
    c: float
    m_lo: float
    m_hi: float
    se_m: float
    n: int
    r2: float
    level: float = 0.95

    def label(self, name: str = "x") -> str:
        if not math.isfinite(self.m):
            return "no fit"
        if math.isfinite(self.m_lo):
            return f"m = {self.m:.3f} [{self.m_lo:.3f}, {self.m_hi:.3f}] ({100 * self.level:g} %)"
        return f"m = {self.m:.3f} (n = {self.n}, no interval)"

    def __call__(self, x):
        return self.c * np.asarray(x, float) ** self.m


NOFIT = PowerFit(math.nan, math.nan, math.nan, math.nan, math.nan, 0, math.nan)


def fit_power_law(x, y, level: float = 0.95, sigma=None) -> PowerFit:
    """Fit y = c x^m to the finite, positive pairs of (x, y).

    sigma: optional standard deviations of log y (same shape as y); see the module doc.
    """
    from scipy import stats

    x = np.asarray(x, float).ravel()
    y = np.asarray(y, float).ravel()
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    if sigma is not None:
        sigma = np.broadcast_to(np.asarray(sigma, float).ravel(), y.shape)
        ok &= np.isfinite(sigma) & (sigma > 0)
        if np.any(ok):
            return _weighted(np.log(x[ok]), np.log(y[ok]), sigma[ok], level)
    x, y = x[ok], y[ok]
    n = x.size
    if n < 2 or np.unique(x).size < 2:
        return PowerFit(math.nan, math.nan, math.nan, math.nan, math.nan, int(n), math.nan, level)
    lx, ly = np.log(x), np.log(y)
    sxx = float(np.sum((lx - lx.mean()) ** 2))
    m = float(np.sum((lx - lx.mean()) * (ly - ly.mean())) / sxx)
    b = float(ly.mean() - m * lx.mean())
    res = ly - (b + m * lx)
    sst = float(np.sum((ly - ly.mean()) ** 2))
    r2 = 1.0 - float(res @ res) / sst if sst > 0 else 1.0
    if n > 2:
        se = math.sqrt(float(res @ res) / (n - 2) / sxx)
        half = float(stats.t.ppf(0.5 + level / 2, n - 2)) * se
        lo, hi = m - half, m + half
    else:
        se, lo, hi = math.nan, math.nan, math.nan
    return PowerFit(m, _exp(b), lo, hi, se, int(n), r2, level)


def _weighted(lx, ly, sig, level) -> PowerFit:
    from scipy import stats

    n = lx.size
    if n < 2 or np.unique(lx).size < 2:
        return PowerFit(math.nan, math.nan, math.nan, math.nan, math.nan, int(n), math.nan, level)
    w = 1.0 / sig**2
    xm = float(np.sum(w * lx) / np.sum(w))
    ym = float(np.sum(w * ly) / np.sum(w))
    sxx = float(np.sum(w * (lx - xm) ** 2))
    m = float(np.sum(w * (lx - xm) * (ly - ym)) / sxx)
    b = ym - m * xm
    res = ly - (b + m * lx)
    sst = float(np.sum(w * (ly - ym) ** 2))
    r2 = 1.0 - float(np.sum(w * res**2)) / sst if sst > 0 else 1.0
    se_prior = math.sqrt(1.0 / sxx)
    if n > 2:
        # the residual scatter beyond the brackets (model, classifier) adds in quadrature
        chi2_red = float(np.sum(w * res**2)) / (n - 2)
        se = se_prior * math.sqrt(1.0 + chi2_red)
        q = float(stats.t.ppf(0.5 + level / 2, n - 2))
    else:
        se = se_prior
        q = float(stats.norm.ppf(0.5 + level / 2))
    return PowerFit(m, _exp(b), m - q * se, m + q * se, se, int(n), r2, level)


def _exp(b: float) -> float:
    """exp(b) for the prefactor c; inf instead of an overflow (a steep fit over a wide axis)."""
    return math.exp(b) if b < 709.0 else math.inf
