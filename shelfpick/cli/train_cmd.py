"""`shelfpick train detector`: the learned detector's weights from a generated dataset."""

from __future__ import annotations

import json

import click

from shelfpick.cli.common import FiniteFloat, config_option, force_option, get_config, reports_errors


@click.group("train")
def train() -> None:
    """Train learned components (docs/detector.md)."""


@train.command("detector")
@click.option(
    "--data",
    type=click.Path(file_okay=False),
    required=True,
    multiple=True,
    help="A `dataset generate` folder (repeat to train on several).",
)
@click.option("--out", type=click.Path(dir_okay=False), required=True, help="Weights file to write (.pt).")
@click.option("--epochs", type=click.IntRange(min=1), default=None, help="Default: configs/detector.yaml train.epochs.")
@click.option("--seed", type=click.IntRange(min=0), default=None, help="Default: configs/detector.yaml train.seed.")
@click.option(
    "--time-limit",
    "time_limit",
    type=FiniteFloat(min=0, min_open=True),
    default=None,
    help="Minutes of training after which the current epoch is the last.",
)
@click.option("--json", "as_json", is_flag=True, help="Print the validation figures as JSON.")
@force_option
@config_option
@reports_errors
def detector(data, out, epochs, seed, time_limit, as_json, force, config_path) -> None:
    """Train the detector network on DATA, print a validation table, write the weights atomically."""
    from tqdm import tqdm

    from shelfpick.outputs import check_output, staged

    check_output(out, inputs=[*data, config_path], force=force, kinds="weights")
    config = get_config(config_path)
    from shelfpick.datasets.detector_data import dataset_frames
    from shelfpick.perception.detector_net import save_detector
    from shelfpick.perception.detector_train import train_detector, validation_table

    for folder in data:  # an empty or missing folder is refused before torch is imported
        dataset_frames(folder)
    tc = config.detector.train
    epochs = epochs or tc.epochs
    seed = tc.seed if seed is None else seed
    bars: dict[str, tqdm] = {}

    def progress(stage: str, done: int, total: int) -> None:
        bar = bars.get(stage)
        if bar is None:
            for old in bars.values():
                old.close()
            bars.clear()
            bar = bars[stage] = tqdm(
                total=total, desc=stage, unit="frame" if stage in ("load", "validate") else "batch"
            )
        bar.update(done - bar.n)

    net, arch, settings, result = train_detector(
        list(data), config, epochs, seed, time_limit * 60.0 if time_limit else None, progress
    )
    for bar in bars.values():
        bar.close()
    with staged(out) as tmp:
        save_detector(net, arch, settings, result.meta, tmp)
    if as_json:
        click.echo(json.dumps(result.meta))
    else:
        last = result.losses[-1] if result.losses else {}
        click.echo(
            f"trained {result.epochs} epoch(s) on {result.train_frames} frames "
            f"(validated on {result.val_frames}) in {result.wall_s:.0f} s, seed {seed}"
        )
        if last:
            click.echo("last epoch losses: " + ", ".join(f"{k} {v:.4f}" for k, v in last.items() if k != "epoch"))
        click.echo(validation_table(result.validation))
    click.echo(f"wrote {out}", err=True)
