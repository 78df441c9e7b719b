"""Writers of what a stabilisation run gives: the video (or a folder of frames) and the motion
files (CSV and JSON lines).

Each writes under a temporary name beside its target and renames it on :meth:`close`, so a file
under the final name is always whole; a run that fails removes its partial files (``abort``).
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from types import TracebackType
from typing import Any, TypeVar

import numpy as np

from ..extras import load
from .motions import COLUMNS

__all__ = ["FrameFolderWriter", "MotionWriter", "VideoWriter", "image_writer"]

_Writer = TypeVar("_Writer", bound="_Atomic")


class _Atomic:
    """A file written under ``<stem>.partial<suffix>`` beside ``path`` and renamed on close."""

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.partial = self.path.with_name(f"{self.path.stem}.partial{self.path.suffix}")

    def _commit(self) -> None:
        os.replace(self.partial, self.path)

    def abort(self) -> None:
        """Close without keeping anything."""
        self._close()
        self.partial.unlink(missing_ok=True)

    def _close(self) -> None:
        raise NotImplementedError

    def close(self) -> None:
        """Finish the file and give it its final name."""
        self._close()
        self._commit()

    def __enter__(self: _Writer) -> _Writer:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        if kind is None:
            self.close()
        else:
            self.abort()


class MotionWriter(_Atomic):
    """The per-frame motion file: CSV (``.csv``, a header of :data:`COLUMNS`) or JSON lines
    (``.jsonl``, one object a frame with those keys)."""

    def __init__(self, path: Path | str) -> None:
        self._json = self.is_json(path)
        super().__init__(path)
        self._file = open(self.partial, "w", newline="")  # noqa: SIM115 (closed by close/abort)
        self._csv = None if self._json else csv.writer(self._file)
        if self._csv is not None:
            self._csv.writerow(COLUMNS)

    @staticmethod
    def is_json(path: Path | str) -> bool:
        """Whether ``path`` names JSON lines (``.jsonl``) rather than CSV (``.csv``); a
        ``ValueError`` naming it for any other suffix."""
        suffix = Path(path).suffix.lower()
        if suffix not in (".csv", ".jsonl"):
            raise ValueError(f"a motion file is .csv or .jsonl, got {path}")
        return suffix == ".jsonl"

    def write(self, row: dict[str, Any]) -> None:
        """One frame's row: a value for every one of :data:`COLUMNS`."""
        if self._csv is None:
            self._file.write(json.dumps({c: _json(row[c]) for c in COLUMNS}) + "\n")
        else:
            self._csv.writerow([_text(row[c]) for c in COLUMNS])

    def _close(self) -> None:
        self._file.close()


def _text(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(round(value, 6)) if math.isfinite(value) else ""
    return str(value)


def _json(value: object) -> object:
    return round(value, 6) if isinstance(value, float) and math.isfinite(value) else value


class VideoWriter(_Atomic):
    """An H.264 video (yuv420p, which common players open) written with PyAV, at ``fps`` frames a
    second. Frames are uint8 gray or BGR of one shape; an odd width or height is padded by one
    edge column or row, as yuv420p needs even sizes."""

    def __init__(self, path: Path | str, *, fps: float = 30.0, crf: int = 18) -> None:
        super().__init__(path)
        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be finite and > 0, got {fps}")
        self._av = load("av", "writing videos")
        self.fps = fps
        self._crf = crf
        self._container = self._av.open(str(self.partial), "w")
        self._stream: Any = None

    def write(self, image: np.ndarray) -> None:
        """Append one frame."""
        h, w = image.shape[:2]
        if self._stream is None:
            from fractions import Fraction

            self._stream = self._container.add_stream("libx264", rate=Fraction(self.fps).limit_denominator(1001))
            # The encoder's settings are its codec context's (PyAV 19 deprecates the stream's copies).
            codec = self._stream.codec_context
            codec.width, codec.height = w + w % 2, h + h % 2
            codec.pix_fmt = "yuv420p"
            # Frame threads, as the ffmpeg command runs x264: each thread encodes a frame of its
            # own, which keeps the cores busier than PyAV's default of slices of one frame.
            codec.thread_type = "FRAME"
            codec.options = {"crf": str(self._crf), "preset": "veryfast"}
            self._shape = image.shape
        elif image.shape != self._shape:
            raise ValueError(f"a video's frames have one shape, {self._shape}; got {image.shape}")
        if h % 2 or w % 2:
            pad = ((0, h % 2), (0, w % 2)) + ((0, 0),) * (image.ndim - 2)
            image = np.pad(image, pad, mode="edge")
        frame = self._av.VideoFrame.from_ndarray(
            np.ascontiguousarray(image), format="gray" if image.ndim == 2 else "bgr24"
        )
        for packet in self._stream.encode(frame):
            self._container.mux(packet)

    def _close(self) -> None:
        if self._stream is not None:
            for packet in self._stream.encode():
                self._container.mux(packet)
        self._container.close()


class FrameFolderWriter(_Atomic):
    """A folder of PNG frames, ``000000.png`` on: written into ``<name>.partial`` and renamed."""

    def __init__(self, path: Path | str) -> None:
        super().__init__(path)
        if self.path.exists() and any(p.suffix != ".png" for p in self.path.iterdir()):
            raise ValueError(f"{self.path} exists and holds more than PNG frames: give a new folder")
        self.partial.mkdir(parents=True, exist_ok=True)
        self._cv2 = load("cv2", "writing frames")
        self._count = 0

    def write(self, image: np.ndarray) -> None:
        """Append one frame."""
        name = self.partial / f"{self._count:06d}.png"
        if not self._cv2.imwrite(str(name), image):
            raise OSError(f"cannot write {name}")
        self._count += 1

    def _commit(self) -> None:
        if self.path.exists():
            for old in self.path.glob("*.png"):
                old.unlink()
            self.path.rmdir()
        os.replace(self.partial, self.path)

    def abort(self) -> None:
        for f in self.partial.glob("*.png"):
            f.unlink()
        self.partial.rmdir()

    def _close(self) -> None:
        pass


VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov", ".m4v")


def image_writer(path: Path | str, *, fps: float = 30.0) -> VideoWriter | FrameFolderWriter:
    """The writer of the stabilised frames ``path`` asks for: a video for a video suffix
    (``.mp4``, ``.mkv``, ``.mov``, ``.m4v``), a folder of PNG frames for a path that ends in ``/``
    (``frames/``; the folder is asked for by name, so a mistyped suffix never becomes one).

    Raises
    ------
    ValueError
        Any other path, naming it and the outputs written.
    """
    text = os.fspath(path)
    if text.endswith(("/", os.sep)):
        return FrameFolderWriter(text)
    p = Path(text)
    if p.suffix.lower() in VIDEO_SUFFIXES:
        return VideoWriter(p, fps=fps)
    what = f"its suffix {p.suffix!r} is not one" if p.suffix else "it has no suffix"
    raise ValueError(
        f"cannot tell what to write to {text}: {what} of the videos written ({', '.join(VIDEO_SUFFIXES)}), and "
        f"it does not end in / as a folder of PNG frames does ({text.rstrip('/')}/)"
    )
