"""Map file schema 2 (environment, provenance) and reading schema-1 files; occupancy map ids."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from artmap.core.artifact_map import ArtifactMap, Environment, Provenance
from artmap.core.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyMap
from artmap.core.types import Artifact
from artmap.errors import MapFormatError
from artmap.io.map_yaml import dumps_map, load_map, loads_map, save_map
from artmap.io.occupancy_map import grid_sha256, occupancy_sha256, save_occupancy
from tests.ui._fixtures import ARTIFACTS_YAML as V1  # a schema-1 file


def two_artifacts() -> ArtifactMap:
    arts = [
        Artifact(i, "chair", np.array([i, 0.5, 0.25]), 0.3, 0.1, 0.01, 5 * i, 1, 2, True, {"camera": 5 * i})
        for i in (1, 2)
    ]  # fmt: skip
    return ArtifactMap(
        tuple(arts),
        environment=Environment("lab", "0" * 63 + "1"),
        provenance={1: (Provenance("r1", "2026-12-23T20:00:00Z", 5),), 2: (Provenance("r1", "s", 4), Provenance("r2", "s", 6))},
    )  # fmt: skip


def test_schema_1_loads_with_unknown_environment_and_no_provenance(tmp_path: Path) -> None:
    p = tmp_path / "old.yaml"
    p.write_text(V1)
    m = load_map(p)
    assert m.schema_version == 1 and m.environment is None and m.provenance == {}
    assert m.artifacts[0].observations == 12 and len(m.tombstones) == 1
    text = save_map(m, tmp_path / "new.yaml").read_text()
    assert "artmap_map: 2\n" in text and "environment: null\n" in text and "sources: []\n" in text
    again = load_map(tmp_path / "new.yaml")
    assert again.schema_version == 2 and again.environment is None and again.provenance == {}


def test_schema_2_round_trip_keeps_identity() -> None:
    m = two_artifacts()
    text = dumps_map(m)
    # sources sorted: 0 (r1, 2026-...), 1 (r1, s), 2 (r2, s)
    assert "  provenance: [[0, 5]]\n" in text and "  provenance: [[1, 4], [2, 6]]\n" in text
    back = loads_map(text)
    assert back.environment == m.environment and back.provenance == m.provenance
    assert dumps_map(back) == text


def test_fast_codec_and_yaml_loader_agree() -> None:
    text = dumps_map(two_artifacts())
    by_hand = text.replace(
        "  provenance: [[1, 4], [2, 6]]\n", "  provenance:\n  - [1, 4]\n  - [2, 6]\n"
    )
    assert loads_map(by_hand).provenance == loads_map(text).provenance  # the PyYAML path


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            lambda t: t.replace("[[1, 4], [2, 6]]", "[[1, 4], [3, 6]]"),
            r"artifacts\[1\]\.provenance: source 3",
        ),
        (lambda t: t.replace("map_sha256: '0", "map_sha256: 'x"), "environment.map_sha256"),
        (
            lambda t: t.replace("artmap_map: 2", "artmap_map: 1"),
            "environment: not in schema version 1",
        ),
    ],
)
def test_bad_identity_fields_are_one_line(edit, message) -> None:  # type: ignore[no-untyped-def]
    text = edit(dumps_map(two_artifacts()))
    with pytest.raises(MapFormatError, match=message):
        loads_map(text)


def test_stale_provenance_of_deleted_artifacts_is_not_written() -> None:
    m = two_artifacts()
    kept = m.with_artifacts(m.artifacts[:1])
    assert 2 in kept.provenance  # kept in memory (an edit may restore the artifact)
    assert set(loads_map(dumps_map(kept)).provenance) == {1}


def grid() -> OccupancyMap:
    cells = np.full((20, 30), FREE, dtype=np.int8)
    cells[0, :] = OCCUPIED
    cells[5:8, 5:9] = UNKNOWN
    return OccupancyMap(cells, 0.05, (-1.0, 2.0, 0.0))


def test_occupancy_hash_of_files_equals_the_grid_hash(tmp_path: Path) -> None:
    g = grid()
    path = save_occupancy(g, tmp_path / "lab.yaml")
    assert occupancy_sha256(path) == grid_sha256(g)
    renamed = tmp_path / "copy"
    renamed.mkdir()
    (renamed / "other.pgm").write_bytes((tmp_path / "lab.pgm").read_bytes())
    (renamed / "lab.yaml").write_text(path.read_text().replace("lab.pgm", "other.pgm"))
    assert occupancy_sha256(renamed / "lab.yaml") == grid_sha256(g)  # the image name is no part
    cells = g.cells.copy()
    cells[10, 10] = OCCUPIED  # one cell differs: another map
    assert grid_sha256(OccupancyMap(cells, 0.05, g.origin)) != grid_sha256(g)
    assert grid_sha256(OccupancyMap(g.cells, 0.05, (-1.0, 2.05, 0.0))) != grid_sha256(g)


def test_occupancy_hash_of_a_missing_image_is_one_line(tmp_path: Path) -> None:
    p = tmp_path / "m.yaml"
    p.write_text("image: gone.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(MapFormatError, match="cannot read image"):
        occupancy_sha256(p)
