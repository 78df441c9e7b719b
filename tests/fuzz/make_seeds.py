"""Write the seed corpus of fuzz_estimate_motion.py into tests/fuzz/corpus/, and into
tests/fuzz/crashes/ one reproducer per bug the fuzzer found (re-encoded in the current input
format, with a descriptive name; the regression test replays both directories).

    python tests/fuzz/make_seeds.py

Each seed is encoded against the fuzz target's HEADER the way atheris's FuzzedDataProvider reads
it: control integers from the end of the input (the first one read is the last bytes, most
significant byte first), array bytes from the front. Every seed is decoded again, checked, and run
through the target.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import fuzz_estimate_motion as fz  # noqa: E402


class Encoder:
    def __init__(self) -> None:
        self.front = bytearray()
        self.back = bytearray()  # in the order the provider consumes it

    def int(self, value: int, hi: int) -> None:
        """A value of ConsumeIntInRange(0, hi)."""
        assert 0 <= value <= hi, (value, hi)
        n = 0
        while n < 8 and hi >> (8 * n):
            n += 1
        self.back += value.to_bytes(n, "big") if n else b""

    def bytes(self, b: bytes) -> None:
        self.front += b

    def data(self) -> bytes:
        return bytes(self.front) + bytes(reversed(self.back))


def index(table, value) -> int:
    """The position of ``value`` in ``table``, of its type (1 is not True, 10**400 is no float)."""
    return next(i for i, v in enumerate(table) if type(v) is type(value) and v == value)


def config(name: str, value) -> tuple[str, int]:
    """The header entry that picks ``value`` from a config field's examples."""
    return f"config.{name}", index(fz.c.CONFIG_FIELDS[name].examples, value)


def bad_config(name: str, value) -> dict:
    """The header entries that give a config field a refused value."""
    values = [v for v, _ in fz.c.bad_values(name)]
    return {"bad_field": index(fz.c.CONFIG_FIELDS, name) + 1, "bad_value": index(values, value)}


# A layout index of fz.NONE is no layout; header fields not given are 0 (the first entry of their
# table: the default of a config field, the "scene" pattern, the pairing "moved").
DEFAULTS = {
    "curr_dtype": len(fz.c.DTYPES),
    "angle": 30,
    "dx": 8,
    "dy": 8,
    **{k: fz.NONE for k in ("prev_layout", "prev_layout2", "curr_layout", "mask_layout", "image_layout")},
    **dict([config("min_area", 16)]),
}


def seed(name: str, fields: dict, *chunks: bytes) -> tuple[str, bytes, dict]:
    values = {**DEFAULTS, **fields}
    enc = Encoder()
    for field, hi in fz.HEADER:
        enc.int(values.get(field, 0), hi)
    for chunk in chunks:
        enc.bytes(chunk)
    return name, enc.data(), values


def dt(name: str) -> int:
    return index(fz.c.DTYPES, name)


def layout(name: str) -> int:
    return index(fz.c.LAYOUTS, name)


def mask(kind: str) -> int:
    return index(fz.MASKS, kind)


PATTERN = {p: index(fz.c.PATTERNS, p) for p in fz.c.PATTERNS}
PAIRING = {p: index(fz.c.PAIRINGS, p) for p in fz.c.PAIRINGS}
rng = np.random.default_rng(0)

SEEDS = [
    seed("uint8_scene_shifted", {"prev_dtype": dt("uint8"), "h": 40, "w": 40, "dy": 11, "dx": 10, "prev_seed": 3}),
    seed(
        "uint16_scene_rotated_masked",
        {
            "prev_dtype": dt("uint16"),
            "h": 48,
            "w": 48,
            "angle": 35,
            "prev_seed": 5,
            "prev_mask": mask("good"),
            "prev_layout": layout("fortran"),
            "curr_layout": layout("flip"),
            "channels": 3,
        },
    ),
    seed(
        "float32_holes_byteswapped_noncanonical_mask",
        {
            "prev_dtype": dt("float32"),
            "h": 32,
            "w": 32,
            "prev_pattern": PATTERN["scene_holes"],
            "pairing": PAIRING["same"],
            "prev_seed": 4,
            "prev_mask": mask("noncanonical"),
            "mask_p": 1,
            "prev_layout": layout("byteswap"),
            "image_dtype": index(fz.c.IMAGE_DTYPES, "float32"),
        },
    ),
    seed(
        "float64_scene_own_motion",
        {
            "prev_dtype": dt("float64"),
            "h": 33,
            "w": 41,
            "prev_seed": 2,
            "own_motion": 1,
            "rot": index(fz.c.MOTION_VALUES, 3.0),
            "tx": index(fz.c.MOTION_VALUES, -10.0),
            "image_dtype": index(fz.c.IMAGE_DTYPES, "float64"),
            **dict([config("rejection", "type2"), config("point_sets", "subband")]),
        },
    ),
    seed(
        "uint8_scene_rotated_refined",
        {
            "prev_dtype": dt("uint8"),
            "h": 48,
            "w": 56,
            "angle": 34,
            "dy": 9,
            "prev_seed": 4,
            "channels": 1,
            **dict([config("refine", True), config("refine_pyramid", 2)]),
        },
    ),
    seed("int16_scene_shifted", {"prev_dtype": dt("int16"), "h": 40, "w": 36, "dy": 7, "dx": 9, "prev_seed": 5}),
    seed(
        "bigendian_uint16_strided",
        {
            "prev_dtype": dt(">u2"),
            "h": 40,
            "w": 40,
            "angle": 25,
            "prev_layout": layout("step"),
            "curr_layout": layout("unaligned"),
            **dict([config(fz.c.LEVEL, 1)]),
        },
    ),
    seed(
        "uint16_raw_bytes",
        {"prev_dtype": dt("uint16"), "h": 24, "w": 24, "prev_pattern": PATTERN["bytes"], "pairing": PAIRING["same"]},
        rng.integers(0, 256, 24 * 24 * 2, dtype=np.uint8).tobytes(),
    ),
    seed("bool_frame_refused", {"prev_dtype": dt("bool"), "h": 8, "w": 8}),
    seed("empty_frame", {"prev_dtype": dt("uint8"), "h": 0, "w": 5}),
    seed("too_small_frame", {"prev_dtype": dt("float32"), "h": 3, "w": 3}),
    seed("one_dimensional", {"prev_dtype": dt("uint16"), "h": 4, "w": 8, "dims": index(fz.DIMS, "1d")}),
    seed("three_dimensional", {"prev_dtype": dt("uint8"), "h": 8, "w": 8, "dims": index(fz.DIMS, "3d"), "channels": 3}),
    seed("object_frame", {"prev_dtype": dt("object"), "h": 8, "w": 8}),
    seed(
        "shape_mismatch",
        {"prev_dtype": dt("uint8"), "h": 16, "w": 16, "pairing": PAIRING["other"], "curr_h": 20, "curr_w": 16},
    ),
    seed(
        "wrong_masks",
        {
            "prev_dtype": dt("uint8"),
            "h": 16,
            "w": 16,
            "prev_mask": mask("wrong_shape"),
            "curr_mask": mask("wrong_dtype"),
        },
    ),
    seed("config_refused", {"prev_dtype": dt("uint8"), "h": 16, "w": 16, **bad_config("alpha", 1.0)}),
]


# The bugs the fuzzer found, each as the smallest input of the current format that reaches it.
CRASHES = [
    # EstimatorConfig(min_area=2**64) was accepted and the first estimate raised OverflowError.
    seed("config_int_beyond_u64", {"prev_dtype": dt("uint8"), "h": 40, "w": 40, **bad_config("min_area", 2**64)}),
    # A big-endian float16 frame was refused with TypeError; its native copy is accepted.
    seed("bigendian_float16_frame", {"prev_dtype": dt(">f2"), "h": 40, "w": 40, "pairing": PAIRING["same"]}),
    # A bool mask holding the byte 2 (True to NumPy) was read as False by the core.
    seed(
        "bool_mask_byte_2",
        {
            "prev_dtype": dt("uint8"),
            "h": 40,
            "w": 40,
            "dy": 9,
            "dx": 10,
            "prev_seed": 3,
            "prev_mask": mask("noncanonical"),
        },
    ),
    # compensate(..., fill=10**400) raised OverflowError (found by the property tests).
    seed(
        "compensate_fill_huge_int",
        {"prev_dtype": dt("uint8"), "h": 40, "w": 40, "prev_seed": 3, "fill": index(fz.c.FILLS, 10**400)},
    ),
]


def write(directory: Path, prefix: str, seeds) -> None:
    """The seeds as ``prefix + name``, replacing the files of an older input format there."""
    directory.mkdir(exist_ok=True)
    for old in directory.glob(f"{prefix}*"):
        old.unlink()
    for name, data, values in seeds:
        case = fz.decode(data)
        for field, _ in fz.HEADER:
            got, want = case.header[field], values.get(field, 0)
            assert got == want, (name, field, got, want)
        fz.TestOneInput(data)
        (directory / f"{prefix}{name}").write_bytes(data)
        print(f"{directory.name}/{prefix}{name}: {len(data)} bytes, prev {case.prev.dtype} {case.prev.shape}")


def main() -> None:
    write(HERE / "corpus", "seed_", SEEDS)
    write(HERE / "crashes", "crash_", CRASHES)


if __name__ == "__main__":
    main()
