"""Observables computed on the fly at each output time (plain NumPy, O(M)).

Definitions (recorded in every output's attributes):
- tip: X of the free end, um.
- helical axis: the moving average of the filament's points over one helical
  period, a window of round(pitch/ds) consecutive points (docs/model.md, Observables), taken
  from where the ramp r(s) = r0 (1 - exp(-q (s - L_h)^2)) has reached 95 % of r0
  (s - L_h >= sqrt(ln 20 / q), 1.22 um at q = 2): the moving average of a helix
  whose radius still grows leaves a spiral residue, which read 0.30 degrees on
  the untilted Table I helix with the ramp included and 0.02 without.
- axis direction: the principal direction of the axis points (the line fitted
  through them by least squares), oriented from the motor end to the free end.
- axis angle: angle between +z and the axis direction, degrees (0..180; > 90
  means the filament points below the motor).
- mean axis curvature: the curvature of the axis curve, by the turning angle
  between chords of h = window/2 points, averaged along the axis, 1/um.
- crankshafting phase: azimuth atan2(e_y, e_x) of the axis direction, rad.
- length error: max_k | |X_{k+1}-X_k| / |X0_{k+1}-X0_k| - 1 |.
- orthonormality error: max_k max_ij |(D_k D_k^T - I)_ij|.
"""

from __future__ import annotations

import numpy as np

OBSERVABLES = {
    # name: (units, long_name)
    "tip": ("um", "position of the free end of the rod"),
    "axis_direction": ("1", "unit direction of the fitted helical axis (motor to free end)"),
    "axis_angle": ("degree", "angle between the rotation axis z and the helical axis"),
    "axis_curvature": ("um-1", "mean curvature of the helical axis"),
    "crank_phase": ("rad", "azimuth of the helical axis about z (crankshafting phase)"),
    "elastic_energy": ("g um2 s-2", "elastic energy of the rod (paper eq 11)"),
    "length_error": ("1", "largest relative change of a segment's length"),
    "ortho_error": ("1", "largest deviation of a triad from orthonormality"),
}


def axis_window(pitch: float, ds: float) -> int:
    return max(2, int(round(pitch / ds)))


def axis_first_point(n_points: int, n_hook: int, ds: float, ramp_q: float, radius: float,
                     window: int, helix: bool = True) -> int:
    """First point of the filament used for the helical axis (past 95 % of the ramp).

    Falls back to the hook's end when fewer than window + 4 points would remain.
    """
    if not helix or radius == 0.0:
        return n_hook
    skip = int(np.ceil(np.sqrt(np.log(20.0) / ramp_q) / ds))
    first = n_hook + skip
    return first if n_points - first >= window + 4 else n_hook


def helical_axis(X: np.ndarray, first: int, window: int) -> np.ndarray:
    """Moving average over `window` points of X[first:] (the filament); (P, 3)."""
    Xf = X[first:]
    if Xf.shape[0] <= window:
        return Xf.mean(axis=0, keepdims=True)
    c = np.cumsum(np.vstack([np.zeros((1, 3)), Xf]), axis=0)
    return (c[window:] - c[:-window]) / window


def axis_direction(A: np.ndarray) -> np.ndarray:
    if A.shape[0] < 2:
        return np.array([0.0, 0.0, 1.0])
    C = A - A.mean(axis=0)
    _, _, vt = np.linalg.svd(C, full_matrices=False)
    e = vt[0]
    if np.dot(e, A[-1] - A[0]) < 0:
        e = -e
    return e


def axis_curvature(A: np.ndarray, h: int) -> float:
    """Mean curvature of the polyline A sampled with chords of h points."""
    P = A.shape[0]
    if P < 2 * h + 1 or h < 1:
        return 0.0
    a = A[h:-h] - A[: -2 * h]
    b = A[2 * h :] - A[h:-h]
    la = np.linalg.norm(a, axis=1)
    lb = np.linalg.norm(b, axis=1)
    cosang = np.clip(np.einsum("ij,ij->i", a, b) / (la * lb), -1.0, 1.0)
    return float(np.mean(np.arccos(cosang) / (0.5 * (la + lb))))


def length_error(X: np.ndarray, seg0: np.ndarray) -> float:
    seg = np.linalg.norm(np.diff(X, axis=0), axis=1)
    return float(np.max(np.abs(seg / seg0 - 1.0)))


def ortho_error(D: np.ndarray) -> float:
    G = np.einsum("kij,klj->kil", D, D) - np.eye(3)
    return float(np.max(np.abs(G)))


def observe(X, D, first, window, seg0, energy_value) -> dict:
    """All scalar/vector observables of one state."""
    A = helical_axis(X, first, window)
    e = axis_direction(A)
    return {
        "tip": X[-1].copy(),
        "axis_direction": e,
        "axis_angle": float(np.degrees(np.arccos(np.clip(e[2], -1.0, 1.0)))),
        "axis_curvature": axis_curvature(A, max(1, window // 2)),
        "crank_phase": float(np.arctan2(e[1], e[0])),
        "elastic_energy": float(energy_value),
        "length_error": length_error(X, seg0),
        "ortho_error": ortho_error(D),
    }


def screw_parameters(X: np.ndarray, D: np.ndarray, trim: int = 0):
    """Radius, pitch (um) and handedness (+1 right, -1 left) of a discrete screw.

    Each pair of neighbouring frames (X_k, D_k) -> (X_{k+1}, D_{k+1}) is a
    screw motion: a rotation by phi about a unit axis e (the relative rotation
    of the triads) and an advance t = (X_{k+1} - X_k).e along it. Then
    pitch = 2 pi |t| / phi, radius = |dX_perp| / (2 sin(phi/2)), and the
    handedness is sign(t). Medians over the segments, skipping `trim` at each end.
    """
    radii, pitches, hands = [], [], []
    for k in range(trim, X.shape[0] - 1 - trim):
        A = D[k + 1].T @ D[k]  # maps D_k rows to D_{k+1} rows
        phi = np.arccos(np.clip((np.trace(A) - 1.0) / 2.0, -1.0, 1.0))
        if phi < 1e-9:
            continue
        e = np.array([A[2, 1] - A[1, 2], A[0, 2] - A[2, 0], A[1, 0] - A[0, 1]]) / (2 * np.sin(phi))
        dx = X[k + 1] - X[k]
        t = float(dx @ e)
        perp = np.linalg.norm(dx - t * e)
        radii.append(perp / (2.0 * np.sin(phi / 2.0)))
        pitches.append(2.0 * np.pi * abs(t) / phi)
        hands.append(np.sign(t))
    return float(np.median(radii)), float(np.median(pitches)), int(np.sign(np.sum(hands)))
