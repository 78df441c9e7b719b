"""egocomp batch on a LocalCluster of two worker processes: the same outputs as egocomp stabilize
one recording at a time, a re-run that does nothing, a failed recording that stops no other, and a
worker killed mid-task that loses and corrupts nothing."""

from __future__ import annotations

import csv
import os
import pickle
import signal
import threading
import time
from pathlib import Path

import egocomp
import numpy as np
import pyarrow.parquet as pq
import pytest
from distributed import Client
from egocomp import batch, cli, io, trajectory

HERE = Path(__file__).resolve().parent / "recordings"
RECORDINGS = [HERE / "tum", HERE / "stack.npz", HERE / "ros1.bag", HERE / "ros2_mcap", HERE / "realsense.bag"]


@pytest.fixture(scope="module")
def client():
    with batch.local_cluster(2) as cluster, Client(cluster) as c:
        yield c


@pytest.mark.slow
def test_a_batch_writes_what_stabilize_writes_one_by_one(client, tmp_path, capsys):
    rows = batch.run(RECORDINGS, tmp_path / "out", client, mode=trajectory.Lock())
    assert [r["status"] for r in rows] == ["done"] * len(RECORDINGS)
    assert len({r["worker"] for r in rows}) == 2  # both workers took recordings
    for recording, row in zip(RECORDINGS, rows):
        alone = tmp_path / f"{row['name']}.csv"
        assert cli.main(["stabilize", str(recording), "--motions", str(alone), "--mode", "lock", "-q"]) == 0
        assert (tmp_path / "out" / row["name"] / "motions.csv").read_bytes() == alone.read_bytes()
    table = pq.read_table(tmp_path / "out" / "summary.parquet").to_pylist()
    assert [r["name"] for r in table] == ["tum", "stack", "ros1", "ros2_mcap", "realsense"]
    assert all(t["frames"] == 8 and t["not_estimated"] == 0 and t["itf_after"] > t["itf_before"] for t in table)
    assert (tmp_path / "out" / "summary.csv").read_text().splitlines()[0] == ",".join(batch.COLUMNS)


@pytest.mark.slow
def test_a_rerun_skips_what_is_up_to_date_and_force_redoes_it(client, tmp_path):
    out = tmp_path / "out"
    first = batch.run(RECORDINGS[:2], out, client)
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("motions.csv")}
    again = batch.run(RECORDINGS[:2], out, client)
    assert [r["status"] for r in again] == ["skipped", "skipped"]
    assert {p: p.stat().st_mtime_ns for p in out.rglob("motions.csv")} == stamps
    assert [r["itf_after"] for r in again] == [r["itf_after"] for r in first]
    # Another configuration is not up to date.
    other = batch.run(RECORDINGS[:2], out, client, mode=trajectory.Lock())
    assert [r["status"] for r in other] == ["done", "done"]
    forced = batch.run(RECORDINGS[:2], out, client, mode=trajectory.Lock(), force=True)
    assert [r["status"] for r in forced] == ["done", "done"]


@pytest.mark.slow
def test_a_changed_input_is_done_again(client, tmp_path):
    stack = tmp_path / "s.npz"
    stack.write_bytes((HERE / "stack.npz").read_bytes())
    assert batch.run([stack], tmp_path / "out", client)[0]["status"] == "done"
    os.utime(stack, ns=(time.time_ns(), time.time_ns() + 10**9))
    assert batch.run([stack], tmp_path / "out", client)[0]["status"] == "done"


@pytest.mark.slow
def test_a_failed_recording_is_a_row_and_the_others_complete(client, tmp_path):
    corrupt = tmp_path / "corrupt.bag"
    corrupt.write_bytes(b"#ROSBAG V2.0\nnot a bag")
    rows = batch.run([HERE / "tum", corrupt, tmp_path / "missing.npz", HERE / "stack.npz"], tmp_path / "out", client)
    assert [r["status"] for r in rows] == ["done", "failed", "failed", "done"]
    assert "corrupt.bag" in rows[1]["message"] and rows[1]["message"].startswith("ValueError")
    assert "missing.npz" in rows[2]["message"]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["stack", "summary.csv", "summary.parquet", "tum"]


@pytest.mark.slow
def test_a_killed_worker_loses_no_recording_and_leaves_no_partial_output(client, tmp_path, data_dir):
    clip = data_dir / "tum_fr1_rpy"  # about two seconds a run: long enough to be killed in
    recordings = [clip, HERE / "tum", HERE / "stack.npz"]
    rows: list[dict] = []
    worker = threading.Thread(
        target=lambda: rows.extend(batch.run(recordings, tmp_path / "out", client, mode=trajectory.Lock()))
    )
    worker.start()
    out = tmp_path / "out"
    deadline = time.monotonic() + 60
    victim = None
    # Into the task: its worker known and its partial output begun (a kill that came after the
    # task had written its output would find it up to date on the rerun, and test nothing).
    while victim is None and time.monotonic() < deadline:
        started = any(out.glob(".tum_fr1_rpy.partial-*"))
        for address, keys in client.processing().items():
            if started and any("stabilize-tum_fr1_rpy" in k for k in keys):
                victim = address
        time.sleep(0.01)
    assert victim is not None, "the clip's task never started"
    pid = client.run(os.getpid, workers=[victim])[victim]
    os.kill(pid, signal.SIGKILL)
    worker.join(timeout=120)
    assert not worker.is_alive()
    assert [r["status"] for r in rows] == ["done"] * 3, rows
    assert sorted(p.name for p in out.iterdir()) == ["stack", "summary.csv", "summary.parquet", "tum", "tum_fr1_rpy"]
    motions = (out / "tum_fr1_rpy" / "motions.csv").read_text().splitlines()
    assert len(motions) == 121  # a header and every frame: whole
    alone = tmp_path / "alone.csv"
    assert cli.main(["stabilize", str(clip), "--motions", str(alone), "--mode", "lock", "-q"]) == 0
    assert (out / "tum_fr1_rpy" / "motions.csv").read_text() == alone.read_text()
    client.wait_for_workers(2, timeout=60)


@pytest.mark.slow
def test_what_a_task_ships_pickles():
    config = egocomp.EstimatorConfig(max_pixels=0)
    assert pickle.loads(pickle.dumps(config)) == config
    estimator = pickle.loads(pickle.dumps(egocomp.Estimator(config)))
    assert estimator.config == config
    for recording in RECORDINGS:
        opened = io.open_recording(recording)
        again = pickle.loads(pickle.dumps(opened))
        assert [f.timestamp for f in again] == [f.timestamp for f in opened]
        first, copy = next(iter(opened)), next(iter(again))
        assert np.array_equal(first.depth, copy.depth) and np.array_equal(first.image, copy.image)


@pytest.mark.slow
def test_a_manifest_names_recordings_and_their_images(tmp_path):
    manifest = tmp_path / "m.csv"
    manifest.write_text(f"recording,images\n{HERE / 'tum' / 'depth'},{HERE / 'tum' / 'rgb'}\n{HERE / 'stack.npz'},\n")
    assert batch.expand(manifest) == [(HERE / "tum" / "depth", HERE / "tum" / "rgb"), (HERE / "stack.npz", None)]
    listing = tmp_path / "m.txt"
    listing.write_text("# the fixtures\n../x.bag\n")
    assert batch.expand(listing) == [(tmp_path / ".." / "x.bag", None)]
    assert batch.expand(str(HERE / "ros2_*")) == [(HERE / "ros2_mcap", None), (HERE / "ros2_sqlite3", None)]
    with pytest.raises(FileNotFoundError, match="matches no recording"):
        batch.expand(str(tmp_path / "*.bag"))
    with pytest.raises(ValueError, match="has no 'recording' column"):
        (tmp_path / "bad.csv").write_text("path\nx\n")
        batch.expand(tmp_path / "bad.csv")


@pytest.mark.slow
def test_the_command_runs_a_local_cluster_and_says_how_it_went(tmp_path, capsys):
    code = cli.main(
        ["batch", str(HERE / "tum"), str(tmp_path / "nope.npz"), "-o", str(tmp_path / "o"), "--workers", "1"]
    )
    out, err = capsys.readouterr()
    assert code == 1
    assert f"{tmp_path / 'nope.npz'} failed: FileNotFoundError" in err
    assert "2 recordings: 1 done, 0 up to date, 1 failed" in out
    assert cli.main(["batch", str(tmp_path / "*.bag"), "-o", str(tmp_path / "o"), "-q"]) == 2


@pytest.mark.slow
def test_a_scheduler_address_and_a_video_are_taken_as_given(client, tmp_path):
    address = client.scheduler.address
    rows = batch.run([HERE / "tum"], tmp_path / "out", scheduler=address, video=True, mode=trajectory.Lock())
    assert rows[0]["status"] == "done" and rows[0]["worker"] in client.scheduler_info()["workers"]
    video = io.files.VideoFrames(tmp_path / "out" / "tum" / "stabilized.mp4")
    assert len(video) == 8
    # The video is part of the configuration: without it the outputs are not up to date.
    assert batch.run([HERE / "tum"], tmp_path / "out", client, mode=trajectory.Lock())[0]["status"] == "done"


@pytest.mark.slow
def test_batch_rows_carry_the_outputs_metrics(tmp_path):
    row = batch.stabilize_one(str(HERE / "stack.npz"), str(tmp_path), "stack", {"mode": trajectory.Lock()})
    assert row["status"] == "done" and all(k in row for k in batch.QUALITY)
    # 8 frames are too few to score the path; a longer recording's row has every metric (the
    # summary's, tested in test_stabilize).
    assert row["ss"] is None and row["repeated"] is None
    assert batch.config_hash({"mode": trajectory.Centred(5)}) != batch.config_hash({"mode": trajectory.Causal(5)})


def test_a_rerun_on_a_subset_merges_its_rows_into_the_summary(tmp_path):
    def row(recording: str, frames: int, itf: float | None) -> dict:
        return {
            **dict.fromkeys(batch.COLUMNS),
            "recording": recording,
            "name": Path(recording).stem,
            "status": "done",
            "frames": frames,
            "itf_after": itf,
            "failures": "{}",
        }

    batch.write_summary([row("a.bag", 10, 20.5), row("b.bag", 11, None), row("c.bag", 12, 19.25)], tmp_path)
    batch.write_summary([row("b.bag", 30, 21.0)], tmp_path)  # b again, alone
    with open(tmp_path / "summary.csv", newline="") as f:
        kept = list(csv.DictReader(f))
    assert [(r["recording"], r["frames"], r["itf_after"]) for r in kept] == [
        ("a.bag", "10", "20.5"),
        ("b.bag", "30", "21.0"),
        ("c.bag", "12", "19.25"),
    ]
    table = pq.read_table(tmp_path / "summary.parquet").to_pylist()
    assert [(r["recording"], r["frames"], r["itf_after"]) for r in table] == [
        ("a.bag", 10, 20.5),
        ("b.bag", 30, 21.0),
        ("c.bag", 12, 19.25),
    ]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.csv", "summary.parquet"]  # no partial left
