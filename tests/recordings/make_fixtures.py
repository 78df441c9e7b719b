"""Writes the tiny recordings the stabilize tests read, one in every format egocomp reads, beside
this script: ``python tests/recordings/make_fixtures.py``.

Every recording holds the same 8 instants: the embedded Middlebury "Art" scene at 128×96, its
disparity turned into uint16 range (millimetres), seen by a camera that pans right by 2 px a frame
and shakes by ±1.5 px, ±0.8 px and ±1° about that pan. ``truth.csv`` lists each frame's true motion
from the first frame. The depth stamps trail the image stamps by 5 ms, as an RGB-D sensor's two
streams do.

- ``tum/``: the TUM RGB-D layout (``depth.txt``, ``rgb.txt``, ``depth/`` and ``rgb/`` PNGs). Its
  ``depth/`` and ``rgb/`` folders are also the folder-pair input.
- ``rgb.mp4``: the images as an H.264 video, for a video beside the depth folder.
- ``stack.npz``: ``depth``, ``image`` and ``timestamp`` arrays.
- ``ros1.bag``, ``ros2_sqlite3/``, ``ros2_mcap/`` (compressed images) and ``realsense.bag``: bags
  written with rosbags (``bags.py``).
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import cv2
import egocomp
import numpy as np
from egocomp.data import load_sample
from egocomp.io import VideoWriter

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import bags  # noqa: E402 (beside this script)

SHAPE = (96, 128)
FRAMES = 8
START = 1700000000.0
PERIOD = 1 / 30
DEPTH_DELAY = 0.005


def true_motions() -> list[egocomp.Motion]:
    """Each frame's motion from the first: a 2 px a frame pan with an alternating shake."""
    out = [egocomp.Motion.identity(SHAPE)]
    for k in range(1, FRAMES):
        s = (-1) ** k
        out.append(egocomp.Motion(1.0 * s, 2.0 * k + 1.5 * s, 0.8 * s, shape=SHAPE))
    return out


def frames() -> list[tuple[float, np.ndarray, np.ndarray]]:
    """The instants: (image timestamp, uint16 range in mm, BGR image)."""
    disparity, colour = load_sample()
    h, w = SHAPE
    d = cv2.resize(disparity, (w, h), interpolation=cv2.INTER_NEAREST)
    image = cv2.resize(colour, (w, h), interpolation=cv2.INTER_AREA)
    depth = np.where(d > 0, 60000.0 / np.maximum(d, 1), 0).astype(np.uint16)
    out = []
    for k, motion in enumerate(true_motions()):
        back = motion.inverse()
        out.append(
            (
                START + k * PERIOD,
                egocomp.compensate(depth, back, interpolation="nearest"),
                egocomp.compensate(image, back),
            )
        )
    return out


def main() -> None:
    instants = frames()
    for old in ("tum", "ros1.bag", "ros2_sqlite3", "ros2_mcap", "realsense.bag", "rgb.mp4", "stack.npz"):
        target = HERE / old
        if target.is_dir():
            shutil.rmtree(target)
        target.unlink(missing_ok=True)
    tum = HERE / "tum"
    (tum / "depth").mkdir(parents=True)
    (tum / "rgb").mkdir()
    depth_list, rgb_list = ["# depth maps"], ["# color images"]
    for t, depth, image in instants:
        td = t + DEPTH_DELAY
        cv2.imwrite(str(tum / "depth" / f"{td:.6f}.png"), depth)
        cv2.imwrite(str(tum / "rgb" / f"{t:.6f}.png"), image)
        depth_list.append(f"{td:.6f} depth/{td:.6f}.png")
        rgb_list.append(f"{t:.6f} rgb/{t:.6f}.png")
    (tum / "depth.txt").write_text("\n".join(depth_list) + "\n")
    (tum / "rgb.txt").write_text("\n".join(rgb_list) + "\n")
    with VideoWriter(HERE / "rgb.mp4", fps=1 / PERIOD) as video:
        for _, _, image in instants:
            video.write(image)
    np.savez_compressed(
        HERE / "stack.npz",
        depth=np.stack([d for _, d, _ in instants]),
        image=np.stack([i for _, _, i in instants]),
        timestamp=np.array([t for t, _, _ in instants]),
    )
    delayed = [(t + DEPTH_DELAY, d, i) for t, d, i in instants]
    bags.write_ros1(HERE / "ros1.bag", delayed)
    bags.write_ros2(HERE / "ros2_sqlite3", delayed, storage="sqlite3")
    bags.write_ros2(HERE / "ros2_mcap", delayed, storage="mcap", compressed=True, image_format="png")
    bags.write_realsense(HERE / "realsense.bag", delayed)
    lines = ["frame,rotation_deg,tx,ty"] + [f"{k},{m.rotation_deg},{m.tx},{m.ty}" for k, m in enumerate(true_motions())]
    (HERE / "truth.csv").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
