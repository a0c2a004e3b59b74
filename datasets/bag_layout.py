"""The names and QoS realsense-ros and `ros2 bag record` give one camera, as the writer uses them.

Each camera has its own camera_name: its topics live under `/<name>/<name>/` (the ROS 2
wrapper's namespace and node name, 4.55 on) or `/<name>/` (ROS 1), and its frames are
`<name>_link` and the frames the wrapper hangs below it. A bag with two tripods thus holds two
trees, and TF (and rviz) can tell the cameras apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

from shelfpick.config import TopicsConfig

__all__ = [
    "IMAGE_QOS",
    "OPTICAL_IN_BODY",
    "STATIC_QOS",
    "CameraNames",
    "camera_names",
]

# The optical frame (z forward, x right, y down) in a body frame (x forward, y left, z up).
OPTICAL_IN_BODY = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])

# rmw's "infinite" duration, as rosbag2 records it.
_INFINITE = QosTime(9223372036, 854775807)
# What `ros2 bag record` stores for a publisher it saw: rmw reports no history or depth of an
# offered profile, so they read UNKNOWN and 0; realsense-ros's image and info publishers are
# reliable and volatile.
IMAGE_QOS = Qos(
    QosHistory.UNKNOWN,
    0,
    QosReliability.RELIABLE,
    QosDurability.VOLATILE,
    _INFINITE,
    _INFINITE,
    QosLiveliness.AUTOMATIC,
    _INFINITE,
    False,
)
# tf2_ros's StaticTransformBroadcaster: transient local, so late joiners (and playback) get it.
STATIC_QOS = IMAGE_QOS._replace(durability=QosDurability.TRANSIENT_LOCAL)


@dataclass(frozen=True)
class CameraNames:
    """One camera's topics and frames in a bag."""

    name: str
    color: str
    color_info: str
    depth: str
    depth_info: str
    link: str
    color_frame: str
    color_optical: str
    depth_frame: str
    depth_optical: str
    aligned_depth_frame: str


def camera_names(name: str, topics: TopicsConfig, ros1: bool) -> CameraNames:
    """The wrapper's names for camera `name` (ROS 1: one namespace level; ROS 2: two)."""
    ns = f"/{name}" if ros1 else f"/{name}/{name}"
    return CameraNames(
        name=name,
        color=f"{ns}/{topics.color}",
        color_info=f"{ns}/{topics.color_info}",
        depth=f"{ns}/{topics.depth}",
        depth_info=f"{ns}/{topics.depth_info}",
        link=f"{name}_link",
        color_frame=f"{name}_color_frame",
        color_optical=f"{name}_color_optical_frame",
        depth_frame=f"{name}_depth_frame",
        depth_optical=f"{name}_depth_optical_frame",
        aligned_depth_frame=f"{name}_aligned_depth_to_color_frame",
    )
