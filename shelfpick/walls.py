"""The shelf's walls as every stage sees them: the one place that turns a scene's
`workspace.walls` (or its absence) into wall faces and rectangles.

The model's corridors (planning), the plan check, the pictures, the generator and the
simulated shelf all ask here, so none of them can stand in a different shelf. When a scene
says nothing about its walls they are the cell's (`cell.walls`), kept at the cell's distances
from the scene's workspace (`shelfpick.cell.scene_walls`).
"""

from __future__ import annotations

from shelfpick.cell import scene_walls
from shelfpick.config import Config
from shelfpick.geometry import Rect
from shelfpick.scene import Walls, Workspace

WALL_NAMES = ("left", "right", "back")


def walls_of(workspace: Workspace, config: Config) -> Walls | None:
    """The walls a scene stands in: its own, the cell's when it names none, or None for an
    open table (`"none"`, or a cell without walls)."""
    return scene_walls(workspace, config.cell)


def wall_rects(walls: Walls, front_y: float) -> dict[str, Rect]:
    """The walls as rectangles in the plane, by name. The side walls run from the shelf front
    (`front_y`, the workspace's front edge) to the back wall's outer face; the back wall spans
    both side walls' outer faces, so the corners are closed as the simulated shelf's are."""
    t = walls.thickness
    back_out = walls.back + t
    side_cy, side_hy = (front_y + back_out) / 2, (back_out - front_y) / 2
    x_out0, x_out1 = walls.left - t, walls.right + t
    return {
        "left": Rect(walls.left - t / 2, side_cy, t / 2, side_hy, 0.0),
        "right": Rect(walls.right + t / 2, side_cy, t / 2, side_hy, 0.0),
        "back": Rect((x_out0 + x_out1) / 2, walls.back + t / 2, (x_out1 - x_out0) / 2, t / 2, 0.0),
    }
