"""The public API: configuration validation, argument errors, failure as a value, sequences,
the streaming Stabilizer, thread safety and the exception hierarchy."""

from __future__ import annotations

import dataclasses
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import egocomp
import numpy as np
import pytest
from contract import CONFIG_FIELDS, FUZZINESS, LEVEL, bad_values, check_motion
from egocomp import EstimatorConfig, Motion
from helpers import warp_depth

E = EstimatorConfig


# --- EstimatorConfig ---------------------------------------------------------------------------


def test_the_config_table_names_every_field():
    """tests/contract.py's table is the tests' one list of EstimatorConfig fields."""
    assert sorted(CONFIG_FIELDS) == sorted(f.name for f in dataclasses.fields(E))
    for name, field in CONFIG_FIELDS.items():
        assert field.examples[0] == getattr(E(), name), f"{name}: the table's first example is not the default"


CASES = [(name, value, error) for name in CONFIG_FIELDS for value, error in bad_values(name)]


@pytest.mark.parametrize("field,value,error", CASES, ids=[f"{n}={v!r}"[:40] for n, v, _ in CASES])
def test_config_rejects_bad_fields_naming_them(field, value, error):
    with pytest.raises(error, match=field):
        E(**{field: value})
    with pytest.raises(error, match=field):
        E().replace(**{field: value})


def test_config_accepts_the_boundaries():
    for name, field in CONFIG_FIELDS.items():
        for value in field.examples:
            assert getattr(E(**{name: value}), name) == value


def test_unknown_config_field_is_a_type_error_naming_it():
    with pytest.raises(TypeError, match="alhpa"):
        E(alhpa=2.0)


@pytest.mark.parametrize("config", ["type2", 0, {"alpha": 2.0}, E], ids=["str", "zero", "dict", "class"])
@pytest.mark.parametrize("fn", ["estimate_motion", "segment", "estimate_sequence", "Stabilizer"])
def test_a_config_that_is_not_an_estimator_config_is_a_type_error(fn, config):
    x = np.full((16, 16), 100, np.uint8)
    call = {
        "estimate_motion": lambda: egocomp.estimate_motion(x, x, config=config),
        "segment": lambda: egocomp.segment(x, config=config),
        "estimate_sequence": lambda: egocomp.estimate_sequence([x, x], config=config),
        "Stabilizer": lambda: [egocomp.Stabilizer(config, mode="lock").process(x) for _ in range(2)],
    }[fn]
    with pytest.raises(TypeError, match="config"):
        call()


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
    assert (getattr(p, FUZZINESS), p.alpha, p.shape_left, p.shape_right) == ("type2", 2.0, 1.0, 1.0)
    assert (p.wavelet, getattr(p, LEVEL)) == ("haar", 2)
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
    huge = egocomp.estimate_motion(prev, curr, config=E(min_area=10**6, refine=False))
    assert not huge.ok and huge.reason
    # With no object at all, the alignment stands in for the paper's estimate.
    aligned = egocomp.estimate_motion(prev, curr, config=E(min_area=10**6))
    assert aligned.ok and aligned.n_objects == 0 and aligned.tx == pytest.approx(4.0, abs=0.1)
    # 3·level point sets per object with "subband", level with "level"
    sub = egocomp.estimate_motion(prev, curr, config=E(point_sets="subband"))
    lev = egocomp.estimate_motion(prev, curr, config=E(point_sets="level"))
    assert sub.n_objects == lev.n_objects > 0
    assert lev.n_estimates <= 2 * lev.n_objects
    assert sub.n_estimates > lev.n_estimates


# --- estimate_motion arguments -----------------------------------------------------------------

FRAME = np.zeros((40, 50), np.uint8)


@pytest.mark.parametrize("bad", (FRAME.tolist(), None, 3.0, "frame"))
def test_non_array_is_a_type_error(bad):
    with pytest.raises(TypeError, match="curr_depth"):
        egocomp.estimate_motion(FRAME, bad)
    with pytest.raises(TypeError, match="prev_depth"):
        egocomp.estimate_motion(bad, FRAME)


def _assert_failed(m: Motion, shape):
    check_motion(m, shape)
    assert m.ok is False and m.n_inliers == 0


def test_garbage_against_a_real_frame_gives_ok_false(disparity):
    d = disparity("art", 0.5)
    _assert_failed(egocomp.estimate_motion(d, np.zeros_like(d)), d.shape)
    _assert_failed(egocomp.estimate_motion(np.zeros_like(d), d), d.shape)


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
    for cfg in (E.paper(), E(**{FUZZINESS: "type1"}, point_sets="subband")):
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
    stab = egocomp.Stabilizer(mode="lock")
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
    # The paper's estimate gives whole-pixel shifts exactly, so the cumulative motion is their
    # composition.
    d = disparity("venus")
    shifts = [(3.0, -2.0), (-5.0, 1.0), (2.0, 4.0)]
    truth = Motion.identity(d.shape)
    stab = egocomp.Stabilizer(E(max_pixels=0, refine=False), mode="lock")
    assert stab.process(d).image is None
    for tx, ty in shifts:
        truth = truth.compose(Motion(0.0, tx, ty, shape=d.shape))
        out = stab.process(warp_depth(d, 0.0, truth.tx, truth.ty))
        assert out.ok
        np.testing.assert_allclose(out.cumulative.matrix, truth.matrix, atol=1e-9)


def test_stabilizer_reset(disparity):
    d = disparity("tsukuba", 0.5)
    stab = egocomp.Stabilizer(E.paper(), mode="lock")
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
    stab = egocomp.Stabilizer(mode="lock")
    stab.process(frame)
    frame[:] = 0  # the caller reuses its buffer
    out = stab.process(warp_depth(d, 0.0, 3.0, 0.0))
    assert out.ok and out.motion.tx == pytest.approx(3.0, abs=0.01)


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
    stab = egocomp.Stabilizer(mode="lock")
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


def test_one_version_everywhere(capsys):
    """``egocomp --version``, ``egocomp.__version__``, the installed metadata and Cargo.toml agree."""
    from importlib.metadata import version

    from egocomp import cli

    with pytest.raises(SystemExit) as exit:
        cli.main(["--version"])
    assert exit.value.code == 0
    assert capsys.readouterr().out == f"egocomp {egocomp.__version__}\n"
    assert egocomp.__version__ == version("egocomp")
    cargo = (Path(__file__).resolve().parents[1] / "Cargo.toml").read_text()
    assert f'\nversion = "{egocomp.__version__}"\n' in cargo


def test_the_frame_size_limit_is_the_cores():
    from egocomp import _arrays, _core

    assert _arrays.MAX_PIXELS == _core.MAX_PIXELS == 2**27  # the README's limit
    too_many = np.broadcast_to(np.uint8(1), (1, _core.MAX_PIXELS + 1))
    with pytest.raises(ValueError, match=f"depth may have at most {_core.MAX_PIXELS} pixels"):
        egocomp.segment(too_many)
