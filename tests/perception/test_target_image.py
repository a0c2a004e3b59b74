"""Printed objects: segmentation that keeps a print on one object in one piece, and the target named
by a photo of it (rule `image`), with its errors. The prints are painted on rendered frames inside
each object's pixels (tests/helpers.py): depth as rendered, colour changed."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from shelfpick.cli.main import cli
from shelfpick.errors import InputError, PerceptionError
from shelfpick.perception.perceive import detect, perceive_views
from shelfpick.perception.target_image import TargetImage, read_target_image
from shelfpick.scene_io import save_scene
from tests.helpers import box, cyl, make_scene, print_image, printed_shot

RED_GREEN = [(0.9, 0.15, 0.1), (0.15, 0.75, 0.2)]
BLUE_YELLOW = [(0.15, 0.3, 0.9), (0.95, 0.85, 0.2)]
PURPLE_CYAN = [(0.6, 0.2, 0.8), (0.1, 0.8, 0.85), (0.95, 0.95, 0.95)]


@pytest.fixture(scope="module")
def shot(config):
    """Three objects standing apart, seen from both tripods."""
    from shelfpick.execution.recording import record_scene

    scene = make_scene(
        [
            box("target", -0.12, 0.22, 0.08, 0.05, yaw=0.3, h=0.15),
            box("o1", 0.02, 0.25, 0.07, 0.05, yaw=-0.4, h=0.14),
            cyl("o2", 0.14, 0.18, r=0.03, h=0.13),
        ],
        target="target",
        x=(-0.3, 0.3),
        y=(0.0, 0.4),
    )
    return scene, record_scene(scene, config, ["fixed", "fixed_right"], 3)


def _owner(shot_, det) -> str | None:
    seg = shot_.segs[det.view]
    ids, counts = np.unique(seg[det.instance.pixels[:, 0], det.instance.pixels[:, 1]], return_counts=True)
    return {b: oid for oid, b in shot_.bodies.items()}.get(int(ids[np.argmax(counts)]))


def _target_at(result, truth) -> str:
    t = result.scene.get(result.scene.target)
    return min(truth.objects, key=lambda o: math.hypot(o.x - t.x, o.y - t.y)).id


@pytest.mark.parametrize("kind", ["stripes", "blocks", "label"])
def test_a_printed_box_stays_one_instance_and_keeps_its_height(shot, config, kind):
    scene, s = shot
    frames = printed_shot(s, {"target": (RED_GREEN, kind), "o1": (BLUE_YELLOW, "stripes")})
    seen = detect(frames[0], config)
    mine = [d for d in seen.detections if _owner(s, d) == "target"]
    assert len(mine) == 1  # not a stripe, a block or the label on its own
    assert mine[0].fit.shape == "box"
    assert mine[0].fit.size[2] == pytest.approx(0.15, abs=0.01)
    assert len(seen.detections) == 3


def test_the_target_is_the_object_wearing_the_photo(shot, config):
    scene, s = shot
    prints = {"target": (RED_GREEN, "stripes"), "o1": (BLUE_YELLOW, "blocks"), "o2": (PURPLE_CYAN, "label")}
    frames = printed_shot(s, prints)
    for oid, (palette, kind) in prints.items():
        result = perceive_views(frames, config, target_image=print_image(palette, kind))
        assert _target_at(result, scene) == oid
    # a photo given as a TargetImage, at another size, names it too
    small = cv2.resize(print_image(*prints["o1"]), (31, 47), interpolation=cv2.INTER_AREA)
    assert _target_at(perceive_views(frames, config, TargetImage.of_array(small)), scene) == "o1"


def test_a_photo_nothing_on_the_shelf_wears_is_an_error_naming_it(shot, config):
    _, s = shot
    frames = printed_shot(s, {"target": (RED_GREEN, "stripes"), "o1": (BLUE_YELLOW, "blocks")})
    photo = TargetImage.of_array(print_image([(0.95, 0.5, 0.75), (0.5, 0.3, 0.1)], "stripes"), "pink.png")
    with pytest.raises(PerceptionError, match=r"no detected object matches the target image pink\.png \(best score"):
        perceive_views(frames, config, target_image=photo)


def test_two_objects_wearing_the_photo_is_an_error_naming_both(shot, config):
    scene, s = shot
    frames = printed_shot(s, {"target": (RED_GREEN, "stripes"), "o1": (RED_GREEN, "stripes")})
    with pytest.raises(PerceptionError, match="equally well") as err:
        perceive_views(frames, config, target_image=print_image(RED_GREEN, "stripes"))
    for oid in ("target", "o1"):
        o = scene.get(oid)
        assert any(math.hypot(float(x) - o.x, float(y) - o.y) < 0.02 for x, y in _positions(str(err.value))), (
            oid,
            str(err.value),
        )


def _positions(message: str) -> list[tuple[str, str]]:
    import re

    return re.findall(r"\((-?\d+\.\d+), (-?\d+\.\d+)\) m", message)


def test_reading_a_photo_refuses_what_is_not_an_image(tmp_path):
    with pytest.raises(InputError, match="no such target image"):
        read_target_image(tmp_path / "missing.png")
    with pytest.raises(InputError, match="not a file"):
        read_target_image(tmp_path)
    text = tmp_path / "notes.png"
    text.write_text("not a picture")
    with pytest.raises(InputError, match="not an image"):
        read_target_image(text)
    empty = tmp_path / "empty.jpg"
    empty.write_bytes(b"")
    with pytest.raises(InputError, match="not an image"):
        read_target_image(empty)
    rgba = np.zeros((8, 6, 4), np.uint8)
    rgba[..., 2], rgba[2:6, 1:5, 3] = 255, 255  # red where opaque (OpenCV writes BGRA)
    cv2.imwrite(str(tmp_path / "cut.png"), rgba)
    photo = read_target_image(tmp_path / "cut.png")
    assert photo.rgb.shape == (8, 6, 3) and tuple(photo.rgb[0, 0]) == (255, 0, 0)
    assert photo.alpha is not None and int((photo.alpha > 0).sum()) == 16


def run(*args):
    return CliRunner().invoke(cli, list(map(str, args)), catch_exceptions=False)


def test_cli_refuses_a_bad_photo_before_any_work(tmp_path):
    out = tmp_path / "seen.json"
    bad = tmp_path / "photo.jpg"
    bad.write_text("hello")
    # the bag does not even exist: the photo is checked first
    for cmd in (["perceive", tmp_path / "bag", "--out", out], ["run", tmp_path / "bag", "--out", tmp_path / "run"]):
        for photo, says in ((tmp_path / "nope.png", "no such target image"), (bad, "not an image")):
            r = run(*cmd, "--target-image", photo)
            assert r.exit_code == 2, r.output
            assert str(photo) in r.output and says in r.output
    assert not out.exists() and not (tmp_path / "run").exists()
    r = run("perceive", tmp_path / "bag", "--out", out, "--target-rule", "color", "--target-image", bad)
    assert r.exit_code == 2 and "goes with --target-rule image" in r.output
    r = run("perceive", tmp_path / "bag", "--out", out, "--target-rule", "image")
    assert r.exit_code == 2 and "needs a photo of the target" in r.output
    scene = tmp_path / "s.json"
    save_scene(make_scene([box("t", 0.0, 0.2, 0.06, 0.05)], x=(-0.3, 0.3), y=(0.0, 0.4)), scene)
    r = run("retrieve", scene, "--target-image", tmp_path / "nope.png")
    assert r.exit_code == 2 and "nope.png" in r.output
    r = run("retrieve", scene, "--perception", "truth", "--target-image", bad)
    assert r.exit_code == 2 and "only with sim-camera" in r.output


def test_perceive_names_the_target_by_a_photo_file_or_the_config(tmp_path, config):
    """Flat paint: the photo of the target is its colour; by the config's rule and image too."""
    import yaml

    scene = make_scene(
        [box("target", -0.1, 0.22, 0.08, 0.05, h=0.15), cyl("o1", 0.1, 0.2, r=0.03, h=0.12)],
        target="target",
        x=(-0.3, 0.3),
        y=(0.0, 0.4),
    )
    path = tmp_path / "s.json"
    save_scene(scene, path)
    bag = tmp_path / "rec"
    assert run("record", path, "--out", bag).exit_code == 0
    photo = tmp_path / "orange.png"
    colour = np.array(config.sim.objects.target_color)[::-1]  # BGR
    cv2.imwrite(str(photo), np.full((20, 30, 3), np.round(colour * 255), np.uint8))
    r = run("perceive", bag, "--out", tmp_path / "a.json", "--target-image", photo, "--json")
    assert r.exit_code == 0, r.output
    from shelfpick.scene_io import load_scene

    seen = load_scene(tmp_path / "a.json")
    t = seen.get(seen.target)
    assert math.hypot(t.x + 0.1, t.y - 0.22) < 0.01
    override = tmp_path / "o.yaml"
    override.write_text(yaml.safe_dump({"perception": {"target": {"rule": "image", "image": str(photo)}}}))
    r = run("perceive", bag, "--out", tmp_path / "b.json", "--config", override)
    assert r.exit_code == 0, r.output
    assert load_scene(tmp_path / "b.json").get("target").x == pytest.approx(t.x)
    # the photo of the cylinder's colour names the cylinder
    c = np.array(load_scene(tmp_path / "a.json").get("o1").color)[::-1]
    cv2.imwrite(str(photo), np.full((20, 30, 3), np.round(c * 255), np.uint8))
    assert run("perceive", bag, "--out", tmp_path / "c.json", "--target-image", photo).exit_code == 0
    t = load_scene(tmp_path / "c.json").get("target")
    assert math.hypot(t.x - 0.1, t.y - 0.2) < 0.01


# --- colours at a shelf's light, and local features where colours tie ---------------------------


def test_a_photo_is_compared_at_each_brightness_a_face_may_be_lit_at(config):
    """White print seen at 60 % of the photo's light is a mid grey: brightness bin 3 of 6, not 5."""
    from shelfpick.perception.appearance import image_histograms

    ac = config.perception.look.model_copy(update={"photo_strips": [], "photo_shading": [0.6, 1.0]})
    dim, full = image_histograms(np.full((4, 4, 3), 255, np.uint8), ac)
    grey = ac.hue_bins * ac.saturation_bins  # the brightness bins follow the hue × saturation ones
    assert dim[grey + 3] == 1.0 and dim.sum() == 1.0  # 255 · 0.6 = 153: 153 · 6 // 256 = 3
    assert full[grey + 5] == 1.0 and full.sum() == 1.0


def test_a_look_keeps_the_frame_around_its_pixels(config):
    from shelfpick.perception.appearance import hsv_image, look_of

    ac = config.perception.look.model_copy(update={"crop_margin_px": 2})
    rgb = np.arange(20 * 20 * 3, dtype=np.uint8).reshape(20, 20, 3)
    look = look_of(hsv_image(rgb), np.array([[5, 5], [6, 7], [19, 6]]), 0, ac, rgb)
    assert look.crop is not None and look.mask is not None
    assert look.crop.shape == (17, 7, 3)  # rows 3..19 (the image ends there), columns 3..9
    assert (look.crop == rgb[3:20, 3:10]).all()
    assert sorted(map(tuple, np.argwhere(look.mask))) == [(2, 2), (3, 4), (16, 3)]


def _pattern(seed: int, size: int = 256) -> np.ndarray:
    """A grey print of blobs and bars: corners and edges for SIFT, no hue."""
    rng = np.random.default_rng(seed)
    img = np.full((size, size, 3), 235, np.uint8)
    for _ in range(60):
        grey = int(rng.integers(0, 200))
        x, y = (int(v) for v in rng.integers(0, size, 2))
        if rng.random() < 0.5:
            cv2.circle(img, (x, y), int(rng.integers(4, 20)), (grey,) * 3, -1)
        else:
            cv2.rectangle(img, (x, y), (x + int(rng.integers(6, 40)), y + int(rng.integers(6, 40))), (grey,) * 3, -1)
    return img


def _shuffled(img: np.ndarray, block: int = 32) -> np.ndarray:
    """The same pixels, its blocks in another order: the same colours, another pattern."""
    n = img.shape[0] // block
    tiles = [img[r * block : (r + 1) * block, c * block : (c + 1) * block] for r in range(n) for c in range(n)]
    order = np.random.default_rng(1).permutation(len(tiles))
    return np.vstack([np.hstack([tiles[order[r * n + c]] for c in range(n)]) for r in range(n)])


def _seen(img: np.ndarray, config, margin: int = 8):
    """The look of an object wearing `img`, seen at half its size (blocks of 32 px become 16: the
    area average stays within blocks, so a shuffled print's histogram stays the same)."""
    from shelfpick.perception.appearance import hsv_image, look_of

    small = cv2.resize(img, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA)
    frame = np.pad(small, ((margin, margin), (margin, margin), (0, 0)))
    pixels = np.argwhere(np.pad(np.ones(small.shape[:2], bool), margin))
    return [look_of(hsv_image(frame), pixels, 0, config.perception.look, frame)]


@pytest.fixture(scope="module")
def same_colours(config):
    """Two objects whose prints have exactly the same colours, laid out differently."""
    from shelfpick.perception.target_image import image_scores

    plain = _pattern(0)
    prints = {"plain": plain, "shuffled": _shuffled(plain)}
    looks = [_seen(prints["plain"], config), _seen(prints["shuffled"], config)]
    scores = image_scores(
        looks, TargetImage.of_array(plain), config.perception.look, config.perception.target.view_share
    )
    assert scores[0] == scores[1]  # colour alone cannot tell them apart
    return [box("a", -0.1, 0.2, 0.06, 0.05), box("b", 0.1, 0.2, 0.06, 0.05)], looks, prints


@pytest.mark.parametrize("by", ["min_inliers", "tie_inliers"])
def test_features_name_which_of_two_equally_coloured_objects_wears_the_photo(same_colours, config, by):
    from shelfpick.perception.target_image import choose_by_image, feature_matches

    objects, looks, prints = same_colours
    t = config.perception.target
    if by == "tie_inliers":  # no detection sure on its own: the colour tie is broken by the lead in matches
        t = t.model_copy(update={"features": t.features.model_copy(update={"min_inliers": 1000})})
    for want, name in enumerate(prints):
        photo = TargetImage.of_array(prints[name], name)
        matches = feature_matches(looks, photo, t.features, t.view_share)
        assert matches[want] >= config.perception.target.features.min_inliers > matches[1 - want], matches
        assert choose_by_image(objects, looks, photo, t, config.perception.look) == want
        # and the same again: RANSAC is seeded
        assert feature_matches(looks, photo, t.features, t.view_share) == matches


def test_two_objects_wearing_the_same_pattern_are_still_an_error(same_colours, config):
    from shelfpick.perception.target_image import choose_by_image

    objects, looks, prints = same_colours
    twice = [looks[0], looks[0]]
    with pytest.raises(PerceptionError, match="equally well") as err:
        choose_by_image(
            objects, twice, TargetImage.of_array(prints["plain"]), config.perception.target, config.perception.look
        )
    assert "(-0.100, 0.200) m" in str(err.value) and "(0.100, 0.200) m" in str(err.value)
    assert "matched features" in str(err.value)


def test_a_photo_neither_colours_nor_features_match_is_an_error_saying_both(same_colours, config):
    from shelfpick.perception.target_image import choose_by_image

    objects, looks, _ = same_colours
    red = TargetImage.of_array(print_image(RED_GREEN, "blocks"), "red.png")
    with pytest.raises(PerceptionError, match=r"no detected object matches the target image red\.png") as err:
        choose_by_image(objects, looks, red, config.perception.target, config.perception.look)
    assert "matched feature" in str(err.value) and "would name it" in str(err.value)


RED, WHITE = (230, 38, 25), (235, 235, 235)


def _half_red() -> np.ndarray:
    """A print red above and white below: every vertical strip of it is half red, so a white
    face alone matches none of its parts well."""
    img = np.full((128, 128, 3), WHITE, np.uint8)
    img[:64] = RED
    return img


def _view(img: np.ndarray, side: int, view: int, config):
    """One view's look of `img` seen `side` pixels square."""
    from shelfpick.perception.appearance import hsv_image, look_of

    small = cv2.resize(img, (side, side), interpolation=cv2.INTER_AREA)
    frame = np.pad(small, ((8, 8), (8, 8), (0, 0)))
    pixels = np.argwhere(np.pad(np.ones((side, side), bool), 8))
    return look_of(hsv_image(frame), pixels, view, config.perception.look, frame)


@pytest.fixture(scope="module")
def two_views(config):
    """The target's fuller view shows only its white side, as a white object's does; its other
    view, 44 % as large, shows the red too."""
    white = np.full((128, 128, 3), WHITE, np.uint8)
    target = [_view(white, 60, 0, config), _view(_half_red(), 40, 1, config)]
    rival = [_view(white, 60, 0, config)]
    objects = [box("target", -0.1, 0.2, 0.06, 0.05), box("rival", 0.1, 0.2, 0.06, 0.05)]
    return objects, target, rival


def test_the_view_that_shows_the_print_names_the_target_though_the_fuller_one_ties(two_views, config):
    from shelfpick.perception.target_image import choose_by_image, feature_matches, image_scores

    objects, target, rival = two_views
    t, ac = config.perception.target, config.perception.look
    photo = TargetImage.of_array(_half_red(), "half-red.png")
    assert max(feature_matches([target, rival], photo, t.features, 0.0)) < t.features.min_inliers  # colour decides
    full, white = image_scores([target, rival], photo, ac, t.view_share)
    assert full == pytest.approx(1.0, abs=0.02) and white == pytest.approx(0.5**0.5, abs=0.02)
    assert choose_by_image(objects, [target, rival], photo, t, ac) == 0
    # the fullest view alone (the rule before views were compared) cannot tell them apart
    only_fullest = t.model_copy(update={"view_share": 1.0})
    with pytest.raises(PerceptionError, match="equally well"):
        choose_by_image(objects, [target, rival], photo, only_fullest, ac)


def test_a_sliver_of_a_view_does_not_name_the_target(two_views, config):
    from shelfpick.perception.target_image import choose_by_image

    objects, target, rival = two_views
    sliver = [target[0], _view(_half_red(), 8, 1, config)]  # 64 px: 1.8 % of the fuller view's 3600
    t, photo = config.perception.target, TargetImage.of_array(_half_red())
    with pytest.raises(PerceptionError, match="equally well"):
        choose_by_image(objects, [sliver, rival], photo, t, config.perception.look)
    # counted, the sliver alone would name it
    assert (
        choose_by_image(
            objects, [sliver, rival], photo, t.model_copy(update={"view_share": 0.0}), config.perception.look
        )
        == 0
    )


def test_two_objects_wearing_the_photo_seen_in_two_views_are_still_an_error(two_views, config):
    from shelfpick.perception.target_image import choose_by_image

    objects, target, _ = two_views
    with pytest.raises(PerceptionError, match="equally well") as err:
        choose_by_image(
            objects,
            [target, list(target)],
            TargetImage.of_array(_half_red()),
            config.perception.target,
            config.perception.look,
        )
    assert "(-0.100, 0.200) m" in str(err.value) and "(0.100, 0.200) m" in str(err.value)


def test_hues_name_the_target_when_a_white_ground_ties_it_with_a_white_object(config):
    from shelfpick.perception.target_image import choose_by_image, feature_matches, hue_scores, image_scores

    t, ac = config.perception.target, config.perception.look
    photo = np.full((128, 128, 3), WHITE, np.uint8)
    photo[:12] = (240, 120, 20)  # an orange band on a white ground
    worn = photo.copy()
    worn[6:12] = WHITE  # the camera sees less of the band than the photo shows
    white = np.full((128, 128, 3), WHITE, np.uint8)
    looks = [[_view(worn, 60, 0, config)], [_view(white, 60, 0, config)]]
    objects = [box("target", -0.1, 0.2, 0.06, 0.05), box("white", 0.1, 0.2, 0.06, 0.05)]
    image = TargetImage.of_array(photo, "band.png")
    scores = image_scores(looks, image, ac, t.view_share)
    assert abs(scores[0] - scores[1]) < t.image_margin  # colour ties them
    assert max(feature_matches(looks, image, t.features, t.view_share)) < t.features.min_inliers
    assert hue_scores(looks, image, ac, t) == [pytest.approx(1.0, abs=0.02), 0.0]  # white has no hue
    assert choose_by_image(objects, looks, image, t, ac) == 0
    # without hues to compare (none has all its pixels with a hue) it stays the tie it was
    with pytest.raises(PerceptionError, match="equally well") as err:
        choose_by_image(objects, looks, image, t.model_copy(update={"min_hue_share": 1.0}), ac)
    assert "in hue" in str(err.value)
