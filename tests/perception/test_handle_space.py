"""Where a hidden handle could be (perception/handle_space.py), on hand-made depth images: a
camera at the board's height looking straight along +y at a round object 0.6 m away."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shelfpick.config import load_config
from shelfpick.frame import Frame, Intrinsics
from shelfpick.perception.handle_space import handle_seen_anywhere, open_directions, rule_out_hidden_handles
from shelfpick.perception.perceive import Detection, ViewDetections
from shelfpick.perception.shape_fit import ShapeFit
from shelfpick.scene import PoseSigma, SceneObject

HC = load_config(None).perception.hidden_handle
K = Intrinsics(640, 480, 600.0, 600.0, 320.0, 240.0)
R, H, Y = 0.0305, 0.101, 0.6  # the body: radius, height, distance straight ahead of the camera


def _frame(depth_left: float, depth_right: float) -> Frame:
    """The camera at (0, 0, 0.05) looking along world +y (image right = world +x, image down =
    world -z); each half of the image reads one depth (m)."""
    pose = np.eye(4)
    pose[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    pose[:3, 3] = [0.0, 0.0, 0.05]
    depth = np.empty((K.height, K.width), np.uint16)
    depth[:, : int(K.cx)] = round(depth_left * 1000)
    depth[:, int(K.cx) :] = round(depth_right * 1000)
    return Frame(np.zeros((K.height, K.width, 3), np.uint8), depth, K, pose, 0)


def _cup(handle_seen: bool = False) -> tuple[Detection, SceneObject]:
    fit = ShapeFit("cup", 0.0, Y, 1.0, None, R, H, 0.001, 0.4, 0.001, 1.047, handle_seen=handle_seen)
    obj = SceneObject("?", "cup", 0.0, Y, 1.0, radius=R, height=H, pose_sigma=PoseSigma(0.001, 0.001, 1.047, (0.002,)))
    return Detection(None, fit), obj


def test_every_direction_seen_through_leaves_none_open():
    # a wall 2 m away everywhere: whichever way a handle pointed, the camera would have met it
    # before the wall (its points are 0.55-0.65 m away)
    assert not open_directions(0.0, Y, R, H, [(_frame(2.0, 2.0), 0.0)], HC).any()


def test_a_nearer_surface_everywhere_leaves_every_direction_open():
    # something at 0.5 m hides all of it: nothing was seen through
    assert open_directions(0.0, Y, R, H, [(_frame(0.5, 0.5), 0.0)], HC).all()


def test_only_the_hidden_side_stays_open():
    # the left half of the image sees the far wall, the right half something nearer: a handle
    # pointing to world -x (image left) would have been seen, one pointing to +x not. Directions
    # are every 3° from +x; those with cos >= 0 (-90°..90°, 61 of 120; at ±90° the handle's
    # line projects onto the middle column, which is in the right half) stay open
    open_ = open_directions(0.0, Y, R, H, [(_frame(2.0, 0.5), 0.0)], HC)
    angles = np.arange(0.0, 360.0, HC.step_deg)
    assert len(open_) == 120
    assert open_.sum() == 61
    assert open_[angles == 0.0].item() and not open_[angles == 180.0].item()
    # a second view that sees through the other half rules those out too
    both = open_directions(0.0, Y, R, H, [(_frame(2.0, 0.5), 0.0), (_frame(0.5, 2.0), 0.0)], HC)
    assert not both.any()


def test_the_board_height_shifts_the_points():
    # the board 10 cm lower than the frame's z = 0: the handle's points are 10 cm lower too, and
    # a depth image whose upper half (world z above 0.05) reads far leaves them hidden
    frame = _frame(0.5, 0.5)
    depth = frame.depth_mm.copy()
    depth[: int(K.cy)] = 2000
    frame = Frame(frame.rgb, depth, K, frame.world_from_camera, 0)
    assert not open_directions(0.0, Y, R, H, [(frame, 0.0)], HC).any()
    assert open_directions(0.0, Y, R, H, [(frame, -0.1)], HC).all()


def test_a_cup_with_nowhere_for_its_handle_is_a_cylinder():
    det, obj = _cup()
    out = rule_out_hidden_handles(ViewDetections([det], [obj], []), [(_frame(2.0, 2.0), 0.0)], HC)
    assert out.objects[0].shape == "cylinder" and out.objects[0].yaw == 0.0
    assert out.detections[0].fit.shape == "cylinder"
    assert out.objects[0].pose_sigma.yaw == pytest.approx(math.pi / math.sqrt(3.0))
    assert (out.objects[0].x, out.objects[0].radius, out.objects[0].height) == (0.0, R, H)


@pytest.mark.parametrize(
    "case",
    ["a direction is left open", "its handle was seen", "the rule is off"],
)
def test_a_cup_stays_a_cup(case):
    det, obj = _cup(handle_seen=case == "its handle was seen")
    frame = _frame(2.0, 0.5) if case == "a direction is left open" else _frame(2.0, 2.0)
    hc = HC.model_copy(update={"enabled": case != "the rule is off"})
    out = rule_out_hidden_handles(ViewDetections([det], [obj], []), [(frame, 0.0)], hc)
    assert out.objects == [obj] and out.detections[0].fit.shape == "cup"


def _handle_patch_frame() -> Frame:
    """A far wall (2 m) with a patch at 0.6 m where a handle rooted in the wall and pointing
    along world +x stands: columns 350-379 (x = 0.030-0.059 m: 0.6 m / 600 px = 1 mm a pixel)
    and rows 205-275 (z = 0.085 down to 0.015 m; the camera is at z = 0.05)."""
    frame = _frame(2.0, 2.0)
    depth = frame.depth_mm.copy()
    depth[205:276, 350:380] = 600
    return Frame(frame.rgb, depth, K, frame.world_from_camera, 0)


# the patch's points in a handle's place: x from r + 0.008 = 0.0385 (column 359) to 0.059
# (column 379), z from 0.3 h = 0.0303 to 0.8 h = 0.0808 (rows 259 up to 210); the 5 x 5 median
# takes pixels off the patch's corners only, all outside these
PATCH_POINTS = 21 * 50
# their direction: the patch is the handle's face towards the camera (at y = 0.6); its middle
# line is `evidence_half_width` behind it, at y = 0.605, and the points reach 0.049 m out on
# average (columns 359-379): the handle points atan(0.005 / 0.049) to the +y side of +x
PATCH_DIRECTION = math.atan2(0.005, 0.049)


def test_points_in_a_handles_place_are_counted_with_their_direction():
    cyl = SceneObject("?", "cylinder", 0.0, Y, 0.0, radius=R, height=H)
    count, direction = handle_seen_anywhere(cyl, [], [(_handle_patch_frame(), 0.0)], HC)
    assert count == PATCH_POINTS
    assert HC.evidence_half_width == 0.005
    assert direction == pytest.approx(PATCH_DIRECTION, abs=1e-5)
    # the same points on a neighbour's footprint are the neighbour's
    neighbour = SceneObject("?", "box", 0.05, Y, 0.0, size=(0.03, 0.03, 0.1))
    assert handle_seen_anywhere(cyl, [neighbour], [(_handle_patch_frame(), 0.0)], HC)[0] == 0


def test_a_cup_with_a_handle_in_the_depth_points_it_there():
    det, cup_ = _cup()  # its yaw guessed at 1 rad
    hc = HC.model_copy(update={"evidence_min_points": PATCH_POINTS})
    out = rule_out_hidden_handles(ViewDetections([det], [cup_], []), [(_handle_patch_frame(), 0.0)], hc)
    assert out.objects[0].shape == "cup" and out.objects[0].yaw == pytest.approx(PATCH_DIRECTION, abs=1e-5)
    assert out.detections[0].fit.handle_seen and out.objects[0].pose_sigma.yaw == hc.evidence_sigma_yaw
    # one point fewer than asked for: the guess stands, and the far wall everywhere else does
    # not leave the handle nowhere to be (the patch's own direction stays open)
    hc = HC.model_copy(update={"evidence_min_points": PATCH_POINTS + 1})
    out = rule_out_hidden_handles(ViewDetections([det], [cup_], []), [(_handle_patch_frame(), 0.0)], hc)
    assert out.objects == [cup_] and not out.detections[0].fit.handle_seen


def test_a_cylinder_is_not_made_a_cup_by_points_beside_it():
    fit = ShapeFit("cylinder", 0.0, Y, 0.0, None, R, H, 0.001, 0.4, 0.001, 1.8)
    cyl = SceneObject("?", "cylinder", 0.0, Y, 0.0, radius=R, height=H)
    out = rule_out_hidden_handles(ViewDetections([Detection(None, fit)], [cyl], []), [(_handle_patch_frame(), 0.0)], HC)
    assert out.objects == [cyl]
