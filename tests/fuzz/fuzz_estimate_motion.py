"""Atheris fuzz target for egocomp.estimate_motion's input path (and compensate, segment after it).

Run it (libFuzzer flags pass through)::

    python tests/fuzz/fuzz_estimate_motion.py -max_total_time=60 -rss_limit_mb=4096 tests/fuzz/corpus

The fuzzer's bytes decode into two depth frames (a dtype from the full list, accepted or not, a
shape h, w in 0..64, raw array bytes or a scene of rectangles, the second frame raw, equal,
shifted or rotated), optional masks (right or wrong shape and dtype, bool bytes other than 0/1),
a few EstimatorConfig fields, and a layout transform per array (strided, reversed, Fortran,
read-only, unaligned, broadcast, byte-swapped). A TypeError or ValueError is within the contract;
any other exception propagates and atheris reports it as a crash, as does an AssertionError from
the invariants checked here: a valid Motion, a compensated image of the input's shape and dtype,
and results on any layout equal to those on the C-contiguous native copies.

``TestOneInput`` is importable without starting the fuzzer (tests/test_fuzz_regressions.py
replays the corpus and the crashes through it); ``atheris.instrument_imports`` and
``atheris.Setup``/``Fuzz`` run only when this file is the main program.

``EGOCOMP_FUZZ_SKIP`` (comma-separated keys of ``SKIPPABLE``) switches off the inputs that reach
one known bug, to explore past it; leave it unset in CI.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import warnings

import atheris
import numpy as np

if __name__ == "__main__":
    with atheris.instrument_imports():
        import egocomp
else:
    import egocomp

DTYPES = (
    "uint8",
    "uint16",
    "float16",
    "float32",
    "float64",
    "int8",
    "int16",
    "int32",
    "int64",
    "uint32",
    "uint64",
    ">u2",
    ">f4",
    ">f8",
    ">i4",
    "bool",
    "complex64",
    "complex128",
    "object",
    "<U3",
    "|S3",
    "datetime64[s]",
    "longdouble",
)
IMAGE_DTYPES = ("uint8", "uint16", "float32", "float64", ">u2", ">f4", "float16", "int32", "bool")
LAYOUTS = ("none", "fortran", "step", "flip", "readonly", "byteswap", "unaligned", "broadcast", "transpose")
MASKS = ("none", "raw", "true", "false", "wrong_shape", "wrong_dtype", "list")
LEVELS = (0, 1, 2, 2, 3, 4, 8, 9)
MIN_AREAS = (1, 4, 16, 50, 200, 2**64 - 1, 2**64)
MARGINS = (0, 1, 8, 2**63 - 1)
ALPHAS = (1.5, 2.0, 5.0, 1 + 1e-12, 1e300, 1.0)
SHAPES = (1e-300, 0.5, 1.0, 3.0, 1e3)
REL = (0.0, 0.1, 0.5, 0.999)
RATIOS = (0.0, 0.8, 1.0)
GATES = (0.0, 12.0, 1e308)
DISTANCES = (0.0, 0.2, 1e308)
FRACTIONS = (0.0, 0.2, 0.8, 1.0)
BINS = (3, 256, 65536)
ITERATIONS = (0, 1, 30, 1000, 1001)
SEPARATIONS = (1, 3, 2**64 - 1)
PROMINENCES = (0.0, 0.1, 0.999)
FILLS = (0.0, 255.0, -1.0, 1e300, math.nan, math.inf, 7.5, 10**400)
ANGLES = (0.0, 3.0, -10.0, 90.0, 1e300, math.nan, math.inf)
CHOICES = {
    "depth_kind": ("auto", "disparity", "range"),
    "kind": ("type2", "type1"),
    "wavelet": ("haar", "db1", "db2", "db3", "db4"),
    "mode": ("zero", "constant", "symmetric", "reflect", "periodization"),
    "feature_input": ("mask", "levels"),
    "point_sets": ("level", "subband"),
    "rejection": ("median", "type2", "type1", "none"),
    "border": ("constant", "replicate", "reflect"),
    "interpolation": ("bilinear", "nearest"),
}
COMPENSATE_CHOICES = ("border", "interpolation")

# Every control value, consumed in this order (from the end of the input, as libFuzzer's
# FuzzedDataProvider does); the arrays' bytes come from the front. tests/fuzz/make_seeds.py
# encodes seeds against this table.
HEADER = (
    ("prev_dtype", len(DTYPES) - 1),
    ("curr_dtype", len(DTYPES)),  # len(DTYPES): the same as prev
    ("ndim", 7),  # 0..5: 2-D, 6: 1-D, 7: 3-D
    ("h", 64),
    ("w", 64),
    ("prev_content", 3),  # raw, scene, constant, raw with holes
    ("curr_content", 5),  # raw, same, shifted, rotated, other shape, scene
    ("dy", 16),
    ("dx", 16),
    ("angle", 60),
    ("prev_mask", len(MASKS) - 1),
    ("curr_mask", len(MASKS) - 1),
    ("prev_layout", len(LAYOUTS) - 1),
    ("prev_layout2", len(LAYOUTS) - 1),
    ("curr_layout", len(LAYOUTS) - 1),
    ("mask_layout", len(LAYOUTS) - 1),
    ("level", len(LEVELS) - 1),
    ("min_area", len(MIN_AREAS) - 1),
    ("margin", len(MARGINS) - 1),
    ("denoise", 1),
    ("ground_removal", 1),
    ("centre_rotations", 1),
    ("alpha", len(ALPHAS) - 1),
    ("shape_left", len(SHAPES) - 1),
    ("shape_right", len(SHAPES) - 1),
    ("rel_threshold", len(REL) - 1),
    ("max_axis_ratio", len(RATIOS) - 1),
    ("gate_level", len(GATES) - 1),
    ("gate_area", len(FRACTIONS) - 1),
    ("gate_distance", len(DISTANCES) - 1),
    ("rejection_bins", len(BINS) - 1),
    ("refine", 1),
    ("refine_pyramid", 8),  # 0 is invalid
    ("refine_iterations", len(ITERATIONS) - 1),
    ("min_separation", len(SEPARATIONS) - 1),
    ("min_prominence", len(PROMINENCES) - 1),
    *((name, len(values) - 1) for name, values in CHOICES.items()),
    ("image_dtype", len(IMAGE_DTYPES) - 1),
    ("channels", 4),  # 0: 2-D image
    ("image_layout", len(LAYOUTS) - 1),
    ("fill", len(FILLS) - 1),
    ("own_motion", 1),  # compensate with a motion from the header instead of the estimate
    ("rot", len(ANGLES) - 1),
    ("tx", len(ANGLES) - 1),
)
SCENE_BYTES = 3 + 5 * 4  # background, its slope, count, then 4 × (y0, x0, h, w, value)

# Inputs that reach a known bug, by key (see the module docstring).
SKIPPABLE = {
    "noncanonical_mask": "bool masks holding bytes other than 0 and 1 (read as False by the core)",
    "huge_config_int": "EstimatorConfig integers >= 2**64 (OverflowError in the core's Config)",
    "huge_frame": "frames of more than 2**28 pixels",
    "bigendian_float16": "non-native float16 frames (refused with TypeError, native ones accepted)",
    "huge_fill": "compensate(fill=10**400) (OverflowError from float())",
}
SKIP = {k for k in os.environ.get("EGOCOMP_FUZZ_SKIP", "").split(",") if k}


@dataclasses.dataclass
class Case:
    header: dict
    prev: object
    curr: object
    prev_mask: object
    curr_mask: object
    config_kwargs: dict
    image: object


def _raw(fdp: atheris.FuzzedDataProvider, dt: np.dtype, shape: tuple) -> np.ndarray:
    n = int(np.prod(shape, dtype=np.int64))
    if dt.kind in "OU":
        b = fdp.ConsumeBytes(n).ljust(n, b"\0")
        v = np.frombuffer(b, np.uint8).reshape(shape)
        return v.astype(object) if dt.kind == "O" else v.astype(dt)
    size = n * dt.itemsize
    b = fdp.ConsumeBytes(size).ljust(size, b"\0")
    return np.frombuffer(b, dt).reshape(shape).copy()


def _scene_values(dt: np.dtype, codes: np.ndarray) -> np.ndarray:
    """Codes in [0, 255] as depth values of ``dt`` (0 stays 0 or NaN: invalid)."""
    c = np.asarray(codes, np.float64)
    if dt.kind == "f":
        v = np.where(codes == 0, np.nan, c / 16.0 + 0.1)
    elif dt.kind in "iu":
        top = min(int(np.iinfo(dt).max), 65535)
        v = np.round(c / 255.0 * top)
    elif dt.kind in "OUS":
        v = c
    elif dt.kind == "b":
        v = codes > 127
    else:
        v = c
    return np.asarray(v).astype(dt)


def _scene(fdp: atheris.FuzzedDataProvider, dt: np.dtype, shape: tuple, motion=None) -> np.ndarray:
    b = fdp.ConsumeBytes(SCENE_BYTES).ljust(SCENE_BYTES, b"\0")
    return render_scene(b, dt, shape, motion)


def render_scene(b: bytes, dt: np.dtype, shape: tuple, motion=None) -> np.ndarray:
    if len(shape) != 2:
        return _scene_values(dt, np.full(shape, b[0], np.uint8))
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    if motion is not None:
        theta, dx, dy = motion
        cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
        a, s = math.cos(math.radians(theta)), math.sin(math.radians(theta))
        ux, uy = xx - cx - dx, yy - cy - dy
        xx, yy = a * ux - s * uy + cx, s * ux + a * uy + cy
    # A background sloping along the scene's rows (a floor, a tilted wall): a smooth histogram, as in
    # real depth, so that the sweep finds thresholds.
    codes = np.clip(b[0] + (b[1] - 128) / 128.0 * 64.0 * yy / max(h, 1), 0, 255)
    if b[0] == 0:
        codes[:] = 0
    for i in range(b[2] % 5):
        y0, x0, rh, rw, value = b[3 + 5 * i : 8 + 5 * i]
        y0, x0 = y0 % max(h, 1), x0 % max(w, 1)
        rh, rw = 1 + rh % max(h, 1), 1 + rw % max(w, 1)
        inside = (yy >= y0) & (yy < y0 + rh) & (xx >= x0) & (xx < x0 + rw)
        codes[inside] = value
    return _scene_values(dt, codes)


def apply_layout(x, op: str):
    if not isinstance(x, np.ndarray) or op == "none":
        return x
    if x.ndim == 0 and op in ("step", "flip", "broadcast", "transpose"):
        return x
    if op == "fortran":
        return np.asfortranarray(x)
    if op == "step":
        big = np.zeros(tuple(2 * n for n in x.shape), x.dtype)
        sl = tuple(slice(None, None, 2) for _ in x.shape)
        big[sl] = x
        return big[sl]
    if op == "flip":
        rev = tuple(slice(None, None, -1) for _ in x.shape)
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
    if op == "transpose":
        return np.ascontiguousarray(x.T).T
    raise AssertionError(op)


def native_copy(x):
    """The layout-invariance reference: C-contiguous, native byte order, and a bool array's bytes
    normalised to 0/1 (NumPy reads any non-zero byte as True)."""
    if not isinstance(x, np.ndarray):
        return x
    if x.dtype == np.bool_:
        return np.array(x, order="C", copy=True).view(np.uint8) != 0
    return np.array(x, order="C", copy=True).astype(x.dtype.newbyteorder("="))


def _mask(fdp, kind: str, shape: tuple):
    if kind == "none":
        return None
    n = int(np.prod(shape, dtype=np.int64))
    if kind == "raw":
        b = fdp.ConsumeBytes(n).ljust(n, b"\1")
        m = np.frombuffer(b, np.uint8).reshape(shape)
        if "noncanonical_mask" in SKIP:
            return m != 0
        return m.view(np.bool_).copy()
    if kind in ("true", "false"):
        return np.full(shape, kind == "true")
    if kind == "wrong_shape":
        return np.ones(tuple(s + 1 for s in shape) or (2, 2), bool)
    if kind == "wrong_dtype":
        return np.ones(shape, np.uint8)
    return np.ones(shape, bool).tolist()


def decode(data: bytes) -> Case:
    """The fuzzer's bytes as one case (NumPy's own cast warnings silenced: they are not egocomp's)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return _decode(data)


def _decode(data: bytes) -> Case:
    fdp = atheris.FuzzedDataProvider(data)
    hd = {name: fdp.ConsumeIntInRange(0, hi) for name, hi in HEADER}
    pdt = np.dtype(DTYPES[hd["prev_dtype"]])
    cdt = pdt if hd["curr_dtype"] == len(DTYPES) else np.dtype(DTYPES[hd["curr_dtype"]])
    h, w = hd["h"], hd["w"]
    shape = {6: (h * w,), 7: (h, w, 1 + hd["dy"] % 3)}.get(hd["ndim"], (h, w))
    dy, dx, angle = hd["dy"] - 8, hd["dx"] - 8, float(hd["angle"] - 30)

    content = hd["prev_content"]
    scene_bytes = None
    if content == 1:
        scene_bytes = fdp.ConsumeBytes(SCENE_BYTES).ljust(SCENE_BYTES, b"\0")
        prev = render_scene(scene_bytes, pdt, shape)
    elif content == 2:
        prev = render_scene(fdp.ConsumeBytes(1).ljust(2, b"\x80").ljust(SCENE_BYTES, b"\0"), pdt, shape)
    else:
        prev = _raw(fdp, pdt, shape)
        if content == 3 and prev.dtype.kind in "fiu" and prev.size:
            holes = (np.arange(prev.size).reshape(shape) % 7) == 0
            prev = prev.copy()
            prev[holes] = np.nan if prev.dtype.kind == "f" else 0

    how = hd["curr_content"]
    if how == 1:
        curr = prev.astype(cdt) if cdt != pdt and cdt.kind in "fiu" and pdt.kind in "fiu" else prev.copy()
    elif how in (2, 3) and scene_bytes is not None:
        motion = (0.0 if how == 2 else angle, dx, dy)
        curr = render_scene(scene_bytes, cdt, shape, motion)
    elif how in (2, 3) and len(shape) == 2 and prev.dtype.kind != "O":
        curr = np.roll(prev, (dy, dx), axis=(0, 1))
    elif how == 4:
        curr = _raw(fdp, cdt, (max(h + dy, 0), max(w + dx, 0)))
    elif how == 5:
        curr = _scene(fdp, cdt, shape)
    else:
        curr = _raw(fdp, cdt, shape)

    pm = _mask(fdp, MASKS[hd["prev_mask"]], prev.shape)
    cm = _mask(fdp, MASKS[hd["curr_mask"]], curr.shape)
    prev = apply_layout(apply_layout(prev, LAYOUTS[hd["prev_layout"]]), LAYOUTS[hd["prev_layout2"]])
    curr = apply_layout(curr, LAYOUTS[hd["curr_layout"]])
    pm = apply_layout(pm, LAYOUTS[hd["mask_layout"]])
    if "bigendian_float16" in SKIP:
        prev, curr = (
            x.astype(np.float16) if isinstance(x, np.ndarray) and x.dtype == np.dtype(">f2") else x
            for x in (prev, curr)
        )

    kwargs = {
        "level": LEVELS[hd["level"]],
        "min_area": MIN_AREAS[hd["min_area"]],
        "margin": MARGINS[hd["margin"]],
        "denoise": bool(hd["denoise"]),
        "ground_removal": bool(hd["ground_removal"]),
        "centre_rotations": bool(hd["centre_rotations"]),
        "alpha": ALPHAS[hd["alpha"]],
        "shape_left": SHAPES[hd["shape_left"]],
        "shape_right": SHAPES[hd["shape_right"]],
        "rel_threshold": REL[hd["rel_threshold"]],
        "max_axis_ratio": RATIOS[hd["max_axis_ratio"]],
        "gate_level": GATES[hd["gate_level"]],
        "gate_area": FRACTIONS[hd["gate_area"]],
        "gate_distance": DISTANCES[hd["gate_distance"]],
        "rejection_bins": BINS[hd["rejection_bins"]],
        "min_separation": SEPARATIONS[hd["min_separation"]],
        "min_prominence": PROMINENCES[hd["min_prominence"]],
        "refine": bool(hd["refine"]),
        "refine_pyramid": hd["refine_pyramid"],
        "refine_iterations": ITERATIONS[hd["refine_iterations"]],
        **{name: values[hd[name]] for name, values in CHOICES.items() if name not in COMPENSATE_CHOICES},
    }
    if "huge_config_int" in SKIP:
        kwargs = {
            k: min(v, 2**64 - 1) if isinstance(v, int) and not isinstance(v, bool) else v for k, v in kwargs.items()
        }

    idt = np.dtype(IMAGE_DTYPES[hd["image_dtype"]])
    ishape = (prev.shape[:2] if prev.ndim >= 2 else (h, w)) + ((hd["channels"],) if hd["channels"] else ())
    image = apply_layout(_raw(fdp, idt, ishape), LAYOUTS[hd["image_layout"]])
    return Case(hd, prev, curr, pm, cm, kwargs, image)


def outcome(fn, *args, **kwargs):
    """("ok", result) or ("err", type): TypeError and ValueError are within the contract; anything
    else propagates."""
    try:
        return ("ok", fn(*args, **kwargs))
    except (TypeError, ValueError) as e:
        return ("err", type(e))


def check_motion(m, shape) -> None:
    assert type(m) is egocomp.Motion, type(m)
    assert m.shape == tuple(shape), (m.shape, shape)
    if m.ok:
        assert all(math.isfinite(v) for v in (m.rotation_deg, m.tx, m.ty)), m
        assert 0.0 <= m.confidence <= 1.0, m
    else:
        assert isinstance(m.reason, str) and m.reason, m
        assert m.rotation_deg == 0 and m.tx == 0 and m.ty == 0, m


def _equal(a, b) -> bool:
    if isinstance(a, np.ndarray):
        return (
            isinstance(b, np.ndarray)
            and a.dtype == b.dtype
            and a.shape == b.shape
            and np.array_equal(a, b, equal_nan=a.dtype.kind in "fc")
        )
    if dataclasses.is_dataclass(a):
        return type(a) is type(b) and all(_equal(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))
    if isinstance(a, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return a == b


def assert_same(got, want, what: str) -> None:
    assert got[0] == want[0] and (_equal(got[1], want[1]) if got[0] == "ok" else got[1] is want[1]), (
        f"{what}: a layout changed the outcome: {got!r} vs {want!r} on the native copies"
    )


def TestOneInput(data: bytes) -> None:  # noqa: N802 - atheris's name
    case = decode(data)
    for x in (case.prev, case.curr):
        if "huge_frame" in SKIP and isinstance(x, np.ndarray) and x.size > 2**28:
            return
    cfg = outcome(egocomp.EstimatorConfig, **case.config_kwargs)
    if cfg[0] == "err":
        return
    cfg = cfg[1]
    args = (case.prev, case.curr)
    masks = {"prev_mask": case.prev_mask, "curr_mask": case.curr_mask}
    got = outcome(egocomp.estimate_motion, *args, config=cfg, **masks)
    want = outcome(
        egocomp.estimate_motion, *map(native_copy, args), config=cfg, **{k: native_copy(v) for k, v in masks.items()}
    )
    if got[0] == "ok":
        check_motion(got[1], np.shape(case.prev))
    assert_same(got, want, "estimate_motion")

    seg = outcome(egocomp.segment, case.prev, config=cfg, mask=case.prev_mask)
    assert_same(
        seg, outcome(egocomp.segment, native_copy(case.prev), config=cfg, mask=native_copy(case.prev_mask)), "segment"
    )

    hd = case.header
    if got[0] == "ok" and not hd["own_motion"]:
        motion = got[1]
    else:
        motion = egocomp.Motion(ANGLES[hd["rot"]], ANGLES[hd["tx"]], 1.0, shape=np.shape(case.image)[:2])
    kw = {name: CHOICES[name][hd[name]] for name in COMPENSATE_CHOICES}
    kw["fill"] = FILLS[hd["fill"]]
    if "huge_fill" in SKIP and isinstance(kw["fill"], int):
        kw["fill"] = 0.0
    out = outcome(egocomp.compensate, case.image, motion, **kw)
    if out[0] == "ok":
        img = case.image
        assert isinstance(out[1], np.ndarray) and out[1].shape == img.shape, (out[1].shape, img.shape)
        assert out[1].dtype in (img.dtype, img.dtype.newbyteorder("=")), (out[1].dtype, img.dtype)
    assert_same(out, outcome(egocomp.compensate, native_copy(case.image), motion, **kw), "compensate")


def main() -> None:
    atheris.Setup(sys.argv, TestOneInput)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
