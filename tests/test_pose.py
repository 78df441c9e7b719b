"""The 6-DoF estimate of an estimator with intrinsics: its API (arguments named in errors, failures
as values, pickling, threads), its projection onto the in-plane model (the ground truth's), and its
accuracy on the shared real clip against the clip's ground truth."""

from __future__ import annotations

import pickle
import threading

import egocomp
import numpy as np
import pytest
from egocomp.lab import groundtruth, real
from helpers import moved_depth, pose

CAMERA = egocomp.Intrinsics(517.3, 516.5, 318.6, 255.3)
LAB_CAMERA = real.Camera(CAMERA.fx, CAMERA.fy, CAMERA.cx, CAMERA.cy)  # the same, as the lab scores with it
CLIP = "tum_fr1_rpy"


@pytest.fixture(scope="module")
def clip(data_dir):
    """The shared clip: its range frames, gray frames and ground truth."""
    return real.load_recording(data_dir / CLIP)


def test_intrinsics_must_be_intrinsics_named_in_the_error(clip):
    d = clip.depth[0]
    with pytest.raises(TypeError, match="intrinsics"):
        egocomp.Estimator(intrinsics=(517.3, 516.5, 318.6, 255.3))  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="intrinsics"):
        egocomp.estimate_motion(d, d, intrinsics="camera")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="intrinsics"):
        egocomp.Stabilizer(intrinsics=5)  # type: ignore[arg-type]
    other = egocomp.Intrinsics(600.0, 600.0, 320.0, 240.0)
    with pytest.raises(ValueError, match="depth_intrinsics"):
        egocomp.Stabilizer(intrinsics=CAMERA, depth_intrinsics=other, image_intrinsics=other)
    # Disparity frames have no range to back-project.
    disparity = np.full((120, 160), 100, np.uint8)
    with pytest.raises(ValueError, match="intrinsics"):
        egocomp.Estimator(intrinsics=CAMERA).estimate(disparity, disparity)


def test_the_pose_is_given_with_intrinsics_only_and_is_read_only(clip):
    prev, curr = clip.depth[0], clip.depth[1]
    assert egocomp.estimate_motion(prev, curr).pose is None
    motion = egocomp.estimate_motion(prev, curr, intrinsics=CAMERA)
    assert motion.ok and motion.pose is not None
    assert motion.pose.shape == (4, 4) and motion.pose.dtype == np.float64
    r = motion.pose[:3, :3]
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    np.testing.assert_array_equal(motion.pose[3], [0.0, 0.0, 0.0, 1.0])
    with pytest.raises(ValueError):
        motion.pose[0, 3] = 1.0
    # The inverse motion has the inverse pose; a composition, the product.
    np.testing.assert_allclose(motion.inverse().pose @ motion.pose, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(motion.compose(motion.inverse()).pose, np.eye(4), atol=1e-12)
    assert 0.0 < motion.confidence <= 1.0


def test_a_pair_that_cannot_be_estimated_is_a_failed_motion_not_an_exception(clip):
    prev = clip.depth[0]
    empty = np.zeros_like(prev)
    for p, c in ((prev, empty), (empty, prev), (empty, empty)):
        motion = egocomp.Estimator(intrinsics=CAMERA).estimate(p, c)
        assert not motion.ok and motion.pose is None
        assert (motion.rotation_deg, motion.tx, motion.ty) == (0.0, 0.0, 0.0)
    # Photometric alone without images: nothing to align.
    config = egocomp.EstimatorConfig(pose_depth=False)
    motion = egocomp.Estimator(config, intrinsics=CAMERA).estimate(prev, clip.depth[1])
    assert motion.failure is egocomp.Failure.TOO_FEW_POINTS


def test_the_in_plane_motion_is_the_pose_projected_as_the_ground_truth_is(clip):
    # Float frames in metres, so that the pose's translation is in metres as the truth's is.
    metres = [real.metres(d, LAB_CAMERA) for d in clip.depth[:4]]
    estimator = egocomp.Estimator(intrinsics=CAMERA)
    for prev, curr in zip(metres, metres[1:]):
        motion = estimator.estimate(prev, curr)
        assert motion.ok
        fit = groundtruth.fit_in_plane(motion.pose, prev, CAMERA).motion
        assert fit.ok
        np.testing.assert_allclose(
            (motion.rotation_deg, motion.tx, motion.ty), (fit.rotation_deg, fit.tx, fit.ty), rtol=0, atol=1e-9
        )


def test_an_estimator_with_intrinsics_pickles_and_estimates_the_same(clip):
    estimator = egocomp.Estimator(intrinsics=CAMERA, reuse=False)
    again = pickle.loads(pickle.dumps(estimator))
    assert again.intrinsics == CAMERA and not again.reuse
    p, c = clip.depth[0], clip.depth[1]
    a, b = estimator.estimate(p, c), again.estimate(p, c)
    assert a == b and np.array_equal(a.pose, b.pose)


def test_threads_estimate_as_one_thread_does(clip):
    pairs = list(zip(clip.depth[:6], clip.depth[1:7]))
    expected = [egocomp.estimate_motion(p, c, intrinsics=CAMERA) for p, c in pairs]
    got: list[list[egocomp.Motion]] = [[], []]

    def work(out: list[egocomp.Motion]) -> None:
        out.extend(egocomp.estimate_motion(p, c, intrinsics=CAMERA) for p, c in pairs)

    threads = [threading.Thread(target=work, args=(out,)) for out in got]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for out in got:
        assert out == expected
        assert all(np.array_equal(a.pose, b.pose) for a, b in zip(out, expected))


def test_a_stabilizer_estimates_with_its_intrinsics(clip):
    stab = egocomp.Stabilizer(intrinsics=CAMERA)
    assert stab.estimator.intrinsics == CAMERA and stab.depth_intrinsics is None
    frames = [stab.process(d, g) for d, g in zip(clip.depth[:3], clip.gray[:3])]
    frames = [f for f in frames if f is not None] + stab.finish()
    assert len(frames) == 3 and all(f.motion.ok for f in frames)
    assert frames[0].motion.pose is None and all(f.motion.pose is not None for f in frames[1:])
    # With another image camera, the depth camera's intrinsics default to the estimate's.
    colour = egocomp.Intrinsics(525.0, 525.0, 319.5, 239.5)
    both = egocomp.Stabilizer(intrinsics=CAMERA, image_intrinsics=colour)
    assert both.depth_intrinsics == CAMERA and both.estimator.intrinsics == CAMERA
    # depth_intrinsics alone moves the correction between the cameras and estimates in-plane.
    moved = egocomp.Stabilizer(depth_intrinsics=CAMERA, image_intrinsics=colour)
    assert moved.estimator.intrinsics is None


def _estimates(clip, image: bool) -> list[tuple[np.ndarray, list[egocomp.Motion]]]:
    """The stride-1 deviations from the truth at the instants the method reads, each with its
    motions: of an estimator with intrinsics held for the clip, then of the in-plane default."""
    pairs = [(k, k + 1) for k in range(len(clip.depth) - 1)]
    fits = groundtruth.truths(
        clip.truth, pairs, lambda k: real.metres(clip.depth[k], LAB_CAMERA), LAB_CAMERA, "image" if image else "depth"
    )
    truth = [f.motion for f in fits]
    out = []
    for intrinsics in (CAMERA, None):
        stream = egocomp.Estimator(intrinsics=intrinsics)
        images = (lambda i, j: {"prev_image": clip.gray[i], "curr_image": clip.gray[j]}) if image else None
        motions = [stream.estimate(clip.depth[i], clip.depth[j], **(images(i, j) if images else {})) for i, j in pairs]
        assert all(m.ok for m in motions)
        out.append((groundtruth.errors(motions, truth), motions))
    return out


@pytest.fixture(scope="module")
def estimates(clip) -> dict[bool, list[tuple[np.ndarray, list[egocomp.Motion]]]]:
    """:func:`_estimates` from the depth alone (False) and with the image (True), made once for the
    module's tests."""
    return {image: _estimates(clip, image) for image in (False, True)}


def _errors(estimates, image: bool) -> tuple[np.ndarray, np.ndarray]:
    """The absolute errors (rotation °, x px, y px) of the pose and of the in-plane default."""
    (pose, _), (plane, _) = estimates[image]
    return np.abs(pose), np.abs(plane)


def test_the_depth_only_pose_turns_as_the_ground_truth_does_on_the_real_clip(estimates):
    pose, plane = _errors(estimates, image=False)
    # OpenCV's depth-only RGB-D odometry on these pairs: 0.192° mean, 0.107° median, 1.57 px in y.
    assert pose[:, 0].mean() <= 0.192 and np.median(pose[:, 0]) <= 0.107, pose.mean(axis=0)
    assert pose[:, 2].mean() <= 1.57, pose.mean(axis=0)
    # Closer to the truth than the in-plane default in rotation and x.
    assert pose[:, 0].mean() < plane[:, 0].mean() and pose[:, 1].mean() < plane[:, 1].mean()


def test_the_pose_with_the_image_turns_closer_to_the_ground_truth(estimates):
    pose, plane = _errors(estimates, image=True)
    depth_only, _ = _errors(estimates, image=False)
    assert pose[:, 0].mean() < depth_only[:, 0].mean() and pose[:, 0].mean() < plane[:, 0].mean()
    # ECC's on these pairs, at the image instants: 0.170° mean, 1.11 px in y, 68 gross (over
    # 0.5° or 2 px).
    assert pose[:, 0].mean() <= 0.170 and pose[:, 2].mean() <= 1.11, pose.mean(axis=0)
    gross = (pose[:, 0] > groundtruth.GROSS_DEG) | (pose[:, 1:] > groundtruth.GROSS_PX).any(axis=1)
    assert gross.sum() <= 68, gross.sum()
    # OpenCV's RGB-D odometry with the image, at the image instants: 0.096° mean, 0.072° median,
    # 2.62 px in x.
    assert pose[:, 0].mean() <= 0.096 and np.median(pose[:, 0]) <= 0.072, pose.mean(axis=0)
    assert pose[:, 1].mean() <= 2.62, pose.mean(axis=0)


@pytest.mark.parametrize("image", [False, True])
def test_the_pose_confidence_ranks_its_errors_against_the_ground_truth(estimates, image):
    (deviations, motions), _ = estimates[image]
    # Spearman's ρ of the confidence against the error: -0.45 from depth, -0.25 with the image (the
    # ground-truth page). Below -0.2 over 119 pairs, p < 0.03.
    assert groundtruth.confidence_rank(motions, deviations) < -0.2


def test_a_motion_beyond_the_alignments_reach_is_found_from_the_in_plane_start(clip):
    # A turn of about 20° in one pair, two fifths of the frame's width: far beyond what Gauss-Newton
    # reaches from the last pose (the identity, from the first pair). From there the alignment goes
    # astray (or moves most of the points out of view, which is refused); the in-plane estimate,
    # tried as a start then, finds the motion.
    frame = clip.depth[0]
    for turn in ((0.0, 20.0, 0.0), (0.0, -20.0, 10.0), (5.0, -22.0, 3.0)):
        rt = pose(turn)
        far = moved_depth(frame, rt, CAMERA)
        truth = groundtruth.fit_in_plane(rt, real.metres(frame, LAB_CAMERA), LAB_CAMERA).motion
        found = {}
        for lift in (True, False):
            stream = egocomp.Estimator(egocomp.EstimatorConfig(pose_lift=lift), intrinsics=CAMERA)
            assert stream.estimate(frame, frame).ok
            found[lift] = stream.estimate(frame, far)
        m = found[True]
        assert m.ok and abs(m.rotation_deg - truth.rotation_deg) < 0.1, (m, truth)
        assert abs(m.tx - truth.tx) < 1.0 and abs(m.ty - truth.ty) < 1.0, (m, truth)
        astray = found[False]
        off = np.hypot(astray.tx - truth.tx, astray.ty - truth.ty)
        assert not astray.ok or off > 20.0 or abs(astray.rotation_deg - truth.rotation_deg) > 5.0, astray


def test_in_a_stream_the_last_pose_aligns_the_in_plane_estimate_is_not_made(clip):
    # Each pair of the clip from frame 2 on, from the last pair's pose (the first from a repeated
    # frame's, the identity, which the first pair's 21 px are within reach of): the alignment
    # stays within its reach, so the in-plane start is never made, and the motions are those of
    # the odometry without it, to the bit.
    motions = {}
    for lift in (True, False):
        stream = egocomp.Estimator(egocomp.EstimatorConfig(pose_lift=lift), intrinsics=CAMERA)
        stream.estimate(clip.depth[2], clip.depth[2])
        motions[lift] = [stream.estimate(p, c) for p, c in zip(clip.depth[2:32], clip.depth[3:33])]
    assert all(m.ok for m in motions[True])
    assert motions[True] == motions[False]
    assert all(np.array_equal(a.pose, b.pose) for a, b in zip(motions[True], motions[False]))
