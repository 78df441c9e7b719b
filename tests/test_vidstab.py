"""vid.stab transforms files: the local motions reproduce the motions, and ffmpeg's
vidstabtransform, given the true motions, locks a synthetic video to its first frame."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import cv2
import numpy as np
import pytest
from egocomp import Failure, Motion
from egocomp.data import load_sample
from egocomp.io.vidstab import LocalMotion, read_transforms, write_transforms

SHAPE = (240, 320)


def _fit(lms: list[LocalMotion]) -> np.ndarray:
    """The least-squares rotation and translation (2×3, a scale allowed) taking every field's centre
    to ``f + v``: ``x' = a x + b y + tx``, ``y' = −b x + a y + ty``."""
    f = np.array([(lm.fx, lm.fy) for lm in lms], dtype=np.float64)
    g = f + np.array([(lm.vx, lm.vy) for lm in lms], dtype=np.float64)
    ones, zeros = np.ones(len(f)), np.zeros(len(f))
    along_x = np.stack([f[:, 0], f[:, 1], ones, zeros], 1)
    along_y = np.stack([f[:, 1], -f[:, 0], zeros, ones], 1)
    system = np.concatenate([along_x, along_y])
    (a, b, tx, ty), *_ = np.linalg.lstsq(system, np.concatenate([g[:, 0], g[:, 1]]), rcond=None)
    return np.array([[a, b, tx], [-b, a, ty]])


def _corner_error(fit: np.ndarray, expected: np.ndarray, shape: tuple[int, int]) -> float:
    """The largest distance, pixels, between two 2×3 maps' images of the frame's corners."""
    h, w = shape
    corners = np.array([[0, 0], [w - 1, 0], [0, h - 1], [w - 1, h - 1]], dtype=np.float64)
    a = corners @ fit[:, :2].T + fit[:, 2]
    b = corners @ expected[:, :2].T + expected[:, 2]
    return float(np.linalg.norm(a - b, axis=1).max())


def test_round_trip_reproduces_the_motions(tmp_path):
    rng = np.random.default_rng(7)
    motions = [Motion.identity(SHAPE)]
    motions += [Motion(rng.uniform(-3, 3), rng.uniform(-6, 6), rng.uniform(-6, 6), shape=SHAPE) for _ in range(20)]
    motions[5] = Motion.failed(Failure.NO_MATCH, SHAPE)
    path = tmp_path / "transforms.trf"
    write_transforms(path, motions, SHAPE, fields=12)

    assert path.read_text().startswith("VID.STAB 1\n")
    frames = read_transforms(path)
    assert len(frames) == len(motions)
    assert frames[0] == [] and frames[5] == []
    for k, (lms, motion) in enumerate(zip(frames, motions, strict=True)):
        if k in (0, 5):
            continue
        assert len(lms) == 144
        assert all(0 <= lm.fx < SHAPE[1] and 0 <= lm.fy < SHAPE[0] for lm in lms)
        assert all(lm.contrast == 1.0 and lm.match == 0.0 for lm in lms)
        # v points back to the previous frame: the fit is the motion's inverse.
        error = _corner_error(_fit(lms), motion.inverse().matrix, SHAPE)
        assert error < 0.25, f"frame {k}: the local motions miss the motion by {error:.3f} px"


def test_vectors_point_to_the_previous_frame_and_keep_the_fraction(tmp_path):
    # Content moving 3.25 px right and 2 px up was 3.25 px left and 2 px down in the previous frame.
    path = tmp_path / "transforms.trf"
    write_transforms(path, [Motion.identity(SHAPE), Motion(0.0, 3.25, -2.0, shape=SHAPE)], SHAPE)
    lms = read_transforms(path)[1]
    vx = np.array([lm.vx for lm in lms])
    assert set(vx) == {-4, -3}
    assert np.mean(vx) == pytest.approx(-3.25, abs=0.01)
    assert {lm.vy for lm in lms} == {2}


def test_the_first_motion_must_be_the_identity(tmp_path):
    with pytest.raises(ValueError, match=r"motions\[0\] must be the identity"):
        write_transforms(tmp_path / "t.trf", [Motion(1.0, 0.0, 0.0, shape=SHAPE)], SHAPE)


def test_bad_arguments_name_the_value(tmp_path):
    path = tmp_path / "t.trf"
    ok = [Motion.identity(SHAPE)]
    with pytest.raises(ValueError, match=r"fields must be in \[2, 240\].*got 1"):
        write_transforms(path, ok, SHAPE, fields=1)
    with pytest.raises(TypeError, match=r"motions\[1\] must be an egocomp.Motion, got tuple"):
        write_transforms(path, [*ok, (0.0, 1.0, 2.0)], SHAPE)  # type: ignore[list-item]
    with pytest.raises(ValueError, match=r"motions\[1\] is of frames \(10, 10\)"):
        write_transforms(path, [*ok, Motion(0.0, 1.0, 0.0, shape=(10, 10))], SHAPE)


def test_reader_checks_the_header_and_the_counts(tmp_path):
    path = tmp_path / "t.trf"
    path.write_text("VID.STAB 2\nFrame 1 (List 0 [])\n")
    with pytest.raises(ValueError, match="version 2"):
        read_transforms(path)
    path.write_text("TRF1....")
    with pytest.raises(ValueError, match="binary"):
        read_transforms(path)
    path.write_text("# no header\nFrame 1 (List 0 [])\n")
    with pytest.raises(ValueError, match="VID.STAB"):
        read_transforms(path)
    path.write_text("VID.STAB 1\nFrame 1 (List 2 [(LM 1 2 3 4 5 0.5 0.25)])\n")
    with pytest.raises(ValueError, match="says 2 local motions but lists 1"):
        read_transforms(path)
    path.write_text("VID.STAB 1\n#  comment\nFrame 2 (List 1 [(LM -1 2 30 40 16 0.5 0.25)])\n")
    assert read_transforms(path) == [[], [LocalMotion(-1, 2, 30, 40, 16, 0.5, 0.25)]]


def _vidstab_missing() -> str | None:
    """Why ffmpeg cannot run the vid.stab filters here, or None if it can."""
    ffmpeg = shutil.which("ffmpeg")
    if ffmpeg is None:
        return "ffmpeg is not on PATH (Debian/Ubuntu: apt-get install ffmpeg, which is built with libvidstab)"
    filters = subprocess.run([ffmpeg, "-hide_banner", "-filters"], capture_output=True, text=True, check=False).stdout
    if "vidstabtransform" not in filters or "vidstabdetect" not in filters:
        return f"{ffmpeg} is built without libvidstab (no vidstabdetect/vidstabtransform filters)"
    return None


def _ffmpeg(*args: str | Path) -> None:
    done = subprocess.run(["ffmpeg", "-hide_banner", "-loglevel", "error", "-y", *map(str, args)], capture_output=True)
    assert done.returncode == 0, done.stderr.decode(errors="replace")


@pytest.mark.slow
@pytest.mark.skipif(_vidstab_missing() is not None, reason=str(_vidstab_missing()))
def test_vidstabtransform_locks_to_the_first_frame(tmp_path):
    _, colour = load_sample()
    gray = cv2.cvtColor(colour, cv2.COLOR_BGR2GRAY)
    shape = (gray.shape[0] // 2 * 2, gray.shape[1] // 2 * 2)
    first = np.ascontiguousarray(gray[: shape[0], : shape[1]])
    h, w = shape
    rng = np.random.default_rng(3)
    motions = [Motion.identity(shape)]
    motions += [Motion(rng.uniform(-1.5, 1.5), rng.uniform(-4, 4), rng.uniform(-4, 4), shape=shape) for _ in range(9)]
    cumulative = Motion.identity(shape)
    for k, motion in enumerate(motions):
        cumulative = cumulative.compose(motion)
        cv2.imwrite(str(tmp_path / f"in{k:03d}.png"), cv2.warpAffine(first, cumulative.matrix, (w, h)))
    video = tmp_path / "in.mkv"
    _ffmpeg("-framerate", "10", "-i", tmp_path / "in%03d.png", "-c:v", "ffv1", "-pix_fmt", "gray", video)

    # Frame 5 is written as not estimated, and frame 6 with its motion from frame 4, as the
    # stabiliser gives it: vidstabtransform holds frame 5 at frame 4's place and frame 6 is aligned.
    written = list(motions)
    written[5] = Motion.failed(Failure.NO_MATCH, shape)
    written[6] = motions[5].compose(motions[6])
    ours = tmp_path / "ours.trf"
    write_transforms(ours, written, shape)
    # relative=1 sums the inter-frame transforms into the camera path; smoothing=0 keeps all of it.
    _ffmpeg("-i", video, "-vf", f"vidstabtransform=input={ours}:relative=1:smoothing=0:optzoom=0:crop=black",
            "-pix_fmt", "gray", tmp_path / "out%03d.png")  # fmt: skip

    centre = (slice(h // 4, 3 * h // 4), slice(w // 4, 3 * w // 4))
    reference = first[centre].astype(np.float64)
    for k in range(1, len(motions)):
        raw = cv2.imread(str(tmp_path / f"in{k:03d}.png"), cv2.IMREAD_GRAYSCALE)
        out = cv2.imread(str(tmp_path / f"out{k + 1:03d}.png"), cv2.IMREAD_GRAYSCALE)
        raw_diff = np.abs(raw[centre] - reference).mean()
        residual = np.abs(out[centre] - reference).mean()
        if k == 5:  # frame 4's correction: the first frame moved by frame 5's own motion
            held = cv2.warpAffine(first, motions[5].matrix, (w, h))[centre].astype(np.float64)
            off = np.abs(out[centre] - held).mean()
            assert off < 3.5, f"frame 5 is {off:.2f} grey levels from frame 4's place"
            assert residual > 3 * off, f"frame 5 moved by {residual:.2f} against {off:.2f}: not held"
            continue
        # The two bilinear warps alone lose about 1.5 grey levels, and vidstab's own fit to the local
        # motions (a short gradient descent) misses each frame's by up to 0.1 px, which adds up along
        # the path: 1.6 grey levels after one frame and 3.1 after nine, against 13 to 30 raw.
        assert residual < 3.5, f"frame {k}: {residual:.2f} grey levels from the first frame"
        assert residual < raw_diff / 5, f"frame {k}: residual {residual:.2f} against raw {raw_diff:.2f}"

    # vidstabdetect's own file parses, and its local motions agree with ours in sign and size.
    detected = tmp_path / "detected.trf"
    _ffmpeg("-i", video, "-vf", f"vidstabdetect=result={detected}", "-f", "null", "-")
    frames = read_transforms(detected)
    assert len(frames) == len(motions)
    assert frames[0] == []
    for k in range(1, len(motions)):
        assert len(frames[k]) >= 20, f"frame {k}: vidstabdetect kept {len(frames[k])} fields"
        error = _corner_error(_fit(frames[k]), motions[k].inverse().matrix, shape)
        assert error < 1.0, f"frame {k}: vidstabdetect's local motions miss the motion by {error:.2f} px"
