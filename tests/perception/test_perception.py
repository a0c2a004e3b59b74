"""The simulated D435i, the point cloud and segmentation, scene assembly, and the whole
record → bag → perceive round trip through the CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from shelfpick.cli.main import cli
from shelfpick.errors import PerceptionError
from shelfpick.execution import camera as cam
from shelfpick.frame import Frame, Intrinsics
from shelfpick.perception.cloud import instance_points, world_points
from shelfpick.perception.scene_build import choose_target, make_valid
from shelfpick.perception.segment import instances
from shelfpick.scene import PoseSigma, Workspace
from shelfpick.scene_io import load_scene, save_scene
from tests.helpers import box, cup, cyl, make_scene

K = Intrinsics(64, 48, 61.0, 61.0, 32.0, 24.0)
# a camera in front of the synthetic faces below (they stand at y = 0.3 m, 0..6 cm wide, 0..4 cm tall)
CAMERA = np.array([0.03, -0.5, 0.02])


def _segment(pts, rgb, camera=CAMERA):
    """Instances of synthetic point images with the shipped segmentation settings (smaller parts kept)."""
    from shelfpick.config import load_config

    p = load_config(None).perception
    seg = p.segment.model_dump() | {"min_pixels": 20}
    return instances(pts, rgb, np.ones(pts.shape[:2], bool), camera=camera, top_percentile=98.0, look=p.look, **seg)


def run(*args):
    return CliRunner().invoke(cli, list(map(str, args)), catch_exceptions=False)


# -- camera geometry -------------------------------------------------------------------------


def test_look_at_builds_an_optical_frame_looking_at_the_target():
    t = cam.look_at([0, -1, 0.5], [0, 0, 0.5])
    assert np.allclose(t[:3, 2], [0, 1, 0])  # z ahead
    assert np.allclose(t[:3, 0], [1, 0, 0])  # x right
    assert np.allclose(t[:3, 1], [0, 0, -1])  # y down
    with pytest.raises(ValueError, match="up direction"):
        cam.look_at([0, 0, 1], [0, 0, 0])


def test_projection_maps_optical_points_to_their_pinhole_pixels():
    p = cam.projection_matrix(K, 0.1, 10.0)
    x, y, z = 0.2, -0.1, 1.5  # optical frame
    clip = p @ np.array([x, -y, -z, 1.0])  # OpenGL: y up, looking down -z
    ndc = clip[:3] / clip[3]
    u = (ndc[0] + 1) / 2 * K.width
    v = (1 - ndc[1]) / 2 * K.height
    assert u == pytest.approx(K.cx + K.fx * x / z)
    assert v == pytest.approx(K.cy + K.fy * y / z)


def test_world_points_back_project_a_flat_wall():
    # camera at (0, -1, 0.5) looking along +y at a wall 1 m ahead: every point lands on y = 0
    pose = cam.look_at([0, -1, 0.5], [0, 0, 0.5])
    depth = np.full((K.height, K.width), 1000, np.uint16)
    frame = Frame(np.zeros((K.height, K.width, 3), np.uint8), depth, K, pose, 0)
    pts, valid = world_points(frame, 1)
    assert valid.all()
    assert np.allclose(pts[..., 1], 0.0, atol=1e-6)
    assert np.allclose(pts[24, 32], [0.0, 0.0, 0.5], atol=1e-6)  # the principal point
    # one pixel to the right is fx pixels per metre of x at 1 m
    assert pts[24, 33, 0] - pts[24, 32, 0] == pytest.approx(1 / K.fx, rel=1e-5)
    assert pts[0, 32, 2] > 0.5  # image row 0 is up


def test_instance_points_average_the_noise_down_the_column_and_never_mix_in_a_neighbour():
    # a noisy wall 1 m ahead (σ 5 mm), the top 12 rows of the image covered by a box 20 cm nearer
    pose = cam.look_at([0, -1, 0.5], [0, 0, 0.5])
    rng = np.random.default_rng(3)
    depth = np.round(1000 + rng.normal(0, 5, (K.height, K.width))).astype(np.uint16)
    depth[:12] = 800
    frame = Frame(np.zeros((K.height, K.width, 3), np.uint8), depth, K, pose, 0)
    rows, cols = np.mgrid[12 : K.height, 0 : K.width]
    wall = np.stack([rows.ravel(), cols.ravel()], 1)
    raw = instance_points(frame, wall, 1)
    avg = instance_points(frame, wall, 7)
    assert np.allclose(raw, world_points(frame, 1)[0][rows, cols].reshape(-1, 3), atol=1e-6)
    # a plane stays a plane; seven independent readings average to σ/√7 away from the ends
    assert abs(float(np.mean(avg[:, 1]))) < 1e-3
    inner = (wall[:, 0] >= 15) & (wall[:, 0] < K.height - 3)
    ratio = np.std(avg[inner, 1]) / np.std(raw[inner, 1])
    assert ratio == pytest.approx(1 / math.sqrt(7), rel=0.15)
    # the wall's first row, right under the box: the box's 0.8 m never leaks in (it is not in the mask)
    assert np.all(np.abs(avg[wall[:, 0] == 12, 1]) < 0.02)


def test_depth_noise_grows_with_range_squared_and_nothing_is_read_too_close(config):
    c = config.camera
    rng = np.random.default_rng(0)
    stds = {}
    for z in (0.5, 1.0, 2.0):
        mm = cam.degrade(np.full((K.height, K.width), z), K, c, rng)
        # the flat frontal image has no grazing pixels and no jumps
        assert (mm > 0).all()
        stds[z] = float(np.std(mm / 1000.0))
    assert stds[2.0] == pytest.approx(c.noise_per_m2 * 4.0, rel=0.1)  # 2 % at 2 m
    assert stds[1.0] == pytest.approx(c.noise_per_m2 * 1.0, rel=0.1)
    near = cam.degrade(np.full((K.height, K.width), c.min_range * 0.9), K, c, rng)
    assert (near == 0).all()


def test_depth_is_dropped_beside_a_jump_and_at_grazing_angles(config):
    c = config.camera
    z = np.full((K.height, K.width), 0.6)
    z[:, 40:] = 1.2  # a step 0.6 m deep
    mm = cam.degrade(z, K, c, np.random.default_rng(0))
    assert (mm[:, 40] == 0).all() and (mm[:, 20] > 0).all()
    # a floor seen almost edge-on: depth grows fast from row to row
    v = np.arange(K.height, dtype=float)[:, None]
    slant = np.repeat(0.5 + 0.05 * v, K.width, axis=1)
    assert (cam.degrade(slant, K, c, np.random.default_rng(0))[5:-5, 5:-5] == 0).all()


def test_render_sees_a_box_where_it_stands(config):
    from shelfpick.execution.world import SimWorld

    scene = make_scene([box("t", 0.0, 0.2, 0.08, 0.05, h=0.15)], x=(-0.3, 0.3), y=(0.0, 0.4))
    with SimWorld(scene, config) as w:
        pose = cam.look_at([0.0, -0.35, 0.075], [0.0, 0.2, 0.075])  # level with the box's middle
        frame, seg = cam.render(w.client, pose, config.camera, np.random.default_rng(0), 0, "fixed")
        body = w.bodies["t"]
    k = frame.intrinsics
    u, v = int(round(k.cx)), int(round(k.cy))
    assert seg[v, u] == body
    # the front face is 0.2 - 0.025 = 0.175 m past the shelf front, the camera 0.35 before it
    assert frame.depth_mm[v, u] / 1000 == pytest.approx(0.525, abs=0.01)


# -- segmentation and scene assembly ---------------------------------------------------------


def _face(h=40, w=60, y=0.3):
    """A flat face y metres into the shelf: column u at x = u mm, row v at z = (h - v) mm."""
    pts = np.zeros((h, w, 3), np.float32)
    v, u = np.mgrid[0:h, 0:w]
    pts[..., 0], pts[..., 1], pts[..., 2] = u * 0.001, y, (h - v) * 0.001
    return pts


def test_a_colour_border_on_one_continuous_surface_is_print_not_an_object_border():
    pts = _face()
    rgb = np.zeros((40, 60, 3), np.uint8)
    rgb[:, :30] = (200, 60, 20)
    rgb[:, 30:] = (40, 90, 200)
    rgb[10:16] = (240, 240, 240)  # a white label band across both
    parts = _segment(pts, rgb)
    assert len(parts) == 1 and len(parts[0].points) == 40 * 60


def test_touching_objects_of_different_colour_at_different_depths_are_two_instances():
    # the right one stands 6 mm behind the left: less than the depth jump (8 mm + 1 cm/m), more than seam_step
    pts = _face()
    pts[:, 30:, 1] += 0.006
    rgb = np.zeros((40, 60, 3), np.uint8)
    rgb[:, :30] = (200, 60, 20)
    rgb[:, 30:] = (40, 90, 200)
    parts = _segment(pts, rgb)
    assert len(parts) == 2
    # the colour change cuts the columns on both sides of it; each goes back to its own colour
    assert sorted(len(p.points) for p in parts) == [30 * 40, 30 * 40]
    for p in parts:
        assert np.ptp(rgb[p.pixels[:, 0], p.pixels[:, 1]], axis=0).max() == 0
    # in one colour too: the step alone cuts them (identical prints stand side by side)
    assert len(_segment(pts, np.full_like(rgb, 120))) == 2


def test_a_crease_in_two_colours_is_one_object_when_convex_and_two_when_concave():
    # rows 0-19: a horizontal top at z = 4 cm running back from the front edge at y = 0.3;
    # rows 20-39: the front face below it, one colour each
    h, w = 40, 60
    pts = _face()
    v = np.arange(20)[:, None]
    pts[:20, :, 1] = 0.3 + (19 - v) * 0.001
    pts[:20, :, 2] = 0.04
    pts[20:, :, 2] = (19 - v) * 0.002  # the front, 3.8 cm down to 0 below the edge
    rgb = np.zeros((h, w, 3), np.uint8)
    rgb[:20], rgb[20:] = (200, 60, 20), (40, 90, 200)
    camera = np.array([0.03, -0.3, 0.3])  # above and in front: the box's top-front edge is convex
    assert len(_segment(pts, rgb, camera)) == 1
    # the same two faces seen from below and behind the edge would make it a concave crease: a
    # face standing out in front of another, as one object's side meets its neighbour's front
    assert len(_segment(pts, rgb, np.array([0.03, 0.6, -0.3]))) == 2


def test_a_silhouette_keeps_its_last_pixel_and_takes_none_of_the_background():
    # a face 0.3 m into the shelf in the left half, the back wall at 0.6 m in the right, one colour:
    # the jump cuts the columns on both sides; each is given back to the surface it lies on
    h, w = 40, 60
    pts = np.zeros((h, w, 3), np.float32)
    v, u = np.mgrid[0:h, 0:w]
    pts[..., 0], pts[..., 1], pts[..., 2] = u * 0.001, 0.3, (h - v) * 0.001
    pts[:, 30:, 1] = 0.6
    rgb = np.full((h, w, 3), (40, 90, 200), np.uint8)
    parts = _segment(pts, rgb)
    assert sorted(len(p.points) for p in parts) == [30 * 40, 30 * 40]
    for p in parts:
        assert np.ptp(p.points[:, 1]) == 0  # all on one surface
    # a pixel with no depth (NaN) between them is given to neither
    pts[:, 30] = np.nan
    parts = _segment(pts, rgb)
    assert sorted(len(p.points) for p in parts) == [29 * 40, 30 * 40]


def test_one_object_split_by_an_occluder_is_joined_again():
    h, w = 40, 60
    pts = np.zeros((h, w, 3), np.float32)
    v, u = np.mgrid[0:h, 0:w]
    pts[..., 0], pts[..., 1], pts[..., 2] = u * 0.001, 0.3, (h - v) * 0.001
    pts[:, 25:35, 1] = 0.1  # a thin pole in front
    rgb = np.full((h, w, 3), (40, 90, 200), np.uint8)
    rgb[:, 25:35] = (60, 180, 60)
    parts = _segment(pts, rgb)
    assert len(parts) == 2  # the pole, and both halves behind it as one


def test_overlapping_detections_are_pushed_apart_and_kept_inside(config):
    ws = Workspace((-0.3, 0.3), (0.0, 0.4))
    objs = [cyl("a", 0.0, 0.2, r=0.03), cyl("b", 0.05, 0.2, r=0.03), cyl("c", 0.29, 0.1, r=0.03)]
    out = make_valid(objs, ws, 0.001, 200, config.model.geometry_eps)
    a, b, c = out
    assert math.hypot(a.x - b.x, a.y - b.y) >= 0.06 - 1e-9
    assert c.x <= 0.27 + 1e-9
    # nothing moved more than needed
    assert abs((b.x - a.x) - 0.06) < 0.002


def test_target_by_colour_or_position_and_a_clear_error_without_a_match():
    objs = [cyl("a", 0.0, 0.1), cyl("b", 0.1, 0.2)]
    colors = [np.array([0.3, 0.5, 0.8]), np.array([0.68, 0.32, 0.07])]
    assert choose_target(objs, colors, "color", (0.95, 0.45, 0.1), 0.08, None) == 1
    assert choose_target(objs, colors, "nearest", (0.95, 0.45, 0.1), 0.08, (0.01, 0.1)) == 0
    with pytest.raises(PerceptionError, match="target colour"):
        choose_target(objs, colors[:1] * 2, "color", (0.95, 0.45, 0.1), 0.08, None)


# -- the whole round trip ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def three_objects(tmp_path_factory):
    scene = make_scene(
        [
            box("target", -0.05, 0.28, 0.08, 0.05, h=0.14),
            cyl("o1", 0.1, 0.12, r=0.03, h=0.12),
            box("o2", -0.15, 0.1, 0.06, 0.05, yaw=0.5, h=0.16),
        ],
        target="target",
        x=(-0.3, 0.3),
        y=(0.0, 0.4),
    )
    path = tmp_path_factory.mktemp("scene") / "three.json"
    save_scene(scene, path)
    return scene, path


@pytest.mark.parametrize("fmt", ["ros2", "ros1"])
def test_record_then_perceive_recovers_the_scene(tmp_path, three_objects, fmt):
    truth, path = three_objects
    bag = tmp_path / ("rec.bag" if fmt == "ros1" else "rec")
    r = run("record", path, "--out", bag, "--format", fmt)
    assert r.exit_code == 0, r.output
    out, viz = tmp_path / "seen.json", tmp_path / "seen.png"
    r = run("perceive", bag, "--out", out, "--viz", viz, "--json")
    assert r.exit_code == 0, r.output
    summary = json.loads(r.output)
    assert summary["objects"] == 3
    seen = load_scene(out)
    assert viz.stat().st_size > 10_000
    t, s = truth.get("target"), seen.get(seen.target)
    assert math.hypot(t.x - s.x, t.y - s.y) < 0.01
    assert s.shape == "box"
    for o in truth.objects:
        nearest = min(seen.objects, key=lambda q: math.hypot(q.x - o.x, q.y - o.y))
        assert math.hypot(nearest.x - o.x, nearest.y - o.y) < 0.01
        assert nearest.shape == o.shape
        assert nearest.pose_sigma is not None


def test_record_refuses_to_overwrite_and_perceive_rejects_bad_input(tmp_path, three_objects):
    _, path = three_objects
    bag = tmp_path / "rec"
    assert run("record", path, "--out", bag).exit_code == 0
    r = run("record", path, "--out", bag)
    assert r.exit_code == 2 and "already exists" in r.output
    r = run("perceive", bag, "--frame", 3, "--out", tmp_path / "x.json")
    assert r.exit_code == 2 and "has 1 frame" in r.output
    r = run("perceive", bag, "--frame", 0, "--time", 0.0, "--out", tmp_path / "x.json")
    assert r.exit_code == 2 and "not both" in r.output
    r = run("perceive", tmp_path / "missing", "--out", tmp_path / "x.json")
    assert r.exit_code == 2 and "missing" in r.output
    assert not (tmp_path / "x.json").exists()


def test_wrist_camera_recording_reads_back_as_a_moving_camera(tmp_path, three_objects, config):
    from shelfpick.datasets.rosbag_io import read_bag

    _, path = three_objects
    bag = tmp_path / "wrist"
    assert run("record", path, "--out", bag, "--camera", "wrist").exit_code == 0
    rec = read_bag(bag, config.perception.topics, config.camera.frame_ids)
    assert [f.camera for f in rec.frames] == ["wrist"]
    # the optical axis looks into the shelf (+y) and down
    z = rec.frames[0].world_from_camera[:3, 2]
    assert z[1] > 0.5 and z[2] < 0


def test_an_episode_bag_is_replayed_frame_by_frame(tmp_path, config):
    from shelfpick.datasets.generator import generate_scene

    path = tmp_path / "s.json"
    save_scene(generate_scene(5, 3, config), path)
    bag = tmp_path / "episode"
    r = run("sim", path, "--record", bag)
    assert r.exit_code in (0, 3, 4)  # the bag is written whatever the episode's outcome
    out = tmp_path / "run"
    r = run("run", bag, "--out", out, "--replay", "--json")
    assert r.exit_code == 0, r.output
    report = json.loads(r.output.strip().splitlines()[-1])
    frames = report["replay"]
    assert len(frames) >= 2  # one before each removal and one after the last
    assert frames[0]["next"] is not None
    assert "error" in frames[-1]  # the target has left the shelf: no target colour
    for name in ("scene.json", "plan.json", "detections.png", "plan.png"):
        assert (out / name).exists()


# -- several views of one scene ----------------------------------------------------------------


def _view(*seen):
    """A view's detections from (object, visible fraction[, cut off by the border]) tuples; only
    the fit's coverage matters to fusing."""
    from types import SimpleNamespace

    from shelfpick.perception.perceive import Detection, ViewDetections

    dets = [
        Detection(None, SimpleNamespace(visible_fraction=s[1]), truncated=len(s) > 2 and s[2], looks=_looks(s[0]))
        for s in seen
    ]
    return ViewDetections(dets, [s[0] for s in seen], [])


def _looks(obj):
    """A flat-painted object's look: every pixel its colour."""
    from shelfpick.config import load_config
    from shelfpick.perception.appearance import Look, hsv_image, look_of

    if obj.color is None:
        return []
    rgb = np.full((4, 4, 3), np.round(np.array(obj.color) * 255), np.uint8)
    look = look_of(hsv_image(rgb), np.argwhere(np.ones((4, 4), bool)), 0, load_config(None).perception.look)
    return [Look(0, 16, look.histogram)]


def _sig(obj, s):
    from shelfpick.scene import PoseSigma

    return obj.moved(pose_sigma=PoseSigma(s, s, 0.01))


def test_fusing_views_keeps_the_fuller_fit_and_adds_what_one_view_missed(config):
    FC = config.perception.fuse
    from shelfpick.perception.fuse import fuse_views

    a1, a2 = _sig(cyl("?", 0.0, 0.2, r=0.03), 0.004), _sig(cyl("?", 0.006, 0.203, r=0.031), 0.002)
    b = _sig(box("?", 0.2, 0.2, 0.06, 0.04), 0.003)
    hidden = _sig(cyl("?", -0.2, 0.3, r=0.025), 0.01)
    # a seen twice: the view that covered more of it wins, in a's place, whichever view came first
    fused = fuse_views([_view((a1, 0.3), (b, 0.5)), _view((a2, 0.4), (hidden, 0.3))], FC)
    assert fused.objects == [a2, b, hidden]
    assert fuse_views([_view((a2, 0.4), (b, 0.5)), _view((a1, 0.3))], FC).objects == [a2, b]
    # seen as much from both: the smaller sigma wins
    assert fuse_views([_view((a1, 0.4)), _view((a2, 0.4))], FC).objects == [a2]


def test_fusing_leaves_out_what_the_frame_cut_off_and_slivers_of_found_objects(config):
    FC = config.perception.fuse
    from shelfpick.perception.fuse import fuse_views

    a = _sig(cyl("?", 0.0, 0.2, r=0.03), 0.002)
    cut = _sig(box("?", 0.04, 0.25, 0.03, 0.02), 0.001)  # a's fit from a frame that cut a off
    # a sliver reaching 1.7 cm into a (its centre 3.3 cm from a's, outside both cores): a piece of a
    sliver = _sig(box("?", 0.033, 0.2, 0.04, 0.02), 0.001)
    assert fuse_views([_view((a, 0.3)), _view((cut, 0.9, True), (sliver, FC.min_new_visible / 2))], FC).objects == [a]
    # the same sliver standing clear of everything found is an object only the later view shows
    apart = sliver.moved(x=-0.2, y=0.3)
    assert fuse_views([_view((a, 0.3)), _view((apart, FC.min_new_visible / 2))], FC).objects == [a, apart]
    # a fuller fit reaching as far into a is a second fit of a, landed off: the one that saw more stands
    assert fuse_views([_view((a, 0.3)), _view((sliver, 0.28))], FC).objects == [a]
    assert fuse_views([_view((a, 0.3)), _view((sliver, 0.45))], FC).objects == [sliver]
    # one view alone is that view, border and all: nothing else can stand in for it
    assert fuse_views([_view((a, 0.3), (cut, 0.9, True))], FC).objects == [a, cut]


def test_a_fit_the_border_cut_off_lends_its_colours_to_the_object_it_saw(config):
    """A pack at one image's edge shows its print there, and the other tripod only a sliver of
    its top: the sliver's fit stands, and the target photo must still be matched against what
    the edge view saw."""
    FC = config.perception.fuse
    from shelfpick.perception.fuse import fuse_views

    top = _sig(box("?", 0.25, 0.36, 0.06, 0.06).moved(color=(0.9, 0.1, 0.9)), 0.002)
    edge = _sig(box("?", 0.251, 0.361, 0.06, 0.06).moved(color=(0.1, 0.1, 0.9)), 0.002)
    fused = fuse_views([_view((top, 0.5)), _view((edge, 0.25, True))], FC)
    assert fused.objects == [top]
    assert [k.histogram.tolist() for k in fused.detections[0].looks] == [
        k.histogram.tolist() for k in _looks(top) + _looks(edge)
    ]
    assert fused.rejected == ["view 1: an instance cut off by the image border"]


def test_a_handle_one_view_saw_survives_fusion_with_a_fuller_view_that_had_it_hidden(config):
    FC = config.perception.fuse
    from shelfpick.perception.fuse import fuse_views

    body = _sig(cyl("?", 0.0, 0.2, r=0.033), 0.001)  # 60 % of the wall, no handle seen
    handled = _sig(cup("?", 0.002, 0.201, 2.4, r=0.033), 0.002)  # 40 %, the handle showing
    for views in ([_view((body, 0.6)), _view((handled, 0.4))], [_view((handled, 0.4)), _view((body, 0.6))]):
        assert fuse_views(views, FC).objects == [handled]
    # between two cylinders the fuller one still wins
    thin = _sig(cyl("?", 0.002, 0.201, r=0.031), 0.001)
    assert fuse_views([_view((thin, 0.4)), _view((body, 0.6))], FC).objects == [body]


def test_a_box_that_guessed_a_depth_gives_way_to_a_round_fit_of_the_object(config):
    """Two tripods disagree on a can: one fits its wall, the other two glimpsed 'faces' whose far
    ends it never saw (the depth the prior's, σ 2 cm, yet half the perimeter counted as seen).
    The round fit stands whichever view came first; a box that measured both extents is
    weighed by coverage as before."""
    FC = config.perception.fuse
    from shelfpick.perception.fuse import fuse_views

    can = _sig(cyl("?", 0.0, 0.2, r=0.026), 0.001)
    slab = box("?", 0.002, 0.205, 0.038, 0.06)
    guessed = slab.moved(pose_sigma=PoseSigma(0.01, 0.01, 0.01, (0.002, 0.02)))
    for views in ([_view((can, 0.38)), _view((guessed, 0.5))], [_view((guessed, 0.5)), _view((can, 0.38))]):
        assert fuse_views(views, FC).objects == [can]
    # just under the guessed σ the depth counts as measured: the fuller fit, the box, stands
    measured = slab.moved(pose_sigma=PoseSigma(0.01, 0.01, 0.01, (0.002, 0.999 * FC.guessed_extent_sigma)))
    for views in ([_view((can, 0.38)), _view((measured, 0.5))], [_view((measured, 0.5)), _view((can, 0.38))]):
        assert fuse_views(views, FC).objects == [measured]
    # a box that guessed gives way to a cup too; two boxes are merged as before
    mug = _sig(cup("?", 0.0, 0.2, 2.4, r=0.033), 0.001)
    assert fuse_views([_view((guessed, 0.5)), _view((mug, 0.3))], FC).objects == [mug]
    # the border's cut-off fit of the can, fuller than the box, stands over the guessed box as well
    assert fuse_views([_view((guessed, 0.5)), _view((can, 0.38, True))], FC).objects == [can]


def test_the_class_vote_by_hand(config):
    FC = config.perception.fuse
    from shelfpick.perception.class_vote import class_vote

    can, mug = _sig(cyl("?", 0.0, 0.2, r=0.026), 0.001), _sig(cup("?", 0.0, 0.2, 1.0, r=0.033), 0.001)
    guessed = box("?", 0.0, 0.2, 0.04, 0.06).moved(pose_sigma=PoseSigma(0.01, 0.01, 0.01, (0.02, 0.002)))
    measured = box("?", 0.0, 0.2, 0.04, 0.06).moved(pose_sigma=PoseSigma(0.01, 0.01, 0.01, (0.002, 0.002)))
    d = None  # the vote reads the scene objects only
    assert class_vote((d, can), (d, guessed), FC) is True
    assert class_vote((d, guessed), (d, mug), FC) is False
    # no say: a measured box, two boxes, two round fits (those rules are fuse's)
    assert class_vote((d, measured), (d, can), FC) is None
    assert class_vote((d, guessed), (d, measured), FC) is None
    assert class_vote((d, can), (d, mug), FC) is None


def test_of_two_cup_fits_the_one_that_saw_the_handle_gives_the_yaw(config):
    FC = config.perception.fuse
    from types import SimpleNamespace

    from shelfpick.perception.fuse import fuse_views
    from shelfpick.perception.perceive import Detection, ViewDetections

    def view(obj, covered, handle_seen):
        fit = SimpleNamespace(visible_fraction=covered, handle_seen=handle_seen)
        return ViewDetections([Detection(None, fit, looks=_looks(obj))], [obj], [])

    # the fuller view had the handle behind the body and guessed its direction 20° off
    guessed = _sig(cup("?", 0.0, 0.2, 2.0, r=0.033), 0.001)
    measured = _sig(cup("?", 0.001, 0.2, 1.65, r=0.033), 0.002)
    for views in (
        [view(guessed, 0.6, False), view(measured, 0.4, True)],
        [view(measured, 0.4, True), view(guessed, 0.6, False)],
    ):
        assert fuse_views(views, FC).objects == [measured]
    # both saw it: the fuller one stands
    assert fuse_views([view(guessed, 0.6, True), view(measured, 0.4, True)], FC).objects == [guessed]


def test_a_cup_handle_neither_view_saw_points_halfway_between_the_two_guesses(config):
    FC = config.perception.fuse
    from types import SimpleNamespace

    from shelfpick.perception.fuse import fuse_views
    from shelfpick.perception.perceive import Detection, ViewDetections

    def view(obj, covered):
        fit = SimpleNamespace(visible_fraction=covered, handle_seen=False)
        return ViewDetections([Detection(None, fit, looks=_looks(obj))], [obj], [])

    # the left tripod guesses the hidden handle 17° left of straight back, the right one 18° right
    left = _sig(cup("?", 0.08, 0.09, math.radians(74.0), r=0.033), 0.001)
    right = _sig(cup("?", 0.08, 0.09, math.radians(109.0), r=0.033), 0.001)
    for views in ([view(left, 0.37), view(right, 0.36)], [view(right, 0.36), view(left, 0.37)]):
        (fused,) = fuse_views(views, FC).objects
        assert math.degrees(fused.yaw) == pytest.approx(91.5)
        assert (fused.x, fused.y, fused.pose_sigma) == (left.x, left.y, left.pose_sigma)  # the fuller fit's
    # across the wrap at ±180°
    back = [_sig(cup("?", 0.08, 0.09, math.radians(a), r=0.033), 0.001) for a in (170.0, -160.0)]
    (fused,) = fuse_views([view(back[0], 0.4), view(back[1], 0.3)], FC).objects
    assert abs(math.degrees(fused.yaw)) == pytest.approx(175.0)
    # guesses farther apart than hidden_handle_max_gap_deg say nothing together: the fuller one's stands
    apart = _sig(cup("?", 0.08, 0.09, math.radians(74.0 + FC.hidden_handle_max_gap_deg + 5.0), r=0.033), 0.001)
    assert fuse_views([view(left, 0.37), view(apart, 0.36)], FC).objects == [left]


def test_an_object_whole_at_one_image_border_beats_a_sliver_of_it_from_the_other_view(config):
    FC = config.perception.fuse
    from shelfpick.perception.fuse import fuse_views

    # the left tripod sees the box whole at its image's edge; the right one a sliver past a neighbour
    from shelfpick.scene import PoseSigma

    guessed = config.perception.fuse.guessed_extent_sigma
    whole = box("?", -0.246, 0.297, 0.085, 0.041).moved(pose_sigma=PoseSigma(0.001, 0.001, 0.01, (0.0013, 0.0013)))
    sliver = box("?", -0.25, 0.309, 0.066, 0.06).moved(pose_sigma=PoseSigma(0.01, 0.01, 0.01, (0.0013, guessed)))
    assert fuse_views([_view((whole, 0.5, True)), _view((sliver, 0.26))], FC).objects == [whole]
    # a border fit that saw less than the other view stays out
    assert fuse_views([_view((sliver.moved(size=(0.066, 0.05, 0.1)), 0.2, True)), _view((whole, 0.5))], FC).objects == [
        whole
    ]


def test_an_object_only_one_view_saw_whole_at_its_border_stands_when_it_measured_everything(config):
    FC = config.perception.fuse
    from dataclasses import replace

    from shelfpick.perception.fuse import fuse_views
    from shelfpick.scene import PoseSigma

    g = FC.guessed_extent_sigma
    # a can at the shelf's side in the right tripod's image only, at its edge (scene 345092083)
    can = cyl("?", 0.269, 0.342, r=0.024).moved(pose_sigma=PoseSigma(0.0003, 0.0003, 1.0, (0.0002, 0.0002)))
    elsewhere = _sig(box("?", -0.1, 0.2, 0.06, 0.05), 0.002)

    def views(at_border, surface):
        a, b = _view((elsewhere, 0.5)), _view((at_border, 0.37, True))
        b.detections[0] = replace(b.detections[0], surface=surface, view=1)
        return [a, b]

    wall = _arc(0.269, 0.342, 0.024, -2.5, -0.6)
    assert fuse_views(views(can, wall), FC).objects == [elsewhere, can]
    # its surface not known: nothing says where its points are, left out
    assert fuse_views(views(can, None), FC).objects == [elsewhere]
    # a border fit that completed an extent from the prior may be a wrong shape: left out
    completed = box("?", 0.269, 0.342, 0.06, 0.06).moved(pose_sigma=PoseSigma(0.01, 0.01, 0.01, (0.001, g)))
    assert fuse_views(views(completed, wall), FC).objects == [elsewhere]
    # a fit whose points lie on an object found is a piece of that object fitted off: left out
    front = np.stack([np.linspace(-0.125, -0.075, 40), np.full(40, 0.175)], axis=1)
    assert fuse_views(views(can.moved(x=-0.1, y=0.13), front), FC).objects == [elsewhere]


def test_a_fit_that_saw_no_side_of_its_object_and_guessed_every_extent_is_left_out(config):
    FC = config.perception.fuse
    from shelfpick.perception.fuse import fuse_views
    from shelfpick.scene import PoseSigma

    g = FC.guessed_extent_sigma
    seen = _sig(box("?", -0.1, 0.2, 0.06, 0.05), 0.002)
    # a cup 11 % visible behind its neighbours, completed as a 6 cm box 7 cm off (scene 4261106095)
    phantom = box("?", -0.097, 0.352, 0.06, 0.06).moved(pose_sigma=PoseSigma(0.029, 0.029, 0.9, (g, g)))
    fused = fuse_views([_view((seen, 0.5)), _view((phantom, 0.0))], FC)
    assert fused.objects == [seen]
    assert any("no side" in r for r in fused.rejected)
    # one extent measured, or a side seen: kept
    one = phantom.moved(pose_sigma=PoseSigma(0.01, 0.01, 0.01, (0.002, g)))
    assert fuse_views([_view((seen, 0.5)), _view((one, 0.0))], FC).objects == [seen, one]
    assert fuse_views([_view((seen, 0.5)), _view((phantom, 2 * FC.min_seen))], FC).objects == [seen, phantom]


def test_two_fits_that_look_alike_a_few_cm_apart_are_one_object(config):
    FC = config.perception.fuse
    from shelfpick.perception.fuse import fuse_views

    orange, blue = (0.95, 0.45, 0.1), (0.3, 0.55, 0.85)
    # 6 cm boxes 7 cm apart: footprints 1 cm apart, neither centre in the other's core, no overlap
    seen = _sig(box("?", 0.0, 0.2, 0.06, 0.06), 0.002).moved(color=orange)
    off = _sig(box("?", 0.07, 0.2, 0.06, 0.06), 0.01).moved(color=orange)
    assert fuse_views([_view((seen, 0.5)), _view((off, 0.25))], FC).objects == [seen]
    assert fuse_views([_view((seen, 0.3)), _view((off, 0.5))], FC).objects == [off]
    # another colour there is another object
    other = off.moved(color=blue)
    assert fuse_views([_view((seen, 0.5)), _view((other, 0.25))], FC).objects == [seen, other]


def test_of_two_look_alike_fits_a_few_cm_apart_the_one_that_measured_more_extents_stands(config):
    FC = config.perception.fuse
    from shelfpick.perception.fuse import fuse_views
    from shelfpick.scene import PoseSigma

    g = FC.guessed_extent_sigma
    orange = (0.95, 0.45, 0.1)
    # a box seen through a gap by one tripod: a face whose both ends are hidden, a quarter of the
    # perimeter seen and both extents from the prior, 3.3 cm off; the other tripod measured one
    # side (a 16 % share of the perimeter), 1.4 cm off (as in the printed benchmark's scene 418966124)
    guessed = box("?", 0.149, 0.300, 0.06, 0.06).moved(pose_sigma=PoseSigma(0.01, 0.01, 0.01, (g, g)), color=orange)
    measured = box("?", 0.174, 0.274, 0.028, 0.06).moved(
        pose_sigma=PoseSigma(0.01, 0.01, 0.01, (0.002, g)), color=orange
    )
    for views in ([_view((guessed, 0.25)), _view((measured, 0.16))], [_view((measured, 0.16)), _view((guessed, 0.25))]):
        assert fuse_views(views, FC).objects == [measured]
    # both measured as much: the one that saw more of the perimeter stands
    other = guessed.moved(pose_sigma=measured.pose_sigma)
    for views in ([_view((other, 0.25)), _view((measured, 0.16))], [_view((measured, 0.16)), _view((other, 0.25))]):
        assert fuse_views(views, FC).objects == [other]


def _arc(cx, cy, r, a0, a1, n=40):
    """Shelf-plane points on a round wall from angle a0 to a1 (rad)."""
    a = np.linspace(a0, a1, n)
    return np.stack([cx + r * np.cos(a), cy + r * np.sin(a)], axis=1)


def test_a_sliver_completed_beside_the_object_its_points_lie_on_is_dropped(config):
    FC = config.perception.fuse
    from dataclasses import replace

    from shelfpick.perception.fuse import fuse_views
    from shelfpick.scene import PoseSigma

    g = FC.guessed_extent_sigma
    # a cup seen fully by one tripod; the other saw 30° of its back wall past an occluder and the
    # prior completed a 6 cm box 7 cm away: footprints 7 mm apart, nothing overlaps
    mug = cup("?", 0.0, 0.2, 0.0, r=0.033).moved(
        pose_sigma=PoseSigma(0.001, 0.001, 0.03, (0.0002, 0.0002)), color=(0.3, 0.55, 0.85)
    )
    phantom = box("?", 0.0, 0.27, 0.06, 0.06).moved(
        pose_sigma=PoseSigma(0.01, 0.01, 0.01, (g, g)), color=(0.9, 0.9, 0.9)
    )
    wall = _arc(0.0, 0.2, 0.033 + 0.004, math.radians(75), math.radians(105))  # 4 mm of depth noise out

    def views(sliver_surface, sliver=phantom, sliver_view=1):
        a, b = _view((mug, 0.38)), _view((sliver, 0.15))
        a.detections[0] = replace(a.detections[0], surface=_arc(0.0, 0.2, 0.033, -1.5, 1.5))
        b.detections[0] = replace(b.detections[0], surface=sliver_surface, view=sliver_view)
        return [a, b]

    fused = fuse_views(views(wall), FC)
    assert fused.objects == [mug]
    assert any("fragment" in r for r in fused.rejected)
    assert len(fused.detections[0].looks) == 2  # the fragment's look is the cup's too
    # its points on a face of its own, 2 cm behind the cup: a real object, kept
    behind = np.stack([np.linspace(-0.03, 0.03, 40), np.full(40, 0.253)], axis=1)
    assert fuse_views(views(behind), FC).objects == [mug, phantom]
    # all extents measured: a small object seen whole next to the cup, whatever its points
    small = phantom.moved(pose_sigma=PoseSigma(0.001, 0.001, 0.01, (0.001, 0.001)))
    assert fuse_views(views(wall, small), FC).objects == [mug, small]
    # half its points on the cup: not enough to call it a part of it
    half = np.concatenate([wall[:20], behind[:20]])
    assert fuse_views(views(half), FC).objects == [mug, phantom]


def test_a_footprint_guessed_from_the_prior_encloses_nothing(config):
    FC = config.perception.fuse
    from dataclasses import replace

    from shelfpick.perception.fuse import fuse_views
    from shelfpick.scene import PoseSigma

    g = FC.guessed_extent_sigma
    # a box whose depth the prior gave reaches over the visible wall of a can behind it
    front = box("?", 0.0, 0.2, 0.06, 0.06).moved(pose_sigma=PoseSigma(0.01, 0.01, 0.01, (0.001, g)))
    can = cyl("?", 0.0, 0.255, r=0.025).moved(pose_sigma=PoseSigma(0.01, 0.01, 1.0, (g, g)))
    a, b = _view((front, 0.5)), _view((can, 0.2))
    b.detections[0] = replace(b.detections[0], surface=_arc(0.0, 0.255, 0.025, -2.0, -1.1))
    assert fuse_views([a, b], FC).objects == [front, can]


def test_points_distance_to_a_footprint():
    from shelfpick.geometry import Disc, Rect, points_distance

    pieces = [Disc(0.0, 0.0, 1.0), Rect(3.0, 0.0, 1.0, 0.5, 0.0)]
    pts = np.array([[0.0, 0.5], [0.0, 2.0], [4.0, 0.0], [5.0, 0.0], [5.0, 1.5], [2.0, 0.0]])
    # inside the disc, 1 above it, inside the rectangle, 1 right of it, 1 right and 1 above its corner,
    # on the rectangle's left edge
    assert np.allclose(points_distance(pts, pieces), [0.0, 1.0, 0.0, 1.0, math.sqrt(2.0), 0.0])
    turned = [Rect(0.0, 0.0, 1.0, 0.5, math.pi / 2)]  # long along y
    assert np.allclose(points_distance(np.array([[0.0, 1.5], [1.5, 0.0]]), turned), [0.5, 1.0])


def test_two_objects_wearing_one_print_side_by_side_stay_two(config):
    FC = config.perception.fuse
    from dataclasses import replace

    from shelfpick.perception.fuse import fuse_views
    from shelfpick.scene import PoseSigma

    grey = (0.5, 0.5, 0.5)
    measured = PoseSigma(0.001, 0.001, 0.01, (0.001, 0.001))
    # a 6 cm box and a can 2 cm beside it, the same photograph on both, each fitted whole
    pack = box("?", 0.0, 0.2, 0.06, 0.06).moved(pose_sigma=measured, color=grey)
    can = cyl("?", 0.075, 0.2, r=0.025).moved(pose_sigma=measured, color=grey)
    pack_face = np.stack([np.linspace(-0.03, 0.03, 30), np.full(30, 0.17)], axis=1)
    can_wall = _arc(0.075, 0.2, 0.025, -2.5, -0.6)

    def fused(can_surface, can_fit=can):
        a, b = _view((pack, 0.5)), _view((can_fit, 0.38))
        a.detections[0] = replace(a.detections[0], surface=pack_face)
        b.detections[0] = replace(b.detections[0], surface=can_surface, view=1)
        return fuse_views([a, b], FC).objects

    assert fused(can_wall) == [pack, can]
    # the second fit's points on the box: one object fitted twice, the fuller fit stands
    assert fused(pack_face) == [pack]
    # a fit that guessed an extent may have completed it wrongly: alike and near is one object
    g = FC.guessed_extent_sigma
    assert fused(can_wall, can.moved(pose_sigma=PoseSigma(0.01, 0.01, 1.0, (g, g)))) == [pack]


def test_a_cup_handle_fitted_into_a_neighbour_does_not_make_them_one_object(config):
    FC = config.perception.fuse
    from shelfpick.perception.fuse import fuse_views

    # the handle (from 0.5 r to r + 2.5 cm along +x) reaches 1.4 cm into the can; the bodies stand
    # 1.1 cm apart
    mug = _sig(cup("?", 0.0, 0.2, 0.0, r=0.035), 0.001).moved(color=(0.3, 0.55, 0.85))
    can = _sig(cyl("?", 0.07, 0.2, r=0.024), 0.001).moved(color=(0.95, 0.45, 0.1))
    assert fuse_views([_view((mug, 0.3), (can, 0.37)), _view((can, 0.38))], FC).objects == [mug, can]
    # a body reaching as far into the can is a second fit of it
    off = mug.moved(x=0.023)
    assert fuse_views([_view((can, 0.37)), _view((off, 0.3))], FC).objects == [can]
    # a sliver completed with the prior reaching as far into the handle is a part of the cup
    from shelfpick.scene import PoseSigma

    g = FC.guessed_extent_sigma
    wide = _sig(cup("?", 0.0, 0.2, 0.0, r=0.035, hw=0.014), 0.001).moved(color=mug.color)
    sliver = box("?", 0.05, 0.2, 0.03, 0.03).moved(pose_sigma=PoseSigma(0.01, 0.01, 0.01, (g, g)), color=can.color)
    assert fuse_views([_view((wide, 0.3)), _view((sliver, 0.3))], FC).objects == [wide]
    # fitted whole, the same box beside the handle is an object of its own
    whole = sliver.moved(pose_sigma=PoseSigma(0.001, 0.001, 0.01, (0.001, 0.001)))
    assert fuse_views([_view((wide, 0.3)), _view((whole, 0.3))], FC).objects == [wide, whole]


def test_touching_objects_from_two_views_stay_two(config):
    FC = config.perception.fuse
    from shelfpick.perception.fuse import fuse_views, same_object

    # footprints touch: the centres are r_a + b/2 = 0.03 + 0.02 apart, more than either core
    a = _sig(cyl("?", 0.0, 0.2, r=0.03), 0.002)
    b = _sig(box("?", 0.05, 0.2, 0.04, 0.06), 0.002)
    assert not same_object(a, b)
    assert len(fuse_views([_view((a, 0.4)), _view((b, 0.4))], FC).objects) == 2
    assert same_object(a, a.moved(x=0.029)) and not same_object(a, a.moved(x=0.031))


def test_a_look_around_bag_is_perceived_as_one_scene(tmp_path, three_objects, config):
    from shelfpick.datasets.rosbag_io import read_bag

    truth, path = three_objects
    bag = tmp_path / "look"
    r = run("record", path, "--out", bag, "--camera", "fixed", "--camera", "wrist")
    assert r.exit_code == 0 and "fixed + wrist camera, 2 frames" in r.output, r.output
    rec = read_bag(bag, config.perception.topics, config.camera.frame_ids)
    assert [f.camera for f in rec.frames] == ["fixed", "wrist"]
    assert rec.frames[1].stamp_ns - rec.frames[0].stamp_ns == round(config.camera.look_period_s * 1e9)
    out = tmp_path / "seen.json"
    r = run("perceive", bag, "--fuse", "--out", out, "--json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["frames"] == 2
    seen = load_scene(out)
    assert len(seen) == 3
    for o in truth.objects:
        nearest = min(seen.objects, key=lambda q: math.hypot(q.x - o.x, q.y - o.y))
        assert math.hypot(nearest.x - o.x, nearest.y - o.y) < 0.01 and nearest.shape == o.shape
    r = run("perceive", bag, "--fuse", "--frame", 1, "--out", tmp_path / "x.json")
    assert r.exit_code == 2 and "--fuse" in r.output and not (tmp_path / "x.json").exists()


def test_two_tripods_record_as_two_fixed_poses_and_fuse_into_one_scene(tmp_path, three_objects, config):
    from shelfpick.datasets.rosbag_io import read_bag
    from shelfpick.execution.camera import tripod_pose

    truth, path = three_objects
    bag = tmp_path / "tripods"
    r = run("record", path, "--out", bag, "--camera", "fixed", "--camera", "fixed_right")
    assert r.exit_code == 0, r.output
    rec = read_bag(bag, config.perception.topics, config.camera.frame_ids)
    # both are static cameras in the bag, told apart by their poses only
    assert [f.camera for f in rec.frames] == ["fixed", "fixed"]
    for frame, mount in zip(rec.frames, (config.camera.fixed, config.camera.fixed_right)):
        assert np.allclose(frame.world_from_camera, tripod_pose(mount), atol=1e-6)
    # the right tripod is the left one mirrored in x = 0
    assert rec.frames[1].world_from_camera[0, 3] == pytest.approx(-rec.frames[0].world_from_camera[0, 3])
    out = tmp_path / "seen.json"
    assert run("perceive", bag, "--fuse", "--out", out).exit_code == 0
    seen = load_scene(out)
    assert len(seen) == 3
    for o in truth.objects:
        nearest = min(seen.objects, key=lambda q: math.hypot(q.x - o.x, q.y - o.y))
        assert math.hypot(nearest.x - o.x, nearest.y - o.y) < 0.01 and nearest.shape == o.shape


def test_two_box_fits_merge_axis_by_axis_where_each_measured_best():
    from shelfpick.perception.fuse import merged_box

    # the left view measured the 8 cm width and took the depth from the prior (6 cm, σ 2 cm); the
    # right view, turned a quarter and 2° (its local x is the box's depth), measured the 4.5 cm
    # depth and saw the width less well
    left = box("?", 0.0, 0.2, 0.08, 0.06).moved(pose_sigma=PoseSigma(0.01, 0.01, 0.01, (0.002, 0.02)))
    right = box("?", 0.003, 0.19, 0.045, 0.079, yaw=math.radians(92.0)).moved(
        pose_sigma=PoseSigma(0.002, 0.002, 0.02, (0.002, 0.003))
    )
    m = merged_box(left, right, math.radians(10.0), 0.01)
    assert m.size[:2] == pytest.approx((0.08, 0.045))
    assert m.yaw == left.yaw  # the left yaw had the smaller sigma
    # along the width (x) the left fit's centre, along the depth (y) the right one's
    assert (m.x, m.y) == pytest.approx((0.0, 0.19))
    assert m.pose_sigma.extent == pytest.approx((0.002, 0.002))
    # axes 20° apart are not two views of one pose
    assert merged_box(left, right.moved(yaw=math.radians(110.0)), math.radians(10.0), 0.01) is None
    # a width the left fit measured is kept even against a tighter sigma: that may be a cut-off sliver
    sliver = right.moved(size=(0.045, 0.03), pose_sigma=PoseSigma(0.002, 0.002, 0.02, (0.002, 0.0003)))
    assert merged_box(left, sliver, math.radians(10.0), 0.01).size[:2] == pytest.approx((0.08, 0.045))


def test_of_two_measured_spans_the_longer_stands():
    from shelfpick.perception.fuse import merged_box

    # both views measured the width; the left one read it 4 mm short (its far end seen past an
    # occluder), the right one, centred 2 mm farther along x, read the full 8.4 cm
    left = box("?", 0.0, 0.2, 0.08, 0.045).moved(pose_sigma=PoseSigma(0.002, 0.002, 0.01, (0.001, 0.002)))
    right = box("?", 0.002, 0.2, 0.084, 0.044).moved(pose_sigma=PoseSigma(0.003, 0.003, 0.02, (0.003, 0.002)))
    m = merged_box(left, right, math.radians(10.0), 0.01)
    assert m.size[:2] == pytest.approx((0.084, 0.045))
    assert (m.x, m.y) == pytest.approx((0.002, 0.2))
    assert m.pose_sigma.extent == pytest.approx((0.003, 0.002))
    # and the order of the two does not matter for the spans
    assert merged_box(right, left, math.radians(10.0), 0.01).size[:2] == pytest.approx((0.084, 0.045))


def test_bench_perception_fuses_the_configured_views(tmp_path):
    out = tmp_path / "bench"
    r = run(
        "bench",
        "perception",
        "--n",
        3,
        "--instances",
        1,
        "--workers",
        1,
        "--camera",
        "fixed",
        "--camera",
        "wrist",
        "--out",
        out,
    )
    assert r.exit_code == 0, r.output
    res = json.loads((out / "results.json").read_text())
    assert res["settings"]["cameras"] == ["fixed", "wrist"]
    (row,) = res["rows"]
    assert row["error"] is None and row["target_identified"]
    assert row["true_positives"] == row["detections"] == 3  # three objects in the open: all seen once
    assert (out / "summary.md").exists()


def test_occlusion_flags_and_fraction_on_a_worked_image():
    """A 20 × 20 px object at 1 m; a nearer post (0.6 m) stands right of it over its upper half,
    and the floor behind (1.5 m) everywhere else. With a 3 px ring, the ring has
    (26² − 20²) = 276 pixels, of which the post covers the 3 px column beside the object's right
    edge for rows 0-9 of the object plus the 3 rows above (13 × 3 = 39); the flagged object
    pixels are those within 3 px of a post pixel: columns 17-19, rows 0-12 clipped to the object
    (rows 0-12), 13 × 3 = 39."""
    from shelfpick.perception.perceive import occlusion

    depth = np.full((60, 60), 1.5, np.float32)
    rows, cols = np.mgrid[20:40, 20:40]
    depth[20:40, 20:40] = 1.0
    depth[:30, 40:50] = 0.6  # the post: right of the object, its upper half and above
    pixels = np.column_stack([rows.ravel(), cols.ravel()])
    fraction, flags = occlusion(depth, pixels, 3, 0.02)
    assert fraction == pytest.approx(39 / 276)
    hit = pixels[flags]
    assert len(hit) == 39
    assert set(hit[:, 1]) == {37, 38, 39} and hit[:, 0].min() == 20 and hit[:, 0].max() == 32
    # nothing nearer anywhere: no flag
    fraction, flags = occlusion(np.where(depth < 1.0, 1.5, depth).astype(np.float32), pixels, 3, 0.02)
    assert fraction == 0.0 and not flags.any()
