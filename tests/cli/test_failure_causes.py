"""The failure-cause tally under every benchmark table: the kind of failure, not its details."""

from __future__ import annotations

from shelfpick.bench.stats import failure_causes


def test_causes_are_counted_by_their_last_clause_without_details():
    rows = [
        {"success": False, "cause": "robust: no plan (exhaustive search over 1 removal sets: none frees the target)"},
        {"success": False, "cause": "local: no plan (exhaustive search over 3 removal sets: none frees the target)"},
        {"success": False, "cause": "o1: cannot pull it out: straight segment collides with o1"},
        {"success": False, "cause": "target: no IK along the straight segment (24/34 (nested))"},
        {"success": False, "cause": None},
        {"success": True, "cause": None},
    ]
    assert failure_causes(rows) == {
        "no plan": 2,
        "straight segment collides with o1": 1,
        "no IK along the straight segment": 1,
        "?": 1,
    }
