"""Object pixels to instances, even where objects touch, and whatever their print.

Euclidean clustering alone merges neighbours that stand a few millimetres apart, so instances
are cut in the image first, on geometry: between neighbouring pixels whose world points jump
apart (one object in front of another, or the gap between them), and where one side of an edge
stands in front of the other's tangent plane by a few millimetres (a step below the jump, or
the concave crease where one object's side face meets another's front): two identical prints
side by side have nothing else to tell them apart. A change of chromaticity is only a
candidate cut: printed objects (stripes, labels, logos) change colour all over one face, so a
colour seam cuts only where the geometry along it says two surfaces meet there. A colour seam
on one continuous surface, or across the convex crease where a box's top meets its front, is
print. Parts of one object split by an occluder in front are joined again on geometry too:
close in the shelf plane, the image gap between them filled by something nearer, tops at one
height and surfaces continuing into each other; parts that look alike (colour histograms, not
mean colours) join with less evidence, as a cup's handle seen apart from its body does.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from shelfpick.config import LookConfig
from shelfpick.perception.appearance import histogram, hsv_image, similarity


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


def steps(points: np.ndarray, normal: np.ndarray, normal_px: int, blur_px: int, step: float) -> np.ndarray:
    """Pixels beside a step or a concave crease too small for a jump: where, between neighbours p
    and q, one stands in front of the other's tangent plane by more than `step` (m), averaged
    over `blur_px` pixels along the edge (the depth noise is independent along it, the edge is
    not). Each side's normal comes from `normal_px` + 1 pixels beyond it, off the edge: a normal
    taken across it would read the step as a slope. Two neighbours a few millimetres apart in
    depth have no colour to tell them apart when their prints share one; a box's own convex
    edges put each side behind the other's plane and are no cut."""
    h, w = points.shape[:2]
    m = normal_px + 1
    cut = np.zeros((h, w), dtype=bool)
    with np.errstate(invalid="ignore"):
        for axis in (0, 1):
            n = points.shape[axis]
            idx = np.arange(n - 1)
            lo, hi = np.clip(idx - m, 0, n - 1), np.clip(idx + 1 + m, 0, n - 1)
            take = (lambda a, i: a[i]) if axis == 0 else (lambda a, i: a[:, i])
            p, q = take(points, idx), take(points, idx + 1)
            n_p, n_q = take(normal, lo), take(normal, hi)
            s = np.fmax(((q - p) * n_p).sum(axis=2), ((p - q) * n_q).sum(axis=2))
            off = (idx - m < 0) | (idx + 1 + m > n - 1)
            s[off if axis == 0 else slice(None), off if axis == 1 else slice(None)] = np.nan
            ok = np.isfinite(s)
            ksize = (blur_px, 1) if axis == 0 else (1, blur_px)  # (width, height): along the edge
            total = cv2.blur(np.where(ok, s, 0.0).astype(np.float32), ksize, borderType=cv2.BORDER_CONSTANT)
            count = cv2.blur(ok.astype(np.float32), ksize, borderType=cv2.BORDER_CONSTANT)
            c = ok & (total > step * np.maximum(count, 1e-6))
            if axis == 0:
                cut[:-1] |= c
                cut[1:] |= c
            else:
                cut[:, :-1] |= c
                cut[:, 1:] |= c
    return cut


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
    the pixel pairs (row, col, row, col) that face each other across it."""
    found: dict[tuple[int, int], list[np.ndarray]] = {}
    h, w = parts.shape
    for d in range(1, _SEAM_REACH_PX + 1):
        for dr, dc in ((d, 0), (0, d)):
            la, lb = parts[: h - dr, : w - dc], parts[dr:, dc:]
            sa, sb = surfaces[: h - dr, : w - dc], surfaces[dr:, dc:]
            rr, cc = np.nonzero((la > 0) & (lb > 0) & (la != lb) & (sa == sb))
            if not len(rr):
                continue
            a, b = la[rr, cc], lb[rr, cc]
            lo, hi = np.minimum(a, b), np.maximum(a, b)
            pairs = np.stack([rr, cc, rr + dr, cc + dc], 1)
            key = lo.astype(np.int64) * (int(parts.max()) + 1) + hi
            order = np.argsort(key, kind="stable")
            _, starts = np.unique(key[order], return_index=True)
            for chunk in np.split(order, starts[1:]):
                found.setdefault((int(lo[chunk[0]]), int(hi[chunk[0]])), []).append(pairs[chunk])
    return {k: np.concatenate(v) for k, v in found.items()}


def _normals_over(xyz: np.ndarray, camera: np.ndarray, k: int) -> np.ndarray:
    """Unit normals facing the camera (3×H×W, channels first: every step on contiguous planes)
    from the points k pixels to either side, one-sided at the image border."""
    h, w = xyz.shape[1:]
    cols, rows = np.arange(w), np.arange(h)
    du = xyz[:, :, np.minimum(cols + k, w - 1)] - xyz[:, :, np.maximum(cols - k, 0)]
    dv = xyz[:, np.minimum(rows + k, h - 1)] - xyz[:, np.maximum(rows - k, 0)]
    n = np.stack([du[1] * dv[2] - du[2] * dv[1], du[2] * dv[0] - du[0] * dv[2], du[0] * dv[1] - du[1] * dv[0]])
    with np.errstate(invalid="ignore", divide="ignore"):
        n /= np.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
        towards = (camera[0] - xyz[0]) * n[0] + (camera[1] - xyz[1]) * n[1] + (camera[2] - xyz[2]) * n[2]
    n *= np.where(towards < 0, -1.0, 1.0).astype(n.dtype)
    return n


def normals(points: np.ndarray, camera: np.ndarray, half_px: int) -> np.ndarray:
    """Per-pixel unit surface normals facing the camera (H×W×3, NaN where undefined), from the
    points `half_px` pixels to either side along rows and columns, whatever their colour; from
    the nearest neighbours where those are without depth."""
    xyz = np.ascontiguousarray(np.moveaxis(points, 2, 0), dtype=np.float32)
    n = _normals_over(xyz, camera, half_px)
    if half_px > 1:
        bad = ~np.isfinite(n[0])
        if bad.any():
            n[:, bad] = _normals_over(xyz, camera, 1)[:, bad]
    return np.moveaxis(n, 0, 2)


def _plane(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centroid, unit normal) of a least-squares plane through the points."""
    c = pts.mean(axis=0)
    return c, np.linalg.svd(pts - c, full_matrices=False)[2][-1]


def _normal_at(normal: np.ndarray, at: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """The normals at pixels `at` (N×2), or at `fallback` where `at` is off the image or has none."""
    h, w = normal.shape[:2]
    inside = (at[:, 0] >= 0) & (at[:, 0] < h) & (at[:, 1] >= 0) & (at[:, 1] < w)
    at = np.where(inside[:, None], at, fallback)
    n = normal[at[:, 0], at[:, 1]]
    bad = ~np.isfinite(n).all(axis=1)
    n[bad] = normal[fallback[bad, 0], fallback[bad, 1]]
    return n


def _seam_separates(
    points: np.ndarray, normal: np.ndarray, pairs: np.ndarray, normal_px: int, min_pairs: int, step: float
) -> bool | None:
    """Whether the geometry at a colour seam says two surfaces meet there: across the seam's pixel
    pairs (p, q), q stands in front of p's tangent plane, or p of q's, by more than `step`
    (median, m). That is a small step between two fronts, or the concave crease where one
    object's side face meets another's front; one surface printed in two colours puts each side
    on the other's plane, the convex crease between a box's top and its front puts each behind
    the other's. Each side's tangent plane is taken from its own side, its normal from pixels
    just beyond `normal_px` away from the seam: a normal taken across the seam would read a small
    step as a slope. Pixel pairs a few pixels apart judge a seam between stripes as thin as the
    seam itself, where a plane fitted to either stripe alone would tilt freely. None: too few
    pairs with depth and a normal."""
    e = np.sign(pairs[:, 2:] - pairs[:, :2])  # from p towards q, along a row or a column
    p = points[pairs[:, 0], pairs[:, 1]].astype(np.float64)
    q = points[pairs[:, 2], pairs[:, 3]].astype(np.float64)
    # each side's normal from beyond the seam; nearer (across it) where that is off the image or has none
    n_p = _normal_at(normal, pairs[:, :2] - (normal_px + 1) * e, pairs[:, :2])
    n_q = _normal_at(normal, pairs[:, 2:] + (normal_px + 1) * e, pairs[:, 2:])
    d_q = ((q - p) * n_p).sum(axis=1)  # q in front of p's plane
    d_p = ((p - q) * n_q).sum(axis=1)
    d_q, d_p = d_q[np.isfinite(d_q)], d_p[np.isfinite(d_p)]
    if len(d_q) < min_pairs or len(d_p) < min_pairs:
        return None
    return max(float(np.median(d_q)), float(np.median(d_p))) > step


def _colour_parts_joined(
    parts: np.ndarray,
    count: int,
    surfaces: np.ndarray,
    points: np.ndarray,
    normal: np.ndarray,
    normal_px: int,
    min_pixels: int,
    min_pairs: int,
    step: float,
) -> np.ndarray:
    """The label image with colour parts that the geometry does not separate given one label.

    Two parts large enough to be objects join where `_seam_separates` says no; where it cannot
    tell, the colour cut stands (as before geometry was asked). A part too small to be an object
    (a logo's letter, a mixed pixel at a border) joins only the one neighbour it shares the
    longest seam with, unless the geometry separates them: it never bridges two neighbours.
    Repeated on the joined parts until nothing more joins: each of a row of vertical stripes
    meets a white label along a few pixels, too few to judge, and the stripes joined into one
    part meet it along all of them."""
    labels = parts
    while True:
        sizes = np.bincount(labels.ravel(), minlength=count)
        union = _Union(count)
        joined = False
        small_best: dict[int, tuple[int, np.ndarray]] = {}  # small part -> (neighbour, seam pairs)
        for (a, b), pairs in _seams(labels, surfaces).items():
            if sizes[a] < min_pixels or sizes[b] < min_pixels:
                for s, o in ((a, b), (b, a)):
                    if sizes[s] < min_pixels and (s not in small_best or len(pairs) > len(small_best[s][1])):
                        small_best[s] = (o, pairs)
                continue
            if _seam_separates(points, normal, pairs, normal_px, min_pairs, step) is False:
                union.join(a, b)
                joined = True
        for s, (o, pairs) in small_best.items():
            if not _seam_separates(points, normal, pairs, normal_px, min_pairs, step):
                union.join(s, o)
                joined = True
        if not joined:
            return labels
        lookup = np.array([union.find(i) for i in range(count)], dtype=parts.dtype)
        lookup[0] = 0
        labels = lookup[labels]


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
    sensor leaves them blank beside any jump. (0, 1) when the two meet in the image (nothing
    but their own pixels between): the cut between them was geometry's, a jump or a step."""
    steps = int(max(abs(int(q[0]) - int(p[0])), abs(int(q[1]) - int(p[1]))))
    if steps < 2:
        return 0.0, 1.0
    t = np.linspace(0.0, 1.0, steps + 1)[1:-1]
    rr = np.round(p[0] + (q[0] - p[0]) * t).astype(int)
    cc = np.round(p[1] + (q[1] - p[1]) * t).astype(int)
    rng = np.linalg.norm(points[rr, cc] - camera, axis=1)
    ra = float(np.linalg.norm(points[p[0], p[1]] - camera))
    rb = float(np.linalg.norm(points[q[0], q[1]] - camera))
    with np.errstate(invalid="ignore"):
        gap = rng[np.isfinite(rng) & (np.abs(rng - ra) > limit) & (np.abs(rng - rb) > limit)]
    if len(gap):
        return float((gap < min(ra, rb)).mean()), float((gap > max(ra, rb)).mean())
    # only the two parts' own pixels between: they meet, and geometry cut them; blanks say nothing
    return (0.0, 0.0) if not np.isfinite(rng).all() else (0.0, 1.0)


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
    ca, na = _plane(near_a.astype(np.float64))
    cb, nb = _plane(near_b.astype(np.float64))
    return max(abs(float(np.median((near_b - ca) @ na))), abs(float(np.median((near_a - cb) @ nb)))) <= tol


def _join_split_parts(
    parts: list[Instance],
    points: np.ndarray,
    camera: np.ndarray,
    hsv: np.ndarray,
    *,
    look: LookConfig,
    same_look_min: float,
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
    looks = [histogram(hsv[p.pixels[:, 0], p.pixels[:, 1]], look) for p in parts]
    tops = [_top(p, top_percentile) for p in parts]
    with np.errstate(invalid="ignore"):
        lo = [np.nanmin(p.points[:, :2], axis=0) for p in parts]
        hi = [np.nanmax(p.points[:, :2], axis=0) for p in parts]
    for i in range(n):
        for j in range(i + 1, n):
            same_colour = similarity(looks[i], looks[j]) >= same_look_min
            same_top = abs(tops[i] - tops[j]) <= join_height_tol
            if not (same_colour or same_top):  # no join rule could hold
                continue
            a, b = parts[i].points[:, :2], parts[j].points[:, :2]
            # cheap bound first: bounding boxes farther apart than the gap cannot join
            if (np.maximum(lo[i], lo[j]) - np.minimum(hi[i], hi[j]) > join_gap).any():
                continue
            ia, ib = np.arange(0, len(a), max(1, len(a) // 400)), np.arange(0, len(b), max(1, len(b) // 400))
            d = np.sqrt(((a[ia][:, None, :] - b[ib][None, :, :]) ** 2).sum(axis=2))
            k = int(np.argmin(d))
            if d.flat[k] >= join_gap:
                continue
            ni, nj = len(parts[i].pixels), len(parts[j].pixels)
            appendage = min(ni, nj) <= appendage_share * max(ni, nj)
            pa, pb = parts[i].pixels[ia[k // len(ib)]], parts[j].pixels[ib[k % len(ib)]]
            front, behind = _gap_depths(points, camera, pa, pb, behind_limit)
            occluded = front >= join_occluded_share
            not_apart = behind <= 1.0 - join_occluded_share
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
    seam_normal_px: int,
    seam_min_pairs: int,
    seam_step: float,
    step_blur_px: int,
    min_pixels: int,
    same_look_min: float,
    join_gap: float,
    join_height_tol: float,
    join_occluded_share: float,
    join_surface_tol: float,
    appendage_share: float,
    top_percentile: float,
    look: LookConfig,
    fit_points: np.ndarray | None = None,
) -> list[Instance]:
    """Instances cut on `points` (seen from `camera`, world xyz); each carries `fit_points`
    (default: the same) of its pixels. Worked in the window around the mask: the surface
    normals and steps cost tens of ms over the whole frame."""
    fit_points = points if fit_points is None else fit_points
    camera = np.asarray(camera, dtype=np.float64)
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if not len(rows):
        return []
    h, w = mask.shape
    pad = seam_normal_px + _SEAM_REACH_PX + step_blur_px
    r0, r1 = max(0, int(rows[0]) - pad), min(h, int(rows[-1]) + pad + 1)
    c0, c1 = max(0, int(cols[0]) - pad), min(w, int(cols[-1]) + pad + 1)
    win = (slice(r0, r1), slice(c0, c1))
    points, rgb, mask, fit_points = points[win], rgb[win], mask[win], fit_points[win]
    jump, colour = cuts(points, rgb, depth_jump, depth_jump_per_m, color_jump)
    normal = normals(points, camera, seam_normal_px)
    jump |= steps(points, normal, seam_normal_px, step_blur_px, seam_step)
    # jump-free surfaces, and the colour parts on them
    _, surfaces = cv2.connectedComponents((mask & ~jump).astype(np.uint8), connectivity=4)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(
        (mask & ~jump & ~colour).astype(np.uint8), connectivity=4
    )
    labels = _colour_parts_joined(
        labels,
        count,
        surfaces,
        points,
        normal,
        seam_normal_px,
        min_pixels,
        seam_min_pairs,
        seam_step,
    )
    _reclaim_boundary(
        labels, mask & (jump | colour), fit_points, chromaticity(rgb), depth_jump, depth_jump_per_m, color_jump
    )
    flat = labels.ravel()
    order = np.argsort(flat, kind="stable")
    labs, starts, sizes = np.unique(flat[order], return_index=True, return_counts=True)
    parts = []
    for lab, start, size in zip(labs, starts, sizes):
        if lab == 0 or size < min_pixels:
            continue
        rr, cc = np.divmod(order[start : start + size], labels.shape[1])
        parts.append(Instance(np.stack([rr, cc], 1), fit_points[rr, cc], rgb[rr, cc].astype(float).mean(0) / 255.0))
    joined = _join_split_parts(
        parts,
        points,
        camera,
        hsv_image(rgb),
        look=look,
        same_look_min=same_look_min,
        join_gap=join_gap,
        join_height_tol=join_height_tol,
        join_occluded_share=join_occluded_share,
        join_surface_tol=join_surface_tol,
        appendage_share=appendage_share,
        top_percentile=top_percentile,
        behind_limit=depth_jump,
    )
    return [Instance(i.pixels + np.array([r0, c0]), i.points, i.color) for i in joined]
