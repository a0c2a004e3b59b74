"""`shelfpick report RUNS --results-page`: docs/results.md from small hand-made result files
(shaped as `bench planners` and `eval` write them), with the paper's values beside ours."""

from __future__ import annotations

import json

from click.testing import CliRunner

from shelfpick.bench.results_page import NOT_FOUND_NOTE, build_page
from shelfpick.cli.main import cli
from tests.helpers import PERCEPTION_FIGURES


def _planner_row(algo: str, n: int, success: float, k: float, time_s: float) -> dict:
    return {
        "algorithm": algo,
        "n": n,
        "instances": 2,
        "success_rate": success,
        "optimal_rate": success,
        "k_mean": k,
        "k_std": 0.5,
        "excess_k_mean": 0.0,
        "time_median_s": time_s,
        "time_p95_s": time_s * 2,
        "nodes_mean": 3.0,
        "decision_median_s": None,
    }


def _eval_row(algo: str, n: int, success: float, k: float) -> dict:
    return {
        "algorithm": algo,
        "n": n,
        "episodes": 2,
        "success_rate": success,
        "ci_low": 0.2,
        "ci_high": 1.0,
        "k_mean": k,
        "k_std": 0.25,
        "reachable": 2,
        "success_reachable": success,
        "planning_median_s": 0.01,
        "perception_median_s": 0.0,
        "wall_median_s": 5.0,
        "failure_causes": {},
    }


def _write(folder, settings, summary):
    folder.mkdir(parents=True)
    (folder / "results.json").write_text(json.dumps({"settings": settings, "summary": summary, "rows": []}))


def _runs(tmp_path):
    runs = tmp_path / "runs"
    _write(
        runs / "bench-planners",
        {"n": [7, 16], "instances": 2, "seed": 0, "algorithms": ["local", "global"], "width": 0.6},
        [
            _planner_row("local", 7, 0.5, 1.25, 0.00071),
            _planner_row("local", 16, 1.0, 3.5, 0.0019),
            _planner_row("global", 7, 1.0, 1.75, 0.00093),
            _planner_row("global", 16, 0.5, 2.0, 0.0027),
        ],
    )
    _write(
        runs / "eval-noise",
        {
            "n": [5, 8],
            "instances": 2,
            "seed": 0,
            "algorithms": ["local", "robust"],
            "perception": "noise",
            "workers": 2,
            "confidence": 0.95,
        },
        [
            _eval_row("local", 5, 0.5, 1.0),
            _eval_row("local", 8, 1.0, 2.5),
            _eval_row("robust", 5, 1.0, 1.5),
            _eval_row("robust", 8, 1.0, 2.25),
        ],
    )
    return runs


def test_page_has_the_papers_tables_with_paper_and_our_values(tmp_path):
    manual = tmp_path / "manual"
    manual.mkdir()
    (manual / "bench-sim.md").write_text("| hand | table |\n|---|---|\n| 1 | 2 |\n")
    page = build_page(_runs(tmp_path), tmp_path / "img", manual)

    assert "Table 2" in page and "Table 4" in page and "Table 3" in page
    planners = page.split("## Planning on generated scenes")[1].split("\n## ")[0]
    assert ("`shelfpick bench planners --n 7 16 --instances 2 --seed 0 --algo local global`") in planners
    assert "| global | 16 | 50% | n/f | 50% | 2.00 (0.50) | n/f | 2.70 ms | 4.810 s |" in planners  # ours, paper's
    assert "| local | 7 | 50% | n/f | 50% | 1.25 (0.50) | n/f | 0.71 ms | n/f |" in planners
    assert NOT_FOUND_NOTE in planners
    for png in ("fig10a_k_vs_n.png", "fig11_time_vs_n.png"):
        assert (tmp_path / "img" / png).stat().st_size > 0 and f"(img/{png})" in planners

    table4 = page.split("(the paper's Table 4)")[1].split("\n## ")[0]
    assert "--perception noise" in table4
    assert "| local | 1.00 (0.25) | 1.43 | 50% [20–100] | 93% | 2.50 (0.25) | 2.27 | 100% [20–100] | 83% |" in table4
    assert "| robust | 1.50 (0.25) | – | 100% [20–100] | – |" in table4

    sim = page.split("(the paper's Table 3, Fig. 10b)")[1].split("\n## ")[0]
    assert "Hand-written" in sim and "| hand | table |" in sim
    assert "Not measured in this results folder." in page.split("## Perception against ground truth")[1]


def test_report_writes_the_results_page_with_its_plots(tmp_path):
    runs = _runs(tmp_path)
    out = tmp_path / "docs" / "results.md"
    res = CliRunner().invoke(cli, ["report", str(runs), "--results-page", str(out)], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    assert "# Results" in out.read_text()
    assert (tmp_path / "docs" / "img" / "fig11_time_vs_n.png").exists()


def test_results_page_of_a_missing_folder_is_bad_input(tmp_path):
    res = CliRunner().invoke(cli, ["report", str(tmp_path / "nope"), "--results-page", str(tmp_path / "r.md")])
    assert res.exit_code == 2 and "not a folder" in res.output


def test_every_section_renders_from_files_the_benchmarks_write(tmp_path):
    """Folders written by the benchmarks' own `write` (eval's summary by its own `summarise`),
    from a few hand-made episodes: every section of the page is generated, none hand-written."""
    from shelfpick.bench import episode_time, perception, sim, twin
    from shelfpick.eval import sweep

    runs = _runs(tmp_path)
    ep = {
        "success": True,
        "cause": None,
        "K": 1,
        "unreachable": None,
        "planning_time_s": 0.01,
        "motion_time_s": 2.0,
        "perception_time_s": 0.2,
        "sim_time_s": 3.0,
        "wall_time_s": 6.0,
    }
    rows = [
        dict(ep, key=f"n{n}/i0/{a}/sim-camera", n=n, instance=0, scene_seed=7, algorithm=a, perception="sim-camera")
        for n in (5, 8)
        for a in ("robust", "global")
    ]
    settings = {
        "n": [5, 8],
        "instances": 1,
        "seed": 0,
        "algorithms": ["robust", "global"],
        "perception": "sim-camera",
        "workers": 1,
        "confidence": 0.95,
    }
    sweep.write(
        sweep.Sweep(rows, sweep.summarise(rows, [5, 8], ["robust", "global"], 1.96), settings), runs / "eval-sim-camera"
    )

    sim_summary = [
        {
            "algorithm": "local",
            "n": 10,
            "episodes": 1,
            "success_rate": 1.0,
            "arm_solvable": 1,
            "success_rate_solvable": 1.0,
            "k_mean": 2.0,
            "k_std": 0.0,
            "planning_median_s": 0.0099,
            "motion_per_grasp_median_s": 1.5,
            "grasp_planning_median_s": 0.44,
            "wall_median_s": 11.4,
            "wall_max_s": 30.8,
            "failure_causes": {},
        }
    ]
    sim_rows = [
        {
            "n": 10,
            "instance": 0,
            "scene_seed": 7,
            "algorithm": "local",
            "success": True,
            "cause": None,
            "removed": 2,
            "planning_time_s": 0.01,
            "motion_time_s": 3.0,
            "motion_per_grasp_s": 1.5,
            "grasp_planning_s": [0.44],
            "sim_time_s": 5.0,
            "wall_time_s": 11.4,
            "arm_solvable": True,
        }
    ]
    sim.write(
        sim.SimBench(
            sim_rows, sim_summary, {"n": [10], "instances": 1, "seed": 0, "algorithms": ["local"], "workers": 2}
        ),
        runs / "bench-sim",
    )

    seen = PERCEPTION_FIGURES | {
        "n": 5,
        "scenes": 1,
        "time_median_s": 0.179,
        "time_p95_s": 0.234,
        "errors": [],
    }
    perception.write(
        perception.PerceptionBench(
            [{"n": 5, "instance": 0}],
            [seen],
            {
                "n": [5],
                "instances": 1,
                "seed": 0,
                "workers": 2,
                "format": "ros2",
                "cameras": ["fixed", "fixed_right"],
                "wall_s": 60.0,
            },
        ),
        runs / "bench-perception",
    )

    timed = [
        {
            "n": 8,
            "scene_seed": 1,
            "algorithm": "robust",
            "perception": "sim-camera",
            "success": True,
            "cause": None,
            "K": 1,
            "perception_time_s": 1.4,
            "motion_time_s": 5.0,
            "wall_time_s": 9.3,
            "within_target": True,
        }
    ]
    summary = [
        {
            "algorithm": "robust",
            "perception": "sim-camera",
            "n": 8,
            "episodes": 1,
            "successes": 1,
            "within_target": 1,
            "target_s": 90.0,
            "wall_median_s": 9.3,
            "wall_max_s": 9.3,
        }
    ]
    episode_time.write(
        episode_time.EpisodeTimes(
            timed,
            summary,
            {"n": 8, "seeds": [1], "algorithm": "robust", "perception": "sim-camera", "wall_target_s": 90.0},
        ),
        runs / "bench-retrieve",
    )

    twin_rows = [
        {
            "n": 8,
            "instance": 0,
            "scene_seed": 3,
            "algorithm": "robust",
            "success": True,
            "cause": None,
            "removed": 1,
            "perception_right": True,
            "depth_diff_mm": 3.0,
            "objects_depth_diff_mm": 2.5,
            "wall_s": 40.0,
        }
    ]
    twin.write(
        twin.TwinBench(
            twin_rows,
            [dict(twin.summarise(twin_rows, 1.96), n=8, algorithm="robust")],
            {"n": [8], "instances": 1, "seed": 0, "algorithm": "robust", "workers": 1, "confidence": 0.95},
        ),
        runs / "bench-twin",
    )

    page = build_page(runs, tmp_path / "img", tmp_path / "no-manual")
    assert "Hand-written" not in page
    # the two larger-shelf runs, the printed-object eval and perception runs, and the motion
    # benchmark (its section from a real run: tests/execution/test_planning_world.py)
    assert page.count("Not measured in this results folder.") == 6
    assert "| local | 10 | 100% | 100% | 2.00 (0.00) | 9.9 ms | n/f | 0.44 s | 11.4 s / 30.8 s |" in page
    assert "| global | 10 | not run | n/f |  |  | n/f |" in page
    assert "`shelfpick eval --n 5 8 --instances 1 --seed 0 --algo robust global --perception sim-camera" in page
    assert "--camera fixed --camera fixed_right`" in page and "| geometric | 5 | 100.0% | 100.0% |" in page
    assert "`shelfpick bench retrieve --n 8 --seeds 1 --algo robust --perception sim-camera --target 90`" in page
    assert "`shelfpick bench twin --n 8 --instances 1 --seed 0 --algo robust --workers 1`" in page
    assert "| robust | 8 | 100% [21–100] | 1 of 1 | 100% [21–100] | 1.00 (0.00) | 3.0 mm (3.0 mm) |" in page
    assert (tmp_path / "img" / "fig10b_sim_success_vs_n.png").exists()
    assert (tmp_path / "img" / "eval-sim-camera_success_and_k_vs_n.png").exists()
