"""`shelfpick plan SCENE...`: plan removals for one or many scene files."""

from __future__ import annotations

import json
import sys

import click
from tqdm import tqdm

from shelfpick.cli.common import algorithm_choice, config_option, get_config, read_scene, reports_errors
from shelfpick.errors import EXIT_BAD_INPUT, EXIT_NO_PLAN, EXIT_OK, InputError
from shelfpick.planning.plan import PlanResult
from shelfpick.planning.policies import plan_with


def _plan_with_motion(scene, algo: str, config, seed: int) -> PlanResult:
    from shelfpick.execution.feasibility import MotionFeasibility
    from shelfpick.execution.motion import seed_ompl
    from shelfpick.execution.world import SimWorld

    seed_ompl(seed)
    with SimWorld(scene, config, seen=False) as world:
        return plan_with(algo, scene, config, feasible=MotionFeasibility(world, config, seed))


def _line(path: str, r: PlanResult) -> str:
    head = f"{path}: {r.algorithm}"
    if r.valid:
        opt = {True: ", optimal", False: ", not optimal", None: ""}[r.optimal]
        motion = f", of which motion planning {r.motion_time_s * 1e3:.0f} ms" if r.motion_time_s else ""
        return (
            f"{head}: K={r.removed}{opt} (lower bound {r.lower_bound}) "
            f"remove {' -> '.join(r.sequence)} [{r.planning_time_s * 1e3:.2f} ms{motion}]"
        )
    return f"{head}: {r.status}: {r.reason}"


def _error_line(path: str, algo: str, exc: InputError) -> dict[str, object]:
    """The --json line of a rejected scene: the keys of a planned one, status "error"."""
    return {
        "scene": path,
        "algorithm": algo,
        "target": None,
        "sequence": [],
        "removed": None,
        "valid": False,
        "optimal": None,
        "lower_bound": None,
        "planning_time_s": None,
        "status": "error",
        "reason": exc.message,
    }


@click.command("plan")
@click.argument("scenes", nargs=-1, required=True, type=click.Path())
@click.option(
    "--algo",
    type=algorithm_choice(),
    default=None,
    help="Planner (default: planner.default_algo in configs/planner.yaml).",
)
@config_option
@click.option("--json", "as_json", is_flag=True, help="One JSON object per scene per line.")
@click.option(
    "--motion", is_flag=True, help="Accept a removal only if the simulated robot can plan its grasp motion (OMPL)."
)
@click.option(
    "--seed", type=click.IntRange(min=0), default=0, show_default=True, help="With --motion: IK and OMPL seed."
)
@reports_errors
def plan(
    scenes: tuple[str, ...], algo: str | None, config_path: str | None, as_json: bool, motion: bool, seed: int
) -> None:
    """Plan which obstacles to remove, in which order, to grasp each scene's target.

    Exit status: 0 all planned, 3 some scene has no plan, 2 bad input (every other scene is
    still planned and reported).
    """
    config = get_config(config_path)
    algo = algo or config.planner.default_algo
    bad, no_plan = False, False
    for path in tqdm(scenes, desc="planning", unit="scene", disable=None if len(scenes) > 1 else True, file=sys.stderr):
        try:
            scene = read_scene(path, config)
        except InputError as exc:
            # a directory, a device or a bad file: one line for it, and the other scenes still planned
            click.echo(f"shelfpick: error: {exc}", err=True)
            if as_json:
                click.echo(json.dumps(_error_line(path, algo, exc)))
            bad = True
            continue
        result = _plan_with_motion(scene, algo, config, seed) if motion else plan_with(algo, scene, config)
        no_plan |= not result.valid
        click.echo(json.dumps(result.to_json(path)) if as_json else _line(path, result))
    sys.exit(EXIT_BAD_INPUT if bad else EXIT_NO_PLAN if no_plan else EXIT_OK)
