"""Stage 8, compensation (section 3.3): warp the current image back onto the previous frame."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from . import _core
from ._arrays import integer
from .camera import Intrinsics, pair
from .motion import Motion, rigid_rows

_DTYPES = (np.uint8, np.uint16, np.float32, np.float64)
_BORDERS = {"constant": _core.Border.CONSTANT, "replicate": _core.Border.REPLICATE, "reflect": _core.Border.REFLECT}
# np.pad's names for the borders; "symmetric" is cv2.BORDER_REFLECT's fedcba|abcdef.
_PADS = {"constant": "constant", "replicate": "edge", "reflect": "symmetric"}
_INTERPOLATIONS = {"bilinear": _core.Interpolation.BILINEAR, "nearest": _core.Interpolation.NEAREST}
MODELS = ("in-plane", "rotation")
"""The motion models :func:`compensate` undoes: the paper's in-plane rotation and translation, or
the camera's 3-D rotation (from :attr:`Motion.pose`), rendered by its homography as a gimbal would."""


def compensate(
    image: np.ndarray,
    motion: Motion,
    *,
    border: str = "constant",
    fill: float = 0,
    interpolation: str = "bilinear",
    zoom: float | tuple[float, float] = 1.0,
    border_size: int = 0,
    depth_intrinsics: Intrinsics | None = None,
    image_intrinsics: Intrinsics | None = None,
    model: str = "in-plane",
) -> np.ndarray:
    """Undo ``motion`` on ``image``: undo the rotation about the image centre, then the translation.

    The two steps compose into one affine map, applied with one resampling: output pixel p takes
    the input at ``motion.matrix · p``. This agrees with
    ``cv2.warpAffine(image, motion.inverse().matrix, (W, H))`` within one gray level.

    With ``model="rotation"`` it undoes the camera's 3-D rotation R of ``motion.pose`` instead, as
    a gimbal would: output pixel p takes the input at ``K R K⁻¹ · p`` (homogeneous), so the image
    is warped by the homography ``K R⁻¹ K⁻¹``, with K the image camera's intrinsics. This agrees
    with ``cv2.warpPerspective(image, K R⁻¹ K⁻¹, (W, H))`` within one gray level. The pose's
    translation is left in the image.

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
    zoom : float or (float, float)
        After undoing the motion, magnify about the image centre by this (x and y factors, or
        one for both), > 0: above 1 it crops the borders the motion uncovered and keeps the size.
    border_size : int
        Pixels added on each side of the output, filled as ``border`` says: the output is
        (H + 2·border_size, W + 2·border_size), with the image centred in it.
    depth_intrinsics, image_intrinsics : Intrinsics, optional
        The camera ``motion`` was measured in and the image's camera: both or neither (giving
        only one is a ``ValueError`` naming the other). With ``model="rotation"`` at least one:
        K is ``image_intrinsics``, or ``depth_intrinsics`` when the image is the depth camera's
        (the two cameras turn together, so the rotation is the same in both).
    model : {"in-plane", "rotation"}
        Undo the in-plane motion, or the pose's rotation (:data:`MODELS`).

    Returns
    -------
    ndarray
        The dtype of ``image``; its shape, or larger by ``border_size`` on each side.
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
    if not all(math.isfinite(float(v)) for v in values):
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
    if not isinstance(model, str) or model not in MODELS:
        raise ValueError(f"model must be 'in-plane' or 'rotation', got {model!r}")
    if model == "rotation":
        camera = _rotation_camera(motion, depth_intrinsics, image_intrinsics)
        cameras = None
    else:
        cameras = pair(depth_intrinsics, image_intrinsics)
    if cameras is None and motion.shape not in ((0, 0), image.shape[:2]):
        raise ValueError(f"motion is for frames of shape {motion.shape}, image has {image.shape[:2]}")
    if not isinstance(border, str) or border not in _BORDERS:
        raise ValueError(f"border must be 'constant', 'replicate' or 'reflect', got {border!r}")
    if not isinstance(interpolation, str) or interpolation not in _INTERPOLATIONS:
        raise ValueError(f"interpolation must be 'bilinear' or 'nearest', got {interpolation!r}")
    zx, zy = _zoom(zoom)
    integer("border_size", border_size, low=0, high=2**20)
    if cameras is not None:
        motion = motion.to_camera(*cameras, image.shape[:2])
    a = image if image.dtype.isnative else image.astype(image.dtype.newbyteorder("="))
    if border_size:
        # Padding about the centre keeps the centre the rotation turns about.
        pad = ((border_size, border_size), (border_size, border_size)) + ((0, 0),) * (a.ndim - 2)
        if border == "constant":
            info = np.iinfo(a.dtype) if a.dtype.kind == "u" else None
            value = a.dtype.type(min(max(fill, info.min), info.max) if info else fill)  # saturated, as the core
            a = np.pad(a, pad, mode="constant", constant_values=value)
        else:
            a = np.pad(a, pad, mode=_PADS[border])  # type: ignore[call-overload]
    if model == "rotation":
        # In the padded frame, pixel p is the image's p − b: T(b) · K R K⁻¹ · T(−b).
        shift = np.eye(3)
        shift[:2, 2] = border_size
        m = (shift @ camera.homography(motion.pose[:3, :3]) @ np.linalg.inv(shift)).tolist()  # type: ignore[index]
    else:
        m = rigid_rows(motion.rotation_deg, motion.tx, motion.ty, a.shape[:2]) + [[0.0, 0.0, 1.0]]
    if (zx, zy) != (1.0, 1.0):
        # Output p shows the unzoomed output at c + D(p − c), D = diag(1/zx, 1/zy), which the
        # motion's map then samples: M·[[D, (I − D)c], [0, 1]].
        h, w = a.shape[:2]
        c = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
        magnify = np.diag([1.0 / zx, 1.0 / zy, 1.0])
        magnify[:2, 2] = c - magnify[:2, :2] @ c
        m = (np.array(m) @ magnify).tolist()
    out = _core.warp(a if a.ndim == 3 else a[:, :, None], m, _BORDERS[border], fill, _INTERPOLATIONS[interpolation])
    return out if image.ndim == 3 else out[:, :, 0]


def _rotation_camera(motion: Motion, depth_intrinsics: object, image_intrinsics: object) -> Intrinsics:
    """The camera whose rotation :func:`compensate` undoes with ``model="rotation"``."""
    for name, value in (("depth_intrinsics", depth_intrinsics), ("image_intrinsics", image_intrinsics)):
        if value is not None and not isinstance(value, Intrinsics):
            raise TypeError(f"{name} must be an egocomp.Intrinsics or None, got {type(value).__name__}")
    camera = image_intrinsics if image_intrinsics is not None else depth_intrinsics
    if not isinstance(camera, Intrinsics):
        raise ValueError("model='rotation' needs the camera's intrinsics: give image_intrinsics or depth_intrinsics")
    if motion.pose is None:
        raise ValueError(
            "model='rotation' undoes the motion's pose, and motion.pose is None: estimate it with intrinsics"
        )
    return camera


def _zoom(zoom: object) -> tuple[float, float]:
    """``zoom`` as (x, y) factors, each finite and > 0."""
    values = zoom if isinstance(zoom, tuple) else (zoom, zoom)
    if len(values) != 2 or not all(
        isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) for v in values
    ):
        raise TypeError(f"zoom must be a real number or a pair of them, got {zoom!r}")
    zx, zy = (float(v) for v in values)
    if not (math.isfinite(zx) and math.isfinite(zy) and zx > 0 and zy > 0):
        raise ValueError(f"zoom must be finite and > 0, got {zoom!r}")
    return zx, zy


MAX_COVERING_ZOOM = 2.0
"""The most :func:`covering_zoom` magnifies: beyond it a crop would keep too little of the frame
(a quarter), so a frame that moved that far keeps some border instead."""


def covering_zoom(motions: Sequence[Motion], shape: tuple[int, int]) -> float:
    """The least zoom about the centre after which every one of ``motions``' compensated frames
    covers the whole output: the crop to the area all frames share, at the frame's size and aspect.

    Compensating with motion M, output pixel p samples the input at ``M·(c + (p − c)/z)``; the
    output is covered when its four corners sample inside the input, which bounds 1/z linearly for
    each corner and axis.

    Parameters
    ----------
    motions : sequence of Motion
        Each frame's compensation (for frames of ``shape``).
    shape : (int, int)
        (H, W).

    Returns
    -------
    float
        In [1, :data:`MAX_COVERING_ZOOM`].
    """
    h, w = shape
    half = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    corners = np.array([[sx, sy] for sx in (-1, 1) for sy in (-1, 1)]) * half
    inverse_zoom = 1.0
    for motion in motions:
        m = np.array(rigid_rows(motion.rotation_deg, motion.tx, motion.ty, (h, w)))
        offset = m[:, :2] @ half + m[:, 2] - half  # where the centre samples, from the centre
        for u in corners @ m[:, :2].T:
            for axis in (0, 1):
                if abs(u[axis]) > 1e-12:
                    inverse_zoom = min(
                        inverse_zoom, (half[axis] - math.copysign(1, u[axis]) * offset[axis]) / abs(u[axis])
                    )
    return float(1.0 / max(inverse_zoom, 1.0 / MAX_COVERING_ZOOM))
