"""The Motion convention of CONVENTIONS.md, pinned against OpenCV: the matrix, inverse and
composition; ``compensate`` against ``cv2.warpAffine``; and the sign of real estimates."""

from __future__ import annotations

import math

import cv2
import egocomp
import numpy as np
import pytest
from egocomp import Motion
from helpers import load_image, motion_matrix, warp_depth
from scipy import ndimage

MOTIONS = [
    (0.0, 0.0, 0.0),
    (5.0, 3.3, -2.7),
    (-12.0, 10.25, 4.5),
    (0.0, 0.5, 0.25),
    (30.0, 0.0, 0.0),
    (179.0, -7.0, 2.0),
    (-90.0, 1.0, -1.0),
    (361.5, 0.0, 0.0),
]
SHAPES = [(370, 463), (144, 176), (5, 4), (1, 1), (64, 64)]


def as3x3(m):
    return np.vstack([m, [0.0, 0.0, 1.0]])


# --- the matrix --------------------------------------------------------------------------------


@pytest.mark.parametrize("shape", SHAPES, ids=str)
@pytest.mark.parametrize("rot,tx,ty", MOTIONS)
def test_matrix_is_opencv_rotation_about_the_centre_plus_translation(rot, tx, ty, shape):
    h, w = shape
    expected = cv2.getRotationMatrix2D(((w - 1) / 2.0, (h - 1) / 2.0), rot, 1.0)
    expected[:, 2] += (tx, ty)
    m = Motion(rotation_deg=rot, tx=tx, ty=ty, shape=shape).matrix
    assert isinstance(m, np.ndarray) and m.dtype == np.float64 and m.shape == (2, 3)
    np.testing.assert_allclose(m, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m, motion_matrix(shape, rot, tx, ty), rtol=0, atol=1e-12)


def test_identity():
    m = Motion.identity((30, 40))
    assert (m.rotation_deg, m.tx, m.ty, m.ok, m.shape) == (0.0, 0.0, 0.0, True, (30, 40))
    np.testing.assert_array_equal(m.matrix, [[1, 0, 0], [0, 1, 0]])
    assert Motion.identity().shape == (0, 0)


def test_matrix_maps_previous_to_current_under_warp_affine():
    # A blob at p in prev appears at matrix · p in cv2.warpAffine(prev, matrix, (W, H)).
    h, w = 121, 160
    y, x = np.mgrid[0:h, 0:w]
    p = (97.0, 41.0)
    prev = np.exp(-((x - p[0]) ** 2 + (y - p[1]) ** 2) / (2 * 3.0**2))
    m = Motion(rotation_deg=20.0, tx=-6.0, ty=9.5, shape=(h, w))
    curr = cv2.warpAffine(prev, m.matrix, (w, h), flags=cv2.INTER_LINEAR)
    centroid = ((curr * x).sum() / curr.sum(), (curr * y).sum() / curr.sum())
    expected = m.matrix @ [p[0], p[1], 1.0]
    np.testing.assert_allclose(centroid, expected, atol=0.05)
    # positive rotation is counter-clockwise on screen: a point right of the centre moves up
    r = Motion(rotation_deg=10.0, shape=(h, w)).matrix @ [(w - 1) / 2 + 50, (h - 1) / 2, 1.0]
    assert r[1] < (h - 1) / 2


def test_paper_translation_is_the_inverse_rotation_of_t():
    # eq. (15): T = R_θ(C_{i+1} − C0) − (C_i − C0), with R_θ = [[cos, −sin], [sin, cos]], is the
    # same for every point and equals R(θ)⁻¹ · (tx, ty), R(θ) the rotation part of the matrix.
    h, w = 200, 300
    m = Motion(rotation_deg=17.0, tx=4.0, ty=-9.0, shape=(h, w))
    c0 = np.array([(w - 1) / 2, (h - 1) / 2])
    th = math.radians(17.0)
    r_paper = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    expected = np.linalg.solve(m.matrix[:, :2], [4.0, -9.0])
    for p in ([0.0, 0.0], [250.0, 30.0], [12.5, 190.0]):
        q = m.matrix @ [p[0], p[1], 1.0]
        t = r_paper @ (q - c0) - (np.array(p) - c0)
        np.testing.assert_allclose(t, expected, atol=1e-10)


# --- inverse and composition -------------------------------------------------------------------


@pytest.mark.parametrize("rot,tx,ty", MOTIONS)
def test_inverse_matrix_is_the_matrix_inverse(rot, tx, ty):
    m = Motion(rot, tx, ty, shape=(240, 320))
    inv = m.inverse()
    assert isinstance(inv, Motion) and inv.shape == m.shape
    np.testing.assert_allclose(as3x3(inv.matrix), np.linalg.inv(as3x3(m.matrix)), atol=1e-12)
    for ident in (m.compose(inv), inv.compose(m)):
        np.testing.assert_allclose(ident.matrix, [[1, 0, 0], [0, 1, 0]], atol=1e-12)
        assert math.remainder(ident.rotation_deg, 360.0) == pytest.approx(0.0, abs=1e-12)
        assert (ident.tx, ident.ty) == pytest.approx((0.0, 0.0), abs=1e-12)


def test_inverse_keeps_status():
    m = Motion(3.0, 1.0, 2.0, failure=egocomp.Failure.NO_FIT, confidence=0.25, reason="why", shape=(10, 20))
    inv = m.inverse()
    assert (inv.ok, inv.failure, inv.confidence, inv.reason) == (False, egocomp.Failure.NO_FIT, 0.25, "why")


def test_compose_is_the_matrix_product():
    shape = (181, 242)
    motions = [Motion(r, tx, ty, shape=shape) for r, tx, ty in MOTIONS]
    for a in motions:
        for b in motions:
            ab = a.compose(b)
            # a first, then b: B ∘ A
            np.testing.assert_allclose(as3x3(ab.matrix), as3x3(b.matrix) @ as3x3(a.matrix), atol=1e-9)
            assert ab.shape == shape


def test_compose_is_associative():
    shape = (100, 150)
    a, b, c = (Motion(r, tx, ty, shape=shape) for r, tx, ty in MOTIONS[1:4])
    np.testing.assert_allclose(a.compose(b).compose(c).matrix, a.compose(b.compose(c)).matrix, atol=1e-12)


def test_compose_status_and_shapes():
    a = Motion(1.0, 2.0, 3.0, confidence=0.9, shape=(10, 20))
    b = Motion(2.0, 0.0, 1.0, failure=egocomp.Failure.NO_FIT, confidence=0.4, shape=(10, 20))
    ab = a.compose(b)
    assert (ab.ok, ab.failure, ab.confidence, ab.reason) == (
        False,
        egocomp.Failure.NO_FIT,
        0.4,
        egocomp.Failure.NO_FIT.text,
    )
    assert a.compose(a).ok
    # an unshaped motion takes the other's shape
    assert Motion(1.0).compose(a).shape == (10, 20)
    assert a.compose(Motion(1.0)).shape == (10, 20)
    with pytest.raises(ValueError):
        a.compose(Motion(1.0, shape=(20, 10)))


# --- compensate against OpenCV -----------------------------------------------------------------

CV_BORDERS = {"constant": cv2.BORDER_CONSTANT, "replicate": cv2.BORDER_REPLICATE, "reflect": cv2.BORDER_REFLECT}


@pytest.fixture(scope="module")
def art_image(data_dir):
    return load_image(data_dir, "art")


def _images(art_image):
    gray = cv2.cvtColor(art_image, cv2.COLOR_BGR2GRAY)
    return {
        "uint8": (gray, 1.0, 37),
        "uint8x3": (art_image, 1.0, 37),
        "uint16": (gray.astype(np.uint16) * 257, 257.0, 37 * 257),  # 1 gray level = 257 units
        "float32": (gray.astype(np.float32), 1.0, 37.5),
    }


@pytest.mark.parametrize("border", ("constant", "replicate", "reflect"))
@pytest.mark.parametrize("kind", ("uint8", "uint8x3", "uint16", "float32"))
def test_compensate_matches_opencv_warp_of_the_inverse(art_image, kind, border):
    image, gray_level, fill = _images(art_image)[kind]
    h, w = image.shape[:2]
    for rot, tx, ty in MOTIONS[1:6]:
        m = Motion(rot, tx, ty, shape=(h, w))
        kwargs = {"border": border}
        cv_kwargs = {"borderMode": CV_BORDERS[border]}
        if border == "constant":
            kwargs["fill"] = fill
            cv_kwargs["borderValue"] = (fill,) * 4
        ours = egocomp.compensate(image, m, **kwargs)
        theirs = cv2.warpAffine(image, m.inverse().matrix, (w, h), flags=cv2.INTER_LINEAR, **cv_kwargs)
        assert ours.shape == image.shape and ours.dtype == image.dtype
        diff = np.abs(ours.astype(np.float64) - theirs.astype(np.float64))[2:-2, 2:-2]
        assert diff.max() <= gray_level, (kind, border, rot, tx, ty, diff.max())
        # and it is a real warp, not a copy
        if (rot, tx, ty) != (0.0, 0.0, 0.0):
            assert np.abs(ours.astype(np.float64) - image.astype(np.float64)).mean() > gray_level


def test_compensate_constant_fill_outside(art_image):
    gray = cv2.cvtColor(art_image, cv2.COLOR_BGR2GRAY)
    h, w = gray.shape
    out = egocomp.compensate(gray, Motion(0.0, 50.0, 0.0, shape=(h, w)), fill=123)
    # undoing a shift of +50 in x reads 50 px to the right: the last 50 columns are outside
    assert (out[:, -49:] == 123).all()
    np.testing.assert_array_equal(out[:, :-50], gray[:, 50:])


@pytest.mark.slow
def test_compensate_float64_is_exact_bilinear(art_image):
    # float64 is not fixed-point in OpenCV's sense; compare with scipy's exact bilinear sampling
    # of the input at matrix · p (output pixel p takes the input at motion.matrix · p).
    gray = cv2.cvtColor(art_image, cv2.COLOR_BGR2GRAY).astype(np.float64)
    h, w = gray.shape
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    for rot, tx, ty in MOTIONS[1:6]:
        m = Motion(rot, tx, ty, shape=(h, w))
        a = m.matrix
        sx = a[0, 0] * x + a[0, 1] * y + a[0, 2]
        sy = a[1, 0] * x + a[1, 1] * y + a[1, 2]
        for border, mode, fill in (
            ("constant", "grid-constant", 12.5),
            ("replicate", "nearest", 0.0),
            ("reflect", "reflect", 0.0),
        ):
            ours = egocomp.compensate(gray, m, border=border, fill=fill)
            exact = ndimage.map_coordinates(gray, [sy, sx], order=1, mode=mode, cval=fill)
            np.testing.assert_allclose(ours, exact, atol=1e-9, err_msg=f"{border} {rot}")


@pytest.mark.parametrize("dtype", (np.uint8, np.uint16, np.float32, np.float64))
@pytest.mark.parametrize("channels", (None, 1, 3, 4))
def test_compensate_keeps_shape_and_dtype(dtype, channels):
    shape = (37, 53) if channels is None else (37, 53, channels)
    image = (np.arange(np.prod(shape)) % 200).reshape(shape).astype(dtype)
    out = egocomp.compensate(image, Motion(7.0, 1.5, -2.0, shape=(37, 53)))
    assert out.shape == shape and out.dtype == np.dtype(dtype)
    out = egocomp.compensate(image, Motion(7.0, 1.5, -2.0))  # shape (0, 0): the image's
    assert out.shape == shape and out.dtype == np.dtype(dtype)


def test_compensate_identity_is_exact():
    rng = np.random.default_rng(0)
    for image in (rng.integers(0, 256, (20, 30), dtype=np.uint8), rng.random((20, 30, 3)).astype(np.float32)):
        for border in ("constant", "replicate", "reflect"):
            for interpolation in ("bilinear", "nearest"):
                out = egocomp.compensate(image, Motion.identity((20, 30)), border=border, interpolation=interpolation)
                np.testing.assert_array_equal(out, image)


def test_compensate_any_layout_and_byte_order(art_image):
    gray = cv2.cvtColor(art_image, cv2.COLOR_BGR2GRAY).astype(np.uint16) * 100
    m = Motion(4.0, 2.0, 1.0, shape=gray.shape)
    expected = egocomp.compensate(gray, m)
    swapped = gray.astype(gray.dtype.newbyteorder(">"))
    np.testing.assert_array_equal(egocomp.compensate(swapped, m), expected)
    fortran = np.asfortranarray(gray)
    np.testing.assert_array_equal(egocomp.compensate(fortran, m), expected)
    big = np.zeros((gray.shape[0], gray.shape[1] * 2), gray.dtype)
    big[:, ::2] = gray
    np.testing.assert_array_equal(egocomp.compensate(big[:, ::2], m), expected)


def test_compensate_saturates_fill():
    image = np.full((10, 10), 100, np.uint8)
    far = Motion(0.0, 100.0, 0.0, shape=(10, 10))
    assert (egocomp.compensate(image, far, fill=300) == 255).all()
    assert (egocomp.compensate(image, far, fill=-5) == 0).all()


@pytest.mark.parametrize("kind", ("uint8", "uint8x3", "uint16", "float32"))
def test_nearest_never_invents_values(art_image, kind):
    image, _, fill = _images(art_image)[kind]
    h, w = image.shape[:2]
    allowed = set(np.unique(image).tolist()) | {fill}
    for rot, tx, ty in MOTIONS[1:6]:
        m = Motion(rot, tx, ty, shape=(h, w))
        out = egocomp.compensate(image, m, interpolation="nearest", fill=fill)
        assert set(np.unique(out).tolist()) <= allowed
        # ... and it picks the same pixel as OpenCV's nearest-neighbour warp. Away from the border:
        # on an exact half-pixel tie at the last column (x = W − 0.5) OpenCV takes pixel W − 1 and
        # the package the fill; both are nearest.
        theirs = cv2.warpAffine(image, m.inverse().matrix, (w, h), flags=cv2.INTER_NEAREST, borderValue=(fill,) * 4)
        np.testing.assert_array_equal(out[2:-2, 2:-2], theirs[2:-2, 2:-2])


def test_nearest_on_labels_and_depth(disparity):
    d = disparity("tsukuba")
    m = Motion(6.0, 2.5, -1.5, shape=d.shape)
    out = egocomp.compensate(d, m, interpolation="nearest")
    assert set(np.unique(out)) <= set(np.unique(d)) | {0}


def test_compensate_undoes_warp_affine(art_image):
    # The round trip of CONVENTIONS: curr = warpAffine(prev, m.matrix) and compensate(curr, m) ≈ prev
    # where both are defined. Two bilinear resamplings blur, so the image is smoothed first; the
    # measured error is then 0.33 gray levels on average, 3.8 at worst.
    gray = cv2.GaussianBlur(cv2.cvtColor(art_image, cv2.COLOR_BGR2GRAY), (0, 0), 2.0).astype(np.float32)
    h, w = gray.shape
    ones = np.ones((h, w), np.float32)
    for rot, tx, ty in MOTIONS[1:6]:
        m = Motion(rot, tx, ty, shape=(h, w))
        curr = cv2.warpAffine(gray, m.matrix, (w, h), flags=cv2.INTER_LINEAR)
        back = egocomp.compensate(curr, m)
        seen = egocomp.compensate(cv2.warpAffine(ones, m.matrix, (w, h), flags=cv2.INTER_LINEAR), m)
        inside = cv2.erode((seen > 0.999).astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        assert inside.mean() > 0.5
        err = np.abs(back - gray)[inside]
        assert err.max() < 6.0 and err.mean() < 0.5, (rot, tx, ty, err.max(), err.mean())
        # the uncompensated frame is far off: the test has power
        assert np.abs(curr - gray)[inside].mean() > 3.0 * err.mean()


def test_compensate_bad_arguments():
    image = np.zeros((10, 12), np.uint8)
    m = Motion(1.0, shape=(10, 12))
    with pytest.raises(TypeError, match="image"):
        egocomp.compensate(image.tolist(), m)
    with pytest.raises(TypeError, match="motion"):
        egocomp.compensate(image, m.matrix)
    with pytest.raises(TypeError, match="image"):
        egocomp.compensate(image.astype(np.int32), m)
    with pytest.raises(ValueError, match="image"):
        egocomp.compensate(np.zeros(10, np.uint8), m)
    with pytest.raises(ValueError, match="motion"):
        egocomp.compensate(image, Motion(1.0, shape=(12, 10)))
    with pytest.raises(ValueError, match="border"):
        egocomp.compensate(image, m, border="wrap")
    with pytest.raises(ValueError, match="interpolation"):
        egocomp.compensate(image, m, interpolation="cubic")


# --- the sign of real estimates ----------------------------------------------------------------


@pytest.mark.parametrize("rotation", (5.0, -5.0))
def test_estimated_rotation_has_opencv_sign(disparity, rotation):
    d = disparity("art")
    m = egocomp.estimate_motion(d, warp_depth(d, rotation))
    assert m.ok, m.reason
    assert math.copysign(1.0, m.rotation_deg) == math.copysign(1.0, rotation)
    assert abs(m.rotation_deg - rotation) < 1.0, m


@pytest.mark.parametrize("scene", ("art", "venus", "tsukuba"))
def test_estimated_translation_has_the_matrix_sign(disparity, scene):
    # A whole-pixel shift moves every object rigidly: the paper's estimate is exact, the default
    # (aligned at half size) within the alignment's stopping step.
    d = disparity(scene)
    for config, tolerance in ((egocomp.EstimatorConfig(max_pixels=0, refine=False), 1e-9), (None, 0.01)):
        m = egocomp.estimate_motion(d, warp_depth(d, 0.0, 6.0, -4.0), config=config)
        assert m.ok, m.reason
        assert m.rotation_deg == pytest.approx(0.0, abs=tolerance)
        assert (m.tx, m.ty) == pytest.approx((6.0, -4.0), abs=tolerance)
    assert m.shape == d.shape


def test_compensating_the_estimate_realigns_the_frames(disparity):
    d = disparity("art")
    curr = warp_depth(d, 4.0, 3.0, -2.0)
    m = egocomp.estimate_motion(d, curr)
    assert m.ok
    back = egocomp.compensate(curr, m, interpolation="nearest")
    both = (back > 0) & (d > 0)
    # compensated with the estimate, the frames agree far better than uncompensated
    before = np.mean(np.abs(curr.astype(int) - d.astype(int))[(curr > 0) & (d > 0)])
    after = np.mean(np.abs(back.astype(int) - d.astype(int))[both])
    assert after < 0.5 * before, (before, after)
