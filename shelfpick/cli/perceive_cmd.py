"""`shelfpick perceive BAG --out SCENE.json`: one recorded frame to a scene file."""

from __future__ import annotations

import json
from contextlib import ExitStack
from pathlib import Path

import click

from shelfpick.cli.common import (
    FiniteFloat,
    cell_option,
    config_option,
    detector_option,
    extrinsics_option,
    force_option,
    get_config,
    reports_errors,
    target_options,
    with_detector,
    with_target,
)
from shelfpick.errors import InputError


def pick_frame(frames, index: int | None, time_s: float | None):
    """By index (negative counts from the end) or nearest to T seconds after the first frame."""
    if index is not None and time_s is not None:
        raise InputError("give --frame or --time, not both")
    if time_s is not None:
        t0 = frames[0].stamp_ns
        span = (frames[-1].stamp_ns - t0) / 1e9
        if not 0 <= time_s <= span:
            raise InputError(f"--time {time_s:g}: the bag spans 0..{span:g} s after its first frame")
        return min(frames, key=lambda f: abs((f.stamp_ns - t0) / 1e9 - time_s))
    index = 0 if index is None else index
    if not -len(frames) <= index < len(frames):
        raise InputError(f"--frame {index}: the bag has {len(frames)} frame(s) (0..{len(frames) - 1})")
    return frames[index]


def perceive_bag(recording, index: int | None, time_s: float | None, fuse: bool, config, target_image=None):
    """(frame shown in pictures, perception) of one frame, or of every frame fused; the target
    named by `target_image` (a photo, `with_target`) when given."""
    from shelfpick.perception.perceive import perceive, perceive_views

    if fuse:
        if index is not None or time_s is not None:
            raise InputError("--fuse perceives every frame together: give it without --frame or --time")
        return recording.frames[0], perceive_views(recording.frames, config, target_image)
    frame = pick_frame(recording.frames, index, time_s)
    return frame, perceive(frame, config, target_image)


def read_recording(bag_path: str, config, extrinsics_path: str | None = None):
    """A bag's frames, or exit status 2 with the bag reader's one-line reason; posed through
    the hand-eye calibration in `extrinsics_path` when given."""
    from shelfpick.datasets.bag_common import BagError
    from shelfpick.datasets.bag_reader import read_bag
    from shelfpick.datasets.extrinsics import load_extrinsics

    extrinsics = load_extrinsics(extrinsics_path) if extrinsics_path is not None else None
    try:
        return read_bag(
            bag_path,
            config.perception.topics,
            config.camera.frame_ids,
            extrinsics=extrinsics,
            robot=config.cell.robot,
        )
    except BagError as exc:
        raise bag_input_error(exc, bag_path) from None


def bag_input_error(exc: Exception, bag_path, staged_path=None) -> InputError:
    """The bag reader's or writer's message, naming the bag once: most of its messages already
    start with the path (as the reader spells it, which may differ from how the user did: a
    trailing slash, ./), and the source prefix would repeat it. A writer's message about the
    staging path it was given (`shelfpick.outputs.staged`) names the real one instead."""
    message = str(exc)
    if staged_path is not None:
        message = message.replace(str(staged_path), str(bag_path))
    prefixes = {f"{bag_path}: ", f"{Path(bag_path)}: "}
    while any(message.startswith(p) for p in prefixes):
        message = message[len(next(p for p in prefixes if message.startswith(p))) :]
    return InputError(message, str(bag_path))


@click.command("perceive")
@click.argument("bag_path", type=click.Path())
@click.option("--frame", "index", type=int, default=None, help="Frame index (default 0; -1 is the last).")
@click.option(
    "--time", "time_s", type=FiniteFloat(), default=None, help="Seconds after the first frame (nearest frame)."
)
@click.option("--fuse", is_flag=True, help="Perceive every frame together (a look-around recorded from several views).")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="Scene file to write.")
@click.option(
    "--viz", type=click.Path(dir_okay=False), default=None, help="PNG: detections on the image and a top view."
)
@click.option("--json", "as_json", is_flag=True, help="Print a summary as JSON.")
@extrinsics_option
@target_options
@detector_option
@cell_option
@force_option
@config_option
@reports_errors
def perceive(
    bag_path,
    index,
    time_s,
    fuse,
    out,
    viz,
    as_json,
    extrinsics_path,
    target_rule,
    target_image,
    detector,
    cell_path,
    force,
    config_path,
) -> None:
    """Detect and fit the objects in one frame of BAG (or all of them, --fuse) and write a valid
    shelfpick.scene/1 file."""
    from shelfpick.outputs import check_distinct, check_output, staged
    from shelfpick.scene_io import save_scene

    inputs = [bag_path, config_path, cell_path, target_image, extrinsics_path]
    check_output(out, inputs=inputs, force=force, kinds="scene")
    if viz:
        check_output(viz, inputs=inputs, force=force, kinds="figure")
    check_distinct(out, viz)
    config, photo = with_target(with_detector(get_config(config_path, cell_path), detector), target_rule, target_image)
    recording = read_recording(bag_path, config, extrinsics_path)
    frame, result = perceive_bag(recording, index, time_s, fuse, config, photo)
    with ExitStack() as outputs:  # both written in full, then both renamed into place
        save_scene(result.scene, outputs.enter_context(staged(out)))
        if viz:
            from shelfpick.viz.perception_plot import draw_perception

            draw_perception(
                frame,
                result.scene,
                outputs.enter_context(staged(viz)),
                title=f"{bag_path}: {len(result.scene)} objects",
            )
    summary = {
        "bag": bag_path,
        "stamp_ns": frame.stamp_ns,
        "frames": len(recording.frames) if fuse else 1,
        "objects": len(result.scene),
        "target": result.scene.target,
        "time_s": result.time_s,
        "out": out,
        "rejected": result.rejected,
    }
    if as_json:
        click.echo(json.dumps(summary))
    else:
        click.echo(f"{bag_path}: {len(result.scene)} objects ({result.time_s * 1e3:.0f} ms) -> {out}")
