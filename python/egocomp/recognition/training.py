"""Training images: the Caltech101 layout, and a built-in set cut from one scene.

Caltech101 (Fei-Fei, Fergus and Perona, 2004) keeps each category's images in
``101_ObjectCategories/<category>/*.jpg`` and the negatives in ``BACKGROUND_Google``; the paper
trains its HMAX on 50 positive and 50 background images of a category. It cannot be downloaded
here, so :func:`scene_set` makes a set of the same kind from a scene: crops of one object, moved,
turned and scaled a little, as positives, and patches of the rest of the scene as negatives.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..extras import load
from ..io.files import read_image

__all__ = ["BACKGROUND", "TrainingSet", "load_caltech", "scene_set"]

BACKGROUND = "BACKGROUND_Google"
IMAGES = (".jpg", ".jpeg", ".png")


@dataclass(frozen=True)
class TrainingSet:
    """Positive and negative images, uint8 gray or BGR."""

    positives: list[np.ndarray]
    negatives: list[np.ndarray]


def _folder(root: Path, name: str) -> Path:
    for candidate in (root / name, root / "101_ObjectCategories" / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"{root} has no {name}/ (nor 101_ObjectCategories/{name}/): not the Caltech101 layout")


def load_caltech(
    root: str | os.PathLike[str], category: str, *, positives: int = 50, negatives: int = 50, seed: int = 0
) -> TrainingSet:
    """A category's images and background images from the Caltech101 layout, as the paper trains.

    Parameters
    ----------
    root : path
        The folder holding ``101_ObjectCategories/`` (or that folder itself).
    category : str
        The category's folder name, e.g. ``"laptop"``.
    positives, negatives : int
        How many of each, drawn without replacement (all if there are fewer).
    seed : int
        Seeds the draw.

    Raises
    ------
    FileNotFoundError
        No such category or no background folder, named; or a folder without images.
    """
    rng = np.random.default_rng(seed)
    picked = []
    for name, count in ((category, positives), (BACKGROUND, negatives)):
        folder = _folder(Path(root), name)
        files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGES)
        if not files:
            raise FileNotFoundError(f"{folder} holds no images ({', '.join(IMAGES)})")
        chosen = rng.choice(len(files), size=min(count, len(files)), replace=False)
        picked.append([read_image(files[i]) for i in sorted(chosen)])
    return TrainingSet(*picked)


def scene_set(
    image: np.ndarray,
    box: tuple[int, int, int, int],
    *,
    positives: int = 50,
    negatives: int = 50,
    shift_px: float = 4.0,
    roll_deg: float = 3.0,
    scale: float = 0.05,
    seed: int = 0,
) -> TrainingSet:
    """A training set cut from one image: ``positives`` crops of the object in ``box`` (x, y, w,
    h), each moved by up to ``shift_px``, turned by up to ``roll_deg`` and scaled by up to
    ``scale`` about its centre, and ``negatives`` patches of the same size that overlap it by less
    than a tenth (intersection over union).

    Raises
    ------
    ValueError
        A box outside the image, or an image with no room for negatives.
    """
    cv2 = load("cv2", "egocomp.recognition")
    x, y, w, h = box
    ih, iw = image.shape[:2]
    if not (0 <= x and 0 <= y and x + w <= iw and y + h <= ih and w > 0 and h > 0):
        raise ValueError(f"box {box} is not inside the {iw}x{ih} image")
    rng = np.random.default_rng(seed)
    cx, cy = x + w / 2.0, y + h / 2.0
    pos: list[np.ndarray] = []
    for _ in range(positives):
        m = cv2.getRotationMatrix2D((cx, cy), rng.uniform(-roll_deg, roll_deg), 1.0 + rng.uniform(-scale, scale))
        m[:, 2] += rng.uniform(-shift_px, shift_px, 2) - (cx - w / 2.0, cy - h / 2.0)
        pos.append(cv2.warpAffine(image, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT))
    neg: list[np.ndarray] = []
    for _ in range(200 * negatives):
        if len(neg) == negatives:
            break
        nx, ny = int(rng.integers(0, iw - w + 1)), int(rng.integers(0, ih - h + 1))
        ix = max(0, min(nx + w, x + w) - max(nx, x))
        iy = max(0, min(ny + h, y + h) - max(ny, y))
        if ix * iy / (2 * w * h - ix * iy) < 0.1:
            neg.append(np.ascontiguousarray(image[ny : ny + h, nx : nx + w]))
    if len(neg) < negatives:
        raise ValueError(f"the {iw}x{ih} image has no room for {negatives} negatives of {w}x{h} apart from {box}")
    return TrainingSet(pos, neg)
