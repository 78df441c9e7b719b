"""Recordings in and out: readers that yield ``(timestamp, depth, image)`` for each format a robot
records, and the writers of the stabilised video and the motion files."""

from .recording import TIMESTAMP_TOLERANCE, Frame, Recording, associate

__all__ = ["TIMESTAMP_TOLERANCE", "Frame", "Recording", "associate"]
