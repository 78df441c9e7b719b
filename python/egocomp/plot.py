"""Figures of what the estimator did: a stream's trajectory and estimates (the paper's Fig. 9), one
frame pair's segmentation, point sets and ellipse fits (Figs. 4, 6 and 7), and frames before and
after compensation (Fig. 10); and the ``egocomp plot`` command that draws them.

The figures need matplotlib (the ``plot`` extra, ``pip install 'egocomp[plot]'``), imported only
when one is drawn, so ``import egocomp.plot`` does not need it. Each function returns a
:class:`matplotlib.figure.Figure` made without pyplot, so it draws headless and leaves no global
state, and saves it when given a ``path``.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, Union

import numpy as np

from .config import EstimatorConfig
from .estimator import estimate_motion
from .extras import MissingExtra
from .features import PointSet, point_sets
from .io.files import VideoFrames, image_files, read_depth, read_image
from .io.motions import COLUMNS, read_motions, typed_row
from .motion import Failure
from .segmentation import Segmentation, segment

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["COLUMNS", "add_parser", "contact_sheet", "estimates", "main", "pair", "read_motions", "trajectory"]

PathLike = Union[str, os.PathLike]

DPI = 120
# Point sets are drawn in one colour per subband, and their ellipses in one line style per level.
SUBBAND_COLOURS = {"H": "tab:red", "V": "tab:blue", "D": "tab:green"}
LEVEL_STYLES: tuple[Literal["-", "--", ":", "-."], ...] = ("-", "--", ":", "-.")
LEVEL_SET_COLOUR = "gold"
# A failure keeps its colour from figure to figure: the kinds in Failure's order, then any other.
FAILURE_KINDS = tuple(f.name.lower() for f in Failure)
NOT_ESTIMATED = "not estimated"


def _figure(**kwargs: Any) -> Figure:
    try:
        from matplotlib.figure import Figure
    except ImportError:
        raise MissingExtra("egocomp.plot needs matplotlib: pip install 'egocomp[plot]'") from None
    return Figure(**kwargs)


def _save(fig: Figure, path: PathLike | None) -> Figure:
    if path is not None:
        out = Path(path)
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out, dpi=DPI)
    return fig


# --- the motion CSV ----------------------------------------------------------------------------


def _motions(motions: PathLike | Sequence[Mapping[str, object]]) -> list[dict[str, Any]]:
    """The rows of a motion CSV's path, or of row dicts (typed values, or the CSV's strings)."""
    if isinstance(motions, (str, os.PathLike)):
        rows = read_motions(motions)
    elif isinstance(motions, Sequence):
        rows = []
        for k, m in enumerate(motions):
            if not isinstance(m, Mapping):
                raise TypeError(f"motions[{k}] must be a row dict, got {type(m).__name__}")
            rows.append(typed_row(m, f"motions[{k}]"))
    else:
        raise TypeError(f"motions must be a path or a sequence of row dicts, got {type(motions).__name__}")
    if not rows:
        raise ValueError("motions has no rows to plot")
    return rows


def _column(rows: list[dict[str, Any]], name: str) -> np.ndarray:
    return np.array([r[name] for r in rows], np.float64)


def _time(rows: list[dict[str, Any]]) -> tuple[np.ndarray, str]:
    """The x axis: seconds from the first frame when every row has a timestamp, else frames."""
    if all(r["timestamp"] is not None for r in rows):
        t = _column(rows, "timestamp")
        return t - t[0], "time from the first frame (s)"
    return _column(rows, "frame"), "frame"


def trajectory(motions: PathLike | Sequence[Mapping[str, object]], *, path: PathLike | None = None) -> Figure:
    """The camera's cumulative trajectory before and after smoothing, as the paper's Fig. 9.

    Three stacked axes, x (px), y (px) and rotation (degrees), each with the raw trajectory
    (``x``, ``y``, ``a``) and the smoothed one (``smooth_*``) over the frames: seconds from the
    first frame when every row has a timestamp, else frame numbers.

    Parameters
    ----------
    motions : path or sequence of dict
        The motion CSV (see :func:`read_motions`), or its rows as dicts with the same keys.
    path : path, optional
        Where to save the figure (PNG for a ``.png`` suffix) at 120 dpi.

    Returns
    -------
    matplotlib.figure.Figure
        Its lines carry the column they draw as their ``gid``.

    Raises
    ------
    ValueError
        A row lacks a column or has a value that does not parse, or there are no rows.
    MissingExtra
        matplotlib is not installed.
    """
    rows = _motions(motions)
    t, t_label = _time(rows)
    fig = _figure(figsize=(9, 7), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    for ax, (raw, smooth, label) in zip(
        axes, (("x", "smooth_x", "x (px)"), ("y", "smooth_y", "y (px)"), ("a", "smooth_a", "rotation (°)"))
    ):
        ax.plot(t, _column(rows, raw), color="tab:gray", linewidth=1, label="raw", gid=raw)
        ax.plot(t, _column(rows, smooth), color="tab:blue", linewidth=2, label="smoothed", gid=smooth)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best")
    axes[-1].set_xlabel(t_label)
    fig.suptitle(f"camera trajectory over {len(rows)} frames, raw and smoothed")
    return _save(fig, path)


def _kind(row: dict[str, Any]) -> str:
    return row["failure"] or NOT_ESTIMATED


def _failure_colours(kinds: list[str]) -> dict[str, Any]:
    from matplotlib import colormaps

    palette = colormaps["tab10"]
    known = [k for k in FAILURE_KINDS if k in kinds]
    others = sorted(k for k in kinds if k not in FAILURE_KINDS)
    # tab10's first colour (blue) draws the estimates themselves.
    return {k: palette((1 + FAILURE_KINDS.index(k)) % 10) for k in known} | {
        k: palette((1 + len(FAILURE_KINDS) + i) % 10) for i, k in enumerate(others)
    }


def estimates(motions: PathLike | Sequence[Mapping[str, object]], *, path: PathLike | None = None) -> Figure:
    """The inter-frame estimates of a stream, with the frames that were not estimated marked.

    Four stacked axes: dx (px), dy (px), da (degrees) and the confidence (0–1). The estimated
    frames (``ok``) are joined by a line, broken at every frame that was not; those are marked
    at their (identity) value with a cross coloured by their ``failure``, on every axis.

    Parameters
    ----------
    motions : path or sequence of dict
        The motion CSV (see :func:`read_motions`), or its rows as dicts with the same keys.
    path : path, optional
        Where to save the figure (PNG for a ``.png`` suffix) at 120 dpi.

    Returns
    -------
    matplotlib.figure.Figure
        The estimate lines carry their column as ``gid``; the crosses ``"failed:<failure>"``
        (``"failed:not estimated"`` for a row that is not ``ok`` but names no failure).

    Raises
    ------
    ValueError
        A row lacks a column or has a value that does not parse, or there are no rows.
    MissingExtra
        matplotlib is not installed.
    """
    rows = _motions(motions)
    t, t_label = _time(rows)
    ok = np.array([r["ok"] for r in rows], bool)
    failed_kinds = list(dict.fromkeys(_kind(r) for r in rows if not r["ok"]))
    colours = _failure_colours(failed_kinds) if failed_kinds else {}
    fig = _figure(figsize=(9, 8), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    for ax, (name, label) in zip(
        axes, (("dx", "dx (px)"), ("dy", "dy (px)"), ("da", "da (°)"), ("confidence", "confidence"))
    ):
        values = _column(rows, name)
        ax.plot(t, np.where(ok, values, np.nan), ".-", color="tab:blue", linewidth=1, label="estimated", gid=name)
        for kind in failed_kinds:
            at = np.array([not r["ok"] and _kind(r) == kind for r in rows])
            ax.scatter(t[at], values[at], marker="x", s=30, color=colours[kind], label=kind, gid=f"failed:{kind}")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[-1].set_ylim(-0.05, 1.05)
    axes[-1].set_xlabel(t_label)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 4), fontsize="small")
    n_failed = int(np.sum(~ok))
    fig.suptitle(f"inter-frame estimates: {len(rows) - n_failed} of {len(rows)} frames estimated")
    return _save(fig, path)


# --- one frame pair ----------------------------------------------------------------------------


def _point_sets(depth: np.ndarray, seg: Segmentation, config: EstimatorConfig) -> list[PointSet]:
    """The point sets, with their fits, of every object of ``seg`` (the segmentation of ``depth``)
    wholly in view: those the estimator fits."""
    complete = {obj.label for obj in seg.objects if obj.complete}
    return [s for s in point_sets(depth, config=config) if s.label in complete]


def _curve(ax: Axes, seg: Segmentation, title: str, config: EstimatorConfig) -> Axes:
    """The histogram on ``ax`` and the sweep curve with its thresholds on a twin axis, returned."""
    levels = np.arange(len(seg.curve))
    hist = np.bincount(seg.levels[seg.valid], minlength=len(levels))
    ax.bar(levels, hist, width=1.0, color="0.8", label="histogram h(g)")
    ax.set_xlabel("nearness level g")
    ax.set_ylabel("pixels")
    ax.set_xlim(-1, len(levels))
    measure = ax.twinx()
    measure.set_label(f"{ax.get_label()}:measure")
    name = "ultrafuzziness, eq. (8)" if config.fuzziness == "type2" else "fuzziness, eq. (7)"
    measure.plot(levels, seg.curve, color="tab:blue", label=name, gid="curve")
    measure.plot(
        seg.thresholds, seg.curve[seg.thresholds], "o", color="red", label="thresholds (local maxima)", gid="thresholds"
    )
    for threshold in seg.thresholds:
        measure.axvline(threshold, color="red", linewidth=0.8, linestyle=":")
    measure.set_ylabel(name.split(",")[0])
    n = len(seg.thresholds)
    # A long list would outrun the title; the markers show every threshold.
    at = f" at {', '.join(map(str, seg.thresholds))}" if 0 < n <= 6 else ""
    ax.set_title(f"{title}: {n} threshold{'' if n == 1 else 's'}{at}", fontsize=10)
    return measure


def _depth_image(ax: Axes, seg: Segmentation, alpha: float = 1.0) -> None:
    from matplotlib import colormaps

    shown = np.where(seg.valid, seg.levels.astype(np.float64), np.nan)
    ax.imshow(shown, cmap=colormaps["gray"].with_extremes(bad="black"), vmin=0, vmax=255, alpha=alpha)
    ax.set_xticks([])
    ax.set_yticks([])


def _segmentation(ax: Axes, seg: Segmentation, title: str) -> None:
    from matplotlib import colormaps

    _depth_image(ax, seg)
    palette = colormaps["tab20"]
    overlay = np.zeros((*seg.labels.shape, 4))
    for obj in seg.objects:
        colour = palette((obj.label - 1) % 20)
        # An object cut by the view takes no part in the estimate: it is drawn faint.
        overlay[seg.labels == obj.label] = (*colour[:3], 0.7 if obj.complete else 0.25)
        if obj.complete:
            ax.text(*obj.centroid, str(obj.label), fontsize=7, ha="center", va="center", color="black")
    ax.imshow(overlay, interpolation="nearest")
    complete = sum(o.complete for o in seg.objects)
    ax.set_title(f"{title}: {len(seg.objects)} objects, {complete} wholly in view (the others faint)", fontsize=10)


def _features(ax: Axes, depth: np.ndarray, seg: Segmentation, title: str, config: EstimatorConfig) -> None:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Ellipse as EllipsePatch

    _depth_image(ax, seg, alpha=0.5)
    # The points by subband, whatever the sets the ellipses are fitted to.
    by_subband = config.replace(point_sets="subband")
    for s in _point_sets(depth, seg, by_subband):
        colour = SUBBAND_COLOURS[s.subband]
        gid = f"points:{s.label}:{s.level}:{s.subband}"
        ax.scatter(s.points[:, 0], s.points[:, 1], s=3, color=colour, linewidths=0, gid=gid)
    n_fits = 0
    for s in _point_sets(depth, seg, config):
        fit = s.ellipse
        if fit is None:
            continue
        n_fits += 1
        # The fit's angle is counter-clockwise on screen; the axes' y points down, so
        # matplotlib's angle (counter-clockwise in data coordinates) is its negative.
        ax.add_patch(
            EllipsePatch(
                fit.centre,
                2 * fit.semi_major,
                2 * fit.semi_minor,
                angle=-fit.angle_deg,
                fill=False,
                edgecolor=SUBBAND_COLOURS.get(s.subband, LEVEL_SET_COLOUR),
                linestyle=LEVEL_STYLES[(s.level - 1) % len(LEVEL_STYLES)],
                linewidth=1.2,
                gid=f"ellipse:{s.label}:{s.level}:{s.subband}",
            )
        )
    handles = [
        Line2D([], [], marker="o", linestyle="", color=c, markersize=4, label=f"{s} points")
        for s, c in SUBBAND_COLOURS.items()
    ]
    fits = "subband" if config.point_sets == "subband" else "level's H ∪ V ∪ D"
    handles += [
        Line2D([], [], color="black", linestyle=LEVEL_STYLES[(lv - 1) % len(LEVEL_STYLES)], label=f"level {lv} fit")
        for lv in range(1, config.wavelet_levels + 1)
    ]
    ax.legend(handles=handles, loc="lower right", fontsize="x-small", framealpha=0.8)
    transform = f"{config.wavelet} level-{config.wavelet_levels}"
    ax.set_title(f"{title}: {transform} points, {n_fits} fits (per {fits})", fontsize=10)


def pair(
    prev_depth: np.ndarray,
    curr_depth: np.ndarray,
    *,
    config: EstimatorConfig | None = None,
    path: PathLike | None = None,
) -> Figure:
    """Stages 2–5 on one frame pair, as the paper's Figs. 4, 6 and 7.

    Two columns, the previous and the current frame, and three rows: (a) the histogram of the
    frame's nearness levels with its fuzziness (type 1) or ultrafuzziness (type 2) curve over
    it and the curve's local maxima, the thresholds, marked; (b) the objects the thresholds cut,
    coloured on the levels, those not wholly in view (which take no part) faint; (c) the H, V and
    D detail points of every object wholly in view, coloured by subband, with the ellipses
    fitted to the point sets the estimator fits (per level or per subband, ``config.point_sets``).
    The title gives the pair's estimated motion.

    Each frame is analysed as :func:`egocomp.segment` analyses it: on its own levels and
    thresholds, at its own resolution. The estimator differs in three ways the figure does not
    show: it bands the current frame with the previous frame's thresholds, so that the bands
    correspond; it takes a range pair's levels over their joint range; and a frame of more than
    ``config.max_pixels`` pixels it analyses at a working resolution (pass ``max_pixels=0`` for
    the frames as they are).

    Parameters
    ----------
    prev_depth, curr_depth : ndarray of shape (H, W)
        Depth frames, as :func:`egocomp.estimate_motion` reads them.
    config : EstimatorConfig, optional
        The estimator's parameters; ``EstimatorConfig()`` if omitted.
    path : path, optional
        Where to save the figure (PNG for a ``.png`` suffix) at 120 dpi.

    Returns
    -------
    matplotlib.figure.Figure
        Its axes are labelled ``"curve:prev"``, ``"segmentation:prev"``, ``"points:prev"`` (and
        ``":curr"``), the curve's own axis ``"curve:prev:measure"``; the thresholds' markers
        have the ``gid`` ``"thresholds"``, the points ``"points:<label>:<level>:<subband>"`` and
        the ellipses ``"ellipse:<label>:<level>:<subband>"`` (subband ``"HVD"`` for a level's
        union).

    Raises
    ------
    TypeError, ValueError
        As :func:`egocomp.estimate_motion`.
    MissingExtra
        matplotlib is not installed.
    """
    motion = estimate_motion(prev_depth, curr_depth, config=config)
    config = config or EstimatorConfig()
    depths = {"prev": prev_depth, "curr": curr_depth}
    segs = {name: segment(depth, config=config) for name, depth in depths.items()}
    h, w = segs["prev"].labels.shape
    image_height = 6 * h / w  # each column is 6 inches wide
    fig = _figure(figsize=(12, 3 + 2 * image_height + 0.5), layout="constrained")
    axes = fig.subplots(3, 2, height_ratios=(3, image_height, image_height))
    for col, (name, title) in enumerate((("prev", "previous frame"), ("curr", "current frame"))):
        seg = segs[name]
        for row, part in enumerate(("curve", "segmentation", "points")):
            axes[row, col].set_label(f"{part}:{name}")
        measure = _curve(axes[0, col], seg, title, config)
        _segmentation(axes[1, col], seg, title)
        _features(axes[2, col], depths[name], seg, title, config)
    bars, bar_labels = axes[0, 0].get_legend_handles_labels()
    lines, line_labels = measure.get_legend_handles_labels()
    fig.legend(bars + lines, bar_labels + line_labels, loc="outside lower center", ncol=3, fontsize="small")
    if motion.ok:
        result = (
            f"estimated {motion.rotation_deg:.2f}°, ({motion.tx:.2f}, {motion.ty:.2f}) px, "
            f"confidence {motion.confidence:.2f}"
        )
    else:
        result = f"not estimated: {motion.reason}"
    fig.suptitle(f"one frame pair, {w}×{h}: {result}")
    return _save(fig, path)


# --- frames before and after -------------------------------------------------------------------


def _frames(frames: Sequence[np.ndarray], name: str) -> list[np.ndarray]:
    if isinstance(frames, np.ndarray) and frames.ndim in (3, 4):
        frames = list(frames)
    if not isinstance(frames, Sequence) or isinstance(frames, (str, bytes)):
        raise TypeError(f"{name} must be a sequence of images, got {type(frames).__name__}")
    for k, f in enumerate(frames):
        if not isinstance(f, np.ndarray) or f.dtype != np.uint8:
            got = f.dtype if isinstance(f, np.ndarray) else type(f).__name__
            raise TypeError(f"{name}[{k}] must be a uint8 numpy.ndarray, got {got}")
        if not (f.ndim == 2 or (f.ndim == 3 and f.shape[2] == 3)) or f.size == 0:
            raise ValueError(f"{name}[{k}] must be gray (H, W) or BGR (H, W, 3), got shape {f.shape}")
    return list(frames)


def contact_sheet(
    before: Sequence[np.ndarray], after: Sequence[np.ndarray], *, n: int = 6, path: PathLike | None = None
) -> Figure:
    """Frames before compensation (top row) and after (bottom row), as the paper's Fig. 10.

    Parameters
    ----------
    before, after : sequence of ndarray of shape (H, W) or (H, W, 3), uint8
        Gray or BGR (as OpenCV reads them) images, the same number in each; ``after[k]`` is
        ``before[k]`` compensated.
    n : int
        How many pairs to show, evenly spaced from the first frame to the last (all of them if
        there are fewer).
    path : path, optional
        Where to save the figure (PNG for a ``.png`` suffix) at 120 dpi.

    Returns
    -------
    matplotlib.figure.Figure
        ``2 × min(n, len(before))`` image axes, each titled with its row and frame index.

    Raises
    ------
    TypeError
        An image is not a uint8 array, or ``n`` is not an integer.
    ValueError
        An image is neither gray nor BGR, the sequences are empty or of different lengths, or
        ``n`` is below 1.
    MissingExtra
        matplotlib is not installed.
    """
    top, bottom = _frames(before, "before"), _frames(after, "after")
    if len(top) != len(bottom):
        raise ValueError(f"before and after must hold as many images, got {len(top)} and {len(bottom)}")
    if not top:
        raise ValueError("before and after hold no images")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise TypeError(f"n must be an integer, got {type(n).__name__}")
    if n < 1:
        raise ValueError(f"n must be at least 1, got {n}")
    chosen = np.unique(np.round(np.linspace(0, len(top) - 1, min(int(n), len(top)))).astype(int))
    h, w = top[chosen[0]].shape[:2]
    fig = _figure(figsize=(2.4 * len(chosen), 2 * 2.4 * h / w + 0.8), layout="constrained")
    axes = fig.subplots(2, len(chosen), squeeze=False)
    for row, (name, frames) in enumerate((("before", top), ("after", bottom))):
        for ax, k in zip(axes[row], chosen):
            image = frames[k]
            if image.ndim == 3:
                ax.imshow(image[..., ::-1])  # BGR to matplotlib's RGB
            else:
                ax.imshow(image, cmap="gray", vmin=0, vmax=255)
            ax.set_title(f"{name}, frame {k}", fontsize=9)
            ax.set_axis_off()
    fig.suptitle(f"before and after compensation: {len(chosen)} of {len(top)} frames")
    return _save(fig, path)


# --- the command -------------------------------------------------------------------------------


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``egocomp plot`` subcommand on ``subparsers``, whose :func:`main` runs it.

    Returns
    -------
    argparse.ArgumentParser
        The subcommand's parser.
    """
    p = subparsers.add_parser(
        "plot",
        help="figures of a stabilised stream (trajectory.png, estimates.png from its motion CSV) "
        "or of one depth frame pair (pair.png)",
    )
    p.add_argument("motions", nargs="?", metavar="MOTIONS.csv", help="the motion CSV that egocomp stabilize writes")
    p.add_argument(
        "--pair",
        nargs=2,
        metavar=("PREV", "CURR"),
        help="two depth frames (PNG, read unchanged by OpenCV, or .npy): their segmentation, points and fits",
    )
    p.add_argument("--paper", action="store_true", help="with --pair: use EstimatorConfig.paper()")
    p.add_argument(
        "--sheet",
        nargs=2,
        metavar=("BEFORE", "AFTER"),
        help="two videos or folders of frames, say the recording's images and egocomp stabilize's output: "
        "a contact sheet of them (sheet.png)",
    )
    p.add_argument("-o", "--out", default="plots", help="output directory (default: %(default)s)")
    return p


def _fail(message: str) -> int:
    """One line on stderr, no traceback, and the usage-error status."""
    print(message, file=sys.stderr)
    return 2


def main(args: argparse.Namespace) -> int:
    """Run ``egocomp plot`` with the arguments :func:`add_parser` parsed.

    Returns
    -------
    int
        0 when the figures are written; 2, with one line on stderr, when an input is missing or
        unreadable, neither a motion CSV nor ``--pair`` is given, or a library is missing.
    """
    inputs = [Path(p) for p in ([args.motions] if args.motions else []) + (args.pair or []) + (args.sheet or [])]
    if not inputs:
        return _fail("egocomp plot: give a motion CSV, --pair PREV CURR or --sheet BEFORE AFTER")
    for p in inputs:
        if not p.exists():
            return _fail(f"egocomp plot: no such file: {p}")
    out = Path(args.out)
    written = []
    try:
        if args.motions:
            rows = read_motions(args.motions)
            trajectory(rows, path=out / "trajectory.png")
            estimates(rows, path=out / "estimates.png")
            written += [out / "trajectory.png", out / "estimates.png"]
        if args.pair:
            prev, curr = (read_depth(p) for p in args.pair)
            pair(prev, curr, config=EstimatorConfig.paper() if args.paper else None, path=out / "pair.png")
            written.append(out / "pair.png")
        if args.sheet:
            before, after = (_video_frames(Path(p)) for p in args.sheet)
            if len(before) != len(after):
                raise ValueError(f"{args.sheet[0]} has {len(before)} frames and {args.sheet[1]} {len(after)}")
            contact_sheet(before, after, path=out / "sheet.png")
            written.append(out / "sheet.png")
    except (OSError, ValueError, TypeError, MissingExtra) as exc:
        return _fail(f"egocomp plot: {exc}")
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def _video_frames(path: Path) -> list[np.ndarray]:
    """Every frame of a video, or every camera image of a folder in name order."""
    if path.is_dir():
        return [read_image(p) for p in image_files(path)]
    return [f.image for f in VideoFrames(path) if f.image is not None]
