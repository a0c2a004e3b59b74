"""Recordings as realsense-ros (ROS 2, 4.55+) and `ros2 bag record` leave them, written by an
independent writer (Foxglove's `mcap` + `mcap-ros2-support`, with its own CDR encoder), so tests
read the project's bags against files it did not write; imported as `tests.realsense_writer`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from mcap_ros2.writer import Writer as Ros2McapWriter
from rosbags.typesys import Stores, get_typestore
from scipy.spatial.transform import Rotation

from shelfpick.frame import Frame, Intrinsics

STAMP = 1_700_000_000_500_000_000
OPTICAL_Q = (-0.5, 0.5, -0.5, 0.5)  # x, y, z, w: the optical frame in a body frame (REP 103)
COLOR_IN_LINK = (0.0, 0.015, 0.0)  # a D435's colour imager beside its depth one
PLUMB_BOB = np.array([0.08, -0.12, 0.001, -0.0008, 0.02])
ROS2 = get_typestore(Stores.ROS2_HUMBLE)
MSGDEF = {
    t: ROS2.generate_msgdef(t, ros_version=2)[0]
    for t in ("sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo", "tf2_msgs/msg/TFMessage")
}
MSGDEF["realsense2_camera_msgs/msg/Extrinsics"] = "float64[9] rotation\nfloat64[3] translation\n"


def matrix(translation=(0.0, 0.0, 0.0), quaternion=(0.0, 0.0, 0.0, 1.0)) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = Rotation.from_quat(quaternion).as_matrix()
    m[:3, 3] = translation
    return m


def rot_z(deg: float, translation=(0.0, 0.0, 0.0)) -> np.ndarray:
    return matrix(translation, Rotation.from_euler("z", deg, degrees=True).as_quat())


def header(stamp: int, frame_id: str) -> dict:
    return {"stamp": {"sec": stamp // 10**9, "nanosec": stamp % 10**9}, "frame_id": frame_id}


def tf_message(parent: str, child: str, m: np.ndarray, stamp: int = STAMP) -> dict:
    qx, qy, qz, qw = Rotation.from_matrix(m[:3, :3]).as_quat()
    x, y, z = m[:3, 3]
    return {
        "header": header(stamp, parent),
        "child_frame_id": child,
        "transform": {"translation": {"x": x, "y": y, "z": z}, "rotation": {"x": qx, "y": qy, "z": qz, "w": qw}},
    }


NO_DISTORTION = (0.0, 0.0, 0.0, 0.0, 0.0)


def camera_info(stamp: int, frame_id: str, k: Intrinsics, d=NO_DISTORTION) -> dict:
    return {
        "header": header(stamp, frame_id),
        "height": k.height,
        "width": k.width,
        "distortion_model": "plumb_bob",
        "d": [float(v) for v in d],
        "k": [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
        "r": [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
        "p": [k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        "binning_x": 0,
        "binning_y": 0,
        "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False},
    }


def image_message(stamp: int, frame_id: str, pixels: np.ndarray, encoding: str) -> dict:
    h, w = pixels.shape[:2]
    data = np.ascontiguousarray(pixels).tobytes()
    return {
        "header": header(stamp, frame_id),
        "height": h,
        "width": w,
        "encoding": encoding,
        "is_bigendian": 0,
        "step": len(data) // h,
        "data": data,
    }


class McapBag:
    """A ROS 2 MCAP file written with Foxglove's writer; messages are plain dicts."""

    def __init__(self, path: Path):
        self.path, self.fh = path, open(path, "wb")  # noqa: SIM115  (closed in close(), after the writer)
        self.writer, self.schemas = Ros2McapWriter(self.fh), {}

    def put(self, topic: str, typename: str, msg: dict, stamp: int = STAMP) -> None:
        if typename not in self.schemas:
            self.schemas[typename] = self.writer.register_msgdef(typename, MSGDEF[typename])
        self.writer.write_message(topic, self.schemas[typename], msg, log_time=stamp, publish_time=stamp)

    def close(self) -> Path:
        self.writer.finish()
        self.fh.close()
        return self.path


def camera_tree(name: str = "camera") -> list[tuple[str, str, np.ndarray]]:
    """realsense-ros's static tree below <name>_link (a D435: depth at the link, colour 15 mm left)."""
    return [
        (f"{name}_link", f"{name}_color_frame", matrix(COLOR_IN_LINK)),
        (f"{name}_color_frame", f"{name}_color_optical_frame", matrix(quaternion=OPTICAL_Q)),
        (f"{name}_link", f"{name}_depth_frame", np.eye(4)),
        (f"{name}_depth_frame", f"{name}_depth_optical_frame", matrix(quaternion=OPTICAL_Q)),
    ]


def link_from(tree, frame: str) -> np.ndarray:
    """`frame`'s pose in the camera link, by walking the tree above."""
    parents = {c: (p, m) for p, c, m in tree}
    m = np.eye(4)
    while frame in parents:
        frame, up = parents[frame]
        m = up @ m
    return m


def warp_to_depth_camera(depth_mm: np.ndarray, kc: Intrinsics, kd: Intrinsics, depth_from_color: np.ndarray):
    """What a depth camera elsewhere would have measured of the points colour's aligned depth shows
    (a forward warp; the nearest point per pixel kept by sorting)."""
    v, u = np.nonzero(depth_mm)
    z = depth_mm[v, u] / 1000.0
    p = np.stack([(u - kc.cx) * z / kc.fx, (v - kc.cy) * z / kc.fy, z, np.ones_like(z)])
    q = depth_from_color @ p
    ud = np.round(kd.fx * q[0] / q[2] + kd.cx).astype(int)
    vd = np.round(kd.fy * q[1] / q[2] + kd.cy).astype(int)
    keep = (ud >= 0) & (ud < kd.width) & (vd >= 0) & (vd < kd.height)
    ud, vd, zd = ud[keep], vd[keep], np.round(q[2][keep] * 1000).astype(np.uint16)
    order = np.lexsort((-zd.astype(int), vd * kd.width + ud))  # per pixel, farthest first: nearest written last
    out = np.zeros(kd.height * kd.width, np.uint16)
    out[(vd * kd.width + ud)[order]] = zd[order]
    return out.reshape(kd.height, kd.width)


def distort(rgb: np.ndarray, k: Intrinsics, d: np.ndarray) -> np.ndarray:
    """The image a lens with plumb_bob coefficients `d` would take: each distorted pixel looks up
    where its ray lands on the ideal image."""
    import cv2

    v, u = np.mgrid[0 : k.height, 0 : k.width].astype(np.float64)
    pts = np.stack([u.ravel(), v.ravel()], 1).reshape(-1, 1, 2)
    ideal = cv2.undistortPoints(pts, k.k, d, P=k.k).reshape(k.height, k.width, 2).astype(np.float32)
    return cv2.remap(rgb, ideal[..., 0], ideal[..., 1], cv2.INTER_LINEAR)


def write_realsense(
    path: Path,
    frame: Frame,
    *,
    ns: str = "/camera/camera",
    world_chain: list[tuple[str, str, np.ndarray]] | None,
    depth: str = "aligned",  # aligned | raw_tf | raw_topic | raw_none
    distortion: np.ndarray | None = None,
    moving: list[tuple[str, str, list[tuple[int, np.ndarray]]]] = (),
) -> Path:
    """`frame` as realsense-ros (ROS 2, 4.55+) and `ros2 bag record` would leave it."""
    bag, tree = McapBag(path), camera_tree()
    kc = frame.intrinsics
    color_opt, depth_opt = "camera_color_optical_frame", "camera_depth_optical_frame"
    static = [tf_message(p, c, m) for p, c, m in tree if depth != "raw_topic" or "depth" not in c]
    static += [tf_message(p, c, m) for p, c, m in (world_chain or [])]
    bag.put("/tf_static", "tf2_msgs/msg/TFMessage", {"transforms": static})
    for parent, child, samples in moving:
        for stamp, m in samples:
            bag.put("/tf", "tf2_msgs/msg/TFMessage", {"transforms": [tf_message(parent, child, m, stamp)]}, stamp)
    rgb = frame.rgb if distortion is None else distort(frame.rgb, kc, distortion)
    d = np.zeros(5) if distortion is None else distortion
    bag.put(f"{ns}/color/image_raw", "sensor_msgs/msg/Image", image_message(STAMP, color_opt, rgb, "rgb8"))
    bag.put(f"{ns}/color/camera_info", "sensor_msgs/msg/CameraInfo", camera_info(STAMP, color_opt, kc, d))
    if depth == "aligned":
        depth_img, kd, fid = frame.depth_mm, kc, color_opt
        bag.put(
            f"{ns}/aligned_depth_to_color/image_raw",
            "sensor_msgs/msg/Image",
            image_message(STAMP, fid, depth_img, "16UC1"),
        )
        bag.put(f"{ns}/aligned_depth_to_color/camera_info", "sensor_msgs/msg/CameraInfo", camera_info(STAMP, fid, kd))
    else:
        # the depth imager: 15 mm beside colour, a wider focal length, its own principal point
        kd = Intrinsics(kc.width, kc.height, kc.fx * 1.25, kc.fy * 1.25, kc.cx + 3.5, kc.cy - 2.25)
        color_from_depth = np.linalg.inv(link_from(tree, color_opt)) @ link_from(tree, depth_opt)
        raw = warp_to_depth_camera(frame.depth_mm, kc, kd, np.linalg.inv(color_from_depth))
        bag.put(f"{ns}/depth/image_rect_raw", "sensor_msgs/msg/Image", image_message(STAMP, depth_opt, raw, "16UC1"))
        bag.put(f"{ns}/depth/camera_info", "sensor_msgs/msg/CameraInfo", camera_info(STAMP, depth_opt, kd))
        if depth == "raw_topic":
            r = color_from_depth[:3, :3]
            ex = {
                "rotation": [float(v) for v in r.ravel(order="F")],
                "translation": [float(v) for v in color_from_depth[:3, 3]],
            }
            bag.put(f"{ns}/extrinsics/depth_to_color", "realsense2_camera_msgs/msg/Extrinsics", ex)
    return bag.close()


def world_from_link(frame: Frame) -> np.ndarray:
    return frame.world_from_camera @ np.linalg.inv(link_from(camera_tree(), "camera_color_optical_frame"))
