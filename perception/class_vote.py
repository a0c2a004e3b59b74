"""Which view's shape stands when two views' fits of one object disagree on its family: a box
against a round fit.

The fuller fit (`visible_fraction`) does not decide between families: a box's share is of its
perimeter and counts a depth it only guessed from the prior as if seen (two faces glimpsed, the
far ends unseen: 0.50), while a round wall seen from the front is about 0.37 of its circle. A
round fit that passed the arc rule determined its circle from what it saw; a box that guessed
an extent did not close its outline, so the round fit stands. A box that measured both extents
closed it, and the fuller fit stands as between any two fits. On 90 printed scenes (N = 5, 8,
10) the two views disagreed on 61 objects; where the box had guessed an extent and stood by its
visible fraction, it was a can 7 times of 7.
"""

from __future__ import annotations

from shelfpick.config import FuseConfig
from shelfpick.perception.perceive import Detection
from shelfpick.scene import SceneObject

__all__ = ["class_vote", "guessed_extent"]


def guessed_extent(obj: SceneObject, fc: FuseConfig) -> bool:
    """Whether some footprint extent of the fit was guessed (its σ at least `guessed_extent_sigma`,
    as the prior's): the fit completed a part it did not see. (fuse.guessed asks the same of
    every shape; this module is imported by fuse, so it cannot import it back.)"""
    s = obj.pose_sigma
    return s is not None and max(s.extent, default=0.0) >= fc.guessed_extent_sigma


def class_vote(a: tuple[Detection, SceneObject], b: tuple[Detection, SceneObject], fc: FuseConfig) -> bool | None:
    """True when `a`'s shape should stand over `b`'s, False when `b`'s should, None when the
    vote has no say (one family, or a box that measured both extents: the fuller fit decides)."""
    sa, sb = a[1].shape, b[1].shape
    if (sa == "box") == (sb == "box"):
        return None
    box = a if sa == "box" else b
    if not guessed_extent(box[1], fc):
        return None
    return box is b
