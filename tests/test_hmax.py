"""HMAX (egocomp.recognition): each layer against an oracle of plain loops, the orientation tuning of
S1, the shift tolerance C1 and C2 are built for, the localisation of the S2 maps, persistence and errors."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from egocomp.data import load_sample
from egocomp.lab.evaluation import load_scene
from egocomp.recognition import HMAX, SERRE_BANDS, gabor

SMALL = (176, 144)  # (W, H): the SR4000's frame, the paper's camera


def _small(image: np.ndarray) -> np.ndarray:
    return cv2.resize(image, SMALL, interpolation=cv2.INTER_AREA)


def _grating(theta_deg: float, *, size: int = 96, wavelength: float = 6.0) -> np.ndarray:
    """A sinusoidal grating whose luminance varies along θ (counter-clockwise on screen from x)."""
    y, x = np.mgrid[:size, :size].astype(np.float64)
    t = math.radians(theta_deg)
    u = x * math.cos(t) - y * math.sin(t)
    return np.round(127.5 + 127 * np.cos(2 * math.pi * u / wavelength)).astype(np.uint8)


def _shift(gray: np.ndarray, dx: int) -> np.ndarray:
    """The image moved right by dx pixels, its left edge repeated."""
    return np.concatenate([np.repeat(gray[:, :1], dx, axis=1), gray[:, :-dx]], axis=1)


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(a))


@pytest.fixture(scope="module")
def art() -> np.ndarray:
    return _small(load_sample()[1])


@pytest.fixture(scope="module")
def model(art) -> HMAX:
    return HMAX().fit_prototypes([art], n=40, seed=0)


# -- S1 ------------------------------------------------------------------------------------------


def test_gabor_is_zero_mean_unit_norm_and_follows_serre_eq1():
    f = gabor(7, sigma=2.8, wavelength=3.5, orientation_deg=0.0)
    assert f.shape == (7, 7) and f.dtype == np.float32
    assert abs(float(f.sum())) < 1e-6
    assert float(np.linalg.norm(f)) == pytest.approx(1.0, abs=1e-6)
    # At 0° the carrier runs along x only: the centre row is cos(2π x / λ) under the envelope.
    r = np.arange(7) - 3.0
    raw = np.exp(-(r[None, :] ** 2 + 0.09 * r[:, None] ** 2) / (2 * 2.8**2)) * np.cos(2 * np.pi * r[None, :] / 3.5)
    raw -= raw.mean()
    np.testing.assert_allclose(f, raw / np.linalg.norm(raw), atol=1e-6)


def test_s1_is_the_normalised_dot_product(art):
    """S1 at a few pixels against |<F, X>| / ‖X‖ computed from the patch itself."""
    model = HMAX(n_bands=2)
    gray = cv2.cvtColor(art, cv2.COLOR_BGR2GRAY).astype(np.float64) / 255
    s1 = model.s1(art)
    assert s1.shape == (4, 4, *gray.shape) and s1.dtype == np.float32
    for index, (band, scale) in enumerate([(0, 0), (0, 1), (1, 0), (1, 1)]):
        b = SERRE_BANDS[band]
        size = b.sizes[scale]
        for o, theta in enumerate((0.0, 45.0, 90.0, 135.0)):
            f = gabor(size, sigma=b.sigmas[scale], wavelength=b.wavelengths[scale], orientation_deg=theta)
            for y, x in [(40, 50), (72, 88), (100, 130)]:
                patch = gray[y - size // 2 : y + size // 2 + 1, x - size // 2 : x + size // 2 + 1]
                expected = abs(float((f * patch).sum())) / float(np.linalg.norm(patch))
                assert s1[index, o, y, x] == pytest.approx(expected, abs=1e-4)


@pytest.mark.parametrize("theta", [0, 45, 90, 135])
def test_each_orientation_responds_most_to_its_grating(theta):
    model = HMAX()
    s1 = model.s1(_grating(theta))
    energy = s1[:, :, 20:-20, 20:-20].mean(axis=(0, 2, 3))  # away from the reflected border
    assert int(np.argmax(energy)) == theta // 45
    others = np.delete(energy, theta // 45)
    assert energy[theta // 45] > 4 * others.max()
    c1 = model.c1(_grating(theta))
    assert all(int(np.argmax(level.mean(axis=(1, 2)))) == theta // 45 for level in c1)


# -- C1 ------------------------------------------------------------------------------------------


def test_c1_is_the_max_over_scales_and_grid(art):
    model = HMAX()
    s1 = model.s1(art)
    c1 = model.c1(art)
    height, width = art.shape[:2]
    for b, (band, level) in enumerate(zip(SERRE_BANDS[:4], c1)):
        assert level.shape == (4, height // band.step - 1, width // band.step - 1) and level.dtype == np.float32
        both = np.maximum(s1[2 * b], s1[2 * b + 1])
        for i, j in [(0, 0), (level.shape[1] - 1, level.shape[2] - 1), (5, 7)]:
            window = both[:, i * band.step : i * band.step + band.grid, j * band.step : j * band.step + band.grid]
            np.testing.assert_array_equal(level[:, i, j], window.max(axis=(1, 2)))


@pytest.mark.parametrize("dx", [1, 2])
def test_c1_tolerates_small_shifts_that_s1_does_not(art, dx):
    model = HMAX()
    gray = cv2.cvtColor(art, cv2.COLOR_BGR2GRAY)
    moved = _shift(gray, dx)
    s1_change = _relative(model.s1(gray)[..., 24:-24], model.s1(moved)[..., 24:-24])
    for level, moved_level in zip(model.c1(gray), model.c1(moved)):
        c1_change = _relative(level[..., 3:-3], moved_level[..., 3:-3])
        assert c1_change < 0.25
        assert c1_change < s1_change / 2.5


# -- S2 and C2 -----------------------------------------------------------------------------------


def test_c2_is_the_best_s2_response_by_plain_loops(art):
    """C2 against exp(-‖X - P‖² / (2 σ² (s/4)²)) minimised over every position of every band by loops."""
    model = HMAX(n_bands=2, sigma=1.5).fit_prototypes([art], n=6, sizes=(2, 5), seed=3)
    other = _small(load_sample()[1][::-1].copy())  # a different image: the scene upside down
    levels = model.c1(other)
    expected = []
    for p in model.prototypes:
        s = p.shape[1]
        best = min(
            float(((level[:, i : i + s, j : j + s] - p) ** 2).sum())
            for level in levels
            for i in range(level.shape[1] - s + 1)
            for j in range(level.shape[2] - s + 1)
        )
        expected.append(math.exp(-best / (2 * 1.5**2 * (s / 4) ** 2)))
    np.testing.assert_allclose(model.features(other), expected, rtol=1e-5)


@pytest.mark.slow
def test_c2_tolerates_large_shifts_more_than_a_change_of_scene(art, data_dir):
    training = [_small(load_scene(scene, data_dir=data_dir)[1]) for scene in ("cones", "teddy")]
    model = HMAX().fit_prototypes(training, n=100, seed=0)

    def framed(image: np.ndarray, dx: int, dy: int) -> np.ndarray:
        return cv2.copyMakeBorder(image, 24 + dy, 24 - dy, 24 + dx, 24 - dx, cv2.BORDER_CONSTANT, value=(128,) * 3)

    c2 = model.features(framed(art, 0, 0))
    for dx, dy in [(15, 0), (-10, 12)]:
        moved = model.features(framed(art, dx, dy))
        assert np.corrcoef(c2, moved)[0, 1] > 0.99
        assert np.abs(moved - c2).max() < 0.01
    # The scene most like Art in these features still moves them more than twice as far.
    dolls = model.features(framed(_small(load_scene("dolls", data_dir=data_dir)[1]), 0, 0))
    assert np.abs(dolls - c2).max() > 0.015


def test_s2_maps_peak_where_each_prototype_was_sampled(model, art):
    maps = model.s2_maps(art)
    assert maps.shape == (40, *art.shape[:2]) and maps.dtype == np.float32
    features = model.features(art)
    assert np.all(maps.max(axis=(1, 2)) <= features + 1e-6)
    # A prototype matches itself exactly (S2 = 1) at its origin, which may lie between pixels.
    np.testing.assert_allclose(features, 1.0, atol=1e-5)
    peaks = np.array([np.unravel_index(np.argmax(m), m.shape)[::-1] for m in maps], dtype=np.float64)
    distance = np.linalg.norm(peaks - model.prototype_origins, axis=1)
    assert np.mean(distance <= 1.0) >= 0.9
    origins = model.prototype_origins
    assert np.all((origins >= 0) & (origins <= np.array(art.shape[1::-1]) - 1))


def test_prototype_bookkeeping(model, art):
    sizes = model.prototype_sizes
    np.testing.assert_array_equal(sizes, np.tile([4, 8, 12, 16], 10))
    assert [p.shape for p in model.prototypes] == [(4, s, s) for s in sizes]
    steps = np.array([SERRE_BANDS[b].step for b in model.prototype_bands])
    np.testing.assert_array_equal(model.prototype_extent, (sizes - 1) * steps + 2 * steps)
    np.testing.assert_array_equal(model.prototype_sources, 0)
    # Each origin is the centre of the image pixels its C1 patch pools: rows i step to
    # (i + s - 1) step + grid - 1 for the patch at C1 row i, and likewise for columns.
    levels = model.c1(art)
    for p, band, origin in zip(model.prototypes, model.prototype_bands, model.prototype_origins):
        s, b = p.shape[1], SERRE_BANDS[band]
        level = levels[band]
        windows = np.lib.stride_tricks.sliding_window_view(level, (4, s, s))[0]
        i, j = np.argwhere((windows == p).all(axis=(2, 3, 4)))[0]
        half = ((s - 1) * b.step + b.grid - 1) / 2
        np.testing.assert_array_equal(origin, [j * b.step + half, i * b.step + half])
    again = HMAX().fit_prototypes([art], n=40, seed=0)  # the seed alone decides the sample
    np.testing.assert_array_equal(again.features(art), model.features(art))


def test_round_trip_through_npz_without_pickle(model, art, tmp_path):
    path = tmp_path / "hmax.npz"
    np.savez(path, **model.to_arrays())
    with np.load(path, allow_pickle=False) as saved:
        loaded = HMAX.from_arrays(saved)
    np.testing.assert_array_equal(loaded.features(art), model.features(art))
    np.testing.assert_array_equal(loaded.prototype_origins, model.prototype_origins)
    np.testing.assert_array_equal(loaded.prototype_extent, model.prototype_extent)


# -- errors --------------------------------------------------------------------------------------


def test_features_before_fitting_is_an_error(art):
    with pytest.raises(ValueError, match="fit_prototypes"):
        HMAX().features(art)
    with pytest.raises(ValueError, match="fit_prototypes"):
        HMAX().s2_maps(art)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"n": 0}, ValueError, "n must be >= 1"),
        ({"n": 2.0}, TypeError, "n must be an int"),
        ({"n": 4, "sizes": ()}, ValueError, "sizes must hold"),
        ({"n": 4, "sizes": (4, 0)}, ValueError, "each of sizes"),
        ({"n": 4, "sizes": 4}, TypeError, "sizes must be a sequence"),
        ({"n": 4, "sizes": (40,)}, ValueError, r"images\[0\] must be at least 164"),
        ({"n": 4, "seed": -1}, ValueError, "seed must be >= 0"),
    ],
)
def test_fit_prototypes_rejects_bad_arguments(art, kwargs, error, match):
    with pytest.raises(error, match=match):
        HMAX().fit_prototypes([art], **kwargs)


@pytest.mark.parametrize(
    ("images", "error", "match"),
    [
        (np.zeros((2, 64, 64), np.uint8), TypeError, "images must be a sequence"),
        ([], ValueError, "at least one image"),
        ([np.zeros((90, 90), np.float32)], TypeError, r"images\[0\] must be uint8, got float32"),
        ([np.zeros((90, 90, 5), np.uint8)], ValueError, r"images\[0\] must be gray \(H, W\) or BGR"),
        ([np.zeros((30, 90), np.uint8)], ValueError, r"images\[0\] must be at least 68 × 68"),
    ],
)
def test_fit_prototypes_rejects_bad_images(images, error, match):
    with pytest.raises(error, match=match):
        HMAX().fit_prototypes(images, n=4)


def test_features_reject_bad_images(model):
    with pytest.raises(TypeError, match="image must be a numpy.ndarray, got list"):
        model.features([[0]])
    with pytest.raises(TypeError, match="image must be uint8, got int64"):
        model.features(np.zeros((100, 100), np.int64))
    with pytest.raises(ValueError, match=r"image must be at least 68 × 68 pixels .* got shape \(60, 200\)"):
        model.s2_maps(np.zeros((60, 200), np.uint8))


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"n_bands": 0}, ValueError, "n_bands must be >= 1 and <= 8"),
        ({"n_bands": 9}, ValueError, "n_bands must be >= 1 and <= 8"),
        ({"sigma": 0.0}, ValueError, "sigma must be finite and > 0"),
        ({"sigma": "1"}, TypeError, "sigma must be a float"),
    ],
)
def test_constructor_rejects_bad_arguments(kwargs, error, match):
    with pytest.raises(error, match=match):
        HMAX(**kwargs)


def test_from_arrays_rejects_inconsistent_arrays(model):
    arrays = model.to_arrays()
    del arrays["prototype_values"]
    with pytest.raises(ValueError, match="arrays lacks prototype_values"):
        HMAX.from_arrays(arrays)
    arrays = model.to_arrays()
    arrays["prototype_values"] = arrays["prototype_values"][:-1]
    with pytest.raises(ValueError, match="prototype_values must hold"):
        HMAX.from_arrays(arrays)


@pytest.mark.parametrize(
    "side,sizes",
    [(68, (4, 8, 12, 16)), (200, (4, 8, 12, 16)), (67, (4, 8, 12, 15)), (30, (2, 3, 5, 6)), (16, (1, 2, 3))],
)
def test_scaled_sizes_fit_the_finest_c1_grid(side, sizes):
    model = HMAX()
    assert model.scaled_sizes((side, side + 7)) == sizes
    # Every scaled prototype fits the finest band of such an image.
    image = np.random.default_rng(0).integers(0, 256, (side, side + 7), dtype=np.uint8)
    model.fit_prototypes([image], n=len(sizes), sizes=sizes, seed=0)
    assert model.features(image).shape == (len(sizes),)


def test_scaled_sizes_refuse_an_image_under_16_pixels():
    with pytest.raises(ValueError, match=r"at least 16 × 16 pixels, got shape \(15, 40\)"):
        HMAX().scaled_sizes((15, 40))
