"""Perception stage: RGB-D frames to fitted shapes and a valid scene file.

`__all__` is what the other stages, the CLI and the tests may rely on; everything else in the
stage's modules can change without notice. The names are loaded on first use, not here: the
point cloud needs open3d, which takes over a second to import, and a caller that only wants a
shape fit, or the CLI building its options, should not pay for it.

No name here is also a module's name: importing a submodule sets the package attribute of that
name to the module, so which of the two a caller got would depend on import order. That is why
the one-frame `perceive` function is not listed (it is `shelfpick.perception.perceive.perceive`),
and why the box and round fits live in box_fit / round_fit.
"""

from __future__ import annotations

from shelfpick.exports import lazy_exports

# public name -> the module of this package that defines it
_HOME = {
    # a frame to a scene
    "Detection": "perceive",
    "Perceived": "perceive",
    "ViewDetections": "perceive",
    "assemble": "perceive",
    "detect": "perceive",
    "detect_geometric": "perceive",
    "at_border": "perceive",
    "to_object": "perceive",
    # the learned detector
    "DETECTORS": "detectors",
    "DETECTOR_SUMMARIES": "detectors",
    "network_input": "detector_input",
    "DetectorNet": "detector_net",
    "load_detector": "detector_net",
    "save_detector": "detector_net",
    "default_weights_path": "detector_net",
    "detect_learned": "detector_infer",
    "learned_objects": "detector_infer",
    "join_handles": "handle_join",
    "join_split": "split_join",
    "train_detector": "detector_train",
    "occlusion": "perceive",
    "perceive_views": "perceive",
    "yaw_error": "perceive",
    "fuse_views": "fuse",
    "merged_box": "fuse",
    "same_object": "fuse",
    "hidden_handle": "fuse",
    "handle_seen_anywhere": "handle_space",
    "open_directions": "handle_space",
    "rule_out_hidden_handles": "handle_space",
    "LookTracker": "track",
    "noisy_scene": "noise",
    # the steps on the way
    "instance_points": "cloud",
    "shelf_cloud": "cloud",
    "world_points": "cloud",
    "Instance": "segment",
    "colour_chromaticity": "segment",
    "instances": "segment",
    "Look": "appearance",
    "TARGET_RULES": "target_rules",
    "TargetImage": "target_image",
    "choose_by_image": "target_image",
    "read_target_image": "target_image",
    "build_scene": "scene_build",
    "choose_target": "scene_build",
    "make_valid": "scene_build",
    # one object's shape
    "ShapeFit": "shape_fit",
    "UNKNOWN_YAW_SIGMA": "shape_fit",
    "classify_and_fit": "classify",
    "fit_box": "box_fit",
    "fit_circle": "round_fit",
    "fit_cup": "round_fit",
    "fit_cylinder": "round_fit",
}

__all__, __getattr__, __dir__ = lazy_exports(__name__, _HOME)
