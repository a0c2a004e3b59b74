"""The collision checker of the compiled planning world: the same questions as PyBullet's
`CollisionChecker`, answered by distance thresholds in Pinocchio/coal without moving a body.

Each checker switches on the pairs its rules name, each with its own threshold (the arm's
margin, an object's σ margin, the held object's margin), once, when it is made; a query is then
the box bound of `broad_phase` (one numba call, which proves most configurations free) and, for
a configuration it does not prove, one call into C++. The rules are PyBullet's checker's, pair
by pair: the fingers may touch the object being grasped, passable bodies are skipped, the held
object rides in the hand and may touch the hand but not the arm.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from shelfpick.execution.broad_phase import SLACK, Packed, first_in_reach
from shelfpick.execution.collision import CollisionChecker, Held
from shelfpick.execution.planning_world import PlanningWorld, hand_placement, planning_world
from shelfpick.execution.world import SimWorld


class CompiledChecker(CollisionChecker):
    def __init__(
        self,
        world: SimWorld,
        margin: float,
        held: Held | None = None,
        ignore: set[int] | None = None,
        passable: set[int] | None = None,
        held_margin: float | None = None,
        clearance: float = 0.0,
        held_vs_others: bool = True,
    ):
        super().__init__(world, margin, held, ignore, passable, held_margin, clearance, held_vs_others)
        pw = self.pw = planning_world(world)
        pw.sync()
        self.fingers = pw.fingers()
        self._tail = pw.full_q(np.zeros(7), self.fingers)[7:]  # the fingers' part of every query
        self._lower, self._upper = world.robot.lower, world.robot.upper
        self._lo, self._hi = self._lower.tolist(), self._upper.tolist()
        self._buf = np.concatenate((np.zeros(len(self._lo)), self._tail))
        self._row = self._buf[None, : len(self._lo)]  # the arm's part of the buffer, as one row
        # the rules make the pairs and thresholds, worked out once per world for each set of rules
        # (a grasp makes about ten checkers, few of them with new rules); the world's one
        # GeometryData is switched to them when this checker is used (`_take`)
        key = (
            self.margin,
            self.held_margin,
            held.body if held is not None else None,
            held_vs_others,
            frozenset(self.ignore),
            frozenset(self.passable),
            tuple(sorted(self.uncertain.items())),
        )
        known = pw.checker_pairs.get(key)
        if known is None:
            thresholds = self._thresholds(pw)
            known = pw.checker_pairs[key] = (thresholds, pw.pair_settings(thresholds))
        self.key = key
        self.thresholds, self._settings = known
        self.gdata, self.manager = pw.gdata, pw.manager
        self._held_geoms: list[tuple[int, pin.SE3]] = []
        if held is not None:
            entry = pw.bodies[held.body]
            at = hand_placement(pw, held.offset_pos, held.offset_orn)
            self._held_geoms = [(g, at * local) for g, local in zip(entry.held, entry.local)]
        self._riding = frozenset(g for g, _ in self._held_geoms)
        reach = pw.reach_pairs.get(key)
        if reach is None:
            reach = pw.reach_pairs[key] = self._reach_pairs(pw)
        pairs, grow, self._moving = reach
        self._bound = Packed(pw.boxes, self._anchored(pw), pairs, grow, self._moving)

    def _reach_pairs(self, pw: PlanningWorld) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """This checker's pairs as `first_in_reach` bounds them: each pair's moving shape first (a
        pair of two standing shapes, the arm's base against the shelf, keeps its order), each
        threshold with the bound's slack, and the moving shapes among them."""
        anchor = pw.boxes.anchor
        count = len(self.thresholds)
        pairs = pw.pair_ends[np.fromiter(self.thresholds, dtype=np.int64, count=count)].astype(np.int64)
        turn = (anchor[pairs[:, 0]] == 0) & (anchor[pairs[:, 1]] > 0)
        pairs[turn] = pairs[turn][:, ::-1]
        grow = np.fromiter(self.thresholds.values(), dtype=float, count=count) + SLACK
        moving = np.unique(pairs[anchor[pairs] > 0]).astype(np.int64)
        return np.ascontiguousarray(pairs), grow, moving

    def _anchored(self, pw: PlanningWorld) -> np.ndarray:
        """Each moving shape's pose in the frame of the arm joint it rides on, with this
        checker's fingers and hold (fixed for its life): the part of its placement no
        configuration of the arm changes."""
        boxes = pw.boxes
        local = boxes.robot_local.copy()
        for g, at in self._held_geoms:
            local[g] = at.homogeneous
        moving = set(self._moving.tolist())
        fingers = [g for g in boxes.on_fingers if g in moving]
        if fingers:
            pin.forwardKinematics(pw.model, pw.data, self._buf)
            seven = pw.data.oMi[7]
            for g in fingers:
                local[g] = (seven.actInv(pw.data.oMi[int(boxes.parent[g])]) * boxes.robot_placement[g]).homogeneous
        return local

    def first_unproven(self, qs, start: int = 0) -> int:
        """The first row of qs from `start` on that the boxes do not prove free (the row count
        when they prove every one): `broad_phase.first_in_reach` with this checker's pairs."""
        return self._unproven(np.ascontiguousarray(qs, dtype=float), start)

    def _unproven(self, qs: np.ndarray, start: int) -> int:
        pw, bound = self.pw, self._bound
        if bound.version != pw.version:
            bound.refresh(pw.boxes.standing(pw.geom, pw.version), pw.version)
        return first_in_reach(qs, start, bound.floats, bound.ints)

    def _thresholds(self, pw: PlanningWorld) -> dict[int, float]:
        """Pair index -> the distance below which that pair is a collision."""
        out: dict[int, float] = {}
        held = self.held.body if self.held is not None else None
        for body, entry in pw.bodies.items():
            if body in self.passable or body == held:
                continue
            extra = self.uncertain.get(body, 0.0)
            widen = extra > self.margin  # as PyBullet's checker: a σ margin only where it exceeds the margin
            for g in entry.standing:
                for r in pw.robot_geoms:
                    if body in self.ignore and r in pw.finger_geoms:
                        continue
                    out[pw.pair_index[(r, g)]] = max(self.margin, extra) if widen else self.margin
                if held is not None and self.held_vs_others:
                    for h in pw.bodies[held].held:
                        out[pw.pair_index[(g, h)]] = max(self.held_margin, extra) if widen else self.held_margin
        for p in pw.self_pairs:
            out[pw.pair_index[p]] = 0.0  # the arm's own parts: only overlap counts
        if held is not None:
            for h in pw.bodies[held].held:
                for a in pw.arm_geoms:
                    out[pw.pair_index[(a, h)]] = self.margin
        return out

    def _take(self) -> None:
        """Make the shared geometry model this checker's: its hold placed in the hand, and the
        copies of the other objects that ride on joint 7 switched off (the broad phase then
        skips them: a quarter of a query's cost when they were all in it). Done only when
        another checker used the model last."""
        pw = self.pw
        if pw.user is self:
            return
        pw.use_rules(self.key, self._settings)
        objects = pw.geom.geometryObjects
        for g, at in self._held_geoms:
            objects[g].placement = at
        if pw.riding != self._riding:
            for g in pw.held_geoms:
                objects[g].disableCollision = g not in self._riding
            pw.riding = self._riding
        pw.user = self

    def _pose(self, q) -> np.ndarray:
        self._take()
        return np.concatenate((q, self._tail))

    def place_held(self) -> None:
        """Nothing to move: the held object rides on joint 7 in the compiled world."""

    def free(self, q) -> bool:
        # plain Python on the seven numbers: numpy's per-call overhead was half of a check
        for v, lo, hi in zip(q, self._lo, self._hi):
            if not lo <= v <= hi:
                return False
        buf = self._buf
        buf[: len(self._lo)] = q
        if self.pw.user is not self:
            self._take()
        self.checks += 1
        if self._unproven(self._row, 0) == 1:  # the boxes prove it free
            return True
        return not pin.computeCollisions(self.pw.model, self.pw.data, self.manager, buf, True)

    def exact_free(self, q) -> bool:
        """`free` by the exact check alone, without the boxes' proof: what the proof must agree
        with (tests/execution/test_broad_phase.py)."""
        buf = self._pose(np.asarray(q, float))
        return not pin.computeCollisions(self.pw.model, self.pw.data, self.manager, buf, True)

    def free_segment(self, a, b, max_step: float) -> bool:
        """`CollisionChecker.free_segment`, the same configurations in the same order, with the
        per-configuration Python work (interpolation, limits) done once for the whole segment."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / max_step)))
        qs = a + (b - a) * (np.arange(n + 1)[:, None] / n)
        return self.first_blocked(qs) == len(qs)

    def first_blocked(self, qs: np.ndarray) -> int:
        """`CollisionChecker.first_blocked`: limits for all rows in numpy, then the rows the
        boxes prove free passed over (`broad_phase`), and each other one checked exactly by one
        call into C++, written into the checker's one query buffer (the fingers' part stays),
        the model made this checker's once: OMPL's edges are mostly a few configurations long,
        so what a call costs besides the checks counts. The answer is the exact check's."""
        qs = np.asarray(qs, float)
        if len(qs) == 0:
            return 0
        outside = np.flatnonzero(~np.all((qs >= self._lower) & (qs <= self._upper), axis=1))
        end = int(outside[0]) if len(outside) else len(qs)  # the first row past a limit is blocked
        if self.pw.user is not self:
            self._take()
        model, data, manager, buf, n = self.pw.model, self.pw.data, self.manager, self._buf, len(self._lo)
        rows = np.ascontiguousarray(qs[:end])
        k = 0
        while True:
            # rows the boxes prove free are passed over; the first they do not is checked exactly
            k = self._unproven(rows, k)
            if k == end:
                break
            buf[:n] = rows[k]
            if pin.computeCollisions(model, data, manager, buf, True):
                self.checks += k + 1
                return k
            k += 1
        self.checks += min(end + 1, len(qs))
        return end

    def collisions(self, q) -> list[tuple[int, int, float]]:
        """(PyBullet body, PyBullet link or -1 for the held object, distance) of every pair
        closer than its threshold at q."""
        pw, gd = self.pw, self.gdata
        self.checks += 1
        full = self._pose(q)
        # the broad phase first: its boxes are grown by each geometry's widest margin, so a free
        # answer there is the pairs' answer, at a hundredth of the pair-by-pair pass (most
        # configurations a motion's replay asks about are free)
        if not pin.computeCollisions(pw.model, pw.data, self.manager, full, True):
            return []
        pin.computeCollisions(pw.model, pw.data, pw.geom, gd, full, False)
        owner = self._owners()
        hits = []
        for k in self.thresholds:
            res = gd.collisionResults[k]
            if not res.isCollision():
                continue
            pair = pw.geom.collisionPairs[k]
            a, b = pair.first, pair.second
            robot_side = a if a in pw.geom_link else b
            other = b if robot_side == a else a
            if other in pw.geom_link:  # the arm against itself
                hits.append((self.world.robot.body, pw.geom_link[robot_side], 0.0))
                continue
            link = pw.geom_link.get(robot_side, -1) if robot_side < len(pw.robot_geoms) else -1
            hits.append((owner[other], link, float(res.distance_lower_bound)))
        return hits

    def _owners(self) -> dict[int, int]:
        """Geometry index -> the PyBullet body it stands for (the hand's rider too)."""
        return {g: body for body, e in self.pw.bodies.items() for g in e.standing + e.held}

    def distances(self, q) -> dict[int, float]:
        """The robot's (and the held object's) smallest distance to each body whose pairs this
        checker checks, negative when they overlap: what its thresholds are compared with."""
        pw, gd = self.pw, self.gdata
        pin.computeDistances(pw.model, pw.data, pw.geom, gd, self._pose(q))
        owner = self._owners()
        out: dict[int, float] = {}
        for k in self.thresholds:
            pair = pw.geom.collisionPairs[k]
            a, b = pair.first, pair.second
            if a in pw.geom_link and b in pw.geom_link:
                continue
            other = b if a in pw.geom_link else a
            body = owner[other]
            d = float(gd.distanceResults[k].min_distance)
            out[body] = min(out.get(body, np.inf), d)
        return out
