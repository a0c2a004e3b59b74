"""Which objects a grasp motion would hit in the world as it stands: why the arm cannot take
an object the planar model says is free.

The motion is one planned with the shelf otherwise empty (so it exists, and its only trouble is
what stands on the shelf); it is replayed here against the objects present: the way to the
pre-grasp pose and the straight approach with the arm alone, the lift and the way back out
with the object held, as execution will carry it (`sim.grasp.pullout_margin` from its
neighbours), inside the caller's `planning` block.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from shelfpick.config import Config
from shelfpick.execution.collision import CollisionChecker, Held, compiled, hold_offset_at, make_checker, pose_fingers
from shelfpick.execution.grasping import GraspMotion
from shelfpick.execution.motion import JointPath
from shelfpick.execution.world import SimWorld


def _poses(path: JointPath | None, step: float) -> list[np.ndarray]:
    """The path's configurations, free-space segments sampled every `step` rad (a straight
    line's waypoints are a few millimetres apart already)."""
    if path is None or not path.waypoints:
        return []
    pts = [np.asarray(q, float) for q in path.waypoints]
    if path.kind == "line":
        return pts
    out = [pts[0]]
    for a, b in zip(pts[:-1], pts[1:]):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / step)))
        out += [a + (b - a) * (k / n) for k in range(1, n + 1)]
    return out


def motion_hits(world: SimWorld, grasp: GraspMotion, config: Config, candidates: set[str]) -> set[str]:
    """The objects of `candidates` (ids standing in the world) that the motion's arm links, or
    the object once held, would come closer to than the margins allow."""
    motion = config.sim.motion
    body = world.bodies[grasp.oid]
    by_body = {world.bodies[o]: o for o in candidates if o in world.bodies and o != grasp.oid}
    hits: set[str] = set()
    everything = set(world.static.values()) | set(world.bodies.values())

    def scan(make: Callable[[set[int]], CollisionChecker], poses: list[np.ndarray]) -> None:
        """In the compiled world, only the candidates not hit yet are asked about, the rest
        made passable: what is found is the same, and a configuration that can add nothing is
        answered by one broad-phase pass instead of every pair (the shelf's boards, or the
        neighbour already named, kept most of a refusal's replay on the pair-by-pair pass)."""
        checker: CollisionChecker | None = None
        asked: frozenset[int] | None = None
        for q in poses:
            if compiled(world):
                left = frozenset(b for b, o in by_body.items() if o not in hits)
                if not left:
                    return
                if left != asked:
                    checker, asked = make(everything - left), left
            elif checker is None:
                checker = make(set())
            assert checker is not None
            hits.update(by_body[b] for b, _, _ in checker.collisions(q) if b in by_body)

    pose_fingers(world, grasp.finger_travel)
    scan(
        lambda passable: make_checker(world, motion.collision_margin, ignore={body}, passable=passable),
        _poses(grasp.to_pre, motion.rrt_check_step) + _poses(grasp.approach, motion.rrt_check_step),
    )
    if grasp.approach.waypoints:
        held = Held(grasp.oid, body, *hold_offset_at(world, body, grasp.approach.waypoints[-1]))
        scan(
            lambda passable: make_checker(
                world,
                motion.collision_margin,
                held=held,
                ignore={body},
                passable=passable,
                held_margin=config.sim.grasp.pullout_margin,
            ),
            _poses(grasp.lift, motion.rrt_check_step) + _poses(grasp.back, motion.rrt_check_step),
        )
    return hits
