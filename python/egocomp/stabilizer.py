"""A stabiliser for a live stream: feed it depth frames (and images) one by one."""

from __future__ import annotations

import dataclasses
from collections import deque
from dataclasses import dataclass

import numpy as np

from . import _arrays
from . import trajectory as paths
from .camera import Intrinsics, pair
from .compensation import MODELS, compensate
from .config import EstimatorConfig
from .estimator import Estimator
from .motion import Failure, Motion

# The modes a name gives (each a trajectory.Mode); "smooth" takes smoothing_radius.
MODES = ("live", "smooth", "lock")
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
        camera. In lock mode the virtual camera is the first frame's, and this is ``cumulative``;
        otherwise it follows the smoothed trajectory. With intrinsics it is moved to the image's
        camera before the warp.
    zoom : float
        The magnification about the centre the image was shown with (the mode's crop window; 1
        for the whole frame).
    ok : bool
        Whether this frame's motion was estimated.
    index : int
        The frame's position in the stream, from 0.
    """

    image: np.ndarray | None
    motion: Motion
    cumulative: Motion
    correction: Motion
    zoom: float
    ok: bool
    index: int


@dataclass
class _Pending:
    """A frame whose correction is not yet decided."""

    image: np.ndarray | None
    motion: Motion
    cumulative: Motion
    warped: bool  # compensated when rendered (not a frame passed through as it is)
    index: int


class Stabilizer:
    """Stabilises a stream frame by frame: one :class:`StabilizedFrame` for every input frame, in
    order, at most :attr:`latency` frames after it came in.

    The mode is a :mod:`egocomp.trajectory` mode, or one of these names:

    - ``"live"`` (the default): the L1-optimal camera path as a receding horizon
      (:func:`egocomp.trajectory.live`): a crop window of 80 % of each side that never shows a
      border, each frame out 15 frames (half a second at 30 fps) after it came in.
    - ``"smooth"``: the causal exponential average of time constant ``smoothing_radius``
      (:class:`egocomp.trajectory.Causal`), with no latency; it trails a constant pan by
      ``smoothing_radius`` frames, and shows the whole frame, borders included. ``Causal(radius,
      crop=0.8)`` keeps it inside a crop window instead.
    - ``"lock"``: the tripod (:class:`egocomp.trajectory.Lock`). Every frame is warped onto the
      first one, with no latency.

    :meth:`process` returns the oldest frame whose correction is decided, or None while the first
    :attr:`latency` frames are in (none in lock or causal mode); :meth:`finish` returns the frames
    still held at the end of the stream. The names of the options are VidGear's ``Stabilizer``'s,
    with the same meaning.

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
    in steady state a frame makes no heap allocation in the Rust core. A mode with latency holds a
    copy of each image until its frame is returned.

    Only arguments that are not depth frames or images at all raise (``TypeError`` /
    ``ValueError``, as for :func:`egocomp.estimate_motion`), and so does an image whose (H, W)
    differs from its depth frame's when the stabiliser has no intrinsics.

    Parameters
    ----------
    config : EstimatorConfig, optional
        The estimator's configuration (the defaults if None).
    mode : trajectory.Mode or {"live", "smooth", "lock"}
        How the virtual camera follows the real one.
    smoothing_radius : int
        ``"smooth"`` mode's time constant in frames; 0 follows the camera.
    border_type : {"black", "replicate", "reflect"}
        What fills the area the warp uncovers: black, the nearest edge pixel, or the mirror image.
    border_size : int
        Without ``crop_n_zoom``, pixels added on each side of the output (which is then larger
        than the input by that); with it, pixels cropped from each side before zooming back to the
        input's size. A mode with a crop window zooms by it instead.
    crop_n_zoom : bool
        Crop ``border_size`` pixels a side and zoom back, hiding the uncovered borders of a
        steady stream (``border_size`` must then be > 0).
    depth_intrinsics, image_intrinsics : Intrinsics, optional
        For images from another camera than the depth frames (a colour camera not registered to
        the depth camera): both cameras' intrinsics, or neither. With them, each image is
        compensated with the correction moved to its camera (:meth:`Motion.to_camera`), and may
        have another (H, W) than the depth frames.
    intrinsics : Intrinsics, optional
        The depth camera's intrinsics for the estimate: with them each frame's motion is the
        6-DoF odometry's (:class:`Estimator`'s ``intrinsics``). It is the camera of
        ``depth_intrinsics`` too, which defaults to it: with ``image_intrinsics``, ``intrinsics``
        alone is enough, and given both they must be equal. ``depth_intrinsics`` alone only moves
        the correction between the cameras, and the estimate stays the in-plane one.
    model : {"in-plane", "rotation"}
        What the virtual camera smooths and the warp undoes: the paper's in-plane motion, or,
        given ``intrinsics``, the camera's 3-D rotation as a gimbal would (the rotations of the
        6-DoF poses smoothed on SO(3) by the mode, each frame rendered by the homography of its
        correction, :func:`egocomp.compensate`'s ``model="rotation"``). The rotation's crop window
        is kept inside the depth camera's frame.
    """

    def __init__(
        self,
        config: EstimatorConfig | None = None,
        *,
        mode: paths.Mode | str = "live",
        smoothing_radius: int = 25,
        border_type: str = "black",
        border_size: int = 0,
        crop_n_zoom: bool = False,
        depth_intrinsics: Intrinsics | None = None,
        image_intrinsics: Intrinsics | None = None,
        intrinsics: Intrinsics | None = None,
        model: str = "in-plane",
    ) -> None:
        _arrays.integer("smoothing_radius", smoothing_radius, low=0, high=100_000)
        _arrays.choice("model", model, MODELS)
        if model == "rotation" and intrinsics is None:
            raise ValueError(
                "model='rotation' smooths the camera's 3-D rotation, which the estimate gives only with the "
                "depth camera's intrinsics: give intrinsics"
            )
        if not isinstance(mode, paths.Mode):
            _arrays.choice("mode", mode, MODES)
            mode = {"live": paths.live(), "smooth": paths.Causal(smoothing_radius), "lock": paths.Lock()}[mode]
        _arrays.choice("border_type", border_type, tuple(BORDER_TYPES))
        _arrays.integer("border_size", border_size, low=0, high=2**20)
        if not isinstance(crop_n_zoom, bool):
            raise TypeError(f"crop_n_zoom must be a bool, got {type(crop_n_zoom).__name__}")
        if crop_n_zoom and border_size == 0:
            raise ValueError("crop_n_zoom crops border_size pixels a side: give border_size > 0")
        if intrinsics is not None and not isinstance(intrinsics, Intrinsics):
            raise TypeError(f"intrinsics must be an egocomp.Intrinsics or None, got {type(intrinsics).__name__}")
        if intrinsics is not None and depth_intrinsics is not None and intrinsics != depth_intrinsics:
            raise ValueError(
                f"intrinsics {intrinsics} and depth_intrinsics {depth_intrinsics} are both the depth camera's: "
                "give one, or equal ones"
            )
        if depth_intrinsics is None and image_intrinsics is not None:
            depth_intrinsics = intrinsics
        self._cameras = pair(depth_intrinsics, image_intrinsics)
        self.mode = mode
        self.border_type = border_type
        self.border_size = border_size
        self.crop_n_zoom = crop_n_zoom
        self.model = model
        self.estimator = Estimator(config, intrinsics=intrinsics)
        self.reset()

    @property
    def config(self) -> EstimatorConfig:
        """The estimator's configuration."""
        return self.estimator.config

    @property
    def latency(self) -> int:
        """The most frames after its own that a frame is returned (the mode's)."""
        return self.mode.latency

    @property
    def depth_intrinsics(self) -> Intrinsics | None:
        """The depth camera's intrinsics (None: the images are the depth camera's)."""
        return None if self._cameras is None else self._cameras[0]

    @property
    def image_intrinsics(self) -> Intrinsics | None:
        """The image camera's intrinsics (None: the images are the depth camera's)."""
        return None if self._cameras is None else self._cameras[1]

    def reset(self) -> None:
        """Forget the stream: the next frame becomes the new reference. Frames not yet returned are
        dropped (:meth:`finish` returns them)."""
        self._reference: np.ndarray | None = None
        self._reference_image: np.ndarray | None = None
        self._cumulative = Motion.identity()
        self._smoother: paths.Smoother | None = None
        self._pending: deque[_Pending] = deque()
        self._ready: deque[StabilizedFrame] = deque()
        self._render = True
        self._index = 0

    def _relock(self, frame: np.ndarray, image: np.ndarray | None) -> None:
        """Takes this frame (and its image, if it is aligned) as the reference."""
        self._reference = frame.copy()
        self._reference_image = None if image is None else image.copy()

    def process(
        self, depth: np.ndarray, image: np.ndarray | None = None, *, render: bool = True
    ) -> StabilizedFrame | None:
        """Estimate this frame's motion; return the oldest frame now decided, compensated.

        Parameters
        ----------
        depth : ndarray of shape (H, W)
            As for :func:`egocomp.estimate_motion`.
        image : ndarray of shape (H, W) or (H, W, C), optional
            The camera image of the same instant, as for :func:`egocomp.compensate`; of any
            (H, W) if the stabiliser has intrinsics.
        render : bool
            Warp the images (else the results' ``image`` is None, and the image only serves the
            estimate): for a caller that warps later, with :meth:`render`.

        Returns
        -------
        StabilizedFrame or None
            The frame :attr:`latency` frames back (this one, with no latency), or None while the
            first frames are in.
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
        self._render = render
        # The image the estimate aligns with the depth: a uint8 image on the depth frame's grid.
        aligned = image if self._cameras is None and image is not None and image.dtype == np.uint8 else None
        if self._reference is None:
            motion = Motion.identity(frame.shape)
            # With intrinsics the cumulative motion carries the camera's pose from the first frame.
            self._cumulative = Motion(
                0.0, 0.0, 0.0, shape=frame.shape, pose=None if self.estimator.intrinsics is None else np.eye(4)
            )
            self._relock(frame, aligned)
        elif frame.shape != self._reference.shape or frame.dtype != self._reference.dtype:
            motion = Motion.failed(
                Failure.FRAME_MISMATCH,
                self._reference.shape,
                reason=f"frame {frame.shape} {frame.dtype} differs from the stream's "
                f"{self._reference.shape} {self._reference.dtype}",
            )
            return self._push(motion, image, warped=False)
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
                step = motion if motion.pose is not None or self.model == "in-plane" else _still(motion)
                self._cumulative = self._cumulative.compose(step)
                self._relock(frame, aligned)
            elif motion.failure is Failure.NO_REFERENCE_OBJECTS:
                self._relock(frame, aligned)
        return self._push(motion, image, warped=True)

    def finish(self) -> list[StabilizedFrame]:
        """The frames still held, in order, at the end of the stream; the stabiliser then starts a
        new stream."""
        if self._smoother is not None:
            self._decide(self._smoother.finish())
        out = list(self._ready)
        self.reset()
        return out

    def stabilize(self, frame: np.ndarray, depth: np.ndarray) -> np.ndarray | None:
        """VidGear's call: the stabilised frame :attr:`latency` frames back, given this instant's
        ``frame`` and its ``depth`` frame, or None while the first frames are in.

        The same as ``process(depth, frame).image``, so a VidGear ``Stabilizer`` user swaps the
        class and passes the depth.
        """
        out = self.process(depth, frame)
        return None if out is None else out.image

    def clean(self) -> None:
        """VidGear's name for :meth:`reset`."""
        self.reset()

    def skip(self, image: np.ndarray | None = None, *, reason: str = "") -> StabilizedFrame | None:
        """A frame whose depth could not be read (a missing or corrupt file): not estimated
        (``Failure.UNREADABLE_FRAME``, with ``reason``), its image returned as it is, and the
        stream goes on from the last good frame. Returns as :meth:`process` does."""
        shape = self._reference.shape if self._reference is not None else (0, 0)
        return self._push(Motion.failed(Failure.UNREADABLE_FRAME, shape, reason=reason), image, warped=False)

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
            Magnify about the centre by this instead of by ``crop_n_zoom``'s crop (the mode's crop
            window, :attr:`StabilizedFrame.zoom`, or an offline caller's crop); no ``border_size``
            is added then.
        """
        return self._warp(image, correction, zoom, BORDER_TYPES[self.border_type])

    def coverage(
        self, shape: tuple[int, ...], correction: Motion, *, zoom: float | tuple[float, float] | None = None
    ) -> np.ndarray:
        """Which pixels of :meth:`render`'s output show the image (bool, of the output's (H, W)),
        not a border the warp uncovered."""
        if (
            self._cameras is None
            and self.model == "in-plane"
            and self.border_size == 0
            and not isinstance(zoom, tuple)
            and paths.uncovered(correction, (shape[0], shape[1]), 1.0 if zoom is None else zoom) == 0.0
        ):
            return np.ones(shape[:2], bool)  # every output pixel samples inside the frame: no warp needed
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
            depth_intrinsics=self.depth_intrinsics if self.model == "in-plane" else self.estimator.intrinsics,
            image_intrinsics=self.image_intrinsics,
            model=self.model,
        )

    def _push(self, motion: Motion, image: np.ndarray | None, *, warped: bool) -> StabilizedFrame | None:
        """The frame into the smoother; the oldest frame decided out."""
        if self._smoother is None and motion.shape == (0, 0):
            # Not a frame of the stream yet (an unreadable first frame): nothing to smooth or wait for.
            index = self._index
            self._index += 1
            fix = Motion.identity()
            return StabilizedFrame(None if image is None else image.copy(), motion, fix, fix, 1.0, False, index)
        if self._smoother is None:
            camera = self.estimator.intrinsics if self.model == "rotation" else None
            self._smoother = self.mode.smoother(motion.shape, camera)
        # Only a frame to be rendered needs its image kept until it is decided (copied, as the
        # caller may reuse its buffer); with render=False the caller holds its own pictures.
        if image is None or not self._render:
            held = None
        else:
            held = image if self.latency == 0 else image.copy()
        self._pending.append(_Pending(held, motion, self._cumulative, warped, self._index))
        self._index += 1
        self._decide(self._smoother.push(self._cumulative))
        return self._ready.popleft() if self._ready else None

    def _decide(self, fixes: list[Motion]) -> None:
        """The frames these corrections decide, rendered, to be returned in order."""
        assert self._smoother is not None
        zoom = self._smoother.zoom
        for fix in fixes:
            p = self._pending.popleft()
            if p.image is None or not self._render:
                out = None
            elif p.warped:
                out = self.render(p.image, fix, zoom=None if zoom == 1.0 else zoom)
            else:
                out = p.image.copy()
            self._ready.append(StabilizedFrame(out, p.motion, p.cumulative, fix, zoom, p.motion.ok, p.index))


def _still(motion: Motion) -> Motion:
    """``motion`` with the pose of a camera that did not turn: for an estimate without one (its
    rotation unknown), so that the cumulative rotation holds."""
    return dataclasses.replace(motion, pose=np.eye(4))
