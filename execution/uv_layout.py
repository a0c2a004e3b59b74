"""Where each part of an object's surface lies on the image it wears, and the OBJ mesh that says so.

The image is laid out like a carton's die-cut net, in metres of surface: the side faces in a
row around the object (left to right as one walks round it with the object on the left, the
face towards the robot, -y, first for a box and in the middle for a cylinder, whose seam is at
the back), the top face above and the bottom face below the first side face. So a band drawn
across the image runs round the object without a break, and a pixel covers the same surface
everywhere. What the net leaves over (`spare`) is worn by no face; a cup's handle takes its one
colour from the spare's middle. Image x runs right, image y down (row 0 is the image's top, OBJ's
v = 1).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from shelfpick.scene import SceneObject

Rect = tuple[float, float, float, float]  # x, y of the top-left corner, width, height [m on the image]


@dataclass(frozen=True)
class Net:
    """An object's image layout: its size and the rectangle of each face, in metres."""

    width: float
    height: float
    faces: dict[str, Rect]  # box: front right back left top bottom; cylinder: side top bottom
    sides: tuple[str, ...]  # the faces of the band round the object, in order
    spare: Rect

    def pixels(self, rect: Rect, shape: tuple[int, int]) -> tuple[int, int, int, int]:
        """A rectangle in pixel rows and columns (r0, r1, c0, c1) of an image of `shape`."""
        h, w = shape
        x, y, rw, rh = rect
        c0, c1 = round(x / self.width * w), round((x + rw) / self.width * w)
        r0, r1 = round(y / self.height * h), round((y + rh) / self.height * h)
        return r0, max(r1, r0 + 1), c0, max(c1, c0 + 1)


def box_net(a: float, b: float, h: float) -> Net:
    faces = {
        "top": (0.0, 0.0, a, b),
        "front": (0.0, b, a, h),
        "right": (a, b, b, h),
        "back": (a + b, b, a, h),
        "left": (2 * a + b, b, b, h),
        "bottom": (0.0, b + h, a, b),
    }
    return Net(2 * a + 2 * b, h + 2 * b, faces, ("front", "right", "back", "left"), (a, 0.0, a + 2 * b, b))


def round_net(r: float, h: float) -> Net:
    """A cylinder's or cup body's: the side band 2πr long, the two lids as squares of side 2r."""
    u = 2 * math.pi * r
    faces = {"top": (0.0, 0.0, 2 * r, 2 * r), "side": (0.0, 2 * r, u, h), "bottom": (0.0, 2 * r + h, 2 * r, 2 * r)}
    return Net(u, h + 4 * r, faces, ("side",), (2 * r, 0.0, u - 2 * r, 2 * r))


def net_of(obj: SceneObject) -> Net:
    if obj.shape == "box":
        assert obj.size is not None
        return box_net(*obj.size)
    assert obj.radius is not None and obj.height is not None
    return round_net(obj.radius, obj.height)


class _Obj:
    """An OBJ mesh being written: every face its own vertices, so normals and UVs stay per face."""

    def __init__(self, net: Net):
        self.net = net
        self.v: list[str] = []
        self.vt: list[str] = []
        self.vn: list[str] = []
        self.f: list[str] = []

    def vertex(self, p, image_xy, normal) -> int:
        self.v.append("v {:.6f} {:.6f} {:.6f}".format(*p))
        u, v = image_xy[0] / self.net.width, 1.0 - image_xy[1] / self.net.height
        self.vt.append(f"vt {u:.6f} {v:.6f}")
        self.vn.append("vn {:.6f} {:.6f} {:.6f}".format(*normal))
        return len(self.v)

    def polygon(self, points, to_image: Callable[[np.ndarray], tuple[float, float]], normal) -> None:
        """A convex polygon, its corners anticlockwise seen from outside, as a triangle fan."""
        ids = [self.vertex(p, to_image(np.asarray(p)), normal) for p in points]
        for i in range(1, len(ids) - 1):
            self.f.append(
                f"f {ids[0]}/{ids[0]}/{ids[0]} {ids[i]}/{ids[i]}/{ids[i]} {ids[i + 1]}/{ids[i + 1]}/{ids[i + 1]}"
            )

    def text(self) -> str:
        return "\n".join([*self.v, *self.vt, *self.vn, *self.f]) + "\n"


def _box_faces(mesh: _Obj, half, centre=(0.0, 0.0, 0.0), image: Callable | None = None) -> None:
    """A box's six faces. `image`: face name and local point → image position; None puts the
    net's faces where `box_net` lays them out."""
    hx, hy, hz = half
    cx, cy, cz = centre
    n = mesh.net

    def corners(axis: int, sign: float):
        # the four corners of the face normal to `axis` on side `sign`, anticlockwise from outside
        quad = {
            (0, 1): [(1, -1, -1), (1, 1, -1), (1, 1, 1), (1, -1, 1)],
            (0, -1): [(-1, 1, -1), (-1, -1, -1), (-1, -1, 1), (-1, 1, 1)],
            (1, 1): [(1, 1, -1), (-1, 1, -1), (-1, 1, 1), (1, 1, 1)],
            (1, -1): [(-1, -1, -1), (1, -1, -1), (1, -1, 1), (-1, -1, 1)],
            (2, 1): [(-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)],
            (2, -1): [(-1, 1, -1), (1, 1, -1), (1, -1, -1), (-1, -1, -1)],
        }[(axis, int(sign))]
        return [(cx + sx * hx, cy + sy * hy, cz + sz * hz) for sx, sy, sz in quad]

    def net_image(face: str, p: np.ndarray) -> tuple[float, float]:
        x, y, z = p[0] - cx, p[1] - cy, p[2] - cz
        fx, fy, _, _ = n.faces[face]
        side_y = fy + (hz - z)
        return {
            "front": lambda: (fx + x + hx, side_y),
            "right": lambda: (fx + y + hy, side_y),
            "back": lambda: (fx + hx - x, side_y),
            "left": lambda: (fx + hy - y, side_y),
            "top": lambda: (fx + x + hx, fy + hy - y),
            "bottom": lambda: (fx + x + hx, fy + y + hy),
        }[face]()

    where = image or net_image
    for face, axis, sign in (
        ("front", 1, -1),
        ("right", 0, 1),
        ("back", 1, 1),
        ("left", 0, -1),
        ("top", 2, 1),
        ("bottom", 2, -1),
    ):
        normal = [0.0, 0.0, 0.0]
        normal[axis] = sign
        mesh.polygon(corners(axis, sign), functools.partial(where, face), normal)


def box_obj(a: float, b: float, h: float) -> str:
    mesh = _Obj(box_net(a, b, h))
    _box_faces(mesh, (a / 2, b / 2, h / 2))
    return mesh.text()


def _round_body(mesh: _Obj, r: float, h: float, segments: int) -> None:
    n = mesh.net
    side_x, side_y, u, _ = n.faces["side"]
    top_x, top_y, _, _ = n.faces["top"]
    bot_x, bot_y, _, _ = n.faces["bottom"]
    # the seam at the back (+y): walking round anticlockwise seen from above, the front comes halfway
    angles = [math.pi / 2 + 2 * math.pi * k / segments for k in range(segments + 1)]
    for k in range(segments):
        t0, t1 = angles[k], angles[k + 1]
        x0, x1 = side_x + u * k / segments, side_x + u * (k + 1) / segments
        c0, s0, c1, s1 = math.cos(t0), math.sin(t0), math.cos(t1), math.sin(t1)
        quad = [
            ((r * c0, r * s0, -h / 2), (x0, side_y + h), (c0, s0, 0.0)),
            ((r * c1, r * s1, -h / 2), (x1, side_y + h), (c1, s1, 0.0)),
            ((r * c1, r * s1, h / 2), (x1, side_y), (c1, s1, 0.0)),
            ((r * c0, r * s0, h / 2), (x0, side_y), (c0, s0, 0.0)),
        ]
        ids = [mesh.vertex(p, xy, nv) for p, xy, nv in quad]
        mesh.f.append("f {0}/{0}/{0} {1}/{1}/{1} {2}/{2}/{2}".format(ids[0], ids[1], ids[2]))
        mesh.f.append("f {0}/{0}/{0} {1}/{1}/{1} {2}/{2}/{2}".format(ids[0], ids[2], ids[3]))
    ring = [(r * math.cos(t), r * math.sin(t)) for t in angles[:-1]]
    mesh.polygon([(x, y, h / 2) for x, y in ring], lambda p: (top_x + r + p[0], top_y + r - p[1]), (0.0, 0.0, 1.0))
    mesh.polygon(
        [(x, y, -h / 2) for x, y in reversed(ring)], lambda p: (bot_x + r + p[0], bot_y + r + p[1]), (0.0, 0.0, -1.0)
    )


def cylinder_obj(r: float, h: float, segments: int) -> str:
    mesh = _Obj(round_net(r, h))
    _round_body(mesh, r, h, segments)
    return mesh.text()


def spare_point(net: Net) -> tuple[float, float]:
    x, y, w, h = net.spare
    return x + w / 2, y + h / 2


def cup_obj(r: float, h: float, handle_half, handle_pos, segments: int) -> str:
    """The body wears the image like a cylinder; the handle one colour, the spare's middle."""
    mesh = _Obj(round_net(r, h))
    _round_body(mesh, r, h, segments)
    spare = spare_point(mesh.net)
    _box_faces(mesh, handle_half, handle_pos, image=lambda face, p: spare)
    return mesh.text()


def obj_text(obj: SceneObject, segments: int, handle_half=None, handle_pos=None) -> str:
    """The OBJ mesh of `obj`'s visual, in metres about its centre (the body's frame)."""
    if obj.shape == "box":
        assert obj.size is not None
        return box_obj(*obj.size)
    assert obj.radius is not None and obj.height is not None
    if obj.shape == "cylinder":
        return cylinder_obj(obj.radius, obj.height, segments)
    return cup_obj(obj.radius, obj.height, handle_half, handle_pos, segments)
