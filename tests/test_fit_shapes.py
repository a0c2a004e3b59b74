"""Shape fits on synthetic views with known answers.

The views are ray-cast: rays from the camera through a pixel grid (every second pixel of the
simulated D435i), first hit on the object, depth noise along the ray. That samples exactly the
surfaces whose outward normal faces the camera (dot(n, camera - p) > 0) and the top when the
camera is above it, and also gets a cup's handle/body occlusion right, which per-face sampling
would not. Rays meeting a surface farther than 78° from its normal give no depth, as on the
real sensor (configs/camera.yaml).
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shelfpick.perception.fit_shapes import (
    UNKNOWN_YAW_SIGMA,
    ShapeFit,
    classify_and_fit,
    fit_box,
    fit_circle,
    fit_cup,
    fit_cylinder,
)

CAMERA = np.array([0.0, -0.42, 0.36])
PIXEL_RAD = 2.0 / 610.0
GRAZING_DEG = 78.0

COMMON = dict(min_points=10, height_percentile=98.0, top_band=0.005, min_top_points=30, inlier_tol=0.006,
              residual_trim=0.05)
BOX = dict(COMMON, edge_quantile=0.02, min_face_points=30, prior_depth=0.06,
           prior_depth_sigma=0.02)
CYL = dict(COMMON, max_radius=0.08)
CUP = dict(CYL, edge_quantile=0.02, handle_margin=0.005, handle_min_points=15,
           handle_max_halfangle=math.radians(25.0), unseen_handle_sigma_yaw=math.radians(60.0))
ALL = dict(BOX, **CUP, min_arc=math.radians(90.0), round_residual_ratio=0.9)


# --------------------------------------------------------------------------- synthetic views

def _rays(cam, target, half_angle, step):
    f = target - cam
    f = f / np.linalg.norm(f)
    right = np.cross(f, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    n = int(math.ceil(half_angle / step))
    a = np.tan(np.arange(-n, n + 1) * step)
    ax, ay = np.meshgrid(a, a)
    d = f + ax.reshape(-1, 1) * right + ay.reshape(-1, 1) * up
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _hit_box(o, d, cx, cy, yaw, hx, hy, zlo, zhi):
    """First hit of rays on an upright box: t (inf on a miss) and the world normal there."""
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # local -> world
    ol = (o - np.array([cx, cy, 0.0])) @ rot
    dl = d @ rot
    lo = np.array([-hx, -hy, zlo])
    hi = np.array([hx, hy, zhi])
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo - ol) / dl
        t2 = (hi - ol) / dl
    tn = np.minimum(t1, t2)
    tf = np.maximum(t1, t2)
    tn = np.where(np.isnan(tn), -np.inf, tn)
    tf = np.where(np.isnan(tf), np.inf, tf)
    axis = np.argmax(tn, axis=1)
    tmin = tn.max(axis=1)
    tmax = tf.min(axis=1)
    hit = (tmin <= tmax) & (tmin > 0)
    nl = np.zeros_like(dl)
    nl[np.arange(len(dl)), axis] = -np.sign(dl[np.arange(len(dl)), axis])
    return np.where(hit, tmin, np.inf), nl @ rot.T


def _hit_cylinder(o, d, cx, cy, r, h):
    ox, oy = o[0] - cx, o[1] - cy
    A = d[:, 0] ** 2 + d[:, 1] ** 2
    B = 2.0 * (ox * d[:, 0] + oy * d[:, 1])
    C = ox * ox + oy * oy - r * r
    disc = B * B - 4.0 * A * C
    with np.errstate(invalid="ignore", divide="ignore"):
        ts = (-B - np.sqrt(disc)) / (2.0 * A)
    zs = o[2] + ts * d[:, 2]
    side_ok = (disc >= 0) & (ts > 0) & (zs >= 0) & (zs <= h)
    with np.errstate(divide="ignore", invalid="ignore"):
        tt = (h - o[2]) / d[:, 2]
    pt = o + tt[:, None] * d
    top_ok = (d[:, 2] < 0) & (tt > 0) & (np.hypot(pt[:, 0] - cx, pt[:, 1] - cy) <= r)
    ts = np.where(side_ok, ts, np.inf)
    tt = np.where(top_ok, tt, np.inf)
    t = np.minimum(ts, tt)
    p = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d
    n = np.zeros_like(d)
    n[:, 0] = (p[:, 0] - cx) / r
    n[:, 1] = (p[:, 1] - cy) / r
    on_top = tt <= ts
    n[on_top] = [0.0, 0.0, 1.0]
    return t, n


def _handle_box(obj):
    r, hl, hw, h = obj["r"], obj["hl"], obj["hw"], obj["h"]
    start, end = 0.5 * r, r + hl
    mid = 0.5 * (start + end)
    zc = 0.55 * h
    return (obj["x"] + mid * math.cos(obj["yaw"]), obj["y"] + mid * math.sin(obj["yaw"]), obj["yaw"],
            0.5 * (end - start), 0.5 * hw, zc - 0.3 * h, zc + 0.3 * h)


def render(obj, rng, *, cam=CAMERA, sigma=None, outlier_frac=0.0, step=PIXEL_RAD):
    """World points the camera sees of `obj`, and a mask of those on a cup's handle.

    sigma: depth noise along the ray in m; None is the sensor's 0.01·z². Outliers are flying
    pixels: a seen point moved along its ray by up to ±5 cm.
    """
    cam = np.asarray(cam, float)
    h = obj["h"]
    if obj["shape"] == "box":
        reach = 0.5 * math.hypot(obj["a"], obj["b"])
    else:
        reach = obj["r"] + (obj.get("hl", 0.0) if obj["shape"] == "cup" else 0.0)
    target = np.array([obj["x"], obj["y"], 0.5 * h])
    dist = np.linalg.norm(target - cam)
    half = math.atan(math.hypot(reach, 0.5 * h) / dist) * 1.15
    d = _rays(cam, target, half, step)
    if obj["shape"] == "box":
        t, n = _hit_box(cam, d, obj["x"], obj["y"], obj["yaw"], 0.5 * obj["a"], 0.5 * obj["b"], 0.0, h)
        part = np.zeros(len(t), bool)
    else:
        t, n = _hit_cylinder(cam, d, obj["x"], obj["y"], obj["r"], h)
        part = np.zeros(len(t), bool)
        if obj["shape"] == "cup":
            th, nh = _hit_box(cam, d, *_handle_box(obj))
            part = th < t
            t = np.where(part, th, t)
            n = np.where(part[:, None], nh, n)
    cos_inc = -(d * n).sum(axis=1)
    keep = np.isfinite(t) & (cos_inc >= math.cos(math.radians(GRAZING_DEG)))
    t, d, part = t[keep], d[keep], part[keep]
    s = 0.01 * t * t if sigma is None else np.full(len(t), float(sigma))
    t = t + rng.normal(0.0, 1.0, len(t)) * s
    k = int(round(outlier_frac * len(t)))
    if k:
        idx = rng.choice(len(t), k, replace=False)
        t[idx] += rng.uniform(-0.05, 0.05, k)
    return cam + t[:, None] * d, part


def box_obj(x, y, yaw, a, b, h):
    return dict(shape="box", x=x, y=y, yaw=yaw, a=a, b=b, h=h)


def cyl_obj(x, y, r, h):
    return dict(shape="cylinder", x=x, y=y, yaw=0.0, r=r, h=h)


def cup_obj(x, y, yaw, r, h, hl=0.025, hw=0.01):
    return dict(shape="cup", x=x, y=y, yaw=yaw, r=r, h=h, hl=hl, hw=hw)


def yaw_err_mod90(yaw_fit, yaw_true):
    return abs(math.remainder(yaw_fit - yaw_true, math.pi / 2))


def size_in_frame(fit_yaw, true_yaw, a, b):
    """(a, b) of the true box expressed along the fitted yaw's axes."""
    k = round((fit_yaw - true_yaw) / (math.pi / 2))
    return (b, a) if k % 2 else (a, b)
