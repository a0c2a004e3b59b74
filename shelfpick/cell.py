"""The cell's geometry where a stage needs it: the shelf, the robot's base and the drop-off of
`config.cell` (configs/cell.yaml or `--cell FILE`, docs/cell.md), in the world (shelf) frame.

One reading of the cell for everyone: perception crops to its workspace and writes its walls
into the scenes it builds, the generator draws scenes on it, the simulator builds its walls,
board, top board and tub, and a bag without a world frame hangs the camera on its robot base.

A scene file carries its own workspace, robot base and (optionally) walls. A scene without
walls gets the cell's, kept at the cell's distances from the workspace's edges, so a scene
drawn on a wider shelf (`scene generate --width`) still has its walls beside it, as the scene
format promises; the tub keeps its distance from the workspace's right edge the same way.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from shelfpick.config import CellConfig, CellRobot
from shelfpick.scene import NO_WALLS, Walls, Workspace

__all__ = [
    "cell_walls",
    "cell_workspace",
    "drop_off_centre",
    "inside_shelf",
    "scene_walls",
    "world_from_base",
]


def cell_walls(cell: CellConfig) -> Walls | None:
    """The cell's walls as a scene holds them; None on an open table."""
    w = cell.walls
    return None if w is None else Walls(w.left, w.right, w.back, w.thickness)


def cell_workspace(cell: CellConfig) -> Workspace:
    """The cell's workspace with its walls, as a scene perceived in it carries them."""
    walls = cell_walls(cell)
    return Workspace(cell.workspace.x, cell.workspace.y, NO_WALLS if walls is None else walls)


# Gaps between the workspace and the walls are rounded to this many decimals (a nanometre): the
# distance declared, not the residue of subtracting two binary fractions (0.43 - 0.4 is
# 0.030000000000000027), so that a wall stands at the workspace's edge plus the gap as written.
GAP_DECIMALS = 9


def _gap(a: float, b: float) -> float:
    return round(a - b, GAP_DECIMALS)


def scene_walls(workspace: Workspace, cell: CellConfig) -> Walls | None:
    """The walls a scene stands between: its own, none on an open table, or (not given) the
    cell's, at the cell's gaps from this workspace's edges. None: no walls.

    The gaps, not the cell's absolute faces, because a scene's workspace need not be the cell's
    (`scene generate --width`), and the scene format defines a wall-less scene's walls by them;
    a scene on the cell's own workspace gets the cell's walls to the nanometre."""
    if isinstance(workspace.walls, Walls):
        return workspace.walls
    if workspace.walls == NO_WALLS:
        return None
    walls = cell_walls(cell)
    if walls is None:
        return None
    (x0, x1), (_, y1) = cell.workspace.x, cell.workspace.y
    return Walls(
        workspace.x[0] - _gap(x0, walls.left),
        workspace.x[1] + _gap(walls.right, x1),
        workspace.y[1] + _gap(walls.back, y1),
        walls.thickness,
    )


def drop_off_centre(workspace: Workspace, cell: CellConfig) -> tuple[float, float]:
    """Where the tub stands for a scene: at the cell's distance from the workspace's right edge
    (the cell's place, for a scene on the cell's workspace), at the cell's y."""
    d = cell.drop_off
    return (workspace.x[1] + _gap(d.x, cell.workspace.x[1]), d.y)


def world_from_base(robot: CellRobot, base: Sequence[float] | None = None) -> np.ndarray:
    """Where the robot's base frame stands in the world (shelf) frame, a 4x4 transform: at
    `base` (x, y; default the cell's), `robot.height` above the board, turned `robot.yaw_deg`
    about the vertical."""
    x, y = robot.base if base is None else base
    yaw = math.radians(robot.yaw_deg)
    m = np.eye(4)
    m[:2, :2] = [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]
    m[:3, 3] = [float(x), float(y), robot.height]
    return m


def inside_shelf(points: np.ndarray, cell: CellConfig, tolerance: float) -> np.ndarray:
    """Which of the N×3 world points lie in the shelf's volume: between the walls' inner faces
    (the workspace on an open table), from the front edge to the back wall, from the board's top
    to the top board's underside, all grown by `tolerance` so that the points on those surfaces
    count. NaN points are outside."""
    (x0, x1), (y0, y1) = cell.workspace.x, cell.workspace.y
    if cell.walls is not None:
        x0, x1, y1 = cell.walls.left, cell.walls.right, cell.walls.back
    lo = np.array([x0, y0, 0.0]) - tolerance
    hi = np.array([x1, y1, cell.shelf.clear_height]) + tolerance
    with np.errstate(invalid="ignore"):
        return np.all((points >= lo) & (points <= hi), axis=1)
