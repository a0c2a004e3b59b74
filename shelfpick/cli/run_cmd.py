"""`shelfpick run BAG`: the offline pipeline on a recorded RGB-D bag: perceive, plan, picture."""

from __future__ import annotations

import json
from pathlib import Path

import click

from shelfpick.cli.common import (
    algorithm_choice,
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
from shelfpick.cli.perceive_cmd import perceive_bag, read_recording


def _replay(recording, config, algo: str, target_image=None) -> list[dict]:
    """What the online planner would decide at each recorded step, from that frame alone."""
    from shelfpick.errors import PerceptionError
    from shelfpick.perception.perceive import perceive
    from shelfpick.planning.policies import plan_with

    steps = []
    for i, frame in enumerate(recording.frames):
        try:
            seen = perceive(frame, config, target_image)
        except PerceptionError as exc:
            steps.append({"frame": i, "stamp_ns": frame.stamp_ns, "error": str(exc)})
            continue
        plan = plan_with(algo, seen.scene, config, reference=False)
        steps.append(
            {
                "frame": i,
                "stamp_ns": frame.stamp_ns,
                "objects": len(seen.scene),
                "next": plan.sequence[0] if plan.valid else None,
                "plan": plan.sequence,
                "valid": plan.valid,
                "reason": plan.reason,
                "perception_s": seen.time_s,
            }
        )
    return steps


@click.command("run")
@click.argument("bag_path", type=click.Path())
@click.option("--algo", type=algorithm_choice(), default="optimal", show_default=True)
@click.option("--frame", "index", type=int, default=None, help="Frame to plan on (default 0).")
@click.option("--out", type=click.Path(file_okay=False), default="out/run", show_default=True)
@click.option("--fuse", is_flag=True, help="Perceive every frame together (a look-around from several views).")
@click.option("--replay", is_flag=True, help="Re-perceive every recorded step and report the online decision there.")
@click.option("--json", "as_json", is_flag=True)
@extrinsics_option
@target_options
@detector_option
@cell_option
@force_option
@config_option
@reports_errors
def run(
    bag_path,
    algo,
    index,
    fuse,
    out,
    replay,
    as_json,
    extrinsics_path,
    target_rule,
    target_image,
    detector,
    cell_path,
    force,
    config_path,
) -> None:
    """Perceive a frame of BAG, plan the removals, and write scene.json, plan.json and pictures to --out.

    Exit status 0 with a plan, 3 without one, 2 on bad input.
    """
    import sys

    from shelfpick.errors import EXIT_NO_PLAN, EXIT_OK
    from shelfpick.outputs import check_output, staged_folder
    from shelfpick.planning.model import GraspModel
    from shelfpick.planning.policies import plan_with
    from shelfpick.scene_io import save_scene
    from shelfpick.viz.perception_plot import draw_perception
    from shelfpick.viz.scene_plot import draw_scene

    inputs = [bag_path, config_path, cell_path, target_image, extrinsics_path]
    check_output(out, inputs=inputs, force=force, kinds="folder")
    config, photo = with_target(with_detector(get_config(config_path, cell_path), detector), target_rule, target_image)
    recording = read_recording(bag_path, config, extrinsics_path)
    frame, seen = perceive_bag(recording, index, None, fuse, config, photo)
    plan = plan_with(algo, seen.scene, config)
    folder = Path(out)
    report = {
        "bag": bag_path,
        "frame_stamp_ns": frame.stamp_ns,
        "objects": len(seen.scene),
        "perception_s": seen.time_s,
        "plan": plan.to_json(),
    }
    if replay:
        report["replay"] = _replay(recording, config, "local", photo)
    with staged_folder(folder) as new:  # the four files written in a fresh folder, moved into place whole
        save_scene(seen.scene, new / "scene.json")
        (new / "plan.json").write_text(json.dumps(report, indent=1))
        draw_perception(frame, seen.scene, new / "detections.png", title=f"{bag_path}: what perception saw")
        draw_scene(
            GraspModel(seen.scene, config),
            new / "plan.png",
            plan if plan.valid else None,
            title=f"{algo}: " + (" → ".join(plan.sequence) if plan.valid else f"no plan ({plan.reason})"),
        )
    if as_json:
        click.echo(json.dumps(report))
    else:
        verdict = " → ".join(plan.sequence) if plan.valid else f"no plan: {plan.reason}"
        click.echo(f"{bag_path}: {len(seen.scene)} objects; {algo}: {verdict}")
        for s in report.get("replay", []):
            click.echo(
                f"  frame {s['frame']}: " + (s.get("error") or f"{s['objects']} objects, local would take {s['next']}")
            )
        click.echo(f"wrote {folder}/scene.json, plan.json, detections.png, plan.png", err=True)
    sys.exit(EXIT_OK if plan.valid else EXIT_NO_PLAN)
