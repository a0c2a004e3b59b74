"""`shelfpick dataset photos`: the images installed packages ship, gathered for --textures."""

from __future__ import annotations

import cv2
from click.testing import CliRunner

from shelfpick.cli.main import cli
from shelfpick.datasets import PACKAGE_PHOTOS


def test_every_listed_image_is_gathered_and_readable(tmp_path):
    out = tmp_path / "photos"
    r = CliRunner().invoke(cli, ["dataset", "photos", "--out", str(out)])
    assert r.exit_code == 0, r.output
    files = sorted(out.iterdir())
    assert len(files) == len(PACKAGE_PHOTOS)
    for f in files:
        image = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
        assert image is not None and image.shape[0] >= 16 and image.shape[1] >= 16, f


def test_an_existing_folder_is_kept_without_force(tmp_path):
    out = tmp_path / "photos"
    out.mkdir()
    (out / "mine.png").write_bytes(b"not mine to lose")
    r = CliRunner().invoke(cli, ["dataset", "photos", "--out", str(out)])
    assert r.exit_code == 2
    assert "--force" in r.output
    assert (out / "mine.png").read_bytes() == b"not mine to lose"
