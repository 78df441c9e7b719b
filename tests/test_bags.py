"""The bag reader: tiny bags written by ``recordings/bags.py`` read back exactly, paired as
:func:`egocomp.io.associate` pairs stamps, with bad messages as error frames."""

from __future__ import annotations

import contextlib
import dataclasses
import sqlite3
import struct

import cv2
import egocomp
import numpy as np
import pytest
from egocomp.io import associate
from egocomp.io.bags import BagRecording, Topic, list_topics
from recordings import bags
from rosbags.rosbag1 import Writer as Writer1

FRAMES = bags.synthetic_frames(6, (48, 64))
STAMPS = [t for t, _, _ in FRAMES]


def frames_of(recording):
    return list(recording)


def assert_frames_equal(frames, expected, *, image=True):
    assert len(frames) == len(expected)
    for frame, (stamp, depth, bgr) in zip(frames, expected):
        assert frame.error is None, frame.error
        assert frame.timestamp == pytest.approx(stamp, abs=1e-9)
        assert frame.depth.dtype == depth.dtype and np.array_equal(frame.depth, depth)
        if image:
            assert frame.image.dtype == np.uint8 and np.array_equal(frame.image, bgr)
        else:
            assert frame.image is None


@pytest.mark.parametrize("kind", ["ros1", "sqlite3", "mcap", "realsense"])
def test_every_kind_of_bag_reads_back_exactly(tmp_path, kind):
    if kind == "ros1":
        path = tmp_path / "walk.bag"
        bags.write_ros1(path, FRAMES)
        depth_topic, image_topic = bags.DEPTH_TOPIC, bags.IMAGE_TOPIC
    elif kind == "realsense":
        path = tmp_path / "walk.bag"
        bags.write_realsense(path, FRAMES)
        depth_topic, image_topic = bags.REALSENSE_DEPTH, bags.REALSENSE_COLOR
    else:
        path = tmp_path / "walk"
        bags.write_ros2(path, FRAMES, storage=kind)
        depth_topic, image_topic = bags.DEPTH_TOPIC, bags.IMAGE_TOPIC
    recording = BagRecording(path)
    assert (recording.depth_topic, recording.image_topic) == (depth_topic, image_topic)
    assert recording.path == str(path)
    assert len(recording) == 6 and recording.has_images
    assert recording.depth_kind == "range" and recording.depth_scale == 1000.0
    frames = frames_of(recording)
    assert_frames_equal(frames, FRAMES)
    assert frames[1].name == f"{image_topic}@1700000000.033333"
    timestamp, depth, image = frames[0]
    assert (timestamp, depth, image) == (frames[0].timestamp, frames[0].depth, frames[0].image)


def test_a_ros2_storage_file_reads_as_its_folder(tmp_path):
    bags.write_ros2(tmp_path / "walk", FRAMES, storage="mcap")
    (storage,) = (tmp_path / "walk").glob("*.mcap")
    assert_frames_equal(frames_of(BagRecording(storage)), FRAMES)


@pytest.mark.slow
def test_a_ros2_bag_without_message_definitions_reads(tmp_path):
    # ROS 2 before Iron stores no definitions; rosbags then needs a typestore to read the messages.
    bags.write_ros2(tmp_path / "bag", FRAMES, storage="sqlite3")
    (db,) = (tmp_path / "bag").glob("*.db3")
    with contextlib.closing(sqlite3.connect(db)) as con, con:
        assert con.execute("DELETE FROM message_definitions").rowcount == 1  # both topics are Images
    assert_frames_equal(frames_of(BagRecording(tmp_path / "bag")), FRAMES)


@pytest.mark.parametrize("encoding", ["16UC1", "mono16", "32FC1"])
def test_depth_encodings(tmp_path, encoding):
    bags.write_ros2(tmp_path / "bag", FRAMES, depth_encoding=encoding)
    recording = BagRecording(tmp_path / "bag")
    if encoding == "32FC1":
        expected = [(t, d / np.float32(1000), i) for t, d, i in FRAMES]
        assert expected[0][1].dtype == np.float32
        assert recording.depth_scale == 1.0
    else:
        expected = FRAMES
        assert recording.depth_scale == 1000.0
    assert_frames_equal(frames_of(recording), expected)


@pytest.mark.parametrize("encoding", ["bgr8", "rgb8", "bgra8", "rgba8", "mono8"])
def test_image_encodings_read_as_bgr_or_gray(tmp_path, encoding):
    bags.write_ros1(tmp_path / "a.bag", FRAMES, image_encoding=encoding)
    expected = FRAMES
    if encoding == "mono8":
        expected = [(t, d, cv2.cvtColor(i, cv2.COLOR_BGR2GRAY)) for t, d, i in FRAMES]
        assert expected[0][2].shape == (48, 64)
    assert_frames_equal(frames_of(BagRecording(tmp_path / "a.bag")), expected)


def test_row_padding_and_big_endian_are_honoured(tmp_path):
    (t0, depth, bgr), (t1, depth1, bgr1) = FRAMES[:2]
    messages = [
        (bags.DEPTH_TOPIC, t0, bags.image_message(bags.ROS2, t0, depth, "16UC1", padding=6, bigendian=True)),
        (bags.IMAGE_TOPIC, t0, bags.image_message(bags.ROS2, t0, bgr, "bgr8", padding=4)),
        (bags.DEPTH_TOPIC, t1, bags.image_message(bags.ROS2, t1, depth1, "16UC1", bigendian=True)),
        (bags.IMAGE_TOPIC, t1, bags.image_message(bags.ROS2, t1, bags.as_encoding(bgr1, "rgb8"), "rgb8", padding=3)),
    ]
    assert messages[0][2].step == 64 * 2 + 6 and messages[0][2].data[0] == depth[0, 0] >> 8
    bags.write_ros2_messages(tmp_path / "bag", messages)
    assert_frames_equal(frames_of(BagRecording(tmp_path / "bag")), FRAMES[:2])


def test_compressed_png_is_exact(tmp_path):
    bags.write_ros1(tmp_path / "a.bag", FRAMES, compressed=True, image_format="bgr8; png compressed bgr8")
    assert [t.msgtype for t in list_topics(tmp_path / "a.bag")] == ["sensor_msgs/msg/CompressedImage"] * 2
    recording = BagRecording(tmp_path / "a.bag")
    assert recording.depth_scale == 1000.0
    assert_frames_equal(frames_of(recording), FRAMES)


def test_compressed_jpeg_is_close(tmp_path):
    smooth = [(t, d, cv2.GaussianBlur(i, (9, 9), 3)) for t, d, i in FRAMES]
    bags.write_ros2(tmp_path / "bag", smooth, storage="mcap", compressed=True, image_format="jpeg")
    frames = frames_of(BagRecording(tmp_path / "bag"))
    assert len(frames) == 6
    for frame, (_, depth, bgr) in zip(frames, smooth):
        assert frame.error is None and np.array_equal(frame.depth, depth)
        assert frame.image.shape == bgr.shape and frame.image.dtype == np.uint8
        assert not np.array_equal(frame.image, bgr)  # lossy, so a real JPEG was decoded
        assert np.abs(frame.image.astype(int) - bgr).mean() < 4


def test_plain_16_bit_png_depth_stays_16_bit(tmp_path):
    (stamp, depth, _), _ = FRAMES[:2]
    message = bags.compressed_message(bags.ROS1, stamp, depth, "png")
    bags.write_ros1_messages(tmp_path / "a.bag", [(bags.DEPTH_TOPIC, stamp, message)])
    (frame,) = frames_of(BagRecording(tmp_path / "a.bag"))
    assert frame.depth.dtype == np.uint16 and np.array_equal(frame.depth, depth)


def test_compressed_32fc1_depth_is_dequantised(tmp_path):
    # compressed_depth_image_transport's encoder: inverse depth a / z + b, 0 where there is no depth.
    metres = np.linspace(0.5, 8.0, 48 * 64, dtype=np.float32).reshape(48, 64)
    metres[0, :5] = np.nan
    quant_a, quant_b = 100.0 * 101.0, 1.0 - 100.0 * 101.0 / 10.0
    stored = np.where(np.isnan(metres), 0, np.round(quant_a / metres + quant_b)).astype(np.uint16)
    _, png = cv2.imencode(".png", stored)
    message = bags.ROS1.types["sensor_msgs/msg/CompressedImage"](
        header=bags.header(bags.ROS1, 5.0),
        format="32FC1; compressedDepth png",
        data=np.frombuffer(struct.pack("<i2f", 0, quant_a, quant_b) + png.tobytes(), np.uint8),
    )
    bags.write_ros1_messages(tmp_path / "a.bag", [(bags.DEPTH_TOPIC, 5.0, message)])
    recording = BagRecording(tmp_path / "a.bag")
    (frame,) = frames_of(recording)
    assert recording.depth_scale == 1.0 and frame.depth.dtype == np.float32
    assert np.isnan(frame.depth[0, :5]).all() and not np.isnan(frame.depth[1:]).any()
    valid = ~np.isnan(metres)
    # One step of the quantisation at 8 m is a^-1·z² ≈ 6 cm.
    assert np.abs(frame.depth[valid] - metres[valid]).max() < 0.04
    assert np.abs(frame.depth[valid] - metres[valid]).mean() < 0.01


def test_pairing_is_associates_nearest_stamp(tmp_path):
    rng = np.random.default_rng(3)
    # Depth at 30 Hz with jitter, images at 20 Hz and a gap in the depth, recorded depth-first.
    depth_stamps = [100.0 + i / 30 + rng.uniform(-0.004, 0.004) for i in range(40) if not 12 <= i < 18]
    image_stamps = [100.0 + i / 20 + 0.003 for i in range(26)]
    depths = [rng.integers(1, 2**16, (8, 10), dtype=np.uint16) for _ in depth_stamps]
    grays = [rng.integers(0, 256, (8, 10), dtype=np.uint8) for _ in image_stamps]
    messages = [
        (bags.DEPTH_TOPIC, i, bags.image_message(bags.ROS1, t, d, "16UC1"))
        for i, (t, d) in enumerate(zip(depth_stamps, depths))
    ]
    messages += [
        (bags.IMAGE_TOPIC, 100 + i, bags.image_message(bags.ROS1, t, g, "mono8"))
        for i, (t, g) in enumerate(zip(image_stamps, grays))
    ]
    bags.write_ros1_messages(tmp_path / "a.bag", messages)
    recording = BagRecording(tmp_path / "a.bag")
    frames = frames_of(recording)
    assert len(recording) == len(frames) == len(image_stamps)
    expected = associate(image_stamps, depth_stamps)
    assert 0 < expected.count(None) < 10
    for frame, stamp, gray, match in zip(frames, image_stamps, grays, expected):
        assert frame.timestamp == pytest.approx(stamp, abs=1e-9)
        assert np.array_equal(frame.image, gray)
        if match is None:
            assert frame.depth is None
            assert frame.error == f"no depth message within 20 ms of image {stamp:.6f} on {bags.IMAGE_TOPIC}"
        else:
            assert frame.error is None and np.array_equal(frame.depth, depths[match])


def test_tolerance_widens_the_pairing(tmp_path):
    sparse = bags.synthetic_frames(6, (48, 64), period=0.1)
    messages = bags.frame_messages(bags.ROS1, sparse)
    shifted = [
        (topic, t + 0.03, dataclasses.replace(msg, header=bags.header(bags.ROS1, t + 0.03)))
        if topic == bags.DEPTH_TOPIC
        else (topic, t, msg)
        for topic, t, msg in messages
    ]
    bags.write_ros1_messages(tmp_path / "a.bag", shifted)
    assert [f.depth for f in BagRecording(tmp_path / "a.bag")] == [None] * 6
    frames = frames_of(BagRecording(tmp_path / "a.bag", tolerance=0.035))
    assert [f.error for f in frames] == [None] * 6
    assert all(np.array_equal(f.depth, d) for f, (_, d, _) in zip(frames, sparse))


def test_missing_images_leave_depth_frames_to_the_image_stream(tmp_path):
    gappy = [(t, d, None if k == 2 else i) for k, (t, d, i) in enumerate(FRAMES)]
    bags.write_ros1(tmp_path / "a.bag", gappy)
    frames = frames_of(BagRecording(tmp_path / "a.bag"))
    assert len(frames) == 5
    assert_frames_equal(frames, [f for k, f in enumerate(FRAMES) if k != 2])


def test_depth_only_bag(tmp_path):
    bags.write_ros2(tmp_path / "bag", FRAMES, image_topic=None)
    recording = BagRecording(tmp_path / "bag")
    assert recording.image_topic is None and not recording.has_images and len(recording) == 6
    frames = frames_of(recording)
    assert_frames_equal(frames, FRAMES, image=False)
    assert frames[0].name == f"{bags.DEPTH_TOPIC}@1700000000.000000"


def test_realsense_depth_units_and_an_explicit_scale(tmp_path):
    bags.write_realsense(tmp_path / "rs.bag", FRAMES, depth_units=0.0001)
    assert BagRecording(tmp_path / "rs.bag").depth_scale == 10000.0
    assert BagRecording(tmp_path / "rs.bag", depth_scale=5000).depth_scale == 5000
    infrared = BagRecording(tmp_path / "rs.bag", image_topic=bags.REALSENSE_INFRARED)
    assert infrared.depth_topic == bags.REALSENSE_DEPTH
    assert_frames_equal(frames_of(infrared), [(t, d, cv2.cvtColor(i, cv2.COLOR_BGR2GRAY)) for t, d, i in FRAMES])


def test_ambiguous_topics_are_listed(tmp_path):
    messages = bags.frame_messages(bags.ROS1, FRAMES)
    aligned = [
        ("/camera/aligned_depth_to_color/image_raw", t, m) for topic, t, m in messages if topic == bags.DEPTH_TOPIC
    ]
    bags.write_ros1_messages(tmp_path / "a.bag", sorted(messages + aligned, key=lambda m: m[1]))
    with pytest.raises(ValueError) as info:
        BagRecording(tmp_path / "a.bag")
    text = str(info.value)
    for topic in ("/camera/aligned_depth_to_color/image_raw", bags.DEPTH_TOPIC, bags.IMAGE_TOPIC):
        assert f"{topic} (sensor_msgs/msg/Image, 6 messages)" in text
    for hint in ("depth_topic=", "--depth-topic", "image_topic=", "--image-topic", "2 image topics are named depth"):
        assert hint in text
    chosen = BagRecording(tmp_path / "a.bag", depth_topic=bags.DEPTH_TOPIC)
    assert chosen.image_topic == bags.IMAGE_TOPIC
    assert_frames_equal(frames_of(chosen), FRAMES)


def test_two_camera_images_are_ambiguous(tmp_path):
    messages = bags.frame_messages(bags.ROS2, FRAMES)
    extra = [("/camera/infra1/image_raw", t, m) for topic, t, m in messages if topic == bags.IMAGE_TOPIC]
    bags.write_ros2_messages(tmp_path / "bag", messages + extra)
    with pytest.raises(ValueError, match="2 image topics besides the depth topic") as info:
        BagRecording(tmp_path / "bag")
    assert "/camera/infra1/image_raw (sensor_msgs/msg/Image, 6 messages)" in str(info.value)
    assert BagRecording(tmp_path / "bag", image_topic="/camera/infra1/image_raw").depth_topic == bags.DEPTH_TOPIC


def test_topics_given_must_exist_and_hold_images(tmp_path):
    bags.write_realsense(tmp_path / "rs.bag", FRAMES)
    with pytest.raises(ValueError, match="no topic '/camera/depth' .the depth_topic given.") as info:
        BagRecording(tmp_path / "rs.bag", depth_topic="/camera/depth")
    assert f"{bags.REALSENSE_COLOR} (sensor_msgs/msg/Image, 6 messages)" in str(info.value)
    with pytest.raises(
        ValueError, match="image_topic '/device_0/sensor_0/option/Depth_Units/value' .* std_msgs/msg/Float32"
    ):
        BagRecording(tmp_path / "rs.bag", image_topic=bags.REALSENSE_UNITS)
    with pytest.raises(ValueError, match="both '/device_0/sensor_1/Color_0/image/data'"):
        BagRecording(tmp_path / "rs.bag", depth_topic=bags.REALSENSE_COLOR, image_topic=bags.REALSENSE_COLOR)


def test_missing_path_and_not_a_bag(tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere.bag"):
        BagRecording(tmp_path / "nowhere.bag")
    with pytest.raises(FileNotFoundError, match="nowhere"):
        list_topics(tmp_path / "nowhere")
    (tmp_path / "junk.bag").write_bytes(bytes(range(0xF7, 256)) * 64)
    # What is wrong in a reader's terms first, then the library's text.
    with pytest.raises(ValueError, match="junk.bag' is not a ROS 1 or ROS 2 bag") as e:
        BagRecording(tmp_path / "junk.bag")
    said = str(e.value)
    assert "it does not begin as a ROS 1 bag does (b'#ROSBAG V2.0\\n')" in said and "(rosbags: " in said
    assert said.index("does not begin") < said.index("rosbags: ")
    whole = tmp_path / "whole.bag"
    bags.write_ros1(whole, FRAMES)
    (tmp_path / "cut.bag").write_bytes(whole.read_bytes()[:40])
    with pytest.raises(ValueError, match=r"begins as a ROS 1 bag does but the rest cannot be read.*\(rosbags: "):
        BagRecording(tmp_path / "cut.bag")
    (tmp_path / "folder").mkdir()
    with pytest.raises(ValueError, match="folder' is not a ROS 1 or ROS 2 bag.*metadata"):
        BagRecording(tmp_path / "folder")
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(ValueError, match="notes.txt' is not a ROS 1 or ROS 2 bag.*'.txt'"):
        list_topics(tmp_path / "notes.txt")


@pytest.mark.parametrize(("name", "value"), [("depth_scale", 0), ("depth_scale", float("nan")), ("tolerance", -0.1)])
def test_bad_options_are_named(tmp_path, name, value):
    bags.write_ros1(tmp_path / "a.bag", FRAMES)
    with pytest.raises(ValueError, match=f"{name} must be a positive .* got {value}"):
        BagRecording(tmp_path / "a.bag", **{name: value})


def test_bad_messages_are_error_frames_and_the_iteration_goes_on(tmp_path):
    messages = bags.frame_messages(bags.ROS1, FRAMES)
    depth_of = {t: k for k, (topic, t, _) in enumerate(messages) if topic == bags.DEPTH_TOPIC}
    image_of = {t: k for k, (topic, t, _) in enumerate(messages) if topic == bags.IMAGE_TOPIC}
    t1, t3, t4 = STAMPS[1], STAMPS[3], STAMPS[4]
    topic, t, msg = messages[depth_of[t1]]
    messages[depth_of[t1]] = (topic, t, dataclasses.replace(msg, data=msg.data[:-10]))
    topic, t, msg = messages[image_of[t3]]
    messages[image_of[t3]] = (topic, t, dataclasses.replace(msg, encoding="yuv422"))
    topic, t, msg = messages[depth_of[t4]]
    messages[depth_of[t4]] = (topic, t, dataclasses.replace(msg, step=10))
    bags.write_ros1_messages(tmp_path / "a.bag", messages)
    frames = frames_of(BagRecording(tmp_path / "a.bag"))
    assert len(frames) == 6
    assert [k for k, f in enumerate(frames) if f.error is None] == [0, 2, 5]
    assert_frames_equal([frames[k] for k in (0, 2, 5)], [FRAMES[k] for k in (0, 2, 5)])
    assert frames[1].depth is None and np.array_equal(frames[1].image, FRAMES[1][2])
    assert frames[1].error == (
        f"depth message {t1:.6f} on {bags.DEPTH_TOPIC} cannot be decoded: "
        "it has 6134 bytes of data, not height·step = 48·128 = 6144"
    )
    assert frames[3].depth is None and frames[3].image is None
    assert frames[3].error.startswith(
        f"image message {t3:.6f} on {bags.IMAGE_TOPIC} cannot be decoded: encoding 'yuv422'"
    )
    assert frames[4].error == (
        f"depth message {t4:.6f} on {bags.DEPTH_TOPIC} cannot be decoded: step 10 is less than 64 pixels of 2 bytes"
    )


def test_an_unreadable_message_is_an_error_frame(tmp_path):
    with Writer1(tmp_path / "a.bag") as writer:
        connection = writer.add_connection(bags.DEPTH_TOPIC, "sensor_msgs/msg/Image", typestore=bags.ROS1)
        for k, (stamp, depth, _) in enumerate(FRAMES[:3]):
            raw = bags.ROS1.serialize_ros1(
                bags.image_message(bags.ROS1, stamp, depth, "16UC1"), "sensor_msgs/msg/Image"
            )
            writer.write(connection, round(stamp * 1e9), raw[:20] if k == 1 else raw)
    frames = frames_of(BagRecording(tmp_path / "a.bag"))
    assert [f.error is None for f in frames] == [True, False, True]
    assert frames[1].depth is None and frames[1].timestamp == pytest.approx(STAMPS[1], abs=1e-6)
    assert frames[1].error.startswith(f"message recorded at {STAMPS[1]:.6f} on {bags.DEPTH_TOPIC} cannot be read")
    assert_frames_equal([frames[0], frames[2]], [FRAMES[0], FRAMES[2]], image=False)


@pytest.mark.slow
def test_iterating_twice_gives_the_same_frames(tmp_path):
    bags.write_ros2(tmp_path / "bag", FRAMES, storage="mcap")
    recording = BagRecording(tmp_path / "bag")
    for _ in recording:
        break  # an iteration left early closes its readers and leaves the next one whole
    first, second = frames_of(recording), frames_of(recording)
    assert [f.name for f in first] == [f.name for f in second] and len(first) == 6
    for a, b in zip(first, second):
        assert a.timestamp == b.timestamp and np.array_equal(a.depth, b.depth) and np.array_equal(a.image, b.image)
    assert first[0].depth is not second[0].depth


def test_list_topics(tmp_path):
    bags.write_realsense(tmp_path / "rs.bag", FRAMES[:4])
    assert list_topics(tmp_path / "rs.bag") == [
        Topic(bags.REALSENSE_DEPTH, "sensor_msgs/msg/Image", 4),
        Topic(bags.REALSENSE_INFRARED, "sensor_msgs/msg/Image", 4),
        Topic(bags.REALSENSE_UNITS, "std_msgs/msg/Float32", 1),
        Topic(bags.REALSENSE_COLOR, "sensor_msgs/msg/Image", 4),
    ]
    assert str(Topic("/a", "std_msgs/msg/Float32", 1)) == "/a (std_msgs/msg/Float32, 1 message)"


def test_the_depth_cameras_intrinsics_come_from_its_camera_info(tmp_path):
    typestore = bags.ROS1
    k = np.array([525.0, 0.0, 319.5, 0.0, 520.0, 239.5, 0.0, 0.0, 1.0])

    def info(stamp: float, matrix: np.ndarray) -> object:  # ROS 1 spells the fields D, K, R, P
        return typestore.types["sensor_msgs/msg/CameraInfo"](
            header=bags.header(typestore, stamp),
            height=48,
            width=64,
            distortion_model="plumb_bob",
            D=np.zeros(5),
            K=matrix,
            R=np.eye(3).ravel(),
            P=np.zeros(12),
            binning_x=0,
            binning_y=0,
            roi=typestore.types["sensor_msgs/msg/RegionOfInterest"](
                x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
            ),
        )

    messages = bags.frame_messages(typestore, FRAMES)
    stamp = FRAMES[0][0]
    bags.write_ros1_messages(tmp_path / "a.bag", [*messages, ("/camera/depth/camera_info", stamp, info(stamp, k))])
    assert BagRecording(tmp_path / "a.bag").intrinsics == egocomp.Intrinsics(525.0, 520.0, 319.5, 239.5)
    # The colour camera's is not the depth camera's, and an all-zero K is a driver that did not know.
    bags.write_ros1_messages(tmp_path / "b.bag", [*messages, ("/camera/color/camera_info", stamp, info(stamp, k))])
    assert BagRecording(tmp_path / "b.bag").intrinsics is None
    zero = info(stamp, np.zeros(9))
    bags.write_ros1_messages(tmp_path / "c.bag", [*messages, ("/camera/depth/camera_info", stamp, zero)])
    assert BagRecording(tmp_path / "c.bag").intrinsics is None
    bags.write_ros1(tmp_path / "d.bag", FRAMES)
    assert BagRecording(tmp_path / "d.bag").intrinsics is None
    # The real evaluation reads a bag, and the camera its camera_info gives, which the 6-DoF rows need.
    from egocomp.lab import real

    recording = real.load_recording(tmp_path / "a.bag")
    assert recording.camera is not None and (recording.camera.fx, recording.camera.cy) == (525.0, 239.5)
    assert len(recording.depth) == len(FRAMES) and recording.truth is None
    report = real.evaluate(recording, ["egocomp", "egocomp-6dof"], [1])
    assert {r.method for r in report.itf} == {"egocomp", "egocomp-6dof"}
