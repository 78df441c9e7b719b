"""Processing time per frame, the paper's Table 2, on this machine (``egocomp bench``).

The paper times its estimator on image sequences of 30 and 35 frames, each run 5 times, and
reports the minimum, maximum and average ms per frame of its MATLAB code (AMD 2.3 GHz) against
SIFT and ICP. :func:`run` does the same with gait sequences (:func:`egocomp.lab.evaluation.gait_sequence`)
of a shared Middlebury scene at each size: per frame k ≥ 1 it times (``time.perf_counter``) the
estimate of the motion from frame k − 1 to frame k and the compensation of frame k's gray image
(:func:`egocomp.compensate`, which the paper applies to the gray image). The images are made gray
(``cv2.COLOR_BGR2GRAY``) once, before any timing.

Each (sequence, run) gives a mean ms per frame; a row of the table is the minimum, maximum,
average and median of those means for one (size, thread setting, method), with the failures
(``ok=False`` or an exception) and the ratio of its median to egocomp's. The methods are
interleaved within a run (run 1: every method on every sequence, run 2: ...), so that machine
noise hits them alike, and each method has one untimed warm-up frame per size first. The methods
that run on two threads at once also have an untimed run of the same sequence just before each
timed run, so that both cores are awake when the timing starts (an idle core of the development
VM took milliseconds to wake).

Every thread setting runs in a child process of its own (``multiprocessing``'s "spawn"), started
with ``RAYON_NUM_THREADS``, ``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS`` and ``MKL_NUM_THREADS``
set to its thread count, since the core reads ``RAYON_NUM_THREADS`` when it first builds its
pool and the BLAS libraries read theirs when they load; the child also calls
``cv2.setNumThreads``. :func:`write` writes ``bench.json`` and ``bench.md``.

The methods are those of :mod:`egocomp.lab.methods` (:data:`egocomp.lab.methods.BENCH` by
default); each method's ``run`` says how a sequence is timed. ``"pairs"``: per frame, the method's
estimate and the compensation. ``"stream"`` (``"egocomp-stabilizer"``):
:meth:`egocomp.Stabilizer.process` on each frame with its gray image, which it compensates onto the
first frame; frame 0 starts the stream untimed. ``"sequence"`` (``"egocomp-sequence"``):
:func:`egocomp.estimate_sequence`, the pairs estimated in parallel, then each frame compensated;
its time per frame is the whole sequence's over its frames. ``"sequence-estimate"``
(``"egocomp-sequence-estimate"``): :func:`egocomp.estimate_sequence` alone, without the
compensation (the one row that is not estimate + compensate, for the sequence's own thread
scaling). ``"two-threads"`` (``"egocomp-2-python-threads"``): two Python threads each estimating
and compensating the whole sequence pair by pair, started together; the wall time over the two
threads' frames, so its ratio to egocomp is the throughput two threads give with the GIL released.
The NumPy reference (``"egocomp-reference"``, the stand-in for the paper's MATLAB) takes seconds a
pair at 640×480, so it has its own run count and times only the first pairs of each sequence
(:class:`Settings`).

The real rows (:class:`RealBench`) time what users feed: a real recording's uint16 range frames
(by default the shared data's hand-held Kinect clip ``tum_fr1_rpy``, 640×480, read with
:func:`egocomp.lab.real.load_recording`), at 640×480 and at 176×144 (``cv2.resize`` with
``cv2.INTER_NEAREST``, depth and gray alike, before any timing). Per consecutive pair, each method's
estimate and the compensation of the current gray image; egocomp depth only, on an
:class:`egocomp.Estimator` held over the stream as a user would hold one (a new one each run, so
each run is the stream from its start), ECC on the gray frames. A row is the median ms over every
pair of every run, with its ratio to egocomp's, in a child process of its own on one thread. The
methods take turns within a run (each run starts with the next method, so that none always
follows the same one), and each has an untimed warm-up of two pairs per size first. The
project's targets (:data:`REAL_TARGETS`) are reported against, met or not.

This module needs OpenCV, as :mod:`egocomp.lab.evaluation` does.
"""

from __future__ import annotations

import contextlib
import functools
import json
import math
import multiprocessing
import os
import platform
import statistics
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any, Optional

import cv2
import numpy as np

from .. import __version__, _arrays
from ..camera import PRESETS
from ..compensation import compensate
from ..config import EstimatorConfig
from ..data import data_dir as shared_data_dir
from ..estimator import Estimator, estimate_sequence
from ..motion import Motion
from ..stabilizer import Stabilizer
from . import evaluation, real
from . import methods as registry
from .evaluation import SR4000, Size, size_label
from .real import Camera

QUICK_METHODS = ("egocomp", "egocomp-sequence", "sift-disparity")
SIZES: tuple[Size, ...] = (SR4000, (640, 480))
FRAMES = (30, 35)  # the paper's Table 2 sequences
QUICK_FRAMES = (4, 5)
THREADS = ("1", "all")
RUNS = 5
REFERENCE_RUNS = 1
REFERENCE_PAIRS = 3  # the reference takes 5–12 s a frame at 640×480 (reference.components)
# The environment variables a thread setting fixes in its child (read when each library starts).
THREAD_ENV = ("RAYON_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
# The paper's Table 2: minimum, maximum, average ms (MATLAB, AMD 2.3 GHz).
PAPER_TABLE2 = {"Proposed": (151, 160, 156), "SIFT": (363, 381, 370), "ICP": (1472, 1525, 1490)}
# The real rows: the shared clip (in the shared data directory), its sizes and methods.
REAL_CLIP = "tum_fr1_rpy"
AUTO = "auto"  # Settings.real: the shared clip when the shared data has it
REAL_SIZES: tuple[tuple[int, int], ...] = ((640, 480), SR4000)
REAL_METHODS = (
    "egocomp",
    "egocomp-image",
    "egocomp-seed",
    "ecc",
    "egocomp-6dof",
    "egocomp-6dof-image",
    "odometry-depth",
    "odometry-rgbd",
)
# The real rows' methods that estimate the camera's 6-DoF motion (egocomp.lab.real.needs_camera)
# run with the recording's intrinsics, or with those of the shared clip's camera.
REAL_CLIP_CAMERA = "tum-fr1"
QUICK_REAL_PAIRS = 3
# The project's speed targets on the real clip, reported against (never asserted): (size, method,
# what, bound, against): a method's median ms a pair at most the bound, or a peer's median over
# the method ``against``'s at least it.
REAL_TARGETS: tuple[tuple[str, str, str, float, str], ...] = (
    ("640x480", "egocomp", "ms", 3.0, ""),
    ("176x144", "egocomp", "ms", 0.8, ""),
    ("640x480", "egocomp-image", "ms", 4.0, ""),
    ("176x144", "egocomp-image", "ms", 1.2, ""),
    ("640x480", "ecc", "ratio", 6.0, "egocomp"),
    ("176x144", "ecc", "ratio", 3.0, "egocomp"),
    ("640x480", "egocomp-6dof", "ms", 5.0, ""),
    ("640x480", "egocomp-6dof-image", "ms", 9.0, ""),
    ("640x480", "odometry-depth", "ratio", 10.0, "egocomp-6dof"),
    ("640x480", "odometry-rgbd", "ratio", 10.0, "egocomp-6dof-image"),
)


def thread_count(threads: str) -> int:
    """The threads of a setting: ``"all"`` is ``os.cpu_count()``, else a positive integer."""
    if threads == "all":
        return os.cpu_count() or 1
    if threads.isdigit() and int(threads) >= 1:
        return int(threads)
    raise ValueError(f"a thread setting is 'all' or a positive integer, got {threads!r}")


def _positive(name: str, value: object, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return value


@dataclass(frozen=True)
class Settings:
    """What :func:`run` measures; construction raises ``ValueError`` naming a bad value.

    Attributes
    ----------
    scene : str
        A shared Middlebury scene (:func:`egocomp.lab.evaluation.scene_names`).
    sizes : tuple of (W, H) or None
        Frame sizes; None is the scene's native size.
    threads : tuple of str
        Thread settings: ``"1"`` (one thread everywhere), ``"all"`` (every core) or a count.
    methods : tuple of str
        Of :data:`egocomp.lab.methods.METHODS` (aliases resolved).
    frames : tuple of int
        The sequences' lengths, one gait sequence each.
    runs : int
        Runs of each sequence.
    reference_runs : int
        Runs of ``"egocomp-reference"`` (the first ones).
    reference_pairs : int
        ``"egocomp-reference"`` times only the first this many frames (pairs) of each sequence; 0 = all.
    data_dir : str, optional
        The shared data directory; ``$EGOCOMP_DATA`` if None (:func:`egocomp.data.data_dir`).
    real : str or None
        The recording of the real rows (a folder :func:`egocomp.lab.real.load_recording` reads);
        ``"auto"`` (the default) is the shared data's ``tum_fr1_rpy`` when it is there, and no
        real rows when it is not; None is no real rows. Construction resolves ``"auto"``.
    real_sizes : tuple of (W, H)
        The sizes of the real rows (nearest-neighbour from the recording's).
    real_methods : tuple of str
        Of the methods estimated pair by pair (:data:`egocomp.lab.methods.EVALUATION`), and the
        6-DoF odometries (:data:`egocomp.lab.real.ODOMETRY`, :data:`egocomp.lab.real.SIX_DOF`),
        which run when the camera is known (``real_camera``).
    real_camera : egocomp.lab.real.Camera, optional
        The real recording's depth camera for the 6-DoF odometries; None: the recording's own, and
        for the shared clip its Kinect's (:data:`REAL_CLIP_CAMERA`). Construction fills that in.
    real_pairs : int
        The real rows time the first this many consecutive pairs of the recording; 0 = all.
    """

    scene: str = "reindeer"
    sizes: tuple[Size, ...] = SIZES
    threads: tuple[str, ...] = THREADS
    methods: tuple[str, ...] = registry.BENCH
    frames: tuple[int, ...] = FRAMES
    runs: int = RUNS
    reference_runs: int = REFERENCE_RUNS
    reference_pairs: int = REFERENCE_PAIRS
    data_dir: Optional[str] = None
    real: Optional[str] = AUTO
    real_sizes: tuple[tuple[int, int], ...] = REAL_SIZES
    real_methods: tuple[str, ...] = REAL_METHODS
    real_pairs: int = 0
    real_camera: Optional[Camera] = None

    def __post_init__(self) -> None:
        def dedup(values: Iterable) -> tuple:
            return tuple(dict.fromkeys(values))

        object.__setattr__(self, "sizes", dedup(self.sizes))
        object.__setattr__(self, "threads", dedup(str(t).strip().lower() for t in self.threads))
        object.__setattr__(self, "methods", registry.resolve(self.methods))
        object.__setattr__(self, "frames", dedup(self.frames))
        object.__setattr__(self, "real_sizes", dedup(self.real_sizes))
        object.__setattr__(self, "real_methods", real.resolve(self.real_methods))
        if self.data_dir is not None:
            object.__setattr__(self, "data_dir", str(self.data_dir))
        for name in ("sizes", "threads", "methods", "frames", "real_sizes", "real_methods"):
            if not getattr(self, name):
                raise ValueError(f"{name} must not be empty")
        for size in self.sizes:
            if size is not None:
                evaluation.parse_size(size_label(size))  # the same checks as a size given as text
        for size in self.real_sizes:
            if size is None:
                raise ValueError("real_sizes are WxH sizes, got 'native'")
            evaluation.parse_size(size_label(size))
        for m in self.real_methods:
            if not real.needs_camera(m) and not registry.get(m).per_pair:
                raise ValueError(
                    f"real_methods: {m!r} is not estimated pair by pair; the real rows take "
                    f"{', '.join(registry.EVALUATION)}"
                )
        for t in self.threads:
            thread_count(t)
        for n in self.frames:
            _positive("frames", n, 2)
        _positive("runs", self.runs, 1)
        _positive("reference_runs", self.reference_runs, 1)
        _positive("reference_pairs", self.reference_pairs, 0)
        _positive("real_pairs", self.real_pairs, 0)
        scenes = evaluation.scene_names(data_dir=self.data_dir)
        if self.scene not in scenes:
            raise ValueError(f"unknown scene {self.scene!r}; the shared scenes are {', '.join(scenes)}")
        object.__setattr__(self, "real", self._real_dir())
        clip = shared_data_dir(self.data_dir) / REAL_CLIP
        if self.real_camera is None and self.real is not None and Path(self.real).resolve() == clip.resolve():
            known = PRESETS[REAL_CLIP_CAMERA]
            object.__setattr__(self, "real_camera", Camera(known.fx, known.fy, known.cx, known.cy))
        if self.real_camera is not None and not isinstance(self.real_camera, Camera):
            raise TypeError(f"real_camera must be an egocomp.lab.real.Camera, got {type(self.real_camera).__name__}")

    def _real_dir(self) -> Optional[str]:
        """``real`` resolved: ``"auto"`` to the shared clip or None; a folder that must exist."""
        if self.real is None:
            return None
        if self.real == AUTO:
            clip = shared_data_dir(self.data_dir) / REAL_CLIP
            return str(clip) if clip.is_dir() else None
        if not isinstance(self.real, (str, os.PathLike)) or not Path(self.real).is_dir():
            raise ValueError(f"real must be a recording's folder, {AUTO!r} or None, got {self.real!r}")
        return str(self.real)

    @classmethod
    def quick(cls, **changes: object) -> Settings:
        """A few seconds' worth (for tests): 176×144, 1 run, sequences of 4 and 5 frames,
        :data:`QUICK_METHODS`, and the real rows on the first :data:`QUICK_REAL_PAIRS` pairs;
        ``changes`` override any field."""
        fields: dict[str, object] = {
            "sizes": (SR4000,),
            "runs": 1,
            "frames": QUICK_FRAMES,
            "methods": QUICK_METHODS,
            "real_pairs": QUICK_REAL_PAIRS,
            **changes,
        }
        return cls(**fields)  # type: ignore[arg-type]

    def runs_of(self, method: str) -> int:
        """Runs of a method: ``reference_runs`` for the reference, ``runs`` otherwise."""
        return self.reference_runs if method == "egocomp-reference" else self.runs

    def pairs_of(self, method: str, frames: int) -> int:
        """Frames timed of a sequence of ``frames`` (frame 0 has nothing to estimate)."""
        if method == "egocomp-reference" and self.reference_pairs:
            return min(self.reference_pairs, frames - 1)
        return frames - 1


# --- results -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Sample:
    """One method over one sequence in one run.

    Attributes
    ----------
    size, threads, method : str
    frames : int
        The sequence's length.
    run : int
        From 1.
    mean_ms : float
        Mean wall time per frame (estimate + compensate).
    pairs : int
        Frames timed.
    failures : int
        Of those, the pairs whose estimate raised or was not ``ok``.
    """

    size: str
    threads: str
    method: str
    frames: int
    run: int
    mean_ms: float
    pairs: int
    failures: int


@dataclass(frozen=True)
class Row:
    """One line of Table 2: one (size, thread setting, method) over its samples.

    Attributes
    ----------
    size, threads, method : str
    n_threads : int
    runs : int
        Runs of each sequence.
    samples : tuple of Sample
        One per (sequence, run).
    min_ms, max_ms, average_ms, median_ms : float
        Of the samples' mean ms per frame.
    ratio : float or None
        ``median_ms`` over egocomp's at the same size and threads (None without egocomp).
    failures, pairs : int
        Summed over the samples.
    """

    size: str
    threads: str
    n_threads: int
    method: str
    runs: int
    samples: tuple[Sample, ...]
    min_ms: float
    max_ms: float
    average_ms: float
    median_ms: float
    ratio: Optional[float]
    failures: int
    pairs: int


@dataclass(frozen=True)
class RealSample:
    """One method over the real clip at one size in one run: each pair's ms (estimate +
    compensate) and the pairs not estimated."""

    size: str
    method: str
    run: int
    ms: tuple[float, ...]
    failures: int


@dataclass(frozen=True)
class RealRow:
    """One (size, method) of the real rows.

    Attributes
    ----------
    size, method : str
    runs : int
    pairs : int
        Consecutive pairs timed a run.
    median_ms, mean_ms, p90_ms : float
        Over every pair of every run.
    run_medians_ms : tuple of float
        Each run's median.
    ratio : float or None
        ``median_ms`` over egocomp's at the same size (None without egocomp).
    failures : int
        Pairs not estimated, summed over the runs (``runs × pairs`` timed in all).
    """

    size: str
    method: str
    runs: int
    pairs: int
    median_ms: float
    mean_ms: float
    p90_ms: float
    run_medians_ms: tuple[float, ...]
    ratio: Optional[float]
    failures: int


@dataclass(frozen=True)
class RealBench:
    """The real rows: the recording, what its process saw, and a row per size and method.

    Attributes
    ----------
    recording : str
        The recording's folder name.
    path : str
    frames : int
        Frames read (pairs timed + 1).
    native : str
        The recording's own size, WxH.
    child : dict
        As :attr:`Bench.children`'s, for the one-thread process that timed it.
    rows : tuple of RealRow
        By size, then method, in the order of the settings.
    left_out : dict of str to str
        The methods of the settings that did not run, and why (a 6-DoF odometry without the
        camera's intrinsics, or without its library).
    """

    recording: str
    path: str
    frames: int
    native: str
    child: dict
    rows: tuple[RealRow, ...]
    left_out: dict[str, str] = field(default_factory=dict)

    def targets(self) -> list[dict]:
        """The project's targets (:data:`REAL_TARGETS`) against the rows measured: each with
        ``size``, ``method``, ``what`` (``"ms"``: the method's median ms a pair at most ``target``;
        ``"ratio"``: the method's median over that of the method ``against`` at least ``target``),
        ``measured``, ``met``
        and ``paper_ms``: for an egocomp ms target at a size the default estimates unhalved, the
        median of ``egocomp-seed`` there (the paper's stages the default makes, and the
        compensation, without the alignment), else None."""
        by = {(r.size, r.method): r for r in self.rows}
        out = []
        for size, method, what, bound, against in REAL_TARGETS:
            r = by.get((size, method))
            base = by.get((size, against))
            if r is None or (what == "ratio" and base is None):
                continue
            measured = r.median_ms if what == "ms" else r.median_ms / base.median_ms  # type: ignore[union-attr]
            met = measured <= bound if what == "ms" else measured >= bound
            seed = by.get((size, "egocomp-seed"))
            paper = seed.median_ms if what == "ms" and seed is not None and _unhalved(size) else None
            out.append(
                {
                    "size": size,
                    "method": method,
                    "what": what,
                    "target": bound,
                    "against": against,
                    "measured": measured,
                    "met": met,
                    "paper_ms": paper,
                }
            )
        return out


def _unhalved(size: str) -> bool:
    """Whether the default configuration estimates a frame of ``size`` ("WxH") at its own size, as
    ``egocomp-seed`` (``max_pixels=0``) does."""
    size_wh = evaluation.parse_size(size)
    assert size_wh is not None
    w, h = size_wh
    max_pixels = EstimatorConfig().max_pixels
    return max_pixels == 0 or w * h <= max_pixels


@dataclass(frozen=True)
class Bench:
    """What :func:`run` measured.

    Attributes
    ----------
    settings : Settings
    machine : dict
        CPU, cores and versions.
    children : tuple of dict
        Per thread setting, what its process saw: the thread environment variables,
        ``cv2.getNumThreads()`` and its threads at the end (``/proc/self/task``).
    rows : tuple of Row
        By size, thread setting and method, in the order of the settings.
    seconds : float
        Wall time.
    real : RealBench or None
        The real rows (None when ``settings.real`` is None).
    """

    settings: Settings
    machine: dict
    children: tuple[dict, ...]
    rows: tuple[Row, ...]
    seconds: float
    real: Optional[RealBench] = None

    def speedups(self) -> list[dict]:
        """For egocomp, egocomp-sequence and egocomp-sequence-estimate at each size: the 1-thread
        median over each other setting's (how much faster it is; > 1 is faster). Empty without a
        ``"1"`` setting."""
        by = {(r.size, r.threads, r.method): r for r in self.rows}
        out = []
        for r in self.rows:
            one = by.get((r.size, "1", r.method))
            if (
                r.method in ("egocomp", "egocomp-sequence", "egocomp-sequence-estimate")
                and r.threads != "1"
                and one is not None
            ):
                out.append(
                    {
                        "size": r.size,
                        "method": r.method,
                        "threads": r.threads,
                        "n_threads": r.n_threads,
                        "speedup": one.median_ms / r.median_ms,
                    }
                )
        return out


def _row(samples: Sequence[Sample], *, n_threads: int, runs: int, egocomp_median: float | None) -> Row:
    means = [s.mean_ms for s in samples]
    median = statistics.median(means)
    first = samples[0]
    return Row(
        first.size,
        first.threads,
        n_threads,
        first.method,
        runs,
        tuple(samples),
        min(means),
        max(means),
        statistics.fmean(means),
        median,
        None if egocomp_median is None else median / egocomp_median,
        sum(s.failures for s in samples),
        sum(s.pairs for s in samples),
    )


# --- the child process -------------------------------------------------------------------------


@dataclass(frozen=True)
class _Task:
    settings: Settings
    threads: str
    n_threads: int
    progress: bool
    part: str = "scene"  # or "real": the real rows


def _usable(m: Motion | None, shape: tuple[int, int]) -> tuple[Motion, bool]:
    """The motion to compensate with (the identity for a failure) and whether the estimate failed."""
    if m is None or not (m.ok and math.isfinite(m.rotation_deg + m.tx + m.ty)):
        return Motion.identity(shape), True
    return m, False


def _pair(
    name: str,
    prev_depth: np.ndarray,
    curr_depth: np.ndarray,
    prev_gray: np.ndarray,
    curr_gray: np.ndarray,
    estimator: Estimator | None,
) -> bool:
    """Estimate a pair with ``egocomp.lab.methods.estimate(name, ...)`` (on the stream's
    ``estimator``, for the Rust core), then compensate the current gray image with it; whether the
    estimate failed."""
    return _compensated(
        lambda: registry.estimate(name, prev_depth, curr_depth, prev_gray, curr_gray, estimator=estimator),
        prev_depth.shape,
        curr_gray,
    )


def _compensated(estimate: Callable[[], Optional[Motion]], shape: tuple[int, int], gray: np.ndarray) -> bool:
    """Run ``estimate``, then compensate ``gray`` with its motion (the identity where it failed or
    raised); whether it failed."""
    try:
        est = estimate()
    except Exception:  # a failure to count, whatever it was
        est = None
    motion, failed = _usable(est, shape)
    compensate(gray, motion)
    return failed


def _frame(
    name: str, depths: Sequence[np.ndarray], grays: Sequence[np.ndarray], k: int, estimator: Estimator | None
) -> bool:
    """:func:`_pair` on pair k − 1 → k of a sequence."""
    return _pair(name, depths[k - 1], depths[k], grays[k - 1], grays[k], estimator)


def _time(method: str, depths: Sequence[np.ndarray], grays: Sequence[np.ndarray]) -> tuple[float, int]:
    """One method over frames 1.. of a sequence, driven as its ``run`` says: (mean ms per frame,
    failures)."""
    shape = depths[0].shape
    run = registry.get(method).run
    failures, total = 0, 0.0
    if run in (registry.SEQUENCE, registry.SEQUENCE_ESTIMATE):
        start = time.perf_counter()
        try:
            motions: list[Motion | None] = list(estimate_sequence(depths, config=registry.config(method)))
        except Exception:  # a failure to count, whatever it was
            motions = [None] * (len(depths) - 1)
        for k, m in enumerate(motions, 1):
            motion, failed = _usable(m, shape)
            if run == registry.SEQUENCE:
                compensate(grays[k], motion)
            failures += failed
        total = time.perf_counter() - start
    elif run == registry.STREAM:
        stabilizer = Stabilizer(registry.config(method), mode="lock")
        stabilizer.process(depths[0], grays[0])
        for k in range(1, len(depths)):
            start = time.perf_counter()
            frame = stabilizer.process(depths[k], grays[k])
            total += time.perf_counter() - start
            assert frame is not None  # lock mode has no latency
            failures += not frame.ok
    elif run == registry.TWO_THREADS:
        # Two Python threads each take every pair, started together; the core releases the GIL while
        # it computes, so they overlap. Their frames are twice the sequence's.
        failed_at = [[False] * (len(depths) - 1) for _ in range(2)]
        ready = threading.Barrier(3)

        def work(mine: list[bool]) -> None:
            estimator = registry.estimator(method)
            ready.wait()
            for k in range(1, len(depths)):
                mine[k - 1] = _frame(method, depths, grays, k, estimator)

        workers = [threading.Thread(target=work, args=(mine,)) for mine in failed_at]
        for t in workers:
            t.start()
        ready.wait()
        start = time.perf_counter()
        for t in workers:
            t.join()
        total = (time.perf_counter() - start) / 2
        failures = sum(a or b for a, b in zip(*failed_at))
    else:
        estimator = registry.estimator(method)
        for k in range(1, len(depths)):
            start = time.perf_counter()
            failures += _frame(method, depths, grays, k, estimator)
            total += time.perf_counter() - start
    return total * 1e3 / (len(depths) - 1), failures


def _measure(task: _Task) -> tuple[dict, list[Sample]]:
    """Every size, run, sequence and method of one thread setting, in this process."""
    s = task.settings
    cv2.setNumThreads(task.n_threads)
    disparity, image = evaluation.load_scene(s.scene, data_dir=s.data_dir)
    rounds = max(s.runs_of(m) for m in s.methods)
    total = sum(s.pairs_of(m, n) * s.runs_of(m) for m in s.methods for n in s.frames) * len(s.sizes)
    bar = evaluation._Progress(total, enabled=task.progress)
    samples = []
    for size in s.sizes:
        label = size_label(size)
        seqs = []
        for n in s.frames:
            seq = evaluation.gait_sequence(disparity, image, frames=n, size=size, scene=s.scene)
            seqs.append((n, seq.depths, [_arrays.gray(img, f"{n}'s image") for img in seq.images]))
        for m in s.methods:  # warm-up: lazy initialisation (the core's pool, OpenCV) is not timed
            _time(m, seqs[0][1][:3], seqs[0][2][:3])
        for r in range(1, rounds + 1):
            for n, depths, grays in seqs:
                for m in s.methods:
                    if r > s.runs_of(m):
                        continue
                    pairs = s.pairs_of(m, n)
                    if registry.get(m).parallel:
                        # On the development VM a core left idle for 20 ms or more takes milliseconds
                        # to wake, and a 176×144 sequence ran at one thread's speed after such a pause
                        # (0.19–0.20 ms a pair on 2 threads against 0.10 back to back): an untimed run
                        # of the same sequence first.
                        _time(m, depths[: pairs + 1], grays[: pairs + 1])
                    mean_ms, failures = _time(m, depths[: pairs + 1], grays[: pairs + 1])
                    samples.append(Sample(label, task.threads, m, n, r, mean_ms, pairs, failures))
                    bar.step(pairs, f"thr {task.threads} {label} run {r}/{rounds} {m}")
    return _seen(task), samples


def _nearest(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``image`` at ``size`` (W, H), nearest-neighbour (itself at its own size)."""
    if (image.shape[1], image.shape[0]) == tuple(size):
        return image
    return cv2.resize(image, tuple(size), interpolation=cv2.INTER_NEAREST)


def _real_pass(
    method: str, depths: Sequence[np.ndarray], grays: Sequence[np.ndarray], camera: Optional[Camera]
) -> tuple[list[float], int]:
    """One method over the consecutive pairs of the real frames, as a user's stream: (each pair's
    ms, failures). egocomp's methods run on one estimator held over the whole pass, a 6-DoF
    odometry on the ``camera`` (:func:`egocomp.lab.real.camera_stream`); a baseline that reads
    depth gets it as 8-bit nearness (:func:`egocomp.lab.real.nearness_u8`, untimed, as ``egocomp
    evaluate --real`` does)."""
    ms, failures = [], 0
    if real.needs_camera(method):
        assert camera is not None  # _measure_real leaves the method out without one
        stream = real.camera_stream(method, camera)
        for k in range(1, len(depths)):
            start = time.perf_counter()
            failures += _compensated(
                functools.partial(stream, depths[k - 1], depths[k], grays[k - 1], grays[k]), depths[k].shape, grays[k]
            )
            ms.append((time.perf_counter() - start) * 1e3)
        return ms, failures
    estimator = registry.estimator(method)
    baseline = registry.get(method).estimator == "baseline"
    for k in range(1, len(depths)):
        prev, curr = depths[k - 1], depths[k]
        if baseline:
            prev, curr = real.nearness_u8(prev, curr)
        start = time.perf_counter()
        failures += _pair(method, prev, curr, grays[k - 1], grays[k], estimator)
        ms.append((time.perf_counter() - start) * 1e3)
    return ms, failures


def _camera_at(camera: Camera, native: tuple[int, int], size: tuple[int, int]) -> Camera:
    """``camera`` for its frames resized from ``native`` to ``size`` (W, H): the focal lengths
    scaled, the principal point moved with the pixel centres."""
    sx, sy = size[0] / native[0], size[1] / native[1]
    return Camera(
        camera.fx * sx, camera.fy * sy, (camera.cx + 0.5) * sx - 0.5, (camera.cy + 0.5) * sy - 0.5, camera.depth_scale
    )


def _seen(task: _Task) -> dict:
    """What a child saw of its thread setting."""
    tasks = Path("/proc/self/task")
    return {
        "threads": task.threads,
        "n_threads": task.n_threads,
        "pid": os.getpid(),
        "env": {k: os.environ.get(k) for k in THREAD_ENV},
        "cv2_threads": cv2.getNumThreads(),
        "process_threads": len(list(tasks.iterdir())) if tasks.is_dir() else None,
    }


def _measure_real(task: _Task) -> tuple[dict, dict, list[RealSample]]:
    """The real rows, in this process: (what it saw, the recording's name, path, frames and
    size, the samples). Each size's frames are resized before any timing; per size, one untimed
    warm-up pass of two pairs per method, then the runs, the methods taking turns."""
    s = task.settings
    assert s.real is not None
    cv2.setNumThreads(task.n_threads)
    rec = real.load_recording(s.real, frames=s.real_pairs + 1 if s.real_pairs else None)
    if len(rec.depth) < 2:
        raise ValueError(f"the recording {s.real} has {len(rec.depth)} frames: the real rows need 2 or more")
    if rec.depth[0].dtype != np.uint16:
        raise ValueError(f"the recording {s.real} has {rec.depth[0].dtype} depth, not uint16 range")
    pairs = len(rec.depth) - 1
    h, w = rec.depth[0].shape
    camera = s.real_camera if s.real_camera is not None else rec.camera
    left_out = {m: why for m in s.real_methods if (why := real.left_out(m, camera)) is not None}
    methods = tuple(m for m in s.real_methods if m not in left_out)
    bar = evaluation._Progress(pairs * s.runs * len(methods) * len(s.real_sizes), enabled=task.progress)
    samples = []
    for size in s.real_sizes:
        label = size_label(size)
        depths = [_nearest(d, size) for d in rec.depth]
        grays = [_nearest(g, size) for g in rec.gray]
        sized = None if camera is None else _camera_at(camera, (w, h), size)
        for m in methods:  # warm-up: lazy initialisation (the core's pool, OpenCV) is not timed
            _real_pass(m, depths[:3], grays[:3], sized)
        for r in range(1, s.runs + 1):
            turn = (r - 1) % len(methods)
            for m in methods[turn:] + methods[:turn]:
                ms, failures = _real_pass(m, depths, grays, sized)
                samples.append(RealSample(label, m, r, tuple(ms), failures))
                bar.step(pairs, f"real {label} run {r}/{s.runs} {m}")
    info = {
        "recording": rec.name,
        "path": s.real,
        "frames": len(rec.depth),
        "native": f"{w}x{h}",
        "left_out": left_out,
    }
    return _seen(task), info, samples


def _child(task: _Task, conn: Connection) -> None:
    """The child's entry: send ``("ok", what it measured)`` or ``("error", traceback)``."""
    try:
        conn.send(("ok", _measure_real(task) if task.part == "real" else _measure(task)))
    except BaseException:
        conn.send(("error", traceback.format_exc()))
    finally:
        conn.close()


@contextlib.contextmanager
def _environ(changes: dict[str, str]) -> Iterator[None]:
    """``os.environ`` with ``changes`` within the block (a spawned child inherits it at start)."""
    saved = {k: os.environ.get(k) for k in changes}
    os.environ.update(changes)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _what(task: _Task) -> str:
    return "the real rows" if task.part == "real" else f"thread setting {task.threads!r}"


def _in_child(task: _Task) -> Any:
    ctx = multiprocessing.get_context("spawn")
    receive, send = ctx.Pipe(duplex=False)
    name = f"egocomp-bench-{'real' if task.part == 'real' else task.threads}"
    process = ctx.Process(target=_child, args=(task, send), name=name)
    with _environ({k: str(task.n_threads) for k in THREAD_ENV}):
        process.start()
    send.close()
    try:
        status, payload = receive.recv()
    except EOFError:
        process.join()
        raise RuntimeError(f"the benchmark process of {_what(task)} died (exit code {process.exitcode})") from None
    finally:
        receive.close()
    process.join()
    if status != "ok":
        raise RuntimeError(f"the benchmark process of {_what(task)} failed:\n{payload}")
    return payload


# --- running -----------------------------------------------------------------------------------


def _cpu_model() -> str:
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace").splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def machine() -> dict:
    """The CPU model (``/proc/cpuinfo`` or ``platform.processor()``), cores and versions."""
    return {
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "opencv": cv2.__version__,
        "egocomp": __version__,
    }


def run(settings: Settings | None = None, *, progress: bool = True) -> Bench:
    """Measure Table 2: every thread setting in a child process of its own, one after the other;
    then the real rows (``settings.real``) in a one-thread child of their own.

    Parameters
    ----------
    settings : Settings, optional
        ``Settings()`` (the full benchmark) if omitted.
    progress : bool
        A progress bar on stderr (written by each child).

    Returns
    -------
    Bench

    Raises
    ------
    RuntimeError
        A child process failed (with its traceback) or died.
    """
    s = Settings() if settings is None else settings
    start = time.perf_counter()
    children, rows = [], []
    for threads in s.threads:
        n_threads = thread_count(threads)
        seen, samples = _in_child(_Task(s, threads, n_threads, progress))
        children.append(seen)
        for size in s.sizes:
            label = size_label(size)
            by_method = {m: [x for x in samples if (x.size, x.method) == (label, m)] for m in s.methods}
            ego = statistics.median(x.mean_ms for x in by_method["egocomp"]) if "egocomp" in by_method else None
            rows += [_row(by_method[m], n_threads=n_threads, runs=s.runs_of(m), egocomp_median=ego) for m in s.methods]
    order = {size_label(size): i for i, size in enumerate(s.sizes)}
    rows.sort(key=lambda r: order[r.size])  # by size, then thread setting and method as run (a stable sort)
    real_bench = None
    if s.real is not None:
        seen, info, real_samples = _in_child(_Task(s, "1", 1, progress, part="real"))
        real_bench = _real_bench(s, seen, info, real_samples)
    return Bench(s, machine(), tuple(children), tuple(rows), time.perf_counter() - start, real_bench)


def _real_bench(s: Settings, seen: dict, info: dict, samples: Sequence[RealSample]) -> RealBench:
    rows = []
    for size in s.real_sizes:
        label = size_label(size)
        ran = [m for m in s.real_methods if m not in info["left_out"]]
        by = {m: [x for x in samples if (x.size, x.method) == (label, m)] for m in ran}
        every = {m: [v for x in xs for v in x.ms] for m, xs in by.items()}
        ego = statistics.median(every["egocomp"]) if "egocomp" in every else None
        for m, xs in by.items():
            ms = every[m]
            median = statistics.median(ms)
            rows.append(
                RealRow(
                    label,
                    m,
                    len(xs),
                    len(xs[0].ms),
                    median,
                    statistics.fmean(ms),
                    float(np.percentile(ms, 90)),
                    tuple(statistics.median(x.ms) for x in xs),
                    None if ego is None else median / ego,
                    sum(x.failures for x in xs),
                )
            )
    return RealBench(
        info["recording"], info["path"], info["frames"], info["native"], seen, tuple(rows), info["left_out"]
    )


# --- writers -----------------------------------------------------------------------------------


def _threads_text(threads: str, n_threads: int) -> str:
    if threads == "all":
        return f"all cores ({n_threads} thread{'s' * (n_threads != 1)})"
    return f"{n_threads} thread{'s' * (n_threads != 1)}"


def _ms(v: float) -> str:
    """Three significant figures (at least): 0.312, 4.85, 61.9, 1234."""
    return f"{v:.3f}" if v < 1 else f"{v:.2f}" if v < 10 else f"{v:.1f}" if v < 1000 else f"{v:.0f}"


def markdown(bench: Bench) -> str:
    """Table 2 in Markdown, one per size × thread setting, then notes, the real rows
    (:func:`real_markdown`) and the paper's Table 2."""
    s = bench.settings
    frames = " and ".join(str(n) for n in s.frames)
    out = []
    groups = dict.fromkeys((r.size, r.threads, r.n_threads) for r in bench.rows)
    for size, threads, n_threads in groups:
        out += [
            f"### Table 2 — ms per frame at {size}, {_threads_text(threads, n_threads)} "
            f"('{s.scene}', gait sequences of {frames} frames)",
            "",
            "| method | runs | min | max | average | median ms/frame | × egocomp | failures |",
            "|---|--:|--:|--:|--:|--:|--:|--:|",
        ]
        for r in bench.rows:
            if (r.size, r.threads) == (size, threads):
                ratio = "–" if r.ratio is None else f"{r.ratio:.2f}"
                out.append(
                    f"| {r.method} | {r.runs} | {_ms(r.min_ms)} | {_ms(r.max_ms)} | {_ms(r.average_ms)} | "
                    f"{_ms(r.median_ms)} | {ratio} | {r.failures}/{r.pairs} |"
                )
        out.append("")
    notes = [
        f"- Per frame k ≥ 1: estimate the motion from frame k − 1 to frame k, then compensate frame k's gray image "
        f"(egocomp.compensate), timed with time.perf_counter. Min/max/average/median are over the mean ms per "
        f"frame of each (sequence, run), {len(s.frames)} sequences a run. Methods interleaved within each run; "
        "one untimed warm-up frame per method and size, and an untimed run of the same sequence just before "
        "each timed run of the methods that use two threads (egocomp-sequence, egocomp-sequence-estimate, "
        "egocomp-2-python-threads), so that both cores are awake when it starts.",
        "- runs = runs of each sequence; failures = pairs not estimated (ok=False or an exception) / pairs timed.",
        "- × egocomp = the median over egocomp's median at the same size and threads.",
    ]
    if "egocomp-stabilizer" in s.methods:
        notes.append(
            "- egocomp-stabilizer: egocomp.Stabilizer.process(depth, gray) frame by frame (the gray image "
            "compensated onto the first frame); frame 0 starts the stream, untimed."
        )
    if "egocomp-sequence" in s.methods:
        notes.append(
            "- egocomp-sequence: egocomp.estimate_sequence over the whole sequence (the pairs in "
            "parallel), then each frame compensated; the total over the frames."
        )
    if "egocomp-sequence-estimate" in s.methods:
        notes.append(
            "- egocomp-sequence-estimate: egocomp.estimate_sequence alone, without compensating (the one "
            "row that is not estimate + compensate); the total over the frames."
        )
    if "egocomp-2-python-threads" in s.methods:
        notes.append(
            "- egocomp-2-python-threads: two Python threads, started together, each calling "
            "egocomp.estimate_motion and compensate on every pair; the wall time over both threads' "
            "frames."
        )
        by = {(r.size, r.threads, r.method): r for r in bench.rows}
        for (size, threads, method), r in by.items():
            one = by.get((size, threads, "egocomp"))
            if method == "egocomp-2-python-threads" and one is not None:
                notes.append(
                    f"- At {size}, {_threads_text(threads, r.n_threads)}: two Python threads give "
                    f"{one.median_ms / r.median_ms:.2f}× one thread's throughput."
                )
    if "egocomp-reference" in s.methods:
        pairs = f"the first {s.reference_pairs} frames" if s.reference_pairs else "every frame"
        notes.append(
            f"- egocomp-reference (NumPy, the stand-in for the paper's MATLAB): {s.reference_runs} "
            f"run{'s' * (s.reference_runs != 1)}, timed on {pairs} of each sequence."
        )
    for sp in bench.speedups():
        notes.append(
            f"- {sp['method']} at {sp['size']}: {_threads_text(sp['threads'], sp['n_threads'])} is "
            f"{sp['speedup']:.2f}× the 1-thread throughput (1-thread median / its median)."
        )
    mc = bench.machine
    notes.append(
        f"- Machine: {mc['cpu']}, {mc['cores']} cores; Python {mc['python']}, NumPy {mc['numpy']}, "
        f"OpenCV {mc['opencv']}, egocomp {mc['egocomp']}. Wall time {bench.seconds:.0f} s."
    )
    paper = [
        "### The paper's Table 2, for context (MATLAB, AMD 2.3 GHz: a different machine and language)",
        "",
        "| method | min | max | average ms |",
        "|---|--:|--:|--:|",
    ]
    paper += [f"| {name} | {lo} | {hi} | {avg} |" for name, (lo, hi, avg) in PAPER_TABLE2.items()]
    paper += ["", "Sequences of 30 and 35 frames, each run 5 times (SR4000, 176×144)."]
    return "\n".join(out + ["Notes:", "", *notes, "", *real_markdown(bench), *paper, ""])


def _target_text(t: dict) -> str:
    if t["what"] == "ms":
        paper = (
            ""
            if t["paper_ms"] is None
            else f" (the paper's stages it makes and the compensation, egocomp-seed: {_ms(t['paper_ms'])} ms)"
        )
        return (
            f"{t['method']} ≤ {t['target']:g} ms a pair at {t['size']}: {_ms(t['measured'])} ms, "
            f"{'met' if t['met'] else 'not met'}{paper}"
        )
    return (
        f"{t['method']} ≥ {t['target']:g}× {t['against']}'s time at {t['size']}: {t['measured']:.2f}×, "
        f"{'met' if t['met'] else 'not met'}"
    )


def real_markdown(bench: Bench) -> list[str]:
    """The real rows' table, the targets against them and their notes (no lines without them)."""
    rb = bench.real
    if rb is None:
        return []
    pairs = rb.frames - 1
    runs = bench.settings.runs
    out = [
        f"### Real clip — ms a pair, 1 thread ('{rb.recording}', {rb.native} uint16 range, "
        f"{pairs} consecutive pairs, {runs} run{'s' * (runs != 1)})",
        "",
        "| size | method | runs | median ms/pair | mean | p90 | run medians | × egocomp | failures |",
        "|---|---|--:|--:|--:|--:|--:|--:|--:|",
    ]
    for r in rb.rows:
        ratio = "–" if r.ratio is None else f"{r.ratio:.2f}"
        spread = f"{_ms(min(r.run_medians_ms))}–{_ms(max(r.run_medians_ms))}"
        out.append(
            f"| {r.size} | {r.method} | {r.runs} | {_ms(r.median_ms)} | {_ms(r.mean_ms)} | {_ms(r.p90_ms)} | "
            f"{spread} | {ratio} | {r.failures}/{r.runs * r.pairs} |"
        )
    out.append("")
    targets = rb.targets()
    if targets:
        out += ["The project's targets, against these medians (reported, not enforced):", ""]
        out += [f"- {_target_text(t)}." for t in targets]
        out.append("")
    if rb.left_out:
        out += [*(f"- {m} did not run: {why}." for m, why in rb.left_out.items()), ""]
    out += [
        "Notes on the real clip:",
        "",
        f"- {rb.path}: depth and gray frames as egocomp.lab.real.load_recording reads them, resized to each size "
        "with cv2.resize(..., cv2.INTER_NEAREST) before any timing (the recording's own size is not resized).",
        "- Per consecutive pair: the method's estimate, then egocomp.compensate of the current gray image, timed "
        "with time.perf_counter. egocomp's methods read the depth only (uint16 range) and run on one "
        "egocomp.Estimator held over the clip, as a user's stream would (a new one each run); ecc reads the "
        "gray frames; the 6-DoF odometries (egocomp's and OpenCV's) take the depth camera's intrinsics, scaled "
        "to each size. One process, one thread (RAYON_NUM_THREADS=1, cv2.setNumThreads(1)).",
        "- median, mean and p90 are over every pair of every run; run medians = the smallest and largest run's "
        "median; × egocomp = the median over egocomp's at the same size; failures = pairs not estimated (ok=False "
        "or an exception; compensated with the identity) / pairs timed.",
        "- The methods take turns within each run, each run starting with the next one; an untimed warm-up of "
        "two pairs per method and size first.",
        "",
    ]
    return out


def to_json(bench: Bench) -> dict:
    """``bench.json``'s document: the machine, the settings, what each child saw, the rows (with
    every sample's mean), the speed-ups, and the real rows (``"real"``: the recording, its child,
    its rows with each run's median, and the targets; null without them)."""
    s = bench.settings
    settings = {
        **asdict(s),
        "sizes": [size_label(v) for v in s.sizes],
        "real_sizes": [size_label(v) for v in s.real_sizes],
        "runs_per_method": {m: s.runs_of(m) for m in s.methods},
    }
    rows = []
    for r in bench.rows:
        row = {k: v for k, v in asdict(r).items() if k != "samples"}
        row["per_run"] = [
            {"frames": x.frames, "run": x.run, "mean_ms": x.mean_ms, "pairs": x.pairs, "failures": x.failures}
            for x in r.samples
        ]
        rows.append(row)
    rb = bench.real
    return {
        "machine": bench.machine,
        "settings": settings,
        "children": list(bench.children),
        "rows": rows,
        "speedups": bench.speedups(),
        "real": None if rb is None else {**asdict(rb), "targets": rb.targets()},
        "seconds": bench.seconds,
        "paper_table2_ms": {k: dict(zip(("min", "max", "average"), v)) for k, v in PAPER_TABLE2.items()},
    }


def write(bench: Bench, out_dir: Path | str) -> dict[str, Path]:
    """Write ``bench.json`` and ``bench.md`` to ``out_dir``.

    Returns
    -------
    dict of str to Path
        ``{"json": ..., "md": ...}``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / "bench.json", "md": out / "bench.md"}
    paths["json"].write_text(json.dumps(to_json(bench), indent=1, allow_nan=False), encoding="utf-8")
    paths["md"].write_text(markdown(bench), encoding="utf-8")
    return paths
