"""The Python API: the README's snippet runs as written; the API's own contracts."""

import re
from pathlib import Path

import pytest

from pipeline import api
from solver.config import ConfigError

ROOT = Path(__file__).resolve().parent.parent


def readme_snippet() -> str:
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Python API"):]
    m = re.search(r"```python\n(.*?)```", section, re.S)
    assert m, "the README's Python API section has no python block"
    return m.group(1)


def test_readme_snippet_runs(tmp_path, monkeypatch, capsys):
    """Executed in this process (a script would need a __main__ guard for the LocalCluster's
    spawned workers; a notebook does not). Paths are the repository's, scratch under tmp."""
    monkeypatch.chdir(ROOT)
    code = readme_snippet().replace('results="results/scratch"', f'results="{tmp_path}"')
    env: dict = {}
    exec(compile(code, "README.md", "exec"), env)
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("degree ")
    assert env["run"].attrs["status"] == "ok"
    assert env["cube"].sizes["omega"] == 2 and env["cube"].sizes["a"] == 2
    assert out[-1].endswith("Hz")
    hp = env["hp"]
    assert hp.criticality in ("subcritical", "supercritical") and hp.residual < 1e-6
    assert (env["spec"].growth_rate.values < 0).all()  # below omega_HB twirling is stable
    assert any(line.startswith("omega_HB = ") for line in out)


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
