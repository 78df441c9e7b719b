"""HMAX's time a frame at 176×144 (the SR4000's frame, the paper's) and 640×480, for the C2
features and the S2 maps:

    python benches/hmax_speed.py [--json FILE] [--prototypes N] [--runs N]

Prototypes are sampled from the embedded sample scene; the frames are the sample resized. Each
figure is the median of ``--runs`` calls after one warm-up call, on one OpenCV thread.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import cv2
import numpy as np
from egocomp.data import load_sample
from egocomp.recognition import HMAX

SIZES = ((176, 144), (640, 480))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", help="write the figures here")
    parser.add_argument("--prototypes", type=int, default=120)
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    _, image = load_sample()
    model = HMAX().fit_prototypes([image], n=args.prototypes, seed=0)
    rows = []
    for w, h in SIZES:
        frame = cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA)
        for name in ("features", "s2_maps"):
            call = getattr(model, name)
            call(frame)
            times = []
            for _ in range(args.runs):
                start = time.perf_counter()
                call(frame)
                times.append((time.perf_counter() - start) * 1e3)
            rows.append({"size": f"{w}x{h}", "call": name, "ms": float(np.median(times))})
    doc = {"prototypes": args.prototypes, "runs": args.runs, "rows": rows}
    print(json.dumps(doc, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
