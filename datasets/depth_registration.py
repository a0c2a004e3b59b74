"""Depth in the colour camera's pixels, as perception needs it, from what realsense-ros records.

With `align_depth.enable` the wrapper does this itself (`aligned_depth_to_color`); by default it
does not, and `depth/image_rect_raw` is a different camera: its own intrinsics (a D435's depth
fx is about 385 where colour's is 610) and its own frame, a few centimetres beside colour. Read
as if aligned, every object moves by the baseline's parallax (25 px at 640 x 480), so depth is
registered here: each depth pixel is lifted to 3D with the depth intrinsics, moved into the
colour frame, and projected with the colour intrinsics, the nearest point winning where two
land on one pixel (the one in front hides the other, as the colour camera sees it).

Colour with lens distortion (plumb_bob, Brown-Conrady) is undistorted with OpenCV to the same
intrinsics, so that every later stage can keep to a pinhole model; depth aligned to the
distorted colour image is moved the same way (nearest pixel: depth is not interpolated across
an object's edge).
"""

from __future__ import annotations

import cv2
import numpy as np

from shelfpick.frame import Intrinsics

__all__ = ["register_depth", "undistort_color", "undistort_depth"]

MM_PER_M = 1000.0
UINT16_MAX = 65535


def register_depth(
    depth_mm: np.ndarray, depth_k: Intrinsics, color_k: Intrinsics, color_from_depth: np.ndarray
) -> np.ndarray:
    """`depth_mm` (in the depth camera's pixels) as the colour camera would see it: uint16 mm,
    colour-sized, 0 where no depth pixel lands."""
    v, u = np.nonzero(depth_mm)
    z = depth_mm[v, u].astype(np.float64) / MM_PER_M
    pts = np.stack([(u - depth_k.cx) / depth_k.fx * z, (v - depth_k.cy) / depth_k.fy * z, z])
    moved = color_from_depth[:3, :3] @ pts + color_from_depth[:3, 3:4]
    zc = moved[2]
    ahead = zc > 0
    zc, moved = zc[ahead], moved[:, ahead]
    uc = np.rint(color_k.fx * moved[0] / zc + color_k.cx).astype(np.int64)
    vc = np.rint(color_k.fy * moved[1] / zc + color_k.cy).astype(np.int64)
    inside = (uc >= 0) & (uc < color_k.width) & (vc >= 0) & (vc < color_k.height)
    mm = np.clip(np.rint(zc[inside] * MM_PER_M), 1, UINT16_MAX).astype(np.uint16)
    flat = vc[inside] * color_k.width + uc[inside]
    out = np.full(color_k.width * color_k.height, UINT16_MAX, dtype=np.uint16)
    np.minimum.at(out, flat, mm)  # the nearest point wins a pixel; order-independent, so deterministic
    out[out == UINT16_MAX] = 0
    return out.reshape(color_k.height, color_k.width)


def _camera_matrix(k: Intrinsics) -> np.ndarray:
    return k.k.astype(np.float64)


def undistort_color(rgb: np.ndarray, k: Intrinsics, coefficients: np.ndarray) -> np.ndarray:
    """The image a distortion-free lens with the same intrinsics would have taken (bilinear)."""
    return cv2.undistort(rgb, _camera_matrix(k), coefficients, None, _camera_matrix(k))


def undistort_depth(depth_mm: np.ndarray, k: Intrinsics, coefficients: np.ndarray) -> np.ndarray:
    """Depth on a distorted image's pixel grid moved to the undistorted grid, nearest pixel."""
    map1, map2 = cv2.initUndistortRectifyMap(
        _camera_matrix(k), coefficients, None, _camera_matrix(k), (k.width, k.height), cv2.CV_32FC1
    )
    return cv2.remap(depth_mm, map1, map2, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
