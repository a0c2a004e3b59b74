"""Round shape fits for one segmented shelf object: circle, upright cylinder, cup.

The camera sees an object from the front and a little above, so about half of a round wall
and the top at a grazing angle; the back is never seen. The fits complete the hidden half from
the circle the visible arc implies, and say how much they had to guess through
`visible_fraction` (angular coverage) and the sigmas, so that the planner can leave a margin
where perception was unsure. A cup is a cylinder with a compact cluster of points standing out
of its wall: the handle, whose direction is the cup's yaw.

Depth noise runs along the viewing rays (σ ≈ 0.01·range²), so near the silhouettes of a
round wall it is tangential; the final circle is refined by the error along the rays, where an
orthogonal distance would be biased.

Everything here is a pure function of the points, the camera position and explicit
thresholds: the caller owns the configuration, so none of the thresholds has a default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist

import numpy as np
from scipy.spatial import cKDTree

from shelfpick.config import FitConfig
from shelfpick.errors import FitError
from shelfpick.perception.fit_common import (
    ABSOLUTE_MIN_POINTS,
    MAD_TO_SIGMA,
    RAY_COS_FLOOR,
    box_distance,
    cylinder_distance,
    prepare_points,
    top_height,
    trimmed_rms,
    wrap_angle,
    wrap_angles,
)
from shelfpick.perception.shape_fit import UNKNOWN_YAW_SIGMA, ShapeFit

__all__ = [
    "CupBody",
    "CupFit",
    "HandleBox",
    "RoundWall",
    "cup_from_round",
    "cylinder_from_round",
    "fit_circle",
    "fit_cup",
    "fit_cylinder",
    "fit_round",
    "round_with_handle",
]

_ROBUST_ITERATIONS = 10
_SETTLED_FRACTION = 0.002
_COVERAGE_QUANTILE = 0.01
_OUTLIER_SIGMAS = 3.0
# Internal fits stop when a step moves nothing by more than this (m): far below any noise.
_FIT_XTOL = 1e-8
# A point of a sampled surface has this many close neighbours; a stray depth point has none.
_HANDLE_NEIGHBOURS = 3
# The first, handle-finding pass of a round fit needs about a millimetre: a strided subsample.
_FIRST_PASS_POINTS = 600
_FINAL_PASS_POINTS = 1200
# RANSAC start of the round fits: a fixed seed keeps the fit a pure function; 128 triples
# find an all-inlier one with certainty even when a handle is 30 % of the points.
_RANSAC_SEED = 0
_RANSAC_SAMPLES = 128
_RANSAC_SCORE_POINTS = 300


# --------------------------------------------------------------------------- helpers


def _arc_coverage(xy: np.ndarray, c: np.ndarray, cam_xy: np.ndarray) -> float:
    """Angular coverage of a round wall in radians.

    A wall is seen as one arc facing the camera, so the coverage is the span between the
    1 % and 99 % quantiles of the points' angles about the axis, measured from the direction
    to the camera; a few stray points that pass as wall behind it do not count.
    """
    if len(xy) < 2:
        return 0.0
    to_cam = math.atan2(cam_xy[1] - c[1], cam_xy[0] - c[0])
    phi = wrap_angles(np.arctan2(xy[:, 1] - c[1], xy[:, 0] - c[0]) - to_cam)
    lo, hi = np.quantile(phi, [_COVERAGE_QUANTILE, 1.0 - _COVERAGE_QUANTILE])
    return float(hi - lo)


# --------------------------------------------------------------------------- circles


def _kasa(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """Algebraic (Kåsa) circle: linear, so it needs no start; biased on short noisy arcs, which
    the geometric refinement removes. Centred and scaled for conditioning."""
    m = xy.mean(axis=0)
    q = xy - m
    s = math.sqrt(float((q * q).sum(axis=1).mean()))
    if s == 0.0:
        raise FitError("all points coincide: no circle is defined")
    q = q / s
    sv = np.linalg.svd(q, compute_uv=False)
    if sv[-1] <= 1e-12 * sv[0]:
        raise FitError("points are collinear: no finite circle fits them")
    A = np.column_stack([q, np.ones(len(q))])
    b = (q * q).sum(axis=1)
    sol = np.linalg.lstsq(A, b, rcond=None)[0]
    cx, cy = sol[0] / 2.0, sol[1] / 2.0
    r2 = sol[2] + cx * cx + cy * cy
    if not r2 > 0.0:
        raise FitError("degenerate circle fit")
    return m + s * np.array([cx, cy]), s * math.sqrt(r2)


def _lm(model, p0: np.ndarray, *, max_iter: int, xtol: float):
    """Levenberg-Marquardt on `model(p) -> (residuals, jacobian thunk)`: Gauss-Newton steps,
    damped only when a step fails to lower the cost. The Jacobian is formed only at accepted
    points. Returns parameters, residuals and JᵀJ there."""
    p = np.asarray(p0, dtype=float)
    res, jac = model(p)
    J = jac()
    cost = float(res @ res)
    lam = 1e-6
    for _ in range(max_iter):
        JtJ = J.T @ J
        g = J.T @ res
        dg = np.diag(np.diag(JtJ))
        while True:
            try:
                step = np.linalg.solve(JtJ + lam * dg, -g)
            except np.linalg.LinAlgError:
                step = None
            if step is not None and np.all(np.isfinite(step)):
                trial = p + step
                res_t, jac_t = model(trial)
                cost_t = float(res_t @ res_t)
                if cost_t <= cost:
                    p, res, cost = trial, res_t, cost_t
                    J = jac_t()
                    lam = max(lam * 0.1, 1e-12)
                    break
            lam *= 10.0
            if lam > 1e10:
                return p, res, J.T @ J
        if np.abs(step).max() <= xtol:
            break
    return p, res, J.T @ J


def _circle_gn(xy: np.ndarray, c0: np.ndarray, r0: float, max_iter: int = 50, xtol: float = 1e-13):
    """Geometric (orthogonal-distance) circle. Returns centre, radius, residuals and JᵀJ at the
    solution (for the covariance). Works in coordinates centred on the points."""
    m = xy.mean(axis=0)
    q = xy - m

    def model(par):
        dx = q[:, 0] - par[0]
        dy = q[:, 1] - par[1]
        rho = np.hypot(dx, dy)

        def jac():
            rr = np.maximum(rho, 1e-300)
            return np.column_stack([-dx / rr, -dy / rr, -np.ones(len(q))])

        return rho - par[2], jac

    p0 = np.array([c0[0] - m[0], c0[1] - m[1], r0], dtype=float)
    p, res, JtJ = _lm(model, p0, max_iter=max_iter, xtol=xtol * (1.0 + abs(r0)))
    return m + p[:2], float(abs(p[2])), res, JtJ


def fit_circle(xy: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Least-squares circle through 2-D points: (centre, radius, RMS orthogonal distance).

    Kåsa gives a start without iterations; the geometric refinement then removes its
    shrinking bias, which on a 60° noisy arc would otherwise be several millimetres.
    Raises FitError for fewer than 3 points or collinear points (ValueError for a malformed array).
    """
    xy = np.asarray(xy, dtype=float)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"xy must be an N×2 array, got shape {xy.shape}")
    xy = xy[np.isfinite(xy).all(axis=1)]
    if len(xy) < 3:
        raise FitError(f"too few points to fit a circle: need at least 3, got {len(xy)}")
    c0, r0 = _kasa(xy)
    c, r, res, _ = _circle_gn(xy, c0, r0)
    return c, r, float(math.sqrt(float(res @ res) / len(res)))


def _radius_cap(xy: np.ndarray, cam_xy: np.ndarray, tol: float, max_radius: float) -> float:
    """Largest radius the points allow: a round wall is seen out to nearly its silhouettes, so
    its radius is at most the half-width of the points across the line of sight. Without
    this, a circle twice the size through a cup's front and its handle fits about as well
    under strong noise."""
    rel = xy - cam_xy
    ang = np.arctan2(rel[:, 1], rel[:, 0])
    mid = math.atan2(float(np.sin(ang).mean()), float(np.cos(ang).mean()))
    lo, hi = np.quantile(wrap_angles(ang - mid), [0.01, 0.99])
    dist = float(np.median(np.hypot(rel[:, 0], rel[:, 1])))
    return min(max_radius, dist * math.sin(0.5 * (hi - lo)) + tol)


def _ransac_circle(xy: np.ndarray, cam_xy: np.ndarray, tol: float, max_radius: float) -> tuple[np.ndarray, float]:
    """Start for the robust circle: among circumcircles of point triples whose centre lies
    behind the arc as the camera sees it and whose radius is at most `max_radius`, the one
    with the least truncated squared error (MSAC, truncated at `tol`).

    A cup's handle can be a quarter of the wall points and sticks out by a radius; a
    least-squares start then lands on a huge circle through body and handle and trimming
    cannot recover. Counting inliers is not enough either: a ±tol band along a flat curve
    covers most of a small body's front plus the handle, so the score must reward tightness.
    The sampling uses a fixed seed, so the fit stays a pure function.
    """
    rng = np.random.default_rng(_RANSAC_SEED)
    sub = xy[:: max(1, len(xy) // _RANSAC_SCORE_POINTS)]
    n = len(sub)
    idx = rng.integers(0, n, size=(_RANSAC_SAMPLES, 3))
    a, b, c = sub[idx[:, 0]], sub[idx[:, 1]], sub[idx[:, 2]]
    # circumcentre of each triple, relative to a
    ba, ca = b - a, c - a
    den = 2.0 * (ba[:, 0] * ca[:, 1] - ba[:, 1] * ca[:, 0])
    ok = np.abs(den) > 1e-12
    den = np.where(ok, den, 1.0)
    nb, nc = (ba * ba).sum(axis=1), (ca * ca).sum(axis=1)
    ux = (ca[:, 1] * nb - ba[:, 1] * nc) / den
    uy = (ba[:, 0] * nc - ca[:, 0] * nb) / den
    centres = a + np.column_stack([ux, uy])
    radii = np.hypot(ux, uy)
    # the camera sees the near side of a round wall: the centre is farther away than the points
    far = np.linalg.norm(centres - cam_xy, axis=1) > np.median(np.linalg.norm(sub - cam_xy, axis=1))
    ok &= far & np.isfinite(radii) & (radii <= max_radius)
    if not ok.any():
        return _kasa(xy)
    centres, radii = centres[ok], radii[ok]
    d = np.hypot(sub[None, :, 0] - centres[:, None, 0], sub[None, :, 1] - centres[:, None, 1]) - radii[:, None]
    cost = np.minimum(d * d, tol * tol).sum(axis=1)
    best = int(np.argmin(cost))
    return centres[best], float(radii[best])


@dataclass(frozen=True)
class _RobustCircle:
    centre: np.ndarray
    radius: float
    inliers: np.ndarray  # mask over the points
    residuals: np.ndarray  # of the inliers
    jtj: np.ndarray  # JᵀJ at the solution, for the covariance
    noise: float  # the wall's noise sigma, from the points inside it (m)
    band: float  # the inlier band it ended with (m)


def _robust_circle(
    xy: np.ndarray,
    cam_xy: np.ndarray,
    inlier_tol: float,
    max_radius: float,
    init=None,
    adaptive: bool = False,
    restarts: int = 0,
) -> _RobustCircle:
    """Circle with outliers (a cup's handle, stray depth pixels) trimmed.

    From the RANSAC start (or `init`), the points within the band are refitted and
    re-selected until stable. The band is `inlier_tol`; with `adaptive` it widens to 3 noise
    sigmas when the wall is noisier. A first pass must not widen: at 6 mm noise a 3-σ band
    takes in most of a 2.5 cm handle, the circle moves towards it, the band widens further and
    the fit runs away. A band narrower than the noise only costs efficiency (it is symmetric
    about the wall), so the narrow pass finds the handle and the wide one, with the handle
    left out, gets the precision back.
    The noise sigma is estimated from the points inside the wall only (median |d| of d < 0):
    what stands out of a wall is all outside, and a scale over both sides would grow with it.
    A start whose very first refinement runs past `max_radius` (the largest round object) is
    no wall: a handle seen side-on is as many points as the body and a small circle through
    its face outscores the body's, but the points in its band (handle and a strip of body) are
    no one circle and pull the refit to a flat one. Up to `restarts` times the start is then
    drawn again from the points outside that band, as sequential RANSAC drops a consensus set
    it has explained (here: shown not to be a wall); the loop keeps every point. A first
    refinement past the cap alone is kept: a can seen through a gap shows less than its width,
    so the cap is under its radius and the refit towards it is right.
    """
    r_cap = _radius_cap(xy, cam_xy, inlier_tol, max_radius)
    c, r = _ransac_circle(xy, cam_xy, inlier_tol, r_cap) if init is None else init
    mask = np.zeros(len(xy), dtype=bool)
    JtJ = None
    band = inlier_tol
    left = np.ones(len(xy), dtype=bool)  # the points a start may still be drawn from
    iteration = 0
    while iteration < _ROBUST_ITERATIONS:
        iteration += 1
        d = np.hypot(xy[:, 0] - c[0], xy[:, 1] - c[1]) - r
        if adaptive:
            inner = d[d < 0.0]
            if len(inner):
                band = max(inlier_tol, _OUTLIER_SIGMAS * MAD_TO_SIGMA * float(np.median(-inner)))
        new = np.abs(d) <= band
        if new.sum() < ABSOLUTE_MIN_POINTS:
            new = np.ones(len(xy), dtype=bool)
        # settled when hardly a point changes side (a wall that is not round never settles
        # exactly, and the loop must not spin on it)
        if JtJ is not None and np.count_nonzero(new != mask) <= _SETTLED_FRACTION * len(xy):
            break
        mask = new
        # a few Gauss-Newton steps per re-selection: the start is close, and the along-ray
        # refinement converges the final inlier set fully anyway
        c_new, r_new, _, JtJ_new = _circle_gn(xy[mask], c, r, max_iter=3, xtol=_FIT_XTOL)
        if r_new > r_cap and JtJ is not None:
            break  # running away (towards a flat wall or a handle): keep the last sound circle
        if r_new > max_radius and restarts > 0:
            left &= ~mask
            if np.count_nonzero(left) >= ABSOLUTE_MIN_POINTS:
                restarts -= 1
                iteration -= 1
                c, r = _ransac_circle(xy[left], cam_xy, inlier_tol, r_cap)
                mask = np.zeros(len(xy), dtype=bool)
                continue
        c, r, JtJ = c_new, r_new, JtJ_new
    d_all = np.hypot(xy[:, 0] - c[0], xy[:, 1] - c[1]) - r
    inner = d_all[d_all < 0.0]
    sigma = MAD_TO_SIGMA * float(np.median(-inner)) if len(inner) else inlier_tol / 3.0
    assert JtJ is not None  # the loop runs at least once and keeps a solved circle
    return _RobustCircle(c, r, mask, d_all[mask], JtJ, sigma, band)


def _circle_along_rays(xy: np.ndarray, cam_xy: np.ndarray, c0: np.ndarray, r0: float, max_iter: int = 15):
    """Refine a circle by the depth error along each point's viewing ray (the sensor's noise
    direction), in the shelf plane.

    An orthogonal-distance fit is biased under such noise: near the silhouettes the noise is
    tangential and, through the curvature, moves both residual and radial direction together,
    which pulls the centre towards the camera and shrinks the radius by several σ²/r (about
    2 mm at 3.5 mm noise for r = 3 cm). Measuring the residual along the ray removes that term.
    Returns centre, radius, residuals and JᵀJ.
    """
    w_all = xy - cam_xy
    s_meas = np.hypot(w_all[:, 0], w_all[:, 1])
    d = w_all / np.maximum(s_meas, 1e-300)[:, None]

    def model(par):
        c = par[:2]
        r = par[2]
        w = cam_xy - c  # centre to camera
        bb = d @ w
        disc = bb * bb - (w @ w - r * r)
        # rays that (just) miss the current circle are linearised at the grazing floor
        root = np.sqrt(np.maximum(disc, (RAY_COS_FLOOR * r) ** 2))
        res = s_meas + bb + root  # measured minus predicted range, -b - root

        def jac():
            # ∂s_hit/∂c = d - (w - b d)/root, ∂s_hit/∂r = -r/root; res = s - s_hit
            J = np.empty((len(xy), 3))
            J[:, :2] = -(d - (w[None, :] - bb[:, None] * d) / root[:, None])
            J[:, 2] = r / root
            return J

        return res, jac

    p, res, JtJ = _lm(model, np.array([c0[0], c0[1], r0], dtype=float), max_iter=max_iter, xtol=_FIT_XTOL)
    return p[:2].copy(), float(abs(p[2])), res, JtJ


@dataclass(frozen=True)
class RoundWall:
    """What the cylinder fit knows, kept so the cup fit and the classifier need not refit:
    `fit_round` and the steps after it are public for classify, which tries the round shapes
    on the same first pass instead of fitting the cylinder twice."""

    p: np.ndarray
    cam: np.ndarray
    h0: float  # the height percentile, before the top is confirmed
    centre: np.ndarray
    radius: float
    height: float
    side_idx: np.ndarray  # indices into p of the side-wall points used
    inliers: np.ndarray  # mask over side_idx
    rms: float
    sigma_xy: float
    arc: float  # radians covered by the inliers
    tol: float  # the caller's inlier band floor (m)
    noise: float  # the wall's noise sigma, from the points inside it (m)
    sigma_r: float = 0.0  # the radius's, from the same covariance as sigma_xy


def _round_from(p, cam, h0, side_idx, cfg: FitConfig, *, init=None, refine=True) -> RoundWall:
    """Round wall through the given side points. With `refine`, the final fit: a widening
    band, then the along-ray refinement. Without, the first pass: a fixed band, good enough
    (≈ 1 mm) to look for a handle, which a refit then leaves out."""
    tol, max_radius = float(cfg.inlier_tol), cfg.max_radius
    if len(side_idx) < ABSOLUTE_MIN_POINTS:
        raise FitError(f"too few side-wall points to fit a round shape: got {len(side_idx)}")
    xy = p[side_idx, :2]
    # the narrow first pass only has to be good to a millimetre: an even subsample does
    sub = xy[:: max(1, len(xy) // _FIRST_PASS_POINTS)]
    if refine:
        if init is None:
            start = _robust_circle(sub, cam[:2], tol, max_radius, restarts=cfg.ransac_restarts)
            init = start.centre, start.radius
        # the inlier selection converges as well on a larger subsample; the final refinement
        # then uses every inlier
        sub = xy[:: max(1, len(xy) // _FINAL_PASS_POINTS)]
        wall = _robust_circle(sub, cam[:2], tol, max_radius, init, adaptive=True, restarts=cfg.ransac_restarts)
        c, r, noise, band = wall.centre, wall.radius, wall.noise, wall.band
        mask = np.abs(np.hypot(xy[:, 0] - c[0], xy[:, 1] - c[1]) - r) <= band
        if mask.sum() < ABSOLUTE_MIN_POINTS:
            mask = np.ones(len(xy), dtype=bool)
        c, r, d, JtJ = _circle_gn(xy[mask], c, r, max_iter=3, xtol=_FIT_XTOL)
        c_ray, r_ray, d_ray, JtJ_ray = _circle_along_rays(xy[mask], cam[:2], c, r)
        # the correction is a bias of a few σ²/r (6 mm at 6 mm noise on r = 2.5 cm); a move
        # by a good part of the radius means the rays were degenerate
        if math.hypot(*(c_ray - c)) <= 0.5 * r and abs(r_ray - r) <= 0.5 * r:
            c, r, d, JtJ = c_ray, r_ray, d_ray, JtJ_ray
    else:
        wall = _robust_circle(sub, cam[:2], tol, max_radius, init, restarts=cfg.ransac_restarts)
        c, r, JtJ, noise = wall.centre, wall.radius, wall.jtj, wall.noise
        d = np.hypot(xy[:, 0] - c[0], xy[:, 1] - c[1]) - r
        mask = np.abs(d) <= tol
        d = d[mask]
    n = int(mask.sum())
    # the inliers' rms understates noise wider than the band; the inner-side scale does not
    rms = max(float(math.sqrt(float(d @ d) / max(n - 3, 1))), noise)
    try:
        cov = rms * rms * np.linalg.inv(JtJ)
        sigma_xy = float(math.sqrt(max(np.linalg.eigvalsh(cov[:2, :2])[-1], 0.0)))
        sigma_r = float(math.sqrt(max(cov[2, 2], 0.0)))
    except np.linalg.LinAlgError:
        sigma_xy = sigma_r = math.inf
    arc = _arc_coverage(xy[mask], c, cam[:2])
    top_idx = np.flatnonzero(p[:, 2] >= h0 - cfg.top_band)
    inside = np.hypot(p[top_idx, 0] - c[0], p[top_idx, 1] - c[1]) < r - max(tol, 3.0 * rms)
    h = top_height(p[top_idx, 2], inside, h0, cfg.min_top_points)
    return RoundWall(p, cam, h0, c, r, h, side_idx, mask, rms, sigma_xy, arc, tol, noise, sigma_r)


def fit_round(points, camera_xyz, cfg: FitConfig, *, refine: bool = True) -> RoundWall:
    """The round wall through an object's side points (the top left out). `refine=False` is
    the quick first pass a handle search starts from; see `_round_from`."""
    p, cam = prepare_points(points, camera_xyz, cfg.min_points)
    h0 = float(np.percentile(p[:, 2], cfg.height_percentile))
    side_idx = np.flatnonzero(p[:, 2] < h0 - cfg.top_band)
    return _round_from(p, cam, h0, side_idx, cfg, refine=refine)


def _diameter_sigma(rd: RoundWall) -> tuple[float, float]:
    return (2.0 * rd.sigma_r, 2.0 * rd.sigma_r)


def cylinder_from_round(rd: RoundWall, residual_trim: float) -> ShapeFit:
    """The cylinder a round wall is when no handle stands out of it."""
    resid = trimmed_rms(cylinder_distance(rd.p, rd.centre, rd.radius, rd.height), residual_trim)
    return ShapeFit(
        "cylinder",
        float(rd.centre[0]),
        float(rd.centre[1]),
        0.0,
        None,
        rd.radius,
        rd.height,
        resid,
        min(rd.arc / (2.0 * math.pi), 1.0),
        rd.sigma_xy,
        UNKNOWN_YAW_SIGMA,
        sigma_extent=_diameter_sigma(rd),
    )


def fit_cylinder(points, camera_xyz, cfg: FitConfig) -> ShapeFit:
    """Upright cylinder: a robust circle through the side-wall points, the top from the z cluster.

    The top disc is left out of the circle because at a grazing view it fills the inside of
    the circle and would pull the radius in. Yaw is meaningless and reported as 0 with the
    sigma of a uniformly unknown angle.

    From `cfg` (the perception `fit` section), of which it reads only these:
    min_points: fewer finite points raise FitError. height_percentile: percentile of z that
    lands in the top's noise cluster. top_band: m; points within this of the top are the top.
    min_top_points: fewer top points inside the outline and the top counts as unseen (the
    height is then the percentile itself). inlier_tol: m; half-width of the wall's inlier band
    (≈ 3 σ of the depth noise; the final pass widens it on noisier walls). max_radius: m; no
    larger circle is considered (the biggest round object). residual_trim: fraction of worst
    points left out of `residual`.
    """
    return cylinder_from_round(fit_round(points, camera_xyz, cfg), cfg.residual_trim)


# --------------------------------------------------------------------------- cups


def _find_handle(rd: RoundWall, handle_margin: float, handle_min_points: int, handle_max_halfangle: float):
    """Indices (into rd.p) of a compact cluster of points standing out of the wall, or None.

    Stray depth points stand out too, but they are isolated (a handle is a sampled surface,
    so each of its points has close neighbours) and scattered in angle; so isolated points are
    dropped first and the handle is the densest angular window of what remains.
    """
    xy = rd.p[rd.side_idx, :2]
    rho = np.hypot(xy[:, 0] - rd.centre[0], xy[:, 1] - rd.centre[1])
    # outside the wall's noise too: on a noisy wall a fixed margin passes whole patches of it
    handle_margin = max(handle_margin, _OUTLIER_SIGMAS * rd.noise)
    cand = np.flatnonzero(rho - rd.radius > handle_margin)
    need = max(handle_min_points, _HANDLE_NEIGHBOURS + 1)
    if len(cand) < need:
        return None
    pts = rd.p[rd.side_idx[cand]]
    nn = cKDTree(pts).query(pts, k=_HANDLE_NEIGHBOURS + 1)[0][:, -1]
    cand = cand[nn <= handle_margin]
    if len(cand) < need:
        return None
    phi = np.arctan2(xy[cand, 1] - rd.centre[1], xy[cand, 0] - rd.centre[0])
    # densest window: a circular running sum over a fine angular histogram
    nbins = 360
    hist = np.bincount(((phi + np.pi) / (2.0 * np.pi) * nbins).astype(int) % nbins, minlength=nbins)
    half = max(1, round(handle_max_halfangle / (2.0 * np.pi) * nbins))
    window = np.convolve(np.concatenate([hist[-half:], hist, hist[:half]]), np.ones(2 * half + 1), "valid")
    best = (int(np.argmax(window)) + 0.5) / nbins * 2.0 * np.pi - np.pi
    for _ in range(2):  # re-centre the window on its members
        members = np.abs(wrap_angles(phi - best)) <= handle_max_halfangle
        best = math.atan2(float(np.sin(phi[members]).mean()), float(np.cos(phi[members]).mean()))
    members = np.abs(wrap_angles(phi - best)) <= handle_max_halfangle
    if members.sum() < handle_min_points:
        return None
    return rd.side_idx[cand[members]]


@dataclass(frozen=True)
class CupBody:
    """A round wall refitted with what looks like a handle left out, and that handle's points."""

    wall: RoundWall
    handle_idx: np.ndarray | None  # indices into wall.p; None when no handle stands out


def round_with_handle(rd: RoundWall, cfg: FitConfig) -> CupBody:
    """The body refitted without the wall next to the handle, and the handle found again.

    The handle's side faces meet the wall, so their points nearest to it pass as wall inliers
    and pull the circle towards the handle (several mm for a handle seen side-on); leaving out
    the wall in the handle's angular window and height range removes them.
    """
    top_band, handle_max_halfangle = cfg.top_band, cfg.handle_max_halfangle
    idx = _find_handle(rd, cfg.handle_margin, cfg.handle_min_points, handle_max_halfangle)
    if idx is None:
        return CupBody(_round_from(rd.p, rd.cam, rd.h0, rd.side_idx, cfg, init=(rd.centre, rd.radius)), None)
    c = rd.centre
    hp = rd.p[idx]
    dirn = math.atan2(float((hp[:, 1] - c[1]).mean()), float((hp[:, 0] - c[0]).mean()))
    side = rd.p[rd.side_idx]
    phi = np.arctan2(side[:, 1] - c[1], side[:, 0] - c[0])
    in_window = (
        (np.abs(wrap_angles(phi - dirn)) <= handle_max_halfangle)
        & (side[:, 2] >= hp[:, 2].min() - top_band)
        & (side[:, 2] <= hp[:, 2].max() + top_band)
    )
    keep = rd.side_idx[~in_window]
    try:
        body = _round_from(rd.p, rd.cam, rd.h0, keep, cfg, init=(c, rd.radius))
    except FitError:
        return CupBody(_round_from(rd.p, rd.cam, rd.h0, rd.side_idx, cfg, init=(rd.centre, rd.radius)), idx)
    # the handle is looked for among all wall points again, around the refitted body
    full = RoundWall(
        body.p,
        body.cam,
        body.h0,
        body.centre,
        body.radius,
        body.height,
        rd.side_idx,
        np.ones(len(rd.side_idx), dtype=bool),
        body.rms,
        body.sigma_xy,
        body.arc,
        body.tol,
        body.noise,
        body.sigma_r,
    )
    idx2 = _find_handle(full, cfg.handle_margin, cfg.handle_min_points, handle_max_halfangle)
    return CupBody(body, idx2 if idx2 is not None else idx)


def _handle_direction(off: np.ndarray, view_yaw: float, max_offset: float) -> float:
    """Handle yaw from its points (offsets from the cup axis in the shelf plane).

    The centroid direction is unbiased when the handle is seen end-on, but seen side-on only
    the near side face shows and the centroid is off by atan(half width / reach), about 6° for
    a 1 cm handle. The side face is elongated along the handle, so then the principal axis of
    the points is the better estimate (it is parallel to the handle whatever the offset); end-on
    it is meaningless. The axis is blended in with weight sin⁴ of the angle between handle and
    line of sight (lower powers trust it too early), and only if it lies within `max_offset`
    of the centroid direction: under strong noise along the rays the points of a side face
    seen broadside spread across the handle, and the axis turns by up to 90°. On synthetic
    views (2 mm noise) this cuts the median error from 4.7° (centroid) to 1.3°, max 7.8° to 6°.
    """
    cen = off.mean(axis=0)
    yaw_c = math.atan2(cen[1], cen[0])
    if len(off) < 3:
        return yaw_c
    _, vec = np.linalg.eigh(np.cov(off.T))
    delta = math.remainder(math.atan2(vec[1, 1], vec[0, 1]) - yaw_c, math.pi)  # the axis has no sign
    if abs(delta) > max_offset:
        return yaw_c
    return wrap_angle(yaw_c + math.sin(yaw_c - view_yaw) ** 4 * delta)


@dataclass(frozen=True)
class HandleBox:
    """A cup handle's solid: an upright box about (cx, cy), its long axis at `yaw` (pointing out
    of the cup), rooted inside the wall. What the shape choice scores the handle's points against."""

    cx: float
    cy: float
    yaw: float
    half_length: float
    half_width: float
    zlo: float
    zhi: float


@dataclass(frozen=True)
class CupFit:
    """A cup's fit, and its handle's solid when the handle was seen."""

    fit: ShapeFit
    handle: HandleBox | None


def cup_from_round(body: CupBody, cfg: FitConfig) -> CupFit:
    """The cup a refitted body and its handle points make (a hidden handle when there are none)."""
    rd, handle_idx = body.wall, body.handle_idx
    residual_trim, unseen_handle_sigma_yaw = cfg.residual_trim, cfg.unseen_handle_sigma_yaw
    c, r, h = rd.centre, rd.radius, rd.height
    wall = cylinder_distance(rd.p, c, r, h)
    coverage = min(rd.arc / (2.0 * math.pi), 1.0)
    if handle_idx is None:
        # A handle the camera cannot see is most likely hidden behind the body, i.e. pointing
        # away from the camera; that is the best guess, with the caller's (large) sigma.
        yaw = math.atan2(c[1] - rd.cam[1], c[0] - rd.cam[0])
        return CupFit(
            ShapeFit(
                "cup",
                float(c[0]),
                float(c[1]),
                wrap_angle(yaw),
                None,
                r,
                h,
                trimmed_rms(wall, residual_trim),
                coverage,
                rd.sigma_xy,
                float(unseen_handle_sigma_yaw),
                handle_seen=False,
                sigma_extent=_diameter_sigma(rd),
            ),
            None,
        )
    hp = rd.p[handle_idx]
    off = hp[:, :2] - c
    cen = off.mean(axis=0)
    yaw = _handle_direction(off, math.atan2(c[1] - rd.cam[1], c[0] - rd.cam[0]), cfg.handle_max_halfangle)
    ex = np.array([math.cos(yaw), math.sin(yaw)])
    radial = off @ ex
    lateral = off @ np.array([-ex[1], ex[0]])
    q = cfg.edge_quantile
    # the (1 - q) quantile of the radial reach sits beyond the handle's end by the noise along
    # the handle times the normal quantile; seen end-on that is ~2 σ (8 mm at 4 mm noise)
    view = math.atan2(c[1] - rd.cam[1], c[0] - rd.cam[0])
    along = abs(math.cos(yaw - view)) * rd.noise * NormalDist().inv_cdf(1.0 - q)
    reach = max(float(np.quantile(radial, 1.0 - q)) - along, r)
    length = reach - r
    lat_lo, lat_hi = np.quantile(lateral, [q, 1.0 - q])
    width = float(lat_hi - lat_lo)
    zlo, zhi = np.quantile(hp[:, 2], [q, 1.0 - q])
    # handle solid: radially from 0.5 r (it is rooted in the wall) to the reach
    start = 0.5 * r
    ey = np.array([-ex[1], ex[0]])
    mid = c + ex * 0.5 * (start + reach) + ey * 0.5 * (lat_lo + lat_hi)
    box = HandleBox(float(mid[0]), float(mid[1]), yaw, 0.5 * (reach - start), 0.5 * width, float(zlo), float(zhi))
    d = rd.p[:, :2] - mid
    handle = box_distance(d @ ex, d @ ey, rd.p[:, 2], box.half_length, box.half_width, box.zlo, box.zhi, bottom=True)
    resid = trimmed_rms(np.minimum(wall, handle), residual_trim)
    rho_h = max(float(np.linalg.norm(cen)), r)
    # the centre's error over the lever arm, plus the handle points' spread across it, which
    # bounds how far an unseen side face can have moved the direction
    sigma_yaw = math.hypot(rd.sigma_xy, float(lateral.std())) / rho_h
    return CupFit(
        ShapeFit(
            "cup",
            float(c[0]),
            float(c[1]),
            wrap_angle(yaw),
            None,
            r,
            h,
            resid,
            coverage,
            rd.sigma_xy,
            sigma_yaw,
            handle_seen=True,
            handle_length=length,
            handle_width=width,
            sigma_extent=_diameter_sigma(rd),
        ),
        box,
    )


def fit_cup(points, camera_xyz, cfg: FitConfig) -> ShapeFit:
    """Cup: the body is the robust cylinder (the handle is trimmed from it as outliers, then the
    wall beside the handle is left out of a refit); the handle is the compact cluster of points
    standing out of the wall, and the yaw is the direction of its centroid from the axis,
    corrected towards the handle points' principal axis when the handle is seen side-on.
    Without a visible handle `handle_seen` is False, the yaw points away from the camera (where
    a hidden handle most likely is) and sigma_yaw is `unseen_handle_sigma_yaw`.

    From `cfg`, what fit_cylinder reads, plus: edge_quantile: quantile taken as the handle's ends (robust
    max). handle_margin: m outside the wall a point must be to belong to the handle (above the
    noise, ≈ 2-3 σ; never less than 3 σ of the wall's measured noise, and also the radius
    within which a handle point must have close neighbours). handle_min_points: fewer such
    points in one direction is no handle. handle_max_halfangle: rad; half-width of the angular
    window (about the axis) the handle must fit in; also the most the handle points' principal
    axis may differ from their centroid direction to be used. unseen_handle_sigma_yaw: rad;
    sigma_yaw when no handle is seen.
    """
    return cup_from_round(round_with_handle(fit_round(points, camera_xyz, cfg, refine=False), cfg), cfg).fit
