"""Recordings in and out: readers that yield ``(timestamp, depth, image)`` for each format a robot
records, the writers of the stabilised video and the motion files, and the motion file's columns
and reader (:mod:`egocomp.io.motions`).

:func:`open_recording` opens any of them; the readers are :class:`FolderRecording` (depth frames,
with images or a video), :class:`TumRecording` (the TUM RGB-D layout), :class:`StackRecording`
(NumPy stacks) and :class:`egocomp.io.bags.BagRecording` (ROS 1, ROS 2 and RealSense bags, through
rosbags). They need the ``io`` extra.
"""

from .files import (
    FolderRecording,
    StackRecording,
    TumRecording,
    decode_image,
    image_files,
    read_depth,
    read_image,
)
from .formats import FORMATS, detect, looks_like_range, open_recording
from .motions import COLUMNS, read_motions
from .recording import TIMESTAMP_TOLERANCE, Frame, Recording, associate
from .writers import FrameFolderWriter, MotionWriter, VideoWriter, image_writer

__all__ = [
    "COLUMNS",
    "FORMATS",
    "TIMESTAMP_TOLERANCE",
    "FolderRecording",
    "Frame",
    "FrameFolderWriter",
    "MotionWriter",
    "Recording",
    "StackRecording",
    "TumRecording",
    "VideoWriter",
    "associate",
    "decode_image",
    "detect",
    "image_files",
    "image_writer",
    "looks_like_range",
    "open_recording",
    "read_motions",
    "read_depth",
    "read_image",
]
