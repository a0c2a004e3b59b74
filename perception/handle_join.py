"""A cup's handle that the network's centre votes split off as an instance of its own, joined
back to its cup.

Why: every pixel votes for its object's centre, and a handle's pixels stand 3-6 cm from the
cup's axis; their votes often fall short of it and pile up into a second peak (most often on
printed cups, on flat-coloured ones too).
The handle then becomes an instance alone, which costs twice. The cup's instance has no handle
left in it, so its fit finds none and its yaw is the network's guess (σ 60°); with two views
both guessing, fusion keeps either guess, and on the printed benchmark (N = 8, scene seeds
4278462566 and 366623957) it kept the one 19° and 12° off the true handle while the other view
had seen the handle. And the handle's instance is fitted as a sliver of a box whose hidden
part the prior completes 3 cm behind it: a detection matching nothing, or dropped by fusion.

A smaller instance is taken for a cup's handle when its points are where a handle can be: the
share `handle_share` of them within the handle's reach of the cup's axis (its radius plus
`handle_margin`, the reach the decoding already keeps for round instances), touching the cup
(its nearest point within `handle_attach` of the cup's: a handle is rooted in the wall, while a
part 2 cm off the wall is something else), no higher than the cup's top (by at most
`handle_attach`: a handle hangs below the rim, a taller neighbour seen past the cup shows above
it), and its pixels at most `handle_max_share` of the cup's (a handle is 2-3 cm of a 6-7 cm
wide body). The geometric fit then finds the handle in the joined points and measures the yaw
from them (round_fit.py).

Tried and left: asking the handle to reach in to the wall in the shelf plane and to hang a
centimetre above the cup's lowest points (a neighbour seen beside a cup shows down to the
board) instead of touching the cup's points. On the printed benchmark (N = 8) it lost the
handle of 4278462566's cup again: that instance held a strip of the wall with the handle, so it
spanned the cup's whole visible height. A handle seen just past the silhouette, where the wall
beside its root is at the sensor's grazing limit and gives no depth, may not be joined (on a
ray-cast cup seen so, its nearest wall point was 14 mm from the handle); its cup's yaw then
stays the network's guess with the unseen-handle σ.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial import cKDTree

from shelfpick.config import DetectorDecode

__all__ = ["is_handle_of", "join_handles", "may_have_handle"]

# the top of a point set: its highest points less the odd stray one
_EDGE_QUANTILE = 0.01


def is_handle_of(
    part: np.ndarray, cup: np.ndarray, centre: tuple[float, float], radius: float, dc: DetectorDecode
) -> bool:
    """Whether the points `part` (N×3, world) are the handle of the cup whose own points are
    `cup`, its axis at `centre` with `radius` (see the module for the tests)."""
    if not len(part) or not len(cup):
        return False
    rho = np.hypot(part[:, 0] - centre[0], part[:, 1] - centre[1])
    if float(np.mean(rho <= radius + dc.handle_margin)) < dc.handle_share:
        return False
    if np.quantile(part[:, 2], 1.0 - _EDGE_QUANTILE) > np.quantile(cup[:, 2], 1.0 - _EDGE_QUANTILE) + dc.handle_attach:
        return False
    gap = cKDTree(cup).query(part, k=1, distance_upper_bound=dc.handle_attach)[0]
    return bool(np.isfinite(gap).any())


def may_have_handle(obj, dc: DetectorDecode) -> bool:
    """Whether a LearnedObject can be a cup whose handle was split off: the network's cup, or a
    round object it gives at least `handle_cup_prob` of being a cup. The handle is what tells a
    cup from a can, so a cup whose handle's votes went elsewhere is often classed a cylinder
    (printed benchmark, N = 10, scene seed 1117146402: cylinder 0.49, cup 0.43, the handle an
    instance 5.6 cm off, fitted as a box that matched nothing)."""
    return obj.shape == "cup" or (obj.shape == "cylinder" and float(obj.probs[2]) >= dc.handle_cup_prob)


def join_handles(objects: list, points: list[np.ndarray], dc: DetectorDecode) -> tuple[list, list[np.ndarray]]:
    """`objects` (LearnedObjects, with their pixels' world `points`) with every instance that
    is a cup's handle (`is_handle_of`) joined to that cup (`may_have_handle`): its pixels and
    points added to the cup's, the instance itself gone. Cups are tried largest first; a joined cup keeps its
    class, centre, yaw and size (the network's, which the handle's votes did not reach)."""
    objects, points = list(objects), list(points)
    cups = sorted((i for i, o in enumerate(objects) if may_have_handle(o, dc)), key=lambda i: -len(objects[i].pixels))
    gone: set[int] = set()
    for c in cups:
        if c in gone:
            continue
        cup = objects[c]
        for k, part in enumerate(objects):
            if k == c or k in gone or len(part.pixels) > dc.handle_max_share * len(cup.pixels):
                continue
            if not is_handle_of(points[k], points[c], (cup.x, cup.y), 0.5 * cup.size[0], dc):
                continue
            objects[c] = cup = dataclasses.replace(cup, pixels=np.concatenate([cup.pixels, part.pixels]))
            points[c] = np.concatenate([points[c], points[k]])
            gone.add(k)
    keep = [i for i in range(len(objects)) if i not in gone]
    return [objects[i] for i in keep], [points[i] for i in keep]
