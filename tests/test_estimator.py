"""The estimator a caller holds, the failures as a type, and the configuration the core owns."""

from __future__ import annotations

import copy
import dataclasses
import multiprocessing
import pickle
import re
import threading

import egocomp
import numpy as np
import pytest
from egocomp import _core
from egocomp.motion import Failure
from helpers import warp_depth

E = egocomp.EstimatorConfig


def _stream(disparity, n: int = 6) -> list[np.ndarray]:
    d = disparity("art", 0.5)
    return [d] + [warp_depth(d, 1.0 * k, 1.5 * k, -1.0 * k) for k in range(1, n)]


# --- the configuration ---------------------------------------------------------------------------


def test_the_defaults_and_field_names_are_the_cores():
    assert [f.name for f in dataclasses.fields(E)] == _core.Config.fields()
    assert dataclasses.asdict(E()) == _core.Config.default().as_dict()
    for name, value in _core.Config.default().as_dict().items():
        assert getattr(E(), name) == value, name


def test_the_choices_are_the_cores():
    for field in ("depth_kind", "fuzziness", "wavelet", "wavelet_mode", "feature_input", "point_sets", "rejection"):
        names = _core.Config.choices(field)
        assert names and getattr(E(), field) in names
        for name in names:
            assert getattr(E(**{field: name}), field) == name
    assert _core.Config.choices("alpha") is None


def test_every_named_field_has_its_choices_and_no_other():
    defaults = _core.Config.default().as_dict()
    named = {name for name, value in defaults.items() if isinstance(value, str)}
    assert {name for name in _core.Config.fields() if _core.Config.choices(name) is not None} == named
    for name in named:  # a bad name is refused with the very list choices gives
        listed = ", ".join(repr(n).replace("'", '"') for n in _core.Config.choices(name))
        with pytest.raises(ValueError, match=re.escape(f"{name} must be one of {listed}, got")):
            _core.Config(**{name: "nonesuch"})


def test_a_used_config_pickles_deep_copies_and_compares_equal(disparity):
    d = disparity("art", 0.5)
    cfg = E(fuzziness="type1", refine=True)
    before = pickle.dumps(cfg)
    egocomp.estimate_motion(d, warp_depth(d, 2.0, 3.0, -1.0), config=cfg)
    egocomp.Estimator(cfg)
    again = pickle.loads(pickle.dumps(cfg))
    assert again == cfg and copy.deepcopy(cfg) == cfg and copy.copy(cfg) == cfg
    assert pickle.dumps(cfg) == before
    assert hash(again) == hash(cfg)
    # The unpickled config estimates as the original does.
    m = egocomp.estimate_motion(d, warp_depth(d, 2.0, 3.0, -1.0), config=again)
    assert m == egocomp.estimate_motion(d, warp_depth(d, 2.0, 3.0, -1.0), config=cfg)


def _estimate_in_child(config: egocomp.EstimatorConfig, prev: np.ndarray, curr: np.ndarray) -> egocomp.Motion:
    return egocomp.Estimator(config).estimate(prev, curr)


@pytest.mark.slow
def test_a_config_and_an_estimator_ship_to_a_spawned_process(disparity):
    d = disparity("art", 0.5)
    curr = warp_depth(d, 2.0, 3.0, -1.0)
    cfg = E(fuzziness="type1")
    egocomp.estimate_motion(d, curr, config=cfg)  # used before it ships
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        there = pool.apply(_estimate_in_child, (cfg, d, curr))
        estimator = pool.apply(pickle.loads, (pickle.dumps(egocomp.Estimator(cfg, reuse=False)),))
    assert there == egocomp.estimate_motion(d, curr, config=cfg)
    assert estimator.config == cfg and estimator.reuse is False


def test_fields_are_keyword_only_and_unknown_ones_are_refused():
    with pytest.raises(TypeError):
        E("auto")  # type: ignore[misc]
    with pytest.raises(TypeError, match="gate"):
        E(gate=1.0)  # type: ignore[call-arg]
    with pytest.raises(AttributeError, match="nothing"):
        E().nothing  # noqa: B018


@pytest.mark.parametrize(
    ("field", "value", "expected"),
    [
        ("min_baseline", float("nan"), ValueError),
        ("refine_pyramid", 0, ValueError),
        ("refine_pyramid", 60, ValueError),
        ("refine_iterations", 0, ValueError),
        ("fuzziness", None, TypeError),
        ("alpha", True, TypeError),
    ],
)
def test_the_core_validates_what_it_once_accepted(field, value, expected):
    with pytest.raises(expected, match=field):
        E(**{field: value})
    with pytest.raises(expected, match=field):
        _core.Config(**{field: value})


# --- the estimator -------------------------------------------------------------------------------


def test_an_estimator_gives_what_estimate_motion_gives_and_says_when_it_reused(disparity):
    # Without the prior, a stream's estimate is a function of its pair alone.
    cfg = E(refine_prior=False)
    frames = _stream(disparity)
    estimator = egocomp.Estimator(cfg)
    once = egocomp.Estimator(cfg, reuse=False)
    reused = []
    for prev, curr in zip(frames, frames[1:]):
        m = estimator.estimate(prev, curr)
        assert m == egocomp.estimate_motion(prev, curr, config=cfg) == once.estimate(prev, curr)
        assert m.ok, m.reason
        reused.append(estimator.reused)
        assert not once.reused
    assert reused == [False] + [True] * (len(frames) - 2)
    estimator.reset()
    assert estimator.estimate(frames[0], frames[1]) == egocomp.estimate_motion(frames[0], frames[1], config=cfg)
    assert not estimator.reused


def test_an_estimator_refuses_bad_arguments_by_name(disparity):
    d = disparity("art", 0.5)
    with pytest.raises(TypeError, match="config"):
        egocomp.Estimator(config="default")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="reuse"):
        egocomp.Estimator(reuse=1)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="prev_depth and curr_depth"):
        egocomp.Estimator().estimate(d, d[:-1])
    with pytest.raises(TypeError, match="curr_mask"):
        egocomp.Estimator().estimate(d, d, curr_mask=np.ones(d.shape))


def test_threads_sharing_one_estimator_take_turns_and_agree(disparity):
    # Without the prior, so that the order the threads take their turns in does not matter.
    cfg = E(refine_prior=False)
    frames = _stream(disparity, 5)
    expected = [egocomp.estimate_motion(p, c, config=cfg) for p, c in zip(frames, frames[1:])]
    shared = egocomp.Estimator(cfg)
    got: list[list[egocomp.Motion]] = [[], [], [], []]

    def work(out: list[egocomp.Motion]) -> None:
        for p, c in zip(frames, frames[1:]):
            out.append(shared.estimate(p, c))

    threads = [threading.Thread(target=work, args=(out,)) for out in got]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(out == expected for out in got)


def test_a_stabilizer_holds_an_estimator_of_its_config():
    cfg = E(fuzziness="type1")
    stab = egocomp.Stabilizer(cfg, mode="lock")
    assert isinstance(stab.estimator, egocomp.Estimator) and stab.config == cfg == stab.estimator.config


# --- failures ------------------------------------------------------------------------------------


def test_every_core_failure_is_a_failure_with_the_same_text():
    stabilizer_only = {Failure.FRAME_MISMATCH, Failure.UNREADABLE_FRAME}
    assert {Failure(f.text) for f in _core.Failure.all()} == set(Failure) - stabilizer_only
    assert len(_core.Failure.all()) == len(Failure) - len(stabilizer_only)
    # The core's name of each failure is the package's name of its text.
    for f in _core.Failure.all():
        assert getattr(_core.Failure, Failure(f.text).name) == f, f


def test_a_failed_motion_has_a_failure_and_an_estimated_one_none(disparity):
    d = disparity("art", 0.5)
    ok = egocomp.estimate_motion(d, warp_depth(d, 2.0, 3.0, -1.0))
    assert ok.ok and ok.failure is None and ok.reason == ""
    flat = np.full_like(d, 90)
    cases = {
        Failure.NO_REFERENCE_OBJECTS: (flat, d),
        Failure.INVALID_FRAME: (d, np.zeros_like(d)),
        Failure.NO_CURRENT_OBJECTS: (d, flat),
    }
    for failure, (prev, curr) in cases.items():
        m = egocomp.estimate_motion(prev, curr)
        assert m.failure is failure and not m.ok, m
        assert m.reason == failure.text and m.confidence == 0.0
        assert (m.rotation_deg, m.tx, m.ty) == (0.0, 0.0, 0.0)


def test_composing_keeps_the_first_failure():
    a = egocomp.Motion(1.0, 2.0, 3.0, shape=(10, 20))
    b = egocomp.Motion.failed(Failure.NO_MATCH, (10, 20))
    c = egocomp.Motion.failed(Failure.NO_FIT, (10, 20), reason="a fit of its own")
    assert a.compose(b).failure is Failure.NO_MATCH
    assert c.compose(b).failure is Failure.NO_FIT and c.compose(b).reason == "a fit of its own"
    assert a.compose(a).ok
    with pytest.raises(TypeError, match="failure"):
        egocomp.Motion(failure="no match")  # type: ignore[arg-type]


def test_images_are_checked_by_name_and_read_only_with_refine_image(disparity):
    prev = disparity("art")
    curr = warp_depth(prev, 2.0, 3.0, -1.0)
    gray = np.clip(prev.astype(np.int16) * 2 - 60, 0, 255).astype(np.uint8)
    moved = np.clip(curr.astype(np.int16) * 2 - 60, 0, 255).astype(np.uint8)
    with pytest.raises(ValueError, match="curr_image"):
        egocomp.estimate_motion(prev, curr, prev_image=gray)
    with pytest.raises(TypeError, match="prev_image must be uint8, got float32"):
        egocomp.estimate_motion(prev, curr, prev_image=gray.astype(np.float32), curr_image=moved)
    with pytest.raises(ValueError, match=r"curr_image must have the depth frame's \(H, W\)"):
        egocomp.Estimator().estimate(prev, curr, prev_image=gray, curr_image=moved[1:])
    with pytest.raises(TypeError, match="curr_image must be a numpy.ndarray, got list"):
        egocomp.estimate_motion(prev, curr, prev_image=gray, curr_image=moved.tolist())
    with_images = egocomp.estimate_motion(prev, curr, prev_image=gray, curr_image=moved)
    assert with_images.ok and with_images != egocomp.estimate_motion(prev, curr)
    # A colour image is aligned on the mean of its channels, in whatever order they come.
    colour = [np.stack([g, g // 2, 255 - g], axis=-1) for g in (gray, moved)]
    rgb = egocomp.estimate_motion(prev, curr, prev_image=colour[0], curr_image=colour[1])
    bgr = egocomp.estimate_motion(prev, curr, prev_image=colour[0][..., ::-1], curr_image=colour[1][..., ::-1])
    assert rgb == bgr and rgb.ok
    assert np.allclose([rgb.rotation_deg, rgb.tx, rgb.ty], [2.0, 3.0, -1.0], atol=0.1)
    off = egocomp.EstimatorConfig(refine_image=False)
    assert egocomp.estimate_motion(prev, curr, config=off, prev_image=gray, curr_image=moved) == (
        egocomp.estimate_motion(prev, curr, config=off)
    )


def test_a_stabilizer_aligns_its_images_unless_told_not_to(disparity):
    prev = disparity("art")
    curr = warp_depth(prev, 2.0, 3.0, -1.0)
    gray = [np.clip(f.astype(np.int16) * 2 - 60, 0, 255).astype(np.uint8) for f in (prev, curr)]
    for config, expected in (
        (None, egocomp.estimate_motion(prev, curr, prev_image=gray[0], curr_image=gray[1])),
        (egocomp.EstimatorConfig(refine_image=False), egocomp.estimate_motion(prev, curr)),
    ):
        stab = egocomp.Stabilizer(config, mode="lock")
        stab.process(prev, gray[0])
        assert stab.process(curr, gray[1]).motion == expected
    # An image of another dtype is compensated, not aligned.
    stab = egocomp.Stabilizer(mode="lock")
    stab.process(prev, gray[0].astype(np.float32))
    assert stab.process(curr, gray[1].astype(np.float32)).motion == egocomp.estimate_motion(prev, curr)
