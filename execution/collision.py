"""Is this arm configuration free? Every arm and gripper link against the shelf, the tub, every
object not held, and the arm itself; a held object is carried along and checked too, against
everything but the hand holding it.

PyBullet's checks teleport the robot (and the held object) in the live PyBullet world, so
callers wrap planning in `planning(world)`, which restores every body exactly afterwards; the
compiled world's checks move nothing, and there a planning block poses its hypothetical state
(fingers, parked objects) in the planning world alone.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from shelfpick.execution.world import SimWorld

# Where a checker answers: PyBullet's own contact pipeline on the posed multibody, or the
# compiled planning world (execution/planning_world.py, Pinocchio and coal). configs/sim.yaml
# motion.world picks one; `make_checker` builds it.
MOTION_WORLDS: tuple[str, ...] = ("pybullet", "pinocchio")


@dataclass
class Held:
    """An object in the gripper: its body and its pose in the pinch frame."""

    oid: str
    body: int
    offset_pos: tuple
    offset_orn: tuple
    constraint: int | None = None


def hold_offset(world: SimWorld, body: int) -> tuple[tuple, tuple]:
    """The body's pose in the pinch frame where the hand is now: how it is held if the pads
    close on it here."""
    pos, orn = world.pinch_pose()
    opos, oorn = pb.getBasePositionAndOrientation(body, physicsClientId=world.client)
    inv_p, inv_o = pb.invertTransform(pos, orn)
    return pb.multiplyTransforms(inv_p, inv_o, opos, oorn)


@contextmanager
def preserved(world: SimWorld):
    """Run a block that moves bodies around for checking, then put everything back."""
    state = pb.saveState(physicsClientId=world.client)
    try:
        yield
    finally:
        pb.restoreState(stateId=state, physicsClientId=world.client)
        pb.removeState(state, physicsClientId=world.client)


def _hypothesis(world: SimWorld):
    """The compiled world's innermost planning block's state, or None (PyBullet's checker, or
    outside every block: the world itself is posed then)."""
    if not compiled(world):
        return None
    from shelfpick.execution.planning_world import planning_world

    return planning_world(world).hypothesis


@contextmanager
def planning(world: SimWorld):
    """A block that poses the world for planning (`pose_arm`, `pose_fingers`, `park`) and
    leaves it as it was. With PyBullet's checker the physics world is posed and `preserved`
    restores it; with the compiled world's, which never reads PyBullet's arm, the fingers and
    parked bodies are posed in the planning world alone and PyBullet is not touched, where
    saving and restoring its whole state took 5-10 ms a block (two per grasp planned)."""
    if compiled(world):
        from shelfpick.execution.planning_world import planning_world

        with planning_world(world).hypothetical():
            yield
    else:
        with preserved(world):
            yield


def pose_arm(world: SimWorld, q) -> None:
    """The arm at q for the checks that follow in a planning block; nothing in a compiled
    world's block, whose queries all name their configuration."""
    if _hypothesis(world) is None:
        world.set_arm(q)


def pose_fingers(world: SimWorld, travel: float) -> None:
    """The fingers at `travel` for the checkers made next (`SimWorld.set_fingers`)."""
    h = _hypothesis(world)
    if h is None:
        world.set_fingers(travel)
    else:
        h.fingers = np.full(len(world.robot.fingers), float(travel))


def park(world: SimWorld, bodies: list[int], pos: tuple, orn: tuple) -> None:
    """Move bodies out of the way for the checkers made next, in the order given (the order
    bodies are moved in changes Bullet's contact order)."""
    h = _hypothesis(world)
    for b in bodies:
        if h is None:
            pb.resetBasePositionAndOrientation(b, pos, orn, physicsClientId=world.client)
        else:
            h.poses[b] = (tuple(pos), tuple(orn))


def hold_offset_at(world: SimWorld, body: int, q) -> tuple[tuple, tuple]:
    """`hold_offset` with the arm at q: in a compiled world's planning block by the planning
    world's forward kinematics and the body's pose there, the arm left where it is."""
    h = _hypothesis(world)
    if h is None:
        world.set_arm(q)
        return hold_offset(world, body)
    from shelfpick.execution.planning_world import planning_world

    pw = planning_world(world)
    pos, orn = pw.pinch_pose(np.asarray(q, float))
    opos, oorn = pw.body_pose(body)
    inv_p, inv_o = pb.invertTransform(pos.tolist(), orn.tolist())
    return pb.multiplyTransforms(inv_p, inv_o, opos, oorn)


class CollisionChecker:
    def __init__(
        self,
        world: SimWorld,
        margin: float,
        held: Held | None = None,
        ignore: set[int] | None = None,
        passable: set[int] | None = None,
        held_margin: float | None = None,
        clearance: float = 0.0,
        held_vs_others: bool = True,
    ):
        """`clearance`: keep the arm this far from every body (the shelf and tub parts, every
        object), by distance queries; contacts alone are reported only a millimetre or two out.
        `held_vs_others` False checks the held object against the arm only: a grasp planned
        ahead looks at where its pull-out takes the object relative to the arm, and leaves the
        neighbours to the pull-out planned when the pads have closed."""
        self.held_vs_others = held_vs_others
        self.world = world
        self.margin = margin
        self.held_margin = margin if held_margin is None else held_margin
        self.held = held
        # bodies that may touch the fingers right now (the object being grasped)
        self.ignore = set(ignore or ())
        # bodies nothing needs to avoid (objects already dropped in the tub)
        self.passable = set(passable or ())
        self.checks = 0
        # a world built from a perceived scene knows each object only to within its pose_sigma:
        # the arm keeps sigma_margin_k σ from it, except from the object being grasped, whose
        # uncertainty the pre-shaped opening absorbs, and from the one in the hand
        k, cap = world.sigma_margin_k, world.config.sim.motion.sigma_margin_cap
        exempt = self.ignore | ({held.body} if held is not None else set())
        self.uncertain = {}
        for o in world.scene.objects:
            b = world.bodies.get(o.id)
            if o.pose_sigma is not None and b is not None and b not in exempt:
                self.uncertain[b] = min(cap, k * max(o.pose_sigma.x, o.pose_sigma.y))
        if clearance > 0:
            for b in list(world.static.values()) + list(world.bodies.values()):
                if b not in exempt:
                    self.uncertain[b] = max(self.uncertain.get(b, 0.0), clearance)

    def place_held(self) -> None:
        if self.held is None:
            return
        w = self.world
        pos, orn = w.pinch_pose()
        p, o = pb.multiplyTransforms(pos, orn, self.held.offset_pos, self.held.offset_orn)
        pb.resetBasePositionAndOrientation(self.held.body, p, o, physicsClientId=w.client)

    def collisions(self, q) -> list[tuple[int, int, float]]:
        """(body, link, distance) of every contact closer than the margin at configuration q."""
        w, c = self.world, self.world.client
        self.checks += 1
        w.set_arm(q)
        self.place_held()
        pb.performCollisionDetection(physicsClientId=c)
        robot = w.robot.body
        hits = []
        for pt in pb.getContactPoints(bodyA=robot, physicsClientId=c):
            other, link_a, dist = pt[2], pt[3], pt[8]
            # the arm's own links sit millimetres apart in many poses: only overlap counts there,
            # and closed fingers pressing on each other are no collision at all
            if dist >= (0.0 if other == robot else self.margin):
                continue
            if other == robot and link_a in w.robot.finger_links and pt[4] in w.robot.finger_links:
                continue
            if self.held is not None and other == self.held.body:
                # what the hand holds may touch the hand, not the arm: the constraint holding
                # it gives way when a swing carries it through the arm's own base
                if link_a in w.robot.arm_links and dist < self.margin:
                    hits.append((other, link_a, dist))
                continue
            if other in self.ignore and link_a in w.robot.finger_links or other in self.passable:
                continue
            hits.append((other, link_a, dist))
        if self.held is not None and self.held_vs_others:
            for pt in pb.getContactPoints(bodyA=self.held.body, physicsClientId=c):
                if pt[2] != robot and pt[8] < self.held_margin and pt[2] not in self.passable:
                    hits.append((pt[2], -1, pt[8]))
        # Bullet reports contacts only between bodies whose tight bounding boxes overlap (never
        # at a distance between two boxes), so a margin of centimetres needs a distance query
        for body, m in self.uncertain.items():
            if body in self.passable or m <= self.margin:
                continue
            for who in (robot, self.held.body if self.held is not None and self.held_vs_others else None):
                if who is None:
                    continue
                for pt in pb.getClosestPoints(who, body, m, physicsClientId=c):
                    hits.append((body, pt[3] if who == robot else -1, pt[8]))
                    break
        return hits

    def free(self, q) -> bool:
        q = np.asarray(q)
        r = self.world.robot
        if np.any(q < r.lower) or np.any(q > r.upper):
            return False
        return not self.collisions(q)

    def free_segment(self, a, b, max_step: float) -> bool:
        """Every configuration on the straight joint-space segment a-b is free (checked every max_step rad)."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / max_step)))
        return all(self.free(a + (b - a) * (k / n)) for k in range(n + 1))

    def first_blocked(self, qs: np.ndarray) -> int:
        """The index of the first of the configurations qs (k, 7) that is not free, checked in
        their order and stopping there, or len(qs) when all are: a whole edge in one call."""
        for k, q in enumerate(qs):
            if not self.free(q):
                return k
        return len(qs)

    def describe(self, q, hits: list[tuple[int, int, float]] | None = None) -> str:
        """What configuration q touches, for error messages; `hits`: its `collisions(q)` where
        the caller has them already."""
        q = np.asarray(q)
        r = self.world.robot
        if np.any(q < r.lower) or np.any(q > r.upper):
            return "the joint limits"
        names = sorted({self._name(b, link) for b, link, _ in (self.collisions(q) if hits is None else hits)})
        return ", ".join(names) or "nothing"

    def _name(self, body: int, link: int) -> str:
        """A body's name; the object in the hand is named as held and by what it meets: "the
        target collides with target" read as the object counted against itself (it was the
        held target against the elbow)."""
        name = self.world.name_of(body)
        if self.held is None or body != self.held.body:
            return name
        if link == -1:
            return f"{name} (held)"
        return f"{name} (held, against {self.world.link_name(link)})"


def compiled(world: SimWorld) -> bool:
    """Whether this world's motion queries go to the compiled planning world."""
    return world.config.sim.motion.world == "pinocchio"


def make_checker(
    world: SimWorld,
    margin: float,
    held: Held | None = None,
    ignore: set[int] | None = None,
    passable: set[int] | None = None,
    held_margin: float | None = None,
    clearance: float = 0.0,
    held_vs_others: bool = True,
) -> CollisionChecker:
    """The checker of the world `sim.motion.world` names, with `CollisionChecker`'s rules."""
    cls = CollisionChecker
    if compiled(world):
        from shelfpick.execution.compiled_checker import CompiledChecker  # Pinocchio loads only when asked for

        cls = CompiledChecker
    return cls(world, margin, held, ignore, passable, held_margin, clearance, held_vs_others)
