"""Node and time budgets shared by the search planners, so every one stops the same way."""

from __future__ import annotations

import time


class BudgetExceeded(Exception):
    pass


class Budget:
    """Counts work; raises BudgetExceeded past max_nodes or time_limit_s (checked every few nodes)."""

    _CLOCK_EVERY = 64  # reading the clock on every node would cost more than the node itself

    def __init__(self, max_nodes: int, time_limit_s: float | None = None):
        self.max_nodes = max_nodes
        self.deadline = None if time_limit_s is None else time.perf_counter() + time_limit_s
        self.used = 0

    def spend(self) -> None:
        self.used += 1
        if self.used > self.max_nodes:
            raise BudgetExceeded(f"search budget of {self.max_nodes} nodes exhausted")
        if self.deadline is not None and self.used % self._CLOCK_EVERY == 0 and time.perf_counter() > self.deadline:
            raise BudgetExceeded(f"time limit reached after {self.used} nodes")
