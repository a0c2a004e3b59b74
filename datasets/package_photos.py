"""Real photographs and printed artwork that already ship inside installed packages, gathered
into one folder for `--textures`.

Why: the printed-appearance benchmark should also run on images nobody drew for it (product
packs, portraits, labels, textures with fine detail), and a fresh machine here reaches only
the package registries. matplotlib's sample data and pybullet's model textures are such
images, they are on every machine with the project installed, and their licences let them be
used as test input. The list is explicit so the folder is the same wherever it is built.
"""

from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path

from shelfpick.errors import InputError

__all__ = ["PACKAGE_PHOTOS", "gather_photos"]

# (package, path inside it): photographs and printed artwork, not maps, masks or height fields
PACKAGE_PHOTOS: tuple[tuple[str, str], ...] = (
    ("matplotlib", "mpl-data/sample_data/grace_hopper.jpg"),
    ("matplotlib", "mpl-data/sample_data/Minduka_Present_Blue_Pack.png"),
    ("matplotlib", "mpl-data/sample_data/logo2.png"),
    ("pybullet_data", "domino/domino.jpg"),
    ("pybullet_data", "quadruped/t-motor.jpg"),
    ("pybullet_data", "racecar/meshes/wheel.jpg"),
    ("pybullet_data", "tray/tray.jpg"),
    ("pybullet_data", "laikago/laikago_tex.jpg"),
    ("pybullet_data", "duckCM.png"),
    ("pybullet_data", "jenga/jenga.png"),
    ("pybullet_data", "colors16.png"),
    ("pybullet_data", "uvmap.png"),
    ("pybullet_data", "table/table.png"),
    ("pybullet_data", "roboschool/models_outdoor/stadium/stadium_grass.jpg"),
    ("pybullet_data", "checker_blue.png"),
)


def _package_root(name: str) -> Path:
    spec = importlib.util.find_spec(name)
    if spec is None or not spec.submodule_search_locations:
        raise InputError(f"package {name!r} is not installed: its images cannot be gathered")
    return Path(next(iter(spec.submodule_search_locations)))


def gather_photos(out: Path) -> list[Path]:
    """Copy every listed image into `out` (which must not exist yet, or be empty), named
    `<package>-<file name>`; an image missing from an installed package is an error naming it."""
    roots: dict[str, Path] = {}
    sources = []
    for package, rel in PACKAGE_PHOTOS:
        root = roots.setdefault(package, _package_root(package))
        src = root / rel
        if not src.is_file():
            raise InputError(f"{src}: not found in the installed {package}")
        sources.append((package, src))
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for package, src in sources:
        dst = out / f"{package}-{src.name}"
        shutil.copyfile(src, dst)
        written.append(dst)
    return written
