"""Reading untrusted files within bounds: a size limit, a nesting limit, no duplicate keys.

Scene files (`scene_io`) and config files (`config`) are read through here, so that a huge,
endless (`/dev/zero`), binary or deeply nested file is a one-line reason, never a hang, a
`RecursionError` or a silently merged key. Every function raises `Refused` with a message the
caller prefixes with the file (and turns into its own error type).
"""

from __future__ import annotations

import json
import os
import re
import stat
import typing
from pathlib import Path
from typing import Any

import yaml


class Refused(Exception):
    """The file is not read: the message says why. `field` is the key path, when one applies."""

    def __init__(self, message: str, field: str = ""):
        self.field = field
        super().__init__(message)


def read_bounded(path: str | Path, max_bytes: int, setting: str, what: str = "file") -> str:
    """A regular file's UTF-8 text, reading at most `max_bytes` + 1 bytes of it; `setting`
    names the limit in messages (e.g. `io.max_scene_bytes`), `what` the file (e.g. `scene file`)."""
    try:
        info = os.stat(path)
    except OSError as exc:
        raise Refused(f"cannot read {what}: {exc.strerror}") from None
    if stat.S_ISDIR(info.st_mode):
        raise Refused("is a directory, not a file")
    if not stat.S_ISREG(info.st_mode):
        raise Refused("not a regular file (a device, pipe or socket is never read)")
    try:
        with open(path, "rb") as f:
            data = _read_at_most(f, max_bytes + 1)
    except OSError as exc:
        raise Refused(f"cannot read {what}: {exc.strerror}") from None
    if len(data) > max_bytes:
        raise Refused(f"larger than the limit of {max_bytes} bytes ({setting})")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise Refused(f"not UTF-8 text (byte {exc.start})") from None


# bytes read at a time: `read(n)` sets aside n bytes before it reads, so a limit of terabytes
# (any positive size is a valid setting) would fail for want of memory, not for the file's size
READ_CHUNK = 1 << 20


def _read_at_most(f: typing.BinaryIO, limit: int) -> bytes:
    """Up to `limit` bytes of an open binary file, in chunks."""
    parts: list[bytes] = []
    left = limit
    while left > 0:
        part = f.read(min(left, READ_CHUNK))
        if not part:
            break
        parts.append(part)
        left -= len(part)
    return b"".join(parts)


_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)
_JSON_BRACKET = re.compile(r"[\[\]{}]")


def json_depth(text: str) -> int:
    """How deep lists and objects nest in a JSON text (strings skipped), without parsing it."""
    depth = deepest = 0
    for match in _JSON_BRACKET.finditer(_JSON_STRING.sub('""', text)):
        if match.group() in "[{":
            depth += 1
            deepest = max(deepest, depth)
        else:
            depth -= 1
    return deepest


class _Pairs(dict[str, Any]):
    """A JSON object that remembers the first key it was given twice."""

    duplicate: str | None = None


def _pairs(items: list[tuple[str, Any]]) -> _Pairs:
    out = _Pairs()
    for key, value in items:
        if key in out and out.duplicate is None:
            out.duplicate = key
        out[key] = value
    return out


def _find_duplicate(value: Any, where: str) -> str | None:
    if isinstance(value, _Pairs):
        if value.duplicate is not None:
            return f"{where}.{value.duplicate}" if where else value.duplicate
        for key, item in value.items():
            found = _find_duplicate(item, f"{where}.{key}" if where else key)
            if found is not None:
                return found
    elif isinstance(value, list):
        for i, item in enumerate(value):
            found = _find_duplicate(item, f"{where}[{i}]")
            if found is not None:
                return found
    return None


def _number(text: str) -> int | float:
    # past float range an integer is read as a float (inf), which validation rejects by field;
    # Python's int() also refuses integers of more than 4300 digits with a bare ValueError
    value = float(text)
    return int(text) if abs(value) < 2**53 else value


def parse_json(text: str, max_depth: int) -> Any:
    """A JSON document nested at most `max_depth` deep, with no key repeated in an object.

    NaN and Infinity literals and numbers past float range come back as floats (nan, ±inf),
    for the schema to reject by field with "must be finite"."""
    depth = json_depth(text)
    if depth > max_depth:
        raise Refused(f"nests {depth} levels deep, more than the limit of {max_depth} (io.max_depth)")
    try:
        data = json.loads(text, parse_constant=float, parse_int=_number, object_pairs_hook=_pairs)
    except json.JSONDecodeError as exc:
        raise Refused(f"not JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from None
    except (ValueError, RecursionError) as exc:  # a depth the bracket count missed: never a traceback
        raise Refused(f"not JSON: {exc}") from None
    duplicate = _find_duplicate(data, "")
    if duplicate is not None:
        raise Refused("key given twice in one object (JSON keeps only the last)", duplicate)
    return data


class _BoundedLoader(yaml.SafeLoader):
    """SafeLoader that refuses a repeated key and nesting deeper than `max_depth`."""

    max_depth = 0
    _depth = 0

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node | None:
        self._depth += 1
        try:
            if self._depth > self.max_depth:
                mark = self.peek_event().start_mark  # type: ignore[no-untyped-call]
                raise Refused(
                    f"nests more than the limit of {self.max_depth} levels (io.max_depth) at line {mark.line + 1}"
                )
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                repeated = key in seen
            except TypeError:  # an unhashable key: SafeLoader reports it
                break
            if repeated:
                raise Refused(f"key {key!r} given twice in one mapping (line {key_node.start_mark.line + 1})", str(key))
            seen.add(key)
        return super().construct_mapping(node, deep)


def parse_yaml(text: str, max_depth: int) -> Any:
    """A YAML document nested at most `max_depth` deep, with no key repeated in a mapping."""
    loader = type("Loader", (_BoundedLoader,), {"max_depth": max_depth})
    try:
        return yaml.load(text, Loader=loader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        raise Refused(f"not valid YAML: {exc}") from None
    except RecursionError:
        raise Refused(f"nests more than the limit of {max_depth} levels (io.max_depth)") from None
