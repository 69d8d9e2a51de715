"""The repository passes ``ruff check`` with the rules of ``ruff.toml``, run by the ruff that
``requirements.txt`` pins (another version has other rules and would pass or fail other code).

The rules are also shown to bite: a file with an unused import, an unused variable and an
undefined name, checked with the same configuration, is reported with each of them.
"""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def ruff(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    """The venv's ``ruff`` (beside this interpreter; else the one on PATH) with ``args``."""
    exe = Path(sys.executable).with_name("ruff")
    cmd = [str(exe)] if exe.is_file() else [shutil.which("ruff") or "ruff"]
    return subprocess.run(cmd + list(args), cwd=cwd, capture_output=True, text=True, timeout=120)


def pinned_version(requirements: Path) -> str:
    """The version after ``ruff==`` in a requirements file (fails if there is no such pin)."""
    pins = re.findall(r"^ruff==(\S+)", requirements.read_text(), flags=re.MULTILINE)
    assert len(pins) == 1, f"{requirements.name}: expected one 'ruff==VERSION' line, found {pins}"
    return pins[0]


def test_ruff_is_the_pinned_version():
    pin = pinned_version(ROOT / "requirements.txt")
    assert pinned_version(ROOT / "requirements.in") == pin
    res = ruff("--version")
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["ruff", pin], f"installed {res.stdout.strip()!r}, requirements.txt pins ruff=={pin}"


def test_repository_passes_ruff():
    res = ruff("check", "--no-cache", "--config", str(ROOT / "ruff.toml"), "--output-format", "concise", ".")
    assert res.returncode == 0, f"ruff check found problems:\n{res.stdout}{res.stderr}"


def test_ruff_rules_find_what_they_are_for(tmp_path: Path):
    bad = tmp_path / "bad.py"
    bad.write_text("import os\n\n\ndef f():\n    unused = 1\n    return undefined_name\n")
    res = ruff("check", "--no-cache", "--config", str(ROOT / "ruff.toml"), "--output-format", "concise", str(bad),
               cwd=tmp_path)
    assert res.returncode == 1, res.stdout + res.stderr
    for code in ("F401", "F841", "F821"):
        assert f" {code} " in res.stdout, f"{code} not reported:\n{res.stdout}"
