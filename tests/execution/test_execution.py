"""The simulated robot: the 2F-85 model, collision checking, and whole retrievals in physics."""

from __future__ import annotations

import json
import math

import numpy as np
import pybullet as pb
import pytest
from click.testing import CliRunner

from shelfpick.cli.main import cli
from shelfpick.execution.collision import CollisionChecker, make_checker, preserved
from shelfpick.execution.episode import run_episode
from shelfpick.execution.ik import rotation_vector, solve_ik
from shelfpick.execution.motion import PlanStats, cartesian_line, horizontal_grasp, seed_ompl
from shelfpick.execution.removal import go_home
from shelfpick.execution.world import SimWorld
from shelfpick.scene_io import save_scene
from tests.helpers import box, cfg_with, cyl, make_scene

seed_ompl(0)


def small_scene():
    # the target behind two cylinders that stand in its way; both can be taken out frontally
    return make_scene(
        [
            box("t", 0.0, 0.30, 0.05, 0.05, h=0.15),
            cyl("a", 0.0, 0.12, r=0.03, h=0.14),
            cyl("b", 0.1, 0.2, r=0.025, h=0.12),
        ],
        x=(-0.3, 0.3),
        y=(0.0, 0.4),
    )


@pytest.fixture(scope="module")
def world(config):
    with SimWorld(small_scene(), config) as w:
        yield w


def _joint(world, name):
    c = world.client
    for j in range(pb.getNumJoints(world.robot.body, physicsClientId=c)):
        info = pb.getJointInfo(world.robot.body, j, physicsClientId=c)
        if info[1].decode() == name:
            return info
    raise KeyError(name)


def _link_pos(world, link):
    return np.array(
        pb.getLinkState(world.robot.body, link, computeForwardKinematics=True, physicsClientId=world.client)[4]
    )


def test_gripper_joint_limits_and_stroke(world):
    for name in ("robotiq_left_finger_joint", "robotiq_right_finger_joint"):
        info = _joint(world, name)
        assert info[2] == pb.JOINT_PRISMATIC and (info[8], info[9]) == (0.0, 0.0425)
    left, right = world.robot.pads
    for travel, gap in ((0.0, 0.085), (0.0425, 0.0)):
        world.set_fingers(travel)
        # inner pad faces: pad centre minus half its 4 mm thickness on each side
        d = np.linalg.norm(_link_pos(world, left) - _link_pos(world, right)) - 0.004
        assert d == pytest.approx(gap, abs=1e-6)
    world.set_fingers(0.0)


def test_flange_to_pinch_and_pads(world):
    flange = _joint(world, "robotiq_mount_joint")[16]  # link8 index via its parent
    link8 = [
        j
        for j in range(pb.getNumJoints(world.robot.body, physicsClientId=world.client))
        if pb.getJointInfo(world.robot.body, j, physicsClientId=world.client)[12].decode() == "panda_link8"
    ][0]
    assert flange == link8
    assert np.linalg.norm(_link_pos(world, world.robot.pinch) - _link_pos(world, link8)) == pytest.approx(
        0.156, abs=1e-6
    )
    for pad in world.robot.pads:
        dims = pb.getCollisionShapeData(world.robot.body, pad, physicsClientId=world.client)[0][3]
        assert sorted(np.round(dims, 4)) == [0.004, 0.022, 0.0375]


def test_open_outer_width(world):
    world.set_fingers(0.0)
    c, body = world.client, world.robot.body
    ps = pb.getLinkState(body, world.robot.pinch, computeForwardKinematics=True, physicsClientId=c)
    inv = pb.invertTransform(ps[4], ps[5])
    outer = []
    for link in world.robot.finger_links[:2]:
        st = pb.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=c)
        shape = pb.getCollisionShapeData(body, link, physicsClientId=c)[0]
        centre, _ = pb.multiplyTransforms(st[0], st[1], shape[5], shape[6])
        local, _ = pb.multiplyTransforms(*inv, centre, (0, 0, 0, 1))
        outer.append(abs(local[0]) + shape[3][0] / 2)  # x is the closing axis of the gripper frame
    assert sum(outer) == pytest.approx(0.1486, abs=1e-4)


def test_loads_without_self_collision_at_home(world, config):
    world.set_arm(config.sim.robot.home)
    pb.performCollisionDetection(physicsClientId=world.client)
    self_hits = [
        p
        for p in pb.getContactPoints(bodyA=world.robot.body, bodyB=world.robot.body, physicsClientId=world.client)
        if p[8] < 0
    ]
    assert self_hits == []
    assert CollisionChecker(world, config.sim.motion.collision_margin).free(config.sim.robot.home)


def test_collision_checker_catches_the_board(world, config):
    rng = np.random.default_rng(0)
    # a horizontal grasp pose with the pinch point 1 cm above the board: the wrist hangs lower
    q = solve_ik(
        world,
        (0.0, 0.05, 0.01),
        horizontal_grasp(-math.pi / 2),
        config.sim.motion,
        rng,
        seeds=[np.array(config.sim.robot.home)],
    )
    assert q is not None
    checker = CollisionChecker(world, config.sim.motion.collision_margin)
    hits = {world.name_of(b) for b, _, _ in checker.collisions(q)}
    assert "board" in hits and not checker.free(q)
    # outside the joint limits is never free
    assert not checker.free(np.array(world.robot.upper) + 0.1)


def test_a_held_object_may_touch_the_hand_but_not_the_arm(world, config):
    # an N = 8 noise episode (500020326) swung a 17 cm box through the arm's base on the way to
    # the tub: the hold gave way and the box fell beside the robot
    from shelfpick.execution.collision import Held

    home = config.sim.robot.home
    body = world.bodies["a"]
    with preserved(world):
        world.set_arm(home)
        pinch, orn = world.pinch_pose()
        inv_p, inv_o = pb.invertTransform(pinch, orn)
        # between the open pads, its centre on the pinch point: touching the hand is allowed
        world.set_fingers(0.0)
        between = CollisionChecker(
            world, config.sim.motion.collision_margin, held=Held("a", body, (0, 0, 0), (0, 0, 0, 1))
        )
        assert between.free(home)
        # the same hold, the object where the arm's second link is
        link = world.robot.arm[1]
        at = pb.getLinkState(world.robot.body, link, physicsClientId=world.client)[0]
        rel_p, rel_o = pb.multiplyTransforms(inv_p, inv_o, at, (0, 0, 0, 1))
        through = CollisionChecker(world, config.sim.motion.collision_margin, held=Held("a", body, rel_p, rel_o))
        hits = through.collisions(home)
        assert (body, link) in {(b, lk) for b, lk, _ in hits} and not through.free(home)


def test_the_way_to_the_pre_grasp_pose_keeps_the_fingers_off_the_object(config):
    # N = 10 scene 665535831: the free-space path to o2's pre-grasp pose swept a finger through
    # o2 (the approach's checker lets the fingers touch the object to be grasped) and knocked
    # it 10 cm away before the approach began: "grasp missed"
    from shelfpick.datasets.generator import generate_scene

    scene = generate_scene(10, 665535831, config)
    r = run_episode(scene, "optimal", config, seed=665535831)
    assert r.success, r.cause
    assert r.removed[0] == "o2"


def test_arm_keeps_k_sigma_from_a_perceived_object(config):
    """In a world built from a perceived scene the arm keeps sigma_margin_k·pose_sigma from each
    object (not only the 1 mm margin): measured distance D from the open hand to a cylinder
    beside it, the pose is free when k·σ is 2 mm less than D and not when it is 2 mm more.
    Bullet reports no contact between bodies whose bounding boxes do not overlap, so this
    needs a distance query; a contact-based margin would pass both."""
    from shelfpick.scene import PoseSigma

    def scene(sigma):
        n = cyl("n", 0.10, 0.12, r=0.02, h=0.14)
        if sigma is not None:
            n = n.moved(pose_sigma=PoseSigma(sigma, sigma, 0.0))
        return make_scene([box("t", 0.0, 0.30, 0.05, 0.05, h=0.15), n], x=(-0.3, 0.3), y=(0.0, 0.4))

    k, margin = config.sim.motion.sigma_margin_k, config.sim.motion.collision_margin
    with SimWorld(scene(None), config) as w:
        q = solve_ik(
            w,
            (0.0, 0.12, 0.07),
            horizontal_grasp(-math.pi / 2),
            config.sim.motion,
            np.random.default_rng(0),
            seeds=[np.array(config.sim.robot.home)],
        )
        assert q is not None
        w.set_arm(q)
        d = min(pt[8] for pt in pb.getClosestPoints(w.robot.body, w.bodies["n"], 0.05, physicsClientId=w.client))
        assert margin + 0.002 < d < config.sim.motion.sigma_margin_cap - 0.002
        assert CollisionChecker(w, margin).free(q)
    for extra, free in ((-0.002, True), (0.002, False)):
        with SimWorld(scene((d + extra) / k), config) as w:
            checker = CollisionChecker(w, margin)
            assert checker.free(q) is free
            if not free:
                assert checker.describe(q) == "n"
                # robust's fallback when the margin leaves no plan: the same world without it
                w.sigma_margin_k = 0.0
                assert CollisionChecker(w, margin).free(q)


def test_three_object_retrieval(config):
    r = run_episode(small_scene(), "optimal", config, seed=0)
    assert r.success, r.cause
    assert r.removed and r.steps[-1].object == "t" and r.steps[-1].outcome == "retrieved"
    x0, x1, y0, y1 = r.tub_inner
    for oid in r.removed:
        x, y, _ = r.final_positions[oid]
        assert x0 <= x <= x1 and y0 <= y <= y1, oid  # every transfer let go inside the tub
    assert r.final_positions["t"][1] < 0.0  # the target is out of the shelf
    assert r.motion_time_s > 0 and r.sim_time_s > 0


def test_a_perceived_scene_file_is_retrieved(config):
    """A scene file from perception carries pose_sigma: the σ margin must not count the object
    in the hand against itself when it is lifted and pulled out."""
    from shelfpick.scene import PoseSigma

    sigma = PoseSigma(0.002, 0.002, 0.0)
    scene = make_scene([box("t", 0.0, 0.30, 0.05, 0.05, h=0.15).moved(pose_sigma=sigma)], x=(-0.3, 0.3), y=(0.0, 0.4))
    r = run_episode(scene, "optimal", config, seed=0)
    assert r.success, r.cause


_EPISODE_IN_A_PROCESS = """
import json, sys
from shelfpick.config import load_config
from shelfpick.datasets.generator import generate_scene
from shelfpick.execution.episode import run_episode
c = load_config()
r = run_episode(generate_scene(6, 4, c), "optimal", c, seed=4)
print(json.dumps({"success": r.success, "removed": r.removed, "final": r.final_positions}, sort_keys=True))
"""


def test_episode_does_not_depend_on_the_process_hash_seed():
    """The same seed gives the same episode in any process. Python randomises string hashing
    per process, so iterating a set of object ids (the hook used to park removed objects in
    that order) moved bodies in a per-process order; Bullet's contact order, and with it the
    physics of every later removal, followed. This scene (three removals) exposed it."""
    import os
    import subprocess
    import sys

    def run(hash_seed):
        env = {**os.environ, "PYTHONHASHSEED": str(hash_seed)}
        res = subprocess.run(
            [sys.executable, "-c", _EPISODE_IN_A_PROCESS], capture_output=True, text=True, env=env, check=True
        )
        return json.loads(res.stdout.strip().splitlines()[-1])

    first, second = run(1), run(2)
    assert len(first["removed"]) >= 2
    assert first == second


def test_target_out_of_reach_fails_with_the_reason(config):
    # the target alone on the shelf, but the robot stands 1.6 m in front of it
    far = make_scene([box("t", 0.0, 0.30, 0.05, 0.05, h=0.15)], base=(0.0, -1.6), x=(-0.3, 0.3), y=(0.0, 0.4))
    r = run_episode(far, "optimal", config, seed=0)
    assert not r.success and r.steps == []
    # beyond the arm-reach map: infeasible before any motion is planned
    assert r.cause.startswith("no plan:") and "the arm cannot reach the target" in r.cause, r.cause


def test_cli_sim_json_and_gif(tmp_path, config):
    path = tmp_path / "s.json"
    save_scene(
        make_scene(
            [box("t", 0.0, 0.25, 0.05, 0.05, h=0.15), cyl("a", 0.0, 0.1, r=0.03, h=0.14)], x=(-0.3, 0.3), y=(0.0, 0.4)
        ),
        path,
    )
    gif = tmp_path / "ep.gif"
    res = CliRunner().invoke(cli, ["sim", str(path), "--algo", "local", "--json", "--gif", str(gif)])
    d = json.loads(res.stdout)
    assert res.exit_code == (0 if d["success"] else 3)
    assert d["success"], d["cause"]
    assert d["K"] == 1 and [s["object"] for s in d["steps"]] == ["a", "t"]
    assert {"planning_time_s", "motion_time_s", "sim_time_s", "wall_time_s", "outcome"} <= set(d["steps"][0])
    assert gif.read_bytes()[:6] == b"GIF89a"


def test_plan_with_motion_reports_motion_time(tmp_path):
    path = tmp_path / "s.json"
    save_scene(small_scene(), path)
    res = CliRunner().invoke(cli, ["plan", str(path), "--motion", "--json"])
    d = json.loads(res.stdout)
    assert res.exit_code == 0 and d["valid"]
    assert d["motion_time_s"] > 0 and d["tree_search_time_s"] >= 0
    assert d["planning_time_s"] == pytest.approx(d["motion_time_s"] + d["tree_search_time_s"])


def test_cli_sim_bad_input(tmp_path, monkeypatch):
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    res = CliRunner().invoke(cli, ["sim", str(bad)])
    assert res.exit_code == 2 and "schema: missing" in res.stderr
    monkeypatch.delenv("DISPLAY", raising=False)
    path = tmp_path / "s.json"
    save_scene(small_scene(), path)
    res = CliRunner().invoke(cli, ["sim", str(path), "--gui"])
    assert res.exit_code == 2 and "DISPLAY" in res.stderr


def test_bench_sim_small(tmp_path):
    out = tmp_path / "bench"
    res = CliRunner().invoke(
        cli, ["bench", "sim", "--n", "3", "--instances", "1", "--algo", "optimal", "--workers", "1", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    data = json.loads((out / "results.json").read_text())
    assert len(data["rows"]) == 1 and data["rows"][0]["n"] == 3
    assert "| optimal | 3 |" in res.stdout
    assert (out / "success_vs_n.png").stat().st_size > 1000


def test_bench_retrieve_times_each_episode_against_the_target(tmp_path):
    out = tmp_path / "bench"
    args = ["bench", "retrieve", "--n", "3", "--seeds", "0", "--perception", "noise", "--out", str(out)]
    res = CliRunner().invoke(cli, args + ["--target", "1e-6"])
    assert res.exit_code == 0, res.output
    data = json.loads((out / "results.json").read_text())
    (row,) = data["rows"]
    assert row["scene_seed"] == 0 and row["success"] and row["within_target"] is False
    assert data["summary"][0]["within_target"] == 0 and "0 of 1 within 1e-06 s" in res.stdout
    assert (out / "wall_per_episode.png").stat().st_size > 1000
    # the same episode as `scene generate --n 3 --seed 0` then `retrieve --perception noise`
    scene = tmp_path / "s.json"
    assert CliRunner().invoke(cli, ["scene", "generate", "--n", "3", "--seed", "0", "--out", str(scene)]).exit_code == 0
    by_hand = CliRunner().invoke(cli, ["retrieve", str(scene), "--perception", "noise", "--json"])
    assert json.loads(by_hand.stdout.strip().splitlines()[-1])["K"] == row["K"]
    # a generous target passes it
    res = CliRunner().invoke(cli, args + ["--target", "1e6", "--force"])
    assert json.loads((out / "results.json").read_text())["rows"][0]["within_target"] is True


def _line_clearance(t, phi, other, half_width):
    """How far `other`'s disc stays outside the corridor of half-width `half_width` from t along phi."""
    u = np.array([math.cos(phi), math.sin(phi)])
    rel = np.array(other.position) - np.array(t.position)
    return abs(u[0] * rel[1] - u[1] * rel[0]) - other.radius - half_width


@pytest.mark.parametrize("sigma, margin", [(None, 0.01), (0.01, 0.01)])
def test_direction_tries_keep_a_margin_first(tmp_path, sigma, margin):
    from shelfpick.execution.feasibility import direction_tries
    from shelfpick.planning.model import GraspModel
    from shelfpick.scene import PoseSigma

    # worked by hand: the frontal corridor of t (half-width 0.03 + 0.035 finger + 0.005 safety
    # = 0.07) passes a (r 0.02 at x 0.095) with 5 mm to spare: free, but closer than the margin
    a = cyl("a", 0.095, 0.15, r=0.02)
    if sigma is not None:
        a = a.moved(pose_sigma=PoseSigma(sigma, sigma, 0.0))
    t = cyl("t", 0.0, 0.30, r=0.03)
    scene = make_scene([t, a], x=(-0.3, 0.3), y=(0.0, 0.4))
    cfg = cfg_with(tmp_path, sim={"grasp": {"direction_margin": margin}})
    model = GraspModel(scene, cfg)
    q = scene.index("t")
    tries = direction_tries(model, q, model.all, cfg)
    want = max(margin, cfg.pipeline.grasp_sigma_k * (sigma or 0.0))
    assert _line_clearance(t, tries[0], a, 0.07) >= want - 1e-9
    assert len(tries) == cfg.sim.motion.max_directions
    # with no margin the most frontal bin comes first, 0.5° off the robot direction
    flat = cfg_with(tmp_path, sim={"grasp": {"direction_margin": 0.0}}, pipeline={"grasp_sigma_k": 0.0})
    first = direction_tries(GraspModel(scene, flat), q, model.all, flat)[0]
    assert abs(first + math.pi / 2) == pytest.approx(math.radians(0.5))
    assert 0 < _line_clearance(t, first, a, 0.07) < want


def test_direction_tries_span_a_sector_wider_than_the_budget(config):
    """A target alone before the shelf's front: its free sector is tens of bins wide, and the
    ten tries reach from one end of it to the other at (almost) even steps in angle, rather than
    ten neighbouring bins a degree apart that put the arm in nearly one pose."""
    from shelfpick.execution.feasibility import direction_tries, free_bins
    from shelfpick.planning.model import GraspModel

    scene = make_scene([cyl("t", 0.0, 0.10, r=0.03)], x=(-0.3, 0.3), y=(0.0, 0.4))
    model = GraspModel(scene, config)
    q = scene.index("t")
    free = sorted(float(model.phi[q, k]) for k in free_bins(model, q, model.all))
    budget = config.sim.motion.max_directions
    assert len(free) > 2 * budget and free[0] < -math.pi / 2 < free[-1]  # both sides of the front
    tries = direction_tries(model, q, model.all, config)
    assert len(tries) == budget and set(tries) <= set(free)
    # the most frontal first, as with fewer free bins than the budget; the other nine from one
    # end to the other, at most ceil((len - 2) / 8) bins apart
    assert abs(tries[0] + math.pi / 2) == min(abs(phi + math.pi / 2) for phi in free)
    at = sorted(free.index(phi) for phi in tries)
    assert at[0] == 0 and at[-1] == len(free) - 1
    assert np.diff(at).max() <= -(-(len(free) - 2) // (budget - 2))


@pytest.mark.parametrize(
    "yaw_deg, phi_deg, turn_deg",
    [
        (0.0, -80.0, 10.0),
        (0.0, -90.0, 0.0),
        (0.0, -100.0, -10.0),
        (30.0, -90.0, -30.0),
        (44.0, -90.0, 46.0 - 90.0),
    ],
)
def test_closing_pads_turn_a_box_square_by_hand(yaw_deg, phi_deg, turn_deg):
    from shelfpick.execution.squaring import squaring_turn

    b = box("b", 0.0, 0.3, 0.06, 0.06, yaw=math.radians(yaw_deg))
    assert math.degrees(squaring_turn(b, math.radians(phi_deg))) == pytest.approx(turn_deg)
    assert squaring_turn(cyl("c", 0.0, 0.3), math.radians(phi_deg)) == 0.0


def _squaring_scene():
    """Worked by hand: t, a 6 cm square box at (0, 0.30), yaw 0; c (r 2 cm) stands right above
    t's back right corner, 6 mm from it, at (0.03, 0.356). Pads closing across φ = -80° turn t
    by +10°: in t's frame c's centre moves to (0.0393, 0.0499), 2.0 mm from the turned box.
    Across φ = -100° they turn it by -10°, and c ends at (0.0198, 0.0604), 10.4 mm away."""
    return make_scene([box("t", 0.0, 0.30, 0.06, 0.06), cyl("c", 0.03, 0.356, r=0.02)], x=(-0.3, 0.3), y=(0.0, 0.4))


def test_a_turn_that_sweeps_a_neighbour_is_tried_last(config):
    from shelfpick.execution.feasibility import direction_tries, free_bins
    from shelfpick.execution.squaring import turns_into_neighbour
    from shelfpick.planning.model import GraspModel

    model = GraspModel(_squaring_scene(), config)
    q = model.ids.index("t")
    assert config.sim.grasp.squaring_clearance == 0.005
    assert turns_into_neighbour(model, q, model.all, math.radians(-80.0), config)
    assert not turns_into_neighbour(model, q, model.all, math.radians(-100.0), config)
    assert not turns_into_neighbour(model, q, model.all, math.radians(-90.0), config)  # no turn
    assert not turns_into_neighbour(model, q, 1 << q, math.radians(-80.0), config)  # c gone
    # c stands behind t, outside every corridor: the margin cannot tell the bins apart, the turn can
    # apart: the free bins are -97.5° to -82.5°, 6 of them on the sweeping side from -87.5°; by
    # frontal order alone the 10 tries would include 5 of those, now they are left to the end
    free = [float(model.phi[q, k]) for k in free_bins(model, q, model.all)]
    sweeping = [phi for phi in free if turns_into_neighbour(model, q, model.all, phi, config)]
    assert len(sweeping) == 6 and max(sweeping) == pytest.approx(math.radians(-82.5))
    tries = direction_tries(model, q, model.all, config)
    assert len(tries) == config.sim.motion.max_directions == len(free) - len(sweeping)
    assert not set(tries) & set(sweeping)


def test_rrt_paths_repeat_for_a_seed_whatever_ran_before(world, config):
    """An episode's motions depend on its seed only, not on what the process planned before it
    (a pool worker runs many episodes): OMPL is re-seeded per query from (seed, query index)."""
    from shelfpick.execution.motion import PlanStats, rrt_connect

    motion = config.sim.motion
    checker = CollisionChecker(world, motion.collision_margin)
    home = np.array(config.sim.robot.home)
    # from home to a pinch point low in the shelf's far left corner, behind cylinder 'a' and beside 'b'
    goal = solve_ik(
        world,
        (-0.2, 0.25, 0.09),
        horizontal_grasp(-math.pi / 2),
        motion,
        np.random.default_rng(1),
        seeds=[home],
        accept=checker.free,
    )
    assert goal is not None and not checker.free_segment(home, goal, motion.segment_check_step)

    def path(seed):
        seed_ompl(seed)
        return np.array(rrt_connect(world, checker, home, goal, motion, PlanStats()).waypoints)

    first = path(3)
    path(4)  # something else planned in between
    again = path(3)
    other = path(4)
    assert first.shape == again.shape and np.array_equal(first, again)
    assert first.shape != other.shape or not np.array_equal(first, other)
    for a, b in zip(first[:-1], first[1:]):
        assert checker.free_segment(a, b, motion.segment_check_step)


@pytest.mark.parametrize(
    "gap, margin, brush",
    [
        (0.0005, -0.0005, False),
        (0.0005, 0.0, False),
        (0.0, -0.0005, False),
        (0.0005, 0.001, False),
        (0.0005, 0.001, True),
    ],
)
def test_pullout_slides_past_a_neighbour_a_hair_away(tmp_path, gap, margin, brush):
    """A cylinder stands `gap` behind the target: outside every approach corridor (those start
    at the target's centre), but closer than the arm's 1 mm collision margin. Lifting the target
    out keeps that gap (or, touching, Bullet's resting overlap); the default pull-out margin
    (-0.5 mm) and 0 let it go, a 1 mm one refuses, unless the pull-out may brush
    (`pullout_brush`, the default): then the held object's contacts are physics' to judge, and
    the cylinder stays where it stood."""
    scene = make_scene(
        [box("t", 0.0, 0.25, 0.05, 0.05, h=0.15), cyl("b", 0.0, 0.25 + 0.025 + 0.03 + gap, r=0.03, h=0.12)],
        x=(-0.3, 0.3),
        y=(0.0, 0.4),
    )
    config = cfg_with(tmp_path, sim={"grasp": {"pullout_margin": margin, "pullout_brush": brush}})
    r = run_episode(scene, "optimal", config, seed=0)
    if margin <= 0.0 or brush:
        assert r.success, r.cause
        assert (
            r.removed == [] and np.hypot(*(np.array(r.final_positions["b"][:2]) - (0.0, 0.3055 + gap - 0.0005))) < 0.002
        )
    else:
        assert not r.success and r.cause.startswith("t: cannot pull it out: straight segment collides with b")


def test_pull_out_falls_back_on_the_planned_way_out_only_where_it_is_free():
    from types import SimpleNamespace

    from shelfpick.execution.motion import JointPath
    from shelfpick.execution.removal import planned_way_out

    lift = JointPath([np.zeros(7), np.full(7, 0.01)], "line")
    back = JointPath([np.full(7, 0.01), np.full(7, 0.02), np.full(7, 0.03)], "line")
    grasp = SimpleNamespace(lift=lift, back=back)
    free_everywhere = SimpleNamespace(free=lambda q: True)
    got_lift, got_back = planned_way_out(grasp, free_everywhere)
    # from the first waypoint above the planned grasp configuration on: the arm is not there
    assert got_back == back and [q.tolist() for q in got_lift.waypoints] == [np.full(7, 0.01).tolist()]
    # the planned grasp configuration itself may touch (the held object a hair in the board)
    assert planned_way_out(grasp, SimpleNamespace(free=lambda q: bool(np.any(q != 0)))) is not None
    # one waypoint where the held object (or the arm) would meet something here: not taken
    blocked = SimpleNamespace(free=lambda q: not np.allclose(q, 0.02))
    assert planned_way_out(grasp, blocked) is None
    # a grasp planned without them (older callers) has nothing to fall back on
    assert planned_way_out(SimpleNamespace(lift=None, back=back), free_everywhere) is None


def test_a_step_leaves_a_joint_at_its_limit_out_instead_of_stalling():
    """x moves with joints 0 and 1 alike; joint 0 stands at its upper limit. Clipping the plain
    least-squares step would move each by half and reach half-way; leaving joint 0 out of the
    solve moves joint 1 by the whole 1 cm."""
    from shelfpick.execution.line_newton import bounded_step

    jac = np.zeros((6, 7))
    jac[0, 0] = jac[0, 1] = 1.0
    for row in range(1, 6):
        jac[row, row + 1] = 1.0  # the other rows have joints of their own
    lower, upper = np.full(7, -1.0), np.full(7, 1.0)
    q = np.zeros(7)
    q[0] = 1.0
    err = np.zeros(6)
    err[0] = 0.01
    step = bounded_step(q, jac, err, 1e-12 * np.eye(6), lower, upper)
    assert step[0] == 1.0
    assert step[1] == pytest.approx(0.01, abs=1e-9)
    assert np.allclose(step[2:], 0.0, atol=1e-9)
    assert (jac @ (step - q))[0] == pytest.approx(0.01, abs=1e-9)


def test_newton_steps_keep_the_pinch_on_a_straight_line(world, config):
    """Every waypoint of a 25 cm approach lies on the line, square to the tool orientation, within
    the line step's tolerances, and the arm moves continuously; the full IK solve (line steps
    off) finds the same line to within a few hundredths of a radian per joint."""
    motion = config.sim.motion
    orn = horizontal_grasp(-math.pi / 2)
    start = np.array([0.0, 0.20, 0.08])
    end = start + np.array([0.0, -0.25, 0.0])
    q0 = solve_ik(world, start, orn, motion, np.random.default_rng(0), seeds=[np.array(config.sim.robot.home)])
    assert q0 is not None

    class Anywhere:  # the kinematics alone: the line may pass through the test shelf's objects
        def free(self, q):
            return True

    checker = Anywhere()
    with preserved(world):
        path = cartesian_line(world, checker, q0, start, end, orn, motion, PlanStats())
        full = cartesian_line(
            world, checker, q0, start, end, orn, motion.model_copy(update={"line_ik_iterations": 0}), PlanStats()
        )
        steps = len(path.waypoints) - 1
        for k, q in enumerate(path.waypoints[1:], start=1):
            world.set_arm(q)
            p, o = world.pinch_pose()
            assert np.linalg.norm(p - (start + (end - start) * k / steps)) <= motion.line_ik_position_tol
            assert np.linalg.norm(rotation_vector(o, orn)) <= motion.line_ik_orientation_tol
        jumps = np.abs(np.diff(np.array(path.waypoints), axis=0)).max()
        assert jumps < motion.max_joint_step
        assert np.abs(np.array(path.waypoints) - np.array(full.waypoints)).max() < 0.1


def test_the_way_home_keeps_its_clearance_where_there_is_room(config, monkeypatch):
    """From a pre-grasp pose just in front of the shelf, every configuration the arm is sent
    through on its way home stands `home_clearance` from the shelf and the objects (measured
    by a distance query on the densified path, not by the checker that planned it)."""
    import shelfpick.execution.removal as removal
    from shelfpick.execution.controller import densify

    driven = []
    monkeypatch.setattr(removal, "drive_checked", lambda world, path, cfg, what: driven.append(path))
    with SimWorld(small_scene(), config) as w:
        q = solve_ik(
            w,
            (0.05, -0.02, 0.09),
            horizontal_grasp(-math.pi / 2),
            config.sim.motion,
            np.random.default_rng(0),
            seeds=[np.array(config.sim.robot.home)],
        )
        assert q is not None
        w.set_arm(q)
        removal.go_home(w, config, PlanStats())
        (path,) = driven
        bodies = list(w.static.values()) + list(w.bodies.values())
        with preserved(w):
            gaps = []
            for qq in densify(path.waypoints, 0.005):
                w.set_arm(qq)
                gaps.append(
                    min(
                        (
                            p[8]
                            for b in bodies
                            for p in pb.getClosestPoints(w.robot.body, b, 0.05, physicsClientId=w.client)
                        ),
                        default=0.05,
                    )
                )
    assert np.allclose(path.waypoints[-1], config.sim.robot.home)
    assert min(gaps) >= config.sim.motion.home_clearance - 0.0005


@pytest.mark.parametrize("command", ["sim", "retrieve"])
def test_a_scene_without_a_plan_is_refused_before_any_episode(tmp_path, command, config):
    # the target is a cylinder wider than the open gripper: no direction can take it. Both
    # commands refuse the scene before building a world (exit 3, the reason on stderr); the
    # episode itself, run anyway, ends for want of a plan, not for a failed action
    scene = make_scene([cyl("t", 0.0, 0.30, r=0.045), cyl("o", 0.15, 0.20)], x=(-0.3, 0.3), y=(0.0, 0.4))
    path = tmp_path / "wide.json"
    save_scene(scene, path)
    extra = ["--perception", "truth"] if command == "retrieve" else []
    for algo in ("optimal", "robust"):
        refused = CliRunner().invoke(cli, [command, str(path), "--algo", algo, "--json", *extra])
        assert refused.exit_code == 3 and refused.stdout == "" and "no plan exists" in refused.stderr
    r = run_episode(scene, "optimal", config, perception="truth" if command == "retrieve" else None)
    assert r.no_plan and not r.success and r.cause.startswith("no plan")


def _face(world, name, axis: int, side: int) -> float:
    """The `side` (-1 low, +1 high) face along `axis` of a static box of the world."""
    lo, hi = pb.getAABB(world.static[name], physicsClientId=world.client)
    return (hi if side > 0 else lo)[axis]


def test_the_world_stands_between_the_scenes_walls_or_the_cells(config):
    from dataclasses import replace

    from shelfpick.scene import NO_WALLS, Walls

    scene = small_scene()
    # no walls in the scene: the cell's (configs/cell.yaml), kept at its gaps from a wider workspace
    wide = replace(scene, workspace=replace(scene.workspace, x=(-0.4, 0.4)))
    own = replace(scene, workspace=replace(scene.workspace, walls=Walls(-0.33, 0.5, 0.41, 0.03)))
    open_table = replace(scene, workspace=replace(scene.workspace, walls=NO_WALLS))
    margin = 0.001  # PyBullet's AABB includes the collision margin
    for s, (left, right, back) in (
        (scene, (-0.38, 0.38, 0.43)),
        (wide, (-0.48, 0.48, 0.43)),
        (own, (-0.33, 0.5, 0.41)),
    ):
        with SimWorld(s, config) as w:
            assert _face(w, "left", 0, +1) == pytest.approx(left, abs=2 * margin)
            assert _face(w, "right", 0, -1) == pytest.approx(right, abs=2 * margin)
            assert _face(w, "back", 1, -1) == pytest.approx(back, abs=2 * margin)
    with SimWorld(open_table, config) as w:
        assert not {"left", "right", "back"} & set(w.static)
        assert w.wall_x == (-math.inf, math.inf)
        x0, x1 = w.tub_inner[:2]
        assert (x0 + x1) / 2 == pytest.approx(config.cell.drop_off.x)


def test_clear_of_shelf_stops_the_retreat_once_the_footprint_is_out():
    from types import SimpleNamespace

    from shelfpick.execution.removal import clear_of_shelf

    scene = make_scene([cyl("t", 0.0, 0.3, r=0.03)], x=(-0.3, 0.3), y=(0.0, 0.4))
    world = SimpleNamespace(shelf_front_y=0.0, scene=scene)
    start, end = np.array([0.1, 0.3, 0.1]), np.array([-0.28, -0.08, 0.1])  # at 45° to the front
    # the pinch one radius (3 cm) in front of the shelf's front line, on the line: 33 cm on in y, so in x
    assert np.allclose(clear_of_shelf(world, "t", start, end), [-0.23, -0.03, 0.1])
    # a line that ends before that point, or starts beyond it, is not shortened
    assert clear_of_shelf(world, "t", start, np.array([0.0, -0.02, 0.1])) is None
    assert clear_of_shelf(world, "t", np.array([0.0, -0.04, 0.1]), end) is None


def test_a_target_whose_retreat_is_blocked_near_its_end_is_pulled_out_as_far_as_needed(config, monkeypatch):
    """N = 7 scene 3814087392 (bench sim, global): the held target ran into the arm's elbow at
    the last waypoint of its retreat to the pre-grasp position, and the episode failed with
    "cannot pull it out". Here the whole retreat is refused the same way (and the grasp's
    planned way out with it); the target comes out along the line as far as leaving the shelf
    asks, and is retrieved."""
    from shelfpick.execution import removal
    from shelfpick.execution.motion import MotionError

    scene = make_scene([box("t", 0.0, 0.3, 0.05, 0.05, h=0.15)], x=(-0.3, 0.3), y=(0.0, 0.4))
    reach = -math.hypot(0.05, 0.05) / 2  # the pinch's y where the footprint has left the shelf
    ends: list[float] = []

    def line(world, checker, q, p_from, p_to, *args):
        if p_to[1] < reach - 1e-6:
            raise MotionError("straight segment collides with t (held, against the arm)")
        ends.append(float(p_to[1]))
        return cartesian_line(world, checker, q, p_from, p_to, *args)

    monkeypatch.setattr(removal, "cartesian_line", line)
    monkeypatch.setattr(removal, "planned_way_out", lambda grasp, checker: None)
    r = run_episode(scene, "optimal", config, seed=0)
    assert r.success, r.cause
    assert ends[-1] == pytest.approx(reach) and r.final_positions["t"][1] < 0.0


@pytest.mark.parametrize("replans", [0, 2])
def test_a_plan_once_step_without_a_grasp_plans_again_from_where_things_stand(tmp_path, monkeypatch, replans):
    """An earlier removal can nudge the plan's next object until no grasp is left where it now
    stands (bench sim, N = 16 scene 2981623095: "'o2' has no free graspable direction"). With
    `pipeline.replans` the plan is made again from the world as it is then, and goes on; with 0,
    the paper's plan once, the episode ends there. Here the first grasp asked for is refused."""
    from shelfpick.execution import worlds
    from shelfpick.execution.motion import MotionError
    from shelfpick.planning.policies import PlanOnce

    refused: list[str] = []
    plan_grasp, begin = worlds.SharedWorld.plan_grasp, PlanOnce.begin
    begun: list[int] = []

    def first_refused(self, hooks, decision, *args):
        if not refused:
            refused.append(decision.object)
            raise MotionError(f"{decision.object!r} has no free graspable direction")
        return plan_grasp(self, hooks, decision, *args)

    def counted(self, belief, hooks):
        begun.append(len(belief.objects))
        return begin(self, belief, hooks)

    monkeypatch.setattr(worlds.SharedWorld, "plan_grasp", first_refused)
    monkeypatch.setattr(PlanOnce, "begin", counted)
    cfg = cfg_with(tmp_path, pipeline={"replans": replans})
    r = run_episode(small_scene(), "optimal", cfg, seed=0)
    assert r.steps[0].object == refused[0] and "no free graspable direction" in r.steps[0].outcome
    if replans:
        assert r.success, r.cause
        assert begun == [3, 3]  # planned again on the same three objects, nothing taken yet
        assert r.steps[-1].outcome == "retrieved"
    else:
        assert not r.success and "no free graspable direction" in r.cause
        assert begun == [3]


def test_a_brushing_pull_out_lets_the_fingers_brush_only_once_the_held_object_alone_did_not():
    """`brushing_way_out`'s two tiers: the held object's contacts with its neighbours left to
    physics; then the fingers' too (the arm and the hand's body still checked)."""
    from shelfpick.config import load_config
    from shelfpick.execution.collision import Held
    from shelfpick.execution.motion import MotionError
    from shelfpick.execution.removal import brushing_way_out

    scene = make_scene(
        [box("t", 0.0, 0.25, 0.05, 0.05), cyl("a", 0.15, 0.25), cyl("b", -0.15, 0.25)], x=(-0.3, 0.3), y=(0.0, 0.4)
    )
    config = load_config()
    with SimWorld(scene, config) as w:
        held = Held("t", w.bodies["t"], (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
        seen = []

        def pull_out(checker, succeed_at):
            seen.append((set(checker.ignore), checker.held_vs_others))
            if len(seen) < succeed_at:
                raise MotionError("straight segment collides with a")
            return "lift", "retreat"

        assert brushing_way_out(lambda c: pull_out(c, 1), w, held, set(), config) == ("lift", "retreat")
        assert seen == [(set(), False)]
        seen.clear()
        assert brushing_way_out(lambda c: pull_out(c, 2), w, held, set(), config) == ("lift", "retreat")
        assert seen == [(set(), False), ({w.bodies["a"], w.bodies["b"]}, False)]
        seen.clear()
        assert brushing_way_out(lambda c: pull_out(c, 3), w, held, set(), config) is None
        assert len(seen) == 2


def _yaw_deg(world, oid):
    return math.degrees(pb.getEulerFromQuaternion(world.pose(oid)[1])[2])


def test_objects_nothing_touches_stay_put_and_still_react_when_hit(config):
    # Bullet's solver left a resting box jittering at a few mm/s: with nothing touching them
    # these three turned 0.3-0.44 deg and slid 0.2-0.5 mm in 30 s. Sleeping objects do not
    # creep, but one thrown against them must still knock them over.
    scene = make_scene(
        [
            box("t", -0.1, 0.30, 0.06, 0.036, yaw=0.5, h=0.194),
            box("a", 0.1, 0.2, 0.05, 0.05, yaw=-1.0, h=0.15),
            cyl("c", 0.0, 0.12, r=0.03, h=0.14),
        ],
        x=(-0.3, 0.3),
        y=(0.0, 0.4),
    )
    steps_per_s = round(1.0 / config.sim.physics.time_step)
    with SimWorld(scene, config, seen=False) as world:
        before = {oid: (world.pose(oid)[0], _yaw_deg(world, oid)) for oid in world.bodies}
        world.settle(30 * steps_per_s)
        for oid, (pos, yaw) in before.items():
            assert np.linalg.norm(world.pose(oid)[0][:2] - pos[:2]) < 5e-5, oid
            assert abs(_yaw_deg(world, oid) - yaw) < 0.05, oid
        c = world.client
        a_pos = world.pose("a")[0]
        thrown = pb.createMultiBody(
            0.5,
            pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.02, 0.02, 0.02], physicsClientId=c),
            -1,
            [float(a_pos[0]) + 0.07, float(a_pos[1]), 0.08],
            physicsClientId=c,
        )
        pb.resetBaseVelocity(thrown, [-1.0, 0.0, 0.0], physicsClientId=c)
        world.settle(steps_per_s)
        assert np.linalg.norm(world.pose("a")[0][:2] - a_pos[:2]) > 0.01, "the box hit did not move"


def test_the_way_home_keeps_clear_of_what_stands_in_the_tub(config):
    # a tall cylinder stands in the tub beside the hand, across the straight swing home: the
    # arm brushing it knocked such an object over the rim (1266979667, N = 16)
    scene = make_scene(
        [box("t", 0.0, 0.30, 0.05, 0.05, h=0.15), cyl("x", 0.2, 0.3, r=0.025, h=0.18)], x=(-0.3, 0.3), y=(0.0, 0.4)
    )
    m = config.sim.motion
    seed_ompl(0)  # the path the old rule planned through it is one draw of the motion planner's
    with SimWorld(scene, config, seen=False) as world:
        c = world.client
        over_tub = np.array([*world.tub_centre, world.tub_rim_z + 0.05])
        q = solve_ik(world, over_tub, horizontal_grasp(math.pi), m, np.random.default_rng(0))
        assert q is not None
        spot = [float(world.tub_centre[0]) + 0.04, float(world.tub_centre[1]) - 0.02, world.tub_floor_z + 0.091]
        pb.resetBasePositionAndOrientation(world.bodies["x"], spot, [0, 0, 0, 1], physicsClientId=c)
        world.set_arm(q)
        world.settle(config.sim.physics.settle_steps)
        assert world.in_tub("x")
        home = np.array(config.sim.robot.home)
        solid = make_checker(world, m.collision_margin)
        assert solid.free(world.arm_q()) and not solid.free_segment(world.arm_q(), home, m.segment_check_step)
        before = world.pose("x")[0]
        go_home(world, config, PlanStats())
        assert np.linalg.norm(world.arm_q() - home) < 0.05
        assert np.linalg.norm(world.pose("x")[0] - before) < 0.002


def test_an_object_with_no_straight_way_out_is_carried_out_through_free_space(config):
    # N = 10 scene 1904635897: the pads closing on o5, a cylinder, left it where every straight
    # pull-out (from the arm as it stands, or as planned with the grasp) has it against
    # panda_link4, and the episode failed there ("cannot pull it out"); lifted and carried out
    # in free space, it reaches the tub
    from shelfpick.datasets.generator import generate_scene

    r = run_episode(generate_scene(10, 1904635897, config), "optimal", config, seed=1904635897)
    assert r.success and r.removed[0] == "o5", r.cause
