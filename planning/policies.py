"""Policies: what each algorithm does inside the closed loop, behind one registry.

A planner answers "which removals, in which order" for one scene; a policy answers "what to
take out next" every time the robot has looked at the shelf. The episode loop (sense, decide,
act, judge) is written once in `execution`; it asks a policy for the next decision and never
looks at an algorithm's name. Three kinds cover every algorithm:

- `PlanOnce` (global, global-heuristic, optimal, vfh2019, graph2021): plan on the first
  perception, as in the paper's GlobalSearch, and act on that plan's poses throughout; where
  the loop sees the world as it is (`sim`) and a removal moved objects, the same algorithm
  plans again from there (`replan`).
- `Online` (local): LocalSearch's chain decides each removal on the latest look, with the
  focus radius d_max shrinking to the last removal's distance from the target.
- `Robust`: the exact optimum with the widest σ margin it affords (`margin_plan`), first step
  only, decided again on every look; its looks are fused, it may look again from more views
  when a look shows no way, and the arm's σ margin in the motion checks is kept only where it
  costs no removal.

`POLICIES` is the one list of algorithm names: CLI choices and config literals are derived
from it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from shelfpick.config import Config
from shelfpick.errors import InputError
from shelfpick.planning.algorithms.local import next_removal
from shelfpick.planning.algorithms.registry import ALGORITHMS
from shelfpick.planning.feasibility import Feasibility, target_unreachable
from shelfpick.planning.margin_plan import doubt_model, plan_with_margin
from shelfpick.planning.model import GraspModel, free_bins
from shelfpick.planning.plan import PlanResult, SearchOutcome
from shelfpick.planning.runner import plan_scene
from shelfpick.scene import Scene


class Hooks(Protocol):
    """Where a policy gets its motion checks: the feasibility hook of the world the robot plans
    in. `arm_margin_k` is the σ multiple the arm keeps from uncertain objects there."""

    @property
    def arm_margin_k(self) -> float: ...

    def hook(self) -> Feasibility:
        """The hook checking motions in that world as it now is."""
        ...

    def arm_margin(self, on: bool) -> None:
        """Keep (or drop) the arm's σ margin in that world's motion checks, the grasp's included."""
        ...


@dataclass
class Decision:
    """The next removal (`object`, an id of the belief), or None and `reason` why there is none."""

    object: str | None
    reason: str = ""
    feasibility: Feasibility | None = None  # the hook the removal was checked with
    removed: int | None = None  # K of the plan behind it, where there is one
    decide_s: float = 0.0  # time spent deciding, outside motion checks
    motion_s: float = 0.0  # time spent in the hook's motion checks for it
    discarded_motion_s: float = 0.0  # motion time of checks whose answers were not taken
    # the objects the decision's model counts as gone (the state its hook answered for), where
    # that is not simply what has been removed so far: a plan made again after removals
    gone: tuple[str, ...] | None = None


@dataclass
class Replanned:
    """A plan-once policy's plan made again after removals, and whether it replaced the rest
    of the plan it was following."""

    plan: PlanResult
    adopted: bool
    left: int  # removals left of the plan followed when this one was made, the target included


class Policy(Protocol):
    """One algorithm's behaviour in the loop; a fresh policy per episode (it may hold state)."""

    name: str
    online: bool  # decides again on a fresh look after every removal
    fuses_looks: bool  # its looks are fused into one belief (perception.track)
    max_looks: int  # looks per decision before it gives up

    def plan(
        self, scene: Scene, feasible: Feasibility | None = None, reference: SearchOutcome | None | bool = True
    ) -> PlanResult:
        """The whole plan on one scene, as `shelfpick plan` reports it."""
        ...

    def begin(self, belief: Scene, hooks: Hooks) -> PlanResult | None:
        """Before the first removal: the up-front plan (plan-once policies), else None."""
        ...

    def decide(self, belief: Scene, hooks: Hooks) -> Decision:
        """The next removal on the current belief."""
        ...

    def replan(self, belief: Scene, hooks: Hooks, shorter: bool = False) -> Replanned | None:
        """A plan-once policy's plan made again on `belief` (the shelf after some removals),
        taken in place of the rest of its plan when it is valid and, with `shorter`, removes
        fewer than that rest; None where no plan was made (the online ones)."""
        ...

    def grasp_model(self, belief: Scene, oid: str) -> GraspModel:
        """The model whose directions the grasp of `oid` is planned along."""
        ...

    def removed(self, distance_to_target: float) -> None:
        """An object `distance_to_target` from the target's start came out."""
        ...


class _Base:
    """What most policies share: the plain model for grasping, no state to keep."""

    online = False
    fuses_looks = False
    max_looks = 1

    def __init__(self, name: str, config: Config):
        self.name, self.config = name, config

    def plan(
        self, scene: Scene, feasible: Feasibility | None = None, reference: SearchOutcome | None | bool = True
    ) -> PlanResult:
        return plan_scene(scene, self.name, self.config, feasible=feasible, reference=reference)

    def begin(self, belief: Scene, hooks: Hooks) -> PlanResult | None:
        return None

    def replan(self, belief: Scene, hooks: Hooks, shorter: bool = False) -> Replanned | None:
        return None

    def grasp_model(self, belief: Scene, oid: str) -> GraspModel:
        return GraspModel(belief, self.config)

    def removed(self, distance_to_target: float) -> None:
        return None


class PlanOnce(_Base):
    """Plan on the first perception, then take the plan's objects out in order."""

    def __init__(self, name: str, config: Config):
        super().__init__(name, config)
        self.queue: list[str] = []
        # the objects of the scene a plan made again was made on (None: the plan from `begin`,
        # whose model's gone objects are the ones removed so far)
        self.planned_on: list[str] | None = None

    def begin(self, belief: Scene, hooks: Hooks) -> PlanResult:
        plan = plan_scene(belief, self.name, self.config, feasible=hooks.hook(), reference=False)
        self.queue = list(plan.sequence) if plan.valid else []
        self.planned_on = None
        return plan

    def replan(self, belief: Scene, hooks: Hooks, shorter: bool = False) -> Replanned | None:
        """Without a valid plan from here, the rest of the old plan stands: it was valid on
        the scene it was made on, and the arm may still carry it out. With `shorter` it
        stands too unless the new plan removes strictly fewer: the hook's answers in
        borderline states differ by fractions of a millimetre, and a plan made again on
        every small shift takes the worse ones as readily as the better (4200671578 at
        N = 13, docs/results.md); where only the target is left, nothing is shorter and no
        plan is made (None)."""
        left = len(self.queue)
        if shorter and left <= 1:
            return None
        plan = plan_scene(belief, self.name, self.config, feasible=hooks.hook(), reference=False)
        adopted = plan.valid and (not shorter or len(plan.sequence) < left)
        if adopted:
            self.queue = list(plan.sequence)
            self.planned_on = belief.ids
        return Replanned(plan, adopted, left)

    def decide(self, belief: Scene, hooks: Hooks) -> Decision:
        # none of the hook's checks run here: the plan was checked when it was made
        if not self.queue:
            return Decision(None, "the plan is exhausted")
        gone = None
        if self.planned_on is not None:
            now = set(belief.ids)
            gone = tuple(o for o in self.planned_on if o not in now)
        return Decision(self.queue.pop(0), feasibility=hooks.hook(), gone=gone)


class Online(_Base):
    """LocalSearch, one decision per look, with the focus radius d_max it keeps."""

    online = True

    def __init__(self, name: str, config: Config):
        super().__init__(name, config)
        self.d_max: float | None = None

    def decide(self, belief: Scene, hooks: Hooks) -> Decision:
        hook = hooks.hook()
        before = hook.motion_time_s
        t0 = time.perf_counter()
        model = GraspModel(belief, self.config)
        if self.d_max is None:
            self.d_max = model.farthest(model.target)
            # before the first removal: a target the arm can never take ends the episode now
            beyond = target_unreachable(model, hook)
            if beyond is not None:
                motion = hook.motion_time_s - before
                spent = time.perf_counter() - t0 - motion
                return Decision(
                    None,
                    f"{self.name}: infeasible: the arm cannot reach the target: {beyond}",
                    hook,
                    decide_s=spent,
                    motion_s=motion,
                )
        idx, _, _ = next_removal(model, model.all, self.d_max, hook, self.config.planner)
        motion = hook.motion_time_s - before
        spent = time.perf_counter() - t0 - motion
        if idx is None:
            return Decision(
                None, f"{self.name}: the chain found no removable object", hook, decide_s=spent, motion_s=motion
            )
        return Decision(model.ids[idx], feasibility=hook, decide_s=spent, motion_s=motion)

    def removed(self, distance_to_target: float) -> None:
        self.d_max = distance_to_target


class Robust(_Base):
    """The σ-margin optimum, first step only, on fused looks."""

    online = True
    fuses_looks = True

    def __init__(self, name: str, config: Config):
        super().__init__(name, config)
        self.max_looks = config.pipeline.robust.max_looks

    def plan(
        self, scene: Scene, feasible: Feasibility | None = None, reference: SearchOutcome | None | bool = True
    ) -> PlanResult:
        plan, _ = plan_with_margin(scene, self.config, feasible)
        plan.algorithm = self.name
        return plan

    def _decide_with(self, belief: Scene, hook: Feasibility) -> Decision:
        before = hook.motion_time_s
        t0 = time.perf_counter()
        plan, _ = plan_with_margin(belief, self.config, hook)
        motion = hook.motion_time_s - before
        spent = time.perf_counter() - t0 - motion
        if not plan.valid:
            return Decision(None, f"{self.name}: no plan ({plan.reason})", hook, decide_s=spent, motion_s=motion)
        return Decision(plan.sequence[0], feasibility=hook, removed=plan.removed, decide_s=spent, motion_s=motion)

    def _costs_removals(self, removed: int | None, belief: Scene) -> bool:
        """Whether a plan (None: no plan) removes more than the model's optimum on what was
        seen, i.e. whether the arm's σ margin in the motion checks cost removals."""
        if removed is None:
            return True
        free = plan_scene(belief, "optimal", self.config, reference=False)
        return free.valid and removed is not None and free.removed is not None and removed > free.removed

    def decide(self, belief: Scene, hooks: Hooks) -> Decision:
        """The arm's σ margin is kept only where it is free, as the footprint margin is: when
        it leaves no plan, or only one removing more than the model's optimum, the same look
        is planned without it, and that plan is taken if it removes fewer."""
        first = self._decide_with(belief, hooks.hook())
        if not (
            self.config.pipeline.robust.drop_arm_margin
            and hooks.arm_margin_k > 0
            and self._costs_removals(first.removed, belief)
        ):
            return first
        hooks.arm_margin(False)
        bare = self._decide_with(belief, hooks.hook())
        spent = first.decide_s + bare.decide_s
        if bare.object is not None and (first.object is None or _fewer(bare.removed, first.removed)):
            bare.decide_s, bare.discarded_motion_s = spent, first.motion_s
            return bare
        hooks.arm_margin(True)  # back on, for planning the grasp too
        first.decide_s, first.discarded_motion_s = spent, bare.motion_s
        return first

    def grasp_model(self, belief: Scene, oid: str) -> GraspModel:
        """Where only the benefit of the doubt saw a way to take the object, the grasp goes the
        way it saw."""
        model = GraspModel(belief, self.config)
        q = belief.index(oid)
        return model if free_bins(model, q, model.all) else doubt_model(belief, self.config)


def _fewer(a: int | None, b: int | None) -> bool:
    return a is not None and b is not None and a < b


@dataclass(frozen=True)
class PolicySpec:
    """A registry entry: what the algorithm is, and how to make its policy for one episode."""

    summary: str
    make: Callable[[str, Config], Policy]


POLICIES: dict[str, PolicySpec] = {
    "local": PolicySpec("LocalSearch (Alg. 1): online chain from the target, re-planned after every removal", Online),
    "global": PolicySpec("GlobalSearch (Alg. 2): BFS over removal sets, planned once", PlanOnce),
    "global-heuristic": PolicySpec("GlobalSearch with the Sec. III-D cost, planned once", PlanOnce),
    "optimal": PolicySpec("the exact fewest-removals solver, planned once", PlanOnce),
    "vfh2019": PolicySpec("the chain of [20] without feasibility checks, planned once", PlanOnce),
    "graph2021": PolicySpec("the graph search of [29], planned once", PlanOnce),
    "robust": PolicySpec(
        "the exact optimum with the widest σ margin it affords, re-planned on every fused look", Robust
    ),
}
assert set(ALGORITHMS) <= set(POLICIES), "every planner is a policy"

ALGORITHM_NAMES: tuple[str, ...] = tuple(POLICIES)


def check_algorithm(name: str) -> str:
    """`name`, or an `InputError` naming the known algorithms."""
    if name not in POLICIES:
        raise InputError(f"unknown algorithm {name!r} (known: {', '.join(POLICIES)})")
    return name


def make_policy(name: str, config: Config) -> Policy:
    """A fresh policy for one episode."""
    return POLICIES[check_algorithm(name)].make(name, config)


def plan_with(
    name: str,
    scene: Scene,
    config: Config,
    feasible: Feasibility | None = None,
    reference: SearchOutcome | None | bool = True,
) -> PlanResult:
    """The whole plan of algorithm `name` on one scene (what `shelfpick plan` reports)."""
    return make_policy(name, config).plan(scene, feasible, reference)
