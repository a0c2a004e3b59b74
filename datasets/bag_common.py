"""What the bag reader and writer share: the error they raise, ROS time, frame names and poses.

Kept apart so that the reader, the writer, the TF tree and depth registration can each be a
small module that imports only this, not one another."""

from __future__ import annotations

import numpy as np
from pytransform3d.transformations import pq_from_transform, transform_from_pq

__all__ = [
    "CAMERA_INFO",
    "EXTRINSICS",
    "EXTRINSICS_MSG",
    "IMAGE",
    "NS_PER_S",
    "RIGID_TOLERANCE",
    "STAMP_TOLERANCE_NS",
    "STRING",
    "TF_MESSAGE",
    "TF_MESSAGE_MSG",
    "TF_MESSAGE_TYPES",
    "BagError",
    "check_rigid",
    "frame_id",
    "matrix_from_tf",
    "split_stamp",
    "stamp_of",
    "tf_from_matrix",
]

NS_PER_S = 1_000_000_000
# A D435 streams colour at up to 90 fps (11.1 ms apart): 5 ms is under half that period, so a colour
# image is never paired with its neighbour's depth, yet it forgives small driver stamp jitter. The
# same bound says how far past the ends of a moving transform's samples a look-up may reach.
STAMP_TOLERANCE_NS = 5_000_000
# How far a pose's rotation may be from orthonormal and still be stored as a unit quaternion.
RIGID_TOLERANCE = 1e-6

IMAGE = "sensor_msgs/msg/Image"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
TF_MESSAGE_TYPES = (TF_MESSAGE, "tf/msg/tfMessage")  # ROS1 bags from before tf2 use tf/tfMessage
STRING = "std_msgs/msg/String"
# realsense-ros publishes the depth -> colour extrinsics as its own message type, which no
# standard type store has; this is realsense2_camera_msgs/msg/Extrinsics.msg verbatim.
EXTRINSICS = "realsense2_camera_msgs/msg/Extrinsics"
EXTRINSICS_MSG = "float64[9] rotation\nfloat64[3] translation"

# ROS1 noetic's store lacks tf2_msgs; this is tf2_msgs/TFMessage.msg verbatim (md5 94810edd...).
TF_MESSAGE_MSG = "geometry_msgs/TransformStamped[] transforms"


class BagError(ValueError):
    """A bag that cannot be written or read; the message names the path and what is wrong."""


def split_stamp(stamp_ns: int) -> tuple[int, int]:
    return divmod(int(stamp_ns), NS_PER_S)


def stamp_of(header: object) -> int:
    return int(header.stamp.sec) * NS_PER_S + int(header.stamp.nanosec)  # type: ignore[attr-defined]


def frame_id(name: str) -> str:
    """ROS1 tf allowed a leading slash ("/world"); tf2 and ROS2 do not. Compare without it."""
    return name.lstrip("/")


def matrix_from_tf(translation: object, rotation: object) -> np.ndarray:
    """parent_from_child of a geometry_msgs/Transform; the quaternion is normalised first (bags
    store rounded or unnormalised ones)."""
    t, q = translation, rotation
    values = [float(getattr(t, a)) for a in "xyz"] + [float(getattr(q, a)) for a in "wxyz"]
    position, quaternion = np.array(values[:3]), np.array(values[3:])
    if not (np.all(np.isfinite(values)) and np.any(quaternion)):
        raise ValueError("invalid rotation")
    return transform_from_pq(np.concatenate([position, quaternion / np.linalg.norm(quaternion)]))


def tf_from_matrix(parent_from_child: np.ndarray) -> tuple[tuple[float, float, float], tuple[float, ...]]:
    """(translation x, y, z), (quaternion x, y, z, w) as TF stores a rigid transform."""
    pq = pq_from_transform(parent_from_child, strict_check=False)
    x, y, z, qw, qx, qy, qz = (float(v) for v in pq)
    return (x, y, z), (qx, qy, qz, qw)


def check_rigid(world_from_camera: np.ndarray, stamp_ns: int) -> None:
    """TF can only carry rotations and translations; anything else would not round-trip."""
    r = world_from_camera[:3, :3]
    rigid = (
        np.allclose(r @ r.T, np.eye(3), atol=RIGID_TOLERANCE)
        and abs(np.linalg.det(r) - 1.0) < RIGID_TOLERANCE
        and np.allclose(world_from_camera[3], [0.0, 0.0, 0.0, 1.0], atol=RIGID_TOLERANCE)
    )
    if not rigid or not np.all(np.isfinite(world_from_camera)):
        raise BagError(f"frame at stamp {stamp_ns}: world_from_camera is not a rigid transform")
