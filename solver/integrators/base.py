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
    # implicit integrators (rosw): dense Jacobians built, factorisations of W (LUs, or HODLR
    # inverses with time.w_matrix), linear solves with them, Krylov iterations (0 where no
    # Krylov solver is used)
    jac_builds: int = 0
    lu_factorizations: int = 0
    linear_solves: int = 0
    krylov_iters: int = 0
    # wall time (s) of the Jacobians, factorisations (HODLR compressions included) and (rosw's
    # time.pair) pair searches:
    # the run's fixed linear-algebra cost, against wall_time_s for the steps themselves
    linear_setup_s: float = 0.0

    def add(self, steps, rhs_evals, rejected, dt_min, dt_max, err=math.nan):
        self.steps += int(steps)
        self.rhs_evals += int(rhs_evals)
        self.rejected += int(rejected)
        if steps:
            self.dt_min = min(self.dt_min, float(dt_min))
            self.dt_max = max(self.dt_max, float(dt_max))
        if not math.isnan(err):
            self.error_estimate = float(err)

    def add_linear(self, jac_builds=0, lu_factorizations=0, linear_solves=0, krylov_iters=0,
                   setup_s=0.0):
        self.jac_builds += int(jac_builds)
        self.lu_factorizations += int(lu_factorizations)
        self.linear_solves += int(linear_solves)
        self.krylov_iters += int(krylov_iters)
        self.linear_setup_s += float(setup_s)


class Integrator:
    """Advances a Problem's state from t0 to t1 (no schedule switch inside).

    The contract with the driver (solver.run.simulate):

    - ``advance(prob, t0, t1, stats)`` leaves prob.X, prob.D (and markers) at t1,
      reached exactly (t1 is a step boundary): switch times and t_end are passed
      this way.
    - ``advance(prob, t0, t1, stats, t_hard=T)`` with T > t1 (an output time t1
      with no switch and no end before T): an integrator with ``dense = True``
      may take steps that pass t1 (never T) and writes the state at t1,
      interpolated inside the step that contains it, into prob.X, prob.D; its own
      state stays at the end of its last step, and the next call (t0 = that t1)
      continues from there. An integrator with ``dense = False`` is
      called without t_hard (every output time is a step boundary).
    - A caller that changes prob.X / prob.D between calls, or calls with a t0
      other than the last t1, restarts the integrator from prob's state at t0.
    """

    name = "base"
    order = 0
    explicit = True
    adaptive = False
    dense = False
    summary = ""

    def advance(self, prob, t0: float, t1: float, stats: Stats,
                t_hard: float | None = None) -> tuple[float, int]:
        """Advance prob.X, prob.D (and markers) in place; return (t reached, status)."""
        raise NotImplementedError
