"""The bag formats shelfpick writes and reads, named once.

Every place that offers or checks a format (the writer, the CLI's --format choices, the
benchmarks) derives it from `BAG_FORMATS`, so adding one is one entry here plus its writer in
rosbag_io, and a choice the CLI offers can never be one the writer refuses. This module imports
nothing heavy: the CLI reads it at start-up to build its options.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "BAG_FORMATS",
    "BAG_FORMAT_NAMES",
    "DEFAULT_ROS_DISTRO",
    "ROS1_SUFFIX",
    "ROS_DISTROS",
    "ROS_DISTRO_NAMES",
    "BagFormat",
    "RosDistro",
]

# ROS1 readers tell a bag by this suffix alone; a ROS2 bag is a directory with no suffix.
ROS1_SUFFIX = ".bag"


@dataclass(frozen=True)
class BagFormat:
    """How one format is written: a ROS1 `.bag` file, or a ROS2 bag directory whose storage
    plugin is `storage` (a rosbags `StoragePlugin` member name)."""

    ros1: bool
    storage: str | None
    description: str

    @property
    def suffix(self) -> str:
        """What a bag's path must end in (nothing for a ROS2 directory)."""
        return ROS1_SUFFIX if self.ros1 else ""


BAG_FORMATS: dict[str, BagFormat] = {
    "ros2": BagFormat(ros1=False, storage="SQLITE3", description="ROS2 bag directory, sqlite3 storage"),
    "ros2-mcap": BagFormat(ros1=False, storage="MCAP", description="ROS2 bag directory, mcap storage"),
    "ros1": BagFormat(ros1=True, storage=None, description="ROS1 .bag file"),
}
BAG_FORMAT_NAMES = tuple(BAG_FORMATS)


@dataclass(frozen=True)
class RosDistro:
    """What a ROS 2 release's rosbag2 reads: the newest metadata version it parses (Humble
    reads QoS profiles as one YAML string, which version 9 made a list), the message
    definitions it ships (a rosbags type store name), and whether its MCAP plugin records each
    channel's type hash."""

    metadata_version: int
    typestore: str
    mcap_type_hash: bool


ROS_DISTROS: dict[str, RosDistro] = {
    "humble": RosDistro(metadata_version=8, typestore="ROS2_HUMBLE", mcap_type_hash=False),
    "jazzy": RosDistro(metadata_version=9, typestore="ROS2_JAZZY", mcap_type_hash=True),
}
ROS_DISTRO_NAMES = tuple(ROS_DISTROS)
DEFAULT_ROS_DISTRO = "humble"  # the LTS release realsense-ros and most robots run; Jazzy reads its bags too
