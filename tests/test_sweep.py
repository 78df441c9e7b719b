"""Stage 2, the fuzziness sweep: ``egocomp.fuzziness_curve`` (eqs. (6)–(9)) and
``egocomp.local_maxima``, by hand and against the NumPy reference on the real scenes."""

from __future__ import annotations

import math

import egocomp
import numpy as np
import pytest
from egocomp import reference
from helpers import load_disparity, load_tum_depth

SCENES = (
    "art",
    "barn1",
    "bull",
    "cones",
    "dolls",
    "map",
    "poster",
    "reindeer",
    "sawtooth",
    "teddy",
    "tsukuba",
    "venus",
    "wood2",
)
NAN = math.nan


def _curve_equal(got, expected, rel=1e-12):
    got = np.asarray(got)
    expected = np.asarray(expected, np.float64)
    assert got.dtype == np.float64 and got.shape == expected.shape
    np.testing.assert_array_equal(np.isnan(got), np.isnan(expected))
    finite = ~np.isnan(expected)
    np.testing.assert_allclose(got[finite], expected[finite], rtol=rel, atol=0)


# --- by hand -----------------------------------------------------------------------------------


def test_type1_by_hand_small_histogram():
    # h = [0, 2, 1, 0, 1]: occupied bins 1, 2, 4, so g_min = 1, g_max = 4, MN = 4, and the sweep
    # runs over T = 2, 3 (g_min < T < g_max); every other T is NaN.
    # Eq. (9) gives μ = 0 at g <= g_min and g >= g_max, L(g) = (g − 1)/(T − 1) on (g_min, T],
    # R(g) = (4 − g)/(4 − T) on (T, g_max).
    #   T = 2: μ(2) = L = 1, μ(3) = R = 1/2.  Eq. (7): min(μ, 1 − μ) = 0 at g = 2, 1/2 at g = 3
    #          (h(3) = 0), so γ = 2/4 · (1·0 + 0·1/2) = 0.
    #   T = 3: μ(2) = L = 1/2, μ(3) = 1. min = 1/2 at g = 2 (h = 1): γ = 2/4 · 1/2 = 1/4.
    curve = egocomp.fuzziness_curve(np.array([0, 2, 1, 0, 1]), fuzziness="type1")
    _curve_equal(curve, [NAN, NAN, 0.0, 0.25, NAN])


def test_type2_by_hand_small_histogram():
    # Same histogram, eq. (8) with eq. (6), α = 2: m(μ) = μ^(1/2) − μ^2.
    #   T = 2: μ(2) = 1 → m = 1 − 1 = 0; h(3) = 0, so the ultrafuzziness is 0.
    #   T = 3: μ(2) = 1/2 → m = √(1/2) − 1/4, times h(2) = 1 and 2/MN = 1/2.
    curve = egocomp.fuzziness_curve(np.array([0, 2, 1, 0, 1]), fuzziness="type2", alpha=2.0)
    _curve_equal(curve, [NAN, NAN, 0.0, 0.5 * (math.sqrt(0.5) - 0.25), NAN])
    # α = 3: m(μ) = μ^(1/3) − μ^3
    curve = egocomp.fuzziness_curve(np.array([0, 2, 1, 0, 1]), fuzziness="type2", alpha=3.0)
    _curve_equal(curve, [NAN, NAN, 0.0, 0.5 * (0.5 ** (1 / 3) - 0.125), NAN])


def test_flat_histogram_by_hand():
    # h = [1, 1, 1, 1, 1]: g_min = 0, g_max = 4, MN = 5, T = 1, 2, 3.
    #   T = 1: μ(1) = L = 1, μ(2) = R = 2/3, μ(3) = R = 1/3.
    #   T = 2: μ(1) = 1/2, μ(2) = 1, μ(3) = 1/2.
    #   T = 3: mirror of T = 1.
    # Type 1, eq. (7): T = 1: 0 + 1/3 + 1/3 → 2/5 · 2/3 = 4/15; T = 2: 1/2 + 0 + 1/2 → 2/5.
    h = np.ones(5, np.int64)
    _curve_equal(egocomp.fuzziness_curve(h, fuzziness="type1"), [NAN, 4 / 15, 2 / 5, 4 / 15, NAN])

    # Type 2, α = 2: m(μ) = √μ − μ².
    def m(mu):
        return math.sqrt(mu) - mu * mu

    t1 = 2 / 5 * (m(1.0) + m(2 / 3) + m(1 / 3))
    t2 = 2 / 5 * (m(0.5) + m(1.0) + m(0.5))
    _curve_equal(egocomp.fuzziness_curve(h, fuzziness="type2", alpha=2.0), [NAN, t1, t2, t1, NAN])
    # The peak is the middle, and it is the only threshold.
    np.testing.assert_array_equal(egocomp.local_maxima(egocomp.fuzziness_curve(h)), [2])


def test_shape_exponents_by_hand():
    # h = [1, 1, 1, 1, 1] with eq. (9)'s α = shape_left = 2 (β = shape_right = 1):
    #   T = 1: L(1) = ((1 − 0)/1)² = 1; R(2) = 2/3, R(3) = 1/3 → type 1: 0 + 1/3 + 1/3 → 4/15.
    #   T = 2: L(1) = (1/2)² = 1/4, L(2) = 1, R(3) = 1/2 → 1/4 + 0 + 1/2 = 3/4 → 2/5 · 3/4 = 3/10.
    #   T = 3: L(1) = (1/3)² = 1/9, L(2) = (2/3)² = 4/9, L(3) = 1 → 1/9 + 4/9 + 0 → 2/5 · 5/9 = 2/9.
    h = np.ones(5, np.int64)
    _curve_equal(egocomp.fuzziness_curve(h, fuzziness="type1", shape_left=2.0), [NAN, 4 / 15, 3 / 10, 2 / 9, NAN])
    # and β = shape_right = 2 mirrors it
    _curve_equal(egocomp.fuzziness_curve(h, fuzziness="type1", shape_right=2.0), [NAN, 2 / 9, 3 / 10, 4 / 15, NAN])


def test_counts_outside_the_lr_support_do_not_count_but_normalise():
    # The end bins g_min and g_max get membership 0, but their pixels are in MN.
    # h = [5, 0, 1, 0, 5]: MN = 11, T = 1, 2, 3. Only g = 2 contributes.
    #   T = 1: μ(2) = R = (4 − 2)/(4 − 1) = 2/3 → type 1: 1/3 → 2/11 · 1/3.
    #   T = 2: μ(2) = 1 → 0.  T = 3: μ(2) = L = 2/3 → 2/11 · 1/3.
    curve = egocomp.fuzziness_curve(np.array([5, 0, 1, 0, 5]), fuzziness="type1")
    _curve_equal(curve, [NAN, 2 / 33, 0.0, 2 / 33, NAN])


def test_nan_outside_the_occupied_range():
    h = np.zeros(256, np.int64)
    h[[40, 41, 90, 200]] = (7, 3, 12, 1)
    for kind in ("type1", "type2"):
        curve = egocomp.fuzziness_curve(h, fuzziness=kind)
        assert curve.shape == (256,)
        assert np.all(np.isnan(curve[:41])) and np.all(np.isnan(curve[200:]))
        assert np.all(np.isfinite(curve[41:200]))
        assert np.all(curve[41:200] >= 0)


@pytest.mark.parametrize("hist", ([], [0, 0, 0], [0, 9, 0], [3, 4], [0, 1, 1, 0]))
def test_too_narrow_histograms_are_all_nan(hist):
    curve = egocomp.fuzziness_curve(np.array(hist, np.int64))
    assert curve.shape == (len(hist),)
    assert np.all(np.isnan(curve))
    assert egocomp.local_maxima(curve).size == 0


def test_invariant_to_scaling_the_histogram(data_dir):
    h = reference.histogram(
        *reference.prepare(load_disparity(data_dir, "tsukuba"), None, egocomp.EstimatorConfig(), None)
    )
    for kind in ("type1", "type2"):
        base = egocomp.fuzziness_curve(h, fuzziness=kind)
        for k in (2, 7, 1000):
            _curve_equal(egocomp.fuzziness_curve(h * k, fuzziness=kind), base, rel=1e-12)


def test_accepts_integer_and_whole_float_counts():
    h = np.array([0, 3, 1, 4, 0, 2, 5], np.int64)
    expected = reference.fuzziness_curve(h, "type2", 2.0)
    for dtype in (np.uint8, np.int16, np.uint32, np.int64, np.uint64, np.float32, np.float64):
        _curve_equal(egocomp.fuzziness_curve(h.astype(dtype)), expected)
    _curve_equal(egocomp.fuzziness_curve(list(h)), expected)


# --- parity with the reference on the real scenes ----------------------------------------------

PARAMS = [
    ("type1", 2.0, 1.0, 1.0),
    ("type2", 2.0, 1.0, 1.0),
    ("type2", 1.5, 1.0, 1.0),
    ("type2", 3.0, 2.0, 0.5),
    ("type2", 1.01, 0.5, 3.0),
    ("type1", 2.0, 3.0, 0.7),
]


@pytest.fixture(scope="module")
def scene_histograms(data_dir):
    cfg = egocomp.EstimatorConfig()
    hists = {s: reference.histogram(*reference.prepare(load_disparity(data_dir, s), None, cfg, None)) for s in SCENES}
    tum = load_tum_depth(data_dir)
    valid = reference.valid_mask(tum)
    levels, valid = reference.prepare(tum, None, cfg, reference.nearness_range(tum, valid, "auto"))
    hists["tum"] = reference.histogram(levels, valid)
    return hists


@pytest.mark.slow
@pytest.mark.parametrize("kind,alpha,shape_left,shape_right", PARAMS)
def test_curve_equals_reference_on_scenes(scene_histograms, kind, alpha, shape_left, shape_right):
    for scene, h in scene_histograms.items():
        got = egocomp.fuzziness_curve(h, fuzziness=kind, alpha=alpha, shape_left=shape_left, shape_right=shape_right)
        expected = reference.fuzziness_curve(h, kind, alpha, shape_left, shape_right)
        assert np.isfinite(expected).sum() > 50, scene
        _curve_equal(got, expected, rel=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("kind,alpha,shape_left,shape_right", PARAMS)
def test_thresholds_equal_reference_on_scenes(scene_histograms, kind, alpha, shape_left, shape_right):
    n_max = 0
    for scene, h in scene_histograms.items():
        curve = reference.fuzziness_curve(h, kind, alpha, shape_left, shape_right)
        for prominence, separation in ((0.0, 1), (0.01, 1), (0.05, 10), (0.0, 25)):
            got = egocomp.local_maxima(curve, min_prominence=prominence, min_separation=separation)
            expected = reference.local_maxima(curve, prominence, separation)
            assert got.dtype == np.int64
            np.testing.assert_array_equal(got, expected, err_msg=f"{scene} {prominence} {separation}")
            n_max = max(n_max, len(expected))
    assert n_max >= 3  # the scenes do have several thresholds


# --- local maxima ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "curve,expected",
    [
        ([NAN, 1, 3, 2, NAN], [2]),
        ([0, 1, 2, 3], []),  # monotonic: the last position is never a maximum
        ([3, 2, 1, 2, 3], []),  # endpoints never
        ([NAN, NAN, 5, 1, 2, 1, 7, NAN], [4]),  # the first and last finite positions are ends too
        ([0, 1, 5, 5, 5, 1, 0], [3]),  # plateau of odd length: its middle
        ([0, 1, 5, 5, 5, 5, 1, 0], [3]),  # even length: the lower middle
        ([0, 1, 5, 5], []),  # a plateau that never falls is not a maximum
        ([0, 2, 2, 3, 0], [3]),  # a shoulder is not a maximum
        ([0, 1, 5 + 1e-14, 5, 5, 1, 0], [3]),  # values within 1e-12·max are equal: one plateau
        ([0, 1, 5 + 1e-8, 5, 5, 1, 0], [2]),  # ... but 1e-9·max above it is a peak of its own
        ([0, 5, 0, 4, 0, 3, 0], [1, 3, 5]),
        ([1, 1, 1, 1], []),
        ([NAN, NAN], []),
    ],
)
def test_local_maxima_cases(curve, expected):
    c = np.array(curve, np.float64)
    got = egocomp.local_maxima(c)
    assert got.dtype == np.int64
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(reference.local_maxima(c), expected)


def test_local_maxima_prominence():
    # Peaks at 1 (height 10) and 3 (9.5). The peak at 3 rises 0.5 above the saddle at 2 before
    # the higher peak: prominence 0.5 = 5 % of the maximum. The one at 1 has prominence 10.
    c = np.array([0.0, 10.0, 9.0, 9.5, 0.0])
    np.testing.assert_array_equal(egocomp.local_maxima(c), [1, 3])
    np.testing.assert_array_equal(egocomp.local_maxima(c, min_prominence=0.04), [1, 3])
    np.testing.assert_array_equal(egocomp.local_maxima(c, min_prominence=0.06), [1])
    np.testing.assert_array_equal(egocomp.local_maxima(c, min_prominence=0.99), [1])


def test_local_maxima_separation():
    c = np.array([0.0, 5.0, 0.0, 4.0, 0.0, 3.0, 0.0])
    np.testing.assert_array_equal(egocomp.local_maxima(c, min_separation=2), [1, 3, 5])
    # highest first: 1 is kept, 3 is too close to it, 5 is far enough
    np.testing.assert_array_equal(egocomp.local_maxima(c, min_separation=3), [1, 5])
    np.testing.assert_array_equal(egocomp.local_maxima(c, min_separation=5), [1])
    # on equal heights the lower position wins
    np.testing.assert_array_equal(egocomp.local_maxima(np.array([0.0, 5, 0, 5, 0]), min_separation=3), [1])


@pytest.mark.slow
def test_local_maxima_equals_reference_on_random_curves():
    rng = np.random.default_rng(2024)
    for k in range(300):
        n = int(rng.integers(3, 60))
        c = rng.integers(0, 6, size=n).astype(np.float64)  # few levels: many plateaus
        lo, hi = sorted(rng.integers(0, n, size=2))
        c[:lo] = NAN
        c[hi + 1 :] = NAN
        prominence = float(rng.choice([0.0, 0.1, 0.3]))
        separation = int(rng.choice([1, 2, 5]))
        np.testing.assert_array_equal(
            egocomp.local_maxima(c, min_prominence=prominence, min_separation=separation),
            reference.local_maxima(c, prominence, separation),
            err_msg=f"case {k}: {c}",
        )


# --- bad arguments -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs,error,name",
    [
        (dict(alpha=1.0), ValueError, "alpha"),
        (dict(alpha=0.5), ValueError, "alpha"),
        (dict(alpha=math.inf), ValueError, "alpha"),
        (dict(alpha="2"), TypeError, "alpha"),
        (dict(fuzziness="type3"), ValueError, "fuzziness"),
        (dict(shape_left=0.0), ValueError, "shape_left"),
        (dict(shape_right=-1.0), ValueError, "shape_right"),
    ],
)
def test_fuzziness_curve_bad_parameters(kwargs, error, name):
    with pytest.raises(error, match=name):
        egocomp.fuzziness_curve(np.array([1, 2, 3, 4]), **kwargs)


@pytest.mark.parametrize(
    "hist",
    [
        np.array([1, -1, 2]),
        np.array([1.5, 2.0, 3.0]),
        np.array([1.0, NAN, 2.0]),
        np.ones((3, 3), np.int64),
    ],
)
def test_fuzziness_curve_bad_histograms(hist):
    with pytest.raises(ValueError, match="hist"):
        egocomp.fuzziness_curve(hist)


def test_fuzziness_curve_refuses_a_histogram_of_the_wrong_type():
    with pytest.raises(TypeError, match="hist must hold real counts, got dtype <U1"):
        egocomp.fuzziness_curve(np.array(["a", "b"]))


@pytest.mark.parametrize(
    "kwargs,error,name",
    [
        (dict(curve=np.ones((3, 3))), ValueError, "curve"),
        (dict(curve=np.ones(5), min_prominence=1.0), ValueError, "min_prominence"),
        (dict(curve=np.ones(5), min_prominence=-0.1), ValueError, "min_prominence"),
        (dict(curve=np.ones(5), min_separation=0), ValueError, "min_separation"),
        (dict(curve=np.ones(5), min_separation=1.5), TypeError, "min_separation"),
    ],
)
def test_local_maxima_bad_arguments(kwargs, error, name):
    with pytest.raises(error, match=name):
        egocomp.local_maxima(**kwargs)
