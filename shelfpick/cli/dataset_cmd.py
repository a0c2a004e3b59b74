"""`shelfpick dataset`: labelled simulated frames for training the learned detector, and photos
for objects to wear."""

from __future__ import annotations

import click

from shelfpick.cli.common import config_option, force_option, get_config, reports_errors


@click.group("dataset")
def dataset() -> None:
    """Training data for the learned detector (docs/dataset.md)."""


@dataset.command("generate")
@click.option("--frames", type=click.IntRange(min=1), required=True, help="Frames to write (one per tripod per scene).")
@click.option("--out", type=click.Path(file_okay=False), required=True, help="Folder to write (docs/dataset.md).")
@click.option("--seed", type=click.IntRange(min=0), default=None, help="Default: configs/detector.yaml data.seed.")
@click.option(
    "--n-objects",
    "n_objects",
    type=click.IntRange(min=2),
    nargs=2,
    default=None,
    help="Objects per scene, an inclusive range LO HI (default: configs/detector.yaml data.n_objects).",
)
@force_option
@config_option
@reports_errors
def generate(frames, out, seed, n_objects, force, config_path) -> None:
    """Randomized scenes rendered from both tripods (jittered), with instance maps and labels."""
    from tqdm import tqdm

    from shelfpick.datasets.detector_data import generate_dataset
    from shelfpick.errors import InputError
    from shelfpick.outputs import check_output, staged_folder

    check_output(out, inputs=[config_path], force=force, kinds="folder")
    config = get_config(config_path)
    d = config.detector
    if n_objects is not None:
        lo, hi = n_objects
        if lo > hi:
            raise InputError(f"--n-objects {lo} {hi}: LO must not exceed HI")
        data = d.data.model_copy(update={"n_objects": (lo, hi)})
        config = config.model_copy(update={"detector": d.model_copy(update={"data": data})})
    seed = config.detector.data.seed if seed is None else seed
    with staged_folder(out) as new, tqdm(total=frames, desc="dataset", unit="frame") as bar:
        info = generate_dataset(frames, new, seed, config, progress=bar.update)
    click.echo(f"wrote {frames} frames of {info['scenes']} scenes to {out} (seed {seed})")


@dataset.command("photos")
@click.option("--out", type=click.Path(file_okay=False), required=True, help="Folder to write the images to.")
@force_option
@reports_errors
def photos(out, force) -> None:
    """Gather the photographs and printed artwork that installed packages ship (matplotlib's
    sample data, pybullet's model textures) into one folder, for `--textures`."""
    from pathlib import Path

    from shelfpick.datasets.package_photos import gather_photos
    from shelfpick.outputs import check_output, staged_folder

    check_output(out, inputs=[], force=force, kinds="folder")
    with staged_folder(out) as new:
        written = gather_photos(Path(new))
    click.echo(f"wrote {len(written)} images to {out}")
