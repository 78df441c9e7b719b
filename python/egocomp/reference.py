"""The whole pipeline in plain NumPy + PyWavelets, parameter for parameter the same as the Rust core.

This module is the oracle of the test suite and the stand-in for the paper's MATLAB in benchmarks.
It is written for clarity, not speed, and imports nothing from ``egocomp._core``. Every function
mirrors one stage of the Rust core (``rust/<stage>.rs``); the docstrings state the rules both follow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pywt

from .config import EstimatorConfig
from .motion import Failure

L = 256  # gray levels, as in the paper
_SUBBANDS = ("H", "V", "D")


# --- stage 1: levels ---------------------------------------------------------------------------


def valid_mask(depth: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Valid pixels: non-zero in integer frames, finite in float frames, and inside ``mask``."""
    valid = np.isfinite(depth) if depth.dtype.kind == "f" else depth != 0
    return valid if mask is None else valid & mask


def is_disparity(depth: np.ndarray, depth_kind: str) -> bool:
    """``"auto"`` reads uint8 as disparity and everything else as range (CONVENTIONS)."""
    return depth_kind == "disparity" or (depth_kind == "auto" and depth.dtype == np.uint8)


def nearness(depth: np.ndarray, depth_kind: str) -> np.ndarray:
    """Disparity as it is (brighter = nearer); range negated (nearer = larger)."""
    d = depth.astype(np.float64)
    return d if is_disparity(depth, depth_kind) else -d


def nearness_range(depth: np.ndarray, valid: np.ndarray, depth_kind: str) -> tuple[float, float] | None:
    """(min, max) nearness of the valid pixels, or None when there are none."""
    if not valid.any():
        return None
    n = nearness(depth, depth_kind)[valid]
    return float(n.min()), float(n.max())


def to_levels(
    depth: np.ndarray, valid: np.ndarray, depth_kind: str, value_range: tuple[float, float] | None
) -> np.ndarray:
    """L = 256 nearness levels (uint8; 0 where invalid).

    A uint8 disparity frame is already the paper's 256-level image and is used as it is. Any other
    frame is stretched linearly, ``round((n − lo) / (hi − lo) · 255)`` (half up), over the nearness
    ``value_range`` (lo, hi); a pair of frames shares one range so that their levels correspond.
    """
    if depth.dtype == np.uint8 and is_disparity(depth, depth_kind):
        return np.where(valid, depth, 0).astype(np.uint8)
    levels = np.zeros(depth.shape, np.uint8)
    if value_range is None:
        return levels
    lo, hi = value_range
    if hi > lo:
        n = nearness(depth, depth_kind)[valid]
        scaled = np.floor((n - lo) / (hi - lo) * 255.0 + 0.5)
        levels[valid] = np.clip(scaled, 0, 255).astype(np.uint8)
    return levels


def median3x3(levels: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Median of the valid pixels of each valid pixel's 3×3 window (the lower median for an even
    count); invalid pixels stay invalid and never vote."""
    h, w = levels.shape
    big = np.int32(L)  # sorts after every level
    padded = np.pad(np.where(valid, levels.astype(np.int32), big), 1, constant_values=big)
    stack = np.stack([padded[dy : dy + h, dx : dx + w] for dy in range(3) for dx in range(3)])
    count = (stack < big).sum(axis=0)
    stack.sort(axis=0)
    pick = np.take_along_axis(stack, np.maximum(count - 1, 0)[None] // 2, axis=0)[0]
    return np.where(valid, pick, 0).astype(np.uint8)


def ground_line(levels: np.ndarray, valid: np.ndarray, tolerance: float) -> tuple[float, float, int] | None:
    """Fit the ground plane's line ``level = a·row + b`` in the v-disparity image.

    The ground is the one surface whose nearness grows steadily towards the bottom of the frame, so
    in the v-disparity image (a histogram of levels per row) it is a sloping line. Candidate rows
    are those in the lower half whose most common level (the lowest on ties) holds at least 1/8 of
    the row; a least-squares line through (row, mode) is refitted twice keeping the rows within
    ``max(tolerance, 1)`` levels of it. It is the ground if its slope is positive and at least 1/8
    of the rows support it. Returns (a, b, first supporting row), or None.
    """
    h, w = levels.shape
    rows = []
    modes = []
    for y in range((h + 1) // 2, h):
        counts = np.bincount(levels[y][valid[y]], minlength=L)
        mode = int(np.argmax(counts))
        if mode > 0 and 8 * counts[mode] >= w:
            rows.append(y)
            modes.append(mode)
    ys = np.array(rows, np.float64)
    ds = np.array(modes, np.float64)
    need = max(2, h // 8)
    fit = None
    for _ in range(3):
        if len(ys) < need:
            return None
        n = len(ys)
        sy, sd, syy, syd = ys.sum(), ds.sum(), (ys * ys).sum(), (ys * ds).sum()
        den = n * syy - sy * sy
        if den == 0:
            return None
        a = (n * syd - sy * sd) / den
        b = (sd - a * sy) / n
        fit = (a, b)
        keep = np.abs(ds - (a * ys + b)) <= max(tolerance, 1.0)
        ys, ds = ys[keep], ds[keep]
    if fit is None or fit[0] <= 0 or len(ys) < need:
        return None
    return fit[0], fit[1], int(ys.min())


def remove_ground(levels: np.ndarray, valid: np.ndarray, tolerance: float) -> np.ndarray:
    """``valid`` less the ground: pixels at or below the line's first row within ``tolerance``."""
    line = ground_line(levels, valid, tolerance)
    if line is None:
        return valid
    a, b, top = line
    y = np.arange(levels.shape[0], dtype=np.float64)[:, None]
    ground = (np.abs(levels - (a * y + b)) <= tolerance) & (y >= top)
    return valid & ~ground


def prepare(
    depth: np.ndarray, mask: np.ndarray | None, config: EstimatorConfig, value_range: tuple[float, float] | None
) -> tuple[np.ndarray, np.ndarray]:
    """Stage 1 in full: (levels, valid) after optional denoising and ground removal."""
    valid = valid_mask(depth, mask)
    levels = to_levels(depth, valid, config.depth_kind, value_range)
    if config.denoise:
        levels = median3x3(levels, valid)
    if config.ground_removal:
        valid = remove_ground(levels, valid, config.ground_tolerance)
        levels = np.where(valid, levels, 0).astype(np.uint8)
    return levels, valid


# --- stage 2: fuzziness sweep ------------------------------------------------------------------


def histogram(levels: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """h(g): the count of valid pixels at each of the L levels."""
    return np.bincount(levels[valid], minlength=L).astype(np.int64)


def fuzziness_curve(
    hist: np.ndarray,
    kind: str,
    alpha: float,
    shape_left: float = 1.0,
    shape_right: float = 1.0,
    g_range: tuple[int, int] | None = None,
) -> np.ndarray:
    """The type-1 fuzziness, eq. (7), or type-2 ultrafuzziness, eq. (8), of the LR membership
    function, eq. (9), placed at every T with g_min < T < g_max; NaN at every other T.

    g_min and g_max are the lowest and highest occupied bins unless ``g_range`` gives them. Eq. (6)
    gives the type-2 bounds μ_upper = μ^(1/α) and μ_lower = μ^α.
    """
    hist = np.asarray(hist, np.float64)
    curve = np.full(len(hist), np.nan)
    occupied = np.flatnonzero(hist > 0)
    if len(occupied) == 0:
        return curve
    g_min, g_max = (int(occupied[0]), int(occupied[-1])) if g_range is None else g_range
    total = hist.sum()
    g = np.arange(len(hist), dtype=np.float64)
    for t in range(g_min + 1, g_max):
        mu = np.zeros(len(hist))
        left = (g > g_min) & (g <= t)
        right = (g > t) & (g < g_max)
        mu[left] = ((g[left] - g_min) / (t - g_min)) ** shape_left  # eq. (9), L(g)
        mu[right] = ((g_max - g[right]) / (g_max - t)) ** shape_right  # eq. (9), R(g)
        if kind == "type1":
            measure = np.minimum(mu, 1.0 - mu)  # eq. (7)
        else:
            measure = mu ** (1.0 / alpha) - mu**alpha  # eq. (8) with eq. (6)
        curve[t] = 2.0 / total * float(np.dot(hist, measure))
    return curve


def local_maxima(curve: np.ndarray, min_prominence: float = 0.0, min_separation: int = 1) -> np.ndarray:
    """The strict interior local maxima of a sweep curve (NaN outside the sweep).

    Values within ``1e-12 · max`` count as equal. A plateau that rises into it and falls after it
    is one maximum, at its middle (the lower middle for an even length); the first and last sweep
    positions are never maxima. A maximum is kept if its prominence is at least
    ``min_prominence · max``; then, highest first (lower position on ties), one closer than
    ``min_separation`` to a kept maximum is dropped. Returns positions, ascending.
    """
    finite = np.flatnonzero(np.isfinite(curve))
    if len(finite) < 3:
        return np.zeros(0, np.int64)
    start, end = int(finite[0]), int(finite[-1])
    c = curve
    top = float(np.max(c[start : end + 1]))
    tol = 1e-12 * max(abs(top), 1e-300)
    peaks = []
    i = start + 1
    while i < end:
        j = i
        while j < end and abs(c[j + 1] - c[j]) <= tol:
            j += 1
        if j < end and c[i - 1] < c[i] - tol and c[j + 1] < c[j] - tol:
            peaks.append((i + j) // 2)
        i = j + 1
    kept = []
    for p in peaks:
        h = c[p]
        lo = p
        while lo > start and c[lo - 1] <= h + tol:
            lo -= 1
        hi = p
        while hi < end and c[hi + 1] <= h + tol:
            hi += 1
        base = max(np.min(c[lo : p + 1]), np.min(c[p : hi + 1]))
        if h - base >= min_prominence * top:
            kept.append(p)
    chosen: list[int] = []
    for p in sorted(kept, key=lambda q: (-c[q], q)):
        if all(abs(p - q) >= min_separation for q in chosen):
            chosen.append(p)
    return np.array(sorted(chosen), np.int64)


def thresholds(hist: np.ndarray, config: EstimatorConfig) -> np.ndarray:
    """Stage 2 in full: the segmentation thresholds of one histogram."""
    curve = fuzziness_curve(hist, config.fuzziness, config.alpha, config.shape_left, config.shape_right)
    return local_maxima(curve, config.min_prominence, config.min_separation)


# --- stage 3: segmentation ---------------------------------------------------------------------


@dataclass(frozen=True)
class RefObject:
    """One segmented object: a connected component of one band."""

    label: int
    band: int
    area: int
    centroid: tuple[float, float]  # (x, y)
    mean_level: float
    bbox: tuple[int, int, int, int]  # (min_row, min_col, max_row, max_col), half-open
    complete: bool  # wholly in view: touches neither the frame's edge nor the unseen surround


def bands(levels: np.ndarray, valid: np.ndarray, cuts: np.ndarray) -> np.ndarray:
    """Band of each pixel: the number of thresholds below its level (a level equal to a threshold
    falls in the lower band); −1 where invalid. Band 0 is the background."""
    b = np.searchsorted(cuts, levels, side="left").astype(np.int64)
    return np.where(valid, b, -1)


def components(foreground: np.ndarray) -> np.ndarray:
    """8-connected components: each pixel gets the raster index of its component's first pixel,
    −1 off the foreground. Min-label propagation with pointer jumping."""
    h, w = foreground.shape
    none = h * w
    label = np.where(foreground, np.arange(h * w).reshape(h, w), none)
    while True:
        padded = np.pad(label, 1, constant_values=none)
        new = label.copy()
        for dy in range(3):
            for dx in range(3):
                np.minimum(new, padded[dy : dy + h, dx : dx + w], out=new)
        new = np.where(foreground, new, none)
        flat = np.append(new.ravel(), none)
        while True:  # pointer jumping: a label names a pixel of the same component
            jumped = flat[flat]
            if np.array_equal(jumped, flat):
                break
            flat = jumped
        new = flat[:-1].reshape(h, w)
        if np.array_equal(new, label):
            break
        label = new
    return np.where(foreground, label, -1)


def unseen_margin(valid: np.ndarray) -> np.ndarray:
    """Pixels that touch what the camera did not see: the frame's edge, or an invalid pixel
    8-connected to the frame's edge (the surround a motion brings into view empty). An object
    with such a pixel is cut by the field of view, so its shape is not rigid from frame to frame."""
    h, w = valid.shape
    comp = components(~valid)
    edge = np.concatenate([comp[0], comp[-1], comp[:, 0], comp[:, -1]])
    surround = np.isin(comp, edge[edge >= 0])
    padded = np.pad(surround, 1, constant_values=True)
    near = np.zeros((h, w), bool)
    for dy in range(3):
        for dx in range(3):
            near |= padded[dy : dy + h, dx : dx + w]
    return near


def segment_levels(
    levels: np.ndarray, valid: np.ndarray, cuts: np.ndarray, min_area: int
) -> tuple[np.ndarray, list[RefObject]]:
    """Stage 3: the objects of every band above the background, and their label image.

    Objects are the 8-connected components of one band with at least ``min_area`` pixels,
    numbered from 1 by band, then by the raster position of their first pixel; 0 is no object.
    An object is ``complete`` when none of its pixels is in :func:`unseen_margin`.
    """
    band = bands(levels, valid, cuts)
    margin = unseen_margin(valid)
    h, w = levels.shape
    label_image = np.zeros((h, w), np.int32)
    objects: list[RefObject] = []
    for b in range(1, len(cuts) + 1):
        comp = components(band == b)
        roots, counts = np.unique(comp[comp >= 0], return_counts=True)
        for root, area in zip(roots, counts):
            if area < min_area:
                continue
            ys, xs = np.nonzero(comp == root)
            n = len(objects) + 1
            label_image[ys, xs] = n
            objects.append(
                RefObject(
                    label=n,
                    band=b,
                    area=int(area),
                    centroid=(float(xs.sum()) / area, float(ys.sum()) / area),
                    mean_level=float(levels[ys, xs].astype(np.int64).sum()) / area,
                    bbox=(int(ys.min()), int(xs.min()), int(ys.max()) + 1, int(xs.max()) + 1),
                    complete=not bool(margin[ys, xs].any()),
                )
            )
    return label_image, objects


# --- stage 4: wavelet features -----------------------------------------------------------------


def _energy_centroid(taps) -> float:
    taps = np.asarray(taps, np.float64)
    return float(np.dot(np.arange(len(taps)), taps**2) / np.dot(taps, taps))


def _position(index: np.ndarray, level: int, last_taps, lo_taps, mode: str) -> np.ndarray:
    """Patch coordinate of a level-``level`` coefficient index along one axis.

    A coefficient's filter taps sit at input samples 2·o + s − j (s = 1, or F/2 for periodization);
    their energy centroid is where the filter responds to an edge, so 2·o + s − τ is the
    coefficient's position in the finer grid, repeated through the low-pass levels above it.
    """
    s = len(last_taps) / 2 if mode == "periodization" else 1.0
    q = 2.0 * index + s - _energy_centroid(last_taps)
    for _ in range(level - 1):
        q = 2.0 * q + s - _energy_centroid(lo_taps)
    return q


def subband_points(
    coeffs: list, wavelet: str, mode: str, rel_threshold: float, origin: tuple[int, int]
) -> list[tuple[int, str, np.ndarray]]:
    """Stage 4's point sets: per level (finest first) and subband H, V, D, the (x, y) image
    coordinates of the coefficients with ``abs(c) > rel_threshold * max(abs(c))`` (row-major order)."""
    w = pywt.Wavelet(wavelet)
    depth = len(coeffs) - 1
    out = []
    for level in range(1, depth + 1):
        details = coeffs[depth - level + 1]  # wavedec2 lists the coarsest level first
        for name, c in zip(_SUBBANDS, details):
            peak = float(np.max(np.abs(c))) if c.size else 0.0
            if not (peak > 0 and math.isfinite(peak)):
                out.append((level, name, np.zeros((0, 2))))
                continue
            r, k = np.nonzero(np.abs(c) > rel_threshold * peak)
            row_taps = w.dec_hi if name in ("H", "D") else w.dec_lo
            col_taps = w.dec_hi if name in ("V", "D") else w.dec_lo
            y = _position(r.astype(np.float64), level, row_taps, w.dec_lo, mode) + origin[0]
            x = _position(k.astype(np.float64), level, col_taps, w.dec_lo, mode) + origin[1]
            out.append((level, name, np.column_stack([x, y])))
    return out


def object_points(
    levels: np.ndarray, label_image: np.ndarray, obj: RefObject, config: EstimatorConfig
) -> list[tuple[int, str, np.ndarray]]:
    """The point sets of one object: the DWT of its mask (or masked levels) over its bounding box
    grown by ``margin``; 3·level sets (per level and subband), or with ``point_sets="level"`` one
    per level (H ∪ V ∪ D). A patch too small for the level gives empty sets."""
    h, w = levels.shape
    r0, c0, r1, c1 = obj.bbox
    r0, c0 = max(r0 - config.patch_margin, 0), max(c0 - config.patch_margin, 0)
    r1, c1 = min(r1 + config.patch_margin, h), min(c1 + config.patch_margin, w)
    inside = label_image[r0:r1, c0:c1] == obj.label
    if config.feature_input == "mask":
        patch = inside.astype(np.float64)
    else:
        patch = np.where(inside, levels[r0:r1, c0:c1], 0).astype(np.float64)
    if min(patch.shape) < 2**config.wavelet_levels:
        sets = [(lv, s, np.zeros((0, 2))) for lv in range(1, config.wavelet_levels + 1) for s in _SUBBANDS]
    else:
        coeffs = pywt.wavedec2(patch, config.wavelet, mode=config.wavelet_mode, level=config.wavelet_levels)
        sets = subband_points(coeffs, config.wavelet, config.wavelet_mode, config.point_threshold, (r0, c0))
    if config.point_sets == "subband":
        return sets
    return [
        (lv, "HVD", np.concatenate([p for (k, _, p) in sets if k == lv])) for lv in range(1, config.wavelet_levels + 1)
    ]


# --- stage 5: ellipse fit ----------------------------------------------------------------------


@dataclass(frozen=True)
class RefEllipse:
    centre: tuple[float, float]  # (x, y)
    semi_major: float
    semi_minor: float
    angle_deg: float  # major axis, counter-clockwise on screen from +x, in [0, 180)


def fit_ellipse(points: np.ndarray) -> RefEllipse | None:
    """Halíř & Flusser's numerically stable direct least-squares ellipse fit on normalised points
    (mean 0, mean squared radius 2); None when there is no elliptic solution, or when the ellipse's
    semi-major axis exceeds 10 times the points' largest extent (a near-parabola)."""
    p = np.asarray(points, np.float64)
    if len(p) < 6 or not np.all(np.isfinite(p)):
        return None
    m = p.mean(axis=0)
    s = math.sqrt(float(np.mean(np.sum((p - m) ** 2, axis=1))) / 2.0)
    if not (s > 0 and math.isfinite(s)):
        return None
    x, y = ((p - m) / s).T
    d1 = np.column_stack([x * x, x * y, y * y])
    d2 = np.column_stack([x, y, np.ones_like(x)])
    s1, s2, s3 = d1.T @ d1, d1.T @ d2, d2.T @ d2
    try:
        t = -np.linalg.solve(s3, s2.T)
    except np.linalg.LinAlgError:
        return None
    m_red = s1 + s2 @ t
    m_red = np.array([m_red[2] / 2.0, -m_red[1], m_red[0] / 2.0])  # C1⁻¹ · M
    values, vectors = np.linalg.eig(m_red)
    best, score = None, 0.0
    for k in range(3):
        if abs(values[k].imag) > 1e-9 * max(1.0, abs(values[k].real)):
            continue
        a1 = vectors[:, k].real
        cond = (4 * a1[0] * a1[2] - a1[1] ** 2) / float(a1 @ a1)
        if cond > score:
            best, score = a1, cond
    if best is None:
        return None
    a, b, c = best
    d, e, f = t @ best
    det = 4 * a * c - b * b
    x0 = (b * e - 2 * c * d) / det
    y0 = (b * d - 2 * a * e) / det
    f0 = f + (d * x0 + e * y0) / 2.0
    q = np.array([[a, b / 2], [b / 2, c]])
    if f0 > 0:
        q, f0 = -q, -f0
    lam, vec = np.linalg.eigh(q)  # ascending: lam[0] is the major axis
    if not (lam[0] > 0 and f0 < 0):
        return None
    major, minor = math.sqrt(-f0 / lam[0]), math.sqrt(-f0 / lam[1])
    vx, vy = vec[:, 0]
    angle = math.degrees(math.atan2(-vy, vx)) % 180.0
    if not all(math.isfinite(v) for v in (x0, y0, major, minor)):
        return None
    if s * major > 10.0 * float(np.ptp(p, axis=0).max()):
        return None  # a near-parabola through a degenerate set, not an outline of the points
    return RefEllipse((m[0] + s * x0, m[1] + s * y0), s * major, s * minor, angle)


# --- stages 6-7: correspondence, estimates, rejection ------------------------------------------


def match_objects(
    prev: list[RefObject], curr: list[RefObject], config: EstimatorConfig, diagonal: float
) -> list[tuple[int, int]]:
    """One-to-one matches (index in prev, index in curr) of complete objects: same band, mean levels within
    ``gate_level``, area ratio at least ``gate_area``, centroids within ``gate_distance`` times
    the image diagonal; greedily by centroid distance (then index)."""
    candidates = []
    for i, a in enumerate(prev):
        for j, b in enumerate(curr):
            if not (a.complete and b.complete):
                continue
            dist = math.hypot(a.centroid[0] - b.centroid[0], a.centroid[1] - b.centroid[1])
            if (
                a.band == b.band
                and abs(a.mean_level - b.mean_level) <= config.match_level_gap
                and min(a.area, b.area) >= config.match_area_ratio * max(a.area, b.area)
                and dist <= config.match_distance * diagonal
            ):
                candidates.append((dist, i, j))
    used_prev, used_curr, matches = set(), set(), []
    for _, i, j in sorted(candidates):
        if i not in used_prev and j not in used_curr:
            used_prev.add(i)
            used_curr.add(j)
            matches.append((i, j))
    return sorted(matches)


def wrap_angle(delta: float) -> float:
    """An angle difference in degrees, modulo 180, into (−90, 90]."""
    w = math.fmod(delta, 180.0)
    if w <= -90.0:
        w += 180.0
    elif w > 90.0:
        w -= 180.0
    return w


def centre_rotations(pairs: list, min_baseline: float) -> np.ndarray:
    """Rotation estimates from the fits' centres (beyond the paper): for every two fits i < j
    whose previous centres are more than ``min_baseline`` apart, the change of the on-screen
    direction (atan2(−y, x)) of the vector between them, wrapped into (−90, 90]."""
    out = []
    for i, (a1, b1) in enumerate(pairs):
        for a2, b2 in pairs[i + 1 :]:
            ux, uy = a2.centre[0] - a1.centre[0], a2.centre[1] - a1.centre[1]
            vx, vy = b2.centre[0] - b1.centre[0], b2.centre[1] - b1.centre[1]
            if math.hypot(ux, uy) > min_baseline:
                out.append(wrap_angle(math.degrees(-math.atan2(vy, vx) + math.atan2(uy, ux))))
    return np.array(out, np.float64)


def reject(values: np.ndarray, config: EstimatorConfig) -> np.ndarray:
    """Inlier mask of one kind of estimate (section 2.4).

    type2 / type1: the values fill the inner bins 1..B−2 of a B = ``rejection_bins`` histogram,
    equal bins over [min, max]; the segmentation sweep runs over it with g_min = 0 and
    g_max = B − 1, one bin beyond the data (eq. (9) gives the ends membership 0, and the extreme
    values, the likeliest outliers, would not count). Its local maxima cut the values into bands,
    and the band holding the most values (the lowest on ties) is kept: its bounding maxima are the
    left and right cut-offs. median: within 3 scaled MADs
    of the median. none: all. Fewer than 3 values, or values all equal, are all kept.
    """
    v = np.asarray(values, np.float64)
    keep = np.ones(len(v), bool)
    if config.rejection == "none" or len(v) < 3:
        return keep
    if config.rejection == "median":
        med = float(np.median(v))
        mad = 1.4826 * float(np.median(np.abs(v - med)))
        return np.abs(v - med) <= 3.0 * mad + 1e-12 * max(1.0, abs(med))
    lo, hi = float(v.min()), float(v.max())
    if hi - lo <= 1e-12 * max(1.0, abs(lo), abs(hi)):
        return keep
    nbins = config.rejection_bins
    inner = nbins - 2
    idx = 1 + np.minimum(np.floor((v - lo) / (hi - lo) * inner).astype(np.int64), inner - 1)
    hist = np.bincount(idx, minlength=nbins)
    curve = fuzziness_curve(
        hist, config.rejection, config.alpha, config.shape_left, config.shape_right, g_range=(0, nbins - 1)
    )
    cuts = local_maxima(curve)
    band = np.searchsorted(cuts, idx, side="left")
    counts = np.bincount(band, minlength=len(cuts) + 1)
    return band == int(np.argmax(counts))


@dataclass(frozen=True)
class RefMotion:
    rotation_deg: float
    tx: float
    ty: float
    ok: bool
    failure: Failure | None
    confidence: float
    n_objects: int
    n_estimates: int
    n_inliers: int


def _failed(failure: Failure, n_objects: int = 0, n_estimates: int = 0) -> RefMotion:
    return RefMotion(0.0, 0.0, 0.0, False, failure, 0.0, n_objects, n_estimates, 0)


def estimate_motion(
    prev_depth: np.ndarray,
    curr_depth: np.ndarray,
    *,
    config: EstimatorConfig | None = None,
    prev_mask: np.ndarray | None = None,
    curr_mask: np.ndarray | None = None,
) -> RefMotion:
    """The paper's estimate of how the scene moved from ``prev_depth`` to ``curr_depth``."""
    config = config or EstimatorConfig(max_pixels=0, refine=False)
    if config.refine:
        raise ValueError("refine=True is beyond the paper and not in the reference (rust/refinement/)")
    if config.max_pixels:
        raise ValueError(
            f"max_pixels={config.max_pixels} (the working resolution) is beyond the paper and not in the "
            "reference: pass max_pixels=0"
        )
    h, w = prev_depth.shape
    prev_valid = valid_mask(prev_depth, prev_mask)
    curr_valid = valid_mask(curr_depth, curr_mask)
    ranges = [
        r
        for r in (
            nearness_range(prev_depth, prev_valid, config.depth_kind),
            nearness_range(curr_depth, curr_valid, config.depth_kind),
        )
        if r
    ]
    joint = (min(r[0] for r in ranges), max(r[1] for r in ranges)) if ranges else None
    prev_levels, prev_valid = prepare(prev_depth, prev_mask, config, joint)
    curr_levels, curr_valid = prepare(curr_depth, curr_mask, config, joint)
    # Stage 6: both frames are banded with the previous frame's thresholds, so bands correspond.
    cuts = thresholds(histogram(prev_levels, prev_valid), config)
    prev_labels, prev_objects = segment_levels(prev_levels, prev_valid, cuts, config.min_area)
    curr_labels, curr_objects = segment_levels(curr_levels, curr_valid, cuts, config.min_area)
    if not any(o.complete for o in prev_objects):
        return _failed(Failure.NO_REFERENCE_OBJECTS)
    matches = match_objects(prev_objects, curr_objects, config, math.hypot(w, h))
    if not matches:
        if not curr_valid.any():
            return _failed(Failure.INVALID_FRAME)
        if not any(o.complete for o in curr_objects):
            return _failed(Failure.NO_CURRENT_OBJECTS)
        return _failed(Failure.NO_MATCH)
    pairs = []  # (prev ellipse, curr ellipse) per (object, level, subband)
    for i, j in matches:
        sets_prev = object_points(prev_levels, prev_labels, prev_objects[i], config)
        sets_curr = object_points(curr_levels, curr_labels, curr_objects[j], config)
        for (_, _, p), (_, _, q) in zip(sets_prev, sets_curr):
            e_prev, e_curr = fit_ellipse(p), fit_ellipse(q)
            if e_prev is not None and e_curr is not None:
                pairs.append((e_prev, e_curr))
    n_objects = len(matches)
    if not pairs:
        return _failed(Failure.NO_FIT, n_objects)
    rotations = np.array(
        [
            wrap_angle(b.angle_deg - a.angle_deg)
            for a, b in pairs
            if max(a.semi_minor / a.semi_major, b.semi_minor / b.semi_major) <= config.max_axis_ratio
        ]
    )
    if config.centre_rotations:
        baseline = config.min_baseline * math.hypot(w, h)
        rotations = np.concatenate([rotations, centre_rotations(pairs, baseline)])
    if len(rotations) == 0:
        return _failed(Failure.TOO_ROUND, n_objects, len(pairs))
    theta = float(np.mean(rotations[reject(rotations, config)]))
    cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
    cos, sin = math.cos(math.radians(theta)), math.sin(math.radians(theta))
    # eq. (15): T = R_θ (C_{i+1} − C0) − (C_i − C0), R_θ = [[cos, −sin], [sin, cos]].
    tr = np.array(
        [
            [
                cos * (b.centre[0] - cx) - sin * (b.centre[1] - cy) - (a.centre[0] - cx),
                sin * (b.centre[0] - cx) + cos * (b.centre[1] - cy) - (a.centre[1] - cy),
            ]
            for a, b in pairs
        ]
    )
    keep_x, keep_y = reject(tr[:, 0], config), reject(tr[:, 1], config)
    t_x, t_y = float(np.mean(tr[keep_x, 0])), float(np.mean(tr[keep_y, 1]))
    # eq. (15)'s T is R(θ)⁻¹ (tx, ty) in the Motion convention: convert here, once.
    tx, ty = cos * t_x + sin * t_y, -sin * t_x + cos * t_y
    n_inliers = int(np.sum(keep_x & keep_y))
    return RefMotion(theta, tx, ty, True, None, n_inliers / len(pairs), n_objects, len(pairs), n_inliers)
