"""One object the network's votes split into two instances of a view is joined back
(perception/split_join.py), and two objects side by side are not.

The boxes are ray-cast (shelfpick.datasets.synthetic_views); the split is the one the votes
make on a long box seen obliquely: its points cut across its long side, each part with a
centre the network placed inside the whole box's footprint."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shelfpick.perception.box_fit import fit_box
from shelfpick.perception.detector_infer import LearnedObject
from shelfpick.perception.split_join import centre_inside, join_split
from tests.perception.test_shape_fitting import CAMERA, FIT, PIXEL_RAD, box_obj, centre_error, render

BOX_PROBS = np.array([0.9, 0.05, 0.05])
ROUND_PROBS = np.array([0.1, 0.8, 0.1])
GAP = 0.01
GAIN = 0.9
YAW = math.radians(30.0)
LONG = box_obj(0.05, 0.22, YAW, 0.112, 0.049, 0.126)


def learned(index: np.ndarray, x: float, y: float, size=(0.08, 0.05, 0.126)) -> LearnedObject:
    """A decoded instance over the points at `index` (its pixels stand for them one to one)."""
    pixels = np.stack([index, np.zeros(len(index), int)], 1)
    return LearnedObject(BOX_PROBS, x, y, YAW, size, pixels, 0.5)


def fitter(points: np.ndarray):
    """The refit join_split calls: a box fitted to the instance's points, and those points."""

    def refit(obj: LearnedObject):
        pts = points[obj.pixels[:, 0]]
        return fit_box(pts, CAMERA, FIT, pixel_angle=PIXEL_RAD), pts

    return refit


def halves(points: np.ndarray, obj: dict) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the points on either side of the box's middle, across its long side."""
    along = (points[:, 0] - obj["x"]) * math.cos(obj["yaw"]) + (points[:, 1] - obj["y"]) * math.sin(obj["yaw"])
    return np.nonzero(along < 0.0)[0], np.nonzero(along >= 0.0)[0]


@pytest.fixture(scope="module")
def split_box():
    pts, _ = render(LONG, np.random.default_rng(5), sigma=5e-4)
    front, back = halves(pts, LONG)
    # the votes of each part land 1.8 cm from the middle along the long side, 3.6 cm apart:
    # inside the 8 cm long footprint the network predicts for the other part (on the printed
    # benchmark's split box, 3.85 cm apart in 8.3 cm)
    c, s = math.cos(YAW), math.sin(YAW)
    parts = [
        learned(front, LONG["x"] - 0.018 * c, LONG["y"] - 0.018 * s),
        learned(back, LONG["x"] + 0.018 * c, LONG["y"] + 0.018 * s),
    ]
    return pts, parts


def test_the_two_parts_of_a_split_box_are_joined_and_fit_the_whole_box(split_box):
    pts, parts = split_box
    refit = fitter(pts)
    fitted = [refit(o) for o in parts]
    assert all(centre_error(f, LONG) > 0.02 for f, _ in fitted)  # each part alone is a short box beside it
    objects, fits = join_split(parts, fitted, refit, GAP)
    assert len(objects) == len(fits) == 1
    assert len(objects[0].pixels) == len(pts)
    fit = fits[0][0]
    assert centre_error(fit, LONG) < 0.005
    assert max(fit.size[:2]) == pytest.approx(0.112, abs=0.005)


def test_nothing_is_joined_with_the_gap_zero(split_box):
    pts, parts = split_box
    refit = fitter(pts)
    objects, _ = join_split(parts, [refit(o) for o in parts], refit, 0.0)
    assert len(objects) == 2


def test_two_boxes_side_by_side_stay_two():
    # two 5 cm boxes touching along a side, fronts flush: one surface runs across the border,
    # but each centre lies outside the other's footprint
    a = box_obj(0.025, 0.2, 0.0, 0.05, 0.06, 0.12)
    b = box_obj(0.0755, 0.2, 0.0, 0.05, 0.06, 0.12)
    pa, _ = render(a, np.random.default_rng(6), sigma=5e-4)
    pb, _ = render(b, np.random.default_rng(7), sigma=5e-4)
    pts = np.concatenate([pa, pb])
    ia, ib = np.arange(len(pa)), len(pa) + np.arange(len(pb))
    size = (0.05, 0.06, 0.12)
    parts = [
        LearnedObject(BOX_PROBS, a["x"], a["y"], 0.0, size, np.stack([ia, 0 * ia], 1), 0.5),
        LearnedObject(BOX_PROBS, b["x"], b["y"], 0.0, size, np.stack([ib, 0 * ib], 1), 0.5),
    ]
    refit = fitter(pts)
    fitted = [refit(o) for o in parts]
    assert len(join_split(parts, fitted, refit, GAP)[0]) == 2
    # nor by the fit alone: each part is a whole box already, so the union fits no better
    assert len(join_split(parts, fitted, refit, GAP, GAIN)[0]) == 2


def test_a_box_top_split_from_its_walls_is_joined_by_the_better_fit_alone():
    # a 95 x 40 mm box seen obliquely, its top one instance and its walls another, each taken
    # by the network for a 57 mm can: the centres (at each part's own points) lie outside each
    # other's discs, and only the union's fit tells that they are one box
    deep = box_obj(0.02, 0.25, math.radians(85.0), 0.095, 0.04, 0.12)
    pts, _ = render(deep, np.random.default_rng(11), sigma=5e-4)
    is_top = pts[:, 2] >= pts[:, 2].max() - 0.004
    top, walls = np.nonzero(is_top)[0], np.nonzero(~is_top)[0]
    parts = [
        LearnedObject(ROUND_PROBS, *pts[i, :2].mean(0), 0.0, (0.057, 0.057, 0.12), np.stack([i, 0 * i], 1), 0.5)
        for i in (walls, top)
    ]
    assert not any(centre_inside(a, b.x, b.y) for a, b in (parts, parts[::-1]))
    refit = fitter(pts)
    fitted = [refit(o) for o in parts]
    assert len(join_split(parts, fitted, refit, GAP)[0]) == 2
    objects, fits = join_split(parts, fitted, refit, GAP, GAIN)
    assert len(objects) == 1 and len(objects[0].pixels) == len(pts)
    assert fits[0][0].residual <= GAIN * min(f.residual for f, _ in fitted)
    assert centre_error(fits[0][0], deep) < min(centre_error(f, deep) for f, _ in fitted)


def test_parts_whose_union_fits_worse_stay_apart():
    # a box and, touching its corner, another turned 40° whose predicted footprint (too large)
    # takes in the first one's centre: the union is no one box
    a = box_obj(0.0, 0.2, 0.0, 0.06, 0.06, 0.12)
    b = box_obj(0.062, 0.21, math.radians(40.0), 0.05, 0.05, 0.12)
    pa, _ = render(a, np.random.default_rng(8), sigma=5e-4)
    pb, _ = render(b, np.random.default_rng(9), sigma=5e-4)
    pts = np.concatenate([pa, pb])
    ia, ib = np.arange(len(pa)), len(pa) + np.arange(len(pb))
    parts = [
        LearnedObject(BOX_PROBS, a["x"], a["y"], 0.0, (0.06, 0.06, 0.12), np.stack([ia, 0 * ia], 1), 0.5),
        LearnedObject(BOX_PROBS, b["x"], b["y"], 0.0, (0.16, 0.06, 0.12), np.stack([ib, 0 * ib], 1), 0.5),
    ]
    assert centre_inside(parts[1], a["x"], a["y"])
    refit = fitter(pts)
    fitted = [refit(o) for o in parts]
    union = refit(
        LearnedObject(BOX_PROBS, 0.0, 0.2, 0.0, (0.06, 0.06, 0.12), np.stack([np.arange(len(pts))] * 2, 1), 0.5)
    )
    assert union[0].residual > max(f.residual for f, _ in fitted)
    objects, _ = join_split(parts, fitted, refit, GAP)
    assert len(objects) == 2


def test_centre_inside_a_box_and_a_disc():
    box = LearnedObject(BOX_PROBS, 0.0, 0.0, math.radians(90.0), (0.10, 0.04, 0.1), np.zeros((1, 2), int), 0.5)
    assert centre_inside(box, 0.0, 0.045) and not centre_inside(box, 0.045, 0.0)
    disc = LearnedObject(np.array([0.05, 0.9, 0.05]), 0.0, 0.0, 0.0, (0.06, 0.06, 0.1), np.zeros((1, 2), int), 0.5)
    assert centre_inside(disc, 0.02, 0.02) and not centre_inside(disc, 0.03, 0.02)
