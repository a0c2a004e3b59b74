"""`optimal`: the exact fewest-removals planner (this project's own; not in the paper).

Graspability is monotone: taking an object out never blocks another. So a *set* S of
obstacles can be removed in some order iff greedily removing whatever in S is graspable
empties S, and K* is the size of the smallest such set that also frees the target. The
search runs over these sets, best-first on a consistent lower bound:

* it starts from the target's minimal blocking sets (one per free-able target direction);
* a set whose greedy removal gets stuck on members T is repaired by branching on which
  member t of T is taken out first and by which of t's minimal blocking sets m (m ∩ T = ∅);
  every valid superset of S contains one such S ∪ m, so nothing optimal is lost;
* f = |S| + the smallest repair, which never overestimates, so the first unstuck set
  popped is optimal, and an exhausted queue proves that no plan exists.

Blocking sets that contain the target (it must come out last) or an object that can never
be removed are dropped up front.
"""

from __future__ import annotations

import heapq

from shelfpick.config import PlannerConfig
from shelfpick.planning.algorithms.budget import Budget, BudgetExceeded
from shelfpick.planning.feasibility import Feasibility, RefusalMemo, arm_blockers, find_order
from shelfpick.planning.model import GraspModel, bits
from shelfpick.planning.plan import SearchOutcome


def usable_masks(model: GraspModel) -> list[list[int]]:
    """Per object, the minimal blocking sets that a plan could actually clear."""
    tbit = 1 << model.target
    masks = [[m for m in model.min_masks[o] if o == model.target or not m & tbit] for o in range(model.n)]
    removable = sum(1 << o for o in range(model.n) if masks[o])
    while True:
        for o in range(model.n):
            masks[o] = [m for m in masks[o] if m & ~removable == 0]
        now = sum(1 << o for o in range(model.n) if masks[o])
        if now == removable:
            return masks
        removable = now


def greedy_removal(masks: list[list[int]], chosen: int) -> tuple[list[int], int]:
    """Remove members of `chosen` while any is graspable; returns (order, stuck members)."""
    done, pending, order = 0, chosen, []
    progress = True
    while pending and progress:
        progress = False
        for o in bits(pending):
            if any(m & ~done == 0 for m in masks[o]):
                done |= 1 << o
                pending &= ~(1 << o)
                order.append(o)
                progress = True
    return order, pending


def plan_optimal(model: GraspModel, feasible: Feasibility, planner: PlannerConfig) -> SearchOutcome:
    budget = Budget(planner.optimal.max_nodes, planner.optimal.time_limit_s)
    target = model.target
    masks = usable_masks(model)
    if not masks[target]:
        why = (
            "the target " + model.no_direction_reason(target)
            if not model.graspable_bins[target]
            else "every graspable direction of the target is blocked by an object that can never be removed"
        )
        return SearchOutcome(None, 0, why, proven_infeasible=True)

    memo = RefusalMemo(model)
    # Every plan ends with the target alone in a shelf emptied of what was removed; if the
    # hook refuses even the emptiest state, no removal set helps (obstacles only ever add
    # collisions), so say so now rather than after refusing every set one by one.
    alone = memo.ask(feasible, 1 << target, target)
    if alone is not None:
        return SearchOutcome(
            None, 0, f"the target cannot be taken even with every other object gone ({alone})", proven_infeasible=True
        )

    # (removed, stuck?, push count, chosen, stuck, order, added for the arm): a removal set,
    # its greedy order, and which of its members are there because the hook asked for them
    heap: list[tuple[int, int, int, int, int, list[int], int]] = []
    seen: set[int] = set()
    counter = 0

    def push(chosen: int, arm: int) -> None:
        nonlocal counter
        if chosen in seen or chosen & memo.never:  # a set the arm could never empty
            return
        seen.add(chosen)
        order, stuck = greedy_removal(masks, chosen)
        size = chosen.bit_count()
        if stuck:
            extra = min(
                ((m & ~chosen).bit_count() for t in bits(stuck) for m in masks[t] if not m & stuck), default=None
            )
            if extra is None:  # no member of the stuck set can ever come out first
                return
            key = (size + extra, 1)
        else:
            key = (size, 0)
        counter += 1
        heapq.heappush(heap, (*key, counter, chosen, stuck, order, arm))

    hook_rejected: str | None = None
    refusals = 0
    try:
        for m in masks[target]:
            push(m, 0)
        while heap:
            budget.spend()
            _, is_stuck, _, chosen, stuck, order, arm = heapq.heappop(heap)
            if is_stuck:
                # every valid superset removes some stuck member t first, through one of its
                # minimal blocking sets m clear of the other stuck members; what a member added
                # for the arm needs is there for the arm too
                for t in bits(stuck):
                    for m in masks[t]:
                        if not m & stuck:
                            push(chosen | m, arm | (m & ~chosen if arm >> t & 1 else 0))
                continue
            # The target comes out last, with exactly this set gone: when the hook refuses it
            # there, no order of the set helps, and the objects it names are the only ones
            # worth adding (it refuses whenever all of them stay).
            final = model.all & ~chosen
            refused = memo.ask(feasible, final, target)
            widen: list[int] | None = arm_blockers(model, refused, final, target) if refused is not None else None
            if refused is None:
                plan, refused = find_order(model, chosen, order, feasible, planner.optimal.max_orders, memo)
                if plan is not None:
                    return SearchOutcome(plan, budget.used, for_arm=[i for i in plan if arm >> i & 1])
            # The hook (a motion planner) refused a step the model allows: taking out one
            # more object may clear the way, so widen this set by one.
            hook_rejected = refused
            refusals += 1
            if refusals > planner.optimal.max_refusals:
                return SearchOutcome(
                    None, budget.used, f"the feasibility check refused {refusals} plans (last: {refused})"
                )
            for o in widen or bits(model.all & ~chosen & ~(1 << target)):
                if masks[o]:
                    push(chosen | (1 << o), arm | (1 << o))
    except BudgetExceeded as exc:
        return SearchOutcome(None, budget.used, str(exc))
    if hook_rejected:
        return SearchOutcome(
            None, budget.used, f"every model-valid plan was refused by the feasibility check (last: {hook_rejected})"
        )
    return SearchOutcome(
        None,
        budget.used,
        f"exhaustive search over {len(seen)} removal sets: none frees the target",
        proven_infeasible=True,
    )
