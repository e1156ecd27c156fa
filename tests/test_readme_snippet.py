"""The README's Python API snippet, run the way a user runs it: copied into a file and
started as `python snippet.py` in a fresh process from the repository root (issue 29).

Run so, the snippet's LocalCluster starts worker processes that import the main module
again; without the snippet's `if __name__ == "__main__":` guard each of them re-runs it
and the cluster fails ("Nanny failed to start"). An in-process exec (as under pytest)
hides this, hence the subprocess. The only edit: the sweep's results folder goes to a
temporary one instead of results/scratch.
"""

import re
import subprocess
import sys
from pathlib import Path

from pipeline.sweeps.classify import FLAG_VALUES

ROOT = Path(__file__).resolve().parent.parent


def readme_snippet() -> str:
    """The first python block of the README's "Python API" section."""
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Python API"):]
    section = section[:section.index("\n## ", 1)]
    m = re.search(r"```python\n(.*?)```", section, re.S)
    assert m, "the README's Python API section has no python block"
    return m.group(1)


def test_readme_snippet_runs_as_a_script(tmp_path):
    code = readme_snippet()
    assert 'results="results/scratch"' in code
    script = tmp_path / "snippet.py"
    script.write_text(code.replace('results="results/scratch"', f'results="{tmp_path / "r"}"'))
    proc = subprocess.run([sys.executable, str(script)], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Nanny failed" not in proc.stderr and "Failed to start" not in proc.stderr
    out = proc.stdout.splitlines()
    assert out[0].startswith("degree ")  # the run's axis angle, with its units
    assert float(out[0].split()[1]) >= 0.0
    meanings = out[1].split()  # the cube's label meanings, in the order of FLAG_VALUES
    assert len(meanings) == len(FLAG_VALUES) and "twirling" in meanings
    # the point omega = 300 Hz, a = 0.05 twirls (a stiff rod far below its omega_c)
    assert meanings[list(FLAG_VALUES).index(int(out[2]))] == "twirling"
    hb = [line for line in out if line.startswith("omega_HB = ")]
    assert len(hb) == 1 and hb[0].endswith(("subcritical", "supercritical"))
    omega_hb = float(hb[0].split()[2])
    assert 800.0 < omega_hb < 10000.0  # Hz
    rates = out[out.index(hb[0]) + 1]
    assert rates.endswith("1/s")
    vals = [float(v) for v in rates[rates.index("[") + 1:rates.index("]")].split()]
    assert len(vals) == 2 and all(v < 0.0 for v in vals)  # below omega_HB twirling is stable
    assert out[-1].endswith("Hz") and float(out[-1].split()[0]) > 0.0  # the committed omega_c
