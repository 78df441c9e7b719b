"""A stabiliser for a live stream: feed it depth frames (and images) one by one."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .compensation import compensate
from .config import EstimatorConfig
from .motion import Motion, estimate_motion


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

    Policy for a frame that cannot be estimated (``ok=False``): its cumulative motion is held at
    the last good value and its image is compensated with that, and the next frame is estimated
    against the last good frame, so one bad frame never corrupts the ones after it.
    """

    def __init__(self, config: EstimatorConfig | None = None) -> None:
        self.config = config or EstimatorConfig()
        self.reset()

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
        index = self._index
        if self._reference is None:
            shape = np.shape(depth)[:2]
            motion = Motion.identity(shape)
            ok = True
            self._cumulative = Motion.identity(shape)
            self._reference = np.array(depth, copy=True)
        else:
            motion = estimate_motion(self._reference, depth, config=self.config)
            ok = motion.ok
            if ok:
                self._cumulative = self._cumulative.compose(motion)
                self._reference = np.array(depth, copy=True)
        self._index += 1
        out = None if image is None else compensate(image, self._cumulative)
        return StabilizedFrame(out, motion, self._cumulative, ok, index)
