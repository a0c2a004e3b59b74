"""The cell: one description of the user's shelf that perceive, run, sim, retrieve and record read
(`--cell FILE`), its validation, and `cell show` checking a recording against it."""

from __future__ import annotations

import json

import pytest
import yaml
from click.testing import CliRunner

from shelfpick.cli.main import cli
from shelfpick.config import CellConfig, load_cell, load_config
from shelfpick.errors import ConfigError
from shelfpick.scene_io import load_scene, save_scene
from tests.helpers import box, cyl, make_scene


def run(*args):
    return CliRunner().invoke(cli, list(map(str, args)), catch_exceptions=False)


def _cell(**changes) -> dict:
    """The built-in cell as a cell file holds it, with some parts replaced."""
    return load_config().cell.to_data() | changes


def _write(path, data) -> str:
    path.write_text(yaml.safe_dump(data))
    return str(path)


# the left half of the simulated shelf: a user whose shelf ends at x = 0
LEFT_HALF = {
    "workspace": {"x": [-0.3, 0.0], "y": [0.0, 0.4]},
    "walls": {"left": -0.38, "right": 0.08, "back": 0.43, "thickness": 0.02},
    "drop_off": {"x": 0.4, "y": -0.3, "z": -0.02, "size": [0.4, 0.4, 0.05], "wall": 0.01},
}


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    """One tripod frame of three objects, two left of x = 0 and one right of it."""
    folder = tmp_path_factory.mktemp("cell")
    scene = make_scene(
        [
            box("target", -0.05, 0.28, 0.08, 0.05, h=0.14),
            cyl("o1", 0.12, 0.12, r=0.03, h=0.12),
            box("o2", -0.15, 0.1, 0.06, 0.05, yaw=0.5, h=0.16),
        ],
        target="target",
        x=(-0.3, 0.3),
        y=(0.0, 0.4),
    )
    save_scene(scene, folder / "three.json")
    assert run("record", folder / "three.json", "--out", folder / "bag").exit_code == 0
    return folder / "bag"


def test_a_cell_file_round_trips(tmp_path):
    built_in = load_config().cell
    assert load_cell(_write(tmp_path / "c.yaml", built_in.to_data())) == built_in
    open_table = CellConfig.model_validate(_cell(walls="none"))
    assert open_table.walls is None
    again = load_cell(_write(tmp_path / "open.yaml", open_table.to_data()))
    assert again == open_table and again.to_data()["walls"] == "none"
    # `cell init` writes the built-in cell, comments and all, and keeps an existing file
    out = tmp_path / "mine.yaml"
    assert run("cell", "init", "--out", out).exit_code == 0
    assert load_cell(out) == built_in and "# " in out.read_text()
    r = run("cell", "init", "--out", out)
    assert r.exit_code == 2 and "already exists" in r.stderr


BAD = [
    ("wall inside", {"walls": {"left": -0.25, "right": 0.38, "back": 0.43, "thickness": 0.02}}, "cell.walls.left: "),
    ("back inside", {"walls": {"left": -0.38, "right": 0.38, "back": 0.3, "thickness": 0.02}}, "cell.walls.back: "),
    ("no walls key", {"walls": None}, "cell.walls: "),
    ("walls misspelt", {"walls": "open"}, "cell.walls: "),
    ("thin wall", {"walls": {"left": -0.38, "right": 0.38, "back": 0.43, "thickness": 0.0}}, "cell.walls.thickness: "),
    ("empty workspace", {"workspace": {"x": [0.3, -0.3], "y": [0.0, 0.4]}}, "cell.workspace.x: "),
    ("base inside", {"robot": {"base": [0.0, 0.1], "height": 0.0, "yaw_deg": 90.0}}, "cell.robot.base: "),
    ("tub on the shelf", {"drop_off": _cell()["drop_off"] | {"x": 0.2, "y": 0.2}}, "cell.drop_off: "),
    ("unknown key", {"shelf": {"board_thickness": 0.02, "clear_height": 0.38, "hieght": 1}}, "cell.shelf.hieght: "),
]


@pytest.mark.parametrize("case,changes,field", BAD, ids=[b[0] for b in BAD])
def test_a_bad_cell_file_exits_2_naming_the_file_and_field(tmp_path, case, changes, field):
    path = _write(tmp_path / "bad.yaml", _cell(**changes))
    r = run("scene", "generate", "--n", 3, "--seed", 1, "--cell", path)
    assert r.exit_code == 2 and f"{path}: {field}" in r.stderr, r.stderr


def test_a_cell_file_must_give_every_key_and_moved_config_keys_say_where(tmp_path):
    partial = _cell()
    del partial["drop_off"]
    with pytest.raises(ConfigError, match="cell.drop_off: Field required"):
        load_cell(_write(tmp_path / "partial.yaml", partial))
    # a --config file's cell section changes only the keys it gives; --cell replaces the section
    cfg = _write(tmp_path / "open.yaml", {"cell": {"walls": "none", "shelf": {"clear_height": 0.5}}})
    merged = load_config(cfg).cell
    assert merged.walls is None and merged.shelf == CellConfig.model_validate(_cell()).shelf.model_copy(
        update={"clear_height": 0.5}
    )
    assert load_config(cfg, _write(tmp_path / "whole.yaml", _cell())).cell == load_config().cell
    old = _write(tmp_path / "old.yaml", {"sim": {"shelf": {"side_gap": 0.1}}})
    r = run("scene", "generate", "--n", 3, "--seed", 1, "--config", old)
    assert r.exit_code == 2 and "sim.shelf: moved to cell.shelf" in r.stderr


def test_scenes_are_generated_on_the_cells_workspace(tmp_path):
    path = _write(tmp_path / "left.yaml", _cell(**LEFT_HALF))
    out = tmp_path / "s.json"
    assert run("scene", "generate", "--n", 3, "--seed", 2, "--cell", path, "--out", out).exit_code == 0
    scene = load_scene(out)
    assert (scene.workspace.x, scene.workspace.y) == ((-0.3, 0.0), (0.0, 0.4))
    assert all(o.x < 0.0 for o in scene.objects)


def test_perceive_keeps_only_what_stands_in_the_declared_workspace(tmp_path, bag):
    whole, half = tmp_path / "whole.json", tmp_path / "half.json"
    cell = _write(tmp_path / "left.yaml", _cell(**LEFT_HALF))
    geometric = _write(tmp_path / "geometric.yaml", {"perception": {"detector": "geometric"}})
    assert run("perceive", bag, "--out", whole, "--config", geometric).exit_code == 0
    assert run("perceive", bag, "--out", half, "--config", geometric, "--cell", cell).exit_code == 0
    seen_whole, seen_half = load_scene(whole), load_scene(half)
    assert len(seen_whole) == 3 and len(seen_half) == 2
    assert all(o.x < 0.0 for o in seen_half.objects) and seen_half.target == "target"
    # the scene carries the declared workspace and walls
    assert seen_half.workspace.x == (-0.3, 0.0) and seen_half.workspace.walls.right == 0.08
    assert seen_whole.workspace.walls.right == 0.38


def _show(cell, bag, *extra):
    r = run("cell", "show", cell, "--bag", bag, "--json", *extra)
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


def _offsets(report) -> dict[str, float | None]:
    (camera,) = report["cameras"]
    return {s["surface"]: s["offset"] for s in camera["surfaces"]}


def _moved(dx: float, dy: float) -> dict:
    """The built-in cell with the shelf (workspace, walls, tub) moved by dx, dy."""
    c = _cell()
    w = c["walls"]
    return c | {
        "workspace": {"x": [v + dx for v in c["workspace"]["x"]], "y": [v + dy for v in c["workspace"]["y"]]},
        "walls": w | {"left": w["left"] + dx, "right": w["right"] + dx, "back": w["back"] + dy},
        "drop_off": c["drop_off"] | {"x": c["drop_off"]["x"] + dx},
    }


def test_cell_show_draws_the_cloud_and_reports_the_share_inside(tmp_path, bag):
    out = tmp_path / "check.png"
    good = _show(_write(tmp_path / "cell.yaml", _cell()), bag, "--out", out)
    assert out.stat().st_size > 20_000 and [c["camera"] for c in good["cameras"]] == ["fixed"]
    assert good["inside_share"] > 0.95
    # the tripod at the front left sees the board, the right wall and the back wall where they are
    seen = _offsets(good)
    assert seen["left wall"] is None
    assert all(abs(seen[s]) < 0.003 for s in ("board", "right wall", "back wall")), seen
    far = _show(_write(tmp_path / "far.yaml", _moved(0.15, 0.0)), bag)
    assert far["inside_share"] < 0.85
    # a shelf declared 2 cm right of and behind where it stands: its walls are seen 2 cm short
    near = _offsets(_show(_write(tmp_path / "near.yaml", _moved(0.02, 0.02)), bag))
    assert abs(near["right wall"] + 0.02) < 0.003 and abs(near["back wall"] + 0.02) < 0.003, near
    assert abs(near["board"]) < 0.003
    r = run("cell", "show", tmp_path / "far.yaml", "--bag", bag, "--out", out)
    assert r.exit_code == 2 and "already exists" in r.stderr


def test_the_cells_in_docs_are_valid_and_the_measuring_recipe_holds(tmp_path):
    import math
    import re
    from pathlib import Path

    import numpy as np

    from shelfpick.cell import world_from_base

    text = (Path(__file__).resolve().parents[2] / "docs" / "cell.md").read_text()
    blocks = re.findall(r"```yaml\n(.*?)```", text, re.DOTALL)
    assert len(blocks) == 2
    cells = [load_cell(_write(tmp_path / f"doc{i}.yaml", yaml.safe_load(b))) for i, b in enumerate(blocks)]
    assert cells[0] == load_config().cell
    # docs/cell.md's worked example: the front corners read in panda_link0, back to the shelf frame
    robot = cells[0].robot
    left, right = np.array([0.3, 0.3, 0.0]), np.array([0.3, -0.3, 0.0])
    u = (right - left) / np.linalg.norm(right - left)
    assert math.degrees(-math.atan2(u[1], u[0])) == robot.yaw_deg
    m = world_from_base(robot)
    assert np.allclose(m[:3, :3] @ left + m[:3, 3], [-0.3, 0.0, 0.0])
    assert np.allclose(m[:3, :3] @ right + m[:3, 3], [0.3, 0.0, 0.0])
    assert np.allclose(-(m[:3, :3] @ ((left + right) / 2)), [*robot.base, robot.height])


def test_a_scene_without_walls_stands_at_the_cells_gaps_from_its_workspace():
    from shelfpick.cell import drop_off_centre, scene_walls
    from shelfpick.scene import NO_WALLS, Walls, Workspace

    cell = load_config().cell
    # the gaps as written (8 cm, 8 cm, 3 cm; the tub 40 cm right of the edge), added to each edge
    assert scene_walls(Workspace((-0.3, 0.3), (0.0, 0.4)), cell) == Walls(-0.3 - 0.08, 0.3 + 0.08, 0.4 + 0.03, 0.02)
    assert scene_walls(Workspace((-0.5, 0.4), (0.0, 0.6)), cell) == Walls(-0.5 - 0.08, 0.4 + 0.08, 0.6 + 0.03, 0.02)
    assert drop_off_centre(Workspace((-0.5, 0.4), (0.0, 0.6)), cell) == (0.4 + 0.4, -0.3)
    own = Walls(-0.6, 0.6, 0.7, 0.01)
    assert scene_walls(Workspace((-0.5, 0.4), (0.0, 0.6), own), cell) == own
    assert scene_walls(Workspace((-0.5, 0.4), (0.0, 0.6), NO_WALLS), cell) is None
    assert scene_walls(Workspace((-0.3, 0.3), (0.0, 0.4)), CellConfig.model_validate(_cell(walls="none"))) is None
