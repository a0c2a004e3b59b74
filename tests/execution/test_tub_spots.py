"""The order the tub's release spots are tried in, worked by hand on a 3 x 3 grid 0.1 m apart
with the robot 1 m from the tub's middle on its -x side."""

from __future__ import annotations

import pytest

from shelfpick.execution.tub_spots import release_spots

BASE = (-1.0, 0.0)


@pytest.fixture
def tub(config):
    return config.sim.tub.model_copy(update={"spot_grid": 3, "spot_offset": 0.1, "spot_order": "far_first"})


def test_an_empty_tub_fills_from_its_far_side(tub):
    spots = release_spots(tub, [], BASE)
    # the far corners (1.1045 m from the base), the far middle (1.1), the middle row's ends
    # (1.005), the middle (1.0), then the near row likewise
    assert spots[:5] == [(0.1, -0.1), (0.1, 0.1), (0.1, 0.0), (0.0, -0.1), (0.0, 0.1)]
    assert spots[5] == (0.0, 0.0)
    assert spots[6:] == [(-0.1, -0.1), (-0.1, 0.1), (-0.1, 0.0)]


def test_spots_beside_a_set_down_object_come_last(tub):
    spots = release_spots(tub, [(0.1, -0.1)], BASE)
    # the spot itself and its side neighbours (0.1, 0) and (0, -0.1) are beside it; the diagonal
    # (0, 0) is not
    assert spots[:6] == [(0.1, 0.1), (0.0, 0.1), (0.0, 0.0), (-0.1, -0.1), (-0.1, 0.1), (-0.1, 0.0)]
    assert spots[6:] == [(0.1, -0.1), (0.1, 0.0), (0.0, -0.1)]


def test_emptiest_takes_the_spot_farthest_from_every_set_down_object(tub):
    emptiest = tub.model_copy(update={"spot_order": "emptiest"})
    assert release_spots(emptiest, [], BASE)[0] == (0.0, 0.0)  # the middle before the rim
    assert release_spots(emptiest, [(0.1, -0.1)], BASE)[0] == (-0.1, 0.1)  # the opposite corner
