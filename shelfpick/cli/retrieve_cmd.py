"""`shelfpick retrieve SCENE`: a closed-loop retrieval, acting on what the robot perceives."""

from __future__ import annotations

import json
import sys

import click

from shelfpick.cli.common import config_option, get_config, read_scene, reports_errors
from shelfpick.cli.sim_cmd import _describe_step
from shelfpick.errors import EXIT_NO_PLAN, EXIT_OK


@click.command("retrieve")
@click.argument("scene_path", type=click.Path(dir_okay=False))
@click.option("--algo", type=click.Choice(["local", "global", "optimal", "robust"]), default="robust",
              show_default=True)
@click.option("--perception", type=click.Choice(["sim-camera", "noise", "truth"]), default="sim-camera",
              show_default=True, help="How the robot sees the world (the scene file is the truth).")
@click.option("--gif", type=click.Path(dir_okay=False), default=None, help="Write an animation of the episode.")
@click.option("--json", "as_json", is_flag=True, help="Per-step and overall report as one JSON object.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@config_option
@reports_errors
def retrieve(scene_path, algo, perception, gif, as_json, seed, config_path) -> None:
    """Retrieve the target in physics, planning only on perceived poses.

    Exit status 0 on success, 3 when the retrieval failed (the cause is reported), 2 on bad input.
    """
    from shelfpick.execution.retrieve import retrieve as run

    config = get_config(config_path)
    scene = read_scene(scene_path, config)
    progress = None if as_json else (lambda step: click.echo(_describe_step(step)))
    result = run(scene, algo, perception, config, seed=seed, gif=gif, progress=progress)
    result.scene = scene_path
    if as_json:
        click.echo(json.dumps(result.to_json()))
    else:
        verdict = "success" if result.success else f"failed: {result.cause}"
        click.echo(f"{scene_path}: {algo} on {perception}: {verdict}; K={result.k}, perception "
                   f"{result.perception_time_s:.2f} s, motion planning {result.motion_time_s:.2f} s, "
                   f"wall {result.wall_time_s:.1f} s")
        if gif:
            click.echo(f"wrote {gif}", err=True)
    sys.exit(EXIT_OK if result.success else EXIT_NO_PLAN)
