"""Editing a map keeps its environment and provenance (schema 2); a schema-1 map stays unknown."""

from __future__ import annotations

from pathlib import Path

from artmap.core.artifact_map import Environment, Provenance
from artmap.editing import MapEditor
from artmap.io.map_store import MapFile
from artmap.io.map_yaml import load_map, save_map
from tests.ui._fixtures import write_artifacts


def test_edits_keep_environment_and_provenance(tmp_path: Path) -> None:
    path = write_artifacts(tmp_path)  # a schema-1 file
    m = load_map(path)
    save_map(m.stamped(Environment("lab", "c" * 64), ("r1", "s1")), path)
    ed = MapEditor(MapFile(path))
    ed.relabel(2, "tree")
    ed.delete(1, by="op", reason="wrong")
    saved = load_map(path)
    assert saved.environment == Environment("lab", "c" * 64)
    assert saved.provenance == {2: (Provenance("r1", "s1", 8),), 3: (Provenance("r1", "s1", 20),)}
    ed.restore(1)
    assert load_map(path).provenance[1] == (Provenance("r1", "s1", 12),)


def test_editing_a_schema_1_map_writes_schema_2_unknown(tmp_path: Path) -> None:
    path = write_artifacts(tmp_path)
    MapEditor(MapFile(path)).relabel(2, "tree")
    saved = load_map(path)
    assert saved.schema_version == 2 and saved.environment is None and saved.provenance == {}
