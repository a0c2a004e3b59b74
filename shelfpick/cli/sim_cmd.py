"""`shelfpick sim SCENE`: a whole retrieval in the simulated world."""

from __future__ import annotations

import json
import os
import sys

import click

from shelfpick.cli.common import config_option, get_config, read_scene, reports_errors
from shelfpick.errors import EXIT_NO_PLAN, EXIT_OK, InputError


def _describe_step(step) -> str:
    return (f"  {step.object}: {step.outcome} (plan {step.planning_time_s * 1e3:.1f} ms, motion "
            f"{step.motion_time_s:.2f} s, sim {step.sim_time_s:.1f} s, wall {step.wall_time_s:.1f} s)")


@click.command("sim")
@click.argument("scene_path", type=click.Path(dir_okay=False))
@click.option("--algo", type=click.Choice(["local", "global", "global-heuristic", "optimal"]), default="optimal",
              show_default=True)
@click.option("--gui", is_flag=True, help="Open PyBullet's window (needs a display).")
@click.option("--gif", type=click.Path(dir_okay=False), default=None, help="Write an animation of the episode.")
@click.option("--json", "as_json", is_flag=True, help="Per-step and overall report as one JSON object.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
              help="Seeds IK restarts and OMPL (once per process).")
@config_option
@reports_errors
def sim(scene_path, algo, gui, gif, as_json, seed, config_path) -> None:
    """Retrieve the target in physics: remove the planned obstacles into the tub, then pull it out.

    Exit status 0 on success, 3 when the retrieval failed (the cause is reported), 2 on bad input.
    """
    from shelfpick.execution.episode import run_episode

    if gui and not os.environ.get("DISPLAY"):
        raise InputError("--gui needs a display, and DISPLAY is not set (run headless without --gui)")
    config = get_config(config_path)
    scene = read_scene(scene_path, config)
    progress = None if as_json else (lambda step: click.echo(_describe_step(step)))
    result = run_episode(scene, algo, config, seed=seed, gui=gui, gif=gif, scene_path=scene_path, progress=progress)
    if as_json:
        click.echo(json.dumps(result.to_json()))
    else:
        verdict = "success" if result.success else f"failed: {result.cause}"
        click.echo(f"{scene_path}: {algo}: {verdict}; K={result.k}, planning {result.planning_time_s * 1e3:.1f} ms, "
                   f"motion planning {result.motion_time_s:.2f} s, simulated {result.sim_time_s:.1f} s, "
                   f"wall {result.wall_time_s:.1f} s")
        if gif:
            click.echo(f"wrote {gif}", err=True)
    sys.exit(EXIT_OK if result.success else EXIT_NO_PLAN)
