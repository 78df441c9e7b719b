"""The end-to-end accuracy protocol: the per-scene mean error of ``estimate_motion`` on random rigid
motions of the shared Middlebury scenes, which ``tests/test_end_to_end.py`` pins against the paper's
Table 1 and whose table this command prints:

    python -m egocomp.lab.end_to_end            # default configuration
    python -m egocomp.lab.end_to_end --paper    # EstimatorConfig.paper(), the paper as written
    python -m egocomp.lab.end_to_end --no-seed  # EstimatorConfig(refine_seed=False): no paper start

``--pairs N`` sets the pairs a scene (20 by default), ``--json FILE`` also writes the table to FILE
(``docs/results/make_results.py`` reads it to write the accuracy page), and ``--data DIR`` names
the shared data (default: ``$EGOCOMP_DATA``).

Each Middlebury ground-truth disparity is warped by a random rigid motion (rotation −10…10°,
translation −15…15 px) with ``cv2.warpAffine(disparity, M, flags=INTER_NEAREST, borderValue=0)``
(0 = unknown), M built as the conventions say, and the motion is estimated back.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..config import EstimatorConfig
from ..data import PathLike
from ..data import data_dir as shared_data_dir
from ..estimator import estimate_motion

SCENES = (
    "tsukuba",
    "venus",
    "sawtooth",
    "map",
    "barn1",
    "barn2",
    "bull",
    "poster",
    "teddy",
    "cones",
    "art",
    "dolls",
    "reindeer",
    "cloth3",
    "wood2",
)
PAPER_TABLE_1 = (0.45, 1.18, 0.79)  # the proposed method's mean |error|: rotation °, x px, y px


def data_dir(path: PathLike | None = None) -> Path:
    """The shared data (:func:`egocomp.data.data_dir` of ``path``), which must hold the Middlebury scenes."""
    path = shared_data_dir(path)
    if not (path / "middlebury").is_dir():
        raise FileNotFoundError(f"no Middlebury scenes at {path / 'middlebury'}")
    return path


def disparity(scene: str, *, data: PathLike | None = None) -> np.ndarray:
    """A scene's uint8 ground-truth disparity (0 = unknown), from :func:`data_dir` of ``data``."""
    d = cv2.imread(str(data_dir(data) / "middlebury" / scene / "disparity.png"), cv2.IMREAD_UNCHANGED)
    if d is None:
        raise FileNotFoundError(scene)
    return d


def warp(depth: np.ndarray, rotation_deg: float, tx: float, ty: float) -> np.ndarray:
    """``depth`` carried by the motion ``(rotation_deg, tx, ty)``, nearest-neighbour, 0 where the view is new."""
    h, w = depth.shape
    m = np.asarray(cv2.getRotationMatrix2D(((w - 1) / 2, (h - 1) / 2), rotation_deg, 1.0), dtype=np.float64)
    m[:, 2] += (tx, ty)
    return cv2.warpAffine(depth, m, (w, h), flags=cv2.INTER_NEAREST, borderValue=0)


@dataclass
class SceneResult:
    scene: str
    errors: np.ndarray  # (n_ok, 3) |error| in rotation °, x px, y px
    failures: list[str]  # the reasons of the pairs that were not estimated


def run_scene(
    scene: str, config: EstimatorConfig, pairs: int, seed: int = 0, *, data: PathLike | None = None
) -> SceneResult:
    """``pairs`` random rigid motions of ``scene``, estimated back with ``config``."""
    rng = np.random.default_rng([seed, SCENES.index(scene)])
    d = disparity(scene, data=data)
    errors, failures = [], []
    for _ in range(pairs):
        rot, tx, ty = rng.uniform(-10, 10), rng.uniform(-15, 15), rng.uniform(-15, 15)
        m = estimate_motion(d, warp(d, rot, tx, ty), config=config)
        if m.ok:
            errors.append((abs(m.rotation_deg - rot), abs(m.tx - tx), abs(m.ty - ty)))
        else:
            failures.append(m.reason)
    return SceneResult(scene, np.array(errors).reshape(-1, 3), failures)


def as_json(results: list[SceneResult], *, config: str, pairs: int) -> dict:
    """The table as a JSON document: per scene and over all pairs, the mean |error| (rotation °,
    x px, y px) of the estimated pairs and the reasons of the others."""

    def mean(errors: np.ndarray) -> list[float] | None:
        return [float(v) for v in errors.mean(axis=0)] if len(errors) else None

    everything = np.concatenate([r.errors for r in results])
    return {
        "config": config,
        "pairs_per_scene": pairs,
        "scenes": [
            {
                "scene": r.scene,
                "estimated": len(r.errors),
                "mean": mean(r.errors),
                "failures": {reason: r.failures.count(reason) for reason in dict.fromkeys(r.failures)},
            }
            for r in results
        ],
        "all": {"estimated": len(everything), "mean": mean(everything)},
        "paper_table_1": list(PAPER_TABLE_1),
    }


def main(argv: list[str] | None = None) -> int:
    """Print the table (and write it with ``--json FILE``); the exit status."""
    parser = argparse.ArgumentParser(
        prog="python -m egocomp.lab.end_to_end", description="the end-to-end accuracy protocol, per scene"
    )
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--paper", action="store_true", help="EstimatorConfig.paper(), the paper as written")
    which.add_argument(
        "--no-seed", action="store_true", help="EstimatorConfig(refine_seed=False): no start from the paper's estimate"
    )
    parser.add_argument("--pairs", type=int, default=20, help="pairs a scene (default: %(default)s)")
    parser.add_argument("--json", metavar="FILE", help="also write the table to FILE as JSON")
    parser.add_argument("--data", metavar="DIR", help="the shared data directory (default: $EGOCOMP_DATA)")
    args = parser.parse_args(argv)
    name = "paper" if args.paper else "no-seed" if args.no_seed else "default"
    config = {
        "paper": EstimatorConfig.paper(),
        "no-seed": EstimatorConfig(refine_seed=False),
        "default": EstimatorConfig(),
    }[name]
    pairs = args.pairs
    try:
        data_dir(args.data)
    except FileNotFoundError as exc:
        print(f"python -m egocomp.lab.end_to_end: {exc}", file=sys.stderr)
        return 2
    print(f"{'scene':10} {'rot °':>7} {'x px':>7} {'y px':>7}  not estimated   ({pairs} pairs a scene)")
    results = []
    for scene in SCENES:
        r = run_scene(scene, config, pairs, data=args.data)
        results.append(r)
        if len(r.errors):
            e = r.errors.mean(axis=0)
            print(f"{scene:10} {e[0]:7.3f} {e[1]:7.3f} {e[2]:7.3f}  {len(r.failures):3}")
        else:
            print(f"{scene:10} {'-':>7} {'-':>7} {'-':>7}  {len(r.failures):3}  ({r.failures[0]})")
    e = np.concatenate([r.errors for r in results])
    mean = e.mean(axis=0)
    print(
        f"{'all':10} {mean[0]:7.3f} {mean[1]:7.3f} {mean[2]:7.3f}  over {len(e)} estimated pairs; "
        f"paper's Table 1: {PAPER_TABLE_1[0]}, {PAPER_TABLE_1[1]}, {PAPER_TABLE_1[2]}"
    )
    if args.json:
        doc = as_json(results, config=name, pairs=pairs)
        Path(args.json).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
