"""A stabiliser for a live stream: feed it depth frames (and images) one by one."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _arrays
from .compensation import compensate
from .config import EstimatorConfig
from .estimator import Estimator
from .motion import Failure, Motion


@dataclass(frozen=True)
class StabilizedFrame:
    """What :meth:`Stabilizer.process` gives for one input frame.

    Attributes
    ----------
    image : ndarray or None
        The input image warped onto the first frame (None if no image was given).
    motion : Motion
        The inter-frame motion from the last good frame to this one (identity for the first).
    cumulative : Motion
        The motion from the first frame to this one; the image is compensated with it.
    ok : bool
        Whether this frame's motion was estimated.
    index : int
        The frame's position in the stream, from 0.
    """

    image: np.ndarray | None
    motion: Motion
    cumulative: Motion
    ok: bool
    index: int


class Stabilizer:
    """Locks a stream to its first frame: one :class:`StabilizedFrame` for every input frame.

    Policy for a frame that cannot be estimated (``ok=False``, with the cause in
    ``frame.motion.failure``):

    - its cumulative motion is held at the last good value, and its image is compensated with
      that;
    - the next frame is estimated against the last good frame (the reference), so one bad frame
      (a covered sensor, a dropped packet) never corrupts the frames after it;
    - if the reference itself has nothing to track (``Failure.NO_REFERENCE_OBJECTS``: say the
      stream started covered), the stabiliser re-locks on the current frame, holding the
      cumulative motion;
    - a frame of another shape or dtype than the stream's is not estimated
      (``Failure.FRAME_MISMATCH``), and its image is returned as it is; the reference stays.

    It holds an :class:`Estimator` (:attr:`estimator`), which keeps the buffers and takes each
    reference frame's analysis from the pair before; the warp writes into a new NumPy array, so
    in steady state a frame makes no heap allocation in the Rust core.

    Only arguments that are not depth frames or images at all raise (``TypeError`` /
    ``ValueError``, as for :func:`egocomp.estimate_motion`), and so does an image whose (H, W)
    differs from its depth frame's.
    """

    def __init__(self, config: EstimatorConfig | None = None) -> None:
        self.estimator = Estimator(config)
        self.reset()

    @property
    def config(self) -> EstimatorConfig:
        """The estimator's configuration."""
        return self.estimator.config

    def reset(self) -> None:
        """Forget the stream: the next frame becomes the new reference."""
        self._reference: np.ndarray | None = None
        self._cumulative = Motion.identity()
        self._index = 0

    def process(self, depth: np.ndarray, image: np.ndarray | None = None) -> StabilizedFrame:
        """Estimate this frame's motion and compensate its image.

        Parameters
        ----------
        depth : ndarray of shape (H, W)
            As for :func:`egocomp.estimate_motion`.
        image : ndarray of shape (H, W) or (H, W, C), optional
            The camera image of the same instant, as for :func:`egocomp.compensate`.
        """
        frame = _arrays.depth(depth, "depth")
        _arrays.deep_enough(frame, "depth", self.config.wavelet_levels)
        if image is not None:
            if not isinstance(image, np.ndarray):
                raise TypeError(f"image must be a numpy.ndarray, got {type(image).__name__}")
            if image.shape[:2] != frame.shape:
                raise ValueError(f"image must have the depth frame's (H, W) {frame.shape}, got {image.shape}")
        index = self._index
        if self._reference is None:
            motion = Motion.identity(frame.shape)
            self._cumulative = Motion.identity(frame.shape)
            self._reference = frame.copy()
        elif frame.shape != self._reference.shape or frame.dtype != self._reference.dtype:
            motion = Motion.failed(
                Failure.FRAME_MISMATCH,
                self._reference.shape,
                reason=f"frame {frame.shape} {frame.dtype} differs from the stream's "
                f"{self._reference.shape} {self._reference.dtype}",
            )
        else:
            motion = self.estimator.estimate(self._reference, frame)
            if motion.ok:
                self._cumulative = self._cumulative.compose(motion)
                self._reference = frame.copy()
            elif motion.failure is Failure.NO_REFERENCE_OBJECTS:
                self._reference = frame.copy()
        self._index += 1
        if image is None or image.shape[:2] != self._cumulative.shape:
            out = None if image is None else image.copy()
        else:
            out = compensate(image, self._cumulative)
        return StabilizedFrame(out, motion, self._cumulative, motion.ok, index)
