"""What each object wears in the simulator: the appearance modes and the image per object.

`flat` paints every object one colour, as the simulator always has; `printed` dresses each in
an image wrapped on its surfaces (uv_layout.py): the built-in procedural prints (prints.py), or
images from a folder the user gives (`sim.appearance.textures`), and the target may wear an
image of its own (`target_texture`), which no other object wears. `APPEARANCE_MODES` is the one
list of modes: CLI choices and the config literal come from it. Which image an object wears is
drawn from the appearance seed and the object's id, so a scene dresses the same way for the same
seed whatever else a run draws. Nothing here imports the physics engine.
"""

from __future__ import annotations

import hashlib
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shelfpick.config import AppearanceConfig, Config, ObjectPhysics
from shelfpick.errors import InputError
from shelfpick.scene import Scene, SceneObject

__all__ = [
    "APPEARANCE_MODES",
    "IMAGE_SUFFIXES",
    "ImageSource",
    "check_appearance",
    "main_colour",
    "object_images",
    "plain",
    "print_rng",
    "with_appearance",
]

APPEARANCE_MODES: tuple[str, ...] = ("flat", "printed")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
_FORMATS = ("PNG", "JPEG")


@dataclass(frozen=True)
class ImageSource:
    """An image file as worn: its pixels and a digest of them, so that the same picture under two
    names counts as one (the target's is never worn by another object)."""

    path: Path
    pixels: np.ndarray
    digest: str


def _read_image(path: Path, max_side: int) -> ImageSource:
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            if im.format not in _FORMATS:
                raise InputError(f"not a PNG or JPEG image ({im.format or 'unknown format'})", str(path))
            rgb = im.convert("RGB")
    except (UnidentifiedImageError, SyntaxError, ValueError) as exc:
        raise InputError(f"not a readable PNG or JPEG image ({exc})", str(path)) from None
    except OSError as exc:
        raise InputError(f"cannot read the image ({exc.strerror or exc})", str(path)) from None
    scale = max_side / max(rgb.size)
    if scale < 1:
        rgb = rgb.resize((max(1, round(rgb.width * scale)), max(1, round(rgb.height * scale))), Image.Resampling.BOX)
    pixels = np.asarray(rgb, dtype=np.uint8).copy()
    return ImageSource(path, pixels, hashlib.sha256(pixels.tobytes() + str(pixels.shape).encode()).hexdigest())


def _folder_images(folder: str, max_side: int) -> list[ImageSource]:
    path = Path(folder)
    if not path.exists():
        raise InputError("no such textures folder", folder)
    if not path.is_dir():
        raise InputError("the textures option takes a folder of PNG/JPEG images, and this is not a folder", folder)
    try:
        files = sorted(p for p in path.iterdir() if not p.name.startswith("."))
    except OSError as exc:
        raise InputError(f"cannot list the textures folder ({exc.strerror or exc})", folder) from None
    images = []
    for f in files:
        if f.is_dir():
            continue
        if f.suffix.lower() not in IMAGE_SUFFIXES:
            raise InputError(
                f"not an image the textures folder may hold (expected {', '.join(IMAGE_SUFFIXES)})", str(f)
            )
        images.append(_read_image(f, max_side))
    if not images:
        raise InputError(f"the textures folder holds no image ({', '.join(IMAGE_SUFFIXES)})", folder)
    return images


def _target_image(file: str, max_side: int) -> ImageSource:
    path = Path(file)
    if not path.exists():
        raise InputError("no such target texture file", file)
    if path.is_dir():
        raise InputError("the target texture is one image file, and this is a folder", file)
    return _read_image(path, max_side)


def check_appearance(config: Config) -> None:
    """Refuse, before any work, a textures folder or target texture that cannot be worn (InputError
    naming the path and what is wrong)."""
    app = config.sim.appearance
    if app.textures is not None:
        _folder_images(app.textures, app.print.max_side_px)
    if app.target_texture is not None:
        _target_image(app.target_texture, app.print.max_side_px)


def with_appearance(
    config: Config,
    mode: str | None = None,
    textures: str | None = None,
    target_texture: str | None = None,
    lighting: str | None = None,
) -> Config:
    """`config` with the command line's appearance options laid over sim.appearance (None: as
    configured); `lighting` is `fixed` or `random`."""
    app = config.sim.appearance
    update: dict[str, object] = {}
    if mode is not None:
        update["mode"] = mode
    if textures is not None:
        update["textures"] = textures
    if target_texture is not None:
        update["target_texture"] = target_texture
    if lighting is not None:
        update["lighting"] = app.lighting.model_copy(update={"random": lighting == "random"})
    if not update:
        return config
    sim = config.sim.model_copy(update={"appearance": app.model_copy(update=update)})
    return config.model_copy(update={"sim": sim})


def plain(config: Config) -> Config:
    """`config` with flat paint: for worlds no camera looks at (a planner's belief), which need
    no prints."""
    app = config.sim.appearance
    if not app.printed:
        return config
    flat = app.model_copy(update={"mode": "flat", "textures": None, "target_texture": None})
    return config.model_copy(update={"sim": config.sim.model_copy(update={"appearance": flat})})


def main_colour(obj: SceneObject, scene: Scene, paint: ObjectPhysics) -> tuple[float, float, float]:
    """The colour a flat world paints `obj`: its own, the target colour, or its palette colour."""
    if obj.color is not None:
        return tuple(obj.color)  # type: ignore[return-value]
    if obj.id == scene.target:
        return paint.target_color
    return paint.palette[scene.index(obj.id) % len(paint.palette)]


_PICK, _PRINT = 0, 1  # the two draws an object's dress takes, from streams of their own


def _object_rng(seed: int, oid: str, stream: int = _PICK) -> np.random.Generator:
    return np.random.default_rng([seed, zlib.crc32(oid.encode()), stream])


def object_images(scene: Scene, config: Config, seed: int) -> dict[str, np.ndarray | None]:
    """The image each object wears from the given files (object id → RGB uint8 array), or None
    where it wears a procedural print: every object without given images, the others when the
    only given image is the target's."""
    app: AppearanceConfig = config.sim.appearance
    pool = _folder_images(app.textures, app.print.max_side_px) if app.textures is not None else []
    out: dict[str, np.ndarray | None] = {o.id: None for o in scene.objects}
    target_digest = None
    if app.target_texture is not None:
        tex = _target_image(app.target_texture, app.print.max_side_px)
        out[scene.target], target_digest = tex.pixels, tex.digest
    elif pool:
        pick = pool[int(_object_rng(seed, scene.target).integers(len(pool)))]
        out[scene.target], target_digest = pick.pixels, pick.digest
    others = [im for im in pool if im.digest != target_digest]
    if others:
        for o in scene.objects:
            if o.id != scene.target:
                out[o.id] = others[int(_object_rng(seed, o.id).integers(len(others)))].pixels
    return out


def print_rng(seed: int, oid: str) -> np.random.Generator:
    """The generator an object's procedural print is drawn from."""
    return _object_rng(seed, oid, _PRINT)
