"""Object pixels to instances, even where objects touch, and whatever their print.

Euclidean clustering alone merges neighbours that stand a few millimetres apart, so instances
are cut in the image first, on geometry: between neighbouring pixels whose world points jump
apart (one object in front of another, or the gap between them). A change of chromaticity is
only a candidate cut: printed objects (stripes, labels, logos) change colour all over one face,
so a colour border cuts only where the geometry beside it also says two surfaces meet there: one
side stands in front of the other's tangent plane (a step smaller than the jump, or the concave
crease where one object's side face meets another's front). A colour border on one continuous
surface, or across the convex crease where a box's top meets its front, is print. Parts of one
object split by an occluder in front are joined again on geometry too: close in the shelf plane,
tops at one height, and the image gap between them filled by something nearer (the occluder)
or by no depth; a small part of one colour with a neighbour (a cup's handle seen apart
from its body) joins it as before.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Instance:
    pixels: np.ndarray  # (M, 2) row, col
    points: np.ndarray  # (M, 3) world
    color: np.ndarray  # mean RGB in 0..1


def chromaticity(rgb: np.ndarray) -> np.ndarray:
    f = rgb.astype(np.float32)
    return f / np.maximum(f.sum(axis=-1, keepdims=True), 1.0)


def colour_chromaticity(color) -> np.ndarray:
    """An instance's mean colour (0..1) as chromaticity: shading changes brightness, not this."""
    c = np.asarray(color, dtype=float)
    return c / max(float(c.sum()), 1e-6)


def _near(
    p: np.ndarray, q: np.ndarray, range_p: np.ndarray, range_q: np.ndarray, depth_jump: float, depth_jump_per_m: float
) -> np.ndarray:
    """World points (last axis xyz; ranges given) within the jump limit at the nearer range. A
    point without depth (NaN) is near nothing."""
    with np.errstate(invalid="ignore"):
        limit = depth_jump + depth_jump_per_m * np.fmin(range_p, range_q)
        return np.linalg.norm(p - q, axis=-1) <= limit


def _joined(
    p: np.ndarray,
    q: np.ndarray,
    range_p: np.ndarray,
    range_q: np.ndarray,
    chroma_p: np.ndarray,
    chroma_q: np.ndarray,
    depth_jump: float,
    depth_jump_per_m: float,
    color_jump: float,
) -> np.ndarray:
    """Neighbouring pixels on one surface of one colour: near (`_near`) and chromaticities within
    `color_jump`."""
    near = _near(p, q, range_p, range_q, depth_jump, depth_jump_per_m)
    return near & (np.abs(chroma_p - chroma_q).sum(axis=-1) <= color_jump)


def _pairs(shape: tuple[int, ...]):
    """(this pixel, its right or lower neighbour) index pairs of an H×W image, per axis."""
    for axis in (0, 1):
        a = [slice(None)] * 2
        b = [slice(None)] * 2
        a[axis], b[axis] = slice(None, -1), slice(1, None)
        yield tuple(a), tuple(b)


def cuts(
    points: np.ndarray, rgb: np.ndarray, depth_jump: float, depth_jump_per_m: float, color_jump: float
) -> tuple[np.ndarray, np.ndarray]:
    """(pixels beside a 3-D jump or missing depth, pixels beside a chromaticity change) to the
    right or below; a cut marks the pixels on both of its sides."""
    chroma = chromaticity(rgb)
    rng = np.linalg.norm(points, axis=2)
    jump = np.zeros(points.shape[:2], dtype=bool)
    colour = np.zeros(points.shape[:2], dtype=bool)
    for a, b in _pairs(points.shape):
        j = ~_near(points[a], points[b], rng[a], rng[b], depth_jump, depth_jump_per_m)
        c = np.abs(chroma[a] - chroma[b]).sum(axis=-1) > color_jump
        jump[a] |= j
        jump[b] |= j
        colour[a] |= c
        colour[b] |= c
    return jump, colour


def edges(
    points: np.ndarray, rgb: np.ndarray, depth_jump: float, depth_jump_per_m: float, color_jump: float
) -> np.ndarray:
    """Pixels on a candidate boundary: a 3-D jump or a chromaticity change (see `cuts`)."""
    jump, colour = cuts(points, rgb, depth_jump, depth_jump_per_m, color_jump)
    return jump | colour


class _Union:
    def __init__(self, n: int):
        self.parent = list(range(n))

    def find(self, i: int) -> int:
        while self.parent[i] != i:
            self.parent[i] = self.parent[self.parent[i]]
            i = self.parent[i]
        return i

    def join(self, i: int, j: int) -> None:
        self.parent[self.find(i)] = self.find(j)


# a cut marks the pixels on both of its sides: parts across one seam are this many pixels apart
_SEAM_REACH_PX = 3


def _seams(parts: np.ndarray, surfaces: np.ndarray) -> dict[tuple[int, int], np.ndarray]:
    """Pairs of colour parts facing each other across a colour seam on one jump-free surface, with
    the pixels (row, col) on the first part's side of the seam."""
    found: dict[tuple[int, int], list[np.ndarray]] = {}
    h, w = parts.shape
    for d in range(1, _SEAM_REACH_PX + 1):
        for dr, dc in ((d, 0), (0, d)):
            la, lb = parts[: h - dr, : w - dc], parts[dr:, dc:]
            sa, sb = surfaces[: h - dr, : w - dc], surfaces[dr:, dc:]
            sel = (la > 0) & (lb > 0) & (la != lb) & (sa == sb)
            rr, cc = np.nonzero(sel)
            if not len(rr):
                continue
            a, b = la[rr, cc], lb[rr, cc]
            lo, hi = np.minimum(a, b), np.maximum(a, b)
            for key in np.unique(np.stack([lo, hi], 1), axis=0):
                pick = (lo == key[0]) & (hi == key[1])
                found.setdefault((int(key[0]), int(key[1])), []).append(np.stack([rr[pick], cc[pick]], 1))
    return {k: np.concatenate(v) for k, v in found.items()}


def _plane(pts: np.ndarray, camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centroid, unit normal facing the camera) of a least-squares plane through the points."""
    c = pts.mean(axis=0)
    n = np.linalg.svd(pts - c, full_matrices=False)[2][-1]
    return c, (n if float(n @ (camera - c)) >= 0 else -n)


def _seam_separates(
    parts: np.ndarray,
    points: np.ndarray,
    a: int,
    b: int,
    seam: np.ndarray,
    camera: np.ndarray,
    band_px: int,
    min_points: int,
    step: float,
) -> bool | None:
    """Whether the geometry at the seam between colour parts a and b says two surfaces meet
    there: the points of either side within `band_px` of the seam stand in front of the other
    side's tangent plane by more than `step` (median, m). That is a small step between two
    fronts, or the concave crease where one object's side face meets another's front; one
    surface printed in two colours, or the convex crease between a box's top and its front, puts
    each side on or behind the other's plane. None: too few points on a side to tell."""
    h, w = parts.shape
    pad = band_px + _SEAM_REACH_PX
    r0, c0 = max(0, int(seam[:, 0].min()) - pad), max(0, int(seam[:, 1].min()) - pad)
    r1, c1 = min(h, int(seam[:, 0].max()) + pad + 1), min(w, int(seam[:, 1].max()) + pad + 1)
    lab = parts[r0:r1, c0:c1]
    pts = points[r0:r1, c0:c1]
    kernel = np.ones((2 * band_px + 1, 2 * band_px + 1), np.uint8)
    ma, mb = lab == a, lab == b
    near_b = cv2.dilate(mb.astype(np.uint8), kernel) > 0
    near_a = cv2.dilate(ma.astype(np.uint8), kernel) > 0
    pa, pb = pts[ma & near_b], pts[mb & near_a]
    pa, pb = pa[np.isfinite(pa).all(axis=1)], pb[np.isfinite(pb).all(axis=1)]
    if len(pa) < min_points or len(pb) < min_points:
        return None
    ca, na = _plane(pa.astype(np.float64), camera)
    cb, nb = _plane(pb.astype(np.float64), camera)
    b_in_front = float(np.median((pb - ca) @ na))
    a_in_front = float(np.median((pa - cb) @ nb))
    return max(a_in_front, b_in_front) > step


def _colour_parts_joined(
    parts: np.ndarray,
    count: int,
    sizes: np.ndarray,
    surfaces: np.ndarray,
    points: np.ndarray,
    camera: np.ndarray,
    min_pixels: int,
    band_px: int,
    min_points: int,
    step: float,
) -> np.ndarray:
    """The label image with colour parts that the geometry does not separate given one label.

    Two parts large enough to be objects join where `_seam_separates` says no; where it cannot
    tell, the colour cut stands (as before geometry was asked). A part too small to be an object
    (a logo's letter, a mixed pixel at a border) joins only the one neighbour it shares the
    longest seam with, unless the geometry separates them: it never bridges two neighbours."""
    union = _Union(count)
    seams = _seams(parts, surfaces)
    small_best: dict[int, tuple[int, int, np.ndarray]] = {}  # small part -> (seam length, neighbour, seam)
    for (a, b), seam in seams.items():
        small_a, small_b = sizes[a] < min_pixels, sizes[b] < min_pixels
        if small_a or small_b:
            for s, o in ((a, b), (b, a)):
                if sizes[s] < min_pixels and len(seam) > small_best.get(s, (0, 0, seam))[0]:
                    small_best[s] = (len(seam), o, seam)
            continue
        if _seam_separates(parts, points, a, b, seam, camera, band_px, min_points, step) is False:
            union.join(a, b)
    for s, (_, o, seam) in small_best.items():
        if not _seam_separates(parts, points, s, o, seam, camera, band_px, min_points, step):
            union.join(s, o)
    lookup = np.array([union.find(i) for i in range(count)], dtype=parts.dtype)
    lookup[0] = 0
    return lookup[parts]


def _top(inst: Instance, percentile: float) -> float:
    z = inst.points[:, 2]
    z = z[np.isfinite(z)]
    return float(np.percentile(z, percentile)) if len(z) else float("nan")


def _gap_depths(
    points: np.ndarray, camera: np.ndarray, p: np.ndarray, q: np.ndarray, limit: float
) -> tuple[float, float]:
    """(share nearer than both ends, share farther than both) of the pixels with depth on the
    image segment from pixel p to pixel q that lie at neither end's range (within `limit`).

    One object cut by an occluder has the occluder, nearer, in the gap; two objects side by
    side show the background behind both through it. Pixels without depth say neither: the
    sensor leaves them blank beside any jump. (0, 0) when no such pixel lies between: parts
    that meet in the image across a jump are a nearer object beside a farther one."""
    steps = int(max(abs(int(q[0]) - int(p[0])), abs(int(q[1]) - int(p[1]))))
    if steps < 2:
        return 0.0, 0.0
    t = np.linspace(0.0, 1.0, steps + 1)[1:-1]
    rr = np.round(p[0] + (q[0] - p[0]) * t).astype(int)
    cc = np.round(p[1] + (q[1] - p[1]) * t).astype(int)
    rng = np.linalg.norm(points[rr, cc] - camera, axis=1)
    ra = float(np.linalg.norm(points[p[0], p[1]] - camera))
    rb = float(np.linalg.norm(points[q[0], q[1]] - camera))
    rng = rng[np.isfinite(rng)]
    gap = rng[(np.abs(rng - ra) > limit) & (np.abs(rng - rb) > limit)]
    if not len(gap):
        return 0.0, 0.0
    return float((gap < min(ra, rb)).mean()), float((gap > max(ra, rb)).mean())


def _one_surface(a: np.ndarray, b: np.ndarray, pa: np.ndarray, pb: np.ndarray, radius: float, tol: float) -> bool:
    """Whether two point sets continue one surface across the gap between their closest points
    pa, pb: each side's points within `radius` (shelf plane) of its closest point lie within
    `tol` (median, m) of the plane through the other side's. Two neighbours behind one
    occluder stand apart, or face other ways."""
    near_a = a[np.linalg.norm(a[:, :2] - pa[:2], axis=1) <= radius]
    near_b = b[np.linalg.norm(b[:, :2] - pb[:2], axis=1) <= radius]
    near_a, near_b = near_a[np.isfinite(near_a).all(1)], near_b[np.isfinite(near_b).all(1)]
    if len(near_a) < 3 or len(near_b) < 3:
        return False
    ca, na = _plane(near_a.astype(np.float64), near_a.mean(0) + 1.0)
    cb, nb = _plane(near_b.astype(np.float64), near_b.mean(0) + 1.0)
    return max(abs(float(np.median((near_b - ca) @ na))), abs(float(np.median((near_a - cb) @ nb)))) <= tol


def _join_split_parts(
    parts: list[Instance],
    points: np.ndarray,
    camera: np.ndarray,
    *,
    color_tol: float,
    join_gap: float,
    join_height_tol: float,
    join_occluded_share: float,
    join_surface_tol: float,
    appendage_share: float,
    top_percentile: float,
    behind_limit: float,
) -> list[Instance]:
    """Union parts of one object cut apart by something in front of it, or by its own depth jump
    (a cup's handle seen past a gap), that come within join_gap of each other in the shelf
    plane: when something in front fills the image gap between their closest points (`_gap_depths`)
    and their tops agree and their surfaces continue into each other (`_one_surface`); or when they share a colour and either the
    gap shows no background behind them or one is small beside the other (an appendage: a
    cup's handle seen across the gap to its body). Colour is no longer needed, nor enough on its
    own: identical prints stand side by side."""
    n = len(parts)
    union = _Union(n)
    chroma = [colour_chromaticity(p.color) for p in parts]
    tops = [_top(p, top_percentile) for p in parts]
    for i in range(n):
        for j in range(i + 1, n):
            a, b = parts[i].points[:, :2], parts[j].points[:, :2]
            # cheap bound first: bounding boxes farther apart than the gap cannot join
            if (np.maximum(a.min(0), b.min(0)) - np.minimum(a.max(0), b.max(0)) > join_gap).any():
                continue
            ia, ib = np.arange(0, len(a), max(1, len(a) // 400)), np.arange(0, len(b), max(1, len(b) // 400))
            d = np.sqrt(((a[ia][:, None, :] - b[ib][None, :, :]) ** 2).sum(axis=2))
            k = int(np.argmin(d))
            if d.flat[k] >= join_gap:
                continue
            same_colour = float(np.abs(chroma[i] - chroma[j]).sum()) <= color_tol
            ni, nj = len(parts[i].pixels), len(parts[j].pixels)
            appendage = min(ni, nj) <= appendage_share * max(ni, nj)
            pa, pb = parts[i].pixels[ia[k // len(ib)]], parts[j].pixels[ib[k % len(ib)]]
            front, behind = _gap_depths(points, camera, pa, pb, behind_limit)
            occluded = front >= join_occluded_share
            not_apart = behind <= 1.0 - join_occluded_share
            same_top = abs(tops[i] - tops[j]) <= join_height_tol
            surface = occluded and same_top
            if surface:
                qa, qb = parts[i].points[ia[k // len(ib)]], parts[j].points[ib[k % len(ib)]]
                surface = _one_surface(parts[i].points, parts[j].points, qa, qb, join_gap, join_surface_tol)
            if surface or (same_colour and (appendage or not_apart)):
                union.join(i, j)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(union.find(i), []).append(i)
    out = []
    for members in groups.values():
        pix = np.concatenate([parts[m].pixels for m in members])
        pts = np.concatenate([parts[m].points for m in members])
        w = np.array([len(parts[m].points) for m in members], dtype=float)
        col = (np.stack([parts[m].color for m in members]) * w[:, None]).sum(0) / w.sum()
        out.append(Instance(pix, pts, col))
    return out


def _reclaim_boundary(
    labels: np.ndarray,
    free: np.ndarray,
    fit_points: np.ndarray,
    chroma: np.ndarray,
    depth_jump: float,
    depth_jump_per_m: float,
    color_jump: float,
) -> None:
    """Give each boundary pixel (cut, in the shelf volume, in no instance) to a 4-neighbour's
    instance when its raw point lies within the jump limit of that neighbour's and its colour
    matches, in place.

    Why: a jump cuts the pixels on both of its sides, so every instance loses its outermost
    pixel at each silhouette, and a box face seen to its end reads a pixel short (1.3 mm at
    0.77 m) on top of the pixel the sensor itself leaves without depth there. On the raw depth
    the object's own boundary pixel is as close to its neighbour as any two pixels of the face.
    A colour seam inside one printed object gives its pixels back the same way, each to the
    side of its own colour, which is the same instance.
    """
    h, w = labels.shape
    rows, cols = np.nonzero(free & (labels == 0))
    for dr, dc in ((0, -1), (0, 1), (-1, 0), (1, 0)):
        open_ = labels[rows, cols] == 0
        r, c = rows[open_], cols[open_]
        nr, nc = r + dr, c + dc
        inside = (nr >= 0) & (nr < h) & (nc >= 0) & (nc < w)
        r, c, nr, nc = r[inside], c[inside], nr[inside], nc[inside]
        nb = labels[nr, nc]
        p, q = fit_points[r, c], fit_points[nr, nc]
        take = (nb > 0) & _joined(
            p,
            q,
            np.linalg.norm(p, axis=1),
            np.linalg.norm(q, axis=1),
            chroma[r, c],
            chroma[nr, nc],
            depth_jump,
            depth_jump_per_m,
            color_jump,
        )
        labels[r[take], c[take]] = nb[take]


def instances(
    points: np.ndarray,
    rgb: np.ndarray,
    mask: np.ndarray,
    *,
    camera: np.ndarray,
    depth_jump: float,
    depth_jump_per_m: float,
    color_jump: float,
    seam_band_px: int,
    seam_min_points: int,
    seam_step: float,
    min_pixels: int,
    color_tol: float,
    join_gap: float,
    join_height_tol: float,
    join_occluded_share: float,
    join_surface_tol: float,
    appendage_share: float,
    top_percentile: float,
    fit_points: np.ndarray | None = None,
) -> list[Instance]:
    """Instances cut on `points` (seen from `camera`, world xyz); each carries `fit_points`
    (default: the same) of its pixels."""
    fit_points = points if fit_points is None else fit_points
    camera = np.asarray(camera, dtype=np.float64)
    jump, colour = cuts(points, rgb, depth_jump, depth_jump_per_m, color_jump)
    # jump-free surfaces, and the colour parts on them
    _, surfaces = cv2.connectedComponents((mask & ~jump).astype(np.uint8), connectivity=4)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(
        (mask & ~jump & ~colour).astype(np.uint8), connectivity=4
    )
    labels = _colour_parts_joined(
        labels,
        count,
        stats[:, cv2.CC_STAT_AREA],
        surfaces,
        points,
        camera,
        min_pixels,
        seam_band_px,
        seam_min_points,
        seam_step,
    )
    _reclaim_boundary(
        labels, mask & (jump | colour), fit_points, chromaticity(rgb), depth_jump, depth_jump_per_m, color_jump
    )
    sizes = np.bincount(labels.ravel(), minlength=count)
    parts = []
    for lab in np.nonzero(sizes >= min_pixels)[0]:
        if lab == 0:
            continue
        rr, cc = np.nonzero(labels == lab)
        parts.append(Instance(np.stack([rr, cc], 1), fit_points[rr, cc], rgb[rr, cc].astype(float).mean(0) / 255.0))
    return _join_split_parts(
        parts,
        points,
        camera,
        color_tol=color_tol,
        join_gap=join_gap,
        join_height_tol=join_height_tol,
        join_occluded_share=join_occluded_share,
        join_surface_tol=join_surface_tol,
        appendage_share=appendage_share,
        top_percentile=top_percentile,
        behind_limit=depth_jump,
    )
