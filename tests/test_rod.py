"""Discrete rod: geometry, intrinsic strains, stress-free start, energy gradient (issue 2)."""

import numpy as np
import pytest

from solver.config import scene_from_dict
from solver.geometry import build_body, helix_frame
from solver.rotations import rodrigues
from solver.run import Problem

from .scenes import make_scene


def test_table1_curvature_and_twist_of_constant_radius_helix():
    """Table I: r0 = 0.14, pitch 1.49 give curvature 1.8461 and twist 3.1270 per arc length."""
    scene = scene_from_dict({"rod": {"ramp": 1e6}, "initial": {"tilt_curvature": 0.0}})
    b = build_body(scene)
    mid = slice(40, 100)
    stretch = b.gam0[mid, 2]  # |dX/ds| of the discrete helix, ~1.16
    kappa = np.hypot(b.Omega[mid, 0], b.Omega[mid, 1]) / stretch
    tau = b.Omega[mid, 2] / stretch
    assert np.allclose(kappa, 1.8461, rtol=2e-3)
    assert np.allclose(tau, -3.1270, rtol=2e-3)  # left-handed: Omega_3 < 0
    assert np.allclose(stretch, np.sqrt(1 + (0.14 * 2 * np.pi / 1.49) ** 2), rtol=1e-3)


@pytest.mark.parametrize("hand,sign", [("left", -1), ("right", 1)])
def test_handedness_sets_sign_of_twist(hand, sign):
    b = build_body(scene_from_dict({"rod": {"handedness": hand}}))
    assert np.all(np.sign(b.Omega[60:, 2]) == sign)


@pytest.mark.parametrize("hook", [0.0, 0.09375])
def test_triads_orthonormal_and_continuous(hook):
    scene = scene_from_dict({"rod": {"hook_length": hook}, "initial": {"tilt_curvature": 0.1}})
    b = build_body(scene)
    G = np.einsum("kij,klj->kil", b.D0, b.D0)
    assert np.abs(G - np.eye(3)).max() < 1e-14
    assert np.allclose(np.linalg.det(b.D0), 1.0)
    # neighbouring triads differ by a small rotation: the frame is continuous. The
    # Frenet normal turns fastest where the radius starts to grow (about 2 |alpha| per
    # um of s, 0.26 rad per segment here); nowhere near a flip (pi).
    A = np.einsum("kji,kjl->kil", b.D0[1:], b.D0[:-1])
    angles = np.arccos(np.clip((np.trace(A, axis1=1, axis2=2) - 1) / 2, -1, 1))
    assert angles.max() < 0.45
    # D3 is the tangent direction of the discrete curve
    t = np.diff(b.X0, axis=0)
    t /= np.linalg.norm(t, axis=1)[:, None]
    assert np.einsum("kd,kd->k", t, b.D0[1:, 2]).min() > 0.97


def test_hook_is_straight_and_softer():
    scene = scene_from_dict({"rod": {"hook_length": 0.09375}})
    b = build_body(scene)
    assert b.n_hook == 3
    assert np.allclose(b.X0[:4, :2], 0.0)
    assert np.allclose(b.a_loaded[:3, 0], 11e-4) and np.allclose(b.a_relaxed[:3, 0], 2e-4)
    assert np.allclose(b.a_loaded[:3, 2], 0.05)
    assert np.allclose(b.a_loaded[3:, :2], 0.05)
    assert np.allclose(b.Omega[:2], 0.0, atol=1e-12)


@pytest.mark.parametrize("hook", [0.0, 0.1875])
@pytest.mark.parametrize("tethered", [True, False])
def test_initial_state_is_stress_free_and_stays_put(hook, tethered):
    """Test 3: zero elastic force/torque at the start; with the motor off nothing moves."""
    scene = make_scene(rod={"hook_length": hook}, motor={"enabled": tethered, "frequency": 0.0},
                       time={"t_end": 2e-4, "output_interval": 1e-4})
    p = Problem(scene)
    u, w = p.evaluate(0.0)
    fpt, npt = p.ws[5], p.ws[6]
    assert np.abs(fpt).max() < 1e-12 and np.abs(npt).max() < 1e-12
    assert np.abs(u).max() < 1e-9 and np.abs(w).max() < 1e-9
    from solver.run import simulate

    r = simulate(scene)
    assert r.status == "ok"
    assert np.allclose(r.obs["tip"], r.obs["tip"][0], atol=1e-12)
    assert np.abs(r.obs["elastic_energy"]).max() < 1e-20


def test_point_force_is_minus_energy_gradient():
    """f_k ds = -dE/dX_k exactly (central finite differences of the discrete energy)."""
    scene = make_scene(initial={"tilt_curvature": 0.3}, motor={"enabled": False})
    p = Problem(scene)
    rng = np.random.default_rng(0)
    p.X += 0.005 * rng.normal(size=p.X.shape)
    p.evaluate(0.0)
    f = p.ws[5].copy()
    X0 = p.X.copy()
    h = 1e-6
    for k in (0, 7, 24, p.X.shape[0] - 1):
        for d in range(3):
            p.X[k, d] = X0[k, d] + h
            Ep = p.energy()
            p.X[k, d] = X0[k, d] - h
            Em = p.energy()
            p.X[k, d] = X0[k, d]
            assert -(Ep - Em) / (2 * h) == pytest.approx(f[k, d], rel=1e-6, abs=1e-9)


def _torque_gradient_mismatch(ds):
    scene = make_scene(rod={"ds": ds}, initial={"tilt_curvature": 0.3}, motor={"enabled": False})
    p = Problem(scene)
    M = p.X.shape[0]
    R = np.empty((3, 3))
    for k in range(M):  # a smooth bend-twist deformation of the triads
        rodrigues(0.3 * np.sin(k * ds), 0.2 * np.cos(2 * k * ds), 0.13 * k * ds, R)
        p.D[k] = p.D[k] @ R.T
    p.evaluate(0.0)
    n = p.ws[6].copy()
    D0 = p.D.copy()
    h = 1e-6
    worst = 0.0
    for k in range(1, M - 1):
        g = np.zeros(3)
        for d in range(3):
            e = np.zeros(3)
            e[d] = h
            rodrigues(*e, R)
            p.D[k] = D0[k] @ R.T
            Ep = p.energy()
            rodrigues(*(-e), R)
            p.D[k] = D0[k] @ R.T
            Em = p.energy()
            p.D[k] = D0[k]
            g[d] = (Ep - Em) / (2 * h)
        worst = max(worst, np.linalg.norm(n[k] + g))
    return worst / np.linalg.norm(n[1:-1], axis=1).max()


def test_point_torque_approaches_energy_gradient():
    """Olson's torque (docs/model.md, Rod) is the rotational gradient of E up to O(ds)."""
    coarse, fine = _torque_gradient_mismatch(0.125), _torque_gradient_mismatch(0.0625)
    assert coarse < 0.1
    assert fine < 0.6 * coarse


def test_helix_frame_hook_limit():
    """On the hook D1 equals the filament's principal normal at the hook's end."""
    from solver.config import Rod

    rod = Rod(hook_length=0.25)
    s = np.array([0.0, 0.25, 0.25 + 1e-7])
    X, D, alpha = helix_frame(s, rod)
    assert alpha < 0
    assert np.allclose(D[0], D[1])
    assert np.allclose(D[1], D[2], atol=1e-5)


def test_tilt_matches_its_pointwise_definition():
    """The vectorised tilt against its definition, point by point (docs/model.md, Tilt):
    X -> C(z) + R_y(cz) (x, y, 0), rows of D -> R_y(cz) D_i."""
    from solver.config import Rod
    from solver.geometry import tilt
    from solver.rotations import rot_y

    s = np.arange(40) * 0.125
    X, D, _ = helix_frame(s, Rod(hook_length=0.25))
    c = 0.3
    Xt, Dt = tilt(X, D, c)
    for k in range(s.size):
        z = X[k, 2]
        R = rot_y(c * z)
        C = np.array([(1.0 - np.cos(c * z)) / c, 0.0, np.sin(c * z) / c])
        assert np.allclose(Xt[k], C + R @ np.array([X[k, 0], X[k, 1], 0.0]), atol=1e-14)
        assert np.allclose(Dt[k], D[k] @ R.T, atol=1e-14)


def test_helix_frame_is_the_frenet_frame():
    """D3 is the unit tangent and D1 the principal normal of the analytic curve (central
    differences of helix_frame's own points at step 1e-4 um, error O(1e-8))."""
    from solver.config import Rod

    rod = Rod(hook_length=0.25)
    s = np.linspace(0.3, 4.0, 25)
    d = 1e-4
    X, D, _ = helix_frame(s, rod)
    Xm, _, _ = helix_frame(s - d, rod)
    Xp, _, _ = helix_frame(s + d, rod)
    x1 = (Xp - Xm) / (2 * d)
    x2 = (Xp - 2 * X + Xm) / d**2
    t = x1 / np.linalg.norm(x1, axis=1)[:, None]
    n = x2 - (x2 * t).sum(axis=1)[:, None] * t
    n /= np.linalg.norm(n, axis=1)[:, None]
    assert np.abs(D[:, 2] - t).max() < 1e-7
    assert np.abs(D[:, 0] - n).max() < 1e-5
    assert np.abs(D[:, 1] - np.cross(t, n)).max() < 1e-5
