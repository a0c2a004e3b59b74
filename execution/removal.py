"""Acting on a decision: carry out a planned grasp and take the object out of the shelf.

For an obstacle: move to the pre-grasp pose, approach, close, lift, retreat, carry it to the
tub and set it down, then go home; for the target: pull it out of the shelf. The grasp may have
been planned in another world (what the robot believes); everything after the pads close is
planned here, in the world where it happens, since the held object is then known by touch.
Every failure is an `EpisodeFailure` naming its cause.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb

from shelfpick.config import Config
from shelfpick.execution import controller as ctl
from shelfpick.execution.collision import CollisionChecker, Held, make_checker, preserved
from shelfpick.execution.grasping import exit_position
from shelfpick.execution.ik import solve_ik
from shelfpick.execution.motion import JointPath, MotionError, PlanStats, cartesian_line, horizontal_grasp, rrt_connect
from shelfpick.execution.tub_spots import release_spots
from shelfpick.execution.world import SimWorld
from shelfpick.geometry import circumradius


class EpisodeFailure(Exception):
    """The episode cannot go on; the message is the cause reported to the user. `no_plan`:
    the failure is that no plan (or no next removal) was found, not that an action failed;
    `before_acting`: it came before the robot moved in this step (no grasp motion found), so
    the world is as it was and a plan made afresh may go on."""

    def __init__(self, cause: str, no_plan: bool = False, before_acting: bool = False):
        super().__init__(cause)
        self.no_plan = no_plan
        self.before_acting = before_acting


def drive_checked(world: SimWorld, path, config: Config, what: str) -> None:
    err = ctl.drive(world, path, config)
    if err > config.sim.motion.max_joint_step:
        raise EpisodeFailure(f"the arm could not follow the path {what} (tracking error {err:.2f} rad)")


def planned_way_out(grasp, checker: CollisionChecker):
    """The lift and retreat planned with the grasp, from its first waypoint above the grasp
    configuration on, when every one of them is free here (with the object held), else None.

    Why: the pads closing leave the arm a little off the planned grasp configuration, and a
    straight line seeded from there can run into a joint limit or a wrist flip that the line
    from the planned configuration, a few millimetres away, does not. The planned grasp
    configuration itself is left out: the arm is not there, and with the object held as the
    pads left it, that pose can put the object a hair into the board it stands on.
    """
    if grasp.lift is None or grasp.back is None:
        return None
    lift = JointPath(grasp.lift.waypoints[1:], grasp.lift.kind, grasp.lift.planning_time_s)
    if not lift.waypoints or not all(checker.free(q) for q in lift.waypoints + grasp.back.waypoints):
        return None
    return lift, grasp.back


def execute_removal(
    world: SimWorld,
    grasp,
    oid: str,
    config: Config,
    rng,
    stats: PlanStats,
    is_target: bool,
    blind_pullout: bool = False,
) -> None:
    """Carry out a planned grasp of `oid` in `world` and take the object out: to the tub, or
    for the target out of the shelf. The grasp may have been planned in another world (what
    the robot believes); everything after the pads close is planned here, where it happens.
    With `blind_pullout` the pull-out ignores the other objects, as a robot that believed the
    line free would: whatever it then brushes, physics and the judge deal with."""
    sim = config.sim
    ctl.open_gripper(world, config, grasp.finger_travel)
    drive_checked(world, grasp.to_pre, config, f"to the pre-grasp pose of {oid}")
    drive_checked(world, grasp.approach, config, f"approaching {oid}")
    held = ctl.close_gripper(world, config, oid)
    if held is None:
        raise EpisodeFailure(f"{oid}: grasp missed (the pads did not both touch it)")
    # lift and pull out along the approach line, carrying the object
    pinch, _ = world.pinch_pose()
    lifted = pinch + np.array([0.0, 0.0, sim.grasp.lift])
    out = grasp.pre_pos + np.array([0.0, 0.0, sim.grasp.lift])
    # pulling out, the object slides past neighbours that may stand just the generator's gap away
    others = {b for o, b in world.bodies.items() if o != oid} if blind_pullout else set()
    checker = make_checker(
        world, sim.motion.collision_margin, held=held, passable=others, held_margin=sim.grasp.pullout_margin
    )

    def pull_out(checker: CollisionChecker):
        """The lift, then the straight retreat along the approach line, both checked by
        `checker`; for the target, when the whole retreat collides, the retreat until it is out
        of the shelf (`clear_of_shelf`)."""
        lift = cartesian_line(world, checker, world.arm_q(), pinch, lifted, grasp.orn, sim.motion, stats)
        try:
            retreat = cartesian_line(world, checker, lift.waypoints[-1], lifted, out, grasp.orn, sim.motion, stats)
        except MotionError:
            short = clear_of_shelf(world, oid, lifted, out) if is_target else None
            if short is None:
                raise
            retreat = cartesian_line(world, checker, lift.waypoints[-1], lifted, short, grasp.orn, sim.motion, stats)
        return lift, retreat

    retreat: JointPath | None
    with preserved(world):
        try:
            lift, retreat = pull_out(checker)
        except MotionError as exc:
            planned = planned_way_out(grasp, checker)
            if planned is None and sim.grasp.pullout_brush:
                planned = brushing_way_out(pull_out, world, held, others, config)
            if planned is None:
                # no straight way out: lifted, the object is carried out through the shelf's
                # free space instead (`_carry_out_of_shelf`)
                try:
                    planned = (
                        cartesian_line(world, checker, world.arm_q(), pinch, lifted, grasp.orn, sim.motion, stats),
                        None,
                    )
                except MotionError:
                    raise EpisodeFailure(f"{oid}: cannot pull it out: {exc}") from None
            lift, retreat = planned
    drive_checked(world, lift, config, f"lifting {oid}")
    if retreat is not None:
        drive_checked(world, retreat, config, f"pulling {oid} out")
    elif world.on_shelf(oid):
        _carry_out_of_shelf(world, held, grasp.orn, config, rng, stats)
    if ctl.pads_touching(world, held.body) < sim.gripper.min_contact_pads and not _near_pinch(world, held, config):
        raise EpisodeFailure(f"{oid}: grasp slipped while pulling it out")
    if is_target:
        if world.on_shelf(oid):
            _carry_out_of_shelf(world, held, grasp.orn, config, rng, stats)
        if world.on_shelf(oid):
            raise EpisodeFailure(f"{oid}: still on the shelf after the retreat")
        return
    _drop_in_tub(world, held, config, rng, stats)
    go_home(world, config, stats)


def brushing_way_out(pull_out, world: SimWorld, held: Held, others: set[int], config: Config):
    """The pull-out checked as the grasp was planned (`plan_grasp` checks the carried object
    against the shelf, not against the other objects), or None.

    Why: the plan cleared the neighbours with the object where the plan put it; the pads
    closing can shift it a millimetre or two towards one, and a robot that knows no better
    pulls out all the same. Failing that, the fingers round it may brush a neighbour too: the
    closing shifts them with it, and a finger that passed a neighbour a millimetre off on the
    way in meets it on the way out (N = 16 scene 3912074293). The arm and the hand's body are
    still kept off everything; whether the brush moves the neighbour is physics', and the
    judge's (an object moved more than its limit fails the episode)."""
    margin = config.sim.motion.collision_margin
    neighbours = {b for b in world.bodies.values() if b != held.body}
    for fingers_brush in (set(), neighbours):
        loose = make_checker(world, margin, held=held, ignore=fingers_brush, passable=others, held_vs_others=False)
        try:
            return pull_out(loose)
        except MotionError:
            continue
    return None


def clear_of_shelf(world: SimWorld, oid: str, start: np.ndarray, end: np.ndarray) -> np.ndarray | None:
    """The point of the retreat line start-end where the held object's footprint has just
    left the shelf (the pinch its circumradius in front of the shelf's front line), when the
    line goes beyond that point and does not start there, else None.

    Why: the target only has to leave the shelf, but its retreat runs on to the pre-grasp
    position; for a target deep in the shelf and tall, the elbow there folds onto the object in
    the hand (N = 7 scene 3814087392: the held target 1 mm into panda_link4 at the line's last
    waypoint). Stopping once the object is out avoids that pose; the line is shortened only
    when the whole one collides, so retrievals that worked are driven as before."""
    stop = world.shelf_front_y - circumradius(world.scene.get(oid))
    if not end[1] < stop < start[1]:
        return None
    s = (start[1] - stop) / (start[1] - end[1])
    return start + (end - start) * s


def _carry_out_of_shelf(world: SimWorld, held: Held, orn, config: Config, rng, stats: PlanStats) -> None:
    """The approach began inside the shelf (a shallow line meets a side wall first): bring the
    held target out through the opening, in free space, to a pose in front of the shelf."""
    sim = config.sim
    checker = make_checker(world, sim.motion.collision_margin, held=held, held_margin=sim.motion.held_margin)
    pinch, _ = world.pinch_pose()
    q_now = world.arm_q()
    goal = exit_position(world, pinch, config)
    with preserved(world):
        try:  # the straight way out first: the tool keeps its heading, the shortest sweep
            path = cartesian_line(world, checker, q_now, pinch, goal, orn, sim.motion, stats)
        except MotionError:
            q_out = solve_ik(world, goal, orn, sim.motion, rng, seeds=[q_now], accept=checker.free)
            if q_out is None:
                raise EpisodeFailure(f"{held.oid}: no IK for carrying it out in front of the shelf") from None
            try:
                path = rrt_connect(world, checker, q_now, q_out, sim.motion, stats)
            except MotionError as exc:
                raise EpisodeFailure(f"{held.oid}: carrying it out of the shelf: {exc}") from None
    drive_checked(world, path, config, f"carrying {held.oid} out of the shelf")


def _dropped(world: SimWorld) -> set[int]:
    return {b for oid, b in world.bodies.items() if world.in_tub(oid)}


def go_home(world: SimWorld, config: Config, stats: PlanStats) -> None:
    """Plan the arm home, keeping clear of the tub's contents where a path does: they have been
    removed already and may be brushed where none does, but an arm swinging home through a
    tall cylinder standing in the tub knocked it over the rim (1266979667, 4199216649; N = 16)."""
    m, dropped = config.sim.motion, _dropped(world)
    # the arm swings home fast and lags its path; a path grazing the shelf by a millimetre
    # jammed the upper arm under the shelf top, so room is asked for first where there is room
    rules = [
        (passable, room) for passable in ((set(), dropped) if dropped else (set(),)) for room in (m.home_clearance, 0.0)
    ]
    home = np.array(config.sim.robot.home)
    q_now = world.arm_q()
    with preserved(world):
        path, last = None, None
        for passable, room in rules:
            checker = make_checker(world, m.collision_margin, passable=passable, clearance=room)
            try:
                path = rrt_connect(world, checker, q_now, home, m, stats)
                break
            except MotionError as exc:
                last = exc
        if path is None:
            # Let go above the tub, the arm can rest a hair inside its own links' contact
            # distance; a straight joint move home that is free once under way is safe then.
            assert last is not None  # every rule was tried and failed
            start_stuck = str(last).startswith("the start configuration")
            step = m.home_escape_step
            away = q_now + (home - q_now) * min(1.0, step / max(float(np.max(np.abs(home - q_now))), step))
            if not (start_stuck and checker.free_segment(away, home, m.segment_check_step)):
                raise EpisodeFailure(f"returning home: {last}") from None
            path = JointPath([q_now, home], "line")
    drive_checked(world, path, config, "home")


def _near_pinch(world: SimWorld, held: Held, config: Config) -> bool:
    pinch, _ = world.pinch_pose()
    return float(np.linalg.norm(world.pose(held.oid)[0] - pinch)) < config.sim.grasp.slip_distance


def _set_down_motion(
    world: SimWorld,
    held: Held,
    spot,
    facing: float,
    heights: tuple[float, list[float]],
    roomy: CollisionChecker,
    config: Config,
    rng,
    stats: PlanStats,
):
    """(configuration above the spot, straight descent to the set-down pose) for the first tool
    heading that allows both with room to spare, going down as far as the release heights
    allow (lowest first), or None."""
    sim = config.sim
    high_z, low_zs = heights
    for turn in sim.tub.drop_headings_deg:
        orn = horizontal_grasp(facing + math.radians(turn))
        # put the object's centre, not the pinch point, over the spot
        reach, _ = pb.multiplyTransforms((0, 0, 0), orn, held.offset_pos, (0, 0, 0, 1))
        xy = world.tub_centre + np.asarray(spot) - np.asarray(reach[:2])
        high = np.array([*xy, high_z])
        q_high = solve_ik(world, high, orn, sim.motion, rng, seeds=[world.arm_q()], accept=roomy.free)
        if q_high is None:
            continue
        for low_z in low_zs:
            try:
                return q_high, cartesian_line(
                    world, roomy, q_high, high, np.array([*xy, low_z]), orn, sim.motion, stats
                )
            except MotionError:
                continue
    return None


def _plan_set_down(
    world: SimWorld,
    held: Held,
    spots,
    facing: float,
    heights: tuple[float, list[float]],
    clearances: tuple[CollisionChecker, ...],
    checker: CollisionChecker,
    config: Config,
    rng,
    stats: PlanStats,
):
    """(path from here to above a spot, descent, None), or (None, None, the last planning error).

    A free-space path over the first spot may not exist (a tall object set down beside it), so
    the next spots are tried, up to tub.max_spot_plans motion plans; each clearance in turn, as
    a filling tub may leave no spot with room to spare and then the paths' own margin has to do."""
    q_now = world.arm_q()
    planned, last = 0, None
    for clearance, spot in ((c, s) for c in clearances for s in spots):
        world.set_arm(q_now)
        motion = _set_down_motion(world, held, spot, facing, heights, clearance, config, rng, stats)
        if motion is None:
            continue
        planned += 1
        try:
            return rrt_connect(world, checker, q_now, motion[0], config.sim.motion, stats), motion[1], None
        except MotionError as exc:
            last = exc
            if planned == config.sim.tub.max_spot_plans:
                break
    return None, None, last


def _drop_in_tub(world: SimWorld, held: Held, config: Config, rng, stats: PlanStats) -> None:
    """Carry the held object over a free spot of the tub, lower it straight down and set it
    down upright on the floor."""
    sim = config.sim
    base = np.asarray(world.scene.robot_base)
    facing = math.atan2(base[1] - world.tub_centre[1], base[0] - world.tub_centre[0])
    pinch, _ = world.pinch_pose()
    # pinch heights: the object's bottom above the rim (carrying), then the release heights above the floor
    pinch_above_bottom = pinch[2] - world.pose(held.oid)[0][2] + world.scene.get(held.oid).top / 2
    heights = (
        world.tub_rim_z + sim.tub.carry_clearance + pinch_above_bottom,
        [world.tub_floor_z + h + pinch_above_bottom for h in sorted(sim.tub.release_heights)],
    )
    checker = make_checker(world, sim.motion.collision_margin, held=held, held_margin=sim.motion.held_margin)
    # the set-down keeps the arm farther from the tub than any path must: low in the tub, a link
    # a millimetre from a wall sags onto it and the way home starts in collision
    roomy = make_checker(world, sim.tub.arm_clearance, held=held, held_margin=sim.motion.held_margin)
    occupied = [world.pose(oid)[0][:2] - world.tub_centre for oid in world.bodies if world.in_tub(oid)]
    spots = release_spots(sim.tub, occupied, base[:2] - world.tub_centre)
    with preserved(world):
        path, down, last = _plan_set_down(
            world, held, spots, facing, heights, (roomy, checker), checker, config, rng, stats
        )
    if path is None and last is not None:
        raise EpisodeFailure(f"{held.oid}: carrying it to the tub: {last}")
    if path is None:
        raise EpisodeFailure(
            f"{held.oid}: no spot in the tub to set it down (no collision-free IK above a spot and straight down to it)"
        )
    drive_checked(world, path, config, f"carrying {held.oid} to the tub")
    drive_checked(world, down, config, f"setting {held.oid} down in the tub")
    ctl.release(world, held, config)
    world.step(sim.physics.settle_steps)
    if not world.in_tub(held.oid):
        raise EpisodeFailure(f"{held.oid}: released but did not land in the tub")
    # back off upwards, clear of what was just dropped, before planning the way home
    pinch, orn = world.pinch_pose()
    clear = make_checker(world, sim.motion.collision_margin, ignore=set(world.bodies.values()))
    with preserved(world):
        try:
            up = cartesian_line(
                world, clear, world.arm_q(), pinch, pinch + np.array([0, 0, sim.tub.back_off]), orn, sim.motion, stats
            )
        except MotionError:
            up = None
    if up is not None:
        drive_checked(world, up, config, "backing off the tub")
    ctl.unghost(world, held.body)
