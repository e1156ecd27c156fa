"""Regularized Stokeslet, rotlet and potential-dipole sums (paper eqs 14-16).

For an evaluation point x and a source X_j carrying the point force f and the
point torque n that the rod applies to the fluid, with y = x - X_j,
r = |y|, R = sqrt(r^2 + eps^2) and c = 1/(8 pi mu) (docs/model.md, Fluid):

    u += c [ f (r^2 + 2 eps^2)/R^3 + (f.y) y / R^3 ] + c (2 r^2 + 5 eps^2)/(2 R^5) (n x y)
    w += c (2 r^2 + 5 eps^2)/(2 R^5) (f x y)
         + c/(4 R^7) [ (10 eps^4 - 7 eps^2 r^2 - 2 r^4) n + 3 (2 r^2 + 7 eps^2) (n.y) y ]

Units: X, x in um; f in g um/s^2; n in g um^2/s^2; mu in g/(um s);
u in um/s; w in rad/s. The sum includes each source's finite self term.

The kernels work on a structure-of-arrays copy of the sources (a (15, M)
buffer allocated once per run) and loop over all (target, source) pairs
without branches, so that the compiler vectorises the inner loop. Visiting
each unordered pair once halves the arithmetic but its scattered updates do
not vectorise, and measured slower (see `make bench`).
"""

import numpy as np
from numba import njit

# Rows of the structure-of-arrays buffer (15, M) used by the kernels below.
_X, _F, _N, _U, _W = 0, 3, 6, 9, 12


@njit(cache=True, error_model="numpy")
def pack_sources(X, f, n, buf):
    """Copy (M, 3) positions, forces and torques into the rows of buf (15, M)."""
    for k in range(X.shape[0]):
        for d in range(3):
            buf[_X + d, k] = X[k, d]
            buf[_F + d, k] = f[k, d]
            buf[_N + d, k] = n[k, d]


@njit(cache=True, fastmath=True, error_model="numpy")
def _pair_sum_soa(buf, eps, mu):
    """Rows _U, _W of buf <- u, w at every source from every source (self term included).

    A full, branch-free (target, source) loop on contiguous rows: the inner loop
    is six reductions that LLVM vectorises (fastmath for the reassociation,
    error_model="numpy" so that divisions carry no zero check). The self term
    needs no special case: at r = 0 the formulas give c 2/eps f and c 2.5/eps^3 n.
    """
    M = buf.shape[1]
    c = 1.0 / (8.0 * np.pi * mu)
    e2 = eps * eps
    e4 = e2 * e2
    x = buf[_X]
    y = buf[_X + 1]
    z = buf[_X + 2]
    fx = buf[_F]
    fy = buf[_F + 1]
    fz = buf[_F + 2]
    nx = buf[_N]
    ny = buf[_N + 1]
    nz = buf[_N + 2]
    for i in range(M):
        xi = x[i]
        yi = y[i]
        zi = z[i]
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        b0 = 0.0
        b1 = 0.0
        b2 = 0.0
        for j in range(M):
            y0 = xi - x[j]
            y1 = yi - y[j]
            y2 = zi - z[j]
            r2 = y0 * y0 + y1 * y1 + y2 * y2
            iR2 = 1.0 / (r2 + e2)
            iR3 = np.sqrt(iR2) * iR2
            iR5 = iR3 * iR2
            iR7 = iR5 * iR2
            h1 = (r2 + 2.0 * e2) * iR3
            q = 0.5 * (2.0 * r2 + 5.0 * e2) * iR5
            d1 = 0.25 * (10.0 * e4 - 7.0 * e2 * r2 - 2.0 * r2 * r2) * iR7
            d2 = 0.75 * (2.0 * r2 + 7.0 * e2) * iR7
            f0 = fx[j]
            f1 = fy[j]
            f2 = fz[j]
            n0 = nx[j]
            n1 = ny[j]
            n2 = nz[j]
            fyv = (f0 * y0 + f1 * y1 + f2 * y2) * iR3
            nyv = (n0 * y0 + n1 * y1 + n2 * y2) * d2
            a0 += h1 * f0 + fyv * y0 + q * (n1 * y2 - n2 * y1)
            a1 += h1 * f1 + fyv * y1 + q * (n2 * y0 - n0 * y2)
            a2 += h1 * f2 + fyv * y2 + q * (n0 * y1 - n1 * y0)
            b0 += q * (f1 * y2 - f2 * y1) + d1 * n0 + nyv * y0
            b1 += q * (f2 * y0 - f0 * y2) + d1 * n1 + nyv * y1
            b2 += q * (f0 * y1 - f1 * y0) + d1 * n2 + nyv * y2
        buf[_U, i] = c * a0
        buf[_U + 1, i] = c * a1
        buf[_U + 2, i] = c * a2
        buf[_W, i] = c * b0
        buf[_W + 1, i] = c * b1
        buf[_W + 2, i] = c * b2


@njit(cache=True, error_model="numpy")
def pair_sum(X, f, n, eps, mu, u, w, buf):
    """u, w (M, 3) <- velocities and angular velocities at the sources X themselves.

    buf is a (15, M) scratch array (see :func:`soa_buffer`), so nothing is allocated.
    """
    pack_sources(X, f, n, buf)
    _pair_sum_soa(buf, eps, mu)
    for k in range(X.shape[0]):
        for d in range(3):
            u[k, d] = buf[_U + d, k]
            w[k, d] = buf[_W + d, k]


def soa_buffer(M):
    """Scratch (15, M) array for pair_sum / target_sum."""
    return np.empty((15, M))


@njit(cache=True, fastmath=True, error_model="numpy")
def target_sum(xt, buf, eps, mu, u, w, want_w):
    """u (and w if want_w) at targets xt (T, 3) from the sources packed in buf (pack_sources)."""
    T = xt.shape[0]
    M = buf.shape[1]
    c = 1.0 / (8.0 * np.pi * mu)
    e2 = eps * eps
    e4 = e2 * e2
    x = buf[_X]
    y = buf[_X + 1]
    z = buf[_X + 2]
    fx = buf[_F]
    fy = buf[_F + 1]
    fz = buf[_F + 2]
    nx = buf[_N]
    ny = buf[_N + 1]
    nz = buf[_N + 2]
    for t in range(T):
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        b0 = 0.0
        b1 = 0.0
        b2 = 0.0
        for j in range(M):
            y0 = xt[t, 0] - x[j]
            y1 = xt[t, 1] - y[j]
            y2 = xt[t, 2] - z[j]
            r2 = y0 * y0 + y1 * y1 + y2 * y2
            iR2 = 1.0 / (r2 + e2)
            iR3 = np.sqrt(iR2) * iR2
            iR5 = iR3 * iR2
            h1 = (r2 + 2.0 * e2) * iR3
            q = 0.5 * (2.0 * r2 + 5.0 * e2) * iR5
            fyv = (fx[j] * y0 + fy[j] * y1 + fz[j] * y2) * iR3
            a0 += h1 * fx[j] + fyv * y0 + q * (ny[j] * y2 - nz[j] * y1)
            a1 += h1 * fy[j] + fyv * y1 + q * (nz[j] * y0 - nx[j] * y2)
            a2 += h1 * fz[j] + fyv * y2 + q * (nx[j] * y1 - ny[j] * y0)
            if want_w:
                iR7 = iR5 * iR2
                d1 = 0.25 * (10.0 * e4 - 7.0 * e2 * r2 - 2.0 * r2 * r2) * iR7
                nyv = (nx[j] * y0 + ny[j] * y1 + nz[j] * y2) * 0.75 * (2.0 * r2 + 7.0 * e2) * iR7
                b0 += q * (fy[j] * y2 - fz[j] * y1) + d1 * nx[j] + nyv * y0
                b1 += q * (fz[j] * y0 - fx[j] * y2) + d1 * ny[j] + nyv * y1
                b2 += q * (fx[j] * y1 - fy[j] * y0) + d1 * nz[j] + nyv * y2
        u[t, 0] = c * a0
        u[t, 1] = c * a1
        u[t, 2] = c * a2
        if want_w:
            w[t, 0] = c * b0
            w[t, 1] = c * b1
            w[t, 2] = c * b2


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
    pair_sum(X, f, n, float(eps), float(mu), u, w, soa_buffer(X.shape[0]))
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
    buf = soa_buffer(X.shape[0])
    pack_sources(X, f, n, buf)
    target_sum(x, buf, float(eps), float(mu), u, w, bool(angular))
    return (u, w) if angular else u
