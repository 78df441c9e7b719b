"""Throughput of ``egocomp batch``: recordings a minute on a LocalCluster of 1 and 2 workers, and
the overhead a recording against a plain loop in one process.

    python benches/batch_throughput.py [--json FILE] [--frames N] [--recordings N]

The recordings are walking-gait sequences (sway, bob and roll, as ``egocomp evaluate`` makes them)
of the first shared Middlebury scenes at their own size, written as ``.npz`` stacks (depth and
image). Every run writes each recording's motion CSV and summary; the plain loop calls
``egocomp.pipeline.stabilize`` on each in turn, as ``egocomp stabilize`` does. This process runs
with ``RAYON_NUM_THREADS=1``, as each worker does, so that the loop and one worker do the same work
and their difference is the batch's overhead. Each cluster is started, and its workers import
egocomp, before its clock starts (that start-up is timed apart); each run starts from an empty
output folder.
"""

from __future__ import annotations

import os

os.environ["RAYON_NUM_THREADS"] = "1"  # before egocomp's core starts its pool: as a worker's

import argparse
import json
import platform
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from distributed import Client
from egocomp import batch, io, pipeline
from egocomp.lab import evaluation


def recordings(folder: Path, count: int, frames: int) -> list[Path]:
    out = []
    for scene in evaluation.scene_names()[:count]:
        disparity, image = evaluation.load_scene(scene)
        seq = evaluation.gait_sequence(disparity, image, frames=frames, period=30, scene=scene)
        path = folder / f"{scene}.npz"
        np.savez(path, depth=np.stack(seq.depths), image=np.stack(seq.images))
        out.append(path)
    return out


def plain(paths: list[Path], out: Path) -> float:
    start = time.perf_counter()
    for p in paths:
        (out / p.stem).mkdir(parents=True)
        pipeline.stabilize(io.open_recording(p), motions=out / p.stem / "motions.csv")
    return time.perf_counter() - start


def _warm() -> None:
    """What a worker imports for its first recording."""
    import egocomp.batch
    import egocomp.io.files
    import egocomp.pipeline  # noqa: F401


def on_cluster(paths: list[Path], out: Path, workers: int) -> tuple[float, float]:
    start = time.perf_counter()
    with batch.local_cluster(workers) as cluster:
        with Client(cluster) as client:
            client.wait_for_workers(workers)
            client.run(_warm)
            startup = time.perf_counter() - start
            start = time.perf_counter()
            rows = batch.run(paths, out, client)
            seconds = time.perf_counter() - start
    if any(r["status"] != "done" for r in rows):
        raise RuntimeError(f"not every recording was stabilised: {rows}")
    return seconds, startup


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", help="write the figures here")
    parser.add_argument("--recordings", type=int, default=8)
    parser.add_argument("--frames", type=int, default=90, help="frames a recording (default: %(default)s)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as work:
        root = Path(work)
        paths = recordings(root, args.recordings, args.frames)
        plain_s = plain(paths, root / "plain")
        runs = {}
        for workers in (1, 2):
            out = root / f"batch-{workers}"
            seconds, startup = on_cluster(paths, out, workers)
            runs[workers] = {"seconds": seconds, "startup_s": startup, "per_minute": len(paths) * 60 / seconds}
            shutil.rmtree(out)
    doc = {
        "recordings": len(paths),
        "frames": args.frames,
        "size": "native",
        "plain_seconds": plain_s,
        "plain_per_minute": len(paths) * 60 / plain_s,
        "workers": runs,
        "overhead_ms_per_recording": (runs[1]["seconds"] - plain_s) * 1e3 / len(paths),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
    }
    print(json.dumps(doc, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
