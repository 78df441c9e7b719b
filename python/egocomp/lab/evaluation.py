"""The evaluation of the paper's section 3 on ground-truth sequences.

A walking humanoid's head sways, bobs and rolls: :func:`gait_sequence` carries a Middlebury
scene's disparity and image by exactly known motions, so every method (the paper's estimator in
its variants, the NumPy reference and the baselines: :mod:`egocomp.lab.methods`) can be scored on
identical frames. :func:`evaluate` runs them all, :func:`metrics` gives Table 1's mean and
(population) variance of the absolute errors in rotation °, x px and y px, :func:`write_results`
writes the tables, and :func:`plot_fig5` and :func:`plot_fig8` draw the paper's figures.

This module needs OpenCV (reading and resizing the scenes) and, for the figures, matplotlib;
the estimator itself needs neither. The scenes are read from the shared data directory
(:func:`egocomp.data.data_dir`: ``data_dir=``, else ``$EGOCOMP_DATA``).
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import json
import math
import multiprocessing
import os
import sys
import time
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Optional, TextIO

import cv2
import numpy as np

from .. import data
from ..config import EstimatorConfig
from ..motion import Failure, Motion
from ..segmentation import segment
from ..synthetic import SensorEffects, Sequence, Size, gait_sequence, random_sequence
from . import methods as registry

if TYPE_CHECKING:
    from matplotlib.figure import Figure

SR4000 = (176, 144)  # the paper's camera, W × H
KINDS = ("gait", "random")
MOTION_KINDS = ("inter", "to-first")  # inter-frame motion, and the motion to the first frame
VARIABLES = ("rotation_deg", "x_px", "y_px")
# The paper's Table 1 (mean, variance of the absolute errors: rotation °, x px, y px).
PAPER_TABLE1 = {
    "Proposed": ((0.45, 0.33), (1.18, 0.79), (0.79, 0.59)),
    "SIFT": ((0.83, 0.48), (1.12, 0.37), (1.40, 1.23)),
    "ICP": ((2.14, 1.52), (3.92, 2.73), (6.84, 3.96)),
}


# --- data --------------------------------------------------------------------------------------


def _middlebury(data_dir: Path | str | None) -> Path:
    return data.shared("middlebury", data_dir)


def scene_names(*, data_dir: Path | str | None = None) -> list[str]:
    """The shared Middlebury scenes, in the order of ``middlebury/scenes.tsv``."""
    with open(_middlebury(data_dir) / "scenes.tsv", newline="") as f:
        return [row["scene"] for row in csv.DictReader(f, delimiter="\t")]


def load_scene(scene: str, *, data_dir: Path | str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A scene's ground-truth disparity (uint8 (H, W), 0 = unknown) and its left view (BGR or gray)."""
    folder = _middlebury(data_dir) / scene
    out = []
    for name in ("disparity.png", "image.png"):
        a = cv2.imread(str(folder / name), cv2.IMREAD_UNCHANGED)
        if a is None:
            raise FileNotFoundError(f"cannot read {folder / name}")
        out.append(a)
    disparity, image = out
    if disparity.dtype != np.uint8 or disparity.ndim != 2:
        raise ValueError(f"{folder / 'disparity.png'} must be 8-bit gray, got {disparity.dtype} {disparity.shape}")
    return disparity, image


def parse_size(text: str) -> Size:
    """``"176x144"`` → ``(176, 144)`` (W × H); ``"native"`` → None."""
    if text == "native":
        return None
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"a size is WxH (e.g. 176x144) or 'native', got {text!r}") from None
    if w < 8 or h < 8:
        raise ValueError(f"a size must be at least 8x8, got {text!r}")
    return w, h


def size_label(size: Size) -> str:
    """The inverse of :func:`parse_size`."""
    return "native" if size is None else f"{size[0]}x{size[1]}"


# --- results -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class MethodRun:
    """One method over one sequence.

    Attributes
    ----------
    method : str
    estimates : tuple of Motion
        Per inter-frame pair; the identity with ``ok=False`` and the exception as ``reason`` where
        the method raised.
    ms : tuple of float
        Wall time of each call (``time.perf_counter``).
    """

    method: str
    estimates: tuple[Motion, ...]
    ms: tuple[float, ...]

    @property
    def failed(self) -> np.ndarray:
        """Per pair: the method raised, returned ``ok=False`` or a non-finite motion."""
        return np.array(
            [not (m.ok and math.isfinite(m.rotation_deg + m.tx + m.ty)) for m in self.estimates], dtype=bool
        )

    def to_first(self) -> list[Motion]:
        """The estimates composed into the motion to the first frame, one per frame from frame 1; a
        failed pair contributes the identity."""
        shape = self.estimates[0].shape if self.estimates else (0, 0)
        total, out = Motion.identity(shape), []
        for m, bad in zip(self.estimates, self.failed):
            total = total.compose(Motion.identity(shape) if bad else Motion(m.rotation_deg, m.tx, m.ty))
            out.append(total)
        return out


@dataclass(frozen=True)
class SequenceResult:
    """Every method over one sequence, with its ground truth.

    Attributes
    ----------
    scene : str
    size : str
        ``"176x144"`` or ``"native"``.
    kind : {"gait", "random"}
    shape : tuple of int
        The frames' (H, W).
    inter, absolute : tuple of Motion
        The true inter-frame motions (N − 1) and the true motions to the first frame (N, from the identity).
    runs : dict of str to MethodRun
        Only the methods that ran on this sequence.
    """

    scene: str
    size: str
    kind: str
    shape: tuple[int, int]
    inter: tuple[Motion, ...]
    absolute: tuple[Motion, ...]
    runs: dict[str, MethodRun]

    def errors(self, method: str, motion_kind: str) -> np.ndarray:
        """Absolute errors (rotation °, x px, y px), one row per pair (``"inter"``) or per frame
        from frame 1 (``"to-first"``). Rows of failed pairs are NaN for ``"inter"``; ``"to-first"``
        has none (failed pairs entered as the identity)."""
        run = self.runs[method]
        if motion_kind == "inter":
            e = _abs_errors(run.estimates, self.inter)
            e[run.failed] = np.nan
            return e
        if motion_kind == "to-first":
            return _abs_errors(run.to_first(), self.absolute[1:])
        raise ValueError(f"motion_kind must be one of {MOTION_KINDS}, got {motion_kind!r}")


def _abs_errors(estimates: Iterable[Motion], truth: Iterable[Motion]) -> np.ndarray:
    rows = [
        ((e.rotation_deg - t.rotation_deg + 180.0) % 360.0 - 180.0, e.tx - t.tx, e.ty - t.ty)
        for e, t in zip(estimates, truth)
    ]
    return np.abs(np.array(rows, dtype=np.float64).reshape(-1, 3))


@dataclass(frozen=True)
class Metrics:
    """Table 1's statistics of a set of absolute errors.

    Attributes
    ----------
    mean, variance : tuple of float
        (rotation °, x px, y px) over the pairs that did not fail; the variance is the population
        variance (ddof = 0). NaN when every pair failed.
    pairs : int
        Pairs averaged.
    failures : int
        Pairs that failed (not averaged).
    """

    mean: tuple[float, float, float]
    variance: tuple[float, float, float]
    pairs: int
    failures: int


def metrics(errors: np.ndarray) -> Metrics:
    """Mean and population variance of absolute errors; rows with a NaN are failures.

    Parameters
    ----------
    errors : array_like of shape (n, 3)
        Absolute errors (rotation °, x px, y px), one row per pair.

    Returns
    -------
    Metrics
    """
    e = np.asarray(errors, dtype=np.float64).reshape(-1, 3)
    failed = np.isnan(e).any(axis=1)
    good = e[~failed]
    if len(good) == 0:
        nan = (math.nan,) * 3
        return Metrics(nan, nan, 0, int(failed.sum()))
    (m0, m1, m2), (v0, v1, v2) = good.mean(axis=0), good.var(axis=0)
    return Metrics((float(m0), float(m1), float(m2)), (float(v0), float(v1), float(v2)), len(good), int(failed.sum()))


@dataclass(frozen=True)
class Row:
    """One line of Table 1: a method's metrics over one scene (or ``"all"``) of one group.

    Attributes
    ----------
    method, size, kind, scene : str
    motion_kind : {"inter", "to-first"}
    metrics : Metrics
        For ``"to-first"``, ``failures`` counts the failed inter-frame pairs that entered as the identity.
    ms : float
        Mean wall time per pair, ms.
    """

    method: str
    size: str
    kind: str
    scene: str
    motion_kind: str
    metrics: Metrics
    ms: float


@dataclass(frozen=True)
class Results:
    """What :func:`evaluate` measured.

    Attributes
    ----------
    methods : tuple of str
    frames : int
    sequences : tuple of SequenceResult
    notes : tuple of str
        Caveats to print with the tables (e.g. a method run on some scenes only).
    """

    methods: tuple[str, ...]
    frames: int
    sequences: tuple[SequenceResult, ...]
    notes: tuple[str, ...] = ()

    def groups(self) -> list[tuple[str, str]]:
        """The (size, kind) groups, in the order run."""
        return list(dict.fromkeys((s.size, s.kind) for s in self.sequences))

    def rows(self) -> list[Row]:
        """Table 1 for every group, motion kind and method: overall (scene ``"all"``) then per scene."""
        out = []
        for size, kind in self.groups():
            seqs = [s for s in self.sequences if (s.size, s.kind) == (size, kind)]
            for motion_kind in MOTION_KINDS:
                for method in self.methods:
                    ran = [s for s in seqs if method in s.runs]
                    for scene, subset in [("all", ran)] + [(s.scene, [s]) for s in ran]:
                        if not subset:
                            continue
                        m = metrics(np.concatenate([s.errors(method, motion_kind) for s in subset]))
                        if motion_kind == "to-first":
                            m = dataclasses.replace(m, failures=sum(int(s.runs[method].failed.sum()) for s in subset))
                        ms = float(np.mean([t for s in subset for t in s.runs[method].ms]))
                        out.append(Row(method, size, kind, scene, motion_kind, m, ms))
        return out


class _Progress:
    """Progress on stderr, in pairs: a tqdm bar on a terminal, else (a log, a pipe) a plain line
    each tenth of the pairs, so a long run shows it is alive wherever its stderr goes."""

    def __init__(self, total: int, *, enabled: bool, stream: TextIO | None = None) -> None:
        self.total, self.done, self.enabled = total, 0, enabled
        self.stream = sys.stderr if stream is None else stream
        self.start = time.perf_counter()
        isatty = getattr(self.stream, "isatty", None)
        self.bar: Any = None
        if enabled and isatty and isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="pair", file=self.stream, dynamic_ncols=True)
        self.every = max(1, -(-total // 10))  # pairs between plain lines
        self.next_line = self.every

    def step(self, pairs: int, what: str) -> None:
        self.done += pairs
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.set_description_str(what, refresh=False)
            self.bar.update(pairs)
            if self.done >= self.total:
                self.bar.close()
            return
        if self.done >= self.next_line or self.done >= self.total:
            elapsed = time.perf_counter() - self.start
            self.stream.write(f"{self.done}/{self.total} pairs, {elapsed:.1f} s: {what}\n")
            self.next_line = (self.done // self.every + 1) * self.every
            self.stream.flush()


@dataclass(frozen=True)
class _Spec:
    """What makes a sequence: a worker regenerates it from this."""

    scene: str
    size: Size
    kind: str
    frames: int
    seed: int
    sensor: Optional[SensorEffects]
    data_dir: Optional[str]


@functools.lru_cache(maxsize=2)  # a worker runs the methods of one sequence in a row
def _generated(spec: _Spec) -> Sequence:
    disparity, image = load_scene(spec.scene, data_dir=spec.data_dir)
    make = gait_sequence if spec.kind == "gait" else random_sequence
    return make(
        disparity, image, frames=spec.frames, size=spec.size, sensor=spec.sensor, seed=spec.seed, scene=spec.scene
    )


def _run(spec: _Spec, method: str) -> SequenceResult:
    """One method over one sequence, on one thread (OpenCV's too), every pair timed."""
    seq = _generated(spec)
    shape = seq.depths[0].shape
    estimates, ms = [], []
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        for k in range(1, len(seq.depths)):
            start = time.perf_counter()
            try:
                est = registry.estimate(method, seq.depths[k - 1], seq.depths[k], seq.images[k - 1], seq.images[k])
            except Exception as exc:  # a failure to report, whatever the method raised
                est = Motion.failed(Failure.NO_FIT, shape, reason=f"{type(exc).__name__}: {exc}")
            ms.append((time.perf_counter() - start) * 1e3)
            estimates.append(est)
    finally:
        cv2.setNumThreads(threads)
    return SequenceResult(
        spec.scene,
        size_label(spec.size),
        spec.kind,
        shape,
        tuple(seq.inter),
        tuple(seq.absolute),
        {method: MethodRun(method, tuple(estimates), tuple(ms))},
    )


def evaluate(
    *,
    scenes: Iterable[str] | None = None,
    methods: Iterable[str] | None = None,
    sizes: Iterable[Size] = (SR4000, None),
    kinds: Iterable[str] = ("gait",),
    frames: int = 30,
    reference_scenes: Iterable[str] | None = None,
    sensor: SensorEffects | None = None,
    seed: int = 0,
    workers: int | None = None,
    progress: bool = True,
    data_dir: Path | str | None = None,
) -> Results:
    """Run every method on every inter-frame pair of every sequence.

    Parameters
    ----------
    scenes : iterable of str, optional
        Middlebury scenes; all of :func:`scene_names` if omitted.
    methods : iterable of str, optional
        Of :data:`egocomp.lab.methods.EVALUATION` (all if omitted; aliases resolved).
    sizes : iterable of (W, H) or None
        Frame sizes; None is each scene's native size.
    kinds : iterable of {"gait", "random"}
        Sequences per scene and size: :func:`gait_sequence` and :func:`random_sequence`.
    frames : int
        Frames per sequence (one gait cycle).
    reference_scenes : iterable of str, optional
        Run "egocomp-reference" (1–3 s a pair at native size) on these scenes only; all if omitted.
    sensor : SensorEffects, optional
        Degrade the depth frames.
    seed : int
        Seeds the random sequences and the sensor effects.
    workers : int, optional
        Processes, each running one (sequence, method) at a time; one per core if omitted, and 1
        runs everything in this process. Every method runs on one thread (``cv2.setNumThreads(1)``;
        the core estimates a pair on one thread), so the times per pair compare like with like.
    progress : bool
        Show a progress bar on stderr.
    data_dir : path, optional
        The shared data directory; ``$EGOCOMP_DATA`` if omitted (:func:`egocomp.data.data_dir`).

    Returns
    -------
    Results
        A method's failure on a pair (an exception or ``ok=False``) is kept as a failed estimate.
    """
    scenes = list(scene_names(data_dir=data_dir) if scenes is None else scenes)
    methods = registry.EVALUATION if methods is None else registry.resolve(methods, per_pair=True)
    sizes, kinds = list(sizes), list(kinds)
    for k in kinds:
        if k not in KINDS:
            raise ValueError(f"unknown sequence kind {k!r}; the kinds are {', '.join(KINDS)}")
    if frames < 2:
        raise ValueError(f"frames must be >= 2, got {frames}")
    ref_scenes = set(scenes if reference_scenes is None else reference_scenes)
    notes = []
    if "egocomp-reference" in methods and not set(scenes) <= ref_scenes:
        only = [s for s in scenes if s in ref_scenes]
        notes.append(
            f"egocomp-reference (NumPy, slow) ran on {', '.join(only) or 'no scene'} only; "
            "its 'all' rows cover those scenes."
        )
    root = None if data_dir is None else str(data_dir)
    specs = [
        _Spec(scene, size, kind, frames, seed, sensor, root) for size in sizes for scene in scenes for kind in kinds
    ]
    tasks = [(spec, m) for spec in specs for m in methods if m != "egocomp-reference" or spec.scene in ref_scenes]
    tasks.sort(key=lambda t: t[1] != "egocomp-reference")  # the longest first (a stable sort)
    bar = _Progress(len(tasks) * (frames - 1), enabled=progress)
    done: dict[tuple[_Spec, str], SequenceResult] = {}
    workers = (os.cpu_count() or 1) if workers is None else workers
    try:
        if workers <= 1:
            for spec, m in tasks:
                done[spec, m] = _run(spec, m)
                bar.step(frames - 1, f"{size_label(spec.size)} {spec.scene} {m}")
        else:
            # spawn: the parent may hold OpenCV's and the core's threads, which fork would not copy.
            with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
                futures = {pool.submit(_run, spec, m): (spec, m) for spec, m in tasks}
                for f in as_completed(futures):
                    spec, m = futures[f]
                    done[spec, m] = f.result()
                    bar.step(frames - 1, f"{size_label(spec.size)} {spec.scene} {m}")
    finally:
        _generated.cache_clear()
    results = []
    for spec in specs:
        ran = [m for m in methods if (spec, m) in done]
        if ran:
            runs = {m: done[spec, m].runs[m] for m in ran}
            results.append(dataclasses.replace(done[spec, ran[0]], runs=runs))
    return Results(methods, frames, tuple(results), tuple(notes))


# --- writers -----------------------------------------------------------------------------------

_MOTION_TITLES = {"inter": "inter-frame motion", "to-first": "motion to the first frame"}


def _fmt(v: float) -> str:
    return "–" if math.isnan(v) else f"{v:.2f}"


def _markdown(rows: list[Row], *, with_scene: bool) -> list[str]:
    head = ["scene"] * with_scene + [
        "method",
        "rot ° mean",
        "rot ° var",
        "x px mean",
        "x px var",
        "y px mean",
        "y px var",
        "pairs",
        "failures",
        "ms/pair",
    ]
    rule = ["---"] * with_scene + ["---"] + ["--:"] * 9
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(rule) + "|"]
    for r in rows:
        m = r.metrics
        stats = [_fmt(v) for pair in zip(m.mean, m.variance) for v in pair]
        cells = [r.scene] * with_scene + [r.method, *stats, str(m.pairs), str(m.failures), f"{r.ms:.1f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def markdown_tables(results: Results, *, per_scene: bool = True) -> str:
    """Table 1 in Markdown: per (size, kind) group and motion kind, the overall table and, if
    ``per_scene``, one with a line per (scene, method)."""
    rows = results.rows()
    out = []
    for size, kind in results.groups():
        for motion_kind in MOTION_KINDS:
            sel = [r for r in rows if (r.size, r.kind, r.motion_kind) == (size, kind, motion_kind)]
            title = f"Table 1 — {kind} sequences ({results.frames} frames) at {size}, {_MOTION_TITLES[motion_kind]}"
            out += [
                f"### {title}, all scenes",
                "",
                *_markdown([r for r in sel if r.scene == "all"], with_scene=False),
                "",
            ]
            if per_scene:
                order = {s.scene: i for i, s in enumerate(results.sequences)}
                by_scene = sorted((r for r in sel if r.scene != "all"), key=lambda r: order[r.scene])
                out += [f"### {title}, per scene", "", *_markdown(by_scene, with_scene=True), ""]
    paper = "; ".join(
        f"{name} " + ", ".join(f"{v} {mean:.2f}/{var:.2f}" for v, (mean, var) in zip(("rot", "x", "y"), stats))
        for name, stats in PAPER_TABLE1.items()
    )
    notes = [f"- {n}" for n in results.notes]
    notes += [
        "- Absolute errors; variance = population variance; failed pairs (an exception or ok=False) "
        "are counted, not averaged; to-first errors compose the inter-frame estimates (a failed pair "
        "enters as the identity).",
        f"- The paper's Table 1 (mean/variance): {paper}.",
    ]
    return "\n".join(out + ["Notes:", "", *notes, ""])


def _number(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None  # JSON has no NaN


def write_results(results: Results, out_dir: Path | str) -> dict[str, Path]:
    """Write ``table1.md``, ``table1.csv`` (long format) and ``table1.json`` (the tables, every
    estimate and every failure's reason) to ``out_dir``.

    Returns
    -------
    dict of str to Path
        ``{"md": ..., "csv": ..., "json": ...}``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {ext: out / f"table1.{ext}" for ext in ("md", "csv", "json")}
    rows = results.rows()
    paths["md"].write_text(markdown_tables(results), encoding="utf-8")
    with open(paths["csv"], "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(
            [
                "method",
                "size",
                "kind",
                "scene",
                "motion_kind",
                "variable",
                "mean",
                "variance",
                "pairs",
                "failures",
                "ms",
            ]
        )
        for r in rows:
            for i, variable in enumerate(VARIABLES):
                w.writerow(
                    [
                        r.method,
                        r.size,
                        r.kind,
                        r.scene,
                        r.motion_kind,
                        variable,
                        r.metrics.mean[i],
                        r.metrics.variance[i],
                        r.metrics.pairs,
                        r.metrics.failures,
                        r.ms,
                    ]
                )

    def motions(ms: Iterable[Motion]) -> list[list[float | None]]:
        return [[_number(m.rotation_deg), _number(m.tx), _number(m.ty)] for m in ms]

    doc = {
        "methods": list(results.methods),
        "frames": results.frames,
        "notes": list(results.notes),
        "rows": [
            {
                "method": r.method,
                "size": r.size,
                "kind": r.kind,
                "scene": r.scene,
                "motion_kind": r.motion_kind,
                "pairs": r.metrics.pairs,
                "failures": r.metrics.failures,
                "ms": r.ms,
                **{
                    v: {"mean": _number(mean), "variance": _number(var)}
                    for v, mean, var in zip(VARIABLES, r.metrics.mean, r.metrics.variance)
                },
            }
            for r in rows
        ],
        "sequences": [
            {
                "scene": s.scene,
                "size": s.size,
                "kind": s.kind,
                "shape": list(s.shape),
                "inter": motions(s.inter),
                "absolute": motions(s.absolute),
                "runs": {
                    m: {
                        "estimates": motions(run.estimates),
                        "ok": (~run.failed).tolist(),
                        "reasons": [e.reason for e in run.estimates],
                        "ms": list(run.ms),
                    }
                    for m, run in s.runs.items()
                },
            }
            for s in results.sequences
        ],
    }
    paths["json"].write_text(json.dumps(doc, indent=1, allow_nan=False), encoding="utf-8")
    return paths


# --- figures -----------------------------------------------------------------------------------


def _figure(**kwargs: Any) -> Figure:
    from matplotlib.figure import Figure  # only the figures need matplotlib

    return Figure(**kwargs)


def plot_fig8(
    results: Results, out_dir: Path | str, scene: str, *, size: str | None = None, kind: str = "gait"
) -> Path:
    """The paper's Fig. 8 for one sequence: every method's inter-frame estimates against the
    ideal (left) and their errors, estimate − true (right), in rotation °, x px and y px.

    Parameters
    ----------
    results : Results
    out_dir : path
    scene : str
    size : str, optional
        ``"176x144"``, ``"native"``, ...; the first size run if omitted.
    kind : {"gait", "random"}

    Returns
    -------
    Path
        ``out_dir/fig8_<scene>_<size>.png``.
    """
    seqs = [s for s in results.sequences if s.scene == scene and s.kind == kind and size in (None, s.size)]
    if not seqs:
        raise ValueError(f"no {kind} sequence of scene {scene!r}" + (f" at {size}" if size else ""))
    seq = seqs[0]
    truth = np.array([[m.rotation_deg, m.tx, m.ty] for m in seq.inter])
    pairs = np.arange(1, len(truth) + 1)
    fig = _figure(figsize=(12, 10), layout="constrained")
    axes = fig.subplots(3, 2, sharex=True)
    from matplotlib import colormaps

    colours = [colormaps["tab20"](k) for k in range(20)]
    for row, label in enumerate(("rotation (°)", "x (px)", "y (px)")):
        axes[row, 0].plot(pairs, truth[:, row], "k--", linewidth=2.5, label="ideal", zorder=3)
        axes[row, 1].axhline(0.0, color="black", linestyle="--", linewidth=1.5)
        for i, (method, run) in enumerate(seq.runs.items()):
            est = np.array([[m.rotation_deg, m.tx, m.ty] for m in run.estimates])
            est[run.failed] = np.nan  # a failed pair is a gap
            style = {"color": colours[2 * i % 20 + 2 * i // 20 % 2], "marker": ".", "linewidth": 1, "label": method}
            axes[row, 0].plot(pairs, est[:, row], **style)
            axes[row, 1].plot(pairs, est[:, row] - truth[:, row], **style)
        axes[row, 0].set_ylabel(label)
        axes[row, 0].grid(alpha=0.3)
        axes[row, 1].grid(alpha=0.3)
    axes[0, 0].set_title("inter-frame estimate vs ideal")
    axes[0, 1].set_title("error (estimate − ideal)")
    for ax in axes[2]:
        ax.set_xlabel("frame pair k (k − 1 → k)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=6, fontsize="small")
    fig.suptitle(f"Fig. 8: {seq.kind} sequence of '{seq.scene}' at {seq.size} ({results.frames} frames)")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"fig8_{seq.scene}_{seq.size}.png"
    fig.savefig(path, dpi=100)
    return path


def plot_fig5(disparity: np.ndarray, out_path: Path | str, *, config: EstimatorConfig | None = None) -> Path:
    """The paper's Fig. 5 on one frame: type-1 fuzziness against type-2 ultrafuzziness, each
    curve with its local maxima (the thresholds) in red, and the two label images.

    Parameters
    ----------
    disparity : ndarray (H, W)
        A depth frame (see :func:`egocomp.segment`).
    out_path : path
        The PNG to write.
    config : EstimatorConfig, optional
        The other parameters (``kind`` is set to each of "type1" and "type2"); the defaults if omitted.

    Returns
    -------
    Path
    """
    from matplotlib import colormaps

    config = config or EstimatorConfig()
    fig = _figure(figsize=(11, 8), layout="constrained")
    axes = fig.subplots(2, 2)
    for col, (kind, name) in enumerate(
        (("type1", "type-1 fuzziness, eq. (7)"), ("type2", "type-2 ultrafuzziness, eq. (8)"))
    ):
        seg = segment(disparity, config=config.replace(fuzziness=kind))
        levels = np.arange(len(seg.curve))
        ax = axes[0, col]
        ax.plot(levels, seg.curve, color="tab:blue")
        ax.plot(seg.thresholds, seg.curve[seg.thresholds], "o", color="red", label="local maxima")
        ax.set_title(f"{name}: {len(seg.thresholds)} local maxima")
        ax.set_xlabel("gray level")
        ax.legend(loc="best")
        ax.grid(alpha=0.3)
        ax = axes[1, col]
        n = int(seg.labels.max())
        shown = np.where(seg.labels > 0, seg.labels.astype(np.float64), np.nan)
        ax.imshow(
            shown, cmap=colormaps["tab20"].with_extremes(bad="black"), interpolation="nearest", vmin=1, vmax=max(n, 2)
        )
        complete = sum(o.complete for o in seg.objects)
        ax.set_title(f"{kind}: {len(seg.objects)} objects ({complete} wholly in view)")
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle("Fig. 5: segmentation with type-1 and type-2 fuzzy sets")
    path = Path(out_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    return path
