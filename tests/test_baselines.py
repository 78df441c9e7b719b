"""The baseline estimators (egocomp.lab.baselines): each recovers a known motion of a real Middlebury
scene in the project's Motion convention, fails softly on a pair it cannot estimate, and the
rigid fit and its conversion to a Motion are exact."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from egocomp.lab import baselines
from egocomp.motion import Motion
from helpers import load_disparity, load_image

FEATURE_METHODS = ("sift-disparity", "sift-gray", "orb", "ecc")
MIN_OK_INLIERS = 50


@pytest.fixture(scope="module")
def scenes(data_dir):
    cache: dict = {}

    def get(scene: str):
        if scene not in cache:
            cache[scene] = (load_disparity(data_dir, scene), load_image(data_dir, scene))
        return cache[scene]

    return get


def moved(depth: np.ndarray, image: np.ndarray, m: Motion):
    """The scene moved by ``m``: depth nearest-neighbour (0 outside), image bilinear."""
    h, w = depth.shape
    return (
        cv2.warpAffine(depth, m.matrix, (w, h), flags=cv2.INTER_NEAREST, borderValue=0),
        cv2.warpAffine(image, m.matrix, (w, h), flags=cv2.INTER_LINEAR, borderValue=0),
    )


def run(method: str, scenes, scene: str, rot: float, tx: float, ty: float):
    d, im = scenes(scene)
    truth = Motion(rot, tx, ty, shape=d.shape)
    cd, ci = moved(d, im, truth)
    return truth, baselines.estimate(method, d, cd, im, ci)


def assert_close(est: Motion, truth: Motion, deg: float, px: float) -> None:
    assert est.ok, est.reason
    assert est.shape == truth.shape
    err = (est.rotation_deg - truth.rotation_deg, est.tx - truth.tx, est.ty - truth.ty)
    assert abs(err[0]) <= deg and abs(err[1]) <= px and abs(err[2]) <= px, (est, err)


# --- Recovery of a known motion ----------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["art", "teddy"])
@pytest.mark.parametrize("method", FEATURE_METHODS)
def test_feature_methods_recover_motion(method, scene, scenes):
    truth, est = run(method, scenes, scene, 5.0, 8.0, -6.0)
    assert_close(est, truth, 0.3, 1.0)
    assert 0.0 < est.confidence <= 1.0


@pytest.mark.parametrize("method", FEATURE_METHODS)
def test_feature_methods_recover_the_opposite_motion(method, scenes):
    # A clockwise rotation and the other signs: a sign slip in the conversion cannot pass both.
    truth, est = run(method, scenes, "art", -4.0, -5.0, 7.0)
    assert_close(est, truth, 0.3, 1.0)


@pytest.mark.parametrize(
    ("scene", "motion"), [("art", (2.0, 3.0, -2.0)), ("teddy", (2.0, 3.0, -2.0)), ("art", (-2.0, -3.0, 2.0))]
)
def test_icp_recovers_motion(scene, motion, scenes):
    truth, est = run("icp", scenes, scene, *motion)
    assert_close(est, truth, 1.0, 2.0)
    assert est.n_inliers > 100 and est.n_inliers <= est.n_estimates
    assert est.confidence == pytest.approx(est.n_inliers / est.n_estimates)


@pytest.mark.parametrize(("scene", "shift"), [("art", (8.0, -6.0)), ("teddy", (-5.0, 7.0)), ("art", (3.5, 2.25))])
def test_phase_correlation_recovers_translation(scene, shift, scenes):
    truth, est = run("phase-correlation", scenes, scene, 0.0, *shift)
    assert_close(est, truth, 0.0, 0.5)


@pytest.mark.parametrize("scene", ["art", "teddy"])
def test_phase_correlation_of_identical_frames_is_zero(scene, scenes):
    # 370 and 375 rows pad to an odd DFT size (375), where cv2.phaseCorrelate alone says 0.5 px.
    d, im = scenes(scene)
    assert cv2.getOptimalDFTSize(d.shape[0]) % 2 == 1
    est = baselines.estimate("phase-correlation", None, None, im, im)
    assert est.ok and abs(est.tx) < 1e-3 and abs(est.ty) < 1e-3, est


def test_ransac_counts(scenes):
    truth, est = run("orb", scenes, "art", 5.0, 8.0, -6.0)
    assert MIN_OK_INLIERS <= est.n_inliers <= est.n_estimates
    assert est.confidence == pytest.approx(est.n_inliers / est.n_estimates)


def test_deterministic(scenes):
    d, im = scenes("teddy")
    cd, ci = moved(d, im, Motion(5.0, 8.0, -6.0, shape=d.shape))
    for method in ("sift-disparity", "orb"):
        assert baselines.estimate(method, d, cd, im, ci) == baselines.estimate(method, d, cd, im, ci)


def test_gray_and_bgr_inputs_agree(scenes):
    d, im = scenes("teddy")
    cd, ci = moved(d, im, Motion(5.0, 8.0, -6.0, shape=d.shape))
    gray = baselines.estimate(
        "orb", None, None, cv2.cvtColor(im, cv2.COLOR_BGR2GRAY), cv2.cvtColor(ci, cv2.COLOR_BGR2GRAY)
    )
    assert gray == baselines.estimate("orb", d, cd, im, ci)


# --- Failures ------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", baselines.METHODS)
def test_constant_frames_fail_softly(method):
    shape = (120, 160)
    flat = np.full(shape, 128, np.uint8)
    est = baselines.estimate(method, flat, flat.copy(), flat, flat.copy())
    assert not est.ok
    assert est.reason
    assert est.confidence == 0.0
    assert est.shape == shape
    assert (est.rotation_deg, est.tx, est.ty) == (0.0, 0.0, 0.0)


def test_unknown_depth_everywhere_fails_softly():
    zero = np.zeros((100, 100), np.uint8)
    for method in ("sift-disparity", "icp"):
        est = baselines.estimate(method, zero, zero, None, None)
        assert not est.ok and est.reason, (method, est)


def test_unknown_method_raises():
    with pytest.raises(ValueError, match="no-such-method"):
        baselines.estimate("no-such-method", None, None, None, None)


def test_bad_inputs_raise(scenes):
    d, im = scenes("art")
    with pytest.raises(ValueError, match="shape"):
        baselines.estimate("orb", None, None, im, im[:-1])
    with pytest.raises(TypeError, match="uint8"):
        baselines.estimate("icp", d.astype(np.float32), d.astype(np.float32), None, None)


def test_methods():
    assert baselines.METHODS == ("sift-disparity", "sift-gray", "orb", "ecc", "icp", "phase-correlation")


# --- The rigid fit and the Motion conversion ----------------------------------------------------


def rotation(phi: float) -> np.ndarray:
    return np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])


def test_fit_rigid_is_exact():
    rng = np.random.default_rng(1)
    src = rng.uniform(0, 400, (40, 2))
    for phi in (0.0, 0.3, -1.2, 3.0):
        r, t = rotation(phi), np.array([12.5, -7.25])
        fit = baselines.fit_rigid(src, src @ r.T + t)
        assert fit is not None
        np.testing.assert_allclose(fit[0], r, atol=1e-9)
        np.testing.assert_allclose(fit[1], t, atol=1e-9)


def test_fit_rigid_never_reflects_and_has_no_scale():
    rng = np.random.default_rng(2)
    src = rng.uniform(-50, 50, (30, 2))
    dst = 1.5 * src * np.array([1.0, -1.0])  # a scaled mirror image
    r, _ = baselines.fit_rigid(src, dst)
    assert np.linalg.det(r) == pytest.approx(1.0)
    np.testing.assert_allclose(r @ r.T, np.eye(2), atol=1e-12)


def test_fit_rigid_degenerate():
    p = np.array([[3.0, 4.0]] * 5)
    assert baselines.fit_rigid(p, p + 1) is None
    assert baselines.fit_rigid(p[:1], p[:1]) is None


def test_ransac_rigid_rejects_outliers_exactly():
    rng = np.random.default_rng(3)
    src = rng.uniform(0, 450, (100, 2))
    r, t = rotation(math.radians(-7.0)), np.array([-3.0, 9.5])
    dst = src @ r.T + t
    outliers = rng.permutation(100)[:35]
    dst[outliers] += rng.uniform(10, 80, (35, 2)) * rng.choice([-1, 1], (35, 2))
    fit = baselines.ransac_rigid(src, dst)
    assert fit is not None
    r_fit, t_fit, inliers = fit
    np.testing.assert_allclose(r_fit, r, atol=1e-9)
    np.testing.assert_allclose(t_fit, t, atol=1e-9)
    expected = np.ones(100, bool)
    expected[outliers] = False
    np.testing.assert_array_equal(inliers, expected)


def test_ransac_rigid_too_few():
    p = np.array([[0.0, 0.0], [1.0, 0.0]])
    assert baselines.ransac_rigid(p, p) is None


@pytest.mark.parametrize(("theta", "tx", "ty"), [(5.0, 8.0, -6.0), (-33.0, 1.5, 4.0), (170.0, -2.0, 0.0)])
def test_rigid_to_motion_matches_get_rotation_matrix_2d(theta, tx, ty):
    h, w = 370, 463
    c = ((w - 1) / 2.0, (h - 1) / 2.0)
    m = cv2.getRotationMatrix2D(c, theta, 1.0)
    m[:, 2] += (tx, ty)
    rng = np.random.default_rng(4)
    src = rng.uniform(0, 460, (20, 2))
    dst = src @ m[:, :2].T + m[:, 2]  # the points the OpenCV matrix moves them to
    r, t0 = baselines.fit_rigid(src, dst)
    motion = baselines.rigid_to_motion(r, t0, (h, w))
    assert motion.rotation_deg == pytest.approx(theta, abs=1e-9)
    assert motion.tx == pytest.approx(tx, abs=1e-9)
    assert motion.ty == pytest.approx(ty, abs=1e-9)
    np.testing.assert_allclose(motion.matrix, m, atol=1e-9)
