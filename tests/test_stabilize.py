"""egocomp stabilize end to end on the tiny recordings of tests/recordings (every format egocomp
reads), and its parts: the readers' pairing and errors, the writers, the borders, ITF and the exit
codes."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import cv2
import egocomp
import numpy as np
import pytest
from egocomp import cli, io, pipeline
from egocomp import trajectory as paths
from egocomp.io.files import VideoFrames
from egocomp.io.vidstab import read_transforms

HERE = Path(__file__).resolve().parent / "recordings"
TRUTH = [
    egocomp.Motion(float(r["rotation_deg"]), float(r["tx"]), float(r["ty"]))
    for r in csv.DictReader((HERE / "truth.csv").read_text().splitlines())
]
FRAMES = len(TRUTH)
# Every format holds the same frames: losslessly, but for the video (H.264).
LOSSLESS = {
    "tum": ([str(HERE / "tum")], "TumRecording"),
    "folder pair": ([str(HERE / "tum" / "depth"), "--images", str(HERE / "tum" / "rgb")], "FolderRecording"),
    "npz": ([str(HERE / "stack.npz")], "StackRecording"),
    "ros1": ([str(HERE / "ros1.bag")], "BagRecording"),
    "ros2 sqlite3": ([str(HERE / "ros2_sqlite3")], "BagRecording"),
    "ros2 mcap": ([str(HERE / "ros2_mcap")], "BagRecording"),
    "realsense": ([str(HERE / "realsense.bag")], "BagRecording"),
}
VIDEO = [str(HERE / "tum" / "depth"), "--images", str(HERE / "rgb.mp4")]


def run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = cli.main(["stabilize", *args])
    out, err = capsys.readouterr()
    return code, out, err


def rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.slow
@pytest.mark.parametrize("name", [*LOSSLESS, "video"])
def test_every_format_gives_a_video_and_a_motion_file_of_every_frame(name, tmp_path, capsys):
    args = VIDEO if name == "video" else LOSSLESS[name][0]
    code, out, _ = run([*args, "-o", str(tmp_path / "out.mp4"), "--motions", str(tmp_path / "m.csv"), "-q"], capsys)
    assert code == 0 and out == ""
    video = VideoFrames(tmp_path / "out.mp4")
    assert len(video) == FRAMES and len(list(video)) == FRAMES
    assert next(iter(video)).image.shape == (96, 128, 3)
    table = rows(tmp_path / "m.csv")
    assert list(table[0]) == list(io.COLUMNS) and [int(r["frame"]) for r in table] == list(range(FRAMES))
    assert all(r["ok"] == "true" and r["failure"] == "" for r in table)
    # The trajectory is the camera's: each frame's true motion from the first, within 0.3 px / 0.3°.
    for r, truth in zip(table, TRUTH):
        assert abs(float(r["x"]) - truth.tx) < 0.3 and abs(float(r["y"]) - truth.ty) < 0.3
        assert abs(float(r["a"]) - truth.rotation_deg) < 0.3


@pytest.mark.slow
def test_lossless_formats_give_the_same_motions_to_the_bit(tmp_path, capsys):
    columns = ("dx", "dy", "da", "confidence", "x", "y", "a", "smooth_x", "smooth_y", "smooth_a")
    seen = {}
    for name, (args, _) in LOSSLESS.items():
        path = tmp_path / f"{name}.csv"
        assert run([*args, "--motions", str(path), "-q"], capsys)[0] == 0
        seen[name] = [[r[c] for c in columns] for r in rows(path)]
    first = seen.pop("tum")
    assert all(motions == first for motions in seen.values())


def test_the_formats_are_told_apart_and_open_as_their_readers():
    for name, (args, kind) in LOSSLESS.items():
        images = args[2] if len(args) > 1 else None
        assert type(io.open_recording(args[0], images=images)).__name__ == kind, name


@pytest.mark.slow
def test_the_summary_counts_frames_failures_time_and_itf(tmp_path, capsys):
    code, out, _ = run([str(HERE / "tum"), "-o", str(tmp_path / "o.mp4")], capsys)
    assert code == 0
    lines = out.splitlines()
    assert lines[0].endswith(f"{FRAMES} frames in, {FRAMES} out, {pipeline.DEFAULT_MODE!r}")
    assert lines[1] == "not estimated: none"
    assert "ms a frame (read" in lines[2] and "score" in lines[2]
    before, after = (float(v) for v in lines[3].split()[1:5:3])
    assert after > before + 2  # the shake is gone; the pan (2 px a frame) stays
    zoom = float(lines[4].split()[2])
    assert lines[4] == f"cropped: zoom {zoom:.3f} (cropping ratio {1 / zoom:.2f})" and 1.0 < zoom < 2.0
    assert len(lines) == 5  # no steadiness line: 8 frames are too few to score
    code, out, _ = run([str(HERE / "tum"), "-o", str(tmp_path / "o.mp4"), "--mode", "lock"], capsys)
    locked = float(out.splitlines()[3].split()[4])
    assert code == 0 and locked > before + 20  # the pan is gone too


def test_json_lines_and_vidstab_transforms_hold_what_the_csv_holds(tmp_path, capsys):
    m, j, t = tmp_path / "m.csv", tmp_path / "m.jsonl", tmp_path / "t.trf"
    args = [str(HERE / "tum"), "--motions", str(m), "--jsonl", str(j), "--transforms", str(t), "-q"]
    assert run(args, capsys)[0] == 0
    table = rows(m)
    lines = [json.loads(line) for line in j.read_text().splitlines()]
    assert [list(d) for d in lines] == [list(io.COLUMNS)] * FRAMES
    assert all(d["frame"] == int(r["frame"]) and d["ok"] is True for d, r in zip(lines, table))
    assert all(abs(d["dx"] - float(r["dx"])) < 1e-5 for d, r in zip(lines, table))
    fields = read_transforms(t)
    assert len(fields) == FRAMES and fields[0] == [] and all(len(f) > 0 for f in fields[1:])
    # vid.stab's vectors point from the current frame back to the previous: a pan right is -x.
    assert np.mean([lm.vx for lm in fields[2]]) == pytest.approx(-float(table[2]["dx"]), abs=0.6)


def test_a_folder_of_frames_is_an_output_too(tmp_path, capsys):
    assert run([str(HERE / "stack.npz"), "-o", str(tmp_path / "frames") + "/", "-q"], capsys)[0] == 0
    written = sorted((tmp_path / "frames").iterdir())
    assert [p.name for p in written] == [f"{k:06d}.png" for k in range(FRAMES)]
    assert not list(tmp_path.glob("*.partial*"))


def test_a_corrupt_and_a_missing_frame_are_named_rows_not_estimated(tmp_path, capsys):
    tum = tmp_path / "tum"
    shutil.copytree(HERE / "tum", tum)
    depths = sorted((tum / "depth").iterdir())
    depths[2].write_bytes(b"not a png at all")
    images = sorted((tum / "rgb").iterdir())
    images[5].unlink()
    m = tmp_path / "m.csv"
    code, out, err = run([str(tum), "-o", str(tmp_path / "o.mp4"), "--motions", str(m), "--mode", "lock"], capsys)
    assert code == 1
    assert f"not read: rgb/{images[2].name}: {depths[2]} cannot be decoded as an image" in err
    assert f"not read: rgb/{images[5].name}: {images[5]} is missing" in err
    assert "not estimated: 2 (2 unreadable frame)" in out
    table = rows(m)
    assert len(table) == FRAMES and len(VideoFrames(tmp_path / "o.mp4")) == FRAMES
    assert [r["ok"] for r in table] == ["true"] * 2 + ["false"] + ["true"] * 2 + ["false"] + ["true"] * 2
    assert table[2]["failure"] == table[5]["failure"] == "unreadable_frame"
    # The frames after a bad one are estimated against the last good one: the track goes on.
    assert abs(float(table[7]["x"]) - TRUTH[7].tx) < 0.3


def test_frames_not_read_are_named_up_to_five_and_counted_after(tmp_path, capsys):
    tum = tmp_path / "tum"
    shutil.copytree(HERE / "tum", tum)
    listed = (tum / "depth.txt").read_text().splitlines()
    (tum / "depth.txt").write_text("\n".join(listed[:2]) + "\n")  # the header and one depth frame
    code, _, err = run([str(tum), "--motions", str(tmp_path / "m.csv"), "-q"], capsys)
    lines = err.splitlines()
    assert code == 1 and len(lines) == pipeline.NOT_READ_SHOWN + 1, err
    assert all(line.startswith("egocomp stabilize: not read: rgb/") for line in lines[:-1])
    assert (
        lines[-1] == "egocomp stabilize: … and 2 more not read; see --motions (their rows' failure is unreadable_frame)"
    )
    assert [r["failure"] for r in rows(tmp_path / "m.csv")].count("unreadable_frame") == FRAMES - 1


def test_a_bad_frame_keeps_its_image_as_read():
    recording = io.open_recording(HERE / "tum")
    frames = list(recording)
    stab = egocomp.Stabilizer(mode="lock")
    stab.process(frames[0].depth, frames[0].image)
    held = stab.skip(frames[1].image, reason="depth/1.png is missing")
    assert not held.ok and held.motion.failure is egocomp.Failure.UNREADABLE_FRAME
    assert held.motion.reason == "depth/1.png is missing"
    assert np.array_equal(held.image, frames[1].image)
    after = stab.process(frames[2].depth, frames[2].image)
    assert after.ok and after.index == 2


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["/nonexistent/recording", "--motions", "x.csv"], "/nonexistent/recording is missing"),
        ([str(HERE / "truth.csv"), "--motions", "x.csv"], "a .csv file"),
        ([str(HERE / "tum")], "nothing to write"),
        ([str(HERE / "tum"), "--images", str(HERE / "tum" / "rgb"), "--motions", "x.csv"], "not a tum recording"),
        ([str(HERE / "ros1.bag"), "--depth-topic", "/nope", "--motions", "x.csv"], "/nope"),
        ([str(HERE / "tum"), "--motions", "x.txt"], "a motion file is .csv or .jsonl"),
        ([str(HERE / "tum"), "--motions", "x.csv", "--crop-n-zoom"], "border_size > 0"),
        ([str(HERE / "tum"), "--motions", "x.csv", "--depth-scale", "-3"], "depth_scale must be finite and > 0"),
        ([str(HERE / "tum"), "--motions", "x.csv", "--crop", "0.3"], "crop must be in [0.5, 1.0], got 0.3"),
        ([str(HERE / "tum"), "--motions", "x.csv", "--mode", "lock", "--crop", "0.8"], "--crop applies to"),
        ([str(HERE / "tum"), "--motions", "x.csv", "--causal"], "--causal applies to --mode smooth"),
        ([str(HERE / "tum"), "-o", "out.avi"], "'.avi' is not one of the videos written (.mp4, .mkv, .mov"),
        ([str(HERE / "tum"), "-o", "frames"], "it does not end in / as a folder of PNG frames does (frames/)"),
        (
            [
                str(HERE / "tum"),
                "--motions",
                "x.csv",
                "--depth-intrinsics",
                "0,500,64,48",
                "--image-intrinsics",
                "1,1,1,1",
            ],
            "Intrinsics.fx must be finite and > 0, got 0.0",
        ),
        (
            [
                str(HERE / "tum"),
                "--motions",
                "x.csv",
                "--depth-intrinsics",
                "1,1,1,1",
                "--image-intrinsics",
                "5,nan,1,1",
            ],
            "Intrinsics.fy must be finite and > 0, got nan",
        ),
    ],
)
def test_bad_arguments_and_unreadable_inputs_exit_2_naming_them(args, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(args, capsys)
    assert code == 2 and err.startswith("egocomp stabilize: ") and message in err and "Traceback" not in err, err
    assert not list(tmp_path.iterdir())  # nothing half-written


def test_bag_topics_are_listed(capsys):
    code, out, _ = run([str(HERE / "ros1.bag"), "--list-topics"], capsys)
    assert code == 0
    assert "/camera/depth/image_raw (sensor_msgs/msg/Image, 8 messages)" in out.splitlines()


@pytest.mark.slow
def test_border_options_shape_the_output(tmp_path):
    recording = io.open_recording(HERE / "tum")
    shapes = {}
    for name, options in {
        "padded": {"border_size": 6},
        "cropped": {"border_size": 6, "crop_n_zoom": True},
        "crop": {"border_type": "crop"},
        "replicate": {"border_type": "replicate"},
    }.items():
        out = tmp_path / name
        summary = pipeline.stabilize(recording, f"{out}/", mode=paths.Lock(), **options)
        frames = [cv2.imread(str(p)) for p in sorted(out.iterdir())]
        shapes[name] = frames[0].shape[:2]
        if name in ("crop", "replicate"):
            # Nothing of the border shows: no black corner where the lock uncovered the frame.
            assert min(int(f[:2, :2].max()) for f in frames) > 0, name
        if name == "crop":
            assert 1.0 < summary.zoom < 1.3
    assert shapes == {"padded": (108, 140), "cropped": (96, 128), "crop": (96, 128), "replicate": (96, 128)}


def test_a_depth_only_recording_gives_its_nearness_video(tmp_path):
    stack = tmp_path / "depth.npy"
    np.save(stack, np.stack([d for _, d, _ in io.open_recording(HERE / "stack.npz")]))
    summary = pipeline.stabilize(io.open_recording(stack), tmp_path / "o.mp4", mode=paths.Lock())
    assert summary.frames_out == FRAMES and summary.exit_code == 0
    first = next(iter(VideoFrames(tmp_path / "o.mp4"))).image
    depth = next(iter(io.open_recording(stack))).depth
    # Brighter is nearer: the nearest tenth of the valid pixels is brighter than the farthest.
    gray = cv2.cvtColor(first, cv2.COLOR_BGR2GRAY).astype(float)
    valid = depth > 0
    near, far = np.percentile(depth[valid], (10, 90))
    assert gray[valid & (depth < near)].mean() > gray[valid & (depth > far)].mean() + 50


def test_folders_pair_by_frame_number_and_name_a_missing_one(tmp_path):
    (tmp_path / "d").mkdir()
    (tmp_path / "i").mkdir()
    frames = list(io.open_recording(HERE / "stack.npz"))
    for k in (0, 1, 3):
        cv2.imwrite(str(tmp_path / "d" / f"depth_{k:04d}.png"), frames[k].depth)
    for k in (0, 1, 2, 3):
        cv2.imwrite(str(tmp_path / "i" / f"frame-{k}.png"), frames[k].image)
    got = list(io.open_recording(tmp_path / "d", images=tmp_path / "i"))
    assert [f.error for f in got] == [None, None, "no depth frame for frame 2", None]
    assert np.array_equal(got[3].depth, frames[3].depth) and np.array_equal(got[2].image, frames[2].image)


def test_tum_pairs_each_image_with_the_nearest_depth_within_20_ms():
    recording = io.open_recording(HERE / "tum")
    frames = list(recording)
    assert [f.name for f in frames] == [f"rgb/{p.name}" for p in sorted((HERE / "tum" / "rgb").iterdir())]
    stamps = [float(line.split()[0]) for line in (HERE / "tum" / "rgb.txt").read_text().splitlines()[1:]]
    assert [f.timestamp for f in frames] == stamps
    assert recording.depth_scale == 5000.0 and recording.has_images


def test_a_stack_must_hold_depth_frames(tmp_path):
    np.savez(tmp_path / "s.npz", image=np.zeros((2, 8, 8), np.uint8))
    with pytest.raises(ValueError, match=r"s.npz has no 'depth' array \(it has image\)"):
        io.open_recording(tmp_path / "s.npz")
    np.save(tmp_path / "flat.npy", np.zeros((8, 8), np.uint16))
    with pytest.raises(ValueError, match=r"depth must have shape \(N, H, W\), got \(8, 8\)"):
        io.open_recording(tmp_path / "flat.npy")


def test_itf_is_the_mean_psnr_of_neighbours_over_their_common_area():
    a = np.full((4, 4), 100, np.uint8)
    b = a.copy()
    b[0, 0] = 110  # one pixel off by 10: MSE 100/16
    c = b.copy()
    assert egocomp.itf([a, b]) == pytest.approx(10 * np.log10(255**2 / (100 / 16)))
    valid = [np.ones((4, 4), bool)] * 3
    hidden = valid[1].copy()
    hidden[0, 0] = False
    assert egocomp.itf([a, b, c], valid=[valid[0], hidden, valid[2]]) == pytest.approx(10 * np.log10(255**2 / 1e-12))
    with pytest.raises(ValueError, match="at least two frames"):
        egocomp.itf([a])


def test_writers_leave_no_file_under_the_final_name_when_a_run_fails(tmp_path):
    target = tmp_path / "v.mp4"
    with pytest.raises(RuntimeError), io.VideoWriter(target) as video:
        video.write(np.zeros((8, 8, 3), np.uint8))
        raise RuntimeError("stop")
    assert not list(tmp_path.iterdir())


def test_an_odd_sized_video_is_padded_to_even(tmp_path):
    with io.VideoWriter(tmp_path / "v.mp4") as video:
        for k in range(3):
            video.write(np.full((9, 11), 40 * k, np.uint8))
    frames = [f.image for f in VideoFrames(tmp_path / "v.mp4")]
    assert len(frames) == 3 and frames[0].shape == (10, 12, 3)
    assert [int(np.median(f)) for f in frames] == pytest.approx([0, 40, 80], abs=2)


def test_the_video_is_x264_veryfast_crf_18_on_frame_threads(tmp_path):
    with io.VideoWriter(tmp_path / "v.mp4") as video:
        for k in range(3):
            video.write(np.full((480, 640, 3), 40 * k, np.uint8))
    # x264 writes its settings into the stream (an SEI message), as ffmpeg -i shows them.
    settings = (tmp_path / "v.mp4").read_bytes().split(b"x264 - core", 1)[1].split(b"\0", 1)[0].decode()
    assert "crf=18.0" in settings and "subme=2" in settings and "rc_lookahead=10" in settings, settings
    assert "sliced_threads=0" in settings, settings


class Counted(io.Recording):
    """A recording that counts how often it is read."""

    def __init__(self, inner: io.Recording) -> None:
        self.inner, self.reads = inner, 0
        self.path, self.has_images, self.depth_kind = inner.path, inner.has_images, inner.depth_kind

    def __len__(self) -> int:
        return len(self.inner)

    def __iter__(self):
        self.reads += 1
        return iter(self.inner)

    def stamps(self):
        return self.inner.stamps()


@pytest.mark.parametrize(("causal", "border", "reads"), [(False, "black", 1), (True, "black", 1), (False, "crop", 2)])
def test_the_streamed_smoothing_is_the_whole_trajectorys(causal, border, reads, tmp_path):
    recording = Counted(io.open_recording(HERE / "tum"))
    mode = paths.Causal(3) if causal else paths.Centred(3)
    summary = pipeline.stabilize(recording, tmp_path / "o.mp4", mode=mode, border_type=border)
    assert recording.reads == reads
    path = np.array([[r["x"], r["y"], r["a"]] for r in summary.rows])
    smooth = paths.smooth_causal if causal else paths.smooth_centred
    streamed = np.array([[r["smooth_x"], r["smooth_y"], r["smooth_a"]] for r in summary.rows])
    np.testing.assert_allclose(streamed, smooth(path, 3), atol=1e-12)
    assert len(VideoFrames(tmp_path / "o.mp4")) == FRAMES


@pytest.mark.slow
@pytest.mark.parametrize("name", list(LOSSLESS))
def test_stamps_are_the_frames_timestamps(name):
    args = LOSSLESS[name][0]
    recording = io.open_recording(args[0], images=args[2] if len(args) > 1 else None)
    assert list(recording.stamps()) == [f.timestamp for f in recording]


@pytest.mark.slow
def test_a_run_not_scored_writes_the_same_and_a_quiet_one_scores_only_for_its_summary(tmp_path, capsys, monkeypatch):
    scored = pipeline.stabilize(io.open_recording(HERE / "tum"), tmp_path / "a.mp4", motions=tmp_path / "a.csv")
    plain = pipeline.stabilize(
        io.open_recording(HERE / "tum"), tmp_path / "b.mp4", motions=tmp_path / "b.csv", score=False
    )
    assert scored.itf_after is not None and scored.stage_ms["score"] > 0
    assert (plain.itf_before, plain.itf_after, plain.quality, plain.stage_ms["score"]) == (None, None, None, 0.0)
    assert (tmp_path / "a.csv").read_text() == (tmp_path / "b.csv").read_text()
    a, b = ([f.image for f in VideoFrames(tmp_path / f"{n}.mp4")] for n in "ab")
    assert len(a) == len(b) == FRAMES and all(np.array_equal(x, y) for x, y in zip(a, b))
    asked = []
    real = pipeline.stabilize
    monkeypatch.setattr(pipeline, "stabilize", lambda *a, **k: asked.append(k["score"]) or real(*a, **k))
    out = str(tmp_path / "c.mp4")
    assert run([str(HERE / "tum"), "-o", out, "-q"], capsys) == (0, "", "")
    assert run([str(HERE / "tum"), "-o", out, "-q", "--summary", str(tmp_path / "s.json")], capsys)[0] == 0
    assert run([str(HERE / "tum"), "-o", out], capsys)[0] == 0
    assert asked == [False, True, True]
    assert json.loads((tmp_path / "s.json").read_text())["itf_after"] is not None


@pytest.mark.slow
def test_the_default_path_leaves_no_border_and_the_summary_scores_the_output(tmp_path):
    """40 frames of the sample scene filmed by a walking, panning head: the default L1 path shows no
    border, and the summary's metrics (tracked in the output) rank it far steadier than the input."""
    from egocomp import quality
    from egocomp.data import load_sample

    disparity, image = load_sample()
    k = np.arange(40, dtype=float)
    shake = [
        egocomp.Motion(
            1.5 * np.sin(k_ / 2.3), 1.5 * k_ + 6 * np.sin(k_ / 1.7), 4 * np.sin(k_ / 1.3), shape=image.shape[:2]
        )
        for k_ in k
    ]
    depth = np.stack([egocomp.compensate(disparity, m.inverse(), interpolation="nearest") for m in shake])
    images = np.stack([egocomp.compensate(image, m.inverse()) for m in shake])
    np.savez(tmp_path / "walk.npz", depth=depth, image=images)
    summary = pipeline.stabilize(io.open_recording(tmp_path / "walk.npz"), tmp_path / "o.mp4")
    q = summary.quality
    assert q is not None and q.frames == 40 and q.uncovered == 0.0
    assert q.cropping_ratio == pytest.approx(1 / summary.zoom) and 0.5 <= q.cropping_ratio < 1.0
    raw = quality.score(list(images), tracker="klt")
    assert q.shake_px < 0.3 * raw.shake_px and q.shake_deg < 0.3 * raw.shake_deg
    shown = json.loads(summary.to_json())["quality"]
    assert shown["uncovered"] == 0.0 and shown["shake_px"] == pytest.approx(q.shake_px)
    # The video itself has no black border: its corners show the scene.
    corners = [f.image[[2, 2, -3, -3], [2, -3, 2, -3]] for f in VideoFrames(tmp_path / "o.mp4")]
    assert min(int(c.max()) for c in corners) > 20
