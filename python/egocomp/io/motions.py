"""The motion file of a stabilisation run, both sides: its columns, the row of one frame as
``egocomp stabilize`` writes it, and the reader that types the rows back.

:class:`~egocomp.io.writers.MotionWriter` writes the rows as CSV or JSON lines; ``egocomp plot``
reads them with :func:`read_motions`.
"""

from __future__ import annotations

import csv
import operator
import os
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, Union

import numpy as np

from ..trajectory import virtual

if TYPE_CHECKING:
    from ..stabilizer import StabilizedFrame

__all__ = ["COLUMNS", "read_motions", "row", "typed_row"]

# The motion file's columns: vidstab's transform columns first (dx, dy in px, da in degrees: the
# inter-frame motion, counter-clockwise on screen as egocomp's Motion), then egocomp's own, then the
# trajectory (x, y, a: the cumulative motion from the first frame) and its smoothed path.
COLUMNS = (
    "frame",
    "timestamp",
    "dx",
    "dy",
    "da",
    "ok",
    "confidence",
    "failure",
    "n_inliers",
    "x",
    "y",
    "a",
    "smooth_x",
    "smooth_y",
    "smooth_a",
)


def row(k: int, timestamp: float | None, frame: StabilizedFrame) -> dict[str, object]:
    """Frame ``k``'s row: a value for every one of :data:`COLUMNS`.

    Parameters
    ----------
    k : int
        The frame's index in the run, from 0.
    timestamp : float or None
        Its time, in seconds, if the recording has one.
    frame : StabilizedFrame
        What the stabiliser made of it: its inter-frame motion, its cumulative one and the
        correction, from which the smoothed path follows.

    Returns
    -------
    dict of str to object
        ``failure`` is the :class:`~egocomp.Failure` name in lower case, or ``""``.
    """
    m, c = frame.motion, frame.cumulative
    smoothed = virtual(c, frame.correction)
    return {
        "frame": k,
        "timestamp": timestamp,
        "dx": m.tx,
        "dy": m.ty,
        "da": m.rotation_deg,
        "ok": m.ok,
        "confidence": m.confidence,
        "failure": "" if m.failure is None else m.failure.name.lower(),
        "n_inliers": m.n_inliers,
        "x": c.tx,
        "y": c.ty,
        "a": c.rotation_deg,
        "smooth_x": float(smoothed[0]),
        "smooth_y": float(smoothed[1]),
        "smooth_a": float(smoothed[2]),
    }


def _integer(value: object) -> int:
    return int(value) if isinstance(value, str) else operator.index(value)  # type: ignore[arg-type]


def _real(value: object) -> float:
    if isinstance(value, bool):
        raise TypeError("a bool is not a number")
    return float(value)  # type: ignore[arg-type]


def _optional_real(value: object) -> float | None:
    return None if value is None or value == "" else _real(value)


def _flag(value: object) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, str) and value.lower() in ("true", "false"):
        return value.lower() == "true"
    raise ValueError("not a flag")


def _optional_text(value: object) -> str | None:
    if value is None or value == "":
        return None
    if not isinstance(value, str):
        raise TypeError("not text")
    return value


_PARSERS: dict[str, tuple[Callable[[object], Any], str]] = {
    "frame": (_integer, "an integer"),
    "timestamp": (_optional_real, "seconds or empty"),
    "ok": (_flag, "true or false"),
    "failure": (_optional_text, "a failure's name or empty"),
    "n_inliers": (_integer, "an integer"),
}


def typed_row(raw: Mapping[str, object], where: str) -> dict[str, Any]:
    """One motion row with its values typed (from the CSV's strings, or from typed values):
    ``where`` names it in errors, a ValueError naming the column and the value."""
    missing = [c for c in COLUMNS if c not in raw]
    if missing:
        raise ValueError(f"{where} lacks the column{'s' if len(missing) > 1 else ''} {', '.join(missing)}")
    typed = {}
    for name in COLUMNS:
        parse, what = _PARSERS.get(name, (_real, "a number"))
        try:
            typed[name] = parse(raw[name])
        except (TypeError, ValueError):
            raise ValueError(f"{where}: {name} must be {what}, got {raw[name]!r}") from None
    return typed


def read_motions(path: Union[str, os.PathLike]) -> list[dict[str, Any]]:
    """Read the motion CSV that ``egocomp stabilize`` writes.

    Parameters
    ----------
    path : path
        A CSV with a header row naming at least :data:`COLUMNS` (others are ignored): ``frame``
        (int); ``timestamp`` (seconds, or empty); ``dx``, ``dy`` (px) and ``da`` (degrees), the
        inter-frame motion; ``ok`` (``true``/``false``); ``confidence`` (0–1); ``failure`` (a
        :class:`~egocomp.Failure` name in lower case, e.g. ``no_reference_objects``, or empty);
        ``n_inliers`` (int); ``x``, ``y``, ``a`` the cumulative trajectory and ``smooth_x``,
        ``smooth_y``, ``smooth_a`` the smoothed one (px, px, degrees).

    Returns
    -------
    list of dict
        One dict a row, keyed by :data:`COLUMNS`: int, float, bool, and None for an empty
        ``timestamp`` or ``failure``.

    Raises
    ------
    FileNotFoundError
        There is no such file.
    ValueError
        The header lacks a column (the message names every one missing), or a value does not
        parse (the message names the line, the column and the value).
    """
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        if reader.fieldnames is None:
            raise ValueError(f"{path} is empty: expected the header {','.join(COLUMNS)}")
        missing = [c for c in COLUMNS if c not in reader.fieldnames]
        if missing:
            raise ValueError(
                f"{path} lacks the column{'s' if len(missing) > 1 else ''} {', '.join(missing)} "
                f"(its header is {','.join(reader.fieldnames)})"
            )
        return [typed_row(raw, f"{path}, line {reader.line_num}") for raw in reader]
