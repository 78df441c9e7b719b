"""Synthetic walks: frames made from one depth frame and its image by exactly known motions.

A walking humanoid's head sways, bobs and rolls: :func:`gait_sequence` carries a disparity frame
and its image through such a walk, and :func:`random_sequence` through random motions, so that an
estimate can be compared with the truth frame for frame. The lab scores methods on them and the
recognition demo localises an object in one. :class:`SensorEffects` degrades the depth frames as a
time-of-flight camera would. Only a resized sequence (``size=``) needs OpenCV.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .compensation import compensate
from .motion import Motion

__all__ = ["SensorEffects", "Sequence", "Size", "gait_sequence", "random_sequence"]

Size = Optional[tuple[int, int]]  # (W, H), or None for a scene's native size


@dataclass(frozen=True)
class SensorEffects:
    """Time-of-flight-like degradations of the generated depth frames, applied after warping.

    Attributes
    ----------
    noise_levels : float
        Standard deviation of additive Gaussian noise, in disparity levels; valid pixels stay in 1..255.
    dropout : float
        Fraction of pixels set to 0 (invalid), at random.
    speckle : float
        Fraction of valid pixels multiplied by ``1 + N(0, speckle_sigma)``.
    speckle_sigma : float
        The relative strength of the speckle.
    """

    noise_levels: float = 0.0
    dropout: float = 0.0
    speckle: float = 0.0
    speckle_sigma: float = 0.2

    def __post_init__(self) -> None:
        for name in ("noise_levels", "speckle_sigma"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("dropout", "speckle"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)!r}")

    def apply(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """A degraded copy of a uint8 disparity frame (0 = invalid stays invalid)."""
        valid = depth != 0
        d = depth.astype(np.float64)
        d[valid] += rng.normal(0.0, self.noise_levels, int(valid.sum())) if self.noise_levels else 0.0
        speckled = valid & (rng.random(depth.shape) < self.speckle)
        d[speckled] *= 1.0 + rng.normal(0.0, self.speckle_sigma, int(speckled.sum()))
        out = np.where(valid, np.clip(np.rint(d), 1, 255), 0).astype(np.uint8)
        out[rng.random(depth.shape) < self.dropout] = 0
        return out


@dataclass(frozen=True)
class Sequence:
    """Frames with exactly known motions.

    Attributes
    ----------
    scene : str
    depths : list of ndarray (H, W), uint8
        Frame k is the first frame carried by ``absolute[k]`` (0 where the view is new).
    images : list of ndarray
        The scene's image carried the same way (bilinear).
    absolute : list of Motion
        ``absolute[k]``: from the first frame to frame k; ``absolute[0]`` is the identity.
    inter : list of Motion
        ``inter[k − 1]``: from frame k − 1 to frame k, so ``absolute[k − 1].compose(inter[k − 1])``
        is ``absolute[k]``. N − 1 of them.
    """

    scene: str
    depths: list[np.ndarray]
    images: list[np.ndarray]
    absolute: list[Motion]
    inter: list[Motion]


def _resized(disparity: np.ndarray, image: np.ndarray, size: Size) -> tuple[np.ndarray, np.ndarray]:
    if size is None:
        return disparity, image
    import cv2  # only a resized sequence needs OpenCV

    return (
        cv2.resize(disparity, size, interpolation=cv2.INTER_NEAREST),
        cv2.resize(image, size, interpolation=cv2.INTER_AREA),
    )


def _sequence(
    disparity: np.ndarray,
    image: np.ndarray,
    motions: Iterable[tuple[float, float, float]],
    *,
    scene: str,
    size: Size,
    sensor: SensorEffects | None,
    rng: np.random.Generator,
) -> Sequence:
    d, img = _resized(disparity, image, size)
    shape = d.shape
    absolute = [Motion(rot, tx, ty, shape=shape) for rot, tx, ty in motions]
    # compensate(·, A.inverse()) is cv2.warpAffine(·, A.matrix): frame k is the first one carried by A_k.
    depths = [compensate(d, a.inverse(), interpolation="nearest", fill=0) for a in absolute]
    images = [compensate(img, a.inverse(), interpolation="bilinear", fill=0) for a in absolute]
    if sensor is not None:
        depths = [sensor.apply(f, rng) for f in depths]
    inter = [prev.inverse().compose(curr) for prev, curr in zip(absolute, absolute[1:])]
    return Sequence(scene, depths, images, absolute, inter)


def gait_sequence(
    disparity: np.ndarray,
    image: np.ndarray,
    *,
    frames: int = 30,
    period: float | None = None,
    sway_px: float = 8.0,
    bob_px: float = 4.0,
    roll_deg: float = 3.0,
    size: Size = None,
    sensor: SensorEffects | None = None,
    seed: int = 0,
    scene: str = "",
) -> Sequence:
    """A walking humanoid's head: sway and roll at the step rate, bob at twice that rate.

    Frame k's motion from the first frame is ``Motion(roll·sin φ, sway·sin φ, bob·sin 2φ)`` with
    φ = 2πk / period.

    Parameters
    ----------
    disparity : ndarray (H, W), uint8
        The source disparity, 0 = unknown.
    image : ndarray (H, W) or (H, W, C)
        The source image.
    frames : int
        N; the paper's Table 2 sequences have 30 and 35.
    period : float, optional
        Frames per gait cycle; N (one cycle) if omitted.
    sway_px, bob_px, roll_deg : float
        Amplitudes of the lateral sway (x), the vertical bob (y) and the roll, in output pixels.
    size : (W, H), optional
        Downscale the source to this size first (disparity nearest-neighbour, image by area), e.g.
        the paper's camera's 176 × 144; native if omitted.
    sensor : SensorEffects, optional
        Degrade every depth frame.
    seed : int
        Seeds the sensor effects.
    scene : str
        A name to carry along.

    Returns
    -------
    Sequence
    """
    if frames < 2:
        raise ValueError(f"frames must be >= 2, got {frames}")
    cycle = float(frames if period is None else period)
    phases = [2.0 * math.pi * k / cycle for k in range(frames)]
    motions = [(roll_deg * math.sin(p), sway_px * math.sin(p), bob_px * math.sin(2.0 * p)) for p in phases]
    return _sequence(disparity, image, motions, scene=scene, size=size, sensor=sensor, rng=np.random.default_rng(seed))


def random_sequence(
    disparity: np.ndarray,
    image: np.ndarray,
    *,
    frames: int = 30,
    max_rotation_deg: float = 10.0,
    max_translation_px: float = 15.0,
    size: Size = None,
    sensor: SensorEffects | None = None,
    seed: int = 0,
    scene: str = "",
) -> Sequence:
    """Frames at random motions from the first frame: rotation uniform in ±max_rotation_deg, each
    translation uniform in ±max_translation_px (frame 0 is the first frame itself).

    The other parameters are those of :func:`gait_sequence`; ``seed`` seeds the motions too.
    """
    if frames < 2:
        raise ValueError(f"frames must be >= 2, got {frames}")
    rng = np.random.default_rng(seed)
    scale = [max_rotation_deg, max_translation_px, max_translation_px]
    draws = rng.uniform(-1.0, 1.0, (frames - 1, 3)) * scale
    motions = [(0.0, 0.0, 0.0)] + [(float(r), float(x), float(y)) for r, x, y in draws]
    return _sequence(disparity, image, motions, scene=scene, size=size, sensor=sensor, rng=rng)
