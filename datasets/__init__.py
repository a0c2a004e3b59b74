"""Data and recipes: random scene generation as in the paper (Sec. IV-A2), and RGB-D recordings
as ROS bags.

`__all__` is what the other stages, the CLI and the tests may rely on. The names are loaded on
first use, not here: the bag reader and writer need rosbags (a third of a second to import) and
the CLI imports `bag_formats` at start-up to build its --format choices.
"""

from __future__ import annotations

from shelfpick.exports import lazy_exports

# public name -> the module of this package that defines it
_HOME = {
    "expected_fill": "generator",
    "generate_scene": "generator",
    "generator_workspace": "generator",
    "LabelledFrame": "detector_data",
    "dataset_frames": "detector_data",
    "generate_dataset": "detector_data",
    "labelled_scene_frames": "detector_data",
    "read_frame": "detector_data",
    "scene_plan": "detector_data",
    "BagError": "bag_common",
    "bag_topics": "bag_reader",
    "read_bag": "bag_reader",
    "write_bag": "bag_writer",
    "Extrinsics": "extrinsics",
    "load_extrinsics": "extrinsics",
    "TfTree": "tf_tree",
    "TfLookupError": "tf_tree",
    "register_depth": "depth_registration",
    "BAG_FORMATS": "bag_formats",
    "BAG_FORMAT_NAMES": "bag_formats",
    "BagFormat": "bag_formats",
    "ROS_DISTROS": "bag_formats",
    "ROS_DISTRO_NAMES": "bag_formats",
    "DEFAULT_ROS_DISTRO": "bag_formats",
    "RosDistro": "bag_formats",
    "PACKAGE_PHOTOS": "package_photos",
    "gather_photos": "package_photos",
}

__all__, __getattr__, __dir__ = lazy_exports(__name__, _HOME)
