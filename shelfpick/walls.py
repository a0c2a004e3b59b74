"""The shelf's walls as every stage sees them: the one place that turns a scene's
`workspace.walls` (or its absence) into wall faces and rectangles.

The model's corridors (planning), the plan check, the pictures, the generator and the
simulated shelf all ask here, so none of them can stand in a different shelf. When a scene
says nothing about its walls they are the configured shelf's (`sim.shelf`: `side_gap`
outside the workspace's sides, `back_gap` behind its back edge, `wall_thickness` thick);
this module is the only reader of those numbers for that purpose.
"""

from __future__ import annotations

from shelfpick.config import Config
from shelfpick.geometry import Rect
from shelfpick.scene import NO_WALLS, Walls, Workspace

WALL_NAMES = ("left", "right", "back")


def default_walls(workspace: Workspace, config: Config) -> Walls:
    """The configured shelf's walls around this workspace."""
    shelf = config.sim.shelf
    return Walls(
        left=workspace.x[0] - shelf.side_gap,
        right=workspace.x[1] + shelf.side_gap,
        back=workspace.y[1] + shelf.back_gap,
        thickness=shelf.wall_thickness,
    )


def walls_of(workspace: Workspace, config: Config) -> Walls | None:
    """The walls a scene stands in: its own, the configured shelf's when it names none, or
    None for an open table (`"none"`)."""
    if workspace.walls == NO_WALLS:
        return None
    if isinstance(workspace.walls, Walls):
        return workspace.walls
    return default_walls(workspace, config)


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
