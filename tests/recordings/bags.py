"""Tiny ROS bags for the bag reader's tests, written with rosbags' writers.

Each ``write_*`` function takes frames as ``(timestamp, depth, image)`` tuples: seconds, a uint16
depth frame in millimetres, and a uint8 BGR image or None (no image message at that instant). Every
message's recording time is its header stamp. ``make_fixtures.py`` writes the committed bags with
them; the bag reader's tests write their own.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

ROS1 = get_typestore(Stores.ROS1_NOETIC)
ROS2 = get_typestore(Stores.ROS2_HUMBLE)

DEPTH_TOPIC = "/camera/depth/image_raw"
IMAGE_TOPIC = "/camera/color/image_raw"
REALSENSE_DEPTH = "/device_0/sensor_0/Depth_0/image/data"
REALSENSE_INFRARED = "/device_0/sensor_0/Infrared_1/image/data"
REALSENSE_COLOR = "/device_0/sensor_1/Color_0/image/data"
REALSENSE_UNITS = "/device_0/sensor_0/option/Depth_Units/value"

Frames = Sequence[tuple[float, np.ndarray, "np.ndarray | None"]]
Messages = Iterable[tuple[str, float, Any]]  # (topic, recording time in s, message)


def synthetic_frames(count: int = 6, shape: tuple[int, int] = (48, 64), *, period: float = 1 / 30) -> list:
    """``count`` frames of a seeded random scene, ``period`` seconds apart from 1700000000."""
    rng = np.random.default_rng(7)
    h, w = shape
    return [
        (
            1_700_000_000.0 + i * period,
            rng.integers(0, 2**16, (h, w), dtype=np.uint16),
            rng.integers(0, 256, (h, w, 3), dtype=np.uint8),
        )
        for i in range(count)
    ]


def header(typestore: Any, stamp: float, frame_id: str = "camera") -> Any:
    sec = int(stamp)
    time = typestore.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=round((stamp - sec) * 1e9))
    if typestore is ROS1:
        return typestore.types["std_msgs/msg/Header"](seq=0, stamp=time, frame_id=frame_id)
    return typestore.types["std_msgs/msg/Header"](stamp=time, frame_id=frame_id)


def image_message(
    typestore: Any, stamp: float, pixels: np.ndarray, encoding: str, *, padding: int = 0, bigendian: bool = False
) -> Any:
    """A sensor_msgs/Image of ``pixels`` as they are (convert them to ``encoding`` first), each row
    followed by ``padding`` bytes."""
    h, w = pixels.shape[:2]
    stored = pixels.astype(pixels.dtype.newbyteorder(">" if bigendian else "<")).reshape(h, -1).view(np.uint8)
    rows = np.concatenate([stored, np.full((h, padding), 0xAB, np.uint8)], axis=1)
    return typestore.types["sensor_msgs/msg/Image"](
        header=header(typestore, stamp),
        height=h,
        width=w,
        encoding=encoding,
        is_bigendian=int(bigendian),
        step=rows.shape[1],
        data=rows.reshape(-1),
    )


def compressed_message(typestore: Any, stamp: float, pixels: np.ndarray, fmt: str) -> Any:
    """A sensor_msgs/CompressedImage: ``fmt`` "png" or "jpeg" as image_transport's compressed plugin
    names them, or "16UC1; compressedDepth png" with compressed_depth_image_transport's header."""
    ext = ".jpg" if "jpeg" in fmt else ".png"
    ok, encoded = cv2.imencode(ext, pixels)
    assert ok, fmt
    data = encoded.reshape(-1)
    if "compressedDepth" in fmt:
        # ConfigHeader: format (0: INV_DEPTH), then depthParam[2], which 16UC1 leaves unused.
        data = np.concatenate([np.frombuffer(struct.pack("<i2f", 0, 0.0, 0.0), np.uint8), data])
    return typestore.types["sensor_msgs/msg/CompressedImage"](header=header(typestore, stamp), format=fmt, data=data)


def frame_messages(
    typestore: Any,
    frames: Frames,
    *,
    depth_topic: str = DEPTH_TOPIC,
    image_topic: str | None = IMAGE_TOPIC,
    compressed: bool = False,
    image_format: str = "png",
    depth_encoding: str = "16UC1",
    image_encoding: str = "bgr8",
) -> list[tuple[str, float, Any]]:
    """The depth and image messages of ``frames``: raw Images in ``depth_encoding`` ("16UC1",
    "mono16", or "32FC1" in metres) and ``image_encoding`` ("bgr8", "rgb8", "bgra8", "rgba8",
    "mono8"), or if ``compressed`` compressedDepth PNG depth and ``image_format`` images."""
    out = []
    for stamp, depth, image in frames:
        if compressed:
            out.append((depth_topic, stamp, compressed_message(typestore, stamp, depth, "16UC1; compressedDepth png")))
        elif depth_encoding == "32FC1":
            out.append((depth_topic, stamp, image_message(typestore, stamp, depth / np.float32(1000), "32FC1")))
        else:
            out.append((depth_topic, stamp, image_message(typestore, stamp, depth, depth_encoding)))
        if image is None or image_topic is None:
            continue
        if compressed:
            out.append((image_topic, stamp, compressed_message(typestore, stamp, image, image_format)))
        else:
            pixels = as_encoding(image, image_encoding)
            out.append((image_topic, stamp, image_message(typestore, stamp, pixels, image_encoding)))
    return out


def as_encoding(bgr: np.ndarray, encoding: str) -> np.ndarray:
    """A BGR image's pixels in ``encoding``'s channel order."""
    conversions = {
        "bgr8": None,
        "rgb8": cv2.COLOR_BGR2RGB,
        "bgra8": cv2.COLOR_BGR2BGRA,
        "rgba8": cv2.COLOR_BGR2RGBA,
        "mono8": cv2.COLOR_BGR2GRAY,
    }
    code = conversions[encoding]
    return bgr if code is None else cv2.cvtColor(bgr, code)


def write_ros1_messages(path: str | Path, messages: Messages) -> None:
    """A ROS 1 bag of ``messages``; a topic's type is its first message's."""
    with Writer1(path) as writer:
        connections: dict[str, Any] = {}
        for topic, time, msg in messages:
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, msg.__msgtype__, typestore=ROS1)
            writer.write(connections[topic], round(time * 1e9), ROS1.serialize_ros1(msg, msg.__msgtype__))


def write_ros2_messages(path: str | Path, messages: Messages, *, storage: str = "sqlite3") -> None:
    """A ROS 2 bag folder of ``messages`` in ``storage`` ("sqlite3" or "mcap")."""
    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
    with Writer2(path, version=9, storage_plugin=plugin) as writer:
        connections: dict[str, Any] = {}
        for topic, time, msg in messages:
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, msg.__msgtype__, typestore=ROS2)
            writer.write(connections[topic], round(time * 1e9), ROS2.serialize_cdr(msg, msg.__msgtype__))


def write_ros1(path: str | Path, frames: Frames, **options: Any) -> None:
    """A ROS 1 bag of ``frames``; ``options`` are :func:`frame_messages`'s (topics, encodings, compression)."""
    write_ros1_messages(path, frame_messages(ROS1, frames, **options))


def write_ros2(path: str | Path, frames: Frames, *, storage: str = "sqlite3", **options: Any) -> None:
    """A ROS 2 bag folder of ``frames`` in ``storage`` ("sqlite3" or "mcap"); ``options`` as for
    :func:`write_ros1`."""
    write_ros2_messages(path, frame_messages(ROS2, frames, **options), storage=storage)


def write_realsense(path: str | Path, frames: Frames, *, depth_units: float = 0.001) -> None:
    """A ROS 1 bag laid out as RealSense's recorder writes one: mono16 depth, an infrared stream,
    rgb8 colour, and the depth sensor's Depth_Units option (metres a unit) before the frames."""
    start = frames[0][0] if frames else 0.0
    units = ROS1.types["std_msgs/msg/Float32"](data=depth_units)
    messages: list[tuple[str, float, Any]] = [(REALSENSE_UNITS, start, units)]
    for stamp, depth, image in frames:
        messages.append((REALSENSE_DEPTH, stamp, image_message(ROS1, stamp, depth, "mono16")))
        if image is not None:
            infrared = as_encoding(image, "mono8")
            messages.append((REALSENSE_INFRARED, stamp, image_message(ROS1, stamp, infrared, "mono8")))
            messages.append((REALSENSE_COLOR, stamp, image_message(ROS1, stamp, as_encoding(image, "rgb8"), "rgb8")))
    write_ros1_messages(path, messages)
