"""A bag's TF tree, as tf2 would hold it: static transforms (/tf_static) hold for all time,
dynamic ones (/tf) are sampled and interpolated at the time asked for, and a pose is the
composition of every link between two frames.

The graph and the composition are pytransform3d's (TemporalTransformManager): what this module
adds is what tf2 adds on top, and what a user needs when a look-up fails: the name of the
missing link (which frame's tree ends where), and how far a stamp lies outside a moving link's
samples. Each frame has one parent, as in tf2; a frame given two is refused, since tf2 would
silently keep the latest and a camera's pose would depend on message order.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import numpy as np
from pytransform3d.transform_manager import (
    NumpyTimeseriesTransform,
    StaticTransform,
    TemporalTransformManager,
    TimeVaryingTransform,
)
from pytransform3d.transformations import pq_from_transform, transform_from_pq

from shelfpick.datasets.bag_common import NS_PER_S, BagError

__all__ = ["TfLookupError", "TfTree"]

# A moving link's pose that equals one of its static poses to this much (m, and rotation-matrix
# entries) counts as static: bags from before the TF tree carried a tripod's pose on both topics.
SAME_POSE = 1e-9
SHOWN_LINKS = 12  # links listed in a message about a frame no transform names


class TfLookupError(BagError):
    """No transform between two frames at a stamp; the message names the missing link."""


class _Samples(TimeVaryingTransform):
    """A /tf link's samples: interpolated between them (pytransform3d's screw interpolation),
    held for `tolerance_ns` past either end, and an error naming the link beyond that."""

    def __init__(self, link: str, stamps: np.ndarray, pqs: np.ndarray, tolerance_ns: int):
        self.link, self.first, self.last, self.tolerance = link, int(stamps[0]), int(stamps[-1]), tolerance_ns
        self.single = pqs[0] if len(stamps) == 1 else None
        self.series = None if len(stamps) == 1 else NumpyTimeseriesTransform(stamps, pqs)

    def _clipped(self, stamp: int) -> int:
        if not self.first - self.tolerance <= stamp <= self.last + self.tolerance:
            span = f"{self.first / NS_PER_S:.6f} s" + (
                "" if self.first == self.last else f" .. {self.last / NS_PER_S:.6f} s"
            )
            raise TfLookupError(f"{self.link} on /tf has no sample near {stamp / NS_PER_S:.6f} s (it covers {span})")
        return min(max(stamp, self.first), self.last)

    def as_matrix(self, query_time):
        stamp = self._clipped(int(np.asarray(query_time)))
        if self.series is None:
            return StaticTransform(transform_from_pq(self.single)).as_matrix(stamp)
        return self.series.as_matrix(np.int64(stamp))

    def check_transforms(self):
        return self


def _links_below(path: list[str], top: str) -> list[tuple[str, str]]:
    """(parent, child) of each step of a path up the tree, until `top`."""
    return [(path[i + 1], path[i]) for i in range(path.index(top))]


@dataclass(frozen=True)
class Pose:
    """A looked-up transform, and whether it holds for all time (every link on the way static)."""

    matrix: np.ndarray
    static: bool


class TfTree:
    """Transforms added one by one (parent, child, stamp, parent_from_child, static), then
    looked up with `pose(target, source, stamp)`: source's pose in target at that stamp."""

    def __init__(self, tolerance_ns: int):
        self.tolerance_ns = tolerance_ns
        self.static: dict[tuple[str, str], list[np.ndarray]] = defaultdict(list)
        self.dynamic: dict[tuple[str, str], dict[int, np.ndarray]] = defaultdict(dict)
        self.parent: dict[str, str] = {}
        self._manager: TemporalTransformManager | None = None

    # -- building

    def add(self, parent: str, child: str, stamp: int, parent_from_child: np.ndarray, static: bool) -> None:
        if parent == child:
            raise BagError(f"transform {parent} -> {child} links a frame to itself")
        if self.parent.setdefault(child, parent) != parent:
            raise BagError(
                f"frame {child} has two parents, {self.parent[child]} and {parent}: a TF tree gives each frame one"
            )
        if static:
            self.static[(parent, child)].append(parent_from_child)
        else:
            self.dynamic[(parent, child)][int(stamp)] = parent_from_child
        self._manager = None

    def replace_static(self, parent: str, child: str, parent_from_child: np.ndarray) -> None:
        """A calibration given outside the bag: it replaces what the bag says of that link."""
        known = self.parent.get(child)
        if known is not None and known != parent:
            raise BagError(
                f"the bag already gives {child} the parent {known}; a calibration {parent} -> {child} "
                f"would give it a second one"
            )
        self.dynamic.pop((parent, child), None)
        self.static[(parent, child)] = []
        self.add(parent, child, 0, parent_from_child, static=True)

    def has(self, frame: str) -> bool:
        return frame in self.parent or frame in self.parent.values()

    def _build(self) -> TemporalTransformManager:
        if self._manager is None:
            manager = TemporalTransformManager(strict_check=False)
            for (parent, child), matrices in self.static.items():
                if (parent, child) not in self.dynamic:  # tf2 answers from the moving samples when both exist
                    manager.add_transform(child, parent, StaticTransform(matrices[-1]))
            for (parent, child), samples in self.dynamic.items():
                stamps = np.array(sorted(samples), dtype=np.int64)
                pqs = np.array([pq_from_transform(samples[s], strict_check=False) for s in stamps])
                manager.add_transform(child, parent, _Samples(f"{parent} -> {child}", stamps, pqs, self.tolerance_ns))
            self._manager = manager
        return self._manager

    # -- looking up

    def _root_path(self, frame: str) -> list[str]:
        path = [frame]
        while path[-1] in self.parent and len(path) <= len(self.parent):
            path.append(self.parent[path[-1]])
        return path

    def links(self, target: str, source: str) -> list[tuple[str, str]]:
        """The (parent, child) links between the two frames, or a TfLookupError naming where the
        source's tree and the target's part."""
        if not self.has(source):
            seen = ", ".join(self.edges()[:SHOWN_LINKS]) or "none"
            raise TfLookupError(f"no transform {target} -> {source}: no transform names {source} (links: {seen})")
        up_source = self._root_path(source)
        up_target = self._root_path(target) if self.has(target) else [target]
        common = next((f for f in up_source if f in up_target), None)
        if common is None:
            where = f"{target}'s at {up_target[-1]}" if self.has(target) else f"no transform names {target}"
            raise TfLookupError(
                f"no transform {target} -> {source}: {source}'s tree ends at {up_source[-1]} and {where}; "
                f"the link {target} -> {up_source[-1]} (or one above it) is missing"
            )
        return _links_below(up_source, common) + _links_below(up_target, common)

    def _is_static(self, link: tuple[str, str], stamp: int, manager: TemporalTransformManager) -> bool:
        if link not in self.dynamic:
            return True
        moving = manager.get_transform_at_time(link[1], link[0], stamp)
        return any(np.allclose(moving, m, rtol=0, atol=SAME_POSE) for m in self.static.get(link, ()))

    def pose(self, target: str, source: str, stamp: int) -> Pose:
        """target_from_source at `stamp`; static when no moving link lies between them."""
        links = self.links(target, source)
        manager = self._build()
        if not links:
            return Pose(np.eye(4), True)
        matrix = manager.get_transform_at_time(source, target, stamp)
        static = all(self._is_static(link, stamp, manager) for link in links)
        return Pose(np.asarray(matrix, dtype=float), static)

    def edges(self) -> list[str]:
        """Every link, as "parent -> child", for messages."""
        return sorted({f"{p} -> {c}" for p, c in (*self.static, *self.dynamic)})
