"""Helpers shared by the test modules: finding and loading the real data, and warping it by a known
motion."""

from __future__ import annotations

import math
import os
from pathlib import Path

import cv2
import egocomp
import numpy as np
import pytest
from egocomp.data import DATA_ENV

# The shared data beside the checkout (``<root>/shared/data``, the checkout being ``<root>/<name>``):
# the tests' default, so that ``pytest`` works from a clean clone. The package itself has no default.
SIBLING_DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def default_to_sibling_data() -> None:
    """Set ``$EGOCOMP_DATA`` to :data:`SIBLING_DATA` unless it is set already (children inherit it)."""
    os.environ.setdefault(DATA_ENV, str(SIBLING_DATA))


def _imread(path: Path) -> np.ndarray:
    if not path.is_file():
        pytest.fail(f"missing data file {path}", pytrace=False)
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        pytest.fail(f"cv2 could not read {path}", pytrace=False)
    return image


def load_disparity(data_dir: Path, scene: str, scale: float = 1.0) -> np.ndarray:
    """A Middlebury scene's uint8 ground-truth disparity (0 = unknown), optionally downscaled
    with nearest-neighbour sampling (disparity values must not be blended)."""
    d = _imread(data_dir / "middlebury" / scene / "disparity.png")
    assert d.dtype == np.uint8 and d.ndim == 2, (scene, d.dtype, d.shape)
    if scale != 1.0:
        d = cv2.resize(d, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    return d


def load_image(data_dir: Path, scene: str) -> np.ndarray:
    """A Middlebury scene's left view (BGR, or gray for ``map``)."""
    return _imread(data_dir / "middlebury" / scene / "image.png")


def load_tum_depth(data_dir: Path) -> np.ndarray:
    """The TUM RGB-D frame's uint16 depth (metres × 5000, 0 = no reading)."""
    d = _imread(data_dir / "tum_frame" / "depth.png")
    assert d.dtype == np.uint16 and d.ndim == 2, (d.dtype, d.shape)
    return d


def motion_matrix(shape: tuple[int, int], rotation_deg: float, tx: float = 0.0, ty: float = 0.0) -> np.ndarray:
    """The CONVENTIONS matrix built from OpenCV alone: getRotationMatrix2D about
    c = ((W − 1)/2, (H − 1)/2) with (tx, ty) added to the last column."""
    h, w = shape
    m = cv2.getRotationMatrix2D(((w - 1) / 2.0, (h - 1) / 2.0), rotation_deg, 1.0)
    m[:, 2] += (tx, ty)
    return m


def warp_depth(depth: np.ndarray, rotation_deg: float, tx: float = 0.0, ty: float = 0.0) -> np.ndarray:
    """Move a depth frame's scene by a known motion (nearest-neighbour, 0 = unknown outside)."""
    h, w = depth.shape
    return cv2.warpAffine(
        depth, motion_matrix((h, w), rotation_deg, tx, ty), (w, h), flags=cv2.INTER_NEAREST, borderValue=0
    )


def pose(rotation_deg: tuple[float, float, float] = (0, 0, 0), translation: tuple[float, float, float] = (0, 0, 0)):
    """A 4×4 rigid transform: rotations about x, then y, then z (degrees), then a translation (m)."""
    ax, ay, az = np.radians(rotation_deg)
    rx = np.array([[1, 0, 0], [0, math.cos(ax), -math.sin(ax)], [0, math.sin(ax), math.cos(ax)]])
    ry = np.array([[math.cos(ay), 0, math.sin(ay)], [0, 1, 0], [-math.sin(ay), 0, math.cos(ay)]])
    rz = np.array([[math.cos(az), -math.sin(az), 0], [math.sin(az), math.cos(az), 0], [0, 0, 1]])
    m = np.eye(4)
    m[:3, :3] = rz @ ry @ rx
    m[:3, 3] = translation
    return m


def moved_depth(depth: np.ndarray, rt: np.ndarray, camera: egocomp.Intrinsics, scale: float = 5000.0) -> np.ndarray:
    """The range frame (as read, ``scale`` a metre) that a camera moved by ``rt`` (a :func:`pose`:
    previous to current camera coordinates, metres) sees of ``depth``'s readings: each moved and
    projected to its nearest pixel, the nearest kept where several land, 0 where none does."""
    v, u = np.nonzero(depth)
    z = depth[v, u] / scale
    p = np.stack([(u - camera.cx) / camera.fx * z, (v - camera.cy) / camera.fy * z, z])
    q = rt[:3, :3] @ p + rt[:3, 3:4]
    x = np.rint(camera.fx * q[0] / q[2] + camera.cx).astype(int)
    y = np.rint(camera.fy * q[1] / q[2] + camera.cy).astype(int)
    h, w = depth.shape
    seen = (q[2] > 0) & (x >= 0) & (x < w) & (y >= 0) & (y < h)
    nearest = np.full(depth.shape, np.inf)
    np.minimum.at(nearest, (y[seen], x[seen]), q[2][seen])
    return np.where(np.isfinite(nearest), np.rint(nearest * scale), 0).astype(depth.dtype)


def high_band(signal: np.ndarray, first: int) -> np.ndarray:
    """``signal`` (along axis 0) less the line from its first sample to its last, with its Fourier
    components below index ``first`` taken out: the shake a smooth path leaves, written plainly.
    :mod:`egocomp.quality` takes its band from the sine series instead; the two agree on a path
    that starts and ends at one speed."""
    n = len(signal)
    line = signal[0] + np.multiply.outer(np.arange(n) / (n - 1), signal[-1] - signal[0])
    spectrum = np.fft.rfft(signal - line, axis=0)
    spectrum[:first] = 0
    return np.fft.irfft(spectrum, n, axis=0)
