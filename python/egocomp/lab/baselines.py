"""Baseline motion estimators to compare the paper's method with (section 3.1 compares it with
SIFT and ICP): feature matching, area-based alignment and edge ICP, each returning a
:class:`~egocomp.motion.Motion` in the project convention (CONVENTIONS, "Motion").

``estimate(method, prev_depth, curr_depth, prev_image, curr_image)`` runs one of :data:`METHODS`:

``"sift-disparity"``
    OpenCV SIFT on the uint8 disparity, keypoints only where the disparity is known (0 masked out
    with the detector's ``mask``), Lowe's ratio test (0.75, ``BFMatcher`` L2, k = 2), then the
    rigid RANSAC below.
``"sift-gray"``
    The same on the gray image.
``"orb"``
    ``cv2.ORB_create(nfeatures=2000)`` on the gray image, Hamming ``BFMatcher`` with the ratio
    test, the rigid RANSAC.
``"ecc"``
    ``cv2.findTransformECC`` with ``MOTION_EUCLIDEAN`` from the identity (template = previous gray,
    input = current gray, float32, 100 iterations / 1e-6, Gaussian 5). Its warp ``W`` satisfies
    ``input(W·x) ≈ template(x)``: it maps previous-frame coordinates to current-frame coordinates,
    the direction of ``Motion.matrix``.
``"icp"``
    The paper's ICP baseline: 2-D point-to-point ICP on the depth edges (Canny 20/60 on the
    disparity; edge pixels next to unknown disparity or the frame border are dropped, since those
    are edges of the known region, not of the scene), nearest neighbours by
    ``scipy.spatial.cKDTree``, pairs farther than a shrinking distance (20 px × 0.85^k, down to
    2 px) rejected, a rigid least-squares update, at most 50 iterations, from the identity.
``"phase-correlation"``
    ``cv2.phaseCorrelate`` on the float32 gray images with a Hanning window; translation only
    (``rotation_deg`` = 0).

The rigid RANSAC
----------------
The feature methods fit a RIGID model, rotation + translation without scale, by our own
deterministic RANSAC (:func:`ransac_rigid`: a fixed-seed ``numpy.random.Generator``, 500
two-point hypotheses, inliers within 2 px, the hypothesis with the most inliers (ties: the lower
truncated squared error), then least-squares refits on the inliers until the inlier set is
stable). ``cv2.estimateAffinePartial2D`` is deliberately not used: it fits a similarity (a scale
as well), which is not the motion model the paper estimates, and its RANSAC is seeded by OpenCV's
global RNG. The least-squares rigid fit (:func:`fit_rigid`) is Kabsch/Procrustes without scale,
in its 2-D closed form, and cannot return a reflection.

Conventions
-----------
Points are ``(x, y)`` = (column, row), y down. A fit ``q = R p + t0`` about the origin becomes
the project's motion about ``c = ((W − 1)/2, (H − 1)/2)``, ``q = R (p − c) + c + t``, by
``t = t0 + R c − c`` (:func:`rigid_to_motion`). ``cv2.getRotationMatrix2D(c, θ, 1)`` has the
2×2 part ``[[cos θ, sin θ], [−sin θ, cos θ]]`` (counter-clockwise on screen for θ > 0 because y
is down), so ``θ = atan2(R[0, 1], R[0, 0])``.

OpenCV 5.1's ``cv2.phaseCorrelate`` returns a shift biased by +0.5 px along an axis whose
padded DFT size (``cv2.getOptimalDFTSize``) is odd — identical images of 370 rows give
``(0, 0.5)``. We therefore window the images ourselves and zero-pad them to even DFT sizes before
calling it, which is what it does internally otherwise. Its sign: ``curr(x) = prev(x − d)``
gives ``d``, the translation of the scene, as ``Motion`` wants.

Results
-------
Every result has ``shape = (H, W)``. ``n_estimates`` is the number of tentative
correspondences (ratio-test matches; for ICP the previous frame's edge points), ``n_inliers``
the RANSAC inliers (ICP: the pairs matched in the last iteration), ``confidence`` their fraction
``n_inliers / n_estimates``. ECC and phase correlation have no correspondences: ``n_inliers`` and
``n_estimates`` are 0 and ``confidence`` is ECC's correlation coefficient or phase correlation's
peak response, clipped to [0, 1].

A pair a method cannot estimate (too few keypoints or matches, a degenerate fit, ECC not
converging, a constant image, no depth edges) gives a failed ``Motion``: the identity with
``confidence=0``, the closest ``failure`` and the method's own ``reason``; it never raises for
data. An unknown method raises ``ValueError``; inputs of the wrong type, dtype or shape raise
``TypeError``/``ValueError``.

OpenCV (``opencv-python-headless``) is needed to import this module, SciPy for ``"icp"``: the
``eval`` extra. The core package depends on neither. :mod:`egocomp.lab.methods` names these
methods for the evaluation and the benchmark.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Optional

import numpy as np

try:
    import cv2
except ImportError as exc:  # pragma: no cover - depends on the environment
    raise ImportError("egocomp.lab.baselines needs OpenCV: pip install 'egocomp[eval]'") from exc

from .. import _arrays
from ..motion import Failure, Motion

__all__ = ["METHODS", "estimate", "fit_rigid", "ransac_rigid", "rigid_to_motion"]

# Feature matching and RANSAC.
RATIO = 0.75
RANSAC_ITERATIONS = 500
RANSAC_THRESHOLD = 2.0  # px
RANSAC_SEED = 0
MIN_CORRESPONDENCES = 3  # below this a rigid fit (3 parameters) is not checked by anything
_RANSAC_BLOCK = 1 << 21  # hypothesis × point residuals scored at a time
ORB_FEATURES = 2000

# ECC.
ECC_ITERATIONS = 100
ECC_EPS = 1e-6
ECC_GAUSS = 5

# ICP.
CANNY_LOW, CANNY_HIGH = 20, 60
ICP_ITERATIONS = 50
ICP_TOLERANCE = 1e-4  # rotation change (rad) + translation change (px) of one iteration
ICP_START_DISTANCE = 20.0  # px
ICP_SHRINK = 0.85
ICP_MIN_DISTANCE = 2.0  # px
ICP_MIN_PAIRS = 10

Rigid = tuple[np.ndarray, np.ndarray]  # (R 2×2, t0 2): q = R p + t0


# --- The rigid fit -----------------------------------------------------------------------------


def _rotation(phi: float) -> np.ndarray:
    """The 2×2 matrix turning (x, y) by ``phi`` radians in array coordinates (x → y)."""
    a, b = math.cos(phi), math.sin(phi)
    return np.array([[a, -b], [b, a]])


def fit_rigid(src: np.ndarray, dst: np.ndarray) -> Optional[Rigid]:
    """Least-squares rigid fit (rotation + translation, no scale, no reflection) of ``dst ≈ R src + t0``.

    Parameters
    ----------
    src, dst : ndarray of shape (N, 2)
        Corresponding points ``(x, y)``.

    Returns
    -------
    (R, t0) or None
        ``R`` 2×2 orthonormal with det +1, ``t0`` of shape (2,); None when the rotation is not
        determined (fewer than 2 points, or all ``src`` or all ``dst`` points coincide).
    """
    src = np.asarray(src, dtype=np.float64).reshape(-1, 2)
    dst = np.asarray(dst, dtype=np.float64).reshape(-1, 2)
    if len(src) != len(dst):
        raise ValueError(f"src and dst must have the same number of points, got {len(src)} and {len(dst)}")
    if len(src) < 2:
        return None
    ps, qs = src.mean(axis=0), dst.mean(axis=0)
    p, q = src - ps, dst - qs
    # Kabsch in 2-D: the rotation angle maximising Σ q·(R p) is atan2(Σ p×q, Σ p·q).
    dot = float(np.sum(p[:, 0] * q[:, 0] + p[:, 1] * q[:, 1]))
    cross = float(np.sum(p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]))
    scale = math.sqrt(float(np.sum(p * p)) * float(np.sum(q * q)))
    if not scale > 0 or math.hypot(dot, cross) <= 1e-12 * scale:
        return None
    r = _rotation(math.atan2(cross, dot))
    return r, qs - r @ ps


def _residuals(r: np.ndarray, t0: np.ndarray, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    return np.hypot(*(src @ r.T + t0 - dst).T)


def ransac_rigid(
    src: np.ndarray,
    dst: np.ndarray,
    *,
    iterations: int = RANSAC_ITERATIONS,
    threshold: float = RANSAC_THRESHOLD,
    seed: int = RANSAC_SEED,
) -> Optional[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Deterministic RANSAC of a rigid ``dst ≈ R src + t0``.

    ``iterations`` two-point hypotheses drawn by ``numpy.random.default_rng(seed)``; the one with
    the most inliers (residual ≤ ``threshold``; ties go to the lower truncated squared error) is
    refitted by :func:`fit_rigid` on its inliers, and the inliers recomputed, until they no longer
    change (at most 10 refits).

    Returns
    -------
    (R, t0, inliers) or None
        ``inliers`` a boolean mask over the points; None with fewer than
        ``MIN_CORRESPONDENCES`` points or inliers, or no non-degenerate hypothesis.
    """
    src = np.asarray(src, dtype=np.float64).reshape(-1, 2)
    dst = np.asarray(dst, dtype=np.float64).reshape(-1, 2)
    n = len(src)
    if n != len(dst):
        raise ValueError(f"src and dst must have the same number of points, got {n} and {len(dst)}")
    if n < MIN_CORRESPONDENCES:
        return None
    rng = np.random.default_rng(seed)
    i = rng.integers(0, n, size=iterations)
    j = (i + rng.integers(1, n, size=iterations)) % n  # j ≠ i
    dp, dq = src[j] - src[i], dst[j] - dst[i]
    lp, lq = np.hypot(*dp.T), np.hypot(*dq.T)
    good = (lp > 1e-9) & (lq > 1e-9)
    if not good.any():
        return None
    i, j, dp, dq = i[good], j[good], dp[good], dq[good]
    phi = np.arctan2(dp[:, 0] * dq[:, 1] - dp[:, 1] * dq[:, 0], np.sum(dp * dq, axis=1))
    cos, sin = np.cos(phi), np.sin(phi)
    # Each hypothesis maps the midpoint of its two source points onto that of its two targets.
    pm, qm = (src[i] + src[j]) / 2, (dst[i] + dst[j]) / 2
    tx = qm[:, 0] - (cos * pm[:, 0] - sin * pm[:, 1])
    ty = qm[:, 1] - (sin * pm[:, 0] + cos * pm[:, 1])
    # Score every hypothesis on every point, in blocks of hypotheses to bound the memory.
    t2 = threshold * threshold
    count = np.empty(len(phi), dtype=np.int64)
    cost = np.empty(len(phi))
    block = max(1, _RANSAC_BLOCK // n)
    for s in range(0, len(phi), block):
        rows = slice(s, s + block)
        c, si, x, y = cos[rows, None], sin[rows, None], tx[rows, None], ty[rows, None]
        ex = c * src[None, :, 0] - si * src[None, :, 1] + x - dst[None, :, 0]
        ey = si * src[None, :, 0] + c * src[None, :, 1] + y - dst[None, :, 1]
        e2 = ex * ex + ey * ey
        count[s : s + block] = np.sum(e2 <= t2, axis=1)
        cost[s : s + block] = np.sum(np.minimum(e2, t2), axis=1)
    best = int(np.lexsort((cost, -count))[0])
    r, t0 = _rotation(float(phi[best])), np.array([tx[best], ty[best]])
    inliers = _residuals(r, t0, src, dst) <= threshold
    model: Optional[Rigid] = None
    for _ in range(10):
        if int(inliers.sum()) < MIN_CORRESPONDENCES:
            return None
        model = fit_rigid(src[inliers], dst[inliers])
        if model is None:
            return None
        refit = _residuals(*model, src, dst) <= threshold
        if np.array_equal(refit, inliers):
            break
        inliers = refit
    if model is None or int(inliers.sum()) < MIN_CORRESPONDENCES:
        return None
    return model[0], model[1], inliers


def rigid_to_motion(r: np.ndarray, t0: np.ndarray, shape: tuple[int, int], **fields: object) -> Motion:
    """The project's Motion of a rigid map ``q = R p + t0`` about the origin, for frames ``(H, W)``.

    About ``c = ((W − 1)/2, (H − 1)/2)``: ``q = R (p − c) + c + t`` with ``t = t0 + R c − c``; the
    rotation is ``θ = atan2(R[0, 1], R[0, 0])`` in degrees, as ``cv2.getRotationMatrix2D(c, θ, 1)``
    has the 2×2 part ``[[cos θ, sin θ], [−sin θ, cos θ]]``. ``fields`` go to the Motion.
    """
    r = np.asarray(r, dtype=np.float64)
    t0 = np.asarray(t0, dtype=np.float64).reshape(2)
    h, w = shape
    c = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    t = t0 + r @ c - c
    theta = math.degrees(math.atan2(r[0, 1], r[0, 0]))
    return Motion(theta, float(t[0]), float(t[1]), shape=(int(h), int(w)), **fields)  # type: ignore[arg-type]


# --- Inputs ------------------------------------------------------------------------------------


def _fail(shape: tuple[int, int], failure: Failure, reason: str, **fields: object) -> Motion:
    """A failed estimate: the egocomp failure closest in kind, and the method's own words."""
    return Motion(confidence=0.0, failure=failure, reason=reason, shape=shape, **fields)  # type: ignore[arg-type]


def _check_depth(value: object, name: str) -> np.ndarray:
    if not isinstance(value, np.ndarray):
        raise TypeError(f"{name} must be a numpy.ndarray, got {type(value).__name__}")
    if value.dtype != np.uint8:
        raise TypeError(f"{name} must be uint8 disparity (0 = unknown), got {value.dtype}")
    if value.ndim != 2 or value.size == 0:
        raise ValueError(f"{name} must be a non-empty 2-D array (H, W), got shape {value.shape}")
    return np.ascontiguousarray(value)


# --- Feature methods ---------------------------------------------------------------------------


def _ratio_matches(matcher: cv2.DescriptorMatcher, d1: np.ndarray, d2: np.ndarray) -> list:
    good = []
    for pair in matcher.knnMatch(d1, d2, k=2):
        # A query with one neighbour only (one current descriptor) has nothing to be distinct from.
        if len(pair) == 2 and pair[0].distance < RATIO * pair[1].distance:
            good.append(pair[0])
    return good


def _features(
    detector: cv2.Feature2D,
    norm: int,
    prev: np.ndarray,
    curr: np.ndarray,
    prev_mask: Optional[np.ndarray],
    curr_mask: Optional[np.ndarray],
    what: str,
) -> Motion:
    shape = (int(prev.shape[0]), int(prev.shape[1]))
    kp1, d1 = detector.detectAndCompute(prev, prev_mask)
    kp2, d2 = detector.detectAndCompute(curr, curr_mask)
    n1 = 0 if d1 is None else len(kp1)
    n2 = 0 if d2 is None else len(kp2)
    if n1 < MIN_CORRESPONDENCES or n2 < 2:
        return _fail(
            shape, Failure.NO_REFERENCE_OBJECTS, f"too few keypoints in the {what} ({n1} previous, {n2} current)"
        )
    matches = _ratio_matches(cv2.BFMatcher(norm), d1, d2)
    if len(matches) < MIN_CORRESPONDENCES:
        return _fail(
            shape, Failure.NO_MATCH, f"too few matches after the ratio test ({len(matches)})", n_estimates=len(matches)
        )
    src = np.array([kp1[m.queryIdx].pt for m in matches], dtype=np.float64)
    dst = np.array([kp2[m.trainIdx].pt for m in matches], dtype=np.float64)
    fit = ransac_rigid(src, dst)
    if fit is None:
        return _fail(
            shape,
            Failure.NO_FIT,
            f"RANSAC found no rigid motion with {MIN_CORRESPONDENCES} or more inliers among {len(matches)} matches",
            n_estimates=len(matches),
        )
    r, t0, inliers = fit
    k = int(inliers.sum())
    return rigid_to_motion(r, t0, shape, confidence=k / len(matches), n_estimates=len(matches), n_inliers=k)


def _sift_disparity(pd, cd, pi, ci) -> Motion:  # noqa: ANN001
    prev, curr = _check_depth(pd, "prev_depth"), _check_depth(cd, "curr_depth")
    _same_shape(prev, curr)
    pm = np.where(prev > 0, 255, 0).astype(np.uint8)
    cm = np.where(curr > 0, 255, 0).astype(np.uint8)
    sift = cv2.SIFT_create()  # type: ignore[attr-defined]
    return _features(sift, cv2.NORM_L2, prev, curr, pm, cm, "disparity")


def _sift_gray(pd, cd, pi, ci) -> Motion:  # noqa: ANN001
    prev, curr = _arrays.gray(pi, "prev_image"), _arrays.gray(ci, "curr_image")
    _same_shape(prev, curr)
    sift = cv2.SIFT_create()  # type: ignore[attr-defined]
    return _features(sift, cv2.NORM_L2, prev, curr, None, None, "gray image")


def _orb(pd, cd, pi, ci) -> Motion:  # noqa: ANN001
    prev, curr = _arrays.gray(pi, "prev_image"), _arrays.gray(ci, "curr_image")
    _same_shape(prev, curr)
    orb = cv2.ORB_create(nfeatures=ORB_FEATURES)  # type: ignore[attr-defined]
    return _features(orb, cv2.NORM_HAMMING, prev, curr, None, None, "gray image")


# --- Area-based methods ------------------------------------------------------------------------


def _constant(*images: np.ndarray) -> bool:
    return any(int(a.min()) == int(a.max()) for a in images)


def _ecc(pd, cd, pi, ci) -> Motion:  # noqa: ANN001
    prev, curr = _arrays.gray(pi, "prev_image"), _arrays.gray(ci, "curr_image")
    _same_shape(prev, curr)
    shape = (int(prev.shape[0]), int(prev.shape[1]))
    if _constant(prev, curr):
        return _fail(shape, Failure.NO_REFERENCE_OBJECTS, "constant image: ECC has no gradient to follow")
    warp = np.eye(2, 3, dtype=np.float32)
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, ECC_ITERATIONS, ECC_EPS)
    try:
        cc, warp = cv2.findTransformECC(  # type: ignore[call-overload]
            prev.astype(np.float32), curr.astype(np.float32), warp, cv2.MOTION_EUCLIDEAN, criteria, None, ECC_GAUSS
        )
    except cv2.error as exc:
        return _fail(shape, Failure.NO_FIT, "ECC did not converge: " + str(exc).strip().splitlines()[-1])
    w = warp.astype(np.float64)
    if not np.all(np.isfinite(w)) or not math.isfinite(cc):
        return _fail(shape, Failure.NO_FIT, "ECC returned a non-finite warp")
    # W maps template (previous) coordinates to input (current) coordinates: q = A p + b.
    return rigid_to_motion(w[:, :2], w[:, 2], shape, confidence=min(max(float(cc), 0.0), 1.0))


def _even_dft_size(n: int) -> int:
    m = cv2.getOptimalDFTSize(n)
    while m % 2:
        m = cv2.getOptimalDFTSize(m + 1)
    return m


def _phase_correlation(pd, cd, pi, ci) -> Motion:  # noqa: ANN001
    prev, curr = _arrays.gray(pi, "prev_image"), _arrays.gray(ci, "curr_image")
    _same_shape(prev, curr)
    h, w = prev.shape
    shape = (int(h), int(w))
    if _constant(prev, curr):
        return _fail(
            shape, Failure.NO_REFERENCE_OBJECTS, "constant image: phase correlation has no spectrum to compare"
        )
    if h < 2 or w < 2:
        return _fail(shape, Failure.NO_FIT, "image too small for phase correlation")
    window = cv2.createHanningWindow((w, h), cv2.CV_32F)
    # Window, then zero-pad to even DFT sizes (OpenCV 5.1 is 0.5 px off along odd padded sizes).
    hp, wp = _even_dft_size(h), _even_dft_size(w)
    a = np.zeros((hp, wp), np.float32)
    b = np.zeros((hp, wp), np.float32)
    a[:h, :w] = prev.astype(np.float32) * window
    b[:h, :w] = curr.astype(np.float32) * window
    (dx, dy), response = cv2.phaseCorrelate(a, b)
    if not (math.isfinite(dx) and math.isfinite(dy) and math.isfinite(response)):
        return _fail(shape, Failure.NO_FIT, "phase correlation returned a non-finite shift")
    return Motion(0.0, float(dx), float(dy), confidence=min(max(float(response), 0.0), 1.0), shape=shape)


# --- ICP ---------------------------------------------------------------------------------------


def _edge_points(depth: np.ndarray) -> np.ndarray:
    """(x, y) of the Canny edges of a disparity frame, without those next to unknown disparity or
    the frame border (the outline of the known region is not an edge of the scene)."""
    edges = cv2.Canny(depth, CANNY_LOW, CANNY_HIGH)
    unknown = np.pad((depth == 0).astype(np.uint8), 1, constant_values=1)
    near = cv2.dilate(unknown, np.ones((5, 5), np.uint8))[1:-1, 1:-1]
    ys, xs = np.nonzero((edges > 0) & (near == 0))
    return np.stack([xs, ys], axis=1).astype(np.float64)


def _icp(pd, cd, pi, ci) -> Motion:  # noqa: ANN001
    try:
        from scipy.spatial import cKDTree  # type: ignore[import-untyped]
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("the 'icp' baseline needs SciPy: pip install 'egocomp[eval]'") from exc
    prev, curr = _check_depth(pd, "prev_depth"), _check_depth(cd, "curr_depth")
    _same_shape(prev, curr)
    shape = (int(prev.shape[0]), int(prev.shape[1]))
    p, q = _edge_points(prev), _edge_points(curr)
    if len(p) < ICP_MIN_PAIRS or len(q) < ICP_MIN_PAIRS:
        return _fail(
            shape,
            Failure.NO_REFERENCE_OBJECTS,
            f"too few depth edge points ({len(p)} previous, {len(q)} current)",
            n_estimates=len(p),
        )
    tree = cKDTree(q)
    r, t0 = np.eye(2), np.zeros(2)
    matched = np.zeros(len(p), dtype=bool)
    for k in range(ICP_ITERATIONS):
        limit = max(ICP_MIN_DISTANCE, ICP_START_DISTANCE * ICP_SHRINK**k)
        dist, idx = tree.query(p @ r.T + t0, distance_upper_bound=limit)
        matched = np.isfinite(dist)
        if int(matched.sum()) < ICP_MIN_PAIRS:
            return _fail(
                shape,
                Failure.NO_MATCH,
                f"ICP lost its correspondences ({int(matched.sum())} pairs within {limit:.1f} px)",
                n_estimates=len(p),
            )
        fit = fit_rigid(p[matched], q[idx[matched]])
        if fit is None:
            return _fail(shape, Failure.NO_FIT, "degenerate ICP fit (matched edge points coincide)", n_estimates=len(p))
        r_new, t_new = fit
        step = abs(
            math.atan2(r_new[1, 0] * r[0, 0] - r_new[0, 0] * r[1, 0], r_new[0, 0] * r[0, 0] + r_new[1, 0] * r[1, 0])
        ) + float(np.hypot(*(t_new - t0)))
        r, t0 = r_new, t_new
        if step < ICP_TOLERANCE and limit == ICP_MIN_DISTANCE:
            break
    n = int(matched.sum())
    return rigid_to_motion(r, t0, shape, confidence=n / len(p), n_estimates=len(p), n_inliers=n)


# --- Dispatch ----------------------------------------------------------------------------------


def _same_shape(a: np.ndarray, b: np.ndarray) -> None:
    if a.shape[:2] != b.shape[:2]:
        raise ValueError(f"the previous and current frames must have one shape, got {a.shape[:2]} and {b.shape[:2]}")


_METHODS: dict[str, Callable[..., Motion]] = {
    "sift-disparity": _sift_disparity,
    "sift-gray": _sift_gray,
    "orb": _orb,
    "ecc": _ecc,
    "icp": _icp,
    "phase-correlation": _phase_correlation,
}
METHODS: tuple[str, ...] = tuple(_METHODS)


def estimate(
    method: str,
    prev_depth: Optional[np.ndarray],
    curr_depth: Optional[np.ndarray],
    prev_image: Optional[np.ndarray],
    curr_image: Optional[np.ndarray],
) -> Motion:
    """Estimate how the scene moved from the previous frame to the current one with a baseline.

    Parameters
    ----------
    method : str
        One of :data:`METHODS`.
    prev_depth, curr_depth : ndarray of shape (H, W), uint8
        Disparity, 0 = unknown. Used by ``"sift-disparity"`` and ``"icp"``; the other methods
        ignore them (None is accepted there).
    prev_image, curr_image : ndarray of shape (H, W) or (H, W, 3), uint8
        Gray or BGR (converted to gray). Used by ``"sift-gray"``, ``"orb"``, ``"ecc"`` and
        ``"phase-correlation"``; the depth methods ignore them (None is accepted there).
        Every array given must have the same (H, W).

    Returns
    -------
    Motion
        In the project convention (rotation about the image centre, then translation), with
        ``shape = (H, W)``; a ``failure``, ``confidence=0`` and a ``reason`` when the method cannot
        estimate the pair.

    Raises
    ------
    ValueError
        An unknown method, or frames of different shapes.
    TypeError
        A frame the method uses that is not a uint8 ndarray.
    """
    fn = _METHODS.get(method) if isinstance(method, str) else None
    if fn is None:
        raise ValueError(f"unknown baseline method {method!r}; expected one of {', '.join(METHODS)}")
    shapes = {tuple(a.shape[:2]) for a in (prev_depth, curr_depth, prev_image, curr_image) if isinstance(a, np.ndarray)}
    if len(shapes) > 1:
        raise ValueError(f"all frames must have one shape (H, W), got {sorted(shapes)}")
    return fn(prev_depth, curr_depth, prev_image, curr_image)
