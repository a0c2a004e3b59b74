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
from weakref import WeakKeyDictionary

from shelfpick.config import Config
from shelfpick.geometry import circumradius, footprint, footprint_distance
from shelfpick.planning.model import GraspModel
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


def _sweeps(obj: SceneObject, turn: float, other: list, config: Config) -> bool:
    """Whether `obj`'s footprint, turned by `turn` in steps of `squaring_step_deg`, comes within
    `squaring_clearance` of the footprint `other`, closer than it already stands."""
    g, mode = config.sim.grasp, config.model.footprint
    steps = max(1, math.ceil(abs(math.degrees(turn)) / g.squaring_step_deg))
    limit = min(g.squaring_clearance, footprint_distance(footprint(obj, mode), other))
    for k in range(1, steps + 1):
        turned = footprint(obj.moved(yaw=obj.yaw + turn * k / steps), mode)
        if footprint_distance(turned, other) < limit - config.model.geometry_eps:
            return True
    return False


def _cover(obj: SceneObject) -> float:
    """A radius about the object's centre that holds its whole footprint in either footprint
    mode (a cup's handle corners stand a little beyond `circumradius`)."""
    if obj.shape == "cup":
        assert obj.radius is not None
        return max(circumradius(obj), math.hypot(obj.radius + obj.handle_length, obj.handle_width / 2))
    return circumradius(obj)


def swept_mask(model: GraspModel, q: int, phi: float, config: Config) -> int:
    """The objects (a bit mask over the model's objects, q never in it) that q's turn while the
    pads close across φ brings within `squaring_clearance` of, closer than they stand."""
    obj = model.scene.objects[q]
    turn = squaring_turn(obj, phi)
    if turn == 0.0:
        return 0
    mode = config.model.footprint
    # a turn about the centre keeps the footprint within its circumscribed circle: a neighbour
    # whose own circle stays `squaring_clearance` beyond it cannot be swept (exact, and it spares
    # the polygon distances that made up half of a motion-checked plan's time)
    reach = _cover(obj) + config.sim.grasp.squaring_clearance
    return sum(
        1 << i
        for i, other in enumerate(model.obstacles.objects)
        if i != q
        and math.hypot(other.x - obj.x, other.y - obj.y) - _cover(other) < reach
        and _sweeps(obj, turn, footprint(other, mode), config)
    )


def turns_into_neighbour(model: GraspModel, q: int, remaining: int, phi: float, config: Config) -> bool:
    """Whether q's turn while the pads close across φ brings it within `squaring_clearance` of
    a remaining object, closer than it already stands."""
    return bool(swept_mask(model, q, phi, config) & remaining)


_SWEPT: WeakKeyDictionary[GraspModel, tuple[Config, dict[tuple[int, int], int]]] = WeakKeyDictionary()


def bin_swept_mask(model: GraspModel, q: int, k: int, config: Config) -> int:
    """`swept_mask` of q along bin k (0 for a bin q cannot be grasped along), kept per model,
    object and bin: the hook asks for its direction tries on every query of a search, cache
    hits included, and what a turn sweeps does not depend on which objects are still there
    (only which of them count). Per bin, not per object: a state asks only about its free
    bins within reach, and the polygon sweeps of the others were most of what a motion-checked
    plan spent choosing directions."""
    known = _SWEPT.get(model)
    if known is None or known[0] is not config:
        known = (config, {})
        _SWEPT[model] = known
    masks = known[1]
    mask = masks.get((q, k))
    if mask is None:
        graspable = k in model.graspable_bins[q]
        mask = masks[(q, k)] = swept_mask(model, q, float(model.phi[q, k]), config) if graspable else 0
    return mask
