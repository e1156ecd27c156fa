"""Tethered rotary motor with a piecewise-constant schedule (paper eqs 3-5).

Sense (docs/model.md, Motor): omega > 0 is CCW seen from the filament looking at the
motor, i.e. the motor's angular velocity is +2 pi omega z-hat. The motor angle
theta(t) = integral of 2 pi omega(t) dt is continuous across a switch, and the
motor triad is R_z(theta(t)) applied to the initial triad of point 0 (eqs 3-4
as printed turn the other way; whirl reads them as transposed).
"""

from __future__ import annotations

import numpy as np

from .rotations import rot_z


class MotorSchedule:
    """Piecewise-constant omega(t) and hook state; times in s, frequencies in Hz."""

    def __init__(self, entries: list[dict], enabled: bool = True):
        self.enabled = bool(enabled)
        self.starts = np.array([e["start"] for e in entries], dtype=float)
        self.freqs = np.array([e["frequency"] for e in entries], dtype=float)
        self.hooks = [e["hook"] for e in entries]
        # motor angle at the start of each entry (rad)
        durations = np.diff(self.starts)
        self.theta_starts = np.concatenate([[0.0], np.cumsum(2 * np.pi * self.freqs[:-1] * durations)])

    def index(self, t: float) -> int:
        """Entry in force at time t (an entry starting exactly at t is in force)."""
        return int(np.searchsorted(self.starts, t, side="right") - 1)

    def frequency(self, t: float) -> float:
        return float(self.freqs[self.index(t)]) if self.enabled else 0.0

    def hook_state(self, t: float) -> str:
        return self.hooks[self.index(t)]

    def angle(self, t: float) -> float:
        """Motor angle theta(t) in rad."""
        i = self.index(t)
        return float(self.theta_starts[i] + 2 * np.pi * self.freqs[i] * (t - self.starts[i]))

    def switch_times(self, t0: float, t1: float) -> list[float]:
        """Schedule switch times strictly inside (t0, t1)."""
        return [float(s) for s in self.starts[1:] if t0 < s < t1]

    def triad(self, t: float, D0: np.ndarray) -> np.ndarray:
        """Motor triad at time t from the initial triad D0 (rows D1, D2, D3)."""
        return D0 @ rot_z(self.angle(t)).T
