"""Other projects' video stabilisers, run on the same video as egocomp and timed the same way.

Every peer reads the raw video that :func:`raw_video` makes once from a recording's images: FFV1
in Matroska, ``bgr0``, which is lossless (it decodes to the recording's pixels exactly) and which
both FFmpeg and OpenCV's ``VideoCapture`` read. Each peer is timed as a whole command, as
``egocomp stabilize`` is: the Python peers in a process of their own (``python -m
egocomp.lab.peers NAME INPUT OUTPUT``, the interpreter's start and the imports included), ffmpeg as
its two passes. The ms a frame are that wall time over the input's frames.

The peers, in :data:`PEERS`:

- **vid.stab** (FFmpeg's ``libvidstab`` filters): ``vidstabdetect`` and then ``vidstabtransform``,
  at their defaults (``smoothing=10``; ``optzoom=1``, a static zoom that hides most of the border;
  ``crop=keep``, which fills the rest from the frames before), and at
  ``smoothing=30:crop=black:optzoom=0``. vid.stab works on planar YUV, so each pass gets the
  frames as ``yuv420p``; the video is H.264 as egocomp's :class:`~egocomp.io.VideoWriter` writes
  it (yuv420p, CRF :data:`CRF`, preset :data:`PRESET`).
- **VidGear** (``vidgear.gears.stabilizer.Stabilizer``, its average sliding window): at
  ``smoothing_radius`` :data:`VIDGEAR_RADIUS`, with and without ``crop_n_zoom``. VidGear crops only
  with a ``border_size``, so the crop takes :data:`VIDGEAR_BORDER`, the value of VidGear's own
  examples. Frames are read with OpenCV and fed to ``stabilize()`` until the video ends, then
  the frames ``flush()`` yields (VidGear 0.3.9 and later) and ``clean()`` (VidGear's documented
  loop); the video is written by egocomp's ``VideoWriter``. VidGear returns None while its window
  fills, so its output lacks the first frame (output frame *j* shows input frame *j* + 1), and,
  before 0.3.9, which has no ``flush()``, the last ``smoothing_radius − 1`` too.
- **vidstab** (``vidstab.VidStab``, the ``vidstab`` package): ``VidStab().stabilize(input_path,
  output_path)`` at its defaults (GFTT key points, ``smoothing_window=30``, a black border of 0 px),
  written as its default MJPG in AVI; it needs a video longer than its window. vidstab 1.7.4
  predates OpenCV 5 and the headless builds, and :func:`opencv5_for_vidstab` lets it run there
  without changing what it computes.

A peer that is not installed, or fails, raises :class:`PeerError` naming it and why.
"""

from __future__ import annotations

import argparse
import functools
import math
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any, cast

import numpy as np

from ..extras import load
from ..io import Recording, VideoWriter
from ..io.files import VideoFrames

__all__ = [
    "CRF",
    "OUTPUT_VIDEO",
    "PEERS",
    "PRESET",
    "RAW_SUFFIX",
    "RAW_VIDEO",
    "VIDGEAR_BORDER",
    "VIDGEAR_RADIUS",
    "VIDSTAB_SMOOTHING_30",
    "Peer",
    "PeerError",
    "PeerRun",
    "main",
    "opencv5_for_vidstab",
    "raw_video",
    "vidstab_ffmpeg",
]

# The output's H.264, as egocomp's VideoWriter encodes it (its default crf and its preset).
CRF = 18
PRESET = "veryfast"
OUTPUT_VIDEO = f"H.264, yuv420p, CRF {CRF}, preset {PRESET}"
RAW_SUFFIX = ".mkv"  # raw_video's container
RAW_VIDEO = "FFV1 in Matroska (bgr0, lossless)"
X264 = ("-c:v", "libx264", "-crf", str(CRF), "-preset", PRESET, "-pix_fmt", "yuv420p")
VIDGEAR_RADIUS = 25  # VidGear's default smoothing_radius, and egocomp's default radius
VIDGEAR_BORDER = 5  # the border_size of VidGear's crop_n_zoom examples; without one it does not crop
# Characters that end a path inside an FFmpeg filter graph's option value.
_FILTER_SPECIALS = set(":,;[]='\\ ")


class PeerError(RuntimeError):
    """A peer could not be run, or failed: the message names the peer and says why."""


@dataclass(frozen=True)
class PeerRun:
    """What one run of a peer gave.

    Attributes
    ----------
    output : Path
        The stabilised video.
    ms_per_frame : float
        The whole run's wall time (every pass, the reading and the encoding) over ``frames_in``.
    frames_in, frames_out : int
        Frames of the input video, and of the output.
    first : int
        The input frame that output frame 0 shows; output frame *j* shows input frame
        ``first + j``.
    """

    output: Path
    ms_per_frame: float
    frames_in: int
    frames_out: int
    first: int


@dataclass(frozen=True)
class Peer:
    """A stabiliser of another project, as the lab runs it.

    Attributes
    ----------
    name : str
        Its row's name.
    settings : str
        How it is run, in a line.
    suffix : str
        Its output's file suffix.
    run : callable
        ``run(input, output)`` stabilises the raw video ``input`` into ``output`` and returns the
        :class:`PeerRun`; it raises :class:`PeerError`.
    """

    name: str
    settings: str
    suffix: str
    run: Callable[[Path, Path], PeerRun]


def raw_video(frames: Recording | Iterable[np.ndarray], path: Path | str, *, fps: float = 30.0) -> int:
    """Write the peers' input: the recording's images as a lossless video (FFV1 in Matroska, bgr0).

    Parameters
    ----------
    frames : Recording or iterable of ndarray
        A recording with images, or the images themselves: uint8 (H, W) gray or (H, W, 3) BGR, of
        one shape.
    path : str or Path
        The video to write, ``.mkv``.
    fps : float
        Its frame rate.

    Returns
    -------
    int
        The frames written.

    Raises
    ------
    ValueError
        A recording without images, a frame that could not be read, frames of more than one shape,
        or a path that is not ``.mkv``.
    """
    path = Path(path)
    if path.suffix.lower() != RAW_SUFFIX:
        raise ValueError(f"the raw video is FFV1 in Matroska, {RAW_SUFFIX}; got {path}")
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be finite and > 0, got {fps}")
    if isinstance(frames, Recording):
        if not frames.has_images:
            raise ValueError(f"{frames.path} has no images: the peers stabilise images")
        images: Iterable[np.ndarray | None] = (f.image for f in frames)
    else:
        images = frames
    av = load("av", "writing videos")
    path.parent.mkdir(parents=True, exist_ok=True)
    count = 0
    with av.open(str(path), "w") as container:
        stream = container.add_stream("ffv1", rate=Fraction(fps).limit_denominator(1001))
        codec = stream.codec_context  # the encoder's settings (PyAV 19 deprecates the stream's copies)
        codec.pix_fmt = "bgr0"
        shape: tuple[int, ...] | None = None
        for image in images:
            if image is None:
                raise ValueError(f"frame {count} of the recording has no image: the raw video needs every frame")
            if image.ndim == 2:
                image = np.repeat(image[:, :, None], 3, axis=2)
            if shape is None:
                shape = image.shape
                codec.width, codec.height = image.shape[1], image.shape[0]
            elif image.shape != shape:
                raise ValueError(f"a video's frames have one shape, {shape}; frame {count} is {image.shape}")
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image, dtype=np.uint8), format="bgr24")
            for packet in stream.encode(frame):
                container.mux(packet)
            count += 1
        for packet in stream.encode():
            container.mux(packet)
    return count


def _frames(video: Path) -> int:
    try:
        return len(VideoFrames(video))
    except ValueError as exc:
        raise PeerError(f"the output {video} cannot be read: {exc}") from None


def _checked_output(name: str, output: Path, frames_in: int, seconds: float, first: int) -> PeerRun:
    if not output.is_file():
        raise PeerError(f"{name} finished but wrote no {output}")
    return PeerRun(output, 1000 * seconds / max(frames_in, 1), frames_in, _frames(output), first)


# --- vid.stab, through FFmpeg -------------------------------------------------------------------


@functools.cache
def _ffmpeg() -> str:
    """The ffmpeg command, checked to have the vid.stab filters."""
    ffmpeg = shutil.which("ffmpeg")
    if ffmpeg is None:
        raise PeerError("vid.stab: no ffmpeg on PATH (Debian: apt-get install ffmpeg)")
    filters = subprocess.run([ffmpeg, "-hide_banner", "-filters"], capture_output=True, text=True).stdout
    missing = [f for f in ("vidstabdetect", "vidstabtransform") if f not in filters]
    if missing:
        raise PeerError(f"vid.stab: {ffmpeg} is built without libvidstab (no {', '.join(missing)} filter)")
    return ffmpeg


def _run_ffmpeg(args: list[str], cwd: Path, what: str) -> None:
    done = subprocess.run(
        [_ffmpeg(), "-nostdin", "-hide_banner", "-loglevel", "error", "-y", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
    )
    if done.returncode:
        tail = " ".join(done.stderr.strip().splitlines()[-3:])
        raise PeerError(f"vid.stab: ffmpeg's {what} failed (exit status {done.returncode}): {tail}")


def _detect(trf: str) -> str:
    return f"format=yuv420p,vidstabdetect=result={trf}"


def _transform(trf: str, options: str) -> str:
    return f"format=yuv420p,vidstabtransform=input={trf}" + (f":{options}" if options else "")


def _vidstab_commands(options: str) -> str:
    """The two ffmpeg commands, as the page shows them."""
    return (
        f"ffmpeg -i RAW -vf {_detect('T.trf')} -f null -; "
        f"ffmpeg -i RAW -vf {_transform('T.trf', options)} {' '.join(X264)} OUT.mp4"
    )


def vidstab_ffmpeg(input: Path, output: Path, *, transform: str = "") -> PeerRun:
    """vid.stab's two passes: ``vidstabdetect`` writes the transforms beside ``output`` (``.trf``),
    ``vidstabtransform`` (with the ``transform`` options, ``key=value`` joined by ``:``) renders
    them as H.264.

    Raises
    ------
    ValueError
        An output name that an FFmpeg filter graph cannot hold (it has one of ``:,;[]='\\`` or a
        space).
    PeerError
        No ffmpeg, one without libvidstab, or a pass that failed.
    """
    input, output = Path(input).resolve(), Path(output).resolve()
    trf = output.with_suffix(".trf").name
    if _FILTER_SPECIALS & set(trf):
        raise ValueError(f"an FFmpeg filter option cannot hold the file name {trf!r}: rename {output.name}")
    frames_in = _frames(input)
    output.parent.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    # The transforms file is named relative to the output's folder, so that no path needs escaping.
    _run_ffmpeg(["-i", str(input), "-vf", _detect(trf), "-f", "null", "-"], output.parent, "vidstabdetect pass")
    _run_ffmpeg(
        ["-i", str(input), "-vf", _transform(trf, transform), *X264, str(output)],
        output.parent,
        "vidstabtransform pass",
    )
    return _checked_output("vid.stab", output, frames_in, time.perf_counter() - start, 0)


# --- the Python peers, each in a process of its own ---------------------------------------------


def _python_peer(name: str, first: int, input: Path, output: Path) -> PeerRun:
    """Run ``python -m egocomp.lab.peers NAME INPUT OUTPUT`` and time it as a whole."""
    input, output = Path(input).resolve(), Path(output).resolve()
    frames_in = _frames(input)
    output.parent.mkdir(parents=True, exist_ok=True)
    output.unlink(missing_ok=True)
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "egocomp.lab.peers", name, str(input), str(output)],
        capture_output=True,
        text=True,
    )
    seconds = time.perf_counter() - start
    if done.returncode:
        lines = done.stderr.strip().splitlines()
        raise PeerError(f"{name} failed (exit status {done.returncode}): {lines[-1] if lines else 'no message'}")
    return _checked_output(name, output, frames_in, seconds, first)


def _capture(input: Path) -> tuple[Any, float]:
    cv2 = load("cv2", "reading videos")
    capture = cv2.VideoCapture(str(input))
    if not capture.isOpened():
        raise PeerError(f"OpenCV cannot open {input}")
    fps = capture.get(cv2.CAP_PROP_FPS)
    return capture, fps if fps > 0 else 30.0


def _stabilize_vidgear(input: Path, output: Path, *, crop_n_zoom: bool) -> None:
    """VidGear's Stabilizer over the video: its documented loop, writing what it returns."""
    try:
        from vidgear.gears.stabilizer import Stabilizer as make
    except ImportError as exc:
        raise PeerError(f"VidGear does not import ({exc}): pip install 'egocomp[peers]'") from None
    border = {"crop_n_zoom": True, "border_size": VIDGEAR_BORDER} if crop_n_zoom else {}
    # VidGear annotates every keyword of its factory as a dict.
    stabilizer = cast(Any, make)(smoothing_radius=VIDGEAR_RADIUS, logging=False, **border)
    capture, fps = _capture(input)
    frames_in = frames_out = 0
    try:
        with VideoWriter(output, fps=fps, crf=CRF) as writer:
            while True:
                ok, frame = capture.read()
                if not ok:
                    break
                frames_in += 1
                stabilized = stabilizer.stabilize(frame)
                if stabilized is not None:
                    writer.write(stabilized)
                    frames_out += 1
            for stabilized in getattr(stabilizer, "flush", lambda: ())():
                writer.write(stabilized)
                frames_out += 1
            stabilizer.clean()
            if frames_out == 0:
                raise PeerError(
                    f"VidGear gave no frame: {input}'s {frames_in} frames do not fill its window of {VIDGEAR_RADIUS}"
                )
    finally:
        capture.release()


def opencv5_for_vidstab() -> None:
    """Let vidstab 1.7.4 run on a headless OpenCV 5, changing nothing it computes.

    Three things in its default path assume a full OpenCV 3 or 4: imutils' feature factories
    (imported by vidstab) look up ``cv2.BRISK_create``, which OpenCV 5 moved to its contrib
    modules; imutils' ``is_cv4()`` is false for OpenCV 5, which sends vidstab to OpenCV 3's
    ``cv2.estimateRigidTransform`` instead of OpenCV 4's ``cv2.estimateAffinePartial2D``; and vidstab
    calls ``cv2.destroyAllWindows()`` at the end, which a headless build refuses, though it opened
    no window. Its default GFTT key points never reach BRISK. Call it in vidstab's process only,
    before importing vidstab.
    """
    cv2 = load("cv2", "running vidstab")
    import imutils  # type: ignore[import-untyped]

    if int(cv2.__version__.split(".")[0]) < 5:
        return
    if not hasattr(cv2, "BRISK_create"):

        def brisk_create(*args: object, **kwargs: object) -> object:
            raise PeerError("vidstab: OpenCV 5 has no BRISK in its main modules; use the default GFTT")

        setattr(cv2, "BRISK_create", brisk_create)  # noqa: B010 (a module that lacks it)
    imutils.is_cv4 = lambda or_better=False: True
    setattr(cv2, "destroyAllWindows", lambda: None)  # noqa: B010


def _stabilize_vidstab(input: Path, output: Path) -> None:
    """vidstab's ``VidStab().stabilize`` at its defaults."""
    opencv5_for_vidstab()
    try:
        from vidstab import VidStab  # type: ignore[import-untyped]
    except ImportError as exc:
        raise PeerError(f"vidstab does not import ({exc}): pip install 'egocomp[peers]'") from None
    VidStab().stabilize(input_path=str(input), output_path=str(output))


# What each Python peer runs in its own process.
_IN_PROCESS: dict[str, Callable[[Path, Path], None]] = {
    "VidGear": functools.partial(_stabilize_vidgear, crop_n_zoom=False),
    "VidGear crop_n_zoom": functools.partial(_stabilize_vidgear, crop_n_zoom=True),
    "vidstab": _stabilize_vidstab,
}

VIDSTAB_SMOOTHING_30 = "smoothing=30:crop=black:optzoom=0"
PEERS: dict[str, Peer] = {
    p.name: p
    for p in (
        Peer("vid.stab defaults", _vidstab_commands(""), ".mp4", vidstab_ffmpeg),
        Peer(
            "vid.stab smoothing=30",
            _vidstab_commands(VIDSTAB_SMOOTHING_30),
            ".mp4",
            functools.partial(vidstab_ffmpeg, transform=VIDSTAB_SMOOTHING_30),
        ),
        Peer(
            "VidGear",
            f"Stabilizer(smoothing_radius={VIDGEAR_RADIUS})",
            ".mp4",
            functools.partial(_python_peer, "VidGear", 1),
        ),
        Peer(
            "VidGear crop_n_zoom",
            f"Stabilizer(smoothing_radius={VIDGEAR_RADIUS}, crop_n_zoom=True, border_size={VIDGEAR_BORDER})",
            ".mp4",
            functools.partial(_python_peer, "VidGear crop_n_zoom", 1),
        ),
        Peer(
            "vidstab",
            "VidStab().stabilize(input_path=RAW, output_path=OUT.avi)",
            ".avi",
            functools.partial(_python_peer, "vidstab", 0),
        ),
    )
}


def main(argv: list[str] | None = None) -> int:
    """Run one Python peer in this process: ``python -m egocomp.lab.peers NAME INPUT OUTPUT``."""
    parser = argparse.ArgumentParser(prog="python -m egocomp.lab.peers", description=main.__doc__)
    parser.add_argument("name", choices=sorted(_IN_PROCESS), help="the peer")
    parser.add_argument("input", type=Path, help="the raw video")
    parser.add_argument("output", type=Path, help="the stabilised video")
    args = parser.parse_args(argv)
    try:
        _IN_PROCESS[args.name](args.input, args.output)
    except PeerError as exc:
        print(exc, file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
