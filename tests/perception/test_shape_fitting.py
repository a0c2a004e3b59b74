"""Shape fits on synthetic views with known answers.

The views are ray-cast (shelfpick.datasets.synthetic_views) through every second pixel of the
simulated D435i; rays meeting a surface farther than 78° from its normal give no depth, as on
the real sensor (configs/camera.yaml).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from shelfpick.config import FitConfig
from shelfpick.datasets.synthetic_views import render as render_view
from shelfpick.errors import FitError
from shelfpick.perception.box_fit import fit_box
from shelfpick.perception.classify import classify_and_fit
from shelfpick.perception.round_fit import fit_circle, fit_cup, fit_cylinder
from shelfpick.perception.shape_fit import UNKNOWN_YAW_SIGMA, ShapeFit

CAMERA = np.array([0.0, -0.42, 0.36])
PIXEL_RAD = 2.0 / 610.0
GRAZING_DEG = 78.0
NOISE_PER_M2 = 0.01

# what the perception `fit` section would hold; the tests use one set throughout
FIT = FitConfig(
    min_points=10,
    height_percentile=98.0,
    top_band=0.005,
    min_top_points=30,
    inlier_tol=0.006,
    residual_trim=0.05,
    edge_quantile=0.02,
    min_face_points=30,
    trusted_incidence=math.radians(GRAZING_DEG - 4.0),
    prior_depth=0.06,
    prior_depth_sigma=0.02,
    max_radius=0.08,
    ransac_restarts=1,
    min_radius=0.01,
    handle_margin=0.005,
    handle_min_points=15,
    handle_max_halfangle=math.radians(25.0),
    unseen_handle_sigma_yaw=math.radians(60.0),
    min_arc=math.radians(90.0),
    round_residual_ratio=1.0,
    guessed_arc=math.radians(90.0),
    guessed_round_ratio=0.85,
    round_family_max_ratio=1.5,
    edge_loss_px=0.0,
)


def fit_with(**changes) -> FitConfig:
    """FIT with some values changed, validated as a config file's would be."""
    return FitConfig(**(FIT.model_dump() | changes))


PROPERTY = settings(max_examples=50, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])


# --------------------------------------------------------------------------- synthetic views


def render(obj, rng, *, cam=CAMERA, sigma=None, outlier_frac=0.0, step=PIXEL_RAD):
    """World points the camera sees of `obj` (the simulated D435i's grazing limit and noise),
    and a mask of those on a cup's handle."""
    return render_view(
        obj,
        rng,
        cam=cam,
        step=step,
        grazing_deg=GRAZING_DEG,
        noise_per_m2=NOISE_PER_M2,
        sigma=sigma,
        outlier_frac=outlier_frac,
    )


def box_obj(x, y, yaw, a, b, h):
    return {"shape": "box", "x": x, "y": y, "yaw": yaw, "a": a, "b": b, "h": h}


def cyl_obj(x, y, r, h):
    return {"shape": "cylinder", "x": x, "y": y, "yaw": 0.0, "r": r, "h": h}


def cup_obj(x, y, yaw, r, h, hl=0.025, hw=0.01):
    return {"shape": "cup", "x": x, "y": y, "yaw": yaw, "r": r, "h": h, "hl": hl, "hw": hw}


def yaw_err_mod90(yaw_fit, yaw_true):
    return abs(math.remainder(yaw_fit - yaw_true, math.pi / 2))


def size_in_frame(fit_yaw, true_yaw, a, b):
    """(a, b) of the true box expressed along the fitted yaw's axes."""
    k = round((fit_yaw - true_yaw) / (math.pi / 2))
    return (b, a) if k % 2 else (a, b)


def top_corners(obj) -> np.ndarray:
    """The four corners of a box's top, world frame."""
    c, s = math.cos(obj["yaw"]), math.sin(obj["yaw"])
    return np.array(
        [
            [
                obj["x"] + sx * obj["a"] / 2 * c - sy * obj["b"] / 2 * s,
                obj["y"] + sx * obj["a"] / 2 * s + sy * obj["b"] / 2 * c,
                obj["h"],
            ]
            for sx in (-1, 1)
            for sy in (-1, 1)
        ]
    )


def top_max_incidence(obj, cam) -> float:
    """Largest incidence (rad) at which the camera sees a corner of a box's top."""
    return max(math.acos((cam - corner)[2] / np.linalg.norm(cam - corner)) for corner in top_corners(obj))


def centre_error(fit: ShapeFit, obj) -> float:
    return math.hypot(fit.x - obj["x"], fit.y - obj["y"])


def in_half_open_pi(yaw: float) -> bool:
    return -math.pi < yaw <= math.pi


# --------------------------------------------------------------------------- fit_circle


@pytest.mark.parametrize("arc_deg", [60.0, 120.0, 180.0])
def test_fit_circle_is_exact_on_an_exact_arc(arc_deg):
    t = np.radians(np.linspace(10.0, 10.0 + arc_deg, 40))
    xy = np.column_stack([0.12 + 0.031 * np.cos(t), -0.07 + 0.031 * np.sin(t)])
    c, r, rms = fit_circle(xy)
    assert np.allclose(c, [0.12, -0.07], atol=1e-9, rtol=0.0)
    assert abs(r - 0.031) < 1e-9
    assert rms < 1e-9


def test_fit_circle_geometric_refinement_removes_the_short_arc_bias():
    # on a 60° arc with noise the algebraic fit alone shrinks the radius; the geometric one is
    # unbiased: the mean over many draws sits on the truth
    rng = np.random.default_rng(1)
    radii = []
    for _ in range(200):
        t = rng.uniform(0.0, math.radians(60.0), 200)
        rr = 0.03 + rng.normal(0.0, 0.001, len(t))
        radii.append(fit_circle(np.column_stack([rr * np.cos(t), rr * np.sin(t)]))[1])
    assert abs(np.mean(radii) - 0.03) < 3e-4


@pytest.mark.parametrize(
    "xy, error, match",
    [
        (np.zeros((2, 2)), FitError, "at least 3"),
        (np.column_stack([np.linspace(0, 1, 10), 2 * np.linspace(0, 1, 10)]), FitError, "collinear"),
        (np.zeros((5, 3)), ValueError, "N×2"),  # a malformed argument is no failed fit
    ],
)
def test_fit_circle_rejects_what_has_no_circle(xy, error, match):
    with pytest.raises(error, match=match):
        fit_circle(xy)


# --------------------------------------------------------------------------- boxes, by hand


def test_axis_aligned_box_seen_from_the_front():
    # 0.10 × 0.06 × 0.15 at (0.05, 0.2): the camera (x = 0) sees the front face and, edge-on,
    # not the left one; the depth must come from the top
    obj = box_obj(0.05, 0.2, 0.0, 0.10, 0.06, 0.15)
    pts, _ = render(obj, np.random.default_rng(0))
    fit = fit_box(pts, CAMERA, FIT, pixel_angle=PIXEL_RAD)
    assert fit.shape == "box"
    assert yaw_err_mod90(fit.yaw, 0.0) < math.radians(1.0)
    assert -math.pi / 4 < fit.yaw <= math.pi / 4
    assert centre_error(fit, obj) < 0.003
    a, b, h = fit.size
    assert abs(a - 0.10) < 0.004 and abs(b - 0.06) < 0.004 and abs(h - 0.15) < 0.003
    # only the front face (a long) of the perimeter 2 (a + b) is seen
    assert fit.visible_fraction == pytest.approx(0.10 / 0.32, abs=0.02)
    assert fit.sigma_xy < 0.003 and fit.sigma_yaw < math.radians(1.0)


def test_silhouette_edge_loss_is_given_back_at_each_span_end():
    # a 10 cm × 6 cm box at 30°, both side faces and the top seen, with the 1.5 mm next to every
    # vertical edge missing (what the sensor's edge dropout and the segmenter's cut take in a
    # depth image). Each axis's near end is a seen face's plane, which that does not move; its
    # far end is a span's end and sits 1.5 mm inside, so both extents read 1.5 mm short
    obj = box_obj(0.05, 0.2, math.radians(30.0), 0.10, 0.06, 0.15)
    pts, _ = render(obj, np.random.default_rng(12), sigma=1e-4)
    c, s = math.cos(obj["yaw"]), math.sin(obj["yaw"])
    lu = (pts[:, 0] - obj["x"]) * c + (pts[:, 1] - obj["y"]) * s
    lv = -(pts[:, 0] - obj["x"]) * s + (pts[:, 1] - obj["y"]) * c
    lost = 0.0015
    on_u, on_v = np.abs(np.abs(lu) - 0.05) < 5e-4, np.abs(np.abs(lv) - 0.03) < 5e-4  # on a side face
    pts = pts[~((~on_u & (np.abs(lu) > 0.05 - lost)) | (~on_v & (np.abs(lv) > 0.03 - lost)))]
    told = 1.5 * PIXEL_RAD * float(np.linalg.norm(CAMERA - np.median(pts, axis=0)))
    # a pixel angle at which 1.5 pixels are the 1.5 mm lost, at the object's range
    angle = lost / told * PIXEL_RAD
    blind = fit_box(pts, CAMERA, FIT, pixel_angle=PIXEL_RAD)
    fit = fit_box(pts, CAMERA, fit_with(edge_loss_px=1.5), pixel_angle=angle)
    ta, tb = size_in_frame(fit.yaw, obj["yaw"], 0.10, 0.06)
    assert blind.size[0] - ta < -0.001 and blind.size[1] - tb < -0.001
    assert fit.size[0] == pytest.approx(ta, abs=0.0005) and fit.size[1] == pytest.approx(tb, abs=0.0005)
    assert centre_error(fit, obj) < centre_error(blind, obj)


def test_box_at_yaw_30_degrees():
    obj = box_obj(0.05, 0.2, math.radians(30.0), 0.10, 0.06, 0.15)
    pts, _ = render(obj, np.random.default_rng(1))
    fit = fit_box(pts, CAMERA, FIT, pixel_angle=PIXEL_RAD)
    assert yaw_err_mod90(fit.yaw, obj["yaw"]) < math.radians(1.0)
    assert centre_error(fit, obj) < 0.003
    ta, tb = size_in_frame(fit.yaw, obj["yaw"], 0.10, 0.06)
    assert abs(fit.size[0] - ta) < 0.004 and abs(fit.size[1] - tb) < 0.004
    assert max(fit.sigma_extent) < FIT.prior_depth_sigma / 2  # both faces seen: both extents measured
    assert fit.visible_fraction == pytest.approx(0.5, abs=0.02)  # two faces: half the perimeter


def test_box_yaw_is_canonical_and_its_size_follows():
    # a box turned by 90° + 10° is the same box turned by 10° with a and b swapped
    obj = box_obj(-0.05, 0.2, math.radians(100.0), 0.11, 0.05, 0.14)
    fit = fit_box(render(obj, np.random.default_rng(2))[0], CAMERA, FIT, pixel_angle=PIXEL_RAD)
    assert fit.yaw == pytest.approx(math.radians(10.0), abs=math.radians(1.0))
    assert fit.size[0] == pytest.approx(0.05, abs=0.004)
    assert fit.size[1] == pytest.approx(0.11, abs=0.004)


def test_box_depth_falls_back_to_the_prior_when_nothing_shows_it():
    # camera below the top and square on to the front face: no top, no side face
    obj = box_obj(0.0, 0.2, 0.0, 0.08, 0.05, 0.15)
    cam = np.array([0.0, -0.42, 0.10])
    pts, _ = render(obj, np.random.default_rng(3), cam=cam)
    fit = fit_box(pts, cam, FIT, pixel_angle=PIXEL_RAD)
    assert fit.size[0] == pytest.approx(0.08, abs=0.004)
    assert fit.size[1] == pytest.approx(FIT.prior_depth, abs=1e-9)
    front = obj["y"] - obj["b"] / 2
    assert fit.y == pytest.approx(front + FIT.prior_depth / 2, abs=0.003)
    assert abs(fit.x - obj["x"]) < 0.003
    assert fit.sigma_xy >= FIT.prior_depth_sigma / 2
    # the width is measured (both its ends from the front face's span), the depth is the prior's
    assert fit.sigma_extent[0] < FIT.prior_depth_sigma / 2
    assert fit.sigma_extent[1] == pytest.approx(FIT.prior_depth_sigma, rel=0.1)
    seen = fit_box(render(obj, np.random.default_rng(3))[0], CAMERA, FIT, pixel_angle=PIXEL_RAD)
    assert seen.sigma_xy < fit.sigma_xy / 3
    assert max(seen.sigma_extent) < FIT.prior_depth_sigma / 2  # the top spans the depth in the higher view


def test_box_top_cut_short_by_the_grazing_limit_only_bounds_the_depth():
    # the camera is only 10 cm above the top: beyond 0.47 m the top is too grazing for depth,
    # so only its near 2 cm are seen. Taking that as the depth would put the box 3.5 cm short.
    obj = box_obj(0.0, 0.07, 0.0, 0.08, 0.09, 0.20)
    cam = np.array([0.0, -0.42, 0.30])
    pts, _ = render(obj, np.random.default_rng(4), cam=cam)
    fit = fit_box(pts, cam, FIT, pixel_angle=PIXEL_RAD)
    naive = fit_box(pts, cam, fit_with(trusted_incidence=math.pi / 2), pixel_angle=PIXEL_RAD)
    assert naive.size[1] < 0.04  # what the top alone shows
    assert fit.size[1] == pytest.approx(FIT.prior_depth, abs=1e-9)
    assert fit.sigma_xy >= FIT.prior_depth_sigma / 2
    assert abs(fit.y - obj["y"]) < abs(naive.y - obj["y"])


# --------------------------------------------------------------------------- round shapes, by hand


def sample_cylinder_arc(x, y, r, h, arc_deg, rng, cam=CAMERA, n_side=1200, n_top=300):
    """Wall points over `arc_deg` facing the camera plus the top disc, noise along the rays."""
    phi0 = math.atan2(cam[1] - y, cam[0] - x)
    phi = phi0 + np.radians(rng.uniform(-arc_deg / 2, arc_deg / 2, n_side))
    side = np.column_stack([x + r * np.cos(phi), y + r * np.sin(phi), rng.uniform(0.0, h, n_side)])
    rho = r * np.sqrt(rng.uniform(0.0, 1.0, n_top))
    ang = rng.uniform(-np.pi, np.pi, n_top)
    top = np.column_stack([x + rho * np.cos(ang), y + rho * np.sin(ang), np.full(n_top, h)])
    p = np.vstack([side, top])
    ray = p - cam
    rng_ = np.linalg.norm(ray, axis=1, keepdims=True)
    return p + (0.01 * rng_**2) * rng.normal(0.0, 1.0, (len(p), 1)) * ray / rng_


def test_cylinder_seen_over_150_degrees():
    pts = sample_cylinder_arc(0.05, 0.2, 0.03, 0.12, 150.0, np.random.default_rng(5))
    fit = fit_cylinder(pts, CAMERA, FIT)
    assert fit.shape == "cylinder"
    assert abs(fit.radius - 0.03) < 0.002
    assert math.hypot(fit.x - 0.05, fit.y - 0.2) < 0.003
    assert abs(fit.height - 0.12) < 0.003
    assert fit.visible_fraction == pytest.approx(150.0 / 360.0, abs=0.03)
    assert fit.yaw == 0.0 and fit.sigma_yaw == UNKNOWN_YAW_SIGMA
    assert fit.size is None
    # the diameter's sigma: small for 150° of wall, but there, and the same on both axes
    assert 0.0 < fit.sigma_extent[0] == fit.sigma_extent[1] < 0.002


def test_cylinder_from_a_ray_cast_view_with_stray_pixels():
    obj = cyl_obj(-0.08, 0.25, 0.025, 0.17)
    pts, _ = render(obj, np.random.default_rng(6), outlier_frac=0.04)
    fit = fit_cylinder(pts, CAMERA, FIT)
    assert centre_error(fit, obj) < 0.003
    assert abs(fit.radius - obj["r"]) < 0.002
    assert abs(fit.height - obj["h"]) < 0.003
    assert 0.0 < fit.sigma_xy < 0.002


def test_cup_whose_handle_faces_the_camera():
    x, y = 0.05, 0.2
    yaw = math.atan2(CAMERA[1] - y, CAMERA[0] - x)
    obj = cup_obj(x, y, yaw, 0.032, 0.11)
    pts, part = render(obj, np.random.default_rng(7))
    assert part.sum() > 50
    fit = fit_cup(pts, CAMERA, FIT)
    assert fit.handle_seen
    assert abs(math.remainder(fit.yaw - yaw, 2 * math.pi)) < math.radians(5.0)
    assert centre_error(fit, obj) < 0.003
    assert abs(fit.radius - 0.032) < 0.002
    assert fit.handle_length == pytest.approx(obj["hl"], abs=0.005)
    assert fit.sigma_yaw < math.radians(10.0)


def test_cup_whose_handle_is_seen_side_on():
    # only the near side face of the handle shows: its centroid is off by ~6°, the fit is not
    x, y = -0.05, 0.2
    yaw = math.atan2(CAMERA[1] - y, CAMERA[0] - x) + math.pi / 2
    obj = cup_obj(x, y, yaw, 0.032, 0.11)
    pts, _ = render(obj, np.random.default_rng(8), sigma=0.002)
    fit = fit_cup(pts, CAMERA, FIT)
    assert fit.handle_seen
    assert abs(math.remainder(fit.yaw - yaw, 2 * math.pi)) < math.radians(5.0)
    assert centre_error(fit, obj) < 0.003


def test_cup_whose_side_on_handle_is_as_many_points_as_its_body():
    # a recorded view's shape (printed N = 10, scene seed 163312383): 165° of a 32 mm wall and as
    # many points on the handle's side face, a strip 36-60 mm out from the axis, seen side-on.
    # A circle through the strip and a little of the body scores best as a start, and its first
    # refit runs away to a flat wall past max_radius; drawn again from the points outside that
    # circle's band, the start is the body's
    cam = np.array([0.183, -0.509, 0.34])
    rng = np.random.default_rng(7)
    n = 370
    a = np.radians(rng.uniform(-150.0, 15.0, n))
    rho = 0.032 + rng.normal(0.0, 0.0015, n)
    wall = np.column_stack([rho * np.cos(a), rho * np.sin(a), rng.uniform(0.0, 0.10, n)])
    strip = np.column_stack([rng.uniform(0.036, 0.060, n), rng.normal(0.004, 0.002, n), rng.uniform(0.02, 0.08, n)])
    pts = np.vstack([wall, strip])
    fit = fit_cup(pts, cam, FIT)
    assert fit.handle_seen
    assert abs(fit.radius - 0.032) < 0.002 and math.hypot(fit.x, fit.y) < 0.002
    assert abs(fit.yaw) < math.radians(3.0)  # the strip points along +x
    # without the second draw the run-away start stands
    assert fit_cup(pts, cam, fit_with(ransac_restarts=0)).radius > FIT.max_radius


def test_cup_whose_handle_is_hidden_says_so():
    x, y = 0.0, 0.2
    away = math.atan2(y - CAMERA[1], x - CAMERA[0])
    obj = cup_obj(x, y, away, 0.033, 0.11)
    pts, part = render(obj, np.random.default_rng(9))
    assert part.sum() == 0
    fit = fit_cup(pts, CAMERA, FIT)
    assert not fit.handle_seen
    assert fit.sigma_yaw == FIT.unseen_handle_sigma_yaw
    assert fit.handle_length is None
    assert abs(math.remainder(fit.yaw - away, 2 * math.pi)) < math.radians(1.0)  # the best guess
    assert centre_error(fit, obj) < 0.003
    # and a plain cylinder fitted as a cup has no handle either
    plain = fit_cup(render(cyl_obj(x, y, 0.03, 0.12), np.random.default_rng(10), outlier_frac=0.03)[0], CAMERA, FIT)
    assert not plain.handle_seen


# --------------------------------------------------------------------------- classification, by hand


@pytest.mark.parametrize(
    "obj, shape",
    [
        (box_obj(0.05, 0.2, 0.0, 0.10, 0.06, 0.15), "box"),
        (box_obj(-0.1, 0.15, 0.7, 0.04, 0.035, 0.12), "box"),  # small, corner-on
        (cyl_obj(0.1, 0.25, 0.02, 0.18), "cylinder"),  # thin
        (cyl_obj(-0.05, 0.2, 0.035, 0.11), "cylinder"),
        (cup_obj(0.0, 0.2, -2.0, 0.033, 0.11), "cup"),
    ],
)
def test_classify_by_hand(obj, shape):
    pts, _ = render(obj, np.random.default_rng(11), sigma=0.002, outlier_frac=0.02)
    fit = classify_and_fit(pts, CAMERA, FIT, pixel_angle=PIXEL_RAD)
    assert fit.shape == shape
    assert centre_error(fit, obj) < 0.004


def test_points_standing_out_of_a_wall_are_no_handle_when_another_source_says_no_cup():
    """The cup of the hand-made case above, its handle seen: with `cup=False` (the network sure
    it is no cup) the same points are the cylinder of its body, the handle's points left as
    outliers; the body's fit is the cup's."""
    obj = cup_obj(0.0, 0.2, -2.0, 0.033, 0.11)
    pts, part = render(obj, np.random.default_rng(11), sigma=0.002, outlier_frac=0.02)
    assert part.sum() > 50  # the handle shows
    as_cup = classify_and_fit(pts, CAMERA, FIT, pixel_angle=PIXEL_RAD)
    no_cup = classify_and_fit(pts, CAMERA, FIT, pixel_angle=PIXEL_RAD, cup=False)
    assert as_cup.shape == "cup" and as_cup.handle_seen
    assert no_cup.shape == "cylinder"
    assert centre_error(no_cup, obj) < 0.004 and abs(no_cup.radius - 0.033) < 0.002
    # a box stays a box either way
    slab = box_obj(0.05, 0.2, 0.0, 0.10, 0.06, 0.15)
    pts, _ = render(slab, np.random.default_rng(11), sigma=0.002, outlier_frac=0.02)
    assert classify_and_fit(pts, CAMERA, FIT, pixel_angle=PIXEL_RAD, cup=False).shape == "box"


def test_a_cylinder_cut_to_80_degrees_of_wall_is_a_cylinder_above_min_arc_and_a_box_below():
    """An occluder in front leaves 80° of a cylinder's wall (1 mm noise, as the averaged depth
    gives at the back of the shelf): within the configured 75° it is the round fit it plainly
    is; with 90° it has to be the box."""
    rng = np.random.default_rng(12)
    x, y, r, h = 0.05, 0.2, 0.03, 0.12
    phi = math.atan2(CAMERA[1] - y, CAMERA[0] - x) + np.radians(rng.uniform(-40.0, 40.0, 1500))
    rho = r + rng.normal(0.0, 0.001, len(phi))
    side = np.column_stack([x + rho * np.cos(phi), y + rho * np.sin(phi), rng.uniform(0.0, h, len(phi))])
    disc = r * np.sqrt(rng.uniform(0.0, 1.0, 300)), rng.uniform(-np.pi, np.pi, 300)
    top = np.column_stack([x + disc[0] * np.cos(disc[1]), y + disc[0] * np.sin(disc[1]), np.full(300, h)])
    pts = np.vstack([side, top])
    fit = classify_and_fit(pts, CAMERA, fit_with(min_arc=math.radians(75.0)), pixel_angle=PIXEL_RAD)
    assert fit.shape == "cylinder" and abs(fit.radius - r) < 0.002
    assert classify_and_fit(pts, CAMERA, FIT, pixel_angle=PIXEL_RAD).shape == "box"


# --------------------------------------------------------------------------- properties

CAM_DZ = (-0.03, 0.02)
cams = st.tuples(st.floats(-0.08, 0.08), st.floats(-0.03, 0.03), st.floats(*CAM_DZ))
# how far (m) the derived camera height keeps the farthest top corner inside the trusted incidence
TOP_CLEARANCE = 1e-3


H_RANGE = (0.10, 0.18)


@st.composite
def boxes_with_their_top_in_view(draw):
    """A box and a camera (the usual tripod offsets) that sees all of the box's top within the
    trusted incidence (the depth must come from the top; the prior fallback has its own test).
    The height is drawn within what the camera can see the top of, not filtered for: the top's
    farthest corner, `reach` away on the floor plan, is seen within the incidence below a
    height of cam_z - reach / tan(incidence). Over these ranges that limit is never below the
    lowest box (reach at most ~0.8 m, cam_z at least 0.33 m, tan 74° = 3.5), so only tall boxes
    at the back are drawn lower. Filtering threw most draws away; lifting the camera instead
    made views the tripod never has."""
    x, y, yaw = draw(st.floats(-0.15, 0.15)), draw(st.floats(0.05, 0.25)), draw(st.floats(-math.pi, math.pi))
    a, b = draw(st.floats(0.04, 0.12)), draw(st.floats(0.03, 0.07))
    cam = CAMERA + np.array(draw(cams))
    reach = float(np.hypot(*(top_corners(box_obj(x, y, yaw, a, b, 0.0))[:, :2] - cam[:2]).T).max())
    highest = min(H_RANGE[1], cam[2] - reach / math.tan(FIT.trusted_incidence) - TOP_CLEARANCE)
    assert highest >= H_RANGE[0], "the ranges above let the camera see every top"
    h = draw(st.floats(H_RANGE[0], highest))
    return box_obj(x, y, yaw, a, b, h), cam


@PROPERTY
@given(view=boxes_with_their_top_in_view(), seed=st.integers(0, 2**32 - 1))
def test_box_property(view, seed):
    obj, cam = view
    x, y, yaw, a, b, h = (obj[k] for k in ("x", "y", "yaw", "a", "b", "h"))
    assert top_max_incidence(obj, cam) < FIT.trusted_incidence  # by construction
    pts, _ = render(obj, np.random.default_rng(seed), cam=cam, sigma=0.002, outlier_frac=0.02)
    fit = fit_box(pts, cam, FIT, pixel_angle=PIXEL_RAD)
    assert centre_error(fit, obj) <= 0.005
    assert yaw_err_mod90(fit.yaw, yaw) <= math.radians(3.0)
    assert -math.pi / 4 < fit.yaw <= math.pi / 4
    ta, tb = size_in_frame(fit.yaw, yaw, a, b)
    assert abs(fit.size[0] - ta) <= 0.005 and abs(fit.size[1] - tb) <= 0.005
    assert abs(fit.size[2] - h) <= 0.003
    assert 0.0 < fit.visible_fraction <= 0.5 + 1e-9
    assert classify_and_fit(pts, cam, FIT, pixel_angle=PIXEL_RAD).shape == "box"


@PROPERTY
@given(
    x=st.floats(-0.15, 0.15),
    y=st.floats(0.05, 0.3),
    r=st.floats(0.02, 0.035),
    h=st.floats(0.10, 0.20),
    dcam=cams,
    seed=st.integers(0, 2**32 - 1),
)
def test_cylinder_property(x, y, r, h, dcam, seed):
    cam = CAMERA + np.array(dcam)
    obj = cyl_obj(x, y, r, h)
    pts, _ = render(obj, np.random.default_rng(seed), cam=cam, sigma=0.002, outlier_frac=0.02)
    fit = fit_cylinder(pts, cam, FIT)
    assert centre_error(fit, obj) <= 0.005
    assert abs(fit.radius - r) <= 0.003
    assert 0.3 < fit.visible_fraction <= 0.5
    assert classify_and_fit(pts, cam, FIT, pixel_angle=PIXEL_RAD).shape == "cylinder"


@PROPERTY
@given(
    x=st.floats(-0.15, 0.15),
    y=st.floats(0.05, 0.3),
    yaw=st.floats(-math.pi, math.pi),
    r=st.floats(0.03, 0.036),
    h=st.floats(0.10, 0.12),
    hl=st.floats(0.02, 0.03),
    hw=st.floats(0.008, 0.012),
    dcam=cams,
    seed=st.integers(0, 2**32 - 1),
)
def test_cup_property(x, y, yaw, r, h, hl, hw, dcam, seed):
    cam = CAMERA + np.array(dcam)
    obj = cup_obj(x, y, yaw, r, h, hl, hw)
    pts, part = render(obj, np.random.default_rng(seed), cam=cam, sigma=0.002, outlier_frac=0.02)
    fit = fit_cup(pts, cam, FIT)
    assert centre_error(fit, obj) <= 0.005
    assert abs(fit.radius - r) <= 0.003
    assert in_half_open_pi(fit.yaw)
    shape = classify_and_fit(pts, cam, FIT, pixel_angle=PIXEL_RAD).shape
    if part.sum() >= 60:  # a handle in plain view must be found, and point the right way
        assert fit.handle_seen and shape == "cup"
        assert abs(math.remainder(fit.yaw - yaw, 2 * math.pi)) <= math.radians(8.0)
    elif part.sum() == 0:
        assert not fit.handle_seen and shape == "cylinder"
    else:
        assert shape in ("cup", "cylinder")


# --------------------------------------------------------------------------- contract


def _box(pts, cam):
    return fit_box(pts, cam, FIT, pixel_angle=PIXEL_RAD)


def _classified(pts, cam):
    return classify_and_fit(pts, cam, FIT, pixel_angle=PIXEL_RAD)


def _cylinder(pts, cam):
    return fit_cylinder(pts, cam, FIT)


def _cup(pts, cam):
    return fit_cup(pts, cam, FIT)


FITS = [_box, _cylinder, _cup, _classified]


@pytest.mark.parametrize("fn", FITS)
def test_too_few_points_is_a_clear_error(fn):
    pts = np.random.default_rng(0).uniform(0.0, 0.1, (9, 3))
    with pytest.raises(FitError, match="too few points.*at least 10.*got 9"):
        fn(pts, CAMERA)
    # non-finite rows do not count
    pts = np.vstack([pts, np.full((20, 3), np.nan)])
    with pytest.raises(FitError, match="got 9"):
        fn(pts, CAMERA)


@pytest.mark.parametrize("fn", FITS)
def test_bad_shapes_are_rejected(fn):
    with pytest.raises(ValueError, match="N×3"):
        fn(np.zeros((50, 2)), CAMERA)
    with pytest.raises(ValueError, match="camera_xyz"):
        fn(np.random.default_rng(0).uniform(0.0, 0.1, (50, 3)), [0.0, 1.0])


@pytest.mark.parametrize("fn", [fit_box, fit_cylinder, fit_cup, classify_and_fit])
def test_thresholds_come_only_from_a_complete_config(fn):
    pts, _ = render(box_obj(0.0, 0.2, 0.3, 0.08, 0.05, 0.12), np.random.default_rng(0))
    with pytest.raises(TypeError):
        fn(pts, CAMERA)  # no config: no threshold has a default
    some = FIT.model_dump()
    some.pop("inlier_tol")
    with pytest.raises(ValidationError):
        FitConfig(**some)


@pytest.mark.parametrize("fn", [fit_box, classify_and_fit])
def test_the_pixel_angle_is_the_callers(fn):
    pts, _ = render(box_obj(0.0, 0.2, 0.3, 0.08, 0.05, 0.12), np.random.default_rng(0))
    with pytest.raises(TypeError):
        fn(pts, CAMERA, FIT)  # a property of the frame, so no default either
    with pytest.raises(TypeError):
        fn(pts, CAMERA, FIT, PIXEL_RAD)  # keyword-only


@pytest.mark.parametrize("fn", FITS)
def test_pure_deterministic_and_does_not_touch_its_input(fn):
    pts, _ = render(cup_obj(0.02, 0.22, 1.0, 0.032, 0.11), np.random.default_rng(12), outlier_frac=0.02)
    before = pts.copy()
    first, second = fn(pts, CAMERA), fn(pts, CAMERA)
    assert first == second
    assert np.array_equal(pts, before)
    assert in_half_open_pi(first.yaw)
    assert first.residual >= 0.0 and 0.0 <= first.visible_fraction <= 1.0
    assert first.sigma_xy > 0.0 and first.sigma_yaw > 0.0


def test_order_of_points_does_not_matter_much():
    obj = box_obj(0.03, 0.18, 0.4, 0.09, 0.05, 0.14)
    pts, _ = render(obj, np.random.default_rng(13), sigma=0.002)
    a = fit_box(pts, CAMERA, FIT, pixel_angle=PIXEL_RAD)
    b = fit_box(pts[np.random.default_rng(0).permutation(len(pts))], CAMERA, FIT, pixel_angle=PIXEL_RAD)
    assert math.hypot(a.x - b.x, a.y - b.y) < 0.001
    assert yaw_err_mod90(a.yaw, b.yaw) < math.radians(0.5)


def test_a_sliver_of_a_box_is_no_pencil():
    """The 8 mm of a box turned 45° that peek out past an occluder at its left: a thin strip
    around the corner, which also fits a cylinder of 4.5 mm radius. A round fit under
    min_radius is not believed, so the sliver stays a box (a pencil's disc would leave most of
    the box's footprint free for the planner to drive through)."""
    obj = box_obj(0.0, 0.25, math.radians(45), 0.06, 0.05, 0.14)
    pts, _ = render(obj, np.random.default_rng(0))
    sliver = pts[pts[:, 0] < pts[:, 0].min() + 0.008]
    loose = classify_and_fit(sliver, CAMERA, fit_with(min_radius=1e-6), pixel_angle=PIXEL_RAD)
    assert loose.shape == "cylinder" and loose.radius < 0.006
    assert classify_and_fit(sliver, CAMERA, FIT, pixel_angle=PIXEL_RAD).shape == "box"


def test_a_top_cut_short_by_an_occluder_only_bounds_the_depth():
    """A box 8 × 5 cm seen face-on: only its top spans the depth. Something taller in front hides
    the back half of the top. Unflagged, the half top reads as a 2.5 cm deep box; with the points
    along the cut flagged as beside an occluder, the span is a lower bound and the prior depth
    (6 cm) stands, with the prior's sigma."""
    obj = box_obj(0.0, 0.25, 0.0, 0.08, 0.05, 0.14)
    pts, _ = render(obj, np.random.default_rng(0), sigma=0.001)
    on_top = pts[:, 2] > obj["h"] - 0.003
    keep = ~on_top | (pts[:, 1] < obj["y"])
    pts, on_top = pts[keep], on_top[keep]
    flags = on_top & (pts[:, 1] > obj["y"] - 0.005)
    blind = fit_box(pts, CAMERA, FIT, pixel_angle=PIXEL_RAD)
    told = fit_box(pts, CAMERA, FIT, pixel_angle=PIXEL_RAD, occluded=flags)
    assert blind.size[1] == pytest.approx(0.025, abs=0.004)
    assert told.size[1] == pytest.approx(FIT.prior_depth, abs=0.002)
    assert told.size[0] == pytest.approx(0.08, abs=0.004) and told.sigma_xy > blind.sigma_xy
    with pytest.raises(ValueError, match="one flag per point"):
        fit_box(pts, CAMERA, FIT, pixel_angle=PIXEL_RAD, occluded=flags[:-1])


def wall_arc(rng, x, y, r, h, half_arc_deg, noise):
    """Points on `half_arc_deg` to either side of a cylinder's wall facing the camera, nothing
    of its top: what is left of a can half hidden behind its neighbours."""
    phi = math.atan2(CAMERA[1] - y, CAMERA[0] - x) + np.radians(rng.uniform(-half_arc_deg, half_arc_deg, 1500))
    rho = r + rng.normal(0.0, noise, len(phi))
    return np.column_stack([x + rho * np.cos(phi), y + rho * np.sin(phi), rng.uniform(0.0, h, len(phi))])


def test_a_cylinder_with_55_degrees_of_wall_seen_is_round_against_a_box_that_guessed_its_depth():
    """55° of a can's wall and no top (a can 40 % visible between neighbours): the box fit
    measures the width and takes the depth from the prior; the circle is measured and explains
    the depths far better, so from `guessed_arc` (40°) it stands; below `min_arc` alone (the rule
    off) the box is returned."""
    pts = wall_arc(np.random.default_rng(21), 0.05, 0.2, 0.033, 0.12, 27.5, 0.001)
    box = fit_box(pts, CAMERA, FIT, pixel_angle=PIXEL_RAD)
    assert max(box.sigma_extent) >= FIT.prior_depth_sigma  # the box guessed an extent
    on = fit_with(min_arc=math.radians(75.0), guessed_arc=math.radians(40.0))
    fit = classify_and_fit(pts, CAMERA, on, pixel_angle=PIXEL_RAD)
    assert fit.shape == "cylinder" and abs(fit.radius - 0.033) < 0.003
    assert classify_and_fit(pts, CAMERA, fit_with(min_arc=math.radians(75.0)), pixel_angle=PIXEL_RAD).shape == "box"
    # nor does the short wall make a flat face round: a box seen face-on stays a box
    slab, _ = render(box_obj(0.05, 0.2, 0.0, 0.08, 0.05, 0.12), np.random.default_rng(21), sigma=0.001)
    assert classify_and_fit(slab, CAMERA, on, pixel_angle=PIXEL_RAD).shape == "box"


def test_a_box_the_network_calls_round_is_a_box_when_the_cylinder_explains_its_depths_far_worse():
    """A 50 × 48 mm box seen across a corner: a circle of 3 cm through its two faces covers 160°
    of "wall" (its far corner a "handle"), so with the network sure it is round (family
    "round") the round fit was taken, a cup, or with the network sure it is no cup a cylinder;
    its depth residual is more than `round_family_max_ratio` × the box's, so the box is."""
    obj = box_obj(0.05, 0.2, 0.6, 0.05, 0.048, 0.13)
    pts, _ = render(obj, np.random.default_rng(2), sigma=0.002)
    cfg = fit_with(min_arc=math.radians(75.0))
    loose = fit_with(min_arc=math.radians(75.0), round_family_max_ratio=1e3)
    for cup, round_shape in ((True, "cup"), (False, "cylinder")):
        fit = classify_and_fit(pts, CAMERA, cfg, pixel_angle=PIXEL_RAD, family="round", cup=cup)
        assert fit.shape == "box" and abs(fit.size[2] - 0.13) < 0.003
        assert classify_and_fit(pts, CAMERA, loose, pixel_angle=PIXEL_RAD, family="round", cup=cup).shape == round_shape
    # a cylinder the network calls round stays one
    can, _ = render(cyl_obj(0.05, 0.2, 0.03, 0.12), np.random.default_rng(2), sigma=0.002)
    assert classify_and_fit(can, CAMERA, cfg, pixel_angle=PIXEL_RAD, family="round", cup=False).shape == "cylinder"
