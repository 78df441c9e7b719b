"""The estimator on a real recording: the shared hand-held Kinect clip (TUM RGB-D freiburg1_rpy,
the first 120 frames, uint16 range), scored by ITF (``egocomp.lab.real``) as a stabiliser is; and
the scoring itself."""

from __future__ import annotations

import io
import json
import re
import sys
from pathlib import Path

import cv2
import egocomp
import numpy as np
import pytest
from egocomp import lab
from egocomp.cli import main
from egocomp.lab import evaluation, real

FREIBURG1 = real.Camera(517.3, 516.5, 318.6, 255.3)  # the shared data's README
HERE = Path(__file__).resolve().parent / "recordings"


def small() -> real.Recording:
    """The 8 frames of 128x96 of the TUM fixture: quick to score with every method."""
    return real.load_recording(HERE / "tum")


@pytest.fixture(scope="module")
def clip(data_dir) -> real.Recording:
    """The first 40 frames of the shared clip."""
    return real.load_recording(data_dir / "tum_fr1_rpy", frames=40)


@pytest.mark.slow
def test_the_tum_layout_pairs_colour_and_depth_by_timestamp(data_dir):
    rec = real.load_recording(data_dir / "tum_fr1_rpy")
    # The data's README: 120 colour frames, each with a depth frame within 20 ms.
    assert len(rec.depth) == len(rec.gray) == 120
    assert all(d.dtype == np.uint16 and d.shape == (480, 640) for d in rec.depth)
    assert all(g.dtype == np.uint8 and g.shape == (480, 640) for g in rec.gray)


@pytest.mark.slow
def test_a_folder_of_frames_reads_as_the_same_recording(clip, tmp_path):
    for k in range(3):
        cv2.imwrite(str(tmp_path / f"frame-{k:06d}.depth.png"), clip.depth[k])
        cv2.imwrite(str(tmp_path / f"frame-{k:06d}.color.png"), clip.gray[k])
    rec = real.load_recording(tmp_path)
    assert len(rec.depth) == 3
    assert all(np.array_equal(a, b) for a, b in zip(rec.depth, clip.depth[:3]))
    assert all(np.array_equal(a, b) for a, b in zip(rec.gray, clip.gray[:3]))
    with pytest.raises(FileNotFoundError, match="is missing"):
        real.load_recording(tmp_path / "nothing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="holds no depth frames .* depth/ folder beside rgb/"):
        real.load_recording(tmp_path / "empty")


def test_range_frames_become_joint_nearness_for_the_disparity_baselines():
    prev = np.array([[0, 1000], [2000, 3000]], np.uint16)
    curr = np.array([[1000, 0], [4000, 3000]], np.uint16)
    p, c = real.nearness_u8(prev, curr)
    assert p.dtype == c.dtype == np.uint8
    assert (p[0, 0], c[0, 1]) == (0, 0)  # no reading
    assert p[0, 1] == c[0, 0] == 255 and c[1, 0] == 1  # the nearest and the farthest of the pair
    assert p[1, 0] > p[1, 1] == c[1, 1]


@pytest.fixture(scope="module")
def whole_clip(data_dir) -> real.Recording:
    return real.load_recording(data_dir / "tum_fr1_rpy")


@pytest.mark.slow
def test_the_default_estimates_every_real_pair_and_outdoes_the_depth_peers(whole_clip):
    # The whole shared clip at strides 1 and 3, beside SIFT on depth and OpenCV's depth-only
    # RGB-D odometry in the same run. Measured: +9.21 / +7.20 dB (stride 1 / 3), no pair harmed;
    # SIFT on depth +3.28 / +2.09; the odometry +9.18 / +5.10.
    rows = real.score(whole_clip, ["egocomp", "sift-disparity", "odometry-depth"], [1, 3], camera=FREIBURG1)
    by = {(r.method, r.stride): r for r in rows}
    for stride in (1, 3):
        ours, sift, odometry = (by[m, stride] for m in ("egocomp", "sift-disparity", "odometry-depth"))
        assert ours.not_ok == 0.0, ours
        assert ours.harmed == 0.0, ours
        assert ours.gain >= sift.gain + 2.0, (ours, sift)
        assert ours.gain >= odometry.gain - 0.05, (ours, odometry)


@pytest.mark.slow
def test_the_paper_derived_estimate_fails_most_real_pairs(clip):
    # Why the alignment is there: walls and desks reach the frame's edge, so the paper's
    # estimate has no object wholly in view in most real pairs.
    seed = egocomp.EstimatorConfig(max_pixels=0, refine=False)
    motions = [egocomp.estimate_motion(p, c, config=seed) for p, c in zip(clip.depth, clip.depth[1:])]
    failed = [m.failure for m in motions if not m.ok]
    assert len(failed) > len(motions) / 2
    assert egocomp.Failure.NOT_IMPROVED not in failed


@pytest.mark.slow
def test_egocomp_evaluate_real_writes_the_itf_table(data_dir, tmp_path, capsys):
    args = ["evaluate", "--real", str(data_dir / "tum_fr1_rpy"), "--quick", "--strides", "1,2"]
    assert main([*args, "--methods", "egocomp,ecc", "--out", str(tmp_path)]) == 0
    rows = json.loads((tmp_path / "real.json").read_text())
    assert [(r["method"], r["stride"]) for r in rows] == [
        ("egocomp", 1),
        ("ecc", 1),
        ("egocomp", 2),
        ("ecc", 2),
    ]
    assert all(r["pairs"] == (11 if r["stride"] == 1 else 5) for r in rows)
    assert all(r["gain"] > 3.0 for r in rows), rows  # both align a real hand-held pair
    assert "| tum_fr1_rpy | 1 | ecc |" in capsys.readouterr().out
    assert main(["evaluate", "--real", str(tmp_path), "--out", str(tmp_path)]) == 2
    assert main([*args, "--strides", "0", "--out", str(tmp_path)]) == 2
    assert main([*args, "--intrinsics", "1,2", "--out", str(tmp_path)]) == 2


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


@pytest.mark.slow
def test_opencv_odometry_aligns_the_real_pairs(clip):
    rec = real.Recording(clip.name, clip.depth[:8], clip.gray[:8])
    rows = real.score(rec, ["odometry-depth", "odometry-rgbd"], [1], FREIBURG1)
    assert all(r.not_ok == 0.0 and r.gain > 5.0 for r in rows), rows
    with pytest.raises(ValueError, match="intrinsics"):
        real.score(rec, ["odometry-depth"], [1])


OPEN3D = ("open3d-depth", "open3d-rgbd")


def rolled_scene(angle: float) -> tuple[real.Camera, np.ndarray, list[np.ndarray], list[np.ndarray]]:
    """A made-up room (a wavy wall 2 m away, six boxes half a metre nearer, a blurred-noise texture)
    before and after the camera rolls about its optical axis: the scene turns by ``angle`` about the
    principal point, which is off the image centre. Returns the camera, the scene's motion as a
    2×3 matrix, and the range and gray frames."""
    h, w = 480, 640
    camera = real.Camera(525.0, 525.0, (w - 1) / 2 + 10.0, (h - 1) / 2 - 6.0)  # fx = fy: a roll is rigid
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    rng = np.random.default_rng(7)
    metres = 2.0 + 0.4 * np.sin(x / 70.0) * np.cos(y / 50.0) + 0.0008 * x
    for _ in range(6):
        x0, y0 = rng.integers(0, w - 120), rng.integers(0, h - 100)
        metres[y0 : y0 + 100, x0 : x0 + 120] -= 0.5
    depth = np.rint(metres * camera.depth_scale).astype(np.uint16)
    gray = cv2.normalize(cv2.GaussianBlur(rng.uniform(0, 255, (h, w)), (0, 0), 3.0), None, 0, 255, cv2.NORM_MINMAX)
    gray = gray.astype(np.uint8)
    scene = cv2.getRotationMatrix2D((camera.cx, camera.cy), angle, 1.0)
    # A roll keeps every point's depth: the range frame moves as the image does (0 = newly in view).
    rolled = [
        cv2.warpAffine(f, scene, (w, h), flags=flags)
        for f, flags in ((depth, cv2.INTER_NEAREST), (gray, cv2.INTER_LINEAR))
    ]
    return camera, scene, [depth, rolled[0]], [gray, rolled[1]]


@pytest.mark.slow
@pytest.mark.parametrize("method", OPEN3D)
@pytest.mark.parametrize("angle", [3.0, -5.0])
def test_open3d_odometry_recovers_a_roll_about_the_optical_axis(method, angle):
    camera, scene, depth, gray = rolled_scene(angle)
    m = real.odometry(method, camera, depth[0], depth[1], gray[0], gray[1])
    # Measured: within 0.002° and 0.03 px of the truth (the rotation about the principal point is
    # the image centre's rotation and a translation of up to 0.9 px here).
    assert m.ok and abs(m.rotation_deg - angle) < 0.05, m
    assert np.abs(m.matrix[:, 2] - scene[:, 2]).max() < 0.2, (m.matrix, scene)


@pytest.mark.slow
def test_open3d_odometry_helps_on_the_first_real_pairs(clip):
    rec = real.Recording(clip.name, clip.depth[:10], clip.gray[:10])
    rows = real.score(rec, OPEN3D, [1], FREIBURG1)
    assert [r.method for r in rows] == list(OPEN3D)
    # Measured over these 9 pairs: +7.42 dB depth only, +9.48 dB hybrid (OpenCV's: +7.44, +9.82).
    assert all(r.not_ok == 0.0 and r.harmed == 0.0 and r.gain > 5.0 for r in rows), rows


def test_open3d_missing_names_the_extra(data_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "open3d", None)  # cannot be imported
    camera, _, depth, gray = rolled_scene(1.0)
    with pytest.raises(lab.MissingExtra, match=r"^open3d-rgbd needs Open3D: pip install 'egocomp\[peers\]'$"):
        real.odometry("open3d-rgbd", camera, depth[0], depth[1], gray[0], gray[1])
    # Asked for, it fails the command at once, in one line; of the default set, it is left out, named.
    args = ["evaluate", "--real", str(data_dir / "tum_fr1_rpy"), "--quick", "--strides", "1", "--out", str(tmp_path)]
    assert main([*args, "--intrinsics", "517.3,516.5,318.6,255.3", "--methods", "egocomp,open3d-depth"]) == 2
    err = capsys.readouterr().err
    assert err == "egocomp evaluate: open3d-depth needs Open3D: pip install 'egocomp[peers]'\n", err
    assert not (tmp_path / "real.json").exists()
    report = real.evaluate(small(), camera=FREIBURG1)
    assert report.left_out == {m: f"{m} needs Open3D: pip install 'egocomp[peers]'" for m in OPEN3D}
    defaults = {*real.DEFAULT_METHODS, *(m for m in real.SIX_DOF if m not in real.ABLATION)}
    assert {r.method for r in report.itf} == {*defaults, "odometry-depth", "odometry-rgbd"}
    # Installed but not loadable (Open3D's Linux wheel links libusb-1.0, which a bare system lacks).
    (tmp_path / "open3d").mkdir()
    (tmp_path / "open3d" / "__init__.py").write_text("raise ImportError('libusb-1.0.so.0: cannot open shared object')")
    monkeypatch.delitem(sys.modules, "open3d")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(lab.MissingExtra, match=r"\[peers\]' \(it is installed, but importing it failed: libusb"):
        lab.load("open3d", "open3d-rgbd")


@pytest.mark.slow
def test_a_repeated_real_frame_is_motion_zero_and_estimated(clip):
    # A sensor that repeats a frame: the identity, ok, whatever the stream's last motion was.
    estimator = egocomp.Estimator()
    moved = estimator.estimate(clip.depth[9], clip.depth[10])
    assert moved.ok and abs(moved.tx) > 5.0, moved  # the clip pans here
    for m in (
        estimator.estimate(clip.depth[10], clip.depth[10].copy()),
        egocomp.estimate_motion(clip.depth[3], clip.depth[3]),
    ):
        assert m.ok and (m.rotation_deg, m.tx, m.ty) == (0.0, 0.0, 0.0), m


@pytest.mark.slow
def test_with_the_image_the_default_is_level_with_ecc_and_above_the_rgbd_odometry(whole_clip):
    # The whole shared clip at strides 1 and 3 with the gray images given, beside ECC on the gray
    # image and OpenCV's RGB-D odometry in the same run. Measured: +10.75 / +8.74 dB (stride 1 /
    # 3), no pair harmed; ECC +10.82 / +8.82; the odometry +10.23 / +6.49.
    rows = real.score(whole_clip, ["egocomp-image", "ecc", "odometry-rgbd"], [1, 3], camera=FREIBURG1)
    by = {(r.method, r.stride): r for r in rows}
    for stride in (1, 3):
        ours, ecc, odometry = (by[m, stride] for m in ("egocomp-image", "ecc", "odometry-rgbd"))
        assert ours.not_ok == 0.0 and ours.harmed == 0.0, ours
        assert ours.gain >= ecc.gain - 0.3, (ours, ecc)
        assert ours.gain > odometry.gain, (ours, odometry)


@pytest.mark.slow
def test_a_dark_or_blank_image_is_no_worse_than_depth_alone(clip):
    # A blank image has no edge and adds no cost: the depth's motion, exactly. A dark one (the
    # gray image at a 64th of its light, with a level of noise) has hardly any edge and leaves
    # the depth in charge. Measured on these 39 pairs: +9.98 dB depth alone, +9.98 dark.
    rng = np.random.default_rng(0)
    ones = np.ones(clip.gray[0].shape, np.float32)

    def gain(m, k):
        after = real.psnr(clip.gray[k], egocomp.compensate(clip.gray[k + 1], m), egocomp.compensate(ones, m) > 0.999)
        return after - real.psnr(clip.gray[k], clip.gray[k + 1], ones > 0)

    blank = np.full(clip.gray[0].shape, 200, np.uint8)
    dark = [(g // 64 + rng.integers(0, 2, g.shape)).astype(np.uint8) for g in clip.gray]
    alone, with_blank, with_dark = egocomp.Estimator(), egocomp.Estimator(), egocomp.Estimator()
    gains = {"alone": [], "dark": []}
    for k in range(len(clip.depth) - 1):
        pair = (clip.depth[k], clip.depth[k + 1])
        m = alone.estimate(*pair)
        assert with_blank.estimate(*pair, prev_image=blank, curr_image=blank) == m
        d = with_dark.estimate(*pair, prev_image=dark[k], curr_image=dark[k + 1])
        assert d.ok
        gains["alone"].append(gain(m, k))
        gains["dark"].append(gain(d, k))
    assert np.mean(gains["dark"]) >= np.mean(gains["alone"]) - 0.05, gains
    assert min(np.subtract(gains["dark"], gains["alone"])) > -0.5, gains


@pytest.mark.slow
def test_spurious_far_readings_cost_little(clip):
    # A RealSense reads > 10 m on a few per cent of its pixels: here 4 % of each frame's pixels,
    # at random, read 10-13 m. The working resolution's block means leave one such reading a block
    # out. Measured on these 39 pairs: +9.96 dB clean, +8.84 dB with the readings (+8.00 with
    # plain block means).
    rng = np.random.default_rng(1)
    ones = np.ones(clip.gray[0].shape, np.float32)

    def corrupted(d):
        d = d.copy()
        spurious = rng.random(d.shape) < 0.04
        d[spurious] = rng.integers(50_000, 65_535, spurious.sum())  # 10-13 m at 5000 a metre
        return d

    def gains(frames):
        estimator = egocomp.Estimator()
        out = []
        for k in range(len(frames) - 1):
            m = estimator.estimate(frames[k], frames[k + 1])
            assert m.ok, (k, m)
            after = real.psnr(
                clip.gray[k], egocomp.compensate(clip.gray[k + 1], m), egocomp.compensate(ones, m) > 0.999
            )
            out.append(after - real.psnr(clip.gray[k], clip.gray[k + 1], ones > 0))
        return np.array(out)

    clean, noisy = gains(clip.depth), gains([corrupted(d) for d in clip.depth])
    assert noisy.mean() >= clean.mean() - 1.5, (noisy.mean(), clean.mean())
    assert (noisy > -0.5).all(), noisy


def test_progress_shows_when_stderr_is_not_a_terminal(capsys):
    real.evaluate(small(), ["egocomp", "ecc"], [1, 2], progress=True)
    lines = capsys.readouterr().err.splitlines()
    total = (7 + 3) * 2  # pairs of stride 1 and 2, two methods
    assert lines and all(re.fullmatch(r"\d+/20 pairs, \d+\.\d s: stride \d \S+", line) for line in lines), lines
    done = [int(line.split("/")[0]) for line in lines]
    assert done == sorted(done) and done[-1] == total and len(lines) <= 11
    real.evaluate(small(), ["egocomp"], [1])
    assert capsys.readouterr().err == ""


def test_progress_on_a_terminal_is_a_tqdm_bar():
    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    stream = Terminal()
    bar = evaluation._Progress(20, enabled=True, stream=stream)
    for _ in range(4):
        bar.step(5, "stride 1 egocomp")
    text = stream.getvalue()
    assert "20/20" in text and "pair/s" in text and "stride 1 egocomp" in text and "\r" in text


def test_a_baseline_left_out_is_named_with_the_reason(tmp_path, capsys):
    report = real.evaluate(small(), strides=[1])
    assert set(report.left_out) == {*(m for m in real.SIX_DOF if m not in real.ABLATION), *real.ODOMETRY}
    assert all(
        "needs the depth camera's intrinsics" in why and "--intrinsics" in why for why in report.left_out.values()
    )
    assert {r.method for r in report.itf} == set(real.DEFAULT_METHODS)
    real.write(report.itf, tmp_path, report=report)
    md = (tmp_path / "real.md").read_text()
    assert "Left out:" in md and "- odometry-depth: it needs the depth camera's intrinsics" in md
    assert main(["evaluate", "--real", str(HERE / "tum"), "--strides", "1", "--out", str(tmp_path / "cli")]) == 0
    assert "- open3d-rgbd: it needs the depth camera's intrinsics" in capsys.readouterr().out


def test_the_recordings_own_intrinsics_run_the_odometry(tmp_path, capsys):
    rec = small()
    for k, (depth, gray) in enumerate(zip(rec.depth, rec.gray)):
        cv2.imwrite(str(tmp_path / f"frame-{k:06d}.depth.png"), depth)
        cv2.imwrite(str(tmp_path / f"frame-{k:06d}.color.png"), gray)
    (tmp_path / "camera-intrinsics.txt").write_text("120 0 63.5\n0 121 47.5\n0 0 1\n")
    seven = real.load_recording(tmp_path)
    assert seven.camera == real.Camera(120.0, 121.0, 63.5, 47.5, 1000.0)  # 16-bit depth: millimetres
    out = tmp_path / "out"
    args = ["evaluate", "--real", str(tmp_path), "--strides", "1", "--methods", "egocomp,odometry-depth"]
    assert main([*args, "--out", str(out)]) == 0, capsys.readouterr().err
    rows = json.loads((out / "real.json").read_text())
    assert [r["method"] for r in rows] == ["egocomp", "odometry-depth"]
    assert rows[1]["not_ok"] < 1.0  # it ran on them
    # Without the file, the odometry has no camera.
    (tmp_path / "camera-intrinsics.txt").unlink()
    assert main([*args, "--out", str(out)]) == 2
    assert "odometry-depth needs the camera's intrinsics" in capsys.readouterr().err
