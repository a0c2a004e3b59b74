"""`shelfpick record SCENE --out BAG`: render a scene with the simulated D435i into a ROS bag."""

from __future__ import annotations

from contextlib import ExitStack
from pathlib import Path

import click

from shelfpick.cli.common import (
    appearance_options,
    bag_format_option,
    cell_option,
    config_option,
    force_option,
    get_config,
    read_scene,
    reports_errors,
    ros_distro_option,
)
from shelfpick.config import CAMERA_MOUNTS


@click.command("record")
@click.argument("scene_path", type=click.Path(dir_okay=False))
@click.option(
    "--out", "out", required=True, type=click.Path(), help="Bag to write (a directory for ROS2, a .bag for ROS1)."
)
@bag_format_option("fmt", "ROS2 (sqlite3 or mcap storage) or ROS1.")
@click.option(
    "--camera",
    "cameras",
    type=click.Choice(CAMERA_MOUNTS),
    multiple=True,
    default=("fixed",),
    show_default=True,
    help="Repeat for a look-around: one frame per view, in this order (`perceive --fuse` reads them together).",
)
@click.option(
    "--seed",
    type=click.IntRange(min=0),
    default=0,
    show_default=True,
    help="Seeds the depth noise, and the prints the objects wear.",
)
@ros_distro_option
@appearance_options
@cell_option
@force_option
@config_option
@reports_errors
def record(scene_path, out, fmt, cameras, seed, ros_distro, look, cell_path, force, config_path) -> None:
    """Headless render of SCENE at rest, written with realsense-ros topics and types; the scene
    itself goes on the ground-truth topic for evaluation (perception never reads it).

    With a printed appearance, the image the target wears is written beside the bag as
    `<bag name>.target.png`: a photo of the target, for naming it by its picture."""
    from shelfpick.cli.perceive_cmd import bag_input_error
    from shelfpick.datasets.bag_common import BagError
    from shelfpick.datasets.bag_writer import write_bag
    from shelfpick.execution.recording import RecordingError, record_scene
    from shelfpick.outputs import bag_kind, check_distinct, check_output, staged

    inputs = [scene_path, config_path, cell_path, look.textures, look.target_texture]
    check_output(out, inputs=inputs, force=force, kinds=bag_kind(fmt))
    config = look.apply(get_config(config_path, cell_path))
    photo = target_photo_path(out) if config.sim.appearance.printed else None
    if photo is not None:
        check_output(photo, inputs=inputs, force=force, kinds="figure")
        check_distinct(out, photo)
    scene = read_scene(scene_path, config)
    with ExitStack() as outputs:  # the bag and the photo both complete before either is renamed into place
        bag = outputs.enter_context(staged(out))
        try:
            shot = record_scene(scene, config, list(cameras), seed)
            write_bag(
                bag, shot.recording, fmt, config.perception.topics, config.camera.frame_ids, ros_distro=ros_distro
            )
        except (BagError, RecordingError) as exc:
            raise bag_input_error(exc, out, bag) from None
        if photo is not None:
            from PIL import Image

            Image.fromarray(shot.textures[scene.target]).save(outputs.enter_context(staged(photo)))
    n = len(shot.recording.frames)
    click.echo(f"wrote {out} ({fmt}, {' + '.join(cameras)} camera, {n} frame{'s' * (n > 1)})")
    if photo is not None:
        click.echo(f"wrote {photo} (the image the target wears)")


def target_photo_path(out: str) -> Path:
    """Where `record` puts the target's image: beside the bag, named after it."""
    p = Path(out)
    return p.parent / f"{p.stem}.target.png"
