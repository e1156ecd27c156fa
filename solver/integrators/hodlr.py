"""A hierarchical (HODLR) W-matrix for rosw: time.w_matrix = "hodlr" (or "auto").

The matrix. The free degrees of freedom (n = 6 (M - 1), point-major) are halved
recursively down to leaves of at most ``LEAF`` rows (a binary tree, ``tree``). J is
kept as its leaves' diagonal blocks (dense) and, for every inner node with children
1 and 2, its two off-diagonal blocks in low-rank form,

    J_12 ~ Q_12 B_12^T,  J_21 ~ Q_21 B_21^T   (Q: rows x r, orthonormal; B = J_blk^T Q),

compressed once per Jacobian (``compress``) by a randomised range finder (Halko,
Martinsson & Tropp, SIAM Rev. 53 (2011) 217, sec. 4): Y = J_12 Omega with ``SAMPLES``
Gaussian columns, the columns of Y chosen by a pivoted Cholesky factorisation of
Y^T Y (LAPACK dpstrf) until every residual column has norm <= tol, Q their orthonormal
basis, so that Q B^T = P_Q J_12 (P_Q the orthogonal projector). For Gaussian omega,
E |(I - P_Q) J_12 omega|^2 = |(I - P_Q) J_12|_F^2: each block is kept to ~tol in the
Frobenius norm. A block that needs more than SAMPLES - 2 columns is refused, and rosw
keeps the dense LU for that Jacobian.

The tolerance. What the steps see is the spectral radius of W_H^-1 W - I, which grows
like tol / sigma (sigma = 1 / (gamma h), 1/s): measured ~0.04-0.08 tol / sigma on Table I.
So tol = ``SIGMA_TOL`` sigma (time.hodlr_tolerance), set by the step that a compression
first serves (a later factorisation at a smaller sigma compresses the same J again,
finer). Measured on Table I
tilted (rtol 1e-3): at M = 145 tol = 900 1/s at h ~ 3e-5 s keeps the dense LU's 283 steps
and 2 rejections, 3000 1/s ends in 14 rejections and 31 Jacobians (the stiff strains jump
past the step's strain test); at M = 289 (|J| 8x larger) 1000 1/s keeps 1 rejection,
3300 1/s takes 36: the needed tolerance is ~1e-2 sigma, not a fraction of |J|. Where
steps are rejected for their strains all the same (loose tolerances, stiff cases) the
compression's error shows there first, so rosw tightens it 3x after each such rejection,
down to 1e-3 sigma (``HodlrW.tighten``). Each block samples its previous rank + ``MARGIN``
columns (all SAMPLES the first time, or again when those run short).

The inverse. With J_H the compressed J, W_H = sigma I - J_H is inverted exactly
(no recompression) by recursive Woodbury: a node's W is D - U V^T with D = blockdiag
(W_1, W_2), U = blockdiag(Q_12, Q_21) and V = [[0, B_21], [B_12, 0]], so

    W^-1 = D^-1 + Y K Z^T,   Y = D^-1 U,  Z = D^-T V,  K = (I - V^T Y)^-1,

and D^-1 is the children's own such form. Unrolled, W_H^-1 is a sum: the leaves'
inverses plus one term Y K Z^T per node, each acting on the node's own rows, so a
solve is a sum of independent products over 1.4 MB (float32, n = 864), half what the
dense LU's factors take (3 MB): ``apply`` took 0.03 ms against sgetrs' 0.12 ms on a
host with 2 MB of L2 per core, which held it, and 0.036-0.044 ms against 0.081 ms on
one with 1 MB (AMD EPYC, the accuracy report's), which holds neither: the solves
stream from the shared L3, which is one reason why rosw's times vary more with the
host's state than euler's (Table I at rtol 1e-3: 0.37 s in the last report against
0.22 s in a later check, euler 29.2 against 21.9 s). ``factor``
builds it bottom-up for each sigma as Ambikasaran & Darve (J. Sci. Comput. 57 (2013)
477) do: each node applies its inverse to all its ancestors' bases at once,
O(n r^2 log^2 n).

A W-method's order conditions hold for any A in place of J (rosw), so J_H serves with
the order kept (tests/test_implicit.py); tests/test_hodlr.py checks the tree, the
compression, the inverse's exactness and the float32 solve against NumPy.

Units: J and sigma in 1/s; a solve maps the right-hand side's units to those times s.
"""

from __future__ import annotations

import ctypes

import numpy as np
from numba import njit
from numba.extending import get_cython_function_address

# leaf rows: measured at n = 864 (construction + 1140 solves of Table I at rtol 1e-3): 27, 54,
# 108, 216 rows gave 4.6 + 4.4, 3.9 + 3.6, 3.4 + 3.8, 2.7 + 5.4 ms (compression + inverse) and
# solves of 53, 38, 31, 28 us
LEAF = 108
SAMPLES = 80  # Gaussian columns of the range finder (ranks reach ~55 at M = 145, h ~ 5e-5 s)
SIGMA_TOL = 0.01  # compression tolerance / sigma (module docstring)
MARGIN = 12  # a block samples its previous rank + MARGIN columns (all SAMPLES if short)
TIGHTEN, TIGHTEST = 3.0, 1e-3  # a strain-rejected step: sigma_tol / TIGHTEN, down to TIGHTEST

_VP = ctypes.c_void_p


def cython_function(module, name, nargs):
    """scipy.linalg.cython_<module>'s routine name (blas or lapack) as a ctypes function of
    nargs pointer arguments, callable from Numba kernels that take it as an argument."""
    return ctypes.CFUNCTYPE(None, *([_VP] * nargs))(
        get_cython_function_address(f"scipy.linalg.cython_{module}", name))


# BLAS / LAPACK through scipy's Cython tables, every argument a pointer (passed into the
# Numba kernels so that they stay cacheable)
SGEMM = cython_function("blas", "sgemm", 13)   # transa, transb, m, n, k, alpha, a, lda, b, ldb, beta, c, ldc
DGEMM = cython_function("blas", "dgemm", 13)
SGEMV = cython_function("blas", "sgemv", 11)   # trans, m, n, alpha, a, lda, x, incx, beta, y, incy
DSYRK = cython_function("blas", "dsyrk", 10)   # uplo, trans, n, k, alpha, a, lda, beta, c, ldc
DPSTRF = cython_function("lapack", "dpstrf", 9)  # uplo, n, a, lda, piv, rank, tol, work, info
DTRTRI = cython_function("lapack", "dtrtri", 6)  # uplo, diag, n, a, lda, info
SGETRF = cython_function("lapack", "sgetrf", 6)  # m, n, a, lda, ipiv, info
SGETRI = cython_function("lapack", "sgetri", 7)  # n, a, lda, ipiv, work, lwork, info
# indices into blas_table() (the kernels take the tuple, so that they stay cacheable)
F_SGEMM, F_DGEMM, F_SGEMV, F_DSYRK, F_DPSTRF, F_DTRTRI, F_SGETRF, F_SGETRI = range(8)


def blas_table():
    """The function pointers the kernels take, in the order of the F_ indices."""
    return (SGEMM, DGEMM, SGEMV, DSYRK, DPSTRF, DTRTRI, SGETRF, SGETRI)


def scratch(dtype=np.float64):
    """Integer, float (of the BLAS calls' precision) and character scratch for the pointer
    arguments."""
    return (np.zeros(8, dtype=np.int32), np.zeros(4, dtype=dtype), np.zeros(4, dtype=np.uint8))


@njit(cache=True)
def mm(gemm, ta, tb, m, n, k, alpha, A, lda, B, ldb, beta, C, ldc, sc):
    """Row-major C (m x n, row stride ldc) <- alpha op(A) op(B) + beta C, op(A) m x k.

    A, B, C are views whose first element is the matrix's (strides lda, ldb, ldc in
    elements). Column-major, this is C^T = op(B)^T op(A)^T: dgemm with the operands
    swapped."""
    ib, fb, cb = sc
    cb[0] = 84 if tb else 78  # 'T' / 'N'
    cb[1] = 84 if ta else 78
    ib[0] = n
    ib[1] = m
    ib[2] = k
    ib[3] = ldb
    ib[4] = lda
    ib[5] = ldc
    fb[0] = alpha
    fb[1] = beta
    gemm(cb[0:].ctypes, cb[1:].ctypes, ib[0:].ctypes, ib[1:].ctypes, ib[2:].ctypes,
         fb[0:].ctypes, B.ctypes, ib[3:].ctypes, A.ctypes, ib[4:].ctypes, fb[1:].ctypes,
         C.ctypes, ib[5:].ctypes)


@njit(cache=True)
def mv32(gemv, trans, m, n, A, x, beta, y, sc):
    """float32 y <- op(A) x + beta y for A row-major m x n contiguous (op(A) = A or A^T):
    sgemv on A's column-major view A^T (n x m), with the opposite transpose flag."""
    ib, f32, cb = sc
    cb[2] = 78 if trans else 84
    ib[5] = 1
    ib[6] = n
    ib[7] = m
    f32[0] = 1.0
    f32[1] = beta
    gemv(cb[2:].ctypes, ib[6:].ctypes, ib[7:].ctypes, f32[0:].ctypes, A.ctypes, ib[6:].ctypes,
         x.ctypes, ib[5:].ctypes, f32[1:].ctypes, y.ctypes, ib[5:].ctypes)


def tree(n, leaf=LEAF):
    """The halving tree of n rows: (LF, ND). LF (leaves, 2): first row, rows. ND (inner
    nodes in post-order, 11): first row, rows of child 1 and of child 2, then for each
    child its leaves [l0, l1) and inner nodes [p0, p1) (a subtree is contiguous in
    post-order). The root is ND[-1]."""
    leaves, nodes = [], []

    def rec(i0, m):
        if m <= leaf:
            leaves.append((i0, m))
            return len(leaves) - 1, len(leaves), len(nodes), len(nodes)
        h = m // 2
        l0, _, p0, _ = c1 = rec(i0, h)
        c2 = rec(i0 + h, m - h)
        nodes.append((i0, h, m - h) + c1 + c2)
        return l0, c2[1], p0, len(nodes)

    rec(0, n)
    LF = np.array(leaves, dtype=np.int64).reshape(-1, 2)
    ND = np.array(nodes, dtype=np.int64).reshape(-1, 11)
    return LF, ND


def capacities(LF, ND, k=SAMPLES):
    """Sizes of the compression buffer C and the factor buffer H (float64 entries) at
    ranks <= k."""
    m = ND[:, 1] + ND[:, 2]
    c = int(2 * k * m.sum())
    h = int((LF[:, 1] ** 2).sum() + 2 * k * m.sum() + (4 * k * k) * len(ND))
    return c, h


@njit(cache=True)
def _lowrank(fns, J32, r0, c0, rm, cm, Om32, k, tol, C, oA, Y32, Y, A, G, piv, sc, sc32):
    """J[r0:r0+rm, c0:c0+cm] ~ Q B^T into C (float32; Q at oA, rm x r with orthonormal
    columns, then B = J_blk^T Q, cm x r) from the first k columns of Om32; returns r, or -1
    when the range finder ran out of samples (r >= k - 2). The products are float32 (J32,
    Om32: their rounding, ~6e-8 |J|, is far below tol), the Gram matrix and its pivoted
    Cholesky float64 (it squares the range's condition). Y32, Y, A hold rm k (Y 2 k more),
    G k^2 entries."""
    sgemm, syrk, pstrf = fns[F_SGEMM], fns[F_DSYRK], fns[F_DPSTRF]
    trtri, dgemm = fns[F_DTRTRI], fns[F_DGEMM]
    ib, fb, cb = sc
    n = J32.shape[1]
    # Y = J_blk Omega (rm x k)
    mm(sgemm, False, False, rm, k, cm, 1.0, J32[r0:, c0:], n, Om32, Om32.shape[1], 0.0, Y32,
       k, sc32)
    for i in range(rm * k):
        Y[i] = Y32[i]
    # G = Y^T Y (k x k): dsyrk on Y's column-major view Y^T (k x rm), upper triangle
    cb[0] = 85  # 'U'
    cb[1] = 78  # 'N'
    ib[0] = k
    ib[1] = rm
    fb[0] = 1.0
    fb[1] = 0.0
    syrk(cb[0:].ctypes, cb[1:].ctypes, ib[0:].ctypes, ib[1:].ctypes, fb[0:].ctypes, Y.ctypes,
         ib[0:].ctypes, fb[1:].ctypes, G.ctypes, ib[0:].ctypes)
    # P^T G P = U^T U, stopped where every residual column of Y has norm <= tol (dpstrf's
    # pivots are the squared residual norms)
    fb[2] = tol * tol
    pstrf(cb[0:].ctypes, ib[0:].ctypes, G.ctypes, ib[0:].ctypes, piv.ctypes, ib[1:].ctypes,
          fb[2:].ctypes, Y[rm * k:].ctypes, ib[2:].ctypes)  # Y's tail: dpstrf's 2k of work
    r = ib[1]
    if ib[2] < 0 or r >= k - 2:
        return -1
    if r == 0:
        return 0
    # Q = Y_P U^-1 (the chosen columns, piv 1-based, orthonormalised): U^-1 by dtrtri in
    # place, its (column-major) lower triangle cleared, then a dgemm (OpenBLAS's dtrsm is
    # several times slower at these sizes)
    for i in range(rm):
        for j in range(r):
            A[i * r + j] = Y[i * k + piv[j] - 1]
    cb[0] = 85  # 'U'
    cb[1] = 78  # 'N'
    ib[0] = r
    ib[1] = k
    trtri(cb[0:].ctypes, cb[1:].ctypes, ib[0:].ctypes, G.ctypes, ib[1:].ctypes, ib[2:].ctypes)
    if ib[2] != 0:
        return -1
    for j in range(r):
        for i in range(j + 1, r):
            G[i + j * k] = 0.0
    # row-major, G reads as (U^-1)^T with row stride k
    mm(dgemm, False, True, rm, r, r, 1.0, A, r, G, k, 0.0, Y, r, sc)
    for i in range(rm * r):
        C[oA + i] = Y[i]
    # B = J_blk^T Q (cm x r)
    oB = oA + rm * r
    mm(sgemm, True, False, cm, r, rm, 1.0, J32[r0:, c0:], n, C[oA:], r, 0.0, C[oB:], r, sc32)
    return r


@njit(cache=True)
def _block(fns, J32, r0, c0, rm, cm, Om32, kq, tol, C, o, Y32, Y, A, G, piv, sc, sc32):
    """One block with kq samples, again with all of Om32's when kq ran short (-1 if those
    did too)."""
    r = _lowrank(fns, J32, r0, c0, rm, cm, Om32, kq, tol, C, o, Y32, Y, A, G, piv, sc, sc32)
    if r < 0 and kq < Om32.shape[1]:
        r = _lowrank(fns, J32, r0, c0, rm, cm, Om32, Om32.shape[1], tol, C, o, Y32, Y, A, G,
                     piv, sc, sc32)
    return r


@njit(cache=True)
def compress(fns, J32, ND, Om32, tol, C, CO, Y32, Y, A, G, piv, sc, sc32, margin):
    """J's off-diagonal blocks, node by node, into C: CO[q] = (offset of A_12, of A_21, r_12,
    r_21) with B_12 after A_12 and B_21 after A_21. Each block samples its previous rank
    (CO's, from the last compression) + margin columns, all of Om32's when margin < 0 or
    those ran short. Returns the entries used, or -1 when a block needs more than Om32's
    columns."""
    o = 0
    K = Om32.shape[1]
    for q in range(ND.shape[0]):
        i0 = ND[q, 0]
        m1 = ND[q, 1]
        m2 = ND[q, 2]
        for side in range(2):  # J_12 (rows of child 1, columns of child 2), then J_21
            r0, c0, rm, cm = (i0, i0 + m1, m1, m2) if side == 0 else (i0 + m1, i0, m2, m1)
            kq = K if margin < 0 else min(K, CO[q, 2 + side] + margin)
            r = _block(fns, J32, r0, c0, rm, cm, Om32, kq, tol, C, o, Y32, Y, A, G, piv, sc,
                       sc32)
            if r < 0:
                return -1
            CO[q, side] = o
            CO[q, 2 + side] = r
            o += (m1 + m2) * r
    return o


@njit(cache=True)
def _apply_sub(gemm, LF, ND, HO, LO, CO, H, l0, l1, p0, p1, base, X, w, out, T, S, trans, sc):
    """out <- W_sub^-1 X (or W_sub^-T X) for the subtree of leaves [l0, l1) and inner nodes
    [p0, p1) whose first row is base; X, out row-major (rows x w), T, S scratch."""
    for q in range(l0, l1):
        i = LF[q, 0] - base
        m = LF[q, 1]
        mm(gemm, trans, False, m, w, m, 1.0, H[LO[q]:], m, X[i * w:], w, 0.0, out[i * w:], w,
           sc)
    for p in range(p0, p1):
        i1, m1, m2, i2, r12, r21 = _node(ND, CO, p)
        i1 -= base
        i2 -= base
        oY1, oY2, oZ1, oZ2, oK = HO[p, 0], HO[p, 1], HO[p, 2], HO[p, 3], HO[p, 4]
        if not trans:  # out_1 += Y_1 (K (Z_2^T X_2 ; Z_1^T X_1))_12, out_2 += Y_2 (..)_21
            _term(gemm, H, H, X, out, w, w, r12, r21, oK, False, oZ2, i2, m2, oZ1, i1, m1, oY1,
                  i1, m1, oY2, i2, m2, T, S, sc)
        else:  # (Y K Z^T)^T = Z K^T Y^T
            _term(gemm, H, H, X, out, w, w, r12, r21, oK, True, oY1, i1, m1, oY2, i2, m2, oZ2,
                  i2, m2, oZ1, i1, m1, T, S, sc)


@njit(cache=True, inline="always")
def _node(ND, CO, p):
    """Inner node p's first row, its children's rows and first rows, and its two ranks:
    (i1, m1, m2, i2, r12, r21)."""
    return ND[p, 0], ND[p, 1], ND[p, 2], ND[p, 0] + ND[p, 1], CO[p, 2], CO[p, 3]


@njit(cache=True)
def _columns(ND, CO, colL, colP):
    """Ancestor columns, top-down: colP[p] / colL[q] = (A-type, B-type) columns that the
    ancestors of inner node p / leaf q own in their rows (a node's rows under child 1 take its
    A_12 and B_21, under child 2 its A_21 and B_12; nearer ancestors further right)."""
    nn = ND.shape[0]
    colP[nn - 1, 0] = 0
    colP[nn - 1, 1] = 0
    for p in range(nn - 1, -1, -1):  # post-order reversed: parents before children
        r12 = CO[p, 2]
        r21 = CO[p, 3]
        for c0, ra, rb in ((3, r12, r21), (7, r21, r12)):
            ca = colP[p, 0] + ra
            cbb = colP[p, 1] + rb
            if ND[p, c0 + 2] == ND[p, c0 + 3]:  # the child is a leaf
                colL[ND[p, c0], 0] = ca
                colL[ND[p, c0], 1] = cbb
            else:
                colP[ND[p, c0 + 3] - 1, 0] = ca
                colP[ND[p, c0 + 3] - 1, 1] = cbb


@njit(cache=True)
def gather(ND, C, CO, colP, XA0, XB0, LD):
    """Every node's bases in the rows they act on (row-major, row stride LD): XA0 the A-type
    (A_12 under child 1, A_21 under child 2), XB0 the B-type (B_21, B_12), each at its
    node's columns colP[p]."""
    for p in range(ND.shape[0]):
        i1, m1, m2, i2, r12, r21 = _node(ND, CO, p)
        ca = colP[p, 0]
        cbb = colP[p, 1]
        oA12 = CO[p, 0]
        oB12 = oA12 + m1 * r12
        oA21 = CO[p, 1]
        oB21 = oA21 + m2 * r21
        for i in range(m1):
            for j in range(r12):
                XA0[(i1 + i) * LD + ca + j] = C[oA12 + i * r12 + j]
            for j in range(r21):
                XB0[(i1 + i) * LD + cbb + j] = C[oB21 + i * r21 + j]
        for i in range(m2):
            for j in range(r21):
                XA0[(i2 + i) * LD + ca + j] = C[oA21 + i * r21 + j]
            for j in range(r12):
                XB0[(i2 + i) * LD + cbb + j] = C[oB12 + i * r12 + j]


@njit(cache=True)
def _copy_cols(X, LD, i0, m, c0, r, H, o):
    """H[o:] <- X[i0:i0+m, c0:c0+r] (row-major m x r)."""
    for i in range(m):
        for j in range(r):
            H[o + i * r + j] = X[(i0 + i) * LD + c0 + j]


@njit(cache=True)
def _term(gemm, Pb, H, X, out, ld, w, r12, r21, oK, transK, oP1, ia, ma, oP2, ib, mb, oF1, ic,
          mc, oF2, idd, md, T, S, sc):
    """One node's low-rank term on w columns (row stride ld): T = (P_1^T X_a ; P_2^T X_b)
    with the bases P in Pb (r12 then r21 columns), S = op(K) T, out_c += F_1 S_12, out_d +=
    F_2 S_21 with K and F in H. out may be X (T is formed first)."""
    if w == 0:
        return
    r = r12 + r21
    mm(gemm, True, False, r12, w, ma, 1.0, Pb[oP1:], r12, X[ia * ld:], ld, 0.0, T, w, sc)
    mm(gemm, True, False, r21, w, mb, 1.0, Pb[oP2:], r21, X[ib * ld:], ld, 0.0, T[r12 * w:], w,
       sc)
    mm(gemm, transK, False, r, w, r, 1.0, H[oK:], r, T, w, 0.0, S, w, sc)
    mm(gemm, False, False, mc, w, r12, 1.0, H[oF1:], r12, S, w, 1.0, out[ic * ld:], ld, sc)
    mm(gemm, False, False, md, w, r21, 1.0, H[oF2:], r21, S[r12 * w:], w, 1.0, out[idd * ld:],
       ld, sc)


@njit(cache=True)
def _coupling(gemm, getrf, getri, C, H, m1, m2, r12, r21, oB12, oB21, oY1, oY2, oK, T, Kb, Bf,
              ipiv, sc):
    """A node's K = (I - V^T Y)^-1 = [[I, -P], [-Q, I]]^-1 into H[oK:] (row-major r x r),
    P = B_12^T Y_2, Q = B_21^T Y_1, by the Schur complement S = I - P Q (r12 x r12):
    K_11 = S^-1, K_12 = S^-1 P, K_21 = Q K_11, K_22 = I + Q K_12 (one LAPACK inverse of
    size r12). Returns LAPACK's info (0: done)."""
    ib = sc[0]
    r = r12 + r21
    for i in range(r * r):
        H[oK + i] = 0.0
    for i in range(r):
        H[oK + i * r + i] = 1.0
    if r12 == 0 or r21 == 0:
        return 0
    kk = r12 * r21
    mm(gemm, True, False, r12, r21, m2, 1.0, C[oB12:], r12, H[oY2:], r21, 0.0, T, r21, sc)
    mm(gemm, True, False, r21, r12, m1, 1.0, C[oB21:], r21, H[oY1:], r12, 0.0, T[kk:], r12, sc)
    # S column-major (what LAPACK reads): (P Q)^T row-major = Q^T P^T
    mm(gemm, True, True, r12, r12, r21, -1.0, T[kk:], r12, T, r21, 0.0, Kb, r12, sc)
    for i in range(r12):
        Kb[i * r12 + i] += 1.0
    # S^-1 (sgetrf, sgetri: faster here than sgesv, whose triangular solves are slow at
    # these sizes), read back transposed into K_11, then K_12 = S^-1 P
    ib[0] = r12
    ib[1] = Bf.shape[0]
    getrf(ib[0:].ctypes, ib[0:].ctypes, Kb.ctypes, ib[0:].ctypes, ipiv.ctypes, ib[2:].ctypes)
    if ib[2] != 0:
        return ib[2]
    getri(ib[0:].ctypes, Kb.ctypes, ib[0:].ctypes, ipiv.ctypes, Bf.ctypes, ib[1:].ctypes,
          ib[2:].ctypes)
    if ib[2] != 0:
        return ib[2]
    for i in range(r12):
        for j in range(r12):
            H[oK + i * r + j] = Kb[i + j * r12]
    mm(gemm, False, False, r12, r21, r12, 1.0, H[oK:], r, T, r21, 0.0, H[oK + r12:], r, sc)
    # K_21 = Q K_11, K_22 = I + Q K_12
    mm(gemm, False, False, r21, r12, r12, 1.0, T[kk:], r12, H[oK:], r, 0.0, H[oK + r12 * r:], r,
       sc)
    mm(gemm, False, False, r21, r21, r12, 1.0, T[kk:], r12, H[oK + r12:], r, 1.0,
       H[oK + r12 * r + r12:], r, sc)
    return 0


@njit(cache=True)
def factor(fns, J, sigma, LF, ND, C, CO, colL, colP, XA0, XB0, XA, XB, LD, H, HO, LO, T, S,
           Kb, ipiv, sc):
    """W_H^-1 for W_H = sigma I - J_H (J_H: J's leaves and C's blocks) into H, bottom-up
    (Ambikasaran & Darve, J. Sci. Comput. 57 (2013) 477: each node's inverse applied to
    every ancestor's bases at once): XA / XB hold W_q^-1 XA0 / W_q^-T XB0 over each node
    q's rows, for its ancestors' columns. At an inner node, with X^ its children's result,
    W^-1 X = X^ + Y K V^T X^ and W^-T X = X^ + Z K^T U^T X^ (module docstring); its own
    columns are its Y_1, Y_2, Z_1, Z_2. LO[q]: the offset of leaf q's inverse (m x m);
    HO[p]: of Y_1 (m1 x r12), Y_2 (m2 x r21), Z_1 (m1 x r21), Z_2 (m2 x r12), K (r x r).
    Returns the entries of H used, or -1 when a leaf or K is singular."""
    gemm, getrf, getri = fns[F_SGEMM], fns[F_SGETRF], fns[F_SGETRI]
    ib = sc[0]
    o = 0
    for q in range(LF.shape[0]):
        i0 = LF[q, 0]
        m = LF[q, 1]
        # W_l = sigma I - J_l, inverted in place (sgetrf, sgetri: ~25 % faster here than
        # sgesv with I, whose triangular solves are slow at this size); LAPACK reads the
        # row-major W_l as W_l^T, whose inverse read row-major is W_l^-1
        for i in range(m):
            for j in range(m):
                H[o + i * m + j] = -J[i0 + i, i0 + j]
            H[o + i * m + i] += sigma
        ib[0] = m
        ib[1] = Kb.shape[0]
        getrf(ib[0:].ctypes, ib[0:].ctypes, H[o:].ctypes, ib[0:].ctypes, ipiv.ctypes,
              ib[2:].ctypes)
        if ib[2] != 0:
            return -1
        getri(ib[0:].ctypes, H[o:].ctypes, ib[0:].ctypes, ipiv.ctypes, Kb.ctypes, ib[1:].ctypes,
              ib[2:].ctypes)
        if ib[2] != 0:
            return -1
        LO[q] = o
        o += m * m
        ca, cbb = colL[q, 0], colL[q, 1]
        if ca > 0:
            mm(gemm, False, False, m, ca, m, 1.0, H[LO[q]:], m, XA0[i0 * LD:], LD, 0.0,
               XA[i0 * LD:], LD, sc)
        if cbb > 0:
            mm(gemm, True, False, m, cbb, m, 1.0, H[LO[q]:], m, XB0[i0 * LD:], LD, 0.0,
               XB[i0 * LD:], LD, sc)
    for p in range(ND.shape[0]):
        i1, m1, m2, i2, r12, r21 = _node(ND, CO, p)
        r = r12 + r21
        oA12 = CO[p, 0]
        oB12 = oA12 + m1 * r12
        oA21 = CO[p, 1]
        oB21 = oA21 + m2 * r21
        ca, cbb = colP[p, 0], colP[p, 1]
        HO[p, 0] = o
        HO[p, 1] = o + m1 * r12
        HO[p, 2] = HO[p, 1] + m2 * r21
        HO[p, 3] = HO[p, 2] + m1 * r21
        HO[p, 4] = HO[p, 3] + m2 * r12
        # Y_1 = W_1^-1 A_12, Y_2 = W_2^-1 A_21, Z_1 = W_1^-T B_21, Z_2 = W_2^-T B_12: the
        # children's results in this node's own columns
        _copy_cols(XA, LD, i1, m1, ca, r12, H, HO[p, 0])
        _copy_cols(XA, LD, i2, m2, ca, r21, H, HO[p, 1])
        _copy_cols(XB, LD, i1, m1, cbb, r21, H, HO[p, 2])
        _copy_cols(XB, LD, i2, m2, cbb, r12, H, HO[p, 3])
        oK = HO[p, 4]
        if _coupling(gemm, getrf, getri, C, H, m1, m2, r12, r21, oB12, oB21, HO[p, 0], HO[p, 1],
                     oK, T, Kb, S, ipiv, sc) != 0:
            return -1
        o = oK + r * r
        if r == 0:
            continue
        # the ancestors' columns: XA <- X^ + Y K (B_12^T X^_2 ; B_21^T X^_1) and
        # XB <- X^ + Z K^T (A_12^T X^_1 ; A_21^T X^_2)
        _term(gemm, C, H, XA, XA, LD, ca, r12, r21, oK, False, oB12, i2, m2, oB21, i1, m1,
              HO[p, 0], i1, m1, HO[p, 1], i2, m2, T, S, sc)
        _term(gemm, C, H, XB, XB, LD, cbb, r12, r21, oK, True, oA12, i1, m1, oA21, i2, m2,
              HO[p, 3], i2, m2, HO[p, 2], i1, m1, T, S, sc)
    return o


@njit(cache=True)
def apply(gemv, LF, ND, HO, LO, CO, H32, x, y, t, s, sc):
    """float32 y <- W_H^-1 x: the leaves' inverses plus every node's Y K Z^T, each on its own
    rows (a sum: no term waits on another)."""
    for q in range(LF.shape[0]):
        i = LF[q, 0]
        m = LF[q, 1]
        mv32(gemv, False, m, m, H32[LO[q]:], x[i:], 0.0, y[i:], sc)
    for p in range(ND.shape[0]):
        i1, m1, m2, i2, r12, r21 = _node(ND, CO, p)
        r = r12 + r21
        if r == 0:
            continue
        # t = (Z_2^T x_2 ; Z_1^T x_1), s = K t, y_1 += Y_1 s_12, y_2 += Y_2 s_21
        mv32(gemv, True, m2, r12, H32[HO[p, 3]:], x[i2:], 0.0, t, sc)
        mv32(gemv, True, m1, r21, H32[HO[p, 2]:], x[i1:], 0.0, t[r12:], sc)
        mv32(gemv, False, r, r, H32[HO[p, 4]:], t, 0.0, s, sc)
        mv32(gemv, False, m1, r12, H32[HO[p, 0]:], s, 1.0, y[i1:], sc)
        mv32(gemv, False, m2, r21, H32[HO[p, 1]:], s[r12:], 1.0, y[i2:], sc)


def _depth(ND) -> int:
    """The most inner nodes above any leaf (the root counts)."""
    depth = np.zeros(len(ND), dtype=np.int64)  # of each inner node's subtree below it
    for p, row in enumerate(ND):  # post-order: children first
        below = [depth[row[c + 3] - 1] if row[c + 3] > row[c + 2] else 0 for c in (3, 7)]
        depth[p] = 1 + max(below)
    return int(depth[-1]) if len(ND) else 0


class HodlrW:
    """One run's HODLR W-matrix: buffers, the compressed J (``compress``, once per Jacobian)
    and W_H^-1 at one sigma (``factor``); ``parts`` is what the Numba solve (``apply``) takes.

    n: the matrix's size; seed: the range finder's Gaussian samples (fixed, so that runs
    repeat exactly)."""

    def __init__(self, n, leaf=LEAF, k=SAMPLES, sigma_tol=SIGMA_TOL, seed=0):
        self.n, self.k, self.sigma_tol, self.sigma_tol0 = n, k, sigma_tol, sigma_tol
        self.LF, self.ND = tree(n, leaf)
        cC, cH = capacities(self.LF, self.ND, k)
        nn, nl = len(self.ND), len(self.LF)
        self.Om32 = np.random.default_rng(seed).standard_normal((n, k)).astype(np.float32)
        self.J32 = None  # J in float32: J itself when rosw builds it so, else _copy
        self._copy = None
        self.C32 = np.zeros(cC, dtype=np.float32)
        self.CO = np.zeros((nn, 4), dtype=np.int64)
        self.H32 = np.zeros(cH, dtype=np.float32)
        self.HO = np.zeros((nn, 5), dtype=np.int64)
        self.LO = np.zeros(nl, dtype=np.int64)
        self.Y32 = np.zeros(n * k, dtype=np.float32)
        self.Y = np.zeros(n * k + 2 * k)
        self.A = np.zeros(n * k)
        self.G = np.zeros(k * k)
        self.piv = np.zeros(k, dtype=np.int32)
        # the ancestors' columns (``factor``): at most k per inner node above a leaf
        depth = _depth(self.ND)
        self.LD = max(depth, 1) * k
        self.colL = np.zeros((nl, 2), dtype=np.int64)
        self.colP = np.zeros((nn, 2), dtype=np.int64)
        self.XA0, self.XB0, self.XA, self.XB = (np.zeros(n * self.LD, dtype=np.float32)
                                                for _ in range(4))
        self.T = np.zeros(2 * k * max(self.LD, k), dtype=np.float32)
        self.S = np.zeros_like(self.T)
        self.Kb = np.zeros(max(leaf * leaf, 4 * k * k), dtype=np.float32)
        self.ipiv = np.zeros(max(leaf, 2 * k), dtype=np.int32)
        self.sc = scratch(np.float64)
        self.sc32 = scratch(np.float32)
        self.fns = blas_table()
        self.x32 = np.zeros(n, dtype=np.float32)
        self.y32 = np.zeros(n, dtype=np.float32)
        self.t32 = np.zeros(2 * k, dtype=np.float32)
        self.s32 = np.zeros(2 * k, dtype=np.float32)
        self.compressed = self.failed = False
        self.tol = 0.0
        self.sampled = False  # CO holds a compression's ranks (the next one's sample counts)
        self.refused_sigma = 0.0  # the largest sigma at which a compression was refused

    def tighten(self):
        """sigma_tol / TIGHTEN, down to TIGHTEST (or the starting value, if tighter): rosw
        calls it when a step is rejected for its strains with this W-matrix; the next
        ``factor`` then compresses afresh. Measured (the stiff cases at rtol 0.03, 2 ms):
        at 0.01 sigma such rejections took 1.3-8x the dense LU's (b3 x 100: 132 / 267
        against 60 / 56), at 1e-3 sigma as many as the dense LU's."""
        self.sigma_tol = max(self.sigma_tol / TIGHTEN, min(TIGHTEST, self.sigma_tol0))

    def invalidate(self):
        """A new Jacobian: the next ``factor`` compresses it first."""
        self.compressed = self.failed = False

    def compress(self, J, sigma) -> bool:
        """J_H from J (C-ordered n x n, float32 or float64) at tol = sigma_tol sigma (1/s); False when a
        block's rank needs more samples than k (the caller keeps the dense LU for this
        Jacobian; the run then keeps it at every sigma <= this one, ``factor``)."""
        self.tol = self.sigma_tol * sigma
        if J.dtype == np.float32:
            self.J32 = J
        else:
            if self._copy is None:
                self._copy = np.zeros(J.shape, dtype=np.float32)
            self._copy[:] = J
            self.J32 = self._copy
        # each block samples its last rank + MARGIN columns (all k the first time)
        margin = MARGIN if self.sampled else -1
        used = compress(self.fns, self.J32, self.ND, self.Om32, self.tol, self.C32, self.CO,
                        self.Y32, self.Y, self.A, self.G, self.piv, self.sc, self.sc32, margin)
        self.sampled = used >= 0
        self.compressed = used >= 0
        self.failed = not self.compressed
        if self.compressed:
            _columns(self.ND, self.CO, self.colL, self.colP)
            gather(self.ND, self.C32, self.CO, self.colP, self.XA0, self.XB0, self.LD)
        else:
            self.refused_sigma = max(self.refused_sigma, sigma)
        return self.compressed

    def factor(self, J, sigma) -> bool:
        """W_H^-1 at sigma = 1 / (gamma h) (1/s) into H32 (built in float32, the solves'
        precision), compressing J first when its compression is missing or too coarse for
        sigma; False when it does not compress (for this Jacobian, or at a sigma where an
        earlier one did not) or a leaf or a node's K is singular."""
        if self.failed or sigma <= self.refused_sigma:
            return False
        if not self.compressed or self.tol > self.sigma_tol * sigma:
            if not self.compress(J, sigma):
                return False
        used = factor(self.fns, J, float(sigma), self.LF, self.ND, self.C32, self.CO, self.colL,
                      self.colP, self.XA0, self.XB0, self.XA, self.XB, self.LD, self.H32,
                      self.HO, self.LO, self.T, self.S, self.Kb, self.ipiv, self.sc32)
        return used >= 0

    def parts(self):
        """The tuple ``apply`` takes after its gemv: (LF, ND, HO, LO, CO, H32, x32, y32,
        t32, s32, sc)."""
        return (self.fns[F_SGEMV], self.LF, self.ND, self.HO, self.LO, self.CO, self.H32, self.x32,
                self.y32, self.t32, self.s32, self.sc32)

    def solve(self, x, trans=False):
        """W_H^-1 x (W_H^-T x when trans), float32 inside, float64 out (x: n, or n x w)."""
        X = np.ascontiguousarray(np.asarray(x, dtype=np.float32).reshape(self.n, -1))
        w = X.shape[1]
        out = np.zeros_like(X)
        T = np.zeros(4 * self.k * max(w, self.k), dtype=np.float32)
        S = np.zeros_like(T)
        _apply_sub(self.fns[F_SGEMM], self.LF, self.ND, self.HO, self.LO, self.CO, self.H32, 0,
                   len(self.LF), 0, len(self.ND), 0, X.ravel(), w, out.ravel(), T, S, trans,
                   self.sc32)
        return out.reshape(np.shape(x)).astype(np.float64)
