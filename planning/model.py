"""The graspability model, built once per scene (shared/spec/graspability.md).

Everything a planner asks is precomputed here: for every object q and bin k, the set of
objects blocking that corridor as a bit mask. A state is the bit mask of objects still on
the shelf, so a histogram is a few popcounts and a graspability check is a handful of ANDs.
Every planner, the plan validator and the benchmarks use this one implementation.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from shelfpick.config import Config
from shelfpick.geometry import footprint
from shelfpick.planning.blocking import blocking_matrix
from shelfpick.planning.reachability import corridor_width, reachable
from shelfpick.scene import Scene, natural_key

INF = math.inf


def bits(mask: int):
    """Indices of the set bits of a mask, lowest first."""
    while mask:
        low = mask & -mask
        yield low.bit_length() - 1
        mask ^= low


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

    def __init__(self, scene: Scene, config: Config):
        self.scene = scene
        self.config = config
        gripper, model = config.gripper, config.model
        self.n = len(scene)
        self.ids = scene.ids
        self.target = scene.target_index
        self.all = (1 << self.n) - 1
        self.eps = model.geometry_eps

        self.pos = np.array([o.position for o in scene.objects], dtype=float)
        base = np.asarray(scene.robot_base, dtype=float)
        to_base = base - self.pos
        self.ref = np.arctan2(to_base[:, 1], to_base[:, 0])               # (n,)
        self.theta = np.asarray(model.bin_offsets_rad())                  # (B,)
        self.phi = self.ref[:, None] + self.theta[None, :]                 # (n, B)
        self.n_bins = len(self.theta)

        self.reach = np.stack([reachable(o, self.phi[i], gripper, model)
                               for i, o in enumerate(scene.objects)])      # (n, B)
        width = np.stack([corridor_width(o, self.phi[i], model) for i, o in enumerate(scene.objects)])
        self.half_width = width / 2 + gripper.finger + gripper.safety
        prints = [footprint(o, model.footprint) for o in scene.objects]
        self.block = blocking_matrix(self.pos, self.phi, self.half_width, prints, self.eps)  # (n, B, n)

        weights = [1 << i for i in range(self.n)]
        # masks[q][k]: objects blocking bin k of q, as a bit mask
        self.masks: list[list[int]] = [
            [sum(w for w, b in zip(weights, row) if b) for row in self.block[q]] for q in range(self.n)]
        self.graspable_bins: list[list[int]] = [list(np.flatnonzero(self.reach[q])) for q in range(self.n)]
        self.min_masks: list[list[int]] = [
            _minimal({self.masks[q][k] for k in self.graspable_bins[q]}) for q in range(self.n)]

        diff = self.pos[:, None, :] - self.pos[None, :, :]
        self.dist = np.hypot(diff[..., 0], diff[..., 1])                   # (n, n)
        # per query, objects by distance with cumulative masks, so a focus radius is a bisect
        self._near_d: list[list[float]] = []
        self._near_m: list[list[int]] = []
        for q in range(self.n):
            order = np.argsort(self.dist[q], kind="stable")
            acc, ds, ms = 0, [], []
            for i in order:
                acc |= 1 << int(i)
                ds.append(float(self.dist[q, i]))
                ms.append(acc)
            self._near_d.append(ds)
            self._near_m.append(ms)
        self.rank = sorted(range(self.n), key=lambda i: natural_key(self.ids[i]))
        self.id_order = {i: r for r, i in enumerate(self.rank)}

    # -- states -------------------------------------------------------------------------
    def mask_of(self, ids) -> int:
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
        masks = self.masks[q]
        return min(((masks[k] & counted).bit_count() for k in self.graspable_bins[q]), default=INF)

    def sector(self, q: int, counted: int) -> list[int]:
        """The graspable bins where H_q equals H_G(q)."""
        counted &= ~(1 << q)
        masks = self.masks[q]
        counts = [(masks[k] & counted).bit_count() for k in self.graspable_bins[q]]
        if not counts:
            return []
        low = min(counts)
        return [k for k, c in zip(self.graspable_bins[q], counts) if c == low]

    def sector_blockers(self, q: int, counted: int) -> int:
        """Mask of the counted objects that block any bin of q's H_G sector."""
        counted &= ~(1 << q)
        out = 0
        for k in self.sector(q, counted):
            out |= self.masks[q][k] & counted
        return out

    def graspable(self, q: int, remaining: int) -> bool:
        """The full-model test: some graspable bin of q is free of every remaining object."""
        return any(m & remaining == 0 for m in self.min_masks[q])

    def lower_bound(self, remaining: int | None = None) -> float:
        """H_G(target): removals still needed, since one target bin must be emptied."""
        return self.h_g(self.target, self.all if remaining is None else remaining)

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
                why = "it has no graspable direction" if blockers is None else \
                    "blocked by " + ", ".join(self.ids[i] for i in bits(blockers))
                return f"step {step + 1}: {self.ids[q]!r} is not graspable ({why})"
            remaining &= ~(1 << q)
        return None
