"""Stage 8, compensation (section 3.3): warp the current image back onto the previous frame."""

from __future__ import annotations

import numpy as np

from . import _core
from .camera import Intrinsics, pair
from .motion import Motion

_DTYPES = (np.uint8, np.uint16, np.float32, np.float64)
_BORDERS = {"constant": _core.Border.CONSTANT, "replicate": _core.Border.REPLICATE, "reflect": _core.Border.REFLECT}
_INTERPOLATIONS = {"bilinear": _core.Interpolation.BILINEAR, "nearest": _core.Interpolation.NEAREST}


def compensate(
    image: np.ndarray,
    motion: Motion,
    *,
    border: str = "constant",
    fill: float = 0,
    interpolation: str = "bilinear",
    depth_intrinsics: Intrinsics | None = None,
    image_intrinsics: Intrinsics | None = None,
) -> np.ndarray:
    """Undo ``motion`` on ``image``: undo the rotation about the image centre, then the translation.

    The two steps compose into one affine map, applied with one resampling: output pixel p takes
    the input at ``motion.matrix · p``. This agrees with
    ``cv2.warpAffine(image, motion.inverse().matrix, (W, H))`` within one gray level.

    When the image comes from another camera than the depth frames (a colour camera not
    registered to the depth camera), give both cameras' intrinsics: the motion is first moved to
    the image's camera with ``motion.to_camera(depth_intrinsics, image_intrinsics, (H, W))``
    (see :meth:`Motion.to_camera` for the model and what it leaves out), and the image may then
    have another shape than the depth frames.

    Parameters
    ----------
    image : ndarray of shape (H, W) or (H, W, C)
        uint8, uint16, float32 or float64; any memory layout.
    motion : Motion
        How the scene moved from the previous frame to this one. Its ``shape`` must be (H, W), or
        (0, 0) to take the image's; with intrinsics, it is the depth frames' shape.
    border : {"constant", "replicate", "reflect"}
        Samples outside the image: ``fill``, the nearest edge pixel, or the mirror image
        (``cv2.BORDER_REFLECT``: fedcba|abcdef).
    fill : float
        The constant border value (saturated to the dtype).
    interpolation : {"bilinear", "nearest"}
        Bilinear for images; nearest for depth or label images, whose values must not be blended.
    depth_intrinsics, image_intrinsics : Intrinsics, optional
        The camera ``motion`` was measured in and the image's camera: both or neither (giving
        only one is a ``ValueError`` naming the other).

    Returns
    -------
    ndarray
        Same shape and dtype as ``image``.
    """
    if not isinstance(image, np.ndarray):
        raise TypeError(f"image must be a numpy.ndarray, got {type(image).__name__}")
    if not isinstance(motion, Motion):
        raise TypeError(f"motion must be an egocomp.Motion, got {type(motion).__name__}")
    if image.dtype.type not in _DTYPES:
        raise TypeError(f"image must have dtype uint8, uint16, float32 or float64, got {image.dtype}")
    if image.ndim not in (2, 3):
        raise ValueError(f"image must have shape (H, W) or (H, W, C), got {image.shape}")
    values = (motion.rotation_deg, motion.tx, motion.ty)
    if not all(isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) for v in values):
        raise TypeError(f"motion's rotation_deg, tx and ty must be real numbers, got {values!r}")
    finite = all(np.isfinite(np.array(values, np.float64)))
    if not finite:
        raise ValueError(
            f"motion must be finite, got rotation_deg={motion.rotation_deg}, tx={motion.tx}, ty={motion.ty}"
        )
    if isinstance(fill, bool) or not isinstance(fill, (int, float, np.integer, np.floating)):
        raise TypeError(f"fill must be a real number, got {type(fill).__name__}")
    try:
        fill = float(fill)  # saturated to the dtype by the core
    except OverflowError:
        raise ValueError(f"fill must fit a float64, got {fill}") from None
    if image.size == 0:
        raise ValueError(f"image must not be empty, got shape {image.shape}")
    cameras = pair(depth_intrinsics, image_intrinsics)
    if cameras is None and motion.shape not in ((0, 0), image.shape[:2]):
        raise ValueError(f"motion is for frames of shape {motion.shape}, image has {image.shape[:2]}")
    if not isinstance(border, str) or border not in _BORDERS:
        raise ValueError(f"border must be 'constant', 'replicate' or 'reflect', got {border!r}")
    if not isinstance(interpolation, str) or interpolation not in _INTERPOLATIONS:
        raise ValueError(f"interpolation must be 'bilinear' or 'nearest', got {interpolation!r}")
    if cameras is not None:
        motion = motion.to_camera(*cameras, image.shape[:2])
    m = Motion(motion.rotation_deg, motion.tx, motion.ty, shape=image.shape[:2]).matrix
    a = image if image.dtype.isnative else image.astype(image.dtype.newbyteorder("="))
    out = _core.warp(
        a if a.ndim == 3 else a[:, :, None], m.tolist(), _BORDERS[border], fill, _INTERPOLATIONS[interpolation]
    )
    return out if image.ndim == 3 else out[:, :, 0]
