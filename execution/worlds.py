"""Where the robot plans, beside the world it acts in.

The truth world is the physics the robot acts in. Two arrangements decide where its
decisions and grasps are planned:

- `SharedWorld` (`shelfpick sim`): the robot knows the world exactly and plans in it. One
  feasibility hook serves the whole episode, a removal's grasp is planned from wherever the arm
  is, with the objects already taken out parked away.
- `TwinWorld` (`shelfpick retrieve`): the robot acts on what it perceives. Each decision is
  planned in a world built from the belief, with the arm where the real one is; the grasp is
  planned there from home, the angles the hook found a motion for first, so a wrong pose shows
  up as it would on a robot: the fingers close on air, or the approach meets an object that is
  not where it was believed to be. The body the fingers meet is the truth object standing
  nearest the believed position.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from shelfpick.config import Config
from shelfpick.execution.appearance import plain
from shelfpick.execution.collision import planning
from shelfpick.execution.feasibility import MotionFeasibility, direction_tries, plan_any_direction, query_rng
from shelfpick.execution.grasping import GraspMotion
from shelfpick.execution.motion import PlanStats
from shelfpick.execution.perceivers import Perceiver
from shelfpick.execution.world import SimWorld
from shelfpick.planning.feasibility import Feasibility
from shelfpick.planning.policies import Decision, Policy
from shelfpick.scene import Scene


class WorldHooks:
    """The `Hooks` a policy checks its decisions with, in one planning world."""

    def __init__(self, world: SimWorld, config: Config, seed: int, persistent: MotionFeasibility | None = None):
        self.world, self.config, self.seed = world, config, seed
        self.arm_margin_k = world.sigma_margin_k
        self._persistent = persistent

    def hook(self) -> Feasibility:
        return self._persistent or MotionFeasibility(self.world, self.config, self.seed)

    def arm_margin(self, on: bool) -> None:
        self.world.sigma_margin_k = self.arm_margin_k if on else 0.0


class SharedWorld:
    """The robot plans in the world it acts in, with the truth as its belief."""

    blind_pullout = False

    def __init__(self, truth: SimWorld, config: Config, seed: int):
        self.truth, self.config, self.seed = truth, config, seed
        self.hook = MotionFeasibility(truth, config, seed)
        self.hooks = WorldHooks(truth, config, seed, self.hook)
        self.perception_time_s = 0.0
        self._poses: dict[str, tuple[float, float, float]] = {}

    def sense(self, present: list[str], wide: bool = False) -> Scene:
        return self.truth.current_scene(present)

    def watch(self, present: list[str]) -> Scene | None:
        """The shelf as it now is, for a plan-once policy to see what its removals moved."""
        return self.truth.current_scene(present)

    @contextmanager
    def planning(self, belief: Scene, follow_arm: bool = True) -> Iterator[WorldHooks]:
        # the hook keeps its answers per object and set of objects gone from its model, and an
        # online policy's model is the scene as it stands: between two decisions that set is
        # empty in both, while an object has gone and physics may have pushed a neighbour
        poses = {o.id: (o.x, o.y, o.yaw) for o in belief.objects}
        if poses != self._poses:
            self.hook.forget()
        self._poses = poses
        yield self.hooks

    def forget(self) -> None:
        """Drop the hook's answers, as the next planning would on any other poses: a plan made
        again and not adopted then leaves nothing behind for the plan followed."""
        self.hook.forget()
        self._poses = {}

    def plan_grasp(
        self, hooks: WorldHooks, decision: Decision, policy: Policy, belief: Scene, present: list[str], stats: PlanStats
    ) -> tuple[GraspMotion, np.random.Generator]:
        """From where the arm is, the hook's own direction order; the IK restarts drawn from the
        per-query generators the hook drew from, so the grasp found is the one the hook found.

        Those generators are keyed by the objects gone as the hook's model counted them: a
        plan-once policy's model is the first scene's (gone: what was removed), an online
        policy's the scene as it is now (nothing gone). The key the hook found a motion under
        is the one used (N = 16 scene 1266979667: `local`'s target, found under the second,
        drew no collision-free IK under the first)."""
        oid = decision.object
        assert oid is not None
        scene = self.truth.current_scene(present)
        model = policy.grasp_model(scene, oid)
        q = scene.index(oid)
        gone: list[str] = [o for o in self.truth.scene.ids if o not in present]
        if decision.gone is not None:  # a plan made again after removals: its model's own
            gone = list(decision.gone)
        hook = decision.feasibility
        if isinstance(hook, MotionFeasibility) and not hook.verified_angles(oid, gone) and hook.verified_angles(oid):
            gone = []
        with planning(self.truth):
            grasp = plan_any_direction(
                self.truth, model, q, model.all, self.truth.arm_q(), self.config, self.seed, gone, stats
            )
        return grasp, query_rng(self.seed, oid, gone)

    def body_for(self, belief: Scene, oid: str, present: list[str]) -> str:
        return oid


class TwinWorld:
    """The robot plans in a world built from what it perceived."""

    def __init__(self, truth: SimWorld, config: Config, seed: int, perceiver: Perceiver):
        self.truth, self.config, self.seed, self.perceiver = truth, config, seed, perceiver
        # a robot that believed the line free pulls straight out: what it brushes, physics judges
        self.blind_pullout = perceiver.mode != "truth"

    @property
    def perception_time_s(self) -> float:
        return self.perceiver.time_s

    def sense(self, present: list[str], wide: bool = False) -> Scene:
        return self.perceiver(self.truth, present, wide)

    def watch(self, present: list[str]) -> Scene | None:
        """None: a plan-once policy acting on perception keeps to its one look (another would
        cost a perception, and its noise alone would read as objects moved)."""
        return None

    def forget(self) -> None:
        """Nothing to drop: every planning builds its world and hook afresh."""
        return None

    @contextmanager
    def planning(self, belief: Scene, follow_arm: bool = True) -> Iterator[WorldHooks]:
        with SimWorld(belief, plain(self.config), seen=False) as bw:  # no camera looks at a belief
            if follow_arm:
                bw.set_arm(self.truth.arm_q())
            yield WorldHooks(bw, self.config, self.seed)

    def plan_grasp(
        self, hooks: WorldHooks, decision: Decision, policy: Policy, belief: Scene, present: list[str], stats: PlanStats
    ) -> tuple[GraspMotion, np.random.Generator]:
        """From home (where the arm rests between removals, as the hook assumed), the angles the
        hook found a motion for first; the belief holds only what is still there, so its state
        is "nothing gone"."""
        oid = decision.object
        assert oid is not None
        bw = hooks.world
        model = policy.grasp_model(belief, oid)
        q = belief.index(oid)
        hook = decision.feasibility
        verified = hook.verified_angles(oid) if isinstance(hook, MotionFeasibility) else []
        tries = verified + [phi for phi in direction_tries(model, q, model.all, self.config) if phi not in verified]
        with planning(bw):
            grasp = plan_any_direction(
                bw, model, q, model.all, np.array(self.config.sim.robot.home), self.config, self.seed, [], stats, tries
            )
        return grasp, query_rng(self.seed, oid, [])

    def body_for(self, belief: Scene, oid: str, present: list[str]) -> str:
        """The present truth object standing nearest the believed position: the one the fingers
        will meet if the belief is close enough (the simulator's bookkeeping, not the robot's)."""
        obj = belief.get(oid)
        return min(present, key=lambda o: float(np.hypot(*(self.truth.pose(o)[0][:2] - (obj.x, obj.y)))))
