"""A straight approach whose IK gives out part of the way falls back on the part it reached
(execution/grasping.py, `shortened_approach`), only where every full line failed."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from shelfpick.execution.collision import make_checker, planning, pose_fingers
from shelfpick.execution.feasibility import plan_any_direction
from shelfpick.execution.grasping import shortened_approach
from shelfpick.execution.motion import LineIKError, MotionError, PlanStats, seed_ompl
from shelfpick.execution.world import SimWorld
from shelfpick.planning.model import GraspModel
from shelfpick.scene import SceneObject
from tests.helpers import box, cfg_with, make_scene


def _failed(reached: int, steps: int) -> LineIKError:
    return LineIKError("no IK", [np.zeros(7)] * reached, steps)


@pytest.mark.parametrize(
    "reached, keep",
    [
        (41, 35),  # 40 steps reached, 4.5 steps of margin off
        (31, 25),
        (51, 39),  # reached past the front: kept inside it, half a step at least
        (15, None),  # 14 steps less the margin is shorter than min_approach (12 steps)
    ],
)
def test_the_kept_part_ends_short_of_where_ik_gave_out_and_inside_the_shelf(tmp_path, reached, keep):
    # a line from 0.2 m deep straight out to 0.08 m in front of the shelf: 56 steps of 5 mm
    config = cfg_with(tmp_path, sim={"grasp": {"short_approach_margin": 0.0225, "min_approach": 0.06}})
    world = SimpleNamespace(shelf_front_y=0.0)
    grasp, pre = np.array([0.0, 0.2, 0.1]), np.array([0.0, -0.08, 0.1])
    assert shortened_approach(world, grasp, pre, _failed(reached, 56), config) == keep


def _near_front():
    # N = 13 scene 2807452510's o3, close to the front and to the robot: along every direction
    # it has, the arm runs out of IK before the pinch point leaves the shelf
    o3 = box("o3", 0.0752373, 0.0895868, 0.1008464, 0.0697844, yaw=-1.7795415, h=0.185124)
    return make_scene([o3, box("t", -0.2, 0.3, 0.05, 0.05)], x=(-0.3, 0.3), y=(0.0, 0.4))


def _plan(config, scene, oid):
    seed_ompl(0)
    m = GraspModel(scene, config)
    with SimWorld(scene, config) as w:
        with planning(w):
            grasp = plan_any_direction(w, m, scene.index(oid), m.all, w.arm_q(), config, 0, (), PlanStats())
            pose_fingers(w, grasp.finger_travel)
            checker = make_checker(w, config.sim.motion.collision_margin, ignore={w.bodies[oid]})
            for q in grasp.approach.waypoints + grasp.to_pre.waypoints:
                assert checker.free(q), checker.describe(q)
        pinches = []
        for q in grasp.approach.waypoints:
            w.set_arm(q)
            pinches.append(w.pinch_pose()[0])
        return grasp, np.array(pinches), w.shelf_front_y


def test_a_line_without_ik_to_the_front_is_shortened_inside_the_shelf(tmp_path, config):
    off = cfg_with(tmp_path, sim={"grasp": {"short_approach": False}})
    with pytest.raises(MotionError):  # each full line runs out of IK or meets the shelf top
        _plan(off, _near_front(), "o3")
    grasp, pinches, front = _plan(config, _near_front(), "o3")
    # the approach is collision-free (checked above), runs straight from the pre-grasp inside
    # the shelf to the grasp, and is no shorter than min_approach
    assert grasp.pre_pos[1] > front
    assert np.allclose(pinches[0], grasp.pre_pos, atol=config.sim.motion.ik_position_tol)
    assert np.allclose(pinches[-1], grasp.grasp_pos, atol=config.sim.motion.ik_position_tol)
    assert np.linalg.norm(grasp.grasp_pos - grasp.pre_pos) >= config.sim.grasp.min_approach
    direction = (grasp.grasp_pos - grasp.pre_pos) / np.linalg.norm(grasp.grasp_pos - grasp.pre_pos)
    off_line = [np.linalg.norm(np.cross(p - grasp.pre_pos, direction)) for p in pinches]
    assert max(off_line) < config.sim.motion.ik_position_tol


def test_a_grasp_whose_full_line_exists_is_unchanged(tmp_path, config):
    scene = make_scene([box("t", 0.0, 0.30, 0.05, 0.05, h=0.15)], x=(-0.3, 0.3), y=(0.0, 0.4))
    off = cfg_with(tmp_path, sim={"grasp": {"short_approach": False}})
    on, _, front = _plan(config, scene, "t")
    before, _, _ = _plan(off, scene, "t")
    assert on.pre_pos[1] < front  # the full line, out in front of the shelf
    assert on.phi == before.phi and np.array_equal(on.pre_pos, before.pre_pos)
    for a, b in ((on.approach, before.approach), (on.to_pre, before.to_pre)):
        assert len(a.waypoints) == len(b.waypoints)
        assert all(np.array_equal(p, q) for p, q in zip(a.waypoints, b.waypoints))


def _back_corner():
    # N = 16 scene 788343248 once seven objects are out: the target in the shelf's back right
    # corner, its free directions crossing the whole shelf; on the arm the neighbours leave it
    # (the IK branch their checks choose), the full line meets the top board before the pinch
    # point leaves the shelf
    objects = [
        box("t", 0.1995510, 0.3453946, 0.0640404, 0.0430513, yaw=2.4897906, h=0.1324910),
        box("o3", -0.1931714, 0.0438655, 0.0585975, 0.0554475, yaw=1.9508521, h=0.1415743),
        box("o4", -0.1290506, 0.2887862, 0.0870627, 0.0607589, yaw=-1.4160874, h=0.1100409),
        SceneObject(
            "o5",
            "cup",
            -0.0493667,
            0.2167848,
            0.6420878,
            radius=0.0301283,
            height=0.1165466,
            handle_length=0.0200346,
            handle_width=0.0113523,
        ),
        box("o7", -0.0854557, 0.1449689, 0.0857352, 0.0681829, yaw=2.5101436, h=0.1856968),
        SceneObject(
            "o9",
            "cup",
            -0.1255255,
            0.0712045,
            2.3475636,
            radius=0.0337818,
            height=0.1090935,
            handle_length=0.0248334,
            handle_width=0.0108515,
        ),
        SceneObject("o11", "cylinder", 0.0430170, 0.3502667, 1.1460801, radius=0.0314135, height=0.1090886),
        box("o12", -0.0072824, 0.2890640, 0.0528276, 0.0524831, yaw=-1.3692597, h=0.1562478),
        box("o13", -0.2289337, 0.2247859, 0.0740894, 0.0699605, yaw=2.3779687, h=0.1642814),
    ]
    return make_scene(objects, x=(-0.3, 0.3), y=(0.0, 0.4))


@pytest.mark.parametrize("short", [True, False])
def test_a_line_that_meets_the_shelf_top_keeps_the_part_before_it(tmp_path, short):
    config = cfg_with(tmp_path, sim={"grasp": {"short_approach": short}})
    scene = _back_corner()
    seed_ompl(0)
    m = GraspModel(scene, config)
    with SimWorld(scene, config) as w, planning(w):
        run = lambda: plan_any_direction(w, m, m.target, m.all, w.arm_q(), config, 0, (), PlanStats())  # noqa: E731
        if not short:
            with pytest.raises(MotionError, match="straight segment collides with top"):
                run()
            return
        grasp = run()
        assert grasp.pre_pos[1] > w.shelf_front_y  # the pre-grasp inside the shelf
        pose_fingers(w, grasp.finger_travel)
        checker = make_checker(w, config.sim.motion.collision_margin, ignore={w.bodies["t"]})
        for q in grasp.approach.waypoints + grasp.to_pre.waypoints:
            assert checker.free(q), checker.describe(q)
