"""The paper's estimator (section 2): an :class:`Estimator` that holds a stream's state, and the
conveniences for one pair (:func:`estimate_motion`) and a recorded sequence
(:func:`estimate_sequence`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from . import _arrays, _core
from .camera import Intrinsics
from .config import EstimatorConfig
from .motion import Motion, from_core


class Estimator:
    """The ego-motion estimator of one stream.

    It holds its configuration and the buffers of every stage, so that once they have grown to
    the frames' size an estimate allocates nothing in the core. With ``reuse`` (the default) it
    also keeps the last pair's frames: in a stream each pair's previous frame is the last pair's
    current one, and for uint8 disparity frames without masks that frame's levels (and, when they
    were cut by its own thresholds, its segmentation) are taken from the call before instead of
    being made again; a frame halved to the working resolution (``max_pixels``), of any dtype and
    without a mask, is not halved again. The result is the same to the bit. :attr:`reused` tells
    whether the last estimate took levels again.

    What it keeps: about 20 bytes a pixel of the largest frame it has seen (about 40 with
    ``refine``), and with ``reuse`` a copy of the last pair's two uint8 frames, or of a halved
    pair's current frame. :meth:`reset`
    frees it all. Calls from several threads on one estimator take turns; give each thread its
    own for parallel work. An estimator pickles as its configuration (its buffers start empty
    where it arrives).

    Parameters
    ----------
    config : EstimatorConfig, optional
        The parameters; ``EstimatorConfig()`` if omitted.
    reuse : bool
        Keep the last pair's frames to take their analysis again.
    intrinsics : Intrinsics, optional
        The depth camera's. With them each estimate is the camera's 6-DoF motion
        (:attr:`Motion.pose`), aligned in the core on the range frames (and their images, when
        given): a dense coarse-to-fine Gauss–Newton alignment on inverse range and intensity with
        robust weights, after DVO (Kerl, Sturm & Cremers, ICRA 2013), started from the identity
        and, in a stream with ``refine_prior``, the last pair's pose; the in-plane estimate,
        lifted to a pose (``EstimatorConfig.pose_lift``), is made and tried as a start too where
        there is no last pose, or where the alignment failed or went farther from its start than
        it can be trusted to reach. The in-plane fields of the motion are the
        pose's projection, made as the ground truth's is (``docs/conventions.md``, "Pose"), and
        ``refine_never_worse`` refuses a pose that aligns the frames worse than the identity
        (with images, one that makes either the range or the image worse). The frames must be
        range (uint16 or float). Without them (the default) the estimate is the in-plane one.

    Examples
    --------
    A stream, pair by pair::

        estimator = egocomp.Estimator()
        for prev_depth, curr_depth in zip(frames, frames[1:]):
            motion = estimator.estimate(prev_depth, curr_depth)
    """

    def __init__(
        self, config: EstimatorConfig | None = None, *, reuse: bool = True, intrinsics: Intrinsics | None = None
    ) -> None:
        if not isinstance(reuse, bool):
            raise TypeError(f"reuse must be a bool, got {type(reuse).__name__}")
        self._config = _arrays.config(config)
        self._intrinsics = _intrinsics(intrinsics)
        self._core = _core.Estimator(self._config._core_config(), reuse, self._intrinsics)

    @property
    def config(self) -> EstimatorConfig:
        """The configuration."""
        return self._config

    @property
    def intrinsics(self) -> Intrinsics | None:
        """The depth camera's intrinsics (None: the estimate is the in-plane one)."""
        return self._intrinsics

    @property
    def reuse(self) -> bool:
        """Whether it keeps the last pair's frames to take their analysis again."""
        return self._core.reuse

    @property
    def reused(self) -> bool:
        """Whether the last estimate took its previous frame's analysis from the call before."""
        return self._core.reused

    def reset(self) -> None:
        """Forget the frames and free every buffer."""
        self._core.reset()

    def estimate(
        self,
        prev_depth: np.ndarray,
        curr_depth: np.ndarray,
        *,
        prev_mask: np.ndarray | None = None,
        curr_mask: np.ndarray | None = None,
        prev_image: np.ndarray | None = None,
        curr_image: np.ndarray | None = None,
    ) -> Motion:
        """Estimate how the scene moved from ``prev_depth`` to ``curr_depth``.

        Parameters
        ----------
        prev_depth, curr_depth : ndarray of shape (H, W)
            Depth frames of one shape and dtype: uint8 disparity (brighter = nearer), uint16
            range, or float range in metres (``config.depth_kind`` overrides); the other integer
            dtypes are range and float16 is widened. 0 (integer) and NaN/±inf (float) are invalid
            and take part in nothing. Both frames take levels over their joint valid range.
        prev_mask, curr_mask : ndarray of shape (H, W), bool, optional
            False marks further invalid pixels (of the images too).
        prev_image, curr_image : ndarray of shape (H, W) or (H, W, C), uint8, optional
            The camera images of the two instants, registered to the depth frames (on their pixel
            grid): both or neither. With ``config.refine_image`` (the default) the alignment
            adds their intensity, the mean of their channels (so RGB and BGR give the same).

        Returns
        -------
        Motion
            With a ``failure`` and the identity when the pair cannot be estimated (no object
            wholly in view and no alignment that carries, a frame without edges, a motion that
            aligns the frames worse than the identity). That is not an exception.

        Raises
        ------
        TypeError
            A frame or mask of the wrong type or dtype.
        ValueError
            Frames of different shapes or dtypes, masks or images of another (H, W), one image
            without the other, frames smaller than ``2**config.wavelet_levels``, or, with
            intrinsics, disparity frames.
        """
        prev, curr, pm, cm = _pair(prev_depth, curr_depth, prev_mask, curr_mask, self._config)
        images = _arrays.images(prev_image, curr_image, prev.shape)
        return from_core(self._core.estimate(prev, curr, pm, cm, images), prev.shape)

    def __reduce__(self) -> tuple[Any, ...]:
        return (_rebuild, (self._config, self.reuse, self._intrinsics))

    def __repr__(self) -> str:
        return f"Estimator(config={self._config!r}, reuse={self.reuse}, intrinsics={self._intrinsics!r})"


def _rebuild(config: EstimatorConfig, reuse: bool, intrinsics: Intrinsics | None = None) -> Estimator:
    return Estimator(config, reuse=reuse, intrinsics=intrinsics)


def _intrinsics(value: object) -> Intrinsics | None:
    """The ``intrinsics`` argument, checked: an :class:`Intrinsics` or None."""
    if value is not None and not isinstance(value, Intrinsics):
        raise TypeError(f"intrinsics must be an egocomp.Intrinsics or None, got {type(value).__name__}")
    return value


def _pair(
    prev_depth: object, curr_depth: object, prev_mask: object, curr_mask: object, config: EstimatorConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
    """The checked arrays of one pair."""
    prev = _arrays.depth(prev_depth, "prev_depth")
    curr = _arrays.depth(curr_depth, "curr_depth")
    _arrays.same_frames(prev, curr, "prev_depth and curr_depth")
    _arrays.deep_enough(prev, "prev_depth", config.wavelet_levels)
    pm = _arrays.mask(prev_mask, "prev_mask", prev.shape)
    cm = _arrays.mask(curr_mask, "curr_mask", curr.shape)
    return prev, curr, pm, cm


def estimate_motion(
    prev_depth: np.ndarray,
    curr_depth: np.ndarray,
    *,
    config: EstimatorConfig | None = None,
    prev_mask: np.ndarray | None = None,
    curr_mask: np.ndarray | None = None,
    prev_image: np.ndarray | None = None,
    curr_image: np.ndarray | None = None,
    intrinsics: Intrinsics | None = None,
) -> Motion:
    """Estimate how the scene moved from ``prev_depth`` to ``curr_depth``: one pair, no state.

    The arguments, result and errors are those of :meth:`Estimator.estimate`, and ``intrinsics``
    (the depth camera's) makes the estimate the 6-DoF one, as :class:`Estimator`'s do. Nothing of the pair
    is kept: the calling thread keeps only the estimate's buffers for its next call (for frames
    of up to 2**19 pixels, so at most about 10 MB a thread, 20 MB with ``refine``), because
    making them anew costs more than the estimate at 640×480. For a stream, an
    :class:`Estimator` of your own is faster: it also takes each frame's analysis from the pair
    before.
    """
    config = _arrays.config(config)
    camera = _intrinsics(intrinsics)
    prev, curr, pm, cm = _pair(prev_depth, curr_depth, prev_mask, curr_mask, config)
    images = _arrays.images(prev_image, curr_image, prev.shape)
    core = _core.estimate_motion(prev, curr, config._core_config(), pm, cm, images, camera)
    return from_core(core, prev.shape)


def estimate_sequence(
    depth_frames: Sequence[np.ndarray] | np.ndarray, *, config: EstimatorConfig | None = None
) -> list[Motion]:
    """The N − 1 inter-frame motions of a sequence of depth frames.

    The pairs run in parallel (rayon, with the GIL released) when there are at least
    ``config.parallel_threshold`` of them, each share of consecutive pairs on an
    :class:`Estimator` of its own that is freed at the end; the result is identical to
    estimating each pair with :func:`estimate_motion`. Thread count: ``RAYON_NUM_THREADS``.

    Parameters
    ----------
    depth_frames : sequence of ndarray of shape (H, W), or ndarray of shape (N, H, W)
        All of one shape and dtype.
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
        _arrays.deep_enough(frames[0], "depth_frames[0]", config.wavelet_levels)
    if len(frames) < 2:
        return []
    shape = frames[0].shape
    return [from_core(m, shape) for m in _core.estimate_sequence(frames, config._core_config())]
