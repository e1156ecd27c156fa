"""The Python API's own contracts (the README's snippet: tests/test_readme_snippet.py, as a
script in a fresh process)."""

from pathlib import Path

import pytest

from pipeline import api
from solver.config import ConfigError

ROOT = Path(__file__).resolve().parent.parent


def test_scene_overrides_and_sources():
    s = api.scene(None, {"motor.frequency": 700.0, "rod.ds": 0.0625})
    assert s.motor.schedule[0]["frequency"] == 700.0 and s.rod.ds == 0.0625
    s2 = api.scene(s, {"moduli.a": 0.01})  # from a Scene: the rest carried over
    assert s2.moduli.a == 0.01 and s2.rod.ds == 0.0625 and s2.motor.schedule[0]["frequency"] == 700.0
    s3 = api.scene({"rod": {"ds": 0.125}})
    assert s3.rod.ds == 0.125


@pytest.mark.parametrize("overrides", [{"rod.nope": 1.0}, {"moduli.a": -1.0}, {"rod.ds": "x"}])
def test_bad_overrides_are_config_errors(overrides):
    with pytest.raises(ConfigError):
        api.scene(None, overrides)


def test_select_unknown_value_is_config_error():
    cube = api.open_cube(ROOT / "results" / "bending.nc")
    with pytest.raises(ConfigError, match="not on the axis"):
        api.select(cube, a=0.123)
