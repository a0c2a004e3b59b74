"""Detections of one still scene from several views, merged into one list of objects.

Two detections are the same object when one centre lies inside the other's footprint core
(the largest disc the shape contains): solid objects cannot interpenetrate, so the centres of
two different objects are always farther apart than that, while two fits of one object differ
by the fitting error (millimetres). Of a matched pair the fit that saw more of the object wins
(its `visible_fraction`: the share of a box's perimeter or of a round wall the view covered),
the smaller pose_sigma breaking ties. Not the sigma first: a view that sees a box face-on pins
its front face down to a millimetre and says so, yet it measures the box's depth from a sliver
of its top, which the sigma of the front face does not show; the view that saw two faces does.
Where one is a box that guessed an extent and the other a round fit, the round fit stands
(perception/class_vote.py): the two families' visible fractions do not compare.

Two box fits of one object whose axes agree (within `max_axis_gap_deg`, modulo a quarter turn)
are merged axis by axis instead: along an axis where the better fit only guessed the extent (its
σ there at least `guessed_extent_sigma`, as the prior's is) and the other measured it more
surely, the extent and the centre's coordinate along that axis come from the other. The two
tripods at the shelf's front corners each see a different side face, so each measures the
depth the other could only take from the prior; a fit kept whole keeps one of the guesses.
Measured extents are not traded for smaller sigmas: a sliver seen past an occluder gives a
tight σ on a span that is cut short. Where both fits measured an axis, the longer span stands
with its centre coordinate: occlusion, a far end seen obliquely and the silhouette's lost edge
pixels all shorten a span and nothing lengthens one (on 60 stored two-tripod frames, no
measured extent read more than 2 mm long, 45 % read more than 2 mm short). Of a cup and a cylinder fitted to one object, the cup is
kept: a handle one view saw is there, the other view just had it behind the body; of two cups,
the one whose view saw the handle gives the yaw (the other's is a guess); when neither did, the
yaw is halfway between the two guesses (`hidden_handle`).

A fit that completed a part it did not see (an extent guessed from the prior) whose seen points
lie on another object found is a fragment of that object, wherever the prior put its centre
(`enclosing`): on 30 photographed scenes of 8 objects, such phantoms stood 5-8 cm from the
object they were part of, too far for their footprints to overlap it.

A fit that saw no side of its object and guessed every extent (`unseen`) is left out first:
all of it but a few points came from the prior.

A fit the image border cut off is left out when another view's fit of the object saw more of
it; when the other view saw only a sliver (an object at one image's edge, half hidden from the
other tripod), the border fit is the better one and stands, merged as above.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from shelfpick.config import FuseConfig
from shelfpick.geometry import footprint, footprint_distance, footprints_overlap, points_distance
from shelfpick.perception.appearance import best_look, similarity
from shelfpick.perception.class_vote import class_vote
from shelfpick.perception.perceive import Detection, ViewDetections
from shelfpick.scene import PoseSigma, SceneObject


def core_radius(obj: SceneObject) -> float:
    """Radius of the largest disc about the centre inside the object's footprint."""
    if obj.shape == "box":
        return min(obj.size[0], obj.size[1]) / 2.0
    return obj.radius


def _quality(det: Detection, obj: SceneObject) -> tuple[float, float]:
    s = obj.pose_sigma
    return det.fit.visible_fraction, -(max(s.x, s.y) if s is not None else 0.0)


def measured_extents(obj: SceneObject, fc: FuseConfig) -> int:
    """How many of the fit's footprint extents it measured (σ under `guessed_extent_sigma`)."""
    s = obj.pose_sigma
    return sum(e < fc.guessed_extent_sigma for e in s.extent) if s is not None else 0


def _fuller(new: tuple[Detection, SceneObject], old: tuple[Detection, SceneObject], fc: FuseConfig) -> bool:
    """Whether `new` is the better of two fits of one object that stand centimetres apart: the
    one that measured more of its footprint's extents, then the one that saw more (`_quality`).

    Why extents first: such a pair is a fit completed wrongly and another, and what puts a
    completed centre centimetres off is an extent taken from the prior. A box seen through a
    gap may show a face whose both ends are hidden: its perimeter share is a quarter while
    both extents are guessed. On the printed benchmark (N = 8, scene seed 418966124) such a
    fit of a box 39 % visible stood 3.3 cm off, the other view's, which measured one side,
    1.4 cm off; the first was kept for its perimeter share."""
    a, b = measured_extents(new[1], fc), measured_extents(old[1], fc)
    return a > b if a != b else _quality(*new) > _quality(*old)


def _better(
    new: tuple[Detection, SceneObject], old: tuple[Detection, SceneObject], fc: FuseConfig, extents_first: bool = True
) -> bool:
    """Whether `new` stands over `old`, two fits of one object: the class vote where it has a
    say (a box that guessed an extent against a round fit, perception/class_vote.py), else the
    fuller fit (`_fuller`; with `extents_first` False, the one that saw more)."""
    vote = class_vote(new, old, fc)
    if vote is not None:
        return vote
    return _fuller(new, old, fc) if extents_first else _quality(*new) > _quality(*old)


def body_footprint(obj: SceneObject) -> list:
    """The footprint without a cup's handle: what the fragment test compares."""
    return footprint(obj)[:1] if obj.shape == "cup" else footprint(obj)


def _fragment(obj: SceneObject, found: list[SceneObject], fc: FuseConfig) -> int | None:
    """Index of an object already found that the new fit reaches into by more than fit errors
    explain (`fragment_overlap`), or None. Solid objects do not interpenetrate, so the two are
    fits of one object: a sliver of it seen past an occluder, or a fit that completed the
    hidden part wrongly and landed centimetres off. Between two fits that guessed no extent, cups
    count by their bodies: a handle is 8-12 mm wide, so one reaching 1 cm into a neighbour fitted
    whole was fitted wrongly (its direction guessed when hidden, or a neighbour's pixels taken
    for it; on a photographed scene such a handle made a fully seen cup and the can beside it
    one object, and the cup was lost). A fit that guessed an extent reaching into a cup's handle
    is still a fragment of the cup (the sliver of a cup completed with the prior, often)."""

    def prints(o: SceneObject) -> list:
        return footprint(o) if guessed(obj, fc) or guessed(o, fc) else body_footprint(o)

    return next(
        (i for i, o in enumerate(found) if footprints_overlap(prints(obj), prints(o), fc.fragment_overlap)), None
    )


def same_object(a: SceneObject, b: SceneObject) -> bool:
    return math.hypot(a.x - b.x, a.y - b.y) < max(core_radius(a), core_radius(b))


def same_look_nearby(da: Detection, a: SceneObject, db: Detection, b: SceneObject, fc: FuseConfig) -> bool:
    """Two fits that look alike (their colour histograms at least `same_look_min` similar, see
    appearance.py) whose footprints come within `same_look_gap`: one object, one of the fits
    completed wrongly (neighbours on a shelf are told apart by their looks too; the target must
    not be found twice). Histograms, not mean colours: a printed object's mean colour changes
    with the faces a view shows, the colours it is printed in do not.

    Unless both fits measured every extent (`guessed` neither) and neither's seen surface lies on
    the other's footprint (`on_footprint`): neither completed anything, so they are two objects
    wearing the same print, as a shelf of one product is. On 24 photographed scenes (prints
    drawn from 15 photos, so neighbours often share one), every merge of two fits that measured
    everything and whose surfaces lay apart joined two different objects, and lost one of them."""
    if not da.looks or not db.looks:
        return False
    if similarity(best_look(da.looks).histogram, best_look(db.looks).histogram) < fc.same_look_min:
        return False
    if footprint_distance(footprint(a), footprint(b)) >= fc.same_look_gap:
        return False
    if guessed(a, fc) or guessed(b, fc) or da.surface is None or db.surface is None:
        return True
    return on_footprint(da, b, fc) or on_footprint(db, a, fc)


def guessed(obj: SceneObject, fc: FuseConfig) -> bool:
    """Whether some footprint extent of the fit was guessed (its σ at least `guessed_extent_sigma`,
    as the prior's): the fit completed a part it did not see."""
    s = obj.pose_sigma
    return s is not None and max(s.extent, default=0.0) >= fc.guessed_extent_sigma


def on_footprint(det: Detection, obj: SceneObject, fc: FuseConfig) -> bool:
    """Whether the detection's seen surface lies on the object's footprint: `enclosed_share` of
    its points within `enclosed_tol` of it (False when the surface is not known)."""
    if det.surface is None:
        return False
    pts = det.surface[np.isfinite(det.surface).all(axis=1)]
    return (
        bool(len(pts)) and float(np.mean(points_distance(pts, footprint(obj)) <= fc.enclosed_tol)) >= fc.enclosed_share
    )


def _seen_by_both(kept: Detection, other: Detection) -> Detection:
    """The kept detection with the other's looks added: the target is named by the view that saw
    the object best, which need not be the view whose fit stood."""
    return dataclasses.replace(kept, looks=kept.looks + other.looks)


def merged_box(a: SceneObject, b: SceneObject, max_axis_gap: float, guessed: float) -> SceneObject | None:
    """The better fit `a` with the axes it guessed (extent σ ≥ `guessed`, m) taken from `b` where
    b measured them more surely, and the axes both measured from whichever read them longer, in
    a's axes (see the module); None when their axes disagree by more than `max_axis_gap` (rad)
    or either has no sigma."""
    sa, sb = a.pose_sigma, b.pose_sigma
    if sa is None or sb is None:
        return None
    quarter = 0.5 * math.pi
    turns = round((b.yaw - a.yaw) / quarter)
    gap = b.yaw - a.yaw - turns * quarter
    if abs(gap) > max_axis_gap:
        return None
    # b's extents and their sigmas along a's axes (a quarter turn swaps them)
    b_ext, b_sig = (b.size[:2], sb.extent) if turns % 2 == 0 else ((b.size[1], b.size[0]), sb.extent[::-1])
    yaw = a.yaw if sa.yaw <= sb.yaw else a.yaw + gap
    ext, sig, centre, sxy = [], [], np.zeros(2), 0.0
    for i, axis in enumerate((np.array([math.cos(yaw), math.sin(yaw)]), np.array([-math.sin(yaw), math.cos(yaw)]))):
        a_guessed, b_guessed = sa.extent[i] >= guessed, b_sig[i] >= guessed
        # two measured spans: the longer (a span is only ever cut short); else the surer one
        take_b = b_ext[i] > a.size[i] if not (a_guessed or b_guessed) else a_guessed and b_sig[i] < sa.extent[i]
        src, s = (b, sb) if take_b else (a, sa)
        ext.append(b_ext[i] if take_b else a.size[i])
        sig.append(b_sig[i] if take_b else sa.extent[i])
        centre += (np.array([src.x, src.y]) @ axis) * axis
        sxy = max(sxy, s.x, s.y)
    sigma = PoseSigma(sxy, sxy, min(sa.yaw, sb.yaw), (sig[0], sig[1]))
    return a.moved(x=float(centre[0]), y=float(centre[1]), yaw=yaw, size=(ext[0], ext[1], a.size[2]), pose_sigma=sigma)


def hidden_handle(a: SceneObject, b: SceneObject, max_gap: float) -> SceneObject:
    """The cup `a` with its yaw halfway between its and `b`'s, two guesses of a handle neither
    view saw, when they differ by at most `max_gap` (rad); else `a` as it is.

    A hidden handle stands behind the body as each camera sees it; each view guesses the middle
    of its own hidden sector (the network learned to point it away from its camera), and the
    handle is in both sectors, so the middle of their overlap, halfway between the two guesses,
    is nearer. On the printed benchmark (N = 8) the true handles of such cups pointed straight
    back, between the two front tripods' guesses, which were 15-35° to either side. The σ stays
    the unseen handle's."""
    gap = math.remainder(b.yaw - a.yaw, 2.0 * math.pi)
    if abs(gap) > max_gap:
        return a
    return a.moved(yaw=math.remainder(a.yaw + 0.5 * gap, 2.0 * math.pi))


def _one_object(
    new: tuple[Detection, SceneObject], old: tuple[Detection, SceneObject], fc: FuseConfig
) -> tuple[Detection, SceneObject]:
    """Two detections matched as one object: the fuller fit, a cup over a cylinder, two boxes
    merged axis by axis (see the module)."""
    best, other = new, old
    if not _better(new, old, fc, extents_first=False):
        best, other = old, new
    if {best[1].shape, other[1].shape} == {"cup", "cylinder"} and other[1].shape == "cup":
        best, other = other, best
    if best[1].shape == other[1].shape == "cup" and other[0].fit.handle_seen and not best[0].fit.handle_seen:
        # the handle's direction is what a cup's grasp turns on, and only a view that saw the
        # handle measured it: the other's yaw is a guess with a 60° sigma
        best, other = other, best
    if best[1].shape == other[1].shape == "cup" and not best[0].fit.handle_seen and not other[0].fit.handle_seen:
        best = (best[0], hidden_handle(best[1], other[1], math.radians(fc.hidden_handle_max_gap_deg)))
    both = (
        merged_box(best[1], other[1], math.radians(fc.max_axis_gap_deg), fc.guessed_extent_sigma)
        if best[1].shape == other[1].shape == "box"
        else None
    )
    return _seen_by_both(best[0], other[0]), both or best[1]


def enclosing(
    det: Detection, obj: SceneObject, found: list[tuple[Detection, SceneObject]], fc: FuseConfig
) -> int | None:
    """Index of the object in `found` that a fit's seen surface lies on, when the fit guessed an
    extent and the surface does (`enclosed_share` of its points within `enclosed_tol` of that
    footprint), or None. Solids do not interpenetrate, so the points a sliver was fitted to
    belong to the object they lie on: the sliver is a part of it seen past an occluder, which
    the prior completed into a phantom beside it (the two footprints need not overlap: the
    prior puts the phantom's centre 3 cm behind the seen part, on the benchmark 5-8 cm from the
    object's own centre). Only an object with no guessed extent, seen as fully as the fit,
    can enclose it: a footprint completed with the prior may reach over a real neighbour."""
    if not guessed(obj, fc):
        return None
    for i, (d, o) in enumerate(found):
        if d is det or guessed(o, fc) or d.fit.visible_fraction < det.fit.visible_fraction:
            continue
        if on_footprint(det, o, fc):
            return i
    return None


def _drop_enclosed(
    detections: list[Detection], objects: list[SceneObject], rejected: list[str], fc: FuseConfig
) -> tuple[list[Detection], list[SceneObject]]:
    """The fused detections without the fragments of others (`enclosing`), their looks added to
    the object they are part of."""
    kept = list(zip(detections, objects))
    k = 0
    while k < len(kept):
        det, obj = kept[k]
        host = enclosing(det, obj, kept, fc)
        if host is None:
            k += 1
            continue
        rejected.append(f"view {det.view}: a fragment of an object already found, completed beside it")
        kept[host] = (_seen_by_both(kept[host][0], det), kept[host][1])
        del kept[k]
    return [d for d, _ in kept], [o for _, o in kept]


def unseen(det: Detection, obj: SceneObject, fc: FuseConfig) -> bool:
    """Whether the fit saw no side of its object (its `visible_fraction` under `min_seen`) and
    guessed every footprint extent: all it says beyond a few points came from the prior.

    Such a fit is of something barely seen: on the printed benchmark (N = 8, scene seed
    4261106095) a cup 11 % visible gave one, completed 7 cm off, matching nothing; of the 185
    detections of 23 such scenes no other saw under a tenth of its object's sides."""
    s = obj.pose_sigma
    if s is None or not s.extent or det.fit.visible_fraction >= fc.min_seen:
        return False
    return all(e >= fc.guessed_extent_sigma for e in s.extent)


def alone_at_border(
    det: Detection, obj: SceneObject, detections: list[Detection], objects: list[SceneObject], fc: FuseConfig
) -> bool:
    """Whether a fit the image border cut off is the only sight of its object and stands: it
    measured every extent (`guessed` not), reaches into no object found (`_fragment`), its seen
    surface (which must be known) lies on none (`on_footprint`) and it looks like none nearby
    (`same_look_nearby`).

    Why: an object at the shelf's side may be inside one tripod's image only, at its edge. The
    border cuts off an object's far side there, not its near one, and a fit that measured all
    its extents saw its ends: on the printed benchmark (N = 8, scene seed 345092083) a can seen
    whole at the right tripod's border, its fit 1 mm off, was left out and the can missed."""
    if det.surface is None or guessed(obj, fc) or _fragment(obj, objects, fc) is not None:
        return False
    if any(on_footprint(det, o, fc) for o in objects):
        return False  # its points are on an object found: a piece of it, fitted off
    return not any(same_look_nearby(d, o, det, obj, fc) for d, o in zip(detections, objects))


def fuse_views(views: list[ViewDetections], fc: FuseConfig) -> ViewDetections:
    """With one view, that view's detections unchanged. With several, a detection the image
    border cut off is left out (its amodal fit completes the wrong shape, often centimetres
    off, and would stand beside the object's full fit from another view), unless it saw more
    than the other views' fit of it or is the only one and measured everything (`alone_at_border`). A later view's fit
    that looks like an object already found and is close to it (`same_look_nearby`),
    or reaches into one (`_fragment`), is another fit of that object: a sliver of the latter
    kind (covered under `min_new_visible`) is dropped, otherwise the one that covered more of
    the object stands. Last, a fit that guessed an extent and whose seen surface lies on another
    object found is dropped as a part of it (`enclosing`), whichever view either came from."""
    if len(views) == 1:
        return views[0]
    detections, objects, rejected = [], [], []
    cut_off: list[tuple[int, Detection, SceneObject]] = []
    for k, view in enumerate(views):
        rejected += view.rejected
        for det, obj in zip(view.detections, view.objects):
            if unseen(det, obj, fc):
                rejected.append(f"view {k}: a fit that saw no side of its object, every extent guessed")
                continue
            if det.truncated:
                cut_off.append((k, det, obj))
                continue
            match = next((i for i, o in enumerate(objects) if same_object(o, obj)), None)
            if match is not None:
                detections[match], objects[match] = _one_object((det, obj), (detections[match], objects[match]), fc)
                continue
            other = next((i for i, o in enumerate(objects) if same_look_nearby(detections[i], o, det, obj, fc)), None)
            if other is None:
                other = _fragment(obj, objects, fc)
                if other is not None and det.fit.visible_fraction < fc.min_new_visible:
                    rejected.append(
                        f"view {k}: a sliver ({det.fit.visible_fraction:.2f} covered) of an object already found"
                    )
                    continue
            if other is None:
                detections.append(det)
                objects.append(obj)
            elif _better((det, obj), (detections[other], objects[other]), fc):
                # two fits of one object, centimetres apart: the one that measured more stands
                detections[other], objects[other] = _seen_by_both(det, detections[other]), obj
            else:
                detections[other] = _seen_by_both(detections[other], det)
    for k, det, obj in cut_off:
        # an object at one image's border may be seen whole there and only as a sliver past its
        # neighbours from the other tripod: the border fit then saw more of it and is merged in
        # (its extents cut by the border read short, and a longer span measured elsewhere stands);
        # seen by no other view, it stands alone when it measured all it is (`alone_at_border`)
        match = next((i for i, o in enumerate(objects) if same_object(o, obj)), None)
        if match is None and alone_at_border(det, obj, detections, objects, fc):
            detections.append(det)
            objects.append(obj)
            continue
        if match is None or not _better((det, obj), (detections[match], objects[match]), fc, extents_first=False):
            rejected.append(f"view {k}: an instance cut off by the image border")
            if match is not None:
                # its fit does not stand, but its colours are the object's: a pack at one
                # image's edge may show its print there and only a sliver of its top elsewhere
                detections[match] = _seen_by_both(detections[match], det)
            continue
        detections[match], objects[match] = _one_object((det, obj), (detections[match], objects[match]), fc)
    detections, objects = _drop_enclosed(detections, objects, rejected, fc)
    return ViewDetections(detections, objects, rejected)
