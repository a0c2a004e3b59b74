"""How the robot sees the simulated shelf in a closed loop: the perception modes.

The simulated world is the truth; a perception mode turns it into what the robot believes.
`truth` reads the poses back (a perfect sensor), `noise` draws Gaussian pose and size errors
(the sweeps' model of an imperfect one), `sim-camera` renders the configured cameras and runs
the whole perception stage on the frames. `PERCEPTION_MODES` is the one list of modes: CLI
choices and config literals are derived from it.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from shelfpick.config import Config
from shelfpick.frame import Frame
from shelfpick.scene import Scene

if TYPE_CHECKING:  # the registry is read to validate configs and build CLI choices: no physics import for that
    from shelfpick.execution.world import SimWorld

Look = Callable[["SimWorld", list[str], Config, np.random.Generator, bool], Scene]


def _truth(truth: SimWorld, present: list[str], config: Config, rng: np.random.Generator, wide: bool) -> Scene:
    return truth.current_scene(present)


def _noise(truth: SimWorld, present: list[str], config: Config, rng: np.random.Generator, wide: bool) -> Scene:
    from shelfpick.perception.noise import noisy_scene

    n, lay = config.pipeline.noise, config.perception.layout
    return noisy_scene(
        truth.current_scene(present),
        rng,
        xy=n.xy,
        yaw=n.yaw,
        size=n.size,
        min_size=n.min_size,
        layout_step=lay.step,
        layout_iterations=lay.max_iterations,
        eps=config.model.geometry_eps,
    )


@functools.lru_cache(maxsize=4)
def _photo(path: str):
    """A target photo read once per episode process, not once per look."""
    from shelfpick.perception.target_image import read_target_image

    return read_target_image(path)


def target_photo(textures: dict[str, np.ndarray], target: str, config: Config):
    """What names the target to a camera under rule `image`: the configured photo, else the image
    the simulator dresses the target in (`textures`: `world.textures` or `SceneShot.textures`,
    printed appearance); None under the other rules."""
    t = config.perception.target
    if t.rule != "image":
        return None
    if t.image is not None:
        return _photo(t.image)
    if target in textures:
        from shelfpick.perception.target_image import TargetImage

        return TargetImage.of_array(textures[target], "the simulator's target texture")
    return None  # perception says what is missing


def _camera(truth: SimWorld, present: list[str], config: Config, rng: np.random.Generator, wide: bool) -> Scene:
    from shelfpick.execution.recording import look_around
    from shelfpick.perception.perceive import perceive_views

    p = config.pipeline
    frames = look_around(truth, p.robust.look_again_cameras if wide else p.cameras, config, rng)
    photo = (
        target_photo(truth.textures, truth.scene.target, config) if config.perception.target.rule == "image" else None
    )
    return perceive_views(frames, config, photo).scene


@dataclass(frozen=True)
class PerceptionMode:
    summary: str
    look: Look


PERCEPTION_MODES: dict[str, PerceptionMode] = {
    "truth": PerceptionMode("the simulator's poses, read back exactly", _truth),
    "noise": PerceptionMode("the true poses with Gaussian errors (pipeline.noise)", _noise),
    "sim-camera": PerceptionMode("the configured cameras rendered and perceived (pipeline.cameras)", _camera),
}


def _recorded_views(views: Sequence[Frame]) -> Look:
    """sim-camera through a recording's own cameras (a digital twin's, `run --execute`): each
    recorded view rendered again from its pose and intrinsics, and perceived as the recording was."""

    def look(truth: SimWorld, present: list[str], config: Config, rng: np.random.Generator, wide: bool) -> Scene:
        from shelfpick.execution.twin import views_like
        from shelfpick.perception.perceive import perceive_views

        photo = target_photo(truth.textures, truth.scene.target, config)
        return perceive_views(views_like(truth, views, config, rng), config, photo).scene

    return look


class Perceiver:
    """What the robot believes is on the shelf now, by the chosen perception mode; its draws
    come from its own generator, so a mode's noise does not depend on what else the episode
    draws.

    A digital twin (`run BAG --execute`) gives two more things: `first`, the belief every look
    returns until the first removal (what perception made of the recording: the robot acts on
    what it saw, and nothing has changed since), and `views`, recorded frames whose poses and
    intrinsics the sim-camera renders from instead of the configured mounts."""

    def __init__(
        self,
        mode: str,
        config: Config,
        seed: int,
        *,
        first: Scene | None = None,
        views: Sequence[Frame] | None = None,
    ):
        if mode not in PERCEPTION_MODES:
            raise ValueError(f"perception must be one of {', '.join(PERCEPTION_MODES)}, not {mode!r}")
        if views is not None and mode != "sim-camera":
            raise ValueError("recorded views are rendered by the sim-camera mode only")
        self.mode, self.config = mode, config
        self.rng = np.random.default_rng([seed, 0xBE11EF])
        self.time_s = 0.0
        self._first = first
        self._look = PERCEPTION_MODES[mode].look if not views else _recorded_views(list(views))

    def __call__(self, truth: SimWorld, present: list[str], wide: bool = False) -> Scene:
        """`wide`: a look after one that failed, rendered from `pipeline.robust.look_again_cameras`
        (sim-camera only; the other modes have no views; recorded views are all there is)."""
        if self._first is not None:
            if set(present) == set(self._first.ids):
                return self._first  # nothing has moved since the recording: it stands for every look
            self._first = None
        t0 = time.perf_counter()
        try:
            return self._look(truth, present, self.config, self.rng, wide)
        finally:
            self.time_s += time.perf_counter() - t0
