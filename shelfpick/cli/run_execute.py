"""`run BAG --execute`: the perceived scene acted out in its digital twin, and the report of it."""

from __future__ import annotations

import shutil
from contextlib import ExitStack
from pathlib import Path

import click

from shelfpick.bench.stats import fmt, markdown_table
from shelfpick.cli.episode_output import describe_step, write_episode_bag


def execute_in_twin(
    folder: Path, seen, views, algo: str, plan, config, seed: int, record_path, fmt: str, as_json: bool
):
    """Build the twin, compare it with the recording, act the plan out there (when there is one);
    write twin.png and retrieval.gif into `folder` and the episode bag at `record_path`."""
    from shelfpick.execution.twin_episode import run_twin
    from shelfpick.viz.twin_plot import draw_twin

    tc = config.sim.twin
    gif = folder / "retrieval.gif" if tc.gif and plan.valid else None
    progress = None if as_json else (lambda step: click.echo(describe_step(step)))
    twin, camera = run_twin(
        seen.scene,
        views,
        algo,
        config,
        seed=seed,
        gif=str(gif) if gif else None,
        progress=progress,
        record=record_path is not None,
        act=plan.valid,
    )
    check = twin.checks[0]
    draw_twin(views[0], twin.twin_frames[0], check.diff_mm, check.median_mm, tc.heat_max_mm, folder / "twin.png")
    if camera is not None:
        with ExitStack() as outputs:
            write_episode_bag(outputs, record_path, camera.frames, seen.scene, fmt, config)
    return twin


def copy_gif(folder: Path, gif_path: str) -> None:
    """The report's animation, also where --gif asked for it."""
    from shelfpick.outputs import staged

    with staged(gif_path) as dest:
        shutil.copyfile(folder / "retrieval.gif", dest)


def write_report(folder: Path, bag_path: str, algo: str, seen, plan, twin, fused: bool, off_mm: float) -> None:
    r = twin.episode
    plan_line = " → ".join(plan.sequence) if plan.valid else f"no plan: {plan.reason}"
    median = "–" if twin.median_mm is None else f"{twin.median_mm:.1f} mm"
    objects = "–" if twin.objects_median_mm is None else f"{twin.objects_median_mm:.1f} mm"
    off = "–" if twin.off_share is None else f"{twin.off_share * 100:.1f} %"
    views = "\n".join(
        f"| {i} | {fmt(c.median_mm, 1)} | {fmt(c.off_share, 1, 100, ' %')} | {c.pixels} | "
        f"{fmt(c.objects_median_mm, 1)} | {c.object_pixels} |"
        for i, c in enumerate(twin.checks)
    )
    if r is None:
        execution = "Not executed: no plan on the perceived scene."
    else:
        steps = markdown_table(
            ["object", "outcome", "deciding", "motion planning", "simulated", "wall"],
            [
                [
                    s.object,
                    s.outcome,
                    f"{s.planning_time_s * 1e3:.1f} ms",
                    f"{s.motion_time_s:.2f} s",
                    f"{s.sim_time_s:.1f} s",
                    f"{s.wall_time_s:.1f} s",
                ]
                for s in r.steps
            ],
        )
        head = "**success**" if r.success else f"**failed**: {r.cause}"
        execution = (
            f"{head}; K = {r.k}; re-perception {r.perception_time_s:.2f} s, motion planning "
            f"{r.motion_time_s:.2f} s, simulated {r.sim_time_s:.1f} s, wall {r.wall_time_s:.1f} s.\n\n{steps}"
        )
        if (folder / "retrieval.gif").exists():
            execution += "\n\n![the episode in the twin](retrieval.gif)"
    text = f"""# shelfpick run --execute: {bag_path}

## What perception saw

{len(seen.scene)} objects{" (every view fused)" if fused else ""}, target {seen.scene.target!r};
perception {seen.time_s * 1e3:.0f} ms.

![the recorded frame with the fitted shapes](detections.png)

## The plan ({algo})

{plan_line}

![top view with the removal order](plan.png)

## The twin against the recording

Median absolute depth difference over the shelf: **{median}** (over the objects alone: {objects});
pixels off by more than {off_mm:g} mm: {off}. The twin's camera renders each recorded view from
its recorded pose through its recorded intrinsics; a pixel is compared where either image shows
the shelf and both have a reading.

| view | median abs diff [mm] | off by > {off_mm:g} mm | pixels | objects only [mm] | pixels |
|---|---|---|---|---|---|
{views}

![recorded colour, the twin's colour, and the depth difference](twin.png)

## Execution in the twin

{execution}
"""
    (folder / "report.md").write_text(text)
