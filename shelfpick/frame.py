"""One RGB-D frame as every stage after the camera sees it: the simulated camera makes it, bags
store it, perception reads it. Defined once so that a frame read back from a bag is the same
object the camera produced, and in the core package (beside the scene) because it belongs to no
one stage: execution, datasets and perception all depend on it, not on each other for it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of the colour camera; depth is aligned to it (realsense-ros `align_depth`)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def k(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Frame:
    """`rgb` H×W×3 uint8; `depth_mm` H×W uint16, 0 where the sensor has no reading;
    `world_from_camera` 4×4, the optical frame (x right, y down, z forward) in the world frame."""

    rgb: np.ndarray
    depth_mm: np.ndarray
    intrinsics: Intrinsics
    world_from_camera: np.ndarray
    stamp_ns: int
    camera: str = "fixed"  # which mount took it: "fixed" or "wrist"
    # The realsense-ros camera_name it is recorded under: its topics' namespace and its frames'
    # prefix in a bag (the simulator's mount name: fixed, fixed_right, wrist). None: the kind.
    camera_name: str | None = None

    def __post_init__(self):
        h, w = self.intrinsics.height, self.intrinsics.width
        if self.rgb.shape != (h, w, 3) or self.rgb.dtype != np.uint8:
            raise ValueError(f"colour image is {self.rgb.shape} {self.rgb.dtype}, expected ({h}, {w}, 3) uint8")
        if self.depth_mm.shape != (h, w) or self.depth_mm.dtype != np.uint16:
            raise ValueError(f"depth image is {self.depth_mm.shape} {self.depth_mm.dtype}, expected ({h}, {w}) uint16")
        if self.world_from_camera.shape != (4, 4):
            raise ValueError("camera pose must be a 4x4 transform")

    @property
    def depth_m(self) -> np.ndarray:
        return self.depth_mm.astype(np.float32) / 1000.0


@dataclass(frozen=True)
class Recording:
    """The frames of one bag, in time order, and the ground-truth scene text if the bag has it
    (for evaluation only: perception never reads it)."""

    frames: list[Frame]
    ground_truth: str | None = None
