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
    c, s = math.cos(rect.yaw), math.sin(rect.yaw)
    dx, dy = px - rect.cx, py - rect.cy
    lx, ly = abs(dx * c + dy * s) - rect.hx, abs(dx * -s + dy * c) - rect.hy
    return math.hypot(max(lx, 0.0), max(ly, 0.0))


def _corner_points(r: Rect) -> list[tuple[float, float]]:
    """`Rect.corners` as plain floats, in its order: the rectangle-to-rectangle distance works
    on 4 x 4 corner-edge pairs, where numpy's per-call cost was nearly all of its time."""
    c, s = math.cos(r.yaw), math.sin(r.yaw)
    out = []
    for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
        ax, ay = sx * r.hx, sy * r.hy
        out.append((r.cx + ax * c + ay * -s, r.cy + ax * s + ay * c))
    return out


def _segment_point_distance(a: tuple[float, float], b: tuple[float, float], p: tuple[float, float]) -> float:
    abx, aby = b[0] - a[0], b[1] - a[1]
    t = min(max(((p[0] - a[0]) * abx + (p[1] - a[1]) * aby) / (abx * abx + aby * aby), 0.0), 1.0)
    dx, dy = a[0] + t * abx - p[0], a[1] + t * aby - p[1]
    return math.sqrt(dx * dx + dy * dy)


def _rects_overlap(a: Rect, b: Rect, eps: float) -> bool:
    """Separating-axis test; projections must overlap by more than eps on every axis (in plain
    floats: four 2-vectors' dot products, where numpy's calls cost more than the arithmetic)."""
    dx, dy = b.cx - a.cx, b.cy - a.cy
    ca, sa = math.cos(a.yaw), math.sin(a.yaw)
    cb, sb = math.cos(b.yaw), math.sin(b.yaw)
    ax, ay, bx, by = (ca, sa), (-sa, ca), (cb, sb), (-sb, cb)
    for u, v in (ax, ay, bx, by):
        ra = a.hx * abs(ax[0] * u + ax[1] * v) + a.hy * abs(ay[0] * u + ay[1] * v)
        rb = b.hx * abs(bx[0] * u + bx[1] * v) + b.hy * abs(by[0] * u + by[1] * v)
        if abs(dx * u + dy * v) >= ra + rb - eps:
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
    ca, cb = _corner_points(a), _corner_points(b)
    for corners, other in ((ca, cb), (cb, ca)):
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
