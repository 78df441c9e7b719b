"""The Stabilizer's memory over a long stream: RSS sampled while it processes N frames.

Run: ``python benches/stabilizer_rss.py 100000`` (prints RSS in MiB every N/10 frames). The frames
are the embedded Art scene at SR4000 size (176×144), moved along a gait-like cycle, with an
all-invalid frame every 97th frame to exercise the failure path.
"""

from __future__ import annotations

import math
import sys
import time

import egocomp
import numpy as np
from egocomp.data import load_sample


def rss_mib() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096 / 2**20


def stream(n: int):
    disparity, image = load_sample()
    small = disparity[::2, ::2][:144, :176].copy()
    gray = image[::2, ::2][:144, :176].copy()
    frames = []
    for k in range(32):  # one gait cycle, reused: the stream's content is not what is measured
        phase = 2 * math.pi * k / 32
        m = egocomp.Motion(3 * math.sin(phase), 6 * math.sin(phase), 3 * math.sin(2 * phase), shape=small.shape)
        frames.append(egocomp.compensate(small, m.inverse(), interpolation="nearest"))
    blank = np.zeros_like(small)
    for i in range(n):
        yield (blank if i % 97 == 96 else frames[i % 32]), gray


def run(n: int, every: int) -> list[tuple[int, float]]:
    stab = egocomp.Stabilizer()
    samples = []
    for i, (depth, image) in enumerate(stream(n)):
        stab.process(depth, image)
        if (i + 1) % every == 0:
            samples.append((i + 1, rss_mib()))
    return samples


def main() -> int:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 100_000
    t = time.perf_counter()
    samples = run(n, max(n // 10, 1))
    for i, rss in samples:
        print(f"{i:8d} frames  RSS {rss:7.1f} MiB")
    print(
        f"growth after the first tenth: {samples[-1][1] - samples[0][1]:+.1f} MiB; "
        f"{(time.perf_counter() - t) / n * 1e3:.2f} ms a frame"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
