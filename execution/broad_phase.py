"""A compiled proof that a configuration collides with nothing: the cheap half of a collision
check, before the planning world's exact one.

Why: of the 10 µs a compiled collision check took, about 9 were spent before any pair was
judged (forward kinematics, every geometry's placement, the naive broad phase's bounding boxes
of the arm's convex hulls and their pairwise tests), and most configurations a motion plan asks
about are free. Here each geometry is bounded by its local box (coal's, so it holds the whole
shape), the arm's joints are posed by the same joint placements Pinocchio uses, and a pair is
out of reach when the two boxes' world-aligned bounds, the moving one's grown by the pair's
threshold, do not overlap, or, failing that, when the two boxes, the moving one grown by the
threshold, are apart along one of their fifteen separating axes. A configuration every checked
pair of which is out of reach is free under any exact test of those pairs with those
thresholds; one with a pair in reach is handed to the exact check, so the answers are the exact
check's to the last configuration.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# the bound's slack on every threshold (m): more than coal's GJK tolerance (1e-6) and the
# boxes' rounding, so a pair the exact test calls in collision is never out of reach here
SLACK = 1e-5


@numba.njit(cache=True)
def _frames(q, placements, out):  # pragma: no cover - compiled
    """World pose (4 x 4) of the universe and of each arm joint's frame at q, into out (8, 4,
    4): joint j's frame is its parent's times its placement times a turn about its z axis
    (every Panda joint is a revolute about z in Pinocchio's model)."""
    out[0] = 0.0
    for i in range(4):
        out[0, i, i] = 1.0
    for j in range(7):
        a, p = out[j], placements[j]
        c, s = math.cos(q[j]), math.sin(q[j])
        for r in range(3):
            t0 = a[r, 0] * p[0, 0] + a[r, 1] * p[1, 0] + a[r, 2] * p[2, 0]
            t1 = a[r, 0] * p[0, 1] + a[r, 1] * p[1, 1] + a[r, 2] * p[2, 1]
            out[j + 1, r, 0] = c * t0 + s * t1
            out[j + 1, r, 1] = -s * t0 + c * t1
            out[j + 1, r, 2] = a[r, 0] * p[0, 2] + a[r, 1] * p[1, 2] + a[r, 2] * p[2, 2]
            out[j + 1, r, 3] = a[r, 0] * p[0, 3] + a[r, 1] * p[1, 3] + a[r, 2] * p[2, 3] + a[r, 3]
        out[j + 1, 3, 0] = 0.0
        out[j + 1, 3, 1] = 0.0
        out[j + 1, 3, 2] = 0.0
        out[j + 1, 3, 3] = 1.0


@numba.njit(cache=True)
def _boxes(frames, anchor, local, centre, geoms, rot, pos):  # pragma: no cover - compiled
    """Each listed geometry's box in the world: its axes (rot) and centre (pos), from the joint
    frame it is anchored to and its fixed pose in that frame (local)."""
    for g in geoms:
        f, m = frames[anchor[g]], local[g]
        for r in range(3):
            for col in range(3):
                rot[g, r, col] = f[r, 0] * m[0, col] + f[r, 1] * m[1, col] + f[r, 2] * m[2, col]
        for r in range(3):
            t = f[r, 0] * m[0, 3] + f[r, 1] * m[1, 3] + f[r, 2] * m[2, 3] + f[r, 3]
            pos[g, r] = t + rot[g, r, 0] * centre[g, 0] + rot[g, r, 1] * centre[g, 1] + rot[g, r, 2] * centre[g, 2]


@numba.njit(cache=True)
def _apart(a, b, grow, rot, pos, half, m, am, t) -> bool:  # pragma: no cover - compiled
    """Whether box a grown by `grow` on every side and box b are separated along one of the 15
    axes of the separating-axis test (their 3 + 3 face normals and the 9 cross products); m,
    am and t are workspace (b's axes in a's frame, their magnitudes, the centres' offset)."""
    d0, d1, d2 = pos[b, 0] - pos[a, 0], pos[b, 1] - pos[a, 1], pos[b, 2] - pos[a, 2]
    for i in range(3):
        t[i] = rot[a, 0, i] * d0 + rot[a, 1, i] * d1 + rot[a, 2, i] * d2
        for j in range(3):
            m[i, j] = rot[a, 0, i] * rot[b, 0, j] + rot[a, 1, i] * rot[b, 1, j] + rot[a, 2, i] * rot[b, 2, j]
            am[i, j] = abs(m[i, j]) + 1e-12
    ea0, ea1, ea2 = half[a, 0] + grow, half[a, 1] + grow, half[a, 2] + grow
    eb0, eb1, eb2 = half[b, 0], half[b, 1], half[b, 2]
    if abs(t[0]) > ea0 + eb0 * am[0, 0] + eb1 * am[0, 1] + eb2 * am[0, 2]:
        return True
    if abs(t[1]) > ea1 + eb0 * am[1, 0] + eb1 * am[1, 1] + eb2 * am[1, 2]:
        return True
    if abs(t[2]) > ea2 + eb0 * am[2, 0] + eb1 * am[2, 1] + eb2 * am[2, 2]:
        return True
    for j in range(3):
        proj = t[0] * m[0, j] + t[1] * m[1, j] + t[2] * m[2, j]
        eb = eb0 if j == 0 else (eb1 if j == 1 else eb2)
        if abs(proj) > ea0 * am[0, j] + ea1 * am[1, j] + ea2 * am[2, j] + eb:
            return True
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        e1 = ea0 if i1 == 0 else (ea1 if i1 == 1 else ea2)
        e2 = ea0 if i2 == 0 else (ea1 if i2 == 1 else ea2)
        for j in range(3):
            j1, j2 = (j + 1) % 3, (j + 2) % 3
            f1 = eb0 if j1 == 0 else (eb1 if j1 == 1 else eb2)
            f2 = eb0 if j2 == 0 else (eb1 if j2 == 1 else eb2)
            ra = e1 * am[i2, j] + e2 * am[i1, j]
            rb = f1 * am[i, j2] + f2 * am[i, j1]
            if abs(t[i2] * m[i1, j] - t[i1] * m[i2, j]) > ra + rb:
                return True
    return False


@numba.njit(cache=True)
def _first_in_reach(
    qs, start, placements, anchor, local, centre, half, moving, rot, pos, lo, hi, pairs, grow
):  # pragma: no cover - compiled
    """`first_in_reach` on the unpacked arrays. rot, pos, lo and hi hold every shape's box
    (axes, centre, world-aligned bounds) as it stands; the moving shapes' rows are overwritten
    per configuration."""
    n = qs.shape[0]
    frames = np.empty((8, 4, 4))
    m, am, t = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
    for row in range(start, n):
        _frames(qs[row], placements, frames)
        _boxes(frames, anchor, local, centre, moving, rot, pos)
        for g in moving:
            for i in range(3):
                e = abs(rot[g, i, 0]) * half[g, 0] + abs(rot[g, i, 1]) * half[g, 1] + abs(rot[g, i, 2]) * half[g, 2]
                lo[g, i] = pos[g, i] - e
                hi[g, i] = pos[g, i] + e
        for k in range(pairs.shape[0]):
            # the two boxes' world-aligned bounds, the first's grown by the threshold, written
            # out here: a call per pair with a dozen arrays costs more than the test (they are
            # tighter than a sphere round the box, and cut the separating-axis tests by a third)
            a, b = pairs[k, 0], pairs[k, 1]
            g = grow[k]
            if (
                lo[a, 0] - g <= hi[b, 0]
                and lo[b, 0] <= hi[a, 0] + g
                and lo[a, 1] - g <= hi[b, 1]
                and lo[b, 1] <= hi[a, 1] + g
                and lo[a, 2] - g <= hi[b, 2]
                and lo[b, 2] <= hi[a, 2] + g
                and not _apart(a, b, g, rot, pos, half, m, am, t)
            ):
                return row
    return n


@numba.njit(cache=True)
def first_in_reach(qs, start, floats, ints):  # pragma: no cover - compiled
    """The first row of qs from `start` on at which some pair may be within its threshold (the
    row count when there is none): every row before it is proven free of every pair listed.
    One row at a time, so that a segment blocked early costs no bound of the rows after it.

    The world comes packed in two arrays (`Packed`): numba checks each array argument's type
    at every call, which for a dozen cost more than a few rows' tests."""
    g, k, nm = ints[0], ints[1], ints[2]
    anchor = ints[3 : 3 + g]
    moving = ints[3 + g : 3 + g + nm]
    pairs = ints[3 + g + nm : 3 + g + nm + 2 * k].reshape((k, 2))
    sizes = (7 * 16, 16 * g, 3 * g, 3 * g, 9 * g, 3 * g, 3 * g, 3 * g)
    at = [0]
    for size in sizes:
        at.append(at[-1] + size)
    placements = floats[at[0] : at[1]].reshape((7, 4, 4))
    local = floats[at[1] : at[2]].reshape((g, 4, 4))
    centre = floats[at[2] : at[3]].reshape((g, 3))
    half = floats[at[3] : at[4]].reshape((g, 3))
    rot = floats[at[4] : at[5]].reshape((g, 3, 3))
    pos = floats[at[5] : at[6]].reshape((g, 3))
    lo = floats[at[6] : at[7]].reshape((g, 3))
    hi = floats[at[7] : at[8]].reshape((g, 3))
    grow = floats[at[8] : at[8] + k]
    return _first_in_reach(qs, start, placements, anchor, local, centre, half, moving, rot, pos, lo, hi, pairs, grow)


class WorldBoxes:
    """The geometry of one planning world as `first_in_reach` takes it: each shape's local box,
    the joint each moving one is anchored to, the arm's joint placements, and the shapes' boxes
    as the world last synced them."""

    def __init__(self, model, geom, robot_geoms: int):
        objects = geom.geometryObjects
        n = len(objects)
        self.centre, self.half = np.zeros((n, 3)), np.zeros((n, 3))
        for g, obj in enumerate(objects):
            obj.geometry.computeLocalAABB()
            box = obj.geometry.aabb_local
            lo, hi = np.array(box.min_), np.array(box.max_)
            self.centre[g], self.half[g] = 0.5 * (lo + hi), 0.5 * (hi - lo)
        parent = np.array([obj.parentJoint for obj in objects], dtype=np.int64)
        # the fingers' joints hang from joint 7 and stand still within one checker's queries
        self.anchor = np.minimum(parent, 7)
        self.on_fingers = [g for g in range(n) if parent[g] > 7]
        kinds = {model.joints[j].shortname() for j in range(1, 8)}
        if kinds != {"JointModelRZ"}:  # `_frames` turns every arm joint about its z axis
            raise ValueError(f"the box bound needs seven revolute joints about z, the robot model has {sorted(kinds)}")
        self.placements = np.array([model.jointPlacements[j].homogeneous for j in range(1, 8)])
        # the robot's shapes' placements on their joints, which never change (the fingers' are
        # on their own joints, whose values each checker fixes)
        self.parent = parent
        self.robot_placement = {g: objects[g].placement for g in range(n) if parent[g] > 0 and g < robot_geoms}
        self.robot_local = np.zeros((n, 4, 4))
        for g, at in self.robot_placement.items():
            self.robot_local[g] = at.homogeneous
        self._standing: tuple[int, np.ndarray] | None = None

    def standing(self, geom, version: int) -> np.ndarray:
        """Every shape's box where its placement stands it, for the world's pose `version`:
        axes, centre, world-aligned bounds, flat, as `Packed` lays them out (the moving shapes'
        are overwritten per configuration)."""
        if self._standing is None or self._standing[0] != version:
            placements = np.array([obj.placement.homogeneous for obj in geom.geometryObjects])
            self._standing = (version, standing_boxes(placements, self.centre, self.half))
        return self._standing[1]


def standing_boxes(placements: np.ndarray, centre: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Boxes (local centre, half extents) placed by 4 x 4 poses, flat as `Packed` lays them
    out: every axis matrix, then every centre, then the world-aligned lower and upper bounds."""
    rot = placements[:, :3, :3]
    pos = placements[:, :3, 3] + np.einsum("gij,gj->gi", rot, centre)
    reach = np.einsum("gij,gj->gi", np.abs(rot), half)
    return np.concatenate([rot.ravel(), pos.ravel(), (pos - reach).ravel(), (pos + reach).ravel()])


class Packed:
    """One checker's bound in `first_in_reach`'s two arrays; the standing shapes' boxes are
    rewritten in place when the world has moved something since (`refresh`)."""

    def __init__(self, boxes: WorldBoxes, local: np.ndarray, pairs: np.ndarray, grow: np.ndarray, moving: np.ndarray):
        g, k = len(boxes.anchor), len(pairs)
        self.ints = np.concatenate(([g, k, len(moving)], boxes.anchor, moving, pairs.ravel())).astype(np.int64)
        parts = [boxes.placements.ravel(), local.ravel(), boxes.centre.ravel(), boxes.half.ravel()]
        self._at = sum(len(p) for p in parts)  # where the standing boxes start
        self._size = 18 * g
        self.floats = np.concatenate([*parts, np.zeros(self._size), grow])
        self.version: int | None = None

    def refresh(self, standing: np.ndarray, version: int) -> None:
        self.floats[self._at : self._at + self._size] = standing
        self.version = version


def compile_kernels() -> None:
    """Compiles the kernel (or loads it from numba's on-disk cache) on a one-shape world."""
    ints = np.array([1, 1, 1, 1, 0, 0, 0], dtype=np.int64)
    eye4, eye3 = np.eye(4).ravel(), np.eye(3).ravel()
    floats = np.concatenate((np.tile(eye4, 8), np.zeros(3), np.ones(3), eye3, np.zeros(9), np.zeros(1)))
    first_in_reach(np.zeros((1, 7)), 0, floats, ints)
