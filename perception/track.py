"""Objects followed from look to look: each new perception of an object that has not moved is
averaged with the earlier ones.

Why: an online planner perceives again before every removal, and an object nobody touched
stands where it stood. Planning on the latest look alone throws the earlier ones away, so
one bad look (a 3 σ draw, a frame where the object was half hidden) decides the grasp. The
estimate here is the inverse-variance mean of every look of the object since it last moved,
per coordinate, with each look's own `pose_sigma` as its weight.

An object counts as the same one when it has the same shape and its new position lies within
`gate_k` σ of the track (σ of the difference: the track's and the look's together). A look
outside the gate starts the track again, which is how an object the arm bumped is followed.
Objects stand at least the sum of their radii apart, far more than the gate, so a removed
object's track is never taken over by a neighbour; it is simply not seen again.

The σ handed to the planner stays the latest look's: the looks of a real camera are not
independent (the same view, the same occlusions), so a σ shrunk by √m would claim more than
is known. Only the estimate moves.

An object nobody touched does not change its shape either. A look that reads a different shape
within the gate of a track is the same object read worse or better: the shape that was seen
better stands, judged by the extent σ (`_unseen`): a box whose far side was never seen carries
the prior's σ on that extent, a cylinder fitted to its whole front a millimetre's. So a
cylinder read as a box once a neighbour's removal leaves it only a sliver stays a cylinder,
while a box first guessed from a sliver becomes the cylinder a clear view shows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shelfpick.errors import PerceptionError
from shelfpick.scene import Scene, SceneObject


@dataclass(frozen=True)
class Track:
    obj: SceneObject  # the fused estimate (its id and σ as the latest look gave them)
    var: tuple[float, ...]  # variance of each fused coordinate: x, y, yaw, extents
    looks: int


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _aligned(track: SceneObject, look: SceneObject) -> SceneObject:
    """The look with its yaw within a symmetry period of the track's (a box turned a quarter turn
    with its sides swapped is the same box), so that yaws and sides average as numbers."""
    if look.shape == "cylinder":
        return look.moved(yaw=track.yaw)
    if look.shape == "cup":
        return look.moved(yaw=track.yaw + _wrap(look.yaw - track.yaw))
    turns = round((look.yaw - track.yaw) / (math.pi / 2))
    yaw = look.yaw - turns * math.pi / 2
    if turns % 2:
        a, b, h = look.size
        return look.moved(yaw=yaw, size=(b, a, h))
    return look.moved(yaw=yaw)


def _values(o: SceneObject) -> list[float]:
    extents = [o.size[0], o.size[1]] if o.shape == "box" else [2 * o.radius]
    return [o.x, o.y, o.yaw] + extents


def _variances(o: SceneObject) -> list[float]:
    s = o.pose_sigma
    extents = [s.extent[0] ** 2, s.extent[1] ** 2] if o.shape == "box" else [s.extent[0] ** 2]
    return [s.x**2, s.y**2, s.yaw**2] + extents


def _with_values(o: SceneObject, v: list[float]) -> SceneObject:
    if o.shape == "box":
        return o.moved(x=v[0], y=v[1], yaw=v[2], size=(v[3], v[4], o.size[2]))
    return o.moved(x=v[0], y=v[1], yaw=v[2], radius=v[3] / 2)


def _fused(track: Track, look: SceneObject) -> Track:
    look = _aligned(track.obj, look)
    old, new = _values(track.obj), _values(look)
    var_new = _variances(look)
    out_v, out_var = [], []
    for a, va, b, vb in zip(old, track.var, new, var_new):
        if va <= 0 or vb <= 0:
            # a coordinate some look knows exactly (or knows nothing of) takes the latest look
            out_v.append(b)
            out_var.append(vb)
            continue
        w = 1 / va + 1 / vb
        out_v.append((a / va + b / vb) / w)
        out_var.append(1 / w)
    return Track(_with_values(look, out_v), tuple(out_var), track.looks + 1)


def _gap_sigmas(track: Track, look: SceneObject) -> float:
    """The look's distance from the track in σ of their difference (Mahalanobis, x and y apart)."""
    s = look.pose_sigma
    m2 = 0.0
    for d, var in ((look.x - track.obj.x, track.var[0] + s.x**2), (look.y - track.obj.y, track.var[1] + s.y**2)):
        if var > 0:
            m2 += d * d / var
        elif d != 0:
            return math.inf
    return math.sqrt(m2)


class LookTracker:
    """The fused belief over an online episode's looks."""

    def __init__(self, gate_k: float, settle=None):
        """`settle(objects) -> objects` makes a fused layout valid again (averages of valid
        layouts may overlap by a hair); when it cannot, the look is kept as it is."""
        if gate_k <= 0:
            raise ValueError(f"the tracking gate must be a positive number of σ, not {gate_k}")
        self.gate_k = gate_k
        self.settle = settle
        self.tracks: list[Track] = []

    def update(self, look: Scene) -> Scene:
        """The look with every object that stayed put replaced by its fused estimate; objects
        whose perception gave no σ pass through as seen."""
        pairs = []
        for i, o in enumerate(look.objects):
            if o.pose_sigma is None:
                continue
            for j, t in enumerate(self.tracks):
                if t.obj.shape == o.shape:
                    gap = _gap_sigmas(t, o)
                    if gap <= self.gate_k:
                        pairs.append((gap, i, j))
        match = _nearest_first(pairs)
        kept = self._shapes_kept(look, set(match), set(match.values()))
        tracks, objects = [], []
        for i, o in enumerate(look.objects):
            if o.pose_sigma is None:
                objects.append(o)
                continue
            if i in kept:
                t = self.tracks[kept[i]]
            elif i in match:
                t = _fused(self.tracks[match[i]], o)
            else:
                t = Track(o, tuple(_variances(o)), 1)
            sigma = t.obj.pose_sigma if i in kept else o.pose_sigma
            fused = t.obj.moved(id=o.id, pose_sigma=sigma, color=o.color)
            tracks.append(Track(fused, t.var, t.looks))
            objects.append(fused)
        if self.settle is not None:
            try:
                objects = list(self.settle(objects))
            except PerceptionError:
                objects = list(look.objects)
        self.tracks = tracks
        return Scene(look.workspace, look.robot_base, look.target, tuple(objects))

    def _shapes_kept(self, look: Scene, used_i: set[int], used_j: set[int]) -> dict[int, int]:
        """Look objects (index -> track index) that read a track's object as another shape and
        saw it worse than the track did: they stand as the track (module docstring). Nearest
        pairs first, each look and each track used once, as for the same shape."""
        pairs = []
        for i, o in enumerate(look.objects):
            if o.pose_sigma is None or i in used_i:
                continue
            for j, t in enumerate(self.tracks):
                if j in used_j or t.obj.shape == o.shape or t.obj.pose_sigma is None:
                    continue
                gap = _gap_sigmas(t, o)
                if gap <= self.gate_k and _unseen(t.obj) < _unseen(o):
                    pairs.append((gap, i, j))
        return _nearest_first(pairs)


def _nearest_first(pairs: list[tuple[float, int, int]]) -> dict[int, int]:
    """(gap, look index, track index) pairs matched nearest first, each look and each track
    used once: look index -> track index."""
    match: dict[int, int] = {}
    taken: set[int] = set()
    for _gap, i, j in sorted(pairs):
        if i not in match and j not in taken:
            match[i] = j
            taken.add(j)
    return match


def _unseen(o: SceneObject) -> float:
    """How much of the object's footprint its look left open: the larger extent σ."""
    return max(o.pose_sigma.extent) if o.pose_sigma is not None else math.inf
