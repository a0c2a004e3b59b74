"""The arm-reach map: a conservative precheck of whether the arm can hold a grasp at all."""

from __future__ import annotations

import math

import numpy as np

from shelfpick.execution.reach_map import ReachMap, build_reach_map, reach_map_for, robot_key

DEG = math.pi / 180


def synthetic(near=0.3, far=0.8, margin=0.02) -> ReachMap:
    """Two bearings (0°, 10°), three offsets (-45°, 0°, 45°), two heights; every ray reaches
    over [near, far] except the 10° bearing at offset 45°, which reaches nowhere."""
    bearings, offsets, heights = np.array([0.0, 10 * DEG]), np.array([-45, 0, 45]) * DEG, np.array([0.1, 0.2])
    n = np.full((2, 3, 2), near)
    f = np.full((2, 3, 2), far)
    n[1, 2], f[1, 2] = np.nan, np.nan
    return ReachMap(bearings, offsets, heights, n, f, margin, {})


def ask(m: ReachMap, bearing_deg, radius, offset_deg=0.0, height=0.15):
    b = bearing_deg * DEG
    rel = np.array([[radius * math.sin(b), radius * math.cos(b)]])
    return bool(m.reachable(rel, np.array([offset_deg * DEG]), np.array([height]))[0])


def test_a_pose_is_out_of_reach_only_beyond_every_neighbouring_ray():
    m = synthetic()
    assert ask(m, 5, 0.5) and ask(m, 5, 0.81) and ask(m, 5, 0.29)  # inside, or within the margin
    assert not ask(m, 5, 0.83) and not ask(m, 5, 0.27)
    # between offsets 0° and 45° at bearing 5°: three of the four rays reach, so the span holds
    assert ask(m, 5, 0.5, offset_deg=30) and not ask(m, 5, 0.9, offset_deg=30)
    # where the map has no sample the arm counts as able: bearings, offsets and heights outside
    assert ask(m, 30, 0.95) and ask(m, 5, 0.95, height=0.3) and ask(m, -5, 0.95)


def test_a_ray_that_never_reaches_leaves_its_neighbours_to_decide():
    m = synthetic()
    none = ReachMap(
        m.bearings, m.offsets, m.heights, np.full_like(m.near, np.nan), np.full_like(m.far, np.nan), 0.02, {}
    )
    assert not ask(none, 5, 0.5)
    assert ask(m, 10, 0.5, offset_deg=45)  # its neighbour at bearing 0° reaches


def test_save_and_load_give_the_same_map(tmp_path):
    m = synthetic()
    m.save(tmp_path / "m.npz")
    again = ReachMap.load(tmp_path / "m.npz")
    assert np.array_equal(again.near, m.near, equal_nan=True) and again.margin == m.margin
    assert np.allclose(again.offsets, m.offsets) and again.key == m.key


def test_the_shipped_map_is_for_this_robot(config):
    found = reach_map_for(config)
    assert found is not None and found.key == robot_key(config)
    for change in ({"height": 0.1}, {"yaw_deg": 0.0}):  # another base height, another facing
        robot = config.cell.robot.model_copy(update=change)
        other = config.model_copy(update={"cell": config.cell.model_copy(update={"robot": robot})})
        assert reach_map_for(other) is None, change  # built for another mount: not used
    off = config.model_copy(
        update={
            "sim": config.sim.model_copy(
                update={"reach_map": config.sim.reach_map.model_copy(update={"enabled": False})}
            )
        }
    )
    assert reach_map_for(off) is None


def test_a_small_map_agrees_with_ik(config):
    """Built over two rays, the map's span ends are where checked IK stops finding the pose."""
    from shelfpick.execution.ik import solve_ik
    from shelfpick.execution.motion import horizontal_grasp
    from shelfpick.execution.reach_map import probe_world

    grid = config.sim.reach_map.model_copy(
        update={"bearings_deg": (0.0, 20.0, 20.0), "offset_step_deg": 90.0, "heights": [0.12], "refine": 0.01}
    )
    small = config.model_copy(
        update={
            "sim": config.sim.model_copy(update={"reach_map": grid}),
            "model": config.model.model_copy(update={"sector_deg": 0.5, "bin_deg": 1.0}),
        }
    )
    built = build_reach_map(small)
    assert built.near.shape == (2, 1, 1) and np.isfinite(built.far).all()
    motion = config.sim.motion.model_copy(update={"ik_attempts": 40})
    rng = np.random.default_rng(1)
    with probe_world(config) as world:
        for b, bearing in enumerate(built.bearings):
            for r, expect in ((built.far[b, 0, 0] - 0.02, True), (built.far[b, 0, 0] + 0.05, False)):
                pos = np.array([r * math.sin(bearing), r * math.cos(bearing), 0.12])
                phi = math.atan2(-pos[1], -pos[0])
                found = any(
                    solve_ik(world, pos, horizontal_grasp(phi, f), motion, rng) is not None for f in (False, True)
                )
                assert found == expect, (bearing, r)


def test_a_target_beyond_the_arms_reach_is_infeasible_before_any_motion(config):
    from shelfpick.execution.feasibility import MotionFeasibility
    from shelfpick.execution.world import SimWorld
    from shelfpick.planning.runner import plan_scene
    from tests.helpers import box, cyl, make_scene

    # the robot stands 1.6 m in front of the shelf: the target, 1.9 m away, is beyond its reach
    far = make_scene(
        [box("t", 0.0, 0.30, 0.05, 0.05, h=0.15), cyl("a", 0.0, 0.1, r=0.03)],
        base=(0.0, -1.6),
        x=(-0.3, 0.3),
        y=(0.0, 0.4),
    )
    with SimWorld(far, config) as w:
        for algo in ("optimal", "local", "global"):
            hook = MotionFeasibility(w, config, 0)
            r = plan_scene(far, algo, config, feasible=hook)
            assert r.status == "infeasible" and "the arm cannot reach the target" in r.reason, (algo, r.reason)
            assert "arm-reach map" in r.reason and hook.calls == 0 and hook.stats.queries == 0, algo
