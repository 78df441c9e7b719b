"""Recordings kept as files: a folder of depth frames (with a folder of images, or a video), the
TUM RGB-D layout, and NumPy stacks.

PNG frames are decoded by egocomp's core, other images by OpenCV, videos by PyAV (the ``io`` extra).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from .. import _core
from ..camera import Intrinsics
from ..config import DepthKind
from ..extras import load
from .recording import TIMESTAMP_TOLERANCE, Frame, Recording, associate

__all__ = [
    "DEPTH_SUFFIXES",
    "IMAGE_SUFFIXES",
    "VIDEO_SUFFIXES",
    "FolderRecording",
    "StackRecording",
    "TumRecording",
    "decode_image",
    "image_files",
    "read_depth",
    "read_image",
]

DEPTH_SUFFIXES = (".png", ".pgm", ".tif", ".tiff", ".npy")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".pgm", ".ppm", ".tif", ".tiff")
VIDEO_SUFFIXES = (".mp4", ".m4v", ".mov", ".avi", ".mkv", ".webm")
# A recording folder's subfolders: its depth frames, and its images under any of these names (any case).
DEPTH_FOLDERS = ("depth",)
IMAGE_FOLDERS = ("rgb", "image", "color", "colour")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
TUM_DEPTH_SCALE = 5000.0  # TUM RGB-D: depth PNGs hold metres × 5000
RAW_DEPTH_SCALE = 1000.0  # 16-bit depth from Kinect, RealSense and ROS (REP 118): millimetres


def read_depth(path: Path | str) -> np.ndarray:
    """One depth frame from a file: a 16- or 8-bit single-channel image (PNG, PGM, TIFF) as stored,
    or a 2-D ``.npy`` array.

    Raises
    ------
    FileNotFoundError
        There is no such file.
    ValueError
        It cannot be decoded, or it is not a single-channel frame (naming the file and what it holds).
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p} is missing")
    if p.suffix.lower() == ".npy":
        try:
            depth = np.load(p, allow_pickle=False)
        except ValueError as exc:
            raise ValueError(f"{p} is not a NumPy array file: {exc}") from None
    else:
        depth = decode_image(p.read_bytes(), str(p))
    if depth.ndim != 2:
        raise ValueError(f"{p} holds an array of shape {depth.shape}, not a single-channel depth frame")
    return depth


def read_image(path: Path | str) -> np.ndarray:
    """One camera image from a file, as uint8 gray (H, W) or BGR (H, W, 3): alpha is dropped and a
    16-bit image keeps its high byte.

    Raises
    ------
    FileNotFoundError
        There is no such file.
    ValueError
        It cannot be decoded (naming the file).
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p} is missing")
    return _uint8(decode_image(p.read_bytes(), str(p)), str(p))


def decode_image(data: bytes, name: str) -> np.ndarray:
    """An image file's bytes as OpenCV's ``imread(..., IMREAD_UNCHANGED)`` returns them: gray
    (H, W), BGR (H, W, 3) or BGRA (H, W, 4), uint8 or uint16 as stored. A PNG is decoded by
    egocomp's core, to the same array in about half OpenCV's time; any other format by OpenCV.

    Raises
    ------
    ValueError
        The bytes do not decode (naming ``name`` and, for a PNG, what is wrong with it).
    """
    if data.startswith(PNG_SIGNATURE):
        try:
            return _core.decode_png(data)
        except ValueError as exc:
            raise ValueError(f"{name} cannot be decoded as an image: {exc}") from None
    cv2 = load("cv2", "reading images")
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED) if data else None
    if image is None:
        raise ValueError(f"{name} cannot be decoded as an image")
    return image


def _uint8(image: np.ndarray, name: str) -> np.ndarray:
    if image.dtype == np.uint16:
        image = (image >> 8).astype(np.uint8)
    if image.dtype != np.uint8:
        raise ValueError(f"{name} is a {image.dtype} image, not 8- or 16-bit")
    if image.ndim == 3 and image.shape[2] == 4:
        image = np.ascontiguousarray(image[:, :, :3])
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] != 3):
        raise ValueError(f"{name} has shape {image.shape}, not a gray or colour image")
    return image


def _stamp(name: str) -> float | None:
    """A file name that is a number of seconds (TUM RGB-D's ``1305031102.175304.png``) is its
    timestamp; a frame counter is not (no fractional part)."""
    stem = Path(name).stem
    return float(stem) if re.fullmatch(r"\d{9,}\.\d+", stem) else None


def _key(name: str) -> int | None:
    """The frame number of a file: the last run of digits in its stem (``frame-000042.depth.png``'s
    stem is ``frame-000042``)."""
    stem = name.split(".")[0] if re.search(r"\.(depth|color)\.", name) else Path(name).stem
    found = re.findall(r"\d+", stem)
    return int(found[-1]) if found else None


def _listing(folder: Path, suffixes: tuple[str, ...], *, part: str = "") -> list[Path]:
    return sorted(
        p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in suffixes and part in p.name.lower()
    )


def _pairs(depths: list[Path], images: list[Path]) -> list[tuple[Path | None, Path | None, str]]:
    """Depth and image files as instants, by the first rule that pairs them:

    1. by time, where every name is a timestamp (TUM RGB-D's ``1305031102.175304.png``): each image
       is an instant, with the depth frame nearest in time within :data:`TIMESTAMP_TOLERANCE` (as
       TUM's ``associate.py`` and :class:`TumRecording` pair them), if any pair at all;
    2. by frame number, where both are numbered and share numbers (a file missing on one side is an
       instant with None there);
    3. by sorted position, where the counts are equal.
    """
    if not images:
        return [(d, None, d.name) for d in depths]
    depth_stamps = [_stamp(p.name) for p in depths]
    image_stamps = [_stamp(p.name) for p in images]
    if None not in depth_stamps and None not in image_stamps:
        by_time = sorted((t, p) for t, p in zip(depth_stamps, depths) if t is not None)
        near = associate([t for t in image_stamps if t is not None], [t for t, _ in by_time])
        if any(j is not None for j in near):
            return [(None if j is None else by_time[j][1], i, i.name) for i, j in zip(images, near)]
    dk = [_key(p.name) for p in depths]
    ik = [_key(p.name) for p in images]
    if None not in dk and None not in ik and set(dk) & set(ik):
        by_depth = dict(zip(dk, depths))
        by_image = dict(zip(ik, images))
        keys = sorted(set(dk) | set(ik))  # type: ignore[type-var]
        return [(by_depth.get(k), by_image.get(k), f"frame {k}") for k in keys]
    if len(images) != len(depths):
        ms = round(TIMESTAMP_TOLERANCE * 1e3)
        raise ValueError(
            f"cannot pair {len(depths)} depth frames with {len(images)} images: no depth frame is within {ms} ms "
            "of an image by the timestamps in their names, the names share no frame numbers, and by sorted name "
            "the counts must be equal. Pass the recording folder itself if it holds depth.txt and rgb.txt (the "
            "TUM RGB-D layout), or name the files alike (depth/000042.png with rgb/000042.png)"
        )
    return [(d, images[i], d.name) for i, d in enumerate(depths)]


def _subfolder(root: Path, names: tuple[str, ...]) -> Path | None:
    """The one folder in ``root`` whose name is one of ``names`` in any case, None if there is none;
    ``ValueError`` naming them if there are several."""
    found = sorted(p for p in root.iterdir() if p.is_dir() and p.name.lower() in names)
    if len(found) > 1:
        raise ValueError(
            f"{root} holds {', '.join(p.name for p in found)}: pass the depth folder and --images IMAGES to choose"
        )
    return found[0] if found else None


class FolderRecording(Recording):
    """A folder of depth frames (16- or 8-bit PNG, PGM or TIFF, or ``.npy``), with an optional folder
    of images or a video of the same instants.

    Depth and image files are paired by frame number (the last number in the name:
    ``depth/000042.png`` and ``rgb/frame_42.jpg``), or, if their names have no numbers in common, by
    sorted name (then their counts must be equal). Files named by their timestamps (TUM RGB-D's
    ``1305031102.175304.png``) pair by time instead: each image is an instant, with the depth frame
    nearest in time within 20 ms, as :class:`TumRecording` pairs them. A frame number on one side
    only is an instant whose missing file is named in its ``error``. A video's frames pair with the
    depth frames in order.

    The folder is one of these layouts:

    - depth frames, with ``images`` given apart;
    - ``*.depth.*`` beside ``*.color.*`` files (the 7-Scenes layout, ``frame-000042.depth.png``
      and ``frame-000042.color.png``), paired within the one folder;
    - a ``depth/`` folder beside an image folder named ``rgb/``, ``image/``, ``color/`` or
      ``colour/`` (in any case).

    A ``camera-intrinsics.txt`` (a 3×3 camera matrix, as 7-Scenes and 3DMatch give it) in the folder
    or its parent gives :attr:`intrinsics`.

    Parameters
    ----------
    depth : path
        The folder of depth frames, or a recording folder of one of the layouts above.
    images : path, optional
        A folder of images, or a video file (default: the layout's, if it has one).
    depth_kind : {"auto", "range", "disparity"}
        How the depth frames read ("auto": uint8 disparity, uint16 range).
    depth_scale : float, optional
        Depth units a metre (default: 1000, millimetres, for 16-bit frames).

    Raises
    ------
    FileNotFoundError
        A folder or video that is not there, or a folder without depth frames (naming the suffixes
        looked for).
    ValueError
        Depth and image files that cannot be paired (naming the rules tried), several image folders,
        or a ``camera-intrinsics.txt`` that is not a 3×3 camera matrix.
    """

    def __init__(
        self,
        depth: Path | str,
        images: Path | str | None = None,
        *,
        depth_kind: DepthKind = "auto",
        depth_scale: float | None = None,
    ) -> None:
        root = Path(depth)
        if not root.is_dir():
            raise FileNotFoundError(f"{root} is not a folder")
        self.path = str(root)
        self.depth_kind = depth_kind
        self.intrinsics = _camera_intrinsics(root)
        self._video: VideoFrames | None = None
        side_by_side = _listing(root, DEPTH_SUFFIXES, part=".depth.")
        if side_by_side:
            depths, pictures = side_by_side, _listing(root, IMAGE_SUFFIXES, part=".color.")
        else:
            depths, pictures = _listing(root, DEPTH_SUFFIXES), []
        inner = None if depths else _subfolder(root, DEPTH_FOLDERS)
        if inner is not None:
            depths = _listing(inner, DEPTH_SUFFIXES)
            images = _subfolder(root, IMAGE_FOLDERS) if images is None else images
        if not depths:
            looked = f"{root} or {inner}" if inner is not None else str(root)
            raise FileNotFoundError(
                f"{looked} holds no depth frames ({', '.join(DEPTH_SUFFIXES)} files; a recording folder holds "
                f"them, or *.depth.* beside *.color.* files, or a {'/'.join(DEPTH_FOLDERS)}/ folder beside "
                f"{'/, '.join(IMAGE_FOLDERS)}/)"
            )
        if images is not None:
            source = Path(images)
            if source.is_file() and source.suffix.lower() in VIDEO_SUFFIXES:
                self._video = VideoFrames(source)
            elif source.is_dir():
                pictures = _listing(source, IMAGE_SUFFIXES)
                if not pictures:
                    raise FileNotFoundError(f"{source} holds no images ({', '.join(IMAGE_SUFFIXES)} files)")
            else:
                kinds = ", ".join(VIDEO_SUFFIXES)
                raise FileNotFoundError(f"{source} is neither a folder of images nor a video ({kinds})")
        if self._video is not None:
            n = max(len(depths), len(self._video))
            self._instants: list[tuple[Path | None, Path | None, str]] = [
                (depths[k] if k < len(depths) else None, None, depths[k].name if k < len(depths) else f"frame {k}")
                for k in range(n)
            ]
        else:
            self._instants = _pairs(depths, pictures)
        self.has_images = bool(pictures) or self._video is not None
        first = next((d for d, _, _ in self._instants if d is not None), None)
        stored = None if first is None or first.suffix.lower() == ".npy" else _read(read_depth, first, "")[0]
        sixteen = stored is not None and stored.dtype == np.uint16
        self.depth_scale = depth_scale if depth_scale is not None else (RAW_DEPTH_SCALE if sixteen else None)

    def __len__(self) -> int:
        return len(self._instants)

    def stamps(self) -> Iterator[float | None]:
        return (_instant_stamp(d, i) for d, i, _ in self._instants)

    def __iter__(self) -> Iterator[Frame]:
        video = iter(self._video) if self._video is not None else None
        for k, (d, i, name) in enumerate(self._instants):
            image, image_error = None, None
            if video is not None:
                shot = next(video, None)
                image, image_error = (shot.image, shot.error) if shot else (None, f"the video has no frame {k}")
            elif self.has_images:
                image, image_error = _read(read_image, i, f"no image for {name}")
            depth, depth_error = _read(read_depth, d, f"no depth frame for {name}")
            yield Frame(_instant_stamp(d, i), depth, image, name if d is None else d.name, depth_error or image_error)


def _instant_stamp(depth: Path | None, image: Path | None) -> float | None:
    """An instant's timestamp: its image's, as a TUM RGB-D recording's instants are its images', else
    its depth frame's."""
    stamps = (_stamp(p.name) for p in (image, depth) if p is not None)
    return next((t for t in stamps if t is not None), None)


CAMERA_INTRINSICS = "camera-intrinsics.txt"


def _camera_intrinsics(root: Path) -> Intrinsics | None:
    """The intrinsics of a ``camera-intrinsics.txt`` in ``root`` or its parent (a 3×3 camera matrix
    ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``, whitespace-separated), None if there is none."""
    found = next((d / CAMERA_INTRINSICS for d in (root, root.parent) if (d / CAMERA_INTRINSICS).is_file()), None)
    if found is None:
        return None
    try:
        k = np.loadtxt(found, dtype=float, ndmin=2)
    except ValueError as exc:
        raise ValueError(f"{found} is not a 3x3 camera matrix: {exc}") from None
    if k.shape != (3, 3):
        raise ValueError(f"{found} holds a {k.shape[0]}x{k.shape[1]} table, not a 3x3 camera matrix")
    return Intrinsics(k[0, 0], k[1, 1], k[0, 2], k[1, 2])


def image_files(folder: Path | str) -> list[Path]:
    """The camera images of a folder of frames, in name order: its ``*.color.*`` files if it holds
    any (the 7-Scenes layout, whose ``*.depth.*`` files are not images to show), else its image
    files, else those of its ``rgb/``, ``image/``, ``color/`` or ``colour/`` folder."""
    root = Path(folder)
    found = _listing(root, IMAGE_SUFFIXES, part=".color.") or [
        p for p in _listing(root, IMAGE_SUFFIXES) if ".depth." not in p.name.lower()
    ]
    inner = None if found else _subfolder(root, IMAGE_FOLDERS)
    return found if inner is None else _listing(inner, IMAGE_SUFFIXES)


def _read(
    reader: Callable[[Path], np.ndarray], path: Path | None, missing: str
) -> tuple[np.ndarray | None, str | None]:
    """A file read, or None and why not: one bad file is an error frame, not an exception."""
    if path is None:
        return None, missing
    try:
        return reader(path), None
    except (OSError, ValueError) as exc:
        return None, str(exc)


class TumRecording(Recording):
    """A recording in the TUM RGB-D layout: ``depth.txt`` and ``rgb.txt`` list timestamped PNGs
    (16-bit depth, metres × 5000; colour images), as the benchmark's sequences are.

    Each image is an instant, paired with the depth frame nearest in time if one is within
    ``tolerance`` (the benchmark's ``associate.py`` takes 20 ms); an image with none is an instant
    whose ``error`` says so. Without ``rgb.txt``, each depth frame is an instant.

    Parameters
    ----------
    root : path
        The folder holding ``depth.txt``.
    tolerance : float
        Seconds.
    depth_scale : float
        Depth units a metre (TUM: 5000).

    Raises
    ------
    FileNotFoundError
        No ``depth.txt`` in ``root``.
    ValueError
        A list line that is not ``timestamp filename``, naming the file and the line.
    """

    def __init__(
        self,
        root: Path | str,
        *,
        tolerance: float = TIMESTAMP_TOLERANCE,
        depth_kind: DepthKind = "range",
        depth_scale: float = TUM_DEPTH_SCALE,
    ) -> None:
        self._root = Path(root)
        self.path = str(self._root)
        self.depth_kind = depth_kind
        self.depth_scale = depth_scale
        if not (self._root / "depth.txt").is_file():
            raise FileNotFoundError(f"{self._root} has no depth.txt (the TUM RGB-D layout)")
        depth = _tum_list(self._root / "depth.txt")
        rgb = _tum_list(self._root / "rgb.txt") if (self._root / "rgb.txt").is_file() else None
        self.has_images = rgb is not None
        self._instants: list[tuple[float, str | None, str | None]]
        if rgb is None:
            self._instants = [(t, name, None) for t, name in depth]
        else:
            near = associate([t for t, _ in rgb], [t for t, _ in depth], tolerance)
            self._instants = [(t, None if j is None else depth[j][1], name) for (t, name), j in zip(rgb, near)]
        self._tolerance = tolerance

    def __len__(self) -> int:
        return len(self._instants)

    def stamps(self) -> Iterator[float | None]:
        return (t for t, _, _ in self._instants)

    def __iter__(self) -> Iterator[Frame]:
        ms = round(self._tolerance * 1e3)
        for t, d, i in self._instants:
            where = None if d is None else self._root / d
            depth, depth_error = _read(read_depth, where, f"no depth within {ms} ms of {i}")
            image, image_error = (None, None) if i is None else _read(read_image, self._root / i, "")
            yield Frame(t, depth, image, i or d or "", depth_error or image_error)


def _tum_list(path: Path) -> list[tuple[float, str]]:
    rows = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip() or line.startswith("#"):
            continue
        fields = line.split()
        try:
            rows.append((float(fields[0]), fields[1]))
        except (ValueError, IndexError):
            raise ValueError(f"{path}, line {n}: expected 'timestamp filename', got {line!r}") from None
    rows.sort()
    return rows


class StackRecording(Recording):
    """A NumPy stack: a ``.npy`` of depth frames (N, H, W), or a ``.npz`` with ``depth`` (N, H, W)
    and optionally ``image`` (N, H, W) or (N, H, W, 3) uint8 and ``timestamp`` (N,) in seconds.

    A ``.npy`` is memory-mapped, so a long stack is not read at once.

    Raises
    ------
    FileNotFoundError
        No such file.
    ValueError
        Not a stack of that form (naming the file and what it holds).
    """

    def __init__(self, path: Path | str, *, depth_kind: DepthKind = "auto", depth_scale: float | None = None) -> None:
        p = Path(path)
        if not p.is_file():
            raise FileNotFoundError(f"{p} is missing")
        self.path = str(p)
        self.depth_kind = depth_kind
        self.depth_scale = depth_scale
        try:
            data = np.load(p, mmap_mode="r", allow_pickle=False)
        except ValueError as exc:
            raise ValueError(f"{p} is not a NumPy file: {exc}") from None
        if isinstance(data, np.ndarray):
            self._depth, self._image, self._stamps = data, None, None
        else:
            if "depth" not in data.files:
                raise ValueError(f"{p} has no 'depth' array (it has {', '.join(data.files) or 'none'})")
            self._depth = data["depth"]
            self._image = data["image"] if "image" in data.files else None
            self._stamps = data["timestamp"] if "timestamp" in data.files else None
        n = len(self._depth)
        if self._depth.ndim != 3:
            raise ValueError(f"{p}: depth must have shape (N, H, W), got {self._depth.shape}")
        if self._image is not None and (len(self._image) != n or self._image.shape[1:3] != self._depth.shape[1:]):
            want = f"(N, H, W[, 3]) = {self._depth.shape}"
            raise ValueError(f"{p}: image must have shape {want}, got {self._image.shape}")
        if self._stamps is not None and self._stamps.shape != (n,):
            raise ValueError(f"{p}: timestamp must have shape ({n},), got {self._stamps.shape}")
        self.has_images = self._image is not None

    def __len__(self) -> int:
        return len(self._depth)

    def stamps(self) -> Iterator[float | None]:
        return (None if self._stamps is None else float(self._stamps[k]) for k in range(len(self)))

    def __iter__(self) -> Iterator[Frame]:
        for k in range(len(self._depth)):
            image = None if self._image is None else _uint8(np.asarray(self._image[k]), f"{self.path} image {k}")
            stamp = None if self._stamps is None else float(self._stamps[k])
            yield Frame(stamp, np.asarray(self._depth[k]), image, f"frame {k}")


class VideoFrames:
    """The frames of a video file, decoded in order with PyAV as uint8 BGR, with their presentation
    times in seconds."""

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        av = load("av", "reading videos")
        try:
            with av.open(str(self.path)) as container:
                stream = container.streams.video[0]
                self._count = stream.frames or sum(1 for _ in container.decode(video=0))
        except (av.error.FFmpegError, IndexError) as exc:
            raise ValueError(f"{self.path} cannot be read as a video: {exc}") from None

    def __len__(self) -> int:
        return self._count

    def __iter__(self) -> Iterator[Frame]:
        av = load("av", "reading videos")
        with av.open(str(self.path)) as container:
            for k, picture in enumerate(container.decode(video=0)):
                stamp = None if picture.time is None else float(picture.time)
                yield Frame(stamp, None, picture.to_ndarray(format="bgr24"), f"{self.path.name} frame {k}")
