"""The one gray conversion (egocomp._arrays.gray) against a plain weighted sum, and its users."""

from __future__ import annotations

import numpy as np
import pytest
from egocomp import _arrays
from egocomp.data import load_sample
from egocomp.recognition import HMAX


def weighted(bgr: np.ndarray) -> np.ndarray:
    """ITU-R BT.601 luma, the weights OpenCV's BGR2GRAY uses, rounded."""
    b, g, r = (bgr[..., k].astype(np.float64) for k in range(3))
    return np.round(0.299 * r + 0.587 * g + 0.114 * b)


def test_gray_is_the_weighted_sum_of_bgr_and_bgra_alike():
    image = load_sample()[1]
    got = _arrays.gray(image, "image")
    assert got.dtype == np.uint8 and got.shape == image.shape[:2]
    assert np.max(np.abs(got - weighted(image))) <= 1
    alpha = np.dstack([image, np.full(image.shape[:2], 7, np.uint8)])
    np.testing.assert_array_equal(_arrays.gray(alpha, "image"), got)
    np.testing.assert_array_equal(_arrays.gray(got, "image"), got)
    np.testing.assert_array_equal(_arrays.gray(got[:, :, None], "image"), got)
    # Any memory layout: a view of every other column.
    np.testing.assert_array_equal(_arrays.gray(image[:, ::2], "image"), got[:, ::2])


@pytest.mark.parametrize(
    ("value", "error", "match"),
    [
        ([[1, 2]], TypeError, "frame must be a numpy.ndarray, got list"),
        (np.zeros((4, 4), np.float32), TypeError, "frame must be uint8, got float32"),
        (np.zeros((4, 4, 5), np.uint8), ValueError, r"frame must be gray .* got shape \(4, 4, 5\)"),
        (np.zeros((0, 4), np.uint8), ValueError, r"frame must not be empty, got shape \(0, 4\)"),
    ],
)
def test_gray_names_what_it_refuses(value, error, match):
    with pytest.raises(error, match=match):
        _arrays.gray(value, "frame")


def test_hmax_reads_colour_through_the_one_conversion():
    image = load_sample()[1][:90, :90]
    model = HMAX(n_bands=1)
    gray = _arrays.gray(image, "image")
    np.testing.assert_array_equal(model.s1(image), model.s1(gray))
    np.testing.assert_array_equal(model.s1(np.dstack([image, image[..., :1]])), model.s1(gray))
