"""solver.integrators.order_conditions: bicoloured trees, rosw's tableaus' orders, stability
functions (against rosw's own transformed coefficients), the estimate's stiff ratio."""

import numpy as np
import pytest

from solver.integrators import order_conditions as oc
from solver.integrators.rosw import TABLEAUS, transformed


def test_tree_counts_and_factorials():
    """Bicoloured trees of 1-4 nodes: 1, 2, 5, 13 (A-nodes with one child); f-only 1, 1, 2, 4
    (Butcher's); the tall tree of 4 has 4! = 24, the bushy one 4."""
    assert [len(oc.trees(n)) for n in range(1, 5)] == [1, 2, 5, 13]
    assert [sum(oc.f_only(t) for t in oc.trees(n)) for n in range(1, 5)] == [1, 1, 2, 4]
    leaf = ("f", ())
    tall = ("f", (("f", (("f", (leaf,)),)),))
    bushy = ("f", (leaf, leaf, leaf))
    assert oc.tree_factorial(tall) == 24 and oc.tree_factorial(bushy) == 4
    assert all(oc.nodes(t) == n for n in range(1, 5) for t in oc.trees(n))


@pytest.mark.parametrize("name, w, ros, w_hat", [
    ("ros34pw2", 3, 3, 2),   # order 3 also as a W-method, embedded W-order 2
    ("ros34pw3", 3, 4, 2),   # order 4 with the exact Jacobian, 3 as W; embedded order 2
])
def test_tableau_orders_from_the_conditions(name, w, ros, w_hat):
    """The orders rosw's docstring states, from the order conditions themselves (exactly, not
    by a convergence fit): a wrong digit in a coefficient breaks one of them."""
    tab = TABLEAUS[name]
    a, G = oc.matrices(tab)
    b, bh = np.array(tab["b"]), np.array(tab["bhat"])
    assert oc.w_order(b, a, G) == w
    assert oc.rosenbrock_order(b, a, G) == ros
    assert oc.w_order(bh, a, G) == w_hat
    # the first failing order fails by a visible margin (not rounding)
    assert np.max(np.abs(oc.w_residuals(b, a, G, w + 1))) > 1e-3
    bad = dict(tab, alpha=[list(r) for r in tab["alpha"]])
    bad["alpha"][2][0] += 1e-6
    assert oc.w_order(b, *oc.matrices(bad)) < w


@pytest.mark.parametrize("name", ["ros34pw2", "ros34pw3"])
def test_stability_function_matches_rosw_transformed_step(name):
    """R(z) from (alpha, G, b) equals one step of rosw's transformed form on y' = lambda y:
    (1/(gamma h) - lambda) u_i = lambda (y + sum a_ij u_j) + sum (c_ij / h) u_j,
    y_1 = y + sum m_i u_i; and |R(z) - e^z| falls like z^(p+1), p the Rosenbrock order."""
    tab = TABLEAUS[name]
    a_t, c_t, m, _, _ = transformed(tab)
    g = tab["gamma"]
    for z in (0.3 + 0.0j, -2.0 + 0.5j, 0.05 + 0.4j, -40.0 + 0.0j):
        u = np.zeros(4, dtype=complex)
        for i in range(4):
            rhs = z * (1.0 + a_t[i, :i] @ u[:i]) + c_t[i, :i] @ u[:i]
            u[i] = rhs / (1.0 / g - z)
        assert abs((1.0 + m @ u) - oc.stability(tab, z)) < 1e-12
    p = oc.rosenbrock_order(np.array(tab["b"]), *oc.matrices(tab))
    z = 0.02 * np.exp(0.7j)
    ratio = abs(oc.stability(tab, z) - np.exp(z)) / abs(oc.stability(tab, z / 2) - np.exp(z / 2))
    assert abs(np.log2(ratio) - (p + 1)) < 0.1


def test_stability_at_infinity_and_a_stability():
    """ros34pw2 L-stable (R(-inf) = 0, |R(iy)| <= 1); ros34pw3 A-stable with R(-inf) = -0.630
    (Rang & Angermann 2005); R at z = -1e9 approaches the closed-form limit."""
    pw2, pw3 = TABLEAUS["ros34pw2"], TABLEAUS["ros34pw3"]
    assert abs(oc.stability_at_infinity(pw2)) < 1e-8
    assert abs(oc.stability_at_infinity(pw3) + 0.6304) < 1e-3
    for tab in (pw2, pw3):
        assert abs(oc.stability(tab, -1e9) - oc.stability_at_infinity(tab)) < 1e-6
        ys = np.logspace(-2, 6, 400)
        assert max(abs(oc.stability(tab, 1j * y)) for y in ys) <= 1.0 + 1e-12
    # internal functions: R_i(0) = 1, and their limit is 1 - (alpha B^-1 e)_i
    a, G = oc.matrices(pw2)
    lim = 1.0 - a @ np.linalg.solve(a + G, np.ones(4))
    assert np.allclose(oc.internal_stability(pw2, 0.0), 1.0)
    assert np.allclose(oc.internal_stability(pw2, -1e10), lim, atol=1e-8)


@pytest.mark.parametrize("name", ["ros34pw2", "ros34pw3"])
def test_estimate_stiff_ratio_is_its_two_limits(name):
    """Q = |R - Rhat| at z -> -inf over the z^3 coefficient of |R - Rhat| at z -> 0, each
    measured from the stability functions."""
    tab = TABLEAUS[name]
    stiff = abs(oc.stability(tab, -1e10) - oc.stability(tab, -1e10, embedded=True))
    z = 1e-3
    slow = abs(oc.stability(tab, z) - oc.stability(tab, z, embedded=True)) / z ** 3
    assert oc.estimate_stiff_ratio(tab) == pytest.approx(stiff / slow, rel=1e-2)
