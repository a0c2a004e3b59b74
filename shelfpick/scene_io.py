"""Reading, validating and writing `shelfpick.scene/1` files.

Validation is all-or-nothing: a file is either fully loaded or rejected with a SceneError
naming the first offending field (for example `objects[3].radius: must be > 0`), so no
stage ever plans on half a scene.

Files are read within bounds (`shelfpick.bounded`: size, nesting, no repeated key) and, with
`SceneRules`, checked against the cell they are for: every object fits under the shelf's top
board and is tall and thick enough for the fingers, and the robot stands outside the workspace.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shelfpick.bounded import Refused, parse_json, read_bounded
from shelfpick.config import Config, load_config
from shelfpick.errors import SceneError
from shelfpick.geometry import bounds, footprint, footprints_overlap
from shelfpick.scene import (
    DEFAULT_HANDLE_LENGTH,
    DEFAULT_HANDLE_WIDTH,
    NO_WALLS,
    SCHEMA,
    SHAPES,
    PoseSigma,
    Scene,
    SceneObject,
    Walls,
    WallsSetting,
    Workspace,
)

_TOP_KEYS = {"schema", "workspace", "robot", "target", "objects"}
_COMMON_KEYS = {"id", "shape", "x", "y", "yaw", "color", "mass", "pose_sigma"}
_SHAPE_KEYS = {
    "box": {"size"},
    "cylinder": {"radius", "height"},
    "cup": {"radius", "height", "handle_length", "handle_width"},
}


@dataclass(frozen=True)
class SceneRules:
    """What a scene file must satisfy beyond the schema: the reading bounds (configs/io.yaml)
    and the physical limits of the cell (configs/cell.yaml, configs/sim.yaml, configs/gripper.yaml)."""

    max_bytes: int
    max_depth: int
    max_height: float  # the shelf's opening less the lift before pulling out
    min_height: float  # the pads close no lower than this
    min_width: float  # the thinnest side (or diameter) the pads hold

    @classmethod
    def from_config(cls, config: Config) -> SceneRules:
        return cls(
            max_bytes=config.io.max_scene_bytes,
            max_depth=config.io.max_depth,
            max_height=config.cell.shelf.clear_height - config.sim.grasp.lift,
            min_height=config.sim.grasp.min_height,
            min_width=config.gripper.min_width,
        )


@functools.cache
def default_rules() -> SceneRules:
    """The rules of the project's default cell (configs/)."""
    return SceneRules.from_config(load_config())


def _number(value: Any, where: str, *, positive: bool = False, nonneg: bool = False) -> float:
    # bool is an int in Python; a JSON `true` standing for a coordinate is a mistake
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(where, f"must be a number, got {_show(value)}")
    try:
        number = float(value)
    except OverflowError:  # an integer past float range
        raise SceneError(where, "must be finite (the number is past float range)") from None
    if not math.isfinite(number):
        raise SceneError(where, "must be finite")
    if positive and number <= 0:
        raise SceneError(where, "must be > 0")
    if nonneg and number < 0:
        raise SceneError(where, "must be >= 0")
    return number


def _show(value: Any) -> str:
    """A value for a message: JSON, at most 60 characters of it."""
    try:
        text = json.dumps(value)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _mapping(value: Any, where: str, allowed: set[str]) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise SceneError(where, "must be an object")
    unknown = sorted(set(value) - allowed)
    if unknown:
        key = f"{where}.{unknown[0]}" if where else unknown[0]
        raise SceneError(key, "unknown field")
    return value


def _required(data: dict[str, Any], key: str, where: str) -> Any:
    if key not in data:
        raise SceneError(f"{where}.{key}" if where else key, "missing")
    return data[key]


def _pair(value: Any, where: str) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise SceneError(where, "must be a list of two numbers")
    return (_number(value[0], f"{where}[0]"), _number(value[1], f"{where}[1]"))


def _interval(value: Any, where: str) -> tuple[float, float]:
    lo, hi = _pair(value, where)
    if hi <= lo:
        raise SceneError(where, "must be [min, max] with max > min")
    return (lo, hi)


def _color(value: Any, where: str) -> tuple[float, float, float]:
    if isinstance(value, str):
        text = value.lstrip("#")
        if len(text) != 6 or any(c not in "0123456789abcdefABCDEF" for c in text):
            raise SceneError(where, "must be [r, g, b] in 0..1 or '#rrggbb'")
        r, g, b = (int(text[i : i + 2], 16) / 255 for i in (0, 2, 4))
        return (r, g, b)
    if not isinstance(value, list) or len(value) != 3:
        raise SceneError(where, "must be [r, g, b] in 0..1 or '#rrggbb'")
    r, g, b = (_number(c, f"{where}[{i}]", nonneg=True) for i, c in enumerate(value))
    rgb = (r, g, b)
    if any(c > 1 for c in rgb):
        raise SceneError(where, "components must lie in 0..1")
    return rgb


def _object(data: Any, where: str) -> SceneObject:
    if not isinstance(data, dict):
        raise SceneError(where, "must be an object")
    shape = _required(data, "shape", where)
    if shape not in SHAPES:
        raise SceneError(f"{where}.shape", f"must be one of {', '.join(SHAPES)}, got {_show(shape)}")
    _mapping(data, where, _COMMON_KEYS | _SHAPE_KEYS[shape])
    oid = _required(data, "id", where)
    if not isinstance(oid, str) or not oid:
        raise SceneError(f"{where}.id", "must be a non-empty string")
    fields: dict[str, Any] = {
        "id": oid,
        "shape": shape,
        "x": _number(_required(data, "x", where), f"{where}.x"),
        "y": _number(_required(data, "y", where), f"{where}.y"),
        "yaw": _number(data.get("yaw", 0.0), f"{where}.yaw"),
    }
    if shape == "box":
        size = _required(data, "size", where)
        if not isinstance(size, list) or len(size) != 3:
            raise SceneError(f"{where}.size", "must be a list [a, b, h]")
        fields["size"] = tuple(_number(v, f"{where}.size[{i}]", positive=True) for i, v in enumerate(size))
    else:
        fields["radius"] = _number(_required(data, "radius", where), f"{where}.radius", positive=True)
        fields["height"] = _number(_required(data, "height", where), f"{where}.height", positive=True)
    if shape == "cup":
        fields["handle_length"] = _number(
            data.get("handle_length", DEFAULT_HANDLE_LENGTH), f"{where}.handle_length", positive=True
        )
        fields["handle_width"] = _number(
            data.get("handle_width", DEFAULT_HANDLE_WIDTH), f"{where}.handle_width", positive=True
        )
    if "color" in data:
        fields["color"] = _color(data["color"], f"{where}.color")
    if "mass" in data:
        fields["mass"] = _number(data["mass"], f"{where}.mass", positive=True)
    if "pose_sigma" in data:
        ps = _mapping(data["pose_sigma"], f"{where}.pose_sigma", {"x", "y", "yaw", "extent"})
        sx, sy, syaw = (
            _number(_required(ps, k, f"{where}.pose_sigma"), f"{where}.pose_sigma.{k}", nonneg=True)
            for k in ("x", "y", "yaw")
        )
        fields["pose_sigma"] = PoseSigma(
            sx, sy, syaw, _extent_sigma(ps.get("extent", [0.0, 0.0]), f"{where}.pose_sigma.extent")
        )
    return SceneObject(**fields)


def _extent_sigma(value: Any, where: str) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise SceneError(where, "must be a list of 2 numbers")
    a, b = (_number(v, f"{where}[{i}]", nonneg=True) for i, v in enumerate(value))
    return (a, b)


_WALL_KEYS = ("left", "right", "back", "thickness")


def _walls(value: Any, x: tuple[float, float], y: tuple[float, float], eps: float) -> WallsSetting:
    """`workspace.walls`: "none", or the walls' inner faces and thickness, every face on or
    outside the workspace (objects stand inside it, so none can then cross a wall)."""
    if value == NO_WALLS:
        return NO_WALLS
    if not isinstance(value, dict):
        raise SceneError("workspace.walls", f'must be "none" or an object {{{", ".join(_WALL_KEYS)}}}')
    _mapping(value, "workspace.walls", set(_WALL_KEYS))
    left, right, back = (
        _number(_required(value, k, "workspace.walls"), f"workspace.walls.{k}") for k in _WALL_KEYS[:3]
    )
    thickness = _number(_required(value, "thickness", "workspace.walls"), "workspace.walls.thickness", positive=True)
    for key, face, edge, inside in (
        ("left", left, x[0], left > x[0] + eps),
        ("right", right, x[1], right < x[1] - eps),
        ("back", back, y[1], back < y[1] - eps),
    ):
        if inside:
            raise SceneError(
                f"workspace.walls.{key}",
                f"{face:g} lies inside the workspace (its {key} edge is {edge:g}): a wall stands on or outside it",
            )
    return Walls(left, right, back, thickness)


def _check_cell(scene: Scene, rules: SceneRules) -> None:
    """Every object is one the cell can take out (any of them may have to be removed), and the
    robot stands outside the workspace."""
    ws = scene.workspace
    bx, by = scene.robot_base
    if ws.x[0] <= bx <= ws.x[1] and ws.y[0] <= by <= ws.y[1]:
        raise SceneError(
            "robot.base",
            f"[{bx:g}, {by:g}] lies inside the workspace (x {list(ws.x)}, y {list(ws.y)}): the arm stands outside it",
        )
    for i, o in enumerate(scene.objects):
        where = f"objects[{i}]"
        height = f"{where}.size[2]" if o.shape == "box" else f"{where}.height"
        if o.top > rules.max_height:
            raise SceneError(
                height,
                f"{o.top:g} m is taller than the shelf's opening takes: at most {rules.max_height:g} m "
                "(cell.shelf.clear_height less sim.grasp.lift, the lift before pulling out)",
            )
        if o.top < rules.min_height:
            raise SceneError(
                height,
                f"{o.top:g} m is too short for the fingers to hold: at least {rules.min_height:g} m "
                "(sim.grasp.min_height, the lowest the pads close)",
            )
        if o.shape == "box":
            assert o.size is not None  # a box has a size
            k = 0 if o.size[0] <= o.size[1] else 1
            thin, width = f"{where}.size[{k}]", o.size[k]
        else:
            assert o.radius is not None  # a round object has a radius
            thin, width = f"{where}.radius", 2 * o.radius
        if width < rules.min_width:
            raise SceneError(
                thin,
                f"{width:g} m across is too thin for the fingers to hold: at least {rules.min_width:g} m "
                "(gripper.min_width)",
            )


def _check_layout(scene: Scene, eps: float) -> None:
    """Footprints inside the workspace and pairwise disjoint (touching is allowed)."""
    ws = scene.workspace
    prints = [footprint(o) for o in scene.objects]
    for i, pieces in enumerate(prints):
        for piece in pieces:
            xmin, xmax, ymin, ymax = bounds(piece)
            if xmin < ws.x[0] - eps or xmax > ws.x[1] + eps or ymin < ws.y[0] - eps or ymax > ws.y[1] + eps:
                raise SceneError(f"objects[{i}]", f"footprint of {scene.objects[i].id!r} leaves the workspace")
    for i in range(len(prints)):
        for j in range(i + 1, len(prints)):
            if footprints_overlap(prints[i], prints[j], eps):
                raise SceneError(
                    f"objects[{j}]",
                    f"footprint of {scene.objects[j].id!r} overlaps objects[{i}] ({scene.objects[i].id!r})",
                )


def scene_from_dict(data: Any, eps: float = 0.0, rules: SceneRules | None = None) -> Scene:
    """Validate a parsed JSON document; `eps` is the overlap tolerance (model.geometry_eps);
    with `rules`, also the cell's physical limits (the schema alone without)."""
    _mapping(data, "", _TOP_KEYS)
    schema = _required(data, "schema", "")
    if schema != SCHEMA:
        raise SceneError("schema", f"must be {SCHEMA!r}, got {_show(schema)}")
    ws = _mapping(_required(data, "workspace", ""), "workspace", {"x", "y", "walls"})
    wx = _interval(_required(ws, "x", "workspace"), "workspace.x")
    wy = _interval(_required(ws, "y", "workspace"), "workspace.y")
    workspace = Workspace(wx, wy, _walls(ws["walls"], wx, wy, eps) if "walls" in ws else None)
    robot = _mapping(_required(data, "robot", ""), "robot", {"base"})
    base = _pair(_required(robot, "base", "robot"), "robot.base")
    objects_raw = _required(data, "objects", "")
    if not isinstance(objects_raw, list) or not objects_raw:
        raise SceneError("objects", "must be a non-empty list")
    objects = tuple(_object(o, f"objects[{i}]") for i, o in enumerate(objects_raw))
    seen: dict[str, int] = {}
    for i, o in enumerate(objects):
        if o.id in seen:
            raise SceneError(f"objects[{i}].id", f"{o.id!r} repeats objects[{seen[o.id]}].id")
        seen[o.id] = i
    target = _required(data, "target", "")
    if not isinstance(target, str):
        raise SceneError("target", "must be a string")
    if target not in seen:
        raise SceneError("target", f"{target!r} is not the id of any object")
    scene = Scene(workspace, base, target, objects)
    if rules is not None:
        _check_cell(scene, rules)
    _check_layout(scene, eps)
    return scene


def load_scene(path: str | Path, eps: float = 0.0, rules: SceneRules | None = None) -> Scene:
    """Load and validate a scene file; every failure is a SceneError naming the file.

    `rules` (default: the project's cell, `default_rules()`) bound the reading and set the
    physical limits."""
    source = str(path)
    rules = rules or default_rules()
    try:
        data = parse_json(read_bounded(path, rules.max_bytes, "io.max_scene_bytes", "scene file"), rules.max_depth)
    except Refused as exc:
        raise SceneError(exc.field, str(exc), source) from None
    try:
        return scene_from_dict(data, eps, rules)
    except SceneError as exc:
        raise exc.with_source(source) from None


def object_to_dict(o: SceneObject) -> dict[str, Any]:
    out: dict[str, Any] = {"id": o.id, "shape": o.shape, "x": o.x, "y": o.y, "yaw": o.yaw}
    if o.shape == "box":
        assert o.size is not None  # a box has a size
        out["size"] = list(o.size)
    else:
        out["radius"] = o.radius
        out["height"] = o.height
    if o.shape == "cup":
        out["handle_length"] = o.handle_length
        out["handle_width"] = o.handle_width
    if o.color is not None:
        out["color"] = list(o.color)
    if o.mass is not None:
        out["mass"] = o.mass
    if o.pose_sigma is not None:
        out["pose_sigma"] = {"x": o.pose_sigma.x, "y": o.pose_sigma.y, "yaw": o.pose_sigma.yaw}
        if any(o.pose_sigma.extent):
            out["pose_sigma"]["extent"] = list(o.pose_sigma.extent)
    return out


def workspace_to_dict(ws: Workspace) -> dict[str, Any]:
    """The workspace as a file has it; walls only where the scene names its own (absent, a
    reader takes the configured shelf's, as this scene does)."""
    out: dict[str, Any] = {"x": list(ws.x), "y": list(ws.y)}
    if isinstance(ws.walls, Walls):
        w = ws.walls
        out["walls"] = {"left": w.left, "right": w.right, "back": w.back, "thickness": w.thickness}
    elif ws.walls == NO_WALLS:
        out["walls"] = NO_WALLS
    return out


def scene_to_dict(scene: Scene) -> dict[str, Any]:
    return {
        "schema": SCHEMA,
        "workspace": workspace_to_dict(scene.workspace),
        "robot": {"base": list(scene.robot_base)},
        "target": scene.target,
        "objects": [object_to_dict(o) for o in scene.objects],
    }


def save_scene(scene: Scene, path: str | Path) -> None:
    """Write atomically, so an interrupted write never leaves a truncated scene behind."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(scene_to_dict(scene), indent=2) + "\n")
    tmp.replace(path)
