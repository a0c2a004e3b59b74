"""The simulated shelf stands where the model's walls are (`shelfpick.walls`)."""

from __future__ import annotations

import dataclasses

import pybullet as pb
import pytest

from shelfpick.execution.world import SimWorld
from shelfpick.scene import NO_WALLS, Walls
from shelfpick.walls import wall_rects, walls_of
from tests.helpers import box, make_scene


def _scene(walls):
    s = make_scene([box("t", 0.0, 0.3, 0.05, 0.05, h=0.15)], x=(-0.3, 0.3), y=(0.0, 0.4))
    return dataclasses.replace(s, workspace=dataclasses.replace(s.workspace, walls=walls))


@pytest.mark.parametrize("walls", [None, Walls(-0.33, 0.45, 0.5, 0.03)])
def test_the_walls_are_built_at_the_models_numbers(config, walls):
    scene = _scene(walls)
    expected = walls_of(scene.workspace, config)
    with SimWorld(scene, config) as w:
        assert w.walls == expected
        for name, rect in wall_rects(expected, scene.workspace.y[0]).items():
            lo, hi = pb.getAABB(w.static[name], physicsClientId=w.client)
            corners = rect.corners()
            # Bullet pads an AABB by its collision margin (a few mm at most)
            assert lo[0] == pytest.approx(corners[:, 0].min(), abs=0.005), name
            assert hi[0] == pytest.approx(corners[:, 0].max(), abs=0.005), name
            assert lo[1] == pytest.approx(corners[:, 1].min(), abs=0.005), name
            assert hi[1] == pytest.approx(corners[:, 1].max(), abs=0.005), name
            assert hi[2] > config.cell.shelf.clear_height  # up to the top board


def test_an_open_table_has_no_walls(config):
    with SimWorld(_scene(NO_WALLS), config) as w:
        assert w.walls is None
        assert not {"left", "right", "back"} & set(w.static)
        assert {"board", "top"} <= set(w.static)
