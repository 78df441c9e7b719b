"""The camera path's cost against the recording's length: every mode of :mod:`egocomp.trajectory`
on a synthetic walk of 120, 1 000 and 10 000 frames at 640×480 (a pan with sway, bob and roll),
pushed frame by frame as a stream does:

    python benches/path_solver.py [--json FILE] [--frames 120,1000,10000]

Each figure is the whole stream's CPU time over its frames, in ms a frame, one run (the solver is
HiGHS's dual simplex, one thread, through highspy). CPU time, not wall time, so that a shared
machine's load counts less; highspy's import (once a process) is not counted.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import highspy  # noqa: F401  (imported once, before the clock starts)
import numpy as np
from egocomp import Motion
from egocomp import trajectory as paths

SHAPE = (480, 640)
MODES = {
    "L1Path() (offline, crop 0.8)": paths.L1Path(),
    "L1Path(crop='auto')": paths.L1Path(crop="auto"),
    "live() (receding horizon, 15 frames)": paths.live(),
    "Causal(25, crop=0.8)": paths.Causal(25, crop=0.8),
    "Centred(25)": paths.Centred(25),
}


def walk(n: int, seed: int = 0) -> list[Motion]:
    """A head walking at 3 px a frame, swaying, bobbing and rolling with each step (30 frames a
    cycle), with a slow turn."""
    rng = np.random.default_rng(seed)
    k = np.arange(n, dtype=float)
    step = 2 * np.pi * k / 30
    x = 3.0 * k + 8.0 * np.sin(step) + rng.normal(0, 1.0, n)
    y = 4.0 * np.sin(2 * step) + rng.normal(0, 1.0, n)
    a = 5.0 * np.sin(2 * np.pi * k / 600) + 2.0 * np.sin(step) + rng.normal(0, 0.2, n)
    return [Motion(a_, x_, y_, shape=SHAPE) for x_, y_, a_ in zip(x, y, a)]


def ms_a_frame(mode: paths.Mode, cumulative: list[Motion]) -> float:
    start = time.process_time()
    smoother = mode.smoother(SHAPE)
    done = sum(len(smoother.push(c)) for c in cumulative) + len(smoother.finish())
    assert done == len(cumulative)
    return (time.process_time() - start) * 1e3 / len(cumulative)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", help="write the figures here")
    parser.add_argument("--frames", default="120,1000,10000", help="the lengths (default: %(default)s)")
    args = parser.parse_args()
    lengths = [int(v) for v in args.frames.split(",")]
    rows = []
    print("| mode | " + " | ".join(f"{n} frames" for n in lengths) + " |")
    print("| --- |" + " --: |" * len(lengths))
    for name, mode in MODES.items():
        ms = [ms_a_frame(mode, walk(n)) for n in lengths]
        rows.append({"mode": name, "frames": lengths, "ms_per_frame": ms})
        print(f"| {name} | " + " | ".join(f"{v:.2f}" for v in ms) + " |", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
