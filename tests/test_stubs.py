"""The `_core.pyi` stubs match the compiled module (mypy's stubtest)."""

import subprocess
import sys
from pathlib import Path

import pytest

# The test build's hooks are in the module but not in the stubs.
ALLOWLIST = Path(__file__).with_name("stubtest_allowlist.txt")


@pytest.mark.slow
def test_core_stubs_match_the_compiled_module():
    run = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "egocomp._core", "--allowlist", str(ALLOWLIST)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stdout + run.stderr
