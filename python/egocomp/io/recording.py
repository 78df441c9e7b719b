"""What every reader gives: a :class:`Recording` of :class:`Frame` records, one an instant."""

from __future__ import annotations

import abc
import bisect
import itertools
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..camera import Intrinsics
from ..config import DepthKind

__all__ = ["TIMESTAMP_TOLERANCE", "Frame", "Recording", "associate"]

# s: two streams' samples are one instant if their stamps are this close (TUM RGB-D's associate.py).
TIMESTAMP_TOLERANCE = 0.02


@dataclass(frozen=True)
class Frame:
    """One instant of a recording: its depth frame and the camera image taken with it.

    It unpacks as ``timestamp, depth, image = frame``.

    Attributes
    ----------
    timestamp : float or None
        Seconds (the recording's clock), None if the format has none.
    depth : ndarray of shape (H, W) or None
        As stored: uint16 range, uint8 disparity, or float32 range in metres. None if it could not
        be read or is missing; ``error`` says why.
    image : ndarray of shape (H, W) or (H, W, 3) or None
        uint8, gray or BGR (OpenCV's order). None if the recording has no images, or this one could
        not be read (then ``error`` says why).
    name : str
        What the frame is called in the recording (its file names, or its topic and stamp).
    error : str or None
        Why the frame cannot be used: a file that is missing or unreadable, named.
    """

    timestamp: float | None
    depth: np.ndarray | None
    image: np.ndarray | None
    name: str = ""
    error: str | None = field(default=None)

    def __iter__(self) -> Iterator[object]:
        return iter((self.timestamp, self.depth, self.image))


RATE_FRAMES = 31  # Recording.frame_rate: the median step of the first this many timestamps


class Recording(abc.ABC):
    """A recording a reader opened: iterate it for its frames, in order, as often as needed.

    Attributes
    ----------
    path : str
        Where it was read from.
    depth_kind : {"auto", "range", "disparity"}
        How its depth frames read (:attr:`egocomp.EstimatorConfig.depth_kind`; "auto": as their
        dtype says, uint8 disparity and the others range).
    depth_scale : float or None
        Depth units a metre for range (TUM RGB-D: 5000, RealSense and Kinect raw: 1000), None if
        not known.
    has_images : bool
        Whether its frames carry camera images.
    intrinsics : egocomp.Intrinsics or None
        The depth camera's intrinsics where the recording carries them (a 7-Scenes
        ``camera-intrinsics.txt``, a bag's ``camera_info``), None if it does not.
    """

    path: str
    depth_kind: DepthKind = "auto"
    depth_scale: float | None = None
    has_images: bool = False
    intrinsics: Intrinsics | None = None

    @abc.abstractmethod
    def __len__(self) -> int:
        """The number of frames it yields."""

    @abc.abstractmethod
    def __iter__(self) -> Iterator[Frame]:
        """Its frames, in order; every instant is yielded, a bad one with ``error`` set."""

    def stamps(self) -> Iterator[float | None]:
        """Its frames' timestamps, in order, as they are read: a format that keeps them apart from
        the frames (a list file, an array, the file names, a bag's headers) gives them without
        decoding a frame, and a caller that needs only the first few reads only those."""
        return (frame.timestamp for frame in self)

    def frame_rate(self, default: float = 30.0) -> float:
        """Frames a second: the median step of its first :data:`RATE_FRAMES` timestamps, or
        ``default`` without two increasing ones."""
        stamps = [t for t in itertools.islice(self.stamps(), RATE_FRAMES) if t is not None]
        steps = np.diff(stamps)
        steps = steps[steps > 0]
        return float(1.0 / np.median(steps)) if steps.size else default

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.path!r}, {len(self)} frames)"


def associate(
    leading: Sequence[float], following: Sequence[float], tolerance: float = TIMESTAMP_TOLERANCE
) -> list[int | None]:
    """For each stamp of ``leading``, the index of the nearest stamp of ``following`` (sorted), or
    None if none is closer than ``tolerance`` seconds."""
    out: list[int | None] = []
    for t in leading:
        i = bisect.bisect_left(following, t)
        near = [j for j in (i - 1, i) if 0 <= j < len(following)]
        best = min(near, key=lambda j: abs(following[j] - t), default=None)
        out.append(best if best is not None and abs(following[best] - t) < tolerance else None)
    return out
