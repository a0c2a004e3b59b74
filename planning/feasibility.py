"""The paper's MotionPlanning(·) hook: may this object be taken out of this state, and if
not, why?

Planners call it before they accept a removal (Alg. 1 line 5, Alg. 2 line 23). Without a
robot the answer is the full-model graspability check; the simulator plugs in a checker
that also asks the motion planner, and reports the time it spent there. A refusal may say
why (`Refusal`): the objects the arm or the object in its hand would hit, or that the arm
cannot take the object at all; planners then know what to take out first, which is the
paper's "when motion planning fails, LocalSearch searches another object" made concrete.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Protocol, runtime_checkable

from shelfpick.planning.model import GraspModel


class Refusal(str):
    """A refusal that says why. `blockers`: ids of objects still on the shelf that the arm's
    links or the held object would hit on the best motion the hook tried; the hook's promise
    is that it refuses the object in every state that keeps all of them (planners prune on
    it). `unreachable`: the arm cannot take the object even from an otherwise empty shelf, so
    no removal ever helps. A plain string is a refusal that says neither."""

    blockers: tuple[str, ...]
    unreachable: bool

    def __new__(cls, text: str, blockers: Iterable[str] = (), unreachable: bool = False) -> Refusal:
        self = super().__new__(cls, text)
        self.blockers = tuple(blockers)
        self.unreachable = unreachable
        return self


def arm_blockers(model: GraspModel, why: str | None, remaining: int, q: int) -> list[int]:
    """The objects a refusal of q names as in the arm's way, still in `remaining` (never q or
    the target, which comes out last), nearest to q first (ties: smaller id)."""
    if not isinstance(why, Refusal):
        return []
    index = {oid: i for i, oid in enumerate(model.ids)}
    found = {index[b] for b in why.blockers if b in index}
    found = {i for i in found if remaining >> i & 1 and i not in (q, model.target)}
    return sorted(found, key=lambda i: (model.dist[q, i], model.id_order[i]))


def never_removable(why: str | None) -> bool:
    """Whether a refusal says the arm cannot take the object from any state."""
    return isinstance(why, Refusal) and why.unreachable


class Feasibility(Protocol):
    motion_time_s: float

    def __call__(self, model: GraspModel, remaining: int, q: int) -> str | None:
        """None when q can be removed from the state `remaining`, else the reason it cannot
        (a `Refusal` where the hook knows which objects stand in the arm's way)."""


class ModelFeasibility:
    """The full-model check alone: q has a graspable bin free of every remaining object."""

    motion_time_s = 0.0

    def __call__(self, model: GraspModel, remaining: int, q: int) -> str | None:
        if model.graspable(q, remaining):
            return None
        return f"{model.ids[q]!r} is not graspable in this state"


def first_refusal(model: GraspModel, sequence: list[int], feasible: Feasibility) -> tuple[int, str] | None:
    """Run the hook over a whole plan, in order: (step, refusal) of the first step it refuses,
    or None when every step passes."""
    remaining = model.all
    for step, q in enumerate(sequence):
        why = feasible(model, remaining, q)
        if why is not None:
            return step, why
        remaining &= ~(1 << q)
    return None


@runtime_checkable
class ReachCheck(Protocol):
    """A hook that can also tell, once per object, that the arm can never take it (a robot's
    reach), so that a planner reports such a target infeasible rather than searching on."""

    def unreachable(self, model: GraspModel, q: int) -> str | None:
        """Why the arm can never take q whatever is removed, or None."""
        ...

    def beyond_reach(self, model: GraspModel, q: int) -> str | None:
        """`unreachable`'s answer where it is known without planning a motion (a reach map),
        else None."""
        ...


def target_unreachable(model: GraspModel, feasible: Feasibility | None) -> str | None:
    """Why the hook's arm can never take the target, or None (also when the hook cannot say)."""
    if isinstance(feasible, ReachCheck):
        return feasible.unreachable(model, model.target)
    return None


class TargetUnreachable(Exception):
    """The hook found, inside a search, that the arm can never take the target."""


class WatchedTarget:
    """The hook as a search sees it, ending the search (`TargetUnreachable`) the first time it
    refuses the target as never removable.

    Why not ask first: whether the arm can take the target from an otherwise empty shelf costs a
    grasp's motion plan, and a target the hook accepts in any state is known to be reachable
    without it (a motion free among more objects is free among fewer). The hook answers that
    question anyway the first time it refuses the target (a refusal's explanation), so asking
    it only then costs nothing where a plan is found and finds an unreachable target as soon
    as the eager question did."""

    def __init__(self, hook: Feasibility):
        self.hook = hook

    @property
    def motion_time_s(self) -> float:
        return self.hook.motion_time_s

    @motion_time_s.setter
    def motion_time_s(self, value: float) -> None:
        self.hook.motion_time_s = value

    def __call__(self, model: GraspModel, remaining: int, q: int) -> str | None:
        why = self.hook(model, remaining, q)
        if q == model.target and never_removable(why):
            raise TargetUnreachable(why)
        return why


def check_sequence(model: GraspModel, sequence: list[int], feasible: Feasibility) -> str | None:
    """Run the hook over a whole plan, in order; None when every step passes."""
    refused = first_refusal(model, sequence, feasible)
    return None if refused is None else refused[1]


class RefusalMemo:
    """What a search learnt from the hook's refusals, to refuse again without asking it: per
    object, the sets of objects whose presence refuses it (`Refusal.blockers`; the target,
    always present until it comes out last, is left out of them), and the objects the arm can
    never take."""

    def __init__(self, model: GraspModel):
        self.model = model
        self.masks: dict[int, list[tuple[int, str]]] = {}
        self.never = 0

    def learn(self, remaining: int, q: int, why: str) -> None:
        if never_removable(why):
            self.never |= 1 << q
        elif isinstance(why, Refusal) and why.blockers:
            index = {oid: i for i, oid in enumerate(self.model.ids)}
            mask = sum(1 << index[b] for b in set(why.blockers) if b in index and index[b] != self.model.target)
            self.masks.setdefault(q, []).append((mask, why))

    def known(self, remaining: int, q: int) -> str | None:
        """A refusal learnt earlier that covers q in this state, or None."""
        if self.never >> q & 1:
            return f"{self.model.ids[q]!r} cannot be taken by the arm from any state"
        return next((why for mask, why in self.masks.get(q, ()) if mask & remaining == mask), None)

    def ask(self, feasible: Feasibility, remaining: int, q: int) -> str | None:
        """The hook's answer, or a learnt refusal that makes asking it unnecessary."""
        why = self.known(remaining, q)
        if why is not None:
            return why
        why = feasible(self.model, remaining, q)
        if why is not None:
            self.learn(remaining, q, why)
        return why


def find_order(
    model: GraspModel,
    chosen: int,
    preferred: list[int],
    feasible: Feasibility,
    max_states: int,
    memo: RefusalMemo | None = None,
    met: list[tuple[int, str]] | None = None,
) -> tuple[list[int] | None, str | None]:
    """An order removing the set `chosen`, then the target, that the hook accepts at every step.

    The model's greedy order is tried first; when the hook refuses a step (the arm, not the
    gripper, runs into a neighbour) another member of the set may come out first and make
    room, so the orders are searched depth first, over at most `max_states` states. Returns
    (order, None) or (None, the last refusal). With `memo`, refusals it has learnt are not
    asked again; `met`, when given, collects every (object, refusal) met on the way, so a
    caller can see all the objects the arm would hit, not only the last refusal's.
    """
    memo = memo or RefusalMemo(model)
    rank = {q: i for i, q in enumerate(preferred)}
    dead: set[int] = set()
    last: str | None = None
    visited = 0

    def dfs(remaining: int, todo: int) -> list[int] | None:
        nonlocal last, visited
        if remaining in dead or visited >= max_states:
            return None
        visited += 1
        if not todo:
            why = memo.ask(feasible, remaining, model.target)
            if why is None:
                return [model.target]
            last = why
            if met is not None:
                met.append((model.target, why))
        else:
            members = sorted((q for q in range(model.n) if todo >> q & 1), key=lambda q: rank.get(q, model.n + q))
            for q in members:
                if not model.graspable(q, remaining):
                    continue
                why = memo.ask(feasible, remaining, q)
                if why is not None:
                    last = why
                    if met is not None:
                        met.append((q, why))
                    continue
                rest = dfs(remaining & ~(1 << q), todo & ~(1 << q))
                if rest is not None:
                    return [q, *rest]
        dead.add(remaining)
        return None

    order = dfs(model.all, chosen)
    return order, (None if order is not None else last or "no member of the set can come out first")
