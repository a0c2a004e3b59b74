"""The planners' feasibility hook with a robot attached: the paper's MotionPlanning(·).

Asked whether object q can come out of a hypothetical state, it first applies the full-model
check, then plans the real grasp motion in the simulated world with the objects of that
state: those already planned out are moved aside, the arm starts from home. Answers are
cached per (object, state), and the time spent is reported separately from tree search.
"""

from __future__ import annotations

import time

import numpy as np
import pybullet as pb

from shelfpick.config import Config
from shelfpick.execution.collision import preserved
from shelfpick.execution.grasping import GraspMotion, plan_grasp
from shelfpick.execution.motion import MotionError, PlanStats
from shelfpick.execution.world import SimWorld
from shelfpick.planning.model import GraspModel

AWAY = (0.0, 0.0, -5.0)   # where hypothetically removed objects are parked: below the floor


def free_directions(model: GraspModel, q: int, remaining: int) -> list[float]:
    """Approach angles of q's graspable bins that no remaining object blocks, most frontal first."""
    free = [k for k, m in zip(model.graspable_bins[q], model.grasp_masks[q]) if not m & remaining & ~(1 << q)]
    free.sort(key=lambda k: (abs(model.theta[k]), k))
    return [float(model.phi[q, k]) for k in free]


def query_rng(seed: int, oid: str, gone) -> np.random.Generator:
    """One generator per (episode seed, object, state): the hook and the execution that follows it
    then draw the same IK restarts and find the same grasp."""
    words = [seed, *(oid + "|" + ",".join(sorted(gone))).encode()]
    return np.random.default_rng(words)


def plan_any_direction(world: SimWorld, model: GraspModel, q: int, remaining: int, q_start, config: Config,
                       rng: np.random.Generator, stats: PlanStats, max_directions: int) -> GraspMotion:
    """The first free direction (most frontal first) whose grasp motion can be planned."""
    obj = world.scene.get(model.ids[q]) if model.ids[q] in world.bodies else None
    if obj is None:
        raise MotionError(f"{model.ids[q]!r} is not in the simulated world")
    obj = obj.moved(x=float(model.pos[q, 0]), y=float(model.pos[q, 1]), yaw=model.scene.objects[q].yaw)
    directions = free_directions(model, q, remaining)
    if not directions:
        raise MotionError(f"{obj.id!r} has no free graspable direction")
    # spread the tries over the free sector rather than taking neighbouring bins
    picks = directions[:: max(1, len(directions) // max_directions)][:max_directions]
    last: MotionError | None = None
    for phi in picks:
        try:
            return plan_grasp(world, obj, phi, q_start, config, rng, stats, must_exit=q == model.target)
        except MotionError as exc:
            last = exc
    raise last


class MotionFeasibility:
    """Feasibility = full-model graspable and a grasp motion exists (IK, approach, RRTConnect)."""

    def __init__(self, world: SimWorld, config: Config, seed: int):
        self.world = world
        self.config = config
        self.seed = seed
        self.stats = PlanStats()
        self.cache: dict[tuple[str, frozenset], str | None] = {}
        self.motion_time_s = 0.0
        self.calls = 0

    def __call__(self, model: GraspModel, remaining: int, q: int) -> str | None:
        if not model.graspable(q, remaining):
            return f"{model.ids[q]!r} is not graspable in this state"
        gone = frozenset(model.ids[i] for i in range(model.n) if not remaining >> i & 1)
        key = (model.ids[q], gone)
        if key in self.cache:
            return self.cache[key]
        self.calls += 1
        start = time.perf_counter()
        w = self.world
        with preserved(w):
            for oid in gone:
                if oid in w.bodies:
                    pb.resetBasePositionAndOrientation(w.bodies[oid], AWAY, (0, 0, 0, 1), physicsClientId=w.client)
            w.set_arm(self.config.sim.robot.home)
            try:
                plan_any_direction(w, model, q, remaining, np.array(self.config.sim.robot.home), self.config,
                                   query_rng(self.seed, model.ids[q], gone), self.stats,
                                   self.config.sim.motion.max_directions)
                answer = None
            except MotionError as exc:
                answer = f"no motion for {model.ids[q]!r}: {exc}"
        self.motion_time_s += time.perf_counter() - start
        self.cache[key] = answer
        return answer


def target_alone_refusal(scene, config: Config, seed: int) -> str | None:
    """Why the arm cannot take the target even from an otherwise empty shelf, or None.

    Benchmarks use it to tell a scene no planner could solve (the arm cannot reach its target
    at all) from a planning or execution failure."""
    model = GraspModel(scene, config)
    with SimWorld(scene, config) as world:
        return MotionFeasibility(world, config, seed)(model, 1 << model.target, model.target)
