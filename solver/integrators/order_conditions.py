"""Order conditions, stability functions and the Prothero-Robinson error of Rosenbrock-W
tableaus of any stage count (rosw's TABLEAUS).

A W-method (Hairer & Wanner, Solving ODEs II, IV.7) with stage increments k_i,

    k_i = h f(y_n + sum_{j<i} alpha_ij k_j) + h A sum_{j<=i} G_ij k_j,   G_ii = gamma,
    y_{n+1} = y_n + sum_i b_i k_i,

has order p for every matrix A when, for each bicoloured rooted tree t of at most p nodes,
b . Phi(t) equals 1/t! (t of f-nodes only) or 0 (t with an A-node). f-nodes take any
number of children, each through alpha; A-nodes exactly one, through G (diagonal
included):

    Phi(f-node; children c_1..c_m) = prod_l (alpha Phi(c_l)),   Phi(A-node; c) = G Phi(c).

With A = J (a Rosenbrock method) the A-nodes merge with the f-nodes of one child, so the
Rosenbrock condition of an f-tree sums its colourings (``rosenbrock_residuals``). Trees of
1-4 nodes: 1, 2, 5, 13 bicoloured, 1, 1, 2, 4 f-only.

On y' = lambda y (A = J = lambda, z = h lambda) a step multiplies y by the stability function
R(z) = 1 + z b^T (I - z B)^-1 e, B = alpha + G; the stage arguments by the internal
functions R_i(z) = 1 + z alpha_i^T (I - z B)^-1 e (``internal_stability``). rosw uses this
module to check its tableaus (tests/test_order_conditions.py) and to measure candidates.

A lead measured with it (issue 11; not a tableau of rosw). At a tip error of 1e-3 L Table I's
error is the lightly damped pair -345 +- 9252i 1/s at h ~ 5e-5 s (z ~ 0.46i), where
ros34pw2's |e^z - R| is 1.1e-3. A stiffly accurate 4-stage W-method of order 3 has a
unique R for each gamma; at gamma = 0.225 (A-stable from 0.2236) it is 2.8e-5 there (39x
less). Designs at gamma = 0.225 (W-order 3, stiffly accurate, order-4 residuals
minimised) halved the steps of rtol 1e-3 (133-144 against 283) at 1.8-4.5e-4 L at t_end.
But they did not run faster: 17-25 Jacobians against 11. Two causes:
- stage 4's |R_4(-inf)| (8.6 unless bounded; ros34pw2 1.9) pushes stage states past the
  strain bounds;
- Q (``estimate_stiff_ratio``) is 147 for every such design at gamma = 0.225, against 12
  for ros34pw2. So an estimate that sees the pair as ros34pw2's does sees stiff modes 12x
  more.
They also let the stiff strains grow. The worst shear/stretch deviation rose to 0.04-0.12
at 1-3 ms, against ros34pw2's 0.006-0.011, and one run diverged at the strain bound. At
gamma = 0.225, abs(R(iy)) damps y = 10-100 only 0.77-0.10 (ros34pw2: 0.28-0.03). So a
small-gamma tableau must first keep the strains physical.

Designs at gamma = 0.28 and 0.3 kept them physical (stage functions bounded by 1.9) and
have a 2.2-3x smaller |e^z - R| on the pair, but erred more than ros34pw2 at equal steps
(rtol 1e-3: 3.0-3.2e-3 L in 140-146 steps against 9.1e-4 L in 283). The Prothero-Robinson
error (``prothero_robinson_error``: omega = 9252 1/s, h = 3e-5 s, 1 ms) shows where: in a
stiff mode that the slow motion forces, as it forces the rod's strains. At lam = -1e5 and
-1e6 1/s (h lam = -3, -30) ros34pw2 errs by 1.8e-4 and 3.4e-5, the designs at gamma =
0.225 / 0.28 / 0.3 by 3.7 / 3.9 / 2.0e-4 and 1.9 / 0.7 / 1.0e-4; at lam = -1e3 all by
0.9-1.25e-4. ros34pw2 meets Rang & Angermann's conditions for index-1 PDAEs, which these
designs were not asked to meet: a design must bound this error too.

ros35pr, designed with this module (rosw's third tableau). With 5 stages a stiffly
accurate method keeps R(-inf) = 0 and has one free moment beyond order 3, m3 = b B^3 e,
so R(z) = P(z) / (1 - gamma z)^5 is fixed by (gamma, m3). A scan of that family for
A-stability, |R(iy)| <= 0.3 at y = 10 and <= 0.1 at y = 30 (ros34pw2's damping) and the
least |e^z - R| at z = 0.46 (-345 + 9252i) / 9252 chose gamma = 0.33, m3 from the
numerator's z^4 coefficient 0.0111 (R then matches e^z to ~z^5): 6.1e-5 against
ros34pw2's 1.07e-3 (4 stages at their best gamma, 0.275: 3.3e-4; 6 stages, 0.235:
1.6e-5). The 20 coefficients (alpha, G below the diagonal) then solved, by SLSQP from
random starts: the 8 W-conditions of order <= 3, c_5 = 1 and m3 as equalities; as
inequalities |R_i(z)| <= 2 at 15 points on both axes and the diagonal, |coefficients| <=
5, and the Prothero-Robinson error (omega = 9252 1/s, h = 3e-5 s, 1 ms) at lam = 0, -1e3,
..., -1e7, -1e12 1/s at most e^tau times ros34pw2's (floored at 1e-7), minimising tau plus
0.3 |Rosenbrock order-4 residuals|^2 + 0.03 |W order-4 residuals|^2 (1 of 6 starts
reached tau = 0, then projected onto the equalities by Newton). The embedded weights
bhat = b - v, v in the null space of the order <= 2 conditions, give ros34pw2's estimate
scale: the same z^3 term v B^2 e and the same Rhat(-inf), hence the same Q. Its order-4
residuals are 0.023 (Rosenbrock) and 0.16 (W) against ros34pw2's 0.069 and 0.30.

Dimensionless throughout (z = h lambda).
"""

from __future__ import annotations

import itertools
import math
from functools import lru_cache

import numpy as np


def _partitions(n, largest=None):
    """Non-increasing tuples of positive integers summing to n."""
    largest = n if largest is None else largest
    if n == 0:
        yield ()
        return
    for k in range(min(n, largest), 0, -1):
        for rest in _partitions(n - k, k):
            yield (k,) + rest


@lru_cache(maxsize=None)
def trees(n: int) -> tuple:
    """The bicoloured rooted trees of n nodes, canonical: ('f', sorted children) or
    ('A', (child,))."""
    if n == 1:
        return (("f", ()),)
    out = {("A", (c,)) for c in trees(n - 1)}
    for part in _partitions(n - 1):
        for combo in itertools.product(*(trees(k) for k in part)):
            out.add(("f", tuple(sorted(combo))))
    return tuple(sorted(out))


def nodes(t) -> int:
    return 1 + sum(nodes(c) for c in t[1])


def f_only(t) -> bool:
    return t[0] == "f" and all(f_only(c) for c in t[1])


def tree_factorial(t) -> int:
    """t! = nodes(t) times the product of the children's factorials."""
    return nodes(t) * math.prod(tree_factorial(c) for c in t[1])


def skeleton(t):
    """The f-tree that A = J makes of t (A-nodes become f-nodes)."""
    return ("f", tuple(sorted(skeleton(c) for c in t[1])))


def matrices(tab):
    """(alpha, G) of a TABLEAUS entry as s x s arrays, s = len(b) (G with gamma on its
    diagonal)."""
    ns = len(tab["b"])
    a = np.zeros((ns, ns))
    G = np.zeros((ns, ns))
    for i in range(ns):
        G[i, i] = tab["gamma"]
        for j in range(i):
            a[i, j] = tab["alpha"][i][j]
            G[i, j] = tab["gamma_ij"][i][j]
    return a, G


def phi(t, a, G) -> np.ndarray:
    """The stage weights of tree t (module docstring)."""
    if t[0] == "A":
        return G @ phi(t[1][0], a, G)
    v = np.ones(a.shape[0])
    for c in t[1]:
        v = v * (a @ phi(c, a, G))
    return v


def w_residuals(b, a, G, order: int) -> np.ndarray:
    """b . Phi(t) - exact(t) over the bicoloured trees of exactly `order` nodes."""
    return np.array([b @ phi(t, a, G) - (1.0 / tree_factorial(t) if f_only(t) else 0.0)
                     for t in trees(order)])


def rosenbrock_residuals(b, a, G, order: int) -> np.ndarray:
    """The conditions with A = J: per f-tree of `order` nodes, the sum of b . Phi over its
    colourings minus 1/t!."""
    groups: dict = {}
    for t in trees(order):
        groups.setdefault(skeleton(t), []).append(t)
    return np.array([sum(b @ phi(t, a, G) for t in ts) - 1.0 / tree_factorial(sk)
                     for sk, ts in sorted(groups.items())])


def _order(residuals, b, a, G, tol, up_to) -> int:
    """The largest p <= up_to for which residuals(b, a, G, q) are all below tol, q <= p."""
    p = 0
    while p < up_to and np.all(np.abs(residuals(b, a, G, p + 1)) < tol):
        p += 1
    return p


def w_order(b, a, G, tol=1e-10, up_to=4) -> int:
    """The largest p <= up_to for which every W-condition of order <= p holds within tol."""
    return _order(w_residuals, b, a, G, tol, up_to)


def rosenbrock_order(b, a, G, tol=1e-10, up_to=4) -> int:
    """As ``w_order`` for A = J."""
    return _order(rosenbrock_residuals, b, a, G, tol, up_to)


def _increments(tab, z):
    """(alpha, k): the stage increments k = z (I - z B)^-1 e of one step on y' = lambda y
    (y_n = 1), from which the step and the stage arguments are weighted sums."""
    a, G = matrices(tab)
    return a, np.linalg.solve(np.eye(a.shape[0]) - z * (a + G), z * np.ones(a.shape[0]))


def stability(tab, z, embedded=False):
    """R(z) of the method (of its embedded weights bhat when embedded), z complex or real."""
    b = np.asarray(tab["bhat" if embedded else "b"], dtype=float)
    return 1.0 + b @ _increments(tab, z)[1]


def stability_at_infinity(tab, embedded=False) -> float:
    """R(-inf) = 1 - b^T B^-1 e (0: L-stable when also A-stable)."""
    a, G = matrices(tab)
    b = np.asarray(tab["bhat" if embedded else "b"], dtype=float)
    return float(1.0 - b @ np.linalg.solve(a + G, np.ones(a.shape[0])))


def internal_stability(tab, z) -> np.ndarray:
    """R_i(z) for the stage arguments: how a mode z is scaled in the states at which the
    stages evaluate f (stiff modes, z -> -inf, amplified beyond ~2 push the rod's stage
    states past the strain bounds: rosw rejects such steps)."""
    a, k = _increments(tab, z)
    return 1.0 + a @ k


def prothero_robinson_error(tab, lam: float, h: float, omega: float, t_end: float) -> float:
    """Global error |y_N - g(t_N)| of N = t_end / h fixed steps (A = J, exact) on the
    Prothero-Robinson problem y' = lam (y - g(t)) + g'(t), g = sin(omega t), y(0) = 0,
    made autonomous with t as a second component (lam, omega in 1/s, h, t_end in s).

    Its solution is g for every lam, so the error measures how a method follows a slow
    motion in a stiff component: a mode that relaxes within a step (h lam << -1) and is
    forced by the slow one, as the rod's strains follow its shape. The non-autonomous
    stage terms come out of the Jacobian's t-column, J = [[lam, g' (-lam) + g''], [0, 0]].
    """
    a, G = matrices(tab)
    b = np.asarray(tab["b"], dtype=float)
    g = tab["gamma"]

    def f(Z):
        y, t = Z
        return np.array([lam * (y - math.sin(omega * t)) + omega * math.cos(omega * t), 1.0])

    Y = np.zeros(2)
    for _ in range(int(round(t_end / h))):
        t = Y[1]
        J = np.array([[lam, -lam * omega * math.cos(omega * t)
                       - omega * omega * math.sin(omega * t)], [0.0, 0.0]])
        W = np.eye(2) - h * g * J
        K = np.zeros((a.shape[0], 2))
        for i in range(a.shape[0]):
            # k_i = h f(Y + sum_j alpha_ij k_j) + h J sum_{j<i} G_ij k_j + h J gamma k_i
            rhs = h * f(Y + a[i, :i] @ K[:i]) + h * J @ (G[i, :i] @ K[:i])
            K[i] = np.linalg.solve(W, rhs)
        Y = Y + b @ K
    return abs(Y[0] - math.sin(omega * Y[1]))


def estimate_stiff_ratio(tab) -> float:
    """Q = |v . B^-1 e| / |v . B^2 e| for v = b - bhat: how much the error estimate sees a
    stiff mode (its limit |R(-inf) - Rhat(-inf)|) per unit of what it sees of a slow one
    (its leading term |v B^2 e| z^3 for a pair with an order-2 embedded method).
    ros34pw2: 12.1."""
    a, G = matrices(tab)
    B = a + G
    e = np.ones(a.shape[0])
    v = np.asarray(tab["b"], dtype=float) - np.asarray(tab["bhat"], dtype=float)
    return float(abs(v @ np.linalg.solve(B, e)) / abs(v @ B @ B @ e))
