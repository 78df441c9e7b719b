"""Write ``docs/results/groundtruth.md``: the shared clip's methods scored against its ground-truth
poses, as ``egocomp evaluate --real`` scores them.

    python docs/results/make_groundtruth.py            # about 3 min
    python docs/results/make_groundtruth.py --reuse    # the page from the last run's output
    python docs/results/make_groundtruth.py --quick    # a smoke run, into docs/_build/results-quick

It runs the command as the user would and reads the ``groundtruth.json`` it writes, with the helpers
of ``make_results.py`` (which writes the other results pages), so the page records the command, the
machine and the date as they do.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from make_results import (
    ROOT,
    egocomp_command,
    f2,
    f3,
    label,
    load_run,
    provenance,
    run,
    save_run,
    table,
    write,
)

INTRINSICS = "517.3,516.5,318.6,255.3"  # freiburg1's, as the shared data's README gives them
REGENERATE = "python docs/results/make_groundtruth.py"


# The methods whose ITF the page sets beside the truth's.
ITF_METHODS = ("egocomp", "egocomp-image", "egocomp-6dof", "egocomp-6dof-image", "ecc", "odometry-rgbd")


def page(doc: dict, itf: list[dict], runs: list, *, quick: bool) -> list[str]:
    rows, references = doc["rows"], doc["references"]
    body = [
        [
            str(r["stride"]),
            "no compensation" if r["method"] == "none" else label(r["method"]),
            r["poses"],
            str(r["pairs"]),
            f3(r["mean"][0]),
            f2(r["mean"][1]),
            f2(r["mean"][2]),
            f3(r["median"][0]),
            f2(r["median"][1]),
            f2(r["median"][2]),
            f"{r['gross']:.1%}",
            f"{r['not_ok']:.1%}",
            "–" if r.get("rank") is None or r["rank"] != r["rank"] else f"{r['rank']:+.2f}",
        ]
        for r in rows
    ]
    truth = [
        [
            str(f["stride"]),
            str(f["pairs"]),
            f"{f2(f['residual_mean'])} / {f2(f['residual_max'])}",
            f"{f3(f['floor'][0])} / {f2(f['floor'][1])} / {f2(f['floor'][2])}",
            f"{f3(f['instants'][0])} / {f2(f['instants'][1])} / {f2(f['instants'][2])}",
        ]
        for f in references
    ]
    first = references[0]
    noise_mm = ", ".join(f"{v:.2f}" for v in first["noise_mm"])
    noise_deg = ", ".join(f"{v:.3f}" for v in first["noise_deg"])
    return [
        "# Ground truth on a real recording",
        "",
        *provenance(runs, regenerate=REGENERATE, quick=quick),
        "The shared hand-held Kinect clip (TUM RGB-D `freiburg1_rpy`, its first 120 frames, 640×480, colour and "
        "depth paired by timestamp within 20 ms) comes with the camera's poses from motion capture at 100 Hz "
        "(`groundtruth.txt`). On it, every method's in-plane motion is scored against the true one, at frame "
        "strides 1 and 3. `egocomp evaluate --real DIR --intrinsics FX,FY,CX,CY` does this for any recording "
        "whose folder has poses, and writes `groundtruth.md` and `groundtruth.json` beside `real.md`.",
        "",
        "## The method",
        "",
        "**Poses.** TUM RGB-D's `groundtruth.txt` (`timestamp tx ty tz qx qy qz qw`, camera to world) is "
        "interpolated at each frame's timestamp: the translation linearly, the rotation by slerp along the "
        "shorter arc (a quaternion and its negative are the same rotation, and the file flips between them). "
        "A timestamp outside the trajectory, or between two poses more than 50 ms apart, has no pose and its "
        "pairs are left out. A 7-Scenes folder has a `frame-XXXXXX.pose.txt` (a 4×4 matrix, camera to world) "
        "beside each `frame-XXXXXX.depth.png`, read as it is (give `--depth-scale 1000`: its depth is in "
        "millimetres).",
        "",
        "**The true in-plane motion of a pair.** A grid of the previous frame's depth pixels with a reading "
        "(every 8th row and column) is back-projected with the intrinsics, moved by the relative pose "
        "`curr⁻¹ · prev`, and projected into the current frame; the rigid 2-D transform (rotation about the "
        "image centre, then a translation, as egocomp's `Motion`) that fits where the points land by least "
        "squares is the truth. The projection of the RGB-D odometries' 6-DoF results onto the in-plane model "
        "is the same function.",
        "",
        "**Which instants.** Depth and colour are not taken at the same instant (they are paired within 20 ms), "
        "and the camera turns fast in this clip, so the image's motion differs from the depth's. The methods "
        "that read depth only are scored against the poses at the depth frames' timestamps, those that read the "
        "image (egocomp with the image, ECC, OpenCV's and Open3D's RGB-D odometry with the image) against the "
        "poses at the images', and then, on a second row, at the depth frames' for comparison; the table's "
        "`poses at` column says which. No compensation is scored at the depth instants: its error is the true "
        "motion itself.",
        "",
        "**The errors.** For each pair, the estimate minus the truth: rotation in degrees (wrapped into "
        "[−180°, 180°)), x and y in pixels. The table gives the mean and the median of their absolute values; a "
        "pair is gross if its rotation error is over 0.5° or its x or y error over 2 px. A pair a method did not "
        "estimate (`not ok`) counts as no motion, which is what compensating it does.",
        "",
        "**The 6-DoF odometry's ablation.** The last rows of each stride take one part of egocomp's 6-DoF "
        "odometry out at a time: the lifted in-plane start (`pose_lift=False`), the last pair's pose as a start "
        "(`refine_prior=False`), and, with the image, the geometric term (`pose_depth=False`: the photometric term "
        "alone). What a part contributes is its row's difference from the full odometry's.",
        "",
        "**Does the confidence rank the errors?** `confidence ρ` is Spearman's rank correlation, over the pairs a "
        "method estimated, between each estimate's `Motion.confidence` and its error: the largest of its absolute "
        "errors as a share of the gross thresholds (rotation / 0.5°, x and y / 2 px). It is negative when a higher "
        "confidence goes with a smaller error, and `–` for a method whose confidence is constant.",
        "",
        "**The fit's residual** is the root mean square distance, in pixels, between where the grid's points "
        "land and where the fitted in-plane motion puts them: the parallax and perspective that no in-plane "
        "motion explains. No in-plane method can do better than it on those pixels.",
        "",
        "**The floor** is the truth's own error: the noise of the poses, carried through the protocol. The "
        "noise of each pose sample is measured from the trajectory itself: for white noise of deviation σ, the "
        "second difference of three consecutive samples has deviation σ√6, and a smooth motion adds little to "
        "it at 100 Hz; σ is taken from the median absolute deviation of the second differences (of the "
        "positions, and of the rotation vectors of consecutive increments in the camera's axes), so the "
        "occasional fast swing does not count, and what the motion does add makes it an upper bound. Here it is "
        f"{noise_mm} mm along x, y, z and {noise_deg}° about the camera's x, y, z (the positions are "
        "written to 0.1 mm, which bounds what can be measured of theirs). Then every sample of the trajectory "
        "is given fresh Gaussian noise of those deviations, the pairs' truths are found again, and the floor is "
        "the mean absolute change over 16 such draws. The recorded truth is the true motion plus one such draw, "
        "so the floor is how far from the true motion it is on average: differences between methods below it "
        "cannot be told apart.",
        "",
        "## The methods against the truth",
        "",
        *table(
            [
                "stride",
                "method",
                "poses at",
                "pairs",
                "mean rot °",
                "mean x px",
                "mean y px",
                "median rot °",
                "median x px",
                "median y px",
                "gross",
                "not ok",
                "confidence ρ",
            ],
            body,
            ["--:", "---", "---", "--:", "--:", "--:", "--:", "--:", "--:", "--:", "--:", "--:", "--:"],
        ),
        "",
        *instants(rows),
        "## What the truth is worth",
        "",
        "The fit's residual, the floor, and how far apart the truths at the depth and at the image instants are "
        "(the mean absolute difference over the pairs).",
        "",
        *table(
            [
                "stride",
                "pairs",
                "fit residual px (mean / max)",
                "floor rot ° / x px / y px",
                "depth vs image instants rot ° / x px / y px",
            ],
            truth,
            ["--:", "--:", "--:", "--:", "--:"],
        ),
        "",
        "## The truth by ITF",
        "",
        "Each pair's gray image compensated by its true in-plane motion, and scored as `egocomp evaluate --real` "
        "scores a method's (the ITF gain: the mean of each pair's PSNR after compensation, over the area both "
        "frames show, minus its PSNR before), beside some methods' gains from the same run. The in-plane "
        "motion nearest the true pose, the projection the 6-DoF odometries are scored by, is not the warp that "
        "best aligns the images: a method that aligns the images themselves beats it by ITF, so ITF and the "
        "errors above rank methods differently.",
        "",
        *table(["stride", "what compensates", "ITF gain dB"], itf_rows(references, itf), ["--:", "---", "--:"]),
    ]


def itf_rows(references: list[dict], itf: list[dict]) -> list[list[str]]:
    """Each stride's truth's ITF gain at both instants, then :data:`ITF_METHODS`' from the run."""
    gains = {(r["stride"], r["method"]): r["gain"] for r in itf}
    out = []
    for f in references:
        stride = f["stride"]
        out += [
            [str(stride), f"the true motion, poses at the {at} instants", f"{gain:+.2f}"]
            for at, gain in zip(("depth frames'", "images'"), f["itf_gain"])
        ]
        out += [[str(stride), label(m), f"{gains[stride, m]:+.2f}"] for m in ITF_METHODS if (stride, m) in gains]
    return out


def instants(rows: list[dict]) -> list[str]:
    """Sentences comparing each image method's x error at its own instants and at the depth frames'."""
    at = {(r["method"], r["stride"], r["poses"]): r for r in rows}
    lines = []
    for stride in sorted({r["stride"] for r in rows}):
        both = [
            (m, at[m, s, "image"]["mean"][1], at[m, s, "depth"]["mean"][1])
            for m, s, poses in at
            if s == stride and poses == "image" and (m, s, "depth") in at
        ]
        if not both:
            continue
        closer = sum(depth < image for _, image, depth in both)
        cells = "; ".join(
            f"{label(m)} {image:.2f} px at the image instants, {depth:.2f} at the depth" for m, image, depth in both
        )
        lines += [
            f"At stride {stride}, {closer} of the {len(both)} image methods are closer in x to the truth at the "
            f"depth frames' instants than to the truth at their own (the mean x error: {cells}).",
            "",
        ]
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=ROOT / "out" / "results", help="where the command's output goes")
    parser.add_argument("--reuse", action="store_true", help="write the page from the output already in --work")
    parser.add_argument("--quick", action="store_true", help="12 frames, into docs/_build/results-quick")
    args = parser.parse_args(argv)
    from egocomp.data import data_dir

    out = ROOT / "docs" / "_build" / "results-quick" if args.quick else ROOT / "docs" / "results"
    dest = args.work / "groundtruth"
    if args.reuse:
        runs = load_run(args.work / "groundtruth-run.json")
    else:
        from egocomp.lab import real

        flags = ["--quick"] if args.quick else []
        # Every method the command runs by default, and the 6-DoF odometry's ablation.
        methods = [*real.DEFAULT_METHODS, *(m for m in real.SIX_DOF if m not in real.ABLATION), *real.ODOMETRY]
        methods += real.ABLATION
        common = ["--strides", "1,3", "--intrinsics", INTRINSICS, "--methods", ",".join(methods), *flags]
        shown = " ".join(["egocomp evaluate --real ../shared/data/tum_fr1_rpy", *common])
        argv_ = [*egocomp_command(), "evaluate", "--real", str(data_dir() / "tum_fr1_rpy"), *common]
        runs = [run([*argv_, "--out", str(dest)], shown, args.work / "groundtruth.log")]
        save_run(args.work / "groundtruth-run.json", runs)
    doc = json.loads((dest / "groundtruth.json").read_text(encoding="utf-8"))
    itf = json.loads((dest / "real.json").read_text(encoding="utf-8"))
    write(out / "groundtruth.md", page(doc, itf, runs, quick=args.quick))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
