"""`global` (GlobalSearch, the paper's Alg. 2) and `global-heuristic` (Alg. 2 with Sec. III-D's cost).

A tree search over the set of objects still on the shelf. A node's children are the objects
that look free (H_G = 0) within the node's focus radius d_max = |p_last removed - p_target|;
duplicate states are pruned, and the first goal whose whole plan passes the feasibility
check is returned. When the hook refuses a step because the arm would hit other objects
(`Refusal.blockers`), those of them the model lets come out there become children of the
node the step was refused at, marked as added for the arm. Because children are only free *within the focus*, a path can be
invalid, and pruning by state can drop the valid path to it: neither variant is exact.
"""

from __future__ import annotations

import heapq
from collections import deque

from shelfpick.config import PlannerConfig
from shelfpick.planning.algorithms.budget import Budget, BudgetExceeded
from shelfpick.planning.feasibility import Feasibility, arm_blockers, first_refusal
from shelfpick.planning.model import GraspModel, bits
from shelfpick.planning.plan import SearchOutcome


def _target_blocking(model: GraspModel) -> list[int]:
    """Per object, how many of the target's graspable bins it blocks: the frontier order."""
    t = model.target
    return [sum(1 for m in model.grasp_masks[t] if m >> o & 1) for o in range(model.n)]


Node = tuple[int, tuple[int, ...], float, int]  # still on the shelf, removed so far, focus radius, added for the arm


def _search(model: GraspModel, feasible: Feasibility, planner: PlannerConfig, heuristic: bool) -> SearchOutcome:
    t = model.target
    tbit = 1 << t
    budget = Budget(planner.global_.max_nodes, planner.global_.time_limit_s)
    weight = _target_blocking(model)
    seen = {model.all}
    counter = 0
    root: Node = (model.all, (), model.farthest(t), 0)
    # global-heuristic pops the node of least cost first, global the oldest one
    heap: list[tuple[float, int, Node]] = []
    fifo: deque[Node] = deque()

    def add(node: Node, parent_hg: float) -> None:
        nonlocal counter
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
            if model.h_g(t, remaining & model.near(t, d_max)) == 0:
                plan = list(seq) + [t]
                if model.check_plan(plan) is None:
                    refused = first_refusal(model, plan, feasible)
                    if refused is None:
                        return SearchOutcome(plan, budget.used, for_arm=[i for i in plan if arm >> i & 1])
                    # The arm cannot take plan[step] where the plan has it: the objects it
                    # names become children of the node it was refused at, as removals that
                    # the model allows there.
                    step, why = refused
                    state = model.all & ~sum(1 << i for i in plan[:step])
                    for b in arm_blockers(model, why, state, plan[step]):
                        child = state & ~(1 << b)
                        if child in seen or not model.graspable(b, state):
                            continue
                        seen.add(child)
                        add(
                            (child, tuple(plan[:step]) + (b,), float(model.dist[b, t]), arm | (1 << b)),
                            model.lower_bound(state),
                        )
            hg_here = model.lower_bound(remaining)
            children = [o for o in bits(remaining & ~tbit) if model.h_g(o, remaining & model.near(o, d_max)) == 0]
            children.sort(key=lambda o: (-weight[o], model.id_order[o]))
            for o in children:
                child = remaining & ~(1 << o)
                if child in seen:
                    continue
                seen.add(child)
                add((child, seq + (o,), float(model.dist[o, t]), arm), hg_here)
    except BudgetExceeded as exc:
        return SearchOutcome(None, budget.used, str(exc))
    return SearchOutcome(None, budget.used, f"search exhausted after {budget.used} nodes without a valid plan")


def plan_global(model: GraspModel, feasible: Feasibility, planner: PlannerConfig) -> SearchOutcome:
    return _search(model, feasible, planner, heuristic=False)


def plan_global_heuristic(model: GraspModel, feasible: Feasibility, planner: PlannerConfig) -> SearchOutcome:
    return _search(model, feasible, planner, heuristic=True)
