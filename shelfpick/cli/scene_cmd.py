"""`shelfpick scene generate|show`: make random instances and look at them."""

from __future__ import annotations

import json

import click

from shelfpick.cli.common import (
    FiniteFloat,
    algorithm_choice,
    cell_option,
    config_option,
    force_option,
    get_config,
    read_scene,
    reports_errors,
)
from shelfpick.config import MAX_SHELF_SIZE
from shelfpick.datasets.generator import generate_scene
from shelfpick.outputs import check_output, staged
from shelfpick.planning.model import GraspModel
from shelfpick.planning.policies import plan_with
from shelfpick.scene_io import save_scene, scene_to_dict


@click.group("scene")
def scene() -> None:
    """Generate and draw scene files."""


@scene.command("generate")
@click.option("--n", "n", type=click.IntRange(min=2), required=True, help="Number of objects, the target included.")
@click.option("--seed", type=click.IntRange(min=0), required=True)
@click.option("--out", type=click.Path(dir_okay=False), default=None, help="Scene file to write (default: stdout).")
@click.option(
    "--width",
    type=FiniteFloat(min=0, min_open=True, max=MAX_SHELF_SIZE),
    default=None,
    help="Workspace width [m] about the cell's middle (default: the cell's).",
)
@click.option(
    "--depth",
    type=FiniteFloat(min=0, min_open=True, max=MAX_SHELF_SIZE),
    default=None,
    help="Workspace depth [m] from the cell's front edge (default: the cell's).",
)
@cell_option
@force_option
@config_option
@reports_errors
def generate(
    n: int,
    seed: int,
    out: str | None,
    width: float | None,
    depth: float | None,
    cell_path: str | None,
    force: bool,
    config_path: str | None,
) -> None:
    """A random instance as in the paper (Sec. IV-A2) on the cell's workspace; the same seed gives the same scene."""
    if out:
        check_output(out, inputs=[config_path, cell_path], force=force, kinds="scene")
    config = get_config(config_path, cell_path)
    s = generate_scene(n, seed, config, width=width, depth=depth)
    if out:
        with staged(out) as tmp:
            save_scene(s, tmp)
        click.echo(f"wrote {out} ({n} objects, seed {seed})", err=True)
    else:
        click.echo(json.dumps(scene_to_dict(s), indent=2))


@scene.command("show")
@click.argument("scene_path", type=click.Path(dir_okay=False))
@click.option("--plan", "algo", type=algorithm_choice(), default=None, help="Also plan and number the removals.")
@click.option(
    "--out", type=click.Path(dir_okay=False), required=True, help="Picture to write (.png; .pdf or .svg also work)."
)
@force_option
@config_option
@reports_errors
def show(scene_path: str, algo: str | None, out: str, force: bool, config_path: str | None) -> None:
    """Top view with the target's graspable and blocked directions, and its polar histogram."""
    from shelfpick.viz.scene_plot import draw_scene

    check_output(out, inputs=[scene_path, config_path], force=force, kinds="figure")
    config = get_config(config_path)
    s = read_scene(scene_path, config)
    result = plan_with(algo, s, config) if algo else None
    with staged(out) as tmp:
        draw_scene(GraspModel(s, config), tmp, result, title=scene_path)
    click.echo(f"wrote {out}", err=True)
