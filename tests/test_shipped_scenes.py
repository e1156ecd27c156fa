"""Every shipped scene through `whirl hopf` as given (issue 29 item 6): it converges, or it
ends with exit code 2 and one line saying why.

Coarse: twice the scene's ds, at most 0.0625 um (a coarser one stays as it is), with eps
held at the scene's own (the regularisation, and so the physics, unchanged; doubling
eps_over_ds * ds instead makes eps 0.31 um > the helix radius 0.14 um), a hook rounded to
a whole number of the new segments. A scheduled motor
is analysed at its first entry (`--at 0`, the default). Scenes that cannot have a Hopf
point in reach of the search in the motor frequency say so: relax.toml has no motor;
coarse.toml's and table1.toml's (a = 0.05) rightmost complex pair at 1500 Hz gets more
stable as the frequency rises, so the search turns down and meets 0 Hz (table1's pair
crosses near 10.4 kHz at this resolution, from --guess 2500: not the start's concern).
"""

import json
from pathlib import Path

import pytest

from pipeline.cli.main import main
from solver.config import load_scene

ROOT = Path(__file__).resolve().parent.parent
SCENES = sorted((ROOT / "sweeps" / "scenes").glob("*.toml"))
# scenes without a Hopf point in motor.frequency: what their one line must say
NO_HOPF = {"relax": "no motor frequency to vary", "coarse": "no crossing on the side of 1500",
           "table1": "no crossing on the side of 1500"}
# omega_HB of the whirling scene at its own resolution (solver/bifurcation/hopf.py's doc,
# 1478.24 Hz); twice the ds with eps held moves it by well under 1 %
WHIRLING_HB = 1478.24


def coarse_sets(path: Path) -> list[str]:
    sc = load_scene(path, [])
    ds = max(sc.rod.ds, min(2.0 * sc.rod.ds, 0.0625))
    sets = ["--set", f"rod.ds={ds!r}", "--set", f"fluid.eps={sc.eps!r}"]
    if sc.rod.hook_length > 0.0:
        sets += ["--set", f"rod.hook_length={max(1, round(sc.rod.hook_length / ds)) * ds!r}"]
    return sets


def test_every_scene_is_listed():
    names = {p.stem for p in SCENES}
    assert {"whirling", "table1", "vibrio", "vibrio_fig6", "relax", "coarse"} <= names


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_hopf_from_the_shipped_scene(path, capsys):
    code = main(["hopf", str(path), *coarse_sets(path), "--json"])
    out, err = capsys.readouterr()
    if path.stem in NO_HOPF:
        assert code == 2
        assert err.count("\n") == 1 and NO_HOPF[path.stem] in err, err
        return
    assert code == 0, err
    hp = json.loads(out.strip().splitlines()[-1])
    assert hp["residual"] <= 1e-6 and hp["criticality"] in ("subcritical", "supercritical")
    assert hp["omega_hb"] != 0.0 and abs(hp["crossing_frequency"]) > 0.0
    if path.stem == "whirling":  # tilted as shipped (c = 0.1 1/um): the untilted's omega_HB
        assert load_scene(path, []).initial.tilt_curvature == 0.1
        assert hp["omega_hb"] == pytest.approx(WHIRLING_HB, rel=0.01)
    if len(load_scene(path, []).motor.schedule) > 1:  # said which phase is analysed
        assert "motor.schedule: the motor's frame uses the entry in force at t = 0 s" in err


def test_modes_of_vibrio_at_its_own_resolution(capsys):
    """The vibrio steady state without a run: 570 Hz with the hook relaxed (the schedule's
    first entry), from the ramp; its leading pair is stable at -10.85 1/s (issue 30)."""
    code = main(["modes", str(ROOT / "sweeps/scenes/vibrio.toml"), "--k", "2"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "570 Hz, hook relaxed" in err and "from the ramp start" in out
    rows = [line.split() for line in out.splitlines() if line.strip().startswith("0 ")]
    assert float(rows[0][1]) == pytest.approx(-10.85, abs=0.05)
