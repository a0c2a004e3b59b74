"""The exact optimum that keeps the widest margins it can afford (the `robust` planner).

Growing every footprint by k·pose_sigma makes a plan's approach lines stay free for any pose
within k σ, but a grown scene may need more removals than the perceived one. The margin is
therefore bought only where it is free: the plain optimum fixes K*, and the first margin level
(widest first) whose optimum removes at most K* + `max_extra_removals` objects is the plan. So
`robust` removes no more than the optimum on what it sees unless configured to, and keeps as
much room as that allows.

The grip width gets a margin the same way. An object's extents are perceived with their own σ
(a box whose far side is hidden is known to ~2 cm), and a face seen 72 mm wide may be 76 mm,
past the stroke: a plan that grips across it is then no plan at all on the real shelf. So the
levels are first planned with every object's grip widths `grip_extent_k` extent σ wider, and
only when none of those fits within K* + `max_extra_removals` + `grip_extra_removals` are they
planned on the widths as seen. That never turns a plan into no plan, nor (by default) costs a
removal the plain optimum does not. Where the face past the stroke is the only way within K*,
only removals buy safety, which is what `grip_extra_removals` allows (docs/design.md, "robust",
has the measured trade).
"""

from __future__ import annotations

from shelfpick.config import Config
from shelfpick.planning.feasibility import Feasibility
from shelfpick.planning.inflate import inflated_scene, resized_scene, turned_scene
from shelfpick.planning.model import GraspModel
from shelfpick.planning.plan import PlanResult
from shelfpick.planning.runner import plan_scene
from shelfpick.scene import Scene


class _Levels:
    """The margin levels of one grip scene: each level's model optimum, and the hook's where
    that could fit (`feasible`), computed on first need."""

    def __init__(self, grip: Scene, grown: dict[float, Scene], config: Config, feasible: Feasibility | None):
        self.grip, self.grown, self.config, self.feasible = grip, grown, config, feasible
        self.bound = {k: plan_scene(grip, "optimal", config, reference=False, obstacles=o) for k, o in grown.items()}
        self.checked: dict[float, PlanResult] = dict(self.bound) if feasible is None else {}

    def fits(self, k: float, limit: int) -> bool:
        if not _within(self.bound[k], limit):
            return False
        if k not in self.checked:
            self.checked[k] = plan_scene(
                self.grip, "optimal", self.config, feasible=self.feasible, reference=False, obstacles=self.grown[k]
            )
        return _within(self.checked[k], limit)

    def first(self, limit: int) -> tuple[PlanResult, float] | None:
        """The widest level whose plan removes at most `limit` objects, with its σ multiple."""
        k = next((k for k in self.grown if self.fits(k, limit)), None)
        return None if k is None else (self.checked[k], k)


def _within(plan: PlanResult, limit: int) -> bool:
    return plan.valid and plan.removed is not None and plan.removed <= limit


def plan_with_margin(scene: Scene, config: Config, feasible: Feasibility | None = None) -> tuple[PlanResult, float]:
    """The plan, and the σ multiple its footprints were grown by (0 when no margin fitted in K*).

    With `feasible` (motion planning), every plan's removals are checked by it, which is what
    costs: the model's own optima are found first, and a margin level goes to the hook only
    while the model says it could fit. Why the order gives the same plans as checking the plain
    optimum first: the hook only refuses, so an optimum it checked removes at least as many
    objects as the model's (K_model ≤ K_hook). A margin plan within K_model* +
    `max_extra_removals` is therefore within K_hook* + that too and would have been chosen
    anyway, without the plain optimum's own checks; only when none is does the hook's K* have to
    be found, and a level whose model optimum already exceeds it is not checked at all. The
    hook's answers depend on the query alone (its cache and per-query seeds), not on the order
    of calls. One case differs: when the hook's refusal budget runs out on the plain scene (no
    checked plain optimum), a margin plan already checked within K_model* stands, where the
    first order fell back on the benefit of the doubt. Without `feasible` the model's optima
    are the plans.

    The wider grip widths (`grip_extent_k`) are tried first, at every level and then with no
    clearance margin, within the model's K* + `max_extra_removals` + `grip_extra_removals`
    (fewest removals first): the model's K* needs no motion checks, and a bound on it bounds
    the hook's K* too.
    """
    r = config.pipeline.robust
    free = plan_scene(scene, "optimal", config, reference=False)
    if not free.valid:
        # nothing the model allows, so nothing the hook would
        return _benefit_of_doubt(scene, free, config, feasible), 0.0
    assert free.removed is not None  # a valid plan has a K
    levels = sorted(r.sigma_levels, reverse=True)
    grown = {k: inflated_scene(scene, k, r.min_clearance) for k in levels}
    wide = resized_scene(scene, r.grip_extent_k) if r.grip_extent_k > 0 else scene
    if wide != scene:
        gripping = _Levels(wide, {**grown, 0.0: scene}, config, feasible)
        # fewest removals first: grip_extra_removals buys grip width, never a wider clearance
        for extra in range(r.grip_extra_removals + 1):
            gripped = gripping.first(free.removed + r.max_extra_removals + extra)
            if gripped is not None:
                return gripped
    seen = _Levels(scene, grown, config, feasible)
    found = seen.first(free.removed + r.max_extra_removals)
    if found is not None:
        return found
    plain = free if feasible is None else plan_scene(scene, "optimal", config, feasible=feasible, reference=False)
    if not plain.valid or plain.removed is None:
        return _benefit_of_doubt(scene, plain, config, feasible), 0.0
    return seen.first(plain.removed + r.max_extra_removals) or (plain, 0.0)


def doubt_scenes(scene: Scene, config: Config) -> tuple[Scene, list[Scene]]:
    """What the benefit of the doubt plans on: the scene with every footprint extent
    `extent_doubt_k` σ smaller, and that scene turned by ±1 and ±½ of `yaw_doubt_k` yaw σ."""
    r = config.pipeline.robust
    shrunk = resized_scene(scene, -r.extent_doubt_k) if r.extent_doubt_k > 0 else scene
    steps = (-1.0, -0.5, 0.5, 1.0)
    turns = (
        [t for t in (turned_scene(shrunk, f * r.yaw_doubt_k) for f in steps) if t != shrunk]
        if r.yaw_doubt_k > 0
        else []
    )
    return shrunk, turns


def doubt_model(scene: Scene, config: Config) -> GraspModel:
    """The model the benefit of the doubt planned on, for executing a removal it chose."""
    shrunk, turns = doubt_scenes(scene, config)
    return GraspModel(shrunk, config, scene, turns)


def _benefit_of_doubt(scene: Scene, plain: PlanResult, config: Config, feasible: Feasibility | None) -> PlanResult:
    """With no plan on what was seen, the plan on the same scene with every object's footprint
    extents `extent_doubt_k` σ smaller where the grip width is concerned, and a direction
    counted reachable when it is so with the object turned by up to `yaw_doubt_k` yaw σ either
    way (obstacles keep their size and pose); or `plain` when that has none either.

    Why: an object seen a few millimetres wider than the stroke allows is, within its extent
    σ, as likely one that fits; a cup with a few graspable directions beside its handle, seen
    2° turned, may have lost all of them. Refusing such an object outright ends the episode,
    while trying it costs at worst a refused grasp and a fresh look.
    """
    shrunk, turns = doubt_scenes(scene, config)
    if shrunk == scene and not turns:
        return plain
    plan = plan_scene(shrunk, "optimal", config, feasible=feasible, reference=False, obstacles=scene, also_reach=turns)
    return plan if plan.valid else plain
