"""How steady a stabilised video is: the field's metrics, and the ``egocomp quality`` command.

The stability score, cropping ratio and distortion are those of Liu et al. 2013 ("Bundled camera
paths for video stabilization", SIGGRAPH), computed as the evaluation code of DIFRINT (Choi & Kweon
2020, ``metrics.py`` in ``jinsc37/DIFRINT``) and of DUT (Xu et al. 2022, as packaged in ModelScope,
``modelscope/metrics/video_stabilization_metric.py``) re-implement them: SIFT matches with Lowe's
ratio test at 0.7, more than 10 of them, and a RANSAC homography with a 5 px threshold. Beside them:
the stability score of the detrended path (SSd), the residual shake (the path's RMS above the
score's low band), the share of each output frame that no input pixel covers, and the inter-frame
transformation fidelity (ITF) with repeated frames left out. ``docs/quality.md`` defines each one.

Homographies map pixel coordinates (``x`` = column, ``y`` = row, integers at pixel centres) of one
frame to those of another, as ``cv2.findHomography`` gives them. The metrics need OpenCV (the
``eval`` or ``io`` extra); reading videos needs PyAV (``io``).
"""

from __future__ import annotations

import abc
import argparse
import dataclasses
import json
import math
import os
import sys
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Union, overload

import numpy as np

from ._arrays import gray as to_gray
from ._arrays import integer
from .extras import MissingExtra, load
from .io.files import IMAGE_SUFFIXES, VIDEO_SUFFIXES, VideoFrames, read_image
from .io.formats import open_recording
from .io.recording import Recording

__all__ = [
    "PathTracker",
    "TRACKERS",
    "Quality",
    "add_parser",
    "path_quality",
    "run",
    "score",
    "track",
    "uncovered_share",
    "windowed_shake",
]

PathLike = Union[str, os.PathLike]
Video = Union[PathLike, Recording, Iterable[np.ndarray]]

TRACKERS: tuple[str, ...] = ("sift", "klt")
# DIFRINT's and DUT's matching: Lowe's ratio test at 0.7, a homography only from more than 10
# good matches, RANSAC with a 5 px reprojection threshold.
RATIO = 0.7
MIN_MATCHES = 10
RANSAC_PX = 5.0
# The stability score's low band: FFT components 2-6, the first five after DC (Liu et al. 2013).
LOW_BAND = 5
# A path needs at least this many samples for its half spectrum to hold more than the low band.
MIN_PATH = 2 * (LOW_BAND + 1)
# A signal whose RMS about its mean is below this (px or degrees) does not move: only identical
# frames give it, and its spectrum is rounding noise, so its stability score is 1.
MOTIONLESS = 1e-6
# KLT: corners at half resolution, tracked by a pyramidal Lucas-Kanade. 200 corners in 15x15
# windows over 2 pyramid levels keep it near 5 ms of one core a 640x480 frame; 400 corners in
# 21x21 windows over 3 levels cost twice that and agree no better with SIFT.
KLT_CORNERS = 200
KLT_QUALITY = 0.01
KLT_MIN_DISTANCE = 7
KLT_WINDOW = (15, 15)
KLT_LEVELS = 2
PEAK = 255.0  # PSNR of 8-bit frames


@dataclass(frozen=True)
class Quality:
    """The metrics of one stabilised video, and of how it maps its input when that is given.

    Attributes
    ----------
    frames : int
        Output frames scored.
    ss : float
        Stability score, 0-1, higher is steadier: the lower of ``ss_translation`` and
        ``ss_rotation`` (DIFRINT's and DUT's scripts report their mean).
    ss_translation, ss_rotation : float
        The share of the path's spectral energy in FFT components 2-6 (half spectrum, DC left
        out), for the translation ``||t||`` (px) and the rotation (degrees) of the camera path
        tracked in the output.
    ssd : float
        The stability score after the line from each signal's first to its last sample is
        removed, the lower of the two: a path that ends away from its start scores as its shake,
        not as the jump the FFT sees when it wraps around.
    shake_px : float
        Residual shake of the translation, px: the RMS of the detrended x and y paths of the
        frame's centre at periods of at most a sixth of the path (its sine series' components 12
        and up, the FFT's 6 and up), combined as ``sqrt(mean(hx**2 + hy**2))``.
    shake_deg : float
        Residual shake of the rotation about the frame's centre, degrees, the same way.
    cropping_ratio : float or None
        Mean over the frames of ``1 / scale`` of the homography from the input frame to the
        output frame, at most 1; None without the input.
    distortion : float or None
        The worst (lowest) over the frames of the ratio of the two eigenvalues' moduli (smaller
        over larger) of that homography's 2x2 part, 1 for a similarity; None without the input.
    uncovered : float or None
        Mean share, 0-1, of the output frame that no input pixel covers; None without the input.
    itf : float or None
        Inter-frame transformation fidelity, dB: the mean PSNR of consecutive gray output frames
        over the area both show, repeated frames left out; inf if a pair that is not repeated is
        identical, None if every pair is repeated.
    repeated : int
        Consecutive pairs left out of ``itf`` as repeats: identical input frames, or without the
        input identical output frames.
    failed_pairs : int
        Consecutive output frames that could not be tracked (too few matches): their motion is
        taken as the identity.
    failed_frames : int
        Output frames whose homography from the input frame could not be found; they are left out
        of ``cropping_ratio``, ``distortion`` and ``uncovered``. 0 without the input.
    """

    frames: int
    ss: float
    ss_translation: float
    ss_rotation: float
    ssd: float
    shake_px: float
    shake_deg: float
    cropping_ratio: float | None
    distortion: float | None
    uncovered: float | None
    itf: float | None
    repeated: int
    failed_pairs: int = 0
    failed_frames: int = 0

    def to_dict(self) -> dict[str, Any]:
        """The fields as a dict of built-in numbers (and None), in declaration order."""
        return dataclasses.asdict(self)


# --- tracking -----------------------------------------------------------------------------------


class _Tracker(abc.ABC):
    """Features of a frame, their matches in another, and the RANSAC homography they give."""

    def __init__(self) -> None:
        self._cv2 = load("cv2", "egocomp.quality")

    @abc.abstractmethod
    def features(self, gray: np.ndarray) -> Any:
        """What the tracker keeps of one gray frame."""

    @abc.abstractmethod
    def matches(self, a: Any, b: Any) -> tuple[np.ndarray, np.ndarray]:
        """Matched points (K, 2), float32, in frame ``a`` and in frame ``b``."""

    def homography(self, a: Any, b: Any, shape: Sequence[int]) -> np.ndarray | None:
        """The homography from the frame of features ``a`` to that of ``b``, frames of ``shape``
        (H, W); None when there are 10 matches or fewer, RANSAC finds none, or the one it finds
        is no camera's motion."""
        source, target = self.matches(a, b)
        if len(source) <= MIN_MATCHES:
            return None
        matrix, _ = self._cv2.findHomography(source, target, self._cv2.RANSAC, RANSAC_PX)
        if matrix is None or not _is_camera_motion(matrix, source, shape):
            return None
        return np.asarray(matrix, np.float64)


def _is_camera_motion(matrix: np.ndarray, points: np.ndarray, shape: Sequence[int]) -> bool:
    """Whether a homography (scaled so that ``H[2, 2] = 1``, as ``cv2.findHomography`` gives it)
    maps the area its matches cover, and the centre of frames of ``shape``, as a camera's motion
    between two views of the scene in front of it does: with ``w > 0`` at the corners of their
    bounding box and at the centre (no point crosses the line at infinity) and ``det(H) > 0`` (the
    frame is not mirrored). A RANSAC fit to a few matches of a blurred frame, or of matches on one
    side of a frame, can fail either."""
    (x0, y0), (x1, y1) = points.min(axis=0), points.max(axis=0)
    centre = ((shape[1] - 1) / 2, (shape[0] - 1) / 2)
    corners = np.array([[x0, y0], [x1, y0], [x0, y1], [x1, y1], centre], np.float64)
    w = (corners @ matrix[2, :2] + matrix[2, 2]) * np.sign(matrix[2, 2])
    return bool(np.all(w > 0) and np.linalg.det(matrix) * np.sign(matrix[2, 2]) > 0)


class _Sift(_Tracker):
    """SIFT features, matched by brute force with the ratio test, as DIFRINT and DUT do."""

    def __init__(self) -> None:
        super().__init__()
        self._sift = self._cv2.SIFT_create()
        self._matcher = self._cv2.BFMatcher()

    def features(self, gray: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        keypoints, descriptors = self._sift.detectAndCompute(gray, None)
        return np.array([k.pt for k in keypoints], np.float32).reshape(-1, 2), descriptors

    def matches(self, a: Any, b: Any) -> tuple[np.ndarray, np.ndarray]:
        (points_a, desc_a), (points_b, desc_b) = a, b
        if desc_a is None or desc_b is None or len(desc_a) < 2 or len(desc_b) < 2:
            return np.empty((0, 2), np.float32), np.empty((0, 2), np.float32)
        good = [m for m, n in self._matcher.knnMatch(desc_a, desc_b, k=2) if m.distance < RATIO * n.distance]
        return points_a[[m.queryIdx for m in good]], points_b[[m.trainIdx for m in good]]


class _Klt(_Tracker):
    """Shi-Tomasi corners tracked by pyramidal Lucas-Kanade, both at half resolution."""

    def features(self, gray: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        cv2 = self._cv2
        half = cv2.resize(gray, ((gray.shape[1] + 1) // 2, (gray.shape[0] + 1) // 2), interpolation=cv2.INTER_AREA)
        corners = cv2.goodFeaturesToTrack(half, KLT_CORNERS, KLT_QUALITY, KLT_MIN_DISTANCE)
        return half, corners

    def matches(self, a: Any, b: Any) -> tuple[np.ndarray, np.ndarray]:
        (half_a, corners), (half_b, _) = a, b
        if corners is None or half_a.shape != half_b.shape:
            return np.empty((0, 2), np.float32), np.empty((0, 2), np.float32)
        moved, status, _ = self._cv2.calcOpticalFlowPyrLK(
            half_a, half_b, corners, None, winSize=KLT_WINDOW, maxLevel=KLT_LEVELS
        )
        found = status.ravel() == 1
        # A half-resolution pixel's centre is between full-resolution pixels 2x and 2x + 1.
        return 2 * corners.reshape(-1, 2)[found] + 0.5, 2 * moved.reshape(-1, 2)[found] + 0.5


def _tracker(name: str) -> _Tracker:
    if name == "sift":
        return _Sift()
    if name == "klt":
        return _Klt()
    raise ValueError(f"tracker must be one of {', '.join(TRACKERS)}, got {name!r}")


# --- reading frames -----------------------------------------------------------------------------


def _arrays(source: Video, name: str) -> Iterator[np.ndarray]:
    """The frames of a video file, a folder of images, a recording or a sequence of arrays."""
    if isinstance(source, (str, os.PathLike)):
        path = Path(source)
        if not path.exists():
            raise FileNotFoundError(f"{name}: no such file or directory: {path}")
        if path.is_file() and path.suffix.lower() in VIDEO_SUFFIXES:
            yield from (f.image for f in VideoFrames(path) if f.image is not None)
            return
        images = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES) if path.is_dir() else []
        if images:
            yield from (read_image(p) for p in images)
            return
        source = open_recording(path)
    if isinstance(source, Recording):
        for frame in source:
            if frame.image is None:
                raise ValueError(f"{name}: {frame.name or 'a frame'} has no image ({frame.error or 'none recorded'})")
            yield frame.image
        return
    if isinstance(source, np.ndarray) and source.ndim < 3:
        raise ValueError(f"{name} must be a sequence of frames, got one array of shape {source.shape}")
    yield from source


@overload
def track(frames: Video, *, tracker: str = ..., return_failed: Literal[False] = ...) -> np.ndarray: ...
@overload
def track(frames: Video, *, tracker: str = ..., return_failed: Literal[True]) -> tuple[np.ndarray, np.ndarray]: ...
def track(
    frames: Video, *, tracker: str = "sift", return_failed: bool = False
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """The camera motion between consecutive frames, tracked in the frames themselves.

    Parameters
    ----------
    frames : path, Recording or iterable of ndarray
        A video file, a folder of images, a recording :func:`egocomp.io.open_recording` opens, or
        frames of shape (H, W) or (H, W, 3) (BGR), uint8.
    tracker : {"sift", "klt"}
        ``"sift"``: SIFT matches with the ratio test at 0.7 and a RANSAC homography (5 px), as
        DIFRINT's and DUT's evaluation code. ``"klt"``: Shi-Tomasi corners tracked by pyramidal
        Lucas-Kanade at half resolution, then the same RANSAC; a few ms a 640x480 frame.
    return_failed : bool
        Also return which pairs could not be tracked.

    Returns
    -------
    homographies : ndarray of shape (N - 1, 3, 3), float64
        ``homographies[k]`` maps frame ``k``'s pixel coordinates to frame ``k + 1``'s; the
        identity where tracking failed (10 or fewer matches, or no RANSAC fit).
    failed : ndarray of shape (N - 1,), bool
        Only with ``return_failed``: the pairs that were not tracked.

    Raises
    ------
    ValueError
        An unknown ``tracker``, or a frame that is not gray, BGR or BGRA.
    TypeError
        A frame that is not a uint8 array.
    MissingExtra
        OpenCV is not installed.
    """
    path = PathTracker(tracker=tracker)
    for k, frame in enumerate(_arrays(frames, "frames")):
        path.add(to_gray(frame, f"frames frame {k}"))
    return (path.homographies, path.failed) if return_failed else path.homographies


class PathTracker:
    """The camera path tracked frame by frame, as :func:`track` does for a whole video: for a
    stabiliser that scores its output as it writes it (``egocomp stabilize``'s summary).

    Parameters
    ----------
    tracker : {"sift", "klt"}
        As for :func:`track`.
    """

    def __init__(self, *, tracker: str = "sift") -> None:
        self._method = _tracker(tracker)
        self._previous: Any = None
        self._homographies: list[np.ndarray] = []
        self._failed: list[bool] = []
        self._shape: tuple[int, int] | None = None

    def add(self, gray: np.ndarray) -> None:
        """The next frame, gray uint8 (H, W)."""
        self._shape = gray.shape[:2]
        features = self._method.features(gray)
        if self._previous is not None:
            matrix = self._method.homography(self._previous, features, gray.shape)
            self._failed.append(matrix is None)
            self._homographies.append(np.eye(3) if matrix is None else matrix)
        self._previous = features

    @property
    def homographies(self) -> np.ndarray:
        """(N − 1, 3, 3) float64: frame k to frame k + 1, the identity where tracking failed."""
        return np.array(self._homographies, np.float64).reshape(-1, 3, 3)

    @property
    def failed(self) -> np.ndarray:
        """(N − 1,) bool: the pairs that were not tracked."""
        return np.array(self._failed, bool)

    @property
    def shape(self) -> tuple[int, int] | None:
        """The last frame's (height, width), None before the first."""
        return self._shape


# --- the path's metrics -------------------------------------------------------------------------


def _stability(signal: np.ndarray) -> float:
    """Liu et al. 2013's stability score of one 1-D signal, as DIFRINT computes it: the FFT's
    power without DC, its first half, and the share of it in the first five components."""
    if np.sqrt(np.mean((signal - signal.mean()) ** 2)) < MOTIONLESS:
        return 1.0
    power = np.abs(np.fft.fft(signal)) ** 2
    power = power[1:]
    power = power[: len(power) // 2]
    return float(power[:LOW_BAND].sum() / power.sum())


def _detrend(signal: np.ndarray) -> np.ndarray:
    """The signal less the line from its first sample to its last."""
    ramp = np.linspace(0.0, 1.0, len(signal))
    return signal - (signal[0] + (signal[-1] - signal[0]) * ramp)


def _high_band(signal: np.ndarray) -> np.ndarray:
    """The part of a detrended signal (0 at both ends) at periods of at most a sixth of its span,
    what the stability score's low band (FFT indices 1-5) and the DC do not hold: its sine series'
    components 12 and up, taken as the FFT of its odd extension about both ends. That extension
    keeps the signal's value and slope where it wraps around, so a smooth motion that ends at a
    speed it did not start at leaves no tail of harmonics (the FFT of the signal itself would see
    a kink there)."""
    odd = np.concatenate([signal, -signal[-2:0:-1]])
    spectrum = np.fft.rfft(odd)
    spectrum[: 2 * (LOW_BAND + 1)] = 0
    return np.fft.irfft(spectrum, len(odd))[: len(signal)]


def path_quality(homographies: np.ndarray | Sequence[np.ndarray], *, shape: Sequence[int]) -> dict[str, float]:
    """The stability scores and residual shake of a camera path.

    The path is the product of the inter-frame homographies in DIFRINT's order,
    ``P_k = H_0 @ H_1 @ ... @ H_k``. The scores read two 1-D signals from it as the published
    scripts do, in pixel coordinates: the translation ``||(P[0, 2], P[1, 2])||`` (px) and the
    rotation ``atan2(−P[0, 1], P[1, 1])`` (degrees), one sample a homography: the angle of the
    image's y axis, which for a similarity is the scripts' ``atan2(P[1, 0], P[0, 0])`` and which the
    perspective a pan and a tilt accumulate bends far less.

    The shake reads the path the frame's centre takes. Each homography, expressed about the centre
    (``C⁻¹ H_k C``, ``C`` the shift from the corner to the centre, scaled so that its ``[2, 2]`` is
    1), gives the rigid motion that moves the centre where it moves it and turns the image's x axis
    as it turns it there (the first column of its Jacobian at the centre). The path is the product
    of those motions in the same order, and the shake reads its centre's translation (px) and its
    accumulated turn (degrees). So a roll about the centre moves nothing, a tilt or a pan about it
    turns nothing, and neither does the shear a rolling shutter adds to a pan, which slants the
    image's columns but not its rows: on the shared clip the turn of each pair so read agrees with
    the motion capture's roll to 0.13° RMS, the y axis's to 0.54°. The products of the homographies
    themselves drift far from any one camera's map over a long clip (their ``[2, 2]`` goes through 0
    about the centre), those of rigid motions do not.

    Parameters
    ----------
    homographies : array_like of shape (N - 1, 3, 3)
        Inter-frame homographies, frame ``k`` to ``k + 1`` (:func:`track`); at least 12.
    shape : (int, int)
        The frames' (height, width): where their centre is.

    Returns
    -------
    dict
        ``ss``, ``ss_translation``, ``ss_rotation``, ``ssd``, ``shake_px`` and ``shake_deg``, as
        :class:`Quality` defines them.

    Raises
    ------
    ValueError
        ``homographies`` is not of shape (M, 3, 3), has fewer than 12, or is not finite; one maps
        the frame's centre to or beyond the line at infinity; or ``shape`` is not (H, W) with both
        at least 2.
    """
    stack = np.asarray(homographies, np.float64)
    if stack.ndim != 3 or stack.shape[1:] != (3, 3):
        raise ValueError(f"homographies must have shape (M, 3, 3), got {stack.shape}")
    if len(stack) < MIN_PATH:
        raise ValueError(
            f"the stability score needs at least {MIN_PATH} homographies ({MIN_PATH + 1} frames), got {len(stack)}"
        )
    if not np.all(np.isfinite(stack)):
        raise ValueError("homographies must be finite")
    h, w = _size(shape, "shape")
    path = _product(stack)
    translation = np.hypot(path[:, 0, 2], path[:, 1, 2])
    rotation = np.degrees(np.arctan2(-path[:, 0, 1], path[:, 1, 1]))
    ss_translation, ss_rotation = _stability(translation), _stability(rotation)
    about, turned = _in_plane_path(stack, h, w)
    hx, hy, ht = (_high_band(_detrend(s)) for s in (about[:, 0, 2], about[:, 1, 2], np.degrees(turned)))
    return {
        "ss": min(ss_translation, ss_rotation),
        "ss_translation": ss_translation,
        "ss_rotation": ss_rotation,
        "ssd": min(_stability(_detrend(translation)), _stability(_detrend(rotation))),
        "shake_px": float(np.sqrt(np.mean(hx**2 + hy**2))),
        "shake_deg": float(np.sqrt(np.mean(ht**2))),
    }


def _in_plane_path(stack: np.ndarray, h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    """The camera path of a stack of inter-frame homographies as the product of each one's
    in-plane motion at the frame's centre (:func:`path_quality`), and its accumulated turn in
    radians.

    Raises
    ------
    ValueError
        A homography maps the centre to or beyond the line at infinity.
    """
    centre = np.array([[1.0, 0.0, (w - 1) / 2], [0.0, 1.0, (h - 1) / 2], [0.0, 0.0, 1.0]])
    q = np.linalg.inv(centre) @ stack @ centre
    beyond = np.flatnonzero(q[:, 2, 2] * np.sign(stack[:, 2, 2]) <= 0)
    if len(beyond):
        raise ValueError(f"homography {beyond[0]} maps the frame's centre to or beyond the line at infinity")
    q = q / q[:, 2:3, 2:3]
    # Where the centre goes, and the direction the image's x axis leaves it in: the first column
    # of the homography's Jacobian there, (q[0, 0] − q[0, 2] q[2, 0], q[1, 0] − q[1, 2] q[2, 0]).
    turn = np.arctan2(q[:, 1, 0] - q[:, 1, 2] * q[:, 2, 0], q[:, 0, 0] - q[:, 0, 2] * q[:, 2, 0])
    steps = np.zeros_like(q)
    steps[:, 0, 0] = steps[:, 1, 1] = np.cos(turn)
    steps[:, 1, 0], steps[:, 0, 1] = np.sin(turn), -np.sin(turn)
    steps[:, :2, 2] = q[:, :2, 2]
    steps[:, 2, 2] = 1.0
    return _product(steps), np.cumsum(turn)


def _product(stack: np.ndarray) -> np.ndarray:
    """The running products ``M_0 @ M_1 @ ... @ M_k`` of a stack of 3x3 matrices."""
    out = np.empty_like(stack)
    accumulated = np.eye(3)
    for k, matrix in enumerate(stack):
        accumulated = accumulated @ matrix
        out[k] = accumulated
    return out


def windowed_shake(
    homographies: np.ndarray | Sequence[np.ndarray], window: int, *, shape: Sequence[int]
) -> tuple[float, float]:
    """The residual shake of a camera path over windows of a fixed length: the mean, over every run
    of ``window`` consecutive inter-frame homographies (``window + 1`` frames), of
    :func:`path_quality`'s ``shake_px`` and ``shake_deg`` of that run alone.

    The shake of a whole path is its part above the low band of that path, periods shorter than a
    sixth of its length: on a short clip that is the shake, on a long one it takes in slow, intended
    motion. Over windows of a fixed duration the band is the same whatever the length, and a score
    no longer rests on one stretch's spectrum.

    Parameters
    ----------
    homographies : array_like of shape (N - 1, 3, 3)
        Inter-frame homographies (:func:`track`).
    window : int
        Homographies a window, at least 12 and at most their number.
    shape : (int, int)
        The frames' (height, width), as for :func:`path_quality`.

    Returns
    -------
    (float, float)
        The mean shake in px and in degrees.

    Raises
    ------
    TypeError
        ``window`` is not an int.
    ValueError
        ``window`` out of range, or homographies :func:`path_quality` refuses.
    """
    stack = np.asarray(homographies, np.float64)
    n = len(stack) if stack.ndim else 0
    integer("window", window, low=MIN_PATH, high=None)
    if window > n:
        raise ValueError(f"window must be at most the {n} homographies, got {window}")
    runs = [path_quality(stack[k : k + window], shape=shape) for k in range(n - window + 1)]
    return float(np.mean([r["shake_px"] for r in runs])), float(np.mean([r["shake_deg"] for r in runs]))


# --- coverage -----------------------------------------------------------------------------------


def _clip(polygon: np.ndarray, normal: np.ndarray, offset: float) -> np.ndarray:
    """Sutherland-Hodgman: the part of ``polygon`` (K, 2) where ``polygon @ normal >= offset``."""
    if len(polygon) == 0:
        return polygon
    side = polygon @ normal - offset
    kept = []
    for k in range(len(polygon)):
        j = (k + 1) % len(polygon)
        if side[k] >= 0:
            kept.append(polygon[k])
        if (side[k] >= 0) != (side[j] >= 0):
            kept.append(polygon[k] + (polygon[j] - polygon[k]) * (side[k] / (side[k] - side[j])))
    return np.array(kept).reshape(-1, 2)


def _area(polygon: np.ndarray) -> float:
    if len(polygon) < 3:
        return 0.0
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _as_homography(matrix: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
    m = np.asarray(matrix, np.float64)
    if m.shape == (2, 3):
        m = np.vstack([m, [0.0, 0.0, 1.0]])
    if m.shape != (3, 3):
        raise ValueError(f"matrix must have shape (3, 3) or (2, 3), got {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError("matrix must be finite")
    return m


def _size(shape: Sequence[int], name: str) -> tuple[int, int]:
    if len(shape) < 2 or min(shape[0], shape[1]) < 2:
        raise ValueError(f"{name} must be (H, W) with H, W >= 2, got {tuple(shape)}")
    return int(shape[0]), int(shape[1])


def uncovered_share(
    matrix: np.ndarray | Sequence[Sequence[float]], shape: Sequence[int], *, input_shape: Sequence[int] | None = None
) -> float:
    """The share of an output frame that no input pixel covers.

    The input frame's rectangle of pixel centres, ``[0, W - 1] x [0, H - 1]``, is carried by the
    input-to-output map and clipped exactly to the output's rectangle (Sutherland-Hodgman);
    what the output rectangle keeps outside it is uncovered. Where the map sends input points to
    infinity (a homography's horizon crosses the frame), the input rectangle is first clipped to
    the side the output sees.

    Parameters
    ----------
    matrix : array_like of shape (3, 3) or (2, 3)
        Maps **input** pixel coordinates to **output** ones (for the map that warps an output
        frame from its input, ``cv2.warpPerspective(input, matrix, ...)``, this is ``matrix``;
        for an output-to-input map, pass its inverse).
    shape : sequence of int
        The output frame's shape, (H, W) or (H, W, C).
    input_shape : sequence of int, optional
        The input frame's, if not ``shape``.

    Returns
    -------
    float
        0 when the input covers the whole output, 1 when it covers none of it.

    Raises
    ------
    ValueError
        ``matrix`` is not 3x3 or 2x3, or not finite; a shape is not (H, W) with H, W >= 2.
    """
    m = _as_homography(matrix)
    h, w = _size(shape, "shape")
    ih, iw = _size(shape if input_shape is None else input_shape, "input_shape")
    corners = np.array([[0, 0], [iw - 1, 0], [iw - 1, ih - 1], [0, ih - 1]], np.float64)
    # Keep the input points the map sends in front of the camera (w > 0), a hair away from w = 0.
    scale = np.abs(m[2, :2]).sum() * max(iw, ih) + abs(m[2, 2])
    corners = _clip(corners, m[2, :2], 1e-9 * scale - m[2, 2])
    if len(corners) == 0:
        return 1.0
    mapped = np.c_[corners, np.ones(len(corners))] @ m.T
    polygon = mapped[:, :2] / mapped[:, 2:]
    for normal, offset in (([1, 0], 0.0), ([-1, 0], -(w - 1.0)), ([0, 1], 0.0), ([0, -1], -(h - 1.0))):
        polygon = _clip(polygon, np.array(normal, np.float64), offset)
    covered = _area(polygon) / ((w - 1) * (h - 1))
    return float(min(max(1.0 - covered, 0.0), 1.0))


# --- scoring a video ----------------------------------------------------------------------------


def _crop(matrix: np.ndarray) -> float:
    """One over the scale of an input-to-output homography, from its first row (DUT's
    correction of DIFRINT's ``sqrt(M[0, 0] * M[1, 1])``)."""
    return 1.0 / float(np.hypot(matrix[0, 0], matrix[0, 1]))


def _distortion(matrix: np.ndarray) -> float:
    """The moduli of the eigenvalues of the homography's 2x2 part, the smaller over the larger:
    1 for a similarity, whose two eigenvalues are a conjugate pair."""
    moduli = np.sort(np.abs(np.linalg.eigvals(matrix[:2, :2])))
    return float(moduli[0] / moduli[1])


def _covered_mask(matrix: np.ndarray | None, shape: tuple[int, int], input_shape: tuple[int, int]) -> np.ndarray:
    """The output pixels an input pixel lands on (all of them when the map is not known)."""
    if matrix is None:
        return np.ones(shape, bool)
    cv2 = load("cv2", "egocomp.quality")
    ones = np.ones(input_shape, np.uint8)
    return cv2.warpPerspective(ones, matrix, (shape[1], shape[0]), flags=cv2.INTER_NEAREST, borderValue=0) > 0


def _psnr(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float | None:
    """PSNR (dB) of two gray frames over ``mask``; None if the mask is empty."""
    if not mask.any():
        return None
    mse = float(np.mean((a[mask].astype(np.float64) - b[mask].astype(np.float64)) ** 2))
    return math.inf if mse == 0 else 10 * math.log10(PEAK**2 / mse)


def score(video: Video, input: Video | None = None, *, tracker: str = "sift", max_frames: int | None = None) -> Quality:
    """Score a stabilised video, and how it maps its input when that is given.

    The camera path is tracked in the output itself (:func:`track`); the cropping ratio,
    distortion and uncovered share come from the homography from each input frame to its output
    frame, found the same way.

    Parameters
    ----------
    video : path, Recording or iterable of ndarray
        The stabilised video: a video file (PyAV), a folder of images (name order), a recording
        :func:`egocomp.io.open_recording` opens (its images), or uint8 frames (H, W) or
        (H, W, 3) BGR. At least 13 frames.
    input : same as ``video``, optional
        The video it was made from, frame for frame.
    tracker : {"sift", "klt"}
        How frames are matched (:func:`track`). The field's figures are SIFT's.
    max_frames : int, optional
        Score only the first ``max_frames`` frames.

    Returns
    -------
    Quality

    Raises
    ------
    ValueError
        An unknown ``tracker``; ``max_frames`` below 13; fewer than 13 frames; a frame that is not
        gray, BGR or BGRA; ``input`` with another number of frames than ``video``, or frames of
        another size.
    TypeError
        A frame that is not a uint8 array.
    FileNotFoundError
        A path does not exist.
    MissingExtra
        OpenCV (or, for a video file, PyAV) is not installed.
    """
    method = _tracker(tracker)
    if max_frames is not None and (isinstance(max_frames, bool) or max_frames < MIN_PATH + 1):
        raise ValueError(f"max_frames must be at least {MIN_PATH + 1}, got {max_frames!r}")
    outputs = _arrays(video, "video")
    inputs = None if input is None else _arrays(input, "input")
    homographies: list[np.ndarray] = []
    failed_pairs = failed_frames = repeated = 0
    crops: list[float] = []
    distortions: list[float] = []
    uncovered: list[float] = []
    psnrs: list[float] = []
    previous: tuple[Any, np.ndarray, np.ndarray, np.ndarray] | None = None  # features, gray, mask, frame
    shape = (0, 0)
    k = 0
    while max_frames is None or k < max_frames:
        frame = next(outputs, None)
        source = None if inputs is None else next(inputs, None)
        if frame is None or (inputs is not None and source is None):
            if frame is not None or source is not None:
                more, fewer = ("video", "input") if frame is not None else ("input", "video")
                raise ValueError(f"{fewer} has {k} frames and {more} more: they must have one each")
            break
        gray = to_gray(frame, f"video frame {k}")
        shape = gray.shape[:2]
        features = method.features(gray)
        mask = np.ones(gray.shape, bool)
        if source is not None:
            source_gray = to_gray(source, f"input frame {k}")
            # The same image gives the same features: do not detect them twice.
            same = source_gray.shape == gray.shape and np.array_equal(source_gray, gray)
            matrix = method.homography(features if same else method.features(source_gray), features, gray.shape)
            if matrix is None:
                failed_frames += 1
            else:
                crops.append(_crop(matrix))
                distortions.append(_distortion(matrix))
                uncovered.append(uncovered_share(matrix, gray.shape, input_shape=source_gray.shape))
            mask = _covered_mask(matrix, gray.shape, source_gray.shape)
        if previous is not None:
            prev_features, prev_gray, prev_mask, prev_frame = previous
            if prev_gray.shape != gray.shape:
                raise ValueError(f"video frame {k} is {gray.shape}, frame {k - 1} {prev_gray.shape}")
            inter = method.homography(prev_features, features, gray.shape)
            failed_pairs += inter is None
            homographies.append(np.eye(3) if inter is None else inter)
            reference, current = (np.asarray(prev_frame), np.asarray(source if source is not None else frame))
            if reference.shape == current.shape and np.array_equal(reference, current):
                repeated += 1
            else:
                value = _psnr(prev_gray, gray, prev_mask & mask)
                if value is not None:
                    psnrs.append(value)
        previous = (features, gray, mask, source if source is not None else frame)
        k += 1
    if k < MIN_PATH + 1:
        raise ValueError(f"the stability score needs at least {MIN_PATH + 1} frames, got {k}")
    path = path_quality(np.array(homographies), shape=shape)
    return Quality(
        frames=k,
        **path,
        cropping_ratio=min(float(np.mean(crops)), 1.0) if crops else None,
        distortion=min(distortions) if distortions else None,
        uncovered=float(np.mean(uncovered)) if uncovered else None,
        itf=float(np.mean(psnrs)) if psnrs else None,
        repeated=repeated,
        failed_pairs=failed_pairs,
        failed_frames=failed_frames,
    )


# --- the command --------------------------------------------------------------------------------


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``egocomp quality`` subcommand on ``subparsers``, whose :func:`run` runs it.

    Returns
    -------
    argparse.ArgumentParser
        The subcommand's parser.
    """
    p = subparsers.add_parser(
        "quality",
        help="score a stabilised video: stability (SS, SSd), residual shake, cropping ratio, distortion, "
        "uncovered share and ITF",
    )
    p.add_argument("video", metavar="VIDEO", help="the stabilised video: a video file or a folder of frames")
    p.add_argument(
        "--input",
        metavar="RECORDING",
        help="what it was made from (a recording, a video or a folder of frames), frame for frame: "
        "adds the cropping ratio, distortion and uncovered share",
    )
    p.add_argument("--json", metavar="FILE", help="also write the scores to FILE as JSON")
    p.add_argument(
        "--tracker",
        choices=TRACKERS,
        default="sift",
        help="how frames are matched: sift (the field's, default) or klt (a few ms a frame)",
    )
    p.add_argument("--max-frames", type=int, metavar="N", help="score only the first N frames")
    return p


# Rows of the table: field, label, unit, format.
_ROWS = (
    ("ss", "stability score SS", "", "{:.3f}"),
    ("ss_translation", "  translation", "", "{:.3f}"),
    ("ss_rotation", "  rotation", "", "{:.3f}"),
    ("ssd", "detrended SSd", "", "{:.3f}"),
    ("shake_px", "residual shake", "px", "{:.2f}"),
    ("shake_deg", "residual shake", "°", "{:.3f}"),
    ("cropping_ratio", "cropping ratio", "", "{:.3f}"),
    ("distortion", "distortion", "", "{:.3f}"),
    ("uncovered", "uncovered", "%", "{:.2f}"),
    ("itf", "ITF", "dB", "{:.2f}"),
    ("repeated", "repeated pairs", "", "{}"),
    ("failed_pairs", "untracked pairs", "", "{}"),
    ("failed_frames", "unmatched frames", "", "{}"),
)


def _table(quality: Quality) -> str:
    lines = [f"{quality.frames} frames"]
    for name, label, unit, form in _ROWS:
        value = getattr(quality, name)
        if name == "uncovered" and value is not None:
            value = 100 * value
        text = "-" if value is None else form.format(value)
        lines.append(f"{label:<20} {text:>9} {unit}".rstrip())
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Run ``egocomp quality`` with the arguments :func:`add_parser` parsed: print the scores as a
    table and, with ``--json``, write them.

    Returns
    -------
    int
        0 when the video is scored; 2, with one line on stderr, when an input is missing or
        unreadable, too short, or a library is missing.
    """
    try:
        quality = score(args.video, args.input, tracker=args.tracker, max_frames=args.max_frames)
        if args.json:
            out = Path(args.json)
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(json.dumps(quality.to_dict(), indent=2) + "\n", encoding="utf-8")
    except (OSError, ValueError, TypeError, MissingExtra) as exc:
        print(f"egocomp quality: {exc}", file=sys.stderr)
        return 2
    print(_table(quality))
    return 0
