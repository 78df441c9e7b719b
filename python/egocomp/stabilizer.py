"""A stabiliser for a live stream: feed it depth frames (and images) one by one."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _arrays
from .camera import Intrinsics, pair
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
        The inter-frame motion from the last good frame to this one (identity for the first), in
        the depth frames' pixels.
    cumulative : Motion
        The motion from the first frame to this one, in the depth frames' pixels; the image is
        compensated with it (moved to the image's camera first, if the stabiliser has
        intrinsics).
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

    Images on the depth frames' grid (no intrinsics) that are uint8 are aligned with the depth
    (``EstimatorConfig.refine_image``, on by default): each frame is estimated against the
    reference frame and its image. Images of another dtype, or from another camera, are only
    compensated.

    It holds an :class:`Estimator` (:attr:`estimator`), which keeps the buffers and takes each
    reference frame's analysis from the pair before; the warp writes into a new NumPy array, so
    in steady state a frame makes no heap allocation in the Rust core.

    Only arguments that are not depth frames or images at all raise (``TypeError`` /
    ``ValueError``, as for :func:`egocomp.estimate_motion`), and so does an image whose (H, W)
    differs from its depth frame's when the stabiliser has no intrinsics.

    Parameters
    ----------
    config : EstimatorConfig, optional
        The estimator's configuration (the defaults if None).
    depth_intrinsics, image_intrinsics : Intrinsics, optional
        For images from another camera than the depth frames (a colour camera not registered to
        the depth camera): both cameras' intrinsics, or neither. With them, each image is
        compensated with the cumulative motion moved to its camera
        (:meth:`Motion.to_camera`), and may have another (H, W) than the depth frames.
    """

    def __init__(
        self,
        config: EstimatorConfig | None = None,
        *,
        depth_intrinsics: Intrinsics | None = None,
        image_intrinsics: Intrinsics | None = None,
    ) -> None:
        self._cameras = pair(depth_intrinsics, image_intrinsics)
        self.estimator = Estimator(config)
        self.reset()

    @property
    def config(self) -> EstimatorConfig:
        """The estimator's configuration."""
        return self.estimator.config

    @property
    def depth_intrinsics(self) -> Intrinsics | None:
        """The depth camera's intrinsics (None: the images are the depth camera's)."""
        return None if self._cameras is None else self._cameras[0]

    @property
    def image_intrinsics(self) -> Intrinsics | None:
        """The image camera's intrinsics (None: the images are the depth camera's)."""
        return None if self._cameras is None else self._cameras[1]

    def reset(self) -> None:
        """Forget the stream: the next frame becomes the new reference."""
        self._reference: np.ndarray | None = None
        self._reference_image: np.ndarray | None = None
        self._cumulative = Motion.identity()
        self._index = 0

    def _relock(self, frame: np.ndarray, image: np.ndarray | None) -> None:
        """Takes this frame (and its image, if it is aligned) as the reference."""
        self._reference = frame.copy()
        self._reference_image = None if image is None else image.copy()

    def process(self, depth: np.ndarray, image: np.ndarray | None = None) -> StabilizedFrame:
        """Estimate this frame's motion and compensate its image.

        Parameters
        ----------
        depth : ndarray of shape (H, W)
            As for :func:`egocomp.estimate_motion`.
        image : ndarray of shape (H, W) or (H, W, C), optional
            The camera image of the same instant, as for :func:`egocomp.compensate`; of any
            (H, W) if the stabiliser has intrinsics.
        """
        frame = _arrays.depth(depth, "depth")
        _arrays.deep_enough(frame, "depth", self.config.wavelet_levels)
        if image is not None:
            if not isinstance(image, np.ndarray):
                raise TypeError(f"image must be a numpy.ndarray, got {type(image).__name__}")
            if self._cameras is None and image.shape[:2] != frame.shape:
                raise ValueError(f"image must have the depth frame's (H, W) {frame.shape}, got {image.shape}")
            if self._cameras is not None and (image.ndim not in (2, 3) or image.size == 0):
                raise ValueError(f"image must have a non-empty shape (H, W) or (H, W, C), got {image.shape}")
        index = self._index
        # The image the estimate aligns with the depth: a uint8 image on the depth frame's grid.
        aligned = image if self._cameras is None and image is not None and image.dtype == np.uint8 else None
        if self._reference is None:
            motion = Motion.identity(frame.shape)
            self._cumulative = Motion.identity(frame.shape)
            self._relock(frame, aligned)
        elif frame.shape != self._reference.shape or frame.dtype != self._reference.dtype:
            motion = Motion.failed(
                Failure.FRAME_MISMATCH,
                self._reference.shape,
                reason=f"frame {frame.shape} {frame.dtype} differs from the stream's "
                f"{self._reference.shape} {self._reference.dtype}",
            )
        else:
            ref_image = self._reference_image
            both = ref_image is not None and aligned is not None and ref_image.shape == aligned.shape
            motion = self.estimator.estimate(
                self._reference,
                frame,
                prev_image=ref_image if both else None,
                curr_image=aligned if both else None,
            )
            if motion.ok:
                self._cumulative = self._cumulative.compose(motion)
                self._relock(frame, aligned)
            elif motion.failure is Failure.NO_REFERENCE_OBJECTS:
                self._relock(frame, aligned)
        self._index += 1
        # A frame unlike the stream's passes its image through. Without intrinsics the image's
        # (H, W) is the frame's.
        if image is None or frame.shape != self._cumulative.shape:
            out = None if image is None else image.copy()
        else:
            out = compensate(
                image,
                self._cumulative,
                depth_intrinsics=self.depth_intrinsics,
                image_intrinsics=self.image_intrinsics,
            )
        return StabilizedFrame(out, motion, self._cumulative, motion.ok, index)
