"""The lab's peers (vid.stab through ffmpeg, VidGear, vidstab) on a short jittered clip, and the
side-by-side lab command on a short gait sequence."""

from __future__ import annotations

import inspect
import json
import math

import cv2
import numpy as np
import pytest
from egocomp.io import VideoWriter
from egocomp.io.files import VideoFrames
from egocomp.lab import evaluation, peers, stabilization
from vidgear.gears.stabilizer.asw import ASWStabilizer

# VidGear gives frames only once its 25-frame window is full; vidstab needs more than its 30.
FRAMES = 40
# VidGear 0.3.9 and later flush their window at the end, so only the first frame is dropped.
VIDGEAR_DROPS = 1 if hasattr(ASWStabilizer, "flush") else peers.VIDGEAR_RADIUS
QUICK = stabilization.QUICK_FRAMES
SIZE = (160, 120)  # W x H


def jittered(frames: int = FRAMES) -> list[np.ndarray]:
    """A blurred-noise texture, 160x120 BGR, shaken by a known sinusoidal jitter (px)."""
    rng = np.random.default_rng(1)
    w, h = SIZE
    texture = cv2.GaussianBlur((rng.random((h + 40, w + 40, 3)) * 255).astype(np.uint8), (0, 0), 1.5)
    out = []
    for k in range(frames):
        dx, dy = 4 * math.sin(2.1 * k), 3 * math.cos(1.7 * k)
        shift = np.float32([[1, 0, dx - 20], [0, 1, dy - 20]])
        out.append(cv2.warpAffine(texture, shift, (w, h), flags=cv2.INTER_LINEAR))
    return out


@pytest.fixture(scope="module")
def raw(tmp_path_factory):
    path = tmp_path_factory.mktemp("peers") / "raw.mkv"
    assert peers.raw_video(jittered(), path, fps=30) == FRAMES
    return path


def test_the_raw_video_is_lossless(raw):
    decoded = [f.image for f in VideoFrames(raw)]
    assert len(decoded) == FRAMES
    assert all(np.array_equal(a, b) for a, b in zip(decoded, jittered()))


def test_the_raw_video_names_what_it_cannot_write(tmp_path):
    with pytest.raises(ValueError, match=r"\.mkv; got .*raw\.mp4"):
        peers.raw_video(jittered(2), tmp_path / "raw.mp4")
    with pytest.raises(ValueError, match=r"frame 1 is \(60, 80, 3\)"):
        peers.raw_video([np.zeros((120, 160, 3), np.uint8), np.zeros((60, 80, 3), np.uint8)], tmp_path / "raw.mkv")


def test_the_peers_encode_as_egocomps_writer():
    assert inspect.signature(VideoWriter).parameters["crf"].default == peers.CRF


@pytest.mark.slow
@pytest.mark.parametrize("name", list(peers.PEERS))
def test_each_peer_writes_a_video_of_the_documented_frames(raw, tmp_path, name):
    peer = peers.PEERS[name]
    run = peer.run(raw, tmp_path / f"out{peer.suffix}")
    vidgear = name.startswith("VidGear")
    # VidGear drops its first frame (and without flush() the last smoothing_radius - 1); the others
    # keep every one.
    assert run.frames_out == FRAMES - (VIDGEAR_DROPS if vidgear else 0)
    assert run.first == (1 if vidgear else 0)
    frames = [f.image for f in VideoFrames(run.output)]
    assert len(frames) == run.frames_out and frames[0].shape == (SIZE[1], SIZE[0], 3)
    assert run.frames_in == FRAMES and run.ms_per_frame > 0


@pytest.mark.slow
def test_vidgears_output_frame_j_is_input_frame_j_plus_1(tmp_path):
    # A still texture, each frame marked in a corner: VidGear finds no motion, so it warps by the
    # identity and each output frame shows its input frame's mark.
    still = jittered(1)[0]
    frames = []
    for k in range(30):
        f = still.copy()
        f[:12, :12] = 8 * k
        frames.append(f)
    peers.raw_video(frames, tmp_path / "raw.mkv")
    run = peers.PEERS["VidGear"].run(tmp_path / "raw.mkv", tmp_path / "out.mp4")
    marks = [round(float(np.median(f.image[2:10, 2:10])) / 8) for f in VideoFrames(run.output)]
    assert marks == list(range(run.first, run.first + run.frames_out)) == list(range(1, 31 - VIDGEAR_DROPS))


def test_an_ffmpeg_filter_option_cannot_hold_the_output_name(raw, tmp_path):
    with pytest.raises(ValueError, match="'a:b.trf'"):
        peers.vidstab_ffmpeg(raw, tmp_path / "a:b.mp4")


GAIT_SIZE = (128, 96)  # small, as every method is scored by SIFT


@pytest.fixture(scope="module")
def gait(tmp_path_factory):
    """A walking gait's recording as a .npz stack: depth (disparity) and image."""
    disparity, image = evaluation.load_scene("tsukuba")
    seq = evaluation.gait_sequence(disparity, image, frames=QUICK, size=GAIT_SIZE)
    path = tmp_path_factory.mktemp("gait") / "gait.npz"
    np.savez(path, depth=np.stack(seq.depths), image=np.stack(seq.images))
    return path


@pytest.mark.slow
def test_the_lab_command_writes_every_method_side_by_side(gait, tmp_path):
    assert stabilization.main(["--recording", str(gait), "--quick", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "stabilization.json").read_text())
    methods = [stabilization.RAW, *stabilization.MEASUREMENTS, *stabilization.EGOCOMP_RUNS, *peers.PEERS]
    assert [r["method"] for r in doc["rows"]] == methods
    assert doc["frames"] == QUICK and doc["size"] == "{}x{}".format(*GAIT_SIZE)
    for r in doc["rows"]:
        assert r["error"] is None and r["quality"] is not None, r
        assert (r["ms_per_frame"] is None) == (r["kind"] in ("raw", "measurement")), r
    # The measurement rows are the raw video, encoded or zoomed by the default crop's, no more.
    quality = {r["method"]: r["quality"] for r in doc["rows"]}
    encoded, zoomed, both = (quality[name] for name in stabilization.MEASUREMENTS)
    assert stabilization.MEASURED_ZOOM == 1.25
    # (The scoring's own fit of each frame's map leaves a sliver of a border after encoding.)
    assert encoded["cropping_ratio"] == pytest.approx(1.0, abs=0.01) and encoded["uncovered"] < 0.005
    for q in (zoomed, both):
        assert q["cropping_ratio"] == pytest.approx(0.8, abs=0.01) and q["uncovered"] < 0.005
        assert q["distortion"] == pytest.approx(1.0, abs=0.02)
    table = (tmp_path / "stabilization.md").read_text().splitlines()
    assert table[0] == "| method | SS | SSd | shake px | shake ° | CR | distortion | uncovered | ITF | ms a frame |"
    assert [line.split(" | ")[0].lstrip("| ") for line in table[2 : 2 + len(methods)]] == methods
    # egocomp steadies a gait: its consecutive frames agree better than the raw video's.
    raw_itf = doc["rows"][0]["quality"]["itf"]
    assert max(r["quality"]["itf"] for r in doc["rows"] if r["kind"] == "egocomp") > raw_itf
    # VidGear drops its window's frames, so every row is also scored on the frames all outputs show.
    first = max(r["first"] for r in doc["rows"])
    end = min(r["first"] + min(r["frames_out"], stabilization.QUICK_SCORED) for r in doc["rows"])
    assert first == 1 and end - first < stabilization.QUICK_SCORED
    assert {r["shared"]["frames"] for r in doc["rows"]} == {end - first}
    vidgear = next(r for r in doc["rows"] if r["method"] == "VidGear")
    assert vidgear["frames_out"] == QUICK - VIDGEAR_DROPS
    shared_table = table[table.index("On the input frames every output shows:") + 2 :]
    assert [line.split(" | ")[0].lstrip("| ") for line in shared_table[2 : 2 + len(methods)]] == methods
    # On those frames the shake is also averaged over windows of the quick run's duration.
    frames = round(stabilization.QUICK_WINDOW_SECONDS * doc["fps"]) + 1
    assert {r["windows"]["frames"] for r in doc["rows"]} == {frames}
    assert all(r["windows"]["shake_px"] >= 0 and r["windows"]["shake_deg"] >= 0 for r in doc["rows"])
    windows_table = table[table.index(f"The shake over every window of {frames} of those frames, the mean:") + 2 :]
    assert [line.split(" | ")[0].lstrip("| ") for line in windows_table[2 : 2 + len(methods)]] == methods
    # The rows encoded again: as many shakes as encodings, and they move, though no one could see why.
    encoded = {r["method"]: r["encodings"] for r in doc["rows"] if r["encodings"] is not None}
    assert list(encoded) == list(stabilization.ENCODED_ROWS)
    for shakes in encoded.values():
        assert len(shakes["shake_px"]) == len(shakes["shake_deg"]) == stabilization.QUICK_ENCODINGS
        assert all(v >= 0 for v in shakes["shake_px"] + shakes["shake_deg"])
    assert any(len(set(shakes["shake_px"])) > 1 for shakes in encoded.values())
    assert set(doc["versions"]) == {"OpenCV", "VidGear", "vidstab", "FFmpeg"} and all(doc["versions"].values())


def _row(first: int, frames_out: int, frames_in: int = 100) -> stabilization.Row:
    return stabilization.Row("m", "peer", "", frames_in, frames_out, first, quality={})


def test_the_shared_span_is_what_every_scored_output_shows():
    whole = _row(0, 100)
    assert stabilization.shared_span([whole, whole]) is None
    assert stabilization.shared_span([whole, _row(1, 75)]) == (1, 76)
    assert stabilization.shared_span([whole, _row(1, 75)], scored_frames=20) == (1, 20)
    assert stabilization.shared_span([whole, _row(0, 20)], scored_frames=20) is None
    assert stabilization.shared_span([whole, _row(90, 10)]) is None  # too short to score
    unscored = stabilization.Row("failed", "peer", "", 100, 10, 5)
    assert stabilization.shared_span([whole, unscored]) is None


@pytest.mark.slow
def test_a_peer_that_fails_is_a_row_with_its_error(gait, tmp_path, monkeypatch):
    def broken(input, output):
        raise peers.PeerError("broken: not installed")

    monkeypatch.setattr(stabilization, "EGOCOMP_RUNS", {})
    monkeypatch.setattr(peers, "PEERS", {"broken": peers.Peer("broken", "", ".mp4", broken)})
    rows, _ = stabilization.run(gait, tmp_path, max_frames=20)
    assert [(r.method, r.error) for r in rows] == [
        (stabilization.RAW, None),
        *((name, None) for name in stabilization.MEASUREMENTS),
        ("broken", "broken: not installed"),
    ]
    assert "- broken: broken: not installed" in stabilization.markdown(rows)


@pytest.mark.slow
def test_truth_rows_stabilise_the_clip_with_its_own_poses(data_dir, tmp_path, monkeypatch):
    """A truth row renders the raw video through a mode fed the ground truth's in-plane motions: the
    lock mode then holds the clip nearly still, which inverted or misplaced motions could not."""
    from egocomp.trajectory import L1Path, Lock

    for runs in ("EGOCOMP_RUNS", "ROTATION_RUNS"):
        monkeypatch.setattr(stabilization, runs, {})
    monkeypatch.setattr(peers, "PEERS", {})
    monkeypatch.setattr(stabilization, "TRUTH_RUNS", {"lock": Lock(), "path": L1Path()})
    clip = data_dir / "tum_fr1_rpy"
    rows, about = stabilization.run(clip, tmp_path, max_frames=20, intrinsics="tum-fr1")
    assert [(r.method, r.kind) for r in rows[-2:]] == [("lock", "truth"), ("path", "truth")]
    assert all(r.error is None and r.ms == [] and r.frames_out == 20 for r in rows)
    q = {r.method: r.quality for r in rows}
    assert q["lock"]["itf"] > q[stabilization.RAW]["itf"] + 3.0, q
    assert q["path"]["uncovered"] < 0.005 and q["path"]["cropping_ratio"] == pytest.approx(0.8, abs=0.01)
    # Without intrinsics, or on a recording without poses, there are none.
    assert not any(r.kind == "truth" for r in stabilization.run(clip, tmp_path / "none", max_frames=20)[0])
