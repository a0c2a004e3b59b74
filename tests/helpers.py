"""Shared test helpers: config overrides and small hand-built scenes, imported as `tests.helpers`."""

from __future__ import annotations

import json
from pathlib import Path

from shelfpick.config import Config, load_config
from shelfpick.scene import Scene, SceneObject, Workspace


def cfg_with(tmp_path: Path, **sections) -> Config:
    """The default config with some sections overridden, through a real override file."""
    import yaml

    path = tmp_path / "override.yaml"
    path.write_text(yaml.safe_dump(sections))
    return load_config(path)


def cyl(oid: str, x: float, y: float, r: float = 0.02, h: float = 0.1) -> SceneObject:
    return SceneObject(oid, "cylinder", x, y, radius=r, height=h)


def box(oid: str, x: float, y: float, a: float, b: float, yaw: float = 0.0, h: float = 0.15) -> SceneObject:
    return SceneObject(oid, "box", x, y, yaw, size=(a, b, h))


def cup(oid: str, x: float, y: float, yaw: float, r: float = 0.03, hl: float = 0.025, hw: float = 0.01) -> SceneObject:
    return SceneObject(oid, "cup", x, y, yaw, radius=r, height=0.1, handle_length=hl, handle_width=hw)


def make_scene(objects, target: str = "t", base=(0.0, -0.3), x=(-0.5, 0.5), y=(0.0, 0.6)) -> Scene:
    return Scene(Workspace(x, y), base, target, tuple(objects))


SPEC_EXAMPLE = {
    "schema": "shelfpick.scene/1",
    "workspace": {"x": [-0.3, 0.3], "y": [0.0, 0.4]},
    "robot": {"base": [0.0, -0.3]},
    "target": "target",
    "objects": [
        {"id": "target", "shape": "box", "x": 0.02, "y": 0.25, "yaw": 0.4, "size": [0.12, 0.05, 0.16]},
        {"id": "o1", "shape": "cylinder", "x": -0.05, "y": 0.12, "radius": 0.03, "height": 0.12},
        {
            "id": "o2",
            "shape": "cup",
            "x": 0.1,
            "y": 0.1,
            "yaw": 1.2,
            "radius": 0.035,
            "height": 0.09,
            "handle_length": 0.025,
            "handle_width": 0.01,
        },
    ],
}


def spec_example() -> dict:
    return json.loads(json.dumps(SPEC_EXAMPLE))


# -- synthetic prints: colour changes painted on rendered objects, depth left as rendered ----------

PRINT_KINDS = ("stripes", "blocks", "label")


def _pattern(rows, cols, kind: str, n_colours: int, period_px: int, box=None):
    """Palette index per pixel: stripes across rows, a checker of blocks, or a white label
    (index -1) over the middle third of the object's bounding box on the first colour."""
    import numpy as np

    if kind == "stripes":
        return (rows // period_px) % n_colours
    if kind == "blocks":
        return ((rows // period_px) + (cols // period_px)) % n_colours
    if kind == "label":
        r0, r1, c0, c1 = box
        inside = (rows >= r0 + (r1 - r0) // 3) & (rows <= r1 - (r1 - r0) // 3)
        idx = (cols // period_px) % n_colours
        return np.where(inside, -1, idx)
    raise ValueError(kind)


def paint_print(rgb, pixels, palette, kind: str = "stripes", period_px: int = 6):
    """`rgb` (H×W×3 uint8) with the object at `pixels` ((row, col) pairs) repainted in `palette`
    (RGB 0..1 rows) by `kind`, keeping the render's shading: the depth is untouched, so the
    object is as continuous in geometry as before and printed in colour. Returns a new image."""
    import numpy as np

    out = rgb.copy()
    rows, cols = pixels[:, 0], pixels[:, 1]
    grey = rgb[rows, cols].astype(float).max(axis=1)
    shade = grey / max(float(grey.max()), 1.0)
    pal = np.vstack([np.asarray(palette, float), [[0.96, 0.96, 0.96]]])  # index -1: the label's white
    box = (rows.min(), rows.max(), cols.min(), cols.max())
    idx = _pattern(rows, cols, kind, len(palette), period_px, box)
    out[rows, cols] = np.clip(np.round(pal[idx] * shade[:, None] * 255), 0, 255).astype(np.uint8)
    return out


def print_image(palette, kind: str = "stripes", size=(120, 90), period_px: int = 12):
    """The "photo" of a print painted by `paint_print`: the same pattern, unshaded, as an RGB image."""
    import numpy as np

    h, w = size
    rows, cols = np.mgrid[0:h, 0:w]
    pal = np.vstack([np.asarray(palette, float), [[0.96, 0.96, 0.96]]])
    idx = _pattern(rows.ravel(), cols.ravel(), kind, len(palette), period_px, (0, h - 1, 0, w - 1))
    return np.round(pal[idx].reshape(h, w, 3) * 255).astype(np.uint8)


def random_palette(rng, n: int):
    """n saturated colours of random, well-spread hues (HSV with full value), RGB 0..1."""
    import colorsys

    h0 = rng.random()
    return [
        colorsys.hsv_to_rgb(
            (h0 + k / n + rng.uniform(-0.05, 0.05)) % 1.0, rng.uniform(0.6, 0.95), rng.uniform(0.7, 1.0)
        )
        for k in range(n)
    ]


def printed_shot(shot, prints: dict):
    """The frames of a `SceneShot` with each object `oid` in `prints` ({oid: (palette, kind)})
    repainted in every view; the depth as rendered."""
    import dataclasses

    import numpy as np

    frames = []
    for frame, seg in zip(shot.recording.frames, shot.segs):
        rgb = frame.rgb
        for oid, (palette, kind) in prints.items():
            pix = np.argwhere(seg == shot.bodies[oid])
            if len(pix):
                rgb = paint_print(rgb, pix, palette, kind)
        frames.append(dataclasses.replace(frame, rgb=rgb))
    return frames


# a perception benchmark's quality figures for one row of its summary, all perfect but the
# errors (hand-made result files for the tables' tests)
PERCEPTION_FIGURES = {
    "recall": 1.0,
    "precision": 1.0,
    "target_identified": 1.0,
    "center_median_mm": 0.6,
    "center_p95_mm": 7.0,
    "box_yaw_median_deg": 0.1,
    "size_median_mm": 0.7,
    "plan_valid": 1.0,
    "plan_valid_target_visible": 1.0,
    "same_k": 1.0,
}
