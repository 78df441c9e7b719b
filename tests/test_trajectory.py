"""Trajectory smoothing and the Stabilizer's modes: what a stabiliser keeps of the motion and what
it removes, the causal filter's lag, and the borders' geometry against OpenCV."""

from __future__ import annotations

import cv2
import egocomp
import numpy as np
import pytest
from egocomp import trajectory as paths
from egocomp.compensation import MAX_COVERING_ZOOM, covering_zoom
from egocomp.data import load_sample
from helpers import high_band

N = 200


def pan(v: float = 3.0, n: int = N) -> np.ndarray:
    k = np.arange(n, dtype=float)
    return np.stack([v * k, -0.5 * v * k, 0.1 * k], axis=1)


def jitter(amplitude: float = 2.0) -> np.ndarray:
    s = np.where(np.arange(N) % 2 == 0, 1.0, -1.0)
    return np.stack([amplitude * s, -amplitude * s, 0.5 * s], axis=1)


@pytest.mark.parametrize("radius", [1, 5, 25])
def test_the_centred_filter_keeps_a_constant_pan_exactly_ends_included(radius):
    np.testing.assert_allclose(paths.smooth_centred(pan(), radius), pan(), atol=1e-9)


@pytest.mark.parametrize("radius", [5, 25])
def test_the_causal_filter_trails_a_constant_pan_by_its_radius(radius):
    path = pan(3.0, n=20 * radius)
    smoothed = paths.smooth_causal(path, radius)
    steady = slice(12 * radius, None)
    # s_k = x_{k - radius} once the start has died away: a lag of radius frames, a shift of radius · v.
    np.testing.assert_allclose(smoothed[steady], path[steady] - radius * (path[1] - path[0]), atol=0.02)
    # It uses no later frame: the first frames' output does not depend on what comes after.
    half = len(path) // 2
    changed = path.copy()
    changed[half:] += 100.0
    np.testing.assert_array_equal(paths.smooth_causal(changed, radius)[:half], smoothed[:half])


@pytest.mark.parametrize("smooth", [paths.smooth_centred, paths.smooth_causal])
def test_pure_jitter_comes_out_steady(smooth):
    smoothed = smooth(jitter(2.0), 25)
    # The smoothed camera stands still (the jitter averages out), so the warp removes the jitter:
    # all along for the centred filter, once its start has died away for the causal one.
    if smooth is paths.smooth_centred:
        # The ends' line through the last radius + 1 frames leans a little with the shake.
        assert np.abs(smoothed[25:-25]).max() < 0.01 * 2.0 and np.abs(smoothed).max() < 0.2 * 2.0
    else:
        assert np.abs(smoothed[150:]).max() < 0.05 * 2.0


def test_a_walk_that_turns_keeps_its_turn_and_loses_its_sway():
    k = np.arange(N, dtype=float)
    turn = np.clip((k - 60) / 60, 0, 1) * 30.0  # a 30° turn over two seconds
    sway = jitter(1.5)
    path = np.stack([2.0 * k, np.zeros(N), turn], axis=1) + sway
    smoothed = paths.smooth_centred(path, 15)
    intended = path - sway
    assert abs(smoothed[-1, 2] - 30.0) < 0.5  # the turn is kept
    # Away from the turn's corners, which the filter rounds, the smoothed path is the intended one
    # within a fraction of the sway.
    straight = (np.abs(k - 60) > 30) & (np.abs(k - 120) > 30)
    assert np.abs(smoothed - intended)[straight].max() < 0.4
    assert np.abs(path - intended).max() == pytest.approx(1.5)


def test_radius_zero_follows_the_camera_and_bad_arguments_are_named():
    np.testing.assert_array_equal(paths.smooth_centred(pan(), 0), pan())
    np.testing.assert_array_equal(paths.smooth_causal(pan(), 0), pan())
    with pytest.raises(ValueError, match=r"smoothing_radius must be >= 0 and <= \d+, got -1"):
        paths.smooth_centred(pan(), -1)
    with pytest.raises(ValueError, match=r"trajectory must have shape \(N, 3\), got \(200,\)"):
        paths.smooth_causal(pan()[:, 0], 3)


def test_the_correction_undoes_the_cumulative_motion_down_to_the_smoothed_one():
    shape = (120, 160)
    cumulative = egocomp.Motion(7.0, 12.0, -5.0, shape=shape)
    smoothed = egocomp.Motion(5.0, 10.0, -4.0, shape=shape)
    fix = paths.correction(cumulative, np.array([smoothed.tx, smoothed.ty, smoothed.rotation_deg]))
    both = smoothed.compose(fix)
    assert (both.rotation_deg, both.tx, both.ty) == pytest.approx((7.0, 12.0, -5.0))
    lock = paths.correction(cumulative, np.zeros(3))
    assert (lock.rotation_deg, lock.tx, lock.ty) == pytest.approx((7.0, 12.0, -5.0))


def scene_frames(motions: list[egocomp.Motion]) -> list[tuple[np.ndarray, np.ndarray]]:
    disparity, image = load_sample()
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    out = []
    for m in motions:
        back = m.inverse()
        out.append((egocomp.compensate(disparity, back, interpolation="nearest"), egocomp.compensate(gray, back)))
    return out


def walk(n: int = 24) -> list[egocomp.Motion]:
    """A camera that pans 3 px a frame and sways by ±2 px and ±1° about it."""
    shape = load_sample()[0].shape
    return [egocomp.Motion((-1) ** k * 1.0, 3.0 * k + (-1) ** k * 2.0, 0.0, shape=shape) for k in range(n)]


def test_the_live_stabiliser_smooths_as_the_causal_filter_does():
    frames = scene_frames(walk())
    stab = egocomp.Stabilizer(mode="smooth", smoothing_radius=4)
    outs = [stab.process(d, i) for d, i in frames]
    assert all(o.ok for o in outs)
    path = paths.trajectory([o.cumulative for o in outs])
    smoothed = paths.smooth_causal(path, 4)
    for o, s in zip(outs, smoothed):
        want = paths.correction(o.cumulative, s)
        assert (o.correction.rotation_deg, o.correction.tx, o.correction.ty) == pytest.approx(
            (want.rotation_deg, want.tx, want.ty), abs=1e-9
        )
        assert np.array_equal(o.image, stab.render(frames[o.index][1], o.correction))


@pytest.mark.slow
def test_smooth_mode_removes_the_sway_and_keeps_the_pan():
    motions = walk(40)
    frames = scene_frames(motions)
    stab = egocomp.Stabilizer(mode="smooth", smoothing_radius=8)
    outs = [stab.process(d, i) for d, i in frames]
    images = [o.image for o in outs]
    covered = [stab.coverage(i.shape, o.correction) for i, o in zip(images, outs)]
    raw = egocomp.itf([i for _, i in frames][20:])
    steady = egocomp.itf(images[20:], valid=covered[20:])
    # The best a stabiliser that keeps the pan can do: the frames of the pan without the sway.
    shape = motions[0].shape
    pan_only = scene_frames([egocomp.Motion(0.0, 3.0 * k, 0.0, shape=shape) for k in range(20, 40)])
    ideal = egocomp.itf([i for _, i in pan_only])
    assert steady > raw + 3 and steady > ideal - 1.0
    # The pan stays: the virtual camera has moved on by about the pan, less the lag of 8 frames.
    last = outs[-1]
    virtual = last.cumulative.compose(last.correction.inverse())
    assert virtual.tx == pytest.approx(3.0 * (len(motions) - 1 - 8), abs=2.5)


def test_lock_mode_compensates_with_the_cumulative_motion():
    frames = scene_frames(walk(6))
    stab = egocomp.Stabilizer(mode="lock")
    assert stab.mode == paths.Lock() and stab.latency == 0
    for d, i in frames:
        out = stab.process(d, i)
        assert out.correction == out.cumulative
        assert np.array_equal(out.image, egocomp.compensate(i, out.cumulative))


@pytest.mark.parametrize(
    ("options", "error", "message"),
    [
        ({"mode": "follow"}, ValueError, "mode must be one of 'live', 'smooth', 'lock', got 'follow'"),
        ({"smoothing_radius": -2}, ValueError, "smoothing_radius must be >= 0"),
        ({"border_type": "wrap"}, ValueError, "border_type must be one of 'black', 'replicate', 'reflect'"),
        ({"crop_n_zoom": True}, ValueError, "give border_size > 0"),
        ({"crop_n_zoom": 1, "border_size": 4}, TypeError, "crop_n_zoom must be a bool, got int"),
    ],
)
def test_stabilizer_options_are_checked(options, error, message):
    with pytest.raises(error, match=message):
        egocomp.Stabilizer(**options)


def test_zoom_and_border_size_match_opencv():
    rng = np.random.default_rng(3)
    image = cv2.GaussianBlur((rng.random((48, 64)) * 255).astype(np.uint8), (7, 7), 2)
    m = egocomp.Motion(5.0, 3.0, -2.0, shape=(48, 64))
    c = ((64 - 1) / 2, (48 - 1) / 2)
    undo = np.vstack([m.inverse().matrix, [0, 0, 1]])
    for zx, zy in [(1.2, 1.2), (1.25, 1.1)]:
        zoom = np.array([[zx, 0, c[0] * (1 - zx)], [0, zy, c[1] * (1 - zy)], [0, 0, 1]])
        want = cv2.warpAffine(image, (zoom @ undo)[:2], (64, 48))
        got = egocomp.compensate(image, m, zoom=(zx, zy))
        assert np.abs(got.astype(int) - want)[4:-4, 4:-4].max() <= 1
    padded = egocomp.compensate(image, egocomp.Motion(), border_size=3, fill=300)
    assert padded.shape == (54, 70) and (padded[:3] == 255).all() and np.array_equal(padded[3:-3, 3:-3], image)
    mirrored = egocomp.compensate(image, egocomp.Motion(), border="reflect", border_size=2)
    assert np.array_equal(mirrored, cv2.copyMakeBorder(image, 2, 2, 2, 2, cv2.BORDER_REFLECT))
    with pytest.raises(ValueError, match="zoom must be finite and > 0, got 0"):
        egocomp.compensate(image, m, zoom=0)


def test_the_covering_zoom_is_the_least_that_leaves_no_border():
    shape = (120, 160)
    motions = [egocomp.Motion(0, 10, 0), egocomp.Motion(0, -5, 8), egocomp.Motion(3, 0, 0)]
    zoom = covering_zoom(motions, shape)
    ones = np.full(shape, 255, np.uint8)
    assert all(egocomp.compensate(ones, m, zoom=zoom).min() == 255 for m in motions)
    assert min(egocomp.compensate(ones, m, zoom=zoom * 0.98).min() for m in motions) == 0
    assert covering_zoom([egocomp.Motion.identity(shape)], shape) == 1.0
    assert covering_zoom([egocomp.Motion(0, 500, 0)], shape) == MAX_COVERING_ZOOM


def test_a_vidgear_user_swaps_the_class_and_passes_the_depth():
    frames = scene_frames(walk(6))
    ours = egocomp.Stabilizer(smoothing_radius=4, border_size=4, crop_n_zoom=True, border_type="black", mode="smooth")
    same = egocomp.Stabilizer(smoothing_radius=4, border_size=4, crop_n_zoom=True, border_type="black", mode="smooth")
    for depth, image in frames:
        steady = ours.stabilize(image, depth)
        assert np.array_equal(steady, same.process(depth, image).image)
    ours.clean()
    assert ours.process(*frames[3]).index == 0


SHAPE = (240, 320)


def shaky_walk(n: int = 150, seed: int = 0) -> list[egocomp.Motion]:
    """A camera that pans 2 px a frame, turns 0.1° a frame, and shakes by a few px and a degree."""
    rng = np.random.default_rng(seed)
    k = np.arange(n, dtype=float)
    x = 2.0 * k + 6.0 * np.sin(2 * np.pi * k / 9) + rng.normal(0, 1.5, n)
    y = 4.0 * np.sin(2 * np.pi * k / 7) + rng.normal(0, 1.5, n)
    a = 0.1 * k + 1.0 * np.sin(2 * np.pi * k / 11)
    return [egocomp.Motion(a_, x_, y_, shape=SHAPE) for x_, y_, a_ in zip(x, y, a)]


def streamed(mode: paths.Mode, cumulative: list[egocomp.Motion]) -> tuple[list[egocomp.Motion], list[int], float]:
    """Every frame's correction, the frame count at which each came out, and the zoom."""
    smoother = mode.smoother(SHAPE)
    fixes, out_at = [], []
    for k, c in enumerate(cumulative):
        got = smoother.push(c)
        fixes += got
        out_at += [k] * len(got)
    tail = smoother.finish()
    return fixes + tail, out_at + [len(cumulative)] * len(tail), smoother.zoom


def high_band_shake(path: np.ndarray) -> float:
    """The RMS of the translation above its 6th Fourier component, its end-to-end line removed."""
    high = high_band(path, 6)
    return float(np.sqrt(np.mean(high[:, 0] ** 2 + high[:, 1] ** 2)))


@pytest.mark.parametrize(
    "mode",
    [paths.L1Path(crop=0.8, lookahead=20, step=30), paths.live(crop=0.8), paths.Causal(10, crop=0.8)],
    ids=["l1", "receding", "causal-crop"],
)
def test_a_crop_safe_path_never_shows_a_border_and_comes_out_in_time(mode):
    camera = shaky_walk()
    fixes, out_at, zoom = streamed(mode, camera)
    assert len(fixes) == len(camera) and zoom == pytest.approx(1 / 0.8)
    # Every frame's correction is out at most the mode's latency after the frame came in.
    assert all(at - k <= mode.latency for k, at in enumerate(out_at) if at < len(camera))
    assert max(paths.uncovered(f, SHAPE, zoom) for f in fixes) < 1e-6
    ones = np.full(SHAPE, 255, np.uint8)
    assert min(egocomp.compensate(ones, f, zoom=zoom).min() for f in fixes[::7]) == 255


def test_the_l1_path_removes_the_shake_and_keeps_the_pan_and_the_turn():
    camera = shaky_walk()
    fixes, _, _ = streamed(paths.L1Path(crop=0.8, lookahead=20, step=30), camera)
    virtual = np.array([paths.virtual(c, f) for c, f in zip(camera, fixes)])
    path = paths.trajectory(camera)
    assert high_band_shake(virtual) < 0.25 * high_band_shake(path)
    # The intended motion stays: the virtual camera ends where the camera meant to go, within the
    # crop window's margin, and turned as far.
    assert abs(virtual[-1, 0] - 2.0 * 149) < 0.1 * SHAPE[1]
    assert abs(virtual[-1, 2] - 0.1 * 149) < 2.0


def test_the_receding_horizon_decides_within_its_latency():
    camera = shaky_walk(60)
    mode = paths.live(crop=0.8, latency=15)
    assert mode.latency == 15
    _, out_at, _ = streamed(mode, camera)
    # Decided five frames at a time, the last of them at once: 15 to 11 frames after they came in.
    assert [at - k for k, at in enumerate(out_at)][:45] == [15, 14, 13, 12, 11] * 9


@pytest.mark.parametrize(
    "mode",
    [paths.live(), paths.L1Path(), paths.Causal(25, crop=0.8), paths.Centred(25), paths.Lock(reanchor=0.3)],
    ids=["live", "l1", "causal-crop", "centred", "lock"],
)
def test_a_stream_of_any_length_takes_the_same_memory(mode):
    """A robot's stabiliser runs for hours: a smoother holds only the frames its mode still reads,
    where holding every frame's motion would take a few
    hundred bytes a frame, some 300 MB over a day's eight hours at 30 fps."""
    import weakref

    camera = paths.trajectory(shaky_walk(1200))
    smoother = mode.smoother(SHAPE)
    pushed = []
    for x, y, a in camera:  # each a motion the stream makes for its frame and holds no longer
        motion = egocomp.Motion(a, x, y, shape=SHAPE)
        pushed.append(weakref.ref(motion))
        smoother.push(motion)
    held = [k for k, ref in enumerate(pushed) if ref() is not None]
    # The newest frames only: those not yet decided (up to the latency), and what the mode reads
    # of the decided ones (the centred window's radius, the L1 windows' three).
    bound = 2 * mode.latency + paths.FIXED + 1
    assert len(held) <= bound and (not held or held[0] >= len(camera) - bound), held


@pytest.mark.parametrize("speed", [1.5, 3.0])
def test_the_live_horizon_foresees_a_steady_pan_and_keeps_its_margin(speed):
    pan = [egocomp.Motion(0.0, speed * k, 0.0, shape=SHAPE) for k in range(120)]
    margin = 0.1 * (SHAPE[1] - 1)  # crop 0.8: the window may shift a tenth of the width each way
    forecast, _, _ = streamed(paths.live(crop=0.8), pan)
    blind, _, _ = streamed(paths.L1Path(crop=0.8, lookahead=11, step=5), pan)
    assert paths.live(crop=0.8) == paths.L1Path(crop=0.8, lookahead=11, step=5, forecast=15)
    steady = slice(40, 100)  # the start settled, the stream's end not yet in view
    # Without a forecast each window holds still till the crop window forces it along, then rides
    # the window's edge; with one the path pans with the camera and keeps its margin.
    assert min(abs(f.tx) for f in blind[steady]) > 0.99 * margin
    assert max(abs(f.tx) for f in forecast[steady]) < 0.25 * margin
    assert max(paths.uncovered(f, SHAPE, 1 / 0.8) for f in forecast) < 1e-6


def test_windows_hold_their_decided_start_so_the_path_has_no_seam():
    camera = shaky_walk(150)
    whole = paths.solve_l1(camera, SHAPE, 0.8)
    fixes, _, _ = streamed(paths.L1Path(crop=0.8, lookahead=20, step=30), camera)
    steps = [np.diff([paths.virtual(c, f) for c, f in zip(camera, fs)], axis=0) for fs in (whole, fixes)]
    # The windowed path's largest frame-to-frame step is no larger than the whole solution's by more
    # than a pixel: no jump where one window hands over to the next.
    assert np.abs(steps[1][:, :2]).max() < np.abs(steps[0][:, :2]).max() + 1.0


def test_auto_crop_makes_room_for_a_steady_path_within_bounds():
    fixes, _, zoom = streamed(paths.L1Path(crop="auto"), shaky_walk())
    assert 1 / 0.95 <= zoom <= 2.0
    assert max(paths.uncovered(f, SHAPE, zoom) for f in fixes) < 1e-6
    calm = [egocomp.Motion(0.0, 0.5 * k, 0.0, shape=SHAPE) for k in range(60)]
    assert streamed(paths.L1Path(crop="auto"), calm)[2] == pytest.approx(1 / 0.95)


def test_the_causal_crop_clamps_only_where_the_window_would_leave_the_frame():
    camera = shaky_walk()
    free, _, _ = streamed(paths.Causal(25), camera)
    clamped, _, _ = streamed(paths.Causal(25, crop=0.8), camera)
    inside = [paths.uncovered(f, SHAPE, 1 / 0.8) == 0.0 for f in free]
    assert 0 < sum(inside) < len(inside)  # the walk leaves the window sometimes, not always
    first_out = inside.index(False)
    for f, c in zip(free[:first_out], clamped[:first_out]):
        assert (c.rotation_deg, c.tx, c.ty) == (f.rotation_deg, f.tx, f.ty)


def test_lock_reanchors_when_the_reference_leaves_the_view():
    pan = [egocomp.Motion(0.0, 4.0 * k, 0.0, shape=SHAPE) for k in range(100)]
    held, _, _ = streamed(paths.Lock(), pan)
    assert paths.uncovered(held[-1], SHAPE) == 1.0  # the reference has long left the view
    fixes, _, _ = streamed(paths.Lock(reanchor=0.25), pan)
    shares = [paths.uncovered(f, SHAPE) for f in fixes]
    assert max(shares) <= 0.25 and shares.count(0.0) > 1  # it took a new reference, more than once


def test_the_uncovered_share_is_the_share_of_black_pixels():
    ones = np.full(SHAPE, 255, np.uint8)
    for m, zoom in [(egocomp.Motion(0, 16, 0), 1.0), (egocomp.Motion(7, 10, -12), 1.0), (egocomp.Motion(3, 5, 5), 1.2)]:
        black = float((egocomp.compensate(ones, m, zoom=zoom) < 128).mean())
        assert paths.uncovered(m, SHAPE, zoom) == pytest.approx(black, abs=0.004)
    assert paths.uncovered(egocomp.Motion(0, 0, 0), SHAPE) == 0.0
    assert paths.uncovered(egocomp.Motion(0, 1000, 0), SHAPE) == 1.0


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: paths.L1Path(crop=0.3), r"crop must be in \[0.5, 1.0\], got 0.3"),
        (lambda: paths.L1Path(crop="most"), "crop must be a real number, got str"),
        (lambda: paths.Causal(5, crop=1.5), r"crop must be in \[0.5, 1.0\], got 1.5"),
        (lambda: paths.Lock(reanchor=0.0), r"reanchor must be in"),
        (lambda: paths.live(latency=2), "latency must be >= 5"),
        (lambda: paths.L1Path(forecast=-1), r"forecast must be >= 0 and <= 100000, got -1"),
    ],
)
def test_mode_options_are_checked(make, message):
    with pytest.raises((ValueError, TypeError), match=message):
        make()


def test_the_live_default_returns_each_frame_its_latency_later_with_no_border():
    frames = scene_frames(walk(30))
    stab = egocomp.Stabilizer()  # live: the receding horizon
    assert stab.mode == paths.live() and stab.latency == 15
    outs = [stab.process(d, i) for d, i in frames]
    assert outs[:15] == [None] * 15
    got = [o for o in outs if o is not None] + stab.finish()
    # One frame out for every frame in, in order, each 15 frames after it came in.
    assert [o.index for o in got] == list(range(30))
    assert [k - o.index for k, o in enumerate(outs) if o is not None] == [15] * 15
    for o in got:
        assert o.zoom == pytest.approx(1 / 0.8) and paths.uncovered(o.correction, o.image.shape[:2], o.zoom) < 1e-6
        assert np.array_equal(o.image, stab.render(frames[o.index][1], o.correction, zoom=o.zoom))
    # The stabiliser starts a new stream after finish(), and VidGear's stabilize() waits as process() does.
    assert stab.stabilize(frames[0][1], frames[0][0]) is None


def test_a_window_the_solver_cannot_solve_follows_the_camera(monkeypatch):
    tried = []
    monkeypatch.setattr(paths, "_highs", lambda *args: tried.append(args[-1]))  # never optimal
    camera = shaky_walk(20)
    fixes = paths.solve_l1(camera, SHAPE, 0.8)
    assert fixes == [egocomp.Motion.identity(SHAPE)] * 20 and tried == ["simplex", "ipm"]


def l1_programme(cumulative, crop, weights=paths.WEIGHTS):
    """The L1 path's programme as its docs state it, written plainly: the corrections
    B_t = [[1, α, x], [−α, 1, y]] in coordinates centred on the image centre, the residuals
    R_t = F_{t+1} B_{t+1} − B_t (translation, and lever · rotation) with F_{t+1} = C_t C_{t+1}⁻¹,
    their L1 norms and those of their first and second differences, weighed; the crop window's
    corners inside the frame; |α| ≤ MAX_ROTATION. Variables (u = lever · α, x, y) a frame, then one
    bound e ≥ |r| a residual. Returns (cost, A_ub, b_ub, bounds, residual matrix, residual offset)."""
    h, w = SHAPE
    n = len(cumulative)
    lever = 0.5 * np.hypot(w - 1, h - 1)
    centre = np.array([[1, 0, (w - 1) / 2], [0, 1, (h - 1) / 2], [0, 0, 1]])
    frame = [np.linalg.inv(centre) @ np.vstack([c.matrix, [0, 0, 1]]) @ centre for c in cumulative]

    def correction(v, t):
        u, x, y = v[3 * t : 3 * t + 3]
        return np.array([[1, u / lever, x], [-u / lever, 1, y], [0, 0, 1]])

    def residuals(v):
        first = []
        for t in range(n - 1):
            r = frame[t] @ np.linalg.inv(frame[t + 1]) @ correction(v, t + 1) - correction(v, t)
            first.append([r[0, 2], r[1, 2], lever * r[0, 1]])
        first = np.array(first)
        return np.concatenate([first.ravel(), np.diff(first, axis=0).ravel(), np.diff(first, n=2, axis=0).ravel()])

    # The residuals are affine in v: their offset, and their matrix column by column.
    offset = residuals(np.zeros(3 * n))
    matrix = np.stack([residuals(np.eye(3 * n)[j]) - offset for j in range(3 * n)], 1)
    m = len(offset)
    weight = np.concatenate([np.full(3 * (n - 1 - k), wt) for k, wt in enumerate(weights)])
    # −e ≤ M v + offset ≤ e, and each corner of the crop window, moved by B_t, inside the frame.
    a_ub = [np.hstack([matrix, -np.eye(m)]), np.hstack([-matrix, -np.eye(m)])]
    b_ub = [-offset, offset]
    hx, hy, bx, by = crop * (w - 1) / 2, crop * (h - 1) / 2, (w - 1) / 2, (h - 1) / 2
    for t in range(n):
        for qx, qy in ((-hx, -hy), (hx, -hy), (-hx, hy), (hx, hy)):
            # B_t q = (qx + u qy / lever + x, −u qx / lever + qy + y), within ±(bx, by)
            row_x, row_y = np.zeros(3 * n + m), np.zeros(3 * n + m)
            row_x[3 * t : 3 * t + 3] = [qy / lever, 1, 0]
            row_y[3 * t : 3 * t + 3] = [-qx / lever, 0, 1]
            a_ub += [row_x[None], -row_x[None], row_y[None], -row_y[None]]
            b_ub += [[bx - qx], [bx + qx], [by - qy], [by + qy]]
    turn = lever * paths.MAX_ROTATION
    bounds = [(-turn, turn), (None, None), (None, None)] * n + [(0, None)] * m
    cost = np.concatenate([np.zeros(3 * n), weight])
    return cost, np.vstack(a_ub), np.concatenate(b_ub), bounds, matrix, offset


@pytest.mark.parametrize("held", [0, 3])
def test_the_l1_path_is_the_optimum_of_its_programme_written_plainly(held):
    """SciPy's linprog on the programme written from the docs, with no code of the path's own,
    reaches the path's optimum, and the path meets every constraint; with frames held too."""
    from scipy.optimize import linprog

    h, w = SHAPE
    lever = 0.5 * np.hypot(w - 1, h - 1)
    camera = shaky_walk(30)
    fixed = paths.solve_l1(camera[:10], SHAPE, 0.8)[:held]
    fixes = paths.solve_l1(camera, SHAPE, 0.8, fixed=fixed)
    assert fixes[:held] == fixed and len(fixes) == len(camera)
    v = np.array([(lever * np.tan(np.radians(f.rotation_deg)), f.tx, f.ty) for f in fixes]).ravel()
    cost, a_ub, b_ub, bounds, matrix, offset = l1_programme(camera, 0.8)
    bounds[: 3 * held] = [(value, value) for value in v[: 3 * held]]
    ref = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
    assert ref.status == 0
    e = np.abs(matrix @ v + offset)
    assert cost[3 * len(camera) :] @ e == pytest.approx(ref.fun, rel=1e-6)
    assert np.all(a_ub @ np.concatenate([v, e]) <= b_ub + 1e-6)
