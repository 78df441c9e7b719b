"""The Rust core against ``egocomp.reference``, the NumPy + PyWavelets oracle, on real scenes:
segmentation (levels, curve, thresholds, labels, objects) and the whole motion estimate.

The reference is slow (pure NumPy connected components), so the scenes are small or downscaled
with nearest-neighbour sampling, and each case runs the reference once.
"""

from __future__ import annotations

import warnings

import egocomp
import numpy as np
import pytest
from egocomp import reference
from helpers import load_tum_depth, warp_depth

# The paper-derived estimate of the default: the reference has no working resolution or alignment.
SEED = {"max_pixels": 0, "refine": False}


def E(**fields):
    return egocomp.EstimatorConfig(**{**SEED, **fields})


CONFIGS = {
    "default": E(),
    "paper": egocomp.EstimatorConfig.paper(),
    "denoise": E(denoise=True),
    "no_denoise": E(denoise=False),
    "ground": E(ground_removal=True),
    "type1": E(fuzziness="type1"),
    "alpha3": E(alpha=3.0, shape_left=2.0, shape_right=0.5),
    "prominence": E(min_prominence=0.05, min_separation=8),
    "subband": E(point_sets="subband"),
    "db2_levels": E(wavelet="db2", wavelet_mode="symmetric", feature_input="levels"),
    "db4_periodization": E(wavelet="db4", wavelet_mode="periodization", rejection="type1"),
    "median": E(rejection="median"),
    "type2_rejection": E(rejection="type2", max_axis_ratio=0.95),
    "no_rejection": E(rejection="none", patch_margin=4, point_threshold=0.2),
    "small_objects": E(min_area=50),
    "no_centre_rotations": E(centre_rotations=False),
    "long_baseline": E(centre_rotations=True, min_baseline=0.3),
}


def _quiet(fn, *args, **kwargs):
    # PyWavelets warns ("Level value of 2 is too high") on the reference's small patches of thin
    # objects with long filters; the warning is the oracle's, not the package's.
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Level value of", category=UserWarning)
        return fn(*args, **kwargs)


def range_image(disparity: np.ndarray, k: float = 60000.0) -> np.ndarray:
    """A uint16 range image (larger = farther) from a disparity image: k / d, 0 stays unknown."""
    r = np.zeros(disparity.shape, np.uint16)
    known = disparity > 0
    r[known] = np.round(k / disparity[known].astype(np.float64)).astype(np.uint16)
    return r


def metres_image(disparity: np.ndarray) -> np.ndarray:
    """A float32 range image in metres, NaN where unknown."""
    m = np.full(disparity.shape, np.nan, np.float32)
    known = disparity > 0
    m[known] = (60.0 / disparity[known].astype(np.float64)).astype(np.float32)
    return m


def with_floor(disparity: np.ndarray, start: float = 0.7, slope: float = 1.0) -> np.ndarray:
    """The scene standing on a floor: the rows below ``start``·H replaced by a plane whose
    disparity grows by ``slope`` per row towards the bottom (a v-disparity line)."""
    d = disparity.copy()
    h = d.shape[0]
    top = int(h * start)
    base = float(np.median(d[d > 0])) - 10.0
    rows = np.arange(top, h)
    d[top:] = np.clip(np.round(base + (rows - top) * slope), 1, 255).astype(np.uint8)[:, None]
    return d


# --- segmentation ------------------------------------------------------------------------------


def reference_segmentation(depth: np.ndarray, cfg: E):
    valid = reference.valid_mask(depth)
    # A uint8 disparity frame is used as it is; any other frame is stretched over its own range.
    value_range = None if depth.dtype == np.uint8 else reference.nearness_range(depth, valid, cfg.depth_kind)
    levels, valid = reference.prepare(depth, None, cfg, value_range)
    hist = reference.histogram(levels, valid)
    cuts = reference.thresholds(hist, cfg)
    labels, objects = reference.segment_levels(levels, valid, cuts, cfg.min_area)
    curve = reference.fuzziness_curve(hist, cfg.fuzziness, cfg.alpha, cfg.shape_left, cfg.shape_right)
    return levels, valid, curve, cuts, labels, objects


def assert_same_segmentation(seg: egocomp.Segmentation, expected) -> None:
    levels, valid, curve, cuts, labels, objects = expected
    np.testing.assert_array_equal(seg.levels, levels)
    np.testing.assert_array_equal(seg.valid, valid)
    np.testing.assert_array_equal(np.isnan(seg.curve), np.isnan(curve))
    finite = ~np.isnan(curve)
    np.testing.assert_allclose(seg.curve[finite], curve[finite], rtol=1e-12, atol=0)
    np.testing.assert_array_equal(seg.thresholds, cuts)
    assert seg.thresholds.dtype == np.int64
    np.testing.assert_array_equal(seg.labels, labels)
    assert seg.labels.dtype == np.int32
    assert len(seg.objects) == len(objects)
    for got, ref in zip(seg.objects, objects):
        assert isinstance(got, egocomp.SegmentedObject)
        assert (got.label, got.band, got.area, got.bbox, got.complete) == (
            ref.label,
            ref.band,
            ref.area,
            ref.bbox,
            ref.complete,
        ), (got, ref)
        assert got.centroid == pytest.approx(ref.centroid, rel=1e-12, abs=1e-12)
        assert got.mean_level == pytest.approx(ref.mean_level, rel=1e-12)


SEGMENT_CASES = [
    ("tsukuba", 1.0, "default"),
    ("venus", 1.0, "default"),
    ("art", 0.5, "default"),
    ("cones", 0.5, "default"),
    ("dolls", 0.5, "default"),
    ("teddy", 0.5, "default"),
    ("map", 1.0, "default"),
    ("tsukuba", 1.0, "paper"),
    ("art", 0.5, "paper"),
    ("tsukuba", 1.0, "denoise"),
    ("cones", 0.5, "denoise"),
    ("barn2", 0.5, "ground"),
    ("bull", 0.5, "ground"),
    ("art", 0.5, "type1"),
    ("dolls", 0.5, "alpha3"),
    ("art", 0.5, "prominence"),
    ("art", 0.5, "small_objects"),
]


@pytest.mark.slow
@pytest.mark.parametrize("scene,scale,config", SEGMENT_CASES, ids=lambda v: str(v))
def test_segment_equals_reference(disparity, scene, scale, config):
    d = disparity(scene, scale)
    cfg = CONFIGS[config]
    expected = reference_segmentation(d, cfg)
    # The brief's form of the thresholds, spelled out for uint8 frames:
    np.testing.assert_array_equal(
        expected[3], reference.thresholds(reference.histogram(*reference.prepare(d, None, cfg, None)), cfg)
    )
    assert_same_segmentation(egocomp.segment(d, config=cfg), expected)


def test_segment_scenes_have_objects(disparity):
    # Guard against vacuous parity: the default cases above do segment into complete objects.
    for scene, scale in (("tsukuba", 1.0), ("art", 0.5)):
        seg = egocomp.segment(disparity(scene, scale))
        assert len(seg.thresholds) >= 2
        assert sum(o.complete for o in seg.objects) >= 3


def test_ground_removal_removes_the_ground(disparity):
    d = disparity("barn2", 0.5)
    plain = egocomp.segment(d)
    ground = egocomp.segment(d, config=CONFIGS["ground"])
    removed = plain.valid & ~ground.valid
    assert removed.sum() > 1000
    assert not (ground.valid & ~plain.valid).any()
    # the ground is at the bottom of the frame
    rows = np.nonzero(removed)[0]
    assert rows.min() >= d.shape[0] // 2


@pytest.mark.slow
@pytest.mark.parametrize("config", ("default", "ground"))
def test_segment_uint16_range_equals_reference(data_dir, config):
    tum = load_tum_depth(data_dir)
    cfg = CONFIGS[config]
    assert_same_segmentation(egocomp.segment(tum, config=cfg), reference_segmentation(tum, cfg))


@pytest.mark.slow
def test_segment_range_converted_scene_equals_reference(disparity):
    for depth in (range_image(disparity("art", 0.5)), metres_image(disparity("tsukuba", 0.5))):
        seg = egocomp.segment(depth)
        assert_same_segmentation(seg, reference_segmentation(depth, E()))
        assert sum(o.complete for o in seg.objects) >= 2


@pytest.mark.slow
def test_segment_with_mask_equals_reference(disparity):
    d = disparity("art", 0.5)
    mask = np.ones(d.shape, bool)
    mask[40:90, 60:140] = False
    cfg = E()
    levels, valid = reference.prepare(d, mask, cfg, None)
    hist = reference.histogram(levels, valid)
    cuts = reference.thresholds(hist, cfg)
    labels, objects = reference.segment_levels(levels, valid, cuts, cfg.min_area)
    curve = reference.fuzziness_curve(hist, cfg.fuzziness, cfg.alpha)
    seg = egocomp.segment(d, mask=mask)
    assert_same_segmentation(seg, (levels, valid, curve, cuts, labels, objects))
    assert not seg.valid[40:90, 60:140].any()
    assert (seg.labels[40:90, 60:140] == 0).all()


# --- motion ------------------------------------------------------------------------------------


def assert_same_motion(m: egocomp.Motion, r) -> None:
    assert isinstance(m, egocomp.Motion)
    assert (m.ok, m.failure) == (r.ok, r.failure), (m, r)
    assert (m.n_objects, m.n_estimates, m.n_inliers) == (r.n_objects, r.n_estimates, r.n_inliers), (m, r)
    assert m.rotation_deg == pytest.approx(r.rotation_deg, abs=1e-6), (m, r)
    assert m.tx == pytest.approx(r.tx, abs=1e-6), (m, r)
    assert m.ty == pytest.approx(r.ty, abs=1e-6), (m, r)
    assert m.confidence == pytest.approx(r.confidence, abs=1e-12), (m, r)


MOTIONS = {"a": (3.0, 4.0, -2.0), "b": (-2.0, -3.0, 1.5), "c": (5.0, 0.0, 0.0), "zero": (0.0, 0.0, 0.0)}

MOTION_CASES = [
    # scene, scale, motion, config
    ("tsukuba", 1.0, "a", "default"),
    ("tsukuba", 1.0, "b", "default"),
    ("venus", 1.0, "a", "default"),
    ("venus", 1.0, "c", "default"),
    ("art", 0.5, "a", "default"),
    ("art", 0.5, "b", "default"),
    ("dolls", 0.5, "a", "default"),
    ("art", 0.5, "zero", "default"),
    ("cones", 0.5, "a", "default"),
    ("teddy", 0.5, "b", "default"),
    ("tsukuba", 0.5, "a", "paper"),
    ("art", 0.5, "c", "paper"),
    ("dolls", 0.5, "b", "paper"),
    ("tsukuba", 1.0, "a", "denoise"),
    ("tsukuba", 1.0, "a", "no_denoise"),
    ("art", 0.5, "a", "type1"),
    ("art", 0.5, "b", "subband"),
    ("dolls", 0.5, "b", "db2_levels"),
    ("art", 0.5, "a", "db4_periodization"),
    ("tsukuba", 1.0, "b", "median"),
    ("art", 0.5, "a", "type2_rejection"),
    ("art", 0.5, "a", "no_rejection"),
    ("art", 0.5, "a", "small_objects"),
    ("art", 0.5, "b", "no_centre_rotations"),
    ("tsukuba", 1.0, "a", "long_baseline"),
]


@pytest.mark.slow
@pytest.mark.parametrize("scene,scale,motion,config", MOTION_CASES, ids=lambda v: str(v))
def test_estimate_motion_equals_reference(disparity, scene, scale, motion, config):
    prev = disparity(scene, scale)
    curr = warp_depth(prev, *MOTIONS[motion])
    cfg = CONFIGS[config]
    r = _quiet(reference.estimate_motion, prev, curr, config=cfg)
    assert_same_motion(egocomp.estimate_motion(prev, curr, config=cfg), r)


def test_motion_parity_cases_are_not_vacuous(disparity):
    # Most parity cases must be real estimates (ok, several fits), and the default and paper
    # configurations must differ somewhere, or the cases above would prove little.
    results = {}
    for scene, scale, motion, config in MOTION_CASES:
        prev = disparity(scene, scale)
        results[scene, scale, motion, config] = egocomp.estimate_motion(
            prev, warp_depth(prev, *MOTIONS[motion]), config=CONFIGS[config]
        )
    good = [k for k, m in results.items() if m.ok and m.n_estimates >= 2]
    assert len(good) >= len(MOTION_CASES) - 3, [k for k in results if k not in good]
    assert len({k[3] for k in good}) >= 10
    prev = disparity("art", 0.5)
    curr = warp_depth(prev, *MOTIONS["c"])
    assert egocomp.estimate_motion(prev, curr, config=E()) != egocomp.estimate_motion(
        prev, curr, config=egocomp.EstimatorConfig.paper()
    )


def test_estimate_motion_ground_removal_equals_reference(disparity):
    prev = with_floor(disparity("venus", 0.5))
    curr = warp_depth(prev, *MOTIONS["a"])
    cfg = CONFIGS["ground"]
    # the floor is found and removed, so this exercises the ground stage
    levels, valid = reference.prepare(prev, None, cfg, None)
    assert (prev > 0).sum() - valid.sum() > 5000
    r = reference.estimate_motion(prev, curr, config=cfg)
    assert r.ok
    assert_same_motion(egocomp.estimate_motion(prev, curr, config=cfg), r)


@pytest.mark.slow
@pytest.mark.parametrize("make", (range_image, metres_image), ids=("uint16", "float32"))
@pytest.mark.parametrize("scene,scale", (("art", 0.5), ("venus", 1.0)))
def test_estimate_motion_range_images_equals_reference(disparity, make, scene, scale):
    d = disparity(scene, scale)
    prev = make(d)
    # warp the disparity and convert, so unknown stays unknown in both frames
    curr = make(warp_depth(d, *MOTIONS["a"]))
    assert prev.dtype == curr.dtype
    r = reference.estimate_motion(prev, curr)
    assert r.ok, r
    assert_same_motion(egocomp.estimate_motion(prev, curr, config=E()), r)


@pytest.mark.slow
def test_estimate_motion_tum_frame_equals_reference(data_dir):
    # The real sensor frame: one object cut by the frame, so no estimate; both must say why.
    tum = load_tum_depth(data_dir)[::2, ::2]
    curr = warp_depth(tum, *MOTIONS["a"])
    for cfg in (E(), CONFIGS["ground"]):
        r = reference.estimate_motion(tum, curr, config=cfg)
        assert_same_motion(egocomp.estimate_motion(tum, curr, config=cfg), r)


@pytest.mark.slow
def test_estimate_motion_with_masks_equals_reference(disparity):
    prev = disparity("art", 0.5)
    curr = warp_depth(prev, *MOTIONS["a"])
    pm = np.ones(prev.shape, bool)
    pm[:, :40] = False
    cm = np.ones(prev.shape, bool)
    cm[100:, 150:] = False
    r = reference.estimate_motion(prev, curr, prev_mask=pm, curr_mask=cm)
    assert r.ok
    assert_same_motion(egocomp.estimate_motion(prev, curr, prev_mask=pm, curr_mask=cm, config=E()), r)


# --- point sets and their fits -----------------------------------------------------------------


@pytest.mark.parametrize(
    "scene,scale,config",
    [("tsukuba", 1.0, "default"), ("art", 0.5, "subband"), ("cones", 0.5, "db2_levels")],
    ids=lambda v: str(v),
)
def test_point_sets_equal_reference(disparity, scene, scale, config):
    d = disparity(scene, scale)
    cfg = CONFIGS[config]
    levels, _, _, _, labels, objects = reference_segmentation(d, cfg)
    expected = [
        (obj.label, level, subband, points)
        for obj in objects
        for level, subband, points in _quiet(reference.object_points, levels, labels, obj, cfg)
    ]
    got = egocomp.point_sets(d, config=cfg)
    assert [(s.label, s.level, s.subband) for s in got] == [e[:3] for e in expected]
    fits = 0
    for s, (_, _, _, points) in zip(got, expected):
        assert s.points.dtype == np.float64 and s.points.shape == points.shape
        np.testing.assert_allclose(s.points, points, rtol=0, atol=1e-9)
        ref = reference.fit_ellipse(points)
        assert (s.ellipse is None) == (ref is None), (s, ref)
        if ref is not None:
            fits += 1
            assert s.ellipse.centre == pytest.approx(ref.centre, abs=1e-6)
            assert (s.ellipse.semi_major, s.ellipse.semi_minor) == pytest.approx(
                (ref.semi_major, ref.semi_minor), rel=1e-6
            )
            # Angles compare modulo 180°.
            assert (s.ellipse.angle_deg - ref.angle_deg + 90) % 180 - 90 == pytest.approx(0, abs=1e-5)
    # Not vacuous: the scene has objects whose sets are fitted.
    assert fits >= 3


def test_point_sets_are_the_fits_of_their_points(disparity):
    for s in egocomp.point_sets(disparity("tsukuba", 1.0)):
        assert s.ellipse == egocomp.fit_ellipse(s.points)


def test_point_sets_refuse_bad_frames():
    with pytest.raises(ValueError, match="must be at least 4×4 pixels"):
        egocomp.point_sets(np.ones((3, 40), np.uint8))
    with pytest.raises(TypeError, match="mask must be a boolean"):
        egocomp.point_sets(np.ones((40, 40), np.uint8), mask=np.ones((40, 40)))
