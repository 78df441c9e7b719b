"""The camera's trajectory and its smoothing: what the stabiliser keeps of the motion and what it
removes.

A trajectory is the cumulative motion from the first frame to each frame, as an (N, 3) array of
``(x, y, a)``: the translation in pixels and the rotation in degrees of that :class:`Motion`.
Smoothing it gives the path of a virtual camera that moves as the robot means to (a turn, a walk
along a corridor) without the sway, bob and roll of each step; each frame is then warped from the
real camera to the virtual one (:func:`correction`).

Two filters:

- :func:`smooth_centred`, for recordings: a Gaussian of σ = radius / 2 over the frames within
  ``radius`` of each frame, on both sides. It keeps a constant pan exactly: beyond each end the
  trajectory is continued by its point reflection about the end of the least-squares line through
  the last ``radius + 1`` frames (``2·L₀ − x_k``), which continues a straight line as itself, so a
  pan is not pulled back at the start or the end, and does not pin the end to its own shake.
- :func:`smooth_causal`, for live use: the exponential moving average
  ``s_k = s_{k−1} + (x_k − s_{k−1}) / (radius + 1)``. The output for frame k uses frames up to k
  only, so it adds no latency. It trails a constant pan by ``radius`` frames (the image is then
  shifted by ``radius`` frames' worth of pan, which the borders show), and it never amplifies a
  shake: at every frequency what it leaves of the motion is no more than the motion. A causal filter
  that followed a pan with no lag would have to amplify some band of the shake (the line fit
  through the recent frames does so at the walking rhythm), and make a frame less steady than doing
  nothing.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ._arrays import integer
from .motion import Motion

__all__ = ["centred_at", "correction", "follow", "smooth_causal", "smooth_centred", "trajectory"]


def trajectory(cumulative: Sequence[Motion]) -> np.ndarray:
    """The (N, 3) array ``(x, y, a)`` of cumulative motions. Composed motions add their rotations
    without wrapping, so a robot that turns through 180° keeps counting and the smoothing sees no
    jump."""
    return np.array([(m.tx, m.ty, m.rotation_deg) for m in cumulative], np.float64).reshape(-1, 3)


def _checked(path: np.ndarray, radius: int) -> np.ndarray:
    integer("smoothing_radius", radius, low=0)
    p = np.asarray(path, np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"trajectory must have shape (N, 3), got {p.shape}")
    return p


def smooth_centred(path: np.ndarray, radius: int) -> np.ndarray:
    """The trajectory under a centred Gaussian of σ = radius / 2 over ±radius frames.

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
    from the first frame's value (:func:`follow`, frame by frame).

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
    """One step of :func:`smooth_causal`: the smoothed trajectory moved towards the new frame's
    value by 1 / (radius + 1) of the way."""
    return smoothed + (np.asarray(value, np.float64) - smoothed) / (radius + 1)


def correction(cumulative: Motion, smoothed: np.ndarray) -> Motion:
    """The motion from the virtual camera at ``smoothed`` (x, y, a) to the real camera at
    ``cumulative``: :func:`egocomp.compensate` with it warps the real frame onto the virtual one.

    The cumulative motion C is the smoothed motion S followed by this one, C = S ∘ R, so
    R = S⁻¹ ∘ C; a locked stabiliser has S the identity and R = C.
    """
    x, y, a = (float(v) for v in smoothed)
    return Motion(a, x, y, shape=cumulative.shape).inverse().compose(cumulative)
