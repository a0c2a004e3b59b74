"""Where in the tub a removed object is set down: the release spots in the order they are tried."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from shelfpick.config import TubConfig


def release_spots(tub: TubConfig, occupied: Sequence, base) -> list[tuple[float, float]]:
    """The tub's spot grid (tub coordinates: offsets from its middle), in the order to try them,
    given the set-down objects' centres and the robot base's place (both in tub coordinates).

    far_first: spots beside no set-down object (none a grid step away or nearer; a diagonal
    neighbour does not count) before the others, then the farthest from the robot, then the
    nearest the line from the robot through the middle. Filled this way the tub keeps its free part on the robot's side, where the hand
    comes down without passing over what it set down before; spread out, eight objects left no
    spot the wrist could reach down to. emptiest: the spot farthest from every set-down object,
    the middle before the rim."""
    g, step = tub.spot_grid, tub.spot_offset
    spots = [((i - (g - 1) / 2) * step, (j - (g - 1) / 2) * step) for i in range(g) for j in range(g)]
    # nearer than halfway between a side neighbour (one step) and a diagonal one (sqrt 2 steps)
    beside = step * (1 + math.sqrt(2)) / 2
    base = np.asarray(base, dtype=float)
    ux, uy = base / max(float(np.hypot(*base)), 1e-12)

    def rank(spot: tuple[float, float]) -> tuple[float, ...]:
        gap = min((float(np.hypot(spot[0] - o[0], spot[1] - o[1])) for o in occupied), default=math.inf)
        if tub.spot_order == "emptiest":
            return (-gap if occupied else 0.0, float(np.hypot(*spot)))
        reach = float(np.hypot(spot[0] - base[0], spot[1] - base[1]))
        lateral = abs(float(ux * spot[1] - uy * spot[0]))
        return (float(gap < beside), -reach, lateral)

    return sorted(spots, key=rank)
