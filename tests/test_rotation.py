"""The rotation model: the homography of a camera rotation (against OpenCV), its smoothing on SO(3)
(against the one-axis filters it must reduce to), its L1 path's crop window, and the model end to
end in the Stabilizer, ``egocomp stabilize`` and ``egocomp batch``."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import cv2
import egocomp
import numpy as np
import pytest
from egocomp import Intrinsics, Motion, cli, compensate
from egocomp import trajectory as paths
from egocomp.camera import PRESETS
from egocomp.io import open_recording
from helpers import high_band

SHAPE = (120, 160)
CAMERA = Intrinsics(130.0, 128.0, 81.0, 58.5)
RECORDING = Path(__file__).parent / "recordings" / "tum"
SMALL_FR1 = Intrinsics(517.3 / 5, 516.5 / 5, 318.6 / 5, 255.3 / 5)  # the recording's fr1 frames, 128×96
SMALL = ",".join(str(v) for v in (SMALL_FR1.fx, SMALL_FR1.fy, SMALL_FR1.cx, SMALL_FR1.cy))


def rotation(axis: tuple[float, float, float], degrees: float) -> np.ndarray:
    """The rotation by ``degrees`` about ``axis`` (Rodrigues, written out)."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    a = math.radians(degrees)
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(a) * cross + (1 - math.cos(a)) * cross @ cross


def turned(r: np.ndarray, shape: tuple[int, int] = SHAPE) -> Motion:
    pose = np.eye(4)
    pose[:3, :3] = r
    return Motion(0.0, 0.0, 0.0, shape=shape, pose=pose)


def texture(shape: tuple[int, int] = SHAPE, channels: int = 3) -> np.ndarray:
    rng = np.random.default_rng(3)
    noise = (rng.random((*shape, channels)) * 255).astype(np.uint8)
    return cv2.GaussianBlur(noise, (7, 7), 2.0)


# --- the warp --------------------------------------------------------------------------------


@pytest.mark.parametrize("border", ["constant", "replicate", "reflect"])
@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
def test_the_rotation_is_undone_by_its_homography_as_opencv_warps_it(border, dtype):
    image = texture().astype(dtype) * (257 if dtype == np.uint16 else 1)
    r = rotation((0.3, -1.0, 0.4), 4.0)
    out = compensate(image, turned(r), model="rotation", image_intrinsics=CAMERA, border=border)
    k = CAMERA.matrix
    modes = {"constant": cv2.BORDER_CONSTANT, "replicate": cv2.BORDER_REPLICATE, "reflect": cv2.BORDER_REFLECT}
    want = cv2.warpPerspective(image, k @ r.T @ np.linalg.inv(k), SHAPE[::-1], borderMode=modes[border])
    tolerance = {np.uint8: 1, np.uint16: 257, np.float32: 1.0}[dtype]
    assert np.abs(out.astype(float) - want.astype(float)).max() <= tolerance


def test_the_rotation_model_maps_each_pixel_where_the_turned_camera_sees_it():
    # A point P seen at pixel p by the first camera is seen at K R P by the turned one; the
    # compensated image shows at p what the turned camera shows there.
    r = rotation((1.0, 0.5, -0.2), 3.0)
    k = CAMERA.matrix
    point = np.array([0.3, -0.2, 2.0])
    first = k @ point
    second = k @ (r @ point)
    p, q = first[:2] / first[2], second[:2] / second[2]
    image = np.zeros((*SHAPE, 1), np.float64)
    iq = np.round(q).astype(int)
    image[iq[1], iq[0], 0] = 1.0
    out = compensate(image, turned(r), model="rotation", depth_intrinsics=CAMERA, interpolation="nearest")
    y, x = np.argwhere(out[:, :, 0] == 1.0)[0]
    assert abs(x - p[0]) <= 1.0 and abs(y - p[1]) <= 1.0


def test_the_identity_rotation_copies_the_image_and_zoom_and_padding_keep_the_centre():
    image = texture()
    np.testing.assert_array_equal(
        compensate(image, turned(np.eye(3)), model="rotation", image_intrinsics=CAMERA), image
    )
    r = rotation((0.0, 0.0, 1.0), 2.0)
    plain = compensate(image, turned(r), model="rotation", image_intrinsics=CAMERA)
    padded = compensate(image, turned(r), model="rotation", image_intrinsics=CAMERA, border_size=5)
    np.testing.assert_array_equal(padded[5:-5, 5:-5], plain)
    zoomed = compensate(image, turned(r), model="rotation", image_intrinsics=CAMERA, zoom=1.25)
    k = CAMERA.matrix
    c = np.array([(SHAPE[1] - 1) / 2, (SHAPE[0] - 1) / 2])
    magnify = np.array([[0.8, 0, 0.2 * c[0]], [0, 0.8, 0.2 * c[1]], [0, 0, 1]])
    want = cv2.warpPerspective(image, np.linalg.inv(k @ r @ np.linalg.inv(k) @ magnify), SHAPE[::-1])
    assert np.abs(zoomed.astype(int) - want.astype(int)).max() <= 1


def test_a_point_behind_the_camera_takes_the_fill():
    # A half turn about y puts every ray behind the camera: no pixel sees the image.
    out = compensate(texture(), turned(rotation((0, 1, 0), 180.0)), model="rotation", image_intrinsics=CAMERA, fill=7)
    assert np.all(out == 7)


@pytest.mark.parametrize(
    ("motion", "kwargs", "error", "message"),
    [
        (turned(np.eye(3)), {"model": "gimbal", "image_intrinsics": CAMERA}, ValueError, "model must be"),
        (turned(np.eye(3)), {"model": "rotation"}, ValueError, "intrinsics"),
        (Motion(1.0, 2.0, 3.0, shape=SHAPE), {"model": "rotation", "image_intrinsics": CAMERA}, ValueError, "pose"),
        (turned(np.eye(3)), {"model": "rotation", "image_intrinsics": (1, 2, 3, 4)}, TypeError, "image_intrinsics"),
    ],
)
def test_bad_rotation_arguments_are_named(motion, kwargs, error, message):
    with pytest.raises(error, match=message):
        compensate(texture(), motion, **kwargs)


# --- smoothing on SO(3) ----------------------------------------------------------------------


def roll_path(n: int = 80) -> np.ndarray:
    """Angles (degrees) of a camera that turns steadily about its optical axis and shakes."""
    k = np.arange(n)
    return 0.2 * k + 1.5 * np.sin(2.1 * k) + 0.8 * np.cos(3.3 * k)


def streamed_rotation(mode: paths.Mode, cumulative: list[Motion]) -> tuple[list[Motion], float]:
    smoother = mode.smoother(SHAPE, CAMERA)
    fixes: list[Motion] = []
    for c in cumulative:
        fixes += smoother.push(c)
    return fixes + smoother.finish(), smoother.zoom


@pytest.mark.parametrize("mode", [paths.Causal(6), paths.Centred(6), paths.Lock()], ids=["causal", "centred", "lock"])
def test_rotations_about_one_axis_are_smoothed_as_their_angle_is(mode):
    # Rotations about one axis commute, so the geodesic filters are the scalar ones on the angle.
    axis = (0.2, -0.6, 1.0)
    angles = roll_path()
    fixes, _ = streamed_rotation(mode, [turned(rotation(axis, a)) for a in angles])
    path = np.stack([angles, np.zeros_like(angles), np.zeros_like(angles)], 1)
    if isinstance(mode, paths.Causal):
        want = paths.smooth_causal(path, 6)[:, 0]
    elif isinstance(mode, paths.Centred):
        want = paths.smooth_centred(path, 6)[:, 0]
    else:
        want = np.zeros_like(angles)
    for fix, a, s in zip(fixes, angles, want):
        np.testing.assert_allclose(fix.pose[:3, :3], rotation(axis, a - s), atol=1e-9)


def test_the_causal_rotation_follows_the_geodesic():
    # One step of the filter moves the virtual camera 1/(radius + 1) of the way along the shortest
    # rotation to the real one, whatever the axes.
    a, b = rotation((1, 0, 0), 10.0), rotation((0, 1, 1), 25.0) @ rotation((1, 0, 0), 10.0)
    fixes, _ = streamed_rotation(paths.Causal(3), [turned(a), turned(b)])
    virtual = fixes[1].pose[:3, :3].T @ b
    np.testing.assert_allclose(virtual, rotation((0, 1, 1), 25.0 / 4) @ a, atol=1e-9)


def shaky_turns(n: int = 90, scale: float = 1.0) -> list[Motion]:
    rng = np.random.default_rng(5)
    k = np.arange(n)
    pitch = scale * (0.8 * np.sin(1.9 * k) + rng.normal(0, 0.3, n))
    yaw = scale * (0.05 * k + 1.2 * np.sin(2.7 * k) + rng.normal(0, 0.3, n))
    roll = scale * (0.6 * np.cos(2.3 * k) + rng.normal(0, 0.2, n))
    return [
        turned(rotation((0, 1, 0), y) @ rotation((1, 0, 0), p) @ rotation((0, 0, 1), r))
        for p, y, r in zip(pitch, yaw, roll)
    ]


def high_band_rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(high_band(values, 7) ** 2)))


@pytest.mark.parametrize(
    "mode",
    [paths.L1Path(crop=0.8, lookahead=20, step=30), paths.live(crop=0.8), paths.Causal(8, crop=0.8)],
    ids=["l1", "receding", "causal-crop"],
)
def test_the_rotation_path_keeps_the_crop_window_inside_and_removes_the_shake(mode):
    cumulative = shaky_turns()
    fixes, zoom = streamed_rotation(mode, cumulative)
    assert len(fixes) == len(cumulative) and zoom == pytest.approx(1 / 0.8)
    ones = np.full(SHAPE, 255, np.uint8)
    for fix in fixes:
        out = compensate(ones, fix, model="rotation", image_intrinsics=CAMERA, zoom=zoom)
        assert out.min() == 255
    # The virtual camera V = Cᵀ Q turns less at high frequency than the real one, about each axis.
    real = np.array([paths._log(c.pose[:3, :3]) for c in cumulative])
    virtual = np.array([paths._log(f.pose[:3, :3].T @ c.pose[:3, :3]) for f, c in zip(fixes, cumulative)])
    for axis in range(3):
        assert high_band_rms(virtual[:, axis]) < 0.6 * high_band_rms(real[:, axis])


def test_a_relinearisation_the_solver_cannot_solve_keeps_the_last_path(monkeypatch):
    cumulative = shaky_turns(scale=2.0)  # turns whose first linearised windows do not all fit
    once = paths.solve_l1_rotation(cumulative, SHAPE, 0.8, CAMERA)  # the sequence as it runs
    monkeypatch.setattr(paths, "LINEARISATIONS", 1)
    first = paths.solve_l1_rotation(cumulative, SHAPE, 0.8, CAMERA)  # its first programme alone
    solve, calls = paths._l1_path, []

    def only_the_first(*args):  # the later programmes have no solution
        calls.append(args)
        return solve(*args) if len(calls) == 1 else None

    monkeypatch.setattr(paths, "LINEARISATIONS", 3)
    monkeypatch.setattr(paths, "_l1_path", only_the_first)
    kept = paths.solve_l1_rotation(cumulative, SHAPE, 0.8, CAMERA)
    assert len(calls) == 2  # the first path's windows did not all fit, so it was linearised again
    assert all(np.array_equal(a.pose, b.pose) for a, b in zip(kept, first)) and len(kept) == len(first)
    # The first path, clamped, is no following of the camera, and the full sequence refines it.
    assert max(np.linalg.norm(paths._log(f.pose[:3, :3])) for f in kept) > 0.01
    assert not all(np.array_equal(a.pose, b.pose) for a, b in zip(once, first))


def test_a_held_correction_at_the_crop_windows_edge_leaves_the_rest_to_solve():
    # The next window of the L1 path holds its first frames' corrections as the last one left them;
    # one clamped to the frame's edge must not leave the window's programme without a solution.
    cumulative = shaky_turns()
    gimbal = paths._Gimbal(SHAPE, CAMERA)
    edge = gimbal.clamped(gimbal.rotation(rotation((0.3, 1.0, 0.1), 30.0)), 0.8)
    assert 1.0 < math.degrees(np.linalg.norm(paths._log(edge.pose[:3, :3]))) < 30.0
    fixes = paths.solve_l1_rotation(cumulative, SHAPE, 0.8, CAMERA, fixed=[edge])
    assert fixes[0] is edge and len(fixes) == len(cumulative)
    ones = np.full(SHAPE, 255, np.uint8)
    for fix in fixes:
        assert compensate(ones, fix, model="rotation", image_intrinsics=CAMERA, zoom=1.25).min() == 255
    # Solved, not the camera followed: the virtual camera turns less at high frequency than the real.
    real = np.array([paths._log(c.pose[:3, :3]) for c in cumulative])
    virtual = np.array([paths._log(f.pose[:3, :3].T @ c.pose[:3, :3]) for f, c in zip(fixes, cumulative)])
    for axis in range(3):
        assert high_band_rms(virtual[5:, axis]) < 0.6 * high_band_rms(real[5:, axis])


def test_the_live_rotation_horizon_foresees_a_steady_turn():
    turn = [turned(rotation((0.2, 1.0, 0.1), 0.1 * k)) for k in range(100)]
    forecast, _ = streamed_rotation(paths.live(crop=0.8), turn)
    blind, _ = streamed_rotation(paths.L1Path(crop=0.8, lookahead=11, step=5), turn)

    def angle(fix: Motion) -> float:  # the correction's rotation, degrees
        return math.degrees(float(np.linalg.norm(paths._log(fix.pose[:3, :3]))))

    steady = slice(50, 85)  # the start settled, the stream's end not yet in view
    # Blind, the virtual camera holds still while the turn carries the crop window towards its edge;
    # foreseeing the turn it turns along, near the camera.
    assert max(angle(f) for f in forecast[steady]) < 0.25 * max(angle(f) for f in blind[steady])
    ones = np.full(SHAPE, 255, np.uint8)
    for fix in forecast:
        assert compensate(ones, fix, model="rotation", image_intrinsics=CAMERA, zoom=1.25).min() == 255


def test_a_correction_carries_the_in_plane_motion_nearest_its_homography():
    # A roll about the principal point at the centre is an in-plane rotation; a small pan a shift.
    camera = Intrinsics(130.0, 130.0, (SHAPE[1] - 1) / 2, (SHAPE[0] - 1) / 2)
    (still,) = paths.Lock().smoother(SHAPE, camera).push(turned(np.eye(3)))
    (roll,) = paths.Lock().smoother(SHAPE, camera).push(turned(rotation((0, 0, 1), 2.0)))
    (pan,) = paths.Lock().smoother(SHAPE, camera).push(turned(rotation((0, 1, 0), 0.5)))
    # Output p samples the input at K R K⁻¹ p: a roll of +2° about z samples at the rotation by
    # +2° in image coordinates (y down), which is Motion's −2°.
    assert roll.rotation_deg == pytest.approx(-2.0, abs=1e-6) and abs(roll.tx) < 1e-6 and abs(roll.ty) < 1e-6
    # A pan shifts the centre by f tan θ and the frame's edges by up to 1 + x² times that, x = 79.5 / 130.
    centre = 130.0 * math.tan(math.radians(0.5))
    assert centre < pan.tx < centre * (1 + (79.5 / 130.0) ** 2) and abs(pan.ty) < 0.05
    assert abs(still.rotation_deg) < 1e-12 and abs(still.tx) < 1e-12 and abs(still.ty) < 1e-12


def test_log_and_exp_are_inverse_near_zero_and_near_a_half_turn():
    for v in (np.zeros(3), np.array([1e-12, 0, 0]), np.array([0, 0, math.pi - 1e-9]), np.array([0.4, -2.0, 1.1])):
        np.testing.assert_allclose(paths._log(paths._exp(v)), v, atol=1e-9)
    np.testing.assert_allclose(paths._exp(np.array([0, 0, math.pi / 2])), rotation((0, 0, 1), 90.0), atol=1e-12)


def test_the_rotation_model_refuses_motions_without_a_pose():
    smoother = paths.Centred(2).smoother(SHAPE, CAMERA)
    with pytest.raises(ValueError, match="intrinsics"):
        smoother.push(Motion(1.0, 0.0, 0.0, shape=SHAPE))


# --- end to end ------------------------------------------------------------------------------


def test_the_stabilizer_needs_intrinsics_for_the_rotation_model():
    with pytest.raises(ValueError, match="intrinsics"):
        egocomp.Stabilizer(model="rotation")
    with pytest.raises(ValueError, match="model must be"):
        egocomp.Stabilizer(model="affine", intrinsics=CAMERA)


def test_the_stabilizer_renders_the_rotation_model_with_no_border():
    recording = open_recording(RECORDING)
    stabilizer = egocomp.Stabilizer(intrinsics=SMALL_FR1, model="rotation", mode=paths.live(latency=5))
    out = [o for f in recording if (o := stabilizer.process(f.depth, f.image)) is not None]
    out += stabilizer.finish()
    assert len(out) == 8 and all(o.ok for o in out)
    for o in out:
        assert o.correction.pose is not None and o.zoom == pytest.approx(1.25)
        assert o.image.shape == (96, 128, 3)
        assert stabilizer.coverage(o.image.shape, o.correction, zoom=o.zoom).all()


def test_stabilize_and_batch_take_the_rotation_model_and_the_presets(tmp_path, capsys):
    summary = tmp_path / "s.json"
    code = cli.main(
        [
            "stabilize",
            str(RECORDING),
            "-o",
            str(tmp_path / "o.mp4"),
            "--model",
            "rotation",
            "--intrinsics",
            SMALL,
            "--summary",
            str(summary),
            "-q",
        ]
    )
    assert code == 0
    report = json.loads(summary.read_text())
    assert report["frames_out"] == 8 and report["not_estimated"] == {}
    code = cli.main(
        [
            "batch",
            str(RECORDING),
            "--out",
            str(tmp_path / "b"),
            "--model",
            "rotation",
            "--intrinsics",
            SMALL,
            "-q",
        ]
    )
    assert code == 0
    with open(tmp_path / "b" / "summary.csv", newline="") as table:
        (row,) = csv.DictReader(table)
    assert row["status"] == "done" and row["frames"] == "8" and row["not_estimated"] == "0"


def test_the_presets_are_the_tum_cameras_in_any_case():
    assert cli.parse_intrinsics("TUM-fr1", "--intrinsics") == Intrinsics(517.3, 516.5, 318.6, 255.3)
    assert set(PRESETS) == {"tum-fr1", "tum-fr2", "tum-fr3"}
    with pytest.raises(ValueError, match="--intrinsics: Intrinsics.fx"):
        cli.parse_intrinsics("-1,2,3,4", "--intrinsics")


def test_the_rotation_model_without_intrinsics_names_the_flag(tmp_path, capsys):
    code = cli.main(["stabilize", str(RECORDING), "-o", str(tmp_path / "o.mp4"), "--model", "rotation", "-q"])
    assert code == 2
    assert "--intrinsics" in capsys.readouterr().err
    code = cli.main(["stabilize", str(RECORDING), "-o", str(tmp_path / "o.mp4"), "--intrinsics", "tum-fr9", "-q"])
    assert code == 2
    err = capsys.readouterr().err
    assert "--intrinsics" in err and "tum-fr1" in err
