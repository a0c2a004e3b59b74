"""Execution stage: the simulated Panda with a Robotiq 2F-85, motion planning, the camera, and
the closed-loop episode.

The public names are listed in `__all__` and loaded on first use: the physics engine is not
imported until something asks for it.
"""

from shelfpick.exports import lazy_exports

_EXPORTS = {
    "SimWorld": "world",
    "EpisodeResult": "episode",
    "StepReport": "episode",
    "EpisodeCamera": "episode",
    "run_episode": "episode",
    "judge": "episode",
    "look_filter": "episode",
    "EpisodeFailure": "removal",
    "execute_removal": "removal",
    "PERCEPTION_MODES": "perceivers",
    "Perceiver": "perceivers",
    "target_photo": "perceivers",
    "SharedWorld": "worlds",
    "TwinWorld": "worlds",
    "MotionFeasibility": "feasibility",
    "target_alone_refusal": "feasibility",
    "MotionError": "motion",
    "PlanStats": "motion",
    "record_scene": "recording",
    "look_around": "recording",
    "SceneShot": "recording",
    "APPEARANCE_MODES": "appearance",
    "ReachMap": "reach_map",
    "build_reach_map": "reach_map",
    "reach_map_for": "reach_map",
    "motion_hits": "arm_hits",
    "render_like": "twin",
    "views_like": "twin",
    "compare_depth": "twin",
    "DepthCheck": "twin",
    "run_twin": "twin_episode",
    "twin_of": "twin_episode",
    "TwinRun": "twin_episode",
    "TwinCamera": "twin_episode",
}

__all__, __getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
