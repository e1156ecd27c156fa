"""Benchmarks and identities of the coupled rod-fluid model (issue 2, tests 4-9)."""

import numpy as np
import pytest

from solver.config import load_scene
from solver.hydro import velocities, velocities_at
from solver.observables import screw_parameters
from solver.rotations import rot_z
from solver.run import Problem, simulate

from .scenes import make_scene

KAPPA, TAU = 1.8461, 3.1270


@pytest.mark.parametrize("twist,hand", [(-TAU, -1), (TAU, 1)])
def test_olson_relaxation_to_helix(twist, hand):
    """Test 4: a free straight rod with intrinsic (kappa, tau) relaxes to the helix
    of radius kappa/(kappa^2+tau^2) and pitch 2 pi |tau|/(kappa^2+tau^2)."""
    scene = load_scene("sweeps/scenes/relax.toml",
                       ["time.t_end=0.005", f"initial.twist={twist}"])
    r = simulate(scene)
    assert r.status == "ok"
    radius, pitch, handed = screw_parameters(r.X[-1], r.D[-1], trim=3)
    k2 = KAPPA**2 + TAU**2
    assert radius == pytest.approx(KAPPA / k2, rel=0.03)
    assert pitch == pytest.approx(2 * np.pi * TAU / k2, rel=0.03)
    assert handed == hand
    E = r.obs["elastic_energy"]
    assert E[-1] < 1e-4 * E[0]
    assert np.all(np.diff(E) <= 1e-12 * E[0])


@pytest.mark.parametrize("case", ["free", "tethered", "hook"])
def test_energy_never_increases_with_motor_off(case):
    """Tests 5 and 9: from a deformed (tilted) start, with the motor off, E decays monotonically,
    also next to the tethered motor point."""
    kw = {"initial": {"tilt_curvature": 0.3}, "time": {"t_end": 2e-3, "output_interval": 2e-5}}
    if case == "free":
        kw["motor"] = {"enabled": False}
    else:
        kw["motor"] = {"frequency": 0.0}
    if case == "hook":
        kw["rod"] = {"hook_length": 0.1875}
    r = simulate(make_scene(**kw))
    assert r.status == "ok"
    E = r.obs["elastic_energy"]
    assert E[0] > 0
    assert np.all(np.diff(E) <= 1e-12 * E[0])
    assert E[-1] < 0.5 * E[0]


def test_rotation_about_z_rotates_the_trajectory():
    """Test 6a: rotating the initial state (and the motor phase) about z rotates the run."""
    phi = 0.7
    base = {"initial": {"tilt_curvature": 0.2}, "time": {"t_end": 5e-4}}
    a = simulate(make_scene(**base))
    base["initial"]["azimuth"] = phi
    b = simulate(make_scene(**base))
    R = rot_z(phi)
    assert np.abs(b.obs["tip"] - a.obs["tip"] @ R.T).max() < 1e-9
    assert np.allclose(a.obs["axis_angle"], b.obs["axis_angle"], atol=1e-7)


def test_mirror_maps_left_at_omega_onto_right_at_minus_omega():
    """Test 6b: x -> -x maps a left-handed run at omega onto a right-handed run at -omega.
    The mirror image of the left helix is the right helix turned by pi about z."""
    base = {"initial": {"tilt_curvature": 0.2}, "time": {"t_end": 5e-4}}
    left = simulate(make_scene(**base, motor={"frequency": 300.0}))
    right = simulate(make_scene(rod={"handedness": "right"}, motor={"frequency": -300.0},
                                initial={"tilt_curvature": 0.2, "azimuth": np.pi},
                                time={"t_end": 5e-4}))
    P = np.diag([-1.0, 1.0, 1.0])
    assert np.abs(right.obs["tip"] - left.obs["tip"] @ P).max() < 1e-9
    assert np.abs(left.obs["tip"][-1] - left.obs["tip"][0]).max() > 1e-3  # it did move


def _spun_up(omega):
    scene = make_scene(motor={"frequency": omega}, time={"t_end": 2e-3})
    p = Problem(scene)
    from solver.integrators import REGISTRY, Stats

    t, status = REGISTRY["euler"].advance(p, 0.0, 2e-3, Stats())
    assert status == 0
    p.evaluate(2e-3)
    return scene, p


@pytest.mark.parametrize("omega", [300.0, -300.0])
def test_sense_of_rotation(omega):
    """Test 8: omega > 0 (CCW) pushes fluid to +z and compresses the rod at the motor;
    omega < 0 does the opposite."""
    scene, p = _spun_up(omega)
    sign = np.sign(omega)
    fpt, Fh, Dh = p.ws[5], p.ws[3], p.ws[0]
    assert sign * fpt[1:, 2].sum() > 0  # total force on the fluid along +z for CCW
    above = np.array([[0.0, 0.0, p.X[-1, 2] + 1.0], [0.0, 0.0, p.X[-1, 2] + 2.0]])
    u = velocities_at(above, p.X, fpt, p.ws[6], scene.eps, scene.fluid.mu)
    assert np.all(sign * u[:, 2] > 0)
    axial = Fh[0] @ Dh[0, 2]  # axial section force next to the motor
    assert sign * axial < 0  # compression for CCW, tension for CW


def test_motor_point_load_not_applied_to_fluid():
    """Test 9: the tether absorbs the motor point's force and torque."""
    scene, p = _spun_up(300.0)
    fpt, npt = p.ws[5].copy(), p.ws[6].copy()
    assert np.all(fpt[0] == 0) and np.all(npt[0] == 0)
    # the free points move with the flow of the other points' loads only
    u_ref, w_ref = velocities(p.X[1:], fpt[1:], npt[1:], scene.eps, scene.fluid.mu)
    assert np.allclose(p.u[1:], u_ref, rtol=1e-12, atol=1e-12 * np.abs(u_ref).max())
    assert np.allclose(p.w[1:], w_ref, rtol=1e-12, atol=1e-12 * np.abs(w_ref).max())
    assert np.allclose(p.w[0], [0, 0, 2 * np.pi * 300.0])
    assert np.all(p.u[0] == 0)


def test_divergence_is_labelled_and_outputs_stay_finite():
    """Euler far above its stability limit: status diverged, time and reason, no NaN kept."""
    r = simulate(make_scene(time={"dt": 2e-6, "t_end": 2e-3, "output_interval": 1e-4}))
    assert r.status == "diverged"
    assert "t =" in r.reason
    assert 0 < r.t_stop < 2e-3
    for v in r.obs.values():
        assert np.all(np.isfinite(v))
    assert r.time[-1] <= r.t_stop


def test_markers_are_advected_by_the_rod_flow():
    """Markers move with the regularized flow of the rod's loads: one Euler step moves them
    by dt * u(Y) with u from velocities_at; a scene without markers computes none."""
    dt = 1e-7
    scene = make_scene(markers={"positions": [[0.5, 0.0, 1.0], [0.0, -0.6, 2.5]]},
                       time={"t_end": 2 * dt, "output_interval": dt, "dt": dt},
                       initial={"tilt_curvature": 0.2})
    p = Problem(scene)
    Y0 = p.Y.copy()
    p.evaluate(0.0)
    u0 = velocities_at(Y0, p.X, p.ws[5], p.ws[6], scene.eps, scene.fluid.mu)
    r = simulate(scene)
    assert r.markers.shape == (3, 2, 3)
    assert np.allclose((r.markers[1] - r.markers[0]) / dt, u0, rtol=1e-9)
    assert np.abs(u0).max() > 0
    assert simulate(make_scene(time={"t_end": 2e-4})).markers is None
