"""rosbags' ROS 2 writer, made to say what `ros2 bag record` of a given release says.

rosbags 0.11 writes `ros_distro: rosbags` into metadata.yaml, the sqlite3 schema table and the
MCAP file's metadata, and no `topic_type_hash` on MCAP channels, which Jazzy's MCAP plugin
records. This module subclasses its storage writers to fix both; everything else (the
metadata version, QoS profiles, message definitions) rosbags writes on request. The subclasses
lean on rosbags' storage classes, so rosbags stays pinned and tests/datasets check every bag we
write with independent readers.
"""

from __future__ import annotations

from io import BytesIO
from pathlib import Path

from rosbags.interfaces import Connection
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.rosbag2.storage_mcap import Channel, McapWriter, write_channel, write_string
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer

from shelfpick.datasets.bag_formats import RosDistro

__all__ = ["open_ros2_writer"]

_ROSBAGS_DISTRO = "rosbags"  # what rosbags writes where the release's name belongs


def _named(metadata: str, distro: str) -> str:
    return metadata.replace(f"ros_distro: {_ROSBAGS_DISTRO}", f"ros_distro: {distro}")


def _storages(distro: str, spec: RosDistro) -> dict[StoragePlugin, type]:
    class Mcap(McapWriter):
        def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
            metadata = BytesIO()
            write_string(metadata, "offered_qos_profiles")
            write_string(metadata, offered_qos_profiles)
            if spec.mcap_type_hash:
                write_string(metadata, "topic_type_hash")
                write_string(metadata, connection.digest)
            channel = Channel(
                connection.id,
                connection.msgtype,
                connection.topic,
                connection.ext.serialization_format,  # type: ignore[union-attr]
                metadata.getvalue(),
            )
            self.channels.append(channel)
            self.channel_stats[connection.id] = 0
            write_channel(self.chunk.bio, channel, self.schemas)

        def close(self, version: int, metadata: str) -> None:
            super().close(version, _named(metadata, distro))

    class Sqlite(Sqlite3Writer):
        SQLITE_SCHEMA = Sqlite3Writer.SQLITE_SCHEMA.replace(f"'{_ROSBAGS_DISTRO}'", f"'{distro}'")

        def close(self, version: int, metadata: str) -> None:
            super().close(version, _named(metadata, distro))

    return {StoragePlugin.MCAP: Mcap, StoragePlugin.SQLITE3: Sqlite}


def open_ros2_writer(path: Path, storage: str, distro: str, spec: RosDistro) -> Writer2:
    """A rosbags ROS 2 writer for `path` whose files name `distro` and carry what its rosbag2 reads."""

    class Writer(Writer2):
        STORAGE_PLUGINS = _storages(distro, spec)

        def close(self) -> None:
            super().close()
            meta = self.metapath
            meta.write_text(_named(meta.read_text("utf-8"), distro), "utf-8")

    return Writer(path, version=spec.metadata_version, storage_plugin=StoragePlugin[storage])  # type: ignore[arg-type]
