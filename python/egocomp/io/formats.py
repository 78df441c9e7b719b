"""Which reader a recording takes: :func:`open_recording` tells the format from the path."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from ..config import DepthKind
from .files import FolderRecording, StackRecording, TumRecording
from .recording import Recording

__all__ = ["FORMATS", "detect", "looks_like_range", "open_recording"]

FORMATS = ("folder", "tum", "stack", "bag")


def detect(path: Path | str) -> str:
    """The format of the recording at ``path``: ``"tum"`` for a folder with ``depth.txt``,
    ``"bag"`` for a ROS 1 or RealSense ``.bag``, a ROS 2 bag folder (``metadata.yaml``) or an
    ``.mcap`` / ``.db3`` file, ``"stack"`` for ``.npy`` / ``.npz``, ``"folder"`` for any other folder.

    Raises
    ------
    FileNotFoundError
        Nothing is at ``path``.
    ValueError
        A file of another kind (naming its suffix and the kinds read).
    """
    p = Path(path)
    if p.is_dir():
        if (p / "depth.txt").is_file():
            return "tum"
        if (p / "metadata.yaml").is_file():
            return "bag"
        return "folder"
    if not p.exists():
        raise FileNotFoundError(f"{p} is missing")
    suffix = p.suffix.lower()
    if suffix in (".bag", ".mcap", ".db3"):
        return "bag"
    if suffix in (".npy", ".npz"):
        return "stack"
    raise ValueError(
        f"{p}: a recording is a folder (depth frames, the TUM RGB-D layout or a ROS 2 bag), a .bag, "
        f".mcap or .db3 bag, or a .npy / .npz stack; got a {suffix or 'suffix-less'} file"
    )


def open_recording(
    path: Path | str,
    *,
    images: Path | str | None = None,
    format: str | None = None,
    depth_topic: str | None = None,
    image_topic: str | None = None,
    depth_kind: DepthKind | None = None,
    depth_scale: float | None = None,
) -> Recording:
    """Open a recording of any format egocomp reads.

    Parameters
    ----------
    path : path
        The recording (see :func:`detect`).
    images : path, optional
        For a folder of depth frames: the folder of images, or a video, of the same instants.
    format : {"folder", "tum", "stack", "bag"}, optional
        The format, if not the one :func:`detect` tells.
    depth_topic, image_topic : str, optional
        A bag's topics (see :class:`egocomp.io.bags.BagRecording`).
    depth_kind : {"auto", "range", "disparity"}, optional
        How the depth reads, if not the format's default.
    depth_scale : float, optional
        Depth units a metre, if not the format's default (TUM 5000, raw 16-bit 1000).

    Raises
    ------
    FileNotFoundError, ValueError
        As the reader raises them, naming the path; ``ValueError`` for an option the format does
        not take, or a ``depth_scale`` that is not finite and > 0.

    Warns
    -----
    UserWarning
        Once, if ``depth_kind`` is not given and the first 8-bit depth frame looks like range
        rather than the disparity 8-bit depth is read as (:func:`looks_like_range`).
    """
    if depth_scale is not None and not (isinstance(depth_scale, (int, float)) and 0 < depth_scale < math.inf):
        raise ValueError(f"depth_scale must be finite and > 0 (depth units a metre), got {depth_scale!r}")
    kind = format or detect(path)
    if kind not in FORMATS:
        raise ValueError(f"format must be one of {', '.join(map(repr, FORMATS))}, got {kind!r}")
    if images is not None and kind != "folder":
        raise ValueError(f"images are given beside a folder of depth frames, not a {kind} recording")
    if (depth_topic or image_topic) and kind != "bag":
        raise ValueError(f"topics are a bag's, not a {kind} recording's")
    recording: Recording
    if kind == "folder":
        recording = FolderRecording(path, images, depth_kind=depth_kind or "auto", depth_scale=depth_scale)
    elif kind == "tum":
        recording = TumRecording(path, depth_kind=depth_kind or "range", depth_scale=depth_scale or 5000.0)
    elif kind == "stack":
        recording = StackRecording(path, depth_kind=depth_kind or "auto", depth_scale=depth_scale)
    else:
        from .bags import BagRecording

        recording = BagRecording(path, depth_topic=depth_topic, image_topic=image_topic, depth_scale=depth_scale)
        if depth_kind is not None:
            recording.depth_kind = depth_kind
    if recording.depth_kind == "auto":
        first = next((f.depth for f in recording if f.depth is not None), None)
        if first is not None and looks_like_range(first):
            warnings.warn(
                f"{recording.path}: its 8-bit depth is brighter at the top of the view than at the bottom, as "
                "range (larger = farther) is where the ground is nearest at the bottom; it is read as disparity "
                "(brighter = nearer): pass --depth-kind range (depth_kind='range') if it is range, or "
                "--depth-kind disparity to keep it so",
                UserWarning,
                stacklevel=2,
            )
    return recording


# Levels of 256: how much brighter the top of an 8-bit frame must be than its bottom to read as range.
RANGE_MARGIN = 16
# The share of the rows at the top and at the bottom that are compared.
RANGE_BAND = 0.2


def looks_like_range(depth: np.ndarray) -> bool:
    """Whether an 8-bit depth frame looks like range (larger = farther) rather than disparity.

    A walking or hand-held camera looks ahead over the ground, which fills the bottom of the view
    and is nearest there, while the top sees the far end of the scene. So in disparity (brighter =
    nearer) the bottom rows are brighter than the top rows, and in range the top rows are. The
    frame looks like range if the median of the valid (non-zero) pixels of its top fifth exceeds
    that of its bottom fifth by more than :data:`RANGE_MARGIN` levels. A frame that is not uint8,
    or has no valid pixel in either band, does not.
    """
    if depth.dtype != np.uint8 or depth.ndim != 2:
        return False
    band = max(1, round(RANGE_BAND * depth.shape[0]))
    top, bottom = depth[:band], depth[-band:]
    top, bottom = top[top > 0], bottom[bottom > 0]
    if not (top.size and bottom.size):
        return False
    return float(np.median(top)) > float(np.median(bottom)) + RANGE_MARGIN
