"""The HODLR W-matrix of rosw (solver.integrators.hodlr): the tree, the randomised
compression, the exact factored inverse and its float32 solve, against dense NumPy twins.

A synthetic J (n = 300, leaves of <= 40 rows): a stiff negative diagonal plus smooth,
non-symmetric couplings (a Gaussian kernel and a rank-2 antisymmetric part), so that the
off-diagonal blocks are numerically low rank, as the mobility's far field is.
"""

from __future__ import annotations

import numpy as np
import pytest

from solver.integrators import hodlr as hd

N, LEAF, K = 300, 40, 48
SIGMA_TOL = 1e-4  # tol = 0.1 at sigma = 1e3: ~1e-4 of the couplings' scale


def synthetic_j(n=N, seed=1):
    rng = np.random.default_rng(seed)
    x = np.sort(rng.uniform(0.0, 10.0, n))
    d = x[:, None] - x[None, :]
    smooth = np.exp(-(d / 2.0) ** 2) + 0.3 * np.sin(d) * np.exp(-np.abs(d) / 5.0)
    return -np.diag(rng.uniform(50.0, 500.0, n)) - 20.0 * smooth


def dense_jh(h):
    """J_H from a HodlrW's leaves (J's own) and compressed blocks, as a dense matrix."""
    J = h.J32.astype(np.float64)
    out = np.zeros_like(J)
    for i0, m in h.LF:
        out[i0:i0 + m, i0:i0 + m] = J[i0:i0 + m, i0:i0 + m]
    C = h.C32.astype(np.float64)
    for q, row in enumerate(h.ND):
        i0, m1, m2 = row[:3]
        o12, o21, r12, r21 = h.CO[q]
        A12 = C[o12:o12 + m1 * r12].reshape(m1, r12)
        B12 = C[o12 + m1 * r12:o12 + (m1 + m2) * r12].reshape(m2, r12)
        A21 = C[o21:o21 + m2 * r21].reshape(m2, r21)
        B21 = C[o21 + m2 * r21:o21 + (m1 + m2) * r21].reshape(m1, r21)
        out[i0:i0 + m1, i0 + m1:i0 + m1 + m2] = A12 @ B12.T
        out[i0 + m1:i0 + m1 + m2, i0:i0 + m1] = A21 @ B21.T
    return out


@pytest.fixture(scope="module")
def compressed():
    J = synthetic_j()
    h = hd.HodlrW(N, leaf=LEAF, k=K, sigma_tol=SIGMA_TOL)
    assert h.compress(J, 1e3)
    return J, h


@pytest.mark.parametrize("n, leaf", [(1, 4), (40, 40), (41, 40), (300, 40), (864, 108),
                                     (1000, 54)])
def test_tree_covers_rows_in_post_order(n, leaf):
    """Leaves tile [0, n) in order with <= leaf rows; every inner node's children are its
    two halves, listed before it, and its stored leaf / inner-node ranges are exactly its
    children's subtrees."""
    LF, ND = hd.tree(n, leaf)
    assert LF[0, 0] == 0 and LF[-1, 0] + LF[-1, 1] == n
    assert np.all(LF[1:, 0] == LF[:-1, 0] + LF[:-1, 1]) and LF[:, 1].max() <= leaf
    assert len(ND) == len(LF) - 1
    for p, row in enumerate(ND):
        i0, m1, m2 = row[:3]
        assert m1 == (m1 + m2) // 2
        for c0, (a, m) in ((3, (i0, m1)), (7, (i0 + m1, m2))):
            l0, l1, p0, p1 = row[c0:c0 + 4]
            assert LF[l0, 0] == a and LF[l1 - 1, 0] + LF[l1 - 1, 1] == a + m
            assert p1 <= p  # children first (post-order)
            for c in range(p0, p1):
                assert a <= ND[c, 0] and ND[c, 0] + ND[c, 1] + ND[c, 2] <= a + m


def test_compression_error_and_orthonormal_bases(compressed):
    """Each off-diagonal block equals Q B^T with Q^T Q = I (float32) and B = J_blk^T Q; its
    error is below tol in the Frobenius norm (every sampled residual column is; here
    0.005-0.3 tol) but not far below it (the ranks stop near tol), and the ranks are far
    below the blocks' sizes."""
    J, h = compressed
    assert h.compress(J, 1e3)
    E = J - dense_jh(h)
    C = h.C32.astype(np.float64)
    errs = []
    for q, row in enumerate(h.ND):
        i0, m1, m2 = row[:3]
        a, b = slice(i0, i0 + m1), slice(i0 + m1, i0 + m1 + m2)
        errs += [np.linalg.norm(E[a, b]), np.linalg.norm(E[b, a])]
        o12, _, r12, _ = h.CO[q]
        Q = C[o12:o12 + m1 * r12].reshape(m1, r12)
        B = C[o12 + m1 * r12:o12 + (m1 + m2) * r12].reshape(m2, r12)
        assert np.abs(Q.T @ Q - np.eye(r12)).max() < 1e-5
        assert np.allclose(B, J[a, b].T @ Q, rtol=0, atol=1e-5 * np.abs(B).max())
        assert 0 < r12 < min(m1, m2) // 4
    assert 0.02 * h.tol < max(errs) < h.tol, (max(errs), h.tol)
    for i0, m in h.LF:  # the leaves are J's own
        assert np.abs(E[i0:i0 + m, i0:i0 + m]).max() < 1e-5 * np.abs(J).max()


@pytest.mark.parametrize("sigma", [1e1, 1e3, 1e5])
def test_factor_is_the_exact_inverse_of_w_h(compressed, sigma):
    """The recursive Woodbury form is W_H^-1 itself, not an approximation of it: with
    W_H = sigma I - J_H, H W_H = I to float32 round-off at every sigma, and the solve
    with the transpose is W_H^-T."""
    J, h = compressed
    assert h.factor(J, sigma)  # compresses J again where sigma asks for a finer tolerance
    W = sigma * np.eye(N) - dense_jh(h)
    H = h.solve(np.eye(N))
    assert np.abs(H @ W - np.eye(N)).max() < 2e-4
    x = np.random.default_rng(2).standard_normal(N)
    ref = np.linalg.solve(W.T, x)
    assert np.linalg.norm(h.solve(x, trans=True) - ref) < 2e-5 * np.linalg.norm(ref)


def test_float32_apply_matches_the_factored_solve(compressed):
    """``apply`` (the per-step solve: a BLAS gemv per leaf and per node term) gives the same
    W_H^-1 x as the general solve, and it approximates the exact W's solve to about the
    spectral radius of W_H^-1 W - I."""
    J, h = compressed
    sigma = 1e3
    assert h.factor(J, sigma)
    x = np.random.default_rng(3).standard_normal(N).astype(np.float32)
    y = np.zeros(N, dtype=np.float32)
    gemv, LF, ND, HO, LO, CO, H32, _, _, t32, s32, sc = h.parts()
    hd.apply(gemv, LF, ND, HO, LO, CO, H32, x, y, t32, s32, sc)
    ref = h.solve(x.astype(np.float64))
    assert np.linalg.norm(y - ref) < 1e-5 * np.linalg.norm(ref)
    W = sigma * np.eye(N) - J
    rho = np.abs(np.linalg.eigvals(h.solve(np.eye(N)) @ W - np.eye(N))).max()
    exact = np.linalg.solve(W, x)
    assert rho < 1e-3
    assert np.linalg.norm(y - exact) < 10 * rho * np.linalg.norm(exact)


def test_tolerance_follows_sigma_and_recompresses():
    """The compression's tolerance is sigma_tol sigma: a factorisation at a large sigma (a
    short step) uses a coarse one; one at a smaller sigma with the same J compresses it
    again, finer (higher ranks); a larger sigma keeps it; a new Jacobian (invalidate)
    always compresses afresh."""
    J = synthetic_j()
    h = hd.HodlrW(N, leaf=LEAF, k=K, sigma_tol=SIGMA_TOL)
    assert h.factor(J, 1e5)
    assert h.tol == pytest.approx(SIGMA_TOL * 1e5)
    coarse = h.CO[:, 2:].sum()
    assert h.factor(J, 1e2)
    assert h.tol == pytest.approx(SIGMA_TOL * 1e2) and h.CO[:, 2:].sum() > coarse
    assert h.factor(J, 1e3)  # coarser would do: this compression is kept
    assert h.tol == pytest.approx(SIGMA_TOL * 1e2)
    h.invalidate()
    assert not h.compressed and h.factor(J, 1e3) and h.tol == pytest.approx(SIGMA_TOL * 1e3)


def test_incompressible_blocks_are_refused():
    """Off-diagonal blocks of full rank (a random matrix) need more samples than k: the
    compression says so and factor refuses, so that rosw keeps the dense LU for that
    Jacobian (``_State.factor``), and for later ones at that sigma or below."""
    J = np.random.default_rng(4).standard_normal((N, N)) - 30.0 * np.eye(N)
    h = hd.HodlrW(N, leaf=LEAF, k=K, sigma_tol=SIGMA_TOL)
    assert not h.compress(J, 1e3)
    assert not h.factor(J, 1e3) and h.failed
    h.invalidate()  # a new Jacobian, but not at a sigma above the refused one
    assert not h.factor(J, 1e2) and not h.compressed


def test_tighten_divides_the_tolerance_down_to_a_floor():
    """After a strain-rejected step rosw tightens the compression (``tighten``: sigma_tol /
    TIGHTEN, not below TIGHTEST or the starting value); the next factorisation at the same
    sigma compresses again at the new tolerance."""
    J = synthetic_j()
    h = hd.HodlrW(N, leaf=LEAF, k=K, sigma_tol=1e-2)
    assert h.factor(J, 1e3) and h.tol == pytest.approx(10.0)
    h.tighten()
    assert h.sigma_tol == pytest.approx(1e-2 / hd.TIGHTEN)
    assert h.factor(J, 1e3) and h.tol == pytest.approx(1e3 * 1e-2 / hd.TIGHTEN)
    for _ in range(10):
        h.tighten()
    assert h.sigma_tol == pytest.approx(hd.TIGHTEST)
    low = hd.HodlrW(N, leaf=LEAF, k=K, sigma_tol=1e-4)  # a user's tighter start stays
    low.tighten()
    assert low.sigma_tol == pytest.approx(1e-4)
