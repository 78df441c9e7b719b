"""The ``egocomp`` command line: the product's subcommands, and those its plug-ins register.

``egocomp stabilize`` stabilises a recording (a folder of depth frames, TUM RGB-D, a NumPy stack, a
ROS or RealSense bag) into a video and a motion file, and ``egocomp batch`` many of them; ``egocomp
plot`` draws a motion file's trajectory or one frame pair's analysis; ``egocomp quality`` scores a
stabilised video; ``egocomp recognize-train`` and ``egocomp recognize-demo`` are the paper's object
recognition; ``egocomp demo`` runs the estimator on the embedded sample scene. The lab
(:mod:`egocomp.lab`) adds ``egocomp evaluate`` and ``egocomp bench``: this module names it in
:data:`PLUGINS` and imports it only to build the parser, so that the product depends on no lab code.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import trajectory
from .camera import PRESETS, Intrinsics
from .compensation import MODELS, compensate
from .config import EstimatorConfig
from .data import load_sample
from .estimator import estimate_motion
from .motion import Motion

if TYPE_CHECKING:
    _SubParsers = argparse._SubParsersAction[argparse.ArgumentParser]
else:
    _SubParsers = argparse._SubParsersAction

DESCRIPTION = """\
Estimate a camera's ego-motion from its depth frames and stabilise its video.

egocomp stabilize reads a folder of depth frames, a TUM RGB-D folder, a NumPy stack
or a ROS / RealSense bag. The lab's commands (evaluate, bench) need the eval extra,
pip install 'egocomp[eval]', and the shared data (--data DIR or $EGOCOMP_DATA)."""

# Modules outside the product that add subcommands, each with add_parsers(subparsers): named here,
# not imported by the product's code, so that the lab plugs into the command line and a build
# without it still runs every other command.
PLUGINS = ("egocomp.lab",)

# How a subcommand's epilog opens its example, which the top-level help lists.
EXAMPLE = "example: "
EXAMPLES = {
    "stabilize": "egocomp stabilize recording/ -o stabilized.mp4 --motions motions.csv",
    "batch": "egocomp batch 'recordings/*.bag' -o out --workers 2",
    "plot": "egocomp plot motions.csv -o plots",
    "quality": "egocomp quality stabilized.mp4 --input recording/ --json quality.json",
    "recognize-train": "egocomp recognize-train --caltech caltech101 --class cup -o detector.npz",
    "recognize-demo": "egocomp recognize-demo --frames 30 --figure boxes.png",
    "demo": "egocomp demo --paper",
}


class Commands(_SubParsers):
    """The subcommands: ``egocomp --help`` lists each on one line, and a command's own ``--help``
    opens with its description, which is its listing's text unless it gives a longer one."""

    def add_parser(self, name: str, **kwargs: Any) -> argparse.ArgumentParser:
        kwargs.setdefault("description", kwargs.get("help"))
        return super().add_parser(name, **kwargs)

    def shorten(self, name: str, listing: str) -> None:
        """List ``name`` as ``listing`` in ``egocomp --help``; its own ``--help`` keeps its description."""
        for action in self._choices_actions:
            if action.dest == name:
                action.help = listing


# Walking-like head motions (rotation °, tx px, ty px) the demo applies to the sample scene.
DEMO_MOTIONS = ((3.0, 6.0, -4.0), (-6.5, -9.0, 7.5), (8.0, 12.0, 10.0), (-2.0, -14.0, -12.0))


def demo(config: EstimatorConfig) -> int:
    disparity, image = load_sample()
    h, w = disparity.shape
    print(f"egocomp demo: Middlebury 'Art' disparity, {w}x{h} (Scharstein & Pal, CVPR 2007)")
    print(
        f"{'true rot°':>10} {'tx':>7} {'ty':>7} | {'estimated rot°':>14} {'tx':>7} {'ty':>7} | "
        f"{'|err| rot°':>10} {'tx':>6} {'ty':>6} | image |diff| before → after"
    )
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
        print(
            f"{rot:10.2f} {tx:7.2f} {ty:7.2f} | {est.rotation_deg:14.2f} {est.tx:7.2f} {est.ty:7.2f} | "
            f"{err[0]:10.2f} {err[1]:6.2f} {err[2]:6.2f} | {before:5.1f} → {after:4.1f} gray levels{flag}"
        )
    mean = np.mean(errors, axis=0)
    print(
        f"mean |error|: rotation {mean[0]:.2f}°, x {mean[1]:.2f} px, y {mean[2]:.2f} px "
        "(paper, Table 1: 0.45°, 1.18 px, 0.79 px)"
    )
    return 0


def parse_list(text: str) -> list[str]:
    """The values of a comma-separated option, empty ones left out."""
    return [v for v in text.split(",") if v]


def fail(message: str) -> int:
    """One line on stderr, no traceback, and the usage-error status."""
    print(message, file=sys.stderr)
    return 2


def parse_intrinsics(text: str | None, flag: str) -> Intrinsics | None:
    """``FX,FY,CX,CY`` in pixels, or a name of :data:`egocomp.camera.PRESETS`."""
    if text is None:
        return None
    if text.lower() in PRESETS:
        return PRESETS[text.lower()]
    try:
        fx, fy, cx, cy = (float(v) for v in parse_list(text))
    except ValueError:
        raise ValueError(f"{flag} is FX,FY,CX,CY in pixels or one of {', '.join(PRESETS)}, got {text!r}") from None
    try:
        return Intrinsics(fx, fy, cx, cy)
    except ValueError as exc:
        raise ValueError(f"{flag}: {exc}") from None


STABILIZE_MODES = ("path", "live", "smooth", "lock")
PATH_CROP = trajectory.L1Path().crop
LIVE_CROP = 0.8


def _mode(args: argparse.Namespace) -> trajectory.Mode:
    """The trajectory mode ``--mode`` and its options name (``ValueError`` naming a misplaced or bad one)."""
    crop: float | str | None = None
    if args.crop is not None:
        if args.crop == "auto" and args.mode == "path":
            crop = "auto"
        else:
            try:
                crop = float(args.crop)
            except ValueError:
                raise ValueError(f"--crop is a share in [0.5, 1] or auto, got {args.crop!r}") from None
        if args.mode == "lock" or (args.mode == "smooth" and not args.causal):
            raise ValueError(f"--crop applies to --mode path, live and smooth --causal, not --mode {args.mode}")
    if args.causal and args.mode != "smooth":
        raise ValueError(f"--causal applies to --mode smooth, not --mode {args.mode}")
    if args.reanchor is not None and args.mode != "lock":
        raise ValueError(f"--reanchor applies to --mode lock, not --mode {args.mode}")
    if args.mode == "path":
        return trajectory.L1Path() if crop is None else trajectory.L1Path(crop=crop)
    if args.mode == "live":
        return trajectory.live(crop=LIVE_CROP if crop is None else float(crop), latency=args.latency)
    if args.mode == "smooth":
        if args.causal:
            return trajectory.Causal(args.smoothing_radius, crop=None if crop is None else float(crop))
        return trajectory.Centred(args.smoothing_radius)
    return trajectory.Lock(reanchor=args.reanchor)


def _run_options(args: argparse.Namespace) -> dict[str, Any]:
    """The options of :func:`egocomp.pipeline.stabilize` that ``stabilize`` and ``batch`` share."""
    config = None
    if args.paper or args.depth_kind:
        base = EstimatorConfig.paper() if args.paper else EstimatorConfig()
        config = dataclasses.replace(base, depth_kind=args.depth_kind or "auto")
    return dict(
        mode=_mode(args),
        border_type=args.border,
        border_size=args.border_size,
        crop_n_zoom=args.crop_n_zoom,
        config=config,
        depth_intrinsics=parse_intrinsics(args.depth_intrinsics, "--depth-intrinsics"),
        image_intrinsics=parse_intrinsics(args.image_intrinsics, "--image-intrinsics"),
        intrinsics=parse_intrinsics(args.intrinsics, "--intrinsics"),
        model=args.model,
        fps=args.fps,
    )


def stabilize(args: argparse.Namespace) -> int:
    """``egocomp stabilize``: the exit status is 0 when every frame was estimated, 1 when some were
    not, 2 for bad arguments or an input that cannot be read."""
    from . import extras, io, pipeline

    try:
        extras.require("stabilize")
        if args.list_topics:
            from .io import bags

            for topic in bags.list_topics(args.input):
                print(topic)
            return 0
        recording = io.open_recording(
            args.input,
            images=args.images,
            format=args.format,
            depth_topic=args.depth_topic,
            image_topic=args.image_topic,
            depth_kind=args.depth_kind,
            depth_scale=args.depth_scale,
        )
        if not (args.output or args.motions or args.jsonl or args.transforms):
            raise ValueError("nothing to write: give -o OUTPUT, --motions, --jsonl or --transforms")
        tables = [p for p in (args.motions, args.jsonl) if p]
        summary = pipeline.stabilize(
            recording,
            args.output,
            motions=tables,
            transforms=args.transforms,
            progress=not args.quiet,
            # The output's scores are the summary's: quiet, with no --summary, nothing reads them.
            score=not args.quiet or bool(args.summary),
            **_run_options(args),
        )
    except (OSError, ValueError, TypeError, extras.MissingExtra) as exc:
        return fail(f"egocomp stabilize: {exc}")
    if args.summary:
        Path(args.summary).write_text(summary.to_json() + "\n")
    for line in pipeline.not_read(summary):
        print(f"egocomp stabilize: {line}", file=sys.stderr)
    if not args.quiet:
        print(pipeline.report(summary))
    return summary.exit_code


def batch(args: argparse.Namespace) -> int:
    """``egocomp batch``: 0 when every recording was stabilised with every frame estimated (or was
    up to date), 1 when some failed or had frames not estimated, 2 for bad arguments."""
    from . import batch as batches
    from . import extras

    try:
        extras.require("batch")
        opening = {k: getattr(args, k) for k in batches.OPENING if getattr(args, k) is not None}
        rows = batches.run(
            args.recordings,
            args.out,
            scheduler=args.scheduler,
            workers=args.workers,
            video=args.video,
            force=args.force,
            progress=not args.quiet,
            **opening,
            **_run_options(args),
        )
    except (OSError, ValueError, TypeError, extras.MissingExtra) as exc:
        return fail(f"egocomp batch: {exc}")
    for row in rows:
        if row["status"] == "failed":
            print(f"egocomp batch: {row['recording']} failed: {row['message']}", file=sys.stderr)
    if not args.quiet:
        print(batches.report(rows, args.out))
    return 0 if all(r["status"] != "failed" and not r["not_estimated"] for r in rows) else 1


def recognize_train(args: argparse.Namespace) -> int:
    """``egocomp recognize-train``: an HMAX detector trained on a Caltech101 category (or the
    built-in set cut from the sample scene), saved as ``.npz``."""
    from . import extras

    try:
        extras.require("recognize")
        from .recognition import Detector, training
        from .recognition.demo import TARGET

        if args.caltech:
            if not args.category:
                raise ValueError("--caltech needs --class NAME, the category's folder")
            data = training.load_caltech(
                args.caltech, args.category, positives=args.positives, negatives=args.negatives
            )
        else:
            data = training.scene_set(load_sample()[1], TARGET, positives=args.positives, negatives=args.negatives)
        start = time.perf_counter()
        detector = Detector.train(data.positives, data.negatives, prototypes=args.prototypes)
        scores = detector.score([*data.positives, *data.negatives])
        detector.save(args.out)
    except (OSError, ValueError, TypeError, extras.MissingExtra) as exc:
        return fail(f"egocomp recognize-train: {exc}")
    truth = np.array([1] * len(data.positives) + [0] * len(data.negatives))
    accuracy = float(np.mean((scores > 0) == truth))
    print(
        f"trained on {len(data.positives)} positives and {len(data.negatives)} negatives with "
        f"{args.prototypes} prototypes in {time.perf_counter() - start:.1f} s; training accuracy {accuracy:.1%}; "
        f"wrote {args.out}"
    )
    return 0


def recognize_demo(args: argparse.Namespace) -> int:
    """``egocomp recognize-demo``: the target localised in a walk of the sample, raw and compensated."""
    import json

    from . import extras

    try:
        extras.require("recognize")
        from .recognition import demo

        result = demo.run(frames=args.frames)
    except (OSError, ValueError, extras.MissingExtra) as exc:
        return fail(f"egocomp recognize-demo: {exc}")
    print(f"the sample's paint cup in {result.frames} frames of a walk, localised by HMAX (three strongest boxes)")
    print(f"{'':28} {'raw':>10} {'compensated':>12}")
    rows = (
        ("jitter of the top box, px", result.jitter_px, "{:.1f}"),
        ("hit rate (reference frame)", result.hit_rate, "{:.0%}"),
        ("hit rate (own frame)", result.hit_rate_own_frame, "{:.0%}"),
    )
    for name, values, form in rows:
        print(f"{name:28} {form.format(values['raw']):>10} {form.format(values['compensated']):>12}")
    ms = result.ms_per_frame
    print(f"ms a frame: recognition {ms['recognition']:.1f}, compensation {ms['compensation']:.1f}")
    if args.json:
        Path(args.json).write_text(json.dumps(result.as_json(), indent=1) + "\n")
    if args.figure:
        print(f"wrote {demo.figure(result, args.figure)}")
    return 0


def _stabilize_arguments(p: argparse.ArgumentParser) -> None:
    """The options ``stabilize`` and ``batch`` share: how to read, smooth and warp a recording."""
    from .pipeline import BORDERS

    p.add_argument("--format", choices=("folder", "tum", "stack", "bag"), help="the input's format (default: detected)")
    p.add_argument("--depth-topic", help="a bag's depth topic (default: the one named depth)")
    p.add_argument("--image-topic", help="a bag's image topic (default: the other image topic, if one)")
    p.add_argument(
        "--depth-kind", choices=("range", "disparity"), help="how depth reads (default: the format's; uint8 disparity)"
    )
    p.add_argument(
        "--depth-scale", type=float, help="depth units a metre (default: the format's: TUM 5000, 16-bit raw 1000)"
    )
    p.add_argument(
        "--mode",
        choices=STABILIZE_MODES,
        default="path",
        help="path: the L1-optimal camera path, inside a crop window (no border); live: the same as a "
        "receding horizon, --latency frames behind; smooth: a Gaussian of --smoothing-radius (borders "
        "show), or with --causal an exponential average; lock: onto the first frame (default: %(default)s)",
    )
    p.add_argument(
        "--crop",
        help="path, live and smooth --causal: the share of each side the output keeps, in [0.5, 1], or "
        f"auto (path only: the largest that fits a smooth path) (default: {PATH_CROP} for path, {LIVE_CROP} for live)",
    )
    p.add_argument(
        "--latency", type=int, default=15, help="live: frames each output frame trails its input (default: %(default)s)"
    )
    p.add_argument(
        "--smoothing-radius",
        "--window",
        type=int,
        default=25,
        help="smooth mode: frames on each side of the centred Gaussian, or the causal average's time "
        "constant (default: %(default)s)",
    )
    p.add_argument("--causal", action="store_true", help="smooth mode: as a live stabiliser, from past frames only")
    p.add_argument(
        "--reanchor",
        type=float,
        help="lock: lock onto the current frame again once the reference leaves more than this share of the "
        "view uncovered (in (0, 1])",
    )
    p.add_argument(
        "--border",
        choices=BORDERS,
        default="black",
        help="what fills the uncovered border, or crop: zoom until no frame shows one (default: %(default)s)",
    )
    p.add_argument(
        "--border-size",
        type=int,
        default=0,
        help="pixels added on each side of the output, or with --crop-n-zoom cropped (default: %(default)s)",
    )
    p.add_argument("--crop-n-zoom", action="store_true", help="crop --border-size pixels a side and zoom back")
    p.add_argument("--fps", type=float, help="the video's frame rate (default: from the timestamps, else 30)")
    p.add_argument(
        "--depth-intrinsics", metavar="FX,FY,CX,CY", help="for images from another camera: the depth camera's"
    )
    p.add_argument(
        "--image-intrinsics", metavar="FX,FY,CX,CY", help="for images from another camera: the image camera's"
    )
    p.add_argument(
        "--intrinsics",
        metavar="FX,FY,CX,CY",
        help=f"the depth camera's intrinsics in pixels, or {', '.join(PRESETS)}: the estimate is then the 6-DoF "
        "one (default: none; --model rotation takes the recording's own where it has them)",
    )
    p.add_argument(
        "--model",
        choices=MODELS,
        default="in-plane",
        help="what is smoothed and undone: the in-plane motion, or the camera's 3-D rotation rendered by its "
        "homography, as a gimbal would (needs intrinsics) (default: %(default)s)",
    )
    p.add_argument("--paper", action="store_true", help="use EstimatorConfig.paper() (the paper as written)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar and no summary")


def parser() -> argparse.ArgumentParser:
    """The ``egocomp`` parser: the product's subcommands, then those of :data:`PLUGINS`. Each
    subcommand's ``run`` default runs it on the parsed arguments and returns the exit status.

    Returns
    -------
    argparse.ArgumentParser
    """
    from . import __version__, plot, quality

    root = argparse.ArgumentParser(
        prog="egocomp", description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    root.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = root.add_subparsers(title="commands", dest="command", required=True, action=Commands)
    assert isinstance(sub, Commands)
    st = sub.add_parser(
        "stabilize",
        help="stabilise a recording into a video and a motion file",
        description="Stabilise a recording from its depth frames: a video or a folder of frames, and the "
        "per-frame motion file. Exit status: 0 every frame estimated, "
        "1 some frames not estimated (their rows say why), 2 bad arguments or an unreadable input.",
    )
    st.add_argument(
        "input",
        metavar="INPUT",
        help="a folder of depth frames (16/8-bit PNG, .npy), a TUM RGB-D folder, a .npy/.npz stack, "
        "or a ROS 1/ROS 2/RealSense bag (.bag, .mcap, .db3, or a ROS 2 bag folder)",
    )
    st.add_argument("-o", "--output", help="the stabilised video (.mp4, .mkv, .mov) or a folder of PNG frames")
    st.add_argument("--images", metavar="DIR_OR_VIDEO", help="with a folder of depth frames: its images or video")
    st.add_argument("--list-topics", action="store_true", help="list a bag's topics and exit")
    st.add_argument("--motions", help="the per-frame motion CSV")
    st.add_argument("--jsonl", help="the per-frame motions as JSON lines")
    st.add_argument(
        "--transforms",
        help="a vid.stab transforms file: ffmpeg -i IN -vf vidstabtransform=input=FILE:smoothing=0:optzoom=0 OUT",
    )
    st.add_argument(
        "--summary",
        metavar="FILE.json",
        help="the run's summary as JSON (a --quiet run without one does not score its output: nothing reads it)",
    )
    _stabilize_arguments(st)
    st.set_defaults(run=stabilize)
    ba = sub.add_parser(
        "batch",
        help="stabilise many recordings on a Dask cluster",
        description="Stabilise many recordings on a Dask cluster: a LocalCluster of this machine by default. "
        "Each recording's outputs go to OUT/<name>/ (motions.csv, summary.json, stabilized.mp4 with --video), "
        "the run's summary to OUT/summary.csv and OUT/summary.parquet. A re-run skips the recordings that are "
        "up to date. Exit status: 0 all done, 1 some failed or had frames not estimated, 2 bad arguments.",
    )
    ba.add_argument(
        "recordings",
        nargs="+",
        metavar="MANIFEST_OR_GLOB",
        help="recordings: paths, glob patterns (quoted), or a manifest (.txt, one a line; .csv with "
        "recording and images columns)",
    )
    ba.add_argument("-o", "--out", required=True, help="the output folder")
    ba.add_argument("--scheduler", metavar="ADDRESS", help="an existing cluster's scheduler, e.g. tcp://host:8786")
    ba.add_argument("--workers", type=int, help="the LocalCluster's worker processes (default: one a core)")
    ba.add_argument("--video", action="store_true", help="write each recording's stabilised video too")
    ba.add_argument("--force", action="store_true", help="redo recordings that are up to date")
    _stabilize_arguments(ba)
    ba.set_defaults(run=batch)
    plotting = plot.add_parser(sub)
    sub.shorten("plot", "figures of a motion file or of one depth frame pair")
    plotting.set_defaults(run=plot.main)
    scoring = quality.add_parser(sub)
    sub.shorten("quality", "score a stabilised video")
    scoring.set_defaults(run=quality.run)
    rt = sub.add_parser(
        "recognize-train",
        help="train an HMAX object detector",
        description="Train an HMAX detector on a Caltech101 category, or on the built-in set cut from the "
        "sample scene, and save it as .npz.",
    )
    rt.add_argument("--caltech", metavar="DIR", help="a Caltech101 folder (holding 101_ObjectCategories/)")
    rt.add_argument("--class", dest="category", metavar="NAME", help="with --caltech: the category's folder")
    rt.add_argument("--positives", type=int, default=50, help="positive images (default: %(default)s, as the paper)")
    rt.add_argument("--negatives", type=int, default=50, help="background images (default: %(default)s)")
    rt.add_argument("--prototypes", type=int, default=120, help="S2 prototypes (default: %(default)s)")
    rt.add_argument("-o", "--out", default="detector.npz", help="the detector file (default: %(default)s)")
    rt.set_defaults(run=recognize_train)
    rd = sub.add_parser(
        "recognize-demo",
        help="HMAX localisation in a walk, raw and compensated",
        description="The paper's section 3.4: an object localised by HMAX in a walk of the sample scene, "
        "without and with compensation.",
    )
    rd.add_argument("--frames", type=int, default=30, help="frames of the walk (default: %(default)s)")
    rd.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    rd.add_argument(
        "--figure", metavar="PNG", help="draw the three strongest boxes on a few frames, raw and compensated"
    )
    rd.set_defaults(run=recognize_demo)
    d = sub.add_parser(
        "demo",
        help="estimate known motions of the embedded sample scene",
        description="Estimate known walking-like motions of the embedded Middlebury 'Art' scene and compare "
        "the estimates with the truth and with the paper's Table 1.",
    )
    d.add_argument("--paper", action="store_true", help="use EstimatorConfig.paper() (the paper as written)")
    d.set_defaults(run=lambda args: demo(EstimatorConfig.paper() if args.paper else EstimatorConfig()))
    for name in PLUGINS:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        module.add_parsers(sub)
    for name, example in EXAMPLES.items():
        sub.choices[name].epilog = EXAMPLE + example
    root.epilog = "examples (egocomp COMMAND --help for a command's options):\n" + "\n".join(
        f"  {command.epilog.removeprefix(EXAMPLE)}"
        for command in sub.choices.values()
        if command.epilog and command.epilog.startswith(EXAMPLE)
    )
    return root


def main(argv: list[str] | None = None) -> int:
    """Run ``egocomp`` on ``argv`` (default: the process's arguments) and return its exit status."""
    args = parser().parse_args(argv)
    return int(args.run(args))


if __name__ == "__main__":
    sys.exit(main())
