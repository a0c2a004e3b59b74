"""Exact planar geometry of footprints: discs and oriented rectangles.

Footprints are unions of these two convex pieces, which keeps every predicate exact (no
polygonised circles): the graspability spec says touching is not blocking, and an
approximation would turn tangencies into false blocks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from shelfpick.scene import SceneObject

Vector = NDArray[np.float64]  # a 2-vector, or an array of them


@dataclass(frozen=True)
class Disc:
    cx: float
    cy: float
    r: float


@dataclass(frozen=True)
class Rect:
    """Oriented rectangle: centre, half-extents along its local x and y, orientation."""

    cx: float
    cy: float
    hx: float
    hy: float
    yaw: float

    def axes(self) -> tuple[Vector, Vector]:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([c, s]), np.array([-s, c])

    def corners(self) -> Vector:
        """The four corners, one a row."""
        ex, ey = self.axes()
        c = np.array([self.cx, self.cy])
        return np.array([c + sx * self.hx * ex + sy * self.hy * ey for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))])


Piece = Disc | Rect


def footprint(obj: SceneObject, mode: str = "polygon") -> list[Piece]:
    """The object's footprint on the shelf as convex pieces (graspability spec, "Footprints")."""
    if mode == "circle":
        return [Disc(obj.x, obj.y, circumradius(obj))]
    if obj.shape == "cylinder":
        assert obj.radius is not None  # a round object has a radius, a box a size
        return [Disc(obj.x, obj.y, obj.radius)]
    if obj.shape == "box":
        assert obj.size is not None
        a, b, _ = obj.size
        return [Rect(obj.x, obj.y, a / 2, b / 2, obj.yaw)]
    # cup: body disc plus the handle, from 0.5 r to r + handle_length along local +x
    r = obj.radius
    assert r is not None
    start, end = 0.5 * r, r + obj.handle_length
    mid = (start + end) / 2
    handle = Rect(
        obj.x + mid * math.cos(obj.yaw),
        obj.y + mid * math.sin(obj.yaw),
        (end - start) / 2,
        obj.handle_width / 2,
        obj.yaw,
    )
    return [Disc(obj.x, obj.y, r), handle]


def circumradius(obj: SceneObject) -> float:
    """Radius of the circle about the object centre that contains its footprint."""
    if obj.shape == "box":
        assert obj.size is not None
        return math.hypot(obj.size[0], obj.size[1]) / 2
    assert obj.radius is not None
    if obj.shape == "cup":
        return obj.radius + obj.handle_length
    return obj.radius


def bounds(piece: Piece) -> tuple[float, float, float, float]:
    """(xmin, xmax, ymin, ymax) of a piece."""
    if isinstance(piece, Disc):
        return (piece.cx - piece.r, piece.cx + piece.r, piece.cy - piece.r, piece.cy + piece.r)
    c = piece.corners()
    return (c[:, 0].min(), c[:, 0].max(), c[:, 1].min(), c[:, 1].max())


def _point_rect_distance(px: float, py: float, rect: Rect) -> float:
    ex, ey = rect.axes()
    d = np.array([px - rect.cx, py - rect.cy])
    lx, ly = abs(float(d @ ex)) - rect.hx, abs(float(d @ ey)) - rect.hy
    return math.hypot(max(lx, 0.0), max(ly, 0.0))


def _segment_point_distance(a: Vector, b: Vector, p: Vector) -> float:
    ab = b - a
    t = float(np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0))
    return float(np.linalg.norm(a + t * ab - p))


def _rects_overlap(a: Rect, b: Rect, eps: float) -> bool:
    """Separating-axis test; projections must overlap by more than eps on every axis."""
    ca, cb = np.array([a.cx, a.cy]), np.array([b.cx, b.cy])
    ax, ay = a.axes()
    bx, by = b.axes()
    for axis in (ax, ay, bx, by):
        ra = a.hx * abs(ax @ axis) + a.hy * abs(ay @ axis)
        rb = b.hx * abs(bx @ axis) + b.hy * abs(by @ axis)
        if abs((cb - ca) @ axis) >= ra + rb - eps:
            return False
    return True


def distance(a: Piece, b: Piece) -> float:
    """Euclidean distance between two pieces; 0 when they overlap."""
    if isinstance(a, Disc):
        if isinstance(b, Disc):
            return max(math.hypot(a.cx - b.cx, a.cy - b.cy) - a.r - b.r, 0.0)
        return max(_point_rect_distance(a.cx, a.cy, b) - a.r, 0.0)
    if isinstance(b, Disc):
        return max(_point_rect_distance(b.cx, b.cy, a) - b.r, 0.0)
    if _rects_overlap(a, b, 0.0):
        return 0.0
    best = math.inf
    for p, q in ((a, b), (b, a)):
        corners, other = p.corners(), q.corners()
        for c in corners:
            for i in range(4):
                best = min(best, _segment_point_distance(other[i], other[(i + 1) % 4], c))
    return best


def overlap(a: Piece, b: Piece, eps: float) -> bool:
    """True when the interiors intersect by more than eps (touching is not overlapping)."""
    if isinstance(a, Rect):
        if isinstance(b, Rect):
            return _rects_overlap(a, b, eps)
        return _point_rect_distance(b.cx, b.cy, a) < b.r - eps
    if isinstance(b, Disc):
        return math.hypot(a.cx - b.cx, a.cy - b.cy) < a.r + b.r - eps
    return _point_rect_distance(a.cx, a.cy, b) < a.r - eps


def footprint_distance(a: list[Piece], b: list[Piece]) -> float:
    return min(distance(p, q) for p in a for q in b)


def footprints_overlap(a: list[Piece], b: list[Piece], eps: float) -> bool:
    return any(overlap(p, q, eps) for p in a for q in b)


def points_distance(points: Vector, pieces: list[Piece]) -> Vector:
    """Each planar point's (rows of an N×2 array) distance to the footprint; 0 inside it."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    best = np.full(len(pts), np.inf)
    for p in pieces:
        d = pts - np.array([p.cx, p.cy])
        if isinstance(p, Disc):
            out = np.maximum(np.hypot(d[:, 0], d[:, 1]) - p.r, 0.0)
        else:
            ex, ey = p.axes()
            lx = np.maximum(np.abs(d @ ex) - p.hx, 0.0)
            ly = np.maximum(np.abs(d @ ey) - p.hy, 0.0)
            out = np.hypot(lx, ly)
        best = np.minimum(best, out)
    return best
