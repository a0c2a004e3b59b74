"""Training frames for the learned detector: generated scenes rendered by the simulated camera,
with the labels the simulator knows (docs/dataset.md).

Every random choice (the scene, the tripod's jitter, prints or flat paint) comes from the seed
and the frame's scene index, so a frame can be regenerated alone and a dataset is the same on
every machine. Labels hold each object's pose after the world settled (what the camera sees),
not only the generated scene, and its visible fraction in that frame: the share of its pixels
seen compared with rendering it alone, counted on every `visibility_stride`-th pixel (the alone
renders are the slow part, and a fraction needs no full resolution).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from shelfpick.config import Config
from shelfpick.errors import InputError

__all__ = [
    "DATASET_SCHEMA",
    "FRAME_SCHEMA",
    "LabelledFrame",
    "dataset_frames",
    "generate_dataset",
    "has_printed_appearance",
    "iter_frames",
    "labelled_scene_frames",
    "read_frame",
    "scene_plan",
]

DATASET_SCHEMA = "shelfpick.detector-data/1"
FRAME_SCHEMA = "shelfpick.detector-frame/1"
INFO = "dataset.json"


@dataclass
class LabelledFrame:
    """One frame with its labels: `instances` H×W int16, the index into `labels["objects"]` of the
    object each pixel shows (-1: none of them)."""

    rgb: np.ndarray
    depth_mm: np.ndarray
    intrinsics: tuple[float, float, float, float, float, float]  # width, height, fx, fy, cx, cy
    world_from_camera: np.ndarray
    instances: np.ndarray
    labels: dict[str, Any]

    def frame(self):
        from shelfpick.frame import Frame, Intrinsics

        w, h, fx, fy, cx, cy = self.intrinsics
        return Frame(self.rgb, self.depth_mm, Intrinsics(int(w), int(h), fx, fy, cx, cy), self.world_from_camera, 0)


def _update_if_present(model, path: tuple[str, ...], value):
    """`model` with the nested field at `path` set, or `model` unchanged when the config has no
    such field (the printed appearance and lighting are another branch's; until it is merged
    only flat paint exists)."""
    head, rest = path[0], path[1:]
    if head not in type(model).model_fields:
        return model
    if not rest:
        return model.model_copy(update={head: value})
    inner = getattr(model, head)
    new = _update_if_present(inner, rest, value)
    return model if new is inner else model.model_copy(update={head: new})


def has_printed_appearance(config: Config) -> bool:
    return "appearance" in type(config.sim).model_fields


def scene_plan(index: int, seed: int, config: Config) -> dict[str, Any]:
    """What scene `index` of a dataset with `seed` is: its object count, scene seed, tripod
    jitter and appearance. A pure function of its arguments."""
    d = config.detector.data
    rng = np.random.default_rng([seed, index, 0xDA7A])
    lo, hi = d.n_objects
    jitter = {
        mount: {
            "eye": [float(v) for v in rng.uniform(-d.eye_jitter, d.eye_jitter, 3)],
            "target": [float(v) for v in rng.uniform(-d.target_jitter, d.target_jitter, 3)],
        }
        for mount in d.mounts
    }
    printed = bool(rng.random() < d.printed_fraction) and has_printed_appearance(config)
    # drawn whether or not they apply, so that a scene's other draws do not depend on them
    keep_main = bool(rng.random() < d.keep_main_colour_fraction)
    lit = bool(rng.random() < d.random_lighting_fraction)
    return {
        "n": int(rng.integers(lo, hi + 1)),
        "scene_seed": int(rng.integers(0, 2**31 - 1)),
        "jitter": jitter,
        "appearance": "printed" if printed else "flat",
        "appearance_seed": int(rng.integers(0, 2**31 - 1)),
        "keep_main_colour": printed and keep_main,
        "random_lighting": printed and lit,
    }


def _scene_config(config: Config, plan: dict[str, Any]) -> Config:
    cam = config.camera
    for mount, j in plan["jitter"].items():
        m = getattr(cam, mount)
        eye = tuple(float(a + b) for a, b in zip(m.eye, j["eye"]))
        target = tuple(float(a + b) for a, b in zip(m.target, j["target"]))
        cam = cam.model_copy(update={mount: m.model_copy(update={"eye": eye, "target": target})})
    config = config.model_copy(update={"camera": cam})
    config = _update_if_present(config, ("sim", "appearance", "mode"), plan["appearance"])
    if plan["appearance"] == "printed":
        config = _update_if_present(
            config, ("sim", "appearance", "print", "keep_main_colour"), plan["keep_main_colour"]
        )
    return _update_if_present(config, ("sim", "appearance", "lighting", "random"), plan["random_lighting"])


def _world(scene, config: Config, appearance_seed: int):
    from shelfpick.execution.world import SimWorld

    return SimWorld(scene, config, appearance_seed=appearance_seed)


def _alone_counts(world, mount: str, config: Config, stride: int) -> dict[str, int]:
    """Each object's pixel count rendered with every other object moved away, at 1/stride."""
    import pybullet as pb

    from shelfpick.execution import camera as cam
    from shelfpick.execution.collision import preserved
    from shelfpick.execution.feasibility import AWAY
    from shelfpick.frame import Intrinsics

    k = cam.intrinsics_of(config.camera)
    small = Intrinsics(
        k.width // stride, k.height // stride, k.fx / stride, k.fy / stride, k.cx / stride, k.cy / stride
    )
    near, far = config.camera.clip
    pose = cam.tripod_pose(getattr(config.camera, mount))
    view = np.linalg.inv(pose @ cam.GL_FROM_OPTICAL)
    proj = cam.projection_matrix(small, near, far)
    out = {}
    with preserved(world):
        world.set_arm(getattr(config.camera, mount).arm_park)  # as `capture` shoots it: the arm aside
        for oid in world.bodies:
            pb.resetBasePositionAndOrientation(world.bodies[oid], AWAY, (0, 0, 0, 1), physicsClientId=world.client)
        for oid, body in world.bodies.items():
            pos, orn = world.start_poses[oid]
            pb.resetBasePositionAndOrientation(body, pos, orn, physicsClientId=world.client)
            seg = pb.getCameraImage(
                small.width,
                small.height,
                viewMatrix=view.T.flatten().tolist(),
                projectionMatrix=proj.T.flatten().tolist(),
                renderer=pb.ER_TINY_RENDERER,
                physicsClientId=world.client,
            )[4]
            seg = np.asarray(seg, dtype=np.int64).reshape(small.height, small.width)
            out[oid] = int((seg == body).sum())
            pb.resetBasePositionAndOrientation(body, AWAY, (0, 0, 0, 1), physicsClientId=world.client)
    return out


def _object_label(obj, index: int, pos, orn) -> dict[str, Any]:
    import pybullet as pb

    yaw = float(pb.getEulerFromQuaternion(orn)[2])
    label: dict[str, Any] = {"index": index, "id": obj.id, "shape": obj.shape}
    label.update({"x": float(pos[0]), "y": float(pos[1]), "yaw": yaw})
    if obj.shape == "box":
        label["size"] = [float(v) for v in obj.size]
    else:
        label.update({"radius": float(obj.radius), "height": float(obj.height)})
        if obj.shape == "cup":
            label.update({"handle_length": float(obj.handle_length), "handle_width": float(obj.handle_width)})
    return label


def labelled_scene_frames(index: int, seed: int, config: Config) -> list[LabelledFrame]:
    """Scene `index` of the dataset: one labelled frame per configured mount."""
    from shelfpick.datasets.generator import generate_scene
    from shelfpick.execution.camera import intrinsics_of
    from shelfpick.execution.recording import capture
    from shelfpick.scene_io import scene_to_dict

    d = config.detector.data
    plan = scene_plan(index, seed, config)
    scene_config = _scene_config(config, plan)
    scene = generate_scene(plan["n"], plan["scene_seed"], scene_config)
    rng = np.random.default_rng([seed, index, 0xCA3])
    k = intrinsics_of(scene_config.camera)
    frames = []
    with _world(scene, scene_config, plan["appearance_seed"]) as world:
        for mount in d.mounts:
            frame, seg = capture(world, mount, scene_config, rng)
            alone = _alone_counts(world, mount, scene_config, d.visibility_stride)
            inst = np.full(seg.shape, -1, dtype=np.int16)
            objects = []
            for i, obj in enumerate(scene.objects):
                body = world.bodies[obj.id]
                mask = seg == body
                inst[mask] = i
                pos, orn = world.pose(obj.id)
                label = _object_label(obj, i, pos, orn)
                seen = int(mask[:: d.visibility_stride, :: d.visibility_stride].sum())
                label["visible_pixels"] = int(mask.sum())
                label["visible_fraction"] = min(1.0, seen / alone[obj.id]) if alone[obj.id] else 0.0
                objects.append(label)
            labels = {
                "schema": FRAME_SCHEMA,
                "scene_index": index,
                "mount": mount,
                "appearance": plan["appearance"],
                "keep_main_colour": plan["keep_main_colour"],
                "random_lighting": plan["random_lighting"],
                "jitter": plan["jitter"][mount],
                "scene": scene_to_dict(scene),
                "objects": objects,
            }
            intr = (float(k.width), float(k.height), k.fx, k.fy, k.cx, k.cy)
            frames.append(LabelledFrame(frame.rgb, frame.depth_mm, intr, frame.world_from_camera, inst, labels))
    return frames


def _write_frame(folder: Path, name: str, f: LabelledFrame) -> None:
    np.savez_compressed(
        folder / f"{name}.npz",
        rgb=f.rgb,
        depth_mm=f.depth_mm,
        intrinsics=np.array(f.intrinsics, dtype=np.float64),
        world_from_camera=f.world_from_camera.astype(np.float64),
        instances=f.instances,
    )
    (folder / f"{name}.json").write_text(json.dumps(f.labels, indent=1))


def generate_dataset(
    frames: int,
    out: Path,
    seed: int,
    config: Config,
    progress: Callable[[int], object] | None = None,
) -> dict[str, Any]:
    """`frames` labelled frames into the (new, empty) folder `out`; returns dataset.json's content."""
    per_scene = len(config.detector.data.mounts)
    written = 0
    index = 0
    while written < frames:
        for f in labelled_scene_frames(index, seed, config)[: frames - written]:
            _write_frame(out, f"{written:06d}", f)
            written += 1
            if progress is not None:
                progress(1)
        index += 1
    info = {
        "schema": DATASET_SCHEMA,
        "frames": frames,
        "scenes": math.ceil(frames / per_scene),
        "seed": seed,
        "data": config.detector.data.model_dump(),
        "printed_available": has_printed_appearance(config),
    }
    (out / INFO).write_text(json.dumps(info, indent=1))
    return info


def dataset_frames(folder: str | Path) -> list[Path]:
    """The frames' .npz files of a dataset folder, in order; an InputError naming the folder when
    it holds none."""
    path = Path(folder)
    if not path.is_dir():
        raise InputError("no such dataset folder", str(folder))
    files = sorted(path.glob("*.npz"))
    if not files:
        raise InputError("holds no frames (*.npz with a .json beside each; shelfpick dataset generate)", str(folder))
    return files


def read_frame(npz: str | Path) -> LabelledFrame:
    """One frame and its labels; an InputError naming the file when either is unreadable."""
    npz = Path(npz)
    try:
        with np.load(npz) as z:
            arrays = {k: z[k] for k in ("rgb", "depth_mm", "intrinsics", "world_from_camera", "instances")}
        labels = json.loads(npz.with_suffix(".json").read_text())
    except (OSError, ValueError, KeyError) as exc:
        raise InputError(f"not a readable dataset frame: {exc}", str(npz)) from None
    if labels.get("schema") != FRAME_SCHEMA:
        raise InputError(f"labels are not {FRAME_SCHEMA}", str(npz.with_suffix(".json")))
    intr = tuple(float(v) for v in arrays["intrinsics"])
    return LabelledFrame(
        arrays["rgb"],
        arrays["depth_mm"],
        intr,  # type: ignore[arg-type]
        arrays["world_from_camera"],
        arrays["instances"],
        labels,
    )


def iter_frames(folder: str | Path) -> Iterator[LabelledFrame]:
    for f in dataset_frames(folder):
        yield read_frame(f)
