"""Depth pixels to world points, kept in image layout so that segmentation can use neighbours.

The shelf's geometry is known from calibration (the workspace and shelf sizes in configs);
perception crops to the volume objects can stand in and drops the board, whose height it
re-estimates with a RANSAC plane (seeded, deterministic) so that a slightly tilted or offset board does not
leave a skin of points on every object's foot.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from shelfpick.frame import Frame


@dataclass(frozen=True)
class Cloud:
    """World points per pixel (H×W×3, NaN where there is no depth) and which pixels may belong
    to an object (inside the shelf volume, off its surfaces). `points` come from the filtered
    depth, for finding boundaries; `raw` from the depth as read, for fitting: the filter
    rounds off an object's edges and would shrink every fit by a pixel or two."""

    points: np.ndarray
    raw: np.ndarray
    valid: np.ndarray
    objects: np.ndarray
    board_z: float


def _to_world(frame: Frame, rows: np.ndarray, cols: np.ndarray, z: np.ndarray) -> np.ndarray:
    k = frame.intrinsics
    cam = np.stack([(cols - k.cx) / k.fx * z, (rows - k.cy) / k.fy * z, z], axis=-1)
    r, t = frame.world_from_camera[:3, :3].astype(np.float32), frame.world_from_camera[:3, 3].astype(np.float32)
    return cam @ r.T + t


def world_points(frame: Frame, median_px: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel world points from a median-filtered depth: stereo noise is independent from
    pixel to pixel, so without it neighbouring pixels on one face look like a depth jump."""
    k = frame.intrinsics
    raw = frame.depth_mm
    depth = cv2.medianBlur(raw, median_px) if median_px > 1 else raw
    depth = np.where(raw > 0, depth, 0)
    z = depth.astype(np.float32) / 1000.0
    v, u = np.mgrid[0 : k.height, 0 : k.width].astype(np.float32)
    pts = _to_world(frame, v, u, z)
    valid = z > 0
    pts[~valid] = np.nan
    return pts, valid


def instance_points(frame: Frame, pixels: np.ndarray, window_px: int) -> np.ndarray:
    """World points of one instance's pixels, each from the mean depth of the instance's own
    pixels in a window of window_px pixels of its image column, centred on it (1: as read).

    Why: at the back of the shelf the stereo noise (σ = 0.01 z², 7 mm at 0.85 m) is a quarter
    of a cup's radius; circle fits through such points come out millimetres off, and a cup's
    handle is lost in the wall's noise. Independent noise averages down with the window.
    Averaging inside the mask never mixes in a neighbour or the background, and averaging
    along the column only, not across it, keeps the curvature of a round wall: an upright wall
    is straight along the vertical, which a column of an unrolled camera nearly follows. On
    60 bench frames a 3 × 3 window grew diameters by 1.5 mm (median), 7 × 1 by 0.8 mm, against
    0.6 mm for the depth as read; both cut cups' handle-direction error from 5° to 1.5°.
    """
    rows, cols = pixels[:, 0], pixels[:, 1]
    # the instance's bounding box is all the window can see of it: outside, the mask is empty
    r0, c0 = int(rows.min()), int(cols.min())
    depth = frame.depth_mm[r0 : int(rows.max()) + 1, c0 : int(cols.max()) + 1].astype(np.float32) / 1000.0
    lr, lc = rows - r0, cols - c0
    z = depth[lr, lc]
    if window_px > 1:
        mask = np.zeros(depth.shape, np.float32)
        mask[lr, lc] = 1.0
        mask *= depth > 0
        # (width, height): a column of window_px pixels
        total = cv2.blur(depth * mask, (1, window_px), borderType=cv2.BORDER_CONSTANT)
        count = cv2.blur(mask, (1, window_px), borderType=cv2.BORDER_CONSTANT)
        z = total[lr, lc] / np.maximum(count[lr, lc], 1e-12)
    z = np.where(depth[lr, lc] > 0, z, np.nan)
    return _to_world(frame, rows.astype(np.float32), cols.astype(np.float32), z.astype(np.float32))


# RANSAC candidates drawn for the board's plane, and how many are scored at once (bounds memory:
# a chunk costs chunk x points floats).
PLANE_ITERATIONS = 200
PLANE_CHUNK = 25


def _plane_ransac(points: np.ndarray, distance: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(unit normal n, offset d with n.p + d = 0) and inlier mask of the plane most points lie
    within `distance` of. Drawn from a seeded generator and scored in a fixed order, so the
    same points give the same plane on every run (open3d's segment_plane, threaded, did not:
    2 different planes in 20 runs with its seed set)."""
    rng = np.random.default_rng(seed)
    triples = points[rng.integers(0, len(points), (PLANE_ITERATIONS, 3))]
    normals = np.cross(triples[:, 1] - triples[:, 0], triples[:, 2] - triples[:, 0])
    length = np.linalg.norm(normals, axis=1)
    ok = length > 0
    normals = np.where(ok[:, None], normals / np.where(ok, length, 1.0)[:, None], 0.0)
    offsets = -np.einsum("ij,ij->i", normals, triples[:, 0])
    counts = np.zeros(PLANE_ITERATIONS, dtype=np.int64)
    for start in range(0, PLANE_ITERATIONS, PLANE_CHUNK):
        n, d = normals[start : start + PLANE_CHUNK], offsets[start : start + PLANE_CHUNK]
        counts[start : start + PLANE_CHUNK] = (np.abs(points @ n.T + d) < distance).sum(axis=0)
    counts[~ok] = -1
    best = int(np.argmax(counts))  # the first of equals: a fixed order, not a race
    inliers = np.abs(points @ normals[best] + offsets[best]) < distance
    return normals[best], inliers


def board_height(points: np.ndarray, band: float, distance: float, seed: int) -> float:
    """The board's height near the calibrated z = 0, from a RANSAC plane through the points there."""
    near = points[np.abs(points[:, 2]) < band].astype(np.float64)
    if len(near) < 3:
        return 0.0
    normal, inliers = _plane_ransac(near, distance, seed)
    if abs(normal[2]) < 0.9 or inliers.sum() < len(near) // 4:  # not a horizontal plane: keep calibration
        return 0.0
    return float(np.median(near[inliers, 2]))


def shelf_cloud(
    frame: Frame,
    x: tuple[float, float],
    y: tuple[float, float],
    z_max: float,
    surface_clearance: float,
    crop_margin: float,
    plane_band: float,
    plane_distance: float,
    median_px: int,
    seed: int,
) -> Cloud:
    pts, valid = world_points(frame, median_px)
    raw, _ = world_points(frame, 1)
    flat = pts[valid]
    z0 = board_height(flat, plane_band, plane_distance, seed)
    with np.errstate(invalid="ignore"):
        inside = (
            valid
            & (pts[..., 0] >= x[0] - crop_margin)
            & (pts[..., 0] <= x[1] + crop_margin)
            & (pts[..., 1] >= y[0] - crop_margin)
            & (pts[..., 1] <= y[1] + crop_margin)
            & (pts[..., 2] > z0 + surface_clearance)
            & (pts[..., 2] < z_max)
        )
    return Cloud(pts, raw, valid, inside, z0)
