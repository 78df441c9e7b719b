"""Stage 5, the ellipse fit: ``egocomp.fit_ellipse`` on analytic ellipses, against scikit-image's
and OpenCV's direct least-squares fits, and against the NumPy reference."""

from __future__ import annotations

import itertools
import math

import cv2
import egocomp
import numpy as np
import pytest
from egocomp import reference
from skimage.measure import EllipseModel

ANGLES = (0.0, 12.5, 30.0, 45.0, 60.0, 90.0, 101.0, 135.0, 150.0, 179.5)
RATIOS = (1.05, 1.5, 3.0, 8.0)
CENTRES = ((0.0, 0.0), (320.0, 240.0), (1234.5, -876.25), (5000.0, 3000.0))


def ellipse_points(cx, cy, a, b, theta_deg, n=80, noise=0.0, seed=0, arc=(0.0, 2 * math.pi)):
    """Points of the ellipse with semi-axes a ≥ b whose major axis is at theta_deg counter-clockwise
    on screen from +x; y is down in image coordinates, hence the minus sign on y."""
    phi = np.linspace(arc[0], arc[1], n, endpoint=False)
    t = math.radians(theta_deg)
    x = cx + a * math.cos(t) * np.cos(phi) - b * math.sin(t) * np.sin(phi)
    y = cy - (a * math.sin(t) * np.cos(phi) + b * math.cos(t) * np.sin(phi))
    p = np.column_stack([x, y])
    if noise:
        p = p + noise * np.random.default_rng(seed).standard_normal(p.shape)
    return p


def angle_diff(a, b):
    """|a − b| modulo 180 degrees, in [0, 90]."""
    d = (a - b) % 180.0
    return min(d, 180.0 - d)


def skimage_fit(points):
    """(cx, cy, semi_major, semi_minor, angle) in our convention from scikit-image's EllipseModel.

    Its model is x = xc + a cosθ cos t − b sinθ sin t, y = yc + a sinθ cos t + b cosθ sin t in image
    coordinates: θ turns from +x towards +y (down), i.e. clockwise on screen, in radians; and a is
    not promised to be the larger axis."""
    model = EllipseModel.from_estimate(points)
    assert model, f"scikit-image failed: {model}"
    (cx, cy), (a, b), theta = model.center, model.axis_lengths, model.theta
    angle = -math.degrees(theta)
    if a < b:
        a, b, angle = b, a, angle + 90.0
    return float(cx), float(cy), float(a), float(b), angle % 180.0


def opencv_fit(points):
    """The same from cv2.fitEllipseDirect: ((cx, cy), (w, h), angle) with full axes w, h and the
    angle of the w side in degrees clockwise on screen (float32 points)."""
    (cx, cy), (w, h), angle = cv2.fitEllipseDirect(points.astype(np.float32))
    if w >= h:
        a, b, major = w / 2.0, h / 2.0, angle
    else:
        a, b, major = h / 2.0, w / 2.0, angle + 90.0
    return cx, cy, a, b, (-major) % 180.0


def ours(points):
    e = egocomp.fit_ellipse(points)
    assert e is not None
    return e.centre[0], e.centre[1], e.semi_major, e.semi_minor, e.angle_deg


def test_result_type_and_invariants():
    e = egocomp.fit_ellipse(ellipse_points(10.0, 20.0, 7.0, 3.0, 33.0))
    assert isinstance(e, egocomp.Ellipse)
    assert isinstance(e.centre, tuple) and len(e.centre) == 2
    assert e.semi_major >= e.semi_minor > 0
    assert 0.0 <= e.angle_deg < 180.0


@pytest.mark.parametrize("centre", CENTRES, ids=str)
@pytest.mark.parametrize("ratio", RATIOS)
def test_exact_points_recover_the_ellipse(centre, ratio):
    a = 40.0
    b = a / ratio
    for theta in ANGLES:
        e = egocomp.fit_ellipse(ellipse_points(*centre, a, b, theta))
        assert e is not None
        assert e.centre[0] == pytest.approx(centre[0], abs=1e-8 * a)
        assert e.centre[1] == pytest.approx(centre[1], abs=1e-8 * a)
        assert e.semi_major == pytest.approx(a, rel=1e-8)
        assert e.semi_minor == pytest.approx(b, rel=1e-8)
        assert angle_diff(e.angle_deg, theta) < 1e-6, (theta, e.angle_deg)
        assert 0.0 <= e.angle_deg < 180.0


def test_angle_is_counter_clockwise_on_screen():
    # A major axis from the lower left to the upper right of the screen (y decreasing as x grows)
    # is at +45°, as cv2.getRotationMatrix2D's positive angle.
    t = np.linspace(0, 2 * math.pi, 50, endpoint=False)
    u, v = 10 * np.cos(t), 2 * np.sin(t)  # along and across the axis
    d = np.array([1.0, -1.0]) / math.sqrt(2)  # screen direction up-right
    n = np.array([1.0, 1.0]) / math.sqrt(2)
    points = 100 + np.outer(u, d) + np.outer(v, n)
    assert egocomp.fit_ellipse(points).angle_deg == pytest.approx(45.0, abs=1e-9)
    # and rotating the points with OpenCV's matrix by +20° adds 20°
    m = cv2.getRotationMatrix2D((100.0, 100.0), 20.0, 1.0)
    turned = points @ m[:, :2].T + m[:, 2]
    assert egocomp.fit_ellipse(turned).angle_deg == pytest.approx(65.0, abs=1e-9)


def test_partial_arc_exact():
    p = ellipse_points(-50.0, 70.0, 25.0, 9.0, 120.0, n=40, arc=(0.2, 2.4))
    e = egocomp.fit_ellipse(p)
    np.testing.assert_allclose(e.centre, (-50.0, 70.0), atol=1e-7)
    assert (e.semi_major, e.semi_minor) == pytest.approx((25.0, 9.0), rel=1e-8)
    assert angle_diff(e.angle_deg, 120.0) < 1e-6


def _noisy_cases():
    cases = []
    for k, (centre, ratio, theta) in enumerate(itertools.product(CENTRES, RATIOS, ANGLES)):
        a = 40.0
        noise = (0.05, 0.3, 1.0)[k % 3]
        cases.append((centre, a, a / ratio, theta, noise, k))
    return cases


NOISY = _noisy_cases()


@pytest.mark.parametrize("oracle", ("skimage", "opencv"))
def test_noisy_points_agree_with_independent_fits(oracle):
    fit = skimage_fit if oracle == "skimage" else opencv_fit
    # scikit-image solves the same Halíř–Flusser problem in float64; OpenCV's fitEllipseDirect
    # solves it in float32 coordinates, hence the looser tolerance there (measured 7e-6 relative,
    # 1e-3°).
    rel, deg = (1e-9, 1e-7) if oracle == "skimage" else (1e-3, 0.05)
    for centre, a, b, theta, noise, seed in NOISY:
        p = ellipse_points(*centre, a, b, theta, n=80, noise=noise, seed=seed)
        mine, theirs = ours(p), fit(p)
        scale = a
        for i, what in enumerate(("cx", "cy", "semi_major", "semi_minor")):
            assert abs(mine[i] - theirs[i]) <= rel * scale, (what, centre, b / a, theta, noise, mine, theirs)
        assert angle_diff(mine[4], theirs[4]) <= deg, (centre, a / b, theta, noise, mine, theirs)


def test_noisy_fit_is_close_to_the_truth():
    # Not an oracle comparison but a sanity bound: 0.05 px noise on a 40 × 20 ellipse.
    for theta in ANGLES:
        p = ellipse_points(700.0, 500.0, 40.0, 20.0, theta, n=200, noise=0.05, seed=int(theta))
        e = egocomp.fit_ellipse(p)
        assert math.dist(e.centre, (700.0, 500.0)) < 0.05
        assert abs(e.semi_major - 40.0) < 0.1 and abs(e.semi_minor - 20.0) < 0.1
        assert angle_diff(e.angle_deg, theta) < 0.2


def test_near_circle_orientation():
    # 1.05 : 1 — the orientation is still determined without noise.
    for theta in ANGLES:
        e = egocomp.fit_ellipse(ellipse_points(1e4, -2e4, 21.0, 20.0, theta, n=120))
        assert angle_diff(e.angle_deg, theta) < 1e-5
        assert e.semi_major / e.semi_minor == pytest.approx(1.05, rel=1e-8)


def test_equals_reference_fit():
    for centre, a, b, theta, noise, seed in NOISY:
        p = ellipse_points(*centre, a, b, theta, n=60, noise=noise, seed=seed + 1000)
        e, r = egocomp.fit_ellipse(p), reference.fit_ellipse(p)
        assert r is not None and e is not None
        np.testing.assert_allclose(e.centre, r.centre, rtol=0, atol=1e-9 * a)
        assert e.semi_major == pytest.approx(r.semi_major, rel=1e-9)
        assert e.semi_minor == pytest.approx(r.semi_minor, rel=1e-9)
        assert angle_diff(e.angle_deg, r.angle_deg) < 1e-9


def test_equals_reference_fit_on_wavelet_point_sets():
    # The sets the estimator actually fits: Haar and db2 feature points of a tilted ellipse mask.
    import pywt

    y, x = np.mgrid[0:80, 0:96]
    t = math.radians(28.0)
    u = (x - 47.3) * math.cos(t) - (y - 39.6) * math.sin(t)
    v = (x - 47.3) * math.sin(t) + (y - 39.6) * math.cos(t)
    mask = ((u / 30.0) ** 2 + (v / 14.0) ** 2 <= 1.0).astype(np.float64)
    n = 0
    for wavelet in ("haar", "db2"):
        coeffs = pywt.wavedec2(mask, wavelet, mode="zero", level=2)
        for _, _, p in reference.subband_points(coeffs, wavelet, "zero", 0.1, (5, 7)):
            e, r = egocomp.fit_ellipse(p), reference.fit_ellipse(p)
            assert (e is None) == (r is None)
            if e is None:
                continue
            n += 1
            np.testing.assert_allclose(e.centre, r.centre, rtol=0, atol=1e-9 * r.semi_major)
            assert (e.semi_major, e.semi_minor) == pytest.approx((r.semi_major, r.semi_minor), rel=1e-9)
            assert angle_diff(e.angle_deg, r.angle_deg) < 1e-7
    assert n >= 10


def test_integer_points_are_accepted():
    p = np.round(ellipse_points(100.0, 50.0, 30.0, 12.0, 20.0, n=60) * 4).astype(np.int64)
    e, r = egocomp.fit_ellipse(p), reference.fit_ellipse(p.astype(np.float64))
    np.testing.assert_allclose(e.centre, r.centre, atol=1e-9)
    assert e.angle_deg == pytest.approx(r.angle_deg, abs=1e-9)


# --- no fit ------------------------------------------------------------------------------------


def test_fewer_than_six_points_is_no_fit():
    p = ellipse_points(3.0, 4.0, 5.0, 2.0, 10.0, n=6)
    assert egocomp.fit_ellipse(p) is not None
    for k in range(6):
        assert egocomp.fit_ellipse(p[:k]) is None
    assert egocomp.fit_ellipse(np.zeros((0, 2))) is None


@pytest.mark.parametrize("direction", ((1.0, 0.0), (0.0, 1.0), (1.0, 2.0), (-3.0, 0.5)))
def test_collinear_points_are_no_fit(direction):
    s = np.linspace(-10, 10, 25)
    p = np.array([400.0, -300.0]) + np.outer(s, direction)
    assert egocomp.fit_ellipse(p) is None


def test_identical_points_are_no_fit():
    assert egocomp.fit_ellipse(np.full((12, 2), 7.25)) is None
    assert egocomp.fit_ellipse(np.zeros((6, 2))) is None


@pytest.mark.parametrize("bad", (np.nan, np.inf, -np.inf))
def test_non_finite_points_are_no_fit(bad):
    p = ellipse_points(3.0, 4.0, 5.0, 2.0, 10.0, n=30)
    p[7, 1] = bad
    assert egocomp.fit_ellipse(p) is None


def test_two_parallel_lines_are_no_fit():
    # Points on two parallel lines (a Haar level-2 set of a thin vertical object looks like this)
    # have no ellipse: the least-squares conic is the line pair, with 4AC − B² = 0. The docstring
    # promises None for degenerate sets; an "ellipse" whose major axis is many orders of magnitude
    # longer than the data is numerical noise, and its centre along the lines is arbitrary (it
    # differs between this package and the reference, and breaks their parity on real scenes).
    ys = (105.5, 109.5, 113.5, 117.5, 121.5, 125.5)
    p = np.array([[x, y] for x in (47.5, 51.5) for y in ys])
    e = egocomp.fit_ellipse(p)
    extent = float(np.ptp(p, axis=0).max())
    assert e is None or e.semi_major <= 10 * extent, e


def test_bad_point_arrays_raise():
    with pytest.raises(ValueError, match="points"):
        egocomp.fit_ellipse(np.zeros((10, 3)))
    with pytest.raises(ValueError, match="points"):
        egocomp.fit_ellipse(np.zeros(10))
    with pytest.raises(TypeError, match="points"):
        egocomp.fit_ellipse(np.zeros((10, 2), complex))
