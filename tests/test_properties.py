"""Property-based tests of the error contract of every public function.

The contract, the input specs, their strategies and the checker live in ``tests/contract.py``
(the fuzz target uses the same ones); here each public function's contract is checked over the
random space of dtypes, shapes, value and NaN patterns, layouts, masks and configs. The unit
tests of each row of the README's input table are in ``tests/test_robustness.py``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tempfile
import warnings

import egocomp
import hypothesis.configuration
import numpy as np
import pytest
import pywt
from contract import (
    CONFIG_FIELDS,
    FrameSpec,
    Problem,
    borders,
    build_frame,
    build_mask,
    build_motion,
    check_compensate,
    check_estimate_motion,
    check_motion,
    check_outcome,
    check_segment,
    config_kwargs,
    fills,
    frame_pairs,
    frame_problems,
    frame_specs,
    image_specs,
    interpolations,
    level_of,
    mask_specs,
    motion_specs,
    outcome,
    pair_problems,
    same,
    sequences,
)
from egocomp import Ellipse, EstimatorConfig
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

# Hypothesis keeps no example database here (database=None), and the patch files its pytest plugin
# writes for a failure go to the temporary directory, not into the repository.
hypothesis.configuration.set_hypothesis_home_dir(os.path.join(tempfile.gettempdir(), "egocomp-hypothesis"))

# On a failure hypothesis's pytest plugin imports its patch writer (libcst), whose import emits a
# DeprecationWarning that the suite's filterwarnings=error turns into a pytest INTERNALERROR that
# hides the falsifying example. Import it here once, with that warning silenced.
with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    try:
        import hypothesis.extra._patching  # noqa: F401
    except ImportError:  # pragma: no cover - libcst not installed: nothing to pre-import
        pass

# Shrinking a failure can take minutes per test; the specs print readably unshrunk, so CI skips
# it. EGOCOMP_HYPOTHESIS_SHRINK=1 shrinks to a minimal example.
PHASES = [Phase.explicit, Phase.reuse, Phase.generate, Phase.target]
if os.environ.get("EGOCOMP_HYPOTHESIS_SHRINK"):
    PHASES += [Phase.shrink, Phase.explain]
BASE = settings(
    deadline=None,
    derandomize=True,
    database=None,
    print_blob=False,
    phases=PHASES,
    suppress_health_check=list(HealthCheck),
)
# EGOCOMP_HYPOTHESIS_SCALE multiplies every example count (e.g. 20 for a deeper, slower run).
_SCALE = float(os.environ.get("EGOCOMP_HYPOTHESIS_SCALE", "1"))
FEW, SOME, MANY = (max(1, int(n * _SCALE)) for n in (100, 250, 500))


# --- estimate_motion and segment -----------------------------------------------------------------


@pytest.mark.slow
@settings(BASE, max_examples=2 * MANY)
@given(data=st.data())
def test_estimate_motion_contract(data):
    """Any frames, masks and config: a valid Motion or a named TypeError/ValueError, the same on
    the inputs' C-contiguous native copies (strided, reversed, Fortran, read-only, unaligned,
    broadcast and byte-swapped arrays, masks whose True bytes are not 1)."""
    prev_spec, curr_spec = data.draw(frame_pairs(), "frames")
    prev, curr = build_frame(prev_spec), build_frame(curr_spec)
    prev_mask = build_mask(data.draw(mask_specs, "prev_mask"), np.shape(prev))
    curr_mask = build_mask(data.draw(mask_specs, "curr_mask"), np.shape(curr))
    check_estimate_motion(prev, curr, prev_mask, curr_mask, EstimatorConfig(**data.draw(config_kwargs, "config")))


@pytest.mark.slow
@settings(BASE, max_examples=2 * SOME)
@given(spec=frame_specs(), m=mask_specs, kwargs=config_kwargs)
def test_segment_contract(spec, m, kwargs):
    depth = build_frame(spec)
    check_segment(depth, build_mask(m, np.shape(depth)), EstimatorConfig(**kwargs))


# --- estimate_sequence -------------------------------------------------------------------------

CONTAINERS = {"list": list, "tuple": tuple}


@pytest.mark.slow
@settings(BASE, max_examples=2 * SOME)
@given(specs=sequences(), kwargs=config_kwargs, container=st.sampled_from(sorted(CONTAINERS)))
def test_estimate_sequence_contract(specs, kwargs, container):
    cfg = EstimatorConfig(**kwargs)
    frames = [build_frame(s) for s in specs]
    probs = []
    for f in frames:
        # A lone frame is never estimated; that it is refused when too small is pinned separately.
        level = level_of(cfg) if len(frames) >= 2 else None
        probs += [dataclasses.replace(p, names=("depth_frames",)) for p in frame_problems(f, "", level)]
        if level is None and f.ndim == 2 and f.size and min(f.shape) < 2 ** level_of(cfg):
            probs.append(Problem((ValueError,), ("depth_frames",), required=False))
    if not [p for p in probs if p.required]:
        for f in frames[1:]:
            probs += pair_problems(frames[0], f, ("depth_frames",))
    out = outcome(egocomp.estimate_sequence, CONTAINERS[container](frames), config=cfg)
    if check_outcome(out, probs):
        ms = out[1]
        assert type(ms) is list and len(ms) == max(0, len(frames) - 1), ms
        for k, m in enumerate(ms):
            check_motion(m, frames[0].shape)
            pair = outcome(egocomp.estimate_motion, frames[k], frames[k + 1], config=cfg)
            same(("ok", m), pair)  # identical to the pairwise estimate, in parallel or not


def test_estimate_sequence_refuses_a_lone_frame_too_small_for_the_config():
    """The depth-frame rules hold for every frame of a sequence, even when there is no pair."""
    with pytest.raises(ValueError, match="depth_frames"):
        egocomp.estimate_sequence([np.ones((2, 40), np.uint8)])


@pytest.mark.parametrize("arg", [5, None, 3.0, object()], ids=["int", "None", "float", "object"])
def test_estimate_sequence_refuses_a_non_sequence_naming_it(arg):
    with pytest.raises(TypeError, match="depth_frames"):
        egocomp.estimate_sequence(arg)


# --- EstimatorConfig ---------------------------------------------------------------------------

SMALL_SCENE = build_frame(FrameSpec("uint8", (32, 32), "scene", 5))
SMALL_MOVED = build_frame(FrameSpec("uint8", (32, 32), "scene", 5, motion=(3.0, 1, 1)))


@pytest.mark.slow
@settings(BASE, max_examples=SOME)
@given(kwargs=config_kwargs)
def test_valid_configs_construct_and_run(kwargs):
    cfg = EstimatorConfig(**kwargs)
    for k, v in kwargs.items():
        assert getattr(cfg, k) == v
    assert cfg == EstimatorConfig(**kwargs) and hash(cfg) == hash(EstimatorConfig(**kwargs))
    assert cfg.replace() == cfg
    check_estimate_motion(SMALL_SCENE, SMALL_MOVED, None, None, cfg)


ANYTHING = st.one_of(
    st.integers(-(2**80), 2**80),
    st.sampled_from([2**64, 2**64 + 1, 2**100, 10**400, -(2**64)]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.none(),
    st.text(max_size=6),
    st.sampled_from(
        [
            np.float64(2.5),
            np.float32(0.5),
            np.int64(3),
            np.uint8(4),
            np.bool_(True),
            np.float64(np.nan),
            2 + 0j,
            [1],
            (1,),
            b"x",
        ]
    ),
)


@pytest.mark.slow
@settings(BASE, max_examples=MANY)
@given(field=st.sampled_from(sorted(CONFIG_FIELDS)), value=ANYTHING)
def test_any_field_value_is_refused_at_construction_or_works(field, value):
    """Construction validates every field: a value it accepts (huge integers, NumPy scalars, ...)
    must also work in the core; one it does not must be TypeError/ValueError naming the field.
    (Not an OverflowError at construction or at the first estimate.)"""
    out = outcome(EstimatorConfig, **{field: value})
    if not check_outcome(out, [Problem((TypeError, ValueError), (field,), required=False)]):
        return
    cfg = out[1]
    check_estimate_motion(SMALL_SCENE, SMALL_MOVED, None, None, cfg)
    check_segment(SMALL_SCENE, None, cfg)
    frames = [SMALL_SCENE, SMALL_MOVED, SMALL_SCENE]
    check_outcome(
        outcome(egocomp.estimate_sequence, frames, config=cfg),
        frame_problems(SMALL_SCENE, "depth_frames", level_of(cfg)),
    )


# --- compensate --------------------------------------------------------------------------------


@pytest.mark.slow
@settings(BASE, max_examples=MANY)
@given(img=image_specs, m=motion_specs, border=borders, interpolation=interpolations, fill=fills)
def test_compensate_contract(img, m, border, interpolation, fill):
    image = build_frame(img)
    check_compensate(image, build_motion(m, np.shape(image)), border, interpolation, fill)


@pytest.mark.parametrize(
    "motion", ["not a motion", None, (0.0, 1.0, 2.0), np.eye(2, 3)], ids=["str", "None", "tuple", "matrix"]
)
def test_compensate_refuses_a_non_motion_naming_it(motion):
    with pytest.raises(TypeError, match="motion"):
        egocomp.compensate(np.zeros((4, 4), np.uint8), motion)


@pytest.mark.parametrize("image", [[[1, 2], [3, 4]], None, 3.0], ids=["list", "None", "float"])
def test_compensate_refuses_a_non_array_naming_it(image):
    with pytest.raises(TypeError, match="image"):
        egocomp.compensate(image, egocomp.Motion())


@pytest.mark.parametrize(
    "fill", [10**400, -(10**400), "x", None, [1.0], 1j], ids=["huge", "-huge", "str", "None", "list", "complex"]
)
def test_compensate_refuses_a_fill_that_is_not_a_real_float_naming_it(fill):
    out = outcome(egocomp.compensate, np.zeros((4, 4), np.uint8), egocomp.Motion(1.0, 2.0, 3.0), fill=fill)
    check_outcome(out, [Problem((TypeError, ValueError), ("fill",))])


HUGE = 10**400
HUGE_INT_CALLS = {
    # Python ints too large for a float or the core's integers: TypeError/ValueError naming the argument,
    # never OverflowError. (EstimatorConfig's fields: contract.bad_values.)
    "fuzziness_curve-alpha": (lambda: egocomp.fuzziness_curve(np.ones(5, np.int64), alpha=HUGE), "alpha"),
    "fuzziness_curve-shape_left": (
        lambda: egocomp.fuzziness_curve(np.ones(5, np.int64), shape_left=HUGE),
        "shape_left",
    ),
    "local_maxima-min_separation": (
        lambda: egocomp.local_maxima(np.arange(5.0), min_separation=2**70),
        "min_separation",
    ),
    "local_maxima-min_prominence": (
        lambda: egocomp.local_maxima(np.arange(5.0), min_prominence=HUGE),
        "min_prominence",
    ),
    "dwt2-level": (lambda: egocomp.dwt2(np.ones((8, 8)), level=2**70), "level"),
}


@pytest.mark.parametrize("case", sorted(HUGE_INT_CALLS))
def test_huge_python_ints_are_value_or_type_errors(case):
    call, name = HUGE_INT_CALLS[case]
    check_outcome(outcome(call), [Problem((TypeError, ValueError), (name,))])


# --- Stabilizer --------------------------------------------------------------------------------


@pytest.mark.slow
@settings(BASE, max_examples=FEW)
@given(specs=sequences(), with_image=st.booleans(), kwargs=config_kwargs)
def test_stabilizer_contract(specs, with_image, kwargs):
    """Every frame, the first included, is validated as estimate_motion's frames are."""
    cfg = EstimatorConfig(**kwargs)
    stab = egocomp.Stabilizer(cfg, mode="lock")
    index = 0
    reference = None  # the frame the next one is estimated against: the first, then the last ok one
    for spec in specs:
        depth = build_frame(spec)
        image = build_frame(dataclasses.replace(spec, dtype="uint8")) if with_image else None
        probs = frame_problems(depth, "depth", level_of(cfg))
        if not [p for p in probs if p.required] and reference is not None:
            probs += pair_problems(reference, depth, ("depth",))
        if with_image and image.ndim not in (2, 3):
            probs.append(Problem((ValueError,), ("image",)))
        out = outcome(stab.process, depth, image)
        if check_outcome(out, probs, names=False):
            f = out[1]
            assert type(f) is egocomp.StabilizedFrame and f.index == index and type(f.ok) is bool
            check_motion(f.motion, depth.shape)
            assert f.cumulative.shape == depth.shape
            if with_image:
                assert f.image.shape == image.shape and f.image.dtype == image.dtype
            index += 1
            if reference is None or f.ok:
                reference = depth


# --- fit_ellipse -------------------------------------------------------------------------------


def check_ellipse(e) -> None:
    if e is None:
        return
    assert type(e) is Ellipse, e
    vals = (*e.centre, e.semi_major, e.semi_minor, e.angle_deg)
    assert all(isinstance(v, float) and math.isfinite(v) for v in vals), e
    assert e.semi_major >= e.semi_minor > 0, e
    assert 0 <= e.angle_deg < 180, e


point_values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1e3, 1e3),
    st.sampled_from([0.0, 1e308, -1e308, 5e-324, 1e-300, 1e154, 2**53 + 1.0]),
)


@st.composite
def noisy_ellipse_points(draw):
    n = draw(st.integers(0, 50))
    cx, cy = draw(st.floats(-1e6, 1e6)), draw(st.floats(-1e6, 1e6))
    a = draw(st.floats(1e-6, 1e6))
    b = a * draw(st.floats(0, 1))
    theta = draw(st.floats(0, math.pi))
    rng = np.random.default_rng(draw(st.integers(0, 999)))
    t = rng.uniform(0, 2 * math.pi, n)
    x = a * np.cos(t)
    y = b * np.sin(t)
    noise = draw(st.sampled_from([0.0, 1e-9, 1e-3, 0.1])) * a
    p = (
        np.stack(
            [cx + x * math.cos(theta) - y * math.sin(theta), cy + x * math.sin(theta) + y * math.cos(theta)], axis=1
        )
        + rng.normal(0, 1, (n, 2)) * noise
    )
    k = draw(st.integers(0, 3))
    if k and n:
        p[rng.integers(0, n, k)] = draw(point_values)
    return p


@pytest.mark.slow
@settings(BASE, max_examples=MANY)
@given(
    points=st.one_of(
        hnp.arrays(np.float64, st.tuples(st.integers(0, 50), st.just(2)), elements=point_values),
        hnp.arrays(
            st.sampled_from([np.float32, np.float16, np.int64, np.uint8, np.int8]),
            st.tuples(st.integers(0, 50), st.just(2)),
        ),
        noisy_ellipse_points(),
    )
)
def test_fit_ellipse_gives_a_valid_ellipse_or_none(points):
    before = points.copy()
    out = outcome(egocomp.fit_ellipse, points)
    assert np.array_equal(before, points, equal_nan=True)
    if check_outcome(out, []):
        check_ellipse(out[1])


@pytest.mark.slow
@settings(BASE, max_examples=SOME)
@given(
    cx=st.floats(-1e3, 1e3),
    cy=st.floats(-1e3, 1e3),
    a=st.floats(1, 1e3),
    ratio=st.floats(0.2, 0.9),
    angle=st.floats(0, 179.9),
    n=st.integers(8, 50),
)
def test_fit_ellipse_recovers_exact_points(cx, cy, a, ratio, angle, n):
    b = a * ratio
    t = np.linspace(0, 2 * math.pi, n, endpoint=False)
    th = math.radians(angle)
    # angle_deg is counter-clockwise on screen (y down): the major axis is (cos, -sin).
    x = cx + a * np.cos(t) * math.cos(th) + b * np.sin(t) * math.sin(th)
    y = cy - a * np.cos(t) * math.sin(th) + b * np.sin(t) * math.cos(th)
    e = egocomp.fit_ellipse(np.stack([x, y], axis=1))
    assert e is not None
    check_ellipse(e)
    tol = 1e-6 * a
    assert abs(e.centre[0] - cx) < tol and abs(e.centre[1] - cy) < tol, e
    assert abs(e.semi_major - a) < tol and abs(e.semi_minor - b) < tol, e
    d = (e.angle_deg - angle + 90) % 180 - 90
    assert abs(d) < 1e-4, (e, angle)


@pytest.mark.parametrize(
    "points,error",
    [
        (np.zeros((10, 3)), ValueError),
        (np.zeros(10), ValueError),
        (np.zeros((10, 2, 1)), ValueError),
        (np.zeros(()), ValueError),
        (np.zeros((10, 2), complex), TypeError),
        (np.zeros((10, 2), object), TypeError),
        (np.full((10, 2), "1"), TypeError),
        ([[1, 2]] * 3, None),
        ("points", None),
        (None, None),
    ],
    ids=["N3", "1d", "3d", "0d", "complex", "object", "str", "list", "string", "None"],
)
def test_fit_ellipse_bad_points_are_named(points, error):
    out = outcome(egocomp.fit_ellipse, points)
    probs = [Problem((error,) if error else (TypeError, ValueError), ("points",), required=error is not None)]
    if check_outcome(out, probs, names=True):
        check_ellipse(out[1])


# --- fuzziness_curve / local_maxima ------------------------------------------------------------

hist_arrays = st.one_of(
    hnp.arrays(
        st.sampled_from([np.int64, np.uint8, np.uint16, np.int32, np.uint64]),
        st.integers(0, 300),
        elements=st.integers(0, 50),
    ),
    hnp.arrays(np.int64, st.integers(0, 300), elements=st.integers(0, 2**20) | st.integers(-3, 0)),
    hnp.arrays(
        np.float64,
        st.integers(0, 300),
        elements=st.integers(0, 100).map(float) | st.floats(allow_nan=True, allow_infinity=True),
    ),
    hnp.arrays(np.uint64, st.integers(0, 300), elements=st.integers(0, 2**64 - 1)),
    hnp.arrays(st.sampled_from([np.bool_, np.complex128, np.float16]), st.integers(0, 20)),
    hnp.arrays(np.int64, st.tuples(st.integers(0, 5), st.integers(0, 5)), elements=st.integers(0, 9)),
)
sweep_kwargs = st.fixed_dictionaries(
    {},
    optional={
        "fuzziness": st.sampled_from(["type1", "type2"]) | st.sampled_from(["type3", "", None]),
        "alpha": st.floats(1, 10, exclude_min=True) | st.sampled_from([1.0, 0.5, math.nan, math.inf, "2", 10**400]),
        "shape_left": st.floats(0, 10, exclude_min=True) | st.sampled_from([0.0, -1.0, math.nan, None]),
        "shape_right": st.floats(0, 10, exclude_min=True) | st.sampled_from([0.0, math.inf, "1", 10**400]),
    },
)


def _sweep_problems(kwargs: dict) -> list[Problem]:
    probs = []
    if kwargs.get("fuzziness", "type2") not in ("type1", "type2"):
        probs.append(Problem((ValueError, TypeError), ("fuzziness",)))
    for f, low in (("alpha", 1.0), ("shape_left", 0.0), ("shape_right", 0.0)):
        v = kwargs.get(f, 2.0)
        if not isinstance(v, float) or not math.isfinite(v) or v <= low:
            probs.append(Problem((ValueError, TypeError), (f,)))
    return probs


def hist_problems(h: np.ndarray) -> list[Problem]:
    if h.ndim != 1:
        return [Problem((ValueError,), ("hist",))]
    if h.dtype.kind not in "iuf":  # bool counts are 0/1: refusing or counting them are both fine
        return [Problem((TypeError, ValueError), ("hist",), required=h.dtype.kind != "b")]
    if h.size and (not np.all(np.isfinite(h)) or np.any(h < 0) or np.any(h != np.round(h))):
        return [Problem((ValueError,), ("hist",))]
    # Counts near the core's 64-bit integers may be refused (ValueError naming hist), not wrapped.
    if h.size and h.dtype.kind == "f" and h.max() >= 2.0**63:
        return [Problem((ValueError,), ("hist",), required=False)]
    total = sum(int(v) for v in h)
    if total >= 2**63:
        return [Problem((ValueError,), ("hist",), required=False)]
    return []


def check_curve(c: np.ndarray, h: np.ndarray) -> None:
    assert isinstance(c, np.ndarray) and c.dtype == np.float64 and c.shape == h.shape, c
    occ = np.flatnonzero(h)
    inside = np.zeros(h.shape, bool)
    if occ.size:
        inside[occ[0] + 1 : occ[-1]] = True
    assert np.all(np.isnan(c[~inside])), "NaN outside the sweep"
    assert np.all(np.isfinite(c[inside])), "finite inside the sweep"
    assert np.all((c[inside] >= -1e-12) & (c[inside] <= 2 + 1e-12)), c[inside]


@pytest.mark.slow
@settings(BASE, max_examples=MANY)
@given(h=hist_arrays, kwargs=sweep_kwargs)
def test_fuzziness_curve_contract(h, kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # comparisons in the oracle on NaN/inf
        probs = hist_problems(h)
    probs += _sweep_problems(kwargs)
    before = h.copy()
    out = outcome(egocomp.fuzziness_curve, h, **kwargs)
    assert np.array_equal(before, h, equal_nan=True)
    if check_outcome(out, probs, names=True):
        check_curve(out[1], h)


@pytest.mark.slow
@settings(BASE, max_examples=SOME)
@given(
    h=hnp.arrays(np.uint64, st.integers(3, 256), elements=st.integers(0, 9)),
    scale=st.integers(1, 2**63) | st.sampled_from([2**32, 2**56, 2**60]),
    kind=st.sampled_from(["type1", "type2"]),
    as_float=st.booleans(),
)
def test_fuzziness_curve_is_scale_invariant(h, scale, kind, as_float):
    """The curve is normalised by the pixel count: k·h gives h's curve. Counts whose sum does not
    fit the core's integers must be refused (ValueError naming hist), not wrapped around."""
    assert h.dtype == np.uint64
    scale = min(scale, (2**64 - 1) // max(int(h.max()), 1))
    big = h * np.uint64(scale)
    if as_float:
        big = big.astype(np.float64)
    total = sum(int(v) for v in big)
    out = outcome(egocomp.fuzziness_curve, big, fuzziness=kind)
    probs = [Problem((ValueError,), ("hist",), required=False)] if total >= 2**63 or as_float else []
    if check_outcome(out, probs, names=True):
        want = egocomp.fuzziness_curve(h, fuzziness=kind)
        got = out[1]
        assert np.array_equal(np.isnan(got), np.isnan(want))
        assert np.allclose(got[~np.isnan(got)], want[~np.isnan(want)], rtol=1e-9, atol=1e-12), (got, want)


curves = st.one_of(
    hnp.arrays(np.float64, st.integers(0, 300), elements=st.floats(allow_nan=True, allow_infinity=True)),
    hnp.arrays(np.float64, st.integers(0, 300), elements=st.integers(0, 5).map(float)),
    hnp.arrays(st.sampled_from([np.float32, np.int64, np.uint8, np.bool_]), st.integers(0, 50)),
)


@pytest.mark.slow
@settings(BASE, max_examples=MANY)
@given(
    c=curves,
    prom=st.floats(0, 1, exclude_max=True) | st.sampled_from([1.0, -0.1, math.nan, "0", None]),
    sep=st.integers(1, 50) | st.sampled_from([0, -1, 2**63, 2**64, 2**70, 1.5, None]),
)
def test_local_maxima_contract(c, prom, sep):
    probs = []
    if not isinstance(prom, float) or not (0 <= prom < 1):
        probs.append(Problem((TypeError, ValueError), ("min_prominence",)))
    if not isinstance(sep, int) or sep < 1:
        probs.append(Problem((TypeError, ValueError), ("min_separation",)))
    elif sep >= 2**63:  # beyond the core's integers: refusing is within the contract
        probs.append(Problem((TypeError, ValueError), ("min_separation",), required=False))
    out = outcome(egocomp.local_maxima, c, min_prominence=prom, min_separation=sep)
    if check_outcome(out, probs, names=True):
        m = out[1]
        assert isinstance(m, np.ndarray) and m.dtype == np.int64 and m.ndim == 1
        f = c.astype(np.float64)
        assert np.all(np.diff(m) >= sep), (m, sep)
        # Plateaus are found with a tolerance relative to the curve's maximum (1e-12 in the core).
        finite = f[np.isfinite(f)]
        tol = 1e-9 * float(np.abs(finite).max(initial=0.0))
        for i in m:
            assert 0 < i < len(f) - 1, (i, len(f))
            with np.errstate(over="ignore"):  # a neighbour near -DBL_MAX less tol is -inf, and still below
                assert np.isfinite(f[i]) and f[i] >= f[i - 1] - tol and f[i] >= f[i + 1] - tol, (i, f[i - 1 : i + 2])


@pytest.mark.parametrize(
    "curve,required",
    [
        (np.zeros((3, 3)), True),
        (np.zeros(()), True),
        (np.array([1j, 2j, 1j]), True),
        (np.array(["a", "b", "c"]), True),
        ("curve", True),
        (None, False),
        (np.array([None, 1, 2], object), False),
    ],
    ids=["2d", "0d", "complex", "str", "string", "None", "object"],
)
def test_local_maxima_bad_curves_are_named(curve, required):
    """Refused naming curve; None and object arrays NumPy reads as NaN may also be a result."""
    out = outcome(egocomp.local_maxima, curve)
    check_outcome(out, [Problem((TypeError, ValueError), ("curve",), required=required)], names=True)


# --- dwt2 --------------------------------------------------------------------------------------


@pytest.mark.slow
@settings(BASE, max_examples=SOME)
@given(
    image=st.one_of(
        hnp.arrays(np.float64, st.tuples(st.integers(0, 40), st.integers(0, 40)), elements=st.floats(-1e3, 1e3)),
        hnp.arrays(
            st.sampled_from([np.uint8, np.int16, np.float32, np.bool_]),
            st.tuples(st.integers(1, 24), st.integers(1, 24)),
        ),
        hnp.arrays(
            np.float64,
            st.tuples(st.integers(2, 24), st.integers(2, 24)),
            elements=st.floats(allow_nan=True, allow_infinity=True),
        ),
        hnp.arrays(
            st.sampled_from([np.complex128, np.dtype("<U2"), np.float64]),
            hnp.array_shapes(min_dims=0, max_dims=3, max_side=6),
        ),
    ),
    wavelet=st.sampled_from(["haar", "db1", "db2", "db3", "db4", "sym2", ""]),
    level=st.integers(1, 5) | st.sampled_from([0, -1, 64, 2**63, 2**64, 2**70, 2.0]),
    mode=st.sampled_from(["zero", "constant", "symmetric", "reflect", "periodization", "smooth"]),
)
def test_dwt2_contract(image, wavelet, level, mode):
    probs = []
    if wavelet not in ("haar", "db1", "db2", "db3", "db4"):
        probs.append(Problem((ValueError,), ("wavelet",)))
    if mode not in ("zero", "constant", "symmetric", "reflect", "periodization"):
        probs.append(Problem((ValueError,), ("mode",)))
    if not isinstance(level, int) or level < 1:
        probs.append(Problem((TypeError, ValueError), ("level",)))
    elif level > 30:  # dwt2's documented limit
        probs.append(Problem((ValueError,), ("level",)))
    if image.ndim != 2:
        probs.append(Problem((ValueError,), ("image",)))
    if image.dtype.kind not in "biuf":
        probs.append(Problem((TypeError,), ("image",)))
    if image.ndim == 2 and isinstance(level, int) and 1 <= level <= 30 and min(image.shape) < 2**level:
        probs.append(Problem((ValueError,), ("image", "level")))
    out = outcome(egocomp.dwt2, image, wavelet=wavelet, level=level, mode=mode)
    if check_outcome(out, probs, names=True):
        coeffs = out[1]
        assert isinstance(coeffs, list) and len(coeffs) == level + 1
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            want = pywt.wavedec2(image.astype(np.float64), wavelet, mode=mode, level=level)
        if np.all(np.isfinite(image.astype(np.float64))):
            scale = max(1.0, float(np.abs(image.astype(np.float64)).max(initial=0)))
            assert np.allclose(coeffs[0], want[0], rtol=1e-9, atol=1e-9 * scale, equal_nan=True)
            for got, exp in zip(coeffs[1:], want[1:]):
                for g, e in zip(got, exp):
                    assert g.shape == e.shape
                    assert np.allclose(g, e, rtol=1e-9, atol=1e-9 * scale, equal_nan=True)
