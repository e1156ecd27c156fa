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
    ("ros35pr", 3, 3, 2),    # 5 stages, order 3 either way, embedded W-order 2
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


# (name, lo, hi): log2 of |R - e^z| at z over z / 2 lies in (p + 1 + lo, p + 1 + hi), p the
# Rosenbrock order; ros35pr's R was chosen of order ~4 (the pair's accuracy): 4.9 at z ~ 0.02
@pytest.mark.parametrize("name, lo, hi", [("ros34pw2", -0.1, 0.1), ("ros34pw3", -0.1, 0.1),
                                          ("ros35pr", 0.5, np.inf)])
def test_stability_function_matches_rosw_transformed_step(name, lo, hi):
    """R(z) from (alpha, G, b) equals one step of rosw's transformed form on y' = lambda y:
    (1/(gamma h) - lambda) u_i = lambda (y + sum a_ij u_j) + sum (c_ij / h) u_j,
    y_1 = y + sum m_i u_i; and |R(z) - e^z| falls like z^(p+1), p the Rosenbrock order, or
    faster where R was chosen so."""
    tab = TABLEAUS[name]
    a_t, c_t, m, _, _ = transformed(tab)
    g = tab["gamma"]
    for z in (0.3 + 0.0j, -2.0 + 0.5j, 0.05 + 0.4j, -40.0 + 0.0j):
        u = np.zeros(len(m), dtype=complex)
        for i in range(len(m)):
            rhs = z * (1.0 + a_t[i, :i] @ u[:i]) + c_t[i, :i] @ u[:i]
            u[i] = rhs / (1.0 / g - z)
        assert abs((1.0 + m @ u) - oc.stability(tab, z)) < 1e-12
    p = oc.rosenbrock_order(np.array(tab["b"]), *oc.matrices(tab))
    z = 0.02 * np.exp(0.7j)
    ratio = abs(oc.stability(tab, z) - np.exp(z)) / abs(oc.stability(tab, z / 2) - np.exp(z / 2))
    assert p + 1 + lo < np.log2(ratio) < p + 1 + hi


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


def _prothero_robinson_twin(tab, lam, h, omega, t_end):
    """The same fixed steps in rosw's transformed form (its own coefficients, ``transformed``):
    (I/(gamma h) - J) u_i = f(Y + sum a_ij u_j) + sum (c_ij / h) u_j, Y += sum m_i u_i."""
    a, c, m, _, _ = transformed(tab)
    g = tab["gamma"]
    Y = np.zeros(2)
    for _ in range(int(round(t_end / h))):
        t = Y[1]
        J = np.array([[lam, -lam * omega * np.cos(omega * t) - omega ** 2 * np.sin(omega * t)],
                      [0.0, 0.0]])
        U = np.zeros((len(m), 2))
        for i in range(len(m)):
            Z = Y + a[i, :i] @ U[:i]
            fz = np.array([lam * (Z[0] - np.sin(omega * Z[1])) + omega * np.cos(omega * Z[1]), 1.0])
            U[i] = np.linalg.solve(np.eye(2) / (g * h) - J, fz + (c[i, :i] / h) @ U[:i])
        Y = Y + m @ U
    return abs(Y[0] - np.sin(omega * Y[1]))


@pytest.mark.parametrize("name, order", [("ros34pw2", 3), ("ros34pw3", 4), ("ros35pr", 3)])
def test_prothero_robinson_error(name, order):
    """The Prothero-Robinson error (omega = 9252 1/s, Table I's pair, over 1 ms) equals rosw's
    transformed form's, stiff or not, and converges at the Rosenbrock order where lam = 0."""
    tab = TABLEAUS[name]
    for lam, h in ((-1e5, 3e-5), (0.0, 2e-5), (-1e9, 1e-5)):
        e = oc.prothero_robinson_error(tab, lam, h, 9252.0, 1e-3)
        assert abs(e - _prothero_robinson_twin(tab, lam, h, 9252.0, 1e-3)) <= 1e-9 * e + 1e-15
    e = [oc.prothero_robinson_error(tab, 0.0, h, 9252.0, 1e-3) for h in (5e-6, 2.5e-6, 1.25e-6)]
    assert abs(np.log2(e[1] / e[2]) - order) < 0.15


def test_prothero_robinson_stiff_limit():
    """A mode relaxing within a step and forced by the slow motion (h lam = -3e7): ros34pw2
    (stiffly accurate, R(-inf) = 0) follows it within 1e-5 of ros34pw3's error (R(-inf) =
    -0.630 carries each step's stiff error into the next), which converges only like h^3."""
    pw2, pw3 = TABLEAUS["ros34pw2"], TABLEAUS["ros34pw3"]
    e2 = oc.prothero_robinson_error(pw2, -1e12, 3e-5, 9252.0, 1e-3)
    e3 = [oc.prothero_robinson_error(pw3, -1e12, h, 9252.0, 1e-3) for h in (2e-5, 1e-5)]
    assert e2 < 1e-5 * e3[0]
    assert abs(np.log2(e3[0] / e3[1]) - 3.0) < 0.15


def test_ros35pr_design_claims():
    """What ros35pr (rosw's 5-stage tableau) was designed for, from its coefficients: L-stable
    and A-stable (R(-inf) = 0, |R(iy)| <= 1), stiffly accurate (y_{n+1} is its last stage's
    state plus u_5: m_5 = 1), internal stages bounded (|R_i| <= 2 on both axes); on Table I's
    pair (h Om ~ 0.46) |e^z - R| below 1/15 of ros34pw2's; ros34pw2's estimate scale (the same
    z^3 term of R - Rhat and the same stiff ratio Q); and a Prothero-Robinson error no larger
    than ros34pw2's from lam = 0 to -1e7 1/s (omega = 9252 1/s, h = 3e-5 s, 1 ms)."""
    pw2, t = TABLEAUS["ros34pw2"], TABLEAUS["ros35pr"]
    assert abs(oc.stability_at_infinity(t)) < 1e-12
    ys = np.logspace(-3, 7, 600)
    assert max(abs(oc.stability(t, 1j * y)) for y in ys) <= 1.0 + 1e-9
    assert transformed(t)[2][-1] == pytest.approx(1.0, abs=1e-12)
    for z in list(-ys) + list(1j * ys):
        assert np.max(np.abs(oc.internal_stability(t, z))) <= 2.0
    lam = (-345.0 + 9252.0j) / 9252.0 * 0.46
    assert abs(oc.stability(t, lam) - np.exp(lam)) < abs(oc.stability(pw2, lam) - np.exp(lam)) / 15
    z = 1e-3
    c3 = [abs(oc.stability(x, z) - oc.stability(x, z, embedded=True)) / z ** 3 for x in (t, pw2)]
    assert c3[0] == pytest.approx(c3[1], rel=1e-2)
    assert oc.estimate_stiff_ratio(t) == pytest.approx(oc.estimate_stiff_ratio(pw2), rel=1e-6)
    for lam_s in (0.0, -1e3, -1e4, -1e5, -1e6, -1e7):
        e = [oc.prothero_robinson_error(x, lam_s, 3e-5, 9252.0, 1e-3) for x in (t, pw2)]
        assert e[0] <= 1.001 * e[1], (lam_s, e)
