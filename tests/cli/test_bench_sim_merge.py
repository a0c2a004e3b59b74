"""`shelfpick bench sim-merge`: runs of one algorithm each, on the same scenes, compared scene by
scene (the paper's claim that GlobalSearch never removes more than LocalSearch)."""

from __future__ import annotations

import json

from click.testing import CliRunner

from shelfpick.cli.main import cli


def run(*args):
    return CliRunner().invoke(cli, list(map(str, args)), catch_exceptions=False)


def episode(algo: str, n: int, instance: int, success: bool, removed: int) -> dict:
    return {
        "n": n,
        "instance": instance,
        "scene_seed": 1000 * n + instance,
        "algorithm": algo,
        "success": success,
        "cause": None if success else f"{algo}: the chain found no removable object",
        "removed": removed,
        "planning_time_s": 0.01,
        "motion_time_s": 1.0,
        "motion_per_grasp_s": 0.5,
        "grasp_planning_s": [0.2],
        "sim_time_s": 20.0,
        "wall_time_s": 5.0,
        "arm_solvable": True,
        "steps_tried": removed + 1,
        "steps_ok": removed + 1 if success else removed,
    }


def folder(tmp_path, name: str, rows: list[dict], seed: int = 0):
    out = tmp_path / name
    out.mkdir()
    settings = {"n": sorted({r["n"] for r in rows}), "instances": 3, "seed": seed, "algorithms": [rows[0]["algorithm"]]}
    (out / "results.json").write_text(json.dumps({"settings": settings, "summary": [], "rows": rows}))
    return out


def test_merged_runs_compare_k_scene_by_scene(tmp_path):
    # instance 0: both solve, global K 1 <= local K 2; instance 1: global 3 > local 2;
    # instance 2: local fails, so it is not compared
    local = folder(
        tmp_path,
        "local",
        [episode("local", 7, 0, True, 2), episode("local", 7, 1, True, 2), episode("local", 7, 2, False, 1)],
    )
    glob = folder(tmp_path, "global", [episode("global", 7, i, True, k) for i, k in enumerate([1, 3, 2])])
    out = tmp_path / "merged"
    res = run("bench", "sim-merge", local, glob, "--out", out)
    assert res.exit_code == 0, res.output
    assert "global removed no more than local in 1 of the 2 scenes both solved" in res.output
    assert "N=7 instance 1 (scene seed 7001): global K=3, local K=2" in res.output
    data = json.loads((out / "results.json").read_text())
    by = {(s["algorithm"], s["n"]): s for s in data["summary"]}
    assert by["local", 7]["success_rate"] == 2 / 3 and by["global", 7]["success_rate"] == 1.0
    assert by["global", 7]["k_mean"] == 2.0
    assert data["settings"]["merged from"] == [str(local), str(glob)]
    # a size only one run has gets no empty row for the other algorithm
    more = folder(tmp_path, "local10", [episode("local", 10, 0, True, 1)])
    res = run("bench", "sim-merge", local, glob, more, "--out", tmp_path / "merged2")
    rows = json.loads((tmp_path / "merged2" / "results.json").read_text())["summary"]
    assert sorted((s["algorithm"], s["n"]) for s in rows) == [("global", 7), ("local", 7), ("local", 10)]


def test_an_episode_in_two_folders_or_two_seeds_is_refused(tmp_path):
    a = folder(tmp_path, "a", [episode("local", 7, 0, True, 2)])
    b = folder(tmp_path, "b", [episode("local", 7, 0, True, 2)])
    res = run("bench", "sim-merge", a, b, "--out", tmp_path / "m1")
    assert res.exit_code == 2 and "local N=7 instance 0 is also in" in res.output
    c = folder(tmp_path, "c", [episode("global", 7, 0, True, 2)], seed=1)
    res = run("bench", "sim-merge", a, c, "--out", tmp_path / "m2")
    assert res.exit_code == 2 and "runs of different seeds ([0, 1])" in res.output
    res = run("bench", "sim-merge", tmp_path / "nowhere", "--out", tmp_path / "m3")
    assert res.exit_code == 2 and "no results.json here" in res.output
    assert not (tmp_path / "m1").exists() and not (tmp_path / "m2").exists()
