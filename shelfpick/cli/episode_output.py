"""How the episode commands (`sim`, `retrieve`, `demo`) report an episode and what they exit with."""

from __future__ import annotations

from contextlib import ExitStack

from shelfpick.datasets.bag_formats import DEFAULT_ROS_DISTRO
from shelfpick.errors import EXIT_FAILED, EXIT_NO_PLAN, EXIT_OK


def describe_step(step) -> str:
    """One line per removal, printed as the episode goes."""
    return (
        f"  {step.object}: {step.outcome} (plan {step.planning_time_s * 1e3:.1f} ms, motion "
        f"{step.motion_time_s:.2f} s, sim {step.sim_time_s:.1f} s, wall {step.wall_time_s:.1f} s)"
    )


def verdict(result) -> str:
    return "success" if result.success else f"failed: {result.cause}"


def exit_code(result) -> int:
    """0 retrieved; 3 when the episode ended for want of a plan; 4 when an action failed."""
    if result.success:
        return EXIT_OK
    return EXIT_NO_PLAN if result.no_plan else EXIT_FAILED


def write_episode_bag(
    outputs: ExitStack, record_path, frames, scene, fmt: str, config, ros_distro: str = DEFAULT_ROS_DISTRO
) -> None:
    """`--record`: an episode's frames as a bag carrying the scene it was acted on, staged in
    `outputs` so that it is renamed into place with the command's other outputs; a bag the
    writer refuses is bad input naming the path."""
    import json

    from shelfpick.cli.perceive_cmd import bag_input_error
    from shelfpick.datasets.bag_common import BagError
    from shelfpick.datasets.bag_writer import write_bag
    from shelfpick.frame import Recording
    from shelfpick.outputs import staged
    from shelfpick.scene_io import scene_to_dict

    bag = outputs.enter_context(staged(record_path))
    try:
        write_bag(
            bag,
            Recording(frames, json.dumps(scene_to_dict(scene))),
            fmt,
            config.perception.topics,
            config.camera.frame_ids,
            ros_distro=ros_distro,
        )
    except BagError as exc:
        raise bag_input_error(exc, record_path, bag) from None
