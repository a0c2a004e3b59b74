"""What a planner returns: one record type for every algorithm, the CLI and the benchmarks."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Literal

Status = Literal["ok", "infeasible", "failed"]


@dataclass
class PlanResult:
    algorithm: str
    target: str
    sequence: list[str]  # removal order, target last; empty when there is no plan
    valid: bool  # checked against the full model, never taken on trust
    status: Status
    reason: str | None = None  # why there is no plan (or why it was rejected)
    lower_bound: int | None = None  # H_G(target) at the start; None when the target has no graspable bin
    planning_time_s: float = 0.0
    nodes: int = 0  # search nodes expanded or chain queries made
    optimal: bool | None = None  # K == K*, when K* is known
    decision_times_s: list[float] = field(default_factory=list)  # online planners: one per removal
    motion_time_s: float = 0.0  # time spent in the feasibility hook's motion planner
    for_arm: list[str] = field(default_factory=list)  # removals the model alone did not ask for: the arm did

    @property
    def removed(self) -> int | None:
        """K: obstacles removed before the target."""
        return len(self.sequence) - 1 if self.sequence else None

    def to_json(self, scene_path: str | None = None) -> dict[str, Any]:
        d = asdict(self)
        return {
            "scene": scene_path,
            "algorithm": self.algorithm,
            "target": self.target,
            "sequence": self.sequence,
            "removed": self.removed,
            "valid": self.valid,
            "optimal": self.optimal,
            "lower_bound": self.lower_bound,
            "planning_time_s": self.planning_time_s,
            "status": self.status,
            "reason": self.reason,
            "nodes": self.nodes,
            "decision_times_s": d["decision_times_s"],
            "motion_time_s": self.motion_time_s,
            "tree_search_time_s": self.planning_time_s - self.motion_time_s,
            "for_arm": self.for_arm,
        }


@dataclass
class SearchOutcome:
    """An algorithm's raw answer before the runner checks it: indices, and what it cost."""

    sequence: list[int] | None
    nodes: int
    reason: str | None = None
    proven_infeasible: bool = False
    decision_times_s: list[float] = field(default_factory=list)
    for_arm: list[int] = field(default_factory=list)  # members of `sequence` added for the arm (a hook's refusal)
