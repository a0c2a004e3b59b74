"""Whether the shelf still stands as a plan assumed: the objects a removal moved.

A plan made once, on the scene as it stood, is a plan for those poses. In physics a removal can
nudge a neighbour, knock one or free one, and the rest of the plan may then remove more than
the scene now needs (or take an object that is no longer where it was). The episode loop asks
this module which objects moved beyond the configured tolerance (`sim.replan`), and plans again
only when some did, so that an episode in which nothing moved runs exactly as before.
"""

from __future__ import annotations

import math

from shelfpick.scene import Scene, SceneObject

# the turns after which a shape looks the same: none for a box beyond a half turn, a round
# body's turn shows nowhere (a cup's handle does turn with it)
_PERIOD = {"box": math.pi, "cup": 2.0 * math.pi}


def turn(before: SceneObject, after: SceneObject) -> float:
    """How far `after` is turned from `before` about the vertical, in radians, counting turns
    that leave the shape as it was as none (0 for a cylinder)."""
    period = _PERIOD.get(before.shape)
    if period is None:
        return 0.0
    d = (after.yaw - before.yaw) % period
    return min(d, period - d)


def moved_objects(assumed: Scene, now: Scene, max_shift: float, max_turn_deg: float) -> list[str]:
    """The objects of `assumed` still in `now` that moved more than `max_shift` in the plane or
    turned more than `max_turn_deg` from where `assumed` has them, in `assumed`'s order."""
    now_ids = set(now.ids)
    max_turn = math.radians(max_turn_deg)
    moved = []
    for o in assumed.objects:
        if o.id not in now_ids:
            continue
        p = now.get(o.id)
        if math.hypot(p.x - o.x, p.y - o.y) > max_shift or turn(o, p) > max_turn:
            moved.append(o.id)
    return moved
