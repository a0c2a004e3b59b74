"""Issue 16, hostile input: bounded parsing, plausible scenes, finite numbers (items 5, 8, the
`plan --json` part of 9), each test with the command that showed the problem, and a property
test that feeds mutated scene and config files to `plan`."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shelfpick.cli.main import cli
from shelfpick.cli.perceive_cmd import pick_frame
from shelfpick.config import load_config
from shelfpick.datasets.generator import generate_scene
from shelfpick.errors import InputError
from shelfpick.scene_io import scene_to_dict
from tests.helpers import spec_example


def run(*args):
    return CliRunner().invoke(cli, list(map(str, args)), catch_exceptions=False)


@pytest.fixture()
def good(tmp_path):
    path = tmp_path / "good.json"
    assert run("scene", "generate", "--n", 6, "--seed", 4, "--out", path).exit_code == 0
    return path


def _planned(res):
    return [json.loads(line) for line in res.stdout.splitlines()]


# item 5: `plan deep.json good.json` -> RecursionError, exit 1, nothing planned
def test_plan_deeply_nested_scene_is_one_error_and_the_rest_is_planned(tmp_path, good):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 2000 + "]" * 2000)
    res = run("plan", deep, good, "--json")
    assert res.exit_code == 2
    assert f"{deep}: nests 2000 levels deep, more than the limit of 32 (io.max_depth)" in res.stderr
    lines = _planned(res)
    assert [d["status"] for d in lines] == ["error", "ok"] and lines[1]["scene"] == str(good)


# item 5: a 401-digit number -> OverflowError
def test_plan_number_past_float_range_is_a_field_error(tmp_path, good):
    big = tmp_path / "big.json"
    big.write_text(json.dumps(spec_example()).replace('"x": -0.05', '"x": ' + "9" * 401))
    res = run("plan", big, good)
    assert res.exit_code == 2 and f"{big}: objects[1].x: must be finite" in res.stderr
    assert res.stdout.startswith(f"{good}: optimal")


# item 5: a directory among plan's scenes was a usage error for all
def test_plan_directory_is_one_error_line(tmp_path, good):
    folder = tmp_path / "folder"
    folder.mkdir()
    res = run("plan", folder, good)
    assert res.exit_code == 2 and res.stderr.count("error") == 1
    assert f"{folder}: is a directory" in res.stderr and res.stdout.startswith(f"{good}: optimal")


# item 5: `plan /dev/zero` never returned
@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
def test_plan_dev_zero_is_refused_at_once(good):
    res = run("plan", "/dev/zero", good)
    assert res.exit_code == 2 and "/dev/zero: not a regular file" in res.stderr


def test_plan_oversized_scene_names_the_limit(tmp_path, good):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("io:\n  max_scene_bytes: 100\n")
    res = run("plan", good, "--config", cfg)
    assert res.exit_code == 2 and "larger than the limit of 100 bytes (io.max_scene_bytes)" in res.stderr


def test_a_limit_of_terabytes_reads_a_small_scene_as_any_other(tmp_path, good):
    # the file was read with read(limit + 1), which sets aside the whole limit first: a
    # MemoryError, exit 1, where any positive limit is a valid setting
    cfg = tmp_path / "c.yaml"
    cfg.write_text("io:\n  max_scene_bytes: 10000000000000\n")
    res = run("plan", good, "--config", cfg)
    assert res.exit_code == 0, (res.output, res.exception)


# item 9: `plan --json` printed no line for a rejected scene
def test_plan_json_prints_an_error_line_per_rejected_scene(tmp_path, good):
    bad = tmp_path / "bad.json"
    data = spec_example()
    data["objects"][1]["radius"] = -0.03
    bad.write_text(json.dumps(data))
    res = run("plan", bad, good, "--json")
    first, second = _planned(res)
    assert first["scene"] == str(bad) and first["status"] == "error" and first["valid"] is False
    assert first["reason"] == "objects[1].radius: must be > 0"
    assert set(first) <= set(second) and second["status"] == "ok"


# item 8: duplicate keys in JSON silently took the last value
def test_duplicate_json_key_names_the_key(tmp_path):
    dup = tmp_path / "dup.json"
    dup.write_text(json.dumps(spec_example()).replace('"x": -0.05', '"x": -0.05, "x": 0.2'))
    res = run("plan", dup)
    assert res.exit_code == 2 and f"{dup}: objects[1].x: key given twice" in res.stderr


# item 5: `scene show` (and sim, retrieve, record: all through read_scene) crashed the same way
@pytest.mark.parametrize("command", [["scene", "show"], ["sim"], ["retrieve"], ["record"]])
def test_other_commands_read_scenes_within_bounds(tmp_path, command):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 2000 + "]" * 2000)
    res = run(*command, deep, "--out", tmp_path / "out.png") if command[0] in ("scene", "record") else None
    res = res or run(*command, deep)
    assert res.exit_code == 2 and "nests 2000 levels deep" in res.stderr
    assert not (tmp_path / "out.png").exists()


# item 7/8: a 5000-deep or binary config file, a repeated key, `max_nodes: true` became 1
@pytest.mark.parametrize(
    "content,message",
    [
        (b"[" * 5000 + b"]" * 5000, "nests more than the limit of 32 levels (io.max_depth)"),
        (bytes(range(256)) * 4, "not UTF-8 text"),
        (b"model:\n  bin_deg: 1\n  bin_deg: 2\n", "key 'bin_deg' given twice in one mapping (line 3)"),
        (b"planner:\n  optimal:\n    max_nodes: true\n", "planner.optimal.max_nodes: a boolean is not a number"),
        (b"pipeline:\n  noise:\n    xy: .nan\n", "pipeline.noise.xy: Input should be a finite number"),
        (b"pipeline:\n  noise:\n    size: 1000000000.0\n", "pipeline.noise.size"),
        (b"sim:\n  replan:\n    shorter: sometimes\n", "sim.replan.shorter: Input should be a valid boolean"),
    ],
    ids=["deep", "binary", "duplicate", "bool", "nan", "huge-noise", "replan-shorter"],
)
def test_bad_config_files_are_messages(tmp_path, good, content, message):
    cfg = tmp_path / "c.yaml"
    cfg.write_bytes(content)
    res = run("plan", good, "--config", cfg)
    assert res.exit_code == 2 and str(cfg) in res.stderr and message in res.stderr, res.stderr


# item 8: `sim` on a scene `plan` proves infeasible ran for minutes
# (not retrieve, nor sim --algo robust: robust's benefit of the doubt can take a scene the plain
# model proves infeasible, tests/eval/test_pipeline.py::test_robust_takes_a_removal_the_way_...)
@pytest.mark.parametrize("algo", ["optimal", "local"])
def test_sim_refuses_a_proven_infeasible_scene(tmp_path, algo):
    path = tmp_path / "infeasible.json"
    path.write_text(json.dumps(spec_example()))  # the target box is too wide to grip from the front
    res = run("sim", path, "--algo", algo)
    assert res.exit_code == 3, res.output
    assert "no plan exists: the target has no graspable direction" in res.stderr


# item 7/8: `scene generate --width nan|inf`, `eval --noise-xy nan|inf`, `--noise-size 1e9`
@pytest.mark.parametrize(
    "args",
    [
        ["scene", "generate", "--n", 5, "--seed", 0, "--width", "nan"],
        ["scene", "generate", "--n", 5, "--seed", 0, "--depth", "inf"],
        ["scene", "generate", "--n", 5, "--seed", 0, "--width", 1e6],
        ["eval", "--noise-xy", "nan"],
        ["eval", "--noise-yaw", "inf"],
        ["eval", "--noise-size", 1e9],
        ["bench", "planners", "--width", "-inf"],
        ["bench", "retrieve", "--target", "nan"],
        ["perceive", "rec.bag", "--out", "x.json", "--time", "nan"],
    ],
)
def test_float_options_reject_nan_infinity_and_absurd_sizes(tmp_path, args):
    res = CliRunner().invoke(cli, [*map(str, args)])
    assert res.exit_code == 2 and "Invalid value" in res.output and not any(tmp_path.iterdir())


# item 8: `perceive --time nan|inf|-5` silently picked a frame
@pytest.mark.parametrize("time_s", [-5.0, 2.5])
def test_perceive_time_outside_the_bag_names_the_span(time_s):
    frames = [SimpleNamespace(stamp_ns=t * 10**9) for t in (10, 11, 12)]
    with pytest.raises(InputError, match=r"the bag spans 0\.\.2 s"):
        pick_frame(frames, None, time_s)
    assert pick_frame(frames, None, 1.2).stamp_ns == 11 * 10**9


# --- the property test: random mutations of valid files fed to `plan` -----------------------

_VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.integers(min_value=10**300, max_value=10**420),
    st.floats(),
    st.text(max_size=8),
    st.lists(st.floats(allow_nan=False, width=32), max_size=4),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=3),
    st.integers(min_value=1, max_value=3000).map(lambda d: json.loads("[" * min(d, 900) + "]" * min(d, 900))),
)


@st.composite
def _mutated(draw, tree):
    """A copy of `tree` with one node (reached by a drawn path) replaced, deleted or kept."""
    tree = json.loads(json.dumps(tree))
    node, key = None, None
    current = tree
    while isinstance(current, (dict, list)) and current and draw(st.booleans()):
        keys = list(current) if isinstance(current, dict) else list(range(len(current)))
        node, key = current, draw(st.sampled_from(keys))
        current = current[key]
    if node is None:
        return draw(_VALUES) if draw(st.booleans()) else tree
    if isinstance(node, dict) and draw(st.booleans()):
        del node[key]
    else:
        node[key] = draw(_VALUES)
    return tree


def _dump(value, as_yaml: bool) -> bytes:
    if as_yaml:
        try:
            return yaml.safe_dump(value).encode()
        except RecursionError:  # the deep list: written as a YAML flow sequence by hand
            return json.dumps(value).encode()
    return json.dumps(value, allow_nan=True).encode()


_SCENE = scene_to_dict(generate_scene(5, 3, load_config()))
_CONFIG = {
    k: v
    for k, v in yaml.safe_load(yaml.safe_dump(load_config().model_dump(by_alias=True))).items()
    if k in ("planner", "gripper", "io")
}


@settings(max_examples=50, suppress_health_check=[HealthCheck.too_slow])
@given(scene=_mutated(_SCENE), config=_mutated(_CONFIG), text_edit=st.sampled_from(["", "truncate", "duplicate"]))
def test_mutated_files_give_only_documented_exits(scene, config, text_edit):
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder)
        scene_bytes = _dump(scene, as_yaml=False)
        if text_edit == "truncate":
            scene_bytes = scene_bytes[: len(scene_bytes) // 2]
        elif text_edit == "duplicate" and scene_bytes.startswith(b"{"):
            scene_bytes = b'{"target": "x", ' + scene_bytes[1:]
        (root / "scene.json").write_bytes(scene_bytes)
        (root / "config.yaml").write_bytes(_dump(config, as_yaml=True))
        before = {p.name: p.read_bytes() for p in root.iterdir()}
        res = CliRunner().invoke(
            cli, ["plan", str(root / "scene.json"), "--config", str(root / "config.yaml"), "--json"]
        )
        assert res.exit_code in (0, 2, 3), (res.exit_code, res.output, res.exception)
        assert res.exception is None or isinstance(res.exception, SystemExit), res.exception
        assert "Traceback" not in res.stderr
        after = {p.name: p.read_bytes() for p in root.iterdir()}
        assert after == before  # no input changed, nothing left behind
        if res.exit_code == 2 and res.stdout:
            assert all(
                json.loads(line)["status"] in ("ok", "error", "infeasible", "failed")
                for line in res.stdout.splitlines()
            )


def test_config_help_names_every_section_of_the_config():
    from click.testing import CliRunner

    from shelfpick.cli.main import cli
    from shelfpick.config import Config

    out = " ".join(CliRunner().invoke(cli, ["perceive", "--help"]).output.split())
    listed = out[out.index("sections of configs/") :]
    for section in Config.model_fields:
        assert section in listed


def test_a_bag_path_typed_with_a_trailing_slash_is_named_once(tmp_path):
    from click.testing import CliRunner

    from shelfpick.cli.main import cli

    (tmp_path / "rs_tree").mkdir()
    typed = f"{tmp_path / 'rs_tree'}/"
    res = CliRunner().invoke(cli, ["perceive", typed, "--out", str(tmp_path / "x.json")])
    assert res.exit_code == 2 and "not a bag" in res.output
    assert res.output.count(str(tmp_path / "rs_tree")) == 1, res.output
