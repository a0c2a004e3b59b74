"""Entry point of the `shelfpick` command."""

from __future__ import annotations

import click

from shelfpick import __version__
from shelfpick.cli.bench_cmd import bench
from shelfpick.cli.cell_cmd import cell
from shelfpick.cli.dataset_cmd import dataset
from shelfpick.cli.demo_cmd import demo
from shelfpick.cli.eval_cmd import evaluate
from shelfpick.cli.perceive_cmd import perceive
from shelfpick.cli.plan_cmd import plan
from shelfpick.cli.reach_cmd import reach_map
from shelfpick.cli.record_cmd import record
from shelfpick.cli.report_cmd import report
from shelfpick.cli.retrieve_cmd import retrieve
from shelfpick.cli.run_cmd import run
from shelfpick.cli.scene_cmd import scene
from shelfpick.cli.sim_cmd import sim
from shelfpick.cli.train_cmd import train


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="shelfpick")
def cli() -> None:
    """Get a side-grasping robot to a target buried in a cluttered shelf."""


for command in (
    plan,
    scene,
    cell,
    sim,
    record,
    perceive,
    run,
    retrieve,
    evaluate,
    bench,
    report,
    demo,
    dataset,
    train,
    reach_map,
):
    cli.add_command(command)


def main() -> None:
    cli()
