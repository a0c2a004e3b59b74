"""The learned detector on one frame: the network's dense votes to object instances, and those
to the Detections the rest of perception (fuse, assemble) works on.

Instances are the peaks of the centre votes counted on a grid in the board's plane: every
object pixel votes for its object's centre, so the votes of one object land together however
many colours it wears, and two objects that touch vote for two centres a few centimetres
apart. Each object's class, yaw and size are the votes of its pixels pooled; its full
resolution pixels are those whose (upsampled) vote lands nearest its centre.

`learned` returns the pooled amodal box as the shape; `hybrid` refits each instance's points
with the geometric fits, the network's class deciding box against round where it is sure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from shelfpick.config import Config, DetectorDecode
from shelfpick.errors import FitError
from shelfpick.frame import Frame
from shelfpick.perception.appearance import hsv_image, look_of
from shelfpick.perception.detector_input import filtered_depth, network_input, pixels_to_world, shelf_mask
from shelfpick.perception.handle_join import join_handles
from shelfpick.perception.perceive import Detection, ViewDetections, at_border, occlusion, to_object
from shelfpick.perception.segment import Instance
from shelfpick.perception.shape_fit import UNKNOWN_YAW_SIGMA, ShapeFit
from shelfpick.perception.split_join import join_split

__all__ = [
    "LearnedObject",
    "decode",
    "detect_learned",
    "dominant_colour",
    "fit_hints",
    "learned_objects",
    "run_network",
]


@dataclass
class LearnedObject:
    """One decoded instance: class probabilities (box, cylinder, cup), the amodal box, the
    full-resolution pixels, and how much of the amodal box's silhouette those pixels cover."""

    probs: np.ndarray
    x: float
    y: float
    yaw: float  # a box's a axis, a cup's handle direction
    size: tuple[float, float, float]  # a, b, h (round: the diameter twice)
    pixels: np.ndarray
    coverage: float

    @property
    def shape(self) -> str:
        from shelfpick.perception.detector_net import CLASSES

        return CLASSES[int(np.argmax(self.probs))]


_threads_set = False


def _with_weights_settings(config: Config, settings: dict) -> Config:
    """The config with the input and target scalings the weights were trained under."""
    from shelfpick.config import DetectorInput, DetectorTargets

    d = config.detector
    update = {"input": DetectorInput(**settings["input"]), "targets": DetectorTargets(**settings["targets"])}
    return config.model_copy(update={"detector": d.model_copy(update=update)})


def run_network(frame: Frame, config: Config, depth: np.ndarray | None = None):
    """(config as the weights want it, network input, raw outputs 13×h×w as numpy)."""
    global _threads_set
    import torch

    from shelfpick.perception.detector_net import load_detector

    loaded = load_detector(config.detector.weights)
    if not _threads_set:
        torch.set_num_threads(config.detector.threads)
        _threads_set = True
    config = _with_weights_settings(config, loaded.settings)
    inp = network_input(frame, config, depth)
    with torch.inference_mode():
        out = loaded.net(torch.from_numpy(inp.image)[None])[0].numpy()
    return config, inp, out


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


def _softmax(x: np.ndarray, axis: int) -> np.ndarray:
    e = np.exp(x - x.max(axis=axis, keepdims=True))
    return e / e.sum(axis=axis, keepdims=True)


@dataclass(frozen=True)
class _VoteGrid:
    """The cells votes are counted on: the workspace with the crop margin and assign radius."""

    x0: float
    y0: float
    cell: float
    nx: int
    ny: int

    @classmethod
    def of(cls, config: Config) -> _VoteGrid:
        dc, ws = config.detector.decode, config.cell.workspace
        margin = config.perception.cloud.crop_margin + dc.assign_radius
        x0, y0 = ws.x[0] - margin, ws.y[0] - margin
        nx = int(math.ceil((ws.x[1] + margin - x0) / dc.vote_cell))
        ny = int(math.ceil((ws.y[1] + margin - y0) / dc.vote_cell))
        return cls(x0, y0, dc.vote_cell, nx, ny)

    def cells(self, votes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ix = np.floor((votes[:, 0] - self.x0) / self.cell).astype(np.int64)
        iy = np.floor((votes[:, 1] - self.y0) / self.cell).astype(np.int64)
        inside = (ix >= 0) & (ix < self.nx) & (iy >= 0) & (iy < self.ny)
        return ix, iy, inside

    def owners(self, centres: np.ndarray, radius: float) -> np.ndarray:
        """Per cell the index of the nearest centre within `radius` of the cell's middle, -1 for none."""
        table = np.full((self.ny, self.nx), -1, np.int64)
        best = np.full((self.ny, self.nx), radius * radius, np.float64)
        reach = int(math.ceil(radius / self.cell)) + 1
        for k, (cx, cy) in enumerate(centres):
            # only the cells within reach of this centre can be its
            i0, j0 = int((cx - self.x0) / self.cell), int((cy - self.y0) / self.cell)
            xs = slice(max(0, i0 - reach), min(self.nx, i0 + reach + 1))
            ys = slice(max(0, j0 - reach), min(self.ny, j0 + reach + 1))
            gx = self.x0 + (np.arange(xs.start, xs.stop) + 0.5) * self.cell
            gy = self.y0 + (np.arange(ys.start, ys.stop) + 0.5) * self.cell
            if len(gx) == 0 or len(gy) == 0:
                continue
            d2 = (gx[None, :] - cx) ** 2 + (gy[:, None] - cy) ** 2
            closer = d2 <= best[ys, xs]
            best[ys, xs] = np.where(closer, d2, best[ys, xs])
            table[ys, xs] = np.where(closer, k, table[ys, xs])
        return table

    def lookup(self, table: np.ndarray, votes: np.ndarray) -> np.ndarray:
        ix, iy, inside = self.cells(votes)
        out = np.full(len(votes), -1, np.int64)
        out[inside] = table[iy[inside], ix[inside]]
        return out


def _peaks(grid: _VoteGrid, votes: np.ndarray, weights: np.ndarray, config: Config) -> np.ndarray:
    """Centres (K×2, strongest first) where the smoothed vote density has a local maximum."""
    dc = config.detector.decode
    ix, iy, inside = grid.cells(votes)
    density: np.ndarray = np.zeros((grid.ny, grid.nx), np.float32)
    np.add.at(density, (iy[inside], ix[inside]), weights[inside])
    if dc.vote_blur_cells > 0:
        density = cv2.GaussianBlur(density, (0, 0), dc.vote_blur_cells)
    r = max(1, int(round(dc.peak_radius / dc.vote_cell)))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    top = cv2.dilate(density, kernel)
    floor = 1e-3 * float(density.max()) if density.size else 0.0
    py, px = np.nonzero((density >= top) & (density > floor))
    order = np.argsort(-density[py, px])
    return np.stack([grid.x0 + (px[order] + 0.5) * grid.cell, grid.y0 + (py[order] + 0.5) * grid.cell], 1)


def _projected_pixels(frame: Frame, stride: int, x: float, y: float, yaw: float, size, shape: str) -> float:
    """Grid pixels the amodal box's silhouette would cover seen alone: its width across the
    view times its height, at its range."""
    cam = frame.world_from_camera[:3, 3]
    a, b, h = size
    rng = math.dist((x, y, 0.5 * h), cam)
    if shape == "box":
        view = math.atan2(y - cam[1], x - cam[0])
        across = abs(a * math.sin(view - yaw)) + abs(b * math.cos(view - yaw))
    else:
        across = 0.5 * (a + b)
    f = frame.intrinsics.fx / stride
    return max(across * h * f * f / (rng * rng), 1.0)


def decode(frame: Frame, config: Config, inp, out: np.ndarray, depth: np.ndarray) -> list[LearnedObject]:
    """The network's outputs to instances (see the module); `depth` the frame's filtered depth."""
    from shelfpick.perception.detector_net import CLASSES

    dc, t = config.detector.decode, config.detector.targets
    stride = config.detector.input.stride
    grid = _VoteGrid.of(config)
    fg = _sigmoid(out[0])
    cls = _softmax(out[1:4], 0)
    off = out[4:6] * t.offset_scale
    cand = (fg > dc.min_foreground) & inp.valid & shelf_mask(inp.xyz, config)
    ri, ci = np.nonzero(cand)
    votes = inp.xyz[ri, ci, :2] + off[:, ri, ci].T
    w = fg[ri, ci]
    centres = _peaks(grid, votes, w, config)
    # peaks too weak to be an object are dropped, and their votes go to the next nearest
    for _ in range(3):
        owner = grid.lookup(grid.owners(centres, dc.assign_radius), votes)
        mass = np.bincount(owner[owner >= 0], weights=w[owner >= 0], minlength=len(centres))
        keep = mass >= dc.min_votes
        if keep.all():
            break
        centres = centres[keep]
    owner = grid.lookup(grid.owners(centres, dc.assign_radius), votes)
    pooled = []
    for k in range(len(centres)):
        sel = owner == k
        if not sel.any():
            continue
        wk = w[sel]
        r, c = ri[sel], ci[sel]
        probs = (cls[:, r, c] * wk).sum(1) / wk.sum()
        centre = (votes[sel] * wk[:, None]).sum(0) / wk.sum()
        y2 = (out[6:8, r, c] * wk).sum(1)
        y1 = (out[8:10, r, c] * wk).sum(1)
        size = np.median(out[10:13, r, c], axis=1) * t.size_scale
        pooled.append((probs, centre, y2, y1, size, int(sel.sum())))
    # full resolution: each object pixel's upsampled vote, to the nearest refined centre
    h, wd = frame.intrinsics.height, frame.intrinsics.width
    refined = np.array([p[1] for p in pooled]).reshape(-1, 2)
    fg_up = cv2.resize(fg, (wd, h), interpolation=cv2.INTER_LINEAR)
    fr, fc = np.nonzero((fg_up > dc.min_foreground) & (depth > 0))
    pts = pixels_to_world(frame, fr.astype(np.float32), fc.astype(np.float32), depth[fr, fc])
    inside = shelf_mask(pts, config)
    fr, fc, pts = fr[inside], fc[inside], pts[inside]
    off_up = cv2.resize(np.ascontiguousarray(off.transpose(1, 2, 0)), (wd, h), interpolation=cv2.INTER_LINEAR)
    full_owner = grid.lookup(grid.owners(refined, dc.assign_radius), pts[:, :2] + off_up[fr, fc])
    order = np.argsort(full_owner, kind="stable")
    bounds = np.searchsorted(full_owner[order], np.arange(len(pooled) + 1))
    objects, points = [], []
    for j, (probs, centre, y2, y1, size, n_grid) in enumerate(pooled):
        sel = order[bounds[j] : bounds[j + 1]]
        if len(sel) < dc.min_pixels:
            continue
        shape = CLASSES[int(np.argmax(probs))]
        yaw = 0.0
        if shape == "box":
            yaw = 0.5 * math.atan2(y2[1], y2[0])
        elif shape == "cup":
            yaw = math.atan2(y1[1], y1[0])
        a, b, hh = (float(max(v, 1e-3)) for v in size)
        if shape != "box":
            a = b = 0.5 * (a + b)
        # pixels whose point lies outside the predicted footprint (grown by the margin) are a
        # neighbour's that the upsampled votes smeared across a boundary: the fits must not see them
        d = pts[sel, :2] - centre
        if shape == "box":
            ca, sa = math.cos(yaw), math.sin(yaw)
            u, v = d[:, 0] * ca + d[:, 1] * sa, -d[:, 0] * sa + d[:, 1] * ca
            inside = (np.abs(u) <= 0.5 * a + dc.footprint_margin) & (np.abs(v) <= 0.5 * b + dc.footprint_margin)
        else:
            reach = 0.5 * a + (dc.handle_margin if shape == "cup" else dc.footprint_margin)
            inside = (d * d).sum(1) <= reach * reach
        sel = sel[inside]
        if len(sel) < dc.min_pixels:
            continue
        expected = _projected_pixels(frame, stride, float(centre[0]), float(centre[1]), yaw, (a, b, hh), shape)
        objects.append(
            LearnedObject(
                probs,
                float(centre[0]),
                float(centre[1]),
                yaw,
                (a, b, hh),
                np.stack([fr[sel], fc[sel]], 1),
                min(1.0, n_grid / expected),
            )
        )
        points.append(pts[sel])
    return join_handles(objects, points, dc)[0]


def learned_objects(frame: Frame, config: Config) -> list[LearnedObject]:
    """The network's instances of one frame."""
    depth = filtered_depth(frame, config.perception.cloud.median_px)
    config, inp, out = run_network(frame, config, depth)
    return decode(frame, config, inp, out, depth)


def _learned_fit(obj: LearnedObject, config: Config) -> ShapeFit:
    dc = config.detector.decode
    a, b, h = obj.size
    sigma = (dc.sigma_extent, dc.sigma_extent)
    if obj.shape == "box":
        return ShapeFit(
            "box",
            obj.x,
            obj.y,
            obj.yaw,
            (a, b, h),
            None,
            None,
            0.0,
            obj.coverage,
            dc.sigma_xy,
            dc.sigma_yaw,
            sigma_extent=sigma,
        )
    yaw_sigma = dc.sigma_yaw if obj.shape == "cup" else UNKNOWN_YAW_SIGMA
    return ShapeFit(
        obj.shape,
        obj.x,
        obj.y,
        obj.yaw,
        None,
        0.5 * a,
        h,
        0.0,
        obj.coverage,
        dc.sigma_xy,
        yaw_sigma,
        sigma_extent=sigma,
    )


def fit_hints(probs, dc: DetectorDecode) -> tuple[str | None, bool]:
    """What the network's class probabilities (box, cylinder, cup) tell the geometric fits: the
    family it is sure of (`class_confidence`: "box" or "round", else None: the residuals
    decide), and whether a handle the fit finds may be believed (not when the cup probability is
    under `handle_min_cup`: on the printed benchmark such handles were a neighbour's points or a
    print's edge beside a can or a box)."""
    family = None
    if probs[0] >= dc.class_confidence:
        family = "box"
    elif probs[1] + probs[2] >= dc.class_confidence:
        family = "round"
    return family, bool(probs[2] >= dc.handle_min_cup)


def _refit(frame: Frame, config: Config, obj: LearnedObject, board_z: float, hidden) -> tuple[ShapeFit, np.ndarray]:
    """The geometric fit of the instance's points, the family the network is sure of forced; a
    cup the network is sure of stays a cup when the fit found no handle (its yaw the network's);
    a handle the fit found is not believed when the network is sure the object is no cup
    (fit_hints); and the points it read."""
    from shelfpick.perception.classify import classify_and_fit
    from shelfpick.perception.cloud import instance_points

    p = config.perception
    dc = config.detector.decode
    stride = max(1, -(-len(obj.pixels) // p.max_fit_points))
    pts = instance_points(frame, obj.pixels, p.cloud.fit_window_px)[::stride].astype(np.float64)
    pts[:, 2] -= board_z
    pts = pts[np.isfinite(pts).all(1)]
    family, cup = fit_hints(obj.probs, dc)
    fit = classify_and_fit(
        pts,
        frame.world_from_camera[:3, 3],
        p.fit,
        pixel_angle=1.0 / frame.intrinsics.fx,
        occluded=hidden[::stride][: len(pts)] if len(pts) == len(hidden[::stride]) else None,
        family=family,
        cup=cup,
    )
    if fit.shape == "cylinder" and obj.probs[2] > dc.cup_confidence:
        from dataclasses import replace

        fit = replace(fit, shape="cup", yaw=obj.yaw, sigma_yaw=p.fit.unseen_handle_sigma_yaw, handle_seen=False)
    return fit, pts


def dominant_colour(rgb: np.ndarray, bin_width: float) -> np.ndarray:
    """The mean colour (0..1) of the pixels whose chromaticity falls in the most populated bin
    (and its eight neighbours): a printed object's ground colour, which its label, stripes and
    logo would drag a plain mean away from. On a flat object it is the mean."""
    f = rgb.astype(np.float64)
    chroma = f[:, :2] / np.maximum(f.sum(axis=1, keepdims=True), 1.0)
    cells = np.floor(chroma / bin_width).astype(np.int64)
    n = int(math.ceil(1.0 / bin_width)) + 1
    key = cells[:, 0] * n + cells[:, 1]
    counts = np.bincount(key, minlength=n * n).reshape(n, n)
    smooth = cv2.boxFilter(counts.astype(np.float32), -1, (3, 3), normalize=False, borderType=cv2.BORDER_CONSTANT)
    bi, bj = np.unravel_index(int(np.argmax(smooth)), smooth.shape)
    near = (np.abs(cells[:, 0] - bi) <= 1) & (np.abs(cells[:, 1] - bj) <= 1)
    return f[near].mean(0) / 255.0


def detect_learned(frame: Frame, config: Config, view: int = 0, refine: bool = False) -> ViewDetections:
    """The `learned` detector (`refine`: `hybrid`) on one frame, as perceive.detect returns it."""
    from shelfpick.perception.cloud import board_height

    p = config.perception
    depth = filtered_depth(frame, p.cloud.median_px)
    net_config, inp, out = run_network(frame, config, depth)
    objects = decode(frame, net_config, inp, out, depth)
    board_z = 0.0
    if refine:  # the board's height as the geometric path finds it, from the grid's points
        board_z = board_height(inp.xyz[inp.valid], p.cloud.plane_band, p.cloud.plane_distance, p.cloud.seed)
    occ = p.occlusion
    hsv = hsv_image(frame.rgb)
    detections, scene_objects = [], []
    rejected: list[str] = []

    def instance(obj: LearnedObject) -> Instance:
        rr, cc = obj.pixels[:, 0], obj.pixels[:, 1]
        color = dominant_colour(frame.rgb[rr, cc], config.detector.decode.colour_bin)
        # the instance's points are what the fits read (instance_points); the pixels' own are not kept
        return Instance(obj.pixels, np.empty((len(rr), 3), np.float32), color)

    # each object's occlusion, worked out once: the refit reads its flags, the scene object its share
    # (held with the object, whose id is the key, so that no id is reused while the dict lives)
    occlusions: dict[int, tuple[LearnedObject, tuple[float, np.ndarray]]] = {}

    def occluded_by(obj: LearnedObject) -> tuple[float, np.ndarray]:
        if id(obj) not in occlusions:
            occlusions[id(obj)] = (obj, occlusion(depth, obj.pixels, occ.ring_px, occ.jump))
        return occlusions[id(obj)][1]

    def refit(obj: LearnedObject, failures: list[str] | None = None) -> tuple[ShapeFit, np.ndarray] | None:
        """The geometric fit and the points it read; None (why in `failures`) when it fails."""
        try:
            return _refit(frame, config, obj, board_z, occluded_by(obj)[1])
        except FitError as exc:
            if failures is not None:
                failures.append(f"instance of {len(obj.pixels)} pixels kept as learned: {exc}")
            return None

    fitted: list[tuple[ShapeFit, np.ndarray] | None] = [None] * len(objects)
    if refine:
        fitted = [refit(obj, rejected) for obj in objects]
        dc = config.detector.decode
        objects, fitted = join_split(objects, fitted, refit, dc.split_gap, dc.split_fit_gain)
    for obj, refined in zip(objects, fitted):
        inst = instance(obj)
        occluded = occluded_by(obj)[0]
        fit, surface = _learned_fit(obj, config), None
        if refined is not None:
            fit, surface = refined[0], refined[1][:, :2].copy()
        det = Detection(
            inst,
            fit,
            view=view,
            truncated=at_border(obj.pixels, frame, p.fuse.border_px),
            looks=[look_of(hsv, obj.pixels, view, p.look, frame.rgb)],
            surface=surface,
        )
        detections.append(det)
        scene_objects.append(to_object(fit, inst.color, occluded, occ))
    return ViewDetections(detections, scene_objects, rejected, board_z)
