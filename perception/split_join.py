"""One object that the network's centre votes split into two instances of one view, joined
back into one.

Why: a long box seen obliquely past an occluder (on the printed benchmark, N = 8, scene seed
3026431988: a 112 × 49 mm box 61 % visible) has its pixels' votes pile up into two peaks a few
centimetres apart along its long side. Each peak becomes an instance; the fit of either part
measures a short box (51 × 36 mm for the front part there, 3.8 cm off the true centre, the back
part a fit 12.8 mm RMS off its own points), and neither is the object: two detections matching
nothing and an object missed.

Two instances are one object split when all three hold:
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


def _touch(a: np.ndarray, b: np.ndarray, gap: float) -> bool:
    if not len(a) or not len(b):
        return False
    d = cKDTree(a).query(b, k=1, distance_upper_bound=gap)[0]
    return bool(np.isfinite(d).any())


def join_split(
    objects: list, fitted: list[tuple | None], refit: Callable[[Any], tuple | None], gap: float
) -> tuple[list, list[tuple | None]]:
    """`objects` (one view's LearnedObjects) with every pair that is one object split (see the
    module) joined, and their fits: `fitted[i]` is (ShapeFit, points N×3) of objects[i] or None
    when it could not be fitted, `refit` fits an object the same way. The joined instance keeps
    the larger part's network pose and class (its votes were the object's majority) and takes
    both parts' pixels. `gap` 0: nothing is joined."""
    objects, fitted = list(objects), list(fitted)
    if gap <= 0:
        return objects, fitted
    joined = True
    while joined:
        joined = False
        for i in range(len(objects)):
            for j in range(i + 1, len(objects)):
                a, b = objects[i], objects[j]
                fa, fb = fitted[i], fitted[j]
                if fa is None or fb is None:
                    continue
                if not (centre_inside(a, b.x, b.y) or centre_inside(b, a.x, a.y)):
                    continue
                if not _touch(fa[1], fb[1], gap):
                    continue
                big = a if len(a.pixels) >= len(b.pixels) else b
                union = dataclasses.replace(big, pixels=np.concatenate([a.pixels, b.pixels]))
                fu = refit(union)
                if fu is None or fu[0].residual > max(fa[0].residual, fb[0].residual):
                    continue
                objects[i], fitted[i] = union, fu
                del objects[j], fitted[j]
                joined = True
                break
            if joined:
                break
    return objects, fitted
