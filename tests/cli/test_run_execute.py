"""`run BAG --execute`: a recorded scene acted out in its digital twin (issue 21)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from click.testing import CliRunner

from shelfpick.cli.main import cli
from tests.helpers import spec_example

FREE_OBJECTS = [
    {"id": "target", "shape": "cylinder", "x": 0.0, "y": 0.1, "radius": 0.03, "height": 0.12},
    {"id": "o1", "shape": "box", "x": 0.12, "y": 0.3, "yaw": 0.3, "size": [0.06, 0.05, 0.14]},
]


def run(*args):
    return CliRunner().invoke(cli, list(map(str, args)))


def _bag(tmp_path_factory, name: str, scene: dict):
    folder = tmp_path_factory.mktemp(name)
    (folder / "s.json").write_text(json.dumps(scene))
    assert run("record", folder / "s.json", "--out", folder / "bag").exit_code == 0
    return folder / "bag"


@pytest.fixture(scope="module")
def free_bag(tmp_path_factory):
    """Two objects, the target in front with nothing in its way: the twin retrieves it at once."""
    scene = spec_example()
    scene["objects"] = FREE_OBJECTS
    return _bag(tmp_path_factory, "free", scene)


@pytest.fixture(scope="module")
def executed(tmp_path_factory, free_bag):
    out = tmp_path_factory.mktemp("executed")
    res = run("run", free_bag, "--execute", "--out", out / "run", "--gif", out / "a.gif", "--record", out / "ep")
    return res, out


def test_execute_retrieves_and_reports_the_twin_against_the_recording(executed):
    res, out = executed
    assert res.exit_code == 0, (res.output, res.exception)
    assert "execution in the twin: success" in res.output
    plan = json.loads((out / "run" / "plan.json").read_text())
    twin = plan["twin"]
    # a simulated recording's twin is the same world: only the recorded depth noise differs
    assert twin["median_abs_depth_diff_mm"] is not None and twin["median_abs_depth_diff_mm"] <= 5.0
    assert twin["views"][0]["pixels_compared"] > 0
    assert twin["off_share"] is not None and twin["off_share"] < 0.02  # no object missing or misplaced
    assert twin["episode"]["success"] and twin["episode"]["K"] == 0
    report = (out / "run" / "report.md").read_text()
    assert f"over the shelf: **{twin['median_abs_depth_diff_mm']:.1f} mm**" in report
    for name in ("twin.png", "retrieval.gif", "detections.png", "plan.png", "scene.json"):
        assert f"({name})" in report or name == "scene.json"
        assert (out / "run" / name).stat().st_size > 0
    assert (out / "a.gif").read_bytes() == (out / "run" / "retrieval.gif").read_bytes()


def test_the_recorded_episode_replays(executed, tmp_path):
    _, out = executed
    res = run("run", out / "ep", "--replay", "--json", "--out", tmp_path / "replay")
    assert res.exit_code == 0, res.output
    frames = json.loads(res.output.strip().splitlines()[-1])["replay"]
    assert len(frames) == 2  # before the one removal (the target) and after it
    assert frames[0]["next"] == "target"
    assert "error" in frames[1]  # the target has left the shelf


def test_outputs_are_refused_without_force(executed, free_bag):
    _, out = executed
    res = run("run", free_bag, "--execute", "--out", out / "run")
    assert res.exit_code == 2 and "--force" in res.output


def test_no_plan_exits_3_without_acting(tmp_path_factory):
    bag = _bag(tmp_path_factory, "infeasible", spec_example())  # the target too wide to grip from the front
    out = tmp_path_factory.mktemp("noplan") / "run"
    res = run("run", bag, "--execute", "--out", out, "--json")
    assert res.exit_code == 3, res.output
    report = json.loads(res.output.strip().splitlines()[-1])
    assert report["twin"]["episode"] is None
    assert report["twin"]["median_abs_depth_diff_mm"] is not None
    assert "Not executed: no plan" in (out / "report.md").read_text()
    assert not (out / "retrieval.gif").exists()


@pytest.mark.parametrize(
    "extra, says",
    [
        (["--execute", "--replay"], "give one"),
        (["--gif", "x.gif"], "--gif writes the execution: it goes with --execute"),
        (["--record", "ep"], "--record writes the execution: it goes with --execute"),
    ],
)
def test_contradictory_options_exit_2_before_any_work(tmp_path, free_bag, extra, says):
    res = run("run", free_bag, "--out", tmp_path / "run", *extra)
    assert res.exit_code == 2 and says in res.output, res.output
    assert not (tmp_path / "run").exists()


def test_a_missing_bag_exits_2_naming_it(tmp_path):
    res = run("run", tmp_path / "missing", "--execute", "--out", tmp_path / "run")
    assert res.exit_code == 2 and "missing" in res.output
    assert not (tmp_path / "run").exists()


def test_a_realsense_ros_recording_is_executed_in_its_twin(tmp_path, config):
    """The free scene as realsense-ros leaves it (an independent writer: its TF tree under world
    and base_link, depth unaligned and registered through TF): perceived, its twin built and the
    target retrieved in one command, with the twin's depth checked against the recording's."""
    from shelfpick.execution.recording import record_scene
    from shelfpick.scene_io import scene_from_dict
    from tests.realsense_writer import STAMP, rot_z, world_from_link, write_realsense

    scene = spec_example()
    scene["objects"] = FREE_OBJECTS
    (frame,) = record_scene(scene_from_dict(scene), config, ["fixed"], 0).recording.frames
    frame = dataclasses.replace(frame, stamp_ns=STAMP)
    world_from_base = rot_z(90, (0.0, -0.3, 0.0))
    chain = [
        ("world", "base_link", world_from_base),
        ("base_link", "camera_link", np.linalg.inv(world_from_base) @ world_from_link(frame)),
    ]
    bag = write_realsense(tmp_path / "rs.mcap", frame, world_chain=chain, depth="raw_tf")
    res = run("run", bag, "--execute", "--out", tmp_path / "run", "--json")
    assert res.exit_code == 0, (res.output, res.exception)
    report = json.loads(res.output.strip().splitlines()[-1])
    twin = report["twin"]
    assert twin["episode"]["success"] and twin["episode"]["K"] == 0
    # registration leaves holes and rounds to the millimetre, the shapes are the perceived ones
    assert twin["median_abs_depth_diff_mm"] is not None and twin["median_abs_depth_diff_mm"] <= 5.0
    report_md = (tmp_path / "run" / "report.md").read_text()
    assert f"over the shelf: **{twin['median_abs_depth_diff_mm']:.1f} mm**" in report_md
