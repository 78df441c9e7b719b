"""The two builds of the core's pixel loops: AVX2, where the CPU has it, and portable, which every
other CPU (aarch64, an x86-64 without AVX2) runs and ``EGOCOMP_SIMD=portable`` forces. They do the
same operations in the same order, so every result is the same to the bit."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

FINGERPRINT = Path(__file__).with_name("fingerprint.py")


def _cpu_has_avx2() -> bool:
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return False
    try:
        flags = Path("/proc/cpuinfo").read_text()
    except OSError:  # pragma: no cover - not Linux: the dispatcher's word is all there is
        pytest.skip("no /proc/cpuinfo to tell whether the CPU has AVX2")
    return " avx2" in flags


def _env(simd: str | None) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "EGOCOMP_SIMD"}
    if simd is not None:
        env["EGOCOMP_SIMD"] = simd
    return env


def _kernels(simd: str | None) -> str:
    code = "import egocomp._core as c; print(c.kernels())"
    run = subprocess.run([sys.executable, "-c", code], env=_env(simd), capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    return run.stdout.strip()


@pytest.mark.slow
def test_the_switch_forces_the_portable_kernels():
    detected = "avx2" if _cpu_has_avx2() else "portable"
    assert _kernels(None) == detected
    assert _kernels("auto") == detected
    assert _kernels("portable") == "portable"
    assert _kernels(" Portable ") == "portable"


@pytest.mark.slow
def test_the_portable_kernels_give_the_avx2_kernels_results_to_the_bit(tmp_path):
    if not _cpu_has_avx2():
        pytest.skip("this CPU has no AVX2: both builds are the portable one")
    fingerprints = {}
    for simd in ("auto", "portable"):
        out = tmp_path / f"{simd}.json"
        run = subprocess.run(
            [sys.executable, str(FINGERPRINT), "--out", str(out)],
            env=_env(simd),
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert run.returncode == 0, run.stdout + run.stderr
        fingerprints[simd] = json.loads(out.read_text())
    avx2, portable = fingerprints["auto"]["values"], fingerprints["portable"]["values"]
    assert len(avx2) > 500
    differ = sorted(k for k in avx2.keys() | portable.keys() if avx2.get(k) != portable.get(k))
    assert not differ, f"{len(differ)} of {len(avx2)} results differ, e.g. {differ[:5]}"
    assert fingerprints["auto"]["texts"] == fingerprints["portable"]["texts"]
