"""The lab's subcommands of ``egocomp``: ``evaluate`` (the paper's section 3 evaluation, and the
real recordings) and ``bench`` (Table 2's processing times).

The command line finds the lab by name and calls :func:`add_parsers`, so that the product imports
nothing of it. Registering the options imports neither the ``eval`` extra nor the lab's heavy
modules: a command checks its libraries first (:func:`egocomp.extras.require`), then imports them.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..cli import EXAMPLE, fail, parse_intrinsics, parse_list
from ..data import DATA_ENV
from ..extras import MissingExtra, require
from . import methods as registry  # names only: no OpenCV

if TYPE_CHECKING:
    from . import benchmark

__all__ = ["add_parsers", "bench", "bench_settings", "evaluate", "evaluate_real"]


def evaluate_real(args: argparse.Namespace) -> int:
    """``egocomp evaluate --real DIR``: ITF of every method on a real recording, written as
    real.{md,json}, and with poses and intrinsics (``--intrinsics``, else the recording's own) the
    errors against them, groundtruth.{md,json}. A method asked for whose library is missing fails
    the command, naming the extra; one of the default set is left out, and the report says why."""
    from . import groundtruth, real

    try:
        strides = [int(v) for v in parse_list(args.strides)]
        camera = None
        if args.intrinsics:
            given = parse_intrinsics(args.intrinsics, "--intrinsics")
            assert given is not None  # the flag was given
            camera = real.Camera(given.fx, given.fy, given.cx, given.cy, args.depth_scale)
        methods = real.resolve(parse_list(args.methods)) if args.methods else None
        recording = real.load_recording(args.real, frames=12 if args.quick else None)
        start = time.perf_counter()
        report = real.evaluate(recording, methods, strides, camera, progress=not args.no_progress)
    except (FileNotFoundError, ValueError, MissingExtra) as exc:
        return fail(f"egocomp evaluate: {exc}")
    paths = real.write(report.itf, args.out, report=report)
    print(real.markdown(report.itf, report.left_out))
    if report.truth:
        print(groundtruth.markdown(report.truth, report.references))
    print(
        f"{recording.name}: {len(recording.depth)} frames, strides {','.join(map(str, strides))}, "
        f"{len({r.method for r in report.itf})} methods in {time.perf_counter() - start:.0f} s; wrote "
        + ", ".join(str(p) for p in paths.values())
    )
    return 0


def evaluate(args: argparse.Namespace) -> int:
    """``egocomp evaluate``: run, write table1.{md,csv,json} and the figures, print the overall tables."""
    if args.real:
        return evaluate_real(args)
    from . import evaluation

    try:
        all_scenes = evaluation.scene_names(data_dir=args.data)
        methods = registry.resolve(parse_list(args.methods), per_pair=True) if args.methods else registry.EVALUATION
        sizes = [evaluation.parse_size(v) for v in parse_list(args.size)]
    except (FileNotFoundError, ValueError) as exc:
        return fail(f"egocomp evaluate: {exc}")
    scenes = parse_list(args.scenes) if args.scenes else all_scenes
    scenes = scenes[:2] if args.quick else scenes
    frames = 8 if args.quick else args.frames
    if args.no_reference:
        methods = tuple(m for m in methods if m != "egocomp-reference")
    if args.reference_scenes == "all":
        reference_scenes = scenes
    elif args.reference_scenes:
        reference_scenes = parse_list(args.reference_scenes)
    else:
        reference_scenes = scenes[:1]  # the NumPy reference takes 1–3 s a pair at native size
    start = time.perf_counter()
    results = evaluation.evaluate(
        scenes=scenes,
        methods=methods,
        sizes=sizes,
        kinds=parse_list(args.kinds),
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
    from . import benchmark, evaluation, real

    given: dict[str, Any] = {"scene": args.scene, "threads": tuple(parse_list(args.threads))}
    if args.size is not None:
        given["sizes"] = tuple(evaluation.parse_size(v) for v in parse_list(args.size))
    if args.frames is not None:
        try:
            given["frames"] = tuple(int(v) for v in parse_list(args.frames))
        except ValueError:
            raise ValueError(f"--frames is comma-separated integers, got {args.frames!r}") from None
    if args.methods is not None:
        given["methods"] = tuple(parse_list(args.methods))
    for name in ("runs", "reference_runs", "reference_pairs", "real_pairs"):
        if getattr(args, name) is not None:
            given[name] = getattr(args, name)
    if args.no_real:
        given["real"] = None
    elif args.real is not None:
        given["real"] = args.real
    # The camera is the real recording's: Settings finds it again for the recording given.
    given["real_camera"] = None
    if args.intrinsics:
        known = parse_intrinsics(args.intrinsics, "--intrinsics")
        assert known is not None  # the flag was given
        given["real_camera"] = real.Camera(known.fx, known.fy, known.cx, known.cy)
    if args.real_methods is not None:
        given["real_methods"] = tuple(parse_list(args.real_methods))
    base = benchmark.Settings.quick(data_dir=args.data) if args.quick else benchmark.Settings(data_dir=args.data)
    return dataclasses.replace(base, **given)


def bench(settings: benchmark.Settings, args: argparse.Namespace) -> int:
    """``egocomp bench``: run, write bench.{json,md}, print the Markdown."""
    from . import benchmark

    result = benchmark.run(settings, progress=not args.no_progress)
    paths = benchmark.write(result, args.out)
    print(benchmark.markdown(result))
    real = f", real rows on {result.real.recording}" if result.real is not None else ", no real rows"
    print(
        f"{len(settings.threads)} thread settings, {len(settings.sizes)} sizes, {len(settings.methods)} methods"
        f"{real} in {result.seconds:.0f} s; wrote " + ", ".join(str(p) for p in paths.values())
    )
    return 0


def add_parsers(subparsers: argparse._SubParsersAction) -> None:
    """Register ``egocomp evaluate`` and ``egocomp bench`` on ``subparsers``; each parser's ``run``
    default runs its command on the parsed arguments and returns the exit status.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers`` returned.
    """
    e = subparsers.add_parser(
        "evaluate",
        help="the paper's evaluation: Table 1, Figs. 5 and 8",
        description="The paper's section 3 evaluation: Table 1, Figs. 5 and 8 on ground-truth gait sequences "
        "of the shared Middlebury scenes, or with --real a real recording scored by ITF.",
        epilog=EXAMPLE + "egocomp evaluate --quick --out evaluation",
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
    b = subparsers.add_parser(
        "bench",
        help="the paper's Table 2: processing time per frame",
        description="The paper's Table 2: processing time per frame (estimate + compensate) of every method "
        "on gait sequences, per size and thread setting.",
        epilog=EXAMPLE + "egocomp bench --quick --threads 1 --out bench",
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
        help=f"comma-separated methods of the real rows, of {', '.join(registry.EVALUATION)} and the 6-DoF "
        "odometries (egocomp-6dof, egocomp-6dof-image, odometry-depth, odometry-rgbd) "
        "(default: egocomp,egocomp-image,egocomp-seed,ecc and those four)",
    )
    b.add_argument(
        "--intrinsics",
        metavar="FX,FY,CX,CY",
        help="the real recording's depth camera (or a preset such as tum-fr1), for the 6-DoF odometries "
        "(default: the recording's own; the shared clip's is tum-fr1); TUM's depth unit, 1/5000 m",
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
    e.set_defaults(run=_checked("evaluate", evaluate))
    b.set_defaults(run=_checked("bench", functools.partial(_bench, b)))


def _bench(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """``egocomp bench`` from its arguments: a bad one is a usage error of ``parser``."""
    try:
        settings = bench_settings(args)
    except FileNotFoundError as exc:
        return fail(f"egocomp bench: {exc}")
    except ValueError as exc:
        parser.error(str(exc))
    return bench(settings, args)


def _checked(command: str, run: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """``run``, once ``egocomp <command>``'s libraries are there; one line and status 2 if not."""

    def checked(args: argparse.Namespace) -> int:
        try:
            require(command)
        except MissingExtra as exc:
            return fail(str(exc))
        return run(args)

    return checked
