"""Scene files: the spec's example loads, round trips are exact, and every rejection names its field."""

from __future__ import annotations

import json
import math

import pytest

from shelfpick.errors import SceneError
from shelfpick.scene_io import load_scene, save_scene, scene_from_dict, scene_to_dict
from tests.helpers import spec_example

WALLS = {"left": -0.38, "right": 0.38, "back": 0.43, "thickness": 0.02}


def test_spec_example_loads_with_defaults(tmp_path):
    data = spec_example()
    data["objects"][1].pop("yaw", None)
    del data["objects"][2]["handle_length"], data["objects"][2]["handle_width"]
    path = tmp_path / "s.json"
    path.write_text(json.dumps(data))
    scene = load_scene(path)
    assert scene.target == "target" and scene.ids == ["target", "o1", "o2"]
    assert scene.get("o1").yaw == 0.0
    assert scene.get("o2").handle_length == 0.025 and scene.get("o2").handle_width == 0.01
    assert scene.get("target").size == (0.12, 0.05, 0.16)


@pytest.mark.parametrize("walls", [WALLS, "none", dict(WALLS, left=-0.3, right=0.3, back=0.4), None])
def test_walls_round_trip(tmp_path, walls):
    from shelfpick.scene import Walls

    data = spec_example()
    if walls is not None:
        data["workspace"]["walls"] = walls
    scene = scene_from_dict(data)
    expected = None if walls is None else walls if walls == "none" else Walls(**walls)
    assert scene.workspace.walls == expected
    path = tmp_path / "w.json"
    save_scene(scene, path)
    assert load_scene(path) == scene
    # a scene naming no walls is written naming none: a reader takes the configured shelf's
    assert ("walls" in json.loads(path.read_text())["workspace"]) == (walls is not None)


def test_round_trip_is_exact(tmp_path):
    data = spec_example()
    data["objects"][1]["color"] = [0.1, 0.2, 0.3]
    data["objects"][1]["mass"] = 0.2
    data["objects"][1]["pose_sigma"] = {"x": 0.002, "y": 0.003, "yaw": 0.01}
    data["objects"][0]["pose_sigma"] = {"x": 0.002, "y": 0.003, "yaw": 0.01, "extent": [0.001, 0.02]}
    scene = scene_from_dict(data)
    assert scene.get("target").pose_sigma.extent == (0.001, 0.02)
    assert scene.get("o1").pose_sigma.extent == (0.0, 0.0)  # absent: the extents are known
    path = tmp_path / "out.json"
    save_scene(scene, path)
    again = load_scene(path)
    assert again == scene
    assert scene_to_dict(again) == scene_to_dict(scene)
    assert not (tmp_path / "out.json.tmp").exists()


def _walls(**changes):
    return {"left": -0.38, "right": 0.38, "back": 0.43, "thickness": 0.02} | changes


def test_walls_round_trip_and_default_to_absent():
    from shelfpick.scene import NO_WALLS, Walls

    assert scene_from_dict(spec_example()).workspace.walls is None  # absent: the configured cell's
    for walls, want in ((_walls(left=-0.3), Walls(-0.3, 0.38, 0.43, 0.02)), ("none", NO_WALLS)):
        data = _mutate(lambda d, w=walls: d["workspace"].update(walls=w))
        scene = scene_from_dict(data)
        assert scene.workspace.walls == want  # a wall at the workspace's edge is not inside it
        assert scene_to_dict(scene)["workspace"] == data["workspace"]
        assert scene_from_dict(scene_to_dict(scene)) == scene


def _mutate(fn):
    data = spec_example()
    fn(data)
    return data


REJECTIONS = [
    ("not this schema", lambda d: d.update(schema="shelfpick.scene/0"), "schema"),
    ("missing field", lambda d: d["objects"][1].pop("radius"), "objects[1].radius"),
    ("missing target", lambda d: d.pop("target"), "target"),
    ("missing workspace", lambda d: d.pop("workspace"), "workspace"),
    ("wrong type", lambda d: d["objects"][0].update(x="0.1"), "objects[0].x"),
    ("bool is not a number", lambda d: d["objects"][0].update(y=True), "objects[0].y"),
    ("size not a list", lambda d: d["objects"][0].update(size=0.1), "objects[0].size"),
    ("size of two", lambda d: d["objects"][0].update(size=[0.1, 0.1]), "objects[0].size"),
    ("unknown shape", lambda d: d["objects"][1].update(shape="sphere"), "objects[1].shape"),
    ("unknown field", lambda d: d["objects"][1].update(raduis=0.03), "objects[1].raduis"),
    ("empty id", lambda d: d["objects"][1].update(id=""), "objects[1].id"),
    ("repeated id", lambda d: d["objects"][2].update(id="o1"), "objects[2].id"),
    ("unknown target", lambda d: d.update(target="nope"), "target"),
    ("zero radius", lambda d: d["objects"][1].update(radius=0), "objects[1].radius"),
    ("negative size", lambda d: d["objects"][0].update(size=[0.12, -0.05, 0.16]), "objects[0].size[1]"),
    ("negative handle", lambda d: d["objects"][2].update(handle_length=-0.01), "objects[2].handle_length"),
    ("overlap", lambda d: d["objects"][1].update(x=0.1, y=0.1), "objects[2]"),
    ("leaves workspace", lambda d: d["objects"][1].update(x=-0.29), "objects[1]"),
    ("empty workspace", lambda d: d["workspace"].update(x=[0.3, -0.3]), "workspace.x"),
    ("robot base", lambda d: d["robot"].update(base=[0.0]), "robot.base"),
    ("no objects", lambda d: d.update(objects=[]), "objects"),
    ("bad colour", lambda d: d["objects"][1].update(color=[2, 0, 0]), "objects[1].color"),
    (
        "bad pose sigma",
        lambda d: d["objects"][1].update(pose_sigma={"x": -1, "y": 0, "yaw": 0}),
        "objects[1].pose_sigma.x",
    ),
    (
        "pose sigma extent length",
        lambda d: d["objects"][1].update(pose_sigma={"x": 0, "y": 0, "yaw": 0, "extent": [0.01]}),
        "objects[1].pose_sigma.extent",
    ),
    ("walls not an object", lambda d: d["workspace"].update(walls=[1, 2]), "workspace.walls"),
    ("walls misspelt none", lambda d: d["workspace"].update(walls="None"), "workspace.walls"),
    (
        "walls missing a face",
        lambda d: d["workspace"].update(walls={"left": -0.4, "right": 0.4}),
        "workspace.walls.back",
    ),
    ("walls unknown key", lambda d: d["workspace"].update(walls=dict(WALLS, front=0.0)), "workspace.walls.front"),
    (
        "wall thickness zero",
        lambda d: d["workspace"].update(walls=dict(WALLS, thickness=0)),
        "workspace.walls.thickness",
    ),
    ("left wall inside", lambda d: d["workspace"].update(walls=dict(WALLS, left=-0.25)), "workspace.walls.left"),
    ("right wall inside", lambda d: d["workspace"].update(walls=dict(WALLS, right=0.29)), "workspace.walls.right"),
    ("back wall inside", lambda d: d["workspace"].update(walls=dict(WALLS, back=0.39)), "workspace.walls.back"),
    ("wall a string", lambda d: d["workspace"].update(walls=dict(WALLS, back="0.5")), "workspace.walls.back"),
    (
        "negative pose sigma extent",
        lambda d: d["objects"][1].update(pose_sigma={"x": 0, "y": 0, "yaw": 0, "extent": [0.01, -0.01]}),
        "objects[1].pose_sigma.extent[1]",
    ),
]


@pytest.mark.parametrize("case,mutate,field", REJECTIONS, ids=[r[0] for r in REJECTIONS])
def test_rejection_names_the_field(case, mutate, field):
    with pytest.raises(SceneError) as err:
        scene_from_dict(_mutate(mutate))
    assert err.value.field == field, str(err.value)
    assert str(err.value).startswith(field + ":")


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
def test_nan_and_infinity_are_rejected(tmp_path, literal):
    text = json.dumps(spec_example()).replace('"x": -0.05', f'"x": {literal}')
    path = tmp_path / "s.json"
    path.write_text(text)
    with pytest.raises(SceneError, match=r"objects\[1\]\.x: must be finite"):
        load_scene(path)


def test_not_json_names_the_file_and_position(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{"schema": ')
    with pytest.raises(SceneError) as err:
        load_scene(path)
    assert str(path) in str(err.value) and "not JSON" in str(err.value) and "line 1" in str(err.value)


def test_missing_file(tmp_path):
    with pytest.raises(SceneError, match="cannot read scene file"):
        load_scene(tmp_path / "absent.json")


def test_touching_footprints_are_accepted_and_overlap_by_a_hair_is_not():
    data = spec_example()
    data["objects"] = [
        {"id": "target", "shape": "cylinder", "x": 0.0, "y": 0.2, "radius": 0.03, "height": 0.1},
        {"id": "a", "shape": "cylinder", "x": 0.06, "y": 0.2, "radius": 0.03, "height": 0.1},
        {"id": "b", "shape": "box", "x": -0.08, "y": 0.2, "size": [0.1, 0.04, 0.1]},
    ]
    # b spans x in [-0.13, -0.03]: its face touches the target's disc at x = -0.03
    scene = scene_from_dict(data, eps=1e-9)
    assert len(scene) == 3
    data["objects"][1]["x"] = 0.0599
    with pytest.raises(SceneError, match="overlaps"):
        scene_from_dict(data, eps=1e-9)


def test_cup_handle_counts_for_overlap():
    data = spec_example()
    data["objects"] = [
        {"id": "target", "shape": "cylinder", "x": 0.0, "y": 0.2, "radius": 0.03, "height": 0.1},
        # body edge at x = 0.045 is clear of the target; the handle points at it and reaches x = 0.02
        {
            "id": "c",
            "shape": "cup",
            "x": 0.08,
            "y": 0.2,
            "yaw": math.pi,
            "radius": 0.035,
            "height": 0.1,
            "handle_length": 0.025,
        },
    ]
    with pytest.raises(SceneError, match=r"objects\[1\].*overlaps"):
        scene_from_dict(data)
    data["objects"][1]["yaw"] = 0.0
    assert len(scene_from_dict(data)) == 2


# issue 16, item 8: a 3 cm target, an object taller than the shelf's opening, a robot base inside
# the workspace were accepted and failed late (`shelfpick plan` / `sim` on such a file)
PHYSICAL = [
    ("3 cm target", lambda d: d["objects"][0].update(size=[0.12, 0.05, 0.03]), "objects[0].size[2]", "too short"),
    ("taller than opening", lambda d: d["objects"][1].update(height=0.40), "objects[1].height", "shelf's opening"),
    ("too thin", lambda d: d["objects"][1].update(radius=0.004), "objects[1].radius", "too thin"),
    ("thin box side", lambda d: d["objects"][0].update(size=[0.12, 0.005, 0.16]), "objects[0].size[1]", "too thin"),
    ("base inside", lambda d: d["robot"].update(base=[0.0, 0.2]), "robot.base", "inside the workspace"),
]


@pytest.mark.parametrize("case,mutate,field,why", PHYSICAL, ids=[p[0] for p in PHYSICAL])
def test_implausible_scene_is_rejected_at_load_with_field_and_limit(tmp_path, case, mutate, field, why):
    path = tmp_path / "s.json"
    path.write_text(json.dumps(_mutate(mutate)))
    with pytest.raises(SceneError) as err:
        load_scene(path)
    assert err.value.field == field and why in str(err.value)
    assert case == "base inside" or " m (" in str(err.value)  # the limit and its config key


def test_physical_limits_follow_the_config(tmp_path, config):
    from shelfpick.scene_io import SceneRules

    rules = SceneRules.from_config(config)
    assert rules.max_height == pytest.approx(config.cell.shelf.clear_height - config.sim.grasp.lift)
    assert rules.min_height == config.sim.grasp.min_height and rules.min_width == config.gripper.min_width
    # the generator's ranges lie within them, so every generated scene loads
    g = config.generator
    for shape in (g.cylinder, g.cup, g.box, g.target):
        assert rules.min_height <= shape.height.lo and shape.height.hi <= rules.max_height


def test_generated_scenes_pass_the_physical_checks(tmp_path, config):
    from shelfpick.datasets.generator import generate_scene

    for seed in range(6):
        path = tmp_path / f"g{seed}.json"
        save_scene(generate_scene(16, seed, config), path)
        load_scene(path)


def test_duplicate_key_and_huge_number_name_the_field(tmp_path):
    path = tmp_path / "s.json"
    path.write_text(json.dumps(spec_example()).replace('"radius": 0.03', '"radius": 0.03, "radius": 0.04'))
    with pytest.raises(SceneError, match=r"objects\[1\]\.radius: key given twice"):
        load_scene(path)
    path.write_text(json.dumps(spec_example()).replace('"radius": 0.03', '"radius": 1' + "0" * 400))
    with pytest.raises(SceneError, match=r"objects\[1\]\.radius: must be finite"):
        load_scene(path)
