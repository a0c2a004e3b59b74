"""The scene: the one data type every stage exchanges (`shelfpick.scene/1`, docs/model.md, "Scene files").

Perception writes it, planners and the simulator read it; reading and writing live in
`shelfpick.scene_io`. Instances are immutable so a planner can never alter the world it was
given.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Any, Literal

SCHEMA = "shelfpick.scene/1"
SHAPES = ("box", "cylinder", "cup")
Shape = Literal["box", "cylinder", "cup"]

DEFAULT_HANDLE_LENGTH = 0.025
DEFAULT_HANDLE_WIDTH = 0.01


@dataclass(frozen=True)
class PoseSigma:
    """Per-object pose uncertainty (standard deviations), written by perception.

    `extent` is the σ of the footprint's two extents (a box's a and b; a round object's
    diameter, twice): the grip width a face offers is one of them, so a planner that wants
    a grasp to fit the stroke for sure needs it as well as the position's σ.
    """

    x: float
    y: float
    yaw: float
    extent: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class SceneObject:
    id: str
    shape: Shape
    x: float
    y: float
    yaw: float = 0.0
    size: tuple[float, float, float] | None = None  # box only: [a, b, h], a along local x
    radius: float | None = None  # cylinder and cup
    height: float | None = None  # cylinder and cup
    handle_length: float = DEFAULT_HANDLE_LENGTH  # cup only
    handle_width: float = DEFAULT_HANDLE_WIDTH  # cup only
    color: tuple[float, float, float] | None = None
    mass: float | None = None
    pose_sigma: PoseSigma | None = None

    @property
    def position(self) -> tuple[float, float]:
        return (self.x, self.y)

    @property
    def top(self) -> float:
        """Height of the object's top above the shelf surface."""
        if self.shape == "box":
            assert self.size is not None  # a box has a size, a round object a radius and height
            return self.size[2]
        assert self.height is not None
        return self.height

    def moved(self, **changes: Any) -> SceneObject:
        return replace(self, **changes)


@dataclass(frozen=True)
class Walls:
    """The shelf's fixed walls (`workspace.walls`): the inner faces of the left and right side
    walls (x) and of the back wall (y), and their thickness. They are never removed; a
    corridor meeting one is not a way the gripper can come (docs/model.md, "Walls")."""

    left: float
    right: float
    back: float
    thickness: float


NO_WALLS: Literal["none"] = "none"  # `workspace.walls: "none"`: an open table, the model of version 1
WallsSetting = Walls | Literal["none"] | None  # None: the configured shelf's walls (shelfpick.walls)


@dataclass(frozen=True)
class Workspace:
    x: tuple[float, float]
    y: tuple[float, float]
    # None leaves the walls to the configured shelf, so a scene built without a word about
    # walls (a generated or perceived one) stands in the shelf the simulator builds
    walls: WallsSetting = None

    @property
    def width(self) -> float:
        return self.x[1] - self.x[0]

    @property
    def depth(self) -> float:
        return self.y[1] - self.y[0]


@dataclass(frozen=True)
class Scene:
    workspace: Workspace
    robot_base: tuple[float, float]
    target: str
    objects: tuple[SceneObject, ...]
    schema: str = SCHEMA
    _index: dict[str, int] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        self._index.update({o.id: i for i, o in enumerate(self.objects)})

    @property
    def ids(self) -> list[str]:
        return [o.id for o in self.objects]

    def index(self, object_id: str) -> int:
        return self._index[object_id]

    def get(self, object_id: str) -> SceneObject:
        return self.objects[self._index[object_id]]

    @property
    def target_index(self) -> int:
        return self._index[self.target]

    def __len__(self) -> int:
        return len(self.objects)

    def without(self, object_ids: Iterable[str]) -> Scene:
        """The scene after the given obstacles were taken out (the target may not be removed)."""
        gone = set(object_ids)
        return Scene(self.workspace, self.robot_base, self.target, tuple(o for o in self.objects if o.id not in gone))


_NATURAL = re.compile(r"(\d+)")


@lru_cache(maxsize=4096)
def natural_key(object_id: str) -> tuple[int | str, ...]:
    """Sort key that puts `o2` before `o10`; the tie-break order of every planner."""
    return tuple(int(p) if p.isdigit() else p for p in _NATURAL.split(object_id))
