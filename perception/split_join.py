"""One object that the network's centre votes split into two instances of one view, joined
back into one.

Why: a long box seen obliquely past an occluder (on the printed benchmark, N = 8, scene seed
3026431988: a 112 × 49 mm box 61 % visible) has its pixels' votes pile up into two peaks a few
centimetres apart along its long side. Each peak becomes an instance; the fit of either part
measures a short box (51 × 36 mm for the front part there, 3.8 cm off the true centre, the back
part a fit 12.8 mm RMS off its own points), and neither is the object: two detections matching
nothing and an object missed.

Two instances are one object split when all three hold (or, without the first, when the
union fits at most `gain` times the better part's RMS: see below):
- each instance's amodal box, as the network predicted it, takes in the other's centre (one
  centre inside the other's footprint): solids do not interpenetrate, so the centres of two
  different objects lie outside each other's footprints, while the two halves of a split object
  share its footprint;
- their points touch (nearest within `split_gap`): the surface runs on across the border, as
  it does on one object; a neighbour seen past an occluder stands apart in depth;
- the points of both, fitted together, fit one shape no worse than the worse of the two parts
  alone (RMS residual): one surface gives one good fit, two surfaces at different depths or
  angles do not.

On the printed benchmark the test pair joined fits 1.2 mm RMS (the parts 1.5 and 12.8 mm), its
centre 4 mm from the truth; touching pairs of different objects had centres outside each other's
footprints.

The network's footprints are guesses from the instance's own pixels, and a part too small to
show its object is guessed small: a box's top split from its walls (printed, N = 10, scene seed
3318178152: a 95 × 40 mm box 38 % visible, the walls and the top each taken for a 57 mm can,
their centres 38 mm apart) passes no footprint test. A union that fits better than either part
alone is the stronger sign: the points of two objects fitted as one leave the better part's
surface, which adds residual, while one object's walls and top are the faces of one box (there
1.0 mm RMS against 1.2 and 6.0 mm apart).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["centre_inside", "join_split"]


def centre_inside(obj, x: float, y: float) -> bool:
    """Whether (x, y) lies in the network's predicted footprint of `obj` (a LearnedObject: a box
    of its size at its yaw, a disc of its diameter for a round one)."""
    dx, dy = x - obj.x, y - obj.y
    if obj.shape == "box":
        c, s = math.cos(obj.yaw), math.sin(obj.yaw)
        return abs(dx * c + dy * s) <= 0.5 * obj.size[0] and abs(-dx * s + dy * c) <= 0.5 * obj.size[1]
    return math.hypot(dx, dy) <= 0.5 * obj.size[0]


def _touch(a: np.ndarray, b: np.ndarray, gap: float, trees: dict | None = None) -> bool:
    """Whether some point of `b` lies within `gap` of `a`'s. `trees`: search trees kept by the
    array's id, each with its array (held, so that no other array can take that id meanwhile),
    for a caller that asks of one array against many."""
    if not len(a) or not len(b):
        return False
    # two point sets whose bounds lie more than `gap` apart on some axis cannot touch: most pairs
    # of a view are that far apart, and the tree below costs a millisecond per pair
    if np.any(a.min(axis=0) - b.max(axis=0) > gap) or np.any(b.min(axis=0) - a.max(axis=0) > gap):
        return False
    kept = None if trees is None else trees.get(id(a))
    tree = kept[1] if kept is not None and kept[0] is a else cKDTree(a)
    if trees is not None:
        trees[id(a)] = (a, tree)
    d = tree.query(b, k=1, distance_upper_bound=gap)[0]
    return bool(np.isfinite(d).any())


def join_split(
    objects: list, fitted: list[tuple | None], refit: Callable[[Any], tuple | None], gap: float, gain: float = 0.0
) -> tuple[list, list[tuple | None]]:
    """`objects` (one view's LearnedObjects) with every pair that is one object split (see the
    module) joined, and their fits: `fitted[i]` is (ShapeFit, points N×3) of objects[i] or None
    when it could not be fitted, `refit` fits an object the same way. The joined instance keeps
    the larger part's network pose and class (its votes were the object's majority) and takes
    both parts' pixels. `gap` 0: nothing is joined. `gain`: a touching pair whose union fits at
    most `gain` times the better part's RMS joins whatever the footprints say (0: never)."""
    objects, fitted = list(objects), list(fitted)
    if gap <= 0:
        return objects, fitted
    trees: dict[int, tuple[np.ndarray, cKDTree]] = {}  # a fit's points and their tree, by the points' id
    joined = True
    while joined:
        joined = False
        for i in range(len(objects)):
            for j in range(i + 1, len(objects)):
                a, b = objects[i], objects[j]
                fa, fb = fitted[i], fitted[j]
                if fa is None or fb is None:
                    continue
                inside = centre_inside(a, b.x, b.y) or centre_inside(b, a.x, a.y)
                if not (inside or gain > 0) or not _touch(fa[1], fb[1], gap, trees):
                    continue
                big = a if len(a.pixels) >= len(b.pixels) else b
                union = dataclasses.replace(big, pixels=np.concatenate([a.pixels, b.pixels]))
                fu = refit(union)
                worse, better = sorted((fa[0].residual, fb[0].residual), reverse=True)
                if fu is None or fu[0].residual > (worse if inside else gain * better):
                    continue
                objects[i], fitted[i] = union, fu
                del objects[j], fitted[j]
                joined = True
                break
            if joined:
                break
    return objects, fitted
