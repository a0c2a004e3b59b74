"""Every file or folder a command writes: checked before any work starts, written atomically.

The rules, the same for every command:

- An output path is checked first (`check_output`): its kind's extension, a writable place,
  not one of the command's inputs (nor a folder holding one, nor a path inside an input
  folder), and an existing output is replaced only with `--force`. Missing parent folders
  are created (when the output is written, not when it is checked).
- A file is written under a temporary name beside it, keeping its real extension so that
  matplotlib, PIL or a bag writer picks the format from it, and renamed into place only once
  complete (`staged`, `atomic_write_text`, `atomic_write_bytes`).
- A folder of results (`run`, `demo`, `bench`) is built whole in a staging folder beside the
  destination and renamed into place; an old folder is moved aside first and deleted only
  after the new one is in place, so a failure leaves the old result untouched.

Errors are `InputError`s (exit status 2) whose message names the path once.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from shelfpick.errors import InputError

__all__ = [
    "KINDS",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_distinct",
    "check_output",
    "staged",
    "staged_folder",
]

PathLike = str | os.PathLike[str]

# What each kind of output may be called. A folder kind (`FOLDER_KINDS`) has no extension rule.
KINDS: dict[str, tuple[str, ...]] = {
    "scene": (".json",),
    "cell": (".yaml", ".yml"),
    "figure": (".png", ".pdf", ".svg"),
    "animation": (".gif",),
    "markdown": (".md",),
    "bag-ros1": (".bag",),
    "weights": (".pt",),
    "reach map": (".npz",),
    "bag-ros2": (),
    "folder": (),
}
FOLDER_KINDS = frozenset({"bag-ros2", "folder"})
# A ROS2 bag is a directory; a name ending in a bag file's suffix would be read as that file.
_NOT_A_FOLDER_NAME = (".bag", ".db3", ".mcap")


def bag_kind(fmt: str) -> str:
    """The output kind of a bag written in `fmt` (one of `BAG_FORMATS`)."""
    from shelfpick.datasets.bag_formats import BAG_FORMATS

    return "bag-ros1" if BAG_FORMATS[fmt].ros1 else "bag-ros2"


def _same(a: PathLike, b: PathLike) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def _check_extension(path: Path, kinds: tuple[str, ...]) -> None:
    if any(k in FOLDER_KINDS for k in kinds):
        if "bag-ros2" in kinds and path.suffix.lower() in _NOT_A_FOLDER_NAME:
            raise InputError(f"a ROS2 bag is a folder; its name must not end in {path.suffix}", str(path))
        return
    allowed = tuple(s for k in kinds for s in KINDS[k])
    if path.suffix.lower() not in allowed:
        got = f"extension {path.suffix!r}" if path.suffix else "no extension"
        raise InputError(f"{got}; expected {', '.join(allowed)}", str(path))


def _check_not_an_input(path: Path, inputs: Iterable[PathLike | None]) -> None:
    out = path.resolve()
    for given in inputs:
        if given is None or not str(given):
            continue
        inp = Path(given)
        if not os.path.lexists(inp):
            continue
        real = inp.resolve()
        if out == real or _same(path, inp):
            also = "" if str(given) == str(path) else f" ({given})"
            raise InputError(f"is also an input{also}; refusing to overwrite it", str(path))
        if out in real.parents or (path.is_dir() and any(_same(path, p) for p in real.parents)):
            inside = real.relative_to(out) if out in real.parents else Path(given).name
            raise InputError(f"holds the input {inside}; refusing to replace it", str(path))
        if real.is_dir() and (real in out.parents or any(_same(inp, p) for p in out.parents if p.exists())):
            raise InputError("is inside an input (a bag or folder read); write it elsewhere", str(path))


def _existing_ancestor(path: Path) -> Path:
    for parent in path.absolute().parents:
        if os.path.lexists(parent):
            return parent
    return Path(os.sep)


def _check_writable(path: Path) -> None:
    """The nearest existing folder above `path` must be a folder we can create files in. Tried
    for real (a hidden file made and removed): permission bits lie to root and on /proc."""
    place = _existing_ancestor(path)
    if not place.is_dir():
        raise InputError(f"cannot write here: {place} is not a folder", str(path))
    try:
        fd, probe = tempfile.mkstemp(prefix=".shelfpick-probe-", dir=place)
    except OSError as exc:
        raise InputError(f"cannot write in {place}: {exc.strerror or exc}", str(path)) from None
    os.close(fd)
    os.unlink(probe)


def check_output(
    path: PathLike, *, inputs: Iterable[PathLike | None] = (), force: bool = False, kinds: str | Iterable[str]
) -> Path:
    """Validate an output path before any work starts; the path, or an `InputError` naming it.

    `kinds`: one or more of `KINDS` (the extension must be one of theirs; a folder kind takes a
    folder). `inputs`: what the command reads (None skipped), which the output may not overwrite. An existing
    output is refused unless `force`; a file where a folder is wanted (or the reverse) always."""
    kinds = (kinds,) if isinstance(kinds, str) else tuple(kinds)
    unknown = [k for k in kinds if k not in KINDS]
    if unknown or not kinds:
        raise ValueError(f"unknown output kind(s) {unknown}; expected some of {list(KINDS)}")
    p = Path(path)
    if not str(path) or p.name in ("", ".", ".."):
        raise InputError("not a file or folder name", str(path))
    _check_not_an_input(p, inputs)
    _check_extension(p, kinds)
    folder = all(k in FOLDER_KINDS for k in kinds)
    if os.path.lexists(p):
        if folder and not p.is_dir():
            raise InputError("exists and is not a folder", str(p))
        if not folder and p.is_dir():
            raise InputError("is a folder; expected a file", str(p))
        if not force:
            raise InputError("already exists (give --force to replace it)", str(p))
    _check_writable(p)
    return p


def check_distinct(*paths: PathLike | None) -> None:
    """Two outputs of one command may not be the same path."""
    seen: dict[Path, PathLike] = {}
    for given in paths:
        if given is None:
            continue
        real = Path(given).resolve()
        if real in seen:
            raise InputError(f"given twice as an output (also as {seen[real]})", str(given))
        seen[real] = given


def _swap_in(new: Path, path: Path, aside: Path) -> None:
    """Put `new` at `path`. A file replaces in one rename; an existing folder (or a file where
    a folder goes) is moved aside first, restored if the rename fails, deleted by the caller."""
    if not os.path.lexists(path) or (not new.is_dir() and not path.is_dir()):
        os.replace(new, path)
        return
    os.rename(path, aside)
    try:
        os.rename(new, path)
    except BaseException:
        os.rename(aside, path)
        raise


@contextmanager
def staged(path: PathLike) -> Iterator[Path]:
    """A path to write `path` at (file or folder): the same name inside a hidden staging folder
    beside it, so the extension (and a ROS2 bag's inner file names) stay right. Renamed onto
    `path` when the block completes; on any exception `path` is left as it was and the staging
    folder is removed. Missing parent folders are created."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmpdir = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    except OSError as exc:
        raise InputError(f"cannot write: {exc.strerror or exc}", str(path)) from None
    try:
        new = tmpdir / path.name
        yield new
        if not os.path.lexists(new):
            raise RuntimeError(f"{path}: the writer left nothing at {new}")
        try:
            _swap_in(new, path, tmpdir / f".old-{path.name}")
        except OSError as exc:
            raise InputError(f"cannot write: {exc.strerror or exc}", str(path)) from None
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)


@contextmanager
def staged_folder(path: PathLike) -> Iterator[Path]:
    """`staged` for a folder of results: yields the fresh (created, empty) staging folder."""
    with staged(path) as new:
        new.mkdir()
        yield new


def atomic_write_bytes(path: PathLike, data: bytes) -> Path:
    with staged(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(path: PathLike, text: str) -> Path:
    with staged(path) as tmp:
        tmp.write_text(text)
    return Path(path)
