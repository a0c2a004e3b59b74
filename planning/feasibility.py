"""The paper's MotionPlanning(·) hook: may this object be taken out of this state?

Planners call it before they accept a removal (Alg. 1 line 5, Alg. 2 line 23). Without a
robot the answer is the full-model graspability check; the simulator plugs in a checker
that also asks the motion planner, and reports the time it spent there.
"""

from __future__ import annotations

from typing import Protocol

from shelfpick.planning.model import GraspModel


class Feasibility(Protocol):
    motion_time_s: float

    def __call__(self, model: GraspModel, remaining: int, q: int) -> str | None:
        """None when q can be removed from the state `remaining`, else the reason it cannot."""


class ModelFeasibility:
    """The full-model check alone: q has a graspable bin free of every remaining object."""

    motion_time_s = 0.0

    def __call__(self, model: GraspModel, remaining: int, q: int) -> str | None:
        if model.graspable(q, remaining):
            return None
        return f"{model.ids[q]!r} is not graspable in this state"


def check_sequence(model: GraspModel, sequence: list[int], feasible: Feasibility) -> str | None:
    """Run the hook over a whole plan, in order; None when every step passes."""
    remaining = model.all
    for q in sequence:
        why = feasible(model, remaining, q)
        if why is not None:
            return why
        remaining &= ~(1 << q)
    return None
