"""`global` (GlobalSearch, the paper's Alg. 2) and `global-heuristic` (Alg. 2 with Sec. III-D's cost).

A tree search for the fewest removals over the set of objects still on the shelf, in two
rounds (docs/model.md, "global"):

1. Alg. 2 as the paper has it: a node's children are the objects that look free (H_G = 0)
   within the node's focus radius d_max = |p_last removed - p_target|, and duplicate states
   are pruned.
2. Only when that tree is exhausted, the same search again with the focus lifted: children
   are the objects graspable under the full model among those that can matter (what blocks
   the target's graspable bins, transitively, and what the arm would hit), so every path is
   valid under the model. The hook may refuse at most `max_refusals` goal sets here.

In both, a node is a state, so a goal is judged as a set: the target is asked first in the
state the set leaves (no order of the set changes that state), then the orders of the set are
searched for one the hook accepts at every step (`find_order`), so pruning a state reached
first by an order the arm cannot carry out no longer loses the plan. When the hook refuses,
the objects it names as in the arm's way become children of the goal node, marked as added
for the arm. The focus still makes round 1 miss plans that exist, and round 2 is bounded:
neither variant is exact.
"""

from __future__ import annotations

import heapq
from collections import deque
from dataclasses import dataclass

from shelfpick.config import PlannerConfig
from shelfpick.planning.algorithms.budget import Budget, BudgetExceeded
from shelfpick.planning.feasibility import Feasibility, RefusalMemo, arm_blockers, find_order
from shelfpick.planning.model import INF, GraspModel, bits
from shelfpick.planning.plan import SearchOutcome


def _target_blocking(model: GraspModel) -> list[int]:
    """Per object, how many of the target's graspable bins it blocks: the frontier order."""
    t = model.target
    return [sum(1 for m in model.grasp_masks[t] if m >> o & 1) for o in range(model.n)]


def _closure(model: GraspModel, start: int) -> int:
    """`start` and every object blocking a graspable bin of one of them, transitively (the
    target left out: it comes out last). Nothing outside the closure of the target can
    change whether any object of the closure is graspable."""
    tbit = 1 << model.target
    found, todo = start & ~tbit, list(bits(start))
    while todo:
        q = todo.pop()
        for m in model.grasp_masks[q]:
            new = m & ~found & ~tbit
            found |= new
            todo.extend(bits(new))
    return found


Node = tuple[int, tuple[int, ...], float, int]  # still on the shelf, removed so far, focus radius, added for the arm


class _Refused(Exception):
    """Round 2's hook refused more goal sets than `max_refusals` allows."""


@dataclass
class _Goal:
    """What judging a goal state gave: a plan the hook accepts, or the objects still on the
    shelf that its refusals named (nearest to the refused object first)."""

    plan: list[int] | None
    named: list[int]
    why: str | None


class _Search:
    def __init__(self, model: GraspModel, feasible: Feasibility, planner: PlannerConfig, heuristic: bool):
        self.model, self.feasible, self.heuristic = model, feasible, heuristic
        self.budget = Budget(planner.global_.max_nodes, planner.global_.time_limit_s)
        self.max_orders = planner.global_.max_orders
        self.max_refusals = planner.global_.max_refusals
        self.memo = RefusalMemo(model)  # shared by both rounds: a refusal holds in either
        self.weight = _target_blocking(model)
        self.last_refusal: str | None = None

    def judge(self, remaining: int, seq: tuple[int, ...]) -> _Goal:
        """Whether some order of the objects `seq` removed, then the target, passes the hook."""
        model, t = self.model, self.model.target
        why = self.memo.ask(self.feasible, remaining, t)
        if why is not None:
            return _Goal(None, arm_blockers(model, why, remaining, t), why)
        met: list[tuple[int, str]] = []
        chosen = model.all & ~remaining
        order, why = find_order(model, chosen, list(seq), self.feasible, self.max_orders, self.memo, met)
        if order is not None:
            return _Goal(order, [], None)
        named: list[int] = []
        for q, refusal in met:
            named += [b for b in arm_blockers(model, refusal, remaining, q) if b not in named]
        return _Goal(None, named, why)

    def round(self, widened: bool) -> SearchOutcome | None:
        """One tree search from the full shelf; None when its tree is exhausted."""
        model, t = self.model, self.model.target
        tbit = 1 << t
        relevant = _closure(model, tbit)
        arm_only = 0  # objects relevant only because a refusal named them
        seen = {model.all}
        heap: list[tuple[float, int, Node]] = []
        fifo: deque[Node] = deque()
        counter = 0
        refusals = 0

        def add(node: Node, parent_hg: float) -> None:
            nonlocal counter
            if node[0] in seen:
                return
            seen.add(node[0])
            if self.heuristic:
                counter += 1
                heapq.heappush(heap, (model.lower_bound(node[0]) + parent_hg, counter, node))
            else:
                fifo.append(node)

        hg_root = model.lower_bound()
        root: Node = (model.all, (), INF if widened else model.farthest(t), 0)
        if self.heuristic:
            heap.append((hg_root + hg_root, 0, root))
        else:
            fifo.append(root)
        while heap or fifo:
            self.budget.spend()
            remaining, seq, d_max, arm = heapq.heappop(heap)[2] if self.heuristic else fifo.popleft()
            hg_here = model.lower_bound(remaining)
            if model.h_g(t, remaining & model.near(t, d_max)) == 0 and model.graspable(t, remaining):
                goal = self.judge(remaining, seq)
                if goal.plan is not None:
                    for_arm = arm | sum(1 << i for i in goal.plan if arm_only >> i & 1)
                    return SearchOutcome(
                        goal.plan, self.budget.used, for_arm=[i for i in goal.plan if for_arm >> i & 1]
                    )
                self.last_refusal = goal.why
                if widened:
                    refusals += 1
                    if refusals > self.max_refusals:
                        raise _Refused(f"the feasibility check refused {refusals} goal sets (last: {goal.why})")
                    named = sum(1 << b for b in goal.named)
                    grown = _closure(model, named) & ~relevant
                    arm_only |= grown
                    relevant |= grown
                # What the arm would hit comes out next, as a child of this goal node.
                for b in goal.named:
                    if model.graspable(b, remaining) and not self.memo.never >> b & 1:
                        add((remaining & ~(1 << b), seq + (b,), float(model.dist[b, t]), arm | (1 << b)), hg_here)
            if widened:
                pool = remaining & relevant & ~tbit & ~self.memo.never
                children = [o for o in bits(pool) if model.graspable(o, remaining)]
            else:
                children = [o for o in bits(remaining & ~tbit) if model.h_g(o, remaining & model.near(o, d_max)) == 0]
            children.sort(key=lambda o: (-self.weight[o], model.id_order[o]))
            for o in children:
                add((remaining & ~(1 << o), seq + (o,), float(model.dist[o, t]), arm | (arm_only & 1 << o)), hg_here)
        return None

    def run(self) -> SearchOutcome:
        try:
            for widened in (False, True):
                found = self.round(widened)
                if found is not None:
                    return found
        except (BudgetExceeded, _Refused) as exc:
            return SearchOutcome(None, self.budget.used, str(exc))
        last = f" (last refusal: {self.last_refusal})" if self.last_refusal else ""
        return SearchOutcome(
            None, self.budget.used, f"search exhausted after {self.budget.used} nodes without a valid plan{last}"
        )


def plan_global(model: GraspModel, feasible: Feasibility, planner: PlannerConfig) -> SearchOutcome:
    return _Search(model, feasible, planner, heuristic=False).run()


def plan_global_heuristic(model: GraspModel, feasible: Feasibility, planner: PlannerConfig) -> SearchOutcome:
    return _Search(model, feasible, planner, heuristic=True).run()
