"""egocomp.recognition: the detector on HMAX features, its training sets, saving, and the paper's
section 3.4 experiment (an object localised in a walk, without and with compensation)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from egocomp import cli
from egocomp.data import load_sample
from egocomp.recognition import Box, Detector, demo, training

HERE = Path(__file__).resolve().parent / "recognition"


@pytest.fixture(scope="module")
def sample_set():
    image = load_sample()[1]
    train = training.scene_set(image, demo.TARGET, positives=40, negatives=40, seed=0)
    held_out = training.scene_set(image, demo.TARGET, positives=20, negatives=20, seed=1)
    return train, held_out


@pytest.fixture(scope="module")
def detector(sample_set):
    train, _ = sample_set
    return Detector.train(train.positives, train.negatives, prototypes=60, seed=0)


@pytest.mark.slow
def test_the_detector_separates_held_out_crops_well_above_chance(detector, sample_set):
    _, held = sample_set
    scores = detector.score([*held.positives, *held.negatives])
    truth = np.array([True] * len(held.positives) + [False] * len(held.negatives))
    accuracy = float(np.mean((scores > 0) == truth))
    assert accuracy >= 0.9, accuracy  # chance is 0.5
    # The margin: the positives' median score lies well above the negatives'.
    assert np.median(scores[truth]) - np.median(scores[~truth]) > 1.0


@pytest.mark.slow
def test_saving_and_loading_give_the_same_scores(detector, sample_set, tmp_path):
    _, held = sample_set
    detector.save(tmp_path / "d.npz")
    again = Detector.load(tmp_path / "d.npz")
    images = held.positives[:5] + held.negatives[:5]
    np.testing.assert_array_equal(again.score(images), detector.score(images))
    with np.load(tmp_path / "d.npz", allow_pickle=False) as z:  # plain arrays: no pickle needed
        assert "weights" in z.files
    np.savez(tmp_path / "other.npz", weights=np.zeros(3))
    with pytest.raises(ValueError, match="is not a saved egocomp Detector: it lacks bias"):
        Detector.load(tmp_path / "other.npz")


@pytest.mark.slow
def test_localize_finds_the_target_in_the_reference_frame(detector):
    image = load_sample()[1]
    boxes = detector.localize(image, k=3)
    assert len(boxes) == 3 and boxes[0].score >= boxes[1].score >= boxes[2].score
    assert boxes[0].iou(Box(*map(float, demo.TARGET), 0.0)) >= 0.5
    with pytest.raises(ValueError, match="k must be >= 1, got 0"):
        detector.localize(image, k=0)


def test_the_caltech_loader_reads_the_layout():
    data = training.load_caltech(HERE / "caltech", "cup", positives=4, negatives=50, seed=3)
    assert len(data.positives) == 4 and len(data.negatives) == 6  # all 6 there are
    assert all(p.dtype == np.uint8 and p.ndim == 3 for p in data.positives + data.negatives)
    same = training.load_caltech(HERE / "caltech" / "101_ObjectCategories", "cup", positives=4, seed=3)
    assert all(np.array_equal(a, b) for a, b in zip(same.positives, data.positives))
    with pytest.raises(FileNotFoundError, match="has no laptop/"):
        training.load_caltech(HERE / "caltech", "laptop")


@pytest.mark.slow
def test_recognize_train_trains_on_caltech_and_saves(tmp_path, capsys):
    out = tmp_path / "cup.npz"
    args = [
        "recognize-train",
        "--caltech",
        str(HERE / "caltech"),
        "--class",
        "cup",
        "--prototypes",
        "20",
        "-o",
        str(out),
    ]
    assert cli.main(args) == 0
    assert "trained on 6 positives and 6 negatives" in capsys.readouterr().out
    assert Detector.load(out).weights.shape == (20,)
    assert cli.main(["recognize-train", "--caltech", str(HERE / "caltech")]) == 2


@pytest.mark.slow
def test_the_demo_runs_and_compensation_improves_the_reference_frame_hit_rate(tmp_path, capsys):
    result = demo.run(frames=8, prototypes=60)
    assert result.frames == 8
    assert result.hit_rate["compensated"] > result.hit_rate["raw"]
    assert result.jitter_px["compensated"] < result.jitter_px["raw"]
    path = demo.figure(result, tmp_path / "boxes.png")
    assert path.stat().st_size > 10_000
    code = cli.main(["recognize-demo", "--frames", "3", "--json", str(tmp_path / "r.json")])
    assert code == 0
    doc = json.loads((tmp_path / "r.json").read_text())
    for key in ("jitter_px", "hit_rate", "hit_rate_own_frame"):
        assert set(doc[key]) == {"raw", "compensated"}
    assert set(doc["ms_per_frame"]) == {"recognition", "compensation"}
    assert "hit rate (reference frame)" in capsys.readouterr().out


# --- at the paper's resolution -----------------------------------------------------------------

PAPER_SIZE = (176, 144)  # (W, H): the SR4000's frame


def _scaled(size):
    """The sample image resized to ``size`` (W, H), and the target's box scaled with it."""
    cv2 = pytest.importorskip("cv2")
    image = load_sample()[1]
    w, h = size
    fx, fy = w / image.shape[1], h / image.shape[0]
    x, y, bw, bh = demo.TARGET
    return cv2.resize(image, size, interpolation=cv2.INTER_AREA), (
        round(x * fx),
        round(y * fy),
        round(bw * fx),
        round(bh * fy),
    )


def test_the_detector_finds_the_target_among_distractors_at_176x144():
    image, box = _scaled(PAPER_SIZE)
    assert box[2] < 68 and box[3] < 68  # smaller than Serre et al.'s widest prototype needs
    train = training.scene_set(image, box, positives=40, negatives=40, shift_px=1.5, seed=0)
    held = training.scene_set(image, box, positives=20, negatives=20, shift_px=1.5, seed=1)
    detector = Detector.train(train.positives, train.negatives, prototypes=60, seed=0)
    # The prototypes fit the crops' C1 grid: at most min(H, W) // 4 - 1 units in the finest band.
    assert detector.hmax.prototype_sizes.max() == min(box[2:]) // 4 - 1
    scores = detector.score([*held.positives, *held.negatives])
    truth = np.array([True] * len(held.positives) + [False] * len(held.negatives))
    assert float(np.mean((scores > 0) == truth)) >= 0.9  # chance is 0.5
    boxes = detector.localize(image, k=3)
    assert boxes[0].iou(Box(*map(float, box), 0.0)) >= 0.5
    # The rest of the scene (the distractors) scores below the target.
    assert boxes[0].score > 0 > boxes[1].score


def test_train_accepts_crops_down_to_16_pixels_and_refuses_smaller():
    image, _ = _scaled(PAPER_SIZE)
    crops = training.scene_set(image, (60, 40, 16, 16), positives=6, negatives=6, seed=0)
    detector = Detector.train(crops.positives, crops.negatives, prototypes=9, seed=0)
    assert sorted(set(detector.hmax.prototype_sizes)) == [1, 2, 3]  # 4, 8, 12, 16 scaled by 3/16
    assert detector.score(crops.positives[:2]).shape == (2,)
    small = training.scene_set(image, (60, 40, 15, 20), positives=2, negatives=2, seed=0)
    with pytest.raises(ValueError, match=r"positives\[0\] must be at least 16 × 16 pixels, got shape \(20, 15, 3\)"):
        Detector.train(small.positives, small.negatives, prototypes=4, seed=0)
