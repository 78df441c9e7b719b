"""The camera's trajectory and its smoothing: what the stabiliser keeps of the motion and what it
removes.

A trajectory is the cumulative motion from the first frame to each frame (a :class:`Motion`, or as
an (N, 3) array of ``(x, y, a)``: the translation in pixels and the rotation in degrees). Smoothing
it gives the path of a virtual camera that moves as the robot means to (a turn, a walk along a
corridor) without the sway, bob and roll of each step; each frame is then warped from the real
camera to the virtual one by its *correction* (:func:`correction`), and shown through a crop window
that the path's mode may zoom (:attr:`Smoother.zoom`).

Every mode is a value with a streaming :class:`Smoother` behind it: :meth:`Smoother.push` takes each
frame's cumulative motion and gives the corrections now decided, in frame order, and
:meth:`Smoother.finish` gives the rest. A mode's :attr:`latency` is how many frames after its own a
frame's correction can come out.

- :class:`L1Path`: the L1-optimal camera path of Grundmann, Kwatra and Essa (CVPR 2011), the method
  behind YouTube's stabiliser. It minimises the weighted L1 norms of the path's first three
  derivatives, so the path holds still, pans at a constant rate or eases between them, under the
  constraint that the crop window stays inside every warped frame: no black border can appear.
  HiGHS solves the linear programme (through highspy) in overlapping windows, so time
  and memory grow linearly with the length. With a short lookahead it is a receding horizon, the
  live form (:func:`live`), whose windows plan past their newest frame to meet the camera where its
  velocity predicts it.
- :class:`Centred`: a Gaussian of σ = radius / 2 over the frames within ``radius`` of each frame,
  on both sides. It keeps a constant pan exactly: beyond each end the trajectory is continued by
  its point reflection about the end of the least-squares line through the last ``radius + 1``
  frames, which continues a straight line as itself. It does not bound the correction, so borders
  can show.
- :class:`Causal`: the exponential moving average ``s_k = s_{k−1} + (x_k − s_{k−1}) / (radius +
  1)``, with no latency. It trails a constant pan by ``radius`` frames and never amplifies a shake:
  at every frequency what it leaves of the motion is no more than the motion. With a ``crop`` it
  clamps each correction so that the crop window stays covered, and follows the camera where the
  clamp holds it.
- :class:`Lock`: the tripod, every frame warped onto the first; with ``reanchor``, onto the current
  frame again whenever the reference leaves more than that share of the view.

Given a camera's intrinsics (:meth:`Mode.smoother`'s ``camera``), every mode smooths the camera's
3-D rotation instead, as a gimbal would: the rotations of the cumulative motions' poses, on SO(3),
each correction a rotation rendered by its homography (``egocomp.compensate(...,
model="rotation")``; the conventions' "Compensating a 3-D rotation").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ._arrays import integer
from .camera import Intrinsics
from .motion import Motion, rigid_rows

__all__ = [
    "Causal",
    "Centred",
    "L1Path",
    "Lock",
    "Mode",
    "Smoother",
    "centred_at",
    "correction",
    "follow",
    "live",
    "smooth_causal",
    "smooth_centred",
    "trajectory",
    "uncovered",
    "virtual",
]


def trajectory(cumulative: Sequence[Motion]) -> np.ndarray:
    """The (N, 3) array ``(x, y, a)`` of cumulative motions. Composed motions add their rotations
    without wrapping, so a robot that turns through 180° keeps counting and the smoothing sees no
    jump."""
    return np.array([(m.tx, m.ty, m.rotation_deg) for m in cumulative], np.float64).reshape(-1, 3)


def correction(cumulative: Motion, smoothed: np.ndarray) -> Motion:
    """The motion from the virtual camera at ``smoothed`` (x, y, a) to the real camera at
    ``cumulative``: :func:`egocomp.compensate` with it warps the real frame onto the virtual one.

    The cumulative motion C is the smoothed motion S followed by this one, C = S ∘ R, so
    R = S⁻¹ ∘ C; a locked stabiliser has S the identity and R = C.
    """
    x, y, a = (float(v) for v in smoothed)
    return Motion(a, x, y, shape=cumulative.shape).inverse().compose(cumulative)


def virtual(cumulative: Motion, fix: Motion) -> np.ndarray:
    """The virtual camera's ``(x, y, a)`` that ``fix`` warps the frame at ``cumulative`` onto: the
    inverse of :func:`correction`, S = C ∘ R⁻¹."""
    s = cumulative.compose(fix.inverse())
    return np.array([s.tx, s.ty, s.rotation_deg])


def uncovered(fix: Motion, shape: tuple[int, int], zoom: float = 1.0) -> float:
    """The share of the output that no input pixel covers when a frame of ``shape`` (H, W) is
    compensated with ``fix`` and magnified by ``zoom`` about the centre
    (:func:`egocomp.quality.uncovered_share` of that warp).

    Output pixel p samples the input at ``fix.matrix · (c + (p − c) / zoom)``; the input-to-output
    map is that map's inverse.
    """
    from .quality import uncovered_share

    h, w = shape
    if min(h, w) < 2:
        return 0.0
    c = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    magnify = np.eye(3)
    magnify[:2, :2] /= zoom
    magnify[:2, 2] = c * (1.0 - 1.0 / zoom)
    sample = np.array(rigid_rows(fix.rotation_deg, fix.tx, fix.ty, shape) + [[0.0, 0.0, 1.0]]) @ magnify
    return uncovered_share(np.linalg.inv(sample), shape)


def _checked(path: np.ndarray, radius: int) -> np.ndarray:
    integer("smoothing_radius", radius, low=0)
    p = np.asarray(path, np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"trajectory must have shape (N, 3), got {p.shape}")
    return p


def smooth_centred(path: np.ndarray, radius: int) -> np.ndarray:
    """The trajectory under a centred Gaussian of σ = radius / 2 over ±radius frames
    (:class:`Centred`).

    Parameters
    ----------
    path : ndarray of shape (N, 3)
        ``(x, y, a)`` per frame (:func:`trajectory`).
    radius : int
        Frames on each side; 0 returns the trajectory itself.

    Returns
    -------
    ndarray of shape (N, 3)
    """
    p = _checked(path, radius)
    return np.array([centred_at(p, radius, k) for k in range(len(p))]).reshape(-1, 3)


def centred_at(path: np.ndarray, radius: int, k: int) -> np.ndarray:
    """Frame k of :func:`smooth_centred`, from the trajectory as far as it is known: exact once
    ``path`` holds frame ``k + radius`` (or is the whole trajectory), so that a stream can give frame
    k out ``radius`` frames after it came in.

    Parameters
    ----------
    path : ndarray of shape (N, 3)
        ``(x, y, a)`` per frame, frames 0 … N − 1.
    radius : int
        Frames on each side.
    k : int
        The frame, in 0 … N − 1.

    Returns
    -------
    ndarray of shape (3,)
    """
    n = len(path)
    if radius == 0 or n < 2:
        return np.array(path[k], np.float64)
    offsets = np.arange(-radius, radius + 1)
    weights = np.exp(-0.5 * (offsets / (radius / 2.0)) ** 2)
    m = min(radius + 1, n)
    # The right end's anchor only once the window reaches beyond the frames known: the end.
    anchors = (_line_end(path[:m][::-1]), _line_end(path[n - m :]) if k + radius >= n else path[n - 1])
    window = np.array([_reflect(path, i, anchors) for i in range(k - radius, k + radius + 1)])
    return (weights @ window) / weights.sum()


def _line_end(window: np.ndarray) -> np.ndarray:
    """The least-squares line through consecutive frames, at the last of them."""
    m = len(window)
    if m < 3:
        return window[-1].copy()
    i = np.arange(m, dtype=np.float64) - (m - 1) / 2.0  # centred, so slope and mean decouple
    mean = window.mean(axis=0)
    return mean + (i @ (window - mean)) / (i @ i) * i[-1]


def _reflect(p: np.ndarray, i: int, anchors: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Frame i of the trajectory continued beyond its ends by point reflection about each end's
    anchor, repeated for indices more than a length away."""
    n = len(p)
    if 0 <= i < n:
        return p[i]
    if i < 0:
        return 2 * anchors[0] - _reflect(p, -i, anchors)
    return 2 * anchors[1] - _reflect(p, 2 * (n - 1) - i, anchors)


def smooth_causal(path: np.ndarray, radius: int) -> np.ndarray:
    """The trajectory under the exponential moving average of time constant ``radius`` frames,
    from the first frame's value (:func:`follow`, frame by frame; :class:`Causal` without a crop).

    Parameters
    ----------
    path : ndarray of shape (N, 3)
        ``(x, y, a)`` per frame (:func:`trajectory`).
    radius : int
        The filter's time constant and a constant pan's lag, in frames; 0 returns the trajectory.

    Returns
    -------
    ndarray of shape (N, 3)
    """
    p = _checked(path, radius)
    out = p.copy()
    for k in range(1, len(p)):
        out[k] = follow(out[k - 1], p[k], radius)
    return out


def follow(smoothed: np.ndarray, value: np.ndarray, radius: int) -> np.ndarray:
    """One step of the causal filter: the smoothed trajectory moved towards the new frame's value by
    1 / (radius + 1) of the way."""
    return smoothed + (np.asarray(value, np.float64) - smoothed) / (radius + 1)


class Smoother:
    """A mode's smoothing of one stream (from :meth:`Mode.smoother`).

    :meth:`push` takes each frame's cumulative motion and returns the corrections that are now
    decided, the earliest frames first; :meth:`finish` returns the rest at the stream's end. Every
    frame pushed gets exactly one correction, in order. A smoother holds only the frames its mode
    still reads, so a stream of any length takes the same memory.

    Attributes
    ----------
    zoom : float
        The magnification of the crop window every correction is shown through (1: the whole
        frame); fixed before the first correction comes out.
    """

    zoom: float = 1.0

    def __init__(self, shape: tuple[int, int], camera: Intrinsics | None = None) -> None:
        self.shape = shape
        self.model: _Plane | _Gimbal = _Plane(shape) if camera is None else _Gimbal(shape, camera)
        self._cumulative: list[Motion] = []  # the frames from frame self._first on
        self._first = 0
        self._done = 0

    @property
    def _pushed(self) -> int:
        """The frames pushed so far."""
        return self._first + len(self._cumulative)

    def _since(self, k: int) -> list[Motion]:
        """The cumulative motions from frame ``k`` (one still held) to the newest."""
        return self._cumulative[k - self._first :]

    def _forget(self, k: int) -> None:
        """Drop the frames before frame ``k``: the mode reads none of them again."""
        if k > self._first:
            del self._cumulative[: k - self._first]
            self._first = k

    def push(self, cumulative: Motion) -> list[Motion]:
        """This frame's cumulative motion; the corrections now decided."""
        self._cumulative.append(cumulative)
        return self._release(final=False)

    def finish(self) -> list[Motion]:
        """The corrections of every frame not yet given."""
        return self._release(final=True)

    def _release(self, *, final: bool) -> list[Motion]:
        raise NotImplementedError

    def _emit(self, fixes: list[Motion], *, keep: int = 0) -> list[Motion]:
        """Give ``fixes``, the next frames' corrections, and forget all but the last ``keep``
        frames before the first frame still undecided."""
        self._done += len(fixes)
        self._forget(self._done - keep)
        return fixes


class Mode:
    """A smoothing mode: a value that makes a :class:`Smoother` for each stream."""

    @property
    def latency(self) -> int:
        """The most frames after a frame's own that its correction comes out."""
        return 0

    def smoother(self, shape: tuple[int, int], camera: Intrinsics | None = None) -> Smoother:
        """A new stream's smoother, for frames of ``shape`` (H, W): of the in-plane path, or with
        the ``camera``'s intrinsics of its rotation (the cumulative motions' poses), on SO(3)."""
        raise NotImplementedError

    @property
    def crop_window(self) -> float | str | None:
        """The share of each side the output keeps (None: the whole frame)."""
        return None


def _share(name: str, value: object, *, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    v = float(value)
    if not (low <= v <= high):
        raise ValueError(f"{name} must be in [{low}, {high}], got {value!r}")
    return v


MIN_CROP = 0.5
"""The smallest crop a path keeps: a quarter of the frame's area (the zoom's 2× cap)."""


@dataclass(frozen=True)
class Lock(Mode):
    """The tripod: every frame warped onto the reference (the first frame).

    Parameters
    ----------
    reanchor : float, optional
        Take the current frame as the new reference whenever the reference would leave more than
        this share of the view uncovered (in (0, 1]); None never does. On hand-held footage a lock
        otherwise ends in black frames.
    """

    reanchor: float | None = None

    def __post_init__(self) -> None:
        if self.reanchor is not None:
            _share("reanchor", self.reanchor, low=1e-6, high=1.0)

    def smoother(self, shape: tuple[int, int], camera: Intrinsics | None = None) -> Smoother:
        return _Locked(shape, camera, self.reanchor)


class _Locked(Smoother):
    def __init__(self, shape: tuple[int, int], camera: Intrinsics | None, reanchor: float | None) -> None:
        super().__init__(shape, camera)
        self.reanchor = reanchor
        self.anchor = self.model.origin()

    def _release(self, *, final: bool) -> list[Motion]:
        out: list[Motion] = []
        model = self.model
        for c in self._since(self._done):
            fix = model.correction(c, self.anchor)
            if self.reanchor is not None and model.uncovered(fix) > self.reanchor:
                self.anchor = model.value(c)
                fix = model.correction(c, self.anchor)
            out.append(fix)
        return self._emit(out)


@dataclass(frozen=True)
class Centred(Mode):
    """The centred Gaussian of σ = radius / 2 over ±``radius`` frames (:func:`smooth_centred`), for
    recordings: a frame's correction comes out ``radius`` frames after it. Borders can show."""

    radius: int = 25

    def __post_init__(self) -> None:
        integer("smoothing_radius", self.radius, low=0, high=100_000)

    @property
    def latency(self) -> int:
        return self.radius

    def smoother(self, shape: tuple[int, int], camera: Intrinsics | None = None) -> Smoother:
        return _CentredSmoother(shape, camera, self.radius)


class _CentredSmoother(Smoother):
    def __init__(self, shape: tuple[int, int], camera: Intrinsics | None, radius: int) -> None:
        super().__init__(shape, camera)
        self.radius = radius
        self._values: list[np.ndarray] = []  # the path's value at each frame held

    def _release(self, *, final: bool) -> list[Motion]:
        if len(self._values) < len(self._cumulative):
            self._values.append(self.model.value(self._cumulative[-1]))
        n, first = self._pushed, self._first
        last = n if final else n - self.radius
        if last <= self._done:
            return []
        # Frame k reads frames k − radius … k + radius, and the first frames' line while
        # k < radius: once k is past that, the frames before k − radius are never read again.
        path = np.array(self._values)
        model = self.model
        fixes = [
            model.correction(self._cumulative[k - first], model.centred(path, self.radius, k - first))
            for k in range(self._done, last)
        ]
        out = self._emit(fixes, keep=self.radius)
        del self._values[: len(self._values) - len(self._cumulative)]
        return out


@dataclass(frozen=True)
class Causal(Mode):
    """The exponential moving average of time constant ``radius`` frames (:func:`follow`), with no
    latency: for live use.

    Parameters
    ----------
    radius : int
        The time constant, and a constant pan's lag, in frames.
    crop : float, optional
        The share of each side of the frame the output keeps (in [0.5, 1]), zoomed back to the
        frame's size. Each correction is then clamped, towards the camera, until the crop window
        lies inside the warped frame, so no border shows; the average continues from the clamped
        path. None shows the whole frame, with borders.
    """

    radius: int = 25
    crop: float | None = None

    def __post_init__(self) -> None:
        integer("smoothing_radius", self.radius, low=0, high=100_000)
        if self.crop is not None:
            _share("crop", self.crop, low=MIN_CROP, high=1.0)

    @property
    def crop_window(self) -> float | None:
        return self.crop

    def smoother(self, shape: tuple[int, int], camera: Intrinsics | None = None) -> Smoother:
        return _CausalSmoother(shape, camera, self.radius, self.crop)


class _CausalSmoother(Smoother):
    def __init__(self, shape: tuple[int, int], camera: Intrinsics | None, radius: int, crop: float | None) -> None:
        super().__init__(shape, camera)
        self.radius = radius
        self.crop = crop
        self.zoom = 1.0 if crop is None else 1.0 / crop
        self.smoothed: np.ndarray | None = None

    def _release(self, *, final: bool) -> list[Motion]:
        out: list[Motion] = []
        model = self.model
        for c in self._since(self._done):
            value = model.value(c)
            self.smoothed = value if self.smoothed is None else model.follow(self.smoothed, value, self.radius)
            fix = model.correction(c, self.smoothed)
            if self.crop is not None:
                clamped = model.clamped(fix, self.crop)
                if clamped is not fix:  # the average goes on from the path the output shows
                    fix, self.smoothed = clamped, model.virtual(c, clamped)
            out.append(fix)
        return self._emit(out)


def _window_inside(fix: Motion, shape: tuple[int, int], crop: float) -> bool:
    """Whether the crop window's corners (through the pixel centres) sample inside the frame."""
    h, w = shape
    half = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    a = math.radians(fix.rotation_deg)
    rot = np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]])
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half * crop
    sampled = corners @ rot.T + np.array([fix.tx, fix.ty])
    return bool(np.all(np.abs(sampled) <= half + 1e-9))


CLAMP_STEPS = 30  # bisection steps of the causal clamp: the scale to 1e-9 of the correction
CLAMP_ROUNDS = 3  # rounds of 64 scales of the rotation's clamp: the scale to 4e-6 of the turn


def _clamped(fix: Motion, shape: tuple[int, int], crop: float) -> Motion:
    """``fix`` scaled towards the identity (which always keeps the window inside) by the least
    that puts the crop window inside the frame."""
    if _window_inside(fix, shape, crop):
        return fix
    lo, hi = 0.0, 1.0
    for _ in range(CLAMP_STEPS):
        mid = 0.5 * (lo + hi)
        if _window_inside(_scaled(fix, mid), shape, crop):
            lo = mid
        else:
            hi = mid
    return _scaled(fix, lo)


def _scaled(fix: Motion, s: float) -> Motion:
    return Motion(s * fix.rotation_deg, s * fix.tx, s * fix.ty, shape=fix.shape)


class _Plane:
    """The in-plane model's path for the smoothers: ``(x, y, a)`` a frame (:func:`trajectory`)."""

    def __init__(self, shape: tuple[int, int]) -> None:
        self.shape = shape

    def origin(self) -> np.ndarray:
        """The path's value at the first frame."""
        return np.zeros(3)

    def value(self, cumulative: Motion) -> np.ndarray:
        """The path's value at a frame."""
        return np.array([cumulative.tx, cumulative.ty, cumulative.rotation_deg])

    def correction(self, cumulative: Motion, smoothed: np.ndarray) -> Motion:
        return correction(cumulative, smoothed)

    def virtual(self, cumulative: Motion, fix: Motion) -> np.ndarray:
        return virtual(cumulative, fix)

    def follow(self, smoothed: np.ndarray, value: np.ndarray, radius: int) -> np.ndarray:
        return follow(smoothed, value, radius)

    def centred(self, path: np.ndarray, radius: int, k: int) -> np.ndarray:
        return centred_at(path, radius, k)

    def inside(self, fix: Motion, crop: float) -> bool:
        return _window_inside(fix, self.shape, crop)

    def clamped(self, fix: Motion, crop: float) -> Motion:
        return _clamped(fix, self.shape, crop)

    def uncovered(self, fix: Motion, zoom: float = 1.0) -> float:
        return uncovered(fix, self.shape, zoom)

    def covering_crop(self, fixes: Sequence[Motion]) -> float:
        """The largest crop whose window every one of ``fixes`` keeps inside its frame."""
        from .compensation import covering_zoom

        return 1.0 / covering_zoom(fixes, self.shape)

    def solve(
        self,
        cumulative: Sequence[Motion],
        crop: float,
        fixed: Sequence[Motion],
        weights: tuple[float, float, float],
        *,
        meet: bool = False,
    ) -> list[Motion]:
        return solve_l1(cumulative, self.shape, crop, fixed=fixed, weights=weights, meet=meet)


class _Gimbal:
    """The rotation model's path for the smoothers: each frame's cumulative rotation Q (3×3, the
    rotation of its cumulative motion's pose), smoothed on SO(3) as a gimbal would.

    A virtual camera turned by V from the first frame shows, at pixel p, what the real camera (at
    Q) shows at ``K C K⁻¹ p`` with the correction ``C = Q Vᵀ``; a correction is a :class:`Motion`
    whose pose is C (:meth:`rotation`). The causal filter moves V along the geodesic towards Q by
    1 / (radius + 1) of the way (a quaternion slerp); the centred Gaussian averages the frames'
    rotations in the tangent space at the frame's own (:func:`centred_at` of the rotation vectors
    ``log(Q_kᵀ Q_j)``); a clamp scales C along its geodesic towards the identity.
    """

    def __init__(self, shape: tuple[int, int], camera: Intrinsics) -> None:
        self.shape = shape
        self.camera = camera
        h, w = shape
        # The rigid fit of a correction's in-plane fields: a 9 × 9 grid over the frame.
        xs, ys = np.meshgrid(np.linspace(0, w - 1, 9), np.linspace(0, h - 1, 9))
        self._grid = np.stack([xs.ravel(), ys.ravel(), np.ones(xs.size)])

    def origin(self) -> np.ndarray:
        return np.eye(3)

    def value(self, cumulative: Motion) -> np.ndarray:
        return self.turn(cumulative)

    @staticmethod
    def turn(m: Motion) -> np.ndarray:
        """The rotation of ``m``'s pose."""
        if m.pose is None:
            raise ValueError(
                "the rotation model smooths the poses of motions estimated with intrinsics, and this motion has none"
            )
        return np.array(m.pose[:3, :3])

    def rotation(self, r: np.ndarray) -> Motion:
        """The correction that turns by ``r``: its pose, and the in-plane motion nearest its
        homography ``K r K⁻¹`` over the frame (least squares on a grid) as its in-plane fields."""
        pose = np.eye(4)
        pose[:3, :3] = r
        mapped = self.camera.homography(r) @ self._grid
        y = mapped[:2] / mapped[2]
        h, w = self.shape
        c = np.array([[(w - 1) / 2.0], [(h - 1) / 2.0]])
        p = self._grid[:2] - c
        y = y - c
        pm, ym = p.mean(axis=1, keepdims=True), y.mean(axis=1, keepdims=True)
        cov = (y - ym) @ (p - pm).T
        # Motion's map about the centre is [[cos a, sin a], [−sin a, cos a]] (p − c) + c + t.
        a = math.atan2(cov[0, 1] - cov[1, 0], cov[0, 0] + cov[1, 1])
        rot = np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]])
        t = (ym - rot @ pm).ravel()
        return Motion(math.degrees(a), float(t[0]), float(t[1]), shape=self.shape, pose=pose)

    def correction(self, cumulative: Motion, smoothed: np.ndarray) -> Motion:
        return self.rotation(self.turn(cumulative) @ smoothed.T)

    def virtual(self, cumulative: Motion, fix: Motion) -> np.ndarray:
        return self.turn(fix).T @ self.turn(cumulative)

    def follow(self, smoothed: np.ndarray, value: np.ndarray, radius: int) -> np.ndarray:
        return smoothed @ _exp(_log(smoothed.T @ value) / (radius + 1))

    def centred(self, path: np.ndarray, radius: int, k: int) -> np.ndarray:
        # centred_at reads the frames within ``radius`` of k, and the first and last radius + 1
        # frames where the window reaches past an end: the rotation vectors of those about Q_k.
        n = len(path)
        start = max(0, min(k - radius, n - 1 - radius))
        end = min(n, k + radius + 1)
        tangents = np.array([_log(path[k].T @ path[j]) for j in range(start, end)])
        return path[k] @ _exp(centred_at(tangents, radius, k - start))

    def corners(self, rotations: np.ndarray, crop: float) -> np.ndarray:
        """Where the crop window's four corners (through the pixel centres) sample under each
        correction's rotation (n, 3, 3): ``K C K⁻¹ q``, homogeneous, (n, 3, 4)."""
        h, w = self.shape
        half = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
        corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half * crop + half
        k = self.camera.matrix
        rays = np.linalg.inv(k) @ np.vstack([corners.T, np.ones(4)])
        return np.einsum("ij,njk,kl->nil", k, rotations, rays)

    def fits(self, rotations: np.ndarray, crop: float) -> np.ndarray:
        """Whether the crop window lies inside the frame under each correction's rotation
        (n, 3, 3): the window maps to a convex quadrilateral, inside when its corners are (and in
        front of the camera)."""
        h, w = self.shape
        mapped = self.corners(rotations, crop)
        ahead = np.all(mapped[:, 2] > 0, axis=1)
        z = np.where(mapped[:, 2:] > 0, mapped[:, 2:], 1.0)
        samples = mapped[:, :2] / z
        ends = np.array([w - 1.0, h - 1.0])[None, :, None]
        return ahead & np.all((samples >= -1e-9) & (samples <= ends + 1e-9), axis=(1, 2))

    def inside(self, fix: Motion, crop: float) -> bool:
        return bool(self.fits(self.turn(fix)[None], crop)[0])

    def clamped(self, fix: Motion, crop: float) -> Motion:
        """``fix`` scaled along its geodesic towards the identity by the least that puts the crop
        window inside the frame, to a part in 64³ of the turn (three rounds of 64 scales)."""
        if self.inside(fix, crop):
            return fix
        v = _log(self.turn(fix))
        lo, hi = 0.0, 1.0
        for _ in range(CLAMP_ROUNDS):
            scales = np.linspace(lo, hi, 65)
            fit = self.fits(_exps(scales[:, None] * v), crop)
            last = int(np.argmin(fit)) - 1  # the scales that fit are a run from lo
            lo, hi = scales[max(last, 0)], scales[max(last, 0) + 1]
        return self.rotation(_exp(lo * v))

    def uncovered(self, fix: Motion, zoom: float = 1.0) -> float:
        from .quality import uncovered_share

        h, w = self.shape
        c = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
        magnify = np.eye(3)
        magnify[:2, :2] /= zoom
        magnify[:2, 2] = c * (1.0 - 1.0 / zoom)
        return uncovered_share(np.linalg.inv(self.camera.homography(self.turn(fix)) @ magnify), self.shape)

    def covering_crop(self, fixes: Sequence[Motion]) -> float:
        lo, hi = MIN_CROP, 1.0
        if all(self.inside(f, hi) for f in fixes):
            return hi
        for _ in range(CLAMP_STEPS):  # a smaller window fits wherever a larger one does
            mid = 0.5 * (lo + hi)
            if all(self.inside(f, mid) for f in fixes):
                lo = mid
            else:
                hi = mid
        return lo

    def solve(
        self,
        cumulative: Sequence[Motion],
        crop: float,
        fixed: Sequence[Motion],
        weights: tuple[float, float, float],
        *,
        meet: bool = False,
    ) -> list[Motion]:
        return solve_l1_rotation(cumulative, self.shape, crop, self.camera, fixed=fixed, weights=weights, meet=meet)


def _exp(v: np.ndarray) -> np.ndarray:
    """The rotation of rotation vector ``v`` (Rodrigues): :func:`_exps` of one."""
    return _exps(np.asarray(v, np.float64)[None])[0]


def _log(r: np.ndarray) -> np.ndarray:
    """The rotation vector of rotation ``r`` (its angle in [0, π]), through its unit quaternion
    (Shepperd's method), which stays accurate near 0 and π."""
    trace = r[0, 0] + r[1, 1] + r[2, 2]
    d = (trace, r[0, 0], r[1, 1], r[2, 2])
    i = int(np.argmax(d))
    if i == 0:
        w = 0.5 * math.sqrt(max(0.0, 1.0 + trace))
        q = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]) / (4.0 * w)
    else:
        a = i - 1
        b, c = (a + 1) % 3, (a + 2) % 3
        qa = 0.5 * math.sqrt(max(0.0, 1.0 + 2.0 * r[a, a] - trace))
        q = np.zeros(3)
        q[a] = qa
        q[b] = (r[b, a] + r[a, b]) / (4.0 * qa)
        q[c] = (r[c, a] + r[a, c]) / (4.0 * qa)
        w = (r[c, b] - r[b, c]) / (4.0 * qa)
        if w < 0:
            q, w = -q, -w
    norm = float(np.linalg.norm(q))
    if norm < 1e-12:
        return 2.0 * q / max(w, 1e-300)
    return (2.0 * math.atan2(norm, w) / norm) * q


# The L1 path's weights on the path's first, second and third derivatives: Grundmann et al.'s
# (w1, w2, w3) = (10, 1, 100), which favour a camera that holds still, then pans at a constant rate,
# with eased (parabolic) transitions between them.
WEIGHTS = (10.0, 1.0, 100.0)
MAX_ROTATION = 0.1
"""The most the L1 path's correction rotates, in radians (5.7°): the constraint's linearised
rotation keeps to a part in 200 of the exact one below it."""
FIXED = 3  # frames of the previous window a window starts from: enough for the third derivative


@dataclass(frozen=True)
class L1Path(Mode):
    """The L1-optimal camera path (Grundmann, Kwatra and Essa, CVPR 2011) under a crop window.

    The correction of frame t (the warp from the virtual camera to the real one) is the update
    transform B_t of the paper: with F_{t+1} the motion from frame t + 1 back to frame t, the path's
    derivatives are the residuals R_t = F_{t+1} B_{t+1} − B_t and their differences, and the
    objective is ``w1 |R|₁ + w2 |ΔR|₁ + w3 |Δ²R|₁`` (:data:`WEIGHTS`) over the translation and the
    rotation (the rotation weighed by the half-diagonal, the pixels it moves a corner). B_t is
    linearised in its rotation, ``[[1, α], [−α, 1]]``, so the objective and the constraint that the
    crop window's corners stay inside frame t are linear; it is applied as the rotation by atan α,
    whose window lies inside the linearised one's, so the constraint holds exactly.

    The path is solved in windows: once ``lookahead + step`` frames past the last decided one are
    in, the window from the three frames before them to the newest is solved, its start held to the
    decided corrections, and its first ``step`` frames are decided.

    With a ``forecast``, a window that ends before the stream does (as a live stream's always do)
    continues past its newest frame by that many predicted frames, the camera keeping its mean
    velocity over as many frames before, and the path meets the predicted camera at the last of
    them: the terminal constraint of a model-predictive controller. Without it a window's path
    holds still until the crop window forces it to move and then rides the window's edge, where the
    camera's shake passes through; with it the path starts a pan it can see coming and keeps its
    margin for what follows. It adds no latency: the predicted frames are planned, never decided.

    Parameters
    ----------
    crop : float or "auto"
        The share of each side of the frame the output keeps, in [0.5, 1] (0.8, the default, keeps
        64 % of the area), zoomed back to the frame's size. ``"auto"`` picks, on the first window, the largest
        crop that holds the path of the centred Gaussian of radius ``steadiness`` with no border
        (:func:`egocomp.compensation.covering_zoom` of its corrections), within [0.5, 0.95]: the
        L1 path is then at least as steady, by its own measure, as that filter.
    lookahead : int
        Frames after a window's decided ones that it also sees.
    step : int
        Frames decided a window.
    steadiness : int
        The radius, in frames, of the centred Gaussian whose path ``"auto"`` makes room for.
    weights : (float, float, float)
        The L1 weights of the path's first, second and third derivatives (:data:`WEIGHTS`).
    forecast : int
        Frames a window that ends before the stream predicts past its newest (0: none).
    """

    crop: float | str = 0.8
    lookahead: int = 30
    step: int = 60
    steadiness: int = 15
    weights: tuple[float, float, float] = WEIGHTS
    forecast: int = 0

    def __post_init__(self) -> None:
        if self.crop != "auto":
            _share("crop", self.crop, low=MIN_CROP, high=1.0)
        integer("lookahead", self.lookahead, low=0, high=100_000)
        integer("step", self.step, low=1, high=100_000)
        integer("steadiness", self.steadiness, low=1, high=100_000)
        integer("forecast", self.forecast, low=0, high=100_000)
        if len(self.weights) != 3 or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0
            for v in self.weights
        ):
            raise ValueError(f"weights must be three finite numbers >= 0, got {self.weights!r}")

    @property
    def latency(self) -> int:
        return self.lookahead + self.step - 1

    @property
    def crop_window(self) -> float | str:
        return self.crop

    def smoother(self, shape: tuple[int, int], camera: Intrinsics | None = None) -> Smoother:
        return _L1Smoother(shape, camera, self)


MAX_AUTO_CROP = 0.95  # the most "auto" keeps: a path needs some room to be smoother than the camera


def live(*, crop: float = 0.8, latency: int = 15) -> L1Path:
    """The L1 path as a receding horizon for a live stream: each frame's correction comes out at
    most ``latency`` frames after it (15: half a second at 30 fps), decided every five frames with
    the frames since in view, and each window's path planned ``latency`` frames further, to meet the
    camera as its velocity over the last ``latency`` frames predicts it (:class:`L1Path`'s
    ``forecast``).

    Parameters
    ----------
    crop : float
        As for :class:`L1Path` (a fixed share: a live stream cannot look ahead to pick one).
    latency : int
        Frames, at least 5.
    """
    integer("latency", latency, low=5, high=100_000)
    step = 5
    return L1Path(crop=crop, lookahead=latency - step + 1, step=step, forecast=latency)


class _L1Smoother(Smoother):
    def __init__(self, shape: tuple[int, int], camera: Intrinsics | None, mode: L1Path) -> None:
        super().__init__(shape, camera)
        self.mode = mode
        self.crop: float | None = None if mode.crop == "auto" else float(mode.crop)
        self.zoom = 1.0 if self.crop is None else 1.0 / self.crop
        self.held: list[Motion] = []  # the corrections of the last FIXED frames decided

    def _release(self, *, final: bool) -> list[Motion]:
        out: list[Motion] = []
        mode = self.mode
        while True:
            decided = self._done + len(out)
            pending = self._pushed - decided
            if pending == 0 or (not final and pending < mode.lookahead + mode.step):
                break
            fixed = self.held
            cumulative = self._since(decided - len(fixed))
            if self.crop is None:
                self.crop = _auto_crop(self.model, cumulative, mode.steadiness)
                self.zoom = 1.0 / self.crop
            ahead = [] if final else _predicted(cumulative, mode.forecast)
            fixes = self.model.solve(cumulative + ahead, self.crop, fixed, mode.weights, meet=bool(ahead))
            take = pending if final and pending <= mode.lookahead + mode.step else mode.step
            new = fixes[len(fixed) : len(fixed) + take]
            self.held = (fixed + new)[-FIXED:]
            out += new
        return self._emit(out, keep=FIXED)  # the next window starts FIXED frames back


def _predicted(cumulative: Sequence[Motion], frames: int) -> list[Motion]:
    """The cumulative motions of the ``frames`` frames after the last of ``cumulative``, the camera
    continuing at its mean velocity over the last ``frames`` of them (as many as there are): each a
    step of 1/k of the motion over those k frames, its rotation (the pose's, if any) the k-th root
    on SO(3) and its translations divided by k."""
    k = min(frames, len(cumulative) - 1)
    if k <= 0:
        return []
    span = cumulative[-1 - k].inverse().compose(cumulative[-1])
    pose = None
    if span.pose is not None:
        pose = np.eye(4)
        pose[:3, :3] = _exp(_log(span.pose[:3, :3]) / k)
        pose[:3, 3] = span.pose[:3, 3] / k
    step = Motion(span.rotation_deg / k, span.tx / k, span.ty / k, shape=span.shape, pose=pose)
    out = [cumulative[-1].compose(step)]
    for _ in range(frames - 1):
        out.append(out[-1].compose(step))
    return out


def _auto_crop(model: _Plane | _Gimbal, cumulative: Sequence[Motion], radius: int) -> float:
    """The largest crop, within [0.5, 0.95], whose window the centred Gaussian's corrections keep
    inside every frame."""
    path = np.array([model.value(c) for c in cumulative])
    fixes = [model.correction(c, model.centred(path, radius, k)) for k, c in enumerate(cumulative)]
    return float(min(MAX_AUTO_CROP, max(MIN_CROP, model.covering_crop(fixes))))


def _centred(m: Motion) -> np.ndarray:
    """The 3×3 matrix of ``m`` in coordinates centred on the image centre."""
    a = math.radians(m.rotation_deg)
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, s, m.tx], [-s, c, m.ty], [0.0, 0.0, 1.0]])


def solve_l1(
    cumulative: Sequence[Motion],
    shape: tuple[int, int],
    crop: float,
    *,
    fixed: Sequence[Motion] = (),
    weights: tuple[float, float, float] = WEIGHTS,
    meet: bool = False,
) -> list[Motion]:
    """The L1-optimal corrections of a stretch of frames (:class:`L1Path`), by HiGHS.

    Parameters
    ----------
    cumulative : sequence of Motion
        Each frame's cumulative motion (with its pose, given a ``camera``).
    shape : (int, int)
        The frames' (H, W).
    crop : float
        The share of each side the crop window keeps, in [0.5, 1].
    fixed : sequence of Motion
        The corrections of the first frames, held as they are (the previous window's).
    weights : (float, float, float)
        The L1 weights of the first, second and third derivatives.
    meet : bool
        Hold the last frame's correction at the identity: the path ends on the camera.

    Returns
    -------
    list of Motion
        One correction a frame, ``fixed`` first.
    """
    n = len(cumulative)
    if n == 0:
        return []
    h, w = shape
    lever = 0.5 * math.hypot(w - 1, h - 1)
    # The path's variables v: (u_t, x_t, y_t) a frame, u = lever · α the rotation as the pixels it
    # moves a corner (so that every coefficient is of order 1).
    mats = np.array([_centred(c) for c in cumulative])
    # F_{t+1} = C_t C_{t+1}⁻¹: frame t + 1's coordinates to frame t's.
    f = np.einsum("tij,tjk->tik", mats[:-1], np.linalg.inv(mats[1:]))
    t = np.arange(n - 1)
    a0, a1 = 3 * t, 3 * t + 3
    ones = np.ones(n - 1)
    # R_t = F_{t+1} B_{t+1} − B_t, with B = [[1, α, x], [−α, 1, y]]: its translation and (weighed by
    # the lever) its rotation part F₁₁ u' + lever · F₁₂ − u; each entry is a residual's coefficient.
    d1 = _Sparse(
        np.concatenate([np.repeat(3 * t, 3), np.repeat(3 * t + 1, 3), np.repeat(3 * t + 2, 2)]),
        np.concatenate(
            [
                np.stack([a1 + 1, a1 + 2, a0 + 1], 1).ravel(),
                np.stack([a1 + 1, a1 + 2, a0 + 2], 1).ravel(),
                np.stack([a1, a0], 1).ravel(),
            ]
        ),
        np.concatenate(
            [
                np.stack([f[:, 0, 0], f[:, 0, 1], -ones], 1).ravel(),
                np.stack([f[:, 1, 0], f[:, 1, 1], -ones], 1).ravel(),
                np.stack([f[:, 0, 0], -ones], 1).ravel(),
            ]
        ),
        3 * (n - 1),
    )
    k1 = np.stack([f[:, 0, 2], f[:, 1, 2], lever * f[:, 0, 1]], 1).ravel()
    # The inequalities G v ≤ g: the crop window's corners, which sample at
    # B q = (q_x + α q_y + x, −α q_x + q_y + y) and must lie within the frame's pixel centres (only
    # the corners on a side bind that side, and α = u / lever); then the rotation's bound.
    hx, hy = crop * (w - 1) / 2.0, crop * (h - 1) / 2.0
    frames = np.arange(n)
    rows, cols, values, bounds = [], [], [], []
    row = 0
    for sign in (1.0, -1.0):
        for q in (-1.0, 1.0):
            # x: sign · (α q_y + x) ≤ bx − hx, the corner at q_x = sign · hx; then y likewise.
            sides = ((1, sign * q * hy, (w - 1) / 2.0 - hx), (2, -sign * q * hx, (h - 1) / 2.0 - hy))
            for axis, coefficient, margin in sides:
                rows += [row + frames, row + frames]
                cols += [3 * frames, 3 * frames + axis]
                values += [np.full(n, coefficient / lever), np.full(n, sign)]
                bounds.append(np.full(n, margin))
                row += n
        rows.append(row + frames)
        cols.append(3 * frames)
        values.append(np.full(n, sign))
        bounds.append(np.full(n, lever * MAX_ROTATION))
        row += n
    limits = _Sparse(np.concatenate(rows), np.concatenate(cols), np.concatenate(values), row)
    held = np.array([(lever * math.tan(math.radians(m.rotation_deg)), m.tx, m.ty) for m in fixed]).ravel()
    out = list(fixed)
    met = [Motion.identity(shape)] if meet and n > len(fixed) else []
    v = _l1_path(d1, k1, limits, np.concatenate(bounds), held, weights, n - len(fixed) - len(met))
    if v is None:
        return out + [Motion.identity(shape)] * (n - len(fixed))
    fixes = [Motion(math.degrees(math.atan(u / lever)), float(tx), float(ty), shape=shape) for u, tx, ty in v]
    return out + fixes + met


def solve_l1_rotation(
    cumulative: Sequence[Motion],
    shape: tuple[int, int],
    crop: float,
    camera: Intrinsics,
    *,
    fixed: Sequence[Motion] = (),
    weights: tuple[float, float, float] = WEIGHTS,
    meet: bool = False,
) -> list[Motion]:
    """:func:`solve_l1` for the camera's rotation: the corrections of a stretch of frames whose
    virtual camera turns along the L1-optimal path on SO(3), the crop window kept inside each frame.

    The correction of frame t is the rotation ``C_t = exp(c_t)`` from the virtual camera to the
    real one (:class:`_Gimbal`); the virtual camera's turn from frame t to t + 1 is then
    ``C_{t+1}ᵀ F_t C_t`` with ``F_t`` the real one, whose rotation vector is, to first order,
    ``f_t + F_t c_t − c_{t+1}``: the path's first derivative, linear in the c. Each crop corner q
    samples at ``K C_t K⁻¹ q``, linearised in ``c_t`` (:func:`_window_limits`; about the identity
    its Jacobian is the rotational flow of the normalised ray ``(x, y) = K⁻¹ q``, rows
    ``f_x (−x y, 1 + x², −y)`` and ``f_y (−(1 + y²), x y, x)``), and kept inside the frame's pixel
    centres. The variables are the c in pixels (pitch and yaw times the focal lengths, roll times
    the half-diagonal), each bounded by :data:`MAX_ROTATION`. The corner constraints are linearised
    again about each solution (:data:`LINEARISATIONS`; one with no solution keeps the last), and a
    correction whose exact window still leaves the frame is scaled along its geodesic until it fits.

    Parameters
    ----------
    cumulative : sequence of Motion
        Each frame's cumulative motion, with its pose.
    shape : (int, int)
        The frames' (H, W).
    crop : float
        The share of each side the crop window keeps, in [0.5, 1].
    camera : Intrinsics
        The camera whose rotation is smoothed.
    fixed : sequence of Motion
        The corrections of the first frames (each with its pose), held as they are.
    weights : (float, float, float)
        The L1 weights of the first, second and third derivatives.
    meet : bool
        Hold the last frame's correction at the identity: the path ends on the camera.

    Returns
    -------
    list of Motion
        One correction a frame, ``fixed`` first; each a rotation (its pose) with the in-plane
        motion nearest its homography.
    """
    n = len(cumulative)
    if n == 0:
        return []
    model = _Gimbal(shape, camera)
    h, w = shape
    lever = 0.5 * math.hypot(w - 1, h - 1)
    scale = np.array([camera.fy, camera.fx, lever])  # c (radians) to pixels: pitch, yaw, roll
    q = np.array([model.value(c) for c in cumulative])
    f = np.einsum("tij,tkj->tik", q[1:], q[:-1])  # F_t = Q_{t+1} Q_tᵀ
    # R_t = S f_t + (S F_t S⁻¹) v_t − v_{t+1}, for v = S c.
    blocks = f * scale[None, :, None] / scale[None, None, :]
    t = np.arange(n - 1)
    r = np.repeat(3 * t, 9) + np.tile(np.repeat(np.arange(3), 3), n - 1)
    c = np.repeat(3 * t, 9) + np.tile(np.tile(np.arange(3), 3), n - 1)
    d1 = _Sparse(
        np.concatenate([r, 3 * np.repeat(t, 3) + np.tile(np.arange(3), n - 1)]),
        np.concatenate([c, 3 * np.repeat(t + 1, 3) + np.tile(np.arange(3), n - 1)]),
        np.concatenate([blocks.ravel(), -np.ones(3 * (n - 1))]),
        3 * (n - 1),
    )
    k1 = (np.array([_log(m) for m in f]).reshape(-1, 3) * scale).ravel()
    held = np.array([_log(model.turn(m)) for m in fixed]).reshape(-1, 3)
    free = n - len(fixed)
    solved = free - 1 if meet and free > 0 else free  # a met last frame stays at the identity
    # The corner constraints are linearised about a path (first the identity corrections), then
    # about the solution, until its exact windows fit (a sequential linear programme).
    around = np.zeros((n, 3))
    around[: len(held)] = held
    # A programme with no solution ends the sequence: the last path found stands, clamped where its
    # windows leave the frame; with none, the stretch follows the camera.
    fit = None
    for _ in range(LINEARISATIONS):
        limits, g = _window_limits(model, crop, around, scale)
        v = _l1_path(d1, k1, limits, g, (held * scale).ravel(), weights, solved)
        if v is None:
            break
        around[len(held) : len(held) + solved] = v / scale
        fit = model.fits(_exps(around[len(held) :]), crop)
        if fit.all():
            break
    out = list(fixed)
    if fit is None:
        return out + [model.rotation(np.eye(3)) for _ in range(free)]
    rotations = _exps(around[len(held) :])
    for r, ok in zip(rotations, fit):
        fix = model.rotation(r)
        out.append(fix if ok else model.clamped(fix, crop))
    return out


WINDOW_MARGIN = 0.01
"""Pixels the rotation's L1 path keeps its linearised window corners inside the frame by, for the
second-order error of the linearisation about the last path."""
LINEARISATIONS = 3
"""The most linear programmes a window of the rotation's L1 path solves, each with the crop
window's constraints linearised about the last one's path; what still leaves the frame is clamped."""


def _window_limits(model: _Gimbal, crop: float, around: np.ndarray, scale: np.ndarray) -> tuple[_Sparse, np.ndarray]:
    """The inequalities G v ≤ g of the rotation's L1 path, for v = S c: each crop corner's sample,
    linearised about the corrections ``exp(around)`` (n, 3) by central differences, within the
    frame's pixel centres; and each axis of c within :data:`MAX_ROTATION`."""
    n = len(around)
    h, w = model.shape

    def samples(c: np.ndarray) -> np.ndarray:  # (n, 4, 2): where the corners sample under exp(c)
        mapped = model.corners(_exps(c), crop)
        return np.transpose(mapped[:, :2] / mapped[:, 2:], (0, 2, 1))

    at = samples(around)
    step = 1e-6
    jacobian = np.stack(
        [(samples(around + step * e) - samples(around - step * e)) / (2 * step) for e in np.eye(3)], -1
    )  # (n, 4, 2, 3): d sample / d c
    offset = at - np.einsum("nqai,ni->nqa", jacobian, around)  # sample ≈ offset + J c
    ends = np.array([w - 1.0, h - 1.0])
    frames = np.arange(n)
    rows, cols, values, bounds = [], [], [], []
    row = 0
    for corner in range(4):
        for axis in range(2):
            for sign in (1.0, -1.0):  # sign · (offset + J c) ≤ end, or ≤ 0 below
                for i in range(3):
                    rows.append(row + frames)
                    cols.append(3 * frames + i)
                    values.append(sign * jacobian[:, corner, axis, i] / scale[i])
                limit = ends[axis] - WINDOW_MARGIN if sign > 0 else -WINDOW_MARGIN
                bounds.append(limit - sign * offset[:, corner, axis])
                row += n
    for i in range(3):
        for sign in (1.0, -1.0):
            rows.append(row + frames)
            cols.append(3 * frames + i)
            values.append(np.full(n, sign))
            bounds.append(np.full(n, scale[i] * MAX_ROTATION))
            row += n
    return _Sparse(np.concatenate(rows), np.concatenate(cols), np.concatenate(values), row), np.concatenate(bounds)


def _exps(v: np.ndarray) -> np.ndarray:
    """The rotation of each rotation vector, a row of ``v`` (n, 3), by Rodrigues' formula (its
    second-order series below 1e-8 rad): (n, 3, 3)."""
    theta = np.linalg.norm(v, axis=1)[:, None, None]
    k = np.zeros((len(v), 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    k[:, 1, 0], k[:, 2, 0], k[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    small = theta < 1e-8
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0, np.sin(safe) / safe)
    b = np.where(small, 0.5, (1.0 - np.cos(safe)) / safe**2)
    return np.eye(3) + a * k + b * (k @ k)


def _l1_path(
    d1: _Sparse,
    k1: np.ndarray,
    limits: _Sparse,
    g: np.ndarray,
    held: np.ndarray,
    weights: tuple[float, float, float],
    free: int,
) -> np.ndarray | None:
    """The L1 path's free variables, (free, 3): min Σ w_i |D_i v + k_i|₁ s.t. G v ≤ g, with the
    first derivative's residuals ``d1 v + k1`` (three a frame pair), the later derivatives their
    differences, the first ``len(held)`` variables held at ``held``, the next ``3 · free`` solved
    for and any after them held at 0; None if HiGHS fails."""
    blocks = [(d1, k1)]
    for _ in range(2):  # the second and third derivatives: the next residual less this one
        d, k = blocks[-1]
        blocks.append((d.step(), k[3:] - k[:-3]))
    residuals = _Sparse.stack([b[0] for b in blocks])
    k_all = np.concatenate([b[1] for b in blocks])
    cost = np.concatenate([np.full(b[0].rows, wt) for b, wt in zip(blocks, weights)])
    # The decided frames' variables are constants: moved into k and g, only the rest are solved for.
    residuals, k_held = residuals.hold(held)
    limits, g_held = limits.hold(held)
    k_all, g = k_all + k_held, g - g_held
    residuals, limits = residuals.first(3 * free), limits.first(3 * free)
    # A limit on held variables alone is a constant, met already (each held frame was solved, or
    # clamped, to keep its window inside): it limits nothing, and the round-off by which a held
    # window can touch a margin would leave the programme with no solution.
    limits, g = limits.used_rows(g)
    if free == 0:
        return np.zeros((0, 3))
    # The programme is min Σ cost |R v + k| s.t. G v ≤ g. HiGHS solves its dual,
    # max k·y − g·z s.t. Rᵀ y + Gᵀ z = 0, |y| ≤ cost, z ≥ 0, whose rows are the path's variables
    # (3 a frame, where the programme itself has a row a residual and a limit, 20 a frame): about
    # half the time. The path is the optimum's row duals.
    dual = _Sparse(
        np.concatenate([residuals.col, limits.col]),
        np.concatenate([residuals.row, residuals.rows + limits.row]),
        np.concatenate([residuals.value, limits.value]),
        3 * free,
    )
    objective = np.concatenate([-k_all, g])
    lower = np.concatenate([-cost, np.zeros(limits.rows)])
    upper = np.concatenate([cost, np.full(limits.rows, np.inf)])
    zero = np.zeros(3 * free)
    # The dual simplex is the fastest here; the interior-point method is the fallback for a window it
    # finds numerically hard. Should both fail, the window follows the camera (the identity
    # correction, which keeps any crop window inside).
    for solver in ("simplex", "ipm"):
        v = _highs(objective, lower, upper, dual, zero, zero, residuals.rows + limits.rows, solver)
        if v is not None:
            return v.reshape(free, 3)
    return None


@dataclass(frozen=True)
class _Sparse:
    """A sparse matrix as its entries (row, column, value) and its number of rows: enough to build
    the L1 path's programme with NumPy alone."""

    row: np.ndarray
    col: np.ndarray
    value: np.ndarray
    rows: int

    def step(self) -> _Sparse:
        """The next residual less this one, three rows on: row i of the result is row i + 3 less
        row i."""
        m = max(self.rows - 3, 0)
        later = self.row >= 3
        earlier = self.row < m
        return _Sparse(
            np.concatenate([self.row[later] - 3, self.row[earlier]]),
            np.concatenate([self.col[later], self.col[earlier]]),
            np.concatenate([self.value[later], -self.value[earlier]]),
            m,
        )

    @staticmethod
    def stack(parts: Sequence[_Sparse]) -> _Sparse:
        """The parts one below the other."""
        offsets = np.cumsum([0] + [p.rows for p in parts])
        return _Sparse(
            np.concatenate([p.row + o for p, o in zip(parts, offsets)]),
            np.concatenate([p.col for p in parts]),
            np.concatenate([p.value for p in parts]),
            int(offsets[-1]),
        )

    def first(self, columns: int) -> _Sparse:
        """The matrix of the first ``columns`` columns: the others held at 0."""
        kept = self.col < columns
        return _Sparse(self.row[kept], self.col[kept], self.value[kept], self.rows)

    def used_rows(self, bounds: np.ndarray) -> tuple[_Sparse, np.ndarray]:
        """The rows with an entry, numbered in order, and their ``bounds`` (one a row)."""
        used = np.zeros(self.rows, bool)
        used[self.row] = True
        number = np.cumsum(used) - 1
        return _Sparse(number[self.row], self.col, self.value, int(used.sum())), bounds[used]

    def hold(self, values: np.ndarray) -> tuple[_Sparse, np.ndarray]:
        """The first ``len(values)`` columns held at ``values``: the matrix of the other columns
        (numbered from 0), and what the held ones add to each row."""
        held = self.col < len(values)
        added = np.bincount(self.row[held], self.value[held] * values[self.col[held]], minlength=self.rows)
        return _Sparse(self.row[~held], self.col[~held] - len(values), self.value[~held], self.rows), added


def _highs(
    cost: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    matrix: _Sparse,
    row_lower: np.ndarray,
    row_upper: np.ndarray,
    columns: int,
    solver: str,
) -> np.ndarray | None:
    """The row duals of the programme min cost·x, lower ≤ x ≤ upper, row_lower ≤ A x ≤ row_upper
    solved by HiGHS (highspy, one thread); None unless it is solved to optimality."""
    import highspy

    inf = highspy.kHighsInf
    # Row-wise storage, with the entries of one (row, column) summed.
    key = matrix.row.astype(np.int64) * columns + matrix.col
    keys, where = np.unique(key, return_inverse=True)
    values = np.bincount(where, matrix.value, minlength=len(keys)).astype(np.float64, copy=False)
    rows, cols = np.divmod(keys, columns)
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("threads", 1)
    h.setOptionValue("solver", solver)
    h.setOptionValue("presolve", "off")
    start = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=matrix.rows))[:-1]])
    h.passModel(
        columns,
        matrix.rows,
        len(values),
        int(highspy.MatrixFormat.kRowwise),
        int(highspy.ObjSense.kMinimize),
        0.0,
        cost,
        np.where(np.isfinite(lower), lower, -inf),
        np.where(np.isfinite(upper), upper, inf),
        np.where(np.isfinite(row_lower), row_lower, -inf),
        np.where(np.isfinite(row_upper), row_upper, inf),
        start.astype(np.int32),
        cols.astype(np.int32),
        values,
        np.zeros(columns, np.int32),  # every column continuous
    )
    h.run()
    if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return None
    return np.array(h.getSolution().row_dual)
