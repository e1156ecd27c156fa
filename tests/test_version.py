"""The code version and the machine description that outputs with wall times carry."""

import os

from solver.version import _caches, code_version, machine


def _fake_cache(root, index, level, kind, size, shared):
    d = root / "cache" / f"index{index}"
    d.mkdir(parents=True)
    for name, value in (("level", level), ("type", kind), ("size", size),
                        ("shared_cpu_list", shared)):
        (d / name).write_text(f"{value}\n")


def test_caches_are_read_from_sysfs_without_the_instruction_cache(tmp_path):
    _fake_cache(tmp_path, 0, 1, "Data", "32K", "0")
    _fake_cache(tmp_path, 1, 1, "Instruction", "32K", "0")
    _fake_cache(tmp_path, 2, 2, "Unified", "1024K", "0")
    _fake_cache(tmp_path, 3, 3, "Unified", "32768K", "0-1")
    assert _caches(tmp_path) == ["L1d 32K", "L2 1024K", "L3 32768K shared by CPUs 0-1"]


def test_caches_without_sysfs_are_empty(tmp_path):
    assert _caches(tmp_path / "missing") == []


def test_machine_names_the_cpus_and_the_blas():
    from threadpoolctl import threadpool_info

    m = machine()
    assert f"{os.cpu_count()} logical CPUs" in m
    apis = {lib["internal_api"] for lib in threadpool_info() if lib["user_api"] == "blas"}
    assert apis and all(api in m for api in apis)  # numpy's and scipy's BLAS


def test_code_version_names_the_checkout_commit():
    """In a git checkout the version carries HEAD's commit (what lets a number be re-run)."""
    import subprocess
    from pathlib import Path

    import pytest

    root = Path(__file__).resolve().parent.parent
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"],
                              capture_output=True, text=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        head = ""
    if not head:
        pytest.skip("not a git checkout")
    assert f"+g{head}" in code_version()


def test_code_version_suffixes(monkeypatch):
    """.dirty for uncommitted changes outside results/ (git status is asked about those
    only), .dirty.allow-dirty when WHIRL_ALLOW_DIRTY is set too (make ... ALLOW_DIRTY=1)."""
    import subprocess

    import solver.version as version

    asked = []

    def fake(dirty):
        def run(cmd, **kw):
            asked.append(cmd)
            out = "abcdef123456" if "rev-parse" in cmd else (" M solver/rhs.py" if dirty else "")
            return subprocess.CompletedProcess(cmd, 0, stdout=out, stderr="")
        return run

    try:
        for dirty, allow, tail in ((False, False, ""), (True, False, ".dirty"),
                                   (True, True, ".dirty.allow-dirty"), (False, True, "")):
            monkeypatch.setattr(version.subprocess, "run", fake(dirty))
            if allow:
                monkeypatch.setenv("WHIRL_ALLOW_DIRTY", "1")
            else:
                monkeypatch.delenv("WHIRL_ALLOW_DIRTY", raising=False)
            code_version.cache_clear()
            assert code_version().endswith("+gabcdef123456" + tail)
        assert any("status" in c and ":(exclude)results" in c for c in asked)
    finally:
        monkeypatch.undo()
        code_version.cache_clear()
