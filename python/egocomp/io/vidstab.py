"""Transforms files for vid.stab (ffmpeg's ``vidstabtransform``): egocomp's motions as the local
motions that ``vidstabdetect`` would have written, so a video can be rendered with
``ffmpeg -i in.mp4 -vf vidstabtransform=input=transforms.trf:smoothing=0 out.mp4``.

The format is vid.stab's text format, version 1 (``src/serialize.c``)::

    VID.STAB 1
    #  comment lines
    Frame 1 (List 0 [])
    Frame 2 (List 2 [(LM -3 -1 82 82 48 0.640058 0.000000),(LM ...)])

Each frame, numbered from 1, lists its local motions (LMs), ``(LM v.x v.y f.x f.y f.size contrast
match)``: a field of ``f.size`` pixels centred at ``(f.x, f.y)`` (pixel coordinates from the top-left
pixel, x right and y down) whose content came from ``(f.x + v.x, f.y + v.y)`` in the previous frame,
so ``v`` points from the current frame back to the previous one (content that moves 3 px right is
written ``v.x = -3``). The five geometric values are integers (C ``short``); ``contrast`` and
``match`` are reals. vidstabtransform fits one rotation and translation to a frame's LMs, drops the
LMs whose ``match`` (the detection's residual: lower is better) is more than 1.5 standard deviations
above the frame's mean, and never reads ``contrast`` (vidstabdetect has already dropped the fields
of low contrast). An empty list, as vidstabdetect writes for the first frame, is taken as no motion.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..motion import Motion, _shape

__all__ = ["FILE_FORMAT_VERSION", "LocalMotion", "read_transforms", "write_transforms"]

FILE_FORMAT_VERSION = 1
"""The only version vid.stab's reader accepts (``vsReadLocalMotionsFile``)."""

# The range of the C ``short`` that holds a field's position, size and vector.
_SHORT_MIN, _SHORT_MAX = -(2**15), 2**15 - 1

# Written for every field: the highest contrast, and a perfect match. All fields share one match,
# so none lies above the mean that vid.stab's rejection starts from, and every field is kept.
_CONTRAST = 1.0
_MATCH = 0.0

# The fractional parts of the golden ratio's multiples: a sequence that fills [0, 1) evenly and
# is not correlated with a field's row or column (see _dither).
_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0

_HEADER = re.compile(r"VID\.STAB[ \t\r\n]+(-?\d+)")
_FRAME = re.compile(r"Frame[ \t\r\n]+(-?\d+)[ \t\r\n]+\([ \t\r\n]*List[ \t\r\n]+(-?\d+)[ \t\r\n]+\[(.*?)\][ \t\r\n]*\)")
_NUMBER = r"[ \t\r\n]+([-+0-9.eE]+)"
_LM = re.compile(r"\(LM" + _NUMBER * 7 + r"[ \t\r\n]*\)")


@dataclass(frozen=True)
class LocalMotion:
    """One local motion (vid.stab's ``LocalMotion``) of a frame.

    Attributes
    ----------
    vx, vy : int
        Pixels: where the field's content was in the previous frame, relative to its centre in
        the current one (``previous − current``).
    fx, fy : int
        The field's centre in the current frame: pixel coordinates, x = column and y = row from
        the top-left pixel.
    size : int
        The field's side, pixels.
    contrast : float
        The field's contrast in [0, 1].
    match : float
        The detection's residual for the field: lower is a better match.
    """

    vx: int
    vy: int
    fx: int
    fy: int
    size: int
    contrast: float
    match: float


def write_transforms(
    path: str | os.PathLike[str], motions: Sequence[Motion], shape: tuple[int, int], *, fields: int = 16
) -> None:
    """Write a sequence's inter-frame motions as a vid.stab transforms file.

    Each frame after the first is written as a grid of ``fields × fields`` local motions: the
    fields tile the frame, each centred in its cell, and each field's vector is the displacement
    of its centre under the inverse of the frame's motion (to where it was in the previous frame),
    which is vid.stab's sign. The vectors are integers in the format; each is rounded up or down
    after adding an offset that is spread evenly over the fields (ordered dithering), so the
    rotation and translation vidstabtransform fits to them keep the motion's fraction of a pixel
    (a plain rounding would turn every translation of 2.4 px into 2 px, and the error would add up
    along the sequence).

    The first frame, which has no previous frame, is written as an empty list, as
    ``vidstabdetect`` writes it; so is every frame whose motion is not ok. vidstabtransform takes
    an empty list as no motion: with ``relative=1`` (its default) it holds the accumulated camera
    path at the previous frame's, as :class:`egocomp.Stabilizer` holds the cumulative motion, and
    the next frame's motion (from the last good frame, as the stabiliser gives it) continues from
    there.

    To lock the video to its first frame, render with
    ``vidstabtransform=input=PATH:relative=1:smoothing=0:optzoom=0``; its default smoothing keeps
    the slow part of the path instead. vidstabtransform sums the frames' angles and translations
    to form the path rather than composing them, which differs from the composed motion by about
    the accumulated angle (radians) times the translation added after it.

    Parameters
    ----------
    path : str or path-like
        The file to write (replaced if it exists).
    motions : sequence of Motion
        One a frame: the motion from the previous frame to this one (:class:`egocomp.Motion`
        convention), the first the identity. A motion's ``shape`` must be ``shape`` or
        ``(0, 0)``.
    shape : tuple of int
        The frames' ``(H, W)``, which fixes the rotation centre and the grid.
    fields : int, optional
        Fields along each side of the grid, at least 2 (a rotation needs fields apart) and at most
        the frame's shorter side.

    Raises
    ------
    TypeError
        A motion that is not an :class:`egocomp.Motion`, a ``shape`` that is not two integers, or
        a ``fields`` that is not an integer.
    ValueError
        No motions, a first motion that is not the identity, a motion of another shape, a
        ``fields`` out of range, or a frame or motion too large for the format's integers.
    """
    size = _shape("shape", shape)
    h, w = size
    if max(size) > _SHORT_MAX:
        raise ValueError(f"shape {size} is too large for the format's 16-bit positions (at most {_SHORT_MAX})")
    if not isinstance(fields, (int, np.integer)) or isinstance(fields, (bool, np.bool_)):
        raise TypeError(f"fields must be an integer, got {fields!r}")
    if not 2 <= fields <= min(size):
        raise ValueError(f"fields must be in [2, {min(size)}] for frames of shape {size}, got {fields}")
    motions = list(motions)
    if not motions:
        raise ValueError("motions must hold at least the first frame's (the identity), got none")
    for k, m in enumerate(motions):
        if not isinstance(m, Motion):
            raise TypeError(f"motions[{k}] must be an egocomp.Motion, got {type(m).__name__}")
        if m.shape not in (size, (0, 0)):
            raise ValueError(f"motions[{k}] is of frames {m.shape}, not of shape {size}")
    first = motions[0]
    if (first.rotation_deg, first.tx, first.ty) != (0.0, 0.0, 0.0):
        raise ValueError(f"motions[0] must be the identity (the first frame has no previous frame), got {first}")

    centres = _field_centres(size, int(fields))
    field_size = max(1, min(h, w) // int(fields))
    lines = [f"VID.STAB {FILE_FORMAT_VERSION}", "#     written by egocomp from its inter-frame motions"]
    for k, m in enumerate(motions):
        lms: list[str] = []
        if k > 0 and m.ok:
            back = Motion(m.rotation_deg, m.tx, m.ty, shape=size).inverse().matrix
            vectors = centres @ back[:, :2].T + back[:, 2] - centres
            for (fx, fy), (vx, vy) in zip(centres.astype(int), _dither(vectors, k), strict=True):
                lms.append(f"(LM {vx} {vy} {fx} {fy} {field_size} {_CONTRAST:f} {_MATCH:f})")
        lines.append(f"Frame {k + 1} (List {len(lms)} [{','.join(lms)}])")
    # Under a temporary name first, as egocomp's other writers: a file under the final name is whole.
    partial = f"{os.fspath(path)}.partial"
    with open(partial, "w", encoding="ascii") as f:
        f.write("\n".join(lines) + "\n")
    os.replace(partial, path)


def read_transforms(path: str | os.PathLike[str]) -> list[list[LocalMotion]]:
    """Read a vid.stab transforms file in the text format, as vid.stab's reader does.

    The header must read ``VID.STAB 1`` (``vsReadFileVersion``); ``#`` lines are comments; a
    frame numbered ``N`` is the ``N − 1``-th of the result, and frames the file skips are empty
    lists, as vid.stab leaves them.

    Parameters
    ----------
    path : str or path-like
        A file written by :func:`write_transforms` or by ``vidstabdetect``.

    Returns
    -------
    list of list of LocalMotion
        One list a frame, in order, as many as the highest frame number.

    Raises
    ------
    ValueError
        A file in vid.stab's binary format (``TRF``), a header other than ``VID.STAB 1``, a line
        that is neither a comment nor a frame, a frame number below 1, or a frame whose list
        holds another number of local motions than it says.
    """
    with open(path, encoding="ascii", errors="replace") as f:
        text = f.read()
    if text.startswith("TRF"):
        raise ValueError(f"{os.fspath(path)} is in vid.stab's binary format, which is not read; write it as text")
    header = _HEADER.match(text)
    if header is None:
        raise ValueError(f"{os.fspath(path)} does not start with 'VID.STAB <version>': {text[:20]!r}")
    version = int(header.group(1))
    if version != FILE_FORMAT_VERSION:
        raise ValueError(f"{os.fspath(path)} is of vid.stab file version {version}; only {FILE_FORMAT_VERSION} is read")
    frames: dict[int, list[LocalMotion]] = {}
    for line in text[header.end() :].splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        entry = _FRAME.fullmatch(line)
        if entry is None:
            raise ValueError(f"{os.fspath(path)}: expected 'Frame N (List M [...])', got {line[:60]!r}")
        number, count = int(entry.group(1)), int(entry.group(2))
        if number < 1:
            raise ValueError(f"{os.fspath(path)}: frame numbers start at 1, got {number}")
        lms = [_local_motion(lm.groups()) for lm in _LM.finditer(entry.group(3))]
        if len(lms) != count:
            raise ValueError(f"{os.fspath(path)}: frame {number} says {count} local motions but lists {len(lms)}")
        frames[number] = lms
    return [frames.get(n, []) for n in range(1, max(frames, default=0) + 1)]


def _field_centres(shape: tuple[int, int], fields: int) -> np.ndarray:
    """The ``fields × fields`` grid's cell centres, rounded to pixels: ``(fields², 2)`` float64
    ``(x, y)``, row by row."""
    h, w = shape
    xs = np.floor((np.arange(fields) + 0.5) * w / fields)
    ys = np.floor((np.arange(fields) + 0.5) * h / fields)
    gx, gy = np.meshgrid(xs, ys)
    return np.stack([gx.ravel(), gy.ravel()], axis=1)


def _dither(vectors: np.ndarray, frame: int) -> list[tuple[int, int]]:
    """The vectors ``(n, 2)`` as integers whose mean over the fields keeps their fraction.

    ``floor(v + u)`` has mean ``v`` for ``u`` uniform in [0, 1); the offsets ``u`` are the golden
    ratio's sequence, which spreads them evenly over the fields and leaves them uncorrelated
    with the fields' positions (so they bias neither the fitted translation nor the angle). x and
    y, and successive frames, take different stretches of the sequence, so that their rounding
    errors do not line up.
    """
    n = len(vectors)
    index = np.arange(2 * n, dtype=np.float64) + 2 * n * frame
    offsets = ((index + 0.5) * _GOLDEN % 1.0).reshape(n, 2)
    rounded = np.floor(vectors + offsets)
    if rounded.min() < _SHORT_MIN or rounded.max() > _SHORT_MAX:
        moved = np.abs(vectors).max()
        raise ValueError(f"frame {frame + 1}'s motion moves a field by {moved:.0f} px, beyond the format's 16 bits")
    return [(int(vx), int(vy)) for vx, vy in rounded]


def _local_motion(values: tuple[str, ...]) -> LocalMotion:
    """A :class:`LocalMotion` from its seven fields as written."""
    vx, vy, fx, fy, size = (int(v) for v in values[:5])
    return LocalMotion(vx, vy, fx, fy, size, float(values[5]), float(values[6]))
