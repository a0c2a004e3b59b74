"""`shelfpick retrieve SCENE`: a closed-loop retrieval, acting on what the robot perceives."""

from __future__ import annotations

import json
import sys
from contextlib import ExitStack

import click

from shelfpick.cli.common import (
    algorithm_choice,
    appearance_options,
    cell_option,
    config_option,
    detector_option,
    force_option,
    get_config,
    perception_choice,
    read_scene,
    refuse_infeasible,
    reports_errors,
    target_options,
    with_detector,
    with_target,
)
from shelfpick.cli.episode_output import describe_step, exit_code, verdict
from shelfpick.errors import InputError


@click.command("retrieve")
@click.argument("scene_path", type=click.Path(dir_okay=False))
@click.option("--algo", type=algorithm_choice(), default="robust", show_default=True)
@click.option(
    "--perception",
    type=perception_choice(),
    default="sim-camera",
    show_default=True,
    help="How the robot sees the world (the scene file is the truth).",
)
@click.option("--gif", type=click.Path(dir_okay=False), default=None, help="Write an animation of the episode.")
@click.option("--json", "as_json", is_flag=True, help="Per-step and overall report as one JSON object.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@target_options
@appearance_options
@detector_option
@cell_option
@force_option
@config_option
@reports_errors
def retrieve(
    scene_path,
    algo,
    perception,
    gif,
    as_json,
    seed,
    target_rule,
    target_image,
    look,
    detector,
    cell_path,
    force,
    config_path,
) -> None:
    """Retrieve the target in physics, planning only on perceived poses.

    Exit status 0 on success, 3 when no plan was found, 4 when the retrieval failed (the cause
    is reported), 2 on bad input.
    """
    from shelfpick.execution.episode import run_episode
    from shelfpick.outputs import check_output, staged

    if gif is not None:
        check_output(
            gif,
            inputs=[scene_path, config_path, cell_path, look.textures, look.target_texture, target_image],
            force=force,
            kinds="animation",
        )
    if (target_rule is not None or target_image is not None) and perception != "sim-camera":
        raise InputError(
            f"--perception {perception} reads the target from the scene: name it by rule or photo only with sim-camera"
        )
    config = with_detector(look.apply(get_config(config_path, cell_path)), detector)
    config, _ = with_target(config, target_rule, target_image, worn=config.sim.appearance.mode == "printed")
    scene = read_scene(scene_path, config)
    refuse_infeasible(scene, config, algo)
    progress = None if as_json else (lambda step: click.echo(describe_step(step)))
    with ExitStack() as outputs:
        result = run_episode(
            scene,
            algo,
            config,
            perception=perception,
            seed=seed,
            gif=str(outputs.enter_context(staged(gif))) if gif else None,
            scene_path=scene_path,
            progress=progress,
        )
    if as_json:
        click.echo(json.dumps(result.to_json()))
    else:
        click.echo(
            f"{scene_path}: {algo} on {perception}: {verdict(result)}; K={result.k}, perception "
            f"{result.perception_time_s:.2f} s, motion planning {result.motion_time_s:.2f} s, "
            f"wall {result.wall_time_s:.1f} s"
        )
        if gif:
            click.echo(f"wrote {gif}", err=True)
    sys.exit(exit_code(result))
