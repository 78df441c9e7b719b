"""Argument checks shared by the public functions: each names the argument, what it must be and
what it got, and converts what it accepts into what the core reads."""

from __future__ import annotations

import numpy as np

DEPTH_DTYPES = (np.uint8, np.uint16, np.float32, np.float64)


def _native(a: np.ndarray) -> np.ndarray:
    return a if a.dtype.isnative else a.astype(a.dtype.newbyteorder("="))


def depth(value: object, name: str) -> np.ndarray:
    """A depth frame: a 2-D uint8, uint16, float32 or float64 array (float16 is widened to
    float32, exactly). Any memory layout or byte order is accepted."""
    if not isinstance(value, np.ndarray):
        raise TypeError(f"{name} must be a numpy.ndarray, got {type(value).__name__}")
    a = value
    if a.dtype == np.float16:
        a = a.astype(np.float32)
    if a.dtype.type not in DEPTH_DTYPES:
        raise TypeError(f"{name} must have dtype uint8, uint16, float32 or float64, got {a.dtype}")
    if a.ndim != 2:
        raise ValueError(f"{name} must be 2-D (H, W), got shape {a.shape}")
    if a.size == 0:
        raise ValueError(f"{name} must not be empty, got shape {a.shape}")
    return _native(a)


def mask(value: object, name: str, shape: tuple[int, ...]) -> np.ndarray | None:
    """An optional boolean mask of valid pixels, of the frame's shape."""
    if value is None:
        return None
    if not isinstance(value, np.ndarray) or value.dtype != np.bool_:
        got = value.dtype if isinstance(value, np.ndarray) else type(value).__name__
        raise TypeError(f"{name} must be a boolean numpy.ndarray, got {got}")
    if value.shape != shape:
        raise ValueError(f"{name} must have the frame's shape {shape}, got {value.shape}")
    return value


def same_frames(a: np.ndarray, b: np.ndarray, what: str) -> None:
    """Two depth frames of one sequence: the same shape, and the same dtype (a uint8 disparity
    and a uint16 range frame do not measure the same thing)."""
    if a.shape != b.shape:
        raise ValueError(f"{what} must have the same shape, got {a.shape} and {b.shape}")
    if a.dtype != b.dtype:
        raise ValueError(f"{what} must have the same dtype, got {a.dtype} and {b.dtype}")
