"""`shelfpick bench planners`: the planner benchmark."""

from __future__ import annotations

from pathlib import Path

import click

from shelfpick.bench import planners as planner_bench
from shelfpick.cli.common import (
    FiniteFloat,
    ListOption,
    algorithm_choice,
    appearance_options,
    bag_format_option,
    config_option,
    detector_choice,
    force_option,
    get_config,
    motion_world_choice,
    perception_choice,
    reports_errors,
)
from shelfpick.config import CAMERA_MOUNTS, MAX_SHELF_SIZE
from shelfpick.outputs import check_output, staged_folder


def _check_out(out: str, force: bool, config_path: str | None) -> None:
    check_output(out, inputs=[config_path], force=force, kinds="folder")


def _write_folder(write, result, out: str) -> list[Path]:
    """A benchmark's files written into a fresh folder, moved onto `out` whole when complete."""
    with staged_folder(out) as new:
        paths = write(result, new)
    return [Path(out) / p.relative_to(new) for p in paths]


@click.group("bench")
def bench() -> None:
    """Measured benchmarks (figures, tables, plots)."""


@bench.command("planners")
@click.option(
    "--n",
    "ns",
    type=click.IntRange(min=2),
    cls=ListOption,
    help="Scene sizes (repeat or list: --n 7 10 13 16). Default: configs/bench.yaml.",
)
@click.option("--instances", type=click.IntRange(min=1), default=None)
@click.option("--seed", type=click.IntRange(min=0), default=None)
@click.option(
    "--algo",
    "algos",
    type=algorithm_choice(),
    cls=ListOption,
    help="One or more algorithms (default: configs/bench.yaml).",
)
@click.option(
    "--width",
    type=FiniteFloat(min=0, min_open=True, max=MAX_SHELF_SIZE),
    default=None,
    help="Shelf width [m] for large N.",
)
@click.option("--out", type=click.Path(file_okay=False), default="out/bench-planners", show_default=True)
@force_option
@config_option
@reports_errors
def planners(ns, instances, seed, algos, width, out, force, config_path) -> None:
    """Success rate, K, planning time and nodes per algorithm and N."""
    _check_out(out, force, config_path)
    config = get_config(config_path)
    b = config.bench
    result = planner_bench.run(
        list(ns) or b.n,
        instances or b.instances,
        b.seed if seed is None else seed,
        list(algos) or b.algorithms,
        config,
        width=width,
    )
    paths = _write_folder(planner_bench.write, result, out)
    click.echo(planner_bench.table(result))
    click.echo("\nwrote " + ", ".join(str(p) for p in paths), err=True)


@bench.command("sim")
@click.option("--n", "ns", type=click.IntRange(min=2), cls=ListOption, help="Scene sizes, e.g. --n 7 10 13 16.")
@click.option("--instances", type=click.IntRange(min=1), default=None, help="Default: configs/bench.yaml.")
@click.option("--seed", type=click.IntRange(min=0), default=None)
@click.option(
    "--algo",
    "algos",
    type=algorithm_choice(),
    cls=ListOption,
    help="One or more algorithms (default: configs/bench.yaml).",
)
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Processes (default: every core).")
@click.option("--out", type=click.Path(file_okay=False), default="out/bench-sim", show_default=True)
@force_option
@config_option
@reports_errors
def sim(ns, instances, seed, algos, workers, out, force, config_path) -> None:
    """Success rate, K, planning, motion-planning and episode times of whole retrievals in physics."""
    import os

    from shelfpick.bench import sim as sim_bench

    _check_out(out, force, config_path)
    config = get_config(config_path)
    b = config.bench
    result = sim_bench.run(
        list(ns) or b.sim.n,
        instances or b.sim.instances,
        b.seed if seed is None else seed,
        list(algos) or b.sim.algorithms,
        config,
        workers or os.cpu_count() or 1,
    )
    paths = _write_folder(sim_bench.write, result, out)
    click.echo(sim_bench.table(result))
    click.echo("\nwrote " + ", ".join(str(p) for p in paths), err=True)


@bench.command("sim-merge")
@click.argument("folders", nargs=-1, required=True, type=click.Path(file_okay=False))
@click.option("--out", type=click.Path(file_okay=False), default="out/bench-sim-merged", show_default=True)
@force_option
@reports_errors
def sim_merge(folders, out, force) -> None:
    """One `bench sim` table of several runs on the same scenes (same --seed), e.g. one per
    algorithm run one after another: summarised afresh, with global's K against local's
    scene by scene."""
    from shelfpick.bench import sim as sim_bench

    check_output(out, inputs=list(folders), force=force, kinds="folder")
    result = sim_bench.merge([Path(f) for f in folders])
    paths = _write_folder(sim_bench.write, result, out)
    click.echo(sim_bench.table(result))
    click.echo("\nwrote " + ", ".join(str(p) for p in paths), err=True)


@bench.command("motion")
@click.option("--grasp-n", type=click.IntRange(min=2), default=None, help="Objects per scene of the one-grasp timing.")
@click.option(
    "--plan-n", "plan_ns", type=click.IntRange(min=2), cls=ListOption, help="Scene sizes of the plan --motion timing."
)
@click.option("--instances", type=click.IntRange(min=1), default=None, help="Default: configs/bench.yaml.")
@click.option("--seed", type=click.IntRange(min=0), default=None)
@click.option(
    "--world",
    "worlds",
    type=motion_world_choice(),
    cls=ListOption,
    help="Motion worlds to time (default: configs/bench.yaml motion.worlds).",
)
@click.option("--out", type=click.Path(file_okay=False), default="out/bench-motion", show_default=True)
@force_option
@config_option
@reports_errors
def motion(grasp_n, plan_ns, instances, seed, worlds, out, force, config_path) -> None:
    """Time to plan one grasp (median, p95) and a whole plan --motion --algo global, per motion world."""
    from shelfpick.bench import motion as motion_bench

    _check_out(out, force, config_path)
    config = get_config(config_path)
    b = config.bench
    result = motion_bench.run(
        grasp_n or b.motion.grasp_n,
        list(plan_ns) or b.motion.plan_n,
        instances or b.motion.instances,
        b.seed if seed is None else seed,
        list(worlds) or b.motion.worlds,
        config,
    )
    paths = _write_folder(motion_bench.write, result, out)
    click.echo(motion_bench.table(result))
    click.echo("\nwrote " + ", ".join(str(p) for p in paths), err=True)


@bench.command("retrieve")
@click.option("--n", type=click.IntRange(min=2), default=None, help="Objects per scene (default: configs/bench.yaml).")
@click.option(
    "--seeds",
    "seeds",
    type=click.IntRange(min=0),
    cls=ListOption,
    help="Scene seeds, as `scene generate --seed` (default: configs/bench.yaml).",
)
@click.option("--algo", type=algorithm_choice(), default=None)
@click.option("--perception", type=perception_choice(), default=None)
@click.option(
    "--target",
    "target_s",
    type=FiniteFloat(min=0, min_open=True),
    default=None,
    help="Wall-time target per episode [s] (default: configs/bench.yaml).",
)
@click.option("--out", type=click.Path(file_okay=False), default="out/bench-retrieve", show_default=True)
@force_option
@config_option
@reports_errors
def retrieve(n, seeds, algo, perception, target_s, out, force, config_path) -> None:
    """Closed-loop episodes timed one at a time against a wall-time target."""
    from shelfpick.bench import episode_time

    _check_out(out, force, config_path)
    config = get_config(config_path)
    b = config.bench.retrieve
    result = episode_time.run(
        n or b.n,
        list(seeds) or b.seeds,
        algo or b.algorithm,
        perception or b.perception,
        target_s or b.wall_target_s,
        config,
    )
    paths = _write_folder(episode_time.write, result, out)
    click.echo(episode_time.table(result))
    click.echo("\nwrote " + ", ".join(str(p) for p in paths), err=True)


@bench.command("perception")
@click.option("--n", "ns", type=click.IntRange(min=1), cls=ListOption, help="Scene sizes, e.g. --n 5 8 10.")
@click.option("--instances", type=click.IntRange(min=1), default=None, help="Default: configs/bench.yaml.")
@click.option("--seed", type=click.IntRange(min=0), default=None)
@bag_format_option("fmt_bag", "Bag format each scene is recorded to and read back from.")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Processes (default: every core).")
@click.option(
    "--camera",
    "cameras",
    type=click.Choice(CAMERA_MOUNTS),
    multiple=True,
    help="Views recorded and fused per scene, repeatable (default: configs/bench.yaml).",
)
@click.option("--out", type=click.Path(file_okay=False), default="out/bench-perception", show_default=True)
@appearance_options
@click.option(
    "--detector",
    "detectors",
    type=detector_choice(),
    cls=ListOption,
    help="Detectors compared on the same scenes, e.g. --detector geometric hybrid (default: perception.detector).",
)
@force_option
@config_option
@reports_errors
def perception(ns, instances, seed, fmt_bag, workers, cameras, out, look, detectors, force, config_path) -> None:
    """Recall, precision, pose and size errors, shape accuracy, plan validity on the truth, and
    time per frame, per detector."""
    import os

    from shelfpick.bench import perception as perception_bench

    _check_out(out, force, config_path)
    config = look.apply(get_config(config_path))
    if cameras:
        pc = config.bench.perception.model_copy(update={"cameras": list(cameras)})
        config = config.model_copy(update={"bench": config.bench.model_copy(update={"perception": pc})})
    b = config.bench
    result = perception_bench.run(
        list(ns) or b.perception.n,
        instances or b.perception.instances,
        b.seed if seed is None else seed,
        config,
        workers or os.cpu_count() or 1,
        fmt_bag,
        detectors=list(detectors) or None,
    )
    paths = _write_folder(perception_bench.write, result, out)
    click.echo(perception_bench.table(result))
    click.echo("\nwrote " + ", ".join(str(p) for p in paths), err=True)


@bench.command("twin")
@click.option(
    "--n", "ns", type=click.IntRange(min=2), cls=ListOption, help="Scene sizes (default: configs/bench.yaml)."
)
@click.option("--instances", type=click.IntRange(min=1), default=None, help="Default: configs/bench.yaml.")
@click.option("--seed", type=click.IntRange(min=0), default=None)
@click.option("--algo", type=algorithm_choice(), default=None, help="Default: configs/bench.yaml (robust).")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Processes (default: every core).")
@click.option("--out", type=click.Path(file_okay=False), default="out/bench-twin", show_default=True)
@force_option
@config_option
@reports_errors
def twin(ns, instances, seed, algo, workers, out, force, config_path) -> None:
    """`run BAG --execute` on the scenes `bench perception` records: retrieval in the digital
    twin, the twin's depth against the recording's, where perception was right and overall."""
    import os

    from shelfpick.bench import twin as twin_bench

    _check_out(out, force, config_path)
    config = get_config(config_path)
    b = config.bench
    result = twin_bench.run(
        list(ns) or b.twin.n,
        instances or b.twin.instances,
        b.seed if seed is None else seed,
        algo or b.twin.algorithm,
        config,
        workers or os.cpu_count() or 1,
    )
    paths = _write_folder(twin_bench.write, result, out)
    click.echo(twin_bench.table(result))
    click.echo("\nwrote " + ", ".join(str(p) for p in paths), err=True)


@bench.command("fits")
@click.option(
    "--repeats", type=click.IntRange(min=1), default=None, help="Timed runs per fit (default: configs/bench.yaml)."
)
@click.option(
    "--points", type=click.IntRange(min=1), default=None, help="Points per view (default: configs/bench.yaml)."
)
@click.option("--out", type=click.Path(file_okay=False), default="out/bench-fits", show_default=True)
@force_option
@config_option
@reports_errors
def fits(repeats, points, out, force, config_path) -> None:
    """Min and median wall time of each shape fit on one ray-cast view per shape."""
    from shelfpick.bench import fits as fit_bench

    _check_out(out, force, config_path)
    config = get_config(config_path)
    result = fit_bench.run(config, repeats, points)
    paths = _write_folder(fit_bench.write, result, out)
    click.echo(fit_bench.table(result))
    click.echo("\nwrote " + ", ".join(str(p) for p in paths), err=True)
