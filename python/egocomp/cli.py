"""The ``egocomp`` command line: ``egocomp stabilize`` stabilises a recording (a folder of depth
frames, TUM RGB-D, a NumPy stack, a ROS or RealSense bag) into a video and a motion file;
``egocomp plot`` draws its trajectory and one frame pair's analysis; ``egocomp demo`` runs the
estimator on the embedded sample scene; ``egocomp evaluate`` runs the paper's section 3 evaluation
(Table 1, Figs. 5 and 8) on the shared Middlebury scenes; ``egocomp bench`` measures the processing
time per frame (Table 2). The last two are the lab's (:mod:`egocomp.lab`), need the ``eval`` extra
and read the shared data (``--data DIR`` or ``$EGOCOMP_DATA``)."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import trajectory
from .camera import Intrinsics
from .compensation import compensate
from .config import EstimatorConfig
from .data import DATA_ENV, load_sample
from .estimator import estimate_motion
from .motion import Motion

if TYPE_CHECKING:
    from .lab import benchmark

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


def _list(text: str) -> list[str]:
    return [v for v in text.split(",") if v]


def _fail(message: str) -> int:
    """One line on stderr, no traceback, and the usage-error status."""
    print(message, file=sys.stderr)
    return 2


def evaluate_real(args: argparse.Namespace) -> int:
    """``egocomp evaluate --real DIR``: ITF of every method on a real recording, written as
    real.{md,json}, and with poses and intrinsics the errors against them, groundtruth.{md,json}. A
    method whose library is missing fails the command, naming the extra."""
    from .lab import MissingExtra, groundtruth, real

    try:
        strides = [int(v) for v in _list(args.strides)]
        camera = None
        if args.intrinsics:
            given = _intrinsics(args.intrinsics, "--intrinsics")
            assert given is not None  # the flag was given
            camera = real.Camera(given.fx, given.fy, given.cx, given.cy, args.depth_scale)
        default = real.DEFAULT_METHODS + ((*real.SIX_DOF, *real.ODOMETRY) if camera else ())
        methods = real.resolve(_list(args.methods)) if args.methods else default
        recording = real.load_recording(args.real, frames=12 if args.quick else None)
        start = time.perf_counter()
        report = real.evaluate(recording, methods, strides, camera)
    except (FileNotFoundError, ValueError, MissingExtra) as exc:
        return _fail(f"egocomp evaluate: {exc}")
    paths = real.write(report.itf, args.out, report=report)
    print(real.markdown(report.itf))
    if report.truth:
        print(groundtruth.markdown(report.truth, report.references))
    print(
        f"{recording.name}: {len(recording.depth)} frames, strides {','.join(map(str, strides))}, "
        f"{len(methods)} methods in {time.perf_counter() - start:.0f} s; wrote "
        + ", ".join(str(p) for p in paths.values())
    )
    return 0


def evaluate(args: argparse.Namespace) -> int:
    """``egocomp evaluate``: run, write table1.{md,csv,json} and the figures, print the overall tables."""
    if args.real:
        return evaluate_real(args)
    from .lab import evaluation
    from .lab import methods as registry

    try:
        all_scenes = evaluation.scene_names(data_dir=args.data)
        methods = registry.resolve(_list(args.methods), per_pair=True) if args.methods else registry.EVALUATION
        sizes = [evaluation.parse_size(v) for v in _list(args.size)]
    except (FileNotFoundError, ValueError) as exc:
        return _fail(f"egocomp evaluate: {exc}")
    scenes = _list(args.scenes) if args.scenes else all_scenes
    scenes = scenes[:2] if args.quick else scenes
    frames = 8 if args.quick else args.frames
    if args.no_reference:
        methods = tuple(m for m in methods if m != "egocomp-reference")
    if args.reference_scenes == "all":
        reference_scenes = scenes
    elif args.reference_scenes:
        reference_scenes = _list(args.reference_scenes)
    else:
        reference_scenes = scenes[:1]  # the NumPy reference takes 1–3 s a pair at native size
    start = time.perf_counter()
    results = evaluation.evaluate(
        scenes=scenes,
        methods=methods,
        sizes=sizes,
        kinds=_list(args.kinds),
        frames=frames,
        reference_scenes=reference_scenes,
        workers=args.workers,
        progress=not args.no_progress,
        data_dir=args.data,
    )
    seconds = time.perf_counter() - start
    out = Path(args.out)
    paths = list(evaluation.write_results(results, out).values())
    disparity, _ = evaluation.load_scene(scenes[0], data_dir=args.data)
    paths.append(evaluation.plot_fig5(disparity, out / f"fig5_{scenes[0]}.png"))
    for size in dict.fromkeys(s.size for s in results.sequences):
        paths.append(evaluation.plot_fig8(results, out, scenes[0], size=size, kind=results.sequences[0].kind))
    print(evaluation.markdown_tables(results, per_scene=False))
    print(
        f"{len(scenes)} scenes, {frames} frames, {len(results.methods)} methods in {seconds:.0f} s; wrote "
        + ", ".join(str(p) for p in paths)
    )
    return 0


def bench_settings(args: argparse.Namespace) -> benchmark.Settings:
    """``egocomp bench``'s arguments as :class:`egocomp.lab.benchmark.Settings` (``ValueError`` naming a
    bad one, ``FileNotFoundError`` without the shared data); ``--quick`` starts from ``Settings.quick()``
    instead of ``Settings()``."""
    from .lab import benchmark, evaluation

    given: dict[str, Any] = {"scene": args.scene, "threads": tuple(_list(args.threads))}
    if args.size is not None:
        given["sizes"] = tuple(evaluation.parse_size(v) for v in _list(args.size))
    if args.frames is not None:
        try:
            given["frames"] = tuple(int(v) for v in _list(args.frames))
        except ValueError:
            raise ValueError(f"--frames is comma-separated integers, got {args.frames!r}") from None
    if args.methods is not None:
        given["methods"] = tuple(_list(args.methods))
    for name in ("runs", "reference_runs", "reference_pairs", "real_pairs"):
        if getattr(args, name) is not None:
            given[name] = getattr(args, name)
    if args.no_real:
        given["real"] = None
    elif args.real is not None:
        given["real"] = args.real
    if args.real_methods is not None:
        given["real_methods"] = tuple(_list(args.real_methods))
    base = benchmark.Settings.quick(data_dir=args.data) if args.quick else benchmark.Settings(data_dir=args.data)
    return dataclasses.replace(base, **given)


def bench(settings: benchmark.Settings, args: argparse.Namespace) -> int:
    """``egocomp bench``: run, write bench.{json,md}, print the Markdown."""
    from .lab import benchmark

    result = benchmark.run(settings, progress=not args.no_progress)
    paths = benchmark.write(result, args.out)
    print(benchmark.markdown(result))
    real = f", real rows on {result.real.recording}" if result.real is not None else ", no real rows"
    print(
        f"{len(settings.threads)} thread settings, {len(settings.sizes)} sizes, {len(settings.methods)} methods"
        f"{real} in {result.seconds:.0f} s; wrote " + ", ".join(str(p) for p in paths.values())
    )
    return 0


def _intrinsics(text: str | None, flag: str) -> Intrinsics | None:
    if text is None:
        return None
    try:
        fx, fy, cx, cy = (float(v) for v in _list(text))
    except ValueError:
        raise ValueError(f"{flag} is FX,FY,CX,CY in pixels, got {text!r}") from None
    return Intrinsics(fx, fy, cx, cy)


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
        depth_intrinsics=_intrinsics(args.depth_intrinsics, "--depth-intrinsics"),
        image_intrinsics=_intrinsics(args.image_intrinsics, "--image-intrinsics"),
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
            **_run_options(args),
        )
    except (OSError, ValueError, TypeError, extras.MissingExtra) as exc:
        return _fail(f"egocomp stabilize: {exc}")
    if args.summary:
        Path(args.summary).write_text(summary.to_json() + "\n")
    for line in summary.unreadable:
        print(f"egocomp stabilize: not read: {line}", file=sys.stderr)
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
        return _fail(f"egocomp batch: {exc}")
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
        return _fail(f"egocomp recognize-train: {exc}")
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
        return _fail(f"egocomp recognize-demo: {exc}")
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
    p.add_argument("--paper", action="store_true", help="use EstimatorConfig.paper() (the paper as written)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar and no summary")


def main(argv: list[str] | None = None) -> int:
    from . import __version__, plot, quality
    from .lab import methods as registry  # names only: no OpenCV

    parser = argparse.ArgumentParser(prog="egocomp", description=__doc__)
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    st = sub.add_parser(
        "stabilize",
        help="stabilise a recording: a video or frames, and the per-frame motion file",
        description="Stabilise a recording from its depth frames. Exit status: 0 every frame estimated, "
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
    st.add_argument("--summary", metavar="FILE.json", help="the run's summary as JSON")
    _stabilize_arguments(st)
    ba = sub.add_parser(
        "batch",
        help="stabilise many recordings, one Dask task each, on this machine or a cluster",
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
    plot.add_parser(sub)
    quality.add_parser(sub)
    rt = sub.add_parser(
        "recognize-train",
        help="train an HMAX detector on a Caltech101 category, or on the built-in set from the sample scene",
    )
    rt.add_argument("--caltech", metavar="DIR", help="a Caltech101 folder (holding 101_ObjectCategories/)")
    rt.add_argument("--class", dest="category", metavar="NAME", help="with --caltech: the category's folder")
    rt.add_argument("--positives", type=int, default=50, help="positive images (default: %(default)s, as the paper)")
    rt.add_argument("--negatives", type=int, default=50, help="background images (default: %(default)s)")
    rt.add_argument("--prototypes", type=int, default=120, help="S2 prototypes (default: %(default)s)")
    rt.add_argument("-o", "--out", default="detector.npz", help="the detector file (default: %(default)s)")
    rd = sub.add_parser(
        "recognize-demo",
        help="the paper's section 3.4: an object localised by HMAX in a walk, without and with compensation",
    )
    rd.add_argument("--frames", type=int, default=30, help="frames of the walk (default: %(default)s)")
    rd.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    rd.add_argument(
        "--figure", metavar="PNG", help="draw the three strongest boxes on a few frames, raw and compensated"
    )
    d = sub.add_parser("demo", help="estimate known motions of the embedded sample scene")
    d.add_argument("--paper", action="store_true", help="use EstimatorConfig.paper() (the paper as written)")
    e = sub.add_parser(
        "evaluate", help="Table 1, Figs. 5 and 8 on ground-truth gait sequences of the shared Middlebury scenes"
    )
    e.add_argument("--scenes", help="comma-separated scenes (default: every shared scene)")
    e.add_argument("--methods", help=f"comma-separated methods (default: all of {', '.join(registry.EVALUATION)})")
    e.add_argument("--size", default="176x144,native", help="comma-separated WxH or 'native' (default: %(default)s)")
    e.add_argument(
        "--kinds", default="gait", help="comma-separated sequence kinds, gait and/or random (default: %(default)s)"
    )
    e.add_argument("--frames", type=int, default=30, help="frames per sequence (default: %(default)s)")
    e.add_argument("--out", default="evaluation", help="output directory (default: %(default)s)")
    e.add_argument("--no-reference", action="store_true", help="leave out the slow NumPy reference")
    e.add_argument(
        "--reference-scenes",
        help="comma-separated scenes for the reference, or 'all' "
        "(default: the first scene only, as it takes 1–3 s a pair)",
    )
    e.add_argument("--workers", type=int, help="processes (default: one per core)")
    e.add_argument("--data", help=f"the shared data directory (default: ${DATA_ENV})")
    e.add_argument(
        "--real",
        metavar="DIR",
        help="score a real recording instead (the TUM RGB-D layout, or "
        "frame-XXXXXX.color.* / .depth.png files) by ITF: real.md and real.json in --out; with its "
        "poses (groundtruth.txt, frame-XXXXXX.pose.txt) and --intrinsics, the errors against them too",
    )
    e.add_argument("--strides", default="1,3", help="with --real: comma-separated frame strides (default: %(default)s)")
    e.add_argument(
        "--intrinsics",
        metavar="FX,FY,CX,CY",
        help="with --real: the depth camera's intrinsics in pixels, which the RGB-D odometry of OpenCV "
        "(odometry-depth, odometry-rgbd) and of Open3D (open3d-depth, open3d-rgbd, the peers extra) needs",
    )
    e.add_argument(
        "--depth-scale", type=float, default=5000.0, help="with --real: depth units a metre (default: %(default)s)"
    )
    e.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    e.add_argument("--quick", action="store_true", help="2 scenes, 8 frames (for tests)")
    b = sub.add_parser(
        "bench",
        help="Table 2: processing time per frame (estimate + compensate) of every method "
        "on gait sequences, per size and thread setting",
    )
    b.add_argument("--scene", default="reindeer", help="the Middlebury scene (default: %(default)s)")
    b.add_argument("--size", help="comma-separated WxH or 'native' (default: 176x144,640x480)")
    b.add_argument(
        "--threads",
        default="1,all",
        help="comma-separated thread settings, each 'all' (every core) "
        "or a count, each in a process of its own (default: %(default)s)",
    )
    b.add_argument(
        "--methods",
        help=f"comma-separated methods, any of {', '.join(registry.METHODS)} (default: {', '.join(registry.BENCH)})",
    )
    b.add_argument("--frames", help="comma-separated sequence lengths (default: 30,35, as the paper)")
    b.add_argument("--runs", type=int, help="runs of each sequence (default: 5)")
    b.add_argument("--reference-runs", type=int, help="runs of the slow NumPy egocomp-reference (default: 1)")
    b.add_argument(
        "--reference-pairs",
        type=int,
        help="egocomp-reference times only the first this many frames "
        "of each sequence, 0 = all (default: 3; it takes seconds a frame at 640x480)",
    )
    b.add_argument(
        "--real",
        metavar="DIR",
        help="the recording of the real rows (TUM RGB-D layout, uint16 range), timed at 640x480 and 176x144 "
        "on one thread (default: the shared data's tum_fr1_rpy when it is there)",
    )
    b.add_argument("--no-real", action="store_true", help="no real rows")
    b.add_argument("--real-pairs", type=int, help="the real rows time the first this many pairs, 0 = all (default: 0)")
    b.add_argument(
        "--real-methods",
        help=f"comma-separated methods of the real rows, of {', '.join(registry.EVALUATION)} "
        "(default: egocomp,egocomp-image,egocomp-seed,ecc)",
    )
    b.add_argument("--out", default="bench", help="output directory (default: %(default)s)")
    b.add_argument("--data", help=f"the shared data directory (default: ${DATA_ENV})")
    b.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    b.add_argument(
        "--quick",
        action="store_true",
        help="176x144, 1 run, 4 and 5 frames, egocomp, egocomp-sequence and sift-disparity, "
        "and the real rows on 3 pairs (for tests)",
    )
    args = parser.parse_args(argv)
    if args.command == "stabilize":
        return stabilize(args)
    if args.command == "batch":
        return batch(args)
    if args.command == "plot":
        return plot.main(args)
    if args.command == "quality":
        from . import quality

        return quality.run(args)
    if args.command == "recognize-train":
        return recognize_train(args)
    if args.command == "recognize-demo":
        return recognize_demo(args)
    if args.command == "demo":
        return demo(EstimatorConfig.paper() if args.paper else EstimatorConfig())
    from . import lab

    try:
        lab.require(args.command)
    except lab.MissingExtra as exc:
        return _fail(str(exc))
    if args.command == "bench":
        try:
            settings = bench_settings(args)
        except FileNotFoundError as exc:
            return _fail(f"egocomp bench: {exc}")
        except ValueError as exc:
            b.error(str(exc))
        return bench(settings, args)
    if args.command == "evaluate":
        return evaluate(args)
    return 2


if __name__ == "__main__":
    sys.exit(main())
