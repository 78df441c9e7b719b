"""ROS bags as a :class:`Recording`: ROS 1 ``.bag`` files, ROS 2 bags (SQLite or MCAP storage) and
RealSense ``.bag`` recordings, read with ``rosbags`` (no ROS install needed).

A bag holds many topics; a recording reads two of them, a depth topic and, if there is one, a camera
image topic. Each image message is then an instant, paired with the depth message nearest its header
stamp (as TUM RGB-D's ``associate.py`` pairs files); without an image topic each depth message is one.
Both topics are streamed, each in its recorded order, so a bag of any length is read in bounded
memory.
"""

from __future__ import annotations

import math
import re
import struct
from collections import deque
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

try:
    import cv2
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.image import ImageError, compressed_image_to_cvimage, image_to_cvimage
    from rosbags.typesys import Stores, get_typestore
except ImportError as exc:
    raise ImportError(
        "egocomp.io.bags reads bags with rosbags, rosbags-image and OpenCV: "
        "pip install rosbags rosbags-image opencv-python-headless"
    ) from exc

from ..camera import Intrinsics
from ..config import DepthKind
from .files import PNG_SIGNATURE, decode_image
from .recording import TIMESTAMP_TOLERANCE, Frame, Recording

__all__ = ["BagRecording", "Topic", "list_topics"]

IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")

# sensor_msgs/Image encodings read, by role: (dtype, channels). Depth is range; ROS REP 118 has
# 16UC1 in millimetres and 32FC1 in metres, and RealSense writes its Z16 stream as mono16.
DEPTH_ENCODINGS = {"16UC1": (np.uint16, 1), "mono16": (np.uint16, 1), "32FC1": (np.float32, 1)}
IMAGE_ENCODINGS = {
    "mono8": (np.uint8, 1),
    "bgr8": (np.uint8, 3),
    "rgb8": (np.uint8, 3),
    "bgra8": (np.uint8, 4),
    "rgba8": (np.uint8, 4),
}
# Depth units a metre when the bag does not say: REP 118's millimetres for integer depth.
DEFAULT_SCALES = {np.dtype(np.uint16): 1000.0, np.dtype(np.float32): 1.0}

# RealSense's recorder names its streams /device_<d>/sensor_<s>/<Stream>_<i>/image/data and keeps a
# sensor's options, Depth_Units (metres a depth unit) among them, in .../sensor_<s>/option/<Name>/value.
REALSENSE_DEPTH = re.compile(r"(/device_\d+/sensor_\d+)/Depth_\d+/image/data")
REALSENSE_COLOR = re.compile(r"/device_\d+/sensor_\d+/Color_\d+/image/data")
REALSENSE_UNITS = "{sensor}/option/Depth_Units/value"

# compressed_depth_image_transport puts a ConfigHeader (int32 format, float32 depthParam[2]) before
# the PNG; depthParam are the quantisation's a and b for 32FC1 (depth = a / (stored - b)).
COMPRESSED_DEPTH_HEADER = struct.Struct("<i2f")

# Bags written without message definitions (ROS 2 before Iron) are read with these types; the image
# messages have not changed between distributions.
_DEFAULT_TYPESTORE = get_typestore(Stores.LATEST)


class _Undecodable(ValueError):
    """A message that is not a depth frame or image this reader can decode; the message says why."""


# What decoding one message can raise (_Undecodable is a ValueError): none of it stops the iteration.
_DECODE_ERRORS = (AnyReaderError, ImageError, ValueError, TypeError, cv2.error)


@dataclass(frozen=True)
class Topic:
    """One topic of a bag.

    Attributes
    ----------
    name : str
        The topic, e.g. ``"/camera/depth/image_raw"``.
    msgtype : str
        Its message type, e.g. ``"sensor_msgs/msg/Image"`` (types of a topic that has several are
        joined by ``" | "``).
    count : int
        How many messages it has.
    """

    name: str
    msgtype: str
    count: int

    def __str__(self) -> str:
        return f"{self.name} ({self.msgtype}, {self.count} message{'' if self.count == 1 else 's'})"


def list_topics(path: str | PathLike[str]) -> list[Topic]:
    """The topics of a bag, by name.

    Parameters
    ----------
    path : str or path-like
        A ROS 1 ``.bag`` file (RealSense recordings included), a ROS 2 bag folder (with its
        ``metadata.yaml``), or a ROS 2 ``.db3`` or ``.mcap`` file.

    Returns
    -------
    list of Topic

    Raises
    ------
    FileNotFoundError
        If there is nothing at ``path``.
    ValueError
        If ``path`` is not a bag ``rosbags`` can read.
    """
    with _opened(Path(path)) as reader:
        return _topics(reader)


class BagRecording(Recording):
    """A ROS 1 or ROS 2 bag, or a RealSense ``.bag`` recording, read as depth frames and images.

    Parameters
    ----------
    path : str or path-like
        A ROS 1 ``.bag`` file (RealSense recordings included), a ROS 2 bag folder (with its
        ``metadata.yaml``), or a ROS 2 ``.db3`` or ``.mcap`` file.
    depth_topic : str, optional
        The ``sensor_msgs/Image`` or ``CompressedImage`` topic of the depth frames. By default a
        RealSense recording's depth stream, else the one image topic whose name contains "depth".
    image_topic : str, optional
        The camera image topic. By default a RealSense recording's colour stream, else the one image
        topic other than the depth topics, else none: the frames are depth only.
    depth_scale : float, optional
        Depth units a metre. By default a RealSense recording's ``Depth_Units``, else 1000 for
        integer depth (REP 118's millimetres) and 1 for 32FC1 (metres).
    tolerance : float, optional
        Seconds: an image is paired with the depth message nearest its stamp if it is closer than
        this.

    Attributes
    ----------
    depth_topic : str
        The topic the depth frames are read from.
    image_topic : str or None
        The topic the images are read from, None if the frames are depth only.
    tolerance : float
        Seconds, as given.
    intrinsics : egocomp.Intrinsics or None
        The depth camera's, from the first ``sensor_msgs/CameraInfo`` message (its ``K``) of the
        depth topic's ``camera_info`` (``/camera/depth/camera_info`` beside
        ``/camera/depth/image_raw``; a RealSense stream's ``info/camera_info``), None if the bag has
        none.

    Raises
    ------
    FileNotFoundError
        If there is nothing at ``path``.
    ValueError
        If ``path`` is not a bag, a topic given is not in it or holds no images, the topics cannot be
        told apart (the message lists them), or ``depth_scale`` or ``tolerance`` is not positive.

    Notes
    -----
    With an image topic, each image message is a frame, stamped with its header stamp; an image with
    no depth message within ``tolerance`` is a frame with ``depth`` None and ``error`` set. Without
    one, each depth message is a frame. Depth is as stored: uint16 (16UC1, mono16) or float32
    metres (32FC1); compressed depth (PNG, and ``compressedDepth`` as image_transport writes it) is
    read too. Images are uint8 gray (mono8) or BGR (rgb8, bgr8, rgba8 and bgra8 lose their alpha),
    or a JPEG or PNG ``CompressedImage`` as OpenCV decodes it.

    A message that cannot be decoded gives a frame with ``error`` naming its topic, stamp and why,
    and ``depth`` None; the iteration goes on. The pairing takes each topic in its recorded order,
    so it expects the header stamps of each topic to increase, as a camera driver's do.

    Examples
    --------
    >>> recording = BagRecording("walk.bag", depth_topic="/camera/depth/image_raw")  # doctest: +SKIP
    >>> for timestamp, depth, image in recording:  # doctest: +SKIP
    ...     ...
    """

    depth_kind: DepthKind = "range"

    def __init__(
        self,
        path: str | PathLike[str],
        *,
        depth_topic: str | None = None,
        image_topic: str | None = None,
        depth_scale: float | None = None,
        tolerance: float = TIMESTAMP_TOLERANCE,
    ) -> None:
        if depth_scale is not None and not (math.isfinite(depth_scale) and depth_scale > 0):
            raise ValueError(f"depth_scale must be a positive number of depth units a metre, got {depth_scale!r}")
        if not (math.isfinite(tolerance) and tolerance > 0):
            raise ValueError(f"tolerance must be a positive number of seconds, got {tolerance!r}")
        self.path = str(path)
        self._path = Path(path)
        self.tolerance = tolerance
        with _opened(self._path) as reader:
            topics = _topics(reader)
            self.depth_topic, self.image_topic = _choose_topics(self.path, topics, depth_topic, image_topic)
            by_name = {t.name: t for t in topics}
            self._count = by_name[self.image_topic or self.depth_topic].count
            self.depth_scale = (
                depth_scale or _realsense_scale(reader, self.depth_topic) or _stored_scale(reader, self.depth_topic)
            )
            self.intrinsics = _camera_info(reader, topics, self.depth_topic)
        self.has_images = self.image_topic is not None

    def __len__(self) -> int:
        return self._count

    def stamps(self) -> Iterator[float | None]:
        """The leading topic's header stamps: its messages are read, their images not decoded."""
        with _opened(self._path) as reader:
            for stamp, _, _ in _messages(reader, self.image_topic or self.depth_topic):
                yield stamp

    def __iter__(self) -> Iterator[Frame]:
        if self.image_topic is None:
            with _opened(self._path) as reader:
                for stamp, msg, error in _messages(reader, self.depth_topic):
                    yield self._depth_frame(stamp, msg, error)
            return
        # Two readers of the one bag, so that each topic streams in its own order however the
        # recorder interleaved them.
        with _opened(self._path) as image_reader, _opened(self._path) as depth_reader:
            depths = _Nearest(_messages(depth_reader, self.depth_topic), self.tolerance)
            for stamp, msg, error in _messages(image_reader, self.image_topic):
                yield self._image_frame(self.image_topic, stamp, msg, error, depths)

    def _depth_frame(self, stamp: float, msg: Any, error: str | None) -> Frame:
        """The frame of the depth message ``msg`` stamped ``stamp`` (None, and ``error``, if unread)."""
        name = f"{self.depth_topic}@{stamp:.6f}"
        if error is not None:
            return Frame(stamp, None, None, name, error)
        try:
            return Frame(stamp, _decode_depth(msg), None, name)
        except _DECODE_ERRORS as exc:
            return Frame(stamp, None, None, name, _failed("depth", self.depth_topic, stamp, exc))

    def _image_frame(self, topic: str, stamp: float, msg: Any, error: str | None, depths: _Nearest) -> Frame:
        """The frame of the image message ``msg`` of ``topic`` stamped ``stamp``, with the depth
        message nearest it."""
        name = f"{topic}@{stamp:.6f}"
        if error is not None:
            return Frame(stamp, None, None, name, error)
        try:
            image = _decode_image(msg)
        except _DECODE_ERRORS as exc:
            return Frame(stamp, None, None, name, _failed("image", topic, stamp, exc))
        near = depths.nearest(stamp)
        if near is None:
            why = f"no depth message within {self.tolerance * 1000:g} ms of image {stamp:.6f} on {topic}"
            return Frame(stamp, None, image, name, why)
        if near.error is not None:
            return Frame(stamp, None, image, name, near.error)
        try:
            return Frame(stamp, near.depth(), image, name)
        except _DECODE_ERRORS as exc:
            return Frame(stamp, None, image, name, _failed("depth", self.depth_topic, near.stamp, exc))


@dataclass
class _Pending:
    """A depth message waiting to be paired: decoded once, when an image first takes it."""

    stamp: float
    msg: Any
    error: str | None
    _depth: np.ndarray | None = None

    def depth(self) -> np.ndarray:
        if self._depth is None:
            self._depth = _decode_depth(self.msg)
        return self._depth


class _Nearest:
    """The depth message nearest each of a rising sequence of stamps, read ahead only as far as the
    tolerance needs: a window of the messages within it, and one beyond."""

    def __init__(self, messages: Iterator[tuple[float, Any, str | None]], tolerance: float) -> None:
        self._messages = messages
        self._tolerance = tolerance
        self._window: deque[_Pending] = deque()
        self._exhausted = False

    def nearest(self, stamp: float) -> _Pending | None:
        """The message nearest ``stamp`` (the earlier of two as near), None if none is within the
        tolerance. Later calls must not ask for an earlier stamp."""
        # Every later message is at least as far from stamp as the first one past the tolerance.
        while not self._exhausted and (not self._window or self._window[-1].stamp < stamp + self._tolerance):
            try:
                self._window.append(_Pending(*next(self._messages)))
            except StopIteration:
                self._exhausted = True
        # A message with a later one at or before stamp is farther than that one from every stamp to come.
        while len(self._window) > 1 and self._window[1].stamp <= stamp:
            self._window.popleft()
        best = min(self._window, key=lambda p: abs(p.stamp - stamp), default=None)
        return best if best is not None and abs(best.stamp - stamp) < self._tolerance else None


@contextmanager
def _opened(path: Path) -> Iterator[AnyReader]:
    """An open ``AnyReader`` of the bag at ``path``; ``FileNotFoundError`` or ``ValueError`` if there is
    none."""
    if not path.exists():
        raise FileNotFoundError(f"no bag at {str(path)!r}: it does not exist")
    try:
        reader = AnyReader([path], default_typestore=_DEFAULT_TYPESTORE)
        reader.open()
    except PermissionError:
        raise
    except Exception as exc:
        # rosbags raises what its parsers meet in a file that is not a bag (UnicodeDecodeError,
        # struct.error, a FileNotFoundError for a folder without metadata.yaml, ...).
        raise ValueError(
            f"{str(path)!r} is not a ROS 1 or ROS 2 bag rosbags can read: {_not_a_bag(path)} (rosbags: {exc})"
        ) from exc
    try:
        yield reader
    finally:
        reader.close()


# How each kind of bag file begins.
BAG_MAGIC = {
    ".bag": (b"#ROSBAG V2.0\n", "a ROS 1 bag"),
    ".mcap": (b"\x89MCAP0\r\n", "an MCAP file"),
    ".db3": (b"SQLite format 3\x00", "a ROS 2 SQLite bag"),
}


def _not_a_bag(path: Path) -> str:
    """What is wrong with a bag rosbags cannot open, in a reader's terms."""
    if path.is_dir():
        if not (path / "metadata.yaml").is_file():
            return "it is a folder without the metadata.yaml of a ROS 2 bag"
        return "its metadata.yaml, or the storage file it names, cannot be read"
    suffix = path.suffix.lower()
    if suffix not in BAG_MAGIC:
        return f"its suffix {suffix!r} is none of a bag's ({', '.join(BAG_MAGIC)})"
    magic, kind = BAG_MAGIC[suffix]
    with open(path, "rb") as f:
        head = f.read(len(magic))
    if head != magic:
        return f"it does not begin as {kind} does ({magic!r}), so it is another kind of file or its start is damaged"
    return f"it begins as {kind} does but the rest cannot be read: it is damaged or truncated"


def _topics(reader: AnyReader) -> list[Topic]:
    return [
        Topic(name, info.msgtype or " | ".join(sorted({c.msgtype for c in info.connections})), info.msgcount)
        for name, info in sorted(reader.topics.items())
    ]


def _choose_topics(
    path: str, topics: Sequence[Topic], depth_topic: str | None, image_topic: str | None
) -> tuple[str, str | None]:
    """The depth and image topics: those given, checked, else those the bag's topics make plain."""
    for role, name in (("depth_topic", depth_topic), ("image_topic", image_topic)):
        if name is None:
            continue
        found = next((t for t in topics if t.name == name), None)
        if found is None:
            raise ValueError(f"{path} has no topic {name!r} (the {role} given); its topics:\n{_listing(topics)}")
        if found.msgtype not in IMAGE_TYPES:
            raise ValueError(
                f"{role} {name!r} of {path} holds {found.msgtype}, not {' or '.join(IMAGE_TYPES)}; "
                f"its topics:\n{_listing(topics)}"
            )
    images = [t.name for t in topics if t.msgtype in IMAGE_TYPES]
    realsense_depth = [name for name in images if REALSENSE_DEPTH.fullmatch(name)]
    realsense_color = [name for name in images if REALSENSE_COLOR.fullmatch(name)]
    if depth_topic is None:
        if len(realsense_depth) == 1 and realsense_depth[0] != image_topic:
            depth_topic = realsense_depth[0]
        else:
            named = [name for name in images if "depth" in name.lower() and name != image_topic]
            if len(named) != 1:
                raise _ambiguous(path, topics, f"{len(named)} image topics are named depth")
            depth_topic = named[0]
    if image_topic is None:
        if len(realsense_color) == 1 and REALSENSE_DEPTH.fullmatch(depth_topic):
            image_topic = realsense_color[0]
        else:
            others = [name for name in images if name != depth_topic and "depth" not in name.lower()]
            if len(others) > 1:
                raise _ambiguous(path, topics, f"{len(others)} image topics besides the depth topic {depth_topic!r}")
            image_topic = others[0] if others else None
    if image_topic == depth_topic:
        raise ValueError(f"depth_topic and image_topic of {path} are both {depth_topic!r}")
    return depth_topic, image_topic


def _ambiguous(path: str, topics: Sequence[Topic], reason: str) -> ValueError:
    return ValueError(
        f"cannot tell which topics of {path} hold depth and images ({reason}); pass depth_topic= / "
        f"--depth-topic and image_topic= / --image-topic. Its topics:\n{_listing(topics)}"
    )


def _listing(topics: Sequence[Topic]) -> str:
    return "\n".join(f"  {t}" for t in topics) or "  (none)"


def _read(reader: AnyReader, topic: str) -> Iterator[tuple[int, Any, str | None]]:
    """``(time, message, error)`` for each message of ``topic``, in recorded order: its recording
    time (ns) and the message, or None and why it could not be read."""
    connections = [c for c in reader.connections if c.topic == topic]
    for connection, logtime, raw in reader.messages(connections=connections):
        try:
            yield logtime, reader.deserialize(raw, connection.msgtype), None
        except AnyReaderError as exc:
            yield logtime, None, f"message recorded at {logtime * 1e-9:.6f} on {topic} cannot be read: {exc}"


def _messages(reader: AnyReader, topic: str) -> Iterator[tuple[float, Any, str | None]]:
    """``(stamp, message, error)`` for each image message of ``topic``: its header stamp (s), or its
    recording time if it could not be read."""
    for logtime, msg, error in _read(reader, topic):
        if msg is None:
            yield logtime * 1e-9, None, error
        else:
            yield msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, msg, None


def _failed(role: str, topic: str, stamp: float, exc: Exception) -> str:
    return f"{role} message {stamp:.6f} on {topic} cannot be decoded: {exc}"


def _realsense_scale(reader: AnyReader, depth_topic: str) -> float | None:
    """Depth units a metre from a RealSense recording's Depth_Units option, None if it has none."""
    match = REALSENSE_DEPTH.fullmatch(depth_topic)
    if match is None:
        return None
    for _, msg, _ in _read(reader, REALSENSE_UNITS.format(sensor=match.group(1))):
        if msg is not None and msg.data > 0:
            # Stored as float32, whose 0.001 is 0.0010000000475: its shortest decimal is the value set.
            return 1.0 / float(str(np.float32(msg.data)))
    return None


CAMERA_INFO = "sensor_msgs/msg/CameraInfo"


def _camera_info(reader: AnyReader, topics: Sequence[Topic], depth_topic: str) -> Intrinsics | None:
    """The depth camera's intrinsics from the ``K`` of the first message of its ``camera_info``
    topic, None if the bag has none or it is not a camera matrix."""
    stream = REALSENSE_DEPTH.fullmatch(depth_topic)
    parent = depth_topic.rsplit("/", 1)[0]
    names = [f"{parent}/camera_info"] + ([f"{parent.rsplit('/', 1)[0]}/info/camera_info"] if stream else [])
    info = next((t.name for t in topics if t.msgtype == CAMERA_INFO and t.name in names), None)
    if info is None:
        return None
    for _, msg, _ in _read(reader, info):
        k = getattr(msg, "k", getattr(msg, "K", None)) if msg is not None else None
        try:
            fx, _, cx, _, fy, cy = (float(v) for v in np.asarray(k, dtype=float).ravel()[:6])
            return Intrinsics(fx, fy, cx, cy)
        except (TypeError, ValueError):
            return None  # an all-zero K: the driver did not know its camera
    return None


def _stored_scale(reader: AnyReader, depth_topic: str) -> float | None:
    """Depth units a metre implied by the type of the first depth frame, None if it cannot be read."""
    for _, msg, _ in _messages(reader, depth_topic):
        try:
            return DEFAULT_SCALES.get(_decode_depth(msg).dtype) if msg is not None else None
        except _DECODE_ERRORS:
            return None
    return None


def _decode_depth(msg: Any) -> np.ndarray:
    """A depth message's frame: uint16 or float32, (H, W)."""
    if hasattr(msg, "format"):
        return _decode_compressed_depth(msg)
    if msg.encoding not in DEPTH_ENCODINGS:
        raise _Undecodable(f"encoding {msg.encoding!r} is not range depth ({', '.join(DEPTH_ENCODINGS)})")
    return _decode_raw(msg, *DEPTH_ENCODINGS[msg.encoding], color_space=None)


def _decode_image(msg: Any) -> np.ndarray:
    """An image message's image: uint8, gray (H, W) or BGR (H, W, 3)."""
    if hasattr(msg, "format"):
        try:
            image = compressed_image_to_cvimage(msg)
        except AssertionError:
            # rosbags-image asserts that OpenCV decoded the data.
            image = None
        if image is None:
            raise _Undecodable(f"its {len(msg.data)} bytes of {msg.format!r} are not an image OpenCV decodes")
        return np.asarray(image)
    if msg.encoding not in IMAGE_ENCODINGS:
        raise _Undecodable(f"encoding {msg.encoding!r} is not a camera image ({', '.join(IMAGE_ENCODINGS)})")
    dtype, channels = IMAGE_ENCODINGS[msg.encoding]
    return _decode_raw(msg, dtype, channels, color_space=None if channels == 1 else "bgr8")


def _decode_raw(msg: Any, dtype: type, channels: int, *, color_space: str | None) -> np.ndarray:
    """A sensor_msgs/Image's pixels, with their row padding (``step``) removed, in the byte order of
    this machine and, if given, converted to ``color_space``."""
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    row = width * channels * np.dtype(dtype).itemsize
    if height == 0 or width == 0:
        raise _Undecodable(f"it is {width}×{height} pixels")
    if step < row:
        raise _Undecodable(f"step {step} is less than {width} pixels of {row // width} bytes")
    if len(msg.data) < height * step:
        raise _Undecodable(f"it has {len(msg.data)} bytes of data, not height·step = {height}·{step} = {height * step}")
    if step != row:
        # rosbags-image reads rows as contiguous; strip the padding first.
        rows = np.frombuffer(msg.data, np.uint8, count=height * step).reshape(height, step)
        msg = replace(msg, data=np.ascontiguousarray(rows[:, :row]).reshape(-1), step=row)
    image = np.asarray(image_to_cvimage(msg, color_space))
    # Own the pixels, not a view that keeps the bag's whole message alive.
    return image if image.flags.owndata else image.copy()


def _decode_compressed_depth(msg: Any) -> np.ndarray:
    """A CompressedImage depth frame: a 16-bit PNG, or compressed_depth_image_transport's
    ``"16UC1; compressedDepth png"`` (uint16) or ``"32FC1; compressedDepth png"`` (float32 metres)."""
    data = bytes(msg.data)
    fmt = str(msg.format)
    header = None
    if "compresseddepth" in fmt.lower():
        if "rvl" in fmt.lower():
            raise _Undecodable(f"format {fmt!r}: RVL compressed depth is not supported, only PNG")
        if data[COMPRESSED_DEPTH_HEADER.size :].startswith(PNG_SIGNATURE):
            header, data = data[: COMPRESSED_DEPTH_HEADER.size], data[COMPRESSED_DEPTH_HEADER.size :]
    # rosbags-image decodes with IMREAD_ANYCOLOR, which makes 16-bit PNGs 8-bit: depth is decoded here.
    try:
        stored = decode_image(data, f"its {len(msg.data)} bytes of {fmt!r}")
    except ValueError as exc:
        raise _Undecodable(str(exc)) from None
    if stored.ndim != 2 or stored.dtype != np.uint16:
        raise _Undecodable(f"{fmt!r} holds a {stored.dtype} image of shape {stored.shape}, not 16-bit depth")
    if not fmt.startswith("32FC1"):
        return stored
    if header is None:
        raise _Undecodable(f"format {fmt!r} has no compressedDepth header with its quantisation")
    _, quant_a, quant_b = COMPRESSED_DEPTH_HEADER.unpack(header)
    with np.errstate(divide="ignore"):
        # compressed_depth_image_transport's inverse-depth quantisation; 0 is no depth.
        metres = quant_a / (stored.astype(np.float32) - np.float32(quant_b))
    return np.where(stored == 0, np.float32(np.nan), metres).astype(np.float32)
