"""Perception gives the same answer on the same input, run after run: the board's RANSAC plane
was open3d's threaded segment_plane, which with its seed set still chose between two planes
(2 different in 20 calls on one cloud) and moved every object by up to 1.7e-5 m."""

from __future__ import annotations

import numpy as np

from shelfpick.perception.cloud import board_height


def _board(seed: int, height: float) -> np.ndarray:
    rng = np.random.default_rng(seed)
    n = 20_000
    board = np.c_[rng.uniform(-0.3, 0.3, n), rng.uniform(0.0, 0.4, n), rng.normal(height, 0.002, n)]
    clutter = np.c_[rng.uniform(-0.3, 0.3, n // 4), rng.uniform(0.0, 0.4, n // 4), rng.uniform(0.0, 0.02, n // 4)]
    return np.vstack([board, clutter])


def test_the_board_plane_is_the_same_on_every_call():
    points = _board(0, 0.003)
    heights = {board_height(points, 0.02, 0.003, seed=0) for _ in range(20)}
    assert len(heights) == 1
    (h,) = heights
    assert abs(h - 0.003) < 5e-4  # the board's true height, through the clutter above it


def test_a_tilted_plane_keeps_the_calibration():
    points = _board(1, 0.0)
    points[:, 2] += 0.9 * points[:, 0]  # 42 degrees: not a shelf board
    assert board_height(points, 1.0, 0.003, seed=0) == 0.0
