"""Scene keys that set others (issue 13): the filament's length as arclength, a fixed helix
angle, a fixed initial tilt angle."""

import math

import numpy as np
import pytest

from solver.config import ConfigError, scene_from_dict
from solver.geometry import build_body


def arclength(scene) -> float:
    b = build_body(scene)
    X = b.X0[scene.n_hook:]
    return float(np.linalg.norm(np.diff(X, axis=0), axis=1).sum())


@pytest.mark.parametrize("L", [1.0, 2.5, 4.5, 8.0])
@pytest.mark.parametrize("ramp", [0.5, 2.0, 8.0])
def test_arclength_measure_gives_that_arclength(L, ramp):
    """The discrete filament's polygon length is L up to the rounding of its height to a whole
    number of segments (at most ds/2 of height, times |dX/ds| <= 1.2) and the polygon's
    O(ds^2) shortfall."""
    sc = scene_from_dict({"rod": {"length_measure": "arclength", "filament_length": L,
                                  "ramp": ramp, "ds": 0.03125}})
    h = sc.filament_height
    assert h < L  # the helix climbs less than its arclength
    n_seg = sc.n_points - 1
    exact_h = n_seg * sc.rod.ds
    assert abs(exact_h - h) <= 0.5 * sc.rod.ds + 1e-12
    speed = math.sqrt(1 + (2 * math.pi * 0.14 / 1.49) ** 2)
    assert abs(arclength(sc) - L) <= 0.5 * sc.rod.ds * speed + 2e-3 * L


def test_height_measure_is_the_default_and_unchanged():
    a = scene_from_dict({})
    b = scene_from_dict({"rod": {"length_measure": "height"}})
    assert a.filament_height == b.filament_height == 4.5 and a.n_points == 145


def test_helix_angle_sets_the_pitch():
    sc = scene_from_dict({"rod": {"radius": 0.28, "helix_angle": 30.0}})
    assert sc.rod.pitch == pytest.approx(2 * math.pi * 0.28 / math.tan(math.radians(30.0)))
    assert sc.rod.helix_angle is None  # resolved: the TOML re-runs the same scene
    again = scene_from_dict(sc.to_dict())
    assert again.rod.pitch == sc.rod.pitch
    with pytest.raises(ConfigError, match="either rod.pitch or rod.helix_angle"):
        scene_from_dict({"rod": {"pitch": 1.0, "helix_angle": 30.0}})


def test_tilt_angle_sets_the_curvature_per_height():
    for L in (3.0, 6.0):
        sc = scene_from_dict({"rod": {"filament_length": L}, "initial": {"tilt_angle": 10.0}})
        assert sc.initial.tilt_curvature == pytest.approx(2 * math.radians(10.0) / L)
        X = build_body(sc).X0
        chord = X[-1] - X[0]  # the bent axis' chord leans by theta (helix offsets aside)
        lean = math.degrees(math.atan2(chord[0], chord[2]))
        assert abs(lean - 10.0) < 3.0
    with pytest.raises(ConfigError, match="either initial.tilt_curvature"):
        scene_from_dict({"initial": {"tilt_curvature": 0.1, "tilt_angle": 5.0}})
