"""Frames of the simulated world as a bag would hold them: `shelfpick record` and `sim --record`.

The fixed camera stands where the arm could block it, so its shots are taken with the arm
swung aside (set, not driven: rendering does not step physics, and the arm is put back
at once). The wrist camera shoots from wherever the arm is; `record` first puts the arm in
the configured viewing pose, found by checked IK.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pybullet as pb
from scipy.spatial.transform import Rotation

from shelfpick.config import CAMERA_MOUNTS, TRIPODS, Config
from shelfpick.execution import camera as cam
from shelfpick.execution.collision import make_checker, preserved
from shelfpick.execution.feasibility import AWAY
from shelfpick.execution.ik import solve_ik
from shelfpick.execution.world import SimWorld
from shelfpick.frame import Frame, Recording
from shelfpick.scene import Scene
from shelfpick.scene_io import scene_to_dict

MOUNTS = CAMERA_MOUNTS
NS = 1_000_000_000


class RecordingError(RuntimeError):
    pass


def capture(
    world: SimWorld, mount: str, config: Config, rng: np.random.Generator, later_s: float = 0.0
) -> tuple[Frame, np.ndarray]:
    """One frame now (stamped with simulated time, plus `later_s` for the later views of a
    look-around) and the segmentation for evaluation."""
    stamp = int(round((world.sim_time + later_s) * NS))
    light = config.sim.appearance.lighting
    if mount in TRIPODS:
        tripod = getattr(config.camera, mount)
        with preserved(world):
            world.set_arm(tripod.arm_park)
            # in a bag every tripod is a "fixed" camera (its pose is static), under its own camera_name
            frame, seg = cam.render(world.client, cam.tripod_pose(tripod), config.camera, rng, stamp, "fixed", light)
    elif mount == "wrist":
        pose = cam.wrist_pose(world.client, world.robot.body, world.robot.camera, config.camera)
        frame, seg = cam.render(world.client, pose, config.camera, rng, stamp, mount, light)
    else:
        raise ValueError(f"camera must be one of {', '.join(MOUNTS)}, not {mount!r}")
    return dataclasses.replace(frame, camera_name=mount), seg


def wrist_view_q(world: SimWorld, config: Config, rng: np.random.Generator) -> np.ndarray:
    """A collision-free arm configuration holding the wrist camera at the configured view."""
    c = config.camera
    want = cam.look_at(c.wrist.view_eye, c.wrist.view_target)
    # pinch pose = camera pose * (camera ← link offset)^-1 * (link ← pinch)
    state = pb.getLinkState(
        world.robot.body, world.robot.camera, computeForwardKinematics=True, physicsClientId=world.client
    )
    link = cam.pose_matrix(state[4], state[5])
    pinch_state = pb.getLinkState(
        world.robot.body, world.robot.pinch, computeForwardKinematics=True, physicsClientId=world.client
    )
    link_from_pinch = np.linalg.inv(link) @ cam.pose_matrix(pinch_state[4], pinch_state[5])
    offset = cam.pose_matrix(c.wrist.position, pb.getQuaternionFromEuler(c.wrist.rpy))
    pinch = want @ np.linalg.inv(offset) @ link_from_pinch
    quat = Rotation.from_matrix(pinch[:3, :3]).as_quat()
    checker = make_checker(world, config.sim.motion.collision_margin)
    with preserved(world):
        seeds = [np.array(c.wrist.view_seed), np.array(config.sim.robot.home)]
        q = solve_ik(world, pinch[:3, 3], quat, config.sim.motion, rng, seeds=seeds, accept=checker.free)
    if q is None:
        raise RecordingError(
            "the arm cannot hold the wrist camera at camera.wrist.view_eye "
            "(no collision-free IK): move the view, or give a view_seed near it, in configs/camera.yaml"
        )
    return q


@dataclass
class SceneShot:
    """A recording of the scene at rest, one frame per camera view, with what evaluation needs
    beside it: which object each pixel of each view shows, and how much of each object the
    best view sees compared with seeing it alone; and the image each object wears (empty when
    the appearance is flat), the target's being what a photo of it would show."""

    recording: Recording
    segs: list[np.ndarray]
    bodies: dict[str, int]
    visible: dict[str, float] = field(default_factory=dict)
    textures: dict[str, np.ndarray] = field(default_factory=dict)


def _visible_fractions(world: SimWorld, mount: str, config: Config, seg: np.ndarray) -> dict[str, float]:
    out = {}
    for oid, body in world.bodies.items():
        with preserved(world):
            for other, b in world.bodies.items():
                if other != oid:
                    pb.resetBasePositionAndOrientation(b, AWAY, (0, 0, 0, 1), physicsClientId=world.client)
            _, alone = capture(world, mount, config, np.random.default_rng(0))
        full = int((alone == body).sum())
        out[oid] = float((seg == body).sum()) / full if full else 0.0
    return out


def _each_view(world: SimWorld, mounts: list[str], config: Config, rng: np.random.Generator):
    """(mount, frame, segmentation) of each view in turn, with the arm in that view's pose while
    the caller looks at it; the arm is put back afterwards. Wrist views are taken in the
    configured viewing pose (set, not driven, like the fixed camera's arm park)."""
    with preserved(world):
        for i, mount in enumerate(mounts):
            if mount == "wrist":
                world.set_arm(wrist_view_q(world, config, rng))
            frame, seg = capture(world, mount, config, rng, later_s=i * config.camera.look_period_s)
            yield mount, frame, seg


def look_around(world: SimWorld, mounts: Sequence[str], config: Config, rng: np.random.Generator) -> list[Frame]:
    """One frame from each mount, stamped apart by `camera.look_period_s`."""
    return [frame for _, frame, _ in _each_view(world, mounts, config, rng)]


def record_scene(scene: Scene, config: Config, mounts: list[str], seed: int, visibility: bool = False) -> SceneShot:
    """The scene at rest, one frame from each of `mounts` in turn (a look-around: the wrist
    view is taken with the arm in its viewing pose); with `visibility`, also each object's
    visible fraction in the view that sees most of it. `seed` also dresses the objects (the
    world's appearance seed) when the appearance is printed."""
    if not mounts:
        raise ValueError("record_scene needs at least one camera")
    rng = np.random.default_rng(seed)
    frames, segs, visible = [], [], {}
    with SimWorld(scene, config, appearance_seed=seed) as world:
        for mount, frame, seg in _each_view(world, mounts, config, rng):
            frames.append(frame)
            segs.append(seg)
            if visibility:
                for oid, f in _visible_fractions(world, mount, config, seg).items():
                    visible[oid] = max(visible.get(oid, 0.0), f)
        bodies = dict(world.bodies)
        textures = dict(world.textures)
    return SceneShot(Recording(frames, json.dumps(scene_to_dict(scene))), segs, bodies, visible, textures)
