"""RGB-D recordings as ROS bags: exact round trips in every format, and a clear BagError for every
kind of bad bag. Malformed bags are made by rewriting a good one through rosbags' own writer, so
each test breaks exactly one thing."""

from __future__ import annotations

import dataclasses
import os
import shutil
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from shelfpick.datasets import bag_writer
from shelfpick.datasets.bag_common import tf_from_matrix
from shelfpick.datasets.bag_formats import BAG_FORMATS
from shelfpick.datasets.rosbag_io import BagError, bag_topics, read_bag, write_bag
from shelfpick.frame import Frame, Intrinsics, Recording

WIDTH, HEIGHT = 64, 48
K = Intrinsics(WIDTH, HEIGHT, fx=52.0, fy=53.5, cx=31.5, cy=23.25)
GROUND_TRUTH = '{"schema": "shelfpick.scene/1", "objects": []}'
FORMATS = [(name, "rec" + spec.suffix) for name, spec in BAG_FORMATS.items()]


@pytest.fixture(scope="module")
def topics(config):
    return config.perception.topics


@pytest.fixture(scope="module")
def frame_ids(config):
    return config.camera.frame_ids


def _pose(yaw: float, pitch: float, translation) -> np.ndarray:
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cp, -sp], [0.0, sp, cp]])
    m = np.eye(4)
    m[:3, :3] = rz @ rx
    m[:3, 3] = translation
    return m


def _frame(rng: np.random.Generator, pose: np.ndarray, stamp_ns: int, camera: str) -> Frame:
    rgb = rng.integers(0, 256, (HEIGHT, WIDTH, 3), dtype=np.uint8)
    depth = rng.integers(0, 2**16, (HEIGHT, WIDTH), dtype=np.uint16)
    return Frame(rgb, depth, K, pose, stamp_ns, camera)


def _topic(topics, role: str, camera: str = "fixed", ros1: bool = False) -> str:
    """Where the writer puts a camera's topic: the ROS2 wrapper's /<name>/<name>/, ROS1's /<name>/."""
    ns = f"/{camera}" if ros1 else f"/{camera}/{camera}"
    return f"{ns}/{getattr(topics, role)}"


def _recording(ground_truth: str | None = GROUND_TRUTH) -> Recording:
    rng = np.random.default_rng(7)
    # Stamps out of order on purpose: frames come back sorted. The fixed pose has a rotation
    # near 180 degrees, where a naive quaternion conversion loses precision.
    wrist = _frame(rng, _pose(0.4, -2.1, [0.3, -0.1, 0.5]), 1_700_000_002_250_000_000, "wrist")
    fixed = _frame(rng, _pose(3.1, -2.0, [0.0, -0.42, 0.36]), 1_700_000_001_000_000_001, "fixed")
    return Recording([wrist, fixed], ground_truth)


def _assert_same(got: Recording, want: Recording) -> None:
    expected = sorted(want.frames, key=lambda f: f.stamp_ns)
    assert len(got.frames) == len(expected)
    for a, b in zip(got.frames, expected):
        np.testing.assert_array_equal(a.rgb, b.rgb)
        np.testing.assert_array_equal(a.depth_mm, b.depth_mm)
        assert a.rgb.dtype == np.uint8 and a.depth_mm.dtype == np.uint16
        assert a.intrinsics == b.intrinsics
        np.testing.assert_allclose(a.world_from_camera, b.world_from_camera, rtol=0, atol=1e-9)
        assert (a.stamp_ns, a.camera) == (b.stamp_ns, b.camera)
    assert got.ground_truth == want.ground_truth


@pytest.fixture(scope="module")
def good_bag(tmp_path_factory, topics, frame_ids) -> Path:
    """A valid ROS2 bag, the source every malformed bag is rewritten from."""
    path = tmp_path_factory.mktemp("good") / "rec"
    write_bag(path, _recording(), "ros2", topics, frame_ids)
    return path


def _rewrite(
    src: Path,
    dst: Path,
    *,
    rename: Callable[[str], str | None] = lambda t: t,
    edit: Callable[[str, object], object | None] = lambda t, m: m,
) -> Path:
    """Copy a ROS2 bag message by message. `rename` maps each topic to its new name (None drops the
    topic altogether); `edit(topic, msg)` returns the message to write or None to drop it."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    with AnyReader([src], default_typestore=store) as reader, Writer2(dst, version=9) as writer:
        # Connections first, so that dropping every message still leaves the topics in the bag.
        out = {
            c.id: writer.add_connection(new, c.msgtype, typestore=store)
            for c in reader.connections
            if (new := rename(c.topic)) is not None
        }
        for conn, stamp, raw in reader.messages():
            if conn.id not in out:
                continue
            msg = edit(conn.topic, reader.deserialize(raw, conn.msgtype))
            if msg is not None:
                writer.write(out[conn.id], stamp, store.serialize_cdr(msg, conn.msgtype))
    return dst


def _read_error(path: Path, topics, frame_ids) -> str:
    with pytest.raises(BagError) as info:
        read_bag(path, topics, frame_ids)
    message = str(info.value)
    assert "\n" not in message and str(path) in message
    return message


def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


# ---------------------------------------------------------------------------------------------
# Round trips


@pytest.mark.parametrize("fmt,name", FORMATS)
def test_round_trip_is_exact(tmp_path, topics, frame_ids, fmt, name):
    recording = _recording()
    write_bag(tmp_path / name, recording, fmt, topics, frame_ids)
    _assert_same(read_bag(tmp_path / name, topics, frame_ids), recording)
    assert [p.name for p in tmp_path.iterdir()] == [name]  # no temporary left behind


@pytest.mark.parametrize("fmt,name", FORMATS)
def test_round_trip_without_ground_truth(tmp_path, topics, frame_ids, fmt, name):
    recording = _recording(ground_truth=None)
    write_bag(tmp_path / name, recording, fmt, topics, frame_ids)
    _assert_same(read_bag(tmp_path / name, topics, frame_ids), recording)


@pytest.mark.parametrize("fmt,suffix", [("ros2", ".db3"), ("ros2-mcap", ".mcap")])
def test_lone_storage_file_is_read(tmp_path, topics, frame_ids, fmt, suffix):
    recording = _recording()
    write_bag(tmp_path / "rec", recording, fmt, topics, frame_ids)
    (storage,) = (tmp_path / "rec").glob(f"*{suffix}")
    _assert_same(read_bag(storage, topics, frame_ids), recording)


@pytest.mark.parametrize("fmt,name", FORMATS)
def test_bag_topics_are_realsense_types(tmp_path, topics, frame_ids, fmt, name):
    write_bag(tmp_path / name, _recording(), fmt, topics, frame_ids)
    ros1 = BAG_FORMATS[fmt].ros1
    per_camera = {
        _topic(topics, role, camera, ros1): kind
        for camera in ("fixed", "wrist")
        for role, kind in [
            ("color", "sensor_msgs/msg/Image"),
            ("depth", "sensor_msgs/msg/Image"),
            ("color_info", "sensor_msgs/msg/CameraInfo"),
            ("depth_info", "sensor_msgs/msg/CameraInfo"),
        ]
    }
    assert bag_topics(tmp_path / name) == per_camera | {
        topics.tf: "tf2_msgs/msg/TFMessage",
        topics.tf_static: "tf2_msgs/msg/TFMessage",
        topics.ground_truth: "std_msgs/msg/String",
    }


def test_written_messages_follow_realsense_ros(good_bag, topics, frame_ids):
    seen: dict[str, list] = {}
    _rewrite(good_bag, good_bag.parent / "copy", edit=lambda t, m: seen.setdefault(t, []).append(m))
    color, depth = seen[_topic(topics, "color")][0], seen[_topic(topics, "depth")][0]
    info = seen[_topic(topics, "color_info")][0]
    assert (color.encoding, color.step, color.header.frame_id) == ("rgb8", 3 * WIDTH, "fixed_color_optical_frame")
    assert (depth.encoding, depth.step, depth.is_bigendian) == ("16UC1", 2 * WIDTH, 0)
    assert depth.header.frame_id == "fixed_color_optical_frame"  # aligned depth is in the colour frame
    assert info.distortion_model == "plumb_bob" and not info.d.any() and (info.width, info.height) == (WIDTH, HEIGHT)
    np.testing.assert_array_equal(info.k, K.k.ravel())
    (static,) = seen[topics.tf_static]  # the whole static tree in one latched message
    links = {(t.header.frame_id, t.child_frame_id) for t in static.transforms}
    for cam in ("fixed", "wrist"):
        assert {
            (f"{cam}_link", f"{cam}_color_frame"),
            (f"{cam}_color_frame", f"{cam}_color_optical_frame"),
            (f"{cam}_link", f"{cam}_depth_frame"),
            (f"{cam}_depth_frame", f"{cam}_depth_optical_frame"),
            (f"{cam}_link", f"{cam}_aligned_depth_to_color_frame"),
        } <= links
    assert (frame_ids.world, "fixed_link") in links and (frame_ids.world, "wrist_link") not in links
    (moving,) = seen[topics.tf]  # the wrist's link, at its one frame
    assert [(t.header.frame_id, t.child_frame_id) for t in moving.transforms] == [(frame_ids.world, "wrist_link")]
    assert len(seen[topics.ground_truth]) == 1


def _legacy_bag(path: Path, recording: Recording, topics) -> Path:
    """A bag as shelfpick wrote them before the TF tree: one set of /camera/ topics for every
    frame, one world -> camera_color_optical_frame on /tf per frame and once more on /tf_static
    per fixed pose."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    optical = "camera_color_optical_frame"

    def header(stamp):
        return T["std_msgs/msg/Header"](T["builtin_interfaces/msg/Time"](*divmod(stamp, 10**9)), optical)

    def tf(stamp, pose):
        (x, y, z), (qx, qy, qz, qw) = tf_from_matrix(pose)
        h = dataclasses.replace(header(stamp), frame_id="world")
        g = T["geometry_msgs/msg/Transform"](
            T["geometry_msgs/msg/Vector3"](x, y, z), T["geometry_msgs/msg/Quaternion"](qx, qy, qz, qw)
        )
        return T["tf2_msgs/msg/TFMessage"]([T["geometry_msgs/msg/TransformStamped"](h, optical, g)])

    def info(stamp, k):
        roi = T["sensor_msgs/msg/RegionOfInterest"](0, 0, 0, 0, False)
        p = np.array([[k.fx, 0, k.cx, 0], [0, k.fy, k.cy, 0], [0, 0, 1, 0]], float).ravel()
        return T["sensor_msgs/msg/CameraInfo"](
            header(stamp), k.height, k.width, "plumb_bob", np.zeros(5), k.k.ravel(), np.eye(3).ravel(), p, 0, 0, roi
        )

    def image(stamp, pixels, encoding, bpp):
        h, w = pixels.shape[:2]
        data = np.frombuffer(np.ascontiguousarray(pixels).tobytes(), np.uint8)
        return T["sensor_msgs/msg/Image"](header(stamp), h, w, encoding, 0, bpp * w, data)

    with Writer2(path, version=9) as writer:
        conns = {}

        def put(topic, stamp, msg):
            kind = msg.__msgtype__
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, kind, typestore=store)
            writer.write(conns[topic], stamp, store.serialize_cdr(msg, kind))

        if recording.ground_truth is not None:
            first = min(f.stamp_ns for f in recording.frames)
            put(topics.ground_truth, first, T["std_msgs/msg/String"](recording.ground_truth))
        for f in sorted(recording.frames, key=lambda f: f.stamp_ns):
            if f.camera == "fixed":
                put(topics.tf_static, f.stamp_ns, tf(f.stamp_ns, f.world_from_camera))
        for f in sorted(recording.frames, key=lambda f: f.stamp_ns):
            s = f.stamp_ns
            put(f"/camera/{topics.color}", s, image(s, f.rgb, "rgb8", 3))
            put(f"/camera/{topics.color_info}", s, info(s, f.intrinsics))
            put(f"/camera/{topics.depth}", s, image(s, f.depth_mm.astype("<u2"), "16UC1", 2))
            put(f"/camera/{topics.depth_info}", s, info(s, f.intrinsics))
            put(topics.tf, s, tf(s, f.world_from_camera))
    return path


def test_a_bag_written_before_the_tf_tree_still_reads(tmp_path, topics, frame_ids):
    bag = _legacy_bag(tmp_path / "old", _recording(), topics)
    got = read_bag(bag, topics, frame_ids)
    _assert_same(got, _recording())
    assert {f.camera_name for f in got.frames} == {"camera"}


def test_the_ros1_namespace_is_found_in_a_ros2_bag(tmp_path, good_bag, topics, frame_ids):
    def one_level(topic: str) -> str:
        return topic.replace("/fixed/fixed/", "/fixed/", 1).replace("/wrist/wrist/", "/wrist/", 1)

    bag = _rewrite(good_bag, tmp_path / "ns", rename=one_level)
    assert _topic(topics, "color", ros1=True) in bag_topics(bag)
    got = read_bag(bag, topics, frame_ids)
    _assert_same(got, _recording())
    assert [f.camera_name for f in got.frames] == ["fixed", "wrist"]


def test_bgr8_colour_is_converted_to_rgb(tmp_path, good_bag, topics, frame_ids):
    def to_bgr(topic, msg):
        if topic != _topic(topics, "color"):
            return msg
        bgr = msg.data.reshape(HEIGHT, WIDTH, 3)[:, :, ::-1].ravel().copy()
        return dataclasses.replace(msg, encoding="bgr8", data=bgr)

    bag = _rewrite(good_bag, tmp_path / "bgr", edit=to_bgr)
    _assert_same(read_bag(bag, topics, frame_ids), _recording())


def test_big_endian_mono16_depth_is_accepted(tmp_path, good_bag, topics, frame_ids):
    def to_big_endian(topic, msg):
        if topic != _topic(topics, "depth"):
            return msg
        swapped = msg.data.view("<u2").astype(">u2").view(np.uint8).copy()
        return dataclasses.replace(msg, encoding="mono16", is_bigendian=1, data=swapped)

    bag = _rewrite(good_bag, tmp_path / "be", edit=to_big_endian)
    _assert_same(read_bag(bag, topics, frame_ids), _recording())


def test_nearby_stamps_pair_and_unpaired_colour_is_dropped(tmp_path, good_bag, topics, frame_ids):
    first = min(f.stamp_ns for f in _recording().frames)

    def jitter(topic, msg):
        if not topic.endswith(topics.depth):
            return msg
        if msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == first:
            return None  # the first colour image has no depth
        later = dataclasses.replace(msg.header.stamp, nanosec=msg.header.stamp.nanosec + 1_000_000)
        return dataclasses.replace(msg, header=dataclasses.replace(msg.header, stamp=later))

    bag = _rewrite(good_bag, tmp_path / "jitter", edit=jitter)
    with pytest.warns(UserWarning, match="dropped 1 of 2 colour images"):
        frames = read_bag(bag, topics, frame_ids).frames
    assert [f.camera for f in frames] == ["wrist"]


# ---------------------------------------------------------------------------------------------
# Writing refusals


@pytest.mark.parametrize("fmt,name", FORMATS)
def test_overwrite_is_refused(tmp_path, topics, frame_ids, fmt, name):
    target = tmp_path / name
    if name.endswith(".bag"):
        target.write_bytes(b"keep me")
    else:
        target.mkdir()
        (target / "keep.txt").write_text("keep me")
    with pytest.raises(BagError, match="already exists"):
        write_bag(target, _recording(), fmt, topics, frame_ids)
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]
    assert (target.read_bytes() if target.is_file() else (target / "keep.txt").read_bytes()) == b"keep me"


def test_crash_while_writing_leaves_no_bag(tmp_path, topics, frame_ids, monkeypatch):
    calls = []

    def crash_on_second(*args):
        calls.append(args)
        if len(calls) == 2:
            raise RuntimeError("disk on fire")

    monkeypatch.setattr(bag_writer, "_write_frame", crash_on_second)
    with pytest.raises(BagError, match="disk on fire"):
        write_bag(tmp_path / "rec.bag", _recording(), "ros1", topics, frame_ids)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "fmt,name,needle",
    [
        ("ros3", "rec", "unknown bag format"),
        ("ros1", "rec.db", "must end in .bag"),
        ("ros2", "rec.bag", "must not end in .bag"),
    ],
)
def test_bad_format_or_name_is_refused(tmp_path, topics, frame_ids, fmt, name, needle):
    with pytest.raises(BagError, match=needle):
        write_bag(tmp_path / name, _recording(), fmt, topics, frame_ids)


def test_non_rigid_pose_and_empty_recording_are_refused(tmp_path, topics, frame_ids):
    bad = dataclasses.replace(_recording().frames[0], world_from_camera=np.diag([2.0, 1.0, 1.0, 1.0]))
    with pytest.raises(BagError, match="not a rigid transform"):
        write_bag(tmp_path / "a.bag", Recording([bad]), "ros1", topics, frame_ids)
    with pytest.raises(BagError, match="no frames"):
        write_bag(tmp_path / "b.bag", Recording([]), "ros1", topics, frame_ids)
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------------------------
# Reading refusals


def test_missing_topic_is_named(tmp_path, good_bag, topics, frame_ids):
    info = _topic(topics, "color_info")
    bag = _rewrite(good_bag, tmp_path / "noinfo", rename=lambda t: None if t == info else t)
    message = _read_error(bag, topics, frame_ids)
    assert f"required topic {info}" in message and "missing" in message
    assert _topic(topics, "color") in message and topics.tf in message  # lists what the bag does have


def test_no_colour_topic_is_named(tmp_path, good_bag, topics, frame_ids):
    bag = _rewrite(good_bag, tmp_path / "nocolour", rename=lambda t: None if t.endswith(topics.color) else t)
    message = _read_error(bag, topics, frame_ids)
    assert f"required topic {topics.color} is missing" in message and "/<camera_name>/<camera_name>/" in message


@pytest.mark.parametrize("role,encoding", [("depth", "32FC1"), ("color", "mono8")])
def test_unsupported_encoding_is_named(tmp_path, good_bag, topics, frame_ids, role, encoding):
    topic = _topic(topics, role)
    bag = _rewrite(
        good_bag, tmp_path / "enc", edit=lambda t, m: dataclasses.replace(m, encoding=encoding) if t == topic else m
    )
    message = _read_error(bag, topics, frame_ids)
    assert f"unsupported {'depth' if role == 'depth' else 'colour'} encoding '{encoding}'" in message
    assert topic in message


def test_mismatched_sizes_are_named(tmp_path, good_bag, topics, frame_ids):
    def shrink_depth(topic, msg):
        if topic != _topic(topics, "depth"):
            return msg
        w, h = WIDTH // 2, HEIGHT // 2
        return dataclasses.replace(msg, width=w, height=h, step=2 * w, data=msg.data[: 2 * w * h].copy())

    message = _read_error(_rewrite(good_bag, tmp_path / "sizes", edit=shrink_depth), topics, frame_ids)
    assert "mismatched image sizes" in message
    assert f"depth image {WIDTH // 2}x{HEIGHT // 2}" in message and f"colour image {WIDTH}x{HEIGHT}" in message


def test_image_data_length_is_checked(tmp_path, good_bag, topics, frame_ids):
    colour = _topic(topics, "color")
    bag = _rewrite(
        good_bag,
        tmp_path / "short",
        edit=lambda t, m: dataclasses.replace(m, data=m.data[:-1].copy()) if t == colour else m,
    )
    assert "image data is" in _read_error(bag, topics, frame_ids)


def test_no_camera_pose_without_tf_topics(tmp_path, good_bag, topics, frame_ids):
    bag = _rewrite(good_bag, tmp_path / "notf", rename=lambda t: None if t in (topics.tf, topics.tf_static) else t)
    assert "no camera pose" in _read_error(bag, topics, frame_ids)


def test_a_missing_world_link_is_named(tmp_path, good_bag, topics, frame_ids):
    def no_world(topic, msg):
        if topic not in (topics.tf, topics.tf_static):
            return msg
        kept = [x for x in msg.transforms if x.header.frame_id != frame_ids.world]
        return dataclasses.replace(msg, transforms=kept) if kept else None

    message = _read_error(_rewrite(good_bag, tmp_path / "other", edit=no_world), topics, frame_ids)
    assert "no camera pose" in message
    assert "fixed_color_optical_frame's tree ends at fixed_link" in message
    assert f"the link {frame_ids.world} -> fixed_link (or one above it) is missing" in message


def test_empty_bag_has_no_frames(tmp_path, good_bag, topics, frame_ids):
    bag = _rewrite(good_bag, tmp_path / "empty", edit=lambda t, m: None)
    assert set(bag_topics(bag)) == set(bag_topics(good_bag))
    message = _read_error(bag, topics, frame_ids)
    assert "no frames" in message and _topic(topics, "color") in message


def test_truncated_ros1_bag(tmp_path, topics, frame_ids):
    write_bag(tmp_path / "rec.bag", _recording(), "ros1", topics, frame_ids)
    _truncate(tmp_path / "rec.bag")
    assert "truncated or corrupt" in _read_error(tmp_path / "rec.bag", topics, frame_ids)


def test_truncated_mcap(tmp_path, topics, frame_ids):
    write_bag(tmp_path / "rec", _recording(), "ros2-mcap", topics, frame_ids)
    (mcap,) = (tmp_path / "rec").glob("*.mcap")
    _truncate(mcap)
    assert "truncated or corrupt" in _read_error(tmp_path / "rec", topics, frame_ids)
    assert "truncated or corrupt" in _read_error(mcap, topics, frame_ids)


def test_garbage_sqlite_database(tmp_path, good_bag, topics, frame_ids):
    bag = tmp_path / "garbage"
    shutil.copytree(good_bag, bag)
    (db3,) = bag.glob("*.db3")
    data = bytearray(db3.read_bytes())
    data[100:4000] = np.random.default_rng(1).integers(0, 256, 3900, dtype=np.uint8).tobytes()
    db3.write_bytes(bytes(data))
    assert "truncated or corrupt" in _read_error(bag, topics, frame_ids)


@pytest.mark.parametrize(
    "fmt, renamed, kind",
    [
        ("ros2", "rec.bag", "ROS2 sqlite3 bag"),
        ("ros1", "rec.db3", "ROS1 bag"),
        ("ros2-mcap", "rec.db3", "ROS2 MCAP bag"),
    ],
)
def test_a_bag_renamed_to_another_kinds_suffix_is_named_for_what_it_is(tmp_path, topics, frame_ids, fmt, renamed, kind):
    # `perceive x.bag` on a .db3 renamed .bag had called it "truncated or corrupt"
    out = tmp_path / ("rec.bag" if fmt == "ros1" else "rec")
    write_bag(out, _recording(), fmt, topics, frame_ids)
    (written,) = [out] if fmt == "ros1" else [p for p in out.iterdir() if p.suffix in (".db3", ".mcap")]
    moved = written.rename(tmp_path / ("moved_" + renamed))
    message = _read_error(moved, topics, frame_ids)
    assert f"this is a {kind}" in message and "rename it" in message and "corrupt" not in message


def test_nonexistent_path(tmp_path, topics, frame_ids):
    assert "no such file" in _read_error(tmp_path / "missing.bag", topics, frame_ids)
    with pytest.raises(BagError, match="no such file"):
        bag_topics(tmp_path / "missing")


@pytest.mark.parametrize(
    "name,content", [("notes.txt", b"hello"), ("junk.bag", os.urandom(4096)), ("junk.db3", b"not sqlite" * 100)]
)
def test_not_a_bag(tmp_path, topics, frame_ids, name, content):
    (tmp_path / name).write_bytes(content)
    message = _read_error(tmp_path / name, topics, frame_ids)
    assert "not a bag" in message or "truncated or corrupt" in message


def test_directory_without_metadata_is_not_a_bag(tmp_path, topics, frame_ids):
    assert "not a bag" in _read_error(tmp_path, topics, frame_ids)


def test_no_warnings_on_a_clean_read(good_bag, topics, frame_ids):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_bag(good_bag, topics, frame_ids)


def test_frames_sharing_a_stamp_are_refused(tmp_path, topics, frame_ids):
    _, fixed = _recording().frames
    twin = dataclasses.replace(fixed, rgb=fixed.rgb[::-1].copy())
    with pytest.raises(BagError, match=f"two frames of camera fixed share stamp {fixed.stamp_ns}"):
        write_bag(tmp_path / "rec", Recording([fixed, twin]), "ros2", topics, frame_ids)
