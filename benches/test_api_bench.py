"""pytest-benchmark timings of the Python API (off in normal test runs).

Run: ``python -m pytest benches --benchmark-enable`` (``make bench``).
"""

from __future__ import annotations

import egocomp
import numpy as np
import pytest
from egocomp.data import load_sample


@pytest.fixture(scope="module")
def pair():
    disparity, image = load_sample()
    motion = egocomp.Motion(4.0, 6.0, -3.0, shape=disparity.shape)
    curr = egocomp.compensate(disparity, motion.inverse(), interpolation="nearest")
    return disparity, curr, image, motion


def test_estimate_motion(benchmark, pair):
    prev, curr, _, motion = pair
    m = benchmark(egocomp.estimate_motion, prev, curr)
    assert m.ok and abs(m.rotation_deg - motion.rotation_deg) < 1.0


def test_compensate(benchmark, pair):
    _, _, image, motion = pair
    out = benchmark(egocomp.compensate, image, motion)
    assert out.shape == image.shape and out.dtype == image.dtype


def test_estimate_sequence(benchmark, pair):
    prev, curr, _, _ = pair
    frames = [prev, curr] * 4
    motions = benchmark(egocomp.estimate_sequence, frames)
    assert len(motions) == len(frames) - 1 and all(m.ok for m in motions)


def test_stabilizer_process(benchmark, pair):
    prev, curr, image, _ = pair
    stab = egocomp.Stabilizer()
    stab.process(prev, image)
    out = benchmark(stab.process, curr, image)
    assert out.image is not None and np.isfinite(out.cumulative.rotation_deg)
