"""Property-based tests of the error contract of every public function.

The contract: every public function returns a valid result or raises ``TypeError`` or
``ValueError`` whose message names the bad argument; never another exception (``InternalError``
is a panic caught at the boundary, i.e. a bug), never a crash or hang. Any memory layout or byte
order of an accepted array gives exactly the result of its C-contiguous native copy.

Each input is drawn as a small *spec* (dtype, shape, value pattern, seed, layout, ...) that the
builders below turn into arrays with NumPy's seeded generator, so a falsifying example prints a
spec that rebuilds the same arrays::

    from test_properties import FrameSpec, build_frame
    x = build_frame(FrameSpec("uint16", (40, 40), "scene", 7, ("fortran",), motion=(5.0, 1, 2)))

Tests of the parts of the contract that are not implemented yet (other integer dtypes as range,
the 2**28-pixel limit) are the ``new_int`` parametrisations and ``test_huge_frames_*``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import sys
import tempfile
import textwrap
import warnings
from dataclasses import dataclass

import egocomp
import hypothesis.configuration
import numpy as np
import pytest
import pywt
from egocomp import Ellipse, EstimatorConfig, Motion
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

# Shrinking a failure can take minutes per test; the specs below print readably unshrunk, so CI
# skips it. EGOCOMP_HYPOTHESIS_SHRINK=1 shrinks to a minimal example.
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

# --- dtypes ------------------------------------------------------------------------------------

ESTABLISHED = ("uint8", "uint16", "float16", "float32", "float64")
NEW_INT = ("int8", "int16", "int32", "int64", "uint32", "uint64")  # NEW: range, 0 -> NaN
REFUSED = ("bool", "complex64", "complex128", "object", "<U6")  # must be TypeError
OTHER = ("|S6", "datetime64[s]", "timedelta64[ms]", "longdouble")  # a result, or TypeError/ValueError
GROUPS = {
    "established": ESTABLISHED + REFUSED + OTHER,
    "new_int": NEW_INT,
}
COMPENSATE_DTYPES = ("uint8", "uint16", "float32", "float64")
MAX_PIXELS = 2**28


def depth_dtype_class(dt: np.dtype) -> str:
    """accepted / refused / other, per the contract (byte order does not matter)."""
    native = dt.newbyteorder("=") if dt.byteorder not in ("|", "=") else dt
    if native.kind in "fiu" and native.name in ESTABLISHED + NEW_INT:
        return "accepted"
    if native.kind in "bcOU":
        return "refused"
    return "other"


def native_copy(x: np.ndarray) -> np.ndarray:
    """The reference for layout invariance: the C-contiguous native-byte-order copy."""
    return np.array(x, order="C", copy=True).astype(x.dtype.newbyteorder("="))


# --- frames ------------------------------------------------------------------------------------

PATTERNS = (
    "scene",
    "scene",
    "scene",
    "scene_holes",
    "random",
    "constant",
    "zero",
    "nan_inf",
    "extremes",
    "negative",
    "scene_extremes",
)
LAYOUTS = ("fortran", "step", "flip", "readonly", "byteswap", "unaligned", "broadcast", "transpose2")


@dataclass(frozen=True)
class FrameSpec:
    """A frame: ``dtype`` and ``shape``, values by ``pattern`` from ``seed`` (a scene moved by
    ``motion`` = (degrees, dx, dy) if given), then the ``layout`` operations in order."""

    dtype: str
    shape: tuple
    pattern: str
    seed: int
    layout: tuple = ()
    motion: tuple | None = None


def _scene(seed: int, shape: tuple[int, int], motion: tuple | None) -> tuple[np.ndarray, ...]:
    """1..4 rectangles and ellipses (labels 1..k) on a background (label 0), moved by ``motion``;
    the scene's row coordinate of every pixel (for a background ramp that moves with the scene);
    and a uniform [0, 1) field for sprinkles."""
    rng = np.random.default_rng(seed)
    h, w = shape
    k = int(rng.integers(1, 5))
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    if motion is not None:
        theta, dx, dy = motion
        cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
        a, b = math.cos(math.radians(theta)), math.sin(math.radians(theta))
        # p_prev = R^-1 (p - c - t) + c, with R the CONVENTIONS rotation [[a, b], [-b, a]].
        ux, uy = xx - cx - dx, yy - cy - dy
        xx, yy = a * ux - b * uy + cx, b * ux + a * uy + cy
    out = np.zeros(shape, np.float64)
    for i in range(k):
        oh = rng.uniform(0.15, 0.5) * h
        ow = rng.uniform(0.15, 0.5) * w
        y0 = rng.uniform(0, max(h - oh, 0))
        x0 = rng.uniform(0, max(w - ow, 0))
        if rng.random() < 0.5:
            inside = (yy >= y0) & (yy < y0 + oh) & (xx >= x0) & (xx < x0 + ow)
        else:
            inside = (((yy - y0 - oh / 2) / (oh / 2)) ** 2 + ((xx - x0 - ow / 2) / (ow / 2)) ** 2) <= 1
        out[inside] = i + 1
    return out, yy, np.random.default_rng([seed, 1 if motion is None else 2]).random(shape)


def _values(dt: np.dtype, shape: tuple, pattern: str, seed: int, motion: tuple | None) -> np.ndarray:
    rng = np.random.default_rng([seed, 7])
    kind = dt.kind
    if kind == "b":
        if pattern in ("constant", "zero"):
            return np.full(shape, pattern == "constant", dt)
        return rng.random(shape) < 0.5
    if kind in "OUS":
        v = _values(np.dtype(np.float64), shape, pattern, seed, motion)
        return v.astype(object) if kind == "O" else v.astype(dt)
    if kind == "c":
        v = _values(np.dtype(np.float64), shape, pattern, seed, motion)
        return (v + 1j * rng.random(shape)).astype(dt)
    if kind in "mM":
        return rng.integers(0, 10**6, shape).astype(dt)
    if kind in "iu":
        info = np.iinfo(dt)
        lo, hi = 1, int(min(info.max, 60000))
        extremes = [info.min, info.max, 0, 1, info.max - 1, max(info.min, -1)]
    else:
        info = np.finfo(dt)
        lo, hi = 0.2, 20.0
        extremes = [
            info.max,
            -info.max,
            info.tiny,
            -info.tiny,
            info.smallest_subnormal,
            0.0,
            -0.0,
            1.0,
            info.eps,
            np.nan,
            np.inf,
            -np.inf,
        ]
    flat = len(shape) != 2
    if flat or pattern == "random":
        if kind in "iu":
            return rng.integers(info.min, info.max, shape, dtype=dt, endpoint=True)
        v = rng.standard_normal(shape) * 10.0 ** rng.integers(-5, 6, shape)
        fmax = float(np.finfo(np.float64).max) if dt.itemsize > 8 else float(info.max)
        return np.clip(v, -fmax, fmax).astype(dt)
    if pattern == "zero":
        return np.zeros(shape, dt)
    if pattern == "constant":
        return np.full(shape, rng.uniform(lo, hi) if kind == "f" else rng.integers(lo, hi + 1), dt)
    if pattern == "extremes":
        return np.array(rng.choice(np.array(extremes, dtype=object), size=shape), dtype=dt)
    labels, rows, sprinkle = _scene(seed, shape, motion)
    n = int(labels.max(initial=0)) + 1
    if pattern == "scene_extremes":
        table = np.array(rng.choice(np.array(extremes, dtype=object), size=n), dtype=dt)
        return table[labels.astype(np.intp)]
    if kind in "iu":
        table = rng.choice(np.arange(lo, hi + 1), size=n, replace=hi - lo + 1 < n)
    else:
        table = rng.uniform(lo, hi, n)
    if pattern == "negative":
        table = -table if kind == "f" or info.min < 0 else table
        if kind == "f" or info.min < 0:
            table[rng.random(n) < 0.5] *= -1
    v = table[labels.astype(np.intp)].astype(np.float64)
    # A sloping background (a floor or a tilted wall) makes the depth histogram a smooth ramp, as in
    # real scenes, so the sweep finds thresholds and the pipeline runs to the end.
    slope = rng.uniform(-0.4, 0.4) * (hi - lo) / max(shape[0], 1)
    v = np.where(labels == 0, v + slope * rows, v)
    if kind in "iu":
        v = np.clip(np.round(v), info.min if pattern == "negative" else lo, hi)
    if pattern in ("scene_holes", "nan_inf"):
        p = 0.03 if pattern == "scene_holes" else float(rng.choice([0.01, 0.2, 0.6, 0.99]))
        holes = sprinkle < p
        if kind == "f":
            v[holes] = rng.choice([np.nan, np.inf, -np.inf], size=int(holes.sum()))
        else:
            v[holes] = 0
    return v.astype(dt)


def _apply_layout(x: np.ndarray, op: str, seed: int) -> np.ndarray:
    rng = np.random.default_rng([seed, 11])
    if x.ndim == 0 and op in ("step", "flip", "broadcast", "transpose2"):
        return x
    if op == "fortran":
        return np.asfortranarray(x)
    if op == "step":
        steps = tuple(int(s) for s in rng.integers(1, 4, x.ndim))
        big = np.zeros(tuple(n * s for n, s in zip(x.shape, steps)), x.dtype)
        sl = tuple(slice(None, None, s) for s in steps)
        big[sl] = x
        return big[sl]
    if op == "flip":
        rev = tuple(slice(None, None, -1) for _ in range(x.ndim))
        return np.ascontiguousarray(x[rev])[rev]
    if op == "readonly":
        y = x.copy()
        y.setflags(write=False)
        return y
    if op == "byteswap":
        if x.dtype.byteorder == "|" or x.dtype.kind == "O":
            return x
        return x.byteswap().view(x.dtype.newbyteorder())
    if op == "unaligned":
        if x.dtype.kind == "O" or x.dtype.itemsize == 1:
            return x
        buf = np.zeros(x.nbytes + 1, np.uint8)
        y = np.ndarray(x.shape, x.dtype, buffer=buf, offset=1)
        y[...] = x
        return y
    if op == "broadcast":
        if x.ndim == 0 or x.shape[0] == 0:
            return x
        return np.broadcast_to(x[:1], x.shape)
    if op == "transpose2":  # a transposed copy transposed back: F-ordered, non-default strides
        return np.ascontiguousarray(x.T).T
    raise AssertionError(op)


def build_frame(spec: FrameSpec) -> np.ndarray:
    dt = np.dtype(spec.dtype)
    with warnings.catch_warnings():  # NumPy's cast warnings while building extremes are not egocomp's
        warnings.simplefilter("ignore")
        x = np.asarray(_values(dt, tuple(spec.shape), spec.pattern, spec.seed, spec.motion), dtype=dt)
    assert x.dtype == dt and x.shape == tuple(spec.shape), (x.dtype, x.shape, spec)
    for op in spec.layout:
        x = _apply_layout(x, op, spec.seed)
    return x


def shapes(max_side: int = 40) -> st.SearchStrategy[tuple]:
    side = st.integers(0, max_side)
    return st.one_of(
        st.tuples(side, side),
        st.tuples(st.integers(16, max_side), st.integers(16, max_side)),
        st.tuples(st.integers(16, max_side), st.integers(16, max_side)),
        st.tuples(st.just(1), st.integers(0, 64)),
        st.tuples(st.integers(0, 64), st.just(1)),
        st.tuples(st.integers(0, 12), st.integers(0, 12), st.integers(0, 4)),
        st.tuples(st.integers(0, 64)),
        st.just(()),
    )


layouts = st.lists(st.sampled_from(LAYOUTS), max_size=3).map(tuple)
motions = st.one_of(st.none(), st.tuples(st.floats(-20, 20), st.integers(-4, 4), st.integers(-4, 4)))


@st.composite
def frame_specs(draw, dtypes, shape=None):
    return FrameSpec(
        draw(st.sampled_from(dtypes)),
        draw(shapes()) if shape is None else shape,
        draw(st.sampled_from(PATTERNS)),
        draw(st.integers(0, 2**32 - 1)),
        draw(layouts),
    )


@st.composite
def frame_pairs(draw, dtypes):
    """Mostly the same scene before and after a small motion, sometimes unrelated frames."""
    prev = draw(frame_specs(dtypes))
    how = draw(st.sampled_from(["moved", "moved", "moved", "same", "independent", "other"]))
    if how == "moved":
        curr = dataclasses.replace(prev, layout=draw(layouts), motion=draw(motions))
    elif how == "same":
        curr = dataclasses.replace(prev, layout=draw(layouts))
    elif how == "independent":
        curr = dataclasses.replace(draw(frame_specs(dtypes)), dtype=prev.dtype, shape=prev.shape)
    else:
        curr = draw(frame_specs(dtypes))
    return prev, curr


# --- masks -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MaskSpec:
    """kind: good (bool of the frame's shape, True with probability p), wrong_shape, wrong_dtype,
    list (nested lists of bool), scalar; then ``layout`` operations."""

    kind: str
    p: float
    seed: int
    layout: tuple = ()
    dtype: str = "bool"


def build_mask(spec: MaskSpec | None, shape: tuple) -> object:
    if spec is None:
        return None
    rng = np.random.default_rng([spec.seed, 3])
    if spec.kind == "scalar":
        return True
    if spec.kind == "wrong_shape":
        shape = tuple(n + 1 for n in shape) if shape else (2, 2)
    m = rng.random(shape) < spec.p
    if spec.kind == "list":
        return m.tolist()
    if spec.kind == "wrong_dtype":
        m = m.astype(spec.dtype)
    for op in spec.layout:
        m = _apply_layout(m, op, spec.seed)
    return m


mask_specs = st.one_of(
    st.none(),
    st.none(),
    st.builds(MaskSpec, st.just("good"), st.sampled_from([1.0, 0.97, 0.5, 0.0]), st.integers(0, 2**16), layouts),
    st.builds(MaskSpec, st.sampled_from(["wrong_shape", "list", "scalar"]), st.just(0.9), st.integers(0, 2**16)),
    st.builds(
        MaskSpec,
        st.just("wrong_dtype"),
        st.just(0.9),
        st.integers(0, 2**16),
        st.just(()),
        st.sampled_from(["uint8", "int64", "float64", "complex128", "object"]),
    ),
)


# --- configs -----------------------------------------------------------------------------------


def _big(*values: int) -> st.SearchStrategy[int]:
    return st.sampled_from(values)


VALID_FIELDS = {
    "depth_kind": st.sampled_from(["auto", "disparity", "range"]),
    "denoise": st.booleans(),
    "ground_removal": st.booleans(),
    "ground_tolerance": st.floats(0, 1e3),
    "kind": st.sampled_from(["type2", "type1"]),
    "alpha": st.floats(1, 1e3, exclude_min=True) | st.integers(2, 10),
    "shape_left": st.floats(0, 1e3, exclude_min=True),
    "shape_right": st.floats(0, 1e3, exclude_min=True),
    "min_prominence": st.floats(0, 1, exclude_max=True),
    "min_separation": st.integers(1, 300) | _big(2**31, 2**63 - 1),
    "min_area": st.integers(1, 400) | _big(2**32, 2**63 - 1),
    "wavelet": st.sampled_from(["haar", "db1", "db2", "db3", "db4"]),
    "level": st.sampled_from([1, 1, 2, 2, 2, 3, 4, 5, 8]),
    "mode": st.sampled_from(["zero", "constant", "symmetric", "reflect", "periodization"]),
    "feature_input": st.sampled_from(["mask", "levels"]),
    "point_sets": st.sampled_from(["level", "subband"]),
    "margin": st.integers(0, 40) | _big(2**31, 2**63 - 1),
    "rel_threshold": st.floats(0, 1, exclude_max=True),
    "max_axis_ratio": st.floats(0, 1),
    "centre_rotations": st.booleans(),
    "min_baseline": st.floats(0, 1e6),
    "gate_level": st.floats(0, 1e6),
    "gate_area": st.floats(0, 1),
    "gate_distance": st.floats(0, 1e6),
    "rejection": st.sampled_from(["median", "type2", "type1", "none"]),
    "rejection_bins": st.integers(3, 65536),
    "refine": st.booleans(),
    "refine_pyramid": st.integers(1, 8),
    "refine_iterations": st.integers(1, 1000),
    "parallel_threshold": st.integers(1, 8) | _big(2**63 - 1),
}
config_kwargs = st.fixed_dictionaries({}, optional=VALID_FIELDS)

_NUM = (
    "ground_tolerance",
    "alpha",
    "shape_left",
    "shape_right",
    "min_prominence",
    "rel_threshold",
    "max_axis_ratio",
    "min_baseline",
    "gate_level",
    "gate_area",
    "gate_distance",
)
_INT = (
    "min_separation",
    "min_area",
    "level",
    "margin",
    "rejection_bins",
    "parallel_threshold",
    "refine_pyramid",
    "refine_iterations",
)
_BOOL = ("denoise", "ground_removal", "centre_rotations", "refine")
_CHOICE = ("depth_kind", "kind", "wavelet", "mode", "feature_input", "point_sets", "rejection")
_OUT_OF_RANGE = {
    "ground_tolerance": [-1e-9, -1.0],
    "alpha": [1, 1.0, 0.5, -3.0, 0.0],
    "shape_left": [0.0, -1.0, 0],
    "shape_right": [0.0, -1e-300],
    "min_prominence": [1.0, -0.1, 2],
    "rel_threshold": [1.0, -0.5],
    "max_axis_ratio": [1.5, -0.1],
    "min_baseline": [-0.1],
    "gate_level": [-1.0],
    "gate_area": [1.01, -0.1],
    "gate_distance": [-0.1],
    "min_separation": [0, -1],
    "min_area": [0, -5],
    "level": [0, 9, -1, 100],
    "margin": [-1],
    "rejection_bins": [2, 0, 65537],
    "parallel_threshold": [0, -2],
    "refine_pyramid": [0, 9],
    "refine_iterations": [0, 1001],
}


def _bad_values(field: str) -> list:
    if field in _NUM:
        return [math.nan, math.inf, -math.inf, "2", None, True, [1.0], *_OUT_OF_RANGE[field]]
    if field in _INT:
        return [1.5, 2.0, "3", None, True, math.nan, [2], *_OUT_OF_RANGE[field]]
    if field in _BOOL:
        return ["yes", 1, 0, None, 1.0, "False"]
    return ["", "x", None, 1, "HAAR" if field == "wavelet" else "Type2", b"haar"]


bad_config = st.sampled_from(sorted(_OUT_OF_RANGE) + list(_BOOL) + list(_CHOICE)).flatmap(
    lambda f: st.tuples(st.just(f), st.sampled_from(_bad_values(f)))
)


# --- outcomes ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Problem:
    """A bad argument: the exceptions it may raise, the names its message may give, and whether
    an exception is required (False: a valid result is also within the contract)."""

    types: tuple
    names: tuple
    required: bool = True


def outcome(fn, *args, **kwargs):
    """("ok", result) or ("err", type, message) for TypeError/ValueError; any other exception
    (InternalError, a warning turned into an error, ...) propagates and fails the test."""
    try:
        return ("ok", fn(*args, **kwargs))
    except (TypeError, ValueError) as e:
        return ("err", type(e), str(e))


def check_outcome(out, problems: list[Problem], names: bool = False) -> bool:
    """True if ``out`` is a result (which the caller then validates)."""
    required = [p for p in problems if p.required]
    if out[0] == "ok":
        assert not required, f"accepted an invalid argument, expected {required}"
        return True
    _, etype, msg = out
    assert problems, f"raised {etype.__name__}({msg!r}) for valid arguments"
    matching = [p for p in problems if issubclass(etype, p.types)]
    assert matching, f"raised {etype.__name__}({msg!r}), expected one of {problems}"
    if names:
        wanted = sorted({n for p in matching for n in p.names})
        assert any(n in msg for n in wanted), f"{etype.__name__}({msg!r}) names none of {wanted}"
    return False


def frame_problems(x: object, name: str, level: int | None, dtype_class=depth_dtype_class) -> list[Problem]:
    if not isinstance(x, np.ndarray):
        return [Problem((TypeError,), (name,))]
    probs = []
    cls = dtype_class(x.dtype)
    if cls == "refused":
        probs.append(Problem((TypeError,), (name,)))
    elif cls == "other":
        probs.append(Problem((TypeError, ValueError), (name,), required=False))
    if x.ndim != 2:
        probs.append(Problem((ValueError,), (name,)))
    elif x.size == 0:
        probs.append(Problem((ValueError,), (name,)))
    elif level is not None and min(x.shape) < 2**level:
        probs.append(Problem((ValueError,), (name,)))
    elif x.size > MAX_PIXELS:
        probs.append(Problem((ValueError,), (name,)))
    return probs


def mask_problems(m: object, name: str, shape: tuple) -> list[Problem]:
    if m is None:
        return []
    if isinstance(m, list):  # not an ndarray: refusing or converting are both within the contract
        return [Problem((TypeError, ValueError), (name,), required=False)]
    if not isinstance(m, np.ndarray):
        return [Problem((TypeError, ValueError), (name,))]
    if m.dtype != np.bool_:
        return [Problem((TypeError,), (name,))]
    if m.shape != shape:
        return [Problem((ValueError,), (name,))]
    return []


def pair_problems(a: np.ndarray, b: np.ndarray, names: tuple) -> list[Problem]:
    """Two frames each valid on its own: different shapes must be refused; different dtypes
    (byte order aside) may be."""
    if a.shape != b.shape:
        return [Problem((ValueError,), names)]
    if a.dtype.newbyteorder("=") != b.dtype.newbyteorder("="):
        return [Problem((ValueError,), names, required=False)]
    return []


def check_motion(m: object, shape: tuple) -> None:
    assert type(m) is Motion, type(m)
    assert m.shape == tuple(shape), (m.shape, shape)
    assert type(m.ok) is bool
    for f in ("n_objects", "n_estimates", "n_inliers"):
        assert isinstance(getattr(m, f), int) and getattr(m, f) >= 0, m
    assert isinstance(m.reason, str), m
    if m.ok:
        assert all(math.isfinite(v) for v in (m.rotation_deg, m.tx, m.ty)), m
        assert 0.0 <= m.confidence <= 1.0, m
    else:
        assert m.reason, m
        assert m.rotation_deg == 0 and m.tx == 0 and m.ty == 0, m


def snapshot(*arrays):
    return [a.copy() if isinstance(a, np.ndarray) else a for a in arrays]


def assert_unchanged(before, after):
    for b, a in zip(before, after):
        if isinstance(b, np.ndarray):
            if b.dtype.kind == "O":
                assert [repr(v) for v in b.flat] == [repr(v) for v in a.flat], "an input array was modified"
            else:
                assert np.array_equal(b, a, equal_nan=b.dtype.kind in "fc"), "an input array was modified"


def same(out_a, out_b) -> None:
    """Two outcomes equal: the same result exactly, or the same exception type."""
    assert out_a[0] == out_b[0], (out_a, out_b)
    if out_a[0] == "err":
        assert out_a[1] is out_b[1], (out_a, out_b)
    else:
        assert_equal_results(out_a[1], out_b[1])


def assert_equal_results(a, b) -> None:
    if isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape, (a, b)
        assert np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"), (a, b)
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b), (a, b)
        for x, y in zip(a, b):
            assert_equal_results(x, y)
    elif dataclasses.is_dataclass(a):
        assert type(a) is type(b)
        for f in dataclasses.fields(a):
            assert_equal_results(getattr(a, f.name), getattr(b, f.name))
    elif isinstance(a, float) and math.isnan(a):
        assert isinstance(b, float) and math.isnan(b), (a, b)
    else:
        assert a == b, (a, b)


def make_config(kwargs: dict) -> EstimatorConfig:
    return EstimatorConfig(**kwargs)


# --- estimate_motion ---------------------------------------------------------------------------


def _estimate_motion_case(prev_spec, curr_spec, pm_spec, cm_spec, kwargs, names):
    cfg = make_config(kwargs)
    prev, curr = build_frame(prev_spec), build_frame(curr_spec)
    pm = build_mask(pm_spec, np.shape(prev))
    cm = build_mask(cm_spec, np.shape(curr))
    probs = frame_problems(prev, "prev_depth", cfg.level) + frame_problems(curr, "curr_depth", cfg.level)
    if not [p for p in probs if p.required]:
        probs += pair_problems(prev, curr, ("prev_depth", "curr_depth"))
    probs += mask_problems(pm, "prev_mask", np.shape(prev)) + mask_problems(cm, "curr_mask", np.shape(curr))
    before = snapshot(prev, curr, pm, cm)
    out = outcome(egocomp.estimate_motion, prev, curr, config=cfg, prev_mask=pm, curr_mask=cm)
    assert_unchanged(before, [prev, curr, pm, cm])
    if check_outcome(out, probs, names=names):
        check_motion(out[1], prev.shape)
        again = outcome(egocomp.estimate_motion, prev, curr, config=cfg, prev_mask=pm, curr_mask=cm)
        same(out, again)  # deterministic


@pytest.mark.parametrize("group", sorted(GROUPS))
@settings(BASE, max_examples=MANY)
@given(data=st.data())
def test_estimate_motion_contract(group, data):
    prev, curr = data.draw(frame_pairs(GROUPS[group]), "frames")
    _estimate_motion_case(
        prev,
        curr,
        data.draw(mask_specs, "prev_mask"),
        data.draw(mask_specs, "curr_mask"),
        data.draw(config_kwargs, "config"),
        names=False,
    )


@pytest.mark.parametrize("group", sorted(GROUPS))
@settings(BASE, max_examples=SOME)
@given(data=st.data())
def test_estimate_motion_errors_name_the_argument(group, data):
    prev, curr = data.draw(frame_pairs(GROUPS[group]), "frames")
    _estimate_motion_case(
        prev,
        curr,
        data.draw(mask_specs, "prev_mask"),
        data.draw(mask_specs, "curr_mask"),
        data.draw(config_kwargs, "config"),
        names=True,
    )


@pytest.mark.parametrize("group", sorted(GROUPS))
@settings(BASE, max_examples=SOME)
@given(data=st.data())
def test_estimate_motion_layout_invariance(group, data):
    """Strided, reversed, Fortran, read-only, unaligned, broadcast and byte-swapped frames and masks
    give exactly the result of their C-contiguous native copies."""
    prev_spec, curr_spec = data.draw(frame_pairs(GROUPS[group]), "frames")
    shape = prev_spec.shape
    if len(shape) == 2:
        curr_spec = dataclasses.replace(curr_spec, shape=shape)
    prev, curr = build_frame(prev_spec), build_frame(curr_spec)
    good_masks = st.none() | st.builds(
        MaskSpec, st.just("good"), st.sampled_from([1.0, 0.9, 0.5]), st.integers(0, 99), layouts
    )
    pm = build_mask(data.draw(good_masks, "prev_mask"), prev.shape)
    cm = build_mask(data.draw(good_masks, "curr_mask"), curr.shape)
    cfg = make_config(data.draw(config_kwargs, "config"))
    ref = [None if a is None else native_copy(a) for a in (prev, curr, pm, cm)]
    same(
        outcome(egocomp.estimate_motion, prev, curr, config=cfg, prev_mask=pm, curr_mask=cm),
        outcome(egocomp.estimate_motion, *ref[:2], config=cfg, prev_mask=ref[2], curr_mask=ref[3]),
    )


def test_estimate_motion_layout_invariance_big_endian_scene():
    """A fixed, estimable scene: every layout gives the same, ok, motion."""
    spec = FrameSpec("uint16", (40, 40), "scene", 3)
    prev = build_frame(spec)
    curr = build_frame(dataclasses.replace(spec, motion=(4.0, 1, -2)))
    want = egocomp.estimate_motion(prev, curr)
    check_motion(want, prev.shape)
    for op in LAYOUTS:
        got = egocomp.estimate_motion(_apply_layout(prev, op, 0), _apply_layout(curr, op, 1))
        assert got == want, op


# --- masks given as bool arrays holding bytes other than 0 and 1 -----------------------------


@settings(BASE, max_examples=FEW)
@given(
    spec=frame_specs(("uint8", "uint16", "float32"), shape=(32, 32)),
    curr_motion=motions,
    byte=st.sampled_from([2, 3, 128, 255]),
    p=st.sampled_from([1.0, 0.9]),
    seed=st.integers(0, 99),
)
def test_masks_are_read_as_numpy_reads_bool(spec, curr_motion, byte, p, seed):
    """NumPy reads any non-zero byte of a bool array as True (``np.frombuffer(b, bool)``,
    ``u8.view(bool)``); the masks must mean what NumPy says they hold."""
    prev = build_frame(spec)
    curr = build_frame(dataclasses.replace(spec, motion=curr_motion))
    truth = np.random.default_rng(seed).random(prev.shape) < p
    raw = (truth * np.uint8(byte)).view(np.bool_)
    assert np.array_equal(raw, truth)  # NumPy's reading
    same(
        outcome(egocomp.estimate_motion, prev, curr, prev_mask=raw, curr_mask=raw),
        outcome(egocomp.estimate_motion, prev, curr, prev_mask=truth, curr_mask=truth),
    )
    same(outcome(egocomp.segment, prev, mask=raw), outcome(egocomp.segment, prev, mask=truth))


# --- segment -----------------------------------------------------------------------------------


def check_segmentation(s, x: np.ndarray, mask, cfg: EstimatorConfig) -> None:
    assert type(s) is egocomp.Segmentation
    h, w = x.shape
    assert s.levels.shape == (h, w) and s.levels.dtype == np.uint8
    assert s.valid.shape == (h, w) and s.valid.dtype == np.bool_
    assert s.labels.shape == (h, w) and s.labels.dtype == np.int32
    assert s.curve.shape == (256,) and s.curve.dtype == np.float64
    assert s.thresholds.dtype == np.int64 and s.thresholds.ndim == 1
    assert np.all(np.diff(s.thresholds) > 0) and np.all((s.thresholds > 0) & (s.thresholds < 255))
    assert not np.any(s.levels[~s.valid]), "levels must be 0 where invalid"
    assert not np.any(s.labels[~s.valid]), "an invalid pixel is part of an object"
    ref = native_copy(x)
    if ref.dtype.kind == "f":
        invalid = ~np.isfinite(ref)
    else:
        invalid = ref == 0
    assert not np.any(s.valid & invalid), "an invalid input pixel (0 / NaN / inf) is valid"
    if mask is not None:
        assert not np.any(s.valid & ~np.asarray(mask)), "a masked pixel is valid"
    labels = [o.label for o in s.objects]
    assert sorted(labels) == list(range(1, len(labels) + 1))
    assert int(s.labels.max(initial=0)) == len(labels)
    for o in s.objects:
        assert type(o) is egocomp.SegmentedObject and type(o.complete) is bool
        assert o.area == int(np.count_nonzero(s.labels == o.label)) and o.area >= cfg.min_area
        r0, c0, r1, c1 = o.bbox
        assert 0 <= r0 < r1 <= h and 0 <= c0 < c1 <= w, o
        assert c0 - 0.5 <= o.centroid[0] <= c1 - 0.5 and r0 - 0.5 <= o.centroid[1] <= r1 - 0.5, o
        assert 1 <= o.band <= len(s.thresholds) and math.isfinite(o.mean_level), o


def _segment_case(spec, m_spec, kwargs, names, level_rule=False):
    cfg = make_config(kwargs)
    x = build_frame(spec)
    m = build_mask(m_spec, np.shape(x))
    # Whether segment refuses frames smaller than 2**level is pinned by its own test below.
    probs = frame_problems(x, "depth", None) + mask_problems(m, "mask", np.shape(x))
    if isinstance(x, np.ndarray) and x.ndim == 2 and 0 < x.size and min(x.shape) < 2**cfg.level:
        probs.append(Problem((ValueError,), ("depth",), required=level_rule))
    before = snapshot(x, m)
    out = outcome(egocomp.segment, x, config=cfg, mask=m)
    assert_unchanged(before, [x, m])
    if check_outcome(out, probs, names=names):
        check_segmentation(out[1], x, m, cfg)


@pytest.mark.parametrize("group", sorted(GROUPS))
@settings(BASE, max_examples=SOME)
@given(m=mask_specs, kwargs=config_kwargs, data=st.data())
def test_segment_contract(group, m, kwargs, data):
    _segment_case(data.draw(frame_specs(GROUPS[group]), "depth"), m, kwargs, names=False)


@pytest.mark.parametrize("group", sorted(GROUPS))
@settings(BASE, max_examples=SOME)
@given(m=mask_specs, kwargs=config_kwargs, data=st.data())
def test_segment_errors_name_the_argument(group, m, kwargs, data):
    _segment_case(data.draw(frame_specs(GROUPS[group]), "depth"), m, kwargs, names=True)


@settings(BASE, max_examples=FEW)
@given(
    h=st.integers(1, 20),
    w=st.integers(1, 20),
    level=st.integers(1, 5),
    dtype=st.sampled_from(["uint8", "uint16", "float32"]),
    seed=st.integers(0, 99),
)
def test_segment_refuses_frames_smaller_than_the_decomposition(h, w, level, dtype, seed):
    """The contract's depth-frame rule: smaller than 2**config.level in either dimension ->
    ValueError naming the frame (as estimate_motion does)."""
    x = build_frame(FrameSpec(dtype, (h, w), "scene", seed))
    cfg = EstimatorConfig(level=level)
    probs = [Problem((ValueError,), ("depth",))] if min(h, w) < 2**level else []
    out = outcome(egocomp.segment, x, config=cfg)
    if check_outcome(out, probs, names=True):
        check_segmentation(out[1], x, None, cfg)


@pytest.mark.parametrize("group", sorted(GROUPS))
@settings(BASE, max_examples=SOME)
@given(m=mask_specs, kwargs=config_kwargs, data=st.data())
def test_segment_layout_invariance(group, m, kwargs, data):
    x = build_frame(data.draw(frame_specs(GROUPS[group]), "depth"))
    mask = build_mask(m, np.shape(x)) if m is not None and m.kind == "good" else None
    cfg = make_config(kwargs)
    same(
        outcome(egocomp.segment, x, config=cfg, mask=mask),
        outcome(egocomp.segment, native_copy(x), config=cfg, mask=None if mask is None else native_copy(mask)),
    )


# --- estimate_sequence -------------------------------------------------------------------------


@st.composite
def sequences(draw, dtypes):
    first = draw(frame_specs(dtypes))
    n = draw(st.integers(0, 5))
    specs = [first]
    for _ in range(n - 1):
        how = draw(st.sampled_from(["moved"] * 6 + ["other"]))
        specs.append(
            dataclasses.replace(first, layout=draw(layouts), motion=draw(motions))
            if how == "moved"
            else draw(frame_specs(dtypes))
        )
    return specs[:n]


def _sequence_case(specs, kwargs, container, names):
    cfg = make_config(kwargs)
    frames = [build_frame(s) for s in specs]
    probs = []
    for f in frames:
        # A lone frame is never estimated; that it is refused when too small is pinned separately.
        level = cfg.level if len(frames) >= 2 else None
        probs += [dataclasses.replace(p, names=("depth_frames",)) for p in frame_problems(f, "", level)]
        if level is None and f.ndim == 2 and f.size and min(f.shape) < 2**cfg.level:
            probs.append(Problem((ValueError,), ("depth_frames",), required=False))
    if not [p for p in probs if p.required]:
        for f in frames[1:]:
            probs += pair_problems(frames[0], f, ("depth_frames",))
    arg = container(frames)
    out = outcome(egocomp.estimate_sequence, arg, config=cfg)
    if check_outcome(out, probs, names=names):
        ms = out[1]
        assert type(ms) is list and len(ms) == max(0, len(frames) - 1), ms
        for k, m in enumerate(ms):
            check_motion(m, frames[0].shape)
            pair = outcome(egocomp.estimate_motion, frames[k], frames[k + 1], config=cfg)
            same(("ok", m), pair)  # identical to the pairwise estimate, in parallel or not


CONTAINERS = {"list": list, "tuple": tuple}


@pytest.mark.parametrize("group", sorted(GROUPS))
@settings(BASE, max_examples=SOME)
@given(kwargs=config_kwargs, container=st.sampled_from(sorted(CONTAINERS)), data=st.data())
def test_estimate_sequence_contract(group, kwargs, container, data):
    specs = data.draw(sequences(GROUPS[group]), "depth_frames")
    _sequence_case(specs, kwargs, CONTAINERS[container], names=False)


@settings(BASE, max_examples=SOME)
@given(specs=sequences(GROUPS["established"]), kwargs=config_kwargs)
def test_estimate_sequence_errors_name_the_argument(specs, kwargs):
    _sequence_case(specs, kwargs, list, names=True)


def test_estimate_sequence_refuses_a_lone_frame_too_small_for_the_config():
    """The depth-frame rules hold for every frame of a sequence, even when there is no pair."""
    with pytest.raises(ValueError, match="depth_frames"):
        egocomp.estimate_sequence([np.ones((2, 40), np.uint8)], config=EstimatorConfig(level=2))


@pytest.mark.parametrize("arg", [5, None, 3.0, object()], ids=["int", "None", "float", "object"])
def test_estimate_sequence_refuses_a_non_sequence_naming_it(arg):
    with pytest.raises(TypeError, match="depth_frames"):
        egocomp.estimate_sequence(arg)


# --- the config argument -----------------------------------------------------------------------


@pytest.mark.parametrize("config", ["type2", 0, {"alpha": 2.0}, EstimatorConfig], ids=["str", "zero", "dict", "class"])
@pytest.mark.parametrize("fn", ["estimate_motion", "segment", "estimate_sequence", "Stabilizer"])
def test_a_config_that_is_not_an_estimator_config_is_a_type_error(fn, config):
    x = build_frame(FrameSpec("uint8", (16, 16), "scene", 1))
    call = {
        "estimate_motion": lambda: egocomp.estimate_motion(x, x, config=config),
        "segment": lambda: egocomp.segment(x, config=config),
        "estimate_sequence": lambda: egocomp.estimate_sequence([x, x], config=config),
        "Stabilizer": lambda: [egocomp.Stabilizer(config).process(x) for _ in range(2)],
    }[fn]
    with pytest.raises(TypeError, match="config"):
        call()


# --- EstimatorConfig ---------------------------------------------------------------------------

SMALL_SCENE = build_frame(FrameSpec("uint8", (32, 32), "scene", 5))
SMALL_MOVED = build_frame(FrameSpec("uint8", (32, 32), "scene", 5, motion=(3.0, 1, 1)))


@settings(BASE, max_examples=SOME)
@given(kwargs=config_kwargs)
def test_valid_configs_construct_and_run(kwargs):
    cfg = EstimatorConfig(**kwargs)
    for k, v in kwargs.items():
        assert getattr(cfg, k) == v
    assert cfg == EstimatorConfig(**kwargs) and hash(cfg) == hash(EstimatorConfig(**kwargs))
    assert cfg.replace() == cfg
    out = outcome(egocomp.estimate_motion, SMALL_SCENE, SMALL_MOVED, config=cfg)
    probs = frame_problems(SMALL_SCENE, "prev_depth", cfg.level) + frame_problems(SMALL_MOVED, "curr_depth", cfg.level)
    if check_outcome(out, probs):
        check_motion(out[1], SMALL_SCENE.shape)


@settings(BASE, max_examples=SOME)
@given(base=config_kwargs, bad=bad_config)
def test_invalid_configs_raise_naming_the_field(base, bad):
    field, value = bad
    kwargs = {**base, field: value}
    out = outcome(EstimatorConfig, **kwargs)
    assert out[0] == "err", f"EstimatorConfig({field}={value!r}) was accepted"
    check_outcome(out, [Problem((TypeError, ValueError), (field,))], names=True)
    ok = EstimatorConfig(**base)
    assert outcome(ok.replace, **{field: value})[0] == "err"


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


@settings(BASE, max_examples=MANY)
@given(field=st.sampled_from([f.name for f in dataclasses.fields(EstimatorConfig)]), value=ANYTHING)
def test_any_field_value_is_refused_at_construction_or_works(field, value):
    """Construction validates every field: a value it accepts (huge integers, NumPy scalars, ...)
    must also work in the core; one it does not must be TypeError/ValueError naming the field.
    (Not an OverflowError at construction or at the first estimate.)"""
    out = outcome(EstimatorConfig, **{field: value})
    if not check_outcome(out, [Problem((TypeError, ValueError), (field,), required=False)], names=True):
        return
    cfg = out[1]
    probs = frame_problems(SMALL_SCENE, "prev_depth", cfg.level if isinstance(cfg.level, int) else 2)
    for fn, args in (
        (egocomp.estimate_motion, (SMALL_SCENE, SMALL_MOVED)),
        (egocomp.segment, (SMALL_SCENE,)),
        (egocomp.estimate_sequence, ([SMALL_SCENE, SMALL_MOVED, SMALL_SCENE],)),
    ):
        res = outcome(fn, *args, config=cfg)
        check_outcome(res, probs if fn is not egocomp.segment else [], names=True)


def test_unknown_config_field_is_a_type_error_naming_it():
    with pytest.raises(TypeError, match="alhpa"):
        EstimatorConfig(alhpa=2.0)


# --- compensate --------------------------------------------------------------------------------


@dataclass(frozen=True)
class MotionSpec:
    """rotation/tx/ty values (any floats, or a non-number), shape: "image", "none" (0, 0) or a
    wrong one."""

    rotation_deg: object
    tx: object
    ty: object
    shape: str


FLOATS = st.one_of(
    st.floats(-30, 30),
    st.floats(-30, 30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 90.0, 180.0, -270.0, 1e300, 1e-300, 2**53]),
    st.sampled_from(["1", None]),
)
motion_specs = st.builds(
    MotionSpec, FLOATS, FLOATS, FLOATS, st.sampled_from(["image", "image", "none", "wrong", "bad3"])
)


def build_motion(spec: MotionSpec, shape: tuple) -> Motion:
    s = {"image": tuple(shape[:2]), "none": (0, 0), "wrong": (shape[0] + 1, 7) if shape else (3, 3), "bad3": (1, 2, 3)}[
        spec.shape
    ]
    return Motion(spec.rotation_deg, spec.tx, spec.ty, shape=s)


fills = st.one_of(
    st.integers(-1000, 70000),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, True, np.float32(3.5), np.uint8(7), 10**400, "x", None, [1.0]]),
)


def _compensate_case(img_spec, mspec, border, interpolation, fill, names):
    image = build_frame(img_spec)
    motion = build_motion(mspec, np.shape(image))
    probs = []
    values = (motion.rotation_deg, motion.tx, motion.ty)
    if any(isinstance(v, (str, type(None))) for v in values):
        probs.append(Problem((TypeError, ValueError), ("motion",)))
    elif any(isinstance(v, int) and abs(v) > 2**1000 for v in values):
        probs.append(Problem((TypeError, ValueError), ("motion",), required=False))
    elif not all(math.isfinite(v) for v in values):  # refusing a NaN/inf motion is within the contract
        probs.append(Problem((ValueError,), ("motion",), required=False))
    if isinstance(image, np.ndarray):
        dt = image.dtype.newbyteorder("=") if image.dtype.byteorder not in "|=" else image.dtype
        if dt.name not in COMPENSATE_DTYPES:
            probs.append(Problem((TypeError,), ("image",)))
        if image.ndim not in (2, 3):
            probs.append(Problem((ValueError,), ("image",)))
        elif image.size == 0:  # refusing an empty image, as empty frames are, is within the contract
            probs.append(Problem((ValueError,), ("image",), required=False))
        if image.ndim in (2, 3) and motion.shape not in ((0, 0), image.shape[:2]):
            probs.append(Problem((ValueError,), ("motion",)))
    if border not in ("constant", "replicate", "reflect"):
        probs.append(Problem((ValueError,), ("border",)))
    if interpolation not in ("bilinear", "nearest"):
        probs.append(Problem((ValueError,), ("interpolation",)))
    if isinstance(fill, (str, list, type(None))):
        probs.append(Problem((TypeError, ValueError), ("fill",)))
    elif isinstance(fill, (bool, np.bool_)) or (isinstance(fill, int) and abs(fill) > 2**1000):
        probs.append(Problem((TypeError, ValueError), ("fill",), required=False))
    before = snapshot(image)
    out = outcome(egocomp.compensate, image, motion, border=border, fill=fill, interpolation=interpolation)
    assert_unchanged(before, [image])
    if check_outcome(out, probs, names=names):
        res = out[1]
        assert isinstance(res, np.ndarray) and res.shape == image.shape, (res.shape, image.shape)
        assert res.dtype in (image.dtype, image.dtype.newbyteorder("=")), (res.dtype, image.dtype)
        assert res is not image and not np.shares_memory(res, image)
        finite = all(math.isfinite(v) for v in values)
        if motion.rotation_deg == 0 and motion.tx == 0 and motion.ty == 0:
            assert np.array_equal(res, image, equal_nan=True), "the identity must not change the image"
        if (
            finite
            and border == "constant"
            and image.size
            and isinstance(fill, (int, np.integer))
            and res.dtype.kind in "ui"
            and (abs(motion.tx) > 1e4 or abs(motion.ty) > 1e4)
            and abs(motion.tx) < 1e15
            and abs(motion.ty) < 1e15
        ):
            info = np.iinfo(res.dtype)
            assert np.all(res == min(max(int(fill), info.min), info.max)), "fill must be saturated"


image_specs = st.builds(
    FrameSpec,
    st.sampled_from(COMPENSATE_DTYPES * 3 + ESTABLISHED + NEW_INT + REFUSED),
    shapes(24),
    st.sampled_from(PATTERNS),
    st.integers(0, 2**32 - 1),
    layouts,
)
borders = st.sampled_from(["constant", "constant", "replicate", "reflect", "wrap", "", "CONSTANT"])
interpolations = st.sampled_from(["bilinear", "bilinear", "nearest", "cubic", ""])


@settings(BASE, max_examples=MANY)
@given(img=image_specs, m=motion_specs, border=borders, interpolation=interpolations, fill=fills)
def test_compensate_contract(img, m, border, interpolation, fill):
    _compensate_case(img, m, border, interpolation, fill, names=False)


@settings(BASE, max_examples=SOME)
@given(img=image_specs, m=motion_specs, border=borders, interpolation=interpolations, fill=fills)
def test_compensate_errors_name_the_argument(img, m, border, interpolation, fill):
    _compensate_case(img, m, border, interpolation, fill, names=True)


@settings(BASE, max_examples=SOME)
@given(
    img=image_specs,
    m=motion_specs,
    border=borders,
    interpolation=interpolations,
    fill=st.floats(-1e3, 1e5) | st.integers(-5, 300),
)
def test_compensate_layout_invariance(img, m, border, interpolation, fill):
    image = build_frame(img)
    motion = build_motion(m, np.shape(image))
    same(
        outcome(egocomp.compensate, image, motion, border=border, fill=fill, interpolation=interpolation),
        outcome(egocomp.compensate, native_copy(image), motion, border=border, fill=fill, interpolation=interpolation),
    )


@pytest.mark.parametrize(
    "motion", ["not a motion", None, (0.0, 1.0, 2.0), np.eye(2, 3)], ids=["str", "None", "tuple", "matrix"]
)
def test_compensate_refuses_a_non_motion_naming_it(motion):
    with pytest.raises(TypeError, match="motion"):
        egocomp.compensate(np.zeros((4, 4), np.uint8), motion)


@pytest.mark.parametrize("image", [[[1, 2], [3, 4]], None, 3.0], ids=["list", "None", "float"])
def test_compensate_refuses_a_non_array_naming_it(image):
    with pytest.raises(TypeError, match="image"):
        egocomp.compensate(image, Motion())


@pytest.mark.parametrize(
    "fill", [10**400, -(10**400), "x", None, [1.0], 1j], ids=["huge", "-huge", "str", "None", "list", "complex"]
)
def test_compensate_refuses_a_fill_that_is_not_a_real_float_naming_it(fill):
    out = outcome(egocomp.compensate, np.zeros((4, 4), np.uint8), Motion(1.0, 2.0, 3.0), fill=fill)
    check_outcome(out, [Problem((TypeError, ValueError), ("fill",))], names=True)


HUGE = 10**400
HUGE_INT_CALLS = {
    # Python ints too large for a float or the core's integers: TypeError/ValueError naming the argument,
    # never OverflowError.
    "config-alpha": (lambda: EstimatorConfig(alpha=HUGE), "alpha"),
    "config-min_area": (lambda: egocomp.segment(SMALL_SCENE, config=EstimatorConfig(min_area=2**64)), "min_area"),
    "config-margin": (
        lambda: egocomp.estimate_motion(SMALL_SCENE, SMALL_MOVED, config=EstimatorConfig(margin=2**70)),
        "margin",
    ),
    "config-parallel_threshold": (
        lambda: egocomp.estimate_sequence([SMALL_SCENE, SMALL_MOVED], config=EstimatorConfig(parallel_threshold=2**70)),
        "parallel_threshold",
    ),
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
    "compensate-fill": (lambda: egocomp.compensate(np.zeros((4, 4), np.uint8), Motion(), fill=HUGE), "fill"),
}


@pytest.mark.parametrize("case", sorted(HUGE_INT_CALLS))
def test_huge_python_ints_are_value_or_type_errors(case):
    call, name = HUGE_INT_CALLS[case]
    check_outcome(outcome(call), [Problem((TypeError, ValueError), (name,))], names=True)


# --- Stabilizer --------------------------------------------------------------------------------


@settings(BASE, max_examples=FEW)
@given(specs=sequences(GROUPS["established"]), with_image=st.booleans(), kwargs=config_kwargs)
def test_stabilizer_contract(specs, with_image, kwargs):
    """Every frame, the first included, is validated as estimate_motion's frames are."""
    cfg = make_config(kwargs)
    stab = egocomp.Stabilizer(cfg)
    index = 0
    reference = None  # the frame the next one is estimated against: the first, then the last ok one
    for spec in specs:
        depth = build_frame(spec)
        image = build_frame(dataclasses.replace(spec, dtype="uint8")) if with_image else None
        probs = frame_problems(depth, "depth", cfg.level)
        if not [p for p in probs if p.required] and reference is not None:
            probs += pair_problems(reference, depth, ("depth",))
        if with_image and image.ndim not in (2, 3):
            probs.append(Problem((ValueError,), ("image",)))
        out = outcome(stab.process, depth, image)
        if check_outcome(out, probs):
            f = out[1]
            assert type(f) is egocomp.StabilizedFrame and f.index == index and type(f.ok) is bool
            check_motion(f.motion, depth.shape)
            assert f.cumulative.shape == depth.shape
            if with_image:
                assert f.image.shape == image.shape and f.image.dtype == image.dtype
            index += 1
            if reference is None or f.ok:
                reference = depth


# --- frames too large to allocate (NEW) ----------------------------------------------------------

HUGE_CASES = {
    # Zero-stride views: 2**28 + 2**14 pixels without the memory behind them.
    "estimate_motion-uint8": "x = big(np.uint8, (2**14 + 1, 2**14)); egocomp.estimate_motion(x, x)",
    "estimate_motion-1xN": "x = big(np.float32, (1, 2**28 + 1)); egocomp.estimate_motion(x, x)",
    "estimate_motion-int32": "x = big(np.int32, (2**14, 2**14 + 1)); egocomp.estimate_motion(x, x)",
    "segment-uint16": "x = big(np.uint16, (2**15, 2**13 + 1)); egocomp.segment(x)",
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


def test_huge_frames_are_refused_before_allocating():
    """NEW: a frame of more than 2**28 pixels is a ValueError naming it, raised at once (under a
    2 GiB address-space limit and a 20 s timeout, in subprocesses run side by side)."""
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
        want = HUGE_NAMES[name.split("-")[0]]
        if not (p.returncode == 0 and out.startswith("RAISED ValueError") and want in out):
            failures.append(f"{name}: rc={p.returncode} out={out.strip()[:200]!r} err={err.strip()[-300:]!r}")
    assert not failures, "\n".join(failures)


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
        "kind": st.sampled_from(["type1", "type2"]) | st.sampled_from(["type3", "", None]),
        "alpha": st.floats(1, 10, exclude_min=True) | st.sampled_from([1.0, 0.5, math.nan, math.inf, "2", 10**400]),
        "shape_left": st.floats(0, 10, exclude_min=True) | st.sampled_from([0.0, -1.0, math.nan, None]),
        "shape_right": st.floats(0, 10, exclude_min=True) | st.sampled_from([0.0, math.inf, "1", 10**400]),
    },
)


def _sweep_problems(kwargs: dict) -> list[Problem]:
    probs = []
    if kwargs.get("kind", "type2") not in ("type1", "type2"):
        probs.append(Problem((ValueError, TypeError), ("kind",)))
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
    out = outcome(egocomp.fuzziness_curve, big, kind=kind)
    probs = [Problem((ValueError,), ("hist",), required=False)] if total >= 2**63 or as_float else []
    if check_outcome(out, probs, names=True):
        want = egocomp.fuzziness_curve(h, kind=kind)
        got = out[1]
        assert np.array_equal(np.isnan(got), np.isnan(want))
        assert np.allclose(got[~np.isnan(got)], want[~np.isnan(want)], rtol=1e-9, atol=1e-12), (got, want)


curves = st.one_of(
    hnp.arrays(np.float64, st.integers(0, 300), elements=st.floats(allow_nan=True, allow_infinity=True)),
    hnp.arrays(np.float64, st.integers(0, 300), elements=st.integers(0, 5).map(float)),
    hnp.arrays(st.sampled_from([np.float32, np.int64, np.uint8, np.bool_]), st.integers(0, 50)),
)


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
