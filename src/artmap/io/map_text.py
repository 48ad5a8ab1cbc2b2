"""Fast exact text codec for the artifact lists of a map file (the bulk of a large map).

PyYAML, even with libyaml, spends most of its time per scalar in Python
(resolving and constructing each of a map's ~10 values per artifact): 100k
artifacts take tens of seconds to load or save. The artifact and tombstone
lists of a map file have a fixed layout, so this module writes them with string
formatting and reads them back with one regular expression per entry:

* :func:`dump_entries` writes exactly what ``yaml.dump`` writes for them
  (same layout, same float reprs, strings quoted by PyYAML itself, cached per
  distinct string), except that long strings are never folded over lines;
* :func:`parse_map_text` returns exactly what the safe YAML loader returns,
  or None for any text outside the layout it knows (a hand-edited file, a
  comment, other quoting, CRLF line ends): the caller then uses the YAML
  loader. Scalars it cannot prove to be plain strings go through the YAML
  loader one by one (cached), so YAML's typing rules are never re-implemented.

The header keys (``artmap_map``, ``frame_id``, ..., ``config``) are always
parsed and written by PyYAML.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Callable
from typing import Any

import yaml

_NUM = r"-?(?:[0-9]+\.[0-9]*(?:e[-+][0-9]+)?|0|[1-9][0-9]*)"  # a YAML 1.1 float or decimal int
_INT = r"-?(?:0|[1-9][0-9]*)"
_TOK = r"[^\n]*"
_ARTIFACT = re.compile(
    rf"- id: ({_INT})\n"
    rf"  class: ({_TOK})\n"
    rf"  position: \[({_NUM}), ({_NUM}), ({_NUM})\]\n"
    rf"  radius: ({_NUM})\n"
    rf"  view_angle: ({_NUM})\n"
    rf"  variance: ({_NUM})\n"
    rf"  observations: ({_INT})\n"
    rf"  first_seen: ({_INT})\n"
    rf"  last_seen: ({_INT})\n"
    r"  sensors:(?: \{\}\n|\n((?:    [^\n]*\n)+))"  # {} or one "    name: count" line each
    rf"(?:  provenance: \[((?:\[{_INT}, {_INT}\], )*\[{_INT}, {_INT}\])\]\n)?"  # schema 2
)
_TOMBSTONE = re.compile(
    rf"- id: ({_INT})\n"
    rf"  class: ({_TOK})\n"
    rf"  position: \[({_NUM}), ({_NUM}), ({_NUM})\]\n"
    rf"  radius: ({_NUM})\n"
    rf"  deleted_at: ({_TOK})\n"
    rf"  deleted_by: ({_TOK})\n"
    rf"  reason: ({_TOK})\n"
)
_INT_RE = re.compile(_INT)
_PLAIN = re.compile(r"[A-Za-z][A-Za-z0-9_]*(?: [A-Za-z0-9_]+)*")  # surely a plain string
_SPECIAL_WORDS = {"yes", "no", "true", "false", "on", "off", "null", "y", "n"}  # YAML 1.1 typed
_SENSOR_KEYS = ("camera", "lidar")


class _Unknown(Exception):
    """Text outside the known layout: the caller falls back to the YAML loader."""


# ---------------------------------------------------------------------------- writing


def _yaml_float(x: float) -> str:
    """``SafeRepresenter.represent_float`` for a finite float."""
    text = repr(x).lower()
    if "." not in text and "e" in text:
        text = text.replace("e", ".0e", 1)
    return text


def _number(x: Any) -> str:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise _Unknown
    if isinstance(x, int):
        return str(x)
    if not math.isfinite(x):
        raise _Unknown
    return _yaml_float(x)


@functools.lru_cache(maxsize=4096)
def _yaml_str(s: str, dumper: type) -> str:
    """A string as PyYAML writes it as a block-mapping value (plain, '...' or "...")."""
    text = yaml.dump({"k": s}, Dumper=dumper, allow_unicode=True, width=10**9)
    if not text.startswith("k: ") or text.count("\n") != 1:
        raise _Unknown
    return text[3:-1]


def _string(s: Any, dumper: type) -> str:
    if not isinstance(s, str):
        raise _Unknown
    return _yaml_str(s, dumper)


def _artifact_text(a: dict[str, Any], dumper: type) -> str:
    x, y, z = a["position"]
    sensors = a["sensors"]
    if not isinstance(sensors, dict) or not set(sensors) <= set(_SENSOR_KEYS):
        raise _Unknown
    counts = "".join(f"\n    {k}: {_number(v)}" for k, v in sensors.items()) or " {}"
    return _placed_text(a, dumper, x, y, z, counts) + _provenance_text(a.get("provenance"))


def _provenance_text(pairs: Any) -> str:
    """``  provenance: [[0, 21], [1, 4]]`` (schema 2), "" when the entry has none."""
    if pairs is None:
        return ""
    if not isinstance(pairs, list) or not pairs:
        raise _Unknown
    for pair in pairs:
        if not isinstance(pair, list) or len(pair) != 2 or any(type(v) is not int for v in pair):
            raise _Unknown
    return "  provenance: [" + ", ".join(f"[{i}, {n}]" for i, n in pairs) + "]\n"


def _placed_text(a: dict[str, Any], dumper: type, x: Any, y: Any, z: Any, counts: str) -> str:
    return (
        f"- id: {_number(a['id'])}\n  class: {_string(a['class'], dumper)}\n"
        f"  position: [{_number(x)}, {_number(y)}, {_number(z)}]\n"
        f"  radius: {_number(a['radius'])}\n  view_angle: {_number(a['view_angle'])}\n"
        f"  variance: {_number(a['variance'])}\n  observations: {_number(a['observations'])}\n"
        f"  first_seen: {_number(a['first_seen'])}\n  last_seen: {_number(a['last_seen'])}\n"
        f"  sensors:{counts}\n"
    )


def _tombstone_text(t: dict[str, Any], dumper: type) -> str:
    x, y, z = t["position"]
    return (
        f"- id: {_number(t['id'])}\n  class: {_string(t['class'], dumper)}\n"
        f"  position: [{_number(x)}, {_number(y)}, {_number(z)}]\n"
        f"  radius: {_number(t['radius'])}\n"
        f"  deleted_at: {_string(t['deleted_at'], dumper)}\n"
        f"  deleted_by: {_string(t['deleted_by'], dumper)}\n"
        f"  reason: {_string(t['reason'], dumper)}\n"
    )


_WRITERS: dict[str, Callable[[dict[str, Any], type], str]] = {
    "artifacts": _artifact_text,
    "tombstones": _tombstone_text,
}
_KEYS = {
    "artifacts": (
        "id", "class", "position", "radius", "view_angle", "variance", "observations",
        "first_seen", "last_seen", "sensors",
    ),
    "tombstones": ("id", "class", "position", "radius", "deleted_at", "deleted_by", "reason"),
}  # fmt: skip


#: an entry may also end with these keys (schema 2)
_OPTIONAL = {"artifacts": ("provenance",), "tombstones": ()}


def dump_entries(key: str, entries: Any, dumper: type) -> str | None:
    """``key:`` and its list as ``yaml.dump(..., Dumper=dumper)`` writes them, or None.

    None when an entry is not exactly the file schema's plain data (the caller
    then lets PyYAML write the whole map).
    """
    if not isinstance(entries, list):
        return None
    if not entries:
        return f"{key}: []\n"
    write, keys = _WRITERS[key], _KEYS[key]
    extended = keys + _OPTIONAL[key]
    try:
        parts = [f"{key}:\n"]
        for e in entries:
            if not isinstance(e, dict) or tuple(e) not in (keys, extended):
                return None
            parts.append(write(e, dumper))
    except (_Unknown, TypeError, ValueError):
        return None
    return "".join(parts)


# ---------------------------------------------------------------------------- reading


def _num(token: str) -> int | float:
    return float(token) if "." in token else int(token)


@functools.lru_cache(maxsize=4096)
def _scalar(token: str, loader: type) -> Any:
    """What the YAML loader makes of ``token`` as a block-mapping value."""
    if _PLAIN.fullmatch(token) and token.lower() not in _SPECIAL_WORDS:
        return token
    try:
        data = yaml.load("k: " + token, Loader=loader)  # a safe loader
    except yaml.YAMLError:
        raise _Unknown from None
    if not isinstance(data, dict) or list(data) != ["k"]:
        raise _Unknown
    return data["k"]


def _sensors(block: str | None) -> dict[str, int]:
    out: dict[str, int] = {}
    for line in block.splitlines() if block else ():
        k, sep, v = line[4:].partition(": ")
        if not sep or k not in _SENSOR_KEYS or not _INT_RE.fullmatch(v):
            raise _Unknown
        out[k] = int(v)
    return out


def _placed(g: tuple[str, ...], loader: type) -> dict[str, Any]:
    """The leading id, class, position and radius of an artifact or tombstone."""
    return {
        "id": int(g[0]),
        "class": _scalar(g[1], loader),
        "position": [_num(g[2]), _num(g[3]), _num(g[4])],
        "radius": _num(g[5]),
    }


def _artifact(g: tuple[str, ...], loader: type) -> dict[str, Any]:
    return {
        **_placed(g, loader),
        "view_angle": _num(g[6]),
        "variance": _num(g[7]),
        "observations": int(g[8]),
        "first_seen": int(g[9]),
        "last_seen": int(g[10]),
        "sensors": _sensors(g[11]),
        **({} if g[12] is None else {"provenance": _pairs(g[12])}),
    }


def _pairs(text: str) -> list[list[int]]:
    """``[0, 21], [1, 4]`` -> ``[[0, 21], [1, 4]]``."""
    values = [int(v) for v in _INT_RE.findall(text)]
    return [values[i : i + 2] for i in range(0, len(values), 2)]


def _tombstone(g: tuple[str, ...], loader: type) -> dict[str, Any]:
    return {
        **_placed(g, loader),
        "deleted_at": _scalar(g[6], loader),
        "deleted_by": _scalar(g[7], loader),
        "reason": _scalar(g[8], loader),
    }


_READERS = {"artifacts": (_ARTIFACT, _artifact), "tombstones": (_TOMBSTONE, _tombstone)}


def _section(
    text: str, pos: int, key: str, loader: type
) -> tuple[list[dict[str, Any]], int] | None:
    if text.startswith(f"{key}: []\n", pos):
        return [], pos + len(key) + 5
    if not text.startswith(f"{key}:\n", pos):
        return None
    pattern, build = _READERS[key]
    pos += len(key) + 2
    out = []
    while (m := pattern.match(text, pos)) is not None:
        out.append(build(m.groups(), loader))
        pos = m.end()
    return out, pos


def parse_map_text(text: str, loader: type) -> dict[str, Any] | None:
    """The safe YAML loader's result for a map file in the layout :func:`dump_entries` writes.

    Returns None for anything else (then parse the text with the YAML loader;
    it also reports the errors). The header before ``artifacts:`` is parsed
    with ``loader``.
    """
    start = text.find("\nartifacts:")
    if start < 0:
        return None
    try:
        head = yaml.load(text[: start + 1], Loader=loader)  # a safe loader
    except yaml.YAMLError:
        return None
    if not isinstance(head, dict) or "artifacts" in head or "tombstones" in head:
        return None
    try:
        arts = _section(text, start + 1, "artifacts", loader)
        if arts is None:
            return None
        head["artifacts"], pos = arts
        if pos < len(text):
            tombs = _section(text, pos, "tombstones", loader)
            if tombs is None:
                return None
            head["tombstones"], pos = tombs
    except (_Unknown, RecursionError):
        return None
    return head if pos == len(text) else None
