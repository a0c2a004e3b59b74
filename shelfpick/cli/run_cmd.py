"""`shelfpick run BAG`: the offline pipeline on a recorded RGB-D bag: perceive, plan, picture."""

from __future__ import annotations

import json
from pathlib import Path

import click

from shelfpick.cli.common import (
    algorithm_choice,
    bag_format_option,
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
from shelfpick.errors import InputError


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
@click.option(
    "--execute",
    is_flag=True,
    help="Act the plan out in the perceived scene's digital twin (simulated Panda and 2F-85) and write report.md.",
)
@click.option(
    "--gif", type=click.Path(dir_okay=False), default=None, help="With --execute: also write the animation here."
)
@click.option(
    "--record",
    "record_path",
    type=click.Path(),
    default=None,
    help="With --execute: write the twin's episode as a bag (the recorded views, before each removal and after the last).",
)
@bag_format_option("fmt", "Bag format for --record.")
@click.option(
    "--seed", type=click.IntRange(min=0), default=0, show_default=True, help="With --execute: the episode's seed."
)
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
    execute,
    gif,
    record_path,
    fmt,
    seed,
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

    With --execute, build the perceived scene's digital twin (the cell, the perceived shapes, the
    robot), compare its camera with the recording, and retrieve the target there: report.md has
    it all. Exit status 0 with a plan (with --execute: the target retrieved), 3 without one, 4
    when the execution failed, 2 on bad input.
    """
    import sys

    from shelfpick.errors import EXIT_NO_PLAN, EXIT_OK
    from shelfpick.outputs import bag_kind, check_distinct, check_output, staged_folder
    from shelfpick.planning.model import GraspModel
    from shelfpick.planning.policies import plan_with
    from shelfpick.scene_io import save_scene
    from shelfpick.viz.perception_plot import draw_perception
    from shelfpick.viz.scene_plot import draw_scene

    if execute and replay:
        raise InputError(
            "--execute acts the plan out in the twin of one perception; --replay re-perceives an episode bag: give one"
        )
    for given, name in ((gif, "--gif"), (record_path, "--record")):
        if given is not None and not execute:
            raise InputError(f"{name} writes the execution: it goes with --execute")
    inputs = [bag_path, config_path, cell_path, target_image, extrinsics_path]
    check_output(out, inputs=inputs, force=force, kinds="folder")
    if gif is not None:
        check_output(gif, inputs=inputs, force=force, kinds="animation")
    if record_path is not None:
        check_output(record_path, inputs=inputs, force=force, kinds=bag_kind(fmt))
    check_distinct(out, gif, record_path)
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
    verdict = " → ".join(plan.sequence) if plan.valid else f"no plan: {plan.reason}"
    if not as_json:
        click.echo(f"{bag_path}: {len(seen.scene)} objects; {algo}: {verdict}")
    twin = None
    with staged_folder(folder) as new:  # the files written in a fresh folder, moved into place whole
        save_scene(seen.scene, new / "scene.json")
        draw_perception(frame, seen.scene, new / "detections.png", title=f"{bag_path}: what perception saw")
        draw_scene(
            GraspModel(seen.scene, config),
            new / "plan.png",
            plan if plan.valid else None,
            title=f"{algo}: " + (" → ".join(plan.sequence) if plan.valid else f"no plan ({plan.reason})"),
        )
        if execute:
            from shelfpick.cli.run_execute import copy_gif, execute_in_twin, write_report

            views = recording.frames if fuse else [frame]
            twin = execute_in_twin(new, seen, views, algo, plan, config, seed, record_path, fmt, as_json)
            report["twin"] = twin.to_json()
            write_report(new, bag_path, algo, seen, plan, twin, fuse, config.sim.twin.off_mm)
            if gif is not None and (new / "retrieval.gif").exists():
                copy_gif(new, gif)
        (new / "plan.json").write_text(json.dumps(report, indent=1))
    if as_json:
        click.echo(json.dumps(report))
    else:
        for s in report.get("replay", []):
            click.echo(
                f"  frame {s['frame']}: " + (s.get("error") or f"{s['objects']} objects, local would take {s['next']}")
            )
        if twin is not None:
            _say_twin(twin)
        names = "scene.json, plan.json, detections.png, plan.png" + (", twin.png, report.md" if execute else "")
        click.echo(f"wrote {folder}/{{{names}}}", err=True)
    if twin is not None and twin.episode is not None:
        from shelfpick.cli.episode_output import exit_code

        sys.exit(exit_code(twin.episode))
    sys.exit(EXIT_OK if plan.valid else EXIT_NO_PLAN)


def _say_twin(twin) -> None:
    from shelfpick.cli.episode_output import verdict

    median = "–" if twin.median_mm is None else f"{twin.median_mm:.1f} mm"
    off = "–" if twin.off_share is None else f"{twin.off_share * 100:.1f} %"
    click.echo(f"twin: median |depth difference| over the shelf {median}, pixels off by more than the limit {off}")
    r = twin.episode
    if r is not None:
        click.echo(
            f"execution in the twin: {verdict(r)}; K={r.k}, re-perception {r.perception_time_s:.2f} s, "
            f"motion planning {r.motion_time_s:.2f} s, wall {r.wall_time_s:.1f} s"
        )
