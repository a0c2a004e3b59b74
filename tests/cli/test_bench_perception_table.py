"""`bench perception`'s table: the cup yaw and CPU time columns, and older results without them."""

from __future__ import annotations

from shelfpick.bench.perception import PerceptionBench, table
from tests.helpers import PERCEPTION_FIGURES

SUMMARY = PERCEPTION_FIGURES | {
    "detector": "hybrid",
    "n": 8,
    "time_median_s": 0.2,
    "time_p95_s": 0.3,
    "cups": 4,
    "cups_as_cups": 3,
}


def cells(summary: dict) -> dict[str, str]:
    header, _, row = table(PerceptionBench([], [summary], {})).splitlines()
    return dict(zip((h.strip() for h in header.strip("|").split("|")), (c.strip() for c in row.strip("|").split("|"))))


def test_the_cup_yaw_errors_and_the_count_off_are_shown():
    row = cells(SUMMARY | {"cup_yaw_median_deg": 1.3, "cup_yaw_p95_deg": 19.0, "cup_yaws_off": 1})
    assert row["cup yaw median / p95"] == "1.3° / 19.0°"
    assert row["cup yaws off"] == "1 of 3"


def test_a_summary_from_before_the_cup_yaw_columns_still_renders():
    row = cells(SUMMARY)
    assert row["cup yaw median / p95"] == "– / –"
    assert row["cup yaws off"] == "0 of 3"


def test_the_cpu_time_per_frame_is_shown_beside_the_wall_time():
    row = cells(SUMMARY | {"cpu_median_s": 0.151, "cpu_p95_s": 0.2849})
    assert row["time per frame median / p95"] == "200 ms / 300 ms"
    assert row["CPU per frame median / p95"] == "151 ms / 285 ms"


def test_a_summary_from_before_the_cpu_column_still_renders():
    assert cells(SUMMARY)["CPU per frame median / p95"] == "– / –"
