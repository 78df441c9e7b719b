"""Ground truth on real recordings (``egocomp.lab.groundtruth``): the poses read and interpolated,
the true in-plane motion of a pair checked on synthetic 6-DoF motions of a real depth frame (where
the truth is exact), and the scoring on the first frames of the shared clip."""

from __future__ import annotations

import json
import math

import cv2
import egocomp
import numpy as np
import pytest
from egocomp.io import read_depth
from egocomp.lab import groundtruth as gt
from egocomp.lab import real
from helpers import pose

FREIBURG1 = real.Camera(517.3, 516.5, 318.6, 255.3)  # the shared data's README
# fx = fy: a roll about the optical axis is then exactly an in-plane rotation about the principal
# point, which is off the image centre here, so the motion has a translation too.
SQUARE = real.Camera(525.0, 525.0, 330.0, 230.0)


@pytest.fixture(scope="module")
def depth_m(data_dir) -> np.ndarray:
    """A real range frame in metres (TUM RGB-D, 19% of its pixels without a reading)."""
    return real.metres(read_depth(data_dir / "tum_frame" / "depth.png"), SQUARE)


def warp(depth_m: np.ndarray, rt: np.ndarray, camera: real.Camera) -> tuple[np.ndarray, np.ndarray]:
    """Every valid pixel of ``depth_m`` moved by ``rt`` and projected: (src, dst) pixel coordinates,
    the oracle the protocol's grid is checked against."""
    v, u = np.nonzero(np.isfinite(depth_m))
    z = depth_m[v, u].astype(np.float64)
    p = np.stack([(u - camera.cx) / camera.fx * z, (v - camera.cy) / camera.fy * z, z])
    q = rt[:3, :3] @ p + rt[:3, 3:4]
    dst = np.stack([camera.fx * q[0] / q[2] + camera.cx, camera.fy * q[1] / q[2] + camera.cy], axis=1)
    return np.stack([u, v], axis=1).astype(np.float64), dst


def test_a_roll_about_the_optical_axis_is_found_exactly(depth_m):
    rt = pose((0, 0, 3.0))  # clockwise on screen (y is down)
    fit = gt.fit_in_plane(rt, depth_m, SQUARE)
    # The pixel map is a rotation by −3° about the principal point: cv2's matrix of it.
    expected = cv2.getRotationMatrix2D((SQUARE.cx, SQUARE.cy), -3.0, 1.0)
    assert fit.motion.ok and fit.points > 3000
    np.testing.assert_allclose(fit.motion.matrix, expected, atol=1e-9)
    assert fit.residual < 1e-9
    src, dst = warp(depth_m, rt, SQUARE)  # every pixel, not the grid, lands where the motion says
    np.testing.assert_allclose(dst, src @ expected[:, :2].T + expected[:, 2], atol=1e-9)


def test_the_same_roll_from_two_poses_of_a_trajectory(depth_m):
    world = pose((20, -35, 50), (1.3, 0.7, 1.6))  # the first camera, anywhere
    second = world @ np.linalg.inv(pose((0, 0, 3.0)))  # so that curr⁻¹ · prev is the roll
    rotations = np.array([gt._quaternion(world[:3, :3]), -gt._quaternion(second[:3, :3])])  # a sign flip
    trajectory = gt.Trajectory(np.array([10.0, 10.01]), np.array([world[:3, 3], second[:3, 3]]), rotations)
    truth = gt.GroundTruth(trajectory, np.array([10.0, 10.01]), np.array([10.0, 10.01]), "two poses")
    (fit,) = gt.truths(truth, [(0, 1)], lambda k: depth_m, SQUARE, "depth")
    assert fit is not None
    np.testing.assert_allclose(fit.motion.matrix, cv2.getRotationMatrix2D((SQUARE.cx, SQUARE.cy), -3.0, 1.0), atol=1e-9)


def test_a_6dof_motion_gets_the_least_squares_in_plane_motion(depth_m):
    rt = pose((0.8, -1.2, 2.0), (0.02, -0.01, 0.03))  # pitch, yaw, roll, and a step forward
    fit = gt.fit_in_plane(rt, depth_m, FREIBURG1)
    # The oracle: every valid pixel moved, and OpenCV's rotation + translation (+ scale) fit to them.
    src, dst = warp(depth_m, rt, FREIBURG1)
    affine, _ = cv2.estimateAffinePartial2D(src, dst, method=cv2.LMEDS)
    scale = math.hypot(affine[0, 0], affine[1, 0])
    oracle = math.degrees(math.atan2(affine[0, 1] / scale, affine[0, 0] / scale))
    assert abs(fit.motion.rotation_deg - oracle) < 0.05, (fit.motion, oracle)
    assert abs(fit.motion.rotation_deg + 2.0) < 0.1  # the roll, as seen on screen
    # A least-squares rigid fit moves the points' centroid to theirs: that of every pixel, within a
    # fraction of a pixel of the grid's.
    centroid = fit.motion.matrix @ np.append(src.mean(axis=0), 1.0)
    np.testing.assert_allclose(centroid, dst.mean(axis=0), atol=0.5)
    # The step forward scales the image, which no in-plane motion explains.
    assert 0.5 < fit.residual < 10, fit.residual
    assert fit.residual > gt.fit_in_plane(pose((0.8, -1.2, 2.0)), depth_m, FREIBURG1).residual


def test_slerp_takes_the_shorter_arc_whatever_the_quaternions_sign():
    half = math.radians(40.0) / 2
    q0 = np.array([0.0, 0.0, 0.0, 1.0])
    q1 = np.array([0.0, 0.0, math.sin(half), math.cos(half)])  # 40° about z
    for sign in (1.0, -1.0):
        trajectory = gt.Trajectory(np.array([0.0, 0.04]), np.zeros((2, 3)), np.array([q0, sign * q1]))
        (m,) = trajectory.at([0.01])
        np.testing.assert_allclose(m[:3, :3], pose((0, 0, 10.0))[:3, :3], atol=1e-12)
    positions = np.array([[0.0, 0.0, 0.0], [0.4, -0.8, 1.2]])
    trajectory = gt.Trajectory(np.array([0.0, 0.04]), positions, np.array([q0, q1]))
    poses = trajectory.at([0.0, 0.03, 0.04, -0.001, 0.05])
    np.testing.assert_allclose(poses[1, :3, 3], [0.3, -0.6, 0.9])
    np.testing.assert_allclose(poses[2], pose((0, 0, 40.0), (0.4, -0.8, 1.2)), atol=1e-12)
    assert np.isnan(poses[3:]).all()  # outside the trajectory
    assert np.isnan(trajectory.at([0.02], max_gap=0.03)).all()  # in a gap in the tracking
    assert not np.isnan(trajectory.at([0.04], max_gap=0.03)).any()  # a sample is a sample


def test_the_tum_reader_and_the_noise_of_a_trajectory(tmp_path, data_dir):
    trajectory = gt.read_tum(data_dir / "tum_fr1_rpy" / "groundtruth.txt")
    # The file's first two quaternions have opposite signs (-0.6742 … and 0.6760 …): one rotation.
    assert np.dot(trajectory.rotations[0], trajectory.rotations[1]) < -0.99
    between = trajectory.at([(trajectory.stamps[0] + trajectory.stamps[1]) / 2])[0]
    ends = trajectory.at(trajectory.stamps[:2])
    assert np.abs(between[:3, :3] - ends[0, :3, :3]).max() < 0.01  # not a half turn
    bad = tmp_path / "groundtruth.txt"
    bad.write_text("# timestamp tx ty tz qx qy qz qw\n1.0 0 0 0 0 0 0 1\n1.01 0 0 0 0 0 1\n")
    with pytest.raises(ValueError, match="line 3"):
        gt.read_tum(bad)
    bad.write_text("1.0 0 0 0 0 0 0 2\n")
    with pytest.raises(ValueError, match="length is 2"):
        gt.read_tum(bad)
    # A smooth swing sampled at 100 Hz with known noise: the noise is measured back.
    rng = np.random.default_rng(1)
    t = np.arange(400) * 0.01
    smooth = np.stack([0.3 * np.sin(2 * t), 0.1 * t, np.cos(t)], axis=1)
    spin = np.stack([0.4 * np.sin(3 * t), 0.2 * np.cos(2 * t), 0.5 * t], axis=1)
    noisy = gt.Trajectory(t, smooth, gt._exp(spin)).perturbed(
        gt.Noise(np.array([1e-3, 2e-3, 0.5e-3]), np.radians([0.05, 0.1, 0.02])), rng
    )
    noise = noisy.noise()
    np.testing.assert_allclose(noise.translation, [1e-3, 2e-3, 0.5e-3], rtol=0.2)
    np.testing.assert_allclose(noise.rotation, np.radians([0.05, 0.1, 0.02]), rtol=0.2)


def test_a_7scenes_folder_reads_its_poses(tmp_path):
    depth = np.full((48, 64), 1500, np.uint16)
    poses = [pose((0, 0, 0)), pose((1, 2, 3), (0.01, 0.02, 0.0)), pose((2, 4, 6), (0.02, 0.04, 0.01))]
    for k, m in enumerate(poses):
        cv2.imwrite(str(tmp_path / f"frame-{k:06d}.depth.png"), depth)
        cv2.imwrite(str(tmp_path / f"frame-{k:06d}.color.png"), np.full((48, 64), 100, np.uint8))
        np.savetxt(tmp_path / f"frame-{k:06d}.pose.txt", m, fmt="%.9e", delimiter="\t")
    rec = real.load_recording(tmp_path)
    assert rec.truth is not None and rec.truth.source.startswith("7-Scenes")
    np.testing.assert_allclose(rec.truth.poses("depth"), np.array(poses), atol=1e-12)
    np.testing.assert_allclose(rec.truth.poses("image"), np.array(poses), atol=1e-12)
    (tmp_path / "frame-000002.pose.txt").write_text("1 0 0 0\n0 2 0 0\n0 0 1 0\n0 0 0 1\n")
    with pytest.raises(ValueError, match="frame-000002.pose.txt: not a rigid transform"):
        real.load_recording(tmp_path)
    (tmp_path / "frame-000002.pose.txt").unlink()
    with pytest.raises(ValueError, match="1 frames have no pose file, the first frame-000002.pose.txt"):
        real.load_recording(tmp_path)


def test_the_errors_wrap_the_rotation_and_count_a_failure_as_no_motion():
    shape = (480, 640)
    truth = [egocomp.Motion(179.0, 1.0, 2.0, shape=shape), egocomp.Motion(0.2, 3.0, -1.0, shape=shape)]
    estimates = [egocomp.Motion(-179.5, 1.5, 2.0, shape=shape), egocomp.Motion.failed(egocomp.Failure.NO_FIT, shape)]
    np.testing.assert_allclose(gt.errors(estimates, truth), [[1.5, 0.5, 0.0], [-0.2, -3.0, 1.0]])
    fits = [gt.Fit(m, 0.0, 100) for m in truth]
    row = gt.summarise("r", "m", 1, "depth", estimates, [fits[0], fits[1]])
    assert row.pairs == 2 and row.gross == 1.0 and row.not_ok == 0.5, row  # 1.5° is gross, so is 3 px
    row = gt.summarise("r", "m", 1, "depth", estimates, [fits[0], None])  # a pair without poses is left out
    assert row.pairs == 1 and row.gross == 1.0 and row.mean == (1.5, 0.5, 0.0)


@pytest.mark.slow
def test_the_first_frames_of_the_shared_clip_are_scored_against_their_poses(data_dir, tmp_path):
    rec = real.load_recording(data_dir / "tum_fr1_rpy", frames=10)
    assert rec.truth is not None
    # Colour and depth are not taken together: within 20 ms, and not the same instant.
    dt = np.abs(rec.truth.depth_stamps - rec.truth.image_stamps)
    assert dt.max() < 0.02 and dt.max() > 0
    report = real.evaluate(rec, ["egocomp", "ecc"], [1], FREIBURG1)
    # An image method is scored at the images' instants, then at the depth frames' for comparison.
    order = [(gt.NONE, "depth"), ("egocomp", "depth"), ("ecc", "image"), ("ecc", "depth")]
    assert [(r.method, r.poses) for r in report.truth] == order
    rows = {(r.method, r.poses): r for r in report.truth}
    assert all(r.pairs == 9 for r in rows.values())
    # The clip sways: doing nothing is pixels off in x; the methods follow the truth within a few.
    still = rows[gt.NONE, "depth"].mean[1]
    assert still > 10 and rows["egocomp", "depth"].mean[1] < still / 2 and rows["ecc", "image"].mean[1] < still / 2
    (ref,) = report.references
    assert ref.pairs == 9 and 0 < ref.residual_mean < 10
    assert 0 < ref.floor[0] < 0.1 and 0 < ref.floor[1] < 1.5 and 0 < ref.floor[2] < 1.5, ref
    # Compensated by their true motions the images align, but less well than ECC aligns them: the
    # motion nearest the true pose is not the warp that best aligns the images.
    ecc = next(r for r in report.itf if r.method == "ecc")
    assert all(0 < gain < ecc.gain for gain in ref.itf_gain), (ref.itf_gain, ecc.gain)
    paths = real.write(report.itf, tmp_path, report=report)
    doc = json.loads(paths["truth_json"].read_text())
    assert [(r["method"], r["poses"]) for r in doc["rows"]] == order and len(doc["references"]) == 1
    assert "| tum_fr1_rpy | 1 | ecc | image | 9 |" in paths["truth_md"].read_text()
    assert real.evaluate(rec, ["egocomp"], [1]).truth == []  # without the camera, no truth


def test_the_confidence_rank_is_spearmans_over_the_errors_as_shares_of_the_gross_thresholds():
    from scipy.stats import rankdata

    rng = np.random.default_rng(4)
    confidence = np.round(rng.random(40), 1)  # ties too
    deviations = rng.normal(size=(40, 3)) * [0.3, 1.5, 1.0] * (1.5 - confidence)[:, None]
    motions = [egocomp.Motion(confidence=float(c)) for c in confidence]
    error = np.max(np.abs(deviations) / [gt.GROSS_DEG, gt.GROSS_PX, gt.GROSS_PX], axis=1)
    # Spearman's ρ written out: the Pearson correlation of the ranks, ties at their mean rank.
    want = np.corrcoef(rankdata(confidence), rankdata(error))[0, 1]
    assert gt.confidence_rank(motions, deviations) == pytest.approx(want, abs=1e-12)
    assert want < -0.2  # a higher confidence with a smaller error
    assert np.isnan(gt.confidence_rank([egocomp.Motion(confidence=0.5)] * 5, deviations[:5]))
    assert np.isnan(gt.confidence_rank(motions[:2], deviations[:2]))
