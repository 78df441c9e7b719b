"""Real recordings, scored as a stabiliser is: ITF, the interframe transformation fidelity (the mean
PSNR of consecutive gray frames over their common valid area), before and after each method's
compensation, with the fractions of pairs not estimated, harmed and helped, and the time a pair.

A recording is a folder in the TUM RGB-D layout (``depth.txt`` and ``rgb.txt`` listing timestamped
PNGs, paired by nearest timestamp within 20 ms as the benchmark's ``associate.py`` does; depth is
uint16 metres × 5000) or a folder of ``frame-XXXXXX.color.*`` and ``frame-XXXXXX.depth.png`` pairs.
``egocomp evaluate --real DIR`` runs it.

Where the folder holds camera poses too (TUM RGB-D's ``groundtruth.txt``, 7-Scenes'
``frame-XXXXXX.pose.txt``) and the intrinsics are given, :func:`evaluate` also scores every method
against the true in-plane motion (:mod:`egocomp.lab.groundtruth`): the methods that read depth only
against the poses at the depth frames' instants, those that read the image against the poses at the
images'.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any, Optional

import numpy as np

from .. import _arrays
from .._arrays import number
from ..camera import Intrinsics
from ..compensation import compensate
from ..config import EstimatorConfig
from ..estimator import Estimator
from ..fidelity import psnr
from ..io import open_recording
from ..motion import Failure, Motion
from . import MissingExtra, evaluation, groundtruth, load
from . import methods as registry

HARMED_DB = 0.5  # a pair is harmed if its PSNR falls this far below doing nothing, helped if above
# The methods a real recording is scored with by default: egocomp's modes and the baselines that
# read depth or the gray image (phase correlation estimates no rotation; ORB is SIFT's cheaper twin).
DEFAULT_METHODS = (
    "egocomp",
    "egocomp-image",
    "egocomp-seed",
    "egocomp-full-size",
    "egocomp-no-prior",
    "egocomp-no-seed",
    "sift-disparity",
    "ecc",
    "icp",
)
# The baselines that read the gray image rather than the depth.
IMAGE_BASELINES = frozenset({"sift-gray", "orb", "ecc", "phase-correlation"})


@dataclass(frozen=True)
class Recording:
    """A real recording: depth frames (uint16 range), the gray frames of the same instants, its
    ground truth if its folder has poses, and its depth camera if it carries the intrinsics."""

    name: str
    depth: list[np.ndarray]
    gray: list[np.ndarray]
    truth: groundtruth.GroundTruth | None = field(default=None, repr=False)
    camera: Camera | None = field(default=None, repr=False)


@dataclass(frozen=True)
class Camera(Intrinsics):
    """A depth camera: its :class:`~egocomp.Intrinsics`, and its depth unit (TUM RGB-D: metres ×
    5000), finite and > 0."""

    depth_scale: float = 5000.0

    def __post_init__(self) -> None:
        super().__post_init__()
        number("Camera.depth_scale", self.depth_scale, low=0.0, low_open=True)


def metres(depth: np.ndarray, camera: Camera) -> np.ndarray:
    """A range frame in metres, float32, NaN where there is no reading."""
    return np.where(depth > 0, depth / camera.depth_scale, np.nan).astype(np.float32)


# A 6-DoF odometry: (its library, the camera, the previous and current range frames as read, their
# gray frames) → the previous → current camera transform (4×4), or None where it found no motion.
Solve = Callable[[ModuleType, Camera, np.ndarray, np.ndarray, np.ndarray, np.ndarray], Optional[np.ndarray]]


@dataclass(frozen=True)
class Odometry:
    """A peer a robotics user would pick, which needs the camera: a library's RGB-D odometry, whose
    6-DoF result :func:`in_plane` projects onto the in-plane model.

    ``library`` is the import it needs (one of :data:`egocomp.lab.LIBRARIES`, imported by
    :func:`egocomp.lab.load` when the method runs), ``solve`` the call, given that module, and
    ``image`` whether it reads the image besides the depth.
    """

    summary: str
    library: str
    solve: Solve
    image: bool


def _opencv(kind: str) -> Solve:
    """OpenCV's RGB-D odometry of the ``cv2.OdometryType`` named ``kind``. It is in OpenCV's main
    module from OpenCV 5 on, so the name is looked up when the method runs, not on import."""

    def solve(
        cv: ModuleType, camera: Camera, prev: np.ndarray, curr: np.ndarray, prev_gray: np.ndarray, curr_gray: np.ndarray
    ) -> Optional[np.ndarray]:
        if not hasattr(cv, kind):
            raise RuntimeError(f"OpenCV's RGB-D odometry needs OpenCV >= 5 (this is OpenCV {cv.__version__})")
        settings = cv.OdometrySettings()
        settings.setCameraMatrix(camera.matrix.astype(np.float32))
        odo = cv.Odometry(getattr(cv, kind), settings, cv.OdometryAlgoType_COMMON)
        d0, d1 = metres(prev, camera), metres(curr, camera)
        if kind == "OdometryType_DEPTH":
            ok, rt = odo.compute(d0, d1)
        else:
            colour = [cv.cvtColor(g, cv.COLOR_GRAY2BGR) for g in (prev_gray, curr_gray)]
            ok, rt = odo.compute(d0, colour[0], d1, colour[1])
        return np.asarray(rt, np.float64) if ok else None

    return solve


def _open3d_rgbd(
    o3d: ModuleType, camera: Camera, prev: np.ndarray, curr: np.ndarray, prev_gray: np.ndarray, curr_gray: np.ndarray
) -> Optional[np.ndarray]:
    """``open3d.pipelines.odometry.compute_rgbd_odometry`` with the hybrid (depth and intensity)
    term, the gray frames as the intensity, and Open3D's defaults (readings up to 3 m)."""
    h, w = prev.shape
    intrinsic = o3d.camera.PinholeCameraIntrinsic(w, h, camera.fx, camera.fy, camera.cx, camera.cy)
    source, target = (
        o3d.geometry.RGBDImage.create_from_color_and_depth(
            o3d.geometry.Image(np.ascontiguousarray(g)),
            o3d.geometry.Image(np.ascontiguousarray(d)),
            depth_scale=camera.depth_scale,
            convert_rgb_to_intensity=True,
        )
        for d, g in ((prev, prev_gray), (curr, curr_gray))
    )
    od = o3d.pipelines.odometry
    hybrid = od.RGBDOdometryJacobianFromHybridTerm()
    ok, rt, _ = od.compute_rgbd_odometry(source, target, intrinsic, np.eye(4), hybrid, od.OdometryOption())
    return np.asarray(rt, np.float64) if ok else None


def _open3d_depth(
    o3d: ModuleType, camera: Camera, prev: np.ndarray, curr: np.ndarray, prev_gray: np.ndarray, curr_gray: np.ndarray
) -> Optional[np.ndarray]:
    """``open3d.t.pipelines.odometry.rgbd_odometry_multi_scale`` point to plane, which reads depth
    only (the legacy ``compute_rgbd_odometry`` has no depth-only term), with Open3D's defaults
    (readings up to 3 m)."""
    source, target = (
        o3d.t.geometry.RGBDImage(
            o3d.t.geometry.Image(np.ascontiguousarray(g)), o3d.t.geometry.Image(np.ascontiguousarray(d))
        )
        for d, g in ((prev, prev_gray), (curr, curr_gray))
    )
    od = o3d.t.pipelines.odometry
    try:
        result = od.rgbd_odometry_multi_scale(
            source,
            target,
            o3d.core.Tensor(camera.matrix),
            o3d.core.Tensor(np.eye(4)),
            depth_scale=camera.depth_scale,
            method=od.Method.PointToPlane,
        )
    except RuntimeError:  # "Singular 6x6 linear system detected, tracking failed": too few points
        return None
    return result.transformation.numpy().astype(np.float64) if result.fitness > 0 else None


# Each estimates the camera's motion from the previous frame to the current one.
ODOMETRY = {
    "odometry-depth": Odometry(
        "OpenCV's RGB-D odometry, depth only", "cv2", _opencv("OdometryType_DEPTH"), image=False
    ),
    "odometry-rgbd": Odometry(
        "OpenCV's RGB-D odometry, depth and image", "cv2", _opencv("OdometryType_RGB_DEPTH"), image=True
    ),
    "open3d-depth": Odometry(
        "Open3D's RGB-D odometry, depth only (point to plane)", "open3d", _open3d_depth, image=False
    ),
    "open3d-rgbd": Odometry(
        "Open3D's RGB-D odometry, depth and image (hybrid term)", "open3d", _open3d_rgbd, image=True
    ),
}


@dataclass(frozen=True)
class SixDof:
    """egocomp's own 6-DoF odometry, which needs the camera: an :class:`~egocomp.Estimator` with
    the camera's intrinsics and the default configuration but for ``changes`` (``EstimatorConfig``
    fields and their values), held for the recording (a stream), given the gray images too if
    ``image``. An ``ablation`` takes one term or start out, and runs only when named."""

    summary: str
    image: bool
    changes: tuple[tuple[str, Any], ...] = ()
    ablation: bool = False


# egocomp's 6-DoF estimates: the in-plane motion is the pose's projection, made in the core.
SIX_DOF = {
    "egocomp-6dof": SixDof("egocomp's 6-DoF odometry, depth only", image=False),
    "egocomp-6dof-image": SixDof("egocomp's 6-DoF odometry, depth and image", image=True),
    "egocomp-6dof-no-lift": SixDof(
        "the depth-only odometry without the lifted in-plane start", False, (("pose_lift", False),), True
    ),
    "egocomp-6dof-no-prior": SixDof(
        "the depth-only odometry without the last pair's pose as a start", False, (("refine_prior", False),), True
    ),
    "egocomp-6dof-image-photometric": SixDof(
        "the odometry with the image, its photometric term alone", True, (("pose_depth", False),), True
    ),
    "egocomp-6dof-image-no-lift": SixDof(
        "the odometry with the image without the lifted in-plane start", True, (("pose_lift", False),), True
    ),
}
ABLATION = tuple(name for name, six in SIX_DOF.items() if six.ablation)
"""The 6-DoF odometry's ablation: each a term or a start taken out (``--methods`` names them)."""


def reads_image(method: str) -> bool:
    """Whether a method (of :func:`resolve`'s names) reads the image, and so is scored against the
    poses at the images' instants."""
    if method in ODOMETRY:
        return ODOMETRY[method].image
    if method in SIX_DOF:
        return SIX_DOF[method].image
    return registry.get(method).images or method in IMAGE_BASELINES


def in_plane(rt: np.ndarray, depth_m: np.ndarray, camera: Camera, *, step: int = 16) -> Motion:
    """The in-plane motion closest to a 6-DoF one: a grid of the previous frame's points (every
    ``step`` pixels with a depth reading) moved by ``rt`` (previous → current camera coordinates),
    projected, and a rigid 2-D transform fitted to where they land
    (:func:`egocomp.lab.groundtruth.fit_in_plane`, which finds the true motion the same way)."""
    return groundtruth.fit_in_plane(rt, depth_m, camera, step=step).motion


def odometry(
    name: str, camera: Camera, prev: np.ndarray, curr: np.ndarray, prev_gray: np.ndarray, curr_gray: np.ndarray
) -> Motion:
    """One of :data:`ODOMETRY` between two range frames (as read: uint16, ``camera.depth_scale`` a
    metre) and their gray frames, projected onto the in-plane model.

    Raises
    ------
    egocomp.lab.MissingExtra
        The method's library is not installed (the message names the extra).
    """
    peer = ODOMETRY[name]
    rt = peer.solve(load(peer.library, name), camera, prev, curr, prev_gray, curr_gray)
    if rt is None:
        return Motion.failed(Failure.NO_FIT, prev.shape, reason=f"{peer.summary} found no motion")
    return in_plane(rt, metres(prev, camera), camera)


def load_recording(path: Path | str, *, frames: int | None = None) -> Recording:
    """A recording with images, read with :func:`egocomp.io.open_recording` (the TUM RGB-D layout, a
    folder of ``frame-XXXXXX.{color.*,depth.png}`` or of ``depth/`` beside ``rgb/``, a ROS bag, …):
    the instants with both a depth frame and an image, the images as gray
    (``cv2.COLOR_BGR2GRAY``), the poses of the folder, if any, as its ``truth``, and the intrinsics
    it carries (:attr:`egocomp.io.Recording.intrinsics`: a 7-Scenes ``camera-intrinsics.txt``, a
    bag's ``camera_info``), if any, with its depth scale as its ``camera``.

    Parameters
    ----------
    path : path
        The recording.
    frames : int, optional
        Only the first this many frames.

    Raises
    ------
    FileNotFoundError
        Nothing a reader opens (:func:`egocomp.io.open_recording` names what it looked for), a
        recording without images, or a frame that cannot be read.
    ValueError
        Poses that do not read (:func:`egocomp.lab.groundtruth.find`), or a recording that does
        not open.
    """
    root = Path(path)
    depths: list[np.ndarray] = []
    grays: list[np.ndarray] = []
    names: list[str] = []
    stamps: list[float | None] = []
    opened = open_recording(root)
    if not opened.has_images:
        raise FileNotFoundError(f"{root} has no images: the real evaluation scores methods by the images' ITF")
    for frame in opened:
        if frames is not None and len(depths) == frames:
            break
        if frame.depth is None and frame.image is not None and (frame.error or "").startswith("no depth"):
            continue  # an image with no depth near it, as the benchmark's association drops it
        if frame.error is not None or frame.depth is None or frame.image is None:
            raise FileNotFoundError(frame.error or f"{frame.name} has no image")
        depths.append(frame.depth)
        grays.append(_arrays.gray(frame.image, f"{frame.name}'s image"))
        names.append(frame.name)
        stamps.append(frame.timestamp)
    known = opened.intrinsics
    camera = None
    if known is not None and opened.depth_scale is not None:
        camera = Camera(known.fx, known.fy, known.cx, known.cy, opened.depth_scale)
    return Recording(root.name, depths, grays, groundtruth.find(root, names, stamps), camera)


def nearness_u8(prev: np.ndarray, curr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two range frames as 8-bit nearness over their joint valid range (1…255, 0 = no reading),
    for the baselines that read uint8 disparity."""
    valid = (prev > 0, curr > 0)
    values = np.concatenate([prev[valid[0]], curr[valid[1]]]).astype(np.float64)
    if values.size == 0:
        return np.zeros(prev.shape, np.uint8), np.zeros(curr.shape, np.uint8)
    lo, hi = float(values.min()), float(values.max())
    span = max(hi - lo, 1e-9)
    out = []
    for frame, ok in zip((prev, curr), valid):
        n = 1.0 + (hi - frame.astype(np.float64)) / span * 254.0  # nearer is brighter
        out.append(np.where(ok, np.rint(n), 0).astype(np.uint8))
    return out[0], out[1]


@dataclass(frozen=True)
class Row:
    """One method at one stride on one recording.

    ``raw_itf`` is the ITF of doing nothing, ``gain`` the mean of each pair's PSNR after
    compensation (over the area both frames cover) minus its PSNR before; ``not_ok``, ``harmed``
    and ``helped`` are fractions of the pairs.
    """

    recording: str
    method: str
    stride: int
    pairs: int
    raw_itf: float
    gain: float
    not_ok: float
    harmed: float
    helped: float
    ms_per_pair: float


def _estimates(
    method: str, rec: Recording, stride: int, camera: Camera | None, bar: evaluation._Progress | None = None
) -> tuple[list[Motion], list[float]]:
    pairs = [(k, k + stride) for k in range(0, len(rec.depth) - stride, stride)]
    motions, ms = [], []
    what = f"stride {stride} {method}"
    if needs_camera(method):
        assert camera is not None  # score checks
        estimate = camera_stream(method, camera)
        for i, j in pairs:
            start = time.perf_counter()
            motions.append(estimate(rec.depth[i], rec.depth[j], rec.gray[i], rec.gray[j]))
            ms.append((time.perf_counter() - start) * 1e3)
            if bar is not None:
                bar.step(1, what)
        return motions, ms
    estimator = registry.estimator(method)
    disparity = registry.get(method).estimator == "baseline"
    for i, j in pairs:
        prev, curr = rec.depth[i], rec.depth[j]
        if disparity:
            prev, curr = nearness_u8(prev, curr)
        start = time.perf_counter()
        m = registry.estimate(method, prev, curr, rec.gray[i], rec.gray[j], estimator=estimator)
        ms.append((time.perf_counter() - start) * 1e3)
        motions.append(m)
        if bar is not None:
            bar.step(1, what)
    return motions, ms


def needs_camera(method: str) -> bool:
    """Whether a method estimates the camera's 6-DoF motion (:data:`ODOMETRY`, :data:`SIX_DOF`),
    and so needs its intrinsics."""
    return method in ODOMETRY or method in SIX_DOF


def camera_stream(method: str, camera: Camera) -> Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], Motion]:
    """One of :data:`ODOMETRY` or :data:`SIX_DOF` as a stream's estimate of each pair: (previous
    and current range frames as read, their gray frames) → the in-plane motion; egocomp's
    odometry holds one :class:`~egocomp.Estimator` over the stream."""
    if method in ODOMETRY:
        return lambda prev, curr, prev_gray, curr_gray: odometry(method, camera, prev, curr, prev_gray, curr_gray)
    six = SIX_DOF[method]
    config = dataclasses.replace(EstimatorConfig(), **dict(six.changes))
    stream = Estimator(config, intrinsics=Intrinsics(camera.fx, camera.fy, camera.cx, camera.cy))

    def estimate(prev: np.ndarray, curr: np.ndarray, prev_gray: np.ndarray, curr_gray: np.ndarray) -> Motion:
        images = {"prev_image": prev_gray, "curr_image": curr_gray} if six.image else {}
        return stream.estimate(prev, curr, **images)

    return estimate


def left_out(method: str, camera: Camera | None) -> str | None:
    """Why a method of the default set cannot run on this recording, None if it can."""
    if not needs_camera(method):
        return None
    if camera is None:
        return (
            "it needs the depth camera's intrinsics: the recording carries none (camera-intrinsics.txt, a "
            "bag's camera_info) and --intrinsics fx,fy,cx,cy was not given"
        )
    if method in SIX_DOF:
        return None
    try:
        load(ODOMETRY[method].library, method)
    except MissingExtra as exc:
        return str(exc)
    return None


def resolve(names: Iterable[str]) -> tuple[str, ...]:
    """The methods' names (the registry's per-pair methods, :data:`ODOMETRY` and :data:`SIX_DOF`),
    each once; ``ValueError`` naming an unknown one."""
    out = [n if n in ODOMETRY or n in SIX_DOF else registry.resolve([n], per_pair=True)[0] for n in names]
    return tuple(dict.fromkeys(out))


def _checked(methods: Iterable[str], strides: Sequence[int], rec: Recording, camera: Camera | None) -> tuple[str, ...]:
    names = resolve(methods)
    for method in names:
        if (method in ODOMETRY or method in SIX_DOF) and camera is None:
            raise ValueError(f"{method} needs the camera's intrinsics (--intrinsics fx,fy,cx,cy)")
        if method in ODOMETRY:
            load(ODOMETRY[method].library, method)
    for stride in strides:
        if stride < 1 or stride >= len(rec.depth):
            raise ValueError(f"stride must be in 1..{len(rec.depth) - 1}, got {stride}")
    return names


def _raw_psnrs(rec: Recording, stride: int) -> list[float]:
    """The PSNR of each pair of gray frames ``k`` and ``k + stride`` of a stride, as they are."""
    everywhere = np.ones(rec.gray[0].shape, bool)
    return [psnr(rec.gray[k], rec.gray[k + stride], everywhere) for k in range(0, len(rec.depth) - stride, stride)]


def _compensated_psnr(rec: Recording, k: int, stride: int, motion: Motion) -> float:
    """The PSNR of gray frame ``k`` and frame ``k + stride`` compensated by ``motion``, over the
    area both show."""
    covered = compensate(np.ones(rec.gray[0].shape, np.float32), motion) > 0.999
    return psnr(rec.gray[k], compensate(rec.gray[k + stride], motion), covered)


def _itf(
    rec: Recording, stride: int, estimates: dict[str, tuple[list[Motion], list[float]]], raw: list[float]
) -> list[Row]:
    """The ITF rows of one stride, from each method's estimates and times and the pairs' PSNRs as
    they are (:func:`_raw_psnrs`)."""
    idx = list(range(0, len(rec.depth) - stride, stride))
    rows = []
    for method, (motions, ms) in estimates.items():
        gains = np.array([_compensated_psnr(rec, k, stride, m) - r for k, m, r in zip(idx, motions, raw)])
        rows.append(
            Row(
                rec.name,
                method,
                stride,
                len(idx),
                float(np.mean(raw)),
                float(gains.mean()),
                float(np.mean([not m.ok for m in motions])),
                float(np.mean(gains < -HARMED_DB)),
                float(np.mean(gains > HARMED_DB)),
                float(np.median(ms)),
            )
        )
    return rows


def score(
    rec: Recording,
    methods: Iterable[str] = DEFAULT_METHODS,
    strides: Sequence[int] = (1, 3),
    camera: Camera | None = None,
) -> list[Row]:
    """Every method at every stride on a recording, by ITF (egocomp's on an :class:`Estimator` held
    for each run, as a stream's caller would); the odometry needs the ``camera``.

    Raises
    ------
    ValueError
        An unknown method, a stride out of range, or an odometry without the ``camera``.
    egocomp.lab.MissingExtra
        An odometry whose library is not installed (before any method runs).
    """
    names = _checked(methods, strides, rec, camera)
    return [
        row
        for s in strides
        for row in _itf(rec, s, {m: _estimates(m, rec, s, camera) for m in names}, _raw_psnrs(rec, s))
    ]


@dataclass(frozen=True)
class Report:
    """A recording scored by ITF and, where it has poses and the camera is known, against the
    ground truth.

    Attributes
    ----------
    itf : list of Row
    truth : list of egocomp.lab.groundtruth.Row
        Each stride's pairs without compensation (``"none"``), then every method: at the depth
        frames' instants if it reads depth only, else at the images' and then, for comparison, at
        the depth frames'. Empty without poses or the camera.
    references : list of egocomp.lab.groundtruth.Reference
        What the truth itself is worth at each stride: its fit's residual and its floor.
    left_out : dict of str to str
        The methods of the default set that did not run, each with the reason (no intrinsics, a
        library missing).
    """

    itf: list[Row]
    truth: list[groundtruth.Row]
    references: list[groundtruth.Reference]
    left_out: dict[str, str] = field(default_factory=dict)


def evaluate(
    rec: Recording,
    methods: Iterable[str] | None = None,
    strides: Sequence[int] = (1, 3),
    camera: Camera | None = None,
    *,
    progress: bool = False,
) -> Report:
    """:func:`score`, and, if the recording has a ``truth`` and the ``camera`` is known, every
    method's error against the true in-plane motion (from the same estimates): the methods that
    read depth only against the poses at the depth frames' instants, those that read the image
    (:func:`reads_image`) against the poses at the images' (and at the depth frames', for
    comparison).

    Parameters
    ----------
    rec : Recording
    methods : iterable of str, optional
        The methods to run; each must be able to. By default :data:`DEFAULT_METHODS` and every
        :data:`SIX_DOF` (but the :data:`ABLATION`) and :data:`ODOMETRY` that can run: one without
        the camera or its library is left out, and the report's ``left_out`` says why.
    strides : sequence of int
    camera : Camera, optional
        The depth camera; by default the recording's own (``rec.camera``), if it carries one.
    progress : bool
        Progress on stderr, in pairs (a bar on a terminal, else a line each tenth of the pairs).

    Raises
    ------
    ValueError
        As :func:`score`, or poses too few to measure their noise.
    egocomp.lab.MissingExtra
        As :func:`score`.
    """
    camera = camera if camera is not None else rec.camera
    skipped: dict[str, str] = {}
    if methods is None:
        defaults = (*DEFAULT_METHODS, *(m for m, six in SIX_DOF.items() if not six.ablation), *ODOMETRY)
        reasons = {m: left_out(m, camera) for m in defaults}
        skipped = {m: why for m, why in reasons.items() if why is not None}
        methods = [m for m, why in reasons.items() if why is None]
    names = _checked(methods, strides, rec, camera)
    total = sum(len(range(0, len(rec.depth) - s, s)) for s in strides) * len(names)
    bar = evaluation._Progress(total, enabled=progress)
    estimates = {s: {m: _estimates(m, rec, s, camera, bar) for m in names} for s in strides}
    raw = {s: _raw_psnrs(rec, s) for s in strides}
    itf = [row for s in strides for row in _itf(rec, s, estimates[s], raw[s])]
    if rec.truth is None or camera is None:
        return Report(itf, [], [], skipped)
    truth, rows, references = rec.truth, [], []

    def depth_m(k: int) -> np.ndarray:
        return metres(rec.depth[k], camera)

    for stride, by_method in estimates.items():
        pairs = [(k, k + stride) for k in range(0, len(rec.depth) - stride, stride)]
        fits = {at: groundtruth.truths(truth, pairs, depth_m, camera, at) for at in ("depth", "image")}
        still = [Motion(shape=rec.depth[0].shape)] * len(pairs)
        rows.append(groundtruth.summarise(rec.name, groundtruth.NONE, stride, "depth", still, fits["depth"]))
        for method, (motions, _) in by_method.items():
            instants: tuple[groundtruth.Instants, ...] = ("image", "depth") if reads_image(method) else ("depth",)
            rows += [groundtruth.summarise(rec.name, method, stride, at, motions, fits[at]) for at in instants]
        gains = (
            _truth_gain(rec, stride, fits["depth"], raw[stride]),
            _truth_gain(rec, stride, fits["image"], raw[stride]),
        )
        references.append(
            groundtruth.reference(rec.name, truth, stride, pairs, fits["depth"], fits["image"], depth_m, camera, gains)
        )
    return Report(itf, rows, references, skipped)


def _truth_gain(rec: Recording, stride: int, fits: Sequence[groundtruth.Fit | None], raw: list[float]) -> float:
    """The ITF gain (dB) of compensating each pair of a stride by its true in-plane motion, as
    :func:`score` scores a method's motions (``raw`` the pairs' PSNRs as they are; a pair without a
    true motion left out), NaN if none has one."""
    every = zip(range(0, len(rec.depth) - stride, stride), fits, raw)
    pairs = [(k, fit, r) for k, fit, r in every if fit is not None and fit.motion.ok]
    if not pairs:
        return math.nan
    return float(np.mean([_compensated_psnr(rec, k, stride, f.motion) - r for k, f, r in pairs]))


def markdown(rows: Sequence[Row], reasons: dict[str, str] | None = None) -> str:
    """The rows as a Markdown table, then the methods left out, each with its reason (``reasons``)."""
    lines = [
        "| recording | stride | method | pairs | raw ITF dB | gain dB | not ok | harmed | helped | ms a pair |",
        "| --- | --: | --- | --: | --: | --: | --: | --: | --: | --: |",
    ]
    for r in rows:
        lines.append(
            f"| {r.recording} | {r.stride} | {r.method} | {r.pairs} | {r.raw_itf:.2f} | {r.gain:+.2f} | "
            f"{r.not_ok:.1%} | {r.harmed:.1%} | {r.helped:.1%} | {r.ms_per_pair:.2f} |"
        )
    if reasons:
        lines += ["", "Left out:", *(f"- {method}: {why}" for method, why in reasons.items())]
    return "\n".join(lines)


def write(rows: Sequence[Row], out_dir: Path | str, *, report: Report | None = None) -> dict[str, Path]:
    """``real.md`` and ``real.json`` in ``out_dir``; with a ``report`` that has ground-truth rows,
    ``groundtruth.md`` (its two tables) and ``groundtruth.json`` (``{"rows": [...], "references":
    [...]}``) too."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"md": out / "real.md", "json": out / "real.json"}
    paths["md"].write_text(markdown(rows, None if report is None else report.left_out) + "\n")
    paths["json"].write_text(json.dumps([asdict(r) for r in rows], indent=1) + "\n")
    if report is not None and report.truth:
        paths["truth_md"] = out / "groundtruth.md"
        paths["truth_json"] = out / "groundtruth.json"
        paths["truth_md"].write_text(groundtruth.markdown(report.truth, report.references) + "\n")
        doc = {"rows": [asdict(r) for r in report.truth], "references": [asdict(f) for f in report.references]}
        paths["truth_json"].write_text(json.dumps(doc, indent=1) + "\n")
    return paths
