"""`local` (LocalSearch, the paper's Alg. 1) and `vfh2019` (its predecessor [20]).

Both are online: each decision chains from the target through the nearest object blocking
the current query's H_G sector until a query is free within the focus radius d_max, and the
world is re-read after every removal. LocalSearch accepts a free query only if it passes the
feasibility hook; when the hook says which objects the arm would hit (`Refusal.blockers`),
those become the chain's next candidates, nearest first (the paper's "when motion planning
fails, LocalSearch searches another object"), and otherwise it backtracks to the next
candidate; [20] takes it untested.
"""

from __future__ import annotations

import time

from shelfpick.config import PlannerConfig
from shelfpick.planning.algorithms.budget import Budget, BudgetExceeded
from shelfpick.planning.feasibility import Feasibility, arm_blockers
from shelfpick.planning.model import INF, GraspModel, bits
from shelfpick.planning.plan import SearchOutcome


def decide(
    model: GraspModel, remaining: int, d_max: float, feasible: Feasibility | None, budget: Budget
) -> tuple[int | None, bool]:
    """One LocalSearch decision: (the object to take out next, or None when the chain finds
    none; whether the chain reached it through an object the arm would hit).

    Objects already in the chain are not counted as obstacles of later queries, which keeps
    the chain acyclic; `feasible=None` skips the check (the [20] behaviour).
    """

    def chain(q: int, in_chain: int, for_arm: bool) -> tuple[int, bool] | None:
        budget.spend()
        counted = remaining & ~in_chain & model.near(q, d_max)
        hg = model.h_g(q, counted)
        if hg == INF:
            return None
        below = in_chain | (1 << q)
        if hg == 0:
            if feasible is None:
                return q, for_arm
            why = feasible(model, remaining, q)
            if why is None:
                return q, for_arm
            # the arm, not the gripper, is in the way: what it would hit comes out first
            for c in arm_blockers(model, why, remaining & ~below, q):
                found = chain(c, below, True)
                if found is not None:
                    return found
            return None
        blockers = bits(model.sector_blockers(q, counted))
        for c in sorted(blockers, key=lambda i: (model.dist[q, i], model.id_order[i])):
            found = chain(c, below, for_arm)
            if found is not None:
                return found
        return None

    found = chain(model.target, 0, False)
    return (None, False) if found is None else found


def next_removal(
    model: GraspModel, remaining: int, d_max: float, feasible: Feasibility | None, planner: PlannerConfig
) -> tuple[int | None, int, bool]:
    """One online decision, as a robot re-planning after every removal makes it: (object,
    checks, whether it comes out for the arm)."""
    budget = Budget(planner.local.max_checks)
    q, for_arm = decide(model, remaining, d_max, feasible, budget)
    if q is None and d_max < model.farthest(model.target):
        # The focus hid what blocks the chain: look again with every object counted.
        q, for_arm = decide(model, remaining, INF, feasible, budget)
    return q, budget.used, for_arm


def _online(model: GraspModel, feasible: Feasibility | None, planner: PlannerConfig) -> SearchOutcome:
    target = model.target
    remaining, used = model.all, 0
    sequence: list[int] = []
    arm: list[int] = []
    times: list[float] = []
    d_max = model.farthest(target)
    while len(sequence) < model.n:
        start = time.perf_counter()
        try:
            q, checks, for_arm = next_removal(model, remaining, d_max, feasible, planner)
        except BudgetExceeded as exc:
            return SearchOutcome(
                None, used + planner.local.max_checks, f"decision {len(sequence) + 1}: {exc}", decision_times_s=times
            )
        times.append(time.perf_counter() - start)
        used += checks
        if q is None:
            return SearchOutcome(
                None, used, f"decision {len(sequence) + 1}: the chain found no removable object", decision_times_s=times
            )
        sequence.append(q)
        if for_arm:
            arm.append(q)
        remaining &= ~(1 << q)
        if q == target:
            return SearchOutcome(sequence, used, decision_times_s=times, for_arm=arm)
        d_max = float(model.dist[q, target])
    return SearchOutcome(None, used, "removed every object without reaching the target", decision_times_s=times)


def plan_local(model: GraspModel, feasible: Feasibility, planner: PlannerConfig) -> SearchOutcome:
    return _online(model, feasible, planner)


def plan_vfh2019(model: GraspModel, feasible: Feasibility, planner: PlannerConfig) -> SearchOutcome:
    return _online(model, None, planner)
