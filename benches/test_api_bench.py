"""pytest-benchmark timings of the Python API (off in normal test runs).

Run: ``python -m pytest benches --benchmark-enable`` (``make bench``).
"""

from __future__ import annotations

import os
from pathlib import Path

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
    stab = egocomp.Stabilizer(mode="lock")
    stab.process(prev, image)
    out = benchmark(stab.process, curr, image)
    assert out is not None and out.image is not None and np.isfinite(out.cumulative.rotation_deg)


@pytest.fixture(scope="module")
def real_recording():
    """The first 12 frames of the shared real clip (640×480, uint16 range and colour), in memory,
    so that the benchmark times the stabilisation and the encoding, not the disk."""
    from egocomp import io

    # The shared data, as the tests find it: $EGOCOMP_DATA, else beside the checkout.
    root = Path(os.environ.get("EGOCOMP_DATA") or Path(__file__).resolve().parents[2] / "shared" / "data")
    frames = [f for _, f in zip(range(12), io.open_recording(root / "tum_fr1_rpy"))]

    class Clip(io.Recording):
        path, has_images, depth_kind = "tum_fr1_rpy[:12]", True, "range"

        def __len__(self) -> int:
            return len(frames)

        def __iter__(self):
            return iter(frames)

    return Clip()


@pytest.mark.parametrize(
    "mode", [egocomp.trajectory.L1Path(), egocomp.trajectory.live(), egocomp.trajectory.Lock()], ids=repr
)
def test_stabilize_recording_640x480(benchmark, real_recording, mode, tmp_path):
    from egocomp import pipeline

    summary = benchmark(pipeline.stabilize, real_recording, tmp_path / "out.mp4", mode=mode)
    assert summary.frames_out == 12 and summary.exit_code == 0


@pytest.mark.parametrize("frames", [120, 1000])
def test_l1_path_solver(benchmark, frames):
    """The offline L1 path of a walk, pushed frame by frame (benches/path_solver.py goes to 10 000)."""
    import path_solver  # beside this file

    cumulative = path_solver.walk(frames)
    mode = egocomp.trajectory.L1Path(crop=0.8)
    assert benchmark.pedantic(path_solver.ms_a_frame, args=(mode, cumulative), rounds=1, iterations=1) > 0
