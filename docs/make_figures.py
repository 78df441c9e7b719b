"""Make the docs' pictures, ``docs/_static/before_after.png`` and ``docs/_static/stabilize_sheet.png``:

    python docs/make_figures.py

``stabilize_sheet.png``, the README's: the embedded sample scene seen by a walking head (the
evaluation's gait: sway, bob and roll over 30 frames), written as a recording and stabilised with
``egocomp stabilize --mode lock``; the sheet shows five of its frames before and after.

``trajectory.png`` and ``estimates.png``: ``egocomp plot`` of the motion file of ``egocomp stabilize``
on the shared real clip (``$EGOCOMP_DATA/tum_fr1_rpy``). ``pair.png``: ``egocomp plot --pair`` of the
embedded sample and the sample moved by the head motion below.

``before_after.png``, the docs' front page's:
The embedded sample scene (Middlebury "Art", ``egocomp/data/art.npz``) is moved by a known head
motion, as a walking camera would see it: the depth nearest-neighbour (0 where the view is new)
and the image bilinearly. egocomp estimates the motion from the two depth frames alone and warps
the current image back. The figure shows the previous image, the current one, and the current one
compensated (top), the two depth frames egocomp reads, and what is left of the difference to the
previous image after compensation (bottom).
"""

from __future__ import annotations

import argparse
from importlib import resources
from pathlib import Path

import egocomp
import numpy as np

HERE = Path(__file__).resolve().parent
# A walking-like head motion: roll 6°, sway 12 px, bob −8 px.
MOTION = (6.0, 12.0, -8.0)


def load_sample() -> tuple[np.ndarray, np.ndarray]:
    """The embedded sample: disparity uint8 (H, W) and image uint8 (H, W, 3), BGR."""
    with resources.files("egocomp").joinpath("data/art.npz").open("rb") as f, np.load(f) as z:
        return z["disparity"], z["image"]


def before_after(out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    disparity, image = load_sample()
    h, w = disparity.shape
    truth = egocomp.Motion(*MOTION, shape=(h, w))
    # The scene moved by `truth`: the current frame is the previous one carried by it.
    curr_depth = egocomp.compensate(disparity, truth.inverse(), interpolation="nearest")
    curr_image = egocomp.compensate(image, truth.inverse())
    motion = egocomp.estimate_motion(disparity, curr_depth)
    if not motion.ok:
        raise RuntimeError(f"the sample pair was not estimated: {motion}")
    steady = egocomp.compensate(curr_image, motion)

    def diff(a: np.ndarray) -> np.ndarray:
        return np.abs(a.astype(np.float64) - image.astype(np.float64)).mean(axis=2)

    fig = Figure(figsize=(10.5, 5.6), layout="constrained")
    axes = fig.subplots(2, 3)
    titles = (
        "previous frame",
        f"current frame: moved by {MOTION[0]:g}°, ({MOTION[1]:g}, {MOTION[2]:g}) px",
        f"compensated: estimated {motion.rotation_deg:.2f}°, ({motion.tx:.2f}, {motion.ty:.2f}) px",
    )
    for ax, picture, title in zip(axes[0], (image, curr_image, steady), titles):
        ax.imshow(picture[..., ::-1])  # BGR, as OpenCV reads it
        ax.set_title(title, fontsize=9)
    seen = egocomp.compensate(np.ones((h, w)), truth.inverse().compose(motion)) > 0.999  # in view in both
    before, after = diff(curr_image)[seen].mean(), diff(steady)[seen].mean()
    axes[1][0].imshow(disparity, cmap="gray")
    axes[1][0].set_title("previous depth (disparity): the input", fontsize=9)
    axes[1][1].imshow(curr_depth, cmap="gray")
    axes[1][1].set_title("current depth: the input", fontsize=9)
    axes[1][2].imshow(np.where(seen, diff(steady), 0), cmap="magma", vmin=0, vmax=64)
    axes[1][2].set_title(f"|compensated − previous|: {before:.1f} → {after:.1f} gray levels", fontsize=9)
    for ax in axes.flat:
        ax.set_axis_off()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80, metadata={"Software": None})
    return out


def stabilize_sheet(out: Path) -> Path:
    import tempfile

    from egocomp import cli, io, plot
    from egocomp.lab.evaluation import gait_sequence

    disparity, image = load_sample()
    seq = gait_sequence(disparity, image, frames=30)
    with tempfile.TemporaryDirectory() as work:
        stack = Path(work) / "walk.npz"
        np.savez(stack, depth=np.stack(seq.depths), image=np.stack(seq.images))
        if cli.main(["stabilize", str(stack), "-o", f"{Path(work) / 'out'}/", "--mode", "lock", "-q"]) != 0:
            raise RuntimeError("the walk was not stabilised frame by frame")
        after = [io.read_image(p) for p in sorted((Path(work) / "out").iterdir())]
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = plot.contact_sheet(seq.images, after, n=5)
    fig.suptitle("a walking head's view of the sample scene, before and after egocomp stabilize --mode lock")
    fig.savefig(out, dpi=72, metadata={"Software": None})
    return out


def stream_figures(out: Path) -> list[Path]:
    import tempfile

    from egocomp import cli, plot
    from egocomp.data import data_dir

    with tempfile.TemporaryDirectory() as work:
        motions = Path(work) / "motions.csv"
        clip = data_dir() / "tum_fr1_rpy"
        if cli.main(["stabilize", str(clip), "--motions", str(motions), "-q"]) != 0:
            raise RuntimeError(f"{clip} was not stabilised frame by frame")
        rows = plot.read_motions(motions)
    out.mkdir(parents=True, exist_ok=True)
    plot.trajectory(rows, path=out / "trajectory.png")
    plot.estimates(rows, path=out / "estimates.png")
    disparity, _ = load_sample()
    moved = egocomp.compensate(
        disparity, egocomp.Motion(*MOTION, shape=disparity.shape).inverse(), interpolation="nearest"
    )
    plot.pair(disparity, moved, path=out / "pair.png")
    return [out / "trajectory.png", out / "estimates.png", out / "pair.png"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=str(HERE / "_static"), help="the folder to write them to")
    args = parser.parse_args()
    print(before_after(Path(args.out) / "before_after.png"))
    print(stabilize_sheet(Path(args.out) / "stabilize_sheet.png"))
    for path in stream_figures(Path(args.out)):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
