"""Replays the fuzz corpus and every saved crash through the fuzz target's TestOneInput.

Each input must pass the contract's checker (tests/contract.py) as the fuzzer runs it: a valid
result or a TypeError/ValueError naming the argument, and the same outcome on the native copies;
any other exception fails. The target is imported from its file without starting the fuzzer.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

FUZZ = Path(__file__).resolve().parent / "fuzz"
INPUTS = sorted(p for d in ("corpus", "crashes") for p in (FUZZ / d).glob("*") if p.is_file() and p.name != "README.md")


def _target():
    spec = importlib.util.spec_from_file_location("fuzz_estimate_motion", FUZZ / "fuzz_estimate_motion.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


fuzz = _target()


def test_there_are_inputs_to_replay():
    assert any(p.parent.name == "corpus" for p in INPUTS), "tests/fuzz/corpus is empty: run make_seeds.py"


@pytest.mark.parametrize("path", INPUTS, ids=[f"{p.parent.name}/{p.name}" for p in INPUTS])
def test_replay(path):
    fuzz.TestOneInput(path.read_bytes())
