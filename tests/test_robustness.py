"""Hostile input, failure and concurrency (issue 5): each input class with its documented outcome."""

from __future__ import annotations

import multiprocessing
import os
import subprocess
import sys
import textwrap

import egocomp
import numpy as np
import pytest
from egocomp.motion import NO_REFERENCE_OBJECTS
from end_to_end import disparity, warp

ART = None


def art() -> np.ndarray:
    global ART
    if ART is None:
        ART = disparity("art")
    return ART


def pair(rot=4.0, tx=6.0, ty=-5.0):
    d = art()
    return d, warp(d, rot, tx, ty)


# --- values -------------------------------------------------------------------------------------


def test_nan_inf_and_negative_depths():
    prev, curr = (f.astype(np.float64) for f in pair())
    for f in (prev, curr):
        f[f == 0] = np.nan  # float frames: unknown is NaN
    ref = egocomp.estimate_motion(prev, curr, config=egocomp.EstimatorConfig(depth_kind="disparity"))
    assert ref.ok
    spiked = curr.copy()
    spiked[::17, ::13] = np.inf
    spiked[5::19, ::11] = -np.inf
    m = egocomp.estimate_motion(prev, spiked, config=egocomp.EstimatorConfig(depth_kind="disparity"))
    assert m.ok and abs(m.rotation_deg - ref.rotation_deg) < 0.5  # ±inf are invalid, not extremes
    # Negative values are valid numbers (CONVENTIONS invalidates only 0 / non-finite): a shifted
    # disparity gives the same levels, so the same motion.
    assert (
        egocomp.estimate_motion(prev - 500, curr - 500, config=egocomp.EstimatorConfig(depth_kind="disparity")) == ref
    )


@pytest.mark.parametrize("frame", ["zeros", "nan", "constant"])
def test_frames_without_anything_to_track_are_ok_false(frame):
    make = {
        "zeros": lambda: np.zeros((60, 80), np.uint16),
        "nan": lambda: np.full((60, 80), np.nan, np.float32),
        "constant": lambda: np.full((60, 80), 77, np.uint8),
    }[frame]
    m = egocomp.estimate_motion(make(), make())
    assert not m.ok and m.reason == NO_REFERENCE_OBJECTS
    assert (m.rotation_deg, m.tx, m.ty, m.confidence) == (0.0, 0.0, 0.0, 0.0)


def test_one_object_and_no_object():
    # A far wall (levels 30–49) and one tilted elliptical object (levels 190–209). (Two single
    # levels would not do: eq. (9) gives g_min and g_max membership 0, so the sweep sees nothing.
    # Nor would an axis-aligned box: the decimated Haar details miss edges on block boundaries.)
    d = (30 + np.arange(160) % 20).astype(np.uint8)[None].repeat(120, axis=0)
    yy, xx = np.mgrid[0:120, 0:160]
    u, v = (xx - 80) * 0.9 + (yy - 60) * 0.44, -(xx - 80) * 0.44 + (yy - 60) * 0.9
    d[(u / 32) ** 2 + (v / 16) ** 2 <= 1] += 160
    m = egocomp.estimate_motion(d, np.roll(d, (3, -4), axis=(0, 1)))
    assert m.ok and m.n_objects == 1
    assert abs(m.tx + 4) < 1 and abs(m.ty - 3) < 1
    d2 = np.full((120, 160), 40, np.uint8)
    d2[:, 80:] = 200  # two halves, both touching the edge: nothing wholly in view
    assert egocomp.estimate_motion(d2, d2).reason == NO_REFERENCE_OBJECTS


# --- shapes -------------------------------------------------------------------------------------


@pytest.mark.parametrize("shape", [(3, 3), (1, 50), (50, 1), (3, 100)])
def test_frames_smaller_than_the_level_allows(shape):
    a = np.ones(shape, np.uint8)
    with pytest.raises(ValueError, match=r"prev_depth must be at least 4×4 pixels for a level-2 decomposition"):
        egocomp.estimate_motion(a, a)
    # a shallower decomposition fits a 3×3 frame; a 1-pixel row never does
    if min(shape) >= 2:
        assert isinstance(egocomp.estimate_motion(a, a, config=egocomp.EstimatorConfig(level=1)), egocomp.Motion)


@pytest.mark.parametrize("shape", [(0, 0), (0, 5), (5, 0)])
def test_empty_arrays(shape):
    with pytest.raises(ValueError, match="prev_depth must not be empty"):
        egocomp.estimate_motion(np.zeros(shape, np.uint8), np.zeros(shape, np.uint8))
    with pytest.raises(ValueError, match="image must not be empty"):
        egocomp.compensate(np.zeros(shape, np.uint8), egocomp.Motion())


def test_too_large_is_refused_before_allocating():
    # A zero-stride view: 2^27 + 1 pixels that take 1 byte of memory. Refused without a copy.
    huge = np.broadcast_to(np.uint8(1), (1 << 14, (1 << 13) + 1))
    with pytest.raises(ValueError, match=r"at most 134217728 pixels"):
        egocomp.estimate_motion(huge, huge)


def test_mismatched_shapes():
    d = np.ones((40, 50), np.uint8)
    with pytest.raises(ValueError, match=r"same shape, got \(40, 50\) and \(40, 49\)"):
        egocomp.estimate_motion(d, d[:, :-1])
    with pytest.raises(ValueError, match=r"prev_mask must have the frame's shape \(40, 50\), got \(40, 49\)"):
        egocomp.estimate_motion(d, d, prev_mask=np.ones((40, 49), bool))
    with pytest.raises(ValueError, match=r"image must have the depth frame's \(H, W\)"):
        egocomp.Stabilizer().process(d, np.zeros((41, 50), np.uint8))
    with pytest.raises(ValueError, match=r"motion is for frames of shape"):
        egocomp.compensate(np.zeros((41, 50), np.uint8), egocomp.Motion(shape=(40, 50)))


def test_three_channel_depth_is_refused():
    d = np.ones((40, 50, 3), np.uint8)
    with pytest.raises(ValueError, match=r"prev_depth must be 2-D \(H, W\), got shape \(40, 50, 3\)"):
        egocomp.estimate_motion(d, d)


# --- dtypes -------------------------------------------------------------------------------------


def test_float16_is_widened_exactly():
    prev, curr = (f.astype(np.float16) for f in pair())
    assert egocomp.estimate_motion(prev, curr) == egocomp.estimate_motion(
        prev.astype(np.float32), curr.astype(np.float32)
    )


@pytest.mark.parametrize("dtype", [np.bool_, np.complex64, object])
def test_refused_dtypes_name_the_argument_and_dtype(dtype):
    a = np.ones((20, 20), dtype)
    with pytest.raises(TypeError, match=rf"curr_depth must have a real integer or float dtype.*got {np.dtype(dtype)}"):
        egocomp.estimate_motion(np.ones((20, 20), np.uint8), a)


# --- layouts ------------------------------------------------------------------------------------


@pytest.mark.parametrize("layout", ["strided", "negative", "fortran", "readonly", "bigendian"])
def test_memory_layouts_give_identical_results(layout):
    prev, curr = pair()
    ref = egocomp.estimate_motion(prev, curr)
    if layout == "strided":
        big = np.zeros((prev.shape[0], 2 * prev.shape[1]), np.uint8)
        big[:, ::2] = curr
        view = big[:, ::2]
    elif layout == "negative":
        view = curr[::-1, ::-1][::-1, ::-1]
        assert view.strides[0] < 0 or view.base is not None
        view = np.flipud(np.flipud(curr))
    elif layout == "fortran":
        view = np.asfortranarray(curr)
    elif layout == "readonly":
        view = curr.copy()
        view.setflags(write=False)
    else:
        view = curr.astype(curr.dtype.newbyteorder(">")) if curr.dtype.itemsize > 1 else curr
        view = curr.astype(np.uint16).astype(">u2")
        ref = egocomp.estimate_motion(prev.astype(np.uint16), curr.astype(np.uint16))
        prev = prev.astype(">u2")
    assert egocomp.estimate_motion(prev, view) == ref


def test_negative_strides_reach_the_core():
    prev, curr = pair()
    flipped = curr[:, ::-1]
    assert flipped.strides[1] < 0
    assert egocomp.estimate_motion(prev[:, ::-1], flipped) == egocomp.estimate_motion(
        np.ascontiguousarray(prev[:, ::-1]), np.ascontiguousarray(flipped)
    )


# --- the boundary -------------------------------------------------------------------------------


def test_a_panic_becomes_internal_error_and_the_process_lives_on():
    with pytest.raises(egocomp.InternalError, match="panic in _panic_for_tests: boom"):
        egocomp._core._panic_for_tests("boom")
    prev, curr = pair()
    assert egocomp.estimate_motion(prev, curr).ok


# --- the Stabilizer -----------------------------------------------------------------------------


def test_stabilizer_survives_garbage_and_recovers():
    d = art()
    truths = [(1.0, 2.0, -1.0), (2.0, 4.0, 1.0), (3.0, 6.0, 2.0), (4.0, 8.0, 4.0)]
    frames = [d] + [warp(d, *t) for t in truths]
    garbage = [np.zeros_like(d), np.full(d.shape, 255, np.uint8), d[:-3]]
    stab = egocomp.Stabilizer()
    outs = [
        stab.process(frames[0]),
        stab.process(frames[1]),
        stab.process(garbage[0]),
        stab.process(garbage[1]),
        stab.process(garbage[2]),
        stab.process(frames[2]),
        stab.process(frames[3]),
        stab.process(frames[4]),
    ]
    assert [o.index for o in outs] == list(range(8))
    assert [o.ok for o in outs] == [True, True, False, False, False, True, True, True]
    held = outs[1].cumulative
    assert all(o.cumulative == held for o in outs[2:5])  # held through the bad frames
    assert "differs from the stream's" in outs[4].motion.reason
    for o, t in zip(outs[5:], truths[1:]):  # estimated against the last good frame, frame 1
        assert abs(o.cumulative.rotation_deg - t[0]) < 0.6
        assert abs(o.cumulative.tx - t[1]) < 1.5 and abs(o.cumulative.ty - t[2]) < 1.5


def test_stabilizer_relocks_when_the_stream_starts_covered():
    d = art()
    stab = egocomp.Stabilizer()
    assert stab.process(np.zeros_like(d)).ok  # the first frame is the lock, whatever it is
    second = stab.process(d)
    assert not second.ok and second.motion.reason == NO_REFERENCE_OBJECTS
    third = stab.process(warp(d, 3.0, 5.0, -2.0))  # now estimated against the re-lock, d
    assert third.ok and abs(third.cumulative.rotation_deg - 3.0) < 0.6


def test_stabilizer_reset():
    d = art()
    stab = egocomp.Stabilizer()
    stab.process(d)
    stab.process(warp(d, 3.0, 5.0, -2.0))
    stab.reset()
    out = stab.process(warp(d, 3.0, 5.0, -2.0))
    assert out.index == 0 and out.cumulative == egocomp.Motion.identity(d.shape)


# --- concurrency --------------------------------------------------------------------------------

_SEQUENCE_SCRIPT = textwrap.dedent("""
    import sys
    sys.path.insert(0, {tests!r})
    import egocomp
    from end_to_end import disparity, warp
    d = disparity("art")
    frames = [d] + [warp(d, 1.5 * k, 2.0 * k, -k) for k in range(1, 6)]
    print(repr(egocomp.estimate_sequence(frames)))
""")


def test_results_are_identical_for_every_thread_count():
    script = _SEQUENCE_SCRIPT.format(tests=os.path.dirname(__file__))
    outputs = set()
    for threads in ("1", "2", "8"):
        env = dict(os.environ, RAYON_NUM_THREADS=threads)
        run = subprocess.run(
            [sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300, check=True
        )
        outputs.add(run.stdout)
    assert len(outputs) == 1 and "ok=True" in outputs.pop()


def _child(conn):
    d = disparity("art")
    frames = [d, warp(d, 2.0, 3.0, -1.0), warp(d, 4.0, 6.0, -2.0)]
    image = np.zeros((600, 600), np.float32)  # large enough for the parallel warp path
    conn.send((egocomp.estimate_sequence(frames), float(egocomp.compensate(image, egocomp.Motion(1, 2, 3)).sum())))
    conn.close()


def test_a_forked_child_can_use_the_parallel_paths():
    # The parent starts the thread pool first; a forked child has none of its threads.
    d = art()
    frames = [d, warp(d, 2.0, 3.0, -1.0), warp(d, 4.0, 6.0, -2.0)]
    expected = egocomp.estimate_sequence(frames)
    egocomp.compensate(np.zeros((600, 600), np.float32), egocomp.Motion(1, 2, 3))
    ctx = multiprocessing.get_context("fork")
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=_child, args=(child,))
    proc.start()
    assert parent.poll(120), "the forked child hung"
    motions, total = parent.recv()
    proc.join(30)
    assert proc.exitcode == 0
    assert motions == expected and total == 0.0


def test_stabilizer_memory_stays_flat_over_a_long_stream():
    # benches/stabilizer_rss.py runs the same stream for 100 000 frames (figures in the README).
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benches"))
    from stabilizer_rss import run

    samples = run(1500, 500)
    assert samples[-1][1] - samples[0][1] < 2.0, samples


_BIG_SCRIPT = textwrap.dedent("""
    import resource, sys
    import numpy as np
    import egocomp
    n = int(sys.argv[1])
    yy, xx = np.mgrid[0:n, 0:n]
    d = (1000 + (xx // (n // 8)) * 300 + (yy // (n // 6)) * 100).astype(np.uint16)
    del yy, xx
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    m = egocomp.estimate_motion(d, d)
    print(isinstance(m, egocomp.Motion), resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before)
""")


def test_an_8000_square_uint16_pair_works_in_proportional_memory():
    run = subprocess.run(
        [sys.executable, "-c", _BIG_SCRIPT, "8000"], capture_output=True, text=True, timeout=600, check=True
    )
    is_motion, grown_kib = run.stdout.split()
    assert is_motion == "True"
    bytes_per_pixel = int(grown_kib) * 1024 / 8000**2
    assert bytes_per_pixel < 50, bytes_per_pixel  # measured ≈ 37 (README)


def test_masks_with_non_canonical_bool_bytes():
    # Found by the fuzzer: numpy reads any non-zero byte of a bool array as True; the core must too.
    rng = np.random.default_rng(3)
    raw = rng.integers(0, 4, (40, 36), dtype=np.uint8)
    mask = raw.view(np.bool_)
    depth = np.full((40, 36), 5140.0)
    seg = egocomp.segment(depth, mask=mask, config=egocomp.EstimatorConfig(depth_kind="disparity"))
    assert np.array_equal(seg.valid, raw != 0)
