"""`global` (GlobalSearch, the paper's Alg. 2) and `global-heuristic` (Alg. 2 with Sec. III-D's cost).

A tree search for the fewest removals over the set of objects still on the shelf. A node's
children are the objects that look free (H_G = 0) within the node's focus radius
d_max = |p_last removed - p_target|, and duplicate states are pruned.

A node is a state, so a goal (the target graspable there) is judged as a set of removals, not
as the one path that reached it first: the target is asked first in the state the set leaves
(every order of the set leaves that state), then the orders of the set are searched for one
the hook accepts at every step (`find_order`, at most `max_orders` states). Judging the path
alone lost plans: the state was reached first by an order the arm could not carry out, and
pruning dropped the order it could. When the hook refuses, the objects it names as in the
arm's way become children of the goal node, marked as added for the arm.

An object free under the full model is free within any focus, so the tree reaches every state
that valid removals reach; the focus only adds children that are not truly free, whose paths
a goal's set judgement then orders or rejects. What is not exact: the node budget, the orders
searched per goal, and BFS's first plan found among equally short ones.
"""

from __future__ import annotations

import heapq
from collections import deque
from dataclasses import dataclass

from shelfpick.config import PlannerConfig
from shelfpick.planning.algorithms.budget import Budget, BudgetExceeded
from shelfpick.planning.feasibility import Feasibility, RefusalMemo, arm_blockers, find_order
from shelfpick.planning.model import GraspModel, bits
from shelfpick.planning.plan import SearchOutcome


def _target_blocking(model: GraspModel) -> list[int]:
    """Per object, how many of the target's graspable bins it blocks: the frontier order."""
    t = model.target
    return [sum(1 for m in model.grasp_masks[t] if m >> o & 1) for o in range(model.n)]


Node = tuple[int, tuple[int, ...], float, int]  # still on the shelf, removed so far, focus radius, added for the arm


@dataclass
class Goal:
    """A goal state judged: a plan the hook accepts (the removals in an order it took, then
    the target), or the objects still on the shelf that its refusals named (those of the
    target's refusal nearest it first, then those of the members' refusals) and the last
    refusal."""

    plan: list[int] | None
    named: list[int]
    why: str | None


def judge_goal(
    model: GraspModel, remaining: int, path: tuple[int, ...], feasible: Feasibility, max_orders: int, memo: RefusalMemo
) -> Goal:
    """Whether some order of the objects removed to leave `remaining` (the path's first),
    then the target, passes the hook at every step."""
    t = model.target
    why = memo.ask(feasible, remaining, t)
    if why is not None:
        return Goal(None, arm_blockers(model, why, remaining, t), why)
    met: list[tuple[int, str]] = []
    order, why = find_order(model, model.all & ~remaining, list(path), feasible, max_orders, memo, met)
    if order is not None:
        return Goal(order, [], None)
    named: list[int] = []
    for q, refusal in met:
        named += [b for b in arm_blockers(model, refusal, remaining, q) if b not in named]
    return Goal(None, named, why)


def _search(model: GraspModel, feasible: Feasibility, planner: PlannerConfig, heuristic: bool) -> SearchOutcome:
    t = model.target
    tbit = 1 << t
    budget = Budget(planner.global_.max_nodes, planner.global_.time_limit_s)
    memo = RefusalMemo(model)
    weight = _target_blocking(model)
    seen = {model.all}
    counter = 0
    last_refusal: str | None = None
    root: Node = (model.all, (), model.farthest(t), 0)
    # global-heuristic pops the node of least cost first, global the oldest one
    heap: list[tuple[float, int, Node]] = []
    fifo: deque[Node] = deque()

    def add(node: Node, parent_hg: float) -> None:
        nonlocal counter
        if node[0] in seen:
            return
        seen.add(node[0])
        if heuristic:
            counter += 1
            heapq.heappush(heap, (model.lower_bound(node[0]) + parent_hg, counter, node))
        else:
            fifo.append(node)

    if heuristic:
        hg_root = model.lower_bound()
        heap.append((hg_root + hg_root, 0, root))
    else:
        fifo.append(root)
    try:
        while heap or fifo:
            budget.spend()
            remaining, seq, d_max, arm = heapq.heappop(heap)[2] if heuristic else fifo.popleft()
            hg_here = model.lower_bound(remaining)
            if model.graspable(t, remaining):
                goal = judge_goal(model, remaining, seq, feasible, planner.global_.max_orders, memo)
                if goal.plan is not None:
                    return SearchOutcome(goal.plan, budget.used, for_arm=[i for i in goal.plan if arm >> i & 1])
                last_refusal = goal.why
                # what the arm would hit comes out next, as a child of this goal node
                for b in goal.named:
                    if model.graspable(b, remaining) and not memo.never >> b & 1:
                        add((remaining & ~(1 << b), seq + (b,), float(model.dist[b, t]), arm | (1 << b)), hg_here)
            children = [
                o for o in bits(remaining & ~tbit & ~memo.never) if model.h_g(o, remaining & model.near(o, d_max)) == 0
            ]
            children.sort(key=lambda o: (-weight[o], model.id_order[o]))
            for o in children:
                add((remaining & ~(1 << o), seq + (o,), float(model.dist[o, t]), arm), hg_here)
    except BudgetExceeded as exc:
        return SearchOutcome(None, budget.used, str(exc))
    last = f" (last refusal: {last_refusal})" if last_refusal else ""
    return SearchOutcome(None, budget.used, f"search exhausted after {budget.used} nodes without a valid plan{last}")


def plan_global(model: GraspModel, feasible: Feasibility, planner: PlannerConfig) -> SearchOutcome:
    return _search(model, feasible, planner, heuristic=False)


def plan_global_heuristic(model: GraspModel, feasible: Feasibility, planner: PlannerConfig) -> SearchOutcome:
    return _search(model, feasible, planner, heuristic=True)
