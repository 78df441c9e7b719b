"""Whole recordings stabilised and scored by ITF: the walking-gait sequences of the shared
Middlebury scenes and the shared real clip, in each mode of ``egocomp stabilize``.

Each recording runs through :func:`egocomp.pipeline.stabilize`, as the command runs it, and is
scored by its ITF before and after (the mean PSNR of consecutive frames, over the area both frames
of a pair cover). ``python -m egocomp.lab.stabilization --out DIR`` writes ``stabilization.json``
and ``stabilization.md``.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..data import data_dir
from ..io import Frame, Recording, open_recording
from ..pipeline import stabilize
from . import evaluation

__all__ = ["MODES", "Row", "main", "markdown", "score"]

# The runs each recording gets: a name, and egocomp.pipeline.stabilize's options.
MODES: dict[str, dict[str, object]] = {
    "lock": {"mode": "lock"},
    "smooth": {"mode": "smooth"},
    "smooth, causal": {"mode": "smooth", "causal": True},
    "smooth, crop": {"mode": "smooth", "border_type": "crop"},
}


@dataclass(frozen=True)
class Row:
    """One recording in one mode."""

    recording: str
    size: str
    frames: int
    mode: str
    itf_before: float
    itf_after: float
    not_estimated: int
    zoom: float


class _Frames(Recording):
    """An in-memory sequence as a recording: its depth frames and images, no timestamps."""

    def __init__(self, name: str, depths: Sequence[np.ndarray], images: Sequence[np.ndarray]) -> None:
        self.path = name
        self.has_images = True
        self._frames = list(zip(depths, images))

    def __len__(self) -> int:
        return len(self._frames)

    def __iter__(self) -> Iterator[Frame]:
        for k, (depth, image) in enumerate(self._frames):
            yield Frame(None, depth, image, f"frame {k}")


def _rows(recording: Recording, size: str) -> list[Row]:
    out = []
    for mode, options in MODES.items():
        s = stabilize(recording, **options)  # type: ignore[arg-type]
        assert s.itf_before is not None and s.itf_after is not None  # every recording has 2+ frames
        out.append(
            Row(
                recording.path,
                size,
                s.frames_in,
                mode,
                s.itf_before,
                s.itf_after,
                sum(s.not_estimated.values()),
                s.zoom,
            )
        )
    return out


def score(*, frames: int = 30, scenes: Sequence[str] | None = None, real: bool = True) -> list[Row]:
    """Every mode on the gait sequence of each shared scene (native size, the evaluation's sway,
    bob and roll) and on the shared real clip."""
    rows = []
    for scene in scenes if scenes is not None else evaluation.scene_names():
        disparity, image = evaluation.load_scene(scene)
        seq = evaluation.gait_sequence(disparity, image, frames=frames, scene=scene)
        h, w = seq.depths[0].shape
        rows += _rows(_Frames(scene, seq.depths, seq.images), f"{w}x{h}")
    if real:
        rows += _rows(open_recording(data_dir() / "tum_fr1_rpy"), "640x480")
    return rows


def markdown(rows: Sequence[Row]) -> str:
    """The rows as a Markdown table, and the gait sequences' mean per mode."""
    lines = [
        "| recording | size | frames | mode | ITF before dB | ITF after dB | gain dB | not estimated | zoom |",
        "| --- | --- | --: | --- | --: | --: | --: | --: | --: |",
    ]
    for r in rows:
        lines.append(
            f"| {r.recording} | {r.size} | {r.frames} | {r.mode} | {r.itf_before:.2f} | {r.itf_after:.2f} | "
            f"{r.itf_after - r.itf_before:+.2f} | {r.not_estimated} | {r.zoom:.2f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m egocomp.lab.stabilization", description=__doc__)
    parser.add_argument("--out", default="stabilization", help="output directory (default: %(default)s)")
    parser.add_argument("--quick", action="store_true", help="2 scenes, 8 frames, no real clip (for tests)")
    args = parser.parse_args(argv)
    scenes = evaluation.scene_names()[:2] if args.quick else None
    rows = score(frames=8 if args.quick else 30, scenes=scenes, real=not args.quick)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "stabilization.json").write_text(json.dumps([asdict(r) for r in rows], indent=1) + "\n")
    (out / "stabilization.md").write_text(markdown(rows) + "\n")
    print(markdown(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
