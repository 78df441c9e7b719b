"""How the scene moved between two depth frames: the Motion convention (CONVENTIONS, "Motion")
and the paper's estimator (section 2), for a pair and for a sequence."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from . import _arrays, _core
from .config import EstimatorConfig

# The reason of a pair whose previous frame has nothing to track (rust/motion.rs says the same).
NO_REFERENCE_OBJECTS = "no object wholly in view in the previous frame"


@dataclass(frozen=True)
class Motion:
    """A rotation about the image centre, then a translation: how the scene moved from the
    previous frame to the current one.

    Attributes
    ----------
    rotation_deg : float
        Degrees, positive = counter-clockwise as seen on screen (as ``cv2.getRotationMatrix2D``).
    tx, ty : float
        Pixels along x (columns) and y (rows, down).
    ok : bool
        False when the pair could not be estimated; the motion is then the identity.
    confidence : float
        In [0, 1]: the fraction of the translation estimates kept as inliers.
    n_objects : int
        Objects matched between the frames.
    n_estimates : int
        (object, point set) pairs with an ellipse fit in both frames.
    n_inliers : int
        Estimates kept by the outlier rejection in both x and y.
    reason : str
        Why ``ok`` is False; empty otherwise.
    shape : tuple of int
        The frames' ``(H, W)``, which fixes the rotation centre ``c = ((W − 1)/2, (H − 1)/2)``.
    """

    rotation_deg: float = 0.0
    tx: float = 0.0
    ty: float = 0.0
    ok: bool = True
    confidence: float = 1.0
    n_objects: int = 0
    n_estimates: int = 0
    n_inliers: int = 0
    reason: str = ""
    shape: tuple[int, int] = (0, 0)

    @classmethod
    def identity(cls, shape: tuple[int, int] = (0, 0)) -> Motion:
        """No motion."""
        return cls(shape=tuple(shape))

    @property
    def matrix(self) -> np.ndarray:
        """2×3 float64 mapping previous-frame coordinates to current-frame coordinates:
        ``cv2.getRotationMatrix2D(c, rotation_deg, 1.0)`` with ``(tx, ty)`` added to its last
        column, so ``cv2.warpAffine(prev, motion.matrix, (W, H))`` reproduces the motion."""
        h, w = self.shape
        cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
        a = math.cos(math.radians(self.rotation_deg))
        b = math.sin(math.radians(self.rotation_deg))
        return np.array([[a, b, (1 - a) * cx - b * cy + self.tx], [-b, a, b * cx + (1 - a) * cy + self.ty]])

    def inverse(self) -> Motion:
        """The motion that undoes this one (from the current frame back to the previous)."""
        a = math.cos(math.radians(self.rotation_deg))
        b = math.sin(math.radians(self.rotation_deg))
        # p = R⁻¹(q − c − t) + c: rotation −θ and translation −R⁻¹t, R⁻¹ = [[a, −b], [b, a]].
        return Motion(
            -self.rotation_deg,
            -(a * self.tx - b * self.ty),
            -(b * self.tx + a * self.ty),
            ok=self.ok,
            confidence=self.confidence,
            reason=self.reason,
            shape=self.shape,
        )

    def compose(self, other: Motion) -> Motion:
        """This motion followed by ``other`` (its matrix is ``other.matrix ∘ self.matrix``).

        Both must be about the same image centre. The result is ``ok`` only if both are, with the
        lower confidence; the per-estimate counts are not carried over.
        """
        shape = self.shape if self.shape != (0, 0) else other.shape
        if (0, 0) not in (self.shape, other.shape) and self.shape != other.shape:
            raise ValueError(f"cannot compose motions of frames {self.shape} and {other.shape}")
        a = math.cos(math.radians(other.rotation_deg))
        b = math.sin(math.radians(other.rotation_deg))
        # R2(R1(p − c) + t1) + c + t2: rotation θ1 + θ2, translation R2·t1 + t2.
        tx = a * self.tx + b * self.ty + other.tx
        ty = -b * self.tx + a * self.ty + other.ty
        reason = "; ".join(r for r in (self.reason, other.reason) if r)
        return Motion(
            self.rotation_deg + other.rotation_deg,
            tx,
            ty,
            ok=self.ok and other.ok,
            confidence=min(self.confidence, other.confidence),
            reason=reason,
            shape=shape,
        )


def _motion(values: tuple, shape: tuple[int, int]) -> Motion:
    rot, tx, ty, ok, reason, confidence, n_objects, n_estimates, n_inliers = values
    return Motion(rot, tx, ty, ok, confidence, n_objects, n_estimates, n_inliers, reason, shape)


def estimate_motion(
    prev_depth: np.ndarray,
    curr_depth: np.ndarray,
    *,
    config: EstimatorConfig | None = None,
    prev_mask: np.ndarray | None = None,
    curr_mask: np.ndarray | None = None,
) -> Motion:
    """Estimate how the scene moved from ``prev_depth`` to ``curr_depth`` (the paper's method).

    Parameters
    ----------
    prev_depth, curr_depth : ndarray of shape (H, W)
        Depth frames of one dtype each: uint8 disparity (brighter = nearer), uint16 range, or float
        range in metres (``config.depth_kind`` overrides). 0 (integer) and NaN/±inf (float) are
        invalid and take part in nothing. Both frames take levels over their joint valid range.
    config : EstimatorConfig, optional
        The parameters; ``EstimatorConfig()`` if omitted.
    prev_mask, curr_mask : ndarray of shape (H, W), bool, optional
        False marks further invalid pixels.

    Returns
    -------
    Motion
        With ``ok=False``, a ``reason`` and the identity when the pair cannot be estimated (no
        object wholly in view, none matched, no ellipse fits). That is not an exception.

    Raises
    ------
    TypeError
        A frame or mask of the wrong type or dtype.
    ValueError
        Frames of different shapes or dtypes, masks of another shape, or frames smaller than
        ``2**config.level``.
    """
    config = _arrays.config(config)
    prev = _arrays.depth(prev_depth, "prev_depth")
    curr = _arrays.depth(curr_depth, "curr_depth")
    _arrays.same_frames(prev, curr, "prev_depth and curr_depth")
    _arrays.deep_enough(prev, "prev_depth", config.level)
    pm = _arrays.mask(prev_mask, "prev_mask", prev.shape)
    cm = _arrays.mask(curr_mask, "curr_mask", curr.shape)
    return _motion(_core.estimate_motion(prev, curr, config._core_config(), pm, cm), prev.shape)


def estimate_sequence(depth_frames: Sequence[np.ndarray], *, config: EstimatorConfig | None = None) -> list[Motion]:
    """The N − 1 inter-frame motions of a sequence of depth frames.

    The pairs run in parallel (rayon, with the GIL released) when there are at least
    ``config.parallel_threshold`` of them; the result is identical to estimating each pair with
    :func:`estimate_motion`. Thread count: ``RAYON_NUM_THREADS``.

    Parameters
    ----------
    depth_frames : sequence of ndarray of shape (H, W)
        All of one shape.
    config : EstimatorConfig, optional

    Returns
    -------
    list of Motion
        Element k is the motion from frame k to frame k + 1.
    """
    config = _arrays.config(config)
    if isinstance(depth_frames, np.ndarray) and depth_frames.ndim == 3:
        depth_frames = list(depth_frames)
    if not isinstance(depth_frames, Sequence) or isinstance(depth_frames, (str, bytes)):
        raise TypeError(f"depth_frames must be a sequence of depth frames, got {type(depth_frames).__name__}")
    frames = [_arrays.depth(f, f"depth_frames[{k}]") for k, f in enumerate(depth_frames)]
    for k, f in enumerate(frames[1:], 1):
        _arrays.same_frames(frames[0], f, f"depth_frames[0] and depth_frames[{k}]")
    if frames:
        _arrays.deep_enough(frames[0], "depth_frames[0]", config.level)
    if len(frames) < 2:
        return []
    shape = frames[0].shape
    return [_motion(m, shape) for m in _core.estimate_sequence(frames, config._core_config())]
