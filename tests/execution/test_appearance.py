"""Printed objects in the simulator: the image lands on each shape where its net puts it, the flat
world is untouched, dressing is deterministic per seed, the target's image is its own, and bad
image options are refused before any work."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest
from click.testing import CliRunner
from PIL import Image

from shelfpick.cli.main import cli
from shelfpick.config import load_config
from shelfpick.execution import camera as cam
from shelfpick.execution.appearance import object_images, with_appearance
from shelfpick.execution.world import SimWorld
from shelfpick.scene_io import scene_to_dict
from tests.helpers import box, cup, cyl, make_scene

RED, GREEN = (230, 0, 0), (0, 200, 0)


def _two_tone(path: Path, size=(64, 48)) -> Path:
    """Top half red, bottom half green: on any net that is the top lid and the upper half of the
    sides red, the lower half of the sides and the bottom lid green."""
    w, h = size
    img = np.zeros((h, w, 3), dtype=np.uint8)
    img[: h // 2] = RED
    img[h // 2 :] = GREEN
    Image.fromarray(img).save(path)
    return path


def _shot(world: SimWorld, config, rng_seed: int = 0):
    world.set_arm(config.camera.fixed.arm_park)
    frame, seg = cam.render(
        world.client,
        cam.tripod_pose(config.camera.fixed),
        config.camera,
        np.random.default_rng(rng_seed),
        0,
        "fixed",
        config.sim.appearance.lighting,
    )
    return frame, seg


SHAPES = {
    "box": box("t", 0.0, 0.25, 0.08, 0.05, yaw=0.3),
    "cylinder": cyl("t", 0.0, 0.25, 0.035, 0.12),
    "cup": cup("t", 0.0, 0.25, 2.4),
}


@pytest.mark.parametrize("shape", list(SHAPES))
def test_each_shape_wears_the_image_where_its_net_puts_it(shape, tmp_path):
    config = with_appearance(load_config(), target_texture=str(_two_tone(tmp_path / "two.png")))
    with SimWorld(make_scene([SHAPES[shape]]), config) as w:
        frame, seg = _shot(w, config)
        body = w.bodies["t"]
    mask = seg == body
    px = frame.rgb[mask].astype(int)
    rows = np.nonzero(mask)[0]
    red = (px[:, 0] > 2 * px[:, 1] + 20) & (px[:, 0] > 2 * px[:, 2] + 20)
    green = (px[:, 1] > 2 * px[:, 0] + 20) & (px[:, 1] > 2 * px[:, 2] + 20)
    assert mask.sum() > 500
    # every pixel of the object shows one of the image's two colours (shaded), none the flat paint
    assert (red | green).mean() > 0.97
    # the top lid and the upper sides red, the lower sides green: both there, green lower in the frame
    assert red.mean() > 0.2 and green.mean() > 0.15
    assert rows[green].mean() > rows[red].mean()
    # the lowest rows of the object are the lower half of its sides
    low = rows >= np.percentile(rows, 95)
    assert green[low].mean() > 0.8


def test_box_front_face_shows_its_part_of_the_image(tmp_path):
    """Each face its part of the image: paint only the front face's rectangle of a box's net blue
    and the box's face towards the robot (seen by the tripod) is the one that comes out blue."""
    from shelfpick.execution.uv_layout import box_net

    a, b, h = 0.08, 0.05, 0.15
    net = box_net(a, b, h)
    shape = (int(net.height * 400), int(net.width * 400))
    img = np.full((*shape, 3), 200, dtype=np.uint8)
    r0, r1, c0, c1 = net.pixels(net.faces["front"], shape)
    img[r0:r1, c0:c1] = (0, 0, 220)
    Image.fromarray(img).save(tmp_path / "front.png")
    config = with_appearance(load_config(), target_texture=str(tmp_path / "front.png"))
    with SimWorld(make_scene([box("t", 0.0, 0.25, a, b)]), config) as w:
        frame, seg = _shot(w, config)
        mask = seg == w.bodies["t"]
    px = frame.rgb[mask].astype(int)
    blue = (px[:, 2] > 2 * px[:, 0] + 20) & (px[:, 2] > 2 * px[:, 1] + 20)
    grey = np.abs(px[:, 0] - px[:, 2]) < 10
    assert blue.mean() > 0.2 and grey.mean() > 0.2  # the front face blue, the top and side grey
    assert (blue | grey).mean() > 0.97


def _small_scene():
    return make_scene([box("t", 0.0, 0.3, 0.08, 0.05), cyl("c", -0.15, 0.25, 0.03, 0.12), cup("u", 0.15, 0.2, 0.5)])


def test_flat_world_is_untouched_by_the_appearance_section(tmp_path):
    """Flat mode renders the primitive shapes in their palette colours, without textures, and
    ignores the appearance seed and every print setting: the frames of before."""
    base = load_config()
    assert base.sim.appearance.mode == "flat" and not base.sim.appearance.printed
    other = base.sim.appearance.print.model_copy(update={"keep_main_colour": False, "pixels_per_m": 99.0})
    changed = base.model_copy(
        update={
            "sim": base.sim.model_copy(update={"appearance": base.sim.appearance.model_copy(update={"print": other})})
        }
    )
    with SimWorld(_small_scene(), base) as w:
        ref, ref_seg = _shot(w, base)
        shapes = {oid: pb.getVisualShapeData(b, physicsClientId=w.client) for oid, b in w.bodies.items()}
        assert w.textures == {}
    assert shapes["t"][0][2] == pb.GEOM_BOX
    assert shapes["c"][0][2] == pb.GEOM_CYLINDER
    assert [s[2] for s in shapes["u"]] == [pb.GEOM_CYLINDER, pb.GEOM_BOX]
    assert tuple(shapes["t"][0][7][:3]) == pytest.approx(base.sim.objects.target_color)
    with SimWorld(_small_scene(), changed, appearance_seed=7) as w:
        again, again_seg = _shot(w, changed)
    assert np.array_equal(ref.rgb, again.rgb)
    assert np.array_equal(ref.depth_mm, again.depth_mm)
    assert np.array_equal(ref_seg, again_seg)


def test_printed_dress_is_deterministic_per_seed_and_changes_with_it(tmp_path, monkeypatch):
    config = with_appearance(load_config(), mode="printed")
    scene = _small_scene()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    with SimWorld(scene, config, appearance_seed=3) as w:
        a, _ = _shot(w, config)
        tex_a = dict(w.textures)
        (folder,) = tmp_path.glob("shelfpick-appearance-*")
        assert {p.suffix for p in folder.iterdir()} == {".obj", ".png"}
    assert not folder.exists()  # the meshes and textures go with the world
    with SimWorld(scene, config, appearance_seed=3) as w:
        b, _ = _shot(w, config)
        tex_b = dict(w.textures)
    with SimWorld(scene, config, appearance_seed=4) as w:
        tex_c = dict(w.textures)
    assert set(tex_a) == {"t", "c", "u"}
    assert all(np.array_equal(tex_a[k], tex_b[k]) for k in tex_a)
    assert np.array_equal(a.rgb, b.rgb)
    assert any(not np.array_equal(tex_a[k], tex_c[k]) for k in tex_a)
    # several colours per object
    assert all(len(np.unique(t.reshape(-1, 3), axis=0)) >= 3 for t in tex_a.values())


def test_keep_main_colour_keeps_the_palette_colour_dominant():
    config = with_appearance(load_config(), mode="printed")
    scene = _small_scene()
    from shelfpick.execution.appearance import main_colour

    with SimWorld(scene, config, appearance_seed=1) as w:
        for o in scene.objects:
            tex = w.textures[o.id].reshape(-1, 3).astype(int)
            want = np.rint(np.array(main_colour(o, scene, config.sim.objects)) * 255).astype(int)
            share = float((np.abs(tex - want).max(axis=1) <= 1).mean())
            assert share >= config.sim.appearance.print.main_share.lo * 0.9


def _images(folder: Path, colours) -> list[Path]:
    folder.mkdir()
    out = []
    for i, c in enumerate(colours):
        p = folder / f"im{i}.png"
        Image.fromarray(np.full((8, 8, 3), c, dtype=np.uint8)).save(p)
        out.append(p)
    return out


def test_target_image_is_worn_by_no_other_object(tmp_path):
    scene = make_scene([box("t", 0.0, 0.3, 0.08, 0.05), *(cyl(f"o{i}", -0.3 + 0.1 * i, 0.1) for i in range(5))])
    target = tmp_path / "target.png"
    Image.fromarray(np.full((8, 8, 3), (10, 20, 30), dtype=np.uint8)).save(target)
    folder = tmp_path / "tex"
    _images(folder, [(10, 20, 30), (200, 0, 0), (0, 200, 0)])  # the first: the target's picture again
    config = with_appearance(load_config(), textures=str(folder), target_texture=str(target))
    for seed in range(5):
        worn = object_images(scene, config, seed)
        assert worn["t"] is not None and worn["t"][0, 0].tolist() == [10, 20, 30]
        others = [worn[o.id] for o in scene.objects if o.id != "t"]
        assert all(im is not None and im[0, 0].tolist() != [10, 20, 30] for im in others)
    # without a target texture the target draws one from the folder, and the others never wear it;
    # fewer images than objects: the others reuse them
    config = with_appearance(load_config(), textures=str(folder))
    for seed in range(5):
        worn = object_images(scene, config, seed)
        t = worn["t"]
        assert t is not None
        assert all(not np.array_equal(worn[o.id], t) for o in scene.objects if o.id != "t")


def test_scene_shot_hands_back_the_worn_images(tmp_path):
    from shelfpick.execution.recording import record_scene

    config = with_appearance(load_config(), target_texture=str(_two_tone(tmp_path / "two.png")))
    shot = record_scene(make_scene([SHAPES["box"]]), config, ["fixed"], seed=2)
    assert shot.textures["t"].shape == (48, 64, 3)
    assert shot.textures["t"][0, 0].tolist() == list(RED)


def test_random_lighting_changes_frames_deterministically():
    base = load_config()
    lit = with_appearance(base, lighting="random")
    with SimWorld(_small_scene(), lit) as w:
        a, seg_a = _shot(w, lit, 5)
        b, _ = _shot(w, lit, 5)
        c, seg_c = _shot(w, lit, 6)
        fixed, seg_f = _shot(w, base, 5)
    assert np.array_equal(a.rgb, b.rgb)
    assert not np.array_equal(a.rgb, c.rgb)
    assert not np.array_equal(a.rgb, fixed.rgb)
    assert np.array_equal(seg_a, seg_c) and np.array_equal(seg_a, seg_f)  # light changes colour, not geometry


# -- the command line ---------------------------------------------------------------------------


def run(*args):
    return CliRunner().invoke(cli, list(map(str, args)), catch_exceptions=False)


@pytest.fixture()
def scene_file(tmp_path):
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(scene_to_dict(make_scene([SHAPES["box"], cyl("c", -0.15, 0.25, 0.03, 0.12)]))))
    return path


def _bad_inputs(tmp_path: Path) -> list[tuple[list[str], Path, str]]:
    empty = tmp_path / "empty"
    empty.mkdir()
    junk = tmp_path / "junk"
    _images(junk, [(1, 2, 3)])
    (junk / "notes.txt").write_text("not an image")
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "cut.png").write_bytes(b"\x89PNG\r\n\x1a\n not really")
    gif = tmp_path / "anim.gif"
    Image.fromarray(np.zeros((4, 4, 3), dtype=np.uint8)).save(gif)
    return [
        (["--textures", tmp_path / "missing"], tmp_path / "missing", "no such textures folder"),
        (["--textures", empty], empty, "holds no image"),
        (["--textures", junk], junk / "notes.txt", "not an image"),
        (["--textures", broken], broken / "cut.png", "not a readable PNG or JPEG"),
        (["--textures", gif], gif, "not a folder"),
        (["--target-texture", tmp_path / "gone.png"], tmp_path / "gone.png", "no such target texture"),
        (["--target-texture", gif], gif, "not a PNG or JPEG"),
    ]


@pytest.mark.parametrize("case", range(7))
def test_bad_image_options_exit_2_naming_the_path(case, tmp_path, scene_file):
    args, path, words = _bad_inputs(tmp_path)[case]
    out = tmp_path / "bag"
    res = run("record", scene_file, "--out", out, *args)
    assert res.exit_code == 2
    assert str(path) in res.output and words in res.output
    assert not out.exists()


@pytest.mark.parametrize(
    "command",
    [
        ["sim", "SCENE"],
        ["retrieve", "SCENE"],
        ["eval", "--n", "5", "--instances", "1"],
        ["bench", "perception", "--n", "5", "--instances", "1"],
    ],
)
def test_every_command_with_appearance_options_refuses_a_missing_folder(command, tmp_path, scene_file):
    args = [str(scene_file) if a == "SCENE" else a for a in command]
    if command[0] in ("eval", "bench"):
        args += ["--out", str(tmp_path / "o")]
    res = run(*args, "--textures", tmp_path / "missing")
    assert res.exit_code == 2
    assert f"{tmp_path / 'missing'}: no such textures folder" in res.output


def test_record_writes_the_target_photo_beside_the_bag(tmp_path, scene_file):
    out = tmp_path / "shot"
    res = run("record", scene_file, "--out", out, "--appearance", "printed", "--seed", "3")
    assert res.exit_code == 0, res.output
    photo = tmp_path / "shot.target.png"
    assert photo.is_file()
    config = with_appearance(load_config(), mode="printed")
    from shelfpick.scene_io import load_scene

    worn = SimWorld(load_scene(scene_file), config, appearance_seed=3)
    try:
        assert np.array_equal(np.asarray(Image.open(photo).convert("RGB")), worn.textures["t"])
    finally:
        worn.close()
    # an existing photo is refused without --force, before anything is written, like the bag
    (tmp_path / "other.target.png").write_bytes(b"mine")
    res = run("record", scene_file, "--out", tmp_path / "other", "--appearance", "printed")
    assert res.exit_code == 2 and "other.target.png: already exists" in res.output
    assert not (tmp_path / "other").exists()
    flat = tmp_path / "flat"
    assert run("record", scene_file, "--out", flat).exit_code == 0
    assert not (tmp_path / "flat.target.png").exists()
