"""Observables on known shapes."""

import numpy as np
import pytest

from solver.config import scene_from_dict
from solver.observables import helical_axis, screw_parameters
from solver.rotations import rot_y, rot_z
from solver.run import simulate


def first_record(**sections):
    scene = scene_from_dict({**sections, "time": {"t_end": 1e-4, "output_interval": 1e-4}})
    r = simulate(scene, stop_time=1e-4)
    return {k: v[0] for k, v in r.obs.items()}, r


def test_untilted_helix_axis_is_z():
    o, _ = first_record(initial={"tilt_curvature": 0.0})
    assert o["axis_angle"] < 0.1
    assert o["axis_curvature"] < 0.01
    assert np.allclose(o["axis_direction"], [0, 0, 1], atol=2e-3)


@pytest.mark.parametrize("c", [0.05, 0.1, 0.2])
def test_tilted_helix_axis_curvature_is_the_tilt(c):
    o, _ = first_record(initial={"tilt_curvature": c})
    assert o["axis_curvature"] == pytest.approx(c, rel=0.1, abs=0.006)
    assert 0 < o["axis_angle"] < 90
    assert abs(o["crank_phase"]) < 0.05  # the tilt bends the axis towards +x


def test_crank_phase_follows_azimuth():
    o, _ = first_record(initial={"tilt_curvature": 0.1, "azimuth": 1.0})
    assert o["crank_phase"] == pytest.approx(1.0, abs=0.05)


def test_axis_angle_above_90_when_filament_points_down():
    """A rod turned upside down (rotated by 150 degrees about y) reads about 150 degrees."""
    scene = scene_from_dict({"initial": {"tilt_curvature": 0.0}})
    from solver.geometry import build_body
    from solver.observables import axis_first_point, axis_window, observe

    b = build_body(scene)
    R = rot_y(np.radians(150.0)) @ rot_z(0.3)
    X = b.X0 @ R.T
    D = b.D0 @ R.T
    w = axis_window(scene.rod.pitch, scene.rod.ds)
    first = axis_first_point(b.M, 0, scene.rod.ds, scene.rod.ramp, scene.rod.radius, w)
    o = observe(X, D, first, w, np.linalg.norm(np.diff(b.X0, axis=0), axis=1), 0.0)
    assert o["axis_angle"] == pytest.approx(150.0, abs=0.2)
    assert o["length_error"] < 1e-12 and o["ortho_error"] < 1e-14


def test_screw_parameters_of_constructed_helix():
    from solver.geometry import build_body

    scene = scene_from_dict({"rod": {"ramp": 1e6}, "initial": {"tilt_curvature": 0.0}})
    b = build_body(scene)
    radius, pitch, hand = screw_parameters(b.X0, b.D0, trim=5)
    assert radius == pytest.approx(0.14, rel=1e-3)
    assert pitch == pytest.approx(1.49, rel=1e-3)
    assert hand == -1


def test_moving_average_of_constant_helix_is_its_axis():
    s = np.arange(200) * 0.03125
    alpha = 2 * np.pi / 1.5
    X = np.stack([0.2 * np.cos(alpha * s), 0.2 * np.sin(alpha * s), s], axis=1)
    A = helical_axis(X, 0, 48)
    assert np.abs(A[:, :2]).max() < 0.2 * abs(1 - 48 * 0.03125 / 1.5) + 1e-3
