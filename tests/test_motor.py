"""Motor schedule: continuous angle, switch times, hook state (issue 2, test 7)."""

import numpy as np
import pytest

from solver.motor import MotorSchedule
from solver.run import Problem, simulate

from .scenes import make_scene


def test_angle_is_continuous_across_a_switch():
    sch = MotorSchedule([
        {"start": 0.0, "frequency": -570.0, "hook": "loaded"},
        {"start": 0.06, "frequency": 570.0, "hook": "relaxed"},
        {"start": 0.09, "frequency": 570.0, "hook": "loaded"},
    ])
    for ts in (0.06, 0.09):
        assert sch.angle(ts - 1e-12) == pytest.approx(sch.angle(ts), abs=1e-8)
    assert sch.angle(0.06) == pytest.approx(-2 * np.pi * 570 * 0.06)
    assert sch.angle(0.07) == pytest.approx(-2 * np.pi * 570 * 0.06 + 2 * np.pi * 570 * 0.01)
    assert sch.hook_state(0.05) == "loaded"
    assert sch.hook_state(0.06) == "relaxed"
    assert sch.hook_state(0.1) == "loaded"
    assert sch.switch_times(0.0, 0.1) == [0.06, 0.09]
    D0 = np.eye(3)
    assert np.allclose(sch.triad(0.06 - 1e-12, D0), sch.triad(0.06, D0), atol=1e-8)


def test_motor_turns_ccw_for_positive_frequency():
    sch = MotorSchedule([{"start": 0.0, "frequency": 100.0, "hook": "loaded"}])
    D = sch.triad(1e-3, np.eye(3))  # a tenth of a turn
    th = 2 * np.pi * 0.1
    assert np.allclose(D[0], [np.cos(th), np.sin(th), 0.0])
    assert np.allclose(D[2], [0, 0, 1])


def test_one_entry_schedule_equals_constant_motor():
    a = simulate(make_scene(motor={"frequency": 400.0}))
    b = simulate(make_scene(motor={"schedule": [{"start": 0.0, "frequency": 400.0}]}))
    c = simulate(make_scene(motor={"schedule": [[0.0, 400.0, "loaded"], [5e-4, 400.0, "loaded"]]}))
    assert np.array_equal(a.obs["tip"], b.obs["tip"])
    assert np.allclose(a.obs["tip"], c.obs["tip"], rtol=0, atol=1e-12)


def test_switch_keeps_motor_triad_continuous_in_a_run():
    """A CW -> CCW switch mid-run: the tethered triad is continuous and follows the schedule."""
    scene = make_scene(
        rod={"hook_length": 0.1875},
        motor={"schedule": [[0.0, -300.0, "loaded"], [4.5e-4, 300.0, "relaxed"]]},
        time={"t_end": 8e-4, "output_interval": 1e-4},
        output={"full": True},
    )
    r = simulate(scene)
    assert r.status == "ok"
    p = Problem(scene)
    for t, D in zip(r.time, r.D[:, 0]):
        assert np.allclose(D, p.schedule.triad(t, p.Dm0), atol=1e-12)
    # the hook state switched: the relaxed hook is softer than the loaded one
    p.sync(5e-4)
    assert p.hook_state == "relaxed"
    assert p.mat[3][0, 0] == pytest.approx(2e-4)
