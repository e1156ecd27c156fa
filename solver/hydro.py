"""Regularized Stokeslet, rotlet and potential-dipole sums (paper eqs 14-16).

For an evaluation point x and a source X_j carrying the point force f and the
point torque n that the rod applies to the fluid, with y = x - X_j,
r = |y|, R = sqrt(r^2 + eps^2) and c = 1/(8 pi mu) (physics.md, "Hydrodynamics"):

    u += c [ f (r^2 + 2 eps^2)/R^3 + (f.y) y / R^3 ] + c (2 r^2 + 5 eps^2)/(2 R^5) (n x y)
    w += c (2 r^2 + 5 eps^2)/(2 R^5) (f x y)
         + c/(4 R^7) [ (10 eps^4 - 7 eps^2 r^2 - 2 r^4) n + 3 (2 r^2 + 7 eps^2) (n.y) y ]

Units: X, x in um; f in g um/s^2; n in g um^2/s^2; mu in g/(um s);
u in um/s; w in rad/s. The sum includes each source's finite self term.

The rod kernel visits each unordered pair once: the five radial scalars are
even in y and each term is either even or odd in y, so one evaluation serves
both (i <- j) and (j <- i). That halves the transcendental work (one sqrt and
one division per pair).
"""

import numpy as np
from numba import njit


@njit(cache=True, fastmath=True)
def _pair_sum(X, f, n, eps, mu, u, w):
    """u, w (M, 3) <- velocities and angular velocities at the sources themselves."""
    M = X.shape[0]
    c = 1.0 / (8.0 * np.pi * mu)
    e2 = eps * eps
    e4 = e2 * e2
    s_u = 2.0 * c / eps  # self term of the Stokeslet: c (2 eps^2)/eps^3
    s_w = 2.5 * c / (eps * e2)  # self term of the dipole: c 10 eps^4 / (4 eps^7)
    for i in range(M):
        for d in range(3):
            u[i, d] = s_u * f[i, d]
            w[i, d] = s_w * n[i, d]
    for i in range(M):
        xi0 = X[i, 0]
        xi1 = X[i, 1]
        xi2 = X[i, 2]
        fi0 = f[i, 0]
        fi1 = f[i, 1]
        fi2 = f[i, 2]
        ni0 = n[i, 0]
        ni1 = n[i, 1]
        ni2 = n[i, 2]
        ui0 = 0.0
        ui1 = 0.0
        ui2 = 0.0
        wi0 = 0.0
        wi1 = 0.0
        wi2 = 0.0
        for j in range(i + 1, M):
            y0 = xi0 - X[j, 0]
            y1 = xi1 - X[j, 1]
            y2 = xi2 - X[j, 2]
            r2 = y0 * y0 + y1 * y1 + y2 * y2
            R2 = r2 + e2
            iR2 = 1.0 / R2
            iR3 = np.sqrt(iR2) * iR2
            iR5 = iR3 * iR2
            iR7 = iR5 * iR2
            h1 = c * (r2 + 2.0 * e2) * iR3
            h2 = c * iR3
            q = 0.5 * c * (2.0 * r2 + 5.0 * e2) * iR5
            d1 = 0.25 * c * (10.0 * e4 - 7.0 * e2 * r2 - 2.0 * r2 * r2) * iR7
            d2 = 0.75 * c * (2.0 * r2 + 7.0 * e2) * iR7
            fj0 = f[j, 0]
            fj1 = f[j, 1]
            fj2 = f[j, 2]
            nj0 = n[j, 0]
            nj1 = n[j, 1]
            nj2 = n[j, 2]
            fjy = fj0 * y0 + fj1 * y1 + fj2 * y2
            njy = nj0 * y0 + nj1 * y1 + nj2 * y2
            fiy = fi0 * y0 + fi1 * y1 + fi2 * y2
            niy = ni0 * y0 + ni1 * y1 + ni2 * y2
            # target i, source j (separation +y)
            ui0 += h1 * fj0 + h2 * fjy * y0 + q * (nj1 * y2 - nj2 * y1)
            ui1 += h1 * fj1 + h2 * fjy * y1 + q * (nj2 * y0 - nj0 * y2)
            ui2 += h1 * fj2 + h2 * fjy * y2 + q * (nj0 * y1 - nj1 * y0)
            wi0 += q * (fj1 * y2 - fj2 * y1) + d1 * nj0 + d2 * njy * y0
            wi1 += q * (fj2 * y0 - fj0 * y2) + d1 * nj1 + d2 * njy * y1
            wi2 += q * (fj0 * y1 - fj1 * y0) + d1 * nj2 + d2 * njy * y2
            # target j, source i (separation -y: odd terms change sign)
            u[j, 0] += h1 * fi0 + h2 * fiy * y0 - q * (ni1 * y2 - ni2 * y1)
            u[j, 1] += h1 * fi1 + h2 * fiy * y1 - q * (ni2 * y0 - ni0 * y2)
            u[j, 2] += h1 * fi2 + h2 * fiy * y2 - q * (ni0 * y1 - ni1 * y0)
            w[j, 0] += -q * (fi1 * y2 - fi2 * y1) + d1 * ni0 + d2 * niy * y0
            w[j, 1] += -q * (fi2 * y0 - fi0 * y2) + d1 * ni1 + d2 * niy * y1
            w[j, 2] += -q * (fi0 * y1 - fi1 * y0) + d1 * ni2 + d2 * niy * y2
        u[i, 0] += ui0
        u[i, 1] += ui1
        u[i, 2] += ui2
        w[i, 0] += wi0
        w[i, 1] += wi1
        w[i, 2] += wi2


@njit(cache=True, fastmath=True)
def _target_sum(x, X, f, n, eps, mu, u, w, want_w):
    """u (and w if want_w) at targets x (T, 3) from sources X (M, 3)."""
    T = x.shape[0]
    M = X.shape[0]
    c = 1.0 / (8.0 * np.pi * mu)
    e2 = eps * eps
    e4 = e2 * e2
    for t in range(T):
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        b0 = 0.0
        b1 = 0.0
        b2 = 0.0
        for j in range(M):
            y0 = x[t, 0] - X[j, 0]
            y1 = x[t, 1] - X[j, 1]
            y2 = x[t, 2] - X[j, 2]
            r2 = y0 * y0 + y1 * y1 + y2 * y2
            R2 = r2 + e2
            iR2 = 1.0 / R2
            iR3 = np.sqrt(iR2) * iR2
            iR5 = iR3 * iR2
            h1 = c * (r2 + 2.0 * e2) * iR3
            h2 = c * iR3
            q = 0.5 * c * (2.0 * r2 + 5.0 * e2) * iR5
            fy = f[j, 0] * y0 + f[j, 1] * y1 + f[j, 2] * y2
            a0 += h1 * f[j, 0] + h2 * fy * y0 + q * (n[j, 1] * y2 - n[j, 2] * y1)
            a1 += h1 * f[j, 1] + h2 * fy * y1 + q * (n[j, 2] * y0 - n[j, 0] * y2)
            a2 += h1 * f[j, 2] + h2 * fy * y2 + q * (n[j, 0] * y1 - n[j, 1] * y0)
            if want_w:
                iR7 = iR5 * iR2
                d1 = 0.25 * c * (10.0 * e4 - 7.0 * e2 * r2 - 2.0 * r2 * r2) * iR7
                d2 = 0.75 * c * (2.0 * r2 + 7.0 * e2) * iR7
                ny = n[j, 0] * y0 + n[j, 1] * y1 + n[j, 2] * y2
                b0 += q * (f[j, 1] * y2 - f[j, 2] * y1) + d1 * n[j, 0] + d2 * ny * y0
                b1 += q * (f[j, 2] * y0 - f[j, 0] * y2) + d1 * n[j, 1] + d2 * ny * y1
                b2 += q * (f[j, 0] * y1 - f[j, 1] * y0) + d1 * n[j, 2] + d2 * ny * y2
        u[t, 0] = a0
        u[t, 1] = a1
        u[t, 2] = a2
        if want_w:
            w[t, 0] = b0
            w[t, 1] = b1
            w[t, 2] = b2


def _as_points(name, a):
    a = np.ascontiguousarray(a, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} must have shape (M, 3), got {a.shape}")
    return a


def velocities(X, f, n, eps, mu):
    """Velocities u (um/s) and angular velocities w (rad/s) at the sources X.

    X, f, n: (M, 3) float64 arrays of positions (um), point forces (g um/s^2)
    and point torques (g um^2/s^2) applied to the fluid; eps (um), mu (g/(um s)).
    Returns (u, w), each (M, 3).
    """
    X = _as_points("X", X)
    f = _as_points("f", f)
    n = _as_points("n", n)
    if not (f.shape == n.shape == X.shape):
        raise ValueError("X, f and n must have the same shape")
    u = np.empty_like(X)
    w = np.empty_like(X)
    _pair_sum(X, f, n, float(eps), float(mu), u, w)
    return u, w


def velocities_at(x, X, f, n, eps, mu, angular=False):
    """Fluid velocity (and, with angular=True, angular velocity) at targets x (T, 3).

    The same regularized sum as :func:`velocities`, for points that are not
    sources (passive fluid markers). Returns u, or (u, w) with angular=True.
    """
    x = _as_points("x", x)
    X = _as_points("X", X)
    f = _as_points("f", f)
    n = _as_points("n", n)
    u = np.empty_like(x)
    w = np.empty_like(x)
    _target_sum(x, X, f, n, float(eps), float(mu), u, w, bool(angular))
    return (u, w) if angular else u
