"""Writes a tiny dataset in the Caltech101 layout beside this script, for the loader's tests:
``python tests/recognition/make_caltech.py``.

``caltech/101_ObjectCategories/cup/`` holds 6 crops of the embedded sample's paint cup (moved and
turned a little) and ``caltech/101_ObjectCategories/BACKGROUND_Google/`` 6 other patches of the
sample, as JPEG files named as Caltech101 names them (``image_0001.jpg``).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
from egocomp.data import load_sample
from egocomp.recognition.demo import TARGET
from egocomp.recognition.training import BACKGROUND, scene_set

HERE = Path(__file__).resolve().parent
COUNT = 6


def main() -> None:
    root = HERE / "caltech" / "101_ObjectCategories"
    shutil.rmtree(HERE / "caltech", ignore_errors=True)
    _, image = load_sample()
    cut = scene_set(image, TARGET, positives=COUNT, negatives=COUNT, seed=1)
    for name, images in (("cup", cut.positives), (BACKGROUND, cut.negatives)):
        (root / name).mkdir(parents=True)
        for k, crop in enumerate(images, 1):
            cv2.imwrite(str(root / name / f"image_{k:04d}.jpg"), crop, [cv2.IMWRITE_JPEG_QUALITY, 90])


if __name__ == "__main__":
    main()
