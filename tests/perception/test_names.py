"""Class names: metadata, names files, aliases."""

from __future__ import annotations

import json

import pytest

from artmap.errors import ConfigError
from artmap.perception.errors import PerceptionError
from artmap.perception.names import (
    COCO80_NAMES,
    DEFAULT_ALIASES,
    apply_aliases,
    default_names,
    load_names_file,
    parse_names_metadata,
    resolve_aliases,
    resolve_names,
)


def test_coco80_constant() -> None:
    assert len(COCO80_NAMES) == 80 == len(set(COCO80_NAMES))
    assert COCO80_NAMES[0] == "person" and COCO80_NAMES[58] == "potted plant"
    assert COCO80_NAMES[62] == "tv" and COCO80_NAMES[79] == "toothbrush"


def test_parse_ultralytics_metadata() -> None:
    assert parse_names_metadata("{0: 'person', 1: 'bicycle'}") == ("person", "bicycle")
    assert parse_names_metadata("{1: 'b', 0: 'a'}") == ("a", "b")
    assert parse_names_metadata("['a', 'b']") == ("a", "b")
    assert parse_names_metadata('{"0": "a", "1": "b"}') == ("a", "b")


@pytest.mark.parametrize(
    "text",
    [
        "__import__('os').system('echo pwned')",  # never evaluated
        "{0: 'a', 2: 'c'}",  # gap
        "{0: 3}",
        "42",
        "{",
    ],
)
def test_bad_metadata(text: str) -> None:
    with pytest.raises(PerceptionError, match="model metadata"):
        parse_names_metadata(text)


def test_names_files(tmp_path) -> None:
    txt = tmp_path / "coco.names"
    txt.write_text("# my classes\nchair\n\npotted plant\n  tv  \n")
    assert load_names_file(txt) == ("chair", "potted plant", "tv")
    yml = tmp_path / "names.yml"
    yml.write_text("- chair\n- tv\n")
    assert load_names_file(yml) == ("chair", "tv")
    data = tmp_path / "data.yaml"
    data.write_text("path: x\nnames:\n  0: chair\n  1: tv\n")
    assert load_names_file(data) == ("chair", "tv")
    js = tmp_path / "names.json"
    js.write_text(json.dumps({"1": "tv", "0": "chair"}))
    assert load_names_file(js) == ("chair", "tv")


def test_names_file_errors_name_the_file(tmp_path) -> None:
    with pytest.raises(PerceptionError, match=r"missing\.txt: names file not found"):
        load_names_file(tmp_path / "missing.txt")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(PerceptionError, match=r"bad\.json: invalid JSON"):
        load_names_file(bad)
    empty = tmp_path / "empty.txt"
    empty.write_text("\n")
    with pytest.raises(PerceptionError, match=r"empty\.txt: no class names"):
        load_names_file(empty)


def test_resolve_names_option() -> None:
    assert resolve_names(None) is None
    assert resolve_names(["a", "b"]) == ("a", "b")
    assert resolve_names({0: "a", 1: "b"}) == ("a", "b")
    with pytest.raises(ConfigError):
        resolve_names([1, 2])  # type: ignore[list-item]


def test_aliases(tmp_path) -> None:
    assert DEFAULT_ALIASES["potted plant"] == "plant" and DEFAULT_ALIASES["tv"] == "monitor"
    assert resolve_aliases(None) == dict(DEFAULT_ALIASES)
    assert resolve_aliases({}) == {}
    assert apply_aliases(["tv", "chair"], resolve_aliases(None)) == ("monitor", "chair")
    path = tmp_path / "aliases.yaml"
    path.write_text("chair: seat\n")
    assert resolve_aliases(path) == {"chair": "seat"}
    with pytest.raises(ConfigError, match="aliases"):
        resolve_aliases({"chair": ""})
    with pytest.raises(PerceptionError, match="alias file not found"):
        resolve_aliases(tmp_path / "none.yaml")


def test_default_names() -> None:
    assert default_names(80) == COCO80_NAMES
    assert default_names(2) == ("class0", "class1")
