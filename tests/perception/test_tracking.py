"""Looks fused over an online episode (perception/track.py), worked by hand and over seeded noise."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shelfpick.execution.episode import look_filter
from shelfpick.perception.noise import noisy_scene
from shelfpick.perception.track import LookTracker
from shelfpick.planning.policies import make_policy
from shelfpick.scene import PoseSigma
from tests.helpers import box, cfg_with, cyl, make_scene


def _seen(obj, x=None, y=None, yaw=None, size=None, sigma=0.005, oid=None):
    changes = {k: v for k, v in (("x", x), ("y", y), ("yaw", yaw), ("size", size), ("id", oid)) if v is not None}
    return obj.moved(pose_sigma=PoseSigma(sigma, sigma, 0.05, (0.003, 0.003)), **changes)


def _look(*objs):
    return make_scene(list(objs))


def test_two_looks_of_a_box_that_stayed_put_average_and_keep_the_latest_sigma():
    t = box("t", 0.0, 0.30, 0.06, 0.04, yaw=0.30)
    tr = LookTracker(3.0)
    tr.update(_look(_seen(t, x=0.100, y=0.300, yaw=0.30, size=(0.060, 0.040, 0.15))))
    out = tr.update(_look(_seen(t, x=0.110, y=0.304, yaw=0.34, size=(0.064, 0.040, 0.15))))
    f = out.get("t")
    assert (f.x, f.y, f.yaw) == pytest.approx((0.105, 0.302, 0.32))
    assert f.size == pytest.approx((0.062, 0.040, 0.15))
    assert f.pose_sigma == PoseSigma(0.005, 0.005, 0.05, (0.003, 0.003))
    assert tr.tracks[0].looks == 2


def test_a_sharper_look_weighs_more():
    # σ 5 mm against 10 mm: weights 4 : 1
    t = cyl("t", 0.0, 0.3)
    tr = LookTracker(3.0)
    tr.update(_look(_seen(t, x=0.100, sigma=0.005)))
    f = tr.update(_look(_seen(t, x=0.110, sigma=0.010))).get("t")
    assert f.x == pytest.approx((4 * 0.100 + 0.110) / 5)
    assert f.pose_sigma.x == 0.010


def test_a_box_read_a_quarter_turn_round_with_its_sides_swapped_is_the_same_box():
    t = box("t", 0.0, 0.30, 0.06, 0.04, yaw=0.30)
    tr = LookTracker(3.0)
    tr.update(_look(_seen(t, yaw=0.30, size=(0.060, 0.040, 0.15))))
    f = tr.update(_look(_seen(t, yaw=0.30 + math.pi / 2 + 0.02, size=(0.042, 0.060, 0.15)))).get("t")
    assert f.yaw == pytest.approx(0.31)
    assert f.size == pytest.approx((0.060, 0.041, 0.15))


def test_an_object_seen_beyond_the_gate_has_moved_and_starts_again():
    # σ of the difference: 5 mm · √2 = 7.07 mm; 3 σ = 21.2 mm
    t = cyl("t", 0.0, 0.3)
    for dx, fused in ((0.021, True), (0.022, False)):
        tr = LookTracker(3.0)
        tr.update(_look(_seen(t, x=0.0)))
        f = tr.update(_look(_seen(t, x=dx))).get("t")
        assert f.x == pytest.approx(dx / 2 if fused else dx)
        assert tr.tracks[0].looks == (2 if fused else 1)


def test_ids_follow_the_latest_look_and_an_object_not_seen_again_is_dropped():
    a, b, c = cyl("o1", -0.2, 0.3), cyl("o2", 0.0, 0.3), box("t", 0.2, 0.3, 0.05, 0.05)
    tr = LookTracker(3.0)
    tr.update(_look(_seen(a), _seen(b), _seen(c)))
    # o1 was removed; the camera now reads o2 as "o1" and the box as "t"
    out = tr.update(_look(_seen(b, x=0.004, oid="o1"), _seen(c, x=0.204)))
    assert list(out.ids) == ["o1", "t"]
    assert out.get("o1").x == pytest.approx(0.002)
    assert out.get("t").x == pytest.approx(0.202)
    assert [t.looks for t in tr.tracks] == [2, 2]


def test_shapes_never_mix_and_a_look_without_sigma_passes_through():
    tr = LookTracker(3.0)
    tr.update(_look(_seen(cyl("t", 0.0, 0.3))))
    f = tr.update(_look(_seen(box("t", 0.001, 0.3, 0.04, 0.04)))).get("t")
    assert f.x == 0.001
    truth = _look(cyl("t", 0.003, 0.3))
    assert tr.update(truth) == truth


def _sigma(obj, extent):
    return obj.moved(pose_sigma=PoseSigma(0.005, 0.005, 0.05, (extent, extent)))


def test_an_object_read_as_another_shape_keeps_the_shape_seen_better():
    # a cylinder fitted to its whole front (extent σ 1 mm), then read as a box from a sliver
    # (both extents the prior's σ, 20 mm) 12 mm off: within the gate (3 σ of 7.07 mm), so the
    # same object, and the cylinder stands as it was, with its own σ
    tr = LookTracker(3.0)
    well = _sigma(cyl("o3", -0.147, 0.372, r=0.021), 0.001)
    tr.update(_look(well))
    out = tr.update(_look(_sigma(box("o2", -0.146, 0.360, 0.06, 0.06), 0.02))).get("o2")
    assert (out.shape, out.x, out.y, out.radius) == ("cylinder", -0.147, 0.372, 0.021)
    assert out.pose_sigma == well.pose_sigma
    # the other way round: a box guessed from a sliver becomes the cylinder a clear view shows
    tr = LookTracker(3.0)
    tr.update(_look(_sigma(box("o2", -0.146, 0.360, 0.06, 0.06), 0.02)))
    out = tr.update(_look(well)).get("o3")
    assert (out.shape, out.y) == ("cylinder", 0.372)
    # beyond the gate it is another object, whatever its σ
    tr = LookTracker(3.0)
    tr.update(_look(well))
    assert tr.update(_look(_sigma(box("o2", -0.147, 0.372 - 0.022, 0.06, 0.06), 0.02))).get("o2").shape == "box"


def test_a_gate_must_be_positive():
    with pytest.raises(ValueError, match="positive number of σ"):
        LookTracker(0.0)


def test_only_robust_tracks_and_a_zero_gate_turns_it_off(tmp_path, config):
    scene = make_scene([cyl("t", 0.0, 0.3)])
    look = _look(_seen(cyl("t", 0.004, 0.3)))
    assert look_filter(make_policy("local", config), scene, config)(look) is look
    off = cfg_with(tmp_path, pipeline={"robust": {"track_gate_k": 0.0}})
    assert look_filter(make_policy("robust", off), scene, off)(look) is look
    assert look_filter(make_policy("robust", config), scene, config)(look) == look  # a first look is the estimate


def _static_scene():
    return make_scene(
        [
            box("t", 0.0, 0.30, 0.06, 0.045, yaw=0.4),
            cyl("o1", -0.12, 0.25, r=0.03),
            box("o2", 0.13, 0.22, 0.05, 0.05, yaw=-0.2),
            cyl("o3", 0.02, 0.16, r=0.025),
        ]
    )


def test_fused_looks_of_a_static_shelf_are_closer_than_one_look(config):
    """Noise-mode looks are independent draws: eight fused ones have about 1/√8 of one look's
    error. Measured as the RMS position error over 40 seeded episodes of 8 looks."""
    truth = _static_scene()
    n, lay = config.pipeline.noise, config.perception.layout
    one, fused = [], []
    for seed in range(40):
        rng = np.random.default_rng(seed)
        tr = LookTracker(config.pipeline.robust.track_gate_k)
        for _ in range(8):
            look = noisy_scene(
                truth,
                rng,
                xy=n.xy,
                yaw=n.yaw,
                size=n.size,
                min_size=n.min_size,
                layout_step=lay.step,
                layout_iterations=lay.max_iterations,
                eps=config.model.geometry_eps,
            )
            est = tr.update(look)
        for o in truth.objects:
            one.append(math.dist(look.get(o.id).position, o.position))
            fused.append(math.dist(est.get(o.id).position, o.position))
    rms_one, rms_fused = (float(np.sqrt(np.mean(np.square(v)))) for v in (one, fused))
    assert rms_fused < 0.55 * rms_one


@settings(max_examples=40, deadline=None)
@given(
    xs=st.lists(st.floats(-0.008, 0.008), min_size=2, max_size=6),
    sig=st.lists(st.floats(0.002, 0.010), min_size=6, max_size=6),
)
def test_a_fused_position_lies_among_the_looks_it_fused(xs, sig):
    """Inverse-variance means are convex combinations: never outside the looks' range."""
    t = cyl("t", 0.0, 0.3)
    tr = LookTracker(10.0)
    for x, s in zip(xs, sig):
        f = tr.update(_look(_seen(t, x=x, sigma=s))).get("t")
    assert min(xs) - 1e-12 <= f.x <= max(xs) + 1e-12
    assert tr.tracks[0].looks == len(xs)
