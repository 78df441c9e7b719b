"""The estimator on a real recording: the shared hand-held Kinect clip (TUM RGB-D freiburg1_rpy,
the first 120 frames, uint16 range), scored by ITF (``egocomp.lab.real``) as a stabiliser is; and
the scoring itself."""

from __future__ import annotations

import json

import cv2
import egocomp
import numpy as np
import pytest
from egocomp.cli import main
from egocomp.lab import real


@pytest.fixture(scope="module")
def clip(data_dir) -> real.Recording:
    """The first 40 frames of the shared clip."""
    return real.load_recording(data_dir / "tum_fr1_rpy", frames=40)


def test_the_tum_layout_pairs_colour_and_depth_by_timestamp(data_dir):
    rec = real.load_recording(data_dir / "tum_fr1_rpy")
    # The data's README: 120 colour frames, each with a depth frame within 20 ms.
    assert len(rec.depth) == len(rec.gray) == 120
    assert all(d.dtype == np.uint16 and d.shape == (480, 640) for d in rec.depth)
    assert all(g.dtype == np.uint8 and g.shape == (480, 640) for g in rec.gray)


def test_a_folder_of_frames_reads_as_the_same_recording(clip, tmp_path):
    for k in range(3):
        cv2.imwrite(str(tmp_path / f"frame-{k:06d}.depth.png"), clip.depth[k])
        cv2.imwrite(str(tmp_path / f"frame-{k:06d}.color.png"), clip.gray[k])
    rec = real.load_recording(tmp_path)
    assert len(rec.depth) == 3
    assert all(np.array_equal(a, b) for a, b in zip(rec.depth, clip.depth[:3]))
    assert all(np.array_equal(a, b) for a, b in zip(rec.gray, clip.gray[:3]))
    with pytest.raises(FileNotFoundError, match="depth.txt and rgb.txt"):
        real.load_recording(tmp_path / "nothing")


def test_range_frames_become_joint_nearness_for_the_disparity_baselines():
    prev = np.array([[0, 1000], [2000, 3000]], np.uint16)
    curr = np.array([[1000, 0], [4000, 3000]], np.uint16)
    p, c = real.nearness_u8(prev, curr)
    assert p.dtype == c.dtype == np.uint8
    assert (p[0, 0], c[0, 1]) == (0, 0)  # no reading
    assert p[0, 1] == c[0, 0] == 255 and c[1, 0] == 1  # the nearest and the farthest of the pair
    assert p[1, 0] > p[1, 1] == c[1, 1]


def test_a_stream_estimates_every_real_pair_and_harms_none(clip):
    (row,) = real.score(clip, ["egocomp-stream"], [1])
    assert (row.pairs, row.not_ok, row.harmed) == (39, 0.0, 0.0), row
    # Measured: +9.12 dB over these 39 pairs (raw ITF 14.5 dB); refine=True at full size: +9.42.
    assert row.gain > 7.0, row


def test_the_paper_default_fails_most_real_pairs(clip):
    # Why the refinement is there: walls and desks reach the frame's edge, so the paper's
    # estimate has no object wholly in view in most real pairs.
    motions = [egocomp.estimate_motion(p, c) for p, c in zip(clip.depth, clip.depth[1:])]
    failed = [m.failure for m in motions if not m.ok]
    assert len(failed) > len(motions) / 2
    assert egocomp.Failure.NOT_IMPROVED not in failed


def test_egocomp_evaluate_real_writes_the_itf_table(data_dir, tmp_path, capsys):
    args = ["evaluate", "--real", str(data_dir / "tum_fr1_rpy"), "--quick", "--strides", "1,2"]
    assert main([*args, "--methods", "egocomp-stream,ecc", "--out", str(tmp_path)]) == 0
    rows = json.loads((tmp_path / "real.json").read_text())
    assert [(r["method"], r["stride"]) for r in rows] == [
        ("egocomp-stream", 1),
        ("ecc", 1),
        ("egocomp-stream", 2),
        ("ecc", 2),
    ]
    assert all(r["pairs"] == (11 if r["stride"] == 1 else 5) for r in rows)
    assert all(r["gain"] > 3.0 for r in rows), rows  # both align a real hand-held pair
    assert "| tum_fr1_rpy | 1 | ecc |" in capsys.readouterr().out
    assert main(["evaluate", "--real", str(tmp_path), "--out", str(tmp_path)]) == 2
    assert main([*args, "--strides", "0", "--out", str(tmp_path)]) == 2
    assert main([*args, "--intrinsics", "1,2", "--out", str(tmp_path)]) == 2


FREIBURG1 = real.Camera(517.3, 516.5, 318.6, 255.3)  # the shared data's README


def test_a_6dof_motion_projects_onto_the_in_plane_model():
    depth = np.full((480, 640), 2.0)  # a wall 2 m away
    c, s = np.cos(np.radians(5.0)), np.sin(np.radians(5.0))
    roll = np.eye(4)
    roll[:2, :2] = [[c, -s], [s, c]]  # about the optical axis: clockwise on screen (y is down)
    m = real.in_plane(roll, depth, FREIBURG1)
    assert m.ok and abs(m.rotation_deg + 5.0) < 0.01, m  # fx and fy differ a little: not a rigid map
    shift = np.eye(4)
    shift[0, 3] = 0.1  # 10 cm along x at 2 m: fx · 0.1 / 2 pixels
    m = real.in_plane(shift, depth, FREIBURG1)
    assert abs(m.rotation_deg) < 1e-9 and abs(m.tx - 517.3 * 0.05) < 1e-6 and abs(m.ty) < 1e-6, m


def test_opencv_odometry_aligns_the_real_pairs(clip):
    rec = real.Recording(clip.name, clip.depth[:8], clip.gray[:8])
    rows = real.score(rec, ["odometry-depth", "odometry-rgbd"], [1], FREIBURG1)
    assert all(r.not_ok == 0.0 and r.gain > 5.0 for r in rows), rows
    with pytest.raises(ValueError, match="intrinsics"):
        real.score(rec, ["odometry-depth"], [1])
