"""The simulated shelf world, built from any `shelfpick.scene/1` scene.

The cell's shelf (config.cell, shelfpick.cell): a board the objects stand on (its top is z = 0,
the scene's frame), a back wall and side walls (the scene's, else the cell's), a top board low
enough that no overhead grasp fits (the paper's assumption iv), the cell's tub beside the shelf
for removed obstacles, the objects as rigid bodies, and the Panda with its 2F-85 at the scene's
robot base, at the cell's height and yaw. Each world owns its own PyBullet client, so several can
live in one process (tests, benchmarks) without sharing state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pybullet as pb

from shelfpick.cell import drop_off_centre
from shelfpick.config import Config
from shelfpick.execution.appearance import main_colour
from shelfpick.execution.dressing import Dresser
from shelfpick.execution.robot_model import (
    ARM_JOINTS,
    CAMERA_LINK,
    FINGER_JOINTS,
    FINGER_LINKS,
    PAD_LINKS,
    PINCH_LINK,
    robot_urdf_path,
)
from shelfpick.scene import Scene, SceneObject
from shelfpick.walls import wall_rects, walls_of


@dataclass
class Robot:
    body: int
    arm: list[int]  # joint indices of the 7 arm joints
    fingers: list[int]  # the two prismatic finger joints
    pinch: int  # link index of the tool centre point
    pads: list[int]
    finger_links: list[int]
    camera: int
    lower: np.ndarray
    upper: np.ndarray

    @cached_property
    def arm_links(self) -> frozenset[int]:
        """The arm's own links, the base (-1) up to the wrist: in PyBullet joint j moves link j."""
        return frozenset({-1, *self.arm})


def _handle(obj: SceneObject) -> tuple[list[float], list[float]]:
    """A cup handle's half extents and its centre in the cup's frame."""
    assert obj.radius is not None and obj.height is not None
    r, hl, hw, h = obj.radius, obj.handle_length, obj.handle_width, obj.height
    start, end = 0.5 * r, r + hl
    return [(end - start) / 2, hw / 2, h * 0.3], [(start + end) / 2, 0.0, h * 0.05]


class SimWorld:
    """One PyBullet world: shelf, tub, objects and robot."""

    def __init__(self, scene: Scene, config: Config, gui: bool = False, *, appearance_seed: int = 0, seen: bool = True):
        """`appearance_seed`: which prints (or which of the given images) the objects wear when
        sim.appearance is printed; a flat world ignores it. `seen=False`: nothing renders this
        world (no camera, GUI or recording: a plan's or a belief's world), so the robot is
        loaded without its visual meshes (`robot_model.combined_urdf_text`); its physics and
        collisions are the same."""
        self.scene = scene
        self.seen = seen or gui
        self.config = config
        self.sim = config.sim
        self.client = pb.connect(pb.GUI if gui else pb.DIRECT)
        c = self.client
        # the image each object wears (object id → H×W×3 uint8); empty in a flat world
        self.textures: dict[str, np.ndarray] = {}
        self._dresser: Dresser | None = None
        try:
            pb.setGravity(0, 0, self.sim.physics.gravity, physicsClientId=c)
            pb.setTimeStep(self.sim.physics.time_step, physicsClientId=c)
            self.static: dict[str, int] = {}
            self._build_shelf()
            self._build_tub()
            if self.sim.appearance.printed:
                self._dresser = Dresser(scene, config, appearance_seed, c)
                self.textures = self._dresser.textures
            self.bodies: dict[str, int] = {o.id: self._add_object(o) for o in scene.objects}
            self.robot = self._load_robot()
        except BaseException:
            self.close()
            raise
        self.steps = 0
        self.frame_hook = None
        # σ multiple the arm keeps from perceived objects (collision.py); a planner may lower it
        self.sigma_margin_k = self.sim.motion.sigma_margin_k
        self.settle(self.sim.physics.settle_steps)
        self.start_poses = {oid: self.pose(oid) for oid in self.bodies}

    # -- building --------------------------------------------------------------------------
    def _box(self, name: str, half, pos, rgba=(0.75, 0.65, 0.5, 1.0)) -> int:
        c = self.client
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=c)
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=rgba, physicsClientId=c)
        body = pb.createMultiBody(0, col, vis, pos, physicsClientId=c)
        pb.changeDynamics(body, -1, lateralFriction=self.sim.objects.lateral_friction, physicsClientId=c)
        self.static[name] = body
        return body

    def _build_shelf(self) -> None:
        """The cell's shelf (config.cell) round the scene: its walls (`scene_walls`), or only the
        boards on an open table. The board and the top board reach under and over the walls."""
        ws, cell = self.scene.workspace, self.config.cell
        tb, h = cell.shelf.board_thickness, cell.shelf.clear_height
        walls = self.walls = walls_of(ws, self.config)
        if walls is None:
            (x0, x1), (y0, y1), t = ws.x, ws.y, 0.0
        else:
            x0, x1, y0, y1, t = walls.left, walls.right, ws.y[0], walls.back, walls.thickness
        cx, cy, hx, hy = (x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2, (y1 - y0) / 2
        self._box("board", [hx + t, hy + t / 2, tb / 2], [cx, cy + t / 2, -tb / 2])
        self._box("top", [hx + t, hy + t / 2, tb / 2], [cx, cy + t / 2, h + tb / 2])
        if walls is not None:
            for name, piece in wall_rects(walls, y0).items():
                self._box(name, [piece.hx, piece.hy, h / 2 + tb], [piece.cx, piece.cy, h / 2])
        self.shelf_front_y = y0
        self.shelf_box = (x0, x1, y0, y1, h)
        # the side walls' inner faces an approach line may run into (none on an open table)
        self.wall_x = (-math.inf, math.inf) if walls is None else (x0, x1)

    def _build_tub(self) -> None:
        drop = self.config.cell.drop_off
        ix, iy, wall_h = drop.size
        w = drop.wall
        cx, cy = drop_off_centre(self.scene.workspace, self.config.cell)
        z0 = drop.z
        rgba = (0.3, 0.3, 0.3, 1.0)
        self._box("tub_floor", [ix / 2 + w, iy / 2 + w, w / 2], [cx, cy, z0 + w / 2], rgba)
        self._box("tub_n", [ix / 2 + w, w / 2, wall_h / 2], [cx, cy + iy / 2 + w / 2, z0 + w + wall_h / 2], rgba)
        self._box("tub_s", [ix / 2 + w, w / 2, wall_h / 2], [cx, cy - iy / 2 - w / 2, z0 + w + wall_h / 2], rgba)
        self._box("tub_e", [w / 2, iy / 2, wall_h / 2], [cx + ix / 2 + w / 2, cy, z0 + w + wall_h / 2], rgba)
        self._box("tub_w", [w / 2, iy / 2, wall_h / 2], [cx - ix / 2 - w / 2, cy, z0 + w + wall_h / 2], rgba)
        self.tub_centre = np.array([cx, cy])
        self.tub_inner = (cx - ix / 2, cx + ix / 2, cy - iy / 2, cy + iy / 2)
        self.tub_rim_z = z0 + w + wall_h
        self.tub_floor_z = z0 + w

    def _add_object(self, obj: SceneObject) -> int:
        c = self.client
        if obj.shape == "box":
            assert obj.size is not None  # the scene loader guarantees a box its size
            a, b, h = obj.size
            col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[a / 2, b / 2, h / 2], physicsClientId=c)
        elif obj.shape == "cylinder":
            assert obj.radius is not None and obj.height is not None
            col = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=obj.radius, height=obj.height, physicsClientId=c)
        else:
            assert obj.radius is not None and obj.height is not None
            handle_half, handle_pos = _handle(obj)
            col = pb.createCollisionShapeArray(
                [pb.GEOM_CYLINDER, pb.GEOM_BOX],
                radii=[obj.radius, 0],
                lengths=[obj.height, 0],
                halfExtents=[[0, 0, 0], handle_half],
                collisionFramePositions=[[0, 0, 0], handle_pos],
                physicsClientId=c,
            )
        if self._dresser is not None:
            vis = self._dresser.visual(obj, *(_handle(obj) if obj.shape == "cup" else (None, None)))
        else:
            vis = self._flat_visual(obj)
        mass = obj.mass if obj.mass is not None else self.sim.objects.mass[obj.shape]
        orn = pb.getQuaternionFromEuler([0, 0, obj.yaw])
        body = pb.createMultiBody(mass, col, vis, [obj.x, obj.y, obj.top / 2], orn, physicsClientId=c)
        if self._dresser is not None:
            self._dresser.wear(obj, body)
        phys = self.sim.objects
        pb.changeDynamics(
            body,
            -1,
            lateralFriction=phys.lateral_friction,
            spinningFriction=phys.spinning_friction,
            rollingFriction=phys.rolling_friction,
            physicsClientId=c,
        )
        if phys.sleep_threshold is not None:
            pb.changeDynamics(
                body,
                -1,
                activationState=pb.ACTIVATION_STATE_ENABLE_SLEEPING,
                sleepThreshold=phys.sleep_threshold,
                physicsClientId=c,
            )
        return body

    def _flat_visual(self, obj: SceneObject) -> int:
        """The object in one colour, as primitive shapes."""
        c = self.client
        rgba = [*main_colour(obj, self.scene, self.sim.objects), 1.0]
        if obj.shape == "box":
            assert obj.size is not None
            a, b, h = obj.size
            return pb.createVisualShape(
                pb.GEOM_BOX, halfExtents=[a / 2, b / 2, h / 2], rgbaColor=rgba, physicsClientId=c
            )
        assert obj.radius is not None and obj.height is not None
        if obj.shape == "cylinder":
            return pb.createVisualShape(
                pb.GEOM_CYLINDER, radius=obj.radius, length=obj.height, rgbaColor=rgba, physicsClientId=c
            )
        handle_half, handle_pos = _handle(obj)
        return pb.createVisualShapeArray(
            [pb.GEOM_CYLINDER, pb.GEOM_BOX],
            radii=[obj.radius, 0],
            lengths=[obj.height, 0],
            halfExtents=[[0, 0, 0], handle_half],
            visualFramePositions=[[0, 0, 0], handle_pos],
            rgbaColors=[rgba, rgba],
            physicsClientId=c,
        )

    def _load_robot(self) -> Robot:
        c = self.client
        bx, by = self.scene.robot_base
        mount = self.config.cell.robot
        # the Panda faces its base frame's +x: turned by the cell's yaw (90°: facing the shelf along +y)
        body = pb.loadURDF(
            str(robot_urdf_path(visual=self.seen)),
            [bx, by, mount.height],
            pb.getQuaternionFromEuler([0, 0, math.radians(mount.yaw_deg)]),
            useFixedBase=True,
            flags=pb.URDF_USE_SELF_COLLISION | pb.URDF_USE_SELF_COLLISION_EXCLUDE_ALL_PARENTS,
            physicsClientId=c,
        )
        names = {
            pb.getJointInfo(body, j, physicsClientId=c)[1].decode(): j
            for j in range(pb.getNumJoints(body, physicsClientId=c))
        }
        links = {
            pb.getJointInfo(body, j, physicsClientId=c)[12].decode(): j
            for j in range(pb.getNumJoints(body, physicsClientId=c))
        }
        arm = [names[n] for n in ARM_JOINTS]
        info = [pb.getJointInfo(body, j, physicsClientId=c) for j in arm]
        robot = Robot(
            body,
            arm,
            [names[n] for n in FINGER_JOINTS],
            links[PINCH_LINK],
            [links[n] for n in PAD_LINKS],
            [links[n] for n in FINGER_LINKS],
            links[CAMERA_LINK],
            np.array([i[8] for i in info]),
            np.array([i[9] for i in info]),
        )
        for pad in robot.pads:
            pb.changeDynamics(body, pad, lateralFriction=self.sim.gripper.pad_friction, physicsClientId=c)
        self.robot = robot
        self.set_arm(self.sim.robot.home)
        self.set_fingers(0.0)
        return robot

    def link_name(self, link: int) -> str:
        """The robot's link with this PyBullet index, by its URDF name (-1: its base)."""
        if link < 0:
            return "the robot's base"
        return pb.getJointInfo(self.robot.body, link, physicsClientId=self.client)[12].decode()

    def name_of(self, body: int) -> str:
        """A readable name for a body id: an object id, a shelf part, or 'the robot'."""
        if body == self.robot.body:
            return "the robot itself"
        for names in (self.bodies, self.static):
            for name, b in names.items():
                if b == body:
                    return name
        return f"body {body}"

    # -- state -----------------------------------------------------------------------------
    def set_arm(self, q) -> None:
        # one call for all seven joints: collision checks set the arm tens of thousands of times
        # per episode, and joint-by-joint resets were a fifth of an episode's time
        pb.resetJointStatesMultiDof(
            self.robot.body,
            self.robot.arm,
            [[float(v)] for v in q],
            targetVelocities=[[0.0]] * len(self.robot.arm),
            physicsClientId=self.client,
        )

    def set_fingers(self, travel: float) -> None:
        for j in self.robot.fingers:
            pb.resetJointState(self.robot.body, j, travel, physicsClientId=self.client)

    def arm_q(self) -> np.ndarray:
        return np.array([pb.getJointState(self.robot.body, j, physicsClientId=self.client)[0] for j in self.robot.arm])

    def finger_travel(self) -> float:
        return float(
            np.mean([pb.getJointState(self.robot.body, j, physicsClientId=self.client)[0] for j in self.robot.fingers])
        )

    def pinch_pose(self) -> tuple[np.ndarray, np.ndarray]:
        s = pb.getLinkState(
            self.robot.body, self.robot.pinch, computeForwardKinematics=True, physicsClientId=self.client
        )
        return np.array(s[4]), np.array(s[5])

    def pose(self, oid: str) -> tuple[np.ndarray, np.ndarray]:
        pos, orn = pb.getBasePositionAndOrientation(self.bodies[oid], physicsClientId=self.client)
        return np.array(pos), np.array(orn)

    def tilt_deg(self, oid: str) -> float:
        _, orn = self.pose(oid)
        z = np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)[:, 2]
        return math.degrees(math.acos(float(np.clip(z[2], -1.0, 1.0))))

    def on_shelf(self, oid: str) -> bool:
        x0, x1, y0, y1, h = self.shelf_box
        p, _ = self.pose(oid)
        return x0 <= p[0] <= x1 and y0 <= p[1] <= y1 and -0.01 <= p[2] <= h

    def in_tub(self, oid: str) -> bool:
        x0, x1, y0, y1 = self.tub_inner
        p, _ = self.pose(oid)
        # centre over the tub's floor, and no higher than an object standing on that floor
        return x0 <= p[0] <= x1 and y0 <= p[1] <= y1 and p[2] - self.scene.get(oid).top / 2 < self.tub_rim_z

    def current_scene(self, present: list[str]) -> Scene:
        """The scene as the simulation has it now (positions and yaw read back), for re-planning."""
        objects = []
        for o in self.scene.objects:
            if o.id not in present:
                continue
            p, orn = self.pose(o.id)
            yaw = pb.getEulerFromQuaternion(orn)[2]
            objects.append(o.moved(x=float(p[0]), y=float(p[1]), yaw=float(yaw)))
        return Scene(self.scene.workspace, self.scene.robot_base, self.scene.target, tuple(objects))

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            pb.stepSimulation(physicsClientId=self.client)
            self.steps += 1
            if self.frame_hook is not None:
                self.frame_hook(self)

    def settle(self, n: int) -> None:
        self.step(n)

    @property
    def robot_finger_limit(self) -> float:
        return float(pb.getJointInfo(self.robot.body, self.robot.fingers[0], physicsClientId=self.client)[9])

    @property
    def sim_time(self) -> float:
        return self.steps * self.sim.physics.time_step

    def close(self) -> None:
        if pb.isConnected(self.client):
            pb.disconnect(self.client)
        if self._dresser is not None:
            self._dresser.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
