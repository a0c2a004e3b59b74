"""`shelfpick sim SCENE`: a whole retrieval in the simulated world."""

from __future__ import annotations

import json
import os
import sys
from contextlib import ExitStack

import click

from shelfpick.cli.common import (
    algorithm_choice,
    appearance_options,
    bag_format_option,
    cell_option,
    config_option,
    detector_option,
    force_option,
    get_config,
    read_scene,
    refuse_infeasible,
    reports_errors,
    ros_distro_option,
    with_detector,
)
from shelfpick.cli.episode_output import describe_step, exit_code, verdict, write_episode_bag
from shelfpick.config import CAMERA_MOUNTS
from shelfpick.errors import InputError


@click.command("sim")
@click.argument("scene_path", type=click.Path(dir_okay=False))
@click.option("--algo", type=algorithm_choice(), default="optimal", show_default=True)
@click.option("--gui", is_flag=True, help="Open PyBullet's window (needs a display).")
@click.option("--gif", type=click.Path(dir_okay=False), default=None, help="Write an animation of the episode.")
@click.option("--json", "as_json", is_flag=True, help="Per-step and overall report as one JSON object.")
@click.option(
    "--seed",
    type=click.IntRange(min=0),
    default=0,
    show_default=True,
    help="Seeds IK restarts and OMPL (once per process).",
)
@click.option(
    "--record",
    "record_path",
    type=click.Path(),
    default=None,
    help="Write the episode as a bag: a frame before each removal and after the last.",
)
@click.option(
    "--camera", type=click.Choice(CAMERA_MOUNTS), default="fixed", show_default=True, help="Which camera --record uses."
)
@bag_format_option("fmt", "Bag format for --record.")
@ros_distro_option
@appearance_options
@detector_option
@cell_option
@force_option
@config_option
@reports_errors
def sim(
    scene_path,
    algo,
    gui,
    gif,
    as_json,
    seed,
    record_path,
    camera,
    fmt,
    ros_distro,
    look,
    detector,
    cell_path,
    force,
    config_path,
) -> None:
    """Retrieve the target in physics: remove the planned obstacles into the tub, then pull it out.

    Exit status 0 on success, 3 when no plan was found, 4 when the retrieval failed (the cause
    is reported), 2 on bad input.
    """
    from shelfpick.execution.episode import EpisodeCamera, run_episode
    from shelfpick.outputs import bag_kind, check_distinct, check_output, staged

    if gui and not os.environ.get("DISPLAY"):
        raise InputError("--gui needs a display, and DISPLAY is not set (run headless without --gui)")
    inputs = [scene_path, config_path, cell_path, look.textures, look.target_texture]
    if gif is not None:
        check_output(gif, inputs=inputs, force=force, kinds="animation")
    if record_path is not None:
        check_output(record_path, inputs=inputs, force=force, kinds=bag_kind(fmt))
    check_distinct(gif, record_path)
    config = with_detector(look.apply(get_config(config_path, cell_path)), detector)
    scene = read_scene(scene_path, config)
    refuse_infeasible(scene, config, algo)
    progress = None if as_json else (lambda step: click.echo(describe_step(step)))
    cam = EpisodeCamera(camera, config, seed) if record_path else None
    with ExitStack() as outputs:  # every output complete before any is renamed into place
        result = run_episode(
            scene,
            algo,
            config,
            seed=seed,
            gui=gui,
            gif=str(outputs.enter_context(staged(gif))) if gif else None,
            scene_path=scene_path,
            progress=progress,
            camera=cam,
        )
        if cam is not None:
            write_episode_bag(outputs, record_path, cam.frames, scene, fmt, config, ros_distro)
    if cam is not None:
        click.echo(f"wrote {record_path} ({len(cam.frames)} frames)", err=True)
    if as_json:
        click.echo(json.dumps(result.to_json()))
    else:
        click.echo(
            f"{scene_path}: {algo}: {verdict(result)}; K={result.k}, planning {result.planning_time_s * 1e3:.1f} ms, "
            f"motion planning {result.motion_time_s:.2f} s, simulated {result.sim_time_s:.1f} s, "
            f"wall {result.wall_time_s:.1f} s"
        )
        if gif:
            click.echo(f"wrote {gif}", err=True)
    sys.exit(exit_code(result))
