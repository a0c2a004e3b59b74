"""A hand-eye calibration file: the one transform a realsense-ros recording lacks.

The wrapper publishes the camera's own tree (camera_link -> ... -> optical frames) and nothing
that says where the camera stands; users find that by hand-eye calibration. The file is the
YAML easy_handeye writes, so its output is used as it is:

    parameters:
      eye_on_hand: false              # true: the camera rides on the robot's tool
      robot_base_frame: base_link     # the parent when eye_on_hand is false
      robot_effector_frame: panda_hand  # the parent when eye_on_hand is true
      tracking_base_frame: camera_link  # the child: the camera frame calibrated
    transformation: {x: 0.1, y: -0.4, z: 0.5, qx: 0.0, qy: 0.0, qz: 0.0, qw: 1.0}

`transformation` is the child's pose in the parent (TF's parent -> child). Other keys easy_handeye
writes under `parameters` (namespace, move_group, ...) are ignored.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator
from pytransform3d.transformations import transform_from_pq

from shelfpick.errors import InputError

__all__ = ["Extrinsics", "load_extrinsics"]

# Files larger than this are not calibrations; refusing them early keeps a wrong path harmless.
MAX_BYTES = 1 << 16


class _Parameters(BaseModel):
    model_config = ConfigDict(extra="ignore")
    eye_on_hand: bool = False
    robot_base_frame: str | None = Field(default=None, min_length=1)
    robot_effector_frame: str | None = Field(default=None, min_length=1)
    tracking_base_frame: str = Field(min_length=1)

    @model_validator(mode="after")
    def _parent_given(self) -> _Parameters:
        need = "robot_effector_frame" if self.eye_on_hand else "robot_base_frame"
        if getattr(self, need) is None:
            raise ValueError(f"{need} is needed when eye_on_hand is {str(self.eye_on_hand).lower()}")
        return self


class _Transformation(BaseModel):
    model_config = ConfigDict(extra="forbid")
    x: float
    y: float
    z: float
    qx: float
    qy: float
    qz: float
    qw: float

    @model_validator(mode="after")
    def _finite(self) -> _Transformation:
        values = list(self.model_dump().values())
        if not all(math.isfinite(v) for v in values):
            raise ValueError("every value must be finite")
        if math.hypot(self.qx, self.qy, self.qz, self.qw) < 1e-6:
            raise ValueError("the quaternion is zero")
        return self


class _File(BaseModel):
    model_config = ConfigDict(extra="ignore")
    parameters: _Parameters
    transformation: _Transformation


@dataclass(frozen=True)
class Extrinsics:
    """parent_from_child: the calibrated child frame's pose in its parent."""

    parent: str
    child: str
    parent_from_child: np.ndarray


def load_extrinsics(path: str | os.PathLike) -> Extrinsics:
    """The calibration in `path`, or an InputError naming the file and the field."""
    source = str(path)
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_BYTES + 1)
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror}", source) from None
    if len(raw) > MAX_BYTES:
        raise InputError(f"larger than {MAX_BYTES} bytes: not a calibration file", source)
    try:
        data = yaml.safe_load(raw.decode("utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise InputError(f"not YAML: {str(exc).splitlines()[0]}", source) from None
    try:
        parsed = _File.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "file"
        raise InputError(f"{where}: {first['msg']} (see docs/recordings.md)", source) from None
    p, t = parsed.parameters, parsed.transformation
    parent = p.robot_effector_frame if p.eye_on_hand else p.robot_base_frame
    pq = np.array([t.x, t.y, t.z, t.qw, t.qx, t.qy, t.qz])
    pq[3:] /= np.linalg.norm(pq[3:])
    return Extrinsics(str(parent).lstrip("/"), p.tracking_base_frame.lstrip("/"), transform_from_pq(pq))
