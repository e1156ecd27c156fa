"""Buckling of the hook (paper section III.B): metrics of a buckling-angle time series.

The buckling angle is the axis angle of the run (angle between the rotation
axis z and the helical axis, solver/observables.py), in degrees.
"""

from __future__ import annotations

import numpy as np

RETURN_THRESHOLD_DEG = 1.0


def buckling_metrics(time, angle, t_from: float = 0.0, settle_window: float = 0.005,
                     threshold: float = RETURN_THRESHOLD_DEG) -> dict:
    """Summary of a buckling-angle series (time in s, angle in degrees).

    - max_angle: largest angle at t >= t_from (deg), t_max: its time (s);
    - final_angle: mean over the last `settle_window` seconds (deg);
    - returned: the final angle is within `threshold` degrees of the rotation axis
      (paper Fig. 7: "comes back toward the straight state within 1 degree").
    """
    time = np.asarray(time, dtype=float)
    angle = np.asarray(angle, dtype=float)
    if time.size == 0:
        raise ValueError("empty time series")
    sel = time >= t_from
    if not np.any(sel):
        sel = np.ones_like(time, dtype=bool)
    i = int(np.argmax(np.where(sel, angle, -np.inf)))
    tail = time >= time[-1] - settle_window
    final = float(np.mean(angle[tail]))
    return {
        "max_angle": float(angle[i]),
        "t_max": float(time[i]),
        "final_angle": final,
        "returned": bool(final < threshold),
    }
