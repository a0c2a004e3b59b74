"""Random shelf instances as in the paper (Sec. IV-A2), deterministic per seed.

Objects are dropped one by one at uniform positions on the shelf area; a position is kept
only if its footprint stays inside and at least `gap` from every footprint placed so far.
A finished layout is kept only if it is a real retrieval problem: the target is not
graspable as the shelf stands, and at least one object is. By default (configs/generator.yaml)
every object is also posed so that the gripper could hold it from some direction of its
sector that no wall of the shelf stands in (`require_reachable`), and the scene must have a valid plan: a benchmark of planners on scenes that no
planner can solve would measure nothing.
"""

from __future__ import annotations

import math

import numpy as np

from shelfpick.config import BoxRanges, Config, GeneratorConfig
from shelfpick.errors import GenerationError
from shelfpick.geometry import bounds, circumradius, footprint, footprint_distance
from shelfpick.planning.algorithms.optimal import plan_optimal
from shelfpick.planning.directions import directions
from shelfpick.planning.feasibility import ModelFeasibility
from shelfpick.planning.model import GraspModel
from shelfpick.scene import Scene, SceneObject, Workspace

TARGET_ID = "target"


def _uniform(rng: np.random.Generator, r) -> float:
    return float(rng.uniform(r.lo, r.hi))


def _box(rng, oid: str, ranges: BoxRanges) -> SceneObject:
    return SceneObject(
        oid,
        "box",
        0.0,
        0.0,
        0.0,
        size=(_uniform(rng, ranges.size_a), _uniform(rng, ranges.size_b), _uniform(rng, ranges.height)),
    )


def _random_object(rng, oid: str, gen: GeneratorConfig) -> SceneObject:
    shapes = sorted(gen.shape_weights)
    weights = np.array([gen.shape_weights[s] for s in shapes], dtype=float)
    shape = shapes[int(rng.choice(len(shapes), p=weights / weights.sum()))]
    if shape == "box":
        return _box(rng, oid, gen.box)
    if shape == "cylinder":
        return SceneObject(
            oid,
            "cylinder",
            0.0,
            0.0,
            radius=_uniform(rng, gen.cylinder.radius),
            height=_uniform(rng, gen.cylinder.height),
        )
    return SceneObject(
        oid,
        "cup",
        0.0,
        0.0,
        radius=_uniform(rng, gen.cup.radius),
        height=_uniform(rng, gen.cup.height),
        handle_length=_uniform(rng, gen.cup.handle_length),
        handle_width=_uniform(rng, gen.cup.handle_width),
    )


def _has_graspable_bin(obj: SceneObject, base: tuple[float, float], ws: Workspace, config: Config) -> bool:
    """Some direction of the object's sector that the stroke allows and no wall stands in."""
    return bool(directions([obj], base, ws, config).graspable.any())


def _place(rng, template: SceneObject, placed: list, ws: Workspace, base, config: Config):
    gen = config.generator
    for _ in range(gen.placement_tries):
        obj = template.moved(
            x=float(rng.uniform(*ws.x)), y=float(rng.uniform(*ws.y)), yaw=float(rng.uniform(-math.pi, math.pi))
        )
        pieces = footprint(obj)
        inside = all(
            ws.x[0] <= b[0] and b[1] <= ws.x[1] and ws.y[0] <= b[2] and b[3] <= ws.y[1] for b in map(bounds, pieces)
        )
        # every test must pass; the cheap ones first
        if (
            inside
            and all(_clear(obj, pieces, other, gen.gap) for other in placed)
            and not (gen.require_reachable and not _has_graspable_bin(obj, base, ws, config))
        ):
            return obj, pieces
    return None


def _clear(obj: SceneObject, pieces, other: tuple[SceneObject, list], gap: float) -> bool:
    """At least `gap` between two footprints; circumscribed circles settle most pairs cheaply."""
    o, o_pieces = other
    if math.hypot(obj.x - o.x, obj.y - o.y) - circumradius(obj) - circumradius(o) >= gap:
        return True
    return footprint_distance(pieces, o_pieces) >= gap


def _mid(r) -> float:
    return (r.lo + r.hi) / 2


def expected_fill(n: int, gen: GeneratorConfig, area: float) -> float:
    """Share of the shelf the n footprints (grown by half the gap) would cover, at mid-range sizes."""
    grow = gen.gap / 2
    areas = {
        "cylinder": math.pi * (_mid(gen.cylinder.radius) + grow) ** 2,
        "cup": math.pi * (_mid(gen.cup.radius) + grow) ** 2
        + (_mid(gen.cup.handle_length) + _mid(gen.cup.radius) / 2) * (_mid(gen.cup.handle_width) + gen.gap),
        "box": (_mid(gen.box.size_a) + gen.gap) * (_mid(gen.box.size_b) + gen.gap),
    }
    total = sum(gen.shape_weights.values())
    mean = sum(w * areas[s] for s, w in gen.shape_weights.items()) / total
    target = (_mid(gen.target.size_a) + gen.gap) * (_mid(gen.target.size_b) + gen.gap)
    return (target + (n - 1) * mean) / area


def generator_workspace(config: Config, width: float | None = None, depth: float | None = None) -> Workspace:
    """The cell's workspace (config.cell), or one `width` wide about its middle and `depth` deep
    from its front edge. No walls: a scene without them stands between the cell's."""
    (x0, x1), (y0, y1) = config.cell.workspace.x, config.cell.workspace.y
    x = (x0, x1) if width is None else ((x0 + x1) / 2 - width / 2, (x0 + x1) / 2 + width / 2)
    return Workspace(x, (y0, y1) if depth is None else (y0, y0 + depth))


def generate_scene(n: int, seed: int, config: Config, width: float | None = None, depth: float | None = None) -> Scene:
    """A scene of n objects (the target included) on the cell's workspace (`width` and `depth`
    change its size), the robot at the cell's base; the same (n, seed, config) gives the same scene."""
    if n < 2:
        raise GenerationError("a scene needs at least 2 objects (the target and one obstacle)")
    gen = config.generator
    ws = generator_workspace(config, width, depth)
    width, depth = ws.width, ws.depth
    fill = expected_fill(n, gen, width * depth)
    if fill > gen.max_fill:
        # Random sequential placement jams near this density: fail now, not after every attempt.
        raise GenerationError(
            f"{n} objects would cover {fill:.0%} of a {width:g} x {depth:g} m shelf "
            f"(generator.max_fill is {gen.max_fill:.0%}); try a wider shelf"
        )
    base = config.cell.robot.base
    rng = np.random.default_rng(seed)
    for _ in range(gen.max_attempts):
        objects, prints = [], []
        templates = [_box(rng, TARGET_ID, gen.target)] + [_random_object(rng, f"o{i}", gen) for i in range(1, n)]
        for template in templates:
            placed = _place(rng, template, prints, ws, base, config)
            if placed is None:
                break
            objects.append(placed[0])
            prints.append(placed)
        else:
            scene = Scene(ws, base, TARGET_ID, tuple(objects))
            model = GraspModel(scene, config)
            if model.graspable(model.target, model.all) or not any(
                model.graspable(q, model.all) for q in range(model.n) if q != model.target
            ):
                continue
            if gen.require_solvable and plan_optimal(model, ModelFeasibility(), config.planner).sequence is None:
                continue
            return scene
    raise GenerationError(
        f"no valid {n}-object scene on a {width:g} x {depth:g} m shelf after "
        f"{gen.max_attempts} attempts (seed {seed}); try a wider shelf"
    )
