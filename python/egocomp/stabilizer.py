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
from .trajectory import correction, follow

MODES = ("lock", "smooth")
# VidGear's border names, and the border of egocomp.compensate each means.
BORDER_TYPES = {"black": "constant", "replicate": "replicate", "reflect": "reflect"}


@dataclass(frozen=True)
class StabilizedFrame:
    """What :meth:`Stabilizer.process` gives for one input frame.

    Attributes
    ----------
    image : ndarray or None
        The input image warped onto the virtual camera (None if no image was given, or it was not
        rendered).
    motion : Motion
        The inter-frame motion from the last good frame to this one (identity for the first), in
        the depth frames' pixels.
    cumulative : Motion
        The camera's motion from the first frame to this one (its trajectory), in the depth
        frames' pixels.
    correction : Motion
        What the image was compensated with: the motion from the virtual camera to this frame's
        camera. In ``"lock"`` mode the virtual camera is the first frame's, and this is
        ``cumulative``; in ``"smooth"`` mode it follows the smoothed trajectory. With intrinsics it
        is moved to the image's camera before the warp.
    ok : bool
        Whether this frame's motion was estimated.
    index : int
        The frame's position in the stream, from 0.
    """

    image: np.ndarray | None
    motion: Motion
    cumulative: Motion
    correction: Motion
    ok: bool
    index: int


class Stabilizer:
    """Stabilises a stream frame by frame: one :class:`StabilizedFrame` for every input frame, with
    no latency.

    Two modes:

    - ``"lock"``: the tripod. Every frame is warped onto the first one.
    - ``"smooth"``: the jitter goes and the intended motion stays (a walking robot that turns
      keeps its turn). The trajectory is smoothed causally, by an exponential moving average of
      time constant ``smoothing_radius`` frames (:func:`egocomp.trajectory.smooth_causal`): it uses
      no later frame, never amplifies a shake, and trails a constant pan by ``smoothing_radius``
      frames. For a recording, ``egocomp stabilize`` smooths with a centred filter instead, which
      does not trail.

    The names of the options are VidGear's ``Stabilizer``'s, with the same meaning.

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
      (``Failure.FRAME_MISMATCH``), and its image is returned as it is; the reference stays. So is
      a frame that could not be read (:meth:`skip`, ``Failure.UNREADABLE_FRAME``).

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
    mode : {"lock", "smooth"}
        Lock to the first frame, or follow the smoothed trajectory.
    smoothing_radius : int
        ``"smooth"`` mode's time constant in frames; 0 follows the camera.
    border_type : {"black", "replicate", "reflect"}
        What fills the area the warp uncovers: black, the nearest edge pixel, or the mirror image.
    border_size : int
        Without ``crop_n_zoom``, pixels added on each side of the output (which is then larger
        than the input by that); with it, pixels cropped from each side before zooming back to the
        input's size.
    crop_n_zoom : bool
        Crop ``border_size`` pixels a side and zoom back, hiding the uncovered borders of a
        steady stream (``border_size`` must then be > 0).
    depth_intrinsics, image_intrinsics : Intrinsics, optional
        For images from another camera than the depth frames (a colour camera not registered to
        the depth camera): both cameras' intrinsics, or neither. With them, each image is
        compensated with the correction moved to its camera (:meth:`Motion.to_camera`), and may
        have another (H, W) than the depth frames.
    """

    def __init__(
        self,
        config: EstimatorConfig | None = None,
        *,
        mode: str = "lock",
        smoothing_radius: int = 25,
        border_type: str = "black",
        border_size: int = 0,
        crop_n_zoom: bool = False,
        depth_intrinsics: Intrinsics | None = None,
        image_intrinsics: Intrinsics | None = None,
    ) -> None:
        _arrays.choice("mode", mode, MODES)
        _arrays.integer("smoothing_radius", smoothing_radius, low=0, high=100_000)
        _arrays.choice("border_type", border_type, tuple(BORDER_TYPES))
        _arrays.integer("border_size", border_size, low=0, high=2**20)
        if not isinstance(crop_n_zoom, bool):
            raise TypeError(f"crop_n_zoom must be a bool, got {type(crop_n_zoom).__name__}")
        if crop_n_zoom and border_size == 0:
            raise ValueError("crop_n_zoom crops border_size pixels a side: give border_size > 0")
        self._cameras = pair(depth_intrinsics, image_intrinsics)
        self.mode = mode
        self.smoothing_radius = smoothing_radius
        self.border_type = border_type
        self.border_size = border_size
        self.crop_n_zoom = crop_n_zoom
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
        self._smoothed: np.ndarray | None = None
        self._index = 0

    def _relock(self, frame: np.ndarray, image: np.ndarray | None) -> None:
        """Takes this frame (and its image, if it is aligned) as the reference."""
        self._reference = frame.copy()
        self._reference_image = None if image is None else image.copy()

    def process(self, depth: np.ndarray, image: np.ndarray | None = None, *, render: bool = True) -> StabilizedFrame:
        """Estimate this frame's motion and compensate its image.

        Parameters
        ----------
        depth : ndarray of shape (H, W)
            As for :func:`egocomp.estimate_motion`.
        image : ndarray of shape (H, W) or (H, W, C), optional
            The camera image of the same instant, as for :func:`egocomp.compensate`; of any
            (H, W) if the stabiliser has intrinsics.
        render : bool
            Warp the image (else the result's ``image`` is None, and the image only serves the
            estimate): for a caller that warps later, with :meth:`render`.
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
            return self._held(motion, image)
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
        fix = self._correction()
        out = self.render(image, fix) if image is not None and render else None
        return self._frame(out, motion, fix)

    def stabilize(self, frame: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """VidGear's call: the stabilised ``frame`` of this instant, given its ``depth`` frame too.

        The same as ``process(depth, frame).image``, so a VidGear ``Stabilizer`` user swaps the
        class and passes the depth. Unlike VidGear's, it returns every frame at once (no ``None``
        while a window fills), since the smoothing is causal.
        """
        out = self.process(depth, frame).image
        assert out is not None  # an image was given
        return out

    def clean(self) -> None:
        """VidGear's name for :meth:`reset`."""
        self.reset()

    def skip(self, image: np.ndarray | None = None, *, reason: str = "") -> StabilizedFrame:
        """A frame whose depth could not be read (a missing or corrupt file): not estimated
        (``Failure.UNREADABLE_FRAME``, with ``reason``), its image returned as it is, and the
        stream goes on from the last good frame."""
        shape = self._reference.shape if self._reference is not None else (0, 0)
        return self._held(Motion.failed(Failure.UNREADABLE_FRAME, shape, reason=reason), image)

    def render(
        self, image: np.ndarray, correction: Motion, *, zoom: float | tuple[float, float] | None = None
    ) -> np.ndarray:
        """``image`` compensated with ``correction`` and this stabiliser's borders.

        Parameters
        ----------
        image : ndarray of shape (H, W) or (H, W, C)
            As for :func:`egocomp.compensate`.
        correction : Motion
            In the depth frames' pixels (:attr:`StabilizedFrame.correction`).
        zoom : float or (float, float), optional
            Magnify about the centre by this instead of by ``crop_n_zoom``'s crop (an offline
            caller's crop to the area every frame covers); no ``border_size`` is added then.
        """
        return self._warp(image, correction, zoom, BORDER_TYPES[self.border_type])

    def coverage(
        self, shape: tuple[int, ...], correction: Motion, *, zoom: float | tuple[float, float] | None = None
    ) -> np.ndarray:
        """Which pixels of :meth:`render`'s output show the image (bool, of the output's (H, W)),
        not a border the warp uncovered."""
        ones = np.full(shape[:2], 255, np.uint8)
        return self._warp(ones, correction, zoom, "constant") == 255

    def _warp(
        self, image: np.ndarray, correction: Motion, zoom: float | tuple[float, float] | None, border: str
    ) -> np.ndarray:
        h, w = image.shape[:2]
        pad = 0
        if zoom is None and self.crop_n_zoom:
            b = self.border_size
            if 2 * b >= min(h, w):
                raise ValueError(f"border_size {b} crops the whole {w}x{h} image")
            zoom = (w / (w - 2 * b), h / (h - 2 * b))
        elif zoom is None:
            pad = self.border_size
        return compensate(
            image,
            correction,
            border=border,
            zoom=1.0 if zoom is None else zoom,
            border_size=pad,
            depth_intrinsics=self.depth_intrinsics,
            image_intrinsics=self.image_intrinsics,
        )

    def _correction(self) -> Motion:
        """The cumulative motion's correction in this mode, with the trajectory's new sample."""
        c = self._cumulative
        if self.mode == "lock":
            return c
        value = np.array([c.tx, c.ty, c.rotation_deg])
        self._smoothed = value if self._smoothed is None else follow(self._smoothed, value, self.smoothing_radius)
        return correction(c, self._smoothed)

    def _held(self, motion: Motion, image: np.ndarray | None) -> StabilizedFrame:
        """A frame not estimated whose image passes through as it is."""
        fix = self._correction()
        return self._frame(None if image is None else image.copy(), motion, fix)

    def _frame(self, image: np.ndarray | None, motion: Motion, fix: Motion) -> StabilizedFrame:
        index = self._index
        self._index += 1
        return StabilizedFrame(image, motion, self._cumulative, fix, motion.ok, index)
