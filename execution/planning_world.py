"""The planning world: the robot and the belief scene as compiled collision geometry (Pinocchio
and coal), beside the PyBullet world the robot acts in.

Why a second world: PyBullet answers a collision query by posing its multibody and running its
whole contact pipeline, about a millisecond a configuration from Python, and reports contacts
only where bounding boxes overlap, so a margin above a millimetre or two means little. Here the
Panda and the 2F-85 come from the same merged URDF PyBullet loads (the links' meshes as their
convex hulls, as Bullet takes them), the shelf, walls, tub and objects as boxes and cylinders,
and a query is forward kinematics plus one broad-phase pass in C++, each pair judged by its own
distance threshold (coal's security margin): "closer than m" means what m says. A compiled box
bound in front of it (`broad_phase`) answers the configurations it can prove free.

One `PlanningWorld` serves a `SimWorld` for its whole life (`planning_world`): built on first
use, it reads the bodies' poses from PyBullet whenever a checker is made (a removal, an object
parked away for a hypothetical state), so it never goes stale and is never rebuilt. PyBullet
stays the physics: every path is still driven and judged there.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import lru_cache
from weakref import WeakKeyDictionary

import coal
import numpy as np
import pinocchio as pin
import pybullet as pb

from shelfpick.execution.broad_phase import WorldBoxes
from shelfpick.execution.panda_ik import flange_ik_batch, flange_ik_rows
from shelfpick.execution.robot_model import ARM_JOINTS, FINGER_JOINTS, FINGER_LINKS, PINCH_LINK, robot_urdf_path
from shelfpick.execution.world import SimWorld

FLANGE_LINK = "panda_link8"
CAMERA_GEOM_LINK = "wrist_camera"


@lru_cache(maxsize=2)
def _robot_models(urdf: str) -> tuple[pin.Model, pin.GeometryModel]:
    """The merged robot's kinematic and collision models, meshes turned into their convex hulls
    (what Bullet collides with): parsed once per process, copied per world (the shapes shared)."""
    model = pin.buildModelFromUrdf(urdf)
    geom = pin.buildGeomFromUrdf(model, urdf, pin.GeometryType.COLLISION)
    for g in geom.geometryObjects:
        if isinstance(g.geometry, coal.BVHModelBase):
            # the hull of the mesh's points (qhull): the BVH's own convex representation keeps a
            # concave mesh's vertices and neighbours, on which GJK's hill climbing stops short
            g.geometry.buildConvexRepresentation(False)
            points = coal.StdVec_Vec3s()
            for p in np.array(g.geometry.convex.points()):
                points.append(p)
            g.geometry = coal.Convex.convexHull(points, False, "Qt")
    return model, geom


def _se3(pos, orn) -> pin.SE3:
    return pin.XYZQUATToSE3(np.array([*pos, *orn], float))


@dataclass
class _Geoms:
    """Geometry indices of one PyBullet body: where it stands, and (objects) in the hand."""

    body: int
    standing: list[int]
    held: list[int] = field(default_factory=list)
    local: list[pin.SE3] = field(default_factory=list)  # each shape's placement in the body's frame


@dataclass
class Hypothesis:
    """What a planning block poses differently from PyBullet (`PlanningWorld.hypothetical`):
    the fingers' joint values, and bodies' poses (objects parked away); the rest is read from
    PyBullet as it stands."""

    fingers: np.ndarray | None = None
    poses: dict[int, tuple] = field(default_factory=dict)


class PlanningWorld:
    """The compiled copy of one SimWorld's robot, shelf, tub and objects."""

    def __init__(self, world: SimWorld):
        self.world = world
        c = world.client
        base_model, base_geom = _robot_models(str(robot_urdf_path()))
        self.model = base_model.copy()
        geom = base_geom.copy()
        # PyBullet reports the base's inertial frame (panda_link0's sits 5 cm up); the URDF's
        # link frame is that frame less its local inertial offset
        bpos, born = pb.getBasePositionAndOrientation(world.robot.body, physicsClientId=c)
        ipos, iorn = pb.getDynamicsInfo(world.robot.body, -1, physicsClientId=c)[3:5]
        base = _se3(bpos, born) * _se3(ipos, iorn).inverse()
        self.model.jointPlacements[1] = base * self.model.jointPlacements[1]
        for g in geom.geometryObjects:
            if g.parentJoint == 0:
                g.placement = base * g.placement
        self.base = base
        self.data = self.model.createData()
        names = [self.model.names[i] for i in range(self.model.njoints)]
        self.arm_idx = [self.model.idx_qs[names.index(n)] for n in ARM_JOINTS]
        self.finger_idx = [self.model.idx_qs[names.index(n)] for n in FINGER_JOINTS]
        self.pinch_frame = self.model.getFrameId(PINCH_LINK)
        self.flange_frame = self.model.getFrameId(FLANGE_LINK)
        seven = names.index(ARM_JOINTS[-1])
        # the flange and the pinch point in joint 7's frame: closed-form IK works on the flange
        self.flange_in_7 = self.model.frames[self.flange_frame].placement
        self.pinch_in_7 = self.model.frames[self.pinch_frame].placement
        self.pinch_in_flange = self.flange_in_7.inverse() * self.pinch_in_7
        # the same two as contiguous 4 x 4 arrays, as the compiled Newton steps take them
        self.base_matrix = np.ascontiguousarray(base.homogeneous)
        self.pinch_in_flange_matrix = np.ascontiguousarray(self.pinch_in_flange.homogeneous)
        # the arm's joints come first in the model's configuration, the fingers after them
        assert self.arm_idx == list(range(len(ARM_JOINTS)))
        self._no_fingers = np.zeros(self.model.nq - len(ARM_JOINTS))
        self.lower = np.array(self.model.lowerPositionLimit)[self.arm_idx]
        self.upper = np.array(self.model.upperPositionLimit)[self.arm_idx]

        # robot geometry: which PyBullet link each shape belongs to
        pb_links = {
            pb.getJointInfo(world.robot.body, j, physicsClientId=c)[12].decode(): j
            for j in range(pb.getNumJoints(world.robot.body, physicsClientId=c))
        }
        self.robot_geoms: list[int] = []
        self.geom_link: dict[int, int] = {}
        self.arm_geoms: set[int] = set()
        self.finger_geoms: set[int] = set()
        camera: list[int] = []
        for i, g in enumerate(geom.geometryObjects):
            link = self.model.frames[g.parentFrame].name
            self.robot_geoms.append(i)
            self.geom_link[i] = pb_links.get(link, -1)
            if link.startswith("panda_link"):
                self.arm_geoms.add(i)
            if link in FINGER_LINKS:
                self.finger_geoms.add(i)
            if link == CAMERA_GEOM_LINK:
                camera.append(i)

        self.bodies: dict[int, _Geoms] = {}
        for b in world.static.values():
            self.bodies[b] = self._add_static(geom, b)
        for oid, b in world.bodies.items():
            self.bodies[b] = self._add_object(geom, world, oid, b, seven)

        # the pairs a checker may ask about; each checker switches on the ones it needs
        self.pair_index: dict[tuple[int, int], int] = {}
        ends: list[tuple[int, int]] = []  # each pair's two geometries, in the model's order

        def pair(a: int, b: int) -> None:
            self.pair_index[(a, b)] = len(ends)
            ends.append((a, b))
            geom.addCollisionPair(pin.CollisionPair(a, b))

        others = [g for e in self.bodies.values() for g in e.standing]
        for r in self.robot_geoms:
            for o in others:
                pair(r, o)
        # PyBullet checks the robot against itself only between links neither of which is the
        # other's ancestor (URDF_USE_SELF_COLLISION_EXCLUDE_ALL_PARENTS): on this serial arm,
        # the wrist camera against the fingers (finger against finger is no collision)
        for cam in camera:
            for f in self.finger_geoms:
                pair(min(cam, f), max(cam, f))
        for e in self.bodies.values():
            for h in e.held:
                for o in others:
                    if o not in e.standing:
                        pair(o, h)
                for a in self.arm_geoms:
                    pair(a, h)
        self.geom = geom
        # each pair's two geometries, for switching pairs on by matrix (`pair_settings`)
        # (read back from the model pair by pair, they took longer than building the rest)
        assert len(ends) == len(geom.collisionPairs)
        self.pair_ends = np.array(ends, dtype=int).reshape(-1, 2)
        self.self_pairs = {(min(c_, f), max(c_, f)) for c_ in camera for f in self.finger_geoms}
        self._poses: dict[int, tuple] = {}
        self.version = 0  # counts the standing shapes' moves (`sync`), for `boxes.standing`
        # the objects' copies riding on joint 7, and which of them are switched on now for the
        # checker that used the model last (`CompiledChecker._take`)
        self.held_geoms = [g for e in self.bodies.values() for g in e.held]
        self.riding: frozenset[int] | None = None
        self.user: object | None = None
        # a checker's rules -> (pair thresholds, their `pair_settings`); kept for the world's
        # life: the rules name bodies and margins only, never poses
        self.checker_pairs: dict[tuple, tuple] = {}
        self.gdata = pin.GeometryData(geom)
        self.manager = pin.BroadPhaseManager_NaiveCollisionManager(self.model, geom, self.gdata)
        self.boxes = WorldBoxes(self.model, geom, len(self.robot_geoms))
        # a checker's rules -> the pairs `broad_phase.first_in_reach` bounds (moving shape first),
        # their thresholds and the moving shapes among them
        self.reach_pairs: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self.rules: tuple | None = None
        self._ik_cache: OrderedDict[tuple, object] = OrderedDict()
        # straight lines' kinematics, as far as each is known (`KnownLine`, motion.cartesian_line)
        self._lines: OrderedDict[tuple, KnownLine] = OrderedDict()
        # the state the innermost planning block poses, or None outside every block
        self.hypothesis: Hypothesis | None = None

    # -- building ----------------------------------------------------------------------------
    def _add_static(self, geom: pin.GeometryModel, body: int) -> _Geoms:
        c = self.world.client
        info = pb.getCollisionShapeData(body, -1, physicsClientId=c)[0]
        pos, orn = pb.getBasePositionAndOrientation(body, physicsClientId=c)
        shape = coal.Box(*info[3])
        idx = geom.addGeometryObject(pin.GeometryObject(f"static_{body}", 0, _se3(pos, orn), shape))
        return _Geoms(body, [idx], local=[pin.SE3.Identity()])

    def _add_object(self, geom, world: SimWorld, oid: str, body: int, seven: int) -> _Geoms:
        """An object as its PyBullet shapes (box, cylinder, or a cup's cylinder and handle box),
        twice: standing in the world, and riding on joint 7 for when the hand holds it."""
        c = world.client
        parts = []
        for shape_data in pb.getCollisionShapeData(body, -1, physicsClientId=c):
            kind, dims, lpos, lorn = shape_data[2], shape_data[3], shape_data[5], shape_data[6]
            if kind == pb.GEOM_BOX:
                parts.append((coal.Box(*dims), _se3(lpos, lorn)))
            elif kind == pb.GEOM_CYLINDER:
                parts.append((coal.Cylinder(dims[1], dims[0]), _se3(lpos, lorn)))
            else:
                raise ValueError(f"{oid!r}: a collision shape of kind {kind} has no compiled counterpart")
        # a compound body's shape frames are relative to its centre of mass frame, which
        # getBasePositionAndOrientation reports: the local poses above are in that frame
        entry = _Geoms(body, [])
        for k, (shape, local) in enumerate(parts):
            entry.standing.append(geom.addGeometryObject(pin.GeometryObject(f"{oid}_{k}", 0, local, shape)))
            entry.held.append(geom.addGeometryObject(pin.GeometryObject(f"{oid}_held_{k}", seven, local, shape)))
            entry.local.append(local)
        return entry

    def pair_settings(self, thresholds: dict[int, float]) -> tuple[np.ndarray, np.ndarray]:
        """(which pairs are active, each one's distance threshold as coal's security margin)
        as the two (ngeoms, ngeoms) matrices `use_rules` hands to C++ in one call each."""
        n = self.geom.ngeoms
        active = np.zeros((n, n), dtype=bool)
        margins = np.zeros((n, n))
        if thresholds:
            ends = self.pair_ends[np.fromiter(thresholds, dtype=int, count=len(thresholds))]
            values = np.fromiter(thresholds.values(), dtype=float, count=len(thresholds))
            for i, j in ((0, 1), (1, 0)):  # both triangles: a pair's first geometry may be the larger
                active[ends[:, i], ends[:, j]] = True
                margins[ends[:, i], ends[:, j]] = values
        return active, margins

    def use_rules(self, key: tuple, settings: tuple[np.ndarray, np.ndarray]) -> None:
        """Switch the world's pairs to a checker's rules (`pair_settings`), unless they are on.

        One GeometryData and one broad phase serve every checker of the world: switching the
        rules is two calls into C++ (about 13 µs), where a GeometryData and broad phase per set
        of rules cost about a millisecond to make, and a grasp makes a few new ones."""
        if self.rules == key:
            return
        active, margins = settings
        self.gdata.setActiveCollisionPairs(self.geom, active)
        # the distance requests' bound stays as it is: only the collision test takes the margin
        self.gdata.setSecurityMargins(self.geom, margins, True, False)
        self.rules = key

    # -- state -------------------------------------------------------------------------------
    @contextmanager
    def hypothetical(self) -> Iterator[Hypothesis]:
        """A block in which the fingers and parked bodies are posed here alone
        (`collision.pose_fingers`, `collision.park`), PyBullet untouched, and forgotten at its
        end: what `preserved` does for PyBullet's checker without saving and restoring the
        physics world's whole state (5-10 ms each). A nested block starts from its parent's."""
        before = self.hypothesis
        self.hypothesis = Hypothesis() if before is None else Hypothesis(before.fingers, dict(before.poses))
        try:
            yield self.hypothesis
        finally:
            self.hypothesis = before

    def body_pose(self, body: int) -> tuple:
        """The body's (position, orientation): the hypothesis's where it parks the body, else PyBullet's."""
        h = self.hypothesis
        if h is not None and body in h.poses:
            return h.poses[body]
        return pb.getBasePositionAndOrientation(body, physicsClientId=self.world.client)

    def sync(self) -> None:
        """Take every body's pose from PyBullet, or the hypothesis where it parks one (cheap: a
        few dozen reads); the compiled world then stands as the physics world does."""
        for b, e in self.bodies.items():
            pose = self.body_pose(b)
            if self._poses.get(b) == pose:
                continue
            self._poses[b] = pose
            self.version += 1
            at = _se3(*pose)
            for g, local in zip(e.standing, e.local):
                self.geom.geometryObjects[g].placement = at * local

    def fingers(self) -> np.ndarray:
        h = self.hypothesis
        if h is not None and h.fingers is not None:
            return h.fingers.copy()
        c, r = self.world.client, self.world.robot
        return np.array([pb.getJointState(r.body, j, physicsClientId=c)[0] for j in r.fingers])

    def full_q(self, q, fingers: np.ndarray) -> np.ndarray:
        full = np.zeros(self.model.nq)
        full[self.arm_idx] = q
        full[self.finger_idx] = np.clip(fingers, 0.0, self.model.upperPositionLimit[self.finger_idx])
        return full

    def pinch_pose(self, q) -> tuple[np.ndarray, np.ndarray]:
        """The pinch point's position and quaternion (x, y, z, w) at arm configuration q."""
        pin.forwardKinematics(self.model, self.data, np.concatenate((q, self._no_fingers)))
        m = pin.updateFramePlacement(self.model, self.data, self.pinch_frame)
        xyzq = pin.SE3ToXYZQUAT(m)
        return np.array(xyzq[:3]), np.array(xyzq[3:])

    def ik(self, pos, orn, sweep: np.ndarray, extra: np.ndarray | None = None) -> np.ndarray:
        """Every arm configuration (k, 7) putting the pinch point at (pos, orn), for q7 each
        value of `sweep` and then of `extra`, in the order one closed-form call over both lists
        them (`panda_ik.flange_ik`), read-only.

        The answers of the last `ik_cache_poses` questions are kept, and the sweep's part of
        each on its own: a grasp pose is solved again for every further IK solution tried, each
        preshape and each state the hook asks about, always with the same sweep but with other
        seeds' q7 (`extra`), whose few values cost half of what the 120 of the sweep do."""
        extra = np.zeros(0) if extra is None else np.asarray(extra, float)
        sweep = np.asarray(sweep, float)
        p, o = np.asarray(pos, float).tobytes(), np.asarray(orn, float).tobytes()
        key = (p, o, sweep.tobytes(), extra.tobytes())
        known = self._recall(key)
        if known is not None:
            return known
        flange = (self.base.inverse() * _se3(pos, orn) * self.pinch_in_flange.inverse()).homogeneous
        part = self._recall((p, o, sweep.tobytes()))
        if part is None:
            # one call over both (a call's cost is mostly numpy's per-call overhead); the sweep's
            # rows, in their order, are what a call over the sweep alone gives
            q7 = np.concatenate((sweep, extra))
            sols, which, branch = flange_ik_rows(np.broadcast_to(flange, (len(q7), 4, 4)), q7, self.lower, self.upper)
            mine = which < len(sweep)
            self._keep((p, o, sweep.tobytes()), (sols[mine], which[mine], branch[mine]))
        elif len(extra):
            more = flange_ik_rows(np.broadcast_to(flange, (len(extra), 4, 4)), extra, self.lower, self.upper)
            which = np.concatenate((part[1], more[1] + len(sweep)))
            branch = np.concatenate((part[2], more[2]))
            # branch by branch, then by the q7 value's place in sweep + extra: one call's order
            sols = np.concatenate((part[0], more[0]))[np.lexsort((which, branch))]
        else:
            sols = part[0].copy()
        sols.setflags(write=False)
        self._keep(key, sols)
        return sols

    def _recall(self, key: tuple):
        return _recall(self._ik_cache, key)

    def _keep(self, key: tuple, value) -> None:
        _keep(self._ik_cache, key, value, self.world.config.sim.motion.ik_cache_poses)

    def known_line(self, key: tuple, q_start, positions: np.ndarray, orn, max_step: float) -> KnownLine:
        """The kinematics of the straight line `key` names, as far as an earlier call worked it
        out, else from its closed-form prefix (`line_ik`). Why: what a line's waypoints are
        depends on its start, ends and tool orientation alone, never on what stands in the way,
        and the hook plans the same grasp (the IK solution nearest home, its approach, lift and
        way back) again in each state it asks about; only the collision checks differ. The
        last `line_cache_lines` lines are kept."""
        line = _recall(self._lines, key)
        if line is None:
            line = KnownLine(self.line_ik(q_start, positions, orn, max_step))
            _keep(self._lines, key, line, self.world.config.sim.motion.line_cache_lines)
        return line

    def line_ik(self, q_start, positions: np.ndarray, orn, max_step: float) -> list[np.ndarray]:
        """Configurations reaching `positions` in turn with the tool at `orn` and q7 held at its
        start value, each the solution nearest the one before (every waypoint in one
        closed-form call): as many leading waypoints as that reaches within `max_step` rad of
        the previous one. Where the held branch ends (it leaves a joint's range) q7 has to
        move, which the caller's iterative line does from there."""
        q_prev = np.asarray(q_start, float)
        sols, which = flange_ik_batch(
            self._flange_targets(positions, orn), np.full(len(positions), q_prev[6]), self.lower, self.upper
        )
        out: list[np.ndarray] = []
        # each waypoint's solutions in the order the batch lists them (a stable sort by
        # waypoint), split once: a mask over all of them per waypoint was most of the loop's cost
        order = np.argsort(which, kind="stable")
        bounds = np.searchsorted(which[order], np.arange(len(positions) + 1))
        sols = sols[order]
        for k in range(len(positions)):
            mine = sols[bounds[k] : bounds[k + 1]]
            if len(mine) == 0:
                break
            step = np.abs(mine - q_prev).max(axis=1)
            best = int(np.argmin(step))
            if step[best] > max_step:
                break
            q_prev = mine[best]
            out.append(q_prev)
        return out

    def _flange_targets(self, positions: np.ndarray, orn) -> np.ndarray:
        """Flange poses (k, 4, 4) in the arm's base frame putting the pinch point at each
        position with orientation `orn`."""
        targets = np.broadcast_to(np.eye(4), (len(positions), 4, 4)).copy()
        targets[:, :3, :3] = _se3((0.0, 0.0, 0.0), orn).rotation
        targets[:, :3, 3] = positions
        return self.base.inverse().homogeneous @ targets @ self.pinch_in_flange.inverse().homogeneous


@dataclass
class KnownLine:
    """One straight line's waypoints (its start left out) as far as they are known: the first
    `prefix` in closed form, the rest by the iterative steps that continue it; `ends`: the IK
    gave out at the next waypoint (the line cannot go further, whatever stands in the way)."""

    waypoints: list[np.ndarray]
    prefix: int = -1
    ends: bool = False

    def __post_init__(self) -> None:
        if self.prefix < 0:
            self.prefix = len(self.waypoints)


def _recall(cache: OrderedDict, key: tuple):
    known = cache.get(key)
    if known is not None:
        cache.move_to_end(key)
    return known


def _keep(cache: OrderedDict, key: tuple, value, size: int) -> None:
    cache[key] = value
    while len(cache) > size:
        cache.popitem(last=False)


_WORLDS: WeakKeyDictionary[SimWorld, PlanningWorld] = WeakKeyDictionary()


def planning_world(world: SimWorld) -> PlanningWorld:
    """The world's compiled copy, built on first use and kept for the world's life."""
    known = _WORLDS.get(world)
    if known is None:
        known = _WORLDS[world] = PlanningWorld(world)
    return known


def hand_placement(pw: PlanningWorld, offset_pos, offset_orn) -> pin.SE3:
    """Where a held object's frame sits in joint 7's frame: pinch frame, then the hold offset."""
    return pw.pinch_in_7 * _se3(offset_pos, offset_orn)


def q7_sweep(lower: float, upper: float, step: float) -> np.ndarray:
    n = max(2, int(math.ceil((upper - lower) / step)) + 1)
    return np.linspace(lower, upper, n)
