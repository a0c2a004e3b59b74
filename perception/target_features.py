"""Local image features that tell which detection wears the target's photo when its colours do
not: two prints of the same greys, or a partly seen one whose histogram ties with another's.

SIFT keypoints of the photo and of a detection's crop (its own pixels only) are matched with
Lowe's ratio test, and the matches are verified by one affine map fitted with RANSAC: the
number of matches that map agrees with is the score. An affine map because a face seen from a
tripod at shelf range is small enough for perspective to hardly matter, while a print is
stretched over a face by different amounts across and along it. A homography's two further
degrees of freedom let chance matches agree: on the benchmark's photographed scenes a
non-target reached 5 verified matches in 7 scenes of 88 with one, in 1 with the affine map.
A map that mirrors is no match, since a print is never seen mirrored. A can's wrap is flat
enough across the part facing a camera. ORB, matched the same way, let a non-target reach 8
verified matches in 6 scenes of 88, SIFT in none.

The photo is matched at a few sizes (`photo_sides`), level by level, not as one pool: the same
corner found at two sizes would be its own second-nearest neighbour and fail the ratio test.
Its keypoints are found once per photo (`TargetImage.keypoints`), a crop's only when colours
have left the target open.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from shelfpick.config import TargetFeatures


@dataclass(frozen=True)
class Keypoints:
    """Keypoint positions (N×2, x and y in the image's pixels) and their SIFT descriptors (N×128),
    or none found."""

    points: np.ndarray
    descriptors: np.ndarray | None

    def __len__(self) -> int:
        return 0 if self.descriptors is None else len(self.descriptors)


def _sift(fc: TargetFeatures) -> cv2.SIFT:
    return cv2.SIFT.create(contrastThreshold=fc.contrast_threshold)


def _keypoints(grey: np.ndarray, mask: np.ndarray | None, fc: TargetFeatures) -> Keypoints:
    found, desc = _sift(fc).detectAndCompute(grey, mask)
    if desc is None or not len(found):
        return Keypoints(np.zeros((0, 2), np.float32), None)
    return Keypoints(np.array([k.pt for k in found], np.float32), desc)


def photo_keypoints(rgb: np.ndarray, alpha: np.ndarray | None, fc: TargetFeatures) -> list[Keypoints]:
    """The photo's keypoints at each size in `photo_sides` (its longer side in pixels; a photo
    smaller than that is used as it is), where it shows the object (alpha > 0)."""
    grey = cv2.cvtColor(np.ascontiguousarray(rgb, dtype=np.uint8), cv2.COLOR_RGB2GRAY)
    shown = None if alpha is None else (alpha > 0).astype(np.uint8) * 255
    levels = []
    for side in fc.photo_sides:
        scale = min(1.0, side / max(grey.shape))
        size = (max(1, round(grey.shape[1] * scale)), max(1, round(grey.shape[0] * scale)))
        g = grey if scale == 1.0 else cv2.resize(grey, size, interpolation=cv2.INTER_AREA)
        m = None if shown is None else cv2.resize(shown, (g.shape[1], g.shape[0]), interpolation=cv2.INTER_NEAREST)
        levels.append(_keypoints(g, m, fc))
    return levels


def region_keypoints(crop: np.ndarray, mask: np.ndarray, fc: TargetFeatures) -> Keypoints:
    """The keypoints on a detection's own pixels (`mask`) of its crop of the frame."""
    grey = cv2.cvtColor(np.ascontiguousarray(crop, dtype=np.uint8), cv2.COLOR_RGB2GRAY)
    return _keypoints(grey, mask.astype(np.uint8) * 255, fc)


def verified_matches(photo: list[Keypoints], region: Keypoints, fc: TargetFeatures) -> int:
    """How many of the region's keypoints match the photo's and agree with one affine map from
    the photo to the region (within `ransac_px` camera pixels), at the photo's best level."""
    return max((_verified(level, region, fc) for level in photo), default=0)


def _verified(photo: Keypoints, region: Keypoints, fc: TargetFeatures) -> int:
    if photo.descriptors is None or region.descriptors is None or len(photo) < 2 or len(region) < 3:
        return 0
    pairs = cv2.BFMatcher(cv2.NORM_L2).knnMatch(region.descriptors, photo.descriptors, k=2)
    good = [p[0] for p in pairs if len(p) == 2 and p[0].distance < fc.ratio * p[1].distance]
    if len(good) < 3:
        return 0
    src = photo.points[[m.trainIdx for m in good]]
    dst = region.points[[m.queryIdx for m in good]]
    # deterministic without a seed: OpenCV's RANSAC draws from a generator of its own, seeded the
    # same at every call (not cv2.setRNGSeed's, which changes nothing here: checked)
    affine, inliers = cv2.estimateAffine2D(
        src, dst, method=cv2.RANSAC, ransacReprojThreshold=fc.ransac_px, maxIters=fc.ransac_iterations
    )
    if affine is None or inliers is None or not np.isfinite(affine).all() or np.linalg.det(affine[:, :2]) <= 0:
        return 0
    return int(inliers.sum())
