"""The learned detector: generate → train → load → detect on tiny data, the shipped weights on a
rendered frame, and the ways its inputs can be wrong."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from shelfpick.cli.common import with_detector
from shelfpick.cli.main import cli
from shelfpick.config import load_config
from shelfpick.errors import InputError
from shelfpick.perception.detectors import DETECTORS

TINY = {
    "detector": {
        "net": {"width": 4, "levels": 2},
        "train": {"batch": 2, "val_fraction": 0.5, "threads": 1},
        "data": {"n_objects": [3, 4]},
    }
}


def _invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """(dataset folder, weights, config file) of a tiny model trained on 4 frames for one epoch."""
    root = tmp_path_factory.mktemp("detector")
    cfg = root / "tiny.yaml"
    cfg.write_text(yaml.safe_dump(TINY))
    data, weights = root / "data", root / "tiny.pt"
    r = _invoke("dataset", "generate", "--frames", 4, "--out", data, "--seed", 3, "--config", cfg)
    assert r.exit_code == 0, r.output
    r = _invoke("train", "detector", "--data", data, "--out", weights, "--epochs", 1, "--config", cfg)
    assert r.exit_code == 0, r.output
    return data, weights, cfg


def test_generated_folder_holds_frames_and_labels(tiny):
    data, _, _ = tiny
    assert len(list(data.glob("*.npz"))) == 4 and len(list(data.glob("0*.json"))) == 4
    assert (data / "dataset.json").is_file()


def test_training_prints_the_validation_table_and_writes_loadable_weights(tiny):
    from shelfpick.perception.detector_net import load_detector

    _, weights, _ = tiny
    loaded = load_detector(weights)
    assert loaded.meta["epochs"] == 1 and loaded.meta["val_frames"] == 2
    assert loaded.settings["input"]["stride"] >= 1
    assert "precision" in str(loaded.meta["validation"])


@pytest.mark.parametrize("detector", ["learned", "hybrid"])
def test_tiny_weights_detect_into_the_shapes_fuse_and_assemble_take(tiny, detector):
    from shelfpick.datasets.detector_data import dataset_frames, read_frame
    from shelfpick.perception.fuse import fuse_views
    from shelfpick.perception.perceive import detect

    data, weights, cfg = tiny
    config = with_detector(load_config(cfg), detector)
    config = config.model_copy(update={"detector": config.detector.model_copy(update={"weights": str(weights)})})
    frames = [read_frame(f).frame() for f in dataset_frames(data)[:2]]
    views = [detect(f, config, view=i) for i, f in enumerate(frames)]
    for v in views:
        assert len(v.detections) == len(v.objects)
        for det, obj in zip(v.detections, v.objects):
            assert det.fit.shape in ("box", "cylinder", "cup") and obj.shape == det.fit.shape
            assert det.instance.pixels.shape[1] == 2
    fuse_views(views, config.perception.fuse)


def test_the_registry_is_the_configs_and_the_clis_choice():
    assert DETECTORS == ("geometric", "learned", "hybrid")
    assert load_config().perception.detector in DETECTORS
    r = _invoke("perceive", "--help")
    assert all(d in r.output for d in DETECTORS)


def test_shipped_weights_load_and_detect_on_a_rendered_frame():
    from shelfpick.datasets.generator import generate_scene
    from shelfpick.execution.recording import record_scene
    from shelfpick.perception.detector_net import default_weights_path, load_detector
    from shelfpick.perception.perceive import detect

    assert default_weights_path().stat().st_size < 5_000_000
    load_detector(None)
    config = with_detector(load_config(), "learned")
    scene = generate_scene(5, 7, config)
    shot = record_scene(scene, config, ["fixed"], 7, visibility=True)
    seen = detect(shot.recording.frames[0], config)
    visible = [o for o in scene.objects if shot.visible[o.id] >= 0.5]
    found = [o for o in visible if any(math.hypot(d.x - o.x, d.y - o.y) < 0.02 for d in seen.objects)]
    assert len(found) >= 0.6 * len(visible)


def test_a_frame_of_a_camera_the_network_never_saw_is_perceived_geometrically():
    import dataclasses

    from shelfpick.datasets.generator import generate_scene
    from shelfpick.execution.recording import record_scene
    from shelfpick.perception.perceive import detect

    config = load_config()
    scene = generate_scene(5, 7, config)
    frame = record_scene(scene, config, ["fixed"], 7).recording.frames[0]
    wrist = dataclasses.replace(frame, camera="wrist")  # the same pixels, said to come from the wrist
    geometric = detect(wrist, with_detector(config, "geometric")).objects
    for name in ("learned", "hybrid"):
        assert detect(wrist, with_detector(config, name)).objects == geometric
    # from the tripod the network is used: its amodal boxes are not the fits
    assert detect(frame, with_detector(config, "learned")).objects != geometric


def test_missing_and_damaged_weights_are_input_errors_naming_the_file(tmp_path):
    from shelfpick.perception.detector_net import load_detector

    with pytest.raises(InputError, match="no such detector weights file") as e:
        load_detector(tmp_path / "none.pt")
    assert "none.pt" in str(e.value)
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a torch file" * 10)
    with pytest.raises(InputError, match="not a readable detector weights file") as e:
        load_detector(bad)
    assert "bad.pt" in str(e.value)


def test_empty_data_folder_is_refused_by_name_with_exit_2(tmp_path):
    from shelfpick.datasets.detector_data import dataset_frames

    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(InputError, match="holds no frames"):
        dataset_frames(empty)
    r = CliRunner().invoke(cli, ["train", "detector", "--data", str(empty), "--out", str(tmp_path / "w.pt")])
    assert r.exit_code == 2 and str(empty) in r.output and not (tmp_path / "w.pt").exists()


def test_damaged_frame_is_named(tmp_path):
    from shelfpick.datasets.detector_data import read_frame

    (tmp_path / "000000.npz").write_bytes(b"junk")
    (tmp_path / "000000.json").write_text("{}")
    with pytest.raises(InputError, match="000000.npz"):
        read_frame(tmp_path / "000000.npz")


def test_outputs_are_checked_before_work(tmp_path, tiny):
    data, weights, _ = tiny
    out = tmp_path / "exists"
    out.mkdir()
    r = CliRunner().invoke(cli, ["dataset", "generate", "--frames", "1", "--out", str(out)])
    assert r.exit_code == 2 and "--force" in r.output
    r = CliRunner().invoke(cli, ["train", "detector", "--data", str(data), "--out", str(weights)])
    assert r.exit_code == 2 and "--force" in r.output
    r = CliRunner().invoke(cli, ["train", "detector", "--data", str(data), "--out", str(tmp_path / "w.bin")])
    assert r.exit_code == 2


def test_detecting_with_missing_weights_is_an_input_error_naming_them(tmp_path):
    from shelfpick.datasets.detector_data import labelled_scene_frames

    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({"detector": {"weights": str(tmp_path / "gone.pt")}}))
    config = load_config(cfg)
    frame = labelled_scene_frames(0, 0, config)[0].frame()
    from shelfpick.perception.perceive import detect

    with pytest.raises(InputError, match="gone.pt"):
        detect(frame, with_detector(config, "learned"))
    assert np.isfinite(frame.world_from_camera).all() and Path(cfg).is_file()


def test_an_instances_colour_is_its_ground_not_the_mean_of_its_print():
    from shelfpick.perception.detector_infer import dominant_colour

    ground, label, marks = [240, 115, 25], [250, 250, 245], [20, 20, 30]
    rgb = np.array([ground] * 55 + [label] * 25 + [marks] * 20, np.uint8)
    assert np.allclose(dominant_colour(rgb, 0.03), np.array(ground) / 255.0)
    shaded = np.array([[200, 100, 50], [100, 50, 25], [160, 80, 40]], np.uint8)  # one hue, three brightnesses
    assert np.allclose(dominant_colour(shaded, 0.03), shaded.mean(0) / 255.0)


def test_the_networks_class_hints_to_the_fits_by_hand():
    from shelfpick.perception.detector_infer import fit_hints

    dc = load_config().detector.decode
    sure, low = dc.class_confidence, dc.handle_min_cup
    assert fit_hints([sure, 0.5 * (1 - sure), 0.5 * (1 - sure)], dc) == ("box", low <= 0.5 * (1 - sure))
    assert fit_hints([0.02, 0.97, 0.01], dc) == ("round", False)  # a can: a handle found is a neighbour's
    assert fit_hints([0.05, 0.45, 0.5], dc) == ("round", True)
    # unsure of the family: the residuals decide, and a handle is believed from handle_min_cup on
    assert fit_hints([0.5, 0.5 - low, low], dc) == (None, True)
    assert fit_hints([0.78, 0.21, 0.01], dc) == (None, False)
