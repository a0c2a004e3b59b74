"""How a path RRTConnect found is shortened before it is checked finely and driven.

Why a choice: OMPL's `simplify` runs vertex reduction, several rounds of shortcuts and a B-spline
smoothing, and on this arm's queries made seven in ten of a grasp's collision checks (51 600 of
72 500 over 33 grasps at N = 10). Vertex reduction around one rope shortcut (which pulls the
path taut against the obstacles) made a third of those checks and left paths as short in joint
space (4.4 against 4.7 rad, median; 3-6 waypoints, as before). Every variant draws only from
OMPL's seeded generator and is bounded by the path's length, so the path is the same on every run.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def _ompl(simplifier: Any, path: Any, rounds: Any) -> None:
    simplifier.simplify(path, rounds)


def _rope(simplifier: Any, path: Any, rounds: Any) -> None:
    simplifier.reduceVertices(path)
    simplifier.ropeShortcutPath(path)
    simplifier.reduceVertices(path)


def _none(simplifier: Any, path: Any, rounds: Any) -> None:
    """The path as RRTConnect found it."""


# name -> what it does with (OMPL's PathSimplifier, the path, a termination condition bounding
# `ompl`'s rounds by `simplify_rounds`); configs/sim.yaml motion.simplifier picks one
SIMPLIFIERS: dict[str, Callable[[Any, Any, Any], None]] = {
    "rope": _rope,
    "ompl": _ompl,
    "none": _none,
}
