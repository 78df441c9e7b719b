"""Hostile input, failure and concurrency: one unit test for each row of the README's input
table, stated with the documented outcome and message. The random space of the same rows is
covered by tests/test_properties.py and the fuzz target, through tests/contract.py."""

from __future__ import annotations

import multiprocessing
import os
import re
import subprocess
import sys
import textwrap

import egocomp
import numpy as np
import pytest
from contract import LAYOUTS, LEVEL, apply_layout, check_motion
from egocomp import Failure
from egocomp.lab.end_to_end import disparity, warp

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
def test_frames_without_anything_to_track_are_ok_false(frame):
    m = egocomp.estimate_motion(frame, frame)
    check_motion(m, frame.shape)
    assert not m.ok and m.failure is Failure.NO_REFERENCE_OBJECTS and m.n_inliers == 0
    assert (m.rotation_deg, m.tx, m.ty, m.confidence) == (0.0, 0.0, 0.0, 0.0)
    np.testing.assert_array_equal(m.matrix, [[1, 0, 0], [0, 1, 0]])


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
    assert egocomp.estimate_motion(d2, d2).failure is Failure.NO_REFERENCE_OBJECTS


# --- shapes -------------------------------------------------------------------------------------


@pytest.mark.parametrize("shape", [(3, 3), (1, 50), (50, 1), (3, 100), (2, 30)])
@pytest.mark.parametrize("name", ["prev_depth", "depth"])
def test_frames_smaller_than_the_level_allows(name, shape):
    a = np.ones(shape, np.uint8)

    def call(**kw):
        return egocomp.estimate_motion(a, a, **kw) if name == "prev_depth" else egocomp.segment(a, **kw)

    got = f"{shape[0]}×{shape[1]}"
    with pytest.raises(ValueError, match=rf"{name} must be at least 4×4 pixels for a level-2 decomposition, got {got}"):
        call()
    with pytest.raises(ValueError, match=rf"{name} must be at least 8×8 pixels for a level-3 decomposition"):
        call(config=egocomp.EstimatorConfig(**{LEVEL: 3}))
    # a shallower decomposition fits a 3×3 frame; a 1-pixel row never does
    if min(shape) >= 2:
        assert call(config=egocomp.EstimatorConfig(**{LEVEL: 1})) is not None


@pytest.mark.parametrize("shape", [(0, 0), (0, 5), (5, 0)])
def test_empty_arrays(shape):
    with pytest.raises(ValueError, match="prev_depth must not be empty"):
        egocomp.estimate_motion(np.zeros(shape, np.uint8), np.zeros(shape, np.uint8))
    with pytest.raises(ValueError, match="image must not be empty"):
        egocomp.compensate(np.zeros(shape, np.uint8), egocomp.Motion())


HUGE_CASES = {
    # Zero-stride views: 2**27 + 1 pixels and more, without the memory behind them.
    "estimate_motion-uint8": "x = big(np.uint8, (2**14, 2**13 + 1)); egocomp.estimate_motion(x, x)",
    "estimate_motion-1xN": "x = big(np.float32, (1, 2**27 + 1)); egocomp.estimate_motion(x, x)",
    "estimate_motion-int32": "x = big(np.int32, (2**14 + 1, 2**13)); egocomp.estimate_motion(x, x)",
    "segment-uint16": "x = big(np.uint16, (2**15, 2**12 + 1)); egocomp.segment(x)",
    "estimate_sequence-float64": "x = big(np.float64, (2**14 + 1, 2**14)); egocomp.estimate_sequence([x, x])",
}
HUGE_NAMES = {"estimate_motion": "prev_depth", "segment": "depth", "estimate_sequence": "depth_frames"}
HUGE_SCRIPT = textwrap.dedent("""
    import resource, sys
    resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))
    import numpy as np
    import egocomp
    def big(dtype, shape):
        return np.broadcast_to(np.ones((1, 1), dtype), shape)
    try:
        {call}
    except (TypeError, ValueError) as e:
        print("RAISED", type(e).__name__, e)
        sys.exit(0)
    print("RETURNED")
""")


@pytest.mark.slow
def test_too_large_is_refused_before_allocating():
    """More than 2**27 pixels is a ValueError naming the frame, raised at once: under a 2 GiB
    address-space limit and a 20 s timeout, in subprocesses run side by side."""
    procs = {
        name: subprocess.Popen(
            [sys.executable, "-c", HUGE_SCRIPT.format(call=call)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "RAYON_NUM_THREADS": "2"},
        )
        for name, call in HUGE_CASES.items()
    }
    failures = []
    for name, p in procs.items():
        try:
            out, err = p.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.communicate()
            failures.append(f"{name}: still running after 20 s")
            continue
        want = f"{HUGE_NAMES[name.split('-')[0]]}"
        ok = out.startswith("RAISED ValueError") and want in out and "at most 134217728 pixels" in out
        if not (p.returncode == 0 and ok):
            failures.append(f"{name}: rc={p.returncode} out={out.strip()[:200]!r} err={err.strip()[-300:]!r}")
    assert not failures, "\n".join(failures)


def test_mismatched_shapes_and_dtypes():
    d = np.ones((40, 50), np.uint8)
    with pytest.raises(ValueError, match=r"same shape, got \(40, 50\) and \(40, 49\)"):
        egocomp.estimate_motion(d, d[:, :-1])
    with pytest.raises(ValueError, match=r"same dtype, got uint8 and uint16"):
        egocomp.estimate_motion(d, d.astype(np.uint16))
    with pytest.raises(ValueError, match=r"depth_frames\[0\] and depth_frames\[2\].*same dtype"):
        egocomp.estimate_sequence([d, d, d.astype(np.float32)])
    with pytest.raises(ValueError, match=r"image must have the depth frame's \(H, W\)"):
        egocomp.Stabilizer(mode="lock").process(d, np.zeros((41, 50), np.uint8))
    with pytest.raises(ValueError, match=r"motion is for frames of shape"):
        egocomp.compensate(np.zeros((41, 50), np.uint8), egocomp.Motion(shape=(40, 50)))


def test_masks_of_another_shape_or_dtype():
    d = np.ones((40, 50), np.uint8)
    good = np.ones(d.shape, bool)
    with pytest.raises(ValueError, match=r"prev_mask must have the frame's shape \(40, 50\), got \(40, 49\)"):
        egocomp.estimate_motion(d, d, prev_mask=np.ones((40, 49), bool))
    with pytest.raises(ValueError, match="curr_mask must have the frame's shape"):
        egocomp.estimate_motion(d, d, prev_mask=good, curr_mask=np.ones((40, 51), bool))
    with pytest.raises(TypeError, match="prev_mask must be a boolean numpy.ndarray, got uint8"):
        egocomp.estimate_motion(d, d, prev_mask=np.ones(d.shape, np.uint8))
    with pytest.raises(TypeError, match="curr_mask must be a boolean numpy.ndarray, got list"):
        egocomp.estimate_motion(d, d, curr_mask=good.tolist())


@pytest.mark.parametrize("shape", [(40, 50, 3), (40, 50, 1), (2, 40, 50), (2000,), ()])
def test_depth_that_is_not_2d_is_refused(shape):
    d = np.ones(shape, np.uint8)
    with pytest.raises(ValueError, match=rf"prev_depth must be 2-D \(H, W\), got shape {re.escape(str(shape))}"):
        egocomp.estimate_motion(d, d)


# --- dtypes -------------------------------------------------------------------------------------


def test_float16_is_widened_exactly():
    prev, curr = (f.astype(np.float16) for f in pair())
    assert egocomp.estimate_motion(prev, curr) == egocomp.estimate_motion(
        prev.astype(np.float32), curr.astype(np.float32)
    )


@pytest.mark.parametrize("dtype", (np.int8, np.int16, np.int32, np.int64, np.uint32, np.uint64))
def test_other_integers_are_range_with_zero_invalid(dtype):
    # Documented conversion: float64 range, 0 → NaN; so the result equals that float64 frame's.
    prev = np.random.default_rng(0).integers(0, 100, (40, 50)).astype(dtype)
    curr = np.roll(prev, 3, axis=1)
    as_float = [np.where(f == 0, np.nan, f.astype(np.float64)) for f in (prev, curr)]
    assert egocomp.estimate_motion(prev, curr) == egocomp.estimate_motion(*as_float)
    seg = egocomp.segment(prev)
    assert not seg.valid[prev == 0].any() and seg.valid[prev != 0].all()


@pytest.mark.parametrize("dtype", [np.bool_, np.complex64, np.complex128, object, "<U3", "datetime64[s]"])
def test_refused_dtypes_name_the_argument_and_dtype(dtype):
    a = np.ones((20, 20), dtype)
    with pytest.raises(
        TypeError, match=rf"curr_depth must have a real integer or float dtype.*got {re.escape(str(np.dtype(dtype)))}"
    ):
        egocomp.estimate_motion(np.ones((20, 20), np.uint8), a)


# --- layouts ------------------------------------------------------------------------------------


@pytest.mark.parametrize("layout", LAYOUTS)
@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
def test_memory_layouts_give_identical_results(dtype, layout):
    """Strided, negative-stride, Fortran, read-only, byte-swapped (big-endian), unaligned,
    broadcast and transposed frames: the motion of the C-contiguous native pair, to the bit."""
    prev, curr = (f.astype(dtype) * (50 if dtype == np.uint16 else 1) for f in pair())
    ref = egocomp.estimate_motion(prev, curr)
    assert ref.ok
    views = [apply_layout(f, layout, seed) for seed, f in enumerate((prev, curr))]
    if layout == "flip":
        assert all(v.strides[0] < 0 for v in views)
    if layout == "byteswap":
        assert all(not v.dtype.isnative for v in views) or dtype == np.uint8
    if layout == "broadcast":  # every row the first row: a pair of its own, compared as such
        ref = egocomp.estimate_motion(*(np.ascontiguousarray(v) for v in views))
    assert egocomp.estimate_motion(*views) == ref


def test_a_non_finite_motion_is_refused_by_compensate():
    image = np.zeros((8, 8), np.uint8)
    for bad in (egocomp.Motion(np.nan, 0.0, 0.0), egocomp.Motion(0.0, np.inf, 0.0), egocomp.Motion(0.0, 0.0, -np.inf)):
        with pytest.raises(ValueError, match="motion must be finite"):
            egocomp.compensate(image, bad)


# --- the boundary -------------------------------------------------------------------------------


def test_a_panic_becomes_internal_error_and_the_process_lives_on():
    with pytest.raises(egocomp.InternalError, match="panic in panic_for_tests: boom"):
        egocomp._core.panic_for_tests("boom")
    prev, curr = pair()
    assert egocomp.estimate_motion(prev, curr).ok


# --- the Stabilizer -----------------------------------------------------------------------------


def test_stabilizer_survives_garbage_and_recovers():
    d = art()
    truths = [(1.0, 2.0, -1.0), (2.0, 4.0, 1.0), (3.0, 6.0, 2.0), (4.0, 8.0, 4.0)]
    frames = [d] + [warp(d, *t) for t in truths]
    garbage = [np.zeros_like(d), np.full(d.shape, 255, np.uint8), d[:-3]]
    stab = egocomp.Stabilizer(mode="lock")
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
    assert outs[4].motion.failure is Failure.FRAME_MISMATCH and "differs from the stream's" in outs[4].motion.reason
    for o, t in zip(outs[5:], truths[1:]):  # estimated against the last good frame, frame 1
        assert abs(o.cumulative.rotation_deg - t[0]) < 0.6
        assert abs(o.cumulative.tx - t[1]) < 1.5 and abs(o.cumulative.ty - t[2]) < 1.5


def test_stabilizer_relocks_when_the_stream_starts_covered():
    d = art()
    stab = egocomp.Stabilizer(mode="lock")
    assert stab.process(np.zeros_like(d)).ok  # the first frame is the lock, whatever it is
    second = stab.process(d)
    assert not second.ok and second.motion.failure is Failure.NO_REFERENCE_OBJECTS
    third = stab.process(warp(d, 3.0, 5.0, -2.0))  # now estimated against the re-lock, d
    assert third.ok and abs(third.cumulative.rotation_deg - 3.0) < 0.6


# --- concurrency --------------------------------------------------------------------------------

_SEQUENCE_SCRIPT = textwrap.dedent("""
    import egocomp
    from egocomp.lab.end_to_end import disparity, warp
    d = disparity("art")
    frames = [d] + [warp(d, 1.5 * k, 2.0 * k, -k) for k in range(1, 6)]
    print(repr(egocomp.estimate_sequence(frames)))
""")


@pytest.mark.slow
def test_results_are_identical_for_every_thread_count():
    outputs = set()
    for threads in ("1", "2", "8"):
        env = dict(os.environ, RAYON_NUM_THREADS=threads)
        run = subprocess.run(
            [sys.executable, "-c", _SEQUENCE_SCRIPT], env=env, capture_output=True, text=True, timeout=300, check=True
        )
        outputs.add(run.stdout)
    assert len(outputs) == 1 and "failure=None" in outputs.pop()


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


@pytest.mark.slow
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


@pytest.mark.slow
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
