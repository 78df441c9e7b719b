"""Write the seed corpus of fuzz_estimate_motion.py into tests/fuzz/corpus/, and into
tests/fuzz/crashes/ one reproducer per bug the fuzzer found (re-encoded in the current input
format, with a descriptive name; the regression test replays both directories).

    python tests/fuzz/make_seeds.py

Each seed is encoded against the fuzz target's HEADER the way atheris's FuzzedDataProvider reads
it: control integers from the end of the input (the first one read is the last bytes, most
significant byte first), array bytes from the front. Every seed is decoded again and checked.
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
    return list(table).index(value)


DEFAULTS = {
    "curr_dtype": len(fz.DTYPES),
    "ndim": 0,
    "dy": 8,
    "dx": 8,
    "angle": 30,
    "level": index(fz.LEVELS, 2),
    "min_area": index(fz.MIN_AREAS, 16),
    "margin": index(fz.MARGINS, 8),
    "denoise": 1,
    "centre_rotations": 1,
    "alpha": index(fz.ALPHAS, 2.0),
    "shape_left": index(fz.SHAPES, 1.0),
    "shape_right": index(fz.SHAPES, 1.0),
    "rel_threshold": index(fz.REL, 0.1),
    "max_axis_ratio": index(fz.RATIOS, 0.8),
    "gate_level": index(fz.GATES, 12.0),
    "gate_area": index(fz.FRACTIONS, 0.8),
    "gate_distance": index(fz.DISTANCES, 0.2),
    "rejection_bins": index(fz.BINS, 256),
    "refine_pyramid": 3,
    "refine_iterations": index(fz.ITERATIONS, 30),
    "image_dtype": 0,
}


def scene(background: int, rects: list[tuple[int, int, int, int, int]], slope: int = 170) -> bytes:
    b = bytes([background, slope, len(rects)])
    for r in rects:
        b += bytes(r)
    return b.ljust(fz.SCENE_BYTES, b"\0")


def seed(name: str, fields: dict, *chunks: bytes) -> tuple[str, bytes, dict]:
    values = {**DEFAULTS, **fields}
    enc = Encoder()
    for field, hi in fz.HEADER:
        enc.int(values.get(field, 0), hi)
    for c in chunks:
        enc.bytes(c)
    return name, enc.data(), values


def dt(name: str) -> int:
    return index(fz.DTYPES, name)


TWO_RECTS = scene(40, [(6, 6, 12, 10, 200), (22, 20, 10, 14, 120)])
THREE_RECTS = scene(30, [(5, 5, 10, 10, 220), (20, 8, 12, 8, 150), (10, 28, 14, 12, 90)])
rng = np.random.default_rng(0)

SEEDS = [
    seed(
        "uint8_scene_shifted",
        {"prev_dtype": dt("uint8"), "h": 40, "w": 40, "prev_content": 1, "curr_content": 2, "dy": 9, "dx": 10},
        TWO_RECTS,
    ),
    seed(
        "uint16_scene_rotated_masked",
        {
            "prev_dtype": dt("uint16"),
            "h": 48,
            "w": 48,
            "prev_content": 1,
            "curr_content": 3,
            "angle": 35,
            "prev_mask": index(fz.MASKS, "true"),
            "prev_layout": index(fz.LAYOUTS, "fortran"),
            "curr_layout": index(fz.LAYOUTS, "flip"),
            "channels": 3,
        },
        THREE_RECTS,
        rng.integers(0, 256, 48 * 48 * 3, dtype=np.uint8).tobytes(),
    ),
    seed(
        "float32_holes_byteswapped_raw_mask",
        {
            "prev_dtype": dt("float32"),
            "h": 32,
            "w": 32,
            "prev_content": 3,
            "curr_content": 1,
            "prev_mask": index(fz.MASKS, "raw"),
            "prev_layout": index(fz.LAYOUTS, "byteswap"),
            "image_dtype": index(fz.IMAGE_DTYPES, "float32"),
        },
        (rng.random(32 * 32).astype(np.float32) * 5 + 0.5).tobytes(),
        bytes([1]) * (32 * 32),
    ),
    seed(
        "float64_scene_own_motion",
        {
            "prev_dtype": dt("float64"),
            "h": 33,
            "w": 41,
            "prev_content": 1,
            "curr_content": 5,
            "own_motion": 1,
            "rot": index(fz.ANGLES, 3.0),
            "tx": index(fz.ANGLES, -10.0),
            "rejection": 1,
            "point_sets": 1,
            "image_dtype": index(fz.IMAGE_DTYPES, "float64"),
        },
        THREE_RECTS,
        TWO_RECTS,
    ),
    seed(
        "uint8_scene_rotated_refined",
        {
            "prev_dtype": dt("uint8"),
            "h": 48,
            "w": 56,
            "prev_content": 1,
            "curr_content": 3,
            "angle": 34,
            "dy": 9,
            "refine": 1,
            "refine_pyramid": 2,
            "channels": 1,
        },
        THREE_RECTS,
    ),
    seed(
        "int16_scene_shifted_new_dtype",
        {"prev_dtype": dt("int16"), "h": 40, "w": 36, "prev_content": 1, "curr_content": 2, "dy": 7, "dx": 9},
        TWO_RECTS,
    ),
    seed(
        "bigendian_uint16_strided",
        {
            "prev_dtype": dt(">u2"),
            "h": 40,
            "w": 40,
            "prev_content": 1,
            "curr_content": 3,
            "angle": 25,
            "prev_layout": index(fz.LAYOUTS, "step"),
            "curr_layout": index(fz.LAYOUTS, "unaligned"),
            "level": index(fz.LEVELS, 1),
        },
        THREE_RECTS,
    ),
    seed("bool_frame_refused", {"prev_dtype": dt("bool"), "h": 8, "w": 8}, bytes(range(64))),
    seed("empty_frame", {"prev_dtype": dt("uint8"), "h": 0, "w": 5}),
    seed(
        "too_small_frame",
        {"prev_dtype": dt("float32"), "h": 3, "w": 3, "level": index(fz.LEVELS, 2)},
        np.ones(9, np.float32).tobytes(),
    ),
    seed("one_dimensional", {"prev_dtype": dt("uint16"), "h": 4, "w": 8, "ndim": 6}, bytes(range(64))),
    seed("three_dimensional", {"prev_dtype": dt("uint8"), "h": 8, "w": 8, "ndim": 7}, bytes(range(200))),
    seed("object_frame", {"prev_dtype": dt("object"), "h": 8, "w": 8}, bytes(range(64))),
    seed(
        "shape_mismatch",
        {"prev_dtype": dt("uint8"), "h": 16, "w": 16, "curr_content": 4, "dy": 10},
        bytes(range(256)),
        bytes(range(256)) * 2,
    ),
    seed(
        "wrong_masks",
        {
            "prev_dtype": dt("uint8"),
            "h": 16,
            "w": 16,
            "prev_content": 1,
            "prev_mask": index(fz.MASKS, "wrong_shape"),
            "curr_mask": index(fz.MASKS, "wrong_dtype"),
        },
        TWO_RECTS,
    ),
]


# The bugs the fuzzer found, each as the smallest input of the current format that reaches it.
CRASHES = [
    # EstimatorConfig(min_area=2**64) was accepted and the first estimate raised OverflowError.
    seed(
        "config_int_beyond_u64",
        {
            "prev_dtype": dt("uint8"),
            "h": 40,
            "w": 40,
            "prev_content": 1,
            "curr_content": 2,
            "dy": 9,
            "min_area": index(fz.MIN_AREAS, 2**64),
        },
        TWO_RECTS,
    ),
    # A big-endian float16 frame was refused with TypeError; its native copy is accepted.
    seed(
        "bigendian_float16_frame",
        {
            "prev_dtype": dt("float16"),
            "h": 40,
            "w": 40,
            "prev_content": 1,
            "curr_content": 1,
            "prev_layout": index(fz.LAYOUTS, "byteswap"),
        },
        TWO_RECTS,
    ),
    # A bool mask holding the byte 2 (True to NumPy) was read as False by the core.
    seed(
        "bool_mask_byte_2",
        {
            "prev_dtype": dt("uint8"),
            "h": 40,
            "w": 40,
            "prev_content": 1,
            "curr_content": 2,
            "dy": 9,
            "dx": 10,
            "prev_mask": index(fz.MASKS, "raw"),
        },
        TWO_RECTS,
        bytes([2]) * (40 * 40),
    ),
    # compensate(..., fill=10**400) raised OverflowError (found by the property tests).
    seed(
        "compensate_fill_huge_int",
        {
            "prev_dtype": dt("uint8"),
            "h": 40,
            "w": 40,
            "prev_content": 1,
            "curr_content": 2,
            "dy": 9,
            "fill": index(fz.FILLS, 10**400),
        },
        TWO_RECTS,
    ),
]


def write(directory: Path, prefix: str, seeds) -> None:
    directory.mkdir(exist_ok=True)
    for name, data, values in seeds:
        case = fz.decode(data)
        for field, _ in fz.HEADER:
            got, want = case.header[field], values.get(field, 0)
            assert got == want, (name, field, got, want)
        (directory / f"{prefix}{name}").write_bytes(data)
        print(f"{directory.name}/{prefix}{name}: {len(data)} bytes, prev {case.prev.dtype} {case.prev.shape}")


def main() -> None:
    write(HERE / "corpus", "seed_", SEEDS)
    write(HERE / "crashes", "crash_", CRASHES)


if __name__ == "__main__":
    main()
