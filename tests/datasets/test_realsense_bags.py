"""Recordings as realsense-ros and a real robot leave them, written here by an independent writer
(Foxglove's `mcap` + `mcap-ros2-support`, with its own CDR encoder; ROS1 through rosbags' raw
writer), each perceived to the same scene as the project's own bag of the same frame or refused
with the promised message; the TF tree, calibration files and depth registration on
hand-worked cases; and every bag we write checked as ROS 2 Humble's rosbag2 and `mcap` read it.
"""

from __future__ import annotations

import dataclasses
import math
import sqlite3
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag1 import Writer as Writer1
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from scipy.spatial.transform import Rotation

from shelfpick.cell import world_from_base
from shelfpick.cli.common import with_detector
from shelfpick.cli.main import cli
from shelfpick.datasets import (
    BagError,
    Extrinsics,
    TfLookupError,
    TfTree,
    load_extrinsics,
    read_bag,
    register_depth,
    write_bag,
)
from shelfpick.datasets.bag_formats import BAG_FORMATS, ROS_DISTROS
from shelfpick.errors import InputError
from shelfpick.frame import Frame, Intrinsics, Recording
from shelfpick.scene_io import load_scene
from tests.realsense_writer import (
    OPTICAL_Q,
    PLUMB_BOB,
    STAMP,
    McapBag,
    camera_tree,
    matrix,
    rot_z,
    world_from_link,
    write_realsense,
)

# ---------------------------------------------------------------------------------------------
# The TF tree, hand-worked


def test_a_chain_is_composed_link_by_link():
    tree = TfTree(tolerance_ns=0)
    tree.add("world", "a", 0, matrix((1.0, 0.0, 0.0)), static=True)
    tree.add("a", "b", 0, rot_z(90), static=True)
    tree.add("b", "c", 0, matrix((1.0, 0.0, 0.0)), static=True)
    pose = tree.pose("world", "c", 123)
    # c sits 1 m along b's x, which is a's y: (1, 1, 0), turned 90 degrees
    np.testing.assert_allclose(pose.matrix, rot_z(90, (1.0, 1.0, 0.0)), atol=1e-12)
    assert pose.static
    np.testing.assert_allclose(tree.pose("c", "world", 0).matrix, np.linalg.inv(pose.matrix), atol=1e-12)


def test_a_moving_link_is_interpolated_at_the_stamp_and_held_only_briefly():
    tree = TfTree(tolerance_ns=5)
    tree.add("world", "base", 0, matrix((0.0, 0.0, 1.0)), static=True)
    tree.add("base", "hand", 100, rot_z(0, (0.0, 0.0, 0.0)), static=False)
    tree.add("base", "hand", 200, rot_z(90, (1.0, 0.0, 0.0)), static=False)
    half = tree.pose("world", "hand", 150)
    assert not half.static
    # screw interpolation of a 90 degree turn with a 1 m move: half the turn, and halfway along the
    # screw's arc, which for this motion is the chord midpoint rotated by the screw: x, y = 0.5, -0.5 + ...
    assert Rotation.from_matrix(half.matrix[:3, :3]).as_euler("xyz", degrees=True)[2] == pytest.approx(45)
    assert half.matrix[2, 3] == pytest.approx(1.0)
    np.testing.assert_allclose(tree.pose("world", "hand", 203).matrix, tree.pose("world", "hand", 200).matrix)
    with pytest.raises(TfLookupError, match=r"base -> hand on /tf has no sample near .* \(it covers"):
        tree.pose("world", "hand", 300)


def test_pure_translation_is_interpolated_linearly():
    tree = TfTree(tolerance_ns=0)
    tree.add("base", "hand", 0, matrix((0.0, 0.0, 0.0)), static=False)
    tree.add("base", "hand", 40, matrix((0.4, -0.8, 0.2)), static=False)
    np.testing.assert_allclose(tree.pose("base", "hand", 10).matrix[:3, 3], [0.1, -0.2, 0.05], atol=1e-12)


def test_the_missing_link_is_named():
    tree = TfTree(tolerance_ns=0)
    tree.add("camera_link", "camera_color_frame", 0, np.eye(4), static=True)
    tree.add("camera_color_frame", "camera_color_optical_frame", 0, matrix(quaternion=OPTICAL_Q), static=True)
    tree.add("world", "base_link", 0, np.eye(4), static=True)
    with pytest.raises(TfLookupError) as info:
        tree.pose("world", "camera_color_optical_frame", 0)
    assert str(info.value) == (
        "no transform world -> camera_color_optical_frame: camera_color_optical_frame's tree ends at "
        "camera_link and world's at world; the link world -> camera_link (or one above it) is missing"
    )
    with pytest.raises(TfLookupError, match="no transform names elsewhere"):
        tree.pose("world", "elsewhere", 0)


def test_a_frame_with_two_parents_is_refused():
    tree = TfTree(tolerance_ns=0)
    tree.add("world", "camera_link", 0, np.eye(4), static=True)
    with pytest.raises(BagError, match="camera_link has two parents, world and base_link"):
        tree.add("base_link", "camera_link", 0, np.eye(4), static=True)


# ---------------------------------------------------------------------------------------------
# Calibration files


def _handeye_yaml(path: Path, parent: str, child: str, m: np.ndarray, eye_on_hand: bool = False) -> Path:
    qx, qy, qz, qw = Rotation.from_matrix(m[:3, :3]).as_quat()
    x, y, z = m[:3, 3]
    role = "robot_effector_frame" if eye_on_hand else "robot_base_frame"
    data = {
        "parameters": {
            "eye_on_hand": eye_on_hand,
            role: parent,
            "tracking_base_frame": child,
            "tracking_marker_frame": "marker",
            "namespace": "/shelf_eye_on_base/",
            "move_group": "panda_arm",
        },
        "transformation": {
            k: float(v) for k, v in zip(("x", "y", "z", "qx", "qy", "qz", "qw"), (x, y, z, qx, qy, qz, qw))
        },
    }
    path.write_text(yaml.safe_dump(data))
    return path


def test_an_easy_handeye_file_is_read(tmp_path):
    m = rot_z(30, (0.1, -0.4, 0.5))
    got = load_extrinsics(_handeye_yaml(tmp_path / "c.yaml", "base_link", "camera_link", m))
    assert (got.parent, got.child) == ("base_link", "camera_link")
    np.testing.assert_allclose(got.parent_from_child, m, atol=1e-12)
    hand = load_extrinsics(_handeye_yaml(tmp_path / "h.yaml", "panda_hand", "camera_link", m, eye_on_hand=True))
    assert hand.parent == "panda_hand"


@pytest.mark.parametrize(
    "text,needle",
    [
        (
            "parameters: {tracking_base_frame: camera_link}\ntransformation: {x: 0, y: 0, z: 0, qx: 0, qy: 0, qz: 0, qw: 1}",
            "robot_base_frame is needed",
        ),
        (
            "parameters: {robot_base_frame: b, tracking_base_frame: c}\ntransformation: {x: 0, y: 0, z: 0, qx: 0, qy: 0, qz: 0}",
            "transformation.qw",
        ),
        (
            "parameters: {robot_base_frame: b, tracking_base_frame: c}\ntransformation: {x: 0, y: 0, z: 0, qx: 0, qy: 0, qz: 0, qw: 0}",
            "quaternion is zero",
        ),
        ("[1, 2", "not YAML"),
    ],
)
def test_a_bad_calibration_file_names_the_field(tmp_path, text, needle):
    (tmp_path / "c.yaml").write_text(text)
    with pytest.raises(InputError, match=needle) as info:
        load_extrinsics(tmp_path / "c.yaml")
    assert str(tmp_path / "c.yaml") in str(info.value)


# ---------------------------------------------------------------------------------------------
# Depth registration, hand-worked


def test_registration_shifts_depth_by_the_parallax_of_the_baseline():
    # a wall 1 m ahead seen by a depth camera 20 mm to the colour camera's left, with a focal
    # length half colour's: a depth pixel at the depth image's centre lands fx_c * 0.02 / 1 = 2 px
    # right of colour's centre
    kc = Intrinsics(40, 30, 100.0, 100.0, 20.0, 15.0)
    kd = Intrinsics(40, 30, 50.0, 50.0, 20.0, 15.0)
    depth = np.zeros((30, 40), np.uint16)
    depth[15, 20] = 1000
    color_from_depth = matrix((0.02, 0.0, 0.0))
    out = register_depth(depth, kd, kc, color_from_depth)
    assert list(zip(*np.nonzero(out))) == [(15, 22)] and out[15, 22] == 1000
    # the nearer of two points landing on one colour pixel wins
    depth[15, 21] = 500  # 0.01 m right at 0.5 m: u = 20 + 100 * (0.01 + 0.02) / 0.5 = 26
    depth[15, 20] = 1000
    out = register_depth(depth, kd, kc, color_from_depth)
    assert out[15, 26] == 500 and out[15, 22] == 1000


# ---------------------------------------------------------------------------------------------
# Recordings from an independent writer, perceived


@pytest.fixture(scope="module")
def geometric(config):
    return with_detector(config, "geometric")


@pytest.fixture(scope="module")
def shot(geometric):
    """The project's own frame of a small scene (fixed camera), and the scene it perceives to."""
    from shelfpick.datasets.generator import generate_scene
    from shelfpick.execution.recording import record_scene
    from shelfpick.perception.perceive import perceive

    scene = generate_scene(3, 1, geometric)
    (frame,) = record_scene(scene, geometric, ["fixed"], 0).recording.frames
    frame = dataclasses.replace(frame, stamp_ns=STAMP)
    return frame, perceive(frame, geometric).scene


def _assert_same_scene(got, want, tol: float = 1e-3) -> None:
    assert len(got.objects) == len(want.objects)
    for o in want.objects:
        q = min(got.objects, key=lambda p: math.hypot(p.x - o.x, p.y - o.y))
        assert q.shape == o.shape
        assert math.hypot(q.x - o.x, q.y - o.y) < tol, (o, q)
        for a, b in zip(_dims(q), _dims(o)):
            assert abs(a - b) < tol, (o, q)


def _dims(o) -> list[float]:
    return [float(v) for v in (o.size or ())] + [float(v) for v in (o.radius, o.height) if v is not None]


def _perceived(path: Path, config, **kwargs):
    from shelfpick.perception.perceive import perceive

    (frame,) = read_bag(
        path, config.perception.topics, config.camera.frame_ids, robot=config.cell.robot, **kwargs
    ).frames
    return frame, perceive(frame, config).scene


def test_the_projects_own_bag_perceives_to_the_frames_scene(tmp_path, shot, geometric):
    frame, want = shot
    write_bag(tmp_path / "own", Recording([frame]), "ros2", geometric.perception.topics, geometric.camera.frame_ids)
    got_frame, got = _perceived(tmp_path / "own", geometric)
    np.testing.assert_allclose(got_frame.world_from_camera, frame.world_from_camera, atol=1e-9)
    _assert_same_scene(got, want, tol=1e-9)


def test_a_realsense_tree_under_world_and_base_link(tmp_path, shot, geometric):
    frame, want = shot
    world_from_base = rot_z(90, (0.0, -0.3, 0.0))
    chain = [
        ("world", "base_link", world_from_base),
        ("base_link", "camera_link", np.linalg.inv(world_from_base) @ world_from_link(frame)),
    ]
    path = write_realsense(tmp_path / "rs.mcap", frame, world_chain=chain)
    got_frame, got = _perceived(path, geometric)
    np.testing.assert_allclose(got_frame.world_from_camera, frame.world_from_camera, atol=1e-9)
    assert (got_frame.camera, got_frame.camera_name) == ("fixed", "camera")
    _assert_same_scene(got, want)


def test_only_the_cameras_tree_plus_extrinsics_through_the_cli(tmp_path, shot, geometric):
    frame, want = shot
    path = write_realsense(tmp_path / "rs_tree.mcap", frame, world_chain=None)
    base_from_link = np.linalg.inv(world_from_base(geometric.cell.robot))
    calib = _handeye_yaml(tmp_path / "calib.yaml", "base_link", "camera_link", base_from_link @ world_from_link(frame))
    config_file = tmp_path / "geometric.yaml"
    config_file.write_text("perception: {detector: geometric}\n")
    run = CliRunner().invoke

    refused = run(cli, ["perceive", str(path), "--out", str(tmp_path / "x.json"), "--config", str(config_file)])
    assert refused.exit_code == 2
    assert "the link world -> camera_link (or one above it) is missing" in refused.output
    assert refused.output.count(str(path)) == 1  # the path once, not repeated by each layer

    ok = run(
        cli,
        [
            "perceive",
            str(path),
            "--extrinsics",
            str(calib),
            "--out",
            str(tmp_path / "seen.json"),
            "--config",
            str(config_file),
        ],
    )
    assert ok.exit_code == 0, ok.output
    _assert_same_scene(load_scene(tmp_path / "seen.json"), want)


def test_cell_show_poses_a_calibrated_camera_through_the_cells_robot_base(tmp_path, shot, geometric):
    """`cell show --extrinsics`: the camera hangs on the robot base, which stands where the cell
    says; a base declared 2 cm further in and 1 cm higher moves the whole cloud so."""
    import json

    frame, _ = shot
    path = write_realsense(tmp_path / "rs_tree.mcap", frame, world_chain=None)
    base_from_link = np.linalg.inv(world_from_base(geometric.cell.robot))
    calib = _handeye_yaml(tmp_path / "calib.yaml", "base_link", "camera_link", base_from_link @ world_from_link(frame))
    cells = {"right": geometric.cell.to_data()}
    cells["moved"] = cells["right"] | {"robot": cells["right"]["robot"] | {"base": [0.0, -0.28], "height": 0.01}}
    seen = {}
    for name, data in cells.items():
        (tmp_path / f"{name}.yaml").write_text(yaml.safe_dump(data))
        args = [
            "cell",
            "show",
            str(tmp_path / f"{name}.yaml"),
            "--bag",
            str(path),
            "--extrinsics",
            str(calib),
            "--json",
        ]
        r = CliRunner().invoke(cli, args)
        assert r.exit_code == 0, r.output
        (camera,) = json.loads(r.stdout)["cameras"]
        seen[name] = {s["surface"]: s["offset"] for s in camera["surfaces"]}
    assert abs(seen["right"]["board"]) < 0.003 and abs(seen["right"]["back wall"]) < 0.003
    assert seen["moved"]["board"] == pytest.approx(seen["right"]["board"] + 0.01, abs=0.002)
    assert seen["moved"]["back wall"] == pytest.approx(seen["right"]["back wall"] + 0.02, abs=0.002)


def test_unaligned_depth_is_registered_with_the_tf_transform(tmp_path, shot, geometric):
    frame, want = shot
    chain = [("world", "camera_link", world_from_link(frame))]
    path = write_realsense(tmp_path / "raw.mcap", frame, world_chain=chain, depth="raw_tf")
    got_frame, got = _perceived(path, geometric)
    # most colour pixels get their depth back to the millimetre rounding of the two warps; the
    # rest are the warps' rounding at edges and the depth imager's shadow
    both = (got_frame.depth_mm > 0) & (frame.depth_mm > 0)
    close = np.abs(got_frame.depth_mm.astype(int) - frame.depth_mm.astype(int)) <= 2
    assert both.sum() > 0.5 * (frame.depth_mm > 0).sum()  # the depth imager's narrower view covers the rest
    assert close[both].mean() > 0.95
    _assert_same_scene(got, want)


def test_unaligned_depth_is_registered_with_the_wrappers_extrinsics_topic(tmp_path, shot, geometric):
    frame, want = shot
    chain = [("world", "camera_link", world_from_link(frame))]
    path = write_realsense(tmp_path / "raw_topic.mcap", frame, world_chain=chain, depth="raw_topic")
    _, got = _perceived(path, geometric)
    _assert_same_scene(got, want)


def test_unaligned_depth_without_a_transform_is_refused(tmp_path, shot, geometric):
    frame, _ = shot
    chain = [("world", "camera_link", world_from_link(frame))]
    path = write_realsense(tmp_path / "raw_none.mcap", frame, world_chain=chain, depth="raw_topic")
    # the same bag without its extrinsics topic: nothing says where the depth imager is
    stripped = tmp_path / "stripped.mcap"
    _copy_mcap(path, stripped, drop=lambda topic: topic.endswith("extrinsics/depth_to_color"))
    with pytest.raises(BagError) as info:
        _perceived(stripped, geometric)
    message = str(info.value)
    assert "depth on /camera/camera/depth/image_rect_raw is not aligned to colour" in message
    assert "camera_depth_optical_frame" in message and "camera_color_optical_frame" in message
    assert f"fx {frame.intrinsics.fx * 1.25:g}" in message and f"fx {frame.intrinsics.fx:g}" in message


def _copy_mcap(src: Path, dst: Path, drop) -> None:
    out = McapBag(dst)
    with open(src, "rb") as fh:
        for schema, channel, message, decoded in make_reader(
            fh, decoder_factories=[DecoderFactory()]
        ).iter_decoded_messages():
            if not drop(channel.topic):
                out.put(channel.topic, schema.name, _as_dict(decoded), message.log_time)
    out.close()


def _as_dict(msg):
    if hasattr(msg, "__slots__"):
        return {k: _as_dict(getattr(msg, k)) for k in msg.__slots__}
    if isinstance(msg, list):
        return [_as_dict(m) for m in msg]
    return msg


def test_distorted_colour_is_undistorted(tmp_path, shot, geometric):
    frame, want = shot
    chain = [("world", "camera_link", world_from_link(frame))]
    path = write_realsense(tmp_path / "distorted.mcap", frame, world_chain=chain, depth="raw_tf", distortion=PLUMB_BOB)
    got_frame, got = _perceived(path, geometric)
    inner = (slice(40, -40), slice(40, -40))  # the border is what the lens bent out of view
    diff = np.abs(got_frame.rgb[inner].astype(int) - frame.rgb[inner].astype(int))
    assert np.median(diff) <= 2  # resampled twice (distorted, then undistorted): a blur, no shift
    _assert_same_scene(got, want)


def test_a_wrist_camera_posed_by_the_arms_tf(tmp_path, shot, geometric):
    frame, want = shot
    ids = geometric.camera.frame_ids.model_copy(update={"base": "panda_link0"})
    config = geometric.model_copy(update={"camera": geometric.camera.model_copy(update={"frame_ids": ids})})
    # an arm of two moving links, sampled 10 ms either side of the image; panda_hand -> camera_link
    # is the eye-in-hand calibration, on /tf_static
    base = world_from_base(config.cell.robot)
    link1 = rot_z(20, (0.0, 0.0, 0.333))
    hand_at = rot_z(-35, (0.3, 0.1, 0.2))
    hand_from_camera = np.linalg.inv(link1 @ hand_at) @ np.linalg.inv(base) @ world_from_link(frame)
    step = np.array([0.004, 0.0, 0.0])  # the hand moving 0.4 mm/ms along panda_link1's x
    moving = [
        ("panda_link0", "panda_link1", [(STAMP - 10**7, link1), (STAMP + 10**7, link1)]),
        (
            "panda_link1",
            "panda_hand",
            [(STAMP - 10**7, _shift(hand_at, -step)), (STAMP + 10**7, _shift(hand_at, step))],
        ),
    ]
    path = write_realsense(
        tmp_path / "wrist.mcap", frame, world_chain=[("panda_hand", "camera_link", hand_from_camera)], moving=moving
    )
    got_frame, got = _perceived(path, config)
    assert got_frame.camera == "wrist"
    np.testing.assert_allclose(got_frame.world_from_camera, frame.world_from_camera, atol=1e-9)
    _assert_same_scene(got, want)


def _shift(m: np.ndarray, by: np.ndarray) -> np.ndarray:
    out = m.copy()
    out[:3, 3] += by
    return out


def test_a_ros1_realsense_bag(tmp_path, shot, geometric):
    """ROS1's wrapper layout (/camera/..., tf2_msgs on /tf_static, latched), through rosbags' raw writer."""
    frame, want = shot
    store = get_typestore(Stores.ROS1_NOETIC)
    store.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
    T, k = store.types, frame.intrinsics

    def header(fid):
        return T["std_msgs/msg/Header"](0, T["builtin_interfaces/msg/Time"](*divmod(STAMP, 10**9)), fid)

    def info(fid):
        roi = T["sensor_msgs/msg/RegionOfInterest"](0, 0, 0, 0, False)
        p = np.array([k.fx, 0, k.cx, 0, 0, k.fy, k.cy, 0, 0, 0, 1, 0], float)
        return T["sensor_msgs/msg/CameraInfo"](
            header(fid), k.height, k.width, "plumb_bob", np.zeros(5), k.k.ravel(), np.eye(3).ravel(), p, 0, 0, roi
        )

    def image(fid, px, enc):
        data = np.frombuffer(np.ascontiguousarray(px).tobytes(), np.uint8)
        return T["sensor_msgs/msg/Image"](header(fid), px.shape[0], px.shape[1], enc, 0, data.size // px.shape[0], data)

    def tf(parent, child, m):
        qx, qy, qz, qw = Rotation.from_matrix(m[:3, :3]).as_quat()
        g = T["geometry_msgs/msg/Transform"](
            T["geometry_msgs/msg/Vector3"](*m[:3, 3]), T["geometry_msgs/msg/Quaternion"](qx, qy, qz, qw)
        )
        return T["geometry_msgs/msg/TransformStamped"](header(parent), child, g)

    optical = "camera_color_optical_frame"
    chain = [*camera_tree(), ("world", "camera_link", world_from_link(frame))]
    msgs = [
        ("/tf_static", T["tf2_msgs/msg/TFMessage"]([tf(p, c, m) for p, c, m in chain]), True),
        ("/camera/color/image_raw", image(optical, frame.rgb, "rgb8"), False),
        ("/camera/color/camera_info", info(optical), False),
        ("/camera/aligned_depth_to_color/image_raw", image(optical, frame.depth_mm, "16UC1"), False),
        ("/camera/aligned_depth_to_color/camera_info", info(optical), False),
    ]
    with Writer1(tmp_path / "rs.bag") as writer:
        for topic, msg, latched in msgs:
            kind = msg.__msgtype__
            msgdef, md5 = store.generate_msgdef(kind)
            conn = writer.add_connection(topic, kind, msgdef=msgdef, md5sum=md5, latching=1 if latched else None)
            writer.write(conn, STAMP, store.serialize_ros1(msg, kind))
    got_frame, got = _perceived(tmp_path / "rs.bag", geometric)
    assert got_frame.camera == "fixed"
    _assert_same_scene(got, want)


# ---------------------------------------------------------------------------------------------
# What we write, as rosbag2 Humble and mcap read it


def _humble_metadata(path: Path) -> dict:
    """metadata.yaml read by rosbag2 Humble's rules: a version it knows (<= 8), and each topic's
    offered_qos_profiles a YAML string (Humble decodes the node as a string, then parses it)."""
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] <= 8
    for entry in info["topics_with_message_count"]:
        qos = entry["topic_metadata"]["offered_qos_profiles"]
        assert isinstance(qos, str)
        for profile in yaml.safe_load(qos):
            assert {"history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness"} <= set(
                profile
            )
            assert set(profile["deadline"]) == {"sec", "nsec"}
    return info


@pytest.fixture(scope="module")
def written(tmp_path_factory, config):
    """A fixed, a second tripod and a wrist frame, written in every ROS 2 format for every distro."""
    rng = np.random.default_rng(3)
    k = Intrinsics(16, 12, 14.0, 14.0, 7.5, 5.5)

    def frame(name, kind, stamp, yaw):
        rgb = rng.integers(0, 256, (12, 16, 3), dtype=np.uint8)
        return Frame(
            rgb, rng.integers(300, 900, (12, 16), dtype=np.uint16), k, rot_z(yaw, (0.1, -0.3, 0.4)), stamp, kind, name
        )

    rec = Recording(
        [
            frame("fixed", "fixed", STAMP, 10),
            frame("fixed_right", "fixed", STAMP + 1, -10),
            frame("wrist", "wrist", STAMP + 2, 40),
        ],
        "{}",
    )
    root, bags = tmp_path_factory.mktemp("written"), {}
    for fmt, spec in BAG_FORMATS.items():
        for distro in [None] if spec.ros1 else ROS_DISTROS:
            path = root / f"{fmt}-{distro}{spec.suffix}"
            write_bag(
                path,
                rec,
                fmt,
                config.perception.topics,
                config.camera.frame_ids,
                **({"ros_distro": distro} if distro else {}),
            )
            bags[(fmt, distro)] = path
    return rec, bags


def test_every_ros2_bag_we_write_for_humble_parses_as_humble_does(written):
    _, bags = written
    for (fmt, distro), path in bags.items():
        if distro == "humble":
            info = _humble_metadata(path)
            assert info["ros_distro"] == "humble"
            qos = {
                e["topic_metadata"]["name"]: yaml.safe_load(e["topic_metadata"]["offered_qos_profiles"])[0]
                for e in info["topics_with_message_count"]
            }
            assert qos["/tf_static"]["durability"] == 1 and qos["/fixed/fixed/color/image_raw"]["durability"] == 2
            assert qos["/fixed/fixed/color/image_raw"]["reliability"] == 1
        if fmt == "ros2" and distro:
            (db3,) = path.glob("*.db3")
            with sqlite3.connect(db3) as db:
                assert db.execute("select ros_distro from schema").fetchone() == (distro,)


def test_a_jazzy_bag_has_version_9_and_its_name(written):
    _, bags = written
    info = yaml.safe_load((bags[("ros2", "jazzy")] / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["ros_distro"] == "jazzy"
    assert isinstance(info["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"], list)


@pytest.mark.parametrize("distro", list(ROS_DISTROS))
def test_every_mcap_bag_we_write_reads_back_with_mcap(written, distro):
    rec, bags = written
    (path,) = bags[("ros2-mcap", distro)].glob("*.mcap")
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        decoded = list(reader.iter_decoded_messages())
        summary = reader.get_summary()
    assert header.profile == "ros2"
    for channel in summary.channels.values():
        assert channel.message_encoding == "cdr"
        assert ("topic_type_hash" in channel.metadata) == ROS_DISTROS[distro].mcap_type_hash
        if "topic_type_hash" in channel.metadata:
            assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
        assert isinstance(channel.metadata["offered_qos_profiles"], str)
    by_topic = {}
    for _, channel, _, msg in decoded:
        by_topic.setdefault(channel.topic, []).append(msg)
    # three cameras, each in its own namespace and frames
    for f in rec.frames:
        (image,) = by_topic[f"/{f.camera_name}/{f.camera_name}/color/image_raw"]
        assert image.header.frame_id == f"{f.camera_name}_color_optical_frame"
        assert bytes(image.data) == f.rgb.tobytes()
    (static,) = by_topic["/tf_static"]
    roots = {(t.header.frame_id, t.child_frame_id) for t in static.transforms if t.header.frame_id == "world"}
    assert roots == {("world", "fixed_link"), ("world", "fixed_right_link")}
    assert [(t.header.frame_id, t.child_frame_id) for m in by_topic["/tf"] for t in m.transforms] == [
        ("world", "wrist_link")
    ]


def test_what_we_write_reads_back_as_written(written, config):
    rec, bags = written
    for path in bags.values():
        got = read_bag(path, config.perception.topics, config.camera.frame_ids)
        assert [(f.camera_name, f.camera) for f in got.frames] == [(f.camera_name, f.camera) for f in rec.frames]
        for a, b in zip(got.frames, rec.frames):
            np.testing.assert_allclose(a.world_from_camera, b.world_from_camera, atol=1e-9)
            np.testing.assert_array_equal(a.depth_mm, b.depth_mm)


def test_an_unknown_distro_is_refused(tmp_path, written, config):
    rec, _ = written
    with pytest.raises(BagError, match="unknown ROS distribution 'iron'; expected one of humble, jazzy"):
        write_bag(tmp_path / "x", rec, "ros2", config.perception.topics, config.camera.frame_ids, ros_distro="iron")


def test_the_extrinsics_dataclass_is_public():
    assert Extrinsics("a", "b", np.eye(4)).parent == "a"


def test_perceiving_one_bag_twice_writes_the_same_bytes(tmp_path, shot, geometric):
    from shelfpick.perception.perceive import perceive
    from shelfpick.scene_io import save_scene

    frame, _ = shot
    for name in ("a.json", "b.json"):
        save_scene(perceive(frame, geometric).scene, tmp_path / name)
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()
