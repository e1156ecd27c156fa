"""Initial configuration, intrinsic strains and per-segment moduli of a scene.

Helix (paper eqs 1-2): X(s) = (r(s) cos(alpha s), r(s) sin(alpha s), s) with
r = 0 on the hook (s <= L_h) and r = r0 (1 - exp(-q (s - L_h)^2)) on the
filament; alpha = -2 pi/pitch for a left-handed filament. Triad: D3 the unit
tangent, D1 the principal normal, D2 = D3 x D1 (the binormal); on the straight
hook D1, D2 are constant and equal to their limit at the hook's end.

Tilt (docs/model.md, Tilt): the helix axis is bent into a circular arc of curvature c
in the x-z plane; a point at height z with lateral offset (x, y) goes to
C(z) + R_y(cz)(x, y, 0), C(z) = ((1 - cos cz)/c, 0, sin(cz)/c), and its triad
is rotated by R_y(cz). The intrinsic strains are those of the untilted helix.

Straight rod (Olson benchmark): X = (0, 0, s), D = identity, intrinsic
strains Omega = (kappa, 0, tau) and gamma0 = (0, 0, 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import Scene
from .elastic import strains_of
from .rotations import rot_y, rot_z


@dataclass
class Body:
    """Arrays that describe one rod: its initial state and its material."""

    s: np.ndarray  # (M,) Lagrangian parameter of the points, um
    X0: np.ndarray  # (M, 3) initial positions, um
    D0: np.ndarray  # (M, 3, 3) initial triads (rows D1, D2, D3)
    Omega: np.ndarray  # (M-1, 3) intrinsic curvature/twist, 1/um
    gam0: np.ndarray  # (M-1, 3) intrinsic shear/stretch, 1
    a_loaded: np.ndarray  # (M-1, 3) bending/twist moduli with the hook loaded
    a_relaxed: np.ndarray  # (M-1, 3) the same with the hook relaxed
    b: np.ndarray  # (M-1, 3) shear/stretch moduli
    n_hook: int  # hook segments
    alpha: float  # helical wave number (signed), 1/um; 0 for the straight rod

    @property
    def M(self) -> int:
        return self.X0.shape[0]


def helix_frame(s, rod):
    """Points and Frenet triads of the untilted helix with hook at parameters s (um).

    Vectorised over the points (a Python loop with NumPy's small-array calls took 8 ms at
    M = 145, ~3 % of a rosw run of Table I): X' = (r' c - r alpha sn, r' sn + r alpha c, 1),
    X'' its derivative, D3 = X' / |X'|, D1 the part of X'' normal to D3, normalised,
    D2 = D3 x D1 (c, sn = cos, sin of alpha s)."""
    alpha = (-1.0 if rod.handedness == "left" else 1.0) * 2.0 * np.pi / rod.pitch
    Lh, r0, q = rod.hook_length, rod.radius, rod.ramp
    s = np.asarray(s, dtype=np.float64)
    M = s.size
    X = np.zeros((M, 3))
    D = np.zeros((M, 3, 3))
    ph = alpha * Lh
    straight = (s <= Lh) | (r0 == 0.0)
    X[straight, 2] = s[straight]
    D[straight] = ((np.cos(ph), np.sin(ph), 0.0), (-np.sin(ph), np.cos(ph), 0.0),
                   (0.0, 0.0, 1.0))
    h = ~straight
    sk = s[h]
    sig = sk - Lh
    ex = np.exp(-q * sig * sig)
    r = r0 * (1.0 - ex)
    r1 = 2.0 * q * sig * r0 * ex
    r2 = 2.0 * q * r0 * ex * (1.0 - 2.0 * q * sig * sig)
    c, sn = np.cos(alpha * sk), np.sin(alpha * sk)
    X[h] = np.stack([r * c, r * sn, sk], axis=1)
    xp = np.stack([r1 * c - r * alpha * sn, r1 * sn + r * alpha * c, np.ones_like(sk)], axis=1)
    xpp = np.stack([(r2 - r * alpha**2) * c - 2.0 * r1 * alpha * sn,
                    (r2 - r * alpha**2) * sn + 2.0 * r1 * alpha * c, np.zeros_like(sk)], axis=1)
    t = xp / np.sqrt((xp * xp).sum(axis=1))[:, None]
    nvec = xpp - (xpp * t).sum(axis=1)[:, None] * t
    nvec /= np.sqrt((nvec * nvec).sum(axis=1))[:, None]
    D[h] = np.stack([nvec, np.cross(t, nvec), t], axis=1)
    return X, D, alpha


def tilt(X, D, c):
    """Bend the z axis into an arc of curvature c (1/um) in the x-z plane (docs/model.md, Tilt):
    X -> C(z) + R_y(cz) (x, y, 0), triad rows D_i -> R_y(cz) D_i (vectorised over points)."""
    if c == 0.0:
        return X.copy(), D.copy()
    R = rot_y(c * X[:, 2])  # one per point
    # C(z) = ((1 - cos cz) / c, 0, sin(cz) / c), from R's own cos and sin
    C = np.stack([(1.0 - R[:, 0, 0]) / c, np.zeros(X.shape[0]), R[:, 0, 2] / c], axis=1)
    lateral = X.copy()
    lateral[:, 2] = 0.0
    Xt = C + np.einsum("kij,kj->ki", R, lateral)
    Dt = np.einsum("kij,klj->kil", D, R)  # D[k] @ R[k].T
    return Xt, Dt


def build_body(scene: Scene) -> Body:
    """Initial state, intrinsic strains and moduli per half point for a scene."""
    rod, mod, ini = scene.rod, scene.moduli, scene.initial
    M = scene.n_points
    s = np.arange(M) * rod.ds
    if ini.shape == "helix":
        X, D, alpha = helix_frame(s, rod)
        _, Omega, gam0 = strains_of(X, D, rod.ds)
        X, D = tilt(X, D, ini.tilt_curvature)
    else:
        alpha = 0.0
        X = np.zeros((M, 3))
        X[:, 2] = s
        D = np.broadcast_to(np.eye(3), (M, 3, 3)).copy()
        Omega = np.tile([ini.curvature, 0.0, ini.twist], (M - 1, 1))
        gam0 = np.tile([0.0, 0.0, 1.0], (M - 1, 1))
    if ini.azimuth != 0.0:
        R = rot_z(ini.azimuth)
        X = X @ R.T
        D = D @ R.T
    nh = scene.n_hook
    a_f = np.array([mod.a, mod.a, mod.a3])
    a_loaded = np.tile(a_f, (M - 1, 1))
    a_relaxed = a_loaded.copy()
    if nh > 0:
        a_loaded[:nh] = (mod.hook_a_loaded, mod.hook_a_loaded, scene.hook_a3)
        a_relaxed[:nh] = (mod.hook_a_relaxed, mod.hook_a_relaxed, scene.hook_a3)
    b = np.tile([mod.b, mod.b, mod.b3], (M - 1, 1))
    return Body(
        s=s, X0=np.ascontiguousarray(X), D0=np.ascontiguousarray(D),
        Omega=np.ascontiguousarray(Omega), gam0=np.ascontiguousarray(gam0),
        a_loaded=a_loaded, a_relaxed=a_relaxed, b=b, n_hook=nh, alpha=alpha,
    )


def marker_positions(scene: Scene) -> np.ndarray:
    """Initial positions (T, 3) of the passive fluid markers (um); (0, 3) when none."""
    m = scene.markers
    pts = [] if m.positions is None else [list(map(float, p)) for p in m.positions]
    if m.n_phi > 0 and m.n_z > 0:
        zs = np.linspace(m.z_min, m.z_max, m.n_z)
        for z in zs:
            for j in range(m.n_phi):
                ph = 2.0 * np.pi * j / m.n_phi
                pts.append([m.radius * np.cos(ph), m.radius * np.sin(ph), z])
    return np.array(pts, dtype=np.float64).reshape(-1, 3)
