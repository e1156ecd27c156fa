"""The state classifier: synthetic signals, settings, and short real runs far from omega_c."""

import numpy as np
import pytest

from pipeline.sweeps.classify import (
    FLAG_MEANINGS,
    FLAG_VALUES,
    Classifier,
    Thresholds,
    classify_series,
    fit_trend,
    static_floor,
)
from solver.config import ConfigError

T = np.arange(0, 0.03, 1e-4)


def noisy(y, seed=0, noise=0.1, wobble=0.2):
    rng = np.random.default_rng(seed)
    return y + rng.normal(0, noise, T.size) + wobble * np.sin(2 * np.pi * 1500 * T)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_synthetic_relaxation_is_twirling_and_stops_early(seed):
    s = classify_series(T, noisy(2 + 8 * np.exp(-T / 0.004), seed))
    assert s["label"] == "twirling"
    assert s["t_decided_s"] < 0.015  # well before the horizon
    assert "twirling at t =" in s["label_reason"]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_synthetic_growth_is_overwhirling(seed):
    s = classify_series(T, noisy(2 + 3 * np.exp(T / 0.005), seed))
    assert s["label"] == "overwhirling"
    assert s["growth_rate"] > 0
    assert s["t_decided_s"] < 0.015


def test_passing_theta_over_decides_at_once():
    y = 5 + 100 * T / 0.03 * 3  # passes 60 degrees at ~5.5 ms, before the transient check
    s = classify_series(T, y)
    assert s["label"] == "overwhirling" and "theta_over = 60" in s["label_reason"]
    assert s["t_decided_s"] == pytest.approx(0.0055, abs=2e-4)


def test_start_beyond_theta_over_must_tilt_further():
    """A run that starts at 65 degrees and relaxes is not overwhirling (theta_over is measured
    from the start when the start is already beyond it); one that jumps past 85 is, at once."""
    relax = classify_series(T, 65 * np.exp(-T / 0.004) + 1)
    assert relax["label"] != "overwhirling"
    jump = classify_series(T, np.where(T < 0.002, 65.0, 90.0))
    assert jump["label"] == "overwhirling" and "passed 85" in jump["label_reason"]


def test_start_past_the_tip_that_settles_there_is_overwhirling():
    """A start at 149 degrees that relaxes to 114 and settles near 143 (the overwhirled state,
    the tip below the motor) is overwhirling; one that falls through 90 degrees towards the
    floor is not (rule 4e needs the whole window above 90 and no significant fall)."""
    # 149 -> 114 degrees in 6 ms, then back up towards 143 (time constant 2 ms), beating
    settle = np.where(T < 0.006, 149 - 35 * np.sin(np.pi * T / 0.012),
                      143 - 29 * np.exp(-(T - 0.006) / 0.002)) + np.sin(2 * np.pi * 300 * T)
    s = classify_series(T, noisy(settle))
    assert s["label"] == "overwhirling" and "tip below the motor" in s["label_reason"]
    fall = classify_series(T, noisy(2 + 147 * np.exp(-T / 0.006)))
    assert fall["label"] != "overwhirling"
    slow = classify_series(T, noisy(149 - 1500 * T))  # 149 -> 104 degrees, falling steadily
    assert slow["label"] != "overwhirling"


def test_flat_noise_is_undecided_with_leaning_recorded():
    s = classify_series(T, noisy(3 + 0 * T, noise=0.3))
    assert s["label"] == "undecided"
    assert "leaning" in s["label_reason"] and s["leaning"] in (-1, 0, 1)


def test_decaying_beat_around_the_floor_is_twirling_growing_beat_is_not():
    beat = 2.5 + 2 * np.exp(-T / 0.005) * np.cos(2 * np.pi * T / 0.012)
    assert classify_series(T, noisy(beat, noise=0.03, wobble=0.05))["label"] == "twirling"
    grow = 2.5 + 0.5 * np.exp(T / 0.01) * np.cos(2 * np.pi * T / 0.012)
    assert classify_series(T, noisy(grow))["label"] != "twirling"


def test_settled_signal_is_twirling():
    s = classify_series(T, 1.7 + 1e-3 * np.sin(2 * np.pi * 300 * T))
    assert s["label"] == "twirling" and "settled" in s["label_reason"]


def test_trend_fit_recovers_rate_with_interval():
    t = np.linspace(0, 0.005, 60)
    y = 1.0 + 2.0 * np.exp(400 * t) + np.random.default_rng(3).normal(0, 0.02, t.size)
    tr = fit_trend(t, y, 0.99)
    assert tr.sigma_lo <= 400 <= tr.sigma_hi
    assert tr.sigma == pytest.approx(400, rel=0.15)
    assert tr.confidence > 0.999


def test_divergence_is_labelled_from_status():
    c = Classifier(t_max=0.01)
    c.callback(1e-4, {"axis_angle": 5.0, "crank_phase": 0.0})
    s = c.summary("diverged", "non-finite velocity at t = 1e-4 s")
    assert s["label"] == "diverged" and "non-finite" in s["label_reason"]


def test_label_codes_have_a_missing_code():
    assert FLAG_VALUES.tolist() == [-1, 0, 1, 2, 3, 4]
    assert FLAG_MEANINGS.split()[0] == "missing"


@pytest.mark.parametrize(
    "bad,msg",
    [
        ({"theta_over": -1}, "classify.theta_over: must be positive"),
        ({"bogus": 1}, "classify.bogus: unknown key"),
        ({"persist": 1.5}, "classify.persist: must be a positive integer"),
        ({"twirl_band": 80.0}, "classify.twirl_band: must be below theta_over"),
        ({"confidence": 1.5}, "classify.confidence"),
    ],
)
def test_thresholds_validation(bad, msg):
    with pytest.raises(ConfigError, match=msg):
        Thresholds.from_dict(bad)


# ---- short real runs on the coarse rod (omega_c ~ 2200 Hz at a = 0.05) ------------------


@pytest.mark.parametrize("freq,label", [(300.0, "twirling"), (4000.0, "overwhirling")])
def test_real_runs_far_from_omega_c(freq, label):
    from solver.config import load_scene
    from solver.run import simulate

    scene = load_scene("sweeps/scenes/coarse.toml", [f"motor.frequency={freq}", "time.t_end=0.03"])
    floor = static_floor(scene)
    assert 0.5 < floor < 4.0  # the coarse helix's axis is ~2 degrees off z when untilted
    clf = Classifier(Thresholds(), t_max=scene.time.t_end, floor=floor)
    res = simulate(scene, callback=clf.callback)
    s = clf.summary(res.status, res.reason)
    assert s["label"] == label, s["label_reason"]
    assert res.stop_reason and res.t_stop < 0.6 * scene.time.t_end  # stopped early, and why
    assert res.stop_reason == s["label_reason"]
