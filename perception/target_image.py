"""The target named by a photo of it: rule `image`.

Every detection is scored by how alike its look and the photo's colours are (appearance.py),
in the view that saw most of it. Colour histograms alone, no local features: at the tripods'
range a box face is 40-80 pixels wide, about two of ORB's 31-pixel patches, while a histogram
is the same at any scale and on any visible part of a print (local features were not tried).
The best detection must reach `min_image_score` (else the photo shows nothing on the shelf)
and beat the second by `image_margin` (else two objects wear the same print and the photo
cannot say which): both are errors that say so, as a robot should rather stop than fetch the
wrong box.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from shelfpick.config import LookConfig, TargetRule
from shelfpick.errors import InputError, PerceptionError
from shelfpick.perception.appearance import Look, best_look, image_histograms, similarity
from shelfpick.scene import SceneObject


@dataclass(frozen=True)
class TargetImage:
    """A photo of the target: RGB (H×W×3 uint8), the pixels it shows the object in (alpha > 0,
    or all), and the name errors call it by."""

    rgb: np.ndarray
    alpha: np.ndarray | None
    name: str

    @staticmethod
    def of_array(image: np.ndarray, name: str = "given in memory") -> TargetImage:
        """An image held in memory (the simulator's target texture): RGB or RGBA, uint8 or 0..1 floats."""
        a = np.asarray(image)
        if a.ndim != 3 or a.shape[2] not in (3, 4) or a.shape[0] < 1 or a.shape[1] < 1:
            raise ValueError(f"a target image is H×W×3 or H×W×4, not {a.shape}")
        if a.dtype != np.uint8:
            a = np.clip(np.round(a.astype(float) * 255.0), 0, 255).astype(np.uint8)
        return TargetImage(a[..., :3].copy(), a[..., 3].copy() if a.shape[2] == 4 else None, name)


def read_target_image(path: str | Path) -> TargetImage:
    """The photo at `path`, or InputError naming it (missing, not a file, not an image)."""
    p = Path(path)
    if not p.exists():
        raise InputError("no such target image", str(path))
    if not p.is_file():
        raise InputError("the target image is not a file", str(path))
    try:
        data = np.frombuffer(p.read_bytes(), np.uint8)
    except OSError as exc:
        raise InputError(f"cannot read the target image ({exc.strerror})", str(path)) from None
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if len(data) else None
    if img is None or img.ndim not in (2, 3) or min(img.shape[:2]) < 1:
        raise InputError("not an image OpenCV can read (PNG, JPEG, ...)", str(path))
    if img.dtype != np.uint8:  # 16-bit PNGs
        img = (img / 257).astype(np.uint8)
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    if img.shape[2] == 4:
        rgba = cv2.cvtColor(img, cv2.COLOR_BGRA2RGBA)
        return TargetImage(rgba[..., :3].copy(), rgba[..., 3].copy(), str(path))
    return TargetImage(cv2.cvtColor(img[..., :3], cv2.COLOR_BGR2RGB), None, str(path))


def image_scores(looks: list[list[Look]], image: TargetImage, ac: LookConfig) -> list[float]:
    """Each detection's similarity to the photo (to the part of it it matches best: the whole,
    or a strip), in the view that saw most of it."""
    wants = image_histograms(image.rgb, ac, image.alpha)
    return [max(similarity(best_look(k).histogram, w) for w in wants) if k else 0.0 for k in looks]


def choose_by_image(
    objects: list[SceneObject], looks: list[list[Look]], image: TargetImage, tc: TargetRule, ac: LookConfig
) -> int:
    """Index of the detection whose look matches the photo; PerceptionError when none does well
    enough or two do equally well."""
    if not objects:
        raise PerceptionError("no objects were detected in the shelf")
    scores = image_scores(looks, image, ac)
    order = np.argsort(scores)[::-1]
    best = int(order[0])
    if scores[best] < tc.min_image_score:
        raise PerceptionError(
            f"no detected object matches the target image {image.name} "
            f"(best score {scores[best]:.2f}, needs {tc.min_image_score:g})"
        )
    if len(order) > 1 and scores[best] - scores[int(order[1])] < tc.image_margin:
        second = int(order[1])
        a, b = objects[best], objects[second]
        raise PerceptionError(
            f"two detected objects match the target image {image.name} equally well: at "
            f"({a.x:.3f}, {a.y:.3f}) m (score {scores[best]:.2f}) and at ({b.x:.3f}, {b.y:.3f}) m "
            f"(score {scores[second]:.2f}); the best must lead by {tc.image_margin:g}"
        )
    return best
