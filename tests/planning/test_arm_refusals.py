"""Planners using a hook that says why it refuses (`Refusal`): the objects the arm would hit
become what comes out next, and `optimal` stays exact under the model and the hook together."""

from __future__ import annotations

import zlib
from itertools import combinations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shelfpick.planning.feasibility import Refusal, RefusalMemo, arm_blockers
from shelfpick.planning.model import GraspModel
from shelfpick.planning.runner import plan_scene
from tests.helpers import cfg_with, cyl, make_scene
from tests.planning.test_properties import BASE, ref_graspable, scene_for


class ArmRule:
    """A stand-in for the arm that refuses by a known rule: q cannot be taken while any of
    `arm[q]` stays on the shelf, nor while all of `every[q]` stay (either one of them out of
    the way lets the arm by), nor ever when q is in `never`. Its refusals name the objects
    that refuse it and keep the hook's promise: it refuses q in every state keeping all of them."""

    motion_time_s = 0.0

    def __init__(
        self, arm: dict[str, set[str]], never: set[str] = frozenset(), every: dict[str, set[str]] | None = None
    ):
        self.arm, self.never, self.every = arm, never, every or {}
        self.asked: list[tuple[str, frozenset[str]]] = []

    def refuses(self, oid: str, present: set[str]) -> tuple[str, ...] | None:
        """The objects that refuse `oid` with `present` on the shelf ((): unreachable), or None."""
        if oid in self.never:
            return ()
        hit = sorted(self.arm.get(oid, set()) & present)
        if hit:
            return tuple(hit)
        group = self.every.get(oid, set())
        return tuple(sorted(group)) if group and group <= present else None

    def __call__(self, model, remaining, q):
        oid = model.ids[q]
        if not model.graspable(q, remaining):
            return "not graspable"
        present = {model.ids[i] for i in range(model.n) if remaining >> i & 1}
        self.asked.append((oid, frozenset(present)))
        hit = self.refuses(oid, present)
        if hit is None:
            return None
        if not hit:
            return Refusal(f"the arm cannot reach {oid!r}", unreachable=True)
        return Refusal(f"the arm would hit {', '.join(hit)}", hit)


@pytest.fixture()
def straight(tmp_path):
    """One bin only: every corridor is the straight line from an object to the robot below."""
    return cfg_with(tmp_path, model={"sector_deg": 0.5, "bin_deg": 1})


def neighbour_scene():
    # t's corridor runs straight down to the robot and is free; n stands beside it, 10 cm to
    # the side (clear of the corridor), and the arm on its way to t would hit it. n is free too.
    return make_scene([cyl("t", 0.0, 0.3), cyl("n", 0.1, 0.25), cyl("far", -0.3, 0.1)])


@pytest.mark.parametrize("algo", ["local", "global", "global-heuristic", "optimal"])
def test_the_object_the_arm_would_hit_comes_out_first(straight, algo):
    m = GraspModel(neighbour_scene(), straight)
    assert m.graspable(m.target, m.all) and m.lower_bound() == 0  # the model sees no obstacle
    hook = ArmRule({"t": {"n"}})
    r = plan_scene(neighbour_scene(), algo, straight, feasible=hook)
    assert r.valid and r.sequence == ["n", "t"] and r.for_arm == ["n"], (algo, r.reason)
    assert r.to_json()["for_arm"] == ["n"]
    # without the arm's answer, the plan is the model's
    plain = plan_scene(neighbour_scene(), algo, straight)
    assert plain.sequence == ["t"] and plain.for_arm == []


def test_local_takes_the_nearest_object_the_arm_would_hit(straight):
    # the arm would hit both n (11 cm from t) and far (30 cm): n comes out first, then far
    scene = make_scene([cyl("t", 0.0, 0.3), cyl("n", 0.1, 0.25), cyl("far", -0.3, 0.3)])
    r = plan_scene(scene, "local", straight, feasible=ArmRule({"t": {"n", "far"}}))
    assert r.sequence == ["n", "far", "t"] and r.for_arm == ["n", "far"]
    m = GraspModel(scene, straight)
    why = Refusal("two in the way", ["far", "n", "t"])
    assert [m.ids[i] for i in arm_blockers(m, why, m.all, m.target)] == ["n", "far"]
    assert arm_blockers(m, "a plain refusal", m.all, m.target) == []


def test_a_refusal_without_blockers_backtracks_as_before(straight):
    # the arm names nothing: local has nothing to chain into and reports no removable object
    class Plain(ArmRule):
        def __call__(self, model, remaining, q):
            why = super().__call__(model, remaining, q)
            return None if why is None else str(why)

    r = plan_scene(neighbour_scene(), "local", straight, feasible=Plain({"t": {"n"}}))
    assert not r.valid and "the chain found no removable object" in r.reason


def test_an_unreachable_target_is_infeasible_at_once(straight):
    hook = ArmRule({}, never={"t"})
    r = plan_scene(neighbour_scene(), "optimal", straight, feasible=hook)
    assert r.status == "infeasible" and "cannot reach 't'" in r.reason
    assert len(hook.asked) == 1  # asked once, with the shelf otherwise empty


class ReachingArm(ArmRule):
    """ArmRule that also answers the reach questions (`ReachCheck`), as the simulated arm does:
    `unreachable` asks itself with the shelf otherwise empty, `beyond_reach` answers for the
    objects in `beyond` without asking anything."""

    def __init__(self, *args, beyond: set[str] = frozenset(), **kwargs):
        super().__init__(*args, **kwargs)
        self.beyond = beyond

    def beyond_reach(self, model, q):
        return f"{model.ids[q]!r} is beyond the map" if model.ids[q] in self.beyond else None

    def unreachable(self, model, q):
        why = self.beyond_reach(model, q) or self(model, 1 << q, q)
        return why if why is None or "cannot reach" in why or "beyond" in why else None


ALGOS = ["local", "global", "global-heuristic", "optimal"]


@pytest.mark.parametrize("algo", ["local", "global", "global-heuristic"])  # optimal asks it to prune
def test_a_plan_found_needs_no_empty_shelf_question(straight, algo):
    hook = ReachingArm({"t": {"n"}})
    r = plan_scene(neighbour_scene(), algo, straight, feasible=hook)
    assert r.valid and r.sequence == ["n", "t"]
    assert ("t", frozenset({"t"})) not in hook.asked  # the target was taken among more objects


@pytest.mark.parametrize("algo", ALGOS)
def test_a_target_found_unreachable_in_the_search_ends_it_infeasible(straight, algo):
    hook = ReachingArm({"n": {"far"}}, never={"t"})
    r = plan_scene(neighbour_scene(), algo, straight, feasible=hook)
    assert r.status == "infeasible" and not r.valid, r.reason
    assert r.reason == "the arm cannot reach the target: the arm cannot reach 't'"
    assert all(oid == "t" for oid, _ in hook.asked)  # nothing else was asked about once it was known


@pytest.mark.parametrize("algo", ALGOS)
def test_a_target_beyond_the_reach_map_is_infeasible_before_any_question(straight, algo):
    hook = ReachingArm({}, beyond={"t"})
    r = plan_scene(neighbour_scene(), algo, straight, feasible=hook)
    assert r.status == "infeasible" and r.reason == "the arm cannot reach the target: 't' is beyond the map"
    assert hook.asked == []


def test_the_memo_refuses_again_without_asking(straight):
    m = GraspModel(neighbour_scene(), straight)
    hook = ArmRule({"t": {"n"}}, never={"far"})
    memo = RefusalMemo(m)
    t, n, far = 0, 1, 2
    assert memo.ask(hook, m.all, t) is not None
    asked = len(hook.asked)
    assert memo.ask(hook, m.all & ~(1 << far), t) is not None  # n still there: known
    assert len(hook.asked) == asked
    assert memo.ask(hook, m.all & ~(1 << n), t) is None  # n gone: asked, and accepted
    assert memo.ask(hook, m.all, far) is not None and memo.never == 1 << far


# -- optimal against brute force under a fake arm ----------------------------------------------


def random_arm(model: GraspModel, salt: int) -> ArmRule:
    """An arm rule drawn from `salt`: on its way to q the arm hits each obstacle standing in
    front of q (nearer the shelf front) within 30 cm with probability 1/4; it cannot pass two
    other such obstacles both standing (either one gone lets it by) on its way to the target,
    and with probability 1/3 on its way to another object; one object
    in 15 (the target too) cannot be reached at all."""

    def h(key: str) -> int:
        return zlib.crc32(f"{salt}:{key}".encode())

    ids, t = model.ids, model.target
    ahead = {
        q: [
            j
            for j in range(model.n)
            if j not in (q, t) and model.pos[j, 1] < model.pos[q, 1] and model.dist[q, j] <= 0.3
        ]
        for q in range(model.n)
    }
    arm = {ids[q]: {ids[j] for j in ahead[q] if h(f"{ids[q]}>{ids[j]}") % 4 == 0} for q in range(model.n)}
    every = {}
    for q in range(model.n):
        pair = [j for j in ahead[q] if ids[j] not in arm[ids[q]]][:2]
        if len(pair) == 2 and (q == t or h(f"{ids[q]}:pair") % 3 == 0):
            every[ids[q]] = {ids[j] for j in pair}
    return ArmRule(arm, {q for q in ids if h(q) % 15 == 0}, every)


def brute_force_k(model: GraspModel, rule: ArmRule) -> int | None:
    """K* under the model and the arm together, by dynamic programming over every removal
    set and every last member (no closure argument, no pruning)."""

    def ok(q: int, removed: frozenset[int]) -> bool:
        if not ref_graspable(model, q, set(removed)):
            return False
        present = {model.ids[i] for i in range(model.n) if i not in removed}
        return rule.refuses(model.ids[q], present) is None

    obstacles = [i for i in range(model.n) if i != model.target]
    done = {frozenset()}
    for size in range(1, len(obstacles) + 1):
        for subset in combinations(obstacles, size):
            s = frozenset(subset)
            if any(s - {o} in done and ok(o, s - {o}) for o in s):
                done.add(s)
    sizes = [len(s) for s in done if ok(model.target, s)]
    return min(sizes) if sizes else None


# solvable scenes (under the model), and no budget on the hook's refusals or on the orders
# tried, which would end the search before it is exhaustive
EXACT = BASE.model_copy(
    update={
        "planner": BASE.planner.model_copy(
            update={
                "optimal": BASE.planner.optimal.model_copy(update={"max_refusals": 10**6, "max_orders": 10**6}),
                "global_": BASE.planner.global_.model_copy(update={"max_orders": 10**6}),
            }
        )
    }
)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(3, 9), st.integers(0, 10**6), st.integers(0, 10**6))
def test_optimal_is_exact_under_the_model_and_the_arm(n, seed, salt):
    """Of 200 such draws 30 % need more removals for the arm than the model alone asks for,
    23 % have no plan under the arm, the rest the model's K*. A memo that took a refusal to
    hold while *any* of its objects stays (not all) was caught on 8 % of them."""
    scene = scene_for(n, seed, EXACT)
    model = GraspModel(scene, EXACT)
    rule = random_arm(model, salt)
    k_star = brute_force_k(model, rule)
    r = plan_scene(scene, "optimal", EXACT, feasible=rule, reference=False)
    if k_star is None:
        assert not r.valid
        return
    assert r.valid and r.removed == k_star, (r.reason, k_star)
    # the plan passes the arm at every step, and what it took for the arm is in it
    replay = ArmRule(rule.arm, rule.never, rule.every)
    remaining = model.all
    for oid in r.sequence:
        q = model.scene.index(oid)
        assert replay(model, remaining, q) is None, oid
        remaining &= ~(1 << q)
    assert set(r.for_arm) <= set(r.sequence[:-1])
    # every other planner's plan that passes the same arm removes at least as many
    for algo in ("local", "global", "global-heuristic"):
        other = plan_scene(scene, algo, EXACT, feasible=random_arm(model, salt), reference=False)
        if other.valid:
            assert other.removed >= k_star, algo


# -- local backs up when its chain leads nowhere ------------------------------------------------


@pytest.fixture()
def three_bins(tmp_path):
    """Three bins per object, 20° apart around the direction to the robot."""
    return cfg_with(tmp_path, model={"sector_deg": 30, "bin_deg": 20})


def cycle_scene():
    # t's emptiest sector holds a alone, but a stands beside t and every bin of a crosses t,
    # which comes out last: a is a dead end. t's other bins hold {b, c} and {a, b}; b is free
    # along one bin, c along all; d, behind c in every bin of its own, is what the arm would
    # hit on its way to b (the fake arm's rule).
    objs = [cyl("t", 0.0, 0.35), cyl("a", 0.06, 0.35), cyl("b", -0.07, 0.25), cyl("c", -0.12, 0.15)]
    return make_scene([*objs, cyl("d", -0.2, 0.2)])


def test_the_cycle_scene_is_as_drawn(three_bins):
    m = GraspModel(cycle_scene(), three_bins)
    t, a, b, c, d = range(5)

    def named(q):
        return sorted(sorted(m.ids[i] for i in range(m.n) if mask >> i & 1) for mask in m.grasp_masks[q])

    assert named(t) == [["a"], ["a", "b"], ["b", "c"]]
    assert named(a) == [["b", "c", "t"], ["t"], ["t"]]
    assert named(b) == [[], ["c"], ["c"]]
    assert named(c) == [[], [], []]
    assert named(d) == [["c"], ["c"], ["c"]]
    assert m.h_g(t, m.all) == 1 and m.sector_blockers(t, m.all) == 1 << a


def test_local_leaves_a_dead_end_sector_for_the_next_one(three_bins):
    """The shape of the bench's "the chain found no removable object": the chain's only
    candidate in the target's emptiest sector can never come out before the target. The
    chain used to stop there; it now goes on to the next sector's objects, and on to what
    the arm would hit, and removes no more than the optimum under the model and the arm."""
    hook = ArmRule({"b": {"d"}})
    r = plan_scene(cycle_scene(), "local", three_bins, feasible=hook)
    assert r.valid, r.reason
    # c comes out first, reached through d (the arm's), so both are marked as for the arm
    assert r.sequence == ["c", "d", "b", "t"] and r.for_arm == ["c", "d"]
    best = plan_scene(cycle_scene(), "optimal", three_bins, feasible=ArmRule({"b": {"d"}}))
    assert best.removed == r.removed == 3
    # without the arm's rule, b (free along one bin, and nearer t than c) comes out first
    assert plan_scene(cycle_scene(), "local", three_bins).sequence == ["b", "c", "t"]


def test_vfh2019_keeps_the_chain_of_20(three_bins):
    # [20] takes the first query free within the focus untested: a, with t not counted
    r = plan_scene(cycle_scene(), "vfh2019", three_bins)
    assert not r.valid


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(3, 9), st.integers(0, 10**6), st.integers(0, 10**6))
def test_local_solves_whatever_has_a_plan_under_the_model_and_the_arm(n, seed, salt):
    """Removing an object never blocks another, under the model or this arm, so a chain that
    backs up far enough always finds a first removal while a plan exists. Of 300 draws, 247
    have a plan; the chain that stopped in its first sector missed 3 of them."""
    scene = scene_for(n, seed, EXACT)
    model = GraspModel(scene, EXACT)
    if brute_force_k(model, random_arm(model, salt)) is None:
        return
    r = plan_scene(scene, "local", EXACT, feasible=random_arm(model, salt), reference=False)
    assert r.valid, r.reason


# -- global judges a goal as a set of removals ---------------------------------------------------


def order_scene():
    # t's only corridor runs straight down through a; n stands beside a, clear of every
    # corridor, and the arm on its way to a would hit it (the fake arm's rule); far is free
    return make_scene([cyl("t", 0.0, 0.3), cyl("a", 0.0, 0.2), cyl("n", 0.1, 0.15), cyl("far", -0.3, 0.1)])


@pytest.mark.parametrize("algo", ["global", "global-heuristic"])
def test_global_finds_the_order_the_arm_can_carry_out(straight, algo):
    """The shape of the bench's "search exhausted without a valid plan": the state without a
    and n was reached first by removing a, then n, which the arm refuses (a while n stands),
    and duplicate pruning dropped the path n, a. Judged as a set, the state's other order is
    found."""
    m = GraspModel(order_scene(), straight)
    t, a, n = (m.scene.index(i) for i in ("t", "a", "n"))
    assert m.min_masks[t] == [1 << a] and m.graspable(a, m.all) and m.graspable(n, m.all)
    r = plan_scene(order_scene(), algo, straight, feasible=ArmRule({"a": {"n"}}))
    assert r.valid, r.reason
    assert r.sequence == ["n", "a", "t"] and r.for_arm == ["n"]
    # the arm's rule costs one removal more than the model's optimum, as optimal says too
    assert plan_scene(order_scene(), "optimal", straight, feasible=ArmRule({"a": {"n"}})).removed == r.removed == 2


def test_global_reports_the_last_refusal_when_no_order_passes(straight):
    # the arm can never take a: no set helps, and the search says what the hook last said
    r = plan_scene(order_scene(), "global", straight, feasible=ArmRule({}, never={"a"}))
    assert not r.valid and "search exhausted" in r.reason and "'a' cannot be taken by the arm" in r.reason


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(3, 9), st.integers(0, 10**6), st.integers(0, 10**6))
def test_global_removes_the_fewest_under_the_model_and_the_arm(n, seed, salt):
    """Breadth first over states, every state valid removals reach is in the tree (an object
    free under the full model is free within any focus), and a goal is judged over every order
    of its set: with the orders unbounded, `global` finds a plan whenever one exists and
    removes K* (so never more than `local`); `global-heuristic` finds one too. Judging only the
    path that reached a state first, global missed the plan in 27 of 112 such draws."""
    scene = scene_for(n, seed, EXACT)
    model = GraspModel(scene, EXACT)
    k_star = brute_force_k(model, random_arm(model, salt))
    for algo in ("global", "global-heuristic"):
        r = plan_scene(scene, algo, EXACT, feasible=random_arm(model, salt), reference=False)
        assert r.valid == (k_star is not None), (algo, r.reason, k_star)
        if r.valid and algo == "global":
            assert r.removed == k_star
            local = plan_scene(scene, "local", EXACT, feasible=random_arm(model, salt), reference=False)
            assert not local.valid or r.removed <= local.removed
