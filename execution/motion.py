"""Motion planning for one grasp: joint-space RRTConnect (OMPL) plus straight Cartesian segments.

A grasp is approached along its graspable direction, horizontally, from a pre-grasp pose
outside the shelf. The free-space part (current configuration to pre-grasp, or to the tub)
is OMPL's RRTConnect in the 7-D joint space, simplified and seeded for reproducibility; the
approach, lift and retreat are straight lines of the pinch point, solved by checked IK every
few millimetres and collision-checked at each step. An invalid start or goal fails at once.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou
from scipy.spatial.transform import Rotation

from shelfpick.config import MotionConfig
from shelfpick.execution.collision import CollisionChecker, compiled
from shelfpick.execution.ik import continued_ik, line_step, solve_ik
from shelfpick.execution.simplify import SIMPLIFIERS
from shelfpick.execution.world import SimWorld

ou.setLogLevel(ou.LOG_WARN)
_STREAM = {"seed": 0, "query": 0}


def seed_ompl(seed: int) -> None:
    """Start the episode's stream of OMPL seeds: query k of the episode is seeded from (seed, k).

    OMPL has one process-wide seed generator, so seeding it once per process would make each
    query depend on every query that process ran before (in a worker pool: on scheduling).
    Re-seeding before every query makes an episode repeat exactly wherever it runs."""
    _STREAM["seed"], _STREAM["query"] = int(seed), 0


def ompl_queries() -> int:
    """How many OMPL queries the episode's stream has seeded so far (a mark for `rewind_ompl`)."""
    return _STREAM["query"]


def rewind_ompl(mark: int) -> None:
    """Seed the next queries as if none had run since `mark`: checks whose answers were not
    taken (a plan made again and not adopted) then leave the rest of the episode as it was."""
    _STREAM["query"] = mark


def _reseed() -> None:
    k = _STREAM["query"]
    _STREAM["query"] += 1
    seed = int(np.random.default_rng([_STREAM["seed"], k]).integers(1, 2**31 - 1))
    # OMPL logs an error on every re-seed after the first (it cannot know the caller re-seeds
    # on purpose); the new seed does take effect
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(seed)
    ou.setLogLevel(ou.LOG_WARN)


class MotionError(Exception):
    """A motion that cannot be planned; the message names the cause (no IK, no plan in budget...)."""


class LineIKError(MotionError):
    """A straight line that ran out of IK part of the way: `reached` are its waypoints up to
    there (the start first), of `steps` in all, each solved and collision-checked as on a whole
    line, so a caller can use the part that exists (a shorter grasp approach)."""

    def __init__(self, message: str, reached: list[np.ndarray], steps: int):
        super().__init__(message)
        self.reached, self.steps = reached, steps


class LineBlockedError(MotionError):
    """A straight line that met something part way: `reached` and `steps` as for `LineIKError`;
    `shelf`: everything it met is part of the shelf (a board, a wall), which no removal clears,
    so the part of the line before it is worth keeping (a shortened grasp approach)."""

    def __init__(self, message: str, reached: list[np.ndarray], steps: int, shelf: bool):
        super().__init__(message)
        self.reached, self.steps, self.shelf = reached, steps, shelf


def _blocked(world: SimWorld, checker: CollisionChecker, q, reached: list, steps: int) -> LineBlockedError:
    static = set(world.static.values())
    hits = checker.collisions(q)
    shelf = all(b in static for b, _, _ in hits)
    return LineBlockedError(f"straight segment collides with {checker.describe(q, hits)}", reached, steps, shelf)


def horizontal_grasp(phi: float, flip: bool = False) -> np.ndarray:
    """Quaternion (x, y, z, w) of a tool coming horizontally from direction φ (object → gripper).

    Tool z (out of the flange) points at the object, x is the closing axis; `flip` turns the
    hand half a turn about z, which grips the same way with the wrist the other way round.
    """
    z = np.array([-math.cos(phi), -math.sin(phi), 0.0])
    x = np.array([-math.sin(phi), math.cos(phi), 0.0])
    if flip:
        x = -x
    y = np.cross(z, x)
    return Rotation.from_matrix(np.column_stack([x, y, z])).as_quat()


@dataclass
class JointPath:
    waypoints: list[np.ndarray]
    kind: str  # "rrt" or "line"
    planning_time_s: float = 0.0


@dataclass
class PlanStats:
    time_s: float = 0.0
    queries: int = 0
    grasp_s: float = 0.0  # time spent planning the grasp of the current removal


def rrt_connect(
    world: SimWorld, checker: CollisionChecker, start, goal, motion: MotionConfig, stats: PlanStats
) -> JointPath:
    """Joint-space path from start to goal, or MotionError. Both ends are checked first."""
    t0 = time.perf_counter()
    stats.queries += 1
    r = world.robot
    # a measured configuration can sit a hair outside a limit after physics; pull it back in
    start = np.clip(np.asarray(start, float), r.lower, r.upper)
    for name, q in (("start", start), ("goal", goal)):
        if not checker.free(q):
            raise MotionError(f"the {name} configuration is in collision ({checker.describe(q)})")
    if checker.free_segment(start, goal, motion.segment_check_step):
        stats.time_s += time.perf_counter() - t0
        return JointPath([np.asarray(start), np.asarray(goal)], "rrt", time.perf_counter() - t0)
    # a coarse search is fast but its edges may clip a thin wall between checks: its path is
    # checked at the fine step, and searched again at half the step while that fails (a search
    # at the fine step itself costs its ratio to the coarse one, 12 times, so it comes last)
    step = motion.rrt_check_step
    path = _ompl_path(r.lower, r.upper, checker, start, goal, motion, step)
    while (
        path is not None
        and step > motion.segment_check_step
        and not all(checker.free_segment(a, b, motion.segment_check_step) for a, b in zip(path[:-1], path[1:]))
    ):
        step = max(step / 2, motion.segment_check_step)
        path = _ompl_path(r.lower, r.upper, checker, start, goal, motion, step)
    stats.time_s += time.perf_counter() - t0
    if path is None:
        raise MotionError(f"no motion plan within {motion.max_checks} collision checks")
    return JointPath(path, "rrt", time.perf_counter() - t0)


def _within(count: int) -> ob.PlannerTerminationCondition:
    """A termination condition that ends after `count` checks (OMPL checks it once per round)."""
    used = [0]

    def enough() -> bool:
        used[0] += 1
        return used[0] > count

    return ob.PlannerTerminationCondition(enough)


@lru_cache(maxsize=512)
def _bisection(count: int) -> np.ndarray:
    """The fractions of an edge OMPL's discrete motion validator checks between its ends when
    it is `count` segments long, in the order it checks them: the middle first, then the
    middles of the halves, breadth first (a collision is found sooner than end to end)."""
    order = []
    queue = deque([(1, count - 1)] if count >= 2 else [])
    while queue:
        lo, hi = queue.popleft()
        mid = (lo + hi) // 2
        order.append(mid)
        if lo < mid:
            queue.append((lo, mid - 1))
        if hi > mid:
            queue.append((mid + 1, hi))
    return np.array(order, float) / float(count)


class EdgeValidator(ob.MotionValidator):
    """OMPL's discrete motion validator, the same configurations in the same order, with the
    whole edge handed to the checker at once (`first_blocked`): OMPL's own calls back into
    Python once per configuration, about a quarter of what a compiled check costs."""

    def __init__(self, si, space, checker: CollisionChecker, checks: list[int]):
        super().__init__(si)
        self.space, self.checker, self.checks = space, checker, checks
        self.dim = space.getDimension()

    def checkMotion(self, s1, s2) -> bool:
        dim = self.dim
        a = np.array([s1[i] for i in range(dim)])
        b = np.array([s2[i] for i in range(dim)])
        # the far end first, then the inner configurations as OMPL interpolates them
        qs = np.vstack((b, a + (b - a) * _bisection(self.space.validSegmentCount(s1, s2))[:, None]))
        k = self.checker.first_blocked(qs)
        self.checks[0] += min(k + 1, len(qs))
        return k == len(qs)


def _ompl_path(lower, upper, checker: CollisionChecker, start, goal, motion: MotionConfig, check_step: float):
    # Everything OMPL owns stays local to this function: nanobind reports leaks otherwise.
    _reseed()
    space = ob.RealVectorStateSpace(len(lower))
    bounds = ob.RealVectorBounds(len(lower))
    for i, (lo, hi) in enumerate(zip(lower, upper)):
        bounds.setLow(i, float(lo))
        bounds.setHigh(i, float(hi))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    dim = len(lower)
    checks = [0]

    def valid(s) -> bool:
        checks[0] += 1
        return checker.free([s[i] for i in range(dim)])

    setup.setStateValidityChecker(valid)
    si = setup.getSpaceInformation()
    # OMPL takes the resolution as a fraction of the space's extent (13.4 rad for the Panda)
    si.setStateValidityCheckingResolution(check_step / space.getMaximumExtent())
    edges = EdgeValidator(si, space, checker, checks)
    si.setMotionValidator(edges)
    s, g = space.allocState(), space.allocState()
    for i in range(dim):
        s[i], g[i] = float(start[i]), float(goal[i])
    setup.setStartAndGoalStates(s, g)
    setup.setPlanner(og.RRTConnect(setup.getSpaceInformation()))
    # bounded by the collision checks it makes, not by seconds (as the simplifier below is by
    # rounds): a time budget made the outcome of a hard query depend on how busy the machine was
    status = setup.solve(ob.PlannerTerminationCondition(lambda: checks[0] >= motion.max_checks))
    if not bool(status) or not setup.haveExactSolutionPath():
        return None
    sol = setup.getSolutionPath()
    if motion.simplify_rounds > 0:
        # bounded by rounds or by the path, not seconds: a time budget would make the path depend on the load
        SIMPLIFIERS[motion.simplifier](setup.getPathSimplifier(), sol, _within(motion.simplify_rounds))
    return [np.array([sol.getState(k)[i] for i in range(dim)]) for k in range(sol.getStateCount())]


def cartesian_line(
    world: SimWorld, checker: CollisionChecker, q_start, p_from, p_to, orn, motion: MotionConfig, stats: PlanStats
) -> JointPath:
    """Joint waypoints moving the pinch point on a straight line, every `cartesian_step` metres."""
    t0 = time.perf_counter()
    p_from, p_to = np.asarray(p_from, float), np.asarray(p_to, float)
    steps = max(1, int(math.ceil(np.linalg.norm(p_to - p_from) / motion.cartesian_step)))
    q_prev = np.asarray(q_start, float)
    try:
        if compiled(world):
            out = _compiled_line(world, checker, q_prev, p_from, p_to, orn, motion, steps)
        else:
            out = _line_from(world, checker, [q_prev], p_from, p_to, orn, motion, steps)
    finally:
        stats.time_s += time.perf_counter() - t0
    return JointPath(out, "line", time.perf_counter() - t0)


def _next_waypoint(
    world: SimWorld, q_prev, p_from, p_to, k: int, steps: int, orn, motion: MotionConfig, jac: list | None = None
):
    """Waypoint k of the line by iterative IK from the one before, or None where the IK gives
    out. `jac`: PyBullet's finite-difference Jacobian, kept from waypoint to waypoint (5 mm
    apart, it barely changes; the planning world's exact one is not kept)."""
    target = p_from + (p_to - p_from) * (k / steps)
    q = line_step(world, q_prev, target, orn, motion, jac) if motion.line_ik_iterations else None
    if q is None and compiled(world):
        q = continued_ik(world, target, orn, motion, q_prev)
    elif q is None:
        q = solve_ik(world, target, orn, motion, None, seeds=[q_prev])
    # only the seeded answer is continuous with the line so far; a re-seeded one would jump
    if q is None or np.max(np.abs(q - q_prev)) > motion.max_joint_step:
        return None
    return q


def _line_from(world, checker, out: list, p_from, p_to, orn, motion: MotionConfig, steps: int) -> list:
    """The line continued from its waypoint len(out) - 1 by iterative IK, each checked."""
    jac: list = [None]
    for k in range(len(out), steps + 1):
        q = _next_waypoint(world, out[-1], p_from, p_to, k, steps, orn, motion, jac)
        if q is None:
            raise LineIKError(f"no IK along the straight segment ({k}/{steps})", out, steps)
        if not checker.free(q):
            raise _blocked(world, checker, q, out, steps)
        out.append(q)
    return out


def _compiled_line(world, checker, q_start, p_from, p_to, orn, motion: MotionConfig, steps: int) -> list:
    """The line in the planning world: closed form while q7 can stay (`PlanningWorld.line_ik`),
    the iterative steps from where it cannot, its kinematics kept per line (`known_line`) and
    only the collision checks made anew, in the order and with the answers a line worked out
    afresh gives (the waypoints are the same numbers: the kinematics is deterministic)."""
    from shelfpick.execution.planning_world import planning_world

    pw = planning_world(world)
    orn = np.asarray(orn, float)
    key = (
        q_start.tobytes(),
        p_from.tobytes(),
        p_to.tobytes(),
        orn.tobytes(),
        steps,
        motion.max_joint_step,
        motion.line_ik_iterations,
        motion.line_ik_position_tol,
        motion.line_ik_orientation_tol,
        motion.line_ik_damping,
        motion.ik_q7_step,
    )
    points = p_from + (p_to - p_from) * (np.arange(1, steps + 1)[:, None] / steps)
    line = pw.known_line(key, q_start, points, orn, motion.max_joint_step)
    prefix = line.waypoints[: line.prefix]
    for i, known in enumerate(prefix):
        if not checker.free(known):
            raise _blocked(world, checker, known, [q_start, *(p.copy() for p in prefix[:i])], steps)
    out = [q_start, *(known.copy() for known in prefix)]
    # the iterative part: known waypoints replayed, the rest worked out and kept
    for k in range(len(out), steps + 1):
        q: np.ndarray | None
        if k - 1 < len(line.waypoints):
            q = line.waypoints[k - 1]
        elif line.ends:
            q = None
        else:
            q = _next_waypoint(world, out[-1], p_from, p_to, k, steps, orn, motion)
            if q is None:
                line.ends = True
            else:
                line.waypoints.append(q)
        if q is None:
            raise LineIKError(f"no IK along the straight segment ({k}/{steps})", out, steps)
        if not checker.free(q):
            raise _blocked(world, checker, q, out, steps)
        out.append(q.copy())
    return out
