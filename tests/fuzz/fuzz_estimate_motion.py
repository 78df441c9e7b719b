"""Atheris fuzz target for egocomp.estimate_motion's input path (and segment, compensate after it).

Run it from the repository's root (libFuzzer flags pass through)::

    python tests/fuzz/fuzz_estimate_motion.py -max_total_time=60 -rss_limit_mb=4096 tests/fuzz/corpus

The fuzzer's bytes decode into the specs of ``tests/contract.py``, which the property tests draw
with hypothesis: two depth frames (a dtype from the contract's table, accepted or not, a shape with
sides in 0..64, a value pattern and its seed, or the fuzzer's own bytes; the second frame moved,
the same, independent or of another shape), masks (right or wrong shape and dtype, bool bytes
other than 0/1), an EstimatorConfig from the contract's table (at most one field refused), a
layout per array (strided, reversed, Fortran, read-only, unaligned, broadcast, byte-swapped), and
compensate's image, motion, border, interpolation and fill. The contract's checker then asserts
each call's outcome: a valid result or a TypeError/ValueError naming the argument, and the same
outcome on the C-contiguous native copies. Any other exception, or a failed assertion, is a crash.

``TestOneInput`` is importable without starting the fuzzer (tests/test_fuzz_regressions.py
replays the corpus and the crashes through it); ``atheris.instrument_imports`` and
``atheris.Setup``/``Fuzz`` run only when this file is the main program.
"""

from __future__ import annotations

import dataclasses
import sys
import warnings
from pathlib import Path

import atheris
import numpy as np

if __name__ == "__main__":
    with atheris.instrument_imports():
        import egocomp
else:
    import egocomp

# `make fuzz` runs this file as a script from the repository's root: contract.py is in tests/.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import contract as c  # noqa: E402

DIMS = ("2d",) * 6 + ("1d", "3d")
MAX_SIDE = 64
NONE = len(c.LAYOUTS)  # a layout index past the table: the array as built
MASKS = (None,) + c.MASK_KINDS
SEED = 2**32 - 1

# Every control value, consumed in this order (from the end of the input, as libFuzzer's
# FuzzedDataProvider does); the arrays' bytes, for the "bytes" pattern, come from the front.
# tests/fuzz/make_seeds.py encodes seeds against this table.
HEADER = (
    ("prev_dtype", len(c.DTYPES) - 1),
    ("curr_dtype", len(c.DTYPES)),  # len(DTYPES): the same as prev
    ("dims", len(DIMS) - 1),
    ("h", MAX_SIDE),
    ("w", MAX_SIDE),
    ("channels", 4),  # of a 3-D frame, and of the image (0: a 2-D image)
    ("prev_pattern", len(c.PATTERNS) - 1),
    ("prev_seed", SEED),
    ("prev_layout", NONE),
    ("prev_layout2", NONE),
    ("pairing", len(c.PAIRINGS) - 1),
    ("curr_pattern", len(c.PATTERNS) - 1),
    ("curr_seed", SEED),
    ("curr_layout", NONE),
    ("curr_h", MAX_SIDE),
    ("curr_w", MAX_SIDE),
    ("angle", 60),  # degrees + 30
    ("dx", 16),  # pixels + 8
    ("dy", 16),
    ("prev_mask", len(MASKS) - 1),
    ("curr_mask", len(MASKS) - 1),
    ("mask_p", len(c.MASK_PS) - 1),
    ("mask_seed", 255),
    ("mask_byte", len(c.MASK_BYTES) - 1),
    ("mask_dtype", len(c.MASK_DTYPES) - 1),
    ("mask_layout", NONE),
    *((f"config.{name}", len(field.examples) - 1) for name, field in c.CONFIG_FIELDS.items()),
    ("bad_field", len(c.CONFIG_FIELDS)),  # 0: none; k: the k-th field takes a refused value
    ("bad_value", 255),
    ("image_dtype", len(c.IMAGE_DTYPES) - 1),
    ("image_pattern", len(c.PATTERNS) - 1),
    ("image_layout", NONE),
    ("own_motion", 1),  # compensate with a motion from the header instead of the estimate
    ("rot", len(c.MOTION_VALUES) - 1),
    ("tx", len(c.MOTION_VALUES) - 1),
    ("ty", len(c.MOTION_VALUES) - 1),
    ("motion_shape", len(c.MOTION_SHAPES) - 1),
    ("border", len(c.BORDERS) - 1),
    ("interpolation", len(c.INTERPOLATIONS) - 1),
    ("fill", len(c.FILLS) - 1),
)


@dataclasses.dataclass
class Case:
    """The decoded specs (``specs``, to print) and the arrays and arguments built from them."""

    header: dict
    specs: dict
    prev: object
    curr: object
    prev_mask: object
    curr_mask: object
    config_kwargs: dict
    bad: tuple | None  # (field, exception) when a config field takes a refused value
    image: object
    compensate_kwargs: dict


def _layout(*indices: int) -> tuple:
    return tuple(c.LAYOUTS[i] for i in indices if i < NONE)


def _frame(fdp, dtype: str, shape: tuple, pattern: int, seed: int, layout: tuple) -> c.FrameSpec:
    spec = c.FrameSpec(dtype, shape, c.PATTERNS[pattern], seed, layout)
    if spec.pattern == "bytes":
        dt = np.dtype(dtype)
        n = int(np.prod(shape, dtype=np.int64)) * (1 if dt.kind in "OU" else dt.itemsize)
        spec = dataclasses.replace(spec, data=fdp.ConsumeBytes(n))
    return spec


def decode(data: bytes) -> Case:
    """The fuzzer's bytes as one case (NumPy's own cast warnings silenced: they are not egocomp's)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return _decode(data)


def _decode(data: bytes) -> Case:
    fdp = atheris.FuzzedDataProvider(data)
    hd = {name: fdp.ConsumeIntInRange(0, hi) for name, hi in HEADER}
    pdt = c.DTYPES[hd["prev_dtype"]]
    cdt = pdt if hd["curr_dtype"] == len(c.DTYPES) else c.DTYPES[hd["curr_dtype"]]
    h, w = hd["h"], hd["w"]
    dims = DIMS[hd["dims"]]
    shape = {"1d": (h * w,), "3d": (h, w, hd["channels"])}.get(dims, (h, w))

    prev = _frame(fdp, pdt, shape, hd["prev_pattern"], hd["prev_seed"], _layout(hd["prev_layout"], hd["prev_layout2"]))
    how = c.PAIRINGS[hd["pairing"]]
    other_shape = (hd["curr_h"], hd["curr_w"]) if how == "other" else shape
    other = _frame(fdp, cdt, other_shape, hd["curr_pattern"], hd["curr_seed"], _layout(hd["curr_layout"]))
    motion = (float(hd["angle"] - 30), hd["dx"] - 8, hd["dy"] - 8)
    curr = c.pair_spec(prev, how, _layout(hd["curr_layout"]), motion, other)

    masks = []
    for key, layout in (("prev_mask", _layout(hd["mask_layout"])), ("curr_mask", ())):
        kind = MASKS[hd[key]]
        masks.append(
            None
            if kind is None
            else c.MaskSpec(
                kind,
                c.MASK_PS[hd["mask_p"]],
                hd["mask_seed"],
                layout,
                c.MASK_DTYPES[hd["mask_dtype"]],
                c.MASK_BYTES[hd["mask_byte"]],
            )
        )

    config = {name: f.examples[hd[f"config.{name}"]] for name, f in c.CONFIG_FIELDS.items()}
    bad = None
    if hd["bad_field"]:
        name = list(c.CONFIG_FIELDS)[hd["bad_field"] - 1]
        values = c.bad_values(name)
        value, error = values[hd["bad_value"] % len(values)]
        config[name] = value
        bad = (name, error)

    prev_x, curr_x = c.build_frame(prev), c.build_frame(curr)
    ishape = (prev_x.shape[:2] if prev_x.ndim >= 2 else (h, w)) + ((hd["channels"],) if hd["channels"] else ())
    image = _frame(
        fdp,
        c.IMAGE_DTYPES[hd["image_dtype"]],
        ishape,
        hd["image_pattern"],
        hd["prev_seed"],
        _layout(hd["image_layout"]),
    )
    motion_spec = c.MotionSpec(
        *(c.MOTION_VALUES[hd[k]] for k in ("rot", "tx", "ty")), c.MOTION_SHAPES[hd["motion_shape"]]
    )
    specs = {"prev": prev, "curr": curr, "prev_mask": masks[0], "curr_mask": masks[1], "image": image}
    specs["motion"] = motion_spec
    return Case(
        hd,
        specs,
        prev_x,
        curr_x,
        c.build_mask(masks[0], prev_x.shape),
        c.build_mask(masks[1], curr_x.shape),
        config,
        bad,
        c.build_frame(image),
        {
            "border": c.BORDERS[hd["border"]],
            "interpolation": c.INTERPOLATIONS[hd["interpolation"]],
            "fill": c.FILLS[hd["fill"]],
        },
    )


def TestOneInput(data: bytes) -> None:  # noqa: N802 - atheris's name
    case = decode(data)
    cfg = c.outcome(egocomp.EstimatorConfig, **case.config_kwargs)
    if case.bad is not None:
        name, error = case.bad
        c.check_outcome(cfg, [c.Problem((error,), (name,))])
        return
    c.check_outcome(cfg, [])
    cfg = cfg[1]
    got = c.check_estimate_motion(case.prev, case.curr, case.prev_mask, case.curr_mask, cfg)
    c.check_segment(case.prev, case.prev_mask, cfg)
    if got[0] == "ok" and not case.header["own_motion"]:
        motion = got[1]
    else:
        motion = c.build_motion(case.specs["motion"], np.shape(case.image))
    c.check_compensate(case.image, motion, **case.compensate_kwargs)


def main() -> None:
    atheris.Setup(sys.argv, TestOneInput)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
