"""One retrieval in physics: sense, decide, act, judge, written once for every algorithm and
perception mode.

The truth world is the physics the robot acts in. Each step senses the shelf (the world's
poses, or a perception mode's belief), asks the algorithm's policy for the next removal
(`shelfpick.planning.policies`), plans that grasp where the robot plans (`worlds`) and carries
it out (`removal`), until the target is out or the episode fails. Success: the target ends up
held outside the shelf, and no object that was not chosen for removal fell over or moved more
than the configured limits (`judge`). Reporting, the GIF and the recording camera observe the
loop; none of them draws from the episode's generators.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from shelfpick.config import Config
from shelfpick.errors import PerceptionError
from shelfpick.execution.drift import moved_objects
from shelfpick.execution.gif import GifRecorder
from shelfpick.execution.motion import MotionError, PlanStats, ompl_queries, rewind_ompl, seed_ompl
from shelfpick.execution.perceivers import Perceiver
from shelfpick.execution.removal import EpisodeFailure, execute_removal
from shelfpick.execution.world import SimWorld
from shelfpick.execution.worlds import SharedWorld, TwinWorld
from shelfpick.frame import Frame
from shelfpick.perception.scene_build import make_valid
from shelfpick.perception.track import LookTracker
from shelfpick.planning.plan import PlanResult
from shelfpick.planning.policies import Hooks, Policy, Replanned, make_policy
from shelfpick.scene import Scene


@dataclass
class StepReport:
    object: str
    outcome: str  # "removed", "retrieved" or the failure cause
    planning_time_s: float = 0.0  # deciding which object (tree search / chain)
    motion_time_s: float = 0.0  # every motion query of this removal: hook checks, grasp, carry, home
    grasp_planning_s: float = 0.0  # planning the grasp itself: IK, approach line, RRTConnect to pre-grasp
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0


@dataclass
class ReplanReport:
    """A plan-once policy's plan made again after a removal: one that moved objects, or any
    with `sim.replan.shorter`."""

    after: str  # the removal made before it
    moved: list[str]  # the objects beyond the tolerance (`sim.replan`); none: planned again for a shorter plan
    plan: list[str] | None  # the new plan's removals, the target last; None: no valid plan
    reason: str = ""  # why there was no valid plan
    adopted: bool = False  # it replaced the rest of the plan followed; else that rest was kept
    left: int = 0  # removals left of the plan followed, the target included


@dataclass
class EpisodeResult:
    scene: str | None
    algorithm: str
    seed: int
    success: bool
    cause: str | None
    removed: list[str] = field(default_factory=list)
    steps: list[StepReport] = field(default_factory=list)
    planning_time_s: float = 0.0
    motion_time_s: float = 0.0
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    final_positions: dict[str, list[float]] = field(default_factory=dict)
    tub_inner: list[float] = field(default_factory=list)  # x0, x1, y0, y1 of the drop-off tub
    perception_time_s: float = 0.0  # closed loop only: time spent perceiving
    no_plan: bool = False  # failed for want of a plan, not of an action
    replans: list[ReplanReport] = field(default_factory=list)  # plan-once only: plans made again after removals

    @property
    def k(self) -> int:
        return len([s for s in self.steps if s.outcome == "removed"])

    def to_json(self) -> dict:
        d = asdict(self)
        d["K"] = self.k
        return d


def close_step(
    result: EpisodeResult,
    report: StepReport,
    decide_s: float,
    hook_s: float,
    stats: PlanStats,
    sim_s: float,
    step_wall: float,
    progress,
) -> None:
    """Fill in a step's times, add it to the episode's totals and tell the caller's progress."""
    report.planning_time_s = decide_s
    report.motion_time_s = hook_s + stats.time_s
    report.grasp_planning_s = stats.grasp_s
    report.sim_time_s = sim_s
    report.wall_time_s = time.perf_counter() - step_wall
    result.steps.append(report)
    result.planning_time_s += decide_s
    result.motion_time_s += report.motion_time_s
    if progress is not None:
        progress(report)


def judge(world: SimWorld, chosen: set[str], config: Config) -> str | None:
    """The paper's success rule beyond the target itself: no object that was not chosen for
    removal fell over or moved more than the configured limits; None, or what went wrong."""
    j = config.sim.judge
    for oid, (p0, _) in world.start_poses.items():
        if oid in chosen:
            continue
        p, _ = world.pose(oid)
        if world.tilt_deg(oid) > j.max_tilt_deg:
            return f"{oid} knocked over ({world.tilt_deg(oid):.0f}° tilt)"
        shift = float(np.linalg.norm(p[:2] - p0[:2]))
        if shift > j.max_shift:
            return f"{oid} moved {shift * 100:.1f} cm"
    return None


class EpisodeCamera:
    """Frames for `sim --record`: one before each removal and one after the last, from its own
    generator so that recording does not change what the episode draws."""

    def __init__(self, mount: str, config: Config, seed: int):
        self.mount, self.config = mount, config
        self.rng = np.random.default_rng([seed, 0x5EC0])
        self.frames: list[Frame] = []

    def shoot(self, world: SimWorld) -> None:
        from shelfpick.execution.recording import capture

        frame, _ = capture(world, self.mount, self.config, self.rng)
        self.frames.append(frame)


def look_filter(policy: Policy, scene: Scene, config: Config) -> Callable[[Scene], Scene]:
    """What a policy plans on: every look fused with the earlier ones of objects that stayed put
    (`pipeline.robust.track_gate_k`) where the policy fuses its looks; else each look as it comes."""
    k = config.pipeline.robust.track_gate_k
    if not policy.fuses_looks or k <= 0:
        return lambda look: look
    lay = config.perception.layout

    def settle(objects):
        return make_valid(objects, scene.workspace, lay.step, lay.max_iterations, config.model.geometry_eps)

    return LookTracker(k, settle).update


def run_episode(
    scene: Scene,
    algorithm: str,
    config: Config,
    *,
    perception: str | None = None,
    seed: int = 0,
    gui: bool = False,
    gif: str | None = None,
    scene_path: str | None = None,
    progress: Callable[[StepReport], None] | None = None,
    camera: EpisodeCamera | None = None,
    perceiver: Perceiver | None = None,
) -> EpisodeResult:
    """Retrieve `scene`'s target with `algorithm`. `perception=None`: the robot knows the world
    and plans in it (`SharedWorld`, `shelfpick sim`); a perception mode: it acts on what that
    mode shows it (`TwinWorld`, `shelfpick retrieve`); `perceiver`: one the caller made (a
    digital twin's, `run --execute`), which the mode then is."""
    policy = make_policy(algorithm, config)
    if perceiver is None and perception is not None:
        perceiver = Perceiver(perception, config, seed)
    seed_ompl(seed)
    wall0 = time.perf_counter()
    result = EpisodeResult(scene_path, algorithm, seed, False, None)
    with SimWorld(scene, config, gui=gui, appearance_seed=seed) as truth:
        recorder = GifRecorder(config.sim.render, config.sim.physics.time_step) if gif else None
        if recorder:
            recorder.grab(truth)
            truth.frame_hook = recorder
        world = SharedWorld(truth, config, seed) if perceiver is None else TwinWorld(truth, config, seed, perceiver)
        loop = _Loop(scene, policy, world, config, result, progress, camera)
        try:
            loop.run()
            cause = judge(truth, loop.chosen, config)
            result.success, result.cause = cause is None, cause
        except EpisodeFailure as exc:
            result.cause, result.no_plan = str(exc), exc.no_plan
        if camera is not None:
            camera.shoot(truth)
        result.sim_time_s = truth.sim_time
        result.final_positions = {oid: [float(v) for v in truth.pose(oid)[0]] for oid in truth.bodies}
        result.tub_inner = [float(v) for v in truth.tub_inner]
        if recorder and gif:
            recorder.save(gif)
    result.wall_time_s = time.perf_counter() - wall0
    result.perception_time_s = world.perception_time_s
    return result


class _Loop:
    """The state of one episode between its steps."""

    def __init__(
        self,
        scene: Scene,
        policy: Policy,
        world: SharedWorld | TwinWorld,
        config: Config,
        result: EpisodeResult,
        progress,
        camera: EpisodeCamera | None,
    ):
        self.scene, self.policy, self.world, self.config = scene, policy, world, config
        self.result, self.progress, self.camera = result, progress, camera
        self.truth = world.truth
        self.present = list(scene.ids)
        self.chosen: set[str] = set()
        self.sense_filter = look_filter(policy, scene, config)

    def sense(self, wide: bool = False) -> Scene:
        return self.sense_filter(self.world.sense(self.present, wide))

    def run(self) -> None:
        belief: Scene | None = None
        try:
            belief = self.sense()
        except PerceptionError as exc:
            # the plan-once algorithms act on this perception; the online ones perceive
            # again at every step, and only theirs count
            if not self.policy.online:
                raise EpisodeFailure(f"perception: {exc}") from None
        if not self.policy.online:
            assert belief is not None
            self.begin(belief)
        replans = 0 if self.policy.online else self.config.pipeline.replans
        target_start = self.truth.start_poses[self.scene.target][0][:2]
        while True:
            try:
                belief, bid, oid = self.step(belief)
            except EpisodeFailure as exc:
                if not (exc.before_acting and replans):
                    raise
                replans -= 1
                try:
                    belief = self.sense()
                except PerceptionError as again:
                    raise EpisodeFailure(f"perception: {again} (looking again after {exc})") from None
                self.begin(belief, after=str(exc))
                continue
            self.present.remove(oid)
            if bid == belief.target:
                return
            self.result.removed.append(oid)
            if self.policy.online:
                self.policy.removed(math.dist(self.scene.get(oid).position, target_start))
            else:
                # planned once: the rest of the plan acts on the first perception's poses,
                # unless the removal moved what is left and the world shows it
                belief = self.replan_if_moved(belief.without([bid]), oid)

    def begin(self, belief: Scene, after: str | None = None) -> None:
        """A plan-once policy's plan, on `belief`: at the start, or again `after` a step found
        no grasp for the plan's next object where it now stands."""
        plan = self.timed_plan(belief, self.policy.begin)
        assert plan is not None, "a plan-once policy plans at the start"
        if not plan.valid:
            again = f" (planned again after {after})" if after else ""
            raise EpisodeFailure(f"no plan: {plan.reason}{again}", no_plan=True)

    def timed_plan(self, belief: Scene, make: Callable[[Scene, Hooks], PlanResult | None]) -> PlanResult | None:
        """A plan-once policy's plan on `belief` (`make`: its `begin` or `replan`), its search
        time and its motion checks' time each counted where the episode reports them; None
        where `make` made none."""
        with self.world.planning(belief, follow_arm=False) as hooks:
            t0 = time.perf_counter()
            plan = make(belief, hooks)
            if plan is not None:
                self.result.planning_time_s += time.perf_counter() - t0 - plan.motion_time_s
                self.result.motion_time_s += plan.motion_time_s
        return plan

    def replan_if_moved(self, belief: Scene, after: str) -> Scene:
        """The belief the rest of the episode acts on after removing `after`: `belief` (the
        plan's own poses) while the plan followed stands, else the shelf as it is now with the
        policy's plan made again on it. A removal that moved an object beyond the tolerance
        makes any valid new plan stand; with `sim.replan.shorter` one made after any other
        removal stands only when it removes fewer than the rest of the plan followed."""
        tol = self.config.sim.replan
        now = self.world.watch(self.present) if tol.enabled else None
        if now is None:
            return belief
        moved = moved_objects(belief, now, tol.max_shift, tol.max_turn_deg)
        if not (moved or tol.shorter):
            return belief
        shorter = not moved
        made: list[Replanned | None] = []

        def replan(scene: Scene, hooks: Hooks) -> PlanResult | None:
            made.append(self.policy.replan(scene, hooks, shorter=shorter))
            return None if made[0] is None else made[0].plan

        mark = ompl_queries()
        self.timed_plan(now, replan)
        again = made[0]
        if shorter and (again is None or not again.adopted):
            # the plan followed goes on as if no plan had been made again: its grasps draw the
            # motion planner's seeds they would have drawn, with no answer of the hook's kept
            rewind_ompl(mark)
            self.world.forget()
        if again is None:
            return belief
        plan = again.plan
        sequence = list(plan.sequence) if plan.valid else None
        report = ReplanReport(after, moved, sequence, plan.reason or "", again.adopted, again.left)
        self.result.replans.append(report)
        return now if again.adopted else belief

    def step(self, belief: Scene | None) -> tuple[Scene, str, str]:
        """Decide one removal (looking again where the policy may), plan its grasp, carry it
        out: (the belief it was decided on, its id there, the truth body taken out)."""
        if self.camera is not None:
            self.camera.shoot(self.truth)
        step_wall, step_sim = time.perf_counter(), self.truth.sim_time
        stats, decide_s, hook_s = PlanStats(), 0.0, 0.0
        looks = self.policy.max_looks if self.policy.online else 1
        report: StepReport | None = None
        blind = False
        try:
            for look in range(looks):
                if self.policy.online:
                    try:
                        belief = self.sense(wide=blind)
                    except PerceptionError as exc:
                        if look + 1 < looks:
                            blind = True  # look again, from more views
                            continue
                        raise EpisodeFailure(f"perception: {exc}") from None
                assert belief is not None
                with self.world.planning(belief) as hooks:
                    decision = self.policy.decide(belief, hooks)
                    self.result.motion_time_s += decision.discarded_motion_s
                    if decision.object is None:
                        # an online policy looks again: a fresh perception may see a way the last did not
                        self.result.motion_time_s += decision.motion_s
                        self.result.planning_time_s += decision.decide_s
                        if look + 1 == looks:
                            raise EpisodeFailure(decision.reason, no_plan=True)
                        continue
                    bid, decide_s, hook_s = decision.object, decision.decide_s, decision.motion_s
                    oid = self.world.body_for(belief, bid, self.present)
                    self.chosen.add(oid)
                    report = StepReport(oid, "removed")
                    t0 = time.perf_counter()
                    try:
                        grasp, rng = self.world.plan_grasp(hooks, decision, self.policy, belief, self.present, stats)
                    except MotionError as exc:
                        self.chosen.discard(oid)  # not taken: the judge holds it to standing still again
                        raise EpisodeFailure(f"{bid}: {exc}", before_acting=True) from None
                    finally:
                        stats.grasp_s = time.perf_counter() - t0
                break
            else:  # every look but the last ends in `continue`, and the last one raises
                raise AssertionError("unreachable: a decision's last look raises")
            assert belief is not None and report is not None
            is_target = bid == belief.target
            execute_removal(
                self.truth, grasp, oid, self.config, rng, stats, is_target, blind_pullout=self.world.blind_pullout
            )
            report.outcome = "retrieved" if is_target else "removed"
            if is_target and oid != self.scene.target:
                raise EpisodeFailure(f"took {oid} out believing it was the target")
        except EpisodeFailure as exc:
            if report is not None:
                report.outcome = str(exc)
            raise
        finally:
            if report is not None:
                close_step(
                    self.result,
                    report,
                    decide_s,
                    hook_s,
                    stats,
                    self.truth.sim_time - step_sim,
                    step_wall,
                    self.progress,
                )
        return belief, bid, oid
