"""Inverse kinematics that is checked, not trusted.

PyBullet's IK can return configurations outside the joint limits or short of the target,
so every answer is clipped, verified by forward kinematics against position and orientation
tolerances, and retried from random seeds (drawn from a seeded generator) when it falls short.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pybullet as pb

from shelfpick.config import MotionConfig
from shelfpick.execution.collision import compiled
from shelfpick.execution.line_newton import bounded_step, newton_line_step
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
    sol = pb.calculateInverseKinematics(
        r.body,
        r.pinch,
        list(pos),
        list(orn),
        lowerLimits=lower,
        upperLimits=upper,
        jointRanges=ranges,
        restPoses=rest,
        maxNumIterations=iters,
        residualThreshold=1e-6,
        physicsClientId=c,
    )
    assert len(sol) == n_dof
    return np.clip(np.array(sol[: len(r.arm)]), r.lower, r.upper)


def rotation_vector(a, b) -> np.ndarray:
    """The rotation taking quaternion a to b, as axis times angle (small rotations add like vectors)."""
    x, y, z, w = pb.getDifferenceQuaternion(a, b)
    v = np.array([x, y, z])
    if w < 0:
        v, w = -v, -w
    s = float(np.linalg.norm(v))
    return v if s < 1e-12 else v / s * (2.0 * math.atan2(s, w))


def _pinch_at(world: SimWorld, q) -> tuple[np.ndarray, np.ndarray]:
    """The pinch pose at q: by Pinocchio's forward kinematics in a compiled world (PyBullet's
    arm is left where it is), else by posing PyBullet's arm."""
    if compiled(world):
        from shelfpick.execution.planning_world import planning_world

        return planning_world(world).pinch_pose(q)
    world.set_arm(q)
    return world.pinch_pose()


def _pose_error(world: SimWorld, q, pos, orn) -> tuple[np.ndarray, tuple]:
    """(error to the goal, the pinch pose at q)."""
    p, o = _pinch_at(world, q)
    return np.concatenate([np.asarray(pos) - p, rotation_vector(o, orn)]), (p, tuple(o))


def _jacobian(world: SimWorld, q: np.ndarray, pose_at_q, step: float) -> np.ndarray:
    """d(position, rotation)/dq by forward differences of the pinch pose.

    PyBullet's calculateJacobian answers in another frame than its link states for this
    mounted arm; differences of the pose the checks use cannot disagree with them."""
    p0, orn_at_q = pose_at_q
    jac = np.empty((6, len(q)))
    for i in range(len(q)):
        dq = q.copy()
        dq[i] += step
        p, o = _pinch_at(world, dq)
        jac[:3, i] = (p - p0) / step
        jac[3:, i] = rotation_vector(orn_at_q, o) / step
    return jac


def line_step(world: SimWorld, q_prev, pos, orn, motion: MotionConfig, jac: list | None = None) -> np.ndarray | None:
    """The configuration reaching the next waypoint of a straight line, by damped Newton
    steps from the previous waypoint's, or None when they do not converge.

    Waypoints are `cartesian_step` apart, so the previous configuration is already close: one
    or two steps reach the refine tolerance, a fifth of what a full IK solve costs, and the
    minimal-norm step keeps the arm continuous as a seeded solve does. The caller falls back
    on the full solve when this fails (near joint limits, where clipping stalls the step).
    """
    if compiled(world):
        return _compiled_line_step(world, q_prev, pos, orn, motion)
    r = world.robot
    q = np.asarray(q_prev, float).copy()
    tol_p, tol_o = motion.line_ik_position_tol, motion.line_ik_orientation_tol
    err, pose = _pose_error(world, q, pos, orn)
    held = jac if jac is not None else [None]
    damp = motion.line_ik_damping**2 * np.eye(6)
    last = np.inf
    for _ in range(motion.line_ik_iterations):
        size = float(np.linalg.norm(err))
        if np.linalg.norm(err[:3]) <= tol_p and np.linalg.norm(err[3:]) <= tol_o:
            return q
        kept = held[0]
        if kept is None or size > 0.1 * last:
            kept = held[0] = _jacobian(world, q, pose, motion.line_ik_fd_step)
        last = size
        q = bounded_step(q, kept, err, damp, r.lower, r.upper)
        err, pose = _pose_error(world, q, pos, orn)
    if np.linalg.norm(err[:3]) <= tol_p and np.linalg.norm(err[3:]) <= tol_o:
        return q
    return None


@lru_cache(maxsize=256)
def _rotation(orn: tuple[float, ...]) -> np.ndarray:
    """The tool orientation's matrix, once per orientation (a line asks for it every waypoint)."""
    from scipy.spatial.transform import Rotation

    out = Rotation.from_quat(np.asarray(orn, float)).as_matrix()
    out.setflags(write=False)
    return out


@lru_cache(maxsize=16)
def _damping(damping: float) -> np.ndarray:
    out = damping**2 * np.eye(6)
    out.setflags(write=False)
    return out


def _compiled_line_step(world: SimWorld, q_prev, pos, orn, motion: MotionConfig) -> np.ndarray | None:
    """`line_step` in the planning world: the same damped, limit-aware Newton steps with the
    exact Jacobian (no finite differences) and a double-precision rotation error, compiled
    (`line_newton`).

    The rotation error is the world-axes rotation vector log(R_goal R^T), which the
    Jacobian's angular rows (world axes) move; the Jacobian is computed only where a step is
    taken."""
    from shelfpick.execution.planning_world import planning_world

    pw, r = planning_world(world), world.robot
    return newton_line_step(
        q_prev,
        pos,
        _rotation(tuple(float(v) for v in orn)),
        pw.base_matrix,
        pw.pinch_in_flange_matrix,
        r.lower,
        r.upper,
        motion.line_ik_iterations,
        motion.line_ik_position_tol,
        motion.line_ik_orientation_tol,
        _damping(motion.line_ik_damping),
    )


def _reaches(world: SimWorld, q, pos, orn, motion: MotionConfig, fraction: float = 1.0) -> bool:
    """Forward kinematics of q within `fraction` of the position and orientation tolerances."""
    world.set_arm(q)
    p, o = world.pinch_pose()
    return bool(
        np.linalg.norm(p - np.asarray(pos)) <= fraction * motion.ik_position_tol
        and orientation_error(o, orn) <= fraction * motion.ik_orientation_tol
    )


def solve_ik(
    world: SimWorld,
    pos,
    orn,
    motion: MotionConfig,
    rng: np.random.Generator | None,
    seeds: list | None = None,
    accept=None,
) -> np.ndarray | None:
    """A joint configuration reaching (pos, orn) at the pinch point within tolerance, or None.

    `seeds` are tried first (e.g. the current configuration); `accept(q)` can reject a
    solution (a collision check), in which case the search goes on with random seeds.
    With `rng=None` only the given seeds are tried (a continuous path must not jump).
    """
    if compiled(world):
        return closed_form_ik(world, pos, orn, motion, rng, seeds, accept)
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


def closed_form_ik(
    world: SimWorld,
    pos,
    orn,
    motion: MotionConfig,
    rng: np.random.Generator | None,
    seeds: list | None = None,
    accept=None,
) -> np.ndarray | None:
    """`solve_ik` answered in closed form: every solution over a sweep of q7 (every
    `ik_q7_step` rad, and each seed's own q7), then, for each seed in turn (the given ones, then
    random configurations from `rng`, up to `ik_attempts`), the untried solution nearest to it
    that `accept` takes. Nearest to a random configuration reaches other elbow and wrist
    branches, as a restart of the iterative solver from there would; the solutions are exact."""
    from shelfpick.execution.planning_world import planning_world, q7_sweep

    pw = planning_world(world)
    r = world.robot
    given = [np.asarray(s_, float) for s_ in (seeds or [])]
    draws = max(0, motion.ik_attempts - len(given))
    if rng is not None and draws:
        # one call for every random seed: the same numbers, in the same order, as one call per seed
        given += list(rng.uniform(r.lower, r.upper, size=(draws, len(r.lower))))
    refs = np.array(given)
    if len(refs) == 0:
        return None
    sweep = q7_sweep(r.lower[6], r.upper[6], motion.ik_q7_step)
    sols = pw.ik(pos, orn, sweep, refs[:, 6].copy())
    if len(sols) == 0:
        return None
    # each seed's solutions nearest first (ties: the lower index, as argmin takes), all at once;
    # a seed then takes the first it has not seen tried
    order = np.argsort(np.linalg.norm(sols[None, :, :] - refs[:, None, :], axis=2), axis=1, kind="stable").tolist()
    tried = [False] * len(sols)
    for row in order:
        k = next((k for k in row if not tried[k]), None)
        if k is None:
            return None
        tried[k] = True
        if accept is None or accept(sols[k]):
            return sols[k].copy()
    return None


# how much farther than the window's half-width a solution outside it may lie short of it
# (rad): the IK puts q7 back into its range by a sum that can move it a few ulps
_Q7_SLACK = 1e-9


def continued_ik(world: SimWorld, pos, orn, motion: MotionConfig, q_prev) -> np.ndarray | None:
    """What `closed_form_ik` answers for the single seed q_prev (the solution nearest it), or
    None where that answer would be more than `max_joint_step` from q_prev in some joint (a
    line's jump, which its caller refuses): the same answers, solving only the q7 values of
    the sweep within sqrt(7) `max_joint_step` of q_prev's.

    Why that is enough: a solution at q7 = v lies at least |v - q_prev q7| from q_prev, so when
    the window holds one nearer than its half-width W, the nearest of the window is the nearest
    of all; when it holds none, the nearest of all lies at least W away, so some joint moves by
    more than W / sqrt(7) = `max_joint_step`. A line's fallback solve asked for all 120 values
    of a new pose each time (3.7 ms, against 1.7 for the 27 of a window)."""
    from shelfpick.execution.planning_world import planning_world, q7_sweep

    pw = planning_world(world)
    r = world.robot
    ref = np.asarray(q_prev, float)
    half = math.sqrt(len(ref)) * motion.max_joint_step + 2 * _Q7_SLACK
    sweep = q7_sweep(r.lower[6], r.upper[6], motion.ik_q7_step)
    window = sweep[np.abs(sweep - ref[6]) <= half]
    sols = pw.ik(pos, orn, window, np.array([ref[6]]))
    if len(sols) == 0:
        return None
    dist = np.linalg.norm(sols - ref, axis=1)
    k = int(np.argmin(dist))
    if dist[k] < half - _Q7_SLACK:
        return sols[k].copy()
    return None
