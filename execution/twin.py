"""The digital twin's camera: the simulated world seen exactly as a recorded frame saw the real one.

A world built from what perception made of a recording is only worth acting in if it looks like
the recording. So the twin is rendered through the recorded frame's own intrinsics and pose (its
camera_info and TF), pixel for pixel, and the two depth images are compared over the shelf: every
pixel where either image shows a point inside the cell's shelf volume and both have a reading.
The median absolute difference is the one number; the per-pixel difference is the picture.

The twin's render keeps the D435i's missing readings (grazing surfaces, stereo shadows) but not
its range noise (`sim.twin.depth_noise`): the recorded frame already carries the sensor's noise
once, and a second draw would only blur the comparison.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from shelfpick.cell import inside_shelf
from shelfpick.config import Config
from shelfpick.execution import camera as cam
from shelfpick.execution.collision import preserved
from shelfpick.execution.world import SimWorld
from shelfpick.frame import Frame


def _camera_like(frame: Frame, config: Config):
    """The simulated camera with the recorded frame's intrinsics (and the twin's noise setting)."""
    k = frame.intrinsics
    intr = config.camera.intrinsics.model_copy(
        update={"width": k.width, "height": k.height, "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy}
    )
    update: dict = {"intrinsics": intr}
    if not config.sim.twin.depth_noise:
        update["noise_per_m2"] = 0.0
    return config.camera.model_copy(update=update)


def render_like(world: SimWorld, frame: Frame, config: Config, rng: np.random.Generator) -> Frame:
    """`world` seen from where `frame` was taken, through its intrinsics, with the arm swung aside
    (`sim.twin.arm_pose`; put back afterwards): the twin's counterpart of `frame`."""
    with preserved(world):
        world.set_arm(config.sim.twin.arm_pose)
        shot, _ = cam.render(
            world.client,
            frame.world_from_camera,
            _camera_like(frame, config),
            rng,
            frame.stamp_ns,
            frame.camera,
            config.sim.appearance.lighting,
        )
    return Frame(
        shot.rgb,
        shot.depth_mm,
        frame.intrinsics,
        frame.world_from_camera,
        frame.stamp_ns,
        frame.camera,
        frame.camera_name,
    )


def views_like(world: SimWorld, frames: Sequence[Frame], config: Config, rng: np.random.Generator) -> list[Frame]:
    """Every recorded view rendered again in `world`: what the twin's camera sees now."""
    return [render_like(world, f, config, rng) for f in frames]


@dataclass(frozen=True)
class DepthCheck:
    """A recorded frame against its twin: `diff_mm` H×W (simulated − recorded, NaN outside the
    compared pixels), its median absolute value over the shelf and over the objects alone (the
    shelf's inside shrunk by the tolerance: off the board, the walls and the back; the board
    fills most of a shelf view and would drown a misfitted object), the share of compared
    pixels off by more than `sim.twin.off_mm` (where the median stays at the sensor's noise, a
    missed or misplaced object still shows there), and the pixels compared."""

    median_mm: float | None
    pixels: int
    objects_median_mm: float | None
    object_pixels: int
    diff_mm: np.ndarray
    object_mask: np.ndarray
    off_share: float | None = None

    def to_json(self) -> dict:
        return {
            "median_abs_depth_diff_mm": self.median_mm,
            "off_share": self.off_share,
            "pixels_compared": self.pixels,
            "objects_median_abs_depth_diff_mm": self.objects_median_mm,
            "object_pixels_compared": self.object_pixels,
        }


def _world_points(frame: Frame) -> np.ndarray:
    pts = cam.optical_points(frame.depth_m, frame.intrinsics).reshape(-1, 3)
    t = frame.world_from_camera
    return pts @ t[:3, :3].T + t[:3, 3]


def compare_depth(recorded: Frame, simulated: Frame, config: Config) -> DepthCheck:
    """Pixel-to-pixel depth difference over the shelf (module docstring)."""
    if recorded.depth_mm.shape != simulated.depth_mm.shape:
        raise ValueError("the twin's frame must be rendered through the recorded frame's intrinsics")
    tol = config.sim.twin.shelf_tolerance
    both = (recorded.depth_mm > 0) & (simulated.depth_mm > 0)
    points = (_world_points(recorded), _world_points(simulated))

    def region(grow: float) -> np.ndarray:
        inside = inside_shelf(points[0], config.cell, grow) | inside_shelf(points[1], config.cell, grow)
        return both & inside.reshape(both.shape)

    mask, objects = region(tol), region(-tol)
    diff = simulated.depth_mm.astype(np.float64) - recorded.depth_mm.astype(np.float64)
    diff[~mask] = np.nan

    def median(m: np.ndarray) -> float | None:
        return float(np.median(np.abs(diff[m]))) if m.any() else None

    n = int(mask.sum())
    off = float((np.abs(diff[mask]) > config.sim.twin.off_mm).sum()) / n if n else None
    return DepthCheck(median(mask), n, median(objects), int(objects.sum()), diff, objects, off)
