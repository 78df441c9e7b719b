"""The paper's section 3.4 as an experiment: an object localised by HMAX in every frame of a
walking robot's view, without and with egocomp's compensation. ``egocomp recognize-demo`` runs it.

The scene is the embedded Middlebury "Art" sample, its reference frame the sample itself, and the
target the paint cup at :data:`TARGET`. A detector is trained on the reference frame alone
(:func:`~egocomp.recognition.training.scene_set`), then every frame of a gait sequence (sway, bob
and roll at the step rate, as ``egocomp evaluate`` makes them, larger than its default so that the
shift matters at the cup's size) is searched, raw and compensated (a locked
:class:`egocomp.Stabilizer` fed the depth and the image).

The figures, for both:

- ``jitter_px``: the spread of the top box's centre (the median distance from the frames' median
  centre, so that a frame whose top box is elsewhere counts as one frame, not as its distance), in
  the reference frame's coordinates: the raw frame's own pixels taken as they are (a robot that
  does not compensate), the compensated frame's pixels (which are the reference frame's).
- ``hit_rate``: the fraction of frames whose top box overlaps the true box in the reference frame
  by an intersection over union of 0.5 or more.
- ``hit_rate_own_frame``: the same against the true box moved into each frame's own coordinates
  (the compensated frame's are the reference frame's), which shows the effect of the roll on HMAX
  itself apart from the shift.
- ``ms_per_frame``: of the recognition and of the compensation.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..data import load_sample
from ..motion import Motion
from ..stabilizer import Stabilizer
from ..synthetic import gait_sequence
from .detector import Box, Detector
from .training import scene_set

__all__ = ["TARGET", "Result", "run"]

TARGET = (349, 270, 72, 78)  # (x, y, w, h): the paint cup of the sample and its rim of table, in its pixels
STRONGEST = 3  # boxes drawn a frame, as the paper shows


@dataclass(frozen=True)
class Result:
    """The experiment's figures (see the module's docstring) and each frame's boxes."""

    frames: int
    jitter_px: dict[str, float]
    hit_rate: dict[str, float]
    hit_rate_own_frame: dict[str, float]
    ms_per_frame: dict[str, float]
    boxes: dict[str, list[list[Box]]]
    images: dict[str, list[np.ndarray]]

    def as_json(self) -> dict[str, object]:
        """The figures, under the keys ``egocomp recognize-demo --json`` writes."""
        return {
            "frames": self.frames,
            "jitter_px": self.jitter_px,
            "hit_rate": self.hit_rate,
            "hit_rate_own_frame": self.hit_rate_own_frame,
            "ms_per_frame": self.ms_per_frame,
        }


def _moved(box: tuple[float, float, float, float], motion: Motion) -> Box:
    """The axis-aligned box around ``box``'s corners carried by ``motion`` (reference → frame)."""
    x, y, w, h = box
    corners = np.array([[x, y, 1], [x + w, y, 1], [x, y + h, 1], [x + w, y + h, 1]], np.float64)
    p = corners @ motion.matrix.T
    lo, hi = p.min(axis=0), p.max(axis=0)
    return Box(float(lo[0]), float(lo[1]), float(hi[0] - lo[0]), float(hi[1] - lo[1]), 0.0)


def _jitter(boxes: list[list[Box]]) -> float:
    centres = np.array([b[0].centre for b in boxes])
    return float(np.median(np.hypot(*(centres - np.median(centres, axis=0)).T)))


def run(
    *,
    frames: int = 30,
    sway_px: float = 24.0,
    bob_px: float = 12.0,
    roll_deg: float = 5.0,
    prototypes: int = 120,
    seed: int = 0,
) -> Result:
    """Train on the reference frame, then localise the target in every frame, raw and compensated."""
    disparity, image = load_sample()
    train = scene_set(image, TARGET, seed=seed)
    detector = Detector.train(train.positives, train.negatives, prototypes=prototypes, seed=seed)
    seq = gait_sequence(disparity, image, frames=frames, sway_px=sway_px, bob_px=bob_px, roll_deg=roll_deg)
    x, y, w, h = (float(v) for v in TARGET)
    truth = Box(x, y, w, h, 0.0)
    stab = Stabilizer(mode="lock")
    boxes: dict[str, list[list[Box]]] = {"raw": [], "compensated": []}
    images: dict[str, list[np.ndarray]] = {"raw": [], "compensated": []}
    hits: dict[str, list[bool]] = {"raw": [], "compensated": []}
    own: dict[str, list[bool]] = {"raw": [], "compensated": []}
    ms = {"recognition": 0.0, "compensation": 0.0}
    for depth, picture, motion in zip(seq.depths, seq.images, seq.absolute):
        start = time.perf_counter()
        frame = stab.process(depth, picture)
        ms["compensation"] += time.perf_counter() - start
        assert frame is not None and frame.image is not None  # lock mode has no latency; an image was given
        steady = frame.image
        for kind, view in (("raw", picture), ("compensated", steady)):
            start = time.perf_counter()
            found = detector.localize(view, STRONGEST)
            ms["recognition"] += (time.perf_counter() - start) / 2
            boxes[kind].append(found)
            images[kind].append(view)
            hits[kind].append(found[0].iou(truth) >= 0.5)
            where = _moved(TARGET, motion) if kind == "raw" else truth
            own[kind].append(found[0].iou(where) >= 0.5)
    n = len(seq.depths)
    return Result(
        n,
        {k: _jitter(v) for k, v in boxes.items()},
        {k: float(np.mean(v)) for k, v in hits.items()},
        {k: float(np.mean(v)) for k, v in own.items()},
        {k: v * 1e3 / n for k, v in ms.items()},
        boxes,
        images,
    )


def figure(result: Result, path: Path | str, *, shown: int = 4) -> Path:
    """The three strongest boxes on a few frames, raw (top) and compensated (bottom), with the
    true box in the reference frame dashed, as the paper's figure shows them."""
    from ..plot import _figure

    fig = _figure(figsize=(3.2 * shown, 5.6), layout="constrained")
    from matplotlib.patches import Rectangle

    picks = np.linspace(0, result.frames - 1, shown).round().astype(int)
    axes = fig.subplots(2, shown, squeeze=False)
    colours = ("#e41a1c", "#ff7f00", "#ffff33")
    for row, kind in enumerate(("raw", "compensated")):
        for ax, k in zip(axes[row], picks):
            view = result.images[kind][k]
            ax.imshow(view[..., ::-1] if view.ndim == 3 else view, cmap="gray")
            x, y, w, h = TARGET
            ax.add_patch(Rectangle((x, y), w, h, fill=False, ls="--", lw=1.2, ec="white"))
            for box, colour in zip(result.boxes[kind][k], colours):
                ax.add_patch(Rectangle((box.x, box.y), box.w, box.h, fill=False, lw=1.6, ec=colour))
            ax.set_title(f"{kind}, frame {k}", fontsize=9)
            ax.set_axis_off()
    fig.suptitle(
        "HMAX's three strongest boxes (red, orange, yellow); the cup where the reference frame has it (dashed)"
    )
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90, metadata={"Software": None})
    return out
