"""The graspability model, built once per scene (docs/model.md).

Everything a planner asks is precomputed here: for every object q and bin k, the set of
objects blocking that corridor as a bit mask. A state is the bit mask of objects still on
the shelf, so a histogram is a few popcounts and a graspability check is a handful of ANDs.
Every planner, the plan validator and the benchmarks use this one implementation.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterable, Iterator, Sequence
from itertools import accumulate
from operator import or_

import numpy as np

from shelfpick.config import Config
from shelfpick.geometry import footprint
from shelfpick.planning.blocking import blocking_matrix
from shelfpick.planning.directions import directions
from shelfpick.scene import Scene, natural_key
from shelfpick.walls import walls_of

INF = math.inf


def bits(mask: int) -> Iterator[int]:
    """Indices of the set bits of a mask, lowest first."""
    while mask:
        low = mask & -mask
        yield low.bit_length() - 1
        mask ^= low


_WORD = 62  # bits packed per int64 word, kept clear of the sign bit


def pack_rows(flags: np.ndarray) -> list[int]:
    """One Python int bit mask per row of a boolean (rows, n) array (bit i = flags[r, i])."""
    rows, n = flags.shape
    out = [0] * rows
    for start in range(0, n, _WORD):
        chunk = flags[:, start : start + _WORD].astype(np.int64)
        words = (chunk << np.arange(chunk.shape[1], dtype=np.int64)).sum(axis=1).tolist()
        out = words if start == 0 else [acc | (w << start) for acc, w in zip(out, words)]
    return out


def pack_bits(flags: np.ndarray) -> list[list[int]]:
    """Nested lists of bit masks for a boolean (q, k, n) array."""
    q, k, n = flags.shape
    flat = pack_rows(flags.reshape(q * k, n))
    return [flat[i * k : (i + 1) * k] for i in range(q)]


def _minimal(masks: set[int]) -> list[int]:
    """Drop every mask that contains another: clearing a subset already frees that bin."""
    ordered = sorted(masks, key=lambda m: (m.bit_count(), m))
    keep: list[int] = []
    for m in ordered:
        if not any(k & m == k for k in keep):
            keep.append(m)
    return keep


class GraspModel:
    """The planar model of one scene: bins, reachability, corridors and blocking sets."""

    def __init__(self, scene: Scene, config: Config, obstacles: Scene | None = None, also_reach: Sequence[Scene] = ()):
        """`obstacles`, when given, is the same scene with footprints grown (planning with a
        clearance margin): corridors are tested against its footprints, while grip widths and
        reachable directions still come from the objects' own sizes. `also_reach`: the same
        objects at other yaws (within their pose doubt); a direction reachable in any of them
        counts as reachable, so an object whose few graspable directions a yaw error turned
        away is not taken for one that can never be grasped."""
        if obstacles is not None and obstacles.ids != scene.ids:
            raise ValueError("obstacles must list the scene's objects in the same order")
        places = [o.position for o in scene.objects]
        if any(o.ids != scene.ids or [x.position for x in o.objects] != places for o in also_reach):
            raise ValueError("also_reach must list the scene's objects in the same order and places")
        self.scene = scene
        self.obstacles = obstacles or scene
        self.also_reach = tuple(also_reach)
        self.config = config
        model = config.model
        self.n = len(scene)
        self.ids = scene.ids
        self.target = scene.target_index
        self.all = (1 << self.n) - 1
        self.eps = model.geometry_eps

        self.pos = np.array([o.position for o in scene.objects], dtype=float)
        base = np.asarray(scene.robot_base, dtype=float)
        to_base = base - self.pos
        self.ref = np.arctan2(to_base[:, 1], to_base[:, 0])  # (n,)
        self.theta = np.asarray(model.bin_offsets_rad())  # (B,)
        self.n_bins = len(self.theta)
        self.walls = walls_of(scene.workspace, config)
        table = directions(
            list(scene.objects), scene.robot_base, scene.workspace, config, [list(o.objects) for o in also_reach]
        )
        self.phi = table.phi  # (n, B)
        self.reach = table.reach  # (n, B): the stroke allows the bin
        self.walled = table.walled  # (n, B): a wall stands in the bin's corridor
        self.half_width = table.half_width
        graspable = table.graspable
        self.graspable_table = graspable  # (n, B): reachable and clear of every wall
        self._prints = [footprint(o, model.footprint) for o in self.obstacles.objects]
        self.graspable_bins: list[list[int]] = [np.flatnonzero(graspable[q]).tolist() for q in range(self.n)]
        # Planners only ever look at graspable bins, so only their corridors are built here;
        # the full matrix (for pictures and the histogram of every bin) is built on demand.
        q_idx, k_idx = np.nonzero(graspable)
        hits = blocking_matrix(
            self.pos[q_idx],
            self.phi[q_idx, k_idx][:, None],
            self.half_width[q_idx, k_idx][:, None],
            self._prints,
            self.eps,
            owners=q_idx,
        )
        packed = pack_rows(hits[:, 0, :])
        ends = np.cumsum(graspable.sum(axis=1)).tolist()
        # grasp_masks[q][j]: objects blocking graspable bin graspable_bins[q][j]
        self.grasp_masks: list[list[int]] = [packed[a:b] for a, b in zip([0] + ends[:-1], ends)]
        self.min_masks: list[list[int]] = [_minimal(set(m)) for m in self.grasp_masks]
        self._block: np.ndarray | None = None
        self._masks: list[list[int]] | None = None

        diff = self.pos[:, None, :] - self.pos[None, :, :]
        self.dist = np.hypot(diff[..., 0], diff[..., 1])  # (n, n)
        # per query, objects by distance with cumulative masks, so a focus radius is a bisect
        self._near_d: list[list[float]] = []
        self._near_m: list[list[int]] = []
        orders = np.argsort(self.dist, axis=1, kind="stable")
        for q, order in enumerate(orders.tolist()):
            self._near_d.append(self.dist[q, order].tolist())
            self._near_m.append(list(accumulate((1 << i for i in order), or_)))
        self.rank = sorted(range(self.n), key=lambda i: natural_key(self.ids[i]))
        self.id_order = {i: r for r, i in enumerate(self.rank)}

    @property
    def block(self) -> np.ndarray:
        """B[q, k, i] over every bin: object i blocks bin k of q."""
        if self._block is None:
            self._block = blocking_matrix(self.pos, self.phi, self.half_width, self._prints, self.eps)
        return self._block

    @property
    def masks(self) -> list[list[int]]:
        """masks[q][k]: the objects blocking bin k of q (every bin), as bit masks."""
        if self._masks is None:
            self._masks = pack_bits(self.block)
        return self._masks

    # -- states -------------------------------------------------------------------------
    def mask_of(self, ids: Iterable[str]) -> int:
        return sum(1 << self.scene.index(i) for i in ids)

    def near(self, q: int, d_max: float | None) -> int:
        """Objects within d_max of q (all objects when d_max is None)."""
        if d_max is None or d_max == INF:
            return self.all
        k = bisect.bisect_right(self._near_d[q], d_max + self.eps)
        return self._near_m[q][k - 1] if k else 0

    def farthest(self, q: int) -> float:
        return self._near_d[q][-1]

    # -- histograms ---------------------------------------------------------------------
    def histogram(self, q: int, counted: int) -> list[int]:
        """H_q[k] over all bins, counting only objects in `counted` (q itself never counts)."""
        counted &= ~(1 << q)
        return [(m & counted).bit_count() for m in self.masks[q]]

    def h_g(self, q: int, counted: int) -> float:
        """H_G(q): fewest counted blockers over q's graspable bins; ∞ when q has none."""
        counted &= ~(1 << q)
        return min(((m & counted).bit_count() for m in self.grasp_masks[q]), default=INF)

    def _sector_masks(self, q: int, counted: int) -> list[tuple[int, int]]:
        counted &= ~(1 << q)
        hits = [(k, m & counted) for k, m in zip(self.graspable_bins[q], self.grasp_masks[q])]
        if not hits:
            return []
        low = min(m.bit_count() for _, m in hits)
        return [(k, m) for k, m in hits if m.bit_count() == low]

    def sector(self, q: int, counted: int) -> list[int]:
        """The graspable bins where H_q equals H_G(q)."""
        return [k for k, _ in self._sector_masks(q, counted)]

    def sector_blockers(self, q: int, counted: int) -> int:
        """Mask of the counted objects that block any bin of q's H_G sector."""
        out = 0
        for _, m in self._sector_masks(q, counted):
            out |= m
        return out

    def graspable(self, q: int, remaining: int) -> bool:
        """The full-model test: some graspable bin of q is free of every remaining object."""
        return any(m & remaining == 0 for m in self.min_masks[q])

    def lower_bound(self, remaining: int | None = None) -> float:
        """H_G(target): removals still needed, since one target bin must be emptied."""
        return self.h_g(self.target, self.all if remaining is None else remaining)

    def no_direction_reason(self, q: int) -> str:
        """Why q has no graspable bin (a predicate for its name): the stroke rules every bin
        out, or walls the rest."""
        if self.reach[q].any():
            return "has no graspable direction (every one the gripper could take meets a wall of the shelf)"
        return "has no graspable direction"

    # -- plans --------------------------------------------------------------------------
    def check_plan(self, sequence: list[int]) -> str | None:
        """None when the plan is valid under the full model, else the reason it is not."""
        if not sequence or sequence[-1] != self.target:
            return "the plan does not end with the target"
        if len(set(sequence)) != len(sequence):
            return "the plan removes an object twice"
        remaining = self.all
        for step, q in enumerate(sequence):
            if not self.graspable(q, remaining):
                blockers = min((m & remaining for m in self.min_masks[q]), key=int.bit_count, default=None)
                why = (
                    "it " + self.no_direction_reason(q)
                    if blockers is None
                    else "blocked by " + ", ".join(self.ids[i] for i in bits(blockers))
                )
                return f"step {step + 1}: {self.ids[q]!r} is not graspable ({why})"
            remaining &= ~(1 << q)
        return None


def free_bins(model: GraspModel, q: int, remaining: int) -> list[int]:
    """q's graspable bins that no remaining object blocks, most frontal first (the order the
    arm tries approach directions in)."""
    free = [k for k, m in zip(model.graspable_bins[q], model.grasp_masks[q]) if not m & remaining & ~(1 << q)]
    free.sort(key=lambda k: (abs(model.theta[k]), k))
    return free
