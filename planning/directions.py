"""Which of an object's bins the gripper can use at all, before any other object is counted
(graspability spec, "Reachable directions" and "Walls").

A bin is graspable when the stroke allows it (`reachability`) and its corridor, from the
object to the shelf front, meets no wall. Both depend on the object and the shelf alone, so
the model and the scene generator (which refuses an object no direction can take) ask here.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from shelfpick.config import Config
from shelfpick.planning.blocking import rects_block
from shelfpick.planning.reachability import corridor_widths, reachable_table
from shelfpick.scene import SceneObject, Workspace
from shelfpick.walls import wall_rects, walls_of

Floats = NDArray[np.float64]
Flags = NDArray[np.bool_]


@dataclass(frozen=True)
class Directions:
    """Per object and bin: approach angle, corridor half-width, whether the stroke allows it
    (`reach`), whether a wall stands in its corridor (`walled`), and so whether it is graspable."""

    phi: Floats
    half_width: Floats
    reach: Flags
    walled: Flags

    @property
    def graspable(self) -> Flags:
        table: Flags = self.reach & ~self.walled
        return table


def approach_angles(positions: Floats, base: tuple[float, float], config: Config) -> Floats:
    """φ[i, k]: bin k's world approach angle for an object at positions[i]."""
    to_base = np.asarray(base, dtype=float) - positions
    ref = np.arctan2(to_base[:, 1], to_base[:, 0])
    angles: Floats = ref[:, None] + np.asarray(config.model.bin_offsets_rad())[None, :]
    return angles


def directions(
    objects: list[SceneObject],
    base: tuple[float, float],
    workspace: Workspace,
    config: Config,
    also_reach: Sequence[list[SceneObject]] = (),
) -> Directions:
    """The direction table of `objects` standing in `workspace` (its walls), the robot at `base`.
    `also_reach`: the same objects at other yaws; a bin reachable in any of them counts."""
    gripper, model = config.gripper, config.model
    pos = np.array([o.position for o in objects], dtype=float).reshape(-1, 2)
    phi = approach_angles(pos, base, config)
    reach = reachable_table(objects, phi, gripper, model)
    for other in also_reach:
        reach |= reachable_table(other, phi, gripper, model)
    half_width = corridor_widths(objects, phi, model) / 2 + gripper.finger + gripper.safety
    walls = walls_of(workspace, config)
    rects = [] if walls is None else list(wall_rects(walls, workspace.y[0]).values())
    walled = rects_block(pos, phi, half_width, rects, model.geometry_eps)
    return Directions(phi, half_width, reach, walled)
