"""Detections of one still scene from several views, merged into one list of objects.

Two detections are the same object when one centre lies inside the other's footprint core
(the largest disc the shape contains): solid objects cannot interpenetrate, so the centres of
two different objects are always farther apart than that, while two fits of one object differ
by the fitting error (millimetres). Of a matched pair the fit that saw more of the object wins
(its `visible_fraction`: the share of a box's perimeter or of a round wall the view covered),
the smaller pose_sigma breaking ties. Not the sigma first: a view that sees a box face-on pins
its front face down to a millimetre and says so, yet it measures the box's depth from a sliver
of its top, which the sigma of the front face does not show; the view that saw two faces does.
"""

from __future__ import annotations

import math

from shelfpick.config import FuseConfig
from shelfpick.perception.perceive import Detection, ViewDetections
from shelfpick.geometry import footprint, footprints_overlap
from shelfpick.scene import SceneObject


def core_radius(obj: SceneObject) -> float:
    """Radius of the largest disc about the centre inside the object's footprint."""
    if obj.shape == "box":
        return min(obj.size[0], obj.size[1]) / 2.0
    return obj.radius


def _quality(det: Detection, obj: SceneObject) -> tuple[float, float]:
    s = obj.pose_sigma
    return det.fit.visible_fraction, -(max(s.x, s.y) if s is not None else 0.0)


def _fragment(obj: SceneObject, found: list[SceneObject], fc: FuseConfig) -> bool:
    """The new fit reaches into an object already found by more than fit errors explain: it is
    a piece of that object (a sliver seen past an occluder), not an object of its own."""
    mine = footprint(obj)
    return any(footprints_overlap(mine, footprint(o), fc.fragment_overlap) for o in found)


def same_object(a: SceneObject, b: SceneObject) -> bool:
    return math.hypot(a.x - b.x, a.y - b.y) < max(core_radius(a), core_radius(b))


def fuse_views(views: list[ViewDetections], fc: FuseConfig) -> ViewDetections:
    """With one view, that view's detections unchanged. With several, a detection the image
    border cut off is left out (its amodal fit completes the wrong shape, often centimetres
    off, and would stand beside the object's full fit from another view), and an object only a
    later view shows must be covered at least `min_new_visible` (a sliver is more often a
    fragment of an object already found than a new one)."""
    if len(views) == 1:
        return views[0]
    detections, objects, rejected = [], [], []
    for k, view in enumerate(views):
        rejected += view.rejected
        for det, obj in zip(view.detections, view.objects):
            if det.truncated:
                rejected.append(f"view {k}: an instance cut off by the image border")
                continue
            match = next((i for i, o in enumerate(objects) if same_object(o, obj)), None)
            if match is None:
                if k > 0 and det.fit.visible_fraction < fc.min_new_visible and _fragment(obj, objects, fc):
                    rejected.append(f"view {k}: a sliver ({det.fit.visible_fraction:.2f} covered) of an object "
                                    "already found")
                    continue
                detections.append(det)
                objects.append(obj)
            elif _quality(det, obj) > _quality(detections[match], objects[match]):
                detections[match], objects[match] = det, obj
    return ViewDetections(detections, objects, rejected)
