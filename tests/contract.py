"""The error contract's inputs and its checker, shared by the property tests and the fuzz target.

The contract (README, "The contract: bad input, failure and concurrency"): every public function
returns a valid result or raises ``TypeError`` or ``ValueError`` whose message names the bad
argument; never another exception (``InternalError`` is a panic caught at the boundary: a bug).
Any memory layout or byte order of an accepted array gives exactly the result of its C-contiguous
native copy.

Each input is a small *spec* (dtype, shape, value pattern, seed, layout, ...) that a builder here
turns into arrays with NumPy's seeded generator. ``tests/test_properties.py`` draws the specs with
the hypothesis strategies below; ``tests/fuzz/fuzz_estimate_motion.py`` decodes atheris's bytes
into the same specs. A failing spec rebuilds the same arrays::

    from contract import FrameSpec, build_frame
    x = build_frame(FrameSpec("uint16", (40, 40), "scene", 7, ("fortran",), motion=(5.0, 1, 2)))

The ``check_*`` functions take built inputs, call the function, and assert the contract: the
outcome is a valid result or an expected, named error, the inputs are unchanged, and the native
copies give the same outcome.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass

import egocomp
import numpy as np
from egocomp import EstimatorConfig, Motion
from hypothesis import strategies as st

# --- dtypes ------------------------------------------------------------------------------------

# Read as depth (README's first three rows); byte order does not matter.
ACCEPTED = ("uint8", "uint16", "float16", "float32", "float64")
NEW_INT = ("int8", "int16", "int32", "int64", "uint32", "uint64")  # range, 0 -> NaN
BIG_ENDIAN = (">u2", ">f2", ">f4", ">f8", ">i4")
REFUSED = ("bool", "complex64", "complex128", "object", "<U6", "|S6", "datetime64[s]", "timedelta64[ms]")
OTHER = ("longdouble",)  # the README says nothing: a result, TypeError or ValueError
DTYPES = ACCEPTED + NEW_INT + BIG_ENDIAN + REFUSED + OTHER
COMPENSATE_DTYPES = ("uint8", "uint16", "float32", "float64")
IMAGE_DTYPES = COMPENSATE_DTYPES + ("float16", "int32", ">u2", ">f4", "bool", "complex64")
MAX_PIXELS = 2**27  # the README's limit on a frame


def depth_dtype_class(dt: np.dtype) -> str:
    """accepted / refused / other, per the contract."""
    native = dt.newbyteorder("=") if dt.byteorder not in ("|", "=") else dt
    if native.kind in "fiu" and native.name in ACCEPTED + NEW_INT:
        return "accepted"
    if native.kind in "bcOUSMm":
        return "refused"
    return "other"


# --- frames ------------------------------------------------------------------------------------

# Scenes weigh most: they are the frames the pipeline runs to the end on. "bytes" takes the values
# from the spec's ``data`` (the fuzzer's own bytes).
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
    "bytes",
)
LAYOUTS = ("fortran", "step", "flip", "readonly", "byteswap", "unaligned", "broadcast", "transpose")


@dataclass(frozen=True)
class FrameSpec:
    """A frame: ``dtype`` and ``shape``, values by ``pattern`` from ``seed`` (or from ``data``), a
    scene moved by ``motion`` = (degrees, dx, dy) if given, then the ``layout`` operations in order."""

    dtype: str
    shape: tuple
    pattern: str
    seed: int
    layout: tuple = ()
    motion: tuple | None = None
    data: bytes = b""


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


def _from_bytes(dt: np.dtype, shape: tuple, data: bytes) -> np.ndarray:
    n = int(np.prod(shape, dtype=np.int64))
    if dt.kind in "OU":  # no raw form: one byte a value
        v = np.frombuffer(data[:n].ljust(n, b"\0"), np.uint8).reshape(shape)
        return v.astype(object) if dt.kind == "O" else v.astype(dt)
    size = n * dt.itemsize
    return np.frombuffer(data[:size].ljust(size, b"\0"), dt).reshape(shape).copy()


def _values(dt: np.dtype, spec: FrameSpec) -> np.ndarray:
    shape, pattern, seed, motion = tuple(spec.shape), spec.pattern, spec.seed, spec.motion
    if pattern == "bytes":
        return _from_bytes(dt, shape, spec.data)
    if not dt.isnative:  # NumPy's generator makes native values only
        return _values(dt.newbyteorder("="), spec).astype(dt)
    rng = np.random.default_rng([seed, 7])
    kind = dt.kind
    if kind == "b":
        if pattern in ("constant", "zero"):
            return np.full(shape, pattern == "constant", dt)
        return rng.random(shape) < 0.5
    if kind in "OUS":
        v = _values(np.dtype(np.float64), spec)
        return v.astype(object) if kind == "O" else v.astype(dt)
    if kind == "c":
        v = _values(np.dtype(np.float64), spec)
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
    if len(shape) != 2 or pattern == "random":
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


def apply_layout(x: np.ndarray, op: str, seed: int = 0) -> np.ndarray:
    """The same values in another memory layout or byte order."""
    if x.ndim == 0 and op in ("step", "flip", "broadcast", "transpose"):
        return x
    if op == "fortran":
        return np.asfortranarray(x)
    if op == "step":
        steps = tuple(int(s) for s in np.random.default_rng([seed, 11]).integers(1, 4, x.ndim))
        big = np.zeros(tuple(n * s for n, s in zip(x.shape, steps)), x.dtype)
        sl = tuple(slice(None, None, s) for s in steps)
        big[sl] = x
        return big[sl]
    if op == "flip":  # negative strides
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
        return x if x.shape[0] == 0 else np.broadcast_to(x[:1], x.shape)
    if op == "transpose":  # a transposed copy transposed back: F-ordered, non-default strides
        return np.ascontiguousarray(x.T).T
    raise AssertionError(op)


def native_copy(x):
    """The layout-invariance reference: C-contiguous, native byte order, and a bool array's bytes
    normalised to 0/1 (NumPy reads any non-zero byte as True)."""
    if not isinstance(x, np.ndarray):
        return x
    if x.dtype == np.bool_:
        # asarray: on a 0-d array the comparison gives a NumPy scalar, which is no array at all.
        return np.asarray(np.array(x, order="C", copy=True).view(np.uint8) != 0)
    return np.array(x, order="C", copy=True).astype(x.dtype.newbyteorder("="))


def build_frame(spec: FrameSpec) -> np.ndarray:
    dt = np.dtype(spec.dtype)
    with warnings.catch_warnings():  # NumPy's cast warnings while building extremes are not egocomp's
        warnings.simplefilter("ignore")
        x = np.asarray(_values(dt, spec), dtype=dt)
    assert x.dtype == dt and x.shape == tuple(spec.shape), (x.dtype, x.shape, spec)
    for op in spec.layout:
        x = apply_layout(x, op, spec.seed)
    return x


# How the second frame of a pair relates to the first: mostly the same scene after a small motion.
PAIRINGS = ("moved", "moved", "moved", "same", "independent", "other")


def pair_spec(prev: FrameSpec, how: str, layout: tuple, motion: tuple | None, other: FrameSpec) -> FrameSpec:
    """The second frame: ``prev`` moved by ``motion``, or ``prev`` again (both in ``layout``), or
    ``other``'s values in ``prev``'s dtype and shape, or ``other`` as it is."""
    if how == "moved":
        return dataclasses.replace(prev, layout=layout, motion=motion)
    if how == "same":
        return dataclasses.replace(prev, layout=layout)
    if how == "independent":
        return dataclasses.replace(other, dtype=prev.dtype, shape=prev.shape)
    return other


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
def frame_specs(draw, dtypes=DTYPES, shape=None, max_side: int = 40):
    pattern = draw(st.sampled_from(PATTERNS))
    return FrameSpec(
        draw(st.sampled_from(dtypes)),
        draw(shapes(max_side)) if shape is None else shape,
        pattern,
        draw(st.integers(0, 2**32 - 1)),
        draw(layouts),
        data=draw(st.binary(max_size=4096)) if pattern == "bytes" else b"",
    )


@st.composite
def frame_pairs(draw, dtypes=DTYPES):
    prev = draw(frame_specs(dtypes))
    return prev, pair_spec(
        prev, draw(st.sampled_from(PAIRINGS)), draw(layouts), draw(motions), draw(frame_specs(dtypes))
    )


@st.composite
def sequences(draw, dtypes=DTYPES):
    """0..5 frames: the first one moved, now and then an unrelated one."""
    first = draw(frame_specs(dtypes))
    n = draw(st.integers(0, 5))
    specs = [first]
    for _ in range(n - 1):
        how = draw(st.sampled_from(["moved"] * 6 + ["other"]))
        specs.append(pair_spec(first, how, draw(layouts), draw(motions), draw(frame_specs(dtypes))))
    return specs[:n]


# --- masks -------------------------------------------------------------------------------------

MASK_KINDS = ("good", "noncanonical", "wrong_shape", "wrong_dtype", "list", "scalar")
MASK_PS = (1.0, 0.97, 0.5, 0.0)
MASK_DTYPES = ("uint8", "int64", "float64", "complex128", "object")
MASK_BYTES = (2, 3, 128, 255)  # bool bytes other than 1, which NumPy reads as True


@dataclass(frozen=True)
class MaskSpec:
    """kind: good (bool of the frame's shape, True with probability p), noncanonical (the same,
    its True bytes ``byte``), wrong_shape, wrong_dtype (``dtype``), list (nested lists of bool),
    scalar; then ``layout`` operations."""

    kind: str
    p: float
    seed: int
    layout: tuple = ()
    dtype: str = "bool"
    byte: int = 1


def build_mask(spec: MaskSpec | None, shape: tuple) -> object:
    if spec is None:
        return None
    if spec.kind == "scalar":
        return True
    if spec.kind == "wrong_shape":
        shape = tuple(n + 1 for n in shape) if shape else (2, 2)
    m = np.random.default_rng([spec.seed, 3]).random(shape) < spec.p
    if spec.kind == "list":
        return m.tolist()
    if spec.kind == "wrong_dtype":
        m = m.astype(spec.dtype)
    if spec.kind == "noncanonical":
        m = (m.astype(np.uint8) * np.uint8(spec.byte)).view(np.bool_)
    for op in spec.layout:
        m = apply_layout(m, op, spec.seed)
    return m


mask_specs = st.one_of(
    st.none(),
    st.none(),
    st.builds(MaskSpec, st.just("good"), st.sampled_from(MASK_PS), st.integers(0, 2**16), layouts),
    st.builds(
        MaskSpec,
        st.just("noncanonical"),
        st.sampled_from(MASK_PS),
        st.integers(0, 2**16),
        layouts,
        byte=st.sampled_from(MASK_BYTES),
    ),
    st.builds(MaskSpec, st.sampled_from(["wrong_shape", "list", "scalar"]), st.just(0.9), st.integers(0, 2**16)),
    st.builds(
        MaskSpec, st.just("wrong_dtype"), st.just(0.9), st.integers(0, 2**16), dtype=st.sampled_from(MASK_DTYPES)
    ),
)


# --- configs -----------------------------------------------------------------------------------
# Every EstimatorConfig field name the tests use is in this block: renaming a field is an edit here.

NUMBER, INTEGER, BOOL, CHOICE = "number", "integer", "bool", "choice"


@dataclass(frozen=True)
class Field:
    """One EstimatorConfig field: ``valid`` draws accepted values; ``examples`` are accepted values,
    its default first, then its boundaries; ``out_of_range`` are refused values of the right type
    (ValueError)."""

    kind: str
    valid: st.SearchStrategy
    examples: tuple
    out_of_range: tuple = ()


def _choice(*values: str, bad: tuple = ()) -> Field:
    return Field(CHOICE, st.sampled_from(values), values, bad)


def _flag(default: bool) -> Field:
    return Field(BOOL, st.booleans(), (default, not default))


LEVEL = "wavelet_levels"  # the decomposition depth: frames smaller than 2**level are refused
FUZZINESS = "fuzziness"  # the sweep's measure, type-2 or type-1
CONFIG_FIELDS = {
    "max_pixels": Field(
        INTEGER, st.integers(0, 1 << 20) | st.sampled_from([2**63 - 1]), (80_000, 0, 1, 2**64 - 1), (-1,)
    ),
    "depth_kind": _choice("auto", "disparity", "range", bad=("depth",)),
    "denoise": _flag(True),
    "ground_removal": _flag(False),
    "ground_tolerance": Field(NUMBER, st.floats(0, 1e3), (2.0, 0.0, 1e3), (-1e-9, -1.0)),
    FUZZINESS: _choice("type2", "type1", bad=("type3",)),
    "alpha": Field(
        NUMBER,
        st.floats(1, 1e3, exclude_min=True) | st.integers(2, 10),
        (2.0, 1 + 1e-12, 1.0001, 1.5, 3, 5.0, 1e300),
        (1, 1.0, 0.5, -3.0, 0.0),
    ),
    "shape_left": Field(NUMBER, st.floats(0, 1e3, exclude_min=True), (1.0, 1e-300, 0.5, 3.0, 1e3), (0.0, -1.0, 0)),
    "shape_right": Field(NUMBER, st.floats(0, 1e3, exclude_min=True), (1.0, 1e-300, 3.0), (0.0, -1e-300, -2.0)),
    "min_prominence": Field(NUMBER, st.floats(0, 1, exclude_max=True), (0.0, 0.1, 0.999), (1.0, -0.1, 2)),
    "min_separation": Field(
        INTEGER, st.integers(1, 300) | st.sampled_from([2**31, 2**63 - 1]), (1, 3, 2**64 - 1), (0, -1)
    ),
    "min_area": Field(
        INTEGER, st.integers(1, 400) | st.sampled_from([2**32, 2**63 - 1]), (200, 1, 4, 16, 50, 2**64 - 1), (0, -5)
    ),
    "wavelet": _choice("haar", "db1", "db2", "db3", "db4", bad=("db9", "sym4", "HAAR")),
    LEVEL: Field(INTEGER, st.sampled_from([1, 1, 2, 2, 2, 3, 4, 5, 8]), (2, 1, 3, 4, 8), (0, 9, -1, 100)),
    "wavelet_mode": _choice("zero", "constant", "symmetric", "reflect", "periodization", bad=("smooth",)),
    "feature_input": _choice("mask", "levels", bad=("image",)),
    "point_sets": _choice("level", "subband", bad=("all",)),
    "patch_margin": Field(
        INTEGER, st.integers(0, 40) | st.sampled_from([2**31, 2**63 - 1]), (8, 0, 1, 2**63 - 1), (-1,)
    ),
    "point_threshold": Field(NUMBER, st.floats(0, 1, exclude_max=True), (0.1, 0.0, 0.5, 0.999), (1.0, -0.5)),
    "max_axis_ratio": Field(NUMBER, st.floats(0, 1), (0.8, 0.0, 1.0), (1.5, -0.1)),
    "centre_rotations": _flag(True),
    "min_baseline": Field(NUMBER, st.floats(0, 1e6), (0.05, 0.0, 1e6), (-0.1,)),
    "match_level_gap": Field(NUMBER, st.floats(0, 1e6), (12.0, 0.0, 1e308), (-1.0,)),
    "match_area_ratio": Field(NUMBER, st.floats(0, 1), (0.8, 0.0, 0.2, 1.0), (1.01, -0.1, 2.0)),
    "match_distance": Field(NUMBER, st.floats(0, 1e6), (0.2, 0.0, 1e308), (-0.1,)),
    "rejection": _choice("median", "type2", "type1", "none", bad=("x",)),
    "rejection_bins": Field(INTEGER, st.integers(3, 65536), (256, 3, 65536), (2, 0, 65537)),
    "refine": _flag(True),
    "refine_pyramid": Field(INTEGER, st.integers(1, 8), (3, 1, 2, 8), (0, 9)),
    "refine_iterations": Field(INTEGER, st.integers(1, 1000), (30, 1, 1000), (0, 1001)),
    # Beyond the pyramid built, the coarsest level: any value in 0..=7 is valid with any pyramid.
    "refine_finest": Field(INTEGER, st.integers(0, 7), (0, 1, 2, 7), (8, 9)),
    "refine_seed": _flag(True),
    "refine_prior": _flag(True),
    "refine_never_worse": _flag(True),
    "refine_image": _flag(True),
    "pose_max_pixels": Field(INTEGER, st.just(0) | st.integers(256, 2**40), (80000, 0, 256), (1, 255, -1)),
    "pose_depth": _flag(True),
    "pose_lift": _flag(True),
    "parallel_threshold": Field(INTEGER, st.integers(1, 8) | st.sampled_from([2**63 - 1]), (2, 1, 2**63 - 1), (0, -2)),
}


def bad_values(name: str) -> list[tuple[object, type]]:
    """(value, the exception it raises) for values a field refuses: the wrong type (TypeError, also
    a choice that is not a str), a non-finite number or an unknown choice or one out of range
    (ValueError)."""
    f = CONFIG_FIELDS[name]
    out = [(v, ValueError) for v in f.out_of_range]
    if f.kind == NUMBER:
        out += [(v, ValueError) for v in (math.nan, math.inf, -math.inf, 10**400)]
        out += [(v, TypeError) for v in ("2", None, True, [1.0])]
    elif f.kind == INTEGER:
        out += [(2**64, ValueError)]
        out += [(v, TypeError) for v in (1.5, 2.0, "3", None, True, math.nan, [2])]
    elif f.kind == BOOL:
        out += [(v, TypeError) for v in ("yes", 1, 0, None, 1.0, "False")]
    else:
        out += [(v, ValueError) for v in ("", "x")]
        out += [(v, TypeError) for v in (None, 1, b"haar")]
    return out


def field_samples(name: str) -> list[tuple[object, type | None]]:
    """A field's examples (None: accepted) and then its bad values, with their exceptions."""
    return [(v, None) for v in CONFIG_FIELDS[name].examples] + bad_values(name)


def level_of(config: EstimatorConfig) -> int:
    return getattr(config, LEVEL)


config_kwargs = st.fixed_dictionaries({}, optional={name: f.valid for name, f in CONFIG_FIELDS.items()})
bad_config = st.sampled_from(sorted(CONFIG_FIELDS)).flatmap(
    lambda name: st.tuples(st.just(name), st.sampled_from([v for v, _ in bad_values(name)]))
)


# --- compensate's arguments ----------------------------------------------------------------------


@dataclass(frozen=True)
class MotionSpec:
    """rotation/tx/ty values (any floats, or a non-number), shape: "image", "none" (0, 0) or a
    wrong one."""

    rotation_deg: object
    tx: object
    ty: object
    shape: str


MOTION_SHAPES = ("image", "image", "none", "wrong", "bad3")
MOTION_VALUES = (0.0, -0.0, 3.0, -10.0, 90.0, 180.0, -270.0, 1e300, 1e-300, 2**53, math.nan, math.inf, "1", None)
BORDERS = ("constant", "constant", "replicate", "reflect", "wrap", "", "CONSTANT")
INTERPOLATIONS = ("bilinear", "bilinear", "nearest", "cubic", "")
FILLS = (0, 0.0, 255.0, -1.0, 7.5, 1e300, math.nan, math.inf, True, np.float32(3.5), np.uint8(7))
FILLS += (10**400, "x", None, [1.0])


def build_motion(spec: MotionSpec, shape: tuple) -> Motion:
    s = {
        "image": tuple(shape[:2]),
        "none": (0, 0),
        "wrong": (shape[0] + 1, 7) if shape else (3, 3),
        "bad3": (1, 2, 3),
    }[spec.shape]
    return Motion(spec.rotation_deg, spec.tx, spec.ty, shape=s)


motion_values = st.one_of(
    st.floats(-30, 30),
    st.floats(-30, 30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(MOTION_VALUES),
)
motion_specs = st.builds(MotionSpec, motion_values, motion_values, motion_values, st.sampled_from(MOTION_SHAPES))
fills = st.one_of(st.integers(-1000, 70000), st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(FILLS))
borders = st.sampled_from(BORDERS)
interpolations = st.sampled_from(INTERPOLATIONS)
image_specs = frame_specs(COMPENSATE_DTYPES * 3 + ACCEPTED + NEW_INT + REFUSED[:5], max_side=24)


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
    (InternalError, a warning turned into an error, ...) propagates and fails the caller."""
    try:
        return ("ok", fn(*args, **kwargs))
    except (TypeError, ValueError) as e:
        return ("err", type(e), str(e))


def check_outcome(out, problems: list[Problem], names: bool = True) -> bool:
    """The contract for one call: a result only if no problem requires an exception; an exception
    only of a problem's types, its message naming one of that problem's arguments. True if ``out``
    is a result (which the caller then validates)."""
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


def frame_problems(x: object, name: str, level: int | None) -> list[Problem]:
    if not isinstance(x, np.ndarray):
        return [Problem((TypeError,), (name,))]
    probs = []
    cls = depth_dtype_class(x.dtype)
    if cls == "refused":
        probs.append(Problem((TypeError,), (name,)))
    elif cls == "other":
        probs.append(Problem((TypeError, ValueError), (name,), required=False))
    if x.ndim != 2 or x.size == 0 or x.size > MAX_PIXELS:
        probs.append(Problem((ValueError,), (name,)))
    elif level is not None and min(x.shape) < 2**level:
        probs.append(Problem((ValueError,), (name,)))
    return probs


def mask_problems(m: object, name: str, shape: tuple) -> list[Problem]:
    if m is None:
        return []
    if not isinstance(m, np.ndarray) or m.dtype != np.bool_:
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
        assert m.rotation_deg == 0 and m.tx == 0 and m.ty == 0 and m.confidence == 0, m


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
    invalid = ~np.isfinite(ref) if ref.dtype.kind == "f" else ref == 0
    assert not np.any(s.valid & invalid), "an invalid input pixel (0 / NaN / inf) is valid"
    if mask is not None:
        assert not np.any(s.valid & ~native_copy(mask)), "a masked pixel is valid"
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


def snapshot(*arrays):
    return [a.copy() if isinstance(a, np.ndarray) else a for a in arrays]


def assert_unchanged(before, after) -> None:
    for b, a in zip(before, after):
        if isinstance(b, np.ndarray):
            if b.dtype == np.bool_:  # NumPy's == on bool bytes other than 0/1 is not equality
                b, a = b.view(np.uint8), a.view(np.uint8)
            if b.dtype.kind == "O":
                assert [repr(v) for v in b.flat] == [repr(v) for v in a.flat], "an input array was modified"
            else:
                assert np.array_equal(b, a, equal_nan=b.dtype.kind in "fc"), "an input array was modified"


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


def same(got, want, what: str = "") -> None:
    """Two outcomes equal: the same result exactly, or the same exception type."""
    assert got[0] == want[0], f"{what}: {got!r} vs {want!r}"
    if got[0] == "err":
        assert got[1] is want[1], f"{what}: {got!r} vs {want!r}"
    else:
        assert_equal_results(got[1], want[1])


# --- the contract, function by function ----------------------------------------------------------


def check_estimate_motion(prev, curr, prev_mask, curr_mask, cfg: EstimatorConfig):
    """estimate_motion's contract on these inputs, and that their native copies give the same
    outcome (which is also a second, deterministic call). Returns the outcome."""
    level = level_of(cfg)
    probs = frame_problems(prev, "prev_depth", level) + frame_problems(curr, "curr_depth", level)
    if not [p for p in probs if p.required]:
        probs += pair_problems(prev, curr, ("prev_depth", "curr_depth"))
    probs += mask_problems(prev_mask, "prev_mask", np.shape(prev))
    probs += mask_problems(curr_mask, "curr_mask", np.shape(curr))
    args = (prev, curr, prev_mask, curr_mask)
    before = snapshot(*args)
    out = outcome(egocomp.estimate_motion, prev, curr, config=cfg, prev_mask=prev_mask, curr_mask=curr_mask)
    assert_unchanged(before, args)
    if check_outcome(out, probs):
        check_motion(out[1], prev.shape)
    ref = [native_copy(a) for a in args]
    want = outcome(egocomp.estimate_motion, *ref[:2], config=cfg, prev_mask=ref[2], curr_mask=ref[3])
    same(out, want, "estimate_motion on the native copies")
    return out


def check_segment(depth, mask, cfg: EstimatorConfig):
    probs = frame_problems(depth, "depth", level_of(cfg)) + mask_problems(mask, "mask", np.shape(depth))
    before = snapshot(depth, mask)
    out = outcome(egocomp.segment, depth, config=cfg, mask=mask)
    assert_unchanged(before, [depth, mask])
    if check_outcome(out, probs):
        check_segmentation(out[1], depth, mask, cfg)
    same(out, outcome(egocomp.segment, native_copy(depth), config=cfg, mask=native_copy(mask)), "segment")
    return out


def compensate_problems(image, motion: Motion, border, interpolation, fill) -> list[Problem]:
    probs = []
    values = (motion.rotation_deg, motion.tx, motion.ty)
    if any(isinstance(v, (str, type(None))) for v in values):
        probs.append(Problem((TypeError, ValueError), ("motion",)))
    elif any(isinstance(v, int) and abs(v) > 2**1000 for v in values):
        probs.append(Problem((TypeError, ValueError), ("motion",), required=False))
    elif not all(math.isfinite(v) for v in values):
        probs.append(Problem((ValueError,), ("motion",)))
    if not isinstance(image, np.ndarray):
        probs.append(Problem((TypeError,), ("image",)))
    else:
        dt = image.dtype.newbyteorder("=") if image.dtype.byteorder not in "|=" else image.dtype
        if dt.name not in COMPENSATE_DTYPES:
            probs.append(Problem((TypeError,), ("image",)))
        if image.ndim not in (2, 3) or image.size == 0:
            probs.append(Problem((ValueError,), ("image",)))
        elif motion.shape not in ((0, 0), image.shape[:2]):
            probs.append(Problem((ValueError,), ("motion",)))
    if border not in ("constant", "replicate", "reflect"):
        probs.append(Problem((ValueError,), ("border",)))
    if interpolation not in ("bilinear", "nearest"):
        probs.append(Problem((ValueError,), ("interpolation",)))
    if isinstance(fill, (str, list, type(None))) or (isinstance(fill, int) and abs(fill) > 2**1000):
        probs.append(Problem((TypeError, ValueError), ("fill",)))
    elif isinstance(fill, (bool, np.bool_)):
        probs.append(Problem((TypeError, ValueError), ("fill",), required=False))
    return probs


def check_compensate(image, motion: Motion, border, interpolation, fill):
    probs = compensate_problems(image, motion, border, interpolation, fill)
    kw = {"border": border, "fill": fill, "interpolation": interpolation}
    before = snapshot(image)
    out = outcome(egocomp.compensate, image, motion, **kw)
    assert_unchanged(before, [image])
    if check_outcome(out, probs):
        res = out[1]
        assert isinstance(res, np.ndarray) and res.shape == image.shape, (res.shape, image.shape)
        assert res.dtype in (image.dtype, image.dtype.newbyteorder("=")), (res.dtype, image.dtype)
        assert res is not image and not np.shares_memory(res, image)
        if motion.rotation_deg == 0 and motion.tx == 0 and motion.ty == 0:
            assert np.array_equal(res, image, equal_nan=True), "the identity must not change the image"
        if (
            border == "constant"
            and isinstance(fill, (int, np.integer))
            and res.dtype.kind in "ui"
            and 1e4 < max(abs(motion.tx), abs(motion.ty))
            and max(abs(motion.tx), abs(motion.ty)) < 1e15
        ):
            info = np.iinfo(res.dtype)
            assert np.all(res == min(max(int(fill), info.min), info.max)), "fill must be saturated"
    same(out, outcome(egocomp.compensate, native_copy(image), motion, **kw), "compensate on the native copy")
    return out
