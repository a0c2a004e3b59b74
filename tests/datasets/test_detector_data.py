"""The detector's training frames: labels that agree with the scene and its rendering, and a
dataset the same for the same seed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shelfpick.config import load_config
from shelfpick.datasets.detector_data import labelled_scene_frames, scene_plan
from shelfpick.geometry import circumradius
from shelfpick.perception.detector_input import filtered_depth, pixels_to_world
from shelfpick.scene_io import scene_from_dict


def _small(config, mounts=("fixed",), n=(4, 4)):
    d = config.detector
    data = d.data.model_copy(update={"n_objects": n, "mounts": list(mounts)})
    return config.model_copy(update={"detector": d.model_copy(update={"data": data})})


@pytest.fixture(scope="module")
def frame_and_config():
    config = _small(load_config())
    return labelled_scene_frames(3, 11, config)[0], config


def test_labels_name_the_scene_objects_and_the_instance_map_uses_their_indices(frame_and_config):
    f, _ = frame_and_config
    scene = scene_from_dict(f.labels["scene"])
    objects = f.labels["objects"]
    assert [o["id"] for o in objects] == [o.id for o in scene.objects]
    assert set(np.unique(f.instances)) <= {-1, *range(len(objects))}
    for o, truth in zip(objects, scene.objects):
        assert o["shape"] == truth.shape
        assert math.hypot(o["x"] - truth.x, o["y"] - truth.y) < 0.005  # settled where it was put
        assert int((f.instances == o["index"]).sum()) == o["visible_pixels"]
        assert 0.0 <= o["visible_fraction"] <= 1.0
        assert (o["visible_pixels"] > 0) == (o["visible_fraction"] > 0)


def test_each_objects_pixels_see_points_on_that_object(frame_and_config):
    f, config = frame_and_config
    frame = f.frame()
    depth = filtered_depth(frame, 1)
    scene = scene_from_dict(f.labels["scene"])
    for o, truth in zip(f.labels["objects"], scene.objects):
        rows, cols = np.nonzero((f.instances == o["index"]) & (depth > 0))
        if len(rows) < 50:
            continue
        pts = pixels_to_world(frame, rows.astype(np.float32), cols.astype(np.float32), depth[rows, cols])
        reach = np.hypot(pts[:, 0] - o["x"], pts[:, 1] - o["y"])
        # within the object's circumradius, give or take the sensor noise at the back of the shelf
        assert np.quantile(reach, 0.95) < circumradius(truth) + 0.01
        assert np.quantile(pts[:, 2], 0.95) < truth.top + 0.01


def test_scene_plans_are_a_function_of_the_seed():
    config = load_config()
    assert scene_plan(5, 1, config) == scene_plan(5, 1, config)
    assert scene_plan(5, 1, config) != scene_plan(5, 2, config)
    lo, hi = config.detector.data.n_objects
    assert all(lo <= scene_plan(i, 0, config)["n"] <= hi for i in range(20))


def test_same_seed_same_frames():
    config = _small(load_config(), n=(3, 3))
    a, b = labelled_scene_frames(0, 4, config)[0], labelled_scene_frames(0, 4, config)[0]
    assert np.array_equal(a.depth_mm, b.depth_mm) and np.array_equal(a.instances, b.instances)
    assert a.labels == b.labels
