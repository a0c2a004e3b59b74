"""A simulated Intel RealSense D435i: colour and depth aligned to it, as realsense-ros publishes.

PyBullet renders an ideal pinhole image; what makes it a D435i is added here: the intrinsics of
a real unit, depth in millimetres (16UC1) whose noise grows with the square of the range, and
no reading where a stereo camera gets none (nearer than its minimum range, on surfaces seen at
a grazing angle, beside depth jumps where one of the two imagers is occluded).
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb

from shelfpick.config import CameraConfig, LightingConfig
from shelfpick.execution.lighting import light_args
from shelfpick.frame import Frame, Intrinsics

GL_FROM_OPTICAL = np.diag([1.0, -1.0, -1.0, 1.0])  # OpenGL looks down -z with y up; optical: z ahead, y down


def intrinsics_of(cam: CameraConfig) -> Intrinsics:
    i = cam.intrinsics
    return Intrinsics(i.width, i.height, i.fx, i.fy, i.cx, i.cy)


def projection_matrix(k: Intrinsics, near: float, far: float) -> np.ndarray:
    """The OpenGL projection that maps optical-frame points to the pixels the pinhole model gives."""
    w, h = k.width, k.height
    return np.array(
        [
            [2 * k.fx / w, 0.0, 1 - 2 * k.cx / w, 0.0],
            [0.0, 2 * k.fy / h, 2 * k.cy / h - 1, 0.0],
            [0.0, 0.0, -(far + near) / (far - near), -2 * far * near / (far - near)],
            [0.0, 0.0, -1.0, 0.0],
        ]
    )


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """world_from_camera for an optical frame at `eye` looking at `target`, image rows downwards."""
    eye, target, up = (np.asarray(v, dtype=float) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("camera looks straight along the up direction: its roll is undefined")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    t = np.eye(4)
    t[:3, 0], t[:3, 1], t[:3, 2], t[:3, 3] = x, y, z, eye
    return t


def pose_matrix(pos, quat) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)
    t[:3, 3] = pos
    return t


def range_sigma(z: np.ndarray, cam: CameraConfig) -> np.ndarray:
    return cam.noise_per_m2 * z * z


def optical_points(depth_m: np.ndarray, k: Intrinsics) -> np.ndarray:
    """H×W×3 points in the optical frame for a depth image in metres (0 stays at the origin)."""
    v, u = np.mgrid[0 : k.height, 0 : k.width].astype(np.float32)
    x = (u - k.cx) / k.fx * depth_m
    y = (v - k.cy) / k.fy * depth_m
    return np.dstack([x, y, depth_m])


def _grazing(points: np.ndarray, limit_deg: float) -> np.ndarray:
    """Pixels whose surface, estimated from neighbouring pixels, is seen more obliquely than the limit."""
    dx = np.zeros_like(points)
    dy = np.zeros_like(points)
    dx[:, 1:-1] = points[:, 2:] - points[:, :-2]
    dy[1:-1] = points[2:] - points[:-2]
    n = np.cross(dx, dy)
    norm = np.linalg.norm(n, axis=2)
    ray = points / np.maximum(np.linalg.norm(points, axis=2, keepdims=True), 1e-9)
    cos = np.abs(np.einsum("ijk,ijk->ij", n, ray)) / np.maximum(norm, 1e-12)
    bad = cos < math.cos(math.radians(limit_deg))
    bad[norm == 0] = False
    return bad


def _beside_jumps(depth: np.ndarray, jump: float) -> np.ndarray:
    """The far side of every depth discontinuity: there one imager of the stereo pair is occluded."""
    bad = np.zeros(depth.shape, dtype=bool)
    for axis in (0, 1):
        d = np.diff(depth, axis=axis)
        lo = [slice(None)] * 2
        hi = [slice(None)] * 2
        lo[axis], hi[axis] = slice(None, -1), slice(1, None)
        bad[tuple(lo)] |= d < -jump  # this pixel is farther than the next
        bad[tuple(hi)] |= d > jump  # the next pixel is farther than this
    return bad


def degrade(depth_true: np.ndarray, k: Intrinsics, cam: CameraConfig, rng: np.random.Generator) -> np.ndarray:
    """Ideal metric depth → what a D435i reports, in millimetres (0 = no data)."""
    z = depth_true.astype(np.float64)
    invalid = (z < cam.min_range) | (z > cam.max_range)
    invalid |= _grazing(optical_points(depth_true.astype(np.float32), k), cam.grazing_deg)
    invalid |= _beside_jumps(z, cam.edge_jump)
    noisy = z + rng.normal(0.0, 1.0, z.shape) * range_sigma(z, cam)
    mm = np.clip(np.rint(noisy * 1000.0), 0, np.iinfo(np.uint16).max).astype(np.uint16)
    mm[invalid] = 0
    return mm


def render(
    client: int,
    world_from_camera: np.ndarray,
    cam: CameraConfig,
    rng: np.random.Generator,
    stamp_ns: int,
    mount: str,
    lighting: LightingConfig | None = None,
) -> tuple[Frame, np.ndarray]:
    """One frame from the given pose, and PyBullet's segmentation (body id per pixel, -1 for none)
    for evaluation: perception never sees it. `lighting` with `random` on draws this frame's light
    from `rng` (before the depth noise); otherwise PyBullet's fixed light."""
    k = intrinsics_of(cam)
    light = light_args(lighting, rng)
    near, far = cam.clip
    view = np.linalg.inv(world_from_camera @ GL_FROM_OPTICAL)
    proj = projection_matrix(k, near, far)
    _, _, rgba, zbuf, seg = pb.getCameraImage(
        k.width,
        k.height,
        viewMatrix=view.T.flatten().tolist(),
        projectionMatrix=proj.T.flatten().tolist(),
        renderer=pb.ER_TINY_RENDERER,
        flags=pb.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
        physicsClientId=client,
        **light,
    )
    rgba = np.asarray(rgba, dtype=np.uint8).reshape(k.height, k.width, 4)
    zbuf = np.asarray(zbuf, dtype=np.float64).reshape(k.height, k.width)
    seg = np.asarray(seg, dtype=np.int64).reshape(k.height, k.width)
    # pybullet packs (link + 1) << 24 | body into the mask; keep the body
    body = np.where(seg >= 0, seg & ((1 << 24) - 1), -1)
    depth = far * near / (far - (far - near) * zbuf)
    depth[zbuf >= 1.0] = 0.0
    frame = Frame(
        np.ascontiguousarray(rgba[:, :, :3]), degrade(depth, k, cam, rng), k, world_from_camera.copy(), stamp_ns, mount
    )
    return frame, body


def wrist_pose(client: int, robot_body: int, camera_link: int, cam: CameraConfig) -> np.ndarray:
    """The optical frame of the wrist camera: the mount link's frame (z along the tool axis,
    y towards the pads' side, so image rows run downwards when the camera is on top) with the
    configured offset."""
    state = pb.getLinkState(robot_body, camera_link, computeForwardKinematics=True, physicsClientId=client)
    link = pose_matrix(state[4], state[5])
    offset = pose_matrix(cam.wrist.position, pb.getQuaternionFromEuler(cam.wrist.rpy))
    return link @ offset


def tripod_pose(mount) -> np.ndarray:
    """World from camera of a tripod mount (FixedMount)."""
    return look_at(mount.eye, mount.target)
