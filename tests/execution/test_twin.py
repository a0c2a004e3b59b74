"""The digital twin's comparison with a recording and its first look, worked by hand (no physics)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from shelfpick.execution.perceivers import Perceiver
from shelfpick.execution.twin import compare_depth
from shelfpick.frame import Frame, Intrinsics
from tests.helpers import cyl, make_scene

K = Intrinsics(8, 6, 100.0, 100.0, 4.0, 3.0)
# looking straight down at the board from 0.3 m above the middle of the shelf: every pixel sees it
DOWN = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.2], [0.0, 0.0, -1.0, 0.3], [0.0, 0.0, 0.0, 1.0]])


def _frame(depth_mm) -> Frame:
    return Frame(np.zeros((6, 8, 3), np.uint8), np.asarray(depth_mm, np.uint16), K, DOWN, 0)


def test_depth_is_compared_pixel_for_pixel_over_the_shelf(config):
    recorded = np.full((6, 8), 300)
    twin = recorded.copy()
    twin[:3] = 302  # 24 pixels 2 mm farther
    twin[3:, :4] = 285  # 12 pixels 15 mm nearer: something standing on the board in the twin
    twin[5, 7] = 340  # one pixel 40 mm off
    twin[5, 6] = 0  # no reading: not compared
    check = compare_depth(_frame(recorded), _frame(twin), config)
    assert check.pixels == 47
    # |diff|: 10 × 0, 24 × 2, 12 × 15, 1 × 40 -> the 24th of 47 sorted is 2
    assert check.median_mm == 2.0
    assert check.off_share == 1 / 47  # beyond sim.twin.off_mm (20 mm)
    assert np.isnan(check.diff_mm[5, 6]) and check.diff_mm[5, 7] == 40.0
    # over the objects alone: the pixels where either image shows a point above the board
    assert check.object_pixels == 12 and check.objects_median_mm == 15.0


def test_points_outside_the_shelf_are_not_compared(config):
    far = np.full((6, 8), 2000)  # 1.7 m below the board: neither image shows the shelf there
    check = compare_depth(_frame(far), _frame(far + 5), config)
    assert check.pixels == 0 and check.median_mm is None and check.off_share is None


def test_the_recordings_perception_stands_until_the_first_removal(config):
    first = make_scene([cyl("t", 0.0, 0.2), cyl("o1", 0.1, 0.1)])
    later = make_scene([cyl("t", 0.01, 0.21)])
    world = SimpleNamespace(current_scene=lambda present: later)
    look = Perceiver("truth", config, 0, first=first)
    assert look(world, ["t", "o1"]) is first
    assert look(world, ["o1", "t"]) is first  # a look again before anything moved
    assert look(world, ["t"]) is later
    assert look(world, ["t", "o1"]) is later  # once the world changed, the recording is history
