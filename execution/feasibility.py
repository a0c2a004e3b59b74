"""The planners' feasibility hook with a robot attached: the paper's MotionPlanning(·).

Asked whether object q can come out of a hypothetical state, it first applies the full-model
check, then plans the real grasp motion in the simulated world with the objects of that
state: those already planned out are moved aside, the arm starts from home. Answers are
cached per (object, state, approach angle), and the time spent is reported separately from
tree search. A refusal says why: the objects the arm or the held object would hit, or that
the arm cannot take the object even from an otherwise empty shelf.
"""

from __future__ import annotations

import time
from weakref import WeakKeyDictionary

import numpy as np

from shelfpick.config import Config
from shelfpick.execution.appearance import plain
from shelfpick.execution.arm_hits import motion_hits
from shelfpick.execution.collision import park, planning, pose_arm
from shelfpick.execution.grasping import GraspError, GraspMotion, plan_grasp, shallow_fits
from shelfpick.execution.motion import MotionError, PlanStats
from shelfpick.execution.reach_map import arm_reach
from shelfpick.execution.squaring import bin_swept_mask
from shelfpick.execution.world import SimWorld
from shelfpick.planning.feasibility import Refusal, never_removable
from shelfpick.planning.inflate import inflated_scene
from shelfpick.planning.model import GraspModel, free_bins
from shelfpick.planning.reachability import angle_diff

AWAY = (0.0, 0.0, -5.0)  # where hypothetically removed objects are parked: below the floor


def _spread(bins: list[int], count: int) -> list[int]:
    """`count` of `bins` (in angle order) evenly spaced along the list, its two ends included
    (one alone: the middle): neighbouring bins a degree apart put the arm in nearly the same
    pose, so a budget taken from one end of a wide sector can fail for one reason along all
    of it."""
    if count <= 0:
        return []
    if count >= len(bins):
        return list(bins)
    if count == 1:
        return [bins[len(bins) // 2]]
    return [bins[round(i * (len(bins) - 1) / (count - 1))] for i in range(count)]


_ROOMY: WeakKeyDictionary[GraspModel, tuple[Config, GraspModel]] = WeakKeyDictionary()


def roomy_model(model: GraspModel, config: Config) -> GraspModel:
    """The model with every footprint grown by the direction margin, built once per model: the
    hook asks for direction tries on every query of a search, cache hits included. It reaches
    what the model reaches (its `also_reach` turns too): a direction only the benefit of the
    doubt counts must still be one the hook tries."""
    known = _ROOMY.get(model)
    if known is not None and known[0] is config:
        return known[1]
    grown_scene = inflated_scene(model.scene, config.pipeline.grasp_sigma_k, config.sim.grasp.direction_margin)
    roomy = GraspModel(model.scene, config, grown_scene, model.also_reach)
    _ROOMY[model] = (config, roomy)
    return roomy


def direction_tries(model: GraspModel, q: int, remaining: int, config: Config) -> list[float]:
    """The approach angles to try for q, at most `max_directions`, among its free bins within
    the arm-reach map. They are tried in this order: first those whose corridor stays free with
    every footprint grown by a margin; within each, first those along which the pads' closing
    does not turn q into a neighbour; then the most frontal. Where there are more than the
    budget, the first by that order is kept and the rest of the budget is spread in angle over
    the others that do not turn q into a neighbour (those that do, only where these are too few).

    A line at the edge of a free sector only just misses a neighbour; a pose a few millimetres
    off (perception noise, or an object nudged by an earlier removal) turns it into a collision.
    The margin is `direction_margin`, or `grasp_sigma_k` times an object's pose_sigma where that
    is larger, so uncertain neighbours are given room in proportion to their uncertainty. The
    margin orders the tries but does not choose them: where the arm cannot take q along the
    roomy part of a sector (its reach, or the held object against its links), a line a degree
    beyond it may be the one it can. A box grasped off its face normal is turned square by the
    pads (`squaring`), and its corners sweep through that turn."""
    free = free_bins(model, q, remaining)
    reach = arm_reach(model, config)
    if reach is not None:  # directions the arm never reaches are not worth a motion plan
        free = [k for k in free if reach[q, k]]
    roomy = set(free_bins(roomy_model(model, config), q, remaining))
    sweeps = {k for k in free if bin_swept_mask(model, q, k, config) & remaining}
    budget = config.sim.motion.max_directions
    ranked: list[int] = []
    for in_room, clear in ((True, True), (True, False), (False, True), (False, False)):
        ranked += [k for k in free if (k in roomy) == in_room and (k not in sweeps) == clear]
    if len(ranked) <= budget:
        return [float(model.phi[q, k]) for k in ranked]
    # the best line by that order, then the rest of the budget spread in angle over the others
    # (`free` is in frontal order, both sides of the front interleaved)
    first = ranked[0]
    by_angle = sorted((k for k in free if k != first), key=lambda k: model.phi[q, k])
    spread = _spread([k for k in by_angle if k not in sweeps], budget - 1)
    chosen = {first, *spread, *_spread([k for k in by_angle if k in sweeps], budget - 1 - len(spread))}
    picks = [k for k in ranked if k in chosen]
    return [float(model.phi[q, k]) for k in picks]


def direction_bin(model: GraspModel, q: int, phi: float) -> int:
    """The histogram bin of q's whose approach angle is nearest `phi`: the direction's identity,
    where its angle moves with q's pose (a millionth of a radian when physics nudges q)."""
    return int(np.argmin(angle_diff(model.phi[q], phi)))


def query_rng(seed: int, oid: str, gone, direction: int | None = None) -> np.random.Generator:
    """One generator per (episode seed, object, state), and per direction (`direction_bin`)
    when `direction` is given: the hook and the execution that follows it then draw the same
    IK restarts and find the same grasp, and a direction's answer does not depend on which
    directions were tried before it (so it can be cached per direction). A direction is its
    bin, not its angle: keyed by the angle, a target turned 1e-6 rad since the hook found its
    grasp drew other restarts, none collision-free (1266979667, N = 16)."""
    key = oid + "|" + ",".join(sorted(gone)) + ("" if direction is None else f"|bin{direction}")
    return np.random.default_rng([seed, *key.encode()])


def direction_rng(seed: int, model: GraspModel, q: int, gone, phi: float) -> np.random.Generator:
    """`query_rng` for q's grasp along `phi` with `gone` out, keyed by `phi`'s bin: the one
    generator a direction's grasp is planned with, by the hook, execution and `bench motion`."""
    return query_rng(seed, model.ids[q], gone, direction_bin(model, q, phi))


def plan_any_direction(
    world: SimWorld,
    model: GraspModel,
    q: int,
    remaining: int,
    q_start,
    config: Config,
    seed: int,
    gone,
    stats: PlanStats,
    directions: list[float] | None = None,
    known: dict[float, str | None] | None = None,
) -> GraspMotion:
    """The first of `directions` (default: `direction_tries`) whose grasp motion can be planned,
    each planned with its own generator (`query_rng` of seed, the object, `gone`, the direction).
    `known`: answers already found for some angles (None: a motion exists, else why not),
    which are not planned again; the answers found here are added to it."""
    obj = world.scene.get(model.ids[q]) if model.ids[q] in world.bodies else None
    if obj is None:
        raise MotionError(f"{model.ids[q]!r} is not in the simulated world")
    obj = obj.moved(x=float(model.pos[q, 0]), y=float(model.pos[q, 1]), yaw=model.scene.objects[q].yaw)
    if directions is None:
        directions = direction_tries(model, q, remaining, config)
    if not directions:
        raise MotionError(f"{obj.id!r} has no free graspable direction")
    known = {} if known is None else known
    last: MotionError | None = None
    shortenable, blocked = [], []

    def attempt(phi: float, **fallback) -> GraspMotion:
        rng = direction_rng(seed, model, q, gone, phi)
        return plan_grasp(world, obj, phi, q_start, config, rng, stats, must_exit=q == model.target, **fallback)

    for phi in directions:
        if phi in known and known[phi] is not None:
            last = MotionError(known[phi])
            continue
        try:
            grasp = attempt(phi)
        except MotionError as exc:
            known[phi] = str(exc)
            last = exc
            if isinstance(exc, GraspError) and exc.shortenable:
                shortenable.append(phi)
            if isinstance(exc, GraspError) and exc.pose_blocked and shallow_fits(obj, phi, config):
                blocked.append(phi)
            continue
        known[phi] = None
        return grasp
    # only where every full approach failed, in turn: a direction whose full line ran out of IK
    # (or met the shelf itself) takes the part it reached, then one whose grasp pose met a
    # neighbour at every IK solution has the pads a little shallower; a plan that was found
    # before is found unchanged
    g = config.sim.grasp
    fallbacks = (
        (shortenable if g.short_approach else [], True, 0.0, ""),
        (blocked, False, g.shallow_backoff, "shallower: "),
    )
    for phis, shorten, shallow, label in fallbacks:
        for phi in phis:
            try:
                grasp = attempt(phi, shorten=shorten, shallow=shallow)
            except MotionError as exc:
                known[phi] = f"{known[phi]}; {label}{exc}"
                last = MotionError(known[phi])
                continue
            known[phi] = None
            return grasp
    assert last is not None  # `directions` is not empty, and every one of them failed
    raise last


class MotionFeasibility:
    """Feasibility = full-model graspable and a grasp motion exists (IK, approach, RRTConnect).

    A refusal says why (`Refusal`): when the arm cannot take the object even with the shelf
    otherwise empty, that it is unreachable; else the objects that the motions it finds with
    the shelf otherwise empty, along the directions it tried, would hit (the fewest of them,
    `arm_hits`)."""

    def __init__(self, world: SimWorld, config: Config, seed: int):
        self.world = world
        self.config = config
        self.seed = seed
        self.stats = PlanStats()
        # (object, objects gone) -> {approach angle: None (a motion exists) or why not}
        self.cache: dict[tuple[str, frozenset], dict[float, str | None]] = {}
        # (object, objects gone, angle) -> the motion found, for replaying it in other states
        self.motions: dict[tuple[str, frozenset, float], GraspMotion] = {}
        # (object, objects gone, angles tried) -> the refusal, with its reasons
        self.refusals: dict[tuple[str, frozenset, tuple[float, ...]], str] = {}
        self.motion_time_s = 0.0
        self.explain_time_s = 0.0  # of which finding the objects in the arm's way
        self.calls = 0
        self._depth = 0

    def forget(self) -> None:
        """Drop every answer kept: each was found with the objects where they stood then."""
        self.cache.clear()
        self.motions.clear()
        self.refusals.clear()

    def __call__(self, model: GraspModel, remaining: int, q: int) -> str | None:
        if not model.graspable(q, remaining):
            return f"{model.ids[q]!r} is not graspable in this state"
        outer = self._depth == 0  # a refusal's explanation asks again: its time is counted once
        self._depth += 1
        start = time.perf_counter()
        try:
            return self._answer(model, remaining, q)
        finally:
            self._depth -= 1
            if outer:
                self.motion_time_s += time.perf_counter() - start

    def unreachable(self, model: GraspModel, q: int) -> str | None:
        """Why the arm can never take q, whatever is removed, or None: no graspable direction
        of q within the arm-reach map (decided without planning a motion), or no motion for
        it with the shelf otherwise empty."""
        beyond = self.beyond_reach(model, q)
        if beyond is not None:
            return beyond
        why = self(model, 1 << q, q)
        return why if never_removable(why) else None

    def beyond_reach(self, model: GraspModel, q: int) -> str | None:
        """Why the arm can never take q by the arm-reach map alone (no motion planned), or None."""
        reach = arm_reach(model, self.config)
        bins = model.graspable_bins[q]
        if reach is None or not bins or reach[q, bins].any():
            return None
        return f"the arm cannot reach {model.ids[q]!r} from any of its graspable directions (the arm-reach map)"

    def _answer(self, model: GraspModel, remaining: int, q: int) -> str | None:
        oid = model.ids[q]
        beyond = self.beyond_reach(model, q)
        if beyond is not None:
            return Refusal(beyond, unreachable=True)
        gone = frozenset(model.ids[i] for i in range(model.n) if not remaining >> i & 1)
        # the directions tried differ between a plain and a grown model; each angle's answer is
        # its own (own generator), so answers are kept per (object, state) and angle
        directions = direction_tries(model, q, remaining, self.config)
        known = self.cache.setdefault((oid, gone), {})
        if any(phi in known and known[phi] is None for phi in directions):
            return None
        key = (oid, gone, tuple(directions))
        if key in self.refusals:
            return self.refusals[key]
        if not (directions and all(phi in known for phi in directions)):
            self.calls += 1
            if self._plan(model, q, remaining, gone, directions, known):
                return None
        why = (
            f"no motion for {oid!r}: {known[directions[-1]]}"
            if directions
            else f"no motion for {oid!r}: no free graspable direction within the arm's reach"
        )
        start = time.perf_counter()
        refusal = self._explain(model, q, remaining, directions, why)
        self.explain_time_s += time.perf_counter() - start
        self.refusals[key] = refusal
        return refusal

    def _plan(
        self,
        model: GraspModel,
        q: int,
        remaining: int,
        gone: frozenset,
        directions: list[float],
        known: dict[float, str | None],
    ) -> bool:
        """Plan q's grasp along `directions` with `gone` parked away, the arm at home; the
        answers go into `known`, a motion found into `motions`."""
        w = self.world
        with planning(w):
            self._park(gone)
            pose_arm(w, self.config.sim.robot.home)
            try:
                grasp = plan_any_direction(
                    w,
                    model,
                    q,
                    remaining,
                    np.array(self.config.sim.robot.home),
                    self.config,
                    self.seed,
                    gone,
                    self.stats,
                    directions,
                    known,
                )
            except MotionError:
                return False
        self.motions[(model.ids[q], gone, grasp.phi)] = grasp
        return True

    def _park(self, gone) -> None:
        w = self.world
        # in a fixed order: a set's order follows PYTHONHASHSEED, and the order bodies are
        # moved in changes Bullet's contact order, so physics after this would differ per process
        park(w, [w.bodies[oid] for oid in sorted(gone) if oid in w.bodies], AWAY, (0, 0, 0, 1))

    def _explain(self, model: GraspModel, q: int, remaining: int, directions: list[float], why: str) -> str:
        """The refusal of q in `remaining`, with its reasons where they can be found."""
        alone = 1 << q
        if remaining == alone:
            return Refusal(why, unreachable=True)
        if self(model, alone, q) is not None:
            return Refusal(f"{why} (the arm cannot take it even from an otherwise empty shelf)", unreachable=True)
        oid = model.ids[q]
        empty = frozenset(model.ids[i] for i in range(model.n) if i != q)
        known = self.cache.setdefault((oid, empty), {})
        # motions with the shelf otherwise empty: along the first few directions tried here,
        # else the one the empty shelf's own answer found
        motions = []
        for phi in directions[: self.config.sim.motion.why_directions]:
            if (oid, empty, phi) not in self.motions and phi not in known:
                self._plan(model, q, alone, empty, [phi], known)
            if (oid, empty, phi) in self.motions:
                motions.append(self.motions[(oid, empty, phi)])
        if not motions:
            motions = [m for (o, g, _), m in self.motions.items() if o == oid and g == empty][:1]
        present = {model.ids[i] for i in range(model.n) if remaining >> i & 1 and i != q}
        gone = frozenset(model.ids[i] for i in range(model.n) if not remaining >> i & 1)
        best: list[int] | None = None
        w = self.world
        for grasp in motions:
            with planning(w):
                self._park(gone)
                hits = motion_hits(w, grasp, self.config, present)
            ranked = sorted((model.scene.index(o) for o in hits), key=lambda i: (model.dist[q, i], model.id_order[i]))
            if ranked and (best is None or len(ranked) < len(best)):
                best = ranked
        if not best:
            return why
        names = [model.ids[i] for i in best]
        return Refusal(f"{why} (on its way the arm would hit {', '.join(names)})", names)

    def verified_angles(self, oid: str, gone=()) -> list[float]:
        """The approach angles a motion was found for, for `oid` with `gone` out, in the order
        they were found."""
        known = self.cache.get((oid, frozenset(gone)), {})
        return [phi for phi, why in known.items() if why is None]


def target_alone_refusal(scene, config: Config, seed: int) -> str | None:
    """Why the arm cannot take the target even from an otherwise empty shelf, or None.

    Benchmarks use it to tell a scene no planner could solve (the arm cannot reach its target
    at all) from a planning or execution failure."""
    model = GraspModel(scene, config)
    with SimWorld(scene, plain(config), seen=False) as world:  # no camera looks at it
        return MotionFeasibility(world, config, seed)(model, 1 << model.target, model.target)
