"""Grasp poses from the planner's choice, and the motions that reach them.

For an object and one of its graspable directions φ the pads close at the object's grasp
height, the tool horizontal and square to φ; the pre-grasp pose lies on the same line, just
outside the shelf. Planning a grasp means: checked IK at the grasp pose, the straight
approach back out to the pre-grasp pose, and an RRTConnect path from where the arm is now.
A line whose IK gives out part of the way may instead be shortened to the part it reached
(`shorten`), its pre-grasp then inside the shelf.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shelfpick.config import Config
from shelfpick.execution.collision import CollisionChecker, Held, hold_offset_at, make_checker, planning, pose_fingers
from shelfpick.execution.ik import solve_ik
from shelfpick.execution.motion import (
    JointPath,
    LineBlockedError,
    LineIKError,
    MotionError,
    PlanStats,
    cartesian_line,
    horizontal_grasp,
    rrt_connect,
)
from shelfpick.execution.world import SimWorld
from shelfpick.planning.reachability import grip_widths
from shelfpick.scene import SceneObject


@dataclass
class GraspMotion:
    oid: str
    phi: float
    orn: np.ndarray
    grasp_pos: np.ndarray
    pre_pos: np.ndarray
    to_pre: JointPath
    approach: JointPath
    finger_travel: float  # the pre-shaped opening, as travel of each finger from fully open
    # the way out as planned from the grasp configuration: lifted, then back to the pre-grasp
    # point lifted (what execution falls back on when the arm's actual configuration has no
    # continuous IK along it)
    lift: JointPath | None = None
    back: JointPath | None = None


def grasp_height(obj: SceneObject, config: Config) -> float:
    g = config.sim.grasp
    return max(g.min_height, min(obj.top * g.height_fraction, obj.top - g.top_clearance))


def half_depth(obj: SceneObject, phi: float) -> float:
    """Half the object's extent along the approach line: its grip width turned a quarter turn."""
    return float(grip_widths([obj], np.array([[phi + math.pi / 2]]))[0, 0]) / 2


def grasp_position(obj: SceneObject, phi: float, config: Config, shallow: float = 0.0) -> np.ndarray:
    """Pads just across the object's centre line, pulled back when a deep object would reach the palm.

    The graspability model's corridor starts at the object's centre; fingertips reaching
    further would touch neighbours the model does not count, so the pads stop
    `fingertip_overhang` past the centre (they still cover the object's widest line).
    `shallow` pulls them back that much more (`shallow_fits`).
    """
    u = np.array([math.cos(phi), math.sin(phi), 0.0])
    return np.array([obj.x, obj.y, grasp_height(obj, config)]) + (_pads_back(obj, phi, config) + shallow) * u


def _pads_back(obj: SceneObject, phi: float, config: Config) -> float:
    """How far the pinch point stands back from the object's centre along φ at full depth."""
    g = config.sim.grasp
    return max(g.pad_half_length - g.fingertip_overhang, half_depth(obj, phi) + g.palm_clearance - g.pinch_to_palm)


def shallow_fits(obj: SceneObject, phi: float, config: Config) -> bool:
    """Whether a grasp of `obj` along φ may be tried `sim.grasp.shallow_backoff` shallower when
    the pads at full depth leave no collision-free IK.

    The 2F-85's outer finger links stand some 2 cm beside the pads at the fingertips, so a
    neighbour just past the centre line, beside the corridor the model checks, can touch a
    fingertip while the pads are clear (a long thin box gripped across its thin side, a cup
    close behind). Only a box: its faces are parallel to the pads at any depth, where a round
    body gripped off its widest line is squeezed out of the fingertips; and only with both pads
    still wholly on it."""
    g = config.sim.grasp
    if g.shallow_backoff <= 0 or obj.shape != "box":
        return False
    return _pads_back(obj, phi, config) + g.shallow_backoff + g.pad_half_length <= half_depth(obj, phi)


def pregrasp_position(world: SimWorld, grasp_pos: np.ndarray, phi: float, config: Config) -> np.ndarray:
    """Where the straight approach starts: `pregrasp_clearance` outside the shelf front, or,
    when the line would first run into a side wall (a shallow direction to a corner
    object), `wall_clearance` short of that wall inside the shelf, reached by a free-space
    motion through the shelf instead (the tool, `tool_length` long behind the pinch point,
    still inside)."""
    g = config.sim.grasp
    u = np.array([math.cos(phi), math.sin(phi), 0.0])
    if u[1] >= 0:
        raise MotionError("the approach direction does not lead out of the shelf front")
    d_front = max((grasp_pos[1] - (world.shelf_front_y - g.pregrasp_clearance)) / -u[1], 0.0)
    x0, x1 = world.wall_x[0] + g.wall_clearance, world.wall_x[1] - g.wall_clearance
    if abs(u[0]) < 1e-9:
        d_wall = math.inf
    else:
        # the gripper and wrist stand behind the pinch point along the line: they must fit too
        d_wall = ((x1 if u[0] > 0 else x0) - grasp_pos[0]) / u[0] - g.tool_length
    if d_front <= d_wall:
        return grasp_pos + d_front * u
    return grasp_pos + max(d_wall, g.min_approach) * u


def shortened_approach(
    world: SimWorld, grasp_pos: np.ndarray, pre_pos: np.ndarray, failed: LineIKError | LineBlockedError, config: Config
) -> int | None:
    """How many steps of a line from the grasp to `pre_pos` that ran out of IK (`failed`) the
    shortened approach keeps, or None when that leaves less than `min_approach`.

    It ends `short_approach_margin` short of the farthest waypoint reached (the arm there is at
    the edge of what it can do, and the lifted way back out runs beside it), and inside the
    shelf front (by half a step at least): a held target is then checked on its straight way
    out, as after a side wall's short approach."""
    g = config.sim.grasp
    step = float(np.linalg.norm(pre_pos - grasp_pos)) / failed.steps
    u = (pre_pos - grasp_pos) / (step * failed.steps)
    reach = (len(failed.reached) - 1) * step - g.short_approach_margin
    if u[1] < 0:
        reach = min(reach, (grasp_pos[1] - world.shelf_front_y) / -u[1] - step / 2)
    keep = int(math.floor(reach / step))
    return keep if keep * step >= g.min_approach else None


def exit_position(world: SimWorld, pos: np.ndarray, config: Config) -> np.ndarray:
    """A point straight in front of the shelf opening, for a held object whose approach began inside."""
    g = config.sim.grasp
    x0, x1 = world.wall_x[0] + g.wall_clearance, world.wall_x[1] - g.wall_clearance
    return np.array([float(np.clip(pos[0], x0, x1)), world.shelf_front_y - g.pregrasp_clearance, pos[2]])


def preshape_travel(obj: SceneObject, phi: float, config: Config, sigma_k: float | None = None) -> float:
    """Open only to the grip width plus the margin, as the graspability model's corridor assumes;
    an object whose pose is uncertain (pose_sigma) gets `sigma_k` (`pipeline.grasp_sigma_k`)
    σ more on each side, so that a pose off by that much still lands between the pads."""
    stroke = config.gripper.stroke
    s = obj.pose_sigma
    k = config.pipeline.grasp_sigma_k if sigma_k is None else sigma_k
    extra = 2 * k * max(s.x, s.y) if s is not None else 0.0
    opening = min(stroke, float(grip_widths([obj], np.array([[phi]]))[0, 0]) + config.gripper.grip_margin + extra)
    return (stroke - opening) / 2


def preshape_levels(obj: SceneObject, config: Config) -> list[float]:
    """The σ allowances a grasp of `obj` is planned with, widest first: `grasp_sigma_k`, then its
    `grasp_sigma_fallback` shares. Why: a perceived 10 mm σ opens the jaw to its whole stroke,
    whose fingers then need 2 cm of room beside the object that a neighbour 4 cm away leaves
    neither arm nor hand; the object is there all the same, within the grip margin where the
    pose is near right. Room for the uncertainty is bought where it is free, as the robust
    planner buys its margin."""
    k = config.pipeline.grasp_sigma_k
    if obj.pose_sigma is None or k <= 0:
        return [k]
    return sorted({k, *(f * k for f in config.pipeline.grasp_sigma_fallback)}, reverse=True)


def _way_out(
    world: SimWorld,
    obj: SceneObject,
    q_grasp,
    grasp_pos,
    pre_pos,
    orn,
    config: Config,
    stats: PlanStats,
    must_exit: bool,
) -> tuple[JointPath, JointPath]:
    """The lift and the way back out, with the object carried along: a tall object lifted
    with the hand can meet an elbow that cleared it at rest (its top a few millimetres below)."""
    motion = config.sim.motion
    body = world.bodies[obj.id]
    up = np.array([0.0, 0.0, config.sim.grasp.lift])
    with planning(world):
        held = Held(obj.id, body, *hold_offset_at(world, body, q_grasp))
        carry = make_checker(world, motion.collision_margin, held=held, held_vs_others=False)
        lift = cartesian_line(world, carry, q_grasp, grasp_pos, grasp_pos + up, orn, motion, stats)
        back = cartesian_line(world, carry, lift.waypoints[-1], grasp_pos + up, pre_pos + up, orn, motion, stats)
        if must_exit and pre_pos[1] > world.shelf_front_y:
            # the target must come out of the shelf, and this line began inside it
            try:
                cartesian_line(
                    world,
                    carry,
                    back.waypoints[-1],
                    pre_pos + up,
                    exit_position(world, pre_pos + up, config),
                    orn,
                    motion,
                    stats,
                )
            except MotionError as exc:
                raise MotionError(f"the held target cannot leave the shelf in a straight line: {exc}") from None
    return lift, back


def _free_space(world: SimWorld, approach: CollisionChecker, q_pre) -> CollisionChecker:
    """The checker for the way to the pre-grasp pose: the object to be grasped is an obstacle
    there like any other (the approach's checker lets the fingers touch it, and a path swinging
    them through it knocked it over before the approach began), unless the fingers already
    straddle it at the pre-grasp pose (a short approach inside the shelf)."""
    strict = make_checker(world, approach.margin)
    return strict if strict.free(q_pre) else approach


class GraspError(MotionError):
    """No grasp motion along one direction; `shortenable`: some full approach line ran out of
    IK far enough out that a shortened approach (`plan_grasp(shorten=True)`) is worth trying;
    `pose_blocked`: some pre-shape and wrist turn had no collision-free IK at the grasp pose
    itself, which a shallower grasp (`shallow_fits`) may clear."""

    def __init__(self, message: str, shortenable: bool, pose_blocked: bool = False):
        super().__init__(message)
        self.shortenable = shortenable
        self.pose_blocked = pose_blocked


def plan_grasp(
    world: SimWorld,
    obj: SceneObject,
    phi: float,
    q_start,
    config: Config,
    rng: np.random.Generator,
    stats: PlanStats,
    must_exit: bool = False,
    shorten: bool = False,
    shallow: float = 0.0,
) -> GraspMotion:
    """Plan with the fingers pre-shaped, inside the caller's `planning` block (which puts them back).

    `must_exit` (the target) also checks the straight way out of the shelf when the approach
    began inside it; obstacles are carried to the tub in free space instead. With `shorten`
    only the IK solutions whose full approach line ran out of IK are tried again, each with the
    part of the line it reached (`shortened_approach`): the same generator draws the same IK
    solutions, so this is the same search, second time round, where the first found nothing.
    `shallow`: the pads that much shallower (`shallow_fits`)."""
    motion = config.sim.motion
    grasp_pos = grasp_position(obj, phi, config, shallow)
    full_pre = pregrasp_position(world, grasp_pos, phi, config)
    last: MotionError | None = None
    shortenable = pose_blocked = False
    # levels whose opening the stroke caps alike are one opening, tried once
    for travel in dict.fromkeys(preshape_travel(obj, phi, config, k) for k in preshape_levels(obj, config)):
        pose_fingers(world, travel)
        # after the fingers: the compiled world's checker takes them as they stand when made
        checker = make_checker(world, motion.collision_margin, ignore={world.bodies[obj.id]})
        for flip in (False, True):
            orn = horizontal_grasp(phi, flip)
            for attempt in range(motion.grasp_ik_solutions):
                # the first try starts from the current arm; later ones from random seeds, which
                # reach other elbow and wrist branches whose straight approach may be feasible
                seeds = [q_start] if attempt == 0 else []
                q_grasp = solve_ik(world, grasp_pos, orn, motion, rng, seeds=seeds, accept=checker.free)
                if q_grasp is None:
                    last = MotionError(f"no collision-free IK for the grasp pose of {obj.id!r}")
                    pose_blocked = True
                    break
                pre_pos = full_pre
                try:
                    try:
                        out = cartesian_line(world, checker, q_grasp, grasp_pos, pre_pos, orn, motion, stats)
                    except (LineIKError, LineBlockedError) as exc:
                        # a line that met a neighbour is the planner's to clear; one that met
                        # the shelf itself (its top over an arm at full stretch) only shortens
                        if isinstance(exc, LineBlockedError) and not exc.shelf:
                            raise
                        keep = shortened_approach(world, grasp_pos, pre_pos, exc, config)
                        if keep is None:
                            raise
                        shortenable = True
                        if not shorten:
                            raise
                        out = JointPath(exc.reached[: keep + 1], "line")
                        pre_pos = grasp_pos + (full_pre - grasp_pos) * (keep / exc.steps)
                    else:
                        if shorten:
                            continue  # this solution's whole line was tried the first time round
                    lift, back = _way_out(world, obj, q_grasp, grasp_pos, pre_pos, orn, config, stats, must_exit)
                    to_pre = rrt_connect(
                        world, _free_space(world, checker, out.waypoints[-1]), q_start, out.waypoints[-1], motion, stats
                    )
                except MotionError as exc:
                    last = exc
                    continue
                approach = JointPath(out.waypoints[::-1], "line", out.planning_time_s)
                return GraspMotion(obj.id, phi, orn, grasp_pos, pre_pos, to_pre, approach, travel, lift, back)
    if last is None:
        raise MotionError(f"no grasp of {obj.id!r} tried (grasp_ik_solutions is 0)")
    if shorten:
        raise MotionError(f"a shortened approach: {last}")
    raise GraspError(str(last), shortenable, pose_blocked)
