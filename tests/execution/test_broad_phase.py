"""The boxes' proof that a configuration is free (execution/broad_phase.py): hand-worked boxes
a known gap apart, and, on a built scene, never a proof where the exact check finds a pair
within its threshold."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shelfpick.execution.broad_phase import Packed, first_in_reach, standing_boxes
from shelfpick.execution.collision import Held
from shelfpick.execution.compiled_checker import CompiledChecker
from shelfpick.execution.world import SimWorld
from tests.execution.test_planning_world import _near_shelf_configs, _scene
from tests.helpers import cfg_with

HALF = 0.05  # m: both hand-worked boxes are 10 cm cubes


def _two_cubes(gap_x: float, grow: float) -> Packed:
    """A cube riding on joint 7 of a chain whose every joint turns about the world's z axis
    at the origin (identity placements), and a standing cube centred `gap_x` + 2 * HALF along
    x: at q = 0 their faces are gap_x apart."""
    centre, half = np.zeros((2, 3)), np.full((2, 3), HALF)
    world = SimpleNamespace(
        placements=np.tile(np.eye(4), (7, 1, 1)),
        anchor=np.array([7, 0]),
        centre=centre,
        half=half,
    )
    poses = np.tile(np.eye(4), (2, 1, 1))
    poses[1, 0, 3] = gap_x + 2 * HALF
    packed = Packed(world, np.tile(np.eye(4), (2, 1, 1)), np.array([[0, 1]]), np.array([grow]), np.array([0]))
    packed.refresh(standing_boxes(poses, centre, half), 0)
    return packed


@pytest.mark.parametrize(("grow", "proven"), [(0.099, True), (0.101, False)])
def test_cubes_a_decimetre_apart_are_proven_apart_only_under_a_decimetre(grow, proven):
    p = _two_cubes(0.1, grow)
    assert first_in_reach(np.zeros((1, 7)), 0, p.floats, p.ints) == (1 if proven else 0)


@pytest.mark.parametrize(("grow", "proven"), [(0.078, True), (0.081, False)])
def test_a_cube_turned_45_degrees_reaches_its_half_diagonal_out(grow, proven):
    """Turned 45° about z by joint 1, the moving cube's edge stands HALF * sqrt(2) = 70.7 mm
    from its centre along x: the gap is 200 - 50 - 70.7 = 79.3 mm. Under it the pair is proven
    apart (the turned cube's world-aligned bounds reach exactly its edge), past it in reach."""
    p = _two_cubes(0.1, grow)
    q = np.zeros((1, 7))
    q[0, 0] = math.pi / 4
    assert first_in_reach(q, 0, p.floats, p.ints) == (1 if proven else 0)


def test_rows_are_bounded_from_start_and_stop_at_the_first_in_reach():
    p = _two_cubes(0.1, 0.05)
    qs = np.zeros((4, 7))
    qs[2, 0] = math.pi / 4  # still 79.3 mm away: free under a 5 cm threshold
    assert first_in_reach(qs, 0, p.floats, p.ints) == 4
    near = _two_cubes(0.07, 0.05)  # 70 mm at q = 0, 49.3 mm turned: only row 2 in reach
    assert first_in_reach(qs, 0, near.floats, near.ints) == 2
    assert first_in_reach(qs, 3, near.floats, near.ints) == 4


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    config = cfg_with(tmp_path_factory.mktemp("pin"), sim={"motion": {"world": "pinocchio"}})
    with SimWorld(_scene(), config) as w:
        yield w, _near_shelf_configs(w, config, 3)


@settings(max_examples=60, deadline=None)
@given(
    st.data(),
    st.sampled_from([0.0, 0.001, 0.02]),
    st.sampled_from([0.0, 0.01]),
    st.booleans(),
    st.lists(st.floats(-0.15, 0.15, allow_nan=False), min_size=7, max_size=7),
)
def test_a_proof_of_freedom_is_never_wrong(world, data, margin, clearance, holding, shift):
    """Among the objects, with or without an object in the hand: a row the boxes prove free
    is free by the exact check, and first_blocked answers as the exact check row by row."""
    w, near = world
    q0 = near[data.draw(st.integers(0, len(near) - 1))]
    held = Held("a", w.bodies["a"], (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)) if holding else None
    checker = CompiledChecker(w, margin, held=held, clearance=clearance)
    qs = np.clip(q0 + np.linspace(0.0, 1.0, 8)[:, None] * np.array(shift), w.robot.lower, w.robot.upper)
    exact = [checker.exact_free(q) for q in qs]
    for k, q in enumerate(qs):
        if checker.first_unproven(q[None]) == 1:
            assert exact[k]
    assert checker.first_blocked(qs) == next((k for k, ok in enumerate(exact) if not ok), len(qs))
