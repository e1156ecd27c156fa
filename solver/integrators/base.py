"""The integrator interface and per-run accounting."""

from __future__ import annotations

import math
from dataclasses import dataclass

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_STRAIN = 2
STATUS_BEND = 3
REASONS = {
    STATUS_NONFINITE: "non-finite velocity (NaN/Inf)",
    STATUS_STRAIN: "shear/stretch strain beyond limits.strain_bound",
    STATUS_BEND: "bend/twist strain beyond limits.bend_bound",
}


@dataclass
class Stats:
    """Cost and accuracy accounting of a run (summed over advance calls)."""

    steps: int = 0
    rhs_evals: int = 0
    rejected: int = 0
    dt_min: float = math.inf
    dt_max: float = 0.0
    error_estimate: float = math.nan  # last accepted step's estimate (adaptive only)

    def add(self, steps, rhs_evals, rejected, dt_min, dt_max, err=math.nan):
        self.steps += int(steps)
        self.rhs_evals += int(rhs_evals)
        self.rejected += int(rejected)
        if steps:
            self.dt_min = min(self.dt_min, float(dt_min))
            self.dt_max = max(self.dt_max, float(dt_max))
        if not math.isnan(err):
            self.error_estimate = float(err)


class Integrator:
    """Advances a Problem's state from t0 to t1 (no schedule switch inside)."""

    name = "base"
    order = 0
    explicit = True
    adaptive = False
    summary = ""

    def advance(self, prob, t0: float, t1: float, stats: Stats) -> tuple[float, int]:
        """Advance prob.X, prob.D (and markers) in place; return (t reached, status)."""
        raise NotImplementedError
