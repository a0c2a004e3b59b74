"""Property-based tests over random scenes: what every user of the planners relies on."""

from __future__ import annotations

import math
from itertools import combinations

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon

from shelfpick.config import load_config
from shelfpick.datasets.generator import generate_scene
from shelfpick.errors import GenerationError
from shelfpick.geometry import Disc, footprint, footprint_distance
from shelfpick.planning.algorithms.registry import ALGORITHMS
from shelfpick.planning.model import GraspModel
from shelfpick.planning.runner import plan_scene
from shelfpick.scene_io import scene_from_dict, scene_to_dict

BASE = load_config()
# Scenes that may be unsolvable, with objects posed anyhow: the planners must cope with both.
LOOSE = BASE.model_copy(
    update={"generator": BASE.generator.model_copy(update={"require_solvable": False, "require_reachable": False})}
)
CIRCLE = LOOSE.model_copy(update={"model": LOOSE.model.model_copy(update={"footprint": "circle"})})

PROPS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def scene_for(n: int, seed: int, cfg):
    """The generator's scene for the first seed from `seed` on that it can build: every drawn
    example is used, none filtered out."""
    for s in range(seed, seed + 100):
        try:
            return generate_scene(n, s, cfg)
        except GenerationError:
            continue
    raise AssertionError(f"the generator built no {n}-object scene for seeds {seed}..{seed + 99}")


def ref_graspable(m: GraspModel, q: int, removed: set[int]) -> bool:
    """Graspability straight from the blocking matrix, without the planners' bit masks."""
    others = [i for i in range(m.n) if i != q and i not in removed]
    # graspable: reachable by the stroke and clear of the walls (test_walls checks those
    # against an independent kernel), then free of every remaining object
    return any(m.reach[q, k] and not m.walled[q, k] and not m.block[q, k, others].any() for k in range(m.n_bins))


def ref_valid(m: GraspModel, ids: list[str]) -> bool:
    seq = [m.scene.index(i) for i in ids]
    if not seq or seq[-1] != m.target or len(set(seq)) != len(seq):
        return False
    removed: set[int] = set()
    for q in seq:
        if not ref_graspable(m, q, removed):
            return False
        removed.add(q)
    return True


def exhaustive_k_star(m: GraspModel) -> int | None:
    """K* by dynamic programming over every subset of obstacles (no closure argument used)."""
    obstacles = [i for i in range(m.n) if i != m.target]
    reachable = {frozenset()}
    for size in range(1, len(obstacles) + 1):
        for subset in combinations(obstacles, size):
            s = frozenset(subset)
            if any(s - {o} in reachable and ref_graspable(m, o, set(s - {o})) for o in s):
                reachable.add(s)
    sizes = [len(s) for s in reachable if ref_graspable(m, m.target, set(s))]
    return min(sizes) if sizes else None


scenes = st.tuples(st.integers(3, 8), st.integers(0, 10**6), st.sampled_from([LOOSE, CIRCLE]))


@PROPS
@given(scenes)
def test_optimal_is_exact_and_bounds_every_planner(args):
    n, seed, cfg = args
    scene = scene_for(n, seed, cfg)
    m = GraspModel(scene, cfg)
    k_star = exhaustive_k_star(m)
    results = {a: plan_scene(scene, a, cfg) for a in ALGORITHMS}
    best = results["optimal"]
    if k_star is None:
        assert best.status == "infeasible" and not best.valid
    else:
        assert best.valid and best.removed == k_star and best.optimal is True
    for algo, r in results.items():
        # a plan reported valid is valid, checked independently of the planners' masks
        assert r.valid == (r.status == "ok")
        if r.valid:
            assert ref_valid(m, r.sequence), algo
            assert r.removed >= best.removed, algo
            assert r.lower_bound is not None and r.lower_bound <= r.removed, algo
            assert r.optimal == (r.removed == k_star), algo
        else:
            assert r.optimal is None or r.optimal is False
            if k_star is None:
                assert r.status == "infeasible", algo


@PROPS
@given(st.integers(3, 16), st.integers(0, 10**6))
def test_same_seed_same_scene_and_plans(n, seed):
    a, b = scene_for(n, seed, BASE), scene_for(n, seed, BASE)
    assert a == b
    for algo in ALGORITHMS:
        ra, rb = plan_scene(a, algo, BASE), plan_scene(b, algo, BASE)
        assert (ra.sequence, ra.status, ra.nodes) == (rb.sequence, rb.status, rb.nodes)


@PROPS
@given(st.integers(2, 16), st.integers(0, 10**6))
def test_generated_scenes_meet_the_paper_constraints(n, seed):
    scene = scene_for(n, seed, BASE)
    assert len(scene) == n and scene.get(scene.target).shape == "box"
    assert scene_from_dict(scene_to_dict(scene), eps=BASE.model.geometry_eps) == scene
    prints = [footprint(o) for o in scene.objects]
    for i, j in combinations(range(n), 2):
        assert footprint_distance(prints[i], prints[j]) >= BASE.generator.gap - 1e-12
    m = GraspModel(scene, BASE)
    assert not m.graspable(m.target, m.all)
    assert any(m.graspable(q, m.all) for q in range(n) if q != m.target)
    assert plan_scene(scene, "optimal", BASE).valid  # require_solvable is on by default
    # and so is require_reachable: every object has a direction the stroke allows and no wall stands in
    assert all(m.graspable_bins[q] for q in range(n))


def _shapely_piece(piece):
    if isinstance(piece, Disc):
        return Point(piece.cx, piece.cy).buffer(piece.r, quad_segs=256)
    return Polygon(piece.corners())


@settings(max_examples=300, deadline=None)
@given(
    st.floats(-0.25, 0.25),
    st.floats(0.0, 0.4),
    st.floats(-math.pi, math.pi),
    st.sampled_from(["cylinder", "box", "cup"]),
    st.integers(0, 10**6),
    st.sampled_from(["polygon", "circle"]),
)
def test_exact_blocking_agrees_with_polygon_clipping(x, y, yaw, shape, seed, mode):
    """Away from tangency (0.1 mm), the exact predicate and shapely's clipping must agree."""
    rng = np.random.default_rng(seed)
    from tests.helpers import box, cup, cyl, make_scene

    obstacle = {
        "cylinder": lambda: cyl("a", x, y, r=rng.uniform(0.01, 0.05)),
        "box": lambda: box("a", x, y, rng.uniform(0.02, 0.15), rng.uniform(0.02, 0.1), yaw),
        "cup": lambda: cup("a", x, y, yaw, r=rng.uniform(0.02, 0.04)),
    }[shape]()
    query = box("t", 0.0, 0.25, rng.uniform(0.03, 0.1), rng.uniform(0.03, 0.07), rng.uniform(-math.pi, math.pi))
    cfg = BASE.model_copy(update={"model": BASE.model.model_copy(update={"footprint": mode})})
    m = GraspModel(make_scene([query, obstacle]), cfg)
    shape_a = shapely.union_all([_shapely_piece(p) for p in footprint(obstacle, mode)])
    margin = 1e-4
    for k in range(0, m.n_bins, 7):
        phi, w = m.phi[0, k], m.half_width[0, k]
        u, nrm = np.array([math.cos(phi), math.sin(phi)]), np.array([-math.sin(phi), math.cos(phi)])
        p = m.pos[0]
        far = 3.0
        corridor = Polygon([p + w * nrm, p + w * nrm + far * u, p - w * nrm + far * u, p - w * nrm])
        if corridor.intersects(shape_a.buffer(-margin)):
            assert m.block[0, k, 1], (k, "clipping says blocked")
        elif not corridor.intersects(shape_a.buffer(margin)):
            assert not m.block[0, k, 1], (k, "clipping says free")


def test_local_records_one_decision_per_removal():
    scene = generate_scene(12, 7, BASE)
    r = plan_scene(scene, "local", BASE)
    if r.valid:
        assert len(r.decision_times_s) == len(r.sequence)
    assert all(t >= 0 for t in r.decision_times_s)


@pytest.mark.parametrize("n", [20, 32])
def test_optimal_is_never_beaten_on_larger_scenes(n):
    scene = generate_scene(n, 3, BASE, width=1.0)
    best = plan_scene(scene, "optimal", BASE)
    assert best.valid
    for algo in ("local", "global", "global-heuristic", "graph2021"):
        r = plan_scene(scene, algo, BASE)
        if r.valid:
            assert r.removed >= best.removed


class _FussyArm:
    """A stand-in for the motion planner: refuses a fixed, arbitrary quarter of (object, state)
    queries, the same answer whatever order it is asked in."""

    motion_time_s = 0.0

    def __init__(self, salt: int):
        self.salt = salt
        self.calls = 0

    def __call__(self, model, remaining, q):
        import zlib

        if not model.graspable(q, remaining):
            return "not graspable"
        self.calls += 1
        key = f"{self.salt}:{model.ids[q]}:{remaining}".encode()
        return "arm refused" if zlib.crc32(key) % 4 == 0 else None


def _margin_plan_in_plain_order(scene, cfg, feasible):
    """robust's margin choice as first written: the checked plain optimum, then each level."""
    from shelfpick.planning.inflate import inflated_scene

    r = cfg.pipeline.robust
    plain = plan_scene(scene, "optimal", cfg, feasible=feasible, reference=False)
    if not plain.valid:
        return None
    for k in sorted(r.sigma_levels, reverse=True):
        plan = plan_scene(
            scene,
            "optimal",
            cfg,
            feasible=feasible,
            reference=False,
            obstacles=inflated_scene(scene, k, r.min_clearance),
        )
        if plan.valid and plan.removed <= plain.removed + r.max_extra_removals:
            return plan, k
    return plain, 0.0


@PROPS
@given(st.integers(4, 8), st.integers(0, 10**6), st.sampled_from([0.001, 0.003, 0.006]), st.integers(0, 15))
def test_margin_choice_with_motion_checks_matches_the_plain_order(n, seed, sigma, salt):
    # the hook-saving order must pick what checking the plain optimum first picks
    from shelfpick.planning.margin_plan import plan_with_margin
    from shelfpick.scene import PoseSigma, Scene

    base = scene_for(n, seed, BASE)  # solvable scenes: most unsolvable ones have no plain optimum
    scene = Scene(
        base.workspace,
        base.robot_base,
        base.target,
        tuple(o.moved(pose_sigma=PoseSigma(sigma, sigma, 0.01)) for o in base.objects),
    )
    # the first arm (from `salt` on) that leaves a checked plain optimum, so that both orders
    # have something to agree on; where none does, the documented fallback is checked instead
    arms = [(salt + i) % 16 for i in range(16)]
    salt, ref = next(
        ((a, r) for a in arms if (r := _margin_plan_in_plain_order(scene, BASE, _FussyArm(a)))), (salt, None)
    )
    plan, k = plan_with_margin(scene, BASE, _FussyArm(salt))
    if ref is None:
        # no checked plain optimum: a margin plan already checked within the model's K* stands,
        # else the benefit of the doubt (no margin) decides
        free = plan_scene(scene, "optimal", BASE, reference=False)
        assert k == 0.0 or (plan.valid and plan.removed <= free.removed + BASE.pipeline.robust.max_extra_removals)
        return
    assert (plan.valid, plan.sequence, k) == (ref[0].valid, ref[0].sequence, ref[1])


@PROPS
@given(
    st.integers(4, 8),
    st.integers(0, 10**6),
    st.lists(st.sampled_from([0.0, 0.005, 0.01, 0.02]), min_size=8, max_size=8),
    st.sampled_from([0, 1]),
)
def test_the_grip_margin_never_costs_a_plan_or_a_removal(n, seed, extent_sigmas, extra):
    # the grip widths planned wider first: a plan exists exactly when it did without, removes no
    # more than K* + max_extra_removals, and keeps the wider widths whenever some plan could
    from shelfpick.planning.inflate import resized_scene
    from shelfpick.planning.margin_plan import plan_with_margin
    from shelfpick.scene import PoseSigma, Scene

    base = scene_for(n, seed, LOOSE)
    scene = Scene(
        base.workspace,
        base.robot_base,
        base.target,
        tuple(o.moved(pose_sigma=PoseSigma(0.002, 0.002, 0.01, (e, e))) for o, e in zip(base.objects, extent_sigmas)),
    )
    robust = BASE.pipeline.robust

    def with_robust(**changes):
        pipeline = BASE.pipeline.model_copy(update={"robust": robust.model_copy(update=changes)})
        return BASE.model_copy(update={"pipeline": pipeline})

    on, off = with_robust(max_extra_removals=extra), with_robust(max_extra_removals=extra, grip_extent_k=0.0)
    plan, _ = plan_with_margin(scene, on)
    as_was, _ = plan_with_margin(scene, off)
    assert plan.valid == as_was.valid
    free = plan_scene(scene, "optimal", on, reference=False)
    if not free.valid:
        return
    assert plan.removed <= free.removed + extra
    wide = resized_scene(scene, robust.grip_extent_k)
    fits_wide = plan_scene(wide, "optimal", on, reference=False, obstacles=scene)
    seq = [scene.index(i) for i in plan.sequence]
    assert GraspModel(scene, on).check_plan(seq) is None
    if fits_wide.valid and fits_wide.removed <= free.removed + extra:
        assert GraspModel(wide, on, scene).check_plan(seq) is None
