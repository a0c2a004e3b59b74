"""The jaw's opening for a perceived object: room for its σ where there is room, less where a
neighbour leaves none (execution/grasping.py, `preshape_levels`)."""

from __future__ import annotations

import numpy as np
import pytest

from shelfpick.execution.feasibility import MotionFeasibility, plan_any_direction
from shelfpick.execution.grasping import preshape_levels, preshape_travel
from shelfpick.execution.motion import PlanStats, seed_ompl
from shelfpick.execution.world import SimWorld
from shelfpick.planning.model import GraspModel
from shelfpick.scene import PoseSigma
from tests.helpers import box, cfg_with, make_scene

SIGMA = PoseSigma(0.01, 0.01, 0.001, (0.0005, 0.0005))


def target():
    # 43 mm across: + the 10 mm grip margin + 2 · 2 σ of 10 mm = the whole 85 mm stroke
    return box("t", 0.083, 0.293, 0.043, 0.089, yaw=0.02).moved(pose_sigma=SIGMA)


def crowded():
    # a box 4.4 cm to the target's right (a digital twin's scene whose retrieval stopped here):
    # a jaw open to its whole stroke leaves neither fingers nor hand room beside it
    return make_scene(
        [target(), box("n", 0.176, 0.303, 0.055, 0.06, yaw=0.2, h=0.18).moved(pose_sigma=SIGMA)],
        x=(-0.3, 0.3),
        y=(0.0, 0.4),
    )


def test_the_levels_go_from_the_whole_allowance_to_none(config):
    assert preshape_levels(target(), config) == [2.0, 1.0, 0.0]
    assert preshape_levels(target().moved(pose_sigma=None), config) == [2.0]
    phi = np.pi / 2
    widest = preshape_travel(target(), phi, config)
    assert widest == pytest.approx(0.0)  # the whole stroke
    assert preshape_travel(target(), phi, config, 0.0) == pytest.approx((0.085 - 0.043 - 0.010) / 2, abs=1e-3)


@pytest.mark.parametrize("fallback, takes", [([0.5, 0.0], True), ([], False)])
def test_a_neighbour_close_by_is_passed_with_the_narrower_opening(tmp_path, fallback, takes):
    # the arm's own σ margin off (the robust policy drops it where it costs the retrieval)
    config = cfg_with(tmp_path, sim={"motion": {"sigma_margin_k": 0.0}}, pipeline={"grasp_sigma_fallback": fallback})
    seed_ompl(0)
    scene = crowded()
    m = GraspModel(scene, config)
    with SimWorld(scene, config) as w:
        why = MotionFeasibility(w, config, 0)(m, m.all, m.target)
    assert (why is None) == takes, why
    if not takes:
        assert "the arm would hit n" in why


def test_with_room_the_jaw_opens_for_the_whole_sigma(config):
    seed_ompl(0)
    scene = make_scene([target()], x=(-0.3, 0.3), y=(0.0, 0.4))
    m = GraspModel(scene, config)
    with SimWorld(scene, config) as w:
        grasp = plan_any_direction(w, m, m.target, m.all, w.arm_q(), config, 0, (), PlanStats())
    assert grasp.finger_travel == pytest.approx(preshape_travel(scene.get("t"), grasp.phi, config))


def test_allowances_the_stroke_caps_alike_are_one_opening_tried_once(config, monkeypatch):
    # 73 mm across: 2 σ and 1 σ both ask for more than the stroke, the grip margin alone not;
    # a checker that refuses every configuration makes every opening fail in turn
    import shelfpick.execution.grasping as grasping
    from shelfpick.execution.motion import MotionError

    wide = box("t", 0.0, 0.3, 0.073, 0.06).moved(pose_sigma=SIGMA)
    tried = []

    class Refusing:
        def __init__(self, world):
            tried.append(round(world.finger_travel(), 4))

        def free(self, q):
            return False

    monkeypatch.setattr(grasping, "make_checker", lambda world, margin, **kw: Refusing(world))
    scene = make_scene([wide], x=(-0.3, 0.3), y=(0.0, 0.4))
    with SimWorld(scene, config) as w, pytest.raises(MotionError, match="no collision-free IK"):
        grasping.plan_grasp(w, wide, -np.pi / 2, w.arm_q(), config, np.random.default_rng(0), PlanStats())
    assert tried == [0.0, round((0.085 - 0.073 - 0.010) / 2, 4)]
