"""What an object's visible surface looks like, as a descriptor that can be compared with a photo
of it and with the same object seen from another view.

A colour histogram over the object's own pixels, not its mean colour: a printed box's mean is a
blend that no single view reproduces (the left tripod sees a different side face from the
right, an occluder hides a stripe), while the colours it shows keep their hues. Hue and
saturation are binned for the pixels that have a hue; the rest (white labels, black print,
grey) are binned by brightness, coarsely, because shading moves brightness and little else. A
histogram does not depend on the object's size in the image, so a 40-pixel-wide box at the
back of the shelf compares with a full-frame product photo; hues are blurred into their
neighbouring bins so that a slight change of light does not move a colour into another bin.
Two histograms are compared by their Bhattacharyya coefficient: 1 for the same distribution,
0 for colours that never meet.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from shelfpick.config import LookConfig


@dataclass(frozen=True)
class Look:
    """One view's sight of one detection: the frame it came from, how many pixels it covered,
    and their colour histogram (sums to 1)."""

    view: int
    pixels: int
    histogram: np.ndarray


def hsv_image(rgb: np.ndarray) -> np.ndarray:
    """RGB (uint8) to OpenCV's HSV (H in 0..179, S and V in 0..255), once per frame."""
    return cv2.cvtColor(np.ascontiguousarray(rgb, dtype=np.uint8), cv2.COLOR_RGB2HSV)


def histogram(hsv: np.ndarray, ac: LookConfig) -> np.ndarray:
    """The descriptor of a set of HSV pixels (N×3): hue × saturation bins for chromatic pixels,
    then brightness bins for the achromatic ones; normalised to sum 1 (all zeros for none)."""
    hsv = np.asarray(hsv).reshape(-1, 3).astype(np.int32)
    h, s, v = hsv[:, 0], hsv[:, 1], hsv[:, 2]
    chromatic = (s >= ac.min_saturation) & (v >= ac.min_value)
    hb = np.minimum(h[chromatic] * ac.hue_bins // 180, ac.hue_bins - 1)
    span = 256 - ac.min_saturation
    sb = np.minimum((s[chromatic] - ac.min_saturation) * ac.saturation_bins // span, ac.saturation_bins - 1)
    hue_sat = np.bincount(hb * ac.saturation_bins + sb, minlength=ac.hue_bins * ac.saturation_bins).astype(float)
    hue_sat = hue_sat.reshape(ac.hue_bins, ac.saturation_bins)
    if ac.hue_blur > 0:  # circular: red wraps around
        hue_sat = (1 - 2 * ac.hue_blur) * hue_sat + ac.hue_blur * (
            np.roll(hue_sat, 1, axis=0) + np.roll(hue_sat, -1, axis=0)
        )
    vb = np.minimum(v[~chromatic] * ac.value_bins // 256, ac.value_bins - 1)
    grey = np.bincount(vb, minlength=ac.value_bins).astype(float)
    out = np.concatenate([hue_sat.ravel(), grey])
    total = out.sum()
    return out / total if total > 0 else out


def similarity(a: np.ndarray, b: np.ndarray) -> float:
    """Bhattacharyya coefficient of two histograms: 1 the same, 0 disjoint."""
    return float(np.sqrt(np.clip(a, 0, None) * np.clip(b, 0, None)).sum())


def look_of(hsv: np.ndarray, pixels: np.ndarray, view: int, ac: LookConfig) -> Look:
    """A detection's look in the frame whose HSV image is `hsv`, from its (row, col) pixels."""
    return Look(view, len(pixels), histogram(hsv[pixels[:, 0], pixels[:, 1]], ac))


def best_look(looks: list[Look]) -> Look:
    """The view that saw most of the object: the one whose colours stand for it best (an
    occluded or oblique view shows a part of its print)."""
    return max(looks, key=lambda k: k.pixels)


def image_histograms(rgb: np.ndarray, ac: LookConfig, alpha: np.ndarray | None = None) -> list[np.ndarray]:
    """The photo's descriptor as a whole and over its vertical strips (`photo_strips`: the photo
    cut into k strips, each strip and each pair of neighbours), as many as are not empty.

    Why strips: a camera sees one or two faces of a box, or the front of a can, so a detection
    shows part of its print; a photo of the whole pack mixes in colours of faces nobody sees.
    Vertical strips, because a carton's faces and a can's sides lie side by side."""
    hsv = hsv_image(rgb)
    mask = alpha > 0 if alpha is not None else np.ones(hsv.shape[:2], bool)
    width = hsv.shape[1]
    out = [histogram(hsv[mask], ac)]
    for k in ac.photo_strips:
        edges = np.linspace(0, width, k + 1).round().astype(int)
        for i in range(k):
            for j in (i + 1, i + 2):
                if j > k or (j == i + 2 and k < 3):
                    continue
                a, b = edges[i], edges[j]
                part = hsv[:, a:b][mask[:, a:b]]
                if len(part):
                    out.append(histogram(part, ac))
    return out
