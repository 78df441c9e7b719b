"""egocomp's stabilisation beside its peers': one recording, every method, the same metrics.

``python -m egocomp.lab.stabilization --out DIR [--recording PATH] [--quick] [--repeats N] [--intrinsics K]``
runs, on one recording (by default the shared real clip, ``tum_fr1_rpy`` in
:func:`egocomp.data.data_dir`):

- the raw video, the recording's images as :func:`egocomp.lab.peers.raw_video` writes them
  (lossless), which the peers read and every output is scored against;
- that video changed only as the outputs' scoring sees them (:data:`MEASUREMENTS`): encoded as
  the outputs are, zoomed by the default crop's zoom, and both, which show what the measurement
  alone moves;
- ``egocomp stabilize`` in each of :data:`EGOCOMP_RUNS` (and, given ``--intrinsics``, of
  :data:`ROTATION_RUNS`), as a command of its own (it reads the recording itself and writes H.264);
- each of :data:`egocomp.lab.peers.PEERS` on the raw video;
- given ``--intrinsics``, on a recording with poses, each of :data:`TRUTH_RUNS`: the mode's
  corrections of the ground truth's own in-plane motions, rendered as egocomp renders, which show
  what the path and the measurement leave when the estimates have no error.

Every output is scored by :func:`egocomp.quality.score` against the raw video (the SIFT tracker,
the field's); when an output gives fewer frames than the rest (VidGear drops its window's), every
output is scored once more over the input frames they all show (:func:`shared_span`), and on
those frames its shake is also averaged over every window of two seconds
(:func:`egocomp.quality.windowed_shake`). Each
method's time is the wall time of its whole run (the process, reading, every pass and the
encoding) over the input's frames, the median of ``--repeats`` runs; the runs take turns, so
that a shared machine's load falls on every method alike, and only their ratios mean much. It
writes ``stabilization.json`` (every row, its runs' times and its scores) and
``stabilization.md`` (the table).
"""

from __future__ import annotations

import argparse
import itertools
import json
import shutil
import statistics
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..camera import Intrinsics
from ..cli import parse_intrinsics
from ..compensation import compensate
from ..data import data_dir
from ..io import Recording, VideoWriter, open_recording
from ..io.files import VideoFrames
from ..motion import Motion
from ..quality import MIN_PATH, path_quality, score, track, windowed_shake
from ..trajectory import L1Path, Mode, live
from . import groundtruth, peers
from .real import Camera, load_recording, metres

__all__ = [
    "COLUMNS",
    "EGOCOMP_RUNS",
    "MEASUREMENTS",
    "QUICK_FRAMES",
    "QUICK_SCORED",
    "ROTATION_RUNS",
    "Row",
    "TRUTH_RUNS",
    "main",
    "markdown",
    "run",
    "shared_span",
    "spread",
]

# egocomp's rows: a name, and the extra arguments of `egocomp stabilize RECORDING -o OUT -q`.
EGOCOMP_RUNS: dict[str, list[str]] = {
    "egocomp default (L1 path, crop 0.8)": [],
    "egocomp --mode live (receding horizon, 0.5 s)": ["--mode", "live"],
    "egocomp --mode smooth --causal --crop 0.8 (no latency)": ["--mode", "smooth", "--causal", "--crop", "0.8"],
    "egocomp --mode smooth (centred Gaussian, radius 25)": ["--mode", "smooth"],
    "egocomp --mode lock --reanchor 0.3": ["--mode", "lock", "--reanchor", "0.3"],
}
# With --intrinsics, the rotation model's rows too (each then given `--intrinsics VALUE`).
ROTATION_RUNS: dict[str, list[str]] = {
    "egocomp --model rotation (L1 path, crop 0.8)": ["--model", "rotation"],
    "egocomp --mode live --model rotation": ["--mode", "live", "--model", "rotation"],
}
# With --intrinsics, on a recording with poses: these modes' corrections of the ground truth's own
# in-plane motions (at the images' instants), rendered as `egocomp stabilize` renders its own.
TRUTH_RUNS: dict[str, Mode] = {
    "the ground truth's motions, L1 path (crop 0.8)": L1Path(),
    "the ground truth's motions, --mode live": live(),
}
# --quick: the recording's first frames (VidGear gives all but 25 of them, vidstab needs more than
# 30), and the first frames of each output scored (a score needs 13).
QUICK_FRAMES = 40
QUICK_SCORED = 20
# The windows the shake is also averaged over (quality.windowed_shake), in seconds; --quick's fit
# its short outputs.
WINDOW_SECONDS = 2.0
QUICK_WINDOW_SECONDS = 0.4
RAW = "raw (unstabilised)"
# The zoom of the default path's crop window, which every output of it shows.
MEASURED_ZOOM = 1.0 / float(L1Path().crop)
# The raw video changed only as the outputs' measurement sees them (see _measurement_videos).
MEASUREMENTS = (
    "raw, encoded as the outputs are",
    f"raw, zoomed {MEASURED_ZOOM:g}× (the default crop's zoom)",
    f"raw, zoomed {MEASURED_ZOOM:g}× and encoded",
)
# The rows whose frames are encoded again to show how far the measurement alone moves (Row.encodings):
# ENCODINGS times, each after ENCODING_PIXELS pixels a frame (of 921 600 values at 640x480) are changed
# by one level, which no one can see; --quick's encodings.
ENCODED_ROWS = (
    RAW,
    "egocomp default (L1 path, crop 0.8)",
    "egocomp --mode live (receding horizon, 0.5 s)",
    "vid.stab defaults",
    "VidGear",
)
ENCODINGS = 5
QUICK_ENCODINGS = 2
ENCODING_PIXELS = 40
# The table's columns: a heading, and the Quality field with its format (None: the time).
COLUMNS: tuple[tuple[str, str | None, str], ...] = (
    ("SS", "ss", ".3f"),
    ("SSd", "ssd", ".3f"),
    ("shake px", "shake_px", ".2f"),
    ("shake °", "shake_deg", ".2f"),
    ("CR", "cropping_ratio", ".3f"),
    ("distortion", "distortion", ".3f"),
    ("uncovered", "uncovered", ".3f"),
    ("ITF", "itf", ".2f"),
    ("ms a frame", None, ".1f"),
)


@dataclass
class Row:
    """One method on the recording.

    Attributes
    ----------
    method : str
        Its name.
    kind : {"raw", "measurement", "truth", "egocomp", "peer"}
        What it is: a measurement row is the raw video changed only as the outputs' scoring sees
        them (:data:`MEASUREMENTS`), a truth row the raw video stabilised with the ground truth's
        motions (:data:`TRUTH_RUNS`).
    settings : str
        How it was run: the command, or the peer's call.
    frames_in, frames_out : int
        The input's frames and the output's.
    first : int
        The input frame that output frame 0 shows.
    ms : list of float
        Each run's wall ms a frame (none for the raw video).
    quality : dict or None
        :meth:`egocomp.quality.Quality.to_dict` of the output against the raw video; None if the
        method failed or its output could not be scored.
    shared : dict or None
        The same over :func:`shared_span`, the input frames every scored output shows, when some
        output shows fewer than all: a peer that drops frames is then also compared on the same
        stretch of the recording as the rest.
    encodings : dict or None
        For the rows of :data:`ENCODED_ROWS`: the residual shake of the frames of :attr:`shared`
        (else of :attr:`quality`), each time they are encoded again as the outputs are after a few
        pixels change by one level (:func:`_encodings`): ``shake_px`` and ``shake_deg``, one value an
        encoding. How far they spread is how far the measurement alone moves a score.
    windows : dict or None
        The residual shake over every window of a fixed duration
        (:func:`egocomp.quality.windowed_shake`) of those frames (the shared stretch, else the
        scored output): ``frames`` a window, ``shake_px`` and ``shake_deg``; None if the method was
        not scored or its frames are fewer than a window.
    error : str or None
        Why it failed, or why it was not scored.
    note : str or None
        What else its run said (an exit status, frames not estimated).
    """

    method: str
    kind: str
    settings: str
    frames_in: int
    frames_out: int = 0
    first: int = 0
    ms: list[float] = field(default_factory=list)
    quality: dict[str, Any] | None = None
    shared: dict[str, Any] | None = None
    windows: dict[str, Any] | None = None
    encodings: dict[str, list[float]] | None = None
    error: str | None = None
    note: str | None = None

    @property
    def ms_per_frame(self) -> float | None:
        """The median of :attr:`ms`, None without a run."""
        return statistics.median(self.ms) if self.ms else None


def _egocomp() -> list[str]:
    """The ``egocomp`` command: the console script beside this interpreter, or on PATH."""
    beside = Path(sys.executable).with_name("egocomp")
    found = str(beside) if beside.exists() else shutil.which("egocomp")
    if found is None:
        raise FileNotFoundError(f"no egocomp command beside {sys.executable} or on PATH: pip install '.[io]'")
    return [found]


def _egocomp_run(extra: list[str], recording: str, output: Path, frames_in: int) -> tuple[float, str | None]:
    """Run ``egocomp stabilize`` as a whole command: its ms a frame, and a note if some frames were
    not estimated. A ``RuntimeError`` with its message if it failed."""
    output.unlink(missing_ok=True)
    start = time.perf_counter()
    done = subprocess.run(
        [*_egocomp(), "stabilize", recording, "-o", str(output), "-q", *extra], capture_output=True, text=True
    )
    seconds = time.perf_counter() - start
    if done.returncode not in (0, 1) or not output.is_file():
        lines = done.stderr.strip().splitlines()
        raise RuntimeError(f"exit status {done.returncode}: {lines[-1] if lines else 'no message'}")
    note = "exit status 1: some frames not estimated" if done.returncode == 1 else None
    return 1000 * seconds / frames_in, note


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name).strip("_")


def _quick_stack(recording: Recording, path: Path, frames: int) -> Path:
    """The recording's first ``frames`` frames as a ``.npz`` stack, which egocomp stabilize reads."""
    depth, image, stamps = [], [], []
    for k, frame in enumerate(recording):
        if k == frames:
            break
        if frame.depth is None or frame.image is None:
            raise ValueError(f"frame {k} of {recording.path} cannot be read: {frame.error}")
        depth.append(frame.depth)
        image.append(frame.image)
        stamps.append(frame.timestamp)
    if all(t is not None for t in stamps):
        np.savez(path, depth=np.stack(depth), image=np.stack(image), timestamp=np.asarray(stamps, dtype=np.float64))
    else:
        np.savez(path, depth=np.stack(depth), image=np.stack(image))
    return path


def run(
    recording: Path | str,
    out: Path | str,
    *,
    repeats: int = 1,
    max_frames: int | None = None,
    scored_frames: int | None = None,
    intrinsics: str | None = None,
    window: float = WINDOW_SECONDS,
    encodings: int = ENCODINGS,
) -> tuple[list[Row], dict[str, Any]]:
    """Every method on one recording, timed ``repeats`` times in turn and scored once.

    Parameters
    ----------
    recording : str or Path
        Anything :func:`egocomp.io.open_recording` opens, with images.
    out : str or Path
        The folder for the raw video and the outputs (``videos/``).
    repeats : int
        Timed runs of each method, at least 1.
    max_frames : int, optional
        Only the recording's first frames (copied into ``out`` as a ``.npz`` stack).
    scored_frames : int, optional
        Score only each output's first frames (at least 13).
    intrinsics : str, optional
        ``egocomp stabilize --intrinsics``'s value (FX,FY,CX,CY or a preset): the rows of
        :data:`ROTATION_RUNS` run with it, and on a recording with poses the rows of
        :data:`TRUTH_RUNS` are made with it.
    window : float
        The duration, in seconds, of the windows of :attr:`Row.windows`.
    encodings : int
        The encodings of :attr:`Row.encodings` (0: none).

    Returns
    -------
    rows : list of Row
        The raw video, :data:`MEASUREMENTS` (and :data:`TRUTH_RUNS`), then :data:`EGOCOMP_RUNS`
        (and :data:`ROTATION_RUNS`), then :data:`~egocomp.lab.peers.PEERS`.
    about : dict
        The recording, its frames, size and frame rate, the raw video's encoding and the outputs',
        the repeats.
    """
    if repeats < 1:
        raise ValueError(f"repeats must be at least 1, got {repeats}")
    camera = parse_intrinsics(intrinsics, "intrinsics")
    out = Path(out)
    videos = out / "videos"
    videos.mkdir(parents=True, exist_ok=True)
    source = open_recording(recording)
    original = recording
    if max_frames is not None:
        recording = _quick_stack(source, out / "first-frames.npz", max_frames)
        source = open_recording(recording)
    fps = source.frame_rate()
    raw = out / f"raw{peers.RAW_SUFFIX}"
    frames = peers.raw_video(source, raw, fps=fps)
    first_image = next(iter(VideoFrames(raw))).image
    assert first_image is not None  # raw_video wrote every frame
    h, w = first_image.shape[:2]

    rows = [Row(RAW, "raw", peers.RAW_VIDEO, frames, frames)]
    outputs: dict[str, Path] = {}
    for name, (settings, path) in _measurement_videos(raw, videos, fps).items():
        rows.append(Row(name, "measurement", settings, frames, frames))
        outputs[name] = path
    if camera is not None:
        for name, (settings, path) in _truth_videos(original, raw, videos, fps, camera, frames).items():
            rows.append(Row(name, "truth", settings, frames, frames))
            outputs[name] = path
    runs = dict(EGOCOMP_RUNS)
    if intrinsics is not None:
        runs.update({name: [*extra, "--intrinsics", intrinsics] for name, extra in ROTATION_RUNS.items()})
    for name, extra in runs.items():
        command = " ".join(["egocomp stabilize RECORDING -o OUT.mp4 -q", *extra])
        rows.append(Row(name, "egocomp", command, frames))
    for peer in peers.PEERS.values():
        rows.append(Row(peer.name, "peer", peer.settings, frames))
    for _ in range(repeats):
        for row in rows:
            if row.kind in ("raw", "measurement", "truth") or row.error is not None:
                continue
            try:
                if row.kind == "egocomp":
                    output = videos / f"{_slug(row.method)}.mp4"
                    ms, row.note = _egocomp_run(runs[row.method], str(recording), output, frames)
                    row.frames_out, row.first = len(VideoFrames(output)), 0
                else:
                    peer = peers.PEERS[row.method]
                    result = peer.run(raw, videos / f"{_slug(row.method)}{peer.suffix}")
                    output, ms, row.frames_out, row.first = (
                        result.output,
                        result.ms_per_frame,
                        result.frames_out,
                        result.first,
                    )
            except (RuntimeError, ValueError, OSError) as exc:  # peers.PeerError is a RuntimeError
                row.error, row.ms = str(exc), []
                continue
            outputs[row.method] = output
            row.ms.append(ms)
    for row in rows:
        if row.error is not None:
            continue
        video = raw if row.kind == "raw" else outputs[row.method]
        aligned = row.first == 0 and row.frames_out == frames
        # An output that lacks frames is scored against the input frames it shows.
        reference = raw if aligned else _images(raw, row.first, row.frames_out)
        try:
            row.quality = score(video, input=reference, tracker="sift", max_frames=scored_frames).to_dict()
        except ValueError as exc:
            row.error = f"not scored: {exc}"
    span = shared_span(rows, scored_frames)
    stretch = None if span is None else _images(raw, span[0], span[1] - span[0])
    length = max(MIN_PATH, round(window * fps))
    for row in rows:
        if row.quality is None:
            continue
        video = raw if row.kind == "raw" else outputs[row.method]
        if span is None:
            shown = _images(video, 0, row.frames_out if scored_frames is None else min(row.frames_out, scored_frames))
        else:
            shown = _images(video, span[0] - row.first, span[1] - span[0])
            row.shared = score(shown, input=stretch, tracker="sift").to_dict()
        if len(shown) > length:
            px, deg = windowed_shake(track(shown, tracker="sift"), length, shape=shown[0].shape[:2])
            row.windows = {"frames": length + 1, "shake_px": px, "shake_deg": deg}
        if encodings and row.method in ENCODED_ROWS:
            row.encodings = _encodings(shown, encodings, videos / "encoding.mp4", fps)
    about = {
        "recording": str(recording),
        "frames": frames,
        "size": f"{w}x{h}",
        "fps": fps,
        "raw_video": rows[0].settings,
        "output_video": peers.OUTPUT_VIDEO,
        "repeats": repeats,
        "tracker": "sift",
        "scored_frames": scored_frames,
        "intrinsics": intrinsics,
        "window_seconds": window,
        "encodings": encodings,
        "encoding_pixels": ENCODING_PIXELS,
        "versions": _versions(),
    }
    return rows, about


def _measurement_videos(raw: Path, videos: Path, fps: float) -> dict[str, tuple[str, Path]]:
    """The raw video as each of :data:`MEASUREMENTS`, by name: its settings and its path.

    Encoded as the outputs are (:data:`egocomp.lab.peers.OUTPUT_VIDEO`), zoomed about its centre by
    :data:`MEASURED_ZOOM` (one fixed map for every frame, which adds no motion; lossless), and
    both. None of them is steadier or shakier than the raw video, so what they score beyond it is
    the measurement's own doing: the encoding's noise and the zoom's magnification of the frames the
    tracker reads."""
    frames = [f.image for f in VideoFrames(raw) if f.image is not None]
    zoomed = [compensate(f, Motion.identity(f.shape[:2]), zoom=MEASURED_ZOOM) for f in frames]
    zoom = f"egocomp.compensate(frame, Motion.identity(), zoom={MEASURED_ZOOM:g})"
    out: dict[str, tuple[str, Path]] = {}
    for name, images, encoded, settings in (
        (MEASUREMENTS[0], frames, True, peers.OUTPUT_VIDEO),
        (MEASUREMENTS[1], zoomed, False, f"{zoom}, {peers.RAW_VIDEO}"),
        (MEASUREMENTS[2], zoomed, True, f"{zoom}, {peers.OUTPUT_VIDEO}"),
    ):
        if encoded:
            path = videos / f"{_slug(name)}.mp4"
            with VideoWriter(path, fps=fps, crf=peers.CRF) as writer:
                for image in images:
                    writer.write(image)
        else:
            path = videos / f"{_slug(name)}{peers.RAW_SUFFIX}"
            peers.raw_video(images, path, fps=fps)
        out[name] = (settings, path)
    return out


def _truth_videos(
    recording: Path | str, raw: Path, videos: Path, fps: float, camera: Intrinsics, frames: int
) -> dict[str, tuple[str, Path]]:
    """The raw video stabilised by each of :data:`TRUTH_RUNS` from the recording's ground truth, by
    name: its settings and its path; none if the recording has no poses or no depth scale.

    Each pair's motion is its true in-plane motion at the images' instants
    (:func:`egocomp.lab.groundtruth.truths`, with the depth ``camera``), composed into each
    frame's cumulative motion; the mode's smoother makes the corrections, and each frame is
    compensated through its crop window's zoom and encoded as the outputs are."""
    scale = open_recording(recording).depth_scale
    source = load_recording(recording, frames=frames)
    if source.truth is None or scale is None:
        return {}
    if len(source.depth) != frames:
        raise ValueError(f"{recording}: {len(source.depth)} frames have depth and an image, the raw video has {frames}")
    depth_camera = Camera(camera.fx, camera.fy, camera.cx, camera.cy, scale)
    pairs = [(k, k + 1) for k in range(len(source.depth) - 1)]
    fits = groundtruth.truths(source.truth, pairs, lambda k: metres(source.depth[k], depth_camera), camera, "image")
    shape = source.depth[0].shape
    cumulative = [Motion.identity(shape)]
    for k, fit in enumerate(fits):
        if fit is None or not fit.motion.ok:
            raise ValueError(f"{recording}: frame {k + 1} has no true in-plane motion (no pose, or no fit)")
        cumulative.append(cumulative[-1].compose(fit.motion))
    images = [f.image for f in VideoFrames(raw) if f.image is not None]
    out: dict[str, tuple[str, Path]] = {}
    for name, mode in TRUTH_RUNS.items():
        smoother = mode.smoother(shape)
        fixes = [fix for c in cumulative for fix in smoother.push(c)] + smoother.finish()
        path = videos / f"{_slug(name)}.mp4"
        with VideoWriter(path, fps=fps, crf=peers.CRF) as writer:
            for image, fix in zip(images, fixes):
                writer.write(compensate(image, fix, zoom=smoother.zoom))
        settings = f"the true in-plane motions at the images' instants through {mode!r}, {peers.OUTPUT_VIDEO}"
        out[name] = (settings, path)
    return out


def _encodings(frames: Sequence[np.ndarray], count: int, path: Path, fps: float) -> dict[str, list[float]]:
    """The residual shake of ``frames`` after each of ``count`` encodings as the outputs are
    (:data:`egocomp.lab.peers.OUTPUT_VIDEO`, into ``path``), the ``k``-th after
    :data:`ENCODING_PIXELS` values a frame, drawn by a generator seeded ``k``, are moved by one
    level: a change no one can see, which the encoding and the tracker can still amplify. The
    shake is the tracked path's alone, so the input frames take no part."""
    px, deg = [], []
    for k in range(count):
        rng = np.random.default_rng(k)
        with VideoWriter(path, fps=fps, crf=peers.CRF) as writer:
            for frame in frames:
                changed = frame.copy()
                flat = changed.reshape(-1)
                where = rng.integers(0, flat.size, ENCODING_PIXELS)
                flat[where] = np.clip(flat[where].astype(np.int16) + rng.choice((-1, 1), ENCODING_PIXELS), 0, 255)
                writer.write(changed)
        shake = path_quality(track(path, tracker="sift"), shape=frames[0].shape[:2])
        px.append(shake["shake_px"])
        deg.append(shake["shake_deg"])
    path.unlink(missing_ok=True)
    return {"shake_px": px, "shake_deg": deg}


def _versions() -> dict[str, str | None]:
    """The versions of what scores and what is scored beside egocomp: OpenCV, VidGear, vidstab and
    FFmpeg (None for one that is not installed)."""
    from importlib import metadata

    out: dict[str, str | None] = {}
    for name, package in (("OpenCV", "opencv-python-headless"), ("VidGear", "vidgear"), ("vidstab", "vidstab")):
        try:
            out[name] = metadata.version(package)
        except metadata.PackageNotFoundError:
            out[name] = None
    ffmpeg = shutil.which("ffmpeg")
    done = None if ffmpeg is None else subprocess.run([ffmpeg, "-version"], capture_output=True, text=True)
    words = [] if done is None or done.returncode else done.stdout.split()
    out["FFmpeg"] = words[2] if words[:2] == ["ffmpeg", "version"] and len(words) > 2 else None
    return out


def _images(video: Path, start: int, count: int) -> list[np.ndarray]:
    """``count`` frames of a video from frame ``start``."""
    frames = itertools.islice(VideoFrames(video), start, start + count)
    return [f.image for f in frames if f.image is not None]


def shared_span(rows: Sequence[Row], scored_frames: int | None = None) -> tuple[int, int] | None:
    """The input frames ``[lo, hi)`` that every scored row's output shows (within its first
    ``scored_frames``), or None when every output shows all that is scored of the input, or when
    the stretch is too short to score.

    Parameters
    ----------
    rows : sequence of Row
        The rows, :attr:`Row.quality` set on those scored.
    scored_frames : int, optional
        The frames of each output scored, from its first.
    """
    scored = [r for r in rows if r.quality is not None]
    if not scored:
        return None
    whole = max(r.frames_in for r in scored)
    if scored_frames is not None:
        whole = min(whole, scored_frames)
    lo = max(r.first for r in scored)
    hi = min(
        r.first + r.frames_out if scored_frames is None else r.first + min(r.frames_out, scored_frames) for r in scored
    )
    if (lo, hi) == (0, whole) or hi - lo < MIN_PATH + 1:
        return None
    return lo, hi


def _cell(row: Row, key: str | None, spec: str, *, shared: bool = False) -> str:
    scores = row.shared if shared else row.quality
    value = row.ms_per_frame if key is None else (scores or {}).get(key)
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "–" if value is None else str(value)
    return format(value, spec)


def markdown(rows: Sequence[Row]) -> str:
    """The side-by-side table, and a line for each row that failed or gave fewer frames."""
    lines = [
        "| method | " + " | ".join(c[0] for c in COLUMNS) + " |",
        "| --- |" + " --: |" * len(COLUMNS),
    ]
    notes = []
    for r in rows:
        lines.append(f"| {r.method} | " + " | ".join(_cell(r, key, spec) for _, key, spec in COLUMNS) + " |")
        if r.error is not None:
            notes.append(f"- {r.method}: {r.error}")
        elif r.frames_out != r.frames_in:
            notes.append(
                f"- {r.method}: {r.frames_out} of {r.frames_in} frames (output frame 0 is input frame {r.first}); "
                "scored against those input frames"
            )
        if r.note is not None:
            notes.append(f"- {r.method}: {r.note}")
    shared = [r for r in rows if r.shared is not None]
    if shared:
        columns = [c for c in COLUMNS if c[1] is not None]
        lines += [
            "",
            "On the input frames every output shows:",
            "",
            "| method | " + " | ".join(c[0] for c in columns) + " |",
            "| --- |" + " --: |" * len(columns),
        ]
        for r in shared:
            cells = " | ".join(_cell(r, key, spec, shared=True) for _, key, spec in columns)
            lines.append(f"| {r.method} | {cells} |")
    windowed = [(r.method, r.windows) for r in rows if r.windows is not None]
    if windowed:
        lines += [
            "",
            f"The shake over every window of {windowed[0][1]['frames']} of those frames, the mean:",
            "",
            "| method | shake px | shake ° |",
            "| --- | --: | --: |",
            *(f"| {method} | {w['shake_px']:.2f} | {w['shake_deg']:.2f} |" for method, w in windowed),
        ]
    encoded = [(r.method, r.encodings) for r in rows if r.encodings is not None]
    if encoded:
        lines += [
            "",
            f"The shake of those frames encoded again {len(encoded[0][1]['shake_px'])} times, each after "
            f"{ENCODING_PIXELS} pixels a frame change by one level: the mean, and the lowest and highest:",
            "",
            "| method | shake px | shake ° |",
            "| --- | --: | --: |",
            *(f"| {method} | {spread(e['shake_px'])} | {spread(e['shake_deg'])} |" for method, e in encoded),
        ]
    return "\n".join(lines + ([""] + notes if notes else []))


def spread(values: Sequence[float]) -> str:
    """``mean (lowest–highest)``, to two decimals: how the page gives :attr:`Row.encodings`."""
    return f"{np.mean(values):.2f} ({min(values):.2f}–{max(values):.2f})"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m egocomp.lab.stabilization",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--out", default="stabilization", help="output directory (default: %(default)s)")
    parser.add_argument("--recording", help="the recording (default: the shared real clip, DATA/tum_fr1_rpy)")
    parser.add_argument(
        "--quick",
        action="store_true",
        help=f"the first {QUICK_FRAMES} frames, and each output's first {QUICK_SCORED} scored (for tests)",
    )
    parser.add_argument("--repeats", type=int, default=1, help="timed runs of each method (default: %(default)s)")
    parser.add_argument(
        "--encodings",
        type=int,
        help=f"encodings of {len(ENCODED_ROWS)} rows' frames that show how far the measurement moves "
        f"(default: {ENCODINGS}, {QUICK_ENCODINGS} with --quick; 0: none)",
    )
    parser.add_argument(
        "--intrinsics",
        metavar="FX,FY,CX,CY",
        help="the recording's depth camera (or a preset such as tum-fr1): the rotation model's rows run too",
    )
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats must be at least 1, got {args.repeats}")
    if args.encodings is not None and args.encodings < 0:
        parser.error(f"--encodings must be at least 0, got {args.encodings}")
    encodings = args.encodings if args.encodings is not None else QUICK_ENCODINGS if args.quick else ENCODINGS
    try:
        recording = args.recording if args.recording is not None else data_dir() / "tum_fr1_rpy"
        rows, about = run(
            recording,
            args.out,
            repeats=args.repeats,
            intrinsics=args.intrinsics,
            max_frames=QUICK_FRAMES if args.quick else None,
            scored_frames=QUICK_SCORED if args.quick else None,
            window=QUICK_WINDOW_SECONDS if args.quick else WINDOW_SECONDS,
            encodings=encodings,
        )
    except (FileNotFoundError, ValueError) as exc:
        print(f"python -m egocomp.lab.stabilization: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    doc = {**about, "rows": [{**asdict(r), "ms_per_frame": r.ms_per_frame} for r in rows]}
    (out / "stabilization.json").write_text(json.dumps(doc, indent=1) + "\n")
    (out / "stabilization.md").write_text(markdown(rows) + "\n")
    print(markdown(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
