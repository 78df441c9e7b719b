"""Interframe transformation fidelity (ITF): how steady a video is, the standard measure of a
stabiliser.

ITF is the mean PSNR between consecutive frames; a steadier video has more alike neighbours and a
higher ITF. Over stabilised frames it is taken over the area both frames of a pair cover, so the
black (or filled) borders the warp uncovers do not count for or against it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["itf", "psnr"]


def psnr(a: np.ndarray, b: np.ndarray, where: np.ndarray | None = None) -> float:
    """The PSNR in dB of two 8-bit images (of one shape) over the pixels ``where`` is true (all if
    None): NaN if there is no such pixel, and the ceiling of 168 dB (a squared error of 1e-12) for
    identical images."""
    if a.shape != b.shape:
        raise ValueError(f"images must have one shape, got {a.shape} and {b.shape}")
    exact = a.dtype == b.dtype == np.uint8
    # 8-bit differences in int16 and their squares summed in int64: exact, and ten times faster
    # than float64 on a VGA frame.
    d = np.subtract(a, b, dtype=np.int16) if exact else a.astype(np.float64) - b.astype(np.float64)
    if where is not None:
        d = d[where]
    if d.size == 0:
        return math.nan
    squares = np.square(d, dtype=np.int32) if exact else d * d
    mse = float(squares.sum(dtype=np.int64 if exact else np.float64)) / d.size
    return float(10.0 * math.log10(255.0**2 / max(mse, 1e-12)))


def itf(frames: Sequence[np.ndarray], *, valid: Sequence[np.ndarray] | None = None) -> float:
    """The interframe transformation fidelity of a video: the mean PSNR of each frame and the next.

    Parameters
    ----------
    frames : sequence of ndarray of shape (H, W) or (H, W, 3), uint8
        At least two frames of one shape; colour frames are compared as they are (every channel).
    valid : sequence of ndarray of shape (H, W), bool, optional
        Each frame's pixels that show the scene (not a border the warp uncovered); a pair is
        compared where both are valid. All pixels if None.

    Returns
    -------
    float
        dB; pairs with no pixel valid in both do not count (NaN if no pair has one).
    """
    if len(frames) < 2:
        raise ValueError(f"frames must hold at least two frames, got {len(frames)}")
    if valid is not None and len(valid) != len(frames):
        raise ValueError(f"valid must have one mask a frame, got {len(valid)} for {len(frames)} frames")
    values = []
    for k in range(len(frames) - 1):
        where = None if valid is None else valid[k] & valid[k + 1]
        values.append(psnr(frames[k], frames[k + 1], where))
    shared = [v for v in values if not math.isnan(v)]
    return float(np.mean(shared)) if shared else math.nan
