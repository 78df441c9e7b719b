"""The public API: configuration validation, argument errors, failure as a value, sequences,
the streaming Stabilizer, thread safety and the exception hierarchy."""

from __future__ import annotations

import dataclasses
import math
import threading
from concurrent.futures import ThreadPoolExecutor

import egocomp
import numpy as np
import pytest
from egocomp import EstimatorConfig, Motion
from helpers import warp_depth

E = EstimatorConfig


# --- EstimatorConfig ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "field,value,error",
    [
        ("alpha", 1, ValueError),
        ("alpha", 1.0, ValueError),
        ("alpha", 0.5, ValueError),
        ("alpha", math.nan, ValueError),
        ("alpha", "2", TypeError),
        ("level", 0, ValueError),
        ("level", 9, ValueError),
        ("level", 2.0, TypeError),
        ("wavelet", "db9", ValueError),
        ("wavelet", "sym4", ValueError),
        ("min_area", -1, ValueError),
        ("min_area", 0, ValueError),
        ("rejection", "x", ValueError),
        ("mode", "x", ValueError),
        ("kind", "type3", ValueError),
        ("depth_kind", "depth", ValueError),
        ("feature_input", "image", ValueError),
        ("point_sets", "all", ValueError),
        ("shape_left", 0.0, ValueError),
        ("shape_right", -2.0, ValueError),
        ("min_prominence", 1.0, ValueError),
        ("min_separation", 0, ValueError),
        ("rel_threshold", 1.0, ValueError),
        ("max_axis_ratio", 1.5, ValueError),
        ("gate_area", 2.0, ValueError),
        ("gate_distance", -0.1, ValueError),
        ("margin", -1, ValueError),
        ("rejection_bins", 2, ValueError),
        ("parallel_threshold", 0, ValueError),
        ("denoise", "yes", TypeError),
        ("ground_removal", 1, TypeError),
        ("centre_rotations", "yes", TypeError),
        ("min_baseline", -0.1, ValueError),
        ("min_baseline", math.inf, ValueError),
        ("min_area", True, TypeError),
        ("alpha", True, TypeError),
    ],
)
def test_config_rejects_bad_fields_naming_them(field, value, error):
    with pytest.raises(error, match=field):
        E(**{field: value})


def test_config_accepts_the_boundaries():
    for kwargs in (
        dict(alpha=1.0001),
        dict(level=1),
        dict(level=8),
        dict(min_area=1),
        dict(max_axis_ratio=1.0),
        dict(margin=0),
        dict(rejection_bins=3),
        dict(alpha=3),
    ):
        cfg = E(**kwargs)
        for k, v in kwargs.items():
            assert getattr(cfg, k) == v


def test_config_is_frozen_and_hashable():
    cfg = E()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.alpha = 3.0
    assert E() == E() and hash(E()) == hash(E())
    assert E(alpha=3.0) != E()


def test_config_replace_validates():
    cfg = E().replace(alpha=3.0, wavelet="db2")
    assert (cfg.alpha, cfg.wavelet) == (3.0, "db2")
    with pytest.raises(ValueError, match="alpha"):
        E().replace(alpha=0.5)


def test_paper_config():
    p = E.paper()
    assert isinstance(p, E)
    # the paper's method: type-2 ultrafuzziness, α = 2, linear LR membership, 2-level Haar,
    # type-2 fuzzy rejection
    assert (p.kind, p.alpha, p.shape_left, p.shape_right) == ("type2", 2.0, 1.0, 1.0)
    assert (p.wavelet, p.level) == ("haar", 2)
    assert p.rejection == "type2"
    # the paper fits one ellipse per (object, level, subband): 3·level sets
    assert p.point_sets == "subband"
    # ... and every fit gives a rotation, from its angle only
    assert p.max_axis_ratio == 1.0
    assert p.centre_rotations is False
    assert E.paper() == p


def test_config_reaches_the_core(disparity):
    prev = disparity("art", 0.5)
    curr = warp_depth(prev, 3.0, 4.0, -2.0)
    assert egocomp.estimate_motion(prev, curr).ok
    huge = egocomp.estimate_motion(prev, curr, config=E(min_area=10**6))
    assert not huge.ok and huge.reason
    # 3·level point sets per object with "subband", level with "level"
    sub = egocomp.estimate_motion(prev, curr, config=E(point_sets="subband"))
    lev = egocomp.estimate_motion(prev, curr, config=E(point_sets="level"))
    assert sub.n_objects == lev.n_objects > 0
    assert lev.n_estimates <= 2 * lev.n_objects
    assert sub.n_estimates > lev.n_estimates


# --- estimate_motion arguments -----------------------------------------------------------------

FRAME = np.zeros((40, 50), np.uint8)


def test_shape_mismatch_is_a_value_error():
    with pytest.raises(ValueError, match="shape"):
        egocomp.estimate_motion(FRAME, np.zeros((50, 40), np.uint8))


@pytest.mark.parametrize("bad", (FRAME.tolist(), None, 3.0, "frame"))
def test_non_array_is_a_type_error(bad):
    with pytest.raises(TypeError, match="curr_depth"):
        egocomp.estimate_motion(FRAME, bad)
    with pytest.raises(TypeError, match="prev_depth"):
        egocomp.estimate_motion(bad, FRAME)


@pytest.mark.parametrize("shape", ((40, 50, 1), (40, 50, 3), (2000,), (2, 40, 50)))
def test_not_2d_is_a_value_error(shape):
    with pytest.raises(ValueError, match="prev_depth"):
        egocomp.estimate_motion(np.zeros(shape, np.uint8), np.zeros(shape, np.uint8))


@pytest.mark.parametrize("dtype", (np.complex128, object, np.bool_, "U3", "datetime64[s]"))
def test_unsupported_dtype_is_a_type_error(dtype):
    with pytest.raises(TypeError, match="dtype"):
        egocomp.estimate_motion(FRAME.astype(dtype), FRAME.astype(dtype))


@pytest.mark.parametrize("dtype", (np.int8, np.int16, np.int32, np.int64, np.uint32, np.uint64))
def test_other_integers_are_range_with_zero_invalid(dtype):
    # Documented conversion: float64 range, 0 → NaN; so the result equals that float64 frame's.
    prev = np.random.default_rng(0).integers(0, 100, (40, 50)).astype(dtype)
    curr = np.roll(prev, 3, axis=1)
    as_float = [np.where(f == 0, np.nan, f.astype(np.float64)) for f in (prev, curr)]
    assert egocomp.estimate_motion(prev, curr) == egocomp.estimate_motion(*as_float)
    seg = egocomp.segment(prev)
    assert not seg.valid[prev == 0].any() and seg.valid[prev != 0].all()


def test_empty_frame_is_a_value_error():
    with pytest.raises(ValueError):
        egocomp.estimate_motion(np.zeros((0, 5), np.uint8), np.zeros((0, 5), np.uint8))


def test_mask_wrong_shape_or_dtype():
    good = np.ones(FRAME.shape, bool)
    with pytest.raises(ValueError, match="prev_mask"):
        egocomp.estimate_motion(FRAME, FRAME, prev_mask=np.ones((50, 40), bool))
    with pytest.raises(ValueError, match="curr_mask"):
        egocomp.estimate_motion(FRAME, FRAME, prev_mask=good, curr_mask=np.ones((40, 51), bool))
    with pytest.raises(TypeError, match="prev_mask"):
        egocomp.estimate_motion(FRAME, FRAME, prev_mask=np.ones(FRAME.shape, np.uint8))
    with pytest.raises(TypeError, match="curr_mask"):
        egocomp.estimate_motion(FRAME, FRAME, curr_mask=good.tolist())


@pytest.mark.parametrize("shape,level", (((3, 3), 2), ((2, 30), 2), ((30, 7), 3), ((1, 1), 1)))
def test_frames_smaller_than_the_decomposition_are_a_value_error(shape, level):
    f = np.full(shape, 100, np.uint8)
    with pytest.raises(ValueError, match="level"):
        egocomp.estimate_motion(f, f, config=E(level=level))


def _assert_failed(m: Motion, shape):
    assert isinstance(m, Motion)
    assert m.ok is False
    assert isinstance(m.reason, str) and m.reason
    assert (m.rotation_deg, m.tx, m.ty) == (0.0, 0.0, 0.0)
    np.testing.assert_array_equal(m.matrix, [[1, 0, 0], [0, 1, 0]])
    assert m.n_inliers == 0
    assert m.shape == shape


@pytest.mark.parametrize(
    "frame",
    [
        np.zeros((60, 80), np.uint8),
        np.full((60, 80), 90, np.uint8),
        np.zeros((60, 80), np.uint16),
        np.full((60, 80), 1234, np.uint16),
        np.full((60, 80), np.nan, np.float32),
        np.full((60, 80), 2.5, np.float64),
    ],
    ids=("zero-u8", "constant-u8", "zero-u16", "constant-u16", "nan-f32", "constant-f64"),
)
def test_hopeless_frames_give_ok_false_not_an_exception(frame):
    _assert_failed(egocomp.estimate_motion(frame, frame), frame.shape)


def test_garbage_against_a_real_frame_gives_ok_false(disparity):
    d = disparity("art", 0.5)
    _assert_failed(egocomp.estimate_motion(d, np.zeros_like(d)), d.shape)
    _assert_failed(egocomp.estimate_motion(np.zeros_like(d), d), d.shape)


def test_layout_and_byte_order_do_not_matter(disparity):
    prev = disparity("art", 0.5).astype(np.uint16) * 50
    curr = warp_depth(prev, 3.0, 4.0, -2.0)
    expected = egocomp.estimate_motion(prev, curr)
    assert expected.ok
    assert egocomp.estimate_motion(np.asfortranarray(prev), np.asfortranarray(curr)) == expected
    be = np.dtype(">u2")
    assert egocomp.estimate_motion(prev.astype(be), curr.astype(be)) == expected
    wide = np.zeros((prev.shape[0], prev.shape[1] * 2), np.uint16)
    wide[:, 1::2] = prev
    assert egocomp.estimate_motion(wide[:, 1::2], curr) == expected


def test_estimate_does_not_modify_its_inputs(disparity):
    prev = disparity("tsukuba", 0.5)
    curr = warp_depth(prev, 2.0, 1.0, 1.0)
    p0, c0 = prev.copy(), curr.copy()
    egocomp.estimate_motion(prev, curr, config=E(denoise=True, ground_removal=True))
    np.testing.assert_array_equal(prev, p0)
    np.testing.assert_array_equal(curr, c0)


# --- sequences ---------------------------------------------------------------------------------

STEPS = [(2.0, 3.0, -1.0), (-1.5, -2.0, 2.0), (3.0, 1.0, 1.0), (1.0, -4.0, 0.0)]


def _sequence(d):
    """Frames 0..4 of the scene moved by the running composition of STEPS, and those truths."""
    truths = [Motion.identity(d.shape)]
    for step in STEPS:
        truths.append(truths[-1].compose(Motion(*step, shape=d.shape)))
    return [warp_depth(d, t.rotation_deg, t.tx, t.ty) for t in truths], truths


def test_estimate_sequence_equals_pairwise_estimates(disparity):
    frames, _ = _sequence(disparity("art", 0.5))
    pairwise = [egocomp.estimate_motion(a, b) for a, b in zip(frames, frames[1:])]
    assert sum(m.ok for m in pairwise) >= 3
    parallel = egocomp.estimate_sequence(frames)
    assert parallel == pairwise  # exact: every field, bit for bit
    serial = egocomp.estimate_sequence(frames, config=E(parallel_threshold=1000))
    assert serial == pairwise
    for cfg in (E.paper(), E(kind="type1", point_sets="subband")):
        expected = [egocomp.estimate_motion(a, b, config=cfg) for a, b in zip(frames, frames[1:])]
        assert egocomp.estimate_sequence(frames, config=cfg) == expected
        assert egocomp.estimate_sequence(frames, config=cfg.replace(parallel_threshold=100)) == expected


def test_estimate_sequence_edge_cases(disparity):
    d = disparity("tsukuba", 0.5)
    assert egocomp.estimate_sequence([]) == []
    assert egocomp.estimate_sequence([d]) == []
    assert egocomp.estimate_sequence((d, d)) == [egocomp.estimate_motion(d, d)]
    with pytest.raises(ValueError, match=r"depth_frames\[2\]"):
        egocomp.estimate_sequence([d, d, d[:-1]])
    with pytest.raises(TypeError, match=r"depth_frames\[1\]"):
        egocomp.estimate_sequence([d, d.astype(np.complex64)])


def test_estimate_sequence_with_a_bad_frame_in_the_middle(disparity):
    frames, _ = _sequence(disparity("art", 0.5))
    frames[2] = np.zeros_like(frames[2])
    out = egocomp.estimate_sequence(frames)
    assert len(out) == 4
    assert not out[1].ok and not out[2].ok
    assert out == [egocomp.estimate_motion(a, b) for a, b in zip(frames, frames[1:])]


# --- Stabilizer --------------------------------------------------------------------------------


def test_stabilizer_one_output_per_input_and_holds_on_garbage(disparity):
    d = disparity("art")
    frames, truths = _sequence(d)
    frames.insert(3, np.zeros_like(d))  # garbage between frames 2 and 3
    images = [np.full(d.shape + (3,), k, np.uint8) for k in range(len(frames))]
    stab = egocomp.Stabilizer()
    outs = [stab.process(f, img) for f, img in zip(frames, images)]
    assert len(outs) == len(frames)
    assert [o.index for o in outs] == list(range(len(frames)))
    assert all(isinstance(o, egocomp.StabilizedFrame) for o in outs)
    assert outs[0].ok and outs[0].motion == Motion.identity(d.shape)
    assert outs[0].cumulative.matrix.tolist() == [[1, 0, 0], [0, 1, 0]]
    bad = outs[3]
    assert bad.ok is False and bad.motion.ok is False and bad.motion.reason
    assert bad.cumulative == outs[2].cumulative  # held at the last good value
    for o, img in zip(outs, images):
        assert o.image.shape == img.shape and o.image.dtype == img.dtype
        np.testing.assert_array_equal(o.image, egocomp.compensate(img, o.cumulative))
    # the frame after the garbage is estimated against the last good frame
    after = outs[4]
    assert after.ok
    expected = egocomp.estimate_motion(frames[2], frames[4])
    assert after.motion == expected
    good = [o for o in outs if o.ok]
    assert len(good) == len(truths)
    for o, truth in zip(good, truths):
        assert o.cumulative.rotation_deg == pytest.approx(truth.rotation_deg, abs=0.5), o
        assert o.cumulative.tx == pytest.approx(truth.tx, abs=1.0), o
        assert o.cumulative.ty == pytest.approx(truth.ty, abs=1.0), o


def test_stabilizer_cumulative_is_the_composition_of_exact_shifts(disparity):
    # Whole-pixel shifts are estimated exactly, so the cumulative motion is their composition.
    d = disparity("venus")
    shifts = [(3.0, -2.0), (-5.0, 1.0), (2.0, 4.0)]
    truth = Motion.identity(d.shape)
    stab = egocomp.Stabilizer()
    assert stab.process(d).image is None
    for tx, ty in shifts:
        truth = truth.compose(Motion(0.0, tx, ty, shape=d.shape))
        out = stab.process(warp_depth(d, 0.0, truth.tx, truth.ty))
        assert out.ok
        np.testing.assert_allclose(out.cumulative.matrix, truth.matrix, atol=1e-9)


def test_stabilizer_reset(disparity):
    d = disparity("tsukuba", 0.5)
    stab = egocomp.Stabilizer(E.paper())
    assert stab.config == E.paper()
    stab.process(d)
    moved = stab.process(warp_depth(d, 0.0, 4.0, 0.0))
    assert moved.ok and moved.cumulative.tx == pytest.approx(4.0, abs=1e-9)
    stab.reset()
    first = stab.process(warp_depth(d, 0.0, 4.0, 0.0))
    assert first.index == 0 and first.ok
    assert first.cumulative.matrix.tolist() == [[1, 0, 0], [0, 1, 0]]
    assert stab.process(warp_depth(d, 0.0, 4.0, 0.0)).cumulative.tx == pytest.approx(0.0, abs=1e-9)


def test_stabilizer_keeps_its_own_copy_of_the_reference(disparity):
    d = disparity("tsukuba", 0.5)
    frame = d.copy()
    stab = egocomp.Stabilizer()
    stab.process(frame)
    frame[:] = 0  # the caller reuses its buffer
    out = stab.process(warp_depth(d, 0.0, 3.0, 0.0))
    assert out.ok and out.motion.tx == pytest.approx(3.0, abs=1e-9)


def test_stabilizer_estimates_as_estimate_motion_does_across_sizes_and_dtypes(disparity):
    # The core keeps its buffers from frame to frame (and across resets, when the frames change
    # size or dtype), and takes a frame's levels again when it comes back as the previous frame.
    # Each motion is still exactly estimate_motion's of the same pair made from scratch: that one
    # follows an estimate of an unrelated pair, which leaves the core nothing to take again.
    flush = (disparity("venus", 0.5), disparity("venus", 0.5)[::-1].copy())
    streams = [
        _sequence(disparity("art"))[0],
        _sequence(disparity("tsukuba", 0.5))[0],
        [(f.astype(np.uint16) * 40) for f in _sequence(disparity("venus", 0.5))[0]],
        _sequence(disparity("art"))[0],
    ]
    stab = egocomp.Stabilizer()
    for frames in streams:
        stab.reset()
        reference = frames[0]
        stab.process(reference)
        for f in frames[1:]:
            out = stab.process(f)
            egocomp.estimate_motion(*flush)
            assert out.motion == egocomp.estimate_motion(reference, f), out
            if out.ok:
                reference = f
        assert out.ok


# --- threads -----------------------------------------------------------------------------------


def test_concurrent_calls_equal_serial(disparity):
    prev = disparity("art")
    curr = warp_depth(prev, 3.0, 4.0, -2.0)
    cfg = E(point_sets="subband")
    serial = egocomp.estimate_motion(prev, curr, config=cfg)
    assert serial.ok
    barrier = threading.Barrier(8)

    def work(_):
        barrier.wait()
        return [egocomp.estimate_motion(prev, curr, config=cfg) for _ in range(4)]

    with ThreadPoolExecutor(max_workers=8) as pool:
        results = [m for batch in pool.map(work, range(8)) for m in batch]
    assert len(results) == 32
    assert all(m == serial for m in results)


def test_concurrent_sequences_equal_serial(disparity):
    frames, _ = _sequence(disparity("art", 0.5))
    serial = egocomp.estimate_sequence(frames, config=E(parallel_threshold=1000))
    with ThreadPoolExecutor(max_workers=4) as pool:
        results = list(pool.map(lambda _: egocomp.estimate_sequence(frames), range(8)))
    assert all(r == serial for r in results)


# --- exceptions --------------------------------------------------------------------------------


def test_exception_hierarchy():
    assert issubclass(egocomp.InternalError, egocomp.EgocompError)
    assert issubclass(egocomp.EgocompError, Exception)
    assert not issubclass(egocomp.EgocompError, (ValueError, TypeError))
    assert egocomp.errors.EgocompError is egocomp.EgocompError


def test_public_names():
    for name in egocomp.__all__:
        assert hasattr(egocomp, name), name
    assert isinstance(egocomp.__version__, str)


def test_frames_of_different_dtypes_are_refused():
    a = np.full((32, 32), 100, np.uint8)
    with pytest.raises(ValueError, match=r"same dtype, got uint8 and uint16"):
        egocomp.estimate_motion(a, a.astype(np.uint16))
    with pytest.raises(ValueError, match=r"depth_frames\[0\] and depth_frames\[2\].*same dtype"):
        egocomp.estimate_sequence([a, a, a.astype(np.float32)])
