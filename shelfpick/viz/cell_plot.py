"""The cloud over the declared shelf (`shelfpick cell show`): a top, a front and a side view.

The shelf is drawn from the cell alone (workspace, board, top board, walls, robot base,
drop-off), the points from the bag alone, each camera's first frame through the TF tree and
extrinsics perception uses: where the two disagree, the calibration or the cell is wrong.
Points inside the declared volume keep their image colour, the others are drawn red.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import to_rgb  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from shelfpick.cell_check import CameraCheck  # noqa: E402
from shelfpick.config import CellConfig  # noqa: E402

SOLID, OUTSIDE, WORKSPACE, ROBOT, TUB, CAMERA = "#8c6d46", "#d62728", "#1f77b4", "#2ca02c", "#555555", "#9467bd"
# the three views: (name, world axis drawn across, world axis drawn up)
VIEWS = (("top (x, y)", 0, 1), ("front (x, z)", 0, 2), ("side (y, z)", 1, 2))


def _box(ax, lo, hi, **kw) -> None:
    ax.add_patch(Rectangle((lo[0], lo[1]), hi[0] - lo[0], hi[1] - lo[1], **kw))


def _solids(cell: CellConfig) -> list[tuple[np.ndarray, np.ndarray]]:
    """The shelf's boards and walls as (lo, hi) corners of 3-D boxes in the world frame."""
    x0, x1, y0, y1 = cell.outline()
    tb, h = cell.shelf.board_thickness, cell.shelf.clear_height
    boxes = [((x0, y0, -tb), (x1, y1, 0.0)), ((x0, y0, h), (x1, y1, h + tb))]
    w = cell.walls
    if w is not None:
        t = w.thickness
        boxes += [
            ((w.left - t, y0, -tb), (w.left, y1, h + tb)),
            ((w.right, y0, -tb), (w.right + t, y1, h + tb)),
            ((x0, w.back, -tb), (x1, w.back + t, h + tb)),
        ]
    return [(np.array(lo), np.array(hi)) for lo, hi in boxes]


def _tub(cell: CellConfig) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """(outer, inner) boxes of the drop-off tub."""
    d = cell.drop_off
    x0, x1, y0, y1 = d.outer()
    top = d.z + d.wall + d.size[2]
    inner = ((d.x - d.size[0] / 2, d.y - d.size[1] / 2, d.z + d.wall), (d.x + d.size[0] / 2, d.y + d.size[1] / 2, top))
    return (np.array((x0, y0, d.z)), np.array((x1, y1, top))), (np.array(inner[0]), np.array(inner[1]))


def _draw_cell(ax, cell: CellConfig, u: int, v: int) -> None:
    for lo, hi in _solids(cell):
        _box(ax, lo[[u, v]], hi[[u, v]], fc=(*to_rgb(SOLID), 0.12), ec=SOLID, lw=1.2, zorder=1)
    ws_lo = np.array([cell.workspace.x[0], cell.workspace.y[0], 0.0])
    ws_hi = np.array([cell.workspace.x[1], cell.workspace.y[1], cell.shelf.clear_height])
    _box(ax, ws_lo[[u, v]], ws_hi[[u, v]], fill=False, ec=WORKSPACE, lw=1.2, ls="--", zorder=3)
    for lo, hi in _tub(cell):
        _box(ax, lo[[u, v]], hi[[u, v]], fill=False, ec=TUB, lw=1.0, zorder=3)
    r = cell.robot
    base = np.array([r.base[0], r.base[1], r.height])
    ax.plot(base[u], base[v], "o", color=ROBOT, ms=8, zorder=4)
    if (u, v) == (0, 1):  # the base's x axis, the way the arm faces
        yaw, length = math.radians(r.yaw_deg), 0.1
        ax.annotate(
            "",
            (base[0] + length * math.cos(yaw), base[1] + length * math.sin(yaw)),
            (base[0], base[1]),
            arrowprops={"arrowstyle": "->", "color": ROBOT, "lw": 1.5},
            zorder=4,
        )


def _thin(n: int, most: int) -> slice:
    return slice(None, None, max(1, -(-n // most)))


def draw_cell_check(checks: list[CameraCheck], cell: CellConfig, path: str | Path, max_points: int, title: str) -> None:
    """The declared shelf and every camera's points in three views, written to `path`."""
    fig, axes = plt.subplots(1, 3, figsize=(18, 6.5))
    for ax, (name, u, v) in zip(axes, VIEWS):
        for check in checks:
            keep = _thin(len(check.points), max_points)
            pts, cols, inside = check.points[keep], check.colours[keep], check.inside[keep]
            ax.scatter(pts[inside, u], pts[inside, v], s=0.3, c=cols[inside], linewidths=0, rasterized=True, zorder=2)
            ax.scatter(pts[~inside, u], pts[~inside, v], s=0.3, c=OUTSIDE, linewidths=0, rasterized=True, zorder=2)
            eye = check.frame.world_from_camera[:3, 3]
            ax.plot(eye[u], eye[v], "^", color=CAMERA, ms=8)
            ax.annotate(check.camera, (eye[u], eye[v]), textcoords="offset points", xytext=(4, 4), fontsize=8)
        _draw_cell(ax, cell, u, v)
        ax.set_title(name)
        ax.set_xlabel("xyz"[u] + " [m]")
        ax.set_ylabel("xyz"[v] + " [m]")
        ax.set_aspect("equal")
        ax.autoscale_view()
        ax.grid(alpha=0.3)
    lines = [
        f"{c.camera}: {c.inside_share:.1%} of {len(c.points)} points inside; "
        + ", ".join(f"{s.name} {s.offset * 1000:+.0f} mm" for s in c.surfaces if s.offset is not None)
        for c in checks
    ]
    fig.suptitle(f"{title} (red: outside the declared shelf)\n" + "\n".join(lines), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
