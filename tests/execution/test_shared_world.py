"""`shelfpick sim`'s one hook per episode (execution/worlds.py, `SharedWorld`): its answers
hold for the scene they were found in, and a grasp is planned with the hook's own generators."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from shelfpick.execution.collision import park, planning
from shelfpick.execution.feasibility import AWAY, direction_bin, direction_tries, plan_any_direction, query_rng
from shelfpick.execution.motion import PlanStats, seed_ompl
from shelfpick.execution.world import SimWorld
from shelfpick.execution.worlds import SharedWorld
from shelfpick.planning.model import GraspModel
from shelfpick.planning.policies import Decision, make_policy
from tests.helpers import box, cyl, make_scene


def _scene():
    return make_scene(
        [box("t", 0.0, 0.3, 0.05, 0.05), cyl("a", 0.0, 0.15, r=0.025), cyl("b", 0.15, 0.15, r=0.025)],
        x=(-0.3, 0.3),
        y=(0.0, 0.4),
    )


def test_the_hook_forgets_its_answers_when_the_scene_changed(config):
    scene = _scene()
    with SimWorld(scene, config) as w:
        shared = SharedWorld(w, config, 0)
        present = ["t", "a", "b"]
        belief = shared.sense(present)
        with shared.planning(belief):
            m = GraspModel(belief, config)
            shared.hook(m, m.all, belief.index("b"))
        kept = dict(shared.hook.cache)
        assert kept
        with shared.planning(shared.sense(present)):  # the same scene, looked at again
            assert shared.hook.cache == kept
        # "a" taken out: an online policy's model of what is left has nothing gone, as before
        park(w, [w.bodies["a"]], AWAY, (0, 0, 0, 1))
        with shared.planning(shared.sense(["t", "b"])):
            assert shared.hook.cache == {}


def test_an_online_decision_is_planned_with_the_generators_its_hook_drew_from(config):
    seed_ompl(0)
    scene = _scene()
    policy = make_policy("local", config)
    with SimWorld(scene, config) as w:
        shared = SharedWorld(w, config, 0)
        park(w, [w.bodies["a"]], AWAY, (0, 0, 0, 1))  # taken out before
        present = ["t", "b"]
        belief = shared.sense(present)
        with shared.planning(belief) as hooks:
            m = policy.grasp_model(belief, "t")
            assert shared.hook(m, m.all, belief.index("t")) is None
            (phi,) = shared.hook.verified_angles("t")
            grasp, rng = shared.plan_grasp(
                hooks, Decision("t", feasibility=shared.hook), policy, belief, present, PlanStats()
            )
        # the hook's model is the scene as it stands: nothing gone from it, "a" included
        assert grasp.phi == phi
        assert rng.random() == query_rng(0, "t", []).random() != query_rng(0, "t", ["a"]).random()


def test_a_grasp_planned_again_on_a_target_nudged_a_millionth_is_the_hooks(config):
    # the same direction draws the same IK restarts however little its angle moved with the
    # object: a target turned 1e-6 rad since its hook's answer found the grasp the hook found
    # (keyed by the angle it drew others, and in 1266979667 at N = 16 none was collision-free)
    scene = make_scene([box("t", 0.05, 0.3, 0.05, 0.05, yaw=0.3)], x=(-0.3, 0.3), y=(0.0, 0.4))
    with SimWorld(scene, config, seen=False) as w:
        m = GraspModel(scene, config)
        q = scene.index("t")
        (phi, *_) = direction_tries(m, q, m.all, config)
        turned = tuple(o.moved(x=o.x + 1e-6) if o.id == "t" else o for o in scene.objects)
        nudged = GraspModel(replace(scene, objects=turned), config)
        (phi_nudged, *_) = direction_tries(nudged, q, nudged.all, config)
        assert phi_nudged != phi and direction_bin(nudged, q, phi_nudged) == direction_bin(m, q, phi)
        grasps = []
        for model in (m, nudged):
            seed_ompl(0)
            with planning(w):
                grasps.append(
                    plan_any_direction(
                        w, model, q, model.all, np.array(config.sim.robot.home), config, 0, [], PlanStats()
                    )
                )
        a, b = (g.approach.waypoints[-1] for g in grasps)
        assert np.max(np.abs(np.asarray(a) - np.asarray(b))) < 1e-3
