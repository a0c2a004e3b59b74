"""The arm-reach map: where the Panda can hold a horizontal grasp at all.

A grasp needs the pinch point at the grasp position with the tool horizontal and square to the
approach angle. Whether the arm can take that pose, ignoring everything it might hit, depends
only on where the object stands relative to the base, the approach angle relative to the
direction to the base (the model's bin offset θ), and the grasp height. The map samples that
space once (`shelfpick reach-map`, `build_reach_map`: checked IK, both wrist turns, restarts
from random seeds and from the neighbouring sample) and is shipped in the package
(`execution/models/reach_map.npz`). Planning then skips directions the arm can never take
before asking the motion planner, and reports a target no direction reaches as infeasible
at once.

The map keeps, per ray of bearing, offset and height, the span of distances from the base the
arm reached (a coarse scan, its ends refined by bisection). It is conservative: a pose counts
as out of reach only when its distance lies outside the spans of all eight rays around it by
more than a margin, and anything outside the sampled bearings, offsets or heights counts as
within reach. A map built for another robot (base height, URDF, IK
tolerances, grasp heights) is not used.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from weakref import WeakKeyDictionary

import numpy as np
import pybullet_data
from numpy.typing import NDArray

from shelfpick.config import Config, ReachMapConfig
from shelfpick.execution.grasping import grasp_height
from shelfpick.execution.ik import solve_ik
from shelfpick.execution.motion import horizontal_grasp
from shelfpick.execution.robot_model import combined_urdf_text
from shelfpick.planning.model import GraspModel
from shelfpick.planning.reachability import grip_widths
from shelfpick.scene import Scene, SceneObject, Workspace

SHIPPED = "models/reach_map.npz"
Flags = NDArray[np.bool_]
Floats = NDArray[np.float64]


@cache
def _urdf_digest() -> str:
    """The robot description's digest, without where this install keeps its meshes."""
    text = combined_urdf_text().replace(pybullet_data.getDataPath(), "")
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def robot_key(config: Config) -> dict:
    """What a map depends on besides its grid: a map whose key differs is not used."""
    m = config.sim.motion
    return {
        "base_z": config.cell.robot.height,
        "base_yaw_deg": config.cell.robot.yaw_deg,
        "urdf": _urdf_digest(),
        "ik_position_tol": m.ik_position_tol,
        "ik_orientation_tol": m.ik_orientation_tol,
    }


def _axis(lo: float, hi: float, step: float) -> Floats:
    n = int(math.floor((hi - lo) / step + 1e-9)) + 1
    values: Floats = lo + step * np.arange(n, dtype=float)
    return values


@dataclass(frozen=True)
class ReachMap:
    """Per ray (bearing b from the base's facing direction, +y, towards +x; bin offset t; grasp
    height h): the pinch point's distances from the base, [near[b, t, h], far[b, t, h]], over
    which the arm reached the pose (NaN where it reached it nowhere on the ray)."""

    bearings: Floats  # rad
    offsets: Floats  # rad
    heights: Floats  # m
    near: Floats
    far: Floats
    margin: float  # m: a distance this much outside a ray's span still counts as within it
    key: dict

    def save(self, path: str | Path) -> None:
        np.savez_compressed(
            path,
            bearings=self.bearings,
            offsets=self.offsets,
            heights=self.heights,
            near=self.near,
            far=self.far,
            margin=np.array(self.margin),
            key=np.array(json.dumps(self.key, sort_keys=True)),
        )

    @classmethod
    def load(cls, path: str | Path) -> ReachMap:
        with np.load(path) as d:
            return cls(
                d["bearings"],
                d["offsets"],
                d["heights"],
                d["near"].astype(float),
                d["far"].astype(float),
                float(d["margin"]),
                json.loads(str(d["key"])),
            )

    @staticmethod
    def _around(axis: Floats, values: Floats) -> tuple[NDArray[np.intp], NDArray[np.intp], Flags]:
        """The two samples around each value (the same one at the ends), and whether the value
        lies outside the sampled range."""
        hi = np.clip(np.searchsorted(axis, values), 0, len(axis) - 1)
        lo = np.clip(hi - 1, 0, len(axis) - 1)
        outside: Flags = (values < axis[0] - 1e-9) | (values > axis[-1] + 1e-9)
        return lo, hi, outside

    def reachable(self, rel: Floats, offsets: Floats, heights: Floats) -> Flags:
        """R[...]: whether the arm may hold a grasp with the pinch point at rel[..., :] (x, y
        from the base), along bin offset offsets[...], at grasp height heights[...]. Out of
        reach only when the distance lies outside the span of every ray around the pose (by
        more than the margin); True wherever the map is unsure. The three arrays share one
        shape (rel has a last axis of 2)."""
        rel = np.asarray(rel, float)
        radius = np.hypot(rel[..., 0], rel[..., 1])
        parts = [
            self._around(self.bearings, np.arctan2(rel[..., 0], rel[..., 1])),
            self._around(self.offsets, np.asarray(offsets, float)),
            self._around(self.heights, np.asarray(heights, float)),
        ]
        near = np.full(radius.shape, np.inf)
        far = np.full(radius.shape, -np.inf)
        for corner in range(8):
            idx = tuple(p[1] if corner >> a & 1 else p[0] for a, p in enumerate(parts))
            near = np.fmin(near, self.near[idx])
            far = np.fmax(far, self.far[idx])
        out: Flags = (radius >= near - self.margin) & (radius <= far + self.margin)
        for p in parts:
            out |= p[2]
        return out


def probe_world(config: Config):
    """A world with the robot where every world has it relative to the shelf surface, and
    nothing near it (the map ignores collisions)."""
    from shelfpick.execution.appearance import plain
    from shelfpick.execution.world import SimWorld

    far = SceneObject("far", "cylinder", 0.0, 3.0, radius=0.02, height=0.1)
    scene = Scene(Workspace((-0.5, 0.5), (2.9, 3.1)), (0.0, 0.0), "far", (far,))
    return SimWorld(scene, plain(config), seen=False)


class _Ray:
    """IK along one ray, each answer seeding the next (the arm moves little between samples)."""

    def __init__(self, world, config: Config, bearing: float, offset: float, height: float, rng):
        g = config.sim.reach_map
        self.world, self.bearing, self.offset, self.height, self.rng = world, bearing, offset, height, rng
        self.motion = config.sim.motion.model_copy(update={"ik_attempts": g.ik_restarts + 1})
        self.home = np.array(config.sim.robot.home)
        self.seeds: list = [self.home]

    def reaches(self, radius: float) -> bool:
        # the shelf surface is z = 0 in every world, and the base stands at base_z above it
        pos = np.array([radius * math.sin(self.bearing), radius * math.cos(self.bearing), self.height])
        phi = math.atan2(-pos[1], -pos[0]) + self.offset  # the direction to the base, turned by the bin offset
        for flip in (False, True):
            q = solve_ik(self.world, pos, horizontal_grasp(phi, flip), self.motion, self.rng, seeds=self.seeds)
            if q is not None:
                self.seeds = [q, self.home]
                return True
        return False


def _span(ray: _Ray, radii: Floats, step: float) -> tuple[float, float]:
    """The ray's reach [near, far]: the last of `radii` reached (scanning in from the far
    end) and the first (scanning out from the near end; the arm may miss poses in between,
    near its base, which the span then counts in), each end then moved out by bisection
    towards the neighbouring sample missed, to within `step`."""
    far_i = next((i for i in reversed(range(len(radii))) if ray.reaches(float(radii[i]))), None)
    if far_i is None:
        return math.nan, math.nan
    near_i = next((i for i in range(far_i) if ray.reaches(float(radii[i]))), far_i)

    def edge(inside: float, outside: float) -> float:
        while abs(outside - inside) > step:
            mid = (inside + outside) / 2
            if ray.reaches(mid):
                inside = mid
            else:
                outside = mid
        return inside

    near, far = float(radii[near_i]), float(radii[far_i])
    if near_i > 0:
        near = edge(near, float(radii[near_i - 1]))
    if far_i < len(radii) - 1:
        far = edge(far, float(radii[far_i + 1]))
    return near, far


def build_reach_map(config: Config, progress: Callable[[int], object] | None = None) -> ReachMap:
    """Sample the arm's reach over the rays of `sim.reach_map` (see the module docstring)."""
    g: ReachMapConfig = config.sim.reach_map
    bearings = np.radians(_axis(*g.bearings_deg))
    offsets = np.radians(_axis(-config.model.sector_deg, config.model.sector_deg, g.offset_step_deg))
    heights = np.asarray(g.heights, float)
    radii = _axis(*g.radii)
    shape = (len(bearings), len(offsets), len(heights))
    near, far = np.full(shape, np.nan), np.full(shape, np.nan)
    rng = np.random.default_rng(g.seed)
    with probe_world(config) as world:
        for b, t, h in np.ndindex(shape):
            ray = _Ray(world, config, float(bearings[b]), float(offsets[t]), float(heights[h]), rng)
            near[b, t, h], far[b, t, h] = _span(ray, radii, g.refine)
            if progress is not None:
                progress(1)
    return ReachMap(bearings, offsets, heights, near, far, g.margin, robot_key(config))


@cache
def _shipped() -> ReachMap | None:
    ref = resources.files("shelfpick.execution").joinpath(SHIPPED)
    if not ref.is_file():
        return None
    with resources.as_file(ref) as path:
        return ReachMap.load(path)


@cache
def _from_file(path: str) -> ReachMap:
    return ReachMap.load(path)


def reach_map_for(config: Config) -> ReachMap | None:
    """The map the config asks for (`sim.reach_map.file`, or the shipped one), or None when
    it is switched off, absent, or built for another robot."""
    g = config.sim.reach_map
    if not g.enabled:
        return None
    found = _from_file(str(g.file)) if g.file is not None else _shipped()
    if found is None or found.key != robot_key(config):
        return None
    return found


_BINS: WeakKeyDictionary[GraspModel, tuple[Config, Flags]] = WeakKeyDictionary()


def arm_reach(model: GraspModel, config: Config) -> Flags | None:
    """A[q, k]: the map allows the arm to take q along bin k (every bin, graspable or not),
    from the pinch point each grasp puts between the pads; None when there is no map to ask.
    Built once per model: the hook asks on every query of a search."""
    known = _BINS.get(model)
    if known is not None and known[0] is config:
        return known[1]
    found = reach_map_for(config)
    if found is None:
        return None
    objects = list(model.scene.objects)
    g = config.sim.grasp
    # grasping.grasp_position, for every bin at once: the pads just across the centre line,
    # pulled back where a deep object would reach the palm
    depth = grip_widths(objects, model.phi + math.pi / 2) / 2
    back = np.maximum(g.pad_half_length - g.fingertip_overhang, depth + g.palm_clearance - g.pinch_to_palm)
    pinch = model.pos[:, None, :] + back[..., None] * np.stack([np.cos(model.phi), np.sin(model.phi)], axis=-1)
    rel = pinch - np.asarray(model.scene.robot_base, float)
    heights = np.array([grasp_height(o, config) for o in objects])[:, None] * np.ones(model.phi.shape)
    table = found.reachable(rel, np.broadcast_to(model.theta, model.phi.shape), heights)
    _BINS[model] = (config, table)
    return table
