"""The shelf's walls in the model (docs/model.md, "Walls"): hand-worked cases, an independent
geometry kernel, and `walls: none` (or walls far away) giving the model without walls."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from shapely.geometry import Polygon

from shelfpick.planning.algorithms.registry import ALGORITHMS
from shelfpick.planning.model import GraspModel
from shelfpick.planning.runner import plan_scene
from shelfpick.scene import NO_WALLS, Scene, Walls, Workspace
from shelfpick.walls import wall_rects, walls_of
from tests.helpers import cfg_with, cyl
from tests.planning.test_properties import BASE, LOOSE, PROPS, scene_for

WS = Workspace((-0.3, 0.3), (0.0, 0.4))
# the left wall's inner face on the workspace's left edge (allowed: a wall on or outside it)
TIGHT = Walls(left=-0.3, right=0.38, back=0.43, thickness=0.02)
BASE_XY = (-0.2, -0.3)


def with_walls(scene: Scene, walls) -> Scene:
    return dataclasses.replace(scene, workspace=dataclasses.replace(scene.workspace, walls=walls))


@pytest.fixture()
def two_bins(tmp_path):
    """Two bins, 10° either side of the robot direction."""
    return cfg_with(tmp_path, model={"sector_deg": 20, "bin_deg": 20})


def wall_scene(walls) -> Scene:
    # t (2 cm cylinder, corridor half-width w = 0.02 + 0.035 + 0.005 = 0.06) at (-0.22, 0.2),
    # the robot below at (-0.2, -0.3): reference atan2(-0.5, 0.02) = -87.7°, bins φ = -97.7°
    # and -77.7°. Bin 0 heads left: the strip's left edge starts at x = -0.22 - 0.06·cos 7.7° =
    # -0.279 and moves left sin 7.7° = 0.134 m per metre, so it meets the wall face x = -0.3
    # 0.15 m on, at y = 0.056, inside the shelf: walled. No object stands in it: o1 at
    # (-0.15, 0.05) is 0.089 m from its axis (> w + r = 0.08). Bin 1 heads right: o1 is 0.036 m
    # from its axis, blocked by o1.
    return Scene(
        Workspace(WS.x, WS.y, walls), BASE_XY, "t", (cyl("t", -0.22, 0.2), cyl("o1", -0.15, 0.05), cyl("o2", 0.2, 0.2))
    )


def test_a_bin_blocked_only_by_a_wall(two_bins):
    walled = GraspModel(wall_scene(TIGHT), two_bins)
    t, o1 = 0, 1
    assert walled.reach[t].tolist() == [True, True]  # the stroke allows both
    assert walled.walled[t].tolist() == [True, False]
    assert walled.histogram(t, walled.all) == [0, 1]  # no object in bin 0, o1 in bin 1
    assert walled.graspable_bins[t] == [1]
    assert walled.h_g(t, walled.all) == 1 and not walled.graspable(t, walled.all)
    assert walled.check_plan([t]) == "step 1: 't' is not graspable (blocked by o1)"
    assert walled.check_plan([o1, t]) is None
    for algo in ALGORITHMS:
        r = plan_scene(wall_scene(TIGHT), algo, two_bins)
        assert r.sequence == ["o1", "t"] and r.valid and r.optimal is True, algo
        # without the walls bin 0 is free: the target comes out at once
        r = plan_scene(wall_scene(NO_WALLS), algo, two_bins)
        assert r.sequence == ["t"] and r.valid, algo


def test_every_bin_walled_is_no_graspable_direction(two_bins):
    # a 2 cm cylinder 2 cm from the left wall: the strip (half-width 6 cm) overlaps the wall
    # from its very start whichever way it heads
    walls = Walls(left=-0.3, right=0.38, back=0.43, thickness=0.02)
    scene = Scene(Workspace(WS.x, WS.y, walls), BASE_XY, "t", (cyl("t", -0.28, 0.2), cyl("o1", 0.1, 0.1)))
    m = GraspModel(scene, two_bins)
    assert m.reach[0].all() and m.walled[0].all() and m.graspable_bins[0] == []
    r = plan_scene(scene, "optimal", two_bins)
    assert r.status == "infeasible" and r.lower_bound is None
    assert r.reason == (
        "the target has no graspable direction (every one the gripper could take meets a wall of the shelf)"
    )
    # the plan checker says the same of any plan
    assert "meets a wall" in m.check_plan([0])


def test_a_corridor_only_touching_a_wall_is_not_walled(tmp_path):
    # one bin straight down: the strip spans x in [p - w, p + w]; the wall face at p - w touches it
    cfg = cfg_with(tmp_path, model={"sector_deg": 0.5, "bin_deg": 1})
    w = 0.06
    for gap, walled in ((0.0, False), (1e-6, False), (-1e-6, True)):
        walls = Walls(left=-0.2 - w - gap, right=0.38, back=0.43, thickness=0.02)
        scene = Scene(Workspace((walls.left, 0.3), WS.y, walls), (-0.2, -0.3), "t", (cyl("t", -0.2, 0.2),))
        assert GraspModel(scene, cfg).walled[0, 0] == walled, gap


def test_the_default_walls_are_the_cells(config):
    cell = config.cell
    w = walls_of(WS, config)
    assert (w.left, w.right, w.back, w.thickness) == pytest.approx(
        (
            -0.3 - (cell.workspace.x[0] - cell.walls.left),
            0.3 + (cell.walls.right - cell.workspace.x[1]),
            0.4 + (cell.walls.back - cell.workspace.y[1]),
            cell.walls.thickness,
        )
    )
    assert walls_of(Workspace(WS.x, WS.y, NO_WALLS), config) is None
    assert walls_of(Workspace(WS.x, WS.y, TIGHT), config) == TIGHT
    # the side walls run from the shelf front to the back wall's outer face; the back wall
    # spans the side walls' outer faces
    rects = wall_rects(TIGHT, 0.0)
    left = rects["left"].corners()
    assert left[:, 0].min() == pytest.approx(-0.32) and left[:, 0].max() == pytest.approx(-0.3)
    assert left[:, 1].min() == pytest.approx(0.0) and left[:, 1].max() == pytest.approx(0.45)
    back = rects["back"].corners()
    assert back[:, 0].min() == pytest.approx(-0.32) and back[:, 0].max() == pytest.approx(0.40)
    assert back[:, 1].min() == pytest.approx(0.43) and back[:, 1].max() == pytest.approx(0.45)


FAR = 1.0e4  # m: no corridor of a generated scene leaves the shelf front this far to the side


@PROPS
@given(st.integers(3, 12), st.integers(0, 10**6), st.sampled_from([BASE, LOOSE]))
def test_walls_far_away_plan_as_no_walls(n, seed, cfg):
    """On the generator's shelf every bin heads towards the front (the robot stands in front,
    and no object is farther to the side than in depth from it), so walls far enough away
    meet no corridor: every planner's answer is that of `walls: none`, node for node."""
    scene = scene_for(n, seed, cfg)
    ws = scene.workspace
    far = Walls(ws.x[0] - FAR, ws.x[1] + FAR, ws.y[1] + FAR, 0.02)
    none, distant = with_walls(scene, NO_WALLS), with_walls(scene, far)
    m_none, m_far = GraspModel(none, cfg), GraspModel(distant, cfg)
    assert not m_none.walled.any() and not m_far.walled.any()
    assert m_none.grasp_masks == m_far.grasp_masks
    for algo in ALGORITHMS:
        a, b = plan_scene(none, algo, cfg), plan_scene(distant, algo, cfg)
        assert (a.sequence, a.status, a.nodes, a.reason) == (b.sequence, b.status, b.nodes, b.reason), algo


@PROPS
@given(
    st.floats(-0.27, 0.27),
    st.floats(0.03, 0.37),
    st.floats(0.0, 0.12),
    st.floats(0.0, 0.05),
    st.floats(-math.pi, math.pi),
    st.integers(0, 10**6),
)
def test_walled_bins_agree_with_polygon_clipping(x, y, side_gap, back_gap, yaw, seed):
    """Away from tangency (0.1 mm), the exact corridor-wall test and shapely's clipping agree."""
    rng = np.random.default_rng(seed)
    from tests.helpers import box

    walls = Walls(WS.x[0] - side_gap, WS.x[1] + side_gap, WS.y[1] + back_gap, 0.02)
    t = box("t", x, y, rng.uniform(0.03, 0.1), rng.uniform(0.03, 0.06), yaw)
    m = GraspModel(Scene(Workspace(WS.x, WS.y, walls), (0.0, -0.3), "t", (t,)), BASE)
    wall_shapes = [Polygon(r.corners()) for r in wall_rects(walls, WS.y[0]).values()]
    margin, far = 1e-4, 3.0
    p = m.pos[0]
    for k in range(0, m.n_bins, 3):
        phi, w = m.phi[0, k], m.half_width[0, k]
        u, nrm = np.array([math.cos(phi), math.sin(phi)]), np.array([-math.sin(phi), math.cos(phi)])
        corridor = Polygon([p + w * nrm, p + w * nrm + far * u, p - w * nrm + far * u, p - w * nrm])
        if any(corridor.intersects(s.buffer(-margin)) for s in wall_shapes):
            assert m.walled[0, k], (k, "clipping says walled")
        elif not any(corridor.intersects(s.buffer(margin)) for s in wall_shapes):
            assert not m.walled[0, k], (k, "clipping says clear")


def test_the_picture_shows_walled_bins_as_such(two_bins, tmp_path):
    from shelfpick.viz.scene_plot import BLOCKED, WALLED, bin_colours, draw_scene

    m = GraspModel(wall_scene(TIGHT), two_bins)
    assert bin_colours(m, 0) == [WALLED, BLOCKED]
    out = draw_scene(m, tmp_path / "walls.png", plan_scene(wall_scene(TIGHT), "optimal", two_bins))
    assert out.stat().st_size > 10_000
    open_table = GraspModel(wall_scene(NO_WALLS), two_bins)
    assert WALLED not in bin_colours(open_table, 0)
