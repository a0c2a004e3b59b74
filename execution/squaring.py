"""What closing the pads does to a box grasped off its face normal: it turns it square.

Two flat pads closing on a box whose faces are not parallel to them meet it at two corners and
turn it until a face lies flat on each pad. The graspability model accepts any approach
within the stroke, up to tens of degrees off a face normal, and does not follow the turn; but
a corner sweeping through that turn can shove a neighbour standing a few millimetres away, and
a tall thin neighbour falls over. The hook therefore tries first the directions whose turn
keeps the box clear of its neighbours.
"""

from __future__ import annotations

import math

from shelfpick.config import Config
from shelfpick.geometry import footprint, footprint_distance
from shelfpick.planning.model import GraspModel, bits
from shelfpick.scene import SceneObject

QUARTER = math.pi / 2


def squaring_turn(obj: SceneObject, phi: float) -> float:
    """The yaw change [rad] closing pads across approach φ give the object: the smallest turn
    that brings one of a box's axes onto φ; 0 for round objects (a cup's body is round, and its
    handle takes no part in the grip)."""
    if obj.shape != "box":
        return 0.0
    off = (obj.yaw - phi + QUARTER / 2) % QUARTER - QUARTER / 2
    return -off


def turns_into_neighbour(model: GraspModel, q: int, remaining: int, phi: float, config: Config) -> bool:
    """Whether q's turn while the pads close across φ brings it within `squaring_clearance` of
    a remaining object, closer than it already stands (the turn is followed in steps of
    `squaring_step_deg`)."""
    g = config.sim.grasp
    obj = model.scene.objects[q]
    turn = squaring_turn(obj, phi)
    if turn == 0.0:
        return False
    mode = config.model.footprint
    others = [footprint(model.obstacles.objects[i], mode) for i in bits(remaining & ~(1 << q))]
    if not others:
        return False
    steps = max(1, math.ceil(abs(math.degrees(turn)) / g.squaring_step_deg))
    here = footprint(obj, mode)
    for other in others:
        limit = min(g.squaring_clearance, footprint_distance(here, other))
        for k in range(1, steps + 1):
            turned = footprint(obj.moved(yaw=obj.yaw + turn * k / steps), mode)
            if footprint_distance(turned, other) < limit - config.model.geometry_eps:
                return True
    return False
