"""Ground truth for real recordings: camera poses read from the recording's folder, the true
in-plane motion of each pair they give, and every method scored against it.

Two layouts carry poses, both camera to world:

- TUM RGB-D: ``groundtruth.txt`` (``timestamp tx ty tz qx qy qz qw``, motion capture at 100 Hz),
  read as a :class:`Trajectory` and interpolated at each frame's timestamps (translation linearly,
  rotation by slerp);
- 7-Scenes: a ``frame-XXXXXX.pose.txt`` (a 4×4 matrix) beside each ``frame-XXXXXX.depth.png``.

The true in-plane motion of a pair (:func:`fit_in_plane`): a grid of the previous frame's valid
depth pixels is back-projected with the intrinsics, moved by the relative pose, projected into the
current frame, and a rigid 2-D transform is fitted to where the points land by least squares.
What that transform leaves over (parallax, perspective) is the fit's residual: no in-plane motion
explains it.

Depth and image are not taken at the same instant, so a pair has two truths: one at the depth
frames' timestamps (for the methods that read depth only) and one at the images' (for those that
read the image). The truth has a floor, the noise of the poses themselves: :meth:`Trajectory.noise`
measures it from the trajectory's second differences, and :func:`floor` carries it through the
protocol.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Optional

import numpy as np

from ..camera import Intrinsics
from ..io.files import _tum_list
from ..io.recording import TIMESTAMP_TOLERANCE, associate
from ..motion import Failure, Motion
from .baselines import fit_rigid, rigid_to_motion

__all__ = [
    "GROSS_DEG",
    "GROSS_PX",
    "confidence_rank",
    "NONE",
    "Fit",
    "GroundTruth",
    "Noise",
    "Reference",
    "Row",
    "Trajectory",
    "errors",
    "find",
    "fit_in_plane",
    "floor",
    "markdown",
    "read_7scenes",
    "read_tum",
    "reference",
    "relative",
    "summarise",
    "truths",
]

NONE = "none"  # the row of no compensation: the true motion itself is the error
GROSS_DEG = 0.5  # a pair is gross if its rotation error is over this …
GROSS_PX = 2.0  # … or its x or y error over this
MAX_GAP = 0.05  # s: poses further apart than this (lost tracking) are not interpolated between
STEP = 8  # px: the grid of the previous frame's pixels the truth is fitted on
FLOOR_DRAWS = 16  # trajectories perturbed by their own noise to measure the floor

Instants = Literal["depth", "image"]


# --- quaternions (x, y, z, w) ------------------------------------------------------------------


def _matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4)."""
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def _quaternion(r: np.ndarray) -> np.ndarray:
    """The unit quaternion (x, y, z, w), w ≥ 0, of a 3×3 rotation matrix."""
    m = np.asarray(r, np.float64)
    trace = np.trace(m)
    k = int(np.argmax([m[0, 0], m[1, 1], m[2, 2], trace]))
    if k == 3:
        q = np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1], 1 + trace])
    else:
        i, j, n = k, (k + 1) % 3, (k + 2) % 3
        q = np.empty(4)
        q[i] = 1 + m[i, i] - m[j, j] - m[n, n]
        q[j] = m[i, j] + m[j, i]
        q[n] = m[i, n] + m[n, i]
        q[3] = m[n, j] - m[j, n]
    q /= np.linalg.norm(q)
    return q if q[3] >= 0 else -q


def _multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The Hamilton products ``a ⊗ b`` of quaternions (..., 4)."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        -1,
    )


def _slerp(q0: np.ndarray, q1: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Spherical interpolation from ``q0`` (u = 0) to ``q1`` (u = 1), along the shorter arc: q and −q
    are the same rotation, so ``q1`` is negated where the two lie in opposite hemispheres."""
    dot = np.sum(q0 * q1, axis=-1)
    q1 = np.where((dot < 0)[..., None], -q1, q1)
    dot = np.clip(np.abs(dot), 0.0, 1.0)
    theta = np.arccos(dot)[..., None]
    u = np.asarray(u, np.float64)[..., None]
    small = theta < 1e-9  # the same rotation: either end
    sin = np.where(small, 1.0, np.sin(theta))
    a = np.where(small, 1 - u, np.sin((1 - u) * theta) / sin)
    b = np.where(small, u, np.sin(u * theta) / sin)
    q = a * q0 + b * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _log(q: np.ndarray) -> np.ndarray:
    """The rotation vectors (..., 3), radians, of unit quaternions (..., 4)."""
    q = np.where((q[..., 3] < 0)[..., None], -q, q)
    s = np.linalg.norm(q[..., :3], axis=-1)
    angle = 2 * np.arctan2(s, q[..., 3])
    scale = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 2.0)
    return q[..., :3] * scale[..., None]


def _exp(v: np.ndarray) -> np.ndarray:
    """The unit quaternions (..., 4) of rotation vectors (..., 3), radians."""
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    scale = np.where(angle > 1e-12, np.sin(angle / 2) / np.where(angle > 1e-12, angle, 1.0), 0.5)
    return np.concatenate([v * scale, np.cos(angle / 2)], axis=-1)


# --- poses -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Noise:
    """The noise of a trajectory's samples, one standard deviation per camera axis.

    Attributes
    ----------
    translation : ndarray of shape (3,)
        Metres, along the world's x, y and z.
    rotation : ndarray of shape (3,)
        Radians, about the camera's x, y and z (z the optical axis).
    """

    translation: np.ndarray
    rotation: np.ndarray


@dataclass(frozen=True)
class Trajectory:
    """Camera poses (camera to world) sampled at timestamps.

    Attributes
    ----------
    stamps : ndarray of shape (N,)
        Seconds, increasing.
    positions : ndarray of shape (N, 3)
        The camera's centre in the world, metres.
    rotations : ndarray of shape (N, 4)
        Unit quaternions ``(x, y, z, w)``, camera to world; either sign.
    """

    stamps: np.ndarray
    positions: np.ndarray
    rotations: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.stamps)
        if self.positions.shape != (n, 3) or self.rotations.shape != (n, 4):
            raise ValueError(
                f"a trajectory of {n} stamps needs positions (N, 3) and rotations (N, 4), got "
                f"{self.positions.shape} and {self.rotations.shape}"
            )
        if n == 0:
            raise ValueError("a trajectory needs at least one pose, got none")
        back = np.flatnonzero(np.diff(self.stamps) <= 0)
        if back.size:
            k = int(back[0])
            raise ValueError(f"a trajectory's stamps must increase, got {self.stamps[k]!r} then {self.stamps[k + 1]!r}")

    def at(self, stamps: Sequence[float] | np.ndarray, *, max_gap: float = MAX_GAP) -> np.ndarray:
        """The poses at ``stamps``: translation interpolated linearly, rotation by slerp.

        Parameters
        ----------
        stamps : array_like of shape (M,)
            Seconds.
        max_gap : float
            Seconds: a stamp between two samples further apart than this (where tracking was
            lost) has no pose. A stamp on a sample has its pose whatever the gaps.

        Returns
        -------
        ndarray of shape (M, 4, 4)
            Camera-to-world matrices; all NaN where there is no pose (outside the trajectory, or
            in a gap).
        """
        t = np.asarray(stamps, np.float64).reshape(-1)
        i = np.clip(np.searchsorted(self.stamps, t, side="right") - 1, 0, len(self.stamps) - 1)
        j = np.minimum(i + 1, len(self.stamps) - 1)
        span = self.stamps[j] - self.stamps[i]
        u = np.where(span > 0, (t - self.stamps[i]) / np.where(span > 0, span, 1.0), 0.0)
        on_sample = t == self.stamps[i]
        inside = (t >= self.stamps[0]) & (t <= self.stamps[-1]) & (on_sample | (span <= max_gap))
        u = np.where(on_sample, 0.0, u)
        out = np.full((len(t), 4, 4), np.nan)
        q = _slerp(self.rotations[i], self.rotations[j], u)
        p = (1 - u)[:, None] * self.positions[i] + u[:, None] * self.positions[j]
        out[:, :3, :3] = _matrix(q)
        out[:, :3, 3] = p
        out[:, 3] = [0.0, 0.0, 0.0, 1.0]
        out[~inside] = np.nan
        return out

    def noise(self) -> Noise:
        """The noise of the samples, measured from the trajectory itself.

        For white noise of deviation σ on each sample, the second difference of three evenly
        spaced samples, ``x[k+1] − 2 x[k] + x[k−1]``, has deviation σ√6, and a smooth motion adds
        little to it at the sampling rate of motion capture. σ is taken from the median absolute
        deviation of the second differences (× 1.4826 / √6), so the occasional fast swing does not
        count; what a smooth motion does add still makes it an upper bound. Rotations are
        differenced as rotation vectors of the increments ``q[k]⁻¹ ⊗ q[k+1]`` in the camera's axes.

        Raises
        ------
        ValueError
            Fewer than 3 evenly spaced samples (the count is named).
        """
        dt = np.diff(self.stamps)
        even = np.abs(dt[1:] - dt[:-1]) <= 0.2 * np.maximum(dt[1:], dt[:-1])
        if np.count_nonzero(even) < 3:
            raise ValueError(f"the noise needs 3 evenly spaced runs of 3 samples, got {np.count_nonzero(even)}")
        conj = self.rotations * np.array([-1.0, -1.0, -1.0, 1.0])
        steps = _log(_multiply(conj[:-1], self.rotations[1:]))  # camera axes, radians a sample
        d2 = {
            "translation": (self.positions[2:] - 2 * self.positions[1:-1] + self.positions[:-2])[even],
            "rotation": (steps[1:] - steps[:-1])[even],
        }
        sigma = {k: 1.4826 * np.median(np.abs(v - np.median(v, axis=0)), axis=0) / math.sqrt(6) for k, v in d2.items()}
        return Noise(sigma["translation"], sigma["rotation"])

    def perturbed(self, noise: Noise, rng: np.random.Generator) -> Trajectory:
        """The trajectory with fresh Gaussian noise of ``noise``'s deviations on every sample."""
        n = len(self.stamps)
        spin = _exp(rng.normal(size=(n, 3)) * noise.rotation)
        return Trajectory(
            self.stamps,
            self.positions + rng.normal(size=(n, 3)) * noise.translation,
            _multiply(self.rotations, spin),
        )


def read_tum(path: Path | str) -> Trajectory:
    """A TUM RGB-D ``groundtruth.txt``: ``timestamp tx ty tz qx qy qz qw`` a line (camera to world),
    ``#`` comments.

    Raises
    ------
    ValueError
        A line that is not eight numbers, or a quaternion far from unit length, naming the file and
        the line; a file with no poses.
    """
    rows = []
    for n, line in enumerate(Path(path).read_text().splitlines(), 1):
        if not line.strip() or line.startswith("#"):
            continue
        try:
            values = [float(v) for v in line.split()]
        except ValueError:
            values = []
        if len(values) != 8 or not all(map(math.isfinite, values)):
            raise ValueError(f"{path}, line {n}: expected 'timestamp tx ty tz qx qy qz qw', got {line!r}")
        norm = math.hypot(*values[4:])
        if abs(norm - 1) > 1e-2:
            raise ValueError(f"{path}, line {n}: the quaternion's length is {norm:.4f}, not 1")
        rows.append(values)
    if not rows:
        raise ValueError(f"{path} holds no poses")
    a = np.array(sorted(rows))
    stamps, keep = np.unique(a[:, 0], return_index=True)  # a repeated stamp keeps its first pose
    a = a[keep]
    return Trajectory(stamps, a[:, 1:4], a[:, 4:] / np.linalg.norm(a[:, 4:], axis=1, keepdims=True))


def read_7scenes(paths: Sequence[Path | str]) -> Trajectory:
    """7-Scenes ``frame-XXXXXX.pose.txt`` files (a 4×4 camera-to-world matrix each), in order, as a
    trajectory whose stamps are the files' positions 0, 1, 2, …

    Raises
    ------
    ValueError
        A file that is not a 4×4 rigid transform, naming it and what is wrong.
    """
    positions, rotations = [], []
    for path in paths:
        try:
            m = np.loadtxt(path, dtype=np.float64)
        except ValueError as exc:
            raise ValueError(f"{path}: not a 4×4 matrix of numbers ({exc})") from None
        if m.shape != (4, 4) or not np.all(np.isfinite(m)):
            raise ValueError(f"{path}: expected a finite 4×4 matrix, got shape {m.shape}")
        r = m[:3, :3]
        off = float(np.abs(r.T @ r - np.eye(3)).max())
        if off > 1e-2 or np.linalg.det(r) < 0 or not np.allclose(m[3], [0, 0, 0, 1]):
            raise ValueError(f"{path}: not a rigid transform (RᵀR is {off:.3g} from I, or a reflection, or a last row)")
        positions.append(m[:3, 3])
        rotations.append(_quaternion(r))
    if not positions:
        raise ValueError("no 7-Scenes pose files given")
    return Trajectory(np.arange(len(positions), dtype=np.float64), np.array(positions), np.array(rotations))


def relative(prev: np.ndarray, curr: np.ndarray) -> np.ndarray:
    """The 4×4 transform from the previous camera's coordinates to the current one's, of two
    camera-to-world poses: ``curr⁻¹ · prev``."""
    inverse = np.eye(4)
    inverse[:3, :3] = curr[:3, :3].T
    inverse[:3, 3] = -curr[:3, :3].T @ curr[:3, 3]
    return inverse @ prev


@dataclass(frozen=True)
class GroundTruth:
    """A recording's poses and its frames' instants on the poses' clock.

    Attributes
    ----------
    trajectory : Trajectory
    depth_stamps, image_stamps : ndarray of shape (F,)
        Each frame's depth and image instant (7-Scenes: the frame's index into the trajectory for
        both).
    source : str
        Where the poses came from, for the tables.
    """

    trajectory: Trajectory
    depth_stamps: np.ndarray
    image_stamps: np.ndarray
    source: str

    def poses(self, instants: Instants) -> np.ndarray:
        """Each frame's camera-to-world pose (F, 4, 4) at its ``"depth"`` or ``"image"`` instant,
        NaN where there is none."""
        return self.trajectory.at(self.depth_stamps if instants == "depth" else self.image_stamps)


def find(root: Path | str, names: Sequence[str], image_stamps: Sequence[Optional[float]]) -> GroundTruth | None:
    """The ground truth of a recording's folder, if it has one.

    Parameters
    ----------
    root : path
        The recording's folder: TUM RGB-D (``groundtruth.txt`` beside ``depth.txt`` and ``rgb.txt``)
        or 7-Scenes (``frame-XXXXXX.pose.txt`` beside each ``frame-XXXXXX.depth.png``).
    names : sequence of str
        The frames' names as read (7-Scenes: the depth files' names).
    image_stamps : sequence of float or None
        The frames' timestamps as read (TUM RGB-D: the images').

    Returns
    -------
    GroundTruth or None
        None if the folder holds no poses.

    Raises
    ------
    ValueError
        A pose file that does not read (naming it), or a 7-Scenes frame without its pose file.
    """
    folder = Path(root)
    if (folder / "groundtruth.txt").is_file() and (folder / "depth.txt").is_file():
        if any(t is None for t in image_stamps):
            raise ValueError(f"{folder}: every frame needs a timestamp to be matched to groundtruth.txt")
        images = np.array(image_stamps, np.float64)
        depth = [t for t, _ in _tum_list(folder / "depth.txt")]
        near = associate(list(images), depth, TIMESTAMP_TOLERANCE)  # as the recording paired them
        if any(k is None for k in near):
            raise ValueError(f"{folder}: a frame has no depth frame within {TIMESTAMP_TOLERANCE * 1e3:.0f} ms")
        stamps = np.array([depth[k] for k in near if k is not None])
        return GroundTruth(read_tum(folder / "groundtruth.txt"), stamps, images, "TUM RGB-D groundtruth.txt")
    poses = [folder / (name.split(".depth.")[0] + ".pose.txt") for name in names if ".depth." in name]
    if len(poses) != len(names) or not any(p.is_file() for p in poses):
        return None
    missing = [p.name for p in poses if not p.is_file()]
    if missing:
        raise ValueError(f"{folder}: {len(missing)} frames have no pose file, the first {missing[0]}")
    index = np.arange(len(poses), dtype=np.float64)
    return GroundTruth(read_7scenes(poses), index, index, "7-Scenes frame-*.pose.txt")


# --- the in-plane truth ------------------------------------------------------------------------


@dataclass(frozen=True)
class Fit:
    """The in-plane motion closest to a 6-DoF one, and what it leaves over.

    Attributes
    ----------
    motion : Motion
    residual : float
        Pixels: the root mean square distance between where the grid's points land and where the
        fitted in-plane motion puts them (NaN if the fit failed).
    points : int
        The grid points the fit used.
    """

    motion: Motion
    residual: float
    points: int


def fit_in_plane(rt: np.ndarray, depth_m: np.ndarray, camera: Intrinsics, *, step: int = STEP) -> Fit:
    """The in-plane motion closest to a 6-DoF one.

    Parameters
    ----------
    rt : ndarray of shape (4, 4)
        From the previous camera's coordinates to the current one's (x right, y down, z forward).
    depth_m : ndarray of shape (H, W)
        The previous frame's range in metres; NaN, ±inf and values ≤ 0 have no reading.
    camera : Intrinsics
        The depth camera's.
    step : int
        Pixels between the grid's points (every ``step``-th row and column, from ``step // 2``).

    Returns
    -------
    Fit
        A failed motion (``Failure.NO_FIT``) if fewer than two points land in front of the camera.
    """
    h, w = depth_m.shape
    v, u = np.mgrid[step // 2 : h : step, step // 2 : w : step]
    z = depth_m[v, u]
    ok = np.isfinite(z) & (z > 0)
    u, v, z = u[ok].astype(np.float64), v[ok].astype(np.float64), z[ok].astype(np.float64)
    points = np.stack([(u - camera.cx) / camera.fx * z, (v - camera.cy) / camera.fy * z, z])
    moved = rt[:3, :3] @ points + rt[:3, 3:4]
    front = moved[2] > 1e-6
    src = np.stack([u[front], v[front]], axis=1)
    dst = np.stack(
        [
            camera.fx * moved[0, front] / moved[2, front] + camera.cx,
            camera.fy * moved[1, front] / moved[2, front] + camera.cy,
        ],
        axis=1,
    )
    fit = fit_rigid(src, dst)
    if fit is None:
        failed = Motion.failed(Failure.NO_FIT, (h, w), reason="too few points to project the 6-DoF motion")
        return Fit(failed, math.nan, len(src))
    r, t0 = fit
    residual = float(np.sqrt(np.mean(np.sum((dst - (src @ r.T + t0)) ** 2, axis=1))))
    return Fit(rigid_to_motion(r, t0, (h, w)), residual, len(src))


def truths(
    truth: GroundTruth,
    pairs: Sequence[tuple[int, int]],
    depth_m: Callable[[int], np.ndarray],
    camera: Intrinsics,
    instants: Instants,
    *,
    trajectory: Trajectory | None = None,
) -> list[Fit | None]:
    """Each pair's true in-plane motion, from the poses at its frames' ``instants``.

    Parameters
    ----------
    truth : GroundTruth
    pairs : sequence of (int, int)
        Frame indices (previous, current).
    depth_m : callable
        A frame's range in metres, given its index.
    camera : Intrinsics
    instants : {"depth", "image"}
    trajectory : Trajectory, optional
        Poses to use instead of ``truth.trajectory`` (the floor's perturbed ones).

    Returns
    -------
    list of Fit or None
        None for a pair with a frame that has no pose.
    """
    stamps = truth.depth_stamps if instants == "depth" else truth.image_stamps
    poses = (trajectory or truth.trajectory).at(stamps)
    out: list[Fit | None] = []
    for i, j in pairs:
        if np.isnan(poses[i]).any() or np.isnan(poses[j]).any():
            out.append(None)
        else:
            out.append(fit_in_plane(relative(poses[i], poses[j]), depth_m(i), camera))
    return out


def errors(estimates: Sequence[Motion], truth: Sequence[Motion]) -> np.ndarray:
    """Estimate minus truth (rotation °, wrapped into [−180, 180); x px; y px), (N, 3). A failed
    estimate is the identity (:meth:`Motion.failed`), which is what compensating it does."""
    e = np.array([[m.rotation_deg, m.tx, m.ty] for m in estimates], np.float64).reshape(-1, 3)
    t = np.array([[m.rotation_deg, m.tx, m.ty] for m in truth], np.float64).reshape(-1, 3)
    d = e - t
    d[:, 0] = (d[:, 0] + 180.0) % 360.0 - 180.0
    return d


def floor(
    truth: GroundTruth,
    pairs: Sequence[tuple[int, int]],
    depth_m: Callable[[int], np.ndarray],
    camera: Intrinsics,
    *,
    draws: int = FLOOR_DRAWS,
    seed: int = 0,
) -> np.ndarray:
    """The truth's own error: the mean absolute change of the depth-instant truths (rotation °, x px,
    y px) when every pose sample gets fresh noise of the deviations :meth:`Trajectory.noise`
    measures. The recorded truth is the true motion plus one such draw of noise, so this is how far
    from the true motion it is, on average; a method's error cannot be told apart below it.

    Raises
    ------
    ValueError
        As :meth:`Trajectory.noise`.
    """
    noise = truth.trajectory.noise()
    rng = np.random.default_rng(seed)
    base = truths(truth, pairs, depth_m, camera, "depth")
    keep = [k for k, f in enumerate(base) if f is not None and f.motion.ok]
    if not keep:
        return np.full(3, np.nan)
    chosen = [pairs[k] for k in keep]
    reference = [base[k].motion for k in keep]  # type: ignore[union-attr]
    changes = []
    for _ in range(draws):
        moved = truths(truth, chosen, depth_m, camera, "depth", trajectory=truth.trajectory.perturbed(noise, rng))
        motions = [f.motion for f in moved if f is not None]  # the same stamps: every pair has poses
        changes.append(np.abs(errors(motions, reference)))
    return np.concatenate(changes).mean(axis=0)


# --- scores ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Row:
    """One method at one stride scored against the ground truth.

    ``poses`` says at which instants the truth was taken (``"depth"`` for the methods that read
    depth only, ``"image"`` for those that read the image); ``pairs`` counts the pairs with a
    truth. ``mean`` and ``median`` are of the absolute errors (rotation °, x px, y px); ``gross`` and ``not_ok`` are
    fractions of the pairs. ``rank`` is :func:`confidence_rank` over the pairs the method estimated.
    """

    recording: str
    method: str
    stride: int
    poses: str
    pairs: int
    mean: tuple[float, float, float]
    median: tuple[float, float, float]
    gross: float
    not_ok: float
    rank: float = math.nan


def confidence_rank(estimates: Sequence[Motion], deviations: np.ndarray) -> float:
    """Spearman's rank correlation between each estimate's confidence and its pair's error, the
    largest of its absolute errors as a share of the gross thresholds (``|rot| / GROSS_DEG``,
    ``|x| / GROSS_PX``, ``|y| / GROSS_PX``). Negative when the confidence ranks the errors: the
    higher it is, the smaller the error. NaN for fewer than three pairs or a constant confidence."""
    if len(estimates) < 3:
        return math.nan
    confidence = np.array([m.confidence for m in estimates], np.float64)
    error = np.max(np.abs(deviations) / np.array([GROSS_DEG, GROSS_PX, GROSS_PX]), axis=1)
    if np.ptp(confidence) == 0 or np.ptp(error) == 0:
        return math.nan
    from scipy.stats import spearmanr

    return float(spearmanr(confidence, error).statistic)


@dataclass(frozen=True)
class Reference:
    """What the truth itself is worth at one stride.

    Attributes
    ----------
    recording, source : str
    stride, pairs : int
    residual_mean, residual_max : float
        Pixels: the in-plane fit's root mean square residual (what no in-plane motion explains),
        averaged over the pairs and at its largest.
    floor : tuple of float
        :func:`floor`: the truth's own mean absolute error (rotation °, x px, y px).
    instants : tuple of float
        The mean absolute difference between the truths at the depth and at the image instants.
    noise_mm, noise_deg : tuple of float
        The trajectory's sample noise (:meth:`Trajectory.noise`) along its x, y, z.
    itf_gain : tuple of float
        dB: the ITF gain of compensating the images by the truths at the depth and at the image
        instants (as :func:`egocomp.lab.real.score` scores a method's motions), NaN where no pair
        has a true motion. The in-plane motion nearest the true pose is not the warp that best aligns the
        images, which a method that aligns the images themselves can beat.
    """

    recording: str
    source: str
    stride: int
    pairs: int
    residual_mean: float
    residual_max: float
    floor: tuple[float, float, float]
    instants: tuple[float, float, float]
    noise_mm: tuple[float, float, float]
    noise_deg: tuple[float, float, float]
    itf_gain: tuple[float, float]


def summarise(
    recording: str, method: str, stride: int, poses: Instants, estimates: Sequence[Motion], truth: Sequence[Fit | None]
) -> Row:
    """A method's :class:`Row` from its estimates and the pairs' truths (None: no truth, left out)."""
    kept = [(m, f.motion) for m, f in zip(estimates, truth) if f is not None and f.motion.ok]
    if not kept:
        nan = (math.nan,) * 3
        return Row(recording, method, stride, poses, 0, nan, nan, math.nan, math.nan)
    d = np.abs(errors([m for m, _ in kept], [t for _, t in kept]))
    gross = (d[:, 0] > GROSS_DEG) | (d[:, 1] > GROSS_PX) | (d[:, 2] > GROSS_PX)
    mean, median = d.mean(axis=0), np.median(d, axis=0)
    estimated = [k for k, (m, _) in enumerate(kept) if m.ok]
    return Row(
        recording,
        method,
        stride,
        poses,
        len(kept),
        _triple(mean),
        _triple(median),
        float(gross.mean()),
        float(np.mean([not m.ok for m, _ in kept])),
        confidence_rank([kept[k][0] for k in estimated], d[estimated]),
    )


def reference(
    recording: str,
    truth: GroundTruth,
    stride: int,
    pairs: Sequence[tuple[int, int]],
    depth_fits: Sequence[Fit | None],
    image_fits: Sequence[Fit | None],
    depth_m: Callable[[int], np.ndarray],
    camera: Intrinsics,
    itf_gain: tuple[float, float],
) -> Reference:
    """The :class:`Reference` of one stride, from its pairs' truths at both instants (and their
    ITF gain, measured by the caller, which has the images)."""
    both = [
        (d, i)
        for d, i in zip(depth_fits, image_fits)
        if d is not None and i is not None and d.motion.ok and i.motion.ok
    ]
    residuals = np.array([d.residual for d, _ in both]) if both else np.full(1, np.nan)
    instants = (
        np.abs(errors([i.motion for _, i in both], [d.motion for d, _ in both])).mean(axis=0)
        if both
        else np.full(3, np.nan)
    )
    noise = truth.trajectory.noise()
    low = floor(truth, pairs, depth_m, camera)
    return Reference(
        recording,
        truth.source,
        stride,
        len(both),
        float(residuals.mean()),
        float(residuals.max()),
        _triple(low),
        _triple(instants),
        _triple(noise.translation * 1e3),
        _triple(np.degrees(noise.rotation)),
        itf_gain,
    )


def _triple(v: np.ndarray) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


def markdown(rows: Sequence[Row], references: Sequence[Reference], label: Callable[[str], str] = str) -> str:
    """The rows and the references as two Markdown tables, each method named by ``label``."""
    lines = [
        "| recording | stride | method | poses at | pairs | mean rot ° | mean x px | mean y px | "
        "median rot ° | median x px | median y px | gross | not ok | confidence ρ |",
        "| --- | --: | --- | --- | --: | --: | --: | --: | --: | --: | --: | --: | --: | --: |",
    ]
    for r in rows:
        rank = "–" if math.isnan(r.rank) else f"{r.rank:+.2f}"
        lines.append(
            f"| {r.recording} | {r.stride} | {label(r.method)} | {r.poses} | {r.pairs} | {_cells(r.mean)} | "
            f"{_cells(r.median)} | {r.gross:.1%} | {r.not_ok:.1%} | {rank} |"
        )
    lines += [
        "",
        "| recording | stride | pairs | fit residual px (mean / max) | floor rot ° / x px / y px | "
        "depth vs image instants rot ° / x px / y px | pose noise mm (x, y, z) | pose noise ° (x, y, z) | "
        "truth's ITF gain dB (depth / image instants) |",
        "| --- | --: | --: | --: | --: | --: | --: | --: | --: |",
    ]
    for f in references:
        lines.append(
            f"| {f.recording} | {f.stride} | {f.pairs} | {f.residual_mean:.2f} / {f.residual_max:.2f} | "
            f"{_cells(f.floor, ' / ')} | {_cells(f.instants, ' / ')} | "
            + ", ".join(f"{v:.2f}" for v in f.noise_mm)
            + " | "
            + ", ".join(f"{v:.3f}" for v in f.noise_deg)
            + " | "
            + " / ".join(f"{v:+.2f}" for v in f.itf_gain)
            + " |"
        )
    return "\n".join(lines)


def _cells(v: tuple[float, float, float], sep: str = " | ") -> str:
    """Rotation ° to 3 decimals, x and y px to 2."""
    return sep.join([f"{v[0]:.3f}", f"{v[1]:.2f}", f"{v[2]:.2f}"])
