"""RGB-D recordings as ROS bags: the names other stages import, from the modules that do each job.

bag_reader.py reads (cameras by namespace, the TF tree, depth registration), bag_writer.py
writes as realsense-ros and `ros2 bag record` would; docs/recordings.md describes both.
"""

from __future__ import annotations

from shelfpick.datasets.bag_common import BagError
from shelfpick.datasets.bag_reader import bag_topics, read_bag, world_from_base
from shelfpick.datasets.bag_writer import write_bag
from shelfpick.datasets.extrinsics import Extrinsics, load_extrinsics

__all__ = ["BagError", "Extrinsics", "bag_topics", "load_extrinsics", "read_bag", "world_from_base", "write_bag"]
