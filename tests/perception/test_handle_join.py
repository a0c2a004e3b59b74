"""A cup's handle split off as an instance of its own is joined back to its cup
(perception/handle_join.py), and the fit of the joined points measures the handle's yaw.

The cup is ray-cast (shelfpick.datasets.synthetic_views) with its handle seen obliquely; the
split is the one the network's votes make on printed cups: the handle's points in one
instance, the body's in another."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shelfpick.config import load_config
from shelfpick.perception.detector_infer import LearnedObject
from shelfpick.perception.handle_join import is_handle_of, join_handles
from shelfpick.perception.round_fit import fit_cup
from tests.perception.test_shape_fitting import CAMERA, FIT, cup_obj, cyl_obj, render

DECODE = load_config().detector.decode
CUP_PROBS = np.array([0.02, 0.08, 0.90])
BOX_PROBS = np.array([0.80, 0.15, 0.05])
X, Y, R, H = 0.05, 0.2, 0.032, 0.11
AWAY = math.atan2(Y - CAMERA[1], X - CAMERA[0])  # where a hidden handle is guessed


def learned(points: np.ndarray, probs: np.ndarray, x: float, y: float, yaw: float, diameter: float) -> LearnedObject:
    """A decoded instance over `points` (its pixels stand for them one to one)."""
    pixels = np.stack([np.arange(len(points)), np.zeros(len(points), int)], 1)
    return LearnedObject(probs, x, y, yaw, (diameter, diameter, H), pixels, 0.5)


def around(distance: float) -> tuple[float, float]:
    """A point `distance` from the cup's axis, beside it as the camera sees it."""
    return X + distance * math.cos(AWAY + 1.2), Y + distance * math.sin(AWAY + 1.2)


@pytest.fixture(scope="module")
def split_cup():
    """(body points, handle points, true yaw) of a cup whose handle the camera sees obliquely."""
    yaw = AWAY + math.radians(135.0)
    pts, handle = render(cup_obj(X, Y, yaw, R, H), np.random.default_rng(3), sigma=0.001)
    assert handle.sum() > 100
    return pts[~handle], pts[handle], yaw


def test_the_body_alone_has_no_handle_and_the_joined_points_give_its_yaw(split_cup):
    body, handle, yaw = split_cup
    assert not fit_cup(body, CAMERA, FIT).handle_seen
    objects, points = join_handles(
        [learned(body, CUP_PROBS, X, Y, AWAY, 2 * R), learned(handle, BOX_PROBS, X + 0.04, Y + 0.05, 0.0, 0.06)],
        [body, handle],
        DECODE,
    )
    assert len(objects) == len(points) == 1
    assert len(objects[0].pixels) == len(body) + len(handle)
    assert objects[0].shape == "cup" and objects[0].yaw == AWAY  # the network's pose is kept
    fit = fit_cup(points[0], CAMERA, FIT)
    assert fit.handle_seen
    assert abs(math.remainder(fit.yaw - yaw, 2 * math.pi)) < math.radians(5.0)


def test_the_handle_is_joined_whichever_comes_first(split_cup):
    body, handle, _ = split_cup
    objects, _ = join_handles(
        [learned(handle, BOX_PROBS, X + 0.04, Y + 0.05, 0.0, 0.06), learned(body, CUP_PROBS, X, Y, AWAY, 2 * R)],
        [handle, body],
        DECODE,
    )
    assert [len(o.pixels) for o in objects] == [len(body) + len(handle)]


def test_the_inputs_are_not_changed(split_cup):
    body, handle, _ = split_cup
    cup = learned(body, CUP_PROBS, X, Y, AWAY, 2 * R)
    join_handles([cup, learned(handle, BOX_PROBS, X, Y, 0.0, 0.06)], [body, handle], DECODE)
    assert len(cup.pixels) == len(body)


def test_a_part_beside_a_cylinder_is_left_alone(split_cup):
    # only a cup has a handle: the network's class decides (a sure cylinder)
    body, handle, _ = split_cup
    objects, _ = join_handles(
        [learned(body, np.array([0.05, 0.9, 0.05]), X, Y, 0.0, 2 * R), learned(handle, BOX_PROBS, X, Y, 0.0, 0.06)],
        [body, handle],
        DECODE,
    )
    assert len(objects) == 2


def test_a_handle_is_joined_to_a_body_the_network_was_unsure_was_a_cup(split_cup):
    # the body's votes without the handle: classed a cylinder, the cup a close second
    body, handle, _ = split_cup
    unsure = np.array([0.08, 0.49, 0.43])
    assert unsure[2] >= DECODE.handle_cup_prob
    objects, points = join_handles(
        [learned(body, unsure, X, Y, 0.0, 2 * R), learned(handle, CUP_PROBS, X + 0.01, Y + 0.05, 0.0, 0.06)],
        [body, handle],
        DECODE,
    )
    assert len(objects) == 1 and len(points[0]) == len(body) + len(handle)
    # the same with the cup's probability under handle_cup_prob: left alone
    sure = np.array([0.08, 1.0 - 0.5 * DECODE.handle_cup_prob - 0.08, 0.5 * DECODE.handle_cup_prob])
    objects, _ = join_handles(
        [learned(body, sure, X, Y, 0.0, 2 * R), learned(handle, CUP_PROBS, X + 0.01, Y + 0.05, 0.0, 0.06)],
        [body, handle],
        DECODE,
    )
    assert len(objects) == 2


def test_a_part_above_the_rim_is_no_handle(split_cup):
    # a taller neighbour seen past the cup shows above the rim; a handle hangs below it
    body, handle, _ = split_cup
    raised = handle + np.array([0.0, 0.0, 2 * DECODE.handle_attach + 0.5 * H])
    assert not is_handle_of(raised, body, (X, Y), R, DECODE)
    assert is_handle_of(handle, body, (X, Y), R, DECODE)


def test_a_part_standing_off_the_wall_is_no_handle(split_cup):
    # a thin rod 2 cm behind the wall, within the handle's reach and below the rim, touches nothing
    body, _, _ = split_cup
    r_rod = 0.006
    at = R + 0.02 + r_rod
    rod, _ = render(cyl_obj(*around(at), r_rod, 0.08), np.random.default_rng(4))
    assert np.hypot(rod[:, 0] - X, rod[:, 1] - Y).max() < R + DECODE.handle_margin
    assert not is_handle_of(rod, body, (X, Y), R, DECODE)


def test_a_part_far_out_is_no_handle(split_cup):
    # a neighbour's wall beyond the handle's reach
    body, _, _ = split_cup
    at = R + DECODE.handle_margin + 0.03
    far, _ = render(cyl_obj(*around(at), 0.025, 0.08), np.random.default_rng(5))
    assert not is_handle_of(far, body, (X, Y), R, DECODE)


def test_a_part_as_large_as_the_cup_is_not_taken_for_its_handle(split_cup):
    body, handle, _ = split_cup
    big = np.repeat(handle, int(math.ceil(len(body) / len(handle))), axis=0)
    assert len(big) > DECODE.handle_max_share * len(body)
    objects, _ = join_handles(
        [learned(body, CUP_PROBS, X, Y, AWAY, 2 * R), learned(big, BOX_PROBS, X, Y, 0.0, 0.06)], [body, big], DECODE
    )
    assert len(objects) == 2
