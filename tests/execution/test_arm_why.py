"""The motion hook says why it refuses, and the planners act on it (a built scene where one
neighbour stops the arm although the planar model sees the target free)."""

from __future__ import annotations

import json
import math

import pytest
from click.testing import CliRunner

from shelfpick.cli.main import cli
from shelfpick.execution.episode import run_episode
from shelfpick.execution.feasibility import MotionFeasibility
from shelfpick.execution.motion import seed_ompl
from shelfpick.execution.world import SimWorld
from shelfpick.planning.feasibility import Refusal
from shelfpick.planning.model import GraspModel
from shelfpick.planning.runner import plan_scene
from shelfpick.scene_io import save_scene
from tests.helpers import box, cfg_with, cyl, make_scene


def neighbour_scene():
    # The target, 7.4 cm across, fits the 7.5 cm grip only within about 1° of straight on: its
    # two graspable bins run straight down to the robot, corridor half-width 0.037 + 0.04.
    # n, a 25 cm tall cylinder 11 cm to its left at the shelf front, is clear of them
    # (11 - 3 > 7.7 cm). With seed 0 the hook's IK restarts find no configuration holding the
    # grasp pose without its elbow or forearm there; n itself can be taken from many
    # directions. (Other seeds find one now and then: this is one search's answer, not a
    # proof that none exists.)
    return make_scene(
        [box("t", 0.0, 0.30, 0.05, 0.074, yaw=-math.pi / 2, h=0.15), cyl("n", -0.11, 0.04, r=0.03, h=0.25)],
        x=(-0.3, 0.3),
        y=(0.0, 0.4),
    )


@pytest.fixture(scope="module")
def bullet(tmp_path_factory):
    """The world in which the arm cannot take the target past n (neighbour_scene)."""
    return cfg_with(tmp_path_factory.mktemp("bullet"), sim={"motion": {"world": "pybullet"}})


def test_the_hook_names_the_neighbour_that_stops_the_arm(bullet):
    config = bullet
    seed_ompl(0)
    scene = neighbour_scene()
    m = GraspModel(scene, config)
    assert m.graspable(m.target, m.all)  # the model sees the target free
    with SimWorld(scene, config) as w:
        hook = MotionFeasibility(w, config, 0)
        why = hook(m, m.all, m.target)
        assert isinstance(why, Refusal) and why.blockers == ("n",) and not why.unreachable, why
        assert "the arm would hit n" in why
        assert hook(m, m.all, m.target) is why  # asked again: the same answer, not planned again
        assert hook(m, m.all & ~(1 << 1), m.target) is None  # with n gone the arm gets through


@pytest.mark.parametrize("algo", ["local", "optimal"])
def test_the_planners_take_that_neighbour_out_first(bullet, algo):
    config = bullet
    seed_ompl(0)
    with SimWorld(neighbour_scene(), config) as w:
        r = plan_scene(neighbour_scene(), algo, config, feasible=MotionFeasibility(w, config, 0))
    assert r.valid and r.sequence == ["n", "t"] and r.for_arm == ["n"], r.reason


def test_local_takes_it_out_in_physics(bullet):
    config = bullet
    r = run_episode(neighbour_scene(), "local", config, seed=0)
    assert r.success and r.removed == ["n"], r.cause


def test_an_arm_that_cannot_reach_says_so(config):
    seed_ompl(0)
    far = make_scene([box("t", 0.0, 0.30, 0.05, 0.05, h=0.15)], base=(0.0, -1.6), x=(-0.3, 0.3), y=(0.0, 0.4))
    m = GraspModel(far, config)
    with SimWorld(far, config) as w:
        why = MotionFeasibility(w, config, 0)(m, m.all, m.target)
    assert isinstance(why, Refusal) and why.unreachable and why.blockers == ()


def test_plan_json_says_which_removals_were_for_the_arm(tmp_path):
    path = tmp_path / "s.json"
    save_scene(neighbour_scene(), path)
    (tmp_path / "bullet.yaml").write_text("sim: {motion: {world: pybullet}}\n")
    motion = ["plan", str(path), "--algo", "local", "--motion", "--json", "--config", str(tmp_path / "bullet.yaml")]
    res = CliRunner().invoke(cli, motion)
    d = json.loads(res.stdout)
    assert res.exit_code == 0 and d["sequence"] == ["n", "t"] and d["for_arm"] == ["n"]
    plain = json.loads(CliRunner().invoke(cli, ["plan", str(path), "--json"]).stdout)
    assert plain["sequence"] == ["t"] and plain["for_arm"] == []
