"""Regularized Stokeslet/rotlet/dipole kernels (issue 2, tests 1-2)."""

import numpy as np
import pytest

from solver.config import scene_from_dict
from solver.geometry import build_body
from solver.hydro import velocities, velocities_at

MU = 1e-6


def numpy_twin(x, X, f, n, eps, mu):
    """Pure-NumPy transcription of the formulas of docs/model.md, Fluid (u, w at targets x)."""
    y = x[:, None, :] - X[None, :, :]
    r2 = np.sum(y * y, axis=2)
    R2 = r2 + eps**2
    R = np.sqrt(R2)
    c = 1.0 / (8 * np.pi * mu)
    fy = np.einsum("tjd,jd->tj", y, f)
    ny = np.einsum("tjd,jd->tj", y, n)
    q = c * (2 * r2 + 5 * eps**2) / (2 * R**5)
    u = c * (
        np.einsum("tj,jd->td", (r2 + 2 * eps**2) / R**3, f)
        + np.einsum("tj,tjd->td", fy / R**3, y)
    ) + np.einsum("tj,tjd->td", q, np.cross(n[None, :, :], y))
    w = np.einsum("tj,tjd->td", q, np.cross(f[None, :, :], y)) + (1 / (32 * np.pi * mu)) * (
        np.einsum("tj,jd->td", (10 * eps**4 - 7 * eps**2 * r2 - 2 * r2**2) / R**7, n)
        + np.einsum("tj,tjd->td", 3 * (2 * r2 + 7 * eps**2) * ny / R**7, y)
    )
    return u, w


@pytest.fixture
def sources():
    rng = np.random.default_rng(1)
    M = 23
    X = rng.normal(size=(M, 3))
    f = rng.normal(size=(M, 3))
    n = rng.normal(size=(M, 3))
    return X, f, n


@pytest.mark.parametrize("eps", [0.05, 0.3, 1.0])
def test_kernels_match_numpy_twin(sources, eps):
    X, f, n = sources
    u, w = velocities(X, f, n, eps, MU)
    u2, w2 = numpy_twin(X, X, f, n, eps, MU)
    scale_u, scale_w = np.abs(u2).max(), np.abs(w2).max()
    assert np.abs(u - u2).max() < 1e-12 * scale_u
    assert np.abs(w - w2).max() < 1e-12 * scale_w
    x = np.random.default_rng(2).normal(size=(7, 3))
    ut, wt = velocities_at(x, X, f, n, eps, MU, angular=True)
    u3, w3 = numpy_twin(x, X, f, n, eps, MU)
    assert np.abs(ut - u3).max() < 1e-12 * np.abs(u3).max()
    assert np.abs(wt - w3).max() < 1e-12 * np.abs(w3).max()
    assert np.allclose(velocities_at(x, X, f, n, eps, MU), ut, rtol=0, atol=0)


@pytest.mark.parametrize("eps", [0.1, 0.5])
def test_angular_velocity_is_half_curl(sources, eps):
    """w = curl(u)/2 (paper eq 16), central differences in the target point."""
    X, f, n = sources
    targets = np.random.default_rng(3).normal(size=(9, 3)) * 1.5
    h = 1e-5
    curl = np.zeros_like(targets)
    grads = np.zeros((targets.shape[0], 3, 3))  # d u_i / d x_j
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        up = velocities_at(targets + e, X, f, n, eps, MU)
        um = velocities_at(targets - e, X, f, n, eps, MU)
        grads[:, :, j] = (up - um) / (2 * h)
    curl[:, 0] = grads[:, 2, 1] - grads[:, 1, 2]
    curl[:, 1] = grads[:, 0, 2] - grads[:, 2, 0]
    curl[:, 2] = grads[:, 1, 0] - grads[:, 0, 1]
    _, w = velocities_at(targets, X, f, n, eps, MU, angular=True)
    rel = np.linalg.norm(w - 0.5 * curl, axis=1) / np.linalg.norm(w, axis=1)
    assert rel.max() < 1e-6
    # the velocity field is divergence free (eq 13)
    div = np.trace(grads, axis1=1, axis2=2)
    assert np.abs(div).max() < 1e-6 * np.abs(grads).max()


def mobility(X, eps, mu):
    """Assembled 6M x 6M matrix mapping (f, n) to (u, w), column by column."""
    M = X.shape[0]
    A = np.empty((6 * M, 6 * M))
    for col in range(6 * M):
        g = np.zeros(6 * M)
        g[col] = 1.0
        f = g[: 3 * M].reshape(M, 3)
        n = g[3 * M :].reshape(M, 3)
        u, w = velocities(X, f, n, eps, mu)
        A[:, col] = np.concatenate([u.ravel(), w.ravel()])
    return A


def test_mobility_symmetric_positive_definite_table1():
    scene = scene_from_dict({"initial": {"tilt_curvature": 0.0}})
    X = build_body(scene).X0
    A = mobility(X, scene.eps, scene.fluid.mu)
    # compare in units where both blocks are O(1): scale rows/cols by the self terms
    d = np.sqrt(np.abs(np.diag(A)))
    B = A / np.outer(d, d)
    assert np.abs(B - B.T).max() < 1e-12
    lam = np.linalg.eigvalsh(0.5 * (B + B.T))
    assert lam.min() > 0.0


def test_self_term_is_finite_and_isotropic():
    X = np.zeros((1, 3))
    f = np.array([[1.0, 2.0, 3.0]])
    n = np.array([[0.5, -1.0, 2.0]])
    eps = 0.2
    u, w = velocities(X, f, n, eps, MU)
    c = 1 / (8 * np.pi * MU)
    assert np.allclose(u, c * 2 / eps * f, rtol=1e-13)
    assert np.allclose(w, c * 2.5 / eps**3 * n, rtol=1e-13)


def test_bad_shapes_are_rejected():
    with pytest.raises(ValueError):
        velocities(np.zeros((3, 2)), np.zeros((3, 2)), np.zeros((3, 2)), 0.1, MU)


def test_far_field_is_the_singular_stokeslet():
    """At r >> eps a regularized Stokeslet is f/(8 pi mu r) (I + y y^T / r^2)."""
    eps = 0.01
    f = np.array([[0.3, -0.2, 1.0]])
    X = np.zeros((1, 3))
    x = np.array([[2.0, 1.0, -1.5], [0.0, 0.0, 3.0]])
    u = velocities_at(x, X, f, np.zeros((1, 3)), eps, MU)
    for t in range(2):
        r = np.linalg.norm(x[t])
        G = (np.eye(3) + np.outer(x[t], x[t]) / r**2) / (8 * np.pi * MU * r)
        assert np.linalg.norm(u[t] - G @ f[0]) < 1e-4 * np.linalg.norm(G @ f[0])
