"""Top view of a shelf and the target's polar histogram (the paper's Figs. 3 and 5).

Drawn from the same GraspModel the planners use, so the picture shows exactly the corridors
and counts a planner saw, not a re-derivation of them.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Polygon, Rectangle  # noqa: E402

from shelfpick.geometry import Disc, footprint  # noqa: E402
from shelfpick.planning.model import GraspModel  # noqa: E402
from shelfpick.planning.plan import PlanResult  # noqa: E402
from shelfpick.walls import wall_rects  # noqa: E402

FREE, BLOCKED, UNREACHABLE, WALLED = "#2ca02c", "#d62728", "#c7c7c7", "#8c564b"
WALL_FACE = "#7f7f7f"
TARGET_FACE, OBJECT_FACE, REMOVED_FACE = "#ff7f0e", "#9ecae1", "#fdd0a2"


def _draw_objects(ax, model: GraspModel, order: dict[str, int]) -> None:
    for i, obj in enumerate(model.scene.objects):
        face = TARGET_FACE if i == model.target else (REMOVED_FACE if obj.id in order else OBJECT_FACE)
        for piece in footprint(obj):
            if isinstance(piece, Disc):
                ax.add_patch(Circle((piece.cx, piece.cy), piece.r, fc=face, ec="k", lw=0.8))
            else:
                ax.add_patch(Polygon(piece.corners(), closed=True, fc=face, ec="k", lw=0.8))
        label = obj.id if obj.id not in order else f"{obj.id}\n#{order[obj.id]}"
        ax.text(
            obj.x,
            obj.y,
            label,
            ha="center",
            va="center",
            fontsize=7,
            fontweight="bold" if obj.id in order else "normal",
        )


def bin_colours(model: GraspModel, q: int) -> list[str]:
    """One colour per bin of q: out of the stroke, into a wall, blocked by objects, or free."""
    hist = model.histogram(q, model.all)
    return [
        UNREACHABLE if not model.reach[q, k] else WALLED if model.walled[q, k] else (FREE if hist[k] == 0 else BLOCKED)
        for k in range(model.n_bins)
    ]


def _draw_walls(ax, model: GraspModel) -> None:
    if model.walls is None:
        return
    for piece in wall_rects(model.walls, model.scene.workspace.y[0]).values():
        ax.add_patch(Polygon(piece.corners(), closed=True, fc=WALL_FACE, ec="k", lw=0.6, hatch="//"))


def _draw_directions(ax, model: GraspModel, length: float) -> None:
    t = model.target
    p = model.pos[t]
    for phi, colour in zip(model.phi[t], bin_colours(model, t)):
        end = p + length * np.array([math.cos(phi), math.sin(phi)])
        ax.plot([p[0], end[0]], [p[1], end[1]], color=colour, lw=0.6, alpha=0.7, zorder=0)


def _draw_histogram(ax, model: GraspModel) -> None:
    t = model.target
    hist = np.array(model.histogram(t, model.all))
    theta = model.theta
    width = theta[1] - theta[0] if len(theta) > 1 else math.radians(1)
    colours = bin_colours(model, t)
    # zero blockers still gets a visible sliver, so free graspable bins show up
    ax.bar(theta, np.maximum(hist, 0.15), width=width, color=colours, edgecolor="none")
    # 0° points down, the way the robot lies in the top view, so both panels turn the same way
    ax.set_theta_zero_location("S")
    ax.set_theta_direction(1)
    sector = model.config.model.sector_deg
    ax.set_thetamin(-sector)
    ax.set_thetamax(sector)
    ax.set_title("target histogram H[k]\n(0° = towards the robot, as in the top view)", fontsize=9)
    ax.set_rlabel_position(sector)
    top = max(int(hist.max()), 1)
    ax.set_rticks(range(0, top + 1, max(1, top // 4)))


def draw_scene(model: GraspModel, out: str | Path, plan: PlanResult | None = None, title: str | None = None) -> Path:
    """Write the top view (with the plan's removal order, if given) and the histogram to a PNG."""
    scene = model.scene
    order = {oid: i + 1 for i, oid in enumerate(plan.sequence)} if plan and plan.sequence else {}
    fig = plt.figure(figsize=(11, 5.2))
    ax = fig.add_axes((0.05, 0.08, 0.55, 0.82))
    ws = scene.workspace
    ax.add_patch(Rectangle((ws.x[0], ws.y[0]), ws.width, ws.depth, fc="#f7f7f7", ec="#555555", lw=1))
    _draw_walls(ax, model)
    _draw_directions(ax, model, length=float(np.hypot(*(model.pos[model.target] - np.asarray(scene.robot_base)))))
    _draw_objects(ax, model, order)
    bx, by = scene.robot_base
    ax.plot([bx], [by], marker="s", ms=10, color="k")
    ax.annotate("robot", (bx, by), textcoords="offset points", xytext=(8, -4), fontsize=8)
    tp = model.pos[model.target]
    ax.annotate("", xy=(bx, by), xytext=tuple(tp), arrowprops=dict(arrowstyle="->", color="k", lw=0.8, ls="--"))
    pad = 0.05
    w = model.walls
    left, right = (ws.x[0], ws.x[1]) if w is None else (w.left - w.thickness, w.right + w.thickness)
    back = ws.y[1] if w is None else w.back + w.thickness
    ax.set_xlim(min(left, bx) - pad, max(right, bx) + pad)
    ax.set_ylim(min(ws.y[0], by) - pad, back + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (shelf front)")
    ax.set_ylabel("y [m] (into the shelf)")
    heading = title or f"{len(scene)} objects, target {scene.target!r}"
    if plan is not None:
        heading += f" | {plan.algorithm}: " + (f"K={plan.removed}" if plan.valid else plan.status)
    ax.set_title(heading, fontsize=10)
    ax.plot([], [], color=FREE, label="graspable, free")
    ax.plot([], [], color=BLOCKED, label="graspable, blocked")
    ax.plot([], [], color=UNREACHABLE, label="not reachable (stroke/face)")
    if model.walls is not None:
        ax.plot([], [], color=WALLED, label="into a wall of the shelf")
    ax.legend(loc="upper right", fontsize=7, framealpha=0.9)
    _draw_histogram(fig.add_axes((0.63, 0.12, 0.35, 0.75), projection="polar"), model)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
