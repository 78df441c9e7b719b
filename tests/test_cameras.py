"""Two cameras on one rig: the intrinsics that describe each."""

from __future__ import annotations

import math

import numpy as np
import pytest
from egocomp import Intrinsics
from egocomp.lab.real import Camera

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
