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
