"""How well a recording agrees with the declared cell: the first frame of each camera as a world
point cloud, through the same TF tree, extrinsics and depth path perception uses, and the
share of its points that fall inside the declared shelf (`shelfpick cell show`, docs/cell.md).

A good calibration puts the board's top at z = 0 and the walls' faces where the cell says, so
almost every point the camera sees of the shelf lands inside its volume; a camera pose off by
a few centimetres or degrees, or a cell measured wrong, moves whole surfaces out of it. Where
each surface was really seen (the median of the points near its declared place) says by how
much, for errors within the band; larger ones show in the share and the picture.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shelfpick.cell import inside_shelf
from shelfpick.config import CellConfig, Config
from shelfpick.frame import Frame, Recording

__all__ = ["CameraCheck", "Surface", "check_cameras", "first_frames", "surfaces"]


@dataclass(frozen=True)
class Surface:
    """Where one of the shelf's surfaces really is: the median `axis` coordinate (0, 1, 2: x, y,
    z) of the `points` within the band of its declared place (`declared`); None: no flat face
    there (no points, or points that are not one face)."""

    name: str
    axis: int
    declared: float
    measured: float | None
    points: int

    @property
    def offset(self) -> float | None:
        return None if self.measured is None else self.measured - self.declared

    def to_json(self) -> dict:
        return {
            "surface": self.name,
            "axis": "xyz"[self.axis],
            "declared": self.declared,
            "measured": self.measured,
            "offset": self.offset,
            "points": self.points,
        }


@dataclass(frozen=True)
class CameraCheck:
    """One camera's first frame against the cell. `points` N×3 world points with depth, `colours`
    N×3 in 0..1, `inside` which lie in the shelf's volume, `surfaces` where the board's top and
    the walls' inner faces were seen."""

    camera: str
    frame: Frame
    points: np.ndarray
    colours: np.ndarray
    inside: np.ndarray
    surfaces: list[Surface]

    @property
    def inside_share(self) -> float:
        return float(self.inside.mean()) if len(self.inside) else 0.0


def _between(values: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return (values >= lo) & (values <= hi)


# the median absolute deviation of normal noise times this is its standard deviation
MAD_TO_SIGMA = 1.4826


def surfaces(points: np.ndarray, cell: CellConfig, band: float, flatness: float) -> list[Surface]:
    """The board's top (z = 0 over the workspace) and, with walls, each wall's inner face (over
    its own extent, clear of the board and the top board): the median of the points within
    `band` of where the cell puts it, when their spread about it (a robust σ) is at most
    `flatness`; else not measured (no face there, only objects or nothing)."""
    (x0, x1), (y0, y1), h = cell.workspace.x, cell.workspace.y, cell.shelf.clear_height
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    planes = [("board", 2, 0.0, _between(x, x0, x1) & _between(y, y0, y1))]
    w = cell.walls
    if w is not None:
        upright = _between(z, band, h - band)  # off the board and the top board
        planes += [
            ("left wall", 0, w.left, upright & _between(y, y0, w.back)),
            ("right wall", 0, w.right, upright & _between(y, y0, w.back)),
            ("back wall", 1, w.back, upright & _between(x, w.left, w.right)),
        ]
    out = []
    for name, axis, declared, region in planes:
        near = points[region & (np.abs(points[:, axis] - declared) < band), axis]
        measured = float(np.median(near)) if len(near) else None
        # a face's points lie within the depth noise of one plane; objects standing about do not
        if measured is not None and MAD_TO_SIGMA * float(np.median(np.abs(near - measured))) > flatness:
            measured = None
        out.append(Surface(name, axis, declared, measured, int(len(near))))
    return out


def first_frames(recording: Recording) -> list[Frame]:
    """The first frame of each camera, in the order the cameras first appear."""
    seen: dict[str, Frame] = {}
    for frame in recording.frames:
        seen.setdefault(frame.camera_name or frame.camera, frame)
    return list(seen.values())


def check_cameras(recording: Recording, config: Config) -> list[CameraCheck]:
    """Each camera's first frame against `config.cell`."""
    from shelfpick.perception.cloud import world_points

    cell, view = config.cell, config.perception.calibration
    checks = []
    for frame in first_frames(recording):
        grid, valid = world_points(frame, config.perception.cloud.median_px)
        points = grid[valid].astype(np.float64)
        colours = frame.rgb[valid].astype(np.float64) / 255.0
        checks.append(
            CameraCheck(
                frame.camera_name or frame.camera,
                frame,
                points,
                colours,
                inside_shelf(points, cell, view.tolerance),
                surfaces(points, cell, view.surface_band, view.surface_flatness),
            )
        )
    return checks
