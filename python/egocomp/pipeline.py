"""A whole recording stabilised: read it, estimate every frame's motion, smooth the trajectory,
warp every image and write the video and the motion files. ``egocomp stabilize`` runs it.

It reads the recording once, in a read-ahead thread, and runs a :class:`~egocomp.Stabilizer` in the
run's mode. A frame is warped as soon as the stabiliser has decided its correction, at most the
mode's latency later (at once in lock and causal modes), and its picture is held till then. Only
the static crop to the area every frame covers (``border_type="crop"``) reads the recording twice,
as it needs every frame's correction before the first warp.
"""

from __future__ import annotations

import dataclasses
import json
import math
import queue
import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import _arrays
from . import trajectory as paths
from .camera import Intrinsics
from .compensation import covering_zoom
from .config import EstimatorConfig
from .fidelity import psnr
from .io.motions import row as motion_row
from .io.recording import Frame, Recording
from .io.writers import MotionWriter, image_writer
from .motion import Failure, Motion
from .quality import Quality
from .stabilizer import BORDER_TYPES, StabilizedFrame, Stabilizer

__all__ = ["BORDERS", "Summary", "not_read", "report", "stabilize"]

# The borders a recording can take: the Stabilizer's, and "crop", the zoom that hides every
# frame's uncovered border (black beyond it).
BORDERS = (*BORDER_TYPES, "crop")
STAGES = ("read", "estimate", "warp", "write", "score")


@dataclass(frozen=True)
class Summary:
    """What a run did.

    Attributes
    ----------
    recording : str
        Where it was read from.
    frames_in, frames_out : int
        Frames read (every instant of the recording, good or bad) and written: always equal.
    not_estimated : dict of str to int
        Frames not estimated, by failure (``Failure`` names, lower case).
    ms_per_frame : float
        Wall time of the whole run a frame.
    stage_ms : dict of str to float
        Where that time went, a frame: reading, estimating, warping, encoding (``write``), and
        scoring the output (``score``: its path, ITF and borders). Reading, encoding and scoring
        run in threads of their own, beside the estimate and the warp, so on more than one core
        the stages add up to more than ``ms_per_frame``: each is its own thread's busy time (for
        ``read``, the wait for a frame the reader had not decoded yet).
    itf_before, itf_after : float or None
        ITF (dB) of the images as read and as written (over the area both frames of a pair cover),
        None for a recording of fewer than two frames, or a run not scored. A pair whose input
        images are identical (a repeated frame) is left out of both.
    repeated : int
        Pairs left out of the ITF as repeated frames.
    zoom : float
        The crop's zoom (1 without one): the cropping ratio is its inverse.
    quality : Quality or None
        The field's metrics of the output video (:mod:`egocomp.quality`): its stability score,
        residual shake, cropping ratio, distortion and uncovered share, with the path tracked in
        the output by KLT (``egocomp quality`` tracks by SIFT, as the field does); None for a
        recording of fewer than 13 frames, or a run not scored.
    mode : str
        The mode, as its :mod:`egocomp.trajectory` value.
    unreadable : list of str
        Each frame that could not be read: its name and why.
    rows : list of dict
        Each frame's row of the motion file (:data:`egocomp.io.motions.COLUMNS`).
    """

    recording: str
    frames_in: int
    frames_out: int
    not_estimated: dict[str, int]
    ms_per_frame: float
    stage_ms: dict[str, float]
    itf_before: float | None
    itf_after: float | None
    repeated: int
    zoom: float
    quality: Quality | None
    mode: str
    unreadable: list[str] = field(default_factory=list)
    rows: list[dict] = field(repr=False, default_factory=list)

    def to_json(self) -> str:
        """The summary as one JSON object, without the rows (they are the motion file's)."""
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "rows"}
        fields["quality"] = None if self.quality is None else self.quality.to_dict()
        return json.dumps({**fields, "exit_code": self.exit_code}, indent=1)

    @property
    def exit_code(self) -> int:
        """``egocomp stabilize``'s status: 0 if every frame was estimated, 1 if some were not."""
        return 1 if self.not_estimated else 0


@dataclass
class _Track:
    """One frame's result."""

    timestamp: float | None
    frame: StabilizedFrame
    warped: bool  # its image is compensated (not a frame passed through as it is)


class _Clock:
    """Wall time by stage, summed over the frames."""

    def __init__(self) -> None:
        self.ms = dict.fromkeys(STAGES, 0.0)
        self._t = time.perf_counter()

    def lap(self, stage: str) -> None:
        now = time.perf_counter()
        self.ms[stage] += (now - self._t) * 1e3
        self._t = now


def stabilize(
    recording: Recording,
    output: Path | str | None = None,
    *,
    motions: Path | str | Sequence[Path | str] = (),
    transforms: Path | str | None = None,
    mode: paths.Mode | None = None,
    border_type: str = "black",
    border_size: int = 0,
    crop_n_zoom: bool = False,
    config: EstimatorConfig | None = None,
    depth_intrinsics: Intrinsics | None = None,
    image_intrinsics: Intrinsics | None = None,
    intrinsics: Intrinsics | None = None,
    model: str = "in-plane",
    fps: float | None = None,
    progress: bool = False,
    score: bool = True,
) -> Summary:
    """Stabilise a recording and write what is asked.

    Every instant of the recording gives one output frame and one row: a frame whose depth or
    image could not be read is a row with ``ok`` false (``Failure.UNREADABLE_FRAME``, the file
    named in the reason) and its image as read (black if none), and the run goes on.

    Parameters
    ----------
    recording : Recording
        From :func:`egocomp.io.open_recording` or a reader.
    output : path, optional
        The stabilised video (``.mp4``, ``.mkv``, ``.mov``) or a folder of PNG frames (a path that
        ends in ``/``: :func:`egocomp.io.image_writer`). A recording without images gives its depth
        as gray nearness (brighter = nearer).
    motions : path or sequence of paths
        The per-frame motion files, each CSV (``.csv``) or JSON lines (``.jsonl``): the columns of
        :data:`egocomp.io.motions.COLUMNS`.
    transforms : path, optional
        A vid.stab transforms file, for ffmpeg's ``vidstabtransform``.
    mode : trajectory.Mode, optional
        How the virtual camera follows the real one (default :data:`DEFAULT_MODE`, the L1-optimal
        path inside a crop window of 80 % of each side: no black border).
    border_size, crop_n_zoom
        As for :class:`egocomp.Stabilizer`.
    border_type : {"black", "replicate", "reflect", "crop"}
        As for :class:`egocomp.Stabilizer`, or ``"crop"``: zoom about the centre just enough that
        no frame shows a border (at most :data:`egocomp.compensation.MAX_COVERING_ZOOM`), for a
        mode without a crop window of its own.
    config : EstimatorConfig, optional
        The estimator's (default: ``EstimatorConfig(depth_kind=recording.depth_kind)``).
    depth_intrinsics, image_intrinsics : Intrinsics, optional
        For images from another camera than the depth frames, as for the Stabilizer.
    intrinsics : Intrinsics, optional
        The depth camera's, for the 6-DoF estimate, as for the Stabilizer. With
        ``model="rotation"`` the recording's own (:attr:`Recording.intrinsics`) when not given.
    model : {"in-plane", "rotation"}
        What is smoothed and undone, as for the Stabilizer.
    fps : float, optional
        The video's frame rate (default: from the timestamps, else 30).
    progress : bool
        Show a progress bar (tqdm, on stderr).
    score : bool
        Score the output as it is written (the summary's ITF and :attr:`Summary.quality`); off,
        those are None and the run does not pay for the tracking, about a sixth of its time at
        640 × 480.

    Returns
    -------
    Summary

    Raises
    ------
    ValueError
        An option out of range, or images of another (H, W) than their depth frames without
        intrinsics (naming both).
    """
    mode = DEFAULT_MODE if mode is None else mode
    if not isinstance(mode, paths.Mode):
        raise TypeError(f"mode must be an egocomp.trajectory mode, got {type(mode).__name__}")
    if border_type not in BORDERS:
        raise ValueError(f"border_type must be one of {', '.join(map(repr, BORDERS))}, got {border_type!r}")
    crop = border_type == "crop"
    if crop and mode.crop_window is not None:
        raise ValueError(f"border_type 'crop' zooms a mode without a crop window; {mode!r} has its own")
    if crop and model == "rotation":
        raise ValueError(
            "border_type 'crop' zooms in-plane corrections; the rotation model crops with its mode's window"
        )
    if model == "rotation" and intrinsics is None:
        intrinsics = recording.intrinsics
        if intrinsics is None:
            raise ValueError(
                f"model 'rotation' needs the depth camera's intrinsics, and {recording.path} does not carry them: "
                "give them (--intrinsics FX,FY,CX,CY or a preset)"
            )
    tables = [motions] if isinstance(motions, (str, Path)) else list(motions)
    for name in tables:
        MotionWriter.is_json(name)
    stabilizer = Stabilizer(
        config if config is not None else EstimatorConfig(depth_kind=recording.depth_kind),
        mode=mode,
        border_type="black" if crop else border_type,
        border_size=0 if crop else border_size,
        crop_n_zoom=crop_n_zoom and not crop,
        depth_intrinsics=depth_intrinsics,
        image_intrinsics=image_intrinsics,
        intrinsics=intrinsics,
        model=model,
    )
    start = time.perf_counter()
    run = _Run(recording, stabilizer, progress, score)
    writer = None
    try:
        if output is not None:
            writer = image_writer(output, fps=fps or recording.frame_rate())
            run.encoder = _Behind(writer.write, "encode")
        if crop:
            # The zoom that hides every frame's border needs every frame's correction first.
            tracks = run.estimate(render=False)
            shape = (run.shape[0], run.shape[1])
            corrections = [t.frame.correction for t in tracks]
            if depth_intrinsics is not None and image_intrinsics is not None:
                seen = [c.to_camera(depth_intrinsics, image_intrinsics, shape) for c in corrections]
            else:
                seen = corrections
            zoom = covering_zoom([c for c, t in zip(seen, tracks) if t.warped], shape)
            run.warp(tracks, zoom)
        else:
            tracks = run.estimate(render=True)
            zoom = tracks[0].frame.zoom if tracks else 1.0
        rows = [motion_row(k, t.timestamp, t.frame) for k, t in enumerate(tracks)]
        run.close()
        if writer is not None:
            writer.close()
        for path in tables:
            with MotionWriter(path) as table:
                for row in rows:
                    table.write(row)
        if transforms is not None and tracks:
            from .io.vidstab import write_transforms

            motions_ = [t.frame.motion for t in tracks]
            shape = next((t.frame.cumulative.shape for t in tracks if t.frame.cumulative.shape != (0, 0)), (0, 0))
            write_transforms(transforms, motions_, shape)
    except BaseException:
        run.abort()
        if writer is not None:
            writer.abort()
        raise
    run.clock.lap("write")
    n = max(len(tracks), 1)
    failures = Counter(t.frame.motion.failure.name.lower() for t in tracks if t.frame.motion.failure is not None)
    before, after = run.quality.itf() if score else (None, None)
    scores = run.quality.quality(zoom) if score else None
    return Summary(
        recording.path,
        len(tracks),
        run.written,
        dict(sorted(failures.items())),
        (time.perf_counter() - start) * 1e3 / n,
        {stage: ms / n for stage, ms in run.stage_ms().items()},
        before,
        after,
        run.quality.repeated,
        zoom,
        scores,
        repr(mode),
        run.unreadable,
        rows,
    )


DEFAULT_MODE = paths.L1Path()
"""``egocomp stabilize``'s mode: the L1-optimal camera path inside a crop window of 80 % of each side
(:class:`egocomp.trajectory.L1Path`)."""


class _Run:
    """The passes over one recording, with their clock, their ITF and the video writer."""

    def __init__(self, recording: Recording, stabilizer: Stabilizer, progress: bool, score: bool) -> None:
        self.recording = recording
        self.stabilizer = stabilizer
        self.progress = progress
        self.clock = _Clock()
        self.quality = _Scores()
        self.picture = _Picture(recording.has_images)
        self.encoder: _Behind | None = None
        self.scorer = _Behind(self._score, "score") if score else None
        self.written = 0
        self.unreadable: list[str] = []
        self.shape: tuple[int, ...] = (0, 0)

    def _frames(self, what: str) -> Iterator[Frame]:
        frames: Iterator[Frame] = _read_ahead(iter(self.recording))
        if self.progress:
            from tqdm import tqdm

            # Shown only once a run has taken a second: a short one prints no bar.
            frames = iter(tqdm(frames, total=len(self.recording), desc=what, unit="frame", leave=False, delay=1.0))
        return frames

    def estimate(self, *, render: bool) -> list[_Track]:
        """The estimation pass. With ``render``, each frame is also warped and written as soon as the
        stabiliser decides its correction, its picture held till then."""
        tracks: list[_Track] = []
        pending: deque[tuple[float | None, np.ndarray | None, bool]] = deque()

        def take(result: StabilizedFrame | None) -> None:
            if result is None:
                return
            stamp, raw, shown = pending.popleft()
            warped = result.motion.failure not in _PASSED and shown
            tracks.append(_Track(stamp, result, warped))
            if render:
                self._emit(raw, result.correction if warped else None, result.zoom)

        for frame in self._frames("estimating"):
            self.clock.lap("read")
            raw = self.picture(frame)
            if raw is not None:
                self.shape = raw.shape
            pending.append((frame.timestamp, raw if render else None, raw is not None))
            if frame.error is not None or frame.depth is None:
                reason = frame.error or "no depth frame"
                self.unreadable.append(f"{frame.name}: {reason}")
                result = self.stabilizer.skip(reason=reason)
            else:
                image = frame.image
                registered = self.stabilizer.image_intrinsics is None
                if image is not None and registered and image.shape[:2] != frame.depth.shape:
                    raise ValueError(
                        f"{frame.name}: the images are {image.shape[1]}x{image.shape[0]} and the depth frames "
                        f"{frame.depth.shape[1]}x{frame.depth.shape[0]}: give both cameras' intrinsics, or "
                        "depth registered to the image"
                    )
                result = self.stabilizer.process(frame.depth, image, render=False)
            self.clock.lap("estimate")
            take(result)
        for result in self.stabilizer.finish():
            take(result)
        return tracks

    def warp(self, tracks: list[_Track], zoom: float | None) -> None:
        """The second pass: each frame read again, warped with its correction and written."""
        frames = self._frames("warping")
        for track in tracks:
            frame = next(frames)
            self.clock.lap("read")
            raw = self.picture(frame)
            self._emit(raw, track.frame.correction if track.warped else None, zoom)

    def _emit(self, raw: np.ndarray | None, fix: Motion | None, zoom: float | None) -> None:
        zoom = None if zoom == 1.0 else zoom
        out = self.stabilizer.render(raw, fix, zoom=zoom) if raw is not None and fix is not None else raw
        self.clock.lap("warp")
        if out is None:
            out = np.zeros(self.shape, np.uint8)  # an image that could not be read: black
        if self.encoder is not None:
            self.encoder.put(out)
        if self.scorer is not None:
            self.scorer.put(raw, out, fix, zoom)
        self.written += 1
        self.clock.lap("warp")  # handing the frame on waits only when a queue is full

    def _score(self, raw: np.ndarray | None, out: np.ndarray, fix: Motion | None, zoom: float | None) -> None:
        covered = self.stabilizer.coverage(raw.shape, fix, zoom=zoom) if raw is not None and fix is not None else None
        self.quality.add(raw, out, covered)

    def close(self) -> None:
        """Wait for the encoder and the scorer to finish."""
        for worker in (self.encoder, self.scorer):
            if worker is not None:
                worker.close()

    def abort(self) -> None:
        for worker in (self.encoder, self.scorer):
            if worker is not None:
                worker.abort()

    def stage_ms(self) -> dict[str, float]:
        """Each stage's time, summed over the frames: the main thread's, and the encoder's and
        the scorer's busy time."""
        ms = dict(self.clock.ms)
        ms["write"] += self.encoder.ms if self.encoder is not None else 0.0
        ms["score"] += self.scorer.ms if self.scorer is not None else 0.0
        return ms


# Frames whose images pass through as they are.
_PASSED = (Failure.UNREADABLE_FRAME, Failure.FRAME_MISMATCH)


READ_AHEAD = 4  # frames decoded ahead of the one being estimated
BEHIND = 4  # frames waiting to be encoded, or scored


class _Behind:
    """Work on each frame done in a thread of its own, up to :data:`BEHIND` frames behind the
    caller: encoding (x264) and scoring (OpenCV, NumPy) release the GIL, as the estimate and the
    warp do, so on two cores they overlap. ``ms`` is the thread's busy time. An exception in the
    work is raised at the next call, and no more work is done."""

    def __init__(self, work: Callable[..., None], name: str) -> None:
        self._work = work
        self._queue: queue.Queue[tuple[Any, ...] | None] = queue.Queue(BEHIND)
        self._error: BaseException | None = None
        self.ms = 0.0
        self._thread = threading.Thread(target=self._run, name=f"egocomp-{name}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while (item := self._queue.get()) is not None:
            if self._error is None:
                start = time.perf_counter()
                try:
                    self._work(*item)
                except BaseException as exc:  # handed to the caller, which raises it
                    self._error = exc
                self.ms += (time.perf_counter() - start) * 1e3

    def _raise(self) -> None:
        if self._error is not None:
            raise self._error

    def put(self, *item: Any) -> None:
        self._raise()
        self._queue.put(item)

    def close(self) -> None:
        """The rest of the work done; its exception raised."""
        self._stop()
        self._raise()

    def abort(self) -> None:
        """The rest of the work done, its exception dropped (the caller is raising its own)."""
        self._stop()

    def _stop(self) -> None:
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()


def _read_ahead(frames: Iterator[Frame]) -> Iterator[Frame]:
    """``frames``, read in a thread of their own up to :data:`READ_AHEAD` ahead: decoding a PNG or a
    video frame releases the GIL, as the estimate does, so on two cores the reading hides behind
    the estimating and the encoding. An exception in the reader is raised here, in order."""
    ready: queue.Queue[object] = queue.Queue(READ_AHEAD)
    end = object()
    stop = threading.Event()

    def read() -> None:
        try:
            for frame in frames:
                if stop.is_set():
                    return
                ready.put(frame)
            ready.put(end)
        except BaseException as exc:  # handed to the consumer, which raises it
            ready.put(exc)

    reader = threading.Thread(target=read, name="egocomp-read-ahead", daemon=True)
    reader.start()
    try:
        while (item := ready.get()) is not end:
            if isinstance(item, BaseException):
                raise item
            yield item  # type: ignore[misc]
    finally:
        stop.set()
        while reader.is_alive():  # let a reader blocked on a full queue finish
            try:
                ready.get_nowait()
            except queue.Empty:
                reader.join(0.01)


class _Picture:
    """The image a frame is shown by: its camera image, or, for a recording without images, its
    depth as 8-bit nearness (brighter = nearer) over the first frame's 1st–99th percentile."""

    def __init__(self, has_images: bool) -> None:
        self.has_images = has_images
        self.span: tuple[float, float] | None = None

    def __call__(self, frame: Frame) -> np.ndarray | None:
        if self.has_images:
            return frame.image
        depth = frame.depth
        if depth is None:
            return None
        values = depth.astype(np.float32)
        valid = np.isfinite(values) & (values != 0)
        if self.span is None and valid.any():
            lo, hi = np.percentile(values[valid], (1, 99))
            self.span = (float(lo), float(max(hi, lo + 1e-6)))
        if self.span is None:
            return np.zeros(depth.shape, np.uint8)
        lo, hi = self.span
        # Range is farther when larger; uint8 disparity is brighter when nearer already.
        near = (values - lo) if depth.dtype == np.uint8 else (hi - values)
        nearness = near / (hi - lo) * 254.0 + 1.0
        return np.where(valid, np.clip(nearness, 1, 255), 0).astype(np.uint8)


class _Scores:
    """The output's scores, frame by frame: ITF of the frames as read and as written, the camera
    path tracked in the output (:class:`egocomp.quality.PathTracker`, KLT), and the share of each
    frame its borders take."""

    def __init__(self) -> None:
        from .quality import PathTracker

        self.before: list[float] = []
        self.after: list[float] = []
        self.repeated = 0
        self.uncovered: list[float] = []
        self.path = PathTracker(tracker=SUMMARY_TRACKER)
        self._last: tuple[np.ndarray, np.ndarray, np.ndarray | None] | None = None

    def add(self, raw: np.ndarray | None, out: np.ndarray, covered: np.ndarray | None) -> None:
        gray = _arrays.gray(out, "the output image")
        self.path.add(gray)
        self.uncovered.append(0.0 if covered is None else 1.0 - float(covered.mean()))
        if raw is None:
            self._last = None
            return
        now = (_arrays.gray(raw, "the input image"), gray, covered)
        if self._last is not None and self._last[0].shape == now[0].shape and self._last[1].shape == now[1].shape:
            if np.array_equal(self._last[0], now[0]):
                # A repeated frame (a recorder that wrote one image twice): it is not a pair the
                # stabiliser can make steadier, and its infinite PSNR would swamp the mean.
                self.repeated += 1
                self._last = now
                return
            self.before.append(psnr(self._last[0], now[0]))
            masks = [m for m in (self._last[2], now[2]) if m is not None]  # None: all of it shows the image
            both = np.logical_and.reduce(masks) if masks else None
            # A frame pair with no border compares every pixel, without the mask's copy.
            self.after.append(psnr(self._last[1], now[1], None if both is None or both.all() else both))
        self._last = now

    def itf(self) -> tuple[float | None, float | None]:
        if not self.before:
            return None, None
        shared = [v for v in self.after if not math.isnan(v)]  # a pair that shares no pixel has no PSNR
        return float(np.mean(self.before)), float(np.mean(shared)) if shared else math.nan

    def quality(self, zoom: float) -> Quality | None:
        """The field's metrics of the output (:class:`egocomp.quality.Quality`), None for a
        recording too short to score. The input-to-output map of every frame is its correction
        and the zoom, a similarity: its cropping ratio is 1 / zoom and its distortion 1."""
        from .quality import MIN_PATH, path_quality

        homographies, shape = self.path.homographies, self.path.shape
        if len(homographies) < MIN_PATH or shape is None:
            return None
        _, after = self.itf()
        path = path_quality(homographies, shape=shape)
        return Quality(
            frames=len(self.uncovered),
            ss=path["ss"],
            ss_translation=path["ss_translation"],
            ss_rotation=path["ss_rotation"],
            ssd=path["ssd"],
            shake_px=path["shake_px"],
            shake_deg=path["shake_deg"],
            cropping_ratio=1.0 / zoom,
            distortion=1.0,
            uncovered=float(np.mean(self.uncovered)),
            itf=after,
            repeated=self.repeated,
            failed_pairs=int(self.path.failed.sum()),
        )


SUMMARY_TRACKER = "klt"  # a few ms a 640x480 frame; `egocomp quality` tracks by SIFT, as the field does


# The frames not read that egocomp stabilize names one by one; the rest are counted.
NOT_READ_SHOWN = 5


def not_read(summary: Summary, *, shown: int = NOT_READ_SHOWN) -> list[str]:
    """The frames not read as ``egocomp stabilize`` prints them on stderr, even with ``--quiet``:
    the first ``shown``, one a line, then how many more (each has its row in the motion file)."""
    lines = [f"not read: {line}" for line in summary.unreadable[:shown]]
    rest = len(summary.unreadable) - shown
    if rest > 0:
        lines.append(f"… and {rest} more not read; see --motions (their rows' failure is unreadable_frame)")
    return lines


def report(summary: Summary) -> str:
    """The summary as ``egocomp stabilize`` prints it (the frames not read are printed apart, on
    stderr, even with ``--quiet``: :func:`not_read`)."""
    lines = [f"{summary.recording}: {summary.frames_in} frames in, {summary.frames_out} out, {summary.mode}"]
    if summary.not_estimated:
        kinds = ", ".join(f"{n} {kind.replace('_', ' ')}" for kind, n in summary.not_estimated.items())
        lines.append(f"not estimated: {sum(summary.not_estimated.values())} ({kinds})")
    else:
        lines.append("not estimated: none")

    stages = ", ".join(f"{stage} {ms:.2f}" for stage, ms in summary.stage_ms.items())
    lines.append(f"{summary.ms_per_frame:.2f} ms a frame ({stages})")
    if summary.itf_before is not None and summary.itf_after is not None:
        lines.append(
            f"ITF {summary.itf_before:.2f} dB before, {summary.itf_after:.2f} dB after "
            f"({summary.itf_after - summary.itf_before:+.2f} dB)"
            + (f", {summary.repeated} repeated frames left out" if summary.repeated else "")
        )
    q = summary.quality
    if q is not None:
        lines.append(
            f"steadiness: SS {q.ss:.3f}, SSd {q.ssd:.3f}, shake {q.shake_px:.2f} px {q.shake_deg:.2f}°; "
            f"uncovered {100 * (q.uncovered or 0.0):.1f} % (tracked in the output by {SUMMARY_TRACKER.upper()})"
        )
    if summary.zoom != 1.0:
        lines.append(f"cropped: zoom {summary.zoom:.3f} (cropping ratio {1 / summary.zoom:.2f})")
    return "\n".join(lines)
