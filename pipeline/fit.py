"""Power-law fits omega_c = c x^m with a confidence interval on the exponent m.

Ordinary least squares on log omega_c = log c + m log x (the paper's "least
square approximations" of y = c x^m, read as a straight line in log-log axes),
with the Student-t interval on m: m +- t_{n-2, (1+level)/2} se(m). With two
points the line is exact and the interval is undefined (NaN); with one, nothing
is fitted.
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


def fit_power_law(x, y, level: float = 0.95) -> PowerFit:
    """Fit y = c x^m to the finite, positive pairs of (x, y)."""
    from scipy import stats

    x = np.asarray(x, float).ravel()
    y = np.asarray(y, float).ravel()
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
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
    return PowerFit(m, math.exp(b), lo, hi, se, int(n), r2, level)
