"""A recorded scene acted out in its digital twin: `run BAG --execute` and `bench twin`.

The twin is the simulated cell (its shelf, walls and tub, the Panda with its 2F-85 at the cell's
base) with the perceived shapes standing where perception put them, in their perceived colours.
Before anything moves, the twin's camera renders every recorded view from its recorded pose and
is compared with the recording (`twin.compare_depth`): that says whether the world about to be
acted in is the one the camera saw. Then the episode runs there as a closed loop whose first look
is the recording's perception (the robot acts on what it saw) and whose later looks, for the
online algorithms, are the twin's camera rendered from the recorded views and perceived again.

The twin names the target by colour: it knows which shape perception took for the target and
paints it the target colour (`perception.target.color`), whatever rule named it in the recording
(a photo of a print means nothing on a flat-painted shape).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from shelfpick.config import Config
from shelfpick.execution.appearance import plain
from shelfpick.execution.episode import EpisodeCamera, EpisodeResult, StepReport, run_episode
from shelfpick.execution.perceivers import Perceiver
from shelfpick.execution.twin import DepthCheck, compare_depth, views_like
from shelfpick.execution.world import SimWorld
from shelfpick.frame import Frame
from shelfpick.scene import Scene


def colour_gain(seen: Scene, config: Config) -> float:
    """How much brighter an object's paint is than the colour perception saw on it, measured on
    the one object whose paint is known, the target (`perception.target.color`), and bounded by
    `sim.twin.colour_gain_max` either way. A perceived colour is the paint under the recording's
    light; painting it unchanged into the twin and lighting it again would darken every object
    once more, and dark objects segment worse."""
    bound = config.sim.twin.colour_gain_max
    seen_colour = seen.get(seen.target).color
    if seen_colour is None or sum(seen_colour) <= 0:
        return 1.0
    gain = sum(config.perception.target.color) / sum(seen_colour)
    return float(min(max(gain, 1.0 / bound), bound))


def twin_of(seen: Scene, config: Config) -> tuple[Scene, Config]:
    """(the scene the twin is built from, the config it runs under): flat paint, each object in
    its perceived colour brought back to paint (`colour_gain`), the target in the target colour
    and named by it (module docstring)."""
    target = config.perception.target
    gain = colour_gain(seen, config)

    def paint(o):
        if o.id == seen.target:
            r, g, b = (float(c) for c in target.color)
        elif o.color is not None:
            r, g, b = (float(min(1.0, c * gain)) for c in o.color)
        else:
            return o
        return dataclasses.replace(o, color=(r, g, b))

    objects = tuple(paint(o) for o in seen.objects)
    rule = target.model_copy(update={"rule": "color", "image": None})
    flat = plain(config)
    flat = flat.model_copy(update={"perception": flat.perception.model_copy(update={"target": rule})})
    return dataclasses.replace(seen, objects=objects), flat


@dataclass
class TwinRun:
    """The twin against the recording (one check per recorded view, their pixels pooled in
    `median_mm`), the twin's first images, and the episode acted out in it."""

    checks: list[DepthCheck]
    twin_frames: list[Frame]
    median_mm: float | None
    objects_median_mm: float | None
    off_share: float | None  # of every view's compared pixels together
    episode: EpisodeResult | None  # None: not acted out (no plan)

    def to_json(self) -> dict:
        return {
            "median_abs_depth_diff_mm": self.median_mm,
            "off_share": self.off_share,
            "objects_median_abs_depth_diff_mm": self.objects_median_mm,
            "views": [c.to_json() for c in self.checks],
            "episode": None if self.episode is None else self.episode.to_json(),
        }


class TwinCamera(EpisodeCamera):
    """`run --execute --record`: the twin's episode as a bag, each shot the recorded views
    rendered again in the twin (a frame per view before each removal and after the last), so the
    bag replays (`run --replay`) through the recording's own cameras."""

    def __init__(self, views: Sequence[Frame], config: Config, seed: int):
        super().__init__("fixed", config, seed)
        self.views = list(views)

    def shoot(self, world: SimWorld) -> None:
        from shelfpick.execution.recording import NS

        period = self.config.camera.look_period_s
        for i, frame in enumerate(views_like(world, self.views, self.config, self.rng)):
            stamp = int(round((world.sim_time + i * period) * NS))
            self.frames.append(dataclasses.replace(frame, stamp_ns=stamp))


def _pooled_median(checks: Sequence[DepthCheck], objects: bool) -> float | None:
    """The median absolute difference over every view's compared pixels together."""
    values = [np.abs(c.diff_mm[c.object_mask if objects else ~np.isnan(c.diff_mm)]) for c in checks]
    pooled = np.concatenate(values) if values else np.array([])
    return float(np.median(pooled)) if pooled.size else None


def run_twin(
    seen: Scene,
    views: Sequence[Frame],
    algorithm: str,
    config: Config,
    *,
    seed: int = 0,
    gif: str | None = None,
    progress: Callable[[StepReport], None] | None = None,
    record: bool = False,
    act: bool = True,
) -> tuple[TwinRun, TwinCamera | None]:
    """Build `seen`'s twin, compare it with the recorded `views`, and (`act`) retrieve its target
    there with `algorithm`; with `record`, the camera that shot the episode's frames."""
    scene, twin_config = twin_of(seen, config)
    rng = np.random.default_rng([seed, 0x7817])
    with SimWorld(scene, twin_config) as world:
        twin_frames = views_like(world, views, twin_config, rng)
    checks = [compare_depth(r, s, twin_config) for r, s in zip(views, twin_frames)]
    camera = TwinCamera(views, twin_config, seed) if record and act else None
    result = None
    if act:
        result = run_episode(
            scene,
            algorithm,
            twin_config,
            seed=seed,
            gif=gif,
            progress=progress,
            camera=camera,
            perceiver=Perceiver("sim-camera", twin_config, seed, first=scene, views=views),
        )
    pixels = sum(c.pixels for c in checks)
    off = sum((c.off_share or 0.0) * c.pixels for c in checks) / pixels if pixels else None
    twin = TwinRun(checks, twin_frames, _pooled_median(checks, False), _pooled_median(checks, True), off, result)
    return twin, camera
