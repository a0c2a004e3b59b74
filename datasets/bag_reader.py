"""Reading RGB-D recordings from ROS bags as realsense-ros and `ros2 bag record` / `rosbag record`
leave them.

Cameras are found by their topics: every namespace holding `topics.color` is one camera
(`/camera/camera/` for the ROS 2 wrapper's default, `/camera/` for ROS 1 or older bags,
`/fixed/fixed/` for one of ours), its camera_name the namespace's last part. Each colour image is
paired with the depth image and camera infos nearest in stamp, and posed by the bag's TF tree
(tf_tree.py): the colour optical frame its header names, looked up in `frame_ids.world` at its
stamp. A recording without a world frame is posed through the robot's base: `--extrinsics`
supplies base -> camera_link, or the arm's own TF (base -> ... -> hand -> camera_link) does,
and the base stands in the world where the cell says (cell.robot). A camera is "fixed" when
every link of that chain is static, "wrist" when one moves.

Depth: `topics.depth` (aligned to colour by the wrapper) when the bag has it, else
`topics.depth_raw`, registered into the colour camera (depth_registration.py) with the
depth -> colour transform from TF or the wrapper's `extrinsics/depth_to_color`. Depth in another
frame or with other intrinsics than colour, with neither, is refused: read as aligned it would
shift every object by the cameras' parallax.

Limitations: only raw images are read (no compressed image transport); the whole recording is
held in memory.
"""

from __future__ import annotations

import os
import warnings
from collections import Counter, defaultdict
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from shelfpick.cell import world_from_base
from shelfpick.config import CAMERA_TOPICS, CellRobot, FrameIds, TopicsConfig
from shelfpick.datasets import depth_registration as reg
from shelfpick.datasets.bag_common import (
    CAMERA_INFO,
    EXTRINSICS,
    EXTRINSICS_MSG,
    IMAGE,
    STAMP_TOLERANCE_NS,
    STRING,
    TF_MESSAGE_TYPES,
    BagError,
    frame_id,
    matrix_from_tf,
    stamp_of,
)
from shelfpick.datasets.bag_formats import ROS1_SUFFIX
from shelfpick.datasets.extrinsics import Extrinsics
from shelfpick.datasets.tf_tree import TfLookupError, TfTree
from shelfpick.frame import Frame, Intrinsics, Recording

__all__ = ["bag_topics", "read_bag", "world_from_base"]

ROS2_FILE_SUFFIXES = (".db3", ".mcap")
DEFAULT_CAMERA_NAME = "camera"  # realsense-ros's, for a camera whose topics have no namespace

COLOR_ENCODINGS = {"rgb8": False, "bgr8": True}  # encoding -> channels need reversing
DEPTH_ENCODINGS = ("16UC1", "mono16")
RGB_CHANNELS = 3
DEPTH_BYTES = 2
# Lens models OpenCV undistorts with the coefficients as CameraInfo lists them.
DISTORTION_MODELS = ("plumb_bob", "rational_polynomial", "brown_conrady", "")
# Intrinsics that agree to this (pixels) are the same camera.
SAME_INTRINSICS_PX = 1e-6

EXPECTED_TYPES = {
    "color": (IMAGE,),
    "depth": (IMAGE,),
    "depth_raw": (IMAGE,),
    "color_info": (CAMERA_INFO,),
    "depth_info": (CAMERA_INFO,),
    "depth_raw_info": (CAMERA_INFO,),
    "depth_to_color": (EXTRINSICS,),
    "tf": TF_MESSAGE_TYPES,
    "tf_static": TF_MESSAGE_TYPES,
    "ground_truth": (STRING,),
}


# ---------------------------------------------------------------------------------------------
# Opening


def _bag_path(path: str | os.PathLike) -> Path:
    """Refuse up front what AnyReader would reject with a less helpful message."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such file or directory")
    if path.is_dir():
        if not (path / "metadata.yaml").is_file():
            raise BagError(f"{path}: not a bag (a ROS2 bag directory has a metadata.yaml)")
    elif path.suffix not in (ROS1_SUFFIX, *ROS2_FILE_SUFFIXES):
        raise BagError(
            f"{path}: not a bag (expected a {ROS1_SUFFIX}, {', '.join(ROS2_FILE_SUFFIXES)} "
            f"file or a ROS2 bag directory)"
        )
    else:
        _check_content_matches_suffix(path)
    return path


# How each kind of bag file begins, and the suffix a reader picks its parser by.
_MAGIC = {
    b"#ROSBAG V2.0\n": (ROS1_SUFFIX, "ROS1 bag"),
    b"SQLite format 3\x00": (".db3", "ROS2 sqlite3 bag"),
    b"\x89MCAP0\r\n": (".mcap", "ROS2 MCAP bag"),
}


def _check_content_matches_suffix(path: Path) -> None:
    """A bag renamed to another kind's suffix is read by the wrong parser, which calls it corrupt;
    its first bytes say what it is, so say that instead."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(max(len(m) for m in _MAGIC))
    except OSError as exc:
        raise BagError(f"{path}: cannot read: {exc.strerror}") from None
    for magic, (suffix, kind) in _MAGIC.items():
        if head.startswith(magic) and path.suffix != suffix:
            raise BagError(f"{path}: this is a {kind}, not what its {path.suffix} name says; rename it to *{suffix}")


@contextmanager
def _rosbags_errors(path: Path, doing: str) -> Iterator[None]:
    """rosbags raises many exception types on a damaged bag (its own, sqlite3, struct, zstd, ...);
    the caller should see one BagError naming the file, not a rosbags traceback."""
    try:
        yield
    except BagError:
        raise
    except Exception as exc:
        detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise BagError(f"{path}: cannot {doing} (truncated or corrupt?): {detail}") from exc


def _typestore():
    """Humble's types (older ROS2 bags carry no message definitions; realsense-ros targets it),
    plus the wrapper's own Extrinsics message."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg(EXTRINSICS_MSG, EXTRINSICS))
    return store


@contextmanager
def _open_reader(path: Path) -> Iterator[AnyReader]:
    with _rosbags_errors(path, "open bag"):
        reader = AnyReader([path], default_typestore=_typestore())
        reader.open()
    try:
        yield reader
    finally:
        with _rosbags_errors(path, "close bag"):
            reader.close()


def _topic_types(reader: AnyReader, path: Path) -> dict[str, str]:
    with _rosbags_errors(path, "list topics"):
        return {name: info.msgtype or "<mixed types>" for name, info in reader.topics.items()}


def bag_topics(path: str | os.PathLike) -> dict[str, str]:
    """Topic -> message type of a bag, for messages and diagnostics."""
    path = _bag_path(path)
    with _open_reader(path) as reader:
        return _topic_types(reader, path)


# ---------------------------------------------------------------------------------------------
# Cameras and their topics


@dataclass(frozen=True)
class _Camera:
    """One camera's topics as found in the bag: role -> topic (depth_raw* when not aligned)."""

    name: str
    topics: dict[str, str]

    @property
    def aligned(self) -> bool:
        return "depth" in self.topics


def _check_type(path: Path, role: str, topic: str, available: dict[str, str]) -> None:
    if available[topic] not in EXPECTED_TYPES[role]:
        raise BagError(
            f"{path}: topic {topic} has type {available[topic]}, expected {' or '.join(EXPECTED_TYPES[role])}"
        )


def _camera_prefixes(topics: TopicsConfig, available: dict[str, str]) -> list[str]:
    """Namespaces holding a colour topic: "/camera/camera", "/camera", "" (topics at the root)."""
    suffix = "/" + topics.color
    return sorted(t[: -len(suffix)] for t in available if t.endswith(suffix))


def _find_cameras(path: Path, topics: TopicsConfig, available: dict[str, str]) -> list[_Camera]:
    listing = ", ".join(sorted(available)) or "none"
    prefixes = _camera_prefixes(topics, available)
    if not prefixes:
        raise BagError(
            f"{path}: required topic {topics.color} is missing (looked for /<camera_name>/<camera_name>/"
            f"{topics.color} and /<camera_name>/{topics.color}); the bag has: {listing}"
        )
    cameras = []
    for prefix in prefixes:
        found = {role: f"{prefix}/{getattr(topics, role)}" for role in CAMERA_TOPICS}
        present = {role: t for role, t in found.items() if t in available}
        for role, topic in present.items():
            _check_type(path, role, topic, available)
        if "color_info" not in present:
            raise BagError(f"{path}: required topic {found['color_info']} is missing; the bag has: {listing}")
        pairs = [("depth", "depth_info"), ("depth_raw", "depth_raw_info")]
        depth = next(((d, i) for d, i in pairs if d in present and i in present), None)
        if depth is None:
            raise BagError(
                f"{path}: required topic {found['depth']} and {found['depth_info']} "
                f"(or {found['depth_raw']} and {found['depth_raw_info']}) are missing; the bag has: {listing}"
            )
        roles = {"color": present["color"], "color_info": present["color_info"]}
        roles |= {r: present[r] for r in depth}
        if "depth_to_color" in present:
            roles["depth_to_color"] = present["depth_to_color"]
        name = prefix.rsplit("/", 1)[-1] or DEFAULT_CAMERA_NAME
        cameras.append(_Camera(name, roles))
    return cameras


def _shared_topics(path: Path, topics: TopicsConfig, available: dict[str, str]) -> dict[str, str]:
    shared = {}
    for role in ("tf", "tf_static", "ground_truth"):
        topic = getattr(topics, role)
        if topic in available:
            _check_type(path, role, topic, available)
            shared[role] = topic
    if "tf" not in shared and "tf_static" not in shared:
        listing = ", ".join(sorted(available)) or "none"
        raise BagError(
            f"{path}: no camera pose: neither {topics.tf} nor {topics.tf_static} is in the bag; the bag has: {listing}"
        )
    return shared


# ---------------------------------------------------------------------------------------------
# Decoding


@dataclass(frozen=True)
class _Image:
    stamp: int
    frame: str
    pixels: np.ndarray

    @property
    def size(self) -> tuple[int, int]:
        return int(self.pixels.shape[1]), int(self.pixels.shape[0])


@dataclass(frozen=True)
class _Info:
    stamp: int
    frame: str
    size: tuple[int, int]
    intrinsics: Intrinsics | None  # None when K is degenerate (an uncalibrated camera)
    model: str
    distortion: np.ndarray

    @property
    def distorted(self) -> bool:
        return bool(np.any(self.distortion))


def _field(msg: object, name: str) -> object:
    """ROS1 CameraInfo spells D, K, R, P in capitals where ROS2 has d, k, r, p."""
    return getattr(msg, name) if hasattr(msg, name) else getattr(msg, name.upper())


def _pixel_rows(msg: object, topic: str, bytes_per_pixel: int) -> np.ndarray:
    """The image's bytes as height x (width*bytes_per_pixel), dropping any row padding."""
    height, width, step = int(msg.height), int(msg.width), int(msg.step)  # type: ignore[attr-defined]
    data = np.asarray(msg.data, dtype=np.uint8)  # type: ignore[attr-defined]
    where = f"{topic} at stamp {stamp_of(msg.header)}"  # type: ignore[attr-defined]
    if height == 0 or width == 0:
        raise BagError(f"{where}: empty image ({width}x{height})")
    if step < width * bytes_per_pixel:
        raise BagError(f"{where}: step {step} is less than width {width} x {bytes_per_pixel} bytes")
    if data.size != step * height:
        raise BagError(f"{where}: image data is {data.size} bytes, expected step {step} x height {height}")
    return data.reshape(height, step)[:, : width * bytes_per_pixel]


def _decode_color(msg: object, topic: str) -> _Image:
    encoding = msg.encoding  # type: ignore[attr-defined]
    if encoding not in COLOR_ENCODINGS:
        raise BagError(f"{topic}: unsupported colour encoding {encoding!r} (expected rgb8 or bgr8)")
    rows = _pixel_rows(msg, topic, RGB_CHANNELS)
    pixels = rows.reshape(rows.shape[0], -1, RGB_CHANNELS)
    if COLOR_ENCODINGS[encoding]:
        pixels = pixels[:, :, ::-1]
    # A copy: a writable array that does not pin the raw message buffer.
    header = msg.header  # type: ignore[attr-defined]
    return _Image(stamp_of(header), frame_id(header.frame_id), pixels.copy())


def _decode_depth(msg: object, topic: str) -> _Image:
    encoding = msg.encoding  # type: ignore[attr-defined]
    if encoding not in DEPTH_ENCODINGS:
        raise BagError(f"{topic}: unsupported depth encoding {encoding!r} (expected 16UC1 or mono16)")
    rows = _pixel_rows(msg, topic, DEPTH_BYTES)
    dtype = ">u2" if msg.is_bigendian else "<u2"  # type: ignore[attr-defined]
    pixels = np.ascontiguousarray(rows).view(dtype).astype(np.uint16)
    header = msg.header  # type: ignore[attr-defined]
    return _Image(stamp_of(header), frame_id(header.frame_id), pixels)


def _decode_info(msg: object, topic: str) -> _Info:
    k = np.asarray(_field(msg, "k"), dtype=float).reshape(3, 3)
    size = (int(msg.width), int(msg.height))  # type: ignore[attr-defined]
    usable = k[0, 0] > 0 and k[1, 1] > 0
    intrinsics = (
        Intrinsics(size[0], size[1], float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2])) if usable else None
    )
    model = str(msg.distortion_model)  # type: ignore[attr-defined]
    d = np.asarray(_field(msg, "d"), dtype=float)
    header = msg.header  # type: ignore[attr-defined]
    if np.any(d) and model not in DISTORTION_MODELS:
        raise BagError(
            f"{topic}: distortion model {model!r} is not supported (expected plumb_bob or rational_polynomial)"
        )
    if not np.all(np.isfinite(d)):
        raise BagError(f"{topic} at stamp {stamp_of(header)}: distortion coefficients are not finite")
    return _Info(stamp_of(header), frame_id(header.frame_id), size, intrinsics, model, d)


def _decode_extrinsics(msg: object, topic: str) -> np.ndarray:
    """color_from_depth of the wrapper's Extrinsics message: librealsense's column-major rotation
    and translation in metres, between the two optical frames."""
    rotation = np.array([float(v) for v in msg.rotation])  # type: ignore[attr-defined]
    translation = np.array([float(v) for v in msg.translation])  # type: ignore[attr-defined]
    m = np.eye(4)
    m[:3, :3] = rotation.reshape(3, 3, order="F")
    m[:3, 3] = translation
    r = m[:3, :3]
    if not (np.all(np.isfinite(m)) and np.allclose(r @ r.T, np.eye(3), atol=1e-6)):
        raise BagError(f"{topic}: the depth -> colour rotation is not a rotation")
    return m


class _Timeline:
    """Items sorted by stamp, for nearest look-ups in log time."""

    def __init__(self, stamped: Sequence[tuple[int, object]]):
        ordered = sorted(stamped, key=lambda x: x[0])
        self.stamps = np.array([s for s, _ in ordered], dtype=np.int64)
        self.items = [x for _, x in ordered]

    def nearest(self, stamp: int, tolerance_ns: int) -> object | None:
        i = int(np.searchsorted(self.stamps, stamp))
        near = [j for j in (i - 1, i) if 0 <= j < len(self.stamps)]
        best = min(near, key=lambda j: abs(int(self.stamps[j]) - stamp), default=None)
        return self.items[best] if best is not None and abs(int(self.stamps[best]) - stamp) <= tolerance_ns else None


@dataclass
class _Streams:
    """Everything read from a bag, decoded, before frames are assembled."""

    images: dict[tuple[str, str], list] = field(default_factory=lambda: defaultdict(list))  # (camera, role) -> items
    tree: TfTree | None = None
    ground_truth: str | None = None


def _add_transforms(tree: TfTree, msg: object, static: bool, topic: str) -> None:
    for tf in msg.transforms:  # type: ignore[attr-defined]
        parent, child = frame_id(tf.header.frame_id), frame_id(tf.child_frame_id)
        try:
            matrix = matrix_from_tf(tf.transform.translation, tf.transform.rotation)
        except ValueError:
            raise BagError(
                f"{topic}: transform {parent} -> {child} at stamp {stamp_of(tf.header)} has an invalid rotation"
            ) from None
        tree.add(parent, child, stamp_of(tf.header), matrix, static)


def _collect(
    reader: AnyReader, path: Path, cameras: list[_Camera], shared: dict[str, str], tolerance_ns: int
) -> _Streams:
    streams = _Streams(tree=TfTree(tolerance_ns))
    routes: dict[str, tuple[str, str]] = {topic: ("", role) for role, topic in shared.items()}
    for camera in cameras:
        routes |= {topic: (camera.name, role) for role, topic in camera.topics.items()}
    decoders = {
        "color": _decode_color,
        "depth": _decode_depth,
        "depth_raw": _decode_depth,
        "color_info": _decode_info,
        "depth_info": _decode_info,
        "depth_raw_info": _decode_info,
        "depth_to_color": _decode_extrinsics,
    }
    conns = [c for c in reader.connections if c.topic in routes]
    with _rosbags_errors(path, "read messages"):
        messages = [(c.topic, reader.deserialize(raw, c.msgtype)) for c, _t, raw in reader.messages(connections=conns)]
    for topic, msg in messages:
        name, role = routes[topic]
        try:
            if role in ("tf", "tf_static"):
                _add_transforms(streams.tree, msg, role == "tf_static", topic)  # type: ignore[arg-type]
            elif role == "ground_truth":
                streams.ground_truth = msg.data  # type: ignore[attr-defined]  # the latest one wins
            else:
                streams.images[(name, role)].append(decoders[role](msg, topic))
        except BagError as exc:  # decoders name the topic and stamp; add the file
            raise BagError(f"{path}: {exc}") from None
    return streams


# ---------------------------------------------------------------------------------------------
# Assembling frames


def _calibrate(tree: TfTree, frame_ids: FrameIds, extrinsics: Extrinsics | None, robot: CellRobot | None) -> None:
    """The calibration file's link, and world -> base where the bag has no world frame."""
    if extrinsics is not None:
        tree.replace_static(extrinsics.parent, extrinsics.child, extrinsics.parent_from_child)
    world, base = frame_ids.world, frame_ids.base
    if not tree.has(world) and tree.has(base) and robot is not None:
        tree.add(world, base, 0, world_from_base(robot), static=True)


def _same_camera(a: Intrinsics, b: Intrinsics) -> bool:
    return (a.width, a.height) == (b.width, b.height) and np.allclose(
        [a.fx, a.fy, a.cx, a.cy], [b.fx, b.fy, b.cx, b.cy], rtol=0, atol=SAME_INTRINSICS_PX
    )


def _check_sizes(path: Path, stamp: int, sizes: dict[str, tuple[int, int]]) -> None:
    if len(set(sizes.values())) > 1:
        listing = ", ".join(f"{name} {w}x{h}" for name, (w, h) in sizes.items())
        raise BagError(f"{path}: mismatched image sizes at stamp {stamp}: {listing}")


@dataclass(frozen=True)
class _CameraIndex:
    """One camera's streams as timelines, built once so that pairing n frames costs n log n."""

    camera: _Camera
    depth: _Timeline
    color_info: _Timeline
    depth_info: _Timeline
    depth_to_color: np.ndarray | None

    @classmethod
    def of(cls, camera: _Camera, streams: _Streams) -> _CameraIndex:
        d, di = ("depth", "depth_info") if camera.aligned else ("depth_raw", "depth_raw_info")

        def by_stamp(role):
            return _Timeline([(x.stamp, x) for x in streams.images[(camera.name, role)]])

        ex = streams.images[(camera.name, "depth_to_color")]
        return cls(camera, by_stamp(d), by_stamp("color_info"), by_stamp(di), ex[-1] if ex else None)


def _color_from_depth(
    path: Path, index: _CameraIndex, tree: TfTree, color: _Image, depth: _Image, cinfo: _Info, dinfo: _Info
) -> np.ndarray | None:
    """None when depth is already in the colour camera's pixels, else the transform to register it;
    refuses depth that is neither."""
    k_c, k_d = cinfo.intrinsics, dinfo.intrinsics
    assert k_c is not None  # the caller drops uncalibrated colour first
    same_frame = depth.frame == color.frame
    same_lens = dinfo.distortion.shape == cinfo.distortion.shape and np.allclose(dinfo.distortion, cinfo.distortion)
    if same_frame and k_d is not None and _same_camera(k_c, k_d) and (same_lens or not dinfo.distorted):
        return None  # aligned (to a distorted colour image, it is undistorted with it)
    topic = index.camera.topics.get("depth", index.camera.topics.get("depth_raw"))
    if k_d is None:
        raise BagError(f"{path}: {topic}'s camera_info has no focal length: its depth cannot be registered to colour")
    if same_frame:
        return np.eye(4)
    try:
        return tree.pose(color.frame, depth.frame, color.stamp).matrix
    except TfLookupError as exc:
        if index.depth_to_color is not None:
            return index.depth_to_color
        ex_topic = index.camera.topics.get("depth_to_color") or f"{index.camera.name}'s extrinsics/depth_to_color"
        raise BagError(
            f"{path}: depth on {topic} is not aligned to colour: it is in frame {depth.frame} "
            f"({k_d.width}x{k_d.height}, fx {k_d.fx:g}) and colour in {color.frame} "
            f"({k_c.width}x{k_c.height}, fx {k_c.fx:g}), and the bag has no transform between them "
            f"({exc}; nor {ex_topic}): record /tf_static, or record with align_depth.enable:=true"
        ) from None


def _frame_for(
    path: Path, index: _CameraIndex, tree: TfTree, world: str, color: _Image, tolerance_ns: int
) -> Frame | str:
    """The complete frame of this colour image, or the reason it has none."""
    depth = index.depth.nearest(color.stamp, tolerance_ns)
    cinfo = index.color_info.nearest(color.stamp, tolerance_ns)
    dinfo = index.depth_info.nearest(color.stamp, tolerance_ns)
    for what, item in (("depth image", depth), ("colour camera_info", cinfo), ("depth camera_info", dinfo)):
        if item is None:
            return f"no {what} within {tolerance_ns} ns"
    assert isinstance(depth, _Image) and isinstance(cinfo, _Info) and isinstance(dinfo, _Info)
    sizes = {"colour image": color.size, "colour camera_info": cinfo.size}
    depth_sizes = {"depth image": depth.size, "depth camera_info": dinfo.size}
    _check_sizes(path, color.stamp, sizes | depth_sizes if index.camera.aligned else sizes)
    _check_sizes(path, color.stamp, depth_sizes)
    if cinfo.intrinsics is None:
        return "colour camera_info has no focal length (uncalibrated)"
    try:
        pose = tree.pose(world, color.frame, color.stamp)
    except TfLookupError as exc:
        return f"no camera pose: {exc}"
    color_from_depth = _color_from_depth(path, index, tree, color, depth, cinfo, dinfo)
    rgb, depth_mm, k = color.pixels, depth.pixels, cinfo.intrinsics
    if color_from_depth is None:
        if cinfo.distorted:
            depth_mm = reg.undistort_depth(depth_mm, k, cinfo.distortion)
    else:
        if dinfo.distorted:
            depth_mm = reg.undistort_depth(depth_mm, dinfo.intrinsics, dinfo.distortion)  # type: ignore[arg-type]
        depth_mm = reg.register_depth(depth_mm, dinfo.intrinsics, k, color_from_depth)  # type: ignore[arg-type]
    if cinfo.distorted:
        rgb = reg.undistort_color(rgb, k, cinfo.distortion)
    kind = "fixed" if pose.static else "wrist"
    return Frame(rgb, depth_mm, k, pose.matrix, color.stamp, kind, index.camera.name)


def _assemble(
    path: Path, streams: _Streams, cameras: list[_Camera], world: str, tolerance_ns: int
) -> tuple[list[Frame], int]:
    frames: list[Frame] = []
    dropped: Counter[str] = Counter()
    total = 0
    for camera in cameras:
        index = _CameraIndex.of(camera, streams)
        for color in streams.images[(camera.name, "color")]:
            total += 1
            result = _frame_for(path, index, streams.tree, world, color, tolerance_ns)  # type: ignore[arg-type]
            if isinstance(result, Frame):
                frames.append(result)
            else:
                dropped[result] += 1
    names = ", ".join(c.topics["color"] for c in cameras)
    if total == 0:
        raise BagError(f"{path}: no frames: {names} has no messages")
    reasons = "; ".join(f"{n} x {why}" for why, n in dropped.items())
    if not frames:
        raise BagError(f"{path}: no frames: none of {total} colour images is complete ({reasons})")
    if dropped:
        warnings.warn(f"{path}: dropped {sum(dropped.values())} of {total} colour images ({reasons})", stacklevel=3)
    frames.sort(key=lambda f: (f.stamp_ns, f.camera_name or ""))
    return frames, total


def _check_distinct_topics(topics: TopicsConfig) -> None:
    """Two roles on one topic would make a bag whose messages cannot be told apart."""
    seen: dict[str, str] = {}
    for role, topic in topics.model_dump().items():
        if topic in seen:
            raise BagError(f"topics.{seen[topic]} and topics.{role} are both {topic}")
        seen[topic] = role


def read_bag(
    path: str | os.PathLike,
    topics: TopicsConfig,
    frame_ids: FrameIds,
    *,
    extrinsics: Extrinsics | None = None,
    robot: CellRobot | None = None,
    tolerance_ns: int = STAMP_TOLERANCE_NS,
) -> Recording:
    """The recording in a ROS1 .bag, a ROS2 bag directory (sqlite3 or mcap) or a lone .db3/.mcap.

    Each colour image is paired with the depth image and camera infos nearest in stamp (within
    `tolerance_ns`) and posed by the TF tree at its stamp; colour images lacking one of these
    (typically at the start of a real recording) are dropped with a warning. `extrinsics` adds
    (or replaces) one link of the tree, a hand-eye calibration's; `robot` (the cell's,
    `config.cell.robot`) places the robot's base frame when the bag has no world frame."""
    path = _bag_path(path)
    _check_distinct_topics(topics)
    with _open_reader(path) as reader:
        available = _topic_types(reader, path)
        cameras = _find_cameras(path, topics, available)
        shared = _shared_topics(path, topics, available)
        streams = _collect(reader, path, cameras, shared, tolerance_ns)
    try:
        _calibrate(streams.tree, frame_ids, extrinsics, robot)  # type: ignore[arg-type]
    except BagError as exc:
        raise BagError(f"{path}: {exc}") from None
    frames, _ = _assemble(path, streams, cameras, frame_ids.world, tolerance_ns)
    return Recording(frames, streams.ground_truth)
