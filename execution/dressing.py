"""Printed objects in a PyBullet world: each visual a UV-mapped mesh wearing its image.

A world that dresses its objects owns a temporary folder for the OBJ meshes and PNG textures it
writes (PyBullet loads both from files) and removes it when the world closes. Collision shapes
are not made here: they stay the primitive shapes of a flat world.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np
import pybullet as pb

from shelfpick.config import Config
from shelfpick.execution.appearance import main_colour, object_images, print_rng
from shelfpick.execution.prints import procedural_print
from shelfpick.execution.uv_layout import net_of, obj_text
from shelfpick.scene import Scene, SceneObject

WHITE = [1.0, 1.0, 1.0, 1.0]  # a textured visual's colour: the texture times this


class Dresser:
    """The images a scene's objects wear and the files that put them on."""

    def __init__(self, scene: Scene, config: Config, seed: int, client: int):
        self.scene, self.config, self.client = scene, config, client
        self.app = config.sim.appearance
        self.folder = Path(tempfile.mkdtemp(prefix="shelfpick-appearance-"))
        given = object_images(scene, config, seed)
        self.textures: dict[str, np.ndarray] = {}
        for obj in scene.objects:
            image = given[obj.id]
            if image is None:
                colour = main_colour(obj, scene, config.sim.objects)
                image = procedural_print(net_of(obj), colour, self.app.print, print_rng(seed, obj.id))
            self.textures[obj.id] = image
        self._index = {o.id: i for i, o in enumerate(scene.objects)}

    def visual(self, obj: SceneObject, handle_half=None, handle_pos=None) -> int:
        path = self.folder / f"object{self._index[obj.id]}.obj"
        path.write_text(obj_text(obj, self.app.cylinder_segments, handle_half, handle_pos))
        return pb.createVisualShape(
            pb.GEOM_MESH, fileName=str(path), meshScale=[1.0, 1.0, 1.0], rgbaColor=WHITE, physicsClientId=self.client
        )

    def wear(self, obj: SceneObject, body: int) -> None:
        from PIL import Image

        path = self.folder / f"object{self._index[obj.id]}.png"
        Image.fromarray(self.textures[obj.id]).save(path)
        texture = pb.loadTexture(str(path), physicsClientId=self.client)
        pb.changeVisualShape(body, -1, textureUniqueId=texture, physicsClientId=self.client)

    def close(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)
