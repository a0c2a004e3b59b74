"""A box whose fingertips meet a neighbour at the grasp pose is tried with the pads a little
shallower (execution/grasping.py, `shallow_fits`; execution/feasibility.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shelfpick.execution.feasibility import MotionFeasibility
from shelfpick.execution.grasping import grasp_position, shallow_fits
from shelfpick.execution.motion import seed_ompl
from shelfpick.execution.world import SimWorld
from shelfpick.planning.model import GraspModel
from tests.helpers import box, cfg_with, cup, cyl, make_scene


def test_only_a_box_deep_enough_for_both_pads_is_tried_shallower(config):
    # along φ = 0 a box's depth is its first side: pads 37.5 mm long, their centre 18.75 mm
    # back from the centre line at full depth, 23.75 mm at 5 mm shallower; so the near pad end
    # stands 42.5 mm back, inside a box 85 mm deep or more
    assert config.sim.grasp.shallow_backoff == pytest.approx(0.005)
    assert shallow_fits(box("b", 0.0, 0.3, 0.113, 0.03), 0.0, config)
    assert shallow_fits(box("b", 0.0, 0.3, 0.086, 0.03), 0.0, config)
    assert not shallow_fits(box("b", 0.0, 0.3, 0.084, 0.03), 0.0, config)
    assert not shallow_fits(cyl("c", 0.0, 0.3, r=0.05), 0.0, config)
    full = grasp_position(box("b", 0.0, 0.3, 0.113, 0.03), 0.0, config)
    shallow = grasp_position(box("b", 0.0, 0.3, 0.113, 0.03), 0.0, config, 0.005)
    assert shallow - full == pytest.approx([0.005, 0.0, 0.0])


def test_off_by_config(tmp_path):
    config = cfg_with(tmp_path, sim={"grasp": {"shallow_backoff": 0.0}})
    assert not shallow_fits(box("b", 0.0, 0.3, 0.113, 0.03), 0.0, config)


def thin_box_and_cup():
    # a long thin box gripped across its 30 mm side from the lower right, a cup close behind
    # its far half (a generated N = 13 scene where each of the two stopped the other)
    return make_scene(
        [
            box("t", -0.0429, 0.2076, 0.1131, 0.0302, yaw=2.3129, h=0.1526),
            cup("c", -0.0186, 0.2622, yaw=0.8721, r=0.0300),
        ],
        x=(-0.3, 0.3),
        y=(0.0, 0.4),
    )


@pytest.mark.parametrize("backoff", [0.005, 0.0])
def test_the_shallower_pads_pass_the_cup_the_fingertips_met(tmp_path, backoff):
    config = cfg_with(tmp_path, sim={"grasp": {"shallow_backoff": backoff}})
    seed_ompl(0)
    scene = thin_box_and_cup()
    m = GraspModel(scene, config)
    with SimWorld(scene, config) as w:
        hook = MotionFeasibility(w, config, 0)
        why = hook(m, m.all, m.target)
        if backoff:
            assert why is None
            (grasp,) = hook.motions.values()
            t = scene.get("t")
            back = float(np.hypot(grasp.grasp_pos[0] - t.x, grasp.grasp_pos[1] - t.y))
            assert back == pytest.approx(config.sim.grasp.pad_half_length + backoff, abs=1e-9)
            assert math.degrees(grasp.phi) == pytest.approx(-54.7, abs=0.1)
        else:
            assert why is not None and "the arm would hit c" in why, why
