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

A look also keeps the colour image around the detection (a slice of the frame, and which of its
pixels are the detection's), so that naming the target by its photo can match local features
there (target_features.py) when colours leave it open.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from shelfpick.config import LookConfig


@dataclass(frozen=True)
class Look:
    """One view's sight of one detection: the frame it came from, how many pixels it covered,
    their colour histogram (sums to 1), and the frame's RGB around them (`crop`, a view into the
    frame reaching `crop_margin_px` beyond them) with `mask` saying which of its pixels are the
    detection's (None when the look was made without the image)."""

    view: int
    pixels: int
    histogram: np.ndarray
    crop: np.ndarray | None = field(default=None, compare=False, repr=False)
    mask: np.ndarray | None = field(default=None, compare=False, repr=False)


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
    vb = np.minimum(v[~chromatic] * ac.value_bins // 256, ac.value_bins - 1)
    grey = np.bincount(vb, minlength=ac.value_bins).astype(float)
    return _descriptor(hue_sat, grey, ac)


def _descriptor(hue_sat: np.ndarray, grey: np.ndarray, ac: LookConfig) -> np.ndarray:
    """Hue × saturation counts (blurred along hue) and brightness counts as one histogram summing to 1."""
    if ac.hue_blur > 0:  # circular: red wraps around
        hue_sat = (1 - 2 * ac.hue_blur) * hue_sat + ac.hue_blur * (
            np.roll(hue_sat, 1, axis=0) + np.roll(hue_sat, -1, axis=0)
        )
    out = np.concatenate([hue_sat.ravel(), grey])
    total = out.sum()
    return out / total if total > 0 else out


def similarity(a: np.ndarray, b: np.ndarray) -> float:
    """Bhattacharyya coefficient of two histograms: 1 the same, 0 disjoint."""
    return float(np.sqrt(np.clip(a, 0, None) * np.clip(b, 0, None)).sum())


def similarities(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """`similarity` of every row of `a` (K×D) with every row of `b` (M×D), K×M: the same
    figures as pair by pair (the same products summed in the same order), at one pass."""
    return np.sqrt(np.clip(a, 0, None)[:, None, :] * np.clip(b, 0, None)[None, :, :]).sum(axis=2)


def hue_similarity(a: np.ndarray, b: np.ndarray, ac: LookConfig, min_share: float) -> float:
    """Bhattacharyya coefficient of two histograms' hue × saturation parts alone, each scaled to
    sum 1; 0 when either has less than `min_share` of its pixels with a hue (nothing to compare).
    Why apart from the whole: the pixels without a hue are binned by brightness, which a face's
    light moves, and on a white-backed print they are most of the pixels, so two white objects
    tie on them while only one shows the print's hues."""
    n = ac.hue_bins * ac.saturation_bins
    sa, sb = float(a[:n].sum()), float(b[:n].sum())
    if sa < min_share or sb < min_share:
        return 0.0
    return similarity(a[:n] / sa, b[:n] / sb)


def look_of(hsv: np.ndarray, pixels: np.ndarray, view: int, ac: LookConfig, rgb: np.ndarray | None = None) -> Look:
    """A detection's look in the frame whose HSV image is `hsv` (and RGB image `rgb`, for the
    crop local features are found in), from its (row, col) pixels."""
    hist = histogram(hsv[pixels[:, 0], pixels[:, 1]], ac)
    if rgb is None or not len(pixels):
        return Look(view, len(pixels), hist)
    m = ac.crop_margin_px
    r0, c0 = np.maximum(pixels.min(axis=0) - m, 0)
    r1, c1 = np.minimum(pixels.max(axis=0) + m + 1, rgb.shape[:2])
    mask = np.zeros((r1 - r0, c1 - c0), bool)
    mask[pixels[:, 0] - r0, pixels[:, 1] - c0] = True
    return Look(view, len(pixels), hist, rgb[r0:r1, c0:c1], mask)


def best_look(looks: list[Look]) -> Look:
    """The view that saw most of the object: the one whose colours stand for it best (an
    occluded or oblique view shows a part of its print)."""
    return max(looks, key=lambda k: k.pixels)


def image_histograms(rgb: np.ndarray, ac: LookConfig, alpha: np.ndarray | None = None) -> list[np.ndarray]:
    """The photo's descriptor as a whole and over its vertical strips (`photo_strips`: the photo
    cut into k strips, each strip and each pair of neighbours), as many as are not empty, each
    as it would look lit at every brightness in `photo_shading`.

    Why strips: a camera sees one or two faces of a box, or the front of a can, so a detection
    shows part of its print; a photo of the whole pack mixes in colours of faces nobody sees.
    Vertical strips, because a carton's faces and a can's sides lie side by side.

    Why shading: a photo shows the print in full light, a camera on the shelf sees each face at
    some fraction of it (the ambient share and the face's angle to the light), and a white
    label seen at 70 % is a grey. Hue and saturation keep under white light; brightness is what
    moves a pixel to another bin, so the photo is compared at each brightness a face may have."""
    hsv = hsv_image(rgb)
    mask = alpha > 0 if alpha is not None else None
    codes = _codes(hsv, ac)
    width = hsv.shape[1]
    spans = [(0, width)]
    for k in ac.photo_strips:
        edges = np.linspace(0, width, k + 1).round().astype(int)
        for i in range(k):
            for j in (i + 1, i + 2):
                if j > k or (j == i + 2 and k < 3):
                    continue
                spans.append((int(edges[i]), int(edges[j])))
    size = (ac.hue_bins * ac.saturation_bins + 1) * 256
    out = []
    for a, b in spans:
        part = codes[:, a:b] if mask is None else codes[:, a:b][mask[:, a:b]]
        if not part.size:
            continue
        table = np.bincount(part.ravel(), minlength=size).reshape(-1, 256).astype(float)
        out += [_shaded(table, gain, ac) for gain in ac.photo_shading]
    return out


def _codes(hsv: np.ndarray, ac: LookConfig) -> np.ndarray:
    """Each pixel's hue × saturation bin (one more for too little saturation to have a hue) and
    its brightness as one index, bin · 256 + V: brightness is left unbinned so that it can be
    scaled afterwards."""
    h, s, v = (hsv[..., i].astype(np.int32) for i in range(3))
    hb = np.minimum(h * ac.hue_bins // 180, ac.hue_bins - 1)
    sb = np.minimum((s - ac.min_saturation) * ac.saturation_bins // (256 - ac.min_saturation), ac.saturation_bins - 1)
    hue_sat = np.where(s >= ac.min_saturation, hb * ac.saturation_bins + sb, ac.hue_bins * ac.saturation_bins)
    return hue_sat * 256 + v


def _shaded(table: np.ndarray, gain: float, ac: LookConfig) -> np.ndarray:
    """The descriptor of the pixels counted in `table` (hue × saturation bin, plus one for none,
    by brightness 0..255) had each been `gain` times as bright: `histogram` of the scaled
    pixels, without scaling each pixel."""
    hue_bins = ac.hue_bins * ac.saturation_bins
    v = np.minimum(np.round(np.arange(256) * gain), 255).astype(int)
    lit = v >= ac.min_value
    hue_sat = table[:hue_bins, lit].sum(axis=1).reshape(ac.hue_bins, ac.saturation_bins)
    unlit = table[:hue_bins].sum(axis=0) * ~lit + table[hue_bins]  # per brightness: no hue, or too dark for one
    vb = np.minimum(v * ac.value_bins // 256, ac.value_bins - 1)
    grey = np.bincount(vb, weights=unlit, minlength=ac.value_bins)
    return _descriptor(hue_sat, grey, ac)
