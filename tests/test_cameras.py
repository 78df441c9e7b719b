"""Two cameras on one rig: the depth camera's motion moved to a colour camera that is not registered
to it (``Motion.to_camera``), and ``compensate`` and ``Stabilizer`` with both cameras' intrinsics.

The oracle is a synthetic rig: a texture on the plane at infinity seen by camera A (640×480,
f = 600) and camera B (320×240, f = 250, its principal point elsewhere), both turned by one camera
rotation R, which moves each camera's image by its homography ``K R K⁻¹`` (``cv2.warpPerspective``).
Each camera's true in-plane motion is the least-squares rigid fit of its homography over its own
pixels (``egocomp.lab.baselines.fit_rigid``, a point fit independent of ``to_camera``'s algebra).
"""

from __future__ import annotations

import math

import cv2
import egocomp
import numpy as np
import pytest
from egocomp import Failure, Intrinsics, Motion
from egocomp.lab.baselines import fit_rigid, rigid_to_motion
from egocomp.lab.real import Camera

# The principal points are exact in float32, which cv2.getRotationMatrix2D takes its centre in.
A = Intrinsics(600.0, 600.0, 318.5, 247.25)
SHAPE_A = (480, 640)
B = Intrinsics(250.0, 250.0, 165.0, 112.5)
B_ANISOTROPIC = Intrinsics(250.0, 265.0, 165.0, 112.5)  # fy/fx differs from A's: the rigid fit
SHAPE_B = (240, 320)
# The PSNR is taken inside a margin of 15 % a side, which no warp here brings the border into.
MARGIN = 0.15


def _texture(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Gray levels on the plane at infinity, at normalised coordinates (X/Z, Y/Z): 24 gratings of
    wavelength 0.03 to 0.15 (7 to 90 px in these cameras), smooth enough to resample."""
    rng = np.random.default_rng(3)
    out = np.zeros_like(x)
    for _ in range(24):
        angle, wavelength, phase = rng.uniform(0, math.pi), rng.uniform(0.03, 0.15), rng.uniform(0, 2 * math.pi)
        out += np.cos(2 * math.pi * (x * math.cos(angle) + y * math.sin(angle)) / wavelength + phase)
    return (128 + 110 * out / np.abs(out).max()).astype(np.float32)


def _render(camera: Intrinsics, shape: tuple[int, int]) -> np.ndarray:
    """What ``camera`` sees of the texture, unturned."""
    rows, cols = np.mgrid[0 : shape[0], 0 : shape[1]].astype(np.float64)
    rays = np.linalg.inv(camera.matrix) @ np.stack([cols.ravel(), rows.ravel(), np.ones(cols.size)])
    return _texture((rays[0] / rays[2]).reshape(shape), (rays[1] / rays[2]).reshape(shape))


def _rotation(roll_deg: float, pan_deg: float, tilt_deg: float) -> np.ndarray:
    """The camera rotation: a roll about the optical axis (z), a pan about y and a tilt about x."""
    r, p, t = map(math.radians, (roll_deg, pan_deg, tilt_deg))
    roll = np.array([[math.cos(r), -math.sin(r), 0], [math.sin(r), math.cos(r), 0], [0, 0, 1]])
    pan = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    tilt = np.array([[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])
    return roll @ pan @ tilt


def _homography(camera: Intrinsics, rotation: np.ndarray) -> np.ndarray:
    return camera.matrix @ rotation @ np.linalg.inv(camera.matrix)


def _true_motion(homography: np.ndarray, shape: tuple[int, int], step: int = 4) -> Motion:
    """The rigid motion closest to the homography over the frame's pixels (every ``step``-th)."""
    rows, cols = np.mgrid[0 : shape[0] : step, 0 : shape[1] : step].astype(np.float64)
    src = np.stack([cols.ravel(), rows.ravel(), np.ones(cols.size)])
    dst = homography @ src
    fit = fit_rigid(src[:2].T, (dst[:2] / dst[2]).T)
    assert fit is not None
    return rigid_to_motion(fit[0], fit[1], shape)


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    """PSNR (peak 255) over the frame inside the margin."""
    h, w = a.shape[:2]
    dy, dx = int(MARGIN * h), int(MARGIN * w)
    d = a[dy : h - dy, dx : w - dx].astype(np.float64) - b[dy : h - dy, dx : w - dx].astype(np.float64)
    return 10.0 * math.log10(255.0**2 / max(float(np.mean(d * d)), 1e-12))


def _same(m: Motion, n: Motion, abs: float = 1e-9) -> None:
    assert m.shape == n.shape
    assert (m.rotation_deg, m.tx, m.ty) == pytest.approx((n.rotation_deg, n.tx, n.ty), abs=abs), (m, n)


# --- Intrinsics -----------------------------------------------------------------------------------


def test_intrinsics_matrix_and_numpy_scalars():
    k = Intrinsics(np.float32(600.5), np.int64(601), 319.5, np.float64(-2.0))
    assert (k.fx, k.fy, k.cx, k.cy) == (600.5, 601.0, 319.5, -2.0)
    assert all(type(v) is float for v in (k.fx, k.fy, k.cx, k.cy))
    np.testing.assert_array_equal(k.matrix, [[600.5, 0, 319.5], [0, 601, -2], [0, 0, 1]])
    assert k.matrix.dtype == np.float64
    assert k == Intrinsics(600.5, 601.0, 319.5, -2.0) and hash(k) == hash(Intrinsics(600.5, 601.0, 319.5, -2.0))


BAD_INTRINSICS = [
    ({"fx": 0.0}, ValueError, r"Intrinsics\.fx must be finite and > 0, got 0\.0"),
    ({"fy": -250.0}, ValueError, r"Intrinsics\.fy must be finite and > 0, got -250\.0"),
    ({"fx": math.nan}, ValueError, r"Intrinsics\.fx must be finite"),
    ({"fy": math.inf}, ValueError, r"Intrinsics\.fy must be finite"),
    ({"fx": 10**400}, ValueError, r"Intrinsics\.fx must be finite"),
    ({"cx": math.nan}, ValueError, r"Intrinsics\.cx must be finite"),
    ({"cy": -math.inf}, ValueError, r"Intrinsics\.cy must be finite"),
    ({"fx": "600"}, TypeError, r"Intrinsics\.fx must be a number, got str"),
    ({"cy": None}, TypeError, r"Intrinsics\.cy must be a number, got NoneType"),
    ({"fy": True}, TypeError, r"Intrinsics\.fy must be a number, got bool"),
    ({"cx": np.array([1.0])}, TypeError, r"Intrinsics\.cx must be a number, got ndarray"),
]


@pytest.mark.parametrize(("change", "error", "message"), BAD_INTRINSICS, ids=[str(c) for c, _, _ in BAD_INTRINSICS])
def test_bad_intrinsics_raise_naming_the_field(change, error, message):
    values = {"fx": 600.0, "fy": 600.0, "cx": 319.5, "cy": 239.5} | change
    with pytest.raises(error, match=message):
        Intrinsics(**values)


def test_the_labs_camera_is_intrinsics_with_a_depth_unit():
    camera = Camera(517.3, 516.5, 318.6, 255.3)
    assert isinstance(camera, Intrinsics) and camera.depth_scale == 5000.0
    np.testing.assert_array_equal(camera.matrix, Intrinsics(517.3, 516.5, 318.6, 255.3).matrix)
    with pytest.raises(ValueError, match=r"Camera\.fx must be finite and > 0"):
        Camera(0.0, 516.5, 318.6, 255.3)
    with pytest.raises(ValueError, match=r"Camera\.depth_scale must be finite and > 0, got 0\.0"):
        Camera(517.3, 516.5, 318.6, 255.3, 0.0)


# --- Motion.to_camera: the model, exactly -------------------------------------------------------


def _about(point: tuple[float, float], rotation_deg: float, shape: tuple[int, int]) -> Motion:
    """A rotation about ``point`` as a Motion about the frame's centre, from OpenCV's matrix."""
    m = cv2.getRotationMatrix2D(point, rotation_deg, 1.0)
    centre = cv2.getRotationMatrix2D(((shape[1] - 1) / 2.0, (shape[0] - 1) / 2.0), rotation_deg, 1.0)
    return Motion(rotation_deg, *(m[:, 2] - centre[:, 2]), shape=shape)


@pytest.mark.parametrize("rotation_deg", [3.0, -7.5, 30.0])
def test_a_roll_turns_about_each_cameras_principal_point(rotation_deg):
    # A roll about the optical axis turns each image about its own principal point by the same angle.
    in_a = _about((A.cx, A.cy), rotation_deg, SHAPE_A)
    assert abs(in_a.tx) > 0.1 or abs(in_a.ty) > 0.1  # the principal point is off the centre
    _same(in_a.to_camera(A, B, SHAPE_B), _about((B.cx, B.cy), rotation_deg, SHAPE_B))


def test_a_translation_scales_by_each_axis_focal_length_ratio():
    m = Motion(0.0, 6.0, -4.0, shape=SHAPE_A).to_camera(A, B_ANISOTROPIC, SHAPE_B)
    _same(m, Motion(0.0, 6.0 * 250 / 600, -4.0 * 265 / 600, shape=SHAPE_B))
    # With no rotation the centre makes no difference, so the motion's shape may be unknown.
    _same(Motion(0.0, 6.0, -4.0).to_camera(A, B_ANISOTROPIC, SHAPE_B), m)


def test_the_identity_stays_the_identity():
    for source in (Motion.identity(SHAPE_A), Motion.identity()):
        m = source.to_camera(A, B_ANISOTROPIC, SHAPE_B)
        assert m.ok and m.shape == SHAPE_B
        assert (m.rotation_deg, m.tx, m.ty) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_equal_intrinsics_and_shape_is_a_no_op():
    rng = np.random.default_rng(5)
    for camera in (A, B_ANISOTROPIC):
        for _ in range(20):
            m = Motion(*rng.uniform([-45, -30, -30], [45, 30, 30]), confidence=0.7, n_objects=3, shape=SHAPE_A)
            same = m.to_camera(camera, Intrinsics(camera.fx, camera.fy, camera.cx, camera.cy), SHAPE_A)
            _same(same, m)
            assert (same.confidence, same.n_objects, same.failure) == (0.7, 3, None)


@pytest.mark.parametrize(
    ("there", "shape"),
    [(B, SHAPE_B), (Intrinsics(1200.0, 1260.0, 700.0, 500.0), (1080, 1440))],
    ids=["smaller", "anisotropic-pixels-alike"],
)
def test_a_round_trip_returns_the_motion(there, shape):
    # Equal focal-length ratios on both axes (A's pixels are square and B's too, or both cameras'
    # pixels are alike): the move is exact, so going back returns the motion.
    here = A if there is B else Intrinsics(600.0, 630.0, 318.5, 247.25)
    rng = np.random.default_rng(6)
    for _ in range(20):
        m = Motion(*rng.uniform([-45, -30, -30], [45, 30, 30]), shape=SHAPE_A)
        moved = m.to_camera(here, there, shape)
        assert moved.shape == shape and moved.rotation_deg == pytest.approx(m.rotation_deg, abs=1e-9)
        _same(moved.to_camera(there, here, SHAPE_A), m)


def test_the_rotation_keeps_its_whole_turns():
    m = Motion(370.0, 2.0, 1.0, shape=SHAPE_A).to_camera(A, B, SHAPE_B)
    assert m.rotation_deg == pytest.approx(370.0, abs=1e-9)
    np.testing.assert_allclose(m.matrix, Motion(10.0, m.tx, m.ty, shape=SHAPE_B).matrix, atol=1e-12)


def test_a_failed_motion_stays_failed():
    failed = Motion.failed(Failure.NO_MATCH, SHAPE_A, reason="no match in the test")
    for source in (failed, Motion.failed(Failure.INVALID_FRAME)):
        m = source.to_camera(A, B, SHAPE_B)
        assert not m.ok and m.failure is source.failure and m.reason == source.reason
        assert (m.rotation_deg, m.tx, m.ty, m.confidence, m.shape) == (0.0, 0.0, 0.0, 0.0, SHAPE_B)


def test_to_camera_argument_errors():
    m = Motion(2.0, 1.0, 1.0, shape=SHAPE_A)
    with pytest.raises(TypeError, match="from_intrinsics must be an egocomp.Intrinsics, got tuple"):
        m.to_camera((600.0, 600.0, 320.0, 240.0), B, SHAPE_B)
    with pytest.raises(TypeError, match="to_intrinsics must be an egocomp.Intrinsics, got ndarray"):
        m.to_camera(A, B.matrix, SHAPE_B)
    for shape, error in (((240,), TypeError), ((240.0, 320), TypeError), ((0, 320), ValueError), (240, TypeError)):
        with pytest.raises(error, match="shape must be a frame's"):
            m.to_camera(A, B, shape)
    with pytest.raises(ValueError, match=r"shape is \(0, 0\): its rotation of 2\.0° has no known centre"):
        Motion(2.0, 1.0, 1.0).to_camera(A, B, SHAPE_B)


# --- the rig: a camera rotation seen by both cameras ---------------------------------------------


# (roll, pan, tilt) in degrees, and how far the moved motion may be from B's own: the rigid fit of a
# homography over a frame depends a little on its field of view (A's 56°, B's 65° across), which
# grows with pan and tilt.
TURNS = [((4.0, 0.8, -0.5), 0.05, 0.3), ((3.0, 0.0, 0.0), 0.005, 0.05), ((-2.0, 1.5, 1.0), 0.05, 0.5)]


@pytest.mark.slow
@pytest.mark.parametrize("target", [B, B_ANISOTROPIC], ids=["square", "anisotropic"])
@pytest.mark.parametrize(("turn", "tol_deg", "tol_px"), TURNS, ids=[str(t) for t, _, _ in TURNS])
def test_a_camera_rotation_measured_in_one_camera_compensates_the_other(target, turn, tol_deg, tol_px):
    rotation = _rotation(*turn)
    truth_a = _true_motion(_homography(A, rotation), SHAPE_A)
    truth_b = _true_motion(_homography(target, rotation), SHAPE_B)
    moved = truth_a.to_camera(A, target, SHAPE_B)
    assert moved.rotation_deg == pytest.approx(truth_b.rotation_deg, abs=tol_deg)
    assert (moved.tx, moved.ty) == pytest.approx((truth_b.tx, truth_b.ty), abs=tol_px)
    # The move matters: A's pixels are not B's.
    assert math.hypot(truth_a.tx - truth_b.tx, truth_a.ty - truth_b.ty) > 5 * tol_px or turn[1:] == (0.0, 0.0)

    still = _render(target, SHAPE_B)
    turned = cv2.warpPerspective(still, _homography(target, rotation), SHAPE_B[::-1], flags=cv2.INTER_LINEAR)
    steady = egocomp.compensate(turned, truth_a, depth_intrinsics=A, image_intrinsics=target)
    np.testing.assert_array_equal(steady, egocomp.compensate(turned, moved))
    unmoved = egocomp.compensate(turned, Motion(truth_a.rotation_deg, truth_a.tx, truth_a.ty, shape=SHAPE_B))
    psnr, before, own, wrong = (_psnr(x, still) for x in (steady, turned, egocomp.compensate(turned, truth_b), unmoved))
    # About as good as B's own true motion, and far better than doing nothing or than A's pixels.
    assert psnr > 33.0 and psnr > own - 1.0, (psnr, own)
    assert psnr > before + 12.0 and psnr > wrong + 6.0, (psnr, before, wrong)


# --- compensate and Stabilizer with two cameras --------------------------------------------------


def test_compensate_needs_both_intrinsics_or_neither():
    image = np.zeros(SHAPE_B, np.uint8)
    m = Motion(1.0, 2.0, 3.0, shape=SHAPE_A)
    with pytest.raises(ValueError, match="image_intrinsics is missing"):
        egocomp.compensate(image, m, depth_intrinsics=A)
    with pytest.raises(ValueError, match="depth_intrinsics is missing"):
        egocomp.compensate(image, m, image_intrinsics=B)
    with pytest.raises(TypeError, match="depth_intrinsics must be an egocomp.Intrinsics or None, got tuple"):
        egocomp.compensate(image, m, depth_intrinsics=(600.0, 600.0, 320.0, 240.0), image_intrinsics=B)
    with pytest.raises(TypeError, match="image_intrinsics must be an egocomp.Intrinsics or None, got ndarray"):
        egocomp.compensate(image, m, depth_intrinsics=A, image_intrinsics=B.matrix)
    with pytest.raises(ValueError, match=r"motion is for frames of shape \(480, 640\), image has \(240, 320\)"):
        egocomp.compensate(image, m)  # without intrinsics the shapes must agree, as before
    with pytest.raises(ValueError, match=r"shape is \(0, 0\)"):
        egocomp.compensate(image, Motion(1.0, 2.0, 3.0), depth_intrinsics=A, image_intrinsics=B)
    with pytest.raises(ValueError, match="motion must be finite"):
        egocomp.compensate(image, Motion(math.nan, 0.0, 0.0, shape=SHAPE_A), depth_intrinsics=A, image_intrinsics=B)


def test_stabilizer_needs_both_intrinsics_or_neither():
    with pytest.raises(ValueError, match="image_intrinsics is missing"):
        egocomp.Stabilizer(depth_intrinsics=A)
    with pytest.raises(ValueError, match="depth_intrinsics is missing"):
        egocomp.Stabilizer(image_intrinsics=B)
    with pytest.raises(TypeError, match="image_intrinsics must be an egocomp.Intrinsics or None, got dict"):
        egocomp.Stabilizer(depth_intrinsics=A, image_intrinsics={"fx": 250.0})
    stab = egocomp.Stabilizer(depth_intrinsics=A, image_intrinsics=B, mode="lock")
    assert (stab.depth_intrinsics, stab.image_intrinsics) == (A, B)
    assert (
        egocomp.Stabilizer(mode="lock").depth_intrinsics is None
        and egocomp.Stabilizer(mode="lock").image_intrinsics is None
    )
    with pytest.raises(ValueError, match=r"image must have a non-empty shape \(H, W\) or \(H, W, C\), got \(5,\)"):
        stab.process(np.ones((64, 64), np.uint8), np.zeros(5, np.uint8))


# The depth stream's steps (degrees, px in the depth camera) about the depth camera's principal point.
STEPS = [(1.0, 2.0, -1.5), (1.5, -1.0, 2.0), (-1.0, 3.0, 1.0), (2.0, 1.0, -2.0)]


def test_stabilizer_steadies_the_other_cameras_images(disparity):
    # The model by construction, with OpenCV alone: the rig rolls about the optical axis and pans
    # and tilts, so each camera's image turns about its own principal point by the same angle and
    # shifts by the depth camera's shift times the focal-length ratio.
    depth = disparity("art")
    camera = Intrinsics(420.0, 420.0, 236.0, 180.0)  # the depth camera, its principal point off the centre
    still = _render(B, SHAPE_B)
    stab = egocomp.Stabilizer(depth_intrinsics=camera, image_intrinsics=B, mode="lock")
    first = stab.process(depth, still)
    np.testing.assert_array_equal(first.image, still)  # the identity, exactly
    roll, shift = 0.0, np.zeros(2)
    for step in STEPS:
        roll += step[0]
        shift += step[1:]
        in_depth = cv2.getRotationMatrix2D((camera.cx, camera.cy), roll, 1.0)
        in_depth[:, 2] += shift
        in_image = cv2.getRotationMatrix2D((B.cx, B.cy), roll, 1.0)
        in_image[:, 2] += shift * B.fx / camera.fx
        frame = cv2.warpAffine(depth, in_depth, depth.shape[::-1], flags=cv2.INTER_NEAREST, borderValue=0)
        image = cv2.warpAffine(still, in_image, SHAPE_B[::-1], flags=cv2.INTER_LINEAR)
        out = stab.process(frame, image)
        assert out.ok and out.cumulative.shape == depth.shape, out.motion
        assert out.cumulative.rotation_deg == pytest.approx(roll, abs=0.5)
        np.testing.assert_array_equal(
            out.image, egocomp.compensate(image, out.cumulative, depth_intrinsics=camera, image_intrinsics=B)
        )
        assert _psnr(out.image, still) > max(32.0, _psnr(image, still) + 8.0), (step, _psnr(image, still))
    # A frame unlike the stream's is not estimated, and its image passes through.
    odd = stab.process(depth[:-3], image)
    assert odd.motion.failure is Failure.FRAME_MISMATCH
    np.testing.assert_array_equal(odd.image, image)
