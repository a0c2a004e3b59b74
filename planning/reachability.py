"""Which approach directions the Robotiq 2F-85 can use on an object (spec, "Reachable directions").

The stroke limits the grip width across the closing axis; boxes are only gripped square to a
face, cups only from the side away from the handle.
"""

from __future__ import annotations

import math

import numpy as np

from shelfpick.config import GripperConfig, ModelConfig
from shelfpick.geometry import circumradius
from shelfpick.scene import SceneObject


def angle_diff(a: np.ndarray, b: float | np.ndarray) -> np.ndarray:
    """Absolute angular difference in [0, π]."""
    return np.abs((np.asarray(a) - b + np.pi) % (2 * np.pi) - np.pi)


def grip_width(obj: SceneObject, phi: np.ndarray) -> np.ndarray:
    """Footprint extent along the closing axis (perpendicular to the approach angle φ)."""
    phi = np.asarray(phi, dtype=float)
    if obj.shape == "box":
        a, b, _ = obj.size
        d = phi - obj.yaw
        return a * np.abs(np.sin(d)) + b * np.abs(np.cos(d))
    return np.full_like(phi, 2 * obj.radius)


def corridor_width(obj: SceneObject, phi: np.ndarray, model: ModelConfig) -> np.ndarray:
    """The width the corridor is built around: the grip width, or a box's diagonal in circle mode."""
    if model.footprint == "circle" and obj.shape == "box":
        return np.full_like(np.asarray(phi, dtype=float), 2 * circumradius(obj))
    return grip_width(obj, phi)


def reachable(obj: SceneObject, phi: np.ndarray, gripper: GripperConfig, model: ModelConfig) -> np.ndarray:
    """Boolean per approach angle: can the open gripper close on the object coming from φ?"""
    phi = np.asarray(phi, dtype=float)
    fits = grip_width(obj, phi) <= gripper.max_width + model.geometry_eps
    if obj.shape == "cylinder":
        return fits
    slack = math.radians(model.angle_eps_deg)
    if obj.shape == "cup":
        return fits & (angle_diff(phi, obj.yaw + math.pi) <= math.radians(model.cup_half_deg) + slack)
    normals = obj.yaw + np.arange(4) * (math.pi / 2)
    dev = np.min(angle_diff(phi[..., None], normals), axis=-1)
    return fits & (dev <= math.radians(model.box_face_dev_deg) + slack)
