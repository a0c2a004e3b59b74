"""The robust planner's grip-width margin (`pipeline.robust.grip_extent_k`), on scenes worked by hand.

The scene: a small cylinder t at the back, behind two boxes side by side. Each box alone
blocks one half of t's sector, so taking either out frees t (t's minimal blocking sets are
{a} and {b}; K* = 1). a is seen 72 mm wide across the face it shows the robot, with an extent
σ of 20 mm on that side (its far side hidden); b is 50 mm wide and known exactly. a's
graspable directions all grip across that face, 72.1 to 74.7 mm: within the 75 mm stroke as
seen, but 0.5 σ wider (82 mm) none is. The plain optimum takes a, the first object by id
whose removal frees t.
"""

from __future__ import annotations

import pytest

from shelfpick.planning.inflate import resized_scene
from shelfpick.planning.margin_plan import plan_with_margin
from shelfpick.planning.model import GraspModel
from shelfpick.scene import PoseSigma
from tests.helpers import box, cfg_with, cyl, make_scene

HIDDEN_SIDE = PoseSigma(0.001, 0.001, 0.01, (0.02, 0.0))  # σ 20 mm on a (along x), b exact
KNOWN = PoseSigma(0.001, 0.001, 0.01)


def _shelf(*more):
    return make_scene(
        [
            cyl("t", 0.0, 0.42),
            box("a", -0.06, 0.30, 0.072, 0.04).moved(pose_sigma=HIDDEN_SIDE),
            box("b", 0.06, 0.30, 0.05, 0.04).moved(pose_sigma=KNOWN),
            *more,
        ]
    )


@pytest.fixture()
def off(tmp_path):
    return cfg_with(tmp_path, pipeline={"robust": {"grip_extent_k": 0.0}})


def test_the_worked_widths(config):
    scene = _shelf()
    assert config.pipeline.robust.grip_extent_k == 0.5
    a = scene.index("a")
    seen = GraspModel(scene, config)
    assert seen.graspable_bins[a]  # 72 mm across: within the stroke as seen
    wide = resized_scene(scene, 0.5)
    assert wide.get("a").size[0] == pytest.approx(0.082) and wide.get("b").size == scene.get("b").size
    assert not GraspModel(wide, config, scene).graspable_bins[a]  # 82 mm: past the stroke everywhere


def test_a_face_that_may_be_past_the_stroke_is_not_planned_when_another_way_costs_no_more(config, off):
    plan, _ = plan_with_margin(_shelf(), off)
    assert plan.valid and plan.sequence == ["a", "t"]  # as seen: a, the first by id
    plan, _ = plan_with_margin(_shelf(), config)
    assert plan.valid and plan.sequence == ["b", "t"]


@pytest.mark.parametrize("option", ["max_extra_removals", "grip_extra_removals"])
def test_the_margin_costs_no_removal_beyond_the_allowed(tmp_path, config, option):
    # c stands in front of b, so the way through b costs two removals against a's one
    scene = _shelf(box("c", 0.06, 0.18, 0.05, 0.04).moved(pose_sigma=KNOWN))
    plan, _ = plan_with_margin(scene, config)
    assert plan.valid and plan.sequence == ["a", "t"]  # K* + 0: the widths as seen
    generous = cfg_with(tmp_path, pipeline={"robust": {option: 1}})
    plan, _ = plan_with_margin(scene, generous)
    assert plan.valid and plan.sequence == ["c", "b", "t"]


def test_grip_removals_are_not_spent_on_clearance(tmp_path):
    # c (σ 10 mm) beside t: grown by 2 σ it blocks t's bins that b's removal frees, by 1 σ not.
    # Allowed two more removals for the grip, the plan through b takes no more than it needs
    # (one, at 1 σ), where taking c out as well would have bought the 2 σ level
    scene = _shelf(cyl("c", 0.13, 0.36).moved(pose_sigma=PoseSigma(0.01, 0.01, 0.0)))
    generous = cfg_with(tmp_path, pipeline={"robust": {"grip_extra_removals": 2}})
    assert plan_with_margin(scene, generous)[0].sequence == ["b", "t"]
    clearance = cfg_with(tmp_path, pipeline={"robust": {"max_extra_removals": 1}})
    assert plan_with_margin(scene, clearance)[0].sequence == ["b", "c", "t"]


def test_with_no_other_way_the_face_as_seen_is_planned(config, off):
    # b is 90 mm square: never graspable, so t comes out only through a
    scene = _shelf()
    scene = make_scene([*(o for o in scene.objects if o.id != "b"), box("b", 0.06, 0.30, 0.09, 0.09)])
    for cfg in (config, off):
        plan, _ = plan_with_margin(scene, cfg)
        assert plan.valid and plan.sequence == ["a", "t"]


def test_extents_known_exactly_leave_the_plan_as_it_was(config, off):
    scene = make_scene([o.moved(pose_sigma=KNOWN) for o in _shelf().objects])
    (plan, k), (as_was, k_was) = plan_with_margin(scene, config), plan_with_margin(scene, off)
    assert (plan.sequence, k) == (as_was.sequence, k_was) == (["a", "t"], 2.0)


@pytest.mark.parametrize("key, value", [("grip_extent_k", -0.5), ("grip_extent_k", 6.0), ("grip_extra_removals", -1)])
def test_a_bad_grip_margin_setting_is_refused_by_name(tmp_path, key, value):
    from shelfpick.errors import ConfigError

    with pytest.raises(ConfigError, match=f"pipeline.robust.{key}"):
        cfg_with(tmp_path, pipeline={"robust": {key: value}})
