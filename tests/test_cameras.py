"""Two cameras on one rig: the intrinsics that describe each, and the depth camera's motion moved to
a colour camera that is not registered to it (``Motion.to_camera``)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from egocomp import Failure, Intrinsics, Motion
from egocomp.lab.real import Camera

# The principal points are exact in float32, which cv2.getRotationMatrix2D takes its centre in.
A = Intrinsics(600.0, 600.0, 318.5, 247.25)
SHAPE_A = (480, 640)
B = Intrinsics(250.0, 250.0, 165.0, 112.5)
B_ANISOTROPIC = Intrinsics(250.0, 265.0, 165.0, 112.5)  # fy/fx differs from A's: the rigid fit
SHAPE_B = (240, 320)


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
