"""The shape of one segmented shelf object: box, cylinder or cup, whichever explains its
points best.

The box fit and the round fits each explain any object somehow, so the choice between them
needs its own fair score. Depth noise runs along the viewing rays (σ ≈ 0.01·range²), so the
score is the depth error along each point's ray that a fitted shape implies: an orthogonal
distance lets a box's corners catch the silhouette points of a noisy cylinder and favours the
box.

Everything here is a pure function of the points, the camera position and explicit
thresholds: the caller owns the configuration, so none of the thresholds has a default.
"""

from __future__ import annotations

import math

import numpy as np

from shelfpick.config import FitConfig
from shelfpick.errors import FitError
from shelfpick.perception.box_fit import fit_box
from shelfpick.perception.fit_common import (
    RAY_COS_FLOOR,
    box_distance,
    cylinder_distance,
    prepare_points,
    to_local,
    trimmed_rms,
)
from shelfpick.perception.round_fit import (
    HandleBox,
    cup_from_round,
    cylinder_from_round,
    fit_round,
    round_with_handle,
)
from shelfpick.perception.shape_fit import ShapeFit

__all__ = ["classify_and_fit"]


def _ray_hit_box(cam, d, cx, cy, yaw, hx, hy, zlo, zhi) -> np.ndarray:
    """Range at which each unit ray from `cam` enters an upright box (inf on a miss)."""
    c, s = math.cos(yaw), math.sin(yaw)
    ox, oy = cam[0] - cx, cam[1] - cy
    o = np.array([c * ox + s * oy, -s * ox + c * oy, cam[2]])
    dl = np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]])
    lo, hi = np.array([-hx, -hy, zlo]), np.array([hx, hy, zhi])
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t1, t2 = (lo - o) / dl, (hi - o) / dl
    tn = np.where(np.isnan(t1), -np.inf, np.minimum(t1, t2)).max(axis=1)
    tf = np.where(np.isnan(t1), np.inf, np.maximum(t1, t2)).min(axis=1)
    return np.where((tn <= tf) & (tn > 0.0), tn, np.inf)


def _ray_hit_cylinder(cam, d, c, r, h) -> np.ndarray:
    """Range at which each unit ray from `cam` enters an upright cylinder on the board."""
    ox, oy = cam[0] - c[0], cam[1] - c[1]
    A = d[:, 0] ** 2 + d[:, 1] ** 2
    B = 2.0 * (ox * d[:, 0] + oy * d[:, 1])
    disc = B * B - 4.0 * A * (ox * ox + oy * oy - r * r)
    with np.errstate(divide="ignore", invalid="ignore"):
        ts = (-B - np.sqrt(disc)) / (2.0 * A)
        tt = (h - cam[2]) / d[:, 2]
    zs = cam[2] + ts * d[:, 2]
    side = np.where((disc >= 0.0) & (ts > 0.0) & (zs >= 0.0) & (zs <= h), ts, np.inf)
    xt, yt = ox + tt * d[:, 0], oy + tt * d[:, 1]
    top = np.where((d[:, 2] < 0.0) & (tt > 0.0) & (xt * xt + yt * yt <= r * r), tt, np.inf)
    return np.minimum(side, top)


def _depth_residual(
    p: np.ndarray, cam: np.ndarray, fit: ShapeFit, residual_trim: float, handle_box: HandleBox | None = None
) -> float:
    """Trimmed RMS of the depth error, along each point's ray, that the fitted shape implies.

    This is what the sensor gets wrong, so it is the fair score between shapes: an
    orthogonal distance lets a box's corners catch the silhouette points of a noisy cylinder
    (pushed out along their grazing rays) and favours the box. Rays that miss the shape, or
    meet it too grazing, count as the orthogonal distance over the grazing floor's cosine.
    """
    ray = p - cam
    rng = np.linalg.norm(ray, axis=1)
    d = ray / np.maximum(rng, 1e-12)[:, None]
    c = np.array([fit.x, fit.y])
    if fit.shape == "box":
        a, b, h = fit.size
        hit = _ray_hit_box(cam, d, fit.x, fit.y, fit.yaw, 0.5 * a, 0.5 * b, 0.0, h)
        orth = box_distance(*to_local(p, c, fit.yaw), 0.5 * a, 0.5 * b, 0.0, h, bottom=False)
    else:
        hit = _ray_hit_cylinder(cam, d, c, fit.radius, fit.height)
        orth = cylinder_distance(p, c, fit.radius, fit.height)
        if handle_box is not None:
            box = handle_box
            hit = np.minimum(
                hit, _ray_hit_box(cam, d, box.cx, box.cy, box.yaw, box.half_length, box.half_width, box.zlo, box.zhi)
            )
            ex, ey = math.cos(box.yaw), math.sin(box.yaw)
            u = (p[:, 0] - box.cx) * ex + (p[:, 1] - box.cy) * ey
            v = -(p[:, 0] - box.cx) * ey + (p[:, 1] - box.cy) * ex
            orth = np.minimum(
                orth, box_distance(u, v, p[:, 2], box.half_length, box.half_width, box.zlo, box.zhi, bottom=True)
            )
    cap = np.abs(orth) / RAY_COS_FLOOR
    return trimmed_rms(np.minimum(np.abs(rng - hit), cap), residual_trim)


def classify_and_fit(
    points,
    camera_xyz,
    cfg: FitConfig,
    *,
    pixel_angle: float,
    occluded=None,
    family: str | None = None,
    cup: bool = True,
) -> ShapeFit:
    """Box, cylinder or cup, whichever explains the points best.

    Rule: the round fit (a cup when the cylinder leaves a compact cluster of points outside
    its wall, else a cylinder) is a candidate only if its radius is at most `max_radius` and
    its points cover at least `min_arc` radians of the wall: a flat face is a circle of huge
    radius seen over a tiny arc, and would otherwise tie with the box. Nor below `min_radius`:
    the sliver of a box that peeks out past an occluder fits a pencil-thin cylinder. A candidate wins when
    its depth residual (trimmed RMS, along the rays, of the range error each shape implies) is
    at most `round_residual_ratio` × the box's; otherwise the box is returned. The depth
    residual, not `ShapeFit.residual`, is compared because depth is what the sensor gets
    wrong: measured orthogonally, a box's corners catch the silhouette points of a noisy
    cylinder and the two tie at 5 mm of noise.

    Partly hidden objects: where the box took an extent from the prior (`took_prior_extent`), it
    did not close its outline, while a circle through the wall it saw is measured; so the round
    fit is a candidate from `guessed_arc` of wall, and one under `min_arc` wins only when its
    depth residual is at most `guessed_round_ratio` × the box's (a clear margin: a flat face is
    a circle too, of huge radius, and `max_radius` rules it out). That is a can seen through a
    gap between its neighbours, whose one face's width a box measures and whose depth it guesses.

    `cfg` is the perception `fit` section, all of which it reads: what fit_box and fit_cup read,
    plus min_radius and max_radius (m), min_arc and guessed_arc (rad), round_residual_ratio (≤ 1
    favours boxes on a tie, which at a few mm of noise small boxes seen face-on and thin
    cylinders can be), guessed_round_ratio and round_family_max_ratio. pixel_angle and occluded go to the box, as fit_box.

    `family` ("box" or "round"), when another source (the learned detector's class) is sure of
    it, decides instead of the residuals: "box" fits the box alone, "round" takes the round fit
    whenever one passes the radius and arc rules (the box otherwise; under `min_arc` as above),
    unless its depth residual is more than `round_family_max_ratio` × the box's: a box seen
    across a corner fits a circle over 120-170° of "wall" that misses its faces by millimetres
    (its far corner often standing out as a "handle"), and the network's round on such boxes is
    not sure enough to stand against that.
    `cup` False (another
    source is sure the object is no cup) returns the cylinder where the cup would be: points
    standing out of the wall are then a neighbour's, or a print's edge, not a handle. They still
    count in the choice against the box as the handle's solid they fitted.
    """
    box = fit_box(points, camera_xyz, cfg, pixel_angle=pixel_angle, occluded=occluded)
    if family == "box":
        return box
    try:
        rd = fit_round(points, camera_xyz, cfg, refine=False)
    except FitError:
        return box
    # against a box that completed an extent from the prior, a circle measured from less wall is
    # still a candidate (it must then beat the box clearly, below)
    arc_floor = min(cfg.min_arc, cfg.guessed_arc) if took_prior_extent(box, cfg) else cfg.min_arc
    min_radius, max_radius = cfg.min_radius, cfg.max_radius
    if not (min_radius <= rd.radius <= max_radius and rd.arc >= arc_floor):
        return box
    body = round_with_handle(rd, cfg)
    rd = body.wall
    if not (min_radius <= rd.radius <= max_radius and rd.arc >= arc_floor):
        return box
    handle_box = None
    if body.handle_idx is not None:
        cup_fit = cup_from_round(body, cfg)
        rnd, handle_box = cup_fit.fit, cup_fit.handle
    else:
        rnd = cylinder_from_round(rd, cfg.residual_trim)
    # no cup: the points out of the wall stay scored as they stand (they are there, whatever
    # they are), but the body is called the cylinder it is
    shape = rnd if cup or rnd.shape != "cup" else cylinder_from_round(rd, cfg.residual_trim)
    p, cam = prepare_points(points, camera_xyz, cfg.min_points)
    round_score = _depth_residual(p, cam, rnd, cfg.residual_trim, handle_box)
    box_score = _depth_residual(p, cam, box, cfg.residual_trim)
    if rd.arc < cfg.min_arc:
        # a short wall: believed only when it explains the depths clearly better than the box
        return shape if round_score <= cfg.guessed_round_ratio * box_score else box
    if family == "round":
        return box if round_score > cfg.round_family_max_ratio * box_score else shape
    return shape if round_score <= cfg.round_residual_ratio * box_score else box


def took_prior_extent(box: ShapeFit, cfg: FitConfig) -> bool:
    """Whether the box fit took an extent from the prior (fit_box gives such an extent at least
    the prior's σ, `prior_depth_sigma`): it did not close its outline."""
    return cfg.prior_depth_sigma > 0.0 and max(box.sigma_extent) >= cfg.prior_depth_sigma
