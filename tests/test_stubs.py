"""The `_core.pyi` stubs match the compiled module (mypy's stubtest)."""

import subprocess
import sys


def test_core_stubs_match_the_compiled_module():
    run = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "egocomp._core"], capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 0, run.stdout + run.stderr
