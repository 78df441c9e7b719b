"""The quick loop: ``make check`` tests the installed build as it is, and leaves out the slow tests."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_make_check_neither_installs_nor_builds_and_leaves_out_the_slow_tests():
    run = subprocess.run(
        ["make", "-n", "check", f"PYTHON={sys.executable}"], cwd=ROOT, capture_output=True, text=True, check=True
    )
    commands = run.stdout.splitlines()
    assert not [c for c in commands if "pip install" in c or "maturin" in c or c.startswith("cargo")], commands
    assert [c for c in commands if " -m pytest " in c] == [f'{sys.executable} -m pytest -q -m "not slow"']


def test_the_slow_marker_is_registered_and_tests_have_a_timeout(pytestconfig):
    assert any(m.startswith("slow:") for m in pytestconfig.getini("markers"))
    assert float(pytestconfig.getini("timeout")) > 0
