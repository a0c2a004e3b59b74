"""Plan a scene with one algorithm and judge the answer: the one path the CLI and benchmarks take.

The runner, not the algorithm, decides what is reported: it re-checks every plan against the
full model (no planner can report an invalid plan as a success), adds the start state's
lower bound, and compares K with K* from the exact solver when that is known.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

from shelfpick.config import Config
from shelfpick.errors import InputError
from shelfpick.planning.algorithms.optimal import plan_optimal
from shelfpick.planning.algorithms.registry import ALGORITHMS
from shelfpick.planning.feasibility import (
    Feasibility,
    ModelFeasibility,
    ReachCheck,
    TargetUnreachable,
    WatchedTarget,
)
from shelfpick.planning.model import GraspModel
from shelfpick.planning.plan import PlanResult, SearchOutcome
from shelfpick.scene import Scene


def check_algorithm(name: str) -> str:
    if name not in ALGORITHMS:
        raise InputError(f"unknown algorithm {name!r} (known: {', '.join(ALGORITHMS)})")
    return name


def reference_optimum(model: GraspModel, config: Config) -> SearchOutcome:
    """K* under the model alone (no hook), for judging other planners' K."""
    return plan_optimal(model, ModelFeasibility(), config.planner)


def _search_reachable(model: GraspModel, algorithm: str, feasible: Feasibility, config: Config) -> SearchOutcome:
    """The algorithm's search, or, when the arm can never take the target whatever comes out
    first, an outcome proven infeasible that says why.

    That is known from the reach map before any search; else the search runs with the target
    watched (`WatchedTarget`), and a search that ends without a plan asks the hook once more
    (its answer kept from the search where the search met it). A plan found needs no such
    question: the target's motion in its last state is free with fewer objects too."""
    search = ALGORITHMS[algorithm]
    if not isinstance(feasible, ReachCheck):
        return search(model, feasible, config.planner)
    beyond = feasible.beyond_reach(model, model.target)
    if beyond is None:
        try:
            outcome = search(model, WatchedTarget(feasible), config.planner)
        except TargetUnreachable:
            outcome = None
        if outcome is not None and outcome.sequence is not None:
            return outcome
        beyond = feasible.unreachable(model, model.target)
        if beyond is None:
            assert outcome is not None  # the hook kept its answer: the target is not unreachable
            return outcome
    return SearchOutcome(None, 0, f"the arm cannot reach the target: {beyond}", proven_infeasible=True)


def plan_scene(
    scene: Scene,
    algorithm: str,
    config: Config,
    feasible: Feasibility | None = None,
    reference: SearchOutcome | None | bool = True,
    obstacles: Scene | None = None,
    also_reach: Sequence[Scene] = (),
) -> PlanResult:
    """Plan with `algorithm`; `reference` is a precomputed optimum, True to compute it, False to
    skip; `obstacles` grows the footprints that block corridors, `also_reach` widens the
    reachable directions (GraspModel)."""
    check_algorithm(algorithm)
    feasible = feasible or ModelFeasibility()
    motion_before = feasible.motion_time_s
    start = time.perf_counter()
    model = GraspModel(scene, config, obstacles, also_reach)
    outcome = _search_reachable(model, algorithm, feasible, config)
    elapsed = time.perf_counter() - start

    lb = model.lower_bound()
    result = PlanResult(
        algorithm=algorithm,
        target=scene.target,
        sequence=[],
        valid=False,
        status="failed",
        lower_bound=None if math.isinf(lb) else int(lb),
        planning_time_s=elapsed,
        nodes=outcome.nodes,
        decision_times_s=outcome.decision_times_s,
        motion_time_s=feasible.motion_time_s - motion_before,
    )
    if reference is True:
        reference = outcome if algorithm == "optimal" else reference_optimum(model, config)
    k_star = None
    proven_infeasible = outcome.proven_infeasible
    if isinstance(reference, SearchOutcome):
        proven_infeasible |= reference.proven_infeasible
        if reference.sequence is not None:
            k_star = len(reference.sequence) - 1

    if outcome.sequence is not None:
        why = model.check_plan(outcome.sequence)
        result.sequence = [model.ids[i] for i in outcome.sequence]
        result.for_arm = [model.ids[i] for i in outcome.sequence if i in set(outcome.for_arm)]
        if why is None:
            result.valid, result.status = True, "ok"
            result.optimal = None if k_star is None else result.removed == k_star
            return result
        result.reason = f"invalid plan: {why}"
        if proven_infeasible:
            result.status = "infeasible"
        return result
    if proven_infeasible:
        result.status = "infeasible"
        result.reason = (
            reference.reason if isinstance(reference, SearchOutcome) and reference.proven_infeasible else outcome.reason
        )
    else:
        result.reason = outcome.reason
    return result
