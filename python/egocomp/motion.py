"""How the scene moved between two depth frames (CONVENTIONS, "Motion"), and why a pair could
not be estimated (:class:`Failure`)."""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import KW_ONLY, dataclass

import numpy as np

from . import _core
from .camera import Intrinsics


class Failure(enum.Enum):
    """Why a pair of frames could not be estimated; its value is the text of ``Motion.reason``.

    The core reports every member but ``FRAME_MISMATCH``, which :class:`~egocomp.Stabilizer`
    reports for a frame unlike its stream's, and ``UNREADABLE_FRAME``, which it reports for a
    frame of a recording that could not be read (:meth:`Stabilizer.skip`).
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
    TOO_FEW_POINTS = "too few pixels with a range reading in both frames to align them in 6-DoF"
    """With intrinsics: too few of the previous frame's pixels with a range reading land on ones
    of the current frame to align them in 6-DoF (or, with ``EstimatorConfig.pose_depth`` off,
    the pair has no images)."""
    FRAME_MISMATCH = "the frame differs from the stream's shape or dtype"
    """A :class:`~egocomp.Stabilizer` frame of another shape or dtype than its stream's."""
    UNREADABLE_FRAME = "the frame could not be read"
    """A recording's frame that is missing or could not be decoded; ``Motion.reason`` names it."""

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
        In [0, 1] (0 when not ok). For an aligned motion (the default), ``1 / (1 + u)`` with
        ``u`` the end-point error (pixels, half a diagonal from the centre) that the alignment's
        Gauss–Newton covariance predicts: the residual variance of its edge pixels times the
        inverse of their normal matrix. A higher confidence goes with a smaller error on the
        evaluation sets, and the worst misses are the least confident pairs
        (``docs/results/confidence.md``). For the paper's estimate alone, the fraction of the
        translation estimates kept as inliers.
    n_objects : int
        Objects matched between the frames (by the paper's estimate: 0 where a 6-DoF estimate did
        not make it, ``EstimatorConfig.pose_lift``).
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
    pose : ndarray of shape (4, 4), float64, or None
        With intrinsics (:class:`~egocomp.Estimator`'s ``intrinsics``) and an estimated pair, the
        depth camera's 6-DoF motion ``[[R, t], [0, 1]]``, read-only: it maps a point in the previous
        camera's coordinates (x right, y down, z forward) to the current camera's, the direction of
        a ground truth's relative pose ``curr⁻¹ · prev`` of camera-to-world poses; ``t`` is in the
        depth frames' range units (metres for float frames, the frames' unit for uint16). The
        in-plane fields are then its projection (``docs/conventions.md``, "Pose"). None without
        intrinsics or for a failed pair. It takes no part in ``==``. :meth:`inverse` inverts it,
        :meth:`compose` multiplies the two (None unless both have one), and :meth:`to_camera`
        keeps it (it stays the depth camera's).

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
    pose: np.ndarray | None = dataclasses.field(default=None, compare=False)

    def __post_init__(self) -> None:
        if self.failure is not None and not isinstance(self.failure, Failure):
            raise TypeError(f"failure must be an egocomp.Failure or None, got {type(self.failure).__name__}")
        if self.failure is not None and not self.reason:
            object.__setattr__(self, "reason", self.failure.text)
        if self.pose is not None:
            pose = np.array(self.pose, dtype=np.float64)
            if pose.shape != (4, 4):
                raise ValueError(f"pose must have shape (4, 4), got {pose.shape}")
            pose.flags.writeable = False
            object.__setattr__(self, "pose", pose)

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
        return np.array(rigid_rows(self.rotation_deg, self.tx, self.ty, self.shape))

    def inverse(self) -> Motion:
        """The motion that undoes this one (from the current frame back to the previous), with the
        inverse pose."""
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
            pose=None if self.pose is None else np.linalg.inv(self.pose),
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
        pose = None if self.pose is None or other.pose is None else other.pose @ self.pose
        return Motion(
            self.rotation_deg + other.rotation_deg,
            tx,
            ty,
            confidence=min(self.confidence, other.confidence),
            failure=failed.failure,
            reason=failed.reason,
            shape=shape,
            pose=pose,
        )

    def to_camera(self, from_intrinsics: Intrinsics, to_intrinsics: Intrinsics, shape: tuple[int, int]) -> Motion:
        """This motion, measured in one camera's pixels, in the pixels of another camera of the
        same rig: the depth camera's motion moved to a colour camera that is not registered to it.

        The in-plane model's motion is the image of a camera rotation (a roll about the optical
        axis, and a small pan and tilt that shift the image by about ``f · angle``), whose map
        between pixels is ``K R K⁻¹``. The two cameras are taken to turn together and to look
        the same way, so this motion's map ``H`` (:attr:`matrix` as 3×3, about the centre of
        this motion's ``shape``) is taken to normalised coordinates with ``from_intrinsics`` and
        back to pixels with ``to_intrinsics``: ``K_to K_from⁻¹ H K_from K_to⁻¹``. A roll keeps
        its angle, now about the target camera's principal point; an image translation (from a
        pan or tilt, or ``f · step / depth`` from a sideways step) scales by ``fx_to / fx_from``
        along x and ``fy_to / fy_from`` along y; and the result is expressed about the centre of
        the target frame of ``shape``.

        When those two ratios are equal (even with ``fx ≠ fy`` in both cameras) the result is
        exact. When they differ, the exact map is an affine map that is not rigid, and the result
        is its least-squares rigid fit over the target frame's pixels, whose translation maps
        the target frame's centre exactly. The rotation keeps this motion's whole turns.

        The baseline between the cameras is not modelled: as the rig turns by θ, a camera offset
        by ``b`` from the other moves by about ``θ · b`` as well, which shifts a point at depth
        ``Z`` by about ``f_to · θ · b / Z`` pixels more than this model says (about 1.6 px for
        f = 600 px, θ = 3°, b = 5 cm and Z = 1 m).

        Parameters
        ----------
        from_intrinsics : Intrinsics
            The camera this motion was measured in (the depth camera).
        to_intrinsics : Intrinsics
            The camera to move it to (the colour camera).
        shape : tuple of int
            The target frame's ``(H, W)``, which fixes the result's rotation centre.

        Returns
        -------
        Motion
            Of ``shape``. The confidence, counts and failure are this motion's: a failed motion
            (the identity) stays failed and the identity.

        Raises
        ------
        TypeError
            An intrinsics argument that is not an :class:`Intrinsics`, or a ``shape`` that is not
            two integers.
        ValueError
            A ``shape`` that is not positive, or a rotation about an unknown centre (this
            motion's ``shape`` is ``(0, 0)`` and ``rotation_deg`` is not 0).
        """
        for name, value in (("from_intrinsics", from_intrinsics), ("to_intrinsics", to_intrinsics)):
            if not isinstance(value, Intrinsics):
                raise TypeError(f"{name} must be an egocomp.Intrinsics, got {type(value).__name__}")
        target = _shape("shape", shape)
        if not self.ok:  # the identity in every camera
            return dataclasses.replace(self, rotation_deg=0.0, tx=0.0, ty=0.0, shape=target)
        if self.shape == (0, 0) and self.rotation_deg != 0:
            raise ValueError(
                f"the motion's shape is (0, 0): its rotation of {self.rotation_deg}° has no known centre to move"
            )
        h = np.eye(3)
        # About the source frame's centre; with no rotation the centre makes no difference.
        h[:2] = self.matrix if self.shape != (0, 0) else [[1.0, 0.0, self.tx], [0.0, 1.0, self.ty]]
        to_target = to_intrinsics.matrix @ np.linalg.inv(from_intrinsics.matrix)
        moved = to_target @ h @ np.linalg.inv(to_target)
        linear, offset = moved[:2, :2], moved[:2, 2]
        rows, cols = target
        centre = np.array([(cols - 1) / 2.0, (rows - 1) / 2.0])
        # The least-squares rigid fit over the target's pixel grid, which is symmetric about the
        # centre: the centre's image fixes the translation, and the rotation is Kabsch's for the
        # cross-covariance linear · diag(var x, var y), the grid's variances being (n² − 1) / 12.
        # [[cos, sin], [−sin, cos]] is the conventions' rotation.
        cross = linear * np.array([(cols * cols - 1) / 12.0, (rows * rows - 1) / 12.0])
        fitted = math.degrees(math.atan2(cross[0, 1] - cross[1, 0], cross[0, 0] + cross[1, 1]))
        tx, ty = linear @ centre + offset - centre
        rotation = self.rotation_deg + math.remainder(fitted - self.rotation_deg, 360.0)
        return dataclasses.replace(self, rotation_deg=rotation, tx=float(tx), ty=float(ty), shape=target)


def _shape(name: str, value: object) -> tuple[int, int]:
    """A frame's ``(H, W)``: two positive integers."""
    if not isinstance(value, (tuple, list)) or len(value) != 2:
        raise TypeError(f"{name} must be a frame's (H, W), two integers, got {value!r}")
    if not all(isinstance(n, (int, np.integer)) and not isinstance(n, (bool, np.bool_)) for n in value):
        raise TypeError(f"{name} must be a frame's (H, W), two integers, got {value!r}")
    if min(value) < 1:
        raise ValueError(f"{name} must be a frame's (H, W), both at least 1, got {tuple(value)}")
    return int(value[0]), int(value[1])


# The core's failures by text: importing fails if a text of the core's and one of Failure's differ.
_FAILURES = {f: Failure(f.text) for f in _core.Failure.all()}


def rigid_rows(rotation_deg: float, tx: float, ty: float, shape: tuple[int, int]) -> list[list[float]]:
    """The two rows of :attr:`Motion.matrix` of a motion with these fields, for frames of
    ``shape``, as lists of floats."""
    h, w = shape
    cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
    a = math.cos(math.radians(rotation_deg))
    b = math.sin(math.radians(rotation_deg))
    return [[a, b, (1 - a) * cx - b * cy + tx], [-b, a, b * cx + (1 - a) * cy + ty]]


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
        pose=None if m.pose is None else np.array(m.pose, dtype=np.float64),
    )
