"""The robot as one URDF: pybullet_data's Franka Panda arm without its hand, plus our 2F-85.

PyBullet's IK and collision queries work on one multibody, so the two descriptions are
merged into a single file (written once to a cache folder) rather than joined by a
constraint, which would let the gripper sag and would hide it from the arm's IK.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import xml.etree.ElementTree as ET
from functools import lru_cache
from importlib import resources
from pathlib import Path

import pybullet_data

PANDA_HAND_PARTS = {"panda_hand", "panda_leftfinger", "panda_rightfinger", "panda_grasptarget"}
ARM_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
FINGER_JOINTS = ["robotiq_left_finger_joint", "robotiq_right_finger_joint"]
PINCH_LINK = "robotiq_pinch"
PAD_LINKS = ["robotiq_left_pad", "robotiq_right_pad"]
FINGER_LINKS = ["robotiq_left_finger", "robotiq_right_finger", *PAD_LINKS]
CAMERA_LINK = "wrist_camera"
# Turned so that, with the tool horizontal and the camera on top, the wrist (panda_link7's
# offset housing) hangs as little as possible below the tool axis: about 8 cm, which sets the
# lowest grasp height (configs/sim.yaml grasp.min_height). The Panda's own hand sits at -45°.
MOUNT_RPY = "0 0 3.14159265359"


def gripper_urdf_text() -> str:
    return resources.files("shelfpick.execution").joinpath("models/robotiq_2f85.urdf").read_text()


def _panda_without_hand() -> ET.Element:
    data = Path(pybullet_data.getDataPath()) / "franka_panda"
    root = ET.parse(data / "panda.urdf").getroot()

    def joins_hand(joint: ET.Element) -> bool:
        ends = (joint.find("child"), joint.find("parent"))
        return any(e is not None and e.get("link") in PANDA_HAND_PARTS for e in ends)

    for el in list(root):
        if (el.tag == "link" and el.get("name") in PANDA_HAND_PARTS) or (el.tag == "joint" and joins_hand(el)):
            root.remove(el)
    for mesh in root.iter("mesh"):
        mesh.set("filename", str(data / mesh.get("filename", "").removeprefix("package://")))
    return root


@lru_cache(maxsize=2)
def combined_urdf_text(visual: bool = True) -> str:
    """The merged URDF's text, built once per process from files that do not change while it
    runs: parsing and writing the XML again took a few milliseconds per world built.

    `visual=False`: without the links' visual meshes, for worlds nothing renders (PyBullet
    loads the arm in 12 ms without them, 60 ms with them, a third of building a planning-only
    world); the links, joints, inertias and collision shapes are the same."""
    root = _panda_without_hand()
    gripper = ET.fromstring(gripper_urdf_text())
    known = {m.get("name") for m in root.iter("material") if m.get("name")}
    for el in gripper:
        if el.tag == "material" and el.get("name") in known:
            continue
        root.append(el)
    mount = ET.SubElement(root, "joint", name="robotiq_mount_joint", type="fixed")
    ET.SubElement(mount, "parent", link="panda_link8")
    ET.SubElement(mount, "child", link="robotiq_base")
    ET.SubElement(mount, "origin", xyz="0 0 0", rpy=MOUNT_RPY)
    root.set("name", "panda_robotiq_2f85")
    if not visual:
        for link in root.iter("link"):
            for shape in link.findall("visual"):
                link.remove(shape)
    return ET.tostring(root, encoding="unicode")


def robot_urdf_path(visual: bool = True) -> Path:
    """Path of the merged URDF (`visual`: with the links' visual meshes), rewritten only when
    its content changes."""
    text = combined_urdf_text(visual)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    folder = Path(os.environ.get("SHELFPICK_CACHE", Path(tempfile.gettempdir()) / "shelfpick"))
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"panda_robotiq_2f85_{digest}.urdf"
    if not path.exists():
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        tmp.replace(path)
    return path
