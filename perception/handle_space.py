"""A cup's handle that no fit found, looked for again in every view's depth image, after the
views are fused: where it is, and where it cannot be.

The fits look for a handle among their own instance's points; a handle whose pixels the
network's votes gave to another instance, or to none, or that a fit placed wrongly, is still in
the depth images. Points in a handle's place beside the wall (`handle_seen_anywhere`), enough
of them and on no other object found, are the handle: the cup's yaw is their direction, not
the network's guess. Only cups are looked at so: beside a can in clutter the points in a
handle's place are too often the edge of a neighbour whose fit fell short of it (docs/results.md).

Where it cannot be (`open_directions`: the directions around the body the depth images leave
open): a cup whose handle no fit found is a cup because the network said so (`cup_confidence`); the
simulator's cups are solid (a cylinder and a handle box), so from the front a cup whose handle
points back looks exactly like a can. What the views do tell is where the handle is not: a
camera that reads a surface farther away than a point beside the object has seen through that
point, so no handle stands there. A handle is looked for along each direction around the body
(every `step_deg`), as the smallest handle the module is told of (`HiddenHandleConfig`); a
direction is ruled out when some view saw through at least `min_free_points` of its points.
When every direction is ruled out, the handle would have been seen wherever it pointed, and the
object is a can. When some are left open, the network's word stands: a cup whose handle was
behind its body from both tripods and a can of the same size give the same images.

Only points a view saw through count against a direction. A point hidden behind the body or a
neighbour (the depth nearer than the point) or without a reading says nothing; a handle seen
but not fitted (the depth at the handle's own surface, nearer than its middle) leaves its
direction open, so a real handle's direction is never ruled out by its own pixels.
"""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np

from shelfpick.config import HiddenHandleConfig
from shelfpick.frame import Frame
from shelfpick.geometry import footprint, points_distance
from shelfpick.perception.perceive import ViewDetections
from shelfpick.perception.shape_fit import UNKNOWN_YAW_SIGMA
from shelfpick.scene import SceneObject

__all__ = ["handle_points", "handle_seen_anywhere", "open_directions", "rule_out_hidden_handles"]


def handle_points(x: float, y: float, radius: float, height: float, hc: HiddenHandleConfig) -> np.ndarray:
    """(directions, samples, 3) points, board frame (z up from the board), along the middle
    line of the smallest handle looked for in each direction: radially from `inner` to `reach`
    past the wall, from `z_low` to `z_high` of the body's height."""
    angles = np.deg2rad(np.arange(0.0, 360.0, hc.step_deg))
    radial = radius + np.linspace(hc.inner, hc.reach, hc.radial_samples)
    zs = height * np.linspace(hc.z_low, hc.z_high, hc.height_samples)
    rr, zz = np.meshgrid(radial, zs, indexing="ij")
    rr, zz = rr.ravel(), zz.ravel()
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    return np.stack([x + c * rr, y + s * rr, np.broadcast_to(zz, (len(angles), len(zz)))], axis=-1)


def _to_image(frame: Frame, board_z: float, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixel coordinates (u, v, not rounded) and camera depth z of board-frame points (N x 3);
    u and v are only meaningful where z > 0 (in front of the camera)."""
    cam_from_world = np.linalg.inv(frame.world_from_camera)
    cam = (points + np.array([0.0, 0.0, board_z])) @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]
    k = frame.intrinsics
    z = cam[:, 2]
    safe_z = np.where(z > 0.0, z, 1.0)
    return k.fx * cam[:, 0] / safe_z + k.cx, k.fy * cam[:, 1] / safe_z + k.cy, z


def seen_through(frame: Frame, board_z: float, points: np.ndarray, margin: float) -> np.ndarray:
    """Per point (board frame, any leading shape), whether the frame read a surface more than
    `margin` farther along the point's pixel than the point: the camera saw past it. A point
    outside the image, behind the camera or on a pixel without depth was not seen through."""
    flat = points.reshape(-1, 3)
    uf, vf, z = _to_image(frame, board_z, flat)
    k = frame.intrinsics
    ahead = z > 0.0
    u, v = np.round(uf).astype(np.int64), np.round(vf).astype(np.int64)
    inside = ahead & (u >= 0) & (u < k.width) & (v >= 0) & (v < k.height)
    read = np.zeros(len(flat))
    read[inside] = frame.depth_m[v[inside], u[inside]]
    free = inside & (read > 0.0) & (read > z + margin)
    return free.reshape(points.shape[:-1])


def open_directions(
    x: float, y: float, radius: float, height: float, views: list[tuple[Frame, float]], hc: HiddenHandleConfig
) -> np.ndarray:
    """Per direction (every `step_deg` from the world x axis), whether a handle there could have
    escaped every view in `views` ((frame, its board height) pairs): no view saw through
    `min_free_points` of its points."""
    pts = handle_points(x, y, radius, height, hc)
    ruled_out = np.zeros(len(pts), bool)
    for frame, board_z in views:
        ruled_out |= seen_through(frame, board_z, pts, hc.margin).sum(axis=1) >= hc.min_free_points
    return ~ruled_out


def _window_points(frame: Frame, board_z: float, lo: np.ndarray, hi: np.ndarray, median_px: int) -> np.ndarray:
    """The frame's points (board frame, N x 3) on the pixels the box [lo, hi] (board frame)
    projects into, without the pixels that have no reading; the depth median-filtered over
    `median_px` pixels first, as the cloud's is (stereo noise is independent from pixel to
    pixel: unfiltered, a can's wall scatters hundreds of points a handle's distance out)."""
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    u, v, depth_along = _to_image(frame, board_z, corners)
    k = frame.intrinsics
    if (depth_along <= 0.0).any():
        return np.empty((0, 3))
    u0, u1 = max(0, int(math.floor(u.min()))), min(k.width, int(math.ceil(u.max())) + 1)
    v0, v1 = max(0, int(math.floor(v.min()))), min(k.height, int(math.ceil(v.max())) + 1)
    if u0 >= u1 or v0 >= v1:
        return np.empty((0, 3))
    pad = median_px // 2
    r0, c0 = max(0, v0 - pad), max(0, u0 - pad)
    raw = np.ascontiguousarray(frame.depth_mm[r0 : min(k.height, v1 + pad), c0 : min(k.width, u1 + pad)])
    smooth = cv2.medianBlur(raw, median_px) if median_px > 1 else raw
    smooth = np.where(raw > 0, smooth, 0)
    z = smooth[v0 - r0 : v1 - r0, u0 - c0 : u1 - c0].astype(np.float64) / 1000.0
    vv, uu = np.mgrid[v0:v1, u0:u1]
    ok = z > 0.0
    z, uu, vv = z[ok], uu[ok], vv[ok]
    pc = np.stack([(uu - k.cx) / k.fx * z, (vv - k.cy) / k.fy * z, z], axis=1)
    world = pc @ frame.world_from_camera[:3, :3].T + frame.world_from_camera[:3, 3]
    world[:, 2] -= board_z
    return world


def handle_seen_anywhere(
    obj: SceneObject, others: list[SceneObject], views: list[tuple[Frame, float]], hc: HiddenHandleConfig
) -> tuple[int, float]:
    """(the most points one view read in a handle's place beside the round object `obj`, their
    direction): points from `evidence_inner` to `evidence_reach` past the wall, between `z_low`
    and `z_high` of its height, within `evidence_halfangle` of one direction, and on none of
    `others` (within `evidence_clear` of their footprints).

    The fits look for a handle among their instance's points only; a handle the network's votes
    gave to another instance, or to none, is still in the depth image."""
    assert obj.radius is not None and obj.height is not None
    r, h = obj.radius, obj.height
    outer = r + hc.evidence_reach
    lo = np.array([obj.x - outer, obj.y - outer, hc.z_low * h])
    hi = np.array([obj.x + outer, obj.y + outer, hc.z_high * h])
    pieces = [p for o in others for p in footprint(o)]
    best, best_dir = 0, 0.0
    halfangle = math.radians(hc.evidence_halfangle_deg)
    centres = np.deg2rad(np.arange(0.0, 360.0, hc.step_deg))
    for frame, board_z in views:
        p = _window_points(frame, board_z, lo, hi, hc.median_px)
        if not len(p):
            continue
        d = np.hypot(p[:, 0] - obj.x, p[:, 1] - obj.y)
        keep = (d >= r + hc.evidence_inner) & (d <= outer) & (p[:, 2] >= lo[2]) & (p[:, 2] <= hi[2])
        p = p[keep]
        if pieces and len(p):
            p = p[points_distance(p[:, :2], pieces) > hc.evidence_clear]
        if len(p) < max(best, 1):
            continue
        phi = np.arctan2(p[:, 1] - obj.y, p[:, 0] - obj.x)
        gap = np.abs(np.remainder(phi[None, :] - centres[:, None] + math.pi, 2.0 * math.pi) - math.pi)
        counts = (gap <= halfangle).sum(axis=1)
        k = int(np.argmax(counts))
        if counts[k] > best:
            near = gap[k] <= halfangle
            best = int(counts[k])
            seen_dir = math.atan2(float(np.sin(phi[near]).mean()), float(np.cos(phi[near]).mean()))
            # the points are the handle's face towards this camera; its middle line is half a
            # handle's width behind them, away from the camera's side of it
            cam = frame.world_from_camera[:3, 3]
            side = -(cam[0] - obj.x) * math.sin(seen_dir) + (cam[1] - obj.y) * math.cos(seen_dir)
            reach = float(np.hypot(p[near, 0] - obj.x, p[near, 1] - obj.y).mean())
            best_dir = seen_dir - math.copysign(math.atan2(hc.evidence_half_width, reach), side)
    return best, best_dir


def rule_out_hidden_handles(
    seen: ViewDetections, views: list[tuple[Frame, float]], hc: HiddenHandleConfig
) -> ViewDetections:
    """`seen` with what the depth images say of the handles no fit found. A cup whose handle no
    fit found with `evidence_min_points` in a handle's place beside it (`handle_seen_anywhere`)
    has its handle there: its yaw is their direction, not the network's guess. Otherwise, when
    every direction is ruled out (`open_directions`), it is the cylinder its views show. The
    others are unchanged, cylinders too: beside a can the points in a handle's place are a
    neighbour's or the back wall's as often as not (see the config). Off when `hc.enabled` is
    false."""
    if not hc.enabled:
        return seen
    detections, objects = list(seen.detections), list(seen.objects)
    for i, (det, obj) in enumerate(zip(detections, objects)):
        if obj.shape != "cup" or det.fit.handle_seen or obj.radius is None or obj.height is None:
            continue
        sigma = obj.pose_sigma
        count, direction = handle_seen_anywhere(obj, objects[:i] + objects[i + 1 :], views, hc)
        if count >= hc.evidence_min_points:
            fit = dataclasses.replace(det.fit, yaw=direction, sigma_yaw=hc.evidence_sigma_yaw, handle_seen=True)
            detections[i] = dataclasses.replace(det, fit=fit)
            objects[i] = obj.moved(
                yaw=direction,
                pose_sigma=None if sigma is None else dataclasses.replace(sigma, yaw=hc.evidence_sigma_yaw),
            )
            continue
        if open_directions(obj.x, obj.y, obj.radius, obj.height, views, hc).any():
            continue
        fit = dataclasses.replace(det.fit, shape="cylinder", sigma_yaw=UNKNOWN_YAW_SIGMA, handle_seen=True)
        detections[i] = dataclasses.replace(det, fit=fit)
        objects[i] = obj.moved(
            shape="cylinder",
            yaw=0.0,
            pose_sigma=None if sigma is None else dataclasses.replace(sigma, yaw=UNKNOWN_YAW_SIGMA),
        )
    return ViewDetections(detections, objects, seen.rejected)
