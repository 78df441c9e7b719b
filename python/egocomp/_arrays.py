"""Argument checks shared by the public functions: each names the argument, what it must be and
what it got, and converts what it accepts into what the core reads."""

from __future__ import annotations

import functools
import math

import numpy as np

from . import _core
from .config import EstimatorConfig
from .extras import load

DEPTH_DTYPES = (np.uint8, np.uint16, np.float32, np.float64)
MAX_PIXELS = _core.MAX_PIXELS  # the most pixels a frame may have: a pair takes about 40 bytes a pixel


def _native(a: np.ndarray) -> np.ndarray:
    return a if a.dtype.isnative else a.astype(a.dtype.newbyteorder("="))


def depth(value: object, name: str) -> np.ndarray:
    """A depth frame: a 2-D array of one of the dtypes the core reads.

    uint8, uint16, float32 and float64 pass as they are (in native byte order; any memory layout).
    float16 is widened to float32, exactly. The other integer dtypes (int8 … int64, uint32,
    uint64) are range, as uint16 is: they become float64 with 0 → NaN, so that 0 stays invalid
    (values beyond 2**53 round). bool, complex, object and every other dtype raise TypeError.
    """
    if not isinstance(value, np.ndarray):
        raise TypeError(f"{name} must be a numpy.ndarray, got {type(value).__name__}")
    a = value
    if a.ndim != 2:
        raise ValueError(f"{name} must be 2-D (H, W), got shape {a.shape}")
    if a.size == 0:
        raise ValueError(f"{name} must not be empty, got shape {a.shape}")
    if a.size > MAX_PIXELS:
        raise ValueError(f"{name} may have at most {MAX_PIXELS} pixels, got shape {a.shape}")
    if a.dtype.kind == "f" and a.dtype.itemsize == 2:  # float16, either byte order
        return a.astype(np.float32)
    if a.dtype.kind in "iu" and a.dtype.type not in DEPTH_DTYPES:
        out = a.astype(np.float64)
        out[a == 0] = np.nan
        return out
    if a.dtype.type not in DEPTH_DTYPES:
        raise TypeError(
            f"{name} must have a real integer or float dtype (uint8, uint16, float32 or "
            f"float64 as they are), got {a.dtype}"
        )
    return _native(a)


def gray(value: object, name: str) -> np.ndarray:
    """A uint8 camera image as uint8 gray (H, W): gray as it is, (H, W, 1) without its axis, BGR
    (H, W, 3) and BGRA (H, W, 4), in OpenCV's order, by OpenCV's weights (``cv2.COLOR_BGR2GRAY``:
    0.299 R + 0.587 G + 0.114 B). The one conversion every part of egocomp uses."""
    if not isinstance(value, np.ndarray):
        raise TypeError(f"{name} must be a numpy.ndarray, got {type(value).__name__}")
    if value.dtype != np.uint8:
        raise TypeError(f"{name} must be uint8, got {value.dtype}")
    if value.size == 0:
        raise ValueError(f"{name} must not be empty, got shape {value.shape}")
    if value.ndim == 2:
        return value
    if value.ndim == 3 and value.shape[2] == 1:
        return np.ascontiguousarray(value[:, :, 0])
    if value.ndim == 3 and value.shape[2] in (3, 4):
        cv2 = load("cv2", "converting colour images to gray")
        code = cv2.COLOR_BGR2GRAY if value.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
        return cv2.cvtColor(np.ascontiguousarray(value), code)
    raise ValueError(f"{name} must be gray (H, W) or BGR (H, W, 3) or BGRA (H, W, 4), got shape {value.shape}")


def mask(value: object, name: str, shape: tuple[int, ...]) -> np.ndarray | None:
    """An optional boolean mask of valid pixels, of the frame's shape."""
    if value is None:
        return None
    if not isinstance(value, np.ndarray) or value.dtype != np.bool_:
        got = value.dtype if isinstance(value, np.ndarray) else type(value).__name__
        raise TypeError(f"{name} must be a boolean numpy.ndarray, got {got}")
    if value.shape != shape:
        raise ValueError(f"{name} must have the frame's shape {shape}, got {value.shape}")
    # A numpy bool may hold any byte (a view of raw bytes, say), which numpy reads as True but
    # Rust's bool may not: the comparison makes every element exactly 0 or 1.
    return value != 0


def image(value: object, name: str, shape: tuple[int, ...]) -> np.ndarray | None:
    """An optional camera image of a depth frame's instant, on its pixel grid: uint8, gray
    (H, W) or colour (H, W, C)."""
    if value is None:
        return None
    if not isinstance(value, np.ndarray):
        raise TypeError(f"{name} must be a numpy.ndarray, got {type(value).__name__}")
    if value.dtype != np.uint8:
        raise TypeError(f"{name} must be uint8, got {value.dtype}")
    if value.ndim not in (2, 3) or value.shape[:2] != shape or value.size == 0:
        raise ValueError(
            f"{name} must have the depth frame's (H, W) {shape} and at most a channel axis, got {value.shape}"
        )
    return value


def images(prev: object, curr: object, shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray] | None:
    """A pair's optional camera images: both or neither, as :func:`image`."""
    p, c = image(prev, "prev_image", shape), image(curr, "curr_image", shape)
    if p is None and c is None:
        return None
    if p is None or c is None:
        raise ValueError(
            f"give both prev_image and curr_image or neither, got only {'prev_image' if c is None else 'curr_image'}"
        )
    return p, c


def same_frames(a: np.ndarray, b: np.ndarray, what: str) -> None:
    """Two depth frames of one sequence: the same shape, and the same dtype (a uint8 disparity
    and a uint16 range frame do not measure the same thing)."""
    if a.shape != b.shape:
        raise ValueError(f"{what} must have the same shape, got {a.shape} and {b.shape}")
    if a.dtype != b.dtype:
        raise ValueError(f"{what} must have the same dtype, got {a.dtype} and {b.dtype}")


def deep_enough(frame: np.ndarray, name: str, level: int) -> None:
    """A frame large enough for a level-``level`` wavelet decomposition."""
    need = 2**level
    if min(frame.shape) < need:
        h, w = frame.shape
        raise ValueError(f"{name} must be at least {need}×{need} pixels for a level-{level} decomposition, got {h}×{w}")


@functools.cache
def _default_config() -> EstimatorConfig:
    # Frozen, so one instance (and its core copy) serves every call: validating and converting a
    # fresh one took about 40 µs a call.
    return EstimatorConfig()


def config(value: object) -> EstimatorConfig:
    """The estimator configuration: ``None`` (the defaults) or an ``EstimatorConfig``."""
    if value is None:
        return _default_config()
    if not isinstance(value, EstimatorConfig):
        raise TypeError(f"config must be an egocomp.EstimatorConfig or None, got {type(value).__name__}")
    return value


def choice(name: str, value: object, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, allowed))}, got {value!r}")


def number(
    name: str,
    value: object,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"{name} must be a number, got {type(value).__name__} {value!r}")
    try:
        v = float(value)
    except OverflowError:
        v = math.inf
    bad = not math.isfinite(v)
    if low is not None:
        bad |= v <= low if low_open else v < low
    if high is not None:
        bad |= v >= high if high_open else v > high
    if bad:
        lo = "" if low is None else ("> " if low_open else ">= ") + f"{low:g}"
        hi = "" if high is None else ("< " if high_open else "<= ") + f"{high:g}"
        rng = " and ".join(x for x in (lo, hi) if x)
        raise ValueError(f"{name} must be finite and {rng}, got {value!r}")


def integer(name: str, value: object, *, low: int, high: int | None = 2**64 - 1) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{name} must be an int, got {type(value).__name__} {value!r}")
    if value < low or (high is not None and value > high):
        rng = f">= {low}" + ("" if high is None else f" and <= {high}")
        raise ValueError(f"{name} must be {rng}, got {value!r}")
