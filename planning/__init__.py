"""Planning stage: the graspability model, every removal planner, and the policies the closed
loop runs them as.

The public names are listed in `__all__` and loaded on first use, so that importing one of
them (a config validating an algorithm name, say) does not import every planner.
"""

from shelfpick.exports import lazy_exports

_EXPORTS = {
    "GraspModel": "model",
    "INF": "model",
    "free_bins": "model",
    "Feasibility": "feasibility",
    "ModelFeasibility": "feasibility",
    "Refusal": "feasibility",
    "RefusalMemo": "feasibility",
    "ReachCheck": "feasibility",
    "PlanResult": "plan",
    "SearchOutcome": "plan",
    "plan_scene": "runner",
    "reference_optimum": "runner",
    "plan_with_margin": "margin_plan",
    "doubt_model": "margin_plan",
    "inflated_scene": "inflate",
    "ALGORITHM_NAMES": "policies",
    "POLICIES": "policies",
    "Decision": "policies",
    "Hooks": "policies",
    "Policy": "policies",
    "Replanned": "policies",
    "check_algorithm": "policies",
    "make_policy": "policies",
    "plan_with": "policies",
}

__all__, __getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
