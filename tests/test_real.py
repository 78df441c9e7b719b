"""The estimator on a real recording: the shared hand-held Kinect clip (TUM RGB-D freiburg1_rpy,
the first 120 frames, uint16 range), scored by ITF (the mean PSNR of consecutive gray frames over
their common valid area) as a stabiliser is."""

from __future__ import annotations

from pathlib import Path

import cv2
import egocomp
import numpy as np
import pytest

E = egocomp.EstimatorConfig
# Refined from the paper's estimate, or from the last pair's motion where it fails, at half size,
# and never worse than the identity.
STREAM = E(refine=True, refine_finest=1, refine_prior=True, refine_never_worse=True)
HARMED_DB = 0.5  # a pair is harmed if its PSNR falls this far below doing nothing


def _entries(path: Path) -> list[tuple[float, str]]:
    rows = [line.split() for line in path.read_text().splitlines() if line.strip() and not line.startswith("#")]
    return [(float(t), name) for t, name in rows]


@pytest.fixture(scope="module")
def clip(data_dir) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The clip's depth and gray frames, paired by nearest timestamp within 20 ms (as the
    benchmark's associate.py), the first 40 of them."""
    root = data_dir / "tum_fr1_rpy"
    depths = _entries(root / "depth.txt")
    pairs = []
    for t, rgb in _entries(root / "rgb.txt"):
        td, depth = min(depths, key=lambda e: abs(e[0] - t))
        if abs(td - t) < 0.02:
            pairs.append((depth, rgb))
    pairs = pairs[:40]
    depth = [cv2.imread(str(root / d), cv2.IMREAD_UNCHANGED) for d, _ in pairs]
    gray = [cv2.imread(str(root / g), cv2.IMREAD_GRAYSCALE) for _, g in pairs]
    assert all(d is not None and d.dtype == np.uint16 for d in depth) and all(g is not None for g in gray)
    return depth, gray


def _psnr(a: np.ndarray, b: np.ndarray, where: np.ndarray) -> float:
    d = a.astype(np.float64)[where] - b.astype(np.float64)[where]
    return float(10 * np.log10(255.0**2 / max(float(np.mean(d * d)), 1e-12)))


def _gains(motions: list[egocomp.Motion], gray: list[np.ndarray]) -> np.ndarray:
    """Per pair: PSNR after compensation minus PSNR of doing nothing."""
    ones = np.ones(gray[0].shape, np.float32)
    everywhere = np.ones(gray[0].shape, bool)
    out = []
    for k, m in enumerate(motions):
        covered = egocomp.compensate(ones, m) > 0.999
        back = egocomp.compensate(gray[k + 1], m)
        out.append(_psnr(gray[k], back, covered) - _psnr(gray[k], gray[k + 1], everywhere))
    return np.array(out)


def test_a_stream_estimates_every_real_pair_and_harms_none(clip):
    depth, gray = clip
    estimator = egocomp.Estimator(STREAM)
    motions = [estimator.estimate(p, c) for p, c in zip(depth, depth[1:])]
    assert all(m.ok for m in motions), [m.reason for m in motions if not m.ok]
    gains = _gains(motions, gray)
    assert (gains > -HARMED_DB).all(), gains.round(2)
    # Measured: +9.12 dB over these 39 pairs (refine=True alone, at full size: +9.42).
    assert gains.mean() > 7.0, gains.mean()


def test_the_paper_default_fails_most_real_pairs(clip):
    # Why the refinement is there: walls and desks reach the frame's edge, so the paper's
    # estimate has no object wholly in view in most real pairs.
    depth, _ = clip
    motions = [egocomp.estimate_motion(p, c) for p, c in zip(depth, depth[1:])]
    failed = [m.failure for m in motions if not m.ok]
    assert len(failed) > len(motions) / 2
    assert set(failed) <= {
        egocomp.Failure.NO_REFERENCE_OBJECTS,
        egocomp.Failure.NO_CURRENT_OBJECTS,
        egocomp.Failure.NO_MATCH,
        egocomp.Failure.NO_FIT,
        egocomp.Failure.TOO_ROUND,
    }
