"""The compiled planning world (Pinocchio/coal) against the PyBullet world it stands beside: the
closed-form IK against forward kinematics, its forward kinematics against PyBullet's robot,
and its collision answers and distances against PyBullet's on sampled configurations."""

from __future__ import annotations

import json
import math

import numpy as np
import pinocchio as pin
import pybullet as pb
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shelfpick.errors import ConfigError
from shelfpick.execution.collision import (
    CollisionChecker,
    Held,
    hold_offset,
    hold_offset_at,
    make_checker,
    park,
    planning,
    pose_arm,
    pose_fingers,
    preserved,
)
from shelfpick.execution.compiled_checker import CompiledChecker
from shelfpick.execution.episode import run_episode
from shelfpick.execution.grasping import plan_grasp
from shelfpick.execution.ik import continued_ik, solve_ik
from shelfpick.execution.motion import MotionError, PlanStats, cartesian_line, horizontal_grasp
from shelfpick.execution.panda_ik import flange_fk, flange_ik, flange_ik_rows
from shelfpick.execution.planning_world import planning_world
from shelfpick.execution.world import SimWorld
from shelfpick.scene import PoseSigma
from tests.helpers import box, cfg_with, cup, cyl, make_scene

LOWER = np.array([-2.9671, -1.8326, -2.9671, -3.1416, -2.9671, -0.0873, -2.9671])
UPPER = np.array([2.9671, 1.8326, 2.9671, 0.0, 2.9671, 3.8223, 2.9671])
AWAY = 0.05  # rad kept from each limit, and from q2 = 0 (the shoulder's singular line), by the strategy


def _angle(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo + AWAY, hi - AWAY, allow_nan=False)


ARM = st.tuples(
    _angle(LOWER[0], UPPER[0]),
    st.one_of(_angle(0.0, UPPER[1]), _angle(LOWER[1], 0.0)),
    *(_angle(LOWER[j], UPPER[j]) for j in range(2, 7)),
).map(np.array)


@settings(max_examples=200, deadline=None)
@given(ARM)
def test_closed_form_ik_finds_the_configuration_it_came_from(q):
    target = flange_fk(q)
    sols = flange_ik(target, np.array([q[6]]), LOWER, UPPER)
    assert len(sols) >= 1
    # every answer reaches the flange pose to 1e-9 and keeps q7 and the joint limits
    assert np.abs(flange_fk(sols) - target).max() <= 1e-9
    assert np.all(sols >= LOWER) and np.all(sols <= UPPER)
    assert np.allclose(sols[:, 6], q[6])
    assert np.abs(sols - q).max(axis=1).min() < 1e-7


def test_hand_worked_flange_at_zero():
    # all joints at zero: the Panda stands straight up with its forearm offset, the flange
    # 0.088 m forward and 0.333 + 0.316 + 0.384 - 0.107 m up, pointing down
    t = flange_fk(np.zeros(7))
    assert t[:3, 3] == pytest.approx([0.088, 0.0, 0.333 + 0.316 + 0.384 - 0.107], abs=1e-12)
    assert t[:3, 2] == pytest.approx([0.0, 0.0, -1.0], abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(ARM, st.one_of(st.just(0.0), st.floats(-1.0, 1.0, allow_nan=False))), min_size=1, max_size=6))
def test_a_batch_of_poses_answers_pair_by_pair_in_branch_order(world, pairs):
    """The compiled kernel over distinct (flange pose, q7) pairs in one call, q7 the pose's own
    or moved by up to 1 rad (past its limits too): each answer reaches its own pair's pose by
    Pinocchio's model of the URDF (forward kinematics independent of the kernel's), the rows
    come branch by branch and pair by pair within a branch, the shoulder's sign is the
    branch's, and each pair's rows are those of a call on it alone, bit for bit (what
    `PlanningWorld.ik` merges and `line_ik` splits)."""
    pw = planning_world(world)
    targets = np.array([flange_fk(q) for q, _ in pairs])
    q7 = np.array([q[6] + move for q, move in pairs])
    sols, which, branch = flange_ik_rows(targets, q7, LOWER, UPPER)
    assert len(sols) >= sum(move == 0.0 for _, move in pairs)
    key = branch * len(pairs) + which
    assert np.all(np.diff(key) > 0)
    assert np.all(sols[branch % 2 == 0, 1] >= 0.0) and np.all(sols[branch % 2 == 1, 1] <= 0.0)
    for s, i in zip(sols, which):
        pw.pinch_pose(s)  # Pinocchio's forward kinematics at s
        flange = (pw.base.inverse() * pin.updateFramePlacement(pw.model, pw.data, pw.flange_frame)).homogeneous
        assert np.abs(flange - targets[i]).max() <= 1e-9
    for i in range(len(pairs)):
        alone, alone_which, alone_branch = flange_ik_rows(targets[i : i + 1], q7[i : i + 1], LOWER, UPPER)
        assert np.array_equal(sols[which == i], alone) and np.array_equal(branch[which == i], alone_branch)
        assert np.all(alone_which == 0)


@pytest.fixture(scope="module")
def compiled_config(tmp_path_factory):
    return cfg_with(tmp_path_factory.mktemp("pin"), sim={"motion": {"world": "pinocchio"}})


def _scene():
    return make_scene(
        [
            box("t", 0.0, 0.30, 0.05, 0.05, h=0.15),
            cyl("a", 0.0, 0.12, r=0.03, h=0.14),
            cyl("b", 0.1, 0.2, r=0.025, h=0.12),
            box("c", -0.15, 0.2, 0.06, 0.04, yaw=0.4, h=0.18),
            cup("d", 0.18, 0.32, 1.0),
        ],
        x=(-0.3, 0.3),
        y=(0.0, 0.4),
    )


@pytest.fixture(scope="module")
def world(compiled_config):
    with SimWorld(_scene(), compiled_config) as w:
        yield w


def test_forward_kinematics_agrees_with_pybullet_and_the_dh_table(world):
    pw = planning_world(world)
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.uniform(world.robot.lower, world.robot.upper)
        p, o = pw.pinch_pose(q)
        with preserved(world):
            world.set_arm(q)
            bp, bo = world.pinch_pose()
        assert np.abs(p - bp).max() < 1e-6
        assert abs(abs(float(np.dot(o, bo))) - 1.0) < 1e-6  # PyBullet keeps single-precision poses
        # the hand-written DH chain is the URDF's arm: the flange frame to 1e-9
        flange = (pw.base.inverse() * pin.updateFramePlacement(pw.model, pw.data, pw.flange_frame)).homogeneous
        assert np.abs(flange_fk(q) - flange).max() < 1e-9


def test_closed_form_ik_reaches_the_pinch_pose_in_pybullet(world, compiled_config):
    """World-frame IK through the 2F-85's flange-to-pinch offset, checked by PyBullet's FK."""
    pos, orn = np.array([0.05, 0.1, 0.12]), horizontal_grasp(-math.pi / 2 + 0.3)
    pw = planning_world(world)
    sols = pw.ik(pos, orn, np.linspace(world.robot.lower[6], world.robot.upper[6], 40))
    assert len(sols) > 10
    with preserved(world):
        for q in sols[::5]:
            world.set_arm(q)
            p, o = world.pinch_pose()
            assert np.abs(p - pos).max() < 1e-6
            assert abs(abs(float(np.dot(o, orn))) - 1.0) < 1e-6


def _near_shelf_configs(world, config, count: int) -> list[np.ndarray]:
    """Seeded configurations with the hand among the objects: closed-form IK to points around
    each object, jittered."""
    rng = np.random.default_rng(7)
    r, out = world.robot, []
    for o in world.scene.objects:
        for phi in np.linspace(-2.6, -0.5, 3):
            pos = (o.x + 0.1 * math.cos(phi), o.y + 0.1 * math.sin(phi), 0.1)
            q = solve_ik(world, pos, horizontal_grasp(phi), config.sim.motion, rng)
            if q is not None:
                out += [np.clip(q + rng.normal(0, 0.05, 7), r.lower, r.upper) for _ in range(count)]
    return out


@pytest.mark.parametrize("clearance", [0.0, 0.01])
def test_contact_answers_agree_with_pybullet(world, compiled_config, clearance):
    """Free or not, as PyBullet's checker says, on configurations among the objects; where they
    differ the compiled distance lies within Bullet's contact slack (about a millimetre) of the
    threshold. Distances agree to 2 mm."""
    margin = compiled_config.sim.motion.collision_margin
    qs = _near_shelf_configs(world, compiled_config, 4)
    assert len(qs) > 40
    world.set_fingers(0.02)
    pyb = CollisionChecker(world, margin, clearance=clearance)
    com = CompiledChecker(world, margin, clearance=clearance)
    both = [(pyb.free(q), com.free(q)) for q in qs]
    assert 0.1 < np.mean([a for a, _ in both]) < 0.9  # the sample has both answers
    for q, (a, b) in zip(qs, both):
        if a != b:
            near = min(com.distances(q).values())
            assert abs(near - max(margin, clearance)) < 0.002
    with preserved(world):
        for q in qs[::3]:
            world.set_arm(q)
            for body, d in com.distances(q).items():
                if d < 0.05:
                    pts = pb.getClosestPoints(world.robot.body, body, 0.1, physicsClientId=world.client)
                    assert abs(d - min(p[8] for p in pts)) < 0.002


def test_a_held_object_may_touch_the_hand_but_not_the_arm(world, compiled_config):
    margin = compiled_config.sim.motion.collision_margin
    home = np.array(compiled_config.sim.robot.home)
    body = world.bodies["a"]
    with preserved(world):
        world.set_arm(home)
        world.set_fingers(0.0)
        pinch, orn = world.pinch_pose()
        inv_p, inv_o = pb.invertTransform(pinch, orn)
        between = CompiledChecker(world, margin, held=Held("a", body, (0, 0, 0), (0, 0, 0, 1)))
        assert between.free(home)
        link = world.robot.arm[1]
        at = pb.getLinkState(world.robot.body, link, physicsClientId=world.client)[0]
        rel_p, rel_o = pb.multiplyTransforms(inv_p, inv_o, at, (0, 0, 0, 1))
        through = CompiledChecker(world, margin, held=Held("a", body, rel_p, rel_o))
        assert not through.free(home)
        assert (body, link) in {(b, lk) for b, lk, _ in through.collisions(home)}
        assert CollisionChecker(world, margin, held=Held("a", body, rel_p, rel_o)).free(home) is False


def test_the_sigma_margin_is_a_distance(compiled_config):
    """The arm keeps k sigma from a perceived object: free when k sigma is 2 mm short of the
    measured distance, not when it is 2 mm over, the object named."""
    margin, k = compiled_config.sim.motion.collision_margin, compiled_config.sim.motion.sigma_margin_k

    def scene(sigma):
        n = cyl("n", 0.10, 0.12, r=0.02, h=0.14)
        if sigma is not None:
            n = n.moved(pose_sigma=PoseSigma(sigma, sigma, 0.0))
        return make_scene([box("t", 0.0, 0.30, 0.05, 0.05, h=0.15), n], x=(-0.3, 0.3), y=(0.0, 0.4))

    with SimWorld(scene(None), compiled_config) as w:
        q = solve_ik(
            w, (0.0, 0.12, 0.07), horizontal_grasp(-math.pi / 2), compiled_config.sim.motion, None, seeds=[w.arm_q()]
        )
        assert q is not None
        d = CompiledChecker(w, margin).distances(q)[w.bodies["n"]]
        assert margin + 0.002 < d < compiled_config.sim.motion.sigma_margin_cap - 0.002
    for extra, free in ((-0.002, True), (0.002, False)):
        with SimWorld(scene((d + extra) / k), compiled_config) as w:
            checker = make_checker(w, margin)
            assert isinstance(checker, CompiledChecker)
            assert checker.free(q) is free
            if not free:
                assert checker.describe(q) == "n"


def test_the_world_follows_a_parked_object(world, compiled_config):
    """Built once, the compiled world reads poses again when a checker is made: an object moved
    away in PyBullet no longer blocks, and blocks again when put back."""
    margin = compiled_config.sim.motion.collision_margin
    rng = np.random.default_rng(1)
    obj = world.scene.get("a")
    q = solve_ik(world, (obj.x, obj.y, 0.07), horizontal_grasp(-math.pi / 2), compiled_config.sim.motion, rng)
    assert q is not None
    with preserved(world):
        # the fingers closed, the pinch point at the object's middle: they are inside it, whatever
        # the tests before left them as (open wide, they straddle it untouched)
        world.set_fingers(compiled_config.gripper.stroke / 2)
        before = planning_world(world)
        assert "a" in CompiledChecker(world, margin).describe(q)
        with preserved(world):
            pb.resetBasePositionAndOrientation(
                world.bodies["a"], (0, 0, -5), (0, 0, 0, 1), physicsClientId=world.client
            )
            assert "a" not in CompiledChecker(world, margin).describe(q)
        assert "a" in CompiledChecker(world, margin).describe(q)
        assert planning_world(world) is before


def _state(world):
    """Everything a planning block could disturb in PyBullet: every body's pose, every joint."""
    c = world.client
    poses = [pb.getBasePositionAndOrientation(b, physicsClientId=c) for b in [*world.bodies.values(), world.robot.body]]
    joints = [
        pb.getJointState(world.robot.body, j, physicsClientId=c)[:2] for j in [*world.robot.arm, *world.robot.fingers]
    ]
    return poses, joints


def test_a_planning_block_poses_the_compiled_world_alone(world, compiled_config):
    """Inside `planning`, a compiled world's parked object, fingers and arm are posed in the
    planning world only: checkers made there see them, PyBullet is untouched (no state saved or
    restored), and after the block the checkers see PyBullet's world again."""
    margin = compiled_config.sim.motion.collision_margin
    rng = np.random.default_rng(1)
    obj = world.scene.get("a")
    # the pinch half the open stroke to the side of a's axis: a pad in the middle of a, whatever
    # arm configuration the IK returns
    half = compiled_config.gripper.stroke / 2
    q = solve_ik(world, (obj.x + half, obj.y, 0.07), horizontal_grasp(-math.pi / 2), compiled_config.sim.motion, rng)
    assert q is not None
    assert "a" in make_checker(world, margin).describe(q)
    before = _state(world)
    pw = planning_world(world)
    with planning(world):
        park(world, [world.bodies["a"]], (0.0, 0.0, -5.0), (0.0, 0.0, 0.0, 1.0))
        pose_fingers(world, 0.02)
        pose_arm(world, q)
        checker = make_checker(world, margin)
        assert "a" not in checker.describe(q)
        assert np.array_equal(checker.fingers, [0.02] * len(world.robot.fingers))
        with planning(world):  # a nested block starts from its parent's state, and drops its own
            pose_fingers(world, 0.01)
            assert "a" not in make_checker(world, margin).describe(q)
        assert np.array_equal(make_checker(world, margin).fingers, [0.02] * len(world.robot.fingers))
        assert _state(world) == before
    assert pw.hypothesis is None
    assert _state(world) == before
    assert "a" in make_checker(world, margin).describe(q)


def test_a_hold_in_a_planning_block_is_the_one_pybullet_gives(world):
    """The held object's offset from the planning world's kinematics, the arm left where it is,
    is the one PyBullet gives with the arm posed there (to PyBullet's single precision)."""
    q = np.array([0.3, 0.4, -0.2, -2.0, 0.1, 2.2, 0.5])
    body = world.bodies["b"]
    with preserved(world):
        world.set_arm(q)
        want = hold_offset(world, body)
    before = _state(world)
    with planning(world):
        got = hold_offset_at(world, body, q)
    assert _state(world) == before
    assert np.abs(np.subtract(got[0], want[0])).max() < 1e-6
    assert abs(abs(float(np.dot(got[1], want[1]))) - 1.0) < 1e-6


def test_planning_a_grasp_in_a_compiled_world_leaves_pybullet_alone(world, compiled_config, monkeypatch):
    """No PyBullet state is saved, restored or written while a grasp is planned in a compiled
    world's planning block (a whole grasp motion is found here)."""
    calls: list[str] = []
    for name in (
        "saveState",
        "restoreState",
        "resetJointState",
        "resetJointStatesMultiDof",
        "resetBasePositionAndOrientation",
    ):
        real = getattr(pb, name)
        monkeypatch.setattr(pb, name, lambda *a, _n=name, _f=real, **k: (calls.append(_n), _f(*a, **k))[1])
    home = np.array(compiled_config.sim.robot.home)
    obj = world.scene.get("a")
    before = _state(world)
    with planning(world):
        pose_arm(world, home)
        grasp = plan_grasp(world, obj, -math.pi / 2, home, compiled_config, np.random.default_rng(0), PlanStats())
    assert grasp.to_pre.waypoints and grasp.approach.waypoints
    assert calls == []
    assert _state(world) == before


def test_a_straight_line_in_closed_form_stays_on_the_line(world, compiled_config):
    motion = compiled_config.sim.motion
    home = np.array(compiled_config.sim.robot.home)
    orn = horizontal_grasp(-math.pi / 2)
    start = solve_ik(world, (0.0, -0.05, 0.12), orn, motion, None, seeds=[home])
    assert start is not None
    checker = make_checker(world, motion.collision_margin)
    path = cartesian_line(world, checker, start, (0.0, -0.05, 0.12), (0.0, 0.05, 0.12), orn, motion, PlanStats())
    pw = planning_world(world)
    for q in path.waypoints:
        p, o = pw.pinch_pose(q)
        assert abs(p[0]) < 1e-6 and abs(p[2] - 0.12) < 1e-6
        assert abs(abs(float(np.dot(o, orn))) - 1.0) < 1e-9
    steps = np.abs(np.diff(np.array(path.waypoints), axis=0)).max()
    assert steps <= motion.max_joint_step


def test_an_episode_in_the_compiled_world(compiled_config):
    r = run_episode(_scene(), "optimal", compiled_config, seed=0)
    assert r.success, r.cause
    assert r.steps[-1].object == "t" and r.steps[-1].outcome == "retrieved"


def test_an_unknown_motion_world_is_refused(tmp_path):
    with pytest.raises(ConfigError, match="motion world 'fcl'"):
        cfg_with(tmp_path, sim={"motion": {"world": "fcl"}})


def test_bench_motion_small(tmp_path):
    from click.testing import CliRunner

    from shelfpick.bench.results_page import build_page
    from shelfpick.cli.main import cli

    out = tmp_path / "runs" / "bench-motion"
    args = ["bench", "motion", "--grasp-n", "3", "--plan-n", "3", "--instances", "1", "--out", str(out)]
    res = CliRunner().invoke(cli, [*args, "--world", "pybullet", "pinocchio"])
    assert res.exit_code == 0, res.output
    data = json.loads((out / "results.json").read_text())
    kinds = {(r["world"], r["kind"]) for r in data["rows"]}
    assert kinds == {(w, k) for w in ("pybullet", "pinocchio") for k in ("grasp", "plan")}
    assert all(r["cpu_s"] > 0 and r["time_s"] > 0 for r in data["rows"])
    assert "| pinocchio | plan --motion --algo global | 3 | 1 |" in res.stdout
    assert (out / "motion_times.png").stat().st_size > 1000
    # docs/results.md's section is built from the run, with the command that reproduces it
    page = build_page(tmp_path / "runs", tmp_path / "img")
    assert "shelfpick bench motion --grasp-n 3 --plan-n 3 --instances 1 --seed 0 --world pybullet pinocchio" in page
    bad = CliRunner().invoke(cli, [*args, "--world", "fcl", "--force"])
    assert bad.exit_code == 2 and "fcl" in bad.output


class _Recorder(CollisionChecker):
    """A checker that notes every configuration it is asked about, blocked where q1 > 0.3."""

    def __init__(self):  # no world: only `free` and `first_blocked` are asked
        self.asked: list[tuple[float, ...]] = []

    def free(self, q) -> bool:
        self.asked.append(tuple(float(v) for v in q))
        return float(q[1]) <= 0.3


def test_the_edge_validator_checks_what_ompls_own_validator_checks():
    """The whole-edge validator asks about the same configurations, bit for bit and in the
    same order, and answers the same, as OMPL's discrete validator calling back per state."""
    from ompl import base as ob

    from shelfpick.execution.motion import EdgeValidator

    space = ob.RealVectorStateSpace(7)
    bounds = ob.RealVectorBounds(7)
    bounds.setLow(-3.0)
    bounds.setHigh(3.0)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    ompl_side = _Recorder()
    si.setStateValidityChecker(lambda s: ompl_side.free([s[i] for i in range(7)]))
    si.setStateValidityCheckingResolution(0.06 / space.getMaximumExtent())
    si.setup()
    rng = np.random.default_rng(3)
    a, b = space.allocState(), space.allocState()
    ours, checks = _Recorder(), [0]
    mine = EdgeValidator(si, space, ours, checks)
    answers = set()
    for _ in range(20):
        for i, (u, v) in enumerate(zip(rng.uniform(-1, 0.3, 7), rng.uniform(-1, 1, 7))):
            a[i], b[i] = float(u), float(v)
        ompl_side.asked.clear()
        ours.asked.clear()
        expected = si.checkMotion(a, b)
        got = mine.checkMotion(a, b)
        answers.add(got)
        assert got == expected
        assert ours.asked == ompl_side.asked
    assert answers == {True, False}
    assert checks[0] > 0


def test_first_blocked_is_where_free_first_says_no(world, compiled_config):
    checker = make_checker(world, compiled_config.sim.motion.collision_margin)
    qs = np.array(_near_shelf_configs(world, compiled_config, 2))
    verdicts = [checker.free(q) for q in qs]
    assert not all(verdicts)
    for start in range(0, len(qs), 7):
        expected = next((k for k, ok in enumerate(verdicts[start:]) if not ok), len(qs) - start)
        assert checker.first_blocked(qs[start:]) == expected


def test_checkers_with_other_rules_share_the_world_without_changing_answers(world, compiled_config):
    """One GeometryData serves every checker of a world, switched to each one's rules when it is
    used: interleaving a checker with a 2 cm clearance changes no answer of a plain one, every
    configuration the plain one blocks the wider one blocks too, and a free configuration has no
    hits."""
    margin = compiled_config.sim.motion.collision_margin
    qs = _near_shelf_configs(world, compiled_config, 2)
    plain, wide = make_checker(world, margin), make_checker(world, margin, clearance=0.02)
    alone = [plain.free(q) for q in qs]
    mixed = []
    for q in qs:
        w = wide.free(q)
        mixed.append(plain.free(q))
        assert w <= mixed[-1]
        assert (plain.collisions(q) == []) == mixed[-1]
    assert mixed == alone
    assert sum(alone) > sum(wide.free(q) for q in qs)


def test_ik_answers_are_kept_per_question(world):
    """The kept answers are those of the exact question: another q7 sweep of the same pose is
    solved anew, and a kept answer cannot be changed by whoever asked."""
    pw = planning_world(world)
    pos, orn = np.array([0.05, 0.1, 0.12]), horizontal_grasp(-math.pi / 2 + 0.3)
    wide, narrow = np.linspace(-2.8, 2.8, 40), np.linspace(-0.5, 0.5, 5)
    first = pw.ik(pos, orn, wide)
    other = pw.ik(pos, orn, narrow)
    assert set(np.round(other[:, 6], 12)) <= set(np.round(narrow, 12))
    assert len(other) < len(first)
    again = pw.ik(pos, orn, wide)
    assert np.array_equal(again, first)
    with pytest.raises(ValueError):
        again[0, 0] = 0.0


@settings(max_examples=30, deadline=None)
@given(ARM, st.lists(st.floats(-3.5, 3.5, allow_nan=False), max_size=6))
def test_ik_with_a_kept_sweep_answers_as_one_call(world, q, extra):
    """A sweep kept from an earlier question, with other seeds' q7 solved apart and merged,
    gives the very answers, in the very order, of one closed-form call over both."""
    pw = planning_world(world)
    pos, orn = pw.pinch_pose(q)
    sweep = np.linspace(-2.8, 2.8, 30)
    pw.ik(pos, orn, sweep, np.array([0.1]))  # keeps the sweep's part of this pose
    got = pw.ik(pos, orn, sweep, np.array(extra))
    flange = (pw.base.inverse() * pin.XYZQUATToSE3(np.r_[pos, orn]) * pw.pinch_in_flange.inverse()).homogeneous
    want = flange_ik(flange, np.concatenate((sweep, extra)), pw.lower, pw.upper)
    assert np.array_equal(got, want)


def test_an_unknown_simplifier_is_refused(tmp_path):
    with pytest.raises(ConfigError, match="simplifier 'smooth'"):
        cfg_with(tmp_path, sim={"motion": {"simplifier": "smooth"}})


def _line_outcome(world, checker, start, p_from, p_to, orn, motion):
    """A straight line's waypoints, or the error it raised (type and message)."""
    try:
        path = cartesian_line(world, checker, start, p_from, p_to, orn, motion, PlanStats())
    except MotionError as exc:
        return type(exc).__name__, str(exc), [q.tobytes() for q in getattr(exc, "reached", [])]
    return [q.tobytes() for q in path.waypoints]


def test_a_kept_line_answers_as_one_worked_out_afresh(compiled_config):
    """A line's kinematics kept from an earlier question (and that question stopped by a
    collision part of the way) gives, under every checker, the very waypoints and errors of a
    world that never saw the line."""
    motion = compiled_config.sim.motion
    home = np.array(compiled_config.sim.robot.home)
    orn = horizontal_grasp(-math.pi / 2)
    ends = ((0.0, -0.05, 0.12), (0.0, 0.06, 0.12))
    outcomes = []
    for keep in (False, True):
        with SimWorld(_scene(), compiled_config) as w:
            start = solve_ik(w, ends[0], orn, motion, None, seeds=[home])
            assert start is not None
            wide, plain = make_checker(w, 0.04), make_checker(w, motion.collision_margin)
            if keep:  # asked first where the wide margin stops the line early
                _line_outcome(w, wide, start, *ends, orn, motion)
            outcomes.append([_line_outcome(w, c, start, *ends, orn, motion) for c in (plain, wide, plain)])
    fresh, kept = outcomes
    assert kept == fresh
    assert isinstance(fresh[0], list) and len(fresh[0]) == 23  # 11 cm in 5 mm steps: the plain margin lets it through
    assert fresh[1][0] == "LineBlockedError" and "collides" in fresh[1][1]  # the wide one does not


def test_a_world_nothing_renders_has_the_same_physics_without_the_robots_visuals(compiled_config):
    scene = _scene()
    with SimWorld(scene, compiled_config) as seen, SimWorld(scene, compiled_config, seen=False) as unseen:
        meshes = [{s[4] for s in pb.getVisualShapeData(w.robot.body, physicsClientId=w.client)} for w in (seen, unseen)]
        # drawn with its collision meshes (what PyBullet draws a link without a visual with)
        assert any(b"/visual/" in m for m in meshes[0])
        assert not any(b"/visual/" in m for m in meshes[1])
        for w in (seen, unseen):
            w.set_arm(np.array(compiled_config.sim.robot.home))
        for oid in seen.bodies:  # settled alike, to the bit
            assert all(np.array_equal(a, b) for a, b in zip(seen.pose(oid), unseen.pose(oid)))
        n = pb.getNumJoints(seen.robot.body, physicsClientId=seen.client)
        assert n == pb.getNumJoints(unseen.robot.body, physicsClientId=unseen.client)
        for j in range(-1, n):
            # each shape's type, size, mesh and frame (its first two fields are ids)
            shapes = (
                [d[2:] for d in pb.getCollisionShapeData(w.robot.body, j, physicsClientId=w.client)]
                for w in (seen, unseen)
            )
            dynamics = (pb.getDynamicsInfo(w.robot.body, j, physicsClientId=w.client) for w in (seen, unseen))
            assert next(shapes) == next(shapes)
            assert next(dynamics) == next(dynamics)


@settings(max_examples=40, deadline=None)
@given(ARM, st.lists(st.floats(-0.3, 0.3, allow_nan=False), min_size=7, max_size=7))
def test_a_lines_fallback_ik_answers_as_the_whole_sweep(world, compiled_config, q, shift):
    """`continued_ik` solving only a window of q7 values gives what the whole sweep's solve
    gives from the same seed, with a jump beyond `max_joint_step` refused (as a line does); seeds
    up to 0.3 rad off in each joint, so that both answers come up (about 3 in 10 found)."""
    motion = compiled_config.sim.motion
    pos, orn = planning_world(world).pinch_pose(q)
    seed = np.clip(q + np.array(shift), world.robot.lower, world.robot.upper)
    whole = solve_ik(world, pos, orn, motion, None, seeds=[seed])
    if whole is not None and np.max(np.abs(whole - seed)) > motion.max_joint_step:
        whole = None
    window = continued_ik(world, pos, orn, motion, seed)
    if window is not None and np.max(np.abs(window - seed)) > motion.max_joint_step:
        window = None
    assert (whole is None) == (window is None)
    if whole is not None:
        assert np.array_equal(whole, window)


def test_log3_on_hand_worked_rotations():
    from scipy.spatial.transform import Rotation

    from shelfpick.execution.line_newton import log3

    assert np.allclose(log3(np.eye(3)), 0.0, atol=1e-15)
    # a quarter turn about z, a tiny turn about x, and half turns (the axis's sign is free there)
    for vec in ([0, 0, math.pi / 2], [1e-7, 0, 0], [0.3, -0.2, 0.1], [0, math.pi, 0], [math.pi, 0, 0]):
        got = log3(Rotation.from_rotvec(vec).as_matrix())
        if abs(np.linalg.norm(vec) - math.pi) < 1e-9:
            got = got if np.dot(got, vec) > 0 else -got
        assert got == pytest.approx(vec, abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(ARM, st.tuples(*(st.floats(-0.004, 0.004) for _ in range(3))))
def test_compiled_newton_steps_reach_a_waypoint_pinocchio_agrees_with(world, q, shift):
    """The compiled kinematics is Pinocchio's model (pinch pose to 1e-9), and a line's Newton
    steps from q to a point a few millimetres off, the tool's orientation kept, end within the
    line tolerances by Pinocchio's forward kinematics, inside the joint limits."""
    from shelfpick.execution.line_newton import newton_line_step, pinch_matrix

    pw, r = planning_world(world), world.robot
    q = np.clip(q, r.lower, r.upper)
    p, o = pw.pinch_pose(q)
    pinch = pinch_matrix(q, pw.base_matrix, pw.pinch_in_flange_matrix)
    assert np.abs(pinch[:3, 3] - p).max() < 1e-9
    assert np.abs(pinch[:3, :3] - pin.Quaternion(o[3], *o[:3]).toRotationMatrix()).max() < 1e-9
    goal = p + np.array(shift)
    rot = pin.Quaternion(o[3], *o[:3]).toRotationMatrix()
    step = newton_line_step(
        q, goal, rot, pw.base_matrix, pw.pinch_in_flange_matrix, r.lower, r.upper, 8, 1e-6, 1e-5, 1e-4 * np.eye(6)
    )
    if step is None:  # near a singularity or a limit the steps may not get there: never a wrong answer
        return
    reached, turned = pw.pinch_pose(step)
    # within the tolerances by the compiled chain, which is Pinocchio's to 1e-9 (above)
    assert np.linalg.norm(reached - goal) <= 1e-6 + 1e-9
    r_err = pin.Quaternion(turned[3], *turned[:3]).toRotationMatrix() @ rot.T
    assert np.linalg.norm(pin.log3(r_err)) <= 1e-5 + 1e-9
    assert np.all(step >= r.lower) and np.all(step <= r.upper)


def test_compiled_newton_steps_follow_a_line_from_home(world):
    """From home, twenty 5 mm waypoints straight ahead with the tool's orientation kept, each by
    the line's Newton steps from the one before (`ik.line_step` in the compiled world): every
    one is reached within the line tolerances."""
    from shelfpick.execution.ik import line_step

    pw = planning_world(world)
    motion = world.config.sim.motion
    q = np.array(world.config.sim.robot.home)
    p, o = pw.pinch_pose(q)
    for k in range(1, 21):
        goal = p + np.array([0.0, -0.005 * k, 0.0])
        q = line_step(world, q, goal, o, motion)
        assert q is not None, k
        reached, _ = pw.pinch_pose(q)
        assert np.linalg.norm(reached - goal) <= motion.line_ik_position_tol
