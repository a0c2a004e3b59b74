"""`local` (LocalSearch, the paper's Alg. 1) and `vfh2019` (its predecessor [20]).

Both are online: each decision chains from the target through the nearest object blocking
the current query's H_G sector until a query is free within the focus radius d_max, and the
world is re-read after every removal. LocalSearch accepts a free query only if it passes the
feasibility hook; when it does not, the chain searches another object (the paper's words):
the objects the hook says the arm would hit (`Refusal.blockers`), nearest first, then the
sector's other objects, then the next-emptiest sectors, before it backs up (`decide`). [20]
takes the first free query untested (`decide_untested`).
"""

from __future__ import annotations

import time
from functools import reduce
from operator import or_

from shelfpick.config import PlannerConfig
from shelfpick.planning.algorithms.budget import Budget, BudgetExceeded
from shelfpick.planning.feasibility import Feasibility, arm_blockers
from shelfpick.planning.model import INF, GraspModel, bits
from shelfpick.planning.plan import SearchOutcome


def _nearest(model: GraspModel, q: int, mask: int) -> list[int]:
    """The objects of `mask`, nearest to q first (ties: smaller id)."""
    return sorted(bits(mask), key=lambda i: (model.dist[q, i], model.id_order[i]))


def _levels(model: GraspModel, q: int, others: int, near: int, in_chain: int) -> list[tuple[int, list[int]]]:
    """q's usable graspable bins grouped by how many objects within the focus block them,
    fewest first: (that count, per bin the mask of every object blocking it that may come out
    before q). A bin that a member of the chain blocks (the target among them) is not usable:
    that member comes out only after q."""
    groups: dict[int, list[int]] = {}
    for m in model.grasp_masks[q]:
        if m & in_chain:
            continue
        groups.setdefault((m & others & near).bit_count(), []).append(m & others)
    return sorted(groups.items())


def decide(
    model: GraspModel, remaining: int, d_max: float, feasible: Feasibility, budget: Budget
) -> tuple[int | None, bool]:
    """One LocalSearch decision: (the object to take out next, or None when the chain finds
    none; whether the chain reached it through an object the arm would hit).

    From each query the chain goes to the nearest object of its H_G sector; when that leads
    nowhere, to the next one, then to the objects of the next-emptiest sector, and so on
    (`_levels`): the paper's "searches another object", in the order the chain makes its
    first choice in. A query free within the focus but blocked beyond it goes on to what
    blocks it there; a free query the hook refuses, to the objects the arm would hit. Each
    query is expanded once per set of chain members shutting some of its bins, so a
    decision asks the hook at most once per object and ends well within its budget.
    """
    answers: dict[int, str | None] = {}
    tried: set[tuple[int, int]] = set()
    around: dict[int, int] = {}

    def ask(q: int) -> str | None:
        if q not in answers:
            answers[q] = feasible(model, remaining, q)
        return answers[q]

    def chain(q: int, in_chain: int, for_arm: bool) -> tuple[int, bool] | None:
        budget.spend()
        if q not in around:
            around[q] = reduce(or_, model.grasp_masks[q], 0)
        key = (q, in_chain & around[q])
        if key in tried:
            return None
        tried.add(key)
        below = in_chain | (1 << q)
        others = remaining & ~below
        for count, masks in _levels(model, q, others, model.near(q, d_max), in_chain):
            steps: list[tuple[list[int], bool]] = []
            if count == 0 and not all(masks):
                why = ask(q)
                if why is None:
                    return q, for_arm
                # the arm, not the gripper, is in the way: what it would hit comes out first
                steps.append((arm_blockers(model, why, others, q), True))
            # the sector's blockers; at count 0, those the focus hid
            steps.append((_nearest(model, q, reduce(or_, masks, 0)), for_arm))
            for nexts, arm in steps:
                for c in nexts:
                    found = chain(c, below, arm)
                    if found is not None:
                        return found
        return None

    found = chain(model.target, 0, False)
    return (None, False) if found is None else found


def decide_untested(model: GraspModel, remaining: int, d_max: float, budget: Budget) -> int | None:
    """The chain of [20]: from the target through the nearest object of each query's H_G
    sector, until a query is free within the focus, taken without asking the arm. Objects
    already in the chain are not counted as obstacles of later queries, which keeps it acyclic."""

    def chain(q: int, in_chain: int) -> int | None:
        budget.spend()
        counted = remaining & ~in_chain & model.near(q, d_max)
        hg = model.h_g(q, counted)
        if hg == INF:
            return None
        if hg == 0:
            return q
        for c in _nearest(model, q, model.sector_blockers(q, counted)):
            found = chain(c, in_chain | (1 << q))
            if found is not None:
                return found
        return None

    return chain(model.target, 0)


def next_removal(
    model: GraspModel, remaining: int, d_max: float, feasible: Feasibility | None, planner: PlannerConfig
) -> tuple[int | None, int, bool]:
    """One online decision, as a robot re-planning after every removal makes it: (object,
    checks, whether it comes out for the arm)."""
    budget = Budget(planner.local.max_checks)
    if feasible is None:
        q, for_arm = decide_untested(model, remaining, d_max, budget), False
        if q is None and d_max < model.farthest(model.target):
            q = decide_untested(model, remaining, INF, budget)
        return q, budget.used, for_arm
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
