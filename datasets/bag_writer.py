"""Writing RGB-D recordings as ROS bags laid out as realsense-ros and `ros2 bag record` lay them.

Why bags: a recording made by the simulated camera and one made by a real D435i on a robot must
reach perception through the same door, so the simulator writes what a recording of the wrapper
would hold, and perception reads only bags.

Each camera (a frame's `camera_name`, else its kind) is its own wrapper instance (bag_layout.py):
- `<ns>/color/image_raw` sensor_msgs/Image rgb8 and `<ns>/color/camera_info` (plumb_bob, zero
  distortion), in `<name>_color_optical_frame`;
- `<ns>/aligned_depth_to_color/image_raw` 16UC1 mm and its camera_info (colour's intrinsics),
  in the same frame, as the wrapper's `align_depth` publishes them;
- on /tf_static, the camera's own tree: `<name>_link` -> `_color_frame` -> `_color_optical_frame`,
  `_link` -> `_depth_frame` -> `_depth_optical_frame`, `_link` -> `_aligned_depth_to_color_frame`;
- world -> `<name>_link`: once on /tf_static for a fixed camera, at every frame on /tf for the wrist.
The ground-truth scene, if any, is one std_msgs/String on `topics.ground_truth`.

ROS 2 bags are written for a release (`ros_distro`): its metadata version, QoS profiles as
`ros2 bag record` stores them, its name in the metadata (bag_storage.py).
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import tempfile
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from itertools import pairwise
from pathlib import Path

import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from shelfpick.config import FrameIds, TopicsConfig
from shelfpick.datasets.bag_common import (
    CAMERA_INFO,
    IMAGE,
    NS_PER_S,
    STRING,
    TF_MESSAGE,
    TF_MESSAGE_MSG,
    BagError,
    check_rigid,
    split_stamp,
    tf_from_matrix,
)
from shelfpick.datasets.bag_formats import (
    BAG_FORMAT_NAMES,
    BAG_FORMATS,
    DEFAULT_ROS_DISTRO,
    ROS1_SUFFIX,
    ROS_DISTRO_NAMES,
    ROS_DISTROS,
)
from shelfpick.datasets.bag_layout import IMAGE_QOS, OPTICAL_IN_BODY, STATIC_QOS, CameraNames, camera_names
from shelfpick.datasets.bag_storage import open_ros2_writer
from shelfpick.frame import Frame, Intrinsics, Recording

__all__ = ["write_bag"]

WRITE_COLOR_ENCODING = "rgb8"
WRITE_DEPTH_ENCODING = "16UC1"
RGB_CHANNELS = 3
DEPTH_BYTES = 2
DISTORTION_MODEL = "plumb_bob"
PLUMB_BOB_COEFFS = 5
KINDS = ("fixed", "wrist")

# Header.seq exists only in ROS1; a field the target typestore lacks is dropped only if listed here.
_VERSION_SPECIFIC_FIELDS = frozenset({"seq"})


class _Sink:
    """One bag being written, hiding what differs between ROS1 and ROS2 (serialiser, Header.seq,
    CameraInfo field case, latching and QoS)."""

    def __init__(self, writer: Writer1 | Writer2, typestore: Typestore, ros1: bool):
        self.writer = writer
        self.typestore = typestore
        self.ros1 = ros1
        self.connections: dict[str, object] = {}
        self.seq: Counter[str] = Counter()

    def make(self, typename: str, **values: object) -> object:
        """A message of this store's `typename`; field names match case-insensitively (K vs k)."""
        cls = self.typestore.types[typename]
        names = {f.name.lower(): f.name for f in dataclasses.fields(cls)}
        kwargs = {}
        for key, value in values.items():
            if key.lower() in names:
                kwargs[names[key.lower()]] = value
            elif key not in _VERSION_SPECIFIC_FIELDS:
                raise KeyError(f"{typename} has no field {key}")
        return cls(**kwargs)

    def header(self, topic: str, stamp_ns: int, frame_id: str) -> object:
        sec, nanosec = split_stamp(stamp_ns)
        stamp = self.make("builtin_interfaces/msg/Time", sec=sec, nanosec=nanosec)
        seq = self.seq[topic]
        self.seq[topic] += 1
        return self.make("std_msgs/msg/Header", seq=seq, stamp=stamp, frame_id=frame_id)

    def _connection(self, topic: str, typename: str, latched: bool) -> object:
        if topic not in self.connections:
            if self.ros1:
                conn = self.writer.add_connection(
                    topic, typename, typestore=self.typestore, latching=1 if latched else None
                )
            else:
                qos = STATIC_QOS if latched else IMAGE_QOS
                conn = self.writer.add_connection(topic, typename, typestore=self.typestore, offered_qos_profiles=[qos])
            self.connections[topic] = conn
        return self.connections[topic]

    def write(self, topic: str, stamp_ns: int, message: object, latched: bool = False) -> None:
        typename = type(message).__msgtype__  # type: ignore[attr-defined]
        serialize = self.typestore.serialize_ros1 if self.ros1 else self.typestore.serialize_cdr
        conn = self._connection(topic, typename, latched)
        self.writer.write(conn, stamp_ns, serialize(message, typename))


def _ros1_typestore() -> Typestore:
    store = get_typestore(Stores.ROS1_NOETIC)
    store.register(get_types_from_msg(TF_MESSAGE_MSG, TF_MESSAGE))
    return store


@contextmanager
def _open_sink(path: Path, fmt: str, ros_distro: str) -> Iterator[_Sink]:
    spec = BAG_FORMATS[fmt]
    if spec.ros1:
        writer: Writer1 | Writer2 = Writer1(path)
        store, ros1 = _ros1_typestore(), True
    else:
        distro = ROS_DISTROS[ros_distro]
        writer = open_ros2_writer(path, str(spec.storage), ros_distro, distro)
        store, ros1 = get_typestore(Stores[distro.typestore]), False
    with writer:
        yield _Sink(writer, store, ros1)


def _image(
    sink: _Sink, topic: str, stamp_ns: int, frame_id: str, pixels: np.ndarray, encoding: str, bytes_per_pixel: int
) -> object:
    height, width = pixels.shape[:2]
    return sink.make(
        IMAGE,
        header=sink.header(topic, stamp_ns, frame_id),
        height=height,
        width=width,
        encoding=encoding,
        is_bigendian=0,
        step=bytes_per_pixel * width,
        data=np.frombuffer(np.ascontiguousarray(pixels).tobytes(), dtype=np.uint8),
    )


def _camera_info(sink: _Sink, topic: str, stamp_ns: int, frame_id: str, k: Intrinsics) -> object:
    roi = sink.make("sensor_msgs/msg/RegionOfInterest", x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    projection = np.array([[k.fx, 0.0, k.cx, 0.0], [0.0, k.fy, k.cy, 0.0], [0.0, 0.0, 1.0, 0.0]])
    return sink.make(
        CAMERA_INFO,
        header=sink.header(topic, stamp_ns, frame_id),
        height=k.height,
        width=k.width,
        distortion_model=DISTORTION_MODEL,
        d=np.zeros(PLUMB_BOB_COEFFS),
        k=k.k.ravel(),
        r=np.eye(3).ravel(),
        p=projection.ravel(),
        binning_x=0,
        binning_y=0,
        roi=roi,
    )


def _transform(sink: _Sink, topic: str, stamp_ns: int, parent: str, child: str, matrix: np.ndarray) -> object:
    (tx, ty, tz), (qx, qy, qz, qw) = tf_from_matrix(matrix)
    translation = sink.make("geometry_msgs/msg/Vector3", x=tx, y=ty, z=tz)
    rotation = sink.make("geometry_msgs/msg/Quaternion", x=qx, y=qy, z=qz, w=qw)
    return sink.make(
        "geometry_msgs/msg/TransformStamped",
        header=sink.header(topic, stamp_ns, parent),
        child_frame_id=child,
        transform=sink.make("geometry_msgs/msg/Transform", translation=translation, rotation=rotation),
    )


def _offset(translation) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = translation
    return m


def _optical(body: np.ndarray) -> np.ndarray:
    m = body.copy()
    m[:3, :3] = body[:3, :3] @ OPTICAL_IN_BODY
    return m


def _camera_tree(names: CameraNames, frame_ids: FrameIds) -> list[tuple[str, str, np.ndarray]]:
    """(parent, child, parent_from_child) of the wrapper's static tree below `<name>_link`."""
    color = _offset(frame_ids.color_in_link)
    return [
        (names.link, names.color_frame, color),
        (names.color_frame, names.color_optical, _optical(np.eye(4))),
        (names.link, names.depth_frame, np.eye(4)),
        (names.depth_frame, names.depth_optical, _optical(np.eye(4))),
        (names.link, names.aligned_depth_frame, color),
    ]


def _link_from_optical(frame_ids: FrameIds) -> np.ndarray:
    return _offset(frame_ids.color_in_link) @ _optical(np.eye(4))


def _camera_of(frame: Frame) -> str:
    return frame.camera_name or frame.camera


def _checked_frames(recording: Recording) -> list[Frame]:
    """Frames in stamp order, refusing what a bag could not represent or we could not read back."""
    if not recording.frames:
        raise BagError("recording has no frames")
    frames = sorted(recording.frames, key=lambda f: f.stamp_ns)
    kinds: dict[str, str] = {}
    poses: dict[str, np.ndarray] = {}
    for frame in frames:
        if frame.camera not in KINDS:
            raise BagError(f"frame at stamp {frame.stamp_ns}: camera is {frame.camera!r}, expected fixed or wrist")
        name = _camera_of(frame)
        if not name or "/" in name or name != name.strip():
            raise BagError(f"frame at stamp {frame.stamp_ns}: camera_name {name!r} cannot name a ROS namespace")
        if kinds.setdefault(name, frame.camera) != frame.camera:
            raise BagError(f"camera {name} takes both fixed and wrist frames; give each mount its own camera_name")
        if not 0 <= frame.stamp_ns < (2**32) * NS_PER_S:
            raise BagError(f"frame stamp {frame.stamp_ns} ns is outside ROS time (0 .. 2^32 s)")
        check_rigid(frame.world_from_camera, frame.stamp_ns)
        if frame.camera == "fixed":
            first = poses.setdefault(name, frame.world_from_camera)
            if not np.array_equal(first, frame.world_from_camera):
                raise BagError(
                    f"fixed camera {name} moves (frame at stamp {frame.stamp_ns}): a static transform holds one pose; "
                    f"give each pose its own camera_name"
                )
    for name in kinds:
        stamps = [f.stamp_ns for f in frames if _camera_of(f) == name]
        if (dup := next((a for a, b in pairwise(stamps) if a == b), None)) is not None:
            raise BagError(f"two frames of camera {name} share stamp {dup}; images could not be told apart when read")
    return frames


def _write_frame(
    sink: _Sink, frame: Frame, names: CameraNames, tf_topic: str, world: str, link_pose: np.ndarray | None
) -> None:
    stamp, optical = frame.stamp_ns, names.color_optical
    depth_le = frame.depth_mm.astype("<u2")
    sink.write(
        names.color,
        stamp,
        _image(sink, names.color, stamp, optical, frame.rgb, WRITE_COLOR_ENCODING, RGB_CHANNELS),
    )
    sink.write(names.color_info, stamp, _camera_info(sink, names.color_info, stamp, optical, frame.intrinsics))
    sink.write(
        names.depth,
        stamp,
        _image(sink, names.depth, stamp, optical, depth_le, WRITE_DEPTH_ENCODING, DEPTH_BYTES),
    )
    sink.write(names.depth_info, stamp, _camera_info(sink, names.depth_info, stamp, optical, frame.intrinsics))
    if link_pose is not None:
        tf = _transform(sink, tf_topic, stamp, world, names.link, link_pose)
        sink.write(tf_topic, stamp, sink.make(TF_MESSAGE, transforms=[tf]))


def _write_recording(
    sink: _Sink, frames: list[Frame], ground_truth: str | None, topics: TopicsConfig, frame_ids: FrameIds
) -> None:
    first = frames[0].stamp_ns
    if ground_truth is not None:
        sink.write(topics.ground_truth, first, sink.make(STRING, data=ground_truth), latched=True)
    names = {n: camera_names(n, topics, sink.ros1) for n in dict.fromkeys(_camera_of(f) for f in frames)}
    optical_in_link = np.linalg.inv(_link_from_optical(frame_ids))
    static = []
    for name, n in names.items():
        static += [_transform(sink, topics.tf_static, first, p, c, m) for p, c, m in _camera_tree(n, frame_ids)]
        fixed = next((f for f in frames if _camera_of(f) == name and f.camera == "fixed"), None)
        if fixed is not None:
            world_from_link = fixed.world_from_camera @ optical_in_link
            static.append(_transform(sink, topics.tf_static, first, frame_ids.world, n.link, world_from_link))
    # One message with the whole static tree, as tf2's StaticTransformBroadcaster latches it.
    sink.write(topics.tf_static, first, sink.make(TF_MESSAGE, transforms=static), latched=True)
    for frame in frames:
        link_pose = None if frame.camera == "fixed" else frame.world_from_camera @ optical_in_link
        _write_frame(sink, frame, names[_camera_of(frame)], topics.tf, frame_ids.world, link_pose)


def _check_target(path: Path, fmt: str, ros_distro: str) -> None:
    if fmt not in BAG_FORMATS:
        raise BagError(f"unknown bag format {fmt!r}; expected one of {', '.join(BAG_FORMAT_NAMES)}")
    if ros_distro not in ROS_DISTROS:
        raise BagError(f"unknown ROS distribution {ros_distro!r}; expected one of {', '.join(ROS_DISTRO_NAMES)}")
    if os.path.lexists(path):
        raise BagError(f"{path}: already exists, not overwriting")
    if not path.parent.is_dir():
        raise BagError(f"{path}: directory {path.parent} does not exist")
    # Readers tell ROS1 from ROS2 by the suffix alone, so a wrong one would make an unreadable bag.
    ros1 = BAG_FORMATS[fmt].ros1
    if ros1 != (path.suffix == ROS1_SUFFIX):
        want = "must" if ros1 else "must not"
        raise BagError(f"{path}: a {fmt} bag's name {want} end in {ROS1_SUFFIX}")


@contextmanager
def _atomic_path(path: Path) -> Iterator[Path]:
    """A path to build the bag at; renamed onto `path` only once complete, so that a crash or an
    error leaves at most a hidden temporary directory, never a half bag under the real name."""
    tmpdir = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    try:
        staged = tmpdir / path.name  # same name, so a ROS2 bag's inner file names stay right
        yield staged
        if os.path.lexists(path):
            raise BagError(f"{path}: appeared while writing, not overwriting")
        os.rename(staged, path)
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)


def write_bag(
    path: str | os.PathLike,
    recording: Recording,
    fmt: str,
    topics: TopicsConfig,
    frame_ids: FrameIds,
    *,
    ros_distro: str = DEFAULT_ROS_DISTRO,
) -> None:
    """Write `recording` as a bag in `fmt`, one of `BAG_FORMATS` ("ros2": sqlite3 directory,
    "ros2-mcap": mcap directory, "ros1": a .bag file), a ROS 2 one for `ros_distro` (one of
    `ROS_DISTROS`). Refuses an existing path; writes atomically."""
    path = Path(path)
    _check_target(path, fmt, ros_distro)
    frames = _checked_frames(recording)
    try:
        with _atomic_path(path) as staged, _open_sink(staged, fmt, ros_distro) as sink:
            _write_recording(sink, frames, recording.ground_truth, topics, frame_ids)
    except BagError:
        raise
    except Exception as exc:  # rosbags' writers raise several types; none should leak as a traceback
        raise BagError(f"{path}: cannot write bag: {exc}") from exc
