"""The folder layouts users record, opened as one recording: a depth/ folder beside an image folder,
7-Scenes' side-by-side files and intrinsics, TUM's timestamped names without their lists; and the
warning for 8-bit depth that reads as range."""

from __future__ import annotations

import csv
import shutil
import warnings
from pathlib import Path

import cv2
import egocomp
import numpy as np
import pytest
from egocomp import batch, cli, io

HERE = Path(__file__).resolve().parent / "recordings"
MOTIONS = ("dx", "dy", "da", "confidence", "x", "y", "a")
K = "525.0 0 319.5\n0 520.0 239.5\n0 0 1\n"


def motions(path: Path) -> list[list[str]]:
    with open(path, newline="") as f:
        return [[r[c] for c in MOTIONS] for r in csv.DictReader(f)]


def stabilized(args: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str], code: int = 0) -> list[list[str]]:
    out = tmp_path / f"m{len(list(tmp_path.glob('m*.csv')))}.csv"
    assert cli.main(["stabilize", *args, "--motions", str(out), "-q"]) == code, capsys.readouterr().err
    return motions(out)


def recording_folder(root: Path, images: str) -> Path:
    """The TUM fixture's depth/ and rgb/ as a recording folder without its lists, the images under
    ``images``."""
    shutil.copytree(HERE / "tum" / "depth", root / "depth")
    shutil.copytree(HERE / "tum" / "rgb", root / images)
    return root


def seven_scenes(root: Path, *, intrinsics: str | None = K) -> Path:
    """The TUM fixture's frames in the 7-Scenes layout: frame-XXXXXX.{color,depth}.png."""
    root.mkdir(parents=True)
    for k, frame in enumerate(io.open_recording(HERE / "tum")):
        cv2.imwrite(str(root / f"frame-{k:06d}.depth.png"), frame.depth)
        cv2.imwrite(str(root / f"frame-{k:06d}.color.png"), frame.image)
    if intrinsics is not None:
        (root / "camera-intrinsics.txt").write_text(intrinsics)
    return root


@pytest.mark.parametrize("images", ["rgb", "image", "Color", "COLOUR"])
def test_a_depth_folder_beside_an_image_folder_is_one_recording(images, tmp_path, capsys):
    root = recording_folder(tmp_path / "rec", images)
    recording = io.open_recording(root)
    assert isinstance(recording, io.FolderRecording) and recording.has_images and len(recording) == 8
    # The same instants and motions as the TUM layout's lists give.
    assert stabilized([str(root)], tmp_path, capsys) == stabilized([str(HERE / "tum")], tmp_path, capsys)


def test_two_image_folders_are_named_and_a_folder_without_depth_says_what_it_looked_for(tmp_path):
    root = recording_folder(tmp_path / "rec", "rgb")
    shutil.copytree(root / "rgb", root / "image")
    with pytest.raises(ValueError, match=r"holds image, rgb: pass the depth folder and --images"):
        io.open_recording(root)
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match=r"empty holds no depth frames.*a depth/ folder beside rgb/"):
        io.open_recording(tmp_path / "empty")


def test_a_batch_of_recording_folders_stabilises_each(tmp_path):
    recording_folder(tmp_path / "recs" / "walk", "image")
    seven_scenes(tmp_path / "recs" / "office")
    with batch.local_cluster(1) as cluster:
        from distributed import Client

        with Client(cluster) as client:
            rows = batch.run(str(tmp_path / "recs" / "*"), tmp_path / "out", client)
    assert [(r["name"], r["status"], r["frames"]) for r in rows] == [("office", "done", 8), ("walk", "done", 8)]


def test_timestamped_names_pair_by_time_as_tum_does(tmp_path, capsys):
    root = recording_folder(tmp_path / "rec", "rgb")
    # One image more than depth frames, far from any: the TUM clip's 722 depth frames and 723 images.
    last = sorted((root / "rgb").iterdir())[-1]
    shutil.copy(last, root / "rgb" / f"{float(last.stem) + 1.0:.6f}.png")
    recording = io.open_recording(root / "depth", images=root / "rgb")
    frames = list(recording)
    assert len(frames) == 9 and [f.error for f in frames[:8]] == [None] * 8
    assert frames[8].error is not None and frames[8].depth is None
    tum = list(io.open_recording(HERE / "tum"))
    assert [f.timestamp for f in frames[:8]] == [f.timestamp for f in tum]
    assert all(np.array_equal(a.depth, b.depth) for a, b in zip(frames, tum))
    assert list(recording.stamps()) == [f.timestamp for f in frames]
    table = stabilized([str(root / "depth"), "--images", str(root / "rgb")], tmp_path, capsys, code=1)
    assert f"not read: {frames[8].name}: no depth frame" in capsys.readouterr().err
    assert table[:8] == stabilized([str(HERE / "tum")], tmp_path, capsys)


def test_files_that_cannot_be_paired_name_the_rules_and_the_fix(tmp_path):
    (tmp_path / "d").mkdir()
    (tmp_path / "i").mkdir()
    frame = next(iter(io.open_recording(HERE / "tum")))
    for name in ("near", "far"):
        cv2.imwrite(str(tmp_path / "d" / f"{name}.png"), frame.depth)
    for name in ("left", "middle", "right"):
        cv2.imwrite(str(tmp_path / "i" / f"{name}.png"), frame.image)
    with pytest.raises(
        ValueError, match=r"cannot pair 2 depth frames with 3 images: no depth frame is within 20 ms"
    ) as e:
        io.open_recording(tmp_path / "d", images=tmp_path / "i")
    assert "Pass the recording folder itself" in str(e.value) and "frame numbers" in str(e.value)


def test_the_readme_stabilise_line_works_on_the_shared_clip(data_dir, tmp_path, monkeypatch, capsys):
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    line = next(s for s in readme.splitlines() if s.startswith("egocomp stabilize "))
    argv = line.split("#")[0].split()
    clip = data_dir / "tum_fr1_rpy"
    for name in ("depth", "rgb"):
        (tmp_path / name).symlink_to(clip / name)
    monkeypatch.chdir(tmp_path)
    assert cli.main(argv[1:] + ["-q"]) == 0, capsys.readouterr().err
    ran = motions(tmp_path / "motions.csv")
    assert len(ran) == len(io.open_recording(clip)) == 120
    assert (tmp_path / "out.mp4").stat().st_size > 0
    # The files pair by the timestamps in their names, as the clip's own lists pair them.
    by_name = list(io.open_recording(tmp_path / "depth", images=tmp_path / "rgb").stamps())
    assert by_name == list(io.open_recording(clip).stamps())


def test_the_frame_rate_is_the_median_step_of_the_first_timestamps(data_dir, tmp_path):
    clip = io.open_recording(data_dir / "tum_fr1_rpy")
    stamps = [t for t in clip.stamps() if t is not None][: io.recording.RATE_FRAMES]
    assert clip.frame_rate() == pytest.approx(1 / np.median(np.diff(stamps)))
    assert 25 < clip.frame_rate() < 35  # a Kinect at its 30 Hz, as its clock stamps it
    depth = np.full((3, 16, 16), 1000, np.uint16)
    np.savez(tmp_path / "still.npz", depth=depth, timestamp=np.array([5.0, 5.0, 5.0]))
    np.savez(tmp_path / "plain.npz", depth=depth)
    for name in ("still.npz", "plain.npz"):  # no two increasing timestamps: the default
        assert io.open_recording(tmp_path / name).frame_rate() == 30.0
        assert io.open_recording(tmp_path / name).frame_rate(default=12.5) == 12.5


def test_seven_scenes_reads_its_pairs_and_intrinsics(tmp_path, capsys):
    root = seven_scenes(tmp_path / "seq-01")
    recording = io.open_recording(root)
    assert len(recording) == 8 and recording.has_images
    assert recording.intrinsics == egocomp.Intrinsics(525.0, 520.0, 319.5, 239.5)
    assert stabilized([str(root)], tmp_path, capsys) == stabilized([str(HERE / "tum")], tmp_path, capsys)
    # 3DMatch keeps the file beside the sequences.
    shutil.move(str(root / "camera-intrinsics.txt"), tmp_path / "camera-intrinsics.txt")
    assert io.open_recording(root).intrinsics == egocomp.Intrinsics(525.0, 520.0, 319.5, 239.5)
    (tmp_path / "camera-intrinsics.txt").write_text("525 0 319.5\n0 520 239.5\n")
    with pytest.raises(ValueError, match=r"camera-intrinsics.txt holds a 2x3 table, not a 3x3 camera matrix"):
        io.open_recording(root)
    (tmp_path / "camera-intrinsics.txt").unlink()
    assert io.open_recording(root).intrinsics is None


def test_a_contact_sheet_of_a_seven_scenes_folder_counts_its_images(tmp_path, capsys):
    root = seven_scenes(tmp_path / "seq-01")
    out = tmp_path / "frames"
    assert cli.main(["stabilize", str(root), "-o", f"{out}/", "-q"]) == 0
    assert cli.main(["plot", "--sheet", str(root), str(out), "-o", str(tmp_path / "plots")]) == 0, capsys.readouterr()
    assert (tmp_path / "plots" / "sheet.png").is_file()
    assert len(io.image_files(root)) == 8


def uint8_range(depth: np.ndarray) -> np.ndarray:
    """Range frames as 8-bit range (larger = farther) over their valid span."""
    valid = depth > 0
    out = np.zeros(depth.shape, np.uint8)
    out[valid] = np.clip(np.round(depth[valid] / depth[valid].max() * 255), 1, 255)
    return out


def test_eight_bit_range_is_told_from_disparity_by_where_the_ground_is(data_dir):
    for scene in ("art", "reindeer", "teddy", "map"):
        disparity = cv2.imread(str(data_dir / "middlebury" / scene / "disparity.png"), cv2.IMREAD_UNCHANGED)
        assert not io.looks_like_range(disparity), scene
    for frame in list(io.open_recording(data_dir / "tum_fr1_rpy"))[::30]:
        assert io.looks_like_range(uint8_range(frame.depth))
    assert not io.looks_like_range(np.zeros((48, 64), np.uint8))  # no valid pixel
    assert not io.looks_like_range(np.tile(np.arange(48, dtype=np.uint16)[::-1, None], (1, 64)))


def test_eight_bit_range_warns_once_naming_depth_kind(data_dir, tmp_path):
    (tmp_path / "d").mkdir()
    for k, frame in enumerate(list(io.open_recording(data_dir / "tum_fr1_rpy"))[:3]):
        cv2.imwrite(str(tmp_path / "d" / f"{k:04d}.png"), uint8_range(frame.depth))
    with pytest.warns(UserWarning, match=r"brighter at the top.*--depth-kind range") as caught:
        recording = io.open_recording(tmp_path / "d")
    assert len(caught) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        list(recording)  # reading it warns no more
        assert io.open_recording(tmp_path / "d", depth_kind="range").depth_kind == "range"
        assert io.open_recording(tmp_path / "d", depth_kind="disparity").depth_kind == "disparity"
