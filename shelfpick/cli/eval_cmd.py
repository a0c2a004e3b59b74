"""`shelfpick eval`: closed-loop sweeps over generated scenes (the paper's Table 4)."""

from __future__ import annotations

import os
import shlex
from pathlib import Path

import click

from shelfpick.cli.common import (
    FiniteFloat,
    ListOption,
    algorithm_choice,
    appearance_options,
    config_option,
    detector_option,
    fail,
    get_config,
    perception_choice,
    reports_errors,
    with_detector,
)
from shelfpick.config import MAX_NOISE_SIZE, MAX_NOISE_XY, MAX_NOISE_YAW
from shelfpick.errors import EXIT_INTERRUPTED
from shelfpick.eval.executors import EXECUTORS
from shelfpick.eval.journal import JOURNAL


@click.command("eval")
@click.option("--n", "ns", type=click.IntRange(min=2), cls=ListOption, help="Scene sizes, e.g. --n 5 8.")
@click.option("--instances", type=click.IntRange(min=1), default=None, help="Default: configs/bench.yaml eval.")
@click.option("--seed", type=click.IntRange(min=0), default=None)
@click.option(
    "--algo",
    "algos",
    type=algorithm_choice(),
    cls=ListOption,
    help="One or more algorithms, all on the same scenes and seeds.",
)
@click.option("--perception", type=perception_choice(), default=None)
@click.option(
    "--noise-xy", type=FiniteFloat(min=0, max=MAX_NOISE_XY), default=None, help="σ of x and y [m] (noise mode)."
)
@click.option(
    "--noise-yaw", type=FiniteFloat(min=0, max=MAX_NOISE_YAW), default=None, help="σ of yaw [rad] (noise mode)."
)
@click.option(
    "--noise-size", type=FiniteFloat(min=0, max=MAX_NOISE_SIZE), default=None, help="σ of sizes [m] (noise mode)."
)
@click.option("--executor", type=click.Choice(list(EXECUTORS)), default="local", show_default=True)
@click.option("--address", default=None, help="An existing Ray cluster (default: start a local one).")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Parallel episodes (default: every core).")
@click.option("--out", type=click.Path(file_okay=False), default="out/eval", show_default=True)
@click.option(
    "--resume",
    is_flag=True,
    help="Continue the journal in --out, skipping finished episodes; refused if it was made with another "
    "--seed, --perception, --noise-* or config (--n, --instances, --algo may differ).",
)
@appearance_options
@detector_option
@config_option
@reports_errors
def evaluate(
    ns,
    instances,
    seed,
    algos,
    perception,
    noise_xy,
    noise_yaw,
    noise_size,
    executor,
    address,
    workers,
    out,
    resume,
    look,
    detector,
    config_path,
) -> None:
    """Success rate (with confidence interval), K, failure causes and times per algorithm and N."""
    from shelfpick.eval import sweep

    config = with_detector(look.apply(get_config(config_path)), detector)
    noise = {k: v for k, v in (("xy", noise_xy), ("yaw", noise_yaw), ("size", noise_size)) if v is not None}
    if noise:
        pipe = config.pipeline
        config = config.model_copy(
            update={"pipeline": pipe.model_copy(update={"noise": pipe.noise.model_copy(update=noise)})}
        )
    e = config.bench.eval
    ns = list(ns) or e.n
    instances = instances or e.instances
    seed = config.bench.seed if seed is None else seed
    algos = list(algos) or list(e.algorithms)
    perception = perception or e.perception
    try:
        result = sweep.run(
            ns,
            instances,
            seed,
            algos,
            perception,
            config,
            executor,
            workers or os.cpu_count() or 1,
            Path(out),
            resume,
            address,
        )
    except KeyboardInterrupt:
        # every episode that finished is in the journal: the same arguments with --resume go on
        words = ["shelfpick", "eval", "--n", *map(str, ns), "--instances", str(instances), "--seed", str(seed)]
        words += ["--algo", *algos, "--perception", perception]
        for flag, value in (("--noise-xy", noise_xy), ("--noise-yaw", noise_yaw), ("--noise-size", noise_size)):
            if value is not None:
                words += [flag, repr(value)]
        if detector:
            words += ["--detector", detector]
        for flag, value in (
            ("--appearance", look.mode),
            ("--textures", look.textures),
            ("--target-texture", look.target_texture),
            ("--lighting", look.lighting),
        ):
            if value is not None:
                words += [flag, value]
        if config_path:
            words += ["--config", config_path]
        if executor != "local":
            words += ["--executor", executor] + (["--address", address] if address else [])
        words += ["--out", str(out), "--resume"]
        fail(
            f"interrupted; the finished episodes are kept in {Path(out) / JOURNAL}. To go on: {shlex.join(words)}",
            EXIT_INTERRUPTED,
        )
        return
    paths = sweep.write(result, Path(out))
    click.echo(sweep.table(result))
    click.echo("\nwrote " + ", ".join(str(p) for p in paths), err=True)
