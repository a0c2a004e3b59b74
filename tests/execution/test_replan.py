"""A plan-once algorithm in `sim` planning again when a removal moved what is left
(`sim.replan`, execution/drift.py, the episode loop's `replan_if_moved`)."""

from __future__ import annotations

import math

import pybullet as pb
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shelfpick.execution import episode
from shelfpick.execution.drift import moved_objects, turn
from shelfpick.execution.episode import run_episode
from tests.helpers import box, cfg_with, cup, cyl, make_scene


def _shelf(*objects):
    return make_scene(list(objects), x=(-0.3, 0.3), y=(0.0, 0.4))


# -- the "world changed" decision, worked by hand ------------------------------------------------


def test_a_shift_counts_beyond_the_tolerance_only():
    before = _shelf(box("t", 0.0, 0.3, 0.05, 0.05), cyl("a", 0.1, 0.1), cyl("b", -0.1, 0.1))
    # a 3-4-5 triangle: a moved 5 mm, b 2 mm
    after = _shelf(box("t", 0.0, 0.3, 0.05, 0.05), cyl("a", 0.103, 0.104), cyl("b", -0.1, 0.102))
    assert moved_objects(before, after, 0.003, 3.0) == ["a"]
    assert moved_objects(before, after, 0.006, 3.0) == []
    assert moved_objects(before, after, 0.0015, 3.0) == ["a", "b"]


def test_an_object_taken_out_is_not_an_object_moved():
    before = _shelf(box("t", 0.0, 0.3, 0.05, 0.05), cyl("a", 0.1, 0.1))
    after = _shelf(box("t", 0.0, 0.3, 0.05, 0.05))
    assert moved_objects(before, after, 0.003, 3.0) == []


@pytest.mark.parametrize(
    ("shape", "turned_deg", "seen_deg"),
    [
        ("box", 4.0, 4.0),
        ("box", -4.0, 4.0),
        ("box", 178.0, 2.0),  # a box half turned looks as it did
        ("box", 90.0, 90.0),
        ("cup", 178.0, 178.0),  # a cup's handle does not
        ("cup", 358.0, 2.0),
        ("cylinder", 90.0, 0.0),  # a cylinder's turn shows nowhere
    ],
)
def test_a_turn_is_counted_up_to_the_shape_s_symmetry(shape, turned_deg, seen_deg):
    yaw0 = 0.3
    make = {
        "box": lambda y: box("a", 0.1, 0.1, 0.06, 0.03, yaw=y),
        "cup": lambda y: cup("a", 0.1, 0.1, y),
        "cylinder": lambda y: cyl("a", 0.1, 0.1).moved(yaw=y),
    }[shape]
    a0, a1 = make(yaw0), make(yaw0 + math.radians(turned_deg))
    assert math.degrees(turn(a0, a1)) == pytest.approx(seen_deg, abs=1e-9)
    moved = moved_objects(
        _shelf(box("t", 0, 0.3, 0.05, 0.05), a0), _shelf(box("t", 0, 0.3, 0.05, 0.05), a1), 0.003, 3.0
    )
    assert moved == (["a"] if seen_deg > 3.0 else [])


# -- the policy's side ----------------------------------------------------------------------------


class _ModelHooks:
    """The model alone as the feasibility hook: plans without a robot."""

    arm_margin_k = 0.0

    def hook(self):
        from shelfpick.planning.feasibility import ModelFeasibility

        return ModelFeasibility()

    def arm_margin(self, on: bool) -> None:
        return None


def test_a_plan_made_again_replaces_the_rest_of_the_plan_only_when_it_is_valid(config, monkeypatch):
    from shelfpick.planning import policies
    from shelfpick.planning.plan import PlanResult

    scene, hooks = _two_blockers(), _ModelHooks()
    policy = policies.make_policy("global", config)
    assert policy.begin(scene, hooks).sequence == ["a", "b", "t"]
    first = policy.decide(scene, hooks)
    assert (first.object, first.gone) == ("a", None)  # the first plan: gone is what was removed
    left = scene.without(["a"])
    plan_scene = policies.plan_scene
    monkeypatch.setattr(policies, "plan_scene", lambda *a, **k: PlanResult("global", "t", [], False, "failed", "none"))
    again = policy.replan(left, hooks)
    assert not again.plan.valid and not again.adopted
    kept = policy.decide(left, hooks)
    assert (kept.object, kept.gone) == ("b", None)  # the old plan goes on
    monkeypatch.setattr(policies, "plan_scene", plan_scene)
    # b knocked to the shelf's front corner: nothing stands between the target and the front
    knocked = _shelf(left.get("t"), cyl("b", 0.22, 0.06, r=0.03, h=0.12))
    again = policy.replan(knocked, hooks)
    assert (again.plan.sequence, again.adopted, again.left) == (["t"], True, 1)
    again = policy.decide(knocked, hooks)
    # the new plan's model has nothing gone yet: its hook answered under that state
    assert (again.object, again.gone) == ("t", ())


def test_a_shorter_plan_made_again_is_taken_and_one_as_long_is_not(config):
    """The target behind a and b: after a, the rest of the plan is b, then the target (2). On
    the shelf as it stands the model plans b, the target again (as long: kept, the old plan's
    state goes on); with b pushed off the target's way, the target alone (shorter: taken)."""
    from shelfpick.planning import policies

    scene, hooks = _two_blockers(), _ModelHooks()
    policy = policies.make_policy("global", config)
    policy.begin(scene, hooks)
    assert policy.decide(scene, hooks).object == "a"
    left = scene.without(["a"])
    same = policy.replan(left, hooks, shorter=True)
    assert (same.plan.sequence, same.adopted, same.left) == (["b", "t"], False, 2)
    kept = policy.decide(left, hooks)
    assert (kept.object, kept.gone) == ("b", None)
    # now only the target is left of the plan: nothing can be shorter, and nothing is planned
    assert policy.replan(left.without(["b"]), hooks, shorter=True) is None

    policy = policies.make_policy("global", config)
    policy.begin(scene, hooks)
    policy.decide(scene, hooks)
    knocked = _shelf(left.get("t"), cyl("b", 0.22, 0.06, r=0.03, h=0.12))
    fewer = policy.replan(knocked, hooks, shorter=True)
    assert (fewer.plan.sequence, fewer.adopted, fewer.left) == (["t"], True, 2)
    assert (policy.decide(knocked, hooks).object, policy.queue) == ("t", [])


@settings(max_examples=60)
@given(
    left=st.integers(min_value=1, max_value=6),
    new=st.integers(min_value=1, max_value=8),
    valid=st.booleans(),
    shorter=st.booleans(),
)
def test_the_rest_of_the_plan_is_replaced_exactly_when_the_rule_says(config, left, new, valid, shorter):
    """Whatever plans the search returns: a valid one replaces the rest of the plan, and with
    `shorter` only one removing strictly fewer; what is followed next is the plan that stands.
    So with `shorter` the removals still to come never grow."""
    from shelfpick.planning import policies
    from shelfpick.planning.plan import PlanResult

    old = [f"o{i}" for i in range(left - 1)] + ["t"]
    made = [f"n{i}" for i in range(new - 1)] + ["t"] if valid else []
    with pytest.MonkeyPatch.context() as mp:
        answers = iter([old, made])

        def search(scene, *args, **kwargs):
            seq = next(answers)
            return PlanResult("global", "t", seq, bool(seq), "ok" if seq else "failed")

        mp.setattr(policies, "plan_scene", search)
        policy = policies.make_policy("global", config)
        policy.begin(_two_blockers(), _ModelHooks())
        again = policy.replan(_two_blockers(), _ModelHooks(), shorter=shorter)
    if shorter and left == 1:
        assert again is None and policy.queue == old
        return
    assert again is not None and again.left == left
    assert again.adopted == (valid and (not shorter or new < left))
    assert policy.queue == (made if again.adopted else old)
    if shorter:
        assert len(policy.queue) <= left


# -- in an episode -------------------------------------------------------------------------------


def _two_blockers():
    # the target behind two cylinders side by side: the model's optimum takes both out, a then b
    return _shelf(
        box("t", 0.0, 0.32, 0.05, 0.05, h=0.15),
        cyl("a", -0.05, 0.18, r=0.03, h=0.14),
        cyl("b", 0.05, 0.18, r=0.03, h=0.12),
    )


def _push_b_aside_after_a(monkeypatch):
    """Removing a knocks b out of the target's way (to the shelf's front right corner), as an
    arm brushing a neighbour would, only far enough to change the plan for certain."""
    execute = episode.execute_removal

    def knocking(world, grasp, oid, *args, **kwargs):
        execute(world, grasp, oid, *args, **kwargs)
        if oid == "a":
            body = world.bodies["b"]
            p, orn = pb.getBasePositionAndOrientation(body, physicsClientId=world.client)
            pb.resetBasePositionAndOrientation(body, (0.22, 0.06, p[2]), orn, physicsClientId=world.client)

    monkeypatch.setattr(episode, "execute_removal", knocking)


@pytest.mark.parametrize(
    ("replan", "moved"),
    [
        ({"enabled": True}, ["b"]),
        # b's move within a tolerance this wide: planned again only because of `shorter`
        ({"enabled": True, "shorter": True, "max_shift": 0.5, "max_turn_deg": 90.0}, []),
        ({"enabled": False}, None),
    ],
    ids=["moved", "shorter", "off"],
)
def test_a_plan_once_algorithm_plans_again_when_a_removal_moved_a_neighbour(tmp_path, monkeypatch, replan, moved):
    """With `sim.replan` the plan is made again by the same algorithm on the shelf as it now
    is, the removal done kept: b is out of the way and the target comes next (K = 1). Without
    it, the paper's plan once: b is taken out where it now stands (K = 2)."""
    _push_b_aside_after_a(monkeypatch)
    # the judge holds b to its start, and the test, not the arm, moved it
    cfg = cfg_with(tmp_path, sim={"replan": replan, "judge": {"max_shift": 0.5}})
    r = run_episode(_two_blockers(), "optimal", cfg, seed=0)
    assert r.success, r.cause
    if moved is not None:
        assert [s.object for s in r.steps] == ["a", "t"]
        assert len(r.replans) == 1
        got = r.replans[0]
        assert (got.after, got.moved, got.plan, got.adopted, got.left) == ("a", moved, ["t"], True, 2)
    else:
        assert [s.object for s in r.steps] == ["a", "b", "t"]
        assert r.replans == []


@pytest.mark.parametrize("shorter", [False, True])
def test_where_nothing_moved_the_episode_is_the_same_with_re_planning_on_or_off(tmp_path, shorter):
    """Nothing moved, so nothing is planned again on a move; with `shorter` the plan made again
    after a removes as many (b, then the target) and is not taken, and the episode goes on
    exactly as the one planned once, to the last body's pose."""
    on_cfg = cfg_with(tmp_path, sim={"replan": {"enabled": True, "shorter": shorter}})
    on = run_episode(_two_blockers(), "global", on_cfg, seed=0)
    off = run_episode(_two_blockers(), "global", cfg_with(tmp_path, sim={"replan": {"enabled": False}}), seed=0)
    assert on.success
    if shorter:
        assert on.replans == [episode.ReplanReport("a", [], ["b", "t"], "", adopted=False, left=2)]
    else:
        assert on.replans == []
    assert [(s.object, s.outcome) for s in on.steps] == [(s.object, s.outcome) for s in off.steps]
    assert on.final_positions == off.final_positions
