"""How the scene moved between two depth frames (CONVENTIONS, "Motion"), and why a pair could
not be estimated (:class:`Failure`)."""

from __future__ import annotations

import enum
import math
from dataclasses import KW_ONLY, dataclass

import numpy as np

from . import _core


class Failure(enum.Enum):
    """Why a pair of frames could not be estimated; its value is the text of ``Motion.reason``.

    The core reports every member but ``FRAME_MISMATCH``, which :class:`~egocomp.Stabilizer`
    reports for a frame unlike its stream's.
    """

    NO_REFERENCE_OBJECTS = "no object wholly in view in the previous frame"
    """The previous frame has no object wholly in view (or no valid pixel): nothing to track."""
    INVALID_FRAME = "the current frame has no valid pixel"
    """The current frame has no valid pixel (a covered sensor, a dropped frame)."""
    NO_CURRENT_OBJECTS = "no object wholly in view in the current frame"
    """The current frame has no object wholly in view."""
    NO_MATCH = "no object of the previous frame matched one in the current frame"
    """No object of the previous frame matched one of the current frame."""
    NO_FIT = "no matched object gave an ellipse fit in both frames"
    """No matched object gave an ellipse fit in both frames."""
    TOO_ROUND = "every fit is too round to give an orientation"
    """Every fit is too round to have an orientation (see ``EstimatorConfig.max_axis_ratio``)."""
    NOT_IMPROVED = "the estimate aligned the frames worse than the identity"
    """The refined motion aligned the frames worse than the identity (see
    ``EstimatorConfig.refine_never_worse``): the identity is returned instead."""
    FRAME_MISMATCH = "the frame differs from the stream's shape or dtype"
    """A :class:`~egocomp.Stabilizer` frame of another shape or dtype than its stream's."""

    @property
    def text(self) -> str:
        """What went wrong, in words."""
        return str(self.value)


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
    confidence : float
        In [0, 1]: the fraction of the translation estimates kept as inliers (0 when not ok).
    n_objects : int
        Objects matched between the frames.
    n_estimates : int
        (object, point set) pairs with an ellipse fit in both frames.
    n_inliers : int
        Estimates kept by the outlier rejection in both x and y.
    failure : Failure or None
        Why the pair could not be estimated; ``None`` when it was. A failed motion is the identity.
    reason : str
        The failure in words (``failure.text`` unless a more specific text is given); empty when ok.
    shape : tuple of int
        The frames' ``(H, W)``, which fixes the rotation centre ``c = ((W − 1)/2, (H − 1)/2)``.

    The fields after ``ty`` are keyword-only.
    """

    rotation_deg: float = 0.0
    tx: float = 0.0
    ty: float = 0.0
    _: KW_ONLY
    confidence: float = 1.0
    n_objects: int = 0
    n_estimates: int = 0
    n_inliers: int = 0
    failure: Failure | None = None
    reason: str = ""
    shape: tuple[int, int] = (0, 0)

    def __post_init__(self) -> None:
        if self.failure is not None and not isinstance(self.failure, Failure):
            raise TypeError(f"failure must be an egocomp.Failure or None, got {type(self.failure).__name__}")
        if self.failure is not None and not self.reason:
            object.__setattr__(self, "reason", self.failure.text)

    @property
    def ok(self) -> bool:
        """Whether the pair was estimated (``failure is None``)."""
        return self.failure is None

    @classmethod
    def identity(cls, shape: tuple[int, int] = (0, 0)) -> Motion:
        """No motion."""
        return cls(shape=(int(shape[0]), int(shape[1])))

    @classmethod
    def failed(cls, failure: Failure, shape: tuple[int, int] = (0, 0), *, reason: str = "") -> Motion:
        """The identity, flagged with ``failure`` (and a more specific ``reason``, if given)."""
        return cls(confidence=0.0, failure=failure, reason=reason, shape=(int(shape[0]), int(shape[1])))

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
            confidence=self.confidence,
            failure=self.failure,
            reason=self.reason,
            shape=self.shape,
        )

    def compose(self, other: Motion) -> Motion:
        """This motion followed by ``other`` (its matrix is ``other.matrix ∘ self.matrix``).

        Both must be about the same image centre. The result is ``ok`` only if both are (it takes
        the first failure), with the lower confidence; the per-estimate counts are not carried
        over.
        """
        shape = self.shape if self.shape != (0, 0) else other.shape
        if (0, 0) not in (self.shape, other.shape) and self.shape != other.shape:
            raise ValueError(f"cannot compose motions of frames {self.shape} and {other.shape}")
        a = math.cos(math.radians(other.rotation_deg))
        b = math.sin(math.radians(other.rotation_deg))
        # R2(R1(p − c) + t1) + c + t2: rotation θ1 + θ2, translation R2·t1 + t2.
        tx = a * self.tx + b * self.ty + other.tx
        ty = -b * self.tx + a * self.ty + other.ty
        failed = other if self.ok else self
        return Motion(
            self.rotation_deg + other.rotation_deg,
            tx,
            ty,
            confidence=min(self.confidence, other.confidence),
            failure=failed.failure,
            reason=failed.reason,
            shape=shape,
        )


# The core's failures by text: importing fails if a text of the core's and one of Failure's differ.
_FAILURES = {f: Failure(f.text) for f in _core.Failure.all()}


def from_core(m: _core.Motion, shape: tuple[int, int]) -> Motion:
    """A :class:`Motion` from the core's named result."""
    return Motion(
        m.rotation_deg,
        m.tx,
        m.ty,
        confidence=m.confidence,
        n_objects=m.n_objects,
        n_estimates=m.n_estimates,
        n_inliers=m.n_inliers,
        failure=None if m.failure is None else _FAILURES[m.failure],
        shape=shape,
    )
