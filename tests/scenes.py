"""Shared helpers: small, coarse scenes that keep the suite fast."""

import copy

from solver.config import scene_from_dict

# A short, coarse rod: 49 points (ds = 0.0625 um, L_f = 3 um), stable for euler at dt = 1e-7 s.
COARSE = {
    "rod": {"ds": 0.0625, "filament_length": 3.0},
    "time": {"dt": 1e-7, "t_end": 1e-3, "output_interval": 1e-4},
    "motor": {"frequency": 300.0},
    "initial": {"tilt_curvature": 0.0},
}


def make_scene(**sections):
    """COARSE with sections merged in: make_scene(motor={"frequency": 0.0})."""
    d = copy.deepcopy(COARSE)
    for sec, vals in sections.items():
        d.setdefault(sec, {}).update(vals)
        if sec == "motor" and "schedule" in vals:
            d["motor"].pop("frequency", None)
    return scene_from_dict(d)


def relaxed_state(sc, t0):
    """(X, D) of scene sc advanced by its own tight rkc2 from 0 to t0 (the coarse tilted rod's
    fast transients have decayed by 4e-4 s)."""
    from solver.integrators import REGISTRY, Stats
    from solver.run import Problem

    prob = Problem(sc)
    assert REGISTRY["rkc2"].advance(prob, 0.0, t0, Stats()) == (t0, 0)
    return prob.X.copy(), prob.D.copy()


def check_switch_and_end_times(sc, name):
    """Run sc with integrator ``name``, recording every advance call, and check the stops:
    with a motor switch at 3.337e-4 s and outputs at 5e-4 and 1e-3 s, every advance ends
    on its t1; the switch is a hard stop (no t_hard: a step ends exactly on it); the output
    at 5e-4 may be passed (dense output) but not t_end, which the last step hits exactly.
    Returns the run's result."""
    from solver.integrators import REGISTRY
    from solver.run import simulate

    integ = REGISTRY[name]
    calls = []
    orig = integ.advance

    def spy(prob, t0, t1, stats, t_hard=None):
        t, status = orig(prob, t0, t1, stats, t_hard=t_hard)
        calls.append((t0, t1, t, t_hard, prob.integrator_state.t))
        return t, status

    integ.advance = spy
    try:
        r = simulate(sc)
    finally:
        integ.advance = orig
    assert r.status == "ok"
    assert [c[1] for c in calls] == [3.337e-4, 5e-4, 1e-3]
    assert all(c[2] == c[1] for c in calls)
    assert calls[0][3] is None and calls[0][4] == 3.337e-4
    assert calls[1][3] == 1e-3 and 5e-4 <= calls[1][4] <= 1e-3
    assert calls[2][4] == 1e-3
    return r
