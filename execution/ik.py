"""Inverse kinematics that is checked, not trusted.

PyBullet's IK can return configurations outside the joint limits or short of the target,
so every answer is clipped, verified by forward kinematics against position and orientation
tolerances, and retried from random seeds (drawn from a seeded generator) when it falls short.
"""

from __future__ import annotations

import numpy as np
import pybullet as pb

from shelfpick.config import MotionConfig
from shelfpick.execution.world import SimWorld


def orientation_error(a, b) -> float:
    """Angle [rad] of the rotation between two quaternions."""
    d = abs(float(np.dot(np.asarray(a), np.asarray(b))))
    return 2.0 * float(np.arccos(min(1.0, d)))


def _solve_once(world: SimWorld, pos, orn, seed, iters: int) -> np.ndarray:
    r, c = world.robot, world.client
    world.set_arm(seed)
    n_dof = len(r.arm) + len(r.fingers)
    lower = list(r.lower) + [0.0] * len(r.fingers)
    upper = list(r.upper) + [0.0425] * len(r.fingers)
    ranges = [u - lo for lo, u in zip(lower, upper)]
    rest = list(seed) + [world.finger_travel()] * len(r.fingers)
    sol = pb.calculateInverseKinematics(r.body, r.pinch, list(pos), list(orn), lowerLimits=lower, upperLimits=upper,
                                        jointRanges=ranges, restPoses=rest, maxNumIterations=iters,
                                        residualThreshold=1e-6, physicsClientId=c)
    assert len(sol) == n_dof
    return np.clip(np.array(sol[:len(r.arm)]), r.lower, r.upper)


def _reaches(world: SimWorld, q, pos, orn, motion: MotionConfig, fraction: float = 1.0) -> bool:
    """Forward kinematics of q within `fraction` of the position and orientation tolerances."""
    world.set_arm(q)
    p, o = world.pinch_pose()
    return (np.linalg.norm(p - np.asarray(pos)) <= fraction * motion.ik_position_tol
            and orientation_error(o, orn) <= fraction * motion.ik_orientation_tol)


def solve_ik(world: SimWorld, pos, orn, motion: MotionConfig, rng: np.random.Generator | None,
             seeds: list | None = None, accept=None) -> np.ndarray | None:
    """A joint configuration reaching (pos, orn) at the pinch point within tolerance, or None.

    `seeds` are tried first (e.g. the current configuration); `accept(q)` can reject a
    solution (a collision check), in which case the search goes on with random seeds.
    With `rng=None` only the given seeds are tried (a continuous path must not jump).
    """
    r = world.robot
    tries = list(seeds or [])
    while rng is not None and len(tries) < motion.ik_attempts:
        tries.append(rng.uniform(r.lower, r.upper))
    for seed in tries:
        q = _solve_once(world, pos, orn, seed, motion.ik_iterations)
        if not _reaches(world, q, pos, orn, motion, motion.ik_refine_fraction):
            # refine from its own answer: one pass often stops short near the joint limits, and
            # an answer merely within tolerance leaves a pose error that adds up along a line;
            # most first answers are already precise, and skipping their refinement halves IK time
            q = _solve_once(world, pos, orn, q, motion.ik_iterations)
            if not _reaches(world, q, pos, orn, motion):
                continue
        if accept is not None and not accept(q):
            continue
        return q
    return None
