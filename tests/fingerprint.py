"""Every result of the core on the shared data, bit for bit, to compare two builds:

    python tests/fingerprint.py --out before.json         # with one build installed
    python tests/fingerprint.py --compare before.json     # with the other: exit 1 on any difference

It records the motions of every configuration below on the shared Middlebury scenes (two sizes, two
known motions each), a uint16 range pair made from the TUM frame, the shared real clip's first
pairs, the segmentation of each scene, the wavelet transform and ellipse fit of a patch, and the
compensation of each dtype, border and interpolation. Floats are written as ``float.hex``, so equal
means equal to the bit. The failure texts are compared on their own: they may be reworded while
every value stays the same.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import cv2
import egocomp
import numpy as np
from egocomp.lab.end_to_end import SCENES, data_dir, warp

sys.path.insert(0, str(Path(__file__).resolve().parent))
from helpers import default_to_sibling_data  # noqa: E402

# Configurations, by field name.
CONFIGS = {
    "default": {},
    "paper": None,
    "type1": {"fuzziness": "type1"},
    "refine": {"refine": True},
    "subband": {"point_sets": "subband", "centre_rotations": False},
    "type2-rejection": {"rejection": "type2"},
    "levels-db2": {"feature_input": "levels", "wavelet": "db2", "wavelet_mode": "symmetric"},
    "ground-no-denoise": {"ground_removal": True, "denoise": False, "rejection": "none"},
}
MOTIONS = ((4.0, 6.0, -3.0), (-7.5, -11.0, 9.0))
SIZES = ((176, 144), None)


def _config(changes: dict | None) -> egocomp.EstimatorConfig:
    return egocomp.EstimatorConfig.paper() if changes is None else egocomp.EstimatorConfig(**changes)


def _h(v: float) -> str:
    return float(v).hex()


def _motion(m: egocomp.Motion) -> tuple[list, str]:
    values = [
        _h(m.rotation_deg),
        _h(m.tx),
        _h(m.ty),
        bool(m.ok),
        _h(m.confidence),
        m.n_objects,
        m.n_estimates,
        m.n_inliers,
    ]
    return values, m.reason


def _digest(a: np.ndarray) -> str:
    a = np.ascontiguousarray(a)
    return hashlib.sha256(a.dtype.str.encode() + str(a.shape).encode() + a.tobytes()).hexdigest()[:16]


def _tum_clip(root: Path, n: int) -> list[np.ndarray]:
    names = [
        line.split()[1]
        for line in (root / "tum_fr1_rpy" / "depth.txt").read_text().splitlines()
        if line and not line.startswith("#")
    ]
    return [cv2.imread(str(root / "tum_fr1_rpy" / name), cv2.IMREAD_UNCHANGED) for name in names[:n]]


def fingerprint() -> tuple[dict, dict]:
    root = data_dir()
    values: dict = {}
    texts: dict = {}
    configs = {name: _config(c) for name, c in CONFIGS.items()}
    for scene in SCENES:
        full = cv2.imread(str(root / "middlebury" / scene / "disparity.png"), cv2.IMREAD_UNCHANGED)
        for size in SIZES:
            d = full if size is None else cv2.resize(full, size, interpolation=cv2.INTER_NEAREST)
            label = "native" if size is None else f"{size[0]}x{size[1]}"
            seg = egocomp.segment(d)
            values[f"segment/{scene}/{label}"] = [
                _digest(seg.levels),
                _digest(seg.valid),
                _digest(seg.labels),
                [int(t) for t in seg.thresholds],
                [repr(o) for o in seg.objects],
            ]
            for k, motion in enumerate(MOTIONS):
                curr = warp(d, *motion)
                for name, config in configs.items():
                    key = f"motion/{scene}/{label}/{k}/{name}"
                    values[key], texts[key] = _motion(egocomp.estimate_motion(d, curr, config=config))
    # The uint16 range path: the TUM frame moved by a known motion, and the real clip's first pairs.
    tum = cv2.imread(str(root / "tum_frame" / "depth.png"), cv2.IMREAD_UNCHANGED)
    for k, motion in enumerate(MOTIONS):
        curr = warp(tum, *motion)
        for name, config in configs.items():
            key = f"range/tum/{k}/{name}"
            values[key], texts[key] = _motion(egocomp.estimate_motion(tum, curr, config=config))
    clip = _tum_clip(root, 12)
    for name in ("default", "refine"):
        for k, m in enumerate(egocomp.estimate_sequence(clip, config=configs[name])):
            key = f"clip/{k}/{name}"
            values[key], texts[key] = _motion(m)
    # A stream through the Stabilizer (the estimates it reuses between frames).
    reindeer = cv2.resize(
        cv2.imread(str(root / "middlebury" / "reindeer" / "disparity.png"), cv2.IMREAD_UNCHANGED),
        (176, 144),
        interpolation=cv2.INTER_NEAREST,
    )
    stab = egocomp.Stabilizer(mode="lock")
    for k in range(12):
        phase = k / 12 * 2 * np.pi
        out = stab.process(warp(reindeer, 3 * np.sin(phase), 4 * np.sin(phase), 2.5 * np.sin(2 * phase)))
        key = f"stabilizer/{k}"
        values[key], texts[key] = _motion(out.motion)
    # Stages on their own.
    patch = cv2.resize(full, (64, 48), interpolation=cv2.INTER_NEAREST).astype(np.float64)
    for wavelet, mode in (("haar", "zero"), ("db2", "symmetric"), ("db4", "periodization")):
        coeffs = egocomp.dwt2(patch, wavelet=wavelet, level=2, mode=mode)
        values[f"dwt2/{wavelet}/{mode}"] = [_digest(coeffs[0])] + [[_digest(c) for c in d] for d in coeffs[1:]]
    ys, xs = np.nonzero(patch > patch.mean())
    fit = egocomp.fit_ellipse(np.stack([xs, ys], axis=1).astype(np.float64))
    values["fit_ellipse"] = (
        None if fit is None else [_h(v) for v in (*fit.centre, fit.semi_major, fit.semi_minor, fit.angle_deg)]
    )
    image = cv2.imread(str(root / "middlebury" / "reindeer" / "image.png"), cv2.IMREAD_COLOR)
    motion = egocomp.Motion(5.5, -7.25, 3.5, shape=image.shape[:2])
    for dtype in (np.uint8, np.uint16, np.float32, np.float64):
        img = image.astype(dtype)
        for border in ("constant", "replicate", "reflect"):
            for interpolation in ("bilinear", "nearest"):
                out = egocomp.compensate(img, motion, border=border, fill=17, interpolation=interpolation)
                values[f"compensate/{np.dtype(dtype).name}/{border}/{interpolation}"] = _digest(out)
                values[f"compensate-gray/{np.dtype(dtype).name}/{border}/{interpolation}"] = _digest(
                    egocomp.compensate(img[:, :, 1], motion, border=border, interpolation=interpolation)
                )
    return values, texts


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", help="write the fingerprint to this JSON file")
    parser.add_argument("--compare", help="compare with this JSON file; exit 1 if any value differs")
    args = parser.parse_args(argv)
    values, texts = fingerprint()
    if args.out:
        Path(args.out).write_text(json.dumps({"values": values, "texts": texts}, indent=0))
        print(f"{len(values)} results written to {args.out}")
    if args.compare:
        before = json.loads(Path(args.compare).read_text())
        old, old_texts = before["values"], before["texts"]
        differ = sorted(k for k in old.keys() | values.keys() if json.dumps(old.get(k)) != json.dumps(values.get(k)))
        reworded = sorted(
            {(old_texts[k], texts[k]) for k in old_texts.keys() & texts.keys() if old_texts[k] != texts[k]}
        )
        for before_text, after_text in reworded:
            print(f"failure text: {before_text!r} → {after_text!r}")
        for k in differ[:40]:
            print(f"DIFFERS {k}: {old.get(k)} → {values.get(k)}")
        print(f"{len(values)} results, {len(differ)} differ, {len(reworded)} failure texts reworded")
        return 1 if differ else 0
    return 0


if __name__ == "__main__":
    default_to_sibling_data()
    sys.exit(main())
