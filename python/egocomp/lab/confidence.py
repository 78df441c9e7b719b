"""Whether ``Motion.confidence`` predicts the error: confidence against a measured quality, per pair.

With the default ``EstimatorConfig()`` a motion's confidence is ``1 / (1 + u)``, with ``u`` the
end-point error the alignment's Gauss–Newton covariance predicts (pixels); for the paper's estimate
alone (``"egocomp-seed"``: ``max_pixels=0, refine=False``) it is
the inlier fraction of the ellipse estimates. A confidence means something if a higher one goes with
a smaller error. This module measures that:

- on the evaluation's ground-truth gait sequences (:func:`egocomp.lab.evaluation.evaluate`, the
  Middlebury scenes at 176×144 and native size), :func:`collect` pairs each estimated pair's
  confidence with its :func:`end_point_error` against the true motion;
- on a real recording without ground truth (:func:`collect_real`), with each pair's PSNR gain after
  compensation (:mod:`egocomp.lab.real`'s per-pair ITF gain), where a higher confidence should go
  with a larger gain;

and :func:`summarise` gives a table of confidence deciles (bounds, pairs, median and 90th
percentile of the quality) with Spearman's rank correlation and its p-value. Only estimated pairs
(``ok``) enter: a failed pair has confidence 0 by definition, and is counted apart.

Beside the shipped confidence, the gait pairs also get a candidate computed here from the two
depth frames, :func:`cost_ratio` (1 − the alignment's mean Huber residual after the motion over the
identity's), to compare with.

``python -m egocomp.lab.confidence --out DIR`` runs both and writes ``confidence.json`` and
``confidence.md``; ``docs/results/make_results.py --only confidence`` makes the docs page from it.
Needs the ``eval`` extra (OpenCV, SciPy).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..compensation import compensate
from ..motion import Motion, rigid_rows
from . import evaluation, real

METHODS = ("egocomp", "egocomp-seed")  # the default, and the paper's estimate alone
DECILES = 10
HUBER = 8.0  # levels: the core's Huber scale (rust/refinement/mod.rs)


def end_point_error(estimate: Motion, truth: Motion) -> float:
    """The largest distance, over the frame's four corners, between where ``estimate`` and
    ``truth`` carry a corner (pixels). Both motions are rigid, so their difference is affine and
    this is also the largest end-point error over the whole frame."""
    h, w = truth.shape
    corners = np.array([[0.0, 0.0, 1.0], [w - 1.0, 0.0, 1.0], [0.0, h - 1.0, 1.0], [w - 1.0, h - 1.0, 1.0]]).T
    shape = truth.shape
    e = np.array(rigid_rows(estimate.rotation_deg, estimate.tx, estimate.ty, shape))
    return float(np.max(np.hypot(*((e - truth.matrix) @ corners))))


def cost_ratio(prev: np.ndarray, curr: np.ndarray, motion: Motion) -> float:
    """A candidate confidence from two uint8 disparity frames: 1 − (the mean Huber loss, scale
    :data:`HUBER` levels, of ``prev − curr`` compensated by ``motion``, nearest-neighbour, over the
    pixels valid in both) / (the same of the identity), clipped to [0, 1]. 1 is a perfect
    alignment, 0 one no better than doing nothing."""

    def cost(warped: np.ndarray) -> float:
        both = (prev > 0) & (warped > 0)
        a = np.abs(prev.astype(np.float64)[both] - warped.astype(np.float64)[both])
        return float(np.mean(np.where(a <= HUBER, 0.5 * a * a, HUBER * (a - 0.5 * HUBER)))) if a.size else math.nan

    after, before = cost(compensate(curr, motion, interpolation="nearest", fill=0)), cost(curr)
    if not math.isfinite(after) or not before > 0:
        return 0.0
    return float(min(1.0, max(0.0, 1.0 - after / before)))


@dataclass(frozen=True)
class Pairs:
    """Per pair of one group: confidence and quality, for the estimated pairs.

    Attributes
    ----------
    group : str
        E.g. ``"egocomp 176x144"`` or ``"egocomp tum_fr1_rpy stride 3"``.
    method : str
    quality : str
        What ``quality`` holds: ``"end-point error px"`` (lower is better) or ``"PSNR gain dB"``
        (higher is better).
    confidence, quality_values : tuple of float
        Per estimated pair.
    psnr_after : tuple of float
        Real recordings only: each estimated pair's PSNR after compensation (else empty).
    candidate : tuple of float
        Gait sequences only: each estimated pair's :func:`cost_ratio` (else empty).
    failed : int
        Pairs not estimated (left out).
    """

    group: str
    method: str
    quality: str
    confidence: tuple[float, ...]
    quality_values: tuple[float, ...]
    psnr_after: tuple[float, ...] = ()
    candidate: tuple[float, ...] = ()
    failed: int = 0


@dataclass(frozen=True)
class Decile:
    """One confidence decile: pairs whose confidence's (average) rank falls in it."""

    low: float
    high: float
    pairs: int
    median: float
    p90: float


@dataclass(frozen=True)
class Summary:
    """:func:`summarise` of one group: the deciles (lowest confidence first), Spearman's rho
    between confidence and quality and its p-value (NaN when either is constant)."""

    group: str
    method: str
    quality: str
    pairs: int
    failed: int
    rho: float
    p_value: float
    deciles: tuple[Decile, ...]
    rho_psnr_after: float | None = None  # real recordings: rho of confidence with the PSNR after
    rho_candidate: float | None = None  # gait sequences: rho of cost_ratio with the quality
    p_candidate: float | None = None


def deciles(confidence: Sequence[float], quality: Sequence[float], n: int = DECILES) -> list[Decile]:
    """Confidence deciles of equal rank width: a pair's decile is ``floor(n · (rank − ½) / N)`` of
    its average rank, so tied confidences share a decile and a decile may be empty (dropped) or
    larger than N / n."""
    from scipy.stats import rankdata

    c, q = np.asarray(confidence, np.float64), np.asarray(quality, np.float64)
    if c.size == 0:
        return []
    which = np.minimum(n - 1, np.floor((rankdata(c) - 0.5) * n / c.size)).astype(int)
    out = []
    for k in range(n):
        sel = which == k
        if sel.any():
            out.append(
                Decile(
                    float(c[sel].min()),
                    float(c[sel].max()),
                    int(sel.sum()),
                    float(np.median(q[sel])),
                    float(np.percentile(q[sel], 90)),
                )
            )
    return out


def _spearman(a: Sequence[float], b: Sequence[float]) -> tuple[float, float]:
    from scipy.stats import spearmanr

    if len(a) < 3 or np.ptp(a) == 0 or np.ptp(b) == 0:
        return math.nan, math.nan
    r = spearmanr(a, b)
    return float(r.statistic), float(r.pvalue)


def summarise(pairs: Pairs) -> Summary:
    """The deciles and Spearman's rho of one group."""
    rho, p = _spearman(pairs.confidence, pairs.quality_values)
    after = _spearman(pairs.confidence, pairs.psnr_after)[0] if pairs.psnr_after else None
    cand, p_cand = _spearman(pairs.candidate, pairs.quality_values) if pairs.candidate else (None, None)
    return Summary(
        pairs.group,
        pairs.method,
        pairs.quality,
        len(pairs.confidence),
        pairs.failed,
        rho,
        p,
        tuple(deciles(pairs.confidence, pairs.quality_values)),
        after,
        cand,
        p_cand,
    )


def from_results(
    results: evaluation.Results, *, frames: dict[tuple[str, str], list[np.ndarray]] | None = None
) -> list[Pairs]:
    """The (confidence, end-point error) of every estimated pair of an evaluation's results, one
    group per method and size; with ``frames`` (a sequence's depth frames by (scene, size)), each
    pair's :func:`cost_ratio` too."""
    keys = [(m, s.size) for s in results.sequences for m in results.methods]
    out = []
    for method, size in dict.fromkeys(keys):
        conf, err, cand, failed = [], [], [], 0
        for seq in results.sequences:
            if method not in seq.runs or seq.size != size:
                continue
            depths = None if frames is None else frames[seq.scene, seq.size]
            for k, (est, truth) in enumerate(zip(seq.runs[method].estimates, seq.inter)):
                if not est.ok:
                    failed += 1
                    continue
                conf.append(est.confidence)
                err.append(end_point_error(est, truth))
                if depths is not None:
                    cand.append(cost_ratio(depths[k], depths[k + 1], est))
        group = f"{method} {size}"
        out.append(
            Pairs(group, method, "end-point error px", tuple(conf), tuple(err), candidate=tuple(cand), failed=failed)
        )
    return out


def collect(
    *,
    scenes: Iterable[str] | None = None,
    methods: Iterable[str] = METHODS,
    sizes: Iterable[evaluation.Size] = (evaluation.SR4000, None),
    frames: int = 30,
    workers: int | None = None,
    data_dir: Path | str | None = None,
) -> list[Pairs]:
    """Run ``methods`` on the evaluation's gait sequences (:func:`egocomp.lab.evaluation.evaluate`,
    its defaults: every shared scene, 30 frames, 176×144 and native) and pair each estimated pair's
    confidence with its :func:`end_point_error` and :func:`cost_ratio`; one group per method and
    size."""
    scenes = list(evaluation.scene_names(data_dir=data_dir) if scenes is None else scenes)
    sizes = list(sizes)
    results = evaluation.evaluate(
        scenes=scenes,
        methods=methods,
        sizes=sizes,
        kinds=("gait",),
        frames=frames,
        workers=workers,
        progress=False,
        data_dir=data_dir,
    )
    depths = {}
    for scene in scenes:
        disparity, image = evaluation.load_scene(scene, data_dir=data_dir)
        for size in sizes:  # the evaluation's own sequences again (no sensor effects, seed 0)
            seq = evaluation.gait_sequence(disparity, image, frames=frames, size=size, scene=scene)
            depths[scene, evaluation.size_label(size)] = seq.depths
    return from_results(results, frames=depths)


def collect_real(
    recording: real.Recording, *, methods: Iterable[str] = METHODS, strides: Iterable[int] = (1, 3)
) -> list[Pairs]:
    """On a real recording: each estimated pair's confidence with its PSNR gain after compensation
    (over the area both frames cover, minus the PSNR before, as :func:`egocomp.lab.real.score`
    computes it), egocomp's methods on an :class:`~egocomp.Estimator` held for each run."""
    shape = recording.gray[0].shape
    ones = np.ones(shape, np.float32)
    everywhere = np.ones(shape, bool)
    out = []
    for stride in strides:
        idx = list(range(0, len(recording.depth) - stride, stride))
        for method in methods:
            motions, _ = real._estimates(method, recording, stride, None)
            conf, gain, after, failed = [], [], [], 0
            for k, m in zip(idx, motions):
                if not m.ok:
                    failed += 1
                    continue
                prev, curr = recording.gray[k], recording.gray[k + stride]
                before = real.psnr(prev, curr, everywhere)
                psnr = real.psnr(prev, compensate(curr, m), compensate(ones, m) > 0.999)
                conf.append(m.confidence)
                gain.append(psnr - before)
                after.append(psnr)
            group = f"{method} {recording.name} stride {stride}"
            out.append(Pairs(group, method, "PSNR gain dB", tuple(conf), tuple(gain), tuple(after), failed=failed))
    return out


# --- writing -----------------------------------------------------------------------------------


def _f(v: float | None, spec: str = ".3f") -> str:
    return "–" if v is None or not math.isfinite(v) else format(v, spec)


def markdown(summaries: Sequence[Summary]) -> str:
    """One Markdown table of deciles per group, with its rho and p-value above it."""
    lines = []
    for s in summaries:
        lines += [
            f"### {s.group}",
            "",
            f"{s.pairs} estimated pairs ({s.failed} not estimated); {s.quality} against confidence: "
            f"Spearman's rho {_f(s.rho)} (p = {_f(s.p_value, '.2g')})"
            + (f"; rho with the PSNR after compensation {_f(s.rho_psnr_after)}" if s.rho_psnr_after is not None else "")
            + (
                f"; the candidate cost ratio's rho {_f(s.rho_candidate)} (p = {_f(s.p_candidate, '.2g')})"
                if s.rho_candidate is not None
                else ""
            )
            + ".",
            "",
            f"| decile | confidence | pairs | median {s.quality} | 90th pct {s.quality} |",
            "| --: | --- | --: | --: | --: |",
        ]
        for k, d in enumerate(s.deciles, 1):
            lines.append(f"| {k} | {d.low:.3f}–{d.high:.3f} | {d.pairs} | {d.median:.2f} | {d.p90:.2f} |")
        lines.append("")
    return "\n".join(lines)


def _number(v: float | None) -> float | None:
    return v if v is None or math.isfinite(v) else None


def write(summaries: Sequence[Summary], pairs: Sequence[Pairs], out_dir: Path | str) -> dict[str, Path]:
    """``confidence.md`` and ``confidence.json`` (the summaries and every pair) in ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"md": out / "confidence.md", "json": out / "confidence.json"}
    paths["md"].write_text(markdown(summaries), encoding="utf-8")
    doc = {
        "summaries": [
            {
                **asdict(s),
                "rho": _number(s.rho),
                "p_value": _number(s.p_value),
                "rho_psnr_after": _number(s.rho_psnr_after),
                "rho_candidate": _number(s.rho_candidate),
                "p_candidate": _number(s.p_candidate),
            }
            for s in summaries
        ],
        "pairs": [asdict(p) for p in pairs],
    }
    paths["json"].write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m egocomp.lab.confidence", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="confidence", help="output directory (default: %(default)s)")
    parser.add_argument("--data", help="the shared data directory (default: $EGOCOMP_DATA)")
    parser.add_argument("--real", help="a real recording (default: tum_fr1_rpy in the shared data)")
    parser.add_argument("--workers", type=int, help="processes for the gait sequences (default: one per core)")
    parser.add_argument("--quick", action="store_true", help="2 scenes, 8 frames, 12 real frames (a smoke run)")
    args = parser.parse_args(argv)
    from .. import data

    start = time.perf_counter()
    scenes = evaluation.scene_names(data_dir=args.data)[:2] if args.quick else None
    pairs = collect(scenes=scenes, frames=8 if args.quick else 30, workers=args.workers, data_dir=args.data)
    synthetic = time.perf_counter() - start
    path = args.real or data.data_dir(args.data) / "tum_fr1_rpy"
    recording = real.load_recording(path, frames=12 if args.quick else None)
    pairs += collect_real(recording)
    summaries = [summarise(p) for p in pairs]
    paths = write(summaries, pairs, args.out)
    print(markdown(summaries))
    print(
        f"gait sequences in {synthetic:.0f} s, {recording.name} in {time.perf_counter() - start - synthetic:.0f} s; "
        "wrote " + ", ".join(str(p) for p in paths.values())
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
