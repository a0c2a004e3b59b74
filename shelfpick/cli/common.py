"""What every subcommand shares: loading config and scenes, and turning errors into exit codes."""

from __future__ import annotations

import functools
import math
import sys
from dataclasses import dataclass

import click

from shelfpick.config import SECTIONS, Config, load_config
from shelfpick.errors import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERRUPTED, GenerationError, InputError, PerceptionError
from shelfpick.scene import Scene
from shelfpick.scene_io import SceneRules, load_scene

config_option = click.option(
    "--config",
    "config_path",
    type=click.Path(dir_okay=False),
    help=f"YAML file overriding sections of configs/ ({', '.join(SECTIONS)}).",
)

cell_option = click.option(
    "--cell",
    "cell_path",
    type=click.Path(dir_okay=False),
    default=None,
    help="YAML file describing your shelf in the shelf frame: workspace, boards, walls, robot base, drop-off "
    "(the shape of configs/cell.yaml, every key given; docs/cell.md). Replaces the config's cell section.",
)

force_option = click.option("--force", is_flag=True, help="Replace outputs that already exist.")

extrinsics_option = click.option(
    "--extrinsics",
    "extrinsics_path",
    type=click.Path(dir_okay=False),
    default=None,
    help="Hand-eye calibration YAML (easy_handeye's; docs/recordings.md): the camera's pose on the robot "
    "base (camera.frame_ids.base), for a bag whose TF has no world frame.",
)


def bag_format_option(dest: str, help: str):
    """`--format`, one of the registered bag formats (ROS 2 by default), stored as `dest`."""
    from shelfpick.datasets.bag_formats import BAG_FORMAT_NAMES

    return click.option(
        "--format", dest, type=click.Choice(BAG_FORMAT_NAMES), default="ros2", show_default=True, help=help
    )


def ros_distro_option(func):
    from shelfpick.datasets.bag_formats import DEFAULT_ROS_DISTRO, ROS_DISTRO_NAMES

    return click.option(
        "--ros-distro",
        "ros_distro",
        type=click.Choice(ROS_DISTRO_NAMES),
        default=DEFAULT_ROS_DISTRO,
        show_default=True,
        help="The ROS 2 release whose rosbag2 must open the bag (its metadata version; Jazzy also reads Humble's).",
    )(func)


def fail(message: str, code: int = EXIT_BAD_INPUT) -> None:
    click.echo(f"shelfpick: error: {message}", err=True)
    sys.exit(code)


def reports_errors(func):
    """Map user-facing errors to a one-line message and their exit status (`shelfpick.errors`)
    instead of a traceback: bad input 2, a perception that found no scene 4, Ctrl-C 130."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            return func(*args, **kwargs)
        except (InputError, GenerationError) as exc:
            fail(str(exc))
        except PerceptionError as exc:
            fail(f"perception: {exc}", EXIT_FAILED)
        except KeyboardInterrupt:
            fail("interrupted", EXIT_INTERRUPTED)

    return wrapper


class FiniteFloat(click.FloatRange):
    """A float option that refuses NaN and infinity (click's FloatRange lets `nan` through, and
    `inf` whenever no bound is given), within optional bounds: every float option uses it."""

    name = "finite float"

    def convert(self, value, param, ctx):
        number = click.FLOAT.convert(value, param, ctx)
        if not math.isfinite(number):
            self.fail(f"{value!r} is not a finite number.", param, ctx)
        return super().convert(number, param, ctx)


def refuse_infeasible(scene: Scene, config: Config, algo: str) -> None:
    """Exit 3 with the reason when the algorithm's own plan on the scene proves that no plan
    exists, before a world is built (an episode on such a scene would search for minutes to the
    same answer). The algorithm's own plan, not the plain model's: `robust`'s benefit of the
    doubt can find directions the plain model proves absent, and act on them successfully."""
    from shelfpick.errors import EXIT_NO_PLAN
    from shelfpick.planning.policies import plan_with

    result = plan_with(algo, scene, config)
    if result.status == "infeasible":
        fail(f"no plan exists: {result.reason}", EXIT_NO_PLAN)


def get_config(path: str | None, cell_path: str | None = None) -> Config:
    return load_config(path, cell_path)


def read_scene(path: str, config: Config) -> Scene:
    """A scene file read within config.io's bounds and checked against the cell `config` describes."""
    return load_scene(path, eps=config.model.geometry_eps, rules=SceneRules.from_config(config))


class ListOption(click.Option):
    """A repeatable option that also takes several values after one flag: `--n 7 10 13 16`.

    Values are read up to the next word that starts with '-', so both `--n 7 --n 10` and
    `--n 7 10` work. Click has no public hook for this, hence the wrapped parser option.
    """

    def __init__(self, *args, **kwargs):
        kwargs["multiple"] = True
        super().__init__(*args, **kwargs)

    def add_to_parser(self, parser, ctx):
        super().add_to_parser(parser, ctx)
        for name in self.opts:
            opt = parser._long_opt.get(name) or parser._short_opt.get(name)
            if opt is None:
                continue
            single = opt.process

            def process(value, state, single=single):
                single(value, state)
                while state.rargs and not state.rargs[0].startswith("-"):
                    single(state.rargs.pop(0), state)

            opt.process = process


def algorithm_choice() -> click.Choice:
    """The algorithms `shelfpick.planning.policies.POLICIES` registers, as a click choice."""
    from shelfpick.planning.policies import ALGORITHM_NAMES

    return click.Choice(list(ALGORITHM_NAMES))


def motion_world_choice() -> click.Choice:
    """The motion worlds `shelfpick.execution.collision.MOTION_WORLDS` registers."""
    from shelfpick.execution.collision import MOTION_WORLDS

    return click.Choice(list(MOTION_WORLDS))


def detector_choice() -> click.Choice:
    """The detectors `shelfpick.perception.detectors.DETECTORS` registers."""
    from shelfpick.perception.detectors import DETECTORS

    return click.Choice(list(DETECTORS))


def detector_option(func):
    return click.option(
        "--detector",
        type=detector_choice(),
        default=None,
        help="How objects are found in a frame (default: configs perception.detector; docs/detector.md).",
    )(func)


def with_detector(config: Config, detector: str | None) -> Config:
    """`config` with perception.detector set, when a --detector was given."""
    if detector is None:
        return config
    return config.model_copy(update={"perception": config.perception.model_copy(update={"detector": detector})})


def perception_choice() -> click.Choice:
    """The perception modes `shelfpick.execution.perceivers.PERCEPTION_MODES` registers."""
    from shelfpick.execution.perceivers import PERCEPTION_MODES

    return click.Choice(list(PERCEPTION_MODES))


def target_rule_choice() -> click.Choice:
    """The target rules `shelfpick.perception.target_rules.TARGET_RULES` registers."""
    from shelfpick.perception.target_rules import TARGET_RULES

    return click.Choice(list(TARGET_RULES))


def target_options(func):
    """`--target-rule` and `--target-image`: how perception names the target (config
    perception.target)."""
    func = click.option(
        "--target-image",
        "target_image",
        type=click.Path(),
        default=None,
        help="A photo of the target (PNG/JPEG): the detected object whose visible surface matches it is the "
        "target (implies --target-rule image).",
    )(func)
    return click.option(
        "--target-rule",
        "target_rule",
        type=target_rule_choice(),
        default=None,
        help="How the target is named (default: config perception.target.rule).",
    )(func)


def with_target(config: Config, rule: str | None, image_path: str | None, worn: bool = False):
    """(config with the target rule given on the command line, the photo read, or None), checked
    before any work: an unreadable photo, or rule `image` without one, is bad input (exit 2).
    `worn`: a simulated world dresses the target in an image (printed appearance), which names
    it when no photo is given."""
    from shelfpick.errors import ConfigError
    from shelfpick.perception.target_image import read_target_image

    t = config.perception.target
    if image_path is not None and rule not in (None, "image"):
        raise InputError(f"--target-image names the target by its photo: it goes with --target-rule image, not {rule}")
    rule = "image" if image_path is not None else rule
    given = ({"rule": rule} if rule is not None else {}) | ({"image": image_path} if image_path is not None else {})
    if given:
        from pydantic import ValidationError

        try:
            t = type(t).model_validate(t.model_dump() | given)
        except ValidationError as exc:
            reason = "; ".join(e["msg"].removeprefix("Value error, ") for e in exc.errors())
            raise ConfigError(f"--target-rule {rule}: perception.target: {reason}") from None
        config = config.model_copy(update={"perception": config.perception.model_copy(update={"target": t})})
    if t.rule != "image":
        return config, None
    path = image_path if image_path is not None else t.image
    if path is None and worn:
        return config, None
    if path is None:
        raise InputError(
            "target rule 'image' needs a photo of the target: --target-image FILE or perception.target.image"
        )
    return config, read_target_image(path)


LIGHTING_CHOICES = ("fixed", "random")


@dataclass(frozen=True)
class AppearanceOptions:
    """The command line's appearance options (None: as configured in sim.appearance)."""

    mode: str | None = None
    textures: str | None = None
    target_texture: str | None = None
    lighting: str | None = None

    def apply(self, config: Config) -> Config:
        """`config` with these options laid over it, its images checked (InputError naming a
        path that cannot be worn): called before any work."""
        from shelfpick.execution.appearance import check_appearance, with_appearance

        config = with_appearance(config, self.mode, self.textures, self.target_texture, self.lighting)
        check_appearance(config)
        return printed_target_by_image(config)


def printed_target_by_image(config: Config) -> Config:
    """Under a printed appearance, a colour target rule becomes the image rule.

    Why: a printed target has no one colour (its ground may be any hue, or the colour of a
    neighbour's stripe), while the simulator knows the image it dresses the target in, which is
    the photo a user would hold up. The nearest rule, an explicit photo, and `--target-rule`
    given after this are kept."""
    t = config.perception.target
    if not config.sim.appearance.printed or t.rule != "color":
        return config
    target = t.model_copy(update={"rule": "image"})
    return config.model_copy(update={"perception": config.perception.model_copy(update={"target": target})})


def appearance_options(func):
    """`--appearance`, `--textures`, `--target-texture` and `--lighting`, handed to the command
    as one `look` argument (an AppearanceOptions)."""
    from shelfpick.execution.appearance import APPEARANCE_MODES, IMAGE_SUFFIXES

    images = "/".join(s.lstrip(".").upper() for s in IMAGE_SUFFIXES)

    @functools.wraps(func)
    def wrapper(*args, appearance, textures, target_texture, lighting, **kwargs):
        return func(*args, look=AppearanceOptions(appearance, textures, target_texture, lighting), **kwargs)

    for option in reversed(
        [
            click.option(
                "--appearance",
                type=click.Choice(APPEARANCE_MODES),
                default=None,
                help="flat: one colour per object; printed: objects wear images (default: configs/sim.yaml).",
            ),
            click.option(
                "--textures",
                type=click.Path(),
                default=None,
                help=f"Folder of {images} images the objects wear (implies printed; reused when fewer than objects).",
            ),
            click.option(
                "--target-texture",
                type=click.Path(),
                default=None,
                help="Image the target wears and no other object does (implies printed).",
            ),
            click.option(
                "--lighting",
                type=click.Choice(LIGHTING_CHOICES),
                default=None,
                help="fixed: PyBullet's light; random: a light drawn per frame (default: configs/sim.yaml).",
            ),
        ]
    ):
        wrapper = option(wrapper)
    return wrapper
