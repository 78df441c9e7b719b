"""A pinhole camera's intrinsics: what moves a motion measured in one camera's pixels to another's
(:meth:`egocomp.Motion.to_camera`), for a depth camera that is not registered to the colour camera."""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from . import _arrays


@dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera's intrinsics, in pixels.

    Lens distortion is not modelled: the images are taken to be undistorted. Construction checks
    the values and raises ``TypeError`` for a value that is not a real number and ``ValueError``
    for one out of range, naming the field. NumPy scalars are accepted and stored as ``float``.

    Attributes
    ----------
    fx, fy : float
        The focal lengths along x (columns) and y (rows): finite and > 0.
    cx, cy : float
        The principal point, where the optical axis meets the image: finite, in the coordinates
        of the conventions (integer values at pixel centres, as for OpenCV's camera matrix).
    """

    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        owner = type(self).__name__
        for name in ("fx", "fy", "cx", "cy"):
            value = getattr(self, name)
            if isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_)):
                try:
                    value = float(value)  # NumPy scalars too
                except OverflowError:
                    pass  # an int beyond float64: the check below refuses it as not finite
            positive = name in ("fx", "fy")
            _arrays.number(f"{owner}.{name}", value, low=0.0 if positive else None, low_open=positive)
            object.__setattr__(self, name, value)

    @property
    def matrix(self) -> np.ndarray:
        """The 3×3 float64 camera matrix ``K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def homography(self, rotation: np.ndarray) -> np.ndarray:
        """The 3×3 map ``K R K⁻¹`` between this camera's pixels before and after it turns by the
        rotation R (a point P in the first camera's coordinates is R P in the second's): pixel p of
        the first view sees what pixel ``K R K⁻¹ p`` (homogeneous) of the second shows."""
        k = self.matrix
        return k @ np.asarray(rotation, np.float64) @ np.linalg.inv(k)


PRESETS = {
    "tum-fr1": Intrinsics(517.3, 516.5, 318.6, 255.3),
    "tum-fr2": Intrinsics(520.9, 521.0, 325.1, 249.7),
    "tum-fr3": Intrinsics(535.4, 539.2, 320.1, 247.6),
}
"""The cameras of public RGB-D datasets, by name: the TUM RGB-D benchmark's Kinects of its
freiburg1, 2 and 3 sequences (Sturm et al., IROS 2012, the dataset's "calibrated" colour
intrinsics; its depth images are registered to the colour camera, 640×480)."""


def pair(depth_intrinsics: object, image_intrinsics: object) -> tuple[Intrinsics, Intrinsics] | None:
    """The two cameras of :func:`egocomp.compensate` and :class:`egocomp.Stabilizer`: both
    :class:`Intrinsics`, or neither (``None``: the image is the depth frame's camera)."""
    for name, value in (("depth_intrinsics", depth_intrinsics), ("image_intrinsics", image_intrinsics)):
        if value is not None and not isinstance(value, Intrinsics):
            raise TypeError(f"{name} must be an egocomp.Intrinsics or None, got {type(value).__name__}")
    if depth_intrinsics is None and image_intrinsics is None:
        return None
    if not isinstance(image_intrinsics, Intrinsics):
        raise ValueError("image_intrinsics is missing: give it with depth_intrinsics, or neither")
    if not isinstance(depth_intrinsics, Intrinsics):
        raise ValueError("depth_intrinsics is missing: give it with image_intrinsics, or neither")
    return depth_intrinsics, image_intrinsics
