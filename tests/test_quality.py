"""egocomp.quality: the stability scores, shake, cropping ratio, distortion, uncovered share and ITF
of videos whose perfect stabilisation is known, of exact camera paths, and of the shared real clip;
and the ``egocomp quality`` command."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
from egocomp import quality
from egocomp.data import load_sample
from egocomp.io import open_recording

CLIP = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "tum_fr1_rpy"
H, W, N = 192, 256, 30
H_CLIP, W_CLIP = 480, 640  # the shared clip's frames
ZOOM = 1.25
SHIFT = 20


def camera(cx: float, cy: float, angle: float, zoom: float = 1.0) -> np.ndarray:
    """The 3x3 map from the canvas to a frame centred on (cx, cy), turned by ``angle`` degrees."""
    m = np.vstack([cv2.getRotationMatrix2D((cx, cy), angle, zoom), [0, 0, 1]])
    m[:2, 2] += ((W - 1) / 2 - cx, (H - 1) / 2 - cy)
    return m


def film(poses: np.ndarray, zoom: float = 1.0) -> list[np.ndarray]:
    _, canvas = load_sample()
    return [
        cv2.warpAffine(canvas, camera(*p, zoom)[:2], (W, H), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        for p in poses
    ]


def between(poses: np.ndarray, zoom: float = 1.0) -> np.ndarray:
    """The exact homographies from each frame to the next."""
    maps = [camera(*p, zoom) for p in poses]
    return np.array([b @ np.linalg.inv(a) for a, b in zip(maps[:-1], maps[1:])])


# One period of a smooth pan, tilt and roll over the clip; white jitter on top of it.
PHASE = 2 * np.pi * np.arange(N) / (N - 1)
SMOOTH = np.c_[181 + 50 * (1 - np.cos(PHASE)), 184.5 + 10 * np.sin(PHASE), 3 * np.sin(PHASE)]
JITTER = np.clip(np.random.default_rng(1).normal(size=(N, 3)), -2.5, 2.5) * (3.0, 3.0, 1.0)


@pytest.fixture(scope="module")
def shaky() -> list[np.ndarray]:
    return film(SMOOTH + JITTER)


@pytest.fixture(scope="module")
def scores(shaky: list[np.ndarray]) -> dict[str, quality.Quality]:
    """Each version of the shaky clip scored against it: the raw clip itself, half its jitter
    removed, the perfect stabilisation (the smooth path only), and that zoomed by 1.25 so that
    it covers every frame."""
    versions = {
        "raw": shaky,
        "half": film(SMOOTH + JITTER / 2),
        "perfect": film(SMOOTH),
        "zoomed": film(SMOOTH, ZOOM),
    }
    return {name: quality.score(video, shaky) for name, video in versions.items()}


@pytest.mark.slow
def test_the_perfect_stabilisation_scores_as_steady(scores: dict[str, quality.Quality]) -> None:
    for name in ("perfect", "zoomed"):
        q = scores[name]
        assert q.ss > 0.99 and q.ssd > 0.99, (name, q)
        assert q.shake_px < 0.15 * scores["raw"].shake_px and q.shake_px < 0.5, (name, q)
        assert q.shake_deg < 0.2 * scores["raw"].shake_deg and q.shake_deg < 0.1, (name, q)
        assert q.failed_pairs == 0 and q.failed_frames == 0


@pytest.mark.slow
def test_the_raw_video_ranks_last(scores: dict[str, quality.Quality]) -> None:
    order = ["raw", "half", "perfect"]
    assert [scores[n].ssd for n in order] == sorted(scores[n].ssd for n in order)
    assert [scores[n].shake_px for n in order] == sorted((scores[n].shake_px for n in order), reverse=True)
    assert [scores[n].shake_deg for n in order] == sorted((scores[n].shake_deg for n in order), reverse=True)


@pytest.mark.slow
def test_the_tracked_path_scores_as_the_true_one(scores: dict[str, quality.Quality]) -> None:
    """The raw clip's SIFT path gives what its exact homographies give."""
    exact = quality.path_quality(between(SMOOTH + JITTER), shape=(H, W))
    raw = scores["raw"]
    assert raw.shake_px == pytest.approx(exact["shake_px"], rel=0.1)
    assert raw.shake_deg == pytest.approx(exact["shake_deg"], rel=0.1)
    assert raw.ssd == pytest.approx(exact["ssd"], abs=0.01)
    assert raw.ss == pytest.approx(exact["ss"], abs=0.01)


@pytest.mark.slow
def test_the_crop_distortion_and_coverage_are_the_known_ones(scores: dict[str, quality.Quality]) -> None:
    raw, perfect, zoomed = scores["raw"], scores["perfect"], scores["zoomed"]
    # The raw clip is its own input: every frame maps to itself.
    assert raw.cropping_ratio == pytest.approx(1.0, abs=1e-6)
    assert raw.distortion == pytest.approx(1.0, abs=1e-6)
    assert raw.uncovered == pytest.approx(0.0, abs=1e-6)
    # Undoing the jitter is a rigid map: no crop, no distortion, but the jitter's gaps show.
    assert perfect.cropping_ratio == pytest.approx(1.0, abs=0.002)
    assert perfect.distortion == pytest.approx(1.0, abs=0.005)
    assert 0.005 < perfect.uncovered < 0.05
    # Zooming by 1.25 crops to 0.8 and covers every frame.
    assert zoomed.cropping_ratio == pytest.approx(1 / ZOOM, abs=0.002)
    assert zoomed.distortion == pytest.approx(1.0, abs=0.01)
    assert zoomed.uncovered == pytest.approx(0.0, abs=1e-3)


@pytest.mark.slow
def test_a_known_shift_leaves_its_share_uncovered(shaky: list[np.ndarray]) -> None:
    moved = [cv2.warpAffine(f, np.float32([[1, 0, SHIFT], [0, 1, 0]]), (W, H)) for f in shaky[:14]]
    q = quality.score(moved, shaky[:14])
    assert q.uncovered == pytest.approx(SHIFT / (W - 1), abs=1e-3)
    assert q.cropping_ratio == pytest.approx(1.0, abs=0.002)


# --- the path's metrics on exact paths ----------------------------------------------------------


# The frames of the exact paths: (height, width).
FRAME = (480, 640)


def translations(x: np.ndarray, y: np.ndarray | None = None) -> np.ndarray:
    """Inter-frame homographies whose path (DIFRINT's product) translates by (x[k], y[k])."""
    y = np.zeros_like(x) if y is None else y
    steps = np.diff(np.c_[x, y], axis=0, prepend=0.0)
    h = np.tile(np.eye(3), (len(x), 1, 1))
    h[:, :2, 2] = steps
    return h


def rotations(angle: np.ndarray) -> np.ndarray:
    steps = np.radians(np.diff(angle, prepend=0.0))
    h = np.tile(np.eye(3), (len(angle), 1, 1))
    h[:, 0, 0] = h[:, 1, 1] = np.cos(steps)
    h[:, 1, 0], h[:, 0, 1] = np.sin(steps), -np.sin(steps)
    return h


def sines(n: int, m: int) -> np.ndarray:
    """The m-th component of the sine series of n samples, ``sin(π m k / (n − 1))``: 0 at both ends."""
    return np.sin(np.pi * m * np.arange(n) / (n - 1))


def test_the_shake_is_the_rms_above_the_low_band() -> None:
    n = 64
    low = 30 * sines(n, 4)  # periods of half the path: in the low band
    high = 1.5 * sines(n, 20)  # a tenth of it: above
    rms = math.sqrt((n - 1) / (2 * n))  # of a sine series' component over its n samples
    q = quality.path_quality(translations(low + high, 40 + low), shape=FRAME)
    assert q["shake_px"] == pytest.approx(1.5 * rms, rel=1e-9)
    q = quality.path_quality(rotations(low / 10 + high / 10), shape=FRAME)
    assert q["shake_deg"] == pytest.approx(0.15 * rms, rel=1e-9)
    assert q["ss_rotation"] < 1
    # Only the low band: there is no shake; and, of the FFT's low band, the score is 1.
    q = quality.path_quality(translations(40 + low, low), shape=FRAME)
    assert q["shake_px"] == pytest.approx(0.0, abs=1e-9)
    q = quality.path_quality(rotations(low / 10), shape=FRAME)
    assert q["shake_deg"] == pytest.approx(0.0, abs=1e-9)
    q = quality.path_quality(translations(40 + 30 * np.cos(2 * np.pi * 2 * np.arange(n) / n)), shape=FRAME)
    assert q["ss_translation"] == pytest.approx(1.0)


@pytest.mark.parametrize(
    "smooth",
    [
        600 * sines(118, 1),  # one swing out and back, ending at twice the speed it starts at
        30 * np.arange(118.0) ** 2 / (2 * 117),  # a pan that speeds up from 0 to 30 px a frame
        1e-3 * (np.arange(118.0) - 40) ** 3,
    ],
    ids=["swing", "speeding-up", "cubic"],
)
def test_a_smooth_motion_is_no_shake_however_it_ends(smooth: np.ndarray) -> None:
    """A path that ends at another speed than it starts at is, to the FFT of the detrended path, a
    kink where it wraps around, and its harmonics fill the high band: these smooth motions read
    2.5-6 px of shake that way. Through the odd extension about the ends they read almost none,
    and a shake on top reads as it does alone."""
    assert quality.path_quality(translations(smooth), shape=FRAME)["shake_px"] < 0.4
    bob = 5 * np.sin(2 * np.pi * np.arange(118) / 15)  # a walker's bob at 2 Hz
    alone = quality.path_quality(translations(bob), shape=FRAME)["shake_px"]
    assert alone == pytest.approx(5 / math.sqrt(2), rel=0.03)
    assert quality.path_quality(translations(smooth + bob), shape=FRAME)["shake_px"] == pytest.approx(alone, rel=0.1)


def test_a_rolling_shutters_shear_is_no_turn() -> None:
    """A rolling shutter exposes a panning camera's rows one after another, so each row lands a
    little further along: the pan slants the image's columns (x' = x + d + s y) and leaves its rows
    as they are. The shake reads the turn of the rows, so the slant turns nothing."""
    n = 64
    pan = 20 * np.arange(n) + 10 * sines(n, 16)
    h = translations(pan)
    slant = 0.02 * np.diff(pan, prepend=0.0) / 20  # 1.1° at 20 px a frame, about the centre's row
    h[:, 0, 1], h[:, 0, 2] = slant, h[:, 0, 2] - slant * (FRAME[0] - 1) / 2
    q = quality.path_quality(h, shape=FRAME)
    assert q["shake_deg"] < 1e-9
    assert q["shake_px"] == pytest.approx(10 * math.sqrt((n - 1) / (2 * n)), rel=0.01)


def test_the_shake_reads_the_path_about_the_frames_centre() -> None:
    """A camera turned about its optical axis through the frame's centre (a roll) moves the centre
    by nothing, and one tilted about a horizontal axis (a pitch) turns the image about it by
    nothing: each shake is the other motion's alone. Read from the top-left corner, as the
    stability score reads the path, a 1° roll moves that corner by 7 px, and a tilt turns the
    image by 0.6 of its angle."""
    h, w = FRAME
    f = 520.0
    k = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1]])
    n = 64
    shake = 0.8 * np.cos(2 * np.pi * 11 * (np.arange(n) - (n - 1) / 2) / n)  # degrees, above the low band

    def turned(axis: int) -> np.ndarray:
        """The inter-frame homographies ``K R_{k+1} R_kᵀ K⁻¹`` of a camera turned about ``axis``."""
        out = []
        for a, b in zip(np.radians(shake[:-1]), np.radians(shake[1:])):
            step = b - a
            r = np.eye(3)
            i, j = [(1, 2), (0, 2), (0, 1)][axis]
            r[i, i] = r[j, j] = np.cos(step)
            r[i, j], r[j, i] = -np.sin(step), np.sin(step)
            out.append(k @ r @ np.linalg.inv(k))
        return np.array(out)

    roll = quality.path_quality(turned(2), shape=FRAME)
    assert roll["shake_px"] < 1e-9
    assert roll["shake_deg"] == pytest.approx(0.8 / math.sqrt(2), rel=0.05)
    pitch = quality.path_quality(turned(0), shape=FRAME)
    assert pitch["shake_deg"] < 1e-9
    # A tilt of 0.8° shifts the centre by f tan(0.8°) = 7.3 px.
    assert pitch["shake_px"] == pytest.approx(f * np.tan(np.radians(0.8)) / math.sqrt(2), rel=0.05)
    # The scores read from the corner: the roll moves it, so its translation is no longer still.
    assert roll["ss_translation"] < 1


def test_detrending_ignores_where_the_path_ends() -> None:
    """A pan that ends away from its start wraps around as a jump for the FFT: SS sees its tail,
    SSd does not."""
    n = 60
    k = np.arange(n)
    pan = 100 + 3 * k + 5 * np.sin(2 * np.pi * 3 * k / (n - 1))
    q = quality.path_quality(
        translations(pan) @ rotations(0.05 * k + 0.5 * np.sin(2 * np.pi * 2 * k / (n - 1))), shape=FRAME
    )
    assert q["ss"] < 0.95
    assert q["ssd"] > 0.995
    assert q["ss"] == min(q["ss_translation"], q["ss_rotation"])


def test_windowed_shake_is_the_shake_whatever_the_length() -> None:
    """On a long path, a slow sway lands above the whole path's low band (periods under a sixth of
    its length) and counts as shake; over windows of about its period it is in each window's low
    band, and only the true shake is left."""
    k = np.arange(600)
    sway = 40 * np.sin(2 * np.pi * k / 60)
    shake = 1.5 * np.cos(2 * np.pi * k / 6)
    path = translations(100 + sway + shake, 50 + 0 * sway)
    assert quality.path_quality(path, shape=FRAME)["shake_px"] > 20
    px, deg = quality.windowed_shake(path, 61, shape=FRAME)
    assert px == pytest.approx(1.5 / math.sqrt(2), rel=0.1) and deg == 0.0
    assert quality.windowed_shake(translations(100 + sway), 61, shape=FRAME)[0] < 0.3
    # A single window is the whole path's score.
    assert (
        quality.windowed_shake(path[:61], 61, shape=FRAME)[0]
        == quality.path_quality(path[:61], shape=FRAME)["shake_px"]
    )


@pytest.mark.parametrize(("window", "error"), [(11, ValueError), (601, ValueError), (60.0, TypeError)])
def test_windowed_shake_rejects_a_bad_window(window: object, error: type[Exception]) -> None:
    with pytest.raises(error, match="window"):
        quality.windowed_shake(np.tile(np.eye(3), (600, 1, 1)), window, shape=FRAME)  # type: ignore[arg-type]


def test_windowed_shake_refuses_what_path_quality_refuses() -> None:
    with pytest.raises(ValueError, match=r"\(M, 3, 3\)"):
        quality.windowed_shake(np.zeros((20, 2, 3)), 12, shape=FRAME)


def test_a_motionless_path_is_perfectly_stable() -> None:
    q = quality.path_quality(np.tile(np.eye(3), (20, 1, 1)), shape=FRAME)
    assert (q["ss"], q["ssd"], q["shake_px"], q["shake_deg"]) == (1.0, 1.0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("homographies", "message"),
    [(np.eye(3)[None].repeat(11, 0), "at least 12"), (np.zeros((20, 2, 3)), r"\(M, 3, 3\)")],
)
def test_path_quality_rejects_bad_paths(homographies: np.ndarray, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        quality.path_quality(homographies, shape=FRAME)


# --- the uncovered share ------------------------------------------------------------------------


def raster_uncovered(matrix: np.ndarray, shape: tuple[int, int]) -> float:
    """The oracle: the share of output pixels that warping an all-ones input leaves at 0."""
    ones = np.ones(shape, np.uint8)
    return 1 - cv2.warpPerspective(ones, matrix, shape[::-1], flags=cv2.INTER_NEAREST).mean()


def test_uncovered_share_is_exact() -> None:
    shape = (100, 201)
    assert quality.uncovered_share(np.eye(3), shape) == 0.0
    assert quality.uncovered_share([[1, 0, 20], [0, 1, 0]], shape) == pytest.approx(20 / 200)
    assert quality.uncovered_share([[1, 0, -10], [0, 1, 33]], shape) == pytest.approx(1 - 190 * 66 / (200 * 99))
    half = cv2.getRotationMatrix2D((100, 49.5), 0, 0.5)
    assert quality.uncovered_share(half, shape) == pytest.approx(0.75)
    assert quality.uncovered_share(cv2.getRotationMatrix2D((100, 49.5), 7, 1.3), shape) == 0.0
    assert quality.uncovered_share([[1, 0, 500], [0, 1, 0]], shape) == 1.0
    # A smaller input, mapped onto the output's top-left quarter (centres 0..99 of 0..200).
    assert quality.uncovered_share(np.eye(3), shape, input_shape=(50, 100)) == pytest.approx(1 - 99 * 49 / (200 * 99))


def test_uncovered_share_matches_a_raster_under_perspective() -> None:
    rng = np.random.default_rng(3)
    shape = (240, 320)
    for _ in range(5):
        m = np.eye(3) + rng.normal(scale=[[0.05, 0.05, 10], [0.05, 0.05, 10], [1e-4, 1e-4, 0]])
        assert quality.uncovered_share(m, shape) == pytest.approx(raster_uncovered(m, shape), abs=0.01)
    # The horizon (w = 0) crosses the input: only what lies in front of the camera counts.
    horizon = np.array([[1.0, 0, 0], [0, 1, 0], [0, -1 / 100, 1.5]])
    assert 0 < quality.uncovered_share(horizon, shape) < 1


@pytest.mark.parametrize(
    ("matrix", "shape", "message"),
    [
        (np.eye(2), (10, 10), "matrix must have shape"),
        (np.eye(3), (1, 10), "shape must be"),
        (np.full((3, 3), np.nan), (10, 10), "finite"),
    ],
)
def test_uncovered_share_rejects_bad_arguments(matrix: np.ndarray, shape: tuple[int, int], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        quality.uncovered_share(matrix, shape)


# --- ITF and repeated frames --------------------------------------------------------------------


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    return cv2.PSNR(cv2.cvtColor(a, cv2.COLOR_BGR2GRAY), cv2.cvtColor(b, cv2.COLOR_BGR2GRAY))


@pytest.mark.slow
def test_repeated_frames_are_left_out_of_itf_and_counted(shaky: list[np.ndarray]) -> None:
    frames = shaky[:14]
    repeats = {3, 8, 9}  # frame k + 1 repeats frame k
    video = []
    for k, f in enumerate(frames):
        video.append(f)
        if k in repeats:
            video.append(f.copy())
    q = quality.score(video)
    assert q.repeated == len(repeats)
    expected = [psnr(a, b) for a, b in zip(frames[:-1], frames[1:])]
    assert q.itf == pytest.approx(np.mean(expected), abs=1e-6)
    assert q.frames == len(frames) + len(repeats)


@pytest.mark.slow
def test_with_the_input_a_repeat_is_a_repeated_input_frame(shaky: list[np.ndarray]) -> None:
    """A repeated input frame is left out even where the output differs; an output that holds
    still over a moving input is not a repeat, and its identical pair makes ITF infinite."""
    frames = shaky[:14]
    source = frames[:5] + [frames[4].copy()] + frames[5:13]  # input frames 4 and 5 are one
    output = [cv2.warpAffine(f, np.float32([[1, 0, k % 3], [0, 1, 0]]), (W, H)) for k, f in enumerate(source)]
    q = quality.score(output, source)
    assert q.repeated == 1 and math.isfinite(q.itf)
    still = quality.score([frames[0]] * 14, frames)
    assert still.repeated == 0 and still.itf == math.inf
    assert quality.score([frames[0]] * 14).itf is None


@pytest.mark.slow
def test_itf_with_the_input_counts_only_the_area_both_frames_show(shaky: list[np.ndarray]) -> None:
    frames = shaky[:14]
    moved = [cv2.warpAffine(f, np.float32([[1, 0, SHIFT], [0, 1, 0]]), (W, H)) for f in frames]
    alone = quality.score(moved)
    against = quality.score(moved, frames)
    expected = np.mean([psnr(a[:, SHIFT:], b[:, SHIFT:]) for a, b in zip(moved[:-1], moved[1:])])
    assert against.itf == pytest.approx(expected, abs=0.1)
    assert alone.itf > against.itf  # the black border the shift leaves agrees with itself


# --- the real clip, the trackers, the errors ----------------------------------------------------


@pytest.mark.slow
def test_the_real_clip_scores_as_a_shaky_hand_held_camera() -> None:
    images = [image for (_, _, image), _ in zip(open_recording(CLIP), range(20))]
    sift = quality.score(images, images)
    assert sift.frames == 20 and sift.failed_pairs == 0 and sift.failed_frames == 0
    # Its first 0.6 s mostly turn: about the centre the motion capture's path has 0.92 px and
    # 0.083° of shake.
    assert 0.5 < sift.ss < 0.99 and 0.5 < sift.shake_px < 1.5 and 0.04 < sift.shake_deg < 0.15
    assert sift.cropping_ratio == pytest.approx(1.0) and sift.uncovered == pytest.approx(0.0, abs=1e-9)
    homographies, failed = quality.track(images, tracker="klt", return_failed=True)
    assert homographies.shape == (19, 3, 3) and not failed.any()
    klt = quality.path_quality(homographies, shape=images[0].shape[:2])
    assert klt["ss"] == pytest.approx(sift.ss, abs=0.05)
    assert klt["shake_px"] == pytest.approx(sift.shake_px, rel=0.3)


@pytest.mark.slow
def test_the_whole_real_clips_shake_is_the_one_the_motion_capture_saw(data_dir: Path) -> None:
    """Over the shared clip's 120 frames the camera turns tens of degrees about its three axes. The
    path tracked in the frames themselves, read as the shake reads it, moves as the ground truth's
    in-plane path does (each pair's motion fitted to the motion capture's pose, at the image's
    instants): in its high band the two correlate above 0.85 in x, y and turn, and the shakes agree
    to a fifth. Read from the image's y axis, as the stability score reads its rotation, the turn
    correlates at 0.55: a rolling shutter slants the columns of a panning camera's frames."""
    from egocomp.lab import groundtruth, real

    clip = real.load_recording(data_dir / "tum_fr1_rpy")
    camera = real.Camera(517.3, 516.5, 318.6, 255.3)  # TUM's fr1 depth camera
    pairs = [(k, k + 1) for k in range(len(clip.depth) - 1)]
    fits = groundtruth.truths(clip.truth, pairs, lambda k: real.metres(clip.depth[k], camera), camera, "image")
    truth = np.array([np.vstack([f.motion.matrix, (0, 0, 1)]) for f in fits if f is not None])
    assert len(truth) == len(pairs)
    tracked = quality.track([image for _, _, image in open_recording(data_dir / "tum_fr1_rpy")], tracker="klt")
    shape = (H_CLIP, W_CLIP)
    a, b = quality.path_quality(tracked, shape=shape), quality.path_quality(truth, shape=shape)
    assert a["shake_px"] == pytest.approx(b["shake_px"], rel=0.2) and 5 < b["shake_px"] < 30, (a, b)
    assert a["shake_deg"] == pytest.approx(b["shake_deg"], rel=0.2) and 0.1 < b["shake_deg"] < 2, (a, b)
    (path, turn), (true_path, true_turn) = (quality._in_plane_path(m, *shape) for m in (tracked, truth))

    def band(signal: np.ndarray) -> np.ndarray:
        return quality._high_band(quality._detrend(signal))

    for mine, theirs in ((path[:, 0, 2], true_path[:, 0, 2]), (path[:, 1, 2], true_path[:, 1, 2]), (turn, true_turn)):
        assert np.corrcoef(band(mine), band(theirs))[0, 1] > 0.85


def test_a_homography_that_sends_the_centre_to_infinity_is_refused() -> None:
    path = np.tile(np.eye(3), (20, 1, 1))
    path[7, 2, :2] = (-1 / 319.5, 0.0)  # w = 0 at x = 319.5, the centre's column
    with pytest.raises(ValueError, match="homography 7 maps the frame's centre"):
        quality.path_quality(path, shape=FRAME)


@pytest.mark.slow
def test_track_counts_the_pairs_it_cannot_track(shaky: list[np.ndarray]) -> None:
    flat = np.full((H, W), 128, np.uint8)
    frames = [cv2.cvtColor(f, cv2.COLOR_BGR2GRAY) for f in shaky[:3]] + [flat, flat]
    homographies, failed = quality.track(frames, return_failed=True)
    assert failed.tolist() == [False, False, True, True]
    np.testing.assert_array_equal(homographies[2:], np.tile(np.eye(3), (2, 1, 1)))
    exact = between(SMOOTH[:2] + JITTER[:2])[0]
    np.testing.assert_allclose(homographies[0][:2, :2], exact[:2, :2], atol=2e-3)
    np.testing.assert_allclose(homographies[0][:2, 2], exact[:2, 2], atol=0.5)


class _Given(quality._Sift):
    """A tracker whose matches are given: ``features`` is the points themselves."""

    def features(self, gray: np.ndarray) -> np.ndarray:
        return gray

    def matches(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return a, b


@pytest.mark.parametrize(
    ("matrix", "tracked"),
    [
        (camera(130, 90, 3.0), True),
        (np.array([[-1.0, 0, W - 1], [0, 1, 0], [0, 0, 1]]), False),  # a mirrored frame
        (np.array([[1.0, 0, 0], [0, 1, 0], [-1 / 100, 0, 1]]), False),  # x = 100 goes to infinity
    ],
)
def test_a_homography_that_is_no_camera_motion_is_not_tracked(matrix: np.ndarray, tracked: bool) -> None:
    grid = np.stack(np.meshgrid(np.linspace(20, W - 20, 6), np.linspace(20, H - 20, 5)), -1).reshape(-1, 2)
    moved = cv2.perspectiveTransform(grid[None].astype(np.float64), matrix)[0]
    found = _Given().homography(grid.astype(np.float32), moved.astype(np.float32), (H, W))
    assert (found is not None) == tracked
    if tracked:
        np.testing.assert_allclose(found / found[2, 2], matrix, atol=1e-4)


def test_a_homography_that_sends_the_frames_centre_to_infinity_is_not_tracked() -> None:
    """Matches on the left of the frame only, and a fit that is finite over them but sends the
    frame's centre (x = 127.5) beyond infinity (x = 100 goes there): the shake's path could not be
    read about it."""
    grid = np.stack(np.meshgrid(np.linspace(10, 90, 5), np.linspace(20, H - 20, 5)), -1).reshape(-1, 2)
    matrix = np.array([[1.0, 0, 0], [0, 1, 0], [-1 / 100, 0, 1]])
    moved = cv2.perspectiveTransform(grid[None].astype(np.float64), matrix)[0]
    given = _Given()
    assert given.homography(grid.astype(np.float32), moved.astype(np.float32), (H, W)) is None
    # The same matches in a frame half as wide, whose centre the fit keeps in front: tracked.
    assert given.homography(grid.astype(np.float32), moved.astype(np.float32), (H, W // 2)) is not None


@pytest.mark.slow
def test_score_rejects_bad_arguments(shaky: list[np.ndarray]) -> None:
    with pytest.raises(ValueError, match="tracker must be one of sift, klt, got 'orb'"):
        quality.score(shaky, tracker="orb")
    with pytest.raises(ValueError, match="max_frames must be at least 13, got 5"):
        quality.score(shaky, max_frames=5)
    with pytest.raises(ValueError, match="input has 13 frames and video more"):
        quality.score(shaky[:14], shaky[:13])
    with pytest.raises(ValueError, match="at least 13 frames, got 12"):
        quality.score(shaky[:12])
    with pytest.raises(TypeError, match="video frame 0 must be uint8, got float64"):
        quality.score([f.astype(float) for f in shaky[:13]])
    with pytest.raises(FileNotFoundError, match="no such file"):
        quality.score("/nonexistent/video.mp4")


# --- the command --------------------------------------------------------------------------------


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="egocomp")
    quality.add_parser(p.add_subparsers(dest="command"))
    return p


@pytest.mark.slow
def test_the_command_prints_a_table_and_writes_json(
    tmp_path: Path, shaky: list[np.ndarray], capsys: pytest.CaptureFixture[str]
) -> None:
    out, source = tmp_path / "out", tmp_path / "in"
    for folder, frames in ((source, shaky[:14]), (out, film(SMOOTH[:14], ZOOM))):
        folder.mkdir()
        for k, f in enumerate(frames):
            cv2.imwrite(str(folder / f"{k:04d}.png"), f)
    args = parser().parse_args(["quality", str(out), "--input", str(source), "--json", str(tmp_path / "q.json")])
    assert quality.run(args) == 0
    table = capsys.readouterr().out
    assert table.startswith("14 frames\n") and re.search(r"cropping ratio +0\.80\d\n", table)
    written = json.loads((tmp_path / "q.json").read_text())
    assert list(written) == [f.name for f in dataclasses.fields(quality.Quality)]
    assert written["frames"] == 14 and written["cropping_ratio"] == pytest.approx(1 / ZOOM, abs=0.002)


def test_the_command_fails_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = parser().parse_args(["quality", str(tmp_path / "missing.mp4"), "--tracker", "klt"])
    assert quality.run(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("egocomp quality: ") and "missing.mp4" in err and err.count("\n") == 1


def test_egocomp_quality_is_a_subcommand(tmp_path, capsys):
    from egocomp import cli

    frames = tmp_path / "frames"
    frames.mkdir()
    rng = np.random.default_rng(0)
    import cv2

    base = cv2.GaussianBlur((rng.random((120, 160)) * 255).astype(np.uint8), (5, 5), 1.5)
    for k in range(16):
        cv2.imwrite(str(frames / f"{k:03d}.png"), np.roll(base, k, axis=1))
    assert cli.main(["quality", str(frames), "--tracker", "klt"]) == 0
    out = capsys.readouterr().out
    assert "SS" in out and "shake" in out
    assert cli.main(["quality", str(tmp_path / "nothing.mp4")]) == 2
