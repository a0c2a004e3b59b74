"""What the learned detector sees of a frame: colour, and the shelf geometry each pixel's depth
gives, on a grid of every `stride`-th pixel.

Geometry rather than raw depth: the world point of each pixel (from the depth and the camera
pose) makes the input the same wherever the tripod stands, so the network learns shelves, not
one camera's view of them, and the centre votes it predicts are offsets from that point in the
board's frame. Training and inference both call `network_input`, so the two cannot drift apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from shelfpick.config import Config
from shelfpick.frame import Frame

__all__ = [
    "INPUT_CHANNELS",
    "NetworkInput",
    "filtered_depth",
    "grid_pixels",
    "network_input",
    "pixels_to_world",
    "shelf_mask",
]

# red, green, blue, depth valid, world x, world y, height above the board, inside the shelf volume
INPUT_CHANNELS = 8


@dataclass(frozen=True)
class NetworkInput:
    """`image` C×h×w float32 (the network's input); `xyz` h×w×3 world points of the grid pixels
    (NaN without depth); `valid` h×w; `rows`, `cols` the full-resolution pixel of each grid cell."""

    image: np.ndarray
    xyz: np.ndarray
    valid: np.ndarray
    rows: np.ndarray
    cols: np.ndarray


def grid_pixels(height: int, width: int, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """The full-resolution rows and columns the grid samples: the middle pixel of each cell."""
    return np.arange(height // stride) * stride + stride // 2, np.arange(width // stride) * stride + stride // 2


def shelf_mask(xyz: np.ndarray, config: Config) -> np.ndarray:
    """Points an object may own: inside the workspace (with the crop margin), above the board's
    surface clearance and below the shelf's top (the board at its calibrated z = 0)."""
    p = config.perception
    (x0, x1), (y0, y1), m = config.cell.workspace.x, config.cell.workspace.y, p.cloud.crop_margin
    with np.errstate(invalid="ignore"):
        return (
            (xyz[..., 0] >= x0 - m)
            & (xyz[..., 0] <= x1 + m)
            & (xyz[..., 1] >= y0 - m)
            & (xyz[..., 1] <= y1 + m)
            & (xyz[..., 2] > p.cloud.surface_clearance)
            & (xyz[..., 2] < config.cloud_z_max)
        )


def filtered_depth(frame: Frame, median_px: int) -> np.ndarray:
    """Depth in metres, median-filtered as the cloud's boundaries are (0: no reading): stereo
    noise is independent from pixel to pixel, and the grid samples single pixels."""
    raw = frame.depth_mm
    depth = cv2.medianBlur(raw, median_px) if median_px > 1 else raw
    return np.where(raw > 0, depth, 0).astype(np.float32) / 1000.0


def pixels_to_world(frame: Frame, rows: np.ndarray, cols: np.ndarray, z: np.ndarray) -> np.ndarray:
    """World points (…×3, NaN where z is 0) of pixels at depth z."""
    k = frame.intrinsics
    z = np.where(z > 0, z, np.nan).astype(np.float32)
    cam = np.stack([(cols - k.cx) / k.fx * z, (rows - k.cy) / k.fy * z, z], axis=-1).astype(np.float32)
    r, t = frame.world_from_camera[:3, :3].astype(np.float32), frame.world_from_camera[:3, 3].astype(np.float32)
    return cam @ r.T + t


def network_input(frame: Frame, config: Config, depth: np.ndarray | None = None) -> NetworkInput:
    """The grid input of one frame; `depth` its filtered_depth if the caller has it already."""
    d = config.detector.input
    k = frame.intrinsics
    if depth is None:
        depth = filtered_depth(frame, config.perception.cloud.median_px)
    rows, cols = grid_pixels(k.height, k.width, d.stride)
    rr, cc = np.meshgrid(rows, cols, indexing="ij")
    xyz = pixels_to_world(frame, rr.astype(np.float32), cc.astype(np.float32), depth[rr, cc])
    valid = np.isfinite(xyz[..., 2])
    h, w = len(rows), len(cols)
    rgb = cv2.resize(frame.rgb, (w, h), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
    image = np.zeros((INPUT_CHANNELS, h, w), np.float32)
    image[0:3] = rgb.transpose(2, 0, 1)
    image[3] = valid
    cx, cy = d.xy_centre
    safe = np.where(valid[..., None], xyz, 0.0)
    image[4] = np.where(valid, (safe[..., 0] - cx) / d.xy_scale, 0.0)
    image[5] = np.where(valid, (safe[..., 1] - cy) / d.xy_scale, 0.0)
    image[6] = np.where(valid, safe[..., 2] / d.height_scale, 0.0)
    image[7] = shelf_mask(xyz, config)
    return NetworkInput(image, xyz, valid, rows, cols)
