"""The target named by a photo of it: rule `image`.

Colour first: every detection is scored by how alike its colours and the photo's are
(appearance.py: the whole photo and its strips, at the brightnesses a shelf's light gives a
face), in whichever of its views matches best among those that saw at least `view_share` of
what its fullest view saw. Each tripod sees other faces of a pack, and the fuller view is not
always the telling one: a box seen broadside by one tripod may show a white side any white
print has, while the other sees the face that only its photo shows (photographed benchmark
scenes, 88 targets seen: the fullest view alone named 81, every view 85). A view much smaller
than the fullest is left out, as a sliver past an occluder shows so little of a print that it
matches a part of almost any photo. A histogram is the same at any scale and on any visible
part of a print, and costs nothing more once a detection's look is taken. When the best
reaches `min_image_score` and leads the second by `image_margin`, it is the target.

Colour leaves it open when the best falls short (a grey print under a dim light) or another is
as alike (two grey prints; a textured photo whose colours are everybody's). Then local features
decide (target_features.py): a detection whose crop shares at least `min_inliers` verified
matches with the photo is the target, one of several colour-tied detections with `tie_inliers`
more than each other is too. Colour first rather than features first: on the benchmark both
named the same targets, and features cost a SIFT pass over every detection's crop.

When neither colour nor features tell colour-tied detections apart, their hues may: the
histograms compared over their pixels with a hue alone (appearance.hue_similarity). A photo on a
white ground ties a white object with the one wearing it, as the whites are most of the pixels
and each face is lit differently, while only the one wearing it shows the print's hues (the
88 targets: 85 named by every view, 87 with hues too, 83 by hues and the fullest view). Last,
not first, as hues leave out the whites and greys that tell many prints apart.

No match, or two equally good, is an error that says so, as a robot should rather stop than
fetch the wrong box: no detection alike enough in colour nor in features, two colour-tied
detections that neither features nor hues tell apart, or two that both share `min_inliers`
matches with the photo and neither `inlier_lead` times the other's.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from shelfpick.config import LookConfig, TargetFeatures, TargetRule
from shelfpick.errors import InputError, PerceptionError
from shelfpick.perception.appearance import Look, best_look, hue_similarity, image_histograms, similarities
from shelfpick.perception.target_features import Keypoints, photo_keypoints, region_keypoints, verified_matches
from shelfpick.scene import SceneObject


@dataclass(frozen=True)
class TargetImage:
    """A photo of the target: RGB (H×W×3 uint8), the pixels it shows the object in (alpha > 0,
    or all), and the name errors call it by."""

    rgb: np.ndarray
    alpha: np.ndarray | None
    name: str
    _memo: dict[tuple[str, str], Any] = field(default_factory=dict, compare=False, repr=False)

    def histograms(self, ac: LookConfig) -> list[np.ndarray]:
        """The photo's colour descriptors (appearance.image_histograms), worked out once per photo."""
        key = ("histograms", ac.model_dump_json())
        if key not in self._memo:
            self._memo[key] = image_histograms(self.rgb, ac, self.alpha)
        return self._memo[key]

    def keypoints(self, fc: TargetFeatures) -> list[Keypoints]:
        """The photo's local features at each level (target_features.photo_keypoints), found once
        per photo: a run that perceives many frames with one photo pays for them once."""
        key = ("keypoints", fc.model_dump_json())
        if key not in self._memo:
            self._memo[key] = photo_keypoints(self.rgb, self.alpha, fc)
        return self._memo[key]

    def digest(self) -> str:
        """A hash of the pixels (and alpha): two photos with the same digest have the same
        descriptors, whatever they are called or wherever they were read from."""
        key = ("digest", "")
        if key not in self._memo:
            h = hashlib.blake2b(digest_size=16)
            for a in (self.rgb, self.alpha):
                if a is not None:
                    h.update(repr((a.shape, a.dtype.str)).encode())
                    h.update(np.ascontiguousarray(a).tobytes())
            self._memo[key] = h.hexdigest()
        return self._memo[key]

    def remembered(self, keep: int) -> TargetImage:
        """This photo sharing the descriptors already worked out for the same pixels by any of the
        last `keep` photos named in this process (0: none kept).

        Why: the closed loop and the benchmark build a new TargetImage from the same image for
        every perception; the photo's histograms and keypoints cost as much as naming the target
        among ten detections, and on a 2048-pixel photo far more."""
        if keep <= 0:
            return self
        d = self.digest()
        memo = _PHOTO_MEMOS.pop(d, self._memo)
        _PHOTO_MEMOS[d] = memo
        while len(_PHOTO_MEMOS) > keep:
            _PHOTO_MEMOS.popitem(last=False)
        return self if memo is self._memo else replace(self, _memo=memo)

    @staticmethod
    def of_array(image: np.ndarray, name: str = "given in memory") -> TargetImage:
        """An image held in memory (the simulator's target texture): RGB or RGBA, uint8 or 0..1 floats."""
        a = np.asarray(image)
        if a.ndim != 3 or a.shape[2] not in (3, 4) or a.shape[0] < 1 or a.shape[1] < 1:
            raise ValueError(f"a target image is H×W×3 or H×W×4, not {a.shape}")
        if a.dtype != np.uint8:
            a = np.clip(np.round(a.astype(float) * 255.0), 0, 255).astype(np.uint8)
        return TargetImage(a[..., :3].copy(), a[..., 3].copy() if a.shape[2] == 4 else None, name)


# photo digest -> the descriptors worked out for it (TargetImage._memo), least recently named first
_PHOTO_MEMOS: OrderedDict[str, dict[tuple[str, str], Any]] = OrderedDict()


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


def telling_views(looks: list[Look], view_share: float) -> list[Look]:
    """The views of one detection the photo is compared with: those that saw at least
    `view_share` of the pixels its fullest view saw (the fullest always)."""
    if not looks:
        return []
    fullest = best_look(looks).pixels
    return [k for k in looks if k.pixels >= view_share * fullest]


def image_scores(looks: list[list[Look]], image: TargetImage, ac: LookConfig, view_share: float) -> list[float]:
    """Each detection's similarity to the photo (to the part of it it matches best: the whole,
    or a strip, at some brightness), in the telling view that matches best (0 for none)."""
    wants = np.asarray(image.histograms(ac))
    scores = []
    for k in looks:
        views = telling_views(k, view_share)
        if not views or not len(wants):
            scores.append(0.0)
            continue
        scores.append(float(similarities(np.asarray([v.histogram for v in views]), wants).max()))
    return scores


def hue_scores(looks: list[list[Look]], image: TargetImage, ac: LookConfig, tc: TargetRule) -> list[float]:
    """Each detection's likeness to the photo in hue alone (appearance.hue_similarity), in the
    telling view and part of the photo that match best."""
    wants = image.histograms(ac)
    return [
        max(
            (
                hue_similarity(v.histogram, w, ac, tc.min_hue_share)
                for v in telling_views(k, tc.view_share)
                for w in wants
            ),
            default=0.0,
        )
        for k in looks
    ]


def feature_matches(looks: list[list[Look]], image: TargetImage, fc: TargetFeatures, view_share: float) -> list[int]:
    """Each detection's verified feature matches with the photo, in the telling view with the
    most (0 for none, or looks without their crops)."""
    photo = image.keypoints(fc)
    return [
        max(
            (
                verified_matches(photo, region_keypoints(v.crop, v.mask, fc), fc)
                for v in telling_views(k, view_share)
                if v.crop is not None and v.mask is not None
            ),
            default=0,
        )
        for k in looks
    ]


def _at(obj: SceneObject) -> str:
    return f"({obj.x:.3f}, {obj.y:.3f}) m"


def _features(n: int) -> str:
    return f"{n} matched feature{'' if n == 1 else 's'}"


def choose_by_image(
    objects: list[SceneObject], looks: list[list[Look]], image: TargetImage, tc: TargetRule, ac: LookConfig
) -> int:
    """Index of the detection whose look matches the photo; PerceptionError when none does well
    enough or two do equally well."""
    if not objects:
        raise PerceptionError("no objects were detected in the shelf")
    image = image.remembered(tc.photo_memo)
    scores = image_scores(looks, image, ac, tc.view_share)
    order = [int(i) for i in np.argsort(-np.asarray(scores), kind="stable")]
    best = order[0]
    tied = [i for i in order if scores[best] - scores[i] < tc.image_margin]
    if scores[best] >= tc.min_image_score and len(tied) == 1:
        return best
    fc = tc.features
    matches = feature_matches(looks, image, fc, tc.view_share)
    sure = sorted((i for i in order if matches[i] >= fc.min_inliers), key=lambda i: -matches[i])
    if sure:
        rivals = [i for i in sure[1:] if matches[i] * fc.inlier_lead > matches[sure[0]]]
        if rivals:
            a, b = objects[sure[0]], objects[rivals[0]]
            raise PerceptionError(
                f"two detected objects match the target image {image.name} equally well: at {_at(a)} "
                f"({_features(matches[sure[0]])}) and at {_at(b)} ({_features(matches[rivals[0]])}); "
                f"the best must have {fc.inlier_lead:g} times as many"
            )
        return sure[0]
    if scores[best] < tc.min_image_score:
        raise PerceptionError(
            f"no detected object matches the target image {image.name} "
            f"(best score {scores[best]:.2f}, needs {tc.min_image_score:g}; "
            f"at most {_features(max(matches))}, {fc.min_inliers} would name it)"
        )
    lead = max(tied, key=lambda i: matches[i])  # the first in colour order among equals
    if all(matches[lead] - matches[i] >= fc.tie_inliers for i in tied if i != lead):
        return lead
    hues = dict(zip(tied, hue_scores([looks[i] for i in tied], image, ac, tc)))
    lead = max(tied, key=lambda i: hues[i])
    if hues[lead] >= tc.min_image_score and all(hues[lead] - hues[i] >= tc.hue_margin for i in tied if i != lead):
        return lead
    second = next(i for i in tied if i != best)
    a, b = objects[best], objects[second]
    raise PerceptionError(
        f"two detected objects match the target image {image.name} equally well: at {_at(a)} "
        f"(score {scores[best]:.2f}, {_features(matches[best])}, hue {hues[best]:.2f}) and at {_at(b)} "
        f"(score {scores[second]:.2f}, {_features(matches[second])}, hue {hues[second]:.2f}); the best must "
        f"lead by {tc.image_margin:g} in colour, by {fc.tie_inliers} matched features or by {tc.hue_margin:g} in hue"
    )
