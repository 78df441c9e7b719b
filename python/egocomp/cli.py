"""The ``egocomp`` command line: ``egocomp demo`` runs the estimator on the embedded sample scene."""

from __future__ import annotations

import argparse
import sys
from importlib import resources

import numpy as np

from .compensation import compensate
from .config import EstimatorConfig
from .motion import Motion, estimate_motion

# Walking-like head motions (rotation °, tx px, ty px) the demo applies to the sample scene.
DEMO_MOTIONS = ((3.0, 6.0, -4.0), (-6.5, -9.0, 7.5), (8.0, 12.0, 10.0), (-2.0, -14.0, -12.0))


def load_sample() -> tuple[np.ndarray, np.ndarray]:
    """The embedded Middlebury "Art" scene: (disparity uint8 (H, W), image uint8 (H, W, 3)).
    See ``egocomp/data/ATTRIBUTION.md``."""
    with resources.files("egocomp").joinpath("data/art.npz").open("rb") as f, np.load(f) as z:
        return z["disparity"], z["image"]


def demo(config: EstimatorConfig) -> int:
    disparity, image = load_sample()
    h, w = disparity.shape
    print(f"egocomp demo: Middlebury 'Art' disparity, {w}x{h} (Scharstein & Pal, CVPR 2007)")
    print(f"{'true rot°':>10} {'tx':>7} {'ty':>7} | {'estimated rot°':>14} {'tx':>7} {'ty':>7} | "
          f"{'|err| rot°':>10} {'tx':>6} {'ty':>6} | image |diff| before → after")
    errors = []
    for rot, tx, ty in DEMO_MOTIONS:
        truth = Motion(rot, tx, ty, shape=(h, w))
        # The camera moved: the current frame is the previous one carried by `truth`. Depth is
        # warped nearest-neighbour (0 = unknown where the view is new), the image bilinearly.
        curr_depth = compensate(disparity, truth.inverse(), interpolation="nearest")
        curr_image = compensate(image, truth.inverse())
        est = estimate_motion(disparity, curr_depth, config=config)
        back = compensate(curr_image, est)
        seen = compensate(np.ones((h, w)), truth.inverse().compose(est)) > 0.999
        before = float(np.abs(curr_image.astype(float) - image.astype(float))[seen].mean())
        after = float(np.abs(back.astype(float) - image.astype(float))[seen].mean())
        err = (abs(est.rotation_deg - rot), abs(est.tx - tx), abs(est.ty - ty))
        errors.append(err)
        flag = "" if est.ok else f"  (not estimated: {est.reason})"
        print(f"{rot:10.2f} {tx:7.2f} {ty:7.2f} | {est.rotation_deg:14.2f} {est.tx:7.2f} {est.ty:7.2f} | "
              f"{err[0]:10.2f} {err[1]:6.2f} {err[2]:6.2f} | {before:5.1f} → {after:4.1f} gray levels{flag}")
    mean = np.mean(errors, axis=0)
    print(f"mean |error|: rotation {mean[0]:.2f}°, x {mean[1]:.2f} px, y {mean[2]:.2f} px "
          "(paper, Table 1: 0.45°, 1.18 px, 0.79 px)")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="egocomp", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    d = sub.add_parser("demo", help="estimate known motions of the embedded sample scene")
    d.add_argument("--paper", action="store_true", help="use EstimatorConfig.paper() (the paper as written)")
    args = parser.parse_args(argv)
    if args.command == "demo":
        return demo(EstimatorConfig.paper() if args.paper else EstimatorConfig())
    return 2


if __name__ == "__main__":
    sys.exit(main())
