"""One RGB-D frame to a scene file: cloud, instances, shape fits, target, valid layout.

The reachable directions are not computed here: they follow from the fitted shapes and the
gripper stroke through the graspability model, exactly as for any other scene file.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from shelfpick.cell import cell_workspace
from shelfpick.config import Config, OcclusionConfig
from shelfpick.errors import ConfigError, FitError, PerceptionError
from shelfpick.frame import Frame
from shelfpick.perception.appearance import Look, hsv_image, look_of
from shelfpick.perception.classify import classify_and_fit
from shelfpick.perception.cloud import instance_points, shelf_cloud
from shelfpick.perception.scene_build import build_scene, choose_target, make_valid
from shelfpick.perception.segment import Instance, instances
from shelfpick.perception.shape_fit import ShapeFit
from shelfpick.perception.threads import perception_threads
from shelfpick.scene import PoseSigma, Scene, SceneObject


@dataclass
class Detection:
    instance: Instance
    fit: ShapeFit
    object_id: str = ""
    view: int = 0  # index of the frame the instance was seen in
    truncated: bool = False  # the instance runs into the image border: the frame cut it off
    looks: list[Look] = field(default_factory=list)  # its colours in each view that saw it (fusion adds views)
    surface: np.ndarray | None = None  # the shelf-plane (x, y) of the points its fit read (fusion: fragments)


@dataclass
class Perceived:
    scene: Scene
    detections: list[Detection]
    rejected: list[str]  # instances dropped, with why (too small, fit failed)
    time_s: float


@dataclass
class ViewDetections:
    """One frame's detections before a scene is assembled: what fusing views works on."""

    detections: list[Detection]
    objects: list[SceneObject]  # the fitted object of each detection, id not yet given
    rejected: list[str]
    board_z: float = 0.0  # the board's height in the frame's world, as the view found it (fits are above it)


def occlusion(depth_m: np.ndarray, pixels: np.ndarray, ring_px: int, jump: float) -> tuple[float, np.ndarray]:
    """(share of the instance's outline where something nearer stands right beside it, per
    instance pixel: such a nearer surface stands within ring_px of it).

    There the object goes on behind the occluder, so a fitted extent ending there is only a
    lower bound: the box fit uses the flags for that, and the share raises the pose_sigma.
    Worked in a window around the instance: the morphology only ever looks 2·ring_px beyond
    it, and on the whole image it cost tens of ms per frame."""
    pad = 2 * ring_px + 1
    h, w = depth_m.shape
    r0, c0 = max(0, int(pixels[:, 0].min()) - pad), max(0, int(pixels[:, 1].min()) - pad)
    r1, c1 = min(h, int(pixels[:, 0].max()) + pad + 1), min(w, int(pixels[:, 1].max()) + pad + 1)
    depth = depth_m[r0:r1, c0:c1]
    local = pixels - np.array([r0, c0])
    mask = np.zeros(depth.shape, np.uint8)
    mask[local[:, 0], local[:, 1]] = 1
    kernel = np.ones((2 * ring_px + 1, 2 * ring_px + 1), np.uint8)
    ring = (cv2.dilate(mask, kernel) > 0) & (mask == 0)
    inst = np.where(mask > 0, depth, np.inf).astype(np.float32)
    nearest = cv2.erode(inst, kernel)  # the instance's nearest depth around each pixel
    occluding = ring & (depth > 0) & (depth < nearest - jump)
    fraction = float(occluding.sum()) / float(ring.sum()) if ring.any() else 0.0
    beside = (cv2.dilate(occluding.astype(np.uint8), kernel) > 0) & (mask > 0)
    return fraction, beside[local[:, 0], local[:, 1]]


def to_object(fit: ShapeFit, color: np.ndarray, occluded: float, occ: OcclusionConfig) -> SceneObject:
    sxy = float(fit.sigma_xy)
    if occluded > occ.min_fraction:
        sxy = max(sxy, occ.sigma_xy)
    sigma = PoseSigma(sxy, sxy, float(fit.sigma_yaw), tuple(float(v) for v in fit.sigma_extent))
    col = tuple(float(c) for c in np.clip(color, 0.0, 1.0))
    if fit.shape == "box":
        return SceneObject(
            "?", "box", fit.x, fit.y, fit.yaw, size=tuple(float(v) for v in fit.size), color=col, pose_sigma=sigma
        )
    return SceneObject(
        "?",
        fit.shape,
        fit.x,
        fit.y,
        fit.yaw if fit.shape == "cup" else 0.0,
        radius=float(fit.radius),
        height=float(fit.height),
        color=col,
        pose_sigma=sigma,
    )


def at_border(pixels: np.ndarray, frame: Frame, border_px: int) -> bool:
    h, w = frame.intrinsics.height, frame.intrinsics.width
    rows, cols = pixels[:, 0], pixels[:, 1]
    return bool(
        rows.min() < border_px or cols.min() < border_px or rows.max() >= h - border_px or cols.max() >= w - border_px
    )


def detect(frame: Frame, config: Config, view: int = 0) -> ViewDetections:
    """The objects one frame shows, fitted, with a pose_sigma each; no target or ids yet; by the
    configured detector (perception.detector, perception/detectors.py).

    A frame from a kind of camera the network never saw in training (`detector.views`: the
    shipped weights know the tripods, not the wrist camera's near, high view) goes the
    geometric way whatever the detector: a network out of its distribution finds objects that
    are not there, the fits do not depend on the viewpoint."""
    if config.perception.detector != "geometric" and frame.camera in config.detector.views:
        from shelfpick.perception.detector_infer import detect_learned

        return detect_learned(frame, config, view, refine=config.perception.detector == "hybrid")
    return detect_geometric(frame, config, view)


def detect_geometric(frame: Frame, config: Config, view: int = 0) -> ViewDetections:
    """Segmentation at depth and colour jumps, and a shape fitted to each part."""
    p = config.perception
    ws = config.cell.workspace
    cloud = shelf_cloud(
        frame,
        ws.x,
        ws.y,
        config.cloud_z_max,
        p.cloud.surface_clearance,
        p.cloud.crop_margin,
        p.cloud.plane_band,
        p.cloud.plane_distance,
        p.cloud.median_px,
        p.cloud.seed,
    )
    camera_xyz = frame.world_from_camera[:3, 3]
    parts = instances(
        cloud.points,
        frame.rgb,
        cloud.objects,
        camera=camera_xyz,
        top_percentile=p.fit.height_percentile,
        look=p.look,
        fit_points=cloud.raw,
        **p.segment.model_dump(),
    )
    occ = p.occlusion
    depth = frame.depth_m
    hsv = hsv_image(frame.rgb)
    detections, objects, rejected = [], [], []
    for inst in parts:
        # a few thousand points pin a shape down as well as twenty thousand, at a fraction of the time
        stride = max(1, -(-len(inst.points) // p.max_fit_points))
        pts = instance_points(frame, inst.pixels, p.cloud.fit_window_px)[::stride].astype(np.float64)
        pts[:, 2] -= cloud.board_z
        occluded, hidden = occlusion(depth, inst.pixels, occ.ring_px, occ.jump)
        try:
            fit = classify_and_fit(
                pts, camera_xyz, p.fit, pixel_angle=1.0 / frame.intrinsics.fx, occluded=hidden[::stride]
            )
        except FitError as exc:
            rejected.append(f"instance of {len(pts)} points: {exc}")
            continue
        detections.append(
            Detection(
                inst,
                fit,
                view=view,
                truncated=at_border(inst.pixels, frame, p.fuse.border_px),
                looks=[look_of(hsv, inst.pixels, view, p.look, frame.rgb)],
                surface=pts[:, :2].copy(),
            )
        )
        objects.append(to_object(fit, inst.color, occluded, occ))
    return ViewDetections(detections, objects, rejected, cloud.board_z)


def _target_index(objects: list[SceneObject], detections: list[Detection], config: Config, image) -> int:
    """The target among the detections by the configured rule; a photo given (`image`) names it
    by rule `image` whatever the config says."""
    from shelfpick.perception.target_image import TargetImage, choose_by_image, read_target_image

    t = config.perception.target
    if image is not None or t.rule == "image":
        if image is None:
            if t.image is None:
                raise ConfigError("perception.target.rule 'image' needs perception.target.image (or --target-image)")
            image = read_target_image(t.image)
        elif not isinstance(image, TargetImage):
            image = TargetImage.of_array(image)
        return choose_by_image(objects, [d.looks for d in detections], image, t, config.perception.look)
    return choose_target(
        objects, [d.instance.color for d in detections], t.rule, t.color, t.max_color_distance, t.position
    )


def assemble(seen: ViewDetections, config: Config, t0: float, target_image=None) -> Perceived:
    """Detections to a valid scene: the target by the configured rule (or the photo
    `target_image`: a `TargetImage` or an RGB array), overlaps separated, ids in reading order."""
    p = config.perception
    ws = cell_workspace(config.cell)
    detections, objects = seen.detections, seen.objects
    if not detections:
        raise PerceptionError("no objects were detected in the shelf volume")
    t = p.target
    try:
        target = _target_index(objects, detections, config, target_image)
    except PerceptionError as exc:
        exc.detections = detections  # what was seen is still worth evaluating
        raise
    objects = make_valid(objects, ws, p.layout.step, p.layout.max_iterations, config.model.geometry_eps)
    scene = build_scene(objects, target, ws, config.cell.robot.base, t.id)
    # same order as build_scene's ids
    order = sorted(range(len(objects)), key=lambda i: (round(objects[i].x, 3), round(objects[i].y, 3)))
    for obj, i in zip(scene.objects, order):
        detections[i].object_id = obj.id
    return Perceived(scene, detections, seen.rejected, time.perf_counter() - t0)


@perception_threads
def perceive(frame: Frame, config: Config, target_image=None) -> Perceived:
    """One frame to a scene; `target_image` (a `TargetImage` or an RGB array) names the target
    by its look instead of the configured rule."""
    from shelfpick.perception.handle_space import rule_out_hidden_handles

    t0 = time.perf_counter()
    seen = detect(frame, config)
    seen = rule_out_hidden_handles(seen, [(frame, seen.board_z)], config.perception.hidden_handle)
    return assemble(seen, config, t0, target_image)


@perception_threads
def perceive_views(frames: list[Frame], config: Config, target_image=None) -> Perceived:
    """Several frames of one still scene (a look-around from different poses) perceived as one:
    an object hidden in one view may be seen in another, and each object keeps the fit from
    the view that pinned it down best. `target_image` as for `perceive`: the closed loop passes
    the simulator's target texture here."""
    from shelfpick.perception.fuse import fuse_views
    from shelfpick.perception.handle_space import rule_out_hidden_handles

    if not frames:
        raise PerceptionError("no frames to perceive")
    t0 = time.perf_counter()
    views = [detect(f, config, view=i) for i, f in enumerate(frames)]
    fused = fuse_views(views, config.perception.fuse)
    # a handle no view saw may yet be ruled out by what the views saw through, in all of them
    looked = [(f, v.board_z) for f, v in zip(frames, views)]
    return assemble(rule_out_hidden_handles(fused, looked, config.perception.hidden_handle), config, t0, target_image)


def yaw_error(shape: str, a: float, b: float) -> float:
    """Yaw difference in degrees modulo the shape's symmetry (boxes 180°, square boxes 90°)."""
    period = math.pi if shape == "box" else 2 * math.pi
    d = (a - b) % period
    return math.degrees(min(d, period - d))
